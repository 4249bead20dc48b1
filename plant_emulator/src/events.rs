//! The scenario's event schedule (`[[events]]`): what happens to the aircraft at a time
//! of the mission, applied by the plant itself (so `aea simulate`, `aea run` in lock-step
//! and in real time see the same events at the same frame), deterministically.
//!
//! ```toml
//! [[events]]
//! t_s = 300.0
//! kind = "generator_fail"   # generator_restore, generator_derate, engine_fail,
//! generator = 2             # load_step, sspc_fail_open, sspc_restore
//! ```
//!
//! Generators are numbered from 1 (`generator`, `engine`: the generator of engine N);
//! with `epgs.engine_failed = true` the last generator's engine is the failed one from
//! the start. Channels are named as in `docs/channels.md`, in lower case
//! (`equip_furn`, ..., `avionics`).
//!
//! What the plant models (and what not): the EPGS is one equivalent machine for the
//! generators on line, feeding one HVDC bus through a closed bus tie. Losing a
//! generator takes its share of the current limit away at once (the tie carries its
//! loads to the others without the up-to-50 ms transfer interruption of a real
//! bus-tie contactor, which is not modelled); losing the last one takes the bus off line
//! as the fault insertion's `gen_online = false` does. Events combine with the fault
//! insertion's [`Disturbances`] (on line only if both say so, fractions and load scales
//! multiplied, a failed-open SSPC if either says so).

use crate::ports::{Disturbances, N_CHANNELS};
use can_dbc::contract::Channel;

/// Generators the plant can have on board.
pub const MAX_GENERATORS: usize = 4;

/// What happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// The generator (its GCU) goes off line; its engine keeps turning.
    GeneratorFail {
        /// Generator, 1-based.
        generator: usize,
    },
    /// A generator that an event took off line is re-excited by its GCU (not if its
    /// engine failed).
    GeneratorRestore {
        /// Generator, 1-based.
        generator: usize,
    },
    /// The generator delivers only `fraction` of its rating (its current limit scales).
    GeneratorDerate {
        /// Generator, 1-based.
        generator: usize,
        /// Available fraction of its rating, 0..=1.
        fraction: f64,
    },
    /// The engine fails: its generator is lost for the rest of the flight.
    EngineFail {
        /// Engine (= its generator), 1-based.
        engine: usize,
    },
    /// A load draws `scale` times its model (1 = nominal).
    LoadStep {
        /// Channel index.
        channel: usize,
        /// Draw relative to the model, >= 0.
        scale: f64,
    },
    /// The channel's SSPC switch fails open.
    SspcFailOpen {
        /// Channel index.
        channel: usize,
    },
    /// The channel's failed-open SSPC is replaced / recovers.
    SspcRestore {
        /// Channel index.
        channel: usize,
    },
}

/// One event of the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Mission time, s (absolute, as the mission's `t_s`).
    pub t_s: f64,
    /// What happens.
    pub kind: EventKind,
}

/// The event kinds a scenario may name.
pub const KINDS: [&str; 7] = [
    "generator_fail",
    "generator_restore",
    "generator_derate",
    "engine_fail",
    "load_step",
    "sspc_fail_open",
    "sspc_restore",
];

/// A channel by its lower-case name of `docs/channels.md`.
pub fn channel_by_name(name: &str) -> Option<usize> {
    Channel::NAMES
        .iter()
        .position(|n| n.eq_ignore_ascii_case(name))
}

/// The state the events have made so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventState {
    generators: usize,
    /// Generators on line at the start (the equivalent machine's healthy rating).
    online_at_start: usize,
    engine_ok: [bool; MAX_GENERATORS],
    gcu_on: [bool; MAX_GENERATORS],
    fraction: [f64; MAX_GENERATORS],
    load_scale: [f64; N_CHANNELS],
    sspc_open: [bool; N_CHANNELS],
}

impl EventState {
    /// Before any event: `generators` on board, the last one's engine failed if
    /// `engine_failed`.
    pub fn new(generators: usize, engine_failed: bool) -> Self {
        let n = generators.min(MAX_GENERATORS);
        let mut engine_ok = [false; MAX_GENERATORS];
        engine_ok[..n].iter_mut().for_each(|e| *e = true);
        if engine_failed && n > 0 {
            engine_ok[n - 1] = false;
        }
        EventState {
            generators: n,
            online_at_start: engine_ok.iter().filter(|e| **e).count(),
            engine_ok,
            gcu_on: [true; MAX_GENERATORS],
            fraction: [1.0; MAX_GENERATORS],
            load_scale: [1.0; N_CHANNELS],
            sspc_open: [false; N_CHANNELS],
        }
    }

