//! Typed timing reports, shared by the writer and the reader: what a real-time loop
//! writes about itself ([`LoopReport`]), what the reaction-time measurement writes
//! ([`ReactionReport`], no CAN knowledge in it: `aea_rig::reaction` fills it), and the
//! `timing` object of `summary.json` built from them ([`TimingSummary::merge`]).
//!
//! Each report carries its figures (distributions in us, counts) and, for merging,
//! its raw histograms (`hist`, ns). Reading a report back is strict: a missing field
//! or a malformed histogram is a deserialisation error, never a silent `NaN` or `null`.
//!
//! ```
//! use aea_rt::report::{LoopReport, TimingSummary};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut p = aea_rt::Periodic::new(aea_rt::PeriodicConfig::every_ns(1_000_000))?;
//! for _ in 0..3 {
//!     let f = p.wait();
//!     p.end(&f);
//! }
//! let setup = aea_rt::RtSetup::default();
//! let report = LoopReport::new("plant", &setup, &p, None);
//! let text = serde_json::to_string(&report)?;
//! let back: LoopReport = serde_json::from_str(&text)?;
//! let t = TimingSummary::merge(&[&back], None, None, 81);
//! assert_eq!(t.frames, 3);
//! assert_eq!(t.compute_budget_us, Some(200));
//! # Ok(())
//! # }
//! ```

use crate::accounting::{Dist, LatencyHist, OverrunCause, OverrunCounts};
use crate::cyclictest::CyclictestResult;
use crate::os::RtSetup;
use crate::periodic::Periodic;
use crate::phases::PhasesReport;
use serde::{Deserialize, Serialize};

/// The stall witness of a loop, as it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WitnessReport {
    /// The CPU it watched (the loop's).
    pub cpu: usize,
    /// Its `SCHED_FIFO` priority.
    pub priority: u8,
    /// Its wake-up period, us.
    pub period_us: u64,
    /// Lateness above which a wake-up was recorded as a stall, us.
    pub threshold_us: u64,
    /// Wake-ups.
    pub wakeups: u64,
    /// Its own CPU time, ms (its cost).
    pub cpu_ms: f64,
    /// Stalls recorded.
    pub stalls: u64,
}

/// One kept overrun of a loop (the first 32 of each cause).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverrunEntry {
    /// Frame index on the loop's deadline grid.
    pub frame: u64,
    /// How late the frame started, us.
    pub lateness_us: f64,
    /// Wall-clock compute, us.
    pub compute_wall_us: f64,
    /// Raw CPU time, us.
    pub cpu_us: f64,
    /// Of the frame's span, what the witness saw the CPU held, us.
    pub stalled_us: f64,
    /// The frame slept to its deadline (false: catch-up).
    pub slept: bool,
    /// The frame ended after its deadline plus one period.
    pub deadline_missed: bool,
    /// Why it is in the log.
    pub cause: OverrunCause,
}

/// A loop's figures (everything of [`LoopReport`] but the histograms).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopFigures {
    /// Which loop: `plant`, `ems`.
    pub name: String,
    /// What the OS granted.
    pub setup: RtSetup,
    /// Frame period, us.
    pub period_us: u64,
    /// The stated compute budget of a frame, us (CPU time).
    pub compute_budget_us: u64,
    /// Catch-up bound of the late-frame policy, frames.
    pub max_catchup_frames: u64,
    /// Frames run.
    pub frames: u64,
    /// The frames counted by cause (flattened: each count a key of its own).
    #[serde(flatten)]
    pub counts: OverrunCounts,
    /// Raw CPU time per frame (`CLOCK_THREAD_CPUTIME_ID`), us.
    pub compute_us: Dist,
    /// CPU time less the stalls the witness saw, per frame, us.
    pub compute_corrected_us: Dist,
    /// Wall-clock compute per frame, us.
    pub compute_wall_us: Dist,
    /// Wake-up lateness of the frames that slept, us.
    pub wakeup_lateness_us: Dist,
    /// The first overruns of each cause.
    pub overrun_log: Vec<OverrunEntry>,
    /// The stall witness (`null`: the loop ran without one, corrected = raw).
    #[serde(deserialize_with = "Option::deserialize")]
    pub stall_witness: Option<WitnessReport>,
    /// Wall-clock time per phase of the frame, us (`null`: not broken down).
    #[serde(deserialize_with = "Option::deserialize")]
    pub phases_us: Option<PhasesReport>,
}

