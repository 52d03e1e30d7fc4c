//! The generated smooth-road kernels against independent references:
//! - the value against Fryba's closed form and the static limit;
//! - every gradient and Hessian entry against central finite differences and against dual
//!   numbers pushed through the engine's interpreter of the *underived* response (quadrature
//!   whose nodes move with the limits, so Leibniz' rule is in the arithmetic, not in the code);
//! - the generated code against the engine interpreting the same lowered DAG;
//! - the same on a model whose Leibniz boundary term is non-zero.

use num_dual::{Dual64, HyperDual64};
use vbi::models::smooth_road as sr;
use vbi_core::oracle::{fryba_response, static_deflection, BeamParams};
use vbi_core::oracle::{Env, Interp};
use vbi_core::symbolic::build::hess_index;
use vbi_core::Engine;
use vbi_core::Kernels;
use vbi_core::{evaluate, Order, Request};
use vbi_test_utils::{engine, norm_rel};

mod leibniz_model {
    vbi_macros::model!("tests/models/leibniz.vbi");
}
use leibniz_model::leibniz as lb;

/// Times that avoid the kink at t = L/v (8 s at the means), where one-sided derivatives differ.
const TIMES: [f64; 6] = [0.37, 1.6, 2.8, 4.4, 7.3, 9.6];
const MODES: u32 = 10;

fn means() -> Vec<f64> {
    sr::Params::default().to_array().to_vec()
}

/// A deterministic "random" point within +-15 % of the means (xorshift).
fn perturbed(seed: u64, p: &[f64]) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    p.iter()
        .map(|&m| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            m * (1.0 + 0.3 * (u - 0.5))
        })
        .collect()
}

fn column(k: &dyn Kernels, order: Order, p: &[f64], x: f64, times: &[f64], m: usize) -> Vec<f64> {
    let h = evaluate(k, &Request::new(p, x, times, MODES).with_order(order)).expect("evaluate");
    (0..times.len()).map(|i| h.row(i)[m]).collect()
}

#[test]
fn value_matches_fryba_closed_form() {
    let p = means();
    let times: Vec<f64> = (1..=60).map(|k| 0.2 * f64::from(k)).collect();
    for &x in &[20.0, 13.0, 37.5] {
        let h = evaluate(&sr::MODEL, &Request::new(&p, x, &times, MODES)).unwrap();
        let b = BeamParams {
            l: p[0],
            i: p[1],
            zeta: p[2],
            e: p[3],
            rho: p[4],
            p: (p[5] + p[6]) * 9.81,
            v: p[7],
        };
        let reference: Vec<f64> = times
            .iter()
            .map(|&t| fryba_response(&b, x, t, MODES))
            .collect();
        let err = norm_rel(&h.values(), &reference);
        assert!(err < 1e-8, "x = {x}: relative error {err:e} against Fryba");
        for (k, &t) in times.iter().enumerate() {
            let rel = (h.row(k)[0] - reference[k]).abs() / reference[k].abs().max(1e-12);
            assert!(
                rel < 1e-8 || reference[k].abs() < 1e-7,
                "x = {x}, t = {t}: {rel:e}"
            );
        }
    }
}

#[test]
fn slow_crossing_tends_to_the_static_deflection() {
    let mut p = means();
    p[7] = 0.001; // v [m/s]
    let weight = (p[5] + p[6]) * 9.81;
    for &a in &[5.0, 10.0, 20.0, 31.0] {
        let t = a / p[7];
        let h = evaluate(&sr::MODEL, &Request::new(&p, 20.0, &[t], 50)).unwrap();
        let w_static = static_deflection(weight, p[3], p[1], p[0], a, 20.0);
        let rel = (h.row(0)[0] - w_static).abs() / w_static.abs();
        assert!(
            rel < 1e-5,
            "load at {a} m: {} vs static {w_static}: {rel:e}",
            h.row(0)[0]
        );
        if a <= 20.0 {
            // midspan formula, downward negative
            let l = p[0];
            let mid = -weight * a * (3.0 * l * l - 4.0 * a * a) / (48.0 * p[3] * p[1]);
            assert!((w_static - mid).abs() < 1e-12 * mid.abs());
        }
    }
}

