//! The lean paths: the value history of a smooth road (or the smooth part of a rough one) on a
//! uniform grid, Monte Carlo's evaluation ([`value_into`]), and the gradient and Hessian
//! histories of a smooth road whose wanted outputs do not read the time ([`derivs_into`], below).
//!
//! It computes what [`super::expanded_into`] computes, arranged for speed. Per mode the
//! coefficient slots are evaluated once and the outer expressions, which for the value of a
//! generated model do not read the time ([`Kernels::outer_time_free`]), are probed as the linear
//! map of the integrals they are (checked affine at a third point). The grid is cut into runs on
//! which every limit is affine in the time index, so that on a run every component of every mode
//! is `amp exp(rate n)` at each limit (the runs are kept while the limits stay the same, as
//! over Monte Carlo's samples). The terms of all modes are merged by rate (conjugate rates
//! folded together, the value being a real part) and each sum of exponentials is evaluated on
//! the grid by the real two-term recurrence of `Re(amp s^n)`, several terms at once (eight
//! lanes the compiler vectorises, compiled for AVX2 where the CPU has it), restarted every 32
//! steps from a complex anchor advanced by a power of the step computed by squaring. Where a
//! component's closed form cancels (`|rate_tau (hi - lo)| < 1/2`) its value is the series of
//! [`exp_poly_integral`], time by time.
//!
//! The derivative orders ([`derivs_into`]): where every wanted output (those of
//! [`Request::with_wrt`], all of them for a full request) is time-free
//! ([`Kernels::output_time_free`]; for the smooth road, all but the outputs by `L` and `v`), per
//! mode the wanted outputs are probed as their linear map of the integrals (the exact path's
//! `OuterMap`). Outputs whose slopes (every mode's, every integral's) are to rounding a fixed
//! combination of other outputs' are that combination of their sums ([`Deps`]: checked slope
//! by slope, to `64 eps` of each, where the combination does not cancel; for the paper's
//! Hessian by its five random parameters 5 of the 21 outputs are summed, for its gradient 2 of
//! 6); only the others, the direct outputs, are summed over terms and times. A term `t^k tau^p`
//! of an integral is, on a run where a limit is `tau = l_0 + d m` and `t = t_0 + h m` (`m`
//! counted from the run's start), the antiderivative `exp(ra tau) Q_p(tau)` times `t^k`: `sum_i
//! c_i m^i s^m`, `i <= k + p`, its rate `ln s = rt h + ra d` summed oscillator by oscillator
//! ([`OscSteps`]: an oscillator of `t - tau` adds exactly 0 where `d = h`, so the two conjugate
//! components of a mode's forced response get conjugate bits and merge). So every component
//! gives one term per power and limit, carrying the amplitudes of all the wanted outputs (the
//! map's slopes times its coefficient); terms of one piece, power and rate are merged (amplitudes added in the order they came: a mode's as
//! they come, then across modes by a sort of the keys). The
//! terms of one rate, whatever their power, are given one start (the latest of theirs, where the
//! last of their components' series ends: a term from an earlier start keeps the steps before it
//! as a short term of its own), so that each rate's sequence `w_n = s^m` is formed once,
//! [`PBLOCK`] times at a time as a table of the powers `s^j` (formed by doubling; no
//! recurrence accumulates within a block), the block's anchor `s^(PBLOCK b)` carried by the
//! amplitudes, and each output takes `sum_i Re(amp_i anchor s^j m^i)` over the rate's powers
//! whose amplitude for it is not 0 in one pass over the block (a loop vectorised over
//! the times, compiled for AVX2 where the CPU has it, without fused multiply-add; the last,
//! partial block taken as a whole one and its tail dropped, the same operations). Where the
//! closed form cancels (`|ra (hi - lo)| < 1/2 + p/2`) the component's integral is the series
//! of [`exp_poly_integral`], time by time, once per mode, component and time for all the powers
//! the recipes take (the recipes of one mode share their components; where `|ra (hi - lo)| <=
//! 1` by Horner's rule on a table, [`small_exp_poly_integrals`]). The unwanted outputs are
//! 0, as `Request::with_wrt` documents.
//!
//! Nothing depends on the summation order but the last bits: the exact path stays the oracle
//! (`tests` below compare them). Anything the paths do not cover (a non-uniform grid, a road
//! for the derivatives, powers of `t` or `tau` in a value term, a derivative's term with `k + p >
//! 8`, an outer map that reads `t` or is not affine, a non-finite result) returns
//! `None` and the caller takes the exact path. [`crate::evaluate`]'s history on a smooth road
//! is built by [`history`] without zeroing it first: the lean paths write every entry once.

use num_complex::Complex64;

use super::{trig_branch, uniform_step, Request, ResponseError, PROGRESS_EVERY};
use crate::eval::expint::{exp_poly_integral, exp_poly_integrals, small_exp_poly_integrals};
use crate::lower::plan::{Kernels, ModeContext, Order, OscKind, Plan};

/// Steps between two anchors of a recurrence (a power of two).
const BLOCK: usize = 32;

/// Steps between two anchors of the derivative orders' basis (a power of two): no recurrence
/// runs within a block, so a longer one costs no accuracy, and its fixed costs are spread
/// over more times.
const PBLOCK: usize = 64;

/// Terms evaluated together (lanes of the vectorised recurrence).
const LANES: usize = 8;

/// One term of an integral's integrand, as the exact path expands it: the integral, its limit
/// slots, the coefficient slot and the oscillators `osc[osc0..osc1]`.
#[derive(Clone, Copy, Debug)]
struct Recipe {
    integral: usize,
    lo: usize,
    hi: usize,
    coef: usize,
    osc0: usize,
    osc1: usize,
    /// The term's powers of `t` and `tau` (both 0 in the value's recipes).
    t_pow: u32,
    tau_pow: u32,
}

/// `Re(amp exp(rate n))` on `[n0, n1)`, `n` counted from `n0`.
#[derive(Clone, Copy, Debug)]
struct Term {
    n0: usize,
    n1: usize,
    rate: Complex64,
    amp: Complex64,
}

/// The lean path's buffers, kept in the [`super::Workspace`] (so Monte Carlo's samples allocate
/// nothing).
#[derive(Clone, Debug, Default)]
pub(crate) struct LeanWs {
    recipes: Vec<Recipe>,
    /// `(kind, [rate_t, rate_tau, phase] slots)` of the recipes' oscillators.
    osc: Vec<(OscKind, [usize; 3])>,
    t: Vec<f64>,
    /// Limit slots, `[mode][time][slot]` (one mode when they are the same for every mode).
    lims: Vec<f64>,
    c: Vec<f64>,
    ints: Vec<f64>,
    out: Vec<f64>,
    /// Runs `[n0, n1)` on which every limit is affine in the time index.
    runs: Vec<(usize, usize)>,
    /// The limits and the step the runs were found for.
    runs_lims: Vec<f64>,
    runs_h: f64,
    terms: Vec<Term>,
    acc: Vec<f64>,
    /// The recurrence's lanes.
    lanes: Vec<Lanes>,
    /// The derivative orders: the wanted outputs' linear map of the integrals at one mode.
    map: super::OuterMap,
    /// Their slopes by mode and integral, `[mode][integral][wanted output]`.
    slopes: Vec<f64>,
    /// Their offsets summed over the modes.
    base: Vec<f64>,
    /// Their terms and the terms' amplitudes `[term][direct output]`.
    pterms: Vec<PTerm>,
    amps: Vec<Complex64>,
    /// The slopes of the outputs summed directly, `[mode][integral][direct output]`.
    dslopes: Vec<f64>,
    /// The shared basis's buffers.
    basis: BasisWs,
    /// The wanted outputs split into those summed directly and their combinations.
    deps: Deps,
    /// The derivative orders' series values at one mode.
    series: SeriesCache,
    merge: MergeWs,
    /// The outputs of the row a restricted request does not want.
    unwanted: Vec<usize>,
}

impl LeanWs {
    /// The uniform grid's times into `t`, `order`'s limit slots at every time into `lims`
    /// (`stride` apart; one mode's when the kernels say they do not depend on the mode, the
    /// returned `true`), and the runs on which every limit is affine in the time index. The
    /// runs depend on the limits alone: they are kept while those stay the same (as they do
    /// over Monte Carlo's samples when no random parameter moves a limit).
    fn grid(
        &mut self,
        k: &dyn Kernels,
        req: &Request<'_>,
        order: Order,
        stride: usize,
        h: f64,
    ) -> bool {
        let n_t = req.times.len();
        self.t.clear();
        self.t
            .extend((0..n_t).map(|ti| req.times[0] + ti as f64 * h));
        let mode_free = k.limits_mode_free();
        let n_lim_modes = if mode_free { 1 } else { req.modes as usize };
        self.lims.resize(n_lim_modes * n_t * stride, 0.0);
        for (mi, lims) in self.lims.chunks_exact_mut(n_t * stride).enumerate() {
            let m = req.mode(mi as f64 + 1.0, None);
            for (l, &t) in lims.chunks_exact_mut(stride).zip(&self.t) {
                k.limits(order, &m, t, l);
            }
        }
        if self.runs_lims != self.lims || self.runs_h != h {
            affine_runs(&self.lims, n_t, stride, h, &mut self.runs);
            self.runs_lims.clone_from(&self.lims);
            self.runs_h = h;
        }
        mode_free
    }
}

/// The value history of `req` (order 0, no road) into `data`, or `None` where the lean path
/// does not apply (then nothing is reported and the caller takes the exact path).
pub(super) fn value_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    ws: &mut LeanWs,
    data: &mut [f64],
) -> Option<Result<(), ResponseError>> {
    let base = value_sums(k, req, ws)?;
    // a non-finite value: the exact path finds it and says where
    write_values(ws, base, data, |d, v| *d = v).then_some(Ok(()))
}

/// The value history's sums into `ws.acc` (`ws.t.len()` of them) and their common base, or
/// `None` where the lean value path does not apply.
fn value_sums(k: &dyn Kernels, req: &Request<'_>, ws: &mut LeanWs) -> Option<f64> {
    let plan = k.plan();
    if req.order != Order::Value || req.road.is_some() || !k.outer_time_free(Order::Value) {
        return None;
    }
    let h = uniform_step(req.times)?;
    // the terms (those with a road oscillator vanish on a smooth road)
    recipes(plan, Order::Value, 0, ws)?;
    let n_t = req.times.len();
    let n_int = plan.n_integrals[0];
    let stride = plan.n_limits[0].max(1);
    let mode_free = ws.grid(k, req, Order::Value, stride, h);
    ws.c.resize(plan.n_coefs[0].max(1), 0.0);
    ws.ints.resize(n_int.max(1), 0.0);
    ws.out.resize(1, 0.0);
    ws.terms.clear();
    ws.acc.clear();
    ws.acc.resize(n_t, 0.0);
    let mut base = 0.0;
    for mode in 1..=req.modes {
        let m = req.mode(f64::from(mode), None);
        k.coefficients(Order::Value, &m, &mut ws.c);
        let map = outer_map(k, &m, ws.t[0], &ws.c, &mut ws.ints, &mut ws.out)?;
        base += map.0;
        let mi = if mode_free { 0 } else { mode as usize - 1 };
        let lims = &ws.lims[mi * n_t * stride..(mi + 1) * n_t * stride];
        for r in &ws.recipes {
            let a = map.1[r.integral];
            each_component::<false>(r, &ws.osc, &ws.c, |coef, rt, ra, ph, _| {
                let comp = Comp {
                    coef,
                    rt,
                    ra,
                    ph,
                    steps: None,
                    a,
                    lo: r.lo,
                    hi: r.hi,
                    thr: SERIES_BELOW,
                };
                comp.add(&ws.t, lims, stride, h, &ws.runs, &mut ws.terms, &mut ws.acc);
            });
        }
        if let Some(report) = req.progress {
            if mode % PROGRESS_EVERY == 0 || mode == req.modes {
                report(mode as usize, req.modes as usize);
            }
        }
    }
    merge(&mut ws.terms);
    sum_terms(&ws.terms, &mut ws.lanes, &mut ws.acc);
    Some(base)
}

/// The value at every time (`data`, as many entries as the times) from the sums
/// [`value_sums`] left in `ws`, each entry by `set` once. `true` where every value is finite.
fn write_values<T>(ws: &LeanWs, base: f64, data: &mut [T], set: impl Fn(&mut T, f64)) -> bool {
    assert_eq!(data.len(), ws.acc.len(), "a value at every time");
    let mut finite = true;
    for (d, a) in data.iter_mut().zip(&ws.acc) {
        let v = base + a;
        finite &= v.is_finite();
        set(d, v);
    }
    finite
}

/// The most coefficients of a component's polynomial in the time index (`t^k tau^p`: `k + p +
/// 1`); more fall back to the exact path.
const MAX_POLY: usize = 9;

/// Where a component with `tau^p` takes the series: `|rate_tau (hi - lo)| < 1/2 + p/2`. The
/// antiderivative `[exp(ra tau) Q_p(tau)]` cancels by about `p! (p + 1) / |z|^(p + 1)` (`z = ra
/// (hi - lo)`, the lower limit at 0), at most 3 at this switch; the exact path switches at `2 +
/// 0.6 p`.
fn series_below(p: u32) -> f64 {
    SERIES_BELOW + 0.5 * f64::from(p)
}

