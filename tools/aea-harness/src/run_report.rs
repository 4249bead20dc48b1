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
use serde::Deserialize;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The page, in the run directory unless `--out` says otherwise.
pub const REPORT_FILE: &str = "report.html";
/// The no-EMS baseline's trace, beside `trace.csv` (grey on `cabin.png`).
pub const BASELINE_TRACE_FILE: &str = "trace_no_ems.csv";
/// cyclictest's histogram of a real-time run (`aea_rt::cyclictest::CyclictestResult`).
pub const CYCLICTEST_FILE: &str = "cyclictest.json";
/// The fault campaign's results (`hil_tests/campaign.py` `write_table`).
pub const CAMPAIGN_FILE: &str = "fault_campaign.json";

/// The table of `docs/summary.md`, compiled in.
const SUMMARY_DOC: &str = include_str!("../../../docs/summary.md");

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

/// One case of a fault campaign, as `hil_tests/campaign.py` writes it (`Result`).
#[derive(Debug, Clone, Deserialize)]
pub struct CampaignCase {
    /// The case's name.
    pub name: String,
    /// The fault, in words.
    pub what: String,
    /// Injected at, s since the rig's start.
    pub injected: Option<f64>,
    /// Detected at, s.
    pub detected: Option<f64>,
    /// Recovered at, s.
    pub recovered: Option<f64>,
    /// What detects it.
    pub detect_by: String,
    /// The case passed.
    pub passed: bool,
    /// Why not.
    pub errors: Vec<String>,
    /// The fault ended at, s.
    pub fault_end: Option<f64>,
    /// What the mechanism checks measured.
    pub notes: Vec<String>,
}

/// One rig's run of a campaign: the recorder check and the cases.
#[derive(Debug, Clone, Deserialize)]
pub struct CampaignRun {
    /// The recorder check (opaque counts).
    pub recorder: serde_json::Map<String, Value>,
    /// The cases, baseline first.
    pub cases: Vec<CampaignCase>,
}

/// `fault_campaign.json`: the runs by name.
pub type Campaign = BTreeMap<String, CampaignRun>;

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

/// The value at a dotted path (no `[]`).
fn lookup<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

fn dist(v: &Value) -> String {
    let f = |k: &str| {
        v.get(k)
            .and_then(Value::as_f64)
            .map_or("-".into(), |x| num(x, 1))
    };
    format!(
        "p50 {} / p99 {} / p99.9 {} / p99.99 {} / max {} ({} samples)",
        f("p50"),
        f("p99"),
        f("p999"),
        f("p9999"),
        f("max"),
        v.get("count").map_or("-".into(), Value::to_string)
    )
}

fn is_dist(v: &Value) -> bool {
    v.get("p99").is_some() && v.get("count").is_some()
}

/// A value as a cell: numbers rounded, distributions on one line, opaque objects as their
/// fields, lists of objects as a table.
fn cell(v: &Value) -> String {
    match v {
        Value::Null => "n/a".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.as_f64().map_or(n.to_string(), |x| num(x, 3)),
        Value::String(s) => esc(s),
        Value::Array(a) if a.iter().all(|x| !x.is_object()) => {
            let items: Vec<String> = a.iter().map(cell).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Array(a) => {
            let mut cols: Vec<&str> = Vec::new();
            for x in a.iter().filter_map(Value::as_object) {
                for (k, x) in x {
                    if !x.is_array() && !cols.contains(&k.as_str()) {
                        cols.push(k);
                    }
                }
            }
            let at = |x: &Value, c: &str| x.get(c).map_or("-".into(), cell);
            if cols.len() <= 8 {
                let rows: Vec<Vec<String>> = a
                    .iter()
                    .map(|x| cols.iter().map(|c| at(x, c)).collect())
                    .collect();
                return html::table(&cols, &rows);
            }
            // Many fields (each loop's figures): one column per entry, one row per field.
            let names: Vec<String> = a
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    x.get("name")
                        .and_then(Value::as_str)
                        .map_or(i.to_string(), str::to_string)
                })
                .collect();
            let mut header = vec!["field"];
            header.extend(names.iter().map(String::as_str));
            let rows: Vec<Vec<String>> = cols
                .iter()
                .map(|c| {
                    let mut r = vec![format!("<code>{}</code>", esc(c))];
                    r.extend(a.iter().map(|x| at(x, c)));
                    r
                })
                .collect();
            html::table(&header, &rows)
        }
        Value::Object(_) if is_dist(v) => dist(v),
        Value::Object(m) => m
            .iter()
            .map(|(k, x)| format!("{}: {}", esc(k), cell(x)))
            .collect::<Vec<_>>()
            .join("<br>"),
    }
}

/// The rows of one section: every documented key under `prefixes` that the summary has
/// (a child of a `null` object is not there), in the document's order.
fn section(v: &Value, docs: &[KeyDoc], keep: impl Fn(&str) -> bool) -> String {
    let mut t = String::from(
        "<table><tr><th class=\"l\">key</th><th>value</th><th class=\"l\">unit</th><th class=\"l\">definition</th></tr>",
    );
    for d in docs.iter().filter(|d| keep(d.key) && !d.key.contains("[]")) {
        let Some(x) = lookup(v, d.key) else {
            continue;
        };
        let opaque = d.definition.contains("opaque");
        // A table (a list of objects, an opaque object) goes on a row of its own, full width.
        let (value, below) = match x {
            Value::Object(_) if !opaque && !is_dist(x) => (String::new(), None),
            Value::Array(a) if a.iter().any(Value::is_object) => {
                (format!("{} entries", a.len()), Some(list(d.key, a, docs)))
            }
            Value::Array(a)
                if a.is_empty()
                    && docs
                        .iter()
                        .any(|f| f.key.starts_with(&format!("{}[].", d.key))) =>
            {
                ("none".into(), None)
            }
            Value::Object(_) if opaque => ("see below".into(), Some(cell(x))),
            _ => (cell(x), None),
        };
        let class = if matches!(x, Value::Object(_)) && value.is_empty() {
            " class=\"obj\""
        } else {
            ""
        };
        let _ = write!(
            t,
            "<tr{class} data-key=\"{k}\" data-unit=\"{u}\"><td class=\"l\"><code>{k}</code></td><td>{value}</td><td class=\"u\">{u}</td><td class=\"def\">{def}</td></tr>",
            k = esc(d.key),
            u = esc(d.unit),
            def = md(d.definition)
        );
        if let Some(b) = below {
            let _ = write!(t, "<tr><td class=\"l\" colspan=\"4\">{b}</td></tr>");
        }
    }
    t.push_str("</table>");
    t
}

