//! The paper audit (`vbi_core::audit`) against the generated smooth-road kernels: the hand-written
//! formulas agree, deliberately broken copies differ with the right diagnosis, bad input gives
//! `file:line:col` diagnostics, and a snapshot of the markdown report of the paper's formulas and
//! tables.
//!
//! The interpreter's quadrature over modes is slow in debug builds, so the tests use a short time
//! history; `vbi audit` uses t = 0.1, 0.2, ..., 8 s.

use std::path::PathBuf;

use vbi::models::smooth_road::{MODEL, SOURCE};
use vbi_core::audit::{self, AuditError, AuditOptions, AuditReport, ModelSource, Verdict};

fn formulas_path() -> PathBuf {
    PathBuf::from("model/paper_formulas.vbf")
}

fn tables_path() -> PathBuf {
    PathBuf::from("model/paper_tables.toml")
}

/// A short history: the tables' times and a few after the vehicle has left at some points.
fn options() -> AuditOptions {
    AuditOptions {
        times: vec![0.4, 1.6, 2.8, 3.6, 4.4, 6.0, 7.6],
        ..AuditOptions::default()
    }
}

/// A formulas file in the temp directory (the model is passed in the options).
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> Self {
        let path = std::env::temp_dir().join(format!("vbi-audit-{}-{name}", std::process::id()));
        std::fs::write(&path, text).expect("write temp file");
        TempFile(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn run_text(name: &str, text: &str) -> Result<AuditReport, AuditError> {
    let f = TempFile::new(name, text);
    let opts = AuditOptions {
        model: Some(ModelSource {
            text: SOURCE.to_string(),
            file: "model/smooth_road.vbi".into(),
        }),
        ..options()
    };
    audit::run(&MODEL, &f.0, &tables_path(), &opts)
}

fn find<'a>(r: &'a AuditReport, label: &str) -> &'a audit::FormulaResult {
    r.formulas
        .iter()
        .find(|f| f.equation == label)
        .unwrap_or_else(|| panic!("no formula {label}"))
}

const HELPERS: &str = "\
let omega   = (j*pi/L)^2 * sqrt(E*I/rho)
let omega_d = omega * sqrt(1 - zeta^2)
let Omega   = j*pi*v/L
let P       = (m_s + m_u) * g
let omega_df = exp(-zeta*omega*(t - tau)) *
    ((t - tau)*cos(omega_d*(t - tau)) - (1 + zeta*omega*(t - tau))*sin(omega_d*(t - tau))/omega_d)
let omega_dW_domega =
    sum(j, sin(j*pi*x/L) * (-2*P/(rho*L)) * integral(tau, 0, min(t, L/v), omega_df*sin(Omega*tau)))
";

#[test]
fn broken_copies_differ_with_the_right_diagnosis() {
    let text = format!(
        "{HELPERS}\
formula good hand dW/dm_s = W/(m_s + m_u)
formula flipped hand dW/dm_s = -W/(m_s + m_u)
formula doubled hand dW/dm_u = 2*W/(m_s + m_u)
formula no_E hand dW/dE = omega_dW_domega/2
formula extra_rho hand dW/dm_s = W/((m_s + m_u)*rho)
formula as_W hand dW/dm_s = -2*W
formula upto_t hand W = sum(j, sin(j*pi*x/L) * (-2*P/(rho*L*omega_d)) *
    integral(tau, 0, t, exp(-zeta*omega*(t - tau))*sin(omega_d*(t - tau))*sin(Omega*tau)))
formula good_again hand dW/dm_u = W/(m_u + m_s)
"
    );
    let r = run_text("broken.vbf", &text).expect("audit runs");
    let good = find(&r, "good");
    assert_eq!(good.verdict, Verdict::Agrees, "{good:?}");
    assert!(good.max_rel_diff.unwrap() < 1e-9, "{good:?}");

    let flipped = find(&r, "flipped");
    assert_eq!(flipped.verdict, Verdict::Differs);
    assert_eq!(
        flipped.diagnosis,
        "constant ratio -1 to dW/dm_s: sign flipped"
    );
    let doubled = find(&r, "doubled");
    assert_eq!(doubled.verdict, Verdict::Differs);
    assert_eq!(doubled.diagnosis, "constant ratio 2 to dW/dm_u: factor 2");
    assert!((doubled.max_rel_diff.unwrap() - 1.0).abs() < 1e-9);

    let no_e = find(&r, "no_E");
    assert_eq!(no_e.verdict, Verdict::Differs);
    assert_eq!(
        no_e.diagnosis, "extra factor E (formula = dW/dE × E)",
        "{no_e:?}"
    );
    let extra = find(&r, "extra_rho");
    assert_eq!(
        extra.diagnosis,
        "missing factor rho (formula = dW/dm_s / rho)"
    );

    let as_w = find(&r, "as_W");
    assert!(
        as_w.diagnosis
            .contains("constant ratio -2 to W: sign flipped and factor 2"),
        "{as_w:?}"
    );
    // integrating to t rather than min(t, L/v) is right until the vehicle leaves the span
    let upto_t = find(&r, "upto_t");
    assert_eq!(upto_t.verdict, Verdict::Differs);
    assert!(
        upto_t
            .diagnosis
            .contains("while the vehicle is on the span"),
        "{upto_t:?}"
    );
    // the same values as an earlier formula
    assert_eq!(find(&r, "good_again").verdict, Verdict::Agrees);
    assert!(find(&r, "doubled")
        .diagnosis
        .starts_with("constant ratio 2"));
}

