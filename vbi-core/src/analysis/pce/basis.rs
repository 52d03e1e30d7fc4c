//! Orthonormal polynomial bases of the standard variables and their multi-index sets.

use serde::Serialize;

/// The standard random variable a chaos is built on, for one input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Germ {
    /// A standard normal `u ~ N(0, 1)`: probabilists' Hermite polynomials. Normal inputs map
    /// to it linearly, lognormal ones through their logarithm (`x = exp(mu + s u)`).
    Hermite,
    /// A uniform `u ~ U(-1, 1)`: Legendre polynomials, for bounded inputs.
    Legendre,
}

impl Germ {
    /// The orthonormal polynomials `psi_0..=psi_n` at `u` into `out` (length `n + 1`), and,
    /// if `d` is given, their derivatives into it: `E[psi_a psi_b] = delta_ab` under the germ's
    /// distribution.
    pub fn eval(self, u: f64, out: &mut [f64], d: Option<&mut [f64]>) {
        let n = out.len();
        if n == 0 {
            return;
        }
        match self {
            Germ::Hermite => {
                // psi_{k+1} = (u psi_k - sqrt(k) psi_{k-1}) / sqrt(k+1), psi_k' = sqrt(k) psi_{k-1}
                out[0] = 1.0;
                if n > 1 {
                    out[1] = u;
                }
                for k in 1..n.saturating_sub(1) {
                    let kf = k as f64;
                    out[k + 1] = (u * out[k] - kf.sqrt() * out[k - 1]) / (kf + 1.0).sqrt();
                }
                if let Some(d) = d {
                    d[0] = 0.0;
                    for k in 1..n {
                        d[k] = (k as f64).sqrt() * out[k - 1];
                    }
                }
            }
            Germ::Legendre => {
                // P_{k+1} = ((2k+1) u P_k - k P_{k-1}) / (k+1), P'_{k+1} = P'_{k-1} + (2k+1) P_k;
                // orthonormal under U(-1, 1): psi_k = sqrt(2k+1) P_k
                let mut p = vec![0.0; n];
                let mut dp = vec![0.0; n];
                p[0] = 1.0;
                if n > 1 {
                    p[1] = u;
                    dp[1] = 1.0;
                }
                for k in 1..n.saturating_sub(1) {
                    let kf = k as f64;
                    p[k + 1] = ((2.0 * kf + 1.0) * u * p[k] - kf * p[k - 1]) / (kf + 1.0);
                    dp[k + 1] = dp[k - 1] + (2.0 * kf + 1.0) * p[k];
                }
                for k in 0..n {
                    let s = (2.0 * k as f64 + 1.0).sqrt();
                    out[k] = s * p[k];
                }
                if let Some(d) = d {
                    for k in 0..n {
                        d[k] = (2.0 * k as f64 + 1.0).sqrt() * dp[k];
                    }
                }
            }
        }
    }
}

/// The multi-indices `alpha` (one degree per input) with `(sum alpha_i^q)^(1/q) <= degree`:
/// the total-degree set for `q = 1`, a hyperbolic (sparser, fewer interactions) one for
/// `0 < q < 1`. The zero index comes first, then by increasing total degree (within a degree
/// in reverse lexicographic order, so the first input's terms come first): deterministic.
pub fn multi_indices(dim: usize, degree: u32, q: f64) -> Vec<Vec<u32>> {
    let mut all = Vec::new();
    let mut cur = vec![0u32; dim];
    fn rec(i: usize, left: u32, cur: &mut Vec<u32>, all: &mut Vec<Vec<u32>>) {
        if i == cur.len() {
            all.push(cur.clone());
            return;
        }
        for a in (0..=left).rev() {
            cur[i] = a;
            rec(i + 1, left - a, cur, all);
        }
        cur[i] = 0;
    }
    rec(0, degree, &mut cur, &mut all);
    let tol = 1e-9;
    let keep = |a: &Vec<u32>| -> bool {
        if q >= 1.0 {
            return true;
        }
        let s: f64 = a.iter().map(|&k| (k as f64).powf(q)).sum();
        s.powf(1.0 / q) <= degree as f64 + tol
    };
    let mut kept: Vec<Vec<u32>> = all.into_iter().filter(keep).collect();
    kept.sort_by_key(|a| a.iter().sum::<u32>());
    kept
}

/// The tensor-product set `alpha_i < counts[i]` (the basis a tensor Gauss grid of those counts
/// determines), the zero index first, then by increasing total degree.
pub fn tensor_indices(counts: &[usize]) -> Vec<Vec<u32>> {
    let mut all: Vec<Vec<u32>> = vec![Vec::new()];
    for &n in counts {
        all = all
            .into_iter()
            .flat_map(|a| {
                (0..n.max(1) as u32).map(move |k| {
                    let mut b = a.clone();
                    b.push(k);
                    b
                })
            })
            .collect();
    }
    all.sort_by_key(|a| a.iter().sum::<u32>());
    all
}

