//! Typed publish/subscribe channels, each paired with an iceoryx2 event
//! service of the same name so that a receiver blocks in the kernel instead
//! of polling: the publisher sends the sample, then notifies; the subscriber
//! takes what is there, and if nothing is, waits on its listener (which
//! drains every pending notification in one call, so a wait never spins).

use core::fmt::Debug;
use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo, SendError};
use iceoryx2::prelude::*;

use crate::error::{OpenError, PublishError, ReceiveError};
use crate::payload::{AnalogSample, ClockTick, StepAck, TelemetryRecord};
use crate::rig::{DeadNode, DeadView, Rig, Svc, find_dead_nodes, remove_stale_resources};

/// Event id sent after every sample.
const EVENT_SAMPLE: usize = 1;
/// Event id iceoryx2 sends to the listeners of a service when the node of one of its
/// notifiers is found dead and cleaned up.
const EVENT_NOTIFIER_DEAD: usize = 2;
/// Event id iceoryx2 sends when a notifier is created (a publisher appeared).
const EVENT_NOTIFIER_CREATED: usize = 3;
/// Largest event id used.
const EVENT_ID_MAX: usize = 7;
/// Notifiers and listeners per event service.
const EVENT_MAX_PORTS: usize = 16;

/// What a subscriber's buffer does when it is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overflow {
    /// The oldest unread sample is overwritten (latest-value channels: a slow reader loses
    /// old samples and never stalls the publisher).
    OverwriteOldest,
    /// The publisher retries until the subscriber has made room, for at most
    /// [`RigOptions::backpressure_limit`](crate::RigOptions::backpressure_limit); then
    /// [`PublishError::Undeliverable`]. Nothing is dropped silently.
    BlockPublisher,
}

/// The quality of service of a channel. Every process opens a channel with the same values
/// (they are constants of this crate; iceoryx2 refuses an opener with incompatible ones).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelQos {
    /// The channel's part of the service name, `aea-hil/<instance>/<channel>`.
    pub channel: &'static str,
    /// Publishers at most (1: a second plant on the same instance is refused).
    pub max_publishers: usize,
    /// Subscribers at most.
    pub max_subscribers: usize,
    /// Samples a subscriber's buffer holds.
    pub buffer: usize,
    /// Samples a late subscriber gets on connecting.
    pub history: usize,
    /// What a full buffer does.
    pub overflow: Overflow,
}

/// A payload that has a channel in shared memory. Implemented by the payloads of this crate
/// only ([`AnalogSample`], [`ClockTick`], [`StepAck`], [`TelemetryRecord`]).
pub trait Payload: sealed::Sealed + Copy + Debug + 'static {
    /// The channel's quality of service.
    const QOS: ChannelQos;
}

pub(crate) mod sealed {
    /// Keeps [`super::Payload`] to this crate and carries the iceoryx2 bound privately.
    pub trait Sealed: iceoryx2::prelude::ZeroCopySend {}
}

impl sealed::Sealed for AnalogSample {}
impl Payload for AnalogSample {
    /// Latest value: the EMS wants the newest sample; history 1 gives a late subscriber the
    /// current one at once.
    const QOS: ChannelQos = ChannelQos {
        channel: "analog",
        max_publishers: 1,
        max_subscribers: 8,
        buffer: 16,
        history: 1,
        overflow: Overflow::OverwriteOldest,
    };
}

impl sealed::Sealed for ClockTick {}
impl Payload for ClockTick {
    /// A follower has at most one tick unanswered (the leader waits for its ack) plus the
    /// shutdown tick, so a buffer of 4 never overflows for a follower; a passive observer
    /// that stops reading loses old ticks instead of stalling the plant.
    const QOS: ChannelQos = ChannelQos {
        channel: "clock",
        max_publishers: 1,
        max_subscribers: 8,
        buffer: 4,
        history: 0,
        overflow: Overflow::OverwriteOldest,
    };
}

impl sealed::Sealed for StepAck {}
impl Payload for StepAck {
    /// One publisher per follower; at most one ack per follower is outstanding, and 16 is
    /// twice the most followers, so nothing is ever overwritten.
    const QOS: ChannelQos = ChannelQos {
        channel: "ack",
        max_publishers: 8,
        max_subscribers: 2,
        buffer: 16,
        history: 0,
        overflow: Overflow::OverwriteOldest,
    };
}

