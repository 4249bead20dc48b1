//! External model slots: a co-simulation unit (an FMU, in practice) put into the plant
//! in place of one system model or beside them, as a scenario's `[[fmu]]` block says.
//!
//! The plant knows nothing of FMI: it holds one [`ExternalModel`] per block, hands it
//! the plant signals it asked for every `step_s`, and puts the power it returns on
//! its SSPC channel, where it is switched, protected and measured like the built-in
//! load (it is a constant-power part of that channel, drawn only while the SSPC
//! supplies it). A replaced system's built-in model is not stepped. The host that
//! loads FMUs (`tools/aea-fmi-host`) implements [`ExternalHost`].
//!
//! ```
//! use plant_emulator::external::{ExternalModel, ExternalStepError};
//! /// A 1 kW load at full supply voltage, resistive.
//! struct Heater;
//! impl ExternalModel for Heater {
//!     fn do_step(&mut self, _t_s: f64, _h_s: f64, u: &[f64], y: &mut [f64])
//!         -> Result<(), ExternalStepError> {
//!         y[0] = 1e3 * (u[0] / 270.0).powi(2);
//!         Ok(())
//!     }
//! }
//! let mut y = [0.0];
//! Heater.do_step(0.0, 0.01, &[270.0], &mut y)?;
//! assert_eq!(y[0], 1e3);
//! # Ok::<(), ExternalStepError>(())
//! ```

use crate::engine::FRAME_S;
use crate::ports::{N_CHANNELS, ch};
use crate::scenario::ScenarioLoadError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A plant signal an external model may read (`[fmu.inputs]`: FMU variable = signal).
/// Values are those at the end of the last frame, in the units of their names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantSignal {
    /// Output voltage of the block's SSPC channel (supply fraction x bus voltage), V.
    ChannelVoltageV,
    /// Actual supply fraction of the block's SSPC channel, 0..1.
    ChannelSupplyFraction,
    /// Bus (DC link) voltage, V.
    BusVoltageV,
    /// ECS operative mode commanded by the EMS, 0 (FULL) ..= 4 (MIN).
    EcsModeCmd,
    /// Outlet temperature target of the cabin temperature controller, degC.
    EcsTargetTempC,
    /// Mean passenger-cabin air temperature, degC.
    CabinTempC,
    /// Cabin temperature reference, degC.
    CabinTempRefC,
    /// Outside air temperature, K.
    OatK,
    /// Pressure altitude, m.
    AltitudeM,
    /// True air speed, m/s.
    TasMps,
}

impl PlantSignal {
    /// Every signal with its scenario name.
    pub const ALL: [(&'static str, PlantSignal); 10] = [
        ("channel_voltage_v", PlantSignal::ChannelVoltageV),
        (
            "channel_supply_fraction",
            PlantSignal::ChannelSupplyFraction,
        ),
        ("bus_voltage_v", PlantSignal::BusVoltageV),
        ("ecs_mode_cmd", PlantSignal::EcsModeCmd),
        ("ecs_target_temp_c", PlantSignal::EcsTargetTempC),
        ("cabin_temp_c", PlantSignal::CabinTempC),
        ("cabin_temp_ref_c", PlantSignal::CabinTempRefC),
        ("oat_k", PlantSignal::OatK),
        ("altitude_m", PlantSignal::AltitudeM),
        ("tas_mps", PlantSignal::TasMps),
    ];

    /// The signal of a scenario name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == s).map(|(_, v)| *v)
    }
}

/// A plant port an external model writes (`[fmu.outputs]`: FMU variable = port).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantPort {
    /// Electrical power the model draws from its SSPC channel, W (required, once).
    ChannelPowerW,
    /// With `replaces = "ecs"`: the supply air mass flow into the cabin, kg/s.
    EcsOutletMassFlowKgS,
    /// With `replaces = "ecs"`: the supply air temperature, degC.
    EcsOutletTempC,
}

impl PlantPort {
    /// Every port with its scenario name.
    pub const ALL: [(&'static str, PlantPort); 3] = [
        ("channel_power_w", PlantPort::ChannelPowerW),
        ("ecs_outlet_mass_flow_kg_s", PlantPort::EcsOutletMassFlowKgS),
        ("ecs_outlet_temp_c", PlantPort::EcsOutletTempC),
    ];

    /// The port of a scenario name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == s).map(|(_, v)| *v)
    }
}

/// The built-in system a block replaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replaces {
    /// None: the block is an extra load on its channel.
    None,
    /// The ECS (its channel must be `ecs`).
    Ecs,
}

/// A parameter value of `[fmu.parameters]`.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// A TOML float.
    Real(f64),
    /// A TOML integer.
    Integer(i64),
    /// A TOML boolean.
    Bool(bool),
    /// A TOML string.
    Str(String),
}

