//! J1939 diagnostic messages: DM1 at 1 Hz and on a change of state, its DTCs and lamps, two
//! DTCs through BAM, DM2 and DM11 on request, NACK of an unsupported request, silence after a
//! lost address claim.

use embedded_can::Frame;
use proto::RawFrame;
use proto::j1939::{
    Ack, AckControl, BAM_PACKET_INTERVAL_MIN_US, BamEvent, BamReceiver, DiagnosticMessage, DmDtc,
    J1939Id, Lamp, PGN_ACK, PGN_DM1, PGN_DM2, PGN_DM11, PGN_TP_CM, PGN_TP_DT,
};
use proto::uds::dtc::DTCS;

use super::*;
use crate::node::j1939::Claim;
use crate::node::j1939::dm::{DM1_AFTER_CLAIM_US, DM1_PERIOD_US};

const TESTER_SA: u8 = 0xF9;
/// Poll period of these tests (the node's clock is what matters, not the loop's count).
const POLL_US: u64 = 5_000;

/// A frame the node sent, with the time of the poll that sent it.
struct Sent {
    t_us: u64,
    id: J1939Id,
    data: Vec<u8>,
}

impl Bench {
    /// Steps and polls every `POLL_US` for `us` with the rotor measured at `z`, collecting the
    /// node's J1939 frames (not the project protocol's).
    fn j1939_for(&mut self, us: u64, z: f32) -> Vec<Sent> {
        let mut out = Vec::new();
        let end = self.t_us + us;
        while self.t_us < end {
            self.interrupt(Measurement::from_si(z, 0.0));
            self.poll();
            for f in self.sent() {
                let Id::Extended(e) = f.id() else { continue };
                let id = J1939Id::parse(e.as_raw());
                if matches!(id.pgn, PGN_DM1 | PGN_DM2 | PGN_ACK | PGN_TP_CM | PGN_TP_DT) {
                    out.push(Sent {
                        t_us: self.t_us,
                        id,
                        data: f.data().to_vec(),
                    });
                }
            }
            self.t_us += POLL_US;
        }
        out
    }

    fn request(&mut self, pgn: u32, da: u8) {
        let raw = proto::j1939::id(6, proto::j1939::PGN_REQUEST, da, TESTER_SA);
        let data = proto::j1939::encode_request(pgn);
        self.can
            .rx
            .push_back(RawFrame::new(ext(raw), &data).unwrap());
    }

    /// Latches the clearance fault (the rotor at the protective bearing).
    fn touch_down(&mut self) {
        self.j1939_for(20 * POLL_US, 0.29e-3);
        assert_ne!(
            self.ctl().faults().bits() & crate::Faults::CLEARANCE.bits(),
            0
        );
    }
}

/// The single-frame DM1s among `sent`.
fn dm1s(sent: &[Sent]) -> Vec<(u64, Vec<u8>)> {
    sent.iter()
        .filter(|s| s.id.pgn == PGN_DM1)
        .map(|s| (s.t_us, s.data.clone()))
        .collect()
}

fn dtcs(data: &[u8]) -> Vec<DmDtc> {
    DiagnosticMessage::decode(data).unwrap().dtcs().collect()
}

const EMPTY_DM1: [u8; 8] = [0x00, 0xFF, 0, 0, 0, 0, 0xFF, 0xFF];

fn clearance() -> DmDtc {
    let spec = &DTCS[1];
    assert_eq!(spec.code, 0x1A_11_00);
    DmDtc {
        spn: spec.spn,
        fmi: spec.fmi,
        occurrence: 1,
    }
}

#[test]
fn empty_dm1_once_a_second_from_250_ms_after_the_claim() {
    let mut b = Bench::new();
    let sent = b.j1939_for(3_600_000, 0.0);
    let got = dm1s(&sent);
    let times: Vec<u64> = got.iter().map(|(t, _)| *t).collect();
    let first = DM1_AFTER_CLAIM_US;
    assert_eq!(
        times,
        vec![
            first,
            first + DM1_PERIOD_US,
            first + 2 * DM1_PERIOD_US,
            first + 3 * DM1_PERIOD_US
        ]
    );
    for (_, d) in &got {
        assert_eq!(d[..], EMPTY_DM1);
    }
    assert_eq!(sent.iter().filter(|s| s.id.pgn != PGN_DM1).count(), 0);
    assert!(sent.iter().all(|s| s.id.sa == 0x80 && s.id.priority == 6));
    assert_eq!(b.node.j1939().dm1_sent(), 4);
}

