//! Streaming statistics and the parallel Monte Carlo driver.
//!
//! # Confidence intervals
//! With `n` accepted samples, sample mean `m`, sample variance `s^2` (divisor `n - 1`) and fourth
//! central moment `m4` (divisor `n`):
//!
//! * mean: `m ± 1.96 s / sqrt(n)`;
//! * standard deviation: the large-sample variance of the sample variance,
//!   `Var(s^2) ≈ (m4 - s^4 (n - 3)/(n - 1)) / n` (no normality assumed), gives the interval
//!   `s^2 ± 1.96 sqrt(Var(s^2))` on the variance, and its square roots (the lower end clipped at
//!   zero) give the interval on `s`. To first order this is the delta-method interval
//!   `s ± 1.96 sqrt(Var(s^2)) / (2 s)`, but it stays valid as `s -> 0` and is asymmetric like
//!   the exact chi-square interval.
//!
//! A deterministic output (zero spread) has `s = 0` and both intervals zero. With a single
//! accepted sample the spread is unknown: `sd` is reported as 0 and the intervals as infinite.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::error::StatsError;
use super::sampling::Sampler;

/// The two-sided 95% standard normal quantile, `Phi^-1(0.975)`.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Number of consecutive samples evaluated as one unit of work. Block accumulators are merged
/// in block order, so results do not depend on how blocks are spread over threads.
pub const BLOCK: usize = 64;

/// How many rejection reasons a run keeps (the first ones, by sample index).
pub const MAX_REJECTIONS: usize = 10;

/// Blocks handed to the thread pool at once, per thread.
const BLOCKS_PER_THREAD: usize = 16;

/// Streaming mean, variance and third and fourth central moments of several outputs
/// (Welford's update, with Pébay's formulas for the higher moments and for merging).
///
/// Every push carries one value per output, so all outputs share the count.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    count: u64,
    mean: Vec<f64>,
    /// Sums of squared deviations from the mean.
    m2: Vec<f64>,
    /// Sums of cubed deviations.
    m3: Vec<f64>,
    /// Sums of fourth powers of deviations.
    m4: Vec<f64>,
}

impl Accumulator {
    /// An empty accumulator for `n_out` outputs.
    pub fn new(n_out: usize) -> Self {
        Accumulator {
            count: 0,
            mean: vec![0.0; n_out],
            m2: vec![0.0; n_out],
            m3: vec![0.0; n_out],
            m4: vec![0.0; n_out],
        }
    }

    /// The number of outputs.
    pub fn n_out(&self) -> usize {
        self.mean.len()
    }

    /// Adds one observation (one value per output).
    ///
    /// # Panics
    /// If `y.len() != n_out()`.
    pub fn push(&mut self, y: &[f64]) {
        assert_eq!(y.len(), self.n_out(), "observation length");
        let n1 = self.count as f64;
        self.count += 1;
        let n = self.count as f64;
        for (k, &x) in y.iter().enumerate() {
            let delta = x - self.mean[k];
            let delta_n = delta / n;
            let delta_n2 = delta_n * delta_n;
            let term1 = delta * delta_n * n1;
            self.mean[k] += delta_n;
            self.m4[k] += term1 * delta_n2 * (n * n - 3.0 * n + 3.0) + 6.0 * delta_n2 * self.m2[k]
                - 4.0 * delta_n * self.m3[k];
            self.m3[k] += term1 * delta_n * (n - 2.0) - 3.0 * delta_n * self.m2[k];
            self.m2[k] += term1;
        }
    }

