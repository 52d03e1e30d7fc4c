//! Small dense LU factorisations with partial pivoting, in place on row-major slices, and
//! solves of many right-hand sides at once (`b[row * stride + col]`, columns `lo..hi`): the
//! per-step systems of the structured solve are a few rows each, so no allocation and no
//! library call per step.

/// The row of the largest `|a[r][i]|` for `r >= i` (partial pivoting), `None` if it is NaN or
/// not above `tiny` (singular to working precision).
#[inline(always)]
fn pivot(a: &[f64], n: usize, i: usize, tiny: f64) -> Option<usize> {
    let mut p = i;
    let mut best = a[i * n + i].abs();
    for r in i + 1..n {
        let v = a[r * n + i].abs();
        if v > best {
            best = v;
            p = r;
        }
    }
    (!best.is_nan() && best > tiny).then_some(p)
}

/// Factors the row-major `n x n` matrix `a` in place into `P A = L U` (unit lower `L` below the
/// diagonal, `U` on and above it), `piv[i]` the row swapped with row `i` at step `i`. Returns
/// `false` if a pivot is zero or below `1e-13` times the largest entry of `A` (singular to
/// working precision).
pub(super) fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    let a = &mut a[..n * n];
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tiny = 1e-13 * scale;
    for i in 0..n {
        let Some(p) = pivot(a, n, i, tiny) else {
            return false;
        };
        piv[i] = p;
        if p != i {
            let (upper, lower) = a.split_at_mut(p * n);
            upper[i * n..(i + 1) * n].swap_with_slice(&mut lower[..n]);
        }
        // eliminate below the pivot: row slices, so the inner loop has no bounds checks
        let (upper, lower) = a.split_at_mut((i + 1) * n);
        let pivot = &upper[i * n + i..(i + 1) * n];
        let inv = 1.0 / pivot[0];
        for row in lower.chunks_exact_mut(n) {
            let l = row[i] * inv;
            row[i] = l;
            if l != 0.0 {
                for (x, &u) in row[i + 1..].iter_mut().zip(&pivot[1..]) {
                    *x -= l * u;
                }
            }
        }
    }
    true
}

/// Solves `A x = b` for one right-hand side `b` (overwritten by `x`) by Gaussian elimination
/// with the partial pivoting of [`lu_factor`] (`a` destroyed, `false` where [`lu_factor`]
/// would return it): the factorisation and the solve in one pass, each elimination a scalar
/// loop (the rows' remainders are a few entries, shifting by one every step, where vector
/// loads of the previous step's vector stores would stall).
///
/// The common sizes (2 to 4: the quarter car's system is 4, 2 while the wheel is off the
/// span) get copies with `n` a constant, so that the loops unroll: the same operations.
pub(super) fn gauss_solve(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    match n {
        2 => gauss_solve_sized(a, 2, b),
        3 => gauss_solve_sized(a, 3, b),
        4 => gauss_solve_sized(a, 4, b),
        n => gauss_solve_sized(a, n, b),
    }
}

/// [`gauss_solve`], inlined into each call with a constant `n` for the common sizes.
#[inline(always)]
pub(super) fn gauss_solve_sized(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    let a = &mut a[..n * n];
    let b = &mut b[..n];
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tiny = 1e-13 * scale;
    for i in 0..n {
        let Some(p) = pivot(a, n, i, tiny) else {
            return false;
        };
        if p != i {
            for c in i..n {
                a.swap(i * n + c, p * n + c);
            }
            b.swap(i, p);
        }
        let inv = 1.0 / a[i * n + i];
        for r in i + 1..n {
            let l = a[r * n + i] * inv;
            if l != 0.0 {
                for c in i + 1..n {
                    a[r * n + c] -= l * a[i * n + c];
                }
                b[r] -= l * b[i];
            }
        }
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for q in i + 1..n {
            v -= a[i * n + q] * b[q];
        }
        b[i] = v / a[i * n + i];
    }
    true
}

/// [`gauss_solve_sized`] for a constant `N`, in arrays on the stack (no bounds to check, the
/// rows swapped whole): the same operations in the same order, so the same bits; `a` (row
/// major, `N x N`) is read, not destroyed.
#[inline(always)]
pub(super) fn gauss_solve_fixed<const N: usize>(a: &[f64], b: &mut [f64]) -> bool {
    let tiny = 1e-13 * max_abs(0.0, &a[..N * N]);
    gauss_solve_fixed_from::<N, 0>(a, b, tiny)
}

