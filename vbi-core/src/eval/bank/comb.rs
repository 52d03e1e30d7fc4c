//! The value-only superposition `sum_k Re(b_k Z(t, w_k))` on a uniform grid as sums of
//! exponentials in the time index, the comb of the road's rates summed by an inverse FFT
//! (Monte Carlo's path: [`super::Bank::for_sum`]).
//!
//! The grid (step `h`) is split into runs `[n0, n1)` on which every limit is affine in the time
//! index and the outer map constant ([`super::matrix::affine_runs`]). On a run, a component free
//! of powers of `t` and `tau` contributes at time index `n0 + n`, for harmonic `w_k`,
//!
//! ```text
//! f0 c_k exp(i w_k y0) exp((rho + i w_k dy) n)
//! ```
//!
//! with `f0` the mode part at the run's start (`exp(ph_m + rt_m t0 + ra_m lim0)`, times the
//! outer map and the side's sign), `c_k` the component's coefficient over its rate in `tau`
//! (`ra_m + i w_k b_r`) times the weight `b_k`, `rho = rt_m h + ra_m d` the mode part's rate per
//! step (`d` the limit's step), `y0 = c_r + a_r t0 + b_r lim0` and `dy = a_r h + b_r d` the road
//! part's phase at the start and its step. Three kinds of terms:
//!
//! - `dy = 0` (a limit that stays put: the lower limit `0`, the upper limit `L/v` after the
//!   vehicle's exit): every harmonic has the rate `rho`, so the term is one exponential of
//!   amplitude `f0 sum_k c_k exp(i w_k y0)`: the homogeneous parts of all the harmonics merge
//!   into one term per mode and branch;
//! - the comb: where `2 pi / (dw |dy|)` is an integer `M` (`dw` the harmonics' spacing; the
//!   paper's `dw v h = 2 pi / 1600`) and a term's rate is `i 2 pi m / M` to within a phase
//!   drift of [`DRIFT`] over the run, its amplitude goes to bin `m mod M`, and the run is one
//!   inverse DFT of length `M` (`rustfft`), or, where the bins are few, a sum of their
//!   exponentials (the cheaper by [`FFT_COST`]);
//! - anything else (a grid or speed off the comb): merged rate by rate (to
//!   [`super::matrix::RATE_QUANTUM`]) and summed by recurrence, as the matrix form does.
//!
//! Only real parts are kept, so a rate with a negative imaginary part is replaced by its
//! conjugate (and its amplitude too), which halves the distinct rates. The cells where the
//! closed form cancels are corrected with the series ([`super::correct`]). What depends on the
//! sample (coefficients, rates, amplitudes) is computed per evaluation; the FFT plans, the
//! phases `exp(i w_k y0)` and the buffers are kept in [`CombWs`].

use std::collections::HashMap;
use std::sync::Arc;

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

use super::matrix::{affine_runs, merge_term};
use super::{zero_c, Bank};
use crate::lower::plan::Order;

/// The largest phase error (radians over a run) a term may take by moving its rate onto the
/// comb `2 pi m / M`; above it the term is summed by recurrence at its own rate. Rounding of
/// the rates alone (a few ulps of rates of order 1, over up to a few thousand steps) stays
/// well below it.
pub(super) const DRIFT: f64 = 1e-12;

/// An inverse FFT of length `M` is taken for a run of `len` points with `nnz` non-zero bins
/// when `nnz len >= FFT_COST M log2(M)`; otherwise the bins are summed by recurrence. (On the
/// paper's case, callgrind: rustfft's 1600-point inverse FFT about 43 000 instructions, a
/// recurrence step about 10, so 0.25 steps per unit of `M log2 M`; 0.5 leaves a margin.)
pub(super) const FFT_COST: f64 = 0.5;

/// The longest comb period taken (longer ones are summed by recurrence).
const MAX_M: usize = 1 << 18;

