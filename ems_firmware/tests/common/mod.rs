//! A small plant stand-in for the firmware's tests: the loads of Table 3 on
//! a 270 V bus, an IPS that switches on at test start and cycles its
//! de-icing zones, flight-control manoeuvre peaks, and an ECS whose power
//! follows the cap of its commanded mode with a first-order lag. Plant step
//! 1 ms, EMS period 10 ms. It is not the plant emulator: just enough physics
//! to replay the paper's section 3.2 narrative.
#![allow(dead_code, clippy::unwrap_used, clippy::indexing_slicing)]

use ems_firmware::{
    CHANNEL_COUNT, Channel, CriticalChannel, EcsMode, Ems, EmsConfig, EmsInputs, EmsOutputs,
    InputHealth, SheddableChannel, SspcCardHealth, SspcState,
};

pub const BUS_V: f64 = 270.0;
pub const PLANT_STEP_US: u64 = 1_000;
pub const EMS_PERIOD_US: u64 = 10_000;
/// Test start: the IPS is enabled (Table 2).
pub const IPS_ON_S: f64 = 150.0;
/// First flight-control manoeuvre.
pub const FCS_FIRST_S: f64 = 160.0;
/// ECS power caps per mode (kW): 75 kW times the plant emulator's mode flow fractions.
pub const ECS_CAP_KW: [f64; 5] = [75.0, 64.5, 55.3, 48.3, 42.0];
/// ECS first-order lag (s).
pub const ECS_TAU_S: f64 = 5.0;

/// One EMS period as the test sees it.
#[derive(Debug, Clone, Copy)]
pub struct Snap {
    pub t_s: f64,
    /// Instantaneous total at the end of the period (kW).
    pub total_kw: f64,
    /// Peak of the instantaneous total within the period (kW).
    pub peak_kw: f64,
    pub ecs_kw: f64,
    pub out: EmsOutputs,
    /// The ECS mode command of the period before.
    pub prev_ecs_mode: EcsMode,
    /// Sheddable channels below full supply whose load draws now (an idle
    /// de-icing zone pre-faded by the predictive guard does not count).
    pub drawing_shed: u8,
}

impl Snap {
    pub fn supply(&self, ch: SheddableChannel) -> f32 {
        self.out.supply.get(ch).get()
    }
    pub fn abc_at(&self, f: f32) -> bool {
        [
            SheddableChannel::EquipFurn,
            SheddableChannel::IntLights,
            SheddableChannel::Ife,
        ]
        .iter()
        .all(|c| self.supply(*c) == f)
    }
    pub fn any_ips_faded(&self) -> bool {
        SheddableChannel::ALL
            .iter()
            .any(|c| c.is_ips() && self.supply(*c) < 1.0)
    }
}

/// Figures of one run over the test phase (from IPS on to the end).
#[derive(Debug, Clone, Copy, Default)]
pub struct Figures {
    pub peak_kw: f64,
    /// Peak from 1 s after the IPS switch-on (without its step).
    pub peak_after_switch_on_kw: f64,
    pub peak_no_ems_kw: f64,
    pub mean_kw: f64,
    pub first_crossing_s: Option<f64>,
    pub time_above_s: f64,
    pub sspc_switchings: u32,
    pub ecs_mode_changes: u32,
    pub ecs_min_kw: f64,
    pub critical_reductions: u32,
}

/// Severe icing (two de-icing zones at once) in this window (s).
pub const SEVERE_ICING_S: (f64, f64) = (420.0, 510.0);
/// De-icing zone heating time (s), one zone after the other.
pub const ZONE_ON_S: f64 = 15.0;

