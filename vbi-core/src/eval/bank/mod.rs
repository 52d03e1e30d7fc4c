//! The response to each harmonic of a road profile separately: a bank of unit-harmonic
//! responses.
//!
//! For a model linear in the road profile `r`, the response to `r(y) = exp(i w y)` is the complex
//! number `Z(w) = C(w) + i S(w)`, `C` and `S` the (real) responses to `cos(w y)` and `sin(w y)`;
//! the response to `a cos(w y - phi)` is `a Re(exp(-i phi) Z(w))`. The bank computes `Z` (and its
//! derivatives) for every harmonic with the closed forms of the smooth evaluation: for each mode
//! the coefficient slots, limits and the outer map are evaluated once, and for each harmonic
//! only the integrals of the terms carrying `r` are formed, as complex exponentials, the road
//! factor entering as `(i w)^n exp(i w (a t + b tau + c))` for the `n`-th derivative of `r`.
//!
//! The outer expressions are applied as the linear map they are: `outer(ints) = A ints + B_0`
//! with `A` probed column by column at every time (and checked affine). Where an outer
//! expression reads `r` itself (the Leibniz boundary terms of a derivative with respect to a
//! parameter in a limit) it is called once per harmonic with the unit profiles `cos` and `sin`.
//! A model that is not linear in `r` (a product of two road factors, a coefficient that depends
//! on `r`, an outer expression non-linear in the integrals or in `r`) is rejected with
//! [`ResponseError::NotLinearInRoad`].

use num_complex::Complex64;
use rayon::prelude::*;

use super::{
    check_requirements, horner, q_coefs, uniform_step, validate, ExpCache, Request, ResponseError,
    Step, MAX_FAST_POW as MAX_POW,
};
use crate::eval::expint::exp_poly_integral;
use crate::lower::plan::{Kernels, ModeContext, Order, OscKind};

mod comb;
mod matrix;
use crate::road::Profile;

/// Per-mode data of a bank evaluation.
struct ModeSetup {
    j: f64,
    c: Vec<f64>,
    /// Limit slots at every time, `[ti][slot]`.
    lims: Vec<f64>,
    /// The outer map restricted to the road integrals, `a[(ti * n_out + m) * n_ri + r]`: one
    /// row (`ti = 0`) where it is the same at every time (`a_const`), read by
    /// [`ModeSetup::a_row`].
    a: Vec<f64>,
    a_const: bool,
    /// `n_out * n_ri`.
    a_width: usize,
    /// Times at which an outer expression reads `r` directly.
    outer_road: Vec<bool>,
    /// `outer(0)` on a smooth road where `outer_road` (else unused), `[ti][m]`.
    b0: Vec<f64>,
    /// For each limit slot, how its exponential is advanced at every time (see [`Step`];
    /// [`Step::Anew`] also at the first point and every [`ExpCache::REANCHOR`] steps so
    /// rounding does not accumulate). `[slot][ti]`. Empty where [`comb`] sums (it does not
    /// advance exponentials along the limits).
    codes: Vec<Vec<Step>>,
    /// Whether each limit slot has the same values at every time as at mode 1.
    shared: Vec<bool>,
    /// The road terms, by exponent.
    templates: Vec<Template>,
    /// Each template's mode parts at its upper and lower limits at every time,
    /// `exp(ph_m + rt_m t + ra_m lim(t))`. Empty where [`comb`] sums (it needs them at the
    /// start of each run only).
    f: Vec<[Vec<Complex64>; 2]>,
}

/// The road terms of one mode that share an exponent and limits: their exponent is
/// `ph_m + rt_m t + ra_m tau` (the mode's part, from the exponential and trigonometric factors)
/// plus `i w (c_r + a_r t + b_r tau)` (the road factor's, for harmonic `w`).
#[derive(Clone, Debug)]
struct Template {
    lo: usize,
    hi: usize,
    /// `[rt_m, ra_m, ph_m]`.
    m: [Complex64; 3],
    /// `[a_r, b_r, c_r]`.
    r: [f64; 3],
    comps: Vec<TComp>,
}

impl TComp {
    /// Its coefficient for harmonic `w`: `sum_d coefs[d] (i w)^d`, by Horner's rule.
    fn at(&self, w: f64) -> Complex64 {
        let iw = Complex64::new(0.0, w);
        self.coefs
            .iter()
            .rev()
            .fold(zero_c(), |acc, c| acc * iw + c)
    }
}

/// One component of a [`Template`]:
/// `sum_d coefs[d] (i w)^d t^t_pow int tau^tau_pow exp(...)`, `d` the derivative order of `r`.
#[derive(Clone, Debug)]
struct TComp {
    /// The road integral it adds to.
    slot: usize,
    coefs: Vec<Complex64>,
    t_pow: u32,
    tau_pow: u32,
}

/// [`ModeSetup::codes`] for one limit slot.
fn step_codes(lims: &[f64], n_lim: usize, slot: usize, step: Option<f64>) -> Vec<Step> {
    let n_t = lims.len() / n_lim.max(1);
    let mut codes = vec![Step::Anew; n_t];
    let Some(h) = step else {
        return codes;
    };
    let (mut prev, mut run) = (Step::Anew, 0u32);
    for ti in 1..n_t {
        let d = lims[ti * n_lim + slot] - lims[(ti - 1) * n_lim + slot];
        let kind = Step::of(d, h);
        codes[ti] = if kind.recurs() && kind == prev && run < ExpCache::REANCHOR {
            run += 1;
            kind
        } else {
            run = 0;
            Step::Anew
        };
        prev = kind;
    }
    codes
}

