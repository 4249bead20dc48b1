//! The plant and its multi-rate fixed-step engine.
//!
//! One call of [`Plant::step_frame`] advances 1 ms. Inside a frame, by level:
//!
//! | model | Level 1 | Level 2 |
//! |---|---|---|
//! | EPGS + DC link | algebraic, each frame | 10 Heun sub-steps of 100 us, SSPC soft ramp and instant trip checked per sub-step |
//! | FCS, LGS actuators | Heun, every 20 frames (20 ms) | Heun, every frame (1 ms), electrical part quasi-static |
//! | other loads | algebraic | exact first-order lag, every frame |
//! | IPS | sequencer every 20 frames | + mat temperatures, Heun every 20 frames |
//! | ECS | Heun every 20 frames | Heun every 20 frames |
//! | cabin + controller | Heun every 100 frames | exact ZOH network + Heun every 100 frames |
//!
//! With [`Solver::Ode23`] the same derivative functions are integrated together by one
//! Bogacki-Shampine 2(3) variable-step integrator between frame boundaries; the
//! discrete logic (commands, sequencers, protections) runs at the frame boundaries in
//! both cases. Same scenario, same commands: bit-identical results.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use plant_emulator::{engine::Plant, ports::Commands, scenario::Scenario};
//! let scen = Scenario::load("scenarios/paper.toml")?;
//! let mut plant = Plant::new(&scen);
//! let cmd = Commands::default();
//! while plant.t_s() < 1.0 {
//!     plant.step_frame(&cmd);
//! }
//! println!("{} kW", plant.measurements().total_power_kw);
//! # Ok(()) }
//! ```
//!
//! The engine's stages, one module each:
//!
//! - `layout`: the state-vector layout, the frame's environment, the algebraic signals;
//! - `eval`: the algebraic outputs and the continuous derivatives from a state vector;
//! - `schedule`: [`Plant::step_frame`], the discrete logic and the multi-rate integration;
//! - `electrical`: the EPGS / DC-link sub-steps, the SSPC protections, the energy ledger;
//! - `measure`: the [`Measurements`] and the per-system [`Breakdown`];
//! - `trim`: [`Plant::trim`] to the test start.

mod electrical;
mod eval;
mod external;
mod layout;
mod measure;
mod schedule;
mod trim;

pub use measure::Breakdown;
pub use trim::TrimError;

use electrical::sspc_ratings;
use layout::{Env, Layout, Signals};

use crate::events::{Event, EventState, combine};
use crate::mission::{Mission, MissionPoint};
use crate::models::cabin::{self, Cabin};
use crate::models::ecs::{self, Ecs};
use crate::models::ema::{self, EmaParams, N_FCS, N_LGS};
use crate::models::epgs::{self, Epgs};
use crate::models::ips::Ips;
use crate::models::sspc::Sspc;
use crate::ode23::Ode23;
use crate::ports::{Commands, Disturbances, Measurements, N_CHANNELS};
use crate::scenario::{AircraftConfig, EnableTimes, Level, Levels, Scenario};

/// Frame period, s.
pub const FRAME_S: f64 = 1e-3;
/// EPGS Level 2 sub-steps per frame (100 us).
pub const EPGS_SUBSTEPS: u32 = 10;
/// Frames per step of the mid-rate models (20 ms: 50 Hz for dynamics below 1-2 Hz).
pub const MID_FRAMES: u64 = 20;
/// Frames per step of the 100 ms models.
pub const SLOW_FRAMES: u64 = 100;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solver {
    /// Multi-rate fixed step (the rig's engine).
    Fixed,
    /// One global Bogacki-Shampine 2(3) variable-step integrator (paper's reference).
    Ode23,
}

/// Enabled systems (Table 2).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Enabled {
    /// EPGS (and EMS).
    pub epgs: bool,
    /// Other systems.
    pub other: bool,
    /// FCS and LGS.
    pub fcs_lgs: bool,
    /// ECS.
    pub ecs: bool,
    /// Cabin thermal model and controller.
    pub cabin: bool,
    /// IPS.
    pub ips: bool,
}

