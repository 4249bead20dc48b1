//! `summary.json`: the one summary of every mode (`aea simulate`, `aea run` in lock-step
//! and in real time). The figures of the test phase come unchanged from the one
//! accumulator ([`TestFigures`], flattened into the top level); the comparisons with the
//! no-EMS baseline of the same scenario are computed here, once. Every key, its unit and
//! its definition are listed in `docs/summary.md` (checked by a test).

use plant_emulator::record::stats::TestFigures;
use plant_emulator::record::trace::{self, Row};
use plant_emulator::run::{RunMeta, RunResult};
use serde::{Deserialize, Serialize};

/// The version of the summary's schema: 2 since the second wave (`pipeline`) split the
/// cabin deviations into from-reference and from-no-EMS keys.
pub const SCHEMA_VERSION: u32 = 2;

/// What the rig's recorder received against what was sent (`aea run` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecorderSummary {
    /// Telemetry records the plant published.
    pub telemetry_records_sent: u64,
    /// Telemetry records the recorder wrote to `trace.csv`.
    pub telemetry_records_recorded: u64,
    /// Frames the bus carried (embedded hub only).
    pub can_frames_on_bus: Option<u64>,
    /// Lines of `can.log`.
    pub can_frames_recorded: Option<u64>,
    /// Frames the hub dropped for a client that did not keep up (embedded hub only).
    pub can_client_drops: Option<u64>,
}

/// The plant's CAN counters (`aea run` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CanSummary {
    /// CAN frames the plant's nodes sent.
    pub plant_frames_sent: u64,
    /// Command frames the plant applied.
    pub commands_accepted: u64,
    /// Command frames the plant refused (E2E or decoder).
    pub commands_rejected: u64,
    /// EMS frames due in a lock-step exchange that did not arrive.
    pub ems_frames_missing: u64,
    /// SSPC heartbeat watchdog trips.
    pub watchdog_trips: u64,
    /// Masquerade detections of the plant's command receivers (a second sender).
    pub commands_masquerades_detected: u64,
}

/// A process of the rig that ended during a run (`aea run --keep-going`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeExit {
    /// `hub`, `ems` or `plant`.
    pub process: String,
    /// Its exit status as the OS gave it.
    pub status: String,
    /// Wall time since the run's start, s.
    pub at_s: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Scenario name.
    pub scenario: String,
    /// `simulate`, `lockstep` or `realtime`.
    pub mode: String,
    /// The EMS strategy, or `off` without EMS.
    pub strategy: String,
    /// The run's own figures (solver, init, simulated and wall time, real-time factor).
    #[serde(flatten)]
    pub meta: RunMeta,
    /// The test-phase figures of the one accumulator.
    #[serde(flatten)]
    pub figures: TestFigures,
    /// Peak of the same scenario without EMS, kW.
    pub peak_power_no_ems_kw: f64,
    /// `100 (no-EMS peak - peak) / no-EMS peak`, %.
    pub peak_reduction_pct: f64,
    /// Mean power of the same scenario without EMS, kW.
    pub mean_power_no_ems_kw: f64,
    /// First threshold crossing without EMS, s.
    pub first_threshold_crossing_no_ems_s: Option<f64>,
    /// Largest |cabin temperature - the no-EMS run's| at the same trace times, degC.
    pub cabin_temp_max_dev_from_no_ems_c: Option<f64>,
    /// Largest |cabin pressure - the no-EMS run's| at the same trace times, mbar.
    pub cabin_pressure_max_dev_from_no_ems_mbar: Option<f64>,
    /// Real-time figures (`aea run --mode realtime` only).
    pub timing: Option<aea_rt::report::TimingSummary>,
    /// Recorder counts (`aea run` only).
    pub recorder: Option<RecorderSummary>,
    /// The plant's CAN counters (`aea run` only).
    pub can: Option<CanSummary>,
    /// Processes that ended during the run (`aea run --keep-going`).
    pub node_exits: Vec<NodeExit>,
}

