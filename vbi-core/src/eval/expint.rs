//! Closed-form exponential-polynomial integrals
//!
//! ```text
//! I_p(a, pre; lo, hi) = ∫_lo^hi τ^p exp(pre + a τ) dτ,    p = 0, 1, 2, ...,  a, pre ∈ ℂ
//! ```
//!
//! the building block of the Duhamel integrals: `e^{-ζω(t-τ)} sin(ω_d (t-τ)) sin(Ω τ)` expands
//! into four terms `exp(pre + a τ)` with `a = ζω ± i ω_d ± i Ω` and `pre` collecting everything
//! that depends on `t` only.
//!
//! # Method
//!
//! With `h = hi - lo` and `z = a h`, two closed forms are used:
//!
//! - `|z| >= T_p` (eq. A, the antiderivative):
//!   `I = [exp(pre + a τ) Q_p(τ)]_lo^hi`, `Q_p(τ) = Σ_{m=0}^{p} (-1)^m p!/(p-m)! τ^{p-m} / a^{m+1}`.
//!   Its terms are at most a few times the result when `|z|` is not small compared with `p`.
//! - `|z| < T_p` (eq. B, a power series in `z`): with `τ = lo + u`, the binomial expansion of
//!   `(lo + u)^p` gives
//!   `I = exp(pre + a lo) Σ_{k=0}^{p} C(p,k) lo^{p-k} h^{k+1} G_k(z)`,
//!   `G_k(z) = ∫_0^1 s^k e^{z s} ds = Σ_{n>=0} z^n / (n! (n + k + 1))`, summed in Kummer's
//!   form `e^z Σ_n (-z)^n / ((k+1)...(k+n+1))` when `Re z < 0`, so that the terms never cancel
//!   for real `z`.
//!
//! Eq. B needs `lo >= 0` (so that the binomial terms all have one sign); the general case is
//! reduced to it by the reflection `τ -> -τ` (`I_p(a, pre; lo, hi) = (-1)^p I_p(-a, pre; -hi, -lo)`)
//! and, when `lo < 0 < hi`, by splitting at 0.
//!
//! # Overflow and rounding
//!
//! No exponential is taken of anything but a combined exponent: eq. A uses `exp(pre + a lo)` and
//! `exp(pre + a hi)`, each bounded by the integrand at that end; eq. B factors the exponential at
//! the end where its modulus is larger (`exp(pre + a hi) e^{-z}` when `Re a > 0`), and `|z| < T_p`
//! is small. So the result is finite whenever the integrand is bounded on `[lo, hi]` (by a
//! margin of `e^{T_p}` in eq. B). The exponent `pre + a τ` is formed in double-double arithmetic
//! (fused multiply-add) and its low part applied to first order, so a large `|a τ|` (say
//! `1e4 · 10` rad) costs no accuracy beyond the rounding of the inputs themselves. Callers
//! should keep large phases out of `pre` where they can (integrate in the lag `u = t - τ`
//! rather than forming `pre = i ω_d t`): `pre` arrives already rounded, and an error `δ` in its
//! imaginary part is a relative error `δ` in the result.

use num_complex::Complex64;

/// Error-free sum: `a + b = s + e` exactly (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `pre + a * t` as an unevaluated sum `hi + lo` (double-double), for real `pre`, `a`, `t`.
fn affine_dd(pre: f64, a: f64, t: f64) -> (f64, f64) {
    let prod = a * t;
    let prod_err = a.mul_add(t, -prod);
    let (s, sum_err) = two_sum(pre, prod);
    let lo = sum_err + prod_err;
    let hi = s + lo;
    (hi, lo - (hi - s))
}

/// `exp(pre + a t)` with the exponent carried in double-double: `e^{x_hi} (1 + x_lo)` times the
/// rotation by `y_hi + y_lo` (`|x_lo|`, `|y_lo|` are at rounding level, so first order is exact
/// to rounding).
fn exp_affine(pre: Complex64, a: Complex64, t: f64) -> Complex64 {
    let (x, x_lo) = affine_dd(pre.re, a.re, t);
    let (y, y_lo) = affine_dd(pre.im, a.im, t);
    let modulus = x.exp();
    let modulus = modulus + modulus * x_lo;
    let (s, c) = y.sin_cos();
    Complex64::new(modulus * (c - s * y_lo), modulus * (s + c * y_lo))
}