/// What a bank evaluation needs that does not depend on the harmonic.
pub(crate) struct Bank<'a> {
    k: &'a dyn Kernels,
    p: &'a [f64],
    x: f64,
    order: Order,
    n_out: usize,
    n_int: usize,
    /// The integrals carrying road terms.
    road_ints: Vec<usize>,
    t: Vec<f64>,
    step: Option<f64>,
    n_lim: usize,
    modes: Vec<ModeSetup>,
    /// The value-only bank as matrix products, where it applies.
    matrix: Option<matrix::MatrixForm>,
    /// Whether [`Bank::superpose`] takes the sums of exponentials of [`comb`] (then the mode
    /// parts at every time, [`ModeSetup::f`], and the matrix form are not built).
    comb: bool,
    /// Whether the outer map was probed once per mode, the outer expressions not reading the
    /// time ([`Kernels::outer_time_free`]): then [`ModeSetup::a`] has the same rows at every
    /// time and [`matrix::affine_runs`] does not compare them.
    outer_const: bool,
}

/// Harmonics per matrix product of [`matrix::MatrixForm`] (fixed, so that results do not
/// depend on the number of threads).
const MATRIX_CHUNK: usize = 128;

/// Harmonics evaluated together (the inner dimension of the loops) for a weighted sum.
const SUM_CHUNK: usize = 64;

/// Harmonics evaluated together for harmonic-by-harmonic results: as many as keep the chunk's
/// responses near 1 MB, 16 to 256. Depends only on the sizes, not on the number of threads.
fn chunk_len(n_t: usize, n_out: usize) -> usize {
    ((1usize << 16) / (n_t * n_out).max(1)).clamp(16, 256)
}

/// Scratch of one worker.
#[derive(Default, Clone, Debug)]
pub(crate) struct BankWs {
    /// The road parts `exp(i w (c_r + a_r t + b_r lim(t)))` of the chunk's harmonics at every
    /// time, `[ti][kk]`: `(mode or usize::MAX when the limit is the same for every mode, slot,
    /// [a_r, b_r, c_r], values, whether all are 1)`.
    g: Vec<RoadPart>,
    /// The road integrals of one mode, `[r][ti][kk]`.
    ints: Vec<Complex64>,
    /// The chunk's responses, `[ti][m][kk]`.
    zc: Vec<Complex64>,
    /// Per harmonic of the chunk: the coefficients of `Q_p` and the component's coefficient.
    q: Vec<[Complex64; MAX_POW + 1]>,
    coef: Vec<Complex64>,
    /// One harmonic's response, `[ti][output]`.
    pub(crate) z: Vec<Complex64>,
    zeros: Vec<f64>,
    out: Vec<f64>,
    out2: Vec<f64>,
    /// Road parts of the matrix form, kept between evaluations.
    roads: matrix::RoadCache,
    /// The buffers and plans of [`comb`], kept between evaluations.
    comb: comb::CombWs,
    /// Whether [`Bank::for_sum`] keeps to the exact path (the matrix form's merged rates, or
    /// the harmonics chunk by chunk) instead of [`comb`]: the test oracle.
    exact: bool,
}

impl crate::eval::Workspace {
    /// Test oracle, not part of the API: a workspace whose rough-road evaluations
    /// ([`crate::eval::evaluate_into`]) sum the road's part by the exact path the fast sums
    /// of exponentials (FFT on a comb of rates) are tested against.
    #[doc(hidden)]
    pub fn with_exact_road_sums(mut self) -> Self {
        self.bank.exact = true;
        self
    }
}

impl ModeSetup {
    /// The outer map's row at time index `ti`, `[m * n_ri + r]`.
    #[inline]
    fn a_row(&self, ti: usize) -> &[f64] {
        let ti = if self.a_const { 0 } else { ti };
        &self.a[ti * self.a_width..(ti + 1) * self.a_width]
    }

    /// The bytes it holds (its vectors' contents, [`ModeSetup::codes`] and [`ModeSetup::f`]
    /// counted whether built or not), for [`BANK_BYTES`].
    fn bytes(&self, n_t: usize, n_lim: usize) -> usize {
        use std::mem::size_of;
        let tcomp = |c: &TComp| size_of::<TComp>() + c.coefs.len() * size_of::<Complex64>();
        size_of::<ModeSetup>()
            + (self.c.len() + self.lims.len() + self.a.len() + self.b0.len()) * size_of::<f64>()
            + self.outer_road.len()
            + self.shared.len()
            + n_lim * n_t * size_of::<Step>()
            + self
                .templates
                .iter()
                .map(|tp| size_of::<Template>() + tp.comps.iter().map(tcomp).sum::<usize>())
                .sum::<usize>()
            + self.templates.len() * 2 * n_t * size_of::<Complex64>()
    }
}

/// The most memory one bank's per-mode setup may take: the modes times the first mode's size
/// (the modes of a model have the same terms, and so about the same size). Above it
/// [`Bank::new`] refuses ([`ResponseError::TooManyModes`]) instead of exhausting the memory.
pub(crate) const BANK_BYTES: usize = 4 << 30;

/// A road part of [`BankWs::g`]: `(owner, slot, [a_r, b_r, c_r], values, all ones)`.
type RoadPart = (usize, usize, [f64; 3], Vec<Complex64>, bool);

/// A profile of three harmonics used to detect where an expression reads `r`.
fn probe_profile(scale: f64) -> Profile {
    Profile::trusted(
        vec![0.37, 1.91, 4.3],
        vec![0.8 * scale, 0.45 * scale, 0.3 * scale],
        vec![0.3, 2.2, 4.9],
    )
}

