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

use crate::mission::{Mission, MissionPoint, isa_pressure_pa};
use crate::models::cabin::{self, Cabin, CabinIn, CabinOut};
use crate::models::ecs::{self, Ecs, EcsOut};
use crate::models::ema::{self, EmaParams, N_FCS, N_LGS};
use crate::models::epgs::{self, Epgs, EpgsOut};
use crate::models::ips::{self, Ips};
use crate::models::other;
use crate::models::sspc::Sspc;
use crate::ode23::Ode23;
use crate::ports::{Commands, Disturbances, Measurements, N_CHANNELS, N_SHEDDABLE, ch};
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

/// Environment of the frame, from the mission.
#[derive(Debug, Clone, Copy, Default)]
struct Env {
    alt_m: f64,
    q_pa: f64,
    p_amb_pa: f64,
    oat_k: f64,
    t_rec_k: f64,
    t_ref_k: f64,
    solar: f64,
    fcs_cmd: [f64; N_FCS],
    lgs_cmd: f64,
}

impl Env {
    fn from(mp: &MissionPoint, prev: Option<&Env>) -> Self {
        let p = match prev {
            Some(e) if e.alt_m == mp.altitude_m => e.p_amb_pa,
            _ => isa_pressure_pa(mp.altitude_m),
        };
        let rho = p / (cabin::R_AIR * mp.oat_k);
        let a = mp.aileron_deg * DEG;
        let e = mp.elevator_deg * DEG;
        let f = mp.flap_deg * DEG;
        let sl = mp.spoiler_left_deg * DEG;
        let sr = mp.spoiler_right_deg * DEG;
        Env {
            alt_m: mp.altitude_m,
            q_pa: 0.5 * rho * mp.tas_mps * mp.tas_mps,
            p_amb_pa: p,
            oat_k: mp.oat_k,
            t_rec_k: mp.oat_k + mp.tas_mps * mp.tas_mps / (2.0 * ecs::CP),
            t_ref_k: mp.cabin_temp_ref_c + 273.15,
            solar: mp.solar_w_m2,
            fcs_cmd: [a, -a, e, e, mp.rudder_deg * DEG, f, f, f, f, sl, sl, sr, sr],
            lgs_cmd: if mp.gear_down { 0.0 } else { 90.0 * DEG },
        }
    }
}

/// State-vector layout.
#[derive(Debug, Clone, Copy, Default)]
struct Layout {
    epgs: usize,
    fcs: usize,
    lgs: usize,
    ips: usize,
    ecs: usize,
    cabin: usize,
    other: usize,
    n: usize,
    nf: usize,
    nl: usize,
}

impl Layout {
    fn new(l: &Levels) -> Self {
        let mut o = 0;
        let mut take = |n: usize| {
            let s = o;
            o += n;
            s
        };
        let nf = EmaParams::nx(l.fcs);
        let nl = EmaParams::nx(l.lgs);
        let epgs = take(epgs::nx(l.epgs));
        let fcs = take(nf * N_FCS);
        let lgs = take(nl * N_LGS);
        let ips = take(Ips::nx(l.ips));
        let ecs = take(Ecs::nx(l.ecs));
        let cabin = take(Cabin::nx(l.cabin));
        let other = take(other::nx(l.other));
        Layout {
            epgs,
            fcs,
            lgs,
            ips,
            ecs,
            cabin,
            other,
            n: o,
            nf,
            nl,
        }
    }
}

/// Algebraic signals, evaluated from the state.
#[derive(Debug, Clone, Copy, Default)]
struct Signals {
    /// Conductance at full supply (W = g u^2 V^2), per channel.
    g_unit: [f64; N_CHANNELS],
    /// Constant-power part, per channel, W.
    p_const: [f64; N_CHANNELS],
    ecs: EcsOut,
    cab: CabinOut,
    t_target_k: f64,
    bus: EpgsOut,
}

/// Sensors: turn true values into measurements (kept apart so faults can be inserted here).
#[derive(Debug, Clone, Copy, Default)]
pub struct Sensors;

