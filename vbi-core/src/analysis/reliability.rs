//! A reliability verdict on every Taylor moment: whether the first-order (or second-order) SD
//! can be trusted at a time, computed without Monte Carlo.
//!
//! The check is a *second opinion from a different approximation*: the univariate dimension
//! reduction (Rahman and Xu, 2004) of the response, each random input's one-dimensional cut
//! through the mean point integrated by Gauss–Hermite quadrature. In the standard
//! normal space `u` of the random inputs (correlated normals `z = L u`, each marginal mapped as
//! Monte Carlo maps it), the response is approximated by `Y(u) ≈ sum_i Y(u_i e_i) - (n - 1) Y(0)`,
//! so
//!
//! ```text
//! E[Y]   ≈ sum_i E_i - (n - 1) Y(0),     E_i = sum_k w_k Y(x_k e_i)
//! Var[Y] ≈ sum_i V_i,                    V_i = sum_k w_k Y(x_k e_i)^2 - E_i^2
//! ```
//!
//! (nodes `x_k`, weights `w_k`)
//!
//! with the 3-point rule (`2n + 1` value evaluations, `n` random inputs, no derivative) and
//! with the 5-point one (`4n` more; an input whose nodes at ±2.86 sd leave the model's range keeps
//! the 3-point rule). On a road with random phases each point gives the exact mean and variance
//! over the phases (`W_0`, `Var_phi`) and the total variance is `Var_theta[W_0] +
//! E_theta[Var_phi]` (the law of total variance), each term reduced the same way. The 5-point rule
//! is exact for a response that is a sum of one-input polynomials of degree 4 and sees each input
//! out to ±2.86 sd, where a Taylor expansion at the mean sees a slope; where the two rules
//! disagree the response is far from polynomial along an input (the phase of the free vibration
//! after the exit, under a random speed). The reduction misses interactions between inputs,
//! so on one road profile the check adds a second-order term from gradients at ±1 sd along each
//! input, mixed terms included ([`check`]).
//!
//! The indicator of a method at a time is the larger of `|sd_method - sd_check|` and
//! `|sd_method - sd_check3|` relative to `sd_check` (floored at 1e-6 of its largest value over
//! the history, so that times with no spread, say `t = 0`, give 0), and for first order also the
//! curvature ratio `sqrt(1 + V2/V1) - 1`; the method is *flagged* where it exceeds
//! [`FLAG_THRESHOLD`]. The threshold and its calibration against Monte Carlo are in
//! `docs/reliability.md` (`cargo run --release --example reliability_calibration` reruns it).
//! The check SD itself is reported, but it is not offered as a moment method: it is what the
//! flag is computed from.

use std::time::Instant;

use rayon::prelude::*;

use serde::Serialize;

use super::methods::{Estimate, Grid, Surface};
use super::report::Warning;
use super::scenario::Scenario;
use crate::eval::{self, check_requirements, Request};
use crate::lower::plan::Kernels;
use crate::road::phase::phase_moments;
use crate::stats::moments::correlation_cholesky;

/// A method is flagged where its indicator exceeds this (calibrated against Monte Carlo: the
/// largest of 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15 that flags every pair of the calibration
/// set where first order is more than 10% off; `docs/reliability.md`).
pub const FLAG_THRESHOLD: f64 = 0.07;

/// Times whose check SD is below this fraction of its largest value over the history are
/// compared against that floor (no spread there: say `t = 0`).
const FLOOR: f64 = 1e-6;

/// The check moments from the dimension-reduction quadrature.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// The check mean at every time.
    pub mean: Vec<f64>,
    /// The check SD at every time (5-point rule).
    pub sd: Vec<f64>,
    /// The same with the 3-point rule (where the two differ, the response is far from
    /// polynomial along an input).
    pub sd3: Vec<f64>,
    /// `sqrt(1 + V2/V1) - 1`, the second-order variance term's relative effect on the
    /// first-order SD, from gradients at ±1 sd ([`check`]); `null` on a road with random phases.
    pub curvature: Option<Vec<f64>>,
    /// Model evaluations it took (`6n + 1` values, and `2n` gradients on one road profile).
    pub evaluations: usize,
    /// Wall time in ms (`null` in the CLI's JSON with `--no-timings`).
    pub wall_ms: f64,
}

