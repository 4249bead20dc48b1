//! A fault campaign's results (`fault_campaign.json`, as `hil_tests/campaign.py`
//! `write_table` leaves them in a rig's run directory) and their table on the page.

use crate::html::{self, esc};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write;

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

/// The campaign's tables, one per rig run, as `write_table`'s markdown has them.
pub(super) fn campaign_html(c: &Campaign) -> String {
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
            super::tables::cell(&Value::Object(r.recorder.clone())).replace("<br>", "; ")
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
