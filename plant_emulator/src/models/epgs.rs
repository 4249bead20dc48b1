//! EPGS: 270 VDC wound-field generator driven by the engine (propeller gearbox), with
//! diode rectifier, generator control unit (voltage regulator with current limit) and
//! DC-link capacitor.
//!
//! Loads are given to the EPGS as a ZIP sum: a conductance `g_s` (resistive
//! loads, W = g V^2) and a constant-power part `p_w` (converter-fed loads).
//!
//! Speed: the generator turns at `GEN_PER_NP` x the propeller speed NP (the mission's
//! `rpm`, or [`np_schedule_rpm`] by phase); electrical frequency `f = p N / 60`.
//!
//! Level 2 (states `i` DC-side current, `v` DC-link voltage, `x` regulator integrator,
//! `e` the machine's EMF behind the field/exciter lag):
//! ```text
//! L di/dt = e - (R_s + R_c(f)) i - v       E_cmd = clamp(x + Kp (V_ref - v), 0, E_max(N))
//! C dv/dt = i - (g v + p / v)              TAU_FIELD de/dt = E_cmd - e
//! dx/dt   = Ki (V_ref - v) - K_lim max(0, i - I_lim)
//! ```
//! `E_max(N) = E_MAX_PU V_ref N / N_ref`: the EMF at full field is proportional to speed.
//! `R_c = 3 w L_c / pi` is the commutation resistance of the rectifier (lossless: it
//! lowers the rectified voltage, it dissipates nothing), `R_s` the winding (copper) plus
//! rectifier conduction resistance. Losses:
//! ```text
//! P_loss = P_core (0.5 f_ref / f + 0.5) + P_wind (N / N_ref)^3 + (R_cu + R_rect) i^2
//! ```
//! core: hysteresis `~ f B^2` and eddy `~ f^2 B^2` at the flux `B ~ E / f` that the
//! regulated EMF needs (classical loss separation, half each at `f_ref`); windage and
//! friction `~ w^3` (fan law).
//! Level 1: quasi-static, perfect regulation `v = V_ref` below the current
//! limit, constant current `I_lim` (voltage droop) above it.

use crate::scenario::{EpgsConfig, Level};

/// Copper (stator winding) resistance referred to the DC side, ohm (assumption, with
/// `R_RECT_OHM` calibrated to Table 3: see `R_S_OHM`).
pub const R_CU_OHM: f64 = 2.4e-3;
/// Rectifier conduction (slope) resistance, two devices in series, ohm (assumption).
pub const R_RECT_OHM: f64 = 2.0e-3;
/// Winding + rectifier resistance, ohm. With the no-load losses at cruise speed the
/// loss rounds to Table 3's 1 kW at its 122 kW continuous load (452 A: 1.15 kW) and to
/// its 2 kW at the 156 kW peak (578 A: 1.72 kW). Table 3's figures are the paper's
/// budget: 99.2 % efficiency, higher than a wound-field machine with a diode bridge
/// reaches (about 90-95 %); the model keeps the paper's budget.
pub const R_S_OHM: f64 = R_CU_OHM + R_RECT_OHM;
/// Core loss at the reference frequency, W (assumption: 0.1 % of the 160 kW rating).
pub const P_CORE_REF_W: f64 = 150.0;
/// Windage and friction loss at the reference speed, W (assumption).
pub const P_WIND_REF_W: f64 = 100.0;
/// Commutation inductance, H (20 uH: R_c = 0.048 ohm at 400 Hz).
pub const L_C_H: f64 = 20e-6;
/// Commutation resistance 3 w L_c / pi at the reference frequency, ohm (lossless).
pub const R_C_OHM: f64 = 3.0 * 2.0 * std::f64::consts::PI * F_REF_HZ * L_C_H / std::f64::consts::PI;
/// DC-side inductance 2 L_c, H.
pub const L_H: f64 = 2.0 * L_C_H;
/// DC-link capacitance, F.
pub const C_F: f64 = 4e-3;
/// Voltage regulator proportional gain, V/V.
pub const KP: f64 = 1.0;
/// Voltage regulator integral gain, 1/s (about 30 Hz voltage loop).
pub const KI: f64 = 200.0;
/// Current-limit integral gain, V/(A s).
pub const K_LIM: f64 = 2000.0;
/// EMF at full field and reference speed, per unit of V_ref (the GCU's field ceiling).
pub const E_MAX_PU: f64 = 1.3;
/// Field/exciter lag of the wound-field machine under the GCU's field forcing, s
/// (engineering assumption: closed-loop crossover about 115 rad/s, phase margin 60 deg
/// with KP, KI; a load step dips the bus for some ms instead of being corrected at once).
pub const TAU_FIELD_S: f64 = 0.015;
/// Pole pairs of the generator (8 poles, assumption).
pub const POLE_PAIRS: f64 = 4.0;
/// Propeller speed NP at 100 %, rpm (PW127 on the ATR 72: NP 100 % = 1200 rpm).
pub const NP_100_RPM: f64 = 1200.0;
/// Generator frequency at NP 100 %, Hz: a gearbox-driven machine like the ATR 72's AC
/// wild-frequency generators, whose band 341-488 Hz spans NP 70-100 % (ATR 72 FCOM,
/// electrical system).
pub const F_NP100_HZ: f64 = 488.0;
/// Generator speed per propeller speed (gear ratio): `60 f / (p N)` = 6.1.
pub const GEN_PER_NP: f64 = 60.0 * F_NP100_HZ / (POLE_PAIRS * NP_100_RPM);
/// Reference (calibration) propeller speed: cruise NP 82 %, rpm (ATR 72 FCOM: CLB and
/// CRZ at NP 82 %).
pub const NP_REF_RPM: f64 = 0.82 * NP_100_RPM;
/// Reference frequency (400.2 Hz at NP 82 %), Hz.
pub const F_REF_HZ: f64 = 0.82 * F_NP100_HZ;

