//! The coupled quarter car (`model/quarter_car.vbi`) against the moving force
//! (`model/smooth_road.vbi`, `model/rough_road.vbi`) in one run, so that the ratios survive a
//! noisy machine: 10 modes, t = 0..8 s every 0.01 s (801 output times), midspan, the default
//! integration step.
//!
//! - `value`: one value-only evaluation (one Monte Carlo sample's work, sequential);
//! - `first_order`: first-order moments, 7 random parameters (the quarter car: the paper's rough
//!   set `m_s, m_u, rho, E, I, k_t, C_t`; the moving force: the 5 of those it has);
//! - `second_order`: the same with the Hessian;
//! - `monte_carlo_1000`: 1000 samples on both cores (the time is linear in the samples: ten
//!   times this is the 10000-sample run, kept out of the bench for its length);
//! - `rough_first_order_240`: the rough road, random phases (240 harmonics): first order with
//!   the exact phase variance;
//! - `kernels_801/quarter_car`: the generated coefficient kernels alone (value order), the
//!   global rows, the mode shapes' angles and shapes (`vbi_core::mode_shapes`), 10 modes'
//!   member rows and the road arguments at each of the 801 output times: the part of a value-only evaluation no integrator can avoid (one evaluation per
//!   output time at least).
//!
//! `cargo bench --bench coupled`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::{quarter_car, rough_road, smooth_road};
use vbi_core::analysis::{
    first_order, monte_carlo, second_order, Grid, McOptions, RandomRoad, Scenario, Surface,
};
use vbi_core::road::{Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{evaluate, Kernels, ModeContext, Order, Request};

const CAR_RANDOM: [&str; 7] = ["m_s", "m_u", "rho", "E", "I", "k_t", "C_t"];
const FORCE_RANDOM: [&str; 5] = ["m_s", "m_u", "rho", "E", "I"];

fn scenario(k: &dyn Kernels, random: &[&str]) -> Scenario {
    let mut sc = Scenario::from_plan(k.plan());
    sc.set_random(random).expect("known parameters");
    sc.set_cov_all(0.05).expect("valid COV");
    sc
}

fn grid(road: Surface) -> Grid {
    Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road,
        response: 0,
        step: None,
    }
}

fn rough() -> Surface {
    Surface::RandomPhases {
        road: RandomRoad {
            psd: Psd::paper(),
            synthesis: SynthesisOptions::for_span(40.0, 0),
        },
        sensitivity: false,
    }
}

/// Value, first and second order, smooth road.
fn smooth(c: &mut Criterion) {
    let car: &dyn Kernels = &quarter_car::MODEL;
    let force: &dyn Kernels = &smooth_road::MODEL;
    let g = grid(Surface::Smooth);
    assert_eq!(g.times.len(), 801);
    let mut group = c.benchmark_group("coupled_vs_moving_force");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(3));
    for (name, k, random) in [
        ("quarter_car", car, &CAR_RANDOM[..]),
        ("moving_force", force, &FORCE_RANDOM[..]),
    ] {
        let p = k.plan().means();
        let req = Request::new(&p, g.x, &g.times, g.modes);
        group.bench_function(format!("value/{name}"), |b| {
            b.iter(|| evaluate(k, black_box(&req)).expect("ok"))
        });
        let sc = scenario(k, random);
        group.bench_function(format!("first_order/{name}"), |b| {
            b.iter(|| first_order(k, black_box(&sc), &g).expect("ok"))
        });
        group.bench_function(format!("second_order/{name}"), |b| {
            b.iter(|| second_order(k, black_box(&sc), &g).expect("ok"))
        });
    }
    group.finish();
}

/// Monte Carlo, 1000 samples, smooth road.
fn monte_carlo_1000(c: &mut Criterion) {
    let car: &dyn Kernels = &quarter_car::MODEL;
    let force: &dyn Kernels = &smooth_road::MODEL;
    let g = grid(Surface::Smooth);
    let mut group = c.benchmark_group("coupled_vs_moving_force");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(10));
    let o = McOptions {
        samples: 1_000,
        seed: 1,
        design: Design::Plain,
    };
    for (name, k, random) in [
        ("quarter_car", car, &CAR_RANDOM[..]),
        ("moving_force", force, &FORCE_RANDOM[..]),
    ] {
        let sc = scenario(k, random);
        group.bench_function(format!("monte_carlo_1000/{name}"), |b| {
            b.iter(|| monte_carlo(k, black_box(&sc), &g, o, None).expect("ok"))
        });
    }
    group.finish();
}

/// The rough road with random phases: first order with the exact phase variance.
fn rough_first_order(c: &mut Criterion) {
    let car: &dyn Kernels = &quarter_car::MODEL;
    let force: &dyn Kernels = &rough_road::MODEL;
    let g = grid(rough());
    let mut group = c.benchmark_group("coupled_vs_moving_force");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(5));
    for (name, k) in [("quarter_car", car), ("moving_force", force)] {
        let sc = scenario(k, &CAR_RANDOM);
        group.bench_function(format!("rough_first_order_240/{name}"), |b| {
            b.iter(|| first_order(k, black_box(&sc), &g).expect("ok"))
        });
    }
    group.finish();
}

/// The generated kernels alone, value order, at the 801 output times.
fn kernels(c: &mut Criterion) {
    let car = quarter_car::MODEL.coupled().expect("a coupled model");
    let plan = car.system();
    let p = quarter_car::MODEL.plan().means();
    let g = grid(Surface::Smooth);
    let mut glob = vec![0.0; plan.n_global_rows() * plan.n_cols()];
    let mut mem = vec![0.0; g.modes as usize * plan.n_member_rows() * plan.n_cols()];
    let mut args = vec![0.0; 2 * plan.n_road_args];
    let mut angles = vec![0.0; plan.n_angles];
    let ns = plan.n_shapes();
    let mut shapes = vec![0.0; ns * g.modes as usize];
    let mut group = c.benchmark_group("coupled_vs_moving_force");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(2));
    group.bench_function("kernels_801/quarter_car", |b| {
        b.iter(|| {
            for &t in &g.times {
                let ctx = |j: usize| ModeContext {
                    p: &p,
                    x: g.x,
                    j: j as f64,
                    road: None,
                };
                car.global_rows(Order::Value, &ctx(1), t, &mut glob);
                // the mode shapes of every mode, as the integrator forms them
                car.angles(Order::Value, &ctx(1), t, &mut angles);
                vbi_core::mode_shapes(&angles, g.modes as usize, &mut shapes);
                let n = plan.n_member_rows() * plan.n_cols();
                let per_mode = mem.chunks_mut(n).zip(shapes.chunks(ns.max(1)));
                for (j, (rows, sh)) in per_mode.enumerate() {
                    car.member_rows_with(Order::Value, &ctx(j + 1), t, sh, rows);
                }
                car.road_args(Order::Value, &ctx(1), t, &mut args);
                black_box((&glob, &mem, &args));
            }
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    smooth,
    monte_carlo_1000,
    rough_first_order,
    kernels
);
criterion_main!(benches);
