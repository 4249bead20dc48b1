//! Evaluation: the algebraic signals and the continuous derivatives of every model
//! from a state vector (pure functions of the plant and `x`).

use super::layout::Signals;
use super::{Enabled, Plant};
use crate::models::cabin::{Cabin, CabinIn};
use crate::models::ecs::{self, Ecs};
use crate::models::epgs::Epgs;
use crate::models::other;
use crate::ports::{N_CHANNELS, ch};
use crate::scenario::Level;

impl Plant {
    pub(super) fn cabin_inputs_nominal(&self) -> CabinIn {
        let mut g = [0.0; N_CHANNELS];
        g[ch::EQUIP_FURN] = other::P_RATED_W[0];
        g[ch::INT_LIGHTS] = other::P_RATED_W[1];
        g[ch::IFE] = other::P_RATED_W[2];
        g[ch::AVIONICS] = other::P_RATED_W[3];
        self.cabin_inputs(&g, ecs::M_FULL_KG_S, self.env.t_ref_k)
    }

    fn cabin_inputs(&self, ch_power_w: &[f64; N_CHANNELS], m_in: f64, t_sup_k: f64) -> CabinIn {
        let pax = f64::from(self.aircraft.passengers);
        let crew = f64::from(self.aircraft.crew);
        // Sensible heat: seated passenger 75 W, crew 90 W (ASHRAE); 2 flight crew in the cockpit.
        let flight_crew = crew.min(2.0);
        let cabin_crew = (crew - flight_crew).max(0.0);
        let util = ch_power_w[ch::EQUIP_FURN] + ch_power_w[ch::INT_LIGHTS] + ch_power_w[ch::IFE];
        let av = ch_power_w[ch::AVIONICS];
        let half = 0.5 * (pax * 75.0 + cabin_crew * 90.0 + util);
        CabinIn {
            oat_k: self.env.oat_k,
            p_amb_pa: self.env.p_amb_pa,
            m_in_kg_s: m_in,
            t_sup_k,
            // avionics: 25 % external lights (outside), 30 % cockpit, 45 % avionics bay to the fwd zone
            q_int_w: [flight_crew * 90.0 + 0.30 * av, half + 0.45 * av, half],
            solar_w_m2: self.env.solar,
            t_ref_k: self.env.t_ref_k,
        }
    }

    /// All algebraic outputs from the state `x` (pure).
    pub(super) fn eval(&self, x: &[f64], en: &Enabled) -> Signals {
        let lay = self.lay;
        let env = &self.env;
        let mut s = Signals::default();
        if en.fcs_lgs {
            let (mut p, mut regen) = (0.0, 0.0);
            for (k, a) in self.fcs.iter().enumerate() {
                let o = lay.fcs + k * lay.nf;
                let (pk, rk) = a.power_regen(
                    self.levels.fcs,
                    &x[o..o + lay.nf],
                    self.fcs_cmd(k),
                    env.q_pa,
                );
                p += pk;
                regen += rk;
            }
            s.p_const[ch::FCS] = p;
            s.fcs_regen_w = regen;
            let mut p = 0.0;
            for (k, a) in self.lgs.iter().enumerate() {
                let o = lay.lgs + k * lay.nl;
                p += if self.gear_locked[k] {
                    a.standby_w
                } else {
                    a.power(self.levels.lgs, &x[o..o + lay.nl], env.lgs_cmd, env.q_pa)
                };
            }
            s.p_const[ch::LGS] = p;
        }
        // IPS heater conductances at full supply (the SSPC fraction is applied on the bus side)
        let g_ips = self.ips.conductances(&x[lay.ips..], &[1.0; 4]);
        s.g_unit[ch::IPS_PARTING..=ch::IPS_ZONE3].copy_from_slice(&g_ips);
        // other loads
        if en.other {
            let u = self.other_u();
            let y = match self.levels.other {
                Level::Level1 => [1.0; 4],
                Level::Level2 => {
                    let e = other::energisation(Level::Level2, &x[lay.other..], &u);
                    // the lag acts on the energisation u^2: divide it back out of the bus-side fraction
                    let r = |k: usize| {
                        if u[k] > 0.0 {
                            e[k] / (u[k] * u[k])
                        } else {
                            0.0
                        }
                    };
                    [r(0), r(1), r(2), e[3]]
                }
            };
            let (g, p_av) = other::zip(&y, self.v_ref);
            s.g_unit[ch::EQUIP_FURN] = g[0];
            s.g_unit[ch::INT_LIGHTS] = g[1];
            s.g_unit[ch::IFE] = g[2];
            s.p_const[ch::AVIONICS] = p_av;
        }
        // cabin controller -> ECS
        let ne = Ecs::nx(self.levels.ecs);
        let xe = &x[lay.ecs..lay.ecs + ne];
        s.cab = self.cabin.output(&x[lay.cabin..], env.t_ref_k);
        let m_meas = self.ecs.output(xe, env.t_rec_k, env.t_ref_k).flow_kg_s;
        s.t_target_k = if en.cabin {
            Cabin::target_k(&s.cab, m_meas)
        } else {
            env.t_ref_k
        };
        s.ecs = self.ecs.output(xe, env.t_rec_k, s.t_target_k);
        s.p_const[ch::ECS] = s.ecs.power_w;
        if !self.slots.is_empty() {
            self.apply_externals(&mut s);
        }
        // x 1.0 for a healthy load: exact, the healthy trace is unchanged bit for bit.
        for k in 0..N_CHANNELS {
            let f = self.dist.load_scale[k].max(0.0);
            s.g_unit[k] *= f;
            s.p_const[k] *= f;
        }
        let (g, p) = self.bus_totals(&s);
        s.bus = self.epgs.output(&x[lay.epgs..], g, p);
        s
    }