/// One method's verdicts over the time history.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdicts {
    /// `|sd - sd_check| / sd_check` at every time.
    pub indicator: Vec<f64>,
    /// Whether the indicator exceeds the threshold, at every time.
    pub flagged: Vec<bool>,
}

impl Verdicts {
    /// The verdicts of `est` against the check `check`, flagged above `threshold`: the
    /// indicator is the larger of `|sd - sd_check|` and `|sd - sd_check3|` relative to
    /// `sd_check`, and for first order (`first`) also the curvature ratio.
    pub fn of(est: &Estimate, check: &Check, threshold: f64, first: bool) -> Self {
        let top = check.sd.iter().fold(0.0f64, |m, s| m.max(*s));
        let floor = (FLOOR * top).max(f64::MIN_POSITIVE);
        let indicator: Vec<f64> = (0..est.sd.len())
            .map(|t| {
                let (s, c, c3) = (est.sd[t], check.sd[t], check.sd3[t]);
                let mut e = (s - c).abs().max((s - c3).abs()) / c.max(floor);
                if first {
                    if let Some(k) = &check.curvature {
                        // no spread at all: nothing to curve
                        if c > floor {
                            e = e.max(k[t]);
                        }
                    }
                }
                if e.is_nan() {
                    f64::INFINITY
                } else {
                    e
                }
            })
            .collect();
        let flagged = indicator.iter().map(|e| *e > threshold).collect();
        Verdicts { indicator, flagged }
    }

    /// Whether any of the times `idx` is flagged.
    pub fn any_at(&self, idx: &[usize]) -> bool {
        idx.iter()
            .any(|&i| self.flagged.get(i).copied().unwrap_or(false))
    }
}

/// The reliability verdicts of a study's Taylor moments.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reliability {
    /// The threshold of the flags.
    pub threshold: f64,
    /// The check moments the verdicts compare with; `null` when they could not be computed.
    pub check: Option<Check>,
    /// Why there are no verdicts (a quadrature point outside the model's requirements, say),
    /// if there are none.
    pub unavailable: Option<String>,
    /// First order.
    pub first_order: Option<Verdicts>,
    /// Second order, when computed.
    pub second_order: Option<Verdicts>,
    /// First order with finite differences, when computed.
    pub fd_first_order: Option<Verdicts>,
    /// Second order with finite differences, when computed.
    pub fd_second_order: Option<Verdicts>,
}

impl Reliability {
    /// The verdicts of the estimates against `check` (or, on `Err(reason)`, none, with the
    /// reason).
    pub fn new(
        check: Result<Check, String>,
        first: &Estimate,
        second: Option<&Estimate>,
        fd_first: Option<&Estimate>,
        fd_second: Option<&Estimate>,
    ) -> Self {
        let threshold = FLAG_THRESHOLD;
        match check {
            Ok(c) => {
                let of = |e: &Estimate, first: bool| Verdicts::of(e, &c, threshold, first);
                Reliability {
                    threshold,
                    first_order: Some(of(first, true)),
                    second_order: second.map(|e| of(e, false)),
                    fd_first_order: fd_first.map(|e| of(e, true)),
                    fd_second_order: fd_second.map(|e| of(e, false)),
                    check: Some(c),
                    unavailable: None,
                }
            }
            Err(reason) => Reliability {
                threshold,
                check: None,
                unavailable: Some(reason),
                first_order: None,
                second_order: None,
                fd_first_order: None,
                fd_second_order: None,
            },
        }
    }

