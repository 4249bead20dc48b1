//! Bogacki-Shampine 2(3) variable-step integrator (MATLAB `ode23`): the
//! paper's solver, kept as the reference for the fixed-step engine.
//!
//! Error control as in MATLAB: the embedded 2nd-order estimate, weighted by
//! `max(AbsTol, RelTol * max(|y|, |y_new|))`, infinity norm; FSAL; step-size
//! update `h *= min(5, max(0.1, 0.8 (1/err)^(1/3)))`. The work arrays are
//! allocated once; integrating allocates nothing.

/// Integrator state and work arrays.
#[derive(Debug, Clone)]
pub struct Ode23 {
    /// Relative tolerance.
    pub rel_tol: f64,
    /// Absolute tolerance.
    pub abs_tol: f64,
    /// Current step size, s (kept between calls).
    pub h: f64,
    /// Largest step, s.
    pub h_max: f64,
    /// Accepted steps so far.
    pub steps: u64,
    /// Rejected steps so far.
    pub rejected: u64,
    /// Right-hand-side evaluations so far.
    pub evals: u64,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    y_tmp: Vec<f64>,
    y_new: Vec<f64>,
    fsal_valid: bool,
}

impl Ode23 {
    /// MATLAB's defaults: RelTol 1e-3, AbsTol 1e-6.
    pub fn new(n: usize) -> Self {
        Ode23 {
            rel_tol: 1e-3,
            abs_tol: 1e-6,
            h: 1e-4,
            h_max: 0.1,
            steps: 0,
            rejected: 0,
            evals: 0,
            k1: vec![0.0; n],
            k2: vec![0.0; n],
            k3: vec![0.0; n],
            k4: vec![0.0; n],
            y_tmp: vec![0.0; n],
            y_new: vec![0.0; n],
            fsal_valid: false,
        }
    }

    /// Forgets the stored first stage (after a discrete change of the right-hand side).
    pub fn invalidate(&mut self) {
        self.fsal_valid = false;
    }

    /// Integrates `y' = f(t, y)` from `t0` to `t1`, ending exactly at `t1`.
    pub fn integrate<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        f: &mut F,
        t0: f64,
        t1: f64,
        y: &mut [f64],
    ) {
        let n = y.len();
        let mut t = t0;
        if !self.fsal_valid {
            f(t, y, &mut self.k1);
            self.evals += 1;
        }
        let mut guard = 0u32;
        while t < t1 - 1e-15 {
            guard += 1;
            let mut h = self.h.min(self.h_max);
            let last = t + h >= t1 - 1e-12 * t1.abs().max(1.0);
            if last {
                h = t1 - t;
            }
            for i in 0..n {
                self.y_tmp[i] = y[i] + 0.5 * h * self.k1[i];
            }
            f(t + 0.5 * h, &self.y_tmp, &mut self.k2);
            for i in 0..n {
                self.y_tmp[i] = y[i] + 0.75 * h * self.k2[i];
            }
            f(t + 0.75 * h, &self.y_tmp, &mut self.k3);
            for i in 0..n {
                self.y_new[i] = y[i]
                    + h * (2.0 / 9.0 * self.k1[i]
                        + 1.0 / 3.0 * self.k2[i]
                        + 4.0 / 9.0 * self.k3[i]);
            }
            f(t + h, &self.y_new, &mut self.k4);
            self.evals += 3;
            let mut err: f64 = 0.0;
            for i in 0..n {
                let e = h
                    * (-5.0 / 72.0 * self.k1[i] + 1.0 / 12.0 * self.k2[i] + 1.0 / 9.0 * self.k3[i]
                        - 1.0 / 8.0 * self.k4[i]);
                let sc = self
                    .abs_tol
                    .max(self.rel_tol * y[i].abs().max(self.y_new[i].abs()));
                err = err.max(e.abs() / sc);
            }
            if err <= 1.0 || h <= 1e-12 || guard > 1_000_000 {
                t = if last { t1 } else { t + h };
                y.copy_from_slice(&self.y_new);
                std::mem::swap(&mut self.k1, &mut self.k4);
                self.steps += 1;
                let fac = if err > 0.0 {
                    (0.8 * (1.0 / err).powf(1.0 / 3.0)).clamp(0.1, 5.0)
                } else {
                    5.0
                };
                // A step shortened to hit t1 does not shrink the next one.
                if !last || h >= self.h {
                    self.h = (h * fac).min(self.h_max);
                }
            } else {
                self.rejected += 1;
                self.h = h * (0.8 * (1.0 / err).powf(1.0 / 3.0)).clamp(0.1, 0.5);
            }
        }
        self.fsal_valid = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_decay_within_tolerance() {
        let mut o = Ode23::new(1);
        let mut y = [1.0];
        let mut f = |_t: f64, y: &[f64], d: &mut [f64]| d[0] = -2.0 * y[0];
        for k in 0..100 {
            o.integrate(&mut f, k as f64 * 0.01, (k + 1) as f64 * 0.01, &mut y);
        }
        let want = (-2.0f64).exp();
        assert!(
            (y[0] - want).abs() < 1e-3 * want * 5.0,
            "{} vs {want}",
            y[0]
        );
        assert!(o.steps < 300);
    }

    #[test]
    fn harmonic_oscillator() {
        let mut o = Ode23::new(2);
        o.rel_tol = 1e-6;
        o.abs_tol = 1e-9;
        let mut y = [1.0, 0.0];
        let mut f = |_t: f64, y: &[f64], d: &mut [f64]| {
            d[0] = y[1];
            d[1] = -y[0];
        };
        o.integrate(&mut f, 0.0, std::f64::consts::PI, &mut y);
        assert!((y[0] + 1.0).abs() < 1e-4 && y[1].abs() < 1e-4, "{y:?}");
    }
}
