//! Paper audit: checks a paper's printed formulas and tables against the project's model.
//!
//! A formulas file ([`formulas`]) holds the paper's printed mean and sensitivity formulas,
//! transcribed in the model language's expression syntax, and formulas written by hand. Each
//! evaluable formula is evaluated by quadrature with the engine's interpreter
//! (the interpreter, `interp::dual`) at the model's means and at a few random parameter points, over a
//! time history, and compared with the generated kernel ([`crate::lower::plan::Kernels`]) for the
//! quantity it claims to compute: the verdict is `agrees` when the largest difference is below
//! the tolerance relative to the largest |kernel value| over the history, and a diagnosis says
//! how a differing formula relates to the truth (a constant ratio, a sign, a missing or extra
//! factor of a parameter, another quantity it equals, another printed formula it repeats).
//!
//! A tables file ([`tables`]) holds the paper's printed standard deviations; each is listed next
//! to the first-order standard deviation recomputed from the kernels' gradient.
//!
//! [`run`] reads both from files; [`run_inputs`] also takes either as text with the name it is
//! known by (`vbi audit` compiles the repository's `model/paper_formulas.vbf` and
//! `model/paper_tables.toml` in, so it runs from any directory).
//!
//! ```no_run
//! # fn demo(kernels: &dyn vbi_core::Kernels) -> Result<(), vbi_core::audit::AuditError> {
//! use std::path::Path;
//! use vbi_core::audit::{run, AuditOptions};
//! let report = run(
//!     kernels,
//!     Path::new("model/paper_formulas.vbf"),
//!     Path::new("model/paper_tables.toml"),
//!     &AuditOptions::default(),
//! )?;
//! println!("{}", report.to_markdown());
//! # Ok(()) }
//! ```

pub mod compare;
pub mod report;
pub mod tables;

use std::path::{Path, PathBuf};

pub use crate::syntax::formulas::{self, Quantity, Source};
pub use report::{AuditReport, FormulaResult, ModelAudit, RoadNote, TableValue, Verdict};

use crate::eval::{self, Order, Request, ResponseError};
use crate::interp::dual::Quadrature;
use crate::lower::plan::Kernels;
use crate::numerics::quad::GaussLegendre;
use crate::road::{Profile, Psd, SynthesisOptions};
use crate::symbolic::build::{self, ModelIr};
use crate::symbolic::graph::{Func, Node, SymKind};
use crate::syntax::ast::{Diagnostic, Diagnostics, Span};
use compare::{Grid, Relation};
use report::{Point, RelativeErrorCheck, Settings, TableNote};

/// The model file text, when it is not read from the file the formulas file names.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSource {
    /// The model file's contents.
    pub text: String,
    /// The file name used in messages.
    pub file: String,
}

/// How the audit runs.
#[derive(Clone, Debug, PartialEq)]
pub struct AuditOptions {
    /// Number of modes of every sum (formulas and kernels).
    pub modes: u32,
    /// Position along the span (m).
    pub x: f64,
    /// The time history (s).
    pub times: Vec<f64>,
    /// Random parameter points besides the means.
    pub random_points: usize,
    /// Half-width of the random points' box, relative to each mean (0.1: within ±10%).
    pub spread: f64,
    /// Seed of the random points.
    pub seed: u64,
    /// Verdict tolerance on the relative difference (also used to recognise constant ratios).
    pub tolerance: f64,
    /// Relative difference beyond which a printed table value is flagged.
    pub table_tolerance: f64,
    /// Quadrature panels (16-point Gauss–Legendre each) per second of integration interval.
    pub panels_per_second: f64,
    /// The model text; `None` to read the file named by the formulas file's `model` line
    /// (relative to the formulas file; a formulas [`Input::Text`] has no folder, so it needs
    /// this).
    pub model: Option<ModelSource>,
}

