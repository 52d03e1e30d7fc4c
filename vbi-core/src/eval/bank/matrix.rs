//! The value-only bank as matrix products (order 0).
//!
//! Every road component of every mode is a *row*: a function of time `f(t)` (the outer map, the
//! powers of `t` and of the limit, the mode part of the exponential at that limit) times a
//! coefficient that depends on the harmonic (the component's coefficient times the Horner
//! coefficient of `Q_p`, both functions of `rate_tau = ra_m + i w b_r`), times the road part
//! `G(t, w) = exp(i w (c_r + a_r t + b_r lim(t)))`, which rows along the same limit share:
//!
//! ```text
//! Z(t, w_k) = sum_keys G_key(t, w_k) sum_rows coef_row(w_k) f_row(t)
//! ```
//!
//! so for each key the harmonic-by-harmonic responses are one complex matrix product
//! `Coef (K x rows) . F (rows x times)`, and a weighted sum over harmonics
//! `sum_k b_k Z(t, w_k)` is `sum_rows f_row(t) [(b . Coef)' G](row, t)`. The products go to
//! `matrixmultiply` through `nalgebra`. Where `|rate_tau| (hi - lo)` is small the closed form
//! cancels; those few (row, harmonic, time) cells are corrected with the series.

use std::collections::HashMap;

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::{along, q_coefs, zero_c, Bank, MAX_POW};

/// A complex matrix as its real and imaginary parts.
#[derive(Clone, Debug)]
pub(super) struct CMat {
    re: DMatrix<f64>,
    im: DMatrix<f64>,
}

impl CMat {
    fn zeros(r: usize, c: usize) -> Self {
        CMat {
            re: DMatrix::zeros(r, c),
            im: DMatrix::zeros(r, c),
        }
    }

    fn set(&mut self, i: usize, j: usize, v: Complex64) {
        self.re[(i, j)] = v.re;
        self.im[(i, j)] = v.im;
    }

    fn get(&self, i: usize, j: usize) -> Complex64 {
        Complex64::new(self.re[(i, j)], self.im[(i, j)])
    }

    /// `a . b` (four real products).
    fn mul(a: &CMat, b: &CMat) -> CMat {
        let mut c = CMat::zeros(a.re.nrows(), b.re.ncols());
        c.re.gemm(1.0, &a.re, &b.re, 0.0);
        c.re.gemm(-1.0, &a.im, &b.im, 1.0);
        c.im.gemm(1.0, &a.re, &b.im, 0.0);
        c.im.gemm(1.0, &a.im, &b.re, 1.0);
        c
    }
}

/// Where a row comes from.
#[derive(Clone, Copy, Debug)]
struct Row {
    mode: usize,
    template: usize,
    comp: usize,
    /// The index into the Horner coefficients of `Q_p` (power `p - n` of the limit).
    n: usize,
}

/// The rows along one limit (one road part).
#[derive(Clone, Debug)]
struct Key {
    slot: usize,
    /// `[a_r, b_r, c_r]`.
    r: [f64; 3],
    /// The mode whose limits define the road part.
    mode: usize,
    rows: Vec<Row>,
    /// `f_row(t)`, rows by times.
    f: CMat,
    /// Whether the road part is 1 for every harmonic and time (`c_r + a_r t + b_r lim(t) = 0`,
    /// say a lower limit of 0 with `r(v tau)`).
    unit: bool,
}

/// Road parts kept between evaluations (a Monte Carlo worker's samples share them while the
/// harmonics, the road factor's slots and the limits are the same):
/// `(harmonics, [a_r, b_r, c_r], the limit at every time, road part)`.
pub(crate) type RoadCache = Vec<(Vec<f64>, [f64; 3], Vec<f64>, CMat)>;