#[test]
fn a_fault_is_sent_at_once_with_its_spn_fmi_and_the_amber_lamp() {
    let mut b = Bench::new();
    b.j1939_for(1_300_000, 0.0); // DM1s at 0.25 and 1.25 s
    let before = b.t_us;
    let sent = b.j1939_for(DM1_PERIOD_US + 100_000, 0.29e-3);
    let got = dm1s(&sent);
    // The change goes out at once (not at 2.25 s), then the period restarts from it.
    let (t, d) = &got[0];
    assert!(
        *t < before + 100_000,
        "at once: {} ms after",
        (t - before) / 1000
    );
    assert_eq!(dtcs(d), vec![clearance()]);
    let m = DiagnosticMessage::decode(d).unwrap();
    assert_eq!(m.lamps.amber_warning, Lamp::On);
    assert_eq!(
        (m.lamps.red_stop, m.lamps.malfunction),
        (Lamp::Off, Lamp::Off)
    );
    assert_eq!(d[6..], [0xFF, 0xFF], "padded");
    assert_eq!(
        got.len(),
        2,
        "{:?}",
        got.iter().map(|g| g.0).collect::<Vec<_>>()
    );
    assert_eq!(got[1].0 - got[0].0, DM1_PERIOD_US);
    // Cleared: the change goes out at once again (during the exchange), then the empty DM1
    // once a second.
    let n = b.node.j1939().dm1_sent();
    let t = b.t_us;
    b.reply(Op::ClearFaults);
    assert_eq!(b.node.j1939().dm1_sent(), n + 1, "sent at once");
    let got = dm1s(&b.j1939_for(DM1_PERIOD_US + 50_000, 0.0));
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].1[..], EMPTY_DM1, "lamp off: not confirmed");
    assert!(got[0].0 - t <= DM1_PERIOD_US + 10_000);
}

#[test]
fn a_flapping_condition_sends_at_most_one_change_a_second() {
    let mut b = Bench::new();
    b.j1939_for(300_000, 0.0);
    let n = b.node.j1939().dm1_sent();
    // The fault raised and cleared every 100 ms for 3 s: 30 changes.
    for _ in 0..15 {
        b.j1939_for(100_000, 0.29e-3);
        b.reply(Op::ClearFaults);
        b.j1939_for(100_000, 0.0);
    }
    let count = b.node.j1939().dm1_sent() - n;
    // Periodic (3) and change-triggered (3) at most, give or take one at each end.
    assert!((5..=7).contains(&count), "{count} DM1 in 3 s");
}

/// Reassembles the BAM transfers among `sent`: (PGN, bytes, packet times).
fn bam_messages(sent: &[Sent]) -> Vec<(u32, Vec<u8>, Vec<u64>)> {
    let mut rx = BamReceiver::<64>::new();
    let mut out = Vec::new();
    let mut times = Vec::new();
    for s in sent {
        if !matches!(s.id.pgn, PGN_TP_CM | PGN_TP_DT) {
            continue;
        }
        assert_eq!((s.id.priority, s.id.da), (7, 0xFF));
        times.push(s.t_us);
        match rx.on_frame(s.id, &s.data, s.t_us) {
            BamEvent::Complete { pgn, data } => {
                out.push((pgn, data.to_vec(), core::mem::take(&mut times)))
            }
            BamEvent::Aborted => panic!("transfer aborted"),
            _ => {}
        }
    }
    out
}

#[test]
fn two_active_dtcs_go_through_bam_at_the_j1939_21_pace() {
    let mut b = Bench::new();
    b.j1939_for(300_000, 0.0);
    // Two active: the clearance fault and the comm timeout (a session left without keep-alive).
    b.open_session(7);
    b.touch_down();
    let sent = b.j1939_for(3_000_000, 0.0); // the clearance fault stays latched
    assert!(b.node.flags & NodeState::FLAG_COMM_TIMEOUT != 0);
    let msgs = bam_messages(&sent);
    assert!(msgs.len() >= 2, "{} transfers", msgs.len());
    let (pgn, data, times) = msgs.last().unwrap();
    assert_eq!(*pgn, PGN_DM1);
    let got: Vec<(u32, u8)> = dtcs(data).iter().map(|d| (d.spn, d.fmi)).collect();
    assert_eq!(
        got,
        vec![(DTCS[1].spn, DTCS[1].fmi), (DTCS[6].spn, DTCS[6].fmi)]
    );
    assert_eq!(data.len(), 2 + 4 * 2);
    assert_eq!(times.len(), 1 + 2, "TP.CM and two packets");
    for w in times.windows(2) {
        let gap = w[1] - w[0];
        assert!(
            (BAM_PACKET_INTERVAL_MIN_US..=proto::j1939::BAM_PACKET_INTERVAL_MAX_US).contains(&gap),
            "{gap} us between packets"
        );
    }
    assert!(
        dm1s(&sent).is_empty(),
        "no single-frame DM1 beside the transfers"
    );
}

