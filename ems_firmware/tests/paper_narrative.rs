//! Replays the narrative of the paper's section 3.2 against the stand-in
//! plant (tests/common): a table of beats, each a condition that must
//! become true within a time after the previous beat.
//!
//! > When the total power reaches the activation threshold 105 kW, the EMS
//! > acts by fading the voltages of loads A, B, C and D, and it also commands
//! > the ECS to reduce its power absorption. When this ECS power reduction
//! > is achieved, [...] the ECS power is again reduced and the other loads
//! > are re-energised. Afterwards, the EMS tries to increase again the power
//! > available for the ECS until the activation threshold is reached once
//! > more. This leads to a total absorption with cyclic behaviour.
mod common;

use common::Snap;
use ems_firmware::{CriticalChannel, EcsMode, EmsConfig, SheddableChannel, Strategy};

struct Beat {
    what: &'static str,
    /// Must hold at some snapshot within this many seconds after the previous beat.
    within_s: f64,
    holds: fn(now: &Snap, at_previous_beat: &Snap) -> bool,
}

const PAPER_BEATS: &[Beat] = &[
    Beat {
        what: "the total reaches the 105 kW threshold (IPS switched on at test start)",
        within_s: 200.0,
        holds: |s, _| s.peak_kw > 105.0,
    },
    Beat {
        what: "A, B, C faded to off and D (IPS) faded, never below 50 %",
        within_s: 2.0,
        holds: |s, _| s.abc_at(0.0) && s.any_ips_faded(),
    },
    Beat {
        what: "the ECS commanded to a lower-power mode (low-frequency action)",
        within_s: 5.0,
        holds: |s, _| s.out.ecs_mode > EcsMode::Full,
    },
    Beat {
        what: "the ECS reduction takes effect (ECS power 5 kW under its FULL cap)",
        within_s: 30.0,
        holds: |s, _| s.ecs_kw < 70.0,
    },
    Beat {
        what: "the loads re-energised (A, B, C and all of D back at full supply)",
        within_s: 120.0,
        holds: |s, _| s.out.status.shed_level == 0,
    },
    Beat {
        what: "the EMS raises the ECS again",
        within_s: 120.0,
        holds: |s, _| s.out.ecs_mode < s.prev_ecs_mode,
    },
    Beat {
        what: "the threshold is reached once more: loads faded again",
        within_s: 120.0,
        holds: |s, _| s.out.status.shed_level > 0,
    },
    Beat {
        what: "and the ECS lowered again: the cycle",
        within_s: 60.0,
        holds: |s, _| s.out.ecs_mode > s.prev_ecs_mode,
    },
];

/// The beats that the predictive strategy shares with the paper (it does not
/// cycle: it raises the ECS only when the raise fits under the threshold).
const PREDICTIVE_BEATS: &[Beat] = &[
    Beat {
        what: "D (IPS) faded before it switches on (switch-on guard), never below 50 %",
        within_s: 160.0,
        holds: |s, _| s.any_ips_faded(),
    },
    Beat {
        what: "the ECS commanded to a lower-power mode once the IPS runs",
        within_s: 175.0,
        holds: |s, _| s.t_s >= common::IPS_ON_S && s.out.ecs_mode > EcsMode::Full,
    },
    Beat {
        what: "the ECS reduction takes effect",
        within_s: 30.0,
        holds: |s, _| s.ecs_kw < 70.0,
    },
    Beat {
        what: "the loads that draw re-energised (idle zones may stay pre-faded)",
        within_s: 120.0,
        holds: |s, _| s.drawing_shed == 0,
    },
];

fn replay(strategy: Strategy, beats: &[Beat]) {
    let (snaps, fig) = common::run(EmsConfig::with_strategy(strategy), 600.0);
    // Invariants at every period.
    for s in &snaps {
        for c in CriticalChannel::ALL {
            assert_eq!(
                s.out.supply_fraction(c.channel()).get(),
                1.0,
                "critical {c:?} reduced at {} s",
                s.t_s
            );
        }
        for ch in SheddableChannel::ALL {
            assert!(
                s.supply(ch) >= ch.floor().get(),
                "{ch:?} below its floor at {} s",
                s.t_s
            );
        }
    }
    println!("{strategy:?}: replaying section 3.2 on the stand-in plant");
    let mut i = 0usize;
    let mut prev = snaps[0];
    for beat in beats {
        let deadline = prev.t_s + beat.within_s;
        let found = snaps[i..]
            .iter()
            .position(|s| s.t_s > deadline || (beat.holds)(s, &prev));
        match found.map(|k| (k, snaps[i + k])) {
            Some((k, s)) if s.t_s <= deadline => {
                println!(
                    "  t = {:7.2} s  {}  (total {:.1} kW, ECS {:?} at {:.1} kW)",
                    s.t_s, beat.what, s.total_kw, s.out.ecs_mode, s.ecs_kw
                );
                i += k;
                prev = s;
            }
            _ => panic!(
                "{strategy:?}: not within {} s after t = {:.2} s: {}",
                beat.within_s, prev.t_s, beat.what
            ),
        }
    }
    println!(
        "  figures: peak {:.1} kW (no EMS {:.1}), mean {:.1} kW, {} SSPC switchings, {} ECS mode changes",
        fig.peak_kw, fig.peak_no_ems_kw, fig.mean_kw, fig.sspc_switchings, fig.ecs_mode_changes
    );
}

#[test]
fn paper_logic_replays_section_3_2() {
    replay(Strategy::PaperThreshold, PAPER_BEATS);
}

#[test]
fn predictive_logic_replays_the_shared_beats() {
    replay(Strategy::Predictive, PREDICTIVE_BEATS);
}
