//! End-to-end: the built `vbi` binary, as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vbi(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the vbi binary runs")
}

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli_run_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The README's first command, `vbi run` (with `--samples 2000`: 10000 Monte Carlo samples of
/// the 801-point history take too long in an unoptimised test build).
#[test]
fn readme_first_command_writes_parsable_output() {
    let dir = scratch("readme");
    let o = vbi(&["run", "--samples", "2000"], &dir);
    assert!(o.status.success(), "vbi run failed: {}", stderr(&o));
    assert!(o.stderr.is_empty(), "stderr not silent: {}", stderr(&o));
    let stdout = String::from_utf8(o.stdout).expect("utf-8");
    assert!(stdout.contains("mean of W [m]") && stdout.contains("SD of W [m]"));
    assert!(stdout.contains("t = 1.6 s"));
    let out = dir.join("vbi-out");

    let csv = std::fs::read_to_string(out.join("history.csv")).expect("history.csv");
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(head[0], "t");
    assert!(head.contains(&"sd_mc") && head.contains(&"sd_first_order_m_s"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().expect("numeric cell"))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 801);
    assert!(rows.iter().all(|r| r.len() == head.len()));
    assert_eq!(rows[800][0], 8.0);

    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("valid JSON");
    for key in ["t", "x", "v", "modes", "sd_by_parameter", "mc", "timing_ms"] {
        assert!(json.get(key).is_some(), "missing key {key}");
    }
    for m in ["first_order", "second_order", "mc"] {
        assert_eq!(json["mean"][m].as_array().map(Vec::len), Some(801));
        assert_eq!(json["sd"][m].as_array().map(Vec::len), Some(801));
    }
    assert_eq!(json["mc"]["samples"], 2000);
    assert_eq!(json["mc"]["rejected"], 0);
    assert_eq!(
        json["sd_by_parameter"].as_object().map(|o| o.len()),
        Some(5)
    );

    for f in ["moments", "sd_by_parameter"] {
        let png = std::fs::read(out.join(format!("{f}.png"))).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).expect("svg");
        assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"));
    }
    // no temporary files left behind
    for e in std::fs::read_dir(&out).expect("listing") {
        let name = e.expect("entry").file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "temporary file left: {name}");
    }
}