#[test]
fn generated_kernels_agree_with_the_interpreter() {
    let models: [(&str, &dyn Kernels); 2] = [
        ("model/smooth_road.vbi", &sr::MODEL),
        ("tests/models/leibniz.vbi", &lb::MODEL),
    ];
    for (path, k) in models {
        let e = engine(path);
        let p = k.plan().means();
        for seed in 0..3 {
            let q = if seed == 0 {
                p.clone()
            } else {
                perturbed(seed, &p)
            };
            let a = evaluate(
                k,
                &Request::new(&q, 3.3, &TIMES, MODES).with_order(Order::Hessian),
            )
            .unwrap();
            let b = evaluate(
                &e,
                &Request::new(&q, 3.3, &TIMES, MODES).with_order(Order::Hessian),
            )
            .unwrap();
            for (x, y) in a.data.iter().zip(&b.data) {
                assert!(
                    (x - y).abs() <= 1e-12 * y.abs().max(1e-300) + 1e-300,
                    "{}: {x} vs {y}",
                    path
                );
            }
        }
    }
}

/// Central differences of `f` in parameter `i` with relative step `h`.
fn central(
    k: &dyn Kernels,
    order: Order,
    p: &[f64],
    x: f64,
    i: usize,
    m: usize,
    h: f64,
) -> Vec<f64> {
    let step = h * p[i].abs();
    let (mut up, mut down) = (p.to_vec(), p.to_vec());
    up[i] += step;
    down[i] -= step;
    let fu = column(k, order, &up, x, &TIMES, m);
    let fd = column(k, order, &down, x, &TIMES, m);
    fu.iter()
        .zip(&fd)
        .map(|(a, b)| (a - b) / (2.0 * step))
        .collect()
}

fn check_fd(k: &dyn Kernels, x: f64) {
    let n = k.plan().n_params();
    let p0 = k.plan().means();
    for seed in 0..3 {
        let p = if seed == 0 {
            p0.clone()
        } else {
            perturbed(seed + 10, &p0)
        };
        for i in 0..n {
            let name = &k.plan().params[i].name;
            let an = column(k, Order::Gradient, &p, x, &TIMES, 1 + i);
            let fd = central(k, Order::Value, &p, x, i, 0, 1e-6);
            let err = norm_rel(&fd, &an);
            assert!(
                err < 1e-6,
                "{} d/d{name} (point {seed}): {err:e}",
                k.plan().name
            );
            for jj in 0..=i {
                let an = column(k, Order::Hessian, &p, x, &TIMES, 1 + n + hess_index(i, jj));
                let fd = central(k, Order::Gradient, &p, x, i, 1 + jj, 1e-6);
                let err = norm_rel(&fd, &an);
                let other = &k.plan().params[jj].name;
                assert!(
                    err < 1e-6,
                    "{} d2/d{name}d{other} (point {seed}): {err:e}",
                    k.plan().name
                );
            }
        }
    }
}

#[test]
fn smooth_road_derivatives_match_finite_differences() {
    check_fd(&sr::MODEL, 20.0);
    check_fd(&sr::MODEL, 7.0);
}

#[test]
fn leibniz_model_derivatives_match_finite_differences() {
    check_fd(&lb::MODEL, 3.3);
}

