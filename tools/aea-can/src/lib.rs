//! CAN backends and the userspace CAN segment.
