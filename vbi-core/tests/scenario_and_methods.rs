//! The analysis layer on the smooth-road model (interpreted): scenario defaults from the model
//! file, setting means, spreads and the random set, error messages, scenario specs, time grids,
//! and the moment methods and Monte Carlo against each other on a short grid.

use vbi_core::analysis::*;
use vbi_core::stats::Design;
use vbi_test_utils::engine;

#[test]
fn defaults_from_the_model_file() {
    let e = engine("model/smooth_road.vbi");
    let sc = Scenario::from_plan(e.plan());
    assert_eq!(sc.random_names(), ["I", "E", "rho", "m_s", "m_u"]);
    let ms = sc.param("m_s").expect("m_s");
    assert!((ms.sd() - 80.0).abs() < 1e-9);
    assert!((ms.cov() - 0.05).abs() < 1e-15);
    assert_eq!(sc.param("v").expect("v").sd(), 0.0);
    sc.validate().expect("valid");
}

#[test]
fn cov_follows_the_mean_and_sd_does_not() {
    let e = engine("model/smooth_road.vbi");
    let mut sc = Scenario::from_plan(e.plan());
    sc.set_mean("m_s", 2000.0).expect("ok");
    assert!((sc.param("m_s").expect("m_s").sd() - 100.0).abs() < 1e-9);
    sc.set_sd("m_u", 20.0).expect("ok");
    sc.set_mean("m_u", 400.0).expect("ok");
    assert_eq!(sc.param("m_u").expect("m_u").sd(), 20.0);
    sc.set_cov_all(0.1).expect("ok");
    assert!((sc.param("m_u").expect("m_u").sd() - 40.0).abs() < 1e-9);
}

#[test]
fn random_set_and_default_cov() {
    let e = engine("model/smooth_road.vbi");
    let mut sc = Scenario::from_plan(e.plan());
    sc.set_random(&["m_s", "L"]).expect("ok");
    assert_eq!(sc.random_names(), ["L", "m_s"]);
    assert!((sc.param("L").expect("L").sd() - 40.0 * DEFAULT_COV).abs() < 1e-12);
    assert_eq!(sc.param("E").expect("E").sd(), 0.0);
}

#[test]
fn error_messages_name_parameter_and_value() {
    let e = engine("model/smooth_road.vbi");
    let mut sc = Scenario::from_plan(e.plan());
    let err = sc.set_random(&["m_x"]).expect_err("unknown");
    let msg = err.to_string();
    assert!(
        msg.contains("'m_x'") && msg.contains("did you mean"),
        "{msg}"
    );
    let err = sc.set_cov("E", -0.1).expect_err("negative");
    assert_eq!(
        err.to_string(),
        "parameter 'E': COV must not be negative, got -0.1"
    );
    let err = sc.set_cov_all(-0.05).expect_err("negative");
    assert!(err.to_string().contains("-0.05"));
    sc.set_dist("m_s", DistKind::LogNormal).expect("ok");
    sc.set_mean("m_s", -5.0).expect("a mean can be set");
    let err = sc.validate().expect_err("lognormal with a negative mean");
    assert!(err.to_string().contains("m_s") && err.to_string().contains("-5"));
    let mut sc = Scenario::from_plan(e.plan());
    assert!(matches!(
        sc.set_correlation("E", "E", 0.5),
        Err(AnalysisError::SelfCorrelation { .. })
    ));
    assert!(sc.set_correlation("E", "I", 1.5).is_err());
    sc.set_correlation("E", "v", 0.5).expect("checked later");
    let err = sc.validate().expect_err("v is not random");
    assert!(err.to_string().contains("'v' is not random"), "{err}");
}