/// The order-0 bank in matrix form.
#[derive(Clone, Debug)]
pub(super) struct MatrixForm {
    keys: Vec<Key>,
    /// Runs `[n0, n1)` of the time grid on which every limit is affine in the time index and
    /// every outer coefficient constant, when every component is free of powers of `t` and
    /// `tau` (see [`MatrixForm::weighted`]); `None` otherwise.
    runs: Option<Vec<(usize, usize)>>,
}

/// The quantum below which two per-step rates of [`MatrixForm::weighted`] count as one: a few
/// ulps of rates of order 1, so that merging them moves a phase by at most about 1e-11 over a
/// thousand steps.
pub(super) const RATE_QUANTUM: f64 = 1e-14;

/// Adds `amp` to the term of rate `rate` in `terms` (`bucket` indexes them by their rates
/// quantized to [`RATE_QUANTUM`]), or appends the term.
pub(super) fn merge_term(
    terms: &mut Vec<(Complex64, Complex64)>,
    bucket: &mut HashMap<(i64, i64), usize>,
    rate: Complex64,
    amp: Complex64,
) {
    let id = (
        (rate.re / RATE_QUANTUM).round() as i64,
        (rate.im / RATE_QUANTUM).round() as i64,
    );
    match bucket.get(&id) {
        Some(&i) => terms[i].1 += amp,
        None => {
            bucket.insert(id, terms.len());
            terms.push((rate, amp));
        }
    }
}

/// Sign of a row at the upper (0) or lower (1) limit.
fn side_sign(side: usize) -> f64 {
    if side == 0 {
        1.0
    } else {
        -1.0
    }
}

/// Maximal runs `[n0, n1)` of the time grid on which every limit of every mode is affine in the
/// time index and every entry of the outer map constant. (A limit slot that every mode shares,
/// [`super::ModeSetup::shared`], is checked once.)
pub(super) fn affine_runs(b: &Bank<'_>) -> Vec<(usize, usize)> {
    let (n_t, n_lim) = (b.t.len(), b.n_lim);
    let h = b.step.unwrap_or(1.0);
    let tol = 1e-9 * h;
    // the (mode, slot) pairs whose limits are checked
    let own: Vec<(usize, usize)> = b
        .modes
        .iter()
        .enumerate()
        .flat_map(|(mi, md)| {
            (0..n_lim)
                .filter(move |&s| mi == 0 || !md.shared[s])
                .map(move |s| (mi, s))
        })
        .collect();
    let lim = |mi: usize, n: usize, s: usize| b.modes[mi].lims[n * n_lim + s];
    let outer_same =
        |n0: usize, n: usize| b.outer_const || b.modes.iter().all(|md| md.a_row(n) == md.a_row(n0));
    let mut slopes = Vec::with_capacity(own.len());
    let mut runs = Vec::new();
    let mut n0 = 0;
    while n0 < n_t {
        let mut n1 = (n0 + 2).min(n_t);
        // two points fix the run's slopes; the outer map must agree at the second too
        if n1 == n0 + 2 && !outer_same(n0, n0 + 1) {
            n1 = n0 + 1;
        } else if n1 == n0 + 2 {
            slopes.clear();
            slopes.extend(
                own.iter()
                    .map(|&(mi, s)| lim(mi, n0 + 1, s) - lim(mi, n0, s)),
            );
            let fits = |n: usize| {
                own.iter().zip(&slopes).all(|(&(mi, s), d)| {
                    (lim(mi, n, s) - lim(mi, n0, s) - (n - n0) as f64 * d).abs() <= tol
                }) && outer_same(n0, n)
            };
            while n1 < n_t && fits(n1) {
                n1 += 1;
            }
        }
        runs.push((n0, n1));
        n0 = n1;
    }
    runs
}

