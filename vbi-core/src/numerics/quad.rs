//! Gauss–Legendre quadrature.
//!
//! The `n`-point rule on `[-1, 1]` integrates every polynomial of degree `2n - 1` exactly:
//!
//! ```text
//! ∫_{-1}^{1} f(x) dx ≈ Σ_{i=1}^{n} w_i f(x_i),   P_n(x_i) = 0,   w_i = 2 / ((1 - x_i²) P_n'(x_i)²)
//! ```
//!
//! The nodes are found by Newton's method on the Legendre polynomial `P_n`, evaluated by the
//! three-term recurrence `k P_k = (2k - 1) x P_{k-1} - (k - 1) P_{k-2}`, started from Tricomi's
//! asymptotic approximation of the roots.

use std::f64::consts::PI;

/// A double-double number `hi + lo`, `|lo| <= ulp(hi)/2`: enough arithmetic to run the Legendre
/// recurrence with about 32 significant digits, so that its rounding errors (which grow like
/// `n ε` in plain `f64`) do not reach the nodes and weights.
#[derive(Clone, Copy, Debug)]
struct DoubleDouble {
    hi: f64,
    lo: f64,
}

impl DoubleDouble {
    fn from_f64(x: f64) -> Self {
        Self { hi: x, lo: 0.0 }
    }

    /// Knuth's TwoSum: `a + b` exactly.
    fn sum(a: f64, b: f64) -> Self {
        let s = a + b;
        let bb = s - a;
        Self {
            hi: s,
            lo: (a - (s - bb)) + (b - bb),
        }
    }

    fn renormalise(hi: f64, lo: f64) -> Self {
        let s = hi + lo;
        Self {
            hi: s,
            lo: lo - (s - hi),
        }
    }

    fn add(self, other: Self) -> Self {
        let s = Self::sum(self.hi, other.hi);
        Self::renormalise(s.hi, s.lo + self.lo + other.lo)
    }

    fn neg(self) -> Self {
        Self {
            hi: -self.hi,
            lo: -self.lo,
        }
    }

    fn mul(self, other: Self) -> Self {
        let p = self.hi * other.hi;
        let err = self.hi.mul_add(other.hi, -p);
        Self::renormalise(p, err + self.hi * other.lo + self.lo * other.hi)
    }

    fn scale(self, k: f64) -> Self {
        let p = self.hi * k;
        let err = self.hi.mul_add(k, -p);
        Self::renormalise(p, err + self.lo * k)
    }

    fn div(self, k: f64) -> Self {
        let q = self.hi / k;
        // self - q k, exactly in its leading part.
        let p = q * k;
        let err = q.mul_add(k, -p);
        let r = (self.hi - p - err + self.lo) / k;
        Self::renormalise(q, r)
    }
}

/// The point at which a Legendre polynomial is evaluated: `x` itself, or (for `x > 1/2`) the
/// distance `y = 1 - x` from the end point, so that `1 - x²` and the weight keep their relative
/// accuracy next to `x = 1`.
#[derive(Clone, Copy, Debug)]
enum Abscissa {
    X(f64),
    OneMinusX(f64),
}

impl Abscissa {
    fn x(self) -> f64 {
        match self {
            Abscissa::X(x) => x,
            Abscissa::OneMinusX(y) => 1.0 - y,
        }
    }

    /// `x` exactly, as a double-double.
    fn x_exact(self) -> DoubleDouble {
        match self {
            Abscissa::X(x) => DoubleDouble::from_f64(x),
            Abscissa::OneMinusX(y) => DoubleDouble::sum(1.0, -y),
        }
    }

    /// `1 - x²`.
    fn one_minus_x2(self) -> f64 {
        match self {
            Abscissa::X(x) => (1.0 - x) * (1.0 + x),
            Abscissa::OneMinusX(y) => y * (2.0 - y),
        }
    }

    /// The Newton update `x -= step` (so `y += step`).
    fn newton(self, step: f64) -> Self {
        match self {
            Abscissa::X(x) => Abscissa::X(x - step),
            Abscissa::OneMinusX(y) => Abscissa::OneMinusX(y + step),
        }
    }

    /// The size that a Newton step is compared with to decide convergence.
    fn magnitude(self) -> f64 {
        match self {
            Abscissa::X(x) => x.abs(),
            Abscissa::OneMinusX(y) => y,
        }
    }
}

