//! The EMS configuration: thresholds, dwell times, filter constants, the
//! shedding priority order and the strategy; checked once by
//! [`EmsConfig::validate`] (and by [`crate::Ems::new`]).
//!
//! ```
//! use ems_firmware::{EmsConfig, PriorityOrder, SheddableChannel, Strategy};
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let config = EmsConfig {
//!     strategy: Strategy::Predictive,
//!     threshold_kw: 100.0,
//!     priority: PriorityOrder::new(&[SheddableChannel::Ife, SheddableChannel::IpsZone3])?,
//!     ..EmsConfig::default()
//! };
//! config.validate()?;
//! # Ok(()) }
//! ```

use crate::channels::{ECS_MODE_COUNT, EcsMode, SHEDDABLE_COUNT, SheddableChannel};

/// Shortest time between two changes of one SSPC command that the firmware
/// accepts in a configuration: SSPC datasheets (DDC SSP-21116, Sensitron)
/// forbid toggling faster than about 30 ms.
pub const SSPC_MIN_TOGGLE_US: u32 = 30_000;

/// Longest look-ahead horizon accepted (10 s): beyond it a rate says nothing
/// about the load.
pub const MAX_HORIZON_US: u32 = 10_000_000;

/// Which EMS logic runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Strategy {
    /// The paper's logic (section 3.1/3.2): above the threshold (or about to
    /// cross it within the short overload horizon) shed one channel per shed
    /// step to its floor in priority order; lower the ECS while loads stay
    /// shed; re-energise one channel per restore dwell once the margin holds;
    /// raise the ECS again once everything is restored and the margin holds.
    #[default]
    PaperThreshold,
    /// Beyond the paper: predict the power over the predictive horizon from
    /// the filtered rate, shed exactly the estimated excess in one action by
    /// priority (partial fades, quantised), restore only what the estimated
    /// headroom allows, and raise the ECS only when the expected increase of
    /// the next mode fits under the threshold with a reserve.
    Predictive,
}

impl Strategy {
    /// Every strategy.
    pub const ALL: [Strategy; 2] = [Strategy::PaperThreshold, Strategy::Predictive];

    /// The name a scenario file uses: `"paper"` or `"predictive"`.
    pub const fn name(self) -> &'static str {
        match self {
            Strategy::PaperThreshold => "paper",
            Strategy::Predictive => "predictive",
        }
    }

    /// The strategy of a scenario file's name (`"paper"`, `"predictive"`).
    pub fn from_name(name: &str) -> Option<Self> {
        Strategy::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// The channels the EMS may shed, first shed first; restore runs in the
/// reverse order. Channels not listed are never shed. No duplicates, not
/// empty (checked at construction).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PriorityOrder(heapless::Vec<SheddableChannel, SHEDDABLE_COUNT>);

impl PriorityOrder {
    /// The order from a list, first shed first.
    pub fn new(order: &[SheddableChannel]) -> Result<Self, ConfigValidateError> {
        if order.is_empty() {
            return Err(ConfigValidateError::PriorityEmpty);
        }
        let mut v = heapless::Vec::new();
        for &ch in order {
            if v.contains(&ch) {
                return Err(ConfigValidateError::PriorityDuplicate(ch));
            }
            // Seven distinct channels at most exist, so this cannot overflow;
            // should it, the order is rejected rather than truncated.
            v.push(ch)
                .map_err(|_| ConfigValidateError::PriorityDuplicate(ch))?;
        }
        Ok(PriorityOrder(v))
    }

    /// The channels, first shed first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = SheddableChannel> + '_ {
        self.0.iter().copied()
    }

    /// The channels as a slice, first shed first.
    pub fn as_slice(&self) -> &[SheddableChannel] {
        &self.0
    }

    /// Whether `ch` is in the order (may be shed at all).
    pub fn contains(&self, ch: SheddableChannel) -> bool {
        self.0.contains(&ch)
    }
}

impl Default for PriorityOrder {
    /// Comfort loads first (entertainment, then equipment/furnishing, then
    /// internal lights, which the crew needs), then the IPS de-icing zones
    /// (cyclic, tolerate a weaker cycle) outboard first, the anti-icing
    /// parting strips (continuous) last.
    fn default() -> Self {
        PriorityOrder(heapless::Vec::from_array([
            SheddableChannel::Ife,
            SheddableChannel::EquipFurn,
            SheddableChannel::IntLights,
            SheddableChannel::IpsZone3,
            SheddableChannel::IpsZone2,
            SheddableChannel::IpsZone1,
            SheddableChannel::IpsParting,
        ]))
    }
}