/// The values (and optionally the derivatives by each input) of every basis function of
/// `indices` at a point `u`.
pub(crate) struct BasisEval {
    germs: Vec<Germ>,
    max_deg: usize,
    /// `[input][degree]`
    table: Vec<f64>,
    dtable: Vec<f64>,
}

impl BasisEval {
    pub(crate) fn new(germs: &[Germ], indices: &[Vec<u32>]) -> Self {
        let max_deg = indices
            .iter()
            .flat_map(|a| a.iter().copied())
            .max()
            .unwrap_or(0) as usize;
        let n = germs.len() * (max_deg + 1);
        BasisEval {
            germs: germs.to_vec(),
            max_deg,
            table: vec![0.0; n],
            dtable: vec![0.0; n],
        }
    }

    /// Fills the one-dimensional tables at `u` (derivatives too if `grad`).
    pub(crate) fn at(&mut self, u: &[f64], grad: bool) {
        let w = self.max_deg + 1;
        for (i, (g, &ui)) in self.germs.iter().zip(u).enumerate() {
            let (t, d) = (
                &mut self.table[i * w..(i + 1) * w],
                &mut self.dtable[i * w..(i + 1) * w],
            );
            g.eval(ui, t, grad.then_some(d));
        }
    }

    /// `psi_alpha(u)` from the tables.
    pub(crate) fn value(&self, alpha: &[u32]) -> f64 {
        let w = self.max_deg + 1;
        alpha
            .iter()
            .enumerate()
            .map(|(i, &a)| self.table[i * w + a as usize])
            .product()
    }

    /// `d psi_alpha / d u_b` from the tables.
    pub(crate) fn derivative(&self, alpha: &[u32], b: usize) -> f64 {
        let w = self.max_deg + 1;
        alpha
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                if i == b {
                    self.dtable[i * w + a as usize]
                } else {
                    self.table[i * w + a as usize]
                }
            })
            .product()
    }
}

/// `C(n + k, k)`: the number of terms of the total-degree set of `n` inputs and degree `k`.
pub fn total_degree_terms(n: usize, k: u32) -> usize {
    let mut c: u128 = 1;
    for i in 1..=k as u128 {
        c = c * (n as u128 + i) / i;
    }
    usize::try_from(c).unwrap_or(usize::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Gram matrix of `germ`'s first `n` polynomials under the rule `(x, w)`, each weight
    /// scaled by `scale` (the rule's weights over the germ's density), is the identity to 1e-12.
    fn assert_orthonormal(germ: Germ, (x, w): (Vec<f64>, Vec<f64>), scale: f64, n: usize) {
        let mut p = vec![0.0; n];
        let mut gram = vec![vec![0.0; n]; n];
        for (xi, wi) in x.iter().zip(&w) {
            germ.eval(*xi, &mut p, None);
            for (a, row) in gram.iter_mut().enumerate() {
                for (b, g) in row.iter_mut().enumerate() {
                    *g += scale * wi * p[a] * p[b];
                }
            }
        }
        for (a, row) in gram.iter().enumerate() {
            for (b, g) in row.iter().enumerate() {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((g - want).abs() < 1e-12, "{germ:?} {a} {b} {g}");
            }
        }
    }

    #[test]
    fn hermite_is_orthonormal_under_gauss_hermite() {
        assert_orthonormal(
            Germ::Hermite,
            super::super::quadrature::gauss_hermite(12),
            1.0,
            8,
        );
    }

    #[test]
    fn legendre_is_orthonormal_and_its_derivative_matches_differences() {
        // the rule's weights sum to 2 over [-1, 1], the uniform density is 1/2
        let rule = crate::numerics::quad::gauss_legendre(10);
        assert_orthonormal(Germ::Legendre, rule, 0.5, 7);
        for germ in [Germ::Legendre, Germ::Hermite] {
            let (mut d, mut lo, mut hi, mut dummy) =
                (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
            let (u, h) = (0.37, 1e-6);
            germ.eval(u, &mut dummy, Some(&mut d));
            germ.eval(u - h, &mut lo, None);
            germ.eval(u + h, &mut hi, None);
            for k in 0..7 {
                let fd = (hi[k] - lo[k]) / (2.0 * h);
                assert!(
                    (fd - d[k]).abs() < 1e-6 * (1.0 + d[k].abs()),
                    "{germ:?} {k}"
                );
            }
        }
    }

    #[test]
    fn index_sets_have_the_expected_sizes() {
        assert_eq!(multi_indices(5, 3, 1.0).len(), 56);
        assert_eq!(total_degree_terms(5, 3), 56);
        assert_eq!(multi_indices(8, 4, 1.0).len(), total_degree_terms(8, 4));
        let hyp = multi_indices(5, 4, 0.5);
        assert!(hyp.len() < multi_indices(5, 4, 1.0).len());
        // every pure power up to the degree stays in a hyperbolic set
        assert!(hyp.iter().any(|a| a[0] == 4));
        assert_eq!(multi_indices(3, 2, 1.0)[0], vec![0, 0, 0]);
    }
}
