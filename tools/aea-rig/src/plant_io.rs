//! The plant's side of the bus: the frames the on-board systems send, and the EMS
//! commands they obey.

use crate::{CanFrame, TxSchedule, put};
use can_dbc::codec::{Decoded, Encoder, message_by_name};
use can_dbc::contract::{self, BusEnvelope, Channel, EcsMode, IpsMode, SspcCard, ecs_mode};
use can_dbc::e2e::guard::E2eGuard;
use plant_emulator::ports::{Commands, FlightPhase, Measurements, N_SHEDDABLE};

/// Nodes of `aea.dbc` that the plant emulator plays.
pub const PLANT_NODES: [&str; 8] = [
    "EPGS", "SSPC_CAB", "SSPC_IPS", "SSPC_ESS", "ECS", "IPS", "CT", "ADC",
];

pub use plant_emulator::record::{BUS_ABNORMAL_V, BUS_NORMAL_V};

/// Facts about the aircraft that are not plant measurements but go on the bus.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlantContext {
    /// One engine failed (the scenario's case).
    pub engine_failed: bool,
    /// Start of the test phase, s (end of the enabling sequence).
    pub test_start_s: f64,
}

/// The periodic frames of the plant's nodes, on the DBC schedule, E2E protected.
pub struct PlantCanTx {
    schedule: TxSchedule,
    ctx: PlantContext,
    rx: CommandRxStats,
}

impl PlantCanTx {
    /// All periodic messages whose sender is a plant node.
    pub fn new(ctx: PlantContext) -> Self {
        Self {
            schedule: TxSchedule::new(|s| PLANT_NODES.contains(&s)),
            ctx,
            rx: CommandRxStats::default(),
        }
    }

    /// The command receivers' counters that the next frames report (`CabCmdRejected`,
    /// `IpsCmdRejected`, `EcsCmdRejected`).
    pub fn report_rx_stats(&mut self, rx: CommandRxStats) {
        self.rx = rx;
    }

    /// Appends the frames due at plant frame `k`, encoded from `m`.
    pub fn frames_due(&mut self, k: u64, m: &Measurements, out: &mut Vec<CanFrame>) {
        let (ctx, rx) = (self.ctx, self.rx);
        self.schedule
            .frames_due(k, |enc, name| fill(enc, name, m, &ctx, &rx), out);
    }
}