/// Parameters of [`Strategy::Predictive`] (ignored by the paper's logic).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictiveConfig {
    /// Look-ahead of the predicted power `P + max(dP/dt, 0) * horizon`.
    /// Default 100 ms: on the stand-in plant (actuator ramps of 16 kW in
    /// 0.3 s) 200-300 ms over-shed on every manoeuvre (about 70 % more
    /// switchings) without lowering the peak, 50 ms lets the peak past the
    /// threshold.
    pub horizon_us: u32,
    /// Shedding starts when the predicted power exceeds `threshold -
    /// target_margin`. Default 0.5 kW: the prediction already leads the
    /// measurement; a larger margin sheds for transients that would have
    /// stayed under the threshold.
    pub target_margin_kw: f32,
    /// One shed action removes the estimated excess plus this band, so a slow
    /// ramp (IPS warming, ECS lag) costs one action, not one per step.
    /// Default 2 kW.
    pub shed_band_kw: f32,
    /// Channels whose full power is below this are faded straight to their
    /// floor and restored straight to full (partial steps of a 1 kW load are
    /// switchings for nothing). Default 5 kW.
    pub partial_min_kw: f32,
    /// Switch-on guard: a channel that is idle now (off, or drawing under 10 %
    /// of its nominal power) but commanded above its floor would add up to
    /// its nominal power in one step when its system switches it on (IPS
    /// enabling, de-icing zone rotation). When the predicted power plus those
    /// steps exceeds `threshold - target_margin`, the idle channels are
    /// pre-faded in priority order. A running system (some channels draw)
    /// switches one more channel on at a time (a de-icing zone added when the
    /// icing gets worse): its largest idle channel is pre-faded when it would
    /// take the total over `threshold + step_allowance_kw`. Default on.
    pub switch_on_guard: bool,
    /// How far over the threshold the switch-on of one more channel of a
    /// running system may take the total before the guard pre-fades it.
    /// Default 3 kW: the peak target of 108 kW.
    pub step_allowance_kw: f32,
    /// The guard's condition must hold this long before it pre-fades, so an
    /// actuator transient does not cost two switchings per idle channel.
    /// Default 2 s.
    pub guard_persist_us: u32,
    /// Extra headroom required before the ECS is raised, on top of the
    /// expected increase of the next mode and the hysteresis. Default 8 kW:
    /// room for the actuator transients (FCS 4 kW continuous, 20 kW peak),
    /// so that a raise does not turn the next manoeuvre into an overload.
    pub raise_reserve_kw: f32,
    /// Extra headroom required before a load is re-energised, on top of its
    /// estimated increase and the hysteresis. Default 0 kW.
    pub restore_reserve_kw: f32,
    /// Partial fades and restores are quantised to this fraction step, so a
    /// channel never moves by less. Default 0.1.
    pub fraction_step: f32,
}

impl Default for PredictiveConfig {
    fn default() -> Self {
        PredictiveConfig {
            horizon_us: 100_000,
            target_margin_kw: 0.5,
            shed_band_kw: 2.0,
            partial_min_kw: 5.0,
            switch_on_guard: true,
            step_allowance_kw: 3.0,
            guard_persist_us: 2_000_000,
            raise_reserve_kw: 8.0,
            restore_reserve_kw: 0.0,
            fraction_step: 0.1,
        }
    }
}

/// How the EMS's limit on the total power follows the generation on line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LimitRule {
    /// `threshold_kw`, whatever the generation (a scenario's `[ems] threshold_kw`:
    /// an override).
    Fixed,
    /// `fraction` of the continuous power the generators on line can give now
    /// ([`crate::GenerationCapability::available_kw`]); `threshold_kw` while that is
    /// not known (never received, stale, corrupt or implausible). Default fraction
    /// 0.65625 = 105/160: the paper's 105 kW limit for one generator of 160 kW
    /// maximum continuous power rating (paper 3.1 and Table 3) is one point of it;
    /// two such generators give 210 kW, one derated to 60 % gives 63 kW.
    FractionOfAvailable {
        /// The fraction, in (0, 1].
        fraction: f32,
    },
}

