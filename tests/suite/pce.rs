//! Polynomial chaos (`vbi_core::analysis::pce`): exact on polynomials and on a lognormal's
//! function; on the generated smooth-road kernels, the chaos mean and SD inside Monte Carlo's
//! 95% confidence intervals at the reported times (the paper's case, a random speed, span and
//! damping before and after the exit, a fixed rough road), with the model evaluations each
//! needed. The 100000-sample references are `#[ignore]`d (`cargo test --release --test suite pce:: --
//! --ignored`), their figures in docs/pce.md; CI runs the same checks against 4000 samples.

use vbi::models::{rough_road, smooth_road};
use vbi_core::analysis::pce::{self, Design, Germ, PceOptions, Sample};
use vbi_core::analysis::{monte_carlo, Grid, McEstimate, McOptions, Scenario, Surface};
use vbi_core::stats::Design as McDesign;
use vbi_core::Kernels;

type NoErr = std::convert::Infallible;

/// The gradient of a test function of three germs.
type Grad = fn(&[f64]) -> [f64; 3];

/// A polynomial of total degree 3 in three germs (two normal, one uniform).
fn poly(u: &[f64]) -> f64 {
    1.5 + 2.0 * u[0] - u[1] * u[2] + 0.5 * u[0] * u[0] * u[1] + 0.25 * u[2].powi(3) - u[1] * u[1]
}

fn dpoly(u: &[f64]) -> [f64; 3] {
    [
        2.0 + u[0] * u[1],
        -u[2] + 0.5 * u[0] * u[0] - 2.0 * u[1],
        -u[1] + 0.75 * u[2] * u[2],
    ]
}

fn sample_of(
    f: fn(&[f64]) -> f64,
    df: Option<Grad>,
) -> impl Fn(&[f64], bool) -> Result<Sample, NoErr> + Sync {
    move |u: &[f64], grad: bool| {
        let v = f(u);
        // two outputs: the function and twice it
        let g = (grad && df.is_some()).then(|| {
            let d = df.map(|df| df(u)).unwrap_or([0.0; 3]);
            d.iter().map(|db| vec![*db, 2.0 * db]).collect()
        });
        Ok((vec![v, 2.0 * v], g))
    }
}

/// The exact mean and variance of `poly` under u0, u1 ~ N(0,1), u2 ~ U(-1,1), by expanding it.
fn poly_moments() -> (f64, f64) {
    // E: 1.5 + 0.5 E[u0^2] E[u1] - E[u1^2] = 1.5 - 1 = 0.5; variance by a fine tensor rule
    let (xh, wh) = pce::quadrature::gauss_rule(Germ::Hermite, 8);
    let (xl, wl) = pce::quadrature::gauss_rule(Germ::Legendre, 8);
    let (mut m1, mut m2) = (0.0, 0.0);
    for (a, wa) in xh.iter().zip(&wh) {
        for (b, wb) in xh.iter().zip(&wh) {
            for (c, wc) in xl.iter().zip(&wl) {
                let v = poly(&[*a, *b, *c]);
                m1 += wa * wb * wc * v;
                m2 += wa * wb * wc * v * v;
            }
        }
    }
    assert!((m1 - 0.5).abs() < 1e-13);
    (m1, m2 - m1 * m1)
}

