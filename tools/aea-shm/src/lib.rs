//! iceoryx2 shared-memory services of the rig: what a real HIL rig carries on
//! wires and its back-plane.
//!
//! - the fast analog channel ([`AnalogSample`], plant -> EMS, every 1 ms frame),
//! - the lock-step clock ([`ClockTick`], plant -> followers) and its answers
//!   ([`StepAck`], followers -> plant), driven by [`LockstepLeader`] and
//!   [`LockstepFollower`],
//! - telemetry for the recorder ([`TelemetryRecord`], no drops).
//!
//! Every channel is a publish/subscribe service paired with an event service,
//! so receivers block instead of polling. Services are named after a rig
//! instance (`--shm NAME`), so rigs run side by side. A process that dies is
//! detected by iceoryx2's node monitoring and reported as
//! [`ReceiveError::PeerDied`] / [`LockstepError::PeerDied`]; its stale
//! resources are removed, and [`Rig::open`] removes those of earlier crashes.
//! No iceoryx2 type appears in this API. See `docs/shm.md`.
//!
//! ```no_run
//! use aea_shm::{AnalogSample, Rig};
//! use std::time::Duration;
//!
//! fn main() -> Result<(), Box<dyn std::error::Error>> {
//!     let plant = Rig::open("aea", "plant")?;
//!     let analog = plant.analog_publisher()?;
//!     let ems = Rig::open("aea", "ems")?;
//!     let mut samples = ems.analog_subscriber()?;
//!     analog.publish(&AnalogSample::zeroed(0, 0))?;
//!     let got = samples.recv_timeout(Duration::from_millis(100))?;
//!     assert_eq!(got.map(|s| s.step), Some(0));
//!     Ok(())
//! }
//! ```

mod channel;
mod error;
mod lockstep;
mod payload;
mod rig;

pub use channel::{ChannelQos, Overflow, Payload, Publisher, Subscriber};
pub use error::{LockstepError, OpenError, PublishError, ReceiveError};
pub use lockstep::{LockstepFollower, LockstepLeader, StepReport, Tick, node_ids};
pub use payload::{
    AnalogSample, ClockTick, LOAD_CHANNELS, StepAck, TELEMETRY_VALUES, TelemetryRecord,
};
pub use rig::{
    DEFAULT_INSTANCE, DeadNode, DevShmSpace, MAX_NAME_LEN, NAME_PREFIX, Rig, RigOptions,
    dev_shm_space, remove_stale_resources,
};

#[cfg(test)]
mod tests {
    #[test]
    fn handles_are_send() {
        fn is_send<T: Send>() {}
        is_send::<crate::Rig>();
        is_send::<crate::Publisher<crate::TelemetryRecord>>();
        is_send::<crate::Subscriber<crate::AnalogSample>>();
        is_send::<crate::LockstepLeader>();
        is_send::<crate::LockstepFollower>();
    }
}
