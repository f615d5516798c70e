//! The cones of a program behind one law ([`cone::SymmetricCone`]), one file a cone:
//! the zero cone ([`zero`]: equilibrium), the nonnegative orthant ([`nonnegative`]:
//! torque and force limits, pyramid faces, `r_n >= 0`) and the second-order cone of
//! dimension 3 or 4 ([`second_order`]: a point contact's friction cone, a soft
//! finger's). [`AnyCone`] is the closed set of them (Clarabel's `SupportedCone`, its
//! dispatch written once here); [`Cones`] the program's cones in row order, with the
//! operations the iteration applies to all of them.

pub(super) mod cone;
mod nonnegative;
mod second_order;
mod zero;

use std::ops::Range;

use self::cone::SymmetricCone;
use self::nonnegative::Nonnegative;
use self::second_order::SecondOrder;
use self::zero::Zero;
use super::super::program::Cone;

/// One cone of the program.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum AnyCone {
    Zero(Zero),
    Nonnegative(Nonnegative),
    SecondOrder3(SecondOrder<3>),
    SecondOrder4(SecondOrder<4>),
}

/// The cone of `program::Cone`, or `None` for a second-order cone of a dimension
/// other than 3 and 4.
impl AnyCone {
    pub(super) fn of(cone: &Cone) -> Option<AnyCone> {
        Some(match *cone {
            Cone::Zero(dim) => AnyCone::Zero(Zero { dim }),
            Cone::Nonnegative(dim) => AnyCone::Nonnegative(Nonnegative::new(dim)),
            Cone::SecondOrder(3) => AnyCone::SecondOrder3(SecondOrder::default()),
            Cone::SecondOrder(4) => AnyCone::SecondOrder4(SecondOrder::default()),
            Cone::SecondOrder(_) => return None,
        })
    }
}

/// Calls `$call` on the cone inside `$any`, whichever it is.
macro_rules! dispatch {
    ($any:expr, $cone:ident => $call:expr) => {
        match $any {
            AnyCone::Zero($cone) => $call,
            AnyCone::Nonnegative($cone) => $call,
            AnyCone::SecondOrder3($cone) => $call,
            AnyCone::SecondOrder4($cone) => $call,
        }
    };
}

impl SymmetricCone for AnyCone {
    fn dim(&self) -> usize {
        dispatch!(self, cone => cone.dim())
    }
    fn degree(&self) -> usize {
        dispatch!(self, cone => cone.degree())
    }
    fn set_identity_scaling(&mut self) {
        dispatch!(self, cone => cone.set_identity_scaling())
    }
    fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        dispatch!(self, cone => cone.update_scaling(s, z))
    }
    fn max_h_diagonal(&self) -> f64 {
        dispatch!(self, cone => cone.max_h_diagonal())
    }
    fn mul_h(&self, x: &[f64], y: &mut [f64]) {
        dispatch!(self, cone => cone.mul_h(x, y))
    }
    fn affine_ds(&self, ds: &mut [f64]) {
        dispatch!(self, cone => cone.affine_ds(ds))
    }
    fn combined_ds_shift(&self, shift: &mut [f64], z: &mut [f64], s: &mut [f64], sm: f64) {
        dispatch!(self, cone => cone.combined_ds_shift(shift, z, s, sm))
    }
    fn ds_offset(&self, out: &mut [f64], ds: &[f64], z: &[f64]) {
        dispatch!(self, cone => cone.ds_offset(out, ds, z))
    }
    fn step_length(
        &self,
        z: (&[f64], &[f64]),
        s: (&[f64], &[f64]),
        alphas: (f64, f64),
    ) -> (f64, f64) {
        dispatch!(self, cone => cone.step_length(z, s, alphas))
    }
    fn fold_margins(&self, v: &[f64], min_margin: &mut f64, positive: &mut f64) {
        dispatch!(self, cone => cone.fold_margins(v, min_margin, positive))
    }
    fn shift_by_unit(&self, v: &mut [f64], shift: f64, primal: bool) {
        dispatch!(self, cone => cone.shift_by_unit(v, shift, primal))
    }
    fn shift_to_margin(&self, v: &mut [f64], margin: f64, primal: bool) {
        dispatch!(self, cone => cone.shift_to_margin(v, margin, primal))
    }
    fn factor_regularised_inverse(&mut self, eps: f64) {
        dispatch!(self, cone => cone.factor_regularised_inverse(eps))
    }
    fn add_eliminated(&self, first: usize, a: &[f64], stride: usize, width: usize, m: &mut [f64]) {
        dispatch!(self, cone => cone.add_eliminated(first, a, stride, width, m))
    }
    fn apply_regularised_inverse(&self, first: usize, r: &[f64], out: &mut [f64]) {
        dispatch!(self, cone => cone.apply_regularised_inverse(first, r, out))
    }
}

/// The program's cones in row order, and the rows of each.
#[derive(Debug, Default)]
pub(super) struct Cones {
    pub(super) list: Vec<AnyCone>,
    rows: Vec<Range<usize>>,
    /// The barrier's degree: nonnegative rows plus second-order cones.
    pub(super) degree: usize,
}

