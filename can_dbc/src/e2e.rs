//! End-to-end protection: AUTOSAR E2E Profile 11, DataIDMode NIBBLE.
//!
//! Layout in every protected frame (see the comment block of `aea.dbc`):
//! byte 0 is the CRC, byte 1 bits 0-3 the alive counter (0..=14), byte 1 bits 4-7
//! the high nibble (bits 8-11) of the 12-bit data ID. The CRC runs over the low
//! byte of the data ID, a zero byte, then bytes 1.. of the payload, so a frame that
//! reaches the wrong identifier fails it.
//!
//! The CRC is the `crc` crate's; the state machines are written here because
//! `autosar-e2e` (the one crate that implements Profile 11) needs `std` and an
//! allocator. It is used as an independent check in the tests.
//!
//! Profile 11 alone cannot refuse a second sender on the same identifier (a forged
//! frame whose counter is "next" is accepted): [`guard::E2eGuard`] adds the message's
//! cycle time and the frame's arrival time, and latches a channel that shows two
//! senders. Every receiver of the rig uses it.
//!
//! ```
//! use can_dbc::e2e::{E2eReceiver, E2eSender, E2eStatus};
//! let mut tx = E2eSender::new(0xA20);
//! let mut rx = E2eReceiver::new(0xA20, 3);
//! let mut frame = [0u8, 0, 0x12, 0x34];
//! tx.protect(&mut frame)?;
//! assert_eq!(rx.check(Some(&frame)), E2eStatus::Ok);
//! assert_eq!(rx.check(Some(&frame)), E2eStatus::Repeated);
//! assert_eq!(rx.check(None), E2eStatus::NoNewData);
//! # Ok::<(), can_dbc::e2e::E2eProtectError>(())
//! ```

use crc::{CRC_8_GSM_A, Crc};

pub mod guard;

/// CRC-8 with the SAE J1850 polynomial 0x1D, start value 0x00 and no final XOR, as
/// AUTOSAR E2E Profiles 1 and 11 compute it (the CRC catalogue names these parameters
/// CRC-8/GSM-A; `crc::CRC_8_SAE_J1850` has start and final XOR 0xFF and is not it).
const CRC8_P11: Crc<u8> = Crc::<u8>::new(&CRC_8_GSM_A);

/// Counter values run 0..=14 and wrap (Profile 11).
pub const COUNTER_MODULO: u8 = 15;

/// Why a payload could not be protected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum E2eProtectError {
    /// The payload is shorter than the two header bytes (CRC, counter/nibble).
    PayloadTooShort,
}

impl core::fmt::Display for E2eProtectError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            E2eProtectError::PayloadTooShort => {
                f.write_str("payload shorter than the 2-byte E2E header")
            }
        }
    }
}

/// The receive-side verdict on one cycle, as AUTOSAR's `E2E_P11CheckStatusType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum E2eStatus {
    /// CRC good, counter advanced by exactly one (or the first frame seen).
    Ok = 0,
    /// No frame arrived in this cycle.
    NoNewData = 1,
    /// CRC or data-ID nibble wrong, or payload too short: the frame is not to be used.
    WrongCrc = 2,
    /// CRC good but the counter did not move: a repeated (replayed or stuck) frame.
    Repeated = 3,
    /// CRC good, counter jumped by 2..=max_delta: frames were lost, data usable.
    OkSomeLost = 4,
    /// CRC good, counter jumped by more than max_delta (or went back): not to be used.
    /// The receiver resynchronises on it, so the next in-sequence frame is `Ok`.
    WrongSequence = 5,
}

impl E2eStatus {
    /// True when the payload may be used by the application.
    pub fn is_usable(self) -> bool {
        matches!(self, E2eStatus::Ok | E2eStatus::OkSomeLost)
    }
}

/// The CRC of a protected payload (byte 0 itself is not covered).
pub fn crc(data_id: u16, payload: &[u8]) -> u8 {
    let mut digest = CRC8_P11.digest();
    digest.update(&[data_id.to_le_bytes()[0], 0x00]);
    digest.update(payload.get(1..).unwrap_or(&[]));
    digest.finalize()
}

fn nibble(data_id: u16) -> u8 {
    ((data_id >> 8) & 0x0F) as u8
}

/// The sending side of one protected message: owns the alive counter.
#[derive(Debug, Clone)]
pub struct E2eSender {
    data_id: u16,
    counter: u8,
}

impl E2eSender {
    /// A sender for the message with this 12-bit data ID (`E2EDataId` in the DBC).
    pub fn new(data_id: u16) -> Self {
        Self {
            data_id: data_id & 0x0FFF,
            counter: 0,
        }
    }

    /// The counter value the next `protect` writes.
    pub fn counter(&self) -> u8 {
        self.counter
    }

    /// Writes data-ID nibble, counter and CRC into `payload`, then advances the counter.
    pub fn protect(&mut self, payload: &mut [u8]) -> Result<(), E2eProtectError> {
        protect_with_counter(self.data_id, self.counter, payload)?;
        self.counter = (self.counter + 1) % COUNTER_MODULO;
        Ok(())
    }
}

