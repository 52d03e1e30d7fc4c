//! Moments over a rough road with random phases, combined with parameter uncertainty.
//!
//! The road is `r(y) = sum_k a_k cos(w_k y - phi_k)` with the amplitudes `a_k` of a spectrum
//! ([`RandomRoad`]) and phases independent and uniform on `[0, 2 pi)`, independent of the
//! parameters `theta`. The response is linear in `r`:
//!
//! ```text
//! W(theta, phi) = W_0(theta) + sum_k a_k Re(exp(-i phi_k) Z_k(theta))
//! ```
//!
//! (`W_0` the smooth-road response, `Z_k = C_k + i S_k` the responses to `cos(w_k y)` and
//! `sin(w_k y)`; [`crate::road::phase`]). Over the phases alone, exactly: `E_phi[W] = W_0` and
//! `Var_phi[W] = sum_k a_k^2/2 |Z_k|^2`. The law of total variance gives
//!
//! ```text
//! Var[W] = E_theta[ Var_phi[W] ] + Var_theta[ W_0(theta) ]
//! ```
//!
//! The first order ([`super::first_order`] on a grid whose road is
//! [`super::Surface::RandomPhases`]) takes each term to first order in the parameters, as the
//! smooth-road first order does: `E_theta[Var_phi] ~ Var_phi(mu)` (the phase variance at the mean
//! parameters) and `Var_theta[W_0] ~ g_0' C g_0` (the smooth response's gradient). Optionally it
//! adds the *roughness-sensitivity* term `sum_k a_k^2/2 (grad C_k' C grad C_k + grad S_k' C grad
//! S_k)`, the parameter variance of the roughness response. With it the result is the exact mean
//! and variance, over parameters and phases, of the first-order Taylor polynomial of `W` in the
//! parameters; without it that term (of the same order, `sd^2 Var_phi`, as the neglected
//! curvature of `Var_phi`) is left out. The mean is `W_0(mu)` either way.
//!
//! Monte Carlo ([`super::monte_carlo`] on such a grid) is the reference: every sample draws the parameters and a fresh
//! set of phases (from the seed and the sample index, so runs are reproducible whatever the
//! number of threads).

use std::time::Instant;

use super::error::AnalysisError;
use super::methods::{prepare, signed_sqrt, Estimate, Grid, Method, SdParts};
use super::scenario::Scenario;
use crate::eval::{self, Order, Request};
use crate::lower::plan::Kernels;
use crate::road::phase;
use crate::road::{Profile, Psd, SynthesisOptions};
use crate::stats;

/// A road with random phases: the harmonics of a spectrum (`synthesis.seed` is not used).
#[derive(Clone, Debug, PartialEq)]
pub struct RandomRoad {
    /// The roughness spectrum the harmonics' amplitudes come from.
    pub psd: Psd,
    /// The harmonics' frequencies (period and number); the seed is ignored.
    pub synthesis: SynthesisOptions,
}

impl RandomRoad {
    /// The harmonics (frequencies and amplitudes) with all phases 0.
    pub fn harmonics(&self) -> Result<Profile, AnalysisError> {
        let n = self.synthesis.n_harmonics;
        Ok(Profile::with_phases(
            &self.psd,
            &self.synthesis,
            vec![0.0; n],
        )?)
    }

    /// One realisation: the phases drawn from `seed` ([`crate::road::draw_phases`]).
    pub fn realisation(&self, seed: u64) -> Result<Profile, AnalysisError> {
        let n = self.synthesis.n_harmonics;
        let phases = crate::road::draw_phases(n, seed);
        Ok(Profile::with_phases(&self.psd, &self.synthesis, phases)?)
    }
}

/// First-order moments over parameters and random phases (see the module documentation), with
/// the parts of the SD in [`Estimate::parts`]; `sensitivity` adds the roughness-sensitivity
/// term. Called by [`super::first_order`] for [`super::Surface::RandomPhases`]. `progress`
/// reports the modes of the smooth evaluation, which follows the phase variance (and the
/// sensitivity).
pub(super) fn first_order(
    k: &dyn Kernels,
    sc: &Scenario,
    grid: &Grid,
    road: &RandomRoad,
    sensitivity: bool,
    progress: eval::ModeProgress<'_>,
) -> Result<Estimate, AnalysisError> {
    let start = Instant::now();
    let (p, rnd, cov) = prepare(k, sc, grid)?;
    let harmonics = road.harmonics()?;
    let times = &grid.times;
    let at_mean = grid.request(&p);
    // the phase parts first: their banks refuse too many modes before the smooth part runs
    let phase_var = phase::phase_variance(k, &at_mean, &harmonics)?;
    let sens = if sensitivity {
        let random = phase::RandomParams {
            indices: &rnd,
            cov: &cov,
        };
        Some(phase::sensitivity_variance(
            k, &at_mean, &harmonics, random,
        )?)
    } else {
        None
    };
    // the mean and the parameters' part; the phase variance above needs no mean
    let req = Request {
        progress,
        ..at_mean.with_order(Order::Gradient).with_wrt(&rnd)
    };
    let smooth = eval::evaluate(k, &req)?;
    let nr = rnd.len();
    let mut g = vec![0.0; nr];
    let (mut mean, mut sd, mut param_sd) = (vec![], vec![], vec![]);
    let mut by = vec![Vec::with_capacity(times.len()); nr];
    for ti in 0..times.len() {
        let row = smooth.row(ti);
        for (a, &i) in rnd.iter().enumerate() {
            g[a] = row[1 + i];
        }
        let m = stats::first_order(row[0], &g, &cov);
        let total = m.var + phase_var[ti] + sens.as_ref().map_or(0.0, |s| s[ti]);
        mean.push(row[0]);
        sd.push(total.max(0.0).sqrt());
        param_sd.push(m.sd());
        for (b, c) in by.iter_mut().zip(&m.contributions) {
            b.push(signed_sqrt(*c));
        }
    }
    Ok(Estimate {
        method: Method::FirstOrder,
        mean,
        sd,
        sd_by_parameter: by,
        parts: Some(SdParts {
            phase: phase_var.iter().map(|v| v.max(0.0).sqrt()).collect(),
            parameters: param_sd,
            sensitivity: sens.map(|s| s.iter().map(|v| v.max(0.0).sqrt()).collect()),
        }),
        wall: start.elapsed(),
    })
}

/// The seed of sample `i`'s phases: a SplitMix-style mix of the run's seed and the index, so
/// that the phases do not repeat the parameter stream and runs are reproducible.
pub(super) fn phase_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ 0x5851_f42d_4c95_7f2d ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
