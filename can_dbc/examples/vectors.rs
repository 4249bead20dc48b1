//! Test vectors for the cross-check of the codec against cantools (hil_tests/test_codec.py).
//!
//! - `vectors encode`: one JSON object per line for every message of aea.dbc: edge values
//!   (every signal at its min, at its max, at zero where allowed) and 20 pseudo-random
//!   frames, each with the physical values set, the payload the Rust codec produced and,
//!   for protected messages, the same payload with the E2E header (data ID, counter, CRC).
//! - `vectors guard`: one JSON object per line for pseudo-random streams of one protected
//!   message (the real sender with jitter and lost frames, beside floods of forged,
//!   frozen-counter, replayed and counter-continuing frames at random rates, and noise),
//!   each frame with its arrival time, bytes and the verdict of `can_dbc::e2e::guard`, for
//!   the python mirror (`hil_tests/e2e.py` `GuardedReceiver`) to reproduce.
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

/// The guard's verdicts on pseudo-random streams (see the module docs).
fn guard() {
    use can_dbc::e2e::guard::E2eGuard;
    let mut rng = Rng(0x5EED_E2E0_6A4D);
    for stream in 0..200u64 {
        let data_id = 0xA10 + (stream % 5) as u16;
        let cycle_us = [10_000u64, 20_000, 100_000][(rng.next() % 3) as usize];
        let latch = !rng.next().is_multiple_of(4);
        let mut ev: Vec<(u64, Vec<u8>)> = Vec::new();
        let frame = |c: u64, v: u8| {
            let mut f = vec![0, 0, v, v ^ 0x55, v, v];
            protect_with_counter(data_id, (c % 15) as u8, &mut f).expect("6 bytes");
            f
        };
        let n_real = 120u64;
        let mut real = Vec::new();
        for n in 0..n_real {
            // +-30 % of the cycle on every instant, 1 frame in 12 lost
            let jit = (rng.next() % 601) as i64 - 300;
            let t = (1_000_000 + n * cycle_us) as i64 + jit * cycle_us as i64 / 1000;
            if rng.next().is_multiple_of(12) {
                continue;
            }
            real.push((t as u64, n));
            ev.push((t as u64, frame(n, 100)));
        }
        let kind = rng.next() % 5;
        let period = [300u64, 700, 1_000, 3_000, 10_000, 100_000][(rng.next() % 6) as usize];
        let t0 = 1_000_000 + (20 + rng.next() % 40) * cycle_us + rng.next() % cycle_us;
        let t1 = t0 + (10 + rng.next() % 60) * cycle_us;
        let frozen = rng.next() % 15;
        let back = rng.next() % 40;
        let mut t = t0;
        while t < t1 && kind < 4 && ev.len() < 2_000 {
            let seen = real.iter().rev().find(|(ta, _)| *ta < t).map_or(0, |r| r.1);
            match kind {
                0 => ev.push((t, frame(frozen, 0))),
                1 => ev.push((t, frame(seen + 1, 0))),
                2 => ev.push((t, frame(seen + 15 - back % 15, 100))),
                _ => {
                    let mut f = frame(rng.next(), rng.next() as u8);
                    if rng.next().is_multiple_of(3) {
                        f[0] ^= 1 << (rng.next() % 8);
                    }
                    ev.push((t, f));
                }
            }
            t += period + rng.next() % (period / 2 + 1);
        }
        if kind == 4 {
            for &(ta, n) in real.iter().filter(|(ta, _)| (t0..t1).contains(ta)) {
                ev.push((ta + rng.next() % (cycle_us / 2), frame(n + 1, 0)));
            }
        }
        ev.sort_by_key(|e| e.0);
        let mut g = E2eGuard::new(data_id, 3, cycle_us, latch);
        let frames: Vec<Value> = ev
            .iter()
            .map(|(t, f)| {
                let v = g.check(f, *t);
                json!([
                    t,
                    hex(f),
                    v.name(),
                    g.degraded(),
                    g.suspects_last_accepted()
                ])
            })
            .collect();
        println!(
            "{}",
            json!({"data_id": data_id, "cycle_us": cycle_us, "latch": latch, "frames": frames})
        );
    }
}

fn main() {
    match std::env::args().nth(1).as_deref() {
        Some("encode") => encode(),
        Some("decode") => decode(),
        Some("guard") => guard(),
        _ => {
            eprintln!("usage: vectors encode | vectors guard | vectors decode < lines");
            std::process::exit(2);
        }
    }
}
