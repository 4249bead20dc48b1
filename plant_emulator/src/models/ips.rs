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
/// Parting-strip anti-icing surface set point, K (+5 degC: running wet with a
/// margin above freezing; engineering assumption).
pub const T_PARTING_SET_K: f64 = 278.15;
/// Longest warm-up before the de-icing cycle starts anyway, s (3 mat time
/// constants: the strips are at 95 % of their rise).
pub const WARMUP_MAX_S: f64 = 3.0 * TAU_MAT_S;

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
    /// Time the parting strips have been heating in this icing encounter
    /// (counts up to the warm-up time, then latched at `WARMUP_MAX_S`), s.
    pub warm_s: f64,
    /// Icing severity seen.
    pub icing: u8,
    /// Severe icing entered with no zone heating: the slot in which the
    /// controller heats only the first zone of the pair (zones are switched
    /// on one at a time, never two at once).
    pub stagger_slot: Option<usize>,
}

impl Ips {
    /// New, off.
    pub fn new(level: Level, v_ref: f64) -> Self {
        let r = |p: f64| v_ref * v_ref / p;
        Ips {
            level,
            r0_ohm: [r(P_PARTING_W), r(P_ZONE_W), r(P_ZONE_W), r(P_ZONE_W)],
            cycle_s: 0.0,
            warm_s: 0.0,
            on: [false; 4],
            icing: 0,
            stagger_slot: None,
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

    /// Time the parting strips need at rated power to bring the surface from
    /// the recovery temperature `t_rec_k` to the anti-icing set point, s: the
    /// first-order mat model `dT = DT_RATED (1 - exp(-t / TAU_MAT))` solved for
    /// `T_PARTING_SET_K - t_rec_k`, clamped to `[0, WARMUP_MAX_S]` (the
    /// controller's own timeout: it starts the cycle anyway, the strips
    /// running at full power cannot do more).
    pub fn warmup_s(t_rec_k: f64) -> f64 {
        let rise = T_PARTING_SET_K - t_rec_k;
        if rise.is_nan() || rise <= 0.0 {
            return 0.0;
        }
        if rise >= DT_RATED_K {
            return WARMUP_MAX_S;
        }
        (TAU_MAT_S * (DT_RATED_K / (DT_RATED_K - rise)).ln()).min(WARMUP_MAX_S)
    }

    /// The controller's sequence: advances by `dt_s` at severity `icing`,
    /// with the recovery temperature `t_rec_k` (for the warm-up time).
    ///
    /// At icing onset only the parting strips are on; the de-icing cycle
    /// starts once they are warm (`warmup_s`), at zone 1. A change of
    /// severity keeps the cycle position when it is valid for the new
    /// sequence; a position in the light cycle's dwell (beyond the three
    /// zone slots) restarts the new cycle at zone 1 (the zone that has
    /// accreted longest).
    pub fn schedule(&mut self, enabled: bool, icing: u8, t_rec_k: f64, dt_s: f64) {
        self.icing = if enabled { icing } else { 0 };
        if self.icing == 0 {
            self.cycle_s = 0.0;
            self.warm_s = 0.0;
            self.stagger_slot = None;
            self.on = [false; 4];
            return;
        }
        let mut on = [true, false, false, false];
        let warmup = Self::warmup_s(t_rec_k);
        if self.warm_s < warmup - 1e-9 {
            self.on = on;
            self.warm_s += dt_s;
            return;
        }
        // Warm: latched for the rest of the encounter (a colder recovery
        // temperature later, climbing or slowing down, does not make the
        // running strips cold again).
        self.warm_s = WARMUP_MAX_S;
        let period = if self.icing == 1 {
            6.0 * ZONE_ON_S
        } else {
            3.0 * ZONE_ON_S
        };
        if self.cycle_s >= period - 1e-9 {
            self.cycle_s = 0.0;
        }
        let slot = ((self.cycle_s / ZONE_ON_S) as usize).min(5);
        match self.icing {
            1 => {
                if slot < 3 {
                    on[1 + slot] = true;
                }
            }
            2 => on[1 + slot % 3] = true,
            _ => {
                // A pair from no zone heating would be two switch-ons at
                // once: for the rest of this slot only the pair's second zone
                // heats (the one that carries on into the next pair), so the
                // next slot boundary adds one zone.
                on[1 + (slot + 1) % 3] = true;
                if self.active_zones() == 0 && self.stagger_slot.is_none() {
                    self.stagger_slot = Some(slot);
                }
                if self.stagger_slot != Some(slot) {
                    self.stagger_slot = None;
                    on[1 + slot % 3] = true;
                }
            }
        }
        if self.icing < 3 {
            self.stagger_slot = None;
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

    /// A recovery temperature above the parting-strip set point: no warm-up.
    const WARM_K: f64 = 280.0;
    /// The paper's case: OAT 253 K at 80 m/s.
    const COLD_K: f64 = 253.0 + 80.0 * 80.0 / (2.0 * 1005.0);

    /// Zones on, per frame of `dt` s, for a severity history `(icing, seconds)`.
    fn zones(t_rec_k: f64, dt: f64, history: &[(u8, f64)]) -> Vec<u8> {
        let mut ips = Ips::new(Level::Level1, 270.0);
        let mut seen = Vec::new();
        for &(icing, secs) in history {
            for _ in 0..(secs / dt).round() as usize {
                ips.schedule(true, icing, t_rec_k, dt);
                assert!(ips.on[0], "parting strips on in icing");
                seen.push(ips.active_zones());
            }
        }
        seen
    }

    #[test]
    fn warmup_from_the_mat_model() {
        // 256.2 K -> 278.15 K: 21.9 K of the 40 K rise, 10 ln(40 / 18.1) = 7.9 s
        let w = Ips::warmup_s(COLD_K);
        assert!((w - 7.93).abs() < 0.05, "{w}");
        assert_eq!(Ips::warmup_s(WARM_K), 0.0);
        assert_eq!(Ips::warmup_s(200.0), WARMUP_MAX_S);
        assert_eq!(Ips::warmup_s(f64::NAN), 0.0);
    }

    #[test]
    fn deicing_starts_after_the_parting_strips_are_warm() {
        let dt = 0.02;
        let seen = zones(COLD_K, dt, &[(2, 30.0)]);
        let first = seen.iter().position(|z| *z != 0).unwrap();
        let t_first = first as f64 * dt;
        assert!(
            (t_first - Ips::warmup_s(COLD_K)).abs() < 2.0 * dt,
            "first zone at {t_first} s"
        );
        assert_eq!(seen[first], 1, "the cycle starts at zone 1");
        // severe icing at onset: still only the strips until they are warm
        let seen = zones(COLD_K, dt, &[(3, 7.0)]);
        assert!(seen.iter().all(|z| *z == 0));
        // icing stops and returns: the strips warm up again
        let mut ips = Ips::new(Level::Level1, 270.0);
        ips.schedule(true, 2, COLD_K, 20.0);
        ips.schedule(true, 2, COLD_K, 1.0);
        ips.schedule(true, 0, COLD_K, 1.0);
        ips.schedule(true, 2, COLD_K, 0.02);
        assert_eq!(ips.active_zones(), 0, "cold again after icing stopped");
    }

    /// Regression: the warm-up grows when the recovery temperature falls
    /// (climb, lower speed); once warm the strips stay warm.
    #[test]
    fn warm_strips_stay_warm_when_the_recovery_temperature_falls() {
        let dt = 0.02;
        let mut ips = Ips::new(Level::Level1, 270.0);
        let mut t_rec = COLD_K;
        for n in 0..3000 {
            ips.schedule(true, 2, t_rec, dt);
            if n > 1000 {
                assert_eq!(ips.active_zones().count_ones(), 1, "frame {n}");
                t_rec -= 0.001; // -2 K over the run
            }
        }
    }

    /// Regression: light -> moderate during the light cycle's dwell fell
    /// through to the severe branch (two zones on) for one frame.
    #[test]
    fn light_to_moderate_in_the_dwell_never_heats_two_zones() {
        let dt = 0.02;
        for dwell_s in [46.0, 50.0, 60.0, 75.0, 89.0] {
            let seen = zones(WARM_K, dt, &[(1, dwell_s), (2, 60.0), (1, 30.0), (2, 60.0)]);
            for (n, z) in seen.iter().enumerate() {
                assert!(
                    z.count_ones() <= 1,
                    "two zones at frame {n} (dwell {dwell_s} s): {z:#b}"
                );
            }
            // moderate: a zone is on from the first frame, starting at zone 1
            let k = (dwell_s / dt).round() as usize;
            assert_eq!(
                seen[k], 1,
                "moderate restarts at zone 1 (dwell {dwell_s} s)"
            );
        }
        // light -> severe and back keep at most two zones; severe from the
        // light dwell (no zone on) heats zone 2 alone for its first slot (the
        // second of the pair (1, 2), which carries on into (2, 3)), then pairs
        let seen = zones(WARM_K, dt, &[(1, 50.0), (3, 45.0), (1, 10.0), (2, 10.0)]);
        assert!(seen.iter().all(|z| z.count_ones() <= 2));
        let k = (50.0 / dt).round() as usize;
        let slot = (ZONE_ON_S / dt).round() as usize;
        assert!(seen[k..k + slot].iter().all(|z| *z == 0b10));
        // (one frame of margin at the slot boundary: the cycle time is a sum of 20 ms steps)
        assert!(
            seen[k + slot + 1..k + 3 * slot]
                .iter()
                .all(|z| z.count_ones() == 2)
        );
    }

    /// The zones heating grow by at most one between two controller steps
    /// (a bus step of at most one zone, 15 kW), whatever the severity
    /// history, the icing onset included (the strips, then one zone). A
    /// rotation (one zone off, the next on) at the same step is allowed.
    #[test]
    fn zones_heating_grow_by_one_at_a_time() {
        let dt = 0.02;
        let histories: [&[(u8, f64)]; 4] = [
            &[(3, 60.0)],
            &[(1, 50.0), (3, 60.0)],
            &[(2, 20.0), (1, 30.0), (3, 40.0), (2, 20.0), (3, 30.0)],
            &[(1, 47.0), (3, 1.0), (1, 5.0), (3, 60.0)],
        ];
        for (h, history) in histories.iter().enumerate() {
            for t_rec in [COLD_K, WARM_K] {
                let seen = zones(t_rec, dt, history);
                for (n, w) in seen.windows(2).enumerate() {
                    let grown = w[1].count_ones() as i32 - w[0].count_ones() as i32;
                    assert!(
                        grown <= 1,
                        "history {h}, frame {n}: {:#b} -> {:#b}",
                        w[0],
                        w[1]
                    );
                }
            }
        }
    }

    #[test]
    fn power_follows_square_of_supply_fraction() {
        let mut ips = Ips::new(Level::Level1, 270.0);
        ips.schedule(true, 2, WARM_K, 0.0);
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
            ips.schedule(true, 1, WARM_K, 1.0);
            seen.push(ips.active_zones());
        }
        assert_eq!(seen[0], 1);
        assert_eq!(seen[16], 2);
        assert_eq!(seen[31], 4);
        assert_eq!(seen[50], 0);
        let mut ips = Ips::new(Level::Level1, 270.0);
        for n in 0..90 {
            ips.schedule(true, 3, WARM_K, 1.0);
            // from nothing: the first zone alone for the first slot, then pairs
            let want = if n < 15 { 1 } else { 2 };
            assert_eq!(
                ips.active_zones().count_ones(),
                want,
                "severe: zones at {n}"
            );
        }
        let mut ips = Ips::new(Level::Level1, 270.0);
        for n in 0..90 {
            ips.schedule(true, 2, WARM_K, 1.0);
            assert_eq!(
                ips.active_zones().count_ones(),
                1,
                "moderate: one zone at {n}"
            );
        }
        ips.schedule(true, 0, WARM_K, 1.0);
        assert_eq!(ips.on, [false; 4]);
    }

    #[test]
    fn mat_time_constant_and_resistance() {
        let mut ips = Ips::new(Level::Level2, 270.0);
        ips.schedule(true, 2, WARM_K, 0.0);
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
