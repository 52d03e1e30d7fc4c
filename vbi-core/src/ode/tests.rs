//! Tests of the time integration on the quarter-car test double ([`super::double`]).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::double::{QuarterCar, NAMES, NP, PAPER};
use super::*;
use crate::eval::Order;
use crate::lower::plan::ModeContext;
use crate::lower::system::{mode_shapes, Coupled};
use crate::road::{Profile, Psd, SynthesisOptions};
use crate::symbolic::build::hess_index;

fn grid(t_end: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| t_end * k as f64 / (n - 1) as f64).collect()
}

/// A few harmonics from long to short waves (rad/m), amplitudes of a rough road.
fn test_road() -> Profile {
    Profile::new(
        vec![0.3, 1.7, 6.0, 15.0],
        vec![3e-3, 1e-3, 2e-4, 5e-5],
        vec![0.4, 2.0, 5.1, 1.3],
    )
    .expect("valid harmonics")
}

/// The paper's rough road (its spectrum, 240 harmonics), one realisation.
fn paper_road(seed: u64) -> Profile {
    Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, seed))
        .expect("valid spectrum")
}

/// `evaluate_into` with a fresh workspace: `times.len() * n_out` entries.
fn run(req: &Request<'_>) -> Vec<f64> {
    run_scheme(req, Scheme::Extrapolated)
}

/// [`run`] by one scheme.
fn run_scheme(req: &Request<'_>, scheme: Scheme) -> Vec<f64> {
    let sys = QuarterCar::new();
    let n_out = req.order.n_outputs(req.params.len());
    let mut data = vec![0.0; req.times.len() * n_out];
    evaluate_scheme_into(&sys, req, scheme, &mut OdeWorkspace::default(), &mut data)
        .expect("integrates");
    data
}

