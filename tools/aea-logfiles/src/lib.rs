//! The measurement files of a run, in the formats bench tools open:
//!
//! - [`candump`]: `can.log` (candump `-l`) read back into frames;
//! - [`mf4`]: `run.mf4`, ASAM MDF 4.10 with the trace's channels and the CAN traffic as
//!   an ASAM bus-logging `CAN_DataFrame` group, the DBC attached;
//! - [`blf`], [`asc`]: Vector BLF and ASC of a CAN log;
//! - [`convert`]: a candump log into one of the others (`aea convert`).
//!
//! ```no_run
//! use aea_logfiles::{LogFormat, convert};
//! # fn main() -> Result<(), aea_logfiles::ConvertError> {
//! let frames = convert(
//!     "runs/paper/can.log".as_ref(),
//!     LogFormat::Blf,
//!     "runs/paper/can.blf".as_ref(),
//! )?;
//! println!("{frames} frames");
//! # Ok(()) }
//! ```

pub mod asc;
pub mod blf;
pub mod candump;
pub mod mf4;

use std::path::Path;

/// A CAN log format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// candump `-l` text (`can.log`).
    Candump,
    /// Vector BLF.
    Blf,
    /// Vector ASC.
    Asc,
}

impl LogFormat {
    /// The file extension (`log`, `blf`, `asc`).
    pub fn extension(self) -> &'static str {
        match self {
            Self::Candump => "log",
            Self::Blf => "blf",
            Self::Asc => "asc",
        }
    }
}

/// Why a CAN log could not be converted.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// The input is missing or not a candump log (bad input).
    #[error(transparent)]
    Read(#[from] candump::CandumpReadError),
    /// The output could not be written.
    #[error("{path}: cannot write: {err}")]
    Write {
        /// The output file.
        path: String,
        /// The I/O error.
        err: std::io::Error,
    },
}

/// Writes `frames` to `out` in `format` (to `OUT.part`, then renamed).
pub fn write_frames(
    frames: &[candump::LoggedFrame],
    format: LogFormat,
    out: &Path,
    channel: &str,
) -> Result<(), ConvertError> {
    let werr = |err| ConvertError::Write {
        path: out.display().to_string(),
        err,
    };
    let bytes = match format {
        LogFormat::Blf => blf::to_bytes(frames).map_err(werr)?,
        LogFormat::Asc => asc::to_string(frames).into_bytes(),
        LogFormat::Candump => {
            let mut s = String::with_capacity(frames.len() * 40);
            for f in frames {
                use std::fmt::Write;
                let id = if f.extended {
                    format!("{:08X}", f.id)
                } else {
                    format!("{:03X}", f.id)
                };
                let _ = write!(
                    s,
                    "({}.{:06}) {channel} {id}#",
                    f.stamp_us / 1_000_000,
                    f.stamp_us % 1_000_000
                );
                for b in f.data() {
                    let _ = write!(s, "{b:02X}");
                }
                s.push('\n');
            }
            s.into_bytes()
        }
    };
    let mut tmp = out.as_os_str().to_owned();
    tmp.push(".part");
    std::fs::write(&tmp, bytes).map_err(werr)?;
    std::fs::rename(&tmp, out).map_err(werr)
}

/// Converts the candump log `input` into `out` in `format`; the number of frames.
pub fn convert(input: &Path, format: LogFormat, out: &Path) -> Result<usize, ConvertError> {
    let frames = candump::read(input)?;
    write_frames(&frames, format, out, "can0")?;
    Ok(frames.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_frame() -> impl Strategy<Value = candump::LoggedFrame> {
        (
            any::<u64>(),
            any::<bool>(),
            any::<u32>(),
            proptest::collection::vec(any::<u8>(), 0..=8),
        )
            .prop_map(|(t, extended, id, data)| {
                let mut bytes = [0; 8];
                bytes[..data.len()].copy_from_slice(&data);
                candump::LoggedFrame {
                    stamp_us: t % 4_000_000_000_000_000,
                    id: if extended {
                        id & 0x1FFF_FFFF
                    } else {
                        id & 0x7FF
                    },
                    extended,
                    dlc: data.len() as u8,
                    bytes,
                }
            })
    }

    proptest! {
        #[test]
        fn a_written_candump_line_reads_back_as_the_frame(f in any_frame()) {
            let dir = std::env::temp_dir().join(format!("aea-logfiles-p{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let out = dir.join("one.log");
            write_frames(&[f], LogFormat::Candump, &out, "vcan0").unwrap();
            prop_assert_eq!(candump::read(&out).unwrap(), vec![f]);
        }
    }

    #[test]
    fn candump_round_trips_and_bad_input_is_a_read_error() {
        let dir = std::env::temp_dir().join(format!("aea-logfiles-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("can.log");
        let text = "(150.000000) can0 1A0#0102\n(150.001000) can0 1ABCDEF0#\n";
        std::fs::write(&log, text).unwrap();
        let out = dir.join("copy.log");
        assert_eq!(convert(&log, LogFormat::Candump, &out).unwrap(), 2);
        assert_eq!(std::fs::read_to_string(&out).unwrap(), text);
        assert!(matches!(
            convert(&dir.join("missing.log"), LogFormat::Blf, &out),
            Err(ConvertError::Read(candump::CandumpReadError::Io { .. }))
        ));
        std::fs::write(&log, "(1.000000) can0 1A0#01\nnonsense\n").unwrap();
        let e = convert(&log, LogFormat::Asc, &out).unwrap_err();
        assert!(e.to_string().contains("can.log:2: line: expected"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