fn not_linear(plan: &crate::lower::plan::Plan, what: &str) -> ResponseError {
    ResponseError::NotLinearInRoad {
        model: plan.name.to_string(),
        detail: what.to_string(),
    }
}

/// `|a - b| <= 1e-9 max(|a|, |b|, scale)`.
fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(scale)
}

impl<'a> Bank<'a> {
    /// Validates the inputs and evaluates everything that does not depend on the harmonic,
    /// for the order, parameters, position, times and modes of `req` (its road is not used:
    /// the bank is the response to every road).
    pub(crate) fn new(k: &'a dyn Kernels, req: &Request<'a>) -> Result<Self, ResponseError> {
        Self::build(k, req, false)
    }

    /// [`Bank::new`] for [`Bank::superpose`] alone: where the sums of exponentials of [`comb`]
    /// apply (and `ws` is not the exact oracle's), without what only the other paths read.
    pub(crate) fn for_sum(
        k: &'a dyn Kernels,
        req: &Request<'a>,
        ws: &BankWs,
    ) -> Result<Self, ResponseError> {
        Self::build(k, req, !ws.exact)
    }

    fn build(k: &'a dyn Kernels, req: &Request<'a>, lean: bool) -> Result<Self, ResponseError> {
        let plan = k.plan();
        let (order, p, x, times, modes) = (req.order, req.params, req.x, req.times, req.modes);
        validate(plan, p, times, modes)?;
        check_requirements(k, p, x)?;
        let n_out = plan.n_outputs(order);
        let n_int = plan.n_integrals[order.index()];
        let n_lim = plan.n_limits[order.index()];
        // the integrals with road terms; a term with two road factors is not linear in r
        let mut road_ints = Vec::new();
        for (i, int) in plan.integrals_for(order).iter().enumerate() {
            let mut any = false;
            for term in int.terms.iter() {
                let n = term
                    .osc
                    .iter()
                    .filter(|o| matches!(o.kind, OscKind::Road(_)))
                    .count();
                if n > 1 {
                    return Err(not_linear(
                        plan,
                        "a term of an integral has two road factors",
                    ));
                }
                any |= n == 1;
            }
            if any {
                road_ints.push(i);
            }
        }
        let mut slot = vec![usize::MAX; n_int];
        for (r, &i) in road_ints.iter().enumerate() {
            slot[i] = r;
        }
        let step = uniform_step(times);
        let t: Vec<f64> = times
            .iter()
            .enumerate()
            .map(|(ti, &t)| match step {
                Some(h) => times[0] + ti as f64 * h,
                None => t,
            })
            .collect();
        let n_t = t.len();
        let n_ri = road_ints.len();
        let probe = probe_profile(1.0);
        let probe2 = probe_profile(2.0);
        // outer expressions that do not read the time are the same map at every time: probed
        // once per mode (Monte Carlo's path only; the exact oracle probes every time)
        let outer_const = lean && k.outer_time_free(order);
        let mut mode_setups: Vec<ModeSetup> = Vec::new();
        let mut ints = vec![0.0; n_int.max(1)];
        let mut out0 = vec![0.0; n_out];
        let mut out = vec![0.0; n_out];
        let mut out2 = vec![0.0; n_out];
        for mode in 1..=modes {
            let j = f64::from(mode);
            let smooth = ModeContext {
                p,
                x,
                j,
                road: None,
            };
            let probed = |road| ModeContext { road, ..smooth };
            let mut c = vec![0.0; plan.n_coefs[2].max(1)];
            k.coefficients(order, &smooth, &mut c);
            let mut c2 = vec![0.0; c.len()];
            k.coefficients(order, &probed(Some(&probe)), &mut c2);
            let n_c = plan.n_coefs[order.index()];
            let differs = |s: usize| !(close(c[s], c2[s], 0.0) || c[s].is_nan() && c2[s].is_nan());
            if (0..n_c).any(differs) {
                return Err(not_linear(
                    plan,
                    "a coefficient outside the integrals reads r",
                ));
            }
            // the limits once for every mode where they do not read j
            let lims = match mode_setups.first() {
                Some(m0) if k.limits_mode_free() => m0.lims.clone(),
                _ => {
                    let mut lims = vec![0.0; n_t * n_lim.max(1)];
                    let mut l = vec![0.0; plan.n_limits[2].max(1)];
                    for (ti, &tt) in t.iter().enumerate() {
                        k.limits(order, &smooth, tt, &mut l);
                        lims[ti * n_lim..(ti + 1) * n_lim].copy_from_slice(&l[..n_lim]);
                    }
                    lims
                }
            };
            // the same map at every time: the first time's row alone
            let n_rows = if outer_const { n_t.min(1) } else { n_t };
            let mut a = vec![0.0; n_rows * n_out * n_ri];
            let mut outer_road = vec![false; n_t];
            let mut b0 = vec![0.0; n_rows * n_out];
            for (ti, &tt) in t.iter().enumerate().take(n_rows) {
                // `ints` is 0 here (each probe below puts it back)
                k.outer(order, &smooth, tt, &c, &ints, &mut out0);
                for (r, &i) in road_ints.iter().enumerate() {
                    ints[i] = 1.0;
                    k.outer(order, &smooth, tt, &c, &ints, &mut out);
                    ints[i] = 0.0;
                    for m in 0..n_out {
                        a[(ti * n_out + m) * n_ri + r] = out[m] - out0[m];
                    }
                }
                // affine in the integrals: a combination of the columns, at a few times
                if ti % 97 == 0 || ti + 1 == n_t {
                    for (r, &i) in road_ints.iter().enumerate() {
                        ints[i] = 1.3 - 0.7 * r as f64;
                    }
                    k.outer(order, &smooth, tt, &c, &ints, &mut out);
                    for m in 0..n_out {
                        let lin: f64 = road_ints
                            .iter()
                            .enumerate()
                            .map(|(r, _)| (1.3 - 0.7 * r as f64) * a[(ti * n_out + m) * n_ri + r])
                            .sum();
                        if !close(out[m] - out0[m], lin, out0[m].abs()) {
                            return Err(not_linear(
                                plan,
                                "an outer expression is not linear in the integrals",
                            ));
                        }
                    }
                    ints.iter_mut().for_each(|v| *v = 0.0);
                }
                // an outer expression that reads r itself, and linearly
                k.outer(order, &probed(Some(&probe)), tt, &c, &ints, &mut out);
                if (0..n_out).any(|m| out[m] != out0[m]) {
                    k.outer(order, &probed(Some(&probe2)), tt, &c, &ints, &mut out2);
                    let scale = out0.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                    if (0..n_out)
                        .any(|m| !close(out2[m] - out0[m], 2.0 * (out[m] - out0[m]), scale))
                    {
                        return Err(not_linear(plan, "an outer expression is not linear in r"));
                    }
                    outer_road[ti] = true;
                    b0[ti * n_out..(ti + 1) * n_out].copy_from_slice(&out0);
                }
            }
            if let (true, Some(&reads)) = (outer_const, outer_road.first()) {
                outer_road.fill(reads);
                if reads {
                    b0 = b0.repeat(n_t);
                }
            }
            let templates = templates(plan, order, &c, &slot);
            // (limits that do not read j are the first mode's, copied)
            let shared = (0..n_lim)
                .map(|slot| {
                    k.limits_mode_free()
                        || mode_setups.first().is_none_or(|m0: &ModeSetup| {
                            (0..n_t).all(|ti| lims[ti * n_lim + slot] == m0.lims[ti * n_lim + slot])
                        })
                })
                .collect();
            let md = ModeSetup {
                templates,
                f: Vec::new(),
                shared,
                j,
                c,
                lims,
                a,
                a_const: outer_const,
                a_width: n_out * n_ri,
                outer_road,
                b0,
                codes: Vec::new(),
            };
            if mode == 1 {
                // the setups of all the modes, estimated from the first one's
                let need = md.bytes(n_t, n_lim).saturating_mul(modes as usize);
                if need > BANK_BYTES {
                    return Err(ResponseError::TooManyModes {
                        modes,
                        times: n_t,
                        need_mib: need / (1 << 20),
                        budget_mib: BANK_BYTES / (1 << 20),
                    });
                }
                mode_setups.reserve_exact(modes as usize);
            }
            mode_setups.push(md);
        }
        let mut bank = Bank {
            k,
            p,
            x,
            order,
            n_out,
            n_int,
            road_ints,
            t,
            step,
            n_lim,
            modes: mode_setups,
            matrix: None,
            comb: false,
            outer_const,
        };
        if lean && comb::applies(&bank) {
            bank.comb = true;
            return Ok(bank);
        }
        for md in &mut bank.modes {
            md.codes = (0..n_lim)
                .map(|slot| step_codes(&md.lims, n_lim, slot, step))
                .collect();
            let f = md
                .templates
                .iter()
                .map(|tp| [tp.hi, tp.lo].map(|slot| along(&bank.t, step, n_lim, md, slot, tp.m)))
                .collect();
            md.f = f;
        }
        bank.matrix = matrix::MatrixForm::new(&bank);
        Ok(bank)
    }

