//! Scenario files (`scenarios/*.toml`): which level each system runs at, the
//! EPGS rating and engine failure, the enabling sequence, the mission profile
//! (a CSV next to the TOML) and the EMS settings the firmware side reads.
//!
//! ```no_run
//! # fn main() -> Result<(), plant_emulator::scenario::ScenarioLoadError> {
//! let scen = plant_emulator::scenario::Scenario::load("scenarios/paper.toml")?;
//! assert_eq!(scen.ems.threshold_kw, 105.0);
//! # Ok(()) }
//! ```

use crate::mission::Mission;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Modelling level of one system (paper, section 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Architectural: steady state and dynamics up to 1 Hz.
    Level1,
    /// Functional: dynamics up to 100 Hz.
    Level2,
}

/// Level per system.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Levels {
    /// Generator, rectifier, control unit and DC link.
    pub epgs: Level,
    /// Flight-control actuators.
    pub fcs: Level,
    /// Landing-gear actuators.
    pub lgs: Level,
    /// Ice protection.
    pub ips: Level,
    /// Environmental control.
    pub ecs: Level,
    /// Cabin thermal and pressure model with its temperature controller.
    pub cabin: Level,
    /// Other systems (equipment, lights, entertainment, avionics).
    pub other: Level,
}

impl Levels {
    /// Every system at the same level.
    pub fn all(l: Level) -> Self {
        Levels {
            epgs: l,
            fcs: l,
            lgs: l,
            ips: l,
            ecs: l,
            cabin: l,
            other: l,
        }
    }
}

/// Electrical power generation system.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpgsConfig {
    /// Maximum continuous power rating of one generator, kW.
    pub rating_kw: f64,
    /// Generators on board (one per engine).
    pub generators: u32,
    /// One engine failed: its generator is lost, on-board power halved.
    pub engine_failed: bool,
    /// Regulated bus voltage, V.
    #[serde(default = "default_voltage")]
    pub voltage_v: f64,
    /// Current limit as a multiple of rated current (short-time overload rating).
    #[serde(default = "default_overload")]
    pub current_limit_pu: f64,
}

fn default_voltage() -> f64 {
    270.0
}
fn default_overload() -> f64 {
    1.5
}

impl EpgsConfig {
    /// Generators on line at the start (one less with an engine failed).
    pub fn online_generators(&self) -> u32 {
        if self.engine_failed {
            self.generators.saturating_sub(1)
        } else {
            self.generators
        }
    }

    /// Rating online, kW (halved by an engine failure on a twin).
    pub fn online_rating_kw(&self) -> f64 {
        self.rating_kw * f64::from(self.online_generators())
    }
}

/// Enabling sequence (paper Table 2), absolute times in s.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnableTimes {
    /// EMS and EPGS.
    pub epgs_s: f64,
    /// Other systems.
    pub other_s: f64,
    /// FCS and LGS.
    pub fcs_lgs_s: f64,
    /// ECS.
    pub ecs_s: f64,
    /// Cabin thermal model.
    pub cabin_s: f64,
    /// IPS, also the test start.
    pub ips_s: f64,
}

impl EnableTimes {
    /// The enabling times in the paper's order (Table 2: EPGS, other systems, FCS and
    /// LGS, ECS, cabin, IPS), s; a valid scenario has them non-decreasing.
    pub fn sequence(&self) -> [f64; 6] {
        [
            self.epgs_s,
            self.other_s,
            self.fcs_lgs_s,
            self.ecs_s,
            self.cabin_s,
            self.ips_s,
        ]
    }
}

impl Default for EnableTimes {
    fn default() -> Self {
        EnableTimes {
            epgs_s: 0.0,
            other_s: 10.0,
            fcs_lgs_s: 20.0,
            ecs_s: 30.0,
            cabin_s: 40.0,
            ips_s: 150.0,
        }
    }
}

/// Run timing.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// End of the test, absolute s.
    pub end_s: f64,
    /// Trace sample period, s.
    #[serde(default = "default_trace")]
    pub trace_period_s: f64,
}

fn default_trace() -> f64 {
    0.1
}

/// Aircraft data used by the cabin model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AircraftConfig {
    /// Passengers on board.
    pub passengers: u32,
    /// Crew (2 flight + cabin crew).
    pub crew: u32,
}

