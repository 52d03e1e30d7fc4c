//! The response and its derivatives over a time grid, from any [`Kernels`].
//!
//! For each mode the coefficient slots are evaluated once; each integral's terms are expanded
//! into complex exponentials (`cos z = (e^{iz} + e^{-iz})/2`, `sin z = (e^{iz} - e^{-iz})/(2i)`,
//! of which only one of each conjugate pair is kept); then at every time point each integral is
//! a sum of closed forms `t^k * int_lo^hi tau^p exp(pre + a tau) dtau`
//! ([`crate::eval::expint::exp_poly_integral`]) and the outer expressions combine them. The
//! cost is O(number of time points x modes), the exponents are combined before they are
//! exponentiated (no `exp(+zeta*omega*tau)` overflow), and the result is exact up to rounding.

use num_complex::Complex64;

use crate::eval::expint::{exp_poly_integral, exp_poly_integrals};
pub use crate::lower::plan::Order;
use crate::lower::plan::{Kernels, ModeContext, OscKind, Plan, Road};

pub(crate) mod bank;
pub mod expint;
mod lean;

/// Why a response could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResponseError {
    /// A parameter vector whose length is not the model's number of parameters.
    #[error("parameter vector has {got} entries, the model '{model}' has {expected}")]
    ParamCount {
        /// The model's name.
        model: String,
        /// The model's number of parameters.
        expected: usize,
        /// The parameter vector's length.
        got: usize,
    },
    /// A NaN or infinite parameter value.
    #[error("parameter '{name}' is {value}: not a finite number")]
    NotFinite {
        /// The parameter's name.
        name: String,
        /// The value given.
        value: f64,
    },
    /// A `require` statement of the model file that fails at the parameters and position.
    #[error("{file}:{line}: requirement '{text}' does not hold at {values}")]
    Requirement {
        /// The model file.
        file: String,
        /// The statement's line in the model file.
        line: u32,
        /// The condition as written.
        text: String,
        /// The position and every parameter value, `x = ..., name = value, ...`.
        values: String,
    },
    /// A rough-road evaluation of a model that is not linear in the road profile `r`.
    #[error("model '{model}' is not linear in the road profile r ({detail}); the road's harmonics cannot be superposed")]
    NotLinearInRoad {
        /// The model's name.
        model: String,
        /// Where the model is not linear in `r`.
        detail: String,
    },
    /// Zero modes asked for.
    #[error("the number of modes must be at least 1")]
    NoModes,
    /// The road's bank of harmonic responses for this many modes would need more memory than
    /// the budget allows (checked before any work).
    #[error("{modes} modes at {times} time points need about {need_mib} MiB for the road's bank of harmonic responses, more than the {budget_mib} MiB allowed: use fewer modes (--modes) or fewer time points")]
    TooManyModes {
        /// The number of modes asked for.
        modes: u32,
        /// The number of time points.
        times: usize,
        /// The estimated memory, in MiB.
        need_mib: usize,
        /// The budget, in MiB.
        budget_mib: usize,
    },
    /// A computation a coupled model does not offer.
    #[error("model '{model}' is a coupled model: {what} is computed for closed-form (moving-force) models only")]
    NotForCoupled {
        /// The model's name.
        model: String,
        /// What was asked for.
        what: &'static str,
    },
    /// A NaN or infinite time point (the time given).
    #[error("time {} is not a finite number", crate::stats::Num(*.0))]
    BadTime(f64),
    /// A negative time point asked of a coupled model, which is integrated forward from
    /// `t = 0`, when the vehicle enters the span.
    #[error("time {} s is negative: a coupled model is integrated from t = 0 s, when the vehicle enters the span", crate::stats::Num(*.0))]
    NegativeTime(f64),
    /// A coupled model's largest integration step that is not a positive finite number.
    #[error("integration step {0} s is not a positive finite number of seconds")]
    BadStep(f64),
    /// A response number that the model does not have.
    #[error("response {index} asked for, the model has {count} (numbered from 0)")]
    NoSuchResponse {
        /// The response asked for.
        index: usize,
        /// The model's number of responses.
        count: usize,
    },
    /// A singular linear system in a coupled model's time integration: the static equilibrium
    /// of the vehicle (say a vehicle with no stiffness to its support) or one implicit step.
    #[error("the coupled model's {what} is singular at t = {t} s (at these parameters: {params})")]
    Singular {
        /// Which system: the static equilibrium, or the step matrix of which block.
        what: String,
        /// The time.
        t: f64,
        /// Every parameter value.
        params: String,
    },
    /// A parameter to differentiate by ([`Request::with_wrt`]) that the model does not have.
    #[error("derivative by parameter {index} asked for, the model '{model}' has {count} (numbered from 0)")]
    NoSuchParameter {
        /// The model's name.
        model: String,
        /// The parameter asked for.
        index: usize,
        /// The model's number of parameters.
        count: usize,
    },
    /// A NaN or infinite output at some time point (say from an overflow at extreme parameters).
    #[error("the response is not finite (output {output}, t = {}) at these parameters: {params}", crate::stats::Num(*t))]
    NotFiniteResult {
        /// The output's name, `value`, `d/dNAME` or `d2/dA dB`.
        output: String,
        /// The time point.
        t: f64,
        /// Every parameter value, `name = value, ...`.
        params: String,
    },
}

/// The largest power of `tau` handled by the fast antiderivative path (higher powers, which no
/// model has needed, take the general [`exp_poly_integral`]).
const MAX_FAST_POW: usize = 8;

/// One complex exponential component of an integral: `coef * t^t_pow * tau^tau_pow *
/// exp(phase + rate_t t + rate_tau tau)`, real part taken (times 2 for a conjugate pair). The
/// exponent is that of its [`Group`].
#[derive(Clone, Copy, Debug)]
struct Component {
    coef: Complex64,
    /// The integral it belongs to.
    integral: usize,
    t_pow: u32,
    tau_pow: u32,
    /// Horner coefficients of `Q_p(tau) = sum_m (-1)^m p!/(p-m)! tau^(p-m) / a^(m+1)`, highest
    /// power first, so that `d/dtau [exp(a tau) Q_p(tau)] = tau^p exp(a tau)`.
    q: [Complex64; MAX_FAST_POW + 1],
}

/// Components sharing one exponent `phase + rate_t t + rate_tau tau` and one pair of limits
/// share their exponentials.
#[derive(Clone, Copy, Debug)]
struct Group {
    rate_t: Complex64,
    rate_tau: Complex64,
    phase: Complex64,
    lo: usize,
    hi: usize,
    /// Below this `|rate_tau (hi - lo)|` the antiderivative cancels badly and the series of
    /// [`exp_poly_integral`] is used.
    small: f64,
    at_lo: ExpCache,
    at_hi: ExpCache,
    /// `[exp(rate_t h), exp((rate_t + rate_tau) h)]` on a uniform grid of step `h`.
    steps: Option<(f64, [Complex64; 2])>,
}

/// `exp(phase + rate_t t + rate_tau lim)` along a uniform time grid. Where the limit `lim`
/// stays put or moves with `t` from one step to the next (the pieces of `min(t, L/v)`), the new
/// value is the old one times `exp(rate_t h)` or `exp((rate_t + rate_tau) h)`, computed once per
/// mode: a complex multiplication instead of an exponential. Re-anchored with a direct
/// exponential every [`ExpCache::REANCHOR`] steps and wherever the limit does anything else, so
/// rounding does not accumulate.
#[derive(Clone, Copy, Debug)]
struct ExpCache {
    value: Complex64,
    lim: f64,
    /// How the limit moved in the last step.
    kind: Step,
    run: u32,
}

/// How a limit moves from one point of a uniform time grid (step `h`) to the next, and so how
/// `exp(phase + rate_t t + rate_tau lim)` is advanced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Step {
    /// The limit stays put: times `exp(rate_t h)`.
    Stays,
    /// The limit moves with `t` (by `h`): times `exp((rate_t + rate_tau) h)`.
    Follows,
    /// Anything else (or off a uniform grid, or to re-anchor): a direct exponential.
    Anew,
}

impl Step {
    /// The step of a limit that moved by `d` on a grid of step `h` (to `1e-9 h`).
    pub(crate) fn of(d: f64, h: f64) -> Step {
        let tol = 1e-9 * h;
        if d.abs() <= tol {
            Step::Stays
        } else if (d - h).abs() <= tol {
            Step::Follows
        } else {
            Step::Anew
        }
    }

