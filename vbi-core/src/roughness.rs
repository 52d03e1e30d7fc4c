//! Road roughness (ISO 8608): displacement PSD and profile synthesis.
//!
//! # Spectrum
//!
//! The road profile `r(x)` is a zero-mean stationary random process with the one-sided
//! displacement power spectral density, in angular spatial frequency `w` (rad/m),
//!
//! ```text
//! S_r(w) = a_r * (w / w0)^(-a),     ∫_0^∞ S_r(w) dw = Var r
//! ```
//!
//! with `a_r` in m³/rad (m² per rad/m), `w0 = 1` rad/m and `a = 2` ([`Psd`]). The project's
//! default is the paper's `a_r = 2e-6` m³/rad ([`Psd::paper`]).
//!
//! # From ISO 8608 (cycle/m) to the angular form
//!
//! ISO 8608 states the one-sided PSD in spatial frequency `n` (cycle/m):
//! `G_d(n) = G_d(n0) * (n / n0)^(-q)`, `n0 = 0.1` cycle/m, waviness `q = 2` (ISO writes it `w`;
//! here `w` is the angular frequency), and `G_d(n0)` in m³ per class
//! ([`IsoClass::reference_psd`]). Both forms must give the same variance over the same band.
//! With `w = 2π n`, `dw = 2π dn`:
//!
//! ```text
//! S_r(w) dw = G_d(n) dn   =>   S_r(w) = G_d(w / 2π) / (2π)
//!                                     = G_d(n0)/(2π) * (w / (2π n0))^(-q)
//!                                     = [G_d(n0)/(2π) * (2π n0 / w0)^q] * (w / w0)^(-q)
//! ```
//!
//! so `a = q` and
//!
//! ```text
//! a_r = G_d(n0)/(2π) * (2π n0 / w0)^a            (w0 = 1 rad/m)
//!     = 2π n0² G_d(n0) = 0.0628 G_d(n0)           (a = 2)
//! ```
//!
//! Check: at `w = 2π n0`, `S_r = a_r * (2π n0 / w0)^(-a) = G_d(n0)/(2π)`, as required. The
//! factor is `(2π n0 / w0)^a`, not its inverse: `w0 = 1` rad/m lies above `2π n0 = 0.628` rad/m,
//! and the PSD falls with frequency, so `a_r = S_r(w0)` must be smaller than `S_r(2π n0)`.
//! Class A gives `a_r = 1.005e-6` m³/rad, class B `4.02e-6`; the paper's `2e-6` is the upper
//! limit of class A (`G_d(n0) = 32e-6` m³). The unit tests check both the point value and the
//! band variance against the cycle/m form.
//!
//! # Synthesis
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
//! follows from the harmonics exactly; the public fields [`Profile::w`] and [`Profile::amp`]
//! give what that computation needs.

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// ISO 8608 reference spatial frequency `n0` (cycle/m).
pub const ISO_N0: f64 = 0.1;

/// ISO 8608 waviness `w`, the exponent of the displacement PSD.
pub const ISO_WAVINESS: f64 = 2.0;

/// Highest synthesized spatial frequency by default, in cycle/m (`w_max = 2π · 3` rad/m).
pub const DEFAULT_MAX_CYCLES_PER_M: f64 = 3.0;

/// Errors from invalid roughness inputs. Every message names the offending field and value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RoughnessError {
    /// A real-valued field is out of its domain.
    #[error("invalid {field} = {value}: {requirement}")]
    InvalidParameter {
        /// The field, e.g. `"a_r"` or `"l_c"`.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What the field must satisfy.
        requirement: &'static str,
    },
    /// `n_harmonics` is zero.
    #[error("invalid n_harmonics = 0: at least one harmonic is required")]
    NoHarmonics,
    /// A phases vector whose length differs from the number of harmonics.
    #[error("invalid phases: length {got}, expected {expected} (one per harmonic)")]
    PhaseCount {
        /// The number of harmonics.
        expected: usize,
        /// The length of the given vector.
        got: usize,
    },
    /// A phase that is NaN or infinite.
    #[error("invalid phases[{index}] = {value}: must be finite")]
    NonFinitePhase {
        /// Position in the phases vector.
        index: usize,
        /// The rejected value.
        value: f64,
    },
    /// A string that is not an ISO 8608 class letter.
    #[error("invalid ISO 8608 road class {0:?}: expected one of A, B, C, D, E, F, G, H")]
    UnknownClass(String),
}

