//! The probability that a response exceeds a limit: the first-order reliability method (FORM)
//! with the generated gradient, checked by crude Monte Carlo and by importance sampling at the
//! design point.
//!
//! * [`Quantity`], [`Response`] — what is limited: `|W|` at one time, the peak of `|W|` over the
//!   grid's times ([`super::peak::peak_of`], its gradient by the envelope theorem) or the
//!   dynamic amplification factor ([`super::peak::Daf`]); each with its gradient from one
//!   [`Order::Gradient`] evaluation of the kernels.
//! * [`LimitState`] — `g = limit - q(θ)`: failure is `g <= 0`. Anything implementing
//!   [`Performance`] (a closure `|p, gradient| ...` too) can take its place.
//! * [`Transform`] — the map from independent standard normals `u` to the parameters, the
//!   project's Gaussian copula ([`crate::stats::Sampler`]): `z = L u` (`L` the Cholesky factor
//!   of the correlation of the underlying normals), `θ_k = F_k^-1(Φ(z_k))` (normal:
//!   `μ + σ z`, lognormal: `exp(λ + ζ z)`); the gradient in `u` is
//!   `∇_u G = Lᵀ diag(dθ_k/dz_k) ∇_θ g`.
//! * [`form`] — the design point `u*` (the point of `g = 0` nearest the origin) by the improved
//!   HL-RF iteration (Zhang and Der Kiureghian 1997): the HL-RF direction, a step length from
//!   an Armijo line search on the merit function `m(u) = |u|²/2 + c |G(u)|` with
//!   `c = 2 max(|u|, |u_HL|) / |∇G|` (so that the direction descends); a trial point outside the
//!   model's domain halves the step. Stops when `|u_k - u_{k-1}| <= tol_u` and
//!   `|G(u_k)| <= tol_g |G(0)|`; a cap on the iterations and on the halvings reports
//!   non-convergence as an error naming the last iterate. The result: `β = ±|u*|` (the sign
//!   of `G(0)`; `α·u*` at convergence, `α = -∇G/|∇G|` at `u*`), `P_f = Φ(-β)`, the design point in physical space, the importance
//!   factors `α_i²` and the number of model evaluations.
//! * [`monte_carlo`] — crude Monte Carlo (seeded, parallel, reproducible whatever the number of
//!   threads), `P` with a Wilson 95% interval.
//! * [`importance_sampling`] — samples `u ~ N(u*, I)` weighted by `φ(u)/φ(u - u*)`, `P` with a
//!   95% interval from the sample SD of the weighted indicator.
//!
//! FORM is exact for a limit state linear in normal inputs; otherwise it is the probability of
//! the half-space tangent to the limit surface at the design point, and the sampling methods say
//! how far off that is (`docs/form.md`).

use nalgebra::DMatrix;

use super::error::{AnalysisError, Num};
use super::methods::{Grid, Surface};
use super::peak::{peak_of, static_peak, Daf, Peak};
use super::scenario::Scenario;
use crate::eval::{self, History};
use crate::lower::plan::{Kernels, Order};
use crate::stats::{self, Design, Dist, Sampler};

/// The standard normal distribution function `Φ(x)`, accurate in both tails (through `erfc`).
pub fn std_normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// What the limit is put on.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Quantity {
    /// `|W|` at one time (s).
    At {
        /// The time, in s.
        t: f64,
    },
    /// The largest `|W|` over the grid's times.
    Peak,
    /// The dynamic amplification factor: the peak over the static peak of a crawling crossing.
    Daf,
}

impl Quantity {
    /// A short description of the quantity of the response named `response`: `|W| at t =
    /// 3.6 s`, `peak |A|`, `DAF`.
    pub fn describe(&self, response: &str) -> String {
        match self {
            Quantity::At { t } => format!("|{response}| at t = {} s", Num(*t)),
            Quantity::Peak => format!("peak |{response}|"),
            Quantity::Daf => "DAF".to_string(),
        }
    }
}

/// The name of the response `model` evaluates on `grid`: a coupled model's by the grid's index,
/// a closed-form model's kernels' own (`W` for the first).
fn response_name(model: &dyn Kernels, grid: &Grid) -> String {
    match model.coupled() {
        Some(sys) => sys
            .system()
            .responses
            .get(grid.response)
            .map_or("W".to_string(), |r| r.to_string()),
        None => model.response().unwrap_or("W").to_string(),
    }
}

/// A response quantity of one model on one grid, with its gradient from the generated kernels.
pub struct Response<'m> {
    model: &'m dyn Kernels,
    grid: Grid,
    quantity: Quantity,
    /// The response's name (`W`, `A`, `F_c`).
    name: String,
}

impl<'m> Response<'m> {
    /// The quantity on `grid` (for [`Quantity::At`] the grid's times are replaced by the one
    /// time). A road with random phases is refused (the probability would be over the phases
    /// too: fix one realisation), and so is the DAF of a coupled vehicle (its static response
    /// is the moving force's: use that model) or of another response than the displacement.
    pub fn new(
        model: &'m dyn Kernels,
        grid: &Grid,
        quantity: Quantity,
    ) -> Result<Self, AnalysisError> {
        if matches!(grid.road, Surface::RandomPhases { .. }) {
            return Err(AnalysisError::Unsupported {
                method: "the probability of exceedance",
                context: "over a road with random phases (FORM needs a smooth function of the \
                          parameters: give --phases fixed for one road realisation)",
            });
        }
        let name = response_name(model, grid);
        if quantity == Quantity::Daf && name != "W" {
            return Err(AnalysisError::Unsupported {
                method: "the probability of exceedance of the DAF",
                context: "of another response than the displacement W (the DAF is the peak of \
                          |W| over its static peak): limit the peak (--of peak) or the value \
                          at a time (--of at)",
            });
        }
        let mut grid = grid.clone();
        match quantity {
            Quantity::At { t } => {
                if !(t.is_finite() && t >= 0.0) {
                    return Err(AnalysisError::Setting(format!(
                        "--t {}: the time of the limited response must be a finite number of \
                         seconds >= 0",
                        Num(t)
                    )));
                }
                grid.times = vec![t];
            }
            Quantity::Daf if model.coupled().is_some() => {
                return Err(AnalysisError::Unsupported {
                    method: "the probability of exceedance of the DAF",
                    context: "for a coupled vehicle (its static response is the moving force's \
                              of the same weight: limit the peak, or use the moving-force model)",
                });
            }
            _ => {}
        }
        grid.validate()?;
        Ok(Response {
            model,
            grid,
            quantity,
            name,
        })
    }

    /// `peak |A|`, `|W| at t = 3.6 s`, `DAF`.
    pub fn describe(&self) -> String {
        self.quantity.describe(&self.name)
    }

    /// The quantity.
    pub fn quantity(&self) -> Quantity {
        self.quantity
    }

