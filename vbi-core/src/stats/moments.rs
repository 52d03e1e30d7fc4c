//! Moment methods: the first-order perturbation (RVFMM) and the second-order estimate of the mean
//! and variance of a response from its gradient and Hessian at the mean of the inputs, and the
//! covariance matrix of the inputs.

use nalgebra::{Cholesky, DMatrix};

use super::error::StatsError;

/// Tolerance on the symmetry and on the unit diagonal of a correlation matrix.
const CORR_TOL: f64 = 1e-12;

/// Mean and variance of a response, with the first-order share of each input.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Moments {
    /// Estimated mean.
    pub mean: f64,
    /// Estimated variance.
    pub var: f64,
    /// First-order variance share of each input: `grad_i * (C grad)_i`. The shares sum to the
    /// first-order variance `grad' C grad`; for independent inputs they are
    /// `grad_i^2 * sigma_i^2`. With correlated inputs a share can be negative.
    pub contributions: Vec<f64>,
}

impl Moments {
    /// The standard deviation, `sqrt(var)`.
    pub fn sd(&self) -> f64 {
        self.var.max(0.0).sqrt()
    }
}

/// Checks that `grad` and `cov` describe the same `n` inputs.
fn check_dims(grad: &[f64], cov: &DMatrix<f64>) {
    let n = grad.len();
    assert!(
        cov.nrows() == n && cov.ncols() == n,
        "covariance is {}x{}, gradient has {} entries",
        cov.nrows(),
        cov.ncols(),
        n
    );
}

/// The first-order contributions `grad_i * (C grad)_i` into `out` (`grad.len()` entries),
/// returning the first-order variance `grad' C grad`, their sum: [`first_order`] without
/// allocating, for callers that take the moments at many points. `(C grad)_i` is summed over
/// the columns in order, `g_0 C_i0 + g_1 C_i1 + ...`, the operations of nalgebra's
/// matrix-vector product (`cov * grad`), so the same bits (tested).
///
/// # Panics
/// If `cov` is not `grad.len()` x `grad.len()` or `out` is shorter than `grad`.
pub fn first_order_into(grad: &[f64], cov: &DMatrix<f64>, out: &mut [f64]) -> f64 {
    check_dims(grad, cov);
    let n = grad.len();
    let out = &mut out[..n];
    for (i, o) in out.iter_mut().enumerate() {
        let cg = (1..n).fold(grad[0] * cov[(i, 0)], |acc, j| grad[j] * cov[(i, j)] + acc);
        *o = grad[i] * cg;
    }
    out.iter().sum()
}

/// First-order (RVFMM) moments: `mean = value`, `var = grad' C grad`, exact for a linear function.
///
/// `value` is the response at the mean of the inputs, `grad` its gradient there and `cov` the
/// covariance matrix of the inputs.
///
/// # Panics
/// If `cov` is not `grad.len()` x `grad.len()`.
pub fn first_order(value: f64, grad: &[f64], cov: &DMatrix<f64>) -> Moments {
    let mut contributions = vec![0.0; grad.len()];
    let var = first_order_into(grad, cov, &mut contributions);
    Moments {
        mean: value,
        var,
        contributions,
    }
}

/// Second-order moments: `mean = value + 1/2 tr(H C)`, `var = grad' C grad + 1/2 tr((H C)^2)`.
///
/// Exact for a quadratic function of Gaussian inputs (for other inputs the variance term ignores
/// the third and fourth moments). `hess` is the full symmetric `n` x `n` Hessian at the mean.
/// `contributions` are the first-order shares, as in [`first_order`].
///
/// # Panics
/// If `hess` or `cov` is not `grad.len()` x `grad.len()`.
pub fn second_order(value: f64, grad: &[f64], hess: &DMatrix<f64>, cov: &DMatrix<f64>) -> Moments {
    check_dims(grad, cov);
    let n = grad.len();
    assert!(
        hess.nrows() == n && hess.ncols() == n,
        "Hessian is {}x{}, gradient has {} entries",
        hess.nrows(),
        hess.ncols(),
        n
    );
    let first = first_order(value, grad, cov);
    let hc = hess * cov;
    // tr((HC)^2) = sum_ij (HC)_ij (HC)_ji
    let tr_hc2 = hc.component_mul(&hc.transpose()).sum();
    Moments {
        mean: value + 0.5 * hc.trace(),
        var: first.var + 0.5 * tr_hc2,
        contributions: first.contributions,
    }
}