/// A loop's raw histograms, ns, for merging.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopHists {
    /// Raw CPU time per frame.
    pub compute_ns: LatencyHist,
    /// Corrected CPU time per frame.
    pub compute_corrected_ns: LatencyHist,
    /// Wall-clock compute per frame.
    pub compute_wall_ns: LatencyHist,
    /// Wake-up lateness.
    pub wakeup_lateness_ns: LatencyHist,
}

/// What one real-time loop writes about itself (`timing` of `plant.json` / `ems.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopReport {
    /// The figures.
    #[serde(flatten)]
    pub figures: LoopFigures,
    /// The raw histograms.
    pub hist: LoopHists,
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

impl LoopReport {
    /// The report of loop `name`, set up as `setup`, with its frames so far and an
    /// optional per-phase breakdown.
    pub fn new(name: &str, setup: &RtSetup, p: &Periodic, phases_us: Option<PhasesReport>) -> Self {
        let s = p.stats();
        let cfg = p.config();
        let stall_witness = p.witness().map(|w| {
            let (cpu, priority) = w.placement();
            let (wakeups, cost_ns) = w.cost();
            WitnessReport {
                cpu,
                priority,
                period_us: crate::witness::WITNESS_PERIOD_NS / 1000,
                threshold_us: crate::witness::STALL_THRESHOLD_NS / 1000,
                wakeups,
                cpu_ms: cost_ns as f64 / 1e6,
                stalls: w.stalls(),
            }
        });
        let overrun_log = s
            .overrun_records()
            .map(|r| OverrunEntry {
                frame: r.index,
                lateness_us: us(r.lateness_ns),
                compute_wall_us: us(r.compute_wall_ns),
                cpu_us: us(r.cpu_ns),
                stalled_us: us(r.stalled_ns),
                slept: r.slept,
                deadline_missed: r.deadline_missed,
                cause: r.cause,
            })
            .collect();
        Self {
            figures: LoopFigures {
                name: name.to_string(),
                setup: setup.clone(),
                period_us: cfg.period_ns / 1000,
                compute_budget_us: cfg.compute_budget_ns / 1000,
                max_catchup_frames: cfg.max_catchup_frames,
                frames: s.frames,
                counts: s.counts,
                compute_us: s.compute_cpu.dist(),
                compute_corrected_us: s.compute_corrected.dist(),
                compute_wall_us: s.compute_wall.dist(),
                wakeup_lateness_us: s.wakeup_lateness.dist(),
                overrun_log,
                stall_witness,
                phases_us,
            },
            hist: LoopHists {
                compute_ns: s.compute_cpu.clone(),
                compute_corrected_ns: s.compute_corrected.clone(),
                compute_wall_ns: s.compute_wall.clone(),
                wakeup_lateness_ns: s.wakeup_lateness.clone(),
            },
        }
    }
}

/// How an overload event ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventClose {
    /// A shedding command decided on a measurement at or after the event answered it.
    Shed,
    /// The EMS restored a load (decided at or after the event) before any shedding:
    /// it judged the overload over without acting on it.
    Restore,
    /// Still open when the run ended.
    End,
}

/// One overload event: the plant's total power rose above the threshold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverloadEvent {
    /// Plant time of the first frame over the threshold, s.
    pub edge_s: f64,
    /// How it ended.
    pub closed_by: EventClose,
    /// From that frame's measurement to the first shedding command for it received
    /// from the bus, us (`null` unless closed by a shedding command).
    #[serde(deserialize_with = "Option::deserialize")]
    pub reaction_us: Option<f64>,
    /// Board time of the EMS decision that closed it (the measurement it decided on),
    /// s: `decided_s - edge_s` is the EMS's detection, the rest of `reaction_us` the
    /// command's way to the plant (`null` when the run's end closed it).
    #[serde(deserialize_with = "Option::deserialize")]
    pub decided_s: Option<f64>,
    /// Rising edges over the threshold while it was open (1: only its own).
    pub edges: u64,
}

/// One shedding command batch, timed from the measurement the EMS decided on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShedDecision {
    /// The board time of the decision (the measurement's plant time), s.
    pub board_s: f64,
    /// Measurement published -> first shedding command of the batch received, us.
    pub us: f64,
}

