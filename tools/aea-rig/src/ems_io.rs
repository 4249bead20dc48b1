//! The EMS board's side of the bus: frames in -> `EmsInputs`, `EmsOutputs` -> frames.

use crate::{CanFrame, TxSchedule, put};
use can_dbc::MessageMeta;
use can_dbc::codec::{Decoded, Encoder};
use can_dbc::contract::EmsStrategy;
use can_dbc::e2e::E2eStatus;
use can_dbc::e2e::guard::{E2eGuard, GuardVerdict};
use ems_firmware::{
    Channel, EcsMode, EmsInputs, EmsOutputs, InputHealth, SheddableChannel, SspcCard, SspcState,
};

/// A payload as received (at most 8 bytes).
type Payload = ([u8; 8], usize);

/// One received message of the EMS: its E2E guard, when it was last good, and the last
/// two payloads it accepted (a masquerade detection falls back to the one before the
/// last: it cannot tell which of the two was the real sender's).
struct RxSlot {
    meta: &'static MessageMeta,
    guard: E2eGuard,
    last_ok_us: Option<u64>,
    last_status: E2eStatus,
    last_good: Option<Payload>,
    before_last: Option<Payload>,
}

/// Which input group of the firmware a message feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    Generator,
    Cab,
    Ips,
    Ess,
    Ecs,
    /// `EPGS_Capability`: feeds the limit, not the generator group's health (a stale
    /// capability gives the configured threshold, not hold-safe).
    Capability,
}

impl Group {
    fn of_card(card: SspcCard) -> Self {
        match card {
            SspcCard::Cab => Group::Cab,
            SspcCard::Ips => Group::Ips,
            SspcCard::Ess => Group::Ess,
        }
    }
}

/// The card whose state frame this is, or whose channel this measurement frame is of.
fn card_of(name: &str) -> Option<SspcCard> {
    SspcCard::ALL
        .into_iter()
        .find(|c| c.state_message() == name)
        .or_else(|| channel_of_load_meas(name).map(Channel::card))
}

fn channel_of_load_meas(name: &str) -> Option<Channel> {
    Channel::ALL
        .into_iter()
        .find(|c| c.load_meas_message() == name)
}

fn group_of(name: &str) -> Option<Group> {
    match name {
        "EPGS_Status" | "HVDC_BusStatus" => Some(Group::Generator),
        "ECS_Status" => Some(Group::Ecs),
        "EPGS_Capability" => Some(Group::Capability),
        _ => card_of(name).map(Group::of_card),
    }
}

/// Counters of the EMS's receive side.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmsRxStats {
    /// Frames decoded into the inputs.
    pub accepted: u64,
    /// Frames rejected by E2E (with its guard) or the decoder.
    pub rejected: u64,
    /// Masquerade detections ([`E2eGuard`]), all messages.
    pub masquerades_detected: u64,
}

/// Frames -> firmware inputs, with E2E and staleness folded into each group's health.
pub struct EmsCanRx {
    slots: Vec<(Group, RxSlot)>,
    inputs: EmsInputs,
    stale_after_periods: u64,
    stats: EmsRxStats,
}

impl Default for EmsCanRx {
    fn default() -> Self {
        Self::new()
    }
}

impl EmsCanRx {
    /// Receivers for every message the EMS consumes. A message is stale when no good
    /// frame came for 3 of its periods.
    pub fn new() -> Self {
        let slots = can_dbc::MESSAGES
            .iter()
            .filter(|m| m.is_protected())
            .filter_map(|m| {
                group_of(m.name).map(|g| {
                    (
                        g,
                        RxSlot {
                            meta: m,
                            guard: E2eGuard::new(
                                m.e2e_data_id,
                                3,
                                u64::from(m.cycle_time_ms) * 1000,
                                true,
                            ),
                            last_ok_us: None,
                            last_status: E2eStatus::NoNewData,
                            last_good: None,
                            before_last: None,
                        },
                    )
                })
            })
            .collect();
        Self {
            slots,
            inputs: EmsInputs::default(),
            stale_after_periods: 3,
            stats: EmsRxStats::default(),
        }
    }

    /// Handles one received frame at board time `now_us` that arrived at `now_us`
    /// (lock-step and the in-process rig).
    pub fn on_frame(&mut self, now_us: u64, f: &CanFrame) {
        self.on_frame_at(now_us, now_us, f);
    }

