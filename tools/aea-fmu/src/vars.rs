//! The variables of the two FMUs: one table per FMU, the single source of the model
//! description, of the C interface's value references and of `docs/fmi.md`'s tables.
//!
//! The plant's outputs and the EMS's inputs are the same [`Measurements`] fields under the
//! same names (so a master connects them by name); the EMS's outputs and the plant's inputs
//! are the same [`Commands`]. Names follow `trace.csv`'s columns where a column exists.
//!
//! ```
//! use aea_fmu::vars::{Causality, Fmu, variables};
//! let vars = variables(Fmu::Plant);
//! assert!(vars.iter().any(|v| v.name == "total_power_kw" && v.causality == Causality::Output));
//! ```

use plant_emulator::ports::{
    Commands, FCS_GROUPS, FlightPhase, Measurements, N_CHANNELS, N_SHEDDABLE, SspcState, ch,
};

/// Which FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmu {
    /// The plant emulator (commands in, measurements out).
    Plant,
    /// The EMS firmware with its CAN interfaces (measurements in, commands out).
    Ems,
}

impl Fmu {
    /// The model identifier (the binary's and the `.fmu`'s name).
    pub fn model_identifier(self) -> &'static str {
        match self {
            Fmu::Plant => "aea_plant",
            Fmu::Ems => "aea_ems",
        }
    }

    /// The FMI 3.0 instantiation token / FMI 2.0 GUID: it names the FMU and its
    /// interface version, so a binary loaded under the wrong description refuses it.
    pub fn token(self) -> &'static str {
        match self {
            Fmu::Plant => "{a3e0f1b2-7c4d-4e5f-9a01-706c616e7401}",
            Fmu::Ems => "{a3e0f1b2-7c4d-4e5f-9a01-656d73000001}",
        }
    }

    /// The FMU a token names.
    pub fn from_token(t: &str) -> Option<Fmu> {
        [Fmu::Plant, Fmu::Ems].into_iter().find(|f| f.token() == t)
    }
}

/// FMI base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `Float64` (FMI 3.0) / `Real` (FMI 2.0).
    Float64,
    /// `Int32` / `Integer`.
    Int32,
    /// `Boolean`.
    Boolean,
}

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The FMI 3.0 independent variable (`time`).
    Independent,
    /// Set by the master before `exitInitializationMode`.
    Parameter,
    /// Set by the master at each communication point.
    Input,
    /// Read by the master.
    Output,
}

/// A field of [`Measurements`] (or a figure derived from it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Meas {
    /// `t_s`.
    TimeS,
    /// Generator current.
    GenCurrentA,
    /// Bus voltage.
    GenVoltageV,
    /// Generator available.
    GenAvailable,
    /// Current limit acting.
    GenCurrentLimit,
    /// Generator off line.
    GenTripped,
    /// Generator derated.
    GenDerated,
    /// Channel power.
    ChPowerKw(usize),
    /// Channel current.
    ChCurrentA(usize),
    /// Channel voltage.
    ChVoltageV(usize),
    /// SSPC state.
    ChState(usize),
    /// Actual supply fraction.
    ChSupply(usize),
    /// ECS actual mode.
    EcsMode,
    /// ECS absorbed power.
    EcsPowerKw,
    /// ECS stall margin low.
    EcsStallMarginLow,
    /// ECS cabin temperature out of range.
    EcsCabinTempOor,
    /// ECS lowest-power mode allowed.
    EcsMinModeAllowed,
    /// ECS stall margin.
    EcsStallMargin,
    /// ECS outlet flow.
    EcsMassFlowKgS,
    /// ECS outlet temperature.
    EcsOutletTempC,
    /// ECS outlet target.
    EcsTargetTempC,
    /// IPS zones heating.
    IpsActiveZones,
    /// Icing.
    Icing,
    /// Icing level.
    IcingLevel,
    /// IPS total power.
    IpsTotalPowerKw,
    /// Ice thickness of a strip.
    IceMm(usize),
    /// Surface temperature of a strip.
    SurfaceTempC(usize),
    /// Liquid water content.
    LwcGM3,
    /// Droplet diameter.
    MvdUm,
    /// Parting strips below anti-icing set point.
    PartingBelowAntiIcing,
    /// FCS tracking error of a group.
    FcsTrackingDeg(usize),
    /// FCS regenerated power.
    FcsRegenKw,
    /// Cabin temperature.
    CabinTempC,
    /// Cockpit temperature.
    CockpitTempC,
    /// Cabin temperature reference.
    CabinTempRefC,
    /// Cabin pressure.
    CabinPressureMbar,
    /// Cabin pressure set point.
    CabinPressureSetpointMbar,
    /// Altitude.
    AltitudeM,
    /// True air speed.
    TasMps,
    /// Outside air temperature.
    OatK,
    /// Flight phase code.
    FlightPhase,
    /// Gear commanded down.
    GearDownCmd,
    /// EPGS loss.
    EpgsLossKw,
    /// Total power.
    TotalPowerKw,
    /// Generator speed.
    GenSpeedRpm,
    /// Generator frequency.
    GenFrequencyHz,
    /// Sum of the four IPS channels' power (the trace's `ips_power_kw`); plant only.
    IpsChannelsPowerKw,
}

