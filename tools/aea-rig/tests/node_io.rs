//! The plant's frames decode into the firmware's inputs, the EMS's frames into the
//! plant's commands, E2E protected both ways, and the SSPC watchdog falls to its safe state.

use aea_rig::ems_io::{EmsCanRx, EmsCanTx};
use aea_rig::plant_io::{PlantCanRx, PlantCanTx, PlantContext, SAFE_STATE};
use aea_rig::{CanFrame, CanId, ems_ids_due, plant_ids_due};
use can_dbc::codec::{Decoded, Encoder, message_by_name};
use can_dbc::e2e::E2eSender;
use ems_firmware::{Channel, EcsMode, Ems, EmsConfig, InputHealth, SspcCard, SspcState};
use plant_emulator::ports::{Measurements, SspcState as PlantState, ch};

fn measurements() -> Measurements {
    let mut m = Measurements {
        t_s: 200.0,
        frame: 200_000,
        gen_current_a: 370.0,
        gen_voltage_v: 269.5,
        gen_available: true,
        ..Default::default()
    };
    for (i, c) in m.channels.iter_mut().enumerate() {
        c.power_kw = 1.0 + i as f64;
        c.current_a = c.power_kw * 1000.0 / 269.5;
        c.voltage_v = 269.5;
        c.state = PlantState::On;
        c.supply_fraction = 1.0;
    }
    m.channels[ch::IFE].state = PlantState::Faded;
    m.channels[ch::IFE].supply_fraction = 0.5;
    m.ecs.actual_mode = EcsMode::Eco2.raw();
    m.ecs.min_mode_allowed = EcsMode::Eco3.raw();
    m.ecs.power_kw = 55.25;
    m.ecs.stall_margin_low = true;
    m.total_power_kw = 99.7;
    m
}

/// Every frame the plant's nodes send at frame 0 for `m`.
fn plant_frames_at_0(m: &Measurements) -> Vec<CanFrame> {
    let mut tx = PlantCanTx::new(PlantContext {
        engine_failed: true,
        test_start_s: 150.0,
    });
    let mut frames = Vec::new();
    tx.frames_due(0, m, &mut frames);
    frames
}

#[test]
fn plant_frames_become_firmware_inputs() {
    let m = measurements();
    let frames = plant_frames_at_0(&m);
    let mut ids: Vec<u32> = frames.iter().map(|f| f.id().raw()).collect();
    ids.sort_unstable();
    let mut due = plant_ids_due(0);
    due.sort_unstable();
    assert_eq!(ids, due, "frame 0 carries every periodic plant message");

    let mut rx = EmsCanRx::new();
    for f in &frames {
        rx.on_frame(0, f);
    }
    assert_eq!(rx.stats().rejected, 0);
    rx.on_analog(0, 370.0, 269.5);
    let inp = *rx.inputs(0);
    assert!(inp.generator.available);
    assert_eq!(inp.generator.health, InputHealth::Ok);
    assert_eq!(inp.sspc_health.cab, InputHealth::Ok);
    assert_eq!(inp.ecs.health, InputHealth::Ok);
    assert_eq!(inp.ecs.actual_mode, EcsMode::Eco2);
    assert_eq!(inp.ecs.min_mode_allowed, EcsMode::Eco3);
    assert!(inp.ecs.stall_margin_low);
    assert!((inp.ecs.power_kw - 55.25).abs() < 0.006);
    assert_eq!(inp.load(Channel::Ife).state, SspcState::Faded);
    assert!((inp.load(Channel::Avionics).power_kw - 11.0).abs() < 0.006);

    // 3 periods later with nothing new: stale; a corrupted frame: corrupt.
    let later = 3 * 20_000 + 1;
    assert_eq!(rx.inputs(later).sspc_health.cab, InputHealth::Stale);
    let epgs = frames.iter().find(|f| f.id().raw() == 0x020).unwrap();
    let mut bad = epgs.data().to_vec();
    bad[3] ^= 0x10;
    rx.on_frame(1000, &CanFrame::new(CanId::Standard(0x020), &bad).unwrap());
    assert_eq!(rx.inputs(1000).generator.health, InputHealth::Corrupt);
    assert_eq!(rx.stats().rejected, 1);
}