#[test]
fn a_polynomial_of_the_degree_is_reproduced_to_1e_12_by_every_design() {
    let germs = [Germ::Hermite, Germ::Hermite, Germ::Legendre];
    let (mean, var) = poly_moments();
    for (design, gradient) in [
        (Design::Smolyak, false),
        (Design::Lhs, false),
        (Design::Sobol, false),
        (Design::Sobol, true),
        (Design::Lhs, true),
    ] {
        let opts = PceOptions {
            degree: 3,
            design,
            gradient,
            ..PceOptions::default()
        };
        let f = sample_of(poly, Some(dpoly));
        let fit = pce::fit(&germs, &opts, &f)
            .expect("no error")
            .expect("fits");
        let c = &fit.chaos;
        let m = c.mean();
        let v = c.variance();
        assert!(
            (m[0] - mean).abs() < 1e-12,
            "{design:?} {gradient}: {} vs {mean}",
            m[0]
        );
        assert!(
            (v[0] - var).abs() < 1e-12 * var,
            "{design:?} {gradient}: {} vs {var}",
            v[0]
        );
        assert!((m[1] - 2.0 * mean).abs() < 1e-12);
        // and pointwise
        for u in [[0.3, -1.2, 0.7], [2.0, 0.5, -0.9]] {
            assert!((c.eval(&u)[0] - poly(&u)).abs() < 1e-11, "{design:?}");
        }
        if let Some(e) = fit.loo_error {
            assert!(
                e < 1e-20,
                "{design:?}: a polynomial in the basis has no LOO error: {e}"
            );
        }
    }
}

#[test]
fn a_degree_too_low_is_not_exact_and_its_loo_error_says_so() {
    let germs = [Germ::Hermite, Germ::Hermite, Germ::Legendre];
    let opts = PceOptions {
        degree: 2,
        design: Design::Sobol,
        ..PceOptions::default()
    };
    let fit = pce::fit(&germs, &opts, &sample_of(poly, None))
        .expect("no error")
        .expect("fits");
    assert!(
        fit.loo_error.is_some_and(|e| e > 1e-3),
        "{:?}",
        fit.loo_error
    );
}

#[test]
fn known_moments_of_a_lognormals_function() {
    // X lognormal (mean 2, COV 0.3) = exp(mu + s u); Y = X^2: E[Y] = exp(2 mu + 2 s^2),
    // Var[Y] = exp(4 mu + 4 s^2) (exp(4 s^2) - 1)
    let d = vbi_core::stats::Dist::LogNormal { mean: 2.0, sd: 0.6 };
    let (mu, s) = d.log_params().expect("lognormal");
    let mean = (2.0 * mu + 2.0 * s * s).exp();
    let var = (4.0 * mu + 4.0 * s * s).exp() * ((4.0 * s * s).exp() - 1.0);
    let f = move |u: &[f64], _: bool| -> Result<Sample, NoErr> {
        let x = d.from_standard_normal(u[0]);
        Ok((vec![x * x], None))
    };
    let opts = PceOptions {
        degree: 10,
        design: Design::Smolyak,
        ..PceOptions::default()
    };
    let fit = pce::fit(&[Germ::Hermite], &opts, &f)
        .expect("no error")
        .expect("fits");
    assert!((fit.chaos.mean()[0] - mean).abs() < 1e-10 * mean);
    assert!(
        (fit.chaos.variance()[0] - var).abs() < 1e-7 * var,
        "{} vs {var}",
        fit.chaos.variance()[0]
    );
    assert_eq!(fit.evaluations, 11);
}

