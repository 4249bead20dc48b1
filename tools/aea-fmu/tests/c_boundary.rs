//! The C interfaces called as a master would: bad pointers, tokens, value references,
//! types, values and states give an error status and one logged message, never a panic.

use aea_fmu::abi::{self, ERROR, FATAL, OK};
use aea_fmu::vars::{Fmu, variables};
use aea_fmu::{fmi2, fmi3};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::Mutex;

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

unsafe extern "C" fn log3(
    _env: *mut c_void,
    status: c_int,
    _cat: *const c_char,
    msg: *const c_char,
) {
    // SAFETY: the FMU passes a NUL-terminated message.
    let m = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    LOG.lock().unwrap().push(format!("{status}: {m}"));
}

fn take_log() -> Vec<String> {
    std::mem::take(&mut *LOG.lock().unwrap())
}

fn vr(fmu: Fmu, name: &str) -> u32 {
    variables(fmu)
        .into_iter()
        .find(|v| v.name == name)
        .unwrap()
        .vr
}

fn ems3() -> *mut c_void {
    let tok = CString::new(Fmu::Ems.token()).unwrap();
    // SAFETY: valid strings, a valid callback.
    unsafe {
        fmi3::fmi3InstantiateCoSimulation(
            c"ems".as_ptr(),
            tok.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(log3),
            std::ptr::null_mut(),
        )
    }
}

