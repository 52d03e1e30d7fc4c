//! The rough-road kernels (paper eq 20, sign of eq 18): the road profile's harmonics enter the
//! closed-form integrals as data. Checked against the smooth model (no profile), a brute-force
//! quadrature of the underived response for a single harmonic and for a few, finite
//! differences, and dual numbers through the interpreter.

use num_dual::Dual64;
use vbi::models::rough_road as rr;
use vbi::models::smooth_road as sr;
use vbi_core::oracle::{Env, Interp};
use vbi_core::road::Profile;
use vbi_core::Engine;
use vbi_core::{evaluate, Order, Request};
use vbi_test_utils::{engine, norm_rel};

const TIMES: [f64; 5] = [0.45, 1.6, 3.6, 6.1, 9.2];
const MODES: u32 = 6;

/// A few harmonics with amplitudes of a few millimetres, wavelengths 1 m to 40 m.
fn profile(n: usize) -> Profile {
    let w: Vec<f64> = (0..n).map(|k| 0.16 + 1.3 * k as f64).collect();
    let amp: Vec<f64> = (0..n).map(|k| 3e-3 / (1.0 + k as f64)).collect();
    let phase: Vec<f64> = (0..n).map(|k| 0.7 + 2.1 * k as f64).collect();
    Profile::new(w, amp, phase).unwrap()
}

/// The underived response by quadrature (the engine's interpreter), in f64 or dual numbers.
fn quadrature<D: num_dual::DualNum<Primitive = f64> + Copy>(
    e: &Engine,
    p: &[D],
    t: f64,
    road: &Profile,
) -> D {
    let env = Env {
        params: p,
        x: D::from(20.0),
        t: D::from(t),
        j: D::from(0.0),
        modes: MODES,
        ints: &[],
    };
    Interp::new(&e.ir().graph, env)
        .with_road(Some(road))
        .eval(e.derived().value)
}

#[test]
fn without_a_profile_the_rough_model_is_the_smooth_one() {
    let p = rr::PLAN.means();
    let q = sr::PLAN.means();
    let a = evaluate(
        &rr::MODEL,
        &Request::new(&p, 20.0, &TIMES, MODES).with_order(Order::Gradient),
    )
    .unwrap();
    let b = evaluate(
        &sr::MODEL,
        &Request::new(&q, 20.0, &TIMES, MODES).with_order(Order::Gradient),
    )
    .unwrap();
    assert!(norm_rel(&a.values(), &b.values()) < 1e-14);
    // d/dk_t and d/dC_t vanish on a smooth road
    let kt = rr::PLAN.param_index("k_t").unwrap();
    for k in 0..TIMES.len() {
        assert_eq!(a.row(k)[1 + kt], 0.0);
    }
}

#[test]
fn single_harmonic_matches_brute_force_quadrature() {
    let e = engine("model/rough_road.vbi");
    let p = rr::PLAN.means();
    for road in [profile(1), profile(4)] {
        let h = evaluate(
            &rr::MODEL,
            &Request::new(&p, 20.0, &TIMES, MODES).with_road(Some(&road)),
        )
        .unwrap();
        let smooth = evaluate(&rr::MODEL, &Request::new(&p, 20.0, &TIMES, MODES)).unwrap();
        let brute: Vec<f64> = TIMES
            .iter()
            .map(|&t| quadrature(&e, &p, t, &road))
            .collect();
        // compare the roughness part (the response minus the smooth response), which is small
        let rough: Vec<f64> = h
            .values()
            .iter()
            .zip(smooth.values())
            .map(|(a, b)| a - b)
            .collect();
        let brute_rough: Vec<f64> = brute
            .iter()
            .zip(smooth.values())
            .map(|(a, b)| a - b)
            .collect();
        let err = norm_rel(&rough, &brute_rough);
        assert!(
            err < 1e-8,
            "{} harmonics: roughness response error {err:e}",
            road.len()
        );
        assert!(
            brute_rough.iter().any(|v| v.abs() > 1e-6),
            "roughness has an effect"
        );
    }
}