    /// Applies one event (indices checked at load; out-of-range ones do nothing).
    pub fn apply(&mut self, kind: &EventKind) {
        let g = |i: usize| i.checked_sub(1).filter(|i| *i < MAX_GENERATORS);
        match *kind {
            EventKind::GeneratorFail { generator } => {
                if let Some(i) = g(generator) {
                    self.gcu_on[i] = false;
                }
            }
            EventKind::GeneratorRestore { generator } => {
                if let Some(i) = g(generator) {
                    self.gcu_on[i] = true;
                }
            }
            EventKind::GeneratorDerate {
                generator,
                fraction,
            } => {
                if let Some(i) = g(generator) {
                    self.fraction[i] = fraction.clamp(0.0, 1.0);
                }
            }
            EventKind::EngineFail { engine } => {
                if let Some(i) = g(engine) {
                    self.engine_ok[i] = false;
                }
            }
            EventKind::LoadStep { channel, scale } => {
                if let Some(s) = self.load_scale.get_mut(channel) {
                    *s = scale.max(0.0);
                }
            }
            EventKind::SspcFailOpen { channel } => {
                if let Some(s) = self.sspc_open.get_mut(channel) {
                    *s = true;
                }
            }
            EventKind::SspcRestore { channel } => {
                if let Some(s) = self.sspc_open.get_mut(channel) {
                    *s = false;
                }
            }
        }
    }

    /// Generators on line now.
    pub fn generators_online(&self) -> usize {
        (0..self.generators)
            .filter(|i| self.engine_ok[*i] && self.gcu_on[*i])
            .count()
    }

    /// What the events do to the plant, as [`Disturbances`] of the equivalent machine:
    /// the rating on line now over the rating on line at the start.
    pub fn disturbances(&self) -> Disturbances {
        let avail: f64 = (0..self.generators)
            .filter(|i| self.engine_ok[*i] && self.gcu_on[*i])
            .map(|i| self.fraction[i])
            .sum();
        Disturbances {
            gen_online: self.generators_online() > 0,
            gen_rating_fraction: if self.online_at_start > 0 {
                (avail / self.online_at_start as f64).min(1.0)
            } else {
                0.0
            },
            load_scale: self.load_scale,
            sspc_open: self.sspc_open,
        }
    }
}

/// The fault insertion's disturbances and the events' together.
pub fn combine(a: &Disturbances, b: &Disturbances) -> Disturbances {
    let mut d = Disturbances {
        gen_online: a.gen_online && b.gen_online,
        gen_rating_fraction: a.gen_rating_fraction * b.gen_rating_fraction,
        ..*a
    };
    for k in 0..N_CHANNELS {
        d.load_scale[k] = a.load_scale[k] * b.load_scale[k];
        d.sspc_open[k] = a.sspc_open[k] || b.sspc_open[k];
    }
    d
}

/// An `[[events]]` table as written.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEvent {
    t_s: f64,
    kind: String,
    generator: Option<usize>,
    engine: Option<usize>,
    fraction: Option<f64>,
    channel: Option<String>,
    scale: Option<f64>,
}

/// Why an event is refused: its index, the field and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct EventError {
    pub index: usize,
    pub field: &'static str,
    pub expected: String,
}