/// `Re(amps[s] (n - origin)^pow exp(rate (n - n0)))` on `[n0, n1)` for each wanted output `s`:
/// a term of the derivative orders, its amplitudes at `amps` in [`LeanWs::amps`].
#[derive(Clone, Copy, Debug)]
struct PTerm {
    n0: usize,
    n1: usize,
    origin: usize,
    pow: u32,
    rate: Complex64,
    amps: usize,
}

/// The gradient or Hessian history of `req` (no road) into `data`, in the full row layout
/// (the outputs not wanted 0), or `None` where the lean path does not apply: every wanted output
/// ([`Request::with_wrt`], all of them for a full request) must be time-free
/// ([`Kernels::output_time_free`]) and an affine map of the integrals at each mode, the grid
/// uniform and the result finite.
pub(super) fn derivs_into(
    k: &dyn Kernels,
    req: &Request<'_>,
    ws: &mut LeanWs,
    data: &mut [f64],
) -> Option<Result<(), ResponseError>> {
    derivs_sums(k, req, ws)?;
    let n_out = k.plan().n_outputs(req.order);
    // a non-finite value: the exact path finds it and says where
    write_rows(ws, n_out, data, |d, v| *d = v).then_some(Ok(()))
}

/// What [`history`] gives.
pub(super) enum Lean {
    /// The lean path does not apply (nothing was computed into a history).
    Declined,
    /// The history, every entry written; `true` where every entry is finite.
    Written(Vec<f64>, bool),
}

/// [`value_into`] or [`derivs_into`] (by `req.order`) into a new history
/// (`req.times.len() * n_outputs` entries) built without zeroing it first: the lean paths
/// write every entry once.
pub(super) fn history(k: &dyn Kernels, req: &Request<'_>, ws: &mut LeanWs) -> Lean {
    if req.order == Order::Value {
        value_history(k, req, ws)
    } else {
        derivs_history(k, req, ws)
    }
}

/// `n` slots for a new history, poisoned with NaN in a debug build so that a slot left
/// unwritten shows (the tests compare every entry).
fn slots(n: usize) -> Vec<f64> {
    let mut data: Vec<f64> = Vec::with_capacity(n);
    if cfg!(debug_assertions) {
        data.spare_capacity_mut()[..n].iter_mut().for_each(|d| {
            d.write(f64::NAN);
        });
    }
    data
}

/// [`history`] of the value.
fn value_history(k: &dyn Kernels, req: &Request<'_>, ws: &mut LeanWs) -> Lean {
    let Some(base) = value_sums(k, req, ws) else {
        return Lean::Declined;
    };
    let n = req.times.len();
    let mut data = slots(n);
    let finite = write_values(ws, base, &mut data.spare_capacity_mut()[..n], |d, v| {
        d.write(v);
    });
    // SAFETY: `write_values` writes every one of the first `n` slots: one per time, `n` of
    // them (asserted there)
    unsafe { data.set_len(n) };
    Lean::Written(data, finite)
}

/// [`history`] of the derivatives.
fn derivs_history(k: &dyn Kernels, req: &Request<'_>, ws: &mut LeanWs) -> Lean {
    if derivs_sums(k, req, ws).is_none() {
        return Lean::Declined;
    }
    let n_out = k.plan().n_outputs(req.order);
    let n = req.times.len() * n_out;
    let mut data = slots(n);
    let finite = write_rows(ws, n_out, &mut data.spare_capacity_mut()[..n], |d, v| {
        d.write(v);
    });
    // SAFETY: `write_rows` writes every one of the first `n` slots: its rows are
    // `chunks_exact_mut(n_out)` of them, `n / n_out = req.times.len()` rows (asserted there),
    // each zipped with a column of `req.times.len()` entries (asserted), and in each row every
    // output `o < n_out` is either wanted (in `sel`, increasing, every entry below `n_out`)
    // and written from its column, or not and written 0.
    unsafe { data.set_len(n) };
    Lean::Written(data, finite)
}

/// The sums of [`derivs_into`] into `ws` (`ws.acc`, `ws.base`, `ws.deps`, `ws.map.sel`), or
/// `None` where the lean path does not apply.
fn derivs_sums(k: &dyn Kernels, req: &Request<'_>, ws: &mut LeanWs) -> Option<()> {
    let plan = k.plan();
    let order = req.order;
    if order == Order::Value || req.road.is_some() {
        return None;
    }
    let h = uniform_step(req.times)?;
    let n_out = plan.n_outputs(order);
    match req.wrt {
        Some(w) => super::wrt_outputs(plan.n_params(), order, w, &mut ws.map.sel),
        None => {
            ws.map.sel.clear();
            ws.map.sel.extend(0..n_out);
        }
    }
    if !ws.map.sel.iter().all(|&o| k.output_time_free(o)) {
        return None;
    }
    let n_sel = ws.map.sel.len();
    recipes(plan, order, MAX_POLY as u32 - 1, ws)?;
    let n_pow = ws
        .recipes
        .iter()
        .map(|r| r.tau_pow as usize + 1)
        .max()
        .unwrap_or(1);
    let n_t = req.times.len();
    let n_int = plan.n_integrals[order.index()];
    // the stride of the longest order's slots, as the exact path (`limits` writes in place)
    let stride = plan.n_limits[2].max(plan.n_limits[order.index()]).max(1);
    let mode_free = ws.grid(k, req, order, stride, h);
    let n_c = plan.n_coefs[2].max(1);
    let n_modes = req.modes as usize;
    ws.c.resize(n_modes * n_c, 0.0);
    ws.out.resize(n_out.max(1), 0.0);
    // every mode's coefficient slots, and its slopes `[mode][integral][wanted output]`
    ws.slopes.clear();
    ws.slopes.resize(n_modes * n_int * n_sel, 0.0);
    ws.base.clear();
    ws.base.resize(n_sel, 0.0);
    for mode in 1..=req.modes {
        let m = req.mode(f64::from(mode), None);
        let c = &mut ws.c[(mode as usize - 1) * n_c..mode as usize * n_c];
        k.coefficients(order, &m, c);
        if !ws.map.probe(k, order, &m, ws.t[0], c, n_int, &mut ws.out) {
            return None;
        }
        let row0 = (mode as usize - 1) * n_int;
        for r in &ws.map.rows {
            let s = ws.map.sel.binary_search(&r.out).ok()?;
            ws.base[s] += r.b;
            for &(i, a) in &ws.map.entries[r.e0..r.e1] {
                ws.slopes[(row0 + i) * n_sel + s] = a;
            }
        }
    }
    // the outputs summed directly, the others their combinations; the direct ones' slopes
    ws.deps.split(n_modes * n_int, &ws.slopes, n_sel);
    let nd = ws.deps.direct.len();
    ws.dslopes.clear();
    ws.dslopes.extend(
        ws.slopes
            .chunks_exact(n_sel.max(1))
            .flat_map(|row| ws.deps.direct.iter().map(|&s| row[s])),
    );
    ws.pterms.clear();
    ws.amps.clear();
    ws.acc.clear();
    ws.acc.resize(nd * n_t, 0.0);
    for mode in 1..=req.modes {
        let c = &ws.c[(mode as usize - 1) * n_c..mode as usize * n_c];
        let row0 = (mode as usize - 1) * n_int;
        let mi = if mode_free { 0 } else { mode as usize - 1 };
        let lims = &ws.lims[mi * n_t * stride..(mi + 1) * n_t * stride];
        ws.series.reset(n_pow, n_t);
        let from = ws.pterms.len();
        for r in &ws.recipes {
            let row = row0 + r.integral;
            let slopes = &ws.dslopes[row * nd..(row + 1) * nd];
            if slopes.iter().all(|&a| a == 0.0) {
                continue;
            }
            each_component::<true>(r, &ws.osc, c, |coef, rt, ra, ph, steps| {
                let comp = Comp {
                    coef,
                    rt,
                    ra,
                    ph,
                    steps: Some(*steps),
                    a: 1.0,
                    lo: r.lo,
                    hi: r.hi,
                    thr: series_below(r.tau_pow),
                };
                let sink = Sink {
                    pterms: &mut ws.pterms,
                    amps: &mut ws.amps,
                    from,
                    acc: &mut ws.acc,
                    series: &mut ws.series,
                };
                comp.add_poly(
                    (r.t_pow, r.tau_pow),
                    slopes,
                    (&ws.t, lims, stride, h),
                    &ws.runs,
                    sink,
                );
            });
        }
        if mode == 1 {
            // as many terms for each mode
            let n = ws.pterms.len() * (n_modes - 1);
            ws.pterms.reserve(n);
            ws.amps.reserve(n * nd);
        }
        if let Some(report) = req.progress {
            if mode % PROGRESS_EVERY == 0 || mode == req.modes {
                report(mode as usize, req.modes as usize);
            }
        }
    }
    merge_poly(&mut ws.pterms, &mut ws.amps, nd, &mut ws.merge);
    if nd > 0 {
        sum_pterms(&ws.pterms, &ws.amps, nd, &mut ws.basis, &mut ws.acc);
    }
    Some(())
}

/// The rows of the history (`n_out` entries each, `data.len() / n_out` rows, as many as the
/// times) from the sums [`derivs_sums`] left in `ws`, each entry by `set` once: the outputs
/// not wanted 0, each wanted one from its column. `true` where every entry is finite.
fn write_rows<T>(ws: &mut LeanWs, n_out: usize, data: &mut [T], set: impl Fn(&mut T, f64)) -> bool {
    let n_t = ws.t.len();
    assert_eq!(data.len(), n_t * n_out, "a row at every time");
    // the outputs not wanted (`sel` is increasing) 0, then each wanted output's column into
    // its place in the rows
    ws.unwanted.clear();
    let mut next = ws.map.sel.iter().peekable();
    for o in 0..n_out {
        if next.next_if(|&&w| w == o).is_none() {
            ws.unwanted.push(o);
        }
    }
    if !ws.unwanted.is_empty() {
        for row in data.chunks_exact_mut(n_out) {
            for &o in &ws.unwanted {
                set(&mut row[o], 0.0);
            }
        }
    }
    let mut finite = true;
    for (s, &o) in ws.map.sel.iter().enumerate() {
        ws.deps.output(s, &ws.acc, n_t, &mut ws.basis.mp);
        assert_eq!(ws.basis.mp.len(), n_t, "a column at every time");
        let b = ws.base[s];
        for (row, x) in data.chunks_exact_mut(n_out).zip(&ws.basis.mp) {
            let v = b + x;
            finite &= v.is_finite();
            set(&mut row[o], v);
        }
    }
    finite
}

/// Where [`Comp::add_poly`] puts its terms (their amplitudes in `amps`; a term equal to one of
/// this mode's, those from `from`, adds its amplitudes to that one's) and its series values
/// (`acc[s * n_t + ti]`), and the series values it has computed at this mode.
struct Sink<'a> {
    pterms: &'a mut Vec<PTerm>,
    amps: &'a mut Vec<Complex64>,
    from: usize,
    acc: &'a mut [f64],
    series: &'a mut SeriesCache,
}

impl Sink<'_> {
    /// Term `t` with the amplitudes `base * slopes[s]`: added to an equal term of this mode
    /// (the same range, origin, power and rate), otherwise a new one.
    fn add(&mut self, t: PTerm, base: Complex64, slopes: &[f64]) {
        let same = |u: &&PTerm| {
            (u.n0, u.n1, u.origin, u.pow) == (t.n0, t.n1, t.origin, t.pow)
                && u.rate.re.to_bits() == t.rate.re.to_bits()
                && u.rate.im.to_bits() == t.rate.im.to_bits()
        };
        match self.pterms[self.from..].iter().find(same) {
            Some(u) => {
                let dst = &mut self.amps[u.amps..u.amps + slopes.len()];
                for (d, &a) in dst.iter_mut().zip(slopes) {
                    *d += base * a;
                }
            }
            None => {
                self.pterms.push(PTerm {
                    amps: self.amps.len(),
                    ..t
                });
                self.amps.extend(slopes.iter().map(|&a| base * a));
            }
        }
    }
}

/// The series integrals `int_lo^hi tau^p exp(pre + ra tau) dtau` of one mode by component
/// (its rates, phase and limit slots: the integrals of one mode share their oscillators, so
/// their recipes share components and differ in coefficient and powers), at each time once
/// for every power `p < np` ([`small_exp_poly_integrals`] where `|ra (hi - lo)| <= 1`,
/// otherwise [`exp_poly_integrals`]; the series' `G_k` and exponential formed once).
#[derive(Clone, Debug, Default)]
pub(crate) struct SeriesCache {
    /// `(ra, rt, ph)` bits and the limit slots.
    keys: Vec<([u64; 6], usize, usize)>,
    /// `[key][time]`: `(generation, i)`, the values at `vals[i * np..]` where the generation
    /// is this mode's (so that a new mode forgets them without rewriting the slots).
    slot: Vec<(u32, u32)>,
    gen: u32,
    vals: Vec<Complex64>,
    np: usize,
    n_t: usize,
}