/// ISO 8608 road classes A (very good) to H (very poor).
///
/// Each class is represented by the geometric mean of its band of `G_d(n0)`, waviness 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum IsoClass {
    /// `G_d(n0) = 16e-6` m³.
    A,
    /// `G_d(n0) = 64e-6` m³.
    B,
    /// `G_d(n0) = 256e-6` m³.
    C,
    /// `G_d(n0) = 1024e-6` m³.
    D,
    /// `G_d(n0) = 4096e-6` m³.
    E,
    /// `G_d(n0) = 16384e-6` m³.
    F,
    /// `G_d(n0) = 65536e-6` m³.
    G,
    /// `G_d(n0) = 262144e-6` m³.
    H,
}

impl IsoClass {
    /// All classes, best to worst.
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// Reference displacement PSD `G_d(n0)` at `n0 = 0.1` cycle/m, in m³ (m² per cycle/m).
    pub fn reference_psd(self) -> f64 {
        let micro = match self {
            IsoClass::A => 16.0,
            IsoClass::B => 64.0,
            IsoClass::C => 256.0,
            IsoClass::D => 1024.0,
            IsoClass::E => 4096.0,
            IsoClass::F => 16384.0,
            IsoClass::G => 65536.0,
            IsoClass::H => 262144.0,
        };
        micro * 1e-6
    }

    /// The class letter.
    pub fn letter(self) -> char {
        match self {
            IsoClass::A => 'A',
            IsoClass::B => 'B',
            IsoClass::C => 'C',
            IsoClass::D => 'D',
            IsoClass::E => 'E',
            IsoClass::F => 'F',
            IsoClass::G => 'G',
            IsoClass::H => 'H',
        }
    }
}

impl fmt::Display for IsoClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.letter())
    }
}

impl FromStr for IsoClass {
    type Err = RoughnessError;

    /// Parses a class letter, case-insensitive, ignoring surrounding whitespace.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut chars = s.trim().chars();
        match (chars.next(), chars.next()) {
            (Some(c), None) => IsoClass::ALL
                .into_iter()
                .find(|class| class.letter().eq_ignore_ascii_case(&c))
                .ok_or_else(|| RoughnessError::UnknownClass(s.to_owned())),
            _ => Err(RoughnessError::UnknownClass(s.to_owned())),
        }
    }
}

/// One-sided displacement PSD in angular spatial frequency `w` (rad/m):
/// `S_r(w) = a_r * (w / w0)^(-a)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Psd {
    /// Roughness coefficient `S_r(w0)` (m³/rad); zero is a smooth road.
    pub a_r: f64,
    /// Reference angular spatial frequency (rad/m).
    pub w0: f64,
    /// Exponent (ISO 8608 waviness).
    pub a: f64,
}

impl Psd {
    /// The paper's spectrum (section 5.2): `a_r = 2e-6` m³/rad, `w0 = 1` rad/m, `a = 2`.
    pub fn paper() -> Self {
        Psd {
            a_r: 2e-6,
            w0: 1.0,
            a: 2.0,
        }
    }

    /// The ISO 8608 class `class` in angular form, `w0 = 1` rad/m, `a = 2`:
    /// `a_r = G_d(n0)/(2π) * (2π n0 / w0)^a` (derivation in the module docs).
    pub fn iso(class: IsoClass) -> Self {
        let w0 = 1.0;
        let a = ISO_WAVINESS;
        let a_r = class.reference_psd() / TAU * (TAU * ISO_N0 / w0).powf(a);
        Psd { a_r, w0, a }
    }

    /// `S_r(w)` (m³/rad) for `w > 0` rad/m.
    pub fn eval(&self, w: f64) -> f64 {
        self.a_r * (w / self.w0).powf(-self.a)
    }

