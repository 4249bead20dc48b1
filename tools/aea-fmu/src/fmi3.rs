//! The FMI 3.0 co-simulation C interface (`fmi3Functions.h`). Every function is
//! exported, as the standard requires; those of model exchange, scheduled execution,
//! FMU state, clocks and derivatives log that they are not provided and return
//! `fmi3Error`. Variables are Float64, Int32 and Boolean scalars.
#![allow(clippy::missing_safety_doc, clippy::too_many_arguments)]

use crate::abi::{
    self, ERROR, LogMessage3, Logger, OK, Phase, c_str, expect_phase, get_values, set_values,
    unsupported, with_instance,
};
use crate::vars::{Fmu, Kind};
use std::ffi::{c_char, c_int, c_void};
use std::path::PathBuf;

type Inst = *mut c_void;
type Vr = u32;

/// `fmi3GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: errors are always logged; nothing else is.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: Inst,
    _logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> c_int {
    // SAFETY: the master's contract on `instance`.
    unsafe { with_instance(instance, "fmi3SetDebugLogging", |_| OK) }
}

/// `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const Vr,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: Option<LogMessage3>,
    _intermediate_update: *mut c_void,
) -> Inst {
    let logger = Logger::V3(log_message, instance_environment);
    // SAFETY: the master passes NUL-terminated strings or null.
    let (name, token, res) = unsafe {
        (
            c_str(instance_name),
            c_str(instantiation_token),
            c_str(resource_path),
        )
    };
    let name = name.unwrap_or("aea");
    if event_mode_used {
        abi::log_with(
            logger,
            c"aea",
            ERROR,
            &format!(
                "{name}: fmi3InstantiateCoSimulation: eventModeUsed = true: this FMU has no event mode (no clocks)"
            ),
        );
        return std::ptr::null_mut();
    }
    let fmu = token.and_then(Fmu::from_token);
    let resources = res.filter(|s| !s.is_empty()).map(PathBuf::from);
    abi::instantiate(name, fmu, token, resources, logger)
}

/// `fmi3InstantiateModelExchange`: not provided (null).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Option<LogMessage3>,
) -> Inst {
    abi::log_with(
        Logger::V3(log_message, instance_environment),
        c"aea",
        ERROR,
        "fmi3InstantiateModelExchange: this FMU is co-simulation only",
    );
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: not provided (null).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Option<LogMessage3>,
    _clock_update: *mut c_void,
    _lock_preemption: *mut c_void,
    _unlock_preemption: *mut c_void,
) -> Inst {
    abi::log_with(
        Logger::V3(log_message, instance_environment),
        c"aea",
        ERROR,
        "fmi3InstantiateScheduledExecution: this FMU is co-simulation only",
    );
    std::ptr::null_mut()
}

/// `fmi3FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Inst) {
    // SAFETY: the master's contract: a live instance of ours, not used afterwards.
    unsafe { abi::free(instance) }
}

/// `fmi3EnterInitializationMode`: the start time must be 0 s (the plant starts its
/// enabling sequence there); a stop time is accepted and not needed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Inst,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> c_int {
    const F: &str = "fmi3EnterInitializationMode";
    // SAFETY: the master's contract on `instance`.
    unsafe {
        with_instance(instance, F, |i| {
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
            i.phase = Phase::Initialization;
            OK
        })
    }
}

/// `fmi3ExitInitializationMode`: parameters are fixed, the models built.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Inst) -> c_int {
    const F: &str = "fmi3ExitInitializationMode";
    // SAFETY: the master's contract on `instance`.
    unsafe {
        with_instance(instance, F, |i| {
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

/// `fmi3EnterEventMode`: no event mode.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: Inst) -> c_int {
    // SAFETY: the master's contract on `instance`.
    unsafe { unsupported(instance, "fmi3EnterEventMode") }
}

/// `fmi3Terminate`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: Inst) -> c_int {
    const F: &str = "fmi3Terminate";
    // SAFETY: the master's contract on `instance`.
    unsafe {
        with_instance(instance, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Initialization, Phase::Step, Phase::Failed])
            {
                return s;
            }
            i.phase = Phase::Terminated;
            OK
        })
    }
}