/// Checks the schedule against the aircraft (`generators` on board) and the mission
/// (`0..=end_s`), and sorts it by time (events at the same time in file order).
pub(crate) fn parse(
    raw: &[&RawEvent],
    generators: u32,
    end_s: f64,
) -> Result<Vec<Event>, EventError> {
    let mut out = Vec::with_capacity(raw.len());
    for (index, r) in raw.iter().enumerate() {
        let err = |field: &'static str, expected: String| EventError {
            index,
            field,
            expected,
        };
        if !(r.t_s.is_finite() && (0.0..=end_s).contains(&r.t_s)) {
            return Err(err("t_s", format!("a mission time in 0..={end_s} s")));
        }
        let number = |field: &'static str, v: Option<usize>| match v {
            Some(n) if n >= 1 && n <= generators as usize && n <= MAX_GENERATORS => Ok(n),
            Some(_) => Err(err(
                field,
                format!("a generator number in 1..={generators} (epgs.generators)"),
            )),
            None => Err(err(
                field,
                format!("a generator number for kind {:?}", r.kind),
            )),
        };
        let channel = || match r.channel.as_deref() {
            Some(c) => channel_by_name(c).ok_or_else(|| {
                err(
                    "channel",
                    format!(
                        "a channel of docs/channels.md in lower case ({})",
                        Channel::NAMES.map(|n| n.to_ascii_lowercase()).join(", ")
                    ),
                )
            }),
            None => Err(err("channel", format!("a channel for kind {:?}", r.kind))),
        };
        let (kind, used): (EventKind, &[&str]) = match r.kind.as_str() {
            "generator_fail" => (
                EventKind::GeneratorFail {
                    generator: number("generator", r.generator)?,
                },
                &["generator"],
            ),
            "generator_restore" => (
                EventKind::GeneratorRestore {
                    generator: number("generator", r.generator)?,
                },
                &["generator"],
            ),
            "generator_derate" => {
                let fraction = match r.fraction {
                    Some(f) if (0.0..=1.0).contains(&f) => f,
                    _ => return Err(err("fraction", "a fraction of the rating in 0..=1".into())),
                };
                (
                    EventKind::GeneratorDerate {
                        generator: number("generator", r.generator)?,
                        fraction,
                    },
                    &["generator", "fraction"],
                )
            }
            "engine_fail" => (
                EventKind::EngineFail {
                    engine: number("engine", r.engine)?,
                },
                &["engine"],
            ),
            "load_step" => {
                let scale = match r.scale {
                    Some(s) if s.is_finite() && (0.0..=3.0).contains(&s) => s,
                    _ => {
                        return Err(err(
                            "scale",
                            "the load's draw relative to its model in 0..=3".into(),
                        ));
                    }
                };
                (
                    EventKind::LoadStep {
                        channel: channel()?,
                        scale,
                    },
                    &["channel", "scale"],
                )
            }
            "sspc_fail_open" => (
                EventKind::SspcFailOpen {
                    channel: channel()?,
                },
                &["channel"],
            ),
            "sspc_restore" => (
                EventKind::SspcRestore {
                    channel: channel()?,
                },
                &["channel"],
            ),
            _ => return Err(err("kind", format!("one of {}", KINDS.join(", ")))),
        };
        let given = [
            ("generator", r.generator.is_some()),
            ("engine", r.engine.is_some()),
            ("fraction", r.fraction.is_some()),
            ("channel", r.channel.is_some()),
            ("scale", r.scale.is_some()),
        ];
        if let Some((f, _)) = given.iter().find(|(f, g)| *g && !used.contains(f)) {
            return Err(err(
                f,
                format!(
                    "no `{f}` for kind {:?} (it takes {})",
                    r.kind,
                    used.join(", ")
                ),
            ));
        }
        out.push(Event { t_s: r.t_s, kind });
    }
    out.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_event_is_the_healthy_plant() {
        assert_eq!(
            EventState::new(1, false).disturbances(),
            Disturbances::default()
        );
        assert_eq!(
            EventState::new(2, true).disturbances(),
            Disturbances::default()
        );
    }

    #[test]
    fn one_of_two_generators_lost_halves_the_rating_and_the_last_takes_the_bus() {
        let mut s = EventState::new(2, false);
        s.apply(&EventKind::GeneratorFail { generator: 2 });
        let d = s.disturbances();
        assert!(d.gen_online);
        assert_eq!(d.gen_rating_fraction, 0.5);
        s.apply(&EventKind::EngineFail { engine: 1 });
        assert!(!s.disturbances().gen_online);
        // the GCU re-excites generator 2; generator 1's engine stays failed
        s.apply(&EventKind::GeneratorRestore { generator: 2 });
        s.apply(&EventKind::GeneratorRestore { generator: 1 });
        assert_eq!(s.generators_online(), 1);
        assert_eq!(s.disturbances().gen_rating_fraction, 0.5);
    }

    #[test]
    fn engine_failed_at_the_start_is_the_last_generator() {
        let mut s = EventState::new(2, true);
        assert_eq!(s.generators_online(), 1);
        s.apply(&EventKind::GeneratorDerate {
            generator: 1,
            fraction: 0.6,
        });
        assert!((s.disturbances().gen_rating_fraction - 0.6).abs() < 1e-12);
        // restoring the failed engine's generator brings nothing back
        s.apply(&EventKind::GeneratorRestore { generator: 2 });
        assert_eq!(s.generators_online(), 1);
    }

    #[test]
    fn events_and_fault_insertion_combine() {
        let mut s = EventState::new(1, false);
        s.apply(&EventKind::LoadStep {
            channel: 10,
            scale: 1.5,
        });
        s.apply(&EventKind::SspcFailOpen { channel: 2 });
        let mut f = Disturbances {
            gen_rating_fraction: 0.5,
            ..Disturbances::default()
        };
        f.load_scale[10] = 2.0;
        f.sspc_open[3] = true;
        let d = combine(&f, &s.disturbances());
        assert_eq!(d.gen_rating_fraction, 0.5);
        assert_eq!(d.load_scale[10], 3.0);
        assert!(d.sspc_open[2] && d.sspc_open[3] && !d.sspc_open[4]);
        assert_eq!(channel_by_name("avionics"), Some(10));
        assert_eq!(channel_by_name("ips_zone2"), Some(5));
        assert_eq!(channel_by_name("galley"), None);
    }
}