    /// The grid it is evaluated on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The model.
    pub fn model(&self) -> &'m dyn Kernels {
        self.model
    }

    /// The history of the response at parameters `p` (every parameter, plan order).
    fn history(&self, p: &[f64], order: Order) -> Result<History, AnalysisError> {
        let req = self
            .grid
            .request(p)
            .with_order(order)
            .with_road(self.grid.road.profile());
        Ok(eval::evaluate(self.model, &req)?)
    }

    /// The peak of `|W|` over the grid at `p` (with the gradient when `gradient`).
    ///
    /// For a closed-form model the peak is found on the value history and the gradient taken
    /// at its time alone (the envelope theorem needs it nowhere else): about a quarter of the
    /// cost of the gradient history. A coupled model's gradient comes from its gradient
    /// history (its integration steps land on the output times, so one time alone would be
    /// integrated on other steps).
    pub fn peak(&self, p: &[f64], gradient: bool) -> Result<Peak, AnalysisError> {
        if !gradient {
            return peak_of(&self.history(p, Order::Value)?);
        }
        if self.model.coupled().is_some() || self.grid.times.len() == 1 {
            return peak_of(&self.history(p, Order::Gradient)?);
        }
        let mut peak = peak_of(&self.history(p, Order::Value)?)?;
        let at = [peak.at.time];
        let req = eval::Request {
            times: &at,
            ..self
                .grid
                .request(p)
                .with_order(Order::Gradient)
                .with_road(self.grid.road.profile())
        };
        let one = peak_of(&eval::evaluate(self.model, &req)?)?;
        peak.at.gradient = one.at.gradient;
        Ok(peak)
    }

    /// The quantity at `p` and, when `gradient`, its gradient with respect to every parameter
    /// (empty otherwise).
    pub fn evaluate(&self, p: &[f64], gradient: bool) -> Result<(f64, Vec<f64>), AnalysisError> {
        let order = if gradient {
            Order::Gradient
        } else {
            Order::Value
        };
        match self.quantity {
            Quantity::At { .. } | Quantity::Peak => {
                let peak = self.peak(p, gradient)?;
                Ok((peak.at.magnitude, peak.at.gradient))
            }
            Quantity::Daf => {
                let dynamic = self.peak(p, gradient)?;
                let statik = static_peak(self.model, p, self.grid.x, self.grid.modes, order)?;
                let daf = Daf::new(&dynamic.at, &statik.at)?;
                Ok((daf.value, daf.gradient))
            }
        }
    }
}

/// A limit state function: `g(θ)` and its gradient; failure is `g <= 0`.
pub trait Performance: Sync {
    /// `g` at the parameters `p` (every parameter, plan order) and, when `gradient`, `dg/dp`
    /// (one entry per parameter; empty otherwise). An error (say a parameter outside the
    /// model's domain) makes [`form`] shorten its step and the sampling methods reject the
    /// sample.
    fn g(&self, p: &[f64], gradient: bool) -> Result<(f64, Vec<f64>), AnalysisError>;
}

impl<F> Performance for F
where
    F: Fn(&[f64], bool) -> Result<(f64, Vec<f64>), AnalysisError> + Sync,
{
    fn g(&self, p: &[f64], gradient: bool) -> Result<(f64, Vec<f64>), AnalysisError> {
        self(p, gradient)
    }
}

/// `g = limit - q(θ)` for a [`Response`] `q`.
pub struct LimitState<'m> {
    /// The limited quantity.
    pub response: Response<'m>,
    /// The limit (the quantity's unit: m for `|W|`, 1 for the DAF).
    pub limit: f64,
}

impl<'m> LimitState<'m> {
    /// The limit state; a limit that is not a finite number is an error.
    pub fn new(response: Response<'m>, limit: f64) -> Result<Self, AnalysisError> {
        if !limit.is_finite() {
            return Err(AnalysisError::Setting(format!(
                "--limit {}: the limit must be a finite number (in the unit of {})",
                Num(limit),
                response.describe()
            )));
        }
        Ok(LimitState { response, limit })
    }
}

impl Performance for LimitState<'_> {
    fn g(&self, p: &[f64], gradient: bool) -> Result<(f64, Vec<f64>), AnalysisError> {
        let (q, dq) = self.response.evaluate(p, gradient)?;
        Ok((self.limit - q, dq.iter().map(|d| -d).collect()))
    }
}

/// The map from independent standard normals `u` (one per random parameter) to the parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    /// Every parameter at its mean (the deterministic ones stay there).
    base: Vec<f64>,
    /// Indices of the random parameters (model order).
    random: Vec<usize>,
    /// Their names.
    names: Vec<String>,
    /// Their marginals.
    dists: Vec<Dist>,
    /// The lower Cholesky factor of the correlation of the underlying normals.
    chol: DMatrix<f64>,
}

impl Transform {
    /// The transformation of a scenario's random parameters (checked: at least one random
    /// parameter, valid spreads, a positive definite correlation).
    pub fn new(sc: &Scenario) -> Result<Self, AnalysisError> {
        sc.validate()?;
        let random = sc.random_indices();
        if random.is_empty() {
            return Err(AnalysisError::Setting(
                "no parameter is random, so nothing can be exceeded with a probability between \
                 0 and 1: give the random parameters with --random"
                    .to_string(),
            ));
        }
        let n = random.len();
        let chol = match sc.correlation_matrix()? {
            Some(r) => stats::moments::correlation_cholesky(&r, n)?,
            None => DMatrix::identity(n, n),
        };
        Ok(Transform {
            base: sc.means(),
            random,
            names: sc.random_names(),
            dists: sc.random_dists(),
            chol,
        })
    }

    /// The number of random parameters (the dimension of `u`).
    pub fn dim(&self) -> usize {
        self.random.len()
    }

    /// The random parameters' names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// `z = L u`.
    fn correlate(&self, u: &[f64]) -> Vec<f64> {
        (0..u.len())
            .map(|k| (0..=k).map(|j| self.chol[(k, j)] * u[j]).sum())
            .collect()
    }

    /// Every parameter at `u` (the deterministic ones at their means).
    pub fn physical(&self, u: &[f64]) -> Vec<f64> {
        let z = self.correlate(u);
        let mut p = self.base.clone();
        for ((&i, d), zk) in self.random.iter().zip(&self.dists).zip(z) {
            p[i] = d.from_standard_normal(zk);
        }
        p
    }

    /// `∇_u G = Lᵀ diag(dθ_k/dz_k) ∇_θ g` at `u`, from the gradient `grad` over every
    /// parameter at `p = physical(u)`.
    pub fn gradient_u(&self, p: &[f64], grad: &[f64]) -> Vec<f64> {
        let scaled: Vec<f64> = self
            .random
            .iter()
            .zip(&self.dists)
            .map(|(&i, d)| {
                let dtheta_dz = match *d {
                    Dist::Normal { sd, .. } => sd,
                    Dist::LogNormal { .. } => d.log_params().map_or(0.0, |(_, s)| s * p[i]),
                };
                dtheta_dz * grad[i]
            })
            .collect();
        let n = self.dim();
        (0..n)
            .map(|j| (j..n).map(|k| self.chol[(k, j)] * scaled[k]).sum())
            .collect()
    }
}

