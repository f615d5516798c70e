//! An affine map `y = offset + matrix s` of a string, evaluated without allocating: the
//! form every quantity of an encoding takes (forces, unbalanced wrench, joint torques).

use nalgebra::{DMatrix, DVector};

/// An affine map `y = offset + matrix s`, the matrix dense and row-major. The matrix
/// never changes once built (a new load moves only the offset), so clones share it: an
/// answer's scratch evaluator of a 256-contact grasp costs no 100 MB copy.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineMap {
    pub offset: Vec<f64>,
    pub matrix: std::sync::Arc<[f64]>,
    pub columns: usize,
}

impl AffineMap {
    pub(super) fn from_parts(offset: &DVector<f64>, matrix: &DMatrix<f64>) -> AffineMap {
        let mut entries = Vec::with_capacity(matrix.nrows() * matrix.ncols());
        for row in 0..matrix.nrows() {
            entries.extend(matrix.row(row).iter());
        }
        AffineMap {
            offset: offset.iter().copied().collect(),
            matrix: entries.into(),
            columns: matrix.ncols(),
        }
    }

    pub fn rows(&self) -> usize {
        self.offset.len()
    }

    #[inline]
    pub(super) fn apply(&self, string: &[f64], out: &mut [f64]) {
        if self.columns == 0 {
            out.copy_from_slice(&self.offset);
            return;
        }
        for ((value, offset), row) in out
            .iter_mut()
            .zip(&self.offset)
            .zip(self.matrix.chunks_exact(self.columns))
        {
            let mut sum = *offset;
            for (entry, coordinate) in row.iter().zip(string) {
                sum += entry * coordinate;
            }
            *value = sum;
        }
    }
}
