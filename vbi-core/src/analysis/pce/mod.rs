//! Polynomial chaos: the mean, SD and Sobol indices of a response history from a spectral
//! expansion in the random inputs, non-intrusively (each model evaluation is one
//! [`crate::evaluate`] at a point; `docs/pce.md`).
//!
//! Each random input is mapped to a standard variable, its *germ* ([`Germ`]): a normal input
//! `x = mean + sd z` and a lognormal one by its underlying normal, `x = exp(mu + s z)`, both
//! with `z` a standard normal (Hermite polynomials); correlated inputs through the Gaussian
//! copula the project uses everywhere, `z = L u` with `u` independent. (The project's inputs
//! are normal or lognormal; the Legendre basis of a uniform germ is in the library for bounded
//! inputs, [`fit()`].) The response is expanded in the orthonormal polynomials
//! `psi_a(u) = prod_i psi_{a_i}(u_i)` of a total-degree (or hyperbolic) index set
//! ([`multi_indices`]), every output time at once; then
//!
//! ```text
//! mean = c_0,   Var = sum_{a != 0} c_a^2,
//! S_i  = sum_{a: only a_i > 0} c_a^2 / Var,   T_i = sum_{a: a_i > 0} c_a^2 / Var
//! ```
//!
//! The coefficients come from ([`Design`]):
//! * a Smolyak sparse grid of Gauss–Hermite (Gauss–Legendre) nodes, by projection
//!   ([`quadrature::smolyak`]; level = degree by default, exact for a polynomial response of
//!   that degree);
//! * least squares on a Latin hypercube or an Owen-scrambled Sobol design, with the
//!   closed-form leave-one-out error ([`fit::regress`]); optionally *gradient-enhanced*: each
//!   point also gives the generated gradient ([`crate::Order::Gradient`]), chained to the
//!   germs, one row per derivative of the basis.

pub mod basis;
pub mod design;
pub mod fit;
pub mod quadrature;

use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::Serialize;

pub use basis::{multi_indices, total_degree_terms, Germ};
pub use fit::{Chaos, FitError, Regression};

use super::error::AnalysisError;
use super::methods::{prepare, Estimate, Grid, Method, Surface};
use super::scenario::Scenario;
use crate::eval::{check_requirements, evaluate_into, Workspace};
use crate::lower::plan::{Kernels, Order};
use crate::stats::moments::correlation_cholesky;
use crate::stats::Dist;

/// How the chaos coefficients are found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Projection on a Smolyak sparse grid of Gauss nodes.
    Smolyak,
    /// Least squares on a Latin hypercube design.
    Lhs,
    /// Least squares on an Owen-scrambled Sobol design (the default: on the paper's case at
    /// COV 0.1 it is within 0.7% of Monte Carlo where the Smolyak projection of the same
    /// degree is 5% off, its negative weights amplifying what the polynomial cannot follow;
    /// docs/pce.md).
    #[default]
    Sobol,
    /// Projection on a full tensor grid of Gauss nodes, each input's number of nodes chosen by
    /// the convergence of its one-dimensional cut through the mean ([`tensor_counts`]): the
    /// tensor-product basis `a_i < n_i`, every interaction of every degree the nodes resolve.
    /// The degree setting is not used. Right where the response oscillates in a combination
    /// of inputs (the first mode's free vibration, whose phase moves with `E I / rho`, or with
    /// `L / v` after the exit), which a total-degree or sparse set truncates (docs/pce.md); its
    /// cost is the product of the counts.
    Tensor,
}

impl Design {
    /// `"smolyak"`, `"lhs"` or `"sobol"`.
    pub fn name(self) -> &'static str {
        match self {
            Design::Smolyak => "smolyak",
            Design::Lhs => "lhs",
            Design::Sobol => "sobol",
            Design::Tensor => "tensor",
        }
    }

    /// The design of a name.
    pub fn by_name(name: &str) -> Option<Design> {
        [Design::Smolyak, Design::Lhs, Design::Sobol, Design::Tensor]
            .into_iter()
            .find(|d| d.name() == name)
    }
}