impl Enabled {
    fn at(en: &EnableTimes, t: f64) -> Self {
        let e = |t0: f64| t >= t0 - 1e-9;
        Enabled {
            epgs: e(en.epgs_s),
            other: e(en.other_s),
            fcs_lgs: e(en.fcs_lgs_s),
            ecs: e(en.ecs_s),
            cabin: e(en.cabin_s),
            ips: e(en.ips_s),
        }
    }
    fn all() -> Self {
        Enabled {
            epgs: true,
            other: true,
            fcs_lgs: true,
            ecs: true,
            cabin: true,
            ips: true,
        }
    }
}

/// Energy accounting since construction, J (for the bus energy-balance check).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyLedger {
    /// Mechanical energy into the generator.
    pub shaft_j: f64,
    /// Energy delivered to the loads.
    pub loads_j: f64,
    /// Generator internal losses.
    pub losses_j: f64,
}

/// The plant: every model, the mission and the SSPCs.
#[derive(Debug)]
pub struct Plant {
    levels: Levels,
    enable: EnableTimes,
    aircraft: AircraftConfig,
    mission: Mission,
    cursor: usize,
    v_ref: f64,
    test_start_s: f64,
    frame: u64,
    t_s: f64,
    mp: MissionPoint,
    env: Env,
    en: Enabled,
    epgs: Epgs,
    sspc: [Sspc; N_CHANNELS],
    fcs: [EmaParams; N_FCS],
    lgs: [EmaParams; N_LGS],
    gear_locked: [bool; N_LGS],
    ips: Ips,
    ecs: Ecs,
    cabin: Cabin,
    lay: Layout,
    x: Vec<f64>,
    dx: Vec<f64>,
    k1: Vec<f64>,
    xm: Vec<f64>,
    sig: Signals,
    meas: Measurements,
    solver: Solver,
    ode: Ode23,
    ledger: EnergyLedger,
    frames_since_protect: u64,
    meas_version: u64,
    last_load_w: f64,
    last_cmd: Commands,
    next_enable_s: f64,
    l1_only: bool,
    dist: Disturbances,
    /// The disturbances changed since the last frame: no fast path for the next one.
    dist_changed: bool,
    /// The generator's healthy current limit and on-line state (what `dist` scales).
    i_lim_healthy_a: f64,
    online_healthy: bool,
    /// The maximum continuous rating on line at the start, kW, and the GCU's current
    /// limit, pu (what the capability measurements scale).
    rating_online_kw: f64,
    current_limit_pu: f64,
    /// The scenario's event schedule, by time, and the next one due.
    events: Vec<Event>,
    next_event: usize,
    /// What the events applied so far have made of the plant.
    ev_state: EventState,
    /// The fault insertion's disturbances (`dist` is these with the events').
    dist_ext: Disturbances,
    /// External model slots of the scenario's `[[fmu]]` blocks.
    slots: Vec<crate::external::Slot>,
    /// The built-in ECS is replaced by a slot: not stepped, no power.
    ecs_replaced: bool,
    /// External power per channel, W (held between communication steps).
    ext_p_w: [f64; N_CHANNELS],
    /// The first failed step of an external model.
    ext_error: Option<crate::external::ExternalStepError>,
    /// An external output changed: the signals are evaluated again this frame.
    ext_dirty: bool,
}

impl Plant {
    /// A plant at t = 0, everything but the EPGS off, fixed-step solver.
    pub fn new(scen: &Scenario) -> Self {
        Self::with_solver(scen, Solver::Fixed)
    }