/// The step in `u` of [`sorm`]'s central differences of the gradient.
pub const SORM_STEP: f64 = 0.05;

/// [`sorm`]'s probability differing from FORM's by more than this fraction makes
/// [`exceedance`] warn.
pub const SORM_WARNING: f64 = 0.05;

/// Breitung's second-order correction of FORM at its design point: the main curvatures of the
/// limit surface there and `P ≈ Φ(-β) Π (1 + β κ_i)^(-1/2)` (asymptotic in `β`; exact for a
/// plane).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sorm {
    /// The main curvatures `κ_i` (increasing): positive where the surface bends away from the
    /// mean point (the failure domain is smaller than FORM's half-space).
    pub curvatures: Vec<f64>,
    /// Breitung's probability; `None` where some `1 + β κ_i <= 0` (the surface bends around
    /// the mean point so strongly that the formula does not apply).
    pub probability: Option<f64>,
    /// Model evaluations (value and gradient): `2n + 1` for `n` random parameters.
    pub evaluations: usize,
}

/// The curvature of the limit state at FORM's design point `r` (its Hessian in `u` by central
/// differences of the generated gradient, step [`SORM_STEP`], projected on the tangent plane
/// and scaled by `|∇G|`) and Breitung's probability. `None` where it does not apply: a design
/// point with `β <= 0` or an inconsistent tangent plane.
pub fn sorm(
    perf: &dyn Performance,
    tr: &Transform,
    r: &FormResult,
) -> Result<Option<Sorm>, AnalysisError> {
    if r.beta <= 0.0 || !r.tangent_consistent {
        return Ok(None);
    }
    let n = tr.dim();
    let mut evaluations = 0;
    let (_, g0, _) = eval_u(perf, tr, &r.design_u, &mut evaluations)?;
    let gn = norm(&g0);
    if gn == 0.0 {
        return Ok(None);
    }
    let alpha: Vec<f64> = g0.iter().map(|x| -x / gn).collect();
    let mut hess = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        let at = |d: f64, ev: &mut usize| {
            let mut u = r.design_u.clone();
            u[k] += d;
            eval_u(perf, tr, &u, ev).map(|(_, g, _)| g)
        };
        let (up, down) = (
            at(SORM_STEP, &mut evaluations)?,
            at(-SORM_STEP, &mut evaluations)?,
        );
        for i in 0..n {
            hess[(i, k)] = (up[i] - down[i]) / (2.0 * SORM_STEP);
        }
    }
    let hess = (&hess + hess.transpose()) * 0.5;
    // an orthonormal basis of the tangent plane: the unit vectors less their part along alpha,
    // the one most parallel to alpha left out, by modified Gram-Schmidt
    let skip = (0..n)
        .max_by(|&a, &b| alpha[a].abs().total_cmp(&alpha[b].abs()))
        .unwrap_or(0);
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for k in (0..n).filter(|&k| k != skip) {
        let mut v: Vec<f64> = (0..n).map(|i| f64::from(u8::from(i == k))).collect();
        for b in std::iter::once(&alpha).chain(basis.iter()) {
            let c = dot(&v, b);
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
        }
        let l = norm(&v);
        v.iter_mut().for_each(|x| *x /= l);
        basis.push(v);
    }
    let m = basis.len();
    let mut k = DMatrix::<f64>::zeros(m, m);
    for a in 0..m {
        let ha = &hess * nalgebra::DVector::from_column_slice(&basis[a]);
        for b in 0..m {
            k[(a, b)] = dot(&basis[b], ha.as_slice()) / gn;
        }
    }
    let mut curvatures: Vec<f64> = if m == 0 {
        vec![]
    } else {
        nalgebra::SymmetricEigen::new(k)
            .eigenvalues
            .iter()
            .copied()
            .collect()
    };
    curvatures.sort_by(f64::total_cmp);
    let probability = curvatures.iter().all(|&c| 1.0 + r.beta * c > 0.0).then(|| {
        std_normal_cdf(-r.beta)
            * curvatures
                .iter()
                .map(|&c| (1.0 + r.beta * c).powf(-0.5))
                .product::<f64>()
    });
    Ok(Some(Sorm {
        curvatures,
        probability,
        evaluations,
    }))
}

/// The settings of [`form`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FormOptions {
    /// The largest number of iterations (each one HL-RF direction and its line search).
    pub max_iterations: usize,
    /// Convergence: the last step in `u` at most this long (the reliability index is
    /// stationary at the design point, so its error is of the order of the square of this).
    pub tol_u: f64,
    /// Convergence: `|G(u)|` at most this fraction of `|G(0)|`.
    pub tol_g: f64,
    /// The largest number of step halvings in one line search.
    pub max_halvings: usize,
}

impl Default for FormOptions {
    fn default() -> Self {
        FormOptions {
            max_iterations: 100,
            tol_u: 1e-4,
            tol_g: 1e-6,
            max_halvings: 30,
        }
    }
}

/// The Armijo constant of the line search: a step is taken when the merit decreases by at
/// least this fraction of its directional derivative times the step.
const ARMIJO: f64 = 0.1;

/// The factor `γ > 1` of the merit function's penalty `c = γ max(|u|, |u_HL|) / |∇G|`.
const PENALTY: f64 = 2.0;

/// One iteration of [`form`], for the report.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FormIterate {
    /// `|u|`.
    pub distance: f64,
    /// `G(u)`.
    pub g: f64,
    /// The step length taken (1: the full HL-RF step).
    pub step: f64,
}

/// The outcome of [`form`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FormResult {
    /// The reliability index `β = ±|u*|`, negative when the mean point already fails (`α·u*`
    /// when the tangent plane is consistent: [`FormResult::tangent_consistent`]).
    pub beta: f64,
    /// `P_f = Φ(-β)`.
    pub probability: f64,
    /// The random parameters' names (the order of the vectors below).
    pub names: Vec<String>,
    /// The design point in standard normal space.
    pub design_u: Vec<f64>,
    /// The design point in physical space: the random parameters' values there.
    pub design: Vec<f64>,
    /// Every parameter at the design point (model order).
    pub design_params: Vec<f64>,
    /// The unit vector `α = -∇G/|∇G|` at the design point.
    pub alpha: Vec<f64>,
    /// The importance factors `α_i²` (they add up to 1).
    pub importance: Vec<f64>,
    /// `g` at the mean point (`u = 0`).
    pub g_mean: f64,
    /// `g` at the design point.
    pub g_design: f64,
    /// Whether the tangent plane at the design point puts the mean point on the side of the
    /// limit surface it is on (`α·u*` of the sign of `g(0)`). If not, the design point is a
    /// stationary point of the distance that FORM's half-space does not describe: its
    /// probability means little, and [`exceedance`] warns.
    pub tangent_consistent: bool,
    /// Iterations taken.
    pub iterations: usize,
    /// Model evaluations (each a value and gradient evaluation), line searches included.
    pub evaluations: usize,
    /// Each iteration's point.
    pub path: Vec<FormIterate>,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `G(u)` and `∇_u G`, counting the evaluation.