/// The default degree of the chaos.
pub const DEFAULT_DEGREE: u32 = 3;

/// The largest degree accepted (a high degree is for one or two inputs: [`PceOptions::check_size`]
/// bounds the terms and nodes).
pub const MAX_DEGREE: u32 = 40;

/// The most terms of an expansion.
pub const MAX_TERMS: usize = 20_000;

/// The most tensor-grid nodes a Smolyak grid may visit (before equal nodes are merged).
pub const MAX_SMOLYAK_VISITS: f64 = 2e6;

/// The most Gauss nodes of one input of the tensor design.
pub const MAX_TENSOR_POINTS: usize = 41;

/// The tolerance of the tensor design's convergence along each input: the cut's variance
/// change from `m - 1` to `m` nodes at most this fraction of the variance (the sum of the
/// cuts'), its mean change at most this fraction of the SD, at every output.
pub const TENSOR_TOLERANCE: f64 = 1e-3;

/// The chaos is flagged at an output where its own error estimate exceeds this: the
/// regression's leave-one-out error there, or the tensor design's unresolved variance share
/// (docs/pce.md has the calibration against Monte Carlo).
pub const ERROR_THRESHOLD: f64 = 0.01;

/// The settings of a chaos.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PceOptions {
    /// The total degree of the expansion.
    pub degree: u32,
    /// The design.
    pub design: Design,
    /// Gradient-enhanced regression (each design point also gives its gradient); regression
    /// designs only.
    pub gradient: bool,
    /// The Smolyak level (`None`: the degree).
    pub level: Option<u32>,
    /// The regression's number of points (`None`: twice the terms, divided by `1 + n` with
    /// gradients, `n` the random inputs).
    pub points: Option<usize>,
    /// The q-norm of the index set (1: total degree; below 1, hyperbolic).
    pub q_norm: f64,
    /// The seed of a regression design.
    pub seed: u64,
}

impl Default for PceOptions {
    fn default() -> Self {
        PceOptions {
            degree: DEFAULT_DEGREE,
            design: Design::Sobol,
            gradient: false,
            level: None,
            points: None,
            q_norm: 1.0,
            seed: 2024,
        }
    }
}