    /// Outputs per time: `plan.n_outputs(order)`.
    pub(crate) fn n_out(&self) -> usize {
        self.n_out
    }

    /// The responses to the unit harmonics `exp(i w y)` of `ws_k`  into
    /// `ws.zc`, `[ti][output][kk]`.
    /// With `weights`, their weighted sum `sum_kk weights[kk] Z(w[kk])` instead, `[ti][output]`.
    fn chunk(&self, w: &[f64], weights: Option<&[Complex64]>, ws: &mut BankWs) {
        let n_t = self.t.len();
        let (n_out, n_ri) = (self.n_out, self.road_ints.len());
        // columns of ints and zc: one per harmonic, or one sum
        let nk = if weights.is_some() { 1 } else { w.len() };
        let zero = zero_c();
        ws.zc.clear();
        ws.zc.resize(n_t * n_out * nk, zero);
        ws.g.clear();
        ws.zeros.clear();
        ws.zeros.resize(self.n_int.max(1), 0.0);
        ws.out.resize(n_out, 0.0);
        ws.out2.resize(n_out, 0.0);
        for (mi, md) in self.modes.iter().enumerate() {
            ws.ints.clear();
            ws.ints.resize(n_ri * n_t * nk, zero);
            for (tp, f) in md.templates.iter().zip(&md.f) {
                let gh = self.road_part(&mut ws.g, mi, md, tp.hi, w, tp.r);
                let gl = self.road_part(&mut ws.g, mi, md, tp.lo, w, tp.r);
                for comp in &tp.comps {
                    self.component(md, (tp, f), comp, (w, weights), [gh, gl], ws);
                }
            }
            // the outer map: z[ti][m][kk] += a[ti][m][r] ints[r][ti][kk]
            for ti in 0..n_t {
                for m in 0..n_out {
                    let zrow = &mut ws.zc[(ti * n_out + m) * nk..(ti * n_out + m + 1) * nk];
                    for r in 0..n_ri {
                        let a = md.a_row(ti)[m * n_ri + r];
                        if a == 0.0 {
                            continue;
                        }
                        let irow = &ws.ints[(r * n_t + ti) * nk..(r * n_t + ti + 1) * nk];
                        for (z, v) in zrow.iter_mut().zip(irow) {
                            *z += v * a;
                        }
                    }
                }
            }
            if md.outer_road.iter().any(|&b| b) {
                self.outer_reads_road(md, w, weights, ws);
            }
        }
    }

