//! Road profiles: synthesis of a sample profile from the spectrum ([`super::spectrum`]).
//!
//! A sample profile is a sum of harmonics with independent phases `φ_k` uniform on `[0, 2π)`
//! ([`Profile`]):
//!
//! ```text
//! r(x) = Σ_k a_k cos(w_k x − φ_k),   w_k = k Δw,  Δw = 2π / L_c,  a_k = sqrt(2 S_r(w_k) Δw)
//! ```
//!
//! `k = 1..=N`. Over the phases, `E r = 0` and `Var r = Σ_k a_k²/2 = Σ_k S_r(w_k) Δw`: a
//! rectangle-rule version of `∫_{Δw/2}^{w_N + Δw/2} S_r dw`. For `a = 2` the rule is poor in the
//! lowest band, where `S_r ∝ w⁻²` changes fastest: with the default grid the sum is 17.8% below
//! the band integral (the first harmonic alone is 25% low, harmonics 2..N together 3.3%). The
//! synthesis follows the project convention (`a_k` from `S_r(w_k)`) and does not correct this;
//! the unit tests pin the figure.
//!
//! Defaults ([`SynthesisOptions::for_span`]): `L_c = 2L`, harmonics up to `w = 2π·3` rad/m
//! (a 0.33 m wavelength), that is `N = floor(3 L_c)`: 240 for `L = 40` m.
//!
//! The response of the linear bridge model is linear in `r`, so the variance over the phases
//! follows from the harmonics exactly; [`Profile::w`] and [`Profile::amp`] give what that
//! computation needs.

use std::f64::consts::TAU;

#[cfg(feature = "numerics")]
use rand::rngs::Xoshiro256PlusPlus;
#[cfg(feature = "numerics")]
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use super::spectrum::{Psd, RoughnessError};

/// Highest synthesized spatial frequency by default, in cycle/m (`w_max = 2π · 3` rad/m).
pub const DEFAULT_MAX_CYCLES_PER_M: f64 = 3.0;

/// Discretization of the spectrum and the seed of the phases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SynthesisOptions {
    /// Period of the synthesized profile (m); sets `Δw = 2π / l_c`. Default `2L`.
    pub l_c: f64,
    /// Number of harmonics `N`; `w_k = k Δw` for `k = 1..=N`.
    pub n_harmonics: usize,
    /// Seed of the phases drawn by [`Profile::synthesize`].
    pub seed: u64,
}

impl SynthesisOptions {
    /// The defaults for a span `l` (m): `l_c = 2l` and harmonics up to `2π·3` rad/m,
    /// `n_harmonics = floor(3 l_c)` (240 for `l = 40`).
    ///
    /// A span shorter than 1/6 m (or non-finite, or not positive) yields options that
    /// [`SynthesisOptions::validate`] rejects.
    pub fn for_span(l: f64, seed: u64) -> Self {
        let l_c = 2.0 * l;
        // k Δw <= 2π·3  <=>  k <= 3 l_c; the relative 1e-12 keeps an exact integer from
        // rounding down. The cast saturates (NaN and negative values give 0).
        let n_harmonics = (DEFAULT_MAX_CYCLES_PER_M * l_c * (1.0 + 1e-12)).floor() as usize;
        SynthesisOptions {
            l_c,
            n_harmonics,
            seed,
        }
    }

    /// Frequency step `Δw = 2π / l_c` (rad/m).
    pub fn dw(&self) -> f64 {
        TAU / self.l_c
    }

    /// Highest harmonic `w_N = N Δw` (rad/m).
    pub fn w_max(&self) -> f64 {
        self.n_harmonics as f64 * self.dw()
    }

    /// Checks `l_c` finite and `> 0` and `n_harmonics > 0`.
    pub fn validate(&self) -> Result<(), RoughnessError> {
        if !(self.l_c.is_finite() && self.l_c > 0.0) {
            return Err(RoughnessError::InvalidParameter {
                field: "l_c",
                value: self.l_c,
                requirement: "must be finite and > 0",
            });
        }
        if self.n_harmonics == 0 {
            return Err(RoughnessError::NoHarmonics);
        }
        Ok(())
    }
}