#[test]
fn sobol_indices_of_the_ishigami_function() {
    // f = sin x1 + a sin^2 x2 + b x3^4 sin x1 on U(-pi, pi)^3, a = 7, b = 0.1
    let (a, b) = (7.0, 0.1);
    let pi = std::f64::consts::PI;
    let f = move |u: &[f64], _: bool| -> Result<Sample, NoErr> {
        let x: Vec<f64> = u.iter().map(|u| pi * u).collect();
        Ok((
            vec![x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()],
            None,
        ))
    };
    let v1 = 0.5 * (1.0 + b * pi.powi(4) / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = b * b * pi.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    let opts = PceOptions {
        degree: 12,
        level: Some(14),
        design: Design::Smolyak,
        ..PceOptions::default()
    };
    let fit = pce::fit(&[Germ::Legendre; 3], &opts, &f)
        .expect("no error")
        .expect("fits");
    let (first, total) = fit.chaos.sobol();
    let want_first = [v1 / v, v2 / v, 0.0];
    let want_total = [(v1 + v13) / v, v2 / v, v13 / v];
    for i in 0..3 {
        assert!(
            (first[0][i] - want_first[i]).abs() < 1e-3,
            "S{i}: {} vs {}",
            first[0][i],
            want_first[i]
        );
        assert!(
            (total[0][i] - want_total[i]).abs() < 1e-3,
            "T{i}: {} vs {}",
            total[0][i],
            want_total[i]
        );
    }
    assert!((fit.chaos.variance()[0] - v).abs() < 1e-3 * v);
}

/// The paper's scenario with `random` random at `cov`.
fn scenario(k: &dyn Kernels, random: &[&str], cov: f64) -> Scenario {
    let mut sc = Scenario::from_plan(k.plan());
    sc.set_random(random).expect("names");
    sc.set_cov_all(cov).expect("cov");
    sc
}

fn grid(times: &[f64], road: Surface) -> Grid {
    Grid {
        x: 20.0,
        times: times.to_vec(),
        modes: 10,
        road,
        response: 0,
        step: None,
    }
}

fn mc(k: &dyn Kernels, sc: &Scenario, g: &Grid, samples: usize) -> McEstimate {
    monte_carlo(
        k,
        sc,
        g,
        McOptions {
            samples,
            seed: 11,
            design: McDesign::Plain,
        },
        None,
    )
    .expect("monte carlo")
}

/// Asserts the chaos mean and SD inside Monte Carlo's 99.9% intervals at every time (the 95%
/// half-widths times 3.29 / 1.96: with 8 to 16 compared numbers per test a 95% interval would
/// miss one by chance in a third of the seeds), and returns the model evaluations the chaos
/// took. The 95% intervals of 100000 samples are the example's (docs/pce.md).
fn inside_ci(k: &dyn Kernels, sc: &Scenario, g: &Grid, opts: &PceOptions, samples: usize) -> usize {
    let c = pce::pce(k, sc, g, opts).expect("chaos");
    let m = mc(k, sc, g, samples);
    assert_inside(&c, &m, g, opts);
    c.evaluations
}

/// Whether the chaos `c` is inside Monte Carlo's 99.9% intervals at time index `i`.
fn is_inside(c: &pce::PceEstimate, m: &McEstimate, i: usize) -> bool {
    let widen = 3.290_527 / 1.959_964;
    let s = m.estimate.sd[i];
    let (lo, hi) = (
        s - widen * (s - m.sd_ci95[i].0),
        s + widen * (m.sd_ci95[i].1 - s),
    );
    (c.estimate.mean[i] - m.estimate.mean[i]).abs() <= widen * m.mean_ci95[i]
        && (lo..=hi).contains(&c.estimate.sd[i])
}

/// [`inside_ci`] with the chaos and Monte Carlo given.
fn assert_inside(c: &pce::PceEstimate, m: &McEstimate, g: &Grid, opts: &PceOptions) {
    let widen = 3.290_527 / 1.959_964;
    for (i, t) in g.times.iter().enumerate() {
        let (mean, sd) = (c.estimate.mean[i], c.estimate.sd[i]);
        let (mm, half) = (m.estimate.mean[i], widen * m.mean_ci95[i]);
        let s = m.estimate.sd[i];
        let (lo, hi) = (
            s - widen * (s - m.sd_ci95[i].0),
            s + widen * (m.sd_ci95[i].1 - s),
        );
        assert!(
            (mean - mm).abs() <= half,
            "t = {t}: chaos mean {mean:e} outside MC {mm:e} ± {half:e} ({opts:?})"
        );
        assert!(
            (lo..=hi).contains(&sd),
            "t = {t}: chaos SD {sd:e} outside MC [{lo:e}, {hi:e}] ({opts:?})"
        );
    }
}

const TENSOR: PceOptions = PceOptions {
    degree: pce::DEFAULT_DEGREE,
    design: Design::Tensor,
    gradient: false,
    level: None,
    points: None,
    q_norm: 1.0,
    seed: 2024,
};

/// At COV 0.1 the first mode's free vibration during the crossing has a phase that moves by
/// about 2 rad per SD of `E I / rho` at 4.4 s: a total-degree chaos (degree 3-6) or a sparse
/// grid truncates the high interactions of `E, I, rho` it needs and is 0.3-5% off; the tensor
/// design's grid (6 x 6 x 4 nodes in `I, E, rho`, 2 in each mass, in which `W` is linear)
/// resolves them. Inside Monte Carlo's intervals at every time, with its own error estimate
/// below the threshold; the default design's error estimate flags the times where it is off.
#[test]
fn the_tensor_design_puts_the_papers_case_at_cov_0_1_inside_monte_carlos_intervals() {
    let k = &smooth_road::MODEL;
    let g = grid(&TIMES, Surface::Smooth);
    let sc = scenario(k, &PAPER, 0.1);
    let c = pce::pce(k, &sc, &g, &TENSOR).expect("chaos");
    assert_eq!(c.counts, vec![6, 6, 4, 2, 2], "I, E, rho, m_s, m_u");
    assert_eq!(c.evaluations, 645, "6 * 6 * 4 * 2 * 2 nodes and the cuts");
    assert!(c.flagged.iter().all(|f| !f), "{:?}", c.error);
    let m = mc(k, &sc, &g, 10_000);
    assert_inside(&c, &m, &g, &TENSOR);
    // against a finer tensor rule (8 nodes in each of I, E, rho): within 1e-4
    let reference = tensor_sd(k, &sc, &g, &[8, 8, 8, 2, 2]);
    for (a, b) in c.estimate.sd.iter().zip(&reference) {
        assert!((a - b).abs() < 1e-4 * b, "{a} vs {b}");
    }
    // the default (Sobol, degree 3) is off by up to 0.5% there, and says so
    let d = pce::pce(k, &sc, &g, &PceOptions::default()).expect("chaos");
    let worst = d
        .estimate
        .sd
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).abs() / b)
        .fold(0.0f64, f64::max);
    assert!(worst > 3e-3, "{worst}");
    assert!(d.flagged.iter().any(|f| *f), "{:?}", d.error);
}