#[test]
fn ems_frames_become_plant_commands_and_spoofs_are_rejected() {
    let mut ems = Ems::new(EmsConfig::default()).unwrap();
    let out = ems.step(0, &Default::default());
    let mut tx = EmsCanTx::new();
    let mut frames = Vec::new();
    tx.frames_due(0, &out, &mut frames);
    let mut ids: Vec<u32> = frames.iter().map(|f| f.id().raw()).collect();
    ids.sort_unstable();
    let mut due = ems_ids_due(0);
    due.sort_unstable();
    assert_eq!(ids, due);

    let mut rx = PlantCanRx::new();
    for f in &frames {
        rx.on_frame(0, f);
    }
    assert_eq!(rx.stats().rejected, 0);
    let c = rx.commands(0);
    for ch in Channel::ALL.into_iter().filter(|c| c.is_commandable()) {
        let want = f64::from(out.supply_fraction(ch).get());
        assert!((c.supply_fraction[ch.index()] - want).abs() < 0.006);
    }

    // A spoofed "all off" with a bad CRC, and a replay of an old frame: both rejected.
    let cab = frames.iter().find(|f| f.id().raw() == 0x010).unwrap();
    let mut spoof = cab.data().to_vec();
    spoof[2] = 0;
    spoof[3] = 0;
    rx.on_frame(1, &CanFrame::new(CanId::Standard(0x010), &spoof).unwrap());
    assert_eq!(rx.stats().masquerades_detected, 0, "a wrong CRC is noise");
    rx.on_frame(2, cab);
    assert_eq!(rx.stats().rejected, 2);
    // The replay repeats the accepted frame's counter 2 ms after it: a second sender.
    // Either frame may be the forged one, so the cab card falls back to what it held
    // before the accepted frame (power-up: full supply) and holds it (latched); the
    // other cards keep their commands.
    assert_eq!(rx.stats().masquerades_detected, 1);
    let held = rx.commands(2);
    for ch in Channel::ALL.into_iter().filter(|c| c.is_commandable()) {
        let want = if ch.card() == SspcCard::Cab {
            1.0
        } else {
            c.supply_fraction[ch.index()]
        };
        assert_eq!(held.supply_fraction[ch.index()], want, "{}", ch.name());
    }
    assert_eq!(held.ecs_mode, c.ecs_mode);

    // Heartbeat silence beyond the watchdog: the safe state, critical loads untouched
    // (they are not in the commands at all), ECS mode held.
    let after = PlantCanRx::WATCHDOG_FRAMES + 1;
    let safe = rx.commands(after);
    assert!(rx.in_safe_state());
    assert_eq!(safe.supply_fraction, SAFE_STATE.supply_fraction);
    // The cabin loads off, the IPS heater mats at full supply.
    for ch in Channel::ALL.into_iter().filter(|c| c.is_commandable()) {
        let want = if ch.card() == SspcCard::Ips { 1.0 } else { 0.0 };
        assert_eq!(safe.supply_fraction[ch.index()], want, "{}", ch.name());
    }
    assert_eq!(safe.ecs_mode, c.ecs_mode);
    assert_eq!(rx.stats().watchdog_trips, 1);
}

#[test]
fn extended_frames_of_the_same_number_are_not_ours() {
    let frames = plant_frames_at_0(&measurements());
    let mut rx = EmsCanRx::new();
    for f in &frames {
        let ext = CanFrame::new(CanId::Extended(f.id().raw()), f.data()).expect("frame");
        rx.on_frame(0, &ext);
    }
    // Neither applied nor held against the E2E receivers: the EMS saw nothing.
    assert_eq!(rx.stats().rejected, 0);
    rx.on_analog(0, 370.0, 269.5);
    assert_ne!(rx.inputs(0).sspc_health.cab, InputHealth::Ok);
}

/// The value of `signal` in the plant's frame `message` at frame 0.
fn plant_signal(frames: &[CanFrame], message: &str, signal: &str) -> f64 {
    let meta = message_by_name(message).expect("message");
    let f = frames
        .iter()
        .find(|f| f.id().raw() == meta.id)
        .expect("frame due");
    Decoded::new(meta.id, f.data())
        .expect("decodes")
        .phys(signal)
        .expect("signal")
}

