//! The trace of a run: one row of plant signals per trace period, the same columns
//! whether the row comes from `aea simulate` in-process or from the iceoryx2 telemetry
//! of `aea plant` (the values are `f32` in both, so the two traces can be compared bit
//! for bit). Units are in the column names.

use plant_emulator::ports::{Commands, Measurements};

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
];

/// Number of columns.
pub const N_COLUMNS: usize = 53;
const _: () = assert!(COLUMNS.len() == N_COLUMNS);

fn b(x: bool) -> f32 {
    if x { 1.0 } else { 0.0 }
}

/// The row of frame `m` with the commands `c` in force.
pub fn row(m: &Measurements, c: &Commands) -> [f32; N_COLUMNS] {
    let ch = &m.channels;
    let ips_kw: f64 = ch[3..7].iter().map(|x| x.power_kw).sum();
    let v = [
        m.t_s,
        m.total_power_kw,
        m.gen_voltage_v,
        m.gen_current_a,
        f64::from(b(m.gen_available)),
        m.epgs_loss_kw,
        ch[0].power_kw,
        ch[1].power_kw,
        ch[2].power_kw,
        ips_kw,
        ch[7].power_kw,
        ch[8].power_kw,
        ch[9].power_kw,
        ch[10].power_kw,
        ch[0].voltage_v,
        ch[1].voltage_v,
        ch[2].voltage_v,
        ch[3].voltage_v,
        ch[4].voltage_v,
        ch[5].voltage_v,
        ch[6].voltage_v,
        ch[7].voltage_v,
        ch[8].voltage_v,
        ch[9].voltage_v,
        ch[10].voltage_v,
        c.supply_fraction[0],
        c.supply_fraction[1],
        c.supply_fraction[2],
        c.supply_fraction[3],
        c.supply_fraction[4],
        c.supply_fraction[5],
        c.supply_fraction[6],
        f64::from(c.ecs_mode),
        f64::from(m.ecs.actual_mode),
        f64::from(m.ecs.min_mode_allowed),
        f64::from(b(m.ecs.stall_margin_low)),
        f64::from(b(m.ecs.cabin_temp_oor)),
        m.ecs.outlet_mass_flow_kg_s,
        m.ecs.outlet_temp_c,
        m.ecs.target_temp_c,
        m.cabin.cabin_temp_c,
        m.cabin.cockpit_temp_c,
        m.cabin.temp_ref_c,
        m.cabin.pressure_mbar,
        f64::from(m.ips.active_zones),
        f64::from(b(m.ips.icing)),
        m.flight.altitude_m,
        m.flight.tas_mps,
        m.flight.oat_k,
        ch[8].supply_fraction,
        ch[9].supply_fraction,
        ch[10].supply_fraction,
        ch[7].supply_fraction,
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

/// Writes a whole trace file: the header, then every row (each cut to the columns).
pub fn write_csv(path: &std::path::Path, rows: &[Vec<f32>]) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    write_header(&mut w)?;
    for r in rows {
        write_row(&mut w, &r[..N_COLUMNS.min(r.len())])?;
    }
    w.flush()
}
