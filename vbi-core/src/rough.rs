//! Moments over a random road: the exact mean and variance of the response over the random
//! phases of the roughness harmonics.
//!
//! The response is linear in the road profile `r`. Writing each harmonic as
//! `a_k cos(w_k y - phi_k) = a_k (cos(phi_k) cos(w_k y) + sin(phi_k) sin(w_k y))`,
//!
//! ```text
//! W(theta, phi) = W_0(theta) + sum_k a_k (cos(phi_k) C_k(theta) + sin(phi_k) S_k(theta))
//! ```
//!
//! with `W_0` the smooth-road response and `C_k`, `S_k` the responses to the unit profiles
//! `cos(w_k y)` and `sin(w_k y)`. With independent phases uniform on `[0, 2 pi)`,
//! `E[W] = W_0` and `Var[W] = sum_k a_k^2 / 2 (C_k^2 + S_k^2)`, exactly (no Taylor expansion).
//! Combined with parameter uncertainty by the law of total variance,
//! `Var = E_theta[Var_phi] + Var_theta[W_0]`; at first order the first term is taken at the mean
//! parameters and the second is the smooth response's `grad' C grad`.

use rayon::prelude::*;

use crate::kernels::Kernels;
use crate::response::{evaluate, evaluate_on, ResponseError};
use crate::roughness::Profile;

/// The unit responses of one harmonic: `C_k` and `S_k` at every time.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicResponse {
    pub w: f64,
    pub cos: Vec<f64>,
    pub sin: Vec<f64>,
}

/// Mean and variance over the phases, at every time.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseMoments {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
}

/// `C_k` and `S_k` for every harmonic of `road` (its amplitudes and phases are not used), by
/// evaluating the model on the unit profiles `cos(w_k y)` and `sin(w_k y)` and subtracting the
/// smooth response. Harmonics are evaluated in parallel.
pub fn harmonic_responses(
    k: &dyn Kernels,
    p: &[f64],
    x: f64,
    times: &[f64],
    modes: u32,
    road: &Profile,
) -> Result<Vec<HarmonicResponse>, ResponseError> {
    let smooth = evaluate(k, 0, p, x, times, modes)?.values();
    road.w
        .par_iter()
        .map(|&w| {
            let unit = |phase: f64| -> Result<Vec<f64>, ResponseError> {
                let one = Profile {
                    w: vec![w],
                    amp: vec![1.0],
                    phase: vec![phase],
                };
                let h = evaluate_on(k, 0, p, x, times, modes, Some(&one))?;
                Ok(h.values().iter().zip(&smooth).map(|(a, b)| a - b).collect())
            };
            Ok(HarmonicResponse {
                w,
                cos: unit(0.0)?,
                sin: unit(std::f64::consts::FRAC_PI_2)?,
            })
        })
        .collect()
}

/// The exact mean and variance of the response over independent uniform phases of `road`'s
/// harmonics (amplitudes from `road`), at parameters `p`.
pub fn phase_moments(
    k: &dyn Kernels,
    p: &[f64],
    x: f64,
    times: &[f64],
    modes: u32,
    road: &Profile,
) -> Result<PhaseMoments, ResponseError> {
    let mean = evaluate(k, 0, p, x, times, modes)?.values();
    let hs = harmonic_responses(k, p, x, times, modes, road)?;
    let mut var = vec![0.0; times.len()];
    for (h, a) in hs.iter().zip(&road.amp) {
        for (v, (c, s)) in var.iter_mut().zip(h.cos.iter().zip(&h.sin)) {
            *v += 0.5 * a * a * (c * c + s * s);
        }
    }
    Ok(PhaseMoments { mean, var })
}

/// The paper's eq (39) variant: the response's derivative with respect to "the phase", taken
/// as one common phase shift `phi` of every harmonic (`phi_k -> phi_k + phi`) at the given
/// realisation, so that its first-order variance contribution is `(dW/dphi)^2 * var_phi` with
/// `var_phi = (2 pi)^2 / 12` for a uniform phase. Kept for comparison with the exact variance.
pub fn phase_derivative(
    k: &dyn Kernels,
    p: &[f64],
    x: f64,
    times: &[f64],
    modes: u32,
    road: &Profile,
) -> Result<Vec<f64>, ResponseError> {
    // d/dphi of a_k cos(w y - phi_k - phi) at phi = 0 is the response to a_k sin(w y - phi_k),
    // i.e. to the same profile with every phase moved by +pi/2.
    let shifted = Profile {
        w: road.w.clone(),
        amp: road.amp.clone(),
        phase: road
            .phase
            .iter()
            .map(|q| q + std::f64::consts::FRAC_PI_2)
            .collect(),
    };
    let smooth = evaluate(k, 0, p, x, times, modes)?.values();
    let h = evaluate_on(k, 0, p, x, times, modes, Some(&shifted))?;
    Ok(h.values().iter().zip(&smooth).map(|(a, b)| a - b).collect())
}
