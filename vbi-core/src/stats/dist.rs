//! Marginal distributions of the random inputs.

use super::error::StatsError;
use super::normal::std_normal_quantile;

/// The kind of a parameter's marginal distribution: the one type used by the model file
/// (`param ... lognormal`), the [`crate::Plan`], the scenario file (`dist = "lognormal"`) and,
/// with a mean and standard deviation, [`Dist`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DistKind {
    /// Gaussian.
    Normal,
    /// Lognormal (the parameter's own mean and standard deviation are given).
    #[serde(alias = "log-normal")]
    LogNormal,
}

impl DistKind {
    /// `"normal"` or `"lognormal"`.
    pub fn as_str(self) -> &'static str {
        match self {
            DistKind::Normal => "normal",
            DistKind::LogNormal => "lognormal",
        }
    }
}

/// How a parameter's spread is given: the one type used by the model file (`cov X`, `sd X`) and
/// the scenario. A COV follows the mean when the mean changes; a standard deviation stays fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spread {
    /// Coefficient of variation, `sd = cov * |mean|`.
    Cov(f64),
    /// Standard deviation, in the parameter's unit.
    Sd(f64),
}

impl Spread {
    /// The standard deviation of a parameter with this spread and `mean`.
    pub fn sd(self, mean: f64) -> f64 {
        match self {
            Spread::Cov(c) => c * mean.abs(),
            Spread::Sd(s) => s,
        }
    }
}

/// The marginal distribution of one random input, given by its own mean and standard deviation.
///
/// A standard deviation of zero makes the input deterministic: every transformation returns the
/// mean exactly.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Dist {
    /// Gaussian with the given mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// Lognormal with the given mean and standard deviation *of the variable itself* (not of its
    /// logarithm): `ln X ~ N(mu, s^2)` with `s^2 = ln(1 + (sd/mean)^2)` and
    /// `mu = ln(mean) - s^2/2`.
    LogNormal {
        /// Mean of the variable (must be positive).
        mean: f64,
        /// Standard deviation of the variable.
        sd: f64,
    },
}

impl Dist {
    /// The distribution of a kind with the given mean and standard deviation.
    pub fn new(kind: DistKind, mean: f64, sd: f64) -> Self {
        match kind {
            DistKind::Normal => Dist::Normal { mean, sd },
            DistKind::LogNormal => Dist::LogNormal { mean, sd },
        }
    }

    /// Its kind.
    pub fn kind(&self) -> DistKind {
        match self {
            Dist::Normal { .. } => DistKind::Normal,
            Dist::LogNormal { .. } => DistKind::LogNormal,
        }
    }

    /// The mean of the distribution.
    pub fn mean(&self) -> f64 {
        match *self {
            Dist::Normal { mean, .. } | Dist::LogNormal { mean, .. } => mean,
        }
    }

    /// The standard deviation of the distribution.
    pub fn sd(&self) -> f64 {
        match *self {
            Dist::Normal { sd, .. } | Dist::LogNormal { sd, .. } => sd,
        }
    }

    /// The variance of the distribution.
    pub fn variance(&self) -> f64 {
        self.sd() * self.sd()
    }

    /// For a lognormal, the mean and standard deviation `(mu, s)` of `ln X`; `None` for a normal.
    pub fn log_params(&self) -> Option<(f64, f64)> {
        match *self {
            Dist::Normal { .. } => None,
            Dist::LogNormal { mean, sd } => {
                let cov = sd / mean;
                let s2 = (cov * cov).ln_1p();
                Some((mean.ln() - 0.5 * s2, s2.sqrt()))
            }
        }
    }

    /// Checks the parameters: finite mean and standard deviation, non-negative standard deviation,
    /// and a positive mean for a lognormal. `name` is the parameter's name, used in the message.
    pub fn validate(&self, name: &str) -> Result<(), StatsError> {
        let (mean, sd) = (self.mean(), self.sd());
        if !mean.is_finite() {
            return Err(StatsError::NonFinite {
                name: name.to_owned(),
                what: "mean",
                value: mean,
            });
        }
        if !sd.is_finite() {
            return Err(StatsError::NonFinite {
                name: name.to_owned(),
                what: "standard deviation",
                value: sd,
            });
        }
        if sd < 0.0 {
            return Err(StatsError::NegativeSd {
                name: name.to_owned(),
                sd,
            });
        }
        if matches!(self, Dist::LogNormal { .. }) && mean <= 0.0 {
            return Err(StatsError::LogNormalMean {
                name: name.to_owned(),
                mean,
            });
        }
        Ok(())
    }