/// The switch-over `T_p` between the series (eq. B) and the antiderivative (eq. A).
///
/// Eq. A's rounding error relative to `h^{p+1}` is about `ε Σ_{m=0}^{p} p!/(p-m)! |z|^{-m-1}`,
/// large for `|z| ≲ p/2`; eq. B's grows like `e^{|Im z|}`. The threshold balances the two
/// (measured worst errors relative to `∫|integrand|`: `4e-15` for `p <= 6`, `2e-14` for
/// `p <= 8`, `2e-13` for `p <= 16`, all at `|z|` near `T_p` with `z` nearly imaginary).
fn series_threshold(p: u32) -> f64 {
    2.0 + 0.6 * f64::from(p)
}

/// A bound on the number of series terms; far more than needed for `|z| < T_p`.
const MAX_TERMS: u32 = 400;

/// Eq. A: the antiderivative `exp(pre + a τ) Q_p(τ)` at `τ`, with `Q_p` evaluated by Horner's
/// rule from the coefficients `c_j = (-1)^{p-j} p!/j! a^{-(p-j+1)}` (`c_p = 1/a`,
/// `c_{j-1} = -j c_j / a`).
fn antiderivative(p: u32, a: Complex64, pre: Complex64, tau: f64) -> Complex64 {
    let w = a.inv();
    let mut c = w;
    let mut acc = c;
    for j in (1..=p).rev() {
        c = -c * w * f64::from(j);
        acc = acc * tau + c;
    }
    exp_affine(pre, a, tau) * acc
}

/// `G_k(z) = ∫_0^1 s^k e^{z s} ds` for `k = 0..g.len()-1`, into `g`, by one of two series, each
/// summed until its terms are below `2^-60` relative to the first (the values compared with are
/// of order `e^{-|z|}` to 1, and `|z| < T_p`):
///
/// - `Re z >= 0`: `G_k(z) = Σ_n z^n / (n! (n + k + 1))`;
/// - `Re z < 0`: Kummer's transformation `G_k(z) = e^z Σ_n (-z)^n / ((k+1)(k+2)...(k+n+1))`.
///
/// Each has terms of one sign when `z` is real, so only the oscillation `Im z` causes
/// cancellation, by at most `e^{|Im z|}`. Each `G_k` is summed on its own (the stopping test
/// does not read `k` in the first series), so `G_k` does not depend on how many are asked for.
/// Moduli are compared squared (no square root per term).
fn series_g(z: Complex64, g: &mut [Complex64]) {
    let z2 = z.norm_sqr();
    let converged = |n: u32, term: Complex64, first: f64| {
        let tol = 8.7e-19 * first;
        f64::from(n) * f64::from(n) > z2 && term.norm_sqr() < tol * tol
    };
    g.iter_mut().for_each(|v| *v = Complex64::new(0.0, 0.0));
    if z.re >= 0.0 {
        let mut term = Complex64::new(1.0, 0.0);
        for n in 0..MAX_TERMS {
            for (k, gk) in g.iter_mut().enumerate() {
                *gk += term / f64::from(n + k as u32 + 1);
            }
            if converged(n, term, 1.0) {
                break;
            }
            term = term * z / f64::from(n + 1);
        }
    } else {
        let w = -z;
        let ez = z.exp();
        for (k, gk) in g.iter_mut().enumerate() {
            let k = k as u32;
            let first = 1.0 / f64::from(k + 1);
            let mut term = Complex64::new(first, 0.0);
            let mut sum = Complex64::new(0.0, 0.0);
            for n in 0..MAX_TERMS {
                sum += term;
                if converged(n, term, first) {
                    break;
                }
                term = term * w / f64::from(k + n + 2);
            }
            *gk = ez * sum;
        }
    }
}

/// The most powers whose series share one set of `G_k` on the stack ([`exp_poly_integrals`]);
/// higher powers allocate.
const SHARED_POWS: usize = 17;