/// Column `c` of every time row.
fn column(data: &[f64], n_out: usize, c: usize) -> Vec<f64> {
    data.chunks(n_out).map(|r| r[c]).collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// A dense first-order system at one time: `J`, `c`, and each response as `(a, b)` with
/// `y = a . X + b`.
type DenseSystem = (DMatrix<f64>, DVector<f64>, Vec<(DVector<f64>, f64)>);

/// The dense oracle: the first-order system assembled as `X' = J X + c` from the value rows
/// (sums substituted), the road from [`Profile::elevation`] and [`Profile::rate`].
struct Dense {
    sys: QuarterCar,
    modes: usize,
}

impl Dense {
    /// `(J, c, response rows as (a, b): y = a . X + b)` at `t`.
    fn system(
        &self,
        p: &[f64],
        x: f64,
        t: f64,
        road: Option<&Profile>,
        rate_on: bool,
    ) -> DenseSystem {
        let plan = self.sys.system();
        let (nv, w, k, ncol) = (4, 2, 3, plan.n_cols());
        let ns = nv + w * self.modes;
        let v = p[11];
        let r = road.map_or(0.0, |r| r.elevation(v * t));
        let rd = if rate_on {
            road.map_or(0.0, |r| r.rate(v * t, v))
        } else {
            0.0
        };
        let ctx = |j: f64| ModeContext {
            p,
            x,
            j,
            road: None,
        };
        // S = sm X + sc
        let mut sm = DMatrix::<f64>::zeros(k, ns);
        let mut sc = DVector::<f64>::zeros(k);
        let mut mem = vec![vec![0.0; plan.n_member_rows() * ncol]; self.modes];
        for (j, rows) in mem.iter_mut().enumerate() {
            self.sys
                .member_rows(Order::Value, &ctx((j + 1) as f64), t, rows);
            for m in 0..k {
                let row = &rows[(1 + m) * ncol..(2 + m) * ncol];
                for q in 0..w {
                    sm[(m, nv + j * w + q)] += row[q];
                }
                for i in 0..nv {
                    sm[(m, i)] += row[w + i];
                }
                sc[m] += row[9] * r + row[10] * rd + row[11];
            }
        }
        // rate of a row over [own | globals | S | r | rdot | 1], own at `own`
        let expand = |row: &[f64], own: Option<usize>| {
            let mut a = DVector::zeros(ns);
            if let Some(o) = own {
                for q in 0..w {
                    a[o + q] += row[q];
                }
            }
            for i in 0..nv {
                a[i] += row[w + i];
            }
            let mut b = row[9] * r + row[10] * rd + row[11];
            for m in 0..k {
                a += sm.row(m).transpose() * row[w + nv + m];
                b += row[w + nv + m] * sc[m];
            }
            (a, b)
        };
        let mut jac = DMatrix::zeros(ns, ns);
        let mut c = DVector::zeros(ns);
        let mut glob = vec![0.0; plan.n_global_rows() * ncol];
        self.sys.global_rows(Order::Value, &ctx(1.0), t, &mut glob);
        for (state, eq) in [(1, 0), (3, 1)] {
            let (a, b) = expand(&glob[eq * ncol..(eq + 1) * ncol], None);
            jac.set_row(state, &a.transpose());
            c[state] = b;
        }
        jac[(0, 1)] = 1.0;
        jac[(2, 3)] = 1.0;
        for (j, rows) in mem.iter().enumerate() {
            let o = nv + j * w;
            jac[(o, o + 1)] = 1.0;
            let (a, b) = expand(&rows[..ncol], Some(o));
            jac.set_row(o + 1, &a.transpose());
            c[o + 1] = b;
        }
        let resp = (0..2)
            .map(|i| expand(&glob[(2 + i) * ncol..(3 + i) * ncol], None))
            .collect();
        (jac, c, resp)
    }

    /// Both responses at `times` (increasing, the first 0), one trapezoid step between
    /// consecutive times, from the equilibrium solved on the dense system.
    fn run(&self, p: &[f64], x: f64, times: &[f64], road: Option<&Profile>) -> [Vec<f64>; 2] {
        let (j0, c0, _) = self.system(p, x, 0.0, road, false);
        // heads ys, yu solve the rows of ys'', yu'' with everything else zero
        let kk = DMatrix::from_fn(2, 2, |a, b| j0[(2 * a + 1, 2 * b)]);
        let rhs = DVector::from_fn(2, |a, _| -c0[2 * a + 1]);
        let heads = kk.lu().solve(&rhs).expect("regular");
        let ns = j0.nrows();
        let mut xs = DVector::zeros(ns);
        xs[0] = heads[0];
        xs[2] = heads[1];
        let mut out = [Vec::new(), Vec::new()];
        let mut prev = self.system(p, x, 0.0, road, true);
        for (i, &t) in times.iter().enumerate() {
            if i > 0 {
                let h = t - times[i - 1];
                let next = self.system(p, x, t, road, true);
                let eye = DMatrix::<f64>::identity(ns, ns);
                let lhs = &eye - &next.0 * (0.5 * h);
                let rhs = &xs + (&prev.0 * &xs + &prev.1 + &next.1) * (0.5 * h);
                xs = lhs.lu().solve(&rhs).expect("regular");
                prev = next;
            }
            for (o, (a, b)) in out.iter_mut().zip(&prev.2) {
                o.push(a.dot(&xs) + b);
            }
        }
        out
    }
}

#[test]
fn structured_steps_equal_the_dense_assembled_solve() {
    let times = grid(8.5, 171);
    let road = test_road();
    let dense = Dense {
        sys: QuarterCar::new(),
        modes: 6,
    };
    let want = dense.run(&PAPER, 17.0, &times, Some(&road));
    for (resp, want) in want.iter().enumerate() {
        let req = Request::new(&PAPER, 17.0, &times, 6)
            .with_road(Some(&road))
            .with_response(resp)
            .with_step(0.05);
        let got = run_scheme(&req, Scheme::Trapezoid);
        let err = max_diff(&got, want) / max_abs(want);
        assert!(err < 1e-12, "response {resp}: relative difference {err:e}");
    }
}

#[test]
fn times_in_any_order_and_repeated_give_the_same_rows() {
    let times = [3.0, 0.5, 0.0, 3.0, 1.25];
    let sorted = [0.0, 0.5, 1.25, 3.0];
    let req = Request::new(&PAPER, 20.0, &times, 3)
        .with_step(0.01)
        .with_order(Order::Gradient);
    let got = run(&req);
    let want = run(&Request {
        times: &sorted,
        ..req
    });
    let n = 1 + NP;
    for (i, t) in times.iter().enumerate() {
        let k = sorted.iter().position(|s| s == t).expect("a sorted time");
        assert_eq!(
            &got[i * n..(i + 1) * n],
            &want[k * n..(k + 1) * n],
            "t = {t}"
        );
    }
    assert_eq!(got[2 * n], 0.0, "bridge at rest at t = 0");
}

#[test]
fn the_value_only_path_equals_the_value_column_of_a_gradient_run() {
    // the fused value step and the fine run's reuse of the coarse run's rows against the
    // general path (factor once, solve level by level, every point's rows evaluated); the
    // uneven times make some fine step points fall between the coarse ones
    let times = [0.0, 0.37, 0.5, 1.123, 2.0, 2.9, 3.0, 4.41];
    let road = test_road();
    for scheme in [Scheme::Trapezoid, Scheme::Extrapolated] {
        let req = Request::new(&PAPER, 13.0, &times, 7)
            .with_road(Some(&road))
            .with_step(0.03);
        let value = run_scheme(&req, scheme);
        let full = run_scheme(&req.with_order(Order::Gradient), scheme);
        let want = column(&full, 1 + NP, 0);
        let err = max_diff(&value, &want) / max_abs(&want);
        assert!(err < 1e-12, "{scheme:?}: relative difference {err:e}");
        assert!(max_abs(&want) > 1e-6, "a response that is not zero");
    }
}

#[test]
fn the_one_pass_extrapolation_is_the_two_runs_combined_bit_for_bit() {
    // the value-only extrapolation steps both runs in one pass, sharing each point's rows;
    // uneven times give intervals where the fine run's steps are not the coarse run's halved
    // (0.37 at h = 0.03: 13 and 25 steps), where the runs share no point inside
    let times = [0.0, 0.37, 0.5, 1.123, 2.0, 2.9, 3.0, 4.41];
    let road = test_road();
    for road in [None, Some(&road)] {
        let req = Request::new(&PAPER, 13.0, &times, 7)
            .with_road(road)
            .with_step(0.03);
        let coarse = run_scheme(&req, Scheme::Trapezoid);
        let fine = run_scheme(&req.with_step(0.015), Scheme::Trapezoid);
        let want: Vec<f64> = fine
            .iter()
            .zip(&coarse)
            .map(|(f, c)| (4.0 * f - c) / 3.0)
            .collect();
        assert_eq!(run(&req), want);
        assert!(max_abs(&want) > 1e-6, "a response that is not zero");
    }
}

/// The value-only runs of `sys` (both schemes, every response, smooth and rough) through the
/// specialised value step and through the generic one.
fn specialised_and_generic(sys: &dyn Coupled, p: &[f64], x: f64) -> Vec<(Vec<f64>, Vec<f64>)> {
    // past the exit (L/v = 8 s for both models' means) and uneven, so that steps of both
    // runs fall between the requested times and the coupling switches off
    let times = [
        0.0, 0.37, 0.5, 1.123, 2.0, 2.9, 3.0, 4.41, 7.99, 8.0, 8.3, 9.17,
    ];
    let road = test_road();
    let mut out = Vec::new();
    for road in [None, Some(&road)] {
        for resp in 0..sys.system().responses.len() {
            for scheme in [Scheme::Trapezoid, Scheme::Extrapolated] {
                let req = Request::new(p, x, &times, 7)
                    .with_road(road)
                    .with_response(resp)
                    .with_step(0.03);
                let mut got = [vec![0.0; times.len()], vec![0.0; times.len()]];
                for (generic, data) in [false, true].into_iter().zip(&mut got) {
                    let mut ws = OdeWorkspace::default();
                    ws.work.generic = generic;
                    evaluate_scheme_into(sys, &req, scheme, &mut ws, data).expect("integrates");
                    assert!(ws.work.block2, "the members are [q, q'] with one equation");
                    // the models' known zeros make their shapes the built-in ones
                    let known = !sys.system().member_nonzero.is_empty();
                    assert_eq!(
                        ws.work.took_fixed_shape(),
                        known && !generic,
                        "the fixed-shape step"
                    );
                    // the specialised step took the blocks and (fixed shapes) the vehicle's
                    // part from their slots at some steps (the paths compared here)
                    let [blocks, vehicle] = ws.work.slot_hits();
                    assert_eq!(blocks > 0, !generic, "members' blocks from their slots");
                    assert_eq!(vehicle > 0, known && !generic, "the vehicle's part");
                }
                let [fast, slow] = got;
                out.push((fast, slow));
            }
        }
    }
    out
}

#[test]
fn the_specialised_value_step_equals_the_generic_one_bit_for_bit() {
    let engine = crate::Engine::from_source(
        include_str!("../../../model/quarter_car.vbi"),
        "quarter_car.vbi",
    )
    .expect("the quarter car lowers");
    let generated = crate::Kernels::coupled(&engine).expect("coupled");
    let means = crate::Kernels::plan(&engine).means();
    let sprung = crate::Engine::from_source(
        include_str!("../../../model/sprung_mass.vbi"),
        "sprung_mass.vbi",
    )
    .expect("the sprung mass lowers");
    let sprung_means = crate::Kernels::plan(&sprung).means();
    let double = QuarterCar::new();
    for (name, sys, p) in [
        ("test double", &double as &dyn Coupled, &PAPER[..]),
        ("model/quarter_car.vbi", generated, &means[..]),
        (
            "model/sprung_mass.vbi",
            crate::Kernels::coupled(&sprung).expect("coupled"),
            &sprung_means[..],
        ),
    ] {
        let runs = specialised_and_generic(sys, p, 13.0);
        assert!(runs.len() >= 8, "{name}");
        for (fast, slow) in runs {
            assert_eq!(fast, slow, "{name}");
            assert!(max_abs(&slow) > 0.0, "{name}: a response that is not zero");
        }
    }
}

/// `d/dp_i` of `f` (a run's entries) by central differences with Richardson's extrapolation:
/// `(4 D(d/2) - D(d)) / 3`, `D` the central difference of step `d = rel_step |p_i|`, error
/// `O(d^4)` (so a step large enough for the rounding of the runs to stay negligible).
fn richardson(p: &[f64], i: usize, rel_step: f64, f: impl Fn(&[f64]) -> Vec<f64>) -> Vec<f64> {
    let central = |d: f64| {
        let mut up = p.to_vec();
        up[i] += d;
        let mut down = p.to_vec();
        down[i] -= d;
        let (a, b) = (f(&up), f(&down));
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y) / (2.0 * d))
            .collect::<Vec<_>>()
    };
    let d = rel_step * p[i].abs();
    let (big, small) = (central(d), central(0.5 * d));
    small
        .iter()
        .zip(&big)
        .map(|(s, b)| (4.0 * s - b) / 3.0)
        .collect()
}

