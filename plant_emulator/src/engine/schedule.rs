//! The frame scheduler: the discrete logic at the frame boundary, then the multi-rate
//! fixed-step integration (or one ode23 integration) of the frame.

use super::layout::Env;
use super::{DEG, Enabled, FRAME_S, MID_FRAMES, Plant, SLOW_FRAMES, Solver};
use crate::models::cabin::Cabin;
use crate::models::ecs::Ecs;
use crate::models::ema::{N_FCS, N_LGS};
use crate::models::epgs;
use crate::models::other;
use crate::ode23::Ode23;
use crate::ports::{Commands, N_CHANNELS, N_SHEDDABLE, ch};
use crate::scenario::Level;

impl Plant {
    /// Advances one 1 ms frame under `cmd`. Allocation-free.
    pub fn step_frame(&mut self, cmd: &Commands) {
        let t0 = self.t_s;
        if self.next_event < self.events.len() {
            self.apply_due_events(t0);
        }
        let f = self.frame;
        let mid = f.is_multiple_of(MID_FRAMES);
        let slow = f.is_multiple_of(SLOW_FRAMES);
        let sample_env = !self.l1_only || mid;
        let ext_due = !self.slots.is_empty() && self.externals_due(f);
        // Fast path (no model due this frame at Level 1): nothing changes but time, unless the
        // commands, the disturbances or the enabled set do.
        if !sample_env
            && !slow
            && !self.dist_changed
            && t0 < self.next_enable_s - 1e-9
            && *cmd == self.last_cmd
            && !ext_due
        {
            self.frames_since_protect += 1;
            self.account_energy();
            self.frame += 1;
            self.t_s = self.frame as f64 * FRAME_S;
            self.meas.t_s = self.t_s;
            self.meas.frame = self.frame;
            return;
        }
        self.last_cmd = *cmd;
        self.dist_changed = false;
        if sample_env {
            self.mp = self.mission.sample(t0, &mut self.cursor);
            self.env = Env::from(&self.mp, Some(&self.env));
            self.epgs.set_speed(epgs::GEN_PER_NP * self.env.np_rpm);
        }
        self.en = Enabled::at(&self.enable, t0);
        self.next_enable_s = self
            .enable
            .sequence()
            .into_iter()
            .filter(|te| *te > t0 + 1e-9)
            .fold(f64::INFINITY, f64::min);
        self.discrete(cmd, mid);
        if ext_due && self.step_externals(cmd) {
            self.ext_dirty = true;
        }
        match self.solver {
            Solver::Fixed => self.fixed_frame(mid, slow),
            Solver::Ode23 => self.ode_frame(),
        }
        self.frame += 1;
        self.t_s = self.frame as f64 * FRAME_S;
        self.meas.t_s = self.t_s;
        self.meas.frame = self.frame;
    }

    /// Discrete logic at the frame boundary: SSPC commands, ECS mode acceptance, IPS sequencer, gear locks.
    fn discrete(&mut self, cmd: &Commands, mid: bool) {
        let en = self.en;
        for k in 0..N_CHANNELS {
            let sys_on = match k {
                0..=2 | ch::AVIONICS => en.other,
                3..=6 => en.ips,
                ch::ECS => en.ecs,
                _ => en.fcs_lgs,
            };
            let u = if !sys_on || !en.epgs || self.dist.sspc_open[k] {
                0.0
            } else if k < N_SHEDDABLE {
                cmd.supply_fraction[k]
            } else {
                1.0
            };
            if self.sspc[k].cmd != u {
                self.sspc[k].command(u);
            }
        }
        self.ecs.enabled = en.ecs;
        if mid || self.solver == Solver::Ode23 {
            let oor = (self.sig.cab.cabin_k - self.env.t_ref_k).abs() > 1.0 && en.cabin;
            let cold = oor && self.sig.cab.cabin_k < self.env.t_ref_k;
            let allowed = self.ecs.min_mode_allowed(
                self.sig.cab.cabin_k,
                self.sig.cab.q_req_w,
                self.env.t_rec_k,
                cold,
            );
            self.ecs.accept(cmd.ecs_mode, allowed);
            self.meas.ecs.min_mode_allowed = allowed;
            self.meas.ecs.cabin_temp_oor = oor;
        }
        if mid {
            let h = MID_FRAMES as f64 * FRAME_S;
            // the ice and the mats, with the heat the SSPCs actually deliver
            let g = self.ips_g_actual(&self.x);
            let v = self.sig.bus.v;
            let p = [0, 1, 2, 3].map(|k| g[k] * v * v);
            let t_mat = (self.levels.ips == Level::Level2).then(|| &self.x[self.lay.ips..]);
            self.ips.step_ice(t_mat, &p, &self.env.ice, h);
            let u = self.sspc[ch::IPS_PARTING].frac;
            self.ips
                .schedule(en.ips, self.mp.icing, self.env.t_rec_k, u * u, h);
        }
        // gear locks: unlock on a new lever position, lock within 0.5 deg of the commanded end
        let lay = self.lay;
        let gear_due = mid || self.levels.lgs == Level::Level2 || self.solver == Solver::Ode23;
        for k in 0..N_LGS {
            if !gear_due {
                break;
            }
            let o = lay.lgs + k * lay.nl;
            let d = self.x[o];
            let at_end = (d - self.env.lgs_cmd).abs() < 0.5 * DEG;
            if self.gear_locked[k] && !at_end {
                self.gear_locked[k] = false;
            } else if !self.gear_locked[k] && at_end && en.fcs_lgs {
                self.gear_locked[k] = true;
                self.lgs[k].hold_state(
                    self.levels.lgs,
                    self.env.lgs_cmd,
                    0.0,
                    &mut self.x[o..o + lay.nl],
                );
                if self.levels.lgs == Level::Level2 {
                    self.x[o + 2] = 0.0;
                }
            }
        }
    }