/// Whether [`superpose`] applies to the bank: values only, a uniform grid, no outer expression
/// that reads `r`, every road component free of powers of `t` and `tau`.
pub(super) fn applies(b: &Bank<'_>) -> bool {
    b.order == Order::Value
        && b.step.is_some()
        && b.modes.iter().all(|md| {
            !md.outer_road.iter().any(|&x| x)
                && md
                    .templates
                    .iter()
                    .all(|tp| tp.comps.iter().all(|c| c.tau_pow == 0 && c.t_pow == 0))
        })
}

/// An inverse FFT plan of one length.
#[derive(Clone)]
struct Plan {
    len: usize,
    fft: Arc<dyn Fft<f64>>,
}

/// What [`superpose`] keeps between evaluations (a Monte Carlo worker's samples).
#[derive(Default, Clone)]
pub(crate) struct CombWs {
    plans: Vec<Plan>,
    /// `exp(i w_k y0)` for the harmonics `w` and phase `y0`: `(w, y0, values)`.
    phases: Vec<(Vec<f64>, f64, Vec<Complex64>)>,
    /// The coefficients `c_k` of every (mode, template, component), harmonics innermost.
    g: Vec<Complex64>,
    /// The bins of the comb (and the FFT's buffer), its scratch.
    bins: Vec<Complex64>,
    scratch: Vec<Complex64>,
    /// Terms `(rate, amplitude)` summed by recurrence, and their index by quantized rate.
    terms: Vec<(Complex64, Complex64)>,
    bucket: HashMap<(i64, i64), usize>,
    /// What the last evaluation did (for the tests).
    pub(super) last: Counts,
}

/// How the terms of one evaluation were summed.
#[derive(Default, Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Counts {
    /// Terms put into the bins of a comb.
    pub(super) binned: usize,
    /// Inverse FFTs taken.
    pub(super) ffts: usize,
    /// Exponentials summed by recurrence (merged terms, and bins where no FFT was taken).
    pub(super) recurrences: usize,
}

impl std::fmt::Debug for CombWs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CombWs")
            .field(
                "plans",
                &self.plans.iter().map(|p| p.len).collect::<Vec<_>>(),
            )
            .field("phases", &self.phases.len())
            .finish_non_exhaustive()
    }
}

impl CombWs {
    /// The inverse FFT of length `m`, planned once.
    fn plan(&mut self, m: usize) -> Arc<dyn Fft<f64>> {
        if let Some(p) = self.plans.iter().find(|p| p.len == m) {
            return p.fft.clone();
        }
        let fft = FftPlanner::new().plan_fft_inverse(m);
        if self.plans.len() >= 4 {
            self.plans.remove(0);
        }
        self.plans.push(Plan {
            len: m,
            fft: fft.clone(),
        });
        fft
    }

    /// The index in [`CombWs::phases`] of `exp(i w_k y0)`, computed if it is new.
    fn phases_of(&mut self, w: &[f64], y0: f64) -> usize {
        if let Some(i) = self
            .phases
            .iter()
            .position(|(cw, y, _)| *y == y0 && cw.as_slice() == w)
        {
            return i;
        }
        if self.phases.len() >= 8 {
            self.phases.remove(0);
        }
        let vals = w
            .iter()
            .map(|&wk| (Complex64::new(0.0, wk) * y0).exp())
            .collect();
        self.phases.push((w.to_vec(), y0, vals));
        self.phases.len() - 1
    }

    /// [`add_term`] into its terms.
    fn add_term(&mut self, rate: Complex64, amp: Complex64) {
        add_term(&mut self.terms, &mut self.bucket, rate, amp);
    }
}

/// Adds the term `amp exp(rate n)` to `terms` (its conjugate if `rate` has a negative imaginary
/// part: the same real part), merged with a term of the same rate (`bucket` indexes them by
/// quantized rate).
fn add_term(
    terms: &mut Vec<(Complex64, Complex64)>,
    bucket: &mut HashMap<(i64, i64), usize>,
    rate: Complex64,
    amp: Complex64,
) {
    let (rate, amp) = if rate.im < 0.0 {
        (rate.conj(), amp.conj())
    } else {
        (rate, amp)
    };
    merge_term(terms, bucket, rate, amp);
}