impl SeriesCache {
    /// Forgets the values (a new mode), `np` powers at `n_t` times.
    fn reset(&mut self, np: usize, n_t: usize) {
        self.keys.clear();
        self.vals.clear();
        self.np = np;
        if n_t != self.n_t {
            self.slot.clear();
            self.n_t = n_t;
        }
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            self.slot.fill((0, 0));
            self.gen = 1;
        }
    }

    /// The key of `c`'s component.
    fn key(&mut self, c: &Comp) -> usize {
        let bits = [
            c.ra.re.to_bits(),
            c.ra.im.to_bits(),
            c.rt.re.to_bits(),
            c.rt.im.to_bits(),
            c.ph.re.to_bits(),
            c.ph.im.to_bits(),
        ];
        let key = (bits, c.lo, c.hi);
        if let Some(k) = self.keys.iter().position(|x| *x == key) {
            return k;
        }
        self.keys.push(key);
        let n = self.keys.len() * self.n_t;
        if self.slot.len() < n {
            self.slot.resize(n, (0, 0));
        }
        self.keys.len() - 1
    }

    /// `int_lo^hi tau^p exp(pre + c.ra tau) dtau` at time `ti` (`pre = c.ph + c.rt t`).
    #[allow(clippy::too_many_arguments)]
    fn get(
        &mut self,
        key: usize,
        ti: usize,
        c: &Comp,
        pre: Complex64,
        lo: f64,
        hi: f64,
        p: u32,
    ) -> Complex64 {
        let np = self.np;
        let e = &mut self.slot[key * self.n_t + ti];
        if e.0 != self.gen {
            let v0 = self.vals.len();
            *e = (self.gen, (v0 / np) as u32);
            self.vals.resize(v0 + np, Complex64::new(0.0, 0.0));
            let out = &mut self.vals[v0..];
            if !small_exp_poly_integrals(c.ra, pre, lo, hi, out) {
                exp_poly_integrals(c.ra, pre, lo, hi, out);
            }
        }
        self.vals[e.1 as usize * np + p as usize]
    }
}

/// `(t + h m)^k` (`k < MAX_POLY`) as the coefficients of `m^0, m^1, ...`.
fn binomial_poly(t: f64, h: f64, k: usize, out: &mut [f64; MAX_POLY]) {
    *out = [0.0; MAX_POLY];
    out[0] = 1.0;
    for deg in 0..k {
        // times (t + h m)
        for i in (0..=deg + 1).rev() {
            let lower = if i > 0 { out[i - 1] * h } else { 0.0 };
            out[i] = out[i] * t + lower;
        }
    }
}

impl Comp {
    /// The derivative orders' [`Comp::add`]: `Re(coef t^k int_lo^hi tau^p exp(ph + rt t + ra
    /// tau) dtau)`, times `slopes[s]` for each wanted output `s`. On a run from `n0`, with `t =
    /// t_n0 + h m`, `tau = l_n0 + d m` at a limit (`m = n - n0`), the antiderivative `exp(ra tau)
    /// Q_p(tau)` times `t^k` is `sum_i c_i m^i s^m`: one term per power `i` and limit, with
    /// the amplitudes of all the outputs. Where the closed form would cancel, the series time by
    /// time into `acc`.
    fn add_poly(
        &self,
        (t_pow, tau_pow): (u32, u32),
        slopes: &[f64],
        (t, lims, stride, h): (&[f64], &[f64], usize, f64),
        runs: &[(usize, usize)],
        mut sink: Sink<'_>,
    ) {
        let n_t = t.len();
        let lim = |n: usize, s: usize| lims[n * stride + s];
        let closed = self.ra.norm_sqr() != 0.0;
        let (kp, pp) = (t_pow as usize, tau_pow as usize);
        let zero = Complex64::new(0.0, 0.0);
        // Q_p(tau) = sum_j q_j tau^j: q_p = 1/ra, q_(j-1) = -j q_j / ra
        let mut q = [zero; MAX_POLY];
        if closed {
            let w = self.ra.inv();
            q[pp] = w;
            for j in (1..=pp).rev() {
                q[j - 1] = -q[j] * w * j as f64;
            }
        }
        for &(n0, n1) in runs {
            let mut tp = [0.0; MAX_POLY];
            binomial_poly(t[n0], h, kp, &mut tp);
            let mut n = n0;
            while n < n1 {
                let series = !closed || self.by_series(lim(n, self.lo), lim(n, self.hi));
                let end = self.switch(n, n1, series, &lim);
                if series {
                    let key = sink.series.key(self);
                    for (ti, &tt) in t.iter().enumerate().take(end).skip(n) {
                        let (lo, hi) = (lim(ti, self.lo), lim(ti, self.hi));
                        if lo == hi {
                            continue;
                        }
                        let pre = self.ph + self.rt * tt;
                        let v = sink.series.get(key, ti, self, pre, lo, hi, tau_pow);
                        let mut re = self.coef.re * v.re - self.coef.im * v.im;
                        for _ in 0..kp {
                            re *= tt;
                        }
                        for (s, &a) in slopes.iter().enumerate() {
                            if a != 0.0 {
                                sink.acc[s * n_t + ti] += a * re;
                            }
                        }
                    }
                } else {
                    for (slot, sign) in [(self.hi, 1.0), (self.lo, -1.0)] {
                        let l0 = lim(n0, slot);
                        let d = if n1 > n0 + 1 {
                            lim(n0 + 1, slot) - lim(n0, slot)
                        } else {
                            0.0
                        };
                        // Q_p(l0 + d m) in powers of m: sum_j q_j sum_i C(j, i) l0^(j-i) d^i m^i
                        let mut qm = [zero; MAX_POLY];
                        for (j, &qj) in q.iter().enumerate().take(pp + 1) {
                            let mut lp = [0.0; MAX_POLY];
                            binomial_poly(l0, d, j, &mut lp);
                            for i in 0..=j {
                                qm[i] += qj * lp[i];
                            }
                        }
                        // times (t_n0 + h m)^k
                        let mut poly = [zero; MAX_POLY];
                        for (i, &a) in tp.iter().enumerate().take(kp + 1) {
                            for (j, &b) in qm.iter().enumerate().take(pp + 1) {
                                poly[i + j] += b * a;
                            }
                        }
                        let e0 = (self.ph + self.rt * t[n] + self.ra * lim(n, slot)).exp();
                        let mut amp0 = self.coef * e0 * sign;
                        let mut rate = self
                            .steps
                            .and_then(|st| st.step(h, d))
                            .unwrap_or(self.rt * h + self.ra * d);
                        // Re(amp z^n) = Re(conj(amp) conj(z)^n): one of each conjugate pair
                        let conj = rate.im < 0.0;
                        if conj {
                            rate = rate.conj();
                            amp0 = amp0.conj();
                        }
                        for (i, &c) in poly.iter().enumerate().take(kp + pp + 1) {
                            if c == zero {
                                continue;
                            }
                            let c = if conj { c.conj() } else { c };
                            let term = PTerm {
                                n0: n,
                                n1: end,
                                origin: n0,
                                pow: i as u32,
                                rate,
                                amps: 0,
                            };
                            sink.add(term, amp0 * c, slopes);
                        }
                    }
                }
                n = end;
            }
        }
    }
}

/// The key of [`merge_poly`]: `(n1, origin, n0)` packed (32 bits each; no grid has `2^32`
/// times), the rate's bits and the power.
type PKey = (u128, u128, u32);

/// The key of a term's rate group in [`merge_poly`]: `(n1, origin)` packed and the rate's bits.
type RKey = (u128, u128);

/// [`merge`] for the derivative orders' terms (each mode's equal ones merged already, by
/// [`Sink::add`]). The terms of one run end and rate (any power) are first given one start, the
/// latest of theirs `n0'`: a term from an earlier `n0` becomes the short term on `[n0, n0')`
/// and the rest, from `n0'` with its amplitudes times `exp(rate (n0' - n0))` (so that the terms
/// of a rate, which start where their components' series end, share one basis in
/// [`sum_pterms`]). Then the terms are sorted by key (the same `(n1, origin, n0)`, rate and
/// power) and the order they came, equal ones merged (their amplitudes added in that order),
/// in the key's order: the terms of one `(n1, origin)` together, within them those of one
/// start and rate (a rate group), powers increasing. The amplitudes are `amps[term][output]`
/// (`n_sel` a term, the terms' `amps` renumbered). `scratch` holds the buffers.
fn merge_poly(
    terms: &mut Vec<PTerm>,
    amps: &mut Vec<Complex64>,
    n_sel: usize,
    scratch: &mut MergeWs,
) {
    let bits = |t: &PTerm| u128::from(t.rate.re.to_bits()) << 64 | u128::from(t.rate.im.to_bits());
    let rkey = |t: &PTerm| -> RKey { ((t.n1 as u128) << 64 | (t.origin as u128) << 32, bits(t)) };
    let key = |t: &PTerm| -> PKey {
        let g = (t.n1 as u128) << 64 | (t.origin as u128) << 32 | t.n0 as u128;
        (g, bits(t), t.pow)
    };
    // the latest start of each rate group (the terms sorted by group); the buffers sized at
    // once (a fresh workspace grows them without reallocating)
    let n = terms.len();
    scratch.groups.clear();
    scratch.groups.reserve(n);
    scratch.items.clear();
    scratch.items.reserve(2 * n);
    scratch.order.clear();
    scratch.order.reserve(2 * n);
    scratch.terms.clear();
    scratch.terms.reserve(n);
    scratch.amps.clear();
    scratch.amps.reserve(n * n_sel);
    scratch
        .groups
        .extend(terms.iter().enumerate().map(|(i, t)| (rkey(t), t.n0, i)));
    scratch.groups.sort_unstable();
    scratch.start.clear();
    scratch.start.resize(terms.len(), 0);
    for g in scratch.groups.chunk_by(|x, y| x.0 == y.0) {
        let n0 = g[g.len() - 1].1;
        g.iter().for_each(|x| scratch.start[x.2] = n0);
    }
    // the terms from their group's start (and the short ones before it), in the order they
    // came (`(term, its amplitudes' factor)`), then sorted by key and that order
    scratch.items.clear();
    for (i, t) in terms.iter().enumerate() {
        let n0 = scratch.start[i];
        if t.n0 < n0 {
            scratch.items.push((PTerm { n1: n0, ..*t }, None));
            let shift = (t.rate * (n0 - t.n0) as f64).exp();
            scratch.items.push((PTerm { n0, ..*t }, Some(shift)));
        } else {
            scratch.items.push((*t, None));
        }
    }
    scratch.order.clear();
    scratch.order.extend(
        scratch
            .items
            .iter()
            .enumerate()
            .map(|(i, x)| (key(&x.0), i)),
    );
    scratch.order.sort_unstable();
    scratch.terms.clear();
    scratch.amps.clear();
    let mut last = None;
    for &(k, i) in &scratch.order {
        let (t, f) = scratch.items[i];
        let src = &amps[t.amps..t.amps + n_sel];
        let f = |a: Complex64| f.map_or(a, |f| a * f);
        if last == Some(k) {
            let at = scratch.amps.len() - n_sel;
            for (d, &a) in scratch.amps[at..].iter_mut().zip(src) {
                *d += f(a);
            }
        } else {
            scratch.terms.push(PTerm {
                amps: scratch.amps.len(),
                ..t
            });
            scratch.amps.extend(src.iter().map(|&a| f(a)));
            last = Some(k);
        }
    }
    std::mem::swap(terms, &mut scratch.terms);
    std::mem::swap(amps, &mut scratch.amps);
}

/// The buffers of [`merge_poly`].
#[derive(Clone, Debug, Default)]
pub(crate) struct MergeWs {
    /// `(rate group, n0, term)`.
    groups: Vec<(RKey, usize, usize)>,
    /// Each term's group's start.
    start: Vec<usize>,
    /// The terms from their group's start and the short ones before, with their amplitudes'
    /// factor.
    items: Vec<(PTerm, Option<Complex64>)>,
    /// `(key, item)`, sorted.
    order: Vec<(PKey, usize)>,
    terms: Vec<PTerm>,
    amps: Vec<Complex64>,
}

/// An output counts as a combination of the outputs summed directly where each of its slopes
/// (by mode and integral) is the combination's to `DEP_TOL` of itself, plus [`DEP_FLOOR`] of
/// the output's largest (see [`Deps::split`]).
const DEP_TOL: f64 = 64.0 * f64::EPSILON;

/// The combination's parts, `sum_k |v_k a_k|`, may be at most this many times the slope (plus
/// the floor): where they cancel more, the output is summed directly.
const DEP_PARTS: f64 = 16.0;

/// The floor of [`DEP_TOL`]'s test, relative to an output's largest slope (`2^-20`).
const DEP_FLOOR: f64 = 1.0 / 1_048_576.0;

/// The most outputs the combinations are made of.
const MAX_BASIS: usize = 16;

/// How a wanted output's sum over the integrals is formed: directly (the `k`-th of
/// [`Deps::direct`]), or as the combination `sum v acc_direct[k]` of `coefs[c0..c1]` (`(k,
/// v)`; none: 0).
#[derive(Clone, Copy, Debug)]
enum Dep {
    Direct(usize),
    Comb(usize, usize),
}

