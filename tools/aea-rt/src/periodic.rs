//! Periodic frames on absolute deadlines, and the late-frame policy.
//!
//! Frame `j` has the deadline `epoch + j * period` on `CLOCK_MONOTONIC`; the loop
//! sleeps to it with `clock_nanosleep(TIMER_ABSTIME)`, so a late frame never shifts
//! the ones after it (no drift). Per frame it records the wake-up lateness (wake-up
//! time minus deadline, only for frames that slept), the compute time (from the
//! frame's start to [`Periodic::end`]), and whether the frame overran: a frame overruns
//! when it ends after its deadline plus one period, i.e. when it ate into the next
//! frame. The cause is told apart:
//!
//! - **compute** (a compute overrun, counted whether or not the frame missed its
//!   deadline): the frame's own CPU time exceeded the compute budget, a stated figure
//!   (by default [`PeriodicConfig::DEFAULT_COMPUTE_BUDGET_PERCENT`] = 20 % of the
//!   period, 200 us at 1 ms), not the period. Compute is judged by the CPU time the
//!   thread used in the frame (`CLOCK_THREAD_CPUTIME_ID`), so time the OS took the CPU
//!   away mid-frame is not blamed on our code; the wall-clock compute time is recorded
//!   too. A guest without steal-time accounting still counts the hypervisor's holds as
//!   the thread's CPU time: with a [`crate::witness::StallWitness`] on the loop's CPU,
//!   the part of the frame the witness saw the whole CPU held is taken off first (the
//!   *corrected* figure). Both are counted against the budget:
//!   [`crate::OverrunCounts::frames_over_budget_raw`] and
//!   [`crate::OverrunCounts::frames_over_budget_corrected`] (= [`crate::OverrunCounts::overruns_compute`]);
//! - **late wake-up** (the OS's doing): a frame that fitted its budget but ended after
//!   its deadline plus one period because it started late (the OS or the hypervisor
//!   woke it late), or was stretched by preemption / a stolen vCPU
//!   ([`crate::OverrunCounts::overruns_preempted`]; [`crate::OverrunCounts::overruns_stalled`] when its raw
//!   CPU time was over budget only by what the witness saw held), or is a catch-up
//!   frame in the backlog of such a frame. A catch-up frame in the backlog of a compute
//!   overrun that missed its deadline is counted apart
//!   ([`crate::OverrunCounts::overruns_compute_backlog`]).
//!
//! **Late-frame policy: catch up within a bound, beyond it skip and count.** When a
//! frame's deadline has already passed at [`Periodic::wait`], the frame runs at once
//! without sleeping (a catch-up frame) as long as the loop is fewer than
//! [`PeriodicConfig::max_catchup_frames`] periods behind: a plant whose simulated time
//! must stay locked to the wall clock gets every frame, late by at most the bound. If
//! it is further behind, the deadlines in between are given up
//! ([`crate::OverrunCounts::frames_skipped`]) and the loop resumes on the next deadline of the
//! original grid: the work is not dropped (the caller still runs its next frame), but
//! from then on its frames run that many periods later than their grid position.
//!
//! ```no_run
//! let mut frames = aea_rt::Periodic::new(aea_rt::PeriodicConfig::every_ns(1_000_000))?;
//! let f = frames.wait();
//! assert!(f.start_ns >= f.deadline_ns);
//! frames.end(&f);
//! # Ok::<(), aea_rt::PeriodicCreateError>(())
//! ```

use std::sync::Arc;

use crate::accounting::{FrameStats, OverrunCause};
use crate::os::{monotonic_ns, sleep_until_ns};
use crate::witness::StallWitness;

/// Parameters of a periodic loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeriodicConfig {
    /// Frame period, ns.
    pub period_ns: u64,
    /// CPU time a frame may take, ns; a frame whose corrected CPU time is above it is a
    /// compute overrun.
    pub compute_budget_ns: u64,
    /// Catch-up bound: at most this many periods behind, late frames run back to back;
    /// further behind, the deadlines in between are skipped and counted.
    pub max_catchup_frames: u64,
}

