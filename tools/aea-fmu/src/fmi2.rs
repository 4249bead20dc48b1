//! The FMI 2.0 co-simulation C interface (`fmi2Functions.h`), on the same models as
//! FMI 3.0 ([`crate::fmi3`]). Real, Integer and Boolean (C `int`) scalars; model exchange,
//! FMU state, derivatives and asynchronous steps log that they are not provided.
#![allow(clippy::missing_safety_doc, clippy::too_many_arguments)]

use crate::abi::{
    self, ERROR, Logger, Logger2, OK, Phase, c_str, expect_phase, get_values, set_values,
    unsupported, with_instance,
};
use crate::vars::{Fmu, Kind};
use std::ffi::{c_char, c_int, c_void};

type Comp = *mut c_void;
type Vr = u32;

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    /// `logger`.
    pub logger: Option<Logger2>,
    /// `allocateMemory` (not used: this FMU allocates with Rust's allocator).
    pub allocate_memory: *mut c_void,
    /// `freeMemory` (not used).
    pub free_memory: *mut c_void,
    /// `stepFinished` (not used: steps are synchronous).
    pub step_finished: *mut c_void,
    /// `componentEnvironment`.
    pub component_environment: *mut c_void,
}

/// `fmi2GetTypesPlatform`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`: errors are always logged; nothing else is.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Comp,
    _logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> c_int {
    // SAFETY: the master's contract on `c`.
    unsafe { with_instance(c, "fmi2SetDebugLogging", |_| OK) }
}

/// `fmi2Instantiate` (co-simulation only).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    _logging_on: c_int,
) -> Comp {
    let logger = if functions.is_null() {
        Logger::V2(None, std::ptr::null_mut())
    } else {
        // SAFETY: non-null, points to the master's callback struct for this call.
        let f = unsafe { &*functions };
        Logger::V2(f.logger, f.component_environment)
    };
    // SAFETY: the master passes NUL-terminated strings or null.
    let (name, guid, res) = unsafe {
        (
            c_str(instance_name),
            c_str(fmu_guid),
            c_str(fmu_resource_location),
        )
    };
    let name = name.unwrap_or("aea");
    if fmu_type != 1 {
        abi::log_with(
            logger,
            c"aea",
            ERROR,
            &format!(
                "{name}: fmi2Instantiate: fmuType {fmu_type}: expected 1 (fmi2CoSimulation); this FMU is co-simulation only"
            ),
        );
        return std::ptr::null_mut();
    }
    let resources = match res.filter(|s| !s.is_empty()) {
        None => None,
        Some(uri) => match abi::file_uri_to_path(uri) {
            Some(p) => Some(p),
            None => {
                abi::log_with(
                    logger,
                    c"aea",
                    ERROR,
                    &format!(
                        "{name}: fmi2Instantiate: fmuResourceLocation {uri:?}: expected a file:// URI of an absolute path"
                    ),
                );
                return std::ptr::null_mut();
            }
        },
    };
    let fmu = guid.and_then(Fmu::from_token);
    abi::instantiate(name, fmu, guid, resources, logger)
}

/// `fmi2FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: Comp) {
    // SAFETY: the master's contract: a live instance of ours, not used afterwards.
    unsafe { abi::free(c) }
}

/// `fmi2SetupExperiment`: the start time must be 0 s.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Comp,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> c_int {
    const F: &str = "fmi2SetupExperiment";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Instantiated]) {
                return s;
            }
            if start_time != i.model.time_s() {
                i.log(
                    ERROR,
                    &format!(
                        "{F}: startTime {start_time} s: expected 0 s (the models start at t = 0)"
                    ),
                );
                return ERROR;
            }
            OK
        })
    }
}

/// `fmi2EnterInitializationMode`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Comp) -> c_int {
    const F: &str = "fmi2EnterInitializationMode";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Instantiated]) {
                return s;
            }
            i.phase = Phase::Initialization;
            OK
        })
    }
}

/// `fmi2ExitInitializationMode`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Comp) -> c_int {
    const F: &str = "fmi2ExitInitializationMode";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Initialization]) {
                return s;
            }
            match i.model.exit_initialization() {
                Ok(()) => {
                    i.phase = Phase::Step;
                    OK
                }
                Err(e) => i.fail(F, &e),
            }
        })
    }
}

/// `fmi2Terminate`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: Comp) -> c_int {
    const F: &str = "fmi2Terminate";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Step, Phase::Failed]) {
                return s;
            }
            i.phase = Phase::Terminated;
            OK
        })
    }
}

/// `fmi2Reset`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: Comp) -> c_int {
    const F: &str = "fmi2Reset";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            let res = i.resources.clone();
            match i.model.reset(res.as_deref()) {
                Ok(()) => {
                    i.phase = Phase::Instantiated;
                    OK
                }
                Err(e) => i.fail(F, &e),
            }
        })
    }
}