/// Eq. B, for `0 <= lo < hi` and `|a (hi - lo)| < T_p`, from `g = [G_0(z), ..., G_p(z)]`
/// (`z = a (hi - lo)`).
fn series(p: u32, a: Complex64, pre: Complex64, lo: f64, hi: f64, g: &[Complex64]) -> Complex64 {
    series_factor(a, pre, lo, hi) * series_sum(p, lo, hi, g)
}

/// The sum of eq. B ([`series`]), without its factor.
fn series_sum(p: u32, lo: f64, hi: f64, g: &[Complex64]) -> Complex64 {
    let h = hi - lo;
    // Σ_k C(p,k) lo^{p-k} h^{k+1} G_k, accumulated with the binomial coefficient updated in
    // place; all coefficients are non-negative.
    let mut sum = Complex64::new(0.0, 0.0);
    let mut binom = 1.0;
    let mut hk = h;
    for (k, gk) in g[..=p as usize].iter().enumerate() {
        let k = k as u32;
        sum += *gk * (binom * lo.powi((p - k) as i32) * hk);
        binom = binom * f64::from(p - k) / f64::from(k + 1);
        hk *= h;
    }
    sum
}

/// The factor of eq. B ([`series`]): `exp(pre + a lo)`, taken at the end where the exponential
/// is larger.
fn series_factor(a: Complex64, pre: Complex64, lo: f64, hi: f64) -> Complex64 {
    if a.re > 0.0 {
        exp_affine(pre, a, hi) * (-(a * (hi - lo))).exp()
    } else {
        exp_affine(pre, a, lo)
    }
}

/// `∫_lo^hi τ^p exp(pre + a τ) dτ` for `0 <= lo < hi`.
fn nonneg_interval(p: u32, a: Complex64, pre: Complex64, lo: f64, hi: f64) -> Complex64 {
    let z_abs = a.norm() * (hi - lo);
    if z_abs >= series_threshold(p) {
        antiderivative(p, a, pre, hi) - antiderivative(p, a, pre, lo)
    } else {
        let n = p as usize + 1;
        let z = a * (hi - lo);
        if n <= SHARED_POWS {
            let mut g = [Complex64::new(0.0, 0.0); SHARED_POWS];
            series_g(z, &mut g[..n]);
            series(p, a, pre, lo, hi, &g[..n])
        } else {
            let mut g = vec![Complex64::new(0.0, 0.0); n];
            series_g(z, &mut g);
            series(p, a, pre, lo, hi, &g)
        }
    }
}

/// [`exp_poly_integral`] for every `p` in `0..out.len()`, into `out`: the same numbers (the same
/// operations for each `p`), with the series' `G_k`, which do not depend on `p`, summed once
/// for all the powers that take the series, and its factor `exp(pre + a lo)` formed once. Worth
/// it where several powers share an exponent and limits (the derivative orders' integrals).
pub fn exp_poly_integrals(a: Complex64, pre: Complex64, lo: f64, hi: f64, out: &mut [Complex64]) {
    let n = out.len();
    if !(lo >= 0.0 && lo < hi) || n > SHARED_POWS {
        for (p, o) in out.iter_mut().enumerate() {
            *o = exp_poly_integral(p as u32, a, pre, lo, hi);
        }
        return;
    }
    let z_abs = a.norm() * (hi - lo);
    let z = a * (hi - lo);
    let mut g = [Complex64::new(0.0, 0.0); SHARED_POWS];
    let mut factor = None;
    for (p, o) in out.iter_mut().enumerate() {
        let p = p as u32;
        *o = if z_abs >= series_threshold(p) {
            antiderivative(p, a, pre, hi) - antiderivative(p, a, pre, lo)
        } else {
            let f = *factor.get_or_insert_with(|| {
                series_g(z, &mut g[..n]);
                series_factor(a, pre, lo, hi)
            });
            f * series_sum(p, lo, hi, &g[..n])
        };
    }
}

/// The most powers [`small_exp_poly_integrals`] takes.
pub(crate) const SMALL_POWS: usize = 9;

/// The terms of [`small_exp_poly_integrals`]' series: for `|z| <= 1` the first one left out is
/// below `1 / (20! 21)`, `2^-65` of the smallest `|G_k(z)|` there (`e^-1 / (k + 1)`).
const SMALL_TERMS: usize = 20;

