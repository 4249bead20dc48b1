//! The trace of a run: one row of plant signals per trace period, the same columns
//! whether the row comes from `aea simulate` in-process or from the iceoryx2 telemetry
//! of `aea plant` (the values are `f32` in both, so the two traces can be compared bit
//! for bit). Units are in the column names. Columns are only ever added at the end.

use crate::ports::{Commands, Measurements, ch};

/// Column names of `trace.csv`, in order.
pub const COLUMNS: &[&str] = &[
    "t_s",
    "total_power_kw",
    "gen_voltage_v",
    "gen_current_a",
    "gen_available",
    "epgs_loss_kw",
    "equip_furn_power_kw",
    "int_lights_power_kw",
    "ife_power_kw",
    "ips_power_kw",
    "ecs_power_kw",
    "fcs_power_kw",
    "lgs_power_kw",
    "avionics_power_kw",
    "equip_furn_voltage_v",
    "int_lights_voltage_v",
    "ife_voltage_v",
    "ips_parting_voltage_v",
    "ips_zone1_voltage_v",
    "ips_zone2_voltage_v",
    "ips_zone3_voltage_v",
    "ecs_voltage_v",
    "fcs_voltage_v",
    "lgs_voltage_v",
    "avionics_voltage_v",
    "equip_furn_supply_cmd",
    "int_lights_supply_cmd",
    "ife_supply_cmd",
    "ips_parting_supply_cmd",
    "ips_zone1_supply_cmd",
    "ips_zone2_supply_cmd",
    "ips_zone3_supply_cmd",
    "ecs_mode_cmd",
    "ecs_mode",
    "ecs_min_mode_allowed",
    "ecs_stall_margin_low",
    "ecs_cabin_temp_oor",
    "ecs_mass_flow_kg_s",
    "ecs_outlet_temp_c",
    "ecs_target_temp_c",
    "cabin_temp_c",
    "cockpit_temp_c",
    "cabin_temp_ref_c",
    "cabin_pressure_mbar",
    "ips_active_zones",
    "icing",
    "altitude_m",
    "tas_mps",
    "oat_k",
    "fcs_supply",
    "lgs_supply",
    "avionics_supply",
    "ecs_supply",
    // added in schema 2 (issue `pipeline`): what the first wave's in-process trace had
    "cabin_pressure_setpoint_mbar",
    "icing_level",
    "gear_down_cmd",
    "gen_current_limit",
    "gen_tripped",
    "gen_derated",
    // added by issue 12 (IPS with ice, EPGS by engine speed, actuators)
    "ice_parting_mm",
    "ice_zone1_mm",
    "ice_zone2_mm",
    "ice_zone3_mm",
    "ips_parting_surface_temp_c",
    "ips_zone1_surface_temp_c",
    "ips_zone2_surface_temp_c",
    "ips_zone3_surface_temp_c",
    "lwc_g_m3",
    "gen_speed_rpm",
    "gen_frequency_hz",
    "fcs_regen_kw",
    // added by issue 13 (available power as an input of the EMS)
    "gens_online",
    "gen_available_kw",
    "gen_short_time_kw",
];

/// Number of columns.
pub const N_COLUMNS: usize = 74;
const _: () = assert!(COLUMNS.len() == N_COLUMNS);