impl Default for AuditOptions {
    /// 10 modes, x = 20 m, t = 0.1, 0.2, ..., 8 s, the means and 3 random points within ±10%,
    /// tolerance 1e-6, tables flagged beyond 5%, 60 panels per second.
    fn default() -> Self {
        AuditOptions {
            modes: 10,
            x: 20.0,
            times: (1..=80).map(|k| f64::from(k) * 0.1).collect(),
            random_points: 3,
            spread: 0.1,
            seed: 2011,
            tolerance: 1e-6,
            table_tolerance: 0.05,
            panels_per_second: 60.0,
            model: None,
        }
    }
}

/// Why an audit could not run.
#[derive(Debug, thiserror::Error)]
pub enum AuditError {
    /// A formulas, tables or model file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The error reading it.
        #[source]
        source: std::io::Error,
    },
    /// Problems in the formulas file, the tables file or the model file, each with
    /// `file:line:col`.
    #[error("{0}")]
    Input(#[from] Diagnostics),
    /// An [`AuditOptions`] value out of range, or a formulas text that names a model file
    /// without [`AuditOptions::model`]; the message says which.
    #[error("{0}")]
    Options(String),
    /// The model file's parameters differ from the kernels' (names or order).
    #[error("the model file {model} does not match the kernels: {detail}")]
    Mismatch {
        /// The model file's name.
        model: String,
        /// Both parameter lists.
        detail: String,
    },
    /// The kernels failed at one of the audit's parameter points.
    #[error("evaluating the kernels at {point}: {source}")]
    Kernels {
        /// The point: `means` or `random K`.
        point: String,
        /// The kernels' error.
        #[source]
        source: ResponseError,
    },
}