/// The coefficients `1 / (n! (n + k + 1))` of `G_k(z) = sum_n z^n / (n! (n + k + 1))`,
/// `[n][k]`.
fn small_coefs() -> &'static [[f64; SMALL_POWS]; SMALL_TERMS] {
    static COEFS: std::sync::OnceLock<[[f64; SMALL_POWS]; SMALL_TERMS]> =
        std::sync::OnceLock::new();
    COEFS.get_or_init(|| {
        let mut c = [[0.0; SMALL_POWS]; SMALL_TERMS];
        let mut fact = 1.0;
        for (n, row) in c.iter_mut().enumerate() {
            if n > 0 {
                fact *= n as f64;
            }
            for (k, x) in row.iter_mut().enumerate() {
                *x = 1.0 / (fact * (n + k + 1) as f64);
            }
        }
        c
    })
}

/// [`exp_poly_integrals`] where the series is short, `|a (hi - lo)| <= 1` (every power takes
/// the series there) and `0 <= lo < hi`, with at most [`SMALL_POWS`] powers: the series'
/// `G_k(z)` by Horner's rule on a table of their coefficients ([`SMALL_TERMS`] of them, no
/// division and no test of convergence) and the factor `exp(pre + a lo)` (at `lo` whatever
/// the sign of `Re a`: the exponential changes by at most `e` over the interval). The same
/// values as [`exp_poly_integrals`] to rounding (the series of `|z| <= 1` cancels at most by
/// `e`); `false` (nothing written) elsewhere.
pub(crate) fn small_exp_poly_integrals(
    a: Complex64,
    pre: Complex64,
    lo: f64,
    hi: f64,
    out: &mut [Complex64],
) -> bool {
    let n = out.len();
    let z = a * (hi - lo);
    let z2 = z.norm_sqr();
    if !(lo >= 0.0 && lo < hi) || n > SMALL_POWS || z2.is_nan() || z2 > 1.0 {
        return false;
    }
    let c = small_coefs();
    let mut g = [Complex64::new(0.0, 0.0); SMALL_POWS];
    for (k, gk) in g.iter_mut().enumerate().take(n) {
        let mut acc = Complex64::new(c[SMALL_TERMS - 1][k], 0.0);
        for row in c[..SMALL_TERMS - 1].iter().rev() {
            acc = acc * z + row[k];
        }
        *gk = acc;
    }
    let f = exp_affine(pre, a, lo);
    for (p, o) in out.iter_mut().enumerate() {
        *o = f * series_sum(p as u32, lo, hi, &g[..n]);
    }
    true
}