impl PceOptions {
    /// Checks the settings: a degree in `0..=MAX_DEGREE`, a level at least the degree, a q-norm
    /// in `(0, 1]`, gradients only with a regression design.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        if self.degree > MAX_DEGREE {
            return Err(AnalysisError::Setting(format!(
                "the chaos degree must be at most {MAX_DEGREE}, got {}",
                self.degree
            )));
        }
        if let Some(l) = self.level {
            if l < self.degree || l > 2 * MAX_DEGREE {
                return Err(AnalysisError::Setting(format!(
                    "the Smolyak level must be between the degree ({}) and {}, got {l}",
                    self.degree,
                    2 * MAX_DEGREE
                )));
            }
        }
        if !(self.q_norm > 0.0 && self.q_norm <= 1.0) {
            return Err(AnalysisError::Setting(format!(
                "the q-norm of the chaos index set must be in (0, 1], got {}",
                self.q_norm
            )));
        }
        if self.gradient && matches!(self.design, Design::Smolyak | Design::Tensor) {
            return Err(AnalysisError::Setting(format!(
                "gradient-enhanced chaos needs a regression design (lhs or sobol), not {}",
                self.design.name()
            )));
        }
        if self.points == Some(0) {
            return Err(AnalysisError::Setting(
                "the chaos regression needs at least one point".into(),
            ));
        }
        Ok(())
    }

    /// Checks the size for `n` random inputs before any work: at most [`MAX_TERMS`] terms,
    /// and a Smolyak grid that visits at most [`MAX_SMOLYAK_VISITS`] tensor nodes (bounded
    /// by `C(n + k, n) ((n + k) / n)^n`, level `k`).
    pub fn check_size(&self, n: usize) -> Result<(), AnalysisError> {
        let terms = total_degree_terms(n, self.degree);
        if terms > MAX_TERMS && self.q_norm >= 1.0 && self.design != Design::Tensor {
            return Err(AnalysisError::Setting(format!(
                "a chaos of degree {} in {n} random parameters has {terms} terms (at most \
                 {MAX_TERMS}): use a lower degree (--pce-degree)",
                self.degree
            )));
        }
        if self.design == Design::Smolyak && n > 0 {
            let k = self.level.unwrap_or(self.degree);
            let nf = n as f64;
            let visits = total_degree_terms(n, k) as f64 * ((nf + f64::from(k)) / nf).powf(nf);
            if visits > MAX_SMOLYAK_VISITS {
                return Err(AnalysisError::Setting(format!(
                    "a Smolyak grid of level {k} in {n} random parameters is too large (about \
                     {visits:.1e} tensor nodes, at most {MAX_SMOLYAK_VISITS:.0e}): use a lower \
                     degree (--pce-degree) or a regression design (--pce-design sobol)"
                )));
            }
        }
        Ok(())
    }

    /// The regression's number of points for `terms` terms and `n` inputs.
    pub fn regression_points(&self, terms: usize, n: usize) -> usize {
        self.points.unwrap_or_else(|| {
            if self.gradient {
                (2 * terms).div_ceil(1 + n).max(2)
            } else {
                2 * terms
            }
        })
    }

    /// The number of model evaluations for `n` random inputs (without running them; for the
    /// tensor design, whose counts are found as it runs, the largest it may take:
    /// [`MAX_TERMS`] nodes and the cuts).
    pub fn evaluations(&self, n: usize) -> usize {
        match self.design {
            Design::Smolyak => {
                quadrature::smolyak_size(&vec![Germ::Hermite; n], self.level.unwrap_or(self.degree))
            }
            Design::Lhs | Design::Sobol => {
                let terms = multi_indices(n, self.degree, self.q_norm).len();
                self.regression_points(terms, n)
            }
            Design::Tensor => MAX_TERMS + n * MAX_TENSOR_POINTS * (MAX_TENSOR_POINTS + 1) / 2,
        }
    }
}

/// One evaluation of a response at a point of the germs' space: the values `[output]` and,
/// when asked for, the derivatives by the germs `[input][output]`.
pub type Sample = (Vec<f64>, Option<Vec<Vec<f64>>>);

/// A response of the germs for [`fit()`]: `f(u, gradient)`, with the derivatives when
/// `gradient`.
pub type Response<'a, E> = dyn Fn(&[f64], bool) -> Result<Sample, E> + Sync + 'a;

/// A chaos and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Fitted {
    /// The expansion.
    pub chaos: Chaos,
    /// Evaluations of the response (each with its gradient when gradient-enhanced).
    pub evaluations: usize,
    /// The leave-one-out error of a regression (`None` for a projection).
    pub loo_error: Option<f64>,
    /// The chaos's own error estimate at every output: the regression's leave-one-out error
    /// there, the tensor design's unresolved variance share; `None` for Smolyak (no estimate).
    pub error: Option<Vec<f64>>,
    /// The tensor design's Gauss nodes per input (empty for the other designs).
    pub counts: Vec<usize>,
}