fn eval_u(
    perf: &dyn Performance,
    tr: &Transform,
    u: &[f64],
    evaluations: &mut usize,
) -> Result<(f64, Vec<f64>, Vec<f64>), AnalysisError> {
    *evaluations += 1;
    let p = tr.physical(u);
    let (g, grad) = perf.g(&p, true)?;
    if !g.is_finite() {
        return Err(AnalysisError::Setting(format!(
            "the limit state is {} at {}",
            Num(g),
            describe_point(tr, &p)
        )));
    }
    let gu = tr.gradient_u(&p, &grad);
    if let Some(k) = gu.iter().position(|d| !d.is_finite()) {
        return Err(AnalysisError::Setting(format!(
            "the gradient of the limit state with respect to '{}' is {} at {}",
            tr.names[k],
            Num(gu[k]),
            describe_point(tr, &p)
        )));
    }
    Ok((g, gu, p))
}

/// `E = 3.1e10, m_s = 1650` for the random parameters at `p`.
fn describe_point(tr: &Transform, p: &[f64]) -> String {
    tr.random
        .iter()
        .zip(&tr.names)
        .map(|(&i, n)| format!("{n} = {}", Num(p[i])))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The design point and the reliability index of `perf` over the random parameters of `tr`,
/// by the improved HL-RF iteration with an Armijo line search (module documentation).
///
/// Errors: a gradient that vanishes (the limit state does not depend on the random parameters
/// there), a failed line search, no convergence within the iterations, or a model evaluation
/// that fails at the mean point; each names the point.
pub fn form(
    perf: &dyn Performance,
    tr: &Transform,
    options: &FormOptions,
) -> Result<FormResult, AnalysisError> {
    let n = tr.dim();
    let mut evaluations = 0;
    let mut u = vec![0.0; n];
    let (mut g, mut gu, mut p) = eval_u(perf, tr, &u, &mut evaluations)?;
    let g_mean = g;
    let g_scale = g_mean.abs();
    let mut path = vec![FormIterate {
        distance: 0.0,
        g,
        step: 0.0,
    }];
    let mut iterations = 0;
    loop {
        let gnorm = norm(&gu);
        if gnorm == 0.0 {
            return Err(AnalysisError::Setting(format!(
                "the limit state has a zero gradient with respect to every random parameter at \
                 {} (g = {}): the limited quantity does not depend on them there, so FORM has no \
                 direction; make other parameters random or limit another quantity",
                describe_point(tr, &p),
                Num(g)
            )));
        }
        if iterations >= options.max_iterations {
            return Err(AnalysisError::Setting(format!(
                "FORM did not converge in {} iterations ({evaluations} model evaluations): at \
                 {} |u| = {} and g = {} (|g|/|g(0)| = {}); the limit state may have several \
                 design points or none (a limit out of reach of the parameters)",
                options.max_iterations,
                describe_point(tr, &p),
                Num(norm(&u)),
                Num(g),
                Num(g.abs() / g_scale)
            )));
        }
        iterations += 1;
        // the HL-RF point and the merit function
        let scale = (dot(&gu, &u) - g) / (gnorm * gnorm);
        let u_hl: Vec<f64> = gu.iter().map(|d| scale * d).collect();
        let d: Vec<f64> = u_hl.iter().zip(&u).map(|(a, b)| a - b).collect();
        let c = PENALTY * norm(&u).max(norm(&u_hl)) / gnorm;
        let merit = |u: &[f64], g: f64| 0.5 * dot(u, u) + c * g.abs();
        let m0 = merit(&u, g);
        let slope = dot(&u, &d) + c * g.signum() * dot(&gu, &d);
        let dnorm = norm(&d);
        let mut lambda = 1.0;
        let mut halvings = 0;
        let accepted = loop {
            let trial: Vec<f64> = u.iter().zip(&d).map(|(a, b)| a + lambda * b).collect();
            match eval_u(perf, tr, &trial, &mut evaluations) {
                // a step shorter than the tolerance is taken as it is: the merit's change is
                // then within its rounding
                Ok((gt, gut, pt))
                    if lambda * dnorm <= options.tol_u
                        || merit(&trial, gt) <= m0 + ARMIJO * lambda * slope =>
                {
                    break (trial, gt, gut, pt)
                }
                Ok(_) | Err(_) if halvings < options.max_halvings => {
                    lambda *= 0.5;
                    halvings += 1;
                }
                Ok(_) => {
                    return Err(AnalysisError::Setting(format!(
                        "FORM's line search found no lower merit along the HL-RF direction \
                         from {} after {halvings} halvings (iteration {iterations}, \
                         {evaluations} model evaluations): the limit state is not smooth there \
                         (two near-equal peaks?)",
                        describe_point(tr, &p)
                    )))
                }
                Err(e) => {
                    return Err(AnalysisError::Setting(format!(
                        "FORM's step from {} left the model's domain even after {halvings} \
                         halvings (iteration {iterations}): {e}",
                        describe_point(tr, &p)
                    )))
                }
            }
        };
        let step = norm(
            &accepted
                .0
                .iter()
                .zip(&u)
                .map(|(a, b)| a - b)
                .collect::<Vec<_>>(),
        );
        (u, g, gu, p) = accepted;
        path.push(FormIterate {
            distance: norm(&u),
            g,
            step: lambda,
        });
        let g_ok = if g_scale > 0.0 {
            g.abs() <= options.tol_g * g_scale
        } else {
            g == 0.0
        };
        if step <= options.tol_u && g_ok {
            break;
        }
    }
    let gnorm = norm(&gu);
    let alpha: Vec<f64> = gu.iter().map(|d| -d / gnorm).collect();
    // beta = alpha.u* = ±|u*| at convergence; its sign is the mean point's side, sign(g(0)),
    // unless the tangent plane at u* puts the mean on the other side of the surface than it is
    let tangent = dot(&alpha, &u);
    let distance = norm(&u);
    let (beta, tangent_consistent) = if g_mean > 0.0 {
        (distance, tangent >= 0.0)
    } else if g_mean < 0.0 {
        (-distance, tangent <= 0.0)
    } else {
        (tangent, true)
    };
    let design = tr.random.iter().map(|&i| p[i]).collect();
    Ok(FormResult {
        beta,
        probability: std_normal_cdf(-beta),
        names: tr.names.clone(),
        importance: alpha.iter().map(|a| a * a).collect(),
        alpha,
        design_u: u,
        design,
        design_params: p,
        g_mean,
        g_design: g,
        tangent_consistent,
        iterations,
        evaluations,
        path,
    })
}

/// Which sampling estimate of a probability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Crude Monte Carlo over the parameters' distribution.
    MonteCarlo,
    /// Importance sampling from a unit normal centred at the design point in `u`.
    ImportanceSampling,
}

impl Sampling {
    /// `"Monte Carlo"` or `"importance sampling"`.
    pub fn label(self) -> &'static str {
        match self {
            Sampling::MonteCarlo => "Monte Carlo",
            Sampling::ImportanceSampling => "importance sampling",
        }
    }
}