    /// Whether the value can be advanced by a recurrence factor.
    pub(crate) fn recurs(self) -> bool {
        self != Step::Anew
    }

    /// Its factor among `[exp(rate_t h), exp((rate_t + rate_tau) h)]` (`None` for
    /// [`Step::Anew`]).
    pub(crate) fn factor<T: Copy>(self, s: &[T; 2]) -> Option<T> {
        match self {
            Step::Stays => Some(s[0]),
            Step::Follows => Some(s[1]),
            Step::Anew => None,
        }
    }
}

impl ExpCache {
    const REANCHOR: u32 = 64;
    const NEW: ExpCache = ExpCache {
        value: Complex64::new(1.0, 0.0),
        lim: f64::NAN,
        kind: Step::Anew,
        run: Self::REANCHOR,
    };

    /// `exp(x())` at limit value `lim`; `steps` = `[exp(rate_t h), exp((rate_t + rate_tau) h)]`,
    /// or `None` off a uniform grid. `x` is only evaluated where the recurrence does not apply.
    #[inline]
    fn exp(
        &mut self,
        x: impl FnOnce() -> Complex64,
        lim: f64,
        steps: Option<(f64, [Complex64; 2])>,
    ) -> Complex64 {
        let kind = match steps {
            Some((h, _)) => Step::of(lim - self.lim, h),
            None => Step::Anew,
        };
        let factor = match steps {
            Some((_, s)) if kind == self.kind && self.run < Self::REANCHOR => kind.factor(&s),
            _ => None,
        };
        match factor {
            Some(f) => {
                self.value *= f;
                self.run += 1;
            }
            None => {
                self.value = x().exp();
                self.run = 0;
            }
        }
        self.kind = kind;
        self.lim = lim;
        self.value
    }
}

/// The step of `times` if they form an arithmetic progression (to `1e-9` of the step), which is
/// then treated as exact.
fn uniform_step(times: &[f64]) -> Option<f64> {
    let n = times.len();
    if n < 3 {
        return None;
    }
    let h = (times[n - 1] - times[0]) / (n - 1) as f64;
    // also rejects a NaN step (from non-finite times)
    if h.is_nan() || h <= 0.0 {
        return None;
    }
    let ok = times
        .iter()
        .enumerate()
        .all(|(k, &t)| (t - (times[0] + k as f64 * h)).abs() <= 1e-9 * h);
    ok.then_some(h)
}

/// The components of every integral of an order at one mode, grouped by exponent:
/// `comps[g]` are the components of group `groups[g]`.
fn components(
    plan: &Plan,
    order: Order,
    c: &[f64],
    road: Road<'_>,
    comps: &mut Vec<Vec<Component>>,
    groups: &mut Vec<Group>,
) {
    comps.iter_mut().for_each(Vec::clear);
    groups.clear();
    let zero = Complex64::new(0.0, 0.0);
    // (coefficient, oscillators as (kind, rate_t, rate_tau, phase)) of one expanded term
    type Expanded = (f64, Vec<(OscKind, f64, f64, f64)>);
    let mut expanded: Vec<Expanded> = Vec::new();
    let mut next = Vec::new();
    for (i, int) in plan.integrals_for(order).iter().enumerate() {
        for term in int.terms.iter() {
            // road oscillators become banks of cosines, one per harmonic
            expanded.clear();
            expanded.push((c[term.coef as usize], Vec::with_capacity(term.osc.len())));
            for o in term.osc.iter() {
                let [a, b, ph] = o.args(c);
                match o.kind {
                    OscKind::Road(deriv) => {
                        next.clear();
                        if let Some(r) = road {
                            let shift = f64::from(deriv) * std::f64::consts::FRAC_PI_2;
                            for (coef, list) in &expanded {
                                for (w, amp, phase) in r.harmonics() {
                                    let mut l = list.clone();
                                    l.push((OscKind::Cos, w * a, w * b, w * ph - phase + shift));
                                    next.push((coef * amp * w.powi(i32::from(deriv)), l));
                                }
                            }
                        }
                        std::mem::swap(&mut expanded, &mut next);
                    }
                    kind => expanded
                        .iter_mut()
                        .for_each(|(_, l)| l.push((kind, a, b, ph))),
                }
            }
            for (coef0, osc) in &expanded {
                let trig: Vec<usize> = (0..osc.len())
                    .filter(|&k| osc[k].0 != OscKind::Exp)
                    .collect();
                // sign choices for the trigonometric factors, first one fixed to + (conjugate pairs)
                let choices = if trig.is_empty() {
                    1
                } else {
                    1usize << (trig.len() - 1)
                };
                for mask in 0..choices {
                    let mut coef = Complex64::new(*coef0, 0.0);
                    if !trig.is_empty() {
                        coef *= 2.0;
                    }
                    let (mut rt, mut ra, mut ph) = (zero, zero, zero);
                    for (k, &(kind, a, b, p)) in osc.iter().enumerate() {
                        if kind == OscKind::Exp {
                            rt += a;
                            ra += b;
                            ph += p;
                            continue;
                        }
                        let pos = trig.iter().position(|&x| x == k).unwrap_or(0);
                        let s = if pos == 0 || mask & (1 << (pos - 1)) == 0 {
                            1.0
                        } else {
                            -1.0
                        };
                        let (factor, [dt, da, dp]) = trig_branch(kind, s, a, b, p);
                        rt += dt;
                        ra += da;
                        ph += dp;
                        coef *= factor;
                    }
                    push_component(
                        groups,
                        comps,
                        (int, i),
                        coef,
                        (rt, ra, ph),
                        (term.t_pow, term.tau_pow),
                    );
                }
            }
        }
    }
}

/// One branch of a trigonometric factor `kind(a t + b tau + p)`, `cos z = (e^{iz} + e^{-iz})/2`,
/// `sin z = (e^{iz} - e^{-iz})/(2i)`: for the sign `s` (+1 or -1) of the exponent, its factor and
/// the increments `i s (a, b, p)` of the exponent's rates and phase.
pub(crate) fn trig_branch(
    kind: OscKind,
    s: f64,
    a: f64,
    b: f64,
    p: f64,
) -> (Complex64, [Complex64; 3]) {
    let i = Complex64::new(0.0, s);
    let factor = match kind {
        OscKind::Cos => Complex64::new(0.5, 0.0),
        // s / (2i) = -i s / 2
        _ => Complex64::new(0.0, -0.5 * s),
    };
    (factor, [i * a, i * b, i * p])
}

/// Adds one component to the group of its exponent (making the group if it is new); `powers`
/// are its `(t_pow, tau_pow)`.
fn push_component(
    groups: &mut Vec<Group>,
    comps: &mut Vec<Vec<Component>>,
    (int, integral): (&crate::lower::plan::IntegralPlan, usize),
    coef: Complex64,
    (rt, ra, ph): (Complex64, Complex64, Complex64),
    (t_pow, tau_pow): (u32, u32),
) -> usize {
    let zero = Complex64::new(0.0, 0.0);
    let (lo, hi) = (int.lo as usize, int.hi as usize);
    let g = match groups.iter().position(|g| {
        g.rate_t == rt && g.rate_tau == ra && g.phase == ph && g.lo == lo && g.hi == hi
    }) {
        Some(g) => g,
        None => {
            groups.push(Group {
                rate_t: rt,
                rate_tau: ra,
                phase: ph,
                lo,
                hi,
                small: 0.0,
                at_lo: ExpCache::NEW,
                at_hi: ExpCache::NEW,
                steps: None,
            });
            groups.len() - 1
        }
    };
    if comps.len() < groups.len() {
        comps.resize_with(groups.len(), Vec::new);
    }
    let p = tau_pow as usize;
    groups[g].small = groups[g].small.max(2.0 + 0.6 * p as f64);
    let q = q_coefs(ra, p).unwrap_or([zero; MAX_FAST_POW + 1]);
    comps[g].push(Component {
        coef,
        integral,
        t_pow,
        tau_pow,
        q,
    });
    g
}

/// The coefficients of `Q_p(tau) = sum_m (-1)^m p!/(p-m)! tau^(p-m) / a^(m+1)` for
/// `a = rate_tau`, highest power first, so that `d/dtau [exp(a tau) Q_p(tau)] = tau^p exp(a tau)`;
/// `None` when the antiderivative does not apply (`a = 0`, or `p` above [`MAX_FAST_POW`]).
fn q_coefs(ra: Complex64, p: usize) -> Option<[Complex64; MAX_FAST_POW + 1]> {
    if p > MAX_FAST_POW || ra.norm_sqr() == 0.0 {
        return None;
    }
    // c_p = 1/a, c_{k-1} = -k c_k / a (coefficient of tau^k), stored highest first
    let mut q = [Complex64::new(0.0, 0.0); MAX_FAST_POW + 1];
    let w = ra.inv();
    let mut ck = w;
    q[0] = ck;
    for k in (1..=p).rev() {
        ck = -ck * w * k as f64;
        q[p + 1 - k] = ck;
    }
    Some(q)
}

