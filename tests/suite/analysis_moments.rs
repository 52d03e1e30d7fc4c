//! The moment methods against hand-computable cases and against Monte Carlo.

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::{
    finite_difference, first_order, monte_carlo, second_order, Estimate, Grid, McEstimate,
    McOptions, Order, Scenario,
};
use vbi_core::stats::Design;
use vbi_core::{Engine, Kernels};
use vbi_test_utils::close;

const TABLE_TIMES: [f64; 4] = [1.6, 2.8, 3.6, 4.4];

fn full_grid() -> Grid {
    Grid {
        x: 20.0,
        times: Grid::uniform_times(8.0, 0.01).expect("grid"),
        modes: 10,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    }
}

/// W is linear in m_s and m_u (through the weight P = (m_s + m_u) g), so with only one of them
/// random the first-order SD is exactly |W / (m_s + m_u)| * sd, at every time.
#[test]
fn first_order_sd_of_a_mass_is_exact() {
    let engine = Engine::from_source(vbi::models::smooth_road::SOURCE, "smooth_road.vbi")
        .expect("model compiles");
    let kernels: [&dyn Kernels; 2] = [&MODEL, &engine];
    for k in kernels {
        for (name, sd) in [("m_s", 80.0), ("m_u", 8.0)] {
            let mut sc = Scenario::from_plan(k.plan());
            sc.set_random(&[name]).expect("known parameter");
            sc.set_sd(name, sd).expect("valid sd");
            let grid = full_grid();
            let f = first_order(k, &sc, &grid).expect("first order");
            let total_mass = 1600.0 + 160.0;
            let mut nonzero = 0;
            for (ti, &t) in grid.times.iter().enumerate() {
                let w = f.mean[ti];
                let exact = (w / total_mass).abs() * sd;
                assert!(
                    close(f.sd[ti], exact, 1e-12),
                    "{name}, t = {t}: SD {} vs |W/(m_s+m_u)| sd = {exact}",
                    f.sd[ti]
                );
                assert!(close(f.sd_by_parameter[0][ti], exact, 1e-12));
                nonzero += usize::from(exact > 0.0);
            }
            assert!(nonzero > 790, "the response is not trivially zero");
        }
    }
}

