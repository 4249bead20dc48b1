//! The host on the test FMU of `hil_tests/fmus/` (built here with gcc through
//! `hil_tests/fmu_build.py`), FMI 2.0 and 3.0: instantiation with parameters, the
//! outputs of a step, steps that allocate nothing on the host's side (a counting
//! allocator: this binary holds this one test only), a failing step's message.

mod common;

use aea_fmi_host::HOST;
use common::{block, build};
use plant_emulator::external::{ExternalHost, ParamValue};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts the calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` was allocated by `System` with layout `l`.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn both_versions_step_without_allocating_and_fail_with_the_fmus_message() {
    let dir = tempfile::tempdir().unwrap();
    for fmi in [2u8, 3] {
        let fmu = build(dir.path(), fmi, "");
        let b = block(
            fmu.clone(),
            vec![
                ("p_nominal_w", ParamValue::Real(1000.0)),
                ("fail_at_s", ParamValue::Integer(2)),
            ],
        );
        let (mut m, y0) = HOST.instantiate(&b, 0.0, &[0.0, 0.0]).unwrap();
        assert_eq!(y0, vec![0.0], "FMI {fmi}: no supply at initialisation");
        let mut y = [0.0];
        m.do_step(0.0, 0.01, &[270.0, 0.0], &mut y).unwrap();
        assert_eq!(y[0], 1000.0, "FMI {fmi}");
        m.do_step(0.01, 0.01, &[135.0, 2.0], &mut y).unwrap();
        assert!(
            (y[0] - 1000.0 * 0.25 * 0.7).abs() < 1e-9,
            "FMI {fmi}: {}",
            y[0]
        );
        let before = ALLOCS.load(Ordering::Relaxed);
        let mut t = 0.02;
        for _ in 0..150 {
            m.do_step(t, 0.01, &[270.0, 1.0], &mut y).unwrap();
            t += 0.01;
        }
        let n = ALLOCS.load(Ordering::Relaxed) - before;
        assert_eq!(n, 0, "FMI {fmi}: {n} allocations in 150 doSteps");
        // fail_at_s = 2: the step reaching 2 s fails with the FMU's logged message
        let mut err = None;
        for _ in 0..100 {
            if let Err(e) = m.do_step(t, 0.01, &[270.0, 0.0], &mut y) {
                err = Some(e);
                break;
            }
            t += 0.01;
        }
        let e = err.expect("the step reaching fail_at_s fails").message;
        assert!(e.contains(&fmu.display().to_string()), "{e}");
        assert!(
            e.contains("doStep") && e.contains("fail_at_s reached"),
            "{e}"
        );
    }
    let (count, total_ns, max_ns) = aea_fmi_host::do_step_stats();
    assert!(count >= 2 * 152 && total_ns > 0 && max_ns > 0);
}
