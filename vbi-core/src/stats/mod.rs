//! Statistics: moment methods, sampling and Monte Carlo.
//!
//! * [`dist`] — the marginal distributions of the random inputs ([`Dist`]), normal or lognormal
//!   ([`DistKind`]), each given by its own mean and standard deviation (or a [`Spread`]).
//! * [`moments`] — the first-order (RVFMM) and second-order moments of a response from its
//!   gradient and Hessian at the mean ([`first_order`], [`second_order`]), and the covariance of
//!   the inputs ([`covariance`]).
//! * [`sampling`] — reproducible plain or Latin hypercube samples with a Gaussian-copula
//!   correlation ([`Sampler`]).
//! * [`mc`] — streaming, mergeable moments ([`Accumulator`]) and the parallel Monte Carlo driver
//!   ([`run`], [`run_with_init`]) whose result does not depend on the number of threads.
//! * [`normal`] — the standard normal quantile.
//! * [`error`] — [`StatsError`].

pub mod dist;
pub mod error;
#[cfg(feature = "numerics")]
pub mod mc;
#[cfg(feature = "numerics")]
pub mod moments;
pub mod normal;
#[cfg(feature = "numerics")]
pub mod sampling;

pub use dist::{Dist, DistKind, Spread};
pub use error::StatsError;
#[cfg(feature = "numerics")]
pub use mc::{run, run_with_init, Accumulator, McResult};
#[cfg(feature = "numerics")]
pub use moments::{covariance, first_order, first_order_into, second_order, Moments};
pub use normal::std_normal_quantile;
#[cfg(feature = "numerics")]
pub use sampling::{Design, Sampler};

/// A number for messages: as Rust prints it while that is short, in scientific notation for
/// the very large and very small (`1e308`, not 309 digits; `1e-308`, not 308 zeros).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        let a = v.abs();
        if !v.is_finite() || v == 0.0 || (1e-6..1e15).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}
