//! Per-frame figures: latency histograms (`hdrhistogram`, nanoseconds, 3 significant
//! digits, fixed bounds so that recording never allocates) and the overrun counters.
//!
//! A distribution is reported as `{p50, p99, p999, p9999, max, count}` in microseconds
//! (the `timing` names of `summary.json`; [`Dist`] serialises to it). Histograms also
//! travel between processes as `[[value_ns, count], ...]` ([`LatencyHist`] serialises
//! to it) so that `aea run` can merge the plant's and the EMS's into one distribution.
//!
//! ```
//! let mut h = aea_rt::LatencyHist::new();
//! for ns in [20_000, 25_000, 1_200_000] {
//!     h.record_ns(ns);
//! }
//! let d = h.dist();
//! assert!(d.max_us > 1_190.0 && d.p50_us < 26.0);
//! let back: aea_rt::LatencyHist = serde_json::from_str(&serde_json::to_string(&h)?)?;
//! assert_eq!(back.len(), 3);
//! # Ok::<(), serde_json::Error>(())
//! ```

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Largest value a histogram holds, ns (60 s); larger values saturate to it.
pub const MAX_NS: u64 = 60_000_000_000;

/// The `{p50, p99, p999, p9999, max}` of a distribution, us.
///
/// Serialised as `{p50, p99, p999, p9999, max, count}` (us, one decimal); an empty
/// distribution has `null` figures and `count` 0. Reading back refuses `null` figures
/// with a non-zero count (a report that lost its figures is an error, not a zero).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(into = "DistJson", try_from = "DistJson")]
pub struct Dist {
    /// Samples in the distribution.
    pub count: u64,
    /// Median, us.
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// 99.9th percentile, us.
    pub p999_us: f64,
    /// 99.99th percentile, us.
    pub p9999_us: f64,
    /// Largest sample, us.
    pub max_us: f64,
}

/// The form of [`Dist`] in a report file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct DistJson {
    p50: Option<f64>,
    p99: Option<f64>,
    p999: Option<f64>,
    p9999: Option<f64>,
    max: Option<f64>,
    count: u64,
}

fn round1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

impl From<Dist> for DistJson {
    fn from(d: Dist) -> Self {
        let f = |v: f64| (d.count > 0).then_some(round1(v));
        Self {
            p50: f(d.p50_us),
            p99: f(d.p99_us),
            p999: f(d.p999_us),
            p9999: f(d.p9999_us),
            max: f(d.max_us),
            count: d.count,
        }
    }
}

impl TryFrom<DistJson> for Dist {
    type Error = String;
    fn try_from(j: DistJson) -> Result<Self, String> {
        if j.count == 0 {
            return Ok(Dist::default());
        }
        let f = |name: &str, v: Option<f64>| {
            v.filter(|v| v.is_finite()).ok_or_else(|| {
                format!(
                    "distribution of {} samples without a finite {name}",
                    j.count
                )
            })
        };
        Ok(Dist {
            count: j.count,
            p50_us: f("p50", j.p50)?,
            p99_us: f("p99", j.p99)?,
            p999_us: f("p999", j.p999)?,
            p9999_us: f("p9999", j.p9999)?,
            max_us: f("max", j.max)?,
        })
    }
}

/// A latency histogram in ns. Recording is allocation-free and constant-time.
///
/// Serialised as its recorded buckets, `[[value_ns, count], ...]`; reading back refuses
/// anything else (a malformed histogram is an error, not an empty one).
#[derive(Clone, Serialize, Deserialize)]
#[serde(into = "Vec<(u64, u64)>", from = "Vec<(u64, u64)>")]
pub struct LatencyHist {
    h: Histogram<u64>,
}

impl Default for LatencyHist {
    fn default() -> Self {
        Self::new()
    }
}

impl From<LatencyHist> for Vec<(u64, u64)> {
    fn from(h: LatencyHist) -> Self {
        h.to_pairs()
    }
}

impl From<Vec<(u64, u64)>> for LatencyHist {
    fn from(pairs: Vec<(u64, u64)>) -> Self {
        Self::from_pairs(&pairs)
    }
}

impl std::fmt::Debug for LatencyHist {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LatencyHist({:?})", self.dist())
    }
}