/// The tensor design's number of Gauss nodes per input, and its error estimate: for each
/// input `i` the one-dimensional cut `f(x e_i)` is integrated by the `m`-point Gauss rule,
/// `m = 1, 2, ...`, all inputs in step, until its mean and variance agree with those of
/// `m - 1` points within [`TENSOR_TOLERANCE`] (relative to the variance summed over the cuts,
/// at every output); the input gets `m - 1` nodes (an input with no effect 1, a linear one 2).
/// An input not converged at [`MAX_TENSOR_POINTS`] gets that many; one whose `m`-point nodes
/// leave the model's range (its requirements) keeps `m - 1`. The error estimate at an
/// output is the sum over inputs of the last variance change relative to the variance (an
/// unconverged input's is its change at the largest rule), the unresolved share.
///
/// Returns the counts, the error estimate per output, and the evaluations the cuts took.
pub fn tensor_counts<E: Send>(
    germs: &[Germ],
    f: &Response<'_, E>,
) -> Result<(Vec<usize>, Vec<f64>, usize), E> {
    let d = germs.len();
    // the centre, shared by every odd rule
    let centre = f(&vec![0.0; d], false)?.0;
    let nt = centre.len();
    let mut evaluations = 1;
    let mut last: Vec<Option<(Vec<f64>, Vec<f64>)>> = vec![None; d];
    let mut change: Vec<Vec<f64>> = vec![vec![f64::INFINITY; nt]; d];
    let mut counts: Vec<Option<usize>> = vec![None; d];
    for m in 1..=MAX_TENSOR_POINTS {
        let open: Vec<usize> = (0..d).filter(|&i| counts[i].is_none()).collect();
        if open.is_empty() {
            break;
        }
        let jobs: Vec<(usize, f64, f64)> = open
            .iter()
            .flat_map(|&i| {
                let (x, w) = quadrature::gauss_rule(germs[i], m);
                x.into_iter().zip(w).map(move |(x, w)| (i, x, w))
            })
            .collect();
        let results: Vec<Result<Vec<f64>, E>> = jobs
            .par_iter()
            .map(|&(i, x, _)| {
                if x == 0.0 {
                    return Ok(centre.clone());
                }
                let mut u = vec![0.0; d];
                u[i] = x;
                f(&u, false).map(|s| s.0)
            })
            .collect();
        evaluations += jobs.iter().filter(|j| j.1 != 0.0).count();
        // an input whose nodes leave the model's range (a span shorter than x far out in the
        // tail) stops at the rule before, with its last change as its error
        let mut values: Vec<Vec<f64>> = Vec::with_capacity(jobs.len());
        let mut failed: Vec<usize> = Vec::new();
        for (&(i, _, _), r) in jobs.iter().zip(results) {
            match r {
                Ok(v) => values.push(v),
                Err(e) => {
                    if m == 1 {
                        return Err(e);
                    }
                    if !failed.contains(&i) {
                        failed.push(i);
                    }
                    values.push(Vec::new());
                }
            }
        }
        for &i in &failed {
            counts[i] = Some(m - 1);
        }
        let open: Vec<usize> = open.into_iter().filter(|i| !failed.contains(i)).collect();
        let mut now: Vec<(Vec<f64>, Vec<f64>)> = vec![(vec![0.0; nt], vec![0.0; nt]); d];
        for (&(i, _, w), y) in jobs.iter().zip(&values) {
            if failed.contains(&i) {
                continue;
            }
            let (e, s2) = &mut now[i];
            for ((e, s2), y) in e.iter_mut().zip(s2.iter_mut()).zip(y) {
                *e += w * y;
                *s2 += w * y * y;
            }
        }
        for &i in &open {
            let (e, s) = &mut now[i];
            for t in 0..nt {
                s[t] = (s[t] - e[t] * e[t]).max(0.0);
            }
        }
        // the variance so far: every cut's latest
        let total: Vec<f64> = (0..nt)
            .map(|t| {
                (0..d)
                    .map(|i| {
                        if open.contains(&i) {
                            now[i].1[t]
                        } else {
                            last[i].as_ref().map_or(0.0, |l| l.1[t])
                        }
                    })
                    .sum()
            })
            .collect();
        let top = total.iter().fold(0.0f64, |a, v| a.max(*v));
        let floor = (1e-12 * top).max(f64::MIN_POSITIVE);
        for &i in &open {
            let cur = std::mem::take(&mut now[i]);
            if let Some(prev) = &last[i] {
                let mut ok = true;
                for t in 0..nt {
                    let v = total[t].max(floor);
                    let dv = (cur.1[t] - prev.1[t]).abs() / v;
                    let de = (cur.0[t] - prev.0[t]).abs() / v.sqrt();
                    change[i][t] = dv.max(de * de);
                    if total[t] > floor && (dv > TENSOR_TOLERANCE || de > TENSOR_TOLERANCE) {
                        ok = false;
                    }
                }
                if ok {
                    counts[i] = Some(m - 1);
                    continue;
                }
            }
            if m == MAX_TENSOR_POINTS {
                counts[i] = Some(m);
            }
            last[i] = Some(cur);
        }
    }
    let counts: Vec<usize> = counts
        .into_iter()
        .map(|c| c.unwrap_or(MAX_TENSOR_POINTS))
        .collect();
    let error = (0..nt)
        .map(|t| (0..d).map(|i| change[i][t]).sum::<f64>())
        .collect();
    Ok((counts, error, evaluations))
}