    /// Adds one component of template `tp` (with its mode parts `f`) for every harmonic `w` of
    /// the chunk (or their sum with `weights`) into `ws.ints`.
    fn component(
        &self,
        md: &ModeSetup,
        (tp, f): (&Template, &[Vec<Complex64>; 2]),
        comp: &TComp,
        (w, weights): (&[f64], Option<&[Complex64]>),
        [gh, gl]: [usize; 2],
        ws: &mut BankWs,
    ) {
        let n_t = self.t.len();
        let nk = w.len();
        let nc = if weights.is_some() { 1 } else { nk };
        let n_lim = self.n_lim;
        let p = comp.tau_pow as usize;
        let [rt_m, ra_m, ph_m] = tp.m;
        // per harmonic: the coefficient and the Horner coefficients of Q_p (highest power
        // first), d/dtau [exp(a tau) Q_p(tau)] = tau^p exp(a tau)
        ws.q.clear();
        ws.coef.clear();
        let mut thresh = 0.0f64;
        for &wk in w {
            let iw = Complex64::new(0.0, wk);
            let ra = ra_m + iw * tp.r[1];
            let q = match q_coefs(ra, p) {
                Some(q) => {
                    thresh = thresh.max(series_below(comp.tau_pow) / ra.norm());
                    q
                }
                None => {
                    thresh = f64::INFINITY;
                    [zero_c(); MAX_POW + 1]
                }
            };
            ws.q.push(q);
            let c = comp.at(wk);
            ws.coef.push(if p == 0 { c * q[0] } else { c });
        }
        if let Some(wt) = weights {
            ws.coef.iter_mut().zip(wt).for_each(|(c, b)| *c *= b);
        }
        let (fh, fl) = (&f[0], &f[1]);
        let gl_unit = ws.g[gl].4;
        let (gh, gl) = (&ws.g[gh].3, &ws.g[gl].3);
        let base = comp.slot * n_t * nc;
        for (ti, &t) in self.t.iter().enumerate() {
            let (lo, hi) = (md.lims[ti * n_lim + tp.lo], md.lims[ti * n_lim + tp.hi]);
            let tp_pow = t.powi(comp.t_pow as i32);
            let cell = &mut ws.ints[base + ti * nc..base + (ti + 1) * nc];
            // the harmonic's cell, or the one sum
            let col = |kk: usize| if nc == 1 { 0 } else { kk };
            let (gh, gl) = (&gh[ti * nk..(ti + 1) * nk], &gl[ti * nk..(ti + 1) * nk]);
            if hi - lo < thresh {
                // near cancellation for some harmonic: each one by the series where it needs it
                for kk in 0..nk {
                    let iw = Complex64::new(0.0, w[kk]);
                    let ra = ra_m + iw * tp.r[1];
                    let v = if p > MAX_POW
                        || ra.norm_sqr() == 0.0
                        || (hi - lo) * ra.norm() < series_below(comp.tau_pow)
                    {
                        let pre = ph_m + iw * tp.r[2] + (rt_m + iw * tp.r[0]) * t;
                        exp_poly_integral(comp.tau_pow, ra, pre, lo, hi)
                    } else {
                        let (eh, el) = (fh[ti] * gh[kk], fl[ti] * gl[kk]);
                        eh * horner(&ws.q[kk], p, hi) - el * horner(&ws.q[kk], p, lo)
                    };
                    let c = if p == 0 && fast_at(&ws.q[kk]) {
                        ws.coef[kk] / ws.q[kk][0]
                    } else {
                        ws.coef[kk]
                    };
                    cell[col(kk)] += v * c * tp_pow;
                }
                continue;
            }
            let (u, v) = (fh[ti] * tp_pow, fl[ti] * tp_pow);
            if nc == 1 {
                // the weighted sum: sum_k coef_k (u gh_k Q_k(hi) - v gl_k Q_k(lo))
                let mut acc = zero_c();
                if p == 0 && gl_unit {
                    let (mut sh, mut sl) = (zero_c(), zero_c());
                    for (g, c) in gh.iter().zip(&ws.coef) {
                        sh += g * c;
                        sl += c;
                    }
                    acc += u * sh - v * sl;
                } else {
                    for kk in 0..nk {
                        let q = &ws.q[kk];
                        let e = u * gh[kk] * horner(q, p, hi) - v * gl[kk] * horner(q, p, lo);
                        acc += e * ws.coef[kk];
                    }
                }
                cell[0] += acc;
            } else if p == 0 && gl_unit {
                for kk in 0..nk {
                    cell[kk] += (u * gh[kk] - v) * ws.coef[kk];
                }
            } else if p == 0 {
                for kk in 0..nk {
                    cell[kk] += (u * gh[kk] - v * gl[kk]) * ws.coef[kk];
                }
            } else {
                for kk in 0..nk {
                    let q = &ws.q[kk];
                    let e = u * gh[kk] * horner(q, p, hi) - v * gl[kk] * horner(q, p, lo);
                    cell[kk] += e * ws.coef[kk];
                }
            }
        }
    }

