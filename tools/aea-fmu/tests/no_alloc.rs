//! `doStep` allocates nothing once instantiated: both FMUs coupled as `aea simulate`
//! couples them, through the FMI 3.0 C interface, over the paper scenario's enabling
//! sequence and the test phase past the EMS's first shedding (179.1 s) and its first ECS
//! mode command (180.1 s), with a counting
//! global allocator armed around each `fmi3DoStep` and each get/set of the exchange.

use aea_fmu::fmi3::*;
use aea_fmu::vars::{Causality, Fmu, Kind, variables};
use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::{CString, c_void};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;
static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout contract, forwarded.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from `System.alloc` with `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded contract.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn resources() -> std::path::PathBuf {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let d = std::env::temp_dir().join(format!("aea-fmu-noalloc-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let scen = std::fs::read_to_string(format!("{root}/paper.toml")).unwrap();
    let scen = scen.replace(
        "mission = \"paper_mission.csv\"",
        "mission = \"mission.csv\"",
    );
    std::fs::write(d.join("scenario.toml"), scen).unwrap();
    std::fs::copy(format!("{root}/paper_mission.csv"), d.join("mission.csv")).unwrap();
    d
}

fn instance(fmu: Fmu, res: &CString) -> *mut c_void {
    let tok = CString::new(fmu.token()).unwrap();
    // SAFETY: valid strings for the call, no callbacks.
    unsafe {
        let i = fmi3InstantiateCoSimulation(
            c"x".as_ptr(),
            tok.as_ptr(),
            res.as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            std::ptr::null_mut(),
        );
        assert!(!i.is_null());
        assert_eq!(
            fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
            0
        );
        assert_eq!(fmi3ExitInitializationMode(i), 0);
        i
    }
}

#[test]
fn do_step_and_the_exchange_do_not_allocate() {
    let res = CString::new(resources().display().to_string()).unwrap();
    let (plant, ems) = (instance(Fmu::Plant, &res), instance(Fmu::Ems, &res));
    let (pv, ev) = (variables(Fmu::Plant), variables(Fmu::Ems));
    let pairs = |from: &[aea_fmu::vars::Var], to: &[aea_fmu::vars::Var], k: Kind| {
        let v: Vec<(u32, u32)> = to
            .iter()
            .filter(|v| v.causality == Causality::Input && v.kind == k)
            .map(|v| (from.iter().find(|s| s.name == v.name).unwrap().vr, v.vr))
            .collect();
        v.into_iter().unzip::<u32, u32, Vec<u32>, Vec<u32>>()
    };
    let kinds = [Kind::Float64, Kind::Int32, Kind::Boolean];
    let p2e: Vec<_> = kinds.iter().map(|k| pairs(&pv, &ev, *k)).collect();
    let e2p: Vec<_> = kinds.iter().map(|k| pairs(&ev, &pv, *k)).collect();
    let (mut f, mut i, mut b) = ([0.0f64; 256], [0i32; 256], [false; 256]);
    let (mut x, mut y, mut z, mut last) = (false, false, false, 0.0);
    let mut shed = false;
    let cmd = pv
        .iter()
        .find(|v| v.name == "equip_furn_supply_cmd")
        .unwrap()
        .vr;
    for k in 0..181_000u64 {
        let t = k as f64 * 0.001;
        ARMED.store(true, Ordering::Relaxed);
        // SAFETY: live instances; arrays at least as long as the counts passed.
        unsafe {
            for (src, dst, links) in [(plant, ems, &p2e), (ems, plant, &e2p)] {
                let (s, d) = &links[0];
                assert_eq!(
                    fmi3GetFloat64(src, s.as_ptr(), s.len(), f.as_mut_ptr(), s.len()),
                    0
                );
                assert_eq!(
                    fmi3SetFloat64(dst, d.as_ptr(), d.len(), f.as_ptr(), d.len()),
                    0
                );
                let (s, d) = &links[1];
                assert_eq!(
                    fmi3GetInt32(src, s.as_ptr(), s.len(), i.as_mut_ptr(), s.len()),
                    0
                );
                assert_eq!(
                    fmi3SetInt32(dst, d.as_ptr(), d.len(), i.as_ptr(), d.len()),
                    0
                );
                let (s, d) = &links[2];
                assert_eq!(
                    fmi3GetBoolean(src, s.as_ptr(), s.len(), b.as_mut_ptr(), s.len()),
                    0
                );
                assert_eq!(
                    fmi3SetBoolean(dst, d.as_ptr(), d.len(), b.as_ptr() as *const u8, d.len()),
                    0
                );
                if src == plant {
                    assert_eq!(
                        fmi3DoStep(ems, t, 0.001, true, &mut x, &mut y, &mut z, &mut last),
                        0
                    );
                }
            }
            assert_eq!(
                fmi3DoStep(plant, t, 0.001, true, &mut x, &mut y, &mut z, &mut last),
                0
            );
        }
        ARMED.store(false, Ordering::Relaxed);
        if k % 1000 == 0 {
            let mut c = [0.0];
            // SAFETY: as above.
            unsafe { fmi3GetFloat64(plant, [cmd].as_ptr(), 1, c.as_mut_ptr(), 1) };
            shed |= c[0] < 1.0;
        }
    }
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed),
        0,
        "allocations in doStep or the exchange"
    );
    assert!(shed, "the window reaches the EMS's first shedding");
    // SAFETY: live instances, freed once.
    unsafe {
        fmi3FreeInstance(plant);
        fmi3FreeInstance(ems);
    }
}
