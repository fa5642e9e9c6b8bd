//! The UDS server: addressing, padding, multi-frame both ways, every service's positive and
//! negative responses, suppression rules, S3, and random requests changing nothing.

use std::vec::Vec;

use embedded_can::Frame;
use proto::catalogue::id;
use proto::isotp::{self, RxEvent};
use proto::uds::{self, Response, did, parameter_did};
use proto::*;

use super::*;
use crate::node::uds::ResetKind;

const PHYS: u32 = 0x18DA_80F1;
const FUNC: u32 = 0x18DB_33F1;
const RESP: u32 = 0x18DA_F180;

impl Bench {
    /// Sends a UDS request (segmented with flow control as a tester does), steps until the
    /// whole response arrived or `steps` passed, and returns it (`None`: no response). Asserts
    /// every frame the node sent on the diagnostic response id is padded to 8 bytes.
    fn uds_on(&mut self, id: u32, req: &[u8], steps: usize) -> Option<Vec<u8>> {
        self.uds_all(id, req, steps).pop()
    }

    /// [`Bench::uds_on`], every response in order: the responsePendings (`7F sid 78`) a
    /// tester waits on, then the final one.
    fn uds_all(&mut self, id: u32, req: &[u8], steps: usize) -> Vec<Vec<u8>> {
        let mut all = Vec::new();
        self.sent();
        let mut tx = isotp::Sender::<64>::new();
        tx.start(req).unwrap();
        let mut out = [0u8; 8];
        let mut rx = isotp::Receiver::<512>::new();
        let mut got = None;
        for _ in 0..steps {
            while let Ok(Some(n)) = tx.poll(self.t_us, &mut out) {
                // Tester frames unpadded: the node accepts both.
                self.can
                    .rx
                    .push_back(RawFrame::new(ext(id), &out[..n]).unwrap());
            }
            self.step();
            for f in self.sent() {
                if f.id() != ext(RESP) {
                    continue;
                }
                assert_eq!(f.data().len(), 8, "padded: {f:?}");
                if let Ok(isotp::Pci::Flow(fc)) = isotp::parse(f.data()) {
                    tx.on_flow_control(fc, self.t_us).unwrap();
                    continue;
                }
                match rx.on_frame(f.data(), self.t_us).unwrap() {
                    RxEvent::Complete([0x7F, _, 0x78]) => all.push(rx_pending(f.data())),
                    RxEvent::Complete(m) => got = Some(m.to_vec()),
                    RxEvent::SendFlowControl(fc) => {
                        let n = fc.encode(&mut out);
                        self.can
                            .rx
                            .push_back(RawFrame::new(ext(PHYS), &out[..n]).unwrap());
                    }
                    RxEvent::InProgress => {}
                }
            }
            if got.is_some() && tx.is_idle() {
                break;
            }
        }
        all.extend(got);
        all
    }

    fn uds(&mut self, req: &[u8]) -> Vec<u8> {
        self.uds_on(PHYS, req, 50).expect("a response")
    }

    fn extended(&mut self) {
        assert_eq!(self.uds(&[0x10, 0x03])[0], 0x50);
    }

    fn unlocked(&mut self) {
        self.extended();
        self.node.uds.unlock_for_test(); // SecurityAccess (0x27) is not served yet
    }
}

/// The responsePending in single frame `data`.
fn rx_pending(data: &[u8]) -> Vec<u8> {
    data[1..4].to_vec()
}

fn nrc(service: u8, code: u8) -> Vec<u8> {
    vec![0x7F, service, code]
}

fn g_ob_record(v: f32) -> Vec<u8> {
    let mut r = vec![0x2E];
    r.extend(parameter_did(id::G_OB).to_be_bytes());
    r.extend(v.to_bits().to_be_bytes());
    r
}

#[test]
fn session_control_bytes_and_timing() {
    let mut b = Bench::new();
    // The exact frame on the bus: padded single frame on 0x18DAF180.
    b.sent();
    b.can
        .rx
        .push_back(RawFrame::new(ext(PHYS), &[0x02, 0x10, 0x03]).unwrap());
    b.step();
    let frames: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(RESP))
        .collect();
    assert_eq!(frames.len(), 1);
    assert_eq!(
        frames[0].data(),
        [0x06, 0x50, 0x03, 0x00, 0x32, 0x01, 0xF4, 0xCC]
    );
    assert_eq!(b.node.uds().session(), uds::Session::Extended);
    assert_eq!(b.uds(&[0x22, 0xF1, 0x86]), [0x62, 0xF1, 0x86, 0x03]);
    assert_eq!(b.uds(&[0x10, 0x02]), nrc(0x10, 0x12), "programming session");
    assert_eq!(b.uds(&[0x10, 0x03, 0x00]), nrc(0x10, 0x13));
    assert_eq!(b.uds(&[0x10]), nrc(0x10, 0x13));
    // Suppressed positive response, still carried out.
    assert_eq!(b.uds_on(PHYS, &[0x10, 0x81], 5), None);
    assert_eq!(b.node.uds().session(), uds::Session::Default);
}

