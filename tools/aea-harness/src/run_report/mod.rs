//! `RUN_DIR/report.html` of any run directory (`aea simulate`, `aea run` in lock-step or
//! real time, a fault campaign's rig): the plots drawn again from the directory's files
//! (`power.png`, `cabin.png` from `trace.csv` and `trace_no_ems.csv`; `timing.png` from
//! `plant.json`, `ems.json` and `cyclictest.json` when the run has timing), then one
//! self-contained page: the summary's figures with their units and definitions (from the
//! table of `docs/summary.md`, compiled in, so the page and the document cannot drift),
//! the plots inlined, the `performance` costs, the real-time figures, and, where the
//! directory holds `fault_campaign.json` (`hil_tests/campaign.py`), the campaign's table.
//!
//! A missing or unreadable `summary.json` or `trace.csv` is bad input naming the file.
//!
//! ```no_run
//! # fn main() -> Result<(), aea_harness::HarnessError> {
//! let page = aea_harness::run_report::write("runs/paper".as_ref(), None)?;
//! assert!(page.ends_with("report.html"));
//! # Ok(()) }
//! ```

use crate::HarnessError;
use crate::html::{self, esc, num};
use crate::report::{EmsReport, PlantReport, read_json};
use crate::summary::Summary;
use serde_json::Value;
use std::fmt::Write;
use std::path::{Path, PathBuf};

mod campaign;
mod tables;

use campaign::campaign_html;
pub use campaign::{Campaign, CampaignCase, CampaignRun};
use tables::{section, undocumented};

/// The page, in the run directory unless `--out` says otherwise.
pub const REPORT_FILE: &str = "report.html";
/// The no-EMS baseline's trace, beside `trace.csv` (grey on `cabin.png`).
pub const BASELINE_TRACE_FILE: &str = "trace_no_ems.csv";
/// cyclictest's histogram of a real-time run (`aea_rt::cyclictest::CyclictestResult`).
pub const CYCLICTEST_FILE: &str = "cyclictest.json";
/// The fault campaign's results (`hil_tests/campaign.py` `write_table`).
pub const CAMPAIGN_FILE: &str = "fault_campaign.json";

/// The table of `docs/summary.md`, compiled in.
const SUMMARY_DOC: &str = include_str!("../../../../docs/summary.md");

/// One row of `docs/summary.md`'s table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyDoc {
    /// The key's path (`performance.cabin.time_outside_1c_s`, `systems[].peak_kw`).
    pub key: &'static str,
    /// Its unit (`kW`, `-`, `distribution`, `object`, ...).
    pub unit: &'static str,
    /// Its definition (markdown as written).
    pub definition: &'static str,
}

/// Every row of `docs/summary.md`'s table, in its order.
pub fn summary_keys() -> Vec<KeyDoc> {
    SUMMARY_DOC
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("| `")?;
            let (key, rest) = rest.split_once('`')?;
            let rest = rest.strip_prefix(" | ")?;
            let (unit, def) = rest.split_once(" | ")?;
            Some(KeyDoc {
                key,
                unit: unit.trim(),
                definition: def.trim_end().trim_end_matches('|').trim_end(),
            })
        })
        .collect()
}

/// A trace file read back: its header and its rows.
#[derive(Debug, Clone)]
pub struct TraceFile {
    /// Column names, units in them, `t_s` first.
    pub columns: Vec<String>,
    /// Rows, each as long as `columns`.
    pub rows: Vec<Vec<f32>>,
}

impl TraceFile {
    /// The column names as `aea_report::Trace` takes them.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(String::as_str).collect()
    }
}