    /// Maps a standard normal value `z` to this distribution: `x = F^-1(Phi(z))`.
    ///
    /// For a normal this is `mean + sd * z`, for a lognormal `exp(mu + s * z)`. With a zero
    /// standard deviation the mean is returned exactly, whatever `z`.
    pub fn from_standard_normal(&self, z: f64) -> f64 {
        match *self {
            Dist::Normal { mean, sd } => {
                if sd == 0.0 {
                    mean
                } else {
                    mean + sd * z
                }
            }
            Dist::LogNormal { mean, sd } => {
                if sd == 0.0 {
                    return mean;
                }
                let cov = sd / mean;
                let s2 = (cov * cov).ln_1p();
                (mean.ln() - 0.5 * s2 + s2.sqrt() * z).exp()
            }
        }
    }

    /// The quantile function `F^-1(p)` for `p` in `(0, 1)`.
    pub fn quantile(&self, p: f64) -> f64 {
        self.from_standard_normal(std_normal_quantile(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accessors() {
        let d = Dist::LogNormal { mean: 2.0, sd: 0.5 };
        assert_eq!(d.mean(), 2.0);
        assert_eq!(d.sd(), 0.5);
        assert_eq!(d.variance(), 0.25);
        assert_eq!(Dist::Normal { mean: 1.0, sd: 3.0 }.sd(), 3.0);
        assert_eq!(Dist::Normal { mean: 1.0, sd: 3.0 }.log_params(), None);
    }

    #[test]
    fn lognormal_parameters_reproduce_its_moments() {
        let d = Dist::LogNormal {
            mean: 1600.0,
            sd: 160.0,
        };
        let (mu, s) = d.log_params().expect("lognormal");
        let mean = (mu + 0.5 * s * s).exp();
        let var = ((s * s).exp() - 1.0) * (2.0 * mu + s * s).exp();
        assert!((mean - 1600.0).abs() < 1e-9);
        assert!((var.sqrt() - 160.0).abs() < 1e-9);
        let median = d.from_standard_normal(0.0);
        assert!((median - mu.exp()).abs() < 1e-9);
        assert!((d.quantile(0.5) - median).abs() < 1e-9);
    }

    #[test]
    fn normal_transform() {
        let d = Dist::Normal {
            mean: 3.2e10,
            sd: 1.6e9,
        };
        assert_eq!(d.from_standard_normal(1.0), 3.2e10 + 1.6e9);
        assert!((d.quantile(0.975) - (3.2e10 + 1.959_963_984_540_054 * 1.6e9)).abs() < 1.0);
    }

    #[test]
    fn zero_sd_is_exactly_deterministic() {
        for d in [
            Dist::Normal {
                mean: 0.15,
                sd: 0.0,
            },
            Dist::LogNormal {
                mean: 0.15,
                sd: 0.0,
            },
        ] {
            assert_eq!(d.from_standard_normal(2.7), 0.15);
            assert_eq!(d.from_standard_normal(-8.0), 0.15);
            assert!(d.validate("I").is_ok());
        }
    }

    #[test]
    fn validation_messages() {
        let e = Dist::Normal {
            mean: 1.0,
            sd: -3.0,
        }
        .validate("E")
        .expect_err("negative sd");
        assert_eq!(
            e.to_string(),
            "parameter 'E': negative standard deviation -3"
        );
        let e = Dist::LogNormal {
            mean: -1.0,
            sd: 1.0,
        }
        .validate("m_s")
        .expect_err("negative lognormal mean");
        assert_eq!(
            e.to_string(),
            "parameter 'm_s': lognormal needs a positive mean, got -1"
        );
        let e = Dist::LogNormal { mean: 0.0, sd: 1.0 }
            .validate("m_u")
            .expect_err("zero lognormal mean");
        assert!(matches!(e, StatsError::LogNormalMean { .. }));
        let e = Dist::Normal {
            mean: f64::NAN,
            sd: 1.0,
        }
        .validate("rho")
        .expect_err("nan mean");
        assert_eq!(
            e.to_string(),
            "parameter 'rho': mean must be finite, got NaN"
        );
        let e = Dist::Normal {
            mean: 1.0,
            sd: f64::INFINITY,
        }
        .validate("v")
        .expect_err("infinite sd");
        assert_eq!(
            e.to_string(),
            "parameter 'v': standard deviation must be finite, got inf"
        );
        assert!(Dist::Normal {
            mean: -5.0,
            sd: 1.0
        }
        .validate("x")
        .is_ok());
    }
}
