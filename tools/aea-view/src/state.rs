//! What the view knows about the rig, shared by its sources (the telemetry and the bus
//! threads) and its server: the newest trace rows, each node's health as seen on the bus,
//! the faults sent and their acknowledgements, and the view's own timing figures.
//!
//! Every access holds the one mutex for a few microseconds (a push or a copy); nothing in
//! here blocks on a client or on the rig.

use can_dbc::contract::{EcsMode, EmsState, FaultAckStatus, FaultApplier, FaultKind};
use plant_emulator::record::trace::{COLUMNS, N_COLUMNS, Row};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

/// Rows kept for a viewer that connects late (at 10 rows/s of a real-time run, 10 min).
pub const HISTORY_ROWS: usize = 6000;
/// Acknowledgements and sent faults kept.
pub const FAULTS_KEPT: usize = 64;
/// The window of the view's rate figures, s.
pub const RATE_WINDOW_S: f64 = 2.0;

/// The trace columns the page plots, by group: picked from the trace's own column names
/// (`plant_emulator::record::trace::COLUMNS`) by their unit suffix, so that a channel
/// added to the trace appears without a change here.
#[derive(Debug, Clone, Serialize)]
pub struct Layout {
    /// Every column sent, in the order of each row sent.
    pub columns: Vec<&'static str>,
    /// Total power, kW.
    pub power: Vec<&'static str>,
    /// Each load channel's power, kW.
    pub channel_power: Vec<&'static str>,
    /// Each load channel's supply voltage, V.
    pub channel_voltage: Vec<&'static str>,
    /// Cabin temperatures, degC.
    pub cabin_temp: Vec<&'static str>,
    /// Cabin pressure, mbar.
    pub cabin_pressure: Vec<&'static str>,
    /// ECS mode and flags (latest values shown as text).
    pub ecs: Vec<&'static str>,
}

impl Layout {
    /// The layout of the trace's columns.
    pub fn of_trace() -> Self {
        let pick = |f: &dyn Fn(&str) -> bool| -> Vec<&'static str> {
            COLUMNS.iter().copied().filter(|c| f(c)).collect()
        };
        let power = pick(&|c| c == "total_power_kw");
        let channel_power =
            pick(&|c| c.ends_with("_power_kw") && c != "total_power_kw" && c != "epgs_loss_kw");
        let channel_voltage = pick(&|c| c.ends_with("_voltage_v") && c != "gen_voltage_v");
        let cabin_temp = pick(&|c| {
            (c.starts_with("cabin_temp") || c.starts_with("cockpit_temp")) && c.ends_with("_c")
        });
        let cabin_pressure = pick(&|c| c == "cabin_pressure_mbar");
        let ecs = pick(&|c| {
            c.starts_with("ecs_mode")
                || c.starts_with("ecs_min_mode")
                || c == "ecs_stall_margin_low"
                || c == "ecs_cabin_temp_oor"
        });
        let mut columns = vec!["t_s"];
        for g in [
            &power,
            &channel_power,
            &channel_voltage,
            &cabin_temp,
            &cabin_pressure,
            &ecs,
        ] {
            columns.extend(g.iter().copied());
        }
        Self {
            columns,
            power,
            channel_power,
            channel_voltage,
            cabin_temp,
            cabin_pressure,
            ecs,
        }
    }

    /// The indices into a trace row of [`Layout::columns`].
    pub fn indices(&self) -> Vec<usize> {
        self.columns
            .iter()
            .filter_map(|c| COLUMNS.iter().position(|x| x == c))
            .collect()
    }
}

/// One node of the bus as the view sees it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NodeHealth {
    /// Frames received from it.
    pub frames: u64,
    /// Wall time since its last frame, ms (None: never heard).
    pub silent_ms: Option<f64>,
    /// Protected frames whose E2E check failed (wrong CRC, repeated, wrong sequence).
    pub e2e_errors: u64,
    /// Protected frames that arrived after lost ones (usable).
    pub e2e_lost: u64,
    #[serde(skip)]
    pub(crate) last: Option<Instant>,
}

/// The EMS's own status frames, decoded.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EmsHealth {
    /// `EMS_Heartbeat.EmsState`, by name.
    pub state: Option<&'static str>,
    /// `EMS_Heartbeat.EmsUptime`, s.
    pub uptime_s: Option<f64>,
    /// Wall time since the last heartbeat, ms.
    pub heartbeat_age_ms: Option<f64>,
    /// `EMS_Status` flags that are set (`EmsDegraded`, `Degraded*`, `EmsOverload`).
    pub flags: Vec<&'static str>,
    /// `EMS_Status.ShedChannels`.
    pub shed_channels: Option<f64>,
    /// `EMS_Status.EcsModeCmd`, by name.
    pub ecs_mode_cmd: Option<&'static str>,
    #[serde(skip)]
    pub(crate) heartbeat_at: Option<Instant>,
}

