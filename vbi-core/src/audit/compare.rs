//! Evaluating formulas on the audit's grid (parameter points x times) with the engine's
//! interpreter, and diagnosing how a formula relates to the quantity it claims to compute.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::interp::dual::{Env, Interp, Quadrature};
use crate::symbolic::diff::Differ;
use crate::symbolic::graph::{Graph, Node, NodeId, SymId, SymKind};

/// Values on the grid: `[point][time]`.
pub type Grid = Vec<Vec<f64>>;

/// Where and how [`evaluate`] evaluates: the position, the times, the modes, the quadrature and
/// the road profile (`None`: a smooth road, `r = 0`).
#[derive(Clone, Copy)]
pub struct Setting<'a> {
    /// Position along the span.
    pub x: f64,
    /// The time history.
    pub times: &'a [f64],
    /// Modes of every sum.
    pub modes: u32,
    /// The quadrature of every integral.
    pub quad: &'a Quadrature,
    /// The road profile of `r(...)`.
    pub road: Option<&'a crate::road::Profile>,
}

/// Evaluates `roots` at every parameter point and time of `at` by quadrature ([`Interp`]).
///
/// Every mode sum whose value depends only on the parameters and inputs is evaluated mode by
/// mode, with one interpreter per mode shared by all roots, so that subexpressions common to
/// several formulas (and everything inside an integrand that does not depend on `tau`) are
/// computed once per mode; its value is then preset in the interpreter of the roots.
pub fn evaluate(g: &Graph, roots: &[NodeId], points: &[Vec<f64>], at: Setting<'_>) -> Vec<Grid> {
    let Setting {
        x,
        times,
        modes,
        quad,
        road,
    } = at;
    let sums = top_sums(g, roots);
    let cells: Vec<(usize, usize)> = (0..points.len())
        .flat_map(|p| (0..times.len()).map(move |k| (p, k)))
        .collect();
    let values: Vec<Vec<f64>> = cells
        .par_iter()
        .map(|&(p, k)| {
            let env = |j: f64| Env {
                params: &points[p],
                x,
                t: times[k],
                j,
                modes,
                ints: &[],
            };
            let mut sum_values = vec![0.0; sums.len()];
            for mode in 1..=modes {
                let mut it =
                    Interp::with_quadrature(g, env(f64::from(mode)), quad.clone()).with_road(road);
                for (s, &n) in sums.iter().enumerate() {
                    if let Node::Sum { body, .. } = g.node(n) {
                        sum_values[s] += it.eval(*body);
                    }
                }
            }
            let mut it = Interp::with_quadrature(g, env(f64::NAN), quad.clone()).with_road(road);
            for (&n, &v) in sums.iter().zip(&sum_values) {
                it.preset(n, v);
            }
            roots.iter().map(|&r| it.eval(r)).collect()
        })
        .collect();
    roots
        .iter()
        .enumerate()
        .map(|(r, _)| {
            (0..points.len())
                .map(|p| {
                    (0..times.len())
                        .map(|k| values[p * times.len() + k][r])
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// Rebuilds `roots` with the variable of every innermost integral replaced by one shared symbol.
///
/// Each `integral(tau, ...)` of a model or formulas file has its own variable, so the same
/// integral written twice (by two formulas, or by a helper used in two places) is two nodes and
/// would be computed twice; after this, hash-consing makes it one node, computed once. Integrals
/// that contain other integrals keep their variable.
pub fn share_integrals(g: &mut Graph, roots: &[NodeId]) -> Vec<NodeId> {
    let tau = g.add_symbol("tau", SymKind::Bound);
    let mut r = Rebuild {
        tau,
        tau_node: g.sym(tau),
        differ: Differ::new(),
        memo: HashMap::new(),
    };
    roots.iter().map(|&n| r.node(g, n)).collect()
}

struct Rebuild {
    tau: SymId,
    tau_node: NodeId,
    differ: Differ,
    memo: HashMap<NodeId, NodeId>,
}

impl Rebuild {
    fn node(&mut self, g: &mut Graph, n: NodeId) -> NodeId {
        if let Some(&m) = self.memo.get(&n) {
            return m;
        }
        let out = match g.node(n).clone() {
            Node::Const(_) | Node::Sym(_) => n,
            Node::Add(xs) => {
                let ys: Vec<NodeId> = xs.iter().map(|&x| self.node(g, x)).collect();
                g.add(&ys)
            }
            Node::Mul(xs) => {
                let ys: Vec<NodeId> = xs.iter().map(|&x| self.node(g, x)).collect();
                g.mul(&ys)
            }
            Node::Pow(a, b) => {
                let (a, b) = (self.node(g, a), self.node(g, b));
                g.pow(a, b)
            }
            Node::Func(f, a) => {
                let a = self.node(g, a);
                g.func(f, a)
            }
            Node::IfLe { a, b, then, other } => {
                let (a, b) = (self.node(g, a), self.node(g, b));
                let (then, other) = (self.node(g, then), self.node(g, other));
                g.if_le(a, b, then, other)
            }
            Node::Sum { index, body } => {
                let body = self.node(g, body);
                g.sum(index, body)
            }
            Node::Integral { var, lo, hi, body } => {
                let (lo, hi, body) = (self.node(g, lo), self.node(g, hi), self.node(g, body));
                let innermost = !g
                    .topo(&[body])
                    .into_iter()
                    .any(|m| matches!(g.node(m), Node::Integral { .. }));
                if innermost && var != self.tau {
                    let body = self.differ.subst(g, body, var, self.tau_node);
                    g.integral(self.tau, lo, hi, body)
                } else {
                    g.integral(var, lo, hi, body)
                }
            }
        };
        self.memo.insert(n, out);
        out
    }
}

/// The mode sums reachable from `roots` whose free symbols are only parameters and inputs.
fn top_sums(g: &Graph, roots: &[NodeId]) -> Vec<NodeId> {
    g.topo(roots)
        .into_iter()
        .filter(|&n| {
            matches!(g.node(n), Node::Sum { .. })
                && g.free(n).iter().all(|&s| {
                    matches!(
                        g.symbol(s).kind,
                        SymKind::Param(_) | SymKind::Input | SymKind::Const(_)
                    )
                })
        })
        .collect()
}

/// The largest difference between `a` and `b`, relative to the largest `|b|` over the history,
/// over every point (infinite if a value is not finite).
pub fn max_rel_diff(a: &Grid, b: &Grid) -> f64 {
    let mut worst: f64 = 0.0;
    for (ap, bp) in a.iter().zip(b) {
        let scale = bp.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = ap
            .iter()
            .zip(bp)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        let rel = if !diff.is_finite() || ap.iter().any(|v| !v.is_finite()) {
            f64::INFINITY
        } else if scale == 0.0 {
            if diff == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        } else {
            diff / scale
        };
        worst = worst.max(rel);
    }
    worst
}

/// How `a` relates to `b` through their ratio `a / b`.
#[derive(Clone, Debug, PartialEq)]
pub enum Relation {
    /// The same constant ratio everywhere.
    Constant(f64),
    /// `ratio = c * p^k` for one parameter `p` (by index) and integer `k`.
    Power {
        /// The constant factor `c`.
        c: f64,
        /// The index of the parameter `p` in the model's parameter list.
        param: usize,
        /// The integer exponent `k`.
        k: i32,
    },
    /// `ratio = a + b * p` for one parameter `p` (by index).
    Affine {
        /// The constant term `a`.
        a: f64,
        /// The slope `b`.
        b: f64,
        /// The index of the parameter `p` in the model's parameter list.
        param: usize,
    },
    /// Constant over time at each point, but not a simple function of the parameters; the
    /// ratio at each point.
    PerPoint(Vec<f64>),
}

/// The ratio `a/b` at each point if it is constant over time there (to `tol`, relative), using
/// only times where `|b|` is at least 5% of its largest value (and `keep(point, time)`).
fn ratios_per_point(
    a: &Grid,
    b: &Grid,
    tol: f64,
    keep: &dyn Fn(usize, usize) -> bool,
) -> Option<Vec<f64>> {
    let mut out = Vec::with_capacity(a.len());
    for (p, (ap, bp)) in a.iter().zip(b).enumerate() {
        let scale = bp
            .iter()
            .enumerate()
            .filter(|(k, _)| keep(p, *k))
            .fold(0.0f64, |m, (_, v)| m.max(v.abs()));
        if scale.is_nan() || scale <= 0.0 || scale.is_infinite() {
            return None;
        }
        let rs: Vec<f64> = ap
            .iter()
            .zip(bp)
            .enumerate()
            .filter(|(k, (_, y))| keep(p, *k) && y.abs() >= 0.05 * scale)
            .map(|(_, (x, y))| x / y)
            .collect();
        let (lo, hi) = rs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                (lo.min(r), hi.max(r))
            });
        if rs.is_empty() || !lo.is_finite() || !hi.is_finite() {
            return None;
        }
        let mid = 0.5 * (lo + hi);
        if mid == 0.0 || (hi - lo) > tol * mid.abs() {
            return None;
        }
        // the ratio must also hold where |b| is small, to the verdict's own criterion
        let holds = ap
            .iter()
            .zip(bp)
            .enumerate()
            .filter(|(k, _)| keep(p, *k))
            .all(|(_, (x, y))| (x - mid * y).abs() <= tol * mid.abs() * scale);
        if !holds {
            return None;
        }
        out.push(mid);
    }
    Some(out)
}

fn all_close(v: &[f64], tol: f64) -> Option<f64> {
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
    let mid = 0.5 * (lo + hi);
    (lo.is_finite() && hi.is_finite() && (hi - lo) <= tol * mid.abs()).then_some(mid)
}

/// The relation of `a` to `b` over the grid, if one is simple (see [`Relation`]); `points` are
/// the parameter points, `keep` selects the (point, time) cells used.
pub fn relation(
    a: &Grid,
    b: &Grid,
    points: &[Vec<f64>],
    tol: f64,
    keep: &dyn Fn(usize, usize) -> bool,
) -> Option<Relation> {
    let rs = ratios_per_point(a, b, tol, keep)?;
    if let Some(c) = all_close(&rs, tol) {
        return Some(Relation::Constant(c));
    }
    if points.len() >= 3 {
        let n_params = points[0].len();
        for k in [1, -1, 2, -2, 3, -3] {
            for param in 0..n_params {
                let scaled: Vec<f64> = rs
                    .iter()
                    .zip(points)
                    .map(|(r, p)| r / p[param].powi(k))
                    .collect();
                if let Some(c) = all_close(&scaled, tol) {
                    return Some(Relation::Power { c, param, k });
                }
            }
        }
    }
    if points.len() >= 4 {
        for param in 0..points[0].len() {
            let (x0, x1) = (points[0][param], points[1][param]);
            if x0 == x1 {
                continue;
            }
            let b = (rs[1] - rs[0]) / (x1 - x0);
            let a = rs[0] - b * x0;
            let fits = rs
                .iter()
                .zip(points)
                .all(|(r, p)| (a + b * p[param] - r).abs() <= tol * r.abs());
            if fits {
                return Some(Relation::Affine { a, b, param });
            }
        }
    }
    Some(Relation::PerPoint(rs))
}

impl Relation {
    /// A constant ratio, a power law or an affine law (not [`Relation::PerPoint`]).
    pub fn is_simple(&self) -> bool {
        !matches!(self, Relation::PerPoint(_))
    }
}

/// A constant factor in words: `sign flipped`, `factor 2`, `factor 1/2`, `sign flipped and
/// factor 2`, or `factor 0.3183`; `None` for 1.
pub fn describe_factor(c: f64, tol: f64) -> Option<String> {
    let near = |x: f64, y: f64| (x - y).abs() <= tol.max(1e-9) * y.abs().max(1.0);
    let sign = c < 0.0;
    let m = c.abs();
    let magnitude = if near(m, 1.0) {
        None
    } else if near(m, m.round()) && m.round() >= 2.0 {
        Some(format!("factor {}", m.round()))
    } else if m > 0.0 && near(1.0 / m, (1.0 / m).round()) && (1.0 / m).round() >= 2.0 {
        Some(format!("factor 1/{}", (1.0 / m).round()))
    } else {
        Some(format!("factor {}", super::report::sig4(m)))
    };
    match (sign, magnitude) {
        (false, None) => None,
        (true, None) => Some("sign flipped".into()),
        (false, Some(f)) => Some(f),
        (true, Some(f)) => Some(format!("sign flipped and {f}")),
    }
}

/// A relation in words, `a` being the formula and `b` named `reference`.
pub fn describe_relation(r: &Relation, reference: &str, params: &[String], tol: f64) -> String {
    match r {
        Relation::Constant(c) if (c - 1.0).abs() <= tol => format!("equals {reference}"),
        Relation::Constant(c) => {
            let what = describe_factor(*c, tol).unwrap_or_else(|| "equal".into());
            format!(
                "constant ratio {} to {reference}: {what}",
                super::report::sig4(*c)
            )
        }
        Relation::Power { c, param, k } => {
            let p = &params[*param];
            let pk = if k.abs() == 1 {
                p.clone()
            } else {
                format!("{p}^{}", k.abs())
            };
            let (kind, op) = if *k > 0 {
                ("extra", "×")
            } else {
                ("missing", "/")
            };
            let mut s = format!("{kind} factor {pk} (formula = {reference} {op} {pk}");
            if let Some(f) = describe_factor(*c, tol) {
                s.push_str(&format!(" × {}; {f}", super::report::sig4(*c)));
            }
            s.push(')');
            s
        }
        Relation::Affine { a, b, param } => {
            let p = &params[*param];
            let bp = if (b - 1.0).abs() <= tol {
                p.clone()
            } else {
                format!("{}*{p}", super::report::sig4(*b))
            };
            format!(
                "formula = {reference} × ({} + {bp}) at every point",
                super::report::sig4(*a)
            )
        }
        Relation::PerPoint(rs) => format!(
            "formula/{reference} is constant over time at each point ({} at the means) but \
             not a simple function of the parameters",
            super::report::sig4(rs[0])
        ),
    }
}

/// A deterministic generator (SplitMix64) for the random parameter points, so that reports are
/// reproducible across platforms and library versions.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Advances the state and returns the next 64 uniformly distributed bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
