//! Other systems: equipment/furnishing 3 kW, internal lights 2 kW,
//! entertainment 1 kW (sheddable, resistive at the SSPC output: galley heaters,
//! dimmed lights, so `P = u^2 P_rated (V / 270)^2`), avionics and external
//! lights 2 kW (converter-fed, constant power).
//!
//! Level 1: algebraic. Level 2: each load's input filter / soft start is a first-order lag
//! of 20 ms on its energisation `y`: `dy/dt = (u^2 - y) / tau` (avionics: `u = 1`).

use crate::scenario::Level;

/// Ratings at 270 V: equipment/furnishing, internal lights, IFE, avionics, W.
pub const P_RATED_W: [f64; 4] = [3e3, 2e3, 1e3, 2e3];
/// Input-filter time constant, s.
pub const TAU_S: f64 = 0.02;

/// Continuous states.
pub fn nx(level: Level) -> usize {
    match level {
        Level::Level1 => 0,
        Level::Level2 => 4,
    }
}

/// Energisation of each load: `u^2` (Level 1) or the lag state (Level 2).
#[inline]
pub fn energisation(level: Level, x: &[f64], u: &[f64; 4]) -> [f64; 4] {
    match level {
        Level::Level1 => [u[0] * u[0], u[1] * u[1], u[2] * u[2], u[3] * u[3]],
        Level::Level2 => [x[0], x[1], x[2], x[3]],
    }
}

/// Level 2 derivatives.
#[inline]
pub fn deriv(x: &[f64], u: &[f64; 4], dx: &mut [f64]) {
    for k in 0..4 {
        dx[k] = (u[k] * u[k] - x[k]) / TAU_S;
    }
}

/// ZIP split of the loads: conductances (W = g V^2) of the three resistive loads and the
/// avionics constant power, from the energisations `y`.
#[inline]
pub fn zip(y: &[f64; 4], v_ref: f64) -> ([f64; 3], f64) {
    let g = |k: usize| y[k] * P_RATED_W[k] / (v_ref * v_ref);
    ([g(0), g(1), g(2)], y[3] * P_RATED_W[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fading_and_time_constant() {
        let (g, p) = zip(
            &energisation(Level::Level1, &[], &[0.5, 1.0, 0.0, 1.0]),
            270.0,
        );
        assert!((g[0] * 270.0 * 270.0 - 750.0).abs() < 1e-9);
        assert!((g[1] * 270.0 * 270.0 - 2000.0).abs() < 1e-9);
        assert_eq!(g[2], 0.0);
        assert_eq!(p, 2000.0);
        let mut x = [0.0; 4];
        let mut dx = [0.0; 4];
        let h = 1e-4;
        for _ in 0..200 {
            deriv(&x, &[1.0; 4], &mut dx);
            for k in 0..4 {
                x[k] += h * dx[k];
            }
        }
        assert!((x[0] - (1.0 - (-1.0f64).exp())).abs() < 2e-3, "{}", x[0]);
    }
}
