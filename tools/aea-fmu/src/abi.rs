//! What the FMI 3.0 and FMI 2.0 C interfaces share: the instance behind the opaque
//! pointer, its logger, and the guard that keeps every panic on this side of the C
//! boundary (a panic becomes an error status with a logged message).
//!
//! The C interface is written by hand rather than through `fmi-export` (FMI 3.0 only,
//! no 2.0) or `fmi-sys` (bindgen, so `libclang` at build time, for a few dozen
//! prototypes): the FMI API is small, both versions share one model, and the prototypes
//! below follow `fmi3Functions.h` / `fmi2Functions.h` of the standards.

use crate::model::{Model, ModelError};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

/// `fmi3OK` / `fmi2OK`.
pub const OK: c_int = 0;
/// `fmi3Error` / `fmi2Error`.
pub const ERROR: c_int = 3;
/// `fmi3Fatal` / `fmi2Fatal`.
pub const FATAL: c_int = 4;

/// FMI 3.0 `fmi3LogMessageCallback`.
pub type LogMessage3 = unsafe extern "C" fn(
    env: *mut c_void,
    status: c_int,
    category: *const c_char,
    msg: *const c_char,
);

/// FMI 2.0 `fmi2CallbackLogger` (variadic: the message is a printf format).
pub type Logger2 = unsafe extern "C" fn(
    env: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
    ...
);

/// Where an instance's messages go.
#[derive(Clone, Copy)]
pub enum Logger {
    /// FMI 3.0 callback.
    V3(Option<LogMessage3>, *mut c_void),
    /// FMI 2.0 callback.
    V2(Option<Logger2>, *mut c_void),
}

/// One instance: the model and what the master gave at instantiation.
pub struct Instance {
    /// The model.
    pub model: Model,
    /// Instance name (in every message).
    pub name: CString,
    /// The unpacked `resources/` folder.
    pub resources: Option<PathBuf>,
    /// The master's logger.
    pub logger: Logger,
    /// Phase of the FMI state machine.
    pub phase: Phase,
}

/// Phase of the FMI state machine that the functions check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After instantiation (FMI 2.0: also after `fmi2SetupExperiment`).
    Instantiated,
    /// Between enter and exit initialisation.
    Initialization,
    /// Stepping.
    Step,
    /// After `terminate`.
    Terminated,
    /// After an error: only reset, terminate and free are accepted.
    Failed,
}

/// Logs `msg` with `status` through a master's callback (if any).
pub fn log_with(logger: Logger, name: &CStr, status: c_int, msg: &str) {
    let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    let cat = c"logStatusError";
    match logger {
        Logger::V3(Some(f), env) => {
            // SAFETY: the master gave this callback and environment at instantiation
            // for exactly this use; the strings live over the call.
            unsafe { f(env, status, cat.as_ptr(), text.as_ptr()) }
        }
        Logger::V2(Some(f), env) => {
            // SAFETY: as above; the message goes through "%s" so no `%` in it is
            // read as a format directive.
            unsafe {
                f(
                    env,
                    name.as_ptr(),
                    status,
                    cat.as_ptr(),
                    c"%s".as_ptr(),
                    text.as_ptr(),
                )
            }
        }
        _ => {}
    }
}

impl Instance {
    /// Logs `msg` with `status` through the master's callback (if any).
    pub fn log(&self, status: c_int, msg: &str) {
        log_with(self.logger, &self.name, status, msg);
    }

    /// Logs a model error and returns `fmi3Error`/`fmi2Error`.
    pub fn fail(&mut self, func: &str, e: &ModelError) -> c_int {
        self.log(ERROR, &format!("{func}: {e}"));
        ERROR
    }
}

/// A C string argument, `None` if null or not UTF-8.
///
/// # Safety
/// `p` is null or a NUL-terminated string valid for the call.
pub unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null, NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

