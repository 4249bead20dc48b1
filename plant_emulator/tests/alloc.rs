//! `Plant::step_frame` allocates nothing after construction, with either solver
//! (a counting global allocator around the stepping loop).

use plant_emulator::engine::{Plant, Solver};
use plant_emulator::ports::Commands;
use plant_emulator::scenario::{Level, Levels, Scenario};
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
fn step_frame_is_allocation_free() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let base = Scenario::load(path).unwrap();
    for (levels, solver) in [
        (Levels::all(Level::Level1), Solver::Fixed),
        (Levels::all(Level::Level2), Solver::Fixed),
        (Levels::all(Level::Level2), Solver::Ode23),
    ] {
        let mut scen = base.clone();
        scen.levels = levels;
        let mut p = Plant::with_solver(&scen, solver);
        p.trim().unwrap();
        let mut cmd = Commands::default();
        p.step_frame(&cmd);
        let before = ALLOCS.load(Ordering::Relaxed);
        for k in 0..3000 {
            // exercise command changes too
            cmd.supply_fraction[0] = if k % 500 < 250 { 1.0 } else { 0.3 };
            cmd.ecs_mode = ((k / 700) % 5) as u8;
            p.step_frame(&cmd);
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{solver:?} {:?}: {} allocations in 3000 frames",
            levels.fcs,
            after - before
        );
    }
}
