//! The probability of exceedance (`vbi_core::analysis::form`) on the generated kernels of the
//! paper's bridge: FORM exact for a limit state linear in normal inputs, and FORM against crude
//! Monte Carlo (P about 1e-2) and importance sampling (P about 1e-5) for the peak of the
//! midspan displacement, COV 0.05; each with the number of model evaluations it took.
//!
//! The limits are chosen from the first-order moments of the logarithm of the peak (the peak
//! at the means and its gradient by the envelope theorem; the static peak is a product of
//! powers of the parameters, `P L^3 / (48 E I)`, so its logarithm is nearly linear in them):
//! `limit = mean exp(z sd / mean)` with `Φ(-z)` the target probability. A coarser grid than the paper's (5 modes, dt = 0.02 s) keeps the sampling
//! cheap; the peak is the same function of the parameters on either.

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::form::{
    self, std_normal_cdf, ExceedMethods, FormOptions, LimitState, Quantity, Response, Transform,
};
use vbi_core::analysis::{Study, StudySpec};
use vbi_core::stats::std_normal_quantile;

/// The paper's case: midspan, the five random parameters of the model file at COV 0.05.
fn study(samples: usize, times: Option<Vec<f64>>, random: Option<&[&str]>) -> Study<'static> {
    StudySpec {
        modes: Some(5),
        dt: Some(0.02),
        times,
        cov: Some(0.05),
        samples: Some(samples),
        seed: Some(11),
        random: random.map(|r| r.iter().map(|s| s.to_string()).collect()),
        ..StudySpec::default()
    }
    .resolve(&MODEL)
    .expect("the paper's case")
}

/// `mean exp(z sd / mean)`, the quantity's first-order mean and SD, `Φ(-z) = p`.
fn first_order_limit(st: &Study<'_>, quantity: Quantity, p: f64) -> f64 {
    let r = Response::new(st.model, &st.grid, quantity).unwrap();
    let (q, grad) = r.evaluate(&st.scenario.means(), true).unwrap();
    let cov = st.scenario.covariance().unwrap();
    let g: Vec<f64> = st
        .scenario
        .random_indices()
        .iter()
        .map(|&i| grad[i])
        .collect();
    let var: f64 = (0..g.len())
        .map(|a| (0..g.len()).map(|b| g[a] * cov[(a, b)] * g[b]).sum::<f64>())
        .sum();
    q * (std_normal_quantile(1.0 - p) * var.sqrt() / q).exp()
}

#[test]
fn form_is_exact_for_the_displacement_linear_in_normal_masses() {
    // |W(t)| = c (m_s + m_u) with the bridge fixed: g is linear in the two normal masses
    let st = study(1, Some(vec![3.6]), Some(&["m_s", "m_u"]));
    let sc = &st.scenario;
    let (is, iu) = (sc.index("m_s").unwrap(), sc.index("m_u").unwrap());
    let (ms, mu) = (sc.params[is].mean, sc.params[iu].mean);
    let sd = (sc.params[is].sd().powi(2) + sc.params[iu].sd().powi(2)).sqrt();
    let quantity = Quantity::At { t: 3.6 };
    let response = Response::new(st.model, &st.grid, quantity).unwrap();
    let (w, _) = response.evaluate(&sc.means(), false).unwrap();
    let c = w / (ms + mu);
    let limit = c * (ms + mu + 3.0 * sd); // beta = 3 exactly
    let state = LimitState::new(response, limit).unwrap();
    let tr = Transform::new(sc).unwrap();
    let r = form::form(&state, &tr, &FormOptions::default()).unwrap();
    assert!((r.beta - 3.0).abs() < 1e-10, "beta = {}", r.beta);
    assert!((r.probability - std_normal_cdf(-3.0)).abs() < 1e-10 * r.probability);
    // the importance factors are the masses' shares of the variance
    let share = sc.params[is].sd().powi(2) / sd.powi(2);
    assert!(
        (r.importance[0] - share).abs() < 1e-10,
        "{:?}",
        r.importance
    );
    eprintln!("linear: beta {} in {} evaluations", r.beta, r.evaluations);
    assert!(r.evaluations <= 3, "{}", r.evaluations);
}