/// One `[[fmu]]` block of a scenario, checked against the plant (not against the FMU:
/// the host does that).
#[derive(Debug, Clone, PartialEq)]
pub struct FmuBlock {
    /// The `.fmu` file, resolved against the scenario's folder.
    pub path: PathBuf,
    /// What it replaces.
    pub replaces: Replaces,
    /// The SSPC channel that feeds it (index of docs/channels.md).
    pub channel: usize,
    /// Communication step, s (a multiple of the 1 ms frame).
    pub step_s: f64,
    /// Frames per communication step.
    pub step_frames: u64,
    /// FMU input variable and the plant signal it reads, in the order the model gets them.
    pub inputs: Vec<(String, PlantSignal)>,
    /// FMU output variable and the plant port it writes, in the order the model returns them.
    pub outputs: Vec<(String, PlantPort)>,
    /// FMU parameter and its value, set before initialisation.
    pub parameters: Vec<(String, ParamValue)>,
}

/// The channel index of a lower-case channel name of docs/channels.md.
pub fn channel_index(name: &str) -> Option<usize> {
    ch::NAMES
        .iter()
        .position(|n| n.to_ascii_lowercase() == name)
}

/// The channel names of docs/channels.md in lower case, comma-separated (for errors).
pub fn channel_names() -> String {
    ch::NAMES
        .iter()
        .map(|n| n.to_ascii_lowercase())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Why an external model's step failed (the model's own message, naming it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ExternalStepError {
    /// One line: the file, what failed, the model's message.
    pub message: String,
}

/// Why an external model could not be instantiated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ExternalInstantiateError {
    /// One line naming the file and, where one is at fault, the variable.
    pub message: String,
}

/// A co-simulation unit in a plant slot.
pub trait ExternalModel: Send {
    /// Sets `inputs` (in the block's input order), advances the unit from `t_s` by
    /// `h_s` and writes its outputs at `t_s + h_s` into `outputs` (in the block's output
    /// order). Must not allocate on success.
    fn do_step(
        &mut self,
        t_s: f64,
        h_s: f64,
        inputs: &[f64],
        outputs: &mut [f64],
    ) -> Result<(), ExternalStepError>;
}

/// What makes an [`ExternalModel`] of a block (the FMU host).
pub trait ExternalHost: Sync + std::fmt::Debug {
    /// Loads the unit of `block`, sets its parameters and its inputs (`inputs`, the
    /// plant signals at `start_s`, block input order), initialises it at `start_s` and
    /// returns it with its outputs after initialisation (block output order).
    fn instantiate(
        &self,
        block: &FmuBlock,
        start_s: f64,
        inputs: &[f64],
    ) -> Result<(Box<dyn ExternalModel>, Vec<f64>), ExternalInstantiateError>;
}

/// One slot of the plant: a block, its model and its buffers (allocated once).
pub(crate) struct Slot {
    pub(crate) block: FmuBlock,
    pub(crate) model: Option<Box<dyn ExternalModel>>,
    pub(crate) u: Vec<f64>,
    pub(crate) y: Vec<f64>,
    /// Outputs in force, by port: channel power W, outlet flow kg/s, outlet temp degC.
    pub(crate) power_w: f64,
    pub(crate) flow_kg_s: Option<f64>,
    pub(crate) t_out_c: Option<f64>,
    /// The model failed: its outputs are held, it is not stepped again.
    pub(crate) failed: bool,
    /// The frame the model was initialised at: communication points are every
    /// `step_frames` from there (the first `doStep` starts at the model's start time).
    pub(crate) start_frame: u64,
}

impl std::fmt::Debug for Slot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Slot")
            .field("block", &self.block)
            .field("attached", &self.model.is_some())
            .field("power_w", &self.power_w)
            .field("failed", &self.failed)
            .finish()
    }
}

impl Slot {
    pub(crate) fn new(block: FmuBlock) -> Self {
        let (nu, ny) = (block.inputs.len(), block.outputs.len());
        Slot {
            block,
            model: None,
            u: vec![0.0; nu],
            y: vec![0.0; ny],
            power_w: 0.0,
            flow_kg_s: None,
            t_out_c: None,
            failed: false,
            start_frame: 0,
        }
    }

    /// A communication point at the start of frame `f`.
    #[inline]
    pub(crate) fn due(&self, f: u64) -> bool {
        f >= self.start_frame && (f - self.start_frame).is_multiple_of(self.block.step_frames)
    }

    /// Takes the outputs in `y` into the ports.
    pub(crate) fn apply_outputs(&mut self) {
        for (k, (_, port)) in self.block.outputs.iter().enumerate() {
            let v = self.y[k];
            match port {
                PlantPort::ChannelPowerW => self.power_w = if v.is_finite() { v } else { 0.0 },
                PlantPort::EcsOutletMassFlowKgS => self.flow_kg_s = Some(v.max(0.0)),
                PlantPort::EcsOutletTempC => self.t_out_c = Some(v),
            }
        }
    }
}