/// The paper's point of [`LimitRule::FractionOfAvailable`]: 105 kW of 160 kW.
pub const PAPER_LIMIT_FRACTION: f32 = 105.0 / 160.0;

/// Everything the EMS logic can be tuned with. [`Default`] is the paper's case.
#[derive(Debug, Clone, PartialEq)]
pub struct EmsConfig {
    /// Which logic runs. Default: the paper's.
    pub strategy: Strategy,
    /// How the limit on the total power follows the generation on line.
    /// Default: [`LimitRule::FractionOfAvailable`] at [`PAPER_LIMIT_FRACTION`].
    pub limit_rule: LimitRule,
    /// The limit on the total absorbed power with [`LimitRule::Fixed`], and while
    /// the generation on line is not known. Default 105 kW (paper, 3.1).
    pub threshold_kw: f32,
    /// Loads are re-energised / the ECS raised only below `threshold - hysteresis`.
    /// Default 5 kW: the paper's cycle has a mean of about 100 kW.
    pub hysteresis_kw: f32,
    /// Overload also when `P + dP/dt * horizon` crosses the threshold (rate
    /// look-ahead of the paper's logic). Default 100 ms (10 control periods).
    pub overload_horizon_us: u32,
    /// Time constant of the first-order filter on `V * I`. Default 10 ms:
    /// rejects sub-step ripple, one control period of lag.
    pub power_filter_tau_us: u32,
    /// Time constant of the filter on the derivative of the filtered power.
    /// Default 100 ms.
    pub rate_filter_tau_us: u32,
    /// A generator sample older than this is stale. Default 50 ms (5 control
    /// periods of 10 ms).
    pub stale_after_us: u32,
    /// Shortest time between two shed actions. Default 50 ms: the previous
    /// action must show in the filtered power first (5 filter time constants).
    pub shed_step_us: u32,
    /// Shortest time between two changes of one SSPC command. Default 100 ms
    /// (datasheets: no toggling faster than ~30 ms; 3x margin). At least
    /// [`SSPC_MIN_TOGGLE_US`].
    pub sspc_dwell_us: u32,
    /// The margin must hold this long before a load is re-energised, and
    /// re-energising steps are this far apart. Default 2 s.
    pub restore_dwell_us: u32,
    /// Loads must stay shed without margin (or the overload persist) this long
    /// before the ECS is lowered. Default 1 s.
    pub ecs_persist_us: u32,
    /// Shortest time between two ECS mode changes (other than a raise forced by
    /// `min_mode_allowed`). Default 10 s: the ECS power follows its mode with a
    /// lag of seconds, and the cabin must not see fast steps.
    pub ecs_dwell_us: u32,
    /// Everything restored and the margin held this long before the ECS is
    /// raised one step. Default 20 s.
    pub ecs_raise_dwell_us: u32,
    /// The shedding order, first shed first.
    pub priority: PriorityOrder,
    /// Lowest supply fraction commanded on an IPS channel. Default 0.5
    /// (paper 3.1: "a 50 % voltage supply reduction for IPS"); may only be
    /// raised (the scenario's `ips_min_fraction`), never below 0.5.
    pub ips_min_fraction: f32,
    /// Full-supply power of each sheddable channel, by channel index, used
    /// when its measurement is missing or the channel is idle, to estimate a
    /// restore and by the switch-on guard. Default Table 3: A 3, B 2, C 1 kW;
    /// IPS 35 kW continuous = parting strips 20 kW + one de-icing zone 15 kW,
    /// 50 kW peak = strips + two zones (the split of the plant emulator).
    pub nominal_kw: [f32; SHEDDABLE_COUNT],
    /// Power cap of each ECS mode, FULL first, for the predictive raise check.
    /// Default 75, 64.5, 55.3, 48.3, 42 kW: the ECS's declared mode powers,
    /// auxiliaries (fans, controllers: 4.8 kW) that do not scale with flow
    /// plus the compressors at the flow fraction of each mode (1.00, 0.85,
    /// 0.72, 0.62, 0.53) of the 70.2 kW they draw at full flow, 75 kW in all
    /// (Table 3); paper 3.1: the low-frequency action removes up to 35 kW
    /// (33 kW at MIN).
    pub ecs_mode_cap_kw: [f32; ECS_MODE_COUNT],
    /// The lowest ECS mode the low-frequency action commands to make room for
    /// shed loads. A lower mode only when the overload has persisted
    /// `ecs_persist_us` with the high-frequency action exhausted (every
    /// sheddable channel at its floor or drawing nothing). Default ECO3 (about 48 kW, the paper's "about
    /// 50 kW"): 0.62 of full flow is the FAR 25.831(a) normal-operation
    /// fresh-air minimum (0.25 kg/min per occupant, 94 on board = 0.39 kg/s
    /// of the 0.63 kg/s full flow); MIN (0.53) is below it, a reserve for
    /// peaks the loads cannot cover. `EcsMode::Min` disables the floor.
    pub ecs_comfort_floor: EcsMode,
    /// The load assumed when the total cannot be measured or estimated
    /// (generator stale and an SSPC card stale, or generator unavailable).
    /// Default 158 kW (Table 3 total peak). At least the threshold.
    pub worst_case_load_kw: f32,
    /// EPGS internal loss added to the sum of channel powers when the total is
    /// estimated from the SSPC cards. Default 2 kW (Table 3 peak).
    pub epgs_loss_kw: f32,
    /// Plausible generator voltage, outside = corrupt. Default 0..=400 V (270 VDC bus).
    pub voltage_range_v: (f32, f32),
    /// Plausible generator current, outside = corrupt. Default -200..=1000 A
    /// (158 kW at 270 V is 585 A; EMAs may regenerate).
    pub current_range_a: (f32, f32),
    /// Plausible magnitude of one channel's or the ECS's power, above = corrupt.
    /// Default 200 kW.
    pub channel_power_max_kw: f32,
    /// Parameters of [`Strategy::Predictive`].
    pub predictive: PredictiveConfig,
}

