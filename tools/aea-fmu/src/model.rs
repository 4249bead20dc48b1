//! The two co-simulation models behind the C interfaces, independent of the FMI version:
//! the plant (the engine of `plant_emulator`, stepped in 1 ms frames) and the EMS (the
//! firmware behind its CAN interfaces and the plant's CAN nodes: `aea_rig`'s
//! [`InProcessRig`], the very coupling of `aea simulate`).
//!
//! In each 1 ms frame `aea simulate` runs: the plant's measurements `m(k)` -> the EMS (CAN
//! frames due at `k`, analog sample, control task) -> the commands `c(k)` -> the plant steps
//! `k -> k+1` under `c(k)`. A master reproduces it by stepping the EMS first in each
//! communication step (Gauss-Seidel, EMS then plant): after `doStep(t, h)` the EMS's
//! outputs are the commands it decided at its last frame, held over the step (a sampled
//! controller's zero-order hold), and the plant's outputs are its measurements at `t + h`.
//!
//! Everything that allocates happens at instantiation and initialisation; `do_step` does
//! no I/O and no allocation (the in-process bus keeps its capacity).
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use aea_fmu::model::Model;
//! use aea_fmu::vars::Fmu;
//! let mut m = Model::instantiate(Fmu::Plant, Some(std::path::Path::new("resources")))?;
//! m.exit_initialization()?;
//! m.do_step(0.0, 0.001)?;
//! # Ok(()) }
//! ```

use crate::vars::{
    self, Causality, EMS_PARAMS, Field, Fmu, Kind, PLANT_PARAMS, SetValueError, Var,
};
use aea_rig::inproc::{EmsNode, InProcessRig, firmware_config};
use aea_rig::plant_io::PlantContext;
use plant_emulator::engine::{FRAME_S, Plant};
use plant_emulator::ports::{Commands, Controller, Measurements};
use plant_emulator::scenario::Scenario;
use std::path::Path;

/// The scenario file inside an FMU's `resources/`.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// The mission profile inside an FMU's `resources/`.
pub const MISSION_FILE: &str = "mission.csv";