    /// Folds `other` into `self`, as if its observations had been pushed after those of `self`.
    ///
    /// # Panics
    /// If the two accumulators have different numbers of outputs.
    pub fn merge(&mut self, other: &Accumulator) {
        assert_eq!(self.n_out(), other.n_out(), "merging accumulators");
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            self.clone_from(other);
            return;
        }
        let na = self.count as f64;
        let nb = other.count as f64;
        let n = na + nb;
        for k in 0..self.n_out() {
            let (m2a, m3a) = (self.m2[k], self.m3[k]);
            let (m2b, m3b) = (other.m2[k], other.m3[k]);
            let delta = other.mean[k] - self.mean[k];
            let d2 = delta * delta;
            self.mean[k] += delta * nb / n;
            self.m4[k] += other.m4[k]
                + d2 * d2 * na * nb * (na * na - na * nb + nb * nb) / (n * n * n)
                + 6.0 * d2 * (na * na * m2b + nb * nb * m2a) / (n * n)
                + 4.0 * delta * (na * m3b - nb * m3a) / n;
            self.m3[k] += m3b
                + d2 * delta * na * nb * (na - nb) / (n * n)
                + 3.0 * delta * (na * m2b - nb * m2a) / n;
            self.m2[k] += m2b + d2 * na * nb / n;
        }
        self.count += other.count;
    }

    /// The number of observations.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The sample means (0 while empty).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The sample variances, divisor `n - 1` (NaN, undefined, with fewer than two
    /// observations: one sample says nothing about the spread).
    pub fn variance(&self) -> Vec<f64> {
        if self.count < 2 {
            return vec![f64::NAN; self.n_out()];
        }
        let d = (self.count - 1) as f64;
        self.m2.iter().map(|m2| (m2 / d).max(0.0)).collect()
    }

    /// The sample standard deviations, `sqrt` of [`Accumulator::variance`].
    pub fn sd(&self) -> Vec<f64> {
        self.variance().into_iter().map(f64::sqrt).collect()
    }

    /// The third central moments, divisor `n` (0 while empty).
    pub fn central_moment3(&self) -> Vec<f64> {
        self.moment(&self.m3)
    }

    /// The fourth central moments, divisor `n` (0 while empty).
    pub fn central_moment4(&self) -> Vec<f64> {
        self.moment(&self.m4)
    }

    /// A sum of powers of deviations divided by the count.
    fn moment(&self, sums: &[f64]) -> Vec<f64> {
        if self.count == 0 {
            return vec![0.0; sums.len()];
        }
        let n = self.count as f64;
        sums.iter().map(|s| s / n).collect()
    }

    /// Sample skewness `m3 / m2^(3/2)` (moments with divisor `n`); 0 for a constant output.
    pub fn skewness(&self) -> Vec<f64> {
        (0..self.n_out())
            .map(|k| {
                if self.m2[k] > 0.0 {
                    let n = self.count as f64;
                    n.sqrt() * self.m3[k] / self.m2[k].powf(1.5)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Sample excess kurtosis `m4 / m2^2 - 3` (moments with divisor `n`); 0 for a constant output.
    pub fn excess_kurtosis(&self) -> Vec<f64> {
        (0..self.n_out())
            .map(|k| {
                if self.m2[k] > 0.0 {
                    let n = self.count as f64;
                    n * self.m4[k] / (self.m2[k] * self.m2[k]) - 3.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Half-widths of the 95% confidence intervals of the means, `1.96 s / sqrt(n)` (NaN,
    /// undefined, with fewer than two observations).
    pub fn mean_ci95(&self) -> Vec<f64> {
        if self.count < 2 {
            return vec![f64::NAN; self.n_out()];
        }
        let sqrt_n = (self.count as f64).sqrt();
        self.sd().into_iter().map(|s| Z95 * s / sqrt_n).collect()
    }

    /// 95% confidence intervals `(lower, upper)` of the standard deviations, from the
    /// large-sample variance of the sample variance (see the [module docs](self)); NaN,
    /// undefined, with fewer than two observations.
    pub fn sd_ci95(&self) -> Vec<(f64, f64)> {
        if self.count < 2 {
            return vec![(f64::NAN, f64::NAN); self.n_out()];
        }
        let n = self.count as f64;
        self.variance()
            .into_iter()
            .zip(self.central_moment4())
            .map(|(s2, m4)| {
                let var_s2 = ((m4 - s2 * s2 * (n - 3.0) / (n - 1.0)) / n).max(0.0);
                let h = Z95 * var_s2.sqrt();
                ((s2 - h).max(0.0).sqrt(), (s2 + h).sqrt())
            })
            .collect()
    }
}

/// The outcome of a Monte Carlo run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct McResult {
    /// Samples drawn.
    pub samples: usize,
    /// Samples whose outputs entered the statistics.
    pub accepted: usize,
    /// Samples rejected by the model or for a non-finite output.
    pub rejected: usize,
    /// The first few rejection reasons (at most [`MAX_REJECTIONS`]), with the sample index, in
    /// index order.
    pub rejections: Vec<(usize, String)>,
    /// Sample mean of each output.
    pub mean: Vec<f64>,
    /// Sample standard deviation of each output.
    pub sd: Vec<f64>,
    /// 95% confidence interval half-widths of the means.
    pub mean_ci95: Vec<f64>,
    /// 95% confidence intervals `(lower, upper)` of the standard deviations.
    pub sd_ci95: Vec<(f64, f64)>,
}

/// The accepted samples' outputs with their indices, in index order ([`run_keeping`]).
pub type Kept = Vec<(usize, Vec<f64>)>;

/// The statistics of one block (or of the blocks merged so far).
struct Tally {
    acc: Accumulator,
    rejected: usize,
    rejections: Vec<(usize, String)>,
    /// The accepted samples' outputs, with their indices, in index order (only when kept).
    kept: Kept,
}

impl Tally {
    fn new(n_out: usize) -> Self {
        Tally {
            acc: Accumulator::new(n_out),
            rejected: 0,
            rejections: Vec::new(),
            kept: Vec::new(),
        }
    }

    fn reject(&mut self, index: usize, reason: String) {
        self.rejected += 1;
        if self.rejections.len() < MAX_REJECTIONS {
            self.rejections.push((index, reason));
        }
    }

    /// Folds a later block into this one.
    fn absorb(&mut self, block: Tally) {
        self.acc.merge(&block.acc);
        self.rejected += block.rejected;
        let room = MAX_REJECTIONS.saturating_sub(self.rejections.len());
        self.rejections
            .extend(block.rejections.into_iter().take(room));
        self.kept.extend(block.kept);
    }
}

/// Runs `f` on every sample of `sampler`, in parallel. See [`run_with_init`], which this calls
/// with no per-thread state.
pub fn run<F>(
    sampler: &Sampler,
    n_out: usize,
    f: F,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<McResult, StatsError>
where
    F: Fn(&[f64], &mut [f64]) -> Result<(), String> + Sync,
{
    run_with_init(
        sampler,
        n_out,
        || (),
        |_, _, theta, out| f(theta, out),
        progress,
    )
}

/// Runs `f` on every sample of `sampler` in parallel (rayon, in the current thread pool) and
/// gathers the statistics of its `n_out` outputs.
///
/// `init` makes per-worker scratch state (buffers, workspaces), handed to `f` as `&mut S`; it is
/// called once per chunk of work a rayon worker takes, so `f` must not rely on the state's
/// contents between calls. `f(state, i, theta, out)` receives the sample's index `i` (for
/// randomness of its own, drawn from the seed and `i`) and the sample `theta`, and fills `out`
/// (length `n_out`, preset to NaN, so an output left unset counts as non-finite), or returns
/// `Err(reason)` to reject the sample (say `zeta >= 1`, or a negative mass drawn).
///
/// Rejected samples are counted and never enter the statistics; so is a sample with a NaN or
/// infinite output, with a reason naming the output index. The first [`MAX_REJECTIONS`] reasons
/// are kept with their sample indices.
///
/// Samples are evaluated in blocks of [`BLOCK`] consecutive indices; each block has its own
/// accumulator, and the block accumulators are merged in block order. Since each sample is a
/// pure function of the seed and its index, the result is bit-identical whatever the number of
/// threads.
///
/// `progress`, if given, is called with the number of samples finished so far, from any thread,
/// at most about 100 times per run (and always once at the end, with the total).
///
/// Fails with [`StatsError::AllRejected`] if no sample was accepted.
pub fn run_with_init<S, I, F>(
    sampler: &Sampler,
    n_out: usize,
    init: I,
    f: F,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<McResult, StatsError>
where
    I: Fn() -> S + Sync,
    F: Fn(&mut S, usize, &[f64], &mut [f64]) -> Result<(), String> + Sync,
{
    drive(sampler, n_out, false, init, f, progress).map(|(r, _)| r)
}

/// [`run_with_init`], also returning every accepted sample's outputs with its index, in index
/// order (for statistics a stream cannot give: quantiles, histograms). The moments are
/// the same as [`run_with_init`]'s, bit for bit.
pub fn run_keeping<S, I, F>(
    sampler: &Sampler,
    n_out: usize,
    init: I,
    f: F,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<(McResult, Kept), StatsError>
where
    I: Fn() -> S + Sync,
    F: Fn(&mut S, usize, &[f64], &mut [f64]) -> Result<(), String> + Sync,
{
    drive(sampler, n_out, true, init, f, progress)
}

/// The driver of [`run_with_init`] and [`run_keeping`] (`keep`: store the accepted outputs).
fn drive<S, I, F>(
    sampler: &Sampler,
    n_out: usize,
    keep: bool,
    init: I,
    f: F,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<(McResult, Kept), StatsError>
where
    I: Fn() -> S + Sync,
    F: Fn(&mut S, usize, &[f64], &mut [f64]) -> Result<(), String> + Sync,
{
    let n = sampler.n_samples();
    let dim = sampler.dim();
    let n_blocks = n.div_ceil(BLOCK);
    let step = n.div_ceil(100).max(1);
    let done = AtomicUsize::new(0);
    let round = rayon::current_num_threads().max(1) * BLOCKS_PER_THREAD;

    let eval_block = |(state, theta, out): &mut (S, Vec<f64>, Vec<f64>), b: usize| {
        let mut tally = Tally::new(n_out);
        let lo = b * BLOCK;
        let hi = (lo + BLOCK).min(n);
        for i in lo..hi {
            sampler.sample(i, theta);
            out.fill(f64::NAN);
            match f(state, i, theta, out) {
                Err(reason) => tally.reject(i, reason),
                Ok(()) => match out.iter().position(|y| !y.is_finite()) {
                    Some(k) => tally.reject(i, format!("output {k} is not finite: {}", out[k])),
                    None => {
                        tally.acc.push(out);
                        if keep {
                            tally.kept.push((i, out.clone()));
                        }
                    }
                },
            }
        }
        if let Some(report) = progress {
            let before = done.fetch_add(hi - lo, Ordering::Relaxed);
            let after = before + (hi - lo);
            if after / step > before / step || after == n {
                report(after);
            }
        }
        tally
    };

    let mut total = Tally::new(n_out);
    let mut start = 0;
    while start < n_blocks {
        let end = (start + round).min(n_blocks);
        let tallies: Vec<Tally> = (start..end)
            .into_par_iter()
            .map_init(|| (init(), vec![0.0; dim], vec![0.0; n_out]), eval_block)
            .collect();
        for t in tallies {
            total.absorb(t);
        }
        start = end;
    }

    let accepted = n - total.rejected;
    if accepted == 0 {
        let (index, reason) = total
            .rejections
            .first()
            .cloned()
            .unwrap_or((0, String::from("no reason given")));
        return Err(StatsError::AllRejected {
            samples: n,
            index,
            reason,
        });
    }
    let result = McResult {
        samples: n,
        accepted,
        rejected: total.rejected,
        rejections: total.rejections,
        mean: total.acc.mean().to_vec(),
        sd: total.acc.sd(),
        mean_ci95: total.acc.mean_ci95(),
        sd_ci95: total.acc.sd_ci95(),
    };
    Ok((result, total.kept))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::dist::Dist;
    use crate::stats::sampling::Design;
    use vbi_test_utils::close;

    /// Two-pass reference moments of a data set: mean, sum of squared, cubed, 4th-power deviations.
    fn two_pass(x: &[f64]) -> (f64, f64, f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sum = |p: i32| x.iter().map(|v| (v - mean).powi(p)).sum::<f64>();
        (mean, sum(2), sum(3), sum(4))
    }

    fn data(n: usize, seed: u64) -> Vec<f64> {
        let d = Dist::LogNormal { mean: 3.0, sd: 1.5 };
        let s = Sampler::new(vec![d], None, Design::Plain, n, seed).expect("valid");
        let mut x = [0.0];
        (0..n)
            .map(|i| {
                s.sample(i, &mut x);
                x[0]
            })
            .collect()
    }

    #[test]
    fn streaming_moments_match_two_pass() {
        let x = data(1000, 1);
        let mut acc = Accumulator::new(2);
        for &v in &x {
            acc.push(&[v, -2.0 * v + 1e6]);
        }
        let (mean, s2, s3, s4) = two_pass(&x);
        let n = x.len() as f64;
        assert_eq!(acc.count(), 1000);
        assert!(close(acc.mean()[0], mean, 1e-13));
        assert!(close(acc.variance()[0], s2 / (n - 1.0), 1e-12));
        assert!(close(acc.central_moment3()[0], s3 / n, 1e-10));
        assert!(close(acc.central_moment4()[0], s4 / n, 1e-10));
        // an affine map scales the moments
        assert!(close(acc.sd()[1], 2.0 * acc.sd()[0], 1e-9));
        assert!(close(acc.skewness()[1], -acc.skewness()[0], 1e-6));
        assert!(close(
            acc.excess_kurtosis()[1],
            acc.excess_kurtosis()[0],
            1e-6
        ));
    }

    #[test]
    fn merging_equals_pushing_everything() {
        let x = data(777, 2);
        let mut whole = Accumulator::new(1);
        x.iter().for_each(|&v| whole.push(&[v]));
        let mut merged = Accumulator::new(1);
        for chunk in x.chunks(100) {
            let mut part = Accumulator::new(1);
            chunk.iter().for_each(|&v| part.push(&[v]));
            merged.merge(&part);
        }
        merged.merge(&Accumulator::new(1));
        assert_eq!(merged.count(), whole.count());
        assert!(close(merged.mean()[0], whole.mean()[0], 1e-13));
        assert!(close(merged.variance()[0], whole.variance()[0], 1e-12));
        assert!(close(
            merged.central_moment3()[0],
            whole.central_moment3()[0],
            1e-10
        ));
        assert!(close(
            merged.central_moment4()[0],
            whole.central_moment4()[0],
            1e-10
        ));
    }

    #[test]
    fn empty_and_single_observation() {
        let mut acc = Accumulator::new(1);
        assert_eq!(acc.mean(), &[0.0]);
        assert!(acc.sd()[0].is_nan(), "no sample: SD undefined");
        acc.push(&[4.0]);
        assert_eq!(acc.mean(), &[4.0]);
        // one sample: the SD and both intervals are undefined, not 0 or infinite
        assert!(acc.sd()[0].is_nan());
        assert!(acc.mean_ci95()[0].is_nan());
        assert!(acc.sd_ci95()[0].0.is_nan() && acc.sd_ci95()[0].1.is_nan());
        acc.push(&[6.0]);
        assert_eq!(acc.sd(), vec![2f64.sqrt()]);
    }

    #[test]
    fn deterministic_model_has_zero_spread() {
        let dists = vec![
            Dist::Normal {
                mean: 3.2e10,
                sd: 0.0,
            },
            Dist::LogNormal {
                mean: 5200.0,
                sd: 0.0,
            },
        ];
        for design in [Design::Plain, Design::LatinHypercube] {
            let s = Sampler::new(dists.clone(), None, design, 500, 11).expect("valid");
            let r = run(
                &s,
                2,
                |t, y| {
                    y[0] = t[0] / t[1];
                    y[1] = -0.1 * t[0].sqrt();
                    Ok(())
                },
                None,
            )
            .expect("run");
            assert_eq!(r.accepted, 500);
            assert_eq!(r.mean, vec![3.2e10 / 5200.0, -0.1 * 3.2e10f64.sqrt()]);
            assert_eq!(r.sd, vec![0.0, 0.0]);
            assert_eq!(r.mean_ci95, vec![0.0, 0.0]);
            assert_eq!(r.sd_ci95, vec![(0.0, 0.0), (0.0, 0.0)]);
        }
    }

    #[test]
    fn rejections_are_counted_not_folded_in() {
        let s = Sampler::new(
            vec![Dist::Normal { mean: 0.0, sd: 1.0 }],
            None,
            Design::Plain,
            20_000,
            5,
        )
        .expect("valid");
        // reject the upper ~10% tail (Phi^-1(0.9) = 1.2816)
        let r = run(
            &s,
            1,
            |t, y| {
                if t[0] > 1.281_551_565_545 {
                    return Err(format!("theta {} too large", t[0]));
                }
                y[0] = t[0];
                Ok(())
            },
            None,
        )
        .expect("run");
        assert_eq!(r.samples, 20_000);
        assert_eq!(r.accepted + r.rejected, r.samples);
        let frac = r.rejected as f64 / r.samples as f64;
        // binomial sd of the fraction: sqrt(0.09 / 20000) = 0.0021
        assert!((frac - 0.1).abs() < 0.01, "rejected fraction {frac}");
        assert_eq!(r.rejections.len(), MAX_REJECTIONS);
        assert!(r.rejections.windows(2).all(|w| w[0].0 < w[1].0));
        let mut x = [0.0];
        for (i, reason) in &r.rejections {
            s.sample(*i, &mut x);
            assert!(x[0] > 1.281_551_565_545);
            assert!(reason.contains("too large"));
        }
        // every accepted value is below the cut, so the mean is the truncated normal's
        // E = -phi(c)/Phi(c) = -0.19499
        assert!((r.mean[0] + 0.194_998).abs() < 3.0 * r.mean_ci95[0]);
    }

    #[test]
    fn non_finite_outputs_are_rejections() {
        let s = Sampler::new(
            vec![Dist::Normal { mean: 0.0, sd: 1.0 }],
            None,
            Design::Plain,
            1000,
            5,
        )
        .expect("valid");
        let r = run(
            &s,
            2,
            |t, y| {
                y[0] = t[0];
                // output 1 is NaN for negative draws, left unset for large ones
                if t[0] < 1.0 {
                    y[1] = t[0].sqrt();
                }
                Ok(())
            },
            None,
        )
        .expect("run");
        // P(theta < 0) + P(theta >= 1) = 0.5 + 0.1587
        assert!(
            r.rejected > 610 && r.rejected < 710,
            "{} rejected",
            r.rejected
        );
        assert!(r
            .rejections
            .iter()
            .all(|(_, why)| why.starts_with("output 1")));
        assert!(r.mean[1] > 0.0);
    }

    #[test]
    fn all_rejected_is_an_error() {
        let s = Sampler::new(Vec::new(), None, Design::Plain, 10, 5).expect("valid");
        let e = run(&s, 1, |_, _| Err("zeta >= 1".into()), None).expect_err("all rejected");
        assert!(matches!(
            e,
            StatsError::AllRejected {
                samples: 10,
                index: 0,
                ..
            }
        ));
        assert!(e.to_string().contains("zeta >= 1"));
    }

    #[test]
    fn progress_is_reported_sparingly_and_ends_at_the_total() {
        use std::sync::Mutex;
        let s = Sampler::new(
            vec![Dist::Normal { mean: 0.0, sd: 1.0 }],
            None,
            Design::Plain,
            100_000,
            5,
        )
        .expect("valid");
        let calls = Mutex::new(Vec::new());
        let report = |k: usize| {
            if let Ok(mut c) = calls.lock() {
                c.push(k);
            }
        };
        run(
            &s,
            1,
            |t, y| {
                y[0] = t[0];
                Ok(())
            },
            Some(&report),
        )
        .expect("run");
        let calls = calls.into_inner().expect("lock");
        assert!(
            calls.len() >= 50 && calls.len() <= 101,
            "{} calls",
            calls.len()
        );
        assert_eq!(calls.iter().max(), Some(&100_000));
    }

    #[test]
    fn keeping_gives_the_same_moments_and_every_accepted_output_in_index_order() {
        let s = Sampler::new(
            vec![Dist::Normal { mean: 0.0, sd: 1.0 }],
            None,
            Design::Plain,
            1000,
            3,
        )
        .expect("valid");
        let f = |_: &mut (), _: usize, t: &[f64], y: &mut [f64]| {
            if t[0] > 1.5 {
                return Err("too large".into());
            }
            y[0] = t[0];
            y[1] = 2.0 * t[0];
            Ok(())
        };
        let plain = run_with_init(&s, 2, || (), f, None).expect("run");
        let (kept_run, kept) = run_keeping(&s, 2, || (), f, None).expect("run");
        assert_eq!(plain, kept_run);
        assert_eq!(kept.len(), plain.accepted);
        assert!(kept.windows(2).all(|w| w[0].0 < w[1].0));
        let mut x = [0.0];
        for (i, y) in &kept {
            s.sample(*i, &mut x);
            assert_eq!(y, &vec![x[0], 2.0 * x[0]]);
        }
    }

    #[test]
    fn per_thread_state_is_usable() {
        let s = Sampler::new(
            vec![Dist::Normal { mean: 1.0, sd: 0.5 }; 3],
            None,
            Design::LatinHypercube,
            5000,
            8,
        )
        .expect("valid");
        let r = run_with_init(
            &s,
            1,
            || vec![0.0; 3],
            |buf, _, t, y| {
                for (b, x) in buf.iter_mut().zip(t) {
                    *b = x * x;
                }
                y[0] = buf.iter().sum();
                Ok(())
            },
            None,
        )
        .expect("run");
        // E = 3 (1 + 0.25)
        assert!((r.mean[0] - 3.75).abs() < r.mean_ci95[0] * 3.0);
    }
}
