//! The anchor of the null-space and dual strategies: a strictly feasible string, and the
//! pull of an infeasible string back inside along the ray from it (a child of `affine`,
//! whose evaluator internals it reads).

use super::evaluator::{EQUILIBRIUM_SLACK, Evaluator, Score, torques_at};

/// A strictly feasible string with its forces and torques, from which infeasible
/// strings are pulled back inside (see [`Evaluator::pull_inside`]).
#[derive(Debug, Clone)]
pub struct Anchor {
    pub string: Vec<f64>,
    forces: Vec<f64>,
    torques: Vec<f64>,
}

impl Evaluator {
    /// Makes `string` an anchor; `None` unless it is strictly inside every cone and
    /// torque limit (rays from a boundary point can leave the set at once).
    pub fn anchor(&mut self, string: &[f64]) -> Option<Anchor> {
        let score = self.evaluate(string);
        if !(score.feasible && score.margin < 0.0) {
            return None;
        }
        let mut forces = vec![0.0; self.forces.rows()];
        self.forces.apply(string, &mut forces);
        let mut torques = vec![0.0; self.basis.torque_rows.len()];
        torques_at(&self.basis.torque_rows, &self.laws, &forces, &mut torques);
        Some(Anchor {
            string: string.to_vec(),
            forces,
            torques,
        })
    }

    /// Scores `string`; if it is outside a cone or torque limit, first moves it back to
    /// where the segment from `anchor` to it leaves the feasible set (a cheap projection
    /// along that ray: a quadratic per cone, a division per torque row, in closed form).
    /// The feasible set is convex and the anchor strictly inside it, so the segment
    /// crosses the boundary once and the result is feasible.
    pub fn pull_inside(&mut self, anchor: &Anchor, string: &mut [f64]) -> Score {
        let score = self.evaluate(string);
        if score.feasible || score.unbalanced > EQUILIBRIUM_SLACK {
            return score;
        }
        let mut t: f64 = 1.0;
        for (index, law) in self.laws.laws.iter().enumerate() {
            let from = self.laws.of_contact(&anchor.forces, index);
            let to = self.laws.of_contact(&self.scratch_forces, index);
            t = t.min(law.crossing(from, to));
        }
        if !self.torque_bounds.is_empty() {
            // The string's forces are in the scratch buffer since the evaluation above.
            let mut torques = std::mem::take(&mut self.scratch_torques);
            torques_at(
                &self.basis.torque_rows,
                &self.laws,
                &self.scratch_forces,
                &mut torques,
            );
            for ((from, to), bounds) in anchor.torques.iter().zip(&torques).zip(&self.torque_bounds)
            {
                let step = to - from;
                if step > 0.0 {
                    t = t.min((bounds.upper - from) / step);
                } else if step < 0.0 {
                    t = t.min((bounds.lower - from) / step);
                }
            }
            self.scratch_torques = torques;
        }
        let t = t.clamp(0.0, 1.0);
        for (value, origin) in string.iter_mut().zip(&anchor.string) {
            *value = origin + t * (*value - origin);
        }
        self.evaluate(string)
    }
}
