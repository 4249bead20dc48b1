//! Fuzzes the CAN frame decoders with arbitrary frames: `can_dbc`'s generic
//! codec and E2E check (`can_dbc/src/codec.rs`, `e2e.rs`), the `TEST_FaultCmd`
//! decoder (`aea_can::hub::faults::FaultCmd::parse`), and the rig's receivers
//! as the processes run them: `PlantCanRx::on_frame` (the SSPC cards' and the
//! ECS's command inputs), `PlantFaults::command`, and `EmsCanRx::on_frame` ->
//! `Ems::step` -> `EmsCanTx::frames_due`, whose frames go back to the plant.
//!
//! Input: records of 11 bytes `ID_LO ID_HI CTL D0..D7`. The id is the 11 low
//! bits of the little-endian word (bit 15 set: a 29-bit id of the low 15 bits).
//! `CTL` bits 0-3: length (above 8 reads as 8); bit 4: use the DBC's DLC of the
//! id instead; bit 5: write a valid E2E header (CRC, next alive counter) so the
//! frame gets past E2E into the decoders; bits 6-7: time step before the frame,
//! 0 / 1 / 20 / 1000 ms. At most 32 records.
//!
//! Invariants (beyond "no panic, no abort"):
//! - `Decoded::new(id, data)` succeeds exactly when `id` is in `aea.dbc` and the
//!   length is its DLC; then every signal has a raw value inside its bits and a
//!   finite physical value, and encode(decode(x)) decodes to the same raw values;
//! - an E2E header written by `protect_with_counter` passes a fresh receiver;
//! - `FaultCmd::parse` takes exactly the frames of 8 bytes or more and
//!   `encode(parse(d)) == d[..8]`;
//! - the plant's commands stay in range (supply fractions in 0..=1, ECS mode <= 4),
//!   with or without plant faults; the EMS's supply commands stay in 0..=1;
//! - the receivers count each frame they take at most once.
#![no_main]

use aea_can::hub::faults::FaultCmd;
use aea_can::{CanFrame, CanId};
use aea_rig::ems_io::{EmsCanRx, EmsCanTx};
use aea_rig::plant_faults::PlantFaults;
use aea_rig::plant_io::PlantCanRx;
use can_dbc::codec::{CodecError, Decoded, Encoder, message_meta};
use can_dbc::e2e::{E2eReceiver, E2eSender, E2eStatus, protect_with_counter};
use ems_firmware::{Ems, EmsConfig};
use libfuzzer_sys::fuzz_target;
use plant_emulator::ports::{Commands, Measurements};
use std::collections::HashMap;

const FAULT_CMD_ID: u32 = 0x7D0;
const MAX_RECORDS: usize = 32;

/// The generic codec on one (id, payload).
fn check_codec(id: u32, data: &[u8]) {
    let meta = message_meta(id);
    match Decoded::new(id, data) {
        Ok(dec) => {
            let meta = meta.expect("decoded an id that is not in the DBC");
            assert_eq!(data.len(), usize::from(meta.dlc));
            let mut enc = Encoder::new(id).expect("encoder of a DBC id");
            for (i, sig) in meta.signals.iter().enumerate() {
                let raw = dec.raw_index(i).expect("raw value of a DBC signal");
                let (lo, hi) = sig.raw_limits();
                assert!((lo..=hi).contains(&raw), "{}: raw {raw}", sig.name);
                let phys = dec.phys_index(i).expect("physical value");
                assert!(phys.is_finite(), "{}: {phys}", sig.name);
                assert_eq!(dec.phys(sig.name).map(f64::to_bits), Some(phys.to_bits()));
                enc.set_raw_index(i, raw)
                    .expect("a decoded raw value encodes");
            }
            assert_eq!(enc.payload().len(), data.len());
            let again = Decoded::new(id, enc.payload()).expect("re-decode");
            for i in 0..meta.signals.len() {
                assert_eq!(again.raw_index(i), dec.raw_index(i), "signal {i}");
            }
            assert!(dec.raw_index(meta.signals.len()).is_none());
        }
        Err(CodecError::UnknownMessage { id: got }) => {
            assert_eq!(got, id);
            assert!(meta.is_none(), "DBC id {id:#x} refused as unknown");
        }
        Err(CodecError::WrongLength { expected, got, .. }) => {
            let meta = meta.expect("length checked for an unknown id");
            assert_eq!(expected, meta.dlc);
            assert_eq!(got, data.len());
            assert_ne!(got, usize::from(meta.dlc));
        }
        Err(e) => panic!("decode of {id:#x} failed with {e}"),
    }
}

