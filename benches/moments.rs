//! Moment methods and Monte Carlo on the paper's smooth-road case: the 801-point midspan history
//! (t = 0..8 s, step 0.01 s, 10 modes, the 5 random parameters at COV 0.05), then how each
//! method's time grows with the number of time points, modes and random parameters, and how the
//! evaluation itself grows with the modes (group `modes`, 10 to 10000 modes: linear).
//!
//! `cargo bench --bench moments`; the Monte Carlo scaling groups use 1000 samples (the time is
//! linear in the number of samples) to keep the whole run to a couple of minutes.
//!
//! Group `samples` is Monte Carlo's cost against the number of samples (100 to 10000), beside
//! the yardstick's.
//!
//! Group `midspan_801` runs the hand-written yardstick (`benches/yardstick/mod.rs`, the same
//! model in closed form, checked by `tests/suite/yardstick.rs`) beside the generated path: its
//! `yardstick_*` entries are the denominators of the speed ratios (issue 11). That the lean
//! path's hot loop (`vbi_core::eval::lean::sum_group_avx2`, the recurrence over eight terms'
//! lanes) is vectorised shows in its profile: `perf record` on `monte_carlo_10000` (run with
//! `--profile-time 8`), then `perf annotate -s vbi_core::eval::lean::sum_group_avx2`: the hot
//! instructions are packed `vmulpd`, `vsubpd` and `vaddpd` on `ymm` registers.

use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::{first_order, monte_carlo, second_order, Grid, McOptions, Scenario};
use vbi_core::stats::{Design, Sampler};
use vbi_core::Kernels;
use vbi_core::{evaluate, Order, Request};

#[path = "yardstick/mod.rs"]
mod yardstick;

fn scenario(random: &[&str]) -> Scenario {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(random).expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    sc
}

const PAPER_RANDOM: [&str; 5] = ["I", "E", "rho", "m_s", "m_u"];

fn grid(dt: f64, modes: u32) -> Grid {
    Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, dt).expect("grid"),
        modes,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    }
}

fn mc(samples: usize) -> McOptions {
    McOptions {
        samples,
        seed: 1,
        design: Design::Plain,
    }
}

/// The paper's case: first order, second order, Monte Carlo with 10000 samples.
fn paper_case(c: &mut Criterion) {
    let sc = scenario(&PAPER_RANDOM);
    let g = grid(0.01, 10);
    assert_eq!(g.times.len(), 801);
    let mut group = c.benchmark_group("midspan_801");
    group.sample_size(10);
    group.bench_function("first_order", |b| {
        b.iter(|| first_order(&MODEL, black_box(&sc), &g).expect("ok"))
    });
    group.bench_function("second_order", |b| {
        b.iter(|| second_order(&MODEL, black_box(&sc), &g).expect("ok"))
    });
    // the yardstick's first order: its value and gradient history and the SD from it
    let base = yardstick::Params::from_slice(&sc.means());
    let sds: Vec<f64> = sc.random_dists().iter().map(|d| d.sd()).collect();
    let sds: [f64; 5] = sds.try_into().expect("five random parameters");
    group.bench_function("yardstick_first_order", |b| {
        b.iter(|| yardstick::first_order(black_box(&base), &sds, g.x, 0.01, 801, 10))
    });
    group.measurement_time(Duration::from_secs(20));
    group.warm_up_time(Duration::from_millis(500));
    group.bench_function("monte_carlo_10000", |b| {
        b.iter(|| monte_carlo(&MODEL, black_box(&sc), &g, mc(10_000), None).expect("ok"))
    });
    // the yardstick's Monte Carlo on the same samples, on as many threads as rayon's pool
    let threads = rayon::current_num_threads();
    group.bench_function("yardstick_monte_carlo_10000", |b| {
        b.iter(|| {
            let s = Sampler::new(sc.random_dists(), None, Design::Plain, 10_000, 1).expect("ok");
            let draw = |i: usize, out: &mut [f64]| s.sample(i, out);
            yardstick::monte_carlo(black_box(&base), &draw, 10_000, g.x, 0.01, 801, 10, threads)
        })
    });
    group.finish();
}

/// Runs the three methods (Monte Carlo with 1000 samples) on each setting.
fn scaling<P: std::fmt::Display + Copy>(
    c: &mut Criterion,
    name: &str,
    sizes: &[P],
    setup: impl Fn(P) -> (Scenario, Grid),
) {
    let mut group = c.benchmark_group(name);
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(2));
    for &s in sizes {
        let (sc, g) = setup(s);
        group.bench_with_input(BenchmarkId::new("first_order", s), &s, |b, _| {
            b.iter(|| first_order(&MODEL, &sc, &g).expect("ok"))
        });
        group.bench_with_input(BenchmarkId::new("second_order", s), &s, |b, _| {
            b.iter(|| second_order(&MODEL, &sc, &g).expect("ok"))
        });
        group.bench_with_input(BenchmarkId::new("monte_carlo_1000", s), &s, |b, _| {
            b.iter(|| monte_carlo(&MODEL, &sc, &g, mc(1000), None).expect("ok"))
        });
    }
    group.finish();
}

