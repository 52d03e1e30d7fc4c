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
pub mod mc;
pub mod moments;
pub mod normal;
pub mod sampling;

pub use dist::{Dist, DistKind, Spread};
pub use error::StatsError;
pub use mc::{run, run_with_init, Accumulator, McResult};
pub use moments::{covariance, first_order, second_order, Moments};
pub use normal::std_normal_quantile;
pub use sampling::{Design, Sampler};