/// The relative difference step of parameter `i`: `3e-4`; `4e-3` for the dampers `c_s`, `C_t`,
/// whose weak influence (`p dW/dp / W ~ 1e-5`) would leave smaller differences to rounding;
/// `5e-5` for the speed `v`, which moves the phase `w v t` of the road's shortest wave fastest
/// (the extrapolated differences' error falls as `d^4` where truncation dominates).
fn rel_step(i: usize) -> f64 {
    match NAMES[i] {
        "c_s" | "C_t" => 4e-3,
        "v" => 5e-5,
        _ => 3e-4,
    }
}

/// Differences of the value runs in every parameter against the gradient's column:
/// `(parameter, max_t |fd - grad| / max_t |grad|, max_t |grad|)`.
fn gradient_errors(req: &Request<'_>) -> Vec<(usize, f64, f64)> {
    let grad = run(&req.with_order(Order::Gradient));
    let n = 1 + NP;
    (0..NP)
        .map(|i| {
            let fd = richardson(req.params, i, rel_step(i), |p| {
                run(&req.with_params(p).with_order(Order::Value))
            });
            let g = column(&grad, n, 1 + i);
            (i, max_diff(&fd, &g) / max_abs(&g), max_abs(&g))
        })
        .collect()
}

#[test]
fn sensitivities_equal_central_differences_of_the_integrator_for_every_parameter() {
    // up to 7.5 s: L and v move the exit time L/v = 8 s, a kink no difference should straddle
    let times = grid(7.5, 76);
    let road = test_road();
    for resp in 0..2 {
        let req = Request::new(&PAPER, 17.0, &times, 3)
            .with_road(Some(&road))
            .with_response(resp)
            .with_step(0.01);
        for (i, err, scale) in gradient_errors(&req) {
            println!("response {resp} d/d{}: {err:e} (scale {scale:e})", NAMES[i]);
            assert!(scale > 0.0, "response {resp}: d/d{} vanishes", NAMES[i]);
            assert!(
                err < 1e-6,
                "response {resp}: d/d{}: relative difference {err:e}",
                NAMES[i]
            );
        }
    }
}