#[test]
fn the_formulas_file_passes_its_hand_formulas() {
    let r = audit::run(&MODEL, &formulas_path(), &tables_path(), &options()).expect("audit runs");
    let hand: Vec<_> = r
        .formulas
        .iter()
        .filter(|f| f.source == audit::Source::Hand)
        .collect();
    assert!(hand.len() >= 6);
    for f in hand {
        assert_eq!(f.verdict, Verdict::Agrees, "{f:?}");
        assert!(f.max_rel_diff.unwrap() < 1e-6, "{f:?}");
    }
    // eq 28 repeats eq 27
    assert!(find(&r, "eq28")
        .diagnosis
        .contains("prints the same right-hand side as eq27"));

    let json: serde_json::Value = serde_json::from_str(&r.to_json()).expect("valid json");
    let first = &json["formulas"][0];
    for key in [
        "equation",
        "source",
        "with_respect_to",
        "verdict",
        "max_rel_diff",
        "diagnosis",
    ] {
        assert!(first.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["tables"].as_array().map(Vec::len), Some(7 * 2 * 4));

    // (`vbi audit` without --formulas and --tables, on the built-in copies, gives the same
    // report: `cli_run::audit_runs_outside_the_repository`)

    // the rough-road formulas, against the rough-road model on the audit's road
    let rough = rough_audit();
    assert_eq!(rough.model, "rough_road");
    assert!(rough.road.as_ref().is_some_and(|road| road.rms > 1e-3));
    let hand: Vec<_> = rough
        .formulas
        .iter()
        .filter(|f| f.source == audit::Source::Hand)
        .collect();
    assert!(hand.len() >= 4);
    for f in hand {
        assert_eq!(f.verdict, Verdict::Agrees, "{f:?}");
    }
    for eq in [
        "eq29", "eq31", "eq32", "eq33", "eq34", "eq35", "eq36", "eq37", "eq38", "eq39",
    ] {
        let f = rough
            .formulas
            .iter()
            .find(|f| f.equation == eq)
            .unwrap_or_else(|| panic!("no formula {eq}"));
        assert_eq!(f.verdict, Verdict::Differs, "{f:?}");
    }
    let eq36 = rough.formulas.iter().find(|f| f.equation == "eq36");
    assert!(eq36.is_some_and(|f| f
        .diagnosis
        .contains("prints the same right-hand side as eq35")));

    let mut r = r;
    r.other_models.push(rough);
    let json: serde_json::Value = serde_json::from_str(&r.to_json()).expect("valid json");
    assert_eq!(json["other_models"][0]["model"], "rough_road");
    insta::assert_snapshot!("paper_report", r.to_markdown());
}

/// The rough-road formulas as `vbi audit` runs them (the built-in file and model).
fn rough_audit() -> audit::ModelAudit {
    audit::run_formulas(
        &vbi::models::rough_road::MODEL,
        audit::Input::Text {
            text: vbi::cli::tools::PAPER_FORMULAS_ROUGH,
            name: "model/paper_formulas_rough.vbf",
        },
        &AuditOptions {
            model: Some(ModelSource {
                text: vbi::models::rough_road::SOURCE.to_string(),
                file: "model/rough_road.vbi".into(),
            }),
            ..options()
        },
    )
    .expect("audit of the rough-road formulas runs")
}

/// The reference of `dW/dphi` is the derivative by a common phase shift: against central
/// differences of the kernels on the profile shifted by +-h.
#[test]
fn the_phase_reference_is_the_derivative_by_a_common_phase_shift() {
    use vbi::models::rough_road;
    use vbi_core::{evaluate, Kernels, Request};
    let road = audit::audit_road(40.0, 2011).expect("road");
    let p = rough_road::MODEL.plan().means();
    let times = [0.8, 2.4, 4.0, 6.0];
    let req = Request::new(&p, 20.0, &times, 10);
    let reference = audit::phase_reference(&rough_road::MODEL, &req, &road).expect("reference");
    let h = 1e-4;
    let at = |s: f64| {
        let moved = road.shifted(s);
        evaluate(&rough_road::MODEL, &req.with_road(Some(&moved)))
            .expect("evaluate")
            .values()
    };
    let (plus, minus) = (at(h), at(-h));
    let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 1e-6, "the roughness moves the response: {scale}");
    for ((r, a), b) in reference.iter().zip(&plus).zip(&minus) {
        let fd = (a - b) / (2.0 * h);
        assert!((r - fd).abs() <= 1e-6 * scale, "{r} vs {fd}");
    }
}

