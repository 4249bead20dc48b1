//! ECS: two electric cabin-air compressor packs (lumped), ram-air heat
//! exchanger with bypass, trim heater, operative modes and flags.
//!
//! Compressor at the pack's design pressure ratio `PR = 2.6` (delivery
//! pressure regulated): shaft power `P_c = x m_full cp T_in (PR^k - 1) / eta_c`
//! with `k = 0.2857`, flow fraction `x`, `T_in` the ram-recovery temperature;
//! electrical `P = P_c / eta_md + P_heater + P_aux`. On a cold day the
//! compression heats the air (outlet about 80 degC); the heat-exchanger bypass
//! sets the supply temperature to the cabin controller's target, the trim
//! heater adds heat only if the target exceeds the compressor outlet.
//!
//! Modes cap the flow: FULL 1.00, ECO1 0.85, ECO2 0.72, ECO3 0.62, MIN 0.53
//! of full flow; the flow demand moves at most 2 %/s (cabin-pressure comfort).
//! Stall margin `(x - x_surge) / x` with the surge line at `x_surge = 0.45`:
//! a mode is accepted only with 15 % margin, STALL_MARGIN_LOW is raised below 20 %.
//!
//! Level 1 states: `xd` (flow demand after the rate limiter), `x` (flow, lag 2 s), `T_out` (lag 15 s).
//! Level 2 states: `xd`, `w` (compressor speed, per unit; flow = speed at constant PR),
//! `xi` (speed-PI integrator, per-unit torque), `T_mix` (bypass valve, 3 s), `T_out` (duct, 8 s).

use crate::scenario::Level;

/// Full-mode fresh-air flow, kg/s (1.6 x the FAR 25.831 minimum 0.25 kg/min/person for 94 on board).
pub const M_FULL_KG_S: f64 = 0.63;
/// Pack design pressure ratio.
pub const PR: f64 = 2.6;
/// Isentropic temperature ratio minus one at the design point, `PR^0.2857 - 1` (checked in a test).
pub const PR_TERM: f64 = 0.313_886_606;
/// Compressor isentropic efficiency.
pub const ETA_C: f64 = 0.78;
/// Motor + drive efficiency.
pub const ETA_MD: f64 = 0.93;
/// Auxiliaries: recirculation fans 2 x 1.5 kW, ram fan and controllers, W.
pub const P_AUX_W: f64 = 4.8e3;
/// Trim heater rating, W.
pub const P_HEATER_MAX_W: f64 = 10e3;
/// Air specific heat, J/(kg K).
pub const CP: f64 = 1005.0;
/// Flow fraction per mode, FULL..MIN.
pub const MODE_FLOW: [f64; 5] = [1.0, 0.85, 0.72, 0.62, 0.53];
/// Surge-line flow fraction at the design pressure ratio.
pub const X_SURGE: f64 = 0.45;
/// Minimum accepted stall margin.
pub const MARGIN_MIN: f64 = 0.15;
/// STALL_MARGIN_LOW below this margin.
pub const MARGIN_FLAG: f64 = 0.20;
/// Flow-demand rate limit, 1/s.
pub const RATE_PER_S: f64 = 0.02;
/// Compressor mechanical time constant J w^2 / P at full speed, s.
pub const T_J_S: f64 = 4.0;

/// The ECS.
#[derive(Debug, Clone, Copy)]
pub struct Ecs {
    /// Level.
    pub level: Level,
    /// Mode accepted (actual).
    pub mode: u8,
    /// Enabled (sequence).
    pub enabled: bool,
}

/// ECS outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EcsOut {
    /// Electrical power, W.
    pub power_w: f64,
    /// Supply mass flow, kg/s.
    pub flow_kg_s: f64,
    /// Supply temperature, K.
    pub t_out_k: f64,
    /// Flow fraction.
    pub x: f64,
}

/// Compressor outlet temperature, K.
#[inline]
pub fn t_comp_out_k(t_in_k: f64) -> f64 {
    t_in_k * (1.0 + PR_TERM / ETA_C)
}

/// Stall margin at flow fraction `x`.
#[inline]
pub fn stall_margin(x: f64) -> f64 {
    if x <= 0.0 { 0.0 } else { (x - X_SURGE) / x }
}

impl Ecs {
    /// New, off, FULL.
    pub fn new(level: Level) -> Self {
        Ecs {
            level,
            mode: 0,
            enabled: false,
        }
    }