fn flag(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// The DBC's `FlightPhase` of the plant's phase (a go-around climbs).
fn dbc_phase(p: FlightPhase) -> contract::FlightPhase {
    match p {
        FlightPhase::Ground => contract::FlightPhase::Ground,
        FlightPhase::Climb | FlightPhase::GoAround => contract::FlightPhase::Climb,
        FlightPhase::Cruise => contract::FlightPhase::Cruise,
        FlightPhase::Approach => contract::FlightPhase::Approach,
    }
}

/// A wrapping 8-bit count, as the `*CmdRejected` signals carry it.
fn wrapping_u8(n: u64) -> f64 {
    (n % 256) as f64
}

/// MIL-STD-704F envelope class of a bus voltage.
pub fn bus_envelope(v: f64) -> BusEnvelope {
    if (BUS_NORMAL_V.0..=BUS_NORMAL_V.1).contains(&v) {
        BusEnvelope::Normal
    } else if (BUS_ABNORMAL_V.0..=BUS_ABNORMAL_V.1).contains(&v) {
        BusEnvelope::Abnormal
    } else {
        BusEnvelope::Emergency
    }
}

fn fill(enc: &mut Encoder, name: &str, m: &Measurements, ctx: &PlantContext, rx: &CommandRxStats) {
    match name {
        "EPGS_Status" => {
            put(enc, "GenVoltage", m.gen_voltage_v);
            put(enc, "GenCurrent", m.gen_current_a);
            put(enc, "GenAvailable", flag(m.gen_available));
            put(enc, "GenTripped", flag(m.gen_tripped));
            put(enc, "GenCurrentLimit", flag(m.gen_current_limit));
            put(enc, "GenDerated", flag(m.gen_derated));
            put(enc, "GenLossPower", m.epgs_loss_kw);
        }
        "EPGS_Capability" => {
            put(enc, "GensOnline", f64::from(m.gens_online.min(15)));
            put(enc, "GenAvailablePower", m.gen_available_kw);
            put(enc, "GenShortTimePower", m.gen_short_time_kw);
        }
        "HVDC_BusStatus" => {
            put(enc, "BusVoltage", m.gen_voltage_v);
            put(enc, "BusTotalPower", m.total_power_kw);
            put(
                enc,
                "BusEnvelope",
                f64::from(bus_envelope(m.gen_voltage_v).raw()),
            );
            put(
                enc,
                "BusUnderVoltage",
                flag(m.gen_voltage_v < BUS_NORMAL_V.0),
            );
            put(
                enc,
                "BusOverVoltage",
                flag(m.gen_voltage_v > BUS_NORMAL_V.1),
            );
        }
        "ECS_Status" => {
            let e = &m.ecs;
            put(enc, "EcsModeActual", f64::from(e.actual_mode));
            put(enc, "EcsMinModeAllowed", f64::from(e.min_mode_allowed));
            put(enc, "EcsStallMarginLow", flag(e.stall_margin_low));
            put(enc, "EcsCabinTempOor", flag(e.cabin_temp_oor));
            put(
                enc,
                "EcsCannotReduce",
                flag(e.actual_mode >= e.min_mode_allowed),
            );
            put(enc, "EcsPower", e.power_kw);
            put(enc, "EcsStallMargin", e.stall_margin);
            put(enc, "EcsCmdRejected", wrapping_u8(rx.ecs_rejected));
        }
        "IPS_Status" => {
            let mode = if m.ips.icing {
                IpsMode::AntiAndDeIce
            } else {
                IpsMode::Off
            };
            put(enc, "IpsMode", f64::from(mode.raw()));
            put(enc, "IpsActiveZone", f64::from(m.ips.active_zones.min(3)));
            put(enc, "IcingDetected", flag(m.ips.icing));
            put(enc, "IpsPower", m.ips.power_kw);
        }
        "CT_CabinStatus" => {
            put(enc, "CabinTemp", m.cabin.cabin_temp_c);
            put(enc, "CockpitTemp", m.cabin.cockpit_temp_c);
            put(enc, "CabinPressure", m.cabin.pressure_mbar);
            put(enc, "CabinTempRef", m.cabin.temp_ref_c);
        }
        "ECS_Thermal" => {
            put(enc, "EcsOutletTemp", m.ecs.outlet_temp_c);
            put(enc, "EcsTargetTemp", m.ecs.target_temp_c);
            put(enc, "EcsMassFlow", m.ecs.outlet_mass_flow_kg_s);
        }
        "ADC_FlightState" => {
            // ft and kn as the DBC carries them (1 ft = 0.3048 m, 1 kn = 1852/3600 m/s).
            put(enc, "Altitude", m.flight.altitude_m / 0.3048);
            put(enc, "TrueAirspeed", m.flight.tas_mps * 3600.0 / 1852.0);
            put(enc, "OutsideAirTemp", m.flight.oat_k);
            put(
                enc,
                "FlightPhase",
                f64::from(dbc_phase(m.flight.phase).raw()),
            );
            put(enc, "EngineFailed", flag(ctx.engine_failed));
            put(enc, "IcingCondition", flag(m.ips.icing));
            put(enc, "GearDown", flag(m.flight.gear_down_cmd));
            put(enc, "TestPhase", flag(m.t_s >= ctx.test_start_s));
            put(enc, "MissionTime", m.t_s);
        }
        _ => {
            if let Some(card) = SspcCard::ALL
                .into_iter()
                .find(|c| c.state_message() == name)
            {
                for &ch in card.channels() {
                    let c = &m.channels[ch.index()];
                    put(enc, ch.state_signal(), f64::from(c.state.raw()));
                    put(enc, ch.actual_signal(), 100.0 * c.supply_fraction);
                }
                match card {
                    SspcCard::Cab => put(enc, "CabCmdRejected", wrapping_u8(rx.cab_rejected)),
                    SspcCard::Ips => put(enc, "IpsCmdRejected", wrapping_u8(rx.ips_rejected)),
                    SspcCard::Ess => {} // no command frame, no receiver
                }
            } else if let Some(ch) = Channel::ALL
                .into_iter()
                .find(|c| c.load_meas_message() == name)
            {
                let c = &m.channels[ch.index()];
                put(enc, "Power", c.power_kw);
                put(enc, "Current", c.current_a);
                put(enc, "Voltage", c.voltage_v);
            }
        }
    }
}

/// What the SSPC cards and the ECS do when the EMS heartbeat stops.
///
/// After [`PlantCanRx::WATCHDOG_FRAMES`] without a valid `EMS_Heartbeat`, the cards fall
/// to their safe state: the non-essential cabin loads A, B, C (equipment, lights,
/// entertainment) switch off, because an unmanaged bus must not carry loads nobody
/// can shed; the IPS heater mats go to full supply, because ice protection is a flight
/// safety function; the ECS keeps its last mode. Critical loads (ECS, FCS, LGS,
/// avionics) are on the essential card, which takes no commands and is always fed.
pub const SAFE_STATE: Commands = Commands {
    supply_fraction: safe_supply(),
    ecs_mode: ecs_mode::FULL,
};

/// The safe supply of each commandable channel: full on the IPS card, off elsewhere.
const fn safe_supply() -> [f64; N_SHEDDABLE] {
    let mut s = [0.0; N_SHEDDABLE];
    let mut i = 0;
    while i < N_SHEDDABLE {
        if matches!(Channel::ALL[i].card(), SspcCard::Ips) {
            s[i] = 1.0;
        }
        i += 1;
    }
    s
}

/// Counters of what the command receivers saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CommandRxStats {
    /// Command frames applied.
    pub accepted: u64,
    /// Frames refused, all receivers: E2E (wrong CRC, repeated, wrong sequence), the
    /// decoder (wrong length), or a value outside its DBC range.
    pub rejected: u64,
    /// Of which `EMS_SspcCmdCab` frames (the cabin card's receiver).
    pub cab_rejected: u64,
    /// Of which `EMS_SspcCmdIps` frames (the IPS card's receiver).
    pub ips_rejected: u64,
    /// Of which `EMS_EcsCmd` frames (the ECS's receiver).
    pub ecs_rejected: u64,
    /// Of which `EMS_Heartbeat` frames (the cards' watchdog).
    pub heartbeat_rejected: u64,
    /// Times the heartbeat watchdog fell to the safe state.
    pub watchdog_trips: u64,
    /// Masquerade detections of the receivers ([`E2eGuard`]: a second sender on a
    /// command identifier), all receivers; each latched its channel for the quiet time.
    pub masquerades_detected: u64,
    /// Command frames refused while their channel was latched (counted in `rejected`).
    pub refused_while_latched: u64,
}