/// `fmi2DoStep`: whole 1 ms frames from the FMU's own time, synchronous.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: Comp,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: c_int,
) -> c_int {
    const F: &str = "fmi2DoStep";
    // SAFETY: the master's contract on `c`.
    unsafe {
        with_instance(c, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Step]) {
                return s;
            }
            match i
                .model
                .do_step(current_communication_point, communication_step_size)
            {
                Ok(()) => OK,
                Err(e) => i.fail(F, &e),
            }
        })
    }
}

/// `fmi2GetReal`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(c: Comp, vrs: *const Vr, n: usize, values: *mut f64) -> c_int {
    // SAFETY: the master's contract on `c` and the arrays (`n` elements each).
    unsafe { get_values(c, "fmi2GetReal", Kind::Float64, vrs, n, values, n, |x| x) }
}

/// `fmi2SetReal`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: Comp,
    vrs: *const Vr,
    n: usize,
    values: *const f64,
) -> c_int {
    // SAFETY: as above.
    unsafe { set_values(c, "fmi2SetReal", Kind::Float64, vrs, n, values, n, |x| x) }
}

/// `fmi2GetInteger`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Comp,
    vrs: *const Vr,
    n: usize,
    values: *mut c_int,
) -> c_int {
    // SAFETY: as above.
    unsafe {
        get_values(c, "fmi2GetInteger", Kind::Int32, vrs, n, values, n, |x| {
            x as c_int
        })
    }
}

/// `fmi2SetInteger`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Comp,
    vrs: *const Vr,
    n: usize,
    values: *const c_int,
) -> c_int {
    // SAFETY: as above.
    unsafe {
        set_values(
            c,
            "fmi2SetInteger",
            Kind::Int32,
            vrs,
            n,
            values,
            n,
            f64::from,
        )
    }
}

/// `fmi2GetBoolean` (`fmi2Boolean` is a C `int`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: Comp,
    vrs: *const Vr,
    n: usize,
    values: *mut c_int,
) -> c_int {
    // SAFETY: as above.
    unsafe {
        get_values(c, "fmi2GetBoolean", Kind::Boolean, vrs, n, values, n, |x| {
            c_int::from(x != 0.0)
        })
    }
}

/// `fmi2SetBoolean`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: Comp,
    vrs: *const Vr,
    n: usize,
    values: *const c_int,
) -> c_int {
    // SAFETY: as above.
    unsafe {
        set_values(c, "fmi2SetBoolean", Kind::Boolean, vrs, n, values, n, |b| {
            if b != 0 { 1.0 } else { 0.0 }
        })
    }
}

/// `fmi2GetString`: no String variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: Comp,
    _vrs: *const Vr,
    n: usize,
    _v: *mut *const c_char,
) -> c_int {
    // SAFETY: the master's contract on `c`.
    unsafe { no_strings(c, "fmi2GetString", n) }
}

/// `fmi2SetString`: no String variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: Comp,
    _vrs: *const Vr,
    n: usize,
    _v: *const *const c_char,
) -> c_int {
    // SAFETY: the master's contract on `c`.
    unsafe { no_strings(c, "fmi2SetString", n) }
}

unsafe fn no_strings(c: Comp, func: &'static str, n: usize) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, func, |i| {
            if n == 0 {
                return OK;
            }
            i.log(ERROR, &format!("{func}: this FMU has no String variable"));
            ERROR
        })
    }
}

/// Functions of capabilities this FMU does not declare: each logs and returns
/// `fmi2Error`. Parameter lists follow `fmi2FunctionTypes.h`.
macro_rules! unsupported2 {
    ($($name:ident ( $($arg:ident : $ty:ty),* );)*) => { $(
        /// Not provided by this FMU (logs, `fmi2Error`).
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: Comp $(, $arg: $ty)*) -> c_int {
            $(let _ = $arg;)*
            // SAFETY: the master's contract on `c`.
            unsafe { unsupported(c, stringify!($name)) }
        }
    )* };
}

unsupported2! {
    fmi2GetFMUstate(state: *mut *mut c_void);
    fmi2SetFMUstate(state: *mut c_void);
    fmi2FreeFMUstate(state: *mut *mut c_void);
    fmi2SerializedFMUstateSize(state: *mut c_void, size: *mut usize);
    fmi2SerializeFMUstate(state: *mut c_void, bytes: *mut c_char, size: usize);
    fmi2DeSerializeFMUstate(bytes: *const c_char, size: usize, state: *mut *mut c_void);
    fmi2GetDirectionalDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, dk: *const f64, du: *mut f64);
    fmi2SetRealInputDerivatives(vrs: *const Vr, n: usize, order: *const c_int, v: *const f64);
    fmi2GetRealOutputDerivatives(vrs: *const Vr, n: usize, order: *const c_int, v: *mut f64);
    fmi2CancelStep();
    fmi2GetStatus(kind: c_int, v: *mut c_int);
    fmi2GetRealStatus(kind: c_int, v: *mut f64);
    fmi2GetIntegerStatus(kind: c_int, v: *mut c_int);
    fmi2GetBooleanStatus(kind: c_int, v: *mut c_int);
    fmi2GetStringStatus(kind: c_int, v: *mut *const c_char);
}