/// Propeller speed NP by flight phase code, rpm: ground 70 % (the low end of the ACW
/// band, 341 / 488 Hz), take-off and initial climb 100 %, cruise / hold 82 %, approach
/// and go-around 100 % (ATR 72 FCOM power management: TO and MCT at NP 100 %, CLB and
/// CRZ at NP 82 %; condition lever at 100 % for approach and landing).
pub fn np_schedule_rpm(phase: u8) -> f64 {
    let pct = match phase {
        0 => 0.70,
        2 => 0.82,
        _ => 1.0,
    };
    pct * NP_100_RPM
}

/// Losses of the machine and rectifier at speed `gen_rpm` and DC current `i_a`, W:
/// (core, windage, copper, rectifier). No speed: no loss (the machine stands still).
pub fn losses_w(gen_rpm: f64, i_a: f64) -> (f64, f64, f64, f64) {
    let n_ref = GEN_PER_NP * NP_REF_RPM;
    if gen_rpm <= 0.0 {
        return (0.0, 0.0, R_CU_OHM * i_a * i_a, R_RECT_OHM * i_a * i_a);
    }
    let r = gen_rpm / n_ref;
    // below 30 % of the reference frequency the flux would exceed the iron's saturation
    let core = P_CORE_REF_W * (0.5 / r.max(0.3) + 0.5);
    (
        core,
        P_WIND_REF_W * r * r * r,
        R_CU_OHM * i_a * i_a,
        R_RECT_OHM * i_a * i_a,
    )
}

