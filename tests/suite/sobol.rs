//! Sobol indices (vbi-core/src/analysis/sobol.rs, docs/sobol.md): the estimators on models with
//! known indices, the bootstrap's coverage, and the bridge.

use std::f64::consts::PI;

use vbi::models::smooth_road::MODEL;
use vbi_core::analysis::sobol::{saltelli, SobolIndices, SobolOptions};
use vbi_core::analysis::{StudyReport, StudySpec};
use vbi_core::Engine;

const A: f64 = 7.0;
const B: f64 = 0.1;

/// The Ishigami function of three inputs uniform on `(-pi, pi)`, from uniforms on `(0, 1)`.
fn ishigami(u: &[f64]) -> f64 {
    let x = |i: usize| PI * (2.0 * u[i] - 1.0);
    let s1 = x(0).sin();
    s1 + A * x(1).sin().powi(2) + B * x(2).powi(4) * s1
}

/// Its analytic first-order and total indices.
fn ishigami_truth() -> ([f64; 3], [f64; 3]) {
    let pi4 = PI.powi(4);
    let v1 = 0.5 * (1.0 + B * pi4 / 5.0).powi(2);
    let v2 = A * A / 8.0;
    let v13 = B * B * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
}

fn run_ishigami(n: usize, seed: u64, bootstrap: usize) -> SobolIndices {
    let names = ["x1", "x2", "x3"].map(String::from).to_vec();
    let options = SobolOptions {
        base_samples: n,
        seed,
        bootstrap,
    };
    saltelli(
        names,
        1,
        options,
        &[0],
        || (),
        |_, u, out| {
            out[0] = ishigami(u);
            Ok(())
        },
        None,
    )
    .expect("runs")
}

#[test]
fn the_estimators_recover_the_ishigami_indices_to_1e_3() {
    // 2^23 rows (4.2e7 evaluations): the estimators' standard errors are about 3e-4 here
    let (s, st) = ishigami_truth();
    let r = run_ishigami(1 << 23, 1, 0);
    for i in 0..3 {
        assert!(
            (r.first[0][i] - s[i]).abs() < 1e-3,
            "S_{}: {} against {}",
            i + 1,
            r.first[0][i],
            s[i]
        );
        assert!(
            (r.total[0][i] - st[i]).abs() < 1e-3,
            "S_T{}: {} against {}",
            i + 1,
            r.total[0][i],
            st[i]
        );
    }
    assert_eq!(r.evaluations, 5 * (1 << 23) + 1);
    // the variance, V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2
    let v = A * A / 8.0 + B * PI.powi(4) / 5.0 + B * B * PI.powi(8) / 18.0 + 0.5;
    assert!((r.variance[0] / v - 1.0).abs() < 2e-3, "{}", r.variance[0]);
}

#[test]
fn the_bootstrap_intervals_cover_the_ishigami_indices_at_about_the_nominal_rate() {
    let (s, st) = ishigami_truth();
    let (mut covered, mut total) = (0usize, 0usize);
    for seed in 0..60 {
        let r = run_ishigami(1000, 1000 + seed, 200);
        for i in 0..3 {
            for (ci, truth) in [(r.first_ci95[0][i], s[i]), (r.total_ci95[0][i], st[i])] {
                total += 1;
                if ci.0 <= truth && truth <= ci.1 {
                    covered += 1;
                }
            }
        }
    }
    // 360 intervals: at a true rate of 95% the share has an SD of 1.1%
    let rate = covered as f64 / total as f64;
    eprintln!("bootstrap coverage on Ishigami: {rate} ({covered} of {total})");
    assert!(
        (0.90..=0.99).contains(&rate),
        "coverage {rate} ({covered} of {total})"
    );
}

/// A response linear in three normal parameters.
const LINEAR: &str = "model linear
param a = 2 [m] sd 0.3   # first
param b = 1 [m] sd 0.5   # second
param c = 3 [m] sd 0.2   # third
input x [m]
input t [s]
index j
response W = sum(j, (a + 2*b - 3*c) * sin(j*pi*x/4) / j^2 * integral(tau, 0, t, exp(-tau)))
";

fn study(model: &dyn vbi_core::Kernels, spec: StudySpec) -> StudyReport {
    spec.resolve(model)
        .expect("resolves")
        .run(None)
        .expect("runs")
}