/// Value, gradient and Hessian of the underived response by dual numbers through the
/// interpreter, at one time.
fn oracle(e: &Engine, p: &[f64], x: f64, t: f64, modes: u32) -> (Vec<f64>, Vec<f64>) {
    let n = p.len();
    let g = &e.ir().graph;
    let w = e.derived().value;
    let mut grad = vec![0.0; n];
    for (i, gi) in grad.iter_mut().enumerate() {
        let ps: Vec<Dual64> = (0..n)
            .map(|k| {
                if k == i {
                    Dual64::from(p[k]).derivative()
                } else {
                    Dual64::from(p[k])
                }
            })
            .collect();
        let env = Env {
            params: &ps,
            x: Dual64::from(x),
            t: Dual64::from(t),
            j: Dual64::from(0.0),
            modes,
            ints: &[],
        };
        *gi = Interp::new(g, env).eval(w).eps;
    }
    let mut hess = vec![0.0; n * (n + 1) / 2];
    for i in 0..n {
        for jj in 0..=i {
            let ps: Vec<HyperDual64> = (0..n)
                .map(|k| {
                    let mut d = HyperDual64::from(p[k]);
                    if k == i {
                        d.eps1 = 1.0;
                    }
                    if k == jj {
                        d.eps2 = 1.0;
                    }
                    d
                })
                .collect();
            let env = Env {
                params: &ps,
                x: HyperDual64::from(x),
                t: HyperDual64::from(t),
                j: HyperDual64::from(0.0),
                modes,
                ints: &[],
            };
            hess[hess_index(i, jj)] = Interp::new(g, env).eval(w).eps1eps2;
        }
    }
    (grad, hess)
}

fn check_oracle(k: &dyn Kernels, path: &str, x: f64, times: &[f64], modes: u32) {
    let e = engine(path);
    let n = k.plan().n_params();
    let p0 = k.plan().means();
    for seed in 0..2 {
        let p = if seed == 0 {
            p0.clone()
        } else {
            perturbed(seed + 20, &p0)
        };
        let h = evaluate(
            k,
            &Request::new(&p, x, times, modes).with_order(Order::Hessian),
        )
        .unwrap();
        let mut an_g = vec![vec![]; n];
        let mut or_g = vec![vec![]; n];
        let mut an_h = vec![vec![]; n * (n + 1) / 2];
        let mut or_h = vec![vec![]; n * (n + 1) / 2];
        for (ti, &t) in times.iter().enumerate() {
            let (g, hs) = oracle(&e, &p, x, t, modes);
            for i in 0..n {
                an_g[i].push(h.row(ti)[1 + i]);
                or_g[i].push(g[i]);
            }
            for m in 0..hs.len() {
                an_h[m].push(h.row(ti)[1 + n + m]);
                or_h[m].push(hs[m]);
            }
        }
        for i in 0..n {
            let err = norm_rel(&an_g[i], &or_g[i]);
            assert!(
                err < 1e-10,
                "{path} d/d{} (point {seed}): {err:e}",
                k.plan().params[i].name
            );
        }
        for m in 0..an_h.len() {
            let err = norm_rel(&an_h[m], &or_h[m]);
            let name = vbi_core::output_name(k.plan(), 1 + n + m);
            assert!(err < 1e-10, "{path} {name} (point {seed}): {err:e}");
        }
    }
}

#[test]
fn smooth_road_derivatives_match_dual_number_oracle() {
    check_oracle(
        &sr::MODEL,
        "model/smooth_road.vbi",
        20.0,
        &[1.6, 4.4, 9.6],
        4,
    );
}

#[test]
fn leibniz_model_derivatives_match_dual_number_oracle() {
    check_oracle(
        &lb::MODEL,
        "tests/models/leibniz.vbi",
        3.3,
        &[1.1, 2.9, 5.0],
        3,
    );
}

#[test]
fn leibniz_boundary_term_is_present_and_nonzero() {
    let e = engine("tests/models/leibniz.vbi");
    let outputs = e.outputs();
    let (_, dl) = outputs.iter().find(|(n, _)| n == "dW/dL").unwrap();
    let text = vbi_core::symbolic::print::text(&e.ir().graph, *dl);
    assert!(
        text.contains("if t <= "),
        "no piecewise boundary term in {text}"
    );
    // The integrand does not vanish at the upper limit tau = L/v, so after the load has left
    // (t > L/v) the boundary term integrand(L/v) * d(L/v)/dL is a real contribution, which the
    // finite-difference and oracle tests above check.
    let p = lb::PLAN.means();
    let (l, v) = (p[2], p[3]);
    for j in 1..=3 {
        let f = lb::integrand(&p, 3.3, 5.0, l / v, f64::from(j));
        assert!(f.abs() > 1e-3, "integrand at the limit, mode {j}: {f}");
    }
}
