//! The FMI 3.0 co-simulation C API, bound by hand over `libloading` (why: see
//! `fmi2.rs`); signatures of fmi3FunctionTypes.h.

use crate::api::{Api, CStrings};
use crate::log::LogSink;
use libloading::Library;
use plant_emulator::external::ParamValue;
use std::ffi::{CString, c_char, c_int, c_void};
use std::path::Path;

type Instance = *mut c_void;
type Status = c_int;

/// `fmi3LogMessageCallback` (not variadic in 3.0).
unsafe extern "C" fn log_message(
    env: *mut c_void,
    status: Status,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: env is the LogSink handed over at instantiation (alive as long as the
    // instance); the FMU passes a NUL-terminated message.
    unsafe { LogSink::record(env, status, message) }
}

type LogFn = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

struct Fns {
    instantiate: unsafe extern "C" fn(
        *const c_char,
        *const c_char,
        *const c_char,
        bool,
        bool,
        bool,
        bool,
        *const u32,
        usize,
        *mut c_void,
        LogFn,
        *const c_void,
    ) -> Instance,
    free_instance: unsafe extern "C" fn(Instance),
    enter_init: unsafe extern "C" fn(Instance, bool, f64, f64, bool, f64) -> Status,
    exit_init: unsafe extern "C" fn(Instance) -> Status,
    terminate: unsafe extern "C" fn(Instance) -> Status,
    set_f64: unsafe extern "C" fn(Instance, *const u32, usize, *const f64, usize) -> Status,
    get_f64: unsafe extern "C" fn(Instance, *const u32, usize, *mut f64, usize) -> Status,
    set_i32: unsafe extern "C" fn(Instance, *const u32, usize, *const i32, usize) -> Status,
    set_bool: unsafe extern "C" fn(Instance, *const u32, usize, *const bool, usize) -> Status,
    /// Optional here (see `fmi2.rs`).
    get_i32: Option<unsafe extern "C" fn(Instance, *const u32, usize, *mut i32, usize) -> Status>,
    get_bool: Option<unsafe extern "C" fn(Instance, *const u32, usize, *mut bool, usize) -> Status>,
    set_string:
        unsafe extern "C" fn(Instance, *const u32, usize, *const *const c_char, usize) -> Status,
    do_step: unsafe extern "C" fn(
        Instance,
        f64,
        f64,
        bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut f64,
    ) -> Status,
}

/// One FMI 3.0 co-simulation instance (freed on drop, before its library).
pub(crate) struct Fmi3 {
    c: Instance,
    f: Fns,
    log: Box<LogSink>,
    /// A call returned Error or Fatal: fmi3Terminate is not allowed any more.
    broken: bool,
    _lib: Library,
}

// SAFETY: the instance is used by one thread at a time (`&mut self` on every call), which
// FMI 3.0 allows from any thread.
unsafe impl Send for Fmi3 {}

impl Fmi3 {
    /// Loads `so`, instantiates it as co-simulation with `token` and the resources in
    /// `resources`. Errors: (FMI function or loader call, message).
    pub(crate) fn load(
        so: &Path,
        identifier: &str,
        token: &str,
        resources: &Path,
    ) -> Result<Self, (&'static str, String)> {
        // SAFETY: loading runs the FMU's initialisers; the FMU is what the scenario
        // asked to load, like any plug-in.
        let lib = unsafe { Library::new(so) }.map_err(|e| ("dlopen", e.to_string()))?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol has the signature of the field it is stored in,
                // fixed by fmi3FunctionTypes.h; the Library outlives the pointer (same struct).
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| ("dlsym", format!("{}: {e}", $name)))?
            };
        }
        let f = Fns {
            instantiate: sym!("fmi3InstantiateCoSimulation"),
            free_instance: sym!("fmi3FreeInstance"),
            enter_init: sym!("fmi3EnterInitializationMode"),
            exit_init: sym!("fmi3ExitInitializationMode"),
            terminate: sym!("fmi3Terminate"),
            set_f64: sym!("fmi3SetFloat64"),
            get_f64: sym!("fmi3GetFloat64"),
            set_i32: sym!("fmi3SetInt32"),
            set_bool: sym!("fmi3SetBoolean"),
            // SAFETY: as for `sym!`: fmi3GetInt32 / fmi3GetBoolean's signatures.
            get_i32: unsafe { lib.get(b"fmi3GetInt32\0") }.ok().map(|f| *f),
            get_bool: unsafe { lib.get(b"fmi3GetBoolean\0") }.ok().map(|f| *f),
            set_string: sym!("fmi3SetString"),
            do_step: sym!("fmi3DoStep"),
        };
        let log = Box::new(LogSink::default());
        let path = format!("{}/", resources.display());
        let cs = CStrings::new(&[identifier, token, &path]);
        let env = &*log as *const LogSink as *mut c_void;
        // SAFETY: every pointer is a NUL-terminated string, null with a zero count, or
        // the sink (alive as long as the instance).
        let c = unsafe {
            (f.instantiate)(
                cs.ptr(0),
                cs.ptr(1),
                cs.ptr(2),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                log_message,
                std::ptr::null(),
            )
        };
        if c.is_null() {
            return Err(("fmi3InstantiateCoSimulation", log.last_or("returned NULL")));
        }
        Ok(Fmi3 {
            c,
            f,
            log,
            broken: false,
            _lib: lib,
        })
    }
}