/// A probability estimated by sampling.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SampledProbability {
    /// How.
    pub method: Sampling,
    /// The estimate of `P(g <= 0)`.
    pub probability: f64,
    /// Its 95% confidence interval: Wilson's score interval for Monte Carlo, the normal
    /// interval of the weighted mean for importance sampling.
    pub ci95: (f64, f64),
    /// The estimate's coefficient of variation (its standard error over itself; infinite when
    /// no sample failed).
    pub cov: f64,
    /// `-Φ^-1(P)`, the reliability index the estimate corresponds to.
    pub beta: f64,
    /// Samples drawn.
    pub samples: usize,
    /// Samples evaluated (drawn less rejected).
    pub accepted: usize,
    /// Samples the model rejected (a `require` failed or the response was not finite).
    pub rejected: usize,
    /// Accepted samples in the failure domain.
    pub failures: usize,
    /// Model evaluations (value only): one per sample.
    pub evaluations: usize,
    /// The first few rejections: sample index and reason.
    pub rejections: Vec<(usize, String)>,
    /// The seed.
    pub seed: u64,
}

/// The domain tag of importance sampling's seed, so that its draws are not Monte Carlo's.
const DOMAIN_IS: u64 = 0x4953_5f46_4f52_4d01;

/// `g <= 0` at `u`, or the reason the sample is rejected.
fn fails(perf: &dyn Performance, tr: &Transform, u: &[f64]) -> Result<bool, String> {
    let p = tr.physical(u);
    let (g, _) = perf.g(&p, false).map_err(|e| e.to_string())?;
    if g.is_finite() {
        Ok(g <= 0.0)
    } else {
        Err(format!("the limit state is {g}"))
    }
}

/// Crude Monte Carlo: `samples` draws of the random parameters from `seed` (through the same
/// standard normals and [`Transform`] as [`form`]), value-only evaluations in parallel; the
/// result does not depend on the number of threads. `progress`, if given, is called with the
/// samples done.
pub fn monte_carlo(
    perf: &dyn Performance,
    tr: &Transform,
    samples: usize,
    seed: u64,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<SampledProbability, AnalysisError> {
    let unit = vec![Dist::Normal { mean: 0.0, sd: 1.0 }; tr.dim()];
    let sampler = Sampler::new(unit, None, Design::Plain, samples, seed)?;
    let r = stats::run_with_init(
        &sampler,
        1,
        || (),
        |_, _, u, out| {
            out[0] = if fails(perf, tr, u)? { 1.0 } else { 0.0 };
            Ok(())
        },
        progress,
    )?;
    let n = r.accepted as f64;
    let failures = (r.mean[0] * n).round();
    // Wilson's score interval
    let z = 1.959_963_984_540_054_f64;
    let centre = (failures + z * z / 2.0) / (n + z * z);
    let half = z / (n + z * z) * (failures * (n - failures) / n + z * z / 4.0).sqrt();
    let probability = failures / n;
    Ok(SampledProbability {
        method: Sampling::MonteCarlo,
        probability,
        ci95: ((centre - half).max(0.0), (centre + half).min(1.0)),
        cov: ((1.0 - probability) / (probability * n)).sqrt(),
        beta: -stats::std_normal_quantile(probability),
        samples,
        accepted: r.accepted,
        rejected: r.rejected,
        failures: failures as usize,
        evaluations: samples,
        rejections: r.rejections,
        seed,
    })
}

/// Importance sampling at the design point `design_u` (from [`form`]): `samples` draws
/// `u ~ N(u*, I)`, each failure weighted by `φ(u)/φ(u - u*) = exp(|u*|²/2 - u·u*)`; the
/// estimate is the mean of the weighted indicator, its interval `± 1.96` standard errors.
/// Seeded and parallel as [`monte_carlo`] (with its own stream of the seed).
pub fn importance_sampling(
    perf: &dyn Performance,
    tr: &Transform,
    design_u: &[f64],
    samples: usize,
    seed: u64,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<SampledProbability, AnalysisError> {
    if design_u.len() != tr.dim() {
        return Err(AnalysisError::Setting(format!(
            "importance sampling: the design point has {} coordinates, the random parameters \
             are {}",
            design_u.len(),
            tr.dim()
        )));
    }
    let shifted: Vec<Dist> = design_u
        .iter()
        .map(|&m| Dist::Normal { mean: m, sd: 1.0 })
        .collect();
    let sampler = Sampler::new(shifted, None, Design::Plain, samples, seed ^ DOMAIN_IS)?;
    let half_sq = 0.5 * dot(design_u, design_u);
    let r = stats::run_with_init(
        &sampler,
        2,
        || (),
        |_, _, u, out| {
            let hit = fails(perf, tr, u)?;
            out[0] = if hit {
                (half_sq - dot(u, design_u)).exp()
            } else {
                0.0
            };
            out[1] = if hit { 1.0 } else { 0.0 };
            Ok(())
        },
        progress,
    )?;
    let probability = r.mean[0];
    let half = r.mean_ci95[0];
    Ok(SampledProbability {
        method: Sampling::ImportanceSampling,
        probability,
        ci95: ((probability - half).max(0.0), probability + half),
        cov: r.sd[0] / ((r.accepted as f64).sqrt() * probability),
        beta: -stats::std_normal_quantile(probability),
        samples,
        accepted: r.accepted,
        rejected: r.rejected,
        failures: (r.mean[1] * r.accepted as f64).round() as usize,
        evaluations: samples,
        rejections: r.rejections,
        seed,
    })
}

/// Which methods [`exceedance`] runs (importance sampling needs FORM's design point, so it
/// runs FORM too).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ExceedMethods {
    /// FORM.
    pub form: bool,
    /// Crude Monte Carlo.
    pub monte_carlo: bool,
    /// Importance sampling at the design point.
    pub importance_sampling: bool,
}

/// A random parameter of an [`ExceedReport`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RandomParam {
    /// Its name.
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// Its mean.
    pub mean: f64,
    /// Its standard deviation.
    pub sd: f64,
    /// Its distribution.
    pub dist: crate::stats::DistKind,
}

/// The peak and its nearest separate rival at the design point: where they are close, the
/// peak's gradient jumps nearby and the tangent plane of FORM may be poor.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Envelope {
    /// The peak's time at the design point, in s.
    pub time: f64,
    /// The rival's time, if there is one.
    pub rival_time: Option<f64>,
    /// `(peak - rival) / peak` (1 without a rival).
    pub gap: f64,
}

/// The relative gap between the peak and its rival below which [`exceedance`] warns.
pub const RIVAL_GAP_WARNING: f64 = 0.02;