/// One command receiver: its identifier, the guard, and the commands in force before
/// the last frame it accepted (what a detection falls back to: it cannot tell which of
/// the last two frames was the real sender's).
struct RxChannel {
    id: u32,
    guard: E2eGuard,
    before_last: Commands,
    heartbeat_before_last: Option<u64>,
}

/// The SSPC cards' and the ECS's command inputs: E2E checked, with the watchdog.
pub struct PlantCanRx {
    cab: RxChannel,
    ips: RxChannel,
    ecs: RxChannel,
    hb: RxChannel,
    commanded: Commands,
    last_heartbeat_frame: Option<u64>,
    in_safe_state: bool,
    stats: CommandRxStats,
}

/// Which receiver a frame is for (the card's command message name).
#[derive(Clone, Copy)]
enum Which {
    Cab(&'static str),
    Ips(&'static str),
    Ecs,
    Heartbeat,
}

/// A command channel's receiver (`latch`: its commands are held on a detection; the
/// heartbeat's is not latched, its frames are refused one by one and the watchdog runs).
fn rx(name: &str, latch: bool) -> RxChannel {
    let m = message_by_name(name).expect("message of aea.dbc");
    let cycle_us = u64::from(m.cycle_time_ms) * 1000;
    RxChannel {
        id: m.id,
        guard: E2eGuard::new(m.e2e_data_id, 3, cycle_us, latch),
        before_last: Commands::default(),
        heartbeat_before_last: None,
    }
}

impl Default for PlantCanRx {
    fn default() -> Self {
        Self::new()
    }
}

impl PlantCanRx {
    /// Heartbeat watchdog: 5 periods of the 20 ms `EMS_Heartbeat`.
    pub const WATCHDOG_FRAMES: u64 = 100;

    /// Receivers of the EMS's commands, everything at full supply until the first one.
    pub fn new() -> Self {
        Self {
            cab: rx("EMS_SspcCmdCab", true),
            ips: rx("EMS_SspcCmdIps", true),
            ecs: rx("EMS_EcsCmd", true),
            hb: rx("EMS_Heartbeat", false),
            commanded: Commands::default(),
            last_heartbeat_frame: None,
            in_safe_state: false,
            stats: CommandRxStats::default(),
        }
    }

    /// Handles one received frame at plant frame `k`, arriving at `k` ms (lock-step and
    /// the in-process rig, where frames arrive on the frame that carries them).
    pub fn on_frame(&mut self, k: u64, f: &CanFrame) {
        self.on_frame_at(k, k * 1000, f);
    }

    /// Handles one received frame at plant frame `k` that arrived at `t_us` (the bus
    /// timestamp in real time, in microseconds of any fixed origin): anything not
    /// addressed to the plant is ignored.
    pub fn on_frame_at(&mut self, k: u64, t_us: u64, f: &CanFrame) {
        // The contract is 11-bit (aea.dbc): a 29-bit frame of the same number is
        // another message, not a corrupt one of ours (it must not count against E2E).
        if f.id().is_extended() {
            return;
        }
        let id = f.id().raw();
        let data = f.data();
        let which = if id == self.cab.id {
            Which::Cab("EMS_SspcCmdCab")
        } else if id == self.ips.id {
            Which::Ips("EMS_SspcCmdIps")
        } else if id == self.ecs.id {
            Which::Ecs
        } else if id == self.hb.id {
            Which::Heartbeat
        } else {
            return;
        };
        let (slot, refused) = match which {
            Which::Cab(_) => (&mut self.cab, &mut self.stats.cab_rejected),
            Which::Ips(_) => (&mut self.ips, &mut self.stats.ips_rejected),
            Which::Ecs => (&mut self.ecs, &mut self.stats.ecs_rejected),
            Which::Heartbeat => (&mut self.hb, &mut self.stats.heartbeat_rejected),
        };
        let detections = slot.guard.detections();
        let verdict = slot.guard.check(data, t_us);
        if slot.guard.detections() != detections {
            self.stats.masquerades_detected += 1;
        }
        if slot.guard.detections() != detections && slot.guard.suspects_last_accepted() {
            // The last accepted frame may be the forged one: back to the commands in
            // force before it (for the heartbeat, its time), which the channel holds.
            let before = slot.before_last;
            let c = &mut self.commanded;
            match which {
                Which::Ecs => c.ecs_mode = before.ecs_mode,
                Which::Heartbeat => self.last_heartbeat_frame = slot.heartbeat_before_last,
                Which::Cab(name) | Which::Ips(name) => {
                    for ch in Channel::ALL
                        .into_iter()
                        .filter(|ch| ch.card().command_message() == Some(name))
                    {
                        let i = ch.index();
                        if let (Some(dst), Some(src)) =
                            (c.supply_fraction.get_mut(i), before.supply_fraction.get(i))
                        {
                            *dst = *src;
                        }
                    }
                }
            }
        }
        if verdict == can_dbc::e2e::guard::GuardVerdict::Latched {
            self.stats.refused_while_latched += 1;
        }
        let dec = match (verdict.is_usable(), Decoded::new(id, data)) {
            (true, Ok(d)) if d.out_of_range().is_none() => d,
            _ => {
                *refused += 1;
                self.stats.rejected += 1;
                return;
            }
        };
        slot.before_last = self.commanded;
        slot.heartbeat_before_last = self.last_heartbeat_frame;
        self.stats.accepted += 1;
        let c = &mut self.commanded;
        let name = dec.meta().name;
        match name {
            "EMS_EcsCmd" => {
                if let Some(mode) = dec
                    .phys("EcsModeCmd")
                    .and_then(|v| EcsMode::from_raw(v as u8))
                {
                    c.ecs_mode = mode.raw();
                }
            }
            "EMS_Heartbeat" => {
                self.last_heartbeat_frame = Some(k);
                self.in_safe_state = false;
            }
            _ => {
                // A card's command: one supply signal per commandable channel of the card.
                for ch in Channel::ALL
                    .into_iter()
                    .filter(|ch| ch.card().command_message() == Some(name))
                {
                    if let Some(v) = ch.supply_signal().and_then(|s| dec.phys(s))
                        && let Some(slot) = c.supply_fraction.get_mut(ch.index())
                    {
                        *slot = (v / 100.0).clamp(0.0, 1.0);
                    }
                }
            }
        }
    }

    /// The commands in force at frame `k`: the last accepted ones, or the safe state
    /// once the heartbeat has been missing for [`Self::WATCHDOG_FRAMES`]. Before the first
    /// heartbeat (EMS not started yet) everything stays at full supply, as on power-up.
    pub fn commands(&mut self, k: u64) -> Commands {
        if let Some(last) = self.last_heartbeat_frame
            && k.saturating_sub(last) > Self::WATCHDOG_FRAMES
        {
            if !self.in_safe_state {
                self.in_safe_state = true;
                self.stats.watchdog_trips += 1;
            }
            let mut safe = SAFE_STATE;
            safe.ecs_mode = self.commanded.ecs_mode;
            return safe;
        }
        self.commanded
    }

    /// Whether the watchdog holds the safe state.
    pub fn in_safe_state(&self) -> bool {
        self.in_safe_state
    }

    /// What the receivers saw.
    pub fn stats(&self) -> CommandRxStats {
        self.stats
    }
}

const _: () = assert!(N_SHEDDABLE == Channel::COMMANDABLE_COUNT);