#[test]
fn form_agrees_with_monte_carlo_on_the_peak_at_p_1e_2() {
    let st = study(20_000, None, None);
    let limit = first_order_limit(&st, Quantity::Peak, 1e-2);
    let methods = ExceedMethods {
        form: true,
        monte_carlo: true,
        importance_sampling: false,
    };
    let r = form::exceedance(&st, Quantity::Peak, limit, methods, None).unwrap();
    let (f, mc) = (r.form.unwrap(), r.monte_carlo.unwrap());
    eprintln!(
        "limit {limit:e}: FORM P {:e} (beta {}, {} evaluations), MC P {:e} CI {:?} ({} evaluations)",
        f.probability, f.beta, f.evaluations, mc.probability, mc.ci95, mc.evaluations
    );
    assert_eq!(mc.rejected, 0);
    // FORM inside Monte Carlo's interval, P about 1e-2
    assert!(mc.ci95.0 < f.probability && f.probability < mc.ci95.1);
    assert!(
        f.probability > 0.5e-2 && f.probability < 2e-2,
        "{}",
        f.probability
    );
    assert!(f.evaluations < 20, "{}", f.evaluations);
    // the dynamic ripple makes a second peak about a period before the highest one, a few
    // percent lower at the design point: far enough for the envelope theorem, no warning
    let e = r.envelope.unwrap();
    assert!(e.gap > form::RIVAL_GAP_WARNING, "{e:?}");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn form_agrees_with_importance_sampling_on_the_peak_at_p_1e_5() {
    let st = study(4000, None, None);
    let limit = first_order_limit(&st, Quantity::Peak, 1e-5);
    let methods = ExceedMethods {
        form: true,
        monte_carlo: false,
        importance_sampling: true,
    };
    let r = form::exceedance(&st, Quantity::Peak, limit, methods, None).unwrap();
    let (f, is) = (r.form.unwrap(), r.importance_sampling.unwrap());
    eprintln!(
        "limit {limit:e}: FORM P {:e} (beta {}, {} evaluations), IS P {:e} CI {:?} cov {} ({} evaluations)",
        f.probability, f.beta, f.evaluations, is.probability, is.ci95, is.cov, is.evaluations
    );
    assert!(is.cov < 0.05, "{}", is.cov);
    // FORM's half-space lies inside the failure domain: the peak grows like 1/(E I), whose
    // level sets in u are convex towards the safe side, so FORM is below the sampled
    // probability, by the curvature's share (about 17% here), and within 30% of it
    let ratio = f.probability / is.probability;
    assert!(ratio > 0.7 && ratio < 1.0, "{ratio}");
    assert!(
        f.probability > 0.5e-5 && f.probability < 2e-5,
        "{}",
        f.probability
    );
}

#[test]
fn the_command_writes_a_table_and_json_and_refuses_a_daf_at_a_support() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("form_cli");
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.display().to_string();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "vbi",
            "exceed",
            "--modes",
            "3",
            "--dt",
            "0.05",
            "--samples",
            "200",
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        vbi::cli::run_in_process(args)
    };
    let o = run(&["--limit", "0.006", "--method", "form,mc,is", "--no-timings"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("exceed.json")).unwrap()).unwrap();
    let beta = json["form"]["beta"].as_f64().unwrap();
    assert!(beta > 1.0 && beta < 4.0, "{beta}");
    assert_eq!(json["monte_carlo"]["samples"], 200);
    assert!(json["importance_sampling"]["probability"].as_f64().unwrap() > 0.0);
    let table = std::fs::read_to_string(dir.join("exceed.txt")).unwrap();
    assert!(
        table.contains("FORM") && table.contains("alpha^2"),
        "{table}"
    );
    let o = run(&["--limit", "1.2", "--of", "daf", "--x", "0"]);
    assert_eq!(o.code, 2);
    assert!(o.stderr.contains("support"), "{}", o.stderr);
}