/// `P_n(x)`, `P_n'(x)` and `1 - x²`, by the three-term recurrence
/// `k P_k = (2k - 1) x P_{k-1} - (k - 1) P_{k-2}` (Abramowitz & Stegun 22.7.10) in double-double
/// arithmetic and `(1 - x²) P_n' = n (P_{n-1} - x P_n)` (A&S 22.8.5).
fn legendre_with_derivative(n: usize, at: Abscissa) -> (f64, f64, f64) {
    let x = at.x_exact();
    let mut p_prev = DoubleDouble::from_f64(1.0);
    let mut p = x;
    for k in 2..=n {
        let kf = k as f64;
        let next = x
            .mul(p)
            .scale(2.0 * kf - 1.0)
            .add(p_prev.scale(kf - 1.0).neg())
            .div(kf);
        p_prev = p;
        p = next;
    }
    let one_minus_x2 = at.one_minus_x2();
    let dp = p_prev.add(x.mul(p).neg()).hi * n as f64 / one_minus_x2;
    (p.hi, dp, one_minus_x2)
}

/// Nodes and weights of the `n`-point Gauss–Legendre rule on `[-1, 1]`, nodes in increasing
/// order.
///
/// Each positive root of `P_n` is refined by Newton's method from Tricomi's initial guess
/// `x_k ≈ (1 - 1/(8n²) + 1/(8n³)) cos θ_k`, `θ_k = π (4k - 1) / (4n + 2)` (A&S 22.16.6), then
/// mirrored (`x_{n+1-k} = -x_k`; the middle node of an odd rule is exactly 0). Roots above 1/2
/// are iterated in `y = 1 - x`, so that `1 - x²` is exact to rounding, and the recurrence runs in
/// double-double arithmetic, so that its rounding errors do not grow with `n`. The weights are
/// `w_k = 2 / ((1 - x_k²) P_n'(x_k)²)` (A&S 25.4.29). Nodes and weights are accurate to about
/// `1e-15` (nodes absolutely, weights relatively) for `1 <= n <= 256`, the tested range; larger
/// `n` work too. `n = 0` returns empty vectors (the empty rule, which integrates everything to
/// 0).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    if n == 0 {
        return (nodes, weights);
    }
    let nf = n as f64;
    let half = n / 2;
    let scale = 1.0 - 1.0 / (8.0 * nf * nf) + 1.0 / (8.0 * nf * nf * nf);
    for k in 1..=half {
        let theta = PI * (4.0 * k as f64 - 1.0) / (4.0 * nf + 2.0);
        let guess = scale * theta.cos();
        let mut at = if guess > 0.5 {
            // 1 - scale cos θ = (1 - scale) + 2 scale sin²(θ/2), without cancellation.
            let s = (0.5 * theta).sin();
            Abscissa::OneMinusX((1.0 - scale) + 2.0 * scale * s * s)
        } else {
            Abscissa::X(guess)
        };
        // Newton converges quadratically from this guess; stop once the step is at rounding
        // level, then take one more step.
        for _ in 0..100 {
            let (p, dp, _) = legendre_with_derivative(n, at);
            let step = p / dp;
            at = at.newton(step);
            if step.abs() <= 1e-16 * at.magnitude() {
                break;
            }
        }
        let (p, dp, _) = legendre_with_derivative(n, at);
        at = at.newton(p / dp);
        let (_, dp, one_minus_x2) = legendre_with_derivative(n, at);
        let w = 2.0 / (one_minus_x2 * dp * dp);
        let x = at.x();
        // The k-th largest root goes to index n - k, its mirror image to index k - 1.
        nodes[n - k] = x;
        nodes[k - 1] = -x;
        weights[n - k] = w;
        weights[k - 1] = w;
    }
    if n % 2 == 1 {
        // x = 0 is a root of every odd P_n.
        let (_, dp, _) = legendre_with_derivative(n, Abscissa::X(0.0));
        weights[half] = 2.0 / (dp * dp);
    }
    (nodes, weights)
}

/// A reusable Gauss–Legendre rule on `[-1, 1]` (see [`gauss_legendre`]).
#[derive(Clone, Debug, PartialEq)]
pub struct GaussLegendre {
    /// Nodes on `[-1, 1]`, increasing.
    pub nodes: Vec<f64>,
    /// Weights, summing to 2.
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// The `n`-point rule (see [`gauss_legendre`] for accuracy and the `n = 0` case).
    pub fn new(n: usize) -> Self {
        let (nodes, weights) = gauss_legendre(n);
        Self { nodes, weights }
    }

