//! J1939 decoders never panic on any bytes, and what the encoders write decodes back.

use proptest::prelude::*;
use proto::j1939::*;

fn any_dtc() -> impl Strategy<Value = DmDtc> {
    (0u32..1 << 19, 0u8..32, 0u8..0x7F)
        .prop_map(|(spn, fmi, occurrence)| DmDtc {
            spn,
            fmi,
            occurrence,
        })
        // The all-zero entry means "no DTC", the all-ones one padding: not DTCs.
        .prop_filter("not the empty or padding entry", |d| {
            let b = u32::from_le_bytes(d.to_bytes());
            b != 0 && b != u32::MAX
        })
}

fn lamp(b: u8) -> Lamp {
    [Lamp::Off, Lamp::On, Lamp::Error, Lamp::NotAvailable][usize::from(b & 3)]
}

proptest! {
    #[test]
    fn decoders_never_panic(data in prop::collection::vec(any::<u8>(), 0..64), raw in any::<u32>()) {
        let id = J1939Id::parse(raw);
        prop_assert!(id.priority < 8);
        if let Some(m) = DiagnosticMessage::decode(&data) {
            prop_assert!(m.dtcs().count() <= data.len() / 4);
        }
        let _ = Ack::decode(&data);
        let _ = Bam::decode(&data);
        let _ = decode_request(&data);
    }

    #[test]
    fn bam_receiver_never_panics(frames in prop::collection::vec(
        (prop::sample::select(vec![0x1CEC_FF80u32, 0x1CEB_FF80, 0x18FE_CA80, 0x1CEB_0080]),
         prop::collection::vec(any::<u8>(), 0..=8), 0u64..1_000_000), 0..60)) {
        let mut rx = BamReceiver::<64>::new();
        for (raw, data, t) in frames {
            if let BamEvent::Complete { data, .. } = rx.on_frame(J1939Id::parse(raw), &data, t) {
                prop_assert!(data.len() > 8 && data.len() <= 64);
            }
        }
    }

    #[test]
    fn dm_round_trip(dtcs in prop::collection::vec(any_dtc(), 0..20), l in any::<[u8; 4]>()) {
        let lamps = Lamps { malfunction: lamp(l[0]), red_stop: lamp(l[1]), amber_warning: lamp(l[2]), protect: lamp(l[3]) };
        let mut out = [0u8; 128];
        let n = encode_dm(lamps, &dtcs, &mut out).unwrap();
        prop_assert_eq!(n, dm_len(dtcs.len()));
        let m = DiagnosticMessage::decode(&out[..n]).unwrap();
        prop_assert_eq!(m.lamps, lamps);
        prop_assert_eq!(m.dtcs().collect::<Vec<_>>(), dtcs);
    }

    #[test]
    fn bam_transfer_round_trip(msg in prop::collection::vec(any::<u8>(), 9..=255), sa in any::<u8>(), pgn in 0u32..0x3_FFFF) {
        let bam = Bam::for_message(pgn, msg.len());
        prop_assert_eq!(Bam::decode(&bam.to_bytes()), Some(bam));
        let mut rx = BamReceiver::<255>::new();
        let cm = J1939Id::parse(id(7, PGN_TP_CM, GLOBAL_ADDRESS, sa));
        let dt = J1939Id::parse(id(7, PGN_TP_DT, GLOBAL_ADDRESS, sa));
        prop_assert_eq!(rx.on_frame(cm, &bam.to_bytes(), 0), BamEvent::InProgress);
        let mut got = None;
        for seq in 1..=bam.packets {
            if let BamEvent::Complete { pgn: p, data } = rx.on_frame(dt, &tp_dt(&msg, seq), u64::from(seq) * 50_000) {
                got = Some((p, data.to_vec()));
            }
        }
        prop_assert_eq!(got, Some((pgn, msg)));
    }

    #[test]
    fn id_and_ack_round_trip(priority in 0u8..8, pdu1 in any::<bool>(), pf in any::<u8>(), ps in any::<u8>(), sa in any::<u8>(), c in 0u8..4, a in any::<u8>(), pgn in 0u32..1 << 18) {
        let pf = if pdu1 { pf % 0xF0 } else { 0xF0 | pf };
        let pgn_id = u32::from(pf) << 8 | if pdu1 { 0 } else { u32::from(ps) };
        let da = if pdu1 { ps } else { GLOBAL_ADDRESS };
        let i = J1939Id { priority, pgn: pgn_id, da, sa };
        prop_assert_eq!(J1939Id::parse(i.to_raw()), i);
        let ack = Ack { control: AckControl::from_byte(c).unwrap(), group_function: 0xFF, address: a, pgn };
        prop_assert_eq!(Ack::decode(&ack.to_bytes()), Some(ack));
        prop_assert_eq!(decode_request(&encode_request(pgn)), Some(pgn));
    }
}