#[test]
fn generated_kernels_agree_with_the_interpreter_on_a_road() {
    let e = engine("model/rough_road.vbi");
    let road = profile(3);
    let p = rr::PLAN.means();
    let a = evaluate(
        &rr::MODEL,
        &Request::new(&p, 17.0, &TIMES, MODES)
            .with_order(Order::Hessian)
            .with_road(Some(&road)),
    )
    .unwrap();
    let b = evaluate(
        &e,
        &Request::new(&p, 17.0, &TIMES, MODES)
            .with_order(Order::Hessian)
            .with_road(Some(&road)),
    )
    .unwrap();
    for (x, y) in a.data.iter().zip(&b.data) {
        assert!((x - y).abs() <= 1e-12 * y.abs() + 1e-300, "{x} vs {y}");
    }
}

#[test]
fn derivatives_on_a_road_match_finite_differences_and_dual_numbers() {
    let e = engine("model/rough_road.vbi");
    let road = profile(3);
    let p = rr::PLAN.means();
    let n = p.len();
    let h = evaluate(
        &rr::MODEL,
        &Request::new(&p, 20.0, &TIMES, MODES)
            .with_order(Order::Gradient)
            .with_road(Some(&road)),
    )
    .unwrap();
    for i in 0..n {
        let name = &rr::PLAN.params[i].name;
        let an: Vec<f64> = (0..TIMES.len()).map(|k| h.row(k)[1 + i]).collect();
        // central differences, relative step 1e-5: the truncation error (largest for v, which
        // moves the phase w v tau of every harmonic) and the rounding of the value (dominated
        // by k_t r, large against the small C_t term) both stay near 2e-7 relative
        let step = 1e-5 * p[i].abs();
        let (mut up, mut down) = (p.clone(), p.clone());
        up[i] += step;
        down[i] -= step;
        let fu = evaluate(
            &rr::MODEL,
            &Request::new(&up, 20.0, &TIMES, MODES).with_road(Some(&road)),
        )
        .unwrap();
        let fd = evaluate(
            &rr::MODEL,
            &Request::new(&down, 20.0, &TIMES, MODES).with_road(Some(&road)),
        )
        .unwrap();
        let fdv: Vec<f64> = (0..TIMES.len())
            .map(|k| (fu.row(k)[0] - fd.row(k)[0]) / (2.0 * step))
            .collect();
        let err = norm_rel(&fdv, &an);
        assert!(err < 1e-6, "d/d{name}: finite differences {err:e}");
        // dual numbers through the quadrature of the underived response
        let ps: Vec<Dual64> = (0..n)
            .map(|k| {
                if k == i {
                    Dual64::from(p[k]).derivative()
                } else {
                    Dual64::from(p[k])
                }
            })
            .collect();
        let oracle: Vec<f64> = TIMES
            .iter()
            .map(|&t| quadrature(&e, &ps, t, &road).eps)
            .collect();
        let err = norm_rel(&oracle, &an);
        assert!(err < 1e-9, "d/d{name}: dual-number oracle {err:e}");
    }
}

/// The exact variance over random phases against Monte Carlo over the phases alone.
#[test]
fn exact_phase_variance_matches_monte_carlo_over_phases() {
    use vbi_core::road::{draw_phases, Psd, SynthesisOptions};
    use vbi_core::stats::Accumulator;
    let p = rr::PLAN.means();
    let times = [1.6, 2.8, 3.6, 4.4];
    let mut opts = SynthesisOptions::for_span(40.0, 7);
    opts.n_harmonics = 24; // the longest wavelengths carry almost all the variance
    let road = Profile::synthesize(&Psd::paper(), &opts).unwrap();
    let exact = vbi_core::road::phase::phase_moments(
        &rr::MODEL,
        &Request::new(&p, 20.0, &times, MODES),
        &road,
    )
    .unwrap();
    let mut acc = Accumulator::new(times.len());
    for s in 0..3000u64 {
        let mut sample = road.clone();
        sample
            .set_phases(draw_phases(road.len(), 1000 + s))
            .unwrap();
        let h = evaluate(
            &rr::MODEL,
            &Request::new(&p, 20.0, &times, MODES).with_road(Some(&sample)),
        )
        .unwrap();
        acc.push(&h.values());
    }
    // Four times are checked: use 99.9 % intervals (the 95 % ones widened by 3.29 / 1.96) so
    // that the test as a whole fails by chance well under 1 % of the time.
    let widen = 3.29 / 1.96;
    let (sd, ci, mean_ci) = (acc.sd(), acc.sd_ci95(), acc.mean_ci95());
    for k in 0..times.len() {
        let sd_exact = exact.var[k].sqrt();
        let (lo, hi) = (
            sd[k] - widen * (sd[k] - ci[k].0),
            sd[k] + widen * (ci[k].1 - sd[k]),
        );
        assert!(
            lo <= sd_exact && sd_exact <= hi,
            "t = {}: exact SD {sd_exact:e} outside MC [{lo:e}, {hi:e}] (MC {:e})",
            times[k],
            sd[k]
        );
        assert!(
            (acc.mean()[k] - exact.mean[k]).abs() <= widen * mean_ci[k],
            "t = {}: mean",
            times[k]
        );
        assert!(
            sd_exact > 1e-3 * exact.mean[k].abs(),
            "the road matters at t = {}",
            times[k]
        );
    }
}

