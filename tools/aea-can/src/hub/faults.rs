//! Fault insertion on the segment: the hub plays a HIL fault insertion unit (FIU).
//!
//! Test equipment sends `TEST_FaultCmd` (0x7D0) on the bus; the hub applies the bus
//! faults among them and answers each with `FIU_FaultAck` (0x7D1, sent by the hub as
//! node 0). Plant faults (kinds 8..=16) are left to the plant's node, which sees the
//! same command frame and acknowledges it itself. Layouts as `can_dbc/aea.dbc`
//! (little-endian): `FaultSeq` byte 0, `FaultKind` bits 8..13, `FaultCanId` bits
//! 13..24, `FaultTarget` byte 3, `FaultParam` bytes 4..6, `FaultDuration` bytes 6..8
//! (10 ms units, 0 = until cleared).
//!
//! Bus faults, all on the frames of one identifier `FaultCanId`:
//!
//! | kind | what | `FaultParam` | `FaultTarget` |
//! |---|---|---|---|
//! | 2 `BUS_DROP` | the frame never reaches the bus | rate, per mille (0 = 1000) | - |
//! | 3 `BUS_DELAY` | held, then sent in order | delay, ms | - |
//! | 4 `BUS_CORRUPT` | data bits flipped (the E2E CRC must catch it) | XOR mask: low byte on data byte 2, high byte on byte 3 (0 = 0x0001) | rate, % (0 = 100) |
//! | 5 `BUS_REPLAY` | replaced by the frame of the same id sent N frames earlier | N, 1..=16 (0 = 5) | rate, % (0 = 100) |
//! | 6 `BUS_OFF_NODE` | the node that last sent `FaultCanId` goes bus-off: none of its frames reach the bus until the fault ends (recovery) | - | - |
//! | 7 `BABBLING` | a phantom node floods `FaultCanId` with 8-byte frames | share of the bus capacity, per mille (0 = 1000), at the hub's bit rate or 500 kbit/s nominal | - |
//!
//! `CLEAR` (0) ends the bus fault started by the command whose `FaultSeq` equals
//! `FaultTarget`, or every bus fault with `FaultTarget` 255. Acks: `ACCEPTED` when
//! applied, `REJECTED` (applier `NONE`) for what nobody applies (`RESERVED`, kinds
//! above 16, a bus-off of a node never heard, more than [`MAX_ACTIVE`] faults),
//! `EXPIRED` when a duration runs out, `CLEARED` for a `CLEAR`.
//!
//! ```
//! use aea_can::hub::faults::{FaultCmd, FaultKind};
//! let cmd = FaultCmd { seq: 7, kind: 2, can_id: 0x020, target: 0, param: 500, duration_cs: 100 };
//! let back = FaultCmd::parse(&cmd.encode()).ok_or("bad layout")?;
//! assert_eq!(back, cmd);
//! assert_eq!(FaultKind::from_raw(back.kind), FaultKind::BusDrop);
//! # Ok::<(), &str>(())
//! ```

use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

use super::NodeId;
use super::bus::Pending;
use crate::frame::{CanFrame, CanId};

/// `TEST_FaultCmd` identifier.
pub const FAULT_CMD_ID: u32 = 0x7D0;
/// `FIU_FaultAck` identifier.
pub const FAULT_ACK_ID: u32 = 0x7D1;
/// Bus faults active at once, at most.
pub const MAX_ACTIVE: usize = 16;
/// Frames waiting in a `BUS_DELAY`, at most (older ones are sent at once beyond).
const MAX_DELAYED: usize = 4096;
/// Identifiers whose recent frames are kept for `BUS_REPLAY`.
const MAX_HISTORY_IDS: usize = 4096;
/// Frames of history kept per identifier.
const HISTORY_LEN: usize = 16;
/// Node id of the phantom babbling node.
pub const BABBLER_NODE: NodeId = u64::MAX - 1;
/// Nominal bit rate when the hub models no physics (`aea.dbc`: 500 kbit/s).
const NOMINAL_BITRATE: u32 = 500_000;