impl MatrixForm {
    /// The matrix form of an order-0 bank, or `None` when it does not apply (another order, an
    /// outer expression that reads `r` itself, a power of `tau` beyond the fast path).
    pub(super) fn new(b: &Bank<'_>) -> Option<Self> {
        if b.order != crate::lower::plan::Order::Value
            || b.modes.iter().any(|md| md.outer_road.iter().any(|&x| x))
        {
            return None;
        }
        let (n_t, n_lim) = (b.t.len(), b.n_lim);
        let mut keys: Vec<Key> = Vec::new();
        let mut fs: Vec<Vec<Vec<Complex64>>> = Vec::new();
        for (mi, md) in b.modes.iter().enumerate() {
            for (ti_, (tp, f)) in md.templates.iter().zip(&md.f).enumerate() {
                for (ci, comp) in tp.comps.iter().enumerate() {
                    let p = comp.tau_pow as usize;
                    if p > MAX_POW {
                        return None;
                    }
                    for (side, slot) in [tp.hi, tp.lo].into_iter().enumerate() {
                        let owner = if md.shared[slot] { 0 } else { mi };
                        let key = match keys
                            .iter()
                            .position(|k| k.slot == slot && k.r == tp.r && k.mode == owner)
                        {
                            Some(i) => i,
                            None => {
                                let unit = tp.r[0] == 0.0
                                    && tp.r[2] == 0.0
                                    && (tp.r[1] == 0.0
                                        || (0..n_t).all(|ti| md.lims[ti * n_lim + slot] == 0.0));
                                keys.push(Key {
                                    slot,
                                    r: tp.r,
                                    mode: owner,
                                    rows: Vec::new(),
                                    f: CMat::zeros(0, 0),
                                    unit,
                                });
                                fs.push(Vec::new());
                                keys.len() - 1
                            }
                        };
                        for n in 0..=p {
                            let (tpow, lpow) = (comp.t_pow as i32, (p - n) as i32);
                            let vals: Vec<Complex64> = (0..n_t)
                                .map(|ti| {
                                    let a = md.a_row(ti)[comp.slot];
                                    let mut scale = side_sign(side) * a;
                                    if tpow > 0 {
                                        scale *= b.t[ti].powi(tpow);
                                    }
                                    if lpow > 0 {
                                        scale *= md.lims[ti * n_lim + slot].powi(lpow);
                                    }
                                    f[side][ti] * scale
                                })
                                .collect();
                            keys[key].rows.push(Row {
                                mode: mi,
                                template: ti_,
                                comp: ci,
                                n,
                            });
                            fs[key].push(vals);
                        }
                    }
                }
            }
        }
        for (key, rows) in keys.iter_mut().zip(fs) {
            let mut m = CMat::zeros(rows.len(), n_t);
            for (i, row) in rows.iter().enumerate() {
                for (ti, v) in row.iter().enumerate() {
                    m.set(i, ti, *v);
                }
            }
            key.f = m;
        }
        let plain = b.modes.iter().all(|md| {
            md.templates
                .iter()
                .all(|tp| tp.comps.iter().all(|c| c.tau_pow == 0 && c.t_pow == 0))
        });
        let runs = (plain && b.step.is_some()).then(|| affine_runs(b));
        Some(MatrixForm { keys, runs })
    }

    /// The road part of `key` for harmonics `w`, harmonics by times.
    fn road(&self, b: &Bank<'_>, key: &Key, w: &[f64]) -> CMat {
        let md = &b.modes[key.mode];
        let (nk, n_t) = (w.len(), b.t.len());
        // column-major storage: element (kk, ti) at kk + ti * nk
        let (mut re, mut im) = (vec![0.0; nk * n_t], vec![0.0; nk * n_t]);
        for (kk, &wk) in w.iter().enumerate() {
            let iw = Complex64::new(0.0, wk);
            let r = key.r;
            let vals = along(
                &b.t,
                b.step,
                b.n_lim,
                md,
                key.slot,
                [iw * r[0], iw * r[1], iw * r[2]],
            );
            for (ti, v) in vals.into_iter().enumerate() {
                re[kk + ti * nk] = v.re;
                im[kk + ti * nk] = v.im;
            }
        }
        CMat {
            re: DMatrix::from_vec(nk, n_t, re),
            im: DMatrix::from_vec(nk, n_t, im),
        }
    }

