//! Step time of the controller in each mode (host).
#![allow(missing_docs)] // criterion's macros generate undocumented items
use controller::{Controller, Measurement, Mode, Params};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench_step(c: &mut Criterion) {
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
                // a few codes of noise around the centre keep every path live
                let z = 2048 + (k % 7) as u16;
                let m = Measurement {
                    z_code: controller::units::AdcCode::saturating(z),
                    i_code: controller::units::AdcCode::saturating(2048 + (k % 5) as u16),
                };
                black_box(ctl.step(black_box(m)))
            })
        });
    }
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