#[test]
fn hessian_equals_central_differences_of_the_gradient() {
    let times = grid(3.0, 31);
    let road = test_road();
    let req = Request::new(&PAPER, 17.0, &times, 2)
        .with_road(Some(&road))
        .with_response(1)
        .with_step(0.02);
    let n_out = Order::Hessian.n_outputs(NP);
    // the plain rule's discrete map (the extrapolation is a fixed combination of two of them)
    let run = |r: &Request<'_>| run_scheme(r, Scheme::Trapezoid);
    let hess = run(&req.with_order(Order::Hessian));
    let grad0 = run(&req.with_order(Order::Gradient));
    // the Hessian run's value and gradient are the gradient run's
    for (t, row) in hess.chunks(n_out).enumerate() {
        let g = &grad0[t * (1 + NP)..(t + 1) * (1 + NP)];
        let scale = max_abs(g);
        assert!(max_diff(&row[..1 + NP], g) < 1e-12 * scale, "row {t}");
    }
    let mut worst: f64 = 0.0;
    for (i, name_i) in NAMES.iter().enumerate() {
        let dg = richardson(req.params, i, rel_step(i), |p| {
            run(&req.with_params(p).with_order(Order::Gradient))
        });
        for (k, name_k) in NAMES.iter().enumerate() {
            let fd = column(&dg, 1 + NP, 1 + k);
            let h = column(&hess, n_out, 1 + NP + hess_index(i, k));
            let scale = max_abs(&h).max(max_abs(&fd));
            if scale == 0.0 {
                continue;
            }
            let err = max_diff(&fd, &h) / scale;
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "d2/d{name_i} d{name_k}: relative difference {err:e} (scale {scale:e})"
            );
        }
    }
    println!(
        "worst relative difference of the Hessian from differences of the gradient: {worst:e}"
    );
}

#[test]
fn harmonic_responses_superpose_to_the_direct_evaluation_on_a_profile() {
    let times = grid(9.0, 91);
    let road = test_road();
    let sys = QuarterCar::new();
    for resp in 0..2 {
        let req = Request::new(&PAPER, 17.0, &times, 4)
            .with_response(resp)
            .with_step(0.01);
        let smooth = run(&req);
        let direct = run(&req.with_road(Some(&road)));
        let z = harmonic_responses(&sys, &req, road.w()).expect("integrates");
        assert_eq!(z.len(), road.len());
        let sup: Vec<f64> = (0..times.len())
            .map(|t| {
                smooth[t]
                    + road
                        .harmonics()
                        .zip(&z)
                        .map(|((_, a, phi), zk)| (Complex64::from_polar(a, -phi) * zk[t]).re)
                        .sum::<f64>()
            })
            .collect();
        let rough: Vec<f64> = direct.iter().zip(&smooth).map(|(d, s)| d - s).collect();
        let err = max_diff(&sup, &direct) / max_abs(&rough);
        assert!(max_abs(&rough) > 0.0);
        assert!(err < 1e-10, "response {resp}: relative difference {err:e}");
    }
}

#[test]
fn harmonic_responses_do_not_depend_on_the_chunking() {
    let times = grid(2.0, 21);
    let sys = QuarterCar::new();
    let req = Request::new(&PAPER, 20.0, &times, 2).with_step(0.01);
    let w: Vec<f64> = (1..=30).map(|k| 0.2 * k as f64).collect();
    let all = harmonic_responses(&sys, &req, &w).expect("integrates");
    let one = harmonic_responses(&sys, &req, &w[25..26]).expect("integrates");
    assert_eq!(all[25], one[0]);
}

#[test]
fn a_constant_road_lifts_the_vehicle_without_a_transient() {
    // w = 0: r(u) = a cos(phi) everywhere, rdot = 0
    let lift = Profile::new(vec![0.0], vec![0.02], vec![0.3]).expect("valid");
    let times = grid(8.0, 161);
    for resp in 0..2 {
        let req = Request::new(&PAPER, 20.0, &times, 4)
            .with_response(resp)
            .with_step(0.01)
            .with_order(Order::Gradient);
        let smooth = run(&req);
        let lifted = run(&req.with_road(Some(&lift)));
        let err = max_diff(&smooth, &lifted) / max_abs(&smooth);
        assert!(err < 1e-10, "response {resp}: relative difference {err:e}");
    }
}

