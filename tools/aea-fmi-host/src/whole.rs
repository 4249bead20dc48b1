//! A whole plant from an FMU in place of the built-in models (`aea simulate --plant-fmu`):
//! any co-simulation FMU (FMI 2.0 or 3.0) that has the variables of the project's plant
//! export (`aea fmu vars plant`: the EMS's commands as inputs, every measurement as an
//! output, by those names and types), stepped in 1 ms frames from t = 0 as
//! [`plant_emulator::run::FramePlant`].
//!
//! The contract is the export's variable table (`aea_fmu::vars`), so an imported plant
//! and the exported one cannot drift: a partner's plant FMU names its variables the same
//! way. The FMU's parameters keep their start values (its own scenario).

use crate::api::Api;
use crate::error::FmuLoadError;
use crate::md::FmiVersion;
use crate::{Archive, account_do_step, log};
use aea_fmu::vars::{Causality, Field, Fmu, Kind, SetValueError, get_cmd, set_meas, variables};
use plant_emulator::engine::FRAME_S;
use plant_emulator::external::ExternalStepError;
use plant_emulator::ports::{Commands, Measurements};
use plant_emulator::run::FramePlant;
use std::path::Path;
use std::time::Instant;

/// One group of variables of one base type, with where each value goes.
struct Group {
    vr: Vec<u32>,
    fields: Vec<Field>,
}

impl Group {
    fn new() -> Self {
        Group {
            vr: Vec::new(),
            fields: Vec::new(),
        }
    }
}

/// The plant FMU, instantiated and initialised at t = 0.
pub struct PlantFmu {
    api: Box<dyn Api>,
    file: String,
    in_f64: Group,
    in_i32: Group,
    out_f64: Group,
    out_i32: Group,
    out_bool: Group,
    buf_f64: Vec<f64>,
    buf_i32: Vec<i32>,
    buf_bool: Vec<bool>,
    meas: Measurements,
    frame: u64,
    error: Option<ExternalStepError>,
    /// The unpacked archive: removed after the instance and its library (field order).
    _dir: tempfile::TempDir,
}

fn type_name(v: FmiVersion, k: Kind) -> &'static str {
    match (v, k) {
        (FmiVersion::V2, Kind::Float64) => "Real",
        (FmiVersion::V3, Kind::Float64) => "Float64",
        (FmiVersion::V2, Kind::Int32) => "Integer",
        (FmiVersion::V3, Kind::Int32) => "Int32",
        (_, Kind::Boolean) => "Boolean",
    }
}

