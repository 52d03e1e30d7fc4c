//! The rough road (paper section 5.2): first-order moments over the seven random parameters
//! (COV 0.05) and random phases, with the exact phase variance, on the 801-point midspan history
//! (t = 0..8 s, 10 modes, the paper's spectrum with 240 harmonics); one Monte Carlo sample over
//! parameters and phases; and how both grow with the number of harmonics.
//!
//! `cargo bench --bench rough`. `one_sample` (the sums of exponentials, the road's comb by an
//! FFT) against `one_sample_exact` (the exact path they are tested against) in one run gives
//! the speed-up; `monte_carlo_10000` is the figure (10000 samples, 240 harmonics, 801
//! times, 10 modes, every core); `rough_harmonics/one_sample` the cost against the harmonics.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use vbi::models::rough_road::{MODEL, PLAN};
use vbi_core::analysis::{
    first_order, monte_carlo, Grid, McOptions, RandomRoad, Scenario, Surface,
};
use vbi_core::road::{Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{evaluate_into, Request, Workspace};

fn grid() -> Grid {
    Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road: Surface::Smooth,
        response: 0,
        step: None,
    }
}

/// The grid over `r` with random phases.
fn random(r: &RandomRoad, sensitivity: bool) -> Grid {
    Grid {
        road: Surface::RandomPhases {
            road: r.clone(),
            sensitivity,
        },
        ..grid()
    }
}

fn road(harmonics: usize) -> RandomRoad {
    let mut synthesis = SynthesisOptions::for_span(40.0, 1);
    synthesis.n_harmonics = harmonics;
    RandomRoad {
        psd: Psd::paper(),
        synthesis,
    }
}

/// What one Monte Carlo sample evaluates: the value history at the mean parameters on one
/// realisation of `r` (seed 3), sequentially, with a reused workspace.
fn one_sample<'a>(r: &RandomRoad, g: &'a Grid) -> impl FnMut() + 'a {
    one_sample_with(r, g, Workspace::default())
}

/// [`one_sample`] with the workspace `ws` (say the exact path's).
fn one_sample_with<'a>(r: &RandomRoad, g: &'a Grid, mut ws: Workspace) -> impl FnMut() + 'a {
    let profile = r.realisation(3).expect("profile");
    let p = PLAN.means();
    let mut out = vec![0.0; g.times.len()];
    move || {
        let road = Some(&profile);
        evaluate_into(
            &MODEL,
            &Request::new(&p, g.x, &g.times, g.modes).with_road(road),
            &mut ws,
            &mut out,
        )
        .expect("ok")
    }
}

fn paper_case(c: &mut Criterion) {
    let sc = Scenario::from_plan(&PLAN);
    assert_eq!(sc.random_indices().len(), 7);
    let g = grid();
    assert_eq!(g.times.len(), 801);
    let r = road(240);
    let mut group = c.benchmark_group("rough_801");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(4));
    group.bench_function("smooth_first_order", |b| {
        b.iter(|| first_order(&MODEL, black_box(&sc), &g).expect("ok"))
    });
    group.bench_function("first_order_exact_phase_variance", |b| {
        let g = random(&r, false);
        b.iter(|| first_order(&MODEL, black_box(&sc), &g).expect("ok"))
    });
    group.bench_function("first_order_with_sensitivity", |b| {
        let g = random(&r, true);
        b.iter(|| first_order(&MODEL, black_box(&sc), &g).expect("ok"))
    });
    // one sample: parameters at the means, one realisation of the 240 phases
    let mut one = one_sample(&r, &g);
    group.bench_function("one_sample", |b| b.iter(&mut one));
    let mut exact = one_sample_with(&r, &g, Workspace::default().with_exact_road_sums());
    group.bench_function("one_sample_exact", |b| b.iter(&mut exact));
    group.measurement_time(Duration::from_secs(10));
    let mc = |samples| {
        let o = McOptions {
            samples,
            seed: 1,
            design: Design::Plain,
        };
        let (g, sc) = (random(&r, false), &sc);
        move || monte_carlo(&MODEL, black_box(sc), &g, o, None).expect("ok")
    };
    let mut mc200 = mc(200);
    group.bench_function("monte_carlo_200", |b| b.iter(&mut mc200));
    group.measurement_time(Duration::from_secs(30));
    let mut mc10000 = mc(10000);
    group.bench_function("monte_carlo_10000", |b| b.iter(&mut mc10000));
    group.finish();
}

/// First order with the exact phase variance and one Monte Carlo sample, against the number
/// of harmonics.
fn harmonics(c: &mut Criterion) {
    let sc = Scenario::from_plan(&PLAN);
    let g = grid();
    let mut group = c.benchmark_group("rough_harmonics");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(2));
    for n in [30usize, 60, 120, 240, 480, 960] {
        let r = road(n);
        let rg = random(&r, false);
        group.bench_with_input(BenchmarkId::new("first_order", n), &n, |b, _| {
            b.iter(|| first_order(&MODEL, &sc, &rg).expect("ok"))
        });
        let mut one = one_sample(&r, &g);
        group.bench_with_input(BenchmarkId::new("one_sample", n), &n, |b, _| {
            b.iter(&mut one)
        });
    }
    group.finish();
}

criterion_group!(benches, paper_case, harmonics);
criterion_main!(benches);
