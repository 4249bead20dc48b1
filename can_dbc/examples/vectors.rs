//! Test vectors for the cross-check of the codec against cantools (hil_tests/test_codec.py).
//!
//! - `vectors encode`: one JSON object per line for every message of aea.dbc: edge values
//!   (every signal at its min, at its max, at zero where allowed) and 20 pseudo-random
//!   frames, each with the physical values set, the payload the Rust codec produced and,
//!   for protected messages, the same payload with the E2E header (data ID, counter, CRC).
//! - `vectors decode`: reads `{"id": .., "data": "hex"}` lines on stdin (cantools' own
//!   encodings) and prints the Rust decoding of every signal, raw and physical.

use can_dbc::codec::{Decoded, Encoder};
use can_dbc::e2e::protect_with_counter;
use can_dbc::{MESSAGES, MessageMeta};
use serde_json::{Map, Value, json};
use std::io::BufRead;

/// xorshift64*: deterministic pseudo-random numbers without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn emit(meta: &MessageMeta, kind: &str, values: &[(usize, f64)], counter: u8) {
    let mut enc = Encoder::new(meta.id).expect("message of the DBC");
    let mut phys = Map::new();
    for &(i, v) in values {
        enc.set_index(i, v).expect("value within the DBC range");
        let sig = &meta.signals[i];
        // The physical value after quantisation, as a decoder must return it.
        phys.insert(sig.name.into(), json!(sig.to_phys(sig.to_raw(v).unwrap())));
    }
    let data = enc.payload().to_vec();
    let mut line = json!({"id": meta.id, "name": meta.name, "kind": kind, "data": hex(&data), "signals": phys});
    if meta.is_protected() {
        let mut p = data.clone();
        protect_with_counter(meta.e2e_data_id, counter, &mut p).unwrap();
        line["e2e"] = json!({"data_id": meta.e2e_data_id, "counter": counter, "data": hex(&p)});
    }
    println!("{line}");
}

fn encode() {
    let mut rng = Rng(0x5EED_AEA0_2026_1213);
    for meta in MESSAGES {
        let n = meta.signals.len();
        let all = |f: &dyn Fn(&can_dbc::SignalMeta) -> f64| -> Vec<(usize, f64)> {
            (0..n).map(|i| (i, f(&meta.signals[i]))).collect()
        };
        emit(meta, "min", &all(&|s| s.min), 0);
        emit(meta, "max", &all(&|s| s.max), 14);
        emit(
            meta,
            "zero",
            &all(&|s| {
                if s.min <= 0.0 && s.max >= 0.0 {
                    0.0
                } else {
                    s.min
                }
            }),
            7,
        );
        for k in 0..20u8 {
            let vals: Vec<(usize, f64)> = (0..n)
                .map(|i| {
                    let s = &meta.signals[i];
                    let (lo, hi) = s.raw_limits();
                    // A random raw value whose physical value is inside [min, max].
                    let rmin = ((s.min - s.offset) / s.factor).ceil().max(lo as f64) as i64;
                    let rmax = ((s.max - s.offset) / s.factor).floor().min(hi as f64) as i64;
                    let span = (rmax - rmin) as u64 + 1;
                    let raw = rmin + (rng.next() % span) as i64;
                    (i, s.to_phys(raw))
                })
                .collect();
            emit(meta, "random", &vals, k % 15);
        }
    }
}

fn decode() {
    for line in std::io::stdin().lock().lines() {
        let line = line.expect("stdin");
        let v: Value = serde_json::from_str(&line).expect("one JSON object per line");
        let id = v["id"].as_u64().expect("id") as u32;
        let data_hex = v["data"].as_str().expect("data");
        let data: Vec<u8> = (0..data_hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&data_hex[i..i + 2], 16).unwrap())
            .collect();
        let dec = Decoded::new(id, &data).expect("a frame of the DBC");
        let mut phys = Map::new();
        let mut raw = Map::new();
        for (i, s) in dec.meta().signals.iter().enumerate() {
            phys.insert(s.name.into(), json!(dec.phys_index(i).unwrap()));
            raw.insert(s.name.into(), json!(dec.raw_index(i).unwrap()));
        }
        println!("{}", json!({"id": id, "signals": phys, "raw": raw}));
    }
}

fn main() {
    match std::env::args().nth(1).as_deref() {
        Some("encode") => encode(),
        Some("decode") => decode(),
        _ => {
            eprintln!("usage: vectors encode | vectors decode < lines");
            std::process::exit(2);
        }
    }
}
