//! Step time of the controller (host): in each mode near the centre (the every-step path), on
//! the clearance path (every step beyond the trip: fault, reset, observers restarted at rest)
//! and on the first step after a retune (the replaced observers run once, the new ones restart
//! at rest, the integrator absorbs both differences); and the interrupt's entry point,
//! `Realtime::step` (the step plus the link: changes applied, report published), with no change
//! waiting and with a tuning waiting to be installed.
#![allow(missing_docs)] // criterion's macros generate undocumented items
use controller::link::Link;
use controller::units::AdcCode;
use controller::{Controller, Measurement, Mode, Params};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// A few codes of noise around `z`, so every path stays live.
fn noisy(k: u32, z_m: f32) -> Measurement {
    let m = Measurement::from_si(z_m, 0.0);
    Measurement {
        z_code: AdcCode::saturating(m.z_code.get() + (k % 7) as u16),
        i_code: AdcCode::saturating(2048 + (k % 5) as u16),
    }
}

fn bench_centre(c: &mut Criterion) {
    for mode in Mode::ALL {
        let params = Params {
            mode,
            ..Params::default()
        };
        let mut ctl = Controller::new(&params).expect("shipped params are valid");
        let mut k = 0u32;
        c.bench_function(&format!("step_{}", mode.name()), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                black_box(ctl.step(black_box(noisy(k, 0.0))))
            })
        });
    }
}

fn bench_clearance(c: &mut Criterion) {
    // 0.28 mm: beyond the 0.27 mm trip, inside the sensor's range, so every step takes the
    // clearance path (the sensor-range path is a different one).
    let mut ctl = Controller::new(&Params::default()).expect("shipped params are valid");
    let mut k = 0u32;
    c.bench_function("step_clearance", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(ctl.step(black_box(noisy(k, 0.28e-3))))
        })
    });
    assert!(
        ctl.faults().contains(controller::Faults::CLEARANCE),
        "the bench ran the clearance path"
    );
}

fn bench_after_retune(c: &mut Criterion) {
    // A controller that has run, then been given new observer time constants and PID gains:
    // its next step is the retune step. Each iteration steps a fresh copy of it.
    let mut ctl = Controller::new(&Params::default()).expect("shipped params are valid");
    for k in 0..1000 {
        ctl.step(noisy(k, 0.0));
    }
    let p = Params::default();
    let retuned = Params {
        tau_a: p.tau_a * 1.5,
        tau_b: p.tau_b * 1.5,
        kp: p.kp * 1.1,
        ..p
    };
    ctl.apply(&retuned).expect("valid retune");
    c.bench_function("step_after_retune", |b| {
        b.iter_batched_ref(
            || ctl.clone(),
            |c| black_box(c.step(black_box(noisy(1, 0.0)))),
            BatchSize::SmallInput,
        )
    });
}

fn bench_realtime(c: &mut Criterion) {
    let mut link = Link::new();
    let ctl = Controller::new(&Params::default()).expect("shipped params are valid");
    let (mut rt, mut bg) = link.split(ctl);
    let mut k = 0u32;
    // The background reads each report back, so the queue never fills (a full one drops).
    c.bench_function("realtime_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let u = rt.step(black_box(noisy(k, 0.0)));
            black_box(bg.next_report());
            u
        })
    });
    let p = Params::default();
    let tunings = [
        bg.prepare(&Params {
            tau_b: p.tau_b * 1.5,
            ..p
        })
        .expect("valid retune"),
        bg.prepare(&p).expect("shipped params are valid"),
    ];
    c.bench_function("realtime_step_installing", |b| {
        b.iter_batched(
            || {
                while bg.next_report().is_some() {}
                k = k.wrapping_add(1);
                bg.install(tunings[(k % 2) as usize]).expect("room");
                noisy(k, 0.0)
            },
            |m| black_box(rt.step(black_box(m))),
            BatchSize::PerIteration,
        )
    });
    assert_eq!(
        rt.controller().params(),
        tunings[(k % 2) as usize].params(),
        "every iteration installed the tuning queued before it"
    );
}

criterion_group!(
    benches,
    bench_centre,
    bench_clearance,
    bench_after_retune,
    bench_realtime
);
criterion_main!(benches);
