//! The numbering contract of `docs/channels.md`: load channels, SSPC states,
//! ECS operative modes, and the supply fraction the EMS commands.
//!
//! The split between [`SheddableChannel`] (channels 0-6) and
//! [`CriticalChannel`] (channels 7-10) is what makes "never reduce a critical
//! load" a property of the types: the command outputs are indexed by
//! [`SheddableChannel`] only, so no code path can even name a command for the
//! ECS SSPC, FCS, LGS or avionics.
//!
//! ```
//! use ems_firmware::{Channel, ChannelClass, SheddableChannel};
//! # fn main() -> Result<(), &'static str> {
//! let ch = Channel::from_index(3).ok_or("no such channel")?;
//! assert_eq!(ch.name(), "IPS_PARTING");
//! assert_eq!(ch.class(), ChannelClass::Sheddable(SheddableChannel::IpsParting));
//! assert_eq!(SheddableChannel::IpsParting.floor().get(), 0.5);
//! # Ok(()) }
//! ```

/// Number of SSPC load channels (indices 0..=10).
pub const CHANNEL_COUNT: usize = 11;
/// Number of channels the EMS may command (indices 0..=6).
pub const SHEDDABLE_COUNT: usize = 7;
/// Number of ECS operative modes (0 FULL ..= 4 MIN).
pub const ECS_MODE_COUNT: usize = 5;

/// One of the 11 SSPC load channels, by its index of `docs/channels.md`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Channel {
    /// 0: A, equipment/furnishing (3 kW), cabin card.
    EquipFurn = 0,
    /// 1: B, internal lights (2 kW), cabin card.
    IntLights = 1,
    /// 2: C, in-flight entertainment (1 kW), cabin card.
    Ife = 2,
    /// 3: D, IPS anti-icing parting strips, IPS card.
    IpsParting = 3,
    /// 4: D, IPS de-icing zone 1, IPS card.
    IpsZone1 = 4,
    /// 5: D, IPS de-icing zone 2, IPS card.
    IpsZone2 = 5,
    /// 6: D, IPS de-icing zone 3, IPS card.
    IpsZone3 = 6,
    /// 7: E, environmental control (75 kW), essential card: only through the ECS mode.
    Ecs = 7,
    /// 8: G, flight controls (4/20 kW), essential card: monitored only.
    Fcs = 8,
    /// 9: H, landing gear (3 kW peak), essential card: monitored only.
    Lgs = 9,
    /// 10: I, avionics and external lights (2 kW), essential card: monitored only.
    Avionics = 10,
}

/// Whether the EMS may command a channel, with the channel in its narrower type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChannelClass {
    /// The EMS may fade this channel (0-6).
    Sheddable(SheddableChannel),
    /// The EMS never commands this channel's SSPC (7-10).
    Critical(CriticalChannel),
}

/// The SSPC card a channel sits on (each card is one input group: one status frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SspcCard {
    /// SSPC_CAB, the cabin card: channels 0-2.
    Cab,
    /// SSPC_IPS, the ice-protection card: channels 3-6.
    Ips,
    /// SSPC_ESS, the essential card: channels 7-10 (no command frame exists).
    Ess,
}

impl Channel {
    /// All channels in index order.
    pub const ALL: [Channel; CHANNEL_COUNT] = [
        Channel::EquipFurn,
        Channel::IntLights,
        Channel::Ife,
        Channel::IpsParting,
        Channel::IpsZone1,
        Channel::IpsZone2,
        Channel::IpsZone3,
        Channel::Ecs,
        Channel::Fcs,
        Channel::Lgs,
        Channel::Avionics,
    ];

    /// The index of `docs/channels.md` (0..=10).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The channel with this index, if any.
    pub const fn from_index(index: u8) -> Option<Self> {
        Some(match index {
            0 => Channel::EquipFurn,
            1 => Channel::IntLights,
            2 => Channel::Ife,
            3 => Channel::IpsParting,
            4 => Channel::IpsZone1,
            5 => Channel::IpsZone2,
            6 => Channel::IpsZone3,
            7 => Channel::Ecs,
            8 => Channel::Fcs,
            9 => Channel::Lgs,
            10 => Channel::Avionics,
            _ => return None,
        })
    }

