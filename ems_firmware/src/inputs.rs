//! What the EMS reads each control period: plain data that the runner fills
//! from the analog channel (generator V and I) and the CAN frames (SSPC card
//! status, ECS status), each group with its health.
//!
//! The runner maps the receive status of each input group onto
//! [`InputHealth`]: E2E OK (or OK with some frames lost) -> `Ok`; no new
//! data past its timeout, or a repeated counter -> `Stale`; wrong CRC, wrong
//! sequence, a raw value outside its value table -> `Corrupt`. The firmware
//! also checks the values itself (finite, plausible range, sample age).
//!
//! ```
//! use ems_firmware::{Channel, EcsMode, EmsInputs, InputHealth, SspcState};
//! # fn main() -> Result<(), &'static str> {
//! let mut inputs = EmsInputs::default(); // nothing received yet: all stale
//! inputs.generator.voltage_v = 270.0;
//! inputs.generator.current_a = 300.0;
//! inputs.generator.sample_time_us = 1_000;
//! inputs.generator.health = InputHealth::Ok;
//! let fcs = inputs.load_mut(Channel::Fcs).ok_or("no FCS channel")?;
//! fcs.power_kw = 4.0;
//! fcs.state = SspcState::from_raw(1).ok_or("bad SSPC state")?; // raw 1 = ON
//! inputs.ecs.min_mode_allowed = EcsMode::from_raw(4).ok_or("bad ECS mode")?;
//! assert_eq!(inputs.load(Channel::Fcs).power_kw, 4.0);
//! # Ok(()) }
//! ```

use crate::channels::{CHANNEL_COUNT, Channel, EcsMode, SspcCard, SspcState};

/// Health of one input group, as the runner sees it (from the E2E status)
/// and as the firmware sees it after its own checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum InputHealth {
    /// Fresh and protected: use it.
    Ok,
    /// No new data for too long (timeout, repeated counter, old sample).
    #[default]
    Stale,
    /// Failed its E2E check, or a value outside its plausible range.
    Corrupt,
}

impl InputHealth {
    /// Whether the group is usable.
    pub const fn is_ok(self) -> bool {
        matches!(self, InputHealth::Ok)
    }
}

/// The fast analog measurement of the generator (EPGS) and its availability.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GeneratorInputs {
    /// Generator output current (A).
    pub current_a: f32,
    /// Generator output (bus) voltage (V).
    pub voltage_v: f32,
    /// When the current and voltage were sampled, on the same time base as
    /// the `now_us` of [`crate::Ems::step`] (us).
    pub sample_time_us: u64,
    /// The generator is on line (from the EPGS status).
    pub available: bool,
    /// Health of this group.
    pub health: InputHealth,
}

/// What the generators on line can give, as their control units report it
/// (`EPGS_Capability`): the input of the EMS's limit
/// ([`crate::LimitRule::FractionOfAvailable`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GenerationCapability {
    /// Generators on line (0: the bus is off line).
    pub generators_online: u8,
    /// Continuous power of the generators on line: maximum continuous rating
    /// times derating (kW).
    pub available_kw: f32,
    /// Short-time capability: the power at the control units' current limit (kW).
    pub short_time_kw: f32,
    /// Health of this group (`Stale` until a good frame came).
    pub health: InputHealth,
}

/// One SSPC channel's measurement, from its card's status frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadMeasurement {
    /// Power absorbed by the channel (kW).
    pub power_kw: f32,
    /// Channel current (A).
    pub current_a: f32,
    /// Channel output voltage (V).
    pub voltage_v: f32,
    /// SSPC state of the channel.
    pub state: SspcState,
}

impl LoadMeasurement {
    /// A channel with nothing known: off, zero readings.
    pub const UNKNOWN: LoadMeasurement = LoadMeasurement {
        power_kw: 0.0,
        current_a: 0.0,
        voltage_v: 0.0,
        state: SspcState::Off,
    };
}

/// Health of the three SSPC cards' status frames (one input group each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SspcCardHealth {
    /// SSPC_CAB, channels 0-2.
    pub cab: InputHealth,
    /// SSPC_IPS, channels 3-6.
    pub ips: InputHealth,
    /// SSPC_ESS, channels 7-10.
    pub ess: InputHealth,
}

impl SspcCardHealth {
    /// All three cards with the same health.
    pub const fn all(health: InputHealth) -> Self {
        SspcCardHealth {
            cab: health,
            ips: health,
            ess: health,
        }
    }

    /// Health of one card.
    pub const fn of(&self, card: SspcCard) -> InputHealth {
        match card {
            SspcCard::Cab => self.cab,
            SspcCard::Ips => self.ips,
            SspcCard::Ess => self.ess,
        }
    }
}

/// The ECS status frame: actual mode, power and flags.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EcsInputs {
    /// The mode the ECS reports it runs in.
    pub actual_mode: EcsMode,
    /// Electrical power absorbed by the ECS (kW).
    pub power_kw: f32,
    /// `STALL_MARGIN_LOW`: the compressor cannot reduce flow further.
    pub stall_margin_low: bool,
    /// `CABIN_TEMP_OOR`: the cabin temperature is out of range.
    pub cabin_temp_oor: bool,
    /// The lowest-power mode the ECS accepts right now.
    pub min_mode_allowed: EcsMode,
    /// Health of this group.
    pub health: InputHealth,
}

/// Everything the EMS reads in one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmsInputs {
    /// Generator current, voltage, sample time, availability.
    pub generator: GeneratorInputs,
    /// Per-channel measurements, indexed by [`Channel::index`].
    pub loads: [LoadMeasurement; CHANNEL_COUNT],
    /// Health of each SSPC card's status frame.
    pub sspc_health: SspcCardHealth,
    /// ECS status and flags.
    pub ecs: EcsInputs,
    /// What the generators on line can give.
    pub capability: GenerationCapability,
}

impl EmsInputs {
    /// The measurement of one channel.
    pub fn load(&self, ch: Channel) -> &LoadMeasurement {
        self.loads
            .get(ch.index())
            .unwrap_or(&LoadMeasurement::UNKNOWN)
    }

    /// The measurement of one channel, to fill it in.
    pub fn load_mut(&mut self, ch: Channel) -> Option<&mut LoadMeasurement> {
        self.loads.get_mut(ch.index())
    }
}