impl sealed::Sealed for TelemetryRecord {}
impl Payload for TelemetryRecord {
    /// Must not drop: 256 records (256 ms of frames in real time) of buffer, and a full
    /// buffer blocks the plant (bounded) instead of losing a record.
    const QOS: ChannelQos = ChannelQos {
        channel: "telemetry",
        max_publishers: 1,
        max_subscribers: 4,
        buffer: 256,
        history: 0,
        overflow: Overflow::BlockPublisher,
    };
}

type PubSubFactory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Svc>;

fn open_services<T: Payload>(
    rig: &Rig,
) -> Result<(String, PubSubFactory<T>, EventFactory), OpenError> {
    let qos = T::QOS;
    let service = rig.service_name(qos.channel);
    let service_err = |e: String| OpenError::Service {
        service: service.clone(),
        reason: e,
    };
    let name = ServiceName::new(&service).map_err(|e| service_err(format!("{e:?}")))?;
    let pubsub = rig
        .node()
        .service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .subscriber_max_buffer_size(qos.buffer)
        .history_size(qos.history)
        .enable_safe_overflow(qos.overflow == Overflow::OverwriteOldest)
        .open_or_create()
        .map_err(|e| service_err(format!("publish-subscribe: {e:?}")))?;
    let event = rig
        .node()
        .service_builder(&name)
        .event()
        .max_notifiers(EVENT_MAX_PORTS)
        .max_listeners(EVENT_MAX_PORTS)
        .event_id_max_value(EVENT_ID_MAX)
        .notifier_dead_event(EventId::new(EVENT_NOTIFIER_DEAD))
        .notifier_created_event(EventId::new(EVENT_NOTIFIER_CREATED))
        .open_or_create()
        .map_err(|e| service_err(format!("event: {e:?}")))?;
    Ok((service, pubsub, event))
}

/// Sends payloads of type `T` on the rig's channel for `T`, waking blocked subscribers.
#[derive(Debug)]
pub struct Publisher<T: Payload> {
    service: String,
    peer_prefix: String,
    backpressure_limit: Duration,
    publisher: iceoryx2::port::publisher::Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
}

impl<T: Payload> Publisher<T> {
    pub(crate) fn new(rig: &Rig) -> Result<Self, OpenError> {
        let (service, pubsub, event) = open_services::<T>(rig)?;
        let port_err = |port, e: String| OpenError::Port {
            service: service.clone(),
            port,
            reason: e,
        };
        let limit = rig.options().backpressure_limit;
        let mut builder = pubsub.publisher_builder();
        if T::QOS.overflow == Overflow::BlockPublisher {
            builder = builder
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(move |info: &BackpressureInfo| {
                    if info.elapsed_time < limit {
                        BackpressureAction::Retry
                    } else {
                        BackpressureAction::DiscardDataAndFail
                    }
                });
        }
        let publisher = builder.create().map_err(|e| {
            let hint = if T::QOS.max_publishers == 1 {
                " (is another plant running on this --shm instance?)"
            } else {
                ""
            };
            port_err("publisher", format!("{e:?}{hint}"))
        })?;
        let notifier = event
            .notifier_builder()
            .default_event_id(EventId::new(EVENT_SAMPLE))
            .create()
            .map_err(|e| port_err("notifier", format!("{e:?}")))?;
        // Connect to the subscribers that exist already, so that the first sample reaches them.
        publisher
            .update_connections()
            .map_err(|e| port_err("publisher", format!("update_connections: {e:?}")))?;
        Ok(Self {
            service,
            peer_prefix: rig.peer_prefix(),
            backpressure_limit: limit,
            publisher,
            notifier,
        })
    }

    /// The iceoryx2 service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Connects to subscribers that appeared since the last send (every send does this too).
    pub fn update_connections(&self) -> Result<(), PublishError> {
        self.publisher
            .update_connections()
            .map_err(|e| PublishError::Send {
                service: self.service.clone(),
                reason: format!("update_connections: {e:?}"),
            })
    }