#[test]
fn functional_requests_and_their_suppressed_nrcs() {
    let mut b = Bench::new();
    assert_eq!(b.uds_on(FUNC, &[0x3E, 0x00], 5), Some(vec![0x7E, 0x00]));
    assert_eq!(b.uds_on(FUNC, &[0x3E, 0x80], 5), None);
    // 0x11, 0x12, 0x31, 0x7F are not sent to functional requests...
    assert_eq!(b.uds_on(FUNC, &[0x31, 0x01], 5), None);
    assert_eq!(b.uds_on(FUNC, &[0x10, 0x02], 5), None);
    assert_eq!(b.uds_on(FUNC, &[0x22, 0x12, 0x34], 5), None);
    assert_eq!(b.uds_on(FUNC, &[0x2E, 0x40, 0x02, 0], 5), None);
    // ... but the others are.
    assert_eq!(
        b.uds_on(FUNC, &[0x10, 0x03, 0x00], 5),
        Some(nrc(0x10, 0x13))
    );
    // Physically the same requests are answered.
    assert_eq!(b.uds(&[0x31, 0x01]), nrc(0x31, 0x11));
    assert_eq!(b.uds(&[0x22, 0x12, 0x34]), nrc(0x22, 0x31));
    // Another node's physical id is not ours.
    assert_eq!(b.uds_on(0x18DA_81F1, &[0x3E, 0x00], 5), None);
}

#[test]
fn s3_returns_to_default_unless_tester_present() {
    let mut b = Bench::new();
    b.extended();
    // TesterPresent (suppressed, functional, as testers send it) every 2 s for 12 s.
    for _ in 0..6 {
        b.steps(20_000);
        assert_eq!(b.uds_on(FUNC, &[0x3E, 0x80], 2), None);
    }
    assert_eq!(b.node.uds().session(), uds::Session::Extended);
    b.steps(51_000); // 5.1 s of silence
    assert_eq!(b.node.uds().session(), uds::Session::Default);
    assert_eq!(b.uds(&[0x22, 0xF1, 0x86]), [0x62, 0xF1, 0x86, 0x01]);
}

#[test]
fn read_identification_parameters_and_live_data() {
    let mut b = Bench::new();
    b.node.set_serial_number(b"SN-0042");
    let sw = b.uds(&[0x22, 0xF1, 0x95]);
    assert_eq!(&sw[..3], [0x62, 0xF1, 0x95]);
    assert_eq!(
        &sw[3..],
        format!("{:8}", env!("CARGO_PKG_VERSION")).as_bytes()
    );
    // Several DIDs in one request: a multi-frame response, records in request order, an
    // unknown DID left out.
    let req = [
        0x22, 0xF1, 0x87, 0xF1, 0x8C, 0xF1, 0x97, 0x40, 0x02, 0x40, 0x01, 0x12, 0x34, 0x41, 0x07,
    ];
    let resp = b.uds(&req);
    let Ok(Response::Positive {
        service: 0x22,
        data,
    }) = uds::parse_response(&resp)
    else {
        panic!("{resp:02X?}");
    };
    let recs: Vec<(u16, Vec<u8>)> = uds::records(data)
        .map(|r| r.map(|(d, v)| (d, v.to_vec())).unwrap())
        .collect();
    let expect: Vec<(u16, Vec<u8>)> = vec![
        (did::PART_NUMBER, b"AMB-AX-CDOB-01  ".to_vec()),
        (did::SERIAL_NUMBER, b"SN-0042         ".to_vec()),
        (did::SYSTEM_NAME, b"AXIAL AMB CDOB  ".to_vec()),
        (0x4002, 0.7f32.to_bits().to_be_bytes().to_vec()),
        (0x4001, vec![2]),
        (
            did::LIVE_BEARING_STATE,
            vec![BearingState::Levitating as u8],
        ),
    ];
    assert_eq!(recs, expect);
    // Live data follow the controller.
    let faults = b.uds(&[0x22, 0x41, 0x04, 0x41, 0x05]);
    assert_eq!(faults[..5], [0x62, 0x41, 0x04, 0x00, 0x00]);
    assert_eq!(&faults[5..7], [0x41, 0x05]);
    assert_eq!(b.uds(&[0x22, 0xF1]), nrc(0x22, 0x13));
    assert_eq!(b.uds(&[0x22]), nrc(0x22, 0x13));
    let too_many: Vec<u8> = [0x22].into_iter().chain([0xF1, 0x86].repeat(17)).collect();
    assert_eq!(b.uds(&too_many), nrc(0x22, 0x13));
}

