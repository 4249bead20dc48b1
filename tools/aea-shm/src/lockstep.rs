//! The lock-step handshake: the plant (leader) publishes step `k`, every
//! follower (EMS board, recorder) works on it and acknowledges `k`, then the
//! leader advances. Deterministic: no sleeps, no wall-clock pacing; every wait
//! blocks on an iceoryx2 event with a timeout.
//!
//! ```text
//!  follower                       leader
//!  JOIN  ------------------------>          (repeated every join_retry until tick 0)
//!                                 wait_for_followers: all JOINs in
//!        <------------------------ tick 0
//!  work; ack 0 ------------------>
//!        <------------------------ tick 1   (only once every ack for 0 is in)
//!  ...
//!        <------------------------ tick SHUTDOWN (shutdown(), or ABORT when dropped)
//!  LEAVE ------------------------>          (when the follower is dropped)
//! ```

use core::time::Duration;
use std::time::Instant;

use crate::channel::{Publisher, Subscriber};
use crate::error::{LockstepError, OpenError};
use crate::payload::{ClockTick, StepAck};
use crate::rig::Rig;

/// Node ids of the followers of `aea run` (the `node` of a [`StepAck`]).
pub mod node_ids {
    /// The EMS board (firmware runner).
    pub const EMS: u32 = 1;
    /// The recorder.
    pub const RECORDER: u32 = 2;
}

/// Most followers a leader can wait for (the ack channel's publishers).
pub const MAX_FOLLOWERS: usize = 8;

/// What one completed step reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepReport {
    /// The step that every follower acknowledged.
    pub step: u64,
    /// The longest `compute_ns` a follower reported for it.
    pub max_compute_ns: u64,
}

/// Plant side of the lock-step handshake.
#[derive(Debug)]
pub struct LockstepLeader {
    clock: Publisher<ClockTick>,
    acks: Subscriber<StepAck>,
    followers: Vec<u32>,
    step_ns: u32,
    next_step: u64,
    started: bool,
    shut_down: bool,
    /// A step begun by `begin_step` and not yet ended.
    pending: Option<u64>,
}

impl LockstepLeader {
    /// A leader that waits for the followers with these node ids at every step. `step_ns` is
    /// the frame length announced in every tick (1 ms: `1_000_000`).
    pub fn new(rig: &Rig, followers: &[u32], step_ns: u32) -> Result<Self, OpenError> {
        // Subscribe to the acks first, so that no join is sent into the void once the clock exists.
        let acks = Subscriber::new(rig)?;
        let clock = Publisher::new(rig)?;
        let mut followers = followers.to_vec();
        followers.sort_unstable();
        followers.dedup();
        if followers.len() > MAX_FOLLOWERS {
            return Err(OpenError::Port {
                service: acks.service().to_owned(),
                port: "subscriber",
                reason: format!("more than {MAX_FOLLOWERS} followers"),
            });
        }
        Ok(Self {
            clock,
            acks,
            followers,
            step_ns,
            next_step: 0,
            started: false,
            shut_down: false,
            pending: None,
        })
    }

    /// The followers' node ids.
    pub fn followers(&self) -> &[u32] {
        &self.followers
    }

    /// The step the next [`LockstepLeader::step`] publishes.
    pub fn next_step(&self) -> u64 {
        self.next_step
    }

    /// Blocks until every follower has joined (sent its JOIN after subscribing to the clock),
    /// at most `timeout`. [`LockstepLeader::step`] calls it by itself before the first tick.
    pub fn wait_for_followers(&mut self, timeout: Duration) -> Result<(), LockstepError> {
        if self.started {
            return Ok(());
        }
        let start = Instant::now();
        let deadline = start + timeout;
        let mut joined = vec![false; self.followers.len()];
        while joined.iter().any(|j| !j) {
            match self.acks.recv_until(deadline)? {
                Some(ack) => {
                    let idx = self.index_of(ack.node)?;
                    if ack.flags & StepAck::FLAG_LEAVE != 0 {
                        return Err(LockstepError::PeerLeft { node: ack.node });
                    }
                    if ack.flags & StepAck::FLAG_JOIN != 0 {
                        joined[idx] = true;
                    }
                }
                None => {
                    return Err(LockstepError::Timeout {
                        step: None,
                        waited: start.elapsed(),
                        missing: self.missing(&joined),
                    });
                }
            }
        }
        // The followers subscribed before they joined: connect the clock to all of them.
        self.clock.update_connections()?;
        self.started = true;
        Ok(())
    }

