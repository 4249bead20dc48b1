//! Measurement: the sensors' view of the plant ([`Measurements`]) and the per-system
//! power breakdown.

use super::Plant;
use crate::models::cabin;
use crate::models::ecs;
use crate::models::epgs::Epgs;
use crate::ports::{N_CHANNELS, ch};

impl Plant {
    pub(super) fn refresh(&mut self) {
        self.sig = self.eval(&self.x, &self.en);
        self.update_measurements();
    }

    pub(super) fn update_measurements(&mut self) {
        self.meas_version += 1;
        let s = &self.sig;
        let v = s.bus.v;
        let m = &mut self.meas;
        m.gen_voltage_v = v;
        m.gen_current_a = s.bus.i;
        m.gen_available = self.epgs.online && self.en.epgs && (250.0..=280.0).contains(&v);
        m.gen_current_limit = s.bus.limiting;
        m.gen_tripped = self.online_healthy && !self.epgs.online;
        m.gen_derated = self.dist.gen_rating_fraction < 1.0;
        let on_line = self.epgs.online && self.en.epgs;
        m.gens_online = if on_line {
            self.ev_state.generators_online() as u32
        } else {
            0
        };
        m.gen_available_kw = if on_line {
            self.rating_online_kw * self.dist.gen_rating_fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        m.gen_short_time_kw = m.gen_available_kw * self.current_limit_pu;
        let mut total = 0.0;
        for k in 0..N_CHANNELS {
            let sp = &self.sspc[k];
            let u = sp.frac;
            let pw = Epgs::channel_power_w(u, s.g_unit[k], s.p_const[k], v, self.v_ref);
            total += pw;
            let c = &mut m.channels[k];
            c.power_kw = pw * 1e-3;
            c.current_a = pw / v.max(1.0);
            c.voltage_v = u * v;
            c.state = if self.dist.sspc_open[k] {
                crate::ports::SspcState::FailOpen
            } else {
                sp.state()
            };
            c.supply_fraction = u;
        }
        self.last_load_w = total;
        m.epgs_loss_kw = s.bus.loss_w * 1e-3;
        m.total_power_kw = (total + s.bus.loss_w) * 1e-3;
        let e = &mut m.ecs;
        e.actual_mode = self.ecs.mode;
        e.power_kw = m.channels[ch::ECS].power_kw;
        e.stall_margin = ecs::stall_margin(s.ecs.x);
        e.stall_margin_low = self.en.ecs && e.stall_margin < ecs::MARGIN_FLAG;
        e.outlet_mass_flow_kg_s = s.ecs.flow_kg_s;
        e.outlet_temp_c = s.ecs.t_out_k - 273.15;
        e.target_temp_c = s.t_target_k - 273.15;
        m.ips.active_zones = self.ips.active_zones();
        m.ips.icing = self.ips.icing > 0;
        m.ips.icing_level = self.mp.icing;
        m.ips.power_kw = (ch::IPS_PARTING..=ch::IPS_ZONE3)
            .map(|k| m.channels[k].power_kw)
            .sum();
        let ice = &self.ips;
        m.ips.ice_mm = ice.ice_mm;
        m.ips.surface_temp_c = ice.last.surface_k.map(|t| t - 273.15);
        m.ips.lwc_g_m3 = self.env.ice.lwc_g_m3;
        m.ips.mvd_um = self.env.ice.mvd_um;
        m.ips.parting_below_anti_icing = ice.parting_below_anti_icing();
        m.gen_speed_rpm = s.bus.speed_rpm;
        m.gen_frequency_hz = s.bus.frequency_hz;
        m.cabin.cabin_temp_c = s.cab.cabin_k - 273.15;
        m.cabin.cockpit_temp_c = s.cab.cockpit_k - 273.15;
        m.cabin.temp_ref_c = self.env.t_ref_k - 273.15;
        m.cabin.pressure_mbar = s.cab.p_pa * 1e-2;
        m.cabin.pressure_setpoint_mbar = (self.env.p_amb_pa + cabin::DP_SET_PA) * 1e-2;
        m.flight.altitude_m = self.mp.altitude_m;
        m.flight.tas_mps = self.mp.tas_mps;
        m.flight.oat_k = self.mp.oat_k;
        m.flight.phase = crate::ports::FlightPhase::from_code(self.mp.phase);
        m.flight.gear_down_cmd = self.mp.gear_down;
        self.measure_fcs();
    }

    /// FCS tracking errors per surface group and the power dumped in the brake resistors.
    fn measure_fcs(&mut self) {
        let lay = self.lay;
        let mut err = [0.0f64; 5];
        for (k, a) in self.fcs.iter().enumerate() {
            let o = lay.fcs + k * lay.nf;
            let cmd = self.env.fcs_cmd[k].clamp(a.range.0, a.range.1);
            let group = match k {
                0 | 1 => 0,
                2 | 3 => 1,
                4 => 2,
                5..=8 => 3,
                _ => 4,
            };
            err[group] = err[group].max((cmd - self.x[o]).abs() / super::DEG);
        }
        self.meas.fcs.tracking_error_deg = err;
        self.meas.fcs.regen_kw = self.sig.fcs_regen_w * 1e-3;
    }

    /// Per-system power breakdown now, kW.
    pub fn breakdown(&self) -> Breakdown {
        let c = &self.meas.channels;
        Breakdown {
            equip_kw: c[ch::EQUIP_FURN].power_kw,
            lights_kw: c[ch::INT_LIGHTS].power_kw,
            ife_kw: c[ch::IFE].power_kw,
            ips_kw: self.meas.ips.power_kw,
            ecs_kw: c[ch::ECS].power_kw,
            epgs_loss_kw: self.meas.epgs_loss_kw,
            fcs_kw: c[ch::FCS].power_kw,
            lgs_kw: c[ch::LGS].power_kw,
            avionics_kw: c[ch::AVIONICS].power_kw,
        }
    }
}

/// Per-system power, kW.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Breakdown {
    /// Equipment / furnishing.
    pub equip_kw: f64,
    /// Internal lights.
    pub lights_kw: f64,
    /// Entertainment.
    pub ife_kw: f64,
    /// IPS (all four channels).
    pub ips_kw: f64,
    /// ECS.
    pub ecs_kw: f64,
    /// EPGS internal loss.
    pub epgs_loss_kw: f64,
    /// FCS.
    pub fcs_kw: f64,
    /// LGS.
    pub lgs_kw: f64,
    /// Avionics and external lights.
    pub avionics_kw: f64,
}