#[test]
fn multi_frame_request_gets_flow_control() {
    let mut b = Bench::new();
    b.sent();
    // First frame of a 9-byte request: the node answers CTS, padded.
    b.can.rx.push_back(
        RawFrame::new(ext(PHYS), &[0x10, 0x09, 0x22, 0xF1, 0x86, 0xF1, 0x95, 0x41]).unwrap(),
    );
    b.step();
    let fc: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(RESP))
        .collect();
    assert_eq!(fc.len(), 1);
    assert_eq!(
        fc[0].data(),
        [0x30, 0x00, 0x00, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]
    );
    b.can
        .rx
        .push_back(RawFrame::new(ext(PHYS), &[0x21, 0x03, 0xCC, 0xCC]).unwrap());
    b.step();
    let first: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(RESP))
        .collect();
    // 62 F1 86 01 F1 95 <8 bytes> 41 03 02 = 17 bytes: a first frame.
    assert_eq!(first[0].data()[..5], [0x10, 17, 0x62, 0xF1, 0x86]);
    // A request longer than the server's buffer: flow control overflow.
    b.can
        .rx
        .push_back(RawFrame::new(ext(PHYS), &[0x10, 0xFF, 0x22, 0, 0, 0, 0, 0]).unwrap());
    b.step();
    let fc: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(RESP))
        .collect();
    assert_eq!(fc[0].data()[..3], [0x32, 0x00, 0x00]);
}

#[test]
fn write_needs_extended_session_and_security_and_validates() {
    let mut b = Bench::new();
    let before = *b.ctl().params();
    assert_eq!(b.uds(&g_ob_record(0.5)), nrc(0x2E, 0x7F));
    b.extended();
    assert_eq!(b.uds(&g_ob_record(0.5)), nrc(0x2E, 0x33));
    assert_eq!(*b.ctl().params(), before);
    b.unlocked();
    assert_eq!(b.uds(&g_ob_record(1.5)), nrc(0x2E, 0x31), "out of range");
    assert_eq!(b.uds(&g_ob_record(f32::NAN)), nrc(0x2E, 0x31), "not finite");
    assert_eq!(
        b.uds(&[0x2E, 0x40, 0x02, 0x3F]),
        nrc(0x2E, 0x13),
        "short record"
    );
    // Read-only parameter, identification DID, unknown DID.
    assert_eq!(b.uds(&[0x2E, 0x40, 0x23, 0, 0, 0, 1]), nrc(0x2E, 0x31));
    assert_eq!(b.uds(&[0x2E, 0xF1, 0x87, 0x41]), nrc(0x2E, 0x31));
    assert_eq!(*b.ctl().params(), before, "refused writes changed nothing");
    assert_eq!(b.uds(&g_ob_record(0.5)), [0x6E, 0x40, 0x02]);
    assert_eq!(b.boundary().params().g_ob, 0.5);
    // Visible through the project protocol's Get: one store of parameters.
    assert_eq!(b.get(id::G_OB), Value::F32(0.5));
    // An enum parameter takes one byte; an index past its choices is refused.
    assert_eq!(b.uds(&[0x2E, 0x40, 0x01, 0x00]), [0x6E, 0x40, 0x01]);
    assert_eq!(b.boundary().params().mode, crate::Mode::Pid);
    assert_eq!(b.uds(&[0x2E, 0x40, 0x01, 0x07]), nrc(0x2E, 0x31));
}

#[test]
fn writes_share_the_polls_one_rebuild() {
    let mut b = Bench::new();
    b.unlocked();
    b.sent();
    // Two control writes in the same poll: the second waits for the next poll. (The current
    // limit: a write the stability guard does not judge, so nothing else waits.)
    let limit_record = |v: f32| {
        let mut r = vec![0x2E];
        r.extend(parameter_did(id::CURRENT_LIMIT).to_be_bytes());
        r.extend(v.to_bits().to_be_bytes());
        r
    };
    for v in [0.4f32, 0.3] {
        let r = limit_record(v + 0.1);
        let mut f = vec![r.len() as u8];
        f.extend(&r);
        b.can.rx.push_back(RawFrame::new(ext(PHYS), &f).unwrap());
    }
    let positives = |b: &mut Bench| {
        b.sent()
            .iter()
            .filter(|f| f.id() == ext(RESP) && f.data()[1] == 0x6E)
            .count()
    };
    b.step();
    assert_eq!(b.bg.params().current_limit, 0.5, "queued for the loop");
    assert_eq!(positives(&mut b), 1);
    b.step();
    assert_eq!(
        b.ctl().params().current_limit,
        0.5,
        "in force from the step after"
    );
    assert_eq!(b.bg.params().current_limit, 0.4);
    assert_eq!(positives(&mut b), 1);
    assert_eq!(b.boundary().params().current_limit, 0.4);
}

