//! The Energy Management System (EMS) of the all-electric aircraft as `no_std` firmware.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
