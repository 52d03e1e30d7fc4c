//! Speed sweeps (issue 13): a 200-speed sweep of the paper's bridge from 1 to 40 m/s with
//! first-order bands for the moving force (the peak, the DAF and their SDs at every speed, the
//! static peak, the resolution and checks included), beside one speed's first-order evaluation
//! (`Sweep::point`: its study, the gradient history, the peak and its moments), the
//! denominator of the ratio.
//!
//! `cargo bench --bench sweep`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::sweep::SweepSpec;
use vbi_core::analysis::StudySpec;
use vbi_core::Kernels;

fn spec(steps: usize) -> SweepSpec {
    SweepSpec {
        study: StudySpec::default(),
        v_min: 1.0,
        v_max: 40.0,
        steps,
        after: None,
    }
}

fn sweep(c: &mut Criterion) {
    let k: &dyn Kernels = &MODEL;
    let mut group = c.benchmark_group("sweep");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    group.bench_function("moving_force_200_speeds", |b| {
        b.iter(|| {
            let s = spec(200).resolve(k, None).expect("resolves");
            black_box(s.run(None).expect("runs"))
        })
    });
    let s = spec(200).resolve(k, None).expect("resolves");
    // 10 m/s: about the mean window of the 200 speeds (495 time points; L/v + 1.06 s = 5.1 s there);
    // 20 m/s: the paper's speed range's middle
    for v in [10.0, 20.0] {
        group.bench_function(format!("one_speed_{v}"), |b| {
            b.iter(|| black_box(s.point(v).expect("a point")))
        });
    }
    group.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
