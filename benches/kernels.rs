//! Benchmarks of the generated kernels of the smooth-road model, of a time history built from
//! them, and of the engine processing the model file.
//!
//! `cargo bench --bench kernels`. Goals (issue 2): gradient cost / value cost <= 4, Hessian cost
//! / value cost <= 15 (compare `integrand/grad` and `integrand/hess` with `integrand/value`); a
//! first-order time history at midspan over 801 points with 10 modes under 5 ms; the engine
//! processes the model file in under 1 s.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use vbi::models::smooth_road as m;
use vbi_core::{Kernels, ModeContext};
use vbi_core::{Order, Request};

#[path = "yardstick/mod.rs"]
mod yardstick;

/// A point inside the span and inside the vehicle's crossing (`L/v` = 8 s): midspan, `t` =
/// 4 s, `tau` = 2.5 s, first mode.
const X: f64 = 20.0;
const T: f64 = 4.0;
const TAU: f64 = 2.5;
const J: f64 = 1.0;

/// The paper's means (Tables 1-2), as stated in the model file.
fn means() -> [f64; m::N_PARAMS] {
    m::Params::default().to_array()
}

fn integrand(c: &mut Criterion) {
    let p = means();
    let mut g = c.benchmark_group("integrand");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function("value", |b| {
        b.iter(|| m::integrand(black_box(&p), black_box(X), black_box(T), black_box(TAU), J))
    });
    let mut grad = [0.0; m::N_PARAMS];
    g.bench_function("grad", |b| {
        b.iter(|| {
            m::integrand_grad(
                black_box(&p),
                black_box(X),
                black_box(T),
                black_box(TAU),
                J,
                &mut grad,
            );
            black_box(&grad);
        })
    });
    let mut hess = [0.0; m::N_HESS];
    g.bench_function("hess", |b| {
        b.iter(|| {
            m::integrand_hess(
                black_box(&p),
                black_box(X),
                black_box(T),
                black_box(TAU),
                J,
                &mut hess,
            );
            black_box(&hess);
        })
    });
    g.finish();
}

/// The per-mode slot kernels the time history calls: coefficients once per mode, limits and
/// outer expressions once per mode and time point; for derivative orders 0, 1 and 2.
fn slots(c: &mut Criterion) {
    let p = means();
    let plan = &m::PLAN;
    let mut coefs = vec![0.0; plan.n_coefs[2]];
    let mut lims = vec![0.0; plan.n_limits[2].max(1)];
    let mut out = vec![0.0; plan.n_outputs(Order::Hessian)];
    // integral values of the right magnitude (their values do not change the cost)
    let ints: Vec<f64> = (0..plan.n_integrals[2].max(1))
        .map(|k| 1e-3 / (k as f64 + 1.0))
        .collect();
    let mode = ModeContext {
        p: &p,
        x: X,
        j: J,
        road: None,
    };
    m::MODEL.coefficients(Order::Hessian, &mode, &mut coefs);
    let mut g = c.benchmark_group("slots");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    // through `Kernels`, whose methods call the generated slot functions of each order (those
    // take only the arguments they read, and equal bodies are one function)
    for order in Order::ALL {
        let o = order.index();
        let mut scratch = coefs.clone();
        g.bench_function(format!("coefficients_{o}"), |b| {
            b.iter(|| {
                m::MODEL.coefficients(order, black_box(&mode), &mut scratch);
                black_box(&scratch);
            })
        });
        g.bench_function(format!("limits_{o}"), |b| {
            b.iter(|| {
                m::MODEL.limits(order, black_box(&mode), black_box(T), &mut lims);
                black_box(&lims);
            })
        });
        g.bench_function(format!("outer_{o}"), |b| {
            b.iter(|| {
                m::MODEL.outer(
                    order,
                    black_box(&mode),
                    black_box(T),
                    &coefs,
                    &ints,
                    &mut out,
                );
                black_box(&out);
            })
        });
    }
    g.finish();
}