/// `x.round()` without the call to the C library (the baseline x86-64 has no rounding
/// instruction): the same but at ties (`x` half-way between integers, never binned: half a
/// comb step off the comb) and where `x + 1/2` rounds up (within an ulp of a tie).
#[inline]
fn nearest(x: f64) -> f64 {
    // 2^52: at and above it every f64 is an integer
    if x.abs() < 4_503_599_627_370_496.0 {
        (x + 0.5f64.copysign(x)) as i64 as f64
    } else {
        x
    }
}

/// The bin of the comb of period `m` that rate index `q` (an integer) falls in: `q mod m`.
#[inline]
fn bin(q: f64, m: usize) -> usize {
    let (q, m) = (q as i64, m as i64);
    // without a division where `q` is already in range (the most)
    if (0..m).contains(&q) {
        q as usize
    } else {
        q.rem_euclid(m) as usize
    }
}

/// The spacing of the harmonics `w` if they are (to rounding) multiples of one: the smallest
/// of `|w_0|` and the gaps between neighbours. Whether they are multiples is left to the
/// drift test of each term.
fn spacing(w: &[f64]) -> f64 {
    let first = w.first().map_or(f64::INFINITY, |v| v.abs());
    w.windows(2)
        .map(|p| (p[1] - p[0]).abs())
        .filter(|d| *d > 0.0)
        .fold(first, f64::min)
}

/// `M = 2 pi / (dw |dy|)` if it is an integer (to `1e-9`) of at most [`MAX_M`].
fn comb_period(dw: f64, dy: f64) -> Option<usize> {
    let m = std::f64::consts::TAU / (dw * dy).abs();
    let r = m.round();
    (m.is_finite() && r >= 1.0 && r <= MAX_M as f64 && (m - r).abs() <= 1e-9 * m)
        .then_some(r as usize)
}

/// Terms of [`sum_terms`] advanced together.
const LANES: usize = 4;

/// Adds `sum_(rate, amp) Re(amp exp(rate n))` over `n = 0..out.len()` into `out`, each
/// exponential by recurrence, re-anchored every 64 steps. [`LANES`] terms are advanced together
/// (independent recurrences, not one chain of multiplications), and each `out[n]` receives the
/// terms in their order, so that the sums are those of one term after another.
fn sum_terms(terms: &[(Complex64, Complex64)], out: &mut [f64]) {
    for group in terms.chunks(LANES) {
        let mut step = [zero_c(); LANES];
        let mut v = [zero_c(); LANES];
        for (l, &(rate, amp)) in group.iter().enumerate() {
            step[l] = rate.exp();
            v[l] = amp;
        }
        let k = group.len();
        for (m, o) in out.iter_mut().enumerate() {
            if m > 0 {
                if m % 64 == 0 {
                    for (vl, &(rate, amp)) in v.iter_mut().zip(group) {
                        *vl = amp * (rate * m as f64).exp();
                    }
                } else {
                    for (vl, s) in v[..k].iter_mut().zip(&step) {
                        *vl *= s; // the operations of `*vl * s`
                    }
                }
            }
            for vl in &v[..k] {
                *o += vl.re;
            }
        }
    }
}