    /// Publishes tick `k` (= [`LockstepLeader::next_step`]) at `sim_time_ns` and blocks until
    /// every follower has acknowledged `k`, at most `timeout` (for the acks; joining has its
    /// own `timeout` the first time). On success the leader advances to `k + 1`.
    /// The same as [`LockstepLeader::begin_step`] then [`LockstepLeader::end_step`].
    ///
    /// Errors: [`LockstepError::Timeout`] (names the silent followers),
    /// [`LockstepError::PeerDied`] (a process of the instance died; reported within about
    /// [`RigOptions::liveness_interval`](crate::RigOptions::liveness_interval)),
    /// [`LockstepError::PeerLeft`], [`LockstepError::Protocol`]. After an error the run
    /// cannot go on: call [`LockstepLeader::abort`] or drop the leader.
    pub fn step(
        &mut self,
        sim_time_ns: u64,
        timeout: Duration,
    ) -> Result<StepReport, LockstepError> {
        self.begin_step(sim_time_ns, timeout)?;
        self.end_step(timeout)
    }

    /// The first half of [`LockstepLeader::step`]: publishes tick `k` and returns `k`
    /// without waiting for the acknowledgements, so the leader can do the work that must
    /// follow the tick (the plant sends its CAN frames of step `k` after the tick, so that
    /// a bus recorder following the clock stamps them with `k`'s time). Blocks only for the
    /// followers to join, before the first tick, at most `timeout`.
    pub fn begin_step(
        &mut self,
        sim_time_ns: u64,
        timeout: Duration,
    ) -> Result<u64, LockstepError> {
        if self.shut_down {
            return Err(LockstepError::ShutDown);
        }
        if let Some(k) = self.pending {
            return Err(LockstepError::Protocol {
                detail: format!("step {k} was begun and not ended"),
            });
        }
        self.wait_for_followers(timeout)?;
        let k = self.next_step;
        self.clock.publish(&ClockTick {
            step: k,
            sim_time_ns,
            step_ns: self.step_ns,
            flags: 0,
        })?;
        self.pending = Some(k);
        Ok(k)
    }

    /// The second half of [`LockstepLeader::step`]: blocks until every follower has
    /// acknowledged the step published by [`LockstepLeader::begin_step`], at most `timeout`,
    /// then advances to the next step. Errors as [`LockstepLeader::step`].
    pub fn end_step(&mut self, timeout: Duration) -> Result<StepReport, LockstepError> {
        if self.shut_down {
            return Err(LockstepError::ShutDown);
        }
        let k = self.pending.take().ok_or_else(|| LockstepError::Protocol {
            detail: "end_step without begin_step".into(),
        })?;
        let start = Instant::now();
        let deadline = start + timeout;
        let mut acked = vec![false; self.followers.len()];
        let mut max_compute_ns = 0;
        while acked.iter().any(|a| !a) {
            match self.acks.recv_until(deadline)? {
                Some(ack) => {
                    let idx = self.index_of(ack.node)?;
                    if ack.flags & StepAck::FLAG_LEAVE != 0 {
                        return Err(LockstepError::PeerLeft { node: ack.node });
                    }
                    if ack.flags & StepAck::FLAG_JOIN != 0 {
                        // A join repeated before tick 0 reached the follower.
                        continue;
                    }
                    if ack.step == k {
                        acked[idx] = true;
                        max_compute_ns = max_compute_ns.max(ack.compute_ns);
                    } else if ack.step > k {
                        return Err(LockstepError::Protocol {
                            detail: format!(
                                "node {} acknowledged step {} while step {k} is current",
                                ack.node, ack.step
                            ),
                        });
                    }
                    // ack.step < k cannot happen (every ack is consumed in its step); ignore.
                }
                None => {
                    return Err(LockstepError::Timeout {
                        step: Some(k),
                        waited: start.elapsed(),
                        missing: self.missing(&acked),
                    });
                }
            }
        }
        self.next_step = k + 1;
        Ok(StepReport {
            step: k,
            max_compute_ns,
        })
    }

    /// Ends the run: publishes the shutdown tick (no acknowledgement expected). Followers'
    /// [`LockstepFollower::next_tick`] returns [`Tick::Shutdown`].
    pub fn shutdown(&mut self) -> Result<(), LockstepError> {
        self.finish(0)
    }

    /// Ends the run after an error: the shutdown tick with [`ClockTick::FLAG_ABORT`].
    /// Dropping a leader that was not shut down does this too.
    pub fn abort(&mut self) -> Result<(), LockstepError> {
        self.finish(ClockTick::FLAG_ABORT)
    }

    fn finish(&mut self, extra: u32) -> Result<(), LockstepError> {
        if self.shut_down {
            return Ok(());
        }
        self.shut_down = true;
        self.clock.update_connections()?;
        self.clock.publish(&ClockTick {
            step: self.next_step,
            sim_time_ns: 0,
            step_ns: self.step_ns,
            flags: ClockTick::FLAG_SHUTDOWN | extra,
        })?;
        Ok(())
    }

    fn index_of(&self, node: u32) -> Result<usize, LockstepError> {
        self.followers
            .binary_search(&node)
            .map_err(|_| LockstepError::Protocol {
                detail: format!(
                    "an ack came from node {node}, which is not a follower ({:?})",
                    self.followers
                ),
            })
    }