/// Reads a `trace.csv`; anything but a header starting with `t_s` over rows of numbers
/// is bad input naming the file and the line.
pub fn read_trace(path: &Path) -> Result<TraceFile, HarnessError> {
    let bad = |m: String| HarnessError::bad_input(format!("{}: {m}", path.display()));
    let mut rd = csv::Reader::from_path(path)
        .map_err(|e| bad(format!("cannot read ({e}): expected the run's trace")))?;
    let columns: Vec<String> = rd
        .headers()
        .map_err(|e| bad(format!("header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if columns.first().map(String::as_str) != Some("t_s") {
        return Err(bad(
            "header: expected the trace's columns, `t_s` first".into()
        ));
    }
    let mut rows = Vec::new();
    for (i, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| bad(format!("line {}: {e}", i + 2)))?;
        let row: Result<Vec<f32>, _> = rec.iter().map(str::parse::<f32>).collect();
        rows.push(row.map_err(|e| bad(format!("line {}: expected numbers ({e})", i + 2)))?);
    }
    if rows.is_empty() {
        return Err(bad("no rows: expected the run's trace".into()));
    }
    Ok(TraceFile { columns, rows })
}

/// Reads a `summary.json`, typed (a missing or renamed key is an error) and as JSON (for
/// the page's tables, in the document's order).
pub fn read_summary(path: &Path) -> Result<(Summary, Value), HarnessError> {
    let bad = |m: String| HarnessError::bad_input(format!("{}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| {
        bad(format!(
            "cannot read ({e}): expected the run's summary (aea simulate and aea run write it)"
        ))
    })?;
    let s: Summary = serde_json::from_str(&text).map_err(|e| {
        bad(format!(
            "not a summary of schema {}: {e}",
            crate::summary::SCHEMA_VERSION
        ))
    })?;
    let v: Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    Ok((s, v))
}

fn bad_input(e: HarnessError) -> HarnessError {
    HarnessError::bad_input(e)
}

/// Draws the plots of the run in `dir` and writes its page (`dir/report.html`, or
/// `out`); returns the page's path.
pub fn write(dir: &Path, out: Option<&Path>) -> Result<PathBuf, HarnessError> {
    let (summary, v) = read_summary(&dir.join("summary.json"))?;
    let trace = read_trace(&dir.join("trace.csv"))?;
    let bp = dir.join(BASELINE_TRACE_FILE);
    let base = if bp.exists() {
        Some(read_trace(&bp)?)
    } else {
        None
    };
    let (tc, bc) = (trace.names(), base.as_ref().map(TraceFile::names));
    let t = aea_report::Trace {
        columns: &tc,
        rows: &trace.rows,
    };
    let b = base
        .as_ref()
        .zip(bc.as_ref())
        .map(|(b, c)| aea_report::Trace {
            columns: c,
            rows: &b.rows,
        });
    crate::plots::run_plots(dir, &summary, &t, b.as_ref())?;
    let mut plots = vec![
        (
            "power.png",
            "Power (the paper's Fig. 2): total power against the threshold, the requests and their supply voltages",
        ),
        (
            "cabin.png",
            if base.is_some() {
                "Cabin and ECS (the paper's Fig. 3), grey: the same scenario without EMS"
            } else {
                "Cabin and ECS (the paper's Fig. 3); no trace_no_ems.csv in the directory, so no no-EMS run in grey"
            },
        ),
    ];
    if summary.timing.is_some() {
        let plant: PlantReport =
            read_json(&dir.join("plant.json"), "the plant's report").map_err(bad_input)?;
        let ep = dir.join("ems.json");
        let ems: Option<EmsReport> = if ep.exists() {
            Some(read_json(&ep, "the EMS's report").map_err(bad_input)?)
        } else {
            None // test equipment left the EMS down at the end
        };
        let cp = dir.join(CYCLICTEST_FILE);
        let ct: Option<aea_rt::cyclictest::CyclictestResult> = if cp.exists() {
            Some(read_json(&cp, "cyclictest's histogram").map_err(bad_input)?)
        } else {
            None
        };
        crate::timing::RtReports::of(&plant, ems.as_ref())
            .map_err(bad_input)?
            .plot(dir, ct.as_ref())?;
        plots.push((
            "timing.png",
            "Timing: wake-up lateness against cyclictest of the same run, frame compute, reaction",
        ));
    }
    let cp = dir.join(CAMPAIGN_FILE);
    let campaign: Option<Campaign> = if cp.exists() {
        Some(read_json(&cp, "the fault campaign's results").map_err(bad_input)?)
    } else {
        None
    };
    let page = render(dir, &summary, &v, &plots, campaign.as_ref())?;
    let path = out.map_or_else(|| dir.join(REPORT_FILE), Path::to_path_buf);
    std::fs::write(&path, page)
        .map_err(|e| HarnessError::failed(format!("{}: cannot write: {e}", path.display())))?;
    Ok(path)
}

fn render(
    dir: &Path,
    s: &Summary,
    v: &Value,
    plots: &[(&str, &str)],
    campaign: Option<&Campaign>,
) -> Result<String, HarnessError> {
    let docs = summary_keys();
    let f = &s.figures;
    let o = |x: Option<f64>, d: usize| x.map_or("never".to_string(), |x| format!("{x:.d$} s"));
    let mut p = html::head(&format!("{}: {} run report", s.scenario, s.mode));
    let _ = write!(
        p,
        "<h1>{sc}: {mode} run, strategy {st}</h1><p>Run directory <code>{dir}</code>, report by <code>aea report</code>. Test phase {t0:.1} to {t1:.1} s ({init} init, {solver} solver), real-time factor {rtf:.1}.</p>\
<p><b>Peak power {pk:.1} kW</b> at {pt:.1} s (no EMS {pn:.1} kW: {red:.1} % reduction); mean {mean:.1} kW; threshold {th} kW, first crossed {fc} (no EMS {fcn}); critical loads shed <b>{cls}</b> (must be 0); cabin within {ct:.2} degC and {cp:.1} mbar of its references.</p>",
        sc = esc(&s.scenario),
        mode = esc(&s.mode),
        st = esc(&s.strategy),
        dir = esc(&dir.display().to_string()),
        t0 = s.meta.test_start_s,
        t1 = s.meta.test_end_s,
        init = esc(v.get("init").and_then(Value::as_str).unwrap_or("?")),
        solver = esc(&s.meta.solver),
        rtf = s.meta.realtime_factor,
        pk = f.peak_power_kw,
        pt = f.peak_time_s,
        pn = s.peak_power_no_ems_kw,
        red = s.peak_reduction_pct,
        mean = f.mean_power_kw,
        th = num(f.threshold_kw, 1),
        fc = o(f.first_threshold_crossing_s, 1),
        fcn = o(s.first_threshold_crossing_no_ems_s, 1),
        cls = f.critical_loads_shed,
        ct = f.cabin_temp_max_dev_from_ref_c,
        cp = f.cabin_pressure_max_dev_from_ref_mbar,
    );
    if let Some(t) = &s.timing {
        let ct = t.cyclictest_us.map_or(String::new(), |d| {
            format!(" (cyclictest of the same run: p99 {:.0} us)", d.p99_us)
        });
        let _ = write!(
            p,
            "<p><b>Real time</b>: {} frames of both loops, {} compute overruns (over the {} us budget), {} deadline overruns caused by the OS; wake-up lateness p99 {:.0} us, max {:.0} us{ct}; compute p99 {:.0} us (CPU time).</p>",
            t.frames,
            t.counts.overruns_compute,
            t.compute_budget_us
                .map_or("per-loop".into(), |b| b.to_string()),
            t.counts.overruns_late_wakeup,
            t.wakeup_lateness_us.p99_us,
            t.wakeup_lateness_us.max_us,
            t.compute_us.p99_us,
        );
    }
    if let Some(c) = campaign {
        let (n, ok) = c.values().fold((0, 0), |(n, ok), r| {
            (
                n + r.cases.len(),
                ok + r.cases.iter().filter(|c| c.passed).count(),
            )
        });
        let _ = write!(
            p,
            "<p><b>Fault campaign: {ok} of {n} cases passed</b> (table below).</p>"
        );
    }
    p.push_str("<h2>Plots</h2>");
    p.push_str("<div class=\"plots\">");
    for (file, caption) in plots {
        let img = html::png_img(&dir.join(file), file)
            .map_err(|e| HarnessError::failed(format!("{}: {e}", dir.join(file).display())))?;
        let _ = write!(
            p,
            "<figure>{img}<figcaption><code>{}</code>: {}</figcaption></figure>",
            esc(file),
            esc(caption)
        );
    }
    p.push_str("</div>");
    let under = |k: &str, root: &str| k == root || k.starts_with(&format!("{root}."));
    let rig = |k: &str| {
        ["recorder", "can", "node_exits"]
            .iter()
            .any(|r| under(k, r))
    };
    p.push_str("<h2>Figures</h2><p>Every key of <code>summary.json</code> with its unit and definition (<code>docs/summary.md</code>); <code>n/a</code>: <code>null</code>, not measured in this mode.</p>");
    p.push_str(&section(v, &docs, |k| {
        !under(k, "performance") && !under(k, "timing") && !rig(k)
    }));
    p.push_str("<h2>Performance costs</h2><p>Each system's compliance over the test phase: cabin, bus envelope (MIL-STD-704F), ice protection, flight controls.</p>");
    p.push_str(&section(v, &docs, |k| under(k, "performance")));
    p.push_str("<h2>Timing</h2>");
    if s.timing.is_none() {
        let _ = write!(
            p,
            "<p>No real-time figures: a {} run is not paced by the wall clock (<code>aea run --mode realtime</code> measures them).</p>",
            esc(&s.mode)
        );
    } else {
        p.push_str("<p>The real-time figures (<code>docs/realtime.md</code>): both loops merged, each loop alone, the reaction measurement, cyclictest of the same run.</p>");
    }
    p.push_str(&section(v, &docs, |k| under(k, "timing")));
    p.push_str("<h2>Rig: recorder, CAN, node exits</h2>");
    p.push_str(&section(v, &docs, rig));
    let extra = undocumented(v, &docs);
    if !extra.is_empty() {
        p.push_str("<h2>Keys not in docs/summary.md</h2>");
        let rows: Vec<Vec<String>> = extra
            .into_iter()
            .map(|(k, x)| vec![format!("<code>{}</code>", esc(&k)), x])
            .collect();
        p.push_str(&html::table(&["key", "value"], &rows));
    }
    if let Some(c) = campaign {
        p.push_str("<h2>Fault campaign</h2>");
        p.push_str(&campaign_html(c));
    }
    p.push_str(html::END);
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compiled_in_table_has_every_key_with_a_unit() {
        let k = summary_keys();
        assert!(k.len() > 100, "{} rows", k.len());
        let find = |key: &str| k.iter().find(|d| d.key == key).copied();
        assert_eq!(find("peak_power_kw").map(|d| d.unit), Some("kW"));
        assert_eq!(
            find("performance.bus_envelope.outside_normal_ms").map(|d| d.unit),
            Some("ms")
        );
        assert_eq!(
            find("timing.compute_us").map(|d| d.unit),
            Some("distribution")
        );
        assert!(
            k.iter()
                .all(|d| !d.unit.is_empty() && !d.definition.is_empty())
        );
    }

    #[test]
    fn a_missing_summary_or_trace_is_bad_input_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("aea-run-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = write(&dir, None).unwrap_err();
        assert!(
            matches!(&e, HarnessError::BadInput(m) if m.contains("summary.json")),
            "{e}"
        );
        std::fs::write(dir.join("trace.csv"), "t_s,x\n1,zz\n").unwrap();
        let e = read_trace(&dir.join("trace.csv")).unwrap_err();
        assert!(
            matches!(&e, HarnessError::BadInput(m) if m.contains("trace.csv: line 2")),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