/// The ECS's status frame, decoded.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EcsHealth {
    /// `ECS_Status.EcsModeActual`, by name.
    pub mode: Option<&'static str>,
    /// `ECS_Status.EcsMinModeAllowed`, by name.
    pub min_mode_allowed: Option<&'static str>,
    /// `ECS_Status` flags that are set.
    pub flags: Vec<&'static str>,
}

/// One load channel as its SSPC card reports it on the bus (`LoadMeas_<Channel>`).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChannelMeas {
    /// The channel's name in the contract (`can_dbc::contract::Channel`), in its order.
    pub name: &'static str,
    /// Frames received.
    pub frames: u64,
    /// `Power`, kW.
    pub power_kw: f64,
    /// `Voltage`, V.
    pub voltage_v: f64,
    /// `Current`, A.
    pub current_a: f64,
}

/// A fault the view sent.
#[derive(Debug, Clone, Serialize)]
pub struct SentFault {
    /// `FaultSeq`.
    pub seq: u8,
    /// `FaultKind`, by name.
    pub kind: &'static str,
    /// `FaultTarget`.
    pub target: u8,
    /// `FaultParam`.
    pub param: u16,
    /// `FaultDuration`, s.
    pub duration_s: f64,
    /// Seconds since the view started.
    pub at_s: f64,
}

/// A `FIU_FaultAck` seen on the bus.
#[derive(Debug, Clone, Serialize)]
pub struct FaultAck {
    /// `FaultSeq`.
    pub seq: u8,
    /// `FaultKind`, by name (or the raw value).
    pub kind: String,
    /// `FaultAckStatus`, by name.
    pub status: String,
    /// `FaultApplier`, by name.
    pub applier: String,
    /// Seconds since the view started.
    pub at_s: f64,
}

impl FaultAck {
    /// Names the raw values of an ack through the contract's tables.
    pub fn named(seq: u8, kind: u8, status: u8, applier: u8, at_s: f64) -> Self {
        let name =
            |n: Option<&'static str>, raw: u8| n.map_or_else(|| format!("?{raw}"), str::to_string);
        Self {
            seq,
            kind: name(FaultKind::from_raw(kind).map(FaultKind::name), kind),
            status: name(
                FaultAckStatus::from_raw(status).map(FaultAckStatus::name),
                status,
            ),
            applier: name(
                FaultApplier::from_raw(applier).map(FaultApplier::name),
                applier,
            ),
            at_s,
        }
    }
}

/// The view's timing figures, measured by the view itself (wall clock of this process).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ViewTiming {
    /// Simulation time of the newest row, s.
    pub sim_s: Option<f64>,
    /// Simulated seconds per wall second over the last [`RATE_WINDOW_S`].
    pub realtime_factor: Option<f64>,
    /// Telemetry records received per wall second, same window.
    pub records_per_s: f64,
    /// Longest wall gap between two telemetry records in the window, ms.
    pub max_record_gap_ms: Option<f64>,
    /// CAN frames received per wall second, same window.
    pub can_frames_per_s: f64,
    /// Telemetry records received in all.
    pub records: u64,
    /// CAN frames received in all.
    pub can_frames: u64,
    /// Events the server sent, in all viewers.
    pub events_sent: u64,
    /// Events dropped for viewers that did not keep up.
    pub events_dropped: u64,
    /// Viewers connected now.
    pub viewers: usize,
}

/// The shared state.
pub struct LiveState {
    started: Instant,
    /// Rows with their sequence number (1, 2, ...).
    rows: VecDeque<(u64, Row)>,
    next_seq: u64,
    /// Wall instants and sim times of recent records.
    record_times: VecDeque<(Instant, f64)>,
    frame_times: VecDeque<Instant>,
    /// Health by node name (the DBC's senders).
    pub nodes: BTreeMap<&'static str, NodeHealth>,
    /// The EMS's status.
    pub ems: EmsHealth,
    /// The ECS's status.
    pub ecs: EcsHealth,
    /// Each load channel's `LoadMeas_*` frame, by channel name (the trace sums the IPS
    /// channels' power into one column; the bus has each).
    pub channels: Vec<ChannelMeas>,
    /// Faults sent by this view.
    pub sent: VecDeque<SentFault>,
    /// Acks seen on the bus.
    pub acks: VecDeque<FaultAck>,
    /// Timing figures.
    pub timing: ViewTiming,
    /// The bus thread's last error, if any.
    pub bus_error: Option<String>,
    /// The telemetry thread's last error, if any.
    pub telemetry_error: Option<String>,
}