#[test]
fn ecu_reset_only_when_landed() {
    let mut b = Bench::new();
    b.step();
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    assert_eq!(b.uds(&[0x11, 0x01]), nrc(0x11, 0x22));
    assert_eq!(b.node.take_reset(), None);
    assert_eq!(b.uds(&[0x11, 0x02]), nrc(0x11, 0x12));
    b.bg.land().unwrap();
    for _ in 0..20_000 {
        if b.ctl().bearing_state() == BearingState::Landed {
            break;
        }
        b.step();
    }
    assert_eq!(b.ctl().bearing_state(), BearingState::Landed);
    assert_eq!(b.uds(&[0x11, 0x01]), [0x51, 0x01]);
    b.step();
    assert_eq!(b.node.take_reset(), Some(ResetKind::Hard));
    assert_eq!(b.node.take_reset(), None, "taken once");
}

#[test]
fn communication_control_silences_broadcasts_not_the_loop() {
    let mut b = Bench::new();
    b.stream_stored();
    assert_eq!(
        b.uds(&[0x28, 0x03, 0x01]),
        nrc(0x28, 0x7F),
        "default session"
    );
    b.extended();
    assert_eq!(b.uds(&[0x28, 0x03, 0x02]), nrc(0x28, 0x31), "NM only");
    assert_eq!(b.uds(&[0x28, 0x07, 0x01]), nrc(0x28, 0x12));
    assert_eq!(b.uds(&[0x28, 0x01, 0x01]), [0x68, 0x01]);
    b.sent();
    let counter = b.ctl().sample().counter;
    b.steps(3000);
    assert_eq!(b.ctl().sample().counter, counter + 3000, "the loop runs");
    let others: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() != ext(RESP))
        .collect();
    assert!(
        others.is_empty(),
        "no broadcast while Tx is off: {:?}",
        others.first()
    );
    // Back to the default session: communication on again.
    assert_eq!(b.uds(&[0x10, 0x01])[0], 0x50);
    b.steps(2000);
    assert!(!heartbeats(&b.sent()).is_empty());
    // Rx off: the project protocol's requests are not read.
    b.extended();
    assert_eq!(b.uds(&[0x28, 0x02, 0x01]), [0x68, 0x02]);
    let f = codec::request_frame::<RawFrame>(
        NODE,
        &Request {
            seq: 1,
            op: Op::Info,
        },
    )
    .unwrap();
    assert_eq!(b.transact_frame(f), None);
}

#[test]
fn control_dtc_setting() {
    let mut b = Bench::new();
    assert_eq!(b.uds(&[0x85, 0x02]), nrc(0x85, 0x7F));
    b.extended();
    assert_eq!(b.uds(&[0x85, 0x02]), [0xC5, 0x02]);
    assert!(!b.node.uds().dtc_setting_on());
    assert_eq!(b.uds(&[0x85, 0x01, 0x00, 0x00, 0x01]), nrc(0x85, 0x31));
    assert_eq!(b.uds(&[0x85, 0x01, 0xFF, 0xFF, 0xFF]), [0xC5, 0x01]);
    assert!(b.node.uds().dtc_setting_on());
    assert_eq!(b.uds(&[0x85, 0x03]), nrc(0x85, 0x12));
}

