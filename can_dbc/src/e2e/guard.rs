//! A guard around the Profile 11 check against a second sender on the same identifier.
//!
//! E2E Profile 11 cannot tell two senders apart: a forged frame with a valid CRC is
//! accepted whenever its counter happens to be "next" (a frozen counter flooded beside
//! the real sender, or a sender that continues the real one's counter right after each
//! of its frames). [`E2eGuard`] adds what a receiver can still judge, from the frame's
//! arrival time (an input, in microseconds: the bus timestamp in real time, simulation
//! time in lock-step) and the message's cycle time (the DBC's `GenMsgCycleTime`):
//!
//! 1. **Too early.** A frame with a good CRC that arrives less than half its cycle after
//!    the last frame taken into the sequence is refused ([`GuardVerdict::TooEarly`]).
//!    The real sender's frames are released on a fixed period; each may be late by its
//!    release jitter, so two consecutive frames are at least `cycle - 2 j` apart. The
//!    fraction 1/2 admits `j` up to a quarter of the cycle on every frame (2.5 ms on the
//!    10 ms commands, above the 2.2 ms p99.99 wake-up lateness measured here) or a gap
//!    jitter of +-50 %.
//! 2. **Counter ahead of time.** A counter that advanced by `d` (2 <= d <= max delta,
//!    Profile 11's `OkSomeLost`) is refused unless `d - 1` frames can have been lost in
//!    the time since: it must come at least `(d - 1/2)` cycles after the last one
//!    ([`GuardVerdict::CounterAhead`]), or half a cycle after a too-early frame whose
//!    counter it follows (a sender that sent two frames back to back after a stall is
//!    on time again with its next one).
//! 3. **Two sequences.** A repeated counter, a wrong sequence, a counter ahead of time and
//!    a too-early frame are each *evidence* of a second sender. Two pieces of evidence
//!    within [`BREAK_WINDOW_US`] (a counter that jumps away and back, a frame refused
//!    beside an accepted one), or a repeat of the last counter within half a cycle of
//!    it (nothing a single sender does), are a **detection**: the channel is degraded
//!    and, for a command channel (`latch`), latched: its frames are refused
//!    ([`GuardVerdict::Latched`]) and the application keeps its last good command
//!    (the one before the last accepted frame when
//!    [`E2eGuard::suspects_last_accepted`]). A single jump (a sender restarted, frames
//!    lost) is no detection.
//!
//! What it cannot refuse without authentication: a forged frame with the next counter
//! that arrives after half a cycle and before the real frame looks like the real one.
//! The real frame then repeats its counter within half a cycle: the detection follows at
//! once and the application falls back to the command before it.
//! 4. **Recovery.** The latch opens on the first in-sequence, on-time frame that comes
//!    at least [`QUIET_US`] after the last evidence: a quiet time with only the real
//!    sender.
//!
//! A frame refused for its timing or its counter leaves the sequence as it was, so a
//! second sender cannot take the real sender's counter slots; a wrong sequence
//! resynchronises it as Profile 11 does (a restarted sender is followed again).
//!
//! ```
//! use can_dbc::e2e::{E2eSender, guard::{E2eGuard, GuardVerdict}};
//! let mut tx = E2eSender::new(0xA10);
//! let mut rx = E2eGuard::new(0xA10, 3, 10_000, true);
//! let mut frame = [0u8; 6];
//! tx.protect(&mut frame)?;
//! assert!(rx.check(&frame, 0).is_usable());
//! let mut forged = [0u8; 6];
//! tx.protect(&mut forged)?; // "next" counter, good CRC, 1 ms after the real frame
//! assert_eq!(rx.check(&forged, 1_000), GuardVerdict::TooEarly);
//! # Ok::<(), can_dbc::e2e::E2eProtectError>(())
//! ```

use super::{COUNTER_MODULO, E2eStatus, crc, nibble};

/// Two pieces of evidence at most this far apart are a detection, us.
pub const BREAK_WINDOW_US: u64 = 500_000;

/// A latched channel opens on a good frame at least this long after the last evidence, us.
pub const QUIET_US: u64 = 500_000;