/// `c_k = comp(w_k) / (ra_m + i w_k b_r) b_k` for the harmonics `w` and weights `b`, pushed
/// onto `g`
/// (the leading coefficient of `q_coefs(ra, 0)`, `1 / ra`, without the rest; zero where the
/// rate vanishes: by the series, in the corrections). For a component of the road and its rate
/// (two coefficients) on real numbers, the operations of [`super::TComp::at`],
/// [`Complex64::inv`] and the products in their order (the same numbers), so that the loop is
/// straight-line code.
fn coefficients(
    comp: &super::TComp,
    ra_m: Complex64,
    b_r: f64,
    w: &[f64],
    weights: &[Complex64],
    g: &mut Vec<Complex64>,
) {
    let harmonics = w.iter().zip(weights);
    let &[c0, c1] = comp.coefs.as_slice() else {
        g.extend(harmonics.map(|(&wk, bk)| {
            let ra = ra_m + Complex64::new(0.0, wk * b_r);
            if ra.norm_sqr() == 0.0 {
                zero_c()
            } else {
                comp.at(wk) * ra.inv() * bk
            }
        }));
        return;
    };
    // Horner's rule from 0: its first step 0 (i w) + c1 is c1 + 0 (for a finite w)
    let (c1r, c1i) = (c1.re + 0.0, c1.im + 0.0);
    g.extend(harmonics.map(|(&wk, bk)| {
        // comp(w) = c1 (i w) + c0
        let ar = (c1r * 0.0 - c1i * wk) + c0.re;
        let ai = (c1r * wk + c1i * 0.0) + c0.im;
        // ra = ra_m + i w b_r and its inverse
        let (rr, ri) = (ra_m.re + 0.0, ra_m.im + wk * b_r);
        let n2 = rr * rr + ri * ri;
        let (ir, ii) = (rr / n2, -ri / n2);
        // comp(w) / ra, times b
        let (pr, pi) = (ar * ir - ai * ii, ar * ii + ai * ir);
        let v = Complex64::new(pr * bk.re - pi * bk.im, pr * bk.im + pi * bk.re);
        if n2 == 0.0 {
            zero_c()
        } else {
            v
        }
    }));
}

/// `sum_k Re(weights[k] Z(t, w_k))` at every time (the bank's value output), by the sums of
/// exponentials of the module's documentation. Needs [`applies`].
pub(super) fn superpose(
    b: &Bank<'_>,
    w: &[f64],
    weights: &[Complex64],
    ws: &mut CombWs,
) -> Vec<f64> {
    let (n_t, n_lim, nk) = (b.t.len(), b.n_lim, w.len());
    let h = b.step.expect("a uniform grid");
    let mut out = vec![0.0; n_t];
    ws.last = Counts::default();
    // c_k of every (mode, template, component): comp(w_k) / (ra_m + i w_k b_r) b_k
    ws.g.clear();
    for md in &b.modes {
        for tp in &md.templates {
            for comp in &tp.comps {
                coefficients(comp, tp.m[1], tp.r[1], w, weights, &mut ws.g);
            }
        }
    }
    let dw = spacing(w);
    for (n0, n1) in affine_runs(b) {
        let len = n1 - n0;
        let t0 = b.t[n0];
        ws.terms.clear();
        ws.bucket.clear();
        // the comb of this run: (M, 2 pi / M), bins used
        let mut comb: Option<(usize, f64)> = None;
        let mut binned = false;
        let mut g_at = 0;
        for md in &b.modes {
            let a0 = md.a_row(n0);
            for tp in &md.templates {
                let [rt, ra, ph] = tp.m;
                let r = tp.r;
                // the component coefficients of this template
                let g_tp = g_at;
                g_at += tp.comps.len() * nk;
                for (side, slot) in [tp.hi, tp.lo].into_iter().enumerate() {
                    let sign = if side == 0 { 1.0 } else { -1.0 };
                    let lim0 = md.lims[n0 * n_lim + slot];
                    let d = if len > 1 {
                        md.lims[(n0 + 1) * n_lim + slot] - lim0
                    } else {
                        0.0
                    };
                    let e0 = (ph + rt * t0 + ra * lim0).exp();
                    let rho = rt * h + ra * d;
                    let y0 = r[2] + r[0] * t0 + r[1] * lim0;
                    let dy = r[0] * h + r[1] * d;
                    let phases = (y0 != 0.0).then(|| ws.phases_of(w, y0));
                    for (ci, comp) in tp.comps.iter().enumerate() {
                        let f0 = e0 * (sign * a0[comp.slot]);
                        if f0 == zero_c() {
                            continue;
                        }
                        let g = g_tp + ci * nk..g_tp + (ci + 1) * nk;
                        if dy == 0.0 {
                            // one rate for every harmonic
                            let s = match phases {
                                None => ws.g[g].iter().sum::<Complex64>(),
                                Some(i) => {
                                    let e = &ws.phases[i].2;
                                    ws.g[g].iter().zip(e).map(|(c, e)| c * e).sum()
                                }
                            };
                            ws.add_term(rho, f0 * s);
                            continue;
                        }
                        // on the comb where it is one, else merged rate by rate
                        let period = match comb {
                            Some((m, _)) if comb_period(dw, dy) == Some(m) => Some(comb.unwrap()),
                            Some(_) => None,
                            None => comb_period(dw, dy).map(|m| {
                                comb = Some((m, std::f64::consts::TAU / m as f64));
                                ws.bins.clear();
                                ws.bins.resize(m, zero_c());
                                comb.unwrap()
                            }),
                        };
                        let steps = (len - 1) as f64;
                        let e = phases.map(|i| ws.phases[i].2.as_slice());
                        let (terms, bucket) = (&mut ws.terms, &mut ws.bucket);
                        let mut n_binned = 0;
                        for (kk, (&wk, &c)) in w.iter().zip(&ws.g[g]).enumerate() {
                            if c == zero_c() {
                                continue;
                            }
                            let amp = match e {
                                None => f0 * c,
                                Some(e) => f0 * c * e[kk],
                            };
                            let rate = rho + Complex64::new(0.0, wk * dy);
                            if let Some((m, theta)) = period {
                                let q = nearest(rate.im / theta);
                                let drift = ((rate.im - q * theta).abs() + rate.re.abs()) * steps;
                                if drift <= DRIFT {
                                    ws.bins[bin(q, m)] += amp;
                                    n_binned += 1;
                                    continue;
                                }
                            }
                            add_term(terms, bucket, rate, amp);
                        }
                        ws.last.binned += n_binned;
                        binned |= n_binned > 0;
                    }
                }
            }
        }
        let out_run = &mut out[n0..n1];
        if let (Some((m, theta)), true) = (comb, binned) {
            let nnz = ws.bins.iter().filter(|v| **v != zero_c()).count();
            if (nnz * len) as f64 >= FFT_COST * m as f64 * (m as f64).log2() {
                let fft = ws.plan(m);
                ws.scratch.resize(fft.get_inplace_scratch_len(), zero_c());
                fft.process_with_scratch(&mut ws.bins, &mut ws.scratch);
                ws.last.ffts += 1;
                for (n, o) in out_run.iter_mut().enumerate() {
                    *o += ws.bins[n % m].re;
                }
            } else {
                let on_comb: Vec<(Complex64, Complex64)> = ws
                    .bins
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v != zero_c())
                    .map(|(q, &v)| (Complex64::new(0.0, theta * q as f64), v))
                    .collect();
                ws.last.recurrences += on_comb.len();
                sum_terms(&on_comb, out_run);
            }
        }
        ws.last.recurrences += ws.terms.len();
        sum_terms(&ws.terms, out_run);
    }
    super::correct(b, w, |kk, ti, v| out[ti] += (weights[kk] * v).re);
    out
}

