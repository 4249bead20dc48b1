//! The figures of a run, accumulated every plant frame over the test phase (so a
//! peak between two trace rows is not missed), and the cabin deviations against the
//! no-EMS baseline of the same scenario.

use plant_emulator::ports::{Commands, Measurements};

/// Channel indices of the critical loads (docs/channels.md): ECS, FCS, LGS, avionics.
pub const CRITICAL: [usize; 4] = [7, 8, 9, 10];

/// Per-frame accumulator of the test-phase figures.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameStats {
    test_start_s: f64,
    threshold_kw: f64,
    frames: u64,
    sum_kw: f64,
    /// Highest total power in the test phase, kW.
    pub peak_power_kw: f64,
    /// Time of `peak_power_kw`, s.
    pub peak_time_s: f64,
    /// First time the total power exceeded the threshold, s.
    pub first_threshold_crossing_s: Option<f64>,
    /// Frames above the threshold.
    pub frames_above_threshold: u64,
    /// Times a critical channel's supply fell below full while the generator was on.
    pub critical_loads_shed: u32,
    /// Changes of a sheddable channel's commanded supply, per channel.
    pub sspc_switchings: [u32; 7],
    /// Changes of the commanded ECS mode.
    pub ecs_mode_changes: u32,
    /// Lowest ECS power in the test phase, kW.
    pub ecs_power_min_kw: f64,
    /// Lowest and highest generator voltage in the test phase, V.
    pub gen_voltage_range_v: (f64, f64),
    /// The bus against MIL-STD-704F's 270 VDC steady-state limits.
    pub envelope: Envelope,
    prev_cmd: Option<Commands>,
    critical_low: [bool; 4],
}

/// Excursions of the bus voltage out of MIL-STD-704F's 270 VDC steady-state bands
/// (normal 250-280 V, abnormal 240-290 V: `plant_io::BUS_NORMAL_V`, `BUS_ABNORMAL_V`),
/// frame by frame over the test phase.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Envelope {
    /// Times the voltage left the normal band.
    pub excursions: u32,
    /// Frames outside the normal band.
    pub frames_outside_normal: u64,
    /// Frames outside the abnormal band too.
    pub frames_outside_abnormal: u64,
    /// Longest single excursion out of the normal band, frames.
    pub longest_frames: u64,
    /// Start of the first excursion, s.
    pub first_at_s: Option<f64>,
    current: u64,
}

impl Envelope {
    fn add(&mut self, t_s: f64, v: f64) {
        let (n, a) = (
            crate::plant_io::BUS_NORMAL_V,
            crate::plant_io::BUS_ABNORMAL_V,
        );
        if (n.0..=n.1).contains(&v) {
            self.current = 0;
            return;
        }
        if self.current == 0 {
            self.excursions += 1;
            self.first_at_s.get_or_insert(t_s);
        }
        self.current += 1;
        self.longest_frames = self.longest_frames.max(self.current);
        self.frames_outside_normal += 1;
        if !(a.0..=a.1).contains(&v) {
            self.frames_outside_abnormal += 1;
        }
    }

    /// As JSON (durations in ms of 1 ms frames).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "normal_v": crate::plant_io::BUS_NORMAL_V,
            "abnormal_v": crate::plant_io::BUS_ABNORMAL_V,
            "excursions": self.excursions,
            "outside_normal_ms": self.frames_outside_normal,
            "outside_abnormal_ms": self.frames_outside_abnormal,
            "longest_ms": self.longest_frames,
            "first_at_s": self.first_at_s,
        })
    }
}

impl FrameStats {
    /// An empty accumulator for a test phase starting at `test_start_s`.
    pub fn new(test_start_s: f64, threshold_kw: f64) -> Self {
        Self {
            test_start_s,
            threshold_kw,
            frames: 0,
            sum_kw: 0.0,
            peak_power_kw: f64::NEG_INFINITY,
            peak_time_s: 0.0,
            first_threshold_crossing_s: None,
            frames_above_threshold: 0,
            critical_loads_shed: 0,
            sspc_switchings: [0; 7],
            ecs_mode_changes: 0,
            ecs_power_min_kw: f64::INFINITY,
            gen_voltage_range_v: (f64::INFINITY, f64::NEG_INFINITY),
            envelope: Envelope::default(),
            prev_cmd: None,
            critical_low: [false; 4],
        }
    }

