//! The plant's ports: what a controller (the EMS) sets, what the sensors give,
//! and the [`Controller`] trait through which any EMS drives the plant.
//!
//! The plant never knows who controls it: `aea simulate` links the firmware
//! in-process through [`Controller`], `aea plant` maps the same [`Commands`] and
//! [`Measurements`] onto CAN and shared memory. Channel indices, ECS modes and
//! SSPC states follow `docs/channels.md`.
//!
//! ```
//! use plant_emulator::ports::{Commands, Controller, Measurements, NoEms};
//! let mut ems = NoEms;
//! let mut cmd = Commands::default();
//! ems.on_frame(0, 0.0, &Measurements::default(), &mut cmd);
//! assert_eq!(cmd.supply_fraction, [1.0; 7]);
//! ```

/// Number of SSPC load channels (docs/channels.md).
pub const N_CHANNELS: usize = can_dbc::contract::Channel::COUNT;
/// Number of channels the EMS may command (indices 0..=6).
pub const N_SHEDDABLE: usize = can_dbc::contract::Channel::COMMANDABLE_COUNT;

/// SSPC channel state (the DBC's `VAL_TABLE_ SspcState`), from the contract.
pub use can_dbc::contract::SspcState;
/// Channel indices of docs/channels.md (`usize` constants and `NAMES`), from the contract.
pub use can_dbc::contract::ch;
/// ECS operative modes of docs/channels.md (`u8` constants, 0 FULL .. 4 MIN), from the contract.
pub use can_dbc::contract::ecs_mode;

/// What the EMS sets each frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands {
    /// Commanded supply fraction (SSPC output voltage / bus voltage, 0..1) of channels 0..=6.
    pub supply_fraction: [f64; N_SHEDDABLE],
    /// Commanded ECS operative mode, 0 (FULL) ..= 4 (MIN); larger values are read as MIN.
    pub ecs_mode: u8,
}

impl Default for Commands {
    fn default() -> Self {
        Commands {
            supply_fraction: [1.0; N_SHEDDABLE],
            ecs_mode: ecs_mode::FULL,
        }
    }
}

/// Physical faults of the plant itself, set by a fault-insertion unit (test equipment),
/// not by the EMS: what changes the physics, as opposed to a sensor or a card lying
/// about it. The default is the healthy plant (no effect at all: same trace bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbances {
    /// The generator is on line (false: the engine or the GCU dropped it; its
    /// regulator is reset, as a GCU re-excites from a soft start).
    pub gen_online: bool,
    /// Available fraction of the generator's rating (0..=1): a derated machine (a hot
    /// winding, a lower shaft speed) whose current limit scales with it.
    pub gen_rating_fraction: f64,
    /// Per channel, the load's draw relative to its model (1 = nominal; 1.5 = a load
    /// drawing 50 % above its budget: a heater mat with a shorted section, a seized pump).
    pub load_scale: [f64; N_CHANNELS],
    /// Per channel, the SSPC's switch failed open: no supply whatever the command,
    /// essential channels included.
    pub sspc_open: [bool; N_CHANNELS],
}

impl Default for Disturbances {
    fn default() -> Self {
        Disturbances {
            gen_online: true,
            gen_rating_fraction: 1.0,
            load_scale: [1.0; N_CHANNELS],
            sspc_open: [false; N_CHANNELS],
        }
    }
}

/// Flight phase code of the mission profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FlightPhase {
    /// On ground.
    Ground = 0,
    /// Take-off / initial climb.
    Climb = 1,
    /// Cruise or hold.
    #[default]
    Cruise = 2,
    /// Approach.
    Approach = 3,
    /// Go-around.
    GoAround = 4,
}

impl FlightPhase {
    /// From the CSV code; unknown codes read as cruise.
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => FlightPhase::Ground,
            1 => FlightPhase::Climb,
            3 => FlightPhase::Approach,
            4 => FlightPhase::GoAround,
            _ => FlightPhase::Cruise,
        }
    }
}

/// One SSPC channel as its sensors see it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelMeas {
    /// Power delivered to the load, kW.
    pub power_kw: f64,
    /// Channel current (bus side, average), A.
    pub current_a: f64,
    /// Channel output voltage (supply fraction x bus voltage), V.
    pub voltage_v: f64,
    /// SSPC state.
    pub state: SspcState,
    /// Actual supply fraction (after the soft ramp), 0..1.
    pub supply_fraction: f64,
}

/// ECS outputs and flags.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EcsMeas {
    /// Mode the ECS is actually in (the command, once accepted).
    pub actual_mode: u8,
    /// Absorbed electrical power, kW.
    pub power_kw: f64,
    /// Compressor cannot reduce flow further without losing its stall margin.
    pub stall_margin_low: bool,
    /// Cabin temperature out of range (more than 1 degC from the reference).
    pub cabin_temp_oor: bool,
    /// The lowest-power mode (largest mode value) the ECS accepts now.
    pub min_mode_allowed: u8,
    /// Compressor stall margin, fraction of flow (flow - surge flow) / flow.
    pub stall_margin: f64,
    /// Outlet (supply) mass flow, kg/s.
    pub outlet_mass_flow_kg_s: f64,
    /// Outlet (supply) air temperature, degC.
    pub outlet_temp_c: f64,
    /// Outlet temperature target set by the cabin temperature controller, degC.
    pub target_temp_c: f64,
}