    /// A plant at t = 0 with the chosen solver.
    pub fn with_solver(scen: &Scenario, solver: Solver) -> Self {
        let l = scen.levels;
        let lay = Layout::new(&l);
        let v_ref = scen.epgs.voltage_v;
        let soft = l.epgs == Level::Level2;
        let ratings = sspc_ratings(v_ref);
        let mp = scen.mission.first();
        let mut p = Plant {
            levels: l,
            enable: scen.enable,
            aircraft: scen.aircraft,
            mission: scen.mission.clone(),
            cursor: 0,
            v_ref,
            test_start_s: scen.test_start_s(),
            frame: 0,
            t_s: 0.0,
            mp,
            env: Env::from(&mp, None),
            en: Enabled::default(),
            epgs: Epgs::new(l.epgs, &scen.epgs),
            sspc: ratings.map(|r| Sspc::new(r, soft)),
            fcs: ema::fcs_params(),
            lgs: ema::lgs_params(),
            gear_locked: [false; N_LGS],
            ips: Ips::new(l.ips, v_ref),
            ecs: Ecs::new(l.ecs),
            cabin: Cabin::new(l.cabin),
            lay,
            x: vec![0.0; lay.n],
            dx: vec![0.0; lay.n],
            k1: vec![0.0; lay.n],
            xm: vec![0.0; lay.n],
            sig: Signals::default(),
            meas: Measurements::default(),
            solver,
            ode: Ode23::new(lay.n),
            ledger: EnergyLedger::default(),
            frames_since_protect: 1,
            meas_version: 0,
            last_load_w: 0.0,
            last_cmd: Commands::default(),
            next_enable_s: 0.0,
            l1_only: solver == Solver::Fixed
                && [l.fcs, l.lgs, l.epgs, l.other]
                    .iter()
                    .all(|v| *v == Level::Level1),
            dist: Disturbances::default(),
            dist_changed: false,
            i_lim_healthy_a: 0.0,
            online_healthy: false,
            rating_online_kw: scen.epgs.online_rating_kw(),
            current_limit_pu: scen.epgs.current_limit_pu,
            events: scen.events.clone(),
            next_event: 0,
            ev_state: EventState::new(scen.epgs.generators as usize, scen.epgs.engine_failed),
            dist_ext: Disturbances::default(),
            slots: scen
                .fmu
                .iter()
                .cloned()
                .map(crate::external::Slot::new)
                .collect(),
            ecs_replaced: scen
                .fmu
                .iter()
                .any(|b| b.replaces == crate::external::Replaces::Ecs),
            ext_p_w: [0.0; N_CHANNELS],
            ext_error: None,
            ext_dirty: false,
        };
        p.i_lim_healthy_a = p.epgs.i_lim;
        p.online_healthy = p.epgs.online;
        p.init_states();
        p.en = Enabled::at(&p.enable, 0.0);
        p.refresh();
        p
    }

    fn init_states(&mut self) {
        let lay = self.lay;
        let env = self.env;
        let ci = self.cabin_inputs_nominal();
        let x = &mut self.x;
        self.epgs.init(&mut x[lay.epgs..]);
        for (k, a) in self.fcs.iter().enumerate() {
            let o = lay.fcs + k * lay.nf;
            a.hold_state(
                self.levels.fcs,
                env.fcs_cmd[k].clamp(a.range.0, a.range.1),
                env.q_pa,
                &mut x[o..o + lay.nf],
            );
        }
        for (k, a) in self.lgs.iter().enumerate() {
            let o = lay.lgs + k * lay.nl;
            a.hold_state(
                self.levels.lgs,
                env.lgs_cmd,
                env.q_pa,
                &mut x[o..o + lay.nl],
            );
            self.gear_locked[k] = true;
        }
        self.ips.init(&mut x[lay.ips..], env.t_rec_k);
        let ne = Ecs::nx(self.levels.ecs);
        self.ecs.init(&mut x[lay.ecs..lay.ecs + ne], env.t_rec_k);
        let m_nom = ecs::M_FULL_KG_S;
        let q_nom = cabin::ua_total() * (env.t_ref_k - env.oat_k) - ci.q_int_w.iter().sum::<f64>();
        self.cabin.init(&mut x[lay.cabin..], &ci, m_nom, q_nom);
    }