/// Runs `f` on the instance behind `inst`, turning a null pointer into `fmi3Error` and a
/// panic into `fmi3Fatal` (with a message: the instance is not used again by the master).
///
/// # Safety
/// `inst` is null or a pointer this library returned from an instantiate function and
/// that was not freed.
pub unsafe fn with_instance(
    inst: *mut c_void,
    func: &'static str,
    f: impl FnOnce(&mut Instance) -> c_int,
) -> c_int {
    if inst.is_null() {
        return ERROR;
    }
    // SAFETY: by the caller's contract `inst` is a live `Box<Instance>` of ours, and the
    // FMI standard forbids concurrent calls on one instance.
    let inst = unsafe { &mut *(inst as *mut Instance) };
    match catch_unwind(AssertUnwindSafe(|| f(&mut *inst))) {
        Ok(s) => {
            if s >= ERROR && inst.phase != Phase::Terminated {
                inst.phase = Phase::Failed;
            }
            s
        }
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            inst.phase = Phase::Failed;
            // A panic while logging must not cross the boundary either.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.log(FATAL, &format!("{func}: internal error: {what}"))
            }));
            FATAL
        }
    }
}

/// Checks that `inst` is in one of `phases`, logging the error otherwise.
pub fn expect_phase(inst: &Instance, func: &str, phases: &[Phase]) -> Result<(), c_int> {
    if phases.contains(&inst.phase) {
        Ok(())
    } else {
        inst.log(
            ERROR,
            &format!(
                "{func}: not allowed in phase {:?} (allowed: {phases:?})",
                inst.phase
            ),
        );
        Err(ERROR)
    }
}

/// Creates the instance (inside `catch_unwind`) and hands out its pointer; on an error
/// the message goes to `logger` and the result is null.
pub fn instantiate(
    name: &str,
    fmu: Option<crate::vars::Fmu>,
    token: Option<&str>,
    resources: Option<PathBuf>,
    logger: Logger,
) -> *mut c_void {
    let name = CString::new(name.replace('\0', " ")).unwrap_or_default();
    let Some(fmu) = fmu else {
        log_with(
            logger,
            &name,
            ERROR,
            &format!(
                "instantiate: instantiation token {:?} names no FMU of this binary (expected the one of the modelDescription.xml it came with)",
                token.unwrap_or("")
            ),
        );
        return std::ptr::null_mut();
    };
    match catch_unwind(AssertUnwindSafe(|| {
        Model::instantiate(fmu, resources.as_deref())
    })) {
        Ok(Ok(model)) => Box::into_raw(Box::new(Instance {
            model,
            name,
            resources,
            logger,
            phase: Phase::Instantiated,
        })) as *mut c_void,
        Ok(Err(e)) => {
            log_with(logger, &name, ERROR, &format!("instantiate: {e}"));
            std::ptr::null_mut()
        }
        Err(_) => {
            log_with(logger, &name, FATAL, "instantiate: internal error (panic)");
            std::ptr::null_mut()
        }
    }
}

/// Frees an instance.
///
/// # Safety
/// As [`with_instance`]; the pointer is not used afterwards.
pub unsafe fn free(inst: *mut c_void) {
    if inst.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: a pointer of ours (`Box::into_raw` in `instantiate`), freed once.
        drop(unsafe { Box::from_raw(inst as *mut Instance) });
    });
}

/// A slice from a C array, empty when `n == 0` (the pointer may then be null).
///
/// # Safety
/// `p` points to `n` valid elements when `n > 0`.
pub unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's contract.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A mutable slice from a C array, empty when `n == 0`.
///
/// # Safety
/// `p` points to `n` valid, writable elements when `n > 0`.
pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// Decodes a `file://` URI (FMI 2.0's resource location) into a path: `%XX` escapes
/// decoded by hand (a URL crate for one scheme and one escape would be more code to trust
/// than these lines).
pub fn file_uri_to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri
        .strip_prefix("file://localhost")
        .or_else(|| uri.strip_prefix("file://"))
        .or_else(|| uri.strip_prefix("file:"))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).ok()?;
    // `file:/C:/...` forms do not occur on Linux; an absolute path is expected.
    s.starts_with('/').then(|| PathBuf::from(s))
}