/// A road profile `r(x) = Σ_k amp[k] cos(w[k] x − phase[k])`.
///
/// The three vectors have one entry per harmonic, every entry finite. Built by
/// [`Profile::synthesize`] or [`Profile::with_phases`] from a spectrum, or by [`Profile::new`]
/// from given harmonics; each checks the lengths and the values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Harmonics")]
pub struct Profile {
    /// Angular spatial frequencies `w_k` (rad/m); `k Δw` when synthesized.
    w: Vec<f64>,
    /// Amplitudes `a_k` (m); `sqrt(2 S_r(w_k) Δw)` when synthesized.
    amp: Vec<f64>,
    /// Phases `φ_k` (rad).
    phase: Vec<f64>,
}

/// The serialized form of a [`Profile`], checked by [`Profile::new`] when read.
#[derive(Deserialize)]
struct Harmonics {
    w: Vec<f64>,
    amp: Vec<f64>,
    phase: Vec<f64>,
}

impl TryFrom<Harmonics> for Profile {
    type Error = RoughnessError;

    fn try_from(h: Harmonics) -> Result<Self, RoughnessError> {
        Profile::new(h.w, h.amp, h.phase)
    }
}

/// The first entry of `v` that is not finite, as `(index, value)`.
fn first_non_finite(v: &[f64]) -> Option<(usize, f64)> {
    v.iter().copied().enumerate().find(|(_, x)| !x.is_finite())
}

impl Profile {
    /// A profile of the given harmonics: frequencies `w` (rad/m), amplitudes `amp` (m) and
    /// phases `phase` (rad), one entry each per harmonic, all finite (no harmonics is a smooth
    /// road).
    pub fn new(w: Vec<f64>, amp: Vec<f64>, phase: Vec<f64>) -> Result<Self, RoughnessError> {
        for (field, v) in [("amp", &amp), ("phase", &phase)] {
            if v.len() != w.len() {
                return Err(RoughnessError::HarmonicCount {
                    field,
                    expected: w.len(),
                    got: v.len(),
                });
            }
        }
        for (field, v) in [("w", &w), ("amp", &amp)] {
            if let Some((index, value)) = first_non_finite(v) {
                return Err(RoughnessError::NonFiniteHarmonic {
                    field,
                    index,
                    value,
                });
            }
        }
        if let Some((index, value)) = first_non_finite(&phase) {
            return Err(RoughnessError::NonFinitePhase { index, value });
        }
        Ok(Profile { w, amp, phase })
    }

    /// A profile of harmonics the crate built itself and knows to be valid (equal lengths,
    /// finite): the unit and probe profiles of the bank.
    pub(crate) fn trusted(w: Vec<f64>, amp: Vec<f64>, phase: Vec<f64>) -> Profile {
        debug_assert!(
            amp.len() == w.len() && phase.len() == w.len(),
            "a profile needs one amplitude and phase per frequency"
        );
        Profile { w, amp, phase }
    }

    /// The angular spatial frequencies `w_k` (rad/m).
    pub fn w(&self) -> &[f64] {
        &self.w
    }

    /// The amplitudes `a_k` (m).
    pub fn amp(&self) -> &[f64] {
        &self.amp
    }

    /// The phases `φ_k` (rad).
    pub fn phase(&self) -> &[f64] {
        &self.phase
    }

    /// Replaces the phases (one per harmonic, finite), keeping the frequencies and amplitudes:
    /// a new realisation of the same spectrum.
    pub fn set_phases(&mut self, phases: Vec<f64>) -> Result<(), RoughnessError> {
        if phases.len() != self.len() {
            return Err(RoughnessError::PhaseCount {
                expected: self.len(),
                got: phases.len(),
            });
        }
        if let Some((index, value)) = first_non_finite(&phases) {
            return Err(RoughnessError::NonFinitePhase { index, value });
        }
        self.phase = phases;
        Ok(())
    }

