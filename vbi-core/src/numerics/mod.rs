//! Numerics: quadrature, closed-form exponential-polynomial integrals, reference solutions.
//!
//! - [`quad`]: Gauss–Legendre rules and composite quadrature.
//! - [`expint`]: `∫ τ^p exp(pre + a τ) dτ` in closed form, the building block of the Duhamel
//!   integrals that the lowered kernels evaluate.
//! - [`mod@reference`]: independent reference solutions (Frýba's moving-force closed form, static
//!   deflection) that the engine is checked against; generic over dual numbers.

pub mod expint;
pub mod quad;
pub mod reference;

pub use expint::exp_poly_integral;
pub use quad::{gauss_legendre, GaussLegendre};
