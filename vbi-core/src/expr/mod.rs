//! The symbolic engine: a hash-consed expression DAG ([`graph`]), built from a model file
//! ([`build`]), differentiated ([`diff`]), lowered to closed-form integrals and slots
//! ([`lower`]), printed ([`print`]), interpreted ([`interp`]) and emitted as Rust ([`codegen`],
//! [`expand`]).

pub mod build;
pub mod codegen;
pub mod diff;
pub mod expand;
pub mod graph;
pub mod interp;
pub mod lower;
pub mod print;
