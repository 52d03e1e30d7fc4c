//! `vbi derive`, `vbi check` and `vbi audit`.

use vbi_core::analysis::{midspan, Grid, Scenario, Surface};
use vbi_core::codegen::module as expand;
use vbi_core::symbolic::print;
use vbi_core::{evaluate, Order, Request};

use vbi_core::analysis::limits::{Size, Workload};
use vbi_core::analysis::Num;

use super::fmt::{sci, table};
use super::{CheckArgs, CliError, DeriveArgs, Model};

/// `vbi derive`: the response and its derivatives as formulas (text or LaTeX), or the generated
/// Rust kernels.
pub fn derive(args: &DeriveArgs) -> Result<(), CliError> {
    let engine = Model::load(&args.model)?.engine()?;
    let text = if args.rust {
        expand::pretty(&engine).map_err(CliError::Failure)?
    } else {
        print::listing(&engine.ir().graph, &engine.outputs(), args.latex)
    };
    print!("{text}");
    if !text.ends_with('\n') {
        println!();
    }
    Ok(())
}

/// The largest relative step of `vbi check --step`.
pub const MAX_CHECK_STEP: f64 = 0.1;

/// The most random points of `vbi audit --points`.
pub const MAX_AUDIT_POINTS: usize = 1000;

/// The most modes of `vbi audit --modes`.
pub const MAX_AUDIT_MODES: u32 = 1000;

/// One parameter's comparison: rows of `(t, generated, finite difference)` and the largest
/// difference relative to the largest |derivative|.
pub struct CheckResult {
    /// The parameter.
    pub name: String,
    /// The central-difference step.
    pub step: f64,
    /// `(t, generated, finite difference)`.
    pub rows: Vec<(f64, f64, f64)>,
    /// `max |generated - fd|` over the larger of `max |generated|` and the largest scaled
    /// sensitivity `max |dW/dq q|` (every parameter) divided by `|p|`.
    pub max_rel: f64,
}