impl Default for LiveState {
    fn default() -> Self {
        Self::new()
    }
}

impl LiveState {
    /// Empty.
    pub fn new() -> Self {
        Self {
            started: Instant::now(),
            rows: VecDeque::with_capacity(HISTORY_ROWS),
            next_seq: 1,
            record_times: VecDeque::new(),
            frame_times: VecDeque::new(),
            nodes: BTreeMap::new(),
            ems: EmsHealth::default(),
            ecs: EcsHealth::default(),
            channels: can_dbc::contract::Channel::ALL
                .iter()
                .map(|c| ChannelMeas {
                    name: c.name(),
                    ..ChannelMeas::default()
                })
                .collect(),
            sent: VecDeque::new(),
            acks: VecDeque::new(),
            timing: ViewTiming::default(),
            bus_error: None,
            telemetry_error: None,
        }
    }

    /// Seconds since the view started.
    pub fn now_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Takes one telemetry row.
    pub fn push_row(&mut self, values: &[f32], at: Instant) {
        let mut row = [f32::NAN; N_COLUMNS];
        for (d, s) in row.iter_mut().zip(values) {
            *d = *s;
        }
        if self.rows.len() == HISTORY_ROWS {
            self.rows.pop_front();
        }
        self.rows.push_back((self.next_seq, row));
        self.next_seq += 1;
        self.timing.records += 1;
        self.record_times.push_back((at, f64::from(row[0])));
    }

    /// Counts one CAN frame.
    pub fn count_frame(&mut self, at: Instant) {
        self.timing.can_frames += 1;
        self.frame_times.push_back(at);
    }

    /// Records a fault sent, keeping the newest [`FAULTS_KEPT`].
    pub fn push_sent(&mut self, f: SentFault) {
        if self.sent.len() == FAULTS_KEPT {
            self.sent.pop_front();
        }
        self.sent.push_back(f);
    }

    /// Records an ack, keeping the newest [`FAULTS_KEPT`].
    pub fn push_ack(&mut self, a: FaultAck) {
        if self.acks.len() == FAULTS_KEPT {
            self.acks.pop_front();
        }
        self.acks.push_back(a);
    }

    /// The sequence number of the newest row (0: none yet).
    pub fn last_seq(&self) -> u64 {
        self.next_seq - 1
    }

    /// The rows after `after_seq`, at most `max` of them evenly picked (the newest always
    /// included), as arrays of the layout's columns.
    pub fn rows_after(&self, after_seq: u64, idx: &[usize], max: usize) -> Vec<Vec<f32>> {
        let first = self.rows.partition_point(|(s, _)| *s <= after_seq);
        let n = self.rows.len() - first;
        if n == 0 || max == 0 {
            return Vec::new();
        }
        let step = n.div_ceil(max);
        // Counted back from the newest so that it is always sent.
        let mut out: Vec<Vec<f32>> = (0..n)
            .rev()
            .step_by(step)
            .map(|i| {
                let (_, r) = &self.rows[first + i];
                idx.iter().map(|&k| r[k]).collect()
            })
            .collect();
        out.reverse();
        out
    }

    /// Refreshes the rate figures and ages at `now`.
    pub fn refresh(&mut self, now: Instant) {
        let window = std::time::Duration::from_secs_f64(RATE_WINDOW_S);
        while self
            .record_times
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) > window)
        {
            self.record_times.pop_front();
        }
        while self
            .frame_times
            .front()
            .is_some_and(|t| now.duration_since(*t) > window)
        {
            self.frame_times.pop_front();
        }
        let t = &mut self.timing;
        t.sim_s = self.rows.back().map(|(_, r)| f64::from(r[0]));
        t.records_per_s = self.record_times.len() as f64 / RATE_WINDOW_S;
        t.can_frames_per_s = self.frame_times.len() as f64 / RATE_WINDOW_S;
        t.realtime_factor = match (self.record_times.front(), self.record_times.back()) {
            (Some((w0, s0)), Some((w1, s1))) if w1 > w0 => {
                Some((s1 - s0) / w1.duration_since(*w0).as_secs_f64())
            }
            _ => None,
        };
        t.max_record_gap_ms = self
            .record_times
            .iter()
            .zip(self.record_times.iter().skip(1))
            .map(|((a, _), (b, _))| b.duration_since(*a).as_secs_f64() * 1e3)
            .reduce(f64::max);
        for n in self.nodes.values_mut() {
            n.silent_ms = n.last.map(|l| now.duration_since(l).as_secs_f64() * 1e3);
        }
        self.ems.heartbeat_age_ms = self
            .ems
            .heartbeat_at
            .map(|l| now.duration_since(l).as_secs_f64() * 1e3);
    }
}