/// Why a model call failed (each becomes an `fmi3Error`/`fmi2Error` with this message).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The FMU has no resources, or its scenario does not load.
    #[error("resources: {0}")]
    Resources(String),
    /// No variable has this value reference.
    #[error("value reference {0}: no such variable")]
    UnknownVr(u32),
    /// The variable has another type than the function used.
    #[error("variable `{name}` (vr {vr}) is {is:?}, not {asked:?}")]
    WrongType {
        /// The variable.
        name: String,
        /// Its value reference.
        vr: u32,
        /// Its type.
        is: Kind,
        /// The type of the call.
        asked: Kind,
    },
    /// The variable cannot be set (an output, or a parameter after initialisation).
    #[error("variable `{0}`: cannot be set ({1})")]
    NotSettable(String, &'static str),
    /// The value is outside the variable's range.
    #[error("variable `{name}`: value {value}: expected {expected}")]
    OutOfRange {
        /// The variable.
        name: String,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A parameter value the model rejects.
    #[error("parameter `{0}`: {1}")]
    Parameter(&'static str, String),
    /// A step that does not start where the model is or is not a whole number of frames.
    #[error("doStep(t = {t} s, h = {h} s): {why}")]
    Step {
        /// Communication point.
        t: f64,
        /// Communication step.
        h: f64,
        /// What was wrong.
        why: &'static str,
    },
    /// A call in the wrong state.
    #[error("{0}")]
    State(&'static str),
}

/// Whole frames of `x` seconds, if `x` is one (to 1e-9 of a frame).
pub fn whole_frames(x: f64) -> Option<u64> {
    let n = (x / FRAME_S).round();
    (x.is_finite() && n >= 0.0 && (x / FRAME_S - n).abs() < 1e-6).then_some(n as u64)
}

enum State {
    Plant {
        scen: Box<Scenario>,
        plant: Box<Plant>,
        cmd: Commands,
        dirty: bool,
    },
    Ems {
        rig: Box<Option<InProcessRig>>,
        meas: Box<Measurements>,
        cmd: Commands,
        frame: u64,
    },
}

/// One instance of a model.
pub struct Model {
    fmu: Fmu,
    vars: Vec<Var>,
    params: Vec<f64>,
    initialised: bool,
    state: State,
}

impl Model {
    /// A new instance; the plant loads `resources/scenario.toml` (and its mission) here,
    /// the EMS takes its defaults from there when present.
    pub fn instantiate(fmu: Fmu, resources: Option<&Path>) -> Result<Model, ModelError> {
        let scen = match resources {
            Some(dir) => {
                let p = dir.join(SCENARIO_FILE);
                Some(Scenario::load(&p).map_err(|e| ModelError::Resources(e.to_string()))?)
            }
            None => None,
        };
        let vars = vars::variables(fmu);
        let (params, state) = match fmu {
            Fmu::Plant => {
                let scen = scen.ok_or_else(|| {
                    ModelError::Resources("no resource path: the plant needs its scenario".into())
                })?;
                let params = plant_params(&scen);
                let plant = Box::new(Plant::new(&scen));
                (
                    params,
                    State::Plant {
                        scen: Box::new(scen),
                        plant,
                        cmd: Commands::default(),
                        dirty: false,
                    },
                )
            }
            Fmu::Ems => {
                let params = ems_params(scen.as_ref());
                (
                    params,
                    State::Ems {
                        rig: Box::new(None),
                        meas: Box::default(),
                        cmd: Commands::default(),
                        frame: 0,
                    },
                )
            }
        };
        Ok(Model {
            fmu,
            vars,
            params,
            initialised: false,
            state,
        })
    }

    /// Which model.
    pub fn fmu(&self) -> Fmu {
        self.fmu
    }

    /// The default value of each parameter (the scenario's), in [`vars::PLANT_PARAMS`] or
    /// [`vars::EMS_PARAMS`] order.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    fn var(&self, vr: u32, asked: Kind) -> Result<&Var, ModelError> {
        let v = self
            .vars
            .binary_search_by_key(&vr, |v| v.vr)
            .map(|i| &self.vars[i])
            .map_err(|_| ModelError::UnknownVr(vr))?;
        if v.kind != asked {
            return Err(ModelError::WrongType {
                name: v.name.clone(),
                vr,
                is: v.kind,
                asked,
            });
        }
        Ok(v)
    }

    /// The value of variable `vr` of type `kind` (Boolean as 0/1).
    pub fn get(&mut self, vr: u32, kind: Kind) -> Result<f64, ModelError> {
        self.refresh()?;
        let field = self.var(vr, kind)?.field;
        Ok(match (field, &self.state) {
            (Field::Time, State::Plant { plant, .. }) => plant.t_s(),
            (Field::Time, State::Ems { frame, .. }) => *frame as f64 * FRAME_S,
            (Field::Param(k), _) => self.params[k],
            (Field::Meas(m), State::Plant { plant, .. }) => vars::get_meas(plant.measurements(), m),
            (Field::Meas(m), State::Ems { meas, .. }) => vars::get_meas(meas, m),
            (f, State::Plant { cmd, .. } | State::Ems { cmd, .. }) => {
                vars::get_cmd(cmd, f).unwrap_or(f64::NAN)
            }
        })
    }

    /// Sets variable `vr` of type `kind` (no allocation unless it fails).
    pub fn set(&mut self, vr: u32, kind: Kind, x: f64) -> Result<(), ModelError> {
        let initialised = self.initialised;
        let v = self.var(vr, kind)?;
        let (field, causality) = (v.field, v.causality);
        let name = |m: &Model| {
            m.vars
                .iter()
                .find(|v| v.vr == vr)
                .map_or_else(String::new, |v| v.name.clone())
        };
        match causality {
            Causality::Output | Causality::Independent => {
                return Err(ModelError::NotSettable(name(self), "an output"));
            }
            Causality::Parameter if initialised => {
                return Err(ModelError::NotSettable(
                    name(self),
                    "a fixed parameter after initialisation",
                ));
            }
            _ => {}
        }
        if kind == Kind::Float64 && !x.is_finite() {
            return Err(ModelError::OutOfRange {
                name: name(self),
                value: x,
                expected: "a finite number",
            });
        }
        let r = match (field, &mut self.state) {
            (Field::Param(k), st) => {
                self.params[k] = x;
                if let State::Plant { dirty, .. } = st {
                    *dirty = true;
                }
                Ok(())
            }
            (Field::Meas(m), State::Ems { meas, .. }) => vars::set_meas(meas, m, x),
            (f, State::Plant { cmd, .. }) => vars::set_cmd(cmd, f, x),
            _ => Err(SetValueError::NotSettable),
        };
        r.map_err(|e| match e {
            SetValueError::OutOfRange(expected) => ModelError::OutOfRange {
                name: name(self),
                value: x,
                expected,
            },
            SetValueError::NotSettable => ModelError::NotSettable(name(self), "not an input"),
        })
    }

    /// Rebuilds the plant when a parameter changed (initialisation only: it allocates).
    fn refresh(&mut self) -> Result<(), ModelError> {
        if let State::Plant {
            scen, plant, dirty, ..
        } = &mut self.state
            && *dirty
        {
            apply_plant_params(scen, &self.params)?;
            **plant = Plant::new(scen);
            *dirty = false;
        }
        Ok(())
    }

    /// Leaves initialisation: parameters are fixed, the models are built.
    pub fn exit_initialization(&mut self) -> Result<(), ModelError> {
        self.refresh()?;
        if let State::Ems { rig, .. } = &mut self.state {
            **rig = Some(build_ems(&self.params)?);
        }
        self.initialised = true;
        Ok(())
    }

    /// Back to the state right after instantiation, parameters at their defaults.
    pub fn reset(&mut self, resources: Option<&Path>) -> Result<(), ModelError> {
        *self = Model::instantiate(self.fmu, resources)?;
        Ok(())
    }

    /// The model's time, s.
    pub fn time_s(&self) -> f64 {
        match &self.state {
            State::Plant { plant, .. } => plant.t_s(),
            State::Ems { frame, .. } => *frame as f64 * FRAME_S,
        }
    }

    /// Steps from the communication point `t` (where the model is) over `h` (a positive
    /// whole number of 1 ms frames), the inputs held over the step.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        if !self.initialised {
            return Err(ModelError::State("doStep before exitInitializationMode"));
        }
        let n = match whole_frames(h) {
            Some(n) if n > 0 => n,
            _ => {
                return Err(ModelError::Step {
                    t,
                    h,
                    why: "expected a step of a positive whole number of 1 ms frames",
                });
            }
        };
        let here = match &self.state {
            State::Plant { plant, .. } => plant.frame(),
            State::Ems { frame, .. } => *frame,
        };
        if whole_frames(t) != Some(here) {
            return Err(ModelError::Step {
                t,
                h,
                why: "the communication point is not the FMU's time (steps must follow each other)",
            });
        }
        match &mut self.state {
            State::Plant { plant, cmd, .. } => {
                for _ in 0..n {
                    plant.step_frame(cmd);
                }
            }
            State::Ems {
                rig,
                meas,
                cmd,
                frame,
            } => {
                let rig = rig
                    .as_mut()
                    .as_mut()
                    .ok_or(ModelError::State("EMS not built"))?;
                for _ in 0..n {
                    let f = *frame;
                    meas.frame = f;
                    meas.t_s = f as f64 * FRAME_S;
                    rig.on_frame(f, meas.t_s, meas, cmd);
                    *frame += 1;
                }
            }
        }
        Ok(())
    }
}