/// Validates a correlation matrix for `n` inputs and returns its lower Cholesky factor `L`
/// (`R = L L'`).
///
/// Checks: `n` x `n`, finite entries, unit diagonal and symmetry (both to within 1e-12),
/// `|r_ij| <= 1`, and positive definiteness.
pub fn correlation_cholesky(corr: &DMatrix<f64>, n: usize) -> Result<DMatrix<f64>, StatsError> {
    if corr.nrows() != n || corr.ncols() != n {
        return Err(StatsError::CorrelationShape {
            rows: corr.nrows(),
            cols: corr.ncols(),
            expected: n,
        });
    }
    for i in 0..n {
        for j in 0..n {
            let value = corr[(i, j)];
            if !value.is_finite() {
                return Err(StatsError::CorrelationNonFinite { i, j, value });
            }
        }
    }
    for i in 0..n {
        let value = corr[(i, i)];
        if (value - 1.0).abs() > CORR_TOL {
            return Err(StatsError::CorrelationDiagonal { i, value });
        }
        for j in (i + 1)..n {
            let (a, b) = (corr[(i, j)], corr[(j, i)]);
            if (a - b).abs() > CORR_TOL {
                return Err(StatsError::CorrelationNotSymmetric { i, j, a, b });
            }
            if a.abs() > 1.0 {
                return Err(StatsError::CorrelationOutOfRange { i, j, value: a });
            }
        }
    }
    let sym = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            1.0
        } else {
            0.5 * (corr[(i, j)] + corr[(j, i)])
        }
    });
    Cholesky::new(sym)
        .map(Cholesky::unpack)
        .ok_or(StatsError::NotPositiveDefinite)
}

