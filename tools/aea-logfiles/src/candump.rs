//! `can.log` read back: candump `-l` lines, `(SECONDS.MICROS) CHANNEL ID#DATA`, as the
//! hub's recorder and `ClientRecorder` write them (`aea_can::candump_line`).
//!
//! ```
//! use aea_logfiles::candump::parse_line;
//! # fn main() -> Result<(), aea_logfiles::candump::CandumpReadError> {
//! let f = parse_line("(150.001000) vcan0 1A0#0102", "can.log", 1)?;
//! assert_eq!((f.id, f.extended, f.data()), (0x1A0, false, &[1u8, 2][..]));
//! assert_eq!(f.stamp_us, 150_001_000);
//! # Ok(()) }
//! ```

use std::io::BufRead;
use std::path::Path;

/// One logged classic CAN data frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoggedFrame {
    /// The log's stamp, microseconds since its epoch (simulation time in lock-step, Unix
    /// time in real time: whatever can.log says).
    pub stamp_us: u64,
    /// Identifier (11 or 29 bits).
    pub id: u32,
    /// A 29-bit identifier (8 hex digits in candump).
    pub extended: bool,
    /// Data length code, 0..=8 (classic CAN: the number of data bytes).
    pub dlc: u8,
    /// The data bytes, zero-padded to 8.
    pub bytes: [u8; 8],
}

impl LoggedFrame {
    /// The stamp in seconds.
    pub fn t_s(&self) -> f64 {
        self.stamp_us as f64 * 1e-6
    }

    /// The `dlc` data bytes.
    pub fn data(&self) -> &[u8] {
        &self.bytes[..usize::from(self.dlc)]
    }
}

/// Why a candump log could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CandumpReadError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {err}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        err: std::io::Error,
    },
    /// A line is not a candump `-l` classic CAN data frame.
    #[error("{path}:{line}: {field}: expected {expected}, found {found:?}")]
    Malformed {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// Which part of the line.
        field: &'static str,
        /// What was expected there.
        expected: &'static str,
        /// What the line holds there.
        found: String,
    },
}

fn bad(
    path: &str,
    line: usize,
    field: &'static str,
    expected: &'static str,
    found: &str,
) -> CandumpReadError {
    CandumpReadError::Malformed {
        path: path.to_string(),
        line,
        field,
        expected,
        found: found.chars().take(60).collect(),
    }
}

/// Parses one line (`path` and `line` only name it in an error).
pub fn parse_line(text: &str, path: &str, line: usize) -> Result<LoggedFrame, CandumpReadError> {
    let mut parts = text.split_whitespace();
    let (Some(stamp), Some(_channel), Some(frame), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(bad(
            path,
            line,
            "line",
            "`(SECONDS.MICROS) CHANNEL ID#DATA`",
            text,
        ));
    };
    let stamp_us = stamp
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .and_then(|s| s.split_once('.'))
        .filter(|(_, us)| us.len() == 6)
        .and_then(|(s, us)| Some(s.parse::<u64>().ok()? * 1_000_000 + us.parse::<u64>().ok()?))
        .ok_or_else(|| {
            bad(
                path,
                line,
                "timestamp",
                "(SECONDS.MICROS), 6 digits of microseconds",
                stamp,
            )
        })?;
    let (id_hex, data_hex) = frame
        .split_once('#')
        .ok_or_else(|| bad(path, line, "frame", "ID#DATA", frame))?;
    let extended = match id_hex.len() {
        3 => false,
        8 => true,
        _ => {
            return Err(bad(
                path,
                line,
                "id",
                "3 (standard) or 8 (extended) hex digits",
                id_hex,
            ));
        }
    };
    let id = u32::from_str_radix(id_hex, 16)
        .ok()
        .filter(|&id| {
            if extended {
                id <= 0x1FFF_FFFF
            } else {
                id <= 0x7FF
            }
        })
        .ok_or_else(|| {
            bad(
                path,
                line,
                "id",
                "a hex identifier of at most 11 or 29 bits",
                id_hex,
            )
        })?;
    if data_hex.starts_with(['R', '#']) {
        return Err(bad(
            path,
            line,
            "data",
            "a classic data frame (no remote or CAN FD frames)",
            data_hex,
        ));
    }
    if data_hex.len() % 2 != 0 || data_hex.len() > 16 {
        return Err(bad(
            path,
            line,
            "data",
            "0 to 8 bytes as pairs of hex digits",
            data_hex,
        ));
    }
    let mut bytes = [0u8; 8];
    for (i, b) in bytes.iter_mut().take(data_hex.len() / 2).enumerate() {
        *b = u8::from_str_radix(&data_hex[2 * i..2 * i + 2], 16)
            .map_err(|_| bad(path, line, "data", "hex digits", data_hex))?;
    }
    Ok(LoggedFrame {
        stamp_us,
        id,
        extended,
        dlc: (data_hex.len() / 2) as u8,
        bytes,
    })
}

/// Reads every frame of a candump `-l` log (blank lines are skipped).
pub fn read(path: &Path) -> Result<Vec<LoggedFrame>, CandumpReadError> {
    let name = path.display().to_string();
    let io = |err| CandumpReadError::Io {
        path: name.clone(),
        err,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut frames = Vec::new();
    for (i, l) in std::io::BufReader::with_capacity(1 << 16, file)
        .lines()
        .enumerate()
    {
        let l = l.map_err(io)?;
        if l.trim().is_empty() {
            continue;
        }
        frames.push(parse_line(&l, &name, i + 1)?);
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_standard_extended_and_empty_frames() {
        let f = parse_line("(1436509052.249713) can0 1ABCDEF0#", "x", 1).unwrap();
        assert_eq!((f.id, f.extended, f.dlc), (0x1ABC_DEF0, true, 0));
        assert_eq!(f.stamp_us, 1_436_509_052_249_713);
        let f = parse_line("(0.000001) vcan0 7FF#0011223344556677", "x", 1).unwrap();
        assert_eq!(f.data(), &[0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]);
    }

    #[test]
    fn malformed_lines_name_file_line_and_field() {
        for (line, field) in [
            ("(1.0) vcan0 123#00", "timestamp"),
            ("(1.000000) vcan0 1234#00", "id"),
            ("(1.000000) vcan0 800#00", "id"),
            ("(1.000000) vcan0 123#0", "data"),
            ("(1.000000) vcan0 123#R", "data"),
            ("(1.000000) vcan0 123#001122334455667788", "data"),
            ("(1.000000) vcan0 123", "frame"),
            ("garbage", "line"),
        ] {
            match parse_line(line, "can.log", 7) {
                Err(CandumpReadError::Malformed {
                    line: 7, field: f, ..
                }) => {
                    assert_eq!(f, field, "{line}")
                }
                other => panic!("{line}: {other:?}"),
            }
        }
        let e = parse_line("(1.000000) vcan0 12G#00", "can.log", 3).unwrap_err();
        assert!(e.to_string().starts_with("can.log:3: id: expected"), "{e}");
    }
}