impl Default for EmsConfig {
    fn default() -> Self {
        EmsConfig {
            strategy: Strategy::PaperThreshold,
            limit_rule: LimitRule::FractionOfAvailable {
                fraction: PAPER_LIMIT_FRACTION,
            },
            threshold_kw: 105.0,
            hysteresis_kw: 5.0,
            overload_horizon_us: 100_000,
            power_filter_tau_us: 10_000,
            rate_filter_tau_us: 100_000,
            stale_after_us: 50_000,
            shed_step_us: 50_000,
            sspc_dwell_us: 100_000,
            restore_dwell_us: 2_000_000,
            ecs_persist_us: 1_000_000,
            ecs_dwell_us: 10_000_000,
            ecs_raise_dwell_us: 20_000_000,
            priority: PriorityOrder::default(),
            ips_min_fraction: 0.5,
            nominal_kw: [3.0, 2.0, 1.0, 20.0, 15.0, 15.0, 15.0],
            ecs_mode_cap_kw: [75.0, 64.5, 55.3, 48.3, 42.0],
            ecs_comfort_floor: EcsMode::Eco3,
            worst_case_load_kw: 158.0,
            epgs_loss_kw: 2.0,
            voltage_range_v: (0.0, 400.0),
            current_range_a: (-200.0, 1000.0),
            channel_power_max_kw: 200.0,
            predictive: PredictiveConfig::default(),
        }
    }
}

