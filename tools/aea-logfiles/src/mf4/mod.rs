//! `run.mf4`: an ASAM MDF 4.10 file of a run, for asammdf, CANape or a MATLAB/pandas
//! script. Two data groups:
//!
//! - the trace ([`SignalGroup`]): one channel per trace column, `f32`, named exactly as
//!   the column, with its unit and comment; the first column is the time master;
//! - the CAN traffic ([`CanGroup`]): the ASAM MDF bus-logging layout, one channel group
//!   `CAN_DataFrame` (a plain bus event group with a CAN acquisition source) whose
//!   record is `Timestamp` (s, f64) and the composed `CAN_DataFrame` byte array with
//!   `.BusChannel`, `.ID` (29 bits), `.IDE`, `.DLC`, `.DataLength` and `.DataBytes`;
//!   the DBC is embedded as an attachment that the `CAN_DataFrame` channel references,
//!   so asammdf decodes the bus channel without being handed the DBC.
//!
//! Written by hand, not with `mdf4-rs`: the newest `mdf4-rs` that builds with this
//! workspace's Rust (0.3.3) writes `CAN_DataFrame` as one flat byte array with no
//! composed `.ID`/`.DLC`/`.DataBytes` channels and no attachments, so asammdf cannot
//! decode its bus channel, and it has no way to put the trace and the bus group in one
//! file. The subset written here is small: ID, HD, FH, DG, CG, SI, CN, TX, MD, AT, DT.
//!
//! ```
//! use aea_logfiles::mf4::{Channel, SignalGroup, Mf4File, write};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let chans = [Channel { name: "t_s", unit: "s", comment: "time" },
//!              Channel { name: "p_kw", unit: "kW", comment: "power" }];
//! let rows = vec![vec![0.0f32, 1.5], vec![0.1, 2.5]];
//! let sig = SignalGroup { name: "trace", channels: &chans, rows: &rows };
//! let dir = std::env::temp_dir().join(format!("mf4doc{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! write(&dir.join("x.mf4"), &Mf4File { signals: Some(sig), can: None, comment: "doc" })?;
//! # Ok(()) }
//! ```

use crate::candump::LoggedFrame;
use std::path::Path;

/// A channel of the signal group.
#[derive(Debug, Clone, Copy)]
pub struct Channel<'a> {
    /// Name (the trace column).
    pub name: &'a str,
    /// Unit (empty: none).
    pub unit: &'a str,
    /// One-line comment.
    pub comment: &'a str,
}

/// The trace: rows of `f32`, one value per channel; `channels[0]` is the time master (s).
#[derive(Debug, Clone, Copy)]
pub struct SignalGroup<'a, R: AsRef<[f32]>> {
    /// Channel group name.
    pub name: &'a str,
    /// The channels, master first.
    pub channels: &'a [Channel<'a>],
    /// The rows (each at least `channels.len()` long; extra values are ignored).
    pub rows: &'a [R],
}

/// The CAN traffic.
#[derive(Debug, Clone, Copy)]
pub struct CanGroup<'a> {
    /// Every frame of the log, in order.
    pub frames: &'a [LoggedFrame],
    /// The bus's name (acquisition source name, e.g. `vcan0`).
    pub bus: &'a str,
    /// The DBC to attach: file name and contents.
    pub dbc: Option<(&'a str, &'a [u8])>,
    /// What the `Timestamp` channel's seconds are (its comment).
    pub time_comment: &'a str,
}

/// A whole file.
#[derive(Debug, Clone, Copy)]
pub struct Mf4File<'a, R: AsRef<[f32]>> {
    /// The trace, if any.
    pub signals: Option<SignalGroup<'a, R>>,
    /// The bus, if any.
    pub can: Option<CanGroup<'a>>,
    /// The file's comment (HD).
    pub comment: &'a str,
}

/// Why `run.mf4` could not be written.
#[derive(Debug, thiserror::Error)]
pub enum Mf4WriteError {
    /// A row shorter than the channel list.
    #[error("row {row}: {got} values, expected at least {expected} (one per channel)")]
    ShortRow {
        /// Row index.
        row: usize,
        /// Values in it.
        got: usize,
        /// Channels.
        expected: usize,
    },
    /// A signal group without channels.
    #[error("the signal group has no channels (expected a time master first)")]
    NoChannels,
    /// The file could not be written.
    #[error("{path}: cannot write: {err}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        err: std::io::Error,
    },
}

// --- block writer -------------------------------------------------------------------

/// The file in memory: blocks are appended 8-aligned, links patched once targets exist.
struct Blocks {
    b: Vec<u8>,
}

