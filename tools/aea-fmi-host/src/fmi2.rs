//! The FMI 2.0 co-simulation C API, bound by hand over `libloading`.
//!
//! Why by hand and not the `fmi` crate 0.8: it generates its bindings with bindgen
//! (libclang at build time, a large dependency tree) for the whole standard, while the
//! rig needs a dozen functions with plain C signatures that the standard fixes
//! (fmi2FunctionTypes.h); they are declared below, each with its header's signature.

use crate::api::{Api, CStrings};
use crate::log::LogSink;
use libloading::Library;
use plant_emulator::external::ParamValue;
use std::ffi::{CString, c_char, c_int, c_void};
use std::path::Path;

type Component = *mut c_void;
type Status = c_int;

/// `fmi2CallbackLogger`: variadic in the header (`const char* message, ...`).
/// Stable Rust cannot define a variadic function; on the x86_64 System V ABI (the only
/// platform the rig loads binaries for) a callee that ignores the variadic part is
/// called correctly by a variadic call, so the logger takes the fixed arguments and
/// records the message unformatted.
type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char);

#[repr(C)]
struct CallbackFunctions {
    logger: Logger,
    allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free_memory: unsafe extern "C" fn(*mut c_void),
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

unsafe extern "C" fn logger(
    env: *mut c_void,
    _instance: *const c_char,
    status: Status,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: env is the LogSink handed over in `CallbackFunctions` (alive as long as
    // the instance); the FMU passes a NUL-terminated message.
    unsafe { LogSink::record(env, status, message) }
}

unsafe extern "C" fn allocate(n: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc is sound for any sizes; the FMU frees with `free_memory`.
    unsafe { libc::calloc(n, size) }
}

unsafe extern "C" fn free(p: *mut c_void) {
    // SAFETY: p is null or came from `allocate` (the FMU's contract).
    unsafe { libc::free(p) }
}

struct Fns {
    instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const CallbackFunctions,
        c_int,
        c_int,
    ) -> Component,
    free_instance: unsafe extern "C" fn(Component),
    setup_experiment: unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status,
    enter_init: unsafe extern "C" fn(Component) -> Status,
    exit_init: unsafe extern "C" fn(Component) -> Status,
    terminate: unsafe extern "C" fn(Component) -> Status,
    set_real: unsafe extern "C" fn(Component, *const u32, usize, *const f64) -> Status,
    get_real: unsafe extern "C" fn(Component, *const u32, usize, *mut f64) -> Status,
    set_integer: unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> Status,
    set_boolean: unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> Status,
    set_string: unsafe extern "C" fn(Component, *const u32, usize, *const *const c_char) -> Status,
    do_step: unsafe extern "C" fn(Component, f64, f64, c_int) -> Status,
    /// Optional here (a load FMU that only exchanges reals may leave them out; a whole
    /// plant FMU needs them).
    get_integer: Option<unsafe extern "C" fn(Component, *const u32, usize, *mut c_int) -> Status>,
    get_boolean: Option<unsafe extern "C" fn(Component, *const u32, usize, *mut c_int) -> Status>,
}

/// One FMI 2.0 co-simulation instance (freed on drop, before its library).
pub(crate) struct Fmi2 {
    c: Component,
    f: Fns,
    log: Box<LogSink>,
    /// A call returned Error or Fatal: fmi2Terminate is not allowed any more.
    broken: bool,
    _callbacks: Box<CallbackFunctions>,
    _lib: Library,
}

// SAFETY: the instance is used by one thread at a time (`&mut self` on every call);
// FMI 2.0 allows an instance to be called from any thread as long as calls do not overlap.
unsafe impl Send for Fmi2 {}

impl Fmi2 {
    /// Loads `so`, instantiates it as co-simulation with `guid` and the resources in
    /// `resources`. Errors: (FMI function or loader call, message).
    pub(crate) fn load(
        so: &Path,
        identifier: &str,
        guid: &str,
        resources: &Path,
    ) -> Result<Self, (&'static str, String)> {
        // SAFETY: loading runs the FMU's initialisers; the FMU is what the scenario
        // asked to load, like any plug-in.
        let lib = unsafe { Library::new(so) }.map_err(|e| ("dlopen", e.to_string()))?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol has the signature of the field it is stored in,
                // fixed by fmi2FunctionTypes.h; the Library outlives the pointer (same struct).
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| ("dlsym", format!("{}: {e}", $name)))?
            };
        }
        let f = Fns {
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_init: sym!("fmi2EnterInitializationMode"),
            exit_init: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            set_real: sym!("fmi2SetReal"),
            get_real: sym!("fmi2GetReal"),
            set_integer: sym!("fmi2SetInteger"),
            set_boolean: sym!("fmi2SetBoolean"),
            set_string: sym!("fmi2SetString"),
            do_step: sym!("fmi2DoStep"),
            // SAFETY: as for `sym!`: fmi2GetInteger / fmi2GetBoolean's signatures.
            get_integer: unsafe { lib.get(b"fmi2GetInteger\0") }.ok().map(|f| *f),
            get_boolean: unsafe { lib.get(b"fmi2GetBoolean\0") }.ok().map(|f| *f),
        };
        let log = Box::new(LogSink::default());
        let callbacks = Box::new(CallbackFunctions {
            logger,
            allocate_memory: allocate,
            free_memory: free,
            step_finished: None,
            component_environment: &*log as *const LogSink as *mut c_void,
        });
        let uri = format!("file://{}/", resources.display());
        let cs = CStrings::new(&[identifier, guid, &uri]);
        // SAFETY: every pointer is a NUL-terminated string or the callbacks, alive
        // through the call (the callbacks and the sink as long as the instance).
        let c = unsafe { (f.instantiate)(cs.ptr(0), 1, cs.ptr(1), cs.ptr(2), &*callbacks, 0, 0) };
        if c.is_null() {
            return Err(("fmi2Instantiate", log.last_or("returned NULL")));
        }
        Ok(Fmi2 {
            c,
            f,
            log,
            broken: false,
            _callbacks: callbacks,
            _lib: lib,
        })
    }
}

