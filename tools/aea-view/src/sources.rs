//! The view's two sources, each a thread of its own that only drains and decodes:
//!
//! - the telemetry thread: a subscriber of the rig's iceoryx2 telemetry (as the recorder
//!   of `aea run` is); it takes every record as soon as it arrives, so the plant's
//!   no-drop telemetry channel never waits on the view;
//! - the bus thread: a client of the rig's CAN bus (socketcand or SocketCAN through
//!   `aea-can`); it decodes what the nodes send (the E2E check of every protected frame,
//!   the EMS's heartbeat and status, the ECS's flags, `FIU_FaultAck`) and sends the
//!   `TEST_FaultCmd` frames the page asks for.

use crate::state::{FaultAck, LiveState, SentFault, ecs_mode_name, ems_state_name};
use aea_can::{CanFrame, CanId};
use can_dbc::codec::{Decoded, Encoder, message_meta};
use can_dbc::contract::FaultKind;
use can_dbc::e2e::{E2eReceiver, E2eStatus};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The E2E receivers' tolerance, as the rig's own receivers (two lost frames usable).
const E2E_MAX_DELTA: u8 = 3;

/// A fault the page asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRequest {
    /// The kind.
    pub kind: FaultKind,
    /// `FaultTarget`.
    pub target: u8,
    /// `FaultParam`.
    pub param: u16,
    /// `FaultDuration`, s (0: until cleared).
    pub duration_s: f64,
}

/// A fault request with where to send its answer (the `FaultSeq` it was sent with).
pub type FaultOrder = (FaultRequest, Sender<Result<u8, String>>);

/// Why a fault request could not be turned into a frame.
#[derive(Debug, thiserror::Error)]
pub enum FaultEncodeError {
    /// A value outside its `TEST_FaultCmd` signal's range.
    #[error("TEST_FaultCmd: {0}")]
    Codec(String),
}

/// `TEST_FaultCmd` for `req` with sequence number `seq`, through the DBC's codec.
pub fn fault_frame(seq: u8, req: &FaultRequest) -> Result<CanFrame, FaultEncodeError> {
    let err = |e: can_dbc::codec::CodecError| FaultEncodeError::Codec(format!("{e:?}"));
    let mut enc = Encoder::new(can_dbc::id::TEST_FAULT_CMD).map_err(err)?;
    enc.set("FaultSeq", f64::from(seq))
        .map_err(err)?
        .set("FaultKind", f64::from(req.kind.raw()))
        .map_err(err)?
        .set("FaultTarget", f64::from(req.target))
        .map_err(err)?
        .set("FaultParam", f64::from(req.param))
        .map_err(err)?
        .set("FaultDuration", req.duration_s)
        .map_err(err)?;
    let id = CanId::standard(can_dbc::id::TEST_FAULT_CMD as u16)
        .map_err(|e| FaultEncodeError::Codec(e.to_string()))?;
    CanFrame::new(id, enc.payload()).map_err(|e| FaultEncodeError::Codec(e.to_string()))
}

/// The telemetry thread: drains `sub` into `state` until `stop`.
pub fn spawn_telemetry(
    mut sub: aea_shm::Subscriber<aea_shm::TelemetryRecord>,
    state: Arc<Mutex<LiveState>>,
    stop: Arc<AtomicBool>,
) -> JoinHandle<()> {
    std::thread::Builder::new()
        .name("view-telemetry".into())
        .spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match sub.recv_timeout(Duration::from_millis(50)) {
                    Ok(Some(rec)) => {
                        let now = Instant::now();
                        if let Ok(mut s) = state.lock() {
                            s.push_row(rec.as_slice(), now);
                            // take what else is there under the same lock
                            while let Ok(Some(more)) = sub.try_recv() {
                                s.push_row(more.as_slice(), now);
                            }
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        if let Ok(mut s) = state.lock() {
                            s.telemetry_error = Some(e.to_string());
                        }
                        // the plant ended (or died): wait for the next one quietly
                        std::thread::sleep(Duration::from_millis(200));
                    }
                }
            }
        })
        .expect("spawn the telemetry thread")
}

/// What the bus thread keeps per protected message.
struct Receivers(HashMap<u32, E2eReceiver>);

impl Receivers {
    fn check(&mut self, id: u32, data: &[u8]) -> Option<E2eStatus> {
        let meta = message_meta(id)?;
        if !meta.is_protected() {
            return None;
        }
        let rx = self
            .0
            .entry(id)
            .or_insert_with(|| E2eReceiver::new(meta.e2e_data_id, E2E_MAX_DELTA));
        Some(rx.check(Some(data)))
    }
}

