//! The moment methods and Monte Carlo over a time grid.

use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};
use std::time::{Duration, Instant};

use nalgebra::DMatrix;

use super::error::AnalysisError;
use super::random_road::{self, RandomRoad};
use super::scenario::Scenario;
use crate::eval::{self, check_requirements, evaluate_into, ModeProgress, Request, Workspace};
use crate::lower::plan::Kernels;
pub use crate::lower::plan::Order;
use crate::stats::{self, Design, Sampler};
use crate::symbolic::build::hess_index;

/// Where and when the response is evaluated.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Position along the span.
    pub x: f64,
    /// Time points.
    pub times: Vec<f64>,
    /// Number of modes.
    pub modes: u32,
    /// The road surface: smooth (`r = 0`), one fixed profile, or random phases. Every method
    /// takes it from here.
    pub road: Surface,
    /// Which `response` of the model file (0: the first; closed-form models have one).
    pub response: usize,
    /// A coupled model's largest integration step in s (`None`: the default).
    pub step: Option<f64>,
}

/// The road surface of a [`Grid`], for models that use `r`.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Surface {
    /// No roughness, `r = 0`.
    #[default]
    Smooth,
    /// One road realisation: the moments are over the parameters alone, for this road.
    Fixed(crate::road::Profile),
    /// A spectrum's harmonics with independent uniform phases: the moments are over the
    /// parameters and the phases ([`super::random_road`]). Only first order and Monte Carlo.
    RandomPhases {
        /// The spectrum and its harmonics.
        road: RandomRoad,
        /// Whether the first order adds the roughness-sensitivity term (about one first-order
        /// evaluation per harmonic).
        sensitivity: bool,
    },
}

impl Surface {
    /// The fixed profile, if the road is one.
    pub fn profile(&self) -> Option<&crate::road::Profile> {
        match self {
            Surface::Fixed(p) => Some(p),
            _ => None,
        }
    }

    /// Whether the road is rough (fixed or random).
    pub fn is_rough(&self) -> bool {
        !matches!(self, Surface::Smooth)
    }
}

impl Grid {
    /// The request of the value at parameters `p` on this grid: its position, times, modes,
    /// response and integration step, on a smooth road (the road is the caller's to set).
    pub fn request<'a>(&'a self, p: &'a [f64]) -> Request<'a> {
        let req = Request::new(p, self.x, &self.times, self.modes).with_response(self.response);
        match self.step {
            Some(h) => req.with_step(h),
            None => req,
        }
    }

    /// `t_k = k * dt` for `k = 0..=n`, `n = round(t_end / dt)` (the last point is moved to
    /// `t_end` exactly when `t_end` is not a multiple of `dt`, within 1e-9 relative).
    pub fn uniform_times(t_end: f64, dt: f64) -> Result<Vec<f64>, AnalysisError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(AnalysisError::BadSetting {
                what: "the time step dt",
                expected: "a positive number",
                value: dt,
            });
        }
        if !(t_end.is_finite() && t_end >= 0.0) {
            return Err(AnalysisError::BadSetting {
                what: "the end time t_end",
                expected: "a non-negative number",
                value: t_end,
            });
        }
        let steps = t_end / dt;
        if steps > 1e7 {
            return Err(AnalysisError::BadSetting {
                what: "t_end / dt (the number of time steps)",
                expected: "at most 1e7",
                value: steps,
            });
        }
        let n = (steps * (1.0 + 1e-9)).floor() as usize;
        let mut t: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
        if (n as f64 * dt - t_end).abs() > 1e-9 * t_end.max(dt) {
            t.push(t_end);
        } else if let Some(last) = t.last_mut() {
            *last = t_end;
        }
        Ok(t)
    }

    /// Checks the grid: a finite position, at least one mode, finite times (at least one).
    pub fn validate(&self) -> Result<(), AnalysisError> {
        if !self.x.is_finite() {
            return Err(AnalysisError::BadSetting {
                what: "the position x",
                expected: "a finite number",
                value: self.x,
            });
        }
        if self.modes == 0 {
            return Err(AnalysisError::BadSetting {
                what: "the number of modes",
                expected: "at least 1",
                value: 0.0,
            });
        }
        if self.times.is_empty() {
            return Err(AnalysisError::NoTimes);
        }
        if let Some(&t) = self.times.iter().find(|t| !t.is_finite()) {
            return Err(AnalysisError::BadSetting {
                what: "a time",
                expected: "a finite number",
                value: t,
            });
        }
        Ok(())
    }
}

