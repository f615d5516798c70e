//! The law every cone of the structured solver obeys: what the interior-point iteration
//! ([`super::super::ipm`]) and the blocked linear system ([`super::super::kkt`]) ask of
//! a cone, in the manner of Clarabel's `solver/core/cones` (one file a cone behind one
//! trait). Each method works on the cone's own rows: the slices it is given are the
//! cone's part of `s`, `z` and the step, and the cone keeps its Nesterov-Todd scaling
//! and the inverse its rows contribute to the KKT system itself.

/// One cone of a program: the zero cone ([`super::zero`]), the nonnegative orthant
/// ([`super::nonnegative`]) or a second-order cone of dimension `N`
/// ([`super::second_order`]).
pub(in crate::exact::structured) trait SymmetricCone {
    /// Its rows.
    fn dim(&self) -> usize;

    /// Its share of the barrier's degree (the complementarity's `mu` divides by it).
    fn degree(&self) -> usize;

    /// The identity scaling (`H = I`, zero on the zero cone) of the initial point.
    fn set_identity_scaling(&mut self);

    /// The Nesterov-Todd scaling at `(s, z)`; false where a point is on the cone's
    /// boundary (no scaling exists).
    fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool;

    /// The largest diagonal entry of `H = W^T W` (the regularisation's size).
    fn max_h_diagonal(&self) -> f64;

    /// `y = H x` (zero on the zero cone).
    fn mul_h(&self, x: &[f64], y: &mut [f64]);

    /// `ds = lambda o lambda`, the affine step's complementarity term.
    fn affine_ds(&self, ds: &mut [f64]);

    /// The combined step's second-order correction: `shift = (W^-T ds_a) o (W dz_a) -
    /// sigma mu e`, overwriting `step_z` with `W dz_a` and `step_s` with `W^-T ds_a`.
    fn combined_ds_shift(
        &self,
        shift: &mut [f64],
        step_z: &mut [f64],
        step_s: &mut [f64],
        sigma_mu: f64,
    );

    /// The constant part of `ds` given the right-hand side `ds` of the linearised
    /// complementarity: `W^T (lambda \ ds)` (Clarabel's `delta_s_from_delta_z_offset`).
    fn ds_offset(&self, out: &mut [f64], ds: &[f64], z: &[f64]);

    /// The largest steps `(alpha_z, alpha_s)`, at most the ones given, keeping
    /// `z + alpha dz` and `s + alpha ds` in the cone.
    fn step_length(
        &self,
        z_and_dz: (&[f64], &[f64]),
        s_and_ds: (&[f64], &[f64]),
        alphas: (f64, f64),
    ) -> (f64, f64);

    /// Folds the cone's margins of `v` (how far inside it lies: a row's value, a
    /// second-order cone's `v_0 - |v_1|`) into the smallest one and the sum of the
    /// positive ones, for Clarabel's symmetric initialisation.
    fn fold_margins(&self, v: &[f64], min_margin: &mut f64, positive: &mut f64);

    /// Adds `shift` times the cone's unit `e` to `v` (the primal zero cone's slacks set
    /// to zero).
    fn shift_by_unit(&self, v: &mut [f64], shift: f64, primal: bool);

    /// Moves `v` into the interior by `margin` where it is closer to the boundary than
    /// that (a warm start's iterate).
    fn shift_to_margin(&self, v: &mut [f64], margin: f64, primal: bool);

    /// Keeps `(H + eps I)^-1`, the regularised inverse its rows contribute to the
    /// eliminated KKT system.
    fn factor_regularised_inverse(&mut self, eps: f64);

    /// Adds `A_g^T (H_g + eps I)^-1 A_g` to a block's matrix `m` (`width x width` of
    /// stride `width`), for the group `g` of the cone's rows from `first` that touch
    /// one block: a whole second-order cone, or one nonnegative row. `a` holds the
    /// group's rows of `A` restricted to the block, row `i` at `a[stride * i..]`.
    fn add_eliminated(&self, first: usize, a: &[f64], stride: usize, width: usize, m: &mut [f64]);

    /// `out = (H_g + eps I)^-1 r` on the group of rows from `first` (`r.len()` of them).
    fn apply_regularised_inverse(&self, first: usize, r: &[f64], out: &mut [f64]);
}