    /// Handles one received frame at board time `now_us` that arrived at `t_us` (the
    /// bus timestamp in real time, microseconds of any fixed origin): the guard judges
    /// its timing on `t_us`, its staleness counts in board time.
    pub fn on_frame_at(&mut self, now_us: u64, t_us: u64, f: &CanFrame) {
        // The contract is 11-bit (aea.dbc): a 29-bit frame of the same number is
        // another message, not a corrupt one of ours (it must not count against E2E).
        if f.id().is_extended() {
            return;
        }
        let id = f.id().raw();
        let data = f.data();
        let Some((_, slot)) = self.slots.iter_mut().find(|(_, s)| s.meta.id == id) else {
            return;
        };
        let detections = slot.guard.detections();
        let verdict = slot.guard.check(data, t_us);
        if slot.guard.detections() != detections {
            self.stats.masquerades_detected += 1;
        }
        if slot.guard.detections() != detections && slot.guard.suspects_last_accepted() {
            // The last accepted frame may be the forged one: back to the one before.
            if let Some((p, n)) = slot.before_last
                && let Ok(d) = Decoded::new(id, &p[..n])
            {
                apply(&mut self.inputs, &d);
            }
        }
        match verdict {
            GuardVerdict::Accepted(st) | GuardVerdict::Refused(st) => slot.last_status = st,
            _ => {}
        }
        let dec = match (verdict.is_usable(), Decoded::new(id, data)) {
            (true, Ok(d)) => d,
            _ => {
                self.stats.rejected += 1;
                return;
            }
        };
        let mut p = [0u8; 8];
        let n = data.len().min(8);
        p[..n].copy_from_slice(&data[..n]);
        slot.before_last = slot.last_good.replace((p, n));
        slot.last_ok_us = Some(now_us);
        self.stats.accepted += 1;
        apply(&mut self.inputs, &dec);
    }

    /// The fast analog channel: generator current and voltage sampled at `sample_time_us`.
    pub fn on_analog(&mut self, sample_time_us: u64, current_a: f32, voltage_v: f32) {
        let g = &mut self.inputs.generator;
        g.current_a = current_a;
        g.voltage_v = voltage_v;
        g.sample_time_us = sample_time_us;
    }

    /// The inputs as of `now_us`, each group's health from its messages' E2E and age.
    pub fn inputs(&mut self, now_us: u64) -> &EmsInputs {
        let mut health = [InputHealth::Ok; 6];
        for (g, slot) in &self.slots {
            let period_us = u64::from(slot.meta.cycle_time_ms) * 1000;
            let h = match slot.last_ok_us {
                // A masquerade detected: the inputs hold the last good values, corrupt
                // until the quiet time has passed with only the real sender.
                _ if slot.guard.degraded()
                    || matches!(
                        slot.last_status,
                        E2eStatus::WrongCrc | E2eStatus::WrongSequence
                    ) =>
                {
                    InputHealth::Corrupt
                }
                Some(t) if now_us.saturating_sub(t) <= self.stale_after_periods * period_us => {
                    InputHealth::Ok
                }
                _ => InputHealth::Stale,
            };
            let i = *g as usize;
            health[i] = health[i].max(h);
        }
        let inp = &mut self.inputs;
        inp.generator.health = health[Group::Generator as usize];
        inp.sspc_health.cab = health[Group::Cab as usize];
        inp.sspc_health.ips = health[Group::Ips as usize];
        inp.sspc_health.ess = health[Group::Ess as usize];
        inp.ecs.health = health[Group::Ecs as usize];
        inp.capability.health = health[Group::Capability as usize];
        inp
    }

    /// What the receivers saw.
    pub fn stats(&self) -> EmsRxStats {
        self.stats
    }

    /// True once every message the EMS consumes has been received good at least once
    /// (the board has the bus state; see [`crate::inproc::EmsNode::tick`]).
    pub fn all_inputs_seen(&self) -> bool {
        self.slots.iter().all(|(_, s)| s.last_ok_us.is_some())
            && self.inputs.generator.sample_time_us > 0
    }
}

fn state(v: Option<f64>) -> SspcState {
    v.and_then(|v| SspcState::from_raw(v as u8))
        .unwrap_or(SspcState::Off)
}

fn mode(v: Option<f64>) -> EcsMode {
    v.and_then(|v| EcsMode::from_raw(v as u8))
        .unwrap_or(EcsMode::Full)
}

fn apply(inp: &mut EmsInputs, dec: &Decoded) {
    let name = dec.meta().name;
    let get = |s: &str| dec.phys(s);
    match name {
        "EPGS_Status" => inp.generator.available = get("GenAvailable") == Some(1.0),
        "EPGS_Capability" => {
            let c = &mut inp.capability;
            c.generators_online = get("GensOnline").map_or(0, |v| v as u8);
            c.available_kw = get("GenAvailablePower").unwrap_or(f64::NAN) as f32;
            c.short_time_kw = get("GenShortTimePower").unwrap_or(f64::NAN) as f32;
        }
        _ if SspcCard::ALL.iter().any(|c| c.state_message() == name) => {
            for card in SspcCard::ALL.iter().filter(|c| c.state_message() == name) {
                for &ch in card.channels() {
                    if let Some(l) = inp.load_mut(ch) {
                        l.state = state(get(ch.state_signal()));
                    }
                }
            }
        }
        "ECS_Status" => {
            let e = &mut inp.ecs;
            e.actual_mode = mode(get("EcsModeActual"));
            e.min_mode_allowed = mode(get("EcsMinModeAllowed"));
            e.stall_margin_low = get("EcsStallMarginLow") == Some(1.0);
            e.cabin_temp_oor = get("EcsCabinTempOor") == Some(1.0);
            e.power_kw = get("EcsPower").unwrap_or(0.0) as f32;
        }
        _ => {
            if let Some(ch) = channel_of_load_meas(name)
                && let Some(l) = inp.load_mut(ch)
            {
                l.power_kw = get("Power").unwrap_or(0.0) as f32;
                l.current_a = get("Current").unwrap_or(0.0) as f32;
                l.voltage_v = get("Voltage").unwrap_or(0.0) as f32;
            }
        }
    }
}