    /// The same harmonics with every phase moved by `shift` (rad).
    pub fn shifted(&self, shift: f64) -> Profile {
        Profile {
            phase: self.phase.iter().map(|q| q + shift).collect(),
            ..self.clone()
        }
    }

    /// A profile with phases drawn from `opts.seed` by [`draw_phases`].
    #[cfg(feature = "numerics")]
    pub fn synthesize(psd: &Psd, opts: &SynthesisOptions) -> Result<Self, RoughnessError> {
        psd.validate()?;
        opts.validate()?;
        Self::with_phases(psd, opts, draw_phases(opts.n_harmonics, opts.seed))
    }

    /// The harmonics of `psd` and `opts` with the given phases (one per harmonic, any finite
    /// values; the caller draws them, e.g. per Monte Carlo sample). `opts.seed` is not used.
    pub fn with_phases(
        psd: &Psd,
        opts: &SynthesisOptions,
        phases: Vec<f64>,
    ) -> Result<Self, RoughnessError> {
        psd.validate()?;
        opts.validate()?;
        if phases.len() != opts.n_harmonics {
            return Err(RoughnessError::PhaseCount {
                expected: opts.n_harmonics,
                got: phases.len(),
            });
        }
        if let Some((index, &value)) = phases.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(RoughnessError::NonFinitePhase { index, value });
        }
        let dw = opts.dw();
        let w: Vec<f64> = (1..=opts.n_harmonics).map(|k| k as f64 * dw).collect();
        let amp = w
            .iter()
            .map(|&wk| (2.0 * psd.eval(wk) * dw).sqrt())
            .collect();
        Ok(Profile {
            w,
            amp,
            phase: phases,
        })
    }

    /// Number of harmonics.
    pub fn len(&self) -> usize {
        self.w.len()
    }

    /// Whether the profile has no harmonics (a hand-built empty profile is flat).
    pub fn is_empty(&self) -> bool {
        self.w.is_empty()
    }

    /// The `n`-th derivative of the elevation at `y`:
    /// `r^(n)(y) = Σ a_k w_k^n cos(w_k y - φ_k + n π/2)`, in any dual-number type.
    pub fn derivative<D: num_dual::DualNum<Primitive = f64> + Copy>(&self, n: u32, y: D) -> D {
        let shift = f64::from(n) * std::f64::consts::FRAC_PI_2;
        let mut acc = D::from(0.0);
        for (w, a, p) in self.harmonics() {
            acc += (y * w - p + shift).cos() * (a * w.powi(n as i32));
        }
        acc
    }

    /// Elevation `r(x)` (m).
    pub fn elevation(&self, x: f64) -> f64 {
        self.harmonics()
            .map(|(w, a, p)| a * (w * x - p).cos())
            .sum()
    }

    /// Slope `dr/dx` (m/m).
    pub fn slope(&self, x: f64) -> f64 {
        -self
            .harmonics()
            .map(|(w, a, p)| a * w * (w * x - p).sin())
            .sum::<f64>()
    }

    /// `rdot` (m/s) for a vehicle at speed `v` (m/s) passing position `x` (m):
    /// `d/dτ r(vτ) = v r'(vτ)` with `x = vτ`.
    pub fn rate(&self, x: f64, v: f64) -> f64 {
        v * self.slope(x)
    }

    /// `Σ a_k² / 2` (m²): the variance of `r(x)` over random phases at any `x`, and the mean
    /// of `r²` over one period `l_c` of any sample.
    pub fn variance(&self) -> f64 {
        self.amp.iter().map(|a| 0.5 * a * a).sum()
    }

    /// The harmonics as `(w_k, a_k, φ_k)`.
    pub fn harmonics(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.w
            .iter()
            .zip(&self.amp)
            .zip(&self.phase)
            .map(|((&w, &a), &p)| (w, a, p))
    }
}

