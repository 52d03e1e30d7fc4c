//! Errors of the statistics layer.

/// Everything that can go wrong when describing random inputs, building covariance matrices,
/// sampling or running a Monte Carlo simulation.
///
/// Every message names the offending parameter (or matrix entry) and its value.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum StatsError {
    /// A standard deviation below zero.
    #[error("parameter '{name}': negative standard deviation {sd}")]
    NegativeSd {
        /// The parameter's name.
        name: String,
        /// The offending standard deviation.
        sd: f64,
    },
    /// A NaN or infinite distribution parameter.
    #[error("parameter '{name}': {what} must be finite, got {value}")]
    NonFinite {
        /// The parameter's name.
        name: String,
        /// Which quantity ("mean" or "standard deviation").
        what: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A lognormal distribution whose mean is zero or negative.
    #[error("parameter '{name}': lognormal needs a positive mean, got {mean}")]
    LogNormalMean {
        /// The parameter's name.
        name: String,
        /// The offending mean.
        mean: f64,
    },
    /// A standard deviation passed by position (no name) that is negative or not finite.
    #[error("input {index}: standard deviation must be finite and non-negative, got {sd}")]
    InvalidSd {
        /// Position of the input.
        index: usize,
        /// The offending standard deviation.
        sd: f64,
    },
    /// Two arrays that should describe the same inputs have different lengths.
    #[error("{what} has length {got}, expected {expected}")]
    DimensionMismatch {
        /// What was measured ("correlation matrix rows", "gradient", ...).
        what: &'static str,
        /// The length found.
        got: usize,
        /// The length required.
        expected: usize,
    },
    /// A correlation matrix that is not square.
    #[error("correlation matrix is {rows}x{cols}, expected {expected}x{expected}")]
    CorrelationShape {
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
        /// The number of inputs.
        expected: usize,
    },
    /// A correlation matrix entry that is NaN or infinite.
    #[error("correlation matrix entry ({i}, {j}) must be finite, got {value}")]
    CorrelationNonFinite {
        /// Row.
        i: usize,
        /// Column.
        j: usize,
        /// The offending entry.
        value: f64,
    },
    /// A correlation matrix that is not symmetric.
    #[error("correlation matrix is not symmetric: entry ({i}, {j}) is {a} but ({j}, {i}) is {b}")]
    CorrelationNotSymmetric {
        /// Row of the first entry.
        i: usize,
        /// Column of the first entry.
        j: usize,
        /// Entry `(i, j)`.
        a: f64,
        /// Entry `(j, i)`.
        b: f64,
    },
    /// A correlation matrix whose diagonal is not 1.
    #[error("correlation matrix diagonal entry ({i}, {i}) must be 1, got {value}")]
    CorrelationDiagonal {
        /// Index of the diagonal entry.
        i: usize,
        /// The offending entry.
        value: f64,
    },
    /// A correlation coefficient outside `[-1, 1]`.
    #[error("correlation matrix entry ({i}, {j}) = {value} is outside [-1, 1]")]
    CorrelationOutOfRange {
        /// Row.
        i: usize,
        /// Column.
        j: usize,
        /// The offending entry.
        value: f64,
    },
    /// A correlation matrix that has no Cholesky factor.
    #[error("correlation matrix is not positive definite")]
    NotPositiveDefinite,
    /// A sampling plan with no samples.
    #[error("the number of samples must be at least 1")]
    NoSamples,
    /// More Latin hypercube samples than the stored permutations can index.
    #[error("Latin hypercube sampling supports at most {max} samples, got {n}")]
    TooManySamples {
        /// The number requested.
        n: usize,
        /// The largest number supported.
        max: usize,
    },
    /// A Monte Carlo run in which every sample was rejected.
    #[error("all {samples} Monte Carlo samples were rejected; first: sample {index}: {reason}")]
    AllRejected {
        /// Number of samples drawn.
        samples: usize,
        /// Index of the first rejected sample.
        index: usize,
        /// Why it was rejected.
        reason: String,
    },
}