/// E2E on one payload of a protected message.
fn check_e2e(data_id: u16, data: &[u8]) {
    // Arbitrary bytes: any verdict, no panic; a second look never says Ok again.
    let mut rx = E2eReceiver::new(data_id, 3);
    let first = rx.check(Some(data));
    if first.is_usable() {
        assert_eq!(rx.check(Some(data)), E2eStatus::Repeated);
    }
    assert_eq!(rx.check(None), E2eStatus::NoNewData);
    if data.len() >= 2 {
        let mut p = [0u8; 8];
        p[..data.len()].copy_from_slice(data);
        let p = &mut p[..data.len()];
        let counter = data[1] & 0x0F;
        protect_with_counter(data_id, counter, p).expect("2 bytes or more");
        assert_eq!(E2eReceiver::new(data_id, 3).check(Some(p)), E2eStatus::Ok);
    }
}

fn check_fault_cmd(data: &[u8]) -> Option<FaultCmd> {
    let c = FaultCmd::parse(data);
    assert_eq!(c.is_some(), data.len() >= 8);
    if let Some(c) = c {
        assert_eq!(&c.encode()[..], &data[..8]);
        assert_eq!(FaultCmd::parse(&c.encode()), Some(c));
    }
    c
}

fn check_commands(c: &Commands) {
    for f in c.supply_fraction {
        assert!((0.0..=1.0).contains(&f), "supply fraction {f}");
    }
    assert!(c.ecs_mode <= 4, "ECS mode {}", c.ecs_mode);
}

fuzz_target!(|data: &[u8]| {
    let mut plant_rx = PlantCanRx::new();
    let mut faults = PlantFaults::new();
    let mut ems_rx = EmsCanRx::new();
    let mut ems_tx = EmsCanTx::new();
    let mut ems = Ems::new(EmsConfig::default()).expect("default EMS config");
    let mut senders: HashMap<u32, E2eSender> = HashMap::new();
    let mut k: u64 = 0;
    let mut fed: u64 = 0;
    let mut ems_frames = Vec::new();

    for rec in data.chunks_exact(11).take(MAX_RECORDS) {
        let word = u16::from_le_bytes([rec[0], rec[1]]);
        let ctl = rec[2];
        let id = if word & 0x8000 != 0 {
            CanId::Extended(u32::from(word & 0x7FFF))
        } else {
            CanId::Standard(word & 0x7FF)
        };
        let raw_id = id.raw();
        let meta = message_meta(raw_id);
        let mut len = usize::from(ctl & 0x0F).min(8);
        if ctl & 0x10 != 0
            && let Some(m) = meta
        {
            len = usize::from(m.dlc).min(8);
        }
        let mut payload = [0u8; 8];
        payload.copy_from_slice(&rec[3..11]);
        let payload = &mut payload[..len];
        if ctl & 0x20 != 0
            && let Some(m) = meta.filter(|m| m.is_protected())
        {
            let tx = senders
                .entry(raw_id)
                .or_insert_with(|| E2eSender::new(m.e2e_data_id));
            let _ = tx.protect(payload);
        }
        let dt = [0, 1, 20, 1000][usize::from(ctl >> 6)];
        k += dt;
        let now_us = k * 1000;

        check_codec(raw_id, payload);
        if let Some(m) = meta.filter(|m| m.is_protected()) {
            check_e2e(m.e2e_data_id, payload);
        }
        let frame = CanFrame::new(id, payload).expect("at most 8 bytes");
        assert_eq!(frame.data(), &payload[..]);

        // The plant's node.
        if raw_id == FAULT_CMD_ID
            && let Some(c) = check_fault_cmd(payload)
        {
            faults.command(k, &c);
        } else {
            check_fault_cmd(payload);
        }
        plant_rx.on_frame(k, &frame);
        fed += 1;
        let cmds = plant_rx.commands(k);
        check_commands(&cmds);
        check_commands(&faults.apply_commands(k, cmds));
        let m = faults.apply_measurements(k, &Measurements::default());
        assert!(m.gen_current_a.is_finite() && m.gen_voltage_v.is_finite());
        let mut acks = Vec::new();
        faults.take_acks(&mut acks);
        for a in &acks {
            plant_rx.on_frame(k, a);
            fed += 1;
        }

        // The EMS board: the frame, then one firmware step, then its frames to the plant.
        ems_rx.on_frame(now_us, &frame);
        let inputs = *ems_rx.inputs(now_us);
        let out = ems.step(now_us, &inputs);
        for (_, f) in out.supply.iter() {
            assert!((0.0..=1.0).contains(&f.get()), "EMS supply {}", f.get());
        }
        // Its frames of this instant (sent once per instant, as the board's loop does).
        ems_frames.clear();
        if dt > 0 {
            ems_tx.frames_due(now_us, &out, &mut ems_frames);
        }
        for f in &ems_frames {
            plant_rx.on_frame(k, f);
            fed += 1;
        }
        check_commands(&plant_rx.commands(k));
    }
    let s = plant_rx.stats();
    assert!(s.accepted + s.rejected <= fed);
    let s = ems_rx.stats();
    let n = data.chunks_exact(11).take(MAX_RECORDS).count() as u64;
    assert!(s.accepted + s.rejected <= n);
});