/// A linear response's second-order terms vanish: with only masses random, second order equals
/// first order and the finite-difference variants agree.
#[test]
fn masses_only_second_order_adds_nothing() {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_random(&["m_s", "m_u"]).expect("known");
    let grid = Grid {
        x: 20.0,
        times: TABLE_TIMES.to_vec(),
        modes: 10,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    let f = first_order(&MODEL, &sc, &grid).expect("first");
    let s = second_order(&MODEL, &sc, &grid).expect("second");
    let fd = finite_difference(&MODEL, &sc, &grid, Order::Hessian).expect("fd");
    for i in 0..4 {
        assert!(close(s.mean[i], f.mean[i], 1e-12));
        assert!(close(s.sd[i], f.sd[i], 1e-12));
        assert!(close(fd.sd[i], f.sd[i], 1e-7));
    }
}

fn table_grid() -> Grid {
    Grid {
        x: 20.0,
        times: TABLE_TIMES.to_vec(),
        modes: 10,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    }
}

fn mc_at_cov(cov: f64) -> (Estimate, Estimate, McEstimate) {
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_cov_all(cov).expect("valid");
    let grid = table_grid();
    let f = first_order(&MODEL, &sc, &grid).expect("first");
    let s = second_order(&MODEL, &sc, &grid).expect("second");
    let mc = monte_carlo(
        &MODEL,
        &sc,
        &grid,
        McOptions {
            samples: 20_000,
            seed: 7,
            design: Design::Plain,
        },
        None,
    )
    .expect("mc");
    assert_eq!(mc.accepted, 20_000);
    assert_eq!(mc.rejected, 0);
    (f, s, mc)
}

/// At a small COV (0.01, all five parameters) the response is close to linear: the first- and
/// second-order SDs and the second-order mean lie inside Monte Carlo's 95% confidence interval
/// (20000 samples) at the four table times. The first-order mean `W(mu)` lacks the `tr(HC)/2`
/// bias, which at 20000 samples is already resolved (about 4e-4 relative at 3.6 s), so it is
/// only checked to 0.1%.
#[test]
fn moments_agree_with_monte_carlo_at_small_cov() {
    let (f, s, mc) = mc_at_cov(0.01);
    for (i, &t) in TABLE_TIMES.iter().enumerate() {
        let (lo, hi) = mc.sd_ci95[i];
        for (what, sd) in [("first", f.sd[i]), ("second", s.sd[i])] {
            assert!(
                lo <= sd && sd <= hi,
                "{what}-order SD {sd} outside MC CI [{lo}, {hi}] at t = {t}"
            );
        }
        let m = mc.estimate.mean[i];
        assert!(
            (s.mean[i] - m).abs() <= mc.mean_ci95[i],
            "second-order mean {} vs MC {m} +- {} at t = {t}",
            s.mean[i],
            mc.mean_ci95[i]
        );
        assert!(close(f.mean[i], m, 1e-3));
    }
}

/// At COV 0.02 the Taylor SDs are no longer inside the CI everywhere (at 3.6 s both are about
/// 1.2% low: the frequency parameters E, I, rho shift the phase of the oscillation, which a
/// polynomial in them does not capture), but they stay within 2% of Monte Carlo.
#[test]
fn moments_within_two_percent_of_monte_carlo_at_cov_002() {
    let (f, s, mc) = mc_at_cov(0.02);
    for i in 0..4 {
        let m = mc.estimate.sd[i];
        assert!(close(f.sd[i], m, 0.02), "first {} vs {m}", f.sd[i]);
        assert!(close(s.sd[i], m, 0.02), "second {} vs {m}", s.sd[i]);
        assert!((s.mean[i] - mc.estimate.mean[i]).abs() <= mc.mean_ci95[i]);
    }
}

/// The same seed gives bit-identical statistics with one thread and with several, for both
/// designs and lognormal inputs.
#[test]
fn monte_carlo_is_reproducible_across_thread_counts() {
    let mut sc = Scenario::from_plan(MODEL.plan());
    for name in ["E", "m_s"] {
        sc.set_dist(name, vbi_core::analysis::DistKind::LogNormal)
            .expect("known");
    }
    let grid = Grid {
        x: 15.0,
        times: vec![0.5, 2.0, 6.0],
        modes: 5,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    for design in [Design::Plain, Design::LatinHypercube] {
        let opts = McOptions {
            samples: 700,
            seed: 42,
            design,
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool")
                .install(|| monte_carlo(&MODEL, &sc, &grid, opts, None).expect("mc"))
        };
        let (a, b) = (run(1), run(3));
        assert_eq!(a.estimate.mean, b.estimate.mean);
        assert_eq!(a.estimate.sd, b.estimate.sd);
        assert_eq!(a.sd_ci95, b.sd_ci95);
    }
}

/// A sample the model rejects (here a negative mass, through a `require`) is counted and kept
/// out of the statistics.
#[test]
fn rejected_samples_are_counted() {
    let src = format!(
        "{}\nrequire m_s > 0\n",
        vbi::models::smooth_road::SOURCE.trim_end()
    );
    let engine = Engine::from_source(&src, "smooth_road_require.vbi").expect("compiles");
    let mut sc = Scenario::from_plan(engine.plan());
    sc.set_random(&["m_s"]).expect("known");
    sc.set_cov("m_s", 0.6).expect("valid");
    let grid = Grid {
        x: 20.0,
        times: vec![1.6, 3.6],
        modes: 3,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    let mc = monte_carlo(
        &engine,
        &sc,
        &grid,
        McOptions {
            samples: 2000,
            seed: 1,
            design: Design::Plain,
        },
        None,
    )
    .expect("mc");
    // P(N(1, 0.6) <= 0) = Phi(-1/0.6) = 0.048
    let frac = mc.rejected as f64 / 2000.0;
    assert!((frac - 0.048).abs() < 0.015, "rejected fraction {frac}");
    assert_eq!(mc.accepted + mc.rejected, 2000);
    assert!(
        mc.rejections[0].1.contains("requirement 'm_s"),
        "{:?}",
        mc.rejections
    );
    assert!(mc
        .estimate
        .mean
        .iter()
        .chain(&mc.estimate.sd)
        .all(|v| v.is_finite()));
}

/// The scenario's validation errors name the parameter and the value.
#[test]
fn scenario_errors_name_parameter_and_value() {
    let mut sc = Scenario::from_plan(MODEL.plan());
    let e = sc.set_random(&["m_x"]).expect_err("unknown").to_string();
    assert!(
        e.contains("'m_x'") && e.contains("did you mean 'm_s'"),
        "{e}"
    );
    let e = sc.set_sd("E", -1.0).expect_err("negative").to_string();
    assert!(e.contains("'E'") && e.contains("-1"), "{e}");
    let mut sc = Scenario::from_plan(MODEL.plan());
    sc.set_mean("zeta", 1.2).expect("any finite mean");
    let grid = Grid {
        x: 20.0,
        times: vec![1.0],
        modes: 2,
        road: vbi_core::analysis::Surface::Smooth,
        response: 0,
        step: None,
    };
    let e = first_order(&MODEL, &sc, &grid)
        .expect_err("zeta >= 1")
        .to_string();
    assert!(e.contains("zeta = 1.2"), "{e}");
}

/// Finite differences need a derivative order: the value order is rejected with a message that
/// says which orders to use.
#[test]
fn finite_differences_of_the_value_order_are_rejected() {
    let sc = Scenario::from_plan(MODEL.plan());
    let grid = Grid {
        x: 20.0,
        times: TABLE_TIMES.to_vec(),
        modes: 10,
        road: Default::default(),
        response: 0,
        step: None,
    };
    let err = finite_difference(&MODEL, &sc, &grid, Order::Value).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("Order::Value"), "{msg}");
    assert!(msg.contains("Order::Gradient"), "{msg}");
}