#[cfg(test)]
mod tests {
    use super::super::{Bank, BankWs};
    use super::{bin, nearest, Counts};
    use crate::eval::declares::Declares;
    use crate::eval::Request;
    use crate::road::{Profile, Psd, SynthesisOptions};
    use crate::Engine;
    use num_complex::Complex64;

    fn rough() -> Engine {
        let src = include_str!("../../../../model/rough_road.vbi");
        Engine::from_source(src, "model/rough_road.vbi").expect("model compiles")
    }

    /// The paper's profile with `n` harmonics (period 2 L = 80 m), phases from `seed`.
    fn road(n: usize, seed: u64) -> Profile {
        let mut opts = SynthesisOptions::for_span(40.0, seed);
        opts.n_harmonics = n;
        Profile::synthesize(&Psd::paper(), &opts).expect("profile")
    }

    /// The sums of exponentials against the exact path (the matrix form's rates merged over
    /// every harmonic, summed by recurrence): the largest difference over the largest value,
    /// and what the fast path did.
    ///
    /// The fast path is taken with `Declares` both ways (the outer map probed at every time,
    /// and once per mode, as the engine itself does); the exact path with the engine (probed at
    /// every time).
    /// The larger of the two differences is returned, and the counts of the second.
    fn fast_vs_exact(p: &[f64], times: &[f64], modes: u32, road: &Profile) -> (f64, Counts) {
        let e = rough();
        let req = Request::new(p, 20.0, times, modes);
        let weights: Vec<Complex64> = road
            .harmonics()
            .map(|(_, amp, phase)| Complex64::from_polar(amp, -phase))
            .collect();
        let exact = Bank::new(&e, &req).expect("bank");
        assert!(!exact.comb && exact.matrix.is_some() && !exact.outer_const);
        let want = exact.superpose(road.w(), &weights, false, &mut BankWs::default());
        let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        assert!(
            Bank::for_sum(&e, &req, &BankWs::default())
                .expect("bank")
                .outer_const
        );
        let mut worst = 0.0f64;
        let mut counts = Counts::default();
        for once in [false, true] {
            let k = &Declares {
                engine: rough(),
                mode_free: once,
                time_free: once,
            };
            let mut ws = BankWs::default();
            let fast = Bank::for_sum(k, &req, &ws).expect("bank");
            assert!(fast.comb, "the sums of exponentials apply");
            assert_eq!(fast.outer_const, once);
            let got = fast.superpose(road.w(), &weights, false, &mut ws);
            counts = ws.comb.last;
            let err = got
                .iter()
                .zip(&want)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            worst = worst.max(err / scale);
        }
        (worst, counts)
    }