/// What a variable stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Field {
    /// The FMI 3.0 independent variable `time`.
    Time,
    /// A measurement.
    Meas(Meas),
    /// Commanded supply fraction of channel 0..=6.
    SupplyCmd(usize),
    /// Commanded ECS mode.
    EcsModeCmd,
    /// A parameter, by its index in the FMU's parameter list.
    Param(usize),
}

/// One variable of an FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// Name in the model description.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Base type.
    pub kind: Kind,
    /// Causality.
    pub causality: Causality,
    /// Unit (empty: dimensionless or a code).
    pub unit: &'static str,
    /// One-line description.
    pub description: String,
    /// What it stands for.
    pub field: Field,
    /// Start value (inputs and parameters), as f64 (0/1 for Boolean).
    pub start: Option<f64>,
}

/// A parameter of an FMU: name, type, unit, description (its start comes from the scenario).
pub type ParamSpec = (&'static str, Kind, &'static str, &'static str);

/// The plant's parameters (what a scenario sets that a study varies most).
pub const PLANT_PARAMS: [ParamSpec; 4] = [
    (
        "epgs_rating_kw",
        Kind::Float64,
        "kW",
        "Rating of one generator (scenario epgs.rating_kw)",
    ),
    (
        "epgs_voltage_v",
        Kind::Float64,
        "V",
        "Bus voltage reference, 200..300 V (scenario epgs.voltage_v)",
    ),
    (
        "epgs_current_limit_pu",
        Kind::Float64,
        "",
        "GCU current limit, multiple of rated current 1..3 (scenario epgs.current_limit_pu)",
    ),
    (
        "epgs_engine_failed",
        Kind::Boolean,
        "",
        "One engine failed: half the generation on line (scenario epgs.engine_failed)",
    ),
];

/// The EMS's parameters (its configuration).
pub const EMS_PARAMS: [ParamSpec; 6] = [
    (
        "ems_threshold_kw",
        Kind::Float64,
        "kW",
        "Overload threshold (scenario ems.threshold_kw)",
    ),
    (
        "ems_restore_hysteresis_kw",
        Kind::Float64,
        "kW",
        "Restore hysteresis; 0 keeps the firmware's default (scenario ems.restore_hysteresis_kw)",
    ),
    (
        "ems_strategy",
        Kind::Int32,
        "",
        "Strategy: 0 paper threshold, 1 predictive (scenario ems.strategy)",
    ),
    (
        "engine_failed",
        Kind::Boolean,
        "",
        "One engine failed, as the plant's CAN nodes report it (scenario epgs.engine_failed)",
    ),
    (
        "test_start_s",
        Kind::Float64,
        "s",
        "Start of the test phase, as the plant's CAN nodes report it (scenario enable.ips_s)",
    ),
    (
        "control_period_ms",
        Kind::Int32,
        "",
        "Period of the firmware's control task, whole ms (default 10)",
    ),
];

fn lower(name: &str) -> String {
    name.to_ascii_lowercase()
}

fn meas_list() -> Vec<(String, Kind, &'static str, String, Meas)> {
    use Kind::{Boolean as B, Float64 as F, Int32 as I};
    let mut v: Vec<(String, Kind, &'static str, String, Meas)> = Vec::new();
    let mut p = |n: &str, k: Kind, u: &'static str, d: &str, m: Meas| {
        v.push((n.to_string(), k, u, d.to_string(), m));
    };
    p("t_s", F, "s", "Time of the measurements", Meas::TimeS);
    p(
        "total_power_kw",
        F,
        "kW",
        "Total power: all loads + EPGS loss",
        Meas::TotalPowerKw,
    );
    p(
        "gen_voltage_v",
        F,
        "V",
        "Bus (DC link) voltage",
        Meas::GenVoltageV,
    );
    p(
        "gen_current_a",
        F,
        "A",
        "Generator output current",
        Meas::GenCurrentA,
    );
    p(
        "gen_available",
        B,
        "",
        "Generator online and regulating",
        Meas::GenAvailable,
    );
    p(
        "gen_current_limit",
        B,
        "",
        "GCU current limit acting",
        Meas::GenCurrentLimit,
    );
    p("gen_tripped", B, "", "Generator off line", Meas::GenTripped);
    p("gen_derated", B, "", "Generator derated", Meas::GenDerated);
    p(
        "epgs_loss_kw",
        F,
        "kW",
        "EPGS internal loss",
        Meas::EpgsLossKw,
    );
    p(
        "gen_speed_rpm",
        F,
        "rpm",
        "Generator shaft speed",
        Meas::GenSpeedRpm,
    );
    p(
        "gen_frequency_hz",
        F,
        "Hz",
        "Generator electrical frequency",
        Meas::GenFrequencyHz,
    );
    for (c, n) in ch::NAMES.iter().enumerate().take(N_CHANNELS) {
        let n = lower(n);
        p(
            &format!("{n}_power_kw"),
            F,
            "kW",
            &format!("Power delivered on channel {n}"),
            Meas::ChPowerKw(c),
        );
        p(
            &format!("{n}_current_a"),
            F,
            "A",
            &format!("Current of channel {n}"),
            Meas::ChCurrentA(c),
        );
        p(
            &format!("{n}_voltage_v"),
            F,
            "V",
            &format!("Output voltage of channel {n}"),
            Meas::ChVoltageV(c),
        );
        p(
            &format!("{n}_state"),
            I,
            "",
            &format!(
                "SSPC state of channel {n} (0 OFF 1 ON 2 FADED 3 TRIP_I2T 4 TRIP_INSTANT 5 FAIL_OPEN)"
            ),
            Meas::ChState(c),
        );
        p(
            &format!("{n}_supply"),
            F,
            "",
            &format!("Actual supply fraction of channel {n}, 0..1"),
            Meas::ChSupply(c),
        );
    }
    p(
        "ecs_mode",
        I,
        "",
        "ECS mode in force, 0 FULL .. 4 MIN",
        Meas::EcsMode,
    );
    p(
        "ecs_absorbed_power_kw",
        F,
        "kW",
        "ECS absorbed power",
        Meas::EcsPowerKw,
    );
    p(
        "ecs_stall_margin_low",
        B,
        "",
        "ECS compressor at its stall margin",
        Meas::EcsStallMarginLow,
    );
    p(
        "ecs_cabin_temp_oor",
        B,
        "",
        "Cabin temperature out of range",
        Meas::EcsCabinTempOor,
    );
    p(
        "ecs_min_mode_allowed",
        I,
        "",
        "Lowest-power ECS mode accepted now",
        Meas::EcsMinModeAllowed,
    );
    p(
        "ecs_stall_margin",
        F,
        "",
        "Compressor stall margin, fraction of flow",
        Meas::EcsStallMargin,
    );
    p(
        "ecs_mass_flow_kg_s",
        F,
        "kg/s",
        "ECS outlet mass flow",
        Meas::EcsMassFlowKgS,
    );
    p(
        "ecs_outlet_temp_c",
        F,
        "degC",
        "ECS outlet temperature",
        Meas::EcsOutletTempC,
    );
    p(
        "ecs_target_temp_c",
        F,
        "degC",
        "ECS outlet temperature target",
        Meas::EcsTargetTempC,
    );
    p(
        "ips_active_zones",
        I,
        "",
        "IPS zones heating (bit 0 zone 1 .. bit 2 zone 3)",
        Meas::IpsActiveZones,
    );
    p("icing", B, "", "Icing detected", Meas::Icing);
    p(
        "icing_level",
        I,
        "",
        "Icing severity 0 none .. 3 severe",
        Meas::IcingLevel,
    );
    p(
        "ips_total_power_kw",
        F,
        "kW",
        "Total IPS power as the IPS reports it",
        Meas::IpsTotalPowerKw,
    );
    for (k, z) in ["parting", "zone1", "zone2", "zone3"].iter().enumerate() {
        p(
            &format!("ice_{z}_mm"),
            F,
            "mm",
            &format!("Ice thickness, {z}"),
            Meas::IceMm(k),
        );
        p(
            &format!("ips_{z}_surface_temp_c"),
            F,
            "degC",
            &format!("Outer surface temperature, {z}"),
            Meas::SurfaceTempC(k),
        );
    }
    p(
        "lwc_g_m3",
        F,
        "g/m3",
        "Cloud liquid water content",
        Meas::LwcGM3,
    );
    p(
        "mvd_um",
        F,
        "um",
        "Cloud median volumetric droplet diameter",
        Meas::MvdUm,
    );
    p(
        "parting_below_anti_icing",
        B,
        "",
        "In icing with the parting strips below their anti-icing set point",
        Meas::PartingBelowAntiIcing,
    );
    for (k, g) in FCS_GROUPS.iter().enumerate() {
        p(
            &format!("fcs_{g}_tracking_error_deg"),
            F,
            "deg",
            &format!("Largest tracking error, {g} group"),
            Meas::FcsTrackingDeg(k),
        );
    }
    p(
        "fcs_regen_kw",
        F,
        "kW",
        "FCS regenerated power dumped in brake resistors",
        Meas::FcsRegenKw,
    );
    p(
        "cabin_temp_c",
        F,
        "degC",
        "Mean passenger-cabin temperature",
        Meas::CabinTempC,
    );
    p(
        "cockpit_temp_c",
        F,
        "degC",
        "Cockpit temperature",
        Meas::CockpitTempC,
    );
    p(
        "cabin_temp_ref_c",
        F,
        "degC",
        "Cabin temperature reference",
        Meas::CabinTempRefC,
    );
    p(
        "cabin_pressure_mbar",
        F,
        "mbar",
        "Cabin pressure",
        Meas::CabinPressureMbar,
    );
    p(
        "cabin_pressure_setpoint_mbar",
        F,
        "mbar",
        "Cabin pressure set point",
        Meas::CabinPressureSetpointMbar,
    );
    p("altitude_m", F, "m", "Pressure altitude", Meas::AltitudeM);
    p("tas_mps", F, "m/s", "True air speed", Meas::TasMps);
    p("oat_k", F, "K", "Outside air temperature", Meas::OatK);
    p(
        "flight_phase",
        I,
        "",
        "Flight phase 0 ground 1 climb 2 cruise 3 approach 4 go-around",
        Meas::FlightPhase,
    );
    p(
        "gear_down_cmd",
        B,
        "",
        "Gear commanded down",
        Meas::GearDownCmd,
    );
    v
}

/// Value reference of the first input, output and parameter.
const VR_INPUT: u32 = 1;
const VR_OUTPUT: u32 = 500;
const VR_PARAM: u32 = 900;

/// The variables of `fmu`, in value-reference order. `time` (vr 0) is listed for FMI 3.0
/// only by the description writer ([`crate::description`]).
pub fn variables(fmu: Fmu) -> Vec<Var> {
    let mut out = vec![Var {
        name: "time".into(),
        vr: 0,
        kind: Kind::Float64,
        causality: Causality::Independent,
        unit: "s",
        description: "Simulation time".into(),
        field: Field::Time,
        start: None,
    }];
    let cmds = commands_list();
    let (ins, outs) = match fmu {
        Fmu::Plant => (
            cmds.iter()
                .map(|c| (c.clone(), Causality::Input))
                .collect::<Vec<_>>(),
            meas_list()
                .into_iter()
                .chain(std::iter::once((
                    "ips_power_kw".to_string(),
                    Kind::Float64,
                    "kW",
                    "Sum of the four IPS channels' power".to_string(),
                    Meas::IpsChannelsPowerKw,
                )))
                .map(|(n, k, u, d, m)| ((n, k, u, d, Field::Meas(m), None), Causality::Output))
                .collect::<Vec<_>>(),
        ),
        Fmu::Ems => (
            meas_list()
                .into_iter()
                .filter(|x| x.4 != Meas::TimeS)
                .map(|(n, k, u, d, m)| ((n, k, u, d, Field::Meas(m), Some(0.0)), Causality::Input))
                .collect(),
            cmds.iter()
                .map(|c| {
                    (
                        (c.0.clone(), c.1, c.2, c.3.clone(), c.4, None),
                        Causality::Output,
                    )
                })
                .collect(),
        ),
    };
    for (k, ((name, kind, unit, description, field, start), causality)) in
        ins.into_iter().enumerate()
    {
        out.push(Var {
            name,
            vr: VR_INPUT + k as u32,
            kind,
            causality,
            unit,
            description,
            field,
            start,
        });
    }
    for (k, ((name, kind, unit, description, field, start), causality)) in
        outs.into_iter().enumerate()
    {
        out.push(Var {
            name,
            vr: VR_OUTPUT + k as u32,
            kind,
            causality,
            unit,
            description,
            field,
            start,
        });
    }
    let params: &[ParamSpec] = match fmu {
        Fmu::Plant => &PLANT_PARAMS,
        Fmu::Ems => &EMS_PARAMS,
    };
    for (k, (name, kind, unit, description)) in params.iter().enumerate() {
        out.push(Var {
            name: name.to_string(),
            vr: VR_PARAM + k as u32,
            kind: *kind,
            causality: Causality::Parameter,
            unit,
            description: description.to_string(),
            field: Field::Param(k),
            start: Some(0.0),
        });
    }
    out
}

type CmdRow = (String, Kind, &'static str, String, Field, Option<f64>);

fn commands_list() -> Vec<CmdRow> {
    let mut v: Vec<CmdRow> = ch::NAMES
        .iter()
        .take(N_SHEDDABLE)
        .enumerate()
        .map(|(c, n)| {
            let n = lower(n);
            (
                format!("{n}_supply_cmd"),
                Kind::Float64,
                "",
                format!("Commanded supply fraction of channel {n}, 0..1"),
                Field::SupplyCmd(c),
                Some(1.0),
            )
        })
        .collect();
    v.push((
        "ecs_mode_cmd".into(),
        Kind::Int32,
        "",
        "Commanded ECS mode, 0 FULL .. 4 MIN".into(),
        Field::EcsModeCmd,
        Some(0.0),
    ));
    v
}

fn b(x: bool) -> f64 {
    if x { 1.0 } else { 0.0 }
}

/// The value of a measurement field (Boolean as 0/1, codes as their integer).
pub fn get_meas(m: &Measurements, f: Meas) -> f64 {
    let c = &m.channels;
    match f {
        Meas::TimeS => m.t_s,
        Meas::GenCurrentA => m.gen_current_a,
        Meas::GenVoltageV => m.gen_voltage_v,
        Meas::GenAvailable => b(m.gen_available),
        Meas::GenCurrentLimit => b(m.gen_current_limit),
        Meas::GenTripped => b(m.gen_tripped),
        Meas::GenDerated => b(m.gen_derated),
        Meas::ChPowerKw(k) => c[k].power_kw,
        Meas::ChCurrentA(k) => c[k].current_a,
        Meas::ChVoltageV(k) => c[k].voltage_v,
        Meas::ChState(k) => f64::from(c[k].state.raw()),
        Meas::ChSupply(k) => c[k].supply_fraction,
        Meas::EcsMode => f64::from(m.ecs.actual_mode),
        Meas::EcsPowerKw => m.ecs.power_kw,
        Meas::EcsStallMarginLow => b(m.ecs.stall_margin_low),
        Meas::EcsCabinTempOor => b(m.ecs.cabin_temp_oor),
        Meas::EcsMinModeAllowed => f64::from(m.ecs.min_mode_allowed),
        Meas::EcsStallMargin => m.ecs.stall_margin,
        Meas::EcsMassFlowKgS => m.ecs.outlet_mass_flow_kg_s,
        Meas::EcsOutletTempC => m.ecs.outlet_temp_c,
        Meas::EcsTargetTempC => m.ecs.target_temp_c,
        Meas::IpsActiveZones => f64::from(m.ips.active_zones),
        Meas::Icing => b(m.ips.icing),
        Meas::IcingLevel => f64::from(m.ips.icing_level),
        Meas::IpsTotalPowerKw => m.ips.power_kw,
        Meas::IceMm(k) => m.ips.ice_mm[k],
        Meas::SurfaceTempC(k) => m.ips.surface_temp_c[k],
        Meas::LwcGM3 => m.ips.lwc_g_m3,
        Meas::MvdUm => m.ips.mvd_um,
        Meas::PartingBelowAntiIcing => b(m.ips.parting_below_anti_icing),
        Meas::FcsTrackingDeg(k) => m.fcs.tracking_error_deg[k],
        Meas::FcsRegenKw => m.fcs.regen_kw,
        Meas::CabinTempC => m.cabin.cabin_temp_c,
        Meas::CockpitTempC => m.cabin.cockpit_temp_c,
        Meas::CabinTempRefC => m.cabin.temp_ref_c,
        Meas::CabinPressureMbar => m.cabin.pressure_mbar,
        Meas::CabinPressureSetpointMbar => m.cabin.pressure_setpoint_mbar,
        Meas::AltitudeM => m.flight.altitude_m,
        Meas::TasMps => m.flight.tas_mps,
        Meas::OatK => m.flight.oat_k,
        Meas::FlightPhase => f64::from(m.flight.phase as u8),
        Meas::GearDownCmd => b(m.flight.gear_down_cmd),
        Meas::EpgsLossKw => m.epgs_loss_kw,
        Meas::TotalPowerKw => m.total_power_kw,
        Meas::GenSpeedRpm => m.gen_speed_rpm,
        Meas::GenFrequencyHz => m.gen_frequency_hz,
        // The trace's sum, in the trace's order (`record::trace::row`).
        Meas::IpsChannelsPowerKw => c[ch::IPS_PARTING..=ch::IPS_ZONE3]
            .iter()
            .map(|x| x.power_kw)
            .sum(),
    }
}

/// Why a value cannot be set.
#[derive(Debug, Clone, PartialEq)]
pub enum SetValueError {
    /// The value is outside what the variable can hold.
    OutOfRange(&'static str),
    /// The variable is computed, not set.
    NotSettable,
}

fn code_u8(x: f64, what: &'static str) -> Result<u8, SetValueError> {
    if (0.0..=255.0).contains(&x) && x.fract() == 0.0 {
        Ok(x as u8)
    } else {
        Err(SetValueError::OutOfRange(what))
    }
}

/// Sets a measurement field from its value (the EMS's inputs).
pub fn set_meas(m: &mut Measurements, f: Meas, x: f64) -> Result<(), SetValueError> {
    let c = &mut m.channels;
    let on = x != 0.0;
    match f {
        Meas::TimeS => m.t_s = x,
        Meas::GenCurrentA => m.gen_current_a = x,
        Meas::GenVoltageV => m.gen_voltage_v = x,
        Meas::GenAvailable => m.gen_available = on,
        Meas::GenCurrentLimit => m.gen_current_limit = on,
        Meas::GenTripped => m.gen_tripped = on,
        Meas::GenDerated => m.gen_derated = on,
        Meas::ChPowerKw(k) => c[k].power_kw = x,
        Meas::ChCurrentA(k) => c[k].current_a = x,
        Meas::ChVoltageV(k) => c[k].voltage_v = x,
        Meas::ChState(k) => {
            c[k].state = SspcState::from_raw(code_u8(x, "an SSPC state 0..5")?)
                .ok_or(SetValueError::OutOfRange("an SSPC state 0..5"))?
        }
        Meas::ChSupply(k) => c[k].supply_fraction = x,
        Meas::EcsMode => m.ecs.actual_mode = code_u8(x, "an ECS mode 0..255")?,
        Meas::EcsPowerKw => m.ecs.power_kw = x,
        Meas::EcsStallMarginLow => m.ecs.stall_margin_low = on,
        Meas::EcsCabinTempOor => m.ecs.cabin_temp_oor = on,
        Meas::EcsMinModeAllowed => m.ecs.min_mode_allowed = code_u8(x, "an ECS mode 0..255")?,
        Meas::EcsStallMargin => m.ecs.stall_margin = x,
        Meas::EcsMassFlowKgS => m.ecs.outlet_mass_flow_kg_s = x,
        Meas::EcsOutletTempC => m.ecs.outlet_temp_c = x,
        Meas::EcsTargetTempC => m.ecs.target_temp_c = x,
        Meas::IpsActiveZones => m.ips.active_zones = code_u8(x, "a zone bit set 0..255")?,
        Meas::Icing => m.ips.icing = on,
        Meas::IcingLevel => m.ips.icing_level = code_u8(x, "an icing level 0..255")?,
        Meas::IpsTotalPowerKw => m.ips.power_kw = x,
        Meas::IceMm(k) => m.ips.ice_mm[k] = x,
        Meas::SurfaceTempC(k) => m.ips.surface_temp_c[k] = x,
        Meas::LwcGM3 => m.ips.lwc_g_m3 = x,
        Meas::MvdUm => m.ips.mvd_um = x,
        Meas::PartingBelowAntiIcing => m.ips.parting_below_anti_icing = on,
        Meas::FcsTrackingDeg(k) => m.fcs.tracking_error_deg[k] = x,
        Meas::FcsRegenKw => m.fcs.regen_kw = x,
        Meas::CabinTempC => m.cabin.cabin_temp_c = x,
        Meas::CockpitTempC => m.cabin.cockpit_temp_c = x,
        Meas::CabinTempRefC => m.cabin.temp_ref_c = x,
        Meas::CabinPressureMbar => m.cabin.pressure_mbar = x,
        Meas::CabinPressureSetpointMbar => m.cabin.pressure_setpoint_mbar = x,
        Meas::AltitudeM => m.flight.altitude_m = x,
        Meas::TasMps => m.flight.tas_mps = x,
        Meas::OatK => m.flight.oat_k = x,
        Meas::FlightPhase => {
            m.flight.phase = FlightPhase::from_code(code_u8(x, "a flight phase 0..4")?)
        }
        Meas::GearDownCmd => m.flight.gear_down_cmd = on,
        Meas::EpgsLossKw => m.epgs_loss_kw = x,
        Meas::TotalPowerKw => m.total_power_kw = x,
        Meas::GenSpeedRpm => m.gen_speed_rpm = x,
        Meas::GenFrequencyHz => m.gen_frequency_hz = x,
        Meas::IpsChannelsPowerKw => return Err(SetValueError::NotSettable),
    }
    Ok(())
}

/// The value of a command field.
pub fn get_cmd(c: &Commands, f: Field) -> Option<f64> {
    match f {
        Field::SupplyCmd(k) => Some(c.supply_fraction[k]),
        Field::EcsModeCmd => Some(f64::from(c.ecs_mode)),
        _ => None,
    }
}

/// Sets a command field (the plant's inputs).
pub fn set_cmd(c: &mut Commands, f: Field, x: f64) -> Result<(), SetValueError> {
    match f {
        Field::SupplyCmd(k) => {
            if !(0.0..=1.0).contains(&x) {
                return Err(SetValueError::OutOfRange("a supply fraction in 0..1"));
            }
            c.supply_fraction[k] = x;
        }
        Field::EcsModeCmd => c.ecs_mode = code_u8(x, "an ECS mode 0..4 (larger read as MIN)")?,
        _ => return Err(SetValueError::NotSettable),
    }
    Ok(())
}