#[test]
fn on_a_linear_model_the_indices_are_the_normalised_squared_importance_factors() {
    let e = Engine::from_source(LINEAR, "linear.vbi").expect("model compiles");
    let r = study(
        &e,
        StudySpec {
            x: Some(1.0),
            times: Some(vec![0.5, 2.0]),
            samples: Some(0),
            sobol: Some(20_000),
            ..StudySpec::default()
        },
    );
    let s = r.sobol.as_ref().expect("Sobol indices");
    assert_eq!(s.inputs, ["a", "b", "c"]);
    let c = s.comparison.as_ref().expect("independent inputs: compared");
    // shares of the variance (0.3^2, (2 * 0.5)^2, (3 * 0.2)^2) / 1.45
    let truth = [0.09 / 1.45, 1.0 / 1.45, 0.36 / 1.45];
    for t in 0..2 {
        let k = s.ci_at(t).expect("table times have intervals");
        for (i, &truth) in truth.iter().enumerate() {
            assert!((c.importance[t][i] - truth).abs() < 1e-12);
            let (lo, hi) = s.first_ci95[k][i];
            assert!(lo <= truth && truth <= hi, "S_{i} [{lo}, {hi}]");
            assert!((s.first[t][i] - truth).abs() < 0.02, "{:?}", s.first[t]);
            // an additive model's total index is its first-order one
            assert!((s.total[t][i] - truth).abs() < 0.01, "{:?}", s.total[t]);
            assert!(!c.nonlinear[k][i]);
        }
        assert!(!c.interactions[k]);
    }
}

#[test]
fn correlated_inputs_give_the_ordered_indices() {
    // W = (a + 2b - 3c) h with r(a, b) = 0.6: b's part independent of a carries
    // 4 sd_b^2 (1 - r^2) of the variance, a with what it moves through b the rest of a and b
    let e = Engine::from_source(LINEAR, "linear.vbi").expect("model compiles");
    let mut spec = StudySpec {
        x: Some(1.0),
        times: Some(vec![2.0]),
        samples: Some(0),
        sobol: Some(20_000),
        ..StudySpec::default()
    };
    spec.scenario
        .correlation
        .push(toml::from_str("between = [\"a\", \"b\"]\nr = 0.6").expect("a correlation entry"));
    let r = study(&e, spec);
    let s = r.sobol.as_ref().expect("Sobol indices");
    assert!(s.correlated && s.comparison.is_none());
    let (sa, sb, sc) = (0.3, 1.0, 0.6);
    let var_ab = sa * sa + sb * sb + 2.0 * 0.6 * sa * sb;
    let v = var_ab + sc * sc;
    let b_own = sb * sb * (1.0 - 0.36);
    let truth = [(var_ab - b_own) / v, b_own / v, sc * sc / v];
    for (i, t) in truth.iter().enumerate() {
        let (lo, hi) = s.first_ci95[0][i];
        assert!(lo <= *t && *t <= hi, "input {i}: {t} outside [{lo}, {hi}]");
        assert!((s.total[0][i] - t).abs() < 0.01, "{:?}", s.total[0]);
    }
}

#[test]
fn on_the_paper_case_the_indices_are_consistent_with_monte_carlo_and_first_order() {
    let r = study(
        &MODEL,
        StudySpec {
            times: Some(vec![1.6, 2.8, 3.6, 4.4]),
            samples: Some(20_000),
            sobol: Some(4000),
            ..StudySpec::default()
        },
    );
    let s = r.sobol.as_ref().expect("Sobol indices");
    let mc = r.mc.as_ref().expect("Monte Carlo");
    assert_eq!(s.inputs, ["I", "E", "rho", "m_s", "m_u"]);
    assert_eq!(s.evaluations, 4000 * 7 + 1);
    for t in 0..4 {
        let k = s.ci_at(t).expect("interval");
        // the SD of the design's 8000 outputs against Monte Carlo's (CIs about 2% and 1.5%)
        let sd = s.variance[t].sqrt();
        assert!((sd / mc.estimate.sd[t] - 1.0).abs() < 0.05, "t {t}: {sd}");
        assert!((s.mean[t] / mc.estimate.mean[t] - 1.0).abs() < 0.01);
        // S_i <= S_Ti (within their intervals), and nearly additive: the sum of the
        // first-order indices near 1, the totals add up to at least about 1
        for i in 0..5 {
            assert!(
                s.first_ci95[k][i].0 <= s.total_ci95[k][i].1,
                "t {t} input {i}"
            );
        }
        let (lo, hi) = s.sum_first_ci95[k];
        assert!(lo < 1.0 && hi > 0.97, "t {t}: sum of S_i in [{lo}, {hi}]");
        let total: f64 = s.total[t].iter().sum();
        assert!(total > 0.97 && total < 1.1, "t {t}: sum of S_Ti {total}");
        // E and I enter as E I only: the same indices, within the intervals
        assert!(s.first_ci95[k][0].0 <= s.first_ci95[k][1].1);
        assert!(s.first_ci95[k][1].0 <= s.first_ci95[k][0].1);
        assert!(!s.comparison.as_ref().expect("compared").interactions[k]);
    }
}

