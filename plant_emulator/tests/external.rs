//! External model slots (`[[fmu]]` blocks) with models written here: an added load
//! shows on its channel and follows its SSPC, a replaced ECS's built-in model is not
//! stepped, the step period is honoured, a failed step ends the run with the trace so
//! far, bad blocks are one-line load errors.

use plant_emulator::engine::Plant;
use plant_emulator::external::{
    ExternalHost, ExternalInstantiateError, ExternalModel, ExternalStepError, FmuBlock,
};
use plant_emulator::ports::{Commands, ch};
use plant_emulator::run::{Init, RunError, RunOptions, run_scenario};
use plant_emulator::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn scenario(blocks: &str) -> Result<Scenario, plant_emulator::scenario::ScenarioLoadError> {
    let text = std::fs::read_to_string(root().join("scenarios/paper.toml")).unwrap() + blocks;
    Scenario::from_toml_str(&text, &root().join("scenarios/paper.toml"), |p| {
        plant_emulator::mission::Mission::load(p)
    })
}

const EXTRA_IFE: &str = r#"
[[fmu]]
path = "load.fmu"
replaces = "none"
channel = "ife"
step_s = 0.005
[fmu.inputs]
v = "channel_voltage_v"
[fmu.outputs]
p = "channel_power_w"
"#;

static STEPS: AtomicU64 = AtomicU64::new(0);

/// A 700 W resistive load at 270 V; fails from `fail_at_s` on.
struct Load {
    fail_at_s: f64,
}

impl ExternalModel for Load {
    fn do_step(
        &mut self,
        t_s: f64,
        _h_s: f64,
        u: &[f64],
        y: &mut [f64],
    ) -> Result<(), ExternalStepError> {
        STEPS.fetch_add(1, Ordering::Relaxed);
        if t_s >= self.fail_at_s {
            return Err(ExternalStepError {
                message: "load.fmu: doStep failed".into(),
            });
        }
        y[0] = 700.0 * (u[0] / 270.0).powi(2);
        Ok(())
    }
}

#[derive(Debug)]
struct Host {
    fail_at_s: f64,
}

impl ExternalHost for Host {
    fn instantiate(
        &self,
        block: &FmuBlock,
        _start_s: f64,
        _inputs: &[f64],
    ) -> Result<(Box<dyn ExternalModel>, Vec<f64>), ExternalInstantiateError> {
        Ok((
            Box::new(Load {
                fail_at_s: self.fail_at_s,
            }),
            vec![0.0; block.outputs.len()],
        ))
    }
}

static HOST: Host = Host {
    fail_at_s: f64::INFINITY,
};
static FAILING: Host = Host { fail_at_s: 151.0 };

#[test]
fn an_added_load_shows_on_its_channel_and_its_sspc_switches_it() {
    let scen = scenario(EXTRA_IFE).unwrap();
    assert_eq!(scen.fmu[0].step_frames, 5);
    let base = Scenario::load(root().join("scenarios/paper.toml")).unwrap();
    let mut with = Plant::new(&scen);
    let mut without = Plant::new(&base);
    with.trim().unwrap();
    without.trim().unwrap();
    with.attach_externals(&HOST).unwrap();
    let mut cmd = Commands::default();
    for _ in 0..200 {
        with.step_frame(&cmd);
        without.step_frame(&cmd);
    }
    let extra_kw = with.measurements().channels[ch::IFE].power_kw
        - without.measurements().channels[ch::IFE].power_kw;
    assert!((extra_kw - 0.7).abs() < 0.01, "extra {extra_kw} kW");
    // the SSPC switches the channel off: the built-in and the added load both go
    cmd.supply_fraction[ch::IFE] = 0.0;
    for _ in 0..50 {
        with.step_frame(&cmd);
    }
    assert_eq!(with.measurements().channels[ch::IFE].power_kw, 0.0);
    assert!(with.external_error().is_none());
}

#[test]
fn the_step_period_is_honoured() {
    let scen = scenario(EXTRA_IFE).unwrap();
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    p.attach_externals(&HOST).unwrap();
    let before = STEPS.load(Ordering::Relaxed);
    for _ in 0..100 {
        p.step_frame(&Commands::default());
    }
    // other tests step the same counter in parallel: at least our 20 steps (100 ms / 5 ms)
    assert!(STEPS.load(Ordering::Relaxed) - before >= 20);
}

#[test]
fn a_replaced_ecs_is_not_stepped_and_its_power_is_the_models() {
    let blocks = r#"
[[fmu]]
path = "ecs.fmu"
replaces = "ecs"
channel = "ecs"
step_s = 0.01
[fmu.inputs]
v = "channel_voltage_v"
[fmu.outputs]
p = "channel_power_w"
"#;
    let scen = scenario(blocks).unwrap();
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    p.attach_externals(&HOST).unwrap();
    for _ in 0..500 {
        p.step_frame(&Commands::default());
    }
    let m = p.measurements();
    assert!((m.channels[ch::ECS].power_kw - 0.7).abs() < 0.01);
    assert_eq!(m.ecs.power_kw, m.channels[ch::ECS].power_kw);
    // the cabin gets the ideal supply: full nominal flow
    assert_eq!(m.ecs.outlet_mass_flow_kg_s, 0.63);
}

