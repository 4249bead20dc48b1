//! Property tests over random input sequences, for both strategies:
//!
//! 1. no panic for any f32 inputs (NaN, inf, negative) and any time sequence
//!    (backwards, repeated, jumps up to `u64::MAX`);
//! 2. critical channels always at full supply (by construction: observed
//!    through `EmsOutputs::supply_fraction`);
//! 3. commands always within range: every sheddable channel within
//!    `[floor, 1]` (IPS never below 50 %), status numbers finite, the shed
//!    level equal to the number of faded channels;
//! 4. no SSPC command changes faster than `sspc_dwell_us`, no ECS mode change
//!    faster than `ecs_dwell_us` (except a raise forced by the ECS's
//!    `min_mode_allowed`), on the firmware's monotonic time (the sum of the
//!    forward steps of `now_us`);
//! 5. the ECS command is never below the ECS's `min_mode_allowed` while the
//!    ECS input is healthy;
//! 6. with no overload for long enough (healthy inputs, 50 kW, every load
//!    drawing), everything is restored: all channels at full supply, the
//!    ECS at FULL.
use ems_firmware::{
    CHANNEL_COUNT, Channel, CriticalChannel, EcsMode, Ems, EmsConfig, EmsInputs, EmsOutputs,
    EmsState, EventKind, InputHealth, LoadMeasurement, PAPER_LIMIT_FRACTION, SheddableChannel,
    SspcCardHealth, SspcState, Strategy as EmsStrategy, SupplyFraction,
};
use proptest::prelude::*;

fn arb_f32(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => lo..hi,
        1 => any::<f32>(),
        1 => prop::sample::select(vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            -1.0,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            1e-40,
        ]),
    ]
}

fn arb_health() -> impl Strategy<Value = InputHealth> {
    prop_oneof![8 => Just(InputHealth::Ok), 1 => Just(InputHealth::Stale), 1 => Just(InputHealth::Corrupt)]
}

fn arb_mode() -> impl Strategy<Value = EcsMode> {
    (0u8..5).prop_map(|r| EcsMode::from_raw(r).unwrap())
}

fn arb_load() -> impl Strategy<Value = LoadMeasurement> {
    (
        arb_f32(-1.0, 30.0),
        arb_f32(-10.0, 120.0),
        arb_f32(0.0, 300.0),
        0u8..7,
    )
        .prop_map(|(p, i, v, s)| LoadMeasurement {
            power_kw: p,
            current_a: i,
            voltage_v: v,
            state: SspcState::from_raw(s).unwrap(),
        })
}

/// How `now_us` moves from one step to the next.
#[derive(Debug, Clone, Copy)]
enum TimeStep {
    Forward(u64),
    Same,
    Back(u64),
    Jump(u64),
}

fn arb_time_step(max_jump: u64) -> impl Strategy<Value = TimeStep> {
    prop_oneof![
        12 => (1u64..60_000).prop_map(TimeStep::Forward),
        1 => Just(TimeStep::Same),
        1 => (0u64..10_000_000).prop_map(TimeStep::Back),
        1 => (0u64..=max_jump).prop_map(TimeStep::Jump),
    ]
}

fn apply_time(now: u64, dt: TimeStep) -> u64 {
    match dt {
        TimeStep::Forward(d) => now.saturating_add(d),
        TimeStep::Same => now,
        TimeStep::Back(d) => now.saturating_sub(d),
        TimeStep::Jump(to) => to,
    }
}

#[derive(Debug, Clone)]
struct Step {
    dt: TimeStep,
    /// Generator sample age relative to `now_us` (negative: from the future).
    sample_age_us: i64,
    inputs: EmsInputs,
}