impl LatencyHist {
    /// An empty histogram of 1 ns .. [`MAX_NS`], 3 significant digits.
    pub fn new() -> Self {
        // Bounds and precision are constants that hdrhistogram accepts (1 <= low,
        // high >= 2 * low, sigfig <= 5), so this cannot fail.
        let h = Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds");
        Self { h }
    }

    /// Records one sample, ns (0 counts as 1 ns; above [`MAX_NS`] saturates).
    #[inline]
    pub fn record_ns(&mut self, ns: u64) {
        self.h.saturating_record(ns.clamp(1, MAX_NS));
    }

    /// Records `count` samples of `ns`.
    pub fn record_n(&mut self, ns: u64, count: u64) {
        let _ = self.h.record_n(ns.clamp(1, MAX_NS), count);
    }

    /// Samples recorded.
    pub fn len(&self) -> u64 {
        self.h.len()
    }

    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }

    /// Adds every sample of `other`.
    pub fn add(&mut self, other: &LatencyHist) {
        let _ = self.h.add(&other.h);
    }

    /// The value at quantile `q` (0..=1), ns.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        self.h.value_at_quantile(q)
    }

    /// Samples above `ns` (to the histogram's 3-digit resolution: a sample in the bucket
    /// that holds `ns` counts as not above).
    pub fn count_above_ns(&self, ns: u64) -> u64 {
        self.h
            .iter_recorded()
            .filter(|v| self.h.lowest_equivalent(v.value_iterated_to()) > ns)
            .map(|v| v.count_at_value())
            .sum()
    }

    /// The distribution, us.
    pub fn dist(&self) -> Dist {
        if self.h.is_empty() {
            return Dist::default();
        }
        let us = |q: f64| self.h.value_at_quantile(q) as f64 / 1000.0;
        Dist {
            count: self.h.len(),
            p50_us: us(0.5),
            p99_us: us(0.99),
            p999_us: us(0.999),
            p9999_us: us(0.9999),
            max_us: self.h.max() as f64 / 1000.0,
        }
    }

    /// The recorded buckets as `(value_ns, count)` pairs (its report form).
    pub fn to_pairs(&self) -> Vec<(u64, u64)> {
        self.h
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_at_value()))
            .collect()
    }

    /// A histogram from [`Self::to_pairs`]'s form.
    pub fn from_pairs(pairs: &[(u64, u64)]) -> Self {
        let mut h = Self::new();
        for &(ns, n) in pairs {
            h.record_n(ns, n);
        }
        h
    }

    /// Histogram buckets for a plot: `(upper edge us, count)` of `bins` equal-width
    /// bins from 0 to `upper_us`; samples above `upper_us` land in the last bin.
    pub fn bins(&self, upper_us: f64, bins: usize) -> Vec<(f64, u64)> {
        let bins = bins.max(1);
        let w = upper_us / bins as f64;
        let mut out: Vec<(f64, u64)> = (0..bins).map(|i| ((i + 1) as f64 * w, 0)).collect();
        for v in self.h.iter_recorded() {
            let us = v.value_iterated_to() as f64 / 1000.0;
            let i = ((us / w) as usize).min(bins - 1);
            out[i].1 += v.count_at_value();
        }
        out
    }
}

/// What went wrong with a frame, as [`crate::Periodic::end`] reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunCause {
    /// A compute overrun: the frame's own CPU time, less what the stall witness saw the
    /// CPU held, exceeded the compute budget (whether or not it missed its deadline).
    Compute,
    /// The frame fitted the compute budget but ended after its deadline plus one period
    /// because the OS (or the hypervisor) made it late: it woke late, it was preempted
    /// or its vCPU stolen during the frame, or it inherited such a frame's backlog.
    #[default]
    LateWakeup,
    /// The frame fitted the compute budget but ended after its deadline plus one period
    /// because it ran in the backlog of a compute overrun that missed its deadline.
    ComputeBacklog,
}