/// `Q_p(tau)` by Horner's rule from coefficients stored highest power first.
#[inline]
fn horner(q: &[Complex64; MAX_FAST_POW + 1], p: usize, tau: f64) -> Complex64 {
    let mut acc = q[0];
    for c in &q[1..=p] {
        acc = acc * tau + c;
    }
    acc
}

/// Response values over a time grid: `data[k * n_out + m]` is output `m` (value, gradient
/// entries, Hessian lower-triangle entries) at `times[k]`.
#[derive(Clone, Debug, PartialEq)]
pub struct History {
    /// The time points.
    pub times: Vec<f64>,
    /// The derivatives evaluated.
    pub order: Order,
    /// The number of outputs per time point ([`Plan::n_outputs`] of `order`).
    pub n_out: usize,
    /// The outputs, row by time point (`times.len() * n_out` entries).
    pub data: Vec<f64>,
}

impl History {
    /// The outputs at `times[k]`: value, gradient, Hessian lower triangle.
    pub fn row(&self, k: usize) -> &[f64] {
        &self.data[k * self.n_out..(k + 1) * self.n_out]
    }

    /// The value at every time.
    pub fn values(&self) -> Vec<f64> {
        (0..self.times.len()).map(|k| self.row(k)[0]).collect()
    }
}

/// Reusable buffers for [`evaluate_into`], so that repeated evaluations (Monte Carlo) do not
/// allocate.
#[derive(Default, Clone, Debug)]
pub struct Workspace {
    c: Vec<f64>,
    out: Vec<f64>,
    comps: Vec<Vec<Component>>,
    groups: Vec<Group>,
    /// The times evaluated (the exact progression on a uniform grid).
    t: Vec<f64>,
    /// Limit slots at every time, `[time][slot]` (stride: the Hessian order's slot count).
    lims: Vec<f64>,
    /// Integral values at every time, `[time][integral]`.
    ints_t: Vec<f64>,
    /// The previous group's `exp` at the lower limit at every time (NaN where not computed).
    prev_lo: Vec<Complex64>,
    /// The road part's buffers.
    bank: bank::BankWs,
    /// The lean value-only path's buffers.
    lean: lean::LeanWs,
    /// A coupled model's buffers.
    ode: crate::ode::OdeWorkspace,
    /// A restricted request's wanted outputs and their linear map of the integrals.
    map: OuterMap,
    /// Whether the last evaluation left the entries its request does not want at 0 (the lean
    /// derivatives do), so that `mask_wrt` need not.
    masked: bool,
}

/// The wanted outputs of a restricted request ([`Request::with_wrt`]) at one mode, as the
/// linear map of the integral values they are: `out[rows[s].out] = rows[s].b + sum a *
/// ints[i]` over `entries[rows[s].e0..rows[s].e1]` (the nonzero slopes, in integral order).
#[derive(Default, Clone, Debug)]
struct OuterMap {
    /// The wanted outputs, in increasing order.
    sel: Vec<usize>,
    rows: Vec<MapRow>,
    /// `(integral, slope)`.
    entries: Vec<(usize, f64)>,
    /// Which integrals some wanted output reads.
    need: Vec<bool>,
    probe: Vec<f64>,
    base: Vec<f64>,
    slopes: Vec<f64>,
    /// One wanted output at every time.
    acc: Vec<f64>,
}

/// One wanted output of an [`OuterMap`].
#[derive(Clone, Copy, Debug)]
struct MapRow {
    out: usize,
    b: f64,
    e0: usize,
    e1: usize,
}

impl OuterMap {
    /// Probes the outer map of the outputs `self.sel` at mode `m` (time `t`, coefficient slots
    /// `c`, `n_int` integrals) at zero and at each unit vector, checks it at a third point,
    /// and marks the integrals it reads in `need`; `false` if some wanted output is not affine
    /// in the integrals or not finite (then the mode takes the outer function at every time).
    #[allow(clippy::too_many_arguments)]
    fn probe(
        &mut self,
        k: &dyn Kernels,
        order: Order,
        m: &ModeContext<'_>,
        t: f64,
        c: &[f64],
        n_int: usize,
        out: &mut [f64],
    ) -> bool {
        let n_sel = self.sel.len();
        self.probe.clear();
        self.probe.resize(n_int, 0.0);
        k.outer(order, m, t, c, &self.probe, out);
        self.base.clear();
        self.base.extend(self.sel.iter().map(|&o| out[o]));
        self.slopes.clear();
        self.slopes.resize(n_sel * n_int, 0.0);
        for i in 0..n_int {
            self.probe[i] = 1.0;
            k.outer(order, m, t, c, &self.probe, out);
            for (s, &o) in self.sel.iter().enumerate() {
                self.slopes[s * n_int + i] = out[o] - self.base[s];
            }
            self.probe[i] = 0.0;
        }
        // the check: r_i = 1.5 + i / 4
        for (i, x) in self.probe.iter_mut().enumerate() {
            *x = 1.5 + i as f64 * 0.25;
        }
        k.outer(order, m, t, c, &self.probe, out);
        self.rows.clear();
        self.entries.clear();
        self.need.clear();
        self.need.resize(n_int, false);
        for (s, &o) in self.sel.iter().enumerate() {
            let b = self.base[s];
            let (mut want, mut scale) = (b, b.abs());
            let e0 = self.entries.len();
            for (i, (&a, &x)) in self.slopes[s * n_int..(s + 1) * n_int]
                .iter()
                .zip(&self.probe)
                .enumerate()
            {
                want += a * x;
                scale += (a * x).abs();
                if a != 0.0 {
                    self.entries.push((i, a));
                    self.need[i] = true;
                }
            }
            let got = out[o];
            if !(got.is_finite() && scale.is_finite() && (got - want).abs() <= 1e-12 * scale) {
                return false;
            }
            if b != 0.0 || e0 < self.entries.len() {
                self.rows.push(MapRow {
                    out: o,
                    b,
                    e0,
                    e1: self.entries.len(),
                });
            }
        }
        true
    }

    /// Adds the wanted outputs at every time, from the integral values `ints_t[ti * n_int +
    /// i]`, to the rows of `data` (`n_out` entries each), output by output over the times:
    /// at each time `b + a_1 ints[i_1] + a_2 ints[i_2] + ...`, in that order, added to its entry.
    fn apply(&mut self, ints_t: &[f64], n_int: usize, data: &mut [f64], n_out: usize) {
        let n_t = data.len() / n_out;
        self.acc.resize(n_t, 0.0);
        for r in &self.rows {
            self.acc.fill(r.b);
            for &(i, a) in &self.entries[r.e0..r.e1] {
                for (x, ints) in self.acc.iter_mut().zip(ints_t.chunks_exact(n_int)) {
                    *x += a * ints[i];
                }
            }
            for (row, x) in data.chunks_exact_mut(n_out).zip(&self.acc) {
                row[r.out] += x;
            }
        }
    }
}

/// Checks the model's `require` statements at `(p, x)`.
pub fn check_requirements(k: &dyn Kernels, p: &[f64], x: f64) -> Result<(), ResponseError> {
    match k.check(p, x) {
        None => Ok(()),
        Some(i) => {
            let plan = k.plan();
            let r = &plan.requires[i];
            Err(ResponseError::Requirement {
                file: plan.file.to_string(),
                line: r.line,
                text: r.text.to_string(),
                values: format!("x = {}, {}", crate::stats::Num(x), describe(plan, p)),
            })
        }
    }
}