prop_compose! {
    fn arb_inputs()(
        current_a in arb_f32(0.0, 600.0),
        voltage_v in arb_f32(250.0, 290.0),
        available in prop::bool::weighted(0.95),
        gen_health in arb_health(),
        loads in prop::collection::vec(arb_load(), CHANNEL_COUNT),
        cab in arb_health(), ips in arb_health(), ess in arb_health(),
        actual_mode in arb_mode(),
        ecs_power in arb_f32(0.0, 80.0),
        stall in prop::bool::weighted(0.1),
        oor in prop::bool::weighted(0.1),
        min_mode in prop_oneof![4 => Just(EcsMode::Min), 1 => arb_mode()],
        ecs_health in arb_health(),
        gens in prop_oneof![1 => Just(0u8), 8 => 1u8..3, 1 => any::<u8>()],
        available_kw in arb_f32(0.0, 400.0),
        short_time_kw in arb_f32(0.0, 600.0),
        cap_health in arb_health(),
    ) -> EmsInputs {
        let mut inp = EmsInputs::default();
        inp.generator.current_a = current_a;
        inp.generator.voltage_v = voltage_v;
        inp.generator.available = available;
        inp.generator.health = gen_health;
        for (slot, l) in inp.loads.iter_mut().zip(loads) {
            *slot = l;
        }
        inp.sspc_health = SspcCardHealth { cab, ips, ess };
        inp.ecs.actual_mode = actual_mode;
        inp.ecs.power_kw = ecs_power;
        inp.ecs.stall_margin_low = stall;
        inp.ecs.cabin_temp_oor = oor;
        inp.ecs.min_mode_allowed = min_mode;
        inp.ecs.health = ecs_health;
        inp.capability.generators_online = gens;
        inp.capability.available_kw = available_kw;
        inp.capability.short_time_kw = short_time_kw;
        inp.capability.health = cap_health;
        inp
    }
}

fn arb_step(max_jump: u64) -> impl Strategy<Value = Step> {
    (
        arb_time_step(max_jump),
        prop_oneof![8 => 0i64..20_000, 1 => -100_000i64..0, 1 => 0i64..10_000_000],
        arb_inputs(),
    )
        .prop_map(|(dt, sample_age_us, inputs)| Step {
            dt,
            sample_age_us,
            inputs,
        })
}

fn arb_strategy() -> impl Strategy<Value = EmsStrategy> {
    prop_oneof![
        Just(EmsStrategy::PaperThreshold),
        Just(EmsStrategy::Predictive)
    ]
}

/// Checks of one step's outputs that need no history.
fn check_ranges(out: &EmsOutputs) -> Result<(), TestCaseError> {
    for c in CriticalChannel::ALL {
        prop_assert_eq!(out.supply_fraction(c.channel()), SupplyFraction::FULL);
    }
    let mut faded = 0;
    for (ch, f) in out.supply.iter() {
        let v = f.get();
        prop_assert!(
            v.is_finite() && v >= ch.floor().get() && v <= 1.0,
            "{:?} at {}",
            ch,
            v
        );
        if v < 1.0 {
            faded += 1;
        }
        prop_assert_eq!(out.supply_fraction(ch.channel()), f);
    }
    prop_assert_eq!(out.status.shed_level, faded);
    prop_assert!(out.status.power_kw.is_finite());
    prop_assert!(out.status.rate_kw_per_s.is_finite());
    Ok(())
}

/// Runs a sequence, checking properties 1-5; returns the EMS and the time.
fn run_checked(
    strategy: EmsStrategy,
    start_us: u64,
    steps: &[Step],
) -> Result<(Ems, u64), TestCaseError> {
    let cfg = EmsConfig::with_strategy(strategy);
    let sspc_dwell = u64::from(cfg.sspc_dwell_us);
    let ecs_dwell = u64::from(cfg.ecs_dwell_us);
    let mut ems = Ems::new(cfg).unwrap();
    let mut now = start_us;
    let mut mono: u64 = 0;
    let mut first = true;
    let mut last_change: [Option<u64>; 7] = [None; 7];
    let mut last_ecs_change: Option<u64> = None;
    let mut prev = *ems.outputs();
    for step in steps {
        let next = apply_time(now, step.dt);
        if !first {
            mono = mono.saturating_add(next.saturating_sub(now));
        }
        first = false;
        now = next;
        let mut inputs = step.inputs;
        inputs.generator.sample_time_us = if step.sample_age_us >= 0 {
            now.saturating_sub(step.sample_age_us as u64)
        } else {
            now.saturating_add(step.sample_age_us.unsigned_abs())
        };
        let out = ems.step(now, &inputs);
        check_ranges(&out)?;
        // The limit: finite, never negative; the rule's fraction of a capability the
        // firmware can use, else the configured threshold (no NaN, no out-of-range
        // value, no unhealthy frame moves it).
        let lim = out.status.limit_kw;
        prop_assert!(lim.is_finite() && lim >= 0.0, "limit {}", lim);
        let cap = &inputs.capability;
        let usable = cap.health.is_ok()
            && cap.available_kw.is_finite()
            && cap.available_kw >= 0.0
            && cap.available_kw <= 200.0 * f32::from(cap.generators_online.max(1))
            && (cap.generators_online > 0 || cap.available_kw == 0.0);
        if usable {
            prop_assert_eq!(lim, PAPER_LIMIT_FRACTION * cap.available_kw);
        } else {
            prop_assert_eq!(lim, ems.config().threshold_kw);
        }
        for ch in SheddableChannel::ALL {
            if out.supply.get(ch) != prev.supply.get(ch) {
                if let Some(t) = last_change[ch.index()] {
                    prop_assert!(
                        mono - t >= sspc_dwell,
                        "{:?} changed after {} us",
                        ch,
                        mono - t
                    );
                }
                last_change[ch.index()] = Some(mono);
            }
        }
        if out.ecs_mode != prev.ecs_mode {
            let forced = matches!(ems.events().last().map(|e| e.kind), Some(EventKind::EcsForced(m)) if m == out.ecs_mode);
            if forced {
                prop_assert!(out.ecs_mode < prev.ecs_mode, "a forced change is a raise");
                prop_assert_eq!(out.ecs_mode, inputs.ecs.min_mode_allowed);
            } else {
                prop_assert_eq!(
                    out.ecs_mode.raw().abs_diff(prev.ecs_mode.raw()),
                    1,
                    "one step at a time"
                );
                if let Some(t) = last_ecs_change {
                    prop_assert!(mono - t >= ecs_dwell, "ECS changed after {} us", mono - t);
                }
            }
            last_ecs_change = Some(mono);
        }
        if out.status.health.ecs.is_ok() {
            prop_assert!(
                out.ecs_mode <= inputs.ecs.min_mode_allowed,
                "below min_mode_allowed"
            );
        }
        prev = out;
    }
    Ok((ems, now))
}

