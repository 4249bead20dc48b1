//! The control task: [`Ems::step`] runs the stages in order, monitor ->
//! high-frequency action -> low-frequency action -> status.
//!
//! ```
//! use ems_firmware::{Ems, EmsConfig, EmsInputs, InputHealth, Strategy};
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let mut ems = Ems::new(EmsConfig::with_strategy(Strategy::Predictive))?;
//! let mut inputs = EmsInputs::default();
//! inputs.generator.available = true;
//! inputs.generator.health = InputHealth::Ok;
//! inputs.generator.voltage_v = 270.0;
//! for k in 0..100u64 {
//!     let now_us = k * 10_000; // every 10 ms
//!     inputs.generator.sample_time_us = now_us;
//!     inputs.generator.current_a = 300.0; // 81 kW
//!     let out = ems.step(now_us, &inputs);
//!     assert!(!out.status.overload);
//! }
//! # Ok(()) }
//! ```

use crate::config::{ConfigValidateError, EmsConfig, Strategy};
use crate::ecs::{EcsContext, EcsControl};
use crate::events::{EmsEvent, EventKind, EventLog};
use crate::inputs::EmsInputs;
use crate::monitor::{Clock, PowerMonitor, assess_health, since};
use crate::outputs::{EmsOutputs, EmsState, EmsStatus, GroupHealth, InputGroup};
use crate::shedding::{ShedContext, Shedder};

/// The EMS: configuration and all of its state, fixed size, no allocation.
#[derive(Debug, Clone)]
pub struct Ems {
    cfg: EmsConfig,
    clock: Clock,
    monitor: PowerMonitor,
    shedder: Shedder,
    ecs: EcsControl,
    margin_since: Option<u64>,
    prev_health: GroupHealth,
    prev_available: bool,
    log: EventLog,
    outputs: EmsOutputs,
}