/// The wanted outputs whose slopes (the outer map's, every mode's) are, to rounding, fixed
/// linear combinations of those of others: the derivative orders' outputs often are (for the
/// paper's model every derivative of `W = P / rho H(E I / rho)` by `I`, `E`, `rho`, `m_s` and
/// `m_u` is a fixed combination of `H`, `H'` and `H''`: of the Hessian's 21 wanted outputs, 5
/// are summed). Only the direct ones are summed over the terms and the times; each other one
/// is its combination of their sums, which differs from its own sum by about `(DEP_TOL +
/// DEP_PARTS eps) sum |slope| |integral|`, the form (and a few times the size) of the direct
/// sum's own rounding.
#[derive(Clone, Debug, Default)]
pub(crate) struct Deps {
    /// The outputs summed directly, in increasing order.
    direct: Vec<usize>,
    /// Each wanted output's way.
    of: Vec<Dep>,
    coefs: Vec<(usize, f64)>,
    /// The orthonormal basis (`[basis][row]`) of the first independent direct outputs, the
    /// direct outputs they are (`qk`) and the triangle `r` (`[row][MAX_BASIS]`) with `direct
    /// columns = q r`.
    q: Vec<f64>,
    qk: Vec<usize>,
    r: Vec<f64>,
    res: Vec<f64>,
    v: Vec<(usize, f64)>,
}

impl Deps {
    /// Splits the `n_sel` outputs of the slopes `a` (`[row][output]`, `n_rows` rows), one
    /// output after the other. One whose slopes are a combination `v` of the direct outputs'
    /// so far (least squares on an orthonormal basis of the independent ones, or a multiple of
    /// one outside it) is that combination, where it checks row by row against the direct
    /// outputs' own slopes: `|a - sum v_k a_k| <= DEP_TOL (|a| + floor)` and `sum |v_k a_k| <=
    /// DEP_PARTS (|a| + floor)`; any other is summed directly.
    fn split(&mut self, n_rows: usize, a: &[f64], n_sel: usize) {
        self.direct.clear();
        self.of.clear();
        self.coefs.clear();
        self.q.clear();
        self.qk.clear();
        self.r.clear();
        self.r.resize(MAX_BASIS * MAX_BASIS, 0.0);
        let at = |t: usize, s: usize| a[t * n_sel + s];
        for s in 0..n_sel {
            let amax = (0..n_rows).fold(0.0f64, |m, t| m.max(at(t, s).abs()));
            if amax == 0.0 {
                self.of.push(Dep::Comb(self.coefs.len(), self.coefs.len()));
                continue;
            }
            let floor = DEP_FLOOR * amax;
            let direct = &self.direct;
            // whether the combination `v` of the direct outputs is this one's, row by row
            let fits = |v: &[(usize, f64)]| {
                v.iter().all(|x| x.1.is_finite())
                    && (0..n_rows).all(|t| {
                        let x = at(t, s);
                        let (mut comb, mut parts) = (0.0, 0.0);
                        for &(k, vk) in v {
                            let y = at(t, direct[k]) * vk;
                            comb += y;
                            parts += y.abs();
                        }
                        let lim = x.abs() + floor;
                        (x - comb).abs() <= DEP_TOL * lim && parts <= DEP_PARTS * lim
                    })
            };
            let nb = self.qk.len();
            // the coordinates on the basis (twice: the second pass takes what the first left)
            let mut c = [0.0f64; MAX_BASIS];
            self.res.clear();
            self.res.extend((0..n_rows).map(|t| at(t, s)));
            for _ in 0..2 {
                for (k, ck) in c.iter_mut().enumerate().take(nb) {
                    let q = &self.q[k * n_rows..(k + 1) * n_rows];
                    let d: f64 = q.iter().zip(&self.res).map(|(x, y)| x * y).sum();
                    *ck += d;
                    self.res.iter_mut().zip(q).for_each(|(x, qv)| *x -= d * qv);
                }
            }
            self.v.clear();
            if nb > 0 {
                // v from r v = c (upper triangular)
                let mut v = [0.0f64; MAX_BASIS];
                for k in (0..nb).rev() {
                    let mut x = c[k];
                    for (j, vj) in v.iter().enumerate().take(nb).skip(k + 1) {
                        x -= self.r[k * MAX_BASIS + j] * vj;
                    }
                    v[k] = x / self.r[k * MAX_BASIS + k];
                }
                self.v
                    .extend(v[..nb].iter().enumerate().map(|(k, &vk)| (self.qk[k], vk)));
                if !fits(&self.v) {
                    self.v.clear();
                }
            }
            if self.v.is_empty() {
                // a multiple of a direct output outside the basis (one nearly a combination
                // of the basis, but not to rounding)
                let single = (0..direct.len())
                    .filter(|k| !self.qk.contains(k))
                    .find_map(|k| {
                        let p = direct[k];
                        let (mut ab, mut bb) = (0.0, 0.0);
                        for t in 0..n_rows {
                            ab += at(t, s) * at(t, p);
                            bb += at(t, p) * at(t, p);
                        }
                        let v = [(k, ab / bb)];
                        fits(&v).then_some(v)
                    });
                self.v.extend(single.into_iter().flatten());
            }
            if !self.v.is_empty() {
                let c0 = self.coefs.len();
                self.coefs.extend_from_slice(&self.v);
                self.of.push(Dep::Comb(c0, self.coefs.len()));
                continue;
            }
            // summed directly, and a basis vector where independent enough
            let norm = (0..n_rows).map(|t| at(t, s) * at(t, s)).sum::<f64>().sqrt();
            let rho = self.res.iter().map(|x| x * x).sum::<f64>().sqrt();
            let k = self.direct.len();
            self.direct.push(s);
            self.of.push(Dep::Direct(k));
            if nb < MAX_BASIS && rho > 1e-8 * norm {
                for (j, &cj) in c.iter().enumerate().take(nb) {
                    self.r[j * MAX_BASIS + nb] = cj;
                }
                self.r[nb * MAX_BASIS + nb] = rho;
                self.q.extend(self.res.iter().map(|x| x / rho));
                self.qk.push(k);
            }
        }
    }

    /// Wanted output `s`'s sum over the integrals at every time into `row`, from the direct
    /// outputs' sums `acc` (`[direct][time]`, `n_t` a row): its own, or its combination.
    fn output(&self, s: usize, acc: &[f64], n_t: usize, row: &mut Vec<f64>) {
        row.clear();
        let direct = |k: usize| &acc[k * n_t..(k + 1) * n_t];
        match self.of[s] {
            Dep::Direct(k) => row.extend_from_slice(direct(k)),
            Dep::Comb(c0, c1) => match self.coefs[c0..c1].split_first() {
                None => row.resize(n_t, 0.0),
                Some((&(k0, v0), rest)) => {
                    row.extend(direct(k0).iter().map(|x| v0 * x));
                    for &(k, v) in rest {
                        row.iter_mut().zip(direct(k)).for_each(|(o, x)| *o += v * x);
                    }
                }
            },
        }
    }
}

/// The buffers of [`sum_pterms`].
#[derive(Clone, Debug, Default)]
pub(crate) struct BasisWs {
    /// `(n - origin)^pow` on a group's range, `[pow][n]`.
    mp: Vec<f64>,
    /// The outputs a rate group's amplitudes reach (nonzero), in increasing order, each with
    /// the count and places in the group of its powers whose amplitude is not 0.
    nz: Vec<(usize, usize, [usize; MAX_POLY])>,
}

/// `acc[s * n_t + n] += sum Re(amp_s (n - origin)^pow exp(rate (n - n0)))` over the terms
/// (sorted by [`merge_poly`]), as a shared basis: each rate group's sequence `w_n = s^(n -
/// n0)` once, [`PBLOCK`] times at a time as `anchor s^j` (the powers `s^j`, `j < PBLOCK`, formed
/// once per group by doubling, `s^(h + q) = s^h s^q` for `q < h`, loops the compiler
/// vectorises; the anchor advanced by `s^PBLOCK` and multiplied into the amplitudes), then
/// each output's `sum Re(amp_s anchor s^j (n - origin)^pow)` over the group's powers whose
/// amplitude for it is not 0 (a zero amplitude's product adds 0: skipped), added to the output
/// once (the powers' products in registers, in increasing power), a loop the compiler
/// vectorises over the times. Every basis value carries the rounding of a few multiplications (no recurrence
/// accumulates over a block). A whole block is formed and multiplied out with its length
/// known at compile time (fixed arrays: no bounds checks, the loops unrolled, the powers'
/// count too for up to three), and a power 0 skips its product by 1; only a group's last,
/// partial block takes the general loops (the same operations, so the same bits).
fn sum_pterms(
    terms: &[PTerm],
    amps: &[Complex64],
    n_sel: usize,
    bws: &mut BasisWs,
    acc: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, just checked.
        unsafe { sum_pterms_avx2(terms, amps, n_sel, bws, acc) };
        return;
    }
    sum_pterms_base(terms, amps, n_sel, bws, acc);
}

/// [`sum_pterms`] compiled with AVX2 (no fused multiply-add: the baseline build's bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_pterms_avx2(
    terms: &[PTerm],
    amps: &[Complex64],
    n_sel: usize,
    bws: &mut BasisWs,
    acc: &mut [f64],
) {
    sum_pterms_base(terms, amps, n_sel, bws, acc);
}

/// One output's block: `out[q] += sum_k Re(a[k] (br[q] + i bi[q]) m[k][q])`, the `N` powers'
/// products added in turn to the output's value, the block's length and `N` known; with `Z`
/// the first power is 0 (its product by 1 skipped: the same bits).
#[inline(always)]
fn block_out<const N: usize, const Z: bool>(
    out: &mut [f64; PBLOCK],
    a: [Complex64; N],
    (br, bi): (&[f64; PBLOCK], &[f64; PBLOCK]),
    m: [&[f64; PBLOCK]; N],
) {
    for q in 0..PBLOCK {
        let mut o = out[q];
        for k in 0..N {
            let (x, y) = if Z && k == 0 {
                (br[q], bi[q])
            } else {
                (br[q] * m[k][q], bi[q] * m[k][q])
            };
            o += a[k].re * x - a[k].im * y;
        }
        out[q] = o;
    }
}

