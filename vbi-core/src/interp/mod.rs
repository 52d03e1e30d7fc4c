//! The interpreter: a model file taken through the whole pipeline at run time ([`engine`]:
//! [`Engine`] implements [`crate::Kernels`] by running its slot functions compiled to a register
//! bytecode, [`program`]), the same slot functions evaluated by walking the DAG
//! ([`engine::Interpreted`], the compiled programs' oracle), and the evaluation of any node in any
//! dual-number type ([`dual`]: the independent derivative oracle, with integrals by moving
//! Gauss-Legendre nodes).
//!
//! Boundary: depends on the syntax, the symbolic engine and the lowering; the evaluation layer
//! sees it only through [`crate::Kernels`].

pub mod dual;
pub mod engine;
pub mod program;

pub use engine::{Engine, EngineError, Interpreted};
