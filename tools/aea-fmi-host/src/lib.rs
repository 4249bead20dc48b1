//! The FMU host of the rig: loads the FMI 2.0 / 3.0 co-simulation FMUs of a
//! scenario's `[[fmu]]` blocks into the plant's external model slots
//! (`plant_emulator::external`).
//!
//! [`check`] validates every block before a run starts (the archive, the platform's
//! binary, the co-simulation interface, each variable's existence, causality and
//! type); [`HOST`] instantiates them (`RunOptions::externals`,
//! `Plant::attach_externals`). Each `.fmu` is unpacked to its own temporary
//! directory, removed when the model is dropped. Every `doStep` is timed
//! ([`take_do_step_ns`], [`do_step_stats`]) so that the plant loop can account for it.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use plant_emulator::{engine::Plant, scenario::Scenario};
//! let scen = Scenario::load("scenario_with_fmu.toml")?;
//! aea_fmi_host::check(&scen)?;
//! let mut plant = Plant::new(&scen);
//! plant.attach_externals(&aea_fmi_host::HOST)?;
//! # Ok(()) }
//! ```

mod api;
mod error;
mod fmi2;
mod fmi3;
mod log;
pub mod md;
mod whole;

pub use error::FmuLoadError;
pub use whole::PlantFmu;