/// The reaction-time figures (everything of [`ReactionReport`] but the histograms).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReactionFigures {
    /// From the physical event (the first frame whose total power exceeds the
    /// threshold) to the first shedding command for it received from the bus, us.
    pub reaction_us: Dist,
    /// From the measurement the EMS decided on to its shedding command received, us.
    pub reaction_decision_us: Dist,
    /// Every command batch: its measurement published -> the batch received, us.
    pub reaction_batch_us: Dist,
    /// Command batches seen.
    pub batches: u64,
    /// Batches whose board time could not be identified or whose stamp was gone.
    pub batches_unmatched: u64,
    /// Overload events (rising edges of the total power over the threshold that
    /// opened an event).
    pub overload_events: u64,
    /// Of them, answered by a shedding command.
    pub overload_events_answered: u64,
    /// Of them, closed by a restore or still open at the end.
    pub overload_events_unanswered: u64,
    /// The threshold the events were judged against, kW.
    #[serde(deserialize_with = "Option::deserialize")]
    pub threshold_kw: Option<f64>,
    /// The first overload events.
    pub events: Vec<OverloadEvent>,
    /// The first shedding batches, timed from the decision.
    pub shed_decisions: Vec<ShedDecision>,
}

/// The reaction measurement's raw histograms, ns, for merging.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReactionHists {
    /// Physical event -> shedding command.
    pub reaction_ns: LatencyHist,
    /// Decision -> shedding command.
    pub reaction_decision_ns: LatencyHist,
    /// Every batch.
    pub reaction_batch_ns: LatencyHist,
}

/// What the reaction-time measurement writes (`reaction` of `plant.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReactionReport {
    /// The figures.
    #[serde(flatten)]
    pub figures: ReactionFigures,
    /// The raw histograms.
    pub hist: ReactionHists,
}

/// The cyclictest run of the same run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CyclictestInfo {
    /// The command line.
    pub command: String,
    /// Its threads' `SCHED_FIFO` priority.
    pub priority: u8,
    /// Measuring threads (one per CPU).
    pub threads: usize,
    /// Samples above its histogram's range.
    pub overflows: u64,
}

/// Our wake-up lateness over cyclictest's, same run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CyclictestRatios {
    /// p99 ours / p99 cyclictest.
    #[serde(deserialize_with = "Option::deserialize")]
    pub p99_ratio: Option<f64>,
    /// p99.9 ours / p99.9 cyclictest.
    #[serde(deserialize_with = "Option::deserialize")]
    pub p999_ratio: Option<f64>,
}

/// The `timing` object of `summary.json` in real time: every loop's figures merged
/// (counts summed, histograms added), the reaction time, and cyclictest's distribution
/// of the same run with our wake-up lateness against it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimingSummary {
    /// Frame period of the loops, us (`null` if they differ).
    #[serde(deserialize_with = "Option::deserialize")]
    pub period_us: Option<u64>,
    /// The loops' compute budget, us (`null` if they differ; each loop has its own).
    #[serde(deserialize_with = "Option::deserialize")]
    pub compute_budget_us: Option<u64>,
    /// Frames of all loops.
    pub frames: u64,
    /// The loops' frames counted by cause, summed (flattened: each count a key of its own).
    #[serde(flatten)]
    pub counts: OverrunCounts,
    /// Raw CPU time per frame, us.
    pub compute_us: Dist,
    /// Corrected CPU time per frame, us.
    pub compute_corrected_us: Dist,
    /// Wall-clock compute per frame, us.
    pub compute_wall_us: Dist,
    /// Wake-up lateness, us.
    pub wakeup_lateness_us: Dist,
    /// Physical event -> first shedding command for it, us.
    #[serde(deserialize_with = "Option::deserialize")]
    pub reaction_us: Option<Dist>,
    /// The EMS's decision -> its shedding command, us.
    #[serde(deserialize_with = "Option::deserialize")]
    pub reaction_decision_us: Option<Dist>,
    /// Every command batch, us.
    #[serde(deserialize_with = "Option::deserialize")]
    pub reaction_batch_us: Option<Dist>,
    /// Command batches that could not be matched to a measurement.
    #[serde(deserialize_with = "Option::deserialize")]
    pub batches_unmatched: Option<u64>,
    /// cyclictest's wake-up latency, same run, us.
    #[serde(deserialize_with = "Option::deserialize")]
    pub cyclictest_us: Option<Dist>,
    /// cyclictest's wake-ups, same run, later than the compute budget: how often the
    /// machine itself held a thread longer than a whole budget (the reference of the
    /// compute-overrun bound of `hil_tests/test_timing.py`).
    #[serde(deserialize_with = "Option::deserialize")]
    pub cyclictest_wakeups_over_budget: Option<u64>,
    /// Ours over cyclictest's.
    #[serde(deserialize_with = "Option::deserialize")]
    pub wakeup_lateness_vs_cyclictest: Option<CyclictestRatios>,
    /// How cyclictest ran.
    #[serde(deserialize_with = "Option::deserialize")]
    pub cyclictest: Option<CyclictestInfo>,
    /// Each loop alone.
    pub loops: Vec<LoopFigures>,
    /// The reaction measurement (events, decisions, counts).
    #[serde(deserialize_with = "Option::deserialize")]
    pub reaction: Option<ReactionFigures>,
}

