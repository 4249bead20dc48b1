//! The measurement variables: name, type, unit, description, field (one row each).

use super::{Kind, Meas};
use plant_emulator::ports::{FCS_GROUPS, N_CHANNELS, ch};

pub(super) fn lower(name: &str) -> String {
    name.to_ascii_lowercase()
}

pub(super) fn meas_list() -> Vec<(String, Kind, &'static str, String, Meas)> {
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
    p(
        "gens_online",
        I,
        "",
        "Generators on line, as the GCUs report them (0: bus off line)",
        Meas::GensOnline,
    );
    p(
        "gen_available_kw",
        F,
        "kW",
        "Continuous power of the generators on line: rating times derating",
        Meas::GenAvailableKw,
    );
    p(
        "gen_short_time_kw",
        F,
        "kW",
        "Short-time capability of the generators on line: power at the GCUs' current limit",
        Meas::GenShortTimeKw,
    );
    v
}
