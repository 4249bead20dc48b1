//! Stage 2 of a step: the high-frequency action on the SSPCs of channels 0-6
//! (shed in priority order, restore in reverse order), for both strategies.
//!
//! Every change of a channel's command goes through [`Shedder::change`],
//! which refuses it inside the channel's SSPC dwell and clamps it to the
//! channel's floor: no path here can toggle an SSPC faster than
//! `sspc_dwell_us` or fade an IPS channel below 50 %.

use crate::channels::{SHEDDABLE_COUNT, SheddableChannel, SupplyFraction};
use crate::config::EmsConfig;
use crate::events::{EventKind, EventLog};
use crate::fmath::sqrt;
use crate::inputs::EmsInputs;
use crate::monitor::since;
use crate::outputs::{GroupHealth, SupplyCommands};

/// What one step of the high-frequency action sees.
pub(crate) struct ShedContext<'a> {
    pub cfg: &'a EmsConfig,
    pub inputs: &'a EmsInputs,
    pub health: &'a GroupHealth,
    pub mono_us: u64,
    pub now_us: u64,
    /// Predicted power over the strategy's horizon (kW).
    pub predicted_kw: f32,
    /// Shedding is wanted (overload, measured or predicted).
    pub shed_wanted: bool,
    /// How long the restore margin has held (0 if it does not hold now).
    pub margin_held_us: u64,
    /// Restoring is allowed (all inputs healthy, generator on line).
    pub restore_allowed: bool,
}

/// Commands and timing of the seven sheddable channels.
#[derive(Debug, Clone)]
pub(crate) struct Shedder {
    supply: SupplyCommands,
    last_change: [Option<u64>; SHEDDABLE_COUNT],
    last_shed: Option<u64>,
    last_restore: Option<u64>,
    switchings: u32,
}

impl Default for Shedder {
    fn default() -> Self {
        Shedder {
            supply: SupplyCommands::ALL_FULL,
            last_change: [None; SHEDDABLE_COUNT],
            last_shed: None,
            last_restore: None,
            switchings: 0,
        }
    }
}

impl Shedder {
    pub(crate) fn supply(&self) -> SupplyCommands {
        self.supply
    }

    pub(crate) fn switchings(&self) -> u32 {
        self.switchings
    }

    /// Monotonic time of the last restore action, if any.
    pub(crate) fn last_restore(&self) -> Option<u64> {
        self.last_restore
    }