/// The names of the 1-bit signals of `d` that are set.
fn set_flags(d: &Decoded, only: impl Fn(&str) -> bool) -> Vec<&'static str> {
    d.meta()
        .signals
        .iter()
        .enumerate()
        .filter(|(_, s)| s.size == 1 && only(s.name))
        .filter(|(i, _)| d.raw_index(*i).is_some_and(|v| v != 0))
        .map(|(_, s)| s.name)
        .collect()
}

/// Takes one frame into the state.
fn take_frame(s: &mut LiveState, rx: &mut Receivers, frame: &CanFrame, now: Instant) {
    s.count_frame(now);
    let id = frame.id().raw();
    let Some(meta) = message_meta(id) else {
        return;
    };
    let data = frame.data();
    let node = s.nodes.entry(meta.sender).or_default();
    node.frames += 1;
    node.last = Some(now);
    match rx.check(id, data) {
        Some(st) if !st.is_usable() => {
            node.e2e_errors += 1;
            return; // not to be used, as the rig's own receivers do
        }
        Some(E2eStatus::OkSomeLost) => node.e2e_lost += 1,
        _ => {}
    }
    let Ok(d) = Decoded::new(id, data) else {
        return;
    };
    match id {
        can_dbc::id::EMS_HEARTBEAT => {
            s.ems.state = d.phys("EmsState").and_then(ems_state_name);
            s.ems.uptime_s = d.phys("EmsUptime");
            s.ems.heartbeat_at = Some(now);
        }
        can_dbc::id::EMS_STATUS => {
            s.ems.flags = set_flags(&d, |n| n.contains("Degraded") || n == "EmsOverload");
            s.ems.shed_channels = d.phys("ShedChannels");
            s.ems.ecs_mode_cmd = d.phys("EcsModeCmd").and_then(ecs_mode_name);
        }
        can_dbc::id::ECS_STATUS => {
            s.ecs.mode = d.phys("EcsModeActual").and_then(ecs_mode_name);
            s.ecs.min_mode_allowed = d.phys("EcsMinModeAllowed").and_then(ecs_mode_name);
            s.ecs.flags = set_flags(&d, |_| true);
        }
        can_dbc::id::FIU_FAULT_ACK => {
            let raw = |n: &str| d.phys(n).unwrap_or(f64::NAN) as u8;
            let at = s.now_s();
            s.push_ack(FaultAck::named(
                raw("FaultSeq"),
                raw("FaultKind"),
                raw("FaultAckStatus"),
                raw("FaultApplier"),
                at,
            ));
        }
        _ => {
            let channel = can_dbc::contract::Channel::ALL
                .iter()
                .find(|c| c.load_meas_message() == meta.name);
            if let Some(c) = channel.and_then(|c| s.channels.get_mut(c.index())) {
                let v = |n: &str| d.phys(n).unwrap_or(f64::NAN);
                c.frames += 1;
                c.power_kw = v("Power");
                c.voltage_v = v("Voltage");
                c.current_a = v("Current");
            }
        }
    }
}

/// The bus thread: receives into `state`, sends what `faults` asks for, until `stop`.
pub fn spawn_bus(
    mut bus: Box<dyn aea_can::CanBackend>,
    state: Arc<Mutex<LiveState>>,
    faults: Receiver<FaultOrder>,
    stop: Arc<AtomicBool>,
) -> JoinHandle<()> {
    std::thread::Builder::new()
        .name("view-bus".into())
        .spawn(move || {
            let mut rx = Receivers(HashMap::new());
            // FaultSeq names the fault in its acks; 0 and 255 (CLEAR's "all") are avoided.
            let mut seq: u8 = 1;
            while !stop.load(Ordering::Relaxed) {
                while let Ok((req, answer)) = faults.try_recv() {
                    let r = fault_frame(seq, &req)
                        .map_err(|e| e.to_string())
                        .and_then(|f| bus.send(&f).map_err(|e| format!("CAN send: {e}")));
                    let reply = r.map(|()| {
                        if let Ok(mut s) = state.lock() {
                            let at_s = s.now_s();
                            s.push_sent(SentFault {
                                seq,
                                kind: req.kind.name(),
                                target: req.target,
                                param: req.param,
                                duration_s: req.duration_s,
                                at_s,
                            });
                        }
                        seq
                    });
                    if reply.is_ok() {
                        seq = if seq >= 254 { 1 } else { seq + 1 };
                    }
                    let _ = answer.send(reply);
                }
                match bus.recv_timeout(Duration::from_millis(20)) {
                    Ok(Some(first)) => {
                        let now = Instant::now();
                        if let Ok(mut s) = state.lock() {
                            take_frame(&mut s, &mut rx, &first.frame, now);
                            let mut n = 0;
                            while n < 256 {
                                match bus.try_recv() {
                                    Ok(Some(f)) => take_frame(&mut s, &mut rx, &f.frame, now),
                                    _ => break,
                                }
                                n += 1;
                            }
                        }
                    }
                    Ok(None) => {}
                    Err(e) => {
                        if let Ok(mut s) = state.lock() {
                            s.bus_error = Some(e.to_string());
                        }
                        break;
                    }
                }
            }
        })
        .expect("spawn the bus thread")
}