/// `∫_lo^hi τ^p · exp(pre + a·τ) dτ`, exactly up to rounding, for integer `p >= 0`, complex `a`
/// and `pre`, and finite `lo`, `hi` in either order.
///
/// The method (the antiderivative `[e^{pre + a τ} Σ_m (-1)^m p!/(p-m)! τ^{p-m}/a^{m+1}]_lo^hi`
/// when `|a|(hi - lo)` is not small, a power series in `a (hi - lo)` otherwise) is described in
/// the [module documentation](self). `lo == hi` gives 0, `hi < lo` the negated integral, `a = 0`
/// gives `e^{pre} (hi^{p+1} - lo^{p+1}) / (p + 1)`.
///
/// Accuracy, relative to the scale `∫_lo^hi |τ^p e^{pre + a τ}| dτ` (measured against
/// composite Gauss–Legendre quadrature over all directions of `a` and `|a|(hi - lo)` from 0 to
/// `1e4`): below `1e-15` for `|a|(hi - lo) <= 1e-6` or `>= 30`; in between, below `5e-15` for
/// `p <= 6`, `2e-14` for `p <= 8`, `5e-14` for `p <= 12` and `2.5e-13` for `p <= 16`. Only the exponents
/// `pre + a lo` and `pre + a hi` are exponentiated, so the result does not overflow when the
/// integrand is bounded on `[lo, hi]`.
pub fn exp_poly_integral(p: u32, a: Complex64, pre: Complex64, lo: f64, hi: f64) -> Complex64 {
    if lo == hi {
        return Complex64::new(0.0, 0.0);
    }
    if hi < lo {
        return -exp_poly_integral(p, a, pre, hi, lo);
    }
    if lo >= 0.0 {
        return nonneg_interval(p, a, pre, lo, hi);
    }
    // τ = -σ: ∫_lo^hi τ^p e^{pre + a τ} dτ = (-1)^p ∫_{-hi}^{-lo} σ^p e^{pre - a σ} dσ.
    let sign = if p & 1 == 0 { 1.0 } else { -1.0 };
    if hi <= 0.0 {
        nonneg_interval(p, -a, pre, -hi, -lo) * sign
    } else {
        nonneg_interval(p, -a, pre, 0.0, -lo) * sign + nonneg_interval(p, a, pre, 0.0, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::quad::GaussLegendre;
    use std::f64::consts::PI;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    /// Composite Gauss–Legendre reference for `∫_lo^hi τ^p e^{pre + a τ} dτ`, `lo < hi`, with
    /// panels of `|a| h <= 1` (24 nodes each: exact to rounding), node positions carried in
    /// double-double (so that a large `|a τ|` does not perturb them) and compensated summation.
    /// Returns the value and `∫ |integrand|`, the scale of the relative errors.
    fn reference(p: u32, a: Complex64, pre: Complex64, lo: f64, hi: f64) -> (Complex64, f64) {
        let rule = GaussLegendre::new(24);
        let panels = (a.norm() * (hi - lo)).ceil().max(4.0) as usize;
        let (mut sum, mut comp) = (c(0.0, 0.0), c(0.0, 0.0));
        let mut abs = 0.0;
        for k in 0..panels {
            let b0 = lo + (hi - lo) * (k as f64 / panels as f64);
            let b1 = if k + 1 == panels {
                hi
            } else {
                lo + (hi - lo) * ((k + 1) as f64 / panels as f64)
            };
            let d = b1 - b0;
            let mut panel = c(0.0, 0.0);
            for (x, w) in rule.nodes.iter().zip(&rule.weights) {
                let (t, t_lo) = two_sum(b0, 0.5 * d * (1.0 + x));
                let f = exp_affine(pre, a, t)
                    * (c(1.0, 0.0) + a * t_lo)
                    * t.powi(p as i32)
                    * (0.5 * d * w);
                panel += f;
                abs += f.norm();
            }
            for (s, e, v) in [
                (&mut sum.re, &mut comp.re, panel.re),
                (&mut sum.im, &mut comp.im, panel.im),
            ] {
                let (ns, ne) = two_sum(*s, v);
                *s = ns;
                *e += ne;
            }
        }
        (sum + comp, abs)
    }

    fn rel_err(p: u32, a: Complex64, pre: Complex64, lo: f64, hi: f64) -> f64 {
        let got = exp_poly_integral(p, a, pre, lo, hi);
        let (want, scale) = reference(p, a, pre, lo, hi);
        assert!(
            got.re.is_finite() && got.im.is_finite(),
            "p={p} a={a} pre={pre} [{lo}, {hi}]"
        );
        (got - want).norm() / scale
    }

    /// `pre` that puts the integrand's exponential at modulus `e^{0.3}` at its larger end.
    fn normalised_pre(a: Complex64, lo: f64, hi: f64) -> Complex64 {
        c(0.3, -0.7) - a * if a.re > 0.0 { hi } else { lo }
    }

    #[test]
    fn every_regime_against_quadrature() {
        let intervals = [
            (0.0, 1.0),
            (0.5, 1.5),
            (3.0, 4.0),
            (0.0, 10.0),
            (2.0, 9.5),
            (-1.0, 2.0),
            (-3.0, -1.0),
        ];
        let mut worst = 0.0f64;
        for p in 0..=8 {
            for z in [
                0.0, 1e-12, 1e-6, 1e-3, 0.3, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0, 30.0, 200.0,
            ] {
                for dir in 0..12 {
                    let theta = PI * f64::from(dir) / 6.0 + 0.01;
                    for &(lo, hi) in &intervals {
                        let a = Complex64::from_polar(z / (hi - lo), theta);
                        let err = rel_err(p, a, normalised_pre(a, lo, hi), lo, hi);
                        assert!(
                            err < 1e-13,
                            "p={p} |z|={z} theta={theta} [{lo}, {hi}]: {err:e}"
                        );
                        worst = worst.max(err);
                    }
                }
            }
        }
        assert!(worst < 5e-14, "{worst:e}");
    }

    #[test]
    fn every_power_at_once_is_each_power_alone() {
        // the same numbers, bit for bit, in every regime and for intervals of either sign
        let intervals: [(f64, f64); 6] = [
            (0.0, 1.0),
            (0.5, 1.5),
            (0.0, 10.0),
            (-1.0, 2.0),
            (3.0, 3.0),
            (2.0, 1.0),
        ];
        for n in [1, 3, 9, 17, 20] {
            for z in [0.0, 1e-6, 0.3, 2.0, 3.0, 4.5, 7.0, 30.0] {
                for dir in 0..8 {
                    let theta = PI * f64::from(dir) / 4.0 + 0.01;
                    for &(lo, hi) in &intervals {
                        let a = Complex64::from_polar(z / (hi - lo).abs().max(1.0), theta);
                        let pre = c(0.2, -0.4);
                        let mut all = vec![c(0.0, 0.0); n];
                        exp_poly_integrals(a, pre, lo, hi, &mut all);
                        for (p, v) in all.iter().enumerate() {
                            let one = exp_poly_integral(p as u32, a, pre, lo, hi);
                            assert_eq!(*v, one, "n={n} p={p} a={a} [{lo}, {hi}]");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_short_series_is_the_series_to_rounding() {
        // every direction of `a`, `|z|` up to 1, intervals from 0 and away from it, each
        // power against quadrature (relative to the integral of the modulus) and against
        // `exp_poly_integrals`; beyond `|z| = 1` (or from a negative `lo`) it declines
        let intervals: [(f64, f64); 4] = [(0.0, 1.0), (0.0, 0.01), (0.5, 1.5), (3.0, 3.2)];
        let mut worst = 0.0f64;
        for n in [1, 2, 5, SMALL_POWS] {
            for z in [0.0, 1e-6, 0.1, 0.5, 0.9, 0.999] {
                for dir in 0..16 {
                    let theta = PI * f64::from(dir) / 8.0 + 0.01;
                    for &(lo, hi) in &intervals {
                        let a = Complex64::from_polar(z / (hi - lo), theta);
                        let pre = normalised_pre(a, lo, hi);
                        let mut short = vec![c(0.0, 0.0); n];
                        assert!(small_exp_poly_integrals(a, pre, lo, hi, &mut short));
                        let mut all = vec![c(0.0, 0.0); n];
                        exp_poly_integrals(a, pre, lo, hi, &mut all);
                        for (p, (s, e)) in short.iter().zip(&all).enumerate() {
                            let (want, scale) = reference(p as u32, a, pre, lo, hi);
                            worst = worst.max((s - want).norm() / scale);
                            let close = (s - e).norm() <= 8.0 * f64::EPSILON * scale;
                            assert!(close, "n={n} p={p} a={a} [{lo}, {hi}]: {s} {e}");
                        }
                    }
                }
            }
        }
        assert!(worst < 2e-15, "{worst:e}");
        let mut out = [c(0.0, 0.0); 2];
        assert!(!small_exp_poly_integrals(
            c(0.0, 1.01),
            c(0.0, 0.0),
            0.0,
            1.0,
            &mut out
        ));
        assert!(!small_exp_poly_integrals(
            c(0.0, 0.5),
            c(0.0, 0.0),
            -1.0,
            0.5,
            &mut out
        ));
        assert!(!small_exp_poly_integrals(
            c(0.0, 0.5),
            c(0.0, 0.0),
            1.0,
            1.0,
            &mut out
        ));
        let mut many = [c(0.0, 0.0); SMALL_POWS + 1];
        assert!(!small_exp_poly_integrals(
            c(0.0, 0.5),
            c(0.0, 0.0),
            0.0,
            1.0,
            &mut many
        ));
    }

    #[test]
    fn huge_exponent_rate() {
        // |a| (hi - lo) = 1e4, along the axes and diagonals.
        for p in [0, 3, 6] {
            for theta in [0.0, 0.25 * PI, 0.5 * PI, 0.75 * PI, PI, 1.5 * PI] {
                for (lo, hi) in [(0.0, 1.0), (2.0, 10.0)] {
                    let a = Complex64::from_polar(1e4 / (hi - lo), theta);
                    let err = rel_err(p, a, normalised_pre(a, lo, hi), lo, hi);
                    assert!(err < 1e-13, "p={p} theta={theta} [{lo}, {hi}]: {err:e}");
                }
            }
        }
    }

    #[test]
    fn higher_powers_degrade_gracefully() {
        for p in [10, 12, 16] {
            let tol = if p <= 11 { 1e-13 } else { 2e-12 };
            for z in [0.5, 3.0, 8.0, 12.0, 20.0] {
                for theta in [0.2, 1.6, 3.1, 4.7] {
                    let a = Complex64::from_polar(z / 3.0, theta);
                    let err = rel_err(p, a, normalised_pre(a, 0.0, 3.0), 0.0, 3.0);
                    assert!(err < tol, "p={p} |z|={z} theta={theta}: {err:e}");
                }
            }
        }
    }

    #[test]
    fn a_zero_is_the_power_integral() {
        let pre = c(0.4, 1.1);
        for p in 0..=10u32 {
            for (lo, hi) in [(0.0, 2.0), (1.5, 3.0), (-2.0, 1.0), (-3.0, -0.5)] {
                let got = exp_poly_integral(p, c(0.0, 0.0), pre, lo, hi);
                let n = f64::from(p + 1);
                let want = pre.exp() * ((hi.powi(p as i32 + 1) - lo.powi(p as i32 + 1)) / n);
                let scale = pre.exp().norm() * (hi - lo) * lo.abs().max(hi.abs()).powi(p as i32);
                assert!(
                    (got - want).norm() < 1e-15 * scale,
                    "p={p} [{lo}, {hi}]: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn hand_computable_cases() {
        // ∫_0^1 e^τ dτ = e - 1; ∫_0^1 τ e^τ dτ = 1; ∫_0^1 τ² e^{-τ} dτ = 2 - 5/e.
        let e = 1f64.exp();
        let one = exp_poly_integral(0, c(1.0, 0.0), c(0.0, 0.0), 0.0, 1.0);
        assert!((one - c(e - 1.0, 0.0)).norm() < 1e-15);
        let v = exp_poly_integral(1, c(1.0, 0.0), c(0.0, 0.0), 0.0, 1.0);
        assert!((v - c(1.0, 0.0)).norm() < 1e-15);
        let v = exp_poly_integral(2, c(-1.0, 0.0), c(0.0, 0.0), 0.0, 1.0);
        assert!((v - c(2.0 - 5.0 / e, 0.0)).norm() < 1e-15);
        // ∫_0^∞ τ^p e^{-τ} dτ = p!, to rounding with hi = 60 (e^{-60} 60^p is negligible).
        let mut fact = 1.0;
        for p in 0..=6u32 {
            if p > 0 {
                fact *= f64::from(p);
            }
            let v = exp_poly_integral(p, c(-1.0, 0.0), c(0.0, 0.0), 0.0, 60.0);
            assert!(
                (v.re - fact).abs() < 2e-15 * fact && v.im.abs() < 1e-300,
                "p={p}: {v}"
            );
        }
        // Full periods: ∫_0^{2π} e^{iτ} dτ = 0, ∫_0^{2π} τ e^{iτ} dτ = -2π i.
        let v = exp_poly_integral(0, c(0.0, 1.0), c(0.0, 0.0), 0.0, 2.0 * PI);
        assert!(v.norm() < 1e-15);
        let v = exp_poly_integral(1, c(0.0, 1.0), c(0.0, 0.0), 0.0, 2.0 * PI);
        assert!((v - c(0.0, -2.0 * PI)).norm() < 1e-14);
        // ∫_0^π sin τ = Im ∫ e^{iτ} = 2; ∫_0^π τ sin τ = π.
        let v = exp_poly_integral(1, c(0.0, 1.0), c(0.0, 0.0), 0.0, PI);
        assert!((v.im - PI).abs() < 1e-15);
        // p = 0, tiny rate: (e^{a h} - 1)/a → h (1 + a h/2).
        let a = c(1e-12, 3e-12);
        let v = exp_poly_integral(0, a, c(0.0, 0.0), 0.0, 1.0);
        let want = c(1.0, 0.0) + a * 0.5;
        assert!((v - want).norm() < 2e-16, "{v}");
        // The prefactor just multiplies.
        let pre = c(-2.0, 0.7);
        let v = exp_poly_integral(3, c(-0.4, 2.0), pre, 0.5, 4.0);
        let w = exp_poly_integral(3, c(-0.4, 2.0), c(0.0, 0.0), 0.5, 4.0) * pre.exp();
        assert!((v - w).norm() < 1e-15 * w.norm());
    }

    #[test]
    fn empty_and_reversed_intervals() {
        let a = c(-0.7, 3.0);
        let pre = c(0.1, 0.2);
        for p in 0..=6 {
            assert_eq!(exp_poly_integral(p, a, pre, 2.5, 2.5), c(0.0, 0.0));
            for (lo, hi) in [(0.0, 3.0), (-1.0, 4.0), (1e-3, 1e-3 + 1e-9)] {
                let fwd = exp_poly_integral(p, a, pre, lo, hi);
                let back = exp_poly_integral(p, a, pre, hi, lo);
                assert_eq!(fwd, -back);
            }
        }
    }

    #[test]
    fn combined_exponents_do_not_overflow() {
        // exp(pre) = e^{-5920} underflows and exp(a hi) = e^{5920} overflows; the integrand
        // itself is bounded by hi^p.
        let a = c(740.0, 593.0);
        let pre = c(-740.0 * 8.0, 0.0);
        for p in [0, 2, 6] {
            let err = rel_err(p, a, pre, 0.0, 8.0);
            assert!(err < 1e-13, "p={p}: {err:e}");
            // The integral is dominated by the end: ≈ 8^p e^{i 593·8} / a.
            let v = exp_poly_integral(p, a, pre, 0.0, 8.0);
            let approx = c(0.0, 593.0 * 8.0).exp() * 8f64.powi(p as i32) / a;
            assert!((v - approx).norm() < 0.02 * approx.norm());
        }
        // Mirror image: decaying from a huge prefactor, and a short interval (series regime)
        // next to the overflow threshold.
        let err = rel_err(4, c(-740.0, 593.0), c(740.0 * 2.0, 0.0), 2.0, 8.0);
        assert!(err < 1e-13, "{err:e}");
        let err = rel_err(4, c(740.0, -593.0), c(-740.0 * 8.0, 1.0), 8.0 - 1e-3, 8.0);
        assert!(err < 1e-13, "{err:e}");
        let err = rel_err(2, c(-740.0, 0.0), c(740.0 * 3.0, 0.0), 3.0, 3.0 + 1e-3);
        assert!(err < 1e-13, "{err:e}");
    }

    #[test]
    fn duhamel_terms() {
        // a = ζω + i(Ω ± ω_d), τ in [0, t] for t <= 10, pre = -ζω t (the kernel
        // e^{-ζω (t - τ)} is at most 1, and 1 at τ = t).
        let big_omega = 0.39;
        for (sigma, omega_d) in [(0.3, 5.9), (29.6, 592.0), (1000.0, 1.0e4)] {
            for sign in [1.0, -1.0] {
                let a = c(sigma, big_omega + sign * omega_d);
                // The reference costs O(|a| (hi - lo)) evaluations: fewer cases at the top rate.
                let powers: &[u32] = if sigma > 100.0 {
                    &[0, 3]
                } else {
                    &[0, 1, 2, 3, 4]
                };
                for &p in powers {
                    for (lo, hi) in [(0.0, 10.0), (0.0, 7.99), (3.0, 8.0), (7.9, 8.0)] {
                        if sigma > 100.0 && (hi - lo) * (lo + 1.0) > 5.0 {
                            continue;
                        }
                        let pre = c(-sigma * hi, 0.0);
                        let err = rel_err(p, a, pre, lo, hi);
                        assert!(
                            err < 1e-13,
                            "σ={sigma} ω_d={omega_d} p={p} [{lo}, {hi}]: {err:e}"
                        );
                    }
                }
            }
        }
    }
}
