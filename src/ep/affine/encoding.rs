//! How the encodings are built from the grasp: the scaled grasp matrix and torque rows,
//! and the load-independent maps of the null-space and the paper's normal-force
//! encodings (`f = b(w) + D s`).
//!
//! Everything comes from the 6 x 6 Gram matrix `A A^T` of a 6-row matrix `A` (the grasp
//! matrix, or its tangential columns): its eigenvectors `u_i` with eigenvalues `s_i^2`
//! give the range `v_i = A^T u_i / s_i`, the pseudo-inverse `A^+ = A^T U S^-2 U^T` and,
//! by a Householder QR of the range, an orthonormal basis of the null space as the rest
//! of `Q`. That is `O(m)` for the Gram matrix and `O(m^2)` for the basis, where an
//! eigendecomposition of the `m x m` matrix `A^T A` costs `O(m^3)`: 1-2 s at 256 contacts
//! (m = 768), against milliseconds.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::laws::{Law, Laws};
use crate::grasp::{TorqueRow, contact_frame, framed_grasp_matrix, unit_torque_rows};
use crate::model::Problem;
use crate::scale::Frame;

/// Relative size below which an eigenvalue of `A A^T` (a squared singular value of `A`)
/// counts as zero: the matrix is rank-deficient along its eigenvector. A singular value
/// below 1e-5 of the largest is dropped, as before this module used `A A^T`.
const RANK_TOLERANCE: f64 = 1e-10;

/// The 6 x m grasp matrix of the stacked scaled local forces in `frame`'s units: for
/// point contacts the library's framed matrix itself; otherwise contact by contact, a
/// point contact's three columns as there, a soft finger's torsion column `(0; n)` (the
/// moment `tau_n n` over `F L` is `n s`) after them, and a frictionless contact's normal
/// column alone.
pub(super) fn scaled_grasp_matrix(problem: &Problem, frame: &Frame, laws: &Laws) -> DMatrix<f64> {
    if laws.all_point() {
        return framed_grasp_matrix(problem, frame);
    }
    let mut matrix = DMatrix::zeros(6, laws.components());
    for ((contact, law), &at) in problem.contacts().iter().zip(&laws.laws).zip(&laws.offsets) {
        let axes = contact_frame(contact);
        let moment_arm = frame.arm(&contact.position()).cross_matrix() * axes;
        let translational = law.dimension().min(3);
        matrix
            .view_mut((0, at), (3, translational))
            .copy_from(&axes.columns(0, translational));
        matrix
            .view_mut((3, at), (3, translational))
            .copy_from(&moment_arm.columns(0, translational));
        if let Law::Soft { .. } = law {
            matrix
                .view_mut((3, at + 3), (3, 1))
                .copy_from(&contact.normal());
        }
    }
    matrix
}

/// The range of a 6-row matrix `A`: the `r` orthonormal directions `u_i` of its rows'
/// span with `s_i^2 > RANK_TOLERANCE * s_max^2`, and those `s_i^2`.
struct Range {
    directions: Vec<DVector<f64>>,
    squares: Vec<f64>,
}

impl Range {
    fn of(matrix: &DMatrix<f64>) -> Range {
        let gram = matrix * matrix.transpose();
        let eigen = SymmetricEigen::new(gram);
        let largest = eigen.eigenvalues.amax();
        let threshold = RANK_TOLERANCE * largest.max(f64::MIN_POSITIVE);
        let mut directions = Vec::new();
        let mut squares = Vec::new();
        for index in 0..eigen.eigenvalues.len() {
            let square = eigen.eigenvalues[index];
            if square > threshold {
                directions.push(eigen.eigenvectors.column(index).into_owned());
                squares.push(square);
            }
        }
        Range {
            directions,
            squares,
        }
    }

    /// `A^+ = A^T U S^-2 U^T` (m x 6).
    fn pseudo_inverse(&self, matrix: &DMatrix<f64>) -> DMatrix<f64> {
        let mut inverse_gram = DMatrix::zeros(matrix.nrows(), matrix.nrows());
        for (direction, square) in self.directions.iter().zip(&self.squares) {
            inverse_gram += direction * direction.transpose() / *square;
        }
        matrix.transpose() * inverse_gram
    }

    /// An orthonormal basis of the null space of `A` (m x (m - r)): the last `m - r`
    /// columns of the full `Q` of a Householder QR of the range `V = A^T U S^-1`.
    fn null_space(&self, matrix: &DMatrix<f64>) -> DMatrix<f64> {
        let columns = matrix.ncols();
        let rank = self.directions.len().min(columns);
        if rank == 0 {
            return DMatrix::identity(columns, columns);
        }
        let mut range = DMatrix::zeros(columns, rank);
        for (index, (direction, square)) in self
            .directions
            .iter()
            .zip(&self.squares)
            .take(rank)
            .enumerate()
        {
            range.set_column(index, &(matrix.transpose() * direction / square.sqrt()));
        }
        let qr = range.qr();
        // Q^T = Q^T I, row by row; the null space is spanned by Q's columns past the rank.
        let mut transposed = DMatrix::identity(columns, columns);
        qr.q_tr_mul(&mut transposed);
        transposed.rows(rank, columns - rank).transpose()
    }
}