/// The covariance matrix `C_ij = sd_i * r_ij * sd_j` from standard deviations and a correlation
/// matrix (`None` = independent inputs, a diagonal covariance).
///
/// Validates the standard deviations (finite, non-negative) and the correlation matrix as
/// [`correlation_cholesky`] does: symmetric, unit diagonal, `|r| <= 1`, positive definite.
/// A zero standard deviation is allowed (a deterministic input); the covariance is then singular.
pub fn covariance(sd: &[f64], corr: Option<&DMatrix<f64>>) -> Result<DMatrix<f64>, StatsError> {
    for (index, &s) in sd.iter().enumerate() {
        if !s.is_finite() || s < 0.0 {
            return Err(StatsError::InvalidSd { index, sd: s });
        }
    }
    let n = sd.len();
    match corr {
        None => Ok(DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                sd[i] * sd[i]
            } else {
                0.0
            }
        })),
        Some(r) => {
            correlation_cholesky(r, n)?;
            Ok(DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    sd[i] * sd[i]
                } else {
                    sd[i] * 0.5 * (r[(i, j)] + r[(j, i)]) * sd[j]
                }
            }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;
    use vbi_test_utils::close;

    #[test]
    fn first_order_is_nalgebras_matrix_vector_product_bit_for_bit() {
        // correlated inputs of very different scales, so any change of order shows in the bits
        let sd = [3.1e-3, 1.7e4, 0.27, 5.5e-9, 42.0];
        let mut r = DMatrix::identity(5, 5);
        for (i, j, v) in [
            (0, 1, 0.31),
            (0, 3, -0.62),
            (1, 4, 0.17),
            (2, 3, 0.44),
            (3, 4, -0.29),
        ] {
            r[(i, j)] = v;
            r[(j, i)] = v;
        }
        let c = covariance(&sd, Some(&r)).expect("valid");
        let g = [-7.3e2, 1.9e-6, 3.3, 8.1e7, -0.013];
        let gv = DVector::from_column_slice(&g);
        let cg = &c * &gv;
        let by_nalgebra: Vec<f64> = g.iter().zip(cg.iter()).map(|(a, b)| a * b).collect();
        let ours = first_order(0.0, &g, &c);
        for (a, b) in ours.contributions.iter().zip(&by_nalgebra) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
        }
        let var: f64 = by_nalgebra.iter().sum();
        assert_eq!(ours.var.to_bits(), var.to_bits());
        let none = first_order(1.0, &[], &DMatrix::zeros(0, 0));
        assert!(none.contributions.is_empty() && none.var == 0.0);
    }

    #[test]
    fn linear_function_is_exact() {
        // y = 3 + 2 x1 - 5 x2 + 0.5 x3, correlated inputs
        let sd = [0.3, 1.2, 2.0];
        let r = DMatrix::from_row_slice(3, 3, &[1.0, 0.4, -0.2, 0.4, 1.0, 0.1, -0.2, 0.1, 1.0]);
        let c = covariance(&sd, Some(&r)).expect("valid");
        let g = [2.0, -5.0, 0.5];
        let m = first_order(3.0, &g, &c);
        // closed form: sum_ij g_i g_j s_i s_j r_ij
        let mut exact = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                exact += g[i] * g[j] * sd[i] * sd[j] * r[(i, j)];
            }
        }
        assert_eq!(m.mean, 3.0);
        assert!(close(m.var, exact, 1e-14), "{} vs {}", m.var, exact);
        assert!(close(m.contributions.iter().sum::<f64>(), m.var, 1e-14));
        // second order of a linear function adds nothing
        let m2 = second_order(3.0, &g, &DMatrix::zeros(3, 3), &c);
        assert_eq!(m2, m);
    }

    #[test]
    fn independent_contributions_are_squared_sensitivities() {
        let sd = [0.5, 2.0];
        let c = covariance(&sd, None).expect("valid");
        let m = first_order(1.0, &[4.0, -1.0], &c);
        assert_eq!(m.contributions, vec![4.0, 4.0]);
        assert_eq!(m.var, 8.0);
        assert!(close(m.sd(), 8f64.sqrt(), 1e-15));
    }

    #[test]
    fn quadratic_in_independent_gaussians_closed_form() {
        // y = x1 x2 + x1^2, x1 ~ N(m1, s1^2), x2 ~ N(m2, s2^2) independent
        let (m1, s1, m2, s2) = (1.5, 0.4, -2.0, 0.7);
        let value = m1 * m2 + m1 * m1;
        let grad = [m2 + 2.0 * m1, m1];
        let hess = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 0.0]);
        let c = covariance(&[s1, s2], None).expect("valid");
        let m = second_order(value, &grad, &hess, &c);
        let mean = m1 * m2 + m1 * m1 + s1 * s1;
        let var = m1 * m1 * s2 * s2
            + m2 * m2 * s1 * s1
            + s1 * s1 * s2 * s2
            + 4.0 * m1 * m1 * s1 * s1
            + 2.0 * s1.powi(4)
            + 4.0 * m1 * m2 * s1 * s1;
        assert!(close(m.mean, mean, 1e-14), "{} vs {}", m.mean, mean);
        assert!(close(m.var, var, 1e-14), "{} vs {}", m.var, var);
        let first: f64 = m.contributions.iter().sum();
        assert!(close(first, first_order(value, &grad, &c).var, 1e-15));
        assert!(first < m.var);
    }

    #[test]
    fn quadratic_in_correlated_gaussians_closed_form() {
        // y = x1 x2 with corr(x1, x2) = rho: E = m1 m2 + rho s1 s2,
        // Var = m1^2 s2^2 + m2^2 s1^2 + 2 rho m1 m2 s1 s2 + s1^2 s2^2 (1 + rho^2)
        let (m1, s1, m2, s2, rho) = (2.0, 0.5, 3.0, 1.5, 0.6);
        let r = DMatrix::from_row_slice(2, 2, &[1.0, rho, rho, 1.0]);
        let c = covariance(&[s1, s2], Some(&r)).expect("valid");
        let hess = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]);
        let m = second_order(m1 * m2, &[m2, m1], &hess, &c);
        let mean = m1 * m2 + rho * s1 * s2;
        let var = m1 * m1 * s2 * s2
            + m2 * m2 * s1 * s1
            + 2.0 * rho * m1 * m2 * s1 * s2
            + s1 * s1 * s2 * s2 * (1.0 + rho * rho);
        assert!(close(m.mean, mean, 1e-14));
        assert!(close(m.var, var, 1e-14), "{} vs {}", m.var, var);
        let first = m2 * m2 * s1 * s1 + m1 * m1 * s2 * s2 + 2.0 * rho * m1 * m2 * s1 * s2;
        assert!(close(m.contributions.iter().sum::<f64>(), first, 1e-14));
    }

    #[test]
    fn deterministic_inputs_give_zero_variance() {
        let c = covariance(&[0.0, 0.0], None).expect("valid");
        let hess = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 3.0]);
        let m = second_order(7.0, &[1.0, 2.0], &hess, &c);
        assert_eq!(m.mean, 7.0);
        assert_eq!(m.var, 0.0);
        assert_eq!(m.sd(), 0.0);
        assert_eq!(m.contributions, vec![0.0, 0.0]);
    }

    #[test]
    fn empty_input_set() {
        let c = covariance(&[], None).expect("valid");
        let m = second_order(1.0, &[], &DMatrix::zeros(0, 0), &c);
        assert_eq!((m.mean, m.var), (1.0, 0.0));
        assert!(m.contributions.is_empty());
    }

    #[test]
    fn covariance_validation_errors() {
        let sd = [1.0, 2.0];
        let err = |r: &[f64]| {
            covariance(&sd, Some(&DMatrix::from_row_slice(2, 2, r))).expect_err("invalid")
        };
        assert!(matches!(
            err(&[1.0, 0.3, 0.2, 1.0]),
            StatsError::CorrelationNotSymmetric { i: 0, j: 1, .. }
        ));
        assert!(matches!(
            err(&[1.0, 0.3, 0.3, 0.9]),
            StatsError::CorrelationDiagonal { i: 1, .. }
        ));
        assert!(matches!(
            err(&[1.0, 1.5, 1.5, 1.0]),
            StatsError::CorrelationOutOfRange { i: 0, j: 1, .. }
        ));
        assert!(matches!(
            err(&[1.0, f64::NAN, f64::NAN, 1.0]),
            StatsError::CorrelationNonFinite { .. }
        ));
        let e = err(&[1.0, 1.0, 1.0, 1.0]);
        assert!(matches!(e, StatsError::NotPositiveDefinite));
        assert_eq!(e.to_string(), "correlation matrix is not positive definite");
        // every pair within [-1, 1] but the matrix is indefinite
        let r3 = DMatrix::from_row_slice(3, 3, &[1.0, 0.9, -0.9, 0.9, 1.0, 0.9, -0.9, 0.9, 1.0]);
        assert!(matches!(
            covariance(&[1.0, 1.0, 1.0], Some(&r3)),
            Err(StatsError::NotPositiveDefinite)
        ));
        assert!(matches!(
            covariance(&sd, Some(&DMatrix::identity(3, 3))),
            Err(StatsError::CorrelationShape {
                rows: 3,
                cols: 3,
                expected: 2
            })
        ));
        let e = covariance(&[1.0, -3.0], None).expect_err("negative sd");
        assert!(matches!(e, StatsError::InvalidSd { index: 1, .. }));
        assert!(e.to_string().contains("-3"));
        assert!(covariance(&[f64::NAN], None).is_err());
    }

    #[test]
    fn cholesky_factor_reproduces_correlation() {
        let r = DMatrix::from_row_slice(3, 3, &[1.0, 0.5, 0.2, 0.5, 1.0, -0.3, 0.2, -0.3, 1.0]);
        let l = correlation_cholesky(&r, 3).expect("valid");
        let back = &l * l.transpose();
        assert!((back - &r).abs().max() < 1e-15);
        assert_eq!(l[(0, 1)], 0.0);
    }
}