use api::Api;
use md::{FmiVersion, ModelDescription};
use plant_emulator::external::{
    ExternalHost, ExternalInstantiateError, ExternalModel, ExternalStepError, FmuBlock, ParamValue,
};
use plant_emulator::scenario::Scenario;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The host: instantiates FMUs for the plant (`&HOST` is the `'static` host of
/// `RunOptions::externals`).
#[derive(Debug, Clone, Copy, Default)]
pub struct FmiHost;

/// The one host.
pub static HOST: FmiHost = FmiHost;

static STEP_NS: AtomicU64 = AtomicU64::new(0);
static STEP_TOTAL_NS: AtomicU64 = AtomicU64::new(0);
static STEP_COUNT: AtomicU64 = AtomicU64::new(0);
static STEP_MAX_NS: AtomicU64 = AtomicU64::new(0);

/// Counts one `doStep` of `ns` (for [`take_do_step_ns`] and [`do_step_stats`]), whichever
/// slot or whole plant made it.
pub(crate) fn account_do_step(ns: u64) {
    STEP_NS.fetch_add(ns, Ordering::Relaxed);
    STEP_TOTAL_NS.fetch_add(ns, Ordering::Relaxed);
    STEP_COUNT.fetch_add(1, Ordering::Relaxed);
    STEP_MAX_NS.fetch_max(ns, Ordering::Relaxed);
}

/// The wall-clock ns spent in `doStep` (set inputs, step, get outputs) by every FMU
/// of the process since the last call (the plant loop's `fmu_do_step` phase).
pub fn take_do_step_ns() -> u64 {
    STEP_NS.swap(0, Ordering::Relaxed)
}

/// The process's `doStep` calls so far: (count, total ns, largest ns).
pub fn do_step_stats() -> (u64, u64, u64) {
    (
        STEP_COUNT.load(Ordering::Relaxed),
        STEP_TOTAL_NS.load(Ordering::Relaxed),
        STEP_MAX_NS.load(Ordering::Relaxed),
    )
}

/// Checks every `[[fmu]]` block of `scen` as the host will load it (nothing is
/// instantiated): one error naming the file and, where one is at fault, the variable.
pub fn check(scen: &Scenario) -> Result<(), FmuLoadError> {
    for b in &scen.fmu {
        Unpacked::open(b)?;
    }
    Ok(())
}

/// An FMU unpacked and checked against its block.
struct Unpacked {
    archive: Archive,
    in_vr: Vec<u32>,
    out_vr: Vec<u32>,
    params: Vec<(String, u32, String, ParamValue)>,
}

fn unzip(path: &Path, file: &str, dir: &Path) -> Result<(), FmuLoadError> {
    let f = std::fs::File::open(path).map_err(|e| FmuLoadError::Missing {
        file: file.to_string(),
        cause: e.to_string(),
    })?;
    let archive = |cause: String| FmuLoadError::Archive {
        file: file.to_string(),
        cause,
    };
    let mut z = zip::ZipArchive::new(f).map_err(|e| archive(e.to_string()))?;
    z.extract(dir).map_err(|e| archive(e.to_string()))
}

/// An FMU's archive unpacked to a temporary directory, its model description read, its
/// co-simulation interface and this platform's binary present.
pub(crate) struct Archive {
    pub(crate) file: String,
    pub(crate) dir: tempfile::TempDir,
    pub(crate) md: ModelDescription,
    pub(crate) identifier: String,
}

impl Archive {
    pub(crate) fn open(path: &Path) -> Result<Self, FmuLoadError> {
        let file = path.display().to_string();
        let dir = tempfile::Builder::new()
            .prefix("aea-fmu-")
            .tempdir()
            .map_err(|e| FmuLoadError::Archive {
                file: file.clone(),
                cause: format!("temporary directory: {e}"),
            })?;
        unzip(path, &file, dir.path())?;
        let text =
            std::fs::read_to_string(dir.path().join("modelDescription.xml")).map_err(|e| {
                FmuLoadError::ModelDescription {
                    file: file.clone(),
                    cause: e.to_string(),
                }
            })?;
        let md = ModelDescription::parse(&text, &file)?;
        let identifier = md
            .cosim_identifier
            .clone()
            .ok_or_else(|| FmuLoadError::NoCoSimulation { file: file.clone() })?;
        let bin = md.binary_path(&identifier);
        if !dir.path().join(&bin).is_file() {
            return Err(FmuLoadError::Platform {
                file,
                expected: bin,
            });
        }
        Ok(Archive {
            file,
            dir,
            md,
            identifier,
        })
    }

    /// Loads the binary and instantiates it (no initialisation yet).
    pub(crate) fn load_api(&self) -> Result<Box<dyn Api>, FmuLoadError> {
        let so = self.dir.path().join(self.md.binary_path(&self.identifier));
        let res = self.dir.path().join("resources");
        let file = self.file.clone();
        let loaded: Result<Box<dyn Api>, (&'static str, String)> = match self.md.version {
            FmiVersion::V2 => fmi2::Fmi2::load(&so, &self.identifier, &self.md.token, &res)
                .map(|i| Box::new(i) as Box<dyn Api>),
            FmiVersion::V3 => fmi3::Fmi3::load(&so, &self.identifier, &self.md.token, &res)
                .map(|i| Box::new(i) as Box<dyn Api>),
        };
        loaded.map_err(|(call, message)| {
            if call.starts_with("dl") {
                FmuLoadError::Library {
                    file: file.clone(),
                    binary: self.md.binary_path(&self.identifier),
                    cause: message,
                }
            } else {
                FmuLoadError::Init {
                    file: file.clone(),
                    call,
                    variable: String::new(),
                    message,
                }
            }
        })
    }
}

impl Unpacked {
    fn open(b: &FmuBlock) -> Result<Self, FmuLoadError> {
        let Archive {
            file,
            dir,
            md,
            identifier,
        } = Archive::open(&b.path)?;
        let float = match md.version {
            FmiVersion::V2 => "Real",
            FmiVersion::V3 => "Float64",
        };
        let lookup = |name: &str, section: &'static str, causality: &'static str| {
            let v = md
                .variable(name)
                .ok_or_else(|| FmuLoadError::UnknownVariable {
                    file: file.clone(),
                    variable: name.to_string(),
                    section,
                })?;
            let ok = match causality {
                "parameter" => v.causality == "parameter" || v.causality == "structuralParameter",
                c => v.causality == c,
            };
            if !ok {
                return Err(FmuLoadError::Causality {
                    file: file.clone(),
                    variable: name.to_string(),
                    section,
                    expected: causality,
                    found: v.causality.clone(),
                });
            }
            Ok(v)
        };
        let type_err =
            |name: &str, section: &'static str, expected: String, found: &str| FmuLoadError::Type {
                file: file.clone(),
                variable: name.to_string(),
                section,
                expected,
                found: found.to_string(),
            };
        let mut in_vr = Vec::with_capacity(b.inputs.len());
        for (name, _) in &b.inputs {
            let v = lookup(name, "[fmu.inputs]", "input")?;
            if v.ty != float {
                return Err(type_err(name, "[fmu.inputs]", float.into(), &v.ty));
            }
            in_vr.push(v.vr);
        }
        let mut out_vr = Vec::with_capacity(b.outputs.len());
        for (name, _) in &b.outputs {
            let v = lookup(name, "[fmu.outputs]", "output")?;
            if v.ty != float {
                return Err(type_err(name, "[fmu.outputs]", float.into(), &v.ty));
            }
            out_vr.push(v.vr);
        }
        let int = match md.version {
            FmiVersion::V2 => "Integer",
            FmiVersion::V3 => "Int32",
        };
        let mut params = Vec::with_capacity(b.parameters.len());
        for (name, val) in &b.parameters {
            let v = lookup(name, "[fmu.parameters]", "parameter")?;
            let (ok, expected) = match val {
                ParamValue::Real(_) => (v.ty == float, format!("{float} for a float value")),
                ParamValue::Integer(_) => (
                    v.ty == float || v.ty == int || v.ty == "Enumeration",
                    format!("{float}, {int} or Enumeration for an integer value"),
                ),
                ParamValue::Bool(_) => (v.ty == "Boolean", "Boolean for a boolean value".into()),
                ParamValue::Str(_) => (v.ty == "String", "String for a string value".into()),
            };
            if !ok {
                return Err(type_err(name, "[fmu.parameters]", expected, &v.ty));
            }
            params.push((name.clone(), v.vr, v.ty.clone(), val.clone()));
        }
        Ok(Unpacked {
            archive: Archive {
                file,
                dir,
                md,
                identifier,
            },
            in_vr,
            out_vr,
            params,
        })
    }

    /// Instantiates, sets the parameters, initialises at `start_s`; the model and its
    /// outputs after initialisation.
    fn instantiate(
        self,
        start_s: f64,
        inputs: &[f64],
    ) -> Result<(FmuModel, Vec<f64>), FmuLoadError> {
        let file = self.archive.file.clone();
        let mut api = self.archive.load_api()?;
        let fail =
            |api: &dyn Api, call: &'static str, variable: String, s: i32| FmuLoadError::Init {
                file: file.clone(),
                call,
                variable,
                message: api.last_message(&format!("status {}", log::status_name(s))),
            };
        let s = api.setup(start_s);
        if s > 1 {
            return Err(fail(&*api, "fmi2SetupExperiment", String::new(), s));
        }
        for (name, vr, ty, val) in &self.params {
            let s = api.set_param(*vr, ty, val);
            if s > 1 {
                return Err(fail(&*api, "set", format!(" for variable `{name}`"), s));
            }
        }
        let s = api.enter_init(start_s);
        if s > 1 {
            return Err(fail(&*api, "EnterInitializationMode", String::new(), s));
        }
        if !self.in_vr.is_empty() && inputs.len() == self.in_vr.len() {
            let s = api.set_f64(&self.in_vr, inputs);
            if s > 1 {
                return Err(fail(&*api, "set inputs", String::new(), s));
            }
        }
        let s = api.exit_init();
        if s > 1 {
            return Err(fail(&*api, "ExitInitializationMode", String::new(), s));
        }
        let mut y0 = vec![0.0; self.out_vr.len()];
        if !self.out_vr.is_empty() {
            let s = api.get_f64(&self.out_vr, &mut y0);
            if s > 1 {
                return Err(fail(&*api, "get outputs", String::new(), s));
            }
        }
        Ok((
            FmuModel {
                api,
                file: self.archive.file,
                in_vr: self.in_vr,
                out_vr: self.out_vr,
                _dir: self.archive.dir,
            },
            y0,
        ))
    }
}

