//! The EMS's limit follows the generation on line (issue `ems-envelope` item 1), the
//! firmware against the plant emulator through the whole CAN contract (`aea simulate`):
//! `scenarios/engine_out.toml` (two 160 kW generators, the paper's mission), with engine 2
//! failing at three times of the flight, and with the limit fixed as an override.
//!
//! The bounds, stated from the design (docs/ems.md, "Available power"), not from a run:
//! - the first shedding command after the loss within `FIRST_SHED_MAX_S`: the next
//!   `EPGS_Capability` (100 ms period) plus the firmware's 10 ms step and the trace's
//!   100 ms row;
//! - the generator left never above its continuous rating and never at its current limit
//!   (it is the load the EMS lets it carry that keeps it clear of the GCU's protection);
//! - once the ECS has had its persist time and two mode dwells (1 s + 2 x 10 s), the total
//!   at most the limit plus 5 % for the predictive strategy (issue `ems-envelope`, done
//!   means: "for the best strategy"); the paper's logic cycles above its threshold by design.

use aea_harness::simulate::{SimulateOptions, Simulated, simulate};
use plant_emulator::record::trace::{COLUMNS, Row, column};
use plant_emulator::scenario::{LimitKind, Scenario};
use std::path::{Path, PathBuf};

const FIRST_SHED_MAX_S: f64 = 0.25;
const SETTLED_AFTER_S: f64 = 1.0 + 2.0 * 10.0 + 1.0;
const LIMIT_ONE_GEN_KW: f64 = 105.0;
const RATING_KW: f64 = 160.0;

fn engine_out() -> Scenario {
    let sheddable = COLUMNS
        .iter()
        .filter(|c| c.ends_with("_supply_cmd"))
        .count();
    assert_eq!(
        sheddable, 7,
        "the trace's commanded supply of the sheddable channels"
    );
    let p: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/engine_out.toml");
    Scenario::load(p).expect("engine_out.toml loads")
}

fn run(scen: &Scenario, strategy: &str) -> Simulated {
    let opts = SimulateOptions {
        ems: true,
        strategy: Some(strategy.into()),
        ..SimulateOptions::default()
    };
    simulate(scen, &opts).expect("simulates")
}

fn col(name: &str) -> usize {
    column(name).unwrap_or_else(|| panic!("trace column {name}"))
}

/// Any sheddable channel below full supply or the ECS below FULL in this row.
fn shedding(r: &Row) -> bool {
    // The commanded supply fractions of the seven sheddable channels (`*_supply_cmd`).
    let cmds = COLUMNS.iter().filter(|c| c.ends_with("_supply_cmd"));
    cmds.map(|c| col(c)).any(|k| r[k] < 1.0) || r[col("ecs_mode_cmd")] > 0.0
}

fn test_phase<'a>(sim: &'a Simulated, scen: &Scenario) -> impl Iterator<Item = &'a Row> + 'a {
    let start = scen.test_start_s() as f32;
    sim.run.trace.iter().filter(move |r| r[0] >= start)
}

fn check_loss_at(t_fail: f64, strategy: &str) {
    let mut scen = engine_out();
    assert_eq!(scen.ems.limit, LimitKind::Available);
    scen.events[0].t_s = t_fail;
    let sim = run(&scen, strategy);
    let (t, p) = (0, col("total_power_kw"));
    let rows: Vec<&Row> = test_phase(&sim, &scen).collect();
    // Both generators on line: 210 kW of limit, and the mission never needs it.
    for r in rows.iter().filter(|r| f64::from(r[t]) < t_fail) {
        assert_eq!(
            r[col("gens_online")],
            2.0,
            "{strategy}, loss at {t_fail} s: t = {}",
            r[t]
        );
        assert_eq!(r[col("gen_available_kw")], 320.0);
        assert!(
            !shedding(r),
            "{strategy}, loss at {t_fail} s: shed at t = {} s with both generators on line",
            r[t]
        );
    }
    let after: Vec<&&Row> = rows
        .iter()
        .filter(|r| f64::from(r[t]) > t_fail + 0.01)
        .collect();
    assert!(!after.is_empty());
    for r in &after {
        assert_eq!(r[col("gens_online")], 1.0);
        assert_eq!(r[col("gen_available_kw")], RATING_KW as f32);
        let gen_kw =
            f64::from(r[col("gen_voltage_v")]) * f64::from(r[col("gen_current_a")]) / 1000.0;
        assert!(
            gen_kw <= RATING_KW,
            "{strategy}, loss at {t_fail} s: {gen_kw:.1} kW at t = {} s",
            r[t]
        );
        assert_eq!(r[col("gen_current_limit")], 0.0, "at t = {} s", r[t]);
        assert_eq!(r[col("gen_tripped")], 0.0, "at t = {} s", r[t]);
    }
    // Over the one-generator limit at the loss: shedding follows within the stated time.
    let at_loss = f64::from(after[0][p]);
    if at_loss > LIMIT_ONE_GEN_KW {
        let first = after.iter().find(|r| shedding(r)).map(|r| f64::from(r[t]));
        let first = first.unwrap_or(f64::INFINITY);
        assert!(
            first - t_fail <= FIRST_SHED_MAX_S,
            "{strategy}, loss at {t_fail} s with {at_loss:.1} kW: first shed at {first} s"
        );
    }
    let settled_max = after
        .iter()
        .filter(|r| f64::from(r[t]) > t_fail + SETTLED_AFTER_S)
        .map(|r| f64::from(r[p]))
        .fold(f64::NEG_INFINITY, f64::max);
    // The best strategy keeps it; the paper's logic cycles around its threshold by design
    // (paper 3.1: "a maximum peak of 115 kW" over its 105 kW) and is held to the rating only.
    if strategy == "predictive" {
        assert!(
            settled_max <= LIMIT_ONE_GEN_KW * 1.05,
            "{strategy}, loss at {t_fail} s: {settled_max:.1} kW more than {SETTLED_AFTER_S} s after it"
        );
    }
    assert_eq!(
        sim.summary.figures.critical_loads_shed, 0,
        "{strategy}, loss at {t_fail} s"
    );
    println!(
        "{strategy}, loss at {t_fail} s: {at_loss:.1} kW at the loss, at most {settled_max:.1} kW from {:.0} s on",
        t_fail + SETTLED_AFTER_S
    );
}

#[test]
fn a_generator_lost_in_the_climb_is_followed_by_shedding_within_its_rating() {
    check_loss_at(200.0, "paper");
    check_loss_at(200.0, "predictive");
}

#[test]
fn a_generator_lost_in_icing_is_followed_by_shedding_within_its_rating() {
    check_loss_at(240.0, "paper");
    check_loss_at(240.0, "predictive");
}

#[test]
fn a_generator_lost_late_in_the_flight_is_followed_by_shedding_within_its_rating() {
    check_loss_at(450.0, "paper");
    check_loss_at(450.0, "predictive");
}

/// `[ems] limit = "fixed"`: the override keeps 105 kW with both generators on line, and the
/// EMS sheds as the first wave's did.
#[test]
fn a_fixed_limit_sheds_with_both_generators_on_line() {
    let mut scen = engine_out();
    scen.ems.limit = LimitKind::Fixed;
    let sim = run(&scen, "paper");
    let t_fail = scen.events[0].t_s;
    let shed_before = test_phase(&sim, &scen)
        .filter(|r| f64::from(r[0]) < t_fail)
        .any(shedding);
    assert!(
        shed_before,
        "a fixed 105 kW limit sheds before the loss at {t_fail} s"
    );
}
