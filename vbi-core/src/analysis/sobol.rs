//! Variance-based sensitivity: first-order and total Sobol indices over time by Monte Carlo,
//! with bootstrap confidence intervals (`docs/sobol.md`).
//!
//! # The design and the estimators
//! Saltelli's pick-freeze design: two independent `N x k` matrices `A` and `B` of the `k`
//! inputs, and for each input `i` the matrix `A_B^(i)`, `A` with its column `i` taken from `B`.
//! Every row of every matrix is one model evaluation, `N (k + 2)` in all (one more, at the
//! inputs' medians, gives the shift below). With `y_A`, `y_B`, `y_i` the outputs of a row of
//! `A`, `B` and `A_B^(i)`, and `d_i = y_i - y_A`:
//!
//! ```text
//! V      = the sample variance of the 2N outputs of A and B
//! S_i    = (1/N) sum (y_B - mean(y_B)) d_i / V      (Saltelli et al. 2010, centred)
//! S_Ti   = (1/(2N)) sum d_i^2 / V                   (Jansen 1999)
//! ```
//!
//! Saltelli 2010 write the first-order numerator as `mean(y_B d_i)`; `E[d_i] = 0`, so centring
//! `y_B` changes nothing in expectation but removes the variance that a large mean adds (the
//! bridge's mean displacement is 11 to 15 standard deviations from zero). Every output is
//! also shifted by its value at the inputs' medians before the sums, so the sums of squares do
//! not cancel. An output that does not vary (`V = 0`, the bridge at rest at `t = 0`) has no
//! indices: NaN in [`SobolIndices`], `-` in the table, `null` in JSON.
//!
//! # Confidence intervals
//! The bootstrap over the `N` rows (a row is `y_A`, `y_B` and the `k` values `y_i`): `B`
//! replicates ([`SobolOptions::bootstrap`]), each the estimators on `N` rows drawn with
//! replacement, and the 95% percentile interval (the 2.5% and 97.5% quantiles of the
//! replicates). The rows are kept only at the times the intervals are asked for
//! ([`saltelli`]'s `ci_idx`: the table's times and a coarse grid for the plot), which bounds
//! the memory at `8 N (k + 2)` bytes per such time.
//!
//! # Inputs
//! The estimator works on `k` independent uniforms `u` on `(0, 1)`. A bridge study maps them
//! to its random parameters ([`sobol`]): `z_i = Phi^-1(u_i)`, correlated as `z <- L z` by the
//! lower Cholesky factor of the scenario's correlation matrix (the Gaussian copula of
//! [`crate::stats::Sampler`]), then `x_i = F_i^-1(Phi(z_i))` by each parameter's marginal
//! ([`crate::stats::Dist::from_standard_normal`]). Independent inputs have `L = I` and the
//! indices are the usual ones. With correlated inputs the index of parameter `i` is that of
//! `u_i`, the part of `x_i` independent of the parameters before it (in the model file's
//! order): the first parameter's indices include what it moves through its correlations, the
//! later ones only their own independent part (the "ordered" Sobol indices of the Rosenblatt /
//! Cholesky transform). The report says so, and the comparison with the first-order
//! importance factors is not made then (their correlated shares are another decomposition).
//!
//! On a road with random phases the phases are one more input, the group named `road`
//! ([`ROAD_GROUP`]): one column of `u`, its value the seed of all the harmonics' phases
//! (`u.to_bits()`, [`crate::road::draw_phases`]), so `A_B^(road)` is `A`'s parameters on
//! `B`'s road. Its first-order index is the share of the variance the phases cause alone.
//!
//! A row with an evaluation the model refuses (a `require` failed) or whose output is not
//! finite is rejected as a whole and counted, never folded in.
//!
//! # Reproducibility
//! Row `j` is a pure function of the seed and `j`, rows are evaluated in blocks of
//! [`crate::stats::mc::BLOCK`] whose sums are merged in block order, and each bootstrap
//! replicate draws its rows from its own stream: the result does not depend on the number of
//! threads.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use nalgebra::DMatrix;
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::error::AnalysisError;
use super::methods::{prepare, Estimate, Grid, Surface};
use super::scenario::Scenario;
use crate::eval::{check_requirements, evaluate_into, Request, Workspace};
use crate::lower::plan::Kernels;
use crate::stats::mc::{BLOCK, MAX_REJECTIONS};
use crate::stats::moments::correlation_cholesky;
use crate::stats::sampling::{open01, stream};
use crate::stats::{std_normal_quantile, StatsError};