/// The SD at every time by a tensor Gauss-Hermite rule of `counts` nodes per random input.
fn tensor_sd(k: &dyn Kernels, sc: &Scenario, g: &Grid, counts: &[usize]) -> Vec<f64> {
    let grid = pce::quadrature::tensor(&vec![Germ::Hermite; counts.len()], counts);
    let (p, rnd, dists) = (sc.means(), sc.random_indices(), sc.random_dists());
    let nt = g.times.len();
    let (mut m1, mut m2) = (vec![0.0; nt], vec![0.0; nt]);
    for (u, w) in grid.nodes.iter().zip(&grid.weights) {
        let mut q = p.clone();
        for (a, &ia) in rnd.iter().enumerate() {
            q[ia] = dists[a].from_standard_normal(u[a]);
        }
        let h = vbi_core::evaluate(k, &g.request(&q))
            .expect("evaluates")
            .values();
        for t in 0..nt {
            m1[t] += w * h[t];
            m2[t] += w * h[t] * h[t];
        }
    }
    m1.iter()
        .zip(&m2)
        .map(|(a, b)| (b - a * a).sqrt())
        .collect()
}

/// A random speed, span and damping together (COV 0.05): after the exit the free vibration's
/// phase moves with `L / v`. The default chaos (Sobol, degree 3) is 19% off at 8.5 s and its
/// leave-one-out error there (about 3) flags it, with a warning; the tensor design (31 and 40
/// nodes in L and v; the damping's effect is below the tolerance) is inside Monte Carlo's
/// intervals at 1.6 and 8.5 s.
#[test]
fn random_speed_span_and_damping_together_the_tensor_design_or_a_flag() {
    let k = &smooth_road::MODEL;
    let mut sc = scenario(k, &["v", "L", "zeta"], 0.05);
    sc.set_mean("v", 5.0).expect("v");
    let g = grid(&[1.6, 8.5], Surface::Smooth);
    let m = mc(k, &sc, &g, 10_000);
    let c = pce::pce(k, &sc, &g, &TENSOR).expect("chaos");
    assert_inside(&c, &m, &g, &TENSOR);
    assert!(c.flagged.iter().all(|f| !f), "{:?}", c.error);
    assert!(c.evaluations < 3000, "{}", c.evaluations);
    let d = pce::pce(k, &sc, &g, &PceOptions::default()).expect("chaos");
    assert!(d.flagged[1] && !is_inside(&d, &m, 1), "{:?}", d.error);
    assert!(d
        .warning(&g.times, &[0, 1])
        .is_some_and(|w| w.contains("8.5 s")));
}

