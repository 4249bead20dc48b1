//! Cabin thermal and pressure model (CT) and the cabin temperature controller.
//!
//! Level 2 thermal network (4 nodes: cockpit air, forward cabin air, aft cabin
//! air, fuselage wall), linear in the temperatures:
//! ```text
//! C_i dT_i/dt = sum_j G_ij (T_j - T_i) + G_wo (T_oat - T_wall)[wall]
//!             + Q_int,i + f_i m cp (T_sup - T_i)      (ECS air, split 15/42.5/42.5 %)
//! ```
//! The conduction part `A` is discretised once exactly (zero-order hold, matrix
//! exponential with `nalgebra`) for the 100 ms slow step; the ECS advection and
//! the internal gains enter as inputs held over the step. Level 1: one air node
//! `C dT/dt = Q_ecs + Q_int - UA (T - T_oat)` with the same UA.
//!
//! Pressure (both levels): `dP/dt = R T / V (m_in - m_out)`,
//! `m_out = a CdA sqrt(2 rho dP) + leakage`, outflow-valve PI on `P - P_set`,
//! valve lag 1 s, `P_set = p_amb + 10 mbar` at low altitude.
//!
//! Controller: heat demand `Q = Kp e + Ki int e` (e = T_ref - T_cabin), target
//! `T_target = T_cabin + Q / (m cp)` with the measured ECS flow: a flow
//! reduction raises the target so the heat into the cabin is kept (paper, 3.2).

use crate::scenario::Level;
use nalgebra::{SMatrix, SVector};

/// Air specific heat, J/(kg K).
pub const CP: f64 = 1005.0;
/// Gas constant of air, J/(kg K).
pub const R_AIR: f64 = 287.05;
/// Node capacities (cockpit, fwd, aft air incl. furnishings; wall), J/K.
pub const C_NODE: [f64; 4] = [60e3, 400e3, 400e3, 3.0e6];
/// Conductance air to wall (insulation + lining), cockpit, fwd, aft, W/K.
pub const G_AW: [f64; 3] = [40.0, 170.0, 170.0];
/// Wall to outside (external convection 80 W/m2K x 270 m2), W/K.
pub const G_WO: f64 = 21_600.0;
/// Cockpit-forward cabin exchange (door, bulkhead), W/K.
pub const G_CF: f64 = 100.0;
/// Forward-aft cabin air mixing, W/K.
pub const G_FA: f64 = 600.0;
/// Share of the ECS flow per air node.
pub const SPLIT: [f64; 3] = [0.15, 0.425, 0.425];
/// Pressurised volume, m^3.
pub const VOLUME_M3: f64 = 180.0;
/// Outflow valve full-open effective area Cd A, m^2.
pub const CDA_MAX_M2: f64 = 0.04;
/// Leakage coefficient, kg/s per sqrt(Pa) (0.05 kg/s at 10 mbar).
pub const K_LEAK: f64 = 1.58e-3;
/// Cabin differential pressure set point at low altitude, Pa.
pub const DP_SET_PA: f64 = 1000.0;
/// Controller proportional gain, W/K.
pub const KP_T: f64 = 8000.0;
/// Controller integral gain, W/(K s).
pub const KI_T: f64 = 40.0;
/// Outflow-valve proportional gain, 1/Pa.
pub const KP_P: f64 = 1.0 / 2000.0;
/// Outflow-valve integral gain, 1/(Pa s).
pub const KI_P: f64 = 1.0 / 20000.0;
/// Slow step of the exact discretisation, s.
pub const H_SLOW_S: f64 = 0.1;

/// Inputs to the cabin from the rest of the plant and the mission.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CabinIn {
    /// Outside air temperature, K.
    pub oat_k: f64,
    /// Ambient static pressure, Pa.
    pub p_amb_pa: f64,
    /// ECS supply flow, kg/s.
    pub m_in_kg_s: f64,
    /// ECS supply temperature, K.
    pub t_sup_k: f64,
    /// Internal heat per air node (cockpit, fwd, aft), W.
    pub q_int_w: [f64; 3],
    /// Solar irradiance, W/m2.
    pub solar_w_m2: f64,
    /// Temperature reference, K.
    pub t_ref_k: f64,
}

/// Cabin outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CabinOut {
    /// Passenger cabin mean air temperature, K.
    pub cabin_k: f64,
    /// Cockpit air temperature, K.
    pub cockpit_k: f64,
    /// Cabin pressure, Pa.
    pub p_pa: f64,
    /// Heat demand of the controller, W.
    pub q_req_w: f64,
}