/// The largest of `start` and the magnitudes of `a`, as [`gauss_solve_sized`]' `f64::max`
/// fold computes it from `start = 0` (the plain comparison gives the same: the accumulator is
/// never NaN, a NaN entry is passed over by both; the maximum is exact, so any split of the
/// entries gives it too).
#[inline(always)]
pub(super) fn max_abs(start: f64, a: &[f64]) -> f64 {
    let mut scale = start;
    for x in a {
        let x = x.abs();
        if x > scale {
            scale = x;
        }
    }
    scale
}

/// [`gauss_solve_fixed`] from elimination step `FROM` on (the steps before it done by the
/// caller: their pivots found, rows swapped and eliminated, `b` updated), with the threshold
/// `tiny` of the matrix's entries before the first step (`FROM` a constant too, so that the
/// loops unroll).
#[inline(always)]
pub(super) fn gauss_solve_fixed_from<const N: usize, const FROM: usize>(
    a: &[f64],
    b: &mut [f64],
    tiny: f64,
) -> bool {
    let mut m = [[0.0f64; N]; N];
    for (row, src) in m.iter_mut().zip(a.chunks_exact(N)) {
        row.copy_from_slice(src);
    }
    let b = &mut b[..N];
    let mut v = [0.0f64; N];
    v.copy_from_slice(b);
    for i in FROM..N {
        // the pivot of `pivot`
        let mut p = i;
        let mut best = m[i][i].abs();
        for (r, row) in m.iter().enumerate().skip(i + 1) {
            let x = row[i].abs();
            if x > best {
                best = x;
                p = r;
            }
        }
        if best.is_nan() || best <= tiny {
            return false;
        }
        if p != i {
            m.swap(i, p);
            v.swap(i, p);
        }
        let (upper, lower) = m.split_at_mut(i + 1);
        let piv = &upper[i];
        let inv = 1.0 / piv[i];
        for (r, row) in lower.iter_mut().enumerate() {
            let l = row[i] * inv;
            if l != 0.0 {
                for c in i + 1..N {
                    row[c] -= l * piv[c];
                }
                v[i + 1 + r] -= l * v[i];
            }
        }
    }
    for i in (0..N).rev() {
        let mut x = v[i];
        for q in i + 1..N {
            x -= m[i][q] * v[q];
        }
        v[i] = x / m[i][i];
    }
    b.copy_from_slice(&v);
    true
}

/// Solves `A X = B` in place for the columns `lo..hi` of `b` (`b[row * stride + col]`), given
/// the factors of [`lu_factor`].
pub(super) fn lu_solve(
    a: &[f64],
    n: usize,
    piv: &[usize],
    b: &mut [f64],
    stride: usize,
    (lo, hi): (usize, usize),
) {
    if hi == lo + 1 {
        return lu_solve_one(a, n, piv, b, stride, lo);
    }
    for (i, &p) in piv[..n].iter().enumerate() {
        if p != i {
            for c in lo..hi {
                b.swap(i * stride + c, p * stride + c);
            }
        }
    }
    // forward: L y = P b
    for i in 1..n {
        let (done, rest) = b.split_at_mut(i * stride);
        let row = &mut rest[lo..hi];
        for q in 0..i {
            let l = a[i * n + q];
            if l != 0.0 {
                let src = &done[q * stride + lo..q * stride + hi];
                row.iter_mut().zip(src).for_each(|(y, s)| *y -= l * s);
            }
        }
    }
    // backward: U x = y
    for i in (0..n).rev() {
        let (head, rest) = b.split_at_mut((i + 1) * stride);
        let row = &mut head[i * stride + lo..i * stride + hi];
        for q in i + 1..n {
            let u = a[i * n + q];
            if u != 0.0 {
                let src = &rest[(q - i - 1) * stride + lo..(q - i - 1) * stride + hi];
                row.iter_mut().zip(src).for_each(|(y, s)| *y -= u * s);
            }
        }
        let inv = 1.0 / a[i * n + i];
        row.iter_mut().for_each(|y| *y *= inv);
    }
}

