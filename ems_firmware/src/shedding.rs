//! Stage 2 of a step: the high-frequency action on the SSPCs of channels 0-6
//! (shed in priority order, restore in reverse order), for both strategies.
//!
//! Every change of a channel's command goes through [`Shedder::change`],
//! which refuses it inside the channel's SSPC dwell and clamps it to the
//! channel's floor: no path here can toggle an SSPC faster than
//! `sspc_dwell_us` or fade an IPS channel below 50 %.

use crate::channels::{SHEDDABLE_COUNT, SheddableChannel, SspcCard, SspcState, SupplyFraction};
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
    /// Power the logic uses (kW).
    pub power_kw: f32,
    /// Predicted power over the strategy's horizon (kW).
    pub predicted_kw: f32,
    /// The limit on the total power in force (kW; [`EmsConfig::limit`]).
    pub limit_kw: f32,
    /// Shedding is wanted (overload, measured or predicted).
    pub shed_wanted: bool,
    /// How long the restore margin has held (0 if it does not hold now).
    pub margin_held_us: u64,
    /// Restoring is allowed (all inputs healthy, generator on line).
    pub restore_allowed: bool,
    /// The ECS command is FULL (idle channels are restored only then: the
    /// ECS gets the headroom first).
    pub ecs_at_full: bool,
}

/// Commands and timing of the seven sheddable channels.
#[derive(Debug, Clone)]
pub(crate) struct Shedder {
    supply: SupplyCommands,
    last_change: [Option<u64>; SHEDDABLE_COUNT],
    last_shed: Option<u64>,
    last_restore: Option<u64>,
    guard_since: Option<u64>,
    switchings: u32,
}

impl Default for Shedder {
    fn default() -> Self {
        Shedder {
            supply: SupplyCommands::ALL_FULL,
            last_change: [None; SHEDDABLE_COUNT],
            last_shed: None,
            last_restore: None,
            guard_since: None,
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
        let floor = floor_of(ctx.cfg, ch);
        let to = if to < floor { floor } else { to };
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
            ctx.inputs.load(ch.channel()).state.follows_command()
        } else {
            true
        }
    }

    /// The channel's power at full supply (kW): from its measurement and its
    /// command (resistive load, P ~ V^2) when both are usable, else nominal.
    fn full_power_kw(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> f32 {
        let nominal = nominal_kw(ctx.cfg, ch);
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

    /// What restoring `ch` to full supply adds when its load draws (kW):
    /// its full power (measured through its command, else nominal) times
    /// `1 - f^2` (resistive load at supply fraction `f`).
    fn restore_increase_kw(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> f32 {
        let f = self.supply.get(ch).get();
        (self.full_power_kw(ctx, ch) * (1.0 - f * f)).max(0.0)
    }

    fn restore_timing_ok(&self, ctx: &ShedContext<'_>) -> bool {
        let dwell = u64::from(ctx.cfg.restore_dwell_us);
        ctx.restore_allowed
            && ctx.margin_held_us >= dwell
            && since(ctx.mono_us, self.last_restore) >= dwell
            && since(ctx.mono_us, self.last_shed) >= dwell
    }

    /// Whether the high-frequency action has nothing left to fade: every
    /// sheddable channel is at its floor, or cannot be faded (off, tripped,
    /// failed), or draws under 10 % of its nominal power at its command (an
    /// idle de-icing zone). A channel of a degraded card is assumed to draw.
    pub(crate) fn exhausted(&self, ctx: &ShedContext<'_>) -> bool {
        ctx.cfg.priority.iter().all(|ch| {
            let cmd = self.supply.get(ch);
            if cmd <= floor_of(ctx.cfg, ch) {
                return true;
            }
            if !ctx.health.of_card(ch.channel().card()).is_ok() {
                return false;
            }
            let m = ctx.inputs.load(ch.channel());
            let f = cmd.get();
            !m.state.follows_command() || m.power_kw < 0.1 * nominal_kw(ctx.cfg, ch) * f * f
        })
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
                self.supply.get(ch) > floor_of(ctx.cfg, ch)
                    && Self::can_shed(ctx, ch)
                    && self.dwell_ok(ctx, ch)
            });
            if let Some(ch) = next
                && self.change(ctx, log, ch, floor_of(ctx.cfg, ch))
            {
                self.last_shed = Some(ctx.mono_us);
            }
        } else if self.restore_timing_ok(ctx) {
            // Paper 3.2: the loads are re-energised when the reduction is
            // enough to restore them: a channel only if its estimated
            // increase keeps the total under `threshold - hysteresis`.
            let room = ctx.limit_kw - ctx.cfg.hysteresis_kw - ctx.predicted_kw;
            let next = ctx.cfg.priority.iter().rev().find(|&ch| {
                self.supply.get(ch) < SupplyFraction::FULL
                    && self.dwell_ok(ctx, ch)
                    && self.restore_increase_kw(ctx, ch) <= room
            });
            if let Some(ch) = next
                && self.change(ctx, log, ch, SupplyFraction::FULL)
            {
                self.last_restore = Some(ctx.mono_us);
            }
        }
    }

