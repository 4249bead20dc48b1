//! The `timing` object of a real-time run (`aea_rt::report::TimingSummary`: both loops'
//! typed reports merged, the plant's reaction measurement, cyclictest's distribution
//! from the same run and our wake-up lateness against it), its printout, and
//! `timing.png`.

use crate::HarnessError;
use crate::report::{EmsReport, PlantReport};
use aea_rt::cyclictest::CyclictestResult;
use aea_rt::report::{LoopReport, ReactionReport, TimingSummary};
use std::path::Path;

/// The reports a real-time run's timing is made of; a missing one is an error naming it.
pub struct RtReports<'a> {
    /// The plant's loop.
    pub plant: &'a LoopReport,
    /// The EMS's loop (`None` when test equipment left the EMS down at the end).
    pub ems: Option<&'a LoopReport>,
    /// The plant's reaction measurement.
    pub reaction: &'a ReactionReport,
}

impl<'a> RtReports<'a> {
    /// Takes the timing parts of the processes' reports.
    pub fn of(plant: &'a PlantReport, ems: Option<&'a EmsReport>) -> Result<Self, HarnessError> {
        let missing = |what: &str| HarnessError::failed(format!("{what}: no real-time report"));
        Ok(Self {
            plant: plant
                .timing
                .as_ref()
                .ok_or_else(|| missing("plant.json `timing`"))?,
            reaction: plant
                .reaction
                .as_ref()
                .ok_or_else(|| missing("plant.json `reaction`"))?,
            ems: match ems {
                Some(e) => Some(
                    e.timing
                        .as_ref()
                        .ok_or_else(|| missing("ems.json `timing`"))?,
                ),
                None => None,
            },
        })
    }

    /// The summary's `timing` object.
    pub fn summary(&self, ct: Option<&CyclictestResult>, ct_priority: u8) -> TimingSummary {
        let mut loops = vec![self.plant];
        loops.extend(self.ems);
        TimingSummary::merge(&loops, Some(self.reaction), ct, ct_priority)
    }

    /// `timing.png`: wake-up lateness (ours and cyclictest's), compute, reaction.
    pub fn plot(&self, out: &Path, ct: Option<&CyclictestResult>) -> Result<(), HarnessError> {
        use aea_report::{Distribution, TimingPanel};
        let dist = |label: &str, h: &aea_rt::LatencyHist, x_max: f64| {
            let d = h.dist();
            Distribution {
                label: format!(
                    "{label}: p50 {:.0}, p99 {:.0}, p99.9 {:.0}, p99.99 {:.0}, max {:.0} us ({} samples)",
                    d.p50_us, d.p99_us, d.p999_us, d.p9999_us, d.max_us, d.count
                ),
                bins: h.bins(x_max, 200),
            }
        };
        let (p, rh) = (&self.plant.hist, &self.reaction.hist);
        let mut late = vec![dist("plant loop", &p.wakeup_lateness_ns, 2000.0)];
        let mut compute = vec![
            dist("plant, CPU raw", &p.compute_ns, 1000.0),
            dist("plant, CPU corrected", &p.compute_corrected_ns, 1000.0),
        ];
        if let Some(e) = self.ems {
            late.push(dist("EMS loop", &e.hist.wakeup_lateness_ns, 2000.0));
            compute.push(dist("EMS, CPU raw", &e.hist.compute_ns, 1000.0));
        }
        compute.push(dist("plant, wall", &p.compute_wall_ns, 1000.0));
        if let Some(c) = ct {
            late.push(dist("cyclictest, same run", &c.hist, 2000.0));
        }
        let sched = match self.plant.figures.setup.priority {
            Some(prio) if self.plant.figures.setup.fifo => format!("SCHED_FIFO {prio}"),
            _ => "normal scheduler".to_string(),
        };
        let panels = [
            TimingPanel {
                title: format!("Wake-up lateness (1 ms frames, plant loop under {sched})"),
                x_max_us: 2000.0,
                series: late,
            },
            TimingPanel {
                title: "Frame compute (CPU time raw and less witnessed stalls; wall clock)".into(),
                x_max_us: 1000.0,
                series: compute,
            },
            TimingPanel {
                title: "Reaction: overload frame / EMS decision / every batch -> command received"
                    .into(),
                x_max_us: 50_000.0,
                series: vec![
                    dist("from the physical event", &rh.reaction_ns, 50_000.0),
                    dist(
                        "from the EMS's decision",
                        &rh.reaction_decision_ns,
                        50_000.0,
                    ),
                    dist("every batch", &rh.reaction_batch_ns, 50_000.0),
                ],
            },
        ];
        aea_report::timing_png(
            &panels,
            "aea run --mode realtime: timing",
            &out.join("timing.png"),
        )
        .map_err(HarnessError::failed)
    }
}

/// Prints the timing lines of a real-time run's summary.
pub fn print(t: &TimingSummary) {
    let d = |v: &aea_rt::Dist| {
        format!(
            "p50 {:.1} p99 {:.1} p99.9 {:.1} p99.99 {:.1} max {:.1}",
            v.p50_us, v.p99_us, v.p999_us, v.p9999_us, v.max_us
        )
    };
    let od = |v: &Option<aea_rt::Dist>| v.as_ref().map_or("n/a".to_string(), d);
    let o = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    println!(
        "  compute overruns    {} (frames over the {} us budget: {} raw, {} corrected) of {} frames",
        t.counts.overruns_compute,
        t.compute_budget_us
            .map_or("per-loop".to_string(), |b| b.to_string()),
        t.counts.frames_over_budget_raw,
        t.counts.frames_over_budget_corrected,
        t.frames
    );
    println!(
        "  deadline overruns   {} by the OS (late wake-up, preemption, or a machine stall the witness saw: {}), {} in a compute overrun's backlog",
        t.counts.overruns_late_wakeup, t.counts.overruns_stalled, t.counts.overruns_compute_backlog
    );
    println!("  wake-up lateness us {}", d(&t.wakeup_lateness_us));
    println!("  cyclictest us       {}", od(&t.cyclictest_us));
    if let Some(n) = t.cyclictest_wakeups_over_budget {
        println!("  cyclictest wake-ups later than the budget: {n}");
    }
    println!("  compute us (raw)    {}", d(&t.compute_us));
    println!("  compute us (corr.)  {}", d(&t.compute_corrected_us));
    println!("  compute us (wall)   {}", d(&t.compute_wall_us));
    println!("  reaction us (event) {}", od(&t.reaction_us));
    println!("  reaction us (dec.)  {}", od(&t.reaction_decision_us));
    println!(
        "  batches unmatched   {}",
        t.batches_unmatched
            .map_or("n/a".to_string(), |n| n.to_string())
    );
    let r = t.wakeup_lateness_vs_cyclictest;
    println!(
        "  lateness / cyclictest p99 {} p99.9 {}",
        o(r.and_then(|r| r.p99_ratio)),
        o(r.and_then(|r| r.p999_ratio))
    );
}