#[test]
fn dm2_lists_the_previously_active_and_dm11_follows_its_policy() {
    let mut b = Bench::new();
    b.stream_stored();
    b.j1939_for(300_000, 0.0);
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    // DM11 while levitating: NACK, nothing cleared.
    b.request(PGN_DM11, 0x80);
    let acks: Vec<Ack> = b
        .j1939_for(20_000, 0.0)
        .iter()
        .filter(|s| s.id.pgn == PGN_ACK)
        .map(|s| Ack::decode(&s.data).unwrap())
        .collect();
    assert_eq!(acks.len(), 1);
    assert_eq!(
        (acks[0].control, acks[0].address, acks[0].pgn),
        (AckControl::Nack, TESTER_SA, PGN_DM11)
    );
    b.touch_down();
    b.reply(Op::ClearFaults);
    b.j1939_for(20_000, 0.0);
    // DM2 (global request): the clearance DTC, no longer active.
    b.request(PGN_DM2, 0xFF);
    let sent = b.j1939_for(20_000, 0.0);
    let dm2: Vec<&Sent> = sent.iter().filter(|s| s.id.pgn == PGN_DM2).collect();
    assert_eq!(dm2.len(), 1);
    assert_eq!(dtcs(&dm2[0].data), vec![clearance()]);
    let mut dm1 = [0u8; crate::node::j1939::bam::MAX_MESSAGE];
    let n = b.node.dm1(&mut dm1);
    assert_eq!(dm1[..n], EMPTY_DM1);
    // Landed, keyed and locked: access denied; unlocked: ACK and the memory cleared.
    b.reply(Op::Land);
    for _ in 0..100 {
        if b.ctl().bearing_state() == BearingState::Landed {
            break;
        }
        b.steps(100);
    }
    assert_eq!(b.ctl().bearing_state(), BearingState::Landed);
    b.node
        .set_security_key(Some(proto::auth::Key::from_bytes([7; 16])));
    b.request(PGN_DM11, 0xFF);
    let ack = |s: &[Sent]| {
        let a: Vec<_> = s.iter().filter(|s| s.id.pgn == PGN_ACK).collect();
        assert_eq!(a.len(), 1);
        Ack::decode(&a[0].data).unwrap().control
    };
    assert_eq!(ack(&b.j1939_for(20_000, 0.0)), AckControl::AccessDenied);
    assert_eq!(b.node.dtcs().entries()[1].occurrence, 1, "not cleared");
    b.node.uds.unlock_for_test();
    b.request(PGN_DM11, 0x80);
    assert_eq!(ack(&b.j1939_for(20_000, 0.0)), AckControl::Ack);
    assert_eq!(b.node.dtcs().entries()[1].occurrence, 0, "cleared");
    b.request(PGN_DM2, 0x80);
    let sent = b.j1939_for(20_000, 0.0);
    let dm2: Vec<&Sent> = sent.iter().filter(|s| s.id.pgn == PGN_DM2).collect();
    assert_eq!(dm2[0].data[..], EMPTY_DM1, "nothing previously active");
}

#[test]
fn a_request_for_dm1_is_answered_and_an_unknown_pgn_nacked_when_addressed() {
    let mut b = Bench::new();
    b.j1939_for(400_000, 0.0);
    b.request(PGN_DM1, 0x80);
    let got = dm1s(&b.j1939_for(20_000, 0.0));
    assert_eq!(got.len(), 1);
    b.request(0xFEEE, 0xFF); // engine temperature: not ours, global: no answer
    assert!(b.j1939_for(20_000, 0.0).is_empty());
    b.request(0xFEEE, 0x80);
    let sent = b.j1939_for(20_000, 0.0);
    assert_eq!(sent.len(), 1);
    let a = Ack::decode(&sent[0].data).unwrap();
    assert_eq!(
        (a.control, a.address, a.pgn),
        (AckControl::Nack, TESTER_SA, 0xFEEE)
    );
    b.request(0xFEEE, 0x81); // to another node
    assert!(b.j1939_for(20_000, 0.0).is_empty());
}