impl Ems {
    /// An EMS with this configuration, everything at full supply and the ECS at FULL.
    pub fn new(config: EmsConfig) -> Result<Ems, ConfigValidateError> {
        config.validate()?;
        let outputs = EmsOutputs {
            status: EmsStatus {
                strategy: config.strategy,
                ..EmsStatus::default()
            },
            ..EmsOutputs::default()
        };
        Ok(Ems {
            cfg: config,
            clock: Clock::default(),
            monitor: PowerMonitor::default(),
            shedder: Shedder::default(),
            ecs: EcsControl::default(),
            margin_since: None,
            prev_health: GroupHealth::all(crate::InputHealth::Ok),
            prev_available: true,
            log: EventLog::default(),
            outputs,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &EmsConfig {
        &self.cfg
    }

    /// The outputs of the last step (or the initial ones before any step).
    pub fn outputs(&self) -> &EmsOutputs {
        &self.outputs
    }

    /// The recent actions, oldest first (at most [`crate::EVENT_LOG_CAPACITY`]).
    pub fn events(&self) -> impl DoubleEndedIterator<Item = &EmsEvent> + '_ {
        self.log.iter()
    }

    /// How many events the log has dropped to make room (saturating).
    pub fn events_dropped(&self) -> u32 {
        self.log.dropped()
    }

    /// One control period: reads `inputs` as of `now_us` (us, any origin;
    /// may jump or go backwards), returns the commands and the status.
    /// Never panics, for any input values and any time sequence.
    pub fn step(&mut self, now_us: u64, inputs: &EmsInputs) -> EmsOutputs {
        let cfg = &self.cfg;
        let mono_us = self.clock.advance(now_us);

        // Stage 1: health and the overload monitor.
        let health = assess_health(cfg, now_us, inputs);
        log_health_changes(&mut self.log, now_us, &self.prev_health, &health);
        let available = inputs.generator.available;
        if available != self.prev_available {
            let kind = if available {
                EventKind::GeneratorBack
            } else {
                EventKind::GeneratorLost
            };
            self.log.push(now_us, kind);
        }
        self.prev_health = health;
        self.prev_available = available;
        let restore_allowed = available && !health.any_degraded();

        let est = self.monitor.update(cfg, inputs, &health);
        // A restore is a step up of the EMS's own making: the rate it causes
        // says nothing about the loads, so the positive rate is blanked for
        // three rate-filter time constants after it.
        let blank_us = u64::from(cfg.rate_filter_tau_us).saturating_mul(3);
        let rising = if since(mono_us, self.shedder.last_restore()) < blank_us {
            0.0
        } else {
            est.rate_kw_per_s.max(0.0)
        };
        let horizon_s = cfg.overload_horizon_us as f32 * 1e-6;
        let projected = est.power_kw + rising * horizon_s;
        // The limit in force: it follows the generation on line (config::LimitRule).
        let (limit_kw, limit_follows_generation) = cfg.limit(&inputs.capability);
        let overload = est.power_kw > limit_kw || projected > limit_kw;
        let (predicted_kw, shed_wanted) = match cfg.strategy {
            Strategy::PaperThreshold => (projected, overload),
            Strategy::Predictive => {
                let h = cfg.predictive.horizon_us as f32 * 1e-6;
                let pred = est.power_kw + rising * h;
                let target = limit_kw - cfg.predictive.target_margin_kw;
                (pred, overload || pred > target)
            }
        };
        let margin = predicted_kw < limit_kw - cfg.hysteresis_kw && !shed_wanted;
        self.margin_since = if margin {
            self.margin_since.or(Some(mono_us))
        } else {
            None
        };
        let margin_held_us = if margin {
            since(mono_us, self.margin_since)
        } else {
            0
        };

        // Stage 2: high-frequency action.
        let shed_ctx = ShedContext {
            cfg,
            inputs,
            health: &health,
            mono_us,
            now_us,
            power_kw: est.power_kw,
            predicted_kw,
            limit_kw,
            shed_wanted,
            margin_held_us,
            restore_allowed,
            ecs_at_full: self.ecs.command() == crate::EcsMode::Full,
        };
        let (pending_kw, running_step_kw, restore_possible, active_shed) = match cfg.strategy {
            Strategy::PaperThreshold => {
                self.shedder.step_paper(&shed_ctx, &mut self.log);
                // The paper lowers the ECS for as long as loads stay shed.
                (0.0, 0.0, false, self.shedder.supply().shed_count())
            }
            Strategy::Predictive => {
                self.shedder.step_predictive(&shed_ctx, &mut self.log);
                (
                    self.shedder.pending_switch_on_kw(&shed_ctx),
                    self.shedder.running_switch_on_kw(&shed_ctx),
                    margin && self.shedder.predictive_restore_possible(&shed_ctx),
                    self.shedder.active_shed_count(&shed_ctx),
                )
            }
        };
        let supply = self.shedder.supply();
        let shed_count = supply.shed_count();
        // What keeps the EMS out of Monitoring and blocks an ECS raise: for the
        // predictive strategy, idle channels pre-faded by the switch-on guard
        // do not count (their system is off; the raise checks their step).
        let blocking = match cfg.strategy {
            Strategy::PaperThreshold => shed_count,
            Strategy::Predictive => active_shed,
        };

        // Stage 3: low-frequency action.
        let ecs_ctx = EcsContext {
            cfg,
            inputs,
            health: &health,
            mono_us,
            now_us,
            predicted_kw,
            limit_kw,
            pending_kw,
            running_step_kw,
            pressure: shed_wanted || (active_shed > 0 && !restore_possible),
            overload: shed_wanted,
            hf_exhausted: self.shedder.exhausted(&shed_ctx),
            shed_count: blocking,
            margin_held_us,
            last_restore: self.shedder.last_restore(),
            restore_allowed,
        };
        self.ecs.step(&ecs_ctx, &mut self.log);
        let ecs_mode = self.ecs.command();

        // Stage 4: status.
        let state = if !restore_allowed {
            EmsState::HoldSafe
        } else if shed_wanted {
            EmsState::Shedding
        } else if blocking > 0 || ecs_mode > crate::EcsMode::Full {
            if margin {
                EmsState::Restoring
            } else {
                EmsState::Holding
            }
        } else {
            EmsState::Monitoring
        };
        self.outputs = EmsOutputs {
            supply,
            ecs_mode,
            status: EmsStatus {
                state,
                strategy: cfg.strategy,
                overload,
                health,
                generator_available: available,
                shed_level: shed_count,
                power_kw: est.power_kw,
                rate_kw_per_s: est.rate_kw_per_s,
                limit_kw,
                limit_follows_generation,
                limit_gens_online: inputs.capability.generators_online,
                sspc_switchings: self.shedder.switchings(),
                ecs_mode_changes: self.ecs.changes(),
            },
        };
        self.outputs
    }
}

fn log_health_changes(log: &mut EventLog, now_us: u64, prev: &GroupHealth, now: &GroupHealth) {
    for g in InputGroup::ALL {
        let (was, is) = (prev.of(g), now.of(g));
        if was != is {
            let kind = if is.is_ok() {
                EventKind::Recovered(g)
            } else {
                EventKind::Degraded(g, is)
            };
            log.push(now_us, kind);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        Channel, EcsMode, InputHealth, SheddableChannel as S, SspcCardHealth, SspcState,
        SupplyFraction,
    };

    const PERIOD_US: u64 = 10_000;

    /// An EMS on a bench: healthy inputs, a total power set by hand, every
    /// channel drawing its nominal power times the square of its command.
    struct Bench {
        ems: Ems,
        now: u64,
        inputs: EmsInputs,
        out: EmsOutputs,
    }

    impl Bench {
        fn new(cfg: EmsConfig) -> Self {
            let mut inputs = EmsInputs::default();
            inputs.generator.available = true;
            inputs.generator.health = InputHealth::Ok;
            inputs.generator.voltage_v = 270.0;
            inputs.sspc_health = SspcCardHealth::all(InputHealth::Ok);
            inputs.ecs.health = InputHealth::Ok;
            inputs.ecs.min_mode_allowed = EcsMode::Min;
            inputs.ecs.power_kw = 75.0;
            let ems = Ems::new(cfg).unwrap();
            let out = *ems.outputs();
            let mut b = Bench {
                ems,
                now: 0,
                inputs,
                out,
            };
            b.refresh_loads();
            b
        }

        fn refresh_loads(&mut self) {
            let nominal = self.ems.config().nominal_kw;
            for s in S::ALL {
                let f = self.out.supply.get(s).get();
                let m = self.inputs.load_mut(s.channel()).unwrap();
                m.power_kw = nominal[s.index()] * f * f;
                m.voltage_v = 270.0 * f;
                m.state = if f >= 1.0 {
                    SspcState::On
                } else {
                    SspcState::Faded
                };
            }
            for ch in [Channel::Ecs, Channel::Fcs, Channel::Lgs, Channel::Avionics] {
                self.inputs.load_mut(ch).unwrap().state = SspcState::On;
            }
        }

        fn set_total_kw(&mut self, kw: f32) {
            self.inputs.generator.current_a = kw * 1000.0 / 270.0;
        }

        /// Steps every 10 ms for `secs` at a constant total.
        fn run(&mut self, kw: f32, secs: f32) -> EmsOutputs {
            self.set_total_kw(kw);
            let n = (secs * 100.0) as u32;
            for _ in 0..n {
                self.tick();
            }
            self.out
        }

        fn tick(&mut self) -> EmsOutputs {
            self.now += PERIOD_US;
            self.inputs.generator.sample_time_us = self.now;
            self.inputs.ecs.actual_mode = self.out.ecs_mode;
            self.out = self.ems.step(self.now, &self.inputs);
            self.refresh_loads();
            self.out
        }

        fn shed_events(&self) -> Vec<(u64, S)> {
            self.ems
                .events()
                .filter_map(|e| match e.kind {
                    EventKind::Shed(ch, _) => Some((e.time_us, ch)),
                    _ => None,
                })
                .collect()
        }
    }

    fn paper() -> Bench {
        Bench::new(EmsConfig::default())
    }

    #[test]
    fn below_the_threshold_nothing_happens() {
        let mut b = paper();
        let out = b.run(100.0, 30.0);
        assert_eq!(out.supply, crate::SupplyCommands::ALL_FULL);
        assert_eq!(out.ecs_mode, EcsMode::Full);
        assert_eq!(out.status.state, EmsState::Monitoring);
        assert!(!out.status.overload);
        assert!((out.status.power_kw - 100.0).abs() < 0.1);
        assert_eq!(b.ems.events().count(), 0);
    }

    fn with_capability(b: &mut Bench, gens: u8, available_kw: f32) {
        b.inputs.capability = crate::GenerationCapability {
            generators_online: gens,
            available_kw,
            short_time_kw: 1.5 * available_kw,
            health: InputHealth::Ok,
        };
    }

    #[test]
    fn the_limit_follows_the_generation_on_line() {
        // Two generators of 160 kW: 210 kW, and 150 kW is no overload.
        let mut b = paper();
        with_capability(&mut b, 2, 320.0);
        let out = b.run(150.0, 2.0);
        assert_eq!(out.status.limit_kw, 210.0);
        assert!(out.status.limit_follows_generation);
        assert_eq!(out.status.limit_gens_online, 2);
        assert!(!out.status.overload);
        assert_eq!(out.supply, crate::SupplyCommands::ALL_FULL);
        assert_eq!(b.ems.events().count(), 0);
        // One of them lost: 105 kW, the same load is an overload and is shed at once.
        with_capability(&mut b, 1, 160.0);
        let t_loss = b.now;
        let out = b.run(150.0, 0.05);
        assert_eq!(out.status.limit_kw, 105.0);
        assert!(out.status.overload);
        let first = b.shed_events().first().map(|(t, _)| *t).expect("a shed");
        assert!(
            first - t_loss <= 20_000,
            "first shed {} us after the loss",
            first - t_loss
        );
        // Derated to 60 %: 63 kW.
        with_capability(&mut b, 1, 96.0);
        let out = b.run(60.0, 0.1);
        assert_eq!(out.status.limit_kw, 63.0);
    }

    #[test]
    fn a_capability_the_firmware_cannot_use_gives_the_threshold() {
        let mut b = paper();
        // Never received (stale): the configured threshold.
        assert_eq!(b.run(100.0, 0.1).status.limit_kw, 105.0);
        for (gens, kw, health) in [
            (2, 320.0, InputHealth::Corrupt),
            (2, 320.0, InputHealth::Stale),
            (2, f32::NAN, InputHealth::Ok),
            (2, -5.0, InputHealth::Ok),
            (1, 5000.0, InputHealth::Ok),
            (0, 160.0, InputHealth::Ok),
        ] {
            with_capability(&mut b, gens, kw);
            b.inputs.capability.health = health;
            let st = b.run(100.0, 0.02).status;
            assert_eq!(st.limit_kw, 105.0, "{gens} {kw} {health:?}");
            assert!(!st.limit_follows_generation);
        }
        // No generator on line, reported as such: nothing is available.
        with_capability(&mut b, 0, 0.0);
        assert_eq!(b.run(100.0, 0.02).status.limit_kw, 0.0);
    }

    #[test]
    fn a_fixed_limit_ignores_the_generation() {
        let mut b = Bench::new(EmsConfig {
            limit_rule: crate::LimitRule::Fixed,
            ..EmsConfig::default()
        });
        with_capability(&mut b, 2, 320.0);
        let out = b.run(120.0, 0.5);
        assert_eq!(out.status.limit_kw, 105.0);
        assert!(!out.status.limit_follows_generation);
        assert!(out.status.overload);
    }

    #[test]
    fn overload_sheds_one_channel_per_step_in_priority_order() {
        let mut b = paper();
        b.run(100.0, 1.0);
        let out = b.run(120.0, 0.5);
        assert!(out.status.overload);
        assert_eq!(out.status.state, EmsState::Shedding);
        let sheds = b.shed_events();
        let order: Vec<S> = sheds.iter().map(|(_, ch)| *ch).collect();
        let expected: Vec<S> = b.ems.config().priority.iter().collect();
        assert_eq!(order, expected);
        for w in sheds.windows(2) {
            assert!(w[1].0 - w[0].0 >= u64::from(b.ems.config().shed_step_us));
        }
        for s in S::ALL {
            assert_eq!(out.supply.get(s), s.floor(), "{s:?} at its floor");
        }
        assert_eq!(out.supply.get(S::IpsZone1).get(), 0.5);
        assert_eq!(out.supply.get(S::Ife).get(), 0.0);
        assert_eq!(out.status.shed_level, 7);
        assert_eq!(out.status.sspc_switchings, 7);
    }

    #[test]
    fn a_fast_rise_is_an_overload_before_the_threshold() {
        let mut b = paper();
        b.run(90.0, 1.0);
        // 200 kW/s: crosses 105 kW within the 100 ms horizon while still below it.
        let mut flagged_below = false;
        for k in 0..60 {
            b.set_total_kw(90.0 + 2.0 * k as f32);
            let out = b.tick();
            if out.status.overload && out.status.power_kw < 105.0 {
                flagged_below = true;
                break;
            }
        }
        assert!(
            flagged_below,
            "the rate look-ahead flags the overload early"
        );
        assert!(b.out.status.rate_kw_per_s > 50.0);
    }

    #[test]
    fn the_ecs_steps_down_one_mode_per_dwell_while_loads_stay_shed() {
        let mut b = paper();
        let out = b.run(120.0, 0.9);
        assert_eq!(
            out.ecs_mode,
            EcsMode::Full,
            "not before the overload persisted 1 s"
        );
        let out = b.run(120.0, 0.2);
        assert_eq!(out.ecs_mode, EcsMode::Eco1);
        let out = b.run(120.0, 9.5);
        assert_eq!(out.ecs_mode, EcsMode::Eco1, "dwell of 10 s");
        let out = b.run(120.0, 1.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco2);
        let out = b.run(120.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Min);
        assert_eq!(out.status.ecs_mode_changes, 4);
    }

    #[test]
    fn the_ecs_stops_at_the_comfort_floor_unless_the_loads_cannot_cover_the_overload() {
        let mut b = paper();
        // Overload for 1 s: everything sheddable goes to its floor (7 channels,
        // 50 ms apart), the ECS starts down.
        b.run(120.0, 1.5);
        assert_eq!(b.out.status.shed_level, 7);
        // Loads shed, no overload, no margin (102 kW): pressure, but not beyond ECO3.
        let out = b.run(102.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco3, "the comfort floor");
        // Overload with the high-frequency action exhausted: MIN.
        let out = b.run(110.0, 11.0);
        assert_eq!(out.ecs_mode, EcsMode::Min, "the reserve below the floor");
        // Without the floor the loads alone take it to MIN.
        let mut b = Bench::new(EmsConfig {
            ecs_comfort_floor: EcsMode::Min,
            ..EmsConfig::default()
        });
        b.run(120.0, 1.5);
        let out = b.run(102.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Min);
    }

    #[test]
    fn the_ecs_flags_stop_the_low_frequency_action() {
        for flag in 0..3 {
            let mut b = paper();
            match flag {
                0 => b.inputs.ecs.stall_margin_low = true,
                1 => b.inputs.ecs.cabin_temp_oor = true,
                _ => b.inputs.ecs.min_mode_allowed = EcsMode::Eco1,
            }
            let out = b.run(120.0, 60.0);
            let floor = if flag == 2 {
                EcsMode::Eco1
            } else {
                EcsMode::Full
            };
            assert_eq!(out.ecs_mode, floor, "flag {flag}");
        }
    }

    #[test]
    fn a_rising_min_mode_allowed_forces_the_ecs_up_at_once() {
        let mut b = paper();
        let out = b.run(120.0, 15.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco2);
        b.inputs.ecs.min_mode_allowed = EcsMode::Eco1;
        let out = b.tick();
        assert_eq!(out.ecs_mode, EcsMode::Eco1, "forced, no dwell");
        assert!(matches!(
            b.ems.events().last().map(|e| e.kind),
            Some(EventKind::EcsForced(EcsMode::Eco1))
        ));
        let out = b.run(120.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco1);
    }

    #[test]
    fn the_ecs_is_not_lowered_again_before_it_runs_the_last_command() {
        let mut b = paper();
        b.run(120.0, 1.5);
        assert_eq!(b.out.ecs_mode, EcsMode::Eco1);
        for _ in 0..3000 {
            b.now += PERIOD_US;
            b.inputs.generator.sample_time_us = b.now;
            b.inputs.ecs.actual_mode = EcsMode::Full; // the ECS has not followed
            b.out = b.ems.step(b.now, &b.inputs);
        }
        assert_eq!(b.out.ecs_mode, EcsMode::Eco1);
    }

    #[test]
    fn restore_waits_for_the_hysteresis_and_the_dwell_and_runs_in_reverse() {
        let mut b = paper();
        b.run(120.0, 0.5);
        assert_eq!(b.out.status.shed_level, 7);
        // Between threshold - hysteresis and the threshold: hold.
        let out = b.run(102.0, 5.0);
        assert_eq!(out.status.shed_level, 7);
        // Margin (room for every restore: 80 + 15 < 100): one channel per 2 s, the last shed first.
        let out = b.run(80.0, 1.9);
        assert_eq!(out.status.shed_level, 7, "margin must hold 2 s");
        assert_eq!(out.status.state, EmsState::Restoring);
        let out = b.run(80.0, 0.2);
        assert_eq!(out.status.shed_level, 6);
        assert_eq!(out.supply.get(S::IpsParting), SupplyFraction::FULL);
        let out = b.run(80.0, 1.7);
        assert_eq!(out.status.shed_level, 6);
        let out = b.run(80.0, 13.0);
        assert_eq!(out.status.shed_level, 0);
        let restores: Vec<S> = b
            .ems
            .events()
            .filter_map(|e| match e.kind {
                EventKind::Restore(ch, _) => Some(ch),
                _ => None,
            })
            .collect();
        let mut expected: Vec<S> = b.ems.config().priority.iter().collect();
        expected.reverse();
        assert_eq!(restores, expected);
    }

    #[test]
    fn the_paper_restores_only_what_fits_under_the_hysteresis() {
        let mut b = paper();
        b.run(120.0, 0.5);
        assert_eq!(b.out.status.shed_level, 7);
        // 90 kW: 10 kW of room. The IPS channels (15 kW strips, 11.25 kW
        // zones from 50 %) do not fit; A, B, C (1-3 kW) do.
        let out = b.run(90.0, 30.0);
        assert_eq!(out.status.shed_level, 4);
        for ch in [S::IpsParting, S::IpsZone1, S::IpsZone2, S::IpsZone3] {
            assert_eq!(
                out.supply.get(ch),
                SupplyFraction::saturating(0.5),
                "{ch:?}"
            );
        }
        for ch in [S::Ife, S::EquipFurn, S::IntLights] {
            assert_eq!(out.supply.get(ch), SupplyFraction::FULL, "{ch:?}");
        }
    }

    #[test]
    fn the_ecs_is_raised_back_to_full_once_everything_is_restored() {
        let mut b = paper();
        b.run(120.0, 15.0);
        assert_eq!(b.out.ecs_mode, EcsMode::Eco2);
        let out = b.run(80.0, 120.0);
        assert_eq!(out.status.shed_level, 0);
        assert_eq!(out.ecs_mode, EcsMode::Full);
        assert_eq!(out.status.state, EmsState::Monitoring);
    }

    #[test]
    fn a_stale_generator_holds_safe_on_the_channel_sum_and_recovers() {
        let mut b = paper();
        b.run(120.0, 0.5);
        b.run(80.0, 1.0);
        assert_eq!(b.out.status.shed_level, 7);
        // Samples stop: the sample time freezes.
        let frozen = b.inputs.generator.sample_time_us;
        for _ in 0..500 {
            b.now += PERIOD_US;
            b.inputs.generator.sample_time_us = frozen;
            b.out = b.ems.step(b.now, &b.inputs);
        }
        let out = b.out;
        assert_eq!(out.status.health.generator, InputHealth::Stale);
        assert_eq!(out.status.state, EmsState::HoldSafe);
        assert_eq!(out.status.shed_level, 7, "nothing restored while degraded");
        let sum: f32 = b.inputs.loads.iter().map(|m| m.power_kw.max(0.0)).sum();
        assert!(
            (out.status.power_kw - (sum + 2.0)).abs() < 1e-3,
            "channel sum + EPGS loss"
        );
        assert_eq!(out.status.rate_kw_per_s, 0.0);
        assert!(
            b.ems
                .events()
                .any(|e| e.kind == EventKind::Degraded(InputGroup::Generator, InputHealth::Stale))
        );
        // Samples return: recovered, restored later.
        let out = b.run(80.0, 20.0);
        assert_eq!(out.status.health.generator, InputHealth::Ok);
        assert_eq!(out.status.shed_level, 0);
        assert!(
            b.ems
                .events()
                .any(|e| e.kind == EventKind::Recovered(InputGroup::Generator))
        );
    }

    #[test]
    fn implausible_or_unusable_measurements_assume_the_worst_case() {
        // NaN voltage with a stale SSPC card: nothing to estimate from.
        let mut b = paper();
        b.inputs.generator.voltage_v = f32::NAN;
        b.inputs.sspc_health.ips = InputHealth::Stale;
        let out = b.run(50.0, 1.0);
        assert_eq!(out.status.health.generator, InputHealth::Corrupt);
        assert_eq!(out.status.health.sspc_ips, InputHealth::Stale);
        assert_eq!(out.status.power_kw, 158.0);
        assert_eq!(
            out.status.shed_level, 7,
            "worst case: shed everything sheddable"
        );
        assert_eq!(out.status.state, EmsState::HoldSafe);
        assert_eq!(out.status.health.degraded_bits(), 0b101);
        for c in crate::CriticalChannel::ALL {
            assert_eq!(out.supply_fraction(c.channel()), SupplyFraction::FULL);
        }
        // Generator off line: the same.
        let mut b = paper();
        b.inputs.generator.available = false;
        let out = b.run(50.0, 1.0);
        assert_eq!(out.status.power_kw, 158.0);
        assert!(!out.status.generator_available);
        assert_eq!(out.status.shed_level, 7);
    }

    #[test]
    fn a_degraded_ecs_group_freezes_the_mode_command() {
        let mut b = paper();
        b.run(120.0, 1.5);
        assert_eq!(b.out.ecs_mode, EcsMode::Eco1);
        b.inputs.ecs.health = InputHealth::Corrupt;
        let out = b.run(120.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco1, "no lowering without flags");
        let out = b.run(70.0, 120.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco1, "no raising either");
        assert_eq!(out.status.state, EmsState::HoldSafe);
        b.inputs.ecs.health = InputHealth::Ok;
        let out = b.run(70.0, 60.0);
        assert_eq!(out.ecs_mode, EcsMode::Full);
    }

    #[test]
    fn time_going_backwards_never_shortens_a_dwell() {
        let mut b = paper();
        b.run(120.0, 1.5);
        assert_eq!(b.out.ecs_mode, EcsMode::Eco1);
        // Jump back 1000 s, then run 9 s of real time: still within the ECS dwell.
        b.now = b.now.saturating_sub(1_000_000_000);
        let out = b.run(120.0, 8.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco1);
        let out = b.run(120.0, 2.0);
        assert_eq!(out.ecs_mode, EcsMode::Eco2);
    }

    fn predictive() -> Bench {
        Bench::new(EmsConfig::with_strategy(Strategy::Predictive))
    }

    #[test]
    fn predictive_sheds_the_excess_in_one_action_partially() {
        let mut b = predictive();
        b.run(100.0, 1.0);
        // 110 kW: excess over 104.5 kW is 5.5 kW, plus the 2 kW band = 7.5 kW.
        let out = b.run(110.0, 0.01);
        let sheds = b.shed_events();
        assert!(
            sheds.iter().all(|(t, _)| *t == sheds[0].0),
            "one action: {sheds:?}"
        );
        // A, B, C (6 kW) go whole (under 5 kW each), then IPS_ZONE3 (15 kW) partially.
        assert_eq!(out.supply.get(S::Ife).get(), 0.0);
        assert_eq!(out.supply.get(S::EquipFurn).get(), 0.0);
        assert_eq!(out.supply.get(S::IntLights).get(), 0.0);
        let z3 = out.supply.get(S::IpsZone3).get();
        assert!((z3 - 0.9).abs() < 1e-4, "zone 3 at {z3}");
        assert_eq!(out.supply.get(S::IpsZone2), SupplyFraction::FULL);
        assert_eq!(out.status.sspc_switchings, 4);
    }

    /// Runs the predictive bench at `kw` for `ticks` periods with the IPS
    /// channels in `idle` reported as drawing nothing.
    fn run_with_idle_ips(b: &mut Bench, kw: f32, ticks: u32, idle: &[S]) -> EmsOutputs {
        let mut out = b.out;
        for _ in 0..ticks {
            b.set_total_kw(kw);
            for s in idle {
                let m = b.inputs.load_mut(s.channel()).unwrap();
                m.state = SspcState::Off;
                m.power_kw = 0.0;
            }
            out = b.tick();
        }
        for s in idle {
            let m = b.inputs.load_mut(s.channel()).unwrap();
            m.state = SspcState::Off;
            m.power_kw = 0.0;
        }
        out
    }

    #[test]
    fn predictive_pre_fades_an_idle_system_that_would_overload_on_switch_on() {
        let mut b = predictive();
        let ips: Vec<S> = S::ALL.into_iter().filter(|s| s.is_ips()).collect();
        // The IPS card reports every channel off: its system is not on yet.
        let out = run_with_idle_ips(&mut b, 88.0, 150, &ips);
        assert_eq!(
            out.status.shed_level, 0,
            "the condition must hold 2 s first"
        );
        let out = run_with_idle_ips(&mut b, 88.0, 100, &ips);
        // 88 + 65 kW would cross; at 50 % the switch-on adds 16.25 kW: 104.25 < 104.5.
        for s in &ips {
            assert_eq!(out.supply.get(*s), SupplyFraction::HALF, "{s:?}");
        }
        assert_eq!(
            out.supply.get(S::Ife),
            SupplyFraction::FULL,
            "running loads untouched"
        );
        assert_eq!(
            out.ecs_mode,
            EcsMode::Full,
            "no ECS pressure for a system that is off"
        );
    }

    #[test]
    fn predictive_pre_fades_the_idle_channels_of_a_running_system_near_the_threshold() {
        let mut b = predictive();
        let zones = [S::IpsZone1, S::IpsZone2, S::IpsZone3];
        // Parting strips draw, the zones are idle: one zone more is +15 kW.
        let out = run_with_idle_ips(&mut b, 92.0, 400, &zones);
        assert_eq!(out.status.shed_level, 0, "92 + 15 <= 105 + 3");
        let out = run_with_idle_ips(&mut b, 95.0, 400, &zones);
        // 95 + 15 > 108: every idle zone to 50 % (95 + 3.75 <= 108).
        for s in zones {
            assert_eq!(out.supply.get(s), SupplyFraction::HALF, "{s:?}");
        }
        assert_eq!(out.supply.get(S::IpsParting), SupplyFraction::FULL);
        assert_eq!(out.status.sspc_switchings, 3);
    }

    #[test]
    fn predictive_raises_the_ecs_back_to_full_with_an_idle_system_pre_faded() {
        let mut b = predictive();
        let ips: Vec<S> = S::ALL.into_iter().filter(|s| s.is_ips()).collect();
        run_with_idle_ips(&mut b, 88.0, 300, &ips);
        assert_eq!(b.out.supply.get(S::IpsParting), SupplyFraction::HALF);
        // An overload lowers the ECS ...
        run_with_idle_ips(&mut b, 120.0, 1500, &ips);
        assert!(b.out.ecs_mode > EcsMode::Full);
        // ... and at 70 kW the loads that draw are restored and the ECS comes
        // back to FULL although the idle IPS stays (partly) pre-faded: the
        // raise checks its switch-on against threshold + step allowance.
        b.inputs.ecs.power_kw = 40.0;
        let out = run_with_idle_ips(&mut b, 70.0, 12_000, &ips);
        assert_eq!(out.ecs_mode, EcsMode::Full);
        assert_eq!(out.status.state, EmsState::Monitoring);
        assert!(
            ips.iter()
                .any(|s| out.supply.get(*s) == SupplyFraction::HALF)
        );
        for s in [S::Ife, S::EquipFurn, S::IntLights] {
            assert_eq!(out.supply.get(s), SupplyFraction::FULL);
        }
    }

    #[test]
    fn predictive_raises_the_ecs_only_when_the_next_mode_fits() {
        let mut b = predictive();
        b.run(120.0, 15.0);
        assert_eq!(b.out.ecs_mode, EcsMode::Eco2);
        // 84 kW: everything restored (the largest, 15 kW, fits under 100 kW),
        // but Eco1 would add up to 64.5 - 55.3 = 9.2 kW, plus the 8 kW reserve.
        b.inputs.ecs.power_kw = 54.0;
        let out = b.run(84.0, 120.0);
        assert_eq!(out.status.shed_level, 0);
        assert_eq!(out.ecs_mode, EcsMode::Eco2, "84 + 9.2 + 8 > 100");
        let out = b.run(80.0, 60.0);
        assert!(out.ecs_mode < EcsMode::Eco2, "80 + 9.2 + 8 <= 100");
    }

    #[test]
    fn a_configured_ips_floor_above_half_is_respected() {
        let mut b = Bench::new(EmsConfig {
            ips_min_fraction: 0.7,
            ..EmsConfig::default()
        });
        let out = b.run(130.0, 2.0);
        for s in S::ALL.into_iter().filter(|s| s.is_ips()) {
            assert!((out.supply.get(s).get() - 0.7).abs() < 1e-6, "{s:?}");
        }
    }

    #[test]
    fn every_action_is_logged() {
        let mut b = paper();
        b.run(120.0, 12.0);
        let kinds: Vec<EventKind> = b.ems.events().map(|e| e.kind).collect();
        assert!(
            kinds
                .iter()
                .any(|k| matches!(k, EventKind::Shed(S::Ife, f) if f.get() == 0.0))
        );
        assert!(kinds.contains(&EventKind::EcsLower(EcsMode::Eco1)));
        assert_eq!(b.ems.events_dropped(), 0);
    }
}
