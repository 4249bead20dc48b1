//! Errors, one enum per operation. The iceoryx2 errors underneath are kept
//! as text (`reason`): no iceoryx2 type appears in this crate's API.

use core::time::Duration;

/// [`Rig::open`](crate::Rig::open) or the creation of a port failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenError {
    /// The instance or role name is empty, too long, or has characters other than `[A-Za-z0-9_-]`.
    #[error("invalid shm {what} name {name:?}: {reason}")]
    InvalidName {
        /// `"instance"` or `"role"`.
        what: &'static str,
        /// The name given.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// `/dev/shm` has less free space than the rig needs: iceoryx2 would be killed by SIGBUS
    /// when it touches the memory. In a container, start it with a larger `--shm-size`.
    #[error(
        "/dev/shm has {available_bytes} bytes free, the rig needs at least {required_bytes}; \
         enlarge it (docker: --shm-size=256m; or mount -o remount,size=256M /dev/shm)"
    )]
    DevShmTooSmall {
        /// Free bytes in `/dev/shm`.
        available_bytes: u64,
        /// What the rig asks for ([`RigOptions::min_dev_shm_bytes`](crate::RigOptions::min_dev_shm_bytes)).
        required_bytes: u64,
    },
    /// The iceoryx2 node of this process could not be created.
    #[error("cannot create iceoryx2 node {name:?}: {reason}")]
    Node {
        /// The node name.
        name: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A service could not be opened or created. Usually another process of the same instance
    /// was built with a different payload layout or QoS.
    #[error("cannot open shm service {service:?}: {reason}")]
    Service {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A port could not be created, e.g. a second publisher on a single-publisher channel
    /// (another plant already runs on this instance) or too many subscribers.
    #[error("cannot create {port} on shm service {service:?}: {reason}")]
    Port {
        /// The iceoryx2 service name.
        service: String,
        /// `"publisher"`, `"subscriber"`, `"notifier"` or `"listener"`.
        port: &'static str,
        /// The iceoryx2 error.
        reason: String,
    },
    /// Listing the nodes or removing the stale resources of a dead one failed.
    #[error("cannot clean up stale iceoryx2 resources: {reason}")]
    Cleanup {
        /// The iceoryx2 error.
        reason: String,
    },
}

/// [`Publisher::publish`](crate::Publisher::publish) failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PublishError {
    /// No sample could be loaned from the publisher's shared-memory pool.
    #[error("cannot loan a sample on {service:?}: {reason}")]
    Loan {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A subscriber's buffer of a no-drop channel (telemetry) stayed full for longer than
    /// [`RigOptions::backpressure_limit`](crate::RigOptions::backpressure_limit): the sample was
    /// not delivered to it (it was to every other subscriber).
    #[error("a subscriber of {service:?} did not read for {limit:?}: sample not delivered to it")]
    Undeliverable {
        /// The iceoryx2 service name.
        service: String,
        /// The backpressure limit that ran out.
        limit: Duration,
    },
    /// Like [`PublishError::Undeliverable`], and the reader turned out to be dead: a process of
    /// this rig instance died (its resources have been removed).
    #[error("peer died on {service:?}: {}", peers.join(", "))]
    PeerDied {
        /// The iceoryx2 service name.
        service: String,
        /// Node names of the dead peers.
        peers: Vec<String>,
    },
    /// Sending the sample failed.
    #[error("cannot send on {service:?}: {reason}")]
    Send {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// The sample was sent but the wake-up event for blocked receivers could not be.
    #[error("cannot notify the receivers of {service:?}: {reason}")]
    Notify {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
}

/// Receiving or waiting on a [`Subscriber`](crate::Subscriber) failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReceiveError {
    /// Taking a sample from the subscriber's buffer failed.
    #[error("cannot receive on {service:?}: {reason}")]
    Receive {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// The blocking wait on the channel's event failed.
    #[error("cannot wait on {service:?}: {reason}")]
    Wait {
        /// The iceoryx2 service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A signal (SIGINT, SIGTERM, ...) interrupted the wait.
    #[error("wait on {service:?} interrupted by a signal")]
    Interrupted {
        /// The iceoryx2 service name.
        service: String,
    },
    /// A process of this rig instance died (found dead by iceoryx2's node monitoring, or a
    /// notifier of this channel was reported dead). Its resources have been removed.
    #[error("peer died on {service:?}: {}", peers.join(", "))]
    PeerDied {
        /// The iceoryx2 service name.
        service: String,
        /// Node names of the dead peers (`aea-hil/<instance>/<role>`), or a description
        /// when only the dead-notifier event was seen.
        peers: Vec<String>,
    },
}

/// A step of the lock-step handshake failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LockstepError {
    /// The peers did not answer within the timeout (a frozen process, e.g. SIGSTOP, or one
    /// that never started). `step` is `None` while waiting for followers to join.
    #[error("lock-step timeout after {waited:?} at step {step:?}; waiting for node(s) {missing:?}")]
    Timeout {
        /// The step waited on.
        step: Option<u64>,
        /// How long it waited.
        waited: Duration,
        /// Follower node ids that had not answered (empty on the follower side).
        missing: Vec<u32>,
    },
    /// A process of this rig instance died.
    #[error("lock-step peer died: {}", peers.join(", "))]
    PeerDied {
        /// Node names of the dead peers, or a description.
        peers: Vec<String>,
    },
    /// A follower left the run (its [`LockstepFollower`](crate::LockstepFollower) was dropped).
    #[error("lock-step follower {node} left the run")]
    PeerLeft {
        /// The follower's node id.
        node: u32,
    },
    /// A message broke the protocol (an acknowledgement for a step not yet published, an
    /// unknown follower, a gap in the step numbers).
    #[error("lock-step protocol violation: {detail}")]
    Protocol {
        /// What was wrong.
        detail: String,
    },
    /// The follower asked for the next tick without acknowledging the current one.
    #[error("step {step} was not acknowledged before waiting for the next tick")]
    NotAcknowledged {
        /// The step that still needs its [`LockstepFollower::ack`](crate::LockstepFollower::ack).
        step: u64,
    },
    /// [`LockstepFollower::ack`](crate::LockstepFollower::ack) was called with no tick to answer.
    #[error("nothing to acknowledge: no tick received since the last ack")]
    NothingToAcknowledge,
    /// The run was already shut down.
    #[error("the lock-step run is already shut down")]
    ShutDown,
    /// Publishing a tick or an acknowledgement failed.
    #[error(transparent)]
    Publish(PublishError),
    /// Receiving a tick or an acknowledgement failed.
    #[error(transparent)]
    Receive(ReceiveError),
}

impl From<PublishError> for LockstepError {
    fn from(e: PublishError) -> Self {
        match e {
            PublishError::PeerDied { peers, .. } => LockstepError::PeerDied { peers },
            other => LockstepError::Publish(other),
        }
    }
}

impl From<ReceiveError> for LockstepError {
    fn from(e: ReceiveError) -> Self {
        match e {
            ReceiveError::PeerDied { peers, .. } => LockstepError::PeerDied { peers },
            other => LockstepError::Receive(other),
        }
    }
}