/// Which run a summary is of.
#[derive(Debug, Clone)]
pub struct SummaryContext {
    /// Scenario name.
    pub scenario: String,
    /// `simulate`, `lockstep` or `realtime`.
    pub mode: String,
    /// The EMS strategy, or `off`.
    pub strategy: String,
}

impl Summary {
    /// The summary of a run (its figures, its trace, its own figures) against the no-EMS
    /// baseline of the same scenario, at the same trace times.
    pub fn new(
        ctx: SummaryContext,
        figures: TestFigures,
        trace_rows: &[Row],
        meta: &RunMeta,
        baseline: &RunResult,
    ) -> Self {
        let col = |n: &str| trace::column(n).unwrap_or(0);
        let from = meta.test_start_s;
        let dev = |name: &str| trace::max_deviation(trace_rows, &baseline.trace, col(name), from);
        let b = &baseline.figures;
        Self {
            schema_version: SCHEMA_VERSION,
            scenario: ctx.scenario,
            mode: ctx.mode,
            strategy: ctx.strategy,
            peak_power_no_ems_kw: b.peak_power_kw,
            peak_reduction_pct: 100.0 * (b.peak_power_kw - figures.peak_power_kw) / b.peak_power_kw,
            mean_power_no_ems_kw: b.mean_power_kw,
            first_threshold_crossing_no_ems_s: b.first_threshold_crossing_s,
            cabin_temp_max_dev_from_no_ems_c: dev("cabin_temp_c"),
            cabin_pressure_max_dev_from_no_ems_mbar: dev("cabin_pressure_mbar"),
            figures,
            meta: meta.clone(),
            timing: None,
            recorder: None,
            can: None,
            node_exits: Vec::new(),
        }
    }