/// The work of [`sum_pterms`].
#[inline(always)]
fn sum_pterms_base(
    terms: &[PTerm],
    amps: &[Complex64],
    n_sel: usize,
    bws: &mut BasisWs,
    acc: &mut [f64],
) {
    let n_t = acc.len() / n_sel.max(1);
    // the powers of the step and the block's basis
    let (mut pr, mut pi) = ([0.0f64; PBLOCK], [0.0f64; PBLOCK]);
    let mut tmp = [0.0f64; PBLOCK];
    let mut i = 0;
    while i < terms.len() {
        // the terms of one run end and origin: their powers of `n - origin`
        let (n1, origin) = (terms[i].n1, terms[i].origin);
        let mut j = i;
        while j < terms.len() && (terms[j].n1, terms[j].origin) == (n1, origin) {
            j += 1;
        }
        let g0 = terms[i..j].iter().map(|t| t.n0).min().unwrap_or(n1);
        // a row of `mp` a power, padded by a block (the last block's tail)
        let row = n1 - g0 + PBLOCK;
        let np = terms[i..j]
            .iter()
            .map(|t| t.pow as usize + 1)
            .max()
            .unwrap_or(1);
        bws.mp.clear();
        for p in 0..np {
            // exact: `powi` by 0 and 1 (the same numbers), then by squaring
            bws.mp.extend((g0..n1).map(|n| match p {
                0 => 1.0,
                1 => (n - origin) as f64,
                _ => ((n - origin) as f64).powi(p as i32),
            }));
            bws.mp.extend([0.0; PBLOCK]);
        }
        let mut a = i;
        while a < j {
            // a rate group: one start and rate, its powers
            let (n0, rate) = (terms[a].n0, terms[a].rate);
            let same = |t: &PTerm| {
                t.n0 == n0
                    && t.rate.re.to_bits() == rate.re.to_bits()
                    && t.rate.im.to_bits() == rate.im.to_bits()
            };
            let mut b = a + 1;
            while b < j && b - a < MAX_POLY && same(&terms[b]) {
                b += 1;
            }
            let group = &terms[a..b];
            a = b;
            let s = rate.exp();
            (pr[0], pi[0]) = (1.0, 0.0);
            (pr[1], pi[1]) = (s.re, s.im);
            // by doubling: s^(h + q) = s^h s^q for q < h (a loop the compiler vectorises)
            let len = PBLOCK.min(n1 - n0);
            let mut h = 2;
            while h < len {
                let (a, b) = (pr[h / 2], pi[h / 2]);
                let (sr, si) = (a * a - b * b, 2.0 * a * b);
                let (lo_r, hi_r) = pr.split_at_mut(h);
                let (lo_i, hi_i) = pi.split_at_mut(h);
                let w = h.min(len - h);
                for q in 0..w {
                    hi_r[q] = sr * lo_r[q] - si * lo_i[q];
                    hi_i[q] = sr * lo_i[q] + si * lo_r[q];
                }
                h *= 2;
            }
            let sb = Complex64::new(pr[PBLOCK / 2], pi[PBLOCK / 2]).powu(2);
            // the outputs the group reaches, each with its powers whose amplitude for it is
            // not 0 (a product by a zero amplitude adds a zero: skipped, the same numbers)
            bws.nz.clear();
            for o in 0..n_sel {
                let mut ks = [0usize; MAX_POLY];
                let mut nk = 0;
                for (k, t) in group.iter().enumerate() {
                    let a = amps[t.amps + o];
                    if a.re != 0.0 || a.im != 0.0 {
                        ks[nk] = k;
                        nk += 1;
                    }
                }
                if nk > 0 {
                    bws.nz.push((o, nk, ks));
                }
            }
            let mut anchor = Complex64::new(1.0, 0.0);
            let mut b0 = n0;
            while b0 < n1 {
                let w = (n1 - b0).min(PBLOCK);
                let off = b0 - g0;
                // the whole block (the lengths known: no bounds checks, the loops unrolled and
                // vectorised) on the table of powers, the block's anchor carried by the
                // amplitudes; a power 0 multiplies by 1 (the same bits), skipped; the last,
                // partial block as a whole one, its tail dropped (the same operations)
                let m = |k: usize| -> &[f64; PBLOCK] {
                    let at = group[k].pow as usize * row + off;
                    bws.mp[at..at + PBLOCK].try_into().expect("a block")
                };
                let b = (&pr, &pi);
                for &(o, nk, ks) in &bws.nz {
                    // the amplitudes of the output's powers times the anchor
                    let mut av = [Complex64::new(0.0, 0.0); MAX_POLY];
                    for (v, &k) in av.iter_mut().zip(&ks[..nk]) {
                        *v = amps[group[k].amps + o] * anchor;
                    }
                    let amp = |k: usize| av[k];
                    let m = |k: usize| m(ks[k]);
                    let z = group[ks[0]].pow == 0;
                    // (a macro, not a closure: a closure is compiled apart, without AVX2)
                    macro_rules! run {
                        ($out:expr) => {{
                            let out: &mut [f64; PBLOCK] = $out;
                            match (nk, z) {
                                (1, true) => block_out::<1, true>(out, [amp(0)], b, [m(0)]),
                                (1, false) => block_out::<1, false>(out, [amp(0)], b, [m(0)]),
                                (2, true) => {
                                    block_out::<2, true>(out, [amp(0), amp(1)], b, [m(0), m(1)])
                                }
                                (2, false) => {
                                    block_out::<2, false>(out, [amp(0), amp(1)], b, [m(0), m(1)]);
                                }
                                (3, true) => block_out::<3, true>(
                                    out,
                                    [amp(0), amp(1), amp(2)],
                                    b,
                                    [m(0), m(1), m(2)],
                                ),
                                (3, false) => block_out::<3, false>(
                                    out,
                                    [amp(0), amp(1), amp(2)],
                                    b,
                                    [m(0), m(1), m(2)],
                                ),
                                (n, _) => {
                                    for q in 0..PBLOCK {
                                        let mut v = out[q];
                                        for k in 0..n {
                                            let (a, m) = (amp(k), m(k)[q]);
                                            let (x, y) = if group[ks[k]].pow == 0 {
                                                (pr[q], pi[q])
                                            } else {
                                                (pr[q] * m, pi[q] * m)
                                            };
                                            v += a.re * x - a.im * y;
                                        }
                                        out[q] = v;
                                    }
                                }
                            }
                        }};
                    }
                    let dst = &mut acc[o * n_t + b0..o * n_t + b0 + w];
                    match <&mut [f64; PBLOCK]>::try_from(&mut *dst) {
                        Ok(out) => run!(out),
                        Err(_) => {
                            tmp[..w].copy_from_slice(dst);
                            run!(&mut tmp);
                            dst.copy_from_slice(&tmp[..w]);
                        }
                    }
                }
                anchor *= sb;
                b0 += w;
            }
        }
        i = j;
    }
}

/// The recipes of `order`'s integrals into `ws.recipes` and `ws.osc`, the terms with a road
/// oscillator left out (they vanish on a smooth road); `None` if a term's powers of `t` and
/// `tau` add up to more than `max_pow` (0 for the value's path).
fn recipes(plan: &Plan, order: Order, max_pow: u32, ws: &mut LeanWs) -> Option<()> {
    ws.recipes.clear();
    ws.osc.clear();
    for (i, int) in plan.integrals_for(order).iter().enumerate() {
        for term in int.terms.iter() {
            if term.osc.iter().any(|o| matches!(o.kind, OscKind::Road(_))) {
                continue;
            }
            if term.t_pow + term.tau_pow > max_pow {
                return None;
            }
            let osc0 = ws.osc.len();
            ws.osc.extend(term.osc.iter().map(|o| {
                (
                    o.kind,
                    [o.rate_t as usize, o.rate_tau as usize, o.phase as usize],
                )
            }));
            ws.recipes.push(Recipe {
                integral: i,
                lo: int.lo as usize,
                hi: int.hi as usize,
                coef: term.coef as usize,
                osc0,
                osc1: ws.osc.len(),
                t_pow: term.t_pow,
                tau_pow: term.tau_pow,
            });
        }
    }
    Some(())
}

/// The outer map of mode `m` as `(offset, [slope per integral])`, probed at zero and at each
/// unit vector and checked at a third point; `None` if it is not affine or not finite. The
/// slopes are returned in a small array (the value order has few integrals; more fall back).
fn outer_map(
    k: &dyn Kernels,
    m: &ModeContext<'_>,
    t: f64,
    c: &[f64],
    ints: &mut [f64],
    out: &mut [f64],
) -> Option<(f64, [f64; MAX_INTS])> {
    let n = ints.len();
    if n > MAX_INTS {
        return None;
    }
    let f = |ints: &[f64], out: &mut [f64]| {
        k.outer(Order::Value, m, t, c, ints, out);
        out[0]
    };
    ints.fill(0.0);
    let b = f(ints, out);
    let mut a = [0.0; MAX_INTS];
    for i in 0..n {
        ints[i] = 1.0;
        a[i] = f(ints, out) - b;
        ints[i] = 0.0;
    }
    // the check: r_i = 1.5 + i / 4
    let mut want = b;
    let mut scale = b.abs();
    for (i, (x, ai)) in ints.iter_mut().zip(&a).enumerate() {
        *x = 1.5 + i as f64 * 0.25;
        want += ai * *x;
        scale += (ai * *x).abs();
    }
    let got = f(ints, out);
    let ok = got.is_finite() && scale.is_finite() && (got - want).abs() <= 1e-12 * scale;
    ok.then_some((b, a))
}

/// The most integrals of the value order the lean path takes.
const MAX_INTS: usize = 8;

/// Calls `f(coef, rate_t, rate_tau, phase, steps)` for each complex exponential component of
/// recipe `r`, as [`super::components`] expands it (the same operations in the same order, so
/// the same numbers); with `STEPS` the rates by oscillator in `steps` (otherwise empty).
fn each_component<const STEPS: bool>(
    r: &Recipe,
    osc: &[(OscKind, [usize; 3])],
    c: &[f64],
    mut f: impl FnMut(Complex64, Complex64, Complex64, Complex64, &OscSteps),
) {
    let zero = Complex64::new(0.0, 0.0);
    let osc = &osc[r.osc0..r.osc1];
    let n_trig = osc.iter().filter(|o| o.0 != OscKind::Exp).count();
    let choices = if n_trig == 0 {
        1
    } else {
        1usize << (n_trig - 1)
    };
    for mask in 0..choices {
        let mut coef = Complex64::new(c[r.coef], 0.0);
        if n_trig > 0 {
            coef *= 2.0;
        }
        let (mut rt, mut ra, mut ph) = (zero, zero, zero);
        let mut steps = OscSteps::default();
        let mut pos = 0;
        for &(kind, [sa, sb, sp]) in osc {
            let (a, b, p) = (c[sa], c[sb], c[sp]);
            if kind == OscKind::Exp {
                rt += a;
                ra += b;
                ph += p;
                if STEPS {
                    steps.push(Complex64::new(a, 0.0), Complex64::new(b, 0.0));
                }
                continue;
            }
            let s = if pos == 0 || mask & (1 << (pos - 1)) == 0 {
                1.0
            } else {
                -1.0
            };
            pos += 1;
            let (factor, [dt, da, dp]) = trig_branch(kind, s, a, b, p);
            rt += dt;
            ra += da;
            ph += dp;
            if STEPS {
                steps.push(dt, da);
            }
            coef *= factor;
        }
        f(coef, rt, ra, ph, &steps);
    }
}

/// The most oscillators of a term whose step rates [`OscSteps`] forms oscillator by
/// oscillator; a term with more takes `rt h + ra d`.
const MAX_OSC: usize = 6;

/// A component's exponent rates by oscillator, `(rate_t, rate_tau)` each, in the order
/// [`each_component`] adds them up into `(rt, ra)`.
#[derive(Clone, Copy, Debug, Default)]
struct OscSteps {
    n: usize,
    r: [(Complex64, Complex64); MAX_OSC],
}

impl OscSteps {
    fn push(&mut self, rt: Complex64, ra: Complex64) {
        if let Some(x) = self.r.get_mut(self.n) {
            *x = (rt, ra);
        }
        self.n += 1;
    }

    /// The rate of a step, `rt h + ra d` (`d` the limit's step), summed oscillator by
    /// oscillator, `sum (rt_o h + ra_o d)`: an oscillator of `t - tau` (`rt_o = -ra_o`, as
    /// the engine lowers `sin(w (t - tau))`) adds exactly 0 where `d = h`, so the two
    /// components of a mode's forced response, whose rates are conjugate, get conjugate
    /// bits (with `rt h + ra d` their imaginary parts, a difference of large numbers, differ
    /// in the last bits, and their terms do not merge). `None` beyond [`MAX_OSC`].
    fn step(&self, h: f64, d: f64) -> Option<Complex64> {
        let r = self.r.get(..self.n)?;
        Some(r.iter().fold(Complex64::new(0.0, 0.0), |s, &(rt, ra)| {
            s + (rt * h + ra * d)
        }))
    }
}

/// Where a component's closed form `(exp(pre + ra hi) - exp(pre + ra lo)) / ra` gives way to
/// the series: `|z| < 1/2`, `z = ra (hi - lo)`. The closed form's two terms carry rounding of
/// `eps |exp(..) / ra|`, that is `eps / |z|` of the value `|exp(..) (hi - lo)|` (at most `2
/// eps` here, and the same as on the rest of the run: their recurrence's rounding is that size
/// everywhere). The exact path switches at `|z| < 2`; the narrower band here spares three
/// quarters of the series' time by time evaluations (exponentials and sines) near a limit's
/// crossing and changes only the last bits.
const SERIES_BELOW: f64 = 0.5;

/// One component of one mode: `a Re(coef int_lo^hi exp(ph + rt t + ra tau) dtau)`, `a` the
/// outer map's slope of its integral.
struct Comp {
    coef: Complex64,
    rt: Complex64,
    ra: Complex64,
    ph: Complex64,
    /// The rates by oscillator, from which the derivative orders form a step's rate
    /// ([`OscSteps::step`]; the value's path takes `rt h + ra d`).
    steps: Option<OscSteps>,
    a: f64,
    lo: usize,
    hi: usize,
    /// The switch to the series, [`SERIES_BELOW`] for `tau^0` (see [`series_below`]).
    thr: f64,
}

impl Comp {
    /// Whether the closed form would cancel at the limits `(lo, hi)` and the series is used:
    /// `|rate_tau (hi - lo)| <` `self.thr` ([`SERIES_BELOW`] for the value).
    #[inline]
    fn by_series(&self, lo: f64, hi: f64) -> bool {
        (self.ra * (hi - lo)).norm_sqr() < self.thr * self.thr
    }

    /// `int_lo^hi exp(pre + ra tau) dtau` where the closed form would cancel: `exp(pre + ra lo)
    /// (hi - lo) expm1(z) / z`, `z = ra (hi - lo)`, with `expm1` of a complex argument formed
    /// without cancellation (the exact path's series, [`exp_poly_integral`], to rounding); the
    /// exponential is taken at the end where it is larger, as there.
    fn small_gap(&self, pre: Complex64, lo: f64, hi: f64) -> Complex64 {
        let gap = hi - lo;
        let z = self.ra * gap;
        if z.norm_sqr() == 0.0 {
            return exp_poly_integral(0, self.ra, pre, lo, hi);
        }
        // exp(pre + ra lo) (e^z - 1) = exp(pre + ra hi) (1 - e^-z)
        if self.ra.re * gap.signum() > 0.0 {
            (pre + self.ra * hi).exp() * (-expm1(-z) / z) * gap
        } else {
            (pre + self.ra * lo).exp() * (expm1(z) / z) * gap
        }
    }