/// `name = value, ...` for every parameter.
pub fn describe(plan: &Plan, p: &[f64]) -> String {
    plan.params
        .iter()
        .zip(p)
        .map(|(q, v)| format!("{} = {}", q.name, crate::stats::Num(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Checks the inputs of an evaluation.
pub fn validate(plan: &Plan, p: &[f64], times: &[f64], modes: u32) -> Result<(), ResponseError> {
    if p.len() != plan.n_params() {
        return Err(ResponseError::ParamCount {
            model: plan.name.to_string(),
            expected: plan.n_params(),
            got: p.len(),
        });
    }
    for (m, &v) in plan.params.iter().zip(p) {
        if !v.is_finite() {
            return Err(ResponseError::NotFinite {
                name: m.name.to_string(),
                value: v,
            });
        }
    }
    if modes == 0 {
        return Err(ResponseError::NoModes);
    }
    if let Some(&t) = times.iter().find(|t| !t.is_finite()) {
        return Err(ResponseError::BadTime(t));
    }
    Ok(())
}

/// One evaluation: the response and the derivatives `order` asks for, at parameters `params`
/// (every one, in plan order) and position `x`, at every one of `times`, summed over `modes`
/// modes, on the road profile `road` (`None`: a smooth road; a model that uses `r` sees
/// `r = 0`). Build it with [`Request::new`] and the `with_` methods, or as a struct literal.
#[derive(Clone, Copy)]
pub struct Request<'a> {
    /// The derivatives to take.
    pub order: Order,
    /// The parameter values, every one, in plan order.
    pub params: &'a [f64],
    /// The position along the span (the model's `input x`).
    pub x: f64,
    /// The time points.
    pub times: &'a [f64],
    /// The number of modes summed (modes `1..=modes`).
    pub modes: u32,
    /// The road profile, `None` for a smooth road.
    pub road: Road<'a>,
    /// Called as `progress(done, total)` with the modes done out of `modes` (see
    /// [`Request::with_progress`]); `None` for no reports.
    pub progress: ModeProgress<'a>,
    /// Which `response` of the model file (0: the first); closed-form models have one.
    pub response: usize,
    /// A coupled model's largest integration step in seconds; `None` for the default.
    /// Closed-form models ignore it.
    pub step: Option<f64>,
    /// The parameters (indices into `params`) whose derivatives are wanted; `None`: every one
    /// (see [`Request::with_wrt`]).
    pub wrt: Option<&'a [usize]>,
}

/// A report of the modes done out of the total: `progress(done, total)`, from the evaluating
/// thread.
pub type ModeProgress<'a> = Option<&'a (dyn Fn(usize, usize) + Sync)>;

/// Modes between two progress reports of an evaluation (the last mode is always reported).
pub const PROGRESS_EVERY: u32 = 64;

impl std::fmt::Debug for Request<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Request")
            .field("order", &self.order)
            .field("params", &self.params)
            .field("x", &self.x)
            .field("times", &self.times)
            .field("modes", &self.modes)
            .field("road", &self.road)
            .field("progress", &self.progress.map(|_| "Fn(done, total)"))
            .field("response", &self.response)
            .field("step", &self.step)
            .field("wrt", &self.wrt)
            .finish()
    }
}

impl<'a> Request<'a> {
    /// The value ([`Order::Value`]) on a smooth road.
    pub fn new(params: &'a [f64], x: f64, times: &'a [f64], modes: u32) -> Self {
        Request {
            order: Order::Value,
            params,
            x,
            times,
            modes,
            road: None,
            progress: None,
            response: 0,
            step: None,
            wrt: None,
        }
    }

    /// The same request for the derivatives by the parameters `wrt` only (indices into
    /// `params`; the value is always computed). The [`History`] keeps the full layout of its
    /// order: the gradient entries of the other parameters, and the Hessian entries of pairs not
    /// both in `wrt`, are 0. Where every wanted output's outer expression does not read the
    /// time ([`Kernels::output_time_free`]), a smooth road's history skips the integrals no
    /// wanted output reads and applies the wanted outputs as one linear map of the integrals per
    /// mode (probed, checked affine) instead of the outer function at every time: the same
    /// integrals to the bit, the outputs to rounding. An index that is not a parameter is
    /// [`ResponseError::NoSuchParameter`].
    pub fn with_wrt(self, wrt: &'a [usize]) -> Self {
        Request {
            wrt: Some(wrt),
            ..self
        }
    }

    /// The same request for the model file's `response` number `response` (0: the first).
    pub fn with_response(self, response: usize) -> Self {
        Request { response, ..self }
    }

    /// The same request with a coupled model's largest integration step `step` (seconds).
    pub fn with_step(self, step: f64) -> Self {
        Request {
            step: Some(step),
            ..self
        }
    }

    /// The same request for the derivatives of `order`.
    pub fn with_order(self, order: Order) -> Self {
        Request { order, ..self }
    }

    /// The same request on the road `road`.
    pub fn with_road(self, road: Road<'a>) -> Self {
        Request { road, ..self }
    }

    /// The same request at other parameters.
    pub fn with_params(self, params: &'a [f64]) -> Self {
        Request { params, ..self }
    }

    /// The same request reporting its progress: `progress(done, total)` is called with the
    /// number of modes of the closed-form expansion done, every `PROGRESS_EVERY` (64) modes and at
    /// the last (`done == total == modes`), in increasing order. On a rough road the setup of
    /// the road's part (the bank of harmonic responses) comes before the first report and its
    /// superposition after the last.
    pub fn with_progress(self, progress: &'a (dyn Fn(usize, usize) + Sync)) -> Self {
        Request {
            progress: Some(progress),
            ..self
        }
    }

    /// The kernels' context of mode `j` on the road `road`.
    fn mode(&self, j: f64, road: Road<'a>) -> ModeContext<'a> {
        ModeContext {
            p: self.params,
            x: self.x,
            j,
            road,
        }
    }
}

/// The response (and the derivatives `req.order` asks for) over `req.times`, as a [`History`].
/// The inputs are validated (`validate`, then the model's `require` statements at the
/// parameters). On a rough road the road's part is superposed harmonic by harmonic from the
/// bank of unit-harmonic responses, the harmonics spread over threads; the model must be linear
/// in `r` ([`ResponseError::NotLinearInRoad`] otherwise).
pub fn evaluate(k: &dyn Kernels, req: &Request<'_>) -> Result<History, ResponseError> {
    if let Some(sys) = k.coupled() {
        return history(k, req, |ws, data| {
            crate::ode::evaluate_into(sys, req, &mut ws.ode, data)
        });
    }
    check_response_index(req)?;
    if req
        .road
        .filter(|r| k.plan().uses_road && !r.is_empty())
        .is_none()
    {
        // what `superposed_into` does on a smooth road (the lean paths, else the exact one),
        // the lean history built without zeroing it first
        return smooth_history(k, req);
    }
    history(k, req, |ws, data| superposed_into(k, req, true, ws, data))
}

/// [`evaluate`] on a smooth road: the lean history where it applies and is finite, otherwise
/// the exact path's (which reports a non-finite result).
fn smooth_history(k: &dyn Kernels, req: &Request<'_>) -> Result<History, ResponseError> {
    let n_out = checked(k, req)?;
    let mut ws = Workspace::default();
    let (mut data, done) = match lean::history(k, req, &mut ws.lean) {
        lean::Lean::Written(data, finite) => (data, finite),
        lean::Lean::Declined => (vec![0.0; req.times.len() * n_out], false),
    };
    if !done {
        // it zeroes `data` first; the entries a restricted request does not want are 0 after
        // `mask_wrt`
        exact_into(k, req, &mut ws, &mut data)?;
        mask_wrt(k.plan(), req, &mut data);
    }
    Ok(History {
        times: req.times.to_vec(),
        order: req.order,
        n_out,
        data,
    })
}

/// Validates the inputs; the number of outputs per time.
fn checked(k: &dyn Kernels, req: &Request<'_>) -> Result<usize, ResponseError> {
    let plan = k.plan();
    validate(plan, req.params, req.times, req.modes)?;
    check_requirements(k, req.params, req.x)?;
    check_wrt(plan, req)?;
    Ok(plan.n_outputs(req.order))
}

/// Validates the inputs, runs `fill` on a fresh workspace and buffer, and wraps the result.
fn history(
    k: &dyn Kernels,
    req: &Request<'_>,
    fill: impl FnOnce(&mut Workspace, &mut [f64]) -> Result<(), ResponseError>,
) -> Result<History, ResponseError> {
    let plan = k.plan();
    let n_out = checked(k, req)?;
    let mut data = vec![0.0; req.times.len() * n_out];
    let mut ws = Workspace::default();
    fill(&mut ws, &mut data)?;
    if !ws.masked {
        mask_wrt(plan, req, &mut data);
    }
    Ok(History {
        times: req.times.to_vec(),
        order: req.order,
        n_out,
        data,
    })
}

/// [`evaluate`] into a caller's buffer (`req.times.len() * n_outputs(req.order)` entries),
/// reusing `ws`: repeated evaluations (Monte Carlo) do not allocate. The inputs are not
/// validated here (see `validate` and `check_requirements`); non-finite results are
/// reported. Sequential, the road's harmonics included (Monte Carlo runs its samples in
/// parallel).
pub fn evaluate_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    ws: &mut Workspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    check_wrt(k.plan(), req)?;
    ws.masked = false;
    if let Some(sys) = k.coupled() {
        crate::ode::evaluate_into(sys, req, &mut ws.ode, data)?;
    } else {
        check_response_index(req)?;
        superposed_into(k, req, false, ws, data)?;
    }
    if !ws.masked {
        mask_wrt(k.plan(), req, data);
    }
    Ok(())
}

/// [`ResponseError::NoSuchParameter`] for a derivative by a parameter the model does not have.
fn check_wrt(plan: &Plan, req: &Request<'_>) -> Result<(), ResponseError> {
    match req
        .wrt
        .and_then(|w| w.iter().find(|&&i| i >= plan.n_params()))
    {
        Some(&index) => Err(ResponseError::NoSuchParameter {
            model: plan.name.to_string(),
            index,
            count: plan.n_params(),
        }),
        None => Ok(()),
    }
}

/// The outputs of order `order` (of `n` parameters) a request for the derivatives by `wrt`
/// wants, in increasing order: the value, `d/dw` for `w` in `wrt`, `d2/dv dw` for `v`, `w`
/// both in `wrt`.
pub(crate) fn wrt_outputs(n: usize, order: Order, wrt: &[usize], sel: &mut Vec<usize>) {
    sel.clear();
    let mut by = vec![false; n];
    for &i in wrt {
        if let Some(b) = by.get_mut(i) {
            *b = true;
        }
    }
    sel.push(0);
    if order >= Order::Gradient {
        sel.extend((0..n).filter(|&i| by[i]).map(|i| 1 + i));
    }
    if order >= Order::Hessian {
        for a in 0..n {
            for b in 0..=a {
                if by[a] && by[b] {
                    sel.push(1 + n + crate::symbolic::build::hess_index(a, b));
                }
            }
        }
    }
}

/// Zeroes the entries of `data` a request restricted to `wrt` does not want (every path
/// leaves them so, whichever computed them).
fn mask_wrt(plan: &Plan, req: &Request<'_>, data: &mut [f64]) {
    let Some(wrt) = req.wrt else { return };
    if req.order == Order::Value {
        return;
    }
    let n_out = plan.n_outputs(req.order);
    let mut sel = Vec::new();
    wrt_outputs(plan.n_params(), req.order, wrt, &mut sel);
    let mut keep = vec![false; n_out];
    sel.iter().for_each(|&m| keep[m] = true);
    let zero: Vec<usize> = (0..n_out).filter(|&o| !keep[o]).collect();
    for row in data.chunks_exact_mut(n_out) {
        for &o in &zero {
            row[o] = 0.0;
        }
    }
}

/// A closed-form model has one response: `req.response` must be 0.
fn check_response_index(req: &Request<'_>) -> Result<(), ResponseError> {
    match req.response {
        0 => Ok(()),
        i => Err(ResponseError::NoSuchResponse { index: i, count: 1 }),
    }
}

/// The smooth part by [`expanded_into`], the road's part superposed from the bank.
fn superposed_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    parallel: bool,
    ws: &mut Workspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    let Some(r) = req.road.filter(|r| k.plan().uses_road && !r.is_empty()) else {
        return expanded_into(k, req, ws, data);
    };
    // the bank first: it refuses too many modes before the smooth part runs over them
    let b = bank::Bank::for_sum(k, req, &ws.bank)?;
    expanded_into(k, &req.with_road(None), ws, data)?;
    // the road's part fills every entry
    ws.masked = false;
    let weights: Vec<Complex64> = r
        .harmonics()
        .map(|(_, amp, phase)| Complex64::from_polar(amp, -phase))
        .collect();
    let roadpart = b.superpose(r.w(), &weights, parallel, &mut ws.bank);
    data.iter_mut().zip(&roadpart).for_each(|(d, v)| *d += v);
    check_finite(
        k.plan(),
        req.params,
        req.times,
        k.plan().n_outputs(req.order),
        data,
    )
}

