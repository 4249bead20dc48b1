//! The loop and its accounting allocate nothing per frame: a counting global allocator
//! watches a stretch of frames (wait, end, and the histograms behind them).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is
// an atomic, so the allocator stays thread-safe.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller upholds GlobalAlloc::alloc's contract, passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from System.alloc with this layout (see alloc above).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded contract, as for alloc.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn frames_and_accounting_do_not_allocate() {
    let cfg = aea_rt::PeriodicConfig::every_ns(100_000);
    let mut p = aea_rt::Periodic::new(cfg).unwrap();
    let mut h = aea_rt::LatencyHist::new();
    // Warm-up frame outside the count.
    let f = p.wait();
    p.end(&f);
    let before = ALLOCS.load(Ordering::Relaxed);
    for i in 0..200u64 {
        let f = p.wait();
        h.record_ns(i * 977 + 1);
        p.end(&f);
    }
    // Values far apart, over the whole range.
    for ns in [
        1u64,
        1_000,
        1_000_000,
        1_000_000_000,
        59_000_000_000,
        u64::MAX,
    ] {
        h.record_ns(ns);
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "allocations in the loop");
    assert_eq!(p.stats().frames, 201);
}
