//! How the encodings are built from the grasp: the scaled grasp matrix and torque rows,
//! and the load-independent maps of the null-space and the paper's normal-force
//! encodings (`f = b(w) + D s`), from eigen-decompositions of `G^T G`.

use nalgebra::{DMatrix, SymmetricEigen};

use super::Units;
use crate::grasp::{grasp_matrix, unit_torque_rows};
use crate::model::Problem;

/// Relative size below which an eigenvalue of `G^T G` (a squared singular value of `G`)
/// counts as zero: the grasp matrix is rank-deficient along its eigenvector.
const RANK_TOLERANCE: f64 = 1e-20;

pub(super) fn scaled_grasp_matrix(problem: &Problem, units: Units) -> DMatrix<f64> {
    let mut grasp = grasp_matrix(problem);
    for row in 3..6 {
        for column in 0..grasp.ncols() {
            grasp[(row, column)] /= units.length;
        }
    }
    grasp
}

/// `f = G^+ w + N z`: `N` an orthonormal basis of the null space of `G`, from the
/// eigenvectors of `G^T G` with (relatively) zero eigenvalue; the least-norm balancing
/// forces `G^+ w` from the others. A rank-deficient `G` just has a larger null space, and
/// a load outside its range leaves the constant unbalanced wrench that eq. 9's `k2` term
/// then carries. Returns `(N, G^+)`.
pub(super) fn null_space_encoding(grasp: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let gram = grasp.transpose() * grasp;
    let eigen = SymmetricEigen::new(gram);
    let largest = eigen.eigenvalues.amax();
    let threshold = RANK_TOLERANCE.sqrt() * largest.max(f64::MIN_POSITIVE);
    let columns = grasp.ncols();
    let null: Vec<usize> = (0..columns)
        .filter(|&index| eigen.eigenvalues[index] <= threshold)
        .collect();
    let mut basis = DMatrix::zeros(columns, null.len());
    for (target, &index) in null.iter().enumerate() {
        basis.set_column(target, &eigen.eigenvectors.column(index));
    }
    // G^+ = V diag(1/lambda) V^T G^T over the range.
    let mut pseudo_inverse = DMatrix::zeros(columns, 6);
    for index in 0..columns {
        let lambda = eigen.eigenvalues[index];
        if lambda > threshold {
            let vector = eigen.eigenvectors.column(index);
            let row = (grasp * vector).transpose() / lambda;
            pseudo_inverse += vector * row;
        }
    }
    (basis, pseudo_inverse)
}

/// The paper's encoding: the string is the normal forces. The paper does not say how the
/// tangential forces follow from them; we take the least-norm tangential forces that
/// balance the load for those normals, `t = G_t^+ (w - G_n r_n)`, which is affine in the
/// string. Whatever `G_t` cannot balance is left to eq. 9's `k2` term.
/// Returns `(D, map from w to b)`.
pub(super) fn normal_encoding(grasp: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let contacts = grasp.ncols() / 3;
    let normal_columns = DMatrix::from_fn(6, contacts, |row, contact| grasp[(row, 3 * contact)]);
    let tangential_columns = DMatrix::from_fn(6, 2 * contacts, |row, column| {
        grasp[(row, 3 * (column / 2) + 1 + column % 2)]
    });
    let tangential_inverse = pseudo_inverse(&tangential_columns);
    let tangent_of_normals = -(&tangential_inverse * &normal_columns);
    let mut direction = DMatrix::zeros(3 * contacts, contacts);
    let mut offset_of_wrench = DMatrix::zeros(3 * contacts, 6);
    for contact in 0..contacts {
        direction[(3 * contact, contact)] = 1.0;
        for axis in 0..2 {
            for column in 0..contacts {
                direction[(3 * contact + 1 + axis, column)] =
                    tangent_of_normals[(2 * contact + axis, column)];
            }
            for row in 0..6 {
                offset_of_wrench[(3 * contact + 1 + axis, row)] =
                    tangential_inverse[(2 * contact + axis, row)];
            }
        }
    }
    (direction, offset_of_wrench)
}

/// The Moore-Penrose pseudo-inverse through the eigen-decomposition of `A^T A`, with the
/// same rank decision as the null-space basis.
fn pseudo_inverse(matrix: &DMatrix<f64>) -> DMatrix<f64> {
    let eigen = SymmetricEigen::new(matrix.transpose() * matrix);
    let largest = eigen.eigenvalues.amax();
    let threshold = RANK_TOLERANCE.sqrt() * largest.max(f64::MIN_POSITIVE);
    let mut inverse = DMatrix::zeros(matrix.ncols(), matrix.nrows());
    for index in 0..matrix.ncols() {
        let lambda = eigen.eigenvalues[index];
        if lambda > threshold {
            let vector = eigen.eigenvectors.column(index);
            let row = (matrix * vector).transpose() / lambda;
            inverse += vector * row;
        }
    }
    inverse
}

/// The torque rows over the 3n local forces, each of unit length, and their bounds
/// divided by that length (still in the client's force units).
pub(super) fn scaled_torque_rows(problem: &Problem) -> (DMatrix<f64>, Vec<(f64, f64)>) {
    let limits = unit_torque_rows(problem);
    let mut matrix = DMatrix::zeros(limits.len(), 3 * problem.contacts().len());
    for (row, limit) in limits.iter().enumerate() {
        for (axis, entry) in limit.row.iter().enumerate() {
            matrix[(row, 3 * limit.contact + axis)] = *entry;
        }
    }
    let bounds = limits
        .iter()
        .map(|limit| (limit.lower, limit.upper))
        .collect();
    (matrix, bounds)
}