fn same<T: PartialEq + Copy>(mut it: impl Iterator<Item = T>) -> Option<T> {
    let first = it.next()?;
    it.all(|v| v == first).then_some(first)
}

fn ratio(a: f64, b: f64) -> Option<f64> {
    (a.is_finite() && b.is_finite() && b > 0.0).then(|| ((a / b) * 100.0).round() / 100.0)
}

impl TimingSummary {
    /// Merges the loops' reports (counts summed, histograms added), with the reaction
    /// measurement and cyclictest's run of the same run (`cyclictest_priority`: the
    /// priority it ran at).
    pub fn merge(
        loops: &[&LoopReport],
        reaction: Option<&ReactionReport>,
        cyclictest: Option<&CyclictestResult>,
        cyclictest_priority: u8,
    ) -> TimingSummary {
        let sum = |f: fn(&LoopFigures) -> u64| loops.iter().map(|l| f(&l.figures)).sum::<u64>();
        let hist = |f: fn(&LoopHists) -> &LatencyHist| {
            let mut h = LatencyHist::new();
            for l in loops {
                h.add(f(&l.hist));
            }
            h
        };
        let late = hist(|h| &h.wakeup_lateness_ns).dist();
        let ct = cyclictest.map(|c| c.hist.dist());
        let budget_us = same(loops.iter().map(|l| l.figures.compute_budget_us));
        TimingSummary {
            period_us: same(loops.iter().map(|l| l.figures.period_us)),
            compute_budget_us: budget_us,
            frames: sum(|f| f.frames),
            counts: loops.iter().fold(OverrunCounts::default(), |mut c, l| {
                c.add(&l.figures.counts);
                c
            }),
            compute_us: hist(|h| &h.compute_ns).dist(),
            compute_corrected_us: hist(|h| &h.compute_corrected_ns).dist(),
            compute_wall_us: hist(|h| &h.compute_wall_ns).dist(),
            wakeup_lateness_us: late,
            reaction_us: reaction.map(|r| r.figures.reaction_us),
            reaction_decision_us: reaction.map(|r| r.figures.reaction_decision_us),
            reaction_batch_us: reaction.map(|r| r.figures.reaction_batch_us),
            batches_unmatched: reaction.map(|r| r.figures.batches_unmatched),
            cyclictest_us: ct,
            cyclictest_wakeups_over_budget: cyclictest
                .zip(budget_us)
                .map(|(c, b)| c.hist.count_above_ns(b.saturating_mul(1000))),
            wakeup_lateness_vs_cyclictest: ct.map(|d| CyclictestRatios {
                p99_ratio: ratio(late.p99_us, d.p99_us),
                p999_ratio: ratio(late.p999_us, d.p999_us),
            }),
            cyclictest: cyclictest.map(|c| CyclictestInfo {
                command: c.command.clone(),
                priority: cyclictest_priority,
                threads: c.threads,
                overflows: c.overflows,
            }),
            loops: loops.iter().map(|l| l.figures.clone()).collect(),
            reaction: reaction.map(|r| r.figures.clone()),
        }
    }

