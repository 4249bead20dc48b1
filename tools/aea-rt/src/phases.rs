//! Where a frame's time goes: wall-clock time per phase of a real-time frame, one
//! histogram per phase, allocation-free per frame (vDSO clock reads only).
//!
//! The caller names its phases once; each frame calls [`Phases::start`] at the frame's
//! start and [`Phases::lap`] at the end of each phase it runs (a phase that does not
//! run in a frame, such as the CAN encoding on 9 frames of 10, records nothing).
//!
//! ```
//! let mut p = aea_rt::Phases::new(["read", "compute"]);
//! for _ in 0..3 {
//!     p.start();
//!     p.lap(0);
//!     p.lap(1);
//! }
//! let r = p.report();
//! assert_eq!(r["compute"].count, 3);
//! ```

use crate::accounting::{Dist, LatencyHist};
use crate::os::monotonic_ns;
use std::collections::BTreeMap;

/// Per-phase wall-clock histograms of `N` named phases.
#[derive(Debug, Clone)]
pub struct Phases<const N: usize> {
    names: [&'static str; N],
    h: [LatencyHist; N],
    /// Start of the phase under way, `CLOCK_MONOTONIC` ns.
    t0: u64,
}

/// The per-phase distributions (us) of a report, by phase name.
pub type PhasesReport = BTreeMap<String, Dist>;

impl<const N: usize> Phases<N> {
    /// Empty histograms for the phases `names`, in frame order (allocates here, once).
    pub fn new(names: [&'static str; N]) -> Self {
        Self {
            names,
            h: std::array::from_fn(|_| LatencyHist::new()),
            t0: 0,
        }
    }

    /// Starts a frame's first phase.
    #[inline]
    pub fn start(&mut self) {
        self.t0 = monotonic_ns();
    }

    /// Records the time since the last lap (or the start) under phase `i` (an index
    /// into the names; out of range records nothing) and starts the next phase.
    #[inline]
    pub fn lap(&mut self, i: usize) {
        let now = monotonic_ns();
        if let Some(h) = self.h.get_mut(i) {
            h.record_ns(now.saturating_sub(self.t0));
        }
        self.t0 = now;
    }

    /// Like [`Phases::lap`] for a phase `i` that contains the work of phase `j`
    /// measured apart (`inner_ns`, e.g. an FMU's `doStep` timed by its host inside the
    /// models' frame): records `inner_ns` under `j` and the rest under `i`. With
    /// `inner_ns == 0` (the inner work did not run) `j` records nothing.
    #[inline]
    pub fn lap_split(&mut self, i: usize, j: usize, inner_ns: u64) {
        let now = monotonic_ns();
        let total = now.saturating_sub(self.t0);
        if inner_ns > 0
            && let Some(h) = self.h.get_mut(j)
        {
            h.record_ns(inner_ns.min(total));
        }
        if let Some(h) = self.h.get_mut(i) {
            h.record_ns(total.saturating_sub(inner_ns));
        }
        self.t0 = now;
    }

    /// The histogram of phase `i`.
    pub fn hist(&self, i: usize) -> Option<&LatencyHist> {
        self.h.get(i)
    }

    /// The distributions by phase name, us.
    pub fn report(&self) -> PhasesReport {
        self.names
            .iter()
            .zip(&self.h)
            .map(|(n, h)| ((*n).to_string(), h.dist()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_land_in_their_phase_only() {
        let mut p = Phases::new(["a", "b", "c"]);
        p.start();
        p.lap(0);
        p.lap(2);
        p.lap(7); // out of range: nothing
        let r = p.report();
        assert_eq!((r["a"].count, r["b"].count, r["c"].count), (1, 0, 1));
    }

    #[test]
    fn a_split_lap_records_the_inner_phase_only_when_it_ran() {
        let mut p = Phases::new(["outer", "inner"]);
        p.start();
        p.lap_split(0, 1, 0);
        p.start();
        p.lap_split(0, 1, 5_000);
        let r = p.report();
        assert_eq!((r["outer"].count, r["inner"].count), (2, 1));
    }
}