/// One line on each column, in [`COLUMNS`] order: what `run.mf4` carries as the
/// channel comment.
pub const COMMENTS: [&str; N_COLUMNS] = [
    "simulation time at the end of the frame (the test starts at 150 s in the paper case)",
    "total power: all loads plus the EPGS internal loss (generator shaft power)",
    "bus (DC link) voltage at the generator",
    "generator output current",
    "1: generator on line and regulating",
    "EPGS internal loss",
    "equipment and furnishing channel power",
    "internal lights channel power",
    "in-flight entertainment channel power",
    "ice protection power, the four IPS channels together",
    "ECS channel power",
    "flight control system channel power",
    "landing gear system channel power",
    "avionics and external lights channel power",
    "equipment and furnishing supply voltage",
    "internal lights supply voltage",
    "in-flight entertainment supply voltage",
    "IPS parting strips supply voltage",
    "IPS de-icing zone 1 supply voltage",
    "IPS de-icing zone 2 supply voltage",
    "IPS de-icing zone 3 supply voltage",
    "ECS supply voltage",
    "FCS supply voltage",
    "LGS supply voltage",
    "avionics supply voltage",
    "commanded supply fraction of equipment and furnishing (1 full, 0 off)",
    "commanded supply fraction of the internal lights",
    "commanded supply fraction of in-flight entertainment",
    "commanded supply fraction of the IPS parting strips",
    "commanded supply fraction of IPS zone 1",
    "commanded supply fraction of IPS zone 2",
    "commanded supply fraction of IPS zone 3",
    "ECS mode commanded by the EMS (aea.dbc value table)",
    "ECS mode in force",
    "lowest ECS mode the ECS allows now",
    "1: ECS compressor stall margin low (cannot go lower)",
    "1: cabin temperature out of range (ECS cannot go lower)",
    "ECS outlet mass flow",
    "ECS outlet temperature",
    "ECS outlet temperature target",
    "cabin temperature",
    "cockpit temperature",
    "cabin temperature reference",
    "cabin pressure",
    "IPS de-icing zones heating now",
    "1: icing conditions",
    "pressure altitude",
    "true airspeed",
    "outside air temperature",
    "FCS actual supply fraction (critical: never reduced)",
    "LGS actual supply fraction (critical)",
    "avionics actual supply fraction (critical)",
    "ECS actual supply fraction (critical)",
    "cabin pressure controller set point",
    "icing severity level of the mission",
    "1: landing gear commanded down",
    "1: the GCU's current limit is acting (the bus droops)",
    "1: generator off line (dropped by its engine or its GCU)",
    "1: generator runs derated",
    "ice thickness on the parting strips",
    "ice thickness on de-icing zone 1",
    "ice thickness on de-icing zone 2",
    "ice thickness on de-icing zone 3",
    "parting strips surface temperature",
    "zone 1 surface temperature",
    "zone 2 surface temperature",
    "zone 3 surface temperature",
    "liquid water content of the air",
    "generator shaft speed",
    "generator electrical frequency",
    "power regenerated by aiding actuator loads (dumped in the brake resistors)",
    "generators on line, as the GCUs report them (0: bus off line)",
    "continuous power the generators on line can give: rating times derating (EPGS_Capability)",
    "short-time capability of the generators on line: power at the GCUs' current limit",
];

/// Units by the name's suffix, longest first: the one table that turns a column name's
/// unit suffix into the unit written in `run.mf4`.
pub const UNIT_SUFFIXES: &[(&str, &str)] = &[
    ("_kg_s", "kg/s"),
    ("_g_m3", "g/m^3"),
    ("_mbar", "mbar"),
    ("_rpm", "rpm"),
    ("_mps", "m/s"),
    ("_kw", "kW"),
    ("_hz", "Hz"),
    ("_mm", "mm"),
    ("_v", "V"),
    ("_a", "A"),
    ("_c", "degC"),
    ("_k", "K"),
    ("_m", "m"),
    ("_s", "s"),
];

/// The unit of a column from its name's suffix ([`UNIT_SUFFIXES`]); `""` for a flag,
/// a mode, a count or a fraction.
pub fn unit(name: &str) -> &'static str {
    UNIT_SUFFIXES
        .iter()
        .find(|(suffix, _)| name.ends_with(suffix))
        .map_or("", |(_, u)| u)
}

/// One trace row.
pub type Row = [f32; N_COLUMNS];

fn b(x: bool) -> f64 {
    if x { 1.0 } else { 0.0 }
}

/// The row of frame `m` with the commands `c` in force.
pub fn row(m: &Measurements, c: &Commands) -> Row {
    let chs = &m.channels;
    let ips_kw: f64 = chs[ch::IPS_PARTING..=ch::IPS_ZONE3]
        .iter()
        .map(|x| x.power_kw)
        .sum();
    let v = [
        m.t_s,
        m.total_power_kw,
        m.gen_voltage_v,
        m.gen_current_a,
        b(m.gen_available),
        m.epgs_loss_kw,
        chs[ch::EQUIP_FURN].power_kw,
        chs[ch::INT_LIGHTS].power_kw,
        chs[ch::IFE].power_kw,
        ips_kw,
        chs[ch::ECS].power_kw,
        chs[ch::FCS].power_kw,
        chs[ch::LGS].power_kw,
        chs[ch::AVIONICS].power_kw,
        chs[ch::EQUIP_FURN].voltage_v,
        chs[ch::INT_LIGHTS].voltage_v,
        chs[ch::IFE].voltage_v,
        chs[ch::IPS_PARTING].voltage_v,
        chs[ch::IPS_ZONE1].voltage_v,
        chs[ch::IPS_ZONE2].voltage_v,
        chs[ch::IPS_ZONE3].voltage_v,
        chs[ch::ECS].voltage_v,
        chs[ch::FCS].voltage_v,
        chs[ch::LGS].voltage_v,
        chs[ch::AVIONICS].voltage_v,
        c.supply_fraction[ch::EQUIP_FURN],
        c.supply_fraction[ch::INT_LIGHTS],
        c.supply_fraction[ch::IFE],
        c.supply_fraction[ch::IPS_PARTING],
        c.supply_fraction[ch::IPS_ZONE1],
        c.supply_fraction[ch::IPS_ZONE2],
        c.supply_fraction[ch::IPS_ZONE3],
        f64::from(c.ecs_mode),
        f64::from(m.ecs.actual_mode),
        f64::from(m.ecs.min_mode_allowed),
        b(m.ecs.stall_margin_low),
        b(m.ecs.cabin_temp_oor),
        m.ecs.outlet_mass_flow_kg_s,
        m.ecs.outlet_temp_c,
        m.ecs.target_temp_c,
        m.cabin.cabin_temp_c,
        m.cabin.cockpit_temp_c,
        m.cabin.temp_ref_c,
        m.cabin.pressure_mbar,
        f64::from(m.ips.active_zones),
        b(m.ips.icing),
        m.flight.altitude_m,
        m.flight.tas_mps,
        m.flight.oat_k,
        chs[ch::FCS].supply_fraction,
        chs[ch::LGS].supply_fraction,
        chs[ch::AVIONICS].supply_fraction,
        chs[ch::ECS].supply_fraction,
        m.cabin.pressure_setpoint_mbar,
        f64::from(m.ips.icing_level),
        b(m.flight.gear_down_cmd),
        b(m.gen_current_limit),
        b(m.gen_tripped),
        b(m.gen_derated),
        m.ips.ice_mm[0],
        m.ips.ice_mm[1],
        m.ips.ice_mm[2],
        m.ips.ice_mm[3],
        m.ips.surface_temp_c[0],
        m.ips.surface_temp_c[1],
        m.ips.surface_temp_c[2],
        m.ips.surface_temp_c[3],
        m.ips.lwc_g_m3,
        m.gen_speed_rpm,
        m.gen_frequency_hz,
        m.fcs.regen_kw,
        f64::from(m.gens_online),
        m.gen_available_kw,
        m.gen_short_time_kw,
    ];
    v.map(|x| x as f32)
}

