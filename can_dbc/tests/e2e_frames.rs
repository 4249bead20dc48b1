//! E2E on every protected message of the DBC: bit flips, stale counters, and agreement
//! with an independent implementation (the `autosar-e2e` crate).

use autosar_e2e::E2EProfile;
use autosar_e2e::profile11::{Profile11, Profile11Config, Profile11IdMode};
use can_dbc::MESSAGES;
use can_dbc::e2e::{E2eReceiver, E2eSender, E2eStatus};

fn protected() -> impl Iterator<Item = &'static can_dbc::MessageMeta> {
    MESSAGES.iter().filter(|m| m.is_protected())
}

#[test]
fn the_contract_protects_what_the_issue_names() {
    for name in [
        "EPGS_Status",
        "HVDC_BusStatus",
        "EMS_SspcCmdCab",
        "EMS_SspcCmdIps",
        "SSPC_CabState",
        "SSPC_IpsState",
        "SSPC_EssState",
        "EMS_EcsCmd",
        "EMS_Heartbeat",
        "ECS_Status",
    ] {
        let m = can_dbc::codec::message_by_name(name).unwrap();
        assert!(m.is_protected(), "{name} must be E2E protected");
        assert_eq!(m.signals[0].name, "E2E_Crc");
        assert_eq!(
            (m.signals[1].name, m.signals[1].start_bit, m.signals[1].size),
            ("E2E_Counter", 8, 4)
        );
        assert_eq!(
            (m.signals[2].name, m.signals[2].start_bit, m.signals[2].size),
            ("E2E_DataIdNibble", 12, 4)
        );
    }
    let mut ids: Vec<u16> = protected().map(|m| m.e2e_data_id).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), protected().count(), "data IDs must be unique");
}

#[test]
fn every_single_bit_flip_is_a_crc_error() {
    for m in protected() {
        let mut tx = E2eSender::new(m.e2e_data_id);
        let mut frame = vec![0u8; m.dlc as usize];
        for (i, b) in frame.iter_mut().enumerate().skip(2) {
            *b = (i as u8).wrapping_mul(37) ^ 0xA5;
        }
        tx.protect(&mut frame).unwrap();
        assert_eq!(
            E2eReceiver::new(m.e2e_data_id, 3).check(Some(&frame)),
            E2eStatus::Ok
        );
        for bit in 0..frame.len() * 8 {
            let mut bad = frame.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            let status = E2eReceiver::new(m.e2e_data_id, 3).check(Some(&bad));
            assert_eq!(status, E2eStatus::WrongCrc, "{} bit {bit}", m.name);
        }
    }
}

#[test]
fn stale_and_old_counters_are_reported() {
    for m in protected() {
        let mut tx = E2eSender::new(m.e2e_data_id);
        let mut rx = E2eReceiver::new(m.e2e_data_id, 2);
        let frames: Vec<Vec<u8>> = (0..6)
            .map(|_| {
                let mut f = vec![0u8; m.dlc as usize];
                tx.protect(&mut f).unwrap();
                f
            })
            .collect();
        assert_eq!(rx.check(Some(&frames[0])), E2eStatus::Ok);
        assert_eq!(
            rx.check(Some(&frames[0])),
            E2eStatus::Repeated,
            "{}",
            m.name
        );
        assert_eq!(
            rx.check(Some(&frames[2])),
            E2eStatus::OkSomeLost,
            "{}",
            m.name
        );
        assert_eq!(
            rx.check(Some(&frames[5])),
            E2eStatus::WrongSequence,
            "{}",
            m.name
        );
        assert_eq!(
            rx.check(Some(&frames[1])),
            E2eStatus::WrongSequence,
            "{} replayed old frame",
            m.name
        );
        assert_eq!(rx.check(None), E2eStatus::NoNewData);
    }
}

#[test]
fn crc_agrees_with_autosar_e2e_crate() {
    for m in protected() {
        let config = Profile11Config {
            mode: Profile11IdMode::Nibble,
            data_id: m.e2e_data_id,
            data_length: m.dlc * 8,
            max_delta_counter: 3,
            ..Default::default()
        };
        let mut theirs = Profile11::new(config).unwrap();
        let mut ours = E2eSender::new(m.e2e_data_id);
        for k in 0..40u8 {
            let mut a = vec![0u8; m.dlc as usize];
            for (i, b) in a.iter_mut().enumerate().skip(2) {
                *b = k.wrapping_mul(29).wrapping_add((i as u8).wrapping_mul(101));
            }
            let mut b = a.clone();
            theirs.protect(&mut a).unwrap();
            ours.protect(&mut b).unwrap();
            assert_eq!(a, b, "{} frame {k}", m.name);
        }
    }
}
