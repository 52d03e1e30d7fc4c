//! The chaos coefficients of a response history: by projection on a quadrature grid, or by
//! least squares on a design (values, or values and gradients), with the leave-one-out error;
//! and the moments and Sobol indices the coefficients give.

use nalgebra::DMatrix;

use super::basis::{BasisEval, Germ};
use super::quadrature;

/// A polynomial chaos expansion of a response history: `Y_t(u) = sum_a c[a, t] psi_a(u)` over
/// the multi-indices `indices` of the orthonormal polynomials of the germs.
#[derive(Clone, Debug, PartialEq)]
pub struct Chaos {
    /// The germ of each input.
    pub germs: Vec<Germ>,
    /// The multi-indices, the zero index first.
    pub indices: Vec<Vec<u32>>,
    /// The coefficients, `[term][output]`.
    pub coef: DMatrix<f64>,
}

impl Chaos {
    /// The mean at every output: `c_0`.
    pub fn mean(&self) -> Vec<f64> {
        self.coef.row(0).iter().copied().collect()
    }

    /// The variance at every output: the sum of the squares of the other coefficients.
    pub fn variance(&self) -> Vec<f64> {
        (0..self.coef.ncols())
            .map(|t| {
                (1..self.coef.nrows())
                    .map(|a| self.coef[(a, t)].powi(2))
                    .sum()
            })
            .collect()
    }

    /// The first-order and total Sobol indices of every input at every output, `[output][input]`:
    /// the share of the variance of the terms in that input alone, and of every term that holds
    /// it. Where the variance is 0 (no spread, say `t = 0`) the indices are 0.
    pub fn sobol(&self) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let d = self.germs.len();
        let var = self.variance();
        let mut first = vec![vec![0.0; d]; var.len()];
        let mut total = vec![vec![0.0; d]; var.len()];
        for (a, alpha) in self.indices.iter().enumerate().skip(1) {
            let active: Vec<usize> = (0..d).filter(|&i| alpha[i] > 0).collect();
            for (t, v) in var.iter().enumerate() {
                if *v <= 0.0 {
                    continue;
                }
                let share = self.coef[(a, t)].powi(2) / v;
                for &i in &active {
                    total[t][i] += share;
                }
                if active.len() == 1 {
                    first[t][active[0]] += share;
                }
            }
        }
        (first, total)
    }

    /// The expansion's value at `u`, every output.
    pub fn eval(&self, u: &[f64]) -> Vec<f64> {
        let mut b = BasisEval::new(&self.germs, &self.indices);
        b.at(u, false);
        let psi: Vec<f64> = self.indices.iter().map(|a| b.value(a)).collect();
        (0..self.coef.ncols())
            .map(|t| {
                psi.iter()
                    .enumerate()
                    .map(|(a, p)| p * self.coef[(a, t)])
                    .sum()
            })
            .collect()
    }
}

/// The basis functions at the points, `[point][term]`.
fn basis_matrix(germs: &[Germ], indices: &[Vec<u32>], points: &[Vec<f64>]) -> DMatrix<f64> {
    let mut b = BasisEval::new(germs, indices);
    let mut m = DMatrix::zeros(points.len(), indices.len());
    for (i, u) in points.iter().enumerate() {
        b.at(u, false);
        for (a, alpha) in indices.iter().enumerate() {
            m[(i, a)] = b.value(alpha);
        }
    }
    m
}

/// The chaos by projection on a quadrature grid: `c_a = sum_n w_n Y(u_n) psi_a(u_n)`, every
/// output at once (`values` is `[node][output]`).
pub fn project(
    germs: &[Germ],
    indices: &[Vec<u32>],
    grid: &quadrature::Grid,
    values: &DMatrix<f64>,
) -> Chaos {
    let mut psi = basis_matrix(germs, indices, &grid.nodes);
    for (mut row, w) in psi.row_iter_mut().zip(&grid.weights) {
        row *= *w;
    }
    Chaos {
        germs: germs.to_vec(),
        indices: indices.to_vec(),
        coef: psi.tr_mul(values),
    }
}

/// Why a regression could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer equations than terms.
    #[error("{rows} equations ({points} points) for {terms} chaos terms: give at least {terms} equations (more points, a lower degree, or gradients)")]
    TooFewRows {
        /// Equations.
        rows: usize,
        /// Design points.
        points: usize,
        /// Chaos terms.
        terms: usize,
    },
    /// A tensor design with too many nodes.
    #[error("the tensor design needs {nodes} nodes ({counts:?} per random parameter, at most {max} in all): the response needs many nodes along several inputs; use Monte Carlo, or fewer random parameters", max = super::MAX_TERMS)]
    TooLarge {
        /// The nodes per input.
        counts: Vec<usize>,
        /// Their product.
        nodes: usize,
    },
    /// The design does not determine the coefficients.
    #[error("the design does not determine the {terms} chaos terms (its least-squares matrix is singular: the points are too few or too alike)")]
    Singular {
        /// Chaos terms.
        terms: usize,
    },
}