/// Column index by name.
pub fn column(name: &str) -> Option<usize> {
    COLUMNS.iter().position(|c| *c == name)
}

/// Writes the CSV header line.
pub fn write_header(w: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(w, "{}", COLUMNS.join(","))
}

/// Writes one row; `f32` values in their shortest round-trip form.
pub fn write_row(w: &mut impl std::io::Write, row: &[f32]) -> std::io::Result<()> {
    let mut first = true;
    for x in row {
        if !first {
            w.write_all(b",")?;
        }
        first = false;
        write!(w, "{x}")?;
    }
    w.write_all(b"\n")
}

/// Writes a whole trace: the header, then every row (each cut to the columns).
pub fn write_csv_to<R: AsRef<[f32]>>(
    w: &mut impl std::io::Write,
    rows: &[R],
) -> std::io::Result<()> {
    write_header(w)?;
    for r in rows {
        let r = r.as_ref();
        write_row(w, &r[..N_COLUMNS.min(r.len())])?;
    }
    Ok(())
}

/// Writes a whole trace file (write then rename, so a reader never sees half a file).
pub fn write_csv<R: AsRef<[f32]>>(path: &std::path::Path, rows: &[R]) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("csv.part");
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        write_csv_to(&mut w, rows)?;
        w.flush()?;
    }
    std::fs::rename(&tmp, path)
}

/// Largest |a - b| of one column over the rows of two traces at the same times
/// (rows at or after `from_s`); `None` if the traces share no row.
pub fn max_deviation<A: AsRef<[f32]>, B: AsRef<[f32]>>(
    a: &[A],
    b: &[B],
    col: usize,
    from_s: f64,
) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (ra, rb) in a.iter().zip(b) {
        let (ra, rb) = (ra.as_ref(), rb.as_ref());
        let t = f64::from(ra[0]);
        if t < from_s || (ra[0] - rb[0]).abs() > 1e-3 {
            continue;
        }
        let d = (f64::from(ra[col]) - f64::from(rb[col])).abs();
        best = Some(best.map_or(d, |x: f64| x.max(d)));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_has_a_comment_and_its_unit_by_suffix() {
        assert!(COMMENTS.iter().all(|c| !c.is_empty()));
        assert_eq!(unit("t_s"), "s");
        assert_eq!(unit("ecs_mass_flow_kg_s"), "kg/s");
        assert_eq!(unit("lwc_g_m3"), "g/m^3");
        assert_eq!(unit("cabin_pressure_mbar"), "mbar");
        assert_eq!(unit("cabin_temp_c"), "degC");
        assert_eq!(unit("oat_k"), "K");
        assert_eq!(unit("ecs_mode_cmd"), "");
        assert_eq!(unit("gen_tripped"), "");
        // No suffix-looking name falls through: names that end in `_<letters>` either
        // carry a unit or are one of the unitless kinds.
        for c in COLUMNS {
            let unitless = [
                "_cmd",
                "_supply",
                "_mode",
                "_allowed",
                "_low",
                "_oor",
                "_zones",
                "icing",
                "_level",
                "_available",
                "_limit",
                "_tripped",
                "_derated",
                "_online",
                "ecs_mode",
            ];
            assert!(
                !unit(c).is_empty() || unitless.iter().any(|u| c.ends_with(u)),
                "{c}"
            );
        }
    }
}
