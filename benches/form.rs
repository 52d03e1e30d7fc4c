//! FORM on the paper's case: the probability that the peak of the midspan displacement over the
//! crossing (t = 0..8 s, step 0.01 s, 801 times, 10 modes) exceeds 6 mm, the five random
//! parameters at COV 0.05 (P about 9e-3, beta about 2.37). Beside it, in the same group, one
//! first-order moment evaluation of the same history (`first_order`), the denominator of the
//! ratio the report gives, and one value-and-gradient evaluation of the peak (`one_gradient`),
//! the unit FORM's evaluation count is in.
//!
//! `cargo bench --bench form` (the goal: FORM under 50 ms).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::form::{self, FormOptions, LimitState, Quantity, Response, Transform};
use vbi_core::analysis::{first_order, Grid, Scenario, Surface};
use vbi_core::Kernels;

fn paper_case(c: &mut Criterion) {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(&["I", "E", "rho", "m_s", "m_u"])
        .expect("known");
    sc.set_cov_all(0.05).expect("valid COV");
    let grid = Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road: Surface::Smooth,
        response: 0,
        step: None,
    };
    let response = Response::new(&MODEL, &grid, Quantity::Peak).expect("response");
    let state = LimitState::new(response, 0.006).expect("limit");
    let tr = Transform::new(&sc).expect("transform");
    let r = form::form(&state, &tr, &FormOptions::default()).expect("converges");
    eprintln!(
        "FORM: beta {}, P {:e}, {} evaluations",
        r.beta, r.probability, r.evaluations
    );
    let means = sc.means();
    let mut group = c.benchmark_group("form_paper");
    group.sample_size(20);
    group.bench_function("form", |b| {
        b.iter(|| form::form(black_box(&state), &tr, &FormOptions::default()).expect("ok"))
    });
    group.bench_function("first_order", |b| {
        b.iter(|| first_order(&MODEL, black_box(&sc), &grid).expect("ok"))
    });
    group.bench_function("one_gradient", |b| {
        b.iter(|| {
            state
                .response
                .evaluate(black_box(&means), true)
                .expect("ok")
        })
    });
    group.finish();
}

criterion_group!(benches, paper_case);
criterion_main!(benches);