fn read(path: &Path) -> Result<String, AuditError> {
    std::fs::read_to_string(path).map_err(|source| AuditError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A formulas or tables input of [`run_inputs`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Input<'a> {
    /// A file, read by the audit and named by its path in messages and in the report.
    File(&'a Path),
    /// A text (a built-in copy of a file), named `name` in messages and in the report.
    Text {
        /// The contents.
        text: &'a str,
        /// The name the text is known by (e.g. the path of the file it is a copy of).
        name: &'a str,
    },
}

impl Input<'_> {
    /// The text and the name it is known by.
    fn load(&self) -> Result<(String, String), AuditError> {
        match self {
            Input::File(path) => Ok((read(path)?, path.display().to_string())),
            Input::Text { text, name } => Ok(((*text).to_string(), (*name).to_string())),
        }
    }
}

/// Runs the audit of the formulas in `formulas_path` and the tables in `tables_path` against
/// `kernels` (the generated kernels of the model the formulas file names): [`run_inputs`] with
/// two [`Input::File`]s.
///
/// # Errors
///
/// As [`run_inputs`].
pub fn run(
    kernels: &dyn Kernels,
    formulas_path: &Path,
    tables_path: &Path,
    options: &AuditOptions,
) -> Result<AuditReport, AuditError> {
    run_inputs(
        kernels,
        Input::File(formulas_path),
        Input::File(tables_path),
        options,
    )
}

/// Runs the audit of a formulas input and a tables input, each a file or a text, against
/// `kernels` (the generated kernels of the model the formulas name). The model is
/// [`AuditOptions::model`] if given, else the file the formulas' `model` line names, relative to
/// the formulas file.
///
/// # Errors
///
/// An unreadable file, any problem in the inputs (all of them, with `file:line:col`), a formulas
/// text that names a model file without [`AuditOptions::model`] (a text has no folder to find it
/// in), a model that does not match the kernels, bad options, or kernels that cannot be
/// evaluated at a point.
pub fn run_inputs(
    kernels: &dyn Kernels,
    formulas_input: Input<'_>,
    tables_input: Input<'_>,
    options: &AuditOptions,
) -> Result<AuditReport, AuditError> {
    let (audit, ir) = audit_formulas(kernels, formulas_input, options)?;
    let (tsrc, tfile) = tables_input.load()?;
    let params: Vec<String> = ir.params.iter().map(|p| p.name.clone()).collect();
    let tables = tables::parse(&tsrc, &tfile, &params)?;
    let (table_values, relative_errors, table_notes) = recompute_tables(kernels, &tables, options)?;
    Ok(AuditReport {
        model: audit.model,
        formulas_file: audit.formulas_file,
        tables_file: tfile,
        settings: Settings {
            modes: options.modes,
            x: options.x,
            times: options.times.clone(),
            tolerance: options.tolerance,
            table_tolerance: options.table_tolerance,
            spread: options.spread,
            seed: options.seed,
            panels_per_second: options.panels_per_second,
        },
        points: audit.points,
        formulas: audit.formulas,
        tables: table_values,
        relative_errors,
        table_notes,
        other_models: Vec::new(),
    })
}

/// Audits the formulas of `formulas_input` alone against `kernels` (the model the formulas
/// name, as in [`run_inputs`]), without tables: the formula part of a report, to add to one with
/// [`AuditReport::other_models`] (`vbi audit` adds the rough-road formulas this way).
///
/// A model that uses the road profile `r(u)` is audited on one fixed profile (see
/// [`audit_road`]), the same for the formulas and the kernels; its formulas may also claim the
/// derivative `dW/dphi` by a common phase shift `phi` of every harmonic (`phi_k -> phi_k + phi`),
/// the paper's eq 39: its reference is the response to the profile with every phase moved by
/// `pi/2`, less the response on a smooth road (the response is affine in the profile).
///
/// # Errors
///
/// As [`run_inputs`].
pub fn run_formulas(
    kernels: &dyn Kernels,
    formulas_input: Input<'_>,
    options: &AuditOptions,
) -> Result<ModelAudit, AuditError> {
    audit_formulas(kernels, formulas_input, options).map(|(a, _)| a)
}

/// The name of the road's phase shift a formula may differentiate by (eq 39).
pub const PHASE: &str = "phi";

/// Harmonics of the road profile a rough-road model's formulas are audited on: few, so that the
/// quadrature of every formula stays cheap, and enough for the roughness terms to vary along
/// the span.
pub const AUDIT_ROAD_HARMONICS: usize = 8;

/// The road profile a rough-road model's formulas are audited on, for a mean span `l` and the
/// audit's seed: the paper's spectrum (`A_r = 2e-6` m^3/rad, section 5.2), period `2 l`, the
/// first [`AUDIT_ROAD_HARMONICS`] harmonics, phases from `seed`. Its wavelengths (the shortest
/// `l / 4`) keep the integrands smooth; what the audit compares does not need a realistic road,
/// only one on which `r` and `rdot` are far from zero (the elevation SD is a few mm, so
/// `k_t r` is of the order of the weight).
///
/// # Errors
///
/// A span that is not a positive finite number (the options the synthesis rejects).
pub fn audit_road(l: f64, seed: u64) -> Result<Profile, AuditError> {
    let psd = Psd::paper();
    let opts = SynthesisOptions {
        n_harmonics: AUDIT_ROAD_HARMONICS,
        ..SynthesisOptions::for_span(l, seed)
    };
    Profile::synthesize(&psd, &opts)
        .map_err(|e| AuditError::Options(format!("the audit's road profile for L = {l}: {e}")))
}

/// The derivative of the response by a common shift `phi` of every phase of `road`
/// (`phi_k -> phi_k + phi`, at `phi = 0`), at `req`'s point and times (its road and order are
/// ignored): the reference of a formula for `dW/dphi` (the paper's eq 39 reads so). The
/// response is affine in the profile and `d/dphi a_k cos(w_k y - phi_k - phi)` is the harmonic
/// with its phase moved by `pi/2`, so this is the response on the moved profile less the
/// response on a smooth road.
///
/// # Errors
///
/// The kernels' error.
pub fn phase_reference(
    kernels: &dyn Kernels,
    req: &Request<'_>,
    road: &Profile,
) -> Result<Vec<f64>, ResponseError> {
    let value = Request::new(req.params, req.x, req.times, req.modes);
    let smooth = eval::evaluate(kernels, &value)?.values();
    let moved = road.shifted(std::f64::consts::FRAC_PI_2);
    let h = eval::evaluate(kernels, &value.with_road(Some(&moved)))?.values();
    Ok(h.iter().zip(&smooth).map(|(a, b)| a - b).collect())
}

fn uses_road(ir: &ModelIr) -> bool {
    let g = &ir.graph;
    let roots: Vec<_> = ir.responses.iter().map(|r| r.node).collect();
    g.topo(&roots)
        .into_iter()
        .any(|n| matches!(g.node(n), Node::Func(Func::Road(_), _)))
}

fn audit_formulas(
    kernels: &dyn Kernels,
    formulas_input: Input<'_>,
    options: &AuditOptions,
) -> Result<(ModelAudit, ModelIr), AuditError> {
    check_options(options)?;
    let (fsrc, ffile) = formulas_input.load()?;
    let parsed = formulas::parse(&fsrc, &ffile)?;
    let model = match (&options.model, &parsed.model, formulas_input) {
        (Some(m), _, _) => m.clone(),
        (None, Some((path, _)), Input::File(formulas_path)) => {
            let full = formulas_path
                .parent()
                .unwrap_or_else(|| Path::new(""))
                .join(path);
            ModelSource {
                text: read(&full)?,
                file: full.display().to_string(),
            }
        }
        (None, Some((path, _)), Input::Text { .. }) => {
            return Err(AuditError::Options(format!(
                "the formulas text {ffile} names the model file {path:?}, which a text has no \
                 folder to find in: give the model's text (AuditOptions::model)"
            )))
        }
        (None, None, _) => {
            return Err(Diagnostics(vec![Diagnostic {
                file: ffile,
                span: Span {
                    line: 1,
                    col: 1,
                    len: 1,
                },
                message: "the formulas file names no model; add a line such as \
                          'model \"smooth_road.vbi\"'"
                    .into(),
            }])
            .into())
        }
    };
    let ast = crate::syntax::parse_model(&model.text, &model.file)?;
    let mut ir = build::build(&ast)?;
    check_match(&ir, kernels, &model.file)?;
    let params: Vec<String> = ir.params.iter().map(|p| p.name.clone()).collect();
    let means = kernels.plan().means();
    let road = if uses_road(&ir) {
        let l = kernels.plan().param_index("L").map_or(1.0, |i| means[i]);
        Some(audit_road(l, options.seed)?)
    } else {
        None
    };
    let mut scope = scope_of(&ir);
    if road.is_some() {
        scope.params.push(PHASE.into());
    }
    let resolved = formulas::resolve(&parsed, &scope)?;

    // the formulas into the model's DAG
    let evaluable: Vec<usize> = (0..resolved.len())
        .filter(|&i| !resolved[i].formula.deferred)
        .collect();
    let defs: Vec<(String, crate::syntax::ast::Expr)> = evaluable
        .iter()
        .map(|&i| {
            (
                format!("{} formula", resolved[i].formula.label.name),
                resolved[i].expanded.clone(),
            )
        })
        .collect();
    let nodes = build::build_exprs(&mut ir, &defs, &ffile)?;
    let nodes = compare::share_integrals(&mut ir.graph, &nodes);

    // the grid
    let mut points = vec![means.clone()];
    let mut rng = compare::SplitMix64(options.seed);
    for _ in 0..options.random_points {
        points.push(
            means
                .iter()
                .map(|m| m * (1.0 + options.spread * (2.0 * rng.next_f64() - 1.0)))
                .collect(),
        );
    }
    let n_out = kernels.plan().n_outputs(Order::Gradient);
    // refs[q][point][time]: q = 0 the value, 1 + i the derivative by parameter i, then (on a
    // road) the derivative by the phase shift
    let mut refs: Vec<Grid> = vec![Vec::new(); n_out + usize::from(road.is_some())];
    for (k, p) in points.iter().enumerate() {
        let failed = |source| AuditError::Kernels {
            point: point_label(k),
            source,
        };
        let req = Request::new(p, options.x, &options.times, options.modes)
            .with_order(Order::Gradient)
            .with_road(road.as_ref());
        let h = eval::evaluate(kernels, &req).map_err(failed)?;
        for (q, r) in refs.iter_mut().take(n_out).enumerate() {
            r.push((0..h.times.len()).map(|t| h.row(t)[q]).collect());
        }
        if let Some(road) = &road {
            let value = Request::new(p, options.x, &options.times, options.modes);
            refs[n_out].push(phase_reference(kernels, &value, road).map_err(failed)?);
        }
    }
    let quad = Quadrature {
        rule: GaussLegendre::new(16),
        panels_per_unit: options.panels_per_second,
        min_panels: 8,
    };
    let values = compare::evaluate(
        &ir.graph,
        &nodes,
        &points,
        compare::Setting {
            x: options.x,
            times: &options.times,
            modes: options.modes,
            quad: &quad,
            road: road.as_ref(),
        },
    );

    let mut ref_names: Vec<String> = params.clone();
    if road.is_some() {
        ref_names.push(PHASE.into());
    }
    let ctx = Context {
        ir: &ir,
        options,
        points: &points,
        refs: &refs,
        params: &params,
        ref_names: &ref_names,
        resolved: &resolved,
        evaluable: &evaluable,
        values: &values,
    };
    let formulas = (0..resolved.len()).map(|i| ctx.formula(i)).collect();
    let road_note = road.as_ref().map(|r| RoadNote {
        a_r: Psd::paper().a_r,
        harmonics: r.len(),
        l_c: 2.0 * r.w().first().map_or(0.0, |w| std::f64::consts::PI / w),
        seed: options.seed,
        rms: r.variance().sqrt(),
        phase: format!(
            "dW/d{PHASE} is the derivative by a common shift {PHASE} of every harmonic's phase \
             (phi_k -> phi_k + {PHASE}): the response to the profile with every phase moved by \
             pi/2, less the smooth-road response."
        ),
    });
    let audit = ModelAudit {
        model: ir.name.clone(),
        formulas_file: ffile,
        road: road_note,
        points: points
            .iter()
            .enumerate()
            .map(|(k, p)| Point {
                label: point_label(k),
                values: params.iter().cloned().zip(p.iter().copied()).collect(),
            })
            .collect(),
        formulas,
    };
    Ok((audit, ir))
}

fn point_label(k: usize) -> String {
    if k == 0 {
        "means".into()
    } else {
        format!("random {k}")
    }
}

fn check_options(o: &AuditOptions) -> Result<(), AuditError> {
    let bad = |m: String| Err(AuditError::Options(m));
    if o.modes == 0 {
        return bad("the number of modes must be at least 1".into());
    }
    if o.times.is_empty() {
        return bad("the time history is empty".into());
    }
    if let Some(t) = o.times.iter().find(|t| !t.is_finite() || **t < 0.0) {
        return bad(format!("time {t} is not a finite non-negative number"));
    }
    if !o.x.is_finite() {
        return bad(format!("x = {} is not a finite number", o.x));
    }
    if !(o.spread.is_finite() && (0.0..1.0).contains(&o.spread)) {
        return bad(format!("spread {} must be in [0, 1)", o.spread));
    }
    if !(o.tolerance > 0.0 && o.tolerance.is_finite()) {
        return bad(format!("tolerance {} must be positive", o.tolerance));
    }
    if !(o.table_tolerance > 0.0 && o.table_tolerance.is_finite()) {
        return bad(format!(
            "table tolerance {} must be positive",
            o.table_tolerance
        ));
    }
    if !(o.panels_per_second > 0.0 && o.panels_per_second.is_finite()) {
        return bad(format!(
            "panels per second {} must be positive",
            o.panels_per_second
        ));
    }
    Ok(())
}

fn check_match(ir: &ModelIr, kernels: &dyn Kernels, file: &str) -> Result<(), AuditError> {
    let plan = kernels.plan();
    let ours: Vec<&str> = ir.params.iter().map(|p| p.name.as_str()).collect();
    let theirs: Vec<&str> = plan.params.iter().map(|p| p.name.as_ref()).collect();
    if ours != theirs {
        return Err(AuditError::Mismatch {
            model: file.to_string(),
            detail: format!(
                "its parameters are {} but the kernels' (model '{}') are {}",
                ours.join(", "),
                plan.name,
                theirs.join(", ")
            ),
        });
    }
    Ok(())
}

fn scope_of(ir: &ModelIr) -> formulas::Scope {
    let g = &ir.graph;
    let mut known: Vec<String> = Vec::new();
    for s in g.symbols() {
        if matches!(
            s.kind,
            SymKind::Param(_) | SymKind::Const(_) | SymKind::Input
        ) {
            known.push(s.name.clone());
        }
    }
    known.push(ir.response_name.clone());
    formulas::Scope {
        known,
        params: ir.params.iter().map(|p| p.name.clone()).collect(),
        index: g.symbol(ir.j).name.clone(),
        model_lets: ir.lets.iter().map(|(n, _)| n.clone()).collect(),
    }
}

/// What the per-formula verdicts and diagnoses need.
struct Context<'a> {
    ir: &'a ModelIr,
    options: &'a AuditOptions,
    points: &'a [Vec<f64>],
    refs: &'a [Grid],
    params: &'a [String],
    /// The derivatives' names in the order of `refs[1..]`: the parameters, then (on a road)
    /// the phase.
    ref_names: &'a [String],
    resolved: &'a [formulas::Resolved],
    /// Indices into `resolved` of the evaluated formulas, in the order of `values`.
    evaluable: &'a [usize],
    values: &'a [Grid],
}

impl Context<'_> {
    fn reference_index(&self, q: &Quantity) -> usize {
        match q {
            Quantity::Value => 0,
            Quantity::Derivative(p) => 1 + self.ref_names.iter().position(|x| x == p).unwrap_or(0),
        }
    }

    fn reference_name(&self, q: usize) -> String {
        let w = &self.ir.response_name;
        if q == 0 {
            w.clone()
        } else {
            format!("d{w}/d{}", self.ref_names[q - 1])
        }
    }

    fn formula(&self, i: usize) -> FormulaResult {
        let r = &self.resolved[i];
        let f = &r.formula;
        let mut result = FormulaResult {
            equation: f.label.name.clone(),
            source: f.source,
            quantity: f.quantity.label(&self.ir.response_name),
            with_respect_to: f.quantity.with_respect_to().map(str::to_string),
            verdict: Verdict::NotEvaluated,
            max_rel_diff: None,
            diagnosis: String::new(),
            line: f.label.span.line,
        };
        let mut notes: Vec<String> = Vec::new();
        let repeats: Vec<&str> = self.resolved[..i]
            .iter()
            .filter(|o| formulas::same_expr(&o.expanded, &r.expanded))
            .map(|o| o.formula.label.name.as_str())
            .collect();
        if !repeats.is_empty() {
            notes.push(format!(
                "prints the same right-hand side as {}",
                repeats.join(", ")
            ));
        }
        let Some(slot) = self.evaluable.iter().position(|&e| e == i) else {
            let reason = if r.reasons.is_empty() {
                "marked deferred".to_string()
            } else {
                format!("needs {}", r.reasons.join(", "))
            };
            let uses = if r.needs.is_empty() {
                String::new()
            } else {
                format!(" (uses {})", r.needs.join(", "))
            };
            let mut d = format!("not evaluated: {reason}{uses}");
            for n in notes {
                d.push_str("; ");
                d.push_str(&n);
            }
            result.diagnosis = d;
            return result;
        };
        let vals = &self.values[slot];
        let q = self.reference_index(&f.quantity);
        let diff = compare::max_rel_diff(vals, &self.refs[q]);
        result.max_rel_diff = diff.is_finite().then_some(diff);
        result.verdict = if diff < self.options.tolerance {
            Verdict::Agrees
        } else {
            Verdict::Differs
        };
        if result.verdict == Verdict::Differs {
            notes.insert(0, self.diagnose(vals, q));
            // the same values as an earlier formula (when not already the same as printed)
            for (s, &o) in self.evaluable[..slot].iter().enumerate() {
                let other = &self.resolved[o].formula.label.name;
                if repeats.contains(&other.as_str()) {
                    continue;
                }
                if compare::max_rel_diff(vals, &self.values[s]) < 1e-9 {
                    notes.push(format!("same values as {other}"));
                }
            }
        }
        result.diagnosis = notes.join("; ");
        result
    }

    /// Whether time `k` at point `p` is while the vehicle is on the span (`t <= L/v`).
    fn on_span(&self) -> Option<impl Fn(usize, usize) -> bool + '_> {
        let l = self.params.iter().position(|p| p == "L")?;
        let v = self.params.iter().position(|p| p == "v")?;
        Some(move |p: usize, k: usize| {
            self.options.times[k] <= self.points[p][l] / self.points[p][v] * (1.0 + 1e-12)
        })
    }

    fn diagnose(&self, vals: &Grid, q: usize) -> String {
        let tol = self.options.tolerance;
        if let Some((p, k)) = first_non_finite(vals) {
            return format!(
                "not finite at {}, t = {}",
                point_label(p),
                report::sig4(self.options.times[k])
            );
        }
        if vals.iter().flatten().all(|v| *v == 0.0) {
            return "the formula is identically zero".into();
        }
        let all = |_: usize, _: usize| true;
        let on_span = self.on_span();
        // a simple relation over the whole history, else while the vehicle is on the span, else
        // a ratio constant over time at each point (whole history, then on the span)
        let relate = |q: usize| -> Option<(Relation, bool)> {
            let whole = compare::relation(vals, &self.refs[q], self.points, tol, &all);
            if whole.as_ref().is_some_and(Relation::is_simple) {
                return whole.map(|r| (r, false));
            }
            let on = on_span
                .as_ref()
                .and_then(|keep| compare::relation(vals, &self.refs[q], self.points, tol, keep));
            if on.as_ref().is_some_and(Relation::is_simple) {
                return on.map(|r| (r, true));
            }
            whole.map(|r| (r, false)).or(on.map(|r| (r, true)))
        };
        const ON_SPAN: &str = " while the vehicle is on the span (t <= L/v), not after it has left";
        let claimed = self.reference_name(q);
        let described = |(rel, partial): &(Relation, bool), name: &str| {
            let mut s = compare::describe_relation(rel, name, self.params, tol);
            if *partial {
                s.push_str(ON_SPAN);
            }
            s
        };
        let mine = relate(q);
        if let Some(r) = mine.as_ref().filter(|(r, _)| r.is_simple()) {
            return described(r, &claimed);
        }
        for other in (0..self.refs.len()).filter(|&o| o != q) {
            if let Some(r) = relate(other).filter(|(r, _)| r.is_simple()) {
                return format!(
                    "no simple relation to {claimed}; {}",
                    described(&r, &self.reference_name(other))
                );
            }
        }
        if let Some(r) = &mine {
            return described(r, &claimed);
        }
        let size = |g: &Grid| g[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        format!(
            "no simple relation to {claimed} (the formula's largest value is {} times that of \
             {claimed} at the means)",
            report::sig4(size(vals) / size(&self.refs[q]))
        )
    }
}