/// The projection of `f` on the basis `indices` by the quadrature `grid` (its nodes evaluated
/// in parallel).
fn project_on<E: Send>(
    germs: &[Germ],
    indices: &[Vec<u32>],
    grid: &quadrature::Grid,
    f: &Response<'_, E>,
) -> Result<fit::Chaos, E> {
    let samples: Vec<Sample> = grid
        .nodes
        .par_iter()
        .map(|u| f(u, false))
        .collect::<Result<_, E>>()?;
    Ok(fit::project(germs, indices, grid, &stack(&samples)))
}

/// The chaos of any response of the germs `germs`: `f(u, gradient)` evaluates it at `u` (in
/// parallel), with its derivatives by `u` when `gradient`.
pub fn fit<E: Send>(
    germs: &[Germ],
    opts: &PceOptions,
    f: &Response<'_, E>,
) -> Result<Result<Fitted, FitError>, E> {
    let d = germs.len();
    let indices = multi_indices(d, opts.degree, opts.q_norm);
    let points: Vec<Vec<f64>> = match opts.design {
        Design::Smolyak => {
            let grid = quadrature::smolyak(germs, opts.level.unwrap_or(opts.degree));
            return Ok(Ok(Fitted {
                chaos: project_on(germs, &indices, &grid, f)?,
                evaluations: grid.nodes.len(),
                loo_error: None,
                error: None,
                counts: Vec::new(),
            }));
        }
        Design::Tensor => {
            let (counts, error, cuts) = tensor_counts(germs, f)?;
            let nodes: usize = counts.iter().product();
            if nodes > MAX_TERMS {
                return Ok(Err(FitError::TooLarge { counts, nodes }));
            }
            let grid = quadrature::tensor(germs, &counts);
            let indices = basis::tensor_indices(&counts);
            return Ok(Ok(Fitted {
                chaos: project_on(germs, &indices, &grid, f)?,
                evaluations: cuts + grid.nodes.len(),
                loo_error: None,
                error: Some(error),
                counts,
            }));
        }
        Design::Lhs => {
            let n = opts.regression_points(indices.len(), d);
            design::lhs_points(germs, n, opts.seed).unwrap_or_default()
        }
        Design::Sobol => {
            let n = opts.regression_points(indices.len(), d);
            design::sobol_points(n, d, opts.seed)
                .unwrap_or_default()
                .into_iter()
                .map(|p| {
                    p.iter()
                        .zip(germs)
                        .map(|(&p, &g)| design::to_germ(g, p))
                        .collect()
                })
                .collect()
        }
    };
    let samples: Vec<Sample> = points
        .par_iter()
        .map(|u| f(u, opts.gradient))
        .collect::<Result<_, E>>()?;
    let values = stack(&samples);
    let grads: Option<Vec<DMatrix<f64>>> = opts.gradient.then(|| {
        samples
            .iter()
            .map(|s| match &s.1 {
                Some(g) => DMatrix::from_fn(d, values.ncols(), |b, t| {
                    g.get(b).and_then(|r| r.get(t)).copied().unwrap_or(0.0)
                }),
                None => DMatrix::zeros(d, values.ncols()),
            })
            .collect()
    });
    Ok(
        fit::regress(germs, &indices, &points, &values, grads.as_deref()).map(|r| Fitted {
            chaos: r.chaos,
            evaluations: points.len(),
            loo_error: Some(r.loo_error),
            error: Some(r.loo_by_output),
            counts: Vec::new(),
        }),
    )
}