impl PeriodicConfig {
    /// Default catch-up bound, periods (10 ms at 1 ms frames).
    pub const DEFAULT_MAX_CATCHUP_FRAMES: u64 = 10;

    /// Default compute budget, percent of the period (200 us of a 1 ms frame).
    pub const DEFAULT_COMPUTE_BUDGET_PERCENT: u64 = 20;

    /// A loop of `period_ns` whose compute budget is
    /// [`Self::DEFAULT_COMPUTE_BUDGET_PERCENT`] of the period.
    pub const fn every_ns(period_ns: u64) -> Self {
        Self {
            period_ns,
            compute_budget_ns: period_ns * Self::DEFAULT_COMPUTE_BUDGET_PERCENT / 100,
            max_catchup_frames: Self::DEFAULT_MAX_CATCHUP_FRAMES,
        }
    }
}

/// Why a periodic loop could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeriodicCreateError {
    /// The period is zero.
    ZeroPeriod,
    /// The compute budget is zero.
    ZeroBudget,
    /// The compute budget is above the period (a frame cannot use more than its period).
    BudgetAbovePeriod,
}

impl std::fmt::Display for PeriodicCreateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ZeroPeriod => f.write_str("period must be above 0 ns"),
            Self::ZeroBudget => f.write_str("compute budget must be above 0 ns"),
            Self::BudgetAbovePeriod => f.write_str("compute budget must not exceed the period"),
        }
    }
}

impl std::error::Error for PeriodicCreateError {}

/// One frame of the loop, from [`Periodic::wait`] to [`Periodic::end`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Index on the deadline grid (0 = the first deadline).
    pub index: u64,
    /// The frame's deadline, `CLOCK_MONOTONIC` ns.
    pub deadline_ns: u64,
    /// When the frame started (woke, or began catching up), `CLOCK_MONOTONIC` ns.
    pub start_ns: u64,
    /// The thread's CPU time at the start, ns.
    pub start_cpu_ns: u64,
    /// The frame slept to its deadline (false: a catch-up frame).
    pub slept: bool,
    /// Deadlines skipped just before this frame (late-frame policy).
    pub skipped: u64,
}

impl Frame {
    /// How late the frame started, ns.
    pub fn lateness_ns(&self) -> u64 {
        self.start_ns.saturating_sub(self.deadline_ns)
    }
}

/// A periodic loop on absolute deadlines with its accounting.
#[derive(Debug, Clone)]
pub struct Periodic {
    cfg: PeriodicConfig,
    epoch_ns: u64,
    next: u64,
    backlog: Option<OverrunCause>,
    stats: FrameStats,
    witness: Option<Arc<StallWitness>>,
}

impl Periodic {
    /// A loop whose first deadline is one period from now.
    pub fn new(cfg: PeriodicConfig) -> Result<Self, PeriodicCreateError> {
        Self::starting_at(cfg, monotonic_ns() + cfg.period_ns)
    }

    /// A loop whose first deadline is `epoch_ns` (`CLOCK_MONOTONIC`).
    pub fn starting_at(cfg: PeriodicConfig, epoch_ns: u64) -> Result<Self, PeriodicCreateError> {
        if cfg.period_ns == 0 {
            return Err(PeriodicCreateError::ZeroPeriod);
        }
        if cfg.compute_budget_ns == 0 {
            return Err(PeriodicCreateError::ZeroBudget);
        }
        if cfg.compute_budget_ns > cfg.period_ns {
            return Err(PeriodicCreateError::BudgetAbovePeriod);
        }
        Ok(Self {
            cfg,
            epoch_ns,
            next: 0,
            backlog: None,
            stats: FrameStats::new(),
            witness: None,
        })
    }

    /// Judges compute net of the stalls `w` sees on the loop's CPU.
    pub fn with_witness(mut self, w: Arc<StallWitness>) -> Self {
        self.witness = Some(w);
        self
    }

    /// The stall witness, if any.
    pub fn witness(&self) -> Option<&StallWitness> {
        self.witness.as_deref()
    }

