//! The two nodes and the bus between them in one process: `aea simulate --ems on`.

use crate::CanFrame;
use crate::ems_io::{EmsCanRx, EmsCanTx, EmsRxStats};
use crate::plant_faults::{PlantFaultStats, PlantFaults};
use crate::plant_io::{CommandRxStats, PlantCanRx, PlantCanTx, PlantContext};
use aea_can::hub::faults::{FAULT_CMD_ID, FaultCmd};
use ems_firmware::{ConfigValidateError, Ems, EmsConfig, EmsOutputs, Strategy};
use plant_emulator::ports::{Commands, Controller, Measurements};

/// The EMS board: the firmware behind its CAN receive/transmit stages.
pub struct EmsNode {
    ems: Ems,
    rx: EmsCanRx,
    tx: EmsCanTx,
    control_period_us: u64,
    outputs: EmsOutputs,
    boot: Boot,
}

/// The board's start: it listens before it commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Boot {
    /// Nothing seen yet.
    Cold,
    /// Listening since this board time.
    Listening(u64),
    /// Running the control task.
    Running,
}

/// Why the EMS node could not be set up from a scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum EmsNodeCreateError {
    /// `ems.strategy` is not one of the known strategies.
    UnknownStrategy(String),
    /// The control period is zero or not a whole number of 1 ms frames.
    BadControlPeriod(u64),
    /// The firmware rejected the configuration.
    Config(ConfigValidateError),
}

impl std::fmt::Display for EmsNodeCreateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnknownStrategy(s) => write!(
                f,
                "field `ems.strategy`: expected \"paper\" or \"predictive\", got {s:?}"
            ),
            Self::BadControlPeriod(p) => write!(
                f,
                "control period {p} us: expected a positive multiple of 1000 us"
            ),
            Self::Config(e) => write!(f, "EMS configuration rejected by the firmware: {e:?}"),
        }
    }
}

/// The firmware configuration of a scenario's `[ems]` table (and an optional strategy
/// override, so both strategies can be compared on the same scenario).
/// `generator_rating_kw` is the maximum continuous rating of one generator
/// (`epgs.rating_kw`): aircraft configuration data, with which `threshold_kw` states
/// the fraction of the available power the limit keeps to (`[ems] limit`).
pub fn firmware_config(
    ems: &plant_emulator::scenario::EmsConfig,
    generator_rating_kw: f64,
    strategy_override: Option<&str>,
) -> Result<EmsConfig, EmsNodeCreateError> {
    let name = strategy_override.unwrap_or(&ems.strategy);
    let strategy = match name {
        "paper" => Strategy::PaperThreshold,
        "predictive" => Strategy::Predictive,
        other => return Err(EmsNodeCreateError::UnknownStrategy(other.to_string())),
    };
    let mut cfg = EmsConfig::with_strategy(strategy);
    cfg.threshold_kw = ems.threshold_kw as f32;
    cfg.limit_rule = match ems.limit {
        plant_emulator::scenario::LimitKind::Fixed => ems_firmware::LimitRule::Fixed,
        plant_emulator::scenario::LimitKind::Available => {
            ems_firmware::LimitRule::FractionOfAvailable {
                fraction: (ems.threshold_kw / generator_rating_kw) as f32,
            }
        }
    };
    if ems.restore_hysteresis_kw > 0.0 {
        cfg.hysteresis_kw = ems.restore_hysteresis_kw as f32;
    }
    cfg.validate().map_err(EmsNodeCreateError::Config)?;
    Ok(cfg)
}

impl EmsNode {
    /// The default control period of the firmware runner (issue: 10 ms).
    pub const DEFAULT_CONTROL_PERIOD_US: u64 = 10_000;

    /// A board running `cfg` every `control_period_us`.
    pub fn new(cfg: EmsConfig, control_period_us: u64) -> Result<Self, EmsNodeCreateError> {
        if control_period_us == 0 || !control_period_us.is_multiple_of(1000) {
            return Err(EmsNodeCreateError::BadControlPeriod(control_period_us));
        }
        let ems = Ems::new(cfg).map_err(EmsNodeCreateError::Config)?;
        let outputs = *ems.outputs();
        Ok(Self {
            ems,
            rx: EmsCanRx::new(),
            tx: EmsCanTx::new(),
            control_period_us,
            outputs,
            boot: Boot::Cold,
        })
    }

    /// A sample of the analog channel (every plant frame).
    pub fn on_analog(&mut self, sample_time_us: u64, current_a: f32, voltage_v: f32) {
        self.rx.on_analog(sample_time_us, current_a, voltage_v);
    }

    /// A frame from the bus, arriving at board time `now_us`.
    pub fn on_frame(&mut self, now_us: u64, f: &CanFrame) {
        self.rx.on_frame(now_us, f);
    }

    /// A frame from the bus that arrived at `t_us` (its bus timestamp, us), handled at
    /// board time `now_us`.
    pub fn on_frame_at(&mut self, now_us: u64, t_us: u64, f: &CanFrame) {
        self.rx.on_frame_at(now_us, t_us, f);
    }

    /// How long a starting board waits for the bus state before it runs degraded.
    pub const BOOT_TIMEOUT_US: u64 = 500_000;