/// `getX` of FMI 3.0 and 2.0: one value per value reference, converted by `to`.
///
/// # Safety
/// As [`with_instance`]; `vrs` has `nvr` elements and `values` `nvalues`.
#[allow(clippy::too_many_arguments)] // the C signature's pairs of array and length
pub unsafe fn get_values<T>(
    inst: *mut c_void,
    func: &'static str,
    kind: crate::vars::Kind,
    vrs: *const u32,
    nvr: usize,
    values: *mut T,
    nvalues: usize,
    to: fn(f64) -> T,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(inst, func, |i| {
            if let Err(s) = expect_phase(
                i,
                func,
                &[
                    Phase::Instantiated,
                    Phase::Initialization,
                    Phase::Step,
                    Phase::Terminated,
                ],
            ) {
                return s;
            }
            let (Some(vrs), Some(out)) = (slice(vrs, nvr), slice_mut(values, nvalues)) else {
                i.log(ERROR, &format!("{func}: null array"));
                return ERROR;
            };
            if vrs.len() != out.len() {
                i.log(
                    ERROR,
                    &format!(
                        "{func}: {} values for {} value references (every variable is a scalar)",
                        out.len(),
                        vrs.len()
                    ),
                );
                return ERROR;
            }
            for (vr, o) in vrs.iter().zip(out.iter_mut()) {
                match i.model.get(*vr, kind) {
                    Ok(x) => *o = to(x),
                    Err(e) => return i.fail(func, &e),
                }
            }
            OK
        })
    }
}

/// `setX` of FMI 3.0 and 2.0: one value per value reference, converted by `from`.
///
/// # Safety
/// As [`get_values`].
#[allow(clippy::too_many_arguments)] // the C signature's pairs of array and length
pub unsafe fn set_values<T: Copy>(
    inst: *mut c_void,
    func: &'static str,
    kind: crate::vars::Kind,
    vrs: *const u32,
    nvr: usize,
    values: *const T,
    nvalues: usize,
    from: fn(T) -> f64,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(inst, func, |i| {
            if let Err(s) = expect_phase(
                i,
                func,
                &[Phase::Instantiated, Phase::Initialization, Phase::Step],
            ) {
                return s;
            }
            let (Some(vrs), Some(vals)) = (slice(vrs, nvr), slice(values, nvalues)) else {
                i.log(ERROR, &format!("{func}: null array"));
                return ERROR;
            };
            if vrs.len() != vals.len() {
                i.log(
                    ERROR,
                    &format!(
                        "{func}: {} values for {} value references (every variable is a scalar)",
                        vals.len(),
                        vrs.len()
                    ),
                );
                return ERROR;
            }
            for (vr, v) in vrs.iter().zip(vals) {
                if let Err(e) = i.model.set(*vr, kind, from(*v)) {
                    return i.fail(func, &e);
                }
            }
            OK
        })
    }
}

/// A function this FMU does not provide (model exchange, scheduled execution, FMU
/// state, derivatives, clocks): logged, `fmi3Error`/`fmi2Error`.
///
/// # Safety
/// As [`with_instance`].
pub unsafe fn unsupported(inst: *mut c_void, func: &'static str) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(inst, func, |i| {
            i.log(
                ERROR,
                &format!("{func}: not provided by this FMU (co-simulation only; see docs/fmi.md)"),
            );
            ERROR
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris() {
        assert_eq!(
            file_uri_to_path("file:///tmp/a%20b/resources"),
            Some(PathBuf::from("/tmp/a b/resources"))
        );
        assert_eq!(
            file_uri_to_path("file:/tmp/x"),
            Some(PathBuf::from("/tmp/x"))
        );
        assert_eq!(file_uri_to_path("http://x/y"), None);
        assert_eq!(file_uri_to_path("file:///tmp/%zz"), None);
        assert_eq!(
            file_uri_to_path("file:///tmp/%2"),
            Some(PathBuf::from("/tmp/%2"))
        );
    }
}
