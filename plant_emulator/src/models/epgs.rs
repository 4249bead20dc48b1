//! EPGS: 270 VDC wound-field generator with diode rectifier, generator control
//! unit (voltage regulator with current limit) and DC-link capacitor.
//!
//! Loads are given to the EPGS as a ZIP sum: a conductance `g_s` (resistive
//! loads, W = g V^2) and a constant-power part `p_w` (converter-fed loads).
//!
//! Level 2 (states `i` DC-side current, `v` DC-link voltage, `x` regulator integrator):
//! ```text
//! L di/dt = E - (R_s + R_c) i - v          E = clamp(x + Kp (V_ref - v), 0, E_max)
//! C dv/dt = i - (g v + p / v)
//! dx/dt   = Ki (V_ref - v) - K_lim max(0, i - I_lim)
//! ```
//! `R_c` is the commutation resistance of the rectifier (3 w L_c / pi, lossless:
//! it lowers the rectified voltage, it dissipates nothing), `R_s` the winding +
//! diode resistance that makes the internal loss `P_nl + R_s i^2`.
//! Level 1: quasi-static, perfect regulation `v = V_ref` below the current
//! limit, constant current `I_lim` (voltage droop) above it.

use crate::scenario::{EpgsConfig, Level};

/// Winding + rectifier resistance, ohm: 1 kW loss at the 122 kW continuous load (452 A) of Table 3, with P_nl.
pub const R_S_OHM: f64 = 4.4e-3;
/// No-load loss (GCU, windage, core at no load), W.
pub const P_NL_W: f64 = 100.0;
/// Commutation resistance 3 w L_c / pi with L_c = 20 uH at 400 Hz, ohm (lossless).
pub const R_C_OHM: f64 = 0.048;
/// DC-side inductance 2 L_c, H.
pub const L_H: f64 = 40e-6;
/// DC-link capacitance, F.
pub const C_F: f64 = 4e-3;
/// Voltage regulator proportional gain, V/V.
pub const KP: f64 = 1.0;
/// Voltage regulator integral gain, 1/s (about 30 Hz voltage loop).
pub const KI: f64 = 200.0;
/// Current-limit integral gain, V/(A s).
pub const K_LIM: f64 = 2000.0;

/// Number of continuous states at a level.
pub fn nx(level: Level) -> usize {
    match level {
        Level::Level1 => 0,
        Level::Level2 => 3,
    }
}

/// The EPGS.
#[derive(Debug, Clone, Copy)]
pub struct Epgs {
    /// Level.
    pub level: Level,
    /// Regulated voltage, V.
    pub v_ref: f64,
    /// Current limit, A.
    pub i_lim: f64,
    /// Maximum EMF, V.
    pub e_max: f64,
    /// A generator is online.
    pub online: bool,
}

/// Electrical outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpgsOut {
    /// DC-link voltage, V.
    pub v: f64,
    /// Generator current, A.
    pub i: f64,
    /// Internal loss, W.
    pub loss_w: f64,
    /// Shaft (mechanical input) power, W.
    pub shaft_w: f64,
    /// In current limit.
    pub limiting: bool,
}

impl Epgs {
    /// From the scenario.
    pub fn new(level: Level, cfg: &EpgsConfig) -> Self {
        let rating_w = cfg.online_rating_kw() * 1e3;
        Epgs {
            level,
            v_ref: cfg.voltage_v,
            i_lim: cfg.current_limit_pu * rating_w / cfg.voltage_v,
            e_max: 1.3 * cfg.voltage_v,
            online: rating_w > 0.0,
        }
    }

    /// Initial state: online, no load, at the regulated voltage.
    pub fn init(&self, x: &mut [f64]) {
        if self.level == Level::Level2 {
            x[0] = 0.0;
            x[1] = self.v_ref;
            x[2] = self.v_ref;
        }
    }

    /// Load current of a ZIP load at voltage `v`.
    #[inline]
    pub fn load_current(v: f64, g_s: f64, p_w: f64, v_ref: f64) -> f64 {
        g_s * v + Self::cp_current_a(v, p_w, v_ref)
    }