/// Markdown's `code` spans as HTML, the rest escaped.
fn md(s: &str) -> String {
    esc(s)
        .split('`')
        .enumerate()
        .map(|(i, part)| {
            if i % 2 == 1 {
                format!("<code>{part}</code>")
            } else {
                part.to_string()
            }
        })
        .collect()
}

/// A list key's value: a table whose columns are its documented `key[].field`s (each
/// with its unit), or a plain list.
fn list(key: &str, a: &[Value], docs: &[KeyDoc]) -> String {
    let prefix = format!("{key}[].");
    let fields: Vec<&KeyDoc> = docs.iter().filter(|d| d.key.starts_with(&prefix)).collect();
    if fields.is_empty() {
        return cell(&Value::Array(a.to_vec()));
    }
    let mut t = String::from("<table><tr>");
    for f in &fields {
        let _ = write!(
            t,
            "<th data-key=\"{k}\" data-unit=\"{u}\" title=\"{k}\">{n} [{u}]</th>",
            k = esc(f.key),
            u = esc(f.unit),
            n = esc(&f.key[prefix.len()..])
        );
    }
    t.push_str("</tr>");
    for x in a {
        t.push_str("<tr>");
        for f in &fields {
            let _ = write!(
                t,
                "<td>{}</td>",
                x.get(&f.key[prefix.len()..]).map_or("-".into(), cell)
            );
        }
        t.push_str("</tr>");
    }
    t.push_str("</table>");
    t
}

/// Every key path of the summary that `docs/summary.md` does not list (shown apart, so a
/// key the document lacks is seen, not dropped).
fn undocumented(v: &Value, docs: &[KeyDoc]) -> Vec<(String, String)> {
    fn walk(v: &Value, p: &str, known: &BTreeSet<&str>, out: &mut Vec<(String, String)>) {
        match v {
            Value::Object(m) if !is_dist(v) => {
                for (k, x) in m {
                    let q = if p.is_empty() {
                        k.clone()
                    } else {
                        format!("{p}.{k}")
                    };
                    if !known.contains(q.as_str()) {
                        out.push((q.clone(), cell(x)));
                    } else if !known.contains(format!("{q}#opaque").as_str()) {
                        walk(x, &q, known, out);
                    }
                }
            }
            Value::Array(a) => {
                for x in a.iter().filter(|x| x.is_object()).take(1) {
                    walk(x, &format!("{p}[]"), known, out);
                }
            }
            _ => {}
        }
    }
    let opaque: Vec<String> = docs
        .iter()
        .filter(|d| d.definition.contains("opaque") || d.unit == "distribution")
        .map(|d| format!("{}#opaque", d.key))
        .collect();
    let known: BTreeSet<&str> = docs
        .iter()
        .map(|d| d.key)
        .chain(opaque.iter().map(String::as_str))
        .collect();
    let mut out = Vec::new();
    walk(v, "", &known, &mut out);
    out
}

fn campaign_html(c: &Campaign) -> String {
    let mut h = String::new();
    let f = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.3}"));
    let ms = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:.0}", 1000.0 * (b - a)),
        _ => "-".into(),
    };
    for (run, r) in c {
        let passed = r.cases.iter().filter(|c| c.passed).count();
        let _ = write!(
            h,
            "<h3>{}</h3><p data-campaign-run=\"{}\">{passed} of {} cases passed. Times in s since the rig's start (wall clock); detect ms: injection to detection; fault ms: how long the fault lasted; recover ms: the fault's end to the recovery.</p><p>recorder: {}</p>",
            esc(run),
            esc(run),
            r.cases.len(),
            cell(&Value::Object(r.recorder.clone())).replace("<br>", "; ")
        );
        let rows: Vec<Vec<String>> = r
            .cases
            .iter()
            .map(|c| {
                let verdict = if c.passed {
                    "<span class=\"pass\">PASS</span>".to_string()
                } else {
                    format!(
                        "<span class=\"fail\">FAIL</span>: {}",
                        esc(&c.errors.join("; "))
                    )
                };
                vec![
                    format!("<code>{}</code>", esc(&c.name)),
                    esc(&c.what),
                    f(c.injected),
                    f(c.detected),
                    f(c.recovered),
                    ms(c.injected, c.detected),
                    ms(c.injected, c.fault_end),
                    ms(c.fault_end, c.recovered),
                    esc(&c.detect_by),
                    if c.notes.is_empty() {
                        "-".into()
                    } else {
                        esc(&c.notes.join("; "))
                    },
                    verdict,
                ]
            })
            .collect();
        h.push_str(&html::table(
            &[
                "case",
                "fault",
                "injected at",
                "detected at",
                "recovered at",
                "detect ms",
                "fault ms",
                "recover ms",
                "detected by",
                "seen",
                "pass",
            ],
            &rows,
        ));
    }
    h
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