/// The CT model and its controller.
#[derive(Debug, Clone)]
pub struct Cabin {
    /// Level.
    pub level: Level,
    phi: SMatrix<f64, 4, 4>,
    gam: SMatrix<f64, 4, 4>,
    a: SMatrix<f64, 4, 4>,
}

const SOLAR_AREA_M2: f64 = 18.0; // absorptivity 0.3 x 60 m2 projected

/// UA of the whole cabin to outside (series insulation + external film), W/K.
pub fn ua_total() -> f64 {
    let g_aw: f64 = G_AW.iter().sum();
    1.0 / (1.0 / g_aw + 1.0 / G_WO)
}

fn c_level1() -> f64 {
    C_NODE[0] + C_NODE[1] + C_NODE[2]
}

impl Cabin {
    /// Builds the model and discretises the Level 2 network.
    pub fn new(level: Level) -> Self {
        let mut g = SMatrix::<f64, 4, 4>::zeros();
        let mut link = |i: usize, j: usize, v: f64| {
            g[(i, j)] += v;
            g[(j, i)] += v;
        };
        link(0, 3, G_AW[0]);
        link(1, 3, G_AW[1]);
        link(2, 3, G_AW[2]);
        link(0, 1, G_CF);
        link(1, 2, G_FA);
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        for i in 0..4 {
            let mut diag = 0.0;
            for j in 0..4 {
                if i != j {
                    a[(i, j)] = g[(i, j)] / C_NODE[i];
                    diag += g[(i, j)];
                }
            }
            if i == 3 {
                diag += G_WO;
            }
            a[(i, i)] = -diag / C_NODE[i];
        }
        // Augmented exponential: exp([[A, B], [0, 0]] h) = [[Phi, Gamma], [0, I]], B = diag(1/C).
        let mut m = SMatrix::<f64, 8, 8>::zeros();
        for i in 0..4 {
            for j in 0..4 {
                m[(i, j)] = a[(i, j)] * H_SLOW_S;
            }
            m[(i, 4 + i)] = H_SLOW_S / C_NODE[i];
        }
        let e = m.exp();
        let phi = e.fixed_view::<4, 4>(0, 0).into_owned();
        let gam = e.fixed_view::<4, 4>(0, 4).into_owned();
        Cabin { level, phi, gam, a }
    }

    /// Continuous states.
    pub fn nx(level: Level) -> usize {
        match level {
            Level::Level1 => 5,
            Level::Level2 => 8,
        }
    }

    fn n_t(&self) -> usize {
        match self.level {
            Level::Level1 => 1,
            Level::Level2 => 4,
        }
    }

    /// Initial state: air at the reference, wall at its conduction steady state, pressure at
    /// the set point with the valve passing `m_nom`, controller integrator at the heat demand
    /// `q_nom_w` (the null command the ECS sees before the CT is enabled).
    pub fn init(&self, x: &mut [f64], inp: &CabinIn, m_nom: f64, q_nom_w: f64) {
        let nt = self.n_t();
        if nt == 4 {
            let g_aw: f64 = G_AW.iter().sum();
            let tw = (g_aw * inp.t_ref_k + G_WO * inp.oat_k) / (g_aw + G_WO);
            x[..3].fill(inp.t_ref_k);
            x[3] = tw;
        } else {
            x[0] = inp.t_ref_k;
        }
        let p = inp.p_amb_pa + DP_SET_PA;
        x[nt] = p;
        let rho = p / (R_AIR * inp.t_ref_k);
        let m_valve = (m_nom - K_LEAK * flow_fn(DP_SET_PA)).max(0.0);
        let a = (m_valve / (CDA_MAX_M2 * (2.0 * rho).sqrt() * flow_fn(DP_SET_PA))).clamp(0.0, 1.0);
        x[nt + 1] = a;
        x[nt + 2] = a;
        x[nt + 3] = q_nom_w;
    }

    /// Outputs.
    #[inline]
    pub fn output(&self, x: &[f64], t_ref_k: f64) -> CabinOut {
        let nt = self.n_t();
        let (cabin_k, cockpit_k) = if nt == 4 {
            (0.5 * (x[1] + x[2]), x[0])
        } else {
            (x[0], x[0])
        };
        let e = t_ref_k - cabin_k;
        CabinOut {
            cabin_k,
            cockpit_k,
            p_pa: x[nt],
            q_req_w: KP_T * e + x[nt + 3],
        }
    }

    /// ECS target temperature from the controller, K.
    #[inline]
    pub fn target_k(out: &CabinOut, m_meas_kg_s: f64) -> f64 {
        (out.cabin_k + out.q_req_w / (m_meas_kg_s.max(0.05) * CP)).clamp(278.15, 343.15)
    }