/// A loaded FMU in a plant slot.
pub struct FmuModel {
    api: Box<dyn Api>,
    file: String,
    in_vr: Vec<u32>,
    out_vr: Vec<u32>,
    /// The unpacked archive: removed after the instance and its library (field order).
    _dir: tempfile::TempDir,
}

impl ExternalModel for FmuModel {
    fn do_step(
        &mut self,
        t_s: f64,
        h_s: f64,
        inputs: &[f64],
        outputs: &mut [f64],
    ) -> Result<(), ExternalStepError> {
        let t0 = Instant::now();
        let mut what = "set inputs";
        let mut s = if self.in_vr.is_empty() {
            0
        } else {
            self.api.set_f64(&self.in_vr, inputs)
        };
        if s <= 1 {
            what = "doStep";
            s = self.api.do_step(t_s, h_s);
        }
        if s <= 1 && !self.out_vr.is_empty() {
            what = "get outputs";
            s = self.api.get_f64(&self.out_vr, outputs);
        }
        account_do_step(t0.elapsed().as_nanos() as u64);
        if s > 1 {
            // the error path: allocation is allowed here
            return Err(ExternalStepError {
                message: format!(
                    "{}: {what} at t = {t_s} s returned {}: {}",
                    self.file,
                    log::status_name(s),
                    self.api.last_message("(no message logged)")
                ),
            });
        }
        Ok(())
    }
}

impl ExternalHost for FmiHost {
    fn instantiate(
        &self,
        block: &FmuBlock,
        start_s: f64,
        inputs: &[f64],
    ) -> Result<(Box<dyn ExternalModel>, Vec<f64>), ExternalInstantiateError> {
        let err = |e: FmuLoadError| ExternalInstantiateError {
            message: e.to_string(),
        };
        let (m, y0) = Unpacked::open(block)
            .and_then(|u| u.instantiate(start_s, inputs))
            .map_err(err)?;
        Ok((Box::new(m), y0))
    }
}