    /// The part of the outer expressions that reads `r` itself, for every harmonic of the
    /// chunk, by calling them with the unit profiles `cos(w y)` and `sin(w y)`.
    fn outer_reads_road(
        &self,
        md: &ModeSetup,
        w: &[f64],
        weights: Option<&[Complex64]>,
        ws: &mut BankWs,
    ) {
        let n_out = self.n_out;
        let nk = if weights.is_some() { 1 } else { w.len() };
        let (c, ord) = (&md.c, self.order);
        for (kk, &wk) in w.iter().enumerate() {
            let cos = Profile::trusted(vec![wk], vec![1.0], vec![0.0]);
            let sin = Profile::trusted(vec![wk], vec![1.0], vec![std::f64::consts::FRAC_PI_2]);
            let on = |road| ModeContext {
                p: self.p,
                x: self.x,
                j: md.j,
                road,
            };
            let (on_cos, on_sin) = (on(Some(&cos)), on(Some(&sin)));
            for (ti, &t) in self.t.iter().enumerate() {
                if !md.outer_road[ti] {
                    continue;
                }
                self.k.outer(ord, &on_cos, t, c, &ws.zeros, &mut ws.out);
                self.k.outer(ord, &on_sin, t, c, &ws.zeros, &mut ws.out2);
                let b0 = &md.b0[ti * n_out..(ti + 1) * n_out];
                let (col, wt) = match weights {
                    Some(b) => (0, b[kk]),
                    None => (kk, Complex64::new(1.0, 0.0)),
                };
                for (m, b0m) in b0.iter().enumerate() {
                    ws.zc[(ti * n_out + m) * nk + col] +=
                        wt * Complex64::new(ws.out[m] - b0m, ws.out2[m] - b0m);
                }
            }
        }
    }

    /// The index in `cache` of the road part `r` of the chunk's harmonics along limit `slot`
    /// (shared by the modes whose limit is the same), computed if it is new.
    fn road_part(
        &self,
        cache: &mut Vec<RoadPart>,
        mi: usize,
        md: &ModeSetup,
        slot: usize,
        w: &[f64],
        r: [f64; 3],
    ) -> usize {
        let owner = if md.shared[slot] { usize::MAX } else { mi };
        if let Some(i) = cache
            .iter()
            .position(|(o, s, key, _, _)| *o == owner && *s == slot && *key == r)
        {
            return i;
        }
        let nk = w.len();
        let mut vals = vec![zero_c(); self.t.len() * nk];
        for (kk, &wk) in w.iter().enumerate() {
            let iw = Complex64::new(0.0, wk);
            let along = along(
                &self.t,
                self.step,
                self.n_lim,
                md,
                slot,
                [iw * r[0], iw * r[1], iw * r[2]],
            );
            for (ti, v) in along.into_iter().enumerate() {
                vals[ti * nk + kk] = v;
            }
        }
        let unit = vals.iter().all(|v| *v == Complex64::new(1.0, 0.0));
        cache.push((owner, slot, r, vals, unit));
        cache.len() - 1
    }

    /// `sum_k Re(weights[k] Z(w[k]))`, `[ti][output]`: the response to the profile
    /// `sum_k |b_k| cos(w_k y + arg b_k)` for `weights = b`. Chunks in order (in parallel if
    /// `parallel`), so the result does not depend on the number of threads.
    pub(crate) fn superpose(
        &self,
        w: &[f64],
        weights: &[Complex64],
        parallel: bool,
        ws: &mut BankWs,
    ) -> Vec<f64> {
        let n = self.t.len() * self.n_out;
        if self.comb {
            return comb::superpose(self, w, weights, &mut ws.comb);
        }
        if let Some(mf) = &self.matrix {
            // sequentially one chunk: the more harmonics a sum sees, the more rates it merges
            let chunk = if parallel {
                MATRIX_CHUNK
            } else {
                w.len().max(1)
            };
            let n_chunks = w.len().div_ceil(chunk);
            let part = |c: usize, cache: &mut matrix::RoadCache| -> Vec<f64> {
                let ks = c * chunk..((c + 1) * chunk).min(w.len());
                let v = mf.weighted(self, &w[ks.clone()], &weights[ks], cache);
                v.iter().map(|z| z.re).collect()
            };
            let parts = in_chunks(n_chunks, parallel, &mut ws.roads, Vec::new, part);
            return sum_parts(n, parts);
        }
        const CHUNK: usize = SUM_CHUNK;
        let chunk = |c: usize, ws: &mut BankWs| -> Vec<f64> {
            let ks = c * CHUNK..((c + 1) * CHUNK).min(w.len());
            self.chunk(&w[ks.clone()], Some(&weights[ks]), ws);
            ws.zc.iter().map(|z| z.re).collect()
        };
        let n_chunks = w.len().div_ceil(CHUNK);
        sum_parts(n, in_chunks(n_chunks, parallel, ws, BankWs::default, chunk))
    }