impl Cones {
    /// The cones of `cones` (a program's, in row order), reusing the present ones when
    /// they are the same (no allocation for another program of the shape); false if one
    /// is outside the solver's class.
    pub(super) fn load(&mut self, cones: &[Cone]) -> bool {
        let same = self.list.len() == cones.len()
            && self.list.iter().zip(cones).all(|(ours, theirs)| {
                ours.dim() == theirs.dimension()
                    && matches!(
                        (ours, theirs),
                        (AnyCone::Zero(_), Cone::Zero(_))
                            | (AnyCone::Nonnegative(_), Cone::Nonnegative(_))
                            | (AnyCone::SecondOrder3(_), Cone::SecondOrder(_))
                            | (AnyCone::SecondOrder4(_), Cone::SecondOrder(_))
                    )
            });
        if same {
            return true;
        }
        self.list.clear();
        self.rows.clear();
        self.degree = 0;
        let mut start = 0;
        for cone in cones {
            let Some(any) = AnyCone::of(cone) else {
                self.list.clear();
                self.rows.clear();
                return false;
            };
            self.rows.push(start..start + any.dim());
            start += any.dim();
            self.degree += any.degree();
            self.list.push(any);
        }
        true
    }

    /// The cone at `index` and its rows.
    pub(super) fn get(&self, index: usize) -> &AnyCone {
        &self.list[index]
    }

    pub(super) fn set_identity_scaling(&mut self) {
        for cone in &mut self.list {
            cone.set_identity_scaling();
        }
    }

    /// The Nesterov-Todd scaling of every cone at `(s, z)`; false where one has none.
    pub(super) fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        for (cone, rows) in self.list.iter_mut().zip(&self.rows) {
            if !cone.update_scaling(&s[rows.clone()], &z[rows.clone()]) {
                return false;
            }
        }
        true
    }

    pub(super) fn max_h_diagonal(&self) -> f64 {
        self.list
            .iter()
            .fold(0.0_f64, |max, cone| max.max(cone.max_h_diagonal()))
    }

    pub(super) fn factor_regularised_inverse(&mut self, eps: f64) {
        for cone in &mut self.list {
            cone.factor_regularised_inverse(eps);
        }
    }

    /// `y = H x` on every cone.
    pub(super) fn mul_h(&self, x: &[f64], y: &mut [f64]) {
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.mul_h(&x[rows.clone()], &mut y[rows.clone()]);
        }
    }

    pub(super) fn affine_ds(&self, ds: &mut [f64]) {
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.affine_ds(&mut ds[rows.clone()]);
        }
    }

    pub(super) fn combined_ds_shift(
        &self,
        shift: &mut [f64],
        step_z: &mut [f64],
        step_s: &mut [f64],
        sigma_mu: f64,
    ) {
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.combined_ds_shift(
                &mut shift[rows.clone()],
                &mut step_z[rows.clone()],
                &mut step_s[rows.clone()],
                sigma_mu,
            );
        }
    }

    pub(super) fn ds_offset(&self, out: &mut [f64], ds: &[f64], z: &[f64]) {
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.ds_offset(&mut out[rows.clone()], &ds[rows.clone()], &z[rows.clone()]);
        }
    }

    /// The largest steps `(alpha_z, alpha_s)` up to `alpha_max` keeping `z + alpha dz`
    /// and `s + alpha ds` in their cones.
    pub(super) fn step_length(
        &self,
        (z, dz): (&[f64], &[f64]),
        (s, ds): (&[f64], &[f64]),
        alpha_max: f64,
    ) -> (f64, f64) {
        let mut alphas = (alpha_max, alpha_max);
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            let r = rows.clone();
            alphas = cone.step_length(
                (&z[r.clone()], &dz[r.clone()]),
                (&s[r.clone()], &ds[r]),
                alphas,
            );
        }
        alphas
    }

    /// Moves `v` into the interior of the primal (`primal`) or dual cones as Clarabel's
    /// symmetric initialisation does: by the most negative margin plus a target margin.
    pub(super) fn shift_to_interior(&self, v: &mut [f64], primal: bool) {
        let mut min_margin = f64::MAX;
        let mut positive = 0.0;
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.fold_margins(&v[rows.clone()], &mut min_margin, &mut positive);
        }
        let degree = self.degree.max(1) as f64;
        let target = (0.1 * positive / degree).max(1.0);
        let shift = if min_margin <= 0.0 {
            -min_margin + target
        } else if min_margin < target {
            target - min_margin
        } else {
            0.0
        };
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.shift_by_unit(&mut v[rows.clone()], shift, primal);
        }
    }

    /// Moves `v` into the interior by `margin` where it is closer to the boundary than
    /// that (zero-cone slacks set to zero for the primal).
    pub(super) fn shift_to_margin(&self, v: &mut [f64], margin: f64, primal: bool) {
        for (cone, rows) in self.list.iter().zip(&self.rows) {
            cone.shift_to_margin(&mut v[rows.clone()], margin, primal);
        }
    }
}
