//! Numerics shared by the interpreter, the audit and the tests: Gauss-Legendre quadrature
//! ([`quad`]) and independent reference solutions ([`mod@reference`]: Frýba's moving-force closed
//! form, the static deflection; generic over dual numbers). The closed-form integrals of the
//! fast path live in [`crate::eval::expint`].

pub mod quad;
#[cfg(feature = "numerics")]
pub mod reference;
