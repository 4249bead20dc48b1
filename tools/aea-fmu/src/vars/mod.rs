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

mod access;
mod list;

pub use access::{SetValueError, get_cmd, get_meas, set_cmd, set_meas};
use list::{lower, meas_list};
use plant_emulator::ports::{N_SHEDDABLE, ch};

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
    /// Generators on line.
    GensOnline,
    /// Continuous power available.
    GenAvailableKw,
    /// Short-time capability.
    GenShortTimeKw,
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
pub const EMS_PARAMS: [ParamSpec; 8] = [
    (
        "ems_threshold_kw",
        Kind::Float64,
        "kW",
        "Limit with one generator at its full rating: the point of the limit rule, the limit while the generation is unknown (scenario ems.threshold_kw)",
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
    (
        "ems_limit_fixed",
        Kind::Boolean,
        "",
        "The limit is ems_threshold_kw whatever the generation (scenario ems.limit = \"fixed\"); false: it follows the available power",
    ),
    (
        "ems_generator_rating_kw",
        Kind::Float64,
        "kW",
        "Maximum continuous rating of one generator, aircraft configuration data of the limit rule (scenario epgs.rating_kw)",
    ),
];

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