/// The stand-in's demand at full supply, per channel (kW), at time `t`:
/// Table 3 loads, the IPS as the plant emulator splits it (parting strips
/// 20 kW, de-icing zones 15 kW each, one zone at a time, two in severe
/// icing), switched on as a step at test start.
pub fn demand_kw(ch: Channel, t: f64) -> f64 {
    let zone = |k: i64| {
        if t < IPS_ON_S {
            return 0.0;
        }
        let slot = ((t - IPS_ON_S) / ZONE_ON_S).floor() as i64;
        let severe = t >= SEVERE_ICING_S.0 && t < SEVERE_ICING_S.1;
        let on = slot % 3 == k || (severe && (slot + 1) % 3 == k);
        if on { 15.0 } else { 0.0 }
    };
    match ch {
        Channel::EquipFurn => 3.0,
        Channel::IntLights => 2.0,
        Channel::Ife => 1.0,
        Channel::IpsParting => {
            if t < IPS_ON_S {
                0.0
            } else {
                20.0
            }
        }
        Channel::IpsZone1 => zone(0),
        Channel::IpsZone2 => zone(1),
        Channel::IpsZone3 => zone(2),
        Channel::Ecs => 75.0, // cold day: the demand is the FULL cap
        Channel::Fcs => {
            // Manoeuvres every 25 s: ramp to 20 kW in 0.3 s, hold 0.9 s, ramp down 0.3 s.
            if t < FCS_FIRST_S {
                return 4.0;
            }
            let x = (t - FCS_FIRST_S) % 25.0;
            let peak = 16.0;
            4.0 + if x < 0.3 {
                peak * x / 0.3
            } else if x < 1.2 {
                peak
            } else if x < 1.5 {
                peak * (1.5 - x) / 0.3
            } else {
                0.0
            }
        }
        Channel::Lgs => 0.0,
        Channel::Avionics => 2.0,
    }
}

/// The stand-in plant.
pub struct StandIn {
    pub t_us: u64,
    pub ecs_kw: f64,
    pub ecs_mode: EcsMode,
    pub supply: [f64; CHANNEL_COUNT],
    pub power: [f64; CHANNEL_COUNT],
    pub total_kw: f64,
}

impl StandIn {
    pub fn new() -> Self {
        StandIn {
            t_us: 0,
            ecs_kw: 75.0,
            ecs_mode: EcsMode::Full,
            supply: [1.0; CHANNEL_COUNT],
            power: [0.0; CHANNEL_COUNT],
            total_kw: 0.0,
        }
    }

    /// Applies the commands (the SSPC soft fall/rise of ~200 us is below the plant step).
    pub fn apply(&mut self, out: &EmsOutputs) {
        for ch in Channel::ALL {
            self.supply[ch.index()] = f64::from(out.supply_fraction(ch).get());
        }
        self.ecs_mode = out.ecs_mode;
    }

    /// One plant step.
    pub fn step(&mut self, ems_on: bool) {
        self.t_us += PLANT_STEP_US;
        let t = self.t_us as f64 * 1e-6;
        let dt = PLANT_STEP_US as f64 * 1e-6;
        let cap = if ems_on {
            ECS_CAP_KW[self.ecs_mode as usize]
        } else {
            75.0
        };
        let target = demand_kw(Channel::Ecs, t).min(cap);
        self.ecs_kw += (target - self.ecs_kw) * dt / ECS_TAU_S;
        let mut sum = 0.0;
        for ch in Channel::ALL {
            let f = if ems_on { self.supply[ch.index()] } else { 1.0 };
            let p = match ch {
                Channel::Ecs => self.ecs_kw,
                _ => demand_kw(ch, t) * f * f, // resistive: P ~ V^2
            };
            self.power[ch.index()] = p;
            sum += p;
        }
        let loss = 1.0 + sum / 158.0; // EPGS internal loss, 1..2 kW
        self.total_kw = sum + loss;
    }