/// Time histories at midspan, `t = 0..8 s` step 0.01 s (801 points), 10 modes, at the means
/// (`v` = 5 m/s): value only, value and gradient (the goal: under 5 ms), and with the Hessian;
/// the gradient and the Hessian by the five random parameters only (`order_1_random`,
/// `order_2_random`: `Request::with_wrt`, what first and second order ask for); the value and
/// that gradient by `evaluate_into` with one workspace and buffer reused (`order_0_reused`,
/// `order_1_reused`); beside them the hand-written yardstick's value (`yardstick_value`) and
/// value and gradient in the five random parameters (`yardstick_grad`), the denominators of the
/// speed ratios.
fn history(c: &mut Criterion) {
    let p = means();
    let times: Vec<f64> = (0..=800).map(|k| f64::from(k) * 0.01).collect();
    // sanity: the value is a deflection of millimetres downwards at midspan
    let h = vbi_core::evaluate(
        &m::MODEL,
        &Request::new(&p, X, &times, 10).with_order(Order::Gradient),
    )
    .expect("evaluates");
    let mid = h.row(400)[0];
    assert!(mid < 0.0 && mid > -0.1, "W(L/2, 4 s) = {mid}");
    let mut g = c.benchmark_group("history_801x10");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for order in Order::ALL {
        g.bench_function(format!("order_{}", order.index()), |b| {
            b.iter(|| {
                vbi_core::evaluate(
                    &m::MODEL,
                    &Request::new(black_box(&p), X, &times, 10).with_order(order),
                )
                .expect("evaluates")
            })
        });
    }
    // the derivatives by the paper's five random parameters only (I, E, rho, m_s, m_u), as
    // first and second order ask for them
    let random = [1, 3, 4, 5, 6];
    for order in [Order::Gradient, Order::Hessian] {
        g.bench_function(format!("order_{}_random", order.index()), |b| {
            b.iter(|| {
                vbi_core::evaluate(
                    &m::MODEL,
                    &Request::new(black_box(&p), X, &times, 10)
                        .with_order(order)
                        .with_wrt(&random),
                )
                .expect("evaluates")
            })
        });
    }
    // the same two histories by `evaluate_into`, one workspace and buffer reused across the
    // calls (what a caller evaluating repeatedly can do; `evaluate` builds both afresh)
    for (order, wrt) in [(Order::Value, None), (Order::Gradient, Some(&random[..]))] {
        let n_out = m::MODEL.plan().n_outputs(order);
        let mut ws = vbi_core::Workspace::default();
        let mut data = vec![0.0; times.len() * n_out];
        g.bench_function(format!("order_{}_reused", order.index()), |b| {
            b.iter(|| {
                let req = Request::new(black_box(&p), X, &times, 10).with_order(order);
                let req = match wrt {
                    Some(w) => req.with_wrt(w),
                    None => req,
                };
                vbi_core::evaluate_into(&m::MODEL, &req, &mut ws, &mut data).expect("evaluates");
            })
        });
    }
    let ys = yardstick::Params::from_slice(&p);
    let mut w = vec![0.0; times.len()];
    g.bench_function("yardstick_value", |b| {
        b.iter(|| yardstick::history(black_box(&ys), X, 0.01, 10, &mut w))
    });
    let mut out = vec![0.0; times.len() * yardstick::N_GRAD];
    let mut scratch = Vec::new();
    g.bench_function("yardstick_grad", |b| {
        b.iter(|| yardstick::history_grad(black_box(&ys), X, 0.01, 10, &mut scratch, &mut out))
    });
    g.finish();
}

/// Parsing, checking, building, differentiating and lowering the model file at run time.
fn engine(c: &mut Criterion) {
    let src = include_str!("../model/smooth_road.vbi");
    let mut g = c.benchmark_group("engine");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(10);
    g.bench_function("from_source", |b| {
        b.iter(|| {
            vbi_core::Engine::from_source(black_box(src), "model/smooth_road.vbi")
                .expect("compiles")
        })
    });
    g.finish();
}

criterion_group!(benches, integrand, slots, history, engine);
criterion_main!(benches);
