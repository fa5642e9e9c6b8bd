//! Cost of checking one authenticated write on the node (host): a correct request (one
//! AES-128-CMAC over the request and its freshness), a bad MAC (the same CMAC, refused), and a
//! request refused during a lockout (no CMAC at all: what a brute-force flood costs the node
//! once locked). `docs/performance.md` gives the figures and the lockout arithmetic.
#![allow(missing_docs)] // criterion's macros generate undocumented items
use controller::security::{Guard, GuardState};
use criterion::{Criterion, criterion_group, criterion_main};
use proto::auth::{AuthTrailer, Key};
use proto::catalogue::id;
use proto::{NodeId, Op, Request, Value, codec};
use std::hint::black_box;

fn bench_auth(c: &mut Criterion) {
    let node = NodeId::DEFAULT;
    let key = Key::from_bytes([0x3C; 16]);
    let mut buf = [0u8; 16];
    let req = Request {
        seq: 1,
        op: Op::Set {
            id: id::G_OB,
            raw: Value::F32(0.5).to_raw(),
        },
    };
    let req = codec::encode_request(&req, &mut buf).unwrap().to_vec();

    c.bench_function("auth_check_valid", |b| {
        let mut g = Guard::new(node, Some(key.clone()), GuardState::default(), 0);
        let mut f = 0u32;
        b.iter(|| {
            f += 1;
            let t = AuthTrailer::sign(&key, node, &req, f); // the host's side, subtracted below
            g.start_poll();
            black_box(g.check(black_box(&req), Some(&t), 0, |_| true))
        })
    });
    c.bench_function("auth_sign_only", |b| {
        let mut f = 0u32;
        b.iter(|| {
            f += 1;
            black_box(AuthTrailer::sign(&key, node, black_box(&req), f))
        })
    });
    c.bench_function("auth_check_bad_mac", |b| {
        // A guard whose failures never lock (a fresh one per batch would hide nothing: the
        // MAC is the cost), so every check computes the CMAC and refuses.
        let mut t = AuthTrailer::sign(&key, node, &req, 1);
        t.mac[0] ^= 1;
        b.iter_batched_ref(
            || Guard::new(node, Some(key.clone()), GuardState::default(), 0),
            |g| {
                g.start_poll();
                black_box(g.check(black_box(&req), Some(&t), 0, |_| true))
            },
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("auth_check_locked_out", |b| {
        let locked = GuardState {
            reserved: 0,
            level: 10,
            locked: true,
        };
        let mut g = Guard::new(node, Some(key.clone()), locked, 0);
        let t = AuthTrailer::sign(&key, node, &req, 1);
        b.iter(|| {
            g.start_poll();
            black_box(g.check(black_box(&req), Some(&t), 1, |_| true))
        })
    });
}

criterion_group!(benches, bench_auth);
criterion_main!(benches);