/// Test oracle, not part of the API: [`evaluate`] with every harmonic of the road expanded into
/// the closed forms of one evaluation, without the bank, which is what the bank is tested
/// against (its grouping costs O(harmonics^2) per mode, so it is slow for long profiles).
#[doc(hidden)]
pub fn evaluate_expanded(k: &dyn Kernels, req: &Request<'_>) -> Result<History, ResponseError> {
    history(k, req, |ws, data| expanded_into(k, req, ws, data))
}

/// Test oracle, not part of the API: [`evaluate`] of a closed-form model on a smooth road by
/// the exact path alone (every component's closed form at every time), which the lean
/// paths are tested against.
#[doc(hidden)]
pub fn evaluate_exact(k: &dyn Kernels, req: &Request<'_>) -> Result<History, ResponseError> {
    check_response_index(req)?;
    history(k, req, |ws, data| {
        exact_into(k, &req.with_road(None), ws, data)
    })
}

/// The evaluation proper: the value on a smooth road, and the gradient and Hessian of a
/// smooth road whose wanted outputs are time-free, by the lean paths where they apply
/// ([`lean`]), otherwise [`exact_into`].
fn expanded_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    ws: &mut Workspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    ws.masked = false;
    if let Some(r) = lean::value_into(k, req, &mut ws.lean, data) {
        return r;
    }
    if let Some(r) = lean::derivs_into(k, req, &mut ws.lean, data) {
        // the entries a restricted request does not want are 0 already
        ws.masked = r.is_ok();
        return r;
    }
    exact_into(k, req, ws, data)
}

/// Every integral's terms, a road profile's harmonics included, expanded into closed forms
/// (the oracle of the lean path).
fn exact_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    ws: &mut Workspace,
    data: &mut [f64],
) -> Result<(), ResponseError> {
    let plan = k.plan();
    let (order, p, times, road) = (req.order, req.params, req.times, req.road);
    let n_out = plan.n_outputs(order);
    data.iter_mut().for_each(|d| *d = 0.0);
    ws.c.resize(plan.n_coefs[2].max(1), 0.0);
    ws.out.resize(n_out, 0.0);
    let n_int = plan.n_integrals[order.index()];
    let n_lim = plan.n_limits[order.index()];
    let n_t = times.len();
    let step = uniform_step(times);
    ws.t.clear();
    ws.t.extend(times.iter().enumerate().map(|(ti, &t)| match step {
        Some(h) => times[0] + ti as f64 * h,
        None => t,
    }));
    // the limit slots at every time, with the stride of the longest order's (so that `limits`
    // writes in place); computed once for all modes where the kernels say they do not depend
    // on the mode
    let stride = plan.n_limits[2].max(n_lim).max(1);
    ws.lims.resize(n_t * stride, 0.0);
    ws.ints_t.resize(n_t * n_int.max(1), 0.0);
    let mode_free = k.limits_mode_free();
    // a request restricted to outputs whose outer expressions do not read the time: per mode
    // their linear map of the integrals, and only the integrals it reads
    let restricted = match req.wrt {
        Some(wrt) if order >= Order::Gradient => {
            wrt_outputs(plan.n_params(), order, wrt, &mut ws.map.sel);
            ws.map.sel.iter().all(|&o| k.output_time_free(o))
        }
        _ => false,
    };
    let t_probe = ws.t.first().copied().unwrap_or(0.0);
    for mode in 1..=req.modes {
        let m = req.mode(f64::from(mode), road);
        k.coefficients(order, &m, &mut ws.c);
        components(plan, order, &ws.c, road, &mut ws.comps, &mut ws.groups);
        let mapped = restricted
            && ws
                .map
                .probe(k, order, &m, t_probe, &ws.c, n_int, &mut ws.out);
        if mapped {
            // the components of integrals no wanted output reads are dropped: the others
            // accumulate in the same order, so the integrals read are the same to the bit
            let need = &ws.map.need;
            for cs in ws.comps.iter_mut().take(ws.groups.len()) {
                cs.retain(|c| need[c.integral]);
            }
        }
        if mode == 1 || !mode_free {
            for (ti, &t) in ws.t.iter().enumerate() {
                k.limits(order, &m, t, &mut ws.lims[ti * stride..(ti + 1) * stride]);
            }
        }
        ws.ints_t.iter_mut().for_each(|v| *v = 0.0);
        let mut prev_key: Option<(Complex64, Complex64, usize)> = None;
        ws.prev_lo.resize(n_t, Complex64::new(f64::NAN, 0.0));
        let lims = Limits {
            values: &ws.lims,
            n: stride,
        };
        for (g, comps) in ws.groups.iter_mut().zip(&ws.comps) {
            if comps.is_empty() {
                continue;
            }
            let share = shares_lower(&mut prev_key, g);
            if let Some(h) = step {
                let s = [(g.rate_t * h).exp(), ((g.rate_t + g.rate_tau) * h).exp()];
                g.steps = Some((h, s));
            }
            group_pass(
                g,
                comps,
                &ws.t,
                &lims,
                share,
                &mut ws.prev_lo,
                &mut ws.ints_t,
                n_int,
            );
        }
        if mapped {
            ws.map.apply(&ws.ints_t[..n_t * n_int], n_int, data, n_out);
        }
        for (ti, &t) in ws.t.iter().enumerate().filter(|_| !mapped) {
            let ints = &ws.ints_t[ti * n_int..(ti + 1) * n_int];
            k.outer(order, &m, t, &ws.c, ints, &mut ws.out);
            let row = &mut data[ti * n_out..(ti + 1) * n_out];
            for (r, o) in row.iter_mut().zip(&ws.out) {
                *r += o;
            }
        }
        if let Some(report) = req.progress {
            if mode % PROGRESS_EVERY == 0 || mode == req.modes {
                report(mode as usize, req.modes as usize);
            }
        }
    }
    check_finite(plan, p, times, n_out, data)
}

