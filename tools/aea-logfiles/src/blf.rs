//! Vector BLF (binary logging format) for CANalyzer, CANoe and SavvyCAN, written natively
//! so that `aea` needs no Python: a 144-byte `LOGG` file header, then `LOG_CONTAINER`
//! objects (type 10, zlib-compressed) each holding up to 128 KiB of `CAN_MESSAGE`
//! objects (type 1: channel, flags, DLC, id with bit 31 for extended, 8 data bytes),
//! stamped in nanoseconds (`TIME_ONE_NANS`) from the measurement start in the header.
//! The layout is the one python-can's `can.io.blf` reads and writes (and checks this
//! writer in `hil_tests/test_convert.py`).
//!
//! ```
//! use aea_logfiles::{blf, candump::parse_line};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let f = parse_line("(1.000000) vcan0 123#DEAD", "x", 1)?;
//! let bytes = blf::to_bytes(&[f])?;
//! assert_eq!(&bytes[..4], b"LOGG");
//! # Ok(()) }
//! ```

use crate::candump::LoggedFrame;
use std::io::Write;

const FILE_HEADER_SIZE: usize = 144;
const OBJ_HEADER_BASE: usize = 16;
const OBJ_HEADER_V1: usize = 16;
const CAN_MSG: usize = 16;
const LOG_CONTAINER: u32 = 10;
const CAN_MESSAGE: u32 = 1;
const ZLIB_DEFLATE: u16 = 2;
const TIME_ONE_NANS: u32 = 2;
const CAN_MSG_EXT: u32 = 0x8000_0000;
/// Uncompressed bytes per container (python-can's and CANoe's size).
const MAX_CONTAINER: usize = 128 * 1024;
/// Stamps before 1990 are not wall-clock time (lock-step logs count simulation time from
/// 0): the header then holds a zero SYSTEMTIME and the objects the stamps themselves, as
/// python-can does.
const WALL_CLOCK_FROM_S: u64 = 631_152_000;

/// SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms) of a Unix time in
/// ms, UTC. Written by hand: a calendar crate for one civil-from-days conversion
/// (Howard Hinnant's algorithm) is not worth the dependency.
pub(crate) fn systemtime(ms: u64) -> [u16; 8] {
    let days = (ms / 86_400_000) as i64;
    let rem = ms % 86_400_000;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    let weekday = (days + 4).rem_euclid(7); // 1970-01-01 was a Thursday; Sunday = 0
    [
        year as u16,
        month as u16,
        weekday as u16,
        day as u16,
        (rem / 3_600_000) as u16,
        (rem / 60_000 % 60) as u16,
        (rem / 1000 % 60) as u16,
        (rem % 1000) as u16,
    ]
}

fn header(
    out: &mut Vec<u8>,
    file_size: u64,
    uncompressed: u64,
    objects: u32,
    span_ms: Option<(u64, u64)>,
) {
    out.clear();
    out.extend_from_slice(b"LOGG");
    out.extend_from_slice(&(FILE_HEADER_SIZE as u32).to_le_bytes());
    // application id 5 (python-can's), application version 0.0.0, binlog 2.6.8.1
    out.extend_from_slice(&[5, 0, 0, 0, 2, 6, 8, 1]);
    out.extend_from_slice(&file_size.to_le_bytes());
    out.extend_from_slice(&uncompressed.to_le_bytes());
    out.extend_from_slice(&objects.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes()); // objects read
    let (start, stop) = match span_ms {
        Some((a, b)) => (systemtime(a), systemtime(b)),
        None => ([0; 8], [0; 8]),
    };
    for v in start.iter().chain(&stop) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.resize(FILE_HEADER_SIZE, 0);
}

fn flush(out: &mut Vec<u8>, buf: &mut Vec<u8>, uncompressed: &mut u64) -> std::io::Result<()> {
    if buf.is_empty() {
        return Ok(());
    }
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(buf)?;
    let data = z.finish()?;
    let obj_size = OBJ_HEADER_BASE + 16 + data.len();
    out.extend_from_slice(b"LOBJ");
    out.extend_from_slice(&(OBJ_HEADER_BASE as u16).to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&(obj_size as u32).to_le_bytes());
    out.extend_from_slice(&LOG_CONTAINER.to_le_bytes());
    out.extend_from_slice(&ZLIB_DEFLATE.to_le_bytes());
    out.extend_from_slice(&[0; 6]);
    out.extend_from_slice(&(buf.len() as u32).to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&data);
    // the padding python-can's reader skips after an object (obj_size % 4)
    out.resize(out.len() + obj_size % 4, 0);
    *uncompressed += (OBJ_HEADER_BASE + 16 + buf.len()) as u64;
    buf.clear();
    Ok(())
}