/// `FaultKind` of `aea.dbc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// 0: clear faults.
    Clear,
    /// 2..=7: a bus fault the hub applies.
    BusDrop,
    /// 3.
    BusDelay,
    /// 4.
    BusCorrupt,
    /// 5.
    BusReplay,
    /// 6.
    BusOffNode,
    /// 7.
    Babbling,
    /// 8..=16: a plant fault (applied by the plant's node).
    Plant,
    /// 1 (`RESERVED`) or above 16.
    Unknown,
}

impl FaultKind {
    /// The kind of a raw `FaultKind` value.
    pub fn from_raw(v: u8) -> Self {
        match v {
            0 => Self::Clear,
            2 => Self::BusDrop,
            3 => Self::BusDelay,
            4 => Self::BusCorrupt,
            5 => Self::BusReplay,
            6 => Self::BusOffNode,
            7 => Self::Babbling,
            8..=16 => Self::Plant,
            _ => Self::Unknown,
        }
    }
}

/// `FaultAckStatus` of `aea.dbc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum AckStatus {
    /// Applied.
    Accepted = 0,
    /// Not applied.
    Rejected = 1,
    /// Still active.
    Active = 2,
    /// Its duration ran out.
    Expired = 3,
    /// Cleared by a `CLEAR`.
    Cleared = 4,
}

/// `FaultApplier` of `aea.dbc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Applier {
    /// Nobody.
    None = 0,
    /// The hub (bus faults).
    Bus = 1,
    /// The plant's node.
    Plant = 2,
    /// The EMS board.
    EmsNode = 3,
}

/// A decoded `TEST_FaultCmd`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultCmd {
    /// `FaultSeq`: names the fault in acks and `CLEAR`s.
    pub seq: u8,
    /// `FaultKind`, raw (5 bits).
    pub kind: u8,
    /// `FaultCanId` (11 bits).
    pub can_id: u16,
    /// `FaultTarget`.
    pub target: u8,
    /// `FaultParam`.
    pub param: u16,
    /// `FaultDuration` in 10 ms units (0 = until cleared).
    pub duration_cs: u16,
}

impl FaultCmd {
    /// Decodes the 8 data bytes of a `TEST_FaultCmd`; None for a short frame.
    pub fn parse(data: &[u8]) -> Option<Self> {
        let d: &[u8; 8] = data.get(..8)?.try_into().ok()?;
        Some(Self {
            seq: d[0],
            kind: d[1] & 0x1F,
            can_id: (u16::from(d[1]) >> 5 | u16::from(d[2]) << 3) & 0x7FF,
            target: d[3],
            param: u16::from_le_bytes([d[4], d[5]]),
            duration_cs: u16::from_le_bytes([d[6], d[7]]),
        })
    }

    /// The 8 data bytes (for tests and test equipment written in Rust).
    pub fn encode(&self) -> [u8; 8] {
        let id = self.can_id & 0x7FF;
        let p = self.param.to_le_bytes();
        let t = self.duration_cs.to_le_bytes();
        [
            self.seq,
            (self.kind & 0x1F) | ((id as u8) << 5),
            (id >> 3) as u8,
            self.target,
            p[0],
            p[1],
            t[0],
            t[1],
        ]
    }

    /// The fault's duration, None = until cleared.
    pub fn duration(&self) -> Option<Duration> {
        (self.duration_cs > 0).then(|| Duration::from_millis(u64::from(self.duration_cs) * 10))
    }
}

/// A `FIU_FaultAck` frame.
pub fn ack_frame(seq: u8, kind: u8, status: AckStatus, applier: Applier) -> CanFrame {
    let data = [seq, (kind & 0x1F) | ((status as u8) << 5), applier as u8];
    // 0x7D1 is a valid standard id and 3 bytes fit a classic frame.
    CanFrame::new(CanId::Standard(FAULT_ACK_ID as u16), &data).expect("3-byte frame")
}

#[derive(Debug, Clone, Copy)]
enum Effect {
    Drop { per_mille: u16 },
    Delay { by: Duration },
    Corrupt { mask: u16, pct: u8 },
    Replay { age: usize, pct: u8 },
    BusOff { node: NodeId },
    Babble { interval: Duration, next: Instant },
}

