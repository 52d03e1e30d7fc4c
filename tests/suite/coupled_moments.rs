//! The coupled vehicles (`model/sprung_mass.vbi`, `model/quarter_car.vbi`) through the moment
//! methods: forward sensitivities against central differences of the whole integration, first
//! and second order against Monte Carlo (smooth road, COV 0.05 and 0.1), the rough road's exact
//! phase variance against Monte Carlo over the phases, and bad input.

use vbi::models::{quarter_car, sprung_mass};
use vbi_core::analysis::{
    first_order, monte_carlo, second_order, Grid, McOptions, RandomRoad, Scenario, Surface,
};
use vbi_core::road::{phase, Psd, SynthesisOptions};
use vbi_core::stats::Design;
use vbi_core::{evaluate, Kernels, Order, Request};
use vbi_test_utils::engine;

const TABLE_TIMES: [f64; 4] = [1.6, 2.8, 3.6, 4.4];

fn models() -> [(&'static str, &'static dyn Kernels); 2] {
    [
        ("sprung_mass", &sprung_mass::MODEL),
        ("quarter_car", &quarter_car::MODEL),
    ]
}

/// Six modes: the midspan displacement's first-order SD changes by less than 1e-4 from 6 to 10
/// modes, and the tests run in the unoptimised test profile.
fn grid(times: Vec<f64>, road: Surface) -> Grid {
    Grid {
        x: 20.0,
        times,
        modes: 6,
        road,
        response: 0,
        step: None,
    }
}

fn mc(samples: usize, seed: u64) -> McOptions {
    McOptions {
        samples,
        seed,
        design: Design::Plain,
    }
}

/// The generated gradient of every response with respect to every parameter against central
/// differences of the whole coupled integration, at the table times, near the exit and after it.
/// (At the exit time itself a change of `L` or `v` moves the exit inside an integration step,
/// a kink of the discrete solution: docs/vehicles.md, "Sensitivities and the exit".)
#[test]
fn forward_sensitivities_match_central_differences_for_every_parameter() {
    let times = [1.6, 2.8, 3.6, 4.4, 6.0, 7.9, 9.5];
    for (name, k) in models() {
        let plan = k.plan();
        let p = plan.means();
        let n = p.len();
        for response in [0, 1] {
            let req = Request::new(&p, 20.0, &times, 10).with_response(response);
            let g = evaluate(k, &req.with_order(Order::Gradient)).expect("gradient");
            // entries scaled by p_i (each then in the response's unit), against the largest
            let scale = (0..n)
                .flat_map(|i| (0..times.len()).map(move |t| (i, t)))
                .fold(0.0f64, |m, (i, t)| m.max((g.row(t)[1 + i] * p[i]).abs()));
            for i in 0..n {
                let h = 1e-5 * p[i].abs().max(1e-3);
                let (mut up, mut dn) = (p.clone(), p.clone());
                up[i] += h;
                dn[i] -= h;
                let vu = evaluate(k, &req.with_params(&up)).expect("up").values();
                let vd = evaluate(k, &req.with_params(&dn)).expect("down").values();
                // `L` and `v` move the exit: compared while the vehicle is on the span
                let moves_exit = ["L", "v"].contains(&&*plan.params[i].name);
                for (t, &time) in times.iter().enumerate() {
                    if moves_exit && time >= 8.0 {
                        continue;
                    }
                    let fd = (vu[t] - vd[t]) / (2.0 * h);
                    let gen = g.row(t)[1 + i];
                    assert!(
                        (gen - fd).abs() * p[i].abs().max(1e-3) <= 1e-7 * scale,
                        "{name}, response {response}, d/d{} at t = {time}: generated {gen:e}, \
                         central differences {fd:e}",
                        plan.params[i].name
                    );
                }
            }
        }
    }
}

