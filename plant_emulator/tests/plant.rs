//! Integration tests of the whole plant on the paper scenario: golden trace,
//! determinism, trim vs settle, bus energy balance, ode23 agreement, the ECS /
//! SSPC reaction to EMS commands, and loader errors.
//!
//! The golden trace is regenerated with `AEA_BLESS=1 cargo test -p plant_emulator --test plant`.

use plant_emulator::engine::{Plant, Solver};
use plant_emulator::ports::{Commands, Controller, Disturbances, Measurements, NoEms, ch};
use plant_emulator::record::trace::{self, COLUMNS as TRACE_COLUMNS};
use plant_emulator::run::{Init, RunOptions, RunResult, run_scenario};
use plant_emulator::scenario::{Level, Levels, Scenario, ScenarioLoadError};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn paper() -> Scenario {
    Scenario::load(root().join("scenarios/paper.toml")).expect("paper scenario loads")
}

fn settle_run() -> &'static RunResult {
    static R: OnceLock<RunResult> = OnceLock::new();
    R.get_or_init(|| {
        let o = RunOptions {
            trace_period_s: Some(1.0),
            ..RunOptions::default()
        };
        run_scenario(&paper(), &mut NoEms, &o).expect("runs")
    })
}

#[test]
fn golden_trace_paper_no_ems_1hz() {
    let res = settle_run();
    let mut text = Vec::new();
    trace::write_csv_to(&mut text, &res.trace).unwrap();
    let text = String::from_utf8(text).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper_no_ems_1hz.csv");
    if std::env::var_os("AEA_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).expect("golden file exists (AEA_BLESS=1 to create)");
    let (got_l, want_l): (Vec<&str>, Vec<&str>) = (text.lines().collect(), want.lines().collect());
    assert_eq!(got_l[0], want_l[0], "header");
    assert_eq!(got_l.len(), want_l.len(), "rows");
    for (n, (g, w)) in got_l.iter().zip(&want_l).enumerate().skip(1) {
        for (k, (a, b)) in g.split(',').zip(w.split(',')).enumerate() {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            // f32 values in their shortest round-trip form: allow a few units of the 7th digit
            let tol = 2e-5 * b.abs().max(1e-3);
            assert!(
                (a - b).abs() <= tol,
                "row {n} column {}: {a} vs golden {b}",
                TRACE_COLUMNS[k]
            );
        }
    }
}

#[test]
fn paper_no_ems_matches_table3() {
    let s = &settle_run().figures;
    assert!(
        (s.peak_power_kw - 158.0).abs() <= 5.0,
        "peak {}",
        s.peak_power_kw
    );
    let cross = s.first_threshold_crossing_s.expect("crosses 105 kW");
    // Icing starts at 179 s: the parting strips alone (20 kW) no longer take the total
    // over 105 kW since the FCS standby is 13 x 40 W instead of 13 x 290 W; the first
    // de-icing zone does, once the strips are warm (at most WARMUP_MAX_S later).
    assert!(
        (179.0..=179.0 + plant_emulator::models::ips::WARMUP_MAX_S + 1.0).contains(&cross),
        "first crossing {cross}"
    );
    assert_eq!(s.critical_loads_shed, 0);
    for p in &s.systems {
        if p.system == "epgs_loss" {
            // the loss law (docs/models.md, EPGS) rounds to Table 3's resolution
            assert_eq!(p.continuous_kw.round(), 1.0, "loss {}", p.continuous_kw);
            assert_eq!(p.peak_kw.round(), 2.0, "loss peak {}", p.peak_kw);
            continue;
        }
        if p.system == "fcs" {
            fcs_from_motion(p);
            continue;
        }
        if p.table3_continuous_kw > 0.0 {
            let e = (p.continuous_kw - p.table3_continuous_kw).abs() / p.table3_continuous_kw;
            assert!(
                e <= 0.05,
                "{} continuous {} vs {}",
                p.system,
                p.continuous_kw,
                p.table3_continuous_kw
            );
        }
        let e = (p.peak_kw - p.table3_peak_kw).abs() / p.table3_peak_kw;
        assert!(
            e <= 0.05,
            "{} peak {} vs {}",
            p.system,
            p.peak_kw,
            p.table3_peak_kw
        );
    }
}

/// The FCS against Table 3 (4 kW continuous, 20 kW peak): Table 3 is a budget whose
/// continuous figure was read as idle draw (13 x 290 W = 3.8 kW, 94 % of it). With a
/// standby of tens of watts (models::ema::FCS_STANDBY_W) the continuous power is the
/// standby plus the holding and motion power, far below the budget, and the peak comes
/// from the motion (rate-limited reversals) alone.
fn fcs_from_motion(p: &plant_emulator::record::stats::SystemPower) {
    use plant_emulator::models::ema::{FCS_STANDBY_W, N_FCS};
    let standby_kw = N_FCS as f64 * FCS_STANDBY_W * 1e-3;
    assert!(
        p.continuous_kw >= standby_kw && p.continuous_kw < 0.5 * p.table3_continuous_kw,
        "fcs continuous {} kW",
        p.continuous_kw
    );
    assert!(
        p.peak_kw > 0.5 * p.table3_peak_kw && p.peak_kw < p.table3_peak_kw,
        "fcs peak {} kW",
        p.peak_kw
    );
}

/// Conformance over the levels: all Level 1 and all Level 2 meet Table 3 like the paper's mix.
#[test]
fn every_level_meets_table3() {
    for level in [Level::Level1, Level::Level2] {
        let mut scen = paper();
        scen.levels = Levels::all(level);
        let o = RunOptions {
            init: Init::Trim,
            trace_period_s: Some(1.0),
            ..RunOptions::default()
        };
        let s = run_scenario(&scen, &mut NoEms, &o).unwrap().figures;
        assert!(
            (s.peak_power_kw - 158.0).abs() <= 5.0,
            "{level:?}: peak {}",
            s.peak_power_kw
        );
        for p in s.systems.iter().filter(|p| p.system == "fcs") {
            fcs_from_motion(p);
        }
        for p in s
            .systems
            .iter()
            .filter(|p| p.system != "epgs_loss" && p.system != "fcs")
        {
            let e = (p.peak_kw - p.table3_peak_kw).abs() / p.table3_peak_kw;
            assert!(
                e <= 0.06,
                "{level:?}: {} peak {} vs {}",
                p.system,
                p.peak_kw,
                p.table3_peak_kw
            );
            if p.table3_continuous_kw > 0.0 {
                let e = (p.continuous_kw - p.table3_continuous_kw).abs() / p.table3_continuous_kw;
                assert!(
                    e <= 0.05,
                    "{level:?}: {} continuous {}",
                    p.system,
                    p.continuous_kw
                );
            }
        }
    }
}

#[test]
fn trim_agrees_with_settle() {
    let settle = settle_run();
    let o = RunOptions {
        init: Init::Trim,
        until_s: Some(300.0),
        trace_period_s: Some(1.0),
        ..RunOptions::default()
    };
    let trim = run_scenario(&paper(), &mut NoEms, &o).unwrap();
    assert!(trim.meta.trim_residual.unwrap() < 1e-6);
    let mut max_rel: f64 = 0.0;
    // the settled run's trace starts at 0 s, the trimmed one's at the test start
    let settled = settle.trace.iter().filter(|r| r[0] >= trim.trace[0][0]);
    for (a, b) in trim.trace.iter().zip(settled) {
        assert!((a[0] - b[0]).abs() < 1e-6);
        max_rel = max_rel.max(f64::from((a[1] - b[1]).abs() / b[1]));
    }
    assert!(max_rel < 0.005, "total power within 0.5 %: {max_rel}");
}

fn frames(p: &mut Plant, cmd: &Commands, until_s: f64) {
    while p.t_s() < until_s - 1e-9 {
        p.step_frame(cmd);
    }
}

#[test]
fn deterministic_bit_identical() {
    let scen = paper();
    let run = || {
        let mut p = Plant::new(&scen);
        p.trim().unwrap();
        let mut v: Vec<Measurements> = Vec::new();
        let cmd = Commands::default();
        for _ in 0..5000 {
            p.step_frame(&cmd);
            v.push(*p.measurements());
        }
        v
    };
    let (a, b) = (run(), run());
    assert!(a == b, "two runs of the same scenario differ");
}

#[test]
fn bus_energy_balance_level2() {
    let mut scen = paper();
    scen.levels = Levels::all(Level::Level2);
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    let cmd = Commands::default();
    frames(&mut p, &cmd, 160.0);
    let (l0, e0) = (p.ledger(), p.stored_energy_j());
    // through the icing onset (IPS load step at 179 s) and de-icing switching
    frames(&mut p, &cmd, 200.0);
    let (l1, e1) = (p.ledger(), p.stored_energy_j());
    let shaft = l1.shaft_j - l0.shaft_j;
    let absorbed = l1.loads_j - l0.loads_j;
    let losses = l1.losses_j - l0.losses_j;
    let err = (shaft - absorbed - losses - (e1 - e0)).abs() / shaft;
    assert!(
        err < 0.005,
        "generated {shaft} J vs absorbed {absorbed} + losses {losses}: {err}"
    );
}

#[test]
fn ode23_agrees_with_fixed_step() {
    let mut scen = paper();
    scen.levels = Levels::all(Level::Level2);
    let o = |solver| RunOptions {
        solver,
        init: Init::Trim,
        until_s: Some(185.0),
        ..RunOptions::default()
    };
    let f = run_scenario(&scen, &mut NoEms, &o(Solver::Fixed)).unwrap();
    let r = run_scenario(&scen, &mut NoEms, &o(Solver::Ode23)).unwrap();
    let rel = (f.figures.mean_power_kw - r.figures.mean_power_kw).abs() / r.figures.mean_power_kw;
    assert!(rel < 0.01, "mean total power within 1 %: {rel}");
    for (a, b) in f.trace.iter().zip(&r.trace) {
        assert!(
            (a[1] - b[1]).abs() / b[1] < 0.01,
            "t {}: {} vs {}",
            a[0],
            a[1],
            b[1]
        );
    }
}

/// A crude EMS for the test: sheds A, B, C, fades IPS to 50 % and asks for ECO3 from 200 s to 400 s.
struct Shed;
impl Controller for Shed {
    fn on_frame(&mut self, _f: u64, t: f64, _m: &Measurements, cmd: &mut Commands) {
        *cmd = Commands::default();
        if (200.0..400.0).contains(&t) {
            cmd.supply_fraction = [0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5];
            cmd.ecs_mode = 3;
        }
    }
}

#[test]
fn plant_reacts_to_ems_commands_and_cabin_stays_within_limits() {
    let o = RunOptions {
        init: Init::Trim,
        until_s: Some(450.0),
        trace_period_s: Some(1.0),
        ..RunOptions::default()
    };
    let res = run_scenario(&paper(), &mut Shed, &o).unwrap();
    let at = |t: f32| res.trace.iter().find(|r| (r[0] - t).abs() < 0.5).unwrap();
    let col = |name: &str| TRACE_COLUMNS.iter().position(|c| *c == name).unwrap();
    let r = at(290.0);
    assert_eq!(r[col("equip_furn_power_kw")], 0.0);
    assert_eq!(r[col("ecs_mode")], 3.0);
    let ecs = r[col("ecs_power_kw")];
    assert!((ecs - 48.0).abs() < 3.0, "ECS at ECO3 about 50 kW: {ecs}");
    // IPS: 20 kW strips + 15 kW zone at 50 % voltage = 35 / 4
    let ips = r[col("ips_power_kw")];
    assert!(
        (ips - 35.0 / 4.0).abs() < 0.5,
        "IPS power follows u^2: {ips}"
    );
    let s = &res.figures;
    assert!(
        s.cabin_temp_max_dev_from_ref_c < 1.0,
        "cabin temperature within 1 degC: {}",
        s.cabin_temp_max_dev_from_ref_c
    );
    assert!(
        s.cabin_pressure_max_dev_from_ref_mbar < 20.0,
        "cabin pressure within 20 mbar: {}",
        s.cabin_pressure_max_dev_from_ref_mbar
    );
    assert_eq!(s.critical_loads_shed, 0);
    assert!(s.peak_power_kw < 160.0);
}

#[test]
fn loader_errors_name_file_field_expected() {
    let dir = std::env::temp_dir().join(format!("aea-plant-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/paper.toml")).unwrap();
    std::fs::copy(
        root().join("scenarios/paper_mission.csv"),
        dir.join("paper_mission.csv"),
    )
    .unwrap();
    let write = |name: &str, t: &str| {
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    let bad_level = write(
        "a.toml",
        &text.replace("epgs = \"level2\"", "epgs = \"level3\""),
    );
    let e = Scenario::load(&bad_level).unwrap_err().to_string();
    assert!(
        e.contains("a.toml") && e.contains("level3") && e.contains("level1"),
        "{e}"
    );
    let bad_rating = write(
        "b.toml",
        &text.replace("rating_kw = 160.0", "rating_kw = -1.0"),
    );
    let e = Scenario::load(&bad_rating).unwrap_err();
    assert!(matches!(e, ScenarioLoadError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("epgs.rating_kw"), "{e}");
    let csv = std::fs::read_to_string(dir.join("paper_mission.csv")).unwrap();
    write("paper_mission.csv", &csv.replacen("253,", "9999,", 1));
    let e = Scenario::load(write("c.toml", &text))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("paper_mission.csv") && e.contains("oat_k") && e.contains("180..330 K"),
        "{e}"
    );
    let e = Scenario::load(dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The second scenario (scenarios/mild.toml) loads and runs; its own
/// story, not the paper's: first crossing at the light icing onset (190 s),
/// a lower peak (long severe icing without the go-around coincidence).
#[test]
fn mild_scenario_loads_and_differs_from_the_paper() {
    let scen = Scenario::load(root().join("scenarios/mild.toml")).expect("mild scenario loads");
    let o = RunOptions {
        init: Init::Trim,
        trace_period_s: Some(1.0),
        ..RunOptions::default()
    };
    let r = run_scenario(&scen, &mut NoEms, &o).unwrap();
    let s = &r.figures;
    let crossing = s.first_threshold_crossing_s.expect("crosses 105 kW");
    assert!((crossing - 190.0).abs() < 1.0, "first crossing {crossing}");
    assert!(
        (135.0..150.0).contains(&s.peak_power_kw),
        "peak {}",
        s.peak_power_kw
    );
}

// ------------------------------------------------------------ physical faults

fn trimmed() -> Plant {
    let mut p = Plant::new(&paper());
    p.trim().expect("trims");
    p
}

#[test]
fn healthy_disturbances_change_nothing() {
    let cmd = Commands::default();
    let (mut a, mut b) = (trimmed(), trimmed());
    b.set_disturbances(&Disturbances::default());
    let t_end = a.t_s() + 2.0;
    frames(&mut a, &cmd, t_end);
    frames(&mut b, &cmd, t_end);
    assert_eq!(a.measurements(), b.measurements());
}

#[test]
fn generator_off_line_collapses_the_bus_and_re_excites_into_the_envelope() {
    let cmd = Commands::default();
    let mut p = trimmed();
    let t0 = p.t_s();
    let mut d = Disturbances {
        gen_online: false,
        ..Disturbances::default()
    };
    p.set_disturbances(&d);
    frames(&mut p, &cmd, t0 + 0.05);
    let m = p.measurements();
    assert!(m.gen_voltage_v < 240.0, "{} V", m.gen_voltage_v);
    assert!(!m.gen_available);
    frames(&mut p, &cmd, t0 + 1.0);
    d.gen_online = true;
    p.set_disturbances(&d);
    let t_on = p.t_s();
    let mut v_max: f64 = 0.0;
    let mut back = None;
    while p.t_s() < t_on + 2.0 {
        p.step_frame(&cmd);
        let v = p.measurements().gen_voltage_v;
        v_max = v_max.max(v);
        if back.is_none() && (250.0..=280.0).contains(&v) {
            back = Some(p.t_s() - t_on);
        }
    }
    // MIL-STD-704F 270 VDC normal transient: at most 330 V; steady state 250-280 V.
    assert!(v_max < 330.0, "{v_max} V");
    let back = back.expect("back in the 250-280 V band");
    assert!(back < 0.5, "{back} s");
    let v = p.measurements().gen_voltage_v;
    assert!((v - 270.0).abs() < 2.0, "{v} V");
    // A collapsed bus draws no phantom current: no SSPC tripped through the blackout.
    for (k, c) in p.measurements().channels.iter().enumerate() {
        use plant_emulator::ports::SspcState;
        assert!(
            !matches!(c.state, SspcState::TripI2t | SspcState::TripInstant),
            "channel {k} tripped: {:?}",
            c.state
        );
    }
}

#[test]
fn a_derated_generator_current_limits_and_the_bus_droops() {
    let cmd = Commands::default();
    let mut p = trimmed();
    let t0 = p.t_s();
    frames(&mut p, &cmd, t0 + 0.01);
    let i0 = p.measurements().gen_current_a;
    // Healthy limit: 1.5 pu of 160 kW at 270 V. Derated so that it is 70 % of the
    // current the loads draw now.
    let i_lim = 1.5 * 160e3 / 270.0;
    let fraction = 0.7 * i0 / i_lim;
    p.set_disturbances(&Disturbances {
        gen_rating_fraction: fraction,
        ..Disturbances::default()
    });
    frames(&mut p, &cmd, t0 + 0.5);
    let m = p.measurements();
    // The GCU's limit is an integral action against the voltage loop: it settles
    // (K_I / K_LIM) (V_ref - v) = 0.1 A/V above the limit (a droop characteristic).
    let lim = fraction * i_lim;
    let expected = lim + 0.1 * (270.0 - m.gen_voltage_v);
    assert!(
        (m.gen_current_a - expected).abs() < 0.03 * lim,
        "{} A, limit {lim} A, expected {expected} A",
        m.gen_current_a
    );
    assert!(m.gen_voltage_v < 250.0, "{} V", m.gen_voltage_v);
    p.set_disturbances(&Disturbances::default());
    frames(&mut p, &cmd, t0 + 1.5);
    let v = p.measurements().gen_voltage_v;
    assert!((v - 270.0).abs() < 2.0, "{v} V after the derating ends");
}

#[test]
fn a_load_over_its_budget_draws_more_and_its_sspc_trips_on_i2t() {
    use plant_emulator::ports::SspcState;
    let cmd = Commands::default();
    let mut p = trimmed();
    let t0 = p.t_s();
    let p0 = p.measurements().channels[ch::ECS].power_kw;
    let mut d = Disturbances::default();
    d.load_scale[ch::ECS] = 1.5;
    p.set_disturbances(&d);
    frames(&mut p, &cmd, t0 + 0.1);
    let p1 = p.measurements().channels[ch::ECS].power_kw;
    assert!((p1 / p0 - 1.5).abs() < 0.05, "{p0} -> {p1} kW");
    // Avionics at 3x its budget (2 kW): 6 kW on a 2.5 kW channel, 2.4 pu: the I2t trips.
    let mut d = Disturbances::default();
    d.load_scale[ch::AVIONICS] = 3.0;
    let mut p = trimmed();
    p.set_disturbances(&d);
    frames(&mut p, &cmd, t0 + 10.0);
    assert_eq!(
        p.measurements().channels[ch::AVIONICS].state,
        SspcState::TripI2t
    );
}

#[test]
fn an_essential_sspc_failed_open_cuts_its_load_and_says_so() {
    use plant_emulator::ports::SspcState;
    let cmd = Commands::default();
    let mut p = trimmed();
    let t0 = p.t_s();
    let mut d = Disturbances::default();
    d.sspc_open[ch::FCS] = true;
    p.set_disturbances(&d);
    frames(&mut p, &cmd, t0 + 0.1);
    let c = p.measurements().channels[ch::FCS];
    assert_eq!(c.state, SspcState::FailOpen);
    assert!(c.power_kw < 1e-6, "{} kW", c.power_kw);
    p.set_disturbances(&Disturbances::default());
    frames(&mut p, &cmd, t0 + 0.2);
    // back: at least the standby of the 13 actuators (13 x 40 W)
    let standby_kw = plant_emulator::models::ema::N_FCS as f64
        * plant_emulator::models::ema::FCS_STANDBY_W
        * 1e-3;
    assert!(p.measurements().channels[ch::FCS].power_kw >= standby_kw);
}

/// Fades the IPS channels to a fixed supply fraction from the test start.
struct FadeIps(f64);

impl Controller for FadeIps {
    fn on_frame(&mut self, _frame: u64, t_s: f64, _m: &Measurements, cmd: &mut Commands) {
        let u = if t_s >= 150.0 { self.0 } else { 1.0 };
        for k in ch::IPS_PARTING..=ch::IPS_ZONE3 {
            cmd.supply_fraction[k] = u;
        }
    }
}

/// Issue 12, item 2: fading the IPS in icing grows ice, and the summary shows it. The
/// paper's case to 340 s (moderate icing from 179 s, severe at 300-330 s): at full
/// supply the de-icing zones shed in their slots; faded to the paper EMS's 50 % supply
/// (a quarter of the heat) the ice grows thicker and the parting strips spend longer
/// below their anti-icing set point.
#[test]
fn fading_the_ips_in_icing_grows_ice() {
    let o = RunOptions {
        init: Init::Trim,
        until_s: Some(340.0),
        trace_period_s: Some(1.0),
        ..RunOptions::default()
    };
    let full = run_scenario(&paper(), &mut NoEms, &o).unwrap().figures;
    let faded = run_scenario(&paper(), &mut FadeIps(0.5), &o)
        .unwrap()
        .figures;
    let (f, d) = (full.performance.ips, faded.performance.ips);
    let zones = |z: &plant_emulator::record::stats::PerIpsZone| [z.zone1, z.zone2, z.zone3];
    for (a, b) in zones(&f.ice_max_mm).iter().zip(zones(&d.ice_max_mm).iter()) {
        assert!(*a > 0.0, "ice accretes between slots: {:?}", f.ice_max_mm);
        assert!(b > a, "faded {:?} vs full {:?}", d.ice_max_mm, f.ice_max_mm);
    }
    assert!(
        d.parting_below_anti_icing_s > f.parting_below_anti_icing_s,
        "{} s vs {} s",
        d.parting_below_anti_icing_s,
        f.parting_below_anti_icing_s
    );
    eprintln!("full {f:?}\nfaded {d:?}");
}

/// The optional mission columns reach the physics: `rpm` sets the generator speed
/// (6.1 x NP, 4 pole pairs), without it the schedule by phase; `lwc_g_m3` overrides the
/// `icing` severity's Appendix C value (a dry cloud grows no ice in "severe icing").
/// The measurements after trim and `run_s` of frames with default commands, on `base`
/// with every mission point changed by `edit`.
fn measured_after(
    base: &Scenario,
    run_s: f64,
    edit: impl Fn(&mut plant_emulator::mission::MissionPoint),
) -> Measurements {
    use plant_emulator::mission::Mission;
    let mut scen = base.clone();
    let mut pts = scen.mission.points().to_vec();
    pts.iter_mut().for_each(edit);
    scen.mission = Mission::from_points(pts);
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    let t_end = p.t_s() + run_s;
    frames(&mut p, &Commands::default(), t_end);
    *p.measurements()
}

#[test]
fn mission_rpm_and_lwc_reach_the_plant() {
    let base = paper();
    // cruise phase without rpm: NP 82 % -> 0.82 x 1200 x 6.1 = 6002.4 rpm, 400.2 Hz
    let m = measured_after(&base, 0.1, |_| {});
    assert!(
        (m.gen_speed_rpm - 6002.4).abs() < 1e-6,
        "{}",
        m.gen_speed_rpm
    );
    assert!((m.gen_frequency_hz - 400.16).abs() < 1e-6);
    // NP 1200 rpm from the mission: 7320 rpm, 488 Hz
    let m = measured_after(&base, 30.0, |q| {
        q.rpm = Some(1200.0);
        q.icing = 3;
        q.lwc_g_m3 = Some(0.0);
    });
    assert!(
        (m.gen_speed_rpm - 7320.0).abs() < 1e-6,
        "{}",
        m.gen_speed_rpm
    );
    assert!((m.gen_frequency_hz - 488.0).abs() < 1e-6);
    // severe icing with no liquid water: the IPS runs, no ice
    assert_eq!(m.ips.icing_level, 3);
    assert_eq!(m.ips.lwc_g_m3, 0.0);
    assert_eq!(m.ips.ice_mm, [0.0; 4]);
    // the same with the Appendix C water of severe icing: ice on the zones between slots
    let m = measured_after(&base, 30.0, |q| q.icing = 3);
    assert_eq!(m.ips.lwc_g_m3, 1.7);
    assert!(m.ips.ice_mm.iter().any(|d| *d > 0.0), "{:?}", m.ips.ice_mm);
}
