//! Arbitrary bytes into every message type: no panic, every error a value; and
//! raw values survive an encode/decode round trip through the generated packing.

use can_dbc::MESSAGES;
use can_dbc::codec::{Decoded, Encoder};
use can_dbc::e2e::E2eReceiver;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn decoding_arbitrary_frames_never_panics(id in prop_oneof![
            (0u32..0x800),
            proptest::sample::select(MESSAGES.iter().map(|m| m.id).collect::<Vec<_>>())
        ],
        data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        match Decoded::new(id, &data) {
            Ok(dec) => {
                for i in 0..dec.meta().signals.len() {
                    let raw = dec.raw_index(i).unwrap();
                    let (lo, hi) = dec.meta().signals[i].raw_limits();
                    prop_assert!(raw >= lo && raw <= hi);
                    prop_assert!(dec.phys_index(i).unwrap().is_finite());
                }
                let _ = E2eReceiver::new(dec.meta().e2e_data_id, 3).check(Some(&data));
            }
            Err(e) => { let _ = format!("{e}"); }
        }
    }

    #[test]
    fn raw_round_trip(msg in proptest::sample::select(MESSAGES.to_vec()), seed in any::<u64>()) {
        let mut enc = Encoder::new(msg.id).unwrap();
        let mut want = Vec::new();
        let mut s = seed | 1;
        for (i, sig) in msg.signals.iter().enumerate() {
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            let (lo, hi) = sig.raw_limits();
            let raw = lo + (s % ((hi - lo) as u64 + 1)) as i64;
            enc.set_raw_index(i, raw).unwrap();
            want.push(raw);
        }
        let dec = Decoded::new(msg.id, enc.payload()).unwrap();
        for (i, raw) in want.iter().enumerate() {
            prop_assert_eq!(dec.raw_index(i), Some(*raw), "{} signal {}", msg.name, msg.signals[i].name);
        }
    }
}

#[test]
fn every_message_has_a_period_or_is_event_driven() {
    for m in MESSAGES {
        assert!(m.cycle_time_ms > 0 || m.event_driven, "{}", m.name);
        assert!(m.dlc <= 8, "{}: classic CAN", m.name);
        assert!(!m.extended && m.id < 0x800, "{}: 11-bit plan", m.name);
    }
}