    /// Its terms on each run into `terms`, its series values into `acc`.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &self,
        t: &[f64],
        lims: &[f64],
        stride: usize,
        h: f64,
        runs: &[(usize, usize)],
        terms: &mut Vec<Term>,
        acc: &mut [f64],
    ) {
        let lim = |n: usize, s: usize| lims[n * stride + s];
        let closed = self.ra.norm_sqr() != 0.0;
        for &(n0, n1) in runs {
            // the run's pieces by the series and by the closed form
            let mut n = n0;
            while n < n1 {
                let series = !closed || self.by_series(lim(n, self.lo), lim(n, self.hi));
                let end = self.switch(n, n1, series, &lim);
                if series {
                    for ti in n..end {
                        let (lo, hi) = (lim(ti, self.lo), lim(ti, self.hi));
                        if lo == hi {
                            continue;
                        }
                        let v = self.small_gap(self.ph + self.rt * t[ti], lo, hi);
                        acc[ti] += self.a * (self.coef.re * v.re - self.coef.im * v.im);
                    }
                } else {
                    let q0 = self.ra.inv();
                    let scale = self.coef * q0 * self.a;
                    for (slot, sign) in [(self.hi, 1.0), (self.lo, -1.0)] {
                        let l0 = lim(n, slot);
                        let d = if n1 > n0 + 1 {
                            lim(n0 + 1, slot) - lim(n0, slot)
                        } else {
                            0.0
                        };
                        let e0 = (self.ph + self.rt * t[n] + self.ra * l0).exp();
                        let mut term = Term {
                            n0: n,
                            n1: end,
                            rate: self.rt * h + self.ra * d,
                            amp: scale * e0 * sign,
                        };
                        // Re(amp z^n) = Re(conj(amp) conj(z)^n): one of each conjugate pair
                        if term.rate.im < 0.0 {
                            term.rate = term.rate.conj();
                            term.amp = term.amp.conj();
                        }
                        terms.push(term);
                    }
                }
                n = end;
            }
        }
    }

    /// The end of the piece from `n` (below `n1`) on which [`Comp::by_series`] stays `series`:
    /// on a run the gap `hi - lo` is affine, so the test changes at most once where the gap
    /// keeps its sign; found by bisection, every point tested where the gap is constant or
    /// changes sign.
    fn switch(
        &self,
        n: usize,
        n1: usize,
        series: bool,
        lim: &impl Fn(usize, usize) -> f64,
    ) -> usize {
        if self.ra.norm_sqr() == 0.0 {
            return n1;
        }
        let gap = |m: usize| lim(m, self.hi) - lim(m, self.lo);
        let test = |m: usize| self.by_series(lim(m, self.lo), lim(m, self.hi));
        let (g0, g1) = (gap(n), gap(n1 - 1));
        if g0 * g1 > 0.0 {
            // on the run the gap lies between g0 and g1 (to the affinity's tolerance)
            let (ga, gb) = (g0.abs().min(g1.abs()), g0.abs().max(g1.abs()));
            let r2 = self.ra.norm_sqr();
            let z2 = self.thr * self.thr;
            if r2 * gb * gb * (1.0 + 1e-9) < z2 || r2 * ga * ga * (1.0 - 1e-9) >= z2 {
                return n1;
            }
        }
        let monotone =
            n1 - n > 2 && g0 * g1 > 0.0 && (g1 - g0).abs() > 1e-6 * (g0.abs() + g1.abs());
        if !monotone {
            let mut m = n + 1;
            while m < n1 && test(m) == series {
                m += 1;
            }
            return m;
        }
        if test(n1 - 1) == series {
            return n1;
        }
        // test(lo) == series, test(hi) != series
        let (mut lo, mut hi) = (n, n1 - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if test(mid) == series {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }
}

/// `e^z - 1` without cancellation for small `|z|`: `Re = expm1(x) cos y - 2 sin^2(y / 2)`,
/// `Im = e^x sin y`.
fn expm1(z: Complex64) -> Complex64 {
    let (s, c) = z.im.sin_cos();
    let em1 = z.re.exp_m1();
    let half = (0.5 * z.im).sin();
    Complex64::new(em1 * c - 2.0 * half * half, (em1 + 1.0) * s)
}

/// The maximal runs `[n0, n1)` of the grid on which every limit of `lims` (`[mode][time][slot]`)
/// is affine in the time index: to `1e-12` of the step plus a few ulps of the limit, so that the
/// recurrence's exponent is the direct one to rounding.
fn affine_runs(lims: &[f64], n_t: usize, stride: usize, h: f64, runs: &mut Vec<(usize, usize)>) {
    runs.clear();
    let th = 1e-12 * h;
    let mut n0 = 0;
    while n0 < n_t {
        // the run from `n0` ends at the first time at which a slot of a mode leaves its line
        // through `n0` and `n0 + 1`: slot by slot along the times, each no further than the
        // end found so far
        let mut n1 = n_t;
        for md in lims.chunks_exact(n_t * stride) {
            for s in 0..stride {
                if n0 + 2 >= n1 {
                    break;
                }
                let l0 = md[n0 * stride + s];
                let d = md[(n0 + 1) * stride + s] - l0;
                // the tolerance `th + 8 eps max(|l(n)|, |l(n0)|)` as the larger of the two
                // (rounding is monotone; a NaN is off the line either way)
                let tol0 = th + 8.0 * f64::EPSILON * l0.abs();
                // `n - n0`, exact
                let mut k = 2.0;
                for n in n0 + 2..n1 {
                    let ln = md[n * stride + s];
                    let off = (ln - l0 - k * d).abs();
                    let on_line = (off <= tol0) | (off <= th + 8.0 * f64::EPSILON * ln.abs());
                    if !on_line {
                        n1 = n;
                        break;
                    }
                    k += 1.0;
                }
            }
        }
        runs.push((n0, n1));
        n0 = n1;
    }
}

/// Sorts the terms by range (end first) and rate and adds up the amplitudes of equal ones (in
/// the order they came: the sort is stable).
fn merge(terms: &mut Vec<Term>) {
    let key = |t: &Term| (t.n1, t.n0, t.rate.re.to_bits(), t.rate.im.to_bits());
    terms.sort_by_key(key);
    let mut w = 0;
    for r in 0..terms.len() {
        if w > 0 && key(&terms[w - 1]) == key(&terms[r]) {
            let amp = terms[r].amp;
            terms[w - 1].amp += amp;
        } else {
            terms[w] = terms[r];
            w += 1;
        }
    }
    terms.truncate(w);
}

/// `acc[n] += sum Re(amp exp(rate (n - n0)))` over the terms (sorted by [`merge`]), those that
/// end together evaluated together.
fn sum_terms(terms: &[Term], lanes: &mut Vec<Lanes>, acc: &mut [f64]) {
    let mut i = 0;
    while i < terms.len() {
        let n1 = terms[i].n1;
        let mut j = i;
        while j < terms.len() && terms[j].n1 == n1 {
            j += 1;
        }
        sum_group(&terms[i..j], lanes, acc);
        i = j;
    }
}

/// [`sum_terms`] for terms that end together, sorted by their start: [`LANES`] at a time, by
/// [`sum_group_lanes`], compiled for AVX2 where the CPU has it (the same operations in the same
/// order, no fused multiply-add: the same bits as the baseline build, only wider registers).
fn sum_group(terms: &[Term], lanes: &mut Vec<Lanes>, acc: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, just checked.
        unsafe { sum_group_avx2(terms, lanes, acc) };
        return;
    }
    sum_group_lanes(terms, lanes, acc);
}

/// [`sum_group_lanes`] compiled with AVX2 (four `f64` a register).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_group_avx2(terms: &[Term], lanes: &mut Vec<Lanes>, acc: &mut [f64]) {
    sum_group_lanes(terms, lanes, acc);
}

/// `z^m` by squaring.
fn powu(z: Complex64, mut m: usize) -> Complex64 {
    let (mut r, mut b) = (Complex64::new(1.0, 0.0), z);
    while m > 0 {
        if m & 1 == 1 {
            r *= b;
        }
        b = b * b;
        m >>= 1;
    }
    r
}

/// The recurrence of [`sum_group`]: each lane is `x_n = Re(amp s^n)`, `s = exp(rate)`, by the
/// real two-term recurrence `x_{n+1} = 2 Re(s) x_n - |s|^2 x_{n-1}` (two multiplications a
/// step, where the complex one takes four), zero until its term starts. The recurrence is less
/// stable than the complex one (a rounding error grows like `sin(m theta) / sin(theta)`, about
/// `m` for a small angle `theta = Im(rate)`), so it restarts from a complex anchor every
/// [`BLOCK`] steps from the group's first start: the anchor advances by `s^BLOCK` (a term that
/// starts inside a block gets its first anchor, at that block's end, as `amp s^m` by squaring).
// the lanes are indexed together so that the compiler vectorises the recurrence
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn sum_group_lanes(terms: &[Term], lanes: &mut Vec<Lanes>, acc: &mut [f64]) {
    let (g0, n1) = (terms[0].n0, terms[0].n1);
    lanes.clear();
    lanes.resize(terms.len().div_ceil(LANES), Lanes::default());
    for (c, chunk) in lanes.iter_mut().zip(terms.chunks(LANES)) {
        for (l, tm) in chunk.iter().enumerate() {
            let s = tm.rate.exp();
            let b = powu(s, BLOCK);
            // the first anchor: at the end of the block the term starts in
            let a = tm.amp * powu(s, BLOCK - (tm.n0 - g0) % BLOCK);
            c.sr[l] = s.re;
            c.si[l] = s.im;
            c.p[l] = 2.0 * s.re;
            c.q[l] = s.re * s.re + s.im * s.im;
            c.br[l] = b.re;
            c.bi[l] = b.im;
            c.x0[l] = tm.amp.re;
            c.x1[l] = tm.amp.re * s.re - tm.amp.im * s.im;
            c.ar[l] = a.re;
            c.ai[l] = a.im;
            c.start[l] = tm.n0;
        }
        // unused lanes never start (and their zeros stay zero)
        for l in chunk.len()..LANES {
            c.start[l] = usize::MAX;
        }
    }
    let mut bacc = [[0.0f64; LANES]; BLOCK];
    let mut b0 = g0;
    while b0 < n1 {
        let b1 = (b0 + BLOCK).min(n1);
        let width = b1 - b0;
        for row in &mut bacc[..width] {
            *row = [0.0; LANES];
        }
        for c in lanes.iter_mut() {
            // (x_n, x_{n+1}) at the block's start
            let (mut u, mut w) = ([0.0f64; LANES], [0.0f64; LANES]);
            for l in 0..LANES {
                if c.start[l] < b0 {
                    if c.anchored[l] {
                        let r = c.ar[l] * c.br[l] - c.ai[l] * c.bi[l];
                        let i = c.ar[l] * c.bi[l] + c.ai[l] * c.br[l];
                        (c.ar[l], c.ai[l]) = (r, i);
                    }
                    c.anchored[l] = true;
                    u[l] = c.ar[l];
                    w[l] = c.ar[l] * c.sr[l] - c.ai[l] * c.si[l];
                }
            }
            // segments between the starts inside this block
            let mut n = b0;
            while n < b1 {
                let mut next = b1;
                for l in 0..LANES {
                    if c.start[l] == n {
                        (u[l], w[l]) = (c.x0[l], c.x1[l]);
                    } else if c.start[l] > n && c.start[l] < next {
                        next = c.start[l];
                    }
                }
                let (p, q) = (c.p, c.q);
                for row in &mut bacc[n - b0..next - b0] {
                    for l in 0..LANES {
                        row[l] += u[l];
                        let x = p[l] * w[l] - q[l] * u[l];
                        u[l] = w[l];
                        w[l] = x;
                    }
                }
                n = next;
            }
        }
        for (o, row) in acc[b0..b1].iter_mut().zip(&bacc[..width]) {
            let mut sum = 0.0;
            for l in (0..LANES).step_by(2) {
                sum += row[l] + row[l + 1];
            }
            *o += sum;
        }
        b0 = b1;
    }
}

/// [`LANES`] terms of a recurrence: the step `s` (real and imaginary parts), the recurrence's
/// factors `2 Re(s)` and `|s|^2`, the step to the next anchor `s^BLOCK`, the first two values
/// `Re(amp)`, `Re(amp s)`, the anchor (complex), the start of each term and whether its anchor
/// has been used.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Lanes {
    sr: [f64; LANES],
    si: [f64; LANES],
    p: [f64; LANES],
    q: [f64; LANES],
    br: [f64; LANES],
    bi: [f64; LANES],
    x0: [f64; LANES],
    x1: [f64; LANES],
    ar: [f64; LANES],
    ai: [f64; LANES],
    start: [usize; LANES],
    anchored: [bool; LANES],
}

#[cfg(test)]
mod tests {
    use super::super::declares::Declares;
    use super::super::{exact_into, Workspace};
    use super::*;
    use crate::Engine;

    /// A model file's engine whose value's outer map is said to be time-free (true of these
    /// models: `c * ints[0]`) and whose limits are said to be `mode_free`.
    fn model(src: &str, name: &str, mode_free: bool) -> Declares {
        Declares {
            engine: Engine::from_source(src, name).expect("model compiles"),
            mode_free,
            time_free: true,
        }
    }

    fn smooth(mode_free: bool) -> Declares {
        let src = include_str!("../../../model/smooth_road.vbi");
        model(src, "model/smooth_road.vbi", mode_free)
    }

