//! Cost of one `Node::poll` (host): idle; under a flood of bad frames, where every poll reads
//! its maximum of `MAX_RX_PER_POLL` frames; and under a flood of valid control writes (`Set`,
//! `SetMode`, `Defaults`), each of which would rebuild every coefficient: every poll reads
//! sixteen of them, rebuilds once and queues or refuses the rest. This is the CAN work a 10 kHz
//! step can meet at worst from the bus; compare it with the 100 µs period and with the step's
//! own cost. Each iteration is one period: the loop's step (untimed setup: `Realtime::step`,
//! which also installs the tuning the last poll queued) and the timed `Node::poll`, which reads
//! that step's report (telemetry and fault events) and serves the bus.
#![allow(missing_docs)] // criterion's macros generate undocumented items
use controller::link::Link;
use controller::node::{MAX_RX_PER_POLL, MemStorage, Node};
use controller::{Controller, Measurement, Params};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use embedded_can::{ErrorKind, Frame, nb::Can};
use proto::catalogue::id;
use proto::ids::{self, NodeId};
use proto::{Mode, Op, RawFrame, Request, Value, codec};
use std::hint::black_box;

/// A bus that always has another frame from a fixed list, and accepts every transmit.
struct EndlessRx {
    frames: Vec<RawFrame>,
    next: usize,
    empty: bool,
}

impl Can for EndlessRx {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, _: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        if self.empty {
            return Err(nb::Error::WouldBlock);
        }
        self.next = (self.next + 1) % self.frames.len();
        Ok(self.frames[self.next])
    }
}

/// 1024 seeded pseudo-random frames: malformed single frames to the node's own request id
/// (decoded, answered with an error) and frames with random extended ids (classified, dropped).
fn bad_frames(node: NodeId) -> Vec<RawFrame> {
    let mut x = 0x2545_F491_u32;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    (0..1024)
        .map(|k| {
            let len = (rnd() % 9) as usize;
            let mut data = [0u8; 8];
            data.iter_mut().for_each(|b| *b = rnd() as u8);
            let id = if k % 2 == 0 {
                // A single-frame PCI with an unknown op: reaches the request decoder.
                data[0] = len.saturating_sub(1) as u8;
                data[2] = 0xF0;
                ids::request_id(node)
            } else {
                embedded_can::ExtendedId::new(rnd() & 0x1FFF_FFFF).expect("29 bits")
            };
            RawFrame::new(id, &data[..len]).expect("classic frame")
        })
        .collect()
}

/// 1024 valid control writes, each different from the one before (distinct gains and time
/// constants, alternating modes, defaults between them), so every one served rebuilds.
fn write_frames(node: NodeId) -> Vec<RawFrame> {
    (0..1024u32)
        .map(|k| {
            let op = match k % 4 {
                0 => Op::Set {
                    id: id::KP,
                    raw: Value::F32(1000.0 + k as f32).to_raw(),
                },
                1 => Op::Set {
                    id: id::TAU_B,
                    raw: Value::F32(3e-4 + k as f32 * 1e-7).to_raw(),
                },
                2 => Op::SetMode(if k % 8 == 2 { Mode::Dob } else { Mode::Pid }),
                _ => Op::Defaults,
            };
            let req = Request { seq: k as u8, op };
            codec::request_frame(node, &req).expect("a request fits one frame")
        })
        .collect()
}

fn bench_poll(c: &mut Criterion) {
    let node_id = NodeId::DEFAULT;
    let cases = [
        ("poll_idle", Vec::new()),
        ("poll_flooded", bad_frames(node_id)),
        ("poll_sixteen_writes", write_frames(node_id)),
    ];
    for (name, frames) in cases {
        let ctl = Controller::new(&Params::default()).expect("shipped params are valid");
        let mut link = Link::new();
        let (mut rt, mut bg) = link.split(ctl);
        let mut node = Node::new(node_id, MemStorage::default());
        let empty = frames.is_empty();
        let mut bus = EndlessRx {
            frames,
            next: 0,
            empty,
        };
        let mut now_us = 0u64;
        c.bench_function(name, |b| {
            // one step before each poll, as in the loop (per iteration: a batch of steps
            // would queue a batch of reports for the first poll)
            b.iter_batched(
                || {
                    rt.step(Measurement::from_si(0.0, 0.0));
                },
                |()| {
                    now_us += 100;
                    node.poll(black_box(&mut bus), &mut bg, now_us);
                },
                BatchSize::PerIteration,
            )
        });
        let n = node.counters();
        match name {
            "poll_flooded" => assert!(
                n.rx_malformed + n.rx_unknown + n.rx_foreign > 0,
                "the flood reached the node: {n:?}"
            ),
            "poll_sixteen_writes" => assert!(n.rx_requests > 0, "the writes were served: {n:?}"),
            _ => {}
        }
    }
    println!("(a flooded poll reads {MAX_RX_PER_POLL} frames)");
}

criterion_group!(benches, bench_poll);
criterion_main!(benches);