/// `fmi3Reset`: back to the instantiated state, parameters at their defaults.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: Inst) -> c_int {
    const F: &str = "fmi3Reset";
    // SAFETY: the master's contract on `instance`.
    unsafe {
        with_instance(instance, F, |i| {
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

/// `fmi3DoStep`: whole 1 ms frames from the FMU's own time; never returns early, never
/// asks for an event or for termination.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Inst,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> c_int {
    const F: &str = "fmi3DoStep";
    // SAFETY: the master's contract on `instance` and the out pointers (null tolerated).
    unsafe {
        with_instance(instance, F, |i| {
            if let Err(s) = expect_phase(i, F, &[Phase::Step]) {
                return s;
            }
            let r = i
                .model
                .do_step(current_communication_point, communication_step_size);
            for (p, v) in [
                (event_handling_needed, false),
                (terminate_simulation, false),
                (early_return, false),
            ] {
                if !p.is_null() {
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.model.time_s();
            }
            match r {
                Ok(()) => OK,
                Err(e) => i.fail(F, &e),
            }
        })
    }
}

fn to_bool(x: f64) -> bool {
    x != 0.0
}
fn from_bool(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// `fmi3GetFloat64`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *mut f64,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        get_values(
            instance,
            "fmi3GetFloat64",
            Kind::Float64,
            vrs,
            nvr,
            values,
            nvalues,
            |x| x,
        )
    }
}

/// `fmi3SetFloat64`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *const f64,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        set_values(
            instance,
            "fmi3SetFloat64",
            Kind::Float64,
            vrs,
            nvr,
            values,
            nvalues,
            |x| x,
        )
    }
}

/// `fmi3GetInt32`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetInt32(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *mut i32,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        get_values(
            instance,
            "fmi3GetInt32",
            Kind::Int32,
            vrs,
            nvr,
            values,
            nvalues,
            |x| x as i32,
        )
    }
}

/// `fmi3SetInt32`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetInt32(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *const i32,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        set_values(
            instance,
            "fmi3SetInt32",
            Kind::Int32,
            vrs,
            nvr,
            values,
            nvalues,
            f64::from,
        )
    }
}

/// `fmi3GetBoolean` (C `bool`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *mut bool,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        get_values(
            instance,
            "fmi3GetBoolean",
            Kind::Boolean,
            vrs,
            nvr,
            values,
            nvalues,
            to_bool,
        )
    }
}

/// `fmi3SetBoolean` (C `bool`, read as bytes so that any non-zero byte is true).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    values: *const u8,
    nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract on the instance and arrays.
    unsafe {
        set_values(
            instance,
            "fmi3SetBoolean",
            Kind::Boolean,
            vrs,
            nvr,
            values,
            nvalues,
            |b| from_bool(b != 0),
        )
    }
}

/// A get/set of a type no variable has: no-op for zero variables, an error otherwise
/// (naming the first value reference).
unsafe fn no_such_type(instance: Inst, func: &'static str, vrs: *const Vr, nvr: usize) -> c_int {
    // SAFETY: the master's contract on the instance and array.
    unsafe {
        with_instance(instance, func, |i| {
            if nvr == 0 {
                return OK;
            }
            let first = abi::slice(vrs, nvr).and_then(|v| v.first().copied());
            i.log(
                ERROR,
                &format!(
                    "{func}: value reference {}: no variable of this type (variables are Float64, Int32 and Boolean)",
                    first.map_or("?".to_string(), |v| v.to_string())
                ),
            );
            ERROR
        })
    }
}

macro_rules! other_types {
    ($($name:ident),* $(,)?) => { $(
        /// Get/set of a type that no variable of this FMU has.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            instance: Inst,
            vrs: *const Vr,
            nvr: usize,
            _values: *mut c_void,
            _nvalues: usize,
        ) -> c_int {
            // SAFETY: the master's contract on the instance and arrays.
            unsafe { no_such_type(instance, stringify!($name), vrs, nvr) }
        }
    )* };
}

other_types!(
    fmi3GetFloat32,
    fmi3SetFloat32,
    fmi3GetInt8,
    fmi3SetInt8,
    fmi3GetUInt8,
    fmi3SetUInt8,
    fmi3GetInt16,
    fmi3SetInt16,
    fmi3GetUInt16,
    fmi3SetUInt16,
    fmi3GetUInt32,
    fmi3SetUInt32,
    fmi3GetInt64,
    fmi3SetInt64,
    fmi3GetUInt64,
    fmi3SetUInt64,
    fmi3GetString,
    fmi3SetString,
);

