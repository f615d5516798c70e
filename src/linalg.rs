//! Small dense linear algebra on row-major slices: the Cholesky factorisation and its
//! solves, for the few-by-few systems of the dual's Newton steps (`dual`) and of the
//! structured interior-point solver's eliminated KKT blocks (`exact::structured`).
//!
//! A factor keeps on its diagonal either the square roots of the pivots, divided by in
//! the solves ([`Divided`]), or their reciprocals, multiplied by ([`Reciprocal`]): the
//! two round differently, and each caller keeps the one its answers were measured with
//! (multiplying moved the Newton steps' end on a nearly flat dual from 2.0e-10 of
//! Clarabel's forces to 2.7e-9, `examples/force_agreement.rs`; the interior-point
//! solver's blocks were written with reciprocals, Clarabel's way).

/// What a Cholesky factor keeps on its diagonal, and how the solves use it.
pub trait Diagonal {
    /// The diagonal entry kept for the square root `root` of a pivot.
    fn keep(root: f64) -> f64;
    /// `value` divided by the root whose kept entry is `kept`.
    fn divide(value: f64, kept: f64) -> f64;
}

/// The diagonal keeps the pivots' square roots; the solves divide by them.
pub enum Divided {}

/// The diagonal keeps the reciprocals of the pivots' square roots; the solves multiply.
pub enum Reciprocal {}

impl Diagonal for Divided {
    #[inline(always)]
    fn keep(root: f64) -> f64 {
        root
    }
    #[inline(always)]
    fn divide(value: f64, kept: f64) -> f64 {
        value / kept
    }
}

impl Diagonal for Reciprocal {
    #[inline(always)]
    fn keep(root: f64) -> f64 {
        1.0 / root
    }
    #[inline(always)]
    fn divide(value: f64, kept: f64) -> f64 {
        value * kept
    }
}

/// The Cholesky factor `A = L L^T` in place of the leading `size x size` of a symmetric
/// positive definite row-major matrix of row stride `stride` (its lower part is read
/// and overwritten); false unless every pivot is positive and finite.
#[inline(always)]
pub fn cholesky<D: Diagonal>(a: &mut [f64], stride: usize, size: usize) -> bool {
    for j in 0..size {
        let mut pivot = a[stride * j + j];
        for k in 0..j {
            pivot -= a[stride * j + k] * a[stride * j + k];
        }
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let kept = D::keep(pivot.sqrt());
        a[stride * j + j] = kept;
        for i in j + 1..size {
            let mut value = a[stride * i + j];
            for k in 0..j {
                value -= a[stride * i + k] * a[stride * j + k];
            }
            a[stride * i + j] = D::divide(value, kept);
        }
    }
    true
}

/// Solves `L L^T x = b` in place, `L` from [`cholesky`] with the same [`Diagonal`].
#[inline(always)]
pub fn cholesky_substitute<D: Diagonal>(l: &[f64], stride: usize, size: usize, b: &mut [f64]) {
    for i in 0..size {
        let mut value = b[i];
        for k in 0..i {
            value -= l[stride * i + k] * b[k];
        }
        b[i] = D::divide(value, l[stride * i + i]);
    }
    for i in (0..size).rev() {
        let mut value = b[i];
        for k in i + 1..size {
            value -= l[stride * k + i] * b[k];
        }
        b[i] = D::divide(value, l[stride * i + i]);
    }
}

/// Solves `A x = b` in place for a symmetric positive definite `A` (its lower part,
/// row-major `size x size`, overwritten by its factor); false unless every pivot is
/// positive and finite and so is the solution.
pub fn cholesky_solve<D: Diagonal>(a: &mut [f64], size: usize, b: &mut [f64]) -> bool {
    if !cholesky::<D>(a, size, size) {
        return false;
    }
    cholesky_substitute::<D>(a, size, size, b);
    b.iter().all(|value| value.is_finite())
}

/// The pseudo-inverse of a symmetric positive semidefinite matrix (a grasp's Gram
/// matrix `G G^T`): its eigenvalues below `rank_tolerance` of the largest counted zero,
/// so a grasp that spans fewer than six wrench directions still has one.
pub fn symmetric_pseudo_inverse(
    matrix: nalgebra::DMatrix<f64>,
    rank_tolerance: f64,
) -> nalgebra::DMatrix<f64> {
    let size = matrix.nrows();
    let eigen = nalgebra::SymmetricEigen::new(matrix);
    let largest = eigen.eigenvalues.amax();
    let mut inverse = nalgebra::DMatrix::zeros(size, size);
    for index in 0..size {
        let value = eigen.eigenvalues[index];
        if value > rank_tolerance * largest.max(f64::MIN_POSITIVE) {
            let vector = eigen.eigenvectors.column(index);
            inverse += vector * vector.transpose() / value;
        }
    }
    inverse
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both diagonals solve a well-conditioned system to round-off, inside a larger
    /// strided matrix; an indefinite matrix is refused.
    #[test]
    fn both_diagonals_solve_a_positive_definite_system() {
        // A = M M^T + I, M seeded, in the top-left 4 x 4 of a 4-wide... 6-wide stride.
        let size = 4;
        let stride = 6;
        let m: Vec<f64> = (0..16)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) / 7.0)
            .collect();
        let mut a = vec![0.0; stride * stride];
        for i in 0..size {
            for j in 0..size {
                let dot: f64 = (0..size).map(|k| m[4 * i + k] * m[4 * j + k]).sum();
                a[stride * i + j] = dot + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0];
        let b: Vec<f64> = (0..size)
            .map(|i| (0..size).map(|j| a[stride * i + j] * x[j]).sum())
            .collect();
        let mut divided = a.clone();
        let mut solution = b.clone();
        assert!(cholesky::<Divided>(&mut divided, stride, size));
        cholesky_substitute::<Divided>(&divided, stride, size, &mut solution);
        let mut reciprocal = a.clone();
        let mut other = b.clone();
        assert!(cholesky::<Reciprocal>(&mut reciprocal, stride, size));
        cholesky_substitute::<Reciprocal>(&reciprocal, stride, size, &mut other);
        for i in 0..size {
            assert!((solution[i] - x[i]).abs() <= 1e-12, "{solution:?}");
            assert!((other[i] - x[i]).abs() <= 1e-12, "{other:?}");
        }
        let mut indefinite = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_solve::<Divided>(
            &mut indefinite,
            2,
            &mut [1.0, 1.0]
        ));
    }
}
