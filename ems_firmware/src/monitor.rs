//! Stage 1 of a step: the time base, the health of each input group and the
//! overload monitor (filtered total power and its filtered rate).
//!
//! Time: `now_us` may jump or go backwards (a restarted runner, a bad clock).
//! The firmware keeps its own monotonic time, advanced only by forward steps
//! of `now_us`; every dwell is measured on it, so a backward jump can never
//! shorten a dwell, and a forward jump is taken as time that really passed.

use crate::channels::{Channel, SspcCard};
use crate::config::EmsConfig;
use crate::inputs::{EmsInputs, InputHealth};
use crate::outputs::GroupHealth;

/// Largest magnitude of the filtered rate (kW/s): bounds any arithmetic on it.
const RATE_LIMIT_KW_PER_S: f32 = 100_000.0;

/// Monotonic time of the firmware, from the caller's `now_us`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Clock {
    last_now_us: Option<u64>,
    mono_us: u64,
}

impl Clock {
    /// Advances by the forward part of `now_us - last now_us`; returns the monotonic time.
    pub(crate) fn advance(&mut self, now_us: u64) -> u64 {
        if let Some(dt) = self.last_now_us.and_then(|last| now_us.checked_sub(last)) {
            self.mono_us = self.mono_us.saturating_add(dt);
        }
        self.last_now_us = Some(now_us);
        self.mono_us
    }
}

/// Time elapsed on the monotonic clock since `t` (`u64::MAX` if never).
pub(crate) fn since(mono_us: u64, t: Option<u64>) -> u64 {
    t.map_or(u64::MAX, |t| mono_us.saturating_sub(t))
}

fn in_range(x: f32, r: (f32, f32)) -> bool {
    x.is_finite() && x >= r.0 && x <= r.1
}

fn plausible_power(x: f32, max_kw: f32) -> bool {
    x.is_finite() && x.abs() <= max_kw
}

/// The health of every group after the firmware's own checks: the runner's
/// verdict, made worse by an old or future sample or an implausible value.
pub(crate) fn assess_health(cfg: &EmsConfig, now_us: u64, inputs: &EmsInputs) -> GroupHealth {
    let g = &inputs.generator;
    let mut generator = g.health;
    if generator.is_ok() {
        let stale = u64::from(cfg.stale_after_us);
        if !in_range(g.voltage_v, cfg.voltage_range_v)
            || !in_range(g.current_a, cfg.current_range_a)
        {
            generator = InputHealth::Corrupt;
        } else if g.sample_time_us > now_us.saturating_add(stale) {
            // A sample from the future: the time bases disagree.
            generator = InputHealth::Corrupt;
        } else if now_us.saturating_sub(g.sample_time_us) > stale {
            generator = InputHealth::Stale;
        }
    }

    let card = |card: SspcCard| -> InputHealth {
        let given = inputs.sspc_health.of(card);
        if !given.is_ok() {
            return given;
        }
        let plausible = Channel::ALL
            .iter()
            .filter(|ch| ch.card() == card)
            .all(|ch| {
                let m = inputs.load(*ch);
                plausible_power(m.power_kw, cfg.channel_power_max_kw)
                    && m.current_a.is_finite()
                    && m.voltage_v.is_finite()
            });
        if plausible {
            given
        } else {
            InputHealth::Corrupt
        }
    };

    let mut ecs = inputs.ecs.health;
    if ecs.is_ok() && !plausible_power(inputs.ecs.power_kw, cfg.channel_power_max_kw) {
        ecs = InputHealth::Corrupt;
    }

    GroupHealth {
        generator,
        sspc_cab: card(SspcCard::Cab),
        sspc_ips: card(SspcCard::Ips),
        sspc_ess: card(SspcCard::Ess),
        ecs,
    }
}

/// The filtered total power and its filtered rate.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PowerMonitor {
    seeded: bool,
    last_sample_us: u64,
    power_kw: f32,
    rate_kw_per_s: f32,
}

