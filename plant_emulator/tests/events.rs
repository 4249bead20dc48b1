//! The scenario's event schedule (`[[events]]`): loading and its errors, and the plant
//! applying the events at their frame with the same physics as the fault insertion.

use plant_emulator::engine::Plant;
use plant_emulator::events::{Event, EventKind};
use plant_emulator::mission::Mission;
use plant_emulator::ports::{Commands, Disturbances, ch};
use plant_emulator::scenario::{Scenario, ScenarioLoadError};
use std::path::{Path, PathBuf};

fn paper_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")
}

/// The paper scenario with `epgs_edit` applied to its text and `events` appended.
fn with_events(epgs_edit: &[(&str, &str)], events: &str) -> Result<Scenario, ScenarioLoadError> {
    let mut text = std::fs::read_to_string(paper_path()).unwrap();
    for (from, to) in epgs_edit {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    text.push_str(events);
    Scenario::from_toml_str(&text, &paper_path(), Mission::load)
}

fn err(events: &str) -> String {
    match with_events(&[], events) {
        Ok(_) => panic!("loaded: {events}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn events_load_sorted_and_bad_ones_name_file_line_and_field() {
    let s = with_events(
        &[],
        "\n[[events]]\nt_s = 300.0\nkind = \"load_step\"\nchannel = \"avionics\"\nscale = 1.5\n\
         \n[[events]]\nt_s = 200.0\nkind = \"generator_derate\"\ngenerator = 1\nfraction = 0.5\n",
    )
    .unwrap();
    assert_eq!(
        s.events,
        vec![
            Event {
                t_s: 200.0,
                kind: EventKind::GeneratorDerate {
                    generator: 1,
                    fraction: 0.5
                }
            },
            Event {
                t_s: 300.0,
                kind: EventKind::LoadStep {
                    channel: ch::AVIONICS,
                    scale: 1.5
                }
            },
        ]
    );
    let lines = std::fs::read_to_string(paper_path())
        .unwrap()
        .lines()
        .count();
    let at = |n: usize| format!("paper.toml: line {}: field `events[0].", lines + n);
    let e = err("\n[[events]]\nt_s = 300.0\nkind = \"galley_fire\"\n");
    assert!(
        e.contains(&at(2)) && e.contains("kind`: expected one of generator_fail"),
        "{e}"
    );
    let e = err("\n[[events]]\nt_s = 900.0\nkind = \"generator_fail\"\ngenerator = 1\n");
    assert!(
        e.contains(&at(2)) && e.contains("t_s`: expected a mission time in 0..=600 s"),
        "{e}"
    );
    // the paper's twin has generators 1 and 2 (2 on the failed engine): no generator 3
    let e = err("\n[[events]]\nt_s = 300.0\nkind = \"generator_fail\"\ngenerator = 3\n");
    assert!(
        e.contains("generator`: expected a generator number in 1..=2"),
        "{e}"
    );
    let e = err("\n[[events]]\nt_s = 300.0\nkind = \"load_step\"\nscale = 1.2\n");
    assert!(e.contains("channel`: expected a channel for kind"), "{e}");
    let e =
        err("\n[[events]]\nt_s = 300.0\nkind = \"load_step\"\nchannel = \"galley\"\nscale = 1.2\n");
    assert!(
        e.contains("channel`: expected a channel of docs/channels.md in lower case (equip_furn"),
        "{e}"
    );
    let e = err(
        "\n[[events]]\nt_s = 300.0\nkind = \"generator_fail\"\ngenerator = 1\nfraction = 0.5\n",
    );
    assert!(
        e.contains("fraction`: expected no `fraction` for kind \"generator_fail\""),
        "{e}"
    );
    // an unknown key is the TOML schema's error, with its line
    let Err(e) = with_events(
        &[],
        "\n[[events]]\nt_s = 300.0\nkind = \"generator_fail\"\ngen = 1\n",
    ) else {
        panic!("an unknown key loaded");
    };
    assert!(matches!(e, ScenarioLoadError::Syntax { .. }), "{e}");
    assert!(
        e.to_string().contains(&format!("(line {})", lines + 5)),
        "{e}"
    );
}

/// Steps from trim to `until_s` with full commands, every frame's measurements.
fn run(plant: &mut Plant, until_s: f64, mut each: impl FnMut(&mut Plant)) -> Vec<[u64; 4]> {
    plant.trim().unwrap();
    let cmd = Commands::default();
    let mut out = Vec::new();
    while plant.t_s() < until_s - 1e-9 {
        each(plant);
        plant.step_frame(&cmd);
        let m = plant.measurements();
        out.push([
            m.total_power_kw.to_bits(),
            m.gen_voltage_v.to_bits(),
            m.gen_current_a.to_bits(),
            m.channels[ch::AVIONICS].power_kw.to_bits(),
        ]);
    }
    out
}

#[test]
fn an_event_is_the_fault_insertions_physics_at_its_frame_bit_for_bit() {
    let scen = with_events(
        &[],
        "\n[[events]]\nt_s = 152.0\nkind = \"generator_derate\"\ngenerator = 1\nfraction = 0.5\n\
         \n[[events]]\nt_s = 153.5\nkind = \"load_step\"\nchannel = \"avionics\"\nscale = 1.5\n",
    )
    .unwrap();
    let plain = with_events(&[], "").unwrap();
    let by_events = run(&mut Plant::new(&scen), 156.0, |_| {});
    let by_fiu = run(&mut Plant::new(&plain), 156.0, |p| {
        let t = p.t_s();
        let mut d = Disturbances::default();
        if t >= 152.0 - 1e-9 {
            d.gen_rating_fraction = 0.5;
        }
        if t >= 153.5 - 1e-9 {
            d.load_scale[ch::AVIONICS] = 1.5;
        }
        p.set_disturbances(&d);
    });
    assert_eq!(by_events.len(), 6000);
    assert!(by_events == by_fiu, "the traces differ");
    // and the events did something: the avionics draw 1.5 x after 153.5 s
    let before = f64::from_bits(by_events[1400][3]);
    let after = f64::from_bits(by_events[5999][3]);
    assert!((after / before - 1.5).abs() < 0.02, "{before} -> {after}");
}

#[test]
fn the_only_generator_lost_and_restored_takes_the_bus_down_and_back() {
    let scen = with_events(
        &[],
        "\n[[events]]\nt_s = 151.0\nkind = \"generator_fail\"\ngenerator = 1\n\
         \n[[events]]\nt_s = 151.5\nkind = \"generator_restore\"\ngenerator = 1\n",
    )
    .unwrap();
    let mut p = Plant::new(&scen);
    let tr = run(&mut p, 156.0, |_| {});
    let v = |i: usize| f64::from_bits(tr[i][1]);
    assert!(v(900) > 260.0, "before: {}", v(900));
    assert!(v(1400) < 50.0, "off line: {}", v(1400));
    assert!(v(5999) > 260.0, "re-excited: {}", v(5999));
    assert!(!p.disturbances().sspc_open.iter().any(|o| *o));
}

#[test]
fn one_of_two_generators_lost_mid_flight_leaves_half_the_rating_and_a_normal_bus() {
    let two = [("engine_failed = true", "engine_failed = false")];
    let scen = with_events(
        &two,
        "\n[[events]]\nt_s = 152.0\nkind = \"engine_fail\"\nengine = 2\n",
    )
    .unwrap();
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    assert_eq!(p.generators_online(), 2);
    let cmd = Commands::default();
    let mut v_min: f64 = f64::INFINITY;
    while p.t_s() < 155.0 {
        p.step_frame(&cmd);
        if p.t_s() > 152.0 {
            v_min = v_min.min(p.measurements().gen_voltage_v);
        }
    }
    assert_eq!(p.generators_online(), 1);
    assert_eq!(p.disturbances().gen_rating_fraction, 0.5);
    assert!(p.disturbances().gen_online);
    // one 160 kW machine with its 1.5 pu limit carries the ~120 kW of the test start
    assert!(v_min > 250.0, "bus voltage fell to {v_min} V");
}

#[test]
fn events_before_the_test_start_are_in_force_at_trim() {
    let scen = with_events(
        &[],
        "\n[[events]]\nt_s = 100.0\nkind = \"sspc_fail_open\"\nchannel = \"ife\"\n",
    )
    .unwrap();
    let mut p = Plant::new(&scen);
    p.trim().unwrap();
    p.step_frame(&Commands::default());
    assert!(p.disturbances().sspc_open[ch::IFE]);
    assert_eq!(p.measurements().channels[ch::IFE].power_kw, 0.0);
}