#[test]
fn fmi3_errors_are_statuses_with_messages() {
    let _g = LOG.lock().map(|mut l| l.clear());
    // SAFETY (whole test): the pointers passed are ours or deliberately null.
    unsafe {
        // An unknown token: null and a message.
        let i = fmi3::fmi3InstantiateCoSimulation(
            c"x".as_ptr(),
            c"{nope}".as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(log3),
            std::ptr::null_mut(),
        );
        assert!(i.is_null());
        assert!(take_log().iter().any(|m| m.contains("{nope}")));
        // The plant without resources: null and a message.
        let tok = CString::new(Fmu::Plant.token()).unwrap();
        let i = fmi3::fmi3InstantiateCoSimulation(
            c"p".as_ptr(),
            tok.as_ptr(),
            c"/nonexistent/".as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(log3),
            std::ptr::null_mut(),
        );
        assert!(i.is_null());
        assert!(take_log().iter().any(|m| m.contains("/nonexistent/")));
        // A null instance.
        assert_eq!(
            fmi3::fmi3DoStep(
                std::ptr::null_mut(),
                0.0,
                0.001,
                true,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut()
            ),
            ERROR
        );

        let i = ems3();
        assert!(!i.is_null());
        // doStep before initialisation.
        assert_eq!(
            fmi3::fmi3DoStep(
                i,
                0.0,
                0.001,
                true,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut()
            ),
            ERROR
        );
        assert!(take_log().iter().any(|m| m.contains("fmi3DoStep")));
        fmi3::fmi3Reset(i);
        // A start time other than 0.
        assert_eq!(
            fmi3::fmi3EnterInitializationMode(i, false, 0.0, 5.0, false, 0.0),
            ERROR
        );
        fmi3::fmi3Reset(i);
        assert_eq!(
            fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
            OK
        );
        // Unknown vr, wrong type, output set, NaN, null array, length mismatch.
        let mut x = [0.0f64; 2];
        let bad = [99_999u32];
        assert_eq!(
            fmi3::fmi3GetFloat64(i, bad.as_ptr(), 1, x.as_mut_ptr(), 1),
            ERROR
        );
        assert!(take_log().iter().any(|m| m.contains("99999")));
        // After an error, only reset, terminate or free.
        assert_eq!(
            fmi3::fmi3GetFloat64(i, bad.as_ptr(), 0, x.as_mut_ptr(), 0),
            ERROR
        );
        assert!(take_log().iter().any(|m| m.contains("Failed")));
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        let mode = [vr(Fmu::Ems, "ecs_mode")];
        assert_eq!(
            fmi3::fmi3SetFloat64(i, mode.as_ptr(), 1, x.as_ptr(), 1),
            ERROR
        );
        assert!(
            take_log()
                .iter()
                .any(|m| m.contains("ecs_mode") && m.contains("Int32"))
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        let out = [vr(Fmu::Ems, "ecs_mode_cmd")];
        let m = [2i32];
        assert_eq!(fmi3::fmi3SetInt32(i, out.as_ptr(), 1, m.as_ptr(), 1), ERROR);
        assert!(
            take_log()
                .iter()
                .any(|m| m.contains("ecs_mode_cmd") && m.contains("output"))
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        let v = [vr(Fmu::Ems, "gen_voltage_v")];
        let nan = [f64::NAN];
        assert_eq!(
            fmi3::fmi3SetFloat64(i, v.as_ptr(), 1, nan.as_ptr(), 1),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        assert_eq!(
            fmi3::fmi3GetFloat64(i, v.as_ptr(), 1, std::ptr::null_mut(), 1),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        assert_eq!(
            fmi3::fmi3GetFloat64(i, v.as_ptr(), 1, x.as_mut_ptr(), 2),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        // A type no variable has; zero variables is fine.
        assert_eq!(
            fmi3::fmi3GetUInt8(i, v.as_ptr(), 1, x.as_mut_ptr() as *mut c_void, 1),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        assert_eq!(
            fmi3::fmi3GetUInt8(i, std::ptr::null(), 0, std::ptr::null_mut(), 0),
            OK
        );
        // A bad parameter refuses initialisation with its name.
        let strat = [vr(Fmu::Ems, "ems_strategy")];
        assert_eq!(
            fmi3::fmi3SetInt32(i, strat.as_ptr(), 1, [9i32].as_ptr(), 1),
            OK
        );
        assert_eq!(fmi3::fmi3ExitInitializationMode(i), ERROR);
        assert!(take_log().iter().any(|m| m.contains("ems_strategy")));
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        assert_eq!(fmi3::fmi3ExitInitializationMode(i), OK);
        // Steps: not whole frames, not from the FMU's time; then good ones.
        let mut last = -1.0;
        assert_eq!(
            fmi3::fmi3DoStep(
                i,
                0.0,
                0.0005,
                true,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                &mut last
            ),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        fmi3::fmi3ExitInitializationMode(i);
        assert_eq!(
            fmi3::fmi3DoStep(
                i,
                1.0,
                0.001,
                true,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                &mut last
            ),
            ERROR
        );
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        fmi3::fmi3ExitInitializationMode(i);
        let (mut a, mut b, mut c) = (true, true, true);
        assert_eq!(
            fmi3::fmi3DoStep(i, 0.0, 0.005, true, &mut a, &mut b, &mut c, &mut last),
            OK
        );
        assert_eq!((a, b, c, last), (false, false, false, 0.005));
        // Parameters are fixed after initialisation.
        assert_eq!(
            fmi3::fmi3SetInt32(i, strat.as_ptr(), 1, [1i32].as_ptr(), 1),
            ERROR
        );
        // After an error only reset/terminate/free: doStep refuses.
        assert_eq!(
            fmi3::fmi3DoStep(i, 0.005, 0.001, true, &mut a, &mut b, &mut c, &mut last),
            ERROR
        );
        assert_eq!(fmi3::fmi3Terminate(i), OK);
        // Unsupported capabilities say so.
        assert_eq!(fmi3::fmi3GetFMUState(i, std::ptr::null_mut()), ERROR);
        assert!(
            take_log()
                .iter()
                .any(|m| m.contains("fmi3GetFMUState") && m.contains("not provided"))
        );
        fmi3::fmi3FreeInstance(i);
    }
}

#[test]
fn a_panic_does_not_cross_the_boundary() {
    let i = ems3();
    // SAFETY: `i` is a live instance of ours.
    let s = unsafe { abi::with_instance(i, "test", |_| panic!("deliberate")) };
    assert_eq!(s, FATAL);
    assert!(take_log().iter().any(|m| m.contains("deliberate")));
    // SAFETY: as above, freed once.
    unsafe { fmi3::fmi3FreeInstance(i) };
}

// A variadic FMI 2.0 logger cannot be written in stable Rust: FMPy's (C) logger receives
// the FMI 2.0 messages in hil_tests/test_fmi_export.py.

#[test]
fn fmi2_errors_are_statuses_with_messages() {
    let cb = fmi2::CallbackFunctions {
        logger: None,
        allocate_memory: std::ptr::null_mut(),
        free_memory: std::ptr::null_mut(),
        step_finished: std::ptr::null_mut(),
        component_environment: std::ptr::null_mut(),
    };
    let tok = CString::new(Fmu::Ems.token()).unwrap();
    // SAFETY (whole test): the pointers passed are ours or deliberately null.
    unsafe {
        // Model exchange refused.
        assert!(
            fmi2::fmi2Instantiate(c"e".as_ptr(), 0, tok.as_ptr(), std::ptr::null(), &cb, 0, 0)
                .is_null()
        );
        // A resource location that is not a file URI.
        assert!(
            fmi2::fmi2Instantiate(
                c"e".as_ptr(),
                1,
                tok.as_ptr(),
                c"http://x/".as_ptr(),
                &cb,
                0,
                0
            )
            .is_null()
        );
        let i = fmi2::fmi2Instantiate(c"e".as_ptr(), 1, tok.as_ptr(), std::ptr::null(), &cb, 0, 0);
        assert!(!i.is_null());
        assert_eq!(fmi2::fmi2SetupExperiment(i, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2::fmi2EnterInitializationMode(i), OK);
        let b = [vr(Fmu::Ems, "icing")];
        assert_eq!(fmi2::fmi2SetBoolean(i, b.as_ptr(), 1, [1].as_ptr()), OK);
        let mut got = [0 as c_int];
        assert_eq!(fmi2::fmi2GetBoolean(i, b.as_ptr(), 1, got.as_mut_ptr()), OK);
        assert_eq!(got, [1]);
        let st = [vr(Fmu::Ems, "ecs_state")];
        assert_eq!(
            fmi2::fmi2SetInteger(i, st.as_ptr(), 1, [9].as_ptr()),
            ERROR,
            "SSPC state 9"
        );
        fmi2::fmi2Reset(i);
        fmi2::fmi2EnterInitializationMode(i);
        assert_eq!(fmi2::fmi2ExitInitializationMode(i), OK);
        assert_eq!(fmi2::fmi2DoStep(i, 0.0, 0.002, 1), OK);
        assert_eq!(
            fmi2::fmi2DoStep(i, 0.0, 0.001, 1),
            ERROR,
            "not from the FMU's time"
        );
        assert_eq!(fmi2::fmi2Terminate(i), OK);
        assert_eq!(fmi2::fmi2GetFMUstate(i, std::ptr::null_mut()), ERROR);
        fmi2::fmi2FreeInstance(i);
    }
}

#[test]
fn plant_parameters_start_at_the_scenario_and_are_checked() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let d = std::env::temp_dir().join(format!("aea-fmu-params-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let scen = std::fs::read_to_string(format!("{root}/paper.toml")).unwrap();
    let scen = scen.replace(
        "mission = \"paper_mission.csv\"",
        "mission = \"mission.csv\"",
    );
    std::fs::write(d.join("scenario.toml"), scen).unwrap();
    std::fs::copy(format!("{root}/paper_mission.csv"), d.join("mission.csv")).unwrap();
    let res = CString::new(format!("{}/", d.display())).unwrap();
    let tok = CString::new(Fmu::Plant.token()).unwrap();
    // SAFETY (whole test): valid strings and arrays, a live instance.
    unsafe {
        let i = fmi3::fmi3InstantiateCoSimulation(
            c"p".as_ptr(),
            tok.as_ptr(),
            res.as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(log3),
            std::ptr::null_mut(),
        );
        assert!(!i.is_null());
        assert_eq!(
            fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
            OK
        );
        let rating = [vr(Fmu::Plant, "epgs_rating_kw")];
        let volts = [vr(Fmu::Plant, "epgs_voltage_v")];
        let mut x = [0.0];
        assert_eq!(
            fmi3::fmi3GetFloat64(i, rating.as_ptr(), 1, x.as_mut_ptr(), 1),
            OK
        );
        assert_eq!(x, [160.0], "the paper scenario's rating");
        assert_eq!(
            fmi3::fmi3SetFloat64(i, volts.as_ptr(), 1, [100.0].as_ptr(), 1),
            OK
        );
        assert_eq!(fmi3::fmi3ExitInitializationMode(i), ERROR);
        assert!(take_log().iter().any(|m| m.contains("epgs_voltage_v")));
        fmi3::fmi3Reset(i);
        fmi3::fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0);
        // A bus at 250 V instead of 270 V: the plant is rebuilt with it.
        assert_eq!(
            fmi3::fmi3SetFloat64(i, volts.as_ptr(), 1, [250.0].as_ptr(), 1),
            OK
        );
        assert_eq!(fmi3::fmi3ExitInitializationMode(i), OK);
        let mut last = 0.0;
        let (mut a, mut b, mut c) = (false, false, false);
        assert_eq!(
            fmi3::fmi3DoStep(i, 0.0, 1.0, true, &mut a, &mut b, &mut c, &mut last),
            OK
        );
        let v = [vr(Fmu::Plant, "gen_voltage_v")];
        assert_eq!(
            fmi3::fmi3GetFloat64(i, v.as_ptr(), 1, x.as_mut_ptr(), 1),
            OK
        );
        assert!((x[0] - 250.0).abs() < 5.0, "bus at {} V", x[0]);
        fmi3::fmi3FreeInstance(i);
    }
}