    /// The warning when first order is flagged at one of the times `idx` (of `times`).
    pub fn warning(&self, times: &[f64], idx: &[usize]) -> Option<Warning> {
        let v = self.first_order.as_ref()?;
        let at: Vec<String> = idx
            .iter()
            .filter(|&&i| v.flagged.get(i).copied().unwrap_or(false))
            .map(|&i| format!("{} s ({:.0}%)", times[i], v.indicator[i] * 100.0))
            .collect();
        if at.is_empty() {
            return None;
        }
        Some(Warning {
            message: format!(
                "first order is flagged as unreliable at t = {}: its SD differs from a \
                 dimension-reduction check by more than {:.0}% there (a random input moves the \
                 response beyond the Taylor expansion's range); trust Monte Carlo there \
                 (docs/reliability.md)",
                at.join(", "),
                self.threshold * 100.0
            ),
        })
    }
}

/// The mean and the variance over the road's phases (0 on one profile) at every time, at one
/// point.
type Moments = (Vec<f64>, Vec<f64>);

/// `L' g` (the gradient in the standard space) at every time.
type Gradients = Vec<Vec<f64>>;

/// A Gauss–Hermite rule for a standard normal: nodes and weights (symmetric: `node[0] = 0`, then
/// the positive nodes, each used with its negative).
struct Rule {
    nodes: &'static [f64],
    weights: &'static [f64],
}

/// 3 points: `0, ±√3`; exact for polynomials of degree 5.
const GH3: Rule = Rule {
    nodes: &[0.0, 1.732_050_807_568_877_2],
    weights: &[2.0 / 3.0, 1.0 / 6.0],
};

/// 5 points: `0, ±sqrt(5 ∓ sqrt(10))`; exact for polynomials of degree 9.
const GH5: Rule = Rule {
    nodes: &[0.0, 1.355_626_179_974_266, 2.856_970_013_872_805_7],
    weights: &[
        8.0 / 15.0,
        0.222_075_922_005_612_6,
        0.011_257_411_327_720_69,
    ],
};