    /// Measurements at the end of the last frame.
    #[inline]
    pub fn measurements(&self) -> &Measurements {
        &self.meas
    }

    /// The physical faults in force: the fault insertion's and the scenario's events'
    /// together ([`crate::events::combine`]).
    pub fn disturbances(&self) -> &Disturbances {
        &self.dist
    }

    /// Generators on line by the scenario's events so far (the fault insertion's
    /// `gen_online` comes on top).
    pub fn generators_online(&self) -> usize {
        self.ev_state.generators_online()
    }

    /// Sets the fault insertion's physical faults from the next frame on; the
    /// scenario's events stay in force beside them.
    pub fn set_disturbances(&mut self, d: &Disturbances) {
        if *d == self.dist_ext {
            return;
        }
        self.dist_ext = *d;
        self.apply_disturbances(&combine(d, &self.ev_state.disturbances()));
    }

    /// Applies the events due by `t_s` (at the start of the frame that begins at `t_s`).
    fn apply_due_events(&mut self, t_s: f64) {
        let mut any = false;
        while let Some(e) = self.events.get(self.next_event)
            && e.t_s <= t_s + 1e-9
        {
            let kind = e.kind;
            self.ev_state.apply(&kind);
            self.next_event += 1;
            any = true;
        }
        if any {
            // the machines left on line share the load (the last one lost keeps its
            // equivalent: the bus is off line then)
            self.epgs.parallel = self.ev_state.generators_online().max(1) as f64;
            let d = combine(&self.dist_ext, &self.ev_state.disturbances());
            self.apply_disturbances(&d);
        }
    }

    /// Puts `d` in force. Taking the generator off line resets its voltage regulator
    /// (the GCU de-excites); bringing it back re-excites it from that reset state.
    fn apply_disturbances(&mut self, d: &Disturbances) {
        if *d == self.dist {
            return;
        }
        let was_online = self.epgs.online;
        self.dist = *d;
        self.epgs.online = self.online_healthy && d.gen_online;
        self.epgs.i_lim = self.i_lim_healthy_a * d.gen_rating_fraction.clamp(0.0, 1.0);
        if was_online && !self.epgs.online && self.levels.epgs == Level::Level2 {
            self.x[self.lay.epgs + 2] = 0.0;
        }
        self.dist_changed = true;
    }

    /// Incremented whenever the measurements (other than time and frame) are refreshed.
    #[inline]
    pub fn measurement_version(&self) -> u64 {
        self.meas_version
    }

    /// Simulation time, s.
    #[inline]
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Frames completed.
    #[inline]
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Test start (IPS enabling time), s.
    pub fn test_start_s(&self) -> f64 {
        self.test_start_s
    }

    /// Energy ledger since construction.
    pub fn ledger(&self) -> EnergyLedger {
        self.ledger
    }

    /// Energy stored in the DC link (inductance and capacitor), J (Level 2 EPGS; 0 at Level 1).
    pub fn stored_energy_j(&self) -> f64 {
        if self.levels.epgs == Level::Level2 {
            let o = self.lay.epgs;
            0.5 * self.epgs.l_h() * self.x[o] * self.x[o]
                + 0.5 * epgs::C_F * self.x[o + 1] * self.x[o + 1]
        } else {
            0.0
        }
    }

    /// Number of continuous states.
    pub fn n_states(&self) -> usize {
        self.lay.n
    }

    /// Sets the ode23 tolerances (defaults: MATLAB's RelTol 1e-3, AbsTol 1e-6).
    pub fn set_ode_tolerances(&mut self, rel_tol: f64, abs_tol: f64) {
        self.ode.rel_tol = rel_tol;
        self.ode.abs_tol = abs_tol;
    }

    /// The ode23 integrator's statistics (steps, rejected, evaluations).
    pub fn ode_stats(&self) -> (u64, u64, u64) {
        (self.ode.steps, self.ode.rejected, self.ode.evals)
    }
}