#[test]
fn the_vehicle_starts_in_static_equilibrium_on_a_rough_road() {
    // at t = 0 the bridge is at rest (W = 0) and the tyre carries the weight exactly
    // (F_c = (m_s + m_u) g): yu = ys = r(0)
    let road = test_road();
    let times = [0.0];
    let w = run(&Request::new(&PAPER, 20.0, &times, 3).with_road(Some(&road)));
    assert_eq!(w[0], 0.0);
    let req = Request::new(&PAPER, 20.0, &times, 3)
        .with_road(Some(&road))
        .with_response(1);
    // rdot(0) enters F_c through C_t (rdot - yu'), the equilibrium's yu' being 0
    let rdot0 = road.rate(0.0, PAPER[11]);
    let want = (PAPER[5] + PAPER[6]) * 9.81 + PAPER[10] * rdot0;
    let f = run(&req);
    assert!((f[0] - want).abs() < 1e-9 * want, "{} vs {want}", f[0]);
}

#[test]
fn bad_times_steps_and_responses_are_errors() {
    let sys = QuarterCar::new();
    let mut ws = OdeWorkspace::default();
    let mut data = vec![0.0; 2];
    let times = [0.5, -0.1];
    let req = Request::new(&PAPER, 20.0, &times, 2);
    let err = evaluate_into(&sys, &req, &mut ws, &mut data).unwrap_err();
    assert_eq!(err, ResponseError::NegativeTime(-0.1));
    assert!(err.to_string().contains("enters the span"), "{err}");
    let ok = [0.5, 1.0];
    for step in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let req = Request::new(&PAPER, 20.0, &ok, 2).with_step(step);
        let err = evaluate_into(&sys, &req, &mut ws, &mut data).unwrap_err();
        assert!(matches!(err, ResponseError::BadStep(_)), "{err}");
    }
    let req = Request::new(&PAPER, 20.0, &ok, 2).with_response(2);
    assert_eq!(
        evaluate_into(&sys, &req, &mut ws, &mut data).unwrap_err(),
        ResponseError::NoSuchResponse { index: 2, count: 2 }
    );
}

#[test]
fn a_vehicle_without_support_is_a_singular_equilibrium() {
    // no tyre stiffness: nothing holds the vehicle up
    let mut p = PAPER;
    p[9] = 0.0;
    p[7] = 0.0;
    let times = [1.0];
    let err = evaluate_into(
        &QuarterCar::new(),
        &Request::new(&p, 20.0, &times, 2),
        &mut OdeWorkspace::default(),
        &mut [0.0],
    )
    .unwrap_err();
    assert!(
        matches!(&err, ResponseError::Singular { what, t, .. } if what.contains("equilibrium") && *t == 0.0),
        "{err}"
    );
}

#[test]
fn an_overflowing_state_is_a_not_finite_error() {
    // negative damping: the modes grow as exp(0.9 omega_j t), beyond f64 long after the
    // vehicle has left
    let mut p = PAPER;
    p[2] = -0.9;
    let times = [400.0];
    let err = evaluate_into(
        &QuarterCar::new(),
        &Request::new(&p, 20.0, &times, 2).with_step(0.05),
        &mut OdeWorkspace::default(),
        &mut [0.0],
    )
    .unwrap_err();
    assert!(
        matches!(err, ResponseError::NotFiniteResult { .. }),
        "{err}"
    );
}

#[test]
fn progress_reports_steps_done_out_of_the_total_at_most_every_percent() {
    let calls = std::sync::Mutex::new(Vec::new());
    let record = |d: usize, n: usize| calls.lock().expect("not poisoned").push((d, n));
    let times = grid(2.0, 201);
    let req = Request::new(&PAPER, 20.0, &times, 2)
        .with_step(1e-3)
        .with_progress(&record);
    run(&req);
    let calls = calls.into_inner().expect("not poisoned");
    // the extrapolation's two runs, 2000 and 4000 steps, as one count
    assert_eq!(calls.last(), Some(&(6000, 6000)));
    assert!(calls.len() <= 202, "{} reports", calls.len());
    assert!(calls.windows(2).all(|w| w[0].0 < w[1].0));
}

#[test]
fn a_workspace_reused_across_sizes_gives_the_same_results() {
    let sys = QuarterCar::new();
    let mut ws = OdeWorkspace::default();
    let t1 = grid(2.0, 21);
    let t2 = grid(3.0, 7);
    let req1 = Request::new(&PAPER, 20.0, &t1, 3).with_order(Order::Gradient);
    let road = test_road();
    let req2 = Request::new(&PAPER, 10.0, &t2, 5).with_road(Some(&road));
    let mut a = vec![0.0; t1.len() * (1 + NP)];
    let mut b = vec![0.0; t2.len()];
    evaluate_into(&sys, &req1, &mut ws, &mut a).expect("integrates");
    evaluate_into(&sys, &req2, &mut ws, &mut b).expect("integrates");
    let mut again = vec![0.0; t1.len() * (1 + NP)];
    evaluate_into(&sys, &req1, &mut ws, &mut again).expect("integrates");
    assert_eq!(a, again);
    assert_eq!(b, run(&req2));
}

