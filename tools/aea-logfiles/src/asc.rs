//! Vector ASC (ASCII logging format) for CANalyzer and SavvyCAN, written natively: the
//! `date` / `base hex timestamps absolute` header, one `Begin Triggerblock`, then one
//! line a frame, `SECONDS CHANNEL ID[x] Rx d DLC BYTES`, stamped in seconds from the
//! measurement start (the first stamp truncated to the header's milliseconds, or 0 for
//! a lock-step log counting simulation time). The layout is python-can's `can.io.asc`
//! (which reads it back in `hil_tests/test_convert.py`).
//!
//! ```
//! use aea_logfiles::{asc, candump::parse_line};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let f = parse_line("(150.000250) vcan0 1A0#DEAD", "x", 1)?;
//! assert!(asc::to_string(&[f]).contains(" 150.000250 1  1A0             Rx   d 2 DE AD\n"));
//! # Ok(()) }
//! ```

use crate::blf::systemtime;
use crate::candump::LoggedFrame;
use std::fmt::Write;

const WALL_CLOCK_FROM_S: u64 = 631_152_000;
const DAYS: [&str; 7] = ["Sun", "Mon", "Tue", "Wed", "Thu", "Fri", "Sat"];
const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];

/// `Wed Dec 16 20:42:47.123 2026` (UTC) of a Unix time in ms.
fn date(ms: u64) -> String {
    let [y, mo, wd, d, h, mi, s, ms] = systemtime(ms);
    format!(
        "{} {} {d:02} {h:02}:{mi:02}:{s:02}.{ms:03} {y}",
        DAYS[usize::from(wd)],
        MONTHS[usize::from(mo - 1)]
    )
}

/// The whole ASC file of `frames` (channel 1).
pub fn to_string(frames: &[LoggedFrame]) -> String {
    let first_us = frames.first().map_or(0, |f| f.stamp_us);
    let start_us = if first_us / 1_000_000 >= WALL_CLOCK_FROM_S {
        first_us / 1000 * 1000
    } else {
        0
    };
    let start = date(start_us / 1000);
    let mut s = String::with_capacity(128 + frames.len() * 60);
    let _ = writeln!(s, "date {start}");
    s.push_str("base hex  timestamps absolute\n");
    s.push_str("internal events logged\n");
    s.push_str("// version 9.0.0\n");
    let _ = writeln!(s, "Begin Triggerblock {start}");
    s.push_str("   0.000000 Start of measurement\n");
    for f in frames {
        let us = f.stamp_us.saturating_sub(start_us);
        let id = if f.extended {
            format!("{:X}x", f.id)
        } else {
            format!("{:X}", f.id)
        };
        let _ = write!(
            s,
            "{:>4}.{:06} 1  {id:<15} Rx   d {:x}",
            us / 1_000_000,
            us % 1_000_000,
            f.dlc
        );
        for b in f.data() {
            let _ = write!(s, " {b:02X}");
        }
        s.push('\n');
    }
    s.push_str("End TriggerBlock\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candump::parse_line;

    #[test]
    fn lines_and_header() {
        let a = parse_line("(1797453767.123456) vcan0 1ABCDEF0#0102", "x", 1).unwrap();
        let b = parse_line("(1797453768.000001) vcan0 7FF#", "x", 2).unwrap();
        let t = to_string(&[a, b]);
        assert!(t.starts_with("date Wed Dec 16 20:42:47.123 2026\n"), "{t}");
        assert!(
            t.contains("\n   0.000456 1  1ABCDEF0x       Rx   d 2 01 02\n"),
            "{t}"
        );
        assert!(
            t.contains("\n   0.877001 1  7FF             Rx   d 0\n"),
            "{t}"
        );
        assert!(t.ends_with("End TriggerBlock\n"));
    }
}
