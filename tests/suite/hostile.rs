//! Hostile input: a table of a few hundred bad inputs (command-line options of every command,
//! mutated model files, scenario files, road options, files that are not text), each run
//! through the command line in this process (`vbi::cli::run_in_process`, the code the binary
//! runs), asserting that it
//!
//! - exits with code 2 (bad input),
//! - says what is wrong where: the message names the option, or the file with `:line:col`,
//!   or the file's key (each case lists the words its message must contain),
//! - writes nothing: the folder of the case holds only its input files afterwards.
//!
//! Plus property tests: random mutations of the model file and random scenario texts never
//! panic and, when refused, are refused with a located message.
//!
//! `VBI_HOSTILE_BIN=/path/to/vbi cargo test --test suite hostile:: -- --ignored --nocapture` runs the
//! same table against another binary (say an older build) in subprocesses with a time limit,
//! and prints how many of the inputs it handles well (a measurement, not a test).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;

/// The built-in smooth-road model, the base of the mutated model files.
const MODEL: &str = include_str!("../../model/smooth_road.vbi");

/// A valid scenario file, the base of the mutated ones.
const SCENARIO: &str = "random = [\"E\", \"m_s\"]\ncov = 0.05\n\n[run]\nsamples = 10\n\
                        times = [1.6]\nmodes = 2\n\n[param.m_s]\nmean = 1800.0\nsd = 120.0\n";

/// One bad input.
#[derive(Clone, Debug)]
struct Case {
    /// What it is, for failure messages.
    name: String,
    /// The arguments after `vbi`; `{dir}` is the case's folder.
    args: Vec<String>,
    /// Files to create in the case's folder first: name and contents.
    files: Vec<(String, Vec<u8>)>,
    /// Words the message must contain (`{dir}` replaced), e.g. the option.
    needles: Vec<String>,
    /// Whether the message must place the error at `FILE:line:col` of this file.
    located: Option<String>,
}

fn case(name: &str, args: &[&str], needles: &[&str]) -> Case {
    Case {
        name: name.to_string(),
        args: args.iter().map(|s| s.to_string()).collect(),
        files: vec![],
        needles: needles.iter().map(|s| s.to_string()).collect(),
        located: None,
    }
}

/// `vbi run` with a small, fast base (so that a case wrongly accepted ends quickly).
fn run(name: &str, extra: &[&str], needles: &[&str]) -> Case {
    let mut args = vec!["run", "--out", "{dir}/out"];
    if !extra.iter().any(|a| a.starts_with("--samples")) {
        args.extend(["--samples", "4"]);
    }
    if !extra.iter().any(|a| a.starts_with("--modes")) {
        args.extend(["--modes", "2"]);
    }
    args.extend_from_slice(extra);
    case(name, &args, needles)
}

/// `vbi sweep` with a small, fast base (2 modes, 3 speeds from 1 to 2 m/s unless given).
fn sweep(name: &str, extra: &[&str], needles: &[&str]) -> Case {
    let mut args = vec!["sweep", "--out", "{dir}/out"];
    if !extra.iter().any(|a| a.starts_with("--modes")) {
        args.extend(["--modes", "2"]);
    }
    if !extra.iter().any(|a| a.starts_with("--steps")) {
        args.extend(["--steps", "3"]);
    }
    if !extra.iter().any(|a| a.starts_with("--v")) {
        args.extend(["--v", "1..2"]);
    }
    args.extend_from_slice(extra);
    case(name, &args, needles)
}

/// Values that are not numbers, or not finite.
const NOT_NUMBERS: [&str; 6] = ["nan", "inf", "-inf", "abc", "", "1e999"];