    /// A deterministic pseudo-random number in [0, 1) (xorshift).
    fn uniform(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The lean path's history and the exact path's, at `p`.
    fn both(k: &dyn Kernels, req: &Request<'_>) -> (Option<Vec<f64>>, Vec<f64>) {
        let n = req.times.len();
        let mut lean = vec![0.0; n];
        let got = value_into(k, req, &mut LeanWs::default(), &mut lean).map(|r| {
            r.expect("finite");
            lean
        });
        same_history(k, req, got.as_deref());
        let mut exact = vec![0.0; n];
        exact_into(k, req, &mut Workspace::default(), &mut exact).expect("evaluates");
        (got, exact)
    }

    /// The lean history built without zeroing ([`history`], its slots poisoned with NaN in a
    /// debug build) is `into` (the one into a zeroed buffer, `None` where the lean path
    /// declines) to the bit, and so is [`crate::evaluate`]'s.
    fn same_history(k: &dyn Kernels, req: &Request<'_>, into: Option<&[f64]>) {
        let bits = |d: &[f64]| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        match (into, history(k, req, &mut LeanWs::default())) {
            (Some(into), Lean::Written(fresh, finite)) => {
                assert!(finite);
                assert_eq!(bits(&fresh), bits(into), "written without zeroing");
                let via = crate::evaluate(k, req).expect("evaluates");
                assert_eq!(bits(&via.data), bits(into), "through evaluate");
            }
            (None, Lean::Declined) => {}
            _ => panic!("history and the lean path into a buffer disagree"),
        }
    }

    /// The worst difference relative to the history's largest value.
    fn worst(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    #[test]
    fn the_lean_value_is_the_exact_one_to_rounding() {
        let rough_src = include_str!("../../../model/rough_road.vbi");
        let models = [
            smooth(true),
            smooth(false),
            model(rough_src, "model/rough_road.vbi", true),
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let grids: [(f64, f64, usize); 4] = [
            (0.0, 0.01, 801),
            (0.0, 0.1, 81),
            (-0.5, 0.013, 700),
            (3.0, 0.002, 400),
        ];
        for k in &models {
            let means = k.plan().means();
            for &(t0, h, n) in &grids {
                let times: Vec<f64> = (0..n).map(|i| t0 + i as f64 * h).collect();
                for modes in [1, 10, 25] {
                    // the means and points 20% around them
                    for draw in 0..4 {
                        let p: Vec<f64> = means
                            .iter()
                            .map(|&m| {
                                let f = if draw == 0 {
                                    1.0
                                } else {
                                    0.8 + 0.4 * uniform(&mut state)
                                };
                                m * f
                            })
                            .collect();
                        let req = Request::new(&p, 13.0, &times, modes);
                        let (lean, exact) = both(k, &req);
                        let lean = lean.expect("the lean path applies");
                        let w = worst(&lean, &exact);
                        eprintln!("{} {t0} {h} {modes}: {w:.1e}", k.plan().name);
                        assert!(w < 1e-12, "{} {t0} {h} {modes}: {w:e}", k.plan().name);
                    }
                }
            }
        }
    }

    #[test]
    fn what_the_lean_path_does_not_cover_goes_to_the_exact_path() {
        let k = smooth(true);
        let p = k.plan().means();
        let uniform: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let mut ws = LeanWs::default();
        let mut out = vec![0.0; 50];
        let req = Request::new(&p, 20.0, &uniform, 5);
        assert!(value_into(&k, &req, &mut ws, &mut out).is_some());
        // not uniform
        let mut bent = uniform.clone();
        bent[7] += 0.03;
        let req_bent = Request::new(&p, 20.0, &bent, 5);
        assert!(value_into(&k, &req_bent, &mut ws, &mut out).is_none());
        // another order, a road, kernels whose outer map may read t
        let grad = req.with_order(Order::Gradient);
        let mut g = vec![0.0; 50 * k.plan().n_outputs(Order::Gradient)];
        assert!(value_into(&k, &grad, &mut ws, &mut g).is_none());
        let road = crate::road::Profile::new(vec![0.3], vec![1e-3], vec![0.2]).expect("valid");
        let rough = req.with_road(Some(&road));
        assert!(value_into(&k, &rough, &mut ws, &mut out).is_none());
        let reads_t = Declares {
            time_free: false,
            ..smooth(true)
        };
        assert!(value_into(&reads_t, &req, &mut ws, &mut out).is_none());
    }

    /// `sum Re(amp exp(rate (n - n0)))` over the terms live at `n`, each exponential on its own.
    fn direct_sum(terms: &[Term], n: usize) -> f64 {
        terms
            .iter()
            .filter(|t| (t.n0..t.n1).contains(&n))
            .map(|t| (t.amp * (t.rate * (n - t.n0) as f64).exp()).re)
            .sum()
    }

    /// Terms of every kind the recurrence meets (small and large angles, an angle near `pi`,
    /// a real step, damped and undamped, starting anywhere in a block), ending together.
    fn long_terms() -> Vec<Term> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let angles = [
            0.0,
            1e-3,
            4e-3,
            0.03,
            0.2,
            1.0,
            2.5,
            3.1,
            std::f64::consts::PI - 1e-5,
        ];
        let mut terms = Vec::new();
        for (i, &im) in angles.iter().enumerate() {
            for re in [0.0, -1e-3, -0.02] {
                let n0 = (i * 37 + (re * -1000.0) as usize * 5) % 300;
                terms.push(Term {
                    n0,
                    n1: 801,
                    rate: Complex64::new(re, im),
                    amp: Complex64::new(uniform(&mut state) - 0.5, uniform(&mut state) - 0.5),
                });
            }
        }
        terms.sort_by_key(|t| t.n0);
        terms
    }

    #[test]
    fn the_two_term_recurrence_is_the_direct_sum_over_long_runs() {
        let terms = long_terms();
        let mut acc = vec![0.0; 801];
        sum_terms(&terms, &mut Vec::new(), &mut acc);
        let scale: f64 = terms.iter().map(|t| t.amp.norm()).sum();
        let mut worst = 0.0f64;
        for (n, a) in acc.iter().enumerate() {
            let direct = direct_sum(&terms, n);
            worst = worst.max((a - direct).abs() / scale);
        }
        eprintln!("worst {worst:.1e} of the amplitudes' sum");
        assert!(worst < 1e-13, "{worst:e}");
        // before its start a lane adds nothing
        let late = [Term {
            n0: 700,
            ..terms[0]
        }];
        let mut acc = vec![0.0; 801];
        sum_terms(&late, &mut Vec::new(), &mut acc);
        assert!(acc[..700].iter().all(|&v| v == 0.0));
        assert_eq!(acc[700], late[0].amp.re);
    }

    #[test]
    fn the_avx2_build_of_the_recurrence_gives_the_baseline_bits() {
        let terms = long_terms();
        let (mut wide, mut base) = (vec![0.0; 801], vec![0.0; 801]);
        // the dispatching sum (AVX2 where the CPU has it) and the baseline build
        sum_group(&terms, &mut Vec::new(), &mut wide);
        sum_group_lanes(&terms, &mut Vec::new(), &mut base);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&wide), bits(&base));
        assert!(base.iter().any(|&v| v != 0.0));
    }