#[test]
fn a_lost_claim_stops_dm1_and_transfers_not_the_loop() {
    let mut b = Bench::new();
    b.stream_stored();
    b.open_session(7);
    b.touch_down();
    b.j1939_for(2_700_000, 0.0); // two DTCs: transfers running
    let ours = crate::node::j1939::Name::pump(0x80).to_u64();
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EE_FF80), &(ours - 1).to_le_bytes()).unwrap());
    let counter = b.ctl().sample().counter;
    let sent = b.j1939_for(3_000_000, 0.0);
    assert_eq!(b.node.j1939().claim(), Claim::Lost);
    assert!(
        sent.is_empty(),
        "{} J1939 frames after the loss",
        sent.len()
    );
    assert_eq!(b.ctl().sample().counter, counter + 600, "the loop ran");
}

#[test]
fn ten_thousand_random_j1939_frames_change_nothing_and_every_answer_parses() {
    use proto::j1939::{PGN_ADDRESS_CLAIMED, PGN_REQUEST, id};
    let mut b = Bench::new();
    b.stream_stored();
    b.j1939_for(300_000, 0.0);
    let params = *b.ctl().params();
    let store = b.node.storage().data;
    let dtcs = *b.node.dtcs().entries();
    let mut x = 0x9E37_79B9_u32;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    let ours = crate::node::j1939::Name::pump(0x80).to_u64();
    let pgns = [
        PGN_REQUEST,
        PGN_ADDRESS_CLAIMED,
        PGN_TP_CM,
        PGN_TP_DT,
        PGN_ACK,
        PGN_DM1,
        PGN_DM2,
    ];
    let requested = [PGN_DM1, PGN_DM2, PGN_DM11, PGN_ADDRESS_CLAIMED, 0xFEEE];
    let mut sent = 0;
    let mut answers = Vec::new();
    while sent < 10_000 {
        let burst = 1 + rnd() as usize % 24; // sometimes more than a poll reads
        for _ in 0..burst {
            let pgn = pgns[rnd() as usize % pgns.len()];
            let da = [0x80, 0xFF, 0x81][rnd() as usize % 3];
            let sa = rnd() as u8;
            let mut d = [0u8; 8];
            d.iter_mut().for_each(|v| *v = rnd() as u8);
            if pgn == PGN_REQUEST && rnd() % 2 == 0 {
                d[..3].copy_from_slice(&proto::j1939::encode_request(
                    requested[rnd() as usize % requested.len()],
                ));
            }
            if pgn == PGN_ADDRESS_CLAIMED && sa == 0x80 {
                // Contention is a rule, not a malformed frame: these claims lose to ours.
                d = ours
                    .max(u64::from_le_bytes(d))
                    .wrapping_add(1)
                    .to_le_bytes();
            }
            let len = rnd() as usize % 9;
            let raw = id(rnd() as u8 % 8, pgn, da, sa);
            b.can
                .rx
                .push_back(RawFrame::new(ext(raw), &d[..len]).unwrap());
            sent += 1;
        }
        let before = b.can.rx.len();
        answers.extend(b.j1939_for(POLL_US, 0.0));
        assert!(
            before - b.can.rx.len() <= MAX_RX_PER_POLL,
            "frame bound per poll"
        );
    }
    while !b.can.rx.is_empty() {
        answers.extend(b.j1939_for(POLL_US, 0.0));
    }
    answers.extend(b.j1939_for(1_000_000, 0.0));
    assert_eq!(*b.ctl().params(), params);
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    assert_eq!(b.ctl().faults().bits(), 0);
    assert_eq!(b.node.j1939().claim(), Claim::Held);
    assert_eq!(*b.node.dtcs().entries(), dtcs, "no DTC cleared or set");
    assert_eq!(b.node.storage().data, store, "nothing written");
    // Every answer parses: DM1/DM2 single frames, acknowledgments (a DM11 while levitating is
    // NACKed), and the node sent no transport frames (no DTC active).
    let mut kinds = [0usize; 3];
    for s in &answers {
        match s.id.pgn {
            PGN_DM1 | PGN_DM2 => {
                assert_eq!(s.data[..], EMPTY_DM1);
                kinds[0] += 1;
            }
            PGN_ACK => {
                let a = Ack::decode(&s.data).expect("an acknowledgment");
                assert_ne!(
                    a.control,
                    AckControl::Ack,
                    "no DM11 carried out while levitating"
                );
                kinds[1] += 1;
            }
            _ => kinds[2] += 1,
        }
    }
    assert!(kinds[0] > 0 && kinds[1] > 0, "{kinds:?}");
    assert_eq!(kinds[2], 0);
}
