//! Cost of one control step on this machine, for both strategies:
//! `cargo run --release -p ems_firmware --example step_cost`.
//!
//! A sawtooth total between 90 and 120 kW keeps the EMS shedding, restoring
//! and moving the ECS; the loads answer their commands (P ~ V^2).
use std::time::Instant;

use ems_firmware::{
    Channel, EcsMode, Ems, EmsConfig, EmsInputs, InputHealth, SspcCardHealth, SspcState, Strategy,
};

fn main() {
    const STEPS: u64 = 1_000_000;
    for strategy in Strategy::ALL {
        let mut ems = match Ems::new(EmsConfig::with_strategy(strategy)) {
            Ok(ems) => ems,
            Err(e) => {
                eprintln!("configuration refused: {e}");
                std::process::exit(1);
            }
        };
        let nominal = ems.config().nominal_kw;
        let mut inputs = EmsInputs::default();
        inputs.generator.available = true;
        inputs.generator.health = InputHealth::Ok;
        inputs.generator.voltage_v = 270.0;
        inputs.sspc_health = SspcCardHealth::all(InputHealth::Ok);
        inputs.ecs.health = InputHealth::Ok;
        inputs.ecs.min_mode_allowed = EcsMode::Min;
        let mut out = *ems.outputs();
        let t0 = Instant::now();
        for k in 0..STEPS {
            let now_us = k * 10_000;
            let kw = 90.0 + 30.0 * ((k % 6_000) as f32 / 6_000.0);
            inputs.generator.current_a = kw * 1000.0 / 270.0;
            inputs.generator.sample_time_us = now_us;
            inputs.ecs.actual_mode = out.ecs_mode;
            for (ch, f) in out.supply.iter() {
                if let Some(m) = inputs.load_mut(ch.channel()) {
                    let f = f.get();
                    m.power_kw = nominal[ch.index()] * f * f;
                    m.state = if f < 1.0 {
                        SspcState::Faded
                    } else {
                        SspcState::On
                    };
                }
            }
            if let Some(m) = inputs.load_mut(Channel::Fcs) {
                m.state = SspcState::On;
            }
            out = ems.step(now_us, &inputs);
        }
        let dt = t0.elapsed();
        println!(
            "{strategy:?}: {:.0} ns per step over {STEPS} steps ({} SSPC switchings, {} ECS mode changes)",
            dt.as_nanos() as f64 / STEPS as f64,
            out.status.sspc_switchings,
            out.status.ecs_mode_changes
        );
    }
}