/// Which moment estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// First-order perturbation (the paper's RVFMM), generated gradient.
    FirstOrder,
    /// Second-order moments, generated gradient and Hessian.
    SecondOrder,
    /// First order with a finite-difference gradient.
    FdFirstOrder,
    /// Second order with finite-difference gradient and Hessian.
    FdSecondOrder,
    /// Monte Carlo.
    MonteCarlo,
    /// Sobol indices by Monte Carlo ([`super::sobol`]).
    Sobol,
    /// Polynomial chaos ([`super::pce`]).
    Pce,
}

impl Method {
    /// A short human-readable name.
    pub fn label(self) -> &'static str {
        match self {
            Method::FirstOrder => "first order",
            Method::SecondOrder => "second order",
            Method::FdFirstOrder => "first order (FD)",
            Method::FdSecondOrder => "second order (FD)",
            Method::MonteCarlo => "Monte Carlo",
            Method::Sobol => "Sobol indices",
            Method::Pce => "chaos",
        }
    }
}

/// The parts of a first-order SD over a road with random phases: the total variance is the sum
/// of their squares.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SdParts {
    /// `sqrt(Var_phi)` at the mean parameters: the SD from the road's phases alone.
    pub phase: Vec<f64>,
    /// `sqrt(g_0' C g_0)`: the SD from the parameters on a smooth road.
    pub parameters: Vec<f64>,
    /// `sqrt(sum_k a_k^2/2 |grad Z_k|_C^2)`: the parameter SD of the roughness response, when
    /// asked for ([`Surface::RandomPhases`]'s `sensitivity`).
    pub sensitivity: Option<Vec<f64>>,
}

/// The mean and standard deviation of the response at every time of a grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// How it was computed.
    pub method: Method,
    /// Mean at each time.
    pub mean: Vec<f64>,
    /// Standard deviation at each time.
    pub sd: Vec<f64>,
    /// For each random parameter (in [`Scenario::random_indices`] order), its first-order
    /// contribution to the standard deviation at each time: `sqrt(g_i (C g)_i)` where `g` is
    /// the gradient and `C` the covariance of the random inputs. For independent inputs this is
    /// `|dW/dtheta_i| sd_i`, the square root of the parameter's share of the first-order
    /// variance, and also the first-order SD with that parameter alone random (the shares add
    /// up to the first-order variance, not the SDs). With correlated inputs a share can be
    /// negative; it is reported as `-sqrt(|share|)`. Empty for Monte Carlo.
    /// With random phases the shares are of the smooth part `Var_theta[W_0]`.
    pub sd_by_parameter: Vec<Vec<f64>>,
    /// The parts of the SD: first order over a road with random phases only.
    pub parts: Option<SdParts>,
    /// Wall time, evaluation included.
    pub wall: Duration,
}

/// The parameters at their means, the indices of the random ones and their covariance.
pub(super) type Prepared = (Vec<f64>, Vec<usize>, DMatrix<f64>);

/// Checks the scenario and grid, and the model's requirements at the mean.
pub(super) fn prepare(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
) -> Result<Prepared, AnalysisError> {
    if grid.road.is_rough() && !k.plan().uses_road {
        return Err(AnalysisError::ModelIgnoresRoad {
            model: k.plan().name.to_string(),
        });
    }
    grid.validate()?;
    sc.validate()?;
    let p = sc.means();
    eval::validate(k.plan(), &p, &grid.times, grid.modes)?;
    check_requirements(k, &p, grid.x)?;
    let cov = sc.covariance()?;
    Ok((p, sc.random_indices(), cov))
}

/// `sign(s) sqrt(|s|)`.
pub(super) fn signed_sqrt(s: f64) -> f64 {
    s.signum() * s.abs().sqrt()
}