/// The default number of bootstrap replicates.
pub const DEFAULT_BOOTSTRAP: usize = 200;

/// The name of the random road phases' group among the inputs.
pub const ROAD_GROUP: &str = "road";

/// How far below 1 the whole 95% interval of the sum of the first-order indices must lie for
/// the table to report interactions (so that a significant but negligible share is not
/// flagged).
pub const INTERACTION_TOLERANCE: f64 = 0.01;

/// How far outside the 95% interval of a Sobol first-order index the first-order importance
/// factor must lie for the table to report nonlinearity.
pub const NONLINEARITY_TOLERANCE: f64 = 0.01;

/// The most times (besides the table's) at which a study keeps the rows for the bootstrap (a
/// coarse grid over the history, for the plot's bands).
pub const PLOT_CI_TIMES: usize = 40;

/// Domain tag of the rows' random streams.
const DOMAIN_ROWS: u64 = 0x534f_424f_4c52_0001;
/// Domain tag of the bootstrap replicates' streams.
const DOMAIN_BOOT: u64 = 0x534f_424f_4c42_0002;

/// Blocks handed to the thread pool at once, per thread.
const BLOCKS_PER_THREAD: usize = 16;

/// Settings of a Sobol run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct SobolOptions {
    /// `N`, the rows of each of the matrices `A` and `B`; the run evaluates the model
    /// `N (k + 2) + 1` times.
    pub base_samples: usize,
    /// Seed of the rows and of the bootstrap.
    pub seed: u64,
    /// Bootstrap replicates (0: no confidence intervals).
    pub bootstrap: usize,
}

/// Where the first-order importance factors and the Sobol indices disagree, at the times with
/// confidence intervals.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// The first-order importance factor of each input at every time, `[time][input]`: its
    /// share of the first-order variance, `g_i^2 sd_i^2 / Var_first` (the normalised square of
    /// [`Estimate::sd_by_parameter`]); for the road group `Var_phi / Var_first`. These are the
    /// Sobol indices of the response's linearisation. NaN where the first-order variance is 0.
    pub importance: Vec<Vec<f64>>,
    /// At each time of [`SobolIndices::ci_idx`], for each input: the importance factor lies more
    /// than [`NONLINEARITY_TOLERANCE`] outside the 95% interval of the Sobol first-order index
    /// (the response is not linear in that input over its spread).
    pub nonlinear: Vec<Vec<bool>>,
    /// At each time of [`SobolIndices::ci_idx`]: the whole 95% interval of the sum of the
    /// first-order indices lies more than [`INTERACTION_TOLERANCE`] below 1 (a share of the
    /// variance comes from inputs acting together, which no first-order analysis sees).
    pub interactions: Vec<bool>,
}

