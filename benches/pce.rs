//! Polynomial chaos on the paper's smooth-road case (801 times, 10 modes, COV 0.05), beside
//! first order and 10000-sample Monte Carlo in the same run (the figures of docs/pce.md are
//! ratios of these): the paper's 5 random parameters, and 8 (the span, the damping and the
//! speed too). The chaos is the default one (Smolyak level 3, degree 3), and a gradient-enhanced
//! Sobol regression of degree 3.
//!
//! `cargo bench --bench pce` (about two minutes).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::pce::{pce, Design, PceOptions};
use vbi_core::analysis::{first_order, monte_carlo, Grid, McOptions, Scenario, Surface};
use vbi_core::stats::Design as McDesign;
use vbi_core::Kernels;

fn scenario(random: &[&str]) -> Scenario {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(random).expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    sc
}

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

fn chaos(c: &mut Criterion) {
    let g = grid();
    assert_eq!(g.times.len(), 801);
    let sets: [(&str, &[&str]); 2] = [
        ("5", &["I", "E", "rho", "m_s", "m_u"]),
        ("8", &["I", "E", "rho", "m_s", "m_u", "L", "zeta", "v"]),
    ];
    let mut group = c.benchmark_group("pce");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    for (n, random) in sets {
        let sc = scenario(random);
        let smolyak = PceOptions::default();
        let enhanced = PceOptions {
            design: Design::Sobol,
            gradient: true,
            ..PceOptions::default()
        };
        group.measurement_time(Duration::from_secs(5));
        group.bench_function(format!("first_order_{n}"), |b| {
            b.iter(|| first_order(&MODEL, black_box(&sc), &g).expect("ok"))
        });
        group.bench_function(format!("chaos_smolyak3_{n}"), |b| {
            b.iter(|| pce(&MODEL, black_box(&sc), &g, &smolyak).expect("ok"))
        });
        group.bench_function(format!("chaos_sobol3_gradient_{n}"), |b| {
            b.iter(|| pce(&MODEL, black_box(&sc), &g, &enhanced).expect("ok"))
        });
        group.measurement_time(Duration::from_secs(15));
        let mc = McOptions {
            samples: 10_000,
            seed: 1,
            design: McDesign::Plain,
        };
        group.bench_function(format!("monte_carlo_10000_{n}"), |b| {
            b.iter(|| monte_carlo(&MODEL, black_box(&sc), &g, mc, None).expect("ok"))
        });
    }
    group.finish();
}

criterion_group!(benches, chaos);
criterion_main!(benches);
