//! `aea fmu export`: the `.fmu` archive of the plant or the EMS, FMI 3.0 or 2.0, with
//! this crate's own shared library as its binary and the scenario in `resources/`.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use aea_fmu::description::FmiVersion;
//! use aea_fmu::export::{ExportOptions, export, find_library};
//! use aea_fmu::vars::Fmu;
//! let path = export(&ExportOptions {
//!     fmu: Fmu::Plant,
//!     fmi: FmiVersion::V3,
//!     scenario: "scenarios/paper.toml".into(),
//!     out_dir: "fmus".into(),
//!     library: find_library()?,
//! })?;
//! assert!(path.ends_with("aea_plant.fmu"));
//! # Ok(()) }
//! ```

use crate::description::{DescriptionInput, FmiVersion, model_description};
use crate::model::{MISSION_FILE, SCENARIO_FILE, ems_params, plant_params};
use crate::vars::Fmu;
use plant_emulator::scenario::Scenario;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The shared library's file name (`cargo build` puts it in `target/<profile>/`).
pub const LIBRARY_FILE: &str = "libaea_fmu.so";

/// What to export.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The plant or the EMS.
    pub fmu: Fmu,
    /// FMI version.
    pub fmi: FmiVersion,
    /// The scenario whose files go into `resources/` and whose values become the
    /// parameters' start values.
    pub scenario: PathBuf,
    /// Folder that receives `<modelIdentifier>.fmu` (created if missing).
    pub out_dir: PathBuf,
    /// This crate's shared library ([`find_library`]).
    pub library: PathBuf,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum FmuExportError {
    /// The scenario does not load (bad input: exit status 2).
    #[error("{0}")]
    Scenario(String),
    /// The shared library is not where it should be.
    #[error("{0}")]
    Library(String),
    /// Writing the archive failed.
    #[error("{0}")]
    Write(String),
}

/// `libaea_fmu.so` next to the running executable (`target/<profile>/aea` and
/// `target/<profile>/libaea_fmu.so`; a test binary in `target/<profile>/deps/` looks one
/// folder up too).
pub fn find_library() -> Result<PathBuf, FmuExportError> {
    let exe = std::env::current_exe().map_err(|e| {
        FmuExportError::Library(format!("cannot locate the running executable: {e}"))
    })?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    for d in [Some(dir), dir.parent()].into_iter().flatten() {
        let p = d.join(LIBRARY_FILE);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(FmuExportError::Library(format!(
        "{}: not found next to {}: build it with `cargo build -p aea-fmu` (same profile)",
        dir.join(LIBRARY_FILE).display(),
        exe.display()
    )))
}

/// The scenario's TOML with its mission pointing at `resources/mission.csv`, and the
/// mission's own path.
fn packed_scenario(path: &Path) -> Result<(String, PathBuf), FmuExportError> {
    let bad = |e: String| FmuExportError::Scenario(format!("{}: {e}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
    let mission = match table.get("mission") {
        Some(toml::Value::String(m)) => path.parent().unwrap_or(Path::new(".")).join(m),
        _ => {
            return Err(bad(
                "field `mission`: expected the path of a mission CSV".into()
            ));
        }
    };
    table.insert("mission".into(), toml::Value::String(MISSION_FILE.into()));
    let text = toml::to_string(&table).map_err(|e| bad(e.to_string()))?;
    Ok((text, mission))
}

/// Writes `<out_dir>/<modelIdentifier>.fmu` and returns its path.
pub fn export(o: &ExportOptions) -> Result<PathBuf, FmuExportError> {
    let scen = Scenario::load(&o.scenario).map_err(|e| FmuExportError::Scenario(e.to_string()))?;
    let (scenario_text, mission_path) = packed_scenario(&o.scenario)?;
    let mission = std::fs::read(&mission_path).map_err(|e| {
        FmuExportError::Scenario(format!("{}: cannot read: {e}", mission_path.display()))
    })?;
    let library = std::fs::read(&o.library).map_err(|e| {
        FmuExportError::Library(format!("{}: cannot read: {e}", o.library.display()))
    })?;
    let params = match o.fmu {
        Fmu::Plant => plant_params(&scen),
        Fmu::Ems => ems_params(Some(&scen)),
    };
    let xml = model_description(&DescriptionInput {
        fmu: o.fmu,
        fmi: o.fmi,
        params,
        stop_time_s: scen.timing.end_s,
        scenario: scen.name.clone(),
    });
    let id = o.fmu.model_identifier();
    std::fs::create_dir_all(&o.out_dir).map_err(|e| {
        FmuExportError::Write(format!("{}: cannot create: {e}", o.out_dir.display()))
    })?;
    let path = o.out_dir.join(format!("{id}.fmu"));
    let werr = |e: String| FmuExportError::Write(format!("{}: {e}", path.display()));
    let tmp = path.with_extension("fmu.part");
    let file = std::fs::File::create(&tmp).map_err(|e| werr(e.to_string()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        // The fastest level: a debug library of 30 MB packs in a second, and the
        // archive is still a third of it.
        .compression_level(Some(1))
        .unix_permissions(0o644);
    let entries: [(String, &[u8]); 4] = [
        ("modelDescription.xml".into(), xml.as_bytes()),
        (
            format!("binaries/{}/{id}.so", o.fmi.platform_dir()),
            &library,
        ),
        (
            format!("resources/{SCENARIO_FILE}"),
            scenario_text.as_bytes(),
        ),
        (format!("resources/{MISSION_FILE}"), &mission),
    ];
    for (name, data) in entries {
        let opts = if name.ends_with(".so") {
            opts.unix_permissions(0o755)
        } else {
            opts
        };
        zip.start_file(name, opts)
            .map_err(|e| werr(e.to_string()))?;
        zip.write_all(data).map_err(|e| werr(e.to_string()))?;
    }
    zip.finish().map_err(|e| werr(e.to_string()))?;
    std::fs::rename(&tmp, &path).map_err(|e| werr(e.to_string()))?;
    Ok(path)
}
