//! Unit tests of the MF4 writer: blocks walked by their links, records decoded by hand.

use super::*;

fn u64_at(b: &[u8], at: u64) -> u64 {
    u64::from_le_bytes(b[at as usize..at as usize + 8].try_into().unwrap())
}

fn id_at(b: &[u8], at: u64) -> &[u8] {
    &b[at as usize..at as usize + 4]
}

/// Link `i` of the block at `at`.
fn link(b: &[u8], at: u64, i: usize) -> u64 {
    u64_at(b, at + 24 + 8 * i as u64)
}

fn text(b: &[u8], at: u64) -> String {
    let len = u64_at(b, at + 8) as usize;
    let d = &b[at as usize + 24..at as usize + len];
    String::from_utf8(d.iter().copied().take_while(|&c| c != 0).collect()).unwrap()
}

/// Names of a CN chain.
fn names(b: &[u8], mut cn: u64) -> Vec<String> {
    let mut v = Vec::new();
    while cn != 0 {
        assert_eq!(id_at(b, cn), b"##CN");
        v.push(text(b, link(b, cn, 2)));
        cn = link(b, cn, 0);
    }
    v
}

fn frame(stamp_us: u64, id: u32, extended: bool, data: &[u8]) -> LoggedFrame {
    let mut bytes = [0; 8];
    bytes[..data.len()].copy_from_slice(data);
    LoggedFrame {
        stamp_us,
        id,
        extended,
        dlc: data.len() as u8,
        bytes,
    }
}

#[test]
fn blocks_link_up_and_records_hold_the_values() {
    let chans = [
        Channel {
            name: "t_s",
            unit: "s",
            comment: "time",
        },
        Channel {
            name: "p_kw",
            unit: "kW",
            comment: "power",
        },
    ];
    let rows = vec![vec![0.0f32, 1.5, 99.0], vec![0.1, -2.5, 99.0]];
    let frames = [
        frame(150_001_000, 0x1A0, false, &[1, 2, 3]),
        frame(150_002_000, 0x1ABC_DEF0, true, &[]),
    ];
    let file = Mf4File {
        signals: Some(SignalGroup {
            name: "trace",
            channels: &chans,
            rows: &rows,
        }),
        can: Some(CanGroup {
            frames: &frames,
            bus: "vcan0",
            dbc: Some(("aea.dbc", b"VERSION \"\"\n")),
            time_comment: "sim time",
        }),
        comment: "test",
    };
    let b = to_bytes(&file).unwrap();
    assert_eq!(&b[..8], b"MDF     ");
    assert_eq!(&b[8..12], b"4.10");
    assert_eq!(u16::from_le_bytes([b[28], b[29]]), 410);
    let hd = 64;
    assert_eq!(id_at(&b, hd), b"##HD");
    assert_eq!(id_at(&b, link(&b, hd, 1)), b"##FH");
    let at = link(&b, hd, 3);
    assert_eq!(id_at(&b, at), b"##AT");
    assert_eq!(text(&b, link(&b, at, 1)), "aea.dbc");
    // Every block starts 8-aligned and lies inside the file.
    let dg1 = link(&b, hd, 0);
    let dg2 = link(&b, dg1, 0);
    assert_eq!(link(&b, dg2, 0), 0);
    for blk in [hd, at, dg1, dg2] {
        assert_eq!(blk % 8, 0);
        assert!(blk + u64_at(&b, blk + 8) <= b.len() as u64);
    }
    // The trace: channels by name, master first, records of 2 f32.
    let cg1 = link(&b, dg1, 1);
    assert_eq!(names(&b, link(&b, cg1, 1)), ["t_s", "p_kw"]);
    assert_eq!(u64_at(&b, cg1 + 24 + 48 + 8), 2); // cycle count
    let dt = link(&b, dg1, 2);
    assert_eq!(id_at(&b, dt), b"##DT");
    assert_eq!(u64_at(&b, dt + 8), 24 + 2 * 8);
    let v: Vec<f32> = b[dt as usize + 24..dt as usize + 40]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(v, [0.0, 1.5, 0.1, -2.5]);
    // The bus: Timestamp then CAN_DataFrame composed of its ASAM sub-channels.
    let cg2 = link(&b, dg2, 1);
    let flags = u16::from_le_bytes([b[cg2 as usize + 88], b[cg2 as usize + 89]]);
    assert_eq!(flags, CG_FLAGS_PLAIN_BUS_EVENT);
    assert_eq!(id_at(&b, link(&b, cg2, 3)), b"##SI");
    let time = link(&b, cg2, 1);
    assert_eq!(names(&b, time), ["Timestamp", "CAN_DataFrame"]);
    let df = link(&b, time, 0);
    assert_eq!(link(&b, df, 8), at, "CAN_DataFrame references the DBC");
    assert_eq!(
        names(&b, link(&b, df, 1)),
        [
            "CAN_DataFrame.BusChannel",
            "CAN_DataFrame.ID",
            "CAN_DataFrame.IDE",
            "CAN_DataFrame.DLC",
            "CAN_DataFrame.DataLength",
            "CAN_DataFrame.DataBytes"
        ]
    );
    let dt = link(&b, dg2, 2) as usize + 24;
    let r0 = &b[dt..dt + 23];
    assert_eq!(f64::from_le_bytes(r0[..8].try_into().unwrap()), 150.001);
    assert_eq!(r0[8], BUS_CHANNEL);
    assert_eq!(u32::from_le_bytes(r0[9..13].try_into().unwrap()), 0x1A0);
    assert_eq!(&r0[13..18], &[3, 3, 1, 2, 3]);
    let r1 = &b[dt + 23..dt + 46];
    assert_eq!(
        u32::from_le_bytes(r1[9..13].try_into().unwrap()),
        0x8000_0000 | 0x1ABC_DEF0
    );
    assert_eq!(r1[13], 0);
}

#[test]
fn a_short_row_is_refused_and_an_empty_bus_has_no_data_block() {
    let chans = [Channel {
        name: "t_s",
        unit: "s",
        comment: "",
    }];
    let rows: Vec<Vec<f32>> = vec![vec![]];
    let f = Mf4File {
        signals: Some(SignalGroup {
            name: "t",
            channels: &chans,
            rows: &rows,
        }),
        can: None,
        comment: "",
    };
    assert!(matches!(
        to_bytes(&f),
        Err(Mf4WriteError::ShortRow { row: 0, .. })
    ));
    let none: [Vec<f32>; 0] = [];
    let f = Mf4File {
        signals: Some(SignalGroup {
            name: "t",
            channels: &chans,
            rows: &none[..],
        }),
        can: Some(CanGroup {
            frames: &[],
            bus: "vcan0",
            dbc: None,
            time_comment: "",
        }),
        comment: "",
    };
    let b = to_bytes(&f).unwrap();
    let dg2 = link(&b, link(&b, 64, 0), 0);
    assert_eq!(link(&b, dg2, 2), 0);
}
