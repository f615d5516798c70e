//! The scratch of the dual's Newton steps ([`NewtonWork`], kept by the evaluator between
//! steps) and the pieces of the Hessian it holds.

use super::law::MAX_COMPONENTS;

/// The Newton step's vectors, sized on first use.
#[derive(Debug, Clone, Default)]
pub(super) struct NewtonWork {
    /// Per variable of `(lambda, nu)`: the energy's gradient, the side of zero its
    /// multiplier moves on (0 for `lambda`, NaN when held), and the step's origin.
    pub(super) gradient: Vec<f64>,
    pub(super) side: Vec<f64>,
    pub(super) origin: Vec<f64>,
    /// The variables that move (every `lambda`, then the moving torque multipliers
    /// contact by contact) and their step.
    pub(super) free: Vec<usize>,
    pub(super) step: Vec<f64>,
    /// The Hessian's pieces (see `newton_step_with`): the `lambda` block (row-major,
    /// lower part); per torque row, contact by contact, its curvature and its coupling
    /// to `lambda`.
    pub(super) lambda_block: Vec<f64>,
    pub(super) row_curvature: Vec<RowCurvature>,
    pub(super) coupling: Vec<[f64; 6]>,
    /// Scratch of the elimination: the Schur complement over `lambda` and its right-hand
    /// side, one contact's block, and per moving torque row `D^-1 C` and `D^-1 g`.
    pub(super) schur: Vec<f64>,
    pub(super) block: Vec<f64>,
    pub(super) eliminated: Vec<([f64; 6], f64)>,
    pub(super) moving: Vec<usize>,
    pub(super) column: Vec<f64>,
    /// The Levenberg-Marquardt damping, kept from step to step (0: not set yet).
    pub(super) damping: f64,
    /// Per contact: the Jacobian of its cone's projection at the step's origin.
    pub(super) jacobians: Vec<[[f64; MAX_COMPONENTS]; MAX_COMPONENTS]>,
    /// Whether the last step found the multipliers optimal (see `newton_at_optimum`), and
    /// the largest moving multiplier's gradient it started from, relative.
    pub(super) at_optimum: bool,
    pub(super) stationarity: f64,
}

/// A torque row's piece of the Hessian: its index `k`, `b = -a_k` over its contact's
/// components (0 past its first three) and `J_c b`, `components` of them.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowCurvature {
    pub(super) row: usize,
    pub(super) b: [f64; MAX_COMPONENTS],
    pub(super) jb: [f64; MAX_COMPONENTS],
    pub(super) components: usize,
}

impl RowCurvature {
    /// `b_self . J b_other`: an entry of a contact's block of rows.
    pub(super) fn with(&self, other: &RowCurvature) -> f64 {
        dot(&self.b, &other.jb, self.components)
    }
}

impl NewtonWork {
    pub(super) fn resize(&mut self, dimension: usize) {
        for vector in [
            &mut self.gradient,
            &mut self.side,
            &mut self.origin,
            &mut self.step,
        ] {
            vector.resize(dimension, 0.0);
        }
    }
}

/// `a . b` over the first `components` entries, summed from the first term on (for
/// three, exactly `a_0 b_0 + a_1 b_1 + a_2 b_2`).
#[inline]
pub(super) fn dot(a: &[f64; MAX_COMPONENTS], b: &[f64; MAX_COMPONENTS], components: usize) -> f64 {
    let mut sum = a[0] * b[0];
    for k in 1..components {
        sum += a[k] * b[k];
    }
    sum
}