    /// Continuous states.
    pub fn nx(level: Level) -> usize {
        match level {
            Level::Level1 => 3,
            Level::Level2 => 5,
        }
    }

    /// Off: no flow, outlet at the inlet temperature.
    pub fn init(&self, x: &mut [f64], t_in_k: f64) {
        x.fill(0.0);
        let n = Self::nx(self.level);
        x[n - 1] = t_in_k;
        if self.level == Level::Level2 {
            x[3] = t_in_k;
        }
    }

    /// Running steady at flow fraction `xf`, outlet at `t_out_k`.
    pub fn steady_state(&self, x: &mut [f64], xf: f64, t_in_k: f64, t_out_k: f64) {
        x[0] = xf;
        match self.level {
            Level::Level1 => {
                x[1] = xf;
                x[2] = t_out_k;
            }
            Level::Level2 => {
                x[1] = xf;
                x[2] = self.load_torque_pu(xf, t_in_k);
                x[3] = t_out_k;
                x[4] = t_out_k;
            }
        }
    }

    /// Shaft power at full flow and inlet temperature, W.
    #[inline]
    pub fn p_shaft_full_w(t_in_k: f64) -> f64 {
        M_FULL_KG_S * CP * t_in_k * PR_TERM / ETA_C
    }

    #[inline]
    fn load_torque_pu(&self, w: f64, _t_in_k: f64) -> f64 {
        // constant pressure ratio: shaft power proportional to flow = speed, so torque is constant
        if w > 0.0 { 1.0 } else { 0.0 }
    }

    /// Flow demand of the accepted mode (0 when not enabled).
    #[inline]
    pub fn flow_target(&self) -> f64 {
        if self.enabled {
            MODE_FLOW[usize::from(self.mode.min(4))]
        } else {
            0.0
        }
    }

    /// Accepts the commanded mode within `min_mode_allowed`.
    pub fn accept(&mut self, cmd: u8, min_mode_allowed: u8) {
        self.mode = cmd.min(4).min(min_mode_allowed);
    }

    /// The lowest-power mode acceptable now: stall margin at least 15 %, heat capacity
    /// (at the compressor outlet temperature plus the trim heater) above the cabin's heat demand,
    /// and no lower than one step richer than the actual mode while the cabin is out of range.
    pub fn min_mode_allowed(
        &self,
        cabin_t_k: f64,
        q_req_w: f64,
        t_in_k: f64,
        cabin_oor_cold: bool,
    ) -> u8 {
        let t_hot = t_comp_out_k(t_in_k);
        let mut m = 0u8;
        for (k, xf) in MODE_FLOW.iter().enumerate() {
            let mdot = xf * M_FULL_KG_S;
            let q_max = mdot * CP * (t_hot - cabin_t_k) + P_HEATER_MAX_W;
            if stall_margin(*xf) >= MARGIN_MIN - 1e-12 && q_max >= 1.1 * q_req_w {
                m = k as u8;
            }
        }
        if cabin_oor_cold {
            m.min(self.mode.saturating_sub(1))
        } else {
            m
        }
    }

    /// Derivatives; `t_target_k` from the cabin controller.
    #[inline]
    pub fn deriv(&self, x: &[f64], t_in_k: f64, t_target_k: f64, dx: &mut [f64]) {
        let xt = self.flow_target();
        dx[0] = (1.0 * (xt - x[0])).clamp(-RATE_PER_S, RATE_PER_S);
        let t_set = self.t_supply_set(x, t_in_k, t_target_k);
        match self.level {
            Level::Level1 => {
                dx[1] = (x[0] - x[1]) / 2.0;
                dx[2] = (t_set - x[2]) / 15.0;
            }
            Level::Level2 => {
                let (tm, tl) = self.torques(x);
                dx[1] = (tm - tl) / T_J_S;
                let e = x[0] - x[1];
                let sat = tm <= 0.0 || tm >= 1.5;
                dx[2] = if sat && (e > 0.0) == (tm > 0.0) {
                    0.0
                } else {
                    2.0 * e
                };
                dx[3] = (t_set - x[3]) / 3.0;
                dx[4] = (x[3] - x[4]) / 8.0;
            }
        }
    }

    #[inline]
    fn torques(&self, x: &[f64]) -> (f64, f64) {
        // speed PI, per-unit torque; about 1 rad/s loop with T_J = 4 s
        let tm = (4.0 * (x[0] - x[1]) + x[2]).clamp(0.0, 1.5);
        (tm, self.load_torque_pu(x[1], 0.0))
    }