/// [`ResponseError::NotFiniteResult`] for the first non-finite entry of `data`.
fn check_finite(
    plan: &Plan,
    p: &[f64],
    times: &[f64],
    n_out: usize,
    data: &[f64],
) -> Result<(), ResponseError> {
    for (ti, &t) in times.iter().enumerate() {
        let row = &data[ti * n_out..(ti + 1) * n_out];
        if let Some(m) = row.iter().position(|v| !v.is_finite()) {
            return Err(ResponseError::NotFiniteResult {
                output: output_name(plan, m),
                t,
                params: describe(plan, p),
            });
        }
    }
    Ok(())
}

/// The limit slots at each time point of an evaluation.
pub(crate) struct Limits<'a> {
    /// `values[ti * n + slot]`.
    values: &'a [f64],
    n: usize,
}

impl Limits<'_> {
    /// The lower and upper limits of group `g` at time index `ti`.
    #[inline]
    fn at(&self, ti: usize, g: &Group) -> (f64, f64) {
        (
            self.values[ti * self.n + g.lo],
            self.values[ti * self.n + g.hi],
        )
    }
}

/// Whether group `g` may reuse the previous group's exponentials at a lower limit of 0:
/// consecutive groups that differ only in `rate_tau` (the sign choices of a forcing term) share
/// them, since `exp(phase + rate_t t + rate_tau * 0)` does not involve `rate_tau`.
fn shares_lower(prev_key: &mut Option<(Complex64, Complex64, usize)>, g: &Group) -> bool {
    let key = (g.rate_t, g.phase, g.lo);
    let share = *prev_key == Some(key);
    *prev_key = Some(key);
    share
}

/// Group `g`'s exponentials at each time, then its components, accumulated into their
/// integrals `ints_t[ti * n_int + integral]` (in component order at each time). The group is
/// worked on as a local copy (its caches stay in registers) and written back.
#[allow(clippy::too_many_arguments)]
fn group_pass(
    g: &mut Group,
    comps: &[Component],
    t: &[f64],
    lims: &Limits<'_>,
    share: bool,
    prev_lo: &mut [Complex64],
    ints_t: &mut [f64],
    n_int: usize,
) {
    let mut gl = *g;
    // the common shape: one component without powers of t and tau
    let single = match comps {
        [c] if c.tau_pow == 0 && c.t_pow == 0 => Some((c.coef, c.q[0], c.integral)),
        _ => None,
    };
    // several components: each power of tau integrated once for all the components that take
    // it (the antiderivative's coefficients depend on the power and the group's rate only, so
    // any component's serve), the same operations as per component
    let n_pow = comps
        .iter()
        .map(|c| c.tau_pow as usize + 1)
        .max()
        .unwrap_or(0);
    let mut rep = [usize::MAX; MAX_FAST_POW + 1];
    let shared = single.is_none() && n_pow <= MAX_FAST_POW + 1;
    if shared {
        for (k, c) in comps.iter().enumerate() {
            let r = &mut rep[c.tau_pow as usize];
            if *r == usize::MAX {
                *r = k;
            }
        }
    }
    // each time writes every power a component reads (the others are never read), so the
    // buffer is not cleared from one time to the next
    let mut j = [Complex64::new(0.0, 0.0); MAX_FAST_POW + 1];
    for (ti, &tt) in t.iter().enumerate() {
        let (lo, hi) = lims.at(ti, &gl);
        let e = group_exponential(&mut gl, tt, (lo, hi), share, &mut prev_lo[ti]);
        let ints = &mut ints_t[ti * n_int..(ti + 1) * n_int];
        if let (Some((coef, q0, integral)), Some((e_lo, e_hi))) = (single, e) {
            let v = (e_hi - e_lo) * q0;
            ints[integral] += coef.re * v.re - coef.im * v.im;
            continue;
        }
        if !shared {
            for comp in comps {
                let v = comp_integral(&gl, comp, tt, lo, hi, e);
                let mut re = comp.coef.re * v.re - comp.coef.im * v.im;
                for _ in 0..comp.t_pow {
                    re *= tt;
                }
                ints[comp.integral] += re;
            }
            continue;
        }
        match e {
            Some((e_lo, e_hi)) => {
                for (p, (jp, &r)) in j.iter_mut().zip(&rep).enumerate().take(n_pow) {
                    if r == usize::MAX {
                        continue;
                    }
                    let q = &comps[r].q;
                    *jp = if p == 0 {
                        (e_hi - e_lo) * q[0]
                    } else {
                        e_hi * horner(q, p, hi) - e_lo * horner(q, p, lo)
                    };
                }
            }
            None => {
                let pre = gl.phase + gl.rate_t * tt;
                exp_poly_integrals(gl.rate_tau, pre, lo, hi, &mut j[..n_pow]);
            }
        }
        for comp in comps {
            let v = j[comp.tau_pow as usize];
            let mut re = comp.coef.re * v.re - comp.coef.im * v.im;
            for _ in 0..comp.t_pow {
                re *= tt;
            }
            ints[comp.integral] += re;
        }
    }
    *g = gl;
}

/// The exponentials of group `g` at both limits at time `t` (`None` where the antiderivative
/// would cancel and the series is used), from the group's caches; called at every time of the
/// grid in order. `prev_lo` carries the lower-limit exponential at this time from one group to
/// the next (see [`shares_lower`]).
#[inline]
fn group_exponential(
    g: &mut Group,
    t: f64,
    (lo, hi): (f64, f64),
    share: bool,
    prev_lo: &mut Complex64,
) -> Option<(Complex64, Complex64)> {
    if (g.rate_tau * (hi - lo)).norm_sqr() < g.small * g.small {
        g.at_lo = ExpCache::NEW;
        g.at_hi = ExpCache::NEW;
        if !share {
            *prev_lo = Complex64::new(f64::NAN, 0.0);
        }
        return None;
    }
    let (ph, rt, ra) = (g.phase, g.rate_t, g.rate_tau);
    // exp(phase + rate_t t + rate_tau lo) is free of rate_tau only where lo = 0
    let e_lo = if share && lo == 0.0 && !prev_lo.re.is_nan() {
        *prev_lo
    } else {
        if share {
            // this group's own cache missed the shared steps: start afresh
            g.at_lo = ExpCache::NEW;
        }
        let v = g.at_lo.exp(|| ph + rt * t + ra * lo, lo, g.steps);
        if !share {
            *prev_lo = v;
        }
        v
    };
    Some((e_lo, g.at_hi.exp(|| ph + rt * t + ra * hi, hi, g.steps)))
}