    /// `∫_{w1}^{w2} S_r(w) dw` (m²) in closed form, for `0 <= w1 <= w2`.
    ///
    /// Infinite when `w1 = 0` and `a >= 1` (the integral diverges at zero frequency).
    pub fn band_variance(&self, w1: f64, w2: f64) -> f64 {
        // In u = w / w0: a_r * w0 * ∫ u^(-a) du, with b = 1 - a.
        let (u1, u2) = (w1 / self.w0, w2 / self.w0);
        let b = 1.0 - self.a;
        let integral = if u1 == 0.0 {
            if b > 0.0 {
                u2.powf(b) / b
            } else {
                f64::INFINITY
            }
        } else {
            let log_ratio = (u2 / u1).ln();
            if b == 0.0 {
                log_ratio
            } else {
                // (u2^b - u1^b) / b without cancellation for a near 1.
                u1.powf(b) * (b * log_ratio).exp_m1() / b
            }
        };
        self.a_r * self.w0 * integral
    }

    /// Checks `a_r` finite and `>= 0`, `w0` finite and `> 0`, `a` finite.
    pub fn validate(&self) -> Result<(), RoughnessError> {
        if !(self.a_r.is_finite() && self.a_r >= 0.0) {
            return Err(RoughnessError::InvalidParameter {
                field: "a_r",
                value: self.a_r,
                requirement: "must be finite and >= 0",
            });
        }
        if !(self.w0.is_finite() && self.w0 > 0.0) {
            return Err(RoughnessError::InvalidParameter {
                field: "w0",
                value: self.w0,
                requirement: "must be finite and > 0",
            });
        }
        if !self.a.is_finite() {
            return Err(RoughnessError::InvalidParameter {
                field: "a",
                value: self.a,
                requirement: "must be finite",
            });
        }
        Ok(())
    }
}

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

/// A synthesized road profile `r(x) = Σ_k amp[k] cos(w[k] x − phase[k])`.
///
/// The three vectors have one entry per harmonic. Built by [`Profile::synthesize`] or
/// [`Profile::with_phases`], which guarantee equal lengths; a hand-built profile with unequal
/// lengths is evaluated over the shortest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Angular spatial frequencies `w_k = k Δw` (rad/m).
    pub w: Vec<f64>,
    /// Amplitudes `a_k = sqrt(2 S_r(w_k) Δw)` (m).
    pub amp: Vec<f64>,
    /// Phases `φ_k` (rad).
    pub phase: Vec<f64>,
}

impl Profile {
    /// A profile with phases drawn from `opts.seed` by [`draw_phases`].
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