/// The paper's eq (39) variant (a derivative with respect to one common phase) is not the
/// variance over random phases: it depends on the realisation and misses most of it.
#[test]
fn phase_derivative_variant_is_a_poor_approximation() {
    use vbi_core::road::{Psd, SynthesisOptions};
    let p = rr::PLAN.means();
    let times = [1.6, 2.8, 3.6, 4.4];
    let mut opts = SynthesisOptions::for_span(40.0, 7);
    opts.n_harmonics = 24;
    let road = Profile::synthesize(&Psd::paper(), &opts).unwrap();
    let exact = vbi_core::road::phase::phase_moments(
        &rr::MODEL,
        &Request::new(&p, 20.0, &times, MODES),
        &road,
    )
    .unwrap();
    let d = vbi_core::road::phase::phase_derivative(
        &rr::MODEL,
        &Request::new(&p, 20.0, &times, MODES),
        &road,
    )
    .unwrap();
    let var_phi = (2.0 * std::f64::consts::PI).powi(2) / 12.0;
    let ratios: Vec<f64> = (0..times.len())
        .map(|k| (d[k] * d[k] * var_phi / exact.var[k]).sqrt())
        .collect();
    // finite-difference check of the derivative itself
    let shifted = road.shifted(1e-6);
    let base = evaluate(
        &rr::MODEL,
        &Request::new(&p, 20.0, &times, MODES).with_road(Some(&road)),
    )
    .unwrap()
    .values();
    let moved = evaluate(
        &rr::MODEL,
        &Request::new(&p, 20.0, &times, MODES).with_road(Some(&shifted)),
    )
    .unwrap()
    .values();
    for k in 0..times.len() {
        let fd = (moved[k] - base[k]) / 1e-6;
        assert!(
            (fd - d[k]).abs() <= 1e-5 * d[k].abs().max(1e-12),
            "dW/dphi at t = {}",
            times[k]
        );
    }
    assert!(
        ratios.iter().any(|r| (r - 1.0).abs() > 0.2),
        "eq (39) SD / exact SD = {ratios:?}"
    );
    // and it depends on which realisation it is taken at, unlike the variance over phases
    let at_seed = |seed: u64| -> f64 {
        let mut o = opts;
        o.seed = seed;
        let r = Profile::synthesize(&Psd::paper(), &o).unwrap();
        let d = vbi_core::road::phase::phase_derivative(
            &rr::MODEL,
            &Request::new(&p, 20.0, &times, MODES),
            &r,
        )
        .unwrap();
        (d[2] * d[2] * var_phi / exact.var[2]).sqrt()
    };
    let by_seed: Vec<f64> = (1..=6).map(at_seed).collect();
    eprintln!(
        "eq (39) SD / exact SD: at t = {times:?} {ratios:.3?}; at 3.6 s by seed {by_seed:.3?}"
    );
    let (lo, hi) = by_seed
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi > 1.5 * lo, "eq (39) by seed: {by_seed:?}");
}

