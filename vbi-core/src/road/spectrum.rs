//! Road roughness (ISO 8608): the displacement PSD.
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

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// ISO 8608 reference spatial frequency `n0` (cycle/m).
pub const ISO_N0: f64 = 0.1;

/// ISO 8608 waviness `w`, the exponent of the displacement PSD.
pub const ISO_WAVINESS: f64 = 2.0;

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
    /// A profile's `amp` or `phase` vector whose length differs from that of its frequencies.
    #[error("invalid profile: {field} has length {got}, expected {expected} (one per frequency)")]
    HarmonicCount {
        /// `"amp"` or `"phase"`.
        field: &'static str,
        /// The number of frequencies.
        expected: usize,
        /// The length of the given vector.
        got: usize,
    },
    /// A profile's frequency or amplitude that is NaN or infinite.
    #[error("invalid profile: {field}[{index}] = {value}: must be finite")]
    NonFiniteHarmonic {
        /// `"w"` or `"amp"`.
        field: &'static str,
        /// Position in the vector.
        index: usize,
        /// The rejected value.
        value: f64,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::profile::{Profile, SynthesisOptions};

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
}