/// First-order and total Sobol indices of every output (time), with bootstrap intervals.
///
/// Every `[time][input]` array has one row per time of the grid and one entry per input in
/// [`SobolIndices::inputs`] order; the intervals are at the times of
/// [`SobolIndices::ci_idx`] only, `[k][input]` for the `k`-th of them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SobolIndices {
    /// The inputs: the random parameters (in the model file's order), then [`ROAD_GROUP`] on a
    /// road with random phases.
    pub inputs: Vec<String>,
    /// The settings.
    pub options: SobolOptions,
    /// Model evaluations, `N (k + 2) + 1`.
    pub evaluations: usize,
    /// Rows whose `k + 2` evaluations entered the sums.
    pub accepted: usize,
    /// Rows rejected: an evaluation the model refused, or an output not finite.
    pub rejected: usize,
    /// The first few rejections: row and reason.
    pub rejections: Vec<(usize, String)>,
    /// Whether the inputs are correlated (the indices are then the ordered ones, see the
    /// module documentation).
    pub correlated: bool,
    /// The mean of the `2N` outputs of `A` and `B`, per time.
    pub mean: Vec<f64>,
    /// Their variance `V`, per time.
    pub variance: Vec<f64>,
    /// First-order indices `S_i`, `[time][input]`.
    pub first: Vec<Vec<f64>>,
    /// Total indices `S_Ti`, `[time][input]`.
    pub total: Vec<Vec<f64>>,
    /// `sum_i S_i` per time (1 for an additive response, less with interactions).
    pub sum_first: Vec<f64>,
    /// Indices into the times of the intervals below (sorted, distinct).
    pub ci_idx: Vec<usize>,
    /// 95% bootstrap intervals `(low, high)` of `S_i`, `[k][input]`.
    pub first_ci95: Vec<Vec<(f64, f64)>>,
    /// 95% bootstrap intervals of `S_Ti`, `[k][input]`.
    pub total_ci95: Vec<Vec<(f64, f64)>>,
    /// 95% bootstrap intervals of `sum_i S_i`, `[k]`.
    pub sum_first_ci95: Vec<(f64, f64)>,
    /// The comparison with the first-order importance factors (`None` with correlated inputs,
    /// or until [`SobolIndices::compare`] is called).
    pub comparison: Option<Comparison>,
    /// Wall time.
    #[serde(skip)]
    pub wall: Duration,
}

/// The sums the estimators need, per output `t` and input `i` (entry `t * dim + i`), of
/// shifted outputs.
#[derive(Clone, Debug)]
struct Sums {
    n: usize,
    dim: usize,
    sa: Vec<f64>,
    sb: Vec<f64>,
    saa: Vec<f64>,
    sbb: Vec<f64>,
    /// `sum d_i`.
    sd: Vec<f64>,
    /// `sum y_B d_i`.
    sbd: Vec<f64>,
    /// `sum d_i^2`.
    sdd: Vec<f64>,
}

impl Sums {
    fn new(n_out: usize, dim: usize) -> Self {
        Sums {
            n: 0,
            dim,
            sa: vec![0.0; n_out],
            sb: vec![0.0; n_out],
            saa: vec![0.0; n_out],
            sbb: vec![0.0; n_out],
            sd: vec![0.0; n_out * dim],
            sbd: vec![0.0; n_out * dim],
            sdd: vec![0.0; n_out * dim],
        }
    }

    /// One row: `ya`, `yb` per output, `yab[i * n_out + t]`.
    fn add(&mut self, ya: &[f64], yb: &[f64], yab: &[f64]) {
        let n_out = ya.len();
        self.n += 1;
        for t in 0..n_out {
            let (a, b) = (ya[t], yb[t]);
            self.sa[t] += a;
            self.sb[t] += b;
            self.saa[t] += a * a;
            self.sbb[t] += b * b;
            for i in 0..self.dim {
                let d = yab[i * n_out + t] - a;
                let e = t * self.dim + i;
                self.sd[e] += d;
                self.sbd[e] += b * d;
                self.sdd[e] += d * d;
            }
        }
    }

    /// Folds a later block into this one.
    fn absorb(&mut self, o: &Sums) {
        self.n += o.n;
        let add = |a: &mut [f64], b: &[f64]| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.sa, &o.sa);
        add(&mut self.sb, &o.sb);
        add(&mut self.saa, &o.saa);
        add(&mut self.sbb, &o.sbb);
        add(&mut self.sd, &o.sd);
        add(&mut self.sbd, &o.sbd);
        add(&mut self.sdd, &o.sdd);
    }

    /// Mean (of the shifted outputs), variance, `S_i` and `S_Ti` of output `t` into `first`
    /// and `total`; NaN indices where the variance is 0 (to rounding).
    fn indices(&self, t: usize, first: &mut [f64], total: &mut [f64]) -> (f64, f64) {
        let n = self.n as f64;
        let s = self.sa[t] + self.sb[t];
        let ss = self.saa[t] + self.sbb[t];
        let mean = s / (2.0 * n);
        let v = ((ss - s * mean) / (2.0 * n - 1.0)).max(0.0);
        // a constant output leaves rounding noise of about eps * mean square
        let defined = v > 64.0 * f64::EPSILON * ss / (2.0 * n);
        let mb = self.sb[t] / n;
        for i in 0..self.dim {
            let e = t * self.dim + i;
            if defined {
                first[i] = (self.sbd[e] - mb * self.sd[e]) / n / v;
                total[i] = self.sdd[e] / (2.0 * n) / v;
            } else {
                first[i] = f64::NAN;
                total[i] = f64::NAN;
            }
        }
        (mean, if defined { v } else { 0.0 })
    }
}