/// Compares the generated gradient with central differences `(W(p + h) - W(p - h)) / 2h`,
/// `h = step * |p|` (or `step` for a zero mean), for every parameter.
pub fn compute_check(args: &CheckArgs) -> Result<(Vec<CheckResult>, Grid), CliError> {
    let model = Model::load(&args.model)?;
    let k = model.kernels();
    let mut sc = Scenario::from_plan(k.plan());
    if let Some(v) = args.v {
        sc.set_mean("v", v)?;
    }
    let x = match args.x {
        Some(x) => x,
        None => midspan(&sc)
            .ok_or_else(|| CliError::Input("the model has no parameter L: give --x".into()))?,
    };
    if !(args.step.is_finite() && args.step > 0.0 && args.step <= MAX_CHECK_STEP) {
        return Err(CliError::Input(format!(
            "--step {}: the relative step of the central differences must be a positive number \
             of at most {MAX_CHECK_STEP} (default 1e-6; each parameter p is moved by step * |p|, \
             so a step of 1 moves it to 0)",
            Num(args.step)
        )));
    }
    if !(args.tol.is_finite() && args.tol > 0.0) {
        return Err(CliError::Input(format!(
            "--tol {}: the tolerance must be a positive finite number (default 1e-5)",
            Num(args.tol)
        )));
    }
    if let Some(&t) = args.times.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        return Err(CliError::Input(format!(
            "--times: the time {} s is not a finite number >= 0 (t = 0 is when the vehicle enters \
             the span)",
            Num(t)
        )));
    }
    let n = sc.params.len() as f64;
    Workload {
        points: args.times.len() as f64,
        modes: f64::from(args.modes),
        steps: 0.0,
        harmonics: 0.0,
        random: n,
        value_evaluations: 2.0 * n,
        derivative_evaluations: 1.0 + n,
        stored_samples: 0.0,
        sizes: vec![
            Size {
                label: format!("--modes {}", args.modes),
                value: f64::from(args.modes),
                default: f64::from(vbi_core::analysis::DEFAULT_MODES),
                fix: "use fewer modes (--modes)".into(),
            },
            Size {
                label: format!("--times ({} times)", args.times.len()),
                value: args.times.len() as f64,
                default: 4.0,
                fix: "give fewer times".into(),
            },
        ],
    }
    .check()?;
    let grid = Grid {
        x,
        times: args.times.clone(),
        modes: args.modes,
        road: Surface::Smooth,
        response: 0,
        step: None,
    };
    if !x.is_finite() {
        return Err(CliError::Input(format!(
            "--x {}: the position must be a finite number of metres",
            Num(x)
        )));
    }
    grid.validate()?;
    let p = sc.means();
    let eval = |order: Order, q: &[f64]| {
        let req = Request::new(q, x, &grid.times, grid.modes).with_order(order);
        evaluate(k, &req).map_err(|e| CliError::Input(e.to_string()))
    };
    let gen = eval(Order::Gradient, &p)?;
    // the largest scaled sensitivity |dW/dq * q| over every parameter and time: a derivative's
    // error is measured against at least this, per unit of its own parameter, so that a
    // parameter whose influence is at the rounding of W (a coupled vehicle's tyre damping) is
    // not failed for the noise of its differences
    let influence = (0..p.len())
        .flat_map(|i| (0..grid.times.len()).map(move |ti| (i, ti)))
        .fold(0.0f64, |m, (i, ti)| {
            m.max((gen.row(ti)[1 + i] * p[i]).abs())
        });
    let mut out = vec![];
    for (i, meta) in sc.params.iter().enumerate() {
        let h = if p[i] != 0.0 {
            args.step * p[i].abs()
        } else {
            args.step
        };
        let (mut up, mut down) = (p.clone(), p.clone());
        up[i] += h;
        down[i] -= h;
        // a point the model refuses is one the user never gave: say where it comes from
        let at_point = |q: &[f64], sign: &str| {
            eval(Order::Value, q).map_err(|e| {
                CliError::Input(format!(
                    "the finite-difference point {} = {} (the mean {} {sign} --step {} times \
                     |{}|) is outside the model's domain: {e}; give a smaller --step",
                    meta.name,
                    Num(q[i]),
                    Num(p[i]),
                    Num(args.step),
                    meta.name
                ))
            })
        };
        let (wu, wd) = (at_point(&up, "+")?.values(), at_point(&down, "-")?.values());
        let rows: Vec<(f64, f64, f64)> = grid
            .times
            .iter()
            .enumerate()
            .map(|(ti, &t)| (t, gen.row(ti)[1 + i], (wu[ti] - wd[ti]) / (2.0 * h)))
            .collect();
        let floor = if p[i] != 0.0 {
            influence / p[i].abs()
        } else {
            0.0
        };
        let scale = rows.iter().fold(floor, |m, r| m.max(r.1.abs()));
        let diff = rows.iter().fold(0.0f64, |m, r| m.max((r.1 - r.2).abs()));
        let max_rel = if scale > 0.0 { diff / scale } else { diff };
        out.push(CheckResult {
            name: meta.name.clone(),
            step: h,
            rows,
            max_rel,
        });
    }
    Ok((out, grid))
}

/// The tables of [`compute_check`].
pub fn render_check(results: &[CheckResult], grid: &Grid, tol: f64) -> String {
    let mut out = format!(
        "generated gradient vs central finite differences at x = {} m, {} modes (scale of \
         dW/dp: the larger of max |dW/dp| and max over q of |dW/dq q| / |p|)\n",
        grid.x, grid.modes
    );
    for r in results {
        out.push_str(&format!(
            "\ndW/d{} (step {}): largest difference {} of its scale [{}]\n",
            r.name,
            sci(r.step),
            sci(r.max_rel),
            if r.max_rel <= tol { "ok" } else { "FAIL" }
        ));
        let mut rows = vec![vec![
            "  t [s]".to_string(),
            "generated".into(),
            "finite difference".into(),
            "difference".into(),
        ]];
        for &(t, g, f) in &r.rows {
            rows.push(vec![format!("  {t}"), sci(g), sci(f), sci(g - f)]);
        }
        out.push_str(&table(&rows));
    }
    out
}

/// `vbi check`: exit code 1 if a difference exceeds `--tol`.
pub fn check(args: &CheckArgs) -> Result<(), CliError> {
    let (results, grid) = compute_check(args)?;
    print!("{}", render_check(&results, &grid, args.tol));
    let bad: Vec<&str> = results
        .iter()
        .filter(|r| r.max_rel > args.tol)
        .map(|r| r.name.as_str())
        .collect();
    if bad.is_empty() {
        println!(
            "\nall {} derivatives agree within {}",
            results.len(),
            args.tol
        );
        Ok(())
    } else {
        Err(CliError::Failure(format!(
            "derivatives differing from finite differences by more than {}: {}",
            args.tol,
            bad.join(", ")
        )))
    }
}

