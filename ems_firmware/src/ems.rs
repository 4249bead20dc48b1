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
        let overload = est.power_kw > cfg.threshold_kw || projected > cfg.threshold_kw;
        let (predicted_kw, shed_wanted) = match cfg.strategy {
            Strategy::PaperThreshold => (projected, overload),
            Strategy::Predictive => {
                let h = cfg.predictive.horizon_us as f32 * 1e-6;
                let pred = est.power_kw + rising * h;
                let target = cfg.threshold_kw - cfg.predictive.target_margin_kw;
                (pred, overload || pred > target)
            }
        };
        let margin = predicted_kw < cfg.threshold_kw - cfg.hysteresis_kw && !shed_wanted;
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
            shed_wanted,
            margin_held_us,
            restore_allowed,
        };
        let (pending_kw, restore_possible, active_shed) = match cfg.strategy {
            Strategy::PaperThreshold => {
                self.shedder.step_paper(&shed_ctx, &mut self.log);
                // The paper lowers the ECS for as long as loads stay shed.
                (0.0, false, self.shedder.supply().shed_count())
            }
            Strategy::Predictive => {
                self.shedder.step_predictive(&shed_ctx, &mut self.log);
                (
                    self.shedder.pending_switch_on_kw(&shed_ctx),
                    margin && self.shedder.predictive_restore_possible(&shed_ctx),
                    self.shedder.active_shed_count(&shed_ctx),
                )
            }
        };
        let supply = self.shedder.supply();
        let shed_count = supply.shed_count();

        // Stage 3: low-frequency action.
        let ecs_ctx = EcsContext {
            cfg,
            inputs,
            health: &health,
            mono_us,
            now_us,
            predicted_kw,
            pending_kw,
            pressure: shed_wanted || (active_shed > 0 && !restore_possible),
            shed_count,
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
        } else if shed_count > 0 || ecs_mode > crate::EcsMode::Full {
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