/// `int_lo^hi tau^p exp(phase + rate_t t + rate_tau tau) dtau` of a component of group `g`
/// (neither its coefficient nor its power of `t` applied), from the exponentials `e` at the
/// limits or, where they are `None`, by the series.
#[inline]
fn comp_integral(
    g: &Group,
    comp: &Component,
    t: f64,
    lo: f64,
    hi: f64,
    e: Option<(Complex64, Complex64)>,
) -> Complex64 {
    let pw = comp.tau_pow as usize;
    match e {
        Some((e_lo, e_hi)) if pw == 0 => (e_hi - e_lo) * comp.q[0],
        Some((e_lo, e_hi)) if pw <= MAX_FAST_POW => {
            e_hi * horner(&comp.q, pw, hi) - e_lo * horner(&comp.q, pw, lo)
        }
        _ => exp_poly_integral(comp.tau_pow, g.rate_tau, g.phase + g.rate_t * t, lo, hi),
    }
}

/// `W`, `dW/dE`, `d2W/dE dI`, ... for output number `m`.
pub fn output_name(plan: &Plan, m: usize) -> String {
    let n = plan.n_params();
    if m == 0 {
        return "value".into();
    }
    if m <= n {
        return format!("d/d{}", plan.params[m - 1].name);
    }
    let mut k = m - 1 - n;
    for a in 0..n {
        if k <= a {
            return format!("d2/d{} d{}", plan.params[a].name, plan.params[k].name);
        }
        k -= a + 1;
    }
    format!("output {m}")
}

/// Kernels for the paths' tests: an engine whose shortcuts are forced on or off.
#[cfg(test)]
pub(crate) mod declares {
    use crate::lower::plan::{Kernels, ModeContext, Order, Plan};
    use crate::Engine;

    /// `engine`, saying `mode_free` for [`Kernels::limits_mode_free`] and `time_free` for its
    /// value's [`Kernels::outer_time_free`] (the other orders: `false`), whatever the engine
    /// itself says (for the project's models, as the generated kernels: both `true`); its
    /// [`Kernels::output_time_free`] is the engine's.
    pub(crate) struct Declares {
        pub(crate) engine: Engine,
        pub(crate) mode_free: bool,
        pub(crate) time_free: bool,
    }

    impl Kernels for Declares {
        fn plan(&self) -> &Plan {
            self.engine.plan()
        }
        fn check(&self, p: &[f64], x: f64) -> Option<usize> {
            self.engine.check(p, x)
        }
        fn coefficients(&self, order: Order, m: &ModeContext<'_>, c: &mut [f64]) {
            self.engine.coefficients(order, m, c)
        }
        fn limits(&self, order: Order, m: &ModeContext<'_>, t: f64, l: &mut [f64]) {
            self.engine.limits(order, m, t, l)
        }
        fn limits_mode_free(&self) -> bool {
            self.mode_free
        }
        fn outer(
            &self,
            order: Order,
            m: &ModeContext<'_>,
            t: f64,
            c: &[f64],
            ints: &[f64],
            out: &mut [f64],
        ) {
            self.engine.outer(order, m, t, c, ints, out)
        }
        fn outer_time_free(&self, order: Order) -> bool {
            self.time_free && order == Order::Value
        }
        fn output_time_free(&self, output: usize) -> bool {
            self.engine.output_time_free(output)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::Profile;
    use crate::Engine;

    fn rough() -> Engine {
        let src = include_str!("../../../model/rough_road.vbi");
        Engine::from_source(src, "model/rough_road.vbi").expect("model compiles")
    }

    #[test]
    fn a_request_evaluates_the_outputs_of_its_order() {
        let e = rough();
        let p = e.plan().means();
        let times = [0.5, 1.0, 2.5];
        let road = Profile::new(vec![0.3, 1.7], vec![2e-3, 1e-3], vec![0.4, 2.0]).expect("valid");
        let base = Request::new(&p, 20.0, &times, 3);
        let hess = base.with_order(Order::Hessian).with_road(Some(&road));
        for order in Order::ALL {
            let req = hess.with_order(order);
            let h = evaluate(&e, &req).expect("evaluates");
            assert_eq!(h.order, order);
            assert_eq!(h.n_out, e.plan().n_outputs(order));
            assert_eq!(h.data.len(), times.len() * h.n_out);
            // each order's outputs are the leading outputs of the Hessian's (to rounding: the
            // orders group their terms differently)
            let close = |a: &[f64], b: &[f64]| {
                let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * scale)
            };
            let full = evaluate(&e, &hess).expect("evaluates");
            for k in 0..times.len() {
                assert!(close(h.row(k), &full.row(k)[..h.n_out]), "{order:?} at {k}");
            }
            // the reusable (sequential) form gives the same numbers
            let mut ws = Workspace::default();
            let mut data = vec![0.0; h.data.len()];
            evaluate_into(&e, &req, &mut ws, &mut data).expect("evaluates");
            assert!(close(&data, &h.data), "{order:?}");
        }
        // a road changes the response of a model that uses r
        let smooth = evaluate(&e, &base).expect("evaluates");
        let rough = evaluate(&e, &base.with_road(Some(&road))).expect("evaluates");
        assert_ne!(smooth.data, rough.data);
    }

    /// The history of `order` with every component's integral taken on its own by
    /// [`exp_poly_integral`] at every time (no recurrence, no power shared between
    /// components), the outer expressions applied per mode and time: the exact path's
    /// definition, which its fast forms must reproduce.
    fn by_definition(k: &dyn Kernels, req: &Request<'_>) -> Vec<f64> {
        let plan = k.plan();
        let n_out = plan.n_outputs(req.order);
        let mut data = vec![0.0; req.times.len() * n_out];
        let mut c = vec![0.0; plan.n_coefs[2]];
        let mut l = vec![0.0; plan.n_limits[2].max(1)];
        let mut ints = vec![0.0; plan.n_integrals[req.order.index()]];
        let mut out = vec![0.0; n_out];
        let (mut comps, mut groups) = (Vec::new(), Vec::new());
        for mode in 1..=req.modes {
            let m = req.mode(f64::from(mode), None);
            k.coefficients(req.order, &m, &mut c);
            components(plan, req.order, &c, None, &mut comps, &mut groups);
            for (ti, &t) in req.times.iter().enumerate() {
                k.limits(req.order, &m, t, &mut l);
                ints.fill(0.0);
                for (g, cs) in groups.iter().zip(&comps) {
                    for comp in cs {
                        let pre = g.phase + g.rate_t * t;
                        let v = exp_poly_integral(comp.tau_pow, g.rate_tau, pre, l[g.lo], l[g.hi]);
                        ints[comp.integral] += (comp.coef * v).re * t.powi(comp.t_pow as i32);
                    }
                }
                k.outer(req.order, &m, t, &c, &ints, &mut out);
                for (d, o) in data[ti * n_out..(ti + 1) * n_out].iter_mut().zip(&out) {
                    *d += o;
                }
            }
        }
        data
    }

    #[test]
    fn the_derivative_histories_are_their_definition() {
        let src = include_str!("../../../model/smooth_road.vbi");
        let e = Engine::from_source(src, "model/smooth_road.vbi").expect("model compiles");
        let means = e.plan().means();
        // a grid from the entry past the exit (L/v = 8 s), its start in the series' regime of
        // the low modes; a speed and a stiffness that move the exit and the rates
        let times: Vec<f64> = (0..240).map(|i| f64::from(i) * 0.04).collect();
        for (scale_v, scale_e) in [(1.0, 1.0), (1.3, 0.7)] {
            let mut p = means.clone();
            p[7] *= scale_v;
            p[3] *= scale_e;
            for order in [Order::Gradient, Order::Hessian] {
                let req = Request::new(&p, 13.0, &times, 6).with_order(order);
                let want = by_definition(&e, &req);
                let got = evaluate_exact(&e, &req).expect("evaluates").data;
                let n_out = e.plan().n_outputs(order);
                // every output against its own largest value over the history
                for m in 0..n_out {
                    let col =
                        |d: &[f64]| d.iter().skip(m).step_by(n_out).copied().collect::<Vec<_>>();
                    let (w, g) = (col(&want), col(&got));
                    let scale = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let worst = w
                        .iter()
                        .zip(&g)
                        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                    assert!(
                        worst <= 1e-12 * scale,
                        "{order:?} {} (v x{scale_v}): {worst:e} of {scale:e}",
                        output_name(e.plan(), m)
                    );
                }
            }
        }
    }

    /// Kernels that count their outer calls.
    struct Counting<'k>(&'k dyn Kernels, std::sync::atomic::AtomicUsize);