#[test]
fn the_peak_acceleration_warns_that_form_sees_one_of_several_peaks() {
    // the acceleration's peak just after the entry has rivals within one SD of their gap: the
    // failure event is a union that FORM's one design point misses part of (docs/form.md:
    // FORM 1.56e-2, importance sampling 2.16e-2, Monte Carlo 2.43e-2 [1.99e-2, 2.95e-2])
    let src = vbi::models::smooth_road::SOURCE;
    let a =
        vbi_core::Engine::from_source_response(src, "model/smooth_road.vbi", Some("A")).expect("A");
    let st = StudySpec {
        samples: Some(500),
        seed: Some(3),
        quantity: Some(vbi_core::analysis::Quantity::Acceleration),
        ..StudySpec::default()
    }
    .resolve(&a)
    .expect("the paper's case");
    let methods = ExceedMethods {
        form: true,
        monte_carlo: false,
        importance_sampling: true,
    };
    let r = form::exceedance(&st, Quantity::Peak, 0.0135, methods, None).unwrap();
    assert_eq!((r.response.as_str(), r.unit.as_str()), ("A", "m/s^2"));
    let (f, is) = (r.form.unwrap(), r.importance_sampling.unwrap());
    eprintln!(
        "peak |A| > 0.0135: FORM {:e}, IS {:e} {:?}",
        f.probability, is.probability, is.ci95
    );
    assert!(
        f.probability < is.ci95.0,
        "FORM {} vs IS {:?}",
        f.probability,
        is.ci95
    );
    let said = |w: &str| r.warnings.iter().any(|x| x.message.contains(w));
    assert!(said("either can be the largest"), "{:?}", r.warnings);
    // no SORM on a peak (not smooth enough for a Hessian by differences)
    assert!(r.sorm.is_none());
}

#[test]
fn sorm_corrects_form_where_the_limit_surface_is_curved() {
    // |W(4.4 s)| at COV 0.1: the first mode's phase makes it curved in E, I and rho; FORM's
    // half-space is outside Monte Carlo's interval, Breitung's correction inside
    let st = StudySpec {
        modes: Some(10),
        times: Some(vec![4.4]),
        cov: Some(0.1),
        samples: Some(40_000),
        seed: Some(5),
        ..StudySpec::default()
    }
    .resolve(&MODEL)
    .expect("the paper's case");
    let quantity = Quantity::At { t: 4.4 };
    let r0 = Response::new(st.model, &st.grid, quantity).unwrap();
    let (w, _) = r0.evaluate(&st.scenario.means(), false).unwrap();
    let methods = ExceedMethods {
        form: true,
        monte_carlo: true,
        importance_sampling: false,
    };
    let r = form::exceedance(&st, quantity, 1.32 * w, methods, None).unwrap();
    let (f, s, mc) = (r.form.unwrap(), r.sorm.unwrap(), r.monte_carlo.unwrap());
    let p = s.probability.unwrap();
    eprintln!(
        "|W(4.4)| > {:e}: FORM {:e}, SORM {p:e} ({} evaluations, curvatures {:?}), MC {:e} {:?}",
        1.32 * w,
        f.probability,
        s.evaluations,
        s.curvatures,
        mc.probability,
        mc.ci95
    );
    assert!(!(mc.ci95.0 < f.probability && f.probability < mc.ci95.1));
    assert!(mc.ci95.0 < p && p < mc.ci95.1);
    assert_eq!(s.evaluations, 2 * 5 + 1);
    assert!(r.warnings.iter().any(|w| w.message.contains("SORM")));
}
