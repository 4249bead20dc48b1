//! Reading and writing the fields behind the variables.

use super::{Field, Meas};
use plant_emulator::ports::{Commands, FlightPhase, Measurements, SspcState, ch};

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
        Meas::GensOnline => f64::from(m.gens_online),
        Meas::GenAvailableKw => m.gen_available_kw,
        Meas::GenShortTimeKw => m.gen_short_time_kw,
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
        Meas::GensOnline => m.gens_online = u32::from(code_u8(x, "a count of generators 0..255")?),
        Meas::GenAvailableKw => m.gen_available_kw = x,
        Meas::GenShortTimeKw => m.gen_short_time_kw = x,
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