/// Why [`EmsConfig::validate`] (and so [`crate::Ems::new`]) refused a configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigValidateError {
    /// `threshold_kw` is not a finite number above zero.
    ThresholdNotPositive,
    /// The fraction of [`LimitRule::FractionOfAvailable`] is not within (0, 1].
    LimitFractionOutOfRange,
    /// `hysteresis_kw` is not finite, negative, or not below the threshold.
    HysteresisOutOfRange,
    /// A filter time constant (`power_filter_tau_us`, `rate_filter_tau_us`) is zero.
    FilterTauZero,
    /// `stale_after_us` is zero: every sample would be stale.
    StaleTimeoutZero,
    /// `sspc_dwell_us` is below [`SSPC_MIN_TOGGLE_US`] (SSPC datasheets).
    SspcDwellTooShort,
    /// `shed_step_us` is shorter than `power_filter_tau_us`: a step could not
    /// see the effect of the previous one.
    ShedStepTooShort,
    /// `restore_dwell_us`, `ecs_persist_us`, `ecs_dwell_us` or
    /// `ecs_raise_dwell_us` is zero (no dwell means chattering).
    DwellZero,
    /// `overload_horizon_us` or `predictive.horizon_us` exceeds [`MAX_HORIZON_US`].
    HorizonTooLong,
    /// The priority order is empty.
    PriorityEmpty,
    /// The priority order names this channel twice.
    PriorityDuplicate(SheddableChannel),
    /// `ips_min_fraction` is not within `0.5..=1.0`.
    IpsMinFractionOutOfRange,
    /// The nominal power of this channel is not a finite number >= 0.
    NominalPowerInvalid(SheddableChannel),
    /// An ECS mode cap is not finite, negative, or above the cap of a higher-power mode.
    EcsCapsInvalid,
    /// `worst_case_load_kw` is not finite or is below the threshold (hold-safe
    /// would not shed).
    WorstCaseBelowThreshold,
    /// `epgs_loss_kw` is not a finite number >= 0.
    EpgsLossInvalid,
    /// A plausibility range is not finite, or its minimum is not below its
    /// maximum, or `channel_power_max_kw` is not a finite number above zero.
    PlausibleRangeInvalid,
    /// A margin of [`PredictiveConfig`] is not a finite number >= 0, or its
    /// `fraction_step` is not within `0.01..=0.5`.
    PredictiveParameterInvalid,
}

impl core::fmt::Display for ConfigValidateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::ThresholdNotPositive => f.write_str("threshold_kw must be finite and > 0"),
            Self::LimitFractionOutOfRange => {
                f.write_str("the limit's fraction of the available power must be within (0, 1]")
            }
            Self::HysteresisOutOfRange => {
                f.write_str("hysteresis_kw must be finite, >= 0 and below threshold_kw")
            }
            Self::FilterTauZero => f.write_str("filter time constants must be > 0"),
            Self::StaleTimeoutZero => f.write_str("stale_after_us must be > 0"),
            Self::SspcDwellTooShort => write!(f, "sspc_dwell_us must be >= {SSPC_MIN_TOGGLE_US}"),
            Self::ShedStepTooShort => f.write_str("shed_step_us must be >= power_filter_tau_us"),
            Self::DwellZero => f.write_str("restore and ECS dwell times must be > 0"),
            Self::HorizonTooLong => write!(f, "horizons must be <= {MAX_HORIZON_US} us"),
            Self::PriorityEmpty => f.write_str("priority order is empty"),
            Self::PriorityDuplicate(ch) => {
                write!(f, "priority order names {} twice", ch.channel().name())
            }
            Self::IpsMinFractionOutOfRange => {
                f.write_str("ips_min_fraction must be within 0.5..=1.0")
            }
            Self::NominalPowerInvalid(ch) => {
                write!(
                    f,
                    "nominal_kw of {} must be finite and >= 0",
                    ch.channel().name()
                )
            }
            Self::EcsCapsInvalid => {
                f.write_str("ecs_mode_cap_kw must be finite, >= 0 and non-increasing")
            }
            Self::WorstCaseBelowThreshold => {
                f.write_str("worst_case_load_kw must be finite and >= threshold_kw")
            }
            Self::EpgsLossInvalid => f.write_str("epgs_loss_kw must be finite and >= 0"),
            Self::PlausibleRangeInvalid => {
                f.write_str("plausibility ranges must be finite, min < max")
            }
            Self::PredictiveParameterInvalid => f.write_str(
                "predictive margins must be finite and >= 0, fraction_step within 0.01..=0.5",
            ),
        }
    }
}

impl core::error::Error for ConfigValidateError {}

fn finite_non_negative(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}

fn valid_range(r: (f32, f32)) -> bool {
    r.0.is_finite() && r.1.is_finite() && r.0 < r.1
}

impl EmsConfig {
    /// The paper's configuration with another strategy.
    pub fn with_strategy(strategy: Strategy) -> Self {
        EmsConfig {
            strategy,
            ..EmsConfig::default()
        }
    }

