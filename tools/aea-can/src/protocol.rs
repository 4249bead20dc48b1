//! The socketcand wire protocol, both directions, as the daemon
//! (linux-can/socketcand, `src/state_raw.c`, `src/state_bcm.c`) writes and
//! reads it. No crate speaks the server side of socketcand, so this is
//! hand-written: a stream splitter for `< ... >` messages, a command parser,
//! and the formatters of the daemon's replies.

use std::fmt::Write as _;
use std::time::{Duration, SystemTime};

use crate::frame::{CanFrame, CanId, EXTENDED_ID_MAX, STANDARD_ID_MAX};

/// One piece of a byte stream cut into socketcand messages.
#[derive(Debug, PartialEq, Eq)]
pub enum Piece {
    /// A whole `< ... >` message, brackets included.
    Message(String),
    /// Bytes outside any `< >` (whitespace excluded): how many.
    Garbage(usize),
    /// A message grew past the limit without its closing `>`.
    Overlong,
}

/// Cuts a TCP byte stream into `< ... >` messages (no delimiter needed between them).
#[derive(Debug)]
pub struct Splitter {
    buf: Vec<u8>,
    in_msg: bool,
    max_len: usize,
}

impl Splitter {
    /// A splitter that reports [`Piece::Overlong`] for messages longer than `max_len` bytes.
    pub fn new(max_len: usize) -> Self {
        Splitter {
            buf: Vec::with_capacity(128),
            in_msg: false,
            max_len,
        }
    }

    /// Feeds bytes; calls `out` for every piece found. After `Overlong` the
    /// partial message is discarded and splitting continues.
    pub fn push(&mut self, data: &[u8], mut out: impl FnMut(Piece)) {
        let mut garbage = 0usize;
        for &b in data {
            if self.in_msg {
                if b == b'<' {
                    // A new message starts before the old one closed: the old one is garbage.
                    garbage += self.buf.len();
                    self.buf.clear();
                    self.buf.push(b);
                    continue;
                }
                self.buf.push(b);
                if b == b'>' {
                    self.in_msg = false;
                    if garbage > 0 {
                        out(Piece::Garbage(garbage));
                        garbage = 0;
                    }
                    out(Piece::Message(
                        String::from_utf8_lossy(&self.buf).into_owned(),
                    ));
                    self.buf.clear();
                } else if self.buf.len() > self.max_len {
                    self.in_msg = false;
                    self.buf.clear();
                    out(Piece::Overlong);
                }
            } else if b == b'<' {
                self.in_msg = true;
                self.buf.clear();
                self.buf.push(b);
            } else if !b.is_ascii_whitespace() {
                garbage += 1;
            }
        }
        if garbage > 0 {
            out(Piece::Garbage(garbage));
        }
    }
}

/// The words of a message between its brackets.
pub fn words(msg: &str) -> Vec<&str> {
    let inner = msg
        .strip_prefix('<')
        .and_then(|m| m.strip_suffix('>'))
        .unwrap_or(msg);
    inner.split_ascii_whitespace().collect()
}

/// Parses an identifier token as socketcand does: hex, extended when written
/// with exactly 8 digits; range-checked (the daemon is not).
pub fn parse_id(token: &str) -> Result<CanId, String> {
    let raw = u32::from_str_radix(token, 16).map_err(|_| format!("bad CAN id '{token}'"))?;
    if token.len() == 8 {
        if raw > EXTENDED_ID_MAX {
            return Err(format!("extended CAN id '{token}' above 1FFFFFFF"));
        }
        Ok(CanId::Extended(raw))
    } else {
        if raw > STANDARD_ID_MAX as u32 {
            return Err(format!(
                "standard CAN id '{token}' above 7FF (write extended ids with 8 digits)"
            ));
        }
        Ok(CanId::Standard(raw as u16))
    }
}

