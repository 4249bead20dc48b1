//! Proof that `ems_firmware` is firmware: builds the `#![no_std]` staticlib
//! probe (`nostd_probe/`, its own `#[panic_handler]`, `panic = "abort"`),
//! checks that the archive needs no std/libc symbols, links it into a C
//! program with no C library (`-nostdlib`), runs it on x86_64 Linux, and
//! prints the EMS state size and the code size.
//!
//! The probe is built for the host target (no other target or `rust-src` is
//! needed): `#![no_std]` plus the link without any library is what catches
//! std leaking in.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use ems_firmware::{
    Channel, EcsMode, Ems, EmsConfig, EmsInputs, InputHealth, SspcCardHealth, SspcState, Strategy,
};

fn probe_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("nostd_probe")
}

/// Builds the probe with its own target dir (the outer cargo holds the lock
/// of the workspace's); returns the archive.
fn build_probe() -> PathBuf {
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("nostd_probe");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--manifest-path"])
        .arg(probe_dir().join("Cargo.toml"))
        .env("CARGO_TARGET_DIR", &target)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "the no_std probe failed to build:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lib = target.join("release").join("libems_nostd_probe.a");
    assert!(lib.is_file(), "no archive at {}", lib.display());
    lib
}

fn tool_exists(name: &str) -> bool {
    Command::new(name).arg("--version").output().is_ok()
}

fn nm_symbols(lib: &Path, undefined: bool) -> BTreeSet<String> {
    let flag = if undefined {
        "--undefined-only"
    } else {
        "--defined-only"
    };
    let out = Command::new("nm")
        .args([flag, "--format=posix"])
        .arg(lib)
        .output()
        .expect("nm");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.ends_with(':') && !l.contains('['))
        .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
        .collect()
}

/// Sum of the sizes of `.text*` sections of a file (every member of an archive).
fn text_size(file: &Path) -> u64 {
    let out = Command::new("size")
        .arg("-A")
        .arg(file)
        .output()
        .expect("size");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with(".text"))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        .sum()
}

/// What the probe's `ems_probe_run(_, 200, 450.0)` computes, in-process.
fn expected_probe_result(strategy: Strategy) -> i32 {
    let mut ems = Ems::new(EmsConfig::with_strategy(strategy)).unwrap();
    let mut inputs = EmsInputs::default();
    inputs.generator.available = true;
    inputs.generator.health = InputHealth::Ok;
    inputs.generator.voltage_v = 270.0;
    inputs.generator.current_a = 450.0;
    inputs.sspc_health = SspcCardHealth::all(InputHealth::Ok);
    inputs.ecs.health = InputHealth::Ok;
    inputs.ecs.min_mode_allowed = EcsMode::Min;
    for ch in Channel::ALL {
        inputs.load_mut(ch).unwrap().state = SspcState::On;
    }
    let mut out = *ems.outputs();
    for k in 0..200u64 {
        let now_us = k * 10_000;
        inputs.generator.sample_time_us = now_us;
        inputs.ecs.actual_mode = out.ecs_mode;
        out = ems.step(now_us, &inputs);
    }
    i32::from(out.ecs_mode.raw()) * 16 + i32::from(out.status.shed_level)
}

#[test]
fn nostd_staticlib_builds_links_without_std_and_runs() {
    let lib = build_probe();
    println!("probe archive: {}", lib.display());
    println!(
        "EMS state size: size_of::<Ems>() = {} bytes (of which EmsConfig {} bytes, event log {} x {} bytes); EmsInputs {} bytes, EmsOutputs {} bytes",
        core::mem::size_of::<Ems>(),
        core::mem::size_of::<EmsConfig>(),
        ems_firmware::EVENT_LOG_CAPACITY,
        core::mem::size_of::<ems_firmware::EmsEvent>(),
        core::mem::size_of::<EmsInputs>(),
        core::mem::size_of::<ems_firmware::EmsOutputs>(),
    );

    if tool_exists("nm") {
        let defined = nm_symbols(&lib, false);
        let external: BTreeSet<String> = nm_symbols(&lib, true)
            .difference(&defined)
            .cloned()
            .collect();
        let allowed = ["memcpy", "memmove", "memset", "memcmp", "bcmp"];
        // compiler-rt's C objects in compiler_builtins reference each other
        // (`mulvti3.o` needs `__udivti3`): integer helpers, never std. The
        // freestanding link below is the decisive check for those.
        let compiler_rt = |s: &str| {
            [
                "__udiv",
                "__div",
                "__umod",
                "__mod",
                "__mul",
                "__compilerrt_",
            ]
            .iter()
            .any(|p| s.starts_with(p))
        };
        let foreign: Vec<&String> = external
            .iter()
            .filter(|s| !allowed.contains(&s.as_str()) && !compiler_rt(s))
            .collect();
        println!("undefined symbols of the archive: {external:?}");
        assert!(
            foreign.is_empty(),
            "the probe needs symbols from outside core: {foreign:?}"
        );
        let leaked: Vec<&String> = defined
            .iter()
            .filter(|s| {
                s.contains("3std")
                    || s.contains("rust_eh_personality")
                    || s.contains("__rust_alloc")
            })
            .collect();
        assert!(
            leaked.is_empty(),
            "std/alloc/unwinding symbols in the probe: {leaked:?}"
        );
    } else {
        println!("SKIP symbol check: `nm` (binutils) not found");
    }

    if tool_exists("size") {
        println!(
            "archive .text total (probe + EMS + core + compiler_builtins): {} bytes",
            text_size(&lib)
        );
    }

    if !tool_exists("cc") {
        println!("SKIP freestanding link: no C compiler `cc`");
        return;
    }
    for (strategy, define) in [(Strategy::PaperThreshold, "0"), (Strategy::Predictive, "1")] {
        let exe =
            Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ems_nostd_link_check_{define}"));
        let out = Command::new("cc")
            .args([
                "-O2",
                "-ffreestanding",
                "-fno-builtin",
                "-fno-stack-protector",
            ])
            .args(["-nostdlib", "-static", "-Wl,--gc-sections"])
            .arg(format!("-DPROBE_STRATEGY={define}"))
            .arg("-o")
            .arg(&exe)
            .arg(probe_dir().join("link_check.c"))
            .arg(&lib)
            .output()
            .expect("run cc");
        assert!(
            out.status.success(),
            "linking the probe without any C library failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if define == "0" && tool_exists("size") {
            println!(
                "firmware image .text (probe + EMS + the core it uses, --gc-sections, no libc): {} bytes",
                text_size(&exe)
            );
        }
        if cfg!(all(target_arch = "x86_64", target_os = "linux")) {
            let status = Command::new(&exe)
                .status()
                .expect("run the freestanding program");
            let expected = expected_probe_result(strategy);
            assert_eq!(
                status.code(),
                Some(expected & 0x7f),
                "the freestanding EMS ({strategy:?}) disagrees with the host build"
            );
            println!(
                "freestanding run, {strategy:?}: exit {expected} (ECS mode {}, shed level {})",
                expected / 16,
                expected % 16
            );
        }
    }
}