/// The guard's verdict on one received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuardVerdict {
    /// Good CRC, in sequence and on time: the payload may be used (`Ok` or `OkSomeLost`).
    Accepted(E2eStatus),
    /// Refused by Profile 11 itself: `WrongCrc`, `Repeated` or `WrongSequence`.
    Refused(E2eStatus),
    /// Good CRC, but earlier than half the cycle after the last frame of the sequence.
    TooEarly,
    /// Good CRC, counter advanced by `d >= 2` sooner than `d - 1` lost frames allow.
    CounterAhead,
    /// In sequence and on time, but the channel is latched after a detection.
    Latched,
}

impl GuardVerdict {
    /// True when the application may use the payload.
    pub fn is_usable(self) -> bool {
        matches!(self, GuardVerdict::Accepted(_))
    }

    /// A short upper-case name (the same as the python mirror's, `hil_tests/e2e.py`).
    pub fn name(self) -> &'static str {
        match self {
            GuardVerdict::Accepted(E2eStatus::OkSomeLost) => "OK_SOME_LOST",
            GuardVerdict::Accepted(_) => "OK",
            GuardVerdict::Refused(E2eStatus::Repeated) => "REPEATED",
            GuardVerdict::Refused(E2eStatus::WrongSequence) => "WRONG_SEQUENCE",
            GuardVerdict::Refused(_) => "WRONG_CRC",
            GuardVerdict::TooEarly => "TOO_EARLY",
            GuardVerdict::CounterAhead => "COUNTER_AHEAD",
            GuardVerdict::Latched => "LATCHED",
        }
    }
}

/// The receiving side of one protected message: Profile 11, its cycle time and the
/// masquerade detection. Fixed size, no allocation; time is an input.
#[derive(Debug, Clone)]
pub struct E2eGuard {
    data_id: u16,
    max_delta_counter: u8,
    cycle_us: u64,
    latch: bool,
    /// Counter and arrival time of the last frame taken into the sequence.
    last: Option<(u8, u64)>,
    /// The latest too-early frame since, whose counter was ahead of the sequence by at
    /// most the maximum delta (a sender catching up after a stall).
    early: Option<(u8, u64)>,
    last_evidence_us: Option<u64>,
    latched: bool,
    degraded: bool,
    detections: u32,
    suspect_last: bool,
    /// A repeated counter less than half a cycle after the last frame is a detection
    /// by itself (tests switch it off to show what it adds).
    #[cfg(test)]
    immediate_early_repeat: bool,
}

impl E2eGuard {
    /// A guard for the message with this data ID and cycle time (us, > 0); `latch`: a
    /// command channel, whose frames are refused from a detection until the quiet time.
    /// `max_delta_counter` as [`super::E2eReceiver::new`].
    pub fn new(data_id: u16, max_delta_counter: u8, cycle_us: u64, latch: bool) -> Self {
        Self {
            data_id: data_id & 0x0FFF,
            max_delta_counter: max_delta_counter.clamp(1, COUNTER_MODULO - 1),
            cycle_us: cycle_us.max(1),
            latch,
            last: None,
            early: None,
            last_evidence_us: None,
            latched: false,
            degraded: false,
            detections: 0,
            suspect_last: false,
            #[cfg(test)]
            immediate_early_repeat: true,
        }
    }

    /// True from a detection until the quiet time has passed with only good frames.
    pub fn degraded(&self) -> bool {
        self.degraded
    }

    /// Detections so far (each entry into the degraded state counts once).
    pub fn detections(&self) -> u32 {
        self.detections
    }

    /// True when the last detection was a repeat of the last accepted frame's counter
    /// within half a cycle of it, with no evidence before: then that accepted frame may
    /// be the forged one (a perfect masquerade, followed by the real frame), and the
    /// application falls back to what it held before it. After two pieces of evidence
    /// the last accepted frame passed every rule and is kept.
    pub fn suspects_last_accepted(&self) -> bool {
        self.suspect_last
    }

    /// The earliest arrival after the last frame of the sequence at which a frame whose
    /// counter advanced by `d` is on time, us: `(d - 1/2)` cycles (1/2 cycle for `d = 1`).
    pub fn min_gap_us(&self, d: u8) -> u64 {
        (2 * u64::from(d.max(1)) - 1) * self.cycle_us / 2
    }

    fn evidence(&mut self, now_us: u64, conclusive: bool) {
        let second = self
            .last_evidence_us
            .is_some_and(|t| now_us.saturating_sub(t) <= BREAK_WINDOW_US);
        if (second || conclusive) && !self.degraded {
            self.suspect_last = conclusive && !second;
            self.degraded = true;
            self.latched = self.latch;
            self.detections = self.detections.saturating_add(1);
        }
        self.last_evidence_us = Some(now_us);
    }