#[test]
fn json_and_csv_on_stdout() {
    let dir = scratch("formats");
    let args = [
        "run",
        "--times",
        "1.6,9.5",
        "--samples",
        "200",
        "--random",
        "m_s,E,L",
        "--cov",
        "0.02",
        "--format",
        "json",
    ];
    let o = vbi(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    assert_eq!(json["t"], serde_json::json!([1.6, 9.5]));
    assert_eq!(json["x"], 20.0);
    assert_eq!(json["v"], 5.0);
    assert_eq!(json["modes"], 10);
    let by = json["sd_by_parameter"].as_object().expect("object");
    assert_eq!(by.keys().collect::<Vec<_>>(), ["E", "L", "m_s"]);
    assert_eq!(json["mc"]["sd_ci95"].as_array().map(Vec::len), Some(2));
    assert!(json["timing_ms"]["mc"].as_f64().is_some());

    let mut csv_args = args.to_vec();
    csv_args.pop();
    csv_args.push("csv");
    let o = vbi(&csv_args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = String::from_utf8(o.stdout).expect("utf-8");
    assert_eq!(csv.lines().count(), 3);
    assert!(csv.starts_with("t,mean_first_order,"));
}

#[test]
fn samples_zero_skips_monte_carlo() {
    let dir = scratch("nomc");
    let o = vbi(
        &["run", "--samples", "0", "--format", "json", "--dt", "0.5"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert!(json["mc"].is_null());
    assert!(json["mean"]["mc"].is_null());
    assert_eq!(json["t"].as_array().map(Vec::len), Some(17 + 4));
}

/// Bad input: exit code 2, a message naming the offending value, and no output folder.
#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = scratch("bad");
    std::fs::write(dir.join("zeta.toml"), "[param.zeta]\nmean = 1.2\n").expect("write");
    std::fs::write(dir.join("typo.toml"), "[param.zeta]\nmaen = 0.1\n").expect("write");
    std::fs::write(dir.join("neg.toml"), "[param.E]\ncov = -0.2\n").expect("write");
    let cases: [(&[&str], &[&str]); 8] = [
        (&["--cov", "-0.05"], &["-0.05", "COV"]),
        (&["--random", "m_x"], &["'m_x'", "did you mean 'm_s'"]),
        (&["--scenario", "zeta.toml"], &["requirement", "zeta = 1.2"]),
        (&["--x", "50"], &["requirement", "x = 50"]),
        (&["--x", "-1"], &["requirement", "x = -1"]),
        (&["--scenario", "typo.toml"], &["maen"]),
        (&["--scenario", "neg.toml"], &["'E'", "-0.2"]),
        (&["--scenario", "missing.toml"], &["missing.toml"]),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["run", "--out", "out", "--samples", "10"];
        args.extend_from_slice(extra);
        let o = vbi(&args, &dir);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{extra:?}: message lacks {n:?}: {err}");
        }
        assert!(o.stdout.is_empty(), "{extra:?}: stdout not empty");
        assert!(!dir.join("out").exists(), "{extra:?}: output written");
    }
}

#[test]
fn derive_and_check() {
    let dir = scratch("tools");
    let o = vbi(&["derive"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).expect("utf-8");
    assert!(text.contains("dW/dm_s"), "{text}");
    let o = vbi(&["derive", "--latex"], &dir);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("\\begin{aligned}"));
    let o = vbi(&["check", "--modes", "4"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).expect("utf-8");
    for p in ["dW/dL", "dW/dzeta", "dW/dv", "all 8 derivatives agree"] {
        assert!(text.contains(p), "{p} missing: {text}");
    }
}

#[test]
fn runtime_model_file_gives_the_same_numbers() {
    let dir = scratch("model");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("model/smooth_road.vbi");
    let base = ["run", "--times", "2.8", "--samples", "0", "--format", "csv"];
    let o1 = vbi(&base, &dir);
    let mut args = base.to_vec();
    let m = model.to_string_lossy().into_owned();
    args.extend(["--model", m.as_str()]);
    let o2 = vbi(&args, &dir);
    assert!(
        o1.status.success() && o2.status.success(),
        "{}",
        stderr(&o2)
    );
    let parse = |o: &Output| -> Vec<f64> {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .nth(1)
            .expect("row")
            .split(',')
            .filter(|c| !c.is_empty())
            .map(|c| c.parse().expect("number"))
            .collect()
    };
    let (a, b) = (parse(&o1), parse(&o2));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-9 * x.abs().max(y.abs()), "{x} vs {y}");
    }
}

#[test]
fn audit_reports_verdicts_as_json_and_markdown() {
    let dir = scratch("audit");
    let root = env!("CARGO_MANIFEST_DIR");
    let formulas = format!("{root}/model/paper_formulas.vbf");
    let tables = format!("{root}/model/paper_tables.toml");
    let out = dir.join("audit.md");
    let o = vbi(
        &[
            "audit",
            "--formulas",
            &formulas,
            "--tables",
            &tables,
            "--times",
            "1.6,4.4",
            "--points",
            "1",
            "--format",
            "json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let formulas_out = v["formulas"].as_array().expect("formulas array");
    let verdict = |label: &str| {
        formulas_out
            .iter()
            .find(|f| f["equation"] == label)
            .map(|f| f["verdict"].as_str().unwrap_or("").to_string())
    };
    assert_eq!(verdict("eq25").as_deref(), Some("differs"));
    assert!(formulas_out
        .iter()
        .any(|f| f["source"] == "hand" && f["verdict"] == "agrees"));
    assert!(v["tables"].as_array().is_some_and(|t| !t.is_empty()));
    let o = vbi(
        &[
            "audit",
            "--formulas",
            &formulas,
            "--tables",
            &tables,
            "--times",
            "1.6",
            "--points",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&out).unwrap().contains("| eq25 |"));
    // a formulas file that does not exist: exit 2, nothing written
    let missing = dir.join("nope.vbf");
    let o = vbi(
        &[
            "audit",
            "--formulas",
            missing.to_str().unwrap(),
            "--out",
            dir.join("x.md").to_str().unwrap(),
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!dir.join("x.md").exists());
}

fn json_of(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Tiny settings for the rough road: 16 harmonics, 3 modes, a 0.1 s grid.
const TINY: [&str; 6] = ["--harmonics", "16", "--modes", "3", "--dt", "0.1"];

/// `--road rough` with random phases: the files, the road object, the variance parts, and the
/// numbers against the smooth road and against Monte Carlo.
#[test]
fn rough_road_random_phases_end_to_end() {
    let dir = scratch("rough_random");
    let mut args = vec![
        "run",
        "--road",
        "rough",
        "--samples",
        "400",
        "--sensitivity",
    ];
    args.extend(TINY);
    let o = vbi(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8(o.stdout).expect("utf-8");
    for needle in [
        "rough road: A_r = 2.000e-6 m^3/rad (the paper's), 16 harmonics",
        "random phases",
        "part: road phases",
        "part: parameters",
        "part: sensitivity",
        "not available with random phases",
    ] {
        assert!(table.contains(needle), "table lacks {needle:?}:\n{table}");
    }
    assert!(!table.contains("second order vs MC"), "{table}");
    let out = dir.join("vbi-out");
    for f in [
        "history.csv",
        "summary.json",
        "table.txt",
        "moments.png",
        "moments.svg",
        "sd_by_parameter.png",
        "sd_by_parameter.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("valid JSON");
    let road = &json["road"];
    assert_eq!(road["kind"], "rough");
    assert_eq!(road["a_r"], 2e-6);
    assert_eq!(road["harmonics"], 16);
    assert_eq!(road["phases"], "random");
    assert!(road["seed"].is_null() && road["class"].is_null());
    assert_eq!(json["model"], "rough_road");
    assert!(json["mean"]["second_order"].is_null() && json["sd"]["fd_first_order"].is_null());
    assert_eq!(
        json["sd_by_parameter"].as_object().map(|o| o.len()),
        Some(7)
    );
    let (mean, sd) = (
        floats(&json["mean"]["first_order"]),
        floats(&json["sd"]["first_order"]),
    );
    let parts = &json["sd_parts"];
    let (ph, pa, se) = (
        floats(&parts["phase"]),
        floats(&parts["parameters"]),
        floats(&parts["sensitivity"]),
    );
    for i in 0..sd.len() {
        let total = (ph[i].powi(2) + pa[i].powi(2) + se[i].powi(2)).sqrt();
        assert!(
            (total - sd[i]).abs() <= 1e-12 + 1e-9 * sd[i],
            "t[{i}]: {total} vs {}",
            sd[i]
        );
    }
    // Monte Carlo over parameters and phases within a few CIs of first order (t > 0)
    let (mc_mean, mc_ci) = (
        floats(&json["mean"]["mc"]),
        floats(&json["mc"]["mean_ci95"]),
    );
    let mc_sd = floats(&json["sd"]["mc"]);
    let sd_ci = json["mc"]["sd_ci95"].as_array().expect("array");
    for i in 1..sd.len() {
        assert!(
            (mc_mean[i] - mean[i]).abs() <= 4.0 * mc_ci[i],
            "mean at t[{i}]"
        );
        let (lo, hi) = (
            sd_ci[i][0].as_f64().expect("lo"),
            sd_ci[i][1].as_f64().expect("hi"),
        );
        let half = 0.5 * (hi - lo);
        // against the first order without the sensitivity term (the term, a linearisation of
        // oscillations in the frequencies, overestimates the SD late in the crossing)
        let without = ph[i].hypot(pa[i]);
        assert!(
            (mc_sd[i] - without).abs() <= 4.0 * half,
            "sd at t[{i}]: {} vs {without}",
            mc_sd[i]
        );
        assert!(sd[i] >= without);
    }
    let csv = std::fs::read_to_string(out.join("history.csv")).expect("history.csv");
    let head = csv.lines().next().expect("header");
    assert!(
        head.ends_with(",sd_phase,sd_parameters,sd_sensitivity"),
        "{head}"
    );

    // the smooth road at the same settings: the same first-order mean, a much smaller SD
    let mut smooth = vec![
        "run",
        "--samples",
        "0",
        "--format",
        "json",
        "--out",
        "smooth",
    ];
    smooth.extend(&TINY[2..]);
    let o = vbi(&smooth, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = json_of(&o);
    assert_eq!(s["road"]["kind"], "smooth");
    let (s_mean, s_sd) = (
        floats(&s["mean"]["first_order"]),
        floats(&s["sd"]["first_order"]),
    );
    assert_eq!(s_mean.len(), mean.len());
    let scale = s_mean.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..mean.len() {
        assert!((mean[i] - s_mean[i]).abs() <= 1e-9 * scale, "t[{i}]");
        if i > 0 {
            assert!(
                sd[i] > s_sd[i],
                "t[{i}]: rough {} <= smooth {}",
                sd[i],
                s_sd[i]
            );
            assert!(
                (pa[i] - s_sd[i]).abs() <= 1e-9 * s_sd[i].max(1e-300),
                "t[{i}]"
            );
        }
    }
}

/// `--phases fixed`: one realisation, every smooth-road method over the parameters.
#[test]
fn rough_road_fixed_phases_end_to_end() {
    let dir = scratch("rough_fixed");
    let run = |seed: &str, out: &str| {
        let mut args = vec![
            "run",
            "--road",
            "rough",
            "--phases",
            "fixed",
            "--road-seed",
            seed,
            "--samples",
            "300",
            "--format",
            "json",
            "--out",
            out,
        ];
        args.extend(TINY);
        let o = vbi(&args, &dir);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(dir.join(out).join("summary.json").is_file());
        json_of(&o)
    };
    let a = run("7", "a");
    assert_eq!(a["road"]["phases"], "fixed");
    assert_eq!(a["road"]["seed"], 7);
    assert!(a["sd_parts"].is_null());
    for m in ["second_order", "fd_first_order", "fd_second_order", "mc"] {
        assert!(a["mean"][m].is_array() && a["sd"][m].is_array(), "{m}");
    }
    let (mean, sd) = (
        floats(&a["mean"]["first_order"]),
        floats(&a["sd"]["first_order"]),
    );
    let mean2 = floats(&a["mean"]["second_order"]);
    let fd = floats(&a["sd"]["fd_first_order"]);
    let (mc_mean, mc_ci) = (floats(&a["mean"]["mc"]), floats(&a["mc"]["mean_ci95"]));
    let scale = sd.iter().fold(0.0f64, |m, v| m.max(*v));
    for i in 1..mean.len() {
        assert!(
            (fd[i] - sd[i]).abs() <= 1e-4 * scale,
            "FD vs kernels at t[{i}]"
        );
        // the response is far from linear in the parameters on a rough road: the second-order
        // mean, within a few CIs and 10% of the SD
        assert!(
            (mc_mean[i] - mean2[i]).abs() <= 4.0 * mc_ci[i] + 0.1 * sd[i],
            "mean at t[{i}]: {} vs {}",
            mc_mean[i],
            mean2[i]
        );
    }
    // k_t and C_t matter on a rough road
    let by = a["sd_by_parameter"].as_object().expect("object");
    assert!(floats(&by["k_t"]).iter().any(|&v| v > 0.0));
    // another realisation, another response
    let b = run("8", "b");
    let other = floats(&b["mean"]["first_order"]);
    assert!(mean.iter().zip(&other).any(|(x, y)| (x - y).abs() > 1e-6));
}

/// Bad road options: exit code 2, a message naming the option and the value, nothing written.
#[test]
fn bad_road_options_exit_2_and_write_nothing() {
    let dir = scratch("bad_road");
    let cases: [(&[&str], &[&str]); 10] = [
        (
            &["--road", "rough", "--class", "I"],
            &["--class I", "\"I\"", "A, B"],
        ),
        (&["--road", "rough", "--a-r", "-1"], &["--a-r -1", "A_r"]),
        (&["--road", "rough", "--a-r", "NaN"], &["--a-r NaN"]),
        (
            &["--road", "rough", "--class", "B", "--a-r", "1e-6"],
            &["--class B", "--a-r 0.000001", "one of them"],
        ),
        (&["--road", "rough", "--harmonics", "0"], &["--harmonics 0"]),
        (&["--class", "A"], &["--class A", "--road rough"]),
        (&["--harmonics", "16"], &["--harmonics 16", "--road rough"]),
        (&["--phases", "fixed"], &["--phases fixed", "--road rough"]),
        (
            &["--road", "rough", "--road-seed", "3"],
            &["--road-seed 3", "--phases fixed"],
        ),
        (
            &["--road", "rough", "--phases", "fixed", "--sensitivity"],
            &["--sensitivity", "--phases random"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["run", "--out", "out", "--samples", "10"];
        args.extend_from_slice(extra);
        let o = vbi(&args, &dir);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{extra:?}: message lacks {n:?}: {err}");
        }
        assert!(o.stdout.is_empty(), "{extra:?}: stdout not empty");
        assert!(!dir.join("out").exists(), "{extra:?}: output written");
    }
    // a model file without r(...) cannot take a rough road
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("model/smooth_road.vbi");
    let m = model.to_string_lossy().into_owned();
    let o = vbi(
        &["run", "--out", "out", "--road", "rough", "--model", &m],
        &dir,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not use the road profile"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("out").exists());
    // vbi paper checks section 5.2's settings before the long section 5.1
    for (extra, needle) in [
        (["--rough-samples", "0"], "--rough-samples 0"),
        (["--harmonics", "0"], "--harmonics 0"),
    ] {
        let mut args = vec!["paper", "--out", "paper"];
        args.extend(extra);
        let o = vbi(&args, &dir);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
        assert!(!dir.join("paper").exists());
    }
}