#[test]
fn a_failed_step_ends_the_run_with_the_trace_so_far() {
    let scen = scenario(EXTRA_IFE).unwrap();
    let o = RunOptions {
        init: Init::Trim,
        until_s: Some(155.0),
        externals: Some(&FAILING),
        ..RunOptions::default()
    };
    let mut ems = plant_emulator::ports::NoEms;
    match run_scenario(&scen, &mut ems, &o) {
        Err(RunError::ExternalStep { error, partial }) => {
            assert_eq!(error.message, "load.fmu: doStep failed");
            let last = partial.trace.last().unwrap();
            assert!(
                (150.9..151.01).contains(&last[0]),
                "last row at {}",
                last[0]
            );
        }
        other => panic!("expected a step error, got {:?}", other.map(|r| r.meta)),
    }
}

#[test]
fn blocks_without_a_host_are_refused() {
    let scen = scenario(EXTRA_IFE).unwrap();
    let o = RunOptions {
        init: Init::Trim,
        until_s: Some(151.0),
        ..RunOptions::default()
    };
    let r = run_scenario(&scen, &mut plant_emulator::ports::NoEms, &o);
    assert!(matches!(r, Err(RunError::NoExternalHost)));
}

#[test]
fn bad_blocks_are_one_line_errors_naming_the_field() {
    let cases = [
        ("channel = \"ife\"", "channel = \"IFE\"", "fmu[0].channel"),
        ("step_s = 0.005", "step_s = 0.0015", "fmu[0].step_s"),
        (
            "replaces = \"none\"",
            "replaces = \"ips\"",
            "fmu[0].replaces",
        ),
        (
            "v = \"channel_voltage_v\"",
            "v = \"voltage\"",
            "fmu[0].inputs.v",
        ),
        (
            "p = \"channel_power_w\"",
            "p = \"ecs_outlet_temp_c\"",
            "fmu[0].outputs.p",
        ),
    ];
    for (from, to, field) in cases {
        let e = scenario(&EXTRA_IFE.replace(from, to))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("field `{field}`")), "{to}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

/// Records the communication points it is called at.
struct Recorder;

static POINTS: std::sync::Mutex<Vec<f64>> = std::sync::Mutex::new(Vec::new());

impl ExternalModel for Recorder {
    fn do_step(
        &mut self,
        t_s: f64,
        _h_s: f64,
        _u: &[f64],
        y: &mut [f64],
    ) -> Result<(), ExternalStepError> {
        POINTS.lock().unwrap().push(t_s);
        y[0] = 0.0;
        Ok(())
    }
}

#[derive(Debug)]
struct RecorderHost;

impl ExternalHost for RecorderHost {
    fn instantiate(
        &self,
        _block: &FmuBlock,
        start_s: f64,
        _inputs: &[f64],
    ) -> Result<(Box<dyn ExternalModel>, Vec<f64>), ExternalInstantiateError> {
        POINTS.lock().unwrap().push(start_s);
        Ok((Box::new(Recorder), vec![0.0]))
    }
}

static RECORDER: RecorderHost = RecorderHost;

#[test]
fn communication_points_start_at_the_models_start_time() {
    // 7 ms does not divide the trim's start frame (150 000): the points count from it
    let scen = scenario(&EXTRA_IFE.replace("step_s = 0.005", "step_s = 0.007")).unwrap();
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    p.attach_externals(&RECORDER).unwrap();
    for _ in 0..15 {
        p.step_frame(&Commands::default());
    }
    let pts = POINTS.lock().unwrap().clone();
    let want = [150.0, 150.0, 150.007, 150.014];
    assert_eq!(pts.len(), want.len(), "{pts:?}");
    for (a, b) in pts.iter().zip(want) {
        assert!((a - b).abs() < 1e-9, "{pts:?}");
    }
}

/// Returns its time since the start, in kW-scale-free units: `1000 (t + h - t0)` W.
struct Clock {
    t0: f64,
}

impl ExternalModel for Clock {
    fn do_step(
        &mut self,
        t_s: f64,
        h_s: f64,
        _u: &[f64],
        y: &mut [f64],
    ) -> Result<(), ExternalStepError> {
        y[0] = 1000.0 * (t_s + h_s - self.t0);
        Ok(())
    }
}

#[derive(Debug)]
struct ClockHost;

impl ExternalHost for ClockHost {
    fn instantiate(
        &self,
        _block: &FmuBlock,
        start_s: f64,
        _inputs: &[f64],
    ) -> Result<(Box<dyn ExternalModel>, Vec<f64>), ExternalInstantiateError> {
        Ok((Box::new(Clock { t0: start_s }), vec![0.0]))
    }
}

static CLOCK: ClockHost = ClockHost;

#[test]
fn the_plant_uses_the_fmus_values_of_the_last_communication_point() {
    let scen = scenario(EXTRA_IFE).unwrap();
    let base = Scenario::load(root().join("scenarios/paper.toml")).unwrap();
    let mut with = Plant::new(&scen);
    let mut without = Plant::new(&base);
    with.trim().unwrap();
    without.trim().unwrap();
    with.attach_externals(&CLOCK).unwrap();
    // frames 0..=25 after the start: the one at 25 ms is the 6th communication point
    for _ in 0..26 {
        with.step_frame(&Commands::default());
        without.step_frame(&Commands::default());
    }
    let extra_w = 1e3
        * (with.measurements().channels[ch::IFE].power_kw
            - without.measurements().channels[ch::IFE].power_kw);
    // in force at t0 + 25 ms: the FMU's value for t0 + 25 ms (25 W), not for t0 + 30 ms
    assert!((extra_w - 25.0).abs() < 1.0, "{extra_w} W");
}