/// The bank of unit-harmonic responses (the default evaluation on a road) against the
/// expansion of every harmonic into one closed-form evaluation, at every derivative order, on
/// the uniform grid the recurrences use and on scattered times (including after the vehicle
/// has left the span at t = 8 s).
#[test]
fn harmonic_bank_matches_the_expanded_evaluation() {
    use vbi_core::oracle::evaluate_expanded;
    let p = rr::PLAN.means();
    let road = profile(6);
    let uniform: Vec<f64> = (0..=250).map(|k| k as f64 * 0.04).collect();
    for times in [&TIMES[..], &uniform[..]] {
        for order in Order::ALL {
            let a = evaluate(
                &rr::MODEL,
                &Request::new(&p, 20.0, times, MODES)
                    .with_order(order)
                    .with_road(Some(&road)),
            )
            .unwrap();
            let b = evaluate_expanded(
                &rr::MODEL,
                &Request::new(&p, 20.0, times, MODES)
                    .with_order(order)
                    .with_road(Some(&road)),
            )
            .unwrap();
            // per output, relative to that output's largest value over time
            let n_out = a.n_out;
            for m in 0..n_out {
                let col = |h: &vbi_core::History| -> Vec<f64> {
                    (0..times.len()).map(|k| h.row(k)[m]).collect()
                };
                let (ca, cb) = (col(&a), col(&b));
                if cb.iter().all(|v| *v == 0.0) {
                    // an entry that vanishes identically (say d2/dm_s2)
                    assert!(
                        ca.iter().all(|v| v.abs() < 1e-25),
                        "order {order:?}, output {m}"
                    );
                    continue;
                }
                let err = norm_rel(&ca, &cb);
                assert!(err < 1e-11, "order {order:?}, output {m}: {err:e}");
            }
        }
    }
}

/// The sequential superposition of Monte Carlo (one chunk, rates merged across every
/// harmonic and mode: with the default period 2 L the paper's 240 harmonics fall on one comb
/// with the modes' driving frequencies) against the expanded evaluation.
#[test]
fn superposition_for_monte_carlo_matches_the_expanded_evaluation() {
    use vbi_core::oracle::evaluate_expanded;
    use vbi_core::road::{Psd, SynthesisOptions};
    use vbi_core::{evaluate_into, Workspace};
    let p = rr::PLAN.means();
    let mut opts = SynthesisOptions::for_span(40.0, 9);
    opts.n_harmonics = 40;
    let road = Profile::synthesize(&Psd::paper(), &opts).unwrap();
    // past the vehicle's exit at 8 s: two runs of the grid
    let times: Vec<f64> = (0..=120).map(|k| k as f64 * 0.08).collect();
    let mut ws = Workspace::default();
    let mut got = vec![0.0; times.len()];
    for _ in 0..2 {
        // the second time through the worker's cached road parts
        evaluate_into(
            &rr::MODEL,
            &Request::new(&p, 20.0, &times, 8).with_road(Some(&road)),
            &mut ws,
            &mut got,
        )
        .unwrap();
        let want = evaluate_expanded(
            &rr::MODEL,
            &Request::new(&p, 20.0, &times, 8).with_road(Some(&road)),
        )
        .unwrap()
        .values();
        let err = norm_rel(&got, &want);
        assert!(err < 1e-11, "{err:e}");
    }
}

/// Monte Carlo's sums on the paper's grid (801 times, 10 modes, 240 harmonics: the road's rates
/// on the comb 2 pi m / 1600, summed by an FFT) against the exact path they replace (rates
/// merged, summed by recurrence), sample after sample through one workspace as a Monte Carlo
/// worker runs them (parameters and phases drawn anew).
#[test]
fn monte_carlo_sums_match_the_exact_path_on_the_papers_grid() {
    use vbi_core::road::{draw_phases, Psd, SynthesisOptions};
    use vbi_core::{evaluate_into, Workspace};
    let plan = &rr::PLAN;
    let times: Vec<f64> = (0..=800).map(|k| k as f64 * 0.01).collect();
    let mut road =
        Profile::synthesize(&Psd::paper(), &SynthesisOptions::for_span(40.0, 1)).unwrap();
    assert_eq!(road.len(), 240);
    let (mut fast, mut exact) = (
        Workspace::default(),
        Workspace::default().with_exact_road_sums(),
    );
    let (mut got, mut want) = (vec![0.0; times.len()], vec![0.0; times.len()]);
    for sample in 0..4u32 {
        let mut p = plan.means();
        for (name, f) in [("E", 0.03), ("rho", -0.04), ("m_s", 0.05), ("k_t", -0.06)] {
            p[plan.param_index(name).unwrap()] *= 1.0 + f * f64::from(sample);
        }
        road.set_phases(draw_phases(road.len(), u64::from(sample)))
            .unwrap();
        let req = Request::new(&p, 20.0, &times, 10).with_road(Some(&road));
        evaluate_into(&rr::MODEL, &req, &mut fast, &mut got).unwrap();
        evaluate_into(&rr::MODEL, &req, &mut exact, &mut want).unwrap();
        let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-12 * scale, "sample {sample}: {:e}", err / scale);
    }
}