    /// The loop's parameters.
    pub fn config(&self) -> &PeriodicConfig {
        &self.cfg
    }

    /// The first deadline, `CLOCK_MONOTONIC` ns.
    pub fn epoch_ns(&self) -> u64 {
        self.epoch_ns
    }

    /// The figures so far.
    pub fn stats(&self) -> &FrameStats {
        &self.stats
    }

    /// Waits for the next frame's deadline (or, behind schedule, applies the late-frame
    /// policy) and starts the frame. Allocation-free.
    pub fn wait(&mut self) -> Frame {
        let p = self.cfg.period_ns;
        let mut deadline = self.epoch_ns + self.next * p;
        let now = monotonic_ns();
        let mut skipped = 0;
        let (start, slept) = if now < deadline {
            sleep_until_ns(deadline);
            let woke = monotonic_ns();
            let late = woke.saturating_sub(deadline);
            self.stats.wakeup_lateness.record_ns(late);
            if late > p {
                self.stats.counts.wakeups_over_period += 1;
            }
            (woke, true)
        } else {
            let behind = (now - deadline) / p;
            if behind >= self.cfg.max_catchup_frames {
                skipped = behind;
                self.next += behind;
                self.stats.counts.frames_skipped += behind;
                deadline = self.epoch_ns + self.next * p;
            }
            self.stats.counts.frames_caught_up += 1;
            (now, false)
        };
        let f = Frame {
            index: self.next,
            deadline_ns: deadline,
            start_ns: start,
            start_cpu_ns: crate::os::thread_cpu_ns(),
            slept,
            skipped,
        };
        self.next += 1;
        f
    }

    /// Ends frame `f`: records its compute time and classifies it. Returns
    /// [`OverrunCause::Compute`] for a compute overrun (corrected CPU time above the
    /// budget, whether or not the deadline was missed), the OS's or the backlog's cause
    /// for a deadline overrun of a frame that fitted the budget, `None` otherwise.
    /// Allocation-free.
    pub fn end(&mut self, f: &Frame) -> Option<OverrunCause> {
        let cpu = crate::os::thread_cpu_ns();
        let end = monotonic_ns();
        let stalled = self
            .witness
            .as_ref()
            .map_or(0, |w| w.stalled_ns(f.start_ns, end));
        self.end_stalled_at(f, end, cpu, stalled)
    }

    /// [`Self::end`] with the end time and the thread's CPU time given (for tests and
    /// replays), no stall seen.
    pub fn end_at(&mut self, f: &Frame, end_ns: u64, end_cpu_ns: u64) -> Option<OverrunCause> {
        self.end_stalled_at(f, end_ns, end_cpu_ns, 0)
    }

