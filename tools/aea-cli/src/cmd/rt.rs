//! What `aea plant` and `aea ems` share in `--mode realtime`: the real-time options,
//! the set-up of the loop (`aea-rt`), and the plant's reaction-time measurement.
//!
//! **Reaction time, measured on one clock.** The plant stamps (`CLOCK_MONOTONIC`) the
//! publication of every frame's analog sample (the iceoryx2 measurement channel). The
//! EMS runs its control task on board time = the newest analog sample's time, and every
//! batch of command frames it sends carries that board time implicitly: the batch of
//! board time `t` (a multiple of 10 ms) starts with `EMS_SspcCmdCab` and, every 20 ms,
//! ends with `EMS_Heartbeat`, whose `EmsUptime` is `t` (0.01 s resolution, exact for a
//! multiple of 20 ms); a batch without a heartbeat is the one 10 ms after the previous
//! batch. When the plant's loop takes the batch's command frame off the bus (once per
//! 1 ms frame, where the command takes effect), `reaction = receive - publish(t)`: the
//! measurement's way through shared memory, the EMS's wait for its next frame, its
//! compute, the CAN path through the hub (bus physics at the run's bit rate) and the
//! plant's own receive, all on the plant's clock, no cross-process clock assumption.
//! Batches whose commands shed (a supply fraction lowered, or the ECS sent to a lower
//! power mode) are also recorded on their own: the EMS's reaction, overload
//! measurement in -> shedding command out.

use aea_can::CanFrame;
use aea_rt::{LatencyHist, RtConfig, RtSetup};
use can_dbc::codec::Decoded;
use serde_json::{Value, json};

/// The real-time options of a rig process.
#[derive(clap::Args, Debug, Clone)]
pub struct RtArgs {
    /// `SCHED_FIFO` priority of the real-time loop (1..=99; 0: the normal scheduler).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub rt_priority: u8,
    /// Pin the real-time loop to this CPU (default: not pinned).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Do not lock memory (`mlockall`).
    #[arg(long)]
    pub no_mlock: bool,
    /// Catch-up bound of the late-frame policy, frames.
    #[arg(long, default_value_t = aea_rt::PeriodicConfig::DEFAULT_MAX_CATCHUP_FRAMES)]
    pub max_catchup: u64,
}

impl RtArgs {
    /// The OS requests of these options.
    pub fn config(&self) -> RtConfig {
        RtConfig {
            priority: (self.rt_priority > 0).then_some(self.rt_priority),
            cpu: self.cpu,
            lock_memory: !self.no_mlock,
        }
    }

    /// Applies the options to the calling thread; every refusal is a warning on stderr.
    pub fn apply(&self, who: &str) -> RtSetup {
        let s = aea_rt::os::apply(&self.config());
        for w in &s.warnings {
            eprintln!("aea {who}: warning: {w}");
        }
        eprintln!(
            "aea {who}: real time: SCHED_FIFO {}, CPU {}, memory locked {}",
            s.priority.map_or("off".to_string(), |p| p.to_string()),
            s.cpu.map_or("any".to_string(), |c| c.to_string()),
            s.memory_locked
        );
        s
    }

    /// The 1 ms frame loop with these options, for a loop set up as `setup`: pinned
    /// under `SCHED_FIFO`, it gets a stall witness on its CPU one priority above it
    /// (`aea_rt::witness`); otherwise a warning says compute is judged by CPU time alone.
    pub fn periodic(&self, who: &str, setup: &RtSetup) -> aea_rt::Periodic {
        let cfg = aea_rt::PeriodicConfig {
            max_catchup_frames: self.max_catchup.max(1),
            ..aea_rt::PeriodicConfig::every_ns(1_000_000)
        };
        // every_ns(1 ms) has a non-zero period and budget.
        let p = aea_rt::Periodic::new(cfg).expect("1 ms loop");
        match aea_rt::StallWitness::spawn(setup.cpu, setup.priority) {
            Ok(w) => p.with_witness(std::sync::Arc::new(w)),
            Err(e) => {
                eprintln!(
                    "aea {who}: warning: {e}; compute is judged by CPU time alone (a hypervisor's hold counts as compute)"
                );
                p
            }
        }
    }
}

/// Frames of the publication ring: stamps older than this (4 s) are not matched.
const RING: usize = 4096;

/// Board-time-identified command batches, matched against the plant's analog stamps.
pub struct ReactionTracker {
    published: Vec<(u64, u64)>,
    open: Option<Batch>,
    prev_board_ms: Option<u64>,
    supply_pct: [f64; 7],
    ecs_mode: f64,
    seen_commands: bool,
    /// Every batch, analog publish -> command received, ns.
    pub all: LatencyHist,
    /// Batches that shed, ns.
    pub shed: LatencyHist,
    /// Batches whose board time could not be identified or whose stamp was gone.
    pub unmatched: u64,
    /// The shedding batches: (board time s, reaction us), the first [`Self::EVENTS`].
    pub shed_events: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct Batch {
    recv_ns: u64,
    heartbeat_ms: Option<u64>,
    shed_recv_ns: Option<u64>,
}

const ID_CMD_CAB: u32 = 16;
const ID_CMD_IPS: u32 = 17;
const ID_ECS_CMD: u32 = 20;
const ID_HEARTBEAT: u32 = 80;
const CAB: [&str; 3] = ["EquipFurnSupply", "IntLightsSupply", "IfeSupply"];
const IPS: [&str; 4] = [
    "IpsPartingSupply",
    "IpsZone1Supply",
    "IpsZone2Supply",
    "IpsZone3Supply",
];

impl Default for ReactionTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl ReactionTracker {
    /// Shedding batches kept in [`Self::shed_events`].
    pub const EVENTS: usize = 256;

