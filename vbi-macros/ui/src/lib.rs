//! Nothing but the UI tests of `vbi_macros::model!` (`tests/macro_errors.rs`): every kind of
//! mistake in a model file becomes a `compile_error!` at the call site. They live in this crate
//! so that trybuild's generated crate, which gets this crate's dependencies, depends on the
//! macro alone. A valid model's expansion is tested where it is used, in the root package
//! (`tests/suite/macro_pass.rs`).