    /// What the EMS reads: generator V/I sampled this plant step, card and ECS frames.
    pub fn inputs(&self) -> EmsInputs {
        let mut inp = EmsInputs::default();
        inp.generator.available = true;
        inp.generator.health = InputHealth::Ok;
        inp.generator.voltage_v = BUS_V as f32;
        inp.generator.current_a = (self.total_kw * 1000.0 / BUS_V) as f32;
        inp.generator.sample_time_us = self.t_us;
        inp.sspc_health = SspcCardHealth::all(InputHealth::Ok);
        let t = self.t_us as f64 * 1e-6;
        for ch in Channel::ALL {
            let f = self.supply[ch.index()];
            let enabled = !(matches!(ch.card(), ems_firmware::SspcCard::Ips) && t < IPS_ON_S);
            let m = inp.load_mut(ch).unwrap();
            m.power_kw = self.power[ch.index()] as f32;
            m.voltage_v = (BUS_V * f) as f32;
            m.current_a = if f > 0.0 {
                (self.power[ch.index()] * 1000.0 / (BUS_V * f)) as f32
            } else {
                0.0
            };
            m.state = if !enabled || f == 0.0 {
                SspcState::Off
            } else if f < 1.0 {
                SspcState::Faded
            } else {
                SspcState::On
            };
        }
        inp.ecs.health = InputHealth::Ok;
        inp.ecs.actual_mode = self.ecs_mode;
        inp.ecs.power_kw = self.ecs_kw as f32;
        inp.ecs.min_mode_allowed = EcsMode::Min;
        inp.ecs.stall_margin_low = self.ecs_mode == EcsMode::Min;
        inp.ecs.cabin_temp_oor = false;
        inp
    }
}

/// Runs the stand-in with the EMS for `end_s` seconds; returns one snapshot
/// per EMS period and the figures of the test phase.
pub fn run(config: EmsConfig, end_s: f64) -> (Vec<Snap>, Figures) {
    let mut ems = Ems::new(config).unwrap();
    let mut plant = StandIn::new();
    let mut no_ems = StandIn::new();
    let mut snaps = Vec::new();
    let mut fig = Figures {
        ecs_min_kw: f64::MAX,
        ..Figures::default()
    };
    let (mut sum, mut n) = (0.0, 0u64);
    let end_us = (end_s * 1e6) as u64;
    let mut out = *ems.outputs();
    let mut peak_in_period: f64 = 0.0;
    while plant.t_us < end_us {
        plant.step(true);
        no_ems.step(false);
        let t = plant.t_us as f64 * 1e-6;
        peak_in_period = peak_in_period.max(plant.total_kw);
        if t >= IPS_ON_S {
            fig.peak_kw = fig.peak_kw.max(plant.total_kw);
            if t >= IPS_ON_S + 1.0 {
                fig.peak_after_switch_on_kw = fig.peak_after_switch_on_kw.max(plant.total_kw);
            }
            fig.peak_no_ems_kw = fig.peak_no_ems_kw.max(no_ems.total_kw);
            fig.ecs_min_kw = fig.ecs_min_kw.min(plant.ecs_kw);
            sum += plant.total_kw;
            n += 1;
            if plant.total_kw > 105.0 {
                fig.time_above_s += PLANT_STEP_US as f64 * 1e-6;
                fig.first_crossing_s.get_or_insert(t);
            }
        }
        if plant.t_us.is_multiple_of(EMS_PERIOD_US) {
            out = ems.step(plant.t_us, &plant.inputs());
            for c in CriticalChannel::ALL {
                if out.supply_fraction(c.channel()).get() != 1.0 {
                    fig.critical_reductions += 1;
                }
            }
            let prev_ecs_mode = plant.ecs_mode;
            plant.apply(&out);
            let drawing_shed = SheddableChannel::ALL
                .iter()
                .filter(|c| out.supply.get(**c).get() < 1.0 && demand_kw(c.channel(), t) > 0.0)
                .count() as u8;
            snaps.push(Snap {
                prev_ecs_mode,
                drawing_shed,
                t_s: t,
                total_kw: plant.total_kw,
                peak_kw: peak_in_period,
                ecs_kw: plant.ecs_kw,
                out,
            });
            peak_in_period = 0.0;
        }
    }
    fig.mean_kw = sum / n.max(1) as f64;
    fig.sspc_switchings = out.status.sspc_switchings;
    fig.ecs_mode_changes = out.status.ecs_mode_changes;
    (snaps, fig)
}