#[derive(Debug, Clone, Copy)]
struct Active {
    cmd: FaultCmd,
    effect: Effect,
    until: Option<Instant>,
}

/// Counters of the fault insertion unit, in the hub's statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// `TEST_FaultCmd` frames seen.
    pub commands: u64,
    /// Bus faults applied.
    pub applied: u64,
    /// Commands rejected.
    pub rejected: u64,
    /// Frames dropped by `BUS_DROP` or a bus-off node.
    pub dropped: u64,
    /// Frames delayed.
    pub delayed: u64,
    /// Frames corrupted.
    pub corrupted: u64,
    /// Frames replaced by a replay.
    pub replayed: u64,
    /// Frames a babbling node sent.
    pub babbled: u64,
}

/// The bus faults in force and what they hold (delayed frames, history).
pub(crate) struct Faults {
    active: Vec<Active>,
    delayed: VecDeque<(Instant, Pending)>,
    history: HashMap<u32, VecDeque<CanFrame>>,
    senders: HashMap<u32, NodeId>,
    bitrate: u32,
    rng: u64,
    out: Vec<Pending>,
    stats: FaultStats,
}

impl Faults {
    pub(crate) fn new(bitrate: Option<u32>) -> Self {
        Self {
            active: Vec::new(),
            delayed: VecDeque::new(),
            history: HashMap::new(),
            senders: HashMap::new(),
            bitrate: bitrate.unwrap_or(NOMINAL_BITRATE).max(1),
            rng: 0x9E37_79B9_7F4A_7C15,
            out: Vec::new(),
            stats: FaultStats::default(),
        }
    }

    pub(crate) fn stats(&self) -> FaultStats {
        self.stats
    }

    /// Frames the unit puts on the bus itself (acks, released, babbled, replayed
    /// frames): the caller sends them without filtering them again.
    pub(crate) fn take_out(&mut self) -> Vec<Pending> {
        std::mem::take(&mut self.out)
    }

    /// Whether the unit has frames for the bus (cheap check before [`Self::take_out`]).
    pub(crate) fn has_out(&self) -> bool {
        !self.out.is_empty()
    }

    fn chance(&mut self, per_mille: u32) -> bool {
        // xorshift64: deterministic, cheap, good enough to spread a rate.
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        (self.rng % 1000) < u64::from(per_mille)
    }

    fn ack(&mut self, node: NodeId, seq: u8, kind: u8, st: AckStatus, who: Applier) {
        self.out
            .push(Pending::new(node, ack_frame(seq, kind, st, who), None));
    }

    /// The next instant the unit must act (a delayed frame, a babble, an expiry).
    pub(crate) fn next_due(&self) -> Option<Instant> {
        let a = self.active.iter().filter_map(|a| match a.effect {
            Effect::Babble { next, .. } => Some(a.until.map_or(next, |u| u.min(next))),
            _ => a.until,
        });
        a.chain(self.delayed.front().map(|(t, _)| *t)).min()
    }

