//! Stage 3 of a step: the low-frequency action, the ECS mode command.
//!
//! - Forced: if the ECS reports a `min_mode_allowed` of higher power than
//!   the command, the command rises to it at once (the ECS's limit beats the
//!   dwell: the command is never below what the ECS says it can do).
//! - Lower one step when the pressure (overload, or loads shed without
//!   restore margin) has persisted for `ecs_persist_us`, the last change is
//!   `ecs_dwell_us` old, the ECS runs the commanded mode (the previous step
//!   has taken effect), neither flag is set, and the next mode is allowed;
//!   below `ecs_comfort_floor` only when an overload has persisted
//!   `ecs_persist_us` with the high-frequency action exhausted.
//! - Raise one step when nothing is shed, the margin has held for
//!   `ecs_raise_dwell_us`, the last restore is a restore dwell old, the last
//!   change is `ecs_dwell_us` old; the predictive strategy also requires the
//!   expected increase of the next mode to fit under `threshold -
//!   hysteresis` with its reserve, and a switch-on after it to stay within
//!   `threshold + step_allowance`.
//! - ECS group degraded: the command is frozen (no flags to respect).

use crate::channels::EcsMode;
use crate::config::{EmsConfig, Strategy};
use crate::events::{EventKind, EventLog};
use crate::inputs::EmsInputs;
use crate::monitor::since;
use crate::outputs::GroupHealth;

/// What one step of the low-frequency action sees.
pub(crate) struct EcsContext<'a> {
    pub cfg: &'a EmsConfig,
    pub inputs: &'a EmsInputs,
    pub health: &'a GroupHealth,
    pub mono_us: u64,
    pub now_us: u64,
    /// Predicted power over the strategy's horizon (kW).
    pub predicted_kw: f32,
    /// The limit on the total power in force (kW; [`EmsConfig::limit`]).
    pub limit_kw: f32,
    /// What idle systems that are off would add on switching on (kW; predictive only).
    pub pending_kw: f32,
    /// What one more channel of a running system could add (kW; predictive only).
    pub running_step_kw: f32,
    /// Overload, or loads shed without margin to restore them.
    pub pressure: bool,
    /// Overload now (measured or predicted).
    pub overload: bool,
    /// The high-frequency action has nothing left to fade.
    pub hf_exhausted: bool,
    /// Number of channels below full supply that block a raise (paper: all;
    /// predictive: those that draw, not idle channels the guard pre-faded).
    pub shed_count: u8,
    /// How long the restore margin has held (0 if it does not hold now).
    pub margin_held_us: u64,
    /// Monotonic time of the last restore action.
    pub last_restore: Option<u64>,
    /// Raising is allowed (all inputs healthy, generator on line).
    pub restore_allowed: bool,
}

/// The ECS mode command and its timing.
#[derive(Debug, Clone, Default)]
pub(crate) struct EcsControl {
    cmd: EcsMode,
    last_change: Option<u64>,
    pressure_since: Option<u64>,
    /// Since when the overload has lasted with the high-frequency action exhausted.
    exhausted_since: Option<u64>,
    changes: u32,
}

impl EcsControl {
    pub(crate) fn command(&self) -> EcsMode {
        self.cmd
    }

    pub(crate) fn changes(&self) -> u32 {
        self.changes
    }

    fn set(&mut self, ctx: &EcsContext<'_>, log: &mut EventLog, to: EcsMode, kind: EventKind) {
        self.cmd = to;
        self.last_change = Some(ctx.mono_us);
        self.changes = self.changes.saturating_add(1);
        log.push(ctx.now_us, kind);
    }

    /// The expected power increase of raising the ECS from `from` to `to`:
    /// the cap of the new mode minus what the ECS draws now, at most the
    /// difference of the two caps (kW).
    fn expected_increase_kw(ctx: &EcsContext<'_>, from: EcsMode, to: EcsMode) -> f32 {
        let caps = &ctx.cfg.ecs_mode_cap_kw;
        let cap_to = caps.get(to.index()).copied().unwrap_or(0.0);
        let cap_from = caps.get(from.index()).copied().unwrap_or(0.0);
        let step = (cap_to - cap_from).max(0.0);
        if ctx.health.ecs.is_ok() {
            (cap_to - ctx.inputs.ecs.power_kw).clamp(0.0, step)
        } else {
            step
        }
    }

    pub(crate) fn step(&mut self, ctx: &EcsContext<'_>, log: &mut EventLog) {
        let cfg = ctx.cfg;
        self.pressure_since = if ctx.pressure {
            self.pressure_since.or(Some(ctx.mono_us))
        } else {
            None
        };
        self.exhausted_since = if ctx.overload && ctx.hf_exhausted {
            self.exhausted_since.or(Some(ctx.mono_us))
        } else {
            None
        };
        if !ctx.health.ecs.is_ok() {
            return; // frozen: the flags cannot be read
        }
        let ecs = &ctx.inputs.ecs;
        if self.cmd > ecs.min_mode_allowed {
            self.set(
                ctx,
                log,
                ecs.min_mode_allowed,
                EventKind::EcsForced(ecs.min_mode_allowed),
            );
            return;
        }
        let dwell_ok = since(ctx.mono_us, self.last_change) >= u64::from(cfg.ecs_dwell_us);
        if !dwell_ok {
            return;
        }
        let persisted = self
            .pressure_since
            .is_some_and(|t| ctx.mono_us.saturating_sub(t) >= u64::from(cfg.ecs_persist_us));
        if persisted && !ecs.stall_margin_low && !ecs.cabin_temp_oor && ecs.actual_mode == self.cmd
        {
            // Below the comfort floor only for an overload the loads cannot
            // cover, persisting (an actuator transient does not count).
            let beyond_ok = self
                .exhausted_since
                .is_some_and(|t| ctx.mono_us.saturating_sub(t) >= u64::from(cfg.ecs_persist_us));
            if let Some(next) = self
                .cmd
                .lower()
                .filter(|m| *m <= ecs.min_mode_allowed)
                .filter(|m| *m <= cfg.ecs_comfort_floor || beyond_ok)
            {
                self.set(ctx, log, next, EventKind::EcsLower(next));
                // The pressure must persist again before the next step.
                self.pressure_since = Some(ctx.mono_us);
            }
            return;
        }
        let raise_ok = ctx.restore_allowed
            && !ctx.pressure
            && ctx.shed_count == 0
            && ctx.margin_held_us >= u64::from(cfg.ecs_raise_dwell_us)
            && since(ctx.mono_us, ctx.last_restore) >= u64::from(cfg.restore_dwell_us);
        if !raise_ok {
            return;
        }
        if let Some(prev) = self.cmd.raise() {
            let fits = match cfg.strategy {
                Strategy::PaperThreshold => true,
                Strategy::Predictive => {
                    // The raise itself fits under the restore level with a
                    // reserve, and a switch-on after it stays within the
                    // step allowance (the guard's own limit).
                    let after = ctx.predicted_kw + Self::expected_increase_kw(ctx, self.cmd, prev);
                    after + cfg.predictive.raise_reserve_kw <= ctx.limit_kw - cfg.hysteresis_kw
                        && after + ctx.pending_kw + ctx.running_step_kw
                            <= ctx.limit_kw + cfg.predictive.step_allowance_kw
                }
            };
            if fits {
                self.set(ctx, log, prev, EventKind::EcsRaise(prev));
            }
        }
    }
}