/// The Hessian of the midspan displacement against central differences of the gradient, while
/// the vehicle is on the span (after it has left, the second derivatives with respect to `L`
/// and `v` miss the moving exit's boundary term: docs/vehicles.md).
#[test]
fn second_order_sensitivities_match_differences_of_the_gradient() {
    let times = [2.8, 4.4, 7.5];
    let k: &dyn Kernels = &quarter_car::MODEL;
    let plan = k.plan();
    let p = plan.means();
    let n = p.len();
    let req = Request::new(&p, 20.0, &times, 10);
    let hess = evaluate(k, &req.with_order(Order::Hessian)).expect("hessian");
    // entries scaled by p_a p_b (each then in metres), compared against the largest at the time
    let scaled = |t: usize, a: usize, b: usize| {
        let (hi, lo) = (a.max(b), a.min(b));
        hess.row(t)[1 + n + hi * (hi + 1) / 2 + lo] * p[a] * p[b]
    };
    let largest: Vec<f64> = (0..times.len())
        .map(|t| {
            (0..n)
                .flat_map(|a| (0..n).map(move |b| (a, b)))
                .fold(0.0f64, |m, (a, b)| m.max(scaled(t, a, b).abs()))
        })
        .collect();
    for b in 0..n {
        let h = 1e-5 * p[b].abs().max(1e-3);
        let (mut up, mut dn) = (p.clone(), p.clone());
        up[b] += h;
        dn[b] -= h;
        let gu = evaluate(k, &req.with_params(&up).with_order(Order::Gradient)).expect("up");
        let gd = evaluate(k, &req.with_params(&dn).with_order(Order::Gradient)).expect("down");
        for a in 0..n {
            let (hi, lo) = (a.max(b), a.min(b));
            let idx = 1 + n + hi * (hi + 1) / 2 + lo;
            for t in 0..times.len() {
                let fd = (gu.row(t)[1 + a] - gd.row(t)[1 + a]) / (2.0 * h);
                let gen = hess.row(t)[idx];
                assert!(
                    (gen - fd).abs() * (p[a] * p[b]).abs() <= 1e-5 * largest[t],
                    "d2W/d{}d{} at t = {}: generated {gen:e}, differences {fd:e}",
                    plan.params[a].name,
                    plan.params[b].name,
                    times[t]
                );
            }
        }
    }
}

/// The interpreted model file and the generated kernels give the same coupled response.
#[test]
fn interpreted_and_generated_coupled_models_agree() {
    for (path, k) in [
        ("model/sprung_mass.vbi", models()[0].1),
        ("model/quarter_car.vbi", models()[1].1),
    ] {
        let e = engine(path);
        let p = k.plan().means();
        let req = Request::new(&p, 20.0, &TABLE_TIMES, 6).with_order(Order::Gradient);
        let a = evaluate(k, &req).expect("generated");
        let b = evaluate(&e, &req).expect("interpreted");
        let scale = b.data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.data.iter().zip(&b.data) {
            assert!((x - y).abs() <= 1e-11 * scale, "{path}: {x:e} vs {y:e}");
        }
    }
}

/// First and second order against Monte Carlo on the smooth road: at COV 0.05 first order is
/// within a few percent of Monte Carlo's SD (the masses and stiffnesses enter nearly linearly);
/// the second-order mean correction is inside Monte Carlo's confidence interval.
#[test]
fn first_order_moments_of_the_coupled_vehicles_match_monte_carlo() {
    for (name, k) in models() {
        for (cov, tol) in [(0.05, 0.05), (0.1, 0.10)] {
            let mut sc = Scenario::from_plan(k.plan());
            sc.set_cov_all(cov).expect("cov");
            let g = grid(TABLE_TIMES.to_vec(), Surface::Smooth);
            let f = first_order(k, &sc, &g).expect("first order");
            let s = second_order(k, &sc, &g).expect("second order");
            let m = monte_carlo(k, &sc, &g, mc(1000, 7), None).expect("monte carlo");
            for (i, &time) in TABLE_TIMES.iter().enumerate() {
                let (sd_mc, ci) = (m.estimate.sd[i], m.sd_ci95[i]);
                let err = (f.sd[i] - sd_mc).abs() / sd_mc;
                assert!(
                    err <= tol + (ci.1 - ci.0) / sd_mc,
                    "{name}, COV {cov}, t = {time}: first-order SD {:e} vs Monte Carlo \
                     {sd_mc:e} (CI {ci:?})",
                    f.sd[i]
                );
                let mean_err = (s.mean[i] - m.estimate.mean[i]).abs();
                assert!(
                    mean_err <= 3.0 * m.mean_ci95[i],
                    "{name}, COV {cov}, t = {time}: second-order mean {:e} vs Monte Carlo {:e} +- \
                     {:e}",
                    s.mean[i],
                    m.estimate.mean[i],
                    m.mean_ci95[i]
                );
            }
        }
    }
}

fn paper_road(harmonics: usize) -> RandomRoad {
    let mut synthesis = SynthesisOptions::for_span(40.0, 0);
    synthesis.n_harmonics = harmonics;
    RandomRoad {
        psd: Psd::paper(),
        synthesis,
    }
}

