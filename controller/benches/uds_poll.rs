//! Cost of the UDS server in `Node::poll` (host), beside the step: a poll that serves one UDS
//! request (`22 F1 86`, a single-frame answer; `22 F1 87 F1 97 40 02`, a multi-frame answer's
//! first frame; `19 02 FF`, the DTC list), a poll reading its maximum of random frames on the
//! diagnostic ids, and the idle poll (which runs the DTC tests every time).
//! Run with the step: `cargo bench -p controller --bench step --bench uds_poll`.
#![allow(missing_docs)] // criterion's macros generate undocumented items
use controller::link::Link;
use controller::node::{MAX_RX_PER_POLL, MemStorage, Node};
use controller::{Controller, Measurement};
use criterion::{Criterion, criterion_group, criterion_main};
use embedded_can::{ErrorKind, ExtendedId, Frame, Id, nb::Can};
use proto::uds;
use proto::{NodeId, RawFrame};
use std::hint::black_box;

/// A bus that offers a batch of frames per poll (refilled by the bench) and accepts every
/// transmit.
struct Bus {
    batch: Vec<RawFrame>,
    next: usize,
}

impl Can for Bus {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, _: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        let f = self
            .batch
            .get(self.next)
            .copied()
            .ok_or(nb::Error::WouldBlock)?;
        self.next += 1;
        Ok(f)
    }
}

fn single(node: NodeId, req: &[u8]) -> RawFrame {
    let mut d = [0xCCu8; 8];
    d[0] = req.len() as u8;
    d[1..=req.len()].copy_from_slice(req);
    RawFrame::new(Id::Extended(uds::physical_request_id(node)), &d).unwrap()
}

fn random_frames(node: NodeId) -> Vec<RawFrame> {
    let mut x = 0x9E37_79B9_u32;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    (0..MAX_RX_PER_POLL)
        .map(|k| {
            let mut d = [0u8; 8];
            d.iter_mut().for_each(|b| *b = rnd() as u8);
            let id = if k % 2 == 0 {
                uds::physical_request_id(node)
            } else {
                uds::FUNCTIONAL_REQUEST_ID
            };
            let len = 1 + (rnd() % 8) as usize;
            RawFrame::new(
                Id::Extended(ExtendedId::new(id.as_raw()).unwrap()),
                &d[..len],
            )
            .unwrap()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let node_id = NodeId::DEFAULT;
    // A J1939 Request for DM1 (PGN 65226) from 0xF9: the poll builds and queues one DM1.
    let dm1_request = RawFrame::new(
        Id::Extended(ExtendedId::new(0x18EA_0000 | u32::from(node_id.get()) << 8 | 0xF9).unwrap()),
        &proto::j1939::encode_request(proto::j1939::PGN_DM1),
    )
    .unwrap();
    let cases: [(&str, Vec<RawFrame>); 6] = [
        ("uds_poll_idle", vec![]),
        (
            "uds_poll_read_session_did",
            vec![single(node_id, &[0x22, 0xF1, 0x86])],
        ),
        (
            "uds_poll_read_three_dids",
            vec![single(node_id, &[0x22, 0xF1, 0x87, 0xF1, 0x97, 0x40, 0x02])],
        ),
        (
            "uds_poll_read_dtcs",
            vec![single(node_id, &[0x19, 0x02, 0xFF])],
        ),
        ("uds_poll_random_frames", random_frames(node_id)),
        ("uds_poll_dm1", vec![dm1_request]),
    ];
    for (name, batch) in cases {
        let mut node = Node::new(node_id, MemStorage::default());
        let ctl = Controller::new(&node.boot_params()).unwrap();
        let mut link = Link::new();
        let (mut rt, mut bg) = link.split(ctl);
        let mut bus = Bus { batch, next: 0 };
        let mut t_us = 0u64;
        c.bench_function(name, |b| {
            b.iter(|| {
                // the interrupt's step, then the background's poll (which reads its report)
                rt.step(black_box(Measurement::from_si(1e-6, 0.0)));
                bus.next = 0;
                t_us += 1000; // a poll every ms: no response is still in flight
                node.poll(&mut bus, &mut bg, t_us);
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