const PAPER: [&str; 5] = ["m_s", "m_u", "rho", "E", "I"];
const TIMES: [f64; 4] = [1.6, 2.8, 3.6, 4.4];

#[test]
fn the_papers_case_inside_monte_carlos_intervals() {
    let k = &smooth_road::MODEL;
    let g = grid(&TIMES, Surface::Smooth);
    for cov in [0.05, 0.1] {
        let sc = scenario(k, &PAPER, cov);
        let n = inside_ci(k, &sc, &g, &PceOptions::default(), 10_000);
        assert_eq!(n, 112, "twice the 56 terms of degree 3 in 5 inputs");
        let smolyak = PceOptions {
            design: Design::Smolyak,
            ..PceOptions::default()
        };
        if cov == 0.05 {
            assert_eq!(
                inside_ci(k, &sc, &g, &smolyak, 10_000),
                241,
                "level 3 in 5 inputs"
            );
        }
    }
}

#[test]
fn random_speed_span_and_damping_before_and_after_the_exit() {
    // after the exit (8 s) the free vibration's phase moves with v and L by about 2.4 rad per
    // SD: the response is far from a low-degree polynomial there, so degree 30 (41 nodes; for L
    // 25 nodes, the outermost of 41 would put L below x = 20)
    let k = &smooth_road::MODEL;
    for (name, degree, level) in [("v", 30, 40), ("L", 20, 24), ("zeta", 6, 6)] {
        let mut sc = scenario(k, &[name], 0.05);
        sc.set_mean("v", 5.0).expect("v");
        let g = grid(&[1.6, 8.5], Surface::Smooth);
        let opts = PceOptions {
            degree,
            level: Some(level),
            design: Design::Smolyak,
            ..PceOptions::default()
        };
        let n = inside_ci(k, &sc, &g, &opts, 10_000);
        assert_eq!(n, level as usize + 1, "{name}");
    }
}

#[test]
fn the_rough_road_with_random_parameters_inside_monte_carlos_intervals() {
    use vbi_core::road::{Profile, Psd, SynthesisOptions};
    let k = &rough_road::MODEL;
    let mut o = SynthesisOptions::for_span(40.0, 7);
    o.n_harmonics = 60;
    let road = Profile::synthesize(&Psd::paper(), &o).expect("road");
    let random = ["I", "E", "rho", "m_s", "m_u", "k_t", "C_t"];
    let sc = scenario(k, &random, 0.05);
    let g = grid(&TIMES, Surface::Fixed(road));
    let opts = PceOptions {
        degree: 3,
        design: Design::Smolyak,
        ..PceOptions::default()
    };
    let m = mc(k, &sc, &g, 10_000);
    let c = pce::pce(k, &sc, &g, &opts).expect("chaos");
    assert_inside(&c, &m, &g, &opts);
    assert_eq!(c.evaluations, 589, "level 3 in 7 inputs");
    // the tensor design: inside with 305 evaluations, not flagged (the Smolyak grid is 2% high
    // at 4.4 s against 100000 samples, docs/pce.md)
    let t = pce::pce(k, &sc, &g, &TENSOR).expect("chaos");
    assert_inside(&t, &m, &g, &TENSOR);
    assert_eq!(t.evaluations, 305);
    assert!(t.flagged.iter().all(|f| !f), "{:?}", t.error);
}

