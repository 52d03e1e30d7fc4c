//! One-dimensional Gauss rules of the germs and Smolyak sparse grids built from them.

use std::collections::HashMap;

use super::basis::Germ;

/// The `n`-point Gauss–Hermite rule of the standard normal (probabilists' weight
/// `exp(-u^2/2)/sqrt(2 pi)`, weights summing to 1): nodes increasing, exact for polynomials of
/// degree `2n - 1`.
///
/// Golub–Welsch (the eigenvalues of the Jacobi matrix, off-diagonal `sqrt(k)`), each node then
/// polished by Newton on the orthonormal `psi_n` and weighted by the Christoffel function
/// `w = 1 / sum_{k<n} psi_k(u)^2`; the rule is made exactly symmetric (an odd rule has the node
/// 0 exactly).
pub fn gauss_hermite(n: usize) -> (Vec<f64>, Vec<f64>) {
    if n == 0 {
        return (vec![], vec![]);
    }
    let mut j = nalgebra::DMatrix::<f64>::zeros(n, n);
    for k in 1..n {
        let s = (k as f64).sqrt();
        j[(k, k - 1)] = s;
        j[(k - 1, k)] = s;
    }
    let mut x: Vec<f64> = j.symmetric_eigen().eigenvalues.iter().copied().collect();
    x.sort_by(f64::total_cmp);
    let mut psi = vec![0.0; n + 1];
    let mut w = vec![0.0; n];
    for (xi, wi) in x.iter_mut().zip(w.iter_mut()) {
        for _ in 0..3 {
            Germ::Hermite.eval(*xi, &mut psi, None);
            // psi_n' = sqrt(n) psi_{n-1}
            let step = psi[n] / ((n as f64).sqrt() * psi[n - 1]);
            if step.is_finite() {
                *xi -= step;
            }
        }
        Germ::Hermite.eval(*xi, &mut psi, None);
        *wi = 1.0 / psi[..n].iter().map(|p| p * p).sum::<f64>();
    }
    // exact symmetry
    for i in 0..n / 2 {
        let (a, b) = (x[n - 1 - i], -x[i]);
        let m = 0.5 * (a + b);
        x[n - 1 - i] = m;
        x[i] = -m;
        let wm = 0.5 * (w[i] + w[n - 1 - i]);
        w[i] = wm;
        w[n - 1 - i] = wm;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    let sum: f64 = w.iter().sum();
    for wi in &mut w {
        *wi /= sum;
    }
    (x, w)
}

/// The `n`-point Gauss rule of a germ (weights summing to 1): Gauss–Hermite for
/// [`Germ::Hermite`], Gauss–Legendre halved for [`Germ::Legendre`] (the project's rule,
/// `crate::numerics::quad`).
pub fn gauss_rule(germ: Germ, n: usize) -> (Vec<f64>, Vec<f64>) {
    match germ {
        Germ::Hermite => gauss_hermite(n),
        Germ::Legendre => {
            let (x, w) = crate::numerics::quad::gauss_legendre(n);
            let mut x = x;
            if n % 2 == 1 {
                x[n / 2] = 0.0;
            }
            (x, w.into_iter().map(|w| 0.5 * w).collect())
        }
    }
}

/// A set of quadrature nodes and weights in the germs' space.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// The nodes, one point (one coordinate per input) each.
    pub nodes: Vec<Vec<f64>>,
    /// Their weights (a Smolyak grid has some negative ones); summing to 1.
    pub weights: Vec<f64>,
}

/// The Smolyak sparse grid of `level` `k` on the germs (combination technique):
///
/// ```text
/// A(k, d) = sum over d + k - (d - 1) <= |l| <= d + k of
///           (-1)^(d + k - |l|) C(d - 1, d + k - |l|) U^(l_1) x ... x U^(l_d)
/// ```
///
/// with `U^l` the `l`-point Gauss rule of each germ (not nested; equal nodes of the tensor
/// grids, the origin's coordinates of the odd rules, are merged and their weights added). It
/// integrates every polynomial of total degree `2k + 1` exactly, so a chaos of degree `p`
/// projected with `k >= p` reproduces a polynomial response of degree `p` exactly.
pub fn smolyak(germs: &[Germ], level: u32) -> Grid {
    let d = germs.len();
    if d == 0 {
        return Grid {
            nodes: vec![vec![]],
            weights: vec![1.0],
        };
    }
    let k = level as usize;
    let q = d + k;
    // the one-dimensional rules, by germ and number of points
    let max_pts = k + 1;
    let mut rules: HashMap<(Germ, usize), (Vec<f64>, Vec<f64>)> = HashMap::new();
    for &g in germs {
        for m in 1..=max_pts {
            rules.entry((g, m)).or_insert_with(|| gauss_rule(g, m));
        }
    }
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut nodes: Vec<Vec<f64>> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    // the sum of the magnitudes of each node's contributions (to tell a cancelled weight)
    let mut magnitude: Vec<f64> = Vec::new();
    let mut levels = vec![1usize; d];
    // every l with d <= |l| <= q and |l| >= q - d + 1, in lexicographic order (deterministic)
    fn each(i: usize, left: usize, l: &mut Vec<usize>, out: &mut dyn FnMut(&[usize])) {
        if i == l.len() {
            out(l);
            return;
        }
        for li in 1..=left + 1 {
            l[i] = li;
            each(i + 1, left - (li - 1), l, out);
        }
        l[i] = 1;
    }
    let mut visit = |l: &[usize]| {
        let s: usize = l.iter().sum();
        if s + d < q + 1 {
            return;
        }
        let c = (q - s) as u32;
        let coef = if c.is_multiple_of(2) { 1.0 } else { -1.0 } * binomial(d - 1, q - s) as f64;
        // the tensor product of the rules l
        let r: Vec<&(Vec<f64>, Vec<f64>)> = l
            .iter()
            .zip(germs)
            .map(|(&li, &g)| &rules[&(g, li)])
            .collect();
        let mut pos = vec![0usize; d];
        loop {
            let mut w = coef;
            let mut pt = Vec::with_capacity(d);
            for (a, &p) in pos.iter().enumerate() {
                w *= r[a].1[p];
                let x = r[a].0[p];
                pt.push(if x == 0.0 { 0.0 } else { x });
            }
            let key: Vec<u64> = pt.iter().map(|x| x.to_bits()).collect();
            match index.get(&key) {
                Some(&i) => {
                    weights[i] += w;
                    magnitude[i] += w.abs();
                }
                None => {
                    index.insert(key, nodes.len());
                    nodes.push(pt);
                    weights.push(w);
                    magnitude.push(w.abs());
                }
            }
            // next
            let mut a = 0;
            while a < d {
                pos[a] += 1;
                if pos[a] < l[a] {
                    break;
                }
                pos[a] = 0;
                a += 1;
            }
            if a == d {
                break;
            }
        }
    };
    each(0, k, &mut levels, &mut visit);
    // drop the nodes whose contributions cancelled (they carry nothing but rounding)
    let (nodes, weights): (Vec<_>, Vec<_>) = nodes
        .into_iter()
        .zip(weights)
        .zip(magnitude)
        .filter(|((_, w), m)| w.abs() > 1e-12 * m)
        .map(|(nw, _)| nw)
        .unzip();
    Grid { nodes, weights }
}