    fn harmonics(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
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

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Composite Simpson's rule on `n` (even) panels.
    fn simpson(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
        let h = (hi - lo) / n as f64;
        let inner: f64 = (1..n)
            .map(|i| {
                let weight = if i % 2 == 1 { 4.0 } else { 2.0 };
                weight * f(lo + i as f64 * h)
            })
            .sum();
        (f(lo) + f(hi) + inner) * h / 3.0
    }

    fn paper_profile(seed: u64) -> (Profile, SynthesisOptions) {
        let opts = SynthesisOptions::for_span(40.0, seed);
        let profile = Profile::synthesize(&Psd::paper(), &opts).expect("valid inputs");
        (profile, opts)
    }

    #[test]
    fn iso_point_value_matches_cycle_per_metre_form() {
        for class in IsoClass::ALL {
            let psd = Psd::iso(class);
            let g = psd.eval(TAU * ISO_N0) * TAU;
            assert!(rel(g, class.reference_psd()) < 1e-13, "{class}: {g}");
            assert_eq!(psd.w0, 1.0);
            assert_eq!(psd.a, 2.0);
        }
        // a_r = 2π n0² G_d(n0) for a = 2, w0 = 1.
        let a = Psd::iso(IsoClass::A).a_r;
        assert!(rel(a, TAU * 0.01 * 16e-6) < 1e-13, "{a}");
        // The paper's 2e-6 is class A's upper limit, G_d(n0) = 32e-6.
        assert!(rel(TAU * 0.01 * 32e-6, 2e-6) < 0.01);
    }

    #[test]
    fn iso_band_variance_matches_cycle_per_metre_form() {
        // ISO 8608's band, 0.011 to 2.83 cycle/m, and a narrow one.
        for (n1, n2) in [(0.011, 2.83), (0.05, 0.2)] {
            for class in IsoClass::ALL {
                let g0 = class.reference_psd();
                // ∫ G_d(n0) (n/n0)^-2 dn = G_d(n0) n0² (1/n1 − 1/n2)
                let cycles = g0 * ISO_N0 * ISO_N0 * (1.0 / n1 - 1.0 / n2);
                let angular = Psd::iso(class).band_variance(TAU * n1, TAU * n2);
                assert!(
                    rel(angular, cycles) < 1e-12,
                    "{class}: {angular} vs {cycles}"
                );
                let g_d = |n: f64| g0 * (n / ISO_N0).powf(-ISO_WAVINESS);
                let numeric = simpson(g_d, n1, n2, 200_000);
                assert!(
                    rel(angular, numeric) < 1e-9,
                    "{class}: {angular} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn band_variance_matches_quadrature() {
        for a in [0.0, 0.5, 1.0, 1.0 + 1e-9, 1.5, 2.0, 3.0] {
            let psd = Psd {
                a_r: 3e-6,
                w0: 0.7,
                a,
            };
            let (w1, w2) = (0.05, 20.0);
            let closed = psd.band_variance(w1, w2);
            // Quadrature in ln w, where the integrand w S(w) is smooth.
            let numeric = simpson(|s| s.exp() * psd.eval(s.exp()), w1.ln(), w2.ln(), 20_000);
            assert!(
                rel(closed, numeric) < 1e-10,
                "a = {a}: {closed} vs {numeric}"
            );
        }
        let sub_one = Psd {
            a_r: 1.0,
            w0: 1.0,
            a: 0.5,
        };
        assert!(rel(sub_one.band_variance(0.0, 4.0), 4.0) < 1e-15);
        assert_eq!(Psd::paper().band_variance(0.0, 1.0), f64::INFINITY);
        assert_eq!(Psd::paper().band_variance(2.0, 2.0), 0.0);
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
    fn parse_and_display_classes() {
        for class in IsoClass::ALL {
            let upper = class.to_string();
            assert_eq!(upper.parse::<IsoClass>(), Ok(class));
            assert_eq!(upper.to_lowercase().parse::<IsoClass>(), Ok(class));
        }
        assert_eq!(" c ".parse::<IsoClass>(), Ok(IsoClass::C));
        for bad in ["I", "", "AB", "1", "ä"] {
            let err = bad.parse::<IsoClass>().expect_err("not a class");
            assert_eq!(err, RoughnessError::UnknownClass(bad.to_owned()));
            assert!(err.to_string().contains(&format!("{bad:?}")), "{err}");
        }
    }

    #[test]
    fn invalid_psd_is_rejected() {
        let opts = SynthesisOptions::for_span(40.0, 0);
        let cases = [
            (
                Psd {
                    a_r: -1e-6,
                    ..Psd::paper()
                },
                "a_r",
                "-0.000001",
            ),
            (
                Psd {
                    a_r: f64::NAN,
                    ..Psd::paper()
                },
                "a_r",
                "NaN",
            ),
            (
                Psd {
                    a_r: f64::INFINITY,
                    ..Psd::paper()
                },
                "a_r",
                "inf",
            ),
            (
                Psd {
                    w0: 0.0,
                    ..Psd::paper()
                },
                "w0",
                "0",
            ),
            (
                Psd {
                    w0: -2.0,
                    ..Psd::paper()
                },
                "w0",
                "-2",
            ),
            (
                Psd {
                    a: f64::NAN,
                    ..Psd::paper()
                },
                "a",
                "NaN",
            ),
        ];
        for (psd, field, value) in cases {
            let err = psd.validate().expect_err("invalid");
            assert!(
                matches!(err, RoughnessError::InvalidParameter { field: f, .. } if f == field),
                "{err:?}"
            );
            let msg = err.to_string();
            assert!(msg.contains(&format!("{field} = {value}")), "{msg}");
            // NaN != NaN, so compare the messages.
            let from_synthesis = Profile::synthesize(&psd, &opts).expect_err("invalid");
            assert_eq!(from_synthesis.to_string(), msg);
        }
        let smooth = Psd {
            a_r: 0.0,
            ..Psd::paper()
        };
        let flat = Profile::synthesize(&smooth, &opts).expect("a smooth road is valid");
        assert_eq!(flat.variance(), 0.0);
        assert_eq!(flat.elevation(3.0), 0.0);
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
}