/// Moments at every time from the gradient and (for [`Order::Hessian`]) the Hessian with respect
/// to the random parameters, `grad(t)` filling `g` and `hess(t)` filling `h`.
fn moments_over_time(
    n_times: usize,
    cov: &DMatrix<f64>,
    order: Order,
    method: Method,
    start: Instant,
    mut fill: impl FnMut(usize, &mut f64, &mut [f64], &mut DMatrix<f64>),
) -> Estimate {
    let nr = cov.nrows();
    let mut g = vec![0.0; nr];
    let mut h = DMatrix::zeros(nr, nr);
    let mut mean = Vec::with_capacity(n_times);
    let mut sd = Vec::with_capacity(n_times);
    let mut by = vec![Vec::with_capacity(n_times); nr];
    // the first order's contributions, reused from one time to the next
    let mut contributions = vec![0.0; nr];
    for ti in 0..n_times {
        let mut value = 0.0;
        fill(ti, &mut value, &mut g, &mut h);
        let second;
        let (m, var, c) = match order {
            Order::Value | Order::Gradient => {
                let var = stats::first_order_into(&g, cov, &mut contributions);
                (value, var, &contributions[..])
            }
            Order::Hessian => {
                second = stats::second_order(value, &g, &h, cov);
                (second.mean, second.var, &second.contributions[..])
            }
        };
        mean.push(m);
        // as `Moments::sd`
        sd.push(var.max(0.0).sqrt());
        for (b, c) in by.iter_mut().zip(c) {
            b.push(signed_sqrt(*c));
        }
    }
    Estimate {
        method,
        mean,
        sd,
        sd_by_parameter: by,
        parts: None,
        wall: start.elapsed(),
    }
}

/// The error of a method that needs one road profile, given random phases.
fn no_random_phases(grid: &Grid, method: &'static str) -> Result<(), AnalysisError> {
    match grid.road {
        Surface::RandomPhases { .. } => Err(AnalysisError::Unsupported {
            method,
            context:
                "over a road with random phases (fixed phases give every method on one realisation)",
        }),
        _ => Ok(()),
    }
}

/// Moments from the generated (or interpreted) derivative kernels; `progress` reports the
/// modes done.
fn kernel_moments(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    order: Order,
    progress: ModeProgress<'_>,
) -> Result<Estimate, AnalysisError> {
    // the first-order estimate needs the gradient even if asked for less
    let order = order.max(Order::Gradient);
    let start = Instant::now();
    let (p, rnd, cov) = prepare(k, sc, grid)?;
    // only the random parameters' derivatives are read
    let req = Request {
        progress,
        ..grid
            .request(&p)
            .with_order(order)
            .with_road(grid.road.profile())
            .with_wrt(&rnd)
    };
    let hist = eval::evaluate(k, &req)?;
    let n = p.len();
    let method = match order {
        Order::Value | Order::Gradient => Method::FirstOrder,
        Order::Hessian => Method::SecondOrder,
    };
    Ok(moments_over_time(
        grid.times.len(),
        &cov,
        order,
        method,
        start,
        |ti, value, g, h| {
            let row = hist.row(ti);
            *value = row[0];
            for (a, &ia) in rnd.iter().enumerate() {
                g[a] = row[1 + ia];
                if order == Order::Hessian {
                    for (b, &ib) in rnd.iter().enumerate() {
                        h[(a, b)] = row[1 + n + hess_index(ia, ib)];
                    }
                }
            }
        },
    ))
}

/// First-order (RVFMM) moments: `mean = W(mu)`, `Var = g' C g` with `g` the generated gradient
/// at the mean and `C` the covariance of the random parameters. Exact for a response linear in
/// the random parameters, whatever their distribution. Over a road with random phases, the
/// moments over parameters and phases with [`Estimate::parts`] ([`super::random_road`]).
pub fn first_order(k: &dyn Kernels, sc: &Scenario, grid: &Grid) -> Result<Estimate, AnalysisError> {
    first_order_reporting(k, sc, grid, None)
}