impl Sensors {
    /// Current sensor.
    #[inline]
    pub fn current_a(&self, _ch: usize, i: f64) -> f64 {
        i
    }
    /// Voltage sensor.
    #[inline]
    pub fn voltage_v(&self, v: f64) -> f64 {
        v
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

/// The plant: every model, the mission, the SSPCs and sensors.
#[derive(Debug, Clone)]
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
    sensors: Sensors,
    meas: Measurements,
    solver: Solver,
    ode: Ode23,
    ledger: EnergyLedger,
    cabin_enabled_once: bool,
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
}

fn sspc_ratings(v_ref: f64) -> [f64; N_CHANNELS] {
    // 125 % of the channel's Table 3 power at the bus voltage (FCS: its 20 kW peak)
    let p = [
        3e3,
        2e3,
        1e3,
        ips::P_PARTING_W,
        ips::P_ZONE_W,
        ips::P_ZONE_W,
        ips::P_ZONE_W,
        75e3,
        20e3,
        3e3,
        2e3,
    ];
    p.map(|w| 1.25 * w / v_ref)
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
            sensors: Sensors,
            meas: Measurements::default(),
            solver,
            ode: Ode23::new(lay.n),
            ledger: EnergyLedger::default(),
            cabin_enabled_once: false,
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

    fn cabin_inputs_nominal(&self) -> CabinIn {
        let mut g = [0.0; N_CHANNELS];
        g[ch::EQUIP_FURN] = other::P_RATED_W[0];
        g[ch::INT_LIGHTS] = other::P_RATED_W[1];
        g[ch::IFE] = other::P_RATED_W[2];
        g[ch::AVIONICS] = other::P_RATED_W[3];
        self.cabin_inputs(&g, ecs::M_FULL_KG_S, self.env.t_ref_k)
    }

    fn cabin_inputs(&self, ch_power_w: &[f64; N_CHANNELS], m_in: f64, t_sup_k: f64) -> CabinIn {
        let pax = f64::from(self.aircraft.passengers);
        let crew = f64::from(self.aircraft.crew);
        // Sensible heat: seated passenger 75 W, crew 90 W (ASHRAE); 2 flight crew in the cockpit.
        let flight_crew = crew.min(2.0);
        let cabin_crew = (crew - flight_crew).max(0.0);
        let util = ch_power_w[ch::EQUIP_FURN] + ch_power_w[ch::INT_LIGHTS] + ch_power_w[ch::IFE];
        let av = ch_power_w[ch::AVIONICS];
        let half = 0.5 * (pax * 75.0 + cabin_crew * 90.0 + util);
        CabinIn {
            oat_k: self.env.oat_k,
            p_amb_pa: self.env.p_amb_pa,
            m_in_kg_s: m_in,
            t_sup_k,
            // avionics: 25 % external lights (outside), 30 % cockpit, 45 % avionics bay to the fwd zone
            q_int_w: [flight_crew * 90.0 + 0.30 * av, half + 0.45 * av, half],
            solar_w_m2: self.env.solar,
            t_ref_k: self.env.t_ref_k,
        }
    }

    // ---------------------------------------------------------------- evaluation

    /// All algebraic outputs from the state `x` (pure).
    fn eval(&self, x: &[f64], en: &Enabled) -> Signals {
        let lay = self.lay;
        let env = &self.env;
        let mut s = Signals::default();
        if en.fcs_lgs {
            let mut p = 0.0;
            for (k, a) in self.fcs.iter().enumerate() {
                let o = lay.fcs + k * lay.nf;
                p += a.power(
                    self.levels.fcs,
                    &x[o..o + lay.nf],
                    self.fcs_cmd(k),
                    env.q_pa,
                );
            }
            s.p_const[ch::FCS] = p;
            let mut p = 0.0;
            for (k, a) in self.lgs.iter().enumerate() {
                let o = lay.lgs + k * lay.nl;
                p += if self.gear_locked[k] {
                    a.standby_w
                } else {
                    a.power(self.levels.lgs, &x[o..o + lay.nl], env.lgs_cmd, env.q_pa)
                };
            }
            s.p_const[ch::LGS] = p;
        }
        // IPS heater conductances at full supply (the SSPC fraction is applied on the bus side)
        let g_ips = self.ips.conductances(&x[lay.ips..], &[1.0; 4]);
        s.g_unit[ch::IPS_PARTING..=ch::IPS_ZONE3].copy_from_slice(&g_ips);
        // other loads
        if en.other {
            let u = self.other_u();
            let y = match self.levels.other {
                Level::Level1 => [1.0; 4],
                Level::Level2 => {
                    let e = other::energisation(Level::Level2, &x[lay.other..], &u);
                    // the lag acts on the energisation u^2: divide it back out of the bus-side fraction
                    let r = |k: usize| {
                        if u[k] > 0.0 {
                            e[k] / (u[k] * u[k])
                        } else {
                            0.0
                        }
                    };
                    [r(0), r(1), r(2), e[3]]
                }
            };
            let (g, p_av) = other::zip(&y, self.v_ref);
            s.g_unit[ch::EQUIP_FURN] = g[0];
            s.g_unit[ch::INT_LIGHTS] = g[1];
            s.g_unit[ch::IFE] = g[2];
            s.p_const[ch::AVIONICS] = p_av;
        }
        // cabin controller -> ECS
        let ne = Ecs::nx(self.levels.ecs);
        let xe = &x[lay.ecs..lay.ecs + ne];
        s.cab = self.cabin.output(&x[lay.cabin..], env.t_ref_k);
        let m_meas = self.ecs.output(xe, env.t_rec_k, env.t_ref_k).flow_kg_s;
        s.t_target_k = if en.cabin {
            Cabin::target_k(&s.cab, m_meas)
        } else {
            env.t_ref_k
        };
        s.ecs = self.ecs.output(xe, env.t_rec_k, s.t_target_k);
        s.p_const[ch::ECS] = s.ecs.power_w;
        // x 1.0 for a healthy load: exact, the healthy trace is unchanged bit for bit.
        for k in 0..N_CHANNELS {
            let f = self.dist.load_scale[k].max(0.0);
            s.g_unit[k] *= f;
            s.p_const[k] *= f;
        }
        let (g, p) = self.bus_totals(&s);
        s.bus = self.epgs.output(&x[lay.epgs..], g, p);
        s
    }

    #[inline]
    fn other_u(&self) -> [f64; 4] {
        [
            self.sspc[0].frac,
            self.sspc[1].frac,
            self.sspc[2].frac,
            self.sspc[ch::AVIONICS].frac,
        ]
    }

    #[inline]
    fn fcs_cmd(&self, k: usize) -> f64 {
        let a = &self.fcs[k];
        self.env.fcs_cmd[k].clamp(a.range.0, a.range.1)
    }

    /// ZIP totals at the SSPCs' actual fractions.
    #[inline]
    fn bus_totals(&self, s: &Signals) -> (f64, f64) {
        let mut g = 0.0;
        let mut p = 0.0;
        for k in 0..N_CHANNELS {
            let u = self.sspc[k].frac;
            g += u * u * s.g_unit[k];
            if u > 0.0 {
                p += s.p_const[k];
            }
        }
        (g, p)
    }

    /// Continuous derivatives of every state.
    fn derivs(&self, x: &[f64], s: &Signals, en: &Enabled, dx: &mut [f64]) {
        dx.fill(0.0);
        let lay = self.lay;
        if self.levels.epgs == Level::Level2 && en.epgs {
            let (g, p) = self.bus_totals(s);
            self.epgs.deriv(&x[lay.epgs..], g, p, &mut dx[lay.epgs..]);
        }
        if en.fcs_lgs {
            self.fcs_derivs(x, dx);
            self.lgs_derivs(x, dx);
        }
        if en.ips && self.levels.ips == Level::Level2 {
            let g = self.ips_g_actual(x);
            self.ips.deriv(
                &x[lay.ips..],
                &g,
                s.bus.v,
                self.env.t_rec_k,
                &mut dx[lay.ips..],
            );
        }
        if en.ecs || s.ecs.x > 0.0 {
            let ne = Ecs::nx(self.levels.ecs);
            self.ecs.deriv(
                &x[lay.ecs..lay.ecs + ne],
                self.env.t_rec_k,
                s.t_target_k,
                &mut dx[lay.ecs..lay.ecs + ne],
            );
        }
        if en.cabin {
            let ci = self.cabin_in_from(s);
            self.cabin.deriv(&x[lay.cabin..], &ci, &mut dx[lay.cabin..]);
        }
        if en.other && self.levels.other == Level::Level2 {
            other::deriv(&x[lay.other..], &self.other_u(), &mut dx[lay.other..]);
        }
    }

    fn ips_g_actual(&self, x: &[f64]) -> [f64; 4] {
        let u = [
            self.sspc[3].frac,
            self.sspc[4].frac,
            self.sspc[5].frac,
            self.sspc[6].frac,
        ];
        self.ips.conductances(&x[self.lay.ips..], &u)
    }

    fn cabin_in_from(&self, s: &Signals) -> CabinIn {
        let v = s.bus.v;
        let mut pw = [0.0; N_CHANNELS];
        for k in [ch::EQUIP_FURN, ch::INT_LIGHTS, ch::IFE, ch::AVIONICS] {
            let u = self.sspc[k].frac;
            pw[k] = Epgs::channel_power_w(u, s.g_unit[k], s.p_const[k], v, self.v_ref);
        }
        self.cabin_inputs(&pw, s.ecs.flow_kg_s, s.ecs.t_out_k)
    }

    fn fcs_derivs(&self, x: &[f64], dx: &mut [f64]) {
        let lay = self.lay;
        for (k, a) in self.fcs.iter().enumerate() {
            let o = lay.fcs + k * lay.nf;
            a.deriv(
                self.levels.fcs,
                &x[o..o + lay.nf],
                self.fcs_cmd(k),
                self.env.q_pa,
                &mut dx[o..o + lay.nf],
            );
        }
    }

    fn lgs_derivs(&self, x: &[f64], dx: &mut [f64]) {
        let lay = self.lay;
        for (k, a) in self.lgs.iter().enumerate() {
            let o = lay.lgs + k * lay.nl;
            if self.gear_locked[k] {
                dx[o..o + lay.nl].fill(0.0);
            } else {
                a.deriv(
                    self.levels.lgs,
                    &x[o..o + lay.nl],
                    self.env.lgs_cmd,
                    self.env.q_pa,
                    &mut dx[o..o + lay.nl],
                );
            }
        }
    }

    // ---------------------------------------------------------------- frame

    /// Advances one 1 ms frame under `cmd`. Allocation-free.
    pub fn step_frame(&mut self, cmd: &Commands) {
        let t0 = self.t_s;
        let f = self.frame;
        let mid = f.is_multiple_of(MID_FRAMES);
        let slow = f.is_multiple_of(SLOW_FRAMES);
        let sample_env = !self.l1_only || mid;
        // Fast path (no model due this frame at Level 1): nothing changes but time, unless the
        // commands, the disturbances or the enabled set do.
        if !sample_env
            && !slow
            && !self.dist_changed
            && t0 < self.next_enable_s - 1e-9
            && *cmd == self.last_cmd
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
        }
        self.en = Enabled::at(&self.enable, t0);
        self.next_enable_s = self
            .enable
            .sequence()
            .into_iter()
            .filter(|te| *te > t0 + 1e-9)
            .fold(f64::INFINITY, f64::min);
        self.discrete(cmd, mid);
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
            self.ips.schedule(
                en.ips,
                self.mp.icing,
                self.env.t_rec_k,
                MID_FRAMES as f64 * FRAME_S,
            );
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
        if self.en.cabin && !self.cabin_enabled_once {
            self.cabin_enabled_once = true;
        }
    }