    /// Copies `value` into shared memory, delivers it to every subscriber and wakes those that
    /// block. Returns the number of subscribers it reached. Does not block, except on the
    /// telemetry channel when a subscriber's buffer is full (see [`Overflow::BlockPublisher`]).
    pub fn publish(&self, value: &T) -> Result<usize, PublishError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| PublishError::Loan {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })?;
        let sample = sample.write_payload(*value);
        let reached = match sample.send() {
            Ok(n) => n,
            Err(SendError::UnableToDeliver) => {
                // A reader that stopped reading may have died: say so if it did.
                if let Ok(dead) = remove_stale_resources(&self.peer_prefix)
                    && !dead.is_empty()
                {
                    return Err(PublishError::PeerDied {
                        service: self.service.clone(),
                        peers: dead.into_iter().map(DeadNode::describe).collect(),
                    });
                }
                return Err(PublishError::Undeliverable {
                    service: self.service.clone(),
                    limit: self.backpressure_limit,
                });
            }
            Err(e) => {
                return Err(PublishError::Send {
                    service: self.service.clone(),
                    reason: format!("{e:?}"),
                });
            }
        };
        self.notifier.notify().map_err(|e| PublishError::Notify {
            service: self.service.clone(),
            reason: format!("{e:?}"),
        })?;
        Ok(reached)
    }
}

/// Receives payloads of type `T` from the rig's channel for `T`.
///
/// The blocking calls wait on the channel's event (no polling). While they see no traffic
/// for [`RigOptions::liveness_interval`](crate::RigOptions::liveness_interval), they check
/// the processes of the rig instance and return [`ReceiveError::PeerDied`] if one died.
#[derive(Debug)]
pub struct Subscriber<T: Payload> {
    service: String,
    peer_prefix: String,
    liveness_interval: Duration,
    spin: Duration,
    subscriber: iceoryx2::port::subscriber::Subscriber<Svc, T, ()>,
    listener: Listener<Svc>,
    pubsub: PubSubFactory<T>,
    dead_notifier_seen: bool,
    /// Dead peers reported and not yet cleaned up (done on drop, after the report).
    pending_cleanup: Vec<DeadView>,
    /// Last time an event arrived or the peers were checked.
    last_activity: Instant,
}