impl Blocks {
    fn pos(&self) -> u64 {
        self.b.len() as u64
    }

    /// Appends a block (`##` + `id`), returns its address.
    fn block(&mut self, id: &[u8; 2], links: &[u64], data: &[u8]) -> u64 {
        let at = self.pos();
        self.b.extend_from_slice(b"##");
        self.b.extend_from_slice(id);
        self.b.extend_from_slice(&[0; 4]);
        let len = 24 + 8 * links.len() + data.len();
        self.b.extend_from_slice(&(len as u64).to_le_bytes());
        self.b
            .extend_from_slice(&(links.len() as u64).to_le_bytes());
        for l in links {
            self.b.extend_from_slice(&l.to_le_bytes());
        }
        self.b.extend_from_slice(data);
        while !self.b.len().is_multiple_of(8) {
            self.b.push(0);
        }
        at
    }

    /// Sets link `i` of the block at `at`.
    fn link(&mut self, at: u64, i: usize, target: u64) {
        let p = at as usize + 24 + 8 * i;
        self.b[p..p + 8].copy_from_slice(&target.to_le_bytes());
    }

    /// A TX block (UTF-8, NUL-terminated, padded to 8 inside the block); 0 for "".
    fn tx(&mut self, text: &str) -> u64 {
        if text.is_empty() {
            return 0;
        }
        self.text(b"TX", text)
    }

    fn text(&mut self, id: &[u8; 2], text: &str) -> u64 {
        let mut d = text.as_bytes().to_vec();
        d.push(0);
        while !d.len().is_multiple_of(8) {
            d.push(0);
        }
        self.block(id, &[], &d)
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// CN data types (ASAM MDF 4.1, cn_data_type).
const DT_UINT_LE: u8 = 0;
const DT_FLOAT_LE: u8 = 4;
const DT_BYTES: u8 = 10;
/// cn_flags bit 10: bus event channel.
const CN_FLAG_BUS_EVENT: u32 = 1 << 10;
/// cg_flags bit 1 (bus event) and bit 2 (plain bus event).
const CG_FLAGS_PLAIN_BUS_EVENT: u16 = 0x2 | 0x4;

struct Cn<'a> {
    name: &'a str,
    unit: &'a str,
    comment: &'a str,
    master: bool,
    data_type: u8,
    byte_offset: u32,
    bit_offset: u8,
    bit_count: u32,
    flags: u32,
    attachment: Option<u64>,
}

impl<'a> Cn<'a> {
    fn value(name: &'a str, data_type: u8, byte_offset: u32, bit_count: u32) -> Self {
        Cn {
            name,
            unit: "",
            comment: "",
            master: false,
            data_type,
            byte_offset,
            bit_offset: 0,
            bit_count,
            flags: 0,
            attachment: None,
        }
    }
}

/// Writes a CN block (links: next, composition, name, source, conversion, data, unit,
/// comment, then the attachment), returns its address.
fn cn(w: &mut Blocks, c: &Cn) -> u64 {
    let name = w.tx(c.name);
    let unit = w.tx(c.unit);
    let comment = w.tx(c.comment);
    let mut links = vec![0, 0, name, 0, 0, 0, unit, comment];
    links.extend(c.attachment);
    let mut d = Vec::with_capacity(72);
    d.push(if c.master { 2 } else { 0 }); // cn_type: 2 master, 0 fixed-length value
    d.push(if c.master { 1 } else { 0 }); // cn_sync_type: 1 time
    d.push(c.data_type);
    d.push(c.bit_offset);
    d.extend_from_slice(&c.byte_offset.to_le_bytes());
    d.extend_from_slice(&c.bit_count.to_le_bytes());
    d.extend_from_slice(&c.flags.to_le_bytes());
    d.extend_from_slice(&0u32.to_le_bytes()); // cn_inval_bit_pos
    d.push(0); // cn_precision
    d.push(0);
    d.extend_from_slice(&(u16::from(c.attachment.is_some())).to_le_bytes());
    d.extend_from_slice(&[0u8; 48]); // value range and limits (flags say invalid)
    w.block(b"CN", &links, &d)
}

/// Writes a chain of CN blocks, returns the first (0 for none).
fn cn_chain(w: &mut Blocks, cns: &[Cn]) -> u64 {
    let mut first = 0;
    let mut prev: Option<u64> = None;
    for c in cns {
        let at = cn(w, c);
        match prev {
            Some(p) => w.link(p, 0, at),
            None => first = at,
        }
        prev = Some(at);
    }
    first
}

/// Writes a DG with one CG; returns the DG's address.
#[allow(clippy::too_many_arguments)]
fn dg(
    w: &mut Blocks,
    acq_name: &str,
    comment: &str,
    source: u64,
    flags: u16,
    path_sep: u16,
    record_bytes: u32,
    cycles: u64,
    first_cn: u64,
    records: &[u8],
) -> u64 {
    let data = if records.is_empty() {
        0
    } else {
        w.block(b"DT", &[], records)
    };
    let name = w.tx(acq_name);
    let cmt = w.tx(comment);
    let mut d = Vec::with_capacity(32);
    d.extend_from_slice(&0u64.to_le_bytes()); // cg_record_id
    d.extend_from_slice(&cycles.to_le_bytes());
    d.extend_from_slice(&flags.to_le_bytes());
    d.extend_from_slice(&path_sep.to_le_bytes());
    d.extend_from_slice(&[0; 4]);
    d.extend_from_slice(&record_bytes.to_le_bytes());
    d.extend_from_slice(&0u32.to_le_bytes()); // cg_inval_bytes
    let cg = w.block(b"CG", &[0, first_cn, name, source, 0, cmt], &d);
    w.block(b"DG", &[0, cg, data, 0], &[0; 8]) // dg_rec_id_size 0
}

fn signal_dg<R: AsRef<[f32]>>(w: &mut Blocks, s: &SignalGroup<R>) -> Result<u64, Mf4WriteError> {
    let n = s.channels.len();
    if n == 0 {
        return Err(Mf4WriteError::NoChannels);
    }
    let cns: Vec<Cn> = s
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| Cn {
            name: c.name,
            unit: c.unit,
            comment: c.comment,
            master: i == 0,
            ..Cn::value(c.name, DT_FLOAT_LE, 4 * i as u32, 32)
        })
        .collect();
    let first = cn_chain(w, &cns);
    let mut rec = Vec::with_capacity(s.rows.len() * n * 4);
    for (i, r) in s.rows.iter().enumerate() {
        let r = r.as_ref();
        if r.len() < n {
            return Err(Mf4WriteError::ShortRow {
                row: i,
                got: r.len(),
                expected: n,
            });
        }
        for x in &r[..n] {
            rec.extend_from_slice(&x.to_le_bytes());
        }
    }
    Ok(dg(
        w,
        s.name,
        "the trace: one record per trace period, each channel named as its trace.csv column",
        0,
        0,
        0,
        4 * n as u32,
        s.rows.len() as u64,
        first,
        &rec,
    ))
}

