//! The real-time loop of the rig's processes (`aea plant` and `aea ems` in
//! `--mode realtime`), the accounting of every frame, and the machine's own limit
//! measured by `cyclictest`.
//!
//! - [`os`]: the process set-up a real-time loop needs (`mlockall`, `SCHED_FIFO` at a
//!   configurable priority, one pinned CPU), each step with a clear warning and a
//!   fallback where the OS refuses it; the monotonic clock and an absolute sleep
//!   (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`).
//! - [`periodic`]: periodic frames on absolute deadlines, with the late-frame policy
//!   (catch up within a bound, beyond it skip and count).
//! - [`accounting`]: allocation-free per-frame figures in `hdrhistogram`s (wake-up
//!   lateness, compute time, overruns split by cause) and the `{p50, p99, p999, p9999,
//!   max}` distributions of `summary.json`.
//! - [`witness`]: a higher-priority thread on the loop's CPU that sees machine stalls,
//!   so that a hypervisor's hold is not blamed on compute.
//! - [`phases`]: wall-clock time per named phase of a frame.
//! - [`report`]: the typed timing reports, shared by writer and reader: one loop's
//!   ([`report::LoopReport`]), the reaction time's ([`report::ReactionReport`]) and the
//!   `timing` object of `summary.json` ([`report::TimingSummary::merge`]).
//! - [`cyclictest`]: runs Debian's `cyclictest` (package `rt-tests`) and parses its
//!   histogram into the same distribution.
//!
//! ```no_run
//! use aea_rt::{RtConfig, Periodic, PeriodicConfig};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let setup = aea_rt::os::apply(&RtConfig { priority: Some(80), cpu: Some(1), lock_memory: true });
//! for w in &setup.warnings {
//!     eprintln!("warning: {w}");
//! }
//! let mut frames = Periodic::new(PeriodicConfig::every_ns(1_000_000))?;
//! for _ in 0..1000 {
//!     let f = frames.wait();
//!     // ... the frame's work ...
//!     frames.end(&f);
//! }
//! let report = aea_rt::report::LoopReport::new("example", &setup, &frames, None);
//! println!("{}", serde_json::to_string(&report)?);
//! # Ok(())
//! # }
//! ```

pub mod accounting;
pub mod cyclictest;
pub mod os;
pub mod periodic;
pub mod phases;
pub mod report;
pub mod witness;

pub use accounting::{Dist, FrameStats, LatencyHist, OverrunCause, OverrunCounts};
pub use os::{RtConfig, RtSetup};
pub use periodic::{Frame, Periodic, PeriodicConfig, PeriodicCreateError};
pub use phases::Phases;
pub use witness::StallWitness;
