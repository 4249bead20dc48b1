//! The rig's two boxes as nodes of the CAN contract, with no transport in them.
//!
//! - [`plant_io`]: the plant's side of the bus: every frame the on-board systems send
//!   (`EPGS`, the SSPC cards, `ECS`, `IPS`, `CT`, `ADC` of `aea.dbc`), encoded from the
//!   plant's measurements on the DBC schedule and E2E protected; and the SSPC/ECS
//!   command receivers, E2E checked, with the SSPC watchdog on the EMS heartbeat.
//! - [`ems_io`]: the EMS board's side: frames in -> `EmsInputs` (E2E status and age
//!   mapped onto each input group's health), `EmsOutputs` -> frames out.
//! - [`plant_faults`]: plant faults inserted at the plant's nodes by `TEST_FaultCmd`
//!   (sensors stuck, drifting, noisy; SSPCs stuck; an ECS that cannot reduce).
//! - [`reaction`]: the EMS's reaction time as the plant measures it from the commands
//!   it takes off the bus (from the physical event, from the EMS's decision).
//! - [`inproc`]: both nodes wired through an in-process bus, as the `Controller` of the
//!   plant's engine: `aea simulate --ems on`. `aea plant` / `aea ems` run the same node
//!   code over the real transports, so a lock-step run equals the in-process run.
//!
//! Time: frame `k` of the plant is at `k` ms. Frames a node sends while handling frame
//! `k` are delivered to the other node within the same frame (in lock-step the
//! handshake waits for them); the plant applies the commands before stepping `k -> k+1`.

pub mod ems_io;
pub mod inproc;
pub mod plant_faults;
pub mod plant_io;
pub mod reaction;

pub use aea_can::{CanFrame, CanId};

/// Builds a standard-id frame from an encoder's payload (the DBC has only 11-bit ids).
pub(crate) fn frame(id: u32, data: &[u8]) -> CanFrame {
    // The DBC's ids are 11-bit and its DLCs at most 8 (checked by can_dbc's tests),
    // so neither conversion can fail for a message of the contract.
    let id = CanId::standard(id as u16).unwrap_or(CanId::Standard(0x7FF));
    CanFrame::new(id, data).unwrap_or_else(|_| CanFrame::new(id, &[]).expect("empty frame"))
}

/// The frame period, in plant frames (1 ms), of a message of the DBC (0 = event).
pub(crate) fn period_frames(meta: &can_dbc::MessageMeta) -> u64 {
    u64::from(meta.cycle_time_ms)
}

/// The periodic messages one node sends, each with its alive counter: the DBC schedule.
pub(crate) struct TxSchedule {
    messages: Vec<(&'static can_dbc::MessageMeta, can_dbc::e2e::E2eSender)>,
}

impl TxSchedule {
    /// Every periodic message whose sender passes `sender`.
    pub(crate) fn new(sender: impl Fn(&str) -> bool) -> Self {
        let messages = can_dbc::MESSAGES
            .iter()
            .filter(|m| sender(m.sender) && m.cycle_time_ms > 0)
            .map(|m| (m, can_dbc::e2e::E2eSender::new(m.e2e_data_id)))
            .collect();
        Self { messages }
    }

    /// Appends the frames due at frame `k` (a message of period `p` ms is sent when
    /// `k % p == 0`), each filled by `fill(encoder, message name)` and E2E protected.
    pub(crate) fn frames_due(
        &mut self,
        k: u64,
        mut fill: impl FnMut(&mut can_dbc::codec::Encoder, &str),
        out: &mut Vec<CanFrame>,
    ) {
        for (meta, sender) in &mut self.messages {
            if !k.is_multiple_of(period_frames(meta)) {
                continue;
            }
            let Ok(mut enc) = can_dbc::codec::Encoder::new(meta.id) else {
                continue;
            };
            fill(&mut enc, meta.name);
            if let Ok((data, n)) = enc.protected_payload(sender) {
                out.push(frame(meta.id, &data[..n]));
            }
        }
    }
}

/// Sets a signal, saturating at the DBC range as a real sensor's (or a DAC's) output
/// saturates; a non-finite value becomes the range's minimum.
pub(crate) fn put(enc: &mut can_dbc::codec::Encoder, name: &str, v: f64) {
    let meta = enc.meta();
    if let Some(i) = meta.signal_index(name) {
        let s = &meta.signals[i];
        let v = if v.is_finite() {
            v.clamp(s.min, s.max)
        } else {
            s.min
        };
        // In range by construction.
        let _ = enc.set_index(i, v);
    }
}

/// Frames between two exchanges of the lock-step rig: the greatest common divisor of
/// the DBC's cycle times (10 ms), which is also the EMS's control period by default.
/// Every periodic frame of the contract is due on a sync frame.
pub const SYNC_FRAMES: u64 = 10;

fn ids_due(k: u64, sender: impl Fn(&str) -> bool) -> Vec<u32> {
    can_dbc::MESSAGES
        .iter()
        .filter(|m| m.cycle_time_ms > 0 && sender(m.sender) && k.is_multiple_of(period_frames(m)))
        .map(|m| m.id)
        .collect()
}

/// Identifiers the plant's nodes send at frame `k`.
pub fn plant_ids_due(k: u64) -> Vec<u32> {
    ids_due(k, |s| plant_io::PLANT_NODES.contains(&s))
}

/// Identifiers the EMS sends at frame `k`.
pub fn ems_ids_due(k: u64) -> Vec<u32> {
    ids_due(k, |s| s == "EMS")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_periodic_frame_falls_on_a_sync_frame() {
        for m in can_dbc::MESSAGES.iter().filter(|m| m.cycle_time_ms > 0) {
            assert_eq!(u64::from(m.cycle_time_ms) % SYNC_FRAMES, 0, "{}", m.name);
        }
        assert!(plant_ids_due(1).is_empty() && ems_ids_due(5).is_empty());
        assert_eq!(ems_ids_due(0).len(), 6); // the commands, the heartbeat, EMS_Status, EMS_Limit
        assert_eq!(ems_ids_due(10).len(), 2);
    }
}
