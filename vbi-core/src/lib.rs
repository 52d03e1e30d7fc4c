#![warn(missing_docs)]
//! `vbi-core`: the model language, the symbolic engine and the numerics of `vbi`, the
//! probabilistic analysis of a vehicle crossing a bridge.
//!
//! A model file states the response `W(x, t)` in terms of the parameters; the engine
//! differentiates it symbolically (gradient and Hessian, Leibniz' rule through the integral
//! limits) and lowers it to closed-form integrals; a [`Study`] puts a distribution on the
//! parameters and returns the mean and standard deviation over time by first order (the paper's
//! RVFMM), second order, finite differences and Monte Carlo.
//!
//! ```
//! use vbi_core::{Engine, StudySpec};
//!
//! // The paper's smooth-road model, compiled at run time (the `vbi` crate has it compiled in).
//! let model = Engine::from_source(include_str!("../../model/smooth_road.vbi"), "smooth_road.vbi")?;
//! let spec = StudySpec {
//!     times: Some(vec![1.6, 3.6]),               // s; the position defaults to midspan
//!     random: Some(vec!["E".into(), "m_s".into()]), // every other parameter at its mean
//!     cov: Some(0.05),
//!     modes: Some(4),
//!     samples: Some(400),                        // Monte Carlo, the reference
//!     ..StudySpec::default()
//! };
//! let report = spec.resolve(&model)?.run(None)?;
//! let mc = report.mc.as_ref().expect("Monte Carlo ran");
//! for (k, t) in report.times.iter().enumerate() {
//!     let (mean, sd) = (report.first.mean[k], report.first.sd[k]);
//!     println!("t = {t} s: mean {mean:.4e} m, SD {sd:.3e} m (Monte Carlo {:.3e})", mc.estimate.sd[k]);
//!     // first order is close to Monte Carlo at COV 0.05
//!     assert!((sd - mc.estimate.sd[k]).abs() < 0.2 * sd);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The pipeline
//!
//! One module per stage: model file --[`syntax`]--> typed model --[`symbolic`]--> expression DAG,
//! gradient and Hessian --(lowering)--> closed-form integrals, slots and a [`Plan`]
//! --[`codegen`] (feature `codegen`)--> Rust kernels (the `vbi-macros` crate's `model!`), or the
//! [`Engine`] compiling its slot functions at run time --([`evaluate`])--> time histories
//! --[`analysis`]--> moments and Monte Carlo ([`stats`], [`road`]). [`audit`] checks a paper's
//! printed formulas against the derived ones.
//!
//! The lowering, the interpreter and the evaluation are private modules: what they offer is
//! re-exported here ([`Kernels`], [`Plan`], [`Engine`], [`evaluate`], [`Request`], ...).

//! # Features
//!
//! - `numerics` (default): everything past the lowering: [`evaluate`], the integrator, the
//!   statistics, the analyses, the audit, the road's synthesis. Without it the crate is the
//!   model language, the symbolic engine, the lowering, the [`Engine`] and (with `codegen`)
//!   the code generation: what the `model!` macro needs, so that its build of the engine (a
//!   copy for the host) compiles none of the numerical dependencies.
//! - `codegen`: the lowered model as Rust source (the module `codegen`).

// Without `numerics`, helpers of the kept modules that only the numerics call are unused.
#![cfg_attr(not(feature = "numerics"), allow(dead_code, unused_imports))]

#[cfg(feature = "numerics")]
pub mod analysis;
#[cfg(feature = "numerics")]
pub mod audit;
#[cfg(feature = "codegen")]
pub mod codegen;
pub mod road;
pub mod stats;
pub mod symbolic;
pub mod syntax;

#[cfg(feature = "numerics")]
mod eval;
mod interp;
mod lower;
mod numerics;
#[cfg(feature = "numerics")]
mod ode;

#[cfg(feature = "numerics")]
pub use analysis::{
    AnalysisError, Estimate, Grid, McEstimate, McOptions, Scenario, Study, StudyReport, StudySpec,
    Surface,
};
#[cfg(feature = "numerics")]
pub use eval::{evaluate, evaluate_into, output_name, History, Request, ResponseError, Workspace};
pub use interp::{Engine, EngineError, Interpreted};
pub use lower::coupled::{LoweredSystem, RowError, SystemFn};
pub use lower::plan::{
    IntegralPlan, Kernels, ModeContext, Order, OscKind, OscPlan, ParamMeta, Plan, Requirement,
    Road, TermPlan,
};
pub use lower::system::{mode_shapes, Coupled, Rate, RoadInput, RoadKind, StateMeta, SystemPlan};
pub use lower::{LowerError, Lowered};
#[cfg(feature = "numerics")]
pub use ode::{DEFAULT_STEP, INTEGRATOR, ROUGH_STEP_FACTOR};

/// Independent references the tests check the engine against: not part of the supported API.
///
/// - the interpreter of the DAG in any dual-number type ([`oracle::Interp`]), which shares
///   nothing with the symbolic derivatives or the generated kernels;
/// - Frýba's closed-form moving-force response and the static deflection;
/// - the road's all-in-one expansion ([`oracle::evaluate_expanded`]) that the bank of
///   unit-harmonic responses is tested against;
/// - the exact path without the lean value-only one ([`oracle::evaluate_exact`]), which the
///   lean path is tested against.
#[doc(hidden)]
pub mod oracle {
    #[cfg(feature = "numerics")]
    pub use crate::eval::{evaluate_exact, evaluate_expanded};
    pub use crate::interp::dual::{Env, Interp, Quadrature};
    pub use crate::numerics::quad::{gauss_legendre, GaussLegendre};
    #[cfg(feature = "numerics")]
    pub use crate::numerics::reference::*;
}