impl PlantFmu {
    /// Unpacks and checks `path` against the plant export's variables, instantiates and
    /// initialises it at t = 0. Errors name the file and the variable.
    pub fn open(path: &Path) -> Result<Self, FmuLoadError> {
        let a = Archive::open(path)?;
        let (mut in_f64, mut in_i32) = (Group::new(), Group::new());
        let (mut out_f64, mut out_i32, mut out_bool) = (Group::new(), Group::new(), Group::new());
        for v in variables(Fmu::Plant) {
            let (section, causality) = match v.causality {
                Causality::Input => ("the plant's inputs", "input"),
                Causality::Output => ("the plant's outputs", "output"),
                _ => continue,
            };
            let m =
                a.md.variable(&v.name)
                    .ok_or_else(|| FmuLoadError::UnknownVariable {
                        file: a.file.clone(),
                        variable: v.name.clone(),
                        section,
                    })?;
            if m.causality != causality {
                return Err(FmuLoadError::Causality {
                    file: a.file.clone(),
                    variable: v.name.clone(),
                    section,
                    expected: causality,
                    found: m.causality.clone(),
                });
            }
            let want = type_name(a.md.version, v.kind);
            if m.ty != want {
                return Err(FmuLoadError::Type {
                    file: a.file.clone(),
                    variable: v.name.clone(),
                    section,
                    expected: want.to_string(),
                    found: m.ty.clone(),
                });
            }
            let g = match (v.causality, v.kind) {
                (Causality::Input, Kind::Int32) => &mut in_i32,
                (Causality::Input, _) => &mut in_f64,
                (_, Kind::Float64) => &mut out_f64,
                (_, Kind::Int32) => &mut out_i32,
                (_, Kind::Boolean) => &mut out_bool,
            };
            g.vr.push(m.vr);
            g.fields.push(v.field);
        }
        let mut api = a.load_api()?;
        let fail = |api: &dyn Api, call: &'static str, s: i32| FmuLoadError::Init {
            file: a.file.clone(),
            call,
            variable: String::new(),
            message: api.last_message(&format!("status {}", log::status_name(s))),
        };
        let s = api.setup(0.0);
        if s > 1 {
            return Err(fail(&*api, "fmi2SetupExperiment", s));
        }
        let s = api.enter_init(0.0);
        if s > 1 {
            return Err(fail(&*api, "EnterInitializationMode", s));
        }
        let s = api.exit_init();
        if s > 1 {
            return Err(fail(&*api, "ExitInitializationMode", s));
        }
        let n = out_f64.vr.len().max(in_f64.vr.len());
        let ni = out_i32.vr.len().max(in_i32.vr.len());
        let mut p = PlantFmu {
            api,
            file: a.file,
            in_f64,
            in_i32,
            out_f64,
            out_i32,
            out_bool,
            buf_f64: vec![0.0; n],
            buf_i32: vec![0; ni],
            buf_bool: Vec::new(),
            meas: Measurements::default(),
            frame: 0,
            error: None,
            _dir: a.dir,
        };
        p.buf_bool = vec![false; p.out_bool.vr.len()];
        if let Err(e) = p.read_outputs(0.0) {
            return Err(FmuLoadError::Init {
                file: p.file.clone(),
                call: "get outputs",
                variable: String::new(),
                message: e.message,
            });
        }
        Ok(p)
    }

    fn step_err(&self, what: &str, t_s: f64, s: i32) -> ExternalStepError {
        ExternalStepError {
            message: format!(
                "{}: {what} at t = {t_s} s returned {}: {}",
                self.file,
                log::status_name(s),
                self.api.last_message("(no message logged)")
            ),
        }
    }

    /// The outputs into the measurements (values outside a field's range are errors).
    fn read_outputs(&mut self, t_s: f64) -> Result<(), ExternalStepError> {
        let n = self.out_f64.vr.len();
        let s = self.api.get_f64(&self.out_f64.vr, &mut self.buf_f64[..n]);
        if s > 1 {
            return Err(self.step_err("get Float64 outputs", t_s, s));
        }
        let ni = self.out_i32.vr.len();
        let s = self.api.get_i32(&self.out_i32.vr, &mut self.buf_i32[..ni]);
        if s > 1 {
            return Err(self.step_err("get Int32 outputs", t_s, s));
        }
        let s = self.api.get_bool(&self.out_bool.vr, &mut self.buf_bool);
        if s > 1 {
            return Err(self.step_err("get Boolean outputs", t_s, s));
        }
        let values = self.buf_f64[..n]
            .iter()
            .copied()
            .zip(&self.out_f64.fields)
            .chain(
                self.buf_i32[..ni]
                    .iter()
                    .map(|x| f64::from(*x))
                    .zip(&self.out_i32.fields),
            )
            .chain(
                self.buf_bool
                    .iter()
                    .map(|b| if *b { 1.0 } else { 0.0 })
                    .zip(&self.out_bool.fields),
            );
        for (x, f) in values {
            if let Field::Meas(m) = f
                && let Err(SetValueError::OutOfRange(what)) = set_meas(&mut self.meas, *m, x)
            {
                // (a derived figure such as the trace's IPS sum is NotSettable: skipped)
                return Err(ExternalStepError {
                    message: format!(
                        "{}: an output of {x} at t = {t_s} s where the plant's port expects {what}",
                        self.file
                    ),
                });
            }
        }
        self.meas.frame = self.frame;
        self.meas.t_s = self.frame as f64 * FRAME_S;
        Ok(())
    }

    fn try_step(&mut self, cmd: &Commands) -> Result<(), ExternalStepError> {
        let t_s = self.frame as f64 * FRAME_S;
        let n = self.in_f64.vr.len();
        for (b, f) in self.buf_f64[..n].iter_mut().zip(&self.in_f64.fields) {
            *b = get_cmd(cmd, *f).unwrap_or(0.0);
        }
        let s = self.api.set_f64(&self.in_f64.vr, &self.buf_f64[..n]);
        if s > 1 {
            return Err(self.step_err("set Float64 inputs", t_s, s));
        }
        let ni = self.in_i32.vr.len();
        for (b, f) in self.buf_i32[..ni].iter_mut().zip(&self.in_i32.fields) {
            *b = get_cmd(cmd, *f).unwrap_or(0.0) as i32;
        }
        let s = self.api.set_i32(&self.in_i32.vr, &self.buf_i32[..ni]);
        if s > 1 {
            return Err(self.step_err("set Int32 inputs", t_s, s));
        }
        let t0 = Instant::now();
        let s = self.api.do_step(t_s, FRAME_S);
        account_do_step(t0.elapsed().as_nanos() as u64);
        if s > 1 {
            return Err(self.step_err("doStep", t_s, s));
        }
        self.frame += 1;
        self.read_outputs(self.frame as f64 * FRAME_S)
    }
}

impl FramePlant for PlantFmu {
    fn frame(&self) -> u64 {
        self.frame
    }
    fn t_s(&self) -> f64 {
        self.frame as f64 * FRAME_S
    }
    fn measurements(&self) -> &Measurements {
        &self.meas
    }
    fn step_frame(&mut self, cmd: &Commands) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.try_step(cmd) {
            self.error = Some(e);
        }
    }
    fn step_error(&self) -> Option<&ExternalStepError> {
        self.error.as_ref()
    }
}