    /// An empty tracker (allocates its ring and event list once, here).
    pub fn new() -> Self {
        Self {
            published: vec![(u64::MAX, 0); RING],
            open: None,
            prev_board_ms: None,
            supply_pct: [100.0; 7],
            ecs_mode: 0.0,
            seen_commands: false,
            all: LatencyHist::new(),
            shed: LatencyHist::new(),
            unmatched: 0,
            shed_events: Vec::with_capacity(Self::EVENTS),
        }
    }

    /// The analog sample of frame `k` (board time `k` ms) was published at `ns`.
    #[inline]
    pub fn published(&mut self, k: u64, ns: u64) {
        self.published[(k as usize) % RING] = (k, ns);
    }

    /// A frame the plant took off the bus at `now_ns`.
    pub fn on_frame(&mut self, f: &CanFrame, now_ns: u64) {
        let id = f.id().raw();
        if !matches!(id, ID_CMD_CAB | ID_CMD_IPS | ID_ECS_CMD | ID_HEARTBEAT) {
            return;
        }
        let Ok(dec) = Decoded::new(id, f.data()) else {
            return;
        };
        if id == ID_CMD_CAB {
            self.close();
            self.open = Some(Batch {
                recv_ns: now_ns,
                heartbeat_ms: None,
                shed_recv_ns: None,
            });
        }
        let mut shed = false;
        match id {
            ID_CMD_CAB | ID_CMD_IPS => {
                let (names, base): (&[&str], usize) = if id == ID_CMD_CAB {
                    (&CAB, 0)
                } else {
                    (&IPS, 3)
                };
                for (i, n) in names.iter().enumerate() {
                    if let Some(v) = dec.phys(n) {
                        if self.seen_commands && v < self.supply_pct[base + i] - 0.25 {
                            shed = true;
                        }
                        self.supply_pct[base + i] = v;
                    }
                }
                self.seen_commands = true;
            }
            ID_ECS_CMD => {
                if let Some(v) = dec.phys("EcsModeCmd") {
                    // Higher mode number = lower power (FULL 0 .. MIN 4).
                    if self.seen_commands && v > self.ecs_mode {
                        shed = true;
                    }
                    self.ecs_mode = v;
                }
            }
            _ => {
                if let (Some(up), Some(b)) = (dec.phys("EmsUptime"), self.open.as_mut()) {
                    // A heartbeat's board time is a multiple of 20 ms.
                    b.heartbeat_ms = Some(((up * 50.0).round() as u64) * 20);
                }
            }
        }
        if shed
            && let Some(b) = self.open.as_mut()
            && b.shed_recv_ns.is_none()
        {
            b.shed_recv_ns = Some(now_ns);
        }
    }

    /// Closes the open batch (at the next batch's first frame, or at the end).
    pub fn close(&mut self) {
        let Some(b) = self.open.take() else {
            return;
        };
        let board_ms = match (b.heartbeat_ms, self.prev_board_ms) {
            (Some(t), _) => Some(t),
            (None, Some(p)) => Some(p + 10),
            (None, None) => None,
        };
        self.prev_board_ms = board_ms;
        let Some(t) = board_ms else {
            self.unmatched += 1;
            return;
        };
        let (k, pub_ns) = self.published[(t as usize) % RING];
        if k != t || b.recv_ns < pub_ns {
            self.unmatched += 1;
            return;
        }
        self.all.record_ns(b.recv_ns - pub_ns);
        if let Some(s) = b.shed_recv_ns {
            let ns = s.saturating_sub(pub_ns);
            self.shed.record_ns(ns);
            if self.shed_events.len() < Self::EVENTS {
                self.shed_events
                    .push((t as f64 / 1000.0, (ns as f64 / 100.0).round() / 10.0));
            }
        }
    }

    /// The figures as JSON (distributions in us, histograms in ns for merging).
    pub fn to_json(&self) -> Value {
        json!({
            "reaction_us": self.all.dist().to_json(),
            "reaction_shed_us": self.shed.dist().to_json(),
            "batches_unmatched": self.unmatched,
            "shed_events": self.shed_events.iter().map(|(t, us)| json!({"board_s": t, "us": us})).collect::<Vec<_>>(),
            "hist": {
                "reaction_ns": self.all.to_pairs(),
                "reaction_shed_ns": self.shed.to_pairs(),
            },
        })
    }
}

/// The report of a real-time loop: set-up, frame figures.
pub fn loop_json(setup: &RtSetup, p: &aea_rt::Periodic) -> Value {
    let mut v = p.stats().to_json();
    v["setup"] = setup.to_json();
    v["period_us"] = json!(p.config().period_ns / 1000);
    v["compute_budget_us"] = json!(p.config().compute_budget_ns / 1000);
    v["max_catchup_frames"] = json!(p.config().max_catchup_frames);
    v["stall_witness"] = match p.witness() {
        Some(w) => {
            let (cpu, priority) = w.placement();
            let (wakeups, cost_ns) = w.cost();
            json!({
                "wakeups": wakeups,
                "cpu_ms": cost_ns as f64 / 1e6,
                "cpu": cpu,
                "priority": priority,
                "period_us": aea_rt::witness::WITNESS_PERIOD_NS / 1000,
                "threshold_us": aea_rt::witness::STALL_THRESHOLD_NS / 1000,
                "stalls": w.stalls(),
            })
        }
        None => Value::Null,
    };
    v
}