/// `f = G^+ w + N z`: `N` an orthonormal basis of the null space of `G`, and the
/// least-norm balancing forces `G^+ w`. A rank-deficient `G` just has a larger null
/// space, and a load outside its range leaves the constant unbalanced wrench that eq.
/// 9's `k2` term then carries. Returns `(N, G^+)`.
pub(super) fn null_space_encoding(grasp: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let range = Range::of(grasp);
    (range.null_space(grasp), range.pseudo_inverse(grasp))
}

/// The paper's encoding: the string is the normal forces. The paper does not say how the
/// tangential forces follow from them; we take the least-norm tangential forces that
/// balance the load for those normals, `t = G_t^+ (w - G_n r_n)`, which is affine in the
/// string. Whatever `G_t` cannot balance is left to eq. 9's `k2` term.
/// A soft finger's torsion counts with its tangential forces: both follow from the normal
/// forces as the least-norm ones (under the Euclidean norm of the scaled components,
/// which is the objective `total`'s); a frictionless contact has none.
/// Returns `(D, map from w to b)`.
pub(super) fn normal_encoding(grasp: &DMatrix<f64>, laws: &Laws) -> (DMatrix<f64>, DMatrix<f64>) {
    let contacts = laws.laws.len();
    let components = laws.components();
    // The stacked components other than the normal forces, in order.
    let tangential: Vec<usize> = (0..contacts)
        .flat_map(|contact| laws.offsets[contact] + 1..laws.offsets[contact + 1])
        .collect();
    let normal_columns = DMatrix::from_fn(6, contacts, |row, contact| {
        grasp[(row, laws.offsets[contact])]
    });
    let tangential_columns = DMatrix::from_fn(6, tangential.len(), |row, column| {
        grasp[(row, tangential[column])]
    });
    let tangential_inverse = Range::of(&tangential_columns).pseudo_inverse(&tangential_columns);
    let tangent_of_normals = -(&tangential_inverse * &normal_columns);
    let mut direction = DMatrix::zeros(components, contacts);
    let mut offset_of_wrench = DMatrix::zeros(components, 6);
    for contact in 0..contacts {
        direction[(laws.offsets[contact], contact)] = 1.0;
    }
    for (index, &component) in tangential.iter().enumerate() {
        for column in 0..contacts {
            direction[(component, column)] = tangent_of_normals[(index, column)];
        }
        for row in 0..6 {
            offset_of_wrench[(component, row)] = tangential_inverse[(index, row)];
        }
    }
    (direction, offset_of_wrench)
}

/// The torque rows, each of unit length over its contact's local force, and their bounds
/// divided by that length (still in the client's force units). Kept sparse: a row
/// touches only its own contact's three forces, so a torque costs 3 flops to evaluate
/// from the forces where a dense row over the string would cost the string's length
/// (256 contacts of 32 joints: 8192 rows of 762).
///
/// After them, each `max_normal_force` as the row `(1, 0, 0)` with the bounds
/// `[0, max_normal_force]` (the lower one repeats the cone's `r_n >= 0`): a bound on the
/// normal force is a linear limit on the contact's force like a joint's, so every
/// encoding (the penalties, the pull inside, the dual's support function of the box)
/// handles it as one.
pub(super) fn scaled_torque_rows(problem: &Problem) -> Vec<TorqueRow> {
    let mut rows = unit_torque_rows(problem);
    for (index, contact) in problem.contacts().iter().enumerate() {
        if let Some(limit) = contact.max_normal_force() {
            rows.push(TorqueRow {
                contact: index,
                row: [1.0, 0.0, 0.0],
                lower: 0.0,
                upper: limit,
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 x 3n matrix of rank `rank` (at most): a 6 x rank mix of rank x 3n rows, both
    /// drawn from a seeded generator.
    fn matrix(contacts: usize, rank: usize) -> DMatrix<f64> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64((contacts * 10 + rank) as u64);
        let base = DMatrix::from_fn(rank, 3 * contacts, |_, _| rng.random_range(-1.0..1.0));
        let mix = DMatrix::from_fn(6, rank, |_, _| rng.random_range(-1.0..1.0));
        mix * base
    }

    #[test]
    fn the_null_space_basis_is_orthonormal_and_annihilated() {
        for (contacts, rank) in [(2, 6), (4, 6), (8, 6), (3, 4), (1, 3)] {
            let grasp = matrix(contacts, rank);
            let (basis, inverse) = null_space_encoding(&grasp);
            let columns = 3 * contacts;
            assert_eq!(
                basis.ncols(),
                columns - rank.min(columns),
                "{contacts}, {rank}"
            );
            let identity = basis.transpose() * &basis;
            assert!((identity - DMatrix::identity(basis.ncols(), basis.ncols())).amax() < 1e-12);
            assert!((&grasp * &basis).amax() < 1e-12 * grasp.amax());
            // G G^+ G = G: the pseudo-inverse balances every wrench in G's range.
            assert!((&grasp * &inverse * &grasp - &grasp).amax() < 1e-10 * grasp.amax());
        }
    }
}