#[test]
fn a_full_queue_answers_busy() {
    let mut b = Bench::new();
    b.sent();
    for _ in 0..crate::node::uds::REQUEST_QUEUE + 1 {
        b.can
            .rx
            .push_back(RawFrame::new(ext(PHYS), &[0x02, 0x3E, 0x00]).unwrap());
    }
    b.step();
    let resp: Vec<Vec<u8>> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(RESP))
        .map(|f| f.data()[1..=f.data()[0] as usize].to_vec())
        .collect();
    assert_eq!(resp.iter().filter(|r| **r == [0x7E, 0x00]).count(), 4);
    assert_eq!(resp.iter().filter(|r| **r == nrc(0x3E, 0x21)).count(), 1);
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// Any request: no panic, every answer parses back (a `62` into known records), and
        /// nothing but the session byte changes without security.
        #[test]
        fn random_requests(req in proptest::collection::vec(any::<u8>(), 1..40),
                           sid in prop::sample::select(vec![0x10u8, 0x11, 0x14, 0x22, 0x2E, 0x28, 0x3E, 0x85, 0x19, 0x27])) {
            let mut b = Bench::new();
            let mut req = req;
            req[0] = sid;
            let params = *b.ctl().params();
            if let Some(resp) = b.uds_on(PHYS, &req, 5) {
                let parsed = uds::parse_response(&resp);
                prop_assert!(parsed.is_ok(), "{resp:02X?}");
                match parsed.unwrap() {
                    Response::Positive { service, data } => {
                        prop_assert_eq!(service, sid);
                        if service == 0x22 {
                            prop_assert!(uds::records(data).all(|r| r.is_ok()));
                        }
                    }
                    Response::Negative { service, .. } => prop_assert_eq!(service, sid),
                }
            }
            prop_assert_eq!(*b.boundary().params(), params);
        }
    }
}

mod security_access {
    use super::*;
    use crate::node::uds::{DELAY_US, SEED_LEN};
    use proto::auth::{Key, security_access_key};

    const KEY: [u8; 16] = *b"diag-test-key-01";

    fn keyed() -> Bench {
        let mut b = Bench::new();
        b.node.set_security_key(Some(Key::from_bytes(KEY)));
        b
    }

    fn seed(b: &mut Bench) -> Vec<u8> {
        let r = b.uds(&[0x27, 0x01]);
        assert_eq!(r[..2], [0x67, 0x01], "{r:02X?}");
        assert_eq!(r.len(), 2 + SEED_LEN);
        r[2..].to_vec()
    }

    fn send_key(b: &mut Bench, key: &[u8]) -> Vec<u8> {
        let mut req = vec![0x27, 0x02];
        req.extend(key);
        b.uds(&req)
    }

    fn right_key(seed: &[u8]) -> [u8; 16] {
        security_access_key(&Key::from_bytes(KEY), NODE, seed)
    }

    /// Past the power-up delay, in the extended session.
    fn ready(b: &mut Bench) {
        b.steps((DELAY_US / 100) as usize + 10);
        b.extended();
    }

    #[test]
    fn unlock_then_write_g_ob() {
        let mut b = keyed();
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x7F), "default session");
        b.extended();
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x37), "power-up delay");
        ready(&mut b);
        assert_eq!(
            send_key(&mut b, &[0; 16]),
            nrc(0x27, 0x24),
            "key before seed"
        );
        let s1 = seed(&mut b);
        let s2 = seed(&mut b);
        assert_ne!(s1, s2, "a fresh seed every time");
        assert_eq!(b.uds(&[0x27, 0x02, 1, 2]), nrc(0x27, 0x13));
        let s3 = seed(&mut b);
        assert_eq!(send_key(&mut b, &right_key(&s3)), [0x67, 0x02]);
        assert_eq!(seed(&mut b), vec![0; SEED_LEN], "unlocked: the zero seed");
        assert_eq!(b.uds(&g_ob_record(0.55)), [0x6E, 0x40, 0x02]);
        assert_eq!(b.get(id::G_OB), Value::F32(0.55));
        // A session change relocks.
        b.extended();
        assert_eq!(b.uds(&g_ob_record(0.6)), nrc(0x2E, 0x33));
    }

    #[test]
    fn seeds_differ_even_within_one_poll() {
        let mut b = keyed();
        ready(&mut b);
        b.sent();
        for _ in 0..2 {
            b.can
                .rx
                .push_back(RawFrame::new(ext(PHYS), &[0x02, 0x27, 0x01]).unwrap());
        }
        b.step(); // both served at the same clock
        b.step(); // the first response's flow-control wait is superseded: nothing more
        let firsts: Vec<Vec<u8>> = b
            .sent()
            .into_iter()
            .filter(|f| f.id() == ext(RESP) && f.data()[0] == 0x10)
            .map(|f| f.data()[4..8].to_vec())
            .collect();
        assert_eq!(firsts.len(), 2, "two first frames");
        assert_ne!(firsts[0], firsts[1], "two seeds at the same clock");
    }

    #[test]
    fn a_key_for_an_old_seed_or_another_node_fails() {
        let mut b = keyed();
        ready(&mut b);
        let old = seed(&mut b);
        let new = seed(&mut b);
        assert_eq!(send_key(&mut b, &right_key(&old)), nrc(0x27, 0x35));
        let _ = new;
        let s = seed(&mut b);
        let other = NodeId::new(0x81).unwrap();
        let k = security_access_key(&Key::from_bytes(KEY), other, &s);
        assert_eq!(send_key(&mut b, &k), nrc(0x27, 0x35));
        assert!(!b.node.uds.state_unlocked());
    }

    #[test]
    fn third_wrong_key_locks_out_and_a_reset_does_not_clear_it() {
        let mut b = keyed();
        ready(&mut b);
        for expect in [0x35, 0x35, 0x36] {
            seed(&mut b);
            assert_eq!(send_key(&mut b, &[0xA5; 16]), nrc(0x27, expect));
        }
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x37));
        b.steps((DELAY_US / 100) as usize * 4 / 10);
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x37), "4 s later");
        // A restart (what ECUReset or a power cycle does): still delayed.
        let t = b.t_us;
        b.node = Node::new(NODE, MemStorage::default());
        b.node.set_security_key(Some(Key::from_bytes(KEY)));
        b.t_us = t;
        b.extended();
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x37), "after the restart");
        b.steps((DELAY_US / 100) as usize + 10);
        b.extended();
        let s = seed(&mut b);
        assert_eq!(send_key(&mut b, &right_key(&s)), [0x67, 0x02]);
    }

    #[test]
    fn no_key_provisioned_nothing_unlocks() {
        let mut b = Bench::unkeyed(MemStorage::default());
        ready(&mut b);
        assert_eq!(b.uds(&[0x27, 0x01]), nrc(0x27, 0x22));
        assert_eq!(send_key(&mut b, &[0; 16]), nrc(0x27, 0x24));
    }
}