/// Parses the body of a `send`/`update` command: `ID DLC b0 ...`.
pub fn parse_frame_tokens(tokens: &[&str]) -> Result<CanFrame, String> {
    let (id_tok, rest) = tokens.split_first().ok_or("missing CAN id")?;
    let id = parse_id(id_tok)?;
    let (dlc_tok, bytes) = rest.split_first().ok_or("missing DLC")?;
    // socketcand reads the DLC with %hhu (decimal); python-can writes it in
    // hex. For 0..=8 the two agree.
    let dlc: usize = dlc_tok
        .parse()
        .map_err(|_| format!("bad DLC '{dlc_tok}'"))?;
    if dlc > 8 {
        return Err(format!("DLC {dlc} above 8"));
    }
    if bytes.len() != dlc {
        return Err(format!("DLC {dlc} but {} data bytes", bytes.len()));
    }
    let mut data = [0u8; 8];
    for (i, b) in bytes.iter().enumerate() {
        if b.is_empty() || b.len() > 2 {
            return Err(format!("bad data byte '{b}'"));
        }
        data[i] = u8::from_str_radix(b, 16).map_err(|_| format!("bad data byte '{b}'"))?;
    }
    CanFrame::new(id, &data[..dlc]).map_err(|e| e.to_string())
}

/// `sec.usec` of a timestamp, as socketcand prints `struct timeval`.
fn sec_usec(ts: SystemTime) -> (u64, u32) {
    let d = ts
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or(Duration::ZERO);
    (d.as_secs(), d.subsec_micros())
}

/// Appends a raw-mode frame exactly as `state_raw.c` writes it:
/// `< frame 123 1700000000.123456 DEADBEEF >` (data run together, uppercase).
pub fn write_raw_frame(out: &mut String, frame: &CanFrame, ts: SystemTime) {
    let (s, us) = sec_usec(ts);
    let _ = write!(out, "< frame {} {s}.{us:06} ", frame.id());
    for b in frame.data() {
        let _ = write!(out, "{b:02X}");
    }
    out.push_str(" >");
}

/// Appends a BCM-mode frame as `state_bcm.c` writes it: every byte followed
/// by a space, then ` >` (`< frame 123 1.000000 DE AD  >`).
pub fn write_bcm_frame(out: &mut String, frame: &CanFrame, ts: SystemTime) {
    let (s, us) = sec_usec(ts);
    let _ = write!(out, "< frame {} {s}.{us:06} ", frame.id());
    for b in frame.data() {
        let _ = write!(out, "{b:02X} ");
    }
    out.push_str(" >");
}

/// Appends a `send` command as python-can writes it (`< send 123 2 a 1f >`,
/// lower-case unpadded bytes); socketcand and the hub both accept it.
pub fn write_send(out: &mut String, frame: &CanFrame) {
    let _ = write!(out, "< send {} {}", frame.id(), frame.dlc());
    for b in frame.data() {
        let _ = write!(out, " {b:x}");
    }
    out.push_str(" >");
}