    /// Folds `f(state, k, z_k)` over the harmonics `ws` of a profile, `z_k` the response to
    /// `exp(i w_k y)` (`[ti][output]`). The harmonics are split into fixed chunks, each folded in
    /// order from `init()` and the chunk results combined in order by `reduce`, so that the
    /// result does not depend on the number of threads. In parallel (rayon) if `parallel`.
    pub(crate) fn fold<T: Send>(
        &self,
        w: &[f64],
        parallel: bool,
        ws: &mut BankWs,
        init: impl Fn() -> T + Sync,
        f: impl Fn(&mut T, usize, &[Complex64]) + Sync,
        reduce: impl Fn(T, T) -> T,
    ) -> Result<T, ResponseError> {
        let (n_t, n_out) = (self.t.len(), self.n_out);
        if let Some(mf) = &self.matrix {
            let n_chunks = w.len().div_ceil(MATRIX_CHUNK);
            let part = |c: usize| -> T {
                let ks = c * MATRIX_CHUNK..((c + 1) * MATRIX_CHUNK).min(w.len());
                let z = mf.harmonics(self, &w[ks.clone()]);
                let mut acc = init();
                for (k, zk) in ks.zip(&z) {
                    f(&mut acc, k, zk);
                }
                acc
            };
            let parts = in_chunks(n_chunks, parallel, &mut (), || (), |c, _| part(c));
            return Ok(parts.into_iter().reduce(reduce).unwrap_or_else(init));
        }
        let chunk_n = chunk_len(n_t, n_out);
        let chunk = |c: usize, ws: &mut BankWs| -> T {
            let ks = c * chunk_n..((c + 1) * chunk_n).min(w.len());
            let nk = ks.len();
            self.chunk(&w[ks.clone()], None, ws);
            let mut acc = init();
            for (kk, k) in ks.enumerate() {
                ws.z.clear();
                ws.z.extend((0..n_t * n_out).map(|i| ws.zc[i * nk + kk]));
                f(&mut acc, k, &ws.z);
            }
            acc
        };
        let n_chunks = w.len().div_ceil(chunk_n);
        let parts = in_chunks(n_chunks, parallel, ws, BankWs::default, chunk);
        Ok(parts.into_iter().reduce(reduce).unwrap_or_else(init))
    }
}

/// Calls `add(kk, ti, series - closed form)` where the closed form of a component cancels
/// (`|rate_tau| (hi - lo)` below [`series_below`]) for harmonic `w[kk]` at time index `ti`.
fn correct(b: &Bank<'_>, w: &[f64], mut add: impl FnMut(usize, usize, Complex64)) {
    let n_lim = b.n_lim;
    // the smallest positive hi - lo over the grid, by (owner, lo, hi): once for limits that
    // every mode shares
    let mut gaps: Vec<((usize, usize, usize), f64)> = Vec::new();
    for (mi, md) in b.modes.iter().enumerate() {
        for (i, tp) in md.templates.iter().enumerate() {
            let f = md.f.get(i);
            let owner = if md.shared[tp.lo] && md.shared[tp.hi] {
                usize::MAX
            } else {
                mi
            };
            let key = (owner, tp.lo, tp.hi);
            let min_gap = match gaps.iter().find(|(k, _)| *k == key) {
                Some(&(_, g)) => g,
                None => {
                    let g = (0..b.t.len())
                        .map(|ti| md.lims[ti * n_lim + tp.hi] - md.lims[ti * n_lim + tp.lo])
                        .filter(|d| *d > 0.0)
                        .fold(f64::INFINITY, f64::min);
                    gaps.push((key, g));
                    g
                }
            };
            for comp in &tp.comps {
                let p = comp.tau_pow as usize;
                // |ra| min_gap >= series_below(p) everywhere: nothing to correct
                let sb = series_below(comp.tau_pow) / min_gap;
                // |ra|^2 >= re(ra)^2 = re(ra_m)^2 for every harmonic: nothing to test
                let re_m = tp.m[1].re;
                if p <= MAX_POW && re_m * re_m >= sb * sb {
                    continue;
                }
                for (kk, &wk) in w.iter().enumerate() {
                    let iw = Complex64::new(0.0, wk);
                    let ra = tp.m[1] + iw * tp.r[1];
                    if p <= MAX_POW && ra.norm_sqr() >= sb * sb {
                        continue;
                    }
                    let q = q_coefs(ra, p);
                    let thresh = match q {
                        Some(_) => series_below(comp.tau_pow) / ra.norm(),
                        None => f64::INFINITY,
                    };
                    if thresh <= min_gap {
                        continue;
                    }
                    let coef = comp.at(wk);
                    for (ti, &t) in b.t.iter().enumerate() {
                        let (lo, hi) = (md.lims[ti * n_lim + tp.lo], md.lims[ti * n_lim + tp.hi]);
                        let gap = hi - lo;
                        if !(gap > 0.0 && gap < thresh) && q.is_some() {
                            continue;
                        }
                        let rt = tp.m[0] + iw * tp.r[0];
                        let ph = tp.m[2] + iw * tp.r[2];
                        let series = exp_poly_integral(comp.tau_pow, ra, ph + rt * t, lo, hi);
                        let closed = match q {
                            Some(q) => {
                                // the mode parts, built or not (`comb` does not build them)
                                let fm = |side: usize, lim: f64| match f {
                                    Some(f) => f[side][ti],
                                    None => (tp.m[2] + tp.m[0] * t + tp.m[1] * lim).exp(),
                                };
                                let e_hi =
                                    fm(0, hi) * (iw * (tp.r[0] * t + tp.r[1] * hi + tp.r[2])).exp();
                                let e_lo =
                                    fm(1, lo) * (iw * (tp.r[0] * t + tp.r[1] * lo + tp.r[2])).exp();
                                e_hi * horner(&q, p, hi) - e_lo * horner(&q, p, lo)
                            }
                            None => zero_c(),
                        };
                        let a = md.a_row(ti)[comp.slot];
                        let v = (series - closed) * coef * (a * t.powi(comp.t_pow as i32));
                        add(kk, ti, v);
                    }
                }
            }
        }
    }
}

/// `f(c, state)` for the chunks `c = 0..n`, results in chunk order: in parallel (rayon, a state
/// from `init` per job) or sequentially with `state`.
fn in_chunks<T: Send, S>(
    n: usize,
    parallel: bool,
    state: &mut S,
    init: impl Fn() -> S + Sync + Send,
    f: impl Fn(usize, &mut S) -> T + Sync + Send,
) -> Vec<T> {
    if parallel {
        (0..n)
            .into_par_iter()
            .map_init(init, |s, c| f(c, s))
            .collect()
    } else {
        (0..n).map(|c| f(c, state)).collect()
    }
}