/// The full tensor grid of the `counts[i]`-point Gauss rules of the germs (positive weights,
/// exact for every polynomial of degree below `2 counts[i]` in each input, every interaction
/// included). The first input varies fastest.
pub fn tensor(germs: &[Germ], counts: &[usize]) -> Grid {
    let rules: Vec<(Vec<f64>, Vec<f64>)> = germs
        .iter()
        .zip(counts)
        .map(|(&g, &n)| gauss_rule(g, n.max(1)))
        .collect();
    let total: usize = rules.iter().map(|r| r.0.len()).product();
    let mut nodes = Vec::with_capacity(total);
    let mut weights = Vec::with_capacity(total);
    for mut k in 0..total {
        let mut pt = Vec::with_capacity(germs.len());
        let mut w = 1.0;
        for (x, wx) in &rules {
            let i = k % x.len();
            k /= x.len();
            pt.push(x[i]);
            w *= wx[i];
        }
        nodes.push(pt);
        weights.push(w);
    }
    Grid { nodes, weights }
}

/// The number of nodes of [`smolyak`] (without building it).
pub fn smolyak_size(germs: &[Germ], level: u32) -> usize {
    smolyak(germs, level).nodes.len()
}

fn binomial(n: usize, k: usize) -> u64 {
    if k > n {
        return 0;
    }
    let mut c: u64 = 1;
    for i in 1..=k as u64 {
        c = c * (n as u64 - k as u64 + i) / i;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_hermite_moments() {
        // E[u^(2m)] = (2m - 1)!!
        for n in 1..=20 {
            let (x, w) = gauss_hermite(n);
            let mut dfact = 1.0;
            for m in 0..n {
                let e: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * x.powi(2 * m as i32))
                    .sum();
                assert!(
                    (e - dfact).abs() < 1e-12 * dfact,
                    "n {n} m {m}: {e} vs {dfact}"
                );
                let odd: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * x.powi(2 * m as i32 + 1))
                    .sum();
                assert!(odd.abs() < 1e-12 * dfact.max(1.0), "odd {n} {m}");
                dfact *= (2 * m + 1) as f64;
            }
        }
        let (x, w) = gauss_hermite(3);
        assert_eq!(x[1], 0.0);
        assert!((x[2] - 3f64.sqrt()).abs() < 1e-15 && x[0] == -x[2]);
        assert!((w[1] - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn smolyak_is_exact_to_degree_2k_plus_1() {
        let germs = [Germ::Hermite, Germ::Legendre, Germ::Hermite];
        let g = smolyak(&germs, 2);
        let sum: f64 = g.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-13);
        // E[u0^2 u1^2] = 1 * 1/3; E[u0^4] = 3; E[u2^2 u1^2 u0^0] = 1/3; degree 5 odd terms 0
        let e = |f: &dyn Fn(&[f64]) -> f64| -> f64 {
            g.nodes.iter().zip(&g.weights).map(|(x, w)| w * f(x)).sum()
        };
        assert!((e(&|x| x[0] * x[0] * x[1] * x[1]) - 1.0 / 3.0).abs() < 1e-13);
        assert!((e(&|x| x[0].powi(4)) - 3.0).abs() < 1e-12);
        assert!((e(&|x| x[1].powi(4)) - 0.2).abs() < 1e-13);
        assert!((e(&|x| x[2].powi(2) * x[1].powi(2)) - 1.0 / 3.0).abs() < 1e-13);
        assert!(e(&|x| x[0].powi(3) * x[1] * x[2]).abs() < 1e-13);
        // fewer nodes than the full tensor grid of 3 points per input
        assert!(g.nodes.len() < 27, "{}", g.nodes.len());
        assert_eq!(smolyak(&germs, 0).nodes.len(), 1);
    }
}