/// [`lu_solve`] for the one column `col`.
fn lu_solve_one(a: &[f64], n: usize, piv: &[usize], b: &mut [f64], stride: usize, col: usize) {
    let at = |i: usize| i * stride + col;
    for (i, &p) in piv[..n].iter().enumerate() {
        if p != i {
            b.swap(at(i), at(p));
        }
    }
    for i in 1..n {
        let mut v = b[at(i)];
        for q in 0..i {
            v -= a[i * n + q] * b[at(q)];
        }
        b[at(i)] = v;
    }
    for i in (0..n).rev() {
        let mut v = b[at(i)];
        for q in i + 1..n {
            v -= a[i * n + q] * b[at(q)];
        }
        b[at(i)] = v / a[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_pivoting_system_for_several_columns() {
        // a zero leading entry forces a row swap
        let m = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 4.0];
        let mut a = m;
        let mut piv = [0; 3];
        assert!(lu_factor(&mut a, 3, &mut piv));
        // two right-hand sides in columns 1..3 of a 4-wide buffer
        let x = [[1.0, -2.0], [0.5, 3.0], [-1.0, 0.25]];
        let mut b = [0.0; 12];
        for r in 0..3 {
            for c in 0..2 {
                b[r * 4 + 1 + c] = (0..3).map(|q| m[r * 3 + q] * x[q][c]).sum();
            }
        }
        b[0] = 7.0;
        lu_solve(&a, 3, &piv, &mut b, 4, (1, 3));
        for r in 0..3 {
            for c in 0..2 {
                assert!((b[r * 4 + 1 + c] - x[r][c]).abs() < 1e-14, "{r} {c}");
            }
        }
        // the column outside the range is untouched, row swaps included
        assert_eq!(b[0], 7.0);
        assert_eq!(b[4], 0.0);
    }

    #[test]
    fn gauss_solve_solves_a_pivoting_system_and_reports_a_singular_one() {
        // a zero leading entry forces a row swap
        let m = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 4.0];
        let x = [1.5, -2.0, 0.25];
        let mut b: Vec<f64> = (0..3)
            .map(|r| (0..3).map(|q| m[r * 3 + q] * x[q]).sum())
            .collect();
        let mut a = m;
        assert!(gauss_solve(&mut a, 3, &mut b));
        for r in 0..3 {
            assert!((b[r] - x[r]).abs() < 1e-14, "{r}: {}", b[r]);
        }
        let mut sing = [1.0, 2.0, 2.0, 4.0];
        assert!(!gauss_solve(&mut sing, 2, &mut [1.0, 1.0]));
    }

    #[test]
    fn the_fixed_size_solve_is_the_sized_one_bit_for_bit() {
        // pseudo-random systems of every fixed size, some with a zero or a NaN entry (pivoting,
        // zero multipliers, singular), against `gauss_solve_sized`: the same success and bits
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        fn check<const N: usize>(a: &[f64], b: &[f64]) -> bool {
            let (mut a1, mut b1) = (a.to_vec(), b.to_vec());
            let ok1 = gauss_solve_sized(&mut a1, N, &mut b1);
            let mut b2 = b.to_vec();
            let ok2 = gauss_solve_fixed::<N>(a, &mut b2);
            assert_eq!(ok1, ok2, "{a:?}");
            if ok1 {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&b1), bits(&b2), "{a:?}");
            }
            ok1
        }
        let (mut solved, mut refused) = (0, 0);
        for trial in 0..600 {
            let n = 2 + trial % 3;
            let mut a: Vec<f64> = (0..n * n).map(|_| next()).collect();
            let b: Vec<f64> = (0..n).map(|_| next()).collect();
            match trial % 5 {
                1 => a[0] = 0.0,
                2 => a[n] = 0.0,
                3 if trial % 25 == 3 => a[n + 1] = f64::NAN,
                4 if trial % 20 == 4 => {
                    // a singular one: two equal rows
                    let row: Vec<f64> = a[..n].to_vec();
                    a[n..2 * n].copy_from_slice(&row);
                }
                _ => {}
            }
            let ok = match n {
                2 => check::<2>(&a, &b),
                3 => check::<3>(&a, &b),
                _ => check::<4>(&a, &b),
            };
            if ok {
                solved += 1;
            } else {
                refused += 1;
            }
        }
        assert!(
            solved > 500 && refused > 5,
            "{solved} solved, {refused} refused"
        );
    }

    #[test]
    fn lu_reports_a_singular_matrix() {
        let mut a = [1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor(&mut a, 2, &mut [0; 2]));
        let mut nan = [f64::NAN, 0.0, 0.0, 1.0];
        assert!(!lu_factor(&mut nan, 2, &mut [0; 2]));
    }
}
