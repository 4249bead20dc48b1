//! The pictures of a run: `power.png` (the paper's Fig. 2), `cabin.png` (Fig. 3, with
//! the no-EMS run in grey), from the one trace schema. [`crate::run_report`] draws them
//! from a run directory's `trace.csv` (and `trace_no_ems.csv`), once per run.

use crate::HarnessError;
use crate::summary::Summary;
use std::path::Path;

/// Writes `power.png` and `cabin.png` of a run into `out`; `base`: the no-EMS run of the
/// same scenario, drawn in grey on `cabin.png` when given.
pub fn run_plots(
    out: &Path,
    s: &Summary,
    trace: &aea_report::Trace,
    base: Option<&aea_report::Trace>,
) -> Result<(), HarnessError> {
    let f = &s.figures;
    let from = s.meta.test_start_s;
    let title = format!(
        "{}: {} strategy, peak {:.1} kW (no EMS {:.1} kW), threshold {} kW",
        s.scenario, s.strategy, f.peak_power_kw, s.peak_power_no_ems_kw, f.threshold_kw
    );
    let fail = |e: aea_report::PlotError| HarnessError::failed(e);
    aea_report::power_png(trace, f.threshold_kw, from, &title, &out.join("power.png"))
        .map_err(fail)?;
    let title = if base.is_some() {
        format!(
            "{}: cabin and ECS (grey: same scenario without EMS)",
            s.scenario
        )
    } else {
        format!("{}: cabin and ECS", s.scenario)
    };
    aea_report::cabin_png(trace, base, from, &title, &out.join("cabin.png")).map_err(fail)
}
