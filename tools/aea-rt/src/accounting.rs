//! Per-frame figures: latency histograms (`hdrhistogram`, nanoseconds, 3 significant
//! digits, fixed bounds so that recording never allocates) and the overrun counters.
//!
//! A distribution is reported as `{p50, p99, p999, p9999, max}` in microseconds (the
//! `timing` names of `summary.json`). Histograms also travel between processes as
//! `[[value_ns, count], ...]` ([`LatencyHist::to_pairs`]) so that `aea run` can merge
//! the plant's and the EMS's into one distribution.
//!
//! ```
//! let mut h = aea_rt::LatencyHist::new();
//! for ns in [20_000, 25_000, 1_200_000] {
//!     h.record_ns(ns);
//! }
//! let d = h.dist();
//! assert!(d.max_us > 1_190.0 && d.p50_us < 26.0);
//! ```

use hdrhistogram::Histogram;
use serde_json::{Value, json};

/// Largest value a histogram holds, ns (60 s); larger values saturate to it.
pub const MAX_NS: u64 = 60_000_000_000;

/// The `{p50, p99, p999, p9999, max}` of a distribution, us.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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

fn round1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

impl Dist {
    /// As `summary.json` writes it: `{p50, p99, p999, p9999, max, count}`, us with one
    /// decimal; `null` figures for an empty distribution.
    pub fn to_json(&self) -> Value {
        if self.count == 0 {
            return json!({"p50": null, "p99": null, "p999": null, "p9999": null, "max": null, "count": 0});
        }
        json!({
            "p50": round1(self.p50_us),
            "p99": round1(self.p99_us),
            "p999": round1(self.p999_us),
            "p9999": round1(self.p9999_us),
            "max": round1(self.max_us),
            "count": self.count,
        })
    }
}

/// A latency histogram in ns. Recording is allocation-free and constant-time.
#[derive(Clone)]
pub struct LatencyHist {
    h: Histogram<u64>,
}

