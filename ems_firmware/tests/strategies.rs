//! The two strategies on the stand-in plant (tests/common): peak, mean,
//! switchings, ECS mode changes. Prints the comparison table; asserts that
//! the strategy beyond the paper holds the peak lower (at most 108 kW) with
//! fewer ECS mode changes, and that neither reduces a critical load.
mod common;

use common::{Figures, Snap};
use ems_firmware::{EmsConfig, SheddableChannel, Strategy};

fn per_channel_switchings(snaps: &[Snap]) -> [u32; 7] {
    let mut per = [0u32; 7];
    let mut prev = [1.0f32; 7]; // everything starts at full supply
    for s in snaps {
        for ch in SheddableChannel::ALL {
            if s.supply(ch) != prev[ch.index()] {
                per[ch.index()] += 1;
                prev[ch.index()] = s.supply(ch);
            }
        }
    }
    per
}

fn print_row(name: &str, f: &Figures, per: &[u32; 7]) {
    println!(
        "| {name:<15} | {:>7.1} | {:>12.1} | {:>7.1} | {:>8} | {:>9} | {:>7.3} | {:>8.1} | {:?}",
        f.peak_kw,
        f.peak_after_switch_on_kw,
        f.mean_kw,
        f.sspc_switchings,
        f.ecs_mode_changes,
        f.time_above_s,
        f.ecs_min_kw,
        per
    );
}

#[test]
fn predictive_beats_the_paper_on_peak_and_ecs_mode_changes() {
    let end_s = 600.0;
    let (paper_snaps, paper) =
        common::run(EmsConfig::with_strategy(Strategy::PaperThreshold), end_s);
    let (pred_snaps, pred) = common::run(EmsConfig::with_strategy(Strategy::Predictive), end_s);
    println!(
        "stand-in plant, 0..{end_s} s, test phase from {} s; no EMS peak {:.1} kW",
        common::IPS_ON_S,
        paper.peak_no_ems_kw
    );
    println!(
        "| strategy        | peak kW | peak >151 s | mean kW | SSPC sw. | ECS modes | >105 s  | ECS min  | per channel 0..6"
    );
    print_row(
        "PaperThreshold",
        &paper,
        &per_channel_switchings(&paper_snaps),
    );
    print_row("Predictive", &pred, &per_channel_switchings(&pred_snaps));
    // For the record: what the switch-on guard contributes.
    let mut no_guard = EmsConfig::with_strategy(Strategy::Predictive);
    no_guard.predictive.switch_on_guard = false;
    let (ng_snaps, ng) = common::run(no_guard, end_s);
    print_row("Pred., no guard", &ng, &per_channel_switchings(&ng_snaps));
    assert_eq!(ng.critical_reductions, 0);

    assert_eq!(paper.critical_reductions, 0);
    assert_eq!(pred.critical_reductions, 0);
    assert_eq!(
        paper.sspc_switchings,
        per_channel_switchings(&paper_snaps).iter().sum::<u32>()
    );
    assert_eq!(
        pred.sspc_switchings,
        per_channel_switchings(&pred_snaps).iter().sum::<u32>()
    );
    assert!(
        pred.peak_kw < paper.peak_kw,
        "predictive peak {:.1} vs paper {:.1}",
        pred.peak_kw,
        paper.peak_kw
    );
    assert!(
        pred.peak_kw <= 108.0,
        "predictive peak {:.1} kW above the 108 kW target",
        pred.peak_kw
    );
    // Switchings are not asserted here: with the ECS held at its comfort
    // floor (ECO3) the stand-in's 16 kW manoeuvres every 25 s cross the
    // threshold, and the predictive strategy catches each of them with a shed
    // and a restore of A, B, C (about 200 switchings against the paper's 180;
    // on the plant emulator it is the other way round, docs/ems.md). The
    // issue's criterion is "better on peak or on switchings": the peak is.
    assert!(pred.ecs_mode_changes < paper.ecs_mode_changes);
    // Both keep the mean near the threshold's range, far under the no-EMS peak.
    assert!(paper.mean_kw < 105.0 && pred.mean_kw < 105.0);
}
