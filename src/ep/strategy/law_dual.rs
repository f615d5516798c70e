//! The dual encoding's evaluator for grasps beyond the paper's point contacts: soft
//! fingers, frictionless contacts and normal-force limits (a child of `strategy`).
//!
//! The same dual function as [`crate::dual`]'s,
//! `d(y) = lambda . w - sum_k sigma_k(nu_k) + sum_i min_{r_i in K_i} (1/2 |r_i|^2 - p_i . r_i)`,
//! `p = G^T lambda - A^T nu`, on the EP's stacked layout (`ep::affine::Laws`: 3 components
//! a point contact, 4 a soft finger with its torsion over `F L`, 1 a frictionless
//! contact), its rows the joint-torque rows followed by the normal-force limits. The
//! inner minimum is `-1/2 |Pi_K(p_i)|^2`, each projection the cone module's: the
//! (orthotropic) friction cone, the 4-dimensional soft-finger cone, or `r_n >= 0`. The
//! library's [`crate::dual::DualEvaluator`] (and its Newton steps, shared with the exact
//! solver) is written for point contacts; on these grasps the EP's dual strategy moves
//! its multipliers by the CMA-ES alone.

use std::sync::Arc;

use nalgebra::DMatrix;

use crate::cone::{Coulomb, Frictionless, SmoothCone, SoftFinger};
use crate::dual::shrunk;
use crate::ep::affine::{Evaluator, Law, Laws, torques_at};
use crate::grasp::TorqueRow;
use crate::method::Objective;

/// A contact's cone as the projection sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    Point(Coulomb),
    Soft(SoftFinger),
    Frictionless,
}

impl Shape {
    fn of(law: &Law) -> Shape {
        match *law {
            Law::Point { inverse_mu } => {
                Shape::Point(Coulomb::new([1.0 / inverse_mu[0], 1.0 / inverse_mu[1]]))
            }
            Law::Soft {
                inverse_mu,
                inverse_gamma,
            } => Shape::Soft(SoftFinger::new(
                [1.0 / inverse_mu[0], 1.0 / inverse_mu[1]],
                1.0 / inverse_gamma,
            )),
            Law::Frictionless => Shape::Frictionless,
        }
    }

    fn project(&self, p: &[f64], out: &mut [f64]) {
        match self {
            Shape::Point(cone) => cone.project(p, out),
            Shape::Soft(cone) => cone.project(p, out),
            Shape::Frictionless => Frictionless.project(p, out),
        }
    }

    /// The semi-axes of the cross-section at unit normal force: `(mu_1, mu_2)`, with the
    /// torsional coefficient for a soft finger; none for a frictionless contact.
    fn axes(&self) -> &[f64] {
        match self {
            Shape::Point(cone) => &cone.mu,
            Shape::Soft(cone) => &cone.a,
            Shape::Frictionless => &[],
        }
    }
}

/// Evaluates dual strings on the EP's stacked layout; allocates nothing per evaluation.
#[derive(Debug, Clone)]
pub struct LawDual {
    laws: Arc<Laws>,
    shapes: Arc<[Shape]>,
    /// Scaled `G`, 6 x m row-major, m the stacked components.
    grasp: Arc<[f64]>,
    torque_rows: Arc<[TorqueRow]>,
    bounds: Vec<(f64, f64)>,
    wrench: [f64; 6],
    objective: Objective,
    margin: f64,
    gram_inverse: Arc<DMatrix<f64>>,
    scratch_y: Vec<f64>,
    scratch_p: Vec<f64>,
    scratch_torques: Vec<f64>,
    forces: Vec<f64>,
}

impl LawDual {
    /// The dual of the grasp `evaluator` (a null-space evaluator) encodes, under its
    /// scaled balancing wrench `wrench`.
    pub fn new(evaluator: &Evaluator, wrench: [f64; 6], objective: Objective) -> LawDual {
        let parts = evaluator.dual_parts();
        let laws = Arc::clone(&evaluator.laws);
        let components = laws.components();
        let mut grasp = Vec::with_capacity(6 * components);
        for row in 0..6 {
            grasp.extend(parts.grasp.row(row).iter());
        }
        let gram_inverse = crate::linalg::symmetric_pseudo_inverse(
            parts.grasp * parts.grasp.transpose(),
            crate::dual::RANK_TOLERANCE,
        );
        let rows = parts.torque_rows.len();
        LawDual {
            shapes: laws.laws.iter().map(Shape::of).collect(),
            laws,
            grasp: grasp.into(),
            torque_rows: parts.torque_rows.into(),
            bounds: parts.torque_bounds,
            wrench,
            objective,
            margin: 0.0,
            gram_inverse: Arc::new(gram_inverse),
            scratch_y: vec![0.0; 6 + rows],
            scratch_p: vec![0.0; components],
            scratch_torques: vec![0.0; rows],
            forces: vec![0.0; components],
        }
    }

    /// The string length `6 + K` (K the torque rows and force limits).
    pub fn dimension(&self) -> usize {
        6 + self.torque_rows.len()
    }

