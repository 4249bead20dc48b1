//! Fuzzes the scenario loader of `plant_emulator` (`plant_emulator/src/scenario.rs`,
//! `mission.rs`): `Scenario::from_toml_str`, the in-memory half of
//! `Scenario::load` (TOML through serde, then the range checks), and
//! `Mission::from_csv_str`, the checks of a mission profile CSV.
//!
//! Input: the scenario TOML, optionally followed by a NUL byte and a mission CSV.
//! With a CSV the scenario gets that mission (whatever its `mission` path says);
//! without one it gets the first rows of the paper mission
//! (`scenarios/paper_mission.csv`, parsed once). No file is opened while fuzzing. Input that is not UTF-8 is skipped:
//! `Scenario::load` refuses it before the parser (`read_to_string`).
//!
//! Invariants (beyond "no panic, no abort": every bad input must be an `Err`):
//! - an error formats (`Display`) to a line that names the file;
//! - a loaded scenario satisfies what `validate` promises (rating > 0, at least one
//!   generator online, bus voltage 200..300 V, non-decreasing enable times, end
//!   after the test start, trace period 0.001..10 s, threshold > 0, IPS fraction 0..1);
//! - a loaded mission is non-empty with strictly increasing finite times, and
//!   sampling it at and between its rows gives finite values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use plant_emulator::mission::Mission;
use plant_emulator::scenario::{Scenario, ScenarioLoadError};
use std::path::Path;
use std::sync::OnceLock;

const FILE: &str = "fuzz/scenario.toml";
const MISSION_FILE: &str = "fuzz/mission.csv";

/// The first rows of the paper mission (a whole mission would only slow each run).
fn paper_mission() -> &'static Mission {
    static M: OnceLock<Mission> = OnceLock::new();
    M.get_or_init(|| {
        let text: String = include_str!("../../scenarios/paper_mission.csv")
            .split_inclusive('\n')
            .take(40)
            .collect();
        Mission::from_csv_str(&text, "scenarios/paper_mission.csv")
            .expect("the paper mission loads")
    })
}

fn check_error(e: &ScenarioLoadError, file: &str) {
    let s = e.to_string();
    assert!(s.starts_with(file), "error does not name {file}: {s}");
}

fn check_mission(m: &Mission) {
    let p = m.points();
    assert!(!p.is_empty());
    assert!(p.iter().all(|q| q.t_s.is_finite()));
    assert!(p.windows(2).all(|w| w[0].t_s < w[1].t_s));
    let mut cursor = 0;
    // At most 64 rows and the midpoints between them, in order.
    for (i, q) in p.iter().enumerate().take(64) {
        let mut ts = vec![q.t_s];
        if let Some(n) = p.get(i + 1) {
            ts.push(q.t_s * 0.5 + n.t_s * 0.5);
        }
        for t in ts {
            let s = m.sample(t, &mut cursor);
            for v in [
                s.altitude_m,
                s.tas_mps,
                s.oat_k,
                s.aileron_deg,
                s.elevator_deg,
                s.rudder_deg,
                s.flap_deg,
                s.spoiler_left_deg,
                s.spoiler_right_deg,
                s.cabin_temp_ref_c,
                s.solar_w_m2,
            ] {
                assert!(v.is_finite(), "sample at {t}: {s:?}");
            }
        }
    }
    assert_eq!(m.first().t_s, p[0].t_s);
}

fn check_scenario(s: &Scenario) {
    let e = &s.epgs;
    assert!(e.rating_kw.is_finite() && e.rating_kw > 0.0);
    assert!(e.generators >= 1 && !(e.engine_failed && e.generators < 2));
    assert!(e.online_rating_kw() > 0.0);
    assert!((200.0..=300.0).contains(&e.voltage_v));
    assert!((1.0..=3.0).contains(&e.current_limit_pu));
    let seq = s.enable.sequence();
    assert!(seq.iter().all(|t| t.is_finite() && *t >= 0.0));
    assert!(seq.windows(2).all(|w| w[0] <= w[1]));
    assert!(s.timing.end_s > s.test_start_s());
    assert!((0.001..=10.0).contains(&s.timing.trace_period_s));
    assert!(s.aircraft.passengers <= 200);
    assert!(s.ems.threshold_kw > 0.0);
    assert!((0.0..=1.0).contains(&s.ems.ips_min_fraction));
    assert_eq!(s.source, Path::new(FILE));
    check_mission(&s.mission);
}

fuzz_target!(|data: &[u8]| {
    let (toml_bytes, csv_bytes) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], Some(&data[i + 1..])),
        None => (data, None),
    };
    let Ok(text) = std::str::from_utf8(toml_bytes) else {
        return;
    };
    let csv = csv_bytes.and_then(|b| std::str::from_utf8(b).ok());
    if csv_bytes.is_some() && csv.is_none() {
        return;
    }

    // The mission alone.
    let mission = csv.map(|c| Mission::from_csv_str(c, MISSION_FILE));
    match &mission {
        Some(Ok(m)) => check_mission(m),
        Some(Err(e)) => check_error(e, MISSION_FILE),
        None => {}
    }

    // The scenario with it.
    let mut asked = None;
    let r = Scenario::from_toml_str(text, Path::new(FILE), |p| {
        asked = Some(p.to_path_buf());
        match mission {
            Some(Ok(m)) => Ok(m),
            Some(Err(e)) => Err(e),
            None => Ok(paper_mission().clone()),
        }
    });
    match r {
        Ok(s) => {
            let p = asked.expect("a loaded scenario asked for its mission");
            assert!(
                p.starts_with("fuzz"),
                "mission path {p:?} not next to the TOML"
            );
            check_scenario(&s);
        }
        Err(ScenarioLoadError::Mission { .. }) => assert!(asked.is_some()),
        Err(e) => {
            let file = match &e {
                ScenarioLoadError::Read { file, .. } => file.clone(),
                _ => FILE.to_string(),
            };
            check_error(&e, &file);
        }
    }
});