/// `C_k`, `S_k` from the bank against the expanded evaluation of the unit profiles
/// `cos(w y)` and `sin(w y)` minus the smooth response.
#[test]
fn harmonic_responses_are_the_responses_to_unit_harmonics() {
    use vbi_core::oracle::evaluate_expanded;
    let p = rr::PLAN.means();
    let road = profile(5);
    let hs = vbi_core::road::phase::harmonic_responses(
        &rr::MODEL,
        &Request::new(&p, 20.0, &TIMES, MODES),
        &road,
    )
    .unwrap();
    let smooth = evaluate(&rr::MODEL, &Request::new(&p, 20.0, &TIMES, MODES))
        .unwrap()
        .values();
    for h in &hs {
        for (phase, got) in [(0.0, &h.cos), (std::f64::consts::FRAC_PI_2, &h.sin)] {
            let unit = Profile::new(vec![h.w], vec![1.0], vec![phase]).unwrap();
            let e = evaluate_expanded(
                &rr::MODEL,
                &Request::new(&p, 20.0, &TIMES, MODES).with_road(Some(&unit)),
            )
            .unwrap()
            .values();
            let want: Vec<f64> = e.iter().zip(&smooth).map(|(a, b)| a - b).collect();
            assert!(norm_rel(got, &want) < 1e-11, "w = {}", h.w);
        }
    }
}

/// A model that is not linear in r cannot be superposed harmonic by harmonic: a clear error,
/// not a wrong answer.
#[test]
fn a_model_not_linear_in_the_road_is_rejected() {
    let src = std::fs::read_to_string("model/rough_road.vbi")
        .unwrap()
        .replace("k_t*r(v*tau)", "k_t*r(v*tau)*r(v*tau)/0.001");
    let e = Engine::from_source(&src, "squared.vbi").unwrap_or_else(|e| panic!("{e}"));
    let p = e.plan().means();
    let err = evaluate(
        &e,
        &Request::new(&p, 20.0, &TIMES, MODES).with_road(Some(&profile(3))),
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("not linear in the road profile"), "{msg}");
    assert!(msg.contains("two road factors"), "{msg}");
}

mod combined {
    //! Moments over parameters and random phases together (law of total variance) against
    //! Monte Carlo over both.
    use super::*;
    use vbi_core::analysis::{
        first_order, monte_carlo, second_order, AnalysisError, Grid, McOptions, RandomRoad,
        Scenario, Surface,
    };
    use vbi_core::road::{Psd, SynthesisOptions};
    use vbi_core::stats::Design;

    /// The paper's spectrum, its 24 longest wavelengths (which carry almost all the variance of
    /// the response), so that the test runs in a debug build.
    fn road() -> RandomRoad {
        let mut synthesis = SynthesisOptions::for_span(40.0, 3);
        synthesis.n_harmonics = 24;
        RandomRoad {
            psd: Psd::paper(),
            synthesis,
        }
    }

    fn grid() -> Grid {
        Grid {
            x: 20.0,
            times: vec![1.6, 2.8, 3.6, 4.4, 6.0],
            modes: 4,
            road: Surface::Smooth,
            response: 0,
            step: None,
        }
    }

    /// The grid over the road with random phases.
    fn random(sensitivity: bool) -> Grid {
        Grid {
            road: Surface::RandomPhases {
                road: road(),
                sensitivity,
            },
            ..grid()
        }
    }

