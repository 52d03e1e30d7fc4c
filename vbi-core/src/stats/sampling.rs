//! Reproducible random sampling of the inputs: plain Monte Carlo or Latin hypercube, with an
//! optional Gaussian-copula (Nataf) correlation.

use nalgebra::DMatrix;
use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use super::dist::Dist;
use super::error::StatsError;
use super::moments::correlation_cholesky;
use super::normal::std_normal_quantile;

/// Domain tag of the per-sample random streams.
const DOMAIN_SAMPLE: u64 = 0x5341_4d50_4c45_0001;
/// Domain tag of the stream that draws the Latin hypercube permutations.
const DOMAIN_PERMUTATION: u64 = 0x5045_524d_5554_0002;

/// How the samples are spread over the input space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Design {
    /// Independent pseudo-random samples.
    Plain,
    /// Latin hypercube: for each input, the `n` samples fall one in each of `n` equal-probability
    /// strata (in a random order), at a random point inside it.
    LatinHypercube,
}

/// The SplitMix64 finaliser: a bijective mixing of 64 bits.
pub(crate) fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The generator of stream `index` in `domain` under `seed`.
pub(crate) fn stream(seed: u64, domain: u64, index: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(splitmix64(splitmix64(seed ^ domain) ^ index))
}

/// A uniform number in the open interval `(0, 1)`, on the grid `(k + 1/2) 2^-53`.
pub(crate) fn open01(rng: &mut Xoshiro256PlusPlus) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    ((rng.next_u64() >> 11) as f64 + 0.5) * SCALE
}

/// A reproducible sampling plan for random inputs: the marginal distributions, an optional
/// correlation, the design, the number of samples and the seed.
///
/// Correlation is imposed by a Gaussian copula (the Nataf model): independent standard normals
/// `u` are correlated as `z = L u`, where `L L'` is the given correlation matrix, and each `z_k`
/// is mapped to its marginal by [`Dist::from_standard_normal`]. The given matrix is therefore the
/// correlation of the *underlying standard normals*; for normal marginals it is also the
/// correlation of the inputs, for lognormal marginals the inputs' correlation is somewhat smaller
/// in magnitude.
///
/// With [`Design::LatinHypercube`] the stratification applies to the independent normals `u`; an
/// input keeps it exactly only if it is uncorrelated with the inputs before it (the first input
/// always does).
#[derive(Clone, Debug)]
pub struct Sampler {
    dists: Vec<Dist>,
    chol: Option<DMatrix<f64>>,
    design: Design,
    n: usize,
    seed: u64,
    /// Latin hypercube strata, input-major: `perms[k * n + i]` is the stratum of sample `i` in
    /// input `k`. Empty for the plain design.
    perms: Vec<u32>,
}

impl Sampler {
    /// Builds a sampling plan of `n` samples from `seed`.
    ///
    /// Validates every marginal (named `input k` in messages) and the correlation matrix (see
    /// [`correlation_cholesky`]). For the Latin hypercube design the permutations are drawn here,
    /// once, from the seed.
    pub fn new(
        dists: Vec<Dist>,
        corr: Option<DMatrix<f64>>,
        design: Design,
        n: usize,
        seed: u64,
    ) -> Result<Self, StatsError> {
        for (k, d) in dists.iter().enumerate() {
            d.validate(&format!("input {k}"))?;
        }
        if n == 0 {
            return Err(StatsError::NoSamples);
        }
        let dim = dists.len();
        let chol = match corr {
            Some(r) => {
                let l = correlation_cholesky(&r, dim)?;
                (l != DMatrix::identity(dim, dim)).then_some(l)
            }
            None => None,
        };
        let perms = match design {
            Design::Plain => Vec::new(),
            Design::LatinHypercube => {
                let max = u32::MAX as usize;
                let n32 = u32::try_from(n).map_err(|_| StatsError::TooManySamples { n, max })?;
                let mut rng = stream(seed, DOMAIN_PERMUTATION, 0);
                let mut perms = Vec::with_capacity(dim * n);
                for _ in 0..dim {
                    let start = perms.len();
                    perms.extend(0..n32);
                    perms[start..].shuffle(&mut rng);
                }
                perms
            }
        };
        Ok(Sampler {
            dists,
            chol,
            design,
            n,
            seed,
            perms,
        })
    }