    /// [`coefficients`] gives the numbers of the complex arithmetic it unrolls, bit for bit
    /// (a zero's sign aside), for two coefficients and for others, and zero where the rate
    /// vanishes.
    #[test]
    fn the_unrolled_coefficients_are_the_complex_arithmetics() {
        use super::super::TComp;
        use super::{coefficients, zero_c};
        let c = |re: f64, im: f64| Complex64::new(re, im);
        let w: Vec<f64> = (0..97).map(|k| 0.0785 * k as f64 - 1.3).collect();
        let weights: Vec<Complex64> = (0..97)
            .map(|k| Complex64::from_polar(1e-3 / (1.0 + k as f64), 0.37 * k as f64))
            .collect();
        let coefs = [
            vec![c(7.2e7, 0.0), c(960.0 * 5.0, 0.0)],
            vec![c(-3.1, 0.25), c(0.0, -1e-3)],
            vec![c(2.0, -1.0)],
            vec![c(1.0, 0.5), c(-2.0, 0.1), c(0.3, 0.0)],
        ];
        // the last rate vanishes at w = 0.2 (b_r = 5, ra_m = -1 i)
        for (coefs, ra_m, b_r) in [
            (&coefs[0], c(0.3, 24.0), 5.0),
            (&coefs[1], c(-0.02, -3.3), -2.5),
            (&coefs[2], c(1.5, 0.0), 1.0),
            (&coefs[3], c(0.0, -1.0), 5.0),
            (&coefs[0], c(0.0, -1.0), 5.0),
        ] {
            let comp = TComp {
                slot: 0,
                coefs: coefs.clone(),
                t_pow: 0,
                tau_pow: 0,
            };
            let mut w = w.clone();
            w.push(0.2);
            let mut weights = weights.clone();
            weights.push(c(0.5, 0.5));
            let mut got = vec![c(f64::NAN, f64::NAN)];
            coefficients(&comp, ra_m, b_r, &w, &weights, &mut got);
            // pushed after what was there
            assert!(got.remove(0).re.is_nan() && got.len() == w.len());
            for ((g, &wk), bk) in got.iter().zip(&w).zip(&weights) {
                let ra = ra_m + Complex64::new(0.0, wk * b_r);
                let want = if ra.norm_sqr() == 0.0 {
                    zero_c()
                } else {
                    comp.at(wk) * ra.inv() * bk
                };
                assert!(
                    g.re == want.re && g.im == want.im,
                    "w {wk}: {g} against {want}"
                );
                if ra.norm_sqr() == 0.0 {
                    assert_eq!(*g, zero_c());
                }
            }
            assert!(got.iter().all(|g| g.re.is_finite() && g.im.is_finite()));
        }
    }