#[test]
fn gradient_enhanced_regression_needs_fewer_points() {
    // the paper's case at COV 0.05, degree 3 (56 terms), against a Smolyak projection of
    // degree 4: with gradients 28 points (6 rows each) are within 1%, as 84 value-only points
    // are, while 56 value-only points (as many as terms) are far off
    let k = &smooth_road::MODEL;
    let sc = scenario(k, &PAPER, 0.05);
    let g = grid(&TIMES, Surface::Smooth);
    let reference = pce::pce(
        k,
        &sc,
        &g,
        &PceOptions {
            degree: 4,
            design: Design::Smolyak,
            ..PceOptions::default()
        },
    )
    .expect("smolyak");
    let err = |points: usize, gradient: bool| {
        let o = PceOptions {
            design: Design::Sobol,
            points: Some(points),
            gradient,
            ..PceOptions::default()
        };
        let c = pce::pce(k, &sc, &g, &o).expect("chaos");
        assert_eq!(c.evaluations, points);
        c.estimate
            .sd
            .iter()
            .zip(&reference.estimate.sd)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / b))
    };
    let enhanced = err(28, true);
    let (few, enough) = (err(56, false), err(84, false));
    assert!(enhanced < 0.01 && enough < 0.01, "{enhanced} {enough}");
    assert!(few > 0.05, "{few}");
}