    /// The number of inputs.
    pub fn dim(&self) -> usize {
        self.dists.len()
    }

    /// The number of samples in the plan.
    pub fn n_samples(&self) -> usize {
        self.n
    }

    /// The marginal distributions.
    pub fn dists(&self) -> &[Dist] {
        &self.dists
    }

    /// The design.
    pub fn design(&self) -> Design {
        self.design
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The correlated standard normals `z = L u` of sample `i`, before the marginal mapping.
    ///
    /// A pure function of `(seed, i)` and, for the Latin hypercube, of the permutations drawn in
    /// [`Sampler::new`].
    ///
    /// # Panics
    /// If `i >= n_samples()` or `z.len() != dim()`.
    pub fn standard_normals(&self, i: usize, z: &mut [f64]) {
        assert!(i < self.n, "sample {i} out of range 0..{}", self.n);
        assert_eq!(z.len(), self.dim(), "output buffer length");
        let mut rng = stream(self.seed, DOMAIN_SAMPLE, i as u64);
        match self.design {
            Design::Plain => {
                for zk in z.iter_mut() {
                    *zk = StandardNormal.sample(&mut rng);
                }
            }
            Design::LatinHypercube => {
                let n = self.n as f64;
                for (k, zk) in z.iter_mut().enumerate() {
                    let stratum = f64::from(self.perms[k * self.n + i]);
                    *zk = std_normal_quantile((stratum + open01(&mut rng)) / n);
                }
            }
        }
        if let Some(l) = &self.chol {
            // z <- L z in place: row k needs z_0..=z_k, so go from the last row up.
            for k in (0..z.len()).rev() {
                z[k] = (0..=k).map(|j| l[(k, j)] * z[j]).sum();
            }
        }
    }

    /// Sample number `i` (in `0..n_samples()`), written to `out` (length `dim()`).
    ///
    /// A pure function of `(seed, i)` and, for the Latin hypercube, of the permutations drawn
    /// once in [`Sampler::new`]; results therefore do not depend on the number of threads or on
    /// the order in which samples are evaluated. The generator is the portable Xoshiro256++,
    /// seeded per sample from `(seed, i)` by SplitMix64; plain normals come from `rand_distr`'s
    /// ziggurat, so a given seed reproduces the same samples as long as `rand_distr` is not
    /// upgraded to a value-changing release.
    ///
    /// # Panics
    /// If `i >= n_samples()` or `out.len() != dim()`.
    pub fn sample(&self, i: usize, out: &mut [f64]) {
        self.standard_normals(i, out);
        for (x, d) in out.iter_mut().zip(&self.dists) {
            *x = d.from_standard_normal(*x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn normals(n: usize) -> Vec<Dist> {
        vec![Dist::Normal { mean: 0.0, sd: 1.0 }; n]
    }

    #[test]
    fn samples_are_pure_functions_of_seed_and_index() {
        for design in [Design::Plain, Design::LatinHypercube] {
            let a = Sampler::new(normals(3), None, design, 100, 7).expect("valid");
            let b = Sampler::new(normals(3), None, design, 100, 7).expect("valid");
            let c = Sampler::new(normals(3), None, design, 100, 8).expect("valid");
            let (mut x, mut y, mut w) = ([0.0; 3], [0.0; 3], [0.0; 3]);
            for i in (0..100).rev() {
                a.sample(i, &mut x);
                b.sample(i, &mut y);
                c.sample(i, &mut w);
                assert_eq!(x, y);
                assert_ne!(x, w);
            }
            // repeated evaluation gives the same result
            a.sample(5, &mut x);
            a.sample(6, &mut y);
            a.sample(5, &mut w);
            assert_eq!(x, w);
            assert_ne!(x, y);
        }
    }

    #[test]
    fn latin_hypercube_hits_every_stratum_once() {
        let n = 1000;
        let dists = vec![
            Dist::Normal { mean: 0.0, sd: 1.0 },
            Dist::Normal { mean: 0.0, sd: 1.0 },
            Dist::Normal { mean: 0.0, sd: 1.0 },
        ];
        let s = Sampler::new(dists, None, Design::LatinHypercube, n, 42).expect("valid");
        // stratum boundaries Phi^-1(k/n), k = 0..=n
        let bounds: Vec<f64> = (0..=n)
            .map(|k| std_normal_quantile(k as f64 / n as f64))
            .collect();
        let mut hits = vec![vec![0u32; n]; 3];
        let mut x = [0.0; 3];
        for i in 0..n {
            s.sample(i, &mut x);
            for (k, &xk) in x.iter().enumerate() {
                // the stratum is the last boundary <= x
                let stratum = bounds.partition_point(|&b| b <= xk) - 1;
                hits[k][stratum] += 1;
            }
        }
        for h in &hits {
            assert!(h.iter().all(|&c| c == 1));
        }
    }

    #[test]
    fn latin_hypercube_stratifies_the_probability_scale_of_any_marginal() {
        // lognormal marginal: stratum k holds F(x) in [k/n, (k+1)/n)
        let n = 200;
        let d = Dist::LogNormal {
            mean: 1600.0,
            sd: 400.0,
        };
        let s = Sampler::new(vec![d], None, Design::LatinHypercube, n, 3).expect("valid");
        let bounds: Vec<f64> = (0..=n).map(|k| d.quantile(k as f64 / n as f64)).collect();
        let mut hits = vec![0u32; n];
        let mut x = [0.0];
        for i in 0..n {
            s.sample(i, &mut x);
            hits[bounds.partition_point(|&b| b <= x[0]) - 1] += 1;
        }
        assert!(hits.iter().all(|&c| c == 1));
    }

    #[test]
    fn identity_correlation_is_the_independent_case() {
        let a = Sampler::new(normals(2), None, Design::Plain, 10, 1).expect("valid");
        let b = Sampler::new(
            normals(2),
            Some(DMatrix::identity(2, 2)),
            Design::Plain,
            10,
            1,
        )
        .expect("valid");
        let (mut x, mut y) = ([0.0; 2], [0.0; 2]);
        for i in 0..10 {
            a.sample(i, &mut x);
            b.sample(i, &mut y);
            assert_eq!(x, y);
        }
    }

    #[test]
    fn first_correlated_input_is_untouched_by_the_copula() {
        let r = DMatrix::from_row_slice(2, 2, &[1.0, 0.8, 0.8, 1.0]);
        let a = Sampler::new(normals(2), None, Design::LatinHypercube, 50, 9).expect("valid");
        let b = Sampler::new(normals(2), Some(r), Design::LatinHypercube, 50, 9).expect("valid");
        let (mut x, mut y) = ([0.0; 2], [0.0; 2]);
        for i in 0..50 {
            a.sample(i, &mut x);
            b.sample(i, &mut y);
            assert_eq!(x[0], y[0]);
            assert!((y[1] - (0.8 * x[0] + 0.6 * x[1])).abs() < 1e-12);
        }
    }

    #[test]
    fn constructor_errors() {
        assert!(matches!(
            Sampler::new(normals(2), None, Design::Plain, 0, 1),
            Err(StatsError::NoSamples)
        ));
        let bad = vec![Dist::Normal {
            mean: 1.0,
            sd: -3.0,
        }];
        let e = Sampler::new(bad, None, Design::Plain, 10, 1).expect_err("negative sd");
        assert_eq!(
            e.to_string(),
            "parameter 'input 0': negative standard deviation -3"
        );
        let r = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(Sampler::new(normals(2), Some(r), Design::Plain, 10, 1).is_err());
    }

    #[test]
    fn open_uniforms_stay_inside_the_unit_interval() {
        let mut rng = stream(0, 0, 0);
        for _ in 0..10_000 {
            let u = open01(&mut rng);
            assert!(u > 0.0 && u < 1.0);
        }
    }

    #[test]
    fn no_inputs() {
        let s = Sampler::new(Vec::new(), None, Design::LatinHypercube, 5, 1).expect("valid");
        let mut x: [f64; 0] = [];
        s.sample(4, &mut x);
        assert_eq!(s.dim(), 0);
        assert_eq!(s.n_samples(), 5);
    }
}