/// What the logic uses this period.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PowerEstimate {
    /// Total power (kW): filtered, or the assumed worst plausible load.
    pub power_kw: f32,
    /// Its rate (kW/s), 0 when assumed.
    pub rate_kw_per_s: f32,
}

impl PowerMonitor {
    /// Updates the filters from a new healthy sample, or falls back to the
    /// worst plausible load when the measurement cannot be used.
    pub(crate) fn update(
        &mut self,
        cfg: &EmsConfig,
        inputs: &EmsInputs,
        health: &GroupHealth,
    ) -> PowerEstimate {
        let g = &inputs.generator;
        if g.available && health.generator.is_ok() {
            // In range by the health check, so the product is finite.
            let p_raw = g.voltage_v * g.current_a / 1000.0;
            let t = g.sample_time_us;
            if !self.seeded || t < self.last_sample_us {
                // First sample, after an outage, or a restarted sample clock:
                // start again from this sample.
                self.seeded = true;
                self.power_kw = p_raw;
                self.rate_kw_per_s = 0.0;
                self.last_sample_us = t;
            } else if let Some(dt_us) = t.checked_sub(self.last_sample_us).filter(|dt| *dt > 0) {
                let dt = dt_us as f32;
                let a_p = dt / (cfg.power_filter_tau_us as f32 + dt);
                let p_new = self.power_kw + a_p * (p_raw - self.power_kw);
                let raw_rate = (p_new - self.power_kw) / (dt * 1e-6);
                let a_r = dt / (cfg.rate_filter_tau_us as f32 + dt);
                let rate = self.rate_kw_per_s + a_r * (raw_rate - self.rate_kw_per_s);
                self.rate_kw_per_s = if rate.is_finite() {
                    rate.clamp(-RATE_LIMIT_KW_PER_S, RATE_LIMIT_KW_PER_S)
                } else {
                    0.0
                };
                self.power_kw = if p_new.is_finite() { p_new } else { p_raw };
                self.last_sample_us = t;
            }
            // Same sample time: no new data, keep the filters as they are.
            PowerEstimate {
                power_kw: self.power_kw,
                rate_kw_per_s: self.rate_kw_per_s,
            }
        } else {
            self.seeded = false;
            PowerEstimate {
                power_kw: assumed_load_kw(cfg, inputs, health),
                rate_kw_per_s: 0.0,
            }
        }
    }
}

/// The worst plausible load when the generator measurement is unusable: the
/// sum of every channel's measured power plus the peak EPGS loss when all
/// three cards report healthy (capped at the configured worst case); the
/// configured worst case otherwise, or when the generator is off line.
fn assumed_load_kw(cfg: &EmsConfig, inputs: &EmsInputs, health: &GroupHealth) -> f32 {
    let cards_ok = health.sspc_cab.is_ok() && health.sspc_ips.is_ok() && health.sspc_ess.is_ok();
    if !inputs.generator.available || !cards_ok {
        return cfg.worst_case_load_kw;
    }
    let sum: f32 = Channel::ALL
        .iter()
        // Negative readings (regeneration) are not counted: worst case.
        .map(|ch| inputs.load(*ch).power_kw.max(0.0))
        .sum();
    let total = sum + cfg.epgs_loss_kw;
    if total.is_finite() {
        total.min(cfg.worst_case_load_kw)
    } else {
        cfg.worst_case_load_kw
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_ignores_backward_steps() {
        let mut c = Clock::default();
        assert_eq!(c.advance(1_000), 0);
        assert_eq!(c.advance(3_000), 2_000);
        assert_eq!(c.advance(500), 2_000);
        assert_eq!(c.advance(1_500), 3_000);
        assert_eq!(c.advance(u64::MAX), u64::MAX);
        assert_eq!(c.advance(0), u64::MAX);
        assert_eq!(since(10, None), u64::MAX);
        assert_eq!(since(10, Some(20)), 0);
    }
}
