//! The stall witness on a real CPU: a frame that really computes for 6 ms is still
//! compute-caused (our own spinning at a lower priority never holds the witness off).
//! Needs `SCHED_FIFO` and pinning to CPU 0 (root or `CAP_SYS_NICE`), so it is
//! `#[ignore]`d; `make test` runs it explicitly where the scheduler grants them
//! (`make rt-test`: `cargo test -p aea-rt --test witness -- --ignored`), and
//! there a refused set-up fails the test.

use aea_rt::os::{RtConfig, thread_cpu_ns};
use aea_rt::{OverrunCause, Periodic, PeriodicConfig, StallWitness};
use std::sync::Arc;

#[test]
#[ignore = "needs SCHED_FIFO and pinning (root or CAP_SYS_NICE): make rt-test"]
fn real_compute_stays_compute_with_a_witness() {
    let setup = aea_rt::os::apply(&RtConfig {
        priority: Some(50),
        cpu: Some(0),
        lock_memory: false,
    });
    assert!(
        setup.fifo && setup.cpu == Some(0),
        "SCHED_FIFO or pinning to CPU 0 refused: {:?}",
        setup.warnings
    );
    let w = match StallWitness::spawn(setup.cpu, setup.priority) {
        Ok(w) => Arc::new(w),
        Err(e) => panic!("witness refused although the loop got FIFO: {e}"),
    };
    assert_eq!(
        w.placement(),
        (0, 50 + aea_rt::witness::PRIORITY_ABOVE_LOOP)
    );
    let mut p = Periodic::new(PeriodicConfig::every_ns(1_000_000))
        .unwrap_or_else(|e| panic!("{e}"))
        .with_witness(Arc::clone(&w));
    let f = p.wait();
    let cpu0 = thread_cpu_ns();
    while thread_cpu_ns() - cpu0 < 6_000_000 {
        std::hint::spin_loop();
    }
    let cause = p.end(&f);
    // Back to the normal scheduler before asserting.
    // SAFETY: a valid sched_param for SCHED_OTHER (priority 0) on the calling thread.
    unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
    }
    assert_eq!(
        cause,
        Some(OverrunCause::Compute),
        "{:?}",
        p.stats().overrun_log
    );
    assert_eq!(p.stats().counts.overruns_compute, 1);
}