    /// The limit on the total power in force with `capability` as received, kW, and
    /// whether it follows the generation (the rule's fraction of a usable capability):
    /// see [`LimitRule`]. A capability the firmware cannot use (not healthy, not finite,
    /// negative, or above [`Self::channel_power_max_kw`] times the generators on
    /// line) gives `threshold_kw`.
    pub fn limit(&self, capability: &crate::GenerationCapability) -> (f32, bool) {
        match self.limit_rule {
            LimitRule::FractionOfAvailable { fraction } if self.capability_usable(capability) => {
                (fraction * capability.available_kw, true)
            }
            _ => (self.threshold_kw, false),
        }
    }

    /// Whether [`Self::limit`] can use `c`: healthy, finite, not negative, at most
    /// [`Self::channel_power_max_kw`] per generator on line, and no power without a
    /// generator on line.
    fn capability_usable(&self, c: &crate::GenerationCapability) -> bool {
        let most = self.channel_power_max_kw * f32::from(c.generators_online.max(1));
        c.health.is_ok()
            && c.available_kw.is_finite()
            && (0.0..=most).contains(&c.available_kw)
            && (c.generators_online > 0 || c.available_kw == 0.0)
    }

    /// Checks every parameter; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        use ConfigValidateError as E;
        if !(self.threshold_kw.is_finite() && self.threshold_kw > 0.0) {
            return Err(E::ThresholdNotPositive);
        }
        if let LimitRule::FractionOfAvailable { fraction } = self.limit_rule
            && !(fraction > 0.0 && fraction <= 1.0)
        {
            return Err(E::LimitFractionOutOfRange);
        }
        if !(finite_non_negative(self.hysteresis_kw) && self.hysteresis_kw < self.threshold_kw) {
            return Err(E::HysteresisOutOfRange);
        }
        if self.power_filter_tau_us == 0 || self.rate_filter_tau_us == 0 {
            return Err(E::FilterTauZero);
        }
        if self.stale_after_us == 0 {
            return Err(E::StaleTimeoutZero);
        }
        if self.sspc_dwell_us < SSPC_MIN_TOGGLE_US {
            return Err(E::SspcDwellTooShort);
        }
        if self.shed_step_us < self.power_filter_tau_us {
            return Err(E::ShedStepTooShort);
        }
        if self.restore_dwell_us == 0
            || self.ecs_persist_us == 0
            || self.ecs_dwell_us == 0
            || self.ecs_raise_dwell_us == 0
        {
            return Err(E::DwellZero);
        }
        if self.overload_horizon_us > MAX_HORIZON_US || self.predictive.horizon_us > MAX_HORIZON_US
        {
            return Err(E::HorizonTooLong);
        }
        if self.priority.as_slice().is_empty() {
            return Err(E::PriorityEmpty);
        }
        // PriorityOrder::new rejects duplicates; re-check in case of a future
        // constructor that does not.
        for (i, ch) in self.priority.iter().enumerate() {
            if self
                .priority
                .iter()
                .skip(i.saturating_add(1))
                .any(|o| o == ch)
            {
                return Err(E::PriorityDuplicate(ch));
            }
        }
        if !(0.5..=1.0).contains(&self.ips_min_fraction) {
            return Err(E::IpsMinFractionOutOfRange);
        }
        for (ch, &kw) in SheddableChannel::ALL.iter().zip(self.nominal_kw.iter()) {
            if !finite_non_negative(kw) {
                return Err(E::NominalPowerInvalid(*ch));
            }
        }
        if !self
            .ecs_mode_cap_kw
            .iter()
            .all(|&kw| finite_non_negative(kw))
            || self.ecs_mode_cap_kw.windows(2).any(|w| match w {
                [hi, lo] => lo > hi,
                _ => false,
            })
        {
            return Err(E::EcsCapsInvalid);
        }
        if !(self.worst_case_load_kw.is_finite() && self.worst_case_load_kw >= self.threshold_kw) {
            return Err(E::WorstCaseBelowThreshold);
        }
        if !finite_non_negative(self.epgs_loss_kw) {
            return Err(E::EpgsLossInvalid);
        }
        if !valid_range(self.voltage_range_v)
            || !valid_range(self.current_range_a)
            || !self.channel_power_max_kw.is_finite()
            || self.channel_power_max_kw <= 0.0
        {
            return Err(E::PlausibleRangeInvalid);
        }
        let p = &self.predictive;
        if !finite_non_negative(p.target_margin_kw)
            || !finite_non_negative(p.shed_band_kw)
            || !finite_non_negative(p.partial_min_kw)
            || !finite_non_negative(p.step_allowance_kw)
            || !finite_non_negative(p.raise_reserve_kw)
            || !finite_non_negative(p.restore_reserve_kw)
            || !(0.01..=0.5).contains(&p.fraction_step)
        {
            return Err(E::PredictiveParameterInvalid);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        assert_eq!(EmsConfig::default().validate(), Ok(()));
        assert_eq!(
            EmsConfig::with_strategy(Strategy::Predictive).validate(),
            Ok(())
        );
    }

