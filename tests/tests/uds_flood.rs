//! 10,000 random diagnostic frames over real vcan against a levitating `vcan-sim run`: UDS
//! requests (random services and bytes, physical and functional) and random frames on the J1939
//! ids (Requests for DM1/DM2/DM11/the claim or any PGN, claims of other addresses or of ours
//! with a higher NAME, transport frames). Afterwards (past S3, so a random `10 03`/`28`/`85`
//! has expired): the parameters and every DTC's status are as before, the node still holds its
//! address, the rotor stayed within 10 µm, no touchdown, the poll read at most its 16-frame
//! bound, and (on a faithful clock) no step overran its period.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::Duration;

use common::{Sim, get_number, host_tool_ok, scratch};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socketcan::{CanFrame, EmbeddedFrame, ExtendedId, Socket};
use vcan_tests::{TestClock, vcan};

fn frame(id: u32, data: &[u8]) -> CanFrame {
    CanFrame::new(ExtendedId::new(id).unwrap(), data).unwrap()
}

fn random_frame(rng: &mut ChaCha8Rng) -> CanFrame {
    let mut d = [0u8; 8];
    d.iter_mut().for_each(|b| *b = rng.next_u64() as u8);
    let len = rng.random_range(0..9) as usize;
    match rng.random_range(0..6) {
        // A UDS request in a single frame: a random service of the node's or any byte.
        0 | 1 => {
            let sids = [0x10, 0x11, 0x14, 0x19, 0x22, 0x27, 0x28, 0x2E, 0x3E, 0x85];
            let n = 1 + rng.random_range(0..7) as usize;
            d[0] = n as u8;
            if rng.random_range(0..4) != 0 {
                d[1] = sids[rng.random_range(0..sids.len() as u64) as usize];
            }
            let id = if rng.random_range(0..2) == 0 {
                0x18DA_80F1
            } else {
                0x18DB_33F1
            };
            frame(id, &d[..(n + 1).max(len)])
        }
        // Anything on the UDS ids (first, consecutive, flow-control frames, garbage).
        2 => frame(0x18DA_80F1, &d[..len]),
        // J1939 Requests, to the node or global.
        3 => {
            let pgns = [
                0xFECA,
                0xFECB,
                0xFED3,
                0xEE00,
                rng.next_u64() as u32 & 0x3_FFFF,
            ];
            let pgn = pgns[rng.random_range(0..pgns.len() as u64) as usize];
            d[..3].copy_from_slice(&[pgn as u8, (pgn >> 8) as u8, (pgn >> 16) as u8]);
            let da = if rng.random_range(0..2) == 0 {
                0x80
            } else {
                0xFF
            };
            frame(0x18EA_00F9 | da << 8, &d[..len.max(3)])
        }
        // Address claims: other addresses, or ours with a higher NAME (ours is 0x0000820000000080).
        4 => {
            let sa = if rng.random_range(0..2) == 0 {
                0x80
            } else {
                rng.random_range(0..0xFE) as u32
            };
            d[7] = d[7].max(1);
            frame(0x18EE_FF00 | sa, &d)
        }
        // Transport frames from other sources.
        _ => {
            let id = if rng.random_range(0..2) == 0 {
                0x1CEC_FF00
            } else {
                0x1CEB_FF00
            };
            frame(id | (0x81 + rng.random_range(0..0x70) as u32), &d[..len])
        }
    }
}

fn dtc_statuses(iface: &str) -> Vec<(String, u64)> {
    let text = host_tool_ok(iface, &["--json", "dtc", "--all"]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    v["dtcs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["dtc"].as_str().unwrap().to_owned(),
                e["status"].as_u64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn ten_thousand_random_diagnostic_frames_while_levitating_change_nothing() {
    let iface = vcan("amb-uds-flood");
    let dir = scratch("uds-flood");
    let sim = Sim::start(
        iface.name(),
        &dir,
        40.0,
        &["--poll-every", "1", "--batch", "20"],
    );
    let names = ["g_ob", "kp", "tau_a", "tau_b", "z_ref"];
    let before: Vec<f64> = names.iter().map(|n| get_number(iface.name(), n)).collect();
    let dtcs_before = dtc_statuses(iface.name());

    let tx = socketcan::CanSocket::open(iface.name()).expect("open");
    tx.set_write_timeout(Duration::from_secs(1)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0xD1A6_5EED_0000_0008);
    for k in 0..10_000u32 {
        tx.write_frame_insist(&random_frame(&mut rng))
            .expect("send");
        if k % 50 == 49 {
            std::thread::sleep(Duration::from_millis(10)); // ~5,000 frames/s
        }
    }
    // Past S3 (5 s): a session, communication control or DTC setting a random request
    // changed is back at its power-up value.
    std::thread::sleep(Duration::from_secs(6));
    let after: Vec<f64> = names.iter().map(|n| get_number(iface.name(), n)).collect();
    assert_eq!(before, after, "parameters {names:?}");
    assert_eq!(dtc_statuses(iface.name()), dtcs_before, "DTC statuses");
    let claims = common::socket_for(iface.name(), 0x18EE_FF80);
    common::host_tool_ok(iface.name(), &["scan", "--duration", "1"]);
    assert!(
        common::next_frame(&claims, 0x18EE_FF80, Duration::from_secs(2)).is_some(),
        "the node still holds its address"
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
    let max_rx = summary["max_rx_per_poll"].as_u64().unwrap();
    assert!(
        (1..=16).contains(&max_rx),
        "{max_rx} frames in one poll: {summary}"
    );
    let z = summary["max_abs_z_m"].as_f64().unwrap();
    assert!(z < 10e-6, "the rotor within 10 um: {z}");
    let pace = &summary["pace"];
    if TestClock::detect().asserts_work("uds flood: no step overran its 100 us period") {
        assert_eq!(pace["overruns"], 0, "{summary}");
    }
}
