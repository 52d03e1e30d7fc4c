//! The symbolic engine: a hash-consed expression DAG ([`graph`]), built from a checked model
//! ([`build`]), differentiated ([`diff`]: gradient and Hessian, Leibniz' rule, piecewise `min`)
//! and printed as text or LaTeX ([`print`](mod@print)).
//!
//! Boundary: depends on [`crate::syntax`] (the typed model it builds from) and on nothing
//! downstream; lowering, code generation and the interpreter read its graph.

pub mod build;
pub mod diff;
pub mod graph;
pub mod print;