fn stack(samples: &[Sample]) -> DMatrix<f64> {
    let nt = samples.first().map_or(0, |s| s.0.len());
    DMatrix::from_fn(samples.len(), nt, |i, t| samples[i].0[t])
}

/// The outcome of [`pce`].
#[derive(Clone, Debug, PartialEq)]
pub struct PceEstimate {
    /// The mean and SD (`sd_by_parameter` empty: the Sobol indices are below).
    pub estimate: Estimate,
    /// The settings.
    pub options: PceOptions,
    /// Model evaluations (each with its gradient when gradient-enhanced).
    pub evaluations: usize,
    /// Terms of the expansion.
    pub terms: usize,
    /// The regression's leave-one-out error (`None` for Smolyak).
    pub loo_error: Option<f64>,
    /// First-order Sobol indices from the coefficients, `[time][random parameter]` (the
    /// random parameters in [`Scenario::random_indices`] order; with correlated inputs, of the
    /// decorrelated germs `u`, `z = L u`).
    pub first: Vec<Vec<f64>>,
    /// Total Sobol indices, `[time][random parameter]`.
    pub total: Vec<Vec<f64>>,
    /// The chaos's own error estimate at every time ([`Fitted::error`]; `None` for Smolyak).
    pub error: Option<Vec<f64>>,
    /// Whether the error estimate exceeds [`ERROR_THRESHOLD`], at every time (all `false`
    /// without an estimate).
    pub flagged: Vec<bool>,
    /// The tensor design's Gauss nodes per random parameter (empty for the other designs).
    pub counts: Vec<usize>,
}

impl PceEstimate {
    /// The warning when the chaos is flagged at one of the times `idx` (of `times`).
    pub fn warning(&self, times: &[f64], idx: &[usize]) -> Option<String> {
        let e = self.error.as_ref()?;
        let at: Vec<String> = idx
            .iter()
            .filter(|&&i| self.flagged.get(i).copied().unwrap_or(false))
            .map(|&i| format!("{} s ({:.1e})", times[i], e[i]))
            .collect();
        if at.is_empty() {
            return None;
        }
        let what = match self.options.design {
            Design::Tensor => "unresolved variance share",
            _ => "leave-one-out error",
        };
        Some(format!(
            "the polynomial chaos is flagged as unreliable at t = {}: its {what} exceeds {} \
             there (the response is not a polynomial of this degree in the inputs); trust \
             Monte Carlo there, or use --pce-design tensor (docs/pce.md)",
            at.join(", "),
            ERROR_THRESHOLD
        ))
    }
}