    /// The name of `docs/channels.md` (and of the DBC value table).
    pub const fn name(self) -> &'static str {
        match self {
            Channel::EquipFurn => "EQUIP_FURN",
            Channel::IntLights => "INT_LIGHTS",
            Channel::Ife => "IFE",
            Channel::IpsParting => "IPS_PARTING",
            Channel::IpsZone1 => "IPS_ZONE1",
            Channel::IpsZone2 => "IPS_ZONE2",
            Channel::IpsZone3 => "IPS_ZONE3",
            Channel::Ecs => "ECS",
            Channel::Fcs => "FCS",
            Channel::Lgs => "LGS",
            Channel::Avionics => "AVIONICS",
        }
    }

    /// The SSPC card that switches this channel.
    pub const fn card(self) -> SspcCard {
        match self {
            Channel::EquipFurn | Channel::IntLights | Channel::Ife => SspcCard::Cab,
            Channel::IpsParting | Channel::IpsZone1 | Channel::IpsZone2 | Channel::IpsZone3 => {
                SspcCard::Ips
            }
            Channel::Ecs | Channel::Fcs | Channel::Lgs | Channel::Avionics => SspcCard::Ess,
        }
    }

    /// Sheddable or critical, with the channel in its narrower type.
    pub const fn class(self) -> ChannelClass {
        match self {
            Channel::EquipFurn => ChannelClass::Sheddable(SheddableChannel::EquipFurn),
            Channel::IntLights => ChannelClass::Sheddable(SheddableChannel::IntLights),
            Channel::Ife => ChannelClass::Sheddable(SheddableChannel::Ife),
            Channel::IpsParting => ChannelClass::Sheddable(SheddableChannel::IpsParting),
            Channel::IpsZone1 => ChannelClass::Sheddable(SheddableChannel::IpsZone1),
            Channel::IpsZone2 => ChannelClass::Sheddable(SheddableChannel::IpsZone2),
            Channel::IpsZone3 => ChannelClass::Sheddable(SheddableChannel::IpsZone3),
            Channel::Ecs => ChannelClass::Critical(CriticalChannel::Ecs),
            Channel::Fcs => ChannelClass::Critical(CriticalChannel::Fcs),
            Channel::Lgs => ChannelClass::Critical(CriticalChannel::Lgs),
            Channel::Avionics => ChannelClass::Critical(CriticalChannel::Avionics),
        }
    }
}

/// A channel the EMS may fade (indices 0-6): A, B, C down to off, IPS down to 50 %.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum SheddableChannel {
    /// 0: equipment/furnishing, down to off.
    EquipFurn = 0,
    /// 1: internal lights, down to off.
    IntLights = 1,
    /// 2: in-flight entertainment, down to off.
    Ife = 2,
    /// 3: IPS anti-icing parting strips, down to 50 % voltage.
    IpsParting = 3,
    /// 4: IPS de-icing zone 1, down to 50 % voltage.
    IpsZone1 = 4,
    /// 5: IPS de-icing zone 2, down to 50 % voltage.
    IpsZone2 = 5,
    /// 6: IPS de-icing zone 3, down to 50 % voltage.
    IpsZone3 = 6,
}

impl SheddableChannel {
    /// All sheddable channels in index order.
    pub const ALL: [SheddableChannel; SHEDDABLE_COUNT] = [
        SheddableChannel::EquipFurn,
        SheddableChannel::IntLights,
        SheddableChannel::Ife,
        SheddableChannel::IpsParting,
        SheddableChannel::IpsZone1,
        SheddableChannel::IpsZone2,
        SheddableChannel::IpsZone3,
    ];

    /// The index of `docs/channels.md` (0..=6), also the index into the command array.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The sheddable channel with this index, if it is one.
    pub const fn from_index(index: u8) -> Option<Self> {
        match Channel::from_index(index) {
            Some(ch) => match ch.class() {
                ChannelClass::Sheddable(s) => Some(s),
                ChannelClass::Critical(_) => None,
            },
            None => None,
        }
    }

    /// The same channel as a [`Channel`].
    pub const fn channel(self) -> Channel {
        match self {
            SheddableChannel::EquipFurn => Channel::EquipFurn,
            SheddableChannel::IntLights => Channel::IntLights,
            SheddableChannel::Ife => Channel::Ife,
            SheddableChannel::IpsParting => Channel::IpsParting,
            SheddableChannel::IpsZone1 => Channel::IpsZone1,
            SheddableChannel::IpsZone2 => Channel::IpsZone2,
            SheddableChannel::IpsZone3 => Channel::IpsZone3,
        }
    }

    /// Whether this is one of the four IPS channels.
    pub const fn is_ips(self) -> bool {
        matches!(
            self,
            SheddableChannel::IpsParting
                | SheddableChannel::IpsZone1
                | SheddableChannel::IpsZone2
                | SheddableChannel::IpsZone3
        )
    }