    impl Kernels for Counting<'_> {
        fn plan(&self) -> &Plan {
            self.0.plan()
        }
        fn check(&self, p: &[f64], x: f64) -> Option<usize> {
            self.0.check(p, x)
        }
        fn coefficients(&self, order: Order, m: &ModeContext<'_>, c: &mut [f64]) {
            self.0.coefficients(order, m, c)
        }
        fn limits(&self, order: Order, m: &ModeContext<'_>, t: f64, l: &mut [f64]) {
            self.0.limits(order, m, t, l)
        }
        fn limits_mode_free(&self) -> bool {
            self.0.limits_mode_free()
        }
        fn output_time_free(&self, output: usize) -> bool {
            self.0.output_time_free(output)
        }
        fn outer(
            &self,
            order: Order,
            m: &ModeContext<'_>,
            t: f64,
            c: &[f64],
            ints: &[f64],
            out: &mut [f64],
        ) {
            self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            self.0.outer(order, m, t, c, ints, out)
        }
    }

    /// A restricted request (`with_wrt`) against the full one by the exact path: the wanted
    /// entries to 1e-12 of each output's scale over the history, the others 0.
    fn restricted_matches_full(k: &dyn Kernels, wrt: &[usize], times: &[f64], modes: u32) {
        let plan = k.plan();
        let n = plan.n_params();
        let mut p = plan.means();
        p[7] *= 1.3; // the exit inside the grid
        for order in [Order::Gradient, Order::Hessian] {
            let req = Request::new(&p, 13.0, times, modes).with_order(order);
            let full = evaluate_exact(k, &req).expect("evaluates");
            let got = evaluate(k, &req.with_wrt(wrt)).expect("evaluates");
            let mut sel = Vec::new();
            wrt_outputs(n, order, wrt, &mut sel);
            assert!(sel.len() > 1 + wrt.len().min(1));
            let n_out = got.n_out;
            assert_eq!(n_out, full.n_out);
            for m in 0..n_out {
                let col = |d: &[f64]| d.iter().skip(m).step_by(n_out).copied().collect::<Vec<_>>();
                let (w, g) = (col(&full.data), col(&got.data));
                if !sel.contains(&m) {
                    assert!(g.iter().all(|&v| v == 0.0), "{order:?} {m} not wanted");
                    continue;
                }
                let scale = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let worst = w
                    .iter()
                    .zip(&g)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                assert!(
                    worst <= 1e-12 * scale,
                    "{order:?} {}: {worst:e} of {scale:e}",
                    output_name(plan, m)
                );
            }
        }
    }

    fn smooth() -> Engine {
        let src = include_str!("../../../model/smooth_road.vbi");
        Engine::from_source(src, "model/smooth_road.vbi").expect("model compiles")
    }

    #[test]
    fn a_restricted_request_gives_the_full_requests_entries() {
        let e = smooth();
        assert!(e.is_compiled());
        // the paper's random parameters: I, E, rho, m_s, m_u (outputs that do not read t)
        let wrt = [1, 3, 4, 5, 6];
        for o in [0, 2, 4, 5, 6, 7] {
            assert!(e.output_time_free(o), "output {o}");
        }
        // by L and v: the Leibniz terms of min(t, L/v) read t
        assert!(!e.output_time_free(1) && !e.output_time_free(8));
        let times: Vec<f64> = (0..240).map(|i| f64::from(i) * 0.04).collect();
        restricted_matches_full(&e, &wrt, &times, 6);
        // with L: the outer function at every time (masked)
        restricted_matches_full(&e, &[0, 3], &times, 6);
        // a non-uniform grid
        let uneven: Vec<f64> = (0..60).map(|i| (f64::from(i) * 0.15).powf(1.2)).collect();
        restricted_matches_full(&e, &wrt, &uneven, 4);
        // the interpreted engine
        let short: Vec<f64> = (0..40).map(|i| f64::from(i) * 0.25).collect();
        restricted_matches_full(&e.interpreted(), &wrt, &short, 3);
    }

    #[test]
    fn a_restricted_request_applies_the_outer_map_once_per_mode() {
        let e = smooth();
        let p = e.plan().means();
        let times: Vec<f64> = (0..100).map(|i| f64::from(i) * 0.1).collect();
        let k = Counting(&e, Default::default());
        let calls = |req: &Request<'_>| {
            k.1.store(0, std::sync::atomic::Ordering::Relaxed);
            evaluate(&k, req).expect("evaluates");
            k.1.load(std::sync::atomic::Ordering::Relaxed)
        };
        let req = Request::new(&p, 20.0, &times, 5).with_order(Order::Gradient);
        assert_eq!(calls(&req), 5 * 100);
        // probed at zero, at each of the gradient's 4 integrals and at a check point
        assert_eq!(calls(&req.with_wrt(&[1, 3, 4, 5, 6])), 5 * (4 + 2));
        assert_eq!(calls(&req.with_wrt(&[0, 3])), 5 * 100);
        // no parameter: the value alone
        let none = evaluate(&e, &req.with_wrt(&[])).expect("evaluates");
        let full = evaluate(&e, &req).expect("evaluates");
        let scale = full.values().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for k in 0..times.len() {
            assert!(
                (none.row(k)[0] - full.row(k)[0]).abs() <= 1e-12 * scale,
                "{k}"
            );
            assert!(none.row(k)[1..].iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn a_derivative_by_a_parameter_the_model_lacks_is_refused() {
        let e = smooth();
        let p = e.plan().means();
        let req = Request::new(&p, 20.0, &[1.0, 2.0], 3)
            .with_order(Order::Gradient)
            .with_wrt(&[1, 8]);
        let err = evaluate(&e, &req).unwrap_err();
        assert!(
            matches!(
                err,
                ResponseError::NoSuchParameter {
                    index: 8,
                    count: 8,
                    ..
                }
            ),
            "{err}"
        );
        let mut ws = Workspace::default();
        let mut data = vec![0.0; 2 * 9];
        let err = evaluate_into(&e, &req, &mut ws, &mut data).unwrap_err();
        assert!(err.to_string().contains("parameter 8"), "{err}");
    }

    #[test]
    fn progress_reports_increasing_modes_ending_at_the_total() {
        let e = rough();
        let p = e.plan().means();
        let times = [0.5, 1.0, 2.5];
        let road = Profile::new(vec![0.3, 1.7], vec![2e-3, 1e-3], vec![0.4, 2.0]).expect("valid");
        for road in [None, Some(&road)] {
            let seen = std::sync::Mutex::new(Vec::new());
            let report = |done: usize, total: usize| {
                seen.lock().expect("not poisoned").push((done, total));
            };
            let req = Request::new(&p, 20.0, &times, 150)
                .with_order(Order::Gradient)
                .with_road(road);
            let quiet = evaluate(&e, &req).expect("evaluates");
            let reported = evaluate(&e, &req.with_progress(&report)).expect("evaluates");
            assert_eq!(quiet.data, reported.data, "reporting changes no number");
            let seen = seen.into_inner().expect("not poisoned");
            assert_eq!(seen, vec![(64, 150), (128, 150), (150, 150)], "{road:?}");
        }
    }

    #[test]
    fn too_many_modes_for_the_bank_is_refused_before_any_work() {
        let e = rough();
        let p = e.plan().means();
        let road = Profile::new(vec![0.3, 1.7], vec![2e-3, 1e-3], vec![0.4, 2.0]).expect("valid");
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let report = |_: usize, _: usize| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let req = Request::new(&p, 20.0, &[0.5, 1.0, 2.5], u32::MAX)
            .with_road(Some(&road))
            .with_progress(&report);
        let err = evaluate(&e, &req).unwrap_err();
        assert!(
            matches!(
                err,
                ResponseError::TooManyModes {
                    modes: u32::MAX,
                    times: 3,
                    ..
                }
            ),
            "{err}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("4294967295 modes") && msg.contains("--modes"),
            "{msg}"
        );
        assert_eq!(calls.into_inner(), 0, "the smooth part ran");
    }

    #[test]
    fn a_bad_request_names_the_bad_input() {
        let e = rough();
        let p = e.plan().means();
        let short = &p[..3];
        let err = evaluate(&e, &Request::new(short, 20.0, &[1.0], 3)).unwrap_err();
        assert!(
            matches!(err, ResponseError::ParamCount { got: 3, .. }),
            "{err}"
        );
        let err = evaluate(&e, &Request::new(&p, 20.0, &[1.0], 0)).unwrap_err();
        assert_eq!(err, ResponseError::NoModes);
        let err = evaluate(&e, &Request::new(&p, 20.0, &[1.0, f64::NAN], 3)).unwrap_err();
        assert!(
            matches!(err, ResponseError::BadTime(t) if t.is_nan()),
            "{err}"
        );
    }
}