#[test]
fn after_the_exit_a_random_speed_and_span_interact_and_first_order_misses_it() {
    let r = study(
        &MODEL,
        StudySpec {
            random: Some(vec!["v".into(), "L".into(), "zeta".into()]),
            times: Some(vec![1.6, 8.5]),
            samples: Some(10_000),
            sobol: Some(4000),
            ..StudySpec::default()
        },
    );
    let s = r.sobol.as_ref().expect("Sobol indices");
    let c = s.comparison.as_ref().expect("compared");
    let mc = r.mc.as_ref().expect("Monte Carlo");
    let (v, l, zeta) = (2, 0, 1);
    assert_eq!(s.inputs, ["L", "zeta", "v"]);
    for t in 0..2 {
        let sd = s.variance[t].sqrt();
        assert!((sd / mc.estimate.sd[t] - 1.0).abs() < 0.06, "t {t}: {sd}");
    }
    // at 8.5 s the free vibration's phase is set by the exit time L/v: half of the variance is
    // in the interaction of L and v
    let k = s.ci_at(1).expect("interval");
    assert!(c.interactions[k], "{:?}", s.sum_first_ci95[k]);
    assert!(s.sum_first_ci95[k].1 < 0.8, "{:?}", s.sum_first_ci95[k]);
    for i in [v, l] {
        assert!(
            s.total_ci95[k][i].0 > s.first_ci95[k][i].1 + 0.2,
            "input {i}"
        );
        assert!(c.nonlinear[k][i], "input {i}");
    }
    // damping does not matter at either time
    assert!(s.total[1][zeta] < 0.01 && c.importance[1][zeta] < 0.01);
    // before the exit: no interaction flagged, but the response is not linear in L
    let k0 = s.ci_at(0).expect("interval");
    assert!(!c.interactions[k0]);
    assert!(c.nonlinear[k0][l]);
}

#[test]
fn the_road_phases_are_one_group() {
    let r = study(
        &vbi::models::rough_road::MODEL,
        StudySpec {
            random: Some(vec!["m_s".into(), "E".into()]),
            times: Some(vec![2.0, 4.0]),
            samples: Some(0),
            sobol: Some(300),
            road: vbi_core::analysis::RoadFlags {
                kind: Some(vbi_core::analysis::RoadKind::Rough),
                harmonics: Some(40),
                ..Default::default()
            },
            ..StudySpec::default()
        },
    );
    let s = r.sobol.as_ref().expect("Sobol indices");
    assert_eq!(s.inputs, ["E", "m_s", "road"]);
    let c = s.comparison.as_ref().expect("compared");
    let parts = r.first.parts.as_ref().expect("random phases");
    for t in 0..2 {
        let phase_share = parts.phase[t].powi(2) / r.first.sd[t].powi(2);
        assert!((c.importance[t][2] - phase_share).abs() < 1e-12);
        // most of the variance is the road's on the paper's roughness
        assert!(s.total[t][2] > 0.5, "{:?}", s.total[t]);
    }
}