    /// The coefficients of the rows of `key` for harmonics `w` (times `weights` if given),
    /// harmonics by rows.
    fn coefs(&self, b: &Bank<'_>, key: &Key, w: &[f64], weights: Option<&[Complex64]>) -> CMat {
        let mut c = CMat::zeros(w.len(), key.rows.len());
        for (ri, row) in key.rows.iter().enumerate() {
            let tp = &b.modes[row.mode].templates[row.template];
            let comp = &tp.comps[row.comp];
            for (kk, &wk) in w.iter().enumerate() {
                let ra = tp.m[1] + Complex64::new(0.0, wk * tp.r[1]);
                let Some(q) = q_coefs(ra, comp.tau_pow as usize) else {
                    continue; // all by the series, in the corrections
                };
                let mut v = comp.at(wk) * q[row.n];
                if let Some(bw) = weights {
                    v *= bw[kk];
                }
                c.set(kk, ri, v);
            }
        }
        c
    }

    /// The responses to the unit harmonics `w`, `z[kk][ti]`.
    pub(super) fn harmonics(&self, b: &Bank<'_>, w: &[f64]) -> Vec<Vec<Complex64>> {
        let n_t = b.t.len();
        let mut z = vec![vec![zero_c(); n_t]; w.len()];
        for key in &self.keys {
            let m = CMat::mul(&self.coefs(b, key, w, None), &key.f);
            if key.unit {
                for (kk, zk) in z.iter_mut().enumerate() {
                    for (ti, v) in zk.iter_mut().enumerate() {
                        *v += m.get(kk, ti);
                    }
                }
                continue;
            }
            let g = self.road(b, key, w);
            for (kk, zk) in z.iter_mut().enumerate() {
                for (ti, v) in zk.iter_mut().enumerate() {
                    *v += g.get(kk, ti) * m.get(kk, ti);
                }
            }
        }
        super::correct(b, w, |kk, ti, v| z[kk][ti] += v);
        z
    }