fn first_non_finite(g: &Grid) -> Option<(usize, usize)> {
    g.iter()
        .enumerate()
        .find_map(|(p, row)| row.iter().position(|v| !v.is_finite()).map(|k| (p, k)))
}

/// `k` if `r` is within 15% of `10^k` for an integer `k != 0`.
fn power_of_ten(r: f64) -> Option<i32> {
    if r.is_nan() || r <= 0.0 || r.is_infinite() {
        return None;
    }
    let l = r.log10();
    let k = l.round();
    ((l - k).abs() < 1.15f64.log10() && k != 0.0).then_some(k as i32)
}

fn factor_text(k: i32) -> String {
    let f = 10f64.powi(k.abs());
    if k > 0 {
        format!("{}×", report::sig4(f))
    } else {
        format!("1/{}", report::sig4(f))
    }
}

/// Half a unit in the last of `digits` significant digits of `v`.
fn half_ulp(v: f64, digits: i32) -> f64 {
    if v == 0.0 {
        return 0.0;
    }
    0.5 * 10f64.powi(v.abs().log10().floor() as i32 - digits + 1)
}

type TableOutput = (Vec<TableValue>, Vec<RelativeErrorCheck>, Vec<TableNote>);

fn recompute_tables(
    kernels: &dyn Kernels,
    t: &tables::TablesFile,
    options: &AuditOptions,
) -> Result<TableOutput, AuditError> {
    let plan = kernels.plan();
    let means = plan.means();
    let times = t.times.get_ref();
    let req = Request::new(&means, t.x, times, options.modes).with_order(Order::Gradient);
    let h = eval::evaluate(kernels, &req).map_err(|source| AuditError::Kernels {
        point: "means".into(),
        source,
    })?;
    let mut values = Vec::new();
    let mut checks = Vec::new();
    let mut notes = Vec::new();
    for table in &t.tables {
        let random: Vec<String> = table.random.iter().map(|r| r.get_ref().clone()).collect();
        notes.push(TableNote {
            table: table.number,
            header: table.header.clone(),
            random: random.clone(),
            cov: table.cov,
            note: table.note.clone(),
        });
        let idx: Vec<usize> = random.iter().filter_map(|r| plan.param_index(r)).collect();
        let sd: Vec<f64> = (0..times.len())
            .map(|k| {
                let row = h.row(k);
                idx.iter()
                    .map(|&i| (row[1 + i] * table.cov * means[i].abs()).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        for (ri, row) in table.rows.iter().enumerate() {
            for (k, &printed) in row.sd.get_ref().iter().enumerate() {
                let recomputed = sd[k];
                let rel_diff = (printed - recomputed).abs() / recomputed;
                let mut flags = Vec::new();
                if rel_diff.is_nan() || rel_diff > options.table_tolerance {
                    flags.push(format!("differs by {}%", report::sig4(rel_diff * 100.0)));
                }
                if let Some(p) = power_of_ten(printed / recomputed) {
                    flags.push(format!("{} the recomputed value", factor_text(p)));
                }
                for (oi, other) in table.rows.iter().enumerate() {
                    if oi == ri {
                        continue;
                    }
                    let o = other.sd.get_ref()[k];
                    if let Some(p) = power_of_ten(printed / o) {
                        flags.push(format!(
                            "{} the {} value of its column",
                            factor_text(p),
                            other.method
                        ));
                    }
                }
                values.push(TableValue {
                    table: table.number,
                    random: random.clone(),
                    cov: table.cov,
                    method: row.method.clone(),
                    time: times[k],
                    printed,
                    recomputed,
                    rel_diff,
                    flags,
                });
            }
        }
        if let (Some(errs), [first, .., _]) = (&table.relative_error, table.rows.as_slice()) {
            let reference = table
                .rows
                .iter()
                .find(|r| r.method.eq_ignore_ascii_case("MCSM"))
                .unwrap_or_else(|| &table.rows[table.rows.len() - 1]);
            let first = if std::ptr::eq(first, reference) {
                &table.rows[1]
            } else {
                first
            };
            for (k, &printed) in errs.get_ref().iter().enumerate() {
                let a = first.sd.get_ref()[k];
                let b = reference.sd.get_ref()[k];
                let digits = t.digits.unwrap_or(3);
                let (ha, hb) = (half_ulp(a, digits), half_ulp(b, digits));
                let mut lo = f64::INFINITY;
                let mut hi: f64 = 0.0;
                for aa in [a - ha, a + ha] {
                    for bb in [b - hb, b + hb] {
                        let e = ((aa - bb) / bb).abs() * 100.0;
                        lo = lo.min(e);
                        hi = hi.max(e);
                    }
                }
                if (a - ha - (b + hb)) * (a + ha - (b - hb)) <= 0.0 || lo < 1e-9 {
                    lo = 0.0;
                }
                let slack = half_ulp(printed, 2).max(0.005);
                checks.push(RelativeErrorCheck {
                    table: table.number,
                    time: times[k],
                    printed_percent: printed,
                    from_rows_percent: ((a - b) / b).abs() * 100.0,
                    from_rows_range: [lo, hi],
                    consistent: printed + slack >= lo && printed - slack <= hi,
                });
            }
        }
    }
    Ok((values, checks, notes))
}
