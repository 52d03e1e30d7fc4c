//! `vbi-core`: the model language, the symbolic engine and the numerics of `vbi`.
//!
//! The pipeline, one module per stage:
//! model file --[`model`]--> typed model --[`expr::build`]--> expression DAG
//! --[`expr::diff`]--> gradient and Hessian --[`expr::lower`]--> integrals in closed form plus
//! outer expressions --[`expr::codegen`]--> Rust kernels (the `model!` macro) or
//! [`expr::interp`] (the engine evaluating its own DAG).

pub mod analysis;
pub mod audit;
pub mod engine;
pub mod expr;
pub mod kernels;
pub mod model;
pub mod numerics;
pub mod response;
pub mod rough;
pub mod roughness;
pub mod stats;

pub use engine::{Engine, EngineError};
pub use kernels::{Kernels, Plan};