/// Per-channel external power, W, of a set of slots.
pub(crate) fn channel_power_w(slots: &[Slot]) -> [f64; N_CHANNELS] {
    let mut p = [0.0; N_CHANNELS];
    for s in slots {
        p[s.block.channel] += s.power_w;
    }
    p
}

/// A `[[fmu]]` block as the TOML holds it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFmu {
    path: PathBuf,
    replaces: String,
    channel: String,
    step_s: f64,
    #[serde(default)]
    inputs: BTreeMap<String, String>,
    #[serde(default)]
    outputs: BTreeMap<String, String>,
    #[serde(default)]
    parameters: BTreeMap<String, toml::Value>,
}

/// Checks the `[[fmu]]` blocks of the scenario `file` against the plant (channel,
/// replaced system, step, signal and port names); paths resolve against `dir`.
pub(crate) fn blocks(
    raw: Vec<RawFmu>,
    file: &str,
    dir: &Path,
) -> Result<Vec<FmuBlock>, ScenarioLoadError> {
    let mut out: Vec<FmuBlock> = Vec::with_capacity(raw.len());
    for (i, r) in raw.into_iter().enumerate() {
        let bad = |field: &str, expected: String| ScenarioLoadError::Invalid {
            file: file.to_string(),
            field: format!("fmu[{i}].{field}"),
            expected,
        };
        let replaces = match r.replaces.as_str() {
            "none" => Replaces::None,
            "ecs" => Replaces::Ecs,
            _ => {
                return Err(bad(
                    "replaces",
                    "\"none\" (an extra load) or \"ecs\" (the systems an FMU may replace)".into(),
                ));
            }
        };
        let channel = channel_index(&r.channel).ok_or_else(|| {
            bad(
                "channel",
                format!(
                    "a channel of docs/channels.md in lower case ({})",
                    channel_names()
                ),
            )
        })?;
        if replaces == Replaces::Ecs && channel != ch::ECS {
            return Err(bad("channel", "\"ecs\" with replaces = \"ecs\"".into()));
        }
        if replaces == Replaces::Ecs && out.iter().any(|b| b.replaces == Replaces::Ecs) {
            return Err(bad(
                "replaces",
                "one block at most replacing \"ecs\"".into(),
            ));
        }
        let frames = r.step_s / FRAME_S;
        let step_frames = frames.round();
        if !(r.step_s.is_finite() && step_frames >= 1.0 && (frames - step_frames).abs() < 1e-6) {
            return Err(bad(
                "step_s",
                format!(
                    "a multiple of the 1 ms frame (0.001, 0.002, ...), got {}",
                    r.step_s
                ),
            ));
        }
        let mut inputs = Vec::with_capacity(r.inputs.len());
        for (var, sig) in r.inputs {
            let s = PlantSignal::from_name(&sig).ok_or_else(|| {
                let names: Vec<&str> = PlantSignal::ALL.iter().map(|(n, _)| *n).collect();
                bad(
                    &format!("inputs.{var}"),
                    format!("a plant signal ({})", names.join(", ")),
                )
            })?;
            inputs.push((var, s));
        }
        let mut outputs = Vec::with_capacity(r.outputs.len());
        for (var, port) in r.outputs {
            let p = PlantPort::from_name(&port).ok_or_else(|| {
                let names: Vec<&str> = PlantPort::ALL.iter().map(|(n, _)| *n).collect();
                bad(
                    &format!("outputs.{var}"),
                    format!("a plant port ({})", names.join(", ")),
                )
            })?;
            if p != PlantPort::ChannelPowerW && replaces != Replaces::Ecs {
                return Err(bad(
                    &format!("outputs.{var}"),
                    format!("{port} only with replaces = \"ecs\""),
                ));
            }
            if outputs.iter().any(|(_, q)| *q == p) {
                return Err(bad(&format!("outputs.{var}"), format!("{port} once only")));
            }
            outputs.push((var, p));
        }
        if !outputs.iter().any(|(_, p)| *p == PlantPort::ChannelPowerW) {
            return Err(bad(
                "outputs",
                "one FMU output mapped to channel_power_w (the power the FMU draws)".into(),
            ));
        }
        let mut parameters = Vec::with_capacity(r.parameters.len());
        for (var, v) in r.parameters {
            let v = match v {
                toml::Value::Float(x) => ParamValue::Real(x),
                toml::Value::Integer(x) => ParamValue::Integer(x),
                toml::Value::Boolean(x) => ParamValue::Bool(x),
                toml::Value::String(x) => ParamValue::Str(x),
                _ => {
                    return Err(bad(
                        &format!("parameters.{var}"),
                        "a number, a boolean or a string".into(),
                    ));
                }
            };
            parameters.push((var, v));
        }
        out.push(FmuBlock {
            path: dir.join(&r.path),
            replaces,
            channel,
            step_s: r.step_s,
            step_frames: step_frames as u64,
            inputs,
            outputs,
            parameters,
        });
    }
    Ok(out)
}