    /// Composite rule: `∫_lo^hi f(x) dx ≈ Σ_panels (h/2) Σ_i w_i f(c + (h/2) x_i)`, over
    /// `panels` equal panels of width `h = (hi - lo) / panels` with centres `c`.
    ///
    /// The panel sums are added with Neumaier's compensated summation, so many panels cost no
    /// accuracy. `panels = 0` is treated as 1. `hi < lo` gives the negated integral, as for the
    /// integral itself.
    pub fn integrate<F: FnMut(f64) -> f64>(
        &self,
        mut f: F,
        lo: f64,
        hi: f64,
        panels: usize,
    ) -> f64 {
        let panels = panels.max(1);
        let width = (hi - lo) / panels as f64;
        let half = 0.5 * width;
        let (mut total, mut compensation) = (0.0f64, 0.0f64);
        for k in 0..panels {
            // Centre computed from lo and hi directly so that the last panel ends at hi.
            let t = (k as f64 + 0.5) / panels as f64;
            let centre = lo + t * (hi - lo);
            let panel: f64 = self
                .nodes
                .iter()
                .zip(&self.weights)
                .map(|(&x, &w)| w * f(centre + half * x))
                .sum();
            let term = half * panel;
            let sum = total + term;
            compensation += if total.abs() >= term.abs() {
                (total - sum) + term
            } else {
                (term - sum) + total
            };
            total = sum;
        }
        total + compensation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_two_and_nodes_are_symmetric() {
        for n in 1..=256 {
            let (x, w) = gauss_legendre(n);
            assert_eq!(x.len(), n);
            let s: f64 = w.iter().sum();
            assert!((s - 2.0).abs() < 1e-14, "n={n}: sum={s}");
            for i in 0..n {
                assert_eq!(x[i], -x[n - 1 - i]);
                assert_eq!(w[i], w[n - 1 - i]);
                assert!(w[i] > 0.0);
                if i > 0 {
                    assert!(x[i] > x[i - 1], "n={n}: not increasing at {i}");
                }
            }
            assert!(x[n - 1] < 1.0);
        }
    }

    #[test]
    fn nodes_are_roots() {
        for n in [1, 2, 3, 7, 20, 64, 100, 128, 255, 256] {
            let (x, _) = gauss_legendre(n);
            for &xi in &x {
                let (p, dp, _) = legendre_with_derivative(n, Abscissa::X(xi));
                // |node error| ≈ |P_n / P_n'|.
                assert!((p / dp).abs() < 2e-16, "n={n} x={xi}: {}", p / dp);
            }
        }
    }

    #[test]
    fn small_rules_match_closed_forms() {
        let (x, w) = gauss_legendre(1);
        assert_eq!((x[0], w[0]), (0.0, 2.0));
        let (x, w) = gauss_legendre(2);
        assert!((x[1] - 1.0 / 3f64.sqrt()).abs() < 2e-16);
        assert!((w[1] - 1.0).abs() < 1e-15);
        let (x, w) = gauss_legendre(3);
        assert!((x[2] - 0.6f64.sqrt()).abs() < 2e-16);
        assert!((w[2] - 5.0 / 9.0).abs() < 1e-15, "{}", w[2] - 5.0 / 9.0);
        assert!((w[1] - 8.0 / 9.0).abs() < 1e-15);
        // Five points (A&S table 25.4).
        let (x, w) = gauss_legendre(5);
        let a = (5.0 - 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0;
        let b = (5.0 + 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0;
        let wa = (322.0 + 13.0 * 70f64.sqrt()) / 900.0;
        let wb = (322.0 - 13.0 * 70f64.sqrt()) / 900.0;
        assert!((x[3] - a).abs() < 2e-16 && (x[4] - b).abs() < 2e-16);
        assert!((w[3] - wa).abs() < 1e-15 && (w[4] - wb).abs() < 1e-15);
        assert!((w[2] - 128.0 / 225.0).abs() < 1e-15);
    }

    #[test]
    fn large_rules_match_high_precision_values() {
        // (n, k, x, w) for the k-th largest node: Newton's method in 40-digit arithmetic
        // (mpmath), rounded to the nearest f64.
        let table: [(usize, usize, f64, f64); 8] = [
            (100, 1, 0.9997137267734413, 0.0007346344905056717),
            (100, 2, 0.9984919506395958, 0.0017093926535181052),
            (100, 25, 0.7153381175730564, 0.021843002416247388),
            (100, 50, 0.015628984421543084, 0.031255423453863354),
            (256, 1, 0.9999560500189922, 0.00011278901782227218),
            (256, 2, 0.9997684374092631, 0.0002625349442964459),
            (256, 64, 0.7103456833045433, 0.008620705088401015),
            (256, 128, 0.006123912375189529, 0.012247671640289755),
        ];
        for (n, k, x_ref, w_ref) in table {
            let (x, w) = gauss_legendre(n);
            let (xi, wi) = (x[n - k], w[n - k]);
            assert!(
                (xi - x_ref).abs() < 2.5e-16,
                "n={n} k={k}: x {xi} vs {x_ref}"
            );
            assert!(
                (wi - w_ref).abs() < 1e-15 * w_ref,
                "n={n} k={k}: w {wi} vs {w_ref}"
            );
        }
    }

    #[test]
    fn integrates_degree_2n_minus_1_exactly() {
        for n in [1usize, 2, 3, 5, 8, 13, 20, 32] {
            let rule = GaussLegendre::new(n);
            for deg in 0..=(2 * n - 1) {
                // ∫_{-1}^{1} x^d dx = 2/(d+1) for even d, 0 for odd d.
                let exact = if deg % 2 == 0 {
                    2.0 / (deg as f64 + 1.0)
                } else {
                    0.0
                };
                let got = rule.integrate(|x| x.powi(deg as i32), -1.0, 1.0, 1);
                assert!(
                    (got - exact).abs() < 1e-14,
                    "n={n} d={deg}: {got} vs {exact}"
                );
                // Shifted interval: ∫_0^2 (x - 1)^d dx is the same number.
                let got = rule.integrate(|x| (x - 1.0).powi(deg as i32), 0.0, 2.0, 1);
                assert!((got - exact).abs() < 1e-14, "n={n} d={deg} shifted");
            }
            // Degree 2n is not integrated exactly: the error is
            // 2^{2n+1} (n!)^4 / ((2n + 1) ((2n)!)^2) (A&S 25.4.29 with f^{(2n)} = (2n)!).
            if n <= 8 {
                let d = 2 * n;
                let exact = 2.0 / (d as f64 + 1.0);
                let got = rule.integrate(|x| x.powi(d as i32), -1.0, 1.0, 1);
                let fact = |m: usize| (1..=m).map(|k| k as f64).product::<f64>();
                let error = 2f64.powi(d as i32 + 1) * fact(n).powi(4)
                    / ((d as f64 + 1.0) * fact(d).powi(2));
                let diff = exact - got;
                assert!((diff - error).abs() < 1e-14, "n={n}: {diff} vs {error}");
            }
        }
    }

    #[test]
    fn known_integrals() {
        let rule = GaussLegendre::new(20);
        let v = rule.integrate(f64::exp, 0.0, 1.0, 1);
        assert!((v - (1f64.exp() - 1.0)).abs() < 1e-15);
        let v = rule.integrate(f64::cos, 0.0, PI / 2.0, 1);
        assert!((v - 1.0).abs() < 1e-15);
        // Oscillatory, many panels; and reversed limits.
        let v = rule.integrate(|x| (50.0 * x).sin().powi(2), 0.0, 10.0, 50);
        let exact = 5.0 - (1000.0f64).sin() / 200.0;
        assert!((v - exact).abs() < 1e-13, "{v} vs {exact}");
        let v = rule.integrate(|x| (50.0 * x).sin().powi(2), 10.0, 0.0, 50);
        assert!((v + exact).abs() < 1e-13);
        let v = rule.integrate(|x| 1.0 / (1.0 + x * x), -1.0, 1.0, 0);
        assert!((v - PI / 2.0).abs() < 1e-14);
        let big = GaussLegendre::new(256);
        let v = big.integrate(|x| (1.0 - x * x).sqrt(), -1.0, 1.0, 1);
        // Square-root end points: slow convergence, O(n^-3).
        assert!((v - PI / 2.0).abs() < 1e-6);
        let v = big.integrate(|x| (30.0 * x).cos(), -1.0, 1.0, 1);
        assert!((v - 2.0 * 30f64.sin() / 30.0).abs() < 1e-15);
    }

    #[test]
    fn empty_rule() {
        let (x, w) = gauss_legendre(0);
        assert!(x.is_empty() && w.is_empty());
        assert_eq!(GaussLegendre::new(0).integrate(|x| x, 0.0, 1.0, 3), 0.0);
    }
}
