//! The contact laws as the EP's strings see them: how many scaled local components each
//! contact's force has and which set they must lie in (a child of `affine`).
//!
//! In the evaluator's units (forces over the load's force scale `F`, moments over
//! `F L`, `L` the frame's length) a soft finger's torsion is the component
//! `s = tau_n / (F L)`: its grasp-matrix column is `(0; n)` (its moment over `L`), its
//! term in the objective `total` is `s^2` (the issue's `(tau_n / L)^2` over `F^2`), and
//! its cone is `|(r_t1/mu_1, r_t2/mu_2, s L/gamma)| <= r_n`. So a soft contact is the
//! plain 4-vector `(r_n, r_t1, r_t2, s)` under the Euclidean norm, like a point contact's
//! 3-vector; a frictionless contact has the normal component alone, `r_n >= 0`. A grasp of
//! point contacts keeps the layout of 3 components each, bit for bit.

use crate::cone::{Coulomb, SoftFinger};
use crate::dual::DualLaw;
use crate::model::{Contact, Problem};
use crate::scale::Frame;

/// One contact's law in scaled units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// `(r_n, r_t1, r_t2)` with `|(r_t1/mu_1, r_t2/mu_2)| <= r_n`; `(1/mu_1, 1/mu_2)`.
    Point { inverse_mu: [f64; 2] },
    /// `(r_n, r_t1, r_t2, s)` with `|(r_t1/mu_1, r_t2/mu_2, s/g)| <= r_n`, `g = gamma/L`
    /// the torsional coefficient in the frame's units; `inverse_gamma` is `1/g = L/gamma`.
    Soft {
        inverse_mu: [f64; 2],
        inverse_gamma: f64,
    },
    /// `(r_n)` with `r_n >= 0`: no tangential force, no torsion.
    Frictionless,
}

impl Law {
    pub fn of(contact: &Contact, frame: &Frame) -> Law {
        let friction = contact.friction();
        if friction.is_frictionless() {
            return Law::Frictionless;
        }
        let [mu_1, mu_2] = friction.mu();
        let inverse_mu = [1.0 / mu_1, 1.0 / mu_2];
        if contact.is_soft() {
            Law::Soft {
                inverse_mu,
                inverse_gamma: frame.length / contact.torsional_friction(),
            }
        } else {
            Law::Point { inverse_mu }
        }
    }

    /// The law as the dual sees it, with the coefficients `1 / (1 / mu)` and
    /// `1 / (L / gamma)` (as the dual was always given a point contact's: its runs bit
    /// for bit).
    pub fn dual_law(&self) -> DualLaw {
        match *self {
            Law::Point { inverse_mu } => {
                DualLaw::Point(Coulomb::new([1.0 / inverse_mu[0], 1.0 / inverse_mu[1]]))
            }
            Law::Soft {
                inverse_mu,
                inverse_gamma,
            } => DualLaw::Soft(SoftFinger::new(
                [1.0 / inverse_mu[0], 1.0 / inverse_mu[1]],
                1.0 / inverse_gamma,
            )),
            Law::Frictionless => DualLaw::Frictionless,
        }
    }

    /// The number of scaled local components: 3, 4 or 1.
    pub fn dimension(&self) -> usize {
        match self {
            Law::Point { .. } => 3,
            Law::Soft { .. } => 4,
            Law::Frictionless => 1,
        }
    }

    /// `(1/mu_1, 1/mu_2)`; zeros for a frictionless contact (no tangential force to
    /// divide).
    pub fn inverse_mu(&self) -> [f64; 2] {
        match self {
            Law::Point { inverse_mu } | Law::Soft { inverse_mu, .. } => *inverse_mu,
            Law::Frictionless => [0.0, 0.0],
        }
    }

    /// The signed excess of a local force over the law, in the distance-like form
    /// `|(r_t1/mu_1, r_t2/mu_2, s/g)| - r_n` (negative inside), and the quadratic form
    /// of eq. 6, `(r_t1/mu_1)^2 + (r_t2/mu_2)^2 + (s/g)^2 - r_n^2`. A frictionless
    /// contact's excess is `-r_n`, and its quadratic form `-r_n |r_n|`.
    #[inline]
    pub fn excesses(&self, force: &[f64]) -> (f64, f64) {
        let normal = force[0];
        match self {
            Law::Point { inverse_mu } => {
                let u = force[1] * inverse_mu[0];
                let v = force[2] * inverse_mu[1];
                (
                    (u * u + v * v).sqrt() - normal,
                    u * u + v * v - normal * normal,
                )
            }
            Law::Soft {
                inverse_mu,
                inverse_gamma,
            } => {
                let u = force[1] * inverse_mu[0];
                let v = force[2] * inverse_mu[1];
                let w = force[3] * inverse_gamma;
                let squares = u * u + v * v + w * w;
                (squares.sqrt() - normal, squares - normal * normal)
            }
            Law::Frictionless => (-normal, -normal * normal.abs()),
        }
    }

