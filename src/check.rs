//! The evidence every answer carries: residuals computed from the returned forces alone,
//! independently of whichever solver produced them.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::cone::Coulomb;
use crate::model::Problem;
use crate::numeric::{saturated, stable_norm};
use crate::scale::Frame;
/// The scales residuals are judged against live with the grasp's other measures.
pub use crate::scale::Scales;

/// Relative tolerance within which an answer counts as `feasible`: each residual is
/// compared with this fraction of the problem's force scale (for equilibrium and
/// friction) or torque scale (for joint limits). See [`Residuals::within_tolerance`].
pub const FEASIBILITY_TOLERANCE: f64 = 1e-9;

/// How far a set of contact forces is from a valid grasp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Residuals {
    /// Euclidean norm of the unbalanced wrench `G r - w` in force units: its force, and
    /// its moment about the grasp's centre (the mean contact position) divided by the
    /// grasp's spread about it (`scale::Frame`), so that it means the same wherever the
    /// object frame's origin is and whatever the units.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub equilibrium: f64,
    /// The worst `max(0, ||(r_t1/mu_1, r_t2/mu_2)|| - r_n)` over the contacts.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub friction: f64,
    /// The worst excess of a joint torque over its limit, `max(0, J^T f - tau_max, tau_min - J^T f)`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub torque: f64,
}

impl Residuals {
    /// The residuals of world contact forces `forces` (one per contact) for `problem`.
    pub fn of(problem: &Problem, forces: &[Vector3<f64>]) -> Residuals {
        // NaN would slip through the max() and norms below as 0, passing every tolerance.
        if !all_finite(forces) {
            return Residuals {
                equilibrium: f64::MAX,
                friction: f64::MAX,
                torque: f64::MAX,
            };
        }
        let equilibrium = stable_norm(unbalanced_wrench(problem, forces));
        let mut friction: f64 = 0.0;
        let mut torque: f64 = 0.0;
        for (contact, force) in problem.contacts().iter().zip(forces) {
            friction = friction.max(cone_excess(contact, force));
            if let Some(joints) = contact.joints() {
                let torques = joints.torques(force);
                for joint in 0..torques.len() {
                    let over = torques[joint] - joints.torque_max()[joint];
                    let under = joints.torque_min()[joint] - torques[joint];
                    // A torque that overflowed (inf - inf in J^T f) is NaN, which max()
                    // would skip: it is no torque within limits.
                    let excess = if torques[joint].is_nan() {
                        f64::MAX
                    } else {
                        over.max(under)
                    };
                    torque = torque.max(excess);
                }
            }
        }
        // A residual can exceed f64 (a tangential force over a friction coefficient of
        // 5e-324, a torque through a Jacobian entry near f64::MAX). Saturated at f64::MAX
        // it stays a JSON number (an infinity would be written as null) and still fails
        // every tolerance.
        Residuals {
            equilibrium: saturated(equilibrium),
            friction: saturated(friction),
            torque: saturated(torque),
        }
    }

    /// Whether every residual is within [`FEASIBILITY_TOLERANCE`] of its scale.
    pub fn within_tolerance(&self, scales: Scales) -> bool {
        self.equilibrium <= FEASIBILITY_TOLERANCE * scales.wrench
            && self.friction <= FEASIBILITY_TOLERANCE * scales.force
            && self.torque <= FEASIBILITY_TOLERANCE * scales.torque
    }

    /// The largest residual relative to its scale.
    pub fn worst_relative(&self, scales: Scales) -> f64 {
        (self.equilibrium / scales.wrench)
            .max(self.friction / scales.force)
            .max(self.torque / scales.torque)
    }
}

/// The unbalanced wrench `G r - w` of world forces in the grasp's frame, in force units:
/// force, then moment about the frame's centre over its length (see [`Residuals::equilibrium`]).
pub fn unbalanced_wrench(problem: &Problem, forces: &[Vector3<f64>]) -> [f64; 6] {
    let frame = Frame::of(problem);
    let load = problem.load();
    let (load_force, load_moment) = frame.moment_over_length(load);
    let mut force = load_force;
    let mut moment = load_moment;
    for (contact, world_force) in problem.contacts().iter().zip(forces) {
        force += world_force;
        moment += frame.arm(&contact.position()).cross(world_force);
    }
    [force.x, force.y, force.z, moment.x, moment.y, moment.z]
}

/// Whether every entry of every force is a finite number.
pub fn all_finite(forces: &[Vector3<f64>]) -> bool {
    forces
        .iter()
        .all(|force| force.iter().all(|value| value.is_finite()))
}

/// How far a world force lies outside its contact's friction cone (eq. 4); 0 inside.
pub fn cone_excess(contact: &crate::model::Contact, force: &Vector3<f64>) -> f64 {
    Coulomb::new(contact.friction().mu()).excess_of(contact.local_force(force))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem_with_jacobian_entry(entry: f64) -> Problem {
        let json = serde_json::json!({
            "contacts": [{
                "position": [0.0, 0.0, 0.0],
                "normal": [0.0, 0.0, 1.0],
                "friction": 0.5,
                "joints": {
                    "jacobian": [[0.0, 0.0], [0.0, 0.0], [entry, -entry]],
                    "torque_min": [-1.0, -1.0],
                    "torque_max": [1.0, 1.0]
                }
            }],
            "load": {"force": [0.0, 0.0, -1.0]}
        });
        crate::parse::problem(&serde_json::to_vec(&json).unwrap()).expect("a valid problem")
    }

    #[test]
    fn numbers_that_are_not_finite_are_written_as_numbers() {
        let residuals = Residuals {
            equilibrium: f64::NAN,
            friction: f64::INFINITY,
            torque: 1.5,
        };
        let json = serde_json::to_value(residuals).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"equilibrium": f64::MAX, "friction": f64::MAX, "torque": 1.5})
        );
        let contact = crate::solution::ContactForce {
            normal_force: f64::NEG_INFINITY,
            tangential: [f64::NAN, 0.0],
            force: [1.0, f64::INFINITY, -2.0],
        };
        let json = serde_json::to_value(contact).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"normal_force": -f64::MAX, "tangential": [f64::MAX, 0.0],
                               "force": [1.0, f64::MAX, -2.0]})
        );
    }

    #[test]
    fn torques_that_overflow_are_never_within_tolerance() {
        // J^T f of 1e308 x 10 overflows f64: the torque and its scale are infinite.
        let problem = problem_with_jacobian_entry(1e308);
        let forces = [Vector3::new(0.0, 0.0, 10.0)];
        let residuals = Residuals::of(&problem, &forces);
        assert_eq!(residuals.torque, f64::MAX);
        assert!(!residuals.within_tolerance(Scales::of(&problem)));
        // The same force through a modest Jacobian is judged as usual.
        let problem = problem_with_jacobian_entry(0.01);
        let residuals = Residuals::of(&problem, &[Vector3::new(0.0, 0.0, 1.0)]);
        assert_eq!(residuals.torque, 0.0);
    }
}
