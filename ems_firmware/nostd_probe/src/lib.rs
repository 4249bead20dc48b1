//! A `#![no_std]` staticlib that builds an [`Ems`] and steps it: if `std`
//! leaks into `ems_firmware` through any dependency or feature, this crate
//! fails to build (duplicate `panic_impl` lang item) or the archive needs std
//! symbols at link time (checked by `ems_firmware/tests/nostd_probe.rs`).
#![no_std]

use core::panic::PanicInfo;
use ems_firmware::{
    Channel, Ems, EmsConfig, EmsInputs, InputHealth, SspcCardHealth, SspcState, Strategy,
};

#[panic_handler]
fn panic(_info: &PanicInfo<'_>) -> ! {
    // A real board would latch a fault and wait for the watchdog.
    loop {
        core::hint::spin_loop();
    }
}

/// Size of the EMS state in bytes.
// SAFETY: the only `unsafe` here is `no_mangle`: these names are unique in
// the probe and in everything it links (checked by the link test).
#[unsafe(no_mangle)]
pub extern "C" fn ems_probe_state_size() -> usize {
    core::mem::size_of::<Ems>()
}

/// Builds an EMS (paper strategy if `predictive == 0`), runs `steps` control
/// periods of 10 ms at `current_a` on a 270 V bus, returns the ECS mode
/// command times 16 plus the shed level, or -1 if the configuration is refused.
// SAFETY: as above, a unique exported name.
#[unsafe(no_mangle)]
pub extern "C" fn ems_probe_run(predictive: u32, steps: u32, current_a: f32) -> i32 {
    let strategy = if predictive == 0 {
        Strategy::PaperThreshold
    } else {
        Strategy::Predictive
    };
    let Ok(mut ems) = Ems::new(EmsConfig::with_strategy(strategy)) else {
        return -1;
    };
    let mut inputs = EmsInputs::default();
    inputs.generator.available = true;
    inputs.generator.health = InputHealth::Ok;
    inputs.generator.voltage_v = 270.0;
    inputs.generator.current_a = current_a;
    inputs.sspc_health = SspcCardHealth::all(InputHealth::Ok);
    inputs.ecs.health = InputHealth::Ok;
    inputs.ecs.min_mode_allowed = ems_firmware::EcsMode::Min;
    for ch in Channel::ALL {
        if let Some(m) = inputs.load_mut(ch) {
            m.state = SspcState::On;
        }
    }
    let mut out = *ems.outputs();
    for k in 0..u64::from(steps) {
        let now_us = k.saturating_mul(10_000);
        inputs.generator.sample_time_us = now_us;
        inputs.ecs.actual_mode = out.ecs_mode;
        out = ems.step(now_us, &inputs);
    }
    i32::from(out.ecs_mode.raw())
        .saturating_mul(16)
        .saturating_add(i32::from(out.status.shed_level))
}