/// The plant's parameters from a scenario ([`PLANT_PARAMS`] order).
pub(crate) fn plant_params(s: &Scenario) -> Vec<f64> {
    vec![
        s.epgs.rating_kw,
        s.epgs.voltage_v,
        s.epgs.current_limit_pu,
        if s.epgs.engine_failed { 1.0 } else { 0.0 },
    ]
}

fn apply_plant_params(s: &mut Scenario, p: &[f64]) -> Result<(), ModelError> {
    let name = |k: usize| PLANT_PARAMS[k].0;
    if p[0].is_nan() || p[0] <= 0.0 {
        return Err(ModelError::Parameter(
            name(0),
            "expected a power in kW > 0".into(),
        ));
    }
    if !(200.0..=300.0).contains(&p[1]) {
        return Err(ModelError::Parameter(
            name(1),
            "expected a bus voltage in 200..300 V".into(),
        ));
    }
    if !(1.0..=3.0).contains(&p[2]) {
        return Err(ModelError::Parameter(
            name(2),
            "expected a multiple of rated current in 1..3".into(),
        ));
    }
    let failed = p[3] != 0.0;
    if failed && s.epgs.generators < 2 {
        return Err(ModelError::Parameter(
            name(3),
            "true needs at least 2 generators in the scenario".into(),
        ));
    }
    s.epgs.rating_kw = p[0];
    s.epgs.voltage_v = p[1];
    s.epgs.current_limit_pu = p[2];
    s.epgs.engine_failed = failed;
    Ok(())
}