    /// Board time `now_us` (a whole ms): runs the control task when a control period
    /// starts, and appends the frames due now.
    ///
    /// A starting (or restarted) board first listens: it sends nothing and runs no
    /// control until every input message has been received once, so it resynchronises
    /// with the bus state instead of shedding on inputs it has not seen yet (the SSPCs
    /// keep their last commands meanwhile). After [`Self::BOOT_TIMEOUT_US`] without a full
    /// set it starts anyway and the firmware's degraded-input handling takes over.
    pub fn tick(&mut self, now_us: u64, out: &mut Vec<CanFrame>) {
        match self.boot {
            Boot::Running => {}
            Boot::Cold | Boot::Listening(_) => {
                let since = match self.boot {
                    Boot::Listening(t) => t,
                    _ => now_us,
                };
                if self.rx.all_inputs_seen()
                    || now_us.saturating_sub(since) >= Self::BOOT_TIMEOUT_US
                {
                    self.boot = Boot::Running;
                } else {
                    self.boot = Boot::Listening(since);
                    return;
                }
            }
        }
        if now_us.is_multiple_of(self.control_period_us) {
            let inputs = *self.rx.inputs(now_us);
            self.outputs = self.ems.step(now_us, &inputs);
        }
        self.tx.frames_due(now_us, &self.outputs, out);
    }

    /// The latest outputs of the control task.
    pub fn outputs(&self) -> &EmsOutputs {
        &self.outputs
    }

    /// The firmware (for its event log).
    pub fn firmware(&self) -> &Ems {
        &self.ems
    }

    /// What the receive side saw.
    pub fn rx_stats(&self) -> EmsRxStats {
        self.rx.stats()
    }
}

/// The plant's CAN nodes: frames out from the measurements, commands in, and the
/// plant faults that test equipment inserts at the nodes ([`PlantFaults`]).
pub struct PlantNode {
    tx: PlantCanTx,
    rx: PlantCanRx,
    faults: PlantFaults,
}

impl PlantNode {
    /// The plant's nodes for an aircraft in `ctx`.
    pub fn new(ctx: PlantContext) -> Self {
        Self {
            tx: PlantCanTx::new(ctx),
            rx: PlantCanRx::new(),
            faults: PlantFaults::new(),
        }
    }

    /// Appends the frames due at frame `k` (as the faulted sensors and cards report
    /// `m`), then the acknowledgements of fault commands.
    pub fn publish(&mut self, k: u64, m: &Measurements, out: &mut Vec<CanFrame>) {
        self.tx.report_rx_stats(self.rx.stats());
        if self.faults.any_active() {
            let faulted = self.faults.apply_measurements(k, m);
            self.tx.frames_due(k, &faulted, out);
        } else {
            self.tx.frames_due(k, m, out);
        }
        self.faults.take_acks(out);
    }

    /// A frame from the bus, arriving at frame `k` (`k` ms).
    pub fn receive(&mut self, k: u64, f: &CanFrame) {
        self.receive_at(k, k * 1000, f);
    }

    /// A frame from the bus handled at frame `k` that arrived at `t_us` (its bus
    /// timestamp, us: the command receivers judge its timing on it).
    pub fn receive_at(&mut self, k: u64, t_us: u64, f: &CanFrame) {
        if !f.id().is_extended() && f.id().raw() == FAULT_CMD_ID {
            if let Some(cmd) = FaultCmd::parse(f.data()) {
                self.faults.command(k, &cmd);
            }
            return;
        }
        self.rx.on_frame_at(k, t_us, f);
    }

    /// The commands the SSPCs and the ECS apply for frame `k` (a stuck SSPC or an ECS
    /// that cannot reduce overrides them).
    pub fn commands(&mut self, k: u64) -> Commands {
        let c = self.rx.commands(k);
        if self.faults.any_active() {
            self.faults.apply_commands(k, c)
        } else {
            c
        }
    }

    /// The physical faults for frame `k` (`Plant::set_disturbances`): the healthy
    /// plant when no fault is in force.
    pub fn disturbances(&mut self, k: u64) -> plant_emulator::ports::Disturbances {
        if self.faults.any_active() {
            self.faults.disturbances(k)
        } else {
            plant_emulator::ports::Disturbances::default()
        }
    }

    /// What the plant's fault layer saw.
    pub fn fault_stats(&self) -> PlantFaultStats {
        self.faults.stats()
    }

    /// What the command receivers saw.
    pub fn rx_stats(&self) -> CommandRxStats {
        self.rx.stats()
    }
}

/// Both nodes and an in-process bus, as the plant engine's controller.
pub struct InProcessRig {
    plant: PlantNode,
    ems: EmsNode,
    bus: Vec<CanFrame>,
    frames: u64,
}

impl InProcessRig {
    /// The rig for a plant context and a firmware node.
    pub fn new(ctx: PlantContext, ems: EmsNode) -> Self {
        Self {
            plant: PlantNode::new(ctx),
            ems,
            bus: Vec::with_capacity(64),
            frames: 0,
        }
    }

    /// The EMS node.
    pub fn ems(&self) -> &EmsNode {
        &self.ems
    }

    /// The plant's nodes.
    pub fn plant(&self) -> &PlantNode {
        &self.plant
    }

    /// Frames carried by the in-process bus so far.
    pub fn frames_carried(&self) -> u64 {
        self.frames
    }
}

impl Controller for InProcessRig {
    fn on_frame(&mut self, frame: u64, _t_s: f64, meas: &Measurements, cmd: &mut Commands) {
        let now_us = frame * 1000;
        self.bus.clear();
        self.plant.publish(frame, meas, &mut self.bus);
        self.ems
            .on_analog(now_us, meas.gen_current_a as f32, meas.gen_voltage_v as f32);
        for f in &self.bus {
            self.ems.on_frame(now_us, f);
        }
        self.frames += self.bus.len() as u64;
        self.bus.clear();
        self.ems.tick(now_us, &mut self.bus);
        for f in &self.bus {
            self.plant.receive(frame, f);
        }
        self.frames += self.bus.len() as u64;
        *cmd = self.plant.commands(frame);
    }
}