fn scaling_time_points(c: &mut Criterion) {
    // 201, 401 and 801 points over 0..8 s
    scaling(c, "time_points", &[201usize, 401, 801, 1601, 3201], |n| {
        (scenario(&PAPER_RANDOM), grid(8.0 / (n - 1) as f64, 10))
    });
}

fn scaling_modes(c: &mut Criterion) {
    scaling(c, "methods_by_modes", &[5u32, 10, 20, 50, 100, 200], |m| {
        (scenario(&PAPER_RANDOM), grid(0.01, m))
    });
}

/// The evaluation itself (`eval::evaluate`, the value and the first order's value and gradient)
/// over 10 to 10000 modes on an 81-point grid (t = 0..8 s, step 0.1 s): the time per mode stays
/// flat. `first_order_progress` is the same with a progress callback, which costs nothing
/// measurable. `cargo bench --bench moments -- '^modes/'`.
fn evaluation_by_modes(c: &mut Criterion) {
    let p = MODEL.plan().means();
    let times = Grid::uniform_times(8.0, 0.1).expect("grid");
    assert_eq!(times.len(), 81);
    let mut group = c.benchmark_group("modes");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(1));
    let calls = AtomicUsize::new(0);
    let report = |_: usize, _: usize| {
        calls.fetch_add(1, Ordering::Relaxed);
    };
    // the callback is called (checked here: a filtered run measures nothing)
    let once = Request::new(&p, 20.0, &times, 10).with_order(Order::Gradient);
    evaluate(&MODEL, &once.with_progress(&report)).expect("ok");
    assert!(calls.load(Ordering::Relaxed) > 0);
    for modes in [10u32, 100, 1000, 10_000] {
        let req = Request::new(&p, 20.0, &times, modes);
        group.bench_with_input(BenchmarkId::new("value", modes), &modes, |b, _| {
            b.iter(|| evaluate(&MODEL, black_box(&req)).expect("ok"))
        });
        let first = req.with_order(Order::Gradient);
        group.bench_with_input(BenchmarkId::new("first_order", modes), &modes, |b, _| {
            b.iter(|| evaluate(&MODEL, black_box(&first)).expect("ok"))
        });
        let reporting = first.with_progress(&report);
        group.bench_with_input(
            BenchmarkId::new("first_order_progress", modes),
            &modes,
            |b, _| b.iter(|| evaluate(&MODEL, black_box(&reporting)).expect("ok")),
        );
    }
    group.finish();
}

/// Monte Carlo's cost against the number of samples (the paper's case, 100 to 10^6 samples;
/// the yardstick beside it to 10^5): linear, the statistics streamed (docs/performance.md; the
/// 10^6 point takes some minutes). `cargo bench --bench moments -- '^samples/'`, then
/// `cargo run --release --example scaling` for the slopes and the figure.
fn scaling_samples(c: &mut Criterion) {
    let sc = scenario(&PAPER_RANDOM);
    let g = grid(0.01, 10);
    let base = yardstick::Params::from_slice(&sc.means());
    let threads = rayon::current_num_threads();
    let mut group = c.benchmark_group("samples");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(3));
    // `cargo test --all-targets` runs each benchmark once, unoptimised: the largest counts only
    // under `cargo bench` (which passes `--bench`)
    let counts: &[usize] = if std::env::args().any(|a| a == "--bench") {
        &[100, 1000, 10_000, 100_000, 1_000_000]
    } else {
        &[100, 1000, 10_000]
    };
    for &n in counts {
        group.bench_with_input(BenchmarkId::new("monte_carlo", n), &n, |b, &n| {
            b.iter(|| monte_carlo(&MODEL, black_box(&sc), &g, mc(n), None).expect("ok"))
        });
        if n > 100_000 {
            continue;
        }
        group.bench_with_input(BenchmarkId::new("yardstick", n), &n, |b, &n| {
            b.iter(|| {
                let s = Sampler::new(sc.random_dists(), None, Design::Plain, n, 1).expect("ok");
                let draw = |i: usize, out: &mut [f64]| s.sample(i, out);
                yardstick::monte_carlo(black_box(&base), &draw, n, g.x, 0.01, 801, 10, threads)
            })
        });
    }
    group.finish();
}

fn scaling_random_parameters(c: &mut Criterion) {
    let sets: [&[&str]; 3] = [
        &["m_s"],
        &PAPER_RANDOM,
        &["L", "I", "zeta", "E", "rho", "m_s", "m_u", "v"],
    ];
    scaling(c, "random_parameters", &[1usize, 5, 8], |n| {
        let set = sets
            .iter()
            .find(|s| s.len() == n)
            .copied()
            .unwrap_or(&PAPER_RANDOM);
        (scenario(set), grid(0.01, 10))
    });
}

criterion_group!(
    benches,
    paper_case,
    scaling_time_points,
    scaling_modes,
    scaling_samples,
    evaluation_by_modes,
    scaling_random_parameters
);
criterion_main!(benches);