    #[test]
    fn the_derivatives_basis_is_the_direct_sum_and_its_avx2_build_the_baseline_bits() {
        // rate groups of one to four powers (each dispatch of the block), short and long
        // ranges, partial blocks, two origins; sorted as `merge_poly` leaves them
        let c = |re: f64, im: f64| Complex64::new(re, im);
        let (n_t, n_sel) = (300, 3);
        let mut state = 0x1234_5678_9abc_def1u64;
        let mut terms = Vec::new();
        let mut amps = Vec::new();
        for (g, &(n0, n1, origin, pows)) in [
            (0, 300, 0, &[0u32][..]),
            (0, 300, 0, &[0, 1]),
            (5, 300, 0, &[1, 2]),
            (7, 300, 0, &[0, 1, 2]),
            (7, 300, 0, &[0, 1, 2, 3]),
            (3, 9, 3, &[1]),
            (100, 230, 100, &[0, 2]),
        ]
        .iter()
        .enumerate()
        {
            let rate = c(-0.002 * (g as f64 + 1.0), 0.05 + 0.07 * g as f64);
            for &pow in pows {
                terms.push(PTerm {
                    n0,
                    n1,
                    origin,
                    pow,
                    rate,
                    amps: amps.len(),
                });
                for o in 0..n_sel {
                    // one output not reached by the second group
                    let a = if g == 1 && o == 2 {
                        c(0.0, 0.0)
                    } else {
                        c(uniform(&mut state) - 0.5, uniform(&mut state) - 0.5)
                    };
                    amps.push(a * 1e-3f64.powi(pow as i32));
                }
            }
        }
        let key = |t: &PTerm| (t.n1, t.origin, t.n0);
        terms.sort_by_key(key);
        let mut bws = BasisWs::default();
        let (mut wide, mut base) = (vec![0.0; n_sel * n_t], vec![0.0; n_sel * n_t]);
        sum_pterms(&terms, &amps, n_sel, &mut bws, &mut wide);
        sum_pterms_base(&terms, &amps, n_sel, &mut bws, &mut base);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&wide), bits(&base));
        for o in 0..n_sel {
            for n in 0..n_t {
                let mut want = 0.0;
                let mut scale = 0.0;
                for t in terms.iter().filter(|t| (t.n0..t.n1).contains(&n)) {
                    let m = (n - t.origin) as f64;
                    let w = (t.rate * (n - t.n0) as f64).exp() * m.powi(t.pow as i32);
                    let v = (amps[t.amps + o] * w).re;
                    want += v;
                    scale += v.abs();
                }
                let got = base[o * n_t + n];
                assert!(
                    (got - want).abs() <= 1e-13 * scale.max(1e-300),
                    "output {o} at {n}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn the_runs_are_found_again_when_the_limits_move() {
        // L / v, the exit, moves with v: the lean value follows the exact one on both grids
        let k = smooth(true);
        let times: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let mut ws = LeanWs::default();
        for v in [5.0, 8.0, 5.0] {
            let mut p = k.plan().means();
            let iv = k
                .plan()
                .params
                .iter()
                .position(|q| q.name == "v")
                .expect("v");
            p[iv] = v;
            let req = Request::new(&p, 13.0, &times, 6);
            let mut lean = vec![0.0; times.len()];
            value_into(&k, &req, &mut ws, &mut lean)
                .expect("the lean path applies")
                .expect("finite");
            let mut exact = vec![0.0; times.len()];
            exact_into(&k, &req, &mut Workspace::default(), &mut exact).expect("evaluates");
            assert!(worst(&lean, &exact) < 1e-12, "v = {v}");
            assert_eq!(ws.runs.len(), 2, "v = {v}: on the span, after the exit");
        }
    }

    #[test]
    fn equal_rates_merge_and_the_runs_follow_the_limits() {
        let mut terms = vec![
            Term {
                n0: 0,
                n1: 5,
                rate: Complex64::new(-0.1, 0.2),
                amp: Complex64::new(1.0, 0.0),
            },
            Term {
                n0: 0,
                n1: 5,
                rate: Complex64::new(-0.1, 0.3),
                amp: Complex64::new(2.0, 0.0),
            },
            Term {
                n0: 0,
                n1: 5,
                rate: Complex64::new(-0.1, 0.2),
                amp: Complex64::new(0.5, 1.0),
            },
            Term {
                n0: 5,
                n1: 9,
                rate: Complex64::new(-0.1, 0.2),
                amp: Complex64::new(4.0, 0.0),
            },
        ];
        merge(&mut terms);
        assert_eq!(terms.len(), 3);
        assert_eq!(terms[0].amp, Complex64::new(1.5, 1.0));
        // the sum by recurrence is the direct one
        let mut acc = vec![0.0; 9];
        let mut lanes = Vec::new();
        sum_terms(&terms, &mut lanes, &mut acc);
        for (n, a) in acc.iter().enumerate() {
            let direct = direct_sum(&terms, n);
            assert!((a - direct).abs() < 1e-14, "{n}: {a} {direct}");
        }
        // min(t, 0.35) and 0 on t = 0, 0.1, ...: a kink after 0.3, constant from 0.4
        let lims: Vec<f64> = (0..8)
            .flat_map(|i| [0.0, (i as f64 * 0.1).min(0.35)])
            .collect();
        let mut runs = Vec::new();
        affine_runs(&lims, 8, 2, 0.1, &mut runs);
        assert_eq!(runs, vec![(0, 4), (4, 8)]);
    }

    /// The runs as the first, slot-by-slot, short-circuiting search found them.
    fn affine_runs_by_slot(lims: &[f64], n_t: usize, stride: usize, h: f64) -> Vec<(usize, usize)> {
        let fits = |n0: usize, n: usize| {
            lims.chunks_exact(n_t * stride).all(|md| {
                (0..stride).all(|s| {
                    let l = |m: usize| md[m * stride + s];
                    let d = l(n0 + 1) - l(n0);
                    let tol = 1e-12 * h + 8.0 * f64::EPSILON * l(n).abs().max(l(n0).abs());
                    (l(n) - l(n0) - (n - n0) as f64 * d).abs() <= tol
                })
            })
        };
        let (mut runs, mut n0) = (Vec::new(), 0);
        while n0 < n_t {
            let mut n1 = (n0 + 2).min(n_t);
            while n1 < n_t && fits(n0, n1) {
                n1 += 1;
            }
            runs.push((n0, n1));
            n0 = n1;
        }
        runs
    }

    #[test]
    fn the_runs_are_those_of_the_slot_by_slot_search() {
        // three modes of three slots: kinks at times that differ by slot and mode, a slope a
        // few ulps off at some times, a NaN, short grids
        let mut state = 7u64;
        for n_t in [1usize, 2, 3, 40, 201] {
            for stride in [1usize, 3] {
                for n_modes in [1usize, 3] {
                    let h = 0.01;
                    let mut lims = vec![0.0; n_modes * n_t * stride];
                    for (i, l) in lims.iter_mut().enumerate() {
                        let (mi, rest) = (i / (n_t * stride), i % (n_t * stride));
                        let (ti, sl) = (rest / stride, rest % stride);
                        let t = ti as f64 * h;
                        let kink = 0.05 + 0.37 * sl as f64 + 0.11 * mi as f64;
                        *l = (2.5 * t).min(kink) - 0.3 * t;
                        if uniform(&mut state) < 0.02 {
                            *l *= 1.0 + 4.0 * f64::EPSILON * (uniform(&mut state) - 0.5);
                        }
                        if uniform(&mut state) < 0.002 {
                            *l = f64::NAN;
                        } else if uniform(&mut state) < 0.002 {
                            *l = f64::INFINITY;
                        }
                    }
                    let mut runs = Vec::new();
                    affine_runs(&lims, n_t, stride, h, &mut runs);
                    let want = affine_runs_by_slot(&lims, n_t, stride, h);
                    assert_eq!(runs, want, "{n_t} times, {stride} slots, {n_modes} modes");
                }
            }
        }
    }

    /// The smooth road's engine as it declares itself (time-free outputs, mode-free limits).
    fn smooth_engine() -> Engine {
        let src = include_str!("../../../model/smooth_road.vbi");
        Engine::from_source(src, "model/smooth_road.vbi").expect("model compiles")
    }

    /// The smooth road's model with the span and the speed constants: every output of its
    /// gradient and Hessian is time-free, so a full request takes the lean path.
    fn smooth_fixed_span() -> Engine {
        let src: String = include_str!("../../../model/smooth_road.vbi")
            .lines()
            .map(|l| {
                if l.starts_with("param L ") {
                    "const L = 40 [m]".to_string()
                } else if l.starts_with("param v ") {
                    "const v = 5 [m/s]".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        Engine::from_source(&src, "smooth_fixed_span.vbi").expect("model compiles")
    }

    /// The lean derivative history and the exact one, or `None` where the lean path declines
    /// (checked against [`history`] by `same_history`).
    fn both_derivs(k: &dyn Kernels, req: &Request<'_>) -> (Option<Vec<f64>>, Vec<f64>) {
        let n = req.times.len() * k.plan().n_outputs(req.order);
        let mut lean = vec![0.0; n];
        let got = derivs_into(k, req, &mut LeanWs::default(), &mut lean).map(|r| {
            r.expect("finite");
            lean
        });
        same_history(k, req, got.as_deref());
        let mut exact = vec![0.0; n];
        exact_into(k, req, &mut Workspace::default(), &mut exact).expect("evaluates");
        if req.wrt.is_some() {
            super::super::mask_wrt(k.plan(), req, &mut exact);
        }
        (got, exact)
    }

    /// The worst difference of each output column relative to that column's largest value
    /// (columns that are 0 in `b` must be 0 in `a`).
    fn worst_by_column(a: &[f64], b: &[f64], n_out: usize) -> f64 {
        let mut w = 0.0f64;
        for o in 0..n_out {
            let col =
                |d: &[f64]| -> Vec<f64> { d.iter().skip(o).step_by(n_out).copied().collect() };
            let (ca, cb) = (col(a), col(b));
            let scale = cb.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if scale == 0.0 {
                assert!(ca.iter().all(|&v| v == 0.0), "output {o}: not 0");
                continue;
            }
            let wc = worst(&ca, &cb);
            if wc > 3e-13 {
                let (mut ti, mut e) = (0, 0.0f64);
                for (i, (x, y)) in ca.iter().zip(&cb).enumerate() {
                    if (x - y).abs() > e {
                        (ti, e) = (i, (x - y).abs());
                    }
                }
                eprintln!(
                    "  column {o}: {wc:.1e} at {ti} ({:e} vs {:e}, scale {scale:e})",
                    ca[ti], cb[ti]
                );
            }
            w = w.max(wc);
        }
        w
    }

    /// A request of [`the_lean_derivatives_are_the_exact_ones_to_rounding`]: the full one, or
    /// the one restricted to the first or the second list of parameters.
    #[derive(Clone, Copy, Debug)]
    enum Wanted {
        Full,
        Wrt(usize),
    }

    #[test]
    fn the_lean_derivatives_are_the_exact_ones_to_rounding() {
        let smooth = smooth_engine();
        let fixed = smooth_fixed_span();
        let models: [(&dyn Kernels, &str); 4] = [
            (&smooth, "compiled"),
            (&smooth.interpreted(), "interpreted"),
            (&fixed, "fixed span, compiled"),
            (&fixed.interpreted(), "fixed span, interpreted"),
        ];
        // I, E, rho, m_s, m_u; and zeta with two of them
        let wrts: [&[usize]; 2] = [&[1, 3, 4, 5, 6], &[2, 4, 6]];
        // (t0, h, n): past the exit L/v = 8 s at a grid point (at the means) and between
        // points, on the span only, and from before the entry (past the exit at the means)
        let grids: [(f64, f64, usize); 4] = [
            (0.0, 0.01, 1001),
            (0.0, 0.013, 900),
            (0.0, 0.005, 700),
            (-0.5, 0.02, 500),
        ];
        use Order::{Gradient as G, Hessian as H};
        use Wanted::{Full, Wrt};
        // Every model, each order on each model, each grid, 1/10/25 modes (1 at the means,
        // more at drawn parameters), the full request (the lean path where the span and the
        // speed are constants, declined where they are parameters) and each restricted one;
        // not their cross product (the exact path, the oracle, is slow in a debug build):
        // (model, grid, modes, order, requests)
        let cases: [(usize, usize, u32, Order, &[Wanted]); 9] = [
            (0, 0, 1, G, &[Full, Wrt(0)]),
            (0, 1, 10, H, &[Wrt(1)]),
            (0, 3, 25, H, &[Wrt(1)]),
            (1, 3, 1, H, &[Full, Wrt(0)]),
            (1, 2, 10, G, &[Wrt(1)]),
            (2, 0, 10, H, &[Full, Wrt(1)]),
            (2, 2, 25, G, &[Full, Wrt(0)]),
            (3, 1, 1, G, &[Full, Wrt(1)]),
            (3, 3, 10, H, &[Full, Wrt(0)]),
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for (m, g, modes, order, wanted) in cases {
            let (k, what) = models[m];
            let (t0, h, n) = grids[g];
            let plan = k.plan();
            let names: Vec<&str> = plan.params.iter().map(|q| q.name.as_ref()).collect();
            let full_lean = !names.contains(&"L");
            let wrt_of = |w: &[usize]| -> Vec<usize> {
                // the parameters by their place in the smooth road's list
                let all = ["L", "I", "zeta", "E", "rho", "m_s", "m_u", "v"];
                w.iter()
                    .filter_map(|&i| names.iter().position(|n| *n == all[i]))
                    .collect()
            };
            let times: Vec<f64> = (0..n).map(|i| t0 + i as f64 * h).collect();
            let p: Vec<f64> = plan
                .means()
                .iter()
                .map(|&m| {
                    m * if modes == 1 {
                        1.0
                    } else {
                        0.8 + 0.4 * uniform(&mut state)
                    }
                })
                .collect();
            let n_out = plan.n_outputs(order);
            let base = Request::new(&p, 13.0, &times, modes).with_order(order);
            for &want in wanted {
                let wrt = match want {
                    Full => None,
                    Wrt(i) => Some(wrt_of(wrts[i])),
                };
                let req = match &wrt {
                    None => base,
                    Some(w) => base.with_wrt(w),
                };
                let case = format!("{what} {want:?} {wrt:?} {order:?} {t0} {h} {modes}");
                if wrt.is_none() && !full_lean {
                    // the outputs read t (by L): the lean path declines the full request
                    let mut out = vec![0.0; n * n_out];
                    let got = derivs_into(k, &req, &mut LeanWs::default(), &mut out);
                    assert!(got.is_none(), "{case}: declined");
                    continue;
                }
                let (lean, exact) = both_derivs(k, &req);
                let lean = lean.expect("the lean path applies");
                let w = worst_by_column(&lean, &exact, n_out);
                eprintln!("{case}: {w:.1e}");
                assert!(w < 1e-12, "{case}: {w:e}");
            }
        }
    }

    #[test]
    fn what_the_lean_derivatives_do_not_cover_goes_to_the_exact_path() {
        let k = smooth_engine();
        let p = k.plan().means();
        let uniform: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let wrt = [1, 3, 4];
        let mut ws = LeanWs::default();
        let req = Request::new(&p, 20.0, &uniform, 5)
            .with_order(Order::Gradient)
            .with_wrt(&wrt);
        let mut g = vec![0.0; 50 * k.plan().n_outputs(Order::Gradient)];
        assert!(derivs_into(&k, &req, &mut ws, &mut g).is_some());
        // not uniform
        let mut bent = uniform.clone();
        bent[7] += 0.03;
        let req_bent = req.with_params(&p);
        let req_bent = Request {
            times: &bent,
            ..req_bent
        };
        assert!(derivs_into(&k, &req_bent, &mut ws, &mut g).is_none());
        // the value, a road, outputs that read t (by L, the full request)
        assert!(derivs_into(&k, &req.with_order(Order::Value), &mut ws, &mut g).is_none());
        let road = crate::road::Profile::new(vec![0.3], vec![1e-3], vec![0.2]).expect("valid");
        assert!(derivs_into(&k, &req.with_road(Some(&road)), &mut ws, &mut g).is_none());
        let full = Request::new(&p, 20.0, &uniform, 5).with_order(Order::Gradient);
        assert!(derivs_into(&k, &full, &mut ws, &mut g).is_none());
        let by_l = [0, 1];
        assert!(derivs_into(&k, &full.with_wrt(&by_l), &mut ws, &mut g).is_none());
        // and through evaluate: the non-uniform grid's history is the exact path's
        let via = crate::evaluate(&k, &req_bent).expect("evaluates");
        let exact = crate::oracle::evaluate_exact(&k, &req_bent).expect("evaluates");
        assert_eq!(via.data, exact.data);
    }

    #[test]
    fn outputs_whose_slopes_are_combinations_are_summed_as_them() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let n_rows = 12;
        let n_sel = 8;
        // the slopes `[row][output]`
        let mut a = vec![0.0; n_rows * n_sel];
        for t in 0..n_rows {
            let mut u = || 0.5 + uniform(&mut state);
            let a0 = u();
            // in row 3 outputs 0 and 1 nearly cancel in output 5
            let a1 = if t == 3 { -a0 * (1.0 - 1e-3) } else { u() };
            let row = &mut a[t * n_sel..(t + 1) * n_sel];
            row[0] = a0;
            row[1] = a1;
            row[2] = a1 * 3.5;
            row[3] = a0 * 2.0 + a1 * 3.0;
            // 4 stays 0
            row[5] = a0 + a1;
            row[6] = u();
            // proportional but for 1e-10 in one row: not to rounding
            row[7] = a0 * -0.25 * if t == 7 { 1.0 + 1e-10 } else { 1.0 };
        }
        let mut deps = Deps::default();
        deps.split(n_rows, &a, n_sel);
        assert_eq!(deps.direct, [0, 1, 5, 6, 7]);
        assert!(matches!(deps.of[2], Dep::Comb(..)));
        assert!(matches!(deps.of[3], Dep::Comb(..)));
        assert!(matches!(deps.of[4], Dep::Comb(c0, c1) if c0 == c1));
        // one term per row, its amplitudes `base * slopes`: every output summed, and the
        // direct ones alone
        let c = |re: f64, im: f64| Complex64::new(re, im);
        let n_t = 70;
        let mut terms = Vec::new();
        let mut amps = Vec::new();
        let mut damps = Vec::new();
        for t in 0..n_rows {
            let base = c(uniform(&mut state), uniform(&mut state));
            let row = &a[t * n_sel..(t + 1) * n_sel];
            amps.extend(row.iter().map(|&x| base * x));
            damps.extend(deps.direct.iter().map(|&s| base * row[s]));
            terms.push(PTerm {
                n0: 0,
                n1: n_t,
                origin: 0,
                pow: (t % 2) as u32,
                rate: c(-0.01 * uniform(&mut state), 0.3 * uniform(&mut state)),
                amps: t * n_sel,
            });
        }
        let mut bws = BasisWs::default();
        let mut all = vec![0.0; n_sel * n_t];
        sum_pterms(&terms, &amps, n_sel, &mut bws, &mut all);
        let nd = deps.direct.len();
        for (i, t) in terms.iter_mut().enumerate() {
            t.amps = i * nd;
        }
        let mut direct = vec![0.0; nd * n_t];
        sum_pterms(&terms, &damps, nd, &mut bws, &mut direct);
        let mut got = Vec::new();
        for s in 0..n_sel {
            deps.output(s, &direct, n_t, &mut got);
            let want = &all[s * n_t..(s + 1) * n_t];
            if deps.direct.contains(&s) {
                assert_eq!(got, want, "output {s}");
                continue;
            }
            if s == 4 {
                assert!(got.iter().all(|&v| v == 0.0));
                continue;
            }
            let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in got.iter().zip(want) {
                assert!((x - y).abs() <= 1e-14 * scale, "output {s}: {x} vs {y}");
            }
        }
    }
}