    /// The one-screen account of the summary that `aea simulate` and `aea run` print.
    pub fn print(&self, out_dir: &std::path::Path) {
        let f = &self.figures;
        let o = |v: Option<f64>, d: usize| v.map_or("n/a".to_string(), |v| format!("{v:.d$}"));
        println!(
            "{} ({}, strategy {}) -> {}",
            self.scenario,
            self.mode,
            self.strategy,
            out_dir.display()
        );
        println!(
            "  peak power          {:.1} kW at {:.1} s (no EMS {:.1} kW, reduction {:.1} %)",
            f.peak_power_kw, f.peak_time_s, self.peak_power_no_ems_kw, self.peak_reduction_pct
        );
        println!(
            "  mean power          {:.1} kW (no EMS {:.1} kW), threshold {} kW first crossed at {} s (no EMS {} s)",
            f.mean_power_kw,
            self.mean_power_no_ems_kw,
            f.threshold_kw,
            o(f.first_threshold_crossing_s, 1),
            o(self.first_threshold_crossing_no_ems_s, 1)
        );
        println!("  critical loads shed {}", f.critical_loads_shed);
        let env = &f.performance.bus_envelope;
        println!(
            "  bus envelope        {} excursions out of {:.0}-{:.0} V (MIL-STD-704F normal), {} ms in all, longest {} ms, {} ms out of {:.0}-{:.0} V; bus {:.1}..{:.1} V",
            env.excursions,
            env.normal_v.0,
            env.normal_v.1,
            env.outside_normal_ms,
            env.longest_ms,
            env.outside_abnormal_ms,
            env.abnormal_v.0,
            env.abnormal_v.1,
            env.min_v,
            env.max_v
        );
        println!(
            "  ECS power min       {:.1} kW, SSPC switchings {}, ECS mode changes {}",
            f.ecs_power_min_kw, f.sspc_switchings, f.ecs_mode_changes
        );
        println!(
            "  cabin               {:.2} degC / {:.1} mbar from the reference, {} degC / {} mbar from the no-EMS run, {:.1} s outside +-1 degC",
            f.cabin_temp_max_dev_from_ref_c,
            f.cabin_pressure_max_dev_from_ref_mbar,
            o(self.cabin_temp_max_dev_from_no_ems_c, 2),
            o(self.cabin_pressure_max_dev_from_no_ems_mbar, 1),
            f.performance.cabin.time_outside_1c_s
        );
        println!(
            "  real-time factor    {:.1} (wall {:.2} s)",
            self.meta.realtime_factor, self.meta.wall_s
        );
        if let Some(r) = &self.recorder {
            println!(
                "  recorder            {} of {} telemetry records, {} of {} CAN frames",
                r.telemetry_records_recorded,
                r.telemetry_records_sent,
                r.can_frames_recorded
                    .map_or("n/a".into(), |n| n.to_string()),
                r.can_frames_on_bus.map_or("n/a".into(), |n| n.to_string())
            );
        }
        for e in &self.node_exits {
            println!(
                "  node exit           {} at {:.1} s: {}",
                e.process, e.at_s, e.status
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_emulator::record::stats::TestStats;
    use serde_json::Value;
    use std::collections::{BTreeMap, BTreeSet};

    /// The table of docs/summary.md: key -> its row.
    fn documented() -> BTreeMap<String, String> {
        let doc = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/summary.md"
        ))
        .expect("docs/summary.md");
        doc.lines()
            .filter_map(|l| {
                let rest = l.strip_prefix("| `")?;
                let (key, _) = rest.split_once('`')?;
                Some((key.to_string(), l.to_string()))
            })
            .collect()
    }

    /// Every key path of a JSON value; objects documented as a distribution or opaque are
    /// leaves; list elements are `key[]`.
    fn paths(v: &Value, prefix: &str, doc: &BTreeMap<String, String>, out: &mut BTreeSet<String>) {
        let leaf = |p: &str| {
            doc.get(p)
                .is_some_and(|row| row.contains("| distribution |") || row.contains("opaque"))
        };
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    out.insert(p.clone());
                    if !leaf(&p) {
                        paths(v, &p, doc, out);
                    }
                }
            }
            Value::Array(a) => {
                for v in a.iter().filter(|v| v.is_object()) {
                    paths(v, &format!("{prefix}[]"), doc, out);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn docs_summary_md_lists_every_key_and_nothing_else() {
        let figures = TestStats::new(0.0, 100.0).figures();
        let base = RunResult {
            figures: figures.clone(),
            trace: Vec::new(),
            meta: RunMeta::default(),
        };
        let ctx = SummaryContext {
            scenario: "t".into(),
            mode: "realtime".into(),
            strategy: "paper".into(),
        };
        let mut s = Summary::new(ctx, figures, &[], &RunMeta::default(), &base);
        // every optional part filled
        s.meta.cpu_s = Some(1.0);
        s.meta.realtime_factor_cpu = Some(1.0);
        s.meta.trim_residual = Some(1e-9);
        let mut hist = aea_rt::LatencyHist::new();
        hist.record_ns(70_000);
        let ct = aea_rt::cyclictest::CyclictestResult {
            hist,
            threads: 2,
            overflows: 0,
            command: "cyclictest".into(),
        };
        s.timing = Some(aea_rt::report::TimingSummary::merge(
            &[],
            None,
            Some(&ct),
            81,
        ));
        s.recorder = Some(RecorderSummary {
            telemetry_records_sent: 1,
            telemetry_records_recorded: 1,
            can_frames_on_bus: Some(1),
            can_frames_recorded: Some(1),
            can_client_drops: Some(0),
        });
        s.can = Some(CanSummary {
            plant_frames_sent: 1,
            commands_accepted: 1,
            commands_rejected: 0,
            ems_frames_missing: 0,
            watchdog_trips: 0,
            commands_masquerades_detected: 0,
        });
        s.node_exits = vec![NodeExit {
            process: "ems".into(),
            status: "signal: 9".into(),
            at_s: 1.0,
        }];
        let doc = documented();
        let mut got = BTreeSet::new();
        paths(&serde_json::to_value(&s).unwrap(), "", &doc, &mut got);
        let want: BTreeSet<String> = doc.keys().cloned().collect();
        let undocumented: Vec<_> = got.difference(&want).collect();
        let absent: Vec<_> = want.difference(&got).collect();
        assert!(
            undocumented.is_empty(),
            "keys not in docs/summary.md: {undocumented:?}"
        );
        assert!(
            absent.is_empty(),
            "documented keys the summary lacks: {absent:?}"
        );
    }
}