    /// Adds the frame `m` with the commands `c` that the plant applies to it.
    pub fn add(&mut self, m: &Measurements, c: &Commands) {
        if m.t_s < self.test_start_s {
            self.prev_cmd = Some(*c);
            return;
        }
        self.frames += 1;
        let p = m.total_power_kw;
        self.sum_kw += p;
        if p > self.peak_power_kw {
            self.peak_power_kw = p;
            self.peak_time_s = m.t_s;
        }
        if p > self.threshold_kw {
            self.frames_above_threshold += 1;
            self.first_threshold_crossing_s.get_or_insert(m.t_s);
        }
        self.ecs_power_min_kw = self.ecs_power_min_kw.min(m.ecs.power_kw);
        let (lo, hi) = self.gen_voltage_range_v;
        self.gen_voltage_range_v = (lo.min(m.gen_voltage_v), hi.max(m.gen_voltage_v));
        self.envelope.add(m.t_s, m.gen_voltage_v);
        for (i, ch) in CRITICAL.iter().enumerate() {
            let low = m.gen_available && m.channels[*ch].supply_fraction < 0.999;
            if low && !self.critical_low[i] {
                self.critical_loads_shed += 1;
            }
            self.critical_low[i] = low;
        }
        if let Some(prev) = self.prev_cmd {
            for i in 0..7 {
                if (prev.supply_fraction[i] - c.supply_fraction[i]).abs() > 1e-9 {
                    self.sspc_switchings[i] += 1;
                }
            }
            if prev.ecs_mode != c.ecs_mode {
                self.ecs_mode_changes += 1;
            }
        }
        self.prev_cmd = Some(*c);
    }

    /// Mean total power over the test phase, kW.
    pub fn mean_power_kw(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.sum_kw / self.frames as f64
        }
    }

    /// Frames of the test phase seen.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// All SSPC command changes.
    pub fn total_switchings(&self) -> u32 {
        self.sspc_switchings.iter().sum()
    }
}

/// Largest |a - b| of two columns over the rows of two traces at the same times
/// (rows at or after `from_s`); `None` if the traces share no row.
pub fn max_deviation(a: &[Vec<f32>], b: &[Vec<f32>], col: usize, from_s: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (ra, rb) in a.iter().zip(b) {
        let t = f64::from(ra[0]);
        if t < from_s || (ra[0] - rb[0]).abs() > 1e-3 {
            continue;
        }
        let d = (f64::from(ra[col]) - f64::from(rb[col])).abs();
        best = Some(best.map_or(d, |x: f64| x.max(d)));
    }
    best
}

/// The accumulator's figures as JSON (names as in design.md where they exist).
pub fn stats_json(s: &FrameStats) -> serde_json::Value {
    serde_json::json!({
        "peak_power_kw": s.peak_power_kw,
        "peak_time_s": s.peak_time_s,
        "mean_power_kw": s.mean_power_kw(),
        "first_threshold_crossing_s": s.first_threshold_crossing_s,
        "frames_above_threshold": s.frames_above_threshold,
        "critical_loads_shed": s.critical_loads_shed,
        "sspc_switchings": s.total_switchings(),
        "sspc_switchings_per_channel": s.sspc_switchings,
        "ecs_mode_changes": s.ecs_mode_changes,
        "ecs_power_min_kw": s.ecs_power_min_kw,
        "gen_voltage_min_v": s.gen_voltage_range_v.0,
        "gen_voltage_max_v": s.gen_voltage_range_v.1,
        "bus_envelope": s.envelope.to_json(),
        "test_frames": s.frames(),
    })
}

#[cfg(test)]
mod envelope_tests {
    use super::Envelope;

    #[test]
    fn excursions_are_counted_with_their_length_and_band() {
        let mut e = Envelope::default();
        let v = [270.0, 249.0, 245.0, 230.0, 270.0, 285.0, 270.0];
        for (k, v) in v.iter().enumerate() {
            e.add(k as f64 * 1e-3, *v);
        }
        assert_eq!(e.excursions, 2);
        assert_eq!(e.frames_outside_normal, 4);
        assert_eq!(e.frames_outside_abnormal, 1);
        assert_eq!(e.longest_frames, 3);
        assert_eq!(e.first_at_s, Some(1e-3));
    }
}
