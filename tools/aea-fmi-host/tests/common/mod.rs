//! Helpers of the host's tests: the test FMU built with the project's builder.

#![allow(dead_code)]

use plant_emulator::external::{FmuBlock, ParamValue, PlantPort, PlantSignal, Replaces};
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds the test FMU for `fmi` into `dir` with the project's builder.
pub fn build(dir: &Path, fmi: u8, extra: &str) -> PathBuf {
    let code = format!(
        "import sys; sys.path.insert(0, {hil:?}); from pathlib import Path; \
         from fmu_build import build_fmu; print(build_fmu(Path({dir:?}), {fmi}{extra}))",
        hil = repo().join("hil_tests").display().to_string(),
        dir = dir.display().to_string(),
    );
    let out = std::process::Command::new("python3")
        .args(["-c", &code])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}

pub fn block(path: PathBuf, params: Vec<(&str, ParamValue)>) -> FmuBlock {
    FmuBlock {
        path,
        replaces: Replaces::None,
        channel: 2,
        step_s: 0.01,
        step_frames: 10,
        inputs: vec![
            ("v_supply".into(), PlantSignal::ChannelVoltageV),
            ("mode".into(), PlantSignal::EcsModeCmd),
        ],
        outputs: vec![("p_elec".into(), PlantPort::ChannelPowerW)],
        parameters: params
            .into_iter()
            .map(|(n, v)| (n.to_string(), v))
            .collect(),
    }
}