    /// Heat into each temperature node from inputs held over a step (advection at state `x`), W.
    #[inline]
    fn node_heat(&self, x: &[f64], inp: &CabinIn, q: &mut [f64; 4]) {
        let mcp = inp.m_in_kg_s * CP;
        if self.n_t() == 4 {
            for i in 0..3 {
                q[i] = inp.q_int_w[i] + SPLIT[i] * mcp * (inp.t_sup_k - x[i]);
            }
            q[3] = G_WO * inp.oat_k + SOLAR_AREA_M2 * inp.solar_w_m2;
        } else {
            let qi: f64 = inp.q_int_w.iter().sum();
            let g_aw: f64 = G_AW.iter().sum();
            // solar absorbed on the skin reaches the air through the insulation share of the series path
            q[0] = qi
                + mcp * (inp.t_sup_k - x[0])
                + ua_total() * inp.oat_k
                + SOLAR_AREA_M2 * inp.solar_w_m2 * g_aw / (g_aw + G_WO);
        }
    }

    /// Derivatives of the pressure, valve and controller states (after the `nt` temperatures).
    #[inline]
    fn deriv_pressure(&self, x: &[f64], inp: &CabinIn, dx: &mut [f64]) {
        let nt = self.n_t();
        let out = self.output(x, inp.t_ref_k);
        let p = x[nt];
        let a = x[nt + 1];
        let dp = p - inp.p_amb_pa;
        let rho = p / (R_AIR * out.cabin_k);
        let m_out = a.clamp(0.0, 1.0) * CDA_MAX_M2 * (2.0 * rho).sqrt() * flow_fn(dp)
            + K_LEAK * flow_fn(dp);
        dx[nt] = R_AIR * out.cabin_k / VOLUME_M3 * (inp.m_in_kg_s - m_out);
        let e = p - (inp.p_amb_pa + DP_SET_PA);
        let a_cmd_raw = x[nt + 2] + KP_P * e;
        let a_cmd = a_cmd_raw.clamp(0.0, 1.0);
        dx[nt + 1] = (a_cmd - a) / 1.0;
        let sat = a_cmd != a_cmd_raw;
        dx[nt + 2] = if sat && (e > 0.0) == (a_cmd_raw > 1.0) {
            0.0
        } else {
            KI_P * e
        };
        // temperature controller integrator (anti-windup at the target limits is not needed: the ECS clamps)
        dx[nt + 3] = KI_T * (inp.t_ref_k - out.cabin_k);
    }

    /// Continuous derivatives of all states (ode23, trim).
    #[inline]
    pub fn deriv(&self, x: &[f64], inp: &CabinIn, dx: &mut [f64]) {
        let nt = self.n_t();
        let mut q = [0.0; 4];
        self.node_heat(x, inp, &mut q);
        if nt == 4 {
            let t = SVector::<f64, 4>::from_column_slice(&x[..4]);
            let d = self.a * t;
            for i in 0..4 {
                dx[i] = d[i] + q[i] / C_NODE[i];
            }
        } else {
            dx[0] = (q[0] - ua_total() * x[0]) / c_level1();
        }
        self.deriv_pressure(x, inp, dx);
    }

    /// One fixed slow step of `H_SLOW_S`: exact ZOH for the Level 2 network, Heun for the rest.
    pub fn step_fixed(&self, x: &mut [f64], inp: &CabinIn) {
        let nt = self.n_t();
        let h = H_SLOW_S;
        if nt == 4 {
            let mut q = [0.0; 4];
            self.node_heat(x, inp, &mut q);
            let t = SVector::<f64, 4>::from_column_slice(&x[..4]);
            let qv = SVector::<f64, 4>::from_column_slice(&q);
            let tn = self.phi * t + self.gam * qv;
            let mut k1 = [0.0; 8];
            let mut k2 = [0.0; 8];
            self.deriv_pressure(x, inp, &mut k1);
            let mut xm = [0.0; 8];
            xm[..8].copy_from_slice(&x[..8]);
            for i in 4..8 {
                xm[i] += h * k1[i];
            }
            xm[..4].copy_from_slice(tn.as_slice());
            self.deriv_pressure(&xm, inp, &mut k2);
            for i in 4..8 {
                x[i] += 0.5 * h * (k1[i] + k2[i]);
            }
            x[..4].copy_from_slice(tn.as_slice());
        } else {
            let mut k1 = [0.0; 5];
            let mut k2 = [0.0; 5];
            self.deriv(x, inp, &mut k1);
            let mut xm = [0.0; 5];
            for i in 0..5 {
                xm[i] = x[i] + h * k1[i];
            }
            self.deriv(&xm, inp, &mut k2);
            for i in 0..5 {
                x[i] += 0.5 * h * (k1[i] + k2[i]);
            }
        }
    }
}

