//! The run-time model path (`vbi run --model FILE`: an [`Engine`] built from the model file,
//! its slot functions compiled to register bytecode when the file is read) beside the compiled
//! path (the kernels `vbi_macros::model!` generated at build time), in one run so that the
//! ratios survive a noisy machine. Each benchmark is named `.../compiled` or `.../runtime`; the
//! goal (issue 14) is runtime / compiled <= 3 for every pair.
//!
//! - `runtime_history`: one time history at midspan, t = 0..8 s every 0.01 s (801 points),
//!   10 modes, at the means, for the value, the gradient and the Hessian: the smooth road
//!   (`smooth_road.vbi`), the rough road on one fixed profile (`rough_road.vbi`, 60 harmonics)
//!   and the coupled quarter car on the smooth road (`quarter_car.vbi`, integrated in time with
//!   its forward sensitivities);
//! - `runtime_monte_carlo`: Monte Carlo over the paper's random parameters at COV 0.05 on both
//!   cores (the time is linear in the samples): the smooth road (200 samples), the rough road
//!   with random phases (40 samples) and the quarter car on the smooth road (40 samples);
//! - `runtime_compile`: reading the model files into engines (parse, derivatives, lowering and
//!   the bytecode).
//!
//! `cargo bench --bench runtime` (a group alone: `cargo bench --bench runtime -- monte_carlo`).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::{quarter_car, rough_road, smooth_road};
use vbi_core::analysis::{monte_carlo, Grid, McOptions, RandomRoad, Scenario, Surface};
use vbi_core::road::{Profile, Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{evaluate, Engine, Kernels, Order, Request};

/// The models: name, generated kernels, the engine of the same file, and the road of the history.
fn models() -> Vec<(&'static str, &'static dyn Kernels, Engine, Option<Profile>)> {
    let engine = |src: &str, file: &str| {
        let e = Engine::from_source(src, file).expect("the model file compiles");
        assert!(
            e.is_compiled(),
            "{file}: the slot functions compile to bytecode"
        );
        e
    };
    // the paper's spectrum up to 0.75 cycle/m: 60 harmonics (240 make the rough Hessian history
    // take seconds on either path, and its ratio smaller: more of the work is shared)
    let opts = SynthesisOptions {
        n_harmonics: 60,
        ..SynthesisOptions::for_span(40.0, 1)
    };
    let road = Profile::synthesize(&Psd::paper(), &opts).expect("the paper's road");
    vec![
        (
            "smooth",
            &smooth_road::MODEL,
            engine(smooth_road::SOURCE, "model/smooth_road.vbi"),
            None,
        ),
        (
            "rough",
            &rough_road::MODEL,
            engine(rough_road::SOURCE, "model/rough_road.vbi"),
            Some(road),
        ),
        (
            "quarter_car",
            &quarter_car::MODEL,
            engine(quarter_car::SOURCE, "model/quarter_car.vbi"),
            None,
        ),
    ]
}

fn times() -> Vec<f64> {
    Grid::uniform_times(8.0, 0.01).expect("grid")
}

fn histories(c: &mut Criterion) {
    let times = times();
    let mut g = c.benchmark_group("runtime_history");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for (name, compiled, engine, road) in models() {
        let p = compiled.plan().means();
        let req = Request::new(&p, 20.0, &times, 10).with_road(road.as_ref());
        for order in Order::ALL {
            let req = req.with_order(order);
            let label = ["value", "gradient", "hessian"][order.index()];
            let paths: [(&str, &dyn Kernels); 2] = [("compiled", compiled), ("runtime", &engine)];
            for (path, k) in paths {
                g.bench_function(format!("{name}/{label}/{path}"), |b| {
                    b.iter(|| evaluate(k, black_box(&req)).expect("evaluates"))
                });
            }
        }
    }
    g.finish();
}

fn monte_carlo_runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("runtime_monte_carlo");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(3));
    let phases = Surface::RandomPhases {
        road: RandomRoad {
            psd: Psd::paper(),
            synthesis: SynthesisOptions::for_span(40.0, 0),
        },
        sensitivity: false,
    };
    let paper = ["I", "E", "rho", "m_s", "m_u"];
    let seven = ["m_s", "m_u", "rho", "E", "I", "k_t", "C_t"];
    for (name, compiled, engine, _) in models() {
        let (random, road, samples): (&[&str], Surface, usize) = match name {
            "smooth" => (&paper, Surface::Smooth, 200),
            "rough" => (&seven, phases.clone(), 40),
            _ => (&seven, Surface::Smooth, 40),
        };
        let mut sc = Scenario::from_plan(compiled.plan());
        sc.set_random(random).expect("known parameters");
        sc.set_cov_all(0.05).expect("valid COV");
        let grid = Grid {
            x: 20.0,
            times: times(),
            modes: 10,
            road,
            response: 0,
            step: None,
        };
        let opts = McOptions {
            samples,
            seed: 1,
            design: Design::Plain,
        };
        let paths: [(&str, &dyn Kernels); 2] = [("compiled", compiled), ("runtime", &engine)];
        for (path, k) in paths {
            g.bench_function(format!("{name}_{samples}/{path}"), |b| {
                b.iter(|| monte_carlo(k, black_box(&sc), &grid, opts, None).expect("runs"))
            });
        }
    }
    g.finish();
}

fn compile(c: &mut Criterion) {
    let mut g = c.benchmark_group("runtime_compile");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for (name, src) in [
        ("smooth", smooth_road::SOURCE),
        ("rough", rough_road::SOURCE),
        ("quarter_car", quarter_car::SOURCE),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| Engine::from_source(black_box(src), "model.vbi").expect("compiles"))
        });
    }
    g.finish();
}

criterion_group!(benches, histories, monte_carlo_runs, compile);
criterion_main!(benches);