impl Default for LatencyHist {
    fn default() -> Self {
        Self::new()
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

    /// The recorded buckets as `[[value_ns, count], ...]` (for a report file).
    pub fn to_pairs(&self) -> Value {
        Value::Array(
            self.h
                .iter_recorded()
                .map(|v| json!([v.value_iterated_to(), v.count_at_value()]))
                .collect(),
        )
    }

    /// A histogram from [`Self::to_pairs`]'s form; malformed entries are skipped.
    pub fn from_pairs(v: &Value) -> Self {
        let mut h = Self::new();
        for p in v.as_array().into_iter().flatten() {
            if let (Some(ns), Some(n)) = (p[0].as_u64(), p[1].as_u64()) {
                h.record_n(ns, n);
            }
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

/// Why a frame overran (ended after its deadline plus one period).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunCause {
    /// Its compute (the CPU time the thread used in the frame) exceeded the budget.
    Compute,
    /// Its compute fitted the budget but the OS (or the hypervisor) made it late: it
    /// woke late, it was preempted or its vCPU stolen during the frame, or it
    /// inherited the backlog of such a frame.
    LateWakeup,
}

/// One overrun, as kept in [`FrameStats::overrun_log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OverrunRecord {
    /// Frame index on the loop's deadline grid.
    pub index: u64,
    /// How late the frame started, ns.
    pub lateness_ns: u64,
    /// Wall-clock compute, ns.
    pub compute_ns: u64,
    /// CPU time, ns.
    pub cpu_ns: u64,
    /// Of the frame's span, what the stall witness saw the CPU held, ns.
    pub stalled_ns: u64,
    /// The frame slept to its deadline (false: catch-up).
    pub slept: bool,
    /// Compute-caused (else the OS's doing).
    pub compute_caused: bool,
}

/// Overruns kept in the log, first come (a fixed array: no allocation).
pub const OVERRUN_LOG: usize = 32;

/// Every frame's figures of one loop.
#[derive(Debug, Clone, Default)]
pub struct FrameStats {
    /// The first [`OVERRUN_LOG`] overruns caused by the OS, and the slots used.
    pub overrun_log: ([OverrunRecord; OVERRUN_LOG], usize),
    /// The first [`OVERRUN_LOG`] compute-caused overruns, and the slots used.
    pub overrun_log_compute: ([OverrunRecord; OVERRUN_LOG], usize),
    /// Frames run.
    pub frames: u64,
    /// Wake-up lateness of frames that slept (wake-up time minus deadline), ns.
    pub wakeup_lateness: LatencyHist,
    /// Compute time of every frame, wall clock (start of its work to its end), ns:
    /// includes any time the OS or the hypervisor took the CPU away mid-frame.
    pub compute: LatencyHist,
    /// CPU time of every frame (`CLOCK_THREAD_CPUTIME_ID`), ns: our code's own cost.
    pub compute_cpu: LatencyHist,
    /// CPU time less what the stall witness saw the CPU held during the frame, ns (the
    /// same as [`Self::compute_cpu`] without a witness): what compute is judged by.
    pub compute_own: LatencyHist,
    /// Overruns caused by compute (compute above budget).
    pub overruns_compute: u64,
    /// Overruns caused by the OS: a late start (late wake-up, or its backlog), or a
    /// frame stretched by preemption while its own CPU time fitted the budget.
    pub overruns_late_wakeup: u64,
    /// Of [`Self::overruns_late_wakeup`]: frames that woke on time (within one period)
    /// but whose wall-clock compute exceeded the budget while their CPU time did not.
    pub overruns_preempted: u64,
    /// Of [`Self::overruns_late_wakeup`]: frames whose CPU time exceeded the budget
    /// only with the stall the witness saw on the loop's CPU counted in (the
    /// hypervisor's hold on a guest without steal accounting).
    pub overruns_stalled: u64,
    /// Frames run late without sleeping, to catch up within the bound.
    pub frames_caught_up: u64,
    /// Deadlines given up because the loop was behind by more than the bound.
    pub frames_skipped: u64,
    /// Frames whose wake-up lateness alone exceeded one period.
    pub wakeups_over_period: u64,
}

impl FrameStats {
    /// An empty record.
    pub fn new() -> Self {
        Self::default()
    }

    /// Keeps an overrun in the log while there is room.
    pub fn log_overrun(&mut self, r: OverrunRecord) {
        let (log, n) = if r.compute_caused {
            &mut self.overrun_log_compute
        } else {
            &mut self.overrun_log
        };
        if *n < OVERRUN_LOG {
            log[*n] = r;
            *n += 1;
        }
    }

    /// Overruns of either cause.
    pub fn overruns(&self) -> u64 {
        self.overruns_compute + self.overruns_late_wakeup
    }

    /// The figures as a JSON object: counters, distributions (us) and the raw
    /// histograms (`hist`, ns) for merging.
    pub fn to_json(&self) -> Value {
        json!({
            "frames": self.frames,
            "overruns_compute": self.overruns_compute,
            "overruns_late_wakeup": self.overruns_late_wakeup,
            "overruns_preempted": self.overruns_preempted,
            "overruns_stalled": self.overruns_stalled,
            "frames_caught_up": self.frames_caught_up,
            "frames_skipped": self.frames_skipped,
            "wakeups_over_period": self.wakeups_over_period,
            "overrun_log": self.overrun_log_compute.0[..self.overrun_log_compute.1].iter().chain(self.overrun_log.0[..self.overrun_log.1].iter()).map(|r| json!({
                "frame": r.index,
                "lateness_us": r.lateness_ns as f64 / 1000.0,
                "compute_us": r.compute_ns as f64 / 1000.0,
                "cpu_us": r.cpu_ns as f64 / 1000.0,
                "stalled_us": r.stalled_ns as f64 / 1000.0,
                "slept": r.slept,
                "cause": if r.compute_caused { "compute" } else { "late_wakeup" },
            })).collect::<Vec<_>>(),
            "compute_us": self.compute.dist().to_json(),
            "compute_cpu_us": self.compute_cpu.dist().to_json(),
            "compute_own_us": self.compute_own.dist().to_json(),
            "wakeup_lateness_us": self.wakeup_lateness.dist().to_json(),
            "hist": {
                "compute_ns": self.compute.to_pairs(),
                "compute_cpu_ns": self.compute_cpu.to_pairs(),
                "compute_own_ns": self.compute_own.to_pairs(),
                "wakeup_lateness_ns": self.wakeup_lateness.to_pairs(),
            },
        })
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
        let mut m = LatencyHist::from_pairs(&a.to_pairs());
        m.add(&LatencyHist::from_pairs(&b.to_pairs()));
        assert_eq!(m.len(), 2);
        assert!((m.dist().max_us - 2000.0).abs() < 2.0);
    }

    #[test]
    fn empty_distribution_is_null() {
        let j = LatencyHist::new().dist().to_json();
        assert!(j["p99"].is_null());
        assert_eq!(j["count"], 0);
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