    /// The first `t > 0` at which `from + t (to - from)` leaves the law's set, `from`
    /// strictly inside it; infinity if it never does. For the cones, with
    /// `q(t) = A t^2 + 2 B t + C` the squared tangential (and torsional) part minus the
    /// squared normal (`C < 0`), the crossing is the smallest positive root,
    /// `-C / (B + sqrt(B^2 - A C))` in the form that does not cancel; no real root or
    /// `B + sqrt(..) <= 0` means no crossing (the ray stays in the cone's upper nappe,
    /// which it could only leave through the boundary). For `r_n >= 0`, where the
    /// normal force reaches 0.
    #[inline]
    pub fn crossing(&self, from: &[f64], to: &[f64]) -> f64 {
        let (n, dn) = (from[0], to[0] - from[0]);
        let (a, b, c) = match self {
            Law::Point { inverse_mu } => {
                let (u, v) = (from[1] * inverse_mu[0], from[2] * inverse_mu[1]);
                let du = to[1] * inverse_mu[0] - u;
                let dv = to[2] * inverse_mu[1] - v;
                (
                    du * du + dv * dv - dn * dn,
                    u * du + v * dv - n * dn,
                    u * u + v * v - n * n,
                )
            }
            Law::Soft {
                inverse_mu,
                inverse_gamma,
            } => {
                let (u, v) = (from[1] * inverse_mu[0], from[2] * inverse_mu[1]);
                let w = from[3] * inverse_gamma;
                let du = to[1] * inverse_mu[0] - u;
                let dv = to[2] * inverse_mu[1] - v;
                let dw = to[3] * inverse_gamma - w;
                (
                    du * du + dv * dv + dw * dw - dn * dn,
                    u * du + v * dv + w * dw - n * dn,
                    u * u + v * v + w * w - n * n,
                )
            }
            Law::Frictionless => {
                return if dn < 0.0 { -n / dn } else { f64::INFINITY };
            }
        };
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
}

/// Every contact's law and where its components start in the stacked local forces.
#[derive(Debug, Clone, PartialEq)]
pub struct Laws {
    pub laws: Vec<Law>,
    /// `offsets[i]` is contact `i`'s first component; `offsets[n]` the total.
    pub offsets: Vec<usize>,
}

impl Laws {
    pub fn of(problem: &Problem, frame: &Frame) -> Laws {
        let laws: Vec<Law> = problem
            .contacts()
            .iter()
            .map(|contact| Law::of(contact, frame))
            .collect();
        let mut offsets = Vec::with_capacity(laws.len() + 1);
        let mut at = 0;
        offsets.push(at);
        for law in &laws {
            at += law.dimension();
            offsets.push(at);
        }
        Laws { laws, offsets }
    }

    /// The number of stacked local components.
    pub fn components(&self) -> usize {
        self.offsets[self.laws.len()]
    }

    /// Whether every contact is a point contact with friction: the paper's layout of 3
    /// components each, in which every map is built exactly as before soft fingers.
    pub fn all_point(&self) -> bool {
        self.laws.iter().all(|law| matches!(law, Law::Point { .. }))
    }

    /// Contact `index`'s components of the stacked `forces`.
    #[inline]
    pub fn of_contact<'a>(&self, forces: &'a [f64], index: usize) -> &'a [f64] {
        &forces[self.offsets[index]..self.offsets[index + 1]]
    }

    /// The pieces of `forces`, contact by contact, with their laws.
    pub fn split<'a>(&'a self, forces: &'a [f64]) -> impl Iterator<Item = (&'a Law, &'a [f64])> {
        self.laws
            .iter()
            .zip(self.offsets.windows(2))
            .map(move |(law, range)| (law, &forces[range[0]..range[1]]))
    }
}

/// How many stacked scaled local components `problem`'s contacts have (3 per point
/// contact, 4 per soft finger, 1 per frictionless contact): what the EP's cost counts.
pub fn component_count(problem: &Problem) -> usize {
    problem
        .contacts()
        .iter()
        .map(|contact| {
            if contact.friction().is_frictionless() {
                1
            } else if contact.is_soft() {
                4
            } else {
                3
            }
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The crossing lands on the law's boundary: the excess there is round-off, and a
    /// hair before it the force is inside.
    #[test]
    fn the_crossing_lands_on_the_boundary() {
        let laws = [
            Law::Point {
                inverse_mu: [2.0, 0.5],
            },
            Law::Soft {
                inverse_mu: [1.25, 1.25],
                inverse_gamma: 8.0,
            },
            Law::Frictionless,
        ];
        let inside: [&[f64]; 3] = [&[1.0, 0.1, -0.2], &[1.0, 0.2, 0.1, 0.05], &[0.7]];
        let outside: [&[f64]; 3] = [&[0.3, 0.9, 1.5], &[0.5, -0.1, 0.3, 0.4], &[-0.4]];
        for ((law, from), to) in laws.iter().zip(inside).zip(outside) {
            assert!(law.excesses(from).0 < 0.0, "{law:?}: the start is inside");
            assert!(law.excesses(to).0 > 0.0, "{law:?}: the end is outside");
            let t = law.crossing(from, to);
            assert!(t > 0.0 && t < 1.0, "{law:?}: {t}");
            let at = |t: f64| -> Vec<f64> {
                from.iter().zip(to).map(|(a, b)| a + t * (b - a)).collect()
            };
            assert!(law.excesses(&at(t)).0.abs() < 1e-12, "{law:?}");
            assert!(law.excesses(&at(t * (1.0 - 1e-6))).0 < 0.0, "{law:?}");
            // The quadratic form has the sign of the distance-like one.
            for point in [from, to] {
                let (excess, quadratic) = law.excesses(point);
                assert_eq!(excess > 0.0, quadratic > 0.0, "{law:?}");
            }
        }
    }
}