/// `n` phases, independent and uniform on `[0, 2π)`, reproducible from `seed`.
///
/// Uses xoshiro256++ seeded by SplitMix64 (`Xoshiro256PlusPlus::seed_from_u64`), a fixed
/// algorithm, unlike `StdRng`. Each phase is `2π u` with `u` a 53-bit uniform on `[0, 1)`;
/// the largest `u`, `1 − 2⁻⁵³`, still rounds to below `2π`, so `2π` itself never occurs.
#[cfg(feature = "numerics")]
pub fn draw_phases(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n).map(|_| TAU * rng.random::<f64>()).collect()
}

/// `r^(n)(y)` of an optional profile; a missing profile is a smooth road (`r = 0`). Used by the
/// generated kernels.
pub fn derivative(road: Option<&Profile>, n: u32, y: f64) -> f64 {
    road.map_or(0.0, |r| r.derivative(n, y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::spectrum::IsoClass;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    fn paper_profile(seed: u64) -> (Profile, SynthesisOptions) {
        let opts = SynthesisOptions::for_span(40.0, seed);
        let profile = Profile::synthesize(&Psd::paper(), &opts).expect("valid inputs");
        (profile, opts)
    }

    #[test]
    fn default_options_for_span_40() {
        let opts = SynthesisOptions::for_span(40.0, 7);
        assert_eq!(opts.l_c, 80.0);
        assert_eq!(opts.n_harmonics, 240);
        assert_eq!(opts.seed, 7);
        assert!(rel(opts.w_max(), TAU * 3.0) < 1e-15);
        assert_eq!(SynthesisOptions::for_span(10.0, 0).n_harmonics, 60);
        assert_eq!(SynthesisOptions::for_span(0.1, 0).n_harmonics, 0);
    }

    #[test]
    fn harmonics_follow_the_convention() {
        let (profile, opts) = paper_profile(1);
        let psd = Psd::paper();
        let dw = TAU / 80.0;
        assert_eq!(profile.len(), 240);
        for (k, ((&w, &a), &p)) in profile
            .w
            .iter()
            .zip(&profile.amp)
            .zip(&profile.phase)
            .enumerate()
        {
            let wk = (k + 1) as f64 * dw;
            assert!(rel(w, wk) < 1e-15);
            assert!(rel(a, (2.0 * psd.eval(wk) * dw).sqrt()) < 1e-15);
            assert!((0.0..TAU).contains(&p));
        }
        assert_eq!(profile.phase, draw_phases(opts.n_harmonics, opts.seed));
    }

    #[test]
    fn variance_equals_riemann_sum() {
        for psd in [Psd::paper(), Psd::iso(IsoClass::C)] {
            let opts = SynthesisOptions::for_span(40.0, 3);
            let profile = Profile::synthesize(&psd, &opts).expect("valid inputs");
            let dw = opts.dw();
            let riemann: f64 = profile.w.iter().map(|&w| psd.eval(w) * dw).sum();
            assert!(rel(profile.variance(), riemann) < 1e-13);
        }
        // Paper spectrum, L = 40: Σ S_r(w_k) Δw = a_r L_c/(2π) Σ 1/k² = 4.18e-5 m² (σ = 6.46 mm).
        let (profile, _) = paper_profile(3);
        let sum_inv_sq: f64 = (1..=240).map(|k| 1.0 / (k as f64).powi(2)).sum();
        let expected = 2e-6 * 80.0 / TAU * sum_inv_sq;
        assert!(rel(profile.variance(), expected) < 1e-13);
        assert!(rel(profile.variance().sqrt(), 6.464e-3) < 1e-3);
    }

    #[test]
    fn variance_against_band_integral() {
        let psd = Psd::paper();
        let opts = SynthesisOptions::for_span(40.0, 0);
        let profile = Profile::synthesize(&psd, &opts).expect("valid inputs");
        let dw = opts.dw();
        let band = psd.band_variance(dw / 2.0, opts.w_max() + dw / 2.0);
        // The rectangle rule is 17.8% low for a = 2, all of it in the lowest bands ...
        let deficit = 1.0 - profile.variance() / band;
        assert!((deficit - 0.1779).abs() < 5e-4, "deficit {deficit}");
        // ... the first harmonic is 25% low (1 vs 4/3 in units of a_r/Δw) ...
        let first = 0.5 * profile.amp[0].powi(2) / psd.band_variance(dw / 2.0, 1.5 * dw);
        assert!(rel(first, 0.75) < 1e-12, "first {first}");
        // ... and harmonics 2..=N agree with their bands to 3.3%.
        let rest: f64 = profile.amp[1..].iter().map(|a| 0.5 * a * a).sum();
        let rest_band = psd.band_variance(1.5 * dw, opts.w_max() + dw / 2.0);
        let rest_deficit = 1.0 - rest / rest_band;
        assert!((rest_deficit - 0.0329).abs() < 5e-4, "rest {rest_deficit}");
        // For a white spectrum (a = 0) the rule is exact.
        let white = Psd {
            a_r: 1e-6,
            w0: 1.0,
            a: 0.0,
        };
        let flat = Profile::synthesize(&white, &opts).expect("valid inputs");
        let flat_band = white.band_variance(dw / 2.0, opts.w_max() + dw / 2.0);
        assert!(rel(flat.variance(), flat_band) < 1e-12);
    }

    #[test]
    fn spatial_mean_square_over_one_period_is_the_variance() {
        // Discrete orthogonality: M > 2N equispaced points over one period l_c are exact.
        let (profile, opts) = paper_profile(11);
        let m = 1024;
        let xs = (0..m).map(|i| i as f64 * opts.l_c / m as f64);
        let (sum, sum_sq) = xs
            .map(|x| profile.elevation(x))
            .fold((0.0, 0.0), |(s, s2), r| (s + r, s2 + r * r));
        let mean = sum / m as f64;
        let mean_sq = sum_sq / m as f64;
        assert!(
            mean.abs() < 1e-12 * profile.variance().sqrt(),
            "mean {mean}"
        );
        assert!(rel(mean_sq, profile.variance()) < 1e-11, "{mean_sq}");
    }

    #[test]
    fn sample_variance_over_phase_draws() {
        // r(x) at fixed x over independent phase draws: mean 0, variance Σ a_k²/2.
        let psd = Psd::paper();
        let opts = SynthesisOptions::for_span(40.0, 0);
        let draws = 20_000;
        let x = 20.0;
        let samples: Vec<f64> = (0..draws)
            .map(|i| {
                let phases = draw_phases(opts.n_harmonics, 1000 + i);
                Profile::with_phases(&psd, &opts, phases)
                    .expect("valid inputs")
                    .elevation(x)
            })
            .collect();
        let n = draws as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let var = samples.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let target = Profile::synthesize(&psd, &opts)
            .expect("valid inputs")
            .variance();
        // Standard errors: sqrt(var/n) for the mean, at most sqrt(2/n) relative for the
        // variance (the sum of cosines has negative excess kurtosis). Allow 5 of each.
        assert!(mean.abs() < 5.0 * (target / n).sqrt(), "mean {mean}");
        assert!(
            rel(var, target) < 5.0 * (2.0 / n).sqrt(),
            "{var} vs {target}"
        );
    }

    #[test]
    fn slope_matches_central_difference() {
        let (profile, _) = paper_profile(5);
        let h = 1e-4;
        // Central-difference error h² r'''/6 <= h² Σ a_k w_k³ / 6.
        let bound: f64 = profile
            .w
            .iter()
            .zip(&profile.amp)
            .map(|(w, a)| a * w.powi(3))
            .sum::<f64>()
            * h
            * h
            / 6.0;
        for x in [0.0, 3.3, 17.25, 20.0, 39.9, 80.0, -5.0] {
            let fd = (profile.elevation(x + h) - profile.elevation(x - h)) / (2.0 * h);
            let slope = profile.slope(x);
            assert!(
                (slope - fd).abs() < bound + 1e-11,
                "x = {x}: {slope} vs {fd}"
            );
        }
    }

    #[test]
    fn rate_is_speed_times_slope() {
        let (profile, _) = paper_profile(5);
        for (x, v) in [(0.0, 5.0), (12.5, 20.0), (33.0, 0.0), (7.0, -3.0)] {
            assert_eq!(profile.rate(x, v), v * profile.slope(x));
        }
    }

    #[test]
    fn period_is_l_c() {
        let (profile, opts) = paper_profile(9);
        for x in [0.0, 1.7, 25.0] {
            let (r0, r1) = (profile.elevation(x), profile.elevation(x + opts.l_c));
            assert!((r0 - r1).abs() < 1e-12, "{r0} vs {r1}");
        }
    }

    #[test]
    fn deterministic_from_seed() {
        let (a, _) = paper_profile(42);
        let (b, _) = paper_profile(42);
        let (c, _) = paper_profile(43);
        assert_eq!(a, b);
        assert_ne!(a.phase, c.phase);
        assert_eq!(draw_phases(10, 42), draw_phases(10, 42));
        assert_eq!(draw_phases(5, 42)[..], draw_phases(10, 42)[..5]);
    }

    #[test]
    fn phases_are_in_zero_to_two_pi() {
        let phases = draw_phases(100_000, 12345);
        assert!(phases.iter().all(|p| (0.0..TAU).contains(p)));
        // Spread over the whole interval, not clustered.
        let mean = phases.iter().sum::<f64>() / phases.len() as f64;
        assert!((mean - TAU / 2.0).abs() < 0.02, "mean {mean}");
        // The largest 53-bit uniform, 1 − 2⁻⁵³, maps below 2π (evaluated at run time).
        let largest = std::hint::black_box(1.0 - f64::EPSILON / 2.0);
        assert!(largest < 1.0);
        assert!(TAU * largest < TAU);
    }

    #[test]
    fn with_phases_uses_the_given_phases() {
        let opts = SynthesisOptions::for_span(40.0, 0);
        let phases = vec![0.0; opts.n_harmonics];
        let profile = Profile::with_phases(&Psd::paper(), &opts, phases).expect("valid inputs");
        // All cosines peak at x = 0: r(0) = Σ a_k, r'(0) = 0.
        let peak: f64 = profile.amp.iter().sum();
        assert!(rel(profile.elevation(0.0), peak) < 1e-14);
        assert!(profile.slope(0.0).abs() < 1e-15);
    }

    #[test]
    fn invalid_options_are_rejected() {
        let psd = Psd::paper();
        let base = SynthesisOptions::for_span(40.0, 0);
        for l_c in [0.0, -80.0, f64::NAN, f64::INFINITY] {
            let opts = SynthesisOptions { l_c, ..base };
            let err = Profile::synthesize(&psd, &opts).expect_err("invalid l_c");
            assert!(
                matches!(err, RoughnessError::InvalidParameter { field: "l_c", .. }),
                "{err:?}"
            );
            assert!(err.to_string().contains("l_c = "), "{err}");
        }
        let opts = SynthesisOptions {
            n_harmonics: 0,
            ..base
        };
        let err = Profile::synthesize(&psd, &opts).expect_err("no harmonics");
        assert_eq!(err, RoughnessError::NoHarmonics);
        assert!(err.to_string().contains("n_harmonics = 0"), "{err}");
        assert_eq!(
            SynthesisOptions::for_span(0.1, 0).validate(),
            Err(RoughnessError::NoHarmonics)
        );
    }

    #[test]
    fn invalid_phases_are_rejected() {
        let psd = Psd::paper();
        let opts = SynthesisOptions::for_span(40.0, 0);
        let err = Profile::with_phases(&psd, &opts, vec![0.0; 239]).expect_err("short");
        assert_eq!(
            err,
            RoughnessError::PhaseCount {
                expected: 240,
                got: 239
            }
        );
        assert!(
            err.to_string().contains("length 239, expected 240"),
            "{err}"
        );
        let mut phases = vec![1.0; 240];
        phases[17] = f64::NAN;
        let err = Profile::with_phases(&psd, &opts, phases).expect_err("NaN phase");
        assert!(
            matches!(err, RoughnessError::NonFinitePhase { index: 17, value } if value.is_nan()),
            "{err:?}"
        );
        assert!(err.to_string().contains("phases[17] = NaN"), "{err}");
    }

    #[test]
    fn a_profile_of_given_harmonics_is_checked() {
        let ok = Profile::new(vec![1.0, 2.0], vec![0.1, 0.2], vec![0.0, 3.0]).expect("valid");
        assert_eq!(ok.w(), &[1.0, 2.0]);
        assert_eq!(ok.amp(), &[0.1, 0.2]);
        assert_eq!(ok.phase(), &[0.0, 3.0]);
        assert_eq!(
            ok.harmonics().collect::<Vec<_>>(),
            vec![(1.0, 0.1, 0.0), (2.0, 0.2, 3.0)]
        );
        assert!(Profile::new(vec![], vec![], vec![])
            .expect("flat")
            .is_empty());
        let err = Profile::new(vec![1.0, 2.0], vec![0.1], vec![0.0, 0.0]).expect_err("short amp");
        assert_eq!(
            err,
            RoughnessError::HarmonicCount {
                field: "amp",
                expected: 2,
                got: 1
            }
        );
        assert!(
            err.to_string().contains("amp has length 1, expected 2"),
            "{err}"
        );
        let err = Profile::new(vec![1.0], vec![0.1], vec![]).expect_err("no phase");
        assert!(
            matches!(err, RoughnessError::HarmonicCount { field: "phase", .. }),
            "{err:?}"
        );
        let err = Profile::new(vec![1.0, f64::INFINITY], vec![0.1, 0.1], vec![0.0, 0.0])
            .expect_err("infinite w");
        assert!(err.to_string().contains("w[1] = inf"), "{err}");
        let err = Profile::new(vec![1.0], vec![f64::NAN], vec![0.0]).expect_err("NaN amplitude");
        assert!(err.to_string().contains("amp[0] = NaN"), "{err}");
        let err = Profile::new(vec![1.0], vec![0.1], vec![f64::NAN]).expect_err("NaN phase");
        assert!(
            matches!(err, RoughnessError::NonFinitePhase { index: 0, .. }),
            "{err:?}"
        );
    }

    #[test]
    fn new_phases_keep_the_harmonics() {
        let (mut profile, opts) = paper_profile(2);
        let (w, amp) = (profile.w().to_vec(), profile.amp().to_vec());
        let phases = draw_phases(opts.n_harmonics, 99);
        profile.set_phases(phases.clone()).expect("valid phases");
        assert_eq!((profile.w(), profile.amp()), (&w[..], &amp[..]));
        assert_eq!(profile.phase(), &phases[..]);
        let err = profile.set_phases(vec![0.0; 3]).expect_err("short");
        assert_eq!(
            err,
            RoughnessError::PhaseCount {
                expected: 240,
                got: 3
            }
        );
        let mut bad = phases.clone();
        bad[5] = f64::INFINITY;
        let err = profile.set_phases(bad).expect_err("infinite phase");
        assert!(
            matches!(err, RoughnessError::NonFinitePhase { index: 5, .. }),
            "{err:?}"
        );
        assert_eq!(
            profile.phase(),
            &phases[..],
            "a rejected update changes nothing"
        );
        let moved = profile.shifted(0.5);
        assert_eq!(moved.w(), profile.w());
        for (a, b) in moved.phase().iter().zip(profile.phase()) {
            assert_eq!(*a, b + 0.5);
        }
    }

    #[test]
    fn a_deserialized_profile_is_checked() {
        let ok: Profile =
            serde_json::from_str(r#"{"w": [1.0], "amp": [0.1], "phase": [0.2]}"#).expect("valid");
        assert_eq!(ok.len(), 1);
        let err =
            serde_json::from_str::<Profile>(r#"{"w": [1.0, 2.0], "amp": [0.1], "phase": [0.2]}"#)
                .expect_err("unequal lengths");
        assert!(
            err.to_string().contains("amp has length 1, expected 2"),
            "{err}"
        );
    }
}