    /// The loop named `name`.
    pub fn loop_named(&self, name: &str) -> Option<&LoopFigures> {
        self.loops.iter().find(|l| l.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PeriodicConfig;

    const MS: u64 = 1_000_000;

    fn frame(index: u64) -> crate::Frame {
        crate::Frame {
            index,
            deadline_ns: index * MS,
            start_ns: index * MS + 10_000,
            start_cpu_ns: 0,
            slept: true,
            skipped: 0,
        }
    }

    fn loop_with(name: &str, cpu_ns: &[u64]) -> LoopReport {
        let mut p = Periodic::starting_at(PeriodicConfig::every_ns(MS), 0).unwrap();
        for (k, &c) in cpu_ns.iter().enumerate() {
            let f = frame(k as u64);
            p.end_at(&f, f.start_ns + c + 5_000, c);
        }
        LoopReport::new(name, &RtSetup::default(), &p, None)
    }

    #[test]
    fn a_loop_report_round_trips_and_counts_frames_over_budget() {
        let r = loop_with("plant", &[50_000, 250_000, 20_000]);
        assert_eq!(r.figures.counts.frames_over_budget_raw, 1);
        assert_eq!(r.figures.counts.overruns_compute, 1);
        assert_eq!(r.figures.overrun_log.len(), 1);
        assert_eq!(r.figures.overrun_log[0].cause, OverrunCause::Compute);
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["compute_budget_us"], 200);
        assert!(v["hist"]["compute_ns"].is_array());
        let back: LoopReport = serde_json::from_value(v.clone()).unwrap();
        // Figures are written with one decimal: the written form round-trips exactly.
        assert_eq!(serde_json::to_value(&back).unwrap(), v);
        assert_eq!(back.hist.compute_ns.len(), 3);
    }

    #[test]
    fn a_report_with_a_missing_field_is_an_error() {
        let mut v = serde_json::to_value(loop_with("ems", &[10_000])).unwrap();
        v.as_object_mut().unwrap().remove("stall_witness");
        let e = serde_json::from_value::<LoopReport>(v).unwrap_err();
        assert!(e.to_string().contains("stall_witness"), "{e}");
        let mut v = serde_json::to_value(loop_with("ems", &[10_000])).unwrap();
        v["hist"].as_object_mut().unwrap().remove("compute_ns");
        assert!(serde_json::from_value::<LoopReport>(v).is_err());
    }

    #[test]
    fn merge_sums_counts_and_adds_histograms() {
        let a = loop_with("plant", &[50_000, 250_000, 300_000]);
        let b = loop_with("ems", &[20_000, 20_000]);
        let t = TimingSummary::merge(&[&a, &b], None, None, 81);
        assert_eq!(t.frames, 5);
        assert_eq!(t.counts.overruns_compute, 2);
        assert_eq!(t.counts.frames_over_budget_corrected, 2);
        assert_eq!(t.compute_us.count, 5);
        assert!(t.compute_us.max_us > 299.0);
        assert_eq!((t.period_us, t.compute_budget_us), (Some(1000), Some(200)));
        assert!(t.reaction_us.is_none() && t.cyclictest_us.is_none());
        assert_eq!(t.loop_named("ems").map(|l| l.frames), Some(2));
        let v = serde_json::to_value(&t).unwrap();
        let back: TimingSummary = serde_json::from_value(v.clone()).unwrap();
        assert_eq!(serde_json::to_value(&back).unwrap(), v);
    }

    #[test]
    fn merge_compares_with_cyclictest_of_the_same_run() {
        let a = loop_with("plant", &[50_000]);
        let mut hist = LatencyHist::new();
        hist.record_n(20_000, 100);
        // Three wake-ups later than the 200 us budget, one just at it.
        hist.record_n(200_000, 1);
        hist.record_n(201_000, 2);
        hist.record_n(3_000_000, 1);
        let ct = CyclictestResult {
            hist,
            threads: 2,
            overflows: 0,
            command: "cyclictest -p81".into(),
        };
        let t = TimingSummary::merge(&[&a], None, Some(&ct), 81);
        assert_eq!(t.cyclictest.as_ref().map(|c| c.priority), Some(81));
        assert!(t.wakeup_lateness_vs_cyclictest.is_some());
        assert_eq!(t.cyclictest_wakeups_over_budget, Some(3));
        let none = TimingSummary::merge(&[&a], None, None, 81);
        assert_eq!(none.cyclictest_wakeups_over_budget, None);
    }
}
