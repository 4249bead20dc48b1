//! The numerical trim to the test start.

use super::layout::Env;
use super::{Enabled, FRAME_S, Plant};
use crate::models::ecs::Ecs;
use crate::models::ema::N_LGS;
use crate::models::epgs::{self, Epgs};
use crate::scenario::Level;

impl Plant {
    /// Numerical trim: jumps to the test start with every system enabled and every
    /// continuous state at equilibrium for the held first mission inputs (Newton on the
    /// derivatives with a finite-difference Jacobian). Returns the residual infinity norm.
    pub fn trim(&mut self) -> Result<f64, TrimError> {
        let t = self.test_start_s;
        self.frame = (t / FRAME_S).round() as u64;
        self.t_s = self.frame as f64 * FRAME_S;
        self.mp = self.mission.sample(self.t_s, &mut self.cursor);
        self.env = Env::from(&self.mp, None);
        self.en = Enabled::all();
        // the events of the mission before the test start are in force at the trim point
        self.apply_due_events(self.t_s);
        for s in self.sspc.iter_mut() {
            s.command(1.0);
            s.frac = 1.0;
        }
        self.ecs.enabled = true;
        self.ecs.mode = 0;
        self.epgs.set_speed(epgs::GEN_PER_NP * self.env.np_rpm);
        self.ips
            .schedule(true, self.mp.icing, self.env.t_rec_k, 1.0, 0.0);
        // analytic first guess
        self.init_states();
        let lay = self.lay;
        let ne = Ecs::nx(self.levels.ecs);
        let sig0 = self.eval(&self.x, &self.en);
        self.ecs.steady_state(
            &mut self.x[lay.ecs..lay.ecs + ne],
            1.0,
            self.env.t_rec_k,
            sig0.t_target_k,
        );
        if self.levels.epgs == Level::Level2 {
            let s = self.eval(&self.x, &self.en);
            let (g, p) = self.bus_totals(&s);
            let v = self.v_ref;
            let i = Epgs::load_current(v, g, p, v);
            self.x[lay.epgs] = i;
            self.x[lay.epgs + 1] = v;
            self.x[lay.epgs + 2] = v + (epgs::R_S_OHM + self.epgs.r_c_ohm) / self.epgs.parallel * i;
            self.x[lay.epgs + 3] = self.x[lay.epgs + 2];
        }
        let active: Vec<usize> = (0..lay.n).filter(|&i| !self.is_frozen(i)).collect();
        let n = active.len();
        let en = self.en;
        let resid = |p: &Plant, x: &[f64], out: &mut [f64], dx: &mut [f64]| {
            let s = p.eval(x, &en);
            p.derivs(x, &s, &en, dx);
            for (j, &i) in active.iter().enumerate() {
                out[j] = dx[i];
            }
        };
        let mut x = self.x.clone();
        let mut dx = vec![0.0; lay.n];
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut norm = f64::INFINITY;
        for _iter in 0..40 {
            resid(self, &x, &mut f0, &mut dx);
            norm = f0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if norm < 1e-9 {
                break;
            }
            let mut jac = nalgebra::DMatrix::<f64>::zeros(n, n);
            for (j, &i) in active.iter().enumerate() {
                let xi = x[i];
                let hstep = 1e-7 * xi.abs().max(1e-2);
                x[i] = xi + hstep;
                resid(self, &x, &mut f1, &mut dx);
                x[i] = xi;
                for r in 0..n {
                    jac[(r, j)] = (f1[r] - f0[r]) / hstep;
                }
            }
            let rhs = nalgebra::DVector::from_iterator(n, f0.iter().map(|v| -v));
            let Some(step) = jac.lu().solve(&rhs) else {
                return Err(TrimError::Singular);
            };
            // damped step: halve until the residual decreases
            let mut lambda = 1.0;
            let base = x.clone();
            loop {
                for (j, &i) in active.iter().enumerate() {
                    x[i] = base[i] + lambda * step[j];
                }
                resid(self, &x, &mut f1, &mut dx);
                let nn = f1.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if nn < norm || lambda < 1e-3 {
                    break;
                }
                lambda *= 0.5;
            }
        }
        if norm.is_nan() || norm >= 1e-6 {
            return Err(TrimError::NotConverged { residual: norm });
        }
        self.x = x;
        self.refresh();
        self.meas.t_s = self.t_s;
        self.meas.frame = self.frame;
        Ok(norm)
    }

    /// Held out of the trim: the states of a locked landing-gear leg, and those of
    /// the built-in ECS when an external model replaces it (not stepped).
    fn is_frozen(&self, i: usize) -> bool {
        let lay = self.lay;
        if self.ecs_replaced && i >= lay.ecs && i < lay.ecs + Ecs::nx(self.levels.ecs) {
            return true;
        }
        if i >= lay.lgs && i < lay.lgs + lay.nl * N_LGS {
            return self.gear_locked[(i - lay.lgs) / lay.nl];
        }
        false
    }
}

/// Why the numerical trim failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// The Jacobian could not be factorised.
    #[error("trim: singular Jacobian")]
    Singular,
    /// Newton did not reach the tolerance.
    #[error("trim: not converged, residual {residual:e}")]
    NotConverged {
        /// Infinity norm of the derivatives at the end.
        residual: f64,
    },
}
