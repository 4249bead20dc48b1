//! What `aea plant` and `aea ems` share: the transport arguments, the run mode,
//! loading a scenario with exit-2 errors, and receiving the frames a node expects.

use crate::error::CliError;
use aea_can::{CanBackend, CanFrame};
use std::path::Path;
use std::time::{Duration, Instant};

/// How the processes of a rig advance.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Step together through the iceoryx2 clock handshake, as fast as they can.
    Lockstep,
    /// Wall-clock paced frames.
    Realtime,
}

impl Mode {
    /// The name in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Transport arguments of a rig process.
#[derive(clap::Args, Debug, Clone)]
pub struct TransportArgs {
    /// CAN backend: `socketcand://HOST:PORT/CHANNEL` or `socketcan:IFACE`.
    #[arg(long, default_value = "socketcand://127.0.0.1:29536/vcan0")]
    pub can: String,
    /// iceoryx2 rig instance name (services are named after it).
    #[arg(long, default_value = aea_shm::DEFAULT_INSTANCE)]
    pub shm: String,
    /// How the rig advances.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    pub mode: Mode,
}

/// Loads a scenario; any problem is bad input (exit 2) naming file and field.
pub fn load_scenario(path: &Path) -> Result<plant_emulator::scenario::Scenario, CliError> {
    plant_emulator::scenario::Scenario::load(path).map_err(|e| CliError::bad_input(e.to_string()))
}

/// Opens the CAN backend; a bad URL is bad input, a refused connection a failure.
pub fn open_can(url: &str) -> Result<Box<dyn CanBackend>, CliError> {
    let parsed: aea_can::BackendUrl = url
        .parse()
        .map_err(|e| CliError::bad_input(format!("--can {url:?}: {e}")))?;
    parsed
        .open()
        .map_err(|e| CliError::Failed(anyhow::anyhow!("--can {url}: {e}")))
}

/// Receives frames into `on_frame` until every identifier in `expected` has arrived at
/// least once (or `timeout` passes). Returns the identifiers still missing.
pub fn receive_expected(
    bus: &mut dyn CanBackend,
    expected: &[u32],
    timeout: Duration,
    mut on_frame: impl FnMut(&CanFrame),
) -> Result<Vec<u32>, CliError> {
    let mut missing: Vec<u32> = expected.to_vec();
    let deadline = Instant::now() + timeout;
    while !missing.is_empty() {
        let now = Instant::now();
        if now >= deadline {
            break;
        }
        match bus
            .recv_timeout(deadline - now)
            .map_err(|e| CliError::Failed(anyhow::anyhow!("CAN receive: {e}")))?
        {
            Some(rx) => {
                let id = rx.frame.id().raw();
                missing.retain(|m| *m != id);
                on_frame(&rx.frame);
            }
            None => break,
        }
    }
    Ok(missing)
}

/// A frame's bus timestamp in microseconds since the UNIX epoch (0 before it), the
/// arrival time the E2E guards judge (the same stamp the recorder writes).
pub fn stamp_us(t: std::time::SystemTime) -> u64 {
    t.duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// Receives every frame already waiting, without blocking, with its bus timestamp (us).
pub fn drain_stamped(
    bus: &mut dyn CanBackend,
    mut on_frame: impl FnMut(&CanFrame, u64),
) -> Result<usize, CliError> {
    let mut n = 0;
    while let Some(rx) = bus
        .try_recv()
        .map_err(|e| CliError::Failed(anyhow::anyhow!("CAN receive: {e}")))?
    {
        on_frame(&rx.frame, stamp_us(rx.timestamp));
        n += 1;
    }
    Ok(n)
}

/// Sends a step's frames as one batch, failing on the first transport error.
pub fn send_all(bus: &mut dyn CanBackend, frames: &[CanFrame]) -> Result<(), CliError> {
    bus.send_batch(frames)
        .map_err(|e| CliError::Failed(anyhow::anyhow!("CAN send: {e}")))
}

/// Prints the ready line a parent process waits for (no fixed sleeps anywhere).
pub fn ready(who: &str, detail: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "aea {who}: ready {detail}");
    let _ = out.flush();
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_term(_sig: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// SIGTERM and SIGINT end a node's loop cleanly (its figures and files are written);
/// see [`stop_requested`].
pub fn install_stop_handler() {
    // SAFETY: `on_term` only stores to an atomic, which is async-signal-safe; the handler
    // is installed before the node's loop starts.
    unsafe {
        libc::signal(libc::SIGTERM, on_term as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_term as *const () as libc::sighandler_t);
    }
}

/// A SIGTERM or SIGINT arrived since [`install_stop_handler`].
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::SeqCst)
}
