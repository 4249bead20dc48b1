//! The cost of one `fmi3DoStep` of 1 ms for each FMU, through the C interface itself
//! (the functions of `libaea_fmu.so`, called in-process), with the master's exchange of
//! `aea simulate`'s order: median, p99, p99.9 and max over the enabling sequence and the first
//! 60 s of the test phase of a scenario.
//!
//! ```text
//! cargo run --release -p aea-fmu --example dostep_cost -- [RESOURCES_DIR] [UNTIL_S]
//! ```
//! `RESOURCES_DIR` holds `scenario.toml` and `mission.csv` (an unpacked FMU's `resources/`;
//! default: packs `scenarios/paper.toml` into a temporary folder).

use aea_fmu::fmi3::*;
use aea_fmu::vars::{Causality, Fmu, Kind, variables};
use std::ffi::CString;
use std::time::Instant;

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() as f64 - 1.0) * q).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let res = match args.get(1) {
        Some(d) => std::path::PathBuf::from(d),
        None => {
            let d = std::env::temp_dir().join(format!("aea-fmu-cost-{}", std::process::id()));
            std::fs::create_dir_all(&d).expect("temp dir");
            let scen =
                std::fs::read_to_string("scenarios/paper.toml").expect("scenarios/paper.toml");
            let scen = scen.replace(
                "mission = \"paper_mission.csv\"",
                "mission = \"mission.csv\"",
            );
            std::fs::write(d.join("scenario.toml"), scen).expect("write");
            std::fs::copy("scenarios/paper_mission.csv", d.join("mission.csv")).expect("copy");
            d
        }
    };
    let until_s: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(210.0);
    let res_c = CString::new(res.display().to_string()).expect("path");
    let inst = |fmu: Fmu| {
        let tok = CString::new(fmu.token()).expect("token");
        let name = CString::new(fmu.model_identifier()).expect("name");
        // SAFETY: valid C strings for the call; no callbacks.
        let i = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                tok.as_ptr(),
                res_c.as_ptr(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                None,
                std::ptr::null_mut(),
            )
        };
        assert!(!i.is_null(), "instantiate {fmu:?}");
        // SAFETY: a live instance.
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0),
                0
            );
            assert_eq!(fmi3ExitInitializationMode(i), 0);
        }
        i
    };
    let (plant, ems) = (inst(Fmu::Plant), inst(Fmu::Ems));
    let pv = variables(Fmu::Plant);
    let ev = variables(Fmu::Ems);
    let link = |from: &[aea_fmu::vars::Var], to: &[aea_fmu::vars::Var], kind: Kind| {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for v in to
            .iter()
            .filter(|v| v.causality == Causality::Input && v.kind == kind)
        {
            let s = from.iter().find(|s| s.name == v.name).expect("connected");
            a.push(s.vr);
            b.push(v.vr);
        }
        (a, b)
    };
    let kinds = [Kind::Float64, Kind::Int32, Kind::Boolean];
    let p2e: Vec<_> = kinds.iter().map(|k| link(&pv, &ev, *k)).collect();
    let e2p: Vec<_> = kinds.iter().map(|k| link(&ev, &pv, *k)).collect();
    let (mut f64s, mut i32s, mut bools) = (vec![0.0f64; 256], vec![0i32; 256], vec![false; 256]);
    let mut flags = [false; 3];
    let mut last = 0.0;
    let n = (until_s / 0.001).round() as u64;
    let (mut tp, mut te) = (
        Vec::with_capacity(n as usize),
        Vec::with_capacity(n as usize),
    );
    // SAFETY (every call below): live instances, arrays of the lengths passed.
    let copy = |(src, dst): (*mut std::ffi::c_void, *mut std::ffi::c_void),
                links: &[(Vec<u32>, Vec<u32>)],
                f64s: &mut [f64],
                i32s: &mut [i32],
                bools: &mut [bool]| unsafe {
        let (a, b) = &links[0];
        assert_eq!(
            fmi3GetFloat64(src, a.as_ptr(), a.len(), f64s.as_mut_ptr(), a.len()),
            0
        );
        assert_eq!(
            fmi3SetFloat64(dst, b.as_ptr(), b.len(), f64s.as_ptr(), b.len()),
            0
        );
        let (a, b) = &links[1];
        assert_eq!(
            fmi3GetInt32(src, a.as_ptr(), a.len(), i32s.as_mut_ptr(), a.len()),
            0
        );
        assert_eq!(
            fmi3SetInt32(dst, b.as_ptr(), b.len(), i32s.as_ptr(), b.len()),
            0
        );
        let (a, b) = &links[2];
        assert_eq!(
            fmi3GetBoolean(src, a.as_ptr(), a.len(), bools.as_mut_ptr(), a.len()),
            0
        );
        assert_eq!(
            fmi3SetBoolean(
                dst,
                b.as_ptr(),
                b.len(),
                bools.as_ptr() as *const u8,
                b.len()
            ),
            0
        );
    };
    for f in 0..n {
        let t = f as f64 * 0.001;
        copy((plant, ems), &p2e, &mut f64s, &mut i32s, &mut bools);
        let t0 = Instant::now();
        // SAFETY: live instance, valid out pointers.
        let s = unsafe {
            let [a, b, c] = &mut flags;
            fmi3DoStep(ems, t, 0.001, true, a, b, c, &mut last)
        };
        te.push(t0.elapsed().as_secs_f64() * 1e6);
        assert_eq!(s, 0);
        copy((ems, plant), &e2p, &mut f64s, &mut i32s, &mut bools);
        let t0 = Instant::now();
        // SAFETY: as above.
        let s = unsafe {
            let [a, b, c] = &mut flags;
            fmi3DoStep(plant, t, 0.001, true, a, b, c, &mut last)
        };
        tp.push(t0.elapsed().as_secs_f64() * 1e6);
        assert_eq!(s, 0);
    }
    for (name, v) in [("plant", &mut tp), ("ems", &mut te)] {
        let max = v.iter().cloned().fold(0.0, f64::max);
        println!(
            "{name}: fmi3DoStep(h = 1 ms) over {n} steps: median {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
            percentile(v, 0.5),
            percentile(v, 0.99),
            percentile(v, 0.999),
            max
        );
    }
    // SAFETY: live instances, freed once.
    unsafe {
        fmi3Terminate(plant);
        fmi3Terminate(ems);
        fmi3FreeInstance(plant);
        fmi3FreeInstance(ems);
    }
}