/// `sqrt(dp)` with a linear region below about 10 Pa (keeps the ODE smooth through 0).
#[inline]
pub fn flow_fn(dp: f64) -> f64 {
    dp / (dp.abs() + 10.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inp(m: f64, t_sup: f64, q: f64) -> CabinIn {
        CabinIn {
            oat_k: 253.0,
            p_amb_pa: 101_325.0,
            m_in_kg_s: m,
            t_sup_k: t_sup,
            q_int_w: [q * 0.1, q * 0.45, q * 0.45],
            solar_w_m2: 0.0,
            t_ref_k: 295.15,
        }
    }

    #[test]
    fn exact_discretisation_matches_continuous() {
        let c = Cabin::new(Level::Level2);
        let i = inp(0.63, 300.0, 14e3);
        let mut x = [0.0; 8];
        c.init(&mut x, &i, 0.63, 3e3);
        let mut y = x;
        for _ in 0..600 {
            c.step_fixed(&mut x, &i);
        }
        // fine Heun reference on the full continuous equations
        let h = 0.002;
        let mut k1 = [0.0; 8];
        let mut k2 = [0.0; 8];
        for _ in 0..(60.0 / h) as usize {
            c.deriv(&y, &i, &mut k1);
            let mut ym = y;
            for k in 0..8 {
                ym[k] += h * k1[k];
            }
            c.deriv(&ym, &i, &mut k2);
            for k in 0..8 {
                y[k] += 0.5 * h * (k1[k] + k2[k]);
            }
        }
        for k in 0..4 {
            assert!((x[k] - y[k]).abs() < 2e-3, "node {k}: {} vs {}", x[k], y[k]);
        }
        assert!((x[4] - y[4]).abs() < 0.5, "pressure {} vs {}", x[4], y[4]);
    }

    #[test]
    fn steady_state_heat_balance_level1() {
        // Hand: with supply m cp (T_sup - T) + Q_int = UA (T - T_oat) at T = 295.15 K.
        let c = Cabin::new(Level::Level1);
        let ua = ua_total();
        let q_int = 14e3;
        let m = 0.63;
        let t = 295.15;
        let t_sup = t + (ua * (t - 253.0) - q_int) / (m * CP);
        let i = inp(m, t_sup, q_int);
        let mut x = [0.0; 5];
        c.init(&mut x, &i, m, 0.0);
        let mut dx = [0.0; 5];
        c.deriv(&x, &i, &mut dx);
        assert!(dx[0].abs() < 1e-9, "{}", dx[0]);
        assert!(dx[1].abs() < 1.0, "pressure at its set point: {}", dx[1]);
        assert!((ua - 373.4).abs() < 0.5);
    }

    #[test]
    fn cabin_time_constant_level1() {
        // No ECS, no gains: T relaxes to OAT with tau = C / UA.
        let c = Cabin::new(Level::Level1);
        let tau = c_level1() / ua_total();
        let mut i = inp(0.0, 295.15, 0.0);
        i.t_ref_k = 295.15;
        let mut x = [0.0; 5];
        c.init(&mut x, &i, 0.0, 0.0);
        let steps = (tau / H_SLOW_S).round() as usize;
        for _ in 0..steps {
            c.step_fixed(&mut x, &i);
        }
        let frac = (x[0] - 253.0) / (295.15 - 253.0);
        assert!((frac - (-1.0f64).exp()).abs() < 2e-3, "{frac}");
    }

    #[test]
    fn pressure_holds_set_point_after_flow_ramp() {
        let c = Cabin::new(Level::Level2);
        let mut i = inp(0.63, 300.0, 14e3);
        let mut x = [0.0; 8];
        c.init(&mut x, &i, 0.63, 3e3);
        let p0 = x[4];
        let mut dev: f64 = 0.0;
        for n in 0..3000 {
            // 2 %/s ramp down to 0.53 of full flow, then hold
            let f = (1.0 - 0.02 * n as f64 * H_SLOW_S).max(0.53);
            i.m_in_kg_s = 0.63 * f;
            c.step_fixed(&mut x, &i);
            dev = dev.max((x[4] - p0).abs());
        }
        assert!(dev < 2000.0, "within 20 mbar: {dev} Pa");
        assert!(
            (x[4] - p0).abs() < 5.0,
            "back at the set point: {}",
            x[4] - p0
        );
    }
}
