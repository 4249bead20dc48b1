//! What the host needs of an FMI instance, the same for 2.0 and 3.0.

use plant_emulator::external::ParamValue;
use std::ffi::{CString, c_char};

/// One co-simulation instance of either FMI version. Every call returns the FMI status
/// (0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal).
pub(crate) trait Api: Send {
    /// FMI 2.0 `fmi2SetupExperiment` (nothing in 3.0: the start is given on entering
    /// initialisation).
    fn setup(&mut self, start_s: f64) -> i32;
    /// Enters initialisation mode at `start_s`.
    fn enter_init(&mut self, start_s: f64) -> i32;
    /// Leaves initialisation mode.
    fn exit_init(&mut self) -> i32;
    /// Sets float variables (`Real` / `Float64`).
    fn set_f64(&mut self, vr: &[u32], v: &[f64]) -> i32;
    /// Gets float variables.
    fn get_f64(&mut self, vr: &[u32], v: &mut [f64]) -> i32;
    /// Sets integer variables (`Integer` / `Int32`).
    fn set_i32(&mut self, vr: &[u32], v: &[i32]) -> i32;
    /// Gets integer variables (`Integer` / `Int32`); Error (3) if the FMU lacks the call.
    fn get_i32(&mut self, vr: &[u32], v: &mut [i32]) -> i32;
    /// Gets Boolean variables; Error (3) if the FMU lacks the call.
    fn get_bool(&mut self, vr: &[u32], v: &mut [bool]) -> i32;
    /// Sets one parameter of model-description type `ty`.
    fn set_param(&mut self, vr: u32, ty: &str, v: &ParamValue) -> i32;
    /// One communication step from `t_s` by `h_s`.
    fn do_step(&mut self, t_s: f64, h_s: f64) -> i32;
    /// The FMU's last logged message, or `fallback`.
    fn last_message(&self, fallback: &str) -> String;
}

/// NUL-terminated copies of strings, alive as long as this value.
pub(crate) struct CStrings(Vec<CString>);

impl CStrings {
    /// Copies `s` (an interior NUL becomes an empty string: FMI names never hold one).
    pub(crate) fn new(s: &[&str]) -> Self {
        CStrings(
            s.iter()
                .map(|x| CString::new(*x).unwrap_or_default())
                .collect(),
        )
    }

    /// The pointer of string `i`.
    pub(crate) fn ptr(&self, i: usize) -> *const c_char {
        self.0[i].as_ptr()
    }
}