    #[test]
    fn first_order_over_parameters_and_phases_matches_monte_carlo() {
        let sc = Scenario::from_plan(&rr::PLAN); // the seven at COV 0.05
        assert_eq!(sc.random_indices().len(), 7);
        let g = grid();
        let plain = first_order(&rr::MODEL, &sc, &random(false)).unwrap();
        let lin = first_order(&rr::MODEL, &sc, &random(true)).unwrap();
        let options = McOptions {
            samples: 4000,
            seed: 11,
            design: Design::Plain,
        };
        let mc = monte_carlo(&rr::MODEL, &sc, &random(false), options, None).unwrap();
        assert_eq!(mc.accepted, 4000);
        // the smooth part alone, for the decomposition
        let smooth = first_order(&rr::MODEL, &sc, &g).unwrap();
        let widen = 3.29 / 1.96; // 99.9 % intervals over five times
        for k in 0..g.times.len() {
            let t = g.times[k];
            // mean: E_phi W = W_0, so the first-order mean is the smooth one
            assert_eq!(plain.mean[k], smooth.mean[k]);
            assert!(
                (mc.estimate.mean[k] - plain.mean[k]).abs() <= widen * mc.mean_ci95[k],
                "t = {t}: mean {} vs MC {} +- {}",
                plain.mean[k],
                mc.estimate.mean[k],
                mc.mean_ci95[k]
            );
            // the parts add up in variance
            let (pp, lp) = (plain.parts.as_ref().unwrap(), lin.parts.as_ref().unwrap());
            assert!(pp.sensitivity.is_none());
            let parts = pp.phase[k].powi(2) + pp.parameters[k].powi(2);
            assert!((parts - plain.sd[k].powi(2)).abs() <= 1e-12 * parts);
            assert!((pp.parameters[k] - smooth.sd[k]).abs() <= 1e-12 * smooth.sd[k]);
            let s = lp.sensitivity.as_ref().unwrap()[k];
            assert!(s > 0.0 && s < pp.phase[k], "t = {t}: sensitivity SD {s:e}");
            // the SD against Monte Carlo's interval
            let (sd, (lo, hi)) = (mc.estimate.sd[k], mc.sd_ci95[k]);
            let (lo, hi) = (sd - widen * (sd - lo), sd + widen * (hi - sd));
            for (label, est) in [("first order", &plain), ("with sensitivity", &lin)] {
                let v = est.sd[k];
                assert!(
                    lo <= v && v <= hi,
                    "t = {t}: {label} SD {v:e} outside MC [{lo:e}, {hi:e}]"
                );
            }
        }
    }

    #[test]
    fn a_fixed_realisation_gives_moments_over_the_parameters() {
        let sc = Scenario::from_plan(&rr::PLAN);
        let r = road();
        let mut g = grid();
        g.road = Surface::Fixed(r.realisation(5).unwrap());
        let f = first_order(&rr::MODEL, &sc, &g).unwrap();
        let fd = vbi_core::analysis::finite_difference(
            &rr::MODEL,
            &sc,
            &g,
            vbi_core::analysis::Order::Gradient,
        )
        .unwrap();
        let road = g.road.profile().unwrap().clone();
        let w = evaluate(
            &rr::MODEL,
            &Request::new(&rr::PLAN.means(), 20.0, &g.times, 4).with_road(Some(&road)),
        )
        .unwrap()
        .values();
        assert_eq!(w.len(), g.times.len());
        for (k, &wk) in w.iter().enumerate() {
            // the value from the gradient evaluation and from the value-only one (a different
            // summation order)
            assert!((f.mean[k] - wk).abs() <= 1e-13 * wk.abs());
            assert!(
                (f.sd[k] - fd.sd[k]).abs() <= 1e-6 * f.sd[k],
                "t = {}",
                g.times[k]
            );
        }
        // second order and finite differences need one profile, not random phases
        let err = second_order(&rr::MODEL, &sc, &random(false)).unwrap_err();
        assert!(matches!(err, AnalysisError::Unsupported { .. }), "{err}");
        assert!(err.to_string().contains("random phases"), "{err}");
    }

    #[test]
    fn a_model_without_r_cannot_take_a_random_road() {
        let sc = Scenario::from_plan(&vbi::models::smooth_road::PLAN);
        let err = first_order(&vbi::models::smooth_road::MODEL, &sc, &random(false)).unwrap_err();
        assert!(
            err.to_string().contains("does not use the road profile"),
            "{err}"
        );
        // nor a fixed road, which it would silently ignore
        let mut g = grid();
        g.road = Surface::Fixed(road().realisation(1).unwrap());
        let err = first_order(&vbi::models::smooth_road::MODEL, &sc, &g).unwrap_err();
        assert!(
            matches!(err, AnalysisError::ModelIgnoresRoad { .. }),
            "{err}"
        );
    }
}