/// One overrun, as kept in [`FrameStats::overrun_log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OverrunRecord {
    /// Frame index on the loop's deadline grid.
    pub index: u64,
    /// How late the frame started, ns.
    pub lateness_ns: u64,
    /// Wall-clock compute, ns.
    pub compute_wall_ns: u64,
    /// Raw CPU time (`CLOCK_THREAD_CPUTIME_ID`), ns.
    pub cpu_ns: u64,
    /// Of the frame's span, what the stall witness saw the CPU held, ns.
    pub stalled_ns: u64,
    /// The frame slept to its deadline (false: catch-up).
    pub slept: bool,
    /// The frame ended after its deadline plus one period.
    pub deadline_missed: bool,
    /// Why it is in the log.
    pub cause: OverrunCause,
}

/// Overruns kept in each log, first come (a fixed array: no allocation).
pub const OVERRUN_LOG: usize = 32;

/// A loop's frames counted by what happened to them: the one set of counters of a loop's
/// record ([`FrameStats`]), its report ([`crate::report::LoopFigures`]) and the run's
/// merged timing ([`crate::report::TimingSummary`]), which sums them ([`Self::add`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OverrunCounts {
    /// Frames whose raw CPU time exceeded the compute budget.
    pub frames_over_budget_raw: u64,
    /// Frames whose corrected CPU time exceeded the compute budget.
    pub frames_over_budget_corrected: u64,
    /// Compute overruns: frames whose corrected CPU time exceeded the compute budget
    /// (the same count as [`Self::frames_over_budget_corrected`]).
    pub overruns_compute: u64,
    /// Deadline overruns (a frame that ended after its deadline plus one period) caused
    /// by the OS: a late start (late wake-up, or its backlog), or a frame stretched by
    /// preemption, while its corrected CPU time fitted the budget.
    pub overruns_late_wakeup: u64,
    /// Deadline overruns of frames that fitted the budget but ran in the backlog of a
    /// compute overrun that missed its deadline.
    pub overruns_compute_backlog: u64,
    /// Of [`Self::overruns_late_wakeup`]: frames that woke on time (within one period)
    /// but whose wall-clock compute exceeded the budget while their CPU time did not.
    pub overruns_preempted: u64,
    /// Of [`Self::overruns_late_wakeup`]: frames whose raw CPU time exceeded the budget
    /// only with the stall the witness saw on the loop's CPU counted in (the
    /// hypervisor's hold on a guest without steal accounting).
    pub overruns_stalled: u64,
    /// Frames that ended after their deadline plus one period, whatever the cause.
    pub deadline_overruns: u64,
    /// Frames run late without sleeping, to catch up within the bound.
    pub frames_caught_up: u64,
    /// Deadlines given up because the loop was behind by more than the bound.
    pub frames_skipped: u64,
    /// Frames whose wake-up lateness alone exceeded one period.
    pub wakeups_over_period: u64,
}

impl OverrunCounts {
    /// Adds `o`'s counts to these (the merge of several loops).
    pub fn add(&mut self, o: &OverrunCounts) {
        self.frames_over_budget_raw += o.frames_over_budget_raw;
        self.frames_over_budget_corrected += o.frames_over_budget_corrected;
        self.overruns_compute += o.overruns_compute;
        self.overruns_late_wakeup += o.overruns_late_wakeup;
        self.overruns_compute_backlog += o.overruns_compute_backlog;
        self.overruns_preempted += o.overruns_preempted;
        self.overruns_stalled += o.overruns_stalled;
        self.deadline_overruns += o.deadline_overruns;
        self.frames_caught_up += o.frames_caught_up;
        self.frames_skipped += o.frames_skipped;
        self.wakeups_over_period += o.wakeups_over_period;
    }
}

/// Every frame's figures of one loop.
#[derive(Debug, Clone, Default)]
pub struct FrameStats {
    /// The first [`OVERRUN_LOG`] deadline overruns caused by the OS, and the slots used.
    pub overrun_log: ([OverrunRecord; OVERRUN_LOG], usize),
    /// The first [`OVERRUN_LOG`] compute overruns, and the slots used.
    pub overrun_log_compute: ([OverrunRecord; OVERRUN_LOG], usize),
    /// Frames run.
    pub frames: u64,
    /// Wake-up lateness of frames that slept (wake-up time minus deadline), ns.
    pub wakeup_lateness: LatencyHist,
    /// Compute time of every frame, wall clock (start of its work to its end), ns:
    /// includes any time the OS or the hypervisor took the CPU away mid-frame.
    pub compute_wall: LatencyHist,
    /// Raw CPU time of every frame (`CLOCK_THREAD_CPUTIME_ID`), ns. On a guest without
    /// steal-time accounting this includes the hypervisor's holds of the vCPU.
    pub compute_cpu: LatencyHist,
    /// CPU time less what the stall witness saw the CPU held during the frame, ns (the
    /// same as [`Self::compute_cpu`] without a witness): what compute is judged by.
    pub compute_corrected: LatencyHist,
    /// The frames counted by cause.
    pub counts: OverrunCounts,
}