    /// [`nearest`] is `round` but at ties, and [`bin`] is `rem_euclid`, on integers, values
    /// near them (the rates the comb takes), large and non-finite values.
    #[test]
    fn nearest_and_bin_are_round_and_rem_euclid() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.3,
            -0.3,
            0.7,
            -0.7,
            2.0f64.powi(52),
            -2.0f64.powi(60),
        ];
        xs.extend([1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY]);
        for q in -3300i32..3300 {
            let q = f64::from(q);
            for d in [
                0.0, 1e-13, -1e-13, 1e-9, -1e-9, 0.25, -0.25, 0.4999999, -0.4999999,
            ] {
                xs.push(q + d);
            }
        }
        for x in xs {
            let (got, want) = (nearest(x), x.round());
            assert!(got == want, "nearest({x:e}) = {got:e}, round {want:e}");
        }
        assert!(nearest(f64::NAN).is_nan());
        for m in [1usize, 7, 1600] {
            for q in -5000i64..5000 {
                assert_eq!(
                    bin(q as f64, m) as i64,
                    q.rem_euclid(m as i64),
                    "{q} mod {m}"
                );
            }
        }
    }

    /// Parameters away from the means (E, rho, m_s, k_t, C_t by a few percent).
    fn params(e: &Engine) -> Vec<f64> {
        let plan = e.plan();
        let mut p = plan.means();
        for (name, f) in [
            ("E", 1.04),
            ("rho", 0.97),
            ("m_s", 1.06),
            ("k_t", 0.95),
            ("C_t", 1.08),
        ] {
            p[plan.param_index(name).expect("parameter")] *= f;
        }
        p
    }

    /// The paper's case: dw v h = 2 pi / 1600, 240 harmonics, 10 modes, and past the
    /// vehicle's exit (t to 12 s: a second run on which every rate is a mode's own).
    #[test]
    fn the_comb_by_fft_matches_the_exact_path_on_the_papers_case() {
        let p = params(&rough());
        for t_end in [800usize, 1200] {
            let times: Vec<f64> = (0..=t_end).map(|k| k as f64 * 0.01).collect();
            let (err, counts) = fast_vs_exact(&p, &times, 10, &road(240, 5));
            assert!(err < 1e-12, "t to {}: {err:e}", times[t_end]);
            // every road term of the crossing on the comb, one FFT; by recurrence only the
            // homogeneous parts (one per mode and branch) and, after the exit, the modes'
            // free vibration
            assert_eq!(counts.ffts, 1, "{counts:?}");
            assert_eq!(counts.binned, 10 * 4 * 240, "{counts:?}");
            let runs = if t_end > 800 { 2 } else { 1 };
            assert!(counts.recurrences <= runs * 10 * 2, "{counts:?}");
        }
    }

    /// A grid off the comb (h = 0.013 s: 2 pi / (dw v h) = 1230.8 is not an integer): every
    /// term by recurrence at its own rate, merged where rates agree.
    #[test]
    fn off_the_comb_the_merged_rates_match_the_exact_path() {
        let p = params(&rough());
        let times: Vec<f64> = (0..=615).map(|k| k as f64 * 0.013).collect();
        let (err, counts) = fast_vs_exact(&p, &times, 10, &road(240, 6));
        assert!(err < 1e-12, "{err:e}");
        assert_eq!((counts.binned, counts.ffts), (0, 0), "{counts:?}");
        assert!(counts.recurrences > 240, "{counts:?}");
    }

    /// Few harmonics on a long period (M = 16000 for h = 0.001 s): the bins are summed by
    /// recurrence, cheaper there than an FFT of length M.
    #[test]
    fn few_bins_on_a_long_comb_are_summed_without_an_fft() {
        let p = params(&rough());
        let times: Vec<f64> = (0..=400).map(|k| k as f64 * 0.001).collect();
        let (err, counts) = fast_vs_exact(&p, &times, 3, &road(6, 7));
        assert!(err < 1e-12, "{err:e}");
        assert_eq!(counts.ffts, 0, "{counts:?}");
        assert_eq!(counts.binned, 3 * 4 * 6, "{counts:?}");
    }
}