#[test]
fn refused_command_frames_are_counted_per_receiver_and_reported_on_the_bus() {
    let mut ems = Ems::new(EmsConfig::default()).unwrap();
    let out = ems.step(0, &Default::default());
    let mut frames = Vec::new();
    EmsCanTx::new().frames_due(0, &out, &mut frames);
    let by_name = |n: &str| {
        let id = message_by_name(n).unwrap().id;
        *frames.iter().find(|f| f.id().raw() == id).unwrap()
    };
    let (cab, ips) = (by_name("EMS_SspcCmdCab"), by_name("EMS_SspcCmdIps"));

    let mut rx = PlantCanRx::new();
    // The ECS receiver: a well-protected frame whose mode (5) is outside the table.
    let ecs = message_by_name("EMS_EcsCmd").unwrap();
    let mut enc = Encoder::new(ecs.id).unwrap();
    enc.set_raw_index(ecs.signal_index("EcsModeCmd").unwrap(), 5)
        .unwrap();
    let (data, n) = enc
        .protected_payload(&mut E2eSender::new(ecs.e2e_data_id))
        .unwrap();
    rx.on_frame(
        0,
        &CanFrame::new(CanId::Standard(ecs.id as u16), &data[..n]).unwrap(),
    );
    // The cabin card: two frames with a broken CRC; the IPS card: one good, one repeated.
    for _ in 0..2 {
        let mut bad = cab.data().to_vec();
        bad[2] ^= 0x01;
        rx.on_frame(0, &CanFrame::new(cab.id(), &bad).unwrap());
    }
    rx.on_frame(0, &ips);
    rx.on_frame(1, &ips);
    let s = rx.stats();
    assert_eq!(
        (
            s.cab_rejected,
            s.ips_rejected,
            s.ecs_rejected,
            s.heartbeat_rejected
        ),
        (2, 1, 1, 0)
    );
    assert_eq!(s.rejected, 4);
    assert_eq!(s.accepted, 1);
    // The refused mode was not applied.
    assert_eq!(rx.commands(1).ecs_mode, EcsMode::Full.raw());

    let mut tx = PlantCanTx::new(PlantContext::default());
    tx.report_rx_stats(s);
    let mut plant = Vec::new();
    tx.frames_due(0, &measurements(), &mut plant);
    assert_eq!(plant_signal(&plant, "SSPC_CabState", "CabCmdRejected"), 2.0);
    assert_eq!(plant_signal(&plant, "SSPC_IpsState", "IpsCmdRejected"), 1.0);
    assert_eq!(plant_signal(&plant, "ECS_Status", "EcsCmdRejected"), 1.0);
    // The count wraps at 256, as the DBC says.
    let mut many = s;
    many.cab_rejected = 258;
    tx.report_rx_stats(many);
    plant.clear();
    tx.frames_due(0, &measurements(), &mut plant);
    assert_eq!(plant_signal(&plant, "SSPC_CabState", "CabCmdRejected"), 2.0);
}

/// The in-process rig (`aea simulate --ems on`, and the lock-step rig's timing: every frame
/// on the frame that carries it): the guards never refuse the real senders, so the
/// commands and inputs are exactly the ones Profile 11 alone passed.
#[test]
fn the_guards_never_refuse_the_real_senders_in_lockstep_timing() {
    use aea_rig::inproc::{EmsNode, InProcessRig};
    use plant_emulator::ports::{Commands, Controller};
    let node = EmsNode::new(EmsConfig::default(), 10_000).unwrap();
    let mut rig = InProcessRig::new(PlantContext::default(), node);
    let m = measurements();
    let mut cmd = Commands::default();
    for k in 0..30_000u64 {
        rig.on_frame(k, k as f64 * 1e-3, &m, &mut cmd);
    }
    let (p, e) = (rig.plant().rx_stats(), rig.ems().rx_stats());
    assert!(p.accepted > 5_000 && e.accepted > 30_000, "{p:?} {e:?}");
    assert_eq!((p.rejected, p.masquerades_detected), (0, 0), "{p:?}");
    assert_eq!((e.rejected, e.masquerades_detected), (0, 0), "{e:?}");
}
