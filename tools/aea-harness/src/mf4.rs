//! The bench-tool files of a run, written from what the run recorded once its own files
//! are finished: `run.mf4` (the trace's channels, named as `trace.csv`'s columns, with
//! units and comments from `plant_emulator::record::trace`, and every frame of `can.log`
//! as an ASAM bus-logging `CAN_DataFrame` group with `aea.dbc` attached) and, at
//! `aea run --can-log-format blf|asc`, `can.blf` / `can.asc` beside `can.log`.
//!
//! Both are written after `trace.csv` and `can.log`, from them, so a failure here loses
//! nothing recorded: the callers report it on one line and go on.
//!
//! ```no_run
//! # fn main() -> Result<(), aea_harness::HarnessError> {
//! let rows: Vec<plant_emulator::record::trace::Row> = Vec::new();
//! let dir = std::path::Path::new("runs/paper");
//! aea_harness::mf4::write_run_mf4(dir, &rows, Some(&dir.join("can.log")), "vcan0")?;
//! # Ok(()) }
//! ```

use crate::HarnessError;
use aea_logfiles::mf4::{CanGroup, Channel, Mf4File, SignalGroup};
use aea_logfiles::{ConvertError, LogFormat, candump};
use plant_emulator::record::trace;
use std::path::{Path, PathBuf};

/// The CAN contract, attached to `run.mf4`.
pub const DBC_TEXT: &str = include_str!("../../../can_dbc/aea.dbc");

/// What [`write_run_mf4`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mf4Written {
    /// Trace records.
    pub records: usize,
    /// CAN frames (`None`: no CAN group, the run had no bus).
    pub frames: Option<usize>,
}

/// Writes `DIR/run.mf4` from the trace rows and, when given, every frame of `can_log`
/// (`bus`: the interface the frames were on). `aea simulate` has no bus: its file has no
/// CAN group.
pub fn write_run_mf4<R: AsRef<[f32]>>(
    dir: &Path,
    rows: &[R],
    can_log: Option<&Path>,
    bus: &str,
) -> Result<Mf4Written, HarnessError> {
    let frames = match can_log {
        Some(p) => {
            Some(candump::read(p).map_err(|e| HarnessError::failed(format!("run.mf4: {e}")))?)
        }
        None => None,
    };
    let channels: Vec<Channel> = trace::COLUMNS
        .iter()
        .zip(trace::COMMENTS)
        .map(|(name, comment)| Channel {
            name,
            unit: trace::unit(name),
            comment,
        })
        .collect();
    let file = Mf4File {
        signals: Some(SignalGroup {
            name: "trace",
            channels: &channels,
            rows,
        }),
        can: frames.as_deref().map(|f| CanGroup {
            frames: f,
            bus,
            dbc: Some(("aea.dbc", DBC_TEXT.as_bytes())),
            time_comment: "the can.log stamp: simulation time in lock-step, Unix time in real time",
        }),
        comment: "aea-hil run: the trace (t_s is simulation time) and the CAN bus of the run",
    };
    let path = dir.join("run.mf4");
    aea_logfiles::mf4::write(&path, &file)
        .map_err(|e| HarnessError::failed(format!("run.mf4: {e}")))?;
    Ok(Mf4Written {
        records: rows.len(),
        frames: frames.map(|f| f.len()),
    })
}

/// [`write_run_mf4`], a failure reported on one line of stderr (`who`: the command) and
/// otherwise ignored: `trace.csv` and `can.log` stay whole.
pub fn write_run_mf4_or_report<R: AsRef<[f32]>>(
    who: &str,
    dir: &Path,
    rows: &[R],
    can_log: Option<&Path>,
    bus: &str,
) -> Option<Mf4Written> {
    match write_run_mf4(dir, rows, can_log, bus) {
        Ok(w) => Some(w),
        Err(e) => {
            eprintln!("{who}: error: {e} (trace.csv and can.log are kept)");
            None
        }
    }
}

/// Writes `DIR/can.blf` or `DIR/can.asc` from `DIR/can.log` (nothing for candump, which
/// is `can.log` itself); the file written.
pub fn write_can_log_as(dir: &Path, format: LogFormat) -> Result<Option<PathBuf>, HarnessError> {
    if format == LogFormat::Candump {
        return Ok(None);
    }
    let out = dir.join(format!("can.{}", format.extension()));
    aea_logfiles::convert(&dir.join("can.log"), format, &out).map_err(|e| match e {
        ConvertError::Read(e) => HarnessError::failed(e),
        w @ ConvertError::Write { .. } => HarnessError::failed(w),
    })?;
    Ok(Some(out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_emulator::ports::{Commands, Measurements};

    #[test]
    fn run_mf4_from_rows_and_can_log_and_a_bad_log_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("aea-harness-mf4-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rows = vec![trace::row(&Measurements::default(), &Commands::default()); 3];
        let log = dir.join("can.log");
        std::fs::write(
            &log,
            "(150.000000) vcan0 020#0102\n(150.001000) vcan0 021#\n",
        )
        .unwrap();
        let w = write_run_mf4(&dir, &rows, Some(&log), "vcan0").unwrap();
        assert_eq!(
            w,
            Mf4Written {
                records: 3,
                frames: Some(2)
            }
        );
        let bytes = std::fs::read(dir.join("run.mf4")).unwrap();
        assert_eq!(&bytes[..12], b"MDF     4.10");
        let dbc = DBC_TEXT.as_bytes();
        assert!(
            bytes.windows(dbc.len()).any(|x| x == dbc),
            "the DBC is embedded"
        );
        std::fs::remove_file(dir.join("run.mf4")).unwrap();
        std::fs::write(
            &log,
            "(150.000000) vcan0 020#0102\n(150.001000) vcan0 02#\n",
        )
        .unwrap();
        let e = write_run_mf4(&dir, &rows, Some(&log), "vcan0").unwrap_err();
        assert!(e.to_string().contains("can.log:2: id: expected"), "{e}");
        assert!(!dir.join("run.mf4").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