/// `vbi run ARGS` in `dir`.
fn vbi(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("vbi runs")
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-sobol-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn vbi_run_sobol_writes_the_block_the_json_key_the_csv_and_the_plot() {
    let dir = temp_dir("cli");
    let args = [
        "run",
        "--random",
        "v,L",
        "--times",
        "1.6,8.5",
        "--samples",
        "0",
        "--sobol",
        "300",
        "--no-timings",
    ];
    let out = vbi(&args, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("Sobol indices by Monte Carlo: N = 300 base samples, 1201 evaluations"));
    assert!(table.contains("sum of Sobol first"));
    assert!(table.contains("interactions at 8.5 s"), "{table}");
    let files = std::fs::read_dir(dir.join("vbi-out"))
        .expect("output folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().to_string())
        .collect::<Vec<_>>();
    for f in ["sobol.csv", "sobol.png", "sobol.svg"] {
        assert!(files.iter().any(|g| g == f), "{f} in {files:?}");
    }
    let csv = std::fs::read_to_string(dir.join("vbi-out/sobol.csv")).expect("sobol.csv");
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(
        head[..4],
        ["t", "importance_L", "first_L", "first_L_ci95_low"]
    );
    assert_eq!(head.last(), Some(&"interactions"));
    let last: Vec<&str> = lines.last().expect("a row").split(',').collect();
    assert_eq!(last.len(), head.len());
    assert_eq!(last[0], "8.5");
    assert_eq!(last.last(), Some(&"1"), "interactions at 8.5 s");

    let json = vbi(&[&args[..], &["--format", "json"]].concat(), &dir);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    assert_eq!(v["sobol"]["inputs"], serde_json::json!(["L", "v"]));
    assert_eq!(v["sobol"]["evaluations"], 1201);
    assert_eq!(v["sobol"]["comparison"]["interactions"][1], true);
    // the same seed, the same numbers; without --sobol no key
    let again = vbi(&[&args[..], &["--format", "json"]].concat(), &dir);
    assert_eq!(json.stdout, again.stdout);
    let plain = vbi(&[&args[..7], &["--no-timings"]].concat(), &dir);
    assert!(!String::from_utf8_lossy(&plain.stdout).contains("Sobol"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_scenario_file_selects_sobol_and_bad_settings_are_named() {
    let dir = temp_dir("scenario");
    std::fs::write(
        dir.join("s.toml"),
        "random = [\"m_s\"]\n[run]\ntimes = [1.6]\nsamples = 0\nsobol = 100\n",
    )
    .expect("write");
    let out = vbi(&["run", "--scenario", "s.toml", "--format", "json"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["sobol"]["options"]["base_samples"], 100);
    // the option overrides the file; 0 turns it off
    let out = vbi(
        &[
            "run",
            "--scenario",
            "s.toml",
            "--sobol",
            "0",
            "--format",
            "json",
        ],
        &dir,
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert!(v.get("sobol").is_none());
    let bad = vbi(&["run", "--scenario", "s.toml", "--sobol", "1"], &dir);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--sobol 1: Sobol indices need at least 2 base samples"),
        "{err}"
    );
    let none = vbi(
        &["run", "--random", "none", "--times", "1", "--sobol", "10"],
        &dir,
    );
    assert_eq!(none.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&none.stderr).contains("at least one random parameter"));
    std::fs::write(dir.join("t.toml"), "[run]\nsobol = 1\n").expect("write");
    let file = vbi(&["run", "--scenario", "t.toml"], &dir);
    assert!(String::from_utf8_lossy(&file.stderr).contains("[run] sobol = 1"));
    let neg = vbi(&["run", "--sobol", "-5"], &dir);
    assert_eq!(neg.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// With `--pce` beside `--sobol` the table shows the chaos's indices (from its coefficients)
/// under the Monte Carlo ones, and on the paper's nearly additive case they agree with them.
#[test]
fn the_chaos_indices_stand_beside_the_monte_carlo_ones_and_agree() {
    let dir = temp_dir("chaos");
    let args = [
        "run",
        "--random",
        "m_s,E",
        "--times",
        "3.6",
        "--samples",
        "0",
        "--sobol",
        "2000",
        "--pce",
        "--no-timings",
    ];
    let out = vbi(&args, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("chaos first") && table.contains("chaos total"),
        "{table}"
    );
    let json = vbi(&[&args[..], &["--format", "json"]].concat(), &dir);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    for (mc, pce) in [("first", "sobol_first"), ("total", "sobol_total")] {
        for a in 0..2 {
            let (m, c) = (&v["sobol"][mc][0][a], &v["pce"][pce][0][a]);
            let (m, c) = (m.as_f64().expect("a number"), c.as_f64().expect("a number"));
            assert!(
                (m - c).abs() < 0.03,
                "{mc} index of input {a}: MC {m}, chaos {c}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