    /// Power of the constant-power part `p_w` of a load at voltage `v`, W: `p_w` down
    /// to half voltage, resistive below it (the law of [`Self::load_current`]).
    #[inline]
    pub fn cp_power_w(v: f64, p_w: f64, v_ref: f64) -> f64 {
        let vh = 0.5 * v_ref;
        if v >= vh {
            p_w
        } else {
            p_w * (v / vh) * (v / vh)
        }
    }

    /// Current of the constant-power part `p_w` of a load at voltage `v` (> 0), A.
    /// Converter-fed loads hold their power down to half voltage, then behave
    /// resistively.
    #[inline]
    pub fn cp_current_a(v: f64, p_w: f64, v_ref: f64) -> f64 {
        let vf = v.max(0.5 * v_ref);
        p_w * v / (vf * vf)
    }

    /// Power of one SSPC channel's ZIP load at supply fraction `u` and bus voltage `v`,
    /// W: the resistive part `g` at the faded voltage `u v`, the constant-power part
    /// `p_w` while the channel is on ([`Self::cp_power_w`]).
    #[inline]
    pub fn channel_power_w(u: f64, g: f64, p_w: f64, v: f64, v_ref: f64) -> f64 {
        u * u * g * v * v
            + if u > 0.0 {
                Self::cp_power_w(v, p_w, v_ref)
            } else {
                0.0
            }
    }

    #[inline]
    fn emf(&self, x: &[f64]) -> f64 {
        (x[2] + KP * (self.v_ref - x[1])).clamp(0.0, self.e_max)
    }

    /// Level 2 derivatives.
    #[inline]
    pub fn deriv(&self, x: &[f64], g_s: f64, p_w: f64, dx: &mut [f64]) {
        let (i, v) = (x[0], x[1]);
        let e = if self.online { self.emf(x) } else { 0.0 };
        // The rectifier blocks reverse current.
        let di = (e - (R_S_OHM + R_C_OHM) * i - v) / L_H;
        dx[0] = if i <= 0.0 && di < 0.0 { 0.0 } else { di };
        dx[1] = (i.max(0.0) - Self::load_current(v, g_s, p_w, self.v_ref)) / C_F;
        let mut dxr = KI * (self.v_ref - v) - K_LIM * (i - self.i_lim).max(0.0);
        // Off line the GCU holds its regulator reset (no wind-up while de-excited).
        if !self.online
            || (x[2] >= self.e_max && dxr > 0.0)
            // The current limit may pull the integrator below zero: the P term
            // alone must not be able to push the EMF past the limit.
            || (x[2] <= -self.e_max && dxr < 0.0)
        {
            dxr = 0.0;
        }
        dx[2] = dxr;
    }

    /// Outputs (Level 2 from the state; Level 1 solved from the loads).
    #[inline]
    pub fn output(&self, x: &[f64], g_s: f64, p_w: f64) -> EpgsOut {
        match self.level {
            Level::Level2 => {
                let i = x[0].max(0.0);
                let v = x[1];
                let e = if self.online { self.emf(x) } else { 0.0 };
                let loss_w = if self.online {
                    P_NL_W + R_S_OHM * i * i
                } else {
                    0.0
                };
                EpgsOut {
                    v,
                    i,
                    loss_w,
                    shaft_w: (e - R_C_OHM * i) * i + loss_w - R_S_OHM * i * i,
                    limiting: i > self.i_lim,
                }
            }
            Level::Level1 => self.quasi_static(g_s, p_w),
        }
    }