    #[test]
    fn each_check_rejects() {
        type E = ConfigValidateError;
        type Mutate = fn(&mut EmsConfig);
        let cases: [(Mutate, E); 20] = [
            (|c| c.ips_min_fraction = 0.4, E::IpsMinFractionOutOfRange),
            (
                |c| c.ips_min_fraction = f32::NAN,
                E::IpsMinFractionOutOfRange,
            ),
            (|c| c.threshold_kw = f32::NAN, E::ThresholdNotPositive),
            (|c| c.threshold_kw = 0.0, E::ThresholdNotPositive),
            (
                |c| c.limit_rule = LimitRule::FractionOfAvailable { fraction: 0.0 },
                E::LimitFractionOutOfRange,
            ),
            (
                |c| c.limit_rule = LimitRule::FractionOfAvailable { fraction: 1.01 },
                E::LimitFractionOutOfRange,
            ),
            (
                |c| c.limit_rule = LimitRule::FractionOfAvailable { fraction: f32::NAN },
                E::LimitFractionOutOfRange,
            ),
            (|c| c.hysteresis_kw = 200.0, E::HysteresisOutOfRange),
            (|c| c.hysteresis_kw = -1.0, E::HysteresisOutOfRange),
            (|c| c.rate_filter_tau_us = 0, E::FilterTauZero),
            (|c| c.stale_after_us = 0, E::StaleTimeoutZero),
            (|c| c.sspc_dwell_us = 29_999, E::SspcDwellTooShort),
            (|c| c.shed_step_us = 1_000, E::ShedStepTooShort),
            (|c| c.ecs_dwell_us = 0, E::DwellZero),
            (
                |c| c.overload_horizon_us = MAX_HORIZON_US + 1,
                E::HorizonTooLong,
            ),
            (
                |c| c.nominal_kw[SheddableChannel::IpsZone1.index()] = f32::INFINITY,
                E::NominalPowerInvalid(SheddableChannel::IpsZone1),
            ),
            (
                |c| c.ecs_mode_cap_kw[EcsMode::Eco2.index()] = 80.0,
                E::EcsCapsInvalid,
            ),
            (|c| c.worst_case_load_kw = 50.0, E::WorstCaseBelowThreshold),
            (
                |c| c.voltage_range_v = (10.0, 5.0),
                E::PlausibleRangeInvalid,
            ),
            (
                |c| c.predictive.fraction_step = 0.0,
                E::PredictiveParameterInvalid,
            ),
        ];
        for (mutate, expected) in cases {
            let mut c = EmsConfig::default();
            mutate(&mut c);
            assert_eq!(c.validate(), Err(expected));
        }
    }

    #[test]
    fn strategy_names() {
        for s in Strategy::ALL {
            assert_eq!(Strategy::from_name(s.name()), Some(s));
        }
        assert_eq!(Strategy::from_name("paper"), Some(Strategy::PaperThreshold));
        assert_eq!(Strategy::from_name("fast"), None);
    }

    #[test]
    fn priority_order_is_checked() {
        use SheddableChannel as S;
        assert_eq!(
            PriorityOrder::new(&[]),
            Err(ConfigValidateError::PriorityEmpty)
        );
        assert_eq!(
            PriorityOrder::new(&[S::Ife, S::IpsZone1, S::Ife]),
            Err(ConfigValidateError::PriorityDuplicate(S::Ife))
        );
        let p = PriorityOrder::new(&[S::IpsZone1, S::Ife]).unwrap();
        assert!(p.contains(S::Ife) && !p.contains(S::EquipFurn));
        assert_eq!(PriorityOrder::default().as_slice().len(), SHEDDABLE_COUNT);
    }
}
