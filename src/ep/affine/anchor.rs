//! The anchor of the null-space and dual strategies: a strictly feasible string, and the
//! pull of an infeasible string back inside along the ray from it (a child of `affine`,
//! whose evaluator internals it reads).

use super::{EQUILIBRIUM_SLACK, Evaluator, Score, torques_of};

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
        torques_of(&self.basis.torque_rows, &forces, &mut torques);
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
        for ((from, to), inverse_mu) in anchor
            .forces
            .chunks_exact(3)
            .zip(self.scratch_forces.chunks_exact(3))
            .zip(&self.inverse_mu)
        {
            t = t.min(cone_crossing(from, to, inverse_mu));
        }
        if !self.torque_bounds.is_empty() {
            // The string's forces are in the scratch buffer since the evaluation above.
            let mut torques = std::mem::take(&mut self.scratch_torques);
            torques_of(&self.basis.torque_rows, &self.scratch_forces, &mut torques);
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

/// The first `t > 0` at which `from + t (to - from)` leaves the cone
/// `||(u/mu_1, v/mu_2)|| <= n`, `from` strictly inside it; infinity if it never does.
/// With `q(t) = A t^2 + 2 B t + C` the squared tangential minus squared normal (`C < 0`),
/// the crossing is the smallest positive root, `-C / (B + sqrt(B^2 - A C))` in the form
/// that does not cancel; no real root or `B + sqrt(..) <= 0` means no crossing (the ray
/// stays in the cone's upper nappe, which it could only leave through the boundary).
#[inline]
fn cone_crossing(from: &[f64], to: &[f64], inverse_mu: &[f64; 2]) -> f64 {
    let (n, u, v) = (from[0], from[1] * inverse_mu[0], from[2] * inverse_mu[1]);
    let dn = to[0] - from[0];
    let du = to[1] * inverse_mu[0] - u;
    let dv = to[2] * inverse_mu[1] - v;
    let a = du * du + dv * dv - dn * dn;
    let b = u * du + v * dv - n * dn;
    let c = u * u + v * v - n * n;
    let discriminant = b * b - a * c;
    if discriminant < 0.0 {
        return f64::INFINITY;
    }
    let denominator = b + discriminant.sqrt();
    if denominator > 0.0 {
        -c / denominator
    } else {
        f64::INFINITY
    }
}