/// [`first_order`], `progress` reporting the modes done.
pub(super) fn first_order_reporting(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    progress: ModeProgress<'_>,
) -> Result<Estimate, AnalysisError> {
    match &grid.road {
        Surface::RandomPhases { road, sensitivity } => {
            random_road::first_order(k, sc, grid, road, *sensitivity, progress)
        }
        _ => kernel_moments(k, sc, grid, Order::Gradient, progress),
    }
}

/// Second-order moments: `mean = W(mu) + tr(H C)/2`, `Var = g' C g + tr((H C)^2)/2`, with the
/// generated gradient `g` and Hessian `H` at the mean.
///
/// These are the exact mean and variance of the second-order Taylor polynomial of `W` when the
/// random parameters are jointly Gaussian (the variance uses the Gaussian third and fourth
/// moments: zero skewness, `E[z^4] = 3`). For lognormal inputs they use only the inputs' means
/// and covariance, so they are an approximation even for a quadratic response.
pub fn second_order(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
) -> Result<Estimate, AnalysisError> {
    second_order_reporting(k, sc, grid, None)
}

/// [`second_order`], `progress` reporting the modes done.
pub(super) fn second_order_reporting(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    progress: ModeProgress<'_>,
) -> Result<Estimate, AnalysisError> {
    no_random_phases(grid, "second order")?;
    kernel_moments(k, sc, grid, Order::Hessian, progress)
}

/// Relative step of [`finite_difference`]: `h_i = FD_STEP * |mean_i|` (or `FD_STEP * sd_i` for
/// a zero mean).
pub const FD_STEP: f64 = 1e-4;

/// The same moments as [`first_order`] or [`second_order`], with the derivatives taken by
/// central finite differences of value-only ([`Order::Value`]) evaluations instead of the derivative
/// kernels: a baseline and a cross-check.
///
/// Step `h_i = FD_STEP * |mean_i|` for each random parameter (`FD_STEP * sd_i` if the mean is
/// 0). Gradient `(W(+h_i) - W(-h_i)) / (2 h_i)`; Hessian diagonal
/// `(W(+h_i) - 2 W + W(-h_i)) / h_i^2`, off-diagonal
/// `(W(+h_i,+h_j) - W(+h_i,-h_j) - W(-h_i,+h_j) + W(-h_i,-h_j)) / (4 h_i h_j)`. With a relative
/// step of 1e-4 the truncation error is about 1e-8 relative and the rounding error about 1e-12
/// (gradient) and 1e-8 (Hessian). Needs `1 + 2n` evaluations for first order and
/// `1 + 2n + 2n(n-1)` for second order (`n` random parameters), run in parallel. `order` is the
/// highest derivative: [`Order::Gradient`] for first order, [`Order::Hessian`] for second order
/// ([`Order::Value`] is rejected).
pub fn finite_difference(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    order: Order,
) -> Result<Estimate, AnalysisError> {
    finite_difference_reporting(k, sc, grid, order, None)
}