mod dtc_memory {
    use super::*;
    use crate::node::uds::dtc::RECORD_LEN;
    use proto::uds::dtc::{self as d, DTCS};

    const CLEARANCE: [u8; 3] = [0x1A, 0x11, 0x00];

    /// Steps with the rotor measured at `z` (m) until the clearance fault latches.
    fn touchdown(b: &mut Bench) {
        for _ in 0..100 {
            b.interrupt(Measurement::from_si(0.29e-3, 0.0));
            b.poll();
            b.t_us += 100;
        }
        assert_ne!(b.ctl().faults().bits() & d::fault_bit::CLEARANCE, 0);
        b.steps(10);
    }

    fn listed(resp: &[u8]) -> Vec<([u8; 3], u8)> {
        assert_eq!(resp[..3], [0x59, 0x02, 0xFF], "{resp:02X?}");
        resp[3..]
            .chunks_exact(4)
            .map(|c| ([c[0], c[1], c[2]], c[3]))
            .collect()
    }

    #[test]
    fn dtc_fault_bits_are_the_controllers() {
        use crate::Faults;
        let pairs = [
            (d::fault_bit::SENSOR_RANGE, Faults::SENSOR_RANGE),
            (d::fault_bit::CLEARANCE, Faults::CLEARANCE),
            (d::fault_bit::NON_FINITE, Faults::NON_FINITE),
            (d::fault_bit::SATURATION, Faults::SATURATION),
            (d::fault_bit::CURRENT_SENSOR, Faults::CURRENT_SENSOR),
            (d::fault_bit::LIFTOFF, Faults::LIFTOFF),
        ];
        for (bit, fault) in pairs {
            assert_eq!(bit, fault.bits());
        }
    }

