//! Fuzzes the socketcand wire protocol of `aea-can` (`tools/aea-can/src/protocol.rs`),
//! both sides of it, with an arbitrary TCP byte stream:
//!
//! - `Splitter::push`: the stream splitter the hub's client sessions and the
//!   `socketcand://` client backend both run on every read;
//! - the server (hub) side: `words`, `parse_id`, `parse_frame_tokens` on every
//!   message, as `send` / `update` / `add` / `delete` / `subscribe` use them;
//! - the client side: `parse_frame_message` (`< frame ID SEC.USEC DATA >`), as
//!   `SocketcandBackend` files every message it receives.
//!
//! Invariants (beyond "no panic, no abort"):
//! - splitting the stream in two reads gives the same messages, the same number
//!   of overlong messages and the same garbage byte count as one read;
//! - every message starts with `<`, ends with `>`, holds no other `<`, and is at
//!   most `MAX_LEN + 1` bytes;
//! - whatever parses round-trips through the matching formatter: an id through
//!   `CanId`'s `Display`, a `send` body through `write_send`, a received frame
//!   through `write_raw_frame` and `write_bcm_frame`.
#![no_main]

use aea_can::protocol::{
    Piece, Splitter, parse_frame_message, parse_frame_tokens, parse_id, words, write_bcm_frame,
    write_raw_frame, write_send,
};
use libfuzzer_sys::fuzz_target;

/// The hub's default `max_message_len` is larger; a small limit reaches the
/// overlong path with short inputs.
const MAX_LEN: usize = 256;

#[derive(Default, Debug, PartialEq)]
struct Cut {
    messages: Vec<String>,
    garbage: usize,
    overlong: usize,
}

fn split(chunks: &[&[u8]]) -> Cut {
    let mut s = Splitter::new(MAX_LEN);
    let mut cut = Cut::default();
    for c in chunks {
        s.push(c, |p| match p {
            Piece::Message(m) => cut.messages.push(m),
            Piece::Garbage(n) => {
                assert!(n > 0, "empty garbage piece");
                cut.garbage += n;
            }
            Piece::Overlong => cut.overlong += 1,
        });
    }
    cut
}

fn check_message(m: &str) {
    assert!(m.starts_with('<') && m.ends_with('>'), "{m:?}");
    assert_eq!(m.matches('<').count(), 1, "{m:?}");
    assert!(
        m.len() <= MAX_LEN + 1 || m.contains('\u{FFFD}'),
        "{} bytes",
        m.len()
    );

    let w = words(m);
    // Server side: every word as an id, the rest as a frame body.
    for tok in &w {
        if let Ok(id) = parse_id(tok) {
            assert_eq!(parse_id(&id.to_string()), Ok(id), "id {tok:?}");
        }
    }
    for start in 1..w.len().min(4) {
        // `send ID DLC ..` / `update ..` at 1, `add SEC USEC ID DLC ..` at 3.
        if let Ok(f) = parse_frame_tokens(&w[start..]) {
            let mut s = String::new();
            write_send(&mut s, &f);
            let back = words(&s);
            assert_eq!(back[0], "send");
            assert_eq!(parse_frame_tokens(&back[1..]), Ok(f), "{s:?}");
        }
    }
    // Client side: a received frame.
    if let Some((f, ts)) = parse_frame_message(m) {
        for write in [write_raw_frame, write_bcm_frame] {
            let mut s = String::new();
            write(&mut s, &f, ts);
            assert_eq!(parse_frame_message(&s), Some((f, ts)), "{m:?} -> {s:?}");
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let whole = split(&[data]);
    // The first byte picks where a second read starts.
    let at = data
        .first()
        .map_or(0, |&b| usize::from(b) % (data.len() + 1));
    let (a, b) = data.split_at(at);
    let two = split(&[a, b]);
    assert_eq!(whole, two, "split at {at}");
    for m in &whole.messages {
        check_message(m);
    }
});
