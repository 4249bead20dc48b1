//! A fixed-capacity log of the EMS's recent actions, oldest dropped first.
//!
//! ```
//! use ems_firmware::{Ems, EmsConfig, EmsInputs};
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let mut ems = Ems::new(EmsConfig::default())?;
//! ems.step(0, &EmsInputs::default());
//! for event in ems.events() {
//!     let _ = (event.time_us, event.kind);
//! }
//! # Ok(()) }
//! ```

use crate::channels::{EcsMode, SheddableChannel, SupplyFraction};
use crate::inputs::InputHealth;
use crate::outputs::InputGroup;

/// Capacity of the event log.
pub const EVENT_LOG_CAPACITY: usize = 32;

/// What the EMS did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// A channel's supply was reduced to this fraction.
    Shed(SheddableChannel, SupplyFraction),
    /// A channel's supply was raised to this fraction.
    Restore(SheddableChannel, SupplyFraction),
    /// The ECS was commanded one step down to this mode (low-frequency action).
    EcsLower(EcsMode),
    /// The ECS was commanded one step up to this mode.
    EcsRaise(EcsMode),
    /// The ECS command was raised at once to the ECS's `min_mode_allowed`.
    EcsForced(EcsMode),
    /// An input group became degraded.
    Degraded(InputGroup, InputHealth),
    /// An input group became healthy again.
    Recovered(InputGroup),
    /// The generator went off line.
    GeneratorLost,
    /// The generator came back on line.
    GeneratorBack,
}

/// One entry of the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmsEvent {
    /// The `now_us` of the step that produced it.
    pub time_us: u64,
    /// What happened.
    pub kind: EventKind,
}

/// The log itself: a ring of the last [`EVENT_LOG_CAPACITY`] events.
#[derive(Debug, Clone, Default)]
pub(crate) struct EventLog {
    ring: heapless::Deque<EmsEvent, EVENT_LOG_CAPACITY>,
    dropped: u32,
}

impl EventLog {
    pub(crate) fn push(&mut self, time_us: u64, kind: EventKind) {
        let ev = EmsEvent { time_us, kind };
        if let Err(ev) = self.ring.push_back(ev) {
            // Full: drop the oldest, then there is room.
            let _ = self.ring.pop_front();
            self.dropped = self.dropped.saturating_add(1);
            let _ = self.ring.push_back(ev);
        }
    }

    pub(crate) fn iter(&self) -> impl DoubleEndedIterator<Item = &EmsEvent> + '_ {
        self.ring.iter()
    }

    pub(crate) fn dropped(&self) -> u32 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_drops_the_oldest() {
        let mut log = EventLog::default();
        for t in 0..(EVENT_LOG_CAPACITY as u64 + 5) {
            log.push(t, EventKind::GeneratorLost);
        }
        assert_eq!(log.iter().count(), EVENT_LOG_CAPACITY);
        assert_eq!(log.iter().next().map(|e| e.time_us), Some(5));
        assert_eq!(log.dropped(), 5);
    }
}
