//! The FMU's log: the last message it logged with a status other than OK, kept for
//! the one error line of a failed call. The buffer is reused (no allocation once it
//! has grown to the longest message).

use std::ffi::{CStr, c_char, c_void};
use std::sync::Mutex;

/// Where an instance's logger writes; handed to the FMU as its environment pointer.
#[derive(Debug, Default)]
pub(crate) struct LogSink {
    last: Mutex<String>,
}

impl LogSink {
    /// The last message, or `fallback` if the FMU logged none.
    pub(crate) fn last_or(&self, fallback: &str) -> String {
        let m = self.last.lock().map(|s| s.clone()).unwrap_or_default();
        if m.is_empty() {
            fallback.to_string()
        } else {
            m
        }
    }

    /// Records `message` when `status` is not OK (0).
    ///
    /// # Safety
    /// `env` is null or the `LogSink` this crate handed to the FMU (it outlives the
    /// instance); `message` is null or a NUL-terminated string valid for the call.
    pub(crate) unsafe fn record(env: *mut c_void, status: i32, message: *const c_char) {
        if env.is_null() || message.is_null() || status == 0 {
            return;
        }
        // SAFETY: the caller's contract above.
        let sink = unsafe { &*(env as *const LogSink) };
        // SAFETY: the caller's contract above.
        let text = unsafe { CStr::from_ptr(message) }.to_string_lossy();
        if let Ok(mut s) = sink.last.lock() {
            s.clear();
            s.push_str(text.trim());
        }
    }
}

/// FMI status names (the same codes in 2.0 and 3.0).
pub(crate) fn status_name(s: i32) -> &'static str {
    match s {
        0 => "OK",
        1 => "Warning",
        2 => "Discard",
        3 => "Error",
        4 => "Fatal",
        5 => "Pending",
        _ => "an unknown status",
    }
}