impl FrameStats {
    /// An empty record.
    pub fn new() -> Self {
        Self::default()
    }

    /// Keeps an overrun in its log while there is room.
    pub fn log_overrun(&mut self, r: OverrunRecord) {
        let (log, n) = if r.cause != OverrunCause::LateWakeup {
            &mut self.overrun_log_compute
        } else {
            &mut self.overrun_log
        };
        if *n < OVERRUN_LOG {
            log[*n] = r;
            *n += 1;
        }
    }

    /// The kept overruns, compute overruns first.
    pub fn overrun_records(&self) -> impl Iterator<Item = &OverrunRecord> {
        self.overrun_log_compute.0[..self.overrun_log_compute.1]
            .iter()
            .chain(self.overrun_log.0[..self.overrun_log.1].iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = LatencyHist::new();
        for i in 1..=10_000u64 {
            h.record_ns(i * 1000);
        }
        let d = h.dist();
        assert_eq!(d.count, 10_000);
        assert!((d.p50_us - 5000.0).abs() < 10.0, "{d:?}");
        assert!((d.p99_us - 9900.0).abs() < 10.0, "{d:?}");
        assert!((d.p999_us - 9990.0).abs() < 10.0, "{d:?}");
        assert!((d.max_us - 10_000.0).abs() < 10.0, "{d:?}");
    }

    #[test]
    fn pairs_round_trip_and_merge() {
        let mut a = LatencyHist::new();
        let mut b = LatencyHist::new();
        a.record_ns(10_000);
        b.record_ns(2_000_000);
        let text = serde_json::to_string(&a).unwrap();
        let mut m: LatencyHist = serde_json::from_str(&text).unwrap();
        m.add(&LatencyHist::from_pairs(&b.to_pairs()));
        assert_eq!(m.len(), 2);
        assert!((m.dist().max_us - 2000.0).abs() < 2.0);
    }

    #[test]
    fn a_malformed_histogram_is_an_error() {
        assert!(serde_json::from_str::<LatencyHist>("[[1000, 2], [5]]").is_err());
        assert!(serde_json::from_str::<LatencyHist>("{\"a\": 1}").is_err());
    }

    #[test]
    fn empty_distribution_is_null() {
        let j = serde_json::to_value(LatencyHist::new().dist()).unwrap();
        assert!(j["p99"].is_null());
        assert_eq!(j["count"], 0);
        let back: Dist = serde_json::from_value(j).unwrap();
        assert_eq!(back, Dist::default());
    }

    #[test]
    fn a_distribution_round_trips_and_lost_figures_are_an_error() {
        let mut h = LatencyHist::new();
        h.record_ns(12_340);
        let j = serde_json::to_value(h.dist()).unwrap();
        assert_eq!(j["p50"], 12.3);
        let back: Dist = serde_json::from_value(j).unwrap();
        assert_eq!(back.count, 1);
        assert!((back.max_us - 12.3).abs() < 1e-9);
        let lost = serde_json::json!({"p50": null, "p99": 1.0, "p999": 1.0, "p9999": 1.0, "max": 1.0, "count": 3});
        assert!(serde_json::from_value::<Dist>(lost).is_err());
    }

    #[test]
    fn saturates_instead_of_failing() {
        let mut h = LatencyHist::new();
        h.record_ns(0);
        h.record_ns(u64::MAX);
        assert_eq!(h.len(), 2);
    }

    #[test]
    fn bins_cover_everything() {
        let mut h = LatencyHist::new();
        for ns in [1_000, 50_000, 5_000_000] {
            h.record_ns(ns);
        }
        let b = h.bins(100.0, 10);
        assert_eq!(b.iter().map(|x| x.1).sum::<u64>(), 3);
        assert_eq!(b[9].1, 1, "the 5 ms sample lands in the last bin");
    }
}