    #[test]
    fn fault_sets_a_dtc_with_snapshot_and_counters() {
        let mut b = Bench::new();
        b.steps(5);
        assert_eq!(
            b.uds(&[0x19, 0x02, 0x2F]),
            [0x59, 0x02, 0xFF],
            "none failed yet"
        );
        // Mask FF also lists the DTCs whose test has not run (status 0x50): the comm timeout
        // (no session yet) and the security lockout (no key tried).
        let untested = listed(&b.uds(&[0x19, 0x02, 0xFF]));
        assert_eq!(
            untested,
            vec![([0xD1, 0x00, 0x87], 0x50), ([0x1A, 0x21, 0x00], 0x50)]
        );
        assert_eq!(
            b.uds(&[0x19, 0x01, 0x01]),
            [0x59, 0x01, 0xFF, 0x01, 0x00, 0x00]
        );
        touchdown(&mut b);
        let list = listed(&b.uds(&[0x19, 0x02, 0x2F]));
        assert_eq!(list, vec![(CLEARANCE, 0x27)], "TF, TFTOC, pending, TFSLC");
        assert_eq!(
            b.uds(&[0x19, 0x01, 0x01]),
            [0x59, 0x01, 0xFF, 0x01, 0x00, 0x01]
        );
        // Snapshot: first and latest, each 5 DIDs.
        let snap = b.uds(&[0x19, 0x04, 0x1A, 0x11, 0x00, 0xFF]);
        assert_eq!(snap[..6], [0x59, 0x04, 0x1A, 0x11, 0x00, 0x27]);
        assert_eq!(
            snap[6..10],
            [0x01, 0x05, 0x41, 0x00],
            "record 1, 5 DIDs, z first"
        );
        let z = f32::from_bits(u32::from_be_bytes(snap[10..14].try_into().unwrap()));
        assert!(z > 0.27e-3, "z at the touchdown: {z}");
        assert_eq!(snap.len(), 6 + 2 * (2 + 5 * 2 + d::SNAPSHOT_DATA_LEN));
        assert_eq!(
            b.uds(&[0x19, 0x06, 0x1A, 0x11, 0x00, 0xFF]),
            [0x59, 0x06, 0x1A, 0x11, 0x00, 0x27, 0x01, 0x01, 0x02, 0x00]
        );
        let all = b.uds(&[0x19, 0x0A]);
        assert_eq!(all.len(), 3 + 4 * DTCS.len());
        assert_eq!(
            b.uds(&[0x19, 0x04, 0x12, 0x34, 0x56, 0x01]),
            nrc(0x19, 0x31)
        );
        assert_eq!(
            b.uds(&[0x19, 0x04, 0x1A, 0x11, 0x00, 0x03]),
            nrc(0x19, 0x31)
        );
        assert_eq!(b.uds(&[0x19, 0x03]), nrc(0x19, 0x12));
        assert_eq!(b.uds(&[0x19, 0x02]), nrc(0x19, 0x13));
    }

    #[test]
    fn clear_needs_security_and_clears_the_fault_too() {
        let mut b = Bench::new();
        touchdown(&mut b);
        assert_eq!(b.uds(&[0x14, 0xFF, 0xFF, 0xFF]), nrc(0x14, 0x7F));
        b.extended();
        assert_eq!(b.uds(&[0x14, 0xFF, 0xFF, 0xFF]), nrc(0x14, 0x33));
        b.unlocked();
        assert_eq!(b.uds(&[0x14, 0x00, 0x00, 0x01]), nrc(0x14, 0x31));
        assert_eq!(b.uds(&[0x14, 0xFF, 0xFF, 0xFF]), [0x54]);
        assert_eq!(
            b.boundary().faults().bits(),
            0,
            "the latched fault is cleared with it (at the next step)"
        );
        b.steps(5);
        assert_eq!(b.uds(&[0x19, 0x02, 0x2F]), [0x59, 0x02, 0xFF]);
        assert!(b.node.dtcs().entries().iter().all(|e| e.first.is_none()));
    }

    #[test]
    fn dtc_setting_off_freezes_status() {
        let mut b = Bench::new();
        b.extended();
        assert_eq!(b.uds(&[0x85, 0x02]), [0xC5, 0x02]);
        touchdown(&mut b);
        assert_eq!(b.uds(&[0x19, 0x02, 0x01]), [0x59, 0x02, 0xFF]);
        assert_eq!(b.uds(&[0x85, 0x01]), [0xC5, 0x01]);
        b.steps(2);
        assert_eq!(listed(&b.uds(&[0x19, 0x02, 0x01])).len(), 1);
    }

    #[test]
    fn survives_a_restart_and_confirms_in_the_second_failing_cycle() {
        let mut b = Bench::new();
        touchdown(&mut b);
        b.steps(20_000); // past the save interval: saved
        let restart = |b: &mut Bench| {
            let storage = b.node.storage().clone();
            let t = b.t_us;
            *b = Bench::with_storage(storage);
            b.t_us = t;
            b.steps(5);
        };
        restart(&mut b);
        // New cycle: the fault is gone (a fresh controller); pending from the last cycle.
        let list = listed(&b.uds(&[0x19, 0x02, 0x2F]));
        assert_eq!(list, vec![(CLEARANCE, d::PENDING | d::FAILED_SINCE_CLEAR)]);
        touchdown(&mut b);
        let list = listed(&b.uds(&[0x19, 0x02, 0x2F]));
        assert_eq!(
            list,
            vec![(CLEARANCE, 0xAF)],
            "confirmed, warning indicator"
        );
        assert_eq!(
            b.uds(&[0x19, 0x06, 0x1A, 0x11, 0x00, 0x01]),
            [0x59, 0x06, 0x1A, 0x11, 0x00, 0xAF, 0x01, 0x02],
            "two occurrences"
        );
        let mut rec = [0u8; RECORD_LEN];
        b.node.dtcs().encode(&mut rec);
        let mut flash = MemStorage::default();
        assert_eq!(
            storage::save_record(&mut flash, storage::RecordKind::Dtc, &rec),
            Ok(()),
            "the record fits its storage slot"
        );
    }
}