impl Api for Fmi2 {
    fn setup(&mut self, start_s: f64) -> Status {
        // SAFETY: `self.c` is a live instance of this library (every call below too).
        unsafe { (self.f.setup_experiment)(self.c, 0, 0.0, start_s, 0, 0.0) }
    }
    fn enter_init(&mut self, _start_s: f64) -> Status {
        // SAFETY: as above.
        unsafe { (self.f.enter_init)(self.c) }
    }
    fn exit_init(&mut self) -> Status {
        // SAFETY: as above.
        unsafe { (self.f.exit_init)(self.c) }
    }
    fn set_f64(&mut self, vr: &[u32], v: &[f64]) -> Status {
        // SAFETY: as above; both slices have `vr.len()` elements (the caller's buffers).
        unsafe { (self.f.set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn get_f64(&mut self, vr: &[u32], v: &mut [f64]) -> Status {
        // SAFETY: as above.
        unsafe { (self.f.get_real)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) }
    }
    fn set_i32(&mut self, vr: &[u32], v: &[i32]) -> Status {
        // SAFETY: as above; c_int is i32 on every platform FMI 2.0 binaries exist for.
        unsafe { (self.f.set_integer)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn get_i32(&mut self, vr: &[u32], v: &mut [i32]) -> Status {
        match self.f.get_integer {
            // SAFETY: as above.
            Some(f) => unsafe { f(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) },
            None => 3,
        }
    }
    fn get_bool(&mut self, vr: &[u32], v: &mut [bool]) -> Status {
        let Some(f) = self.f.get_boolean else {
            return 3;
        };
        let mut raw = [0 as c_int; 64];
        for (r, out) in vr.chunks(64).zip(v.chunks_mut(64)) {
            // SAFETY: as above; `raw` holds at least `r.len()` values.
            let s = unsafe { f(self.c, r.as_ptr(), r.len(), raw.as_mut_ptr()) };
            if s > 1 {
                return s;
            }
            for (o, x) in out.iter_mut().zip(raw.iter()) {
                *o = *x != 0;
            }
        }
        0
    }
    fn set_param(&mut self, vr: u32, ty: &str, v: &ParamValue) -> Status {
        let r = [vr];
        // SAFETY: as above; one value for one reference.
        unsafe {
            match (ty, v) {
                ("Real", ParamValue::Real(x)) => (self.f.set_real)(self.c, r.as_ptr(), 1, x),
                ("Real", ParamValue::Integer(i)) => {
                    (self.f.set_real)(self.c, r.as_ptr(), 1, &(*i as f64))
                }
                ("Integer" | "Enumeration", ParamValue::Integer(i)) => {
                    (self.f.set_integer)(self.c, r.as_ptr(), 1, &(*i as c_int))
                }
                ("Boolean", ParamValue::Bool(b)) => {
                    (self.f.set_boolean)(self.c, r.as_ptr(), 1, &c_int::from(*b))
                }
                ("String", ParamValue::Str(s)) => {
                    let s = CString::new(s.as_str()).unwrap_or_default();
                    (self.f.set_string)(self.c, r.as_ptr(), 1, &s.as_ptr())
                }
                _ => 3,
            }
        }
    }
    fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        // SAFETY: as above.
        let s = unsafe { (self.f.do_step)(self.c, t_s, h_s, 1) };
        self.broken |= s >= 3;
        s
    }
    fn last_message(&self, fallback: &str) -> String {
        self.log.last_or(fallback)
    }
}

impl Drop for Fmi2 {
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