/// A least-squares fit: the chaos and its leave-one-out error.
#[derive(Clone, Debug, PartialEq)]
pub struct Regression {
    /// The chaos.
    pub chaos: Chaos,
    /// The leave-one-point-out error of the values, `sum_t sum_i e_it^2 / sum_t sum_i (y_it -
    /// mean_t)^2`, from the hat matrix in closed form (with gradients, the point's whole block
    /// of rows is left out). `f64::INFINITY` where a point is alone in determining a term.
    pub loo_error: f64,
    /// The same at every output alone, `sum_i e_it^2 / sum_i (y_it - mean_t)^2` (0 where the
    /// values do not vary; `f64::INFINITY` as above).
    pub loo_by_output: Vec<f64>,
}

/// The chaos by least squares on `points` with `values` (`[point][output]`) and, for a
/// gradient-enhanced regression, `gradients[point]` (`[input][output]`, the derivatives by the
/// germs `u`): one row per value and one per derivative of the basis (Householder QR).
pub fn regress(
    germs: &[Germ],
    indices: &[Vec<u32>],
    points: &[Vec<f64>],
    values: &DMatrix<f64>,
    gradients: Option<&[DMatrix<f64>]>,
) -> Result<Regression, FitError> {
    let d = germs.len();
    let p = indices.len();
    let n = points.len();
    let per = if gradients.is_some() { 1 + d } else { 1 };
    let rows = n * per;
    if rows < p {
        return Err(FitError::TooFewRows {
            rows,
            points: n,
            terms: p,
        });
    }
    let nt = values.ncols();
    let mut a = DMatrix::zeros(rows, p);
    let mut b = DMatrix::zeros(rows, nt);
    let mut basis = BasisEval::new(germs, indices);
    for (i, u) in points.iter().enumerate() {
        basis.at(u, gradients.is_some());
        let r0 = i * per;
        for (k, alpha) in indices.iter().enumerate() {
            a[(r0, k)] = basis.value(alpha);
        }
        b.row_mut(r0).copy_from(&values.row(i));
        if let Some(g) = gradients {
            for j in 0..d {
                for (k, alpha) in indices.iter().enumerate() {
                    a[(r0 + 1 + j, k)] = basis.derivative(alpha, j);
                }
                b.row_mut(r0 + 1 + j).copy_from(&g[i].row(j));
            }
        }
    }
    let qr = a.clone().qr();
    let r = qr.r();
    let diag_max = r.diagonal().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if r.diagonal()
        .iter()
        .any(|v| v.is_nan() || v.abs() <= 1e-10 * diag_max)
    {
        return Err(FitError::Singular { terms: p });
    }
    let q = qr.q();
    let qtb = q.tr_mul(&b);
    let coef = r
        .solve_upper_triangular(&qtb)
        .ok_or(FitError::Singular { terms: p })?;
    let resid = &b - &a * &coef;
    // leave one point out: e_i = (I - H_ii)^-1 r_i, H_ii = Q_i Q_i' over the point's rows
    let mut num = 0.0;
    let mut num_t = vec![0.0; nt];
    let mut singular = false;
    for i in 0..n {
        let qi = q.rows(i * per, per);
        let m = DMatrix::identity(per, per) - qi * qi.transpose();
        let ri = resid.rows(i * per, per);
        match m.lu().solve(&ri.into_owned()) {
            Some(e) if e.iter().all(|v| v.is_finite()) => {
                num += e.row(0).iter().map(|v| v * v).sum::<f64>();
                for (n, v) in num_t.iter_mut().zip(e.row(0).iter()) {
                    *n += v * v;
                }
            }
            _ => singular = true,
        }
    }
    let mut den = 0.0;
    let mut den_t = vec![0.0; nt];
    for (t, d) in den_t.iter_mut().enumerate() {
        let col = values.column(t);
        let mean = col.mean();
        *d = col.iter().map(|y| (y - mean).powi(2)).sum::<f64>();
        den += *d;
    }
    // a time with no spread (t = 0) against a floor of its largest over the outputs
    let floor = 1e-12 * den_t.iter().fold(0.0f64, |m, d| m.max(*d));
    let loo_by_output = num_t
        .iter()
        .zip(&den_t)
        .map(|(n, d)| {
            if singular {
                f64::INFINITY
            } else if *d > floor {
                n / d
            } else {
                0.0
            }
        })
        .collect();
    let loo_error = if singular {
        f64::INFINITY
    } else if den > 0.0 {
        num / den
    } else {
        0.0
    };
    Ok(Regression {
        chaos: Chaos {
            germs: germs.to_vec(),
            indices: indices.to_vec(),
            coef,
        },
        loo_error,
        loo_by_output,
    })
}