    fn missing(&self, done: &[bool]) -> Vec<u32> {
        self.followers
            .iter()
            .zip(done)
            .filter(|(_, d)| !**d)
            .map(|(f, _)| *f)
            .collect()
    }
}

impl Drop for LockstepLeader {
    fn drop(&mut self) {
        // Best effort: followers blocked on the clock learn at once that the run is over.
        let _ = self.abort();
    }
}

/// What a follower's wait for the clock returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tick {
    /// Work on this step, then [`LockstepFollower::ack`] it.
    Step(ClockTick),
    /// The run is over; `aborted` if the leader stopped because of an error.
    Shutdown {
        /// The leader ended the run after an error (or was dropped without a shutdown).
        aborted: bool,
    },
}

/// EMS / recorder side of the lock-step handshake.
#[derive(Debug)]
pub struct LockstepFollower {
    node: u32,
    clock: Subscriber<ClockTick>,
    acks: Publisher<StepAck>,
    join_retry: Duration,
    joined: bool,
    last_join: Option<Instant>,
    unacked: Option<u64>,
    last_step: Option<u64>,
    shut_down: bool,
}

impl LockstepFollower {
    /// A follower with node id `node` (see [`node_ids`]); the leader must list it.
    pub fn new(rig: &Rig, node: u32) -> Result<Self, OpenError> {
        // Subscribe to the clock before anything can announce us to the leader.
        let clock = Subscriber::new(rig)?;
        let acks = Publisher::new(rig)?;
        Ok(Self {
            node,
            clock,
            acks,
            join_retry: rig.options().join_retry,
            joined: false,
            last_join: None,
            unacked: None,
            last_step: None,
            shut_down: false,
        })
    }

    /// This follower's node id.
    pub fn node(&self) -> u32 {
        self.node
    }

    /// Blocks until the next tick arrives, at most `timeout`. Before the first tick it
    /// (re)sends its JOIN every [`RigOptions::join_retry`](crate::RigOptions::join_retry), so
    /// the leader may start before or after the follower.
    ///
    /// Errors: [`LockstepError::NotAcknowledged`] if the last tick was not acknowledged,
    /// [`LockstepError::Timeout`], [`LockstepError::PeerDied`] (the leader or another process
    /// of the instance died), [`LockstepError::Protocol`] (a gap in the steps),
    /// [`LockstepError::ShutDown`] after [`Tick::Shutdown`].
    pub fn next_tick(&mut self, timeout: Duration) -> Result<Tick, LockstepError> {
        if self.shut_down {
            return Err(LockstepError::ShutDown);
        }
        if let Some(step) = self.unacked {
            return Err(LockstepError::NotAcknowledged { step });
        }
        let start = Instant::now();
        let deadline = start + timeout;
        loop {
            let mut until = deadline;
            if !self.joined {
                let now = Instant::now();
                if self.last_join.is_none_or(|t| now - t >= self.join_retry) {
                    self.send(0, 0, StepAck::FLAG_JOIN)?;
                    self.last_join = Some(now);
                }
                until = until.min(now + self.join_retry);
            }
            match self.clock.recv_until(until)? {
                Some(tick) if tick.is_shutdown() => {
                    self.shut_down = true;
                    return Ok(Tick::Shutdown {
                        aborted: tick.flags & ClockTick::FLAG_ABORT != 0,
                    });
                }
                Some(tick) => {
                    if let Some(last) = self.last_step
                        && tick.step != last + 1
                    {
                        return Err(LockstepError::Protocol {
                            detail: format!("tick {} followed tick {last}", tick.step),
                        });
                    }
                    self.joined = true;
                    self.last_step = Some(tick.step);
                    self.unacked = Some(tick.step);
                    return Ok(Tick::Step(tick));
                }
                None if Instant::now() >= deadline => {
                    return Err(LockstepError::Timeout {
                        step: self.last_step.map(|s| s + 1),
                        waited: start.elapsed(),
                        missing: Vec::new(),
                    });
                }
                None => {}
            }
        }
    }

    /// Acknowledges the tick returned by the last [`LockstepFollower::next_tick`];
    /// `compute_ns` is the time the follower spent on it (informative). Does not block.
    pub fn ack(&mut self, compute_ns: u64) -> Result<(), LockstepError> {
        let step = self.unacked.ok_or(LockstepError::NothingToAcknowledge)?;
        self.send(step, compute_ns, 0)?;
        self.unacked = None;
        Ok(())
    }

    fn send(&self, step: u64, compute_ns: u64, flags: u32) -> Result<(), LockstepError> {
        self.acks.update_connections()?;
        self.acks.publish(&StepAck {
            step,
            compute_ns,
            node: self.node,
            flags,
        })?;
        Ok(())
    }
}

impl Drop for LockstepFollower {
    fn drop(&mut self) {
        if !self.shut_down {
            // Best effort: a leader waiting on us learns at once that we are gone.
            let _ = self.send(0, 0, StepAck::FLAG_LEAVE);
        }
    }
}