/// The statistics of one block of rows.
struct Block {
    sums: Sums,
    /// The accepted rows' values at the interval times, row-major:
    /// `[y_A; y_B; y_1 .. y_k]`, each of `n_ci` values.
    kept: Vec<f64>,
    rejected: usize,
    rejections: Vec<(usize, String)>,
}

/// The `q` quantile of sorted finite values, linearly interpolated.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = q * (sorted.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The 95% percentile interval of replicates (NaN if any replicate is undefined).
fn percentile_ci(mut values: Vec<f64>) -> (f64, f64) {
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return (f64::NAN, f64::NAN);
    }
    values.sort_by(f64::total_cmp);
    (quantile(&values, 0.025), quantile(&values, 0.975))
}

/// Sobol indices of a model of `inputs.len()` independent uniform inputs on `(0, 1)` with
/// `n_out` outputs, by Saltelli's design with the Saltelli 2010 (first-order) and Jansen
/// (total) estimators (see the [module docs](self)); bootstrap intervals at the outputs
/// `ci_idx`.
///
/// `f(state, u, out)` fills `out` (preset to NaN) at the inputs `u`, or returns `Err(reason)`
/// to reject the row; `init` makes per-worker state. `progress`, if given, is called with the
/// rows done. Parallel (rayon) and reproducible whatever the number of threads.
///
/// Errors: no input, fewer than 2 base samples, an interval index out of range, fewer than 2
/// rows accepted.
pub fn saltelli<S, I, F>(
    inputs: Vec<String>,
    n_out: usize,
    options: SobolOptions,
    ci_idx: &[usize],
    init: I,
    f: F,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<SobolIndices, AnalysisError>
where
    I: Fn() -> S + Sync,
    F: Fn(&mut S, &[f64], &mut [f64]) -> Result<(), String> + Sync,
{
    let start = Instant::now();
    let dim = inputs.len();
    let n = options.base_samples;
    if dim == 0 {
        return Err(AnalysisError::Setting(
            "Sobol indices need at least one random input".into(),
        ));
    }
    if n < 2 {
        return Err(AnalysisError::Setting(format!(
            "Sobol indices need at least 2 base samples (rows of A and B), got {n}"
        )));
    }
    let mut ci: Vec<usize> = ci_idx.to_vec();
    ci.sort_unstable();
    ci.dedup();
    if let Some(&bad) = ci.iter().find(|&&t| t >= n_out) {
        return Err(AnalysisError::Setting(format!(
            "Sobol interval output {bad} is out of range (the model has {n_out} outputs)"
        )));
    }
    let keep = options.bootstrap > 0;
    let n_ci = if keep { ci.len() } else { 0 };

    // the shift: the outputs at the inputs' medians (0 where that evaluation fails)
    let mut shift = vec![f64::NAN; n_out];
    {
        let mut state = init();
        let mid = vec![0.5; dim];
        if f(&mut state, &mid, &mut shift).is_err() {
            shift.fill(0.0);
        }
        shift
            .iter_mut()
            .filter(|s| !s.is_finite())
            .for_each(|s| *s = 0.0);
    }

    let n_blocks = n.div_ceil(BLOCK);
    let round = rayon::current_num_threads().max(1) * BLOCKS_PER_THREAD;
    let step = n.div_ceil(100).max(1);
    let done = AtomicUsize::new(0);
    struct Scratch<S> {
        state: S,
        ua: Vec<f64>,
        ub: Vec<f64>,
        mix: Vec<f64>,
        ya: Vec<f64>,
        yb: Vec<f64>,
        yab: Vec<f64>,
    }
    let eval_block = |w: &mut Scratch<S>, b: usize| -> Block {
        let mut block = Block {
            sums: Sums::new(n_out, dim),
            kept: Vec::new(),
            rejected: 0,
            rejections: Vec::new(),
        };
        let lo = b * BLOCK;
        let hi = (lo + BLOCK).min(n);
        for j in lo..hi {
            let mut rng = stream(options.seed, DOMAIN_ROWS, j as u64);
            w.ua.iter_mut().for_each(|u| *u = open01(&mut rng));
            w.ub.iter_mut().for_each(|u| *u = open01(&mut rng));
            let mut run = |u: &[f64], out: &mut [f64], what: &dyn Fn() -> String| {
                out.fill(f64::NAN);
                f(&mut w.state, u, out).map_err(|e| format!("{}: {e}", what()))?;
                match out.iter().position(|y| !y.is_finite()) {
                    Some(t) => Err(format!("{}: output {t} is not finite: {}", what(), out[t])),
                    None => {
                        out.iter_mut().zip(&shift).for_each(|(y, s)| *y -= s);
                        Ok(())
                    }
                }
            };
            let mut result = run(&w.ua, &mut w.ya, &|| "A".into());
            if result.is_ok() {
                result = run(&w.ub, &mut w.yb, &|| "B".into());
            }
            for (i, name) in inputs.iter().enumerate() {
                if result.is_err() {
                    break;
                }
                w.mix.copy_from_slice(&w.ua);
                w.mix[i] = w.ub[i];
                let out = &mut w.yab[i * n_out..(i + 1) * n_out];
                result = run(&w.mix, out, &|| format!("A_B^({name})"));
            }
            match result {
                Err(reason) => {
                    block.rejected += 1;
                    if block.rejections.len() < MAX_REJECTIONS {
                        block.rejections.push((j, reason));
                    }
                }
                Ok(()) => {
                    block.sums.add(&w.ya, &w.yb, &w.yab);
                    if n_ci > 0 {
                        block.kept.extend(ci.iter().map(|&t| w.ya[t]));
                        block.kept.extend(ci.iter().map(|&t| w.yb[t]));
                        for i in 0..dim {
                            block.kept.extend(ci.iter().map(|&t| w.yab[i * n_out + t]));
                        }
                    }
                }
            }
        }
        if let Some(report) = progress {
            let before = done.fetch_add(hi - lo, Ordering::Relaxed);
            let after = before + (hi - lo);
            if after / step > before / step || after == n {
                report(after);
            }
        }
        block
    };

    let mut sums = Sums::new(n_out, dim);
    let mut kept: Vec<f64> = Vec::new();
    let mut rejected = 0;
    let mut rejections: Vec<(usize, String)> = Vec::new();
    let mut start_block = 0;
    while start_block < n_blocks {
        let end = (start_block + round).min(n_blocks);
        let blocks: Vec<Block> = (start_block..end)
            .into_par_iter()
            .map_init(
                || Scratch {
                    state: init(),
                    ua: vec![0.0; dim],
                    ub: vec![0.0; dim],
                    mix: vec![0.0; dim],
                    ya: vec![0.0; n_out],
                    yb: vec![0.0; n_out],
                    yab: vec![0.0; n_out * dim],
                },
                eval_block,
            )
            .collect();
        for b in blocks {
            sums.absorb(&b.sums);
            kept.extend_from_slice(&b.kept);
            rejected += b.rejected;
            let room = MAX_REJECTIONS.saturating_sub(rejections.len());
            rejections.extend(b.rejections.into_iter().take(room));
        }
        start_block = end;
    }
    let accepted = n - rejected;
    if accepted < 2 {
        let (index, reason) = rejections
            .first()
            .cloned()
            .unwrap_or((0, String::from("no reason given")));
        return Err(if accepted == 0 {
            StatsError::AllRejected {
                samples: n,
                index,
                reason,
            }
            .into()
        } else {
            AnalysisError::Setting(format!(
                "Sobol indices: only {accepted} of {n} rows accepted (row {index}: {reason}); \
                 they need at least 2"
            ))
        });
    }

    let mut first = vec![vec![0.0; dim]; n_out];
    let mut total = vec![vec![0.0; dim]; n_out];
    let mut mean = vec![0.0; n_out];
    let mut variance = vec![0.0; n_out];
    for t in 0..n_out {
        let (m, v) = sums.indices(t, &mut first[t], &mut total[t]);
        mean[t] = m + shift[t];
        variance[t] = v;
    }
    let sum_first = first.iter().map(|s| s.iter().sum()).collect();

    // the bootstrap over the kept rows
    let (mut first_ci95, mut total_ci95, mut sum_first_ci95) = (vec![], vec![], vec![]);
    if n_ci > 0 {
        let width = (2 + dim) * n_ci;
        // each replicate's S_i and S_Ti, `[c * dim + i]`
        type Replicate = (Vec<f64>, Vec<f64>);
        let replicates: Vec<Replicate> = (0..options.bootstrap)
            .into_par_iter()
            .map(|r| {
                let mut rng = stream(options.seed, DOMAIN_BOOT, r as u64);
                let mut s = Sums::new(n_ci, dim);
                for _ in 0..accepted {
                    let row = ((u128::from(rng.next_u64()) * accepted as u128) >> 64) as usize;
                    let v = &kept[row * width..(row + 1) * width];
                    s.add(&v[..n_ci], &v[n_ci..2 * n_ci], &v[2 * n_ci..]);
                }
                let mut f1 = vec![0.0; n_ci * dim];
                let mut ft = vec![0.0; n_ci * dim];
                for c in 0..n_ci {
                    s.indices(
                        c,
                        &mut f1[c * dim..(c + 1) * dim],
                        &mut ft[c * dim..(c + 1) * dim],
                    );
                }
                (f1, ft)
            })
            .collect();
        for c in 0..n_ci {
            let of = |pick: &dyn Fn(&Replicate) -> f64| {
                percentile_ci(replicates.iter().map(pick).collect())
            };
            first_ci95.push((0..dim).map(|i| of(&|r| r.0[c * dim + i])).collect());
            total_ci95.push((0..dim).map(|i| of(&|r| r.1[c * dim + i])).collect());
            sum_first_ci95.push(of(&|r| r.0[c * dim..(c + 1) * dim].iter().sum()));
        }
    }
    Ok(SobolIndices {
        inputs,
        options,
        evaluations: n * (dim + 2) + 1,
        accepted,
        rejected,
        rejections,
        correlated: false,
        mean,
        variance,
        first,
        total,
        sum_first,
        ci_idx: if n_ci > 0 { ci } else { Vec::new() },
        first_ci95,
        total_ci95,
        sum_first_ci95,
        comparison: None,
        wall: start.elapsed(),
    })
}

/// Sobol indices of a study's response at every time of the grid: the random parameters (and
/// the road's phases as the group [`ROAD_GROUP`] on a road with random phases) as the inputs,
/// mapped from the uniforms as the [module docs](self) say, each evaluation value-only
/// ([`evaluate_into`] with one [`Workspace`] per worker, as Monte Carlo). Intervals at the times
/// `ci_idx` (indices into `grid.times`). `progress` reports the rows done.
///
/// Errors: those of the scenario and grid, no random parameter, and those of [`saltelli`].
pub fn sobol(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    options: SobolOptions,
    ci_idx: &[usize],
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<SobolIndices, AnalysisError> {
    let (p, rnd, _) = prepare(k, sc, grid)?;
    if rnd.is_empty() {
        return Err(AnalysisError::Setting(
            "Sobol indices need at least one random parameter (--random)".into(),
        ));
    }
    let harmonics = match &grid.road {
        Surface::RandomPhases { road, .. } => Some(road.harmonics()?),
        _ => None,
    };
    let corr = sc.correlation_matrix()?;
    let nr = rnd.len();
    let chol: Option<DMatrix<f64>> = match &corr {
        Some(r) => Some(correlation_cholesky(r, nr)?),
        None => None,
    };
    let dists = sc.random_dists();
    let mut inputs = sc.random_names();
    if harmonics.is_some() {
        inputs.push(ROAD_GROUP.to_string());
    }
    let fixed = grid.road.profile();
    let x = grid.x;
    let base = grid.request(&p);
    let mut out = saltelli(
        inputs,
        grid.times.len(),
        options,
        ci_idx,
        || {
            (
                Workspace::default(),
                p.clone(),
                vec![0.0; nr],
                harmonics.clone(),
            )
        },
        |(ws, q, z, phased), u, out| {
            for (zi, &ui) in z.iter_mut().zip(u) {
                *zi = std_normal_quantile(ui);
            }
            if let Some(l) = &chol {
                // z <- L z in place: row k needs z_0..=z_k, so from the last row up
                for r in (0..nr).rev() {
                    z[r] = (0..=r).map(|c| l[(r, c)] * z[c]).sum();
                }
            }
            for ((&j, d), &zi) in rnd.iter().zip(&dists).zip(z.iter()) {
                q[j] = d.from_standard_normal(zi);
            }
            if let Some(profile) = phased.as_mut() {
                let phases = crate::road::draw_phases(profile.len(), u[nr].to_bits());
                profile.set_phases(phases).map_err(|e| e.to_string())?;
            }
            check_requirements(k, q, x).map_err(|e| e.to_string())?;
            let req = Request {
                params: q,
                ..base.with_road(phased.as_ref().or(fixed))
            };
            evaluate_into(k, &req, ws, out).map_err(|e| e.to_string())
        },
        progress,
    )?;
    out.correlated = corr.is_some();
    Ok(out)
}

impl SobolIndices {
    /// The comparison with a first-order estimate of the same study (its
    /// [`Estimate::sd_by_parameter`] in the random parameters' order, and on a road with random
    /// phases its [`Estimate::parts`] for the road group); `None` with correlated inputs.
    pub fn compare(&self, first: &Estimate) -> Option<Comparison> {
        if self.correlated {
            return None;
        }
        let dim = self.inputs.len();
        let n_par = first.sd_by_parameter.len();
        let importance: Vec<Vec<f64>> = (0..self.first.len())
            .map(|t| {
                let var = first.sd.get(t).map_or(f64::NAN, |s| s * s);
                (0..dim)
                    .map(|i| {
                        let share = if i < n_par {
                            let s = first.sd_by_parameter[i][t];
                            s * s.abs()
                        } else {
                            first.parts.as_ref().map_or(0.0, |p| p.phase[t].powi(2))
                        };
                        if var > 0.0 {
                            share / var
                        } else {
                            f64::NAN
                        }
                    })
                    .collect()
            })
            .collect();
        let nonlinear = self
            .ci_idx
            .iter()
            .zip(&self.first_ci95)
            .map(|(&t, cis)| {
                importance[t]
                    .iter()
                    .zip(cis)
                    .map(|(&eta, &(lo, hi))| {
                        eta.is_finite()
                            && lo.is_finite()
                            && (eta < lo - NONLINEARITY_TOLERANCE
                                || eta > hi + NONLINEARITY_TOLERANCE)
                    })
                    .collect()
            })
            .collect();
        let interactions = self
            .sum_first_ci95
            .iter()
            .map(|&(_, hi)| hi.is_finite() && hi < 1.0 - INTERACTION_TOLERANCE)
            .collect();
        Some(Comparison {
            importance,
            nonlinear,
            interactions,
        })
    }

    /// The position of time index `t` among [`SobolIndices::ci_idx`], if it has intervals.
    pub fn ci_at(&self, t: usize) -> Option<usize> {
        self.ci_idx.binary_search(&t).ok()
    }
}

/// The times a study keeps intervals at: the table's and at most [`PLOT_CI_TIMES`] others
/// spread evenly over the grid of `n_times` (sorted, distinct).
pub fn interval_times(n_times: usize, table_idx: &[usize]) -> Vec<usize> {
    let stride = n_times.div_ceil(PLOT_CI_TIMES).max(1);
    let mut idx: Vec<usize> = (0..n_times).step_by(stride).collect();
    if let Some(last) = n_times.checked_sub(1) {
        idx.push(last);
    }
    idx.extend(table_idx.iter().copied().filter(|&t| t < n_times));
    idx.sort_unstable();
    idx.dedup();
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linear(c: &[f64]) -> impl Fn(&mut (), &[f64], &mut [f64]) -> Result<(), String> + '_ {
        move |_, u, out| {
            out[0] = c.iter().zip(u).map(|(c, u)| c * u).sum();
            out[1] = 7.0;
            Ok(())
        }
    }

    fn names(k: usize) -> Vec<String> {
        (1..=k).map(|i| format!("x{i}")).collect()
    }

    #[test]
    fn an_additive_model_has_equal_first_and_total_and_a_constant_output_none() {
        let c = [1.0, 2.0, 3.0];
        let opts = SobolOptions {
            base_samples: 20_000,
            seed: 3,
            bootstrap: 50,
        };
        let s = saltelli(names(3), 2, opts, &[0, 1], || (), linear(&c), None).expect("runs");
        let var: f64 = c.iter().map(|c| c * c).sum();
        for (i, ci) in c.iter().enumerate() {
            let truth = ci * ci / var;
            assert!((s.first[0][i] - truth).abs() < 0.02, "{:?}", s.first[0]);
            assert!((s.total[0][i] - truth).abs() < 0.02, "{:?}", s.total[0]);
        }
        assert_eq!(s.evaluations, 20_000 * 5 + 1);
        assert!(
            s.first[1].iter().all(|v| v.is_nan()),
            "a constant has no index"
        );
        assert_eq!(s.variance[1], 0.0);
        assert_eq!(s.mean[1], 7.0);
        assert!(s.sum_first_ci95[1].0.is_nan());
    }

    #[test]
    fn the_same_seed_gives_the_same_numbers_on_any_thread_count() {
        let c = [1.0, -0.5];
        let opts = SobolOptions {
            base_samples: 700,
            seed: 9,
            bootstrap: 20,
        };
        let run = || saltelli(names(2), 2, opts, &[0], || (), linear(&c), None).expect("runs");
        let many = run();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool")
            .install(run);
        // output 0 (output 1 is constant: NaN indices, which compare unequal)
        assert_eq!(many.first[0], one.first[0]);
        assert_eq!(many.total[0], one.total[0]);
        assert_eq!(many.first_ci95[0], one.first_ci95[0]);
        assert_eq!(many.sum_first_ci95[0], one.sum_first_ci95[0]);
    }

    #[test]
    fn rejected_rows_are_counted_and_bad_settings_refused() {
        let opts = SobolOptions {
            base_samples: 2000,
            seed: 1,
            bootstrap: 0,
        };
        let s = saltelli(
            names(2),
            1,
            opts,
            &[0],
            || (),
            |_, u, out| {
                if u[0] > 0.9 {
                    return Err("u too large".into());
                }
                out[0] = u[0] + u[1];
                Ok(())
            },
            None,
        )
        .expect("runs");
        // a row fails if A's or B's u_0 exceeds 0.9: 1 - 0.81 of the rows
        let share = s.rejected as f64 / 2000.0;
        assert!((share - 0.19).abs() < 0.03, "{share}");
        assert!(s.rejections[0].1.contains("u too large"));
        assert!(s.ci_idx.is_empty() && s.first_ci95.is_empty());
        let bad = SobolOptions {
            base_samples: 1,
            ..opts
        };
        let e =
            saltelli(names(2), 1, bad, &[], || (), linear(&[1.0, 1.0]), None).expect_err("one row");
        assert!(e.to_string().contains("at least 2 base samples"), "{e}");
        let e = saltelli(names(2), 1, opts, &[3], || (), linear(&[1.0, 1.0]), None)
            .expect_err("bad index");
        assert!(e.to_string().contains("out of range"), "{e}");
        let e = saltelli(
            names(1),
            1,
            opts,
            &[],
            || (),
            |_, _, _| Err("never".into()),
            None,
        )
        .expect_err("all rejected");
        assert!(e.to_string().contains("never"), "{e}");
    }

    #[test]
    fn interval_times_hold_the_table_and_the_ends() {
        let idx = interval_times(801, &[160, 280, 360, 440]);
        assert!(idx.len() <= PLOT_CI_TIMES + 6);
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        for t in [0, 160, 280, 360, 440, 800] {
            assert!(idx.contains(&t), "{t}");
        }
        assert_eq!(interval_times(3, &[1]), vec![0, 1, 2]);
    }
}