/// The formulas `vbi audit` checks without `--formulas`: the repository's
/// `model/paper_formulas.vbf`, compiled in so that the command runs from any directory.
pub const PAPER_FORMULAS: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/model/paper_formulas.vbf"
));
/// The rough-road formulas `vbi audit` checks without `--rough-formulas`: the repository's
/// `model/paper_formulas_rough.vbf`, built in.
pub const PAPER_FORMULAS_ROUGH: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/model/paper_formulas_rough.vbf"
));
/// The printed tables `vbi audit` checks without `--tables`: `model/paper_tables.toml`, built in.
pub const PAPER_TABLES: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/model/paper_tables.toml"
));

/// `vbi audit`: the paper's printed formulas and tables against the smooth-road kernels, and its
/// rough-road formulas against the rough-road kernels.
///
/// Without `--formulas`, `--rough-formulas` or `--tables` the built-in copies are used, named by
/// their paths in the repository, and the built-in formulas' `model` lines are the compiled-in
/// models; so the report is the same from any directory.
pub fn audit(a: &super::AuditArgs) -> Result<(), CliError> {
    use crate::models::{rough_road, smooth_road};
    use vbi_core::audit::{Input, ModelSource};
    let mut opts = vbi_core::audit::AuditOptions {
        modes: a.modes,
        random_points: a.points,
        ..Default::default()
    };
    if a.points > MAX_AUDIT_POINTS {
        return Err(CliError::Input(format!(
            "--points {}: at most {MAX_AUDIT_POINTS} random points (each evaluates every formula \
             over the time history by the interpreter, about a second for the paper's formulas); \
             use fewer points",
            a.points
        )));
    }
    if a.modes == 0 || a.modes > MAX_AUDIT_MODES {
        return Err(CliError::Input(format!(
            "--modes {}: the audit takes 1 to {MAX_AUDIT_MODES} modes (it interprets every formula \
             per mode); use fewer modes",
            a.modes
        )));
    }
    if let Some(t) = &a.times {
        if let Some(&bad) = t.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
            return Err(CliError::Input(format!(
                "--times: the time {} s is not a finite number >= 0",
                Num(bad)
            )));
        }
        opts.times = t.clone();
    }
    let formulas = match &a.formulas {
        Some(path) => {
            // the limits and checks of a text file first (the audit then reads it, and the model
            // file it names, from its folder)
            super::read_input(path, "the formulas file", "--formulas")?;
            Input::File(path)
        }
        None => {
            opts.model = Some(ModelSource {
                text: smooth_road::SOURCE.to_string(),
                file: "model/smooth_road.vbi".into(),
            });
            Input::Text {
                text: PAPER_FORMULAS,
                name: "model/paper_formulas.vbf",
            }
        }
    };
    let tables = match &a.tables {
        Some(path) => {
            super::read_input(path, "the tables file", "--tables")?;
            Input::File(path)
        }
        None => Input::Text {
            text: PAPER_TABLES,
            name: "model/paper_tables.toml",
        },
    };
    let mut report = vbi_core::audit::run_inputs(&smooth_road::MODEL, formulas, tables, &opts)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let mut rough_opts = vbi_core::audit::AuditOptions {
        model: None,
        ..opts
    };
    let rough = match &a.rough_formulas {
        Some(path) => Input::File(path),
        None => {
            rough_opts.model = Some(ModelSource {
                text: rough_road::SOURCE.to_string(),
                file: "model/rough_road.vbi".into(),
            });
            Input::Text {
                text: PAPER_FORMULAS_ROUGH,
                name: "model/paper_formulas_rough.vbf",
            }
        }
    };
    report.other_models.push(
        vbi_core::audit::run_formulas(&rough_road::MODEL, rough, &rough_opts)
            .map_err(|e| CliError::Input(e.to_string()))?,
    );
    let text = match a.format {
        super::AuditFormat::Markdown => report.to_markdown(),
        super::AuditFormat::Json => report.to_json(),
    };
    if let Some(path) = &a.out {
        super::output::write_atomic(path, text.as_bytes())?;
    }
    println!("{text}");
    Ok(())
}