    #[inline]
    pub(super) fn other_u(&self) -> [f64; 4] {
        [
            self.sspc[0].frac,
            self.sspc[1].frac,
            self.sspc[2].frac,
            self.sspc[ch::AVIONICS].frac,
        ]
    }

    #[inline]
    fn fcs_cmd(&self, k: usize) -> f64 {
        let a = &self.fcs[k];
        self.env.fcs_cmd[k].clamp(a.range.0, a.range.1)
    }

    /// ZIP totals at the SSPCs' actual fractions.
    #[inline]
    pub(super) fn bus_totals(&self, s: &Signals) -> (f64, f64) {
        let mut g = 0.0;
        let mut p = 0.0;
        for k in 0..N_CHANNELS {
            let u = self.sspc[k].frac;
            g += u * u * s.g_unit[k];
            if u > 0.0 {
                p += s.p_const[k];
            }
        }
        (g, p)
    }

    /// Continuous derivatives of every state.
    pub(super) fn derivs(&self, x: &[f64], s: &Signals, en: &Enabled, dx: &mut [f64]) {
        dx.fill(0.0);
        let lay = self.lay;
        if self.levels.epgs == Level::Level2 && en.epgs {
            let (g, p) = self.bus_totals(s);
            self.epgs.deriv(&x[lay.epgs..], g, p, &mut dx[lay.epgs..]);
        }
        if en.fcs_lgs {
            self.fcs_derivs(x, dx);
            self.lgs_derivs(x, dx);
        }
        if en.ips && self.levels.ips == Level::Level2 {
            let g = self.ips_g_actual(x);
            self.ips.deriv(
                &x[lay.ips..],
                &g,
                s.bus.v,
                &self.env.ice,
                &mut dx[lay.ips..],
            );
        }
        if (en.ecs || s.ecs.x > 0.0) && !self.ecs_replaced {
            let ne = Ecs::nx(self.levels.ecs);
            self.ecs.deriv(
                &x[lay.ecs..lay.ecs + ne],
                self.env.t_rec_k,
                s.t_target_k,
                &mut dx[lay.ecs..lay.ecs + ne],
            );
        }
        if en.cabin {
            let ci = self.cabin_in_from(s);
            self.cabin.deriv(&x[lay.cabin..], &ci, &mut dx[lay.cabin..]);
        }
        if en.other && self.levels.other == Level::Level2 {
            other::deriv(&x[lay.other..], &self.other_u(), &mut dx[lay.other..]);
        }
    }

    pub(super) fn ips_g_actual(&self, x: &[f64]) -> [f64; 4] {
        let u = [
            self.sspc[3].frac,
            self.sspc[4].frac,
            self.sspc[5].frac,
            self.sspc[6].frac,
        ];
        self.ips.conductances(&x[self.lay.ips..], &u)
    }

    pub(super) fn cabin_in_from(&self, s: &Signals) -> CabinIn {
        let v = s.bus.v;
        let mut pw = [0.0; N_CHANNELS];
        for k in [ch::EQUIP_FURN, ch::INT_LIGHTS, ch::IFE, ch::AVIONICS] {
            let u = self.sspc[k].frac;
            pw[k] = Epgs::channel_power_w(u, s.g_unit[k], s.p_const[k], v, self.v_ref);
        }
        self.cabin_inputs(&pw, s.ecs.flow_kg_s, s.ecs.t_out_k)
    }

    pub(super) fn fcs_derivs(&self, x: &[f64], dx: &mut [f64]) {
        let lay = self.lay;
        for (k, a) in self.fcs.iter().enumerate() {
            let o = lay.fcs + k * lay.nf;
            a.deriv(
                self.levels.fcs,
                &x[o..o + lay.nf],
                self.fcs_cmd(k),
                self.env.q_pa,
                &mut dx[o..o + lay.nf],
            );
        }
    }

    pub(super) fn lgs_derivs(&self, x: &[f64], dx: &mut [f64]) {
        let lay = self.lay;
        for (k, a) in self.lgs.iter().enumerate() {
            let o = lay.lgs + k * lay.nl;
            if self.gear_locked[k] {
                dx[o..o + lay.nl].fill(0.0);
            } else {
                a.deriv(
                    self.levels.lgs,
                    &x[o..o + lay.nl],
                    self.env.lgs_cmd,
                    self.env.q_pa,
                    &mut dx[o..o + lay.nl],
                );
            }
        }
    }
}
