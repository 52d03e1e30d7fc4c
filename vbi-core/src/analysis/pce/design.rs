//! Designs of the regression: a scrambled Sobol sequence and the Latin hypercube, as points of
//! the germs' space.

use super::basis::Germ;
use crate::stats::normal::std_normal_quantile;
use crate::stats::{Design, Dist, Sampler};

/// The largest number of inputs of [`sobol_points`] (the direction numbers held here).
pub const SOBOL_MAX_DIM: usize = 16;

/// Joe and Kuo's direction numbers (`new-joe-kuo-6.21201`) of dimensions 2 to 16: the degree
/// `s`, the coefficient `a` of the primitive polynomial and the initial `m_1..m_s`.
const JOE_KUO: [(u32, u32, &[u32]); SOBOL_MAX_DIM - 1] = [
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
    (5, 11, &[1, 1, 5, 1, 1]),
    (5, 13, &[1, 1, 1, 3, 11]),
    (5, 14, &[1, 3, 5, 5, 31]),
    (6, 1, &[1, 3, 3, 9, 7, 49]),
    (6, 13, &[1, 1, 1, 15, 21, 21]),
    (6, 16, &[1, 3, 1, 13, 27, 49]),
];

/// The 32 direction numbers `v_1..v_32` (as 32-bit fractions) of Sobol dimension `dim` (0: the
/// van der Corput sequence).
fn directions(dim: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if dim == 0 {
        for (i, vi) in v.iter_mut().enumerate() {
            *vi = 1u32 << (31 - i);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[dim - 1];
    let s = s as usize;
    for i in 0..s.min(32) {
        v[i] = m[i] << (31 - i);
    }
    for i in s..32 {
        let mut x = v[i - s] ^ (v[i - s] >> s);
        for k in 1..s {
            if (a >> (s - 1 - k)) & 1 == 1 {
                x ^= v[i - k];
            }
        }
        v[i] = x;
    }
    v
}

/// A hash of 32 bits, Laine–Karras style, that permutes the bits below each bit: reversed, it
/// is Owen's nested uniform scramble (Burley 2020, "Practical hash-based Owen scrambling").
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

fn owen(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

fn mix(seed: u64, dim: u64) -> u32 {
    let mut z = seed ^ dim.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) as u32
}

/// The first `n` points of the `dim`-dimensional Sobol sequence in `(0, 1)^dim`, Owen-scrambled
/// (nested uniform, hash-based) with `seed` (each point moved to the centre of its 2^-32
/// cell, so no coordinate is 0 or 1). `None` for more than [`SOBOL_MAX_DIM`] inputs.
pub fn sobol_points(n: usize, dim: usize, seed: u64) -> Option<Vec<Vec<f64>>> {
    if dim > SOBOL_MAX_DIM {
        return None;
    }
    let dirs: Vec<[u32; 32]> = (0..dim).map(directions).collect();
    let seeds: Vec<u32> = (0..dim).map(|d| mix(seed, d as u64)).collect();
    let mut x = vec![0u32; dim];
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i > 0 {
            // Gray code order: flip the direction of the lowest zero bit of i - 1
            let c = (i - 1).trailing_ones() as usize;
            for (xd, v) in x.iter_mut().zip(&dirs) {
                *xd ^= v[c.min(31)];
            }
        }
        out.push(
            x.iter()
                .zip(&seeds)
                .map(|(&xd, &s)| (f64::from(owen(xd, s)) + 0.5) / 4_294_967_296.0)
                .collect(),
        );
    }
    Some(out)
}

/// A point of `(0, 1)` to the germ's space: `Phi^-1(p)` for a normal germ, `2p - 1` for a
/// uniform one.
pub fn to_germ(germ: Germ, p: f64) -> f64 {
    match germ {
        Germ::Hermite => std_normal_quantile(p),
        Germ::Legendre => 2.0 * p - 1.0,
    }
}

/// `n` Latin hypercube points of the germs' space, from the project's sampler
/// ([`Sampler`] with independent standard normals), mapped to a uniform germ by `2 Phi(u) - 1`.
pub fn lhs_points(
    germs: &[Germ],
    n: usize,
    seed: u64,
) -> Result<Vec<Vec<f64>>, crate::stats::StatsError> {
    let dists = vec![Dist::Normal { mean: 0.0, sd: 1.0 }; germs.len()];
    let s = Sampler::new(dists, None, Design::LatinHypercube, n, seed)?;
    Ok((0..n)
        .map(|i| {
            let mut z = vec![0.0; germs.len()];
            s.standard_normals(i, &mut z);
            z.iter()
                .zip(germs)
                .map(|(&z, &g)| match g {
                    Germ::Hermite => z,
                    Germ::Legendre => 2.0 * normal_cdf(z) - 1.0,
                })
                .collect()
        })
        .collect())
}

/// `Phi(z)` by bisection on the project's quantile (monotone; about 1e-16 absolute).
fn normal_cdf(z: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if std_normal_quantile(mid) < z {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unscrambled_sobol_starts_as_tabulated() {
        // the second dimension of the Sobol sequence in Gray-code order (Joe and Kuo's table)
        let v = directions(1);
        let mut x = 0u32;
        let mut got = vec![0.0];
        for i in 1..8usize {
            x ^= v[(i - 1).trailing_ones() as usize];
            got.push(f64::from(x) / 4_294_967_296.0);
        }
        assert_eq!(got, vec![0.0, 0.5, 0.25, 0.75, 0.375, 0.875, 0.125, 0.625]);
    }

    #[test]
    fn scrambled_sobol_stratifies_every_pair_of_inputs() {
        // 2^m points: each input has one point in each of 2^m intervals, and every pair of
        // the first dimensions one point per 2^(m/2) x 2^(m/2) square (a (0, m, 2)-net)
        let m = 8;
        let n = 1usize << m;
        let p = sobol_points(n, SOBOL_MAX_DIM, 7).expect("dims");
        for d in 0..SOBOL_MAX_DIM {
            let mut seen = vec![false; n];
            for x in &p {
                let c = (x[d] * n as f64) as usize;
                assert!(!seen[c], "dimension {d}: cell {c} twice");
                seen[c] = true;
            }
        }
        let k = 1usize << (m / 2);
        let mut seen = vec![0; k * k];
        for x in &p {
            seen[(x[0] * k as f64) as usize * k + (x[1] * k as f64) as usize] += 1;
        }
        assert!(seen.iter().all(|&c| c == 1));
        assert!(sobol_points(4, SOBOL_MAX_DIM + 1, 0).is_none());
        // another seed, other points
        assert_ne!(
            sobol_points(4, 2, 8).expect("dims"),
            sobol_points(4, 2, 7).expect("dims")
        );
    }
}