/// The convergence study of the step: the quarter car at the paper's parameters, 10 modes,
/// 801 times over 0..8 s, midspan displacement `W` and contact force `F_c`, on a smooth road
/// and one realisation of the paper's rough road (240 harmonics). Errors (maximum over the
/// times) of the plain trapezoidal rule and of its extrapolation against the extrapolation of
/// `h = 5e-5` and `2.5e-5`; the observed orders; the default steps' relative errors bounded.
#[test]
fn the_trapezoidal_rule_is_second_order_and_its_extrapolation_fourth() {
    use rayon::prelude::*;
    let times = grid(8.0, 801);
    let steps = [1e-2, 5e-3, 2e-3, 1e-3, 5e-4];
    let rough = paper_road(1);
    let sys = QuarterCar::new();
    let rough_default = default_step(
        &sys,
        &Request::new(&PAPER, 20.0, &times, 10).with_road(Some(&rough)),
    );
    assert!(
        (rough_default - 0.3 / (rough.w().iter().fold(0.0f64, |m, w| m.max(*w)) * 5.0)).abs()
            < 1e-12
    );
    let cases = [
        ("smooth", None, 0, "W"),
        ("smooth", None, 1, "F_c"),
        ("rough", Some(&rough), 0, "W"),
        ("rough", Some(&rough), 1, "F_c"),
    ];
    type Errors = (f64, Vec<f64>, Vec<f64>, f64);
    let results: Vec<Errors> = cases
        .par_iter()
        .map(|&(_, road, resp, _)| {
            let req = Request::new(&PAPER, 20.0, &times, 10)
                .with_road(road)
                .with_response(resp);
            let want = run(&req.with_step(5e-5));
            let err = |scheme, h: f64| max_diff(&run_scheme(&req.with_step(h), scheme), &want);
            let plain = steps.iter().map(|&h| err(Scheme::Trapezoid, h)).collect();
            let extrapolated = steps
                .iter()
                .map(|&h| err(Scheme::Extrapolated, h))
                .collect();
            let at_default = max_diff(&run(&req), &want);
            (max_abs(&want), plain, extrapolated, at_default)
        })
        .collect();
    let mut report = format!("rough-road default step {rough_default:.3e} s\n");
    let order = |e: &[f64], k: usize| (e[k - 1] / e[k]).ln() / (steps[k - 1] / steps[k]).ln();
    for ((road, _, _, name), (scale, plain, extr, at_default)) in cases.iter().zip(&results) {
        report += &format!(
            "{road} {name}: max |y| {scale:.4e}; at the default step: relative {:.2e}\n",
            at_default / scale
        );
        for (k, &h) in steps.iter().enumerate() {
            report += &format!(
                "  h {h:.0e}: trapezoid {:.3e} (order {}), extrapolated {:.3e} (order {})\n",
                plain[k] / scale,
                if k > 0 {
                    format!("{:.2}", order(plain, k))
                } else {
                    "-".into()
                },
                extr[k] / scale,
                if k > 0 {
                    format!("{:.2}", order(extr, k))
                } else {
                    "-".into()
                },
            );
        }
    }
    println!("{report}");
    let [(sw, sw_plain, sw_extr, sw_def), (sf, _, _, sf_def), (rw, rw_plain, _, rw_def), ..] =
        &results[..]
    else {
        unreachable!()
    };
    // the smooth road's displacement: second order, and fourth once extrapolated
    for (k, h) in steps.iter().enumerate().skip(1) {
        let o = order(sw_plain, k);
        assert!((1.9..2.15).contains(&o), "trapezoid, h = {h}: order {o}");
    }
    for (k, h) in steps.iter().enumerate().skip(3) {
        let o = order(sw_extr, k);
        assert!(o > 3.5, "extrapolated, h = {h}: order {o}\n{report}");
    }
    // the rough road's displacement: second order once the step resolves the road
    let o = order(rw_plain, 4);
    assert!((1.9..2.15).contains(&o), "rough trapezoid: order {o}");
    // the defaults' relative errors
    assert!(sw_def / sw < 2e-5, "smooth W: {:e}\n{report}", sw_def / sw);
    assert!(
        sf_def / sf < 1e-3,
        "smooth F_c: {:e}\n{report}",
        sf_def / sf
    );
    assert!(rw_def / rw < 3e-4, "rough W: {:e}\n{report}", rw_def / rw);
}

