//! The typed reports of the rig's processes: `plant.json` (`aea plant`), `ems.json`
//! (`aea ems`), `hub.json` (`aea hub --stats-json`). One struct each, serialised by the
//! writer and deserialised by the reader (`aea run`), so a renamed or missing field is a
//! compile error or one clear load error, never a silent gap.

use crate::HarnessError;
use plant_emulator::record::stats::TestFigures;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `aea plant` reports at the end of its run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantReport {
    /// Scenario name.
    pub scenario: String,
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// Simulated seconds run.
    pub sim_s: f64,
    /// Stopped by a signal before the end.
    pub stopped_early: bool,
    /// Wall-clock seconds of the loop.
    pub wall_s: f64,
    /// Simulated / wall time.
    pub realtime_factor: f64,
    /// CAN frames the plant's nodes sent.
    pub frames_sent: u64,
    /// Telemetry records published.
    pub telemetry_records: u64,
    /// EMS frames due in a lock-step exchange that did not arrive in time.
    pub ems_frames_missing: u64,
    /// Command frames applied by the plant's receivers.
    pub commands_accepted: u64,
    /// Command frames the plant's receivers refused (E2E or decoder).
    pub commands_rejected: u64,
    /// Times the SSPC heartbeat watchdog fell to the safe state.
    pub watchdog_trips: u64,
    /// Masquerade detections of the command receivers (`can_dbc::e2e::guard`): each
    /// latched its channel on the last good command for the quiet time.
    pub commands_masquerades_detected: u64,
    /// The test-phase figures of the one accumulator.
    pub figures: TestFigures,
    /// Residual of the trim (infinity norm of the derivatives), if trimmed.
    pub trim_residual: Option<f64>,
    /// The real-time loop's report (real time only).
    pub timing: Option<aea_rt::report::LoopReport>,
    /// The reaction measurement (real time only).
    pub reaction: Option<aea_rt::report::ReactionReport>,
}

/// What `aea ems` reports at the end of a real-time run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmsReport {
    /// Board time at the end, s.
    pub board_time_s: Option<f64>,
    /// Frames decoded into the firmware's inputs.
    pub frames_accepted: u64,
    /// Frames refused by E2E or the decoder.
    pub frames_rejected: u64,
    /// The real-time loop's report.
    pub timing: Option<aea_rt::report::LoopReport>,
}

/// Percentiles of a hub figure, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HubPercentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl From<&aea_can::hub::Percentiles> for HubPercentiles {
    fn from(p: &aea_can::hub::Percentiles) -> Self {
        Self {
            p50: p.p50_us,
            p99: p.p99_us,
            max: p.max_us,
        }
    }
}

/// One client of the hub.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HubClient {
    /// Session id.
    pub id: u64,
    /// Peer address.
    pub peer: String,
    /// Protocol mode at the end.
    pub mode: String,
    /// Frames from it.
    pub frames_from: u64,
    /// Frames to it.
    pub frames_to: u64,
    /// Frames dropped for it.
    pub drops: u64,
    /// Protocol errors.
    pub errors: u64,
    /// Cut off for not reading.
    pub cut_off: bool,
}

/// What `aea hub --stats-json` reports at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HubReport {
    /// Seconds up.
    pub uptime_s: f64,
    /// Bit rate of the bus physics, if on.
    pub bitrate: Option<u32>,
    /// Frames carried.
    pub frames: u64,
    /// Their data bytes.
    pub data_bytes: u64,
    /// Their worst-case bits on the wire.
    pub wire_bits: u64,
    /// Bus load, % (physics only).
    pub bus_load_pct: Option<f64>,
    /// Time frames waited for the bus, us.
    pub queue_delay_us: HubPercentiles,
    /// Socket read to delivery, us.
    pub hub_latency_us: HubPercentiles,
    /// Most frames pending at once.
    pub max_pending: usize,
    /// Frames a tap dropped.
    pub tap_drops: u64,
    /// Frames dropped for clients, all clients.
    pub client_drops: u64,
    /// Lines `--record` wrote.
    pub recorded_frames: Option<u64>,
    /// The first error of the recorder, if any.
    pub record_error: Option<String>,
    /// Fault insertion counters.
    pub faults: aea_can::hub::faults::FaultStats,
    /// Every client seen.
    pub clients: Vec<HubClient>,
}

impl HubReport {
    /// The report of a hub's final statistics and its recorder's count.
    pub fn new(s: &aea_can::hub::HubStats, recorded: Option<(u64, Option<String>)>) -> Self {
        let (recorded_frames, record_error) = match recorded {
            Some((n, e)) => (Some(n), e),
            None => (None, None),
        };
        Self {
            uptime_s: s.uptime.as_secs_f64(),
            bitrate: s.bitrate,
            frames: s.frames,
            data_bytes: s.data_bytes,
            wire_bits: s.wire_bits,
            bus_load_pct: s.bus_load_pct,
            queue_delay_us: (&s.queue_delay).into(),
            hub_latency_us: (&s.hub_latency).into(),
            max_pending: s.max_pending,
            tap_drops: s.tap_drops,
            client_drops: s.total_drops(),
            recorded_frames,
            record_error,
            faults: s.faults,
            clients: s
                .clients
                .iter()
                .map(|c| HubClient {
                    id: c.id,
                    peer: c.peer.clone(),
                    mode: c.mode.to_string(),
                    frames_from: c.frames_from,
                    frames_to: c.frames_to,
                    drops: c.drops,
                    errors: c.errors,
                    cut_off: c.cut_off,
                })
                .collect(),
        }
    }
}

/// Writes a report as pretty JSON (write then rename: a reader never sees half a file).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), HarnessError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| HarnessError::failed(format!("{}: {e}", path.display())))?;
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir)
            .map_err(|e| HarnessError::failed(format!("{}: {e}", dir.display())))?;
    }
    let tmp = path.with_extension("json.part");
    std::fs::write(&tmp, text + "\n")
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| HarnessError::failed(format!("{}: cannot write: {e}", path.display())))
}

/// Reads a report; a missing or unreadable file is one clear error naming it.
pub fn read_json<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T, HarnessError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| HarnessError::failed(format!("{what} {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        HarnessError::failed(format!(
            "{what} {}: not a valid report: {e}",
            path.display()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_or_broken_report_is_an_error_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("aea-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ems.json");
        let e = read_json::<EmsReport>(&p, "EMS report")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ems.json"), "{e}");
        std::fs::write(&p, r#"{"board_time_s": 1.0, "frames_accepted": 3}"#).unwrap();
        let e = read_json::<EmsReport>(&p, "EMS report")
            .unwrap_err()
            .to_string();
        assert!(e.contains("frames_rejected"), "{e}");
        let r = EmsReport {
            board_time_s: Some(1.0),
            frames_accepted: 3,
            frames_rejected: 0,
            timing: None,
        };
        write_json(&p, &r).unwrap();
        let back = read_json::<EmsReport>(&p, "EMS report").unwrap();
        assert_eq!(
            (
                back.board_time_s,
                back.frames_accepted,
                back.frames_rejected
            ),
            (Some(1.0), 3, 0)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