    /// Level 1: regulated voltage, or the constant-current droop above the limit.
    pub fn quasi_static(&self, g_s: f64, p_w: f64) -> EpgsOut {
        if !self.online {
            return EpgsOut::default();
        }
        let v = self.v_ref;
        let i = g_s * v + p_w / v;
        if i <= self.i_lim {
            let loss_w = P_NL_W + R_S_OHM * i * i;
            return EpgsOut {
                v,
                i,
                loss_w,
                shaft_w: v * i + loss_w,
                limiting: false,
            };
        }
        // g v^2 - I_lim v + p = 0, upper root (stable operating point).
        let il = self.i_lim;
        let v = if g_s > 1e-12 {
            let disc = (il * il - 4.0 * g_s * p_w).max(0.0);
            (il + disc.sqrt()) / (2.0 * g_s)
        } else {
            p_w / il
        }
        .min(self.v_ref);
        let loss_w = P_NL_W + R_S_OHM * il * il;
        EpgsOut {
            v,
            i: il,
            loss_w,
            shaft_w: v * il + loss_w,
            limiting: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> EpgsConfig {
        EpgsConfig {
            rating_kw: 160.0,
            generators: 2,
            engine_failed: true,
            voltage_v: 270.0,
            current_limit_pu: 1.5,
        }
    }

    fn settle(e: &Epgs, g: f64, p: f64, t: f64) -> [f64; 3] {
        let mut x = [0.0; 3];
        e.init(&mut x);
        let h = 1e-5;
        let mut dx = [0.0; 3];
        for _ in 0..(t / h) as usize {
            e.deriv(&x, g, p, &mut dx);
            for k in 0..3 {
                x[k] += h * dx[k];
            }
        }
        x
    }

    #[test]
    fn regulates_to_270_and_loss_matches_table3() {
        let e = Epgs::new(Level::Level2, &cfg());
        // 122 kW of constant-power load: continuous load of Table 3 without the EPGS loss.
        let x = settle(&e, 0.0, 122e3, 0.3);
        let o = e.output(&x, 0.0, 122e3);
        assert!((o.v - 270.0).abs() < 0.05, "{}", o.v);
        assert!((o.i - 122e3 / 270.0).abs() < 0.5, "{}", o.i);
        // hand value: 100 + 4.4e-3 * 451.85^2 = 998 W
        assert!((o.loss_w - 998.3).abs() < 3.0, "{}", o.loss_w);
        let q = Epgs::new(Level::Level1, &cfg()).output(&[], 0.0, 122e3);
        assert!((q.loss_w - o.loss_w).abs() < 3.0);
    }

    #[test]
    fn current_limit_droops_voltage() {
        let e = Epgs::new(Level::Level1, &cfg());
        assert!((e.i_lim - 1.5 * 160e3 / 270.0).abs() < 1e-9);
        // 300 kW resistive: beyond 1.5 x 160 kW
        let g = 300e3 / (270.0 * 270.0);
        let o = e.output(&[], g, 0.0);
        assert!(o.limiting);
        assert!((o.v - e.i_lim / g).abs() < 1e-9);
        let e2 = Epgs::new(Level::Level2, &cfg());
        let x = settle(&e2, g, 0.0, 0.5);
        let o2 = e2.output(&x, g, 0.0);
        assert!((o2.i - e2.i_lim).abs() / e2.i_lim < 0.01, "{}", o2.i);
    }

    #[test]
    fn voltage_loop_time_constant() {
        // A 50 kW resistive step: the voltage is back within 1 V in less than 50 ms (about 30 Hz loop).
        let e = Epgs::new(Level::Level2, &cfg());
        let mut x = settle(&e, 0.0, 50e3, 0.2);
        let g = 50e3 / 72900.0;
        let h = 1e-5;
        let mut dx = [0.0; 3];
        let mut t_back = None;
        let mut vmin: f64 = 1e9;
        for n in 0..20000 {
            e.deriv(&x, g, 50e3, &mut dx);
            for k in 0..3 {
                x[k] += h * dx[k];
            }
            vmin = vmin.min(x[1]);
            if t_back.is_none() && n > 100 && (x[1] - 270.0).abs() < 1.0 && vmin < 269.0 {
                t_back = Some(n as f64 * h);
            }
        }
        let t = t_back.expect("recovers");
        assert!(t < 0.05 && t > 1e-3, "{t}");
        assert!(
            vmin > 250.0,
            "MIL-STD-704F transient stays above 250 V here: {vmin}"
        );
    }
}