    /// Whether `ch` is idle: commanded above its floor but off, or drawing
    /// under 10 % of its nominal power at its command, on a healthy card. Its
    /// system may switch it on at any time: a step of up to its nominal power.
    fn idle(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> bool {
        let cmd = self.supply.get(ch);
        if cmd <= floor_of(ctx.cfg, ch) || !ctx.health.of_card(ch.channel().card()).is_ok() {
            return false;
        }
        let m = ctx.inputs.load(ch.channel());
        let f = cmd.get();
        match m.state {
            SspcState::Off => true,
            SspcState::On | SspcState::Faded => m.power_kw < 0.1 * nominal_kw(ctx.cfg, ch) * f * f,
            _ => false,
        }
    }

    /// What idle channels could add in one step (kW), as `(whole, running)`:
    /// - `whole`: a card whose sheddable channels are all idle (or at their
    ///   floor with nothing drawn) is a system that is off, and it switches on
    ///   as a whole (IPS enabling: parting strips and a zone at once): the sum
    ///   of its idle channels;
    /// - `running`: on a card that runs, one idle channel may switch on (a
    ///   de-icing zone added when the icing gets worse): the largest one.
    ///
    /// At the present commands and nominal powers; `(0, 0)` when the
    /// switch-on guard is off.
    fn switch_on_steps_kw(&self, ctx: &ShedContext<'_>) -> (f32, f32) {
        if !ctx.cfg.predictive.switch_on_guard {
            return (0.0, 0.0);
        }
        let mut whole = 0.0;
        let mut running: f32 = 0.0;
        for card in [SspcCard::Cab, SspcCard::Ips] {
            let mut any = false;
            let mut all_idle = true;
            let mut sum = 0.0;
            let mut max: f32 = 0.0;
            for ch in ctx
                .cfg
                .priority
                .iter()
                .filter(|ch| ch.channel().card() == card)
            {
                any = true;
                if self.idle(ctx, ch) || self.idle_at_floor(ctx, ch) {
                    // Pre-faded or not, it switches on at its command.
                    let f = self.supply.get(ch).get();
                    let step = nominal_kw(ctx.cfg, ch) * f * f;
                    sum += step;
                    max = max.max(step);
                } else {
                    all_idle = false;
                }
            }
            if any && all_idle {
                whole += sum;
            } else {
                running = running.max(max);
            }
        }
        (whole, running)
    }

    /// What idle systems that are off would add when they switch on (kW).
    pub(crate) fn pending_switch_on_kw(&self, ctx: &ShedContext<'_>) -> f32 {
        self.switch_on_steps_kw(ctx).0
    }

    /// What one idle channel of a running system could add (kW).
    pub(crate) fn running_switch_on_kw(&self, ctx: &ShedContext<'_>) -> f32 {
        self.switch_on_steps_kw(ctx).1
    }

    /// Whether the switch-on guard wants an idle channel pre-faded: a system
    /// that is off would take the total over `threshold - target_margin` on
    /// switching on, or one more channel of a running system would take it
    /// over `threshold + step_allowance`.
    fn guard_wanted(&self, ctx: &ShedContext<'_>) -> bool {
        let cfg = ctx.cfg;
        let (whole, running) = self.switch_on_steps_kw(ctx);
        let p = ctx.power_kw;
        p + whole > ctx.limit_kw - cfg.predictive.target_margin_kw
            || p + whole + running > ctx.limit_kw + cfg.predictive.step_allowance_kw
    }

    /// Channels below full supply that draw power now (not idle): those a
    /// shed costs, which the ECS reduction should make room for. Channels
    /// pre-faded by the switch-on guard while their system is off do not count.
    pub(crate) fn active_shed_count(&self, ctx: &ShedContext<'_>) -> u8 {
        let n = SheddableChannel::ALL
            .iter()
            .filter(|&&ch| {
                self.supply.get(ch) < SupplyFraction::FULL
                    && !self.idle(ctx, ch)
                    && !self.idle_at_floor(ctx, ch)
            })
            .count();
        u8::try_from(n).unwrap_or(u8::MAX)
    }

    /// Whether `ch` sits at a floor above 0 (IPS: 50 %) drawing nothing (off,
    /// or under 10 % of its nominal power there): part of a system that is off.
    fn idle_at_floor(&self, ctx: &ShedContext<'_>, ch: SheddableChannel) -> bool {
        let cmd = self.supply.get(ch);
        // At a floor of 0 (A, B, C) a channel draws nothing because it is
        // off: that says nothing about its system.
        if cmd > floor_of(ctx.cfg, ch)
            || cmd.get() <= 0.05
            || !ctx.health.of_card(ch.channel().card()).is_ok()
        {
            return false;
        }
        let m = ctx.inputs.load(ch.channel());
        let f = cmd.get();
        match m.state {
            SspcState::Off => true,
            SspcState::On | SspcState::Faded => m.power_kw < 0.1 * nominal_kw(ctx.cfg, ch) * f * f,
            _ => false,
        }
    }

    /// The predictive high-frequency action:
    /// 1. predicted power above `threshold - target_margin`: shed the
    ///    estimated excess plus the shed band in one action, whole channels
    ///    first in priority order, the last one partially (quantised);
    /// 2. else, switch-on guard: pre-fade idle channels whose switch-on would
    ///    cross `threshold - target_margin` (a system that is off) or
    ///    `threshold + step_allowance` (one more channel of a running system);
    /// 3. else, once the margin has held for the restore dwell, restore one
    ///    channel (drawing ones first, reverse priority), if it fits under
    ///    `threshold - hysteresis` after the pending switch-ons.
    pub(crate) fn step_predictive(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog) {
        let cfg = ctx.cfg;
        let limit = ctx.limit_kw - cfg.predictive.target_margin_kw;
        let shed_timing_ok = since(ctx.mono_us, self.last_shed) >= u64::from(cfg.shed_step_us);
        let excess = ctx.predicted_kw - limit;
        if ctx.shed_wanted || excess > 0.0 {
            if shed_timing_ok && excess > 0.0 {
                self.shed_excess(ctx, log, excess + cfg.predictive.shed_band_kw);
            }
            return;
        }
        let guard_can_act = cfg.priority.iter().any(|ch| self.idle(ctx, ch));
        if guard_can_act && self.guard_wanted(ctx) {
            // Only a condition that holds: a transient (an actuator peak)
            // passes before any system switches on.
            let since_wanted = since(ctx.mono_us, self.guard_since.or(Some(ctx.mono_us)));
            self.guard_since = self.guard_since.or(Some(ctx.mono_us));
            if shed_timing_ok && since_wanted >= u64::from(cfg.predictive.guard_persist_us) {
                self.guard_idle(ctx, log);
            }
            return;
        }
        self.guard_since = None;
        if self.restore_timing_ok(ctx) {
            self.restore_within(ctx, log, self.predictive_headroom_kw(ctx));
        }
    }

    fn shed_excess(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog, amount: f32) {
        let cfg = ctx.cfg;
        let step = cfg.predictive.fraction_step;
        let mut need = amount;
        let mut acted = false;
        for ch in cfg.priority.iter() {
            if need <= 0.0 {
                break;
            }
            let cmd = self.supply.get(ch).get();
            let floor = floor_of(cfg, ch).get();
            if cmd <= floor
                || !Self::can_shed(ctx, ch)
                || self.idle(ctx, ch)
                || !self.dwell_ok(ctx, ch)
            {
                continue;
            }
            let full = self.full_power_kw(ctx, ch);
            let now_kw = full * cmd * cmd;
            let avail = now_kw - full * floor * floor;
            if !(avail > 0.0) {
                continue;
            }
            let to = if avail <= need || full < cfg.predictive.partial_min_kw {
                floor
            } else {
                // P(f) = full * f^2: the fraction that removes `need`,
                // quantised down so that at least `need` goes.
                let f = sqrt((now_kw - need) / full);
                quantise_down(f, step).min(cmd - step).max(floor)
            };
            let saved = now_kw - full * to * to;
            if self.change(ctx, log, ch, SupplyFraction::saturating(to)) {
                acted = true;
                need -= saved;
            }
        }
        // Still short: the measurements may be wrong (a total that the
        // channels do not explain). Assume the worst: the idle channels draw
        // (or are about to draw) their nominal power, fade them too.
        for ch in cfg.priority.iter() {
            if need <= 0.0 {
                break;
            }
            if self.idle(ctx, ch) && self.dwell_ok(ctx, ch) {
                let cmd = self.supply.get(ch).get();
                let floor = floor_of(cfg, ch).get();
                let saved = nominal_kw(cfg, ch) * (cmd * cmd - floor * floor);
                if self.change(ctx, log, ch, floor_of(ctx.cfg, ch)) {
                    acted = true;
                    need -= saved;
                }
            }
        }
        if acted {
            self.last_shed = Some(ctx.mono_us);
        }
    }

    fn guard_idle(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog) {
        let mut acted = false;
        for ch in ctx.cfg.priority.iter() {
            if !self.guard_wanted(ctx) {
                break;
            }
            if self.idle(ctx, ch)
                && self.dwell_ok(ctx, ch)
                && self.change(ctx, log, ch, floor_of(ctx.cfg, ch))
            {
                acted = true;
            }
        }
        if acted {
            self.last_shed = Some(ctx.mono_us);
        }
    }

    /// The next restore of the predictive strategy within `headroom` (kW).
    /// First the channels that draw, in reverse priority order: the first one
    /// below full supply goes back to full if its estimated increase fits (a
    /// drawing channel that does not fit stops the search: no lower-priority
    /// load goes before it). Then, once the ECS is back at FULL, the idle ones
    /// (their system is off: nothing is lost while they wait), in reverse
    /// priority order, any that fits.
    /// A restore must also leave the switch-on guard content, or it would be
    /// undone at once. Restores are whole: a partial one would cost a
    /// switching per fraction step, and the ECS reduction is what makes room.
    fn restore_plan(
        &self,
        ctx: &ShedContext<'_>,
        headroom: f32,
        check_dwell: bool,
    ) -> Option<(SheddableChannel, f32)> {
        if !(headroom > 0.0) {
            return None;
        }
        let cfg = ctx.cfg;
        let fits = |ch: SheddableChannel, idle: bool| -> bool {
            let cmd = self.supply.get(ch).get();
            let full = if idle || cmd <= 0.05 {
                nominal_kw(cfg, ch)
            } else {
                self.full_power_kw(ctx, ch).max(0.0)
            };
            if full * (1.0 - cmd * cmd) > headroom {
                return false;
            }
            let mut trial = self.clone();
            trial.supply.set(ch, SupplyFraction::FULL);
            !trial.guard_wanted(ctx)
        };
        let below_full = |ch: &SheddableChannel| self.supply.get(*ch) < SupplyFraction::FULL;
        let is_idle = |ch: SheddableChannel| self.idle(ctx, ch) || self.idle_at_floor(ctx, ch);
        let dwell_ok = |ch: SheddableChannel| !check_dwell || self.dwell_ok(ctx, ch);
        if let Some(ch) = cfg
            .priority
            .iter()
            .rev()
            .filter(below_full)
            .find(|&ch| !is_idle(ch))
        {
            return (dwell_ok(ch) && fits(ch, false)).then_some((ch, 1.0));
        }
        if !ctx.ecs_at_full {
            return None;
        }
        cfg.priority
            .iter()
            .rev()
            .filter(below_full)
            .find(|&ch| dwell_ok(ch) && fits(ch, true))
            .map(|ch| (ch, 1.0))
    }

    fn predictive_headroom_kw(&self, ctx: &ShedContext<'_>) -> f32 {
        let cfg = ctx.cfg;
        ctx.limit_kw
            - cfg.hysteresis_kw
            - cfg.predictive.restore_reserve_kw
            - ctx.predicted_kw
            - self.pending_switch_on_kw(ctx)
    }

    /// Whether the predictive strategy could restore something now (timing
    /// aside): if not, loads stay shed and the ECS must make room.
    pub(crate) fn predictive_restore_possible(&self, ctx: &ShedContext<'_>) -> bool {
        !ctx.shed_wanted
            && self
                .restore_plan(ctx, self.predictive_headroom_kw(ctx), false)
                .is_some()
    }

    fn restore_within(&mut self, ctx: &ShedContext<'_>, log: &mut EventLog, headroom: f32) {
        if let Some((ch, to)) = self.restore_plan(ctx, headroom, true)
            && self.change(ctx, log, ch, SupplyFraction::saturating(to))
        {
            self.last_restore = Some(ctx.mono_us);
        }
    }
}

/// The lowest supply the EMS commands on `ch`: the channel's own floor (off,
/// or 50 % for IPS), raised for IPS to the configured `ips_min_fraction`.
fn floor_of(cfg: &EmsConfig, ch: SheddableChannel) -> SupplyFraction {
    let own = ch.floor();
    if ch.is_ips() {
        let cfg_floor = SupplyFraction::saturating(cfg.ips_min_fraction);
        if cfg_floor > own { cfg_floor } else { own }
    } else {
        own
    }
}

fn nominal_kw(cfg: &EmsConfig, ch: SheddableChannel) -> f32 {
    cfg.nominal_kw.get(ch.index()).copied().unwrap_or(0.0)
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
