//! The board seen by the firmware: where inputs and time come from and where
//! commands go. The host runner (`aea ems`, CAN + iceoryx2), the lock-step
//! harness of `aea simulate` and the tests each implement it; the firmware
//! itself names no transport.
//!
//! ```
//! use ems_firmware::{Board, Ems, EmsConfig, EmsInputs, EmsOutputs};
//! struct Bench { t_us: u64, sent: u32 }
//! impl Board for Bench {
//!     fn now_us(&mut self) -> u64 { self.t_us }
//!     fn read_inputs(&mut self, _inputs: &mut EmsInputs) {}
//!     fn write_outputs(&mut self, _out: &EmsOutputs) { self.sent += 1; }
//! }
//! # fn main() -> Result<(), ems_firmware::ConfigValidateError> {
//! let mut ems = Ems::new(EmsConfig::default())?;
//! let mut board = Bench { t_us: 0, sent: 0 };
//! let mut inputs = EmsInputs::default();
//! for _ in 0..3 {
//!     ems.run_once(&mut board, &mut inputs);
//!     board.t_us += 10_000;
//! }
//! assert_eq!(board.sent, 3);
//! # Ok(()) }
//! ```

use crate::ems::Ems;
use crate::inputs::EmsInputs;
use crate::outputs::EmsOutputs;

/// One EMS box's I/O.
pub trait Board {
    /// The time of this control period (us): wall clock on a real-time
    /// runner, simulation time in lock-step.
    fn now_us(&mut self) -> u64;
    /// Updates `inputs` with whatever arrived since the last period (fields
    /// not refreshed keep their values; their health says how old they are).
    fn read_inputs(&mut self, inputs: &mut EmsInputs);
    /// Sends the commands and the status.
    fn write_outputs(&mut self, outputs: &EmsOutputs);
}

impl Ems {
    /// One control period on a board: time, read, step, write.
    pub fn run_once<B: Board>(&mut self, board: &mut B, inputs: &mut EmsInputs) -> EmsOutputs {
        let now_us = board.now_us();
        board.read_inputs(inputs);
        let out = self.step(now_us, inputs);
        board.write_outputs(&out);
        out
    }
}