    #[inline]
    fn flow_frac(&self, x: &[f64]) -> f64 {
        x[1].max(0.0)
    }

    #[inline]
    fn t_supply_set(&self, x: &[f64], t_in_k: f64, t_target_k: f64) -> f64 {
        let lo = t_in_k + 5.0; // full ram-air cooling
        let hi = t_comp_out_k(t_in_k) + self.heater_dt_max(x);
        if self.flow_frac(x) <= 0.0 {
            t_in_k
        } else {
            t_target_k.clamp(lo, hi)
        }
    }

    #[inline]
    fn heater_dt_max(&self, x: &[f64]) -> f64 {
        let m = self.flow_frac(x) * M_FULL_KG_S;
        if m > 1e-3 {
            P_HEATER_MAX_W / (m * CP)
        } else {
            0.0
        }
    }

    /// Outputs.
    #[inline]
    pub fn output(&self, x: &[f64], t_in_k: f64, t_target_k: f64) -> EcsOut {
        let xf = self.flow_frac(x);
        let mdot = xf * M_FULL_KG_S;
        let t_set = self.t_supply_set(x, t_in_k, t_target_k);
        let heater = (mdot * CP * (t_set - t_comp_out_k(t_in_k))).clamp(0.0, P_HEATER_MAX_W);
        let comp = match self.level {
            Level::Level1 => xf * Self::p_shaft_full_w(t_in_k),
            Level::Level2 => {
                let (tm, _) = self.torques(x);
                tm * xf * Self::p_shaft_full_w(t_in_k)
            }
        };
        let on = self.enabled || xf > 1e-6;
        let power_w = if on {
            comp / ETA_MD + heater + if self.enabled { P_AUX_W } else { 0.0 }
        } else {
            0.0
        };
        let n = Self::nx(self.level);
        EcsOut {
            power_w,
            flow_kg_s: mdot,
            t_out_k: x[n - 1],
            x: xf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t_in() -> f64 {
        253.0 + 80.0 * 80.0 / (2.0 * CP)
    }

    #[test]
    fn pressure_ratio_term() {
        assert!((PR.powf(0.2857) - 1.0 - PR_TERM).abs() < 1e-9);
    }

    #[test]
    fn full_mode_is_75_kw_and_min_about_40() {
        for lv in [Level::Level1, Level::Level2] {
            let mut e = Ecs::new(lv);
            e.enabled = true;
            let mut x = [0.0; 5];
            let n = Ecs::nx(lv);
            e.steady_state(&mut x[..n], 1.0, t_in(), 300.0);
            let p = e.output(&x[..n], t_in(), 300.0).power_w;
            // hand: 0.63 * 1005 * 256.18 * (2.6^0.2857 - 1) / 0.78 / 0.93 + 4800
            let want = 0.63 * 1005.0 * t_in() * (2.6f64.powf(0.2857) - 1.0) / 0.78 / 0.93 + 4800.0;
            assert!((p - want).abs() < 1e-3 && (p - 75e3).abs() < 1.5e3, "{p}");
            e.steady_state(&mut x[..n], 0.53, t_in(), 300.0);
            let pmin = e.output(&x[..n], t_in(), 300.0).power_w;
            assert!((p - pmin - 33e3).abs() < 3e3, "reduction {}", p - pmin);
        }
    }

    #[test]
    fn rate_limited_mode_change_and_stall_flag() {
        let mut e = Ecs::new(Level::Level2);
        e.enabled = true;
        let mut x = [0.0; 5];
        e.steady_state(&mut x, 1.0, t_in(), 300.0);
        e.accept(3, 4);
        let h = 0.01;
        let mut dx = [0.0; 5];
        let mut t = 0.0;
        while t < 10.0 - 1e-9 {
            e.deriv(&x, t_in(), 300.0, &mut dx);
            for k in 0..5 {
                x[k] += h * dx[k];
            }
            t += h;
        }
        assert!((x[0] - 0.8).abs() < 1e-6, "2 %/s for 10 s: {}", x[0]);
        assert!(
            stall_margin(MODE_FLOW[4]) >= MARGIN_MIN && stall_margin(MODE_FLOW[4]) < MARGIN_FLAG
        );
        assert!(stall_margin(MODE_FLOW[3]) >= MARGIN_FLAG);
        assert_eq!(e.min_mode_allowed(295.0, 5e3, t_in(), false), 4);
        assert_eq!(e.min_mode_allowed(295.0, 5e3, t_in(), true), 2);
    }
}