#[test]
fn scenario_spec_applies_in_order() {
    let e = engine("model/smooth_road.vbi");
    let mut sc = Scenario::from_plan(e.plan());
    let mut spec = ScenarioSpec {
        random: Some(vec!["E".into(), "I".into(), "m_s".into()]),
        cov: Some(0.1),
        ..Default::default()
    };
    spec.param.insert(
        "m_s".into(),
        ParamSpec {
            sd: Some(50.0),
            dist: Some(DistKind::LogNormal),
            ..Default::default()
        },
    );
    spec.correlation.push(CorrelationSpec {
        between: ["E".into(), "I".into()],
        r: -0.4,
    });
    sc.apply(&spec).expect("valid");
    assert_eq!(sc.random_names(), ["I", "E", "m_s"]);
    assert_eq!(sc.param("m_s").expect("m_s").sd(), 50.0);
    assert!((sc.param("E").expect("E").cov() - 0.1).abs() < 1e-15);
    let c = sc.covariance().expect("valid");
    let (s_i, s_e) = (0.015, 3.2e9);
    assert!((c[(0, 1)] - (-0.4 * s_i * s_e)).abs() < 1e-6 * s_i * s_e);
}

#[test]
fn uniform_grid() {
    let t = Grid::uniform_times(8.0, 0.01).expect("ok");
    assert_eq!(t.len(), 801);
    assert_eq!(t[800], 8.0);
    assert!((t[160] - 1.6).abs() < 1e-12);
    let t = Grid::uniform_times(1.0, 0.3).expect("ok");
    assert_eq!(t, vec![0.0, 0.3, 0.6, 0.8999999999999999, 1.0]);
    assert!(Grid::uniform_times(1.0, 0.0).is_err());
    assert!(Grid::uniform_times(-1.0, 0.1).is_err());
}

#[test]
fn methods_agree_on_a_short_grid() {
    let e = engine("model/smooth_road.vbi");
    let sc = Scenario::from_plan(e.plan());
    let grid = Grid {
        x: 20.0,
        times: vec![1.6, 3.6],
        modes: 4,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    let f = first_order(&e, &sc, &grid).expect("first");
    let s = second_order(&e, &sc, &grid).expect("second");
    let fdf = finite_difference(&e, &sc, &grid, Order::Gradient).expect("fd first");
    let fds = finite_difference(&e, &sc, &grid, Order::Hessian).expect("fd second");
    for ti in 0..2 {
        // the value from the gradient's kernels and from the value's: equal to rounding (the
        // engine computes as the generated kernels, whose orders share subexpressions differently)
        assert!((f.mean[ti] - fdf.mean[ti]).abs() <= 1e-14 * f.mean[ti].abs());
        assert!((f.sd[ti] - fdf.sd[ti]).abs() < 1e-6 * f.sd[ti]);
        assert!((s.sd[ti] - fds.sd[ti]).abs() < 1e-4 * s.sd[ti]);
        assert!((s.mean[ti] - fds.mean[ti]).abs() < 1e-4 * s.sd[ti]);
        let sum2: f64 = f.sd_by_parameter.iter().map(|v| v[ti] * v[ti]).sum();
        assert!((sum2.sqrt() - f.sd[ti]).abs() < 1e-12 * f.sd[ti]);
    }
    let mc = monte_carlo(
        &e,
        &sc,
        &grid,
        McOptions {
            samples: 300,
            seed: 3,
            design: Design::LatinHypercube,
        },
        None,
    )
    .expect("mc");
    assert_eq!(mc.accepted, 300);
    assert!(mc.estimate.mean.iter().all(|m| m.is_finite()));
}

#[test]
fn bad_grid_and_invalid_samples() {
    let e = engine("model/smooth_road.vbi");
    let sc = Scenario::from_plan(e.plan());
    let grid = Grid {
        x: 20.0,
        times: vec![],
        modes: 4,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    assert!(matches!(
        first_order(&e, &sc, &grid),
        Err(AnalysisError::NoTimes)
    ));
    // a huge spread on rho: negative masses per length give a non-finite response, rejected
    let mut sc = Scenario::from_plan(e.plan());
    sc.set_random(&["rho"]).expect("ok");
    sc.set_cov("rho", 1.0).expect("ok");
    let grid = Grid {
        x: 20.0,
        times: vec![1.0, 2.0],
        modes: 2,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    let mc = monte_carlo(
        &e,
        &sc,
        &grid,
        McOptions {
            samples: 1000,
            seed: 1,
            design: Design::Plain,
        },
        None,
    )
    .expect("mc");
    assert!(mc.rejected > 100, "rejected {}", mc.rejected);
    assert_eq!(mc.accepted + mc.rejected, 1000);
    assert!(mc.estimate.sd.iter().all(|s| s.is_finite()));
    assert!(!mc.rejections.is_empty());
}
