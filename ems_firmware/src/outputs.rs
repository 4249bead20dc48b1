//! What the EMS writes each control period: the supply fraction of the seven
//! sheddable channels, the ECS mode command, and the EMS status.
//!
//! There is no command for a critical channel: [`SupplyCommands`] is indexed
//! by [`SheddableChannel`] only, and [`EmsOutputs::supply_fraction`] answers
//! full supply for every critical channel by construction.
//!
//! ```
//! use ems_firmware::{Channel, Ems, EmsConfig, EmsInputs, SupplyFraction};
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let mut ems = Ems::new(EmsConfig::default())?;
//! let out = ems.step(0, &EmsInputs::default());
//! assert_eq!(out.supply_fraction(Channel::Fcs), SupplyFraction::FULL);
//! for (ch, fraction) in out.supply.iter() {
//!     let _percent: u8 = fraction.percent(); // into the SSPC command frame of ch's card
//!     let _ = ch;
//! }
//! # Ok(()) }
//! ```

use crate::channels::{
    Channel, ChannelClass, EcsMode, SHEDDABLE_COUNT, SheddableChannel, SspcCard, SupplyFraction,
};
use crate::config::Strategy;
use crate::inputs::InputHealth;

/// The supply fraction commanded for each sheddable channel (0-6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupplyCommands([SupplyFraction; SHEDDABLE_COUNT]);

impl SupplyCommands {
    /// Every sheddable channel at full supply.
    pub const ALL_FULL: SupplyCommands = SupplyCommands([SupplyFraction::FULL; SHEDDABLE_COUNT]);

    /// The command of one channel.
    pub fn get(&self, ch: SheddableChannel) -> SupplyFraction {
        self.0
            .get(ch.index())
            .copied()
            .unwrap_or(SupplyFraction::FULL)
    }

    /// Sets one channel's command, never below the channel's floor.
    pub(crate) fn set(&mut self, ch: SheddableChannel, f: SupplyFraction) {
        let f = if f < ch.floor() { ch.floor() } else { f };
        if let Some(slot) = self.0.get_mut(ch.index()) {
            *slot = f;
        }
    }

    /// `(channel, command)` for channels 0..=6 in index order.
    pub fn iter(&self) -> impl Iterator<Item = (SheddableChannel, SupplyFraction)> + '_ {
        SheddableChannel::ALL
            .iter()
            .copied()
            .zip(self.0.iter().copied())
    }

    /// Number of channels below full supply.
    pub fn shed_count(&self) -> u8 {
        let n = self.0.iter().filter(|f| **f < SupplyFraction::FULL).count();
        u8::try_from(n).unwrap_or(u8::MAX)
    }
}

impl Default for SupplyCommands {
    fn default() -> Self {
        SupplyCommands::ALL_FULL
    }
}

/// Where the EMS logic is (see `docs/ems.md` for the state machine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EmsState {
    /// Nothing shed, ECS at FULL (or where `min_mode_allowed` holds it): watching.
    #[default]
    Monitoring,
    /// Overload (measured or predicted): the high-frequency action is shedding.
    Shedding,
    /// Loads shed and/or ECS lowered, no overload, not enough margin to restore:
    /// the low-frequency action may lower the ECS.
    Holding,
    /// Margin below the threshold: re-energising loads, then raising the ECS.
    Restoring,
    /// An input group is degraded (or the generator is off line): the assumed
    /// load is the worst plausible one, nothing is restored, the ECS command is
    /// frozen if the ECS group is the degraded one.
    HoldSafe,
}

impl EmsState {
    /// A small code for the EMS status frame.
    pub const fn raw(self) -> u8 {
        match self {
            EmsState::Monitoring => 0,
            EmsState::Shedding => 1,
            EmsState::Holding => 2,
            EmsState::Restoring => 3,
            EmsState::HoldSafe => 4,
        }
    }
}

/// One input group whose health the EMS reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputGroup {
    /// Generator current and voltage (analog channel).
    Generator,
    /// SSPC_CAB status frame.
    SspcCab,
    /// SSPC_IPS status frame.
    SspcIps,
    /// SSPC_ESS status frame.
    SspcEss,
    /// ECS status frame.
    Ecs,
}

impl InputGroup {
    /// All groups, in the bit order of [`GroupHealth::degraded_bits`].
    pub const ALL: [InputGroup; 5] = [
        InputGroup::Generator,
        InputGroup::SspcCab,
        InputGroup::SspcIps,
        InputGroup::SspcEss,
        InputGroup::Ecs,
    ];
}

