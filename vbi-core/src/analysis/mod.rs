//! Moment methods and Monte Carlo over time histories.
//!
//! * [`Scenario`] — every parameter's mean, spread and distribution, which ones are random and
//!   their correlations; built from a model's [`crate::Plan`] and adjusted by a
//!   [`ScenarioSpec`] (the scenario file) and setters. Errors name the parameter and the value.
//! * [`Grid`] — the position `x`, the time points, the number of modes and the road
//!   ([`Surface`]: smooth, one fixed profile, or random phases); every method below takes the
//!   road from the grid.
//! * [`first_order`], [`second_order`] — moments from the generated gradient and Hessian at the
//!   mean (the paper's RVFMM and its second-order extension).
//! * [`finite_difference`] — the same moments with central-difference derivatives.
//!   Over a road with random phases, [`first_order`] and [`monte_carlo`] are over the parameters
//!   and the phases ([`random_road`]: the exact phase variance combined by the law of total
//!   variance); second order and finite differences need one profile.
//! * [`monte_carlo`] — the reference: seeded, parallel, streaming, with 95% confidence
//!   intervals, rejecting (and counting) samples the model does not accept.
//!
//! * [`Study`] — all of the above on one model: resolved from a [`StudySpec`] (the model file's
//!   defaults, then the scenario file, then the command-line options), run into a serialisable
//!   [`StudyReport`] with [`Warning`]s.
//!
//! * [`limits`] — the sizes a run may have (memory and a time estimate), checked before the
//!   work, and the reading of text files (size, binary, UTF-8).
//!
//! * [`peak`] — the peak of `|W|` over a history (with its gradient by the envelope theorem and
//!   its nearest rival), the static peak of a crawling crossing, and the dynamic amplification
//!   factor.
//!
//! * [`sweep`] — the peak and the DAF against the speed, with first-order bands, and the
//!   bridge's critical speeds (resonance, cancellation).
//! * [`form`] — the probability that `|W|` at a time, its peak or the DAF exceeds a limit:
//!   FORM (improved HL-RF on the generated gradient) with the reliability index, the design
//!   point and the importance factors, checked by crude Monte Carlo and importance sampling.
//!
//! * [`reliability`] — a verdict on every Taylor moment: its SD against a cheap
//!   dimension-reduction check (no Monte Carlo), flagged where they disagree.
//!
//! * [`sobol`] — first-order and total Sobol indices over time by Monte Carlo (Saltelli's
//!   design, Saltelli 2010 and Jansen estimators, bootstrap intervals), beside the first-order
//!   importance factors.
//! * [`pce`] — polynomial chaos: mean, SD and Sobol indices from a spectral expansion fitted
//!   on a Smolyak grid or by (gradient-enhanced) regression.
//!
//! * [`step_study`] — a coupled vehicle's integration error against the largest step.
//!
//! Every function takes the model as `&dyn Kernels`, so the generated kernels and the runtime
//! [`crate::Engine`] are interchangeable, and a coupled vehicle (a model with states, integrated
//! in time: [`crate::Coupled`]) goes through the same methods as the closed-form moving force.

mod convergence;
mod error;
pub mod form;
pub mod limits;
mod methods;
pub mod pce;
pub mod peak;
pub mod random_road;
pub mod reliability;
pub mod report;
mod scenario;
pub mod sobol;
pub mod study;
pub mod sweep;

pub use crate::stats::{DistKind, Spread};
pub use convergence::{step_study, StepError};
pub use error::{AnalysisError, Num};
pub use methods::{
    finite_difference, first_order, monte_carlo, second_order, Estimate, Grid, McEstimate,
    McOptions, Method, Order, SdParts, Surface, FD_STEP,
};
pub use random_road::RandomRoad;
pub use report::{Correlated, CoupledRun, StudyReport, Warning, REJECTION_WARNING_SHARE};
pub use scenario::{
    suggest, Correlation, CorrelationSpec, ParamSetting, ParamSpec, RoadSpec, RunSpec, Scenario,
    ScenarioSpec, DEFAULT_COV,
};
pub use study::{
    default_t_end, design_by_name, design_name, mean_of, merge_times, midspan, read_scenario,
    Given, Methods, Phases, Quantity, RoadFlags, RoadKind, RoadSettings, RoughRoad, Spectrum,
    Study, StudySpec, Vehicle, DEFAULT_DT, DEFAULT_MODES, DEFAULT_ROAD_SEED, DEFAULT_SAMPLES,
    DEFAULT_SEED, TABLE_TIMES,
};