impl<T: Payload> Subscriber<T> {
    pub(crate) fn new(rig: &Rig) -> Result<Self, OpenError> {
        let (service, pubsub, event) = open_services::<T>(rig)?;
        let port_err = |port, e: String| OpenError::Port {
            service: service.clone(),
            port,
            reason: e,
        };
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", format!("{e:?}")))?;
        let subscriber = pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| port_err("subscriber", format!("{e:?}")))?;
        Ok(Self {
            service,
            peer_prefix: rig.peer_prefix(),
            liveness_interval: rig.options().liveness_interval,
            spin: rig.options().spin_before_block,
            subscriber,
            listener,
            pubsub,
            dead_notifier_seen: false,
            pending_cleanup: Vec::new(),
            last_activity: Instant::now(),
        })
    }

    /// The iceoryx2 service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Number of publishers on the channel now.
    pub fn publishers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_publishers()
    }

    /// Blocks until the channel has a publisher and this subscriber is connected to it, at
    /// most `timeout`; `Ok(false)` on timeout.
    ///
    /// Until a subscriber is connected, a publisher can only fill the subscriber's buffer; once
    /// it is full, iceoryx2 drops further samples for that subscriber (so that a publisher never
    /// blocks on a subscriber that may never come). The telemetry channel's no-drop guarantee
    /// therefore starts here: the recorder calls this before it tells the plant it is ready
    /// (before it creates its [`LockstepFollower`](crate::LockstepFollower)).
    pub fn wait_for_publisher(&mut self, timeout: Duration) -> Result<bool, ReceiveError> {
        let deadline = Instant::now() + timeout;
        loop {
            self.subscriber
                .update_connections()
                .map_err(|e| ReceiveError::Receive {
                    service: self.service.clone(),
                    reason: format!("update_connections: {e:?}"),
                })?;
            if self.publishers() > 0 {
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            // Woken when a publisher's notifier is created; a liveness interval at most.
            // (A dead notifier seen here stays latched for the next receive.)
            self.wait_slice((deadline - now).min(self.liveness_interval))?;
        }
    }

    /// Takes the oldest unread sample, if there is one. Never blocks.
    pub fn try_recv(&self) -> Result<Option<T>, ReceiveError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(ReceiveError::Receive {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            }),
        }
    }

    /// Takes every unread sample, oldest first, and hands each to `f`. Returns how many.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, ReceiveError> {
        let mut n = 0;
        while let Some(v) = self.try_recv()? {
            f(v);
            n += 1;
        }
        Ok(n)
    }

    /// Takes the oldest unread sample, blocking until one arrives or `timeout` has passed
    /// (`Ok(None)`). A dead peer ends the wait with [`ReceiveError::PeerDied`] (samples that
    /// arrived before are returned first).
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, ReceiveError> {
        let deadline = Instant::now() + timeout;
        self.recv_until(deadline)
    }

    /// Takes the oldest unread sample, blocking until one arrives. A dead peer ends the wait
    /// with [`ReceiveError::PeerDied`].
    pub fn recv(&mut self) -> Result<T, ReceiveError> {
        loop {
            if let Some(v) = self.recv_timeout(Duration::from_secs(3600))? {
                return Ok(v);
            }
        }
    }

    /// [`Subscriber::recv_timeout`] with an absolute deadline.
    pub(crate) fn recv_until(&mut self, deadline: Instant) -> Result<Option<T>, ReceiveError> {
        if !self.spin.is_zero() {
            let spin_end = (Instant::now() + self.spin).min(deadline);
            while Instant::now() < spin_end {
                if let Some(v) = self.try_recv()? {
                    self.last_activity = Instant::now();
                    return Ok(Some(v));
                }
                core::hint::spin_loop();
            }
        }
        loop {
            if let Some(v) = self.try_recv()? {
                self.last_activity = Instant::now();
                return Ok(Some(v));
            }
            if self.dead_notifier_seen {
                self.dead_notifier_seen = false;
                let mut peers: Vec<String> = self.dead_peers()?;
                if peers.is_empty() {
                    peers.push(format!("a notifier of {}", self.service));
                }
                return Err(ReceiveError::PeerDied {
                    service: self.service.clone(),
                    peers,
                });
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let slice = (deadline - now).min(self.liveness_interval);
            if self.wait_slice(slice)? > 0 {
                self.last_activity = Instant::now();
            } else if self.last_activity.elapsed() >= self.liveness_interval {
                // A whole liveness interval without a sound: is anyone dead?
                self.last_activity = Instant::now();
                let peers = self.dead_peers()?;
                if !peers.is_empty() {
                    return Err(ReceiveError::PeerDied {
                        service: self.service.clone(),
                        peers,
                    });
                }
            }
        }
    }

    /// Blocks on the channel's event for at most `slice`, draining every pending notification;
    /// returns how many there were (0: the slice ran out).
    fn wait_slice(&mut self, slice: Duration) -> Result<u64, ReceiveError> {
        // iceoryx2 0.10's unix-datagram listener hands the timeout to SO_RCVTIMEO as a
        // timeval of whole microseconds: a slice under 1 us becomes {0, 0}, which the
        // kernel reads as "no timeout", and the wait blocks until the next notification,
        // forever if the notifier is gone (seen once as a hung `aea run` at the end of a
        // lock-step run). Round the slice up to whole microseconds, at least one.
        let slice = min_wait_slice(slice);
        let mut dead = false;
        let woken = self
            .listener
            .timed_wait(
                |activation| {
                    if activation.id == EventId::new(EVENT_NOTIFIER_DEAD) {
                        dead = true;
                    }
                },
                slice,
            )
            .map_err(|e| match e {
                ListenerWaitError::InterruptSignal => ReceiveError::Interrupted {
                    service: self.service.clone(),
                },
                e => ReceiveError::Wait {
                    service: self.service.clone(),
                    reason: format!("{e:?}"),
                },
            })?;
        self.dead_notifier_seen |= dead;
        Ok(woken)
    }

    /// The dead processes of this instance, reported at once; their cleanup (20-40 ms here)
    /// waits until this subscriber is dropped, so that the report is not delayed by it.
    fn dead_peers(&mut self) -> Result<Vec<String>, ReceiveError> {
        let dead = find_dead_nodes(&self.peer_prefix).map_err(|e| ReceiveError::Wait {
            service: self.service.clone(),
            reason: e.to_string(),
        })?;
        let mut names = Vec::with_capacity(dead.len());
        for (node, view) in dead {
            names.push(node.describe());
            self.pending_cleanup.push(view);
        }
        Ok(names)
    }
}

/// A listener wait of `slice`, rounded up to whole microseconds and at least 1 us (see
/// [`Subscriber::wait_slice`]).
fn min_wait_slice(slice: Duration) -> Duration {
    let micros = slice.as_nanos().div_ceil(1000).max(1);
    Duration::from_micros(u64::try_from(micros).unwrap_or(u64::MAX))
}

impl<T: Payload> Drop for Subscriber<T> {
    fn drop(&mut self) {
        for view in self.pending_cleanup.drain(..) {
            // Another process may be at it already; then it finishes the job.
            let _ = view.try_remove_stale_resources();
        }
    }
}