    /// Acts on what is due by `now`; frames for the bus go to [`Self::take_out`].
    pub(crate) fn due(&mut self, now: Instant) {
        while self.delayed.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, p)) = self.delayed.pop_front() {
                self.out.push(p);
            }
        }
        let mut expired = Vec::new();
        for a in &mut self.active {
            if let Effect::Babble { interval, next } = &mut a.effect {
                // Catch up at most one window's worth, so that a stalled thread
                // does not burst.
                let mut n = 0;
                while *next <= now && n < 256 {
                    let id = CanId::Standard(a.cmd.can_id & 0x7FF);
                    if let Ok(f) = CanFrame::new(id, &[0xFF; 8]) {
                        self.out.push(Pending::new(BABBLER_NODE, f, None));
                        self.stats.babbled += 1;
                    }
                    *next += *interval;
                    n += 1;
                }
                if *next <= now {
                    *next = now + *interval;
                }
            }
            if a.until.is_some_and(|u| u <= now) {
                expired.push(a.cmd);
            }
        }
        if !expired.is_empty() {
            self.active.retain(|a| a.until.is_none_or(|u| u > now));
            for c in expired {
                self.ack(0, c.seq, c.kind, AckStatus::Expired, Applier::Bus);
            }
        }
    }

    /// A frame from a node on its way to the bus: passed on (possibly altered),
    /// held, or dropped. A fault command is applied here (and passed on, so that
    /// the recorder and the plant see it).
    pub(crate) fn filter(&mut self, mut p: Pending, now: Instant) -> Option<Pending> {
        let id = p.frame.id();
        let raw = id.raw();
        if !id.is_extended() && raw == FAULT_CMD_ID {
            if let Some(cmd) = FaultCmd::parse(p.frame.data()) {
                self.command(cmd, now);
            }
            return Some(p);
        }
        if self.active.is_empty() {
            self.learn(p.node, &p.frame);
            return Some(p);
        }
        let mut replace: Option<CanFrame> = None;
        let mut delay: Option<Duration> = None;
        let mut drop = false;
        let mut corrupt: Option<u16> = None;
        for i in 0..self.active.len() {
            let a = self.active[i];
            match a.effect {
                Effect::BusOff { node } if node == p.node => drop = true,
                _ if id.is_extended() || u32::from(a.cmd.can_id) != raw => {}
                Effect::Drop { per_mille } => drop |= self.chance(u32::from(per_mille)),
                Effect::Delay { by } => delay = Some(delay.map_or(by, |d| d.max(by))),
                Effect::Corrupt { mask, pct } if self.chance(u32::from(pct) * 10) => {
                    corrupt = Some(corrupt.unwrap_or(0) ^ mask);
                }
                Effect::Replay { age, pct } if self.chance(u32::from(pct) * 10) => {
                    replace = self
                        .history
                        .get(&raw)
                        .and_then(|h| h.len().checked_sub(age).and_then(|i| h.get(i)))
                        .copied();
                }
                _ => {}
            }
        }
        if drop {
            if let Some(c) = &p.credit {
                c.release_tx();
            }
            self.stats.dropped += 1;
            return None;
        }
        // The history holds what the node really sent, for later replays.
        self.learn(p.node, &p.frame);
        if let Some(old) = replace {
            p.frame = old;
            self.stats.replayed += 1;
        }
        if let Some(mask) = corrupt {
            let mut data = [0u8; 8];
            let n = p.frame.data().len();
            data[..n].copy_from_slice(p.frame.data());
            let [lo, hi] = mask.to_le_bytes();
            let (a, b) = if n >= 4 { (2, 3) } else { (0, 1) };
            if a < n {
                data[a] ^= lo;
            }
            if b < n {
                data[b] ^= hi;
            }
            if let Ok(f) = CanFrame::new(p.frame.id(), &data[..n]) {
                p.frame = f;
                self.stats.corrupted += 1;
            }
        }
        if let Some(by) = delay
            && self.delayed.len() < MAX_DELAYED
        {
            self.stats.delayed += 1;
            self.delayed.push_back((now + by, p));
            return None;
        }
        Some(p)
    }

    fn learn(&mut self, node: NodeId, f: &CanFrame) {
        let raw = f.id().raw();
        if f.id().is_extended() {
            return;
        }
        if node != 0 && node != BABBLER_NODE {
            self.senders.insert(raw, node);
        }
        if self.history.len() < MAX_HISTORY_IDS || self.history.contains_key(&raw) {
            let h = self.history.entry(raw).or_default();
            if h.len() == HISTORY_LEN {
                h.pop_front();
            }
            h.push_back(*f);
        }
    }

    fn command(&mut self, cmd: FaultCmd, now: Instant) {
        self.stats.commands += 1;
        let until = cmd.duration().map(|d| now + d);
        let effect = match FaultKind::from_raw(cmd.kind) {
            FaultKind::Plant => return, // the plant's node applies and acks it
            FaultKind::Clear => {
                let before = self.active.len();
                if cmd.target == 255 {
                    self.active.clear();
                } else {
                    self.active.retain(|a| a.cmd.seq != cmd.target);
                }
                if cmd.target == 255 || self.active.len() != before {
                    self.ack(0, cmd.seq, cmd.kind, AckStatus::Cleared, Applier::Bus);
                }
                return;
            }
            FaultKind::Unknown => {
                self.stats.rejected += 1;
                self.ack(0, cmd.seq, cmd.kind, AckStatus::Rejected, Applier::None);
                return;
            }
            FaultKind::BusDrop => Effect::Drop {
                per_mille: if cmd.param == 0 {
                    1000
                } else {
                    cmd.param.min(1000)
                },
            },
            FaultKind::BusDelay => Effect::Delay {
                by: Duration::from_millis(u64::from(cmd.param)),
            },
            FaultKind::BusCorrupt => Effect::Corrupt {
                mask: if cmd.param == 0 { 1 } else { cmd.param },
                pct: pct(cmd.target),
            },
            FaultKind::BusReplay => Effect::Replay {
                age: if cmd.param == 0 {
                    5
                } else {
                    usize::from(cmd.param).min(HISTORY_LEN)
                },
                pct: pct(cmd.target),
            },
            FaultKind::BusOffNode => match self.senders.get(&u32::from(cmd.can_id)) {
                Some(&node) => Effect::BusOff { node },
                None => {
                    self.stats.rejected += 1;
                    self.ack(0, cmd.seq, cmd.kind, AckStatus::Rejected, Applier::Bus);
                    return;
                }
            },
            FaultKind::Babbling => {
                let share = if cmd.param == 0 {
                    1000
                } else {
                    cmd.param.min(1000)
                };
                // 8-byte standard frame, worst-case stuffing: 135 bits.
                let frame_ns = 135u64 * 1_000_000_000 / u64::from(self.bitrate);
                let interval = Duration::from_nanos(frame_ns * 1000 / u64::from(share));
                Effect::Babble {
                    interval,
                    next: now,
                }
            }
        };
        if self.active.len() >= MAX_ACTIVE {
            self.stats.rejected += 1;
            self.ack(0, cmd.seq, cmd.kind, AckStatus::Rejected, Applier::Bus);
            return;
        }
        // A new command with the same seq replaces the old one.
        self.active.retain(|a| a.cmd.seq != cmd.seq);
        self.active.push(Active { cmd, effect, until });
        self.stats.applied += 1;
        self.ack(0, cmd.seq, cmd.kind, AckStatus::Accepted, Applier::Bus);
    }
}