    fn fixed_frame(&mut self, mid: bool, slow: bool) {
        let en = self.en;
        let lay = self.lay;
        let mut dirty = mid || self.frame == 0 || std::mem::take(&mut self.ext_dirty);
        // 1 ms models
        if en.fcs_lgs {
            if self.levels.fcs == Level::Level2 {
                self.heun_range(lay.fcs, lay.fcs + lay.nf * N_FCS, FRAME_S, Self::fcs_derivs);
                dirty = true;
            } else if mid {
                self.heun_range(
                    lay.fcs,
                    lay.fcs + lay.nf * N_FCS,
                    MID_FRAMES as f64 * FRAME_S,
                    Self::fcs_derivs,
                );
            }
            if self.gear_locked.iter().any(|l| !l) {
                if self.levels.lgs == Level::Level2 {
                    self.heun_range(lay.lgs, lay.lgs + lay.nl * N_LGS, FRAME_S, Self::lgs_derivs);
                    dirty = true;
                } else if mid {
                    self.heun_range(
                        lay.lgs,
                        lay.lgs + lay.nl * N_LGS,
                        MID_FRAMES as f64 * FRAME_S,
                        Self::lgs_derivs,
                    );
                }
            }
        }
        if en.other && self.levels.other == Level::Level2 {
            let u = self.other_u();
            let a = 1.0 - (-FRAME_S / other::TAU_S).exp();
            for k in 0..4 {
                let y = &mut self.x[lay.other + k];
                *y += (u[k] * u[k] - *y) * a;
            }
            dirty = true;
        }
        // 10 ms models
        if mid {
            let h = MID_FRAMES as f64 * FRAME_S;
            if en.ips && self.levels.ips == Level::Level2 {
                self.heun_range(
                    lay.ips,
                    lay.ips + 4,
                    h,
                    |p: &Plant, x: &[f64], dx: &mut [f64]| {
                        let g = p.ips_g_actual(x);
                        p.ips.deriv(
                            &x[p.lay.ips..],
                            &g,
                            p.sig.bus.v,
                            &p.env.ice,
                            &mut dx[p.lay.ips..],
                        );
                    },
                );
            }
            if (en.ecs || self.sig.ecs.x > 0.0) && !self.ecs_replaced {
                let ne = Ecs::nx(self.levels.ecs);
                let s = self.sig;
                self.heun_range(
                    lay.ecs,
                    lay.ecs + ne,
                    h,
                    move |p: &Plant, x: &[f64], dx: &mut [f64]| {
                        let o = p.lay.ecs;
                        p.ecs.deriv(
                            &x[o..o + ne],
                            p.env.t_rec_k,
                            s.t_target_k,
                            &mut dx[o..o + ne],
                        );
                    },
                );
            }
        }
        // 100 ms models
        if slow && en.cabin {
            let ci = self.cabin_in_from(&self.sig);
            let nc = Cabin::nx(self.levels.cabin);
            let o = lay.cabin;
            self.cabin.step_fixed(&mut self.x[o..o + nc], &ci);
        }
        // loads and bus
        let any_ramp = self
            .sspc
            .iter()
            .any(|s| s.frac != if s.trip.is_some() { 0.0 } else { s.cmd });
        if dirty || any_ramp {
            self.sig = self.eval(&self.x, &en);
        }
        match self.levels.epgs {
            Level::Level2 => self.epgs_substeps(),
            Level::Level1 => {
                if any_ramp {
                    for s in self.sspc.iter_mut() {
                        s.ramp(FRAME_S);
                    }
                    self.sig = self.eval(&self.x, &en);
                }
                if dirty || any_ramp {
                    self.protect_frame(self.frames_since_protect as f64 * FRAME_S);
                    self.frames_since_protect = 0;
                }
            }
        }
        self.frames_since_protect += 1;
        if dirty || any_ramp || self.levels.epgs == Level::Level2 {
            self.update_measurements();
        }
        self.account_energy();
    }

    /// Heun (RK2) on `x[a..b]` with the other states and the signals held.
    fn heun_range<F: Fn(&Plant, &[f64], &mut [f64])>(&mut self, a: usize, b: usize, h: f64, f: F) {
        let mut dx = std::mem::take(&mut self.dx);
        let mut k1 = std::mem::take(&mut self.k1);
        let mut xm = std::mem::take(&mut self.xm);
        f(self, &self.x, &mut k1);
        xm.copy_from_slice(&self.x);
        for i in a..b {
            xm[i] += h * k1[i];
        }
        f(self, &xm, &mut dx);
        for i in a..b {
            self.x[i] += 0.5 * h * (k1[i] + dx[i]);
        }
        self.dx = dx;
        self.k1 = k1;
        self.xm = xm;
    }

    fn ode_frame(&mut self) {
        let en = self.en;
        for s in self.sspc.iter_mut() {
            if s.ramp(FRAME_S) {
                self.ode.invalidate();
            }
        }
        // The discrete logic changes the right-hand side at every frame boundary.
        self.ode.invalidate();
        let mut x = std::mem::take(&mut self.x);
        let mut ode = std::mem::replace(&mut self.ode, Ode23::new(0));
        {
            let this = &*self;
            let mut f = |_t: f64, y: &[f64], d: &mut [f64]| {
                let s = this.eval(y, &en);
                this.derivs(y, &s, &en, d);
            };
            ode.integrate(&mut f, self.t_s, self.t_s + FRAME_S, &mut x);
        }
        self.ode = ode;
        self.x = x;
        self.sig = self.eval(&self.x, &en);
        self.protect_frame(FRAME_S);
        self.update_measurements();
        self.account_energy();
    }
}
