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

/// `vbi run --out out --samples 10 EXTRA` for each case exits with 2, says every needle on
/// stderr, prints nothing on stdout and writes no output folder.
fn expect_bad_input(dir: &Path, cases: &[(&[&str], &[&str])]) {
    for (extra, needles) in cases {
        let mut args = vec!["run", "--out", "out", "--samples", "10"];
        args.extend_from_slice(extra);
        let o = vbi(&args, dir);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        for n in needles.iter() {
            assert!(err.contains(n), "{extra:?}: message lacks {n:?}: {err}");
        }
        assert!(o.stdout.is_empty(), "{extra:?}: stdout not empty");
        assert!(!dir.join("out").exists(), "{extra:?}: output written");
    }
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
        // a whole RGB raster of the figure's size, with a drawing on it (not one colour)
        let mut reader = png::Decoder::new(std::io::Cursor::new(&png))
            .read_info()
            .expect("a valid PNG");
        let mut rgb = vec![0; reader.output_buffer_size()];
        let frame = reader.next_frame(&mut rgb).expect("the PNG's image data");
        assert_eq!(frame.color_type, png::ColorType::Rgb);
        assert!(
            frame.width >= 400 && frame.height >= 300,
            "{f}.png: {frame:?}"
        );
        let rgb = &rgb[..frame.buffer_size()];
        let distinct: std::collections::HashSet<_> = rgb.chunks(3).collect();
        assert!(
            distinct.len() > 10,
            "{f}.png has {} colours",
            distinct.len()
        );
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
    assert_eq!(json["mc_skipped"], "--samples 0");
    assert_eq!(json["t"].as_array().map(Vec::len), Some(17 + 4));
    // the table says so too, and a scenario file's `samples = 0` is named as such
    std::fs::write(dir.join("nomc.toml"), "[run]\nsamples = 0\n").expect("write");
    let o = vbi(&["run", "--scenario", "nomc.toml", "--dt", "0.5"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("Monte Carlo: skipped ([run] samples = 0)"),
        "{out}"
    );
}

/// A COV above 1 is probably a percentage: a warning on stderr and in the JSON, not an error.
#[test]
fn a_cov_above_one_warns() {
    let dir = scratch("bigcov");
    let o = vbi(
        &[
            "run",
            "--cov",
            "30",
            "--samples",
            "0",
            "--dt",
            "0.5",
            "--format",
            "json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let want = "--cov 30 is a coefficient of variation of 3000%; did you mean 0.30?";
    assert!(
        stderr(&o).contains(&format!("warning: {want}")),
        "{}",
        stderr(&o)
    );
    let json = json_of(&o);
    let warnings = json["warnings"].as_array().expect("warnings");
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().is_some_and(|w| w.contains(want))),
        "{warnings:?}"
    );
    // an ordinary COV gives none (at COV 0.3 first order is flagged as unreliable at some of
    // the table's times: that is the only warning)
    let o = vbi(
        &["run", "--cov", "0.3", "--samples", "0", "--dt", "0.5"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o)
            .lines()
            .all(|l| l.starts_with("warning: first order is flagged as unreliable")),
        "{}",
        stderr(&o)
    );
}

/// A Monte Carlo run that rejects more than 1% of its samples says so on stderr (the share,
/// the requirement that failed most, the advice) and in the JSON.
#[test]
fn many_rejected_samples_warn_with_advice() {
    let dir = scratch("rejections");
    // m_u normal at COV 0.5: about 2.3% of the draws are negative, against `require m_u >= 0`
    let args = [
        "run",
        "--random",
        "m_u",
        "--cov",
        "0.5",
        "--samples",
        "2000",
        "--times",
        "1.6",
        "--format",
        "json",
    ];
    let o = vbi(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    for needle in [
        "warning: Monte Carlo rejected",
        "of 2000 samples (",
        "%)",
        "the requirement that failed most is `m_u >= 0`",
        "m_u is normal",
        "make it lognormal",
    ] {
        assert!(err.contains(needle), "lacks {needle:?}: {err}");
    }
    let json = json_of(&o);
    let rejected = json["mc"]["rejected"].as_u64().expect("rejected");
    assert!(rejected > 20 && rejected < 100, "{rejected}");
    assert!(json["warnings"][0]
        .as_str()
        .is_some_and(|w| w.contains("make it lognormal")));
    // lognormal: nothing rejected, no warning
    std::fs::write(dir.join("logn.toml"), "[param.m_u]\ndist = \"lognormal\"\n").expect("write");
    let mut args = args.to_vec();
    args.extend(["--scenario", "logn.toml"]);
    let o = vbi(&args, &dir);
    assert!(o.status.success() && o.stderr.is_empty(), "{}", stderr(&o));
    assert_eq!(json_of(&o)["mc"]["rejected"], 0);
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
    expect_bad_input(&dir, &cases);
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

/// Without --formulas and --tables, `vbi audit` uses its built-in copies of the repository's
/// files: the same report from a folder outside the repository as from the root with the files.
#[test]
fn audit_runs_outside_the_repository() {
    let dir = scratch("audit_elsewhere");
    let args = ["audit", "--times", "1.6,4.4", "--points", "1"];
    let elsewhere = vbi(&args, &dir);
    assert!(elsewhere.status.success(), "{}", stderr(&elsewhere));
    let mut with_files = args.to_vec();
    with_files.extend([
        "--formulas",
        "model/paper_formulas.vbf",
        "--tables",
        "model/paper_tables.toml",
    ]);
    let root = vbi(&with_files, Path::new(env!("CARGO_MANIFEST_DIR")));
    assert!(root.status.success(), "{}", stderr(&root));
    let text = String::from_utf8_lossy(&elsewhere.stdout);
    assert!(
        text.contains(
            "Formulas from `model/paper_formulas.vbf`, tables from `model/paper_tables.toml`."
        ),
        "{text}"
    );
    assert!(text.contains("| eq25 |"), "{text}");
    assert_eq!(text, String::from_utf8_lossy(&root.stdout));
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
        head.contains(",sd_phase,sd_parameters,sd_sensitivity,sd_check,"),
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
    expect_bad_input(&dir, &cases);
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

/// Tiny run settings for the scenario files below (the `[run]` counterpart of `TINY`).
const TINY_RUN: &str = "[run]\nmodes = 3\ndt = 0.1\nsamples = 100\n";

/// The `[road]` table of a scenario file gives the same run as the command-line options.
#[test]
fn scenario_road_table_matches_the_flags() {
    let dir = scratch("road_table");
    let cases: [(&str, &[&str]); 2] = [
        (
            "kind = \"rough\"\nclass = \"C\"\nharmonics = 16\nphases = \"fixed\"\nseed = 3\n",
            &[
                "--road",
                "rough",
                "--class",
                "C",
                "--harmonics",
                "16",
                "--phases",
                "fixed",
                "--road-seed",
                "3",
            ],
        ),
        (
            "kind = \"rough\"\na_r = 4e-6\nharmonics = 16\nphases = \"random\"\nsensitivity = true\n",
            &[
                "--road",
                "rough",
                "--a-r",
                "4e-6",
                "--harmonics",
                "16",
                "--sensitivity",
            ],
        ),
    ];
    for (k, (table, flags)) in cases.into_iter().enumerate() {
        let file = format!("road{k}.toml");
        std::fs::write(dir.join(&file), format!("{TINY_RUN}\n[road]\n{table}")).expect("write");
        let from_file = vbi(
            &["run", "--format", "json", "--out", "a", "--scenario", &file],
            &dir,
        );
        assert!(
            from_file.status.success(),
            "{table}: {}",
            stderr(&from_file)
        );
        let mut args = vec!["run", "--format", "json", "--out", "b", "--samples", "100"];
        args.extend_from_slice(flags);
        args.extend(&TINY[2..]);
        let from_flags = vbi(&args, &dir);
        assert!(
            from_flags.status.success(),
            "{flags:?}: {}",
            stderr(&from_flags)
        );
        let (a, b) = (json_of(&from_file), json_of(&from_flags));
        assert_eq!(a["road"]["kind"], "rough", "{table}");
        for key in ["road", "t", "mean", "sd", "sd_parts", "sd_by_parameter"] {
            assert_eq!(a[key], b[key], "{table}: {key} differs");
        }
        assert_eq!(a["mc"]["samples"], 100);
        for m in ["mean_ci95", "sd_ci95", "accepted"] {
            assert_eq!(a["mc"][m], b["mc"][m], "{table}: mc {m}");
        }
    }
}

/// A command-line option replaces the `[road]` key of the same setting.
#[test]
fn road_flags_override_the_scenario_file() {
    let dir = scratch("road_override");
    std::fs::write(
        dir.join("fixed.toml"),
        format!(
            "{TINY_RUN}\n[road]\nkind = \"rough\"\na_r = 1e-6\nharmonics = 16\n\
             phases = \"fixed\"\nseed = 3\n"
        ),
    )
    .expect("write");
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["run", "--format", "json", "--samples", "0", "--out", out];
        args.extend_from_slice(extra);
        let o = vbi(&args, &dir);
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
        json_of(&o)
    };
    let file = run(&["--scenario", "fixed.toml"], "file");
    assert_eq!(file["road"]["seed"], 3);
    assert_eq!(file["road"]["a_r"], 1e-6);
    // --road-seed replaces seed, and gives the flags' road
    let seed4 = run(&["--scenario", "fixed.toml", "--road-seed", "4"], "seed4");
    let flags4 = run(
        &[
            "--road",
            "rough",
            "--a-r",
            "1e-6",
            "--harmonics",
            "16",
            "--phases",
            "fixed",
            "--road-seed",
            "4",
            "--modes",
            "3",
            "--dt",
            "0.1",
        ],
        "flags4",
    );
    assert_eq!(seed4["road"]["seed"], 4);
    assert_eq!(seed4["mean"], flags4["mean"]);
    assert_ne!(seed4["mean"], file["mean"]);
    // --class replaces the file's a_r (one setting, the spectrum); --harmonics its harmonics
    let class = run(
        &[
            "--scenario",
            "fixed.toml",
            "--class",
            "B",
            "--harmonics",
            "8",
        ],
        "class",
    );
    assert_eq!(class["road"]["class"], "B");
    assert_eq!(class["road"]["harmonics"], 8);
    assert_eq!(class["road"]["seed"], 3);
    // --road smooth replaces the file's rough road with all its settings
    let smooth = run(&["--scenario", "fixed.toml", "--road", "smooth"], "smooth");
    assert_eq!(smooth["road"], serde_json::json!({"kind": "smooth"}));
    assert_eq!(smooth["model"], "smooth_road");
    // the file's kind = "rough" takes the command line's rough-road options
    std::fs::write(
        dir.join("rough.toml"),
        format!("{TINY_RUN}\n[road]\nkind = \"rough\"\n"),
    )
    .expect("write");
    let rough = run(
        &[
            "--scenario",
            "rough.toml",
            "--harmonics",
            "16",
            "--sensitivity",
        ],
        "rough",
    );
    assert_eq!(rough["road"]["harmonics"], 16);
    assert_eq!(rough["road"]["sensitivity"], true);
    assert!(rough["sd_parts"]["sensitivity"].is_array());
}

/// A bad `[road]` table: exit code 2, a message naming the key and the value, nothing written.
#[test]
fn bad_road_table_exits_2_and_writes_nothing() {
    let dir = scratch("bad_road_table");
    let cases: [(&str, &[&str], &[&str]); 14] = [
        (
            "kind = \"rough\"\nclas = \"C\"",
            &[],
            &["unknown key `clas` in [road]", "did you mean `class`?"],
        ),
        (
            "kind = \"rough\"\nroad-seed = 3",
            &[],
            &["`road-seed`", "did you mean `seed`?"],
        ),
        (
            "kind = \"rough\"\nclass = \"B\"\na_r = 1e-6",
            &[],
            &["class = \"B\"", "a_r = 0.000001", "one of them"],
        ),
        (
            "kind = \"rough\"\na_r = -1",
            &[],
            &["[road] a_r = -1", "A_r"],
        ),
        (
            "kind = \"rough\"\na_r = nan",
            &[],
            &["[road] a_r = NaN", "A_r"],
        ),
        (
            "kind = \"rough\"\nharmonics = 0",
            &[],
            &["[road] harmonics = 0", "at least 1"],
        ),
        (
            "kind = \"rough\"\nclass = \"I\"",
            &[],
            &["[road] class = \"I\"", "A, B"],
        ),
        (
            "kind = \"smooth\"\nharmonics = 16",
            &[],
            &["[road] harmonics = 16", "kind = \"smooth\""],
        ),
        (
            "phases = \"fixed\"",
            &[],
            &["[road] phases = \"fixed\"", "kind = \"rough\""],
        ),
        (
            "kind = \"bumpy\"",
            &[],
            &["[road] kind = \"bumpy\"", "\"smooth\" or \"rough\""],
        ),
        (
            "kind = \"rough\"\nphases = \"fixd\"",
            &[],
            &["[road] phases = \"fixd\"", "did you mean \"fixed\""],
        ),
        (
            "kind = \"rough\"\nseed = 3",
            &[],
            &["[road] seed = 3", "phases = \"fixed\""],
        ),
        (
            "kind = \"rough\"\nphases = \"fixed\"\nsensitivity = true",
            &[],
            &["[road] sensitivity = true", "phases = \"fixed\""],
        ),
        // a command-line option against the file's table
        (
            "kind = \"rough\"\nphases = \"fixed\"\nseed = 3",
            &["--phases", "random"],
            &["[road] seed = 3", "--phases random"],
        ),
    ];
    for (k, (table, extra, needles)) in cases.into_iter().enumerate() {
        let file = format!("bad{k}.toml");
        std::fs::write(dir.join(&file), format!("{TINY_RUN}\n[road]\n{table}\n")).expect("write");
        let mut args = vec!["run", "--out", "out", "--scenario", &file];
        args.extend_from_slice(extra);
        let o = vbi(&args, &dir);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{table}: {err}");
        assert!(
            err.contains(&file),
            "{table}: message lacks the file: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{table}: message lacks {n:?}: {err}");
        }
        assert!(o.stdout.is_empty(), "{table}: stdout not empty");
        assert!(!dir.join("out").exists(), "{table}: output written");
    }
    // a flag's message is unchanged by a scenario file without a road
    std::fs::write(dir.join("plain.toml"), TINY_RUN).expect("write");
    let o = vbi(
        &[
            "run",
            "--out",
            "out",
            "--scenario",
            "plain.toml",
            "--class",
            "A",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--class A describes a rough road: add --road rough"));
    assert!(!dir.join("out").exists());
}

/// More modes than the road's bank can hold is refused, naming `--modes` and the value, before
/// any long work (random phases and one fixed profile alike).
#[test]
fn absurd_modes_on_a_rough_road_are_refused() {
    let dir = scratch("absurd_modes");
    expect_bad_input(
        &dir,
        &[
            (
                &["--road", "rough", "--modes", "4294967295"],
                &["4294967295 modes", "--modes"],
            ),
            (
                &[
                    "--road",
                    "rough",
                    "--phases",
                    "fixed",
                    "--modes",
                    "4294967295",
                ],
                &["4294967295 modes", "--modes"],
            ),
        ],
    );
}

/// Ctrl-C (SIGINT, sent with `kill`) stops a long run of the moment methods within a few
/// seconds and leaves no output folder (the files are written only at the end).
#[cfg(unix)]
#[test]
fn an_interrupted_long_run_stops_promptly_and_writes_nothing() {
    use std::time::{Duration, Instant};
    let dir = scratch("interrupt");
    // about 2 s per 1000 modes for the first order on the 801-point grid: minutes in all
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(["run", "--modes", "100000", "--samples", "0", "--out", "out"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the vbi binary runs");
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().expect("waits").is_none(),
        "the run ended before the interrupt"
    );
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(kill.success());
    let sent = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("waits") {
            break s;
        }
        if sent.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("still running 10 s after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130), "{status:?}");
    assert!(!dir.join("out").exists(), "an output folder was left");
    let left: Vec<_> = std::fs::read_dir(&dir).expect("lists").collect();
    assert!(left.is_empty(), "files left: {left:?}");
}

/// `--vehicle quarter-car` and a scenario file's `[run] vehicle` run the coupled model with every
/// method; the JSON says which response and step; the contact force is a response too; bad
/// vehicle input exits 2 and writes nothing.
#[test]
fn coupled_vehicles_end_to_end() {
    let dir = scratch("coupled");
    let base = [
        "run",
        "--samples",
        "20",
        "--times",
        "1.6,4.4",
        "--format",
        "json",
        "--modes",
        "4",
    ];
    let mut args = base.to_vec();
    args.extend(["--vehicle", "quarter-car", "--out", "qc"]);
    let o = vbi(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json_of(&o);
    assert_eq!(j["model"], "quarter_car");
    assert_eq!(j["coupled"]["response"], "W");
    assert_eq!(j["coupled"]["step"], 0.01);
    let first = floats(&j["mean"]["first_order"]);
    assert!(first.iter().all(|w| *w < -2e-3 && *w > -6e-3), "{first:?}");
    assert!(floats(&j["sd"]["second_order"]).iter().all(|s| *s > 0.0));
    assert!(floats(&j["sd"]["fd_first_order"]).iter().all(|s| *s > 0.0));

    std::fs::write(
        dir.join("car.toml"),
        "[run]\nvehicle = \"sprung-mass\"\nresponse = \"F_c\"\nstep = 0.005\n",
    )
    .expect("scenario");
    let mut args = base.to_vec();
    args.extend(["--scenario", "car.toml", "--out", "sm"]);
    let o = vbi(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json_of(&o);
    assert_eq!(j["model"], "sprung_mass");
    assert_eq!(j["coupled"]["response"], "F_c");
    assert_eq!(j["coupled"]["step"], 0.005);
    // the contact force is about the weight, 1760 kg * 9.81
    let f = floats(&j["mean"]["first_order"]);
    assert!(
        f.iter().all(|f| (f / (1760.0 * 9.81) - 1.0).abs() < 0.05),
        "{f:?}"
    );

    std::fs::write(dir.join("bad.toml"), "[run]\nvehicle = \"bicycle\"\n").expect("scenario");
    expect_bad_input(
        &dir,
        &[
            (
                &["--scenario", "bad.toml"],
                &["vehicle", "bicycle", "quarter-car"],
            ),
            (
                &["--vehicle", "quarter-car", "--response", "Q"],
                &["no response 'Q'", "W, F_c"],
            ),
            (
                &["--vehicle", "quarter-car", "--step", "-1"],
                &["--step", "-1"],
            ),
            (&["--step", "0.001"], &["coupled vehicles only"]),
            (
                &[
                    "--vehicle",
                    "quarter-car",
                    "--model",
                    "model/quarter_car.vbi",
                ],
                &["--model", "--vehicle"],
            ),
            (
                &["--vehicle", "quarter-car", "--times=-1,2"],
                &["-1", "negative"],
            ),
        ],
    );
}

/// Every file of an output folder, by name (hidden temporaries included).
fn folder(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .expect("output folder")
        .map(|e| {
            let e = e.expect("entry");
            let name = e.file_name().to_string_lossy().into_owned();
            (name, std::fs::read(e.path()).expect("file"))
        })
        .collect()
}

/// Two runs started at once into one folder: the folder ends up holding one run's files, all of
/// them, and nothing of the other's (the folder is locked while a run writes; without the lock
/// the issue saw mixed folders in 1 of 8 trials).
#[test]
fn two_runs_into_one_folder_never_mix() {
    let dir = scratch("two_runs");
    let args = |seed: &'static str, out: &'static str| {
        [
            "run",
            "--out",
            out,
            "--samples",
            "200",
            "--modes",
            "4",
            "--seed",
            seed,
            "--no-timings",
        ]
    };
    for (seed, out) in [("1", "a"), ("2", "b")] {
        let o = vbi(&args(seed, out), &dir);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (a, b) = (folder(&dir.join("a")), folder(&dir.join("b")));
    assert_ne!(a, b, "two seeds, two results");
    for trial in 0..6 {
        let spawn = |seed| {
            Command::new(env!("CARGO_BIN_EXE_vbi"))
                .args(args(seed, "same"))
                .current_dir(&dir)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("the vbi binary runs")
        };
        let (first, second) = (spawn("1"), spawn("2"));
        for child in [first, second] {
            let o = child.wait_with_output().expect("wait");
            assert!(o.status.success(), "trial {trial}: {}", stderr(&o));
        }
        let same = folder(&dir.join("same"));
        assert!(
            same == a || same == b,
            "trial {trial}: the folder mixes the two runs: {:?}",
            same.keys().collect::<Vec<_>>()
        );
    }
}