/// The whole BLF file of `frames` (channel 1) as bytes.
pub fn to_bytes(frames: &[LoggedFrame]) -> std::io::Result<Vec<u8>> {
    let first_us = frames.first().map_or(0, |f| f.stamp_us);
    let wall = first_us / 1_000_000 >= WALL_CLOCK_FROM_S;
    // Measurement start: the first stamp truncated to the header's milliseconds.
    let start_us = if wall { first_us / 1000 * 1000 } else { 0 };
    let mut out = Vec::with_capacity(FILE_HEADER_SIZE + frames.len() * 20);
    header(&mut out, 0, 0, 0, None);
    let mut buf: Vec<u8> = Vec::with_capacity(MAX_CONTAINER + 64);
    let mut uncompressed = FILE_HEADER_SIZE as u64;
    for f in frames {
        let obj_size = (OBJ_HEADER_BASE + OBJ_HEADER_V1 + CAN_MSG) as u32;
        buf.extend_from_slice(b"LOBJ");
        buf.extend_from_slice(&((OBJ_HEADER_BASE + OBJ_HEADER_V1) as u16).to_le_bytes());
        buf.extend_from_slice(&1u16.to_le_bytes());
        buf.extend_from_slice(&obj_size.to_le_bytes());
        buf.extend_from_slice(&CAN_MESSAGE.to_le_bytes());
        buf.extend_from_slice(&TIME_ONE_NANS.to_le_bytes());
        buf.extend_from_slice(&0u16.to_le_bytes()); // client index
        buf.extend_from_slice(&0u16.to_le_bytes()); // object version
        let ns = f.stamp_us.saturating_sub(start_us) * 1000;
        buf.extend_from_slice(&ns.to_le_bytes());
        buf.extend_from_slice(&1u16.to_le_bytes()); // channel 1 (BLF counts from 1)
        buf.push(0); // flags: received, data frame
        buf.push(f.dlc);
        let id = f.id | if f.extended { CAN_MSG_EXT } else { 0 };
        buf.extend_from_slice(&id.to_le_bytes());
        buf.extend_from_slice(&f.bytes);
        if buf.len() >= MAX_CONTAINER {
            flush(&mut out, &mut buf, &mut uncompressed)?;
        }
    }
    flush(&mut out, &mut buf, &mut uncompressed)?;
    let file_size = out.len() as u64;
    let span = wall.then(|| {
        let last = frames.last().map_or(first_us, |f| f.stamp_us);
        (start_us / 1000, last / 1000)
    });
    let mut head = Vec::with_capacity(FILE_HEADER_SIZE);
    header(
        &mut head,
        file_size,
        uncompressed,
        frames.len() as u32,
        span,
    );
    out[..FILE_HEADER_SIZE].copy_from_slice(&head);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candump::parse_line;
    use std::io::Read;

    #[test]
    fn systemtime_is_the_civil_date() {
        // 2026-12-16 20:42:47.123 UTC, a Wednesday
        assert_eq!(
            systemtime(1_797_453_767_123),
            [2026, 12, 3, 16, 20, 42, 47, 123]
        );
        assert_eq!(systemtime(0), [1970, 1, 4, 1, 0, 0, 0, 0]);
        assert_eq!(systemtime(951_782_400_000)[..4], [2000, 2, 2, 29]);
    }

    #[test]
    fn containers_hold_every_message() {
        let frames: Vec<_> = (0..20_000u64)
            .map(|i| {
                parse_line(
                    &format!("(1797453767.{:06}) vcan0 1A0#{i:04X}", i % 1_000_000),
                    "x",
                    1,
                )
                .unwrap()
            })
            .collect();
        let b = to_bytes(&frames).unwrap();
        assert_eq!(u32::from_le_bytes(b[32..36].try_into().unwrap()), 20_000);
        assert_eq!(
            u64::from_le_bytes(b[16..24].try_into().unwrap()),
            b.len() as u64
        );
        // walk the containers, inflate, count CAN_MESSAGE objects
        let (mut pos, mut n, mut last_ns) = (FILE_HEADER_SIZE, 0, 0u64);
        while pos < b.len() {
            assert_eq!(&b[pos..pos + 4], b"LOBJ");
            let size = u32::from_le_bytes(b[pos + 8..pos + 12].try_into().unwrap()) as usize;
            let mut raw = Vec::new();
            flate2::read::ZlibDecoder::new(&b[pos + 32..pos + size])
                .read_to_end(&mut raw)
                .unwrap();
            for obj in raw.chunks(48) {
                assert_eq!(&obj[..4], b"LOBJ");
                assert_eq!(
                    u32::from_le_bytes(obj[12..16].try_into().unwrap()),
                    CAN_MESSAGE
                );
                last_ns = u64::from_le_bytes(obj[24..32].try_into().unwrap());
                n += 1;
            }
            pos += size + size % 4;
        }
        assert_eq!(n, 20_000);
        assert_eq!(
            last_ns, 19_999_000,
            "nanoseconds from the first stamp's millisecond"
        );
    }
}