    /// [`Self::end_at`] with `stalled_ns` of the frame's span seen held by the witness.
    pub fn end_stalled_at(
        &mut self,
        f: &Frame,
        end_ns: u64,
        end_cpu_ns: u64,
        stalled_ns: u64,
    ) -> Option<OverrunCause> {
        let wall = end_ns.saturating_sub(f.start_ns);
        let cpu = end_cpu_ns.saturating_sub(f.start_cpu_ns).min(wall.max(1));
        let corrected = cpu.saturating_sub(stalled_ns);
        let st = &mut self.stats;
        st.compute_wall.record_ns(wall);
        st.compute_cpu.record_ns(cpu);
        st.compute_corrected.record_ns(corrected);
        st.frames += 1;
        let budget = self.cfg.compute_budget_ns;
        if cpu > budget {
            st.counts.frames_over_budget_raw += 1;
        }
        let over_budget = corrected > budget;
        if over_budget {
            st.counts.frames_over_budget_corrected += 1;
            st.counts.overruns_compute += 1;
        }
        let missed = end_ns > f.deadline_ns + self.cfg.period_ns;
        if missed {
            st.counts.deadline_overruns += 1;
        }
        let cause = if over_budget {
            OverrunCause::Compute
        } else if !missed {
            self.backlog = None;
            return None;
        } else if cpu > budget {
            // Over budget only with the witnessed stall counted: the machine's.
            st.counts.overruns_stalled += 1;
            OverrunCause::LateWakeup
        } else if !f.slept {
            match self.backlog {
                Some(OverrunCause::Compute | OverrunCause::ComputeBacklog) => {
                    OverrunCause::ComputeBacklog
                }
                _ => OverrunCause::LateWakeup,
            }
        } else {
            if wall > budget && f.lateness_ns() <= self.cfg.period_ns {
                st.counts.overruns_preempted += 1;
            }
            OverrunCause::LateWakeup
        };
        match cause {
            OverrunCause::Compute => {}
            OverrunCause::LateWakeup => st.counts.overruns_late_wakeup += 1,
            OverrunCause::ComputeBacklog => st.counts.overruns_compute_backlog += 1,
        }
        st.log_overrun(crate::accounting::OverrunRecord {
            index: f.index,
            lateness_ns: f.lateness_ns(),
            compute_wall_ns: wall,
            cpu_ns: cpu,
            stalled_ns,
            slept: f.slept,
            deadline_missed: missed,
            cause,
        });
        // A backlog inherits the cause of the deadline overrun that started it.
        self.backlog = missed.then_some(cause);
        Some(cause)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn frame(index: u64, deadline: u64, start: u64, slept: bool) -> Frame {
        Frame {
            index,
            deadline_ns: deadline,
            start_ns: start,
            start_cpu_ns: 0,
            slept,
            skipped: 0,
        }
    }

    #[test]
    fn rejects_a_zero_period() {
        assert_eq!(
            Periodic::new(PeriodicConfig::every_ns(0)).unwrap_err(),
            PeriodicCreateError::ZeroPeriod
        );
    }

    #[test]
    fn the_default_budget_is_a_fifth_of_the_frame_and_checked() {
        assert_eq!(PeriodicConfig::every_ns(MS).compute_budget_ns, 200_000);
        let cfg = PeriodicConfig {
            compute_budget_ns: 2 * MS,
            ..PeriodicConfig::every_ns(MS)
        };
        assert_eq!(
            Periodic::new(cfg).unwrap_err(),
            PeriodicCreateError::BudgetAbovePeriod
        );
    }

    #[test]
    fn overruns_are_told_apart_by_cause() {
        let mut p = Periodic::starting_at(PeriodicConfig::every_ns(MS), 0).unwrap();
        // On time, 50 us of CPU: nothing.
        assert_eq!(p.end_at(&frame(0, 0, 10_000, true), 60_000, 50_000), None);
        // On time, 300 us of CPU in a 1 ms frame: over the 200 us budget, a compute
        // overrun although the deadline held.
        assert_eq!(
            p.end_at(&frame(1, MS, MS + 10_000, true), MS + 320_000, 300_000),
            Some(OverrunCause::Compute)
        );
        // 2 ms of CPU: a compute overrun that missed its deadline.
        assert_eq!(
            p.end_at(
                &frame(2, 2 * MS, 2 * MS + 10_000, true),
                4 * MS + 20_000,
                2 * MS
            ),
            Some(OverrunCause::Compute)
        );
        // The catch-up frame after it, 50 us of CPU, still late: the compute's backlog.
        assert_eq!(
            p.end_at(
                &frame(3, 3 * MS, 4 * MS + 20_000, false),
                4 * MS + 70_000,
                50_000
            ),
            Some(OverrunCause::ComputeBacklog)
        );
        // Back on time.
        assert_eq!(
            p.end_at(
                &frame(4, 4 * MS, 4 * MS + 80_000, false),
                4 * MS + 100_000,
                20_000
            ),
            None
        );
        // Woke 1.5 ms late, short compute: late wake-up.
        assert_eq!(
            p.end_at(
                &frame(5, 5 * MS, 6 * MS + 500_000, true),
                6 * MS + 550_000,
                50_000
            ),
            Some(OverrunCause::LateWakeup)
        );
        // Its backlog inherits the late wake-up.
        assert_eq!(
            p.end_at(
                &frame(6, 6 * MS, 6 * MS + 550_000, false),
                7 * MS + 100_000,
                150_000
            ),
            Some(OverrunCause::LateWakeup)
        );
        // On time, 2 ms of wall clock but only 0.1 ms on the CPU: the OS took the CPU
        // away mid-frame (preempted, or the hypervisor stole the vCPU).
        assert_eq!(
            p.end_at(
                &frame(8, 8 * MS, 8 * MS + 5_000, true),
                10 * MS + 5_000,
                100_000
            ),
            Some(OverrunCause::LateWakeup)
        );
        let s = p.stats();
        assert_eq!(s.counts.overruns_compute, 2);
        assert_eq!(s.counts.frames_over_budget_raw, 2);
        assert_eq!(s.counts.frames_over_budget_corrected, 2);
        assert_eq!(s.counts.overruns_compute_backlog, 1);
        assert_eq!(s.counts.overruns_late_wakeup, 3);
        assert_eq!(s.counts.overruns_preempted, 1);
        assert_eq!(s.counts.deadline_overruns, 5);
        assert_eq!(s.frames, 8);
        assert_eq!(s.overrun_records().count(), 6);
    }

    #[test]
    fn a_witnessed_stall_is_not_compute_but_real_compute_still_is() {
        let mut p = Periodic::starting_at(PeriodicConfig::every_ns(MS), 0).unwrap();
        // On time, 5 ms of "CPU time" of which the witness saw 4.9 ms held: the machine.
        assert_eq!(
            p.end_stalled_at(&frame(0, 0, 10_000, true), 5 * MS, 5 * MS, 4_900_000),
            Some(OverrunCause::LateWakeup)
        );
        // 5 ms of CPU time with a 1 ms stall inside: 4 ms of our own, compute.
        assert_eq!(
            p.end_stalled_at(&frame(10, 10 * MS, 10 * MS, true), 15 * MS, 5 * MS, MS),
            Some(OverrunCause::Compute)
        );
        // 350 us of CPU, 200 us of it witnessed held, on time: over budget raw only.
        assert_eq!(
            p.end_stalled_at(
                &frame(20, 20 * MS, 20 * MS, true),
                20 * MS + 400_000,
                350_000,
                200_000
            ),
            None
        );
        let s = p.stats();
        assert_eq!(
            (s.counts.overruns_compute, s.counts.overruns_late_wakeup),
            (1, 1)
        );
        assert_eq!(s.counts.overruns_stalled, 1);
        assert_eq!(s.counts.frames_over_budget_raw, 3);
        assert_eq!(s.counts.frames_over_budget_corrected, 1);
    }

    #[test]
    fn a_real_loop_keeps_its_grid() {
        let mut p = Periodic::new(PeriodicConfig::every_ns(MS)).unwrap();
        let epoch = p.epoch_ns();
        for j in 0..20 {
            let f = p.wait();
            assert_eq!(f.deadline_ns, epoch + j * MS);
            assert!(f.start_ns >= f.deadline_ns);
            p.end(&f);
        }
        assert_eq!(p.stats().frames, 20);
    }

    #[test]
    fn far_behind_skips_and_counts() {
        let cfg = PeriodicConfig {
            max_catchup_frames: 3,
            ..PeriodicConfig::every_ns(MS)
        };
        // The first deadline is 50 ms in the past: 50 periods behind.
        let mut p = Periodic::starting_at(cfg, monotonic_ns() - 50 * MS).unwrap();
        let f = p.wait();
        assert!(!f.slept);
        assert!(f.skipped >= 49, "{f:?}");
        assert_eq!(p.stats().counts.frames_skipped, f.skipped);
        p.end(&f);
    }

    #[test]
    fn a_little_behind_catches_up_without_skipping() {
        let cfg = PeriodicConfig::every_ns(MS);
        let mut p = Periodic::starting_at(cfg, monotonic_ns() - 2 * MS).unwrap();
        let f = p.wait();
        assert!(!f.slept && f.skipped == 0 && f.index == 0);
        p.end(&f);
        assert_eq!(p.stats().counts.frames_caught_up, 1);
    }
}