/// The chaos moments of `k` under `sc` on `grid` (the module documentation). Each evaluation
/// is one value history (with its gradient when gradient-enhanced) at a point mapped to the
/// parameters, in parallel.
///
/// # Errors
///
/// Bad settings; a road with random phases (a chaos is over the parameters of one road); a
/// point of the design that violates a `require` of the model (named with its values: a
/// lower degree, a smaller spread, or a lognormal input avoid it); a failed evaluation; a
/// singular regression.
pub fn pce(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    opts: &PceOptions,
) -> Result<PceEstimate, AnalysisError> {
    let start = Instant::now();
    opts.validate()?;
    if matches!(grid.road, Surface::RandomPhases { .. }) {
        return Err(AnalysisError::Unsupported {
            method: "polynomial chaos",
            context: "over a road with random phases (it expands the response of one road: \
                      give fixed phases)",
        });
    }
    let (p, rnd, _) = prepare(k, sc, grid)?;
    let dists: Vec<Dist> = sc.random_dists();
    let n = rnd.len();
    opts.check_size(n)?;
    if opts.design == Design::Sobol && n > design::SOBOL_MAX_DIM {
        return Err(AnalysisError::Setting(format!(
            "the chaos's Sobol design holds at most {} random parameters, got {n}: use the lhs \
             or smolyak design",
            design::SOBOL_MAX_DIM
        )));
    }
    let l = match sc.correlation_matrix()? {
        Some(r) => correlation_cholesky(&r, n)?,
        None => DMatrix::identity(n, n),
    };
    let nt = grid.times.len();
    let np = p.len();
    let base = grid.request(&p).with_road(grid.road.profile());
    let to_params = |u: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let mut q = p.clone();
        let mut dq = vec![0.0; n];
        for (a, &ia) in rnd.iter().enumerate() {
            let z: f64 = (0..=a).map(|b| l[(a, b)] * u[b]).sum();
            q[ia] = dists[a].from_standard_normal(z);
            dq[a] = match dists[a].log_params() {
                Some((_, s)) => s * q[ia],
                None => dists[a].sd(),
            };
        }
        (q, dq)
    };
    let eval_at = |u: &[f64], gradient: bool| -> Result<Sample, AnalysisError> {
        let (q, dq) = to_params(u);
        check_requirements(k, &q, grid.x).map_err(|e| {
            let point: Vec<String> = rnd
                .iter()
                .map(|&i| format!("{} = {:.4e}", sc.params[i].name, q[i]))
                .collect();
            AnalysisError::Setting(format!(
                "polynomial chaos: its design point {} violates the model: {e} (use a lower \
                 degree or level, a smaller spread, or a lognormal input)",
                point.join(", ")
            ))
        })?;
        let order = if gradient {
            Order::Gradient
        } else {
            Order::Value
        };
        let width = order.n_outputs(np);
        let mut data = vec![0.0; nt * width];
        let req = crate::eval::Request {
            params: &q,
            ..base.with_order(order)
        };
        WS.with(|ws| evaluate_into(k, &req, &mut ws.borrow_mut(), &mut data))?;
        let values: Vec<f64> = (0..nt).map(|t| data[t * width]).collect();
        let grads = gradient.then(|| {
            // dW/du_b = sum_a dW/dq_a dq_a/dz_a L[a, b]
            (0..n)
                .map(|b| {
                    (0..nt)
                        .map(|t| {
                            (b..n)
                                .map(|a| data[t * width + 1 + rnd[a]] * dq[a] * l[(a, b)])
                                .sum()
                        })
                        .collect()
                })
                .collect()
        });
        Ok((values, grads))
    };
    let germs = vec![Germ::Hermite; n];
    let fitted = fit(&germs, opts, &eval_at)?
        .map_err(|e| AnalysisError::Setting(format!("polynomial chaos: {e}")))?;
    let (first, total) = fitted.chaos.sobol();
    let flagged = match &fitted.error {
        Some(e) => e
            .iter()
            .map(|e| e.is_nan() || *e > ERROR_THRESHOLD)
            .collect(),
        None => vec![false; nt],
    };
    let mean = fitted.chaos.mean();
    let sd = fitted.chaos.variance().into_iter().map(f64::sqrt).collect();
    Ok(PceEstimate {
        estimate: Estimate {
            method: Method::Pce,
            mean,
            sd,
            sd_by_parameter: Vec::new(),
            parts: None,
            wall: start.elapsed(),
        },
        options: *opts,
        evaluations: fitted.evaluations,
        terms: fitted.chaos.indices.len(),
        loo_error: fitted.loo_error,
        first,
        total,
        error: fitted.error,
        flagged,
        counts: fitted.counts,
    })
}

thread_local! {
    /// One evaluation workspace per worker thread (no allocation per design point).
    static WS: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
}