#[test]
fn a_formulas_text_naming_a_model_file_needs_the_model_text() {
    let err = audit::run_inputs(
        &MODEL,
        audit::Input::Text {
            text: "model \"smooth_road.vbi\"\nformula a hand W = W\n",
            name: "built-in.vbf",
        },
        audit::Input::File(&tables_path()),
        &options(),
    )
    .expect_err("no folder to find the model in");
    let msg = err.to_string();
    assert!(
        msg.contains("built-in.vbf names the model file \"smooth_road.vbi\""),
        "{msg}"
    );
}

fn errors(text: &str) -> String {
    match run_text("bad.vbf", text) {
        Err(AuditError::Input(d)) => {
            let tmp = std::env::temp_dir()
                .join(format!("vbi-audit-{}-bad.vbf", std::process::id()))
                .display()
                .to_string();
            d.to_string().replace(&tmp, "f.vbf")
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("no error for {text}"),
    }
}

#[test]
fn bad_formulas_give_file_line_col() {
    let cases = [
        (
            "formula a hand W = W*omegaa",
            "f.vbf:1:22: error: unknown name 'omegaa'",
        ),
        (
            "\nformula a hand dW/dEE = W",
            "f.vbf:2:16: error: 'EE' is not a parameter of the model (did you mean 'E'?); \
             parameters: L, I, zeta, E, rho, m_s, m_u, v",
        ),
        (
            "formula a hand W = W + zetta",
            "f.vbf:1:24: error: unknown name 'zetta' (did you mean 'zeta'?)",
        ),
        (
            "let S = sin(j*pi*x/L)\nformula a hand W = S",
            "f.vbf:1:13: error: index 'j' is used outside sum(j, ...) (in helper 'S', used at line 2:20)",
        ),
        (
            "let S = exp(tau)\nformula a hand W = sum(j, S)",
            "f.vbf:1:13: error: unknown name 'tau' ('tau' is only defined inside integral(tau, ...)) \
             (in helper 'S', used at line 2:27)",
        ),
        (
            "formula a paper W = 2 *",
            "f.vbf:1:24: error: expected an expression after '*', found end of input",
        ),
        (
            "formula a book W = W",
            "f.vbf:1:11: error: unknown source 'book'; expected 'paper' or 'hand'",
        ),
        (
            "formula a hand V = W",
            "f.vbf:1:16: error: unknown quantity 'V'; expected the mean 'W' or a derivative 'dW/d<parameter>'",
        ),
        (
            "needs r: roughness\nformula a paper W = W*r",
            "f.vbf:2:23: error: 'r' needs roughness, which the engine does not have yet; mark the formula 'deferred'",
        ),
        (
            "W = 1",
            "f.vbf:1:1: error: expected a statement (model, needs, let, formula), found 'W'",
        ),
        (
            "formula a hand W = omega",
            "f.vbf:1:20: error: unknown name 'omega' ('omega' is defined by the model, whose 'let's \
             are not visible here; define a helper with 'let omega = ...')",
        ),
    ];
    for (text, want) in cases {
        assert_eq!(errors(text), want, "{text}");
    }
    // several errors at once, in file order
    let got = errors("formula a hand W = W*q1\nformula b hand W = W*q2\n");
    assert_eq!(got.lines().count(), 2, "{got}");
}

#[test]
fn bad_tables_give_file_line_col() {
    let bad = TempFile::new(
        "bad_tables.toml",
        "x = 20.0\ntimes = [1.6]\n[[table]]\nnumber = 3\nrandom = [\"m_z\"]\ncov = 0.05\n\
         rows = [{ method = \"RVFMM\", sd = [1.0, 2.0] }]\n",
    );
    let f = TempFile::new("ok.vbf", "formula a hand W = W\n");
    let opts = AuditOptions {
        model: Some(ModelSource {
            text: SOURCE.to_string(),
            file: "smooth_road.vbi".into(),
        }),
        ..options()
    };
    let err = audit::run(&MODEL, &f.0, &bad.0, &opts).expect_err("bad tables");
    let msg = err.to_string();
    assert!(
        msg.contains(":5:11: error: table 3: 'm_z' is not a parameter"),
        "{msg}"
    );
    assert!(
        msg.contains(":7:34: error: table 3: row 'RVFMM' has 2 values but 'times' has 1"),
        "{msg}"
    );
}

/// The whole audit at the default settings (slow in debug): `cargo test --release --test suite audit::
/// -- --ignored --nocapture` prints the report.
#[test]
#[ignore]
fn full_report() {
    let t = std::time::Instant::now();
    let r = audit::run(
        &MODEL,
        &formulas_path(),
        &tables_path(),
        &AuditOptions::default(),
    )
    .expect("audit runs");
    println!("{}", r.to_markdown());
    eprintln!("{:?}", t.elapsed());
}