/// Parses a `< frame ID SEC.USEC DATA >` message (data run together as in raw
/// mode, or space separated as in BCM mode).
pub fn parse_frame_message(msg: &str) -> Option<(CanFrame, SystemTime)> {
    let w = words(msg);
    if w.first() != Some(&"frame") || w.len() < 3 {
        return None;
    }
    let id = parse_id(w[1]).ok()?;
    let (sec, usec) = w[2].split_once('.')?;
    let sec: u64 = sec.parse().ok()?;
    // Microseconds below one second, as `struct timeval` holds them: a longer
    // field used to saturate into whole seconds (found by fuzzing).
    let usec: u32 = usec.parse().ok().filter(|us| *us < 1_000_000)?;
    let hex: String = w[3..].concat();
    if !hex.len().is_multiple_of(2) || hex.len() > 16 {
        return None;
    }
    let mut data = [0u8; 8];
    for (i, pair) in hex.as_bytes().chunks(2).enumerate() {
        let s = std::str::from_utf8(pair).ok()?;
        data[i] = u8::from_str_radix(s, 16).ok()?;
    }
    let frame = CanFrame::new(id, &data[..hex.len() / 2]).ok()?;
    // Checked: a peer's seconds near u64::MAX overflowed `SystemTime + Duration`
    // and panicked the client's reader (seen while fixing the fuzz finding above).
    let ts = SystemTime::UNIX_EPOCH.checked_add(Duration::new(sec, usec * 1000))?;
    Some((frame, ts))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(data: &[u8]) -> Vec<Piece> {
        let mut s = Splitter::new(64);
        let mut v = Vec::new();
        s.push(data, |p| v.push(p));
        v
    }

    #[test]
    fn splits_back_to_back_messages_and_counts_garbage() {
        let p = split(b"< hi >< open vcan0 >xx  < echo >");
        assert_eq!(
            p,
            vec![
                Piece::Message("< hi >".into()),
                Piece::Message("< open vcan0 >".into()),
                Piece::Garbage(2),
                Piece::Message("< echo >".into()),
            ]
        );
    }

    #[test]
    fn split_across_reads() {
        let mut s = Splitter::new(64);
        let mut v = Vec::new();
        s.push(b"< send 1", |p| v.push(p));
        s.push(b"23 0 >", |p| v.push(p));
        assert_eq!(v, vec![Piece::Message("< send 123 0 >".into())]);
    }

    #[test]
    fn overlong_is_reported() {
        let p = split(
            &[b'<'; 1]
                .iter()
                .chain([b'a'; 100].iter())
                .copied()
                .collect::<Vec<_>>(),
        );
        // The rest of the overlong message counts as garbage.
        assert_eq!(p, vec![Piece::Overlong, Piece::Garbage(100 - 64)]);
    }

    #[test]
    fn raw_frame_format_is_socketcands() {
        let ts = SystemTime::UNIX_EPOCH + Duration::from_micros(23_424_242);
        let mut s = String::new();
        let f = CanFrame::new(CanId::Standard(0x12), &[0x11, 0x22, 0xAB]).unwrap();
        write_raw_frame(&mut s, &f, ts);
        assert_eq!(s, "< frame 012 23.424242 1122AB >");
        s.clear();
        let f = CanFrame::new(CanId::Extended(0x1AAA_AAAA), &[]).unwrap();
        write_raw_frame(&mut s, &f, ts);
        assert_eq!(s, "< frame 1AAAAAAA 23.424242  >");
        assert_eq!(parse_frame_message(&s), Some((f, ts)));
        s.clear();
        let f = CanFrame::new(CanId::Standard(0x123), &[1, 0xF1]).unwrap();
        write_bcm_frame(&mut s, &f, ts);
        assert_eq!(s, "< frame 123 23.424242 01 F1  >");
        assert_eq!(parse_frame_message(&s), Some((f, ts)));
    }

    #[test]
    fn frame_timestamps_out_of_range_are_refused() {
        // Seconds past what SystemTime holds: None, not a panic.
        assert_eq!(
            parse_frame_message("< frame 123 18446744073709551615.999999 01 >"),
            None
        );
        // A microsecond field of a second or more is not a timeval.
        assert_eq!(parse_frame_message("< frame 123 23.424000001 01 >"), None);
        assert_eq!(parse_frame_message("< frame 123 23.1000000 01 >"), None);
        let ts = SystemTime::UNIX_EPOCH + Duration::new(23, 999_999_000);
        let f = CanFrame::new(CanId::Standard(0x123), &[1]).unwrap();
        assert_eq!(
            parse_frame_message("< frame 123 23.999999 01 >"),
            Some((f, ts))
        );
    }

    #[test]
    fn send_parsing() {
        let w = words("< send 1AAAAAAA 2 1 f1 >");
        let f = parse_frame_tokens(&w[1..]).unwrap();
        assert_eq!(f.id(), CanId::Extended(0x1AAA_AAAA));
        assert_eq!(f.data(), &[1, 0xF1]);
        assert!(parse_frame_tokens(&words("< send 800 0 >")[1..]).is_err());
        assert!(parse_frame_tokens(&words("< send 123 2 1 >")[1..]).is_err());
        assert!(parse_frame_tokens(&words("< send 123 9 1 2 3 4 5 6 7 8 9 >")[1..]).is_err());
        assert!(parse_frame_tokens(&words("< send 123 1 100 >")[1..]).is_err());
        assert!(parse_frame_tokens(&words("< send zz 0 >")[1..]).is_err());
        let mut s = String::new();
        write_send(&mut s, &f);
        assert_eq!(s, "< send 1AAAAAAA 2 1 f1 >");
    }
}