    /// The lowest supply the EMS may command: off for A/B/C, 50 % for IPS
    /// (paper, section 3.1: "a 50 % voltage supply reduction for IPS").
    pub const fn floor(self) -> SupplyFraction {
        if self.is_ips() {
            SupplyFraction::HALF
        } else {
            SupplyFraction::OFF
        }
    }
}

/// A safety-critical channel (7-10): the EMS has no command for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum CriticalChannel {
    /// 7: ECS; its power is reduced only through the ECS mode command.
    Ecs = 7,
    /// 8: flight controls.
    Fcs = 8,
    /// 9: landing gear.
    Lgs = 9,
    /// 10: avionics and external lights.
    Avionics = 10,
}

impl CriticalChannel {
    /// All critical channels in index order.
    pub const ALL: [CriticalChannel; 4] = [
        CriticalChannel::Ecs,
        CriticalChannel::Fcs,
        CriticalChannel::Lgs,
        CriticalChannel::Avionics,
    ];

    /// The same channel as a [`Channel`].
    pub const fn channel(self) -> Channel {
        match self {
            CriticalChannel::Ecs => Channel::Ecs,
            CriticalChannel::Fcs => Channel::Fcs,
            CriticalChannel::Lgs => Channel::Lgs,
            CriticalChannel::Avionics => Channel::Avionics,
        }
    }
}

/// State of one SSPC channel, as reported by its card (`docs/channels.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum SspcState {
    /// 0: off.
    #[default]
    Off = 0,
    /// 1: on, full supply.
    On = 1,
    /// 2: faded, partial supply.
    Faded = 2,
    /// 3: tripped by the I2t protection.
    TripI2t = 3,
    /// 4: tripped by the instantaneous protection.
    TripInstant = 4,
    /// 5: failed open (stuck open).
    FailOpen = 5,
    /// 6: failed closed (stuck closed).
    FailClosed = 6,
}

impl SspcState {
    /// The state with this raw value, if any.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        Some(match raw {
            0 => SspcState::Off,
            1 => SspcState::On,
            2 => SspcState::Faded,
            3 => SspcState::TripI2t,
            4 => SspcState::TripInstant,
            5 => SspcState::FailOpen,
            6 => SspcState::FailClosed,
            _ => return None,
        })
    }

    /// The raw value of `docs/channels.md`.
    pub const fn raw(self) -> u8 {
        self as u8
    }

    /// Whether fading this channel can reduce the bus load now: it conducts
    /// and obeys its command (on or faded). Off, tripped and failed channels
    /// save nothing, so shedding them would only cost a switching.
    pub const fn can_shed(self) -> bool {
        matches!(self, SspcState::On | SspcState::Faded)
    }
}

/// ECS operative mode (EMS -> ECS command; ECS -> EMS actual mode and
/// `min_mode_allowed`). Higher value = lower power.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[repr(u8)]
pub enum EcsMode {
    /// 0: normal operation, full demand (up to 75 kW).
    #[default]
    Full = 0,
    /// 1: reduced compressor flow, first step.
    Eco1 = 1,
    /// 2: second step.
    Eco2 = 2,
    /// 3: third step.
    Eco3 = 3,
    /// 4: minimum ventilation that keeps the cabin within limits.
    Min = 4,
}

impl EcsMode {
    /// All modes from the highest power (FULL) to the lowest (MIN).
    pub const ALL: [EcsMode; ECS_MODE_COUNT] = [
        EcsMode::Full,
        EcsMode::Eco1,
        EcsMode::Eco2,
        EcsMode::Eco3,
        EcsMode::Min,
    ];

    /// The mode with this raw value, if any.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        Some(match raw {
            0 => EcsMode::Full,
            1 => EcsMode::Eco1,
            2 => EcsMode::Eco2,
            3 => EcsMode::Eco3,
            4 => EcsMode::Min,
            _ => return None,
        })
    }

    /// The raw value of `docs/channels.md`.
    pub const fn raw(self) -> u8 {
        self as u8
    }

    /// Index into per-mode tables (0..=4).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The next lower-power mode, if there is one.
    pub const fn lower(self) -> Option<Self> {
        match self {
            EcsMode::Full => Some(EcsMode::Eco1),
            EcsMode::Eco1 => Some(EcsMode::Eco2),
            EcsMode::Eco2 => Some(EcsMode::Eco3),
            EcsMode::Eco3 => Some(EcsMode::Min),
            EcsMode::Min => None,
        }
    }

    /// The next higher-power mode, if there is one.
    pub const fn raise(self) -> Option<Self> {
        match self {
            EcsMode::Full => None,
            EcsMode::Eco1 => Some(EcsMode::Full),
            EcsMode::Eco2 => Some(EcsMode::Eco1),
            EcsMode::Eco3 => Some(EcsMode::Eco2),
            EcsMode::Min => Some(EcsMode::Eco3),
        }
    }
}

