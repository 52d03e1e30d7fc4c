//! The road: its roughness spectrum ([`spectrum`]: ISO 8608 classes, the paper's `A_r`), sample
//! profiles synthesised from it ([`profile`]) and the exact moments of the response over random
//! phases ([`phase`], from the bank of unit-harmonic responses in the evaluation layer ([`crate::evaluate`])).
//!
//! Boundary: the spectrum and the profiles are data and depend on nothing else in the crate; the
//! phase moments read the evaluation layer through [`crate::Kernels`].

#[cfg(feature = "numerics")]
pub mod phase;
pub mod profile;
pub mod spectrum;

#[cfg(feature = "numerics")]
pub use profile::draw_phases;
pub use profile::{derivative, Profile, SynthesisOptions, DEFAULT_MAX_CYCLES_PER_M};
pub use spectrum::{IsoClass, Psd, RoughnessError, ISO_N0, ISO_WAVINESS};