/// `fmi3GetBinary`: no Binary variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    _value_sizes: *mut usize,
    _values: *mut *const u8,
    _nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract.
    unsafe { no_such_type(instance, "fmi3GetBinary", vrs, nvr) }
}

/// `fmi3SetBinary`: no Binary variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    _value_sizes: *const usize,
    _values: *const *const u8,
    _nvalues: usize,
) -> c_int {
    // SAFETY: the master's contract.
    unsafe { no_such_type(instance, "fmi3SetBinary", vrs, nvr) }
}

/// `fmi3GetClock`: no Clock variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetClock(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    _v: *mut bool,
) -> c_int {
    // SAFETY: the master's contract.
    unsafe { no_such_type(instance, "fmi3GetClock", vrs, nvr) }
}

/// `fmi3SetClock`: no Clock variable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetClock(
    instance: Inst,
    vrs: *const Vr,
    nvr: usize,
    _v: *const bool,
) -> c_int {
    // SAFETY: the master's contract.
    unsafe { no_such_type(instance, "fmi3SetClock", vrs, nvr) }
}

/// Functions of capabilities this FMU does not declare: each logs and returns
/// `fmi3Error`. The parameter lists follow `fmi3FunctionTypes.h` (pointers whose target
/// type does not matter here are `*mut c_void`).
macro_rules! unsupported3 {
    ($($name:ident ( $($arg:ident : $ty:ty),* );)*) => { $(
        /// Not provided by this FMU (logs, `fmi3Error`).
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(instance: Inst $(, $arg: $ty)*) -> c_int {
            $(let _ = $arg;)*
            // SAFETY: the master's contract on `instance`.
            unsafe { unsupported(instance, stringify!($name)) }
        }
    )* };
}

unsupported3! {
    fmi3GetNumberOfVariableDependencies(dependent: Vr, n: *mut usize);
    fmi3GetVariableDependencies(dependent: Vr, a: *mut usize, b: *mut Vr, c: *mut usize, d: *mut c_int, n: usize);
    fmi3GetFMUState(state: *mut *mut c_void);
    fmi3SetFMUState(state: *mut c_void);
    fmi3FreeFMUState(state: *mut *mut c_void);
    fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize);
    fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize);
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void);
    fmi3GetDirectionalDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, s: *const f64, ns: usize, d: *mut f64, nd: usize);
    fmi3GetAdjointDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, s: *const f64, ns: usize, d: *mut f64, nd: usize);
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3GetIntervalDecimal(vrs: *const Vr, n: usize, i: *mut f64, q: *mut c_int);
    fmi3GetIntervalFraction(vrs: *const Vr, n: usize, c: *mut u64, r: *mut u64, q: *mut c_int);
    fmi3GetShiftDecimal(vrs: *const Vr, n: usize, s: *mut f64);
    fmi3GetShiftFraction(vrs: *const Vr, n: usize, c: *mut u64, r: *mut u64);
    fmi3SetIntervalDecimal(vrs: *const Vr, n: usize, i: *const f64);
    fmi3SetIntervalFraction(vrs: *const Vr, n: usize, c: *const u64, r: *const u64);
    fmi3SetShiftDecimal(vrs: *const Vr, n: usize, s: *const f64);
    fmi3SetShiftFraction(vrs: *const Vr, n: usize, c: *const u64, r: *const u64);
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, t: *mut f64);
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(no_set: bool, enter: *mut bool, term: *mut bool);
    fmi3SetTime(time: f64);
    fmi3SetContinuousStates(x: *const f64, n: usize);
    fmi3GetContinuousStateDerivatives(dx: *mut f64, n: usize);
    fmi3GetEventIndicators(z: *mut f64, n: usize);
    fmi3GetContinuousStates(x: *mut f64, n: usize);
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize);
    fmi3GetNumberOfEventIndicators(n: *mut usize);
    fmi3GetNumberOfContinuousStates(n: *mut usize);
    fmi3EnterStepMode();
    fmi3GetOutputDerivatives(vrs: *const Vr, n: usize, o: *const i32, v: *mut f64, nv: usize);
    fmi3ActivateModelPartition(clock: Vr, t: f64);
}
