//! Moment methods and Monte Carlo over time histories.
//!
//! * [`Scenario`] — every parameter's mean, spread and distribution, which ones are random and
//!   their correlations; built from a model's [`crate::Plan`] and adjusted by a
//!   [`ScenarioSpec`] (the scenario file) and setters. Errors name the parameter and the value.
//! * [`Grid`] — the position `x`, the time points and the number of modes.
//! * [`first_order`], [`second_order`] — moments from the generated gradient and Hessian at the
//!   mean (the paper's RVFMM and its second-order extension).
//! * [`finite_difference`] — the same moments with central-difference derivatives.
//! * [`random_road_first_order`], [`random_road_monte_carlo`] — the same over a rough road with
//!   random phases (the exact phase variance combined by the law of total variance); a fixed
//!   road realisation is [`Grid::road`].
//! * [`monte_carlo`] — the reference: seeded, parallel, streaming, with 95% confidence
//!   intervals, rejecting (and counting) samples the model does not accept.
//!
//! Every function takes the model as `&dyn Kernels`, so the generated kernels and the runtime
//! [`crate::Engine`] are interchangeable.

mod error;
mod methods;
pub mod random_road;
mod scenario;

pub use error::AnalysisError;
pub use methods::{
    finite_difference, first_order, monte_carlo, second_order, Estimate, Grid, McEstimate,
    McOptions, Method, Order, FD_STEP,
};
pub use random_road::{
    random_road_first_order, random_road_monte_carlo, RandomRoad, RoughEstimate, RoughOptions,
};
pub use scenario::{
    suggest, Correlation, CorrelationSpec, DistKind, ParamSetting, ParamSpec, RoadSpec, RunSpec,
    Scenario, ScenarioSpec, Spread, DEFAULT_COV,
};