#[cfg(test)]
mod tests {
    use super::*;
    use aea_can::hub::faults::FaultCmd;

    #[test]
    fn the_fault_frame_is_the_contract_s() {
        let req = FaultRequest {
            kind: FaultKind::GenFail,
            target: 3,
            param: 400,
            duration_s: 0.5,
        };
        let f = fault_frame(7, &req).expect("frame");
        assert_eq!(f.id().raw(), can_dbc::id::TEST_FAULT_CMD);
        let cmd = FaultCmd::parse(f.data()).expect("parses");
        assert_eq!(
            (
                cmd.seq,
                cmd.fault_kind(),
                cmd.target,
                cmd.param,
                cmd.duration_cs
            ),
            (7, Some(FaultKind::GenFail), 3, 400, 50)
        );
        let too_long = FaultRequest {
            duration_s: 1e6,
            ..req
        };
        assert!(fault_frame(1, &too_long).is_err());
    }

    #[test]
    fn acks_and_status_frames_are_decoded() {
        let mut s = LiveState::new();
        let mut rx = Receivers(HashMap::new());
        let ack = aea_can::hub::faults::ack_frame(
            9,
            FaultKind::GenFail.raw(),
            can_dbc::contract::FaultAckStatus::Active,
            can_dbc::contract::FaultApplier::Plant,
        );
        take_frame(&mut s, &mut rx, &ack, Instant::now());
        let a = s.acks.back().expect("ack");
        assert_eq!(
            (
                a.seq,
                a.kind.as_str(),
                a.status.as_str(),
                a.applier.as_str()
            ),
            (9, "GEN_FAIL", "ACTIVE", "PLANT")
        );
        assert_eq!(s.nodes.get("FIU").map(|n| n.frames), Some(1));

        // A protected frame with a bad CRC counts as an E2E error of its sender.
        let meta = message_meta(can_dbc::id::EMS_HEARTBEAT).expect("meta");
        let mut tx = can_dbc::e2e::E2eSender::new(meta.e2e_data_id);
        let mut enc = Encoder::new(meta.id).expect("enc");
        enc.set("EmsState", 1.0).expect("state");
        let (good, n) = enc.protected_payload(&mut tx).expect("protect");
        let id = CanId::standard(meta.id as u16).expect("id");
        take_frame(
            &mut s,
            &mut rx,
            &CanFrame::new(id, &good[..n]).expect("f"),
            Instant::now(),
        );
        let mut bad = good;
        bad[0] ^= 0xFF;
        take_frame(
            &mut s,
            &mut rx,
            &CanFrame::new(id, &bad[..n]).expect("f"),
            Instant::now(),
        );
        let ems = s.nodes.get("EMS").expect("EMS");
        assert_eq!((ems.frames, ems.e2e_errors), (2, 1));
        assert_eq!(s.ems.state, Some("MONITOR"));

        // A load channel's measurement frame, by its name in the DBC.
        let meta = message_meta(can_dbc::id::LOAD_MEAS_ECS).expect("meta");
        let mut tx = can_dbc::e2e::E2eSender::new(meta.e2e_data_id);
        let mut enc = Encoder::new(meta.id).expect("enc");
        enc.set("Power", 61.5)
            .expect("p")
            .set("Voltage", 270.0)
            .expect("v");
        let (p, n) = enc.protected_payload(&mut tx).expect("protect");
        let id = CanId::standard(meta.id as u16).expect("id");
        take_frame(
            &mut s,
            &mut rx,
            &CanFrame::new(id, &p[..n]).expect("f"),
            Instant::now(),
        );
        let ecs = &s.channels[can_dbc::contract::ch::ECS];
        assert_eq!((ecs.name, ecs.frames), ("ECS", 1));
        assert!((ecs.power_kw - 61.5).abs() < 0.01 && (ecs.voltage_v - 270.0).abs() < 0.01);
    }
}