/// The check moments of `k` under `sc` on `grid` (see the module documentation).
///
/// # Errors
///
/// A reason, when a quadrature point violates one of the model's requirements or an
/// evaluation fails (then there are no verdicts; the moment methods are not affected).
pub fn check(k: &dyn Kernels, sc: &Scenario, grid: &Grid) -> Result<Check, String> {
    let start = Instant::now();
    let p = sc.means();
    let rnd = sc.random_indices();
    let dists = sc.random_dists();
    let n = rnd.len();
    let nt = grid.times.len();
    let l = match sc.correlation_matrix().map_err(|e| e.to_string())? {
        Some(r) => correlation_cholesky(&r, n).map_err(|e| e.to_string())?,
        None => nalgebra::DMatrix::identity(n, n),
    };
    let points = cut_points(n);
    let harmonics = match &grid.road {
        Surface::RandomPhases { road, .. } => Some(road.harmonics().map_err(|e| e.to_string())?),
        _ => None,
    };
    let base = grid.request(&p).with_road(grid.road.profile());
    let at = |u: &[f64]| -> Result<Vec<f64>, String> {
        let mut q = p.clone();
        for (a, &ia) in rnd.iter().enumerate() {
            let z: f64 = (0..=a).map(|b| l[(a, b)] * u[b]).sum();
            q[ia] = dists[a].from_standard_normal(z);
        }
        check_requirements(k, &q, grid.x).map_err(|e| {
            let point: Vec<String> = rnd
                .iter()
                .map(|&i| format!("{} = {:.4e}", sc.params[i].name, q[i]))
                .collect();
            format!(
                "its quadrature point {} violates the model: {e}",
                point.join(", ")
            )
        })?;
        Ok(q)
    };
    let moments = |u: &Vec<f64>| -> Result<Moments, String> {
        // (a point outside the model's range is an error here; the caller decides)
        let q = at(u)?;
        let req = Request { params: &q, ..base };
        match &harmonics {
            Some(road) => phase_moments(k, &req, road)
                .map(|m| (m.mean, m.var))
                .map_err(|e| e.to_string()),
            None => eval::evaluate(k, &req)
                .map(|h| (h.values(), vec![0.0; nt]))
                .map_err(|e| e.to_string()),
        }
    };
    let evaluated: Vec<Result<Moments, String>> = points.par_iter().map(moments).collect();
    let (mean, var3, var5) = dimension_reduction(&evaluated, n)?;
    // the second-order term from gradients at ±1 sd along each input (one profile only)
    let curvature = match &harmonics {
        Some(_) => None,
        None => Some(curvature_ratio(k, sc, grid, &l)?),
    };
    Ok(Check {
        mean,
        sd: var5.iter().map(|v| v.sqrt()).collect(),
        sd3: var3.iter().map(|v| v.sqrt()).collect(),
        curvature,
        evaluations: points.len() + if harmonics.is_some() { 0 } else { 2 * n },
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// The value points of the cuts: `u = 0`, then `u = ±node e_i` of the 3-point rule, then of
/// the 5-point rule, for `n` inputs.
fn cut_points(n: usize) -> Vec<Vec<f64>> {
    let mut points = vec![vec![0.0; n]];
    for rule in [&GH3, &GH5] {
        for i in 0..n {
            for &node in &rule.nodes[1..] {
                for s in [node, -node] {
                    let mut u = vec![0.0; n];
                    u[i] = s;
                    points.push(u);
                }
            }
        }
    }
    points
}

/// The mean, the variance by the 3-point rule and the variance by the 5-point rule, at every
/// output ([`dimension_reduction`]).
type Reduced = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The dimension reduction of the moments at the [`cut_points`] (each a mean and a variance
/// over the road's phases, zero without them): the mean and the variances by the 3-point rule
/// and by the 5-point rule where an input's 5-point nodes (±2.86 sd) stay in the model's range
/// (else its 3-point rule). The centre and the 3-point rule must evaluate.
fn dimension_reduction(evaluated: &[Result<Moments, String>], n: usize) -> Result<Reduced, String> {
    let n3 = 1 + 2 * n * (GH3.nodes.len() - 1);
    if let Some(Err(e)) = evaluated[..n3].iter().find(|r| r.is_err()) {
        return Err(e.clone());
    }
    let per5 = 2 * (GH5.nodes.len() - 1);
    let five: Vec<bool> = (0..n)
        .map(|i| {
            evaluated[n3 + i * per5..n3 + (i + 1) * per5]
                .iter()
                .all(Result::is_ok)
        })
        .collect();
    let value = |j: usize| -> &Moments {
        match &evaluated[j] {
            Ok(m) => m,
            Err(_) => unreachable!("only evaluated points are read"),
        }
    };
    let (y0, v0) = value(0);
    let nt = y0.len();
    // input i by rule `rules(i)` whose first point is `first(i)`
    let reduce = |use5: &dyn Fn(usize) -> bool| -> (Vec<f64>, Vec<f64>) {
        let mut mean = vec![0.0; nt];
        let mut var = vec![0.0; nt];
        for t in 0..nt {
            let (mut m, mut v, mut ev) = (0.0, 0.0, 0.0);
            for i in 0..n {
                let (rule, first) = if use5(i) {
                    (&GH5, n3 + i * per5)
                } else {
                    (&GH3, 1 + i * 2 * (GH3.nodes.len() - 1))
                };
                let w0 = rule.weights[0];
                let (mut e, mut s, mut pv) = (w0 * y0[t], w0 * y0[t] * y0[t], w0 * v0[t]);
                for (c, &w) in rule.weights[1..].iter().enumerate() {
                    for side in 0..2 {
                        let (y, vv) = value(first + 2 * c + side);
                        e += w * y[t];
                        s += w * y[t] * y[t];
                        pv += w * vv[t];
                    }
                }
                m += e;
                v += (s - e * e).max(0.0);
                ev += pv;
            }
            let k = n.saturating_sub(1) as f64;
            mean[t] = m - k * y0[t];
            let phase = if n == 0 { v0[t] } else { ev - k * v0[t] };
            var[t] = v + phase.max(0.0);
        }
        (mean, var)
    };
    let (_, var3) = reduce(&|_| false);
    let (mean, var5) = reduce(&|i| five[i]);
    Ok((mean, var3, var5))
}

/// The curvature term of [`curvature_ratio`] from `grad_at` (`L'g` at every one of `nt`
/// outputs at a parameter point): at the means `p` and at `p ± L e_i` for each input `i`
/// (`lc(a, b)` the covariance's Cholesky factor over the random parameters `rnd`).
fn curvature_from(
    p: &[f64],
    rnd: &[usize],
    lc: &(dyn Fn(usize, usize) -> f64 + Sync),
    nt: usize,
    grad_at: &(dyn Fn(&[f64]) -> Result<Gradients, String> + Sync),
) -> Result<Vec<f64>, String> {
    let n = rnd.len();
    let g0 = grad_at(p)?;
    let shifted: Vec<(Gradients, Gradients)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mv = |s: f64| {
                let mut q = p.to_vec();
                for (a, &ia) in rnd.iter().enumerate() {
                    q[ia] += s * lc(a, i);
                }
                q
            };
            Ok((grad_at(&mv(1.0))?, grad_at(&mv(-1.0))?))
        })
        .collect::<Result<_, String>>()?;
    Ok((0..nt)
        .map(|t| {
            let v1: f64 = g0[t].iter().map(|x| x * x).sum();
            let v2: f64 = 0.5
                * shifted
                    .iter()
                    .map(|(gp, gm)| {
                        gp[t]
                            .iter()
                            .zip(&gm[t])
                            .map(|(a, b)| (0.5 * (a - b)).powi(2))
                            .sum::<f64>()
                    })
                    .sum::<f64>();
            if v1 > 0.0 {
                (1.0 + v2 / v1).sqrt() - 1.0
            } else if v2 > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        })
        .collect())
}

/// `sqrt(1 + V2 / V1) - 1` at every time: the relative change of the first-order SD that the
/// second-order variance term `V2 = tr((H C)^2) / 2` makes, with `H C` taken from gradients at
/// `mu ± L e_i` (`C = L L'`, one standard deviation along each input of the standard space:
/// `L'(g(+) - g(-)) / 2 = L' H L e_i` for a quadratic response). A difference over ±1 sd instead
/// of the Hessian at the mean, so it sees the change of the slope over the inputs' range, mixed
/// terms included.
fn curvature_ratio(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    corr_l: &nalgebra::DMatrix<f64>,
) -> Result<Vec<f64>, String> {
    let p = sc.means();
    let rnd = sc.random_indices();
    let n = rnd.len();
    let nt = grid.times.len();
    let sd: Vec<f64> = rnd.iter().map(|&i| sc.params[i].sd()).collect();
    // the covariance's Cholesky factor: diag(sd) times the correlation's
    let lc = |a: usize, b: usize| sd[a] * corr_l[(a, b)];
    let grad_at = |q: &[f64]| -> Result<Gradients, String> {
        check_requirements(k, q, grid.x).map_err(|e| e.to_string())?;
        let req = Request {
            params: q,
            ..grid
                .request(q)
                .with_order(crate::eval::Order::Gradient)
                .with_road(grid.road.profile())
        };
        let h = eval::evaluate(k, &req).map_err(|e| e.to_string())?;
        // L' g at every time
        Ok((0..nt)
            .map(|t| {
                let row = h.row(t);
                (0..n)
                    .map(|b| (b..n).map(|a| lc(a, b) * row[1 + rnd[a]]).sum())
                    .collect()
            })
            .collect())
    };
    curvature_from(&p, &rnd, &lc, nt, &grad_at)
}

/// A quantity of a parameter point for [`check_quantities`]: `f(params, gradient)` gives the
/// values of the quantities and, when `gradient`, their gradients by every parameter
/// (`[quantity][parameter]`, plan order).
pub type Quantities<'a> =
    dyn Fn(&[f64], bool) -> Result<(Vec<f64>, Option<Vec<Vec<f64>>>), String> + Sync + 'a;

/// The check of [`check`] for scalar quantities of a parameter point (the peak of a history,
/// its static counterpart, the DAF) instead of a history: the same 3- and 5-point cuts along
/// each random input of `sc` and the same curvature term from gradients at ±1 sd, so the
/// verdicts ([`Verdicts::of`]) mean what they mean for the moments. One profile only (no
/// phases). Each point is one call of `f`.
///
/// # Errors
///
/// A reason, when a point of the centre or the 3-point rule violates one of the model's
/// requirements (checked by `f`) or an evaluation fails.
pub fn check_quantities(sc: &Scenario, f: &Quantities<'_>) -> Result<Check, String> {
    let start = Instant::now();
    let p = sc.means();
    let rnd = sc.random_indices();
    let dists = sc.random_dists();
    let n = rnd.len();
    let l = match sc.correlation_matrix().map_err(|e| e.to_string())? {
        Some(r) => correlation_cholesky(&r, n).map_err(|e| e.to_string())?,
        None => nalgebra::DMatrix::identity(n, n),
    };
    let to_q = |u: &[f64]| -> Vec<f64> {
        let mut q = p.clone();
        for (a, &ia) in rnd.iter().enumerate() {
            let z: f64 = (0..=a).map(|b| l[(a, b)] * u[b]).sum();
            q[ia] = dists[a].from_standard_normal(z);
        }
        q
    };
    let points = cut_points(n);
    let evaluated: Vec<Result<Vec<f64>, String>> = points
        .par_iter()
        .map(|u| f(&to_q(u), false).map(|r| r.0))
        .collect();
    let evaluated: Vec<Result<Moments, String>> = evaluated
        .into_iter()
        .map(|r| {
            r.map(|y| {
                let none = vec![0.0; y.len()];
                (y, none)
            })
        })
        .collect();
    let nq = evaluated[0].as_ref().map_or(0, |m| m.0.len());
    let (mean, var3, var5) = dimension_reduction(&evaluated, n)?;
    // the curvature term, as `curvature_ratio`: L'(g(+) - g(-))/2 along each input
    let sd: Vec<f64> = rnd.iter().map(|&i| sc.params[i].sd()).collect();
    let lc = |a: usize, b: usize| sd[a] * l[(a, b)];
    let grad_at = |q: &[f64]| -> Result<Gradients, String> {
        let g = f(q, true)?.1.unwrap_or_default();
        Ok((0..nq)
            .map(|t| {
                (0..n)
                    .map(|b| {
                        (b..n)
                            .map(|a| {
                                lc(a, b)
                                    * g.get(t).and_then(|r| r.get(rnd[a])).copied().unwrap_or(0.0)
                            })
                            .sum()
                    })
                    .collect()
            })
            .collect())
    };
    let curvature = curvature_from(&p, &rnd, &lc, nq, &grad_at)?;
    Ok(Check {
        mean,
        sd: var5.iter().map(|v| v.sqrt()).collect(),
        sd3: var3.iter().map(|v| v.sqrt()).collect(),
        curvature: Some(curvature),
        evaluations: points.len() + 1 + 2 * n,
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::methods::Method;
    use std::time::Duration;

    fn estimate(sd: Vec<f64>) -> Estimate {
        Estimate {
            method: Method::FirstOrder,
            mean: vec![0.0; sd.len()],
            sd,
            sd_by_parameter: Vec::new(),
            parts: None,
            wall: Duration::ZERO,
        }
    }

    #[test]
    fn verdicts_flag_only_beyond_the_threshold_and_not_where_there_is_no_spread() {
        let check = Check {
            mean: vec![0.0; 4],
            sd: vec![0.0, 1.0, 1.0, 2.0],
            sd3: vec![0.0, 1.0, 1.0, 2.0],
            curvature: Some(vec![0.0; 4]),
            evaluations: 3,
            wall_ms: 0.0,
        };
        let v = Verdicts::of(&estimate(vec![0.0, 1.04, 1.2, 1.0]), &check, 0.05, true);
        assert_eq!(v.flagged, vec![false, false, true, true]);
        assert!((v.indicator[1] - 0.04).abs() < 1e-12);
        assert!((v.indicator[3] - 0.5).abs() < 1e-12);
        assert!(v.any_at(&[2]) && !v.any_at(&[0, 1]));
    }
}