/// EMS settings: parsed and exposed for the firmware side, not used by the plant.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmsConfig {
    /// Power above which the EMS acts with one generator at its full rating
    /// (`epgs.rating_kw`), kW: the point of its limit rule (see [`LimitKind`]), the
    /// limit while the generation on line is not known, and the reference of the
    /// summary's threshold figures.
    pub threshold_kw: f64,
    /// How the EMS's limit follows the generation on line. Default `"available"`.
    #[serde(default)]
    pub limit: LimitKind,
    /// Strategy name (e.g. "paper").
    #[serde(default = "default_strategy")]
    pub strategy: String,
    /// Lowest IPS supply fraction the EMS may command.
    #[serde(default = "default_ips_min")]
    pub ips_min_fraction: f64,
    /// Hysteresis below the threshold before loads are restored, kW.
    #[serde(default)]
    pub restore_hysteresis_kw: f64,
}

/// How the EMS's limit on the total power follows the generation on line (`[ems] limit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LimitKind {
    /// The same fraction of the continuous power the generators on line can give
    /// (`EPGS_Capability`) that `threshold_kw` is of one generator's rating: the
    /// paper's 105 kW of 160 kW is 105 kW with one generator, 210 kW with two, 63 kW
    /// with one derated to 60 %.
    #[default]
    Available,
    /// `threshold_kw` whatever the generation: an override.
    Fixed,
}

fn default_strategy() -> String {
    "paper".to_string()
}
fn default_ips_min() -> f64 {
    0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    mission: PathBuf,
    timing: Timing,
    levels: Levels,
    epgs: EpgsConfig,
    #[serde(default)]
    enable: EnableTimes,
    aircraft: AircraftConfig,
    ems: EmsConfig,
    #[serde(default)]
    events: Vec<toml::Spanned<crate::events::RawEvent>>,
    #[serde(default)]
    fmu: Vec<crate::external::RawFmu>,
}

/// A loaded scenario: configuration plus its mission profile.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Short name (used for `runs/<name>/`).
    pub name: String,
    /// Free text.
    pub description: String,
    /// The TOML file it came from (empty if built in code).
    pub source: PathBuf,
    /// Run timing.
    pub timing: Timing,
    /// Level per system.
    pub levels: Levels,
    /// EPGS.
    pub epgs: EpgsConfig,
    /// Enabling sequence.
    pub enable: EnableTimes,
    /// Aircraft.
    pub aircraft: AircraftConfig,
    /// EMS settings (for the firmware).
    pub ems: EmsConfig,
    /// Mission profile.
    pub mission: Mission,
    /// The event schedule (`[[events]]`), sorted by time: applied by the plant.
    pub events: Vec<crate::events::Event>,
    /// Co-simulation units put into the plant (`[[fmu]]`, docs/fmi.md).
    pub fmu: Vec<crate::external::FmuBlock>,
}

/// Why a scenario could not be loaded. Each message names the file, the field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioLoadError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// File.
        file: String,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax or schema error (unknown key, wrong type, missing field).
    #[error("{file}: {message}")]
    Syntax {
        /// File.
        file: String,
        /// The parser's description, naming the key.
        message: String,
    },
    /// A value out of its range.
    #[error("{file}: field `{field}`: expected {expected}")]
    Invalid {
        /// File.
        file: String,
        /// Field path.
        field: String,
        /// What was expected.
        expected: String,
    },
    /// A bad `[[events]]` entry.
    #[error("{file}: line {line}: field `events[{index}].{field}`: expected {expected}")]
    Event {
        /// Scenario file.
        file: String,
        /// Line of the event's table (1-based).
        line: usize,
        /// The event's index in the file (0-based).
        index: usize,
        /// Its field.
        field: String,
        /// What was expected.
        expected: String,
    },
    /// A bad mission profile row or column.
    #[error("{file}: line {line}: field `{field}`: expected {expected}")]
    Mission {
        /// Mission CSV file.
        file: String,
        /// Line number (1-based, header = 1).
        line: usize,
        /// Column.
        field: String,
        /// What was expected.
        expected: String,
    },
}