    /// [`MatrixForm::road`] through `cache`.
    fn road_cached<'c>(
        &self,
        b: &Bank<'_>,
        key: &Key,
        w: &[f64],
        cache: &'c mut RoadCache,
    ) -> &'c CMat {
        let md = &b.modes[key.mode];
        let lims: Vec<f64> = (0..b.t.len())
            .map(|ti| md.lims[ti * b.n_lim + key.slot])
            .collect();
        let hit = cache
            .iter()
            .position(|(cw, r, l, _)| cw.as_slice() == w && *r == key.r && *l == lims);
        let i = match hit {
            Some(i) => i,
            None => {
                if cache.len() >= 4 {
                    cache.remove(0);
                }
                cache.push((w.to_vec(), key.r, lims, self.road(b, key, w)));
                cache.len() - 1
            }
        };
        &cache[i].3
    }

    /// `sum_k weights[k] Z(t, w_k)` at every time; road parts from and into `cache`.
    pub(super) fn weighted(
        &self,
        b: &Bank<'_>,
        w: &[f64],
        weights: &[Complex64],
        cache: &mut RoadCache,
    ) -> Vec<Complex64> {
        if let Some(runs) = &self.runs {
            return self.weighted_by_rates(b, w, weights, runs);
        }
        let n_t = b.t.len();
        let mut out = vec![zero_c(); n_t];
        for key in &self.keys {
            let c = self.coefs(b, key, w, Some(weights));
            if key.unit {
                // sum_rows f_row(t) sum_k c[k][row]
                for ri in 0..key.rows.len() {
                    let s = (0..w.len()).fold(zero_c(), |acc, kk| acc + c.get(kk, ri));
                    for (ti, o) in out.iter_mut().enumerate() {
                        *o += key.f.get(ri, ti) * s;
                    }
                }
                continue;
            }
            let g = self.road_cached(b, key, w, cache);
            // rows by times: sum_k c[k][row] g[k][t]
            let ct = CMat {
                re: c.re.transpose(),
                im: c.im.transpose(),
            };
            let p = CMat::mul(&ct, g);
            for (ti, o) in out.iter_mut().enumerate() {
                for ri in 0..key.rows.len() {
                    *o += key.f.get(ri, ti) * p.get(ri, ti);
                }
            }
        }
        super::correct(b, w, |kk, ti, v| out[ti] += weights[kk] * v);
        out
    }

    /// [`MatrixForm::weighted`] on runs of the grid where every row is `f0 exp(rho n)` and every
    /// road part `exp(i w (Y0 + n dY))`: the weighted sum is then a sum of exponentials in the
    /// time index, `sum_(row, k) f0 c_k exp(i w_k Y0) exp((rho + i w_k dY) n)`, and terms with
    /// the same rate are merged before the sum over time. (With the default profile period
    /// `2 L` the road's frequencies `w_k v` and the modes' driving frequencies `j pi v / L`
    /// fall on one comb, so 40 rows x 240 harmonics reduce to about 260 distinct rates.)
    fn weighted_by_rates(
        &self,
        b: &Bank<'_>,
        w: &[f64],
        weights: &[Complex64],
        runs: &[(usize, usize)],
    ) -> Vec<Complex64> {
        let n_t = b.t.len();
        let n_lim = b.n_lim;
        let h = b.step.expect("runs need a uniform grid");
        let mut out = vec![zero_c(); n_t];
        let coefs: Vec<CMat> = self
            .keys
            .iter()
            .map(|k| self.coefs(b, k, w, Some(weights)))
            .collect();
        let mut bucket: HashMap<(i64, i64), usize> = HashMap::new();
        let mut terms: Vec<(Complex64, Complex64)> = Vec::new();
        for &(n0, n1) in runs {
            bucket.clear();
            terms.clear();
            for (key, c) in self.keys.iter().zip(&coefs) {
                // the road part along the key's limit: Y(n) = Y0 + (n - n0) dY
                let lim = |md: &super::ModeSetup, slot: usize, n: usize| md.lims[n * n_lim + slot];
                let mdk = &b.modes[key.mode];
                let d_key = if n1 > n0 + 1 {
                    lim(mdk, key.slot, n0 + 1) - lim(mdk, key.slot, n0)
                } else {
                    0.0
                };
                let y0 = key.r[2] + key.r[0] * b.t[n0] + key.r[1] * lim(mdk, key.slot, n0);
                let dy = key.r[0] * h + key.r[1] * d_key;
                for (ri, row) in key.rows.iter().enumerate() {
                    let md = &b.modes[row.mode];
                    let tp = &md.templates[row.template];
                    let d = if n1 > n0 + 1 {
                        lim(md, key.slot, n0 + 1) - lim(md, key.slot, n0)
                    } else {
                        0.0
                    };
                    let rho = tp.m[0] * h + tp.m[1] * d;
                    let f0 = key.f.get(ri, n0);
                    if f0 == zero_c() {
                        continue;
                    }
                    for (kk, &wk) in w.iter().enumerate() {
                        let ck = c.get(kk, ri);
                        if ck == zero_c() {
                            continue;
                        }
                        let iw = Complex64::new(0.0, wk);
                        let amp = if y0 == 0.0 {
                            f0 * ck
                        } else {
                            f0 * ck * (iw * y0).exp()
                        };
                        merge_term(&mut terms, &mut bucket, rho + iw * dy, amp);
                    }
                }
            }
            for &(rate, amp) in &terms {
                let step = rate.exp();
                let mut v = amp;
                for (m, o) in out[n0..n1].iter_mut().enumerate() {
                    if m > 0 {
                        v = if m % 64 == 0 {
                            amp * (rate * m as f64).exp()
                        } else {
                            v * step
                        };
                    }
                    *o += v;
                }
            }
        }
        super::correct(b, w, |kk, ti, v| out[ti] += weights[kk] * v);
        out
    }
}
