//! IPS: electro-thermal ice protection. Anti-icing parting strips (always on in
//! icing) and three cyclic de-icing zones heated in sequence by the IPS
//! controller. Heater mats are resistors: the power of channel k is
//! `(u_k V)^2 / R_k(T)`, the square of the SSPC supply fraction.
//!
//! Zone sequence by icing severity (discrete, the IPS controller's own timer):
//! light: zones 1, 2, 3 for 15 s each, then 45 s dwell (90 s cycle);
//! moderate: 1, 2, 3 back to back (45 s cycle, one zone always on);
//! severe: pairs (1,2), (2,3), (3,1), 15 s each (two zones on).
//! Level 1: resistance constant. Level 2: one thermal state per mat (`C dT/dt =
//! P - hA (T - T_rec)`) and `R(T) = R_0 (1 + alpha (T - 273.15 K))`.

use crate::scenario::Level;

/// Parting-strip rating at 270 V, W (Table 3: 35 kW continuous = strips + one zone).
pub const P_PARTING_W: f64 = 20e3;
/// De-icing zone rating at 270 V, W (Table 3: 50 kW peak = strips + two zones).
pub const P_ZONE_W: f64 = 15e3;
/// Temperature coefficient of the heater alloy, 1/K.
pub const ALPHA_PER_K: f64 = 4e-4;
/// Mat thermal time constant, s.
pub const TAU_MAT_S: f64 = 10.0;
/// Mat temperature rise above recovery temperature at rated power, K.
pub const DT_RATED_K: f64 = 40.0;
/// Zone heating time, s.
pub const ZONE_ON_S: f64 = 15.0;

/// The IPS.
#[derive(Debug, Clone, Copy)]
pub struct Ips {
    /// Level.
    pub level: Level,
    /// Rated resistance at 273.15 K of parting, zone 1..3, ohm.
    pub r0_ohm: [f64; 4],
    /// Time in the de-icing cycle, s.
    pub cycle_s: f64,
    /// Heaters commanded on by the IPS controller: parting, zone 1..3.
    pub on: [bool; 4],
    /// Icing severity seen.
    pub icing: u8,
}

impl Ips {
    /// New, off.
    pub fn new(level: Level, v_ref: f64) -> Self {
        let r = |p: f64| v_ref * v_ref / p;
        Ips {
            level,
            r0_ohm: [r(P_PARTING_W), r(P_ZONE_W), r(P_ZONE_W), r(P_ZONE_W)],
            cycle_s: 0.0,
            on: [false; 4],
            icing: 0,
        }
    }

    /// Continuous states.
    pub fn nx(level: Level) -> usize {
        match level {
            Level::Level1 => 0,
            Level::Level2 => 4,
        }
    }

    /// Mats at the recovery temperature.
    pub fn init(&self, x: &mut [f64], t_rec_k: f64) {
        if self.level == Level::Level2 {
            x[..4].fill(t_rec_k);
        }
    }

    /// The controller's sequence: advances the cycle by `dt_s` at severity `icing`.
    pub fn schedule(&mut self, enabled: bool, icing: u8, dt_s: f64) {
        self.icing = if enabled { icing } else { 0 };
        if self.icing == 0 {
            self.cycle_s = 0.0;
            self.on = [false; 4];
            return;
        }
        let period = if self.icing == 1 {
            6.0 * ZONE_ON_S
        } else {
            3.0 * ZONE_ON_S
        };
        let slot = ((self.cycle_s / ZONE_ON_S) as usize).min(5);
        let mut on = [true, false, false, false];
        match (self.icing, slot) {
            (_, s @ 0..=2) if self.icing <= 2 => on[1 + s] = true,
            (1, _) => {}
            (_, s) => {
                on[1 + s % 3] = true;
                on[1 + (s + 1) % 3] = true;
            }
        }
        self.on = on;
        self.cycle_s += dt_s;
        if self.cycle_s >= period - 1e-9 {
            self.cycle_s -= period;
        }
    }