    pub fn set_wrench(&mut self, wrench: [f64; 6]) {
        self.wrench = wrench;
    }

    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// Shrinks every cone and limit box by `margin` (scaled; zero: the true problem).
    pub fn set_margin(&mut self, margin: f64) {
        self.margin = margin;
    }

    /// The multipliers whose forces `G^T lambda` are the least-norm balancing forces
    /// `G^+ w` (row multipliers zero).
    pub fn least_norm_multipliers(&self) -> Vec<f64> {
        let mut string = vec![0.0; self.dimension()];
        for (row, value) in string.iter_mut().take(6).enumerate() {
            *value = (0..6)
                .map(|column| self.gram_inverse[(row, column)] * self.wrench[column])
                .sum();
        }
        string
    }

    /// The stacked forces of the last string evaluated.
    pub fn forces(&self) -> &[f64] {
        &self.forces
    }

    /// The energy `-d(y)` of `string`, its forces left in [`LawDual::forces`]; a row's
    /// string entry `z` means the multiplier `nu = z |z|` (as in [`crate::dual`]).
    pub fn evaluate(&mut self, string: &[f64]) -> f64 {
        self.scratch_y[..6].copy_from_slice(&string[..6]);
        for (nu, z) in self.scratch_y[6..].iter_mut().zip(&string[6..]) {
            *nu = z * z.abs();
        }
        let components = self.forces.len();
        for (column, value) in self.scratch_p.iter_mut().enumerate() {
            *value = (0..6)
                .map(|row| self.grasp[row * components + column] * self.scratch_y[row])
                .sum();
        }
        for (row, nu) in self.torque_rows.iter().zip(&self.scratch_y[6..]) {
            let start = self.laws.offsets[row.contact];
            let end = self.laws.offsets[row.contact + 1].min(start + 3);
            for (value, entry) in self.scratch_p[start..end].iter_mut().zip(&row.row) {
                *value -= entry * nu;
            }
        }
        let margin = self.margin;
        let mut dual: f64 = string[..6]
            .iter()
            .zip(&self.wrench)
            .map(|(lambda, w)| lambda * w)
            .sum();
        for (nu, &(lower, upper)) in self.scratch_y[6..].iter().zip(&self.bounds) {
            let (lower, upper) = shrunk(lower, upper, margin);
            dual -= if *nu > 0.0 { nu * upper } else { nu * lower };
        }
        for (index, shape) in self.shapes.iter().enumerate() {
            let range = self.laws.offsets[index]..self.laws.offsets[index + 1];
            let p = &self.scratch_p[range.clone()];
            let force = &mut self.forces[range];
            match self.objective {
                Objective::Total => {
                    // r = eps e_n + r' with r' in the cone: the inner minimum of
                    // 1/2 |r|^2 - p . r is that of r' against q = p - eps e_n.
                    let mut q = [0.0; 4];
                    q[..p.len()].copy_from_slice(p);
                    q[0] -= margin;
                    shape.project(&q[..p.len()], force);
                    let squared = force.iter().map(|x| x * x).sum::<f64>();
                    dual += 0.5 * margin * margin - margin * p[0] - 0.5 * squared;
                    force[0] += margin;
                }
                Objective::Normal => {
                    // Only 1/2 r_n^2 is minimised; the rest takes the cross-section's
                    // support in p's direction: r_n |(a_j p_j)|, at r_j = r_n a_j^2 p_j / |(a p)|.
                    let axes = shape.axes();
                    let reach = axes
                        .iter()
                        .zip(&p[1..])
                        .map(|(a, v)| (a * v) * (a * v))
                        .sum::<f64>()
                        .sqrt();
                    let push = p[0] + reach;
                    let normal = (push - margin).max(0.0);
                    dual +=
                        0.5 * (margin + normal) * (margin + normal) - margin * p[0] - normal * push;
                    force[0] = margin + normal;
                    for ((value, a), v) in force[1..].iter_mut().zip(axes).zip(&p[1..]) {
                        *value = if reach > 0.0 {
                            normal * a * a * v / reach
                        } else {
                            0.0
                        };
                    }
                }
            }
        }
        let energy = -dual;
        if energy.is_finite() { energy } else { f64::MAX }
    }

    /// The unbalanced wrench `|G r - w|` and the worst row excess of the last forces
    /// evaluated (scaled): how far `r(y)` is from feasible.
    pub fn residual(&mut self) -> f64 {
        let components = self.forces.len();
        let mut worst = (0..6)
            .map(|row| {
                let value = self.grasp[row * components..(row + 1) * components]
                    .iter()
                    .zip(&self.forces)
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    - self.wrench[row];
                value * value
            })
            .sum::<f64>()
            .sqrt();
        torques_at(
            &self.torque_rows,
            &self.laws,
            &self.forces,
            &mut self.scratch_torques,
        );
        for (torque, &(lower, upper)) in self.scratch_torques.iter().zip(&self.bounds) {
            worst = worst.max(torque - upper).max(lower - torque);
        }
        worst
    }
}
