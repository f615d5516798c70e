//! The nonnegative orthant (torque limits, force limits, pyramid faces, `r_n >= 0`, the
//! margin's multiple): every row a cone of its own, `w = sqrt(s / z)` and
//! `lambda = sqrt(s z)` row by row (Clarabel's `nonnegativecone.rs`).

use super::cone::SymmetricCone;

#[derive(Debug, Clone, Default, PartialEq)]
pub(in crate::exact::structured) struct Nonnegative {
    w: Vec<f64>,
    lambda: Vec<f64>,
    /// `1 / (w^2 + eps)`, each row's share of the eliminated KKT system.
    inverse: Vec<f64>,
}

impl Nonnegative {
    pub(in crate::exact::structured) fn new(dim: usize) -> Nonnegative {
        Nonnegative {
            w: vec![0.0; dim],
            lambda: vec![0.0; dim],
            inverse: vec![0.0; dim],
        }
    }
}

impl SymmetricCone for Nonnegative {
    fn dim(&self) -> usize {
        self.w.len()
    }

    fn degree(&self) -> usize {
        self.w.len()
    }

    fn set_identity_scaling(&mut self) {
        self.w.fill(1.0);
    }

    fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        for row in 0..self.w.len() {
            self.lambda[row] = (s[row] * z[row]).sqrt();
            self.w[row] = (s[row] / z[row]).sqrt();
        }
        true
    }

    fn max_h_diagonal(&self) -> f64 {
        self.w.iter().fold(0.0_f64, |max, w| max.max(w * w))
    }

    fn mul_h(&self, x: &[f64], y: &mut [f64]) {
        for row in 0..self.w.len() {
            y[row] = self.w[row] * self.w[row] * x[row];
        }
    }

    fn affine_ds(&self, ds: &mut [f64]) {
        for row in 0..self.w.len() {
            ds[row] = self.lambda[row] * self.lambda[row];
        }
    }

    fn combined_ds_shift(
        &self,
        shift: &mut [f64],
        step_z: &mut [f64],
        step_s: &mut [f64],
        sigma_mu: f64,
    ) {
        for row in 0..self.w.len() {
            step_z[row] *= self.w[row];
            step_s[row] /= self.w[row];
            shift[row] = step_s[row] * step_z[row] - sigma_mu;
        }
    }

    fn ds_offset(&self, out: &mut [f64], ds: &[f64], z: &[f64]) {
        for row in 0..self.w.len() {
            out[row] = ds[row] / z[row];
        }
    }

    fn step_length(
        &self,
        (z, dz): (&[f64], &[f64]),
        (s, ds): (&[f64], &[f64]),
        (mut alpha_z, mut alpha_s): (f64, f64),
    ) -> (f64, f64) {
        for row in 0..self.w.len() {
            if dz[row] < 0.0 {
                alpha_z = alpha_z.min(-z[row] / dz[row]);
            }
            if ds[row] < 0.0 {
                alpha_s = alpha_s.min(-s[row] / ds[row]);
            }
        }
        (alpha_z, alpha_s)
    }

    fn fold_margins(&self, v: &[f64], min_margin: &mut f64, positive: &mut f64) {
        for &value in &v[..self.w.len()] {
            *min_margin = min_margin.min(value);
            *positive += value.max(0.0);
        }
    }

    fn shift_by_unit(&self, v: &mut [f64], shift: f64, _primal: bool) {
        for value in &mut v[..self.w.len()] {
            *value += shift;
        }
    }

    fn shift_to_margin(&self, v: &mut [f64], margin: f64, _primal: bool) {
        for value in &mut v[..self.w.len()] {
            *value = value.max(0.0) + margin;
        }
    }

    fn factor_regularised_inverse(&mut self, eps: f64) {
        for (inverse, w) in self.inverse.iter_mut().zip(&self.w) {
            *inverse = 1.0 / (w * w + eps);
        }
    }

    /// One row `a`: `m += a a^T / (w^2 + eps)`.
    fn add_eliminated(&self, first: usize, a: &[f64], _: usize, width: usize, m: &mut [f64]) {
        let h = self.inverse[first];
        for i in 0..width {
            let hai = h * a[i];
            for j in 0..width {
                m[width * i + j] += hai * a[j];
            }
        }
    }

    fn apply_regularised_inverse(&self, first: usize, r: &[f64], out: &mut [f64]) {
        for (k, value) in out.iter_mut().enumerate() {
            *value = self.inverse[first + k] * r[k];
        }
    }
}
