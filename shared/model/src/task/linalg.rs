//! Dense linear algebra that allocates nothing: a Cholesky factorisation in place and its solves,
//! for the per-tick controllers and the chain plant. nalgebra's `Cholesky` takes its matrix by
//! value and drops it when the matrix is not positive definite, which a per-tick path that must
//! survive that case (the estimates' guard, docs/model.md §9.4) cannot afford.

use nalgebra::DMatrix;

/// Factors the symmetric matrix `a` (its lower triangle is read) in place into `L` with
/// `A = L Lᵀ`, `L` in the lower triangle; the strict upper triangle is left as it was. Returns
/// `false`, with `a` partly overwritten, unless every pivot is finite and above `1e-12` of its
/// diagonal entry: a matrix that fails is not positive definite, or so nearly singular that its
/// inverse would not be worth using.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    for j in 0..n {
        let diagonal = a[(j, j)];
        let mut d = diagonal;
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d.is_finite() && d > 1e-12 * diagonal.abs() && d > 0.0) {
            return false;
        }
        let l = d.sqrt();
        a[(j, j)] = l;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / l;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`), with `l` from `cholesky_in_place`.
pub fn cholesky_solve(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    debug_assert_eq!(b.len(), n);
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Solves `L Lᵀ X = B` in place for every column of `b` (column-major, `n` rows).
pub fn cholesky_solve_columns(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    let n = l.nrows();
    debug_assert_eq!(b.nrows(), n);
    for column in b.as_mut_slice().chunks_exact_mut(n) {
        cholesky_solve(l, column);
    }
}

/// `out = L Lᵀ x`: the factored matrix times `x`, from its factor alone.
pub fn cholesky_mul(l: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let n = l.nrows();
    debug_assert!(x.len() == n && out.len() == n);
    // y = Lᵀ x into out (upper-triangular product, row by row from the top keeps x intact).
    for i in 0..n {
        let mut s = 0.0;
        for k in i..n {
            s += l[(k, i)] * x[k];
        }
        out[i] = s;
    }
    // out = L y, from the bottom so that each entry reads only y's not yet overwritten.
    for i in (0..n).rev() {
        let mut s = 0.0;
        for k in 0..=i {
            s += l[(i, k)] * out[k];
        }
        out[i] = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn spd(n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + 0.1 * j as f64
        });
        &a * a.transpose() + DMatrix::identity(n, n)
    }

    #[test]
    fn factor_solve_and_multiply_agree_with_the_matrix() {
        for n in 1..8 {
            let a = spd(n);
            let mut l = a.clone();
            assert!(cholesky_in_place(&mut l));
            let b = DVector::from_fn(n, |i, _| i as f64 - 1.5);
            let mut x = b.clone();
            cholesky_solve(&l, x.as_mut_slice());
            assert!((&a * &x - &b).amax() < 1e-10);
            let mut back = DVector::zeros(n);
            cholesky_mul(&l, x.as_slice(), back.as_mut_slice());
            assert!((back - &b).amax() < 1e-10);
            let mut cols = DMatrix::from_fn(n, 3, |i, j| (i + j) as f64);
            let want = cols.clone();
            cholesky_solve_columns(&l, &mut cols);
            assert!((&a * cols - want).amax() < 1e-10);
        }
    }

    #[test]
    fn an_indefinite_or_singular_matrix_fails() {
        let mut indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(!cholesky_in_place(&mut indefinite));
        let mut singular = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert!(!cholesky_in_place(&mut singular));
        let mut nan = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(!cholesky_in_place(&mut nan));
    }
}