/// Record of the bus group: Timestamp f64 (0..8), then the CAN_DataFrame byte array
/// (8..23): BusChannel u8, ID u32 (bit 31: IDE), DLC u8, DataLength u8, DataBytes [8].
const CAN_RECORD_BYTES: u32 = 23;
/// The bus channel number the frames carry (CAN1).
pub const BUS_CHANNEL: u8 = 1;

fn can_dg(w: &mut Blocks, c: &CanGroup, attachment: Option<u64>) -> u64 {
    let children = [
        Cn::value("CAN_DataFrame.BusChannel", DT_UINT_LE, 8, 8),
        Cn {
            comment: "identifier (29 bits; 11 for a standard frame)",
            ..Cn::value("CAN_DataFrame.ID", DT_UINT_LE, 9, 29)
        },
        Cn {
            bit_offset: 7,
            comment: "1: extended (29-bit) identifier",
            ..Cn::value("CAN_DataFrame.IDE", DT_UINT_LE, 12, 1)
        },
        Cn::value("CAN_DataFrame.DLC", DT_UINT_LE, 13, 4),
        Cn {
            unit: "byte",
            ..Cn::value("CAN_DataFrame.DataLength", DT_UINT_LE, 14, 8)
        },
        Cn::value("CAN_DataFrame.DataBytes", DT_BYTES, 15, 64),
    ];
    let first_child = cn_chain(w, &children);
    let frame = cn(
        w,
        &Cn {
            comment: "a classic CAN data frame, as can.log holds it",
            flags: CN_FLAG_BUS_EVENT,
            attachment,
            ..Cn::value("CAN_DataFrame", DT_BYTES, 8, 8 * (CAN_RECORD_BYTES - 8))
        },
    );
    w.link(frame, 1, first_child); // cn_composition
    let time = cn(
        w,
        &Cn {
            unit: "s",
            comment: c.time_comment,
            master: true,
            flags: CN_FLAG_BUS_EVENT,
            ..Cn::value("Timestamp", DT_FLOAT_LE, 0, 64)
        },
    );
    w.link(time, 0, frame);
    // SI: source type 2 (bus), bus type 2 (CAN).
    let si_name = w.tx(c.bus);
    let si_path = w.tx(c.bus);
    let si = w.block(b"SI", &[si_name, si_path, 0], &[2, 2, 0, 0, 0, 0, 0, 0]);
    let mut rec = Vec::with_capacity(c.frames.len() * CAN_RECORD_BYTES as usize);
    for f in c.frames {
        rec.extend_from_slice(&f.t_s().to_le_bytes());
        rec.push(BUS_CHANNEL);
        let id = f.id | if f.extended { 0x8000_0000 } else { 0 };
        rec.extend_from_slice(&id.to_le_bytes());
        rec.push(f.dlc);
        rec.push(f.dlc);
        rec.extend_from_slice(&f.bytes);
    }
    dg(
        w,
        "CAN_DataFrame",
        "every frame of can.log (ASAM MDF bus logging, plain bus event group)",
        si,
        CG_FLAGS_PLAIN_BUS_EVENT,
        u16::from(b'.'),
        CAN_RECORD_BYTES,
        c.frames.len() as u64,
        time,
        &rec,
    )
}

