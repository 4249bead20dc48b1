//! `aea report` on a simulate directory: one self-contained page (no external reference,
//! every picture a `data:` PNG that decodes), every key of `summary.json` on it with the
//! unit `docs/summary.md` gives it, a fault campaign's table when the directory has one,
//! and bad input (a missing or broken summary, a broken campaign file) named.

use aea_harness::HarnessError;
use aea_harness::run_report::{self, CAMPAIGN_FILE, summary_keys};
use aea_harness::simulate::{SimulateOptions, simulate};
use base64::Engine;
use plant_emulator::run::{Init, RunOptions};
use plant_emulator::scenario::Scenario;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn simulate_dir(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scen = Scenario::load(root.join("scenarios/paper.toml")).expect("paper.toml");
    let opts = SimulateOptions {
        run: RunOptions {
            init: Init::Trim,
            until_s: Some(185.0),
            ..RunOptions::default()
        },
        ems: true,
        strategy: None,
        plant_fmu: None,
    };
    let sim = simulate(&scen, &opts).expect("simulate");
    let dir = std::env::temp_dir().join(format!("aea-run-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    aea_harness::simulate::write(&dir, &sim).expect("write");
    dir
}

/// Every `attr="..."` value on the page, in order.
fn attrs<'a>(page: &'a str, attr: &str) -> Vec<&'a str> {
    let pat = format!("{attr}=\"");
    page.match_indices(&pat)
        .map(|(i, _)| {
            let rest = &page[i + pat.len()..];
            &rest[..rest.find('"').expect("closed attribute")]
        })
        .collect()
}

/// Every key path of the summary (objects the document calls a distribution or opaque
/// are leaves; list entries are `key[]`), as `hil_tests/test_summary_doc.py` walks it.
fn paths(v: &Value, prefix: &str, leaf: &dyn Fn(&str) -> bool, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                out.push(p.clone());
                if !leaf(&p) {
                    paths(x, &p, leaf, out);
                }
            }
        }
        Value::Array(a) => {
            for x in a.iter().filter(|x| x.is_object()) {
                paths(x, &format!("{prefix}[]"), leaf, out);
            }
        }
        _ => {}
    }
}

#[test]
fn a_simulate_directory_gets_one_self_contained_page_with_every_key_and_its_unit() {
    let dir = simulate_dir("sim");
    let page_path = run_report::write(&dir, None).expect("report");
    assert_eq!(page_path, dir.join("report.html"));
    let page = std::fs::read_to_string(&page_path).unwrap();

    // Self-contained: no link out, every source a data: URI of a PNG that decodes.
    assert!(
        !page.contains("http:") && !page.contains("https:"),
        "a link out"
    );
    assert!(!page.contains("<link") && !page.contains("<script"));
    let srcs = attrs(&page, "src");
    assert_eq!(
        srcs.len(),
        2,
        "power.png and cabin.png (no timing in simulate)"
    );
    for src in srcs {
        let b64 = src
            .strip_prefix("data:image/png;base64,")
            .unwrap_or_else(|| panic!("not an inlined PNG: {}", &src[..src.len().min(40)]));
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .expect("base64");
        let mut rd = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .expect("a PNG header");
        let mut buf = vec![0; rd.output_buffer_size()];
        let info = rd.next_frame(&mut buf).expect("a PNG frame");
        assert!(info.width >= 800 && info.height >= 400, "{info:?}");
        assert!(buf.iter().any(|b| *b != buf[0]), "a blank picture");
    }
    for f in ["power.png", "cabin.png"] {
        assert!(dir.join(f).metadata().unwrap().len() > 10_000, "{f}");
    }

    // Every key of summary.json, with the unit of docs/summary.md, shown beside it.
    let docs: BTreeMap<&str, &str> = summary_keys().iter().map(|d| (d.key, d.unit)).collect();
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let leaf = |p: &str| {
        summary_keys()
            .iter()
            .any(|d| d.key == p && (d.unit == "distribution" || d.definition.contains("opaque")))
    };
    let mut keys = Vec::new();
    paths(&summary, "", &leaf, &mut keys);
    assert!(keys.len() > 60, "{} keys", keys.len());
    let shown: BTreeMap<&str, &str> = attrs(&page, "data-key")
        .into_iter()
        .zip(attrs(&page, "data-unit"))
        .collect();
    for k in &keys {
        let unit = docs
            .get(k.as_str())
            .unwrap_or_else(|| panic!("{k} not in docs/summary.md"));
        assert_eq!(
            shown.get(k.as_str()),
            Some(unit),
            "{k} on the page with its unit"
        );
    }
    let f = |k: &str| summary[k].as_f64().unwrap();
    assert!(page.contains(&format!("<b>Peak power {:.1} kW</b>", f("peak_power_kw"))));
    assert!(page.contains("No real-time figures: a simulate run"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_campaign_directory_gets_its_table_and_bad_input_is_named() {
    let dir = simulate_dir("campaign");
    let case = |name: &str, passed: bool, errors: &[&str]| {
        serde_json::json!({"name": name, "what": format!("{name} fault"), "injected": 2.0,
            "detected": 2.125, "recovered": 3.5, "detect_by": "EMS_Status.DegradedGen",
            "passed": passed, "errors": errors, "end": 4.0, "fault_end": 3.0, "notes": []})
    };
    let campaign = serde_json::json!({"run_a": {"recorder": {"can_log_lines": 10, "hub_frames": 10},
        "cases": [case("baseline", true, &[]), case("gen_fail", false, &["not detected"])]}});
    std::fs::write(dir.join(CAMPAIGN_FILE), campaign.to_string()).unwrap();
    // --out: the page elsewhere, the plots in the run directory
    let elsewhere = dir.join("elsewhere.html");
    assert_eq!(
        run_report::write(&dir, Some(&elsewhere)).unwrap(),
        elsewhere
    );
    assert!(!dir.join("report.html").exists() && dir.join("power.png").exists());
    let page = std::fs::read_to_string(&elsewhere).unwrap();
    assert!(page.contains("<b>Fault campaign: 1 of 2 cases passed</b>"));
    assert!(page.contains("<code>gen_fail</code>") && page.contains("FAIL</span>: not detected"));
    // detect ms and recover ms of the case, from its times
    assert!(page.contains("<td>125</td>") && page.contains("<td>500</td>"));

    std::fs::write(dir.join(CAMPAIGN_FILE), r#"{"run_a": {"cases": 3}}"#).unwrap();
    let e = run_report::write(&dir, None).unwrap_err();
    assert!(
        matches!(&e, HarnessError::BadInput(m) if m.contains(CAMPAIGN_FILE)),
        "{e}"
    );
    std::fs::remove_file(dir.join(CAMPAIGN_FILE)).unwrap();

    std::fs::write(dir.join("summary.json"), "{\"schema_version\": 2}").unwrap();
    let e = run_report::write(&dir, None).unwrap_err();
    assert!(
        matches!(&e, HarnessError::BadInput(m) if m.contains("summary.json") && !m.contains('\n')),
        "{e}"
    );
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let e = run_report::write(&dir, None).unwrap_err();
    assert!(
        matches!(&e, HarnessError::BadInput(m) if m.contains("summary.json")),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