/// A supply fraction: the SSPC output voltage as a fraction of the bus
/// voltage, always finite and within `0.0..=1.0` (0 = off, 1 = full).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct SupplyFraction(f32);

impl SupplyFraction {
    /// Full supply.
    pub const FULL: SupplyFraction = SupplyFraction(1.0);
    /// Half supply: the IPS floor.
    pub const HALF: SupplyFraction = SupplyFraction(0.5);
    /// Off.
    pub const OFF: SupplyFraction = SupplyFraction(0.0);

    /// The fraction, if `value` is finite and within `0.0..=1.0`.
    pub fn new(value: f32) -> Option<Self> {
        if (0.0..=1.0).contains(&value) {
            Some(SupplyFraction(value))
        } else {
            None
        }
    }

    /// `value` clamped into `0.0..=1.0`; NaN becomes full supply.
    pub fn saturating(value: f32) -> Self {
        if value.is_nan() {
            SupplyFraction::FULL
        } else {
            SupplyFraction(value.clamp(0.0, 1.0))
        }
    }

    /// The fraction as a number in `0.0..=1.0`.
    pub const fn get(self) -> f32 {
        self.0
    }

    /// The fraction in percent, rounded to the nearest integer (0..=100), as
    /// a CAN signal would carry it.
    pub fn percent(self) -> u8 {
        // The value is in 0..=1, so the cast cannot saturate past 100.
        (self.0 * 100.0 + 0.5) as u8
    }
}

impl Default for SupplyFraction {
    fn default() -> Self {
        SupplyFraction::FULL
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_follow_the_contract() {
        for (i, ch) in Channel::ALL.iter().enumerate() {
            assert_eq!(ch.index(), i);
            assert_eq!(Channel::from_index(i as u8), Some(*ch));
        }
        assert_eq!(Channel::from_index(11), None);
        for s in SheddableChannel::ALL {
            assert_eq!(s.channel().class(), ChannelClass::Sheddable(s));
            assert_eq!(SheddableChannel::from_index(s.index() as u8), Some(s));
        }
        for c in CriticalChannel::ALL {
            assert_eq!(c.channel().class(), ChannelClass::Critical(c));
            assert_eq!(c.channel().card(), SspcCard::Ess);
            assert_eq!(
                SheddableChannel::from_index(c.channel().index() as u8),
                None
            );
        }
        for raw in 0..=6 {
            assert_eq!(SspcState::from_raw(raw).map(SspcState::raw), Some(raw));
        }
        assert_eq!(SspcState::from_raw(7), None);
        for raw in 0..=4 {
            assert_eq!(EcsMode::from_raw(raw).map(EcsMode::raw), Some(raw));
        }
        assert_eq!(EcsMode::from_raw(5), None);
    }

    #[test]
    fn ecs_mode_steps() {
        assert_eq!(EcsMode::Full.lower(), Some(EcsMode::Eco1));
        assert_eq!(EcsMode::Min.lower(), None);
        assert_eq!(EcsMode::Full.raise(), None);
        assert_eq!(EcsMode::Min.raise(), Some(EcsMode::Eco3));
        assert!(EcsMode::Min > EcsMode::Full);
    }

    #[test]
    fn supply_fraction_is_always_in_range() {
        assert_eq!(SupplyFraction::new(1.5), None);
        assert_eq!(SupplyFraction::new(f32::NAN), None);
        assert_eq!(SupplyFraction::saturating(f32::NAN), SupplyFraction::FULL);
        assert_eq!(SupplyFraction::saturating(-3.0), SupplyFraction::OFF);
        assert_eq!(
            SupplyFraction::saturating(f32::INFINITY),
            SupplyFraction::FULL
        );
        assert_eq!(SupplyFraction::HALF.percent(), 50);
        assert_eq!(SheddableChannel::Ife.floor(), SupplyFraction::OFF);
        assert_eq!(SheddableChannel::IpsZone3.floor(), SupplyFraction::HALF);
    }
}