/// The elementwise sum of `parts`, in order.
fn sum_parts(n: usize, parts: Vec<Vec<f64>>) -> Vec<f64> {
    let mut out = vec![0.0; n];
    for part in parts {
        out.iter_mut().zip(&part).for_each(|(o, v)| *o += v);
    }
    out
}

/// The `|rate_tau| (hi - lo)` below which the antiderivative of `tau^p exp(rate_tau tau)`
/// loses more than about `1e-12` relative to cancellation (`eps (p+1)! / x^(p+1)`), so that the
/// series is used instead: `((p+1)! 1e-4)^(1/(p+1))`, `1e-4` for `p = 0`, `0.014` for `p = 1`,
/// `0.22` for `p = 3`. (The evaluation of one history uses the stricter `2 + 0.6 p`, which
/// costs nothing there; a bank has hundreds of harmonics near resonance.)
fn series_below(p: u32) -> f64 {
    let n = f64::from(p + 1);
    let fact: f64 = (1..=p + 1).map(f64::from).product();
    (fact * 1e-4).powf(1.0 / n)
}

fn zero_c() -> Complex64 {
    Complex64::new(0.0, 0.0)
}

/// Whether the Horner coefficients were formed (a non-zero `rate_tau`).
fn fast_at(q: &[Complex64; MAX_POW + 1]) -> bool {
    q[0] != zero_c()
}

/// `exp(ph + rt t + ra lim(t))` along limit `slot` of mode `md` at every time `t`, advanced by
/// the recurrences of [`ModeSetup::codes`].
fn along(
    t: &[f64],
    step: Option<f64>,
    n_lim: usize,
    md: &ModeSetup,
    slot: usize,
    [rt, ra, ph]: [Complex64; 3],
) -> Vec<Complex64> {
    let (s0, s1) = match step {
        Some(h) => ((rt * h).exp(), ((rt + ra) * h).exp()),
        None => (zero_c(), zero_c()),
    };
    let codes = &md.codes[slot];
    let mut v = zero_c();
    t.iter()
        .enumerate()
        .map(|(ti, &t)| {
            v = match codes[ti].factor(&[s0, s1]) {
                Some(s) => v * s,
                None => (ph + rt * t + ra * md.lims[ti * n_lim + slot]).exp(),
            };
            v
        })
        .collect()
}

/// The road terms of every integral of an order at one mode, as templates. Unlike the real
/// evaluation, both signs of every trigonometric factor other than the road's are kept (the
/// response to `exp(i w y)` is complex); components of one template that share an integral,
/// derivative order and powers are merged.
fn templates(
    plan: &crate::lower::plan::Plan,
    order: Order,
    c: &[f64],
    slot: &[usize],
) -> Vec<Template> {
    let zero = zero_c();
    let mut out: Vec<Template> = Vec::new();
    for (i, int) in plan.integrals_for(order).iter().enumerate() {
        for term in int.terms.iter() {
            let Some(road) = term.osc.iter().find(|o| matches!(o.kind, OscKind::Road(_))) else {
                continue;
            };
            let OscKind::Road(deriv) = road.kind else {
                unreachable!("found a road factor")
            };
            let r = road.args(c);
            let (mut rt0, mut ra0, mut ph0) = (zero, zero, zero);
            let mut trig = Vec::with_capacity(term.osc.len());
            for o in term.osc.iter() {
                let [a, b, ph] = o.args(c);
                match o.kind {
                    OscKind::Road(_) => {}
                    OscKind::Exp => {
                        rt0 += a;
                        ra0 += b;
                        ph0 += ph;
                    }
                    kind => trig.push((kind, a, b, ph)),
                }
            }
            for mask in 0..1usize << trig.len() {
                let mut coef = Complex64::new(c[term.coef as usize], 0.0);
                let (mut rt, mut ra, mut ph) = (rt0, ra0, ph0);
                for (q, &(kind, a, b, p)) in trig.iter().enumerate() {
                    let s = if mask & (1 << q) == 0 { 1.0 } else { -1.0 };
                    let (factor, [dt, da, dp]) = super::trig_branch(kind, s, a, b, p);
                    rt += dt;
                    ra += da;
                    ph += dp;
                    coef *= factor;
                }
                if coef == zero {
                    continue;
                }
                let key = (slot[i], term.t_pow, term.tau_pow);
                let (lo, hi, m) = (int.lo as usize, int.hi as usize, [rt, ra, ph]);
                let tp = match out
                    .iter_mut()
                    .find(|tp| tp.lo == lo && tp.hi == hi && tp.m == m && tp.r == r)
                {
                    Some(tp) => tp,
                    None => {
                        out.push(Template {
                            lo,
                            hi,
                            m,
                            r,
                            comps: Vec::new(),
                        });
                        out.last_mut().expect("just pushed")
                    }
                };
                let d = usize::from(deriv);
                let at = match tp
                    .comps
                    .iter()
                    .position(|x| (x.slot, x.t_pow, x.tau_pow) == key)
                {
                    Some(at) => at,
                    None => {
                        tp.comps.push(TComp {
                            slot: key.0,
                            coefs: Vec::new(),
                            t_pow: key.1,
                            tau_pow: key.2,
                        });
                        tp.comps.len() - 1
                    }
                };
                let coefs = &mut tp.comps[at].coefs;
                if coefs.len() <= d {
                    coefs.resize(d + 1, zero);
                }
                coefs[d] += coef;
            }
        }
    }
    out
}