/// A raw ECS mode by name.
pub fn ecs_mode_name(raw: f64) -> Option<&'static str> {
    EcsMode::from_raw(raw as u8).map(EcsMode::name)
}

/// A raw EMS state by name.
pub fn ems_state_name(raw: f64) -> Option<&'static str> {
    EmsState::from_raw(raw as u8).map(EmsState::name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_finds_every_channel() {
        let l = Layout::of_trace();
        // 11 load channels, but the trace sums the four IPS channels' power into one.
        assert_eq!(l.channel_voltage.len(), 11, "{:?}", l.channel_voltage);
        assert!(l.channel_power.contains(&"ips_power_kw"));
        assert!(l.channel_power.contains(&"ecs_power_kw"));
        assert!(!l.channel_power.contains(&"total_power_kw"));
        assert_eq!(l.power, ["total_power_kw"]);
        assert!(l.cabin_temp.contains(&"cabin_temp_c"));
        assert_eq!(l.cabin_pressure, ["cabin_pressure_mbar"]);
        assert!(l.ecs.contains(&"ecs_mode") && l.ecs.contains(&"ecs_stall_margin_low"));
        assert_eq!(l.indices().len(), l.columns.len());
        assert_eq!(l.columns[0], "t_s");
    }

    #[test]
    fn ecs_modes_are_listed_by_raw_value() {
        // The page names the trace's numeric ECS modes by their index in EcsMode::ALL.
        for (i, m) in EcsMode::ALL.iter().enumerate() {
            assert_eq!(usize::from(m.raw()), i);
        }
        assert_eq!(ecs_mode_name(1.0), Some("ECO1"));
        assert_eq!(ems_state_name(2.0), Some("SHEDDING"));
    }

    #[test]
    fn rows_after_sends_the_newest_and_thins_the_rest() {
        let mut s = LiveState::new();
        let now = Instant::now();
        for i in 0..100 {
            s.push_row(&[i as f32, 2.0 * i as f32], now);
        }
        let idx = [0usize, 1];
        let all = s.rows_after(0, &idx, 1000);
        assert_eq!(all.len(), 100);
        let thin = s.rows_after(0, &idx, 10);
        assert_eq!(thin.len(), 10);
        assert_eq!(thin.last().map(|r| r[0]), Some(99.0));
        assert_eq!(s.rows_after(99, &idx, 10).len(), 1);
        assert!(s.rows_after(100, &idx, 10).is_empty());
        assert_eq!(s.last_seq(), 100);
    }

    #[test]
    fn history_is_bounded() {
        let mut s = LiveState::new();
        let now = Instant::now();
        for i in 0..(HISTORY_ROWS + 10) {
            s.push_row(&[i as f32], now);
        }
        assert_eq!(s.rows.len(), HISTORY_ROWS);
        for i in 0..(FAULTS_KEPT + 3) {
            s.push_ack(FaultAck::named(i as u8, 8, 0, 2, 0.0));
        }
        assert_eq!(s.acks.len(), FAULTS_KEPT);
        let a = s.acks.back().expect("ack");
        assert_eq!(
            (a.kind.as_str(), a.status.as_str(), a.applier.as_str()),
            ("GEN_FAIL", "ACCEPTED", "PLANT")
        );
    }

    #[test]
    fn rates_come_from_the_window() {
        let mut s = LiveState::new();
        let t0 = Instant::now();
        for i in 0..10 {
            s.push_row(
                &[0.1 * i as f32],
                t0 + std::time::Duration::from_millis(100 * i),
            );
        }
        s.refresh(t0 + std::time::Duration::from_millis(900));
        let rtf = s.timing.realtime_factor.expect("rtf");
        assert!((rtf - 1.0).abs() < 1e-3, "{rtf}");
        assert!((s.timing.max_record_gap_ms.expect("gap") - 100.0).abs() < 1e-6);
        assert_eq!(s.timing.records_per_s, 5.0);
    }
}