/// The EMS's parameters from a scenario, or the paper's case without one ([`EMS_PARAMS`] order).
pub(crate) fn ems_params(s: Option<&Scenario>) -> Vec<f64> {
    let period_ms = (EmsNode::DEFAULT_CONTROL_PERIOD_US / 1000) as f64;
    match s {
        Some(s) => vec![
            s.ems.threshold_kw,
            s.ems.restore_hysteresis_kw,
            if s.ems.strategy == "predictive" {
                1.0
            } else {
                0.0
            },
            if s.epgs.engine_failed { 1.0 } else { 0.0 },
            s.test_start_s(),
            period_ms,
            if s.ems.limit == plant_emulator::scenario::LimitKind::Fixed {
                1.0
            } else {
                0.0
            },
            s.epgs.rating_kw,
        ],
        None => vec![105.0, 0.0, 0.0, 1.0, 150.0, period_ms, 0.0, 160.0],
    }
}

fn build_ems(p: &[f64]) -> Result<InProcessRig, ModelError> {
    let name = |k: usize| EMS_PARAMS[k].0;
    let strategy = match p[2] as i32 {
        0 => "paper",
        1 => "predictive",
        _ => {
            return Err(ModelError::Parameter(
                name(2),
                "expected 0 (paper) or 1 (predictive)".into(),
            ));
        }
    };
    if p[0].is_nan() || p[0] <= 0.0 {
        return Err(ModelError::Parameter(
            name(0),
            "expected a power in kW > 0".into(),
        ));
    }
    if p[1].is_nan() || p[1] < 0.0 {
        return Err(ModelError::Parameter(
            name(1),
            "expected a power in kW >= 0".into(),
        ));
    }
    if p[4].is_nan() || p[4] < 0.0 {
        return Err(ModelError::Parameter(
            name(4),
            "expected a time in s >= 0".into(),
        ));
    }
    if !(p[7] > 0.0 && (p[6] != 0.0 || p[0] <= p[7])) {
        return Err(ModelError::Parameter(
            name(7),
            "expected a rating in kW > 0, at least ems_threshold_kw unless ems_limit_fixed".into(),
        ));
    }
    if p[5].is_nan() || p[5] < 1.0 {
        return Err(ModelError::Parameter(
            name(5),
            "expected a period of at least 1 ms".into(),
        ));
    }
    let scen_ems = plant_emulator::scenario::EmsConfig {
        threshold_kw: p[0],
        limit: if p[6] != 0.0 {
            plant_emulator::scenario::LimitKind::Fixed
        } else {
            plant_emulator::scenario::LimitKind::Available
        },
        strategy: strategy.to_string(),
        // Not read by `firmware_config` (the firmware's own IPS floor applies).
        ips_min_fraction: 0.5,
        restore_hysteresis_kw: p[1],
    };
    let cfg = firmware_config(&scen_ems, p[7], None)
        .map_err(|e| ModelError::Parameter(name(0), e.to_string()))?;
    let node = EmsNode::new(cfg, p[5] as u64 * 1000)
        .map_err(|e| ModelError::Parameter(name(5), e.to_string()))?;
    let ctx = PlantContext {
        engine_failed: p[3] != 0.0,
        test_start_s: p[4],
    };
    Ok(InProcessRig::new(ctx, node))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_frames_accepts_multiples_only() {
        assert_eq!(whole_frames(0.001), Some(1));
        assert_eq!(whole_frames(0.01), Some(10));
        assert_eq!(whole_frames(150.0), Some(150_000));
        assert_eq!(whole_frames(0.0015), None);
        assert_eq!(whole_frames(f64::NAN), None);
        assert_eq!(whole_frames(-0.001), None);
    }

    #[test]
    fn ems_rejects_bad_calls() {
        let mut m = Model::instantiate(Fmu::Ems, None).unwrap();
        let vars = vars::variables(Fmu::Ems);
        let out = vars
            .iter()
            .find(|v| v.causality == Causality::Output)
            .unwrap();
        let inp = vars
            .iter()
            .find(|v| v.causality == Causality::Input && v.kind == Kind::Float64)
            .unwrap();
        assert!(matches!(m.do_step(0.0, 0.001), Err(ModelError::State(_))));
        assert!(matches!(
            m.set(out.vr, out.kind, 0.5),
            Err(ModelError::NotSettable(..))
        ));
        assert!(matches!(
            m.set(inp.vr, Kind::Int32, 1.0),
            Err(ModelError::WrongType { .. })
        ));
        assert!(matches!(
            m.get(99_999, Kind::Float64),
            Err(ModelError::UnknownVr(99_999))
        ));
        assert!(matches!(
            m.set(inp.vr, Kind::Float64, f64::NAN),
            Err(ModelError::OutOfRange { .. })
        ));
        let strat = vars.iter().find(|v| v.name == "ems_strategy").unwrap();
        m.set(strat.vr, Kind::Int32, 7.0).unwrap();
        assert!(matches!(
            m.exit_initialization(),
            Err(ModelError::Parameter("ems_strategy", _))
        ));
        m.set(strat.vr, Kind::Int32, 0.0).unwrap();
        m.exit_initialization().unwrap();
        assert!(matches!(
            m.set(strat.vr, Kind::Int32, 1.0),
            Err(ModelError::NotSettable(..))
        ));
        assert!(matches!(
            m.do_step(0.0, 0.0015),
            Err(ModelError::Step { .. })
        ));
        assert!(matches!(
            m.do_step(0.005, 0.001),
            Err(ModelError::Step { .. })
        ));
        m.do_step(0.0, 0.002).unwrap();
        assert_eq!(m.time_s(), 0.002);
    }

    #[test]
    fn plant_needs_its_resources() {
        assert!(matches!(
            Model::instantiate(Fmu::Plant, None),
            Err(ModelError::Resources(_))
        ));
        let e = Model::instantiate(Fmu::Plant, Some(Path::new("/nonexistent")));
        assert!(matches!(e, Err(ModelError::Resources(m)) if m.contains("/nonexistent")));
    }

    #[test]
    fn meas_get_set_round_trip() {
        let mut m = Measurements::default();
        for v in vars::variables(Fmu::Ems) {
            if let Field::Meas(f) = v.field {
                let x = match v.kind {
                    Kind::Float64 => 1.25,
                    Kind::Int32 => 2.0,
                    Kind::Boolean => 1.0,
                };
                vars::set_meas(&mut m, f, x).unwrap();
                assert_eq!(vars::get_meas(&m, f), x, "{}", v.name);
            }
        }
    }
}