/// Number of continuous states at a level.
pub fn nx(level: Level) -> usize {
    match level {
        Level::Level1 => 0,
        Level::Level2 => 4,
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
    /// Maximum EMF at the present speed, V.
    pub e_max: f64,
    /// A generator is online.
    pub online: bool,
    /// Generator shaft speed, rpm.
    pub speed_rpm: f64,
    /// Commutation resistance at the present frequency, ohm (of one machine).
    pub r_c_ohm: f64,
    /// Machines on line in parallel behind the closed bus tie (>= 1), sharing the
    /// current equally: the equivalent machine has 1/n of one machine's resistances and
    /// inductance and n times its no-load (core, windage) losses.
    pub parallel: f64,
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
    /// Generator shaft speed, rpm.
    pub speed_rpm: f64,
    /// Electrical frequency, Hz.
    pub frequency_hz: f64,
    /// The machine's EMF (DC side), V.
    pub emf_v: f64,
}

impl Epgs {
    /// From the scenario.
    pub fn new(level: Level, cfg: &EpgsConfig) -> Self {
        let rating_w = cfg.online_rating_kw() * 1e3;
        let mut e = Epgs {
            level,
            v_ref: cfg.voltage_v,
            i_lim: cfg.current_limit_pu * rating_w / cfg.voltage_v,
            e_max: E_MAX_PU * cfg.voltage_v,
            online: rating_w > 0.0,
            speed_rpm: 0.0,
            r_c_ohm: R_C_OHM,
            parallel: cfg.online_generators().max(1) as f64,
        };
        e.set_speed(GEN_PER_NP * NP_REF_RPM);
        e
    }

    /// Sets the generator shaft speed, rpm: the full-field EMF and the commutation
    /// resistance follow it.
    pub fn set_speed(&mut self, gen_rpm: f64) {
        let r = (gen_rpm / (GEN_PER_NP * NP_REF_RPM)).max(0.0);
        self.speed_rpm = gen_rpm.max(0.0);
        self.e_max = E_MAX_PU * self.v_ref * r;
        self.r_c_ohm = R_C_OHM * r;
    }

    /// Electrical frequency, Hz.
    pub fn frequency_hz(&self) -> f64 {
        POLE_PAIRS * self.speed_rpm / 60.0
    }

    /// Initial state: online, no load, at the regulated voltage.
    pub fn init(&self, x: &mut [f64]) {
        if self.level == Level::Level2 {
            x[0] = 0.0;
            x[1] = self.v_ref;
            x[2] = self.v_ref;
            x[3] = self.v_ref;
        }
    }

    /// Internal loss at DC current `i_a` (shared by the machines in parallel), W.
    #[inline]
    pub fn loss_w(&self, i_a: f64) -> f64 {
        let (c, w, cu, r) = losses_w(self.speed_rpm, i_a / self.parallel);
        (c + w + cu + r) * self.parallel
    }

    /// Winding + rectifier resistance of the equivalent machine, ohm.
    #[inline]
    pub fn r_s_ohm(&self) -> f64 {
        R_S_OHM / self.parallel
    }

    /// Commutation resistance of the equivalent machine, ohm.
    #[inline]
    pub fn r_c_eq_ohm(&self) -> f64 {
        self.r_c_ohm / self.parallel
    }

    /// Inductance of the equivalent machine, H.
    #[inline]
    pub fn l_h(&self) -> f64 {
        L_H / self.parallel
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

    /// The GCU's EMF command (field), V.
    #[inline]
    fn emf_cmd(&self, x: &[f64]) -> f64 {
        if self.online {
            (x[2] + KP * (self.v_ref - x[1])).clamp(0.0, self.e_max)
        } else {
            0.0
        }
    }

    /// Level 2 derivatives.
    #[inline]
    pub fn deriv(&self, x: &[f64], g_s: f64, p_w: f64, dx: &mut [f64]) {
        let (i, v) = (x[0], x[1]);
        // the EMF cannot exceed what full field gives at this speed
        let e = x[3].min(self.e_max).max(0.0);
        dx[3] = (self.emf_cmd(x) - x[3]) / TAU_FIELD_S;
        // The rectifier blocks reverse current.
        let di = (e - (R_S_OHM + self.r_c_ohm) / self.parallel * i - v) / self.l_h();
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
                let e = x[3].min(self.e_max).max(0.0);
                // a machine that turns has its core and windage losses, on line or not
                let loss_w = self.loss_w(i);
                EpgsOut {
                    v,
                    i,
                    loss_w,
                    shaft_w: (e - self.r_c_eq_ohm() * i) * i + loss_w - self.r_s_ohm() * i * i,
                    limiting: i > self.i_lim,
                    speed_rpm: self.speed_rpm,
                    frequency_hz: self.frequency_hz(),
                    emf_v: e,
                }
            }
            Level::Level1 => self.quasi_static(g_s, p_w),
        }
    }

    /// Level 1: regulated voltage, or the constant-current droop above the limit.
    pub fn quasi_static(&self, g_s: f64, p_w: f64) -> EpgsOut {
        let base = EpgsOut {
            speed_rpm: self.speed_rpm,
            frequency_hz: self.frequency_hz(),
            ..EpgsOut::default()
        };
        if !self.online {
            let loss_w = self.loss_w(0.0);
            return EpgsOut {
                loss_w,
                shaft_w: loss_w,
                ..base
            };
        }
        let v = self.v_ref;
        let i = g_s * v + p_w / v;
        let r = (R_S_OHM + self.r_c_ohm) / self.parallel;
        if i <= self.i_lim && v + r * i > self.e_max {
            // too slow for full field to hold V_ref: e_max = v + r (g v + p / v), upper root
            let a = 1.0 + r * g_s;
            let disc = (self.e_max * self.e_max - 4.0 * a * r * p_w).max(0.0);
            let v = (self.e_max + disc.sqrt()) / (2.0 * a);
            let i = g_s * v + p_w / v.max(1.0);
            let loss_w = self.loss_w(i);
            return EpgsOut {
                v,
                i,
                loss_w,
                shaft_w: v * i + loss_w,
                emf_v: self.e_max,
                ..base
            };
        }
        if i <= self.i_lim {
            let loss_w = self.loss_w(i);
            return EpgsOut {
                v,
                i,
                loss_w,
                shaft_w: v * i + loss_w,
                emf_v: v + (R_S_OHM + self.r_c_ohm) / self.parallel * i,
                ..base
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
        let loss_w = self.loss_w(il);
        EpgsOut {
            v,
            i: il,
            loss_w,
            shaft_w: v * il + loss_w,
            limiting: true,
            emf_v: v + (R_S_OHM + self.r_c_ohm) / self.parallel * il,
            ..base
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

    fn settle(e: &Epgs, g: f64, p: f64, t: f64) -> [f64; 4] {
        let mut x = [0.0; 4];
        e.init(&mut x);
        let h = 1e-5;
        let mut dx = [0.0; 4];
        for _ in 0..(t / h) as usize {
            e.deriv(&x, g, p, &mut dx);
            for k in 0..4 {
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
        // hand value at cruise speed (NP 82 %, 400 Hz): core 150 + windage 100
        // + 4.4e-3 * 451.85^2 = 1148 W, which rounds to Table 3's 1 kW
        assert!((o.loss_w - 1148.3).abs() < 3.0, "{}", o.loss_w);
        assert_eq!((o.loss_w / 1e3).round(), 1.0);
        // the 156 kW peak of Table 3's budget (578 A): 250 + 4.4e-3 * 577.8^2 = 1719 W -> 2 kW
        let peak = Epgs::new(Level::Level1, &cfg()).output(&[], 0.0, 156e3);
        assert!((peak.loss_w - 1719.0).abs() < 3.0, "{}", peak.loss_w);
        assert_eq!((peak.loss_w / 1e3).round(), 2.0);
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
        let mut dx = [0.0; 4];
        let mut t_back = None;
        let mut vmin: f64 = 1e9;
        for n in 0..20000 {
            e.deriv(&x, g, 50e3, &mut dx);
            for k in 0..4 {
                x[k] += h * dx[k];
            }
            vmin = vmin.min(x[1]);
            if t_back.is_none() && n > 100 && (x[1] - 270.0).abs() < 1.0 && vmin < 269.0 {
                t_back = Some(n as f64 * h);
            }
        }
        let t = t_back.expect("recovers");
        assert!(t < 0.05 && t > 1e-3, "{t}");
        // with the field lag the 50 kW step dips to about 249 V: out of MIL-STD-704F's
        // normal steady-state band (250 V) for some ms, inside its abnormal band (240 V)
        assert!(
            vmin > 240.0 && vmin < 252.0,
            "MIL-STD-704F abnormal band: {vmin}"
        );
    }

    #[test]
    fn emf_frequency_and_losses_against_speed() {
        // NP 100 % = 1200 rpm: generator 6.1 x 1200 = 7320 rpm, 4 pole pairs: 488 Hz
        let mut e = Epgs::new(Level::Level2, &cfg());
        assert!((GEN_PER_NP - 6.1).abs() < 1e-12);
        e.set_speed(GEN_PER_NP * np_schedule_rpm(4));
        assert!((e.speed_rpm - 7320.0).abs() < 1e-9);
        assert!((e.frequency_hz() - 488.0).abs() < 1e-9);
        // full-field EMF proportional to speed: 1.3 x 270 x 1/0.82 = 428.0 V
        assert!((e.e_max - 1.3 * 270.0 / 0.82).abs() < 1e-9);
        // commutation resistance 3 w L_c / pi = 6 x 488 x 20e-6 = 0.05856 ohm
        assert!((e.r_c_ohm - 0.05856).abs() < 1e-9);
        // losses at 100 % and 300 A, hand: r = 1/0.82 = 1.2195
        // core 150 (0.5 / 1.2195 + 0.5) = 136.5, windage 100 x 1.2195^3 = 181.4,
        // copper 2.4e-3 x 9e4 = 216, rectifier 2.0e-3 x 9e4 = 180
        let (c, w, cu, r) = losses_w(e.speed_rpm, 300.0);
        assert!((c - 136.5).abs() < 0.05, "{c}");
        assert!((w - 181.35).abs() < 0.05, "{w}");
        assert!((cu - 216.0).abs() < 1e-9 && (r - 180.0).abs() < 1e-9);
        // ground, NP 70 %: r = 0.70 / 0.82 = 0.8537: core 150 (0.5 / 0.8537 + 0.5) = 162.9,
        // windage 100 x 0.8537^3 = 62.2; frequency 0.70 x 488 = 341.6 Hz
        let (c, w, _, _) = losses_w(GEN_PER_NP * np_schedule_rpm(0), 0.0);
        assert!(
            (c - 162.86).abs() < 0.05 && (w - 62.21).abs() < 0.05,
            "{c} {w}"
        );
        e.set_speed(GEN_PER_NP * np_schedule_rpm(0));
        assert!((e.frequency_hz() - 341.6).abs() < 1e-9);
        // stopped: no core or windage loss
        assert_eq!(losses_w(0.0, 0.0), (0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn too_slow_for_full_field_droops_the_bus_at_both_levels() {
        // NP at 40 % of the reference: E_max = 1.3 x 270 x 0.4 = 140.4 V < 270 V
        let mut q = Epgs::new(Level::Level1, &cfg());
        q.set_speed(0.4 * GEN_PER_NP * NP_REF_RPM);
        let g = 50e3 / (270.0 * 270.0);
        let o = q.output(&[], g, 0.0);
        // resistive: v = E_max / (1 + r g), r = 4.4e-3 + 0.4 x 0.048 = 0.0236 ohm
        let r = R_S_OHM + 0.4 * R_C_OHM;
        let want = 140.4 / (1.0 + r * g);
        assert!((o.v - want).abs() < 1e-9, "{} vs {want}", o.v);
        let mut e = Epgs::new(Level::Level2, &cfg());
        e.set_speed(0.4 * GEN_PER_NP * NP_REF_RPM);
        let x = settle(&e, g, 0.0, 0.5);
        assert!((x[1] - want).abs() < 0.5, "{} vs {want}", x[1]);
    }

    #[test]
    fn field_lag_makes_the_bus_dip_on_a_load_step() {
        // the EMF follows the regulator's command with the field time constant: right
        // after a 50 kW step the EMF has not moved yet, the bus dips by the resistive drop
        let e = Epgs::new(Level::Level2, &cfg());
        let mut x = settle(&e, 0.0, 0.0, 0.1);
        let e0 = x[3];
        let p = 50e3;
        let h = 1e-5;
        let mut dx = [0.0; 4];
        let mut vmin: f64 = 1e9;
        for n in 0..3000 {
            e.deriv(&x, 0.0, p, &mut dx);
            for k in 0..4 {
                x[k] += h * dx[k];
            }
            vmin = vmin.min(x[1]);
            if n == 99 {
                // 1 ms: the EMF has moved at most 1 - exp(-1/15) = 6.45 % of the way to the
                // field ceiling (351 V), however hard the regulator pushes: 5.2 V
                let bound = (e.e_max - e0) * (1.0 - (-1e-3 / TAU_FIELD_S).exp());
                assert!(
                    x[3] - e0 <= bound + 1e-9 && bound < 5.3,
                    "{} {bound}",
                    x[3] - e0
                );
            }
        }
        // a dip of some volts (the step's current x the source resistance, then the lag),
        // inside MIL-STD-704F's abnormal band
        assert!(vmin < 265.0 && vmin > 240.0, "{vmin}");
    }
}