/// Everything [`exceedance`] computed (the JSON of `vbi exceed`, documented in `docs/cli.md`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ExceedReport {
    /// The model's name.
    pub model: String,
    /// The model file.
    pub model_file: String,
    /// The limited quantity.
    pub quantity: Quantity,
    /// The response it is of (`W`, `A`, `F_c`).
    pub response: String,
    /// The limit.
    pub limit: f64,
    /// The quantity's unit: `m` for `|W|`, `m/s^2` for `|A|`, `-` for the DAF; empty for a
    /// response that is not a quantity (`F_c`: its model file's comment states it).
    pub unit: String,
    /// The position, in m.
    pub x: f64,
    /// The number of modes.
    pub modes: u32,
    /// The first and last time of the window (equal for [`Quantity::At`]).
    pub window: (f64, f64),
    /// The number of times in the window.
    pub n_times: usize,
    /// The random parameters.
    pub random: Vec<RandomParam>,
    /// Their correlations (of the underlying normals), by name.
    pub correlations: Vec<super::report::Correlated>,
    /// The quantity at the mean parameters.
    pub at_mean: f64,
    /// FORM's result, if run.
    pub form: Option<FormResult>,
    /// Breitung's second-order check of FORM at its design point ([`sorm`]), with FORM, for
    /// [`Quantity::At`] (the peak and the DAF are not smooth enough in the parameters for a
    /// Hessian by differences).
    pub sorm: Option<Sorm>,
    /// Crude Monte Carlo, if run.
    pub monte_carlo: Option<SampledProbability>,
    /// Importance sampling, if run.
    pub importance_sampling: Option<SampledProbability>,
    /// The peak and its rival at the design point (peak and DAF, with FORM).
    pub envelope: Option<Envelope>,
    /// Warnings about the inputs and the results.
    pub warnings: Vec<super::report::Warning>,
    /// Wall time of each method in ms: FORM, Monte Carlo, importance sampling.
    pub timing_ms: [Option<f64>; 3],
}

impl ExceedReport {
    /// `peak |A|`, `|W| at t = 3.6 s`, `DAF`.
    pub fn describe(&self) -> String {
        self.quantity.describe(&self.response)
    }
}

/// The warning that the peak at the mean parameters has a rival within
/// [`GAP_SDS`](super::peak::GAP_SDS) first-order SDs of their gap (the peak block's envelope
/// check, [`super::peak::gap_sd`]): then either can be the largest, failure is the union of
/// their events, each with its own design point, and FORM (and SORM) see one of them.
fn near_equal_peaks_at_mean(
    study: &super::Study<'_>,
    response: &Response<'_>,
    mean: &[f64],
) -> Result<Option<super::report::Warning>, AnalysisError> {
    if matches!(study.grid.road, Surface::RandomPhases { .. }) {
        return Ok(None);
    }
    let peak = peak_of(&response.history(mean, Order::Gradient)?)?;
    let Some(rival) = &peak.rival else {
        return Ok(None);
    };
    let (_, rnd, cov) = super::methods::prepare(study.model, &study.scenario, response.grid())?;
    let sd = super::peak::gap_sd(&peak.at, rival, &rnd, &cov);
    let gap = peak.at.magnitude - rival.magnitude;
    if !(sd > 0.0 && gap / sd < super::peak::GAP_SDS) {
        return Ok(None);
    }
    Ok(Some(super::report::Warning {
        message: format!(
            "at the mean parameters the peak at t = {} s and the one at t = {} s differ by {} \
             first-order SDs of their gap (< {}): either can be the largest, so failure is the \
             union of their events, each with its own design point, and FORM (and SORM) see one \
             of them: their probability is then too low; trust importance sampling or Monte \
             Carlo (--method is,mc)",
            Num(peak.at.time),
            Num(rival.time),
            Num((gap / sd * 100.0).round() / 100.0),
            super::peak::GAP_SDS
        ),
    }))
}