/// [`finite_difference`], `progress` reporting the modes done over all its evaluations (each
/// evaluation's modes counted once, in increasing order).
pub(super) fn finite_difference_reporting(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    order: Order,
    progress: ModeProgress<'_>,
) -> Result<Estimate, AnalysisError> {
    use rayon::prelude::*;
    if order == Order::Value {
        return Err(AnalysisError::Unsupported {
            method: "a moment estimate without derivatives (Order::Value)",
            context: "from finite differences; use Order::Gradient (first order) or Order::Hessian (second order)",
        });
    }
    no_random_phases(grid, "finite differences")?;
    let start = Instant::now();
    let (p, rnd, cov) = prepare(k, sc, grid)?;
    let steps: Vec<f64> = rnd
        .iter()
        .map(|&i| {
            let m = p[i].abs();
            FD_STEP * if m > 0.0 { m } else { sc.params[i].sd() }
        })
        .collect();
    // the perturbations: (a, sa, b, sb) with b = usize::MAX for a single-parameter step
    let nr = rnd.len();
    let mut shifts: Vec<Vec<(usize, f64)>> = vec![vec![]];
    for a in 0..nr {
        shifts.push(vec![(a, 1.0)]);
        shifts.push(vec![(a, -1.0)]);
    }
    if order == Order::Hessian {
        for a in 0..nr {
            for b in 0..a {
                for (sa, sb) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    shifts.push(vec![(a, sa), (b, sb)]);
                }
            }
        }
    }
    // the modes done over all the evaluations, reported under a lock so that the counts
    // arrive in increasing order
    let total = shifts.len() * grid.modes as usize;
    let done = std::sync::Mutex::new(0usize);
    let values: Vec<Vec<f64>> = shifts
        .par_iter()
        .map(|s| {
            let mut q = p.clone();
            for &(a, sign) in s {
                q[rnd[a]] += sign * steps[a];
            }
            let last = AtomicUsize::new(0);
            let add = |d: usize, _: usize| {
                if let Some(report) = progress {
                    let new = d - last.swap(d, AtomicOrdering::Relaxed);
                    if let Ok(mut n) = done.lock() {
                        *n += new;
                        report(*n, total);
                    }
                }
            };
            let req = grid.request(&q).with_road(grid.road.profile());
            let req = match progress {
                Some(_) => req.with_progress(&add),
                None => req,
            };
            eval::evaluate(k, &req).map(|h| h.values())
        })
        .collect::<Result<_, _>>()?;
    let plus = |a: usize| &values[1 + 2 * a];
    let minus = |a: usize| &values[2 + 2 * a];
    // index of the mixed evaluations of (a, b), b < a
    let mixed = |a: usize, b: usize| 1 + 2 * nr + 4 * (a * (a - 1) / 2 + b);
    let method = match order {
        Order::Value | Order::Gradient => Method::FdFirstOrder,
        Order::Hessian => Method::FdSecondOrder,
    };
    Ok(moments_over_time(
        grid.times.len(),
        &cov,
        order,
        method,
        start,
        |ti, value, g, h| {
            let w0 = values[0][ti];
            *value = w0;
            for a in 0..nr {
                g[a] = (plus(a)[ti] - minus(a)[ti]) / (2.0 * steps[a]);
                if order == Order::Hessian {
                    h[(a, a)] = (plus(a)[ti] - 2.0 * w0 + minus(a)[ti]) / (steps[a] * steps[a]);
                    for b in 0..a {
                        let m = mixed(a, b);
                        let d = values[m][ti] - values[m + 1][ti] - values[m + 2][ti]
                            + values[m + 3][ti];
                        h[(a, b)] = d / (4.0 * steps[a] * steps[b]);
                        h[(b, a)] = h[(a, b)];
                    }
                }
            }
        },
    ))
}

/// Settings of a Monte Carlo run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct McOptions {
    /// Number of samples.
    pub samples: usize,
    /// Seed: the same seed gives the same numbers whatever the number of threads.
    pub seed: u64,
    /// Plain or Latin hypercube sampling.
    pub design: Design,
}

/// The outcome of [`monte_carlo`].
#[derive(Clone, Debug, PartialEq)]
pub struct McEstimate {
    /// Sample mean and SD (`sd_by_parameter` is empty).
    pub estimate: Estimate,
    /// Half-widths of the 95% confidence intervals of the mean at each time.
    pub mean_ci95: Vec<f64>,
    /// 95% confidence intervals `(lower, upper)` of the SD at each time.
    pub sd_ci95: Vec<(f64, f64)>,
    /// The settings.
    pub options: McOptions,
    /// Samples whose history entered the statistics.
    pub accepted: usize,
    /// Samples rejected: a `require` of the model failed or the response was not finite.
    pub rejected: usize,
    /// The first few rejections: sample index and reason.
    pub rejections: Vec<(usize, String)>,
    /// How many samples each `require` of the model rejected (its text as written), most often
    /// first; the other rejections had a response that was not finite.
    pub failed_requirements: Vec<(String, usize)>,
}