fn flag_cases() -> Vec<Case> {
    let mut v = vec![];
    let big = format!("1{}", "0".repeat(308));
    // run: numeric options, each with values that are bad for it
    let bad: [(&str, &[&str]); 7] = [
        ("--x", &["-1", "41", "1e308", "-1e308", "-0.001"]),
        ("--v", &["-1", "0", "-1e308", "1e-308", "0.0001", "1e-9"]),
        ("--dt", &["-1", "0", "1e-308", "-0.01", "1e-9"]),
        ("--t-end", &["-1", "1e308", "99999", "-0.5", "1e9"]),
        ("--cov", &["-1", "1e308", "-0.05", "-1e308"]),
        (
            "--times",
            &["-1", "1,-0.1", "-1,-0.1,1.6", "1e308", "1,nan"],
        ),
        (
            "--modes",
            &["-1", "0", "4294967295", "4294967296", "1e3", "100000000"],
        ),
    ];
    for (flag, values) in bad {
        for value in values.iter().chain(NOT_NUMBERS.iter()) {
            if flag == "--modes" && ["nan", "inf", "-inf", "1e999"].contains(value) {
                continue; // the same clap message as "abc"
            }
            let arg = format!("{flag}={value}");
            let needle = if *value == "1e308" && flag == "--times" {
                "1e308".to_string()
            } else if flag == "--v" && *value == "1e308" {
                "v = 1e308".to_string()
            } else {
                flag.to_string()
            };
            v.push(run(&arg, &[&arg], &[&needle]));
        }
    }
    v.push(run("--v=1e308", &["--v=1e308"], &["v = 1e308"]));
    v.push(run("--x 309 digits", &["--x", &big], &["x = 1e308"]));
    v.push(run(
        "--t-end 309 digits",
        &["--t-end", &big],
        &["--t-end 1e308"],
    ));
    for value in ["-1", "abc", "1e308", "18446744073709551616", "", "1.5"] {
        v.push(run(
            &format!("--samples {value}"),
            &["--samples", value],
            &["--samples"],
        ));
    }
    for value in ["4294967295", "1000000000"] {
        v.push(run(
            &format!("lhs {value}"),
            &["--design", "lhs", "--samples", value],
            &["--samples", "--design plain"],
        ));
    }
    v.push(run(
        "plain 4e9 samples",
        &["--samples", "4000000000"],
        &["--samples 4000000000", "fewer samples"],
    ));
    for value in ["-1", "abc", "1.5", "18446744073709551616"] {
        v.push(run(
            &format!("--seed {value}"),
            &["--seed", value],
            &["--seed"],
        ));
    }
    for (flag, value) in [
        ("--design", "sobol"),
        ("--format", "xml"),
        ("--vehicle", "bus"),
        ("--road", "bumpy"),
        ("--phases", "some"),
        ("--random", "nope"),
        ("--random", "E,nope"),
        ("--random", "e"),
        ("--response", "F_c"),
        ("--step", "0.001"),
        ("--no-such-option", "1"),
    ] {
        v.push(run(
            &format!("{flag} {value}"),
            &[flag, value],
            &[if flag == "--random" {
                value.rsplit(',').next().unwrap_or(value)
            } else {
                flag
            }],
        ));
    }
    // a coupled vehicle's step
    for value in ["0", "-1", "nan", "inf", "1e-300", "1e-12"] {
        v.push(run(
            &format!("quarter car --step {value}"),
            &["--vehicle", "quarter-car", "--step", value],
            &["--step"],
        ));
    }
    v.push(run(
        "quarter car --response",
        &["--vehicle", "quarter-car", "--response", "Q"],
        &["no response 'Q'"],
    ));
    // a quantity the model has no response for, or chosen twice
    let without_a = include_str!("../../model/quarter_car.vbi")
        .replace("response A   = d(W, t, 2)", "# (no acceleration)");
    let mut c = run(
        "--quantity acceleration on a coupled model without A",
        &["--quantity", "acceleration", "--model", "{dir}/m.vbi"],
        &["--quantity acceleration", "no response 'A'"],
    );
    c.files.push(("m.vbi".into(), without_a.into_bytes()));
    v.push(c);
    v.push(run(
        "--quantity and --response",
        &[
            "--vehicle",
            "quarter-car",
            "--quantity",
            "velocity",
            "--response",
            "W",
        ],
        &["--quantity velocity", "--response W"],
    ));
    let without_moment = MODEL.replace("response M = -E*I*d(W, x, 2)", "");
    let mut c = run(
        "--quantity moment on a model without M",
        &["--quantity", "moment", "--model", "{dir}/m.vbi"],
        &["--quantity moment", "no response 'M'"],
    );
    c.files.push(("m.vbi".into(), without_moment.into_bytes()));
    c.located = Some("m.vbi".into());
    v.push(c);
    v.push(run(
        "--model with --vehicle",
        &["--vehicle", "quarter-car", "--model", "{dir}/m.vbi"],
        &["--model", "--vehicle"],
    ));
    // road options
    let rough = |name: &str, extra: &[&str], needles: &[&str]| {
        let mut a = vec!["--road", "rough"];
        a.extend_from_slice(extra);
        run(name, &a, needles)
    };
    for value in [
        "0",
        "-1",
        "4294967296",
        "10000000",
        "1000001",
        "abc",
        "1e3",
        "",
    ] {
        v.push(rough(
            &format!("--harmonics {value}"),
            &["--harmonics", value],
            &["--harmonics"],
        ));
    }
    for value in [
        "-1", "1e308", "nan", "inf", "-inf", "abc", "1e999", "2", "-1e-6",
    ] {
        v.push(rough(
            &format!("--a-r {value}"),
            &["--a-r", value],
            &["--a-r"],
        ));
    }
    for value in ["I", "Z", "", "AA", "1"] {
        v.push(rough(
            &format!("--class {value}"),
            &["--class", value],
            &["--class"],
        ));
    }
    v.push(rough(
        "class and a-r",
        &["--class", "B", "--a-r", "1e-6"],
        &["--class B", "--a-r"],
    ));
    v.push(rough(
        "seed with random phases",
        &["--road-seed", "3"],
        &["--road-seed 3", "--phases fixed"],
    ));
    v.push(rough(
        "sensitivity with fixed phases",
        &["--phases", "fixed", "--sensitivity"],
        &["--sensitivity"],
    ));
    v.push(rough(
        "rough, lhs too many",
        &["--design", "lhs", "--samples", "4294967295"],
        &["--samples"],
    ));
    v.push(rough(
        "rough, many harmonics and times",
        &["--harmonics", "1000000", "--t-end", "80"],
        &["--harmonics 1000000"],
    ));
    for (flag, value) in [
        ("--road-seed", "3"),
        ("--class", "C"),
        ("--a-r", "1e-6"),
        ("--harmonics", "16"),
        ("--phases", "fixed"),
    ] {
        v.push(run(
            &format!("smooth {flag}"),
            &[flag, value],
            &[flag, "--road rough"],
        ));
    }
    v.push(run(
        "smooth --sensitivity",
        &["--sensitivity"],
        &["--sensitivity", "--road rough"],
    ));

    // vbi check
    let check = |name: &str, extra: &[&str], needles: &[&str]| {
        let mut a = vec!["check", "--modes", "2"];
        a.extend_from_slice(extra);
        case(name, &a, needles)
    };
    for value in ["nan", "inf", "-1", "0", "-inf", "abc"] {
        v.push(check(
            &format!("check --tol {value}"),
            &[&format!("--tol={value}")],
            &["--tol"],
        ));
    }
    for value in ["1", "0", "-1", "nan", "2", "inf", "0.5"] {
        v.push(check(
            &format!("check --step {value}"),
            &[&format!("--step={value}")],
            &["--step"],
        ));
    }
    v.push(check(
        "check FD point at a bound",
        &["--step", "0.01", "--x", "40"],
        &["finite-difference point", "--step"],
    ));
    for value in ["-1", "nan", "inf", "1,-2"] {
        v.push(check(
            &format!("check --times {value}"),
            &[&format!("--times={value}")],
            &["--times"],
        ));
    }
    for value in ["-1", "nan", "1e308", "41"] {
        v.push(check(
            &format!("check --x {value}"),
            &[&format!("--x={value}")],
            &["x"],
        ));
    }
    v.push(case(
        "check --modes 0",
        &["check", "--modes", "0"],
        &["modes"],
    ));
    v.push(case(
        "check --modes huge",
        &["check", "--modes", "4294967295"],
        &["--modes 4294967295"],
    ));
    v.push(check("check --v -1", &["--v=-1"], &["v"]));
    // vbi audit
    for value in ["100000000", "-1", "abc", "1001"] {
        v.push(case(
            &format!("audit --points {value}"),
            &["audit", "--out", "{dir}/out.md", "--points", value],
            &["--points"],
        ));
    }
    for value in ["0", "100000", "-1"] {
        v.push(case(
            &format!("audit --modes {value}"),
            &["audit", "--out", "{dir}/out.md", "--modes", value],
            &["--modes"],
        ));
    }
    for value in ["-1", "nan", "inf"] {
        v.push(case(
            &format!("audit --times {value}"),
            &[
                "audit",
                "--out",
                "{dir}/out.md",
                &format!("--times={value}"),
            ],
            &["--times"],
        ));
    }
    v.push(case(
        "audit --format",
        &["audit", "--format", "pdf"],
        &["--format"],
    ));
    // vbi paper and derive: options clap refuses
    for (flag, value) in [
        ("--samples", "-1"),
        ("--modes", "abc"),
        ("--rough-samples", "x"),
        ("--harmonics", "-3"),
        ("--seed", "1.5"),
    ] {
        v.push(case(
            &format!("paper {flag} {value}"),
            &["paper", "--out", "{dir}/out", flag, value],
            &[flag],
        ));
    }
    // vbi paper: sizes bounded by the same estimate as vbi run's, before any section runs
    for (flag, value) in [
        ("--samples", "100000000000"),
        ("--modes", "4294967295"),
        ("--rough-samples", "1000000000"),
        ("--harmonics", "1000000"),
    ] {
        v.push(case(
            &format!("paper {flag} {value}"),
            &["paper", "--out", "{dir}/out", flag, value],
            &[flag],
        ));
    }
    // vbi sweep: the speed range, the steps, the window, and the study's options
    for (extra, needles) in [
        (&["--v", "40..1"][..], &["--v 40..1", "empty range"][..]),
        (
            &["--v", "5..5", "--steps", "4"],
            &["--v 5..5", "empty range"],
        ),
        (&["--v", "0..10"], &["--v 0..10", "not positive"]),
        (&["--v", "-1..10"], &["--v -1..10", "not positive"]),
        (&["--v", "nan..10"], &["--v NaN..10", "not a finite"]),
        (&["--v", "1..inf"], &["--v 1..inf", "not a finite"]),
        (&["--v", "1..1e999"], &["--v 1..inf", "not a finite"]),
        (&["--v", "1..abc"], &["--v", "'abc'"]),
        (&["--v", ".."], &["--v"]),
        (&["--v", ""], &["--v"]),
        (&["--v", "1e-9..1"], &["--v 1e-9..1", "time points"]),
        (&["--steps", "0"], &["--steps 0"]),
        (&["--steps", "1"], &["--steps 1"]),
        (&["--steps", "-1"], &["--steps"]),
        (&["--steps", "1.5"], &["--steps"]),
        (&["--steps", "100000000"], &["--steps 100000000", "at most"]),
        (
            &["--steps", "100000", "--v", "0.1..40", "--modes", "2000"],
            &["--steps 100000", "CPU"],
        ),
        (&["--after", "-1"], &["--after -1"]),
        (&["--after", "nan"], &["--after NaN"]),
        (&["--after", "1e999"], &["--after inf"]),
        (&["--dt", "0"], &["--dt 0"]),
        (&["--dt", "-0.01"], &["--dt -0.01"]),
        (&["--x", "41"], &["--x 41"]),
        (&["--x", "nan"], &["--x"]),
        (&["--modes", "0"], &["--modes 0"]),
        (&["--cov", "-1"], &["--cov -1"]),
        (&["--random", "m_z"], &["m_z", "m_s"]),
        (&["--road", "rough"], &["random phases", "--phases fixed"]),
        (
            &["--road", "rough", "--phases", "fixed", "--harmonics", "0"],
            &["--harmonics 0"],
        ),
        (&["--vehicle", "quarter-car", "--step", "-1"], &["--step"]),
        (&["--step", "0.001"], &["--step", "coupled"]),
        (&["--format", "pdf"], &["--format"]),
    ] {
        v.push(sweep(&format!("sweep {}", extra.join(" ")), extra, needles));
    }
    v.push(case(
        "sweep without --v",
        &["sweep", "--out", "{dir}/out"],
        &["--v"],
    ));
    v.push(case(
        "derive --latex --rust",
        &["derive", "--latex", "--rust"],
        &["--latex", "--rust"],
    ));
    // vbi exceed
    let exceed = |name: &str, extra: &[&str], needles: &[&str]| {
        let mut a = vec!["exceed", "--out", "{dir}/out", "--modes", "2"];
        if !extra.contains(&"--samples") {
            a.extend(["--samples", "4"]);
        }
        a.extend_from_slice(extra);
        case(name, &a, needles)
    };
    v.push(exceed("exceed without --limit", &[], &["--limit"]));
    for value in ["nan", "inf", "-inf", "abc", "", "1e999"] {
        v.push(exceed(
            &format!("exceed --limit {value}"),
            &[&format!("--limit={value}")],
            &["--limit"],
        ));
    }
    v.push(exceed(
        "exceed --of at without --t",
        &["--limit", "0.005", "--of", "at"],
        &["--t"],
    ));
    for value in ["-1", "nan", "inf", "abc"] {
        v.push(exceed(
            &format!("exceed --of at --t {value}"),
            &["--limit", "0.005", "--of", "at", &format!("--t={value}")],
            &["--t"],
        ));
    }
    v.push(exceed(
        "exceed --t with the peak",
        &["--limit", "0.005", "--t", "3.6"],
        &["--t 3.6", "--of at"],
    ));
    v.push(exceed(
        "exceed --of at --times",
        &[
            "--limit", "0.005", "--of", "at", "--t", "1", "--times", "1,2",
        ],
        &["--times", "--t"],
    ));
    v.push(exceed(
        "exceed --of bogus",
        &["--limit", "0.005", "--of", "bogus"],
        &["--of"],
    ));
    v.push(exceed(
        "exceed --quantity velocity --of daf (the DAF is the displacement's)",
        &["--limit", "1.2", "--quantity", "velocity", "--of", "daf"],
        &["DAF", "displacement W"],
    ));
    v.push(exceed(
        "exceed --method bogus",
        &["--limit", "0.005", "--method", "form,bogus"],
        &["--method"],
    ));
    v.push(exceed(
        "exceed --format csv",
        &["--limit", "0.005", "--format", "csv"],
        &["--format csv"],
    ));
    v.push(exceed(
        "exceed --design lhs",
        &["--limit", "0.005", "--design", "lhs"],
        &["--design"],
    ));
    v.push(exceed(
        "exceed --random none",
        &["--limit", "0.005", "--random", "none"],
        &["--random"],
    ));
    v.push(exceed(
        "exceed --samples 0 --method mc",
        &["--limit", "0.005", "--samples", "0", "--method", "mc"],
        &["--samples 0"],
    ));
    v.push(exceed(
        "exceed at a support",
        &["--limit", "0.005", "--x", "0"],
        &["x = 0", "--x"],
    ));
    v.push(exceed(
        "exceed --of daf at a support",
        &["--limit", "1.2", "--of", "daf", "--x", "0"],
        &["support"],
    ));
    v.push(exceed(
        "exceed --of daf of a coupled vehicle",
        &["--limit", "1.2", "--of", "daf", "--vehicle", "quarter-car"],
        &["DAF", "coupled vehicle"],
    ));
    v.push(exceed(
        "exceed on a road with random phases",
        &["--limit", "0.005", "--road", "rough"],
        &["random phases", "--phases fixed"],
    ));
    v.push(exceed(
        "exceed --x 41",
        &["--limit", "0.005", "--x", "41"],
        &["--x 41"],
    ));
    v.push(case("no command", &["frobnicate"], &["frobnicate"]));
    v
}