impl Api for Fmi3 {
    fn setup(&mut self, _start_s: f64) -> Status {
        0
    }
    fn enter_init(&mut self, start_s: f64) -> Status {
        // SAFETY: `self.c` is a live instance of this library (every call below too).
        unsafe { (self.f.enter_init)(self.c, false, 0.0, start_s, false, 0.0) }
    }
    fn exit_init(&mut self) -> Status {
        // SAFETY: as above.
        unsafe { (self.f.exit_init)(self.c) }
    }
    fn set_f64(&mut self, vr: &[u32], v: &[f64]) -> Status {
        // SAFETY: as above; both slices have `vr.len()` elements (the caller's buffers).
        unsafe { (self.f.set_f64)(self.c, vr.as_ptr(), vr.len(), v.as_ptr(), v.len()) }
    }
    fn set_i32(&mut self, vr: &[u32], v: &[i32]) -> Status {
        // SAFETY: as above; both slices have `vr.len()` elements.
        unsafe { (self.f.set_i32)(self.c, vr.as_ptr(), vr.len(), v.as_ptr(), v.len()) }
    }
    fn get_i32(&mut self, vr: &[u32], v: &mut [i32]) -> Status {
        match self.f.get_i32 {
            // SAFETY: as above.
            Some(f) => unsafe { f(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr(), v.len()) },
            None => 3,
        }
    }
    fn get_bool(&mut self, vr: &[u32], v: &mut [bool]) -> Status {
        match self.f.get_bool {
            // SAFETY: as above.
            Some(f) => unsafe { f(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr(), v.len()) },
            None => 3,
        }
    }
    fn get_f64(&mut self, vr: &[u32], v: &mut [f64]) -> Status {
        // SAFETY: as above.
        unsafe { (self.f.get_f64)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr(), v.len()) }
    }
    fn set_param(&mut self, vr: u32, ty: &str, v: &ParamValue) -> Status {
        let r = [vr];
        // SAFETY: as above; one value for one reference.
        unsafe {
            match (ty, v) {
                ("Float64", ParamValue::Real(x)) => (self.f.set_f64)(self.c, r.as_ptr(), 1, x, 1),
                ("Float64", ParamValue::Integer(i)) => {
                    (self.f.set_f64)(self.c, r.as_ptr(), 1, &(*i as f64), 1)
                }
                ("Int32" | "Enumeration", ParamValue::Integer(i)) => {
                    (self.f.set_i32)(self.c, r.as_ptr(), 1, &(*i as i32), 1)
                }
                ("Boolean", ParamValue::Bool(b)) => (self.f.set_bool)(self.c, r.as_ptr(), 1, b, 1),
                ("String", ParamValue::Str(s)) => {
                    let s = CString::new(s.as_str()).unwrap_or_default();
                    (self.f.set_string)(self.c, r.as_ptr(), 1, &s.as_ptr(), 1)
                }
                _ => 3,
            }
        }
    }
    fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        let (mut event, mut terminate, mut early) = (false, false, false);
        let mut last = 0.0;
        // SAFETY: as above; the out-pointers are locals alive through the call.
        let s = unsafe {
            (self.f.do_step)(
                self.c,
                t_s,
                h_s,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        self.broken |= s >= 3;
        // An FMU that asks to terminate cannot go on: the rig treats it as an error.
        if s <= 1 && terminate { 3 } else { s }
    }
    fn last_message(&self, fallback: &str) -> String {
        self.log.last_or(fallback)
    }
}

impl Drop for Fmi3 {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once, before the library unloads.
        unsafe {
            if !self.broken {
                (self.f.terminate)(self.c);
            }
            (self.f.free_instance)(self.c);
        }
    }
}