    /// Conductances (W = g V^2) of channels parting, zone 1..3, for supply fractions `u`.
    #[inline]
    pub fn conductances(&self, x: &[f64], u: &[f64]) -> [f64; 4] {
        let mut g = [0.0; 4];
        for k in 0..4 {
            if self.on[k] {
                let r = match self.level {
                    Level::Level1 => self.r0_ohm[k],
                    Level::Level2 => self.r0_ohm[k] * (1.0 + ALPHA_PER_K * (x[k] - 273.15)),
                };
                g[k] = u[k] * u[k] / r;
            }
        }
        g
    }

    /// Level 2 mat temperatures: `dT/dt = (P - hA (T - T_rec)) / C`.
    #[inline]
    pub fn deriv(&self, x: &[f64], g: &[f64; 4], v: f64, t_rec_k: f64, dx: &mut [f64]) {
        for k in 0..4 {
            let p_rated = if k == 0 { P_PARTING_W } else { P_ZONE_W };
            let ha = p_rated / DT_RATED_K;
            let c = ha * TAU_MAT_S;
            dx[k] = (g[k] * v * v - ha * (x[k] - t_rec_k)) / c;
        }
    }

    /// Zones heating now, bit mask.
    pub fn active_zones(&self) -> u8 {
        (self.on[1] as u8) | (self.on[2] as u8) << 1 | (self.on[3] as u8) << 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_follows_square_of_supply_fraction() {
        let mut ips = Ips::new(Level::Level1, 270.0);
        ips.schedule(true, 2, 0.0);
        let g = ips.conductances(&[], &[1.0, 1.0, 1.0, 1.0]);
        let p: f64 = g.iter().map(|g| g * 270.0 * 270.0).sum();
        assert!((p - 35e3).abs() < 1e-6, "{p}");
        let g = ips.conductances(&[], &[0.5, 0.5, 0.5, 0.5]);
        let p: f64 = g.iter().map(|g| g * 270.0 * 270.0).sum();
        assert!((p - 35e3 / 4.0).abs() < 1e-6, "{p}");
    }

    #[test]
    fn sequences() {
        let mut ips = Ips::new(Level::Level1, 270.0);
        let mut seen = Vec::new();
        for _ in 0..90 {
            ips.schedule(true, 1, 1.0);
            seen.push(ips.active_zones());
        }
        assert_eq!(seen[0], 1);
        assert_eq!(seen[16], 2);
        assert_eq!(seen[31], 4);
        assert_eq!(seen[50], 0);
        let mut ips = Ips::new(Level::Level1, 270.0);
        for n in 0..90 {
            ips.schedule(true, 3, 1.0);
            assert_eq!(
                ips.active_zones().count_ones(),
                2,
                "severe: two zones at {n}"
            );
        }
        let mut ips = Ips::new(Level::Level1, 270.0);
        for n in 0..90 {
            ips.schedule(true, 2, 1.0);
            assert_eq!(
                ips.active_zones().count_ones(),
                1,
                "moderate: one zone at {n}"
            );
        }
        ips.schedule(true, 0, 1.0);
        assert_eq!(ips.on, [false; 4]);
    }

    #[test]
    fn mat_time_constant_and_resistance() {
        let mut ips = Ips::new(Level::Level2, 270.0);
        ips.schedule(true, 2, 0.0);
        let mut x = [253.0; 4];
        let h = 0.01;
        let mut dx = [0.0; 4];
        let mut t = 0.0;
        while t < TAU_MAT_S - 1e-9 {
            let g = ips.conductances(&x, &[1.0; 4]);
            ips.deriv(&x, &g, 270.0, 253.0, &mut dx);
            for k in 0..4 {
                x[k] += h * dx[k];
            }
            t += h;
        }
        // after one time constant the parting strip is 63 % of the way to about +40 K
        let rise = x[0] - 253.0;
        assert!((rise / 40.0 - 0.632).abs() < 0.02, "{rise}");
        assert_eq!(x[3], 253.0, "zone 3 not heating");
    }
}