/// Files that are not model files, given to every command that reads one.
fn file_cases() -> Vec<Case> {
    let mut v = vec![];
    let commands: [(&str, &[&str]); 4] = [
        (
            "run",
            &[
                "run",
                "--out",
                "{dir}/out",
                "--samples",
                "4",
                "--model",
                "{dir}/m.vbi",
            ],
        ),
        ("derive", &["derive", "--model", "{dir}/m.vbi"]),
        ("check", &["check", "--model", "{dir}/m.vbi"]),
        (
            "paper",
            &["paper", "--out", "{dir}/out", "--model", "{dir}/m.vbi"],
        ),
    ];
    let bad_files: [(&str, Vec<u8>, &str); 5] = [
        (
            "binary",
            b"\x7fELF\x02\x01\x01\0\0\0".to_vec(),
            "m.vbi:1:8: a NUL byte",
        ),
        (
            "invalid UTF-8",
            b"param E = 1\nparam \xff = 2\n".to_vec(),
            "m.vbi:2:7: invalid UTF-8",
        ),
        (
            "Latin-1",
            b"# caf\xe9\nparam E = 1\n".to_vec(),
            "m.vbi:1:6: invalid UTF-8",
        ),
        ("empty", b"".to_vec(), "m.vbi:1:1"),
        (
            "a BOM and no response",
            b"\xEF\xBB\xBFparam E = 1\n".to_vec(),
            "m.vbi:1:1",
        ),
    ];
    for (cmd, args) in commands {
        for (what, bytes, needle) in &bad_files {
            let mut c = case(&format!("{cmd} --model {what}"), args, &[needle]);
            c.files.push(("m.vbi".into(), bytes.clone()));
            v.push(c);
        }
        v.push(case(
            &format!("{cmd} --model missing"),
            args,
            &["--model", "m.vbi"],
        ));
        #[cfg(unix)]
        {
            let args: Vec<&str> = args
                .iter()
                .map(|a| if *a == "{dir}/m.vbi" { "/dev/zero" } else { a })
                .collect();
            v.push(case(
                &format!("{cmd} --model /dev/zero"),
                &args,
                &["--model /dev/zero", "larger than"],
            ));
        }
        let args: Vec<&str> = args
            .iter()
            .map(|a| if *a == "{dir}/m.vbi" { "{dir}" } else { a })
            .collect();
        v.push(case(
            &format!("{cmd} --model a folder"),
            &args,
            &["--model", "folder"],
        ));
    }
    for (flag, name) in [("--formulas", "f.vbf"), ("--tables", "t.toml")] {
        let file = format!("{{dir}}/{name}");
        v.push(case(
            &format!("audit {flag} missing"),
            &["audit", "--out", "{dir}/out.md", flag, &file],
            &[flag],
        ));
        #[cfg(unix)]
        v.push(case(
            &format!("audit {flag} /dev/zero"),
            &["audit", "--out", "{dir}/out.md", flag, "/dev/zero"],
            &[flag, "larger than"],
        ));
        let mut c = case(
            &format!("audit {flag} binary"),
            &["audit", "--out", "{dir}/out.md", flag, &file],
            &[&format!("{name}:1:3: a NUL byte")],
        );
        c.files.push((name.into(), b"ab\0cd".to_vec()));
        v.push(c);
    }
    v
}

