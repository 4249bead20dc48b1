//! `DIR/report.html` of a study (one self-contained file, pictures inlined) and its PNGs:
//! the Pareto fronts of peak power against each cost the summary reports (cabin
//! deviation, time outside the cabin band, switchings, ECS mode changes, and the
//! `performance` costs where the plant reports them), the sensitivity of each figure to
//! each parameter (Spearman's rank correlation for numbers, the mean per value
//! otherwise), and the table of runs.

use crate::HarnessError;
use crate::html::{self, esc};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// The costs plotted against peak power, where `results.csv` has them (column, label).
const COSTS: &[(&str, &str)] = &[
    (
        "cabin_temp_max_dev_from_ref_c",
        "cabin temperature deviation [degC]",
    ),
    (
        "performance.cabin.time_outside_1c_s",
        "time outside +-1 degC [s]",
    ),
    (
        "performance.ips.ice_max_mm.zone3",
        "ice on de-icing zone 3 [mm]",
    ),
    (
        "performance.ips.parting_below_anti_icing_s",
        "parting strips below anti-icing [s]",
    ),
    ("sspc_switchings", "SSPC switchings"),
    ("ecs_mode_changes", "ECS mode changes"),
];

/// The figures whose sensitivity is tabulated.
const FIGURES: &[&str] = &[
    "peak_power_kw",
    "mean_power_kw",
    "peak_reduction_pct",
    "first_threshold_crossing_s",
    "cabin_temp_max_dev_from_ref_c",
    "performance.cabin.time_outside_1c_s",
    "sspc_switchings",
    "ecs_mode_changes",
    "critical_loads_shed",
];

struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    fn numbers(&self, c: usize) -> Option<Vec<f64>> {
        self.rows.iter().map(|r| r[c].parse::<f64>().ok()).collect()
    }
}

/// The runs no other run beats on both (lower is better), sorted by x.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for q in p {
        if front.last().is_none_or(|l| q.1 < l.1) {
            front.push(q);
        }
    }
    front
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0; // ties share their mean rank
        for k in i..=j {
            r[idx[k]] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (`None` when either side is constant).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// Writes `report.html` and `pareto.png` of the study in `dir` (its `results.csv`);
/// `params` are the parameter columns.
pub fn write(dir: &Path, name: &str, params: &[String]) -> Result<(), HarnessError> {
    let fail = |e: &dyn std::fmt::Display| HarnessError::failed(format!("{}: {e}", dir.display()));
    let mut rd = csv::Reader::from_path(dir.join("results.csv")).map_err(|e| fail(&e))?;
    let header: Vec<String> = rd
        .headers()
        .map_err(|e| fail(&e))?
        .iter()
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<String>> = rd
        .records()
        .map(|r| r.map(|r| r.iter().map(str::to_string).collect()))
        .collect::<Result<_, _>>()
        .map_err(|e| fail(&e))?;
    let t = Table { header, rows };
    let mut page = html::head(name);
    let _ = write!(
        page,
        "<h1>Study {n}</h1><p>{k} runs; parameters: {p}.</p>",
        n = esc(name),
        k = t.rows.len(),
        p = esc(&params.join(", "))
    );
    // Pareto fronts.
    let peak = t.col("peak_power_kw").and_then(|c| t.numbers(c));
    let mut panels = Vec::new();
    if let Some(peak) = &peak {
        for (col, label) in COSTS {
            let Some(y) = t.col(col).and_then(|c| t.numbers(c)) else {
                continue;
            };
            if y.iter().all(|v| *v == y[0]) {
                // the same in every run: said in the table, not worth a picture
                let _ = write!(page, "<p>{}: {} in every run.</p>", esc(label), y[0]);
                continue;
            }
            let pts: Vec<(f64, f64)> = peak.iter().copied().zip(y).collect();
            panels.push(aea_report::ScatterPanel {
                title: format!("peak power vs {label}"),
                x_label: "peak power [kW]".into(),
                y_label: (*label).into(),
                front: pareto_front(&pts),
                points: pts,
            });
        }
    }
    if !panels.is_empty() && !t.rows.is_empty() {
        let png = dir.join("pareto.png");
        aea_report::scatter_png(
            &panels,
            2,
            &format!("{name}: peak power against what shedding cost"),
            &png,
        )
        .map_err(HarnessError::failed)?;
        let img = html::png_img(&png, "Pareto fronts").map_err(|e| fail(&e))?;
        let _ = write!(
            page,
            "<h2>Peak power against the costs (Pareto fronts)</h2>{img}"
        );
    }
    // Sensitivity.
    let _ = write!(
        page,
        "<h2>Sensitivity</h2><p>Spearman's rank correlation of each figure with each numeric parameter (+1: rises with it); for a parameter with named values, the mean figure per value.</p><table><tr><th>figure</th>"
    );
    for p in params {
        let _ = write!(page, "<th>{}</th>", esc(p));
    }
    page.push_str("</tr>");
    for f in FIGURES {
        let Some(y) = t.col(f).and_then(|c| t.numbers(c)) else {
            continue;
        };
        let _ = write!(page, "<tr><th>{}</th>", esc(f));
        for p in params {
            let cell = match t.col(p) {
                None => "-".to_string(),
                Some(c) => match t.numbers(c) {
                    Some(x) => spearman(&x, &y).map_or("const".into(), |r| format!("{r:+.2}")),
                    None => {
                        let mut by: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
                        for (row, v) in t.rows.iter().zip(&y) {
                            let e = by.entry(row[c].as_str()).or_default();
                            e.0 += v;
                            e.1 += 1;
                        }
                        by.iter()
                            .map(|(k, (s, n))| format!("{}: {:.3}", esc(k), s / *n as f64))
                            .collect::<Vec<_>>()
                            .join("<br>")
                    }
                },
            };
            let _ = write!(page, "<td>{cell}</td>");
        }
        page.push_str("</tr>");
    }
    page.push_str("</table>");
    // The runs.
    let shown: Vec<usize> = ["id", "scenario"]
        .iter()
        .map(|s| s.to_string())
        .chain(params.iter().cloned())
        .chain(FIGURES.iter().map(|s| s.to_string()))
        .filter_map(|c| t.col(&c))
        .collect();
    page.push_str("<h2>Runs</h2><p>Every figure of every run is in <code>results.csv</code>; each run's files are in <code>runs/&lt;id&gt;/</code>.</p><table><tr>");
    for c in &shown {
        let _ = write!(page, "<th>{}</th>", esc(&t.header[*c]));
    }
    page.push_str("</tr>");
    for r in &t.rows {
        page.push_str("<tr>");
        for c in &shown {
            let v = &r[*c];
            let v = v.parse::<f64>().map_or(esc(v), |x| html::num(x, 3));
            let _ = write!(page, "<td>{v}</td>");
        }
        page.push_str("</tr>");
    }
    page.push_str("</table>");
    page.push_str(html::END);
    let p = dir.join("report.html");
    std::fs::write(&p, page).map_err(|e| fail(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_keeps_the_undominated_runs() {
        let pts = [
            (1.0, 5.0),
            (2.0, 3.0),
            (3.0, 4.0),
            (4.0, 1.0),
            (2.5, 3.0),
            (5.0, 1.0),
        ];
        assert_eq!(pareto_front(&pts), vec![(1.0, 5.0), (2.0, 3.0), (4.0, 1.0)]);
    }

    #[test]
    fn spearman_of_monotone_and_constant_series() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&x, &[10.0, 20.0, 25.0, 100.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &[4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&x, &[1.0, 1.0, 1.0, 1.0]), None);
    }
}