fn pct(v: u8) -> u8 {
    if v == 0 || v > 100 { 100 } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u16, data: &[u8]) -> CanFrame {
        CanFrame::new(CanId::Standard(id), data).expect("frame")
    }

    fn cmd(seq: u8, kind: u8, can_id: u16, target: u8, param: u16, duration_cs: u16) -> Pending {
        let c = FaultCmd {
            seq,
            kind,
            can_id,
            target,
            param,
            duration_cs,
        };
        Pending::new(9, frame(0x7D0, &c.encode()), None)
    }

    fn acks(f: &mut Faults) -> Vec<(u8, u8, u8, u8)> {
        f.take_out()
            .iter()
            .filter(|p| p.frame.id().raw() == FAULT_ACK_ID)
            .map(|p| {
                let d = p.frame.data();
                (d[0], d[1] & 0x1F, d[1] >> 5, d[2])
            })
            .collect()
    }

    #[test]
    fn layout_round_trips_at_the_signal_edges() {
        for c in [
            FaultCmd {
                seq: 255,
                kind: 16,
                can_id: 0x7FF,
                target: 255,
                param: 65535,
                duration_cs: 65535,
            },
            FaultCmd {
                seq: 0,
                kind: 0,
                can_id: 0x001,
                target: 0,
                param: 0,
                duration_cs: 0,
            },
        ] {
            assert_eq!(FaultCmd::parse(&c.encode()), Some(c));
        }
        assert_eq!(FaultCmd::parse(&[1, 2, 3]), None);
    }

    #[test]
    fn drop_all_of_one_id_then_expire() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        assert!(f.filter(cmd(1, 2, 0x020, 0, 0, 10), t0).is_some());
        assert_eq!(acks(&mut f), vec![(1, 2, 0, 1)]);
        assert!(
            f.filter(Pending::new(3, frame(0x020, &[1]), None), t0)
                .is_none()
        );
        assert!(
            f.filter(Pending::new(3, frame(0x021, &[1]), None), t0)
                .is_some()
        );
        f.due(t0 + Duration::from_millis(100));
        assert_eq!(acks(&mut f), vec![(1, 2, 3, 1)]);
        assert!(
            f.filter(Pending::new(3, frame(0x020, &[1]), None), t0)
                .is_some()
        );
    }

    #[test]
    fn corrupt_flips_the_masked_bits() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        f.filter(cmd(1, 4, 0x030, 0, 0x0180, 0), t0);
        let p = f
            .filter(Pending::new(3, frame(0x030, &[0, 0, 0, 0, 0]), None), t0)
            .expect("passed");
        assert_eq!(p.frame.data(), &[0, 0, 0x80, 0x01, 0]);
    }

    #[test]
    fn delay_holds_frames_in_order() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        f.filter(cmd(1, 3, 0x050, 0, 40, 0), t0);
        f.take_out();
        assert!(
            f.filter(Pending::new(3, frame(0x050, &[1]), None), t0)
                .is_none()
        );
        assert!(
            f.filter(Pending::new(3, frame(0x050, &[2]), None), t0)
                .is_none()
        );
        assert_eq!(f.next_due(), Some(t0 + Duration::from_millis(40)));
        f.due(t0 + Duration::from_millis(39));
        assert!(!f.has_out());
        f.due(t0 + Duration::from_millis(40));
        let out: Vec<u8> = f.take_out().iter().map(|p| p.frame.data()[0]).collect();
        assert_eq!(out, vec![1, 2]);
    }

    #[test]
    fn replay_sends_an_old_frame() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        for i in 0..10u8 {
            f.filter(Pending::new(3, frame(0x010, &[i]), None), t0);
        }
        f.filter(cmd(1, 5, 0x010, 0, 3, 0), t0);
        let p = f
            .filter(Pending::new(3, frame(0x010, &[10]), None), t0)
            .expect("passed");
        assert_eq!(p.frame.data(), &[7]);
    }

    #[test]
    fn bus_off_silences_the_node_and_clear_recovers_it() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        f.filter(Pending::new(4, frame(0x050, &[1]), None), t0);
        f.filter(cmd(1, 6, 0x050, 0, 0, 0), t0);
        assert_eq!(acks(&mut f), vec![(1, 6, 0, 1)]);
        assert!(
            f.filter(Pending::new(4, frame(0x150, &[1]), None), t0)
                .is_none()
        );
        assert!(
            f.filter(Pending::new(5, frame(0x150, &[1]), None), t0)
                .is_some()
        );
        f.filter(cmd(2, 0, 0, 1, 0, 0), t0);
        assert_eq!(acks(&mut f), vec![(2, 0, 4, 1)]);
        assert!(
            f.filter(Pending::new(4, frame(0x150, &[1]), None), t0)
                .is_some()
        );
        // A node never heard cannot be taken off the bus.
        f.filter(cmd(3, 6, 0x123, 0, 0, 0), t0);
        assert_eq!(acks(&mut f), vec![(3, 6, 1, 1)]);
    }

    #[test]
    fn babbling_floods_at_the_asked_share() {
        let mut f = Faults::new(Some(500_000));
        let t0 = Instant::now();
        f.filter(cmd(1, 7, 0x001, 0, 500, 0), t0);
        f.take_out();
        f.due(t0 + Duration::from_millis(10));
        let n = f.take_out().len();
        // 50 % of 500 kbit/s in 135-bit frames: about 1852 frames/s, 18.5 per 10 ms.
        assert!((18..=20).contains(&n), "{n}");
    }

    #[test]
    fn plant_kinds_are_left_alone_and_unknown_kinds_rejected() {
        let mut f = Faults::new(None);
        let t0 = Instant::now();
        f.filter(cmd(1, 13, 0, 3, 0, 0), t0);
        assert!(acks(&mut f).is_empty());
        f.filter(cmd(2, 1, 0, 0, 0, 0), t0);
        f.filter(cmd(3, 31, 0, 0, 0, 0), t0);
        assert_eq!(acks(&mut f), vec![(2, 1, 1, 0), (3, 31, 1, 0)]);
    }
}