/// Firmware outputs -> the EMS's frames, on the DBC schedule, E2E protected.
pub struct EmsCanTx {
    schedule: TxSchedule,
}

impl Default for EmsCanTx {
    fn default() -> Self {
        Self::new()
    }
}

/// The DBC's `EmsState` of the firmware's state (holding = the ECS reduced, hold-safe =
/// degraded).
fn dbc_state(s: ems_firmware::EmsState) -> f64 {
    use can_dbc::contract::EmsState as Dbc;
    use ems_firmware::EmsState::*;
    let d = match s {
        Monitoring => Dbc::Monitor,
        Shedding => Dbc::Shedding,
        Holding => Dbc::EcsReduced,
        Restoring => Dbc::Restoring,
        HoldSafe => Dbc::Degraded,
    };
    f64::from(d.raw())
}

impl EmsCanTx {
    /// Every periodic message the EMS sends.
    pub fn new() -> Self {
        Self {
            schedule: TxSchedule::new(|s| s == "EMS"),
        }
    }

    /// Appends the frames due at board time `now_us` (frame `k` = `now_us / 1000`).
    pub fn frames_due(&mut self, now_us: u64, o: &EmsOutputs, out: &mut Vec<CanFrame>) {
        self.schedule
            .frames_due(now_us / 1000, |enc, name| encode(enc, name, now_us, o), out);
    }
}

fn supply_pct(o: &EmsOutputs, ch: SheddableChannel) -> f64 {
    f64::from(o.supply.get(ch).get()) * 100.0
}

fn encode(enc: &mut Encoder, name: &str, now_us: u64, o: &EmsOutputs) {
    let st = &o.status;
    match name {
        _ if SspcCard::ALL
            .iter()
            .any(|c| c.command_message() == Some(name)) =>
        {
            for ch in SheddableChannel::ALL {
                let c = ch.channel();
                if c.card().command_message() == Some(name)
                    && let Some(sig) = c.supply_signal()
                {
                    put(enc, sig, supply_pct(o, ch));
                }
            }
        }
        "EMS_EcsCmd" => put(enc, "EcsModeCmd", f64::from(o.ecs_mode.raw())),
        "EMS_Heartbeat" => {
            put(enc, "EmsState", dbc_state(st.state));
            put(
                enc,
                "EmsDegraded",
                if st.health.any_degraded() { 1.0 } else { 0.0 },
            );
            put(enc, "EmsUptime", now_us as f64 / 1e6);
        }
        "EMS_Status" => {
            let h = &st.health;
            let bad = |x: InputHealth| if x.is_ok() { 0.0 } else { 1.0 };
            put(enc, "EmsState", dbc_state(st.state));
            let strategy = match st.strategy {
                ems_firmware::Strategy::PaperThreshold => EmsStrategy::Paper,
                ems_firmware::Strategy::Predictive => EmsStrategy::Predictive,
            };
            put(enc, "EmsStrategy", f64::from(strategy.raw()));
            put(enc, "EmsOverload", if st.overload { 1.0 } else { 0.0 });
            put(enc, "EmsDegraded", if h.any_degraded() { 1.0 } else { 0.0 });
            put(enc, "DegradedGen", bad(h.generator));
            put(
                enc,
                "DegradedSspc",
                bad(h.sspc_cab).max(bad(h.sspc_ips)).max(bad(h.sspc_ess)),
            );
            put(enc, "DegradedEcs", bad(h.ecs));
            put(enc, "ShedChannels", f64::from(o.supply.shed_count()));
            put(enc, "FilteredPower", f64::from(st.power_kw));
            put(enc, "PowerRate", f64::from(st.rate_kw_per_s));
            put(enc, "EcsModeCmd", f64::from(o.ecs_mode.raw()));
            put(enc, "CriticalViolations", 0.0);
        }
        "EMS_Limit" => {
            put(enc, "LimitPower", f64::from(st.limit_kw));
            put(
                enc,
                "LimitFollowsGeneration",
                if st.limit_follows_generation {
                    1.0
                } else {
                    0.0
                },
            );
            put(enc, "LimitGensOnline", f64::from(st.limit_gens_online));
        }
        _ => {}
    }
}