/// Monte Carlo sample `i` set into the parameter vector `q`: the random parameters (indices
/// `rnd`) take the sampler's `theta`, and on a road with random phases the profile's phases are
/// drawn from `seed` and `i` ([`random_road::phase_seed`]), as every pass over the samples
/// draws them (so the peak block's pass sees the moments' samples).
pub(super) fn set_sample(
    q: &mut [f64],
    rnd: &[usize],
    theta: &[f64],
    phased: Option<&mut crate::road::Profile>,
    seed: u64,
    i: usize,
) -> Result<(), String> {
    for (&j, &v) in rnd.iter().zip(theta) {
        q[j] = v;
    }
    if let Some(profile) = phased {
        profile
            .set_phases(crate::road::draw_phases(
                profile.len(),
                random_road::phase_seed(seed, i),
            ))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Monte Carlo: `options.samples` samples of the random parameters (the others at their
/// means), the value history of each evaluated by [`evaluate_into`] with one [`Workspace`] and
/// parameter buffer per worker, statistics streamed (no history is stored). Over a road with
/// random phases every sample also draws its own phases, uniform on `[0, 2 pi)`, from the seed
/// and the sample index.
///
/// A sample that violates a `require` statement of the model (say a negative mass, `zeta >= 1`)
/// or whose response is not finite is rejected and counted (by requirement:
/// [`McEstimate::failed_requirements`]), never folded into the statistics. Parallel (rayon) and
/// reproducible: see [`stats::run_with_init`]. `progress`, if given, is called with the number
/// of samples done.
pub fn monte_carlo(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    options: McOptions,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<McEstimate, AnalysisError> {
    let start = Instant::now();
    let (p, rnd, _) = prepare(k, sc, grid)?;
    let harmonics = match &grid.road {
        Surface::RandomPhases { road, .. } => Some(road.harmonics()?),
        _ => None,
    };
    let corr = sc.correlation_matrix()?;
    let sampler = Sampler::new(
        sc.random_dists(),
        corr,
        options.design,
        options.samples,
        options.seed,
    )?;
    let plan = k.plan();
    let failed: Vec<AtomicUsize> = plan.requires.iter().map(|_| AtomicUsize::new(0)).collect();
    let fixed = grid.road.profile();
    let (x, times) = (grid.x, &grid.times);
    let base = grid.request(&p);
    let r = stats::run_with_init(
        &sampler,
        times.len(),
        || (Workspace::default(), p.clone(), harmonics.clone()),
        |(ws, q, phased), i, theta, out| {
            set_sample(q, &rnd, theta, phased.as_mut(), options.seed, i)?;
            if let Err(e) = check_requirements(k, q, x) {
                if let Some(f) = k.check(q, x).and_then(|i| failed.get(i)) {
                    f.fetch_add(1, AtomicOrdering::Relaxed);
                }
                return Err(e.to_string());
            }
            let road = phased.as_ref().or(fixed);
            let req = Request {
                params: q,
                ..base.with_road(road)
            };
            evaluate_into(k, &req, ws, out).map_err(|e| e.to_string())
        },
        progress,
    )?;
    let mut failed_requirements: Vec<(String, usize)> = plan
        .requires
        .iter()
        .zip(&failed)
        .map(|(req, n)| (req.text.to_string(), n.load(AtomicOrdering::Relaxed)))
        .filter(|(_, n)| *n > 0)
        .collect();
    // most often first; a stable sort keeps the model file's order among equal counts
    failed_requirements.sort_by_key(|r| std::cmp::Reverse(r.1));
    let mut e = McEstimate::from_run(r, options, start);
    e.failed_requirements = failed_requirements;
    Ok(e)
}

impl McEstimate {
    /// The estimate of a finished run of the statistics layer, started at `start`.
    pub(crate) fn from_run(r: stats::McResult, options: McOptions, start: Instant) -> Self {
        McEstimate {
            estimate: Estimate {
                method: Method::MonteCarlo,
                mean: r.mean,
                sd: r.sd,
                sd_by_parameter: Vec::new(),
                parts: None,
                wall: start.elapsed(),
            },
            mean_ci95: r.mean_ci95,
            sd_ci95: r.sd_ci95,
            options,
            accepted: r.accepted,
            rejected: r.rejected,
            rejections: r.rejections,
            failed_requirements: Vec::new(),
        }
    }
}