/// IPS status.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IpsMeas {
    /// De-icing zones heating now: bit 0 = zone 1, bit 1 = zone 2, bit 2 = zone 3.
    pub active_zones: u8,
    /// Icing detected (icing severity > 0).
    pub icing: bool,
    /// Icing severity of the mission, 0 none .. 3 severe.
    pub icing_level: u8,
    /// Total IPS power, kW.
    pub power_kw: f64,
    /// Ice thickness on parting strips, zone 1, 2, 3, mm.
    pub ice_mm: [f64; 4],
    /// Outer surface (ice or mat) temperature of parting strips, zone 1, 2, 3, degC.
    pub surface_temp_c: [f64; 4],
    /// Cloud liquid water content, g/m3.
    pub lwc_g_m3: f64,
    /// Cloud median volumetric droplet diameter, um.
    pub mvd_um: f64,
    /// In icing with the parting strips' surface below their anti-icing set point.
    pub parting_below_anti_icing: bool,
}

/// Surface groups of the flight controls, in the order of [`FcsMeas`]'s arrays.
pub const FCS_GROUPS: [&str; 5] = ["aileron", "elevator", "rudder", "flap", "spoiler"];

/// Flight-control actuators.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FcsMeas {
    /// Largest |commanded - actual deflection| in each surface group ([`FCS_GROUPS`]), deg.
    pub tracking_error_deg: [f64; 5],
    /// Power regenerated by aiding loads and dumped in the drives' brake resistors, kW.
    pub regen_kw: f64,
}

/// Cabin state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CabinMeas {
    /// Mean passenger-cabin air temperature, degC.
    pub cabin_temp_c: f64,
    /// Cockpit air temperature, degC.
    pub cockpit_temp_c: f64,
    /// Cabin temperature reference, degC.
    pub temp_ref_c: f64,
    /// Cabin pressure, mbar.
    pub pressure_mbar: f64,
    /// Cabin pressure set point of the outflow-valve controller, mbar.
    pub pressure_setpoint_mbar: f64,
}

/// Flight state from the mission.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlightMeas {
    /// Pressure altitude, m.
    pub altitude_m: f64,
    /// True air speed, m/s.
    pub tas_mps: f64,
    /// Outside air temperature, K.
    pub oat_k: f64,
    /// Flight phase.
    pub phase: FlightPhase,
    /// Gear commanded down.
    pub gear_down_cmd: bool,
}

/// What the sensors give, once per frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Simulation time at the end of the frame, s (test starts at 150 s).
    pub t_s: f64,
    /// Frames completed.
    pub frame: u64,
    /// Generator output current, A.
    pub gen_current_a: f64,
    /// Bus (DC link) voltage, V.
    pub gen_voltage_v: f64,
    /// Generator online and regulating.
    pub gen_available: bool,
    /// The GCU's current limit is acting (the bus droops).
    pub gen_current_limit: bool,
    /// The generator is off line (dropped by its engine or its GCU).
    pub gen_tripped: bool,
    /// The generator runs derated (below its full rating).
    pub gen_derated: bool,
    /// Generators on line (0 when the bus is off line), as the GCUs report them.
    pub gens_online: u32,
    /// Continuous power the generators on line can give now: their maximum continuous
    /// rating times their derating, 0 off line, kW (what the GCUs report).
    pub gen_available_kw: f64,
    /// Short-time capability of the generators on line: the power at the GCUs' current
    /// limit at nominal voltage (`current_limit_pu` times the available rating), kW.
    pub gen_short_time_kw: f64,
    /// Per channel (all 11).
    pub channels: [ChannelMeas; N_CHANNELS],
    /// ECS.
    pub ecs: EcsMeas,
    /// IPS.
    pub ips: IpsMeas,
    /// Cabin.
    pub cabin: CabinMeas,
    /// Flight state.
    pub flight: FlightMeas,
    /// EPGS internal loss, kW.
    pub epgs_loss_kw: f64,
    /// Total power: all loads + EPGS internal loss (generator shaft power), kW.
    pub total_power_kw: f64,
    /// Generator shaft speed, rpm.
    pub gen_speed_rpm: f64,
    /// Generator electrical frequency, Hz.
    pub gen_frequency_hz: f64,
    /// Flight-control actuators.
    pub fcs: FcsMeas,
}

/// Anything that drives the plant: called once per 1 ms frame, before the frame is stepped.
pub trait Controller {
    /// Reads the measurements of the last frame and updates the commands in place.
    fn on_frame(&mut self, frame: u64, t_s: f64, meas: &Measurements, cmd: &mut Commands);
}

/// No EMS: the commands stay at their defaults (all supplies full, ECS FULL).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoEms;

impl Controller for NoEms {
    #[inline]
    fn on_frame(&mut self, _frame: u64, _t_s: f64, _meas: &Measurements, _cmd: &mut Commands) {}
}