    /// Judges one frame arriving at `now_us`.
    pub fn check(&mut self, payload: &[u8], now_us: u64) -> GuardVerdict {
        let (Some(&rx_crc), Some(&b1)) = (payload.first(), payload.get(1)) else {
            return GuardVerdict::Refused(E2eStatus::WrongCrc);
        };
        let counter = b1 & 0x0F;
        if rx_crc != crc(self.data_id, payload)
            || (b1 >> 4) != nibble(self.data_id)
            || counter >= COUNTER_MODULO
        {
            return GuardVerdict::Refused(E2eStatus::WrongCrc);
        }
        let status = match self.last {
            None => E2eStatus::Ok,
            Some((last, t)) => {
                let d = (counter + COUNTER_MODULO - last) % COUNTER_MODULO;
                let gap = now_us.saturating_sub(t);
                let early = gap < self.min_gap_us(1);
                if d == 0 {
                    #[cfg(test)]
                    let early = early && self.immediate_early_repeat;
                    self.evidence(now_us, early);
                    return GuardVerdict::Refused(E2eStatus::Repeated);
                }
                if early {
                    if d <= self.max_delta_counter {
                        self.early = Some((counter, now_us));
                    }
                    self.evidence(now_us, false);
                    return GuardVerdict::TooEarly;
                }
                if d > self.max_delta_counter {
                    // Profile 11 resynchronises on a wrong sequence.
                    self.last = Some((counter, now_us));
                    self.early = None;
                    self.evidence(now_us, false);
                    return GuardVerdict::Refused(E2eStatus::WrongSequence);
                }
                // A sender that caught up after a stall sent the frame before this one
                // too early: this one is on time after it.
                let catching_up = self.early.is_some_and(|(c, te)| {
                    (c + 1) % COUNTER_MODULO == counter
                        && now_us.saturating_sub(te) >= self.min_gap_us(1)
                });
                if gap < self.min_gap_us(d) && !catching_up {
                    self.evidence(now_us, false);
                    return GuardVerdict::CounterAhead;
                }
                if d == 1 {
                    E2eStatus::Ok
                } else {
                    E2eStatus::OkSomeLost
                }
            }
        };
        self.last = Some((counter, now_us));
        self.early = None;
        if self.degraded {
            let quiet = self
                .last_evidence_us
                .is_none_or(|t| now_us.saturating_sub(t) >= QUIET_US);
            if !quiet {
                return if self.latched {
                    GuardVerdict::Latched
                } else {
                    GuardVerdict::Accepted(status)
                };
            }
            self.degraded = false;
            self.latched = false;
        }
        GuardVerdict::Accepted(status)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::super::{E2eReceiver, protect_with_counter};
    use super::*;
    use proptest::prelude::*;
    use std::{vec, vec::Vec};

    const ID: u16 = 0xA11;
    const CYCLE: u64 = 10_000;

    fn frame(counter: u8, value: u8) -> [u8; 6] {
        let mut f = [0, 0, value, value, value, value];
        protect_with_counter(ID, counter, &mut f).unwrap();
        f
    }

    /// The real sender: counter `n % 15` at `t0 + n * CYCLE`, value 100.
    fn real(n: u64) -> ([u8; 6], u64) {
        (frame((n % 15) as u8, 100), n * CYCLE)
    }

    fn guard() -> E2eGuard {
        E2eGuard::new(ID, 3, CYCLE, true)
    }

    #[test]
    fn too_early_refuses_the_sender_that_continues_the_counter() {
        // The real frame n, then a forged n+1 (value 0) 1 ms after it, every cycle.
        let (mut p11, mut g) = (E2eReceiver::new(ID, 3), guard());
        let mut p11_forged_ok = 0;
        for n in 0..20 {
            let (f, t) = real(n);
            let forged = frame(((n + 1) % 15) as u8, 0);
            // Profile 11 alone: the forged frame is "next" and accepted, then the real
            // one is a repeat.
            p11.check(Some(&f));
            p11_forged_ok += usize::from(p11.check(Some(&forged)).is_usable());
            let v = g.check(&f, t);
            assert!(v.is_usable() || n >= 1, "{n}: {v:?}");
            assert_eq!(g.check(&forged, t + 1_000), GuardVerdict::TooEarly, "{n}");
        }
        assert!(
            p11_forged_ok >= 10,
            "without the rule it is accepted: {p11_forged_ok}"
        );
        // Two too-early frames: a detection; the last accepted (real) frame is kept.
        assert!(g.degraded() && g.detections() == 1 && !g.suspects_last_accepted());
    }

    #[test]
    fn counter_ahead_of_time_is_refused() {
        let (mut p11, mut g) = (E2eReceiver::new(ID, 3), guard());
        let (f, t) = real(0);
        assert!(p11.check(Some(&f)).is_usable() && g.check(&f, t).is_usable());
        // Counter +2 only 6 ms later: Profile 11 takes it as one frame lost.
        let forged = frame(2, 0);
        assert_eq!(p11.check(Some(&forged)), E2eStatus::OkSomeLost);
        assert_eq!(g.check(&forged, 6_000), GuardVerdict::CounterAhead);
        // The real sender after a real loss: counter +2 two cycles later is fine.
        let (f, t) = real(2);
        assert_eq!(
            g.check(&f, t),
            GuardVerdict::Accepted(E2eStatus::OkSomeLost)
        );
        // +3 needs 2.5 cycles.
        let mut g = guard();
        assert!(g.check(&frame(2, 100), t).is_usable());
        assert_eq!(
            g.check(&frame(5, 100), t + 24_000),
            GuardVerdict::CounterAhead
        );
        let mut g = guard();
        assert!(g.check(&frame(2, 100), t).is_usable());
        assert_eq!(
            g.check(&frame(5, 100), t + 25_000),
            GuardVerdict::Accepted(E2eStatus::OkSomeLost)
        );
    }

    #[test]
    fn two_sequences_latch_the_channel_and_quiet_time_opens_it() {
        // A frozen counter (7) at 100 Hz, 5 ms after each real frame: Profile 11 accepts
        // it whenever the real counter was 6 (and then refuses the real 7 as a repeat).
        let (mut p11, mut g) = (E2eReceiver::new(ID, 3), guard());
        let forged = frame(7, 0);
        let (mut p11_forged_ok, mut guard_forged_ok, mut latched) = (0, 0, 0);
        for n in 0..60 {
            let (f, t) = real(n);
            p11.check(Some(&f));
            g.check(&f, t);
            p11_forged_ok += usize::from(p11.check(Some(&forged)).is_usable());
            let v = g.check(&forged, t + 5_000);
            guard_forged_ok += usize::from(v.is_usable());
            latched += usize::from(v == GuardVerdict::Latched);
        }
        assert!(p11_forged_ok >= 3, "Profile 11 alone: {p11_forged_ok}");
        assert_eq!(guard_forged_ok, 0);
        // The forged 7 after a real 6 is on time and next: only the latch refuses it.
        assert!(latched >= 3, "{latched}");
        assert!(g.degraded());
        // Only the real sender from now: latched (its frames too) for the quiet time,
        // then accepted again.
        let mut first_ok = None;
        for n in 60..200 {
            let (f, t) = real(n);
            let v = g.check(&f, t);
            if v.is_usable() && first_ok.is_none() {
                first_ok = Some(t);
            }
            assert!(first_ok.is_none() || v.is_usable(), "{n}: {v:?}");
        }
        let reopened = first_ok.unwrap() - 59 * CYCLE - 5_000;
        assert!(
            (QUIET_US..QUIET_US + CYCLE).contains(&reopened),
            "{reopened}"
        );
        assert!(!g.degraded() && g.detections() == 1);
    }

    #[test]
    fn a_single_jump_is_no_detection() {
        let mut g = guard();
        for n in 0..10 {
            let (f, t) = real(n);
            assert!(g.check(&f, t).is_usable());
        }
        // The sender restarts with counter 0 after a pause: one wrong sequence, resync.
        let t = 2_000_000;
        assert_eq!(
            g.check(&frame(0, 100), t),
            GuardVerdict::Refused(E2eStatus::WrongSequence)
        );
        for n in 1..10u64 {
            assert!(g.check(&frame(n as u8, 100), t + n * CYCLE).is_usable());
        }
        assert!(!g.degraded() && g.detections() == 0);
        // Wrong CRCs are noise, not evidence.
        let mut bad = frame(10, 100);
        bad[0] ^= 1;
        for i in 0..50 {
            assert_eq!(
                g.check(&bad, t + 9 * CYCLE + i),
                GuardVerdict::Refused(E2eStatus::WrongCrc)
            );
        }
        assert!(!g.degraded());
    }

    #[test]
    fn a_sender_catching_up_after_a_stall_is_no_detection() {
        // Frames 0..5 on time, then a 12 ms stall: 6 and 7 back to back at 72 and 72.3 ms,
        // 8 on time at 80 ms.
        let mut g = guard();
        for n in 0..6 {
            let (f, t) = real(n);
            assert!(g.check(&f, t).is_usable());
        }
        assert!(g.check(&frame(6, 100), 72_000).is_usable());
        assert_eq!(g.check(&frame(7, 100), 72_300), GuardVerdict::TooEarly);
        assert_eq!(
            g.check(&frame(8, 100), 80_000),
            GuardVerdict::Accepted(E2eStatus::OkSomeLost)
        );
        for n in 9..60 {
            let (f, t) = real(n);
            assert!(g.check(&f, t).is_usable(), "{n}");
        }
        assert!(!g.degraded() && g.detections() == 0);
        // Without the too-early frame's counter, the same 8 is ahead of time.
        let mut g = guard();
        assert!(g.check(&frame(6, 100), 72_000).is_usable());
        assert_eq!(g.check(&frame(8, 100), 80_000), GuardVerdict::CounterAhead);
    }

    #[test]
    fn a_guard_without_latch_refuses_frame_by_frame_only() {
        let mut g = E2eGuard::new(ID, 3, CYCLE, false);
        let forged = frame(7, 0);
        let mut real_ok = 0;
        for n in 0..30 {
            let (f, t) = real(n);
            real_ok += usize::from(g.check(&f, t).is_usable());
            assert!(!g.check(&forged, t + 1_000).is_usable());
        }
        assert!(g.degraded());
        assert!(real_ok >= 25, "{real_ok}");
    }

    #[test]
    fn a_perfect_masquerade_passes_once_then_latches() {
        // The residual without authentication: a frame with the next counter that
        // arrives after half a cycle and before the real frame looks like the real one.
        // The real frame then repeats its counter less than half a cycle later: a
        // detection at once, and the application falls back to the command before.
        // 40 real frames, a forged one 6 ms after every tenth: how many are accepted.
        let forged_accepted = |g: &mut E2eGuard| {
            let mut ok = 0;
            for n in 0..40 {
                let (f, t) = real(n);
                g.check(&f, t);
                if n % 10 == 5 {
                    let forged = frame(((n + 1) % 15) as u8, 0);
                    ok += usize::from(g.check(&forged, t + 6_000).is_usable());
                }
            }
            ok
        };
        let mut g = guard();
        assert_eq!(forged_accepted(&mut g), 1);
        assert!(g.degraded() && g.detections() == 1 && g.suspects_last_accepted());
        // A receiver without the immediate rule for a repeat within half a cycle needs
        // a second piece of evidence, and lets a second such frame through.
        let mut g = guard();
        g.immediate_early_repeat = false;
        assert_eq!(forged_accepted(&mut g), 2);
    }

    fn jittered(n: u64, jitter_permille: i64) -> u64 {
        // Arrival of frame n: its nominal instant plus a jitter of the cycle.
        let t = (1_000 + n) as i64 * CYCLE as i64 + jitter_permille * CYCLE as i64 / 1000;
        t as u64
    }

    proptest! {
        /// The real sender alone, each frame late or early by up to a quarter of its cycle
        /// (+-25 % on every instant, so two frames 0.5 to 1.5 cycles apart), with frames
        /// lost (up to 2 in a row, Profile 11's OkSomeLost), is never refused.
        #[test]
        fn real_sender_with_instant_jitter_is_never_refused(
            start in 0u8..15,
            cycle_ms in prop::sample::select(vec![10u64, 20, 50, 100]),
            jit in prop::collection::vec(-250i64..=250, 200),
            lost in prop::collection::vec(0u8..10, 200),
        ) {
            let cycle = cycle_ms * 1000;
            let mut g = E2eGuard::new(ID, 3, cycle, true);
            let mut run_lost = 0;
            for n in 0..200u64 {
                // at most 2 frames lost in a row
                if lost[n as usize] == 0 && run_lost < 2 && n > 0 {
                    run_lost += 1;
                    continue;
                }
                run_lost = 0;
                let c = ((u64::from(start) + n) % 15) as u8;
                let t = ((1_000 + n) as i64 * cycle as i64 + jit[n as usize] * cycle as i64 / 1000) as u64;
                let v = g.check(&frame(c, 100), t);
                prop_assert!(v.is_usable(), "frame {n} at {t}: {v:?}");
            }
            prop_assert!(!g.degraded());
        }

        /// The real sender alone, each gap 0.7 to 1.3 of its cycle (+-30 % on every gap).
        #[test]
        fn real_sender_with_gap_jitter_is_never_refused(
            start in 0u8..15,
            gaps in prop::collection::vec(-300i64..=300, 300),
        ) {
            let mut g = guard();
            let mut t = 1_000_000u64;
            for (n, j) in gaps.iter().enumerate() {
                t = (t as i64 + CYCLE as i64 + j * CYCLE as i64 / 1000) as u64;
                let c = ((usize::from(start) + n) % 15) as u8;
                let v = g.check(&frame(c, 100), t);
                prop_assert!(v.is_usable(), "frame {n}: {v:?}");
            }
        }

        /// Floods beside the real sender (jitter +-25 %) from 10 Hz to one frame every
        /// 100 us: a frozen counter (the one last seen on the bus when the flood starts),
        /// the real frames replayed (any age but the one whose counter is the next: see
        /// `a_perfect_masquerade_passes_once_then_latches`), or the next counter sent
        /// right after each real frame (within 4 ms). No forged frame is ever usable.
        #[test]
        fn no_forged_frame_is_accepted(
            kind in 0u8..3,
            period_us in prop::sample::select(vec![100u64, 300, 1_000, 3_000, 10_000, 33_000, 100_000]),
            phase_us in 0u64..10_000,
            delay_us in 100u64..4_000,
            replay_back in (1u64..40).prop_filter("the next counter", |k| k % 15 != 14),
            jit in prop::collection::vec(-250i64..=250, 160),
        ) {
            let mut g = guard();
            let real_at = |n: u64| jittered(n, jit[n as usize]);
            // Events: (time, frame, forged?) in time order.
            let mut ev: Vec<(u64, [u8; 6], bool)> = Vec::new();
            for n in 0..160u64 {
                ev.push((real_at(n), frame((n % 15) as u8, 100), false));
            }
            let t_start = real_at(50) + phase_us;
            let t_end = real_at(140);
            match kind {
                0 => {
                    // frozen at the counter of the last real frame before the flood
                    let seen = (0..160u64).filter(|&n| real_at(n) < t_start).max().unwrap();
                    let mut t = t_start;
                    while t < t_end {
                        ev.push((t, frame((seen % 15) as u8, 0), true));
                        t += period_us;
                    }
                }
                1 => {
                    // replays of the real frame `replay_back` frames old
                    let mut t = t_start;
                    while t < t_end {
                        let seen = (0..160u64).filter(|&n| real_at(n) < t).max().unwrap();
                        let old = seen - replay_back;
                        // the old frame's bytes are the real ones (value 100)
                        ev.push((t, frame((old % 15) as u8, 100), true));
                        t += period_us;
                    }
                }
                _ => {
                    for n in 50..140u64 {
                        ev.push((real_at(n) + delay_us, frame(((n + 1) % 15) as u8, 0), true));
                    }
                }
            }
            ev.sort_by_key(|e| (e.0, e.2));
            let mut accepted_in_cycle = std::collections::HashMap::new();
            for (t, f, forged) in &ev {
                let v = g.check(f, *t);
                if v.is_usable() {
                    prop_assert!(!(*forged && f[2] == 0), "forged frame accepted at {t}: {v:?}");
                    if *forged {
                        // a replay carries real data: it must not add a second
                        // accepted frame to a cycle
                        *accepted_in_cycle.entry(*t).or_insert(0) += 1;
                    }
                }
            }
            if kind == 1 {
                prop_assert!(accepted_in_cycle.is_empty(), "replays accepted: {accepted_in_cycle:?}");
            }
        }
    }
}

#[cfg(test)]
mod size {
    extern crate std;
    /// The state one receiver keeps (printed for `can_dbc/README.md`:
    /// `cargo test -p can_dbc --lib guard_size -- --nocapture`).
    #[test]
    fn guard_size() {
        let n = core::mem::size_of::<super::E2eGuard>();
        std::println!("size_of::<E2eGuard>() = {n} bytes");
        assert!(n <= 96, "{n}");
    }
}