fn attachment(w: &mut Blocks, name: &str, contents: &[u8]) -> u64 {
    let file = w.tx(name);
    let mime = w.tx("application/x-dbc");
    let mut d = Vec::with_capacity(40 + contents.len());
    d.extend_from_slice(&1u16.to_le_bytes()); // at_flags: embedded, not compressed, no MD5
    d.extend_from_slice(&0u16.to_le_bytes()); // at_creator_index: FH 0
    d.extend_from_slice(&[0; 4]);
    d.extend_from_slice(&[0; 16]); // MD5 (not valid per the flags)
    d.extend_from_slice(&(contents.len() as u64).to_le_bytes());
    d.extend_from_slice(&(contents.len() as u64).to_le_bytes());
    d.extend_from_slice(contents);
    w.block(b"AT", &[0, file, mime, 0], &d)
}

/// The whole file as bytes.
pub fn to_bytes<R: AsRef<[f32]>>(f: &Mf4File<R>) -> Result<Vec<u8>, Mf4WriteError> {
    let mut w = Blocks {
        b: Vec::with_capacity(1 << 16),
    };
    // ID block: 64 bytes, no header.
    w.b.extend_from_slice(b"MDF     4.10    aea     ");
    w.b.extend_from_slice(&[0; 4]);
    w.b.extend_from_slice(&410u16.to_le_bytes());
    w.b.extend_from_slice(&[0; 34]); // reserved, then unfinalized flags 0 (finalized)
    // HD: dg_first, fh_first, ch_first, at_first, ev_first, md_comment; start time 0 ns
    // (the channels' own times are absolute: see the Timestamp and t_s comments).
    let hd = w.block(b"HD", &[0; 6], &[0; 32]);
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let fh_md = w.text(
        b"MD",
        &format!(
            "<FHcomment xmlns=\"http://www.asam.net/mdf/v4\"><TX>{}</TX><tool_id>aea</tool_id>\
             <tool_vendor>aea-hil</tool_vendor><tool_version>{}</tool_version></FHcomment>",
            xml_escape(f.comment),
            env!("CARGO_PKG_VERSION")
        ),
    );
    let mut fh = Vec::with_capacity(16);
    fh.extend_from_slice(&now_ns.to_le_bytes());
    fh.extend_from_slice(&[0; 8]); // tz, dst, flags (UTC), reserved
    let fh = w.block(b"FH", &[0, fh_md], &fh);
    w.link(hd, 1, fh);
    let hd_md = w.tx(f.comment);
    w.link(hd, 5, hd_md);
    let at = match f.can.and_then(|c| c.dbc) {
        Some((name, contents)) => {
            let at = attachment(&mut w, name, contents);
            w.link(hd, 3, at);
            Some(at)
        }
        None => None,
    };
    let mut dgs = Vec::new();
    if let Some(s) = &f.signals {
        dgs.push(signal_dg(&mut w, s)?);
    }
    if let Some(c) = &f.can {
        dgs.push(can_dg(&mut w, c, at));
    }
    if let Some(first) = dgs.first() {
        w.link(hd, 0, *first);
    }
    for pair in dgs.windows(2) {
        w.link(pair[0], 0, pair[1]);
    }
    Ok(w.b)
}

/// Writes the file (to `PATH.part`, then renamed: a reader never sees half a file).
pub fn write<R: AsRef<[f32]>>(path: &Path, f: &Mf4File<R>) -> Result<(), Mf4WriteError> {
    let bytes = to_bytes(f)?;
    let tmp = path.with_extension("mf4.part");
    let io = |err| Mf4WriteError::Io {
        path: path.display().to_string(),
        err,
    };
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests;
