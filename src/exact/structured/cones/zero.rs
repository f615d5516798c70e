//! The zero cone `{0}` (the equilibrium rows, a frictionless contact's `r_t = 0`): its
//! slack is zero, its dual free. Its rows are not eliminated into the blocks: they are
//! the coupling rows of the Schur complement ([`super::super::kkt`]), whose `H` is zero.

use super::cone::SymmetricCone;

#[derive(Debug, Clone, PartialEq)]
pub(in crate::exact::structured) struct Zero {
    pub(in crate::exact::structured) dim: usize,
}

impl SymmetricCone for Zero {
    fn dim(&self) -> usize {
        self.dim
    }

    fn degree(&self) -> usize {
        0
    }

    fn set_identity_scaling(&mut self) {}

    fn update_scaling(&mut self, _s: &[f64], _z: &[f64]) -> bool {
        true
    }

    fn max_h_diagonal(&self) -> f64 {
        0.0
    }

    fn mul_h(&self, _x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
    }

    fn affine_ds(&self, ds: &mut [f64]) {
        ds.fill(0.0);
    }

    fn combined_ds_shift(
        &self,
        shift: &mut [f64],
        _step_z: &mut [f64],
        _step_s: &mut [f64],
        _sigma_mu: f64,
    ) {
        shift.fill(0.0);
    }

    fn ds_offset(&self, out: &mut [f64], _ds: &[f64], _z: &[f64]) {
        out.fill(0.0);
    }

    /// Any step keeps a zero slack zero and a free dual free.
    fn step_length(
        &self,
        _z: (&[f64], &[f64]),
        _s: (&[f64], &[f64]),
        alphas: (f64, f64),
    ) -> (f64, f64) {
        alphas
    }

    fn fold_margins(&self, _v: &[f64], _min_margin: &mut f64, _positive: &mut f64) {}

    fn shift_by_unit(&self, v: &mut [f64], _shift: f64, primal: bool) {
        if primal {
            v.fill(0.0);
        }
    }

    fn shift_to_margin(&self, v: &mut [f64], _margin: f64, primal: bool) {
        if primal {
            v.fill(0.0);
        }
    }

    fn factor_regularised_inverse(&mut self, _eps: f64) {}

    /// Never called: the zero cone's rows couple the blocks ([`super::super::shape`]
    /// makes no group of them); they would add nothing, as `H` is zero there.
    fn add_eliminated(&self, _: usize, _: &[f64], _: usize, _: usize, _: &mut [f64]) {}

    /// Never called either (see `add_eliminated`).
    fn apply_regularised_inverse(&self, _first: usize, _r: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
}
