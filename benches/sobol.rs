//! Sobol indices by Monte Carlo (`vbi_core::analysis::sobol`) against plain Monte Carlo on the
//! paper's smooth-road case (801 times, 10 modes, the 5 random parameters at COV 0.05), at the
//! same number of model evaluations: Monte Carlo with 1793 samples, Sobol with N = 256 base
//! samples (N (k + 2) + 1 = 1793 evaluations; 4 blocks of 64 rows, so that 2 threads share them
//! evenly), without and with the bootstrap (200 replicates at the table's times and the plot's
//! 41, as `vbi run --sobol` keeps them). The time ratio is the cost per model evaluation
//! relative to Monte Carlo.
//!
//! `cargo bench --bench sobol -- sobol`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::sobol::{interval_times, sobol, SobolOptions};
use vbi_core::analysis::{merge_times, monte_carlo, Grid, McOptions, Scenario, TABLE_TIMES};
use vbi_core::stats::Design;
use vbi_core::Kernels;

fn bench(c: &mut Criterion) {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(&["I", "E", "rho", "m_s", "m_u"])
        .expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    let (times, table_idx) =
        merge_times(Grid::uniform_times(8.0, 0.01).expect("grid"), &TABLE_TIMES);
    let grid = Grid {
        x: 20.0,
        times,
        modes: 10,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    assert_eq!(grid.times.len(), 801);
    let ci = interval_times(grid.times.len(), &table_idx);
    let mut group = c.benchmark_group("sobol");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    let mc = McOptions {
        samples: 1793,
        seed: 1,
        design: Design::Plain,
    };
    group.bench_function("mc_1793", |b| {
        b.iter(|| monte_carlo(&MODEL, &sc, &grid, mc, None).expect("runs"))
    });
    for (name, bootstrap) in [("sobol_256_no_bootstrap", 0), ("sobol_256", 200)] {
        let options = SobolOptions {
            base_samples: 256,
            seed: 1,
            bootstrap,
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                let s = sobol(&MODEL, &sc, &grid, options, &ci, None).expect("runs");
                assert_eq!(s.evaluations, 1793);
                s
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
