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