/// `vbi run --pce`: the chaos's degree, design and evaluations in the table, JSON and CSV; a
/// scenario file selects it; bad settings are errors naming the setting.
#[test]
fn vbi_run_reports_the_chaos_in_every_format() {
    use vbi::cli::run;
    use vbi::cli::{PceDesignArg, RunArgs};
    let args = RunArgs {
        times: Some(vec![1.6, 3.6]),
        samples: Some(300),
        pce: true,
        pce_degree: Some(2),
        pce_design: Some(PceDesignArg::Sobol),
        pce_gradient: true,
        ..RunArgs::default()
    };
    let r = run::compute(&args, false).expect("run");
    let c = r.pce.as_ref().expect("chaos");
    // 21 terms, 2 * 21 / (1 + 5) = 7 points with gradients
    assert_eq!((c.terms, c.evaluations), (21, 7));
    let table = run::render_table(&r, false);
    assert!(
        table.contains("polynomial chaos: degree 2, sobol design, gradient-enhanced, 7 model evaluations with gradients"),
        "{table}"
    );
    assert!(table.contains("chaos vs MC"), "{table}");
    assert!(
        table.contains("chaos Sobol indices, first / total"),
        "{table}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&run::to_json_with(&r, false).expect("json")).expect("parses");
    assert_eq!(json["pce"]["degree"], 2);
    assert_eq!(json["pce"]["design"], "sobol");
    assert_eq!(json["pce"]["evaluations"], 7);
    assert!(json["pce"]["wall_ms"].is_null());
    assert_eq!(json["pce"]["sobol_total"].as_array().map(Vec::len), Some(2));
    let csv = run::to_csv(&r);
    assert!(
        csv.lines()
            .next()
            .is_some_and(|h| h.ends_with(",mean_pce,sd_pce")),
        "{csv}"
    );
    // without --pce nothing changes: no key, no column
    let plain = run::compute(
        &RunArgs {
            times: Some(vec![1.6]),
            samples: Some(0),
            ..RunArgs::default()
        },
        false,
    )
    .expect("run");
    assert!(plain.pce.is_none());
    assert!(!run::to_csv(&plain).contains("pce"));
    assert!(!run::to_json(&plain).expect("json").contains("\"pce\""));

    // a scenario file selects it
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("pce_scenario");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("s.toml");
    std::fs::write(
        &file,
        "[run]\ntimes = [1.6]\nsamples = 0\npce-degree = 2\npce-design = \"lhs\"\n",
    )
    .expect("write");
    let r = run::compute(
        &RunArgs {
            scenario: Some(file.clone()),
            ..RunArgs::default()
        },
        false,
    )
    .expect("scenario run");
    let c = r.pce.as_ref().expect("chaos from the file");
    assert_eq!((c.options.design, c.evaluations), (Design::Lhs, 42));

    // bad settings
    std::fs::write(&file, "[run]\npce-design = \"grid\"\n").expect("write");
    let e = run::compute(
        &RunArgs {
            scenario: Some(file),
            ..RunArgs::default()
        },
        false,
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(
        e.contains(
            "pce-design must be \"smolyak\", \"lhs\", \"sobol\" or \"tensor\", got \"grid\""
        ),
        "{e}"
    );
    for (args, want) in [
        (
            RunArgs {
                pce_degree: Some(41),
                ..RunArgs::default()
            },
            "degree must be at most 40, got 41",
        ),
        (
            RunArgs {
                pce_gradient: true,
                pce_design: Some(PceDesignArg::Smolyak),
                ..RunArgs::default()
            },
            "gradient-enhanced chaos needs a regression design",
        ),
        (
            RunArgs {
                pce_degree: Some(30),
                ..RunArgs::default()
            },
            "use a lower degree (--pce-degree)",
        ),
    ] {
        let e = run::compute(&args, false)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn a_design_point_outside_the_model_skips_the_chaos_with_a_warning() {
    // COV 0.5 on E: the level-4 nodes at -2.9 sd give a negative E
    use vbi::cli::run;
    use vbi::cli::RunArgs;
    let r = run::compute(
        &RunArgs {
            times: Some(vec![1.6]),
            samples: Some(0),
            random: Some(vec!["E".into()]),
            cov: Some(0.5),
            pce_degree: Some(4),
            pce_design: Some(vbi::cli::PceDesignArg::Smolyak),
            ..RunArgs::default()
        },
        false,
    )
    .expect("run");
    assert!(r.pce.is_none());
    assert!(
        r.warnings
            .iter()
            .any(|w| w.message.contains("polynomial chaos skipped") && w.message.contains("E = -")),
        "{:?}",
        r.warnings
    );
}

/// `vbi paper`'s section on the accuracy claim: every case, first order / second order / chaos
/// / Monte Carlo, flags; the chaos beats first order where the paper's claim fails.
#[test]
fn vbi_paper_checks_the_accuracy_claim() {
    use vbi::cli::paper::{self, PaperOptions};
    use vbi::cli::{paper_pce, Builtin, Model};
    use vbi_core::analysis::{RoadKind, Vehicle};
    let rep = paper::compute(
        &Model::Builtin(Builtin::of(Vehicle::MovingForce, RoadKind::Smooth)),
        PaperOptions {
            samples: 2000,
            seed: 5,
            modes: 10,
            figures: false,
            rough: None,
            coupled: None,
        },
        false,
    )
    .expect("paper");
    assert_eq!(rep.chaos.len(), rep.results.len());
    let s = paper_pce::render(&rep, &rep.chaos);
    assert!(s.contains("## The paper's accuracy claim, checked"), "{s}");
    assert!(
        s.contains("| Table 9 (COV(all) = 0.1, v = 5 m/s) | first order |"),
        "{s}"
    );
    assert_eq!(s.matches("| chaos |").count(), rep.results.len(), "{s}");
    // at COV 0.1, 3.6 s (Table 9) first order is flagged and far off; the chaos is close
    let t9 = rep
        .results
        .iter()
        .position(|r| r.case.id == "table9")
        .expect("table 9");
    let (r, c) = (&rep.results[t9], &rep.chaos[t9]);
    let i = r.table_idx[2];
    let mc = r.mc.estimate.sd[i];
    assert!((r.first.sd[i] - mc).abs() / mc > 0.1);
    assert!((c.chaos.estimate.sd[i] - mc).abs() / mc < 0.05);
    assert!(c
        .reliability
        .first_order
        .as_ref()
        .is_some_and(|v| v.flagged[i]));
}

/// `vbi run`: a flagged chaos has a `!` on its SD, a legend line, a warning and the JSON's
/// `pce.flagged`; `--pce-design tensor` names its nodes.
#[test]
fn vbi_run_flags_an_unreliable_chaos_and_runs_the_tensor_design() {
    use vbi::cli::run;
    use vbi::cli::{PceDesignArg, RunArgs};
    let args = |design| RunArgs {
        times: Some(vec![1.6, 8.5]),
        samples: Some(0),
        random: Some(vec!["v".into(), "L".into(), "zeta".into()]),
        pce: true,
        pce_design: design,
        ..RunArgs::default()
    };
    let r = run::compute(&args(None), false).expect("run");
    let table = run::render_table(&r, false);
    assert!(
        table.contains("! on the chaos: its own error estimate"),
        "{table}"
    );
    assert!(
        r.warnings.iter().any(|w| w
            .message
            .contains("polynomial chaos is flagged as unreliable at t =")
            && w.message.contains("8.5 s (")),
        "{:?}",
        r.warnings
    );
    let json: serde_json::Value =
        serde_json::from_str(&run::to_json_with(&r, false).expect("json")).expect("parses");
    assert_eq!(json["pce"]["flagged"][1], true);
    assert!(json["pce"]["error"][1].as_f64().is_some_and(|e| e > 1.0));
    let r = run::compute(&args(Some(PceDesignArg::Tensor)), false).expect("run");
    let table = run::render_table(&r, false);
    assert!(
        table.contains("polynomial chaos: tensor design, Gauss nodes per random parameter"),
        "{table}"
    );
    assert!(!table.contains("! on the chaos"), "{table}");
    assert!(!r
        .warnings
        .iter()
        .any(|w| w.message.contains("polynomial chaos")));
}

/// The tensor design's counts follow each input's need: 2 nodes for a linear input, 1 for one
/// without effect, enough for `cos(2 u)` to reach the tolerance; the moments are then exact to
/// it, interactions included (a product of the inputs' functions).
#[test]
fn the_tensor_design_takes_the_nodes_each_input_needs() {
    let f = |u: &[f64], _: bool| -> Result<Sample, NoErr> {
        Ok((
            vec![3.0 * u[0] + (2.0 * u[1]).cos() * (1.0 + 0.5 * u[0])],
            None,
        ))
    };
    let fit = pce::fit(&[Germ::Hermite; 3], &TENSOR, &f)
        .expect("no error")
        .expect("fits");
    assert_eq!(fit.counts[0], 2, "{:?}", fit.counts);
    assert_eq!(fit.counts[2], 1, "{:?}", fit.counts);
    assert!(fit.counts[1] > 6, "{:?}", fit.counts);
    // E[cos 2u] = e^-2, E[cos^2 2u] = (1 + e^-8) / 2; W = 3 a + c (1 + a/2), a, c independent
    let (ec, ec2) = ((-2.0f64).exp(), 0.5 * (1.0 + (-8.0f64).exp()));
    let mean = ec;
    let var = 9.0 + ec2 * 1.25 + 3.0 * ec - mean * mean;
    let (m, v) = (fit.chaos.mean()[0], fit.chaos.variance()[0]);
    assert!((m - mean).abs() < 1e-3 * var.sqrt(), "{m} vs {mean}");
    assert!((v - var).abs() < 2e-3 * var, "{v} vs {var}");
    let e = fit.error.expect("an estimate")[0];
    assert!(e < pce::TENSOR_TOLERANCE * 3.0, "{e}");
    let terms: usize = fit.counts.iter().product();
    assert_eq!(fit.chaos.indices.len(), terms);
}