/// 10,000 random frames on the diagnostic ids (physical and functional, any length and
/// bytes) while levitating: the control parameters, the bearing state, the faults and the
/// store stay as they were, no poll reads more than its frame bound, and the loop runs every
/// step.
#[test]
fn ten_thousand_random_diagnostic_frames_change_nothing() {
    let mut b = Bench::new();
    b.steps(10);
    let params = *b.ctl().params();
    let store = b.node.storage().data;
    let mut x = 0x1234_5678_u32;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    let counter = b.ctl().sample().counter;
    let mut sent = 0;
    while sent < 10_000 {
        let burst = 1 + rnd() as usize % 24; // sometimes more than a poll reads
        for _ in 0..burst {
            let mut d = [0u8; 8];
            d.iter_mut().for_each(|v| *v = rnd() as u8);
            let id = if rnd() % 2 == 0 { PHYS } else { FUNC };
            let len = rnd() as usize % 9;
            b.can
                .rx
                .push_back(RawFrame::new(ext(id), &d[..len]).unwrap());
            sent += 1;
        }
        let before = b.can.rx.len();
        b.step();
        assert!(
            before - b.can.rx.len() <= MAX_RX_PER_POLL,
            "frame bound per poll"
        );
    }
    while !b.can.rx.is_empty() {
        b.step();
    }
    assert_eq!(*b.ctl().params(), params);
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    assert_eq!(b.ctl().faults().bits(), 0);
    assert_eq!(b.node.storage().data, store, "nothing written");
    assert_eq!(
        b.ctl().sample().counter - counter,
        b.t_us as u32 / 100 - 10,
        "every step ran"
    );
}

/// A `2E` write of a control parameter goes through the stability guard as a `Set` does: the
/// tester gets `7F 2E 78` (responsePending) in the first poll, then after the check's stages
/// the answer; a destabilising value is NRC 0x22 conditionsNotCorrect and changes nothing,
/// a mode switch is judged on the operating region; each outcome is in the audit log.
#[test]
fn a_control_write_is_guarded_with_a_pending_response() {
    use proto::tune::{Outcome, PLANT_NAMES};
    let mut b = Bench::new();
    b.unlocked();
    let audit = |b: &mut Bench| match b.reply(Op::ReadAudit { back: 0 }) {
        Reply::Audit(r) => r,
        r => panic!("{r:?}"),
    };
    let t0 = b.t_us;
    let all = b.uds_all(PHYS, &g_ob_record(0.0), 100);
    assert_eq!(
        all,
        [nrc(0x2E, 0x78), nrc(0x2E, 0x22)],
        "pending, then refused"
    );
    // refused at the first failing plant, `minus100um_0.4A`'s radius (stage 10 of 21)
    let polls = ((b.t_us - t0) / 100) as usize;
    assert!(polls >= 10, "decided after {polls} polls");
    assert_eq!(*b.boundary().params(), Params::default(), "nothing changed");
    let rec = audit(&mut b);
    assert_eq!(rec.outcome, Outcome::Refused);
    assert_eq!(rec.changes()[0].id, id::G_OB);
    assert_eq!(PLANT_NAMES[rec.verdict.plant as usize], "minus100um_0.4A");
    assert_eq!(b.node.counters().refused_writes, 1);

    let t0 = b.t_us;
    let all = b.uds_all(PHYS, &g_ob_record(0.5), 100);
    assert_eq!(all, [nrc(0x2E, 0x78), vec![0x6E, 0x40, 0x02]]);
    let polls = ((b.t_us - t0) / 100) as usize;
    assert!(
        polls >= crate::guard::Check::STAGES,
        "passed after {polls} polls"
    );
    assert_eq!(b.boundary().params().g_ob, 0.5);
    assert_eq!(audit(&mut b).outcome, Outcome::Applied);

    // the setpoint to −0.1 mm (CDOB passes there), then DOB refused there
    let mut z_ref = vec![0x2E];
    z_ref.extend(parameter_did(id::Z_REF).to_be_bytes());
    z_ref.extend((-1e-4f32).to_bits().to_be_bytes());
    assert_eq!(b.uds(&z_ref), [0x6E, 0x40, id::Z_REF.0]);
    assert_eq!(
        b.uds(&[0x2E, 0x40, 0x01, 0x01]),
        nrc(0x2E, 0x22),
        "DOB at −0.1 mm"
    );
    assert_eq!(b.boundary().params().mode, crate::Mode::Cdob);
    assert_eq!(b.uds(&[0x2E, 0x40, 0x01, 0x00]), [0x6E, 0x40, 0x01], "PID");
}