/// Writes data-ID nibble, the given counter and the CRC into `payload` (no state).
pub fn protect_with_counter(
    data_id: u16,
    counter: u8,
    payload: &mut [u8],
) -> Result<(), E2eProtectError> {
    if payload.len() < 2 {
        return Err(E2eProtectError::PayloadTooShort);
    }
    payload[1] = (nibble(data_id) << 4) | (counter % COUNTER_MODULO);
    payload[0] = crc(data_id, payload);
    Ok(())
}

/// The receiving side of one protected message: tracks the last counter.
#[derive(Debug, Clone)]
pub struct E2eReceiver {
    data_id: u16,
    max_delta_counter: u8,
    last_counter: Option<u8>,
}

impl E2eReceiver {
    /// A receiver for this data ID that accepts up to `max_delta_counter - 1` lost frames
    /// (clamped to 1..=14 as Profile 11 allows).
    pub fn new(data_id: u16, max_delta_counter: u8) -> Self {
        Self {
            data_id: data_id & 0x0FFF,
            max_delta_counter: max_delta_counter.clamp(1, COUNTER_MODULO - 1),
            last_counter: None,
        }
    }

    /// Forgets the counter history (e.g. after the sender restarted).
    pub fn reset(&mut self) {
        self.last_counter = None;
    }

    /// Checks this cycle's frame (`None` when nothing arrived).
    pub fn check(&mut self, payload: Option<&[u8]>) -> E2eStatus {
        let Some(payload) = payload else {
            return E2eStatus::NoNewData;
        };
        let (Some(&rx_crc), Some(&b1)) = (payload.first(), payload.get(1)) else {
            return E2eStatus::WrongCrc;
        };
        if rx_crc != crc(self.data_id, payload) || (b1 >> 4) != nibble(self.data_id) {
            return E2eStatus::WrongCrc;
        }
        let rx_counter = b1 & 0x0F;
        if rx_counter >= COUNTER_MODULO {
            return E2eStatus::WrongCrc;
        }
        let status = match self.last_counter {
            None => E2eStatus::Ok,
            Some(last) => {
                let delta = (rx_counter + COUNTER_MODULO - last) % COUNTER_MODULO;
                match delta {
                    0 => E2eStatus::Repeated,
                    1 => E2eStatus::Ok,
                    d if d <= self.max_delta_counter => E2eStatus::OkSomeLost,
                    _ => E2eStatus::WrongSequence,
                }
            }
        };
        if status != E2eStatus::Repeated {
            self.last_counter = Some(rx_counter);
        }
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_parameters_are_the_profile_11_ones() {
        // Check value of CRC-8/GSM-A over "123456789" is 0x37 (CRC catalogue).
        assert_eq!(CRC8_P11.checksum(b"123456789"), 0x37);
    }

    #[test]
    fn counter_walk_and_statuses() {
        let mut tx = E2eSender::new(0xA10);
        let mut rx = E2eReceiver::new(0xA10, 3);
        let mut frames = [[0u8; 6]; 20];
        for f in frames.iter_mut() {
            f[2] = 0x55;
            tx.protect(f).unwrap();
        }
        assert_eq!(rx.check(Some(&frames[0])), E2eStatus::Ok);
        assert_eq!(rx.check(Some(&frames[1])), E2eStatus::Ok);
        assert_eq!(rx.check(Some(&frames[1])), E2eStatus::Repeated);
        assert_eq!(rx.check(Some(&frames[3])), E2eStatus::OkSomeLost);
        assert_eq!(rx.check(Some(&frames[9])), E2eStatus::WrongSequence);
        assert_eq!(rx.check(Some(&frames[10])), E2eStatus::Ok);
        // An old frame (counter went back) is a wrong sequence, not ok.
        assert_eq!(rx.check(Some(&frames[4])), E2eStatus::WrongSequence);
        // Counter wraps 14 -> 0 as Ok.
        let mut rx = E2eReceiver::new(0xA10, 1);
        assert_eq!(rx.check(Some(&frames[14])), E2eStatus::Ok);
        assert_eq!(rx.check(Some(&frames[15])), E2eStatus::Ok);
        assert_eq!(frames[15][1] & 0x0F, 0);
    }

    #[test]
    fn wrong_data_id_fails_crc() {
        let mut f = [0u8; 8];
        protect_with_counter(0xA20, 3, &mut f).unwrap();
        assert_eq!(
            E2eReceiver::new(0xA21, 3).check(Some(&f)),
            E2eStatus::WrongCrc
        );
        // Same low byte, other nibble: caught by the transmitted nibble.
        assert_eq!(
            E2eReceiver::new(0xB20, 3).check(Some(&f)),
            E2eStatus::WrongCrc
        );
        assert_eq!(E2eReceiver::new(0xA20, 3).check(Some(&f)), E2eStatus::Ok);
    }

    #[test]
    fn short_payloads() {
        assert_eq!(
            protect_with_counter(1, 0, &mut [0u8; 1]),
            Err(E2eProtectError::PayloadTooShort)
        );
        assert_eq!(
            E2eReceiver::new(1, 1).check(Some(&[0u8])),
            E2eStatus::WrongCrc
        );
        assert_eq!(E2eReceiver::new(1, 1).check(Some(&[])), E2eStatus::WrongCrc);
    }
}