/// At the mean parameters the coupled response is linear in the road: the variance over random
/// phases from the unit-harmonic responses is exact, so Monte Carlo over the phases alone agrees
/// with it within its confidence interval, for the displacement and the contact force.
#[test]
fn exact_phase_variance_of_the_quarter_car_matches_monte_carlo_over_phases() {
    let k: &dyn Kernels = &quarter_car::MODEL;
    let road = paper_road(24);
    let harmonics = road.harmonics().expect("harmonics");
    let mut sc = Scenario::from_plan(k.plan());
    sc.set_random::<&str>(&[]).expect("none random");
    for response in [0, 1] {
        let g = Grid {
            response,
            ..grid(
                TABLE_TIMES.to_vec(),
                Surface::RandomPhases {
                    road: road.clone(),
                    sensitivity: false,
                },
            )
        };
        let p = sc.means();
        let req = g.request(&p);
        let var = phase::phase_variance(k, &req, &harmonics).expect("phase variance");
        let m = monte_carlo(k, &sc, &g, mc(1000, 11), None).expect("monte carlo over phases");
        for i in 0..TABLE_TIMES.len() {
            let sd = var[i].sqrt();
            let (lo, hi) = m.sd_ci95[i];
            let slack = 0.02 * sd;
            assert!(
                lo - slack <= sd && sd <= hi + slack,
                "response {response}, t = {}: exact SD over phases {sd:e}, Monte Carlo CI \
                 [{lo:e}, {hi:e}]",
                TABLE_TIMES[i]
            );
        }
        let f = first_order(k, &sc, &g).expect("first order over phases");
        for (sd, v) in f.sd.iter().zip(&var) {
            assert!((sd - v.sqrt()).abs() <= 1e-12 * v.sqrt());
        }
    }
}

/// Bad input to a coupled vehicle is an error naming the place and the value, never a NaN.
#[test]
fn bad_input_to_a_coupled_vehicle_is_a_clear_error() {
    let k: &dyn Kernels = &quarter_car::MODEL;
    let plan = k.plan();
    let mut p = plan.means();
    let i = plan.param_index("m_u").expect("m_u");
    p[i] = -160.0;
    let e = evaluate(k, &Request::new(&p, 20.0, &TABLE_TIMES, 10))
        .expect_err("negative mass")
        .to_string();
    assert!(e.contains("m_u > 0") && e.contains("m_u = -160"), "{e}");

    let p = plan.means();
    let e = evaluate(k, &Request::new(&p, 20.0, &[-0.5, 1.0], 10))
        .expect_err("negative time")
        .to_string();
    assert!(e.contains("-0.5"), "{e}");

    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let e = evaluate(k, &Request::new(&p, 20.0, &TABLE_TIMES, 10).with_step(h))
            .expect_err("bad step")
            .to_string();
        assert!(e.contains("step"), "step {h}: {e}");
    }

    let e = evaluate(
        k,
        &Request::new(&p, 20.0, &TABLE_TIMES, 10).with_response(2),
    )
    .expect_err("no third response")
    .to_string();
    assert!(e.contains("response"), "{e}");
}

/// A request restricted to some parameters (`with_wrt`, as first and second order ask) gives
/// the full request's wanted outputs bit for bit and 0 for the others: the integration's
/// restricted columns are the same arithmetic as the full run's. Both vehicles, compiled and
/// the run-time Engine, gradient and Hessian, smooth road and a profile, the parameters in
/// order and out of order with a repeat.
#[test]
fn restricted_coupled_derivatives_equal_the_full_ones_bit_for_bit() {
    let times: Vec<f64> = (0..=24).map(|k| f64::from(k) * 0.1).collect();
    let road =
        vbi_core::road::Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, 11))
            .expect("road");
    for (name, compiled) in models() {
        let e = engine(&format!("model/{name}.vbi"));
        let n = compiled.plan().n_params();
        let p = compiled.plan().means();
        let wrts: [Vec<usize>; 2] = [
            [1, 3, 4, 5, 6].into_iter().filter(|&i| i < n).collect(),
            vec![n - 1, 2, 0, 2],
        ];
        for (kind, k) in [("compiled", compiled), ("engine", &e as &dyn Kernels)] {
            for order in [Order::Gradient, Order::Hessian] {
                for rough in [false, true] {
                    let base = Request::new(&p, 20.0, &times, 4)
                        .with_order(order)
                        .with_road(rough.then_some(&road));
                    let full = evaluate(k, &base).expect("evaluates");
                    for wrt in &wrts {
                        let got = evaluate(k, &base.with_wrt(wrt)).expect("evaluates");
                        let want = |m: usize| {
                            let by = |i: usize| wrt.contains(&i);
                            if m == 0 {
                                return true;
                            }
                            if m <= n {
                                return by(m - 1);
                            }
                            (0..n).any(|a| {
                                (0..=a).any(|b| by(a) && by(b) && m == 1 + n + a * (a + 1) / 2 + b)
                            })
                        };
                        let case = format!("{name} {kind} {order:?} rough {rough} {wrt:?}");
                        assert_eq!(got.n_out, full.n_out, "{case}");
                        let mut nonzero = 0;
                        for t in 0..times.len() {
                            for m in 0..full.n_out {
                                let (x, y) = (got.row(t)[m], full.row(t)[m]);
                                if want(m) {
                                    assert_eq!(x.to_bits(), y.to_bits(), "{case}: {m} at {t}");
                                    nonzero += usize::from(m > 0 && x != 0.0);
                                } else {
                                    assert_eq!(x, 0.0, "{case}: {m} at {t} not wanted");
                                }
                            }
                        }
                        assert!(nonzero > times.len(), "{case}: derivatives computed");
                    }
                }
            }
        }
    }
}