/// The probability that `quantity` exceeds `limit` in `study` (its model, scenario, grid and
/// Monte Carlo settings: `study.mc.samples` samples from `study.mc.seed` for each sampling
/// method), by `methods`. `progress` is called with the sampling method and its samples done.
pub fn exceedance(
    study: &super::Study<'_>,
    quantity: Quantity,
    limit: f64,
    methods: ExceedMethods,
    progress: Option<&(dyn Fn(Sampling, usize) + Sync)>,
) -> Result<ExceedReport, AnalysisError> {
    use super::report::Warning;
    use std::time::Instant;
    let model = study.model;
    let plan = model.plan();
    let response = Response::new(model, &study.grid, quantity)?;
    let state = LimitState::new(response, limit)?;
    let tr = Transform::new(&study.scenario)?;
    let samples = study.mc.samples;
    if (methods.monte_carlo || methods.importance_sampling) && samples == 0 {
        return Err(AnalysisError::Setting(
            "--samples 0: Monte Carlo and importance sampling need at least one sample".into(),
        ));
    }
    let mut warnings = Vec::new();
    let mean = tr.physical(&vec![0.0; tr.dim()]);
    let (q_mean, _) = state.response.evaluate(&mean, false)?;
    if q_mean == 0.0 && !matches!(quantity, Quantity::Daf) {
        return Err(AnalysisError::Setting(format!(
            "{} is 0 at the mean parameters at x = {} m (a support?): nothing there can exceed \
             a limit; give another position with --x",
            state.response.describe(),
            Num(study.grid.x)
        )));
    }
    if q_mean >= limit {
        warnings.push(Warning {
            message: format!(
                "the limit {} is already exceeded at the mean parameters ({} = {}): the \
                 reliability index is negative and the probability above 1/2",
                Num(limit),
                state.response.describe(),
                Num(q_mean)
            ),
        });
    }
    if !matches!(quantity, Quantity::At { .. }) {
        if let Some(w) = near_equal_peaks_at_mean(study, &state.response, &mean)? {
            warnings.push(w);
        }
    }
    let mut timing = [None; 3];
    let mut form_result = None;
    let mut sorm_result = None;
    let mut envelope = None;
    if methods.form || methods.importance_sampling {
        let start = Instant::now();
        let r = form(&state, &tr, &FormOptions::default())?;
        if !r.tangent_consistent {
            warnings.push(Warning {
                message: format!(
                    "FORM's design point (|u*| = {}, {}) is a stationary point of the distance \
                     where the tangent plane puts the mean point on the wrong side of the limit: \
                     the limit surface is strongly curved there and FORM's probability {} means \
                     little (check with --method mc)",
                    Num(r.beta.abs()),
                    describe_point(&tr, &r.design_params),
                    Num(r.probability)
                ),
            });
        }
        if !matches!(quantity, Quantity::At { .. }) {
            let peak = state.response.peak(&r.design_params, false)?;
            let gap = peak.rival.as_ref().map_or(1.0, |rv| {
                (peak.at.magnitude - rv.magnitude) / peak.at.magnitude
            });
            if gap < RIVAL_GAP_WARNING {
                warnings.push(Warning {
                    message: format!(
                        "at the design point the peak at t = {} s and the one at t = {} s differ \
                         by {:.2}%: the peak's gradient jumps nearby, so FORM's tangent plane may \
                         be poor there (compare with importance sampling: --method form,is)",
                        Num(peak.at.time),
                        Num(peak.rival.as_ref().map_or(f64::NAN, |rv| rv.time)),
                        gap * 100.0
                    ),
                });
            }
            envelope = Some(Envelope {
                time: peak.at.time,
                rival_time: peak.rival.map(|rv| rv.time),
                gap,
            });
        }
        // the second-order check where the limit state is smooth: the peak's gradient jumps
        // where its time moves to another grid interval or to a rival, which a Hessian by
        // differences of the gradient would read as curvature
        if matches!(quantity, Quantity::At { .. }) {
            sorm_result = sorm(&state, &tr, &r)?;
        }
        timing[0] = Some(start.elapsed().as_secs_f64() * 1e3);
        if let Some(p) = sorm_result.as_ref().and_then(|s| s.probability) {
            if (p / r.probability - 1.0).abs() > SORM_WARNING {
                warnings.push(Warning {
                    message: format!(
                        "the limit surface is curved at FORM's design point: SORM (Breitung, \
                         the curvatures from {} more model evaluations) gives P = {:.3e}, \
                         {:+.0}% from FORM's {:.3e}; trust importance sampling (--method is), \
                         which samples around the design point",
                        sorm_result.as_ref().map_or(0, |s| s.evaluations),
                        p,
                        (p / r.probability - 1.0) * 100.0,
                        r.probability
                    ),
                });
            }
        }
        form_result = Some(r);
    }
    let stage = |method: Sampling| {
        move |done: usize| {
            if let Some(report) = progress {
                report(method, done);
            }
        }
    };
    let mut monte = None;
    if methods.monte_carlo {
        let start = Instant::now();
        let report = stage(Sampling::MonteCarlo);
        let r = monte_carlo(&state, &tr, samples, study.mc.seed, Some(&report))?;
        timing[1] = Some(start.elapsed().as_secs_f64() * 1e3);
        monte = Some(r);
    }
    let mut is = None;
    if let (true, Some(f)) = (methods.importance_sampling, &form_result) {
        let start = Instant::now();
        let report = stage(Sampling::ImportanceSampling);
        let r = importance_sampling(
            &state,
            &tr,
            &f.design_u,
            samples,
            study.mc.seed,
            Some(&report),
        )?;
        timing[2] = Some(start.elapsed().as_secs_f64() * 1e3);
        is = Some(r);
    }
    for r in monte.iter().chain(is.iter()) {
        if r.rejected > 0 {
            warnings.push(Warning {
                message: format!(
                    "{}: {} of {} samples rejected by the model (the first: {}); the estimate \
                     is over the accepted ones",
                    r.method.label(),
                    r.rejected,
                    r.samples,
                    r.rejections.first().map_or("", |x| x.1.as_str())
                ),
            });
        }
        if r.failures == 0 {
            warnings.push(Warning {
                message: format!(
                    "{}: no sample of {} exceeded the limit (the probability is below about \
                     3/{} = {}: give more --samples{})",
                    r.method.label(),
                    r.accepted,
                    r.accepted,
                    Num(3.0 / r.accepted.max(1) as f64),
                    if r.method == Sampling::MonteCarlo {
                        ", or use importance sampling, --method is"
                    } else {
                        ""
                    }
                ),
            });
        }
    }
    let times = &state.response.grid().times;
    // the DAF is a ratio; a response of a quantity has its unit, another (`F_c`) the one its
    // model file's comment states
    let response = state.response.name.clone();
    let unit = match quantity {
        Quantity::Daf => "-",
        _ => super::study::Quantity::of_response(&response).map_or("", |q| q.unit()),
    };
    let sc = &study.scenario;
    Ok(ExceedReport {
        model: plan.name.to_string(),
        model_file: plan.file.to_string(),
        quantity,
        response,
        limit,
        unit: unit.to_string(),
        x: study.grid.x,
        modes: study.grid.modes,
        window: (
            times.first().copied().unwrap_or(0.0),
            times.last().copied().unwrap_or(0.0),
        ),
        n_times: times.len(),
        random: sc
            .params
            .iter()
            .filter(|p| p.random)
            .map(|p| RandomParam {
                name: p.name.clone(),
                unit: p.unit.clone(),
                mean: p.mean,
                sd: p.sd(),
                dist: p.dist,
            })
            .collect(),
        correlations: sc
            .correlations
            .iter()
            .map(|c| super::report::Correlated {
                between: [sc.params[c.a].name.clone(), sc.params[c.b].name.clone()],
                r: c.r,
            })
            .collect(),
        at_mean: q_mean,
        form: form_result,
        sorm: sorm_result,
        monte_carlo: monte,
        importance_sampling: is,
        envelope,
        warnings,
        timing_ms: timing,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::DistKind;
    use crate::Engine;

    /// A scenario of the smooth-road model with `random` random (their default spreads).
    fn scenario(random: &[&str]) -> Scenario {
        let k = Engine::from_source(
            include_str!("../../../model/smooth_road.vbi"),
            "smooth_road.vbi",
        )
        .unwrap();
        let mut sc = Scenario::from_plan(k.plan());
        sc.set_random(random).unwrap();
        sc
    }

    #[test]
    fn the_normal_cdf_is_accurate_in_both_tails() {
        assert_eq!(std_normal_cdf(0.0), 0.5);
        for (x, p) in [
            (-1.0, 0.158_655_253_931_457_05),
            (-2.326_347_874_040_841, 0.01),
            (-4.264_890_793_922_825, 1e-5),
            (-8.0, 6.220_960_574_271_785e-16),
        ] {
            let got = std_normal_cdf(x);
            assert!((got - p).abs() <= 1e-13 * p, "Phi({x}) = {got}, not {p}");
        }
        assert!((std_normal_cdf(3.0) + std_normal_cdf(-3.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_linear_limit_state_in_correlated_normals_is_solved_exactly() {
        // g = a0 - a_E E - a_ms m_s, E and m_s normal with correlation 0.4
        let mut sc = scenario(&["E", "m_s"]);
        sc.set_correlation("E", "m_s", 0.4).unwrap();
        let (ie, im) = (sc.index("E").unwrap(), sc.index("m_s").unwrap());
        let (se, sm) = (sc.params[ie].sd(), sc.params[im].sd());
        let (me, mm) = (sc.params[ie].mean, sc.params[im].mean);
        let (ae, am) = (1.0 / se, 2.0 / sm);
        let a0 = ae * me + am * mm + 3.0 * (1.0f64 + 4.0 + 2.0 * 0.4 * 2.0).sqrt();
        let n = sc.params.len();
        let g = move |p: &[f64], gradient: bool| {
            let mut grad = vec![];
            if gradient {
                grad = vec![0.0; n];
                grad[ie] = -ae;
                grad[im] = -am;
            }
            Ok((a0 - ae * p[ie] - am * p[im], grad))
        };
        let tr = Transform::new(&sc).unwrap();
        let r = form(&g, &tr, &FormOptions::default()).unwrap();
        // beta = (a0 - a.mu) / sqrt(a' C a) = 3
        assert!((r.beta - 3.0).abs() < 1e-10, "{}", r.beta);
        assert!((r.probability - std_normal_cdf(-3.0)).abs() < 1e-15);
        assert!((r.importance.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(r.g_design.abs() < 1e-9 * r.g_mean.abs());
        assert!(r.tangent_consistent);
        // one HL-RF step lands on the design point, the second confirms it
        assert_eq!((r.iterations, r.evaluations), (2, 3));
    }

    #[test]
    fn sorm_finds_the_curvature_of_a_parabolic_limit_state() {
        // G(u) = beta - u_E + c/2 u_ms^2 in the standard normals of E and m_s: one curvature c
        // (Breitung exact up to O(1/beta)); the exact probability E[Phi(-beta - c u^2 / 2)]
        let sc = scenario(&["E", "m_s"]);
        let (ie, im) = (sc.index("E").unwrap(), sc.index("m_s").unwrap());
        let (se, sm) = (sc.params[ie].sd(), sc.params[im].sd());
        let (me, mm) = (sc.params[ie].mean, sc.params[im].mean);
        let n = sc.params.len();
        let tr = Transform::new(&sc).unwrap();
        for (beta, c) in [(3.0, 0.2), (3.0, -0.2), (4.0, 0.5), (2.5, 0.0)] {
            let g = move |p: &[f64], gradient: bool| {
                let (ue, um) = ((p[ie] - me) / se, (p[im] - mm) / sm);
                let mut grad = vec![];
                if gradient {
                    grad = vec![0.0; n];
                    grad[ie] = -1.0 / se;
                    grad[im] = c * um / sm;
                }
                Ok((beta - ue + 0.5 * c * um * um, grad))
            };
            let r = form(&g, &tr, &FormOptions::default()).unwrap();
            let s = sorm(&g, &tr, &r).unwrap().unwrap();
            assert_eq!(s.evaluations, 5);
            assert_eq!(s.curvatures.len(), 1);
            assert!(
                (s.curvatures[0] - c).abs() < 1e-8,
                "{:?} vs {c}",
                s.curvatures
            );
            // the exact probability by the trapezoidal rule over u_ms
            let (h, mut exact) = (1e-3, 0.0);
            for i in -10_000..=10_000 {
                let u = f64::from(i) * h;
                let w = (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
                exact += h * w * std_normal_cdf(-beta - 0.5 * c * u * u);
            }
            let p = s.probability.unwrap();
            eprintln!(
                "beta {beta} c {c}: FORM {:e} SORM {p:e} exact {exact:e}",
                r.probability
            );
            assert!((p / exact - 1.0).abs() < 0.03, "{p} vs {exact}");
            if c != 0.0 {
                assert!((r.probability / exact - 1.0).abs() > 0.1);
            }
        }
    }

    #[test]
    fn a_lognormal_capacity_is_the_exact_log_space_index() {
        // g = limit - m_s with m_s lognormal: beta = (ln limit - lambda) / zeta
        let mut sc = scenario(&["m_s"]);
        sc.set_dist("m_s", DistKind::LogNormal).unwrap();
        let im = sc.index("m_s").unwrap();
        let n = sc.params.len();
        let limit = 2000.0;
        let g = move |p: &[f64], gradient: bool| {
            let mut grad = vec![];
            if gradient {
                grad = vec![0.0; n];
                grad[im] = -1.0;
            }
            Ok((limit - p[im], grad))
        };
        let tr = Transform::new(&sc).unwrap();
        let r = form(&g, &tr, &FormOptions::default()).unwrap();
        let (lambda, zeta) = sc.params[im].distribution().log_params().unwrap();
        let exact = (f64::ln(limit) - lambda) / zeta;
        assert!((r.beta - exact).abs() < 1e-8, "{} vs {exact}", r.beta);
        assert!((r.design[0] - limit).abs() < 1e-6 * limit);
    }

    #[test]
    fn sampling_agrees_with_the_exact_probability_of_a_linear_limit_state() {
        let sc = scenario(&["E", "m_s"]);
        let (ie, im) = (sc.index("E").unwrap(), sc.index("m_s").unwrap());
        let (se, sm) = (sc.params[ie].sd(), sc.params[im].sd());
        let (me, mm) = (sc.params[ie].mean, sc.params[im].mean);
        let n = sc.params.len();
        let make = |beta: f64| {
            move |p: &[f64], gradient: bool| {
                let mut grad = vec![];
                if gradient {
                    grad = vec![0.0; n];
                    grad[ie] = -1.0 / se;
                    grad[im] = -1.0 / sm;
                }
                let g = beta * 2f64.sqrt() - (p[ie] - me) / se - (p[im] - mm) / sm;
                Ok((g, grad))
            }
        };
        let tr = Transform::new(&sc).unwrap();
        let g2 = make(2.326_347_874_040_841);
        let mc = monte_carlo(&g2, &tr, 40_000, 7, None).unwrap();
        assert!(mc.ci95.0 < 0.01 && 0.01 < mc.ci95.1, "{mc:?}");
        let g5 = make(4.264_890_793_922_825);
        let r = form(&g5, &tr, &FormOptions::default()).unwrap();
        let is = importance_sampling(&g5, &tr, &r.design_u, 4000, 7, None).unwrap();
        assert!(is.ci95.0 < 1e-5 && 1e-5 < is.ci95.1, "{is:?}");
        assert!(is.cov < 0.05, "{is:?}");
        // the same seed, the same estimate
        let again = importance_sampling(&g5, &tr, &r.design_u, 4000, 7, None).unwrap();
        assert_eq!(is.probability, again.probability);
    }

    #[test]
    fn a_zero_gradient_or_an_unreachable_limit_is_a_clear_error() {
        let sc = scenario(&["E"]);
        let tr = Transform::new(&sc).unwrap();
        let n = sc.params.len();
        let flat = move |_: &[f64], gradient: bool| {
            Ok((1.0, if gradient { vec![0.0; n] } else { vec![] }))
        };
        let e = form(&flat, &tr, &FormOptions::default()).unwrap_err();
        assert!(e.to_string().contains("zero gradient"), "{e}");
        assert!(e.to_string().contains("E = 32000000000"), "{e}");
        // g = 2 - tanh(z): never below 1, the iterates run away
        let ie = sc.index("E").unwrap();
        let sd = sc.params[ie].sd();
        let mean = sc.params[ie].mean;
        let bounded = move |p: &[f64], gradient: bool| {
            let z: f64 = (p[ie] - mean) / sd;
            let mut grad = vec![];
            if gradient {
                grad = vec![0.0; n];
                grad[ie] = -(1.0 - z.tanh().powi(2)) / sd;
            }
            Ok((2.0 - z.tanh(), grad))
        };
        let e = form(&bounded, &tr, &FormOptions::default()).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("did not converge") || m.contains("line search") || m.contains("zero"),
            "{m}"
        );
    }

    #[test]
    fn no_random_parameter_is_an_error() {
        let sc = scenario(&[]);
        let e = Transform::new(&sc).unwrap_err();
        assert!(e.to_string().contains("--random"), "{e}");
    }
}