impl Scenario {
    /// Loads a scenario TOML and the mission CSV it names (relative to the TOML).
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioLoadError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioLoadError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_toml_str(&text, path, Mission::load)
    }

    /// Parses and checks a scenario held in memory. `source` is the file it stands
    /// for (named in the errors; `mission` is relative to its folder);
    /// `load_mission` gets the mission CSV's path and loads it ([`Mission::load`]
    /// reads the file, a test or a fuzzer may hand out a mission it holds).
    pub fn from_toml_str(
        text: &str,
        source: &Path,
        load_mission: impl FnOnce(&Path) -> Result<Mission, ScenarioLoadError>,
    ) -> Result<Scenario, ScenarioLoadError> {
        let path = source;
        let file = path.display().to_string();
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioLoadError::Syntax {
            file: file.clone(),
            message: e.message().trim().to_string() + &span_note(text, e.span()),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mission_path = dir.join(&raw.mission);
        let fmu = crate::external::blocks(raw.fmu, &file, dir)?;
        let mission = load_mission(&mission_path)?;
        let end_s = mission.points().last().map_or(0.0, |p| p.t_s);
        let raw_events: Vec<_> = raw.events.iter().map(|e| e.get_ref()).collect();
        let events =
            crate::events::parse(&raw_events, raw.epgs.generators, end_s).map_err(|e| {
                let span = raw.events[e.index].span();
                ScenarioLoadError::Event {
                    file: file.clone(),
                    line: text[..span.start.min(text.len())].matches('\n').count() + 1,
                    index: e.index,
                    field: e.field.to_string(),
                    expected: e.expected,
                }
            })?;
        let scen = Scenario {
            name: raw.name,
            description: raw.description,
            source: path.to_path_buf(),
            timing: raw.timing,
            levels: raw.levels,
            epgs: raw.epgs,
            enable: raw.enable,
            aircraft: raw.aircraft,
            ems: raw.ems,
            mission,
            events,
            fmu,
        };
        scen.validate(&file)?;
        Ok(scen)
    }

    fn validate(&self, file: &str) -> Result<(), ScenarioLoadError> {
        let bad = |field: &str, expected: &str| {
            Err(ScenarioLoadError::Invalid {
                file: file.to_string(),
                field: field.to_string(),
                expected: expected.to_string(),
            })
        };
        let e = &self.epgs;
        if !(e.rating_kw.is_finite() && e.rating_kw > 0.0) {
            return bad("epgs.rating_kw", "a power in kW > 0");
        }
        if e.generators == 0 || (e.engine_failed && e.generators < 2) {
            return bad(
                "epgs.generators",
                "at least 1 (at least 2 with engine_failed = true)",
            );
        }
        if e.generators as usize > crate::events::MAX_GENERATORS {
            return bad("epgs.generators", "at most 4 generators");
        }
        if !(200.0..=300.0).contains(&e.voltage_v) {
            return bad(
                "epgs.voltage_v",
                "a 270 VDC-class bus voltage in 200..300 V",
            );
        }
        if !(1.0..=3.0).contains(&e.current_limit_pu) {
            return bad(
                "epgs.current_limit_pu",
                "a multiple of rated current in 1..3",
            );
        }
        let seq = self.enable.sequence();
        if seq.iter().any(|t| !t.is_finite() || *t < 0.0) || seq.windows(2).any(|w| w[1] < w[0]) {
            return bad(
                "enable",
                "non-decreasing times >= 0 s in the order of Table 2 (epgs, other, fcs_lgs, ecs, cabin, ips)",
            );
        }
        if self.timing.end_s.is_nan() || self.timing.end_s <= self.enable.ips_s {
            return bad(
                "timing.end_s",
                "an end time after the test start (enable.ips_s)",
            );
        }
        if !(self.timing.trace_period_s >= 0.001 && self.timing.trace_period_s <= 10.0) {
            return bad("timing.trace_period_s", "a period in 0.001..10 s");
        }
        if self.aircraft.passengers > 200 {
            return bad("aircraft.passengers", "0..200");
        }
        if self.ems.threshold_kw.is_nan() || self.ems.threshold_kw <= 0.0 {
            return bad("ems.threshold_kw", "a power in kW > 0");
        }
        if self.ems.limit == LimitKind::Available
            && !(self.ems.threshold_kw <= self.epgs.rating_kw && self.epgs.rating_kw > 0.0)
        {
            return bad(
                "ems.threshold_kw",
                "a power in kW at most epgs.rating_kw with limit = \"available\" (the limit is this fraction of the rating on line; limit = \"fixed\" takes any)",
            );
        }
        if !(0.0..=1.0).contains(&self.ems.ips_min_fraction) {
            return bad("ems.ips_min_fraction", "a fraction in 0..1");
        }
        Ok(())
    }

    /// Test start (absolute s): the IPS enabling time.
    pub fn test_start_s(&self) -> f64 {
        self.enable.ips_s
    }
}

fn span_note(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(r) => {
            let line = text[..r.start.min(text.len())].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        None => String::new(),
    }
}
