//! Errors of the analysis layer. Every message names the offending parameter and value.

use crate::eval::ResponseError;
use crate::stats::StatsError;

/// Why an analysis could not be set up or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// A parameter name the model does not have.
    #[error("unknown parameter '{name}' in model '{model}'{hint}; its parameters are {known}")]
    UnknownParam {
        name: String,
        model: String,
        /// `" (did you mean 'x'?)"` or empty.
        hint: String,
        known: String,
    },
    /// A negative COV or standard deviation.
    #[error("parameter '{name}': {what} must not be negative, got {value}")]
    NegativeSpread {
        name: String,
        what: &'static str,
        value: f64,
    },
    /// A negative or non-finite COV for all random parameters.
    #[error("the COV of the random parameters must be a non-negative number, got {value}")]
    BadCovAll { value: f64 },
    /// A NaN or infinite mean or spread.
    #[error("parameter '{name}': {what} must be a finite number, got {value}")]
    NotFinite {
        name: String,
        what: &'static str,
        value: f64,
    },
    /// Both `sd` and `cov` given for one parameter.
    #[error("parameter '{name}': give either sd or cov, not both")]
    SdAndCov { name: String },
    /// A random parameter whose standard deviation is zero (say a zero mean with a COV).
    #[error("parameter '{name}' is random but its standard deviation is 0; give it an sd")]
    ZeroSpread { name: String },
    /// A correlation of a parameter with itself.
    #[error("correlation of parameter '{name}' with itself")]
    SelfCorrelation { name: String },
    /// A correlation coefficient outside `[-1, 1]` or not finite.
    #[error("correlation between '{a}' and '{b}' must be in [-1, 1], got {r}")]
    BadCorrelation { a: String, b: String, r: f64 },
    /// A correlation involving a deterministic parameter.
    #[error("correlation between '{a}' and '{b}': parameter '{name}' is not random")]
    CorrelationNotRandom { a: String, b: String, name: String },
    /// A correlation matrix that has no Cholesky factor.
    #[error("the correlations among the random parameters ({names}) do not form a positive definite matrix")]
    NotPositiveDefinite { names: String },
    /// A bad time grid or position.
    #[error("{what} must be {expected}, got {value}")]
    BadSetting {
        what: &'static str,
        expected: &'static str,
        value: f64,
    },
    /// No time points.
    #[error("no time points to evaluate")]
    NoTimes,
    /// A bad roughness spectrum or synthesis setting.
    #[error(transparent)]
    Roughness(#[from] crate::road::RoughnessError),
    /// The model does not use the road profile `r`, so a rough road changes nothing.
    #[error("model '{model}' does not use the road profile r(...); a rough road needs a model that does (e.g. model/rough_road.vbi)")]
    ModelIgnoresRoad { model: String },
    /// A method that is not available for this kind of analysis.
    #[error("{method} is not available {context}")]
    Unsupported {
        method: &'static str,
        context: &'static str,
    },
    /// A study setting that cannot be used; the message names the option or the scenario file's
    /// key it came from ([`super::StudySpec`]).
    #[error("{0}")]
    Setting(String),
    /// From the statistics layer.
    #[error(transparent)]
    Stats(#[from] StatsError),
    /// From the response evaluation (including a failed `require` of the model file).
    #[error(transparent)]
    Response(#[from] ResponseError),
}