/// The health of each input group after the firmware's own checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GroupHealth {
    /// Generator current and voltage.
    pub generator: InputHealth,
    /// SSPC_CAB status.
    pub sspc_cab: InputHealth,
    /// SSPC_IPS status.
    pub sspc_ips: InputHealth,
    /// SSPC_ESS status.
    pub sspc_ess: InputHealth,
    /// ECS status.
    pub ecs: InputHealth,
}

impl GroupHealth {
    /// Every group with the same health.
    pub const fn all(h: InputHealth) -> Self {
        GroupHealth {
            generator: h,
            sspc_cab: h,
            sspc_ips: h,
            sspc_ess: h,
            ecs: h,
        }
    }

    /// Health of one group.
    pub const fn of(&self, g: InputGroup) -> InputHealth {
        match g {
            InputGroup::Generator => self.generator,
            InputGroup::SspcCab => self.sspc_cab,
            InputGroup::SspcIps => self.sspc_ips,
            InputGroup::SspcEss => self.sspc_ess,
            InputGroup::Ecs => self.ecs,
        }
    }

    /// Health of one SSPC card's group.
    pub const fn of_card(&self, card: SspcCard) -> InputHealth {
        match card {
            SspcCard::Cab => self.sspc_cab,
            SspcCard::Ips => self.sspc_ips,
            SspcCard::Ess => self.sspc_ess,
        }
    }

    /// Whether any group is degraded.
    pub fn any_degraded(&self) -> bool {
        InputGroup::ALL.iter().any(|g| !self.of(*g).is_ok())
    }

    /// One bit per degraded group: bit 0 generator, 1 SSPC_CAB, 2 SSPC_IPS,
    /// 3 SSPC_ESS, 4 ECS (for the EMS status frame).
    pub fn degraded_bits(&self) -> u8 {
        InputGroup::ALL
            .iter()
            .zip([1u8, 2, 4, 8, 16])
            .filter(|(g, _)| !self.of(**g).is_ok())
            .fold(0u8, |acc, (_, bit)| acc | bit)
    }
}

/// The EMS status (the EMS status frame and the telemetry).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmsStatus {
    /// Where the logic is.
    pub state: EmsState,
    /// The strategy that runs.
    pub strategy: Strategy,
    /// Overload this period: the power the logic uses is above the threshold,
    /// or will cross it within the overload horizon.
    pub overload: bool,
    /// Health of each input group after the firmware's checks (not `Ok` = degraded).
    pub health: GroupHealth,
    /// The generator reports itself on line.
    pub generator_available: bool,
    /// Number of sheddable channels below full supply (0..=7).
    pub shed_level: u8,
    /// The total power the logic uses (kW): filtered `V * I` when the
    /// generator measurement is healthy, else the assumed worst plausible load.
    pub power_kw: f32,
    /// The filtered rate of the total power (kW/s); 0 while degraded.
    pub rate_kw_per_s: f32,
    /// The limit on the total power in force (kW): it follows the generation on
    /// line ([`crate::LimitRule`]).
    pub limit_kw: f32,
    /// The limit is the rule's fraction of a usable capability (not `Fixed`, not the
    /// fallback threshold).
    pub limit_follows_generation: bool,
    /// Generators on line as last received (0 when never received).
    pub limit_gens_online: u8,
    /// Number of SSPC command changes since start (saturating).
    pub sspc_switchings: u32,
    /// Number of ECS mode command changes since start (saturating).
    pub ecs_mode_changes: u32,
}

/// Everything the EMS writes in one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmsOutputs {
    /// Supply fraction of channels 0..=6 (A, B, C down to 0; IPS down to 0.5).
    pub supply: SupplyCommands,
    /// ECS operative mode command.
    pub ecs_mode: EcsMode,
    /// EMS status.
    pub status: EmsStatus,
}

impl EmsOutputs {
    /// The supply fraction any channel gets from the EMS: the command for a
    /// sheddable channel, full supply for a critical one (there is nothing
    /// else it could be).
    pub fn supply_fraction(&self, ch: Channel) -> SupplyFraction {
        match ChannelClass::of(ch) {
            ChannelClass::Sheddable(s) => self.supply.get(s),
            ChannelClass::Critical(_) => SupplyFraction::FULL,
        }
    }
}