    fn fixed_frame(&mut self, mid: bool, slow: bool) {
        let en = self.en;
        let lay = self.lay;
        let mut dirty = mid || self.frame == 0;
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
                            p.env.t_rec_k,
                            &mut dx[p.lay.ips..],
                        );
                    },
                );
            }
            if en.ecs || self.sig.ecs.x > 0.0 {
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

    fn epgs_substeps(&mut self) {
        let h = FRAME_S / f64::from(EPGS_SUBSTEPS);
        let o = self.lay.epgs;
        let g_unit = self.sig.g_unit;
        let p_const = self.sig.p_const;
        let mut changed = false;
        let ramping = self
            .sspc
            .iter()
            .any(|s| s.frac != if s.trip.is_some() { 0.0 } else { s.cmd });
        // per-channel ZIP coefficients at the actual fractions: i_k = a_k v + b_k / v
        let mut a = [0.0; N_CHANNELS];
        let mut b = [0.0; N_CHANNELS];
        let mut thr = [0.0; N_CHANNELS];
        let coeffs =
            |sspc: &[Sspc; N_CHANNELS], a: &mut [f64; N_CHANNELS], b: &mut [f64; N_CHANNELS]| {
                let (mut g, mut p) = (0.0, 0.0);
                for k in 0..N_CHANNELS {
                    let u = sspc[k].frac;
                    a[k] = u * u * g_unit[k];
                    b[k] = if u > 0.0 { p_const[k] } else { 0.0 };
                    g += a[k];
                    p += b[k];
                }
                (g, p)
            };
        for k in 0..N_CHANNELS {
            thr[k] = crate::models::sspc::INSTANT_PU * self.sspc[k].rating_a;
        }
        let (mut g, mut p) = coeffs(&self.sspc, &mut a, &mut b);
        let mut xs = [self.x[o], self.x[o + 1], self.x[o + 2]];
        let on = self.en.epgs;
        for _ in 0..EPGS_SUBSTEPS {
            if ramping {
                for s in self.sspc.iter_mut() {
                    changed |= s.ramp(h);
                }
                (g, p) = coeffs(&self.sspc, &mut a, &mut b);
            }
            if on {
                let mut k1 = [0.0; 3];
                let mut k2 = [0.0; 3];
                self.epgs.deriv(&xs, g, p, &mut k1);
                let xm = [xs[0] + h * k1[0], xs[1] + h * k1[1], xs[2] + h * k1[2]];
                self.epgs.deriv(&xm, g, p, &mut k2);
                for i in 0..3 {
                    xs[i] += 0.5 * h * (k1[i] + k2[i]);
                }
            }
            // instantaneous trip: checked every sub-step (100 us)
            // Constant-power loads turn resistive below half voltage (Epgs::load_current):
            // a collapsed bus (generator off line) draws no phantom current.
            let v = xs[1].max(1.0);
            for k in 0..N_CHANNELS {
                let ik = a[k] * v + Epgs::cp_current_a(v, b[k], self.v_ref);
                if ik > thr[k] || self.sspc[k].over_s > 0.0 {
                    changed |= self.sspc[k].protect(ik, h);
                    (g, p) = coeffs(&self.sspc, &mut a, &mut b);
                }
            }
        }
        self.x[o..o + 3].copy_from_slice(&xs);
        // I2t: once per frame with the end-of-frame current
        let v = xs[1].max(1.0);
        for k in 0..N_CHANNELS {
            if a[k] > 0.0 || b[k] > 0.0 {
                let ik = a[k] * v + Epgs::cp_current_a(v, b[k], self.v_ref);
                changed |= self.sspc[k].protect_i2t(ik, FRAME_S);
            }
        }
        if changed {
            self.sig = self.eval(&self.x, &self.en);
        } else {
            self.sig.bus = self.epgs.output(&self.x[o..], g, p);
        }
    }

    fn protect_frame(&mut self, dt_s: f64) {
        let v = self.sig.bus.v.max(1.0);
        let mut tripped = false;
        for k in 0..N_CHANNELS {
            let u = self.sspc[k].frac;
            if u == 0.0 {
                continue;
            }
            let pk =
                Epgs::channel_power_w(u, self.sig.g_unit[k], self.sig.p_const[k], v, self.v_ref);
            tripped |= self.sspc[k].protect(pk / v, dt_s);
        }
        if tripped {
            self.sig = self.eval(&self.x, &self.en);
        }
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

    #[inline]
    fn account_energy(&mut self) {
        let b = &self.sig.bus;
        let load_w = self.last_load_w;
        self.ledger.shaft_j += b.shaft_w * FRAME_S;
        self.ledger.loads_j += load_w * FRAME_S;
        self.ledger.losses_j += b.loss_w * FRAME_S;
    }

    fn refresh(&mut self) {
        self.sig = self.eval(&self.x, &self.en);
        self.update_measurements();
    }

    fn update_measurements(&mut self) {
        self.meas_version += 1;
        let s = &self.sig;
        let v = s.bus.v;
        let m = &mut self.meas;
        m.gen_voltage_v = self.sensors.voltage_v(v);
        m.gen_current_a = self.sensors.current_a(usize::MAX, s.bus.i);
        m.gen_available = self.epgs.online && self.en.epgs && (250.0..=280.0).contains(&v);
        m.gen_current_limit = s.bus.limiting;
        m.gen_tripped = self.online_healthy && !self.epgs.online;
        m.gen_derated = self.dist.gen_rating_fraction < 1.0;
        let mut total = 0.0;
        for k in 0..N_CHANNELS {
            let sp = &self.sspc[k];
            let u = sp.frac;
            let pw = Epgs::channel_power_w(u, s.g_unit[k], s.p_const[k], v, self.v_ref);
            total += pw;
            let c = &mut m.channels[k];
            c.power_kw = pw * 1e-3;
            c.current_a = self.sensors.current_a(k, pw / v.max(1.0));
            c.voltage_v = self.sensors.voltage_v(u * v);
            c.state = if self.dist.sspc_open[k] {
                crate::ports::SspcState::FailOpen
            } else {
                sp.state()
            };
            c.supply_fraction = u;
        }
        self.last_load_w = total;
        m.epgs_loss_kw = s.bus.loss_w * 1e-3;
        m.total_power_kw = (total + s.bus.loss_w) * 1e-3;
        let e = &mut m.ecs;
        e.actual_mode = self.ecs.mode;
        e.power_kw = m.channels[ch::ECS].power_kw;
        e.stall_margin = ecs::stall_margin(s.ecs.x);
        e.stall_margin_low = self.en.ecs && e.stall_margin < ecs::MARGIN_FLAG;
        e.outlet_mass_flow_kg_s = s.ecs.flow_kg_s;
        e.outlet_temp_c = s.ecs.t_out_k - 273.15;
        e.target_temp_c = s.t_target_k - 273.15;
        m.ips.active_zones = self.ips.active_zones();
        m.ips.icing = self.ips.icing > 0;
        m.ips.icing_level = self.mp.icing;
        m.ips.power_kw = (ch::IPS_PARTING..=ch::IPS_ZONE3)
            .map(|k| m.channels[k].power_kw)
            .sum();
        m.cabin.cabin_temp_c = s.cab.cabin_k - 273.15;
        m.cabin.cockpit_temp_c = s.cab.cockpit_k - 273.15;
        m.cabin.temp_ref_c = self.env.t_ref_k - 273.15;
        m.cabin.pressure_mbar = s.cab.p_pa * 1e-2;
        m.cabin.pressure_setpoint_mbar = (self.env.p_amb_pa + cabin::DP_SET_PA) * 1e-2;
        m.flight.altitude_m = self.mp.altitude_m;
        m.flight.tas_mps = self.mp.tas_mps;
        m.flight.oat_k = self.mp.oat_k;
        m.flight.phase = crate::ports::FlightPhase::from_code(self.mp.phase);
        m.flight.gear_down_cmd = self.mp.gear_down;
    }

    // ---------------------------------------------------------------- access

    /// Measurements at the end of the last frame.
    #[inline]
    pub fn measurements(&self) -> &Measurements {
        &self.meas
    }

    /// The physical faults in force.
    pub fn disturbances(&self) -> &Disturbances {
        &self.dist
    }

    /// Sets the physical faults from the next frame on (fault insertion).
    /// Taking the generator off line resets its voltage regulator (the GCU
    /// de-excites); bringing it back re-excites it from that reset state.
    pub fn set_disturbances(&mut self, d: &Disturbances) {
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
            0.5 * epgs::L_H * self.x[o] * self.x[o]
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

    /// Per-system power breakdown now, kW.
    pub fn breakdown(&self) -> Breakdown {
        let c = &self.meas.channels;
        Breakdown {
            equip_kw: c[ch::EQUIP_FURN].power_kw,
            lights_kw: c[ch::INT_LIGHTS].power_kw,
            ife_kw: c[ch::IFE].power_kw,
            ips_kw: self.meas.ips.power_kw,
            ecs_kw: c[ch::ECS].power_kw,
            epgs_loss_kw: self.meas.epgs_loss_kw,
            fcs_kw: c[ch::FCS].power_kw,
            lgs_kw: c[ch::LGS].power_kw,
            avionics_kw: c[ch::AVIONICS].power_kw,
        }
    }

    // ---------------------------------------------------------------- trim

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
        self.cabin_enabled_once = true;
        for s in self.sspc.iter_mut() {
            s.command(1.0);
            s.frac = 1.0;
        }
        self.ecs.enabled = true;
        self.ecs.mode = 0;
        self.ips
            .schedule(true, self.mp.icing, self.env.t_rec_k, 0.0);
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
            self.x[lay.epgs + 2] = v + (epgs::R_S_OHM + epgs::R_C_OHM) * i;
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

    fn is_frozen(&self, i: usize) -> bool {
        let lay = self.lay;
        if i >= lay.lgs && i < lay.lgs + lay.nl * N_LGS {
            return self.gear_locked[(i - lay.lgs) / lay.nl];
        }
        if self.levels.ips == Level::Level2 && i >= lay.ips && i < lay.ips + 4 {
            return false;
        }
        false
    }
}

/// Per-system power, kW.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Breakdown {
    /// Equipment / furnishing.
    pub equip_kw: f64,
    /// Internal lights.
    pub lights_kw: f64,
    /// Entertainment.
    pub ife_kw: f64,
    /// IPS (all four channels).
    pub ips_kw: f64,
    /// ECS.
    pub ecs_kw: f64,
    /// EPGS internal loss.
    pub epgs_loss_kw: f64,
    /// FCS.
    pub fcs_kw: f64,
    /// LGS.
    pub lgs_kw: f64,
    /// Avionics and external lights.
    pub avionics_kw: f64,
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
