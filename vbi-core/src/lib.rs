//! `vbi-core`: the model language, the symbolic engine and the numerics of `vbi`.
//!
//! The pipeline, one folder per stage:
//! model file --[`syntax`]--> typed model --[`symbolic`]--> expression DAG, gradient and Hessian
//! --[`lower`]--> closed-form integrals, slots and a [`Plan`] --`codegen`--> Rust kernels (the
//! `model!` macro; the module is behind the `codegen` feature) or [`interp`] (the [`Engine`]
//! evaluating its own DAG) --[`eval`]--> time histories --[`analysis`]--> moments and Monte
//! Carlo ([`stats`], [`road`]); [`audit`] checks a paper's printed formulas against the derived
//! ones.

pub mod analysis;
pub mod audit;
#[cfg(feature = "codegen")]
pub mod codegen;
pub mod eval;
pub mod interp;
pub mod lower;
pub mod numerics;
pub mod road;
pub mod stats;
pub mod symbolic;
pub mod syntax;

pub use interp::{Engine, EngineError};
pub use lower::plan::{Kernels, ModeContext, Order, Plan};