/// Healthy, 50 kW in total, every load drawing (2.5 kW: not idle, so the
/// predictive switch-on guard has no system that is off to make room for),
/// ECS flags clear.
fn quiet_inputs(now: u64, ecs_cmd: EcsMode) -> EmsInputs {
    let mut inp = EmsInputs::default();
    inp.generator.available = true;
    inp.generator.health = InputHealth::Ok;
    inp.generator.voltage_v = 270.0;
    inp.generator.current_a = 50_000.0 / 270.0;
    inp.generator.sample_time_us = now;
    inp.sspc_health = SspcCardHealth::all(InputHealth::Ok);
    for ch in Channel::ALL {
        let m = inp.load_mut(ch).unwrap();
        m.power_kw = 2.5;
        m.voltage_v = 270.0;
        m.current_a = 9.3;
        m.state = SspcState::On;
    }
    inp.ecs.health = InputHealth::Ok;
    inp.ecs.actual_mode = ecs_cmd;
    inp.ecs.power_kw = 30.0;
    inp.ecs.min_mode_allowed = EcsMode::Min;
    inp
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Properties 1-5 over arbitrary inputs and arbitrary time (jumps anywhere in u64).
    #[test]
    fn invariants_hold_for_any_inputs_and_time(
        strategy in arb_strategy(),
        start in prop_oneof![Just(0u64), any::<u64>()],
        steps in prop::collection::vec(arb_step(u64::MAX), 1..400),
    ) {
        run_checked(strategy, start, &steps)?;
    }

}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Properties 1-5 over long, mostly realistic sequences (time stays far from u64::MAX).
    #[test]
    fn invariants_hold_over_long_sequences(
        strategy in arb_strategy(),
        steps in prop::collection::vec(arb_step(1 << 40), 500..1500),
    ) {
        run_checked(strategy, 0, &steps)?;
    }

}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Property 6: whatever happened before, 3 minutes of healthy inputs at
    /// 50 kW restore every channel and bring the ECS back to FULL.
    #[test]
    fn no_overload_for_long_enough_restores_everything(
        strategy in arb_strategy(),
        steps in prop::collection::vec(arb_step(1 << 40), 1..300),
    ) {
        let (mut ems, mut now) = run_checked(strategy, 0, &steps)?;
        let mut out = *ems.outputs();
        for _ in 0..18_000 {
            now += 10_000;
            out = ems.step(now, &quiet_inputs(now, out.ecs_mode));
            check_ranges(&out)?;
        }
        for (ch, f) in out.supply.iter() {
            prop_assert_eq!(f, SupplyFraction::FULL, "{:?} not restored", ch);
        }
        prop_assert_eq!(out.ecs_mode, EcsMode::Full);
        prop_assert_eq!(out.status.state, EmsState::Monitoring);
        prop_assert!(!out.status.overload);
    }
}
