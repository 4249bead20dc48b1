//! The transport-neutral classic CAN 2.0 data frame.
//!
//! ```
//! use aea_can::{CanFrame, CanId};
//! # fn main() -> Result<(), aea_can::FrameBuildError> {
//! let frame = CanFrame::new(CanId::standard(0x123)?, &[0xDE, 0xAD])?;
//! assert_eq!(frame.to_string(), "123#DEAD");
//! assert_eq!(CanFrame::new(CanId::extended(0x1ABC_DEF0)?, &[])?.to_string(), "1ABCDEF0#");
//! # Ok(())
//! # }
//! ```

use std::fmt;
use std::time::SystemTime;

/// Largest 11-bit identifier.
pub const STANDARD_ID_MAX: u16 = 0x7FF;
/// Largest 29-bit identifier.
pub const EXTENDED_ID_MAX: u32 = 0x1FFF_FFFF;

/// Why a [`CanId`] or a [`CanFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameBuildError {
    /// A standard identifier above 0x7FF.
    #[error("standard CAN id {0:#X} is above 0x7FF")]
    StandardIdOutOfRange(u32),
    /// An extended identifier above 0x1FFFFFFF.
    #[error("extended CAN id {0:#X} is above 0x1FFFFFFF")]
    ExtendedIdOutOfRange(u32),
    /// More than 8 data bytes (classic CAN only).
    #[error("{0} data bytes, classic CAN carries at most 8")]
    DataTooLong(usize),
}

/// An 11-bit (standard) or 29-bit (extended) CAN identifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CanId {
    /// 11-bit identifier, 0..=0x7FF.
    Standard(u16),
    /// 29-bit identifier, 0..=0x1FFFFFFF.
    Extended(u32),
}

impl CanId {
    /// A standard (11-bit) identifier.
    pub const fn standard(raw: u16) -> Result<Self, FrameBuildError> {
        if raw > STANDARD_ID_MAX {
            Err(FrameBuildError::StandardIdOutOfRange(raw as u32))
        } else {
            Ok(CanId::Standard(raw))
        }
    }

    /// An extended (29-bit) identifier.
    pub const fn extended(raw: u32) -> Result<Self, FrameBuildError> {
        if raw > EXTENDED_ID_MAX {
            Err(FrameBuildError::ExtendedIdOutOfRange(raw))
        } else {
            Ok(CanId::Extended(raw))
        }
    }

    /// The identifier's numeric value (without any flag).
    pub const fn raw(&self) -> u32 {
        match *self {
            CanId::Standard(id) => id as u32,
            CanId::Extended(id) => id,
        }
    }

    /// True for a 29-bit identifier.
    pub const fn is_extended(&self) -> bool {
        matches!(self, CanId::Extended(_))
    }

    /// The key under which this identifier wins bus arbitration: lower wins.
    ///
    /// The 11 base bits compete first; a standard data frame beats an extended
    /// one with the same base bits (its RTR bit is dominant where the extended
    /// frame sends the recessive SRR), then the 18 extension bits compete.
    pub const fn arbitration_key(&self) -> u32 {
        match *self {
            CanId::Standard(id) => (id as u32) << 19,
            CanId::Extended(id) => ((id >> 18) << 19) | (1 << 18) | (id & 0x3_FFFF),
        }
    }
}

impl fmt::Display for CanId {
    /// candump style: 3 hex digits for standard, 8 for extended, uppercase.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            CanId::Standard(id) => write!(f, "{id:03X}"),
            CanId::Extended(id) => write!(f, "{id:08X}"),
        }
    }
}

/// A classic CAN 2.0 data frame: identifier, DLC 0..=8 and the data bytes.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: CanId,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A data frame; fails for more than 8 data bytes.
    pub fn new(id: CanId, data: &[u8]) -> Result<Self, FrameBuildError> {
        if data.len() > 8 {
            return Err(FrameBuildError::DataTooLong(data.len()));
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(CanFrame {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The identifier.
    pub const fn id(&self) -> CanId {
        self.id
    }

    /// The data length code (0..=8, equal to the number of data bytes).
    pub const fn dlc(&self) -> u8 {
        self.len
    }

    /// The data bytes (`dlc()` of them).
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// Bits on the wire with worst-case bit stuffing, including the 3-bit
    /// interframe space (Davis, Burns, Bril, Lukkien: "Controller Area Network
    /// (CAN) schedulability analysis: refuted, revisited and revised", 2007,
    /// eq. 1): `g + 8n + 13 + floor((g + 8n - 1) / 4)`, g = 34 (11-bit id) or
    /// 54 (29-bit id). 135 bits for a standard frame of 8 bytes, 160 extended.
    pub const fn worst_case_bits(&self) -> u32 {
        let g: u32 = if self.id.is_extended() { 54 } else { 34 };
        let n = self.len as u32;
        g + 8 * n + 13 + (g + 8 * n - 1) / 4
    }
}

impl fmt::Display for CanFrame {
    /// candump `-l` style `ID#DATA`, e.g. `123#DEADBEEF`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CanFrame({self})")
    }
}

/// A received frame and the time the bus (or the kernel) stamped it with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RxFrame {
    /// The frame.
    pub frame: CanFrame,
    /// Bus timestamp (hub: end of transmission; SocketCAN: kernel receive time).
    pub timestamp: SystemTime,
}

/// One candump `-l` log line (without newline): `(1436509052.249713) can0 123#DEADBEEF`.
pub fn candump_line(timestamp: SystemTime, iface: &str, frame: &CanFrame) -> String {
    let d = timestamp
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    format!("({}.{:06}) {iface} {frame}", d.as_secs(), d.subsec_micros())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn ids_are_range_checked() {
        assert!(CanId::standard(0x7FF).is_ok());
        assert_eq!(
            CanId::standard(0x800),
            Err(FrameBuildError::StandardIdOutOfRange(0x800))
        );
        assert!(CanId::extended(0x1FFF_FFFF).is_ok());
        assert!(CanId::extended(0x2000_0000).is_err());
        assert!(CanFrame::new(CanId::Standard(1), &[0; 9]).is_err());
    }

    #[test]
    fn worst_case_bits_match_the_literature() {
        let f = |id, n| CanFrame::new(id, &[0u8; 8][..n]).unwrap().worst_case_bits();
        assert_eq!(f(CanId::Standard(1), 8), 135);
        assert_eq!(f(CanId::Extended(1), 8), 160);
        assert_eq!(f(CanId::Standard(1), 0), 55);
    }

    #[test]
    fn arbitration_standard_beats_extended_with_same_base() {
        let s = CanId::Standard(0x100).arbitration_key();
        let e = CanId::Extended(0x100 << 18).arbitration_key();
        let lower = CanId::Extended(0x0FF << 18 | 0x3FFFF).arbitration_key();
        assert!(s < e);
        assert!(lower < s);
    }

    #[test]
    fn candump_format() {
        let t = SystemTime::UNIX_EPOCH + Duration::from_micros(1_436_509_052_249_713);
        let fr = CanFrame::new(CanId::Standard(0x123), &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap();
        assert_eq!(
            candump_line(t, "can0", &fr),
            "(1436509052.249713) can0 123#DEADBEEF"
        );
    }
}