    fn dwell_ok(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> bool {
        let last = self.last_change.get(ch.index()).copied().flatten();
        since(ctx.mono_us, last) >= u64::from(ctx.cfg.sspc_dwell_us)
    }

    /// Changes one channel's command if its dwell allows; true if it changed.
    fn change(
        &mut self,
        ctx: &ShedContext<'_>,
        log: &mut EventLog,
        ch: SheddableChannel,
        to: SupplyFraction,
    ) -> bool {
        let to = if to < ch.floor() { ch.floor() } else { to };
        let from = self.supply.get(ch);
        if to == from || !self.dwell_ok(ctx, ch) {
            return false;
        }
        self.supply.set(ch, to);
        if let Some(slot) = self.last_change.get_mut(ch.index()) {
            *slot = Some(ctx.mono_us);
        }
        self.switchings = self.switchings.saturating_add(1);
        let kind = if to < from {
            EventKind::Shed(ch, to)
        } else {
            EventKind::Restore(ch, to)
        };
        log.push(ctx.now_us, kind);
        true
    }

    /// Whether fading `ch` can reduce the load now: its card says it conducts
    /// and obeys, or the card is degraded (then assume it does: worst case).
    fn can_shed(ctx: &ShedContext<'_>, ch: SheddableChannel) -> bool {
        let card = ch.channel().card();
        if ctx.health.of_card(card).is_ok() {
            ctx.inputs.load(ch.channel()).state.can_shed()
        } else {
            true
        }
    }

    /// The channel's power at full supply (kW): from its measurement and its
    /// command (resistive load, P ~ V^2) when both are usable, else nominal.
    fn full_power_kw(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> f32 {
        let nominal = ctx.cfg.nominal_kw.get(ch.index()).copied().unwrap_or(0.0);
        let f = self.supply.get(ch).get();
        let m = ctx.inputs.load(ch.channel());
        if ctx.health.of_card(ch.channel().card()).is_ok() && f > 0.05 && m.power_kw > 0.0 {
            let full = m.power_kw / (f * f);
            if full.is_finite() {
                return full.min(ctx.cfg.channel_power_max_kw);
            }
        }
        nominal
    }

    fn restore_timing_ok(&self, ctx: &ShedContext<'_>) -> bool {
        let dwell = u64::from(ctx.cfg.restore_dwell_us);
        ctx.restore_allowed
            && ctx.margin_held_us >= dwell
            && since(ctx.mono_us, self.last_restore) >= dwell
            && since(ctx.mono_us, self.last_shed) >= dwell
    }

    /// The paper's high-frequency action: while overloaded, one channel per
    /// shed step to its floor, in priority order; once the margin has held
    /// for the restore dwell, one channel per restore dwell back to full, in
    /// reverse priority order.
    pub(crate) fn step_paper(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog) {
        if ctx.shed_wanted {
            if since(ctx.mono_us, self.last_shed) < u64::from(ctx.cfg.shed_step_us) {
                return;
            }
            let next = ctx.cfg.priority.iter().find(|&ch| {
                self.supply.get(ch) > ch.floor()
                    && Self::can_shed(ctx, ch)
                    && self.dwell_ok(ctx, ch)
            });
            if let Some(ch) = next
                && self.change(ctx, log, ch, ch.floor())
            {
                self.last_shed = Some(ctx.mono_us);
            }
        } else if self.restore_timing_ok(ctx) {
            let next =
                ctx.cfg.priority.iter().rev().find(|&ch| {
                    self.supply.get(ch) < SupplyFraction::FULL && self.dwell_ok(ctx, ch)
                });
            if let Some(ch) = next
                && self.change(ctx, log, ch, SupplyFraction::FULL)
            {
                self.last_restore = Some(ctx.mono_us);
            }
        }
    }

    /// The predictive high-frequency action: shed the estimated excess of the
    /// predicted power over `threshold - target_margin` in one action, whole
    /// channels first in priority order, the last one partially (quantised);
    /// restore one channel per restore dwell, only as far as the estimated
    /// headroom under `threshold - hysteresis` allows.
    pub(crate) fn step_predictive(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog) {
        let cfg = ctx.cfg;
        let step = cfg.predictive.fraction_step;
        let target = cfg.threshold_kw - cfg.predictive.target_margin_kw;
        let mut need = ctx.predicted_kw - target;
        if ctx.shed_wanted && need > 0.0 {
            if since(ctx.mono_us, self.last_shed) < u64::from(cfg.shed_step_us) {
                return;
            }
            let mut acted = false;
            for ch in cfg.priority.iter() {
                if need <= 0.0 {
                    break;
                }
                let cmd = self.supply.get(ch).get();
                let floor = ch.floor().get();
                if cmd <= floor || !Self::can_shed(ctx, ch) || !self.dwell_ok(ctx, ch) {
                    continue;
                }
                let full = self.full_power_kw(ctx, ch);
                let now_kw = full * cmd * cmd;
                let avail = now_kw - full * floor * floor;
                if !(avail > 0.0) {
                    continue;
                }
                let to = if avail <= need {
                    floor
                } else {
                    // P(f) = full * f^2: the fraction that removes `need`,
                    // quantised down so that at least `need` goes.
                    let f = sqrt((now_kw - need) / full);
                    let q = quantise_down(f, step).min(cmd - step);
                    q.max(floor)
                };
                let saved = now_kw - full * to * to;
                if self.change(ctx, log, ch, SupplyFraction::saturating(to)) {
                    acted = true;
                    need -= saved;
                }
            }
            if acted {
                self.last_shed = Some(ctx.mono_us);
            }
        } else if !ctx.shed_wanted && self.restore_timing_ok(ctx) {
            let headroom = cfg.threshold_kw - cfg.hysteresis_kw - ctx.predicted_kw;
            if !(headroom > 0.0) {
                return;
            }
            let next =
                cfg.priority.iter().rev().find(|&ch| {
                    self.supply.get(ch) < SupplyFraction::FULL && self.dwell_ok(ctx, ch)
                });
            let Some(ch) = next else { return };
            let cmd = self.supply.get(ch).get();
            let full = self.full_power_kw(ctx, ch);
            let increase = full * (1.0 - cmd * cmd);
            let to = if increase <= headroom {
                1.0
            } else {
                // Partial: the highest quantised fraction that fits.
                let f = sqrt(cmd * cmd + headroom / full);
                let q = quantise_down(f, step);
                if q < cmd + step * 0.999 {
                    return;
                }
                q
            };
            if self.change(ctx, log, ch, SupplyFraction::saturating(to)) {
                self.last_restore = Some(ctx.mono_us);
            }
        }
    }
}

/// `x` rounded down to a multiple of `step` (for `x` in 0..=1).
fn quantise_down(x: f32, step: f32) -> f32 {
    if !(x > 0.0) || !(step > 0.0) {
        return 0.0;
    }
    // x / step is at most 100 here (x <= 1, step >= 0.01); the cast truncates
    // toward zero and saturates, it cannot wrap.
    let n = (x / step + 1e-4) as u32;
    (n as f32 * step).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::quantise_down;

    #[test]
    fn quantise() {
        assert!((quantise_down(0.77, 0.1) - 0.7).abs() < 1e-6);
        assert!((quantise_down(0.7, 0.1) - 0.7).abs() < 1e-6);
        assert_eq!(quantise_down(f32::NAN, 0.1), 0.0);
        assert_eq!(quantise_down(5.0, 0.1), 1.0);
    }
}