/// Rough timings (run with `--release --ignored --nocapture`): the integration's own cost is
/// the total minus the test double's kernels, timed alone with the same calls.
#[test]
#[ignore = "timings, not a check"]
fn timings() {
    use std::time::Instant;
    let sys = QuarterCar::new();
    let times = grid(8.0, 801);
    let rough = paper_road(1);
    let hs: Vec<f64> = std::env::var("ODE_STEPS").map_or(vec![DEFAULT_STEP], |v| {
        v.split(',').map(|x| x.parse().expect("a step")).collect()
    });
    let orders = if std::env::var("ODE_HESSIAN").is_ok() {
        &Order::ALL[..]
    } else {
        &Order::ALL[..2]
    };
    for h in hs {
        let steps = (8.0 / h).round() as usize;
        for &order in orders {
            let req = Request::new(&PAPER, 20.0, &times, 10)
                .with_step(h)
                .with_order(order);
            let n_out = order.n_outputs(NP);
            let mut data = vec![0.0; times.len() * n_out];
            let mut ws = OdeWorkspace::default();
            evaluate_into(&sys, &req, &mut ws, &mut data).expect("integrates");
            let reps = if order == Order::Hessian { 1 } else { 5 };
            let t0 = Instant::now();
            for _ in 0..reps {
                evaluate_into(&sys, &req, &mut ws, &mut data).expect("integrates");
            }
            let total = t0.elapsed().as_secs_f64() / reps as f64;
            // the kernels alone
            let plan = sys.system();
            let mut g = vec![0.0; n_out * plan.n_global_rows() * plan.n_cols()];
            let mut m = vec![0.0; n_out * plan.n_member_rows() * plan.n_cols()];
            let mut a = vec![0.0; n_out * 2];
            let t0 = Instant::now();
            for s in 0..steps {
                let t = s as f64 * h;
                let ctx = |j: f64| ModeContext {
                    p: &PAPER,
                    x: 20.0,
                    j,
                    road: None,
                };
                sys.global_rows(order, &ctx(1.0), t, &mut g);
                for j in 1..=10 {
                    sys.member_rows(order, &ctx(j as f64), t, &mut m);
                }
                sys.road_args(order, &ctx(1.0), t, &mut a);
            }
            let kernels = t0.elapsed().as_secs_f64();
            println!(
                "h {h:.0e} ({steps} steps) {order:?}: total {:.2} ms, kernels {:.2} ms, integration {:.2} ms",
                total * 1e3,
                kernels * 1e3,
                (total - kernels) * 1e3
            );
        }
        // the value-only evaluation by the specialised step and by the generic one,
        // interleaved so that a loaded machine slows both alike
        let req = Request::new(&PAPER, 20.0, &times, 10).with_step(h);
        let mut data = vec![0.0; times.len()];
        let mut took = [0.0; 2];
        for _ in 0..20 {
            for (generic, took) in [false, true].into_iter().zip(&mut took) {
                let mut ws = OdeWorkspace::default();
                ws.work.generic = generic;
                evaluate_into(&sys, &req, &mut ws, &mut data).expect("integrates");
                let t0 = Instant::now();
                for _ in 0..5 {
                    evaluate_into(&sys, &req, &mut ws, &mut data).expect("integrates");
                }
                *took += t0.elapsed().as_secs_f64() / 100.0;
            }
        }
        println!(
            "h {h:.0e}: value only, specialised step {:.3} ms, generic step {:.3} ms",
            took[0] * 1e3,
            took[1] * 1e3
        );
        let t0 = Instant::now();
        let z = harmonic_responses(&sys, &req, rough.w()).expect("integrates");
        println!(
            "h {h:.0e}: {} harmonics {:.1} ms",
            z.len(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        let mut ws = OdeWorkspace::default();
        let mut data = vec![0.0; times.len()];
        let t0 = Instant::now();
        evaluate_into(&sys, &req.with_road(Some(&rough)), &mut ws, &mut data).expect("ok");
        println!(
            "h {h:.0e}: value on the 240-harmonic profile {:.2} ms",
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
}

/// A callgrind driver (run with `--release --ignored`): `ODE_REPS` value-only evaluations of
/// the test double at the paper's parameters, 10 modes, 801 output times, the default step.
#[test]
#[ignore = "a profiling driver, not a check"]
fn value_only_evaluations() {
    let sys = QuarterCar::new();
    let times = grid(8.0, 801);
    let reps: usize = std::env::var("ODE_REPS").map_or(1, |v| v.parse().expect("a count"));
    let req = Request::new(&PAPER, 20.0, &times, 10);
    let mut ws = OdeWorkspace::default();
    let mut data = vec![0.0; times.len()];
    for _ in 0..reps {
        evaluate_into(&sys, &req, &mut ws, &mut data).expect("integrates");
    }
    assert!(data.iter().all(|v| v.is_finite()));
}

/// The active-sum scan's test of an entry (its bits, sign shifted out, or-ed) marks exactly the
/// entries `!= 0.0`: both zeros not, a NaN, a subnormal, an infinity and any other value yes.
#[test]
fn or_bits_marks_exactly_the_entries_not_equal_to_zero() {
    let values = [
        0.0,
        -0.0,
        f64::NAN,
        -f64::NAN,
        5e-324,
        -5e-324,
        f64::INFINITY,
        -1.0,
        3.5,
    ];
    for &v in &values {
        let mut read = [0u64];
        step::or_bits(&mut read, &[v]);
        assert_eq!(read[0] != 0, v != 0.0, "{v:?}");
    }
    // or-ed over several rows: zero only if every one is a zero
    let mut read = [0u64; 3];
    for row in [[0.0, -0.0, 0.0], [-0.0, 0.0, 2.0], [0.0, -0.0, -0.0]] {
        step::or_bits(&mut read, &row);
    }
    assert_eq!(read.map(|r| r != 0), [false, false, true]);
}

#[test]
fn the_mode_shapes_by_angle_addition_stay_within_j_ulps_of_sin_and_cos_for_64_modes() {
    // the contact point's angles `pi v t / L` over a crossing and past it, and a few others
    let modes = 64;
    let mut angles: Vec<f64> = (0..=400)
        .map(|k| std::f64::consts::PI * k as f64 / 200.0)
        .collect();
    angles.extend([1e-9, 1e-3, 0.123456789, 3.0, 7.5, 40.0]);
    let mut out = vec![0.0; 2 * angles.len() * modes];
    mode_shapes(&angles, modes, &mut out);
    let mut worst: f64 = 0.0;
    for (j, row) in out.chunks_exact(2 * angles.len()).enumerate() {
        let jf = (j + 1) as f64;
        for (i, &a) in angles.iter().enumerate() {
            let (s, c) = (jf * a).sin_cos();
            // the direct values carry the rounding of `j a` (half an ulp of it), the
            // recurrence its own: the bound is `j` units of 2.2e-16 beyond that
            let bound = jf * f64::EPSILON + (jf * a).abs() * f64::EPSILON / 2.0;
            for (got, want) in [(row[2 * i], s), (row[2 * i + 1], c)] {
                let err = (got - want).abs();
                worst = worst.max(err / (jf * f64::EPSILON));
                assert!(err <= bound, "j {}, a {a}: {got} vs {want}", j + 1);
            }
        }
    }
    eprintln!("worst error: {worst:.2} j * 2.2e-16");
    assert!(worst > 0.0, "the recurrence rounds somewhere");
}

/// The value and first-order runs of `sys` at `p` with the mode shapes by angle addition
/// and by `sin_cos(j a)` for every mode (`Work::direct_shapes`), every response.
fn shapes_recurrence_and_direct(sys: &dyn Coupled, p: &[f64]) -> Vec<(Vec<f64>, Vec<f64>, usize)> {
    let times: Vec<f64> = (0..=180).map(|k| 0.05 * k as f64).collect();
    let road = test_road();
    let mut out = Vec::new();
    for road in [None, Some(&road)] {
        for resp in 0..sys.system().responses.len() {
            for order in [Order::Value, Order::Gradient] {
                let req = Request::new(p, 20.0, &times, 10)
                    .with_order(order)
                    .with_road(road)
                    .with_response(resp);
                let n_out = order.n_outputs(p.len());
                let mut got = [
                    vec![0.0; times.len() * n_out],
                    vec![0.0; times.len() * n_out],
                ];
                for (direct, data) in [false, true].into_iter().zip(&mut got) {
                    let mut ws = OdeWorkspace::default();
                    ws.work.direct_shapes = direct;
                    evaluate_scheme_into(sys, &req, Scheme::Extrapolated, &mut ws, data)
                        .expect("integrates");
                }
                let [rec, direct] = got;
                out.push((rec, direct, n_out));
            }
        }
    }
    out
}

#[test]
fn the_mode_shapes_by_angle_addition_move_the_responses_and_sensitivities_by_rounding_only() {
    for file in ["quarter_car", "sprung_mass"] {
        let src = match file {
            "quarter_car" => include_str!("../../../model/quarter_car.vbi"),
            _ => include_str!("../../../model/sprung_mass.vbi"),
        };
        let engine = crate::Engine::from_source(src, file).expect("lowers");
        let sys = crate::Kernels::coupled(&engine).expect("coupled");
        assert_eq!(
            sys.system().n_angles,
            1,
            "{file}: the contact point's angle"
        );
        let plan = crate::Kernels::plan(&engine);
        let p = plan.means();
        // the speed one ulp up: the angles (and everything else) change in their last bits
        // only, which shows how much rounding moves each result
        let iv = plan.params.iter().position(|q| q.name == "v").expect("v");
        let mut pv = p.clone();
        pv[iv] *= 1.0 + f64::EPSILON;
        let at_p = shapes_recurrence_and_direct(sys, &p);
        let at_pv = shapes_recurrence_and_direct(sys, &pv);
        let (mut worst_value, mut worst_ratio, mut worst_sd): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let mut moved = false;
        for (k, ((rec, direct, n_out), (_, ulp, _))) in at_p.iter().zip(&at_pv).enumerate() {
            moved |= rec != direct;
            for c in 0..*n_out {
                let (a, b, u) = (
                    column(rec, *n_out, c),
                    column(direct, *n_out, c),
                    column(ulp, *n_out, c),
                );
                let scale = max_abs(&b);
                let (by_shapes, by_ulp) = (max_diff(&a, &b), max_diff(&u, &b));
                if c == 0 {
                    worst_value = worst_value.max(by_shapes / scale);
                }
                // no more than a last bit of the speed moves it (the sensitivities to the
                // stiff tyre's parameters are small differences of large terms)
                let ratio = by_shapes / (by_ulp + 1e-13 * scale).max(f64::MIN_POSITIVE);
                assert!(
                    ratio <= 10.0,
                    "{file}, run {k}, column {c}: {by_shapes:e} by the shapes, {by_ulp:e} by \
                     one ulp of v, scale {scale:e}"
                );
                worst_ratio = worst_ratio.max(ratio);
            }
            // the displacement's first-order SD over the model's random parameters
            if *n_out > 1 && k % 4 == 1 {
                let sd = |data: &[f64]| -> Vec<f64> {
                    data.chunks(*n_out)
                        .map(|r| {
                            let var: f64 = plan
                                .params
                                .iter()
                                .enumerate()
                                .map(|(i, q)| (r[1 + i] * q.sd).powi(2))
                                .sum();
                            var.sqrt()
                        })
                        .collect()
                };
                let (sa, sb) = (sd(rec), sd(direct));
                worst_sd = worst_sd.max(max_diff(&sa, &sb) / max_abs(&sb));
            }
        }
        eprintln!(
            "{file}: recurrence vs direct shapes: values {worst_value:.1e} of their scale, the \
             displacement's first-order SD {worst_sd:.1e}, every column within {worst_ratio:.2} \
             times the change by one ulp of v"
        );
        assert!(
            moved,
            "{file}: the two ways differ somewhere (in the last bits)"
        );
        assert!(worst_value < 1e-12, "{file}: values {worst_value:e}");
        assert!(worst_sd < 1e-12, "{file}: SD {worst_sd:e}");
    }
}
