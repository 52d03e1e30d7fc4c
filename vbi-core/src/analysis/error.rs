//! Errors of the analysis layer. Every message names the offending parameter and value.

use crate::eval::ResponseError;
pub use crate::stats::Num;
use crate::stats::StatsError;

/// Why an analysis could not be set up or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// A parameter name the model does not have.
    #[error("unknown parameter '{name}' in model '{model}'{hint}; its parameters are {known}")]
    UnknownParam {
        /// The name that was given.
        name: String,
        /// The model's name.
        model: String,
        /// `" (did you mean 'x'?)"` or empty.
        hint: String,
        /// The model's parameter names, comma separated.
        known: String,
    },
    /// A negative COV or standard deviation.
    #[error("parameter '{name}': {what} must not be negative, got {}", Num(*value))]
    NegativeSpread {
        /// The parameter's name.
        name: String,
        /// Which spread it is (`"COV"` or `"standard deviation"`).
        what: &'static str,
        /// The negative value given.
        value: f64,
    },
    /// A negative or non-finite COV for all random parameters.
    #[error("the COV of the random parameters must be a non-negative number, got {}", Num(*value))]
    BadCovAll {
        /// The value given.
        value: f64,
    },
    /// A NaN or infinite mean or spread.
    #[error("parameter '{name}': {what} must be a finite number, got {}", Num(*value))]
    NotFinite {
        /// The parameter's name.
        name: String,
        /// Which value it is (`"mean"`, `"COV"` or `"standard deviation"`).
        what: &'static str,
        /// The NaN or infinite value given.
        value: f64,
    },
    /// Both `sd` and `cov` given for one parameter.
    #[error("parameter '{name}': give either sd or cov, not both")]
    SdAndCov {
        /// The parameter's name.
        name: String,
    },
    /// A random parameter whose standard deviation is zero (say a zero mean with a COV).
    #[error("parameter '{name}' is random but its standard deviation is 0; give it an sd")]
    ZeroSpread {
        /// The parameter's name.
        name: String,
    },
    /// A correlation of a parameter with itself.
    #[error("correlation of parameter '{name}' with itself")]
    SelfCorrelation {
        /// The parameter's name.
        name: String,
    },
    /// A correlation coefficient outside `[-1, 1]` or not finite.
    #[error("correlation between '{a}' and '{b}' must be in [-1, 1], got {}", Num(*r))]
    BadCorrelation {
        /// The first parameter's name.
        a: String,
        /// The second parameter's name.
        b: String,
        /// The correlation coefficient given.
        r: f64,
    },
    /// A correlation involving a deterministic parameter.
    #[error("correlation between '{a}' and '{b}': parameter '{name}' is not random")]
    CorrelationNotRandom {
        /// The first parameter's name.
        a: String,
        /// The second parameter's name.
        b: String,
        /// The name of the one of the pair that is not random.
        name: String,
    },
    /// A correlation matrix that has no Cholesky factor.
    #[error("the correlations among the random parameters ({names}) do not form a positive definite matrix")]
    NotPositiveDefinite {
        /// The random parameters' names, comma separated.
        names: String,
    },
    /// A bad time grid or position.
    #[error("{what} must be {expected}, got {}", Num(*value))]
    BadSetting {
        /// What the setting is (e.g. `"the time step dt"`).
        what: &'static str,
        /// What it must be (e.g. `"a positive number"`).
        expected: &'static str,
        /// The value given.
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
    ModelIgnoresRoad {
        /// The model's name.
        model: String,
    },
    /// A method that is not available for this kind of analysis.
    #[error("{method} is not available {context}")]
    Unsupported {
        /// The method asked for (e.g. `"finite differences"`).
        method: &'static str,
        /// Where it is not available (e.g. `"over a road with random phases ..."`).
        context: &'static str,
    },
    /// A study setting that cannot be used; the message names the option or the scenario file's
    /// key it came from ([`super::StudySpec`]).
    #[error("{0}")]
    Setting(String),
    /// An error of a scenario file's setting, placed at its `file:line:col`.
    #[error("{at}: {source}")]
    InFile {
        /// `file:line:col` of the key.
        at: String,
        /// What is wrong with it.
        source: Box<AnalysisError>,
    },
    /// A bad value of an option, named as given (`--v NaN`).
    #[error("{given}: {source}")]
    Given {
        /// The option and its value.
        given: String,
        /// What is wrong with it.
        source: Box<AnalysisError>,
    },
    /// From the statistics layer.
    #[error(transparent)]
    Stats(#[from] StatsError),
    /// From the response evaluation (including a failed `require` of the model file).
    #[error(transparent)]
    Response(#[from] ResponseError),
}