/// The model file without its comments (so that every mutation hits code).
fn code() -> String {
    MODEL
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The model file with `from` (its `n`-th occurrence, from 0) replaced by `to`.
fn mutate(from: &str, n: usize, to: &str) -> Option<String> {
    let model = code();
    let (pos, _) = model.match_indices(from).nth(n)?;
    Some(format!(
        "{}{to}{}",
        &model[..pos],
        &model[pos + from.len()..]
    ))
}

/// Mutated model files: every one is wrong, and the message must place it at `m.vbi:line:col`.
fn model_cases() -> Vec<Case> {
    let model = code();
    let mut texts: Vec<(String, String)> = vec![];
    // every name used in an expression, misspelt where it is used
    for name in [
        "omega", "omega_d", "Omega", "P", "zeta", "rho", "m_s", "m_u", "pi", "tau", "* g",
    ] {
        for n in 1..4 {
            if let Some(t) = mutate(name, n, &format!("{name}q")) {
                texts.push((format!("{name} misspelt ({n})"), t));
            }
        }
    }
    // every parenthesis, removed
    let parens = model.matches('(').count();
    for n in 0..parens {
        if let Some(t) = mutate("(", n, "") {
            texts.push((format!("'(' {n} removed"), t));
        }
    }
    for n in 0..model.matches(')').count() {
        if let Some(t) = mutate(")", n, "") {
            texts.push((format!("')' {n} removed"), t));
        }
    }
    // operators doubled, stray characters
    for (op, to) in [
        ("*", "**"),
        ("*", "* *"),
        ("/L", "//L"),
        ("+", "+ +*"),
        ("=", "=="),
        (",", ",,"),
    ] {
        for n in 0..3 {
            if let Some(t) = mutate(op, n, to) {
                texts.push((format!("{op} -> {to} ({n})"), t));
            }
        }
    }
    for (n, c) in ["@", "$", "`", "&", "!", "?", "{", "}"].iter().enumerate() {
        if let Some(t) = mutate("sqrt", n % 2, &format!("sqrt{c}")) {
            texts.push((format!("stray {c}"), t));
        }
    }
    // statements and values the checker refuses
    for (name, from, to) in [
        (
            "duplicate param",
            "param v ",
            "param v    = 5 [m/s]\nparam v ",
        ),
        ("negative cov", "cov 0.05", "cov -0.05"),
        ("cov nan", "cov 0.05", "cov nan"),
        ("huge mean", "= 3.2e10", "= 1e999"),
        (
            "309-digit mean",
            "= 3.2e10",
            &format!("= 1{}0", "0".repeat(309)),
        ),
        ("zero mean with a COV", "= 0.15   [m^4]", "= 0 [m^4]"),
        ("lognormal zero mean", "1600   [kg]", "0 [kg]"),
        (
            "division by zero",
            "let P       = (m_s + m_u) * g",
            "let P       = (m_s + m_u) * g / 0",
        ),
        ("unknown function", "sqrt(E*I/rho)", "cbrt(E*I/rho)"),
        ("min with 3 arguments", "min(t, L/v)", "min(t, L/v, 1)"),
        ("sum without index", "sum(j,", "sum(k,"),
        (
            "integral of nothing",
            "integral(tau, 0, min(t, L/v),",
            "integral(tau, 0,",
        ),
        (
            "a broken sum( argument",
            "sin(j*pi*x/L) *",
            "sin(j*pi*x/L) * *",
        ),
        (
            "second response",
            "response W",
            "response V = t\nresponse W",
        ),
        (
            "d on a bound variable",
            "sin(Omega*tau)))",
            "sin(Omega*tau) * d(x, tau)))",
        ),
        ("d of an unknown name", "d(W, t)", "d(Wx, t)"),
        ("d of order 0", "d(W, t, 2)", "d(W, t, 0)"),
        ("d of order 5", "d(W, t, 2)", "d(W, t, 5)"),
        ("d by a parameter", "d(W, x, 2)", "d(W, E, 2)"),
        ("d of a later response", "d(W, t)", "d(A, t)"),
        (
            "d in a let",
            "let P       = (m_s + m_u) * g",
            "let P       = (m_s + m_u) * g * d(x, x)",
        ),
        (
            "require two comparisons",
            "require zeta < 1",
            "require 0 < zeta < 1",
        ),
        ("require on t", "require zeta < 1", "require t < 1"),
        ("unit unclosed", "[kg]", "[kg"),
        ("bad number", "9.81", "9.8.1"),
        ("keyword typo", "param E", "parm E"),
        (
            "let before use",
            "let omega_d = omega",
            "let omega_d = omegaX",
        ),
        (
            "index outside sum",
            "response W = sum(j,",
            "response W = j + sum(j,",
        ),
    ] {
        if let Some(t) = mutate(from, 0, to) {
            texts.push((name.to_string(), t));
        }
    }
    // every response a let (the derived ones would use W as one)
    texts.push(("no response".into(), model.replace("response ", "let ")));
    // long and deep expressions
    let chain = vec!["x"; 5000].join(" + ");
    texts.push((
        "a 5000-term chain".into(),
        format!("{model}\nlet long = {chain}\n"),
    ));
    let deep = format!("{}x{}", "(".repeat(300), ")".repeat(300));
    texts.push((
        "300-deep nesting".into(),
        format!("{model}\nlet deep = {deep}\n"),
    ));
    let sins = format!("{}x{}", "sin(".repeat(300), ")".repeat(300));
    texts.push((
        "300 nested calls".into(),
        format!("{model}\nlet deep = {sins}\n"),
    ));
    // truncated inside the response
    let start = model.find("response W").expect("the model has a response");
    let end = model[start..]
        .find("require")
        .or_else(|| model[start..].find("\nresponse V"))
        .map_or(model.len(), |e| start + e);
    for k in 1..12 {
        let cut = start + (end - start) * k / 12;
        let cut = (cut..end)
            .find(|&i| model.is_char_boundary(i) && !model[..i].ends_with(')'))
            .unwrap_or(cut);
        texts.push((
            format!("truncated at {k}/12 of the response"),
            model[..cut].to_string(),
        ));
    }
    texts
        .into_iter()
        .map(|(name, text)| {
            let mut c = case(
                &format!("model: {name}"),
                &[
                    "run",
                    "--out",
                    "{dir}/out",
                    "--samples",
                    "4",
                    "--modes",
                    "2",
                    "--times",
                    "1.6",
                    "--model",
                    "{dir}/m.vbi",
                ],
                &[],
            );
            c.files.push(("m.vbi".into(), text.into_bytes()));
            c.located = Some("m.vbi".into());
            c
        })
        .collect()
}

/// Scenario files: each is wrong; the message names the file and the line or the key.
fn scenario_cases() -> Vec<Case> {
    let s = |name: &str, text: String, needles: &[&str], located: bool| {
        let mut c = case(
            &format!("scenario: {name}"),
            &["run", "--out", "{dir}/out", "--scenario", "{dir}/s.toml"],
            needles,
        );
        c.files.push(("s.toml".into(), text.into_bytes()));
        if located {
            c.located = Some("s.toml".into());
        }
        c
    };
    let base = SCENARIO;
    let mut v = vec![];
    // TOML that does not parse or does not fit the format: placed by the parser
    for (name, text) in [
        (
            "unclosed string",
            format!("{base}\n[param.E]\ndist = \"normal\n"),
        ),
        ("unclosed table", format!("{base}\n[param.E\nmean = 1\n")),
        ("unknown top key", format!("{base}\nsamples = 3\n")),
        ("unknown run key", base.replace("modes = 2", "mode = 2")),
        ("unknown param key", format!("{base}cv = 0.1\n")),
        (
            "unknown road key",
            format!("{base}\n[road]\nroughness = 1\n"),
        ),
        (
            "wrong type",
            base.replace("samples = 10", "samples = \"ten\""),
        ),
        (
            "negative samples",
            base.replace("samples = 10", "samples = -1"),
        ),
        ("negative modes", base.replace("modes = 2", "modes = -2")),
        ("float modes", base.replace("modes = 2", "modes = 2.5")),
        (
            "times not a list",
            base.replace("times = [1.6]", "times = 1.6"),
        ),
        (
            "duplicate key",
            base.replace("modes = 2", "modes = 2\nmodes = 3"),
        ),
        (
            "three names",
            format!("{base}\n[[correlation]]\nbetween = [\"E\", \"m_s\", \"I\"]\nr = 0.3\n"),
        ),
        (
            "one name",
            format!("{base}\n[[correlation]]\nbetween = [\"E\"]\nr = 0.3\n"),
        ),
        (
            "correlation without r",
            format!("{base}\n[[correlation]]\nbetween = [\"E\", \"m_s\"]\n"),
        ),
        ("dist unknown", format!("{base}dist = \"gamma\"\n")),
        ("road kind number", format!("{base}\n[road]\nkind = 1\n")),
        (
            "road harmonics string",
            format!("{base}\n[road]\nkind = \"rough\"\nharmonics = \"many\"\n"),
        ),
        ("garbage", "this is not toml at all".to_string()),
        ("a lone bracket", "[".to_string()),
    ] {
        v.push(s(name, text, &["s.toml"], true));
    }
    // settings that parse but are wrong: placed at their key, or named by it
    for (name, text, needle, located) in [
        ("unknown parameter", format!("{base}\n[param.Q]\nmean = 1\n"), "'Q'", true),
        ("negative sd", base.replace("sd = 120.0", "sd = -120.0"), "standard deviation", true),
        ("sd nan", base.replace("sd = 120.0", "sd = nan"), "standard deviation", true),
        ("sd and cov", format!("{base}cov = 0.1\n"), "sd or cov", true),
        ("mean inf", base.replace("mean = 1800.0", "mean = inf"), "mean", true),
        ("cov negative", base.replace("cov = 0.05", "cov = -0.05"), "COV", true),
        ("random unknown", base.replace("\"E\", \"m_s\"", "\"E\", \"ms\""), "'ms'", true),
        ("r = 2", format!("{base}\n[[correlation]]\nbetween = [\"E\", \"m_s\"]\nr = 2.0\n"), "[-1, 1]", true),
        ("r nan", format!("{base}\n[[correlation]]\nbetween = [\"E\", \"m_s\"]\nr = nan\n"), "[-1, 1]", true),
        ("self correlation", format!("{base}\n[[correlation]]\nbetween = [\"E\", \"E\"]\nr = 0.5\n"), "itself", true),
        ("correlation unknown", format!("{base}\n[[correlation]]\nbetween = [\"E\", \"Q\"]\nr = 0.5\n"), "'Q'", true),
        (
            "conflicting duplicate",
            format!("{base}\n[[correlation]]\nbetween = [\"E\", \"m_s\"]\nr = 0.3\n\n[[correlation]]\nbetween = [\"m_s\", \"E\"]\nr = 0.5\n"),
            "given twice",
            true,
        ),
        ("correlation not random", format!("{base}\n[[correlation]]\nbetween = [\"E\", \"I\"]\nr = 0.5\n"), "not random", false),
        (
            "not positive definite",
            "random = [\"E\", \"m_s\", \"I\"]\n[run]\nsamples = 4\nmodes = 2\ntimes = [1.6]\n\n[[correlation]]\nbetween = [\"E\", \"m_s\"]\nr = 0.9\n\n[[correlation]]\nbetween = [\"E\", \"I\"]\nr = 0.9\n\n[[correlation]]\nbetween = [\"m_s\", \"I\"]\nr = -0.9\n".to_string(),
            "positive definite",
            false,
        ),
        ("modes 0", base.replace("modes = 2", "modes = 0"), "modes", false),
        ("modes huge", base
                .replace("modes = 2", "modes = 4294967295")
                .replace("times = [1.6]", "t-end = 8.0"), "[run] modes = 4294967295", false),
        ("times negative", base.replace("times = [1.6]", "times = [-1.0, 1.6]"), "[run] times", false),
        ("dt negative", base.replace("times = [1.6]", "dt = -0.01"), "[run] dt = -0.01", false),
        ("t-end negative", base.replace("times = [1.6]", "t-end = -1.0"), "[run] t-end = -1", false),
        ("t-end huge", base.replace("times = [1.6]", "t-end = 1e9"), "[run] t-end = 1000000000", false),
        ("x nan", base.replace("modes = 2", "modes = 2\nx = nan"), "x", false),
        ("design unknown", base.replace("modes = 2", "modes = 2\ndesign = \"sobol\""), "design", false),
        ("vehicle unknown", base.replace("modes = 2", "modes = 2\nvehicle = \"bus\""), "[run] vehicle", false),
        ("quantity unknown", base.replace("modes = 2", "modes = 2\nquantity = \"speed\""), "[run] quantity", false),
        ("quantity and response", base.replace("modes = 2", "modes = 2\nvehicle = \"sprung-mass\"\nquantity = \"acceleration\"\nresponse = \"F_c\""), "both choose the response", false),
        ("step for the moving force", base.replace("modes = 2", "modes = 2\nstep = 0.001"), "step", false),
        ("step zero", base.replace("modes = 2", "modes = 2\nvehicle = \"quarter-car\"\nstep = 0.0"), "[run] step", false),
        ("lhs samples huge", base.replace("samples = 10", "samples = 4294967295\ndesign = \"lhs\""), "[run] samples = 4294967295", false),
        ("road kind", format!("{base}\n[road]\nkind = \"bumpy\"\n"), "[road] kind", false),
        ("road class", format!("{base}\n[road]\nkind = \"rough\"\nclass = \"Z\"\n"), "[road] class", false),
        ("road a_r negative", format!("{base}\n[road]\nkind = \"rough\"\na_r = -1.0\n"), "[road] a_r", false),
        ("road a_r huge", format!("{base}\n[road]\nkind = \"rough\"\na_r = 1e308\n"), "[road] a_r = 1e308", false),
        ("road harmonics 0", format!("{base}\n[road]\nkind = \"rough\"\nharmonics = 0\n"), "[road] harmonics = 0", false),
        ("road harmonics huge", format!("{base}\n[road]\nkind = \"rough\"\nharmonics = 10000000\n"), "[road] harmonics = 10000000", false),
        ("road both spectra", format!("{base}\n[road]\nkind = \"rough\"\nclass = \"B\"\na_r = 1e-6\n"), "one of them", false),
        ("road seed, random phases", format!("{base}\n[road]\nkind = \"rough\"\nseed = 3\n"), "[road] seed = 3", false),
        ("road rough settings on a smooth road", format!("{base}\n[road]\nclass = \"C\"\n"), "kind = \"rough\"", false),
        ("road phases", format!("{base}\n[road]\nkind = \"rough\"\nphases = \"some\"\n"), "[road] phases", false),
    ] {
        v.push(s(name, text, &["s.toml", needle], located));
    }
    // files that are not text
    for (name, bytes, needle) in [
        (
            "binary",
            b"cov = 0.1\n\0\0".to_vec(),
            "s.toml:2:1: a NUL byte",
        ),
        (
            "invalid UTF-8",
            b"cov = 0.1\n# \xff\n".to_vec(),
            "s.toml:2:3: invalid UTF-8",
        ),
    ] {
        let mut c = case(
            &format!("scenario: {name}"),
            &["run", "--out", "{dir}/out", "--scenario", "{dir}/s.toml"],
            &[needle],
        );
        c.files.push(("s.toml".into(), bytes));
        v.push(c);
    }
    v.push(case(
        "scenario missing",
        &["run", "--out", "{dir}/out", "--scenario", "{dir}/s.toml"],
        &["s.toml"],
    ));
    #[cfg(unix)]
    v.push(case(
        "scenario /dev/zero",
        &["run", "--out", "{dir}/out", "--scenario", "/dev/zero"],
        &["/dev/zero", "larger than"],
    ));
    v
}

/// Every case of the suite.
fn all_cases() -> Vec<Case> {
    let mut v = flag_cases();
    v.extend(file_cases());
    v.extend(model_cases());
    v.extend(scenario_cases());
    v
}

/// A fresh folder for one case.
fn scratch(name: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::SeqCst);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("hostile_{name}_{n}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// The case's folder prepared: its files written; returns the arguments with `{dir}` replaced.
fn prepare(c: &Case, dir: &Path) -> Vec<String> {
    for (name, bytes) in &c.files {
        std::fs::write(dir.join(name), bytes).expect("input file");
    }
    let d = dir.display().to_string();
    c.args.iter().map(|a| a.replace("{dir}", &d)).collect()
}

/// Whether `message` places an error at `NAME:line:col` (`NAME` a file name ending the path).
fn is_located(message: &str, name: &str) -> bool {
    message.match_indices(&format!("{name}:")).any(|(i, m)| {
        let rest = &message[i + m.len()..];
        let mut parts = rest.splitn(3, ':');
        let line = parts.next().unwrap_or("");
        let col = parts.next().unwrap_or("");
        !line.is_empty()
            && line.chars().all(|c| c.is_ascii_digit())
            && !col.is_empty()
            && col.chars().all(|c| c.is_ascii_digit())
            && line != "0"
    })
}

/// What went wrong with a case, if anything.
fn judge(c: &Case, dir: &Path, code: Option<i32>, stderr: &str) -> Option<String> {
    if code != Some(2) {
        return Some(format!("exit code {code:?}, not 2: {stderr}"));
    }
    if stderr.contains("panicked") {
        return Some(format!("panicked: {stderr}"));
    }
    let d = dir.display().to_string();
    for n in &c.needles {
        let n = n.replace("{dir}", &d);
        if !stderr.contains(&n) {
            return Some(format!("the message lacks {n:?}: {stderr}"));
        }
    }
    if let Some(name) = &c.located {
        if !is_located(stderr, name) {
            return Some(format!(
                "the message does not place it at {name}:line:col: {stderr}"
            ));
        }
    }
    if stderr.matches("error: ").count() > 1 && stderr.contains("error: error") {
        return Some(format!("a doubled 'error:' prefix: {stderr}"));
    }
    if stderr.lines().count() > 40 {
        return Some(format!("{} lines of messages", stderr.lines().count()));
    }
    let inputs: BTreeSet<String> = c.files.iter().map(|f| f.0.clone()).collect();
    let present: BTreeSet<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    if present != inputs {
        return Some(format!("files written: {present:?}"));
    }
    None
}

#[test]
fn every_hostile_input_is_refused_clearly_and_writes_nothing() {
    let cases = all_cases();
    assert!(cases.len() >= 300, "{} cases", cases.len());
    let mut bad = vec![];
    for c in &cases {
        let dir = scratch("case");
        let args = prepare(c, &dir);
        let start = std::time::Instant::now();
        let out = vbi::cli::run_in_process(std::iter::once("vbi".to_string()).chain(args));
        if std::env::var_os("VBI_HOSTILE_TIMES").is_some() {
            eprintln!("{:.3} s {}", start.elapsed().as_secs_f64(), c.name);
        }
        if let Some(why) = judge(c, &dir, Some(i32::from(out.code)), &out.stderr) {
            bad.push(format!("{}: {why}", c.name));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(
        bad.is_empty(),
        "{} of {} hostile inputs handled badly:\n{}",
        bad.len(),
        cases.len(),
        bad.join("\n")
    );
}

#[test]
fn the_doubled_prefix_and_the_flood_of_errors_are_gone() {
    let dir = scratch("flood");
    // two thousand unused lets after one real error: one line, the real error
    let mut text = String::from(MODEL);
    for k in 0..2000 {
        text.push_str(&format!("let unused{k} = 1\n"));
    }
    text.push_str("let broken = sum(j,\n");
    std::fs::write(dir.join("m.vbi"), &text).expect("model");
    let m = dir.join("m.vbi").display().to_string();
    let out = vbi::cli::run_in_process(["vbi", "derive", "--model", &m]);
    assert_eq!(out.code, 2);
    assert!(!out.stderr.contains("never used"), "{}", out.stderr);
    assert_eq!(out.stderr.matches("error: ").count(), 1, "{}", out.stderr);
    assert!(!out.stderr.contains("error: error"), "{}", out.stderr);
    // only unused lets: at most MAX_ERRORS_SHOWN lines and a count of the rest
    let mut text = String::from(MODEL);
    for k in 0..2000 {
        text.push_str(&format!("let unused{k} = 1\n"));
    }
    std::fs::write(dir.join("m.vbi"), &text).expect("model");
    let out = vbi::cli::run_in_process(["vbi", "derive", "--model", &m]);
    assert_eq!(out.code, 2);
    let lines = out.stderr.lines().count();
    assert_eq!(lines, vbi::cli::MAX_ERRORS_SHOWN + 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("and 1980 more errors"),
        "{}",
        out.stderr
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_flat_sum_of_300_terms_compiles() {
    let terms = vec!["m_s"; 300].join(" + ");
    let text = MODEL.replace(
        "let P       = (m_s + m_u) * g",
        &format!("let P = ({terms} + m_u) * g / 300"),
    );
    assert_ne!(text, MODEL);
    vbi_core::Engine::from_source(&text, "m.vbi").expect("a long flat sum is fine");
}

#[test]
#[ignore = "a measurement against another binary: VBI_HOSTILE_BIN=/path/to/vbi"]
fn count_against_another_binary() {
    let Ok(bin) = std::env::var("VBI_HOSTILE_BIN") else {
        return;
    };
    let cases = all_cases();
    let mut good = 0;
    for c in &cases {
        let dir = scratch("other");
        let args = prepare(c, &dir);
        // at most 8 GB of memory and 20 s each
        let mut child = std::process::Command::new("sh")
            .arg("-c")
            .arg("ulimit -v 8000000; exec \"$@\"")
            .arg("sh")
            .arg(&bin)
            .args(&args)
            .current_dir(&dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("runs");
        let start = std::time::Instant::now();
        let code = loop {
            if let Some(s) = child.try_wait().expect("waits") {
                break s.code();
            }
            if start.elapsed().as_secs() > 20 {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let mut stderr = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut stderr);
        }
        match judge(c, &dir, code, &stderr) {
            None => good += 1,
            Some(why) => println!(
                "BAD {}: {}",
                c.name,
                why.chars().take(300).collect::<String>()
            ),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    println!("hostile inputs: {}, handled well: {good}", cases.len());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// A model file with a random byte range replaced by random text is either a model or
    /// refused with every message placed at `m.vbi:line:col`; never a panic.
    #[test]
    fn mutated_model_files_never_panic(start in 0usize..2000, len in 0usize..40, junk in "[ -~\n]{0,20}") {
        let start = start.min(MODEL.len());
        let end = (start + len).min(MODEL.len());
        let (start, end) = ((0..=start).rev().find(|&i| MODEL.is_char_boundary(i)).unwrap_or(0),
                            (end..=MODEL.len()).find(|&i| MODEL.is_char_boundary(i)).unwrap_or(MODEL.len()));
        let text = format!("{}{junk}{}", &MODEL[..start], &MODEL[end..]);
        if let Err(e) = vbi_core::Engine::from_source(&text, "m.vbi") {
            let m = e.to_string();
            for line in m.lines() {
                prop_assert!(is_located(line, "m.vbi"), "{line}");
            }
        }
    }

    /// Random scenario texts (lines drawn from valid and invalid ones) are parsed or refused
    /// with the file named; resolving a parsed one never panics.
    #[test]
    fn random_scenario_files_never_panic(lines in proptest::collection::vec(prop_oneof![
        Just("cov = 0.1".to_string()),
        Just("random = [\"E\", \"m_s\"]".to_string()),
        Just("[run]".to_string()),
        Just("modes = 2".to_string()),
        Just("samples = 0".to_string()),
        Just("times = [1.6]".to_string()),
        Just("[param.m_s]".to_string()),
        Just("[param.E]".to_string()),
        Just("[road]".to_string()),
        Just("kind = \"rough\"".to_string()),
        Just("harmonics = 8".to_string()),
        Just("[[correlation]]".to_string()),
        Just("between = [\"E\", \"m_s\"]".to_string()),
        Just("r = 0.3".to_string()),
        Just("mean = 0.0".to_string()),
        Just("sd = 1.0".to_string()),
        "[a-z_=\\[\\]\" .0-9-]{0,16}",
    ], 0..12)) {
        let text = lines.join("\n");
        let path = Path::new("s.toml");
        match vbi_core::analysis::study::parse_scenario(&text, path) {
            Err(e) => prop_assert!(e.to_string().contains("s.toml"), "{e}"),
            Ok(spec) => {
                let spec = vbi_core::StudySpec {
                    scenario: spec,
                    scenario_path: Some(path.to_path_buf()),
                    scenario_text: Some(text.clone()),
                    samples: Some(0),
                    ..vbi_core::StudySpec::default()
                };
                let _ = spec.resolve(&vbi::models::smooth_road::MODEL);
            }
        }
    }
}

#[test]
fn two_identical_runs_without_timings_write_identical_files() {
    let dir = scratch("identical");
    let out = dir.join("out").display().to_string();
    let args = [
        "vbi",
        "run",
        "--out",
        &out,
        "--samples",
        "1",
        "--times",
        "1.6",
        "--modes",
        "2",
        "--no-timings",
    ];
    let read = |name: &str| std::fs::read(dir.join("out").join(name)).expect(name);
    assert_eq!(vbi::cli::run_in_process(args).code, 0);
    let first: Vec<Vec<u8>> = ["summary.json", "table.txt", "history.csv"]
        .map(read)
        .to_vec();
    assert_eq!(vbi::cli::run_in_process(args).code, 0);
    let second: Vec<Vec<u8>> = ["summary.json", "table.txt", "history.csv"]
        .map(read)
        .to_vec();
    assert_eq!(first, second, "identical runs, identical files");
    let table = String::from_utf8(first[1].clone()).expect("utf-8");
    // one Monte Carlo sample: the SD and the intervals are undefined, never 0 or "inf"
    assert!(!table.contains("inf"), "{table}");
    assert!(!table.contains("timing"), "{table}");
    let json: serde_json::Value = serde_json::from_slice(&first[0]).expect("json");
    assert!(json["timing_ms"].is_null());
    assert!(json["sd"]["mc"][0].is_null(), "{}", json["sd"]["mc"]);
    assert!(json["mc"]["mean_ci95"][0].is_null());
    // no temporary file is left
    let names: Vec<String> = std::fs::read_dir(dir.join("out"))
        .expect("folder")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn finite_differences_at_a_bound_are_skipped_not_fatal() {
    let dir = scratch("bound");
    let out = dir.join("out").display().to_string();
    let args = [
        "vbi",
        "run",
        "--out",
        &out,
        "--samples",
        "0",
        "--times",
        "1.6",
        "--modes",
        "2",
        "--x",
        "40",
        "--random",
        "L",
        "--format",
        "json",
        "--no-timings",
    ];
    assert_eq!(vbi::cli::run_in_process(args).code, 0);
    let json: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("out").join("summary.json")).expect("summary"),
    )
    .expect("json");
    assert!(json["mean"]["fd_first_order"].is_null());
    assert!(json["sd"]["second_order"].is_array());
    let warnings = json["warnings"].to_string();
    assert!(
        warnings.contains("finite differences skipped"),
        "{warnings}"
    );
    assert!(warnings.contains("L = 39.996"), "{warnings}");
    let _ = std::fs::remove_dir_all(&dir);
}
