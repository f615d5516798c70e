//! The evidence every answer carries: residuals computed from the returned forces alone,
//! independently of whichever solver produced them.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::cone::{ContactCone, Coulomb, Frictionless, NormalLimit, SoftFinger};
use crate::model::{Contact, Problem};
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
    /// The worst `max(0, ||(r_t1/mu_1, r_t2/mu_2)|| - r_n)` over the contacts; for a soft
    /// finger `max(0, ||(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)|| - r_n)` (torsion included);
    /// for a frictionless contact the size of its tangential force `||(r_t1, r_t2)||`
    /// (or the pull `-r_n`, whichever is larger).
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub friction: f64,
    /// The worst excess of a joint torque over its limit, `max(0, J^T f - tau_max, tau_min - J^T f)`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub torque: f64,
    /// The worst excess of a normal force over its contact's `max_normal_force`,
    /// `max(0, r_n - F)`, in force units; present only when a contact has a limit (so an
    /// answer to a grasp without limits is written as before).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::numeric::Saturated::serialize"
    )]
    pub force_limit: Option<f64>,
}

impl Residuals {
    /// The residuals of world contact forces `forces` (one per contact) for `problem`,
    /// with no torsion at any contact.
    pub fn of(problem: &Problem, forces: &[Vector3<f64>]) -> Residuals {
        Residuals::with_torsion(problem, forces, &[])
    }

    /// The residuals of world contact forces `forces` and torsions `torsions` (the
    /// moment `tau_n` about each contact's normal, one per contact; missing ones are 0)
    /// for `problem`.
    pub fn with_torsion(problem: &Problem, forces: &[Vector3<f64>], torsions: &[f64]) -> Residuals {
        let limited = problem
            .contacts()
            .iter()
            .any(|contact| contact.max_normal_force().is_some());
        // NaN would slip through the max() and norms below as 0, passing every tolerance.
        if !all_finite(forces) || torsions.iter().any(|tau| !tau.is_finite()) {
            return Residuals {
                equilibrium: f64::MAX,
                friction: f64::MAX,
                torque: f64::MAX,
                force_limit: limited.then_some(f64::MAX),
            };
        }
        let equilibrium = stable_norm(unbalanced_wrench_with(problem, forces, torsions));
        let mut friction: f64 = 0.0;
        let mut torque: f64 = 0.0;
        let mut force_limit: f64 = 0.0;
        for (index, (contact, force)) in problem.contacts().iter().zip(forces).enumerate() {
            let torsion = torsion_at(torsions, index);
            friction = friction.max(law_excess(contact, force, torsion));
            force_limit = force_limit.max(limit_excess(contact, force));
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
            force_limit: limited.then(|| saturated(force_limit)),
        }
    }

    /// Whether every residual is within [`FEASIBILITY_TOLERANCE`] of its scale.
    pub fn within_tolerance(&self, scales: Scales) -> bool {
        self.equilibrium <= FEASIBILITY_TOLERANCE * scales.wrench
            && self.friction <= FEASIBILITY_TOLERANCE * scales.force
            && self.torque <= FEASIBILITY_TOLERANCE * scales.torque
            && self
                .force_limit
                .is_none_or(|excess| excess <= FEASIBILITY_TOLERANCE * scales.force)
    }

    /// Upper bounds on the exact residuals of `forces` (the check's own round-off
    /// accounted for, as the comment above [`COMPONENT_ROUND_OFF_ULPS`] says): the
    /// equilibrium residual plus the bound on its round-off, and for friction and the
    /// torque limits the worst *signed* excess (negative inside a cone or a limit) plus
    /// the bound on its round-off, at least 0. Within tolerance (the `feasible` of every
    /// answer), they prove the exact residuals are too.
    pub fn exact_upper_bounds(problem: &Problem, forces: &[Vector3<f64>]) -> Residuals {
        Residuals::exact_upper_bounds_with_torsion(problem, forces, &[])
    }

    /// [`Residuals::exact_upper_bounds`] of forces with torsions (see
    /// [`Residuals::with_torsion`]).
    pub fn exact_upper_bounds_with_torsion(
        problem: &Problem,
        forces: &[Vector3<f64>],
        torsions: &[f64],
    ) -> Residuals {
        let computed = Residuals::with_torsion(problem, forces, torsions);
        if !all_finite(forces) || torsions.iter().any(|tau| !tau.is_finite()) {
            return computed;
        }
        let mut friction: f64 = 0.0;
        let mut torque: f64 = 0.0;
        let mut force_limit: f64 = 0.0;
        for (index, (contact, force)) in problem.contacts().iter().zip(forces).enumerate() {
            let torsion = torsion_at(torsions, index);
            let excess = signed_law_excess(contact, force, torsion)
                + law_excess_round_off(contact, force, torsion);
            // (A NaN excess, from an overflow, is no force within its cone.)
            friction = friction.max(if excess.is_nan() { f64::MAX } else { excess });
            if let Some(max) = contact.max_normal_force() {
                let over = contact.normal().dot(force) - max
                    + component_round_off(force)
                    + max * f64::EPSILON;
                force_limit = force_limit.max(if over.is_nan() { f64::MAX } else { over });
            }
            if let Some(joints) = contact.joints() {
                let torques = joints.torques(force);
                for joint in 0..torques.len() {
                    let over = torques[joint] - joints.torque_max()[joint];
                    let under = joints.torque_min()[joint] - torques[joint];
                    let excess = over.max(under) + torque_round_off(joints, joint, force);
                    torque = torque.max(if excess.is_nan() { f64::MAX } else { excess });
                }
            }
        }
        Residuals {
            equilibrium: saturated(
                computed.equilibrium + equilibrium_round_off(problem, forces, torsions),
            ),
            friction: saturated(friction.max(computed.friction)),
            torque: saturated(torque.max(computed.torque)),
            force_limit: computed
                .force_limit
                .map(|computed| saturated(force_limit.max(computed))),
        }
    }

    /// The largest residual relative to its scale.
    pub fn worst_relative(&self, scales: Scales) -> f64 {
        (self.equilibrium / scales.wrench)
            .max(self.friction / scales.force)
            .max(self.torque / scales.torque)
            .max(self.force_limit.unwrap_or(0.0) / scales.force)
    }
}

// The check's own round-off, bounded so that an answer called `feasible` is within
// tolerance exactly (in real arithmetic, on the contact frames the input defines), not
// only as evaluated (`Residuals::exact_upper_bounds`).
//
// The round-off that matters is the friction excess of a small friction coefficient:
// each local component of a force carries an error of a few ulps of `|f|` (the dot
// products, and the stored frame's own rounding of the normalised normal and tangent),
// and the excess divides the tangential ones by `mu`, so it is off by about
// `|f| eps / mu`: 1e-6 of the force scale at `mu` 1e-8 with forces 100 times the load,
// where the tolerance is 1e-9. A force passes then only if its computed excess is that
// far below zero: strictly inside its cone.

/// Ulps of `|f|` a local force component computed from a world force may be off by,
/// against the exact frame of the input: 3 for the dot product, about 5 for the stored
/// normal (scaled, normalised), about 10 for the stored tangent (made orthogonal to the
/// stored normal, normalised) and about 15 for the bitangent (their cross product); the
/// bound doubles their sum to stay a bound whatever the order of the roundings.
const COMPONENT_ROUND_OFF_ULPS: f64 = 64.0;

/// Ulps per term of a sum of `m` products (the unbalanced wrench, a joint's torque):
/// `m + 2` roundings at most per term; the bound takes 4 per term and 8 more.
const SUM_ROUND_OFF_ULPS: f64 = 4.0;

/// The bound on the round-off of the unbalanced wrench of `forces` (see
/// [`Residuals::exact_upper_bounds`]): [`SUM_ROUND_OFF_ULPS`] per term of the sum of
/// the magnitudes of its terms in force units (each force, and its moment about the
/// centre over the length, and the load's), infinite where that is not a number.
fn equilibrium_round_off(problem: &Problem, forces: &[Vector3<f64>], torsions: &[f64]) -> f64 {
    let unit = f64::EPSILON / 2.0;
    let frame = Frame::of(problem);
    let terms = (problem.contacts().len() + 2) as f64;
    let (load_force, load_moment) = frame.moment_over_length(problem.load());
    let mut magnitudes =
        stable_norm(load_force.iter().copied()) + stable_norm(load_moment.iter().copied());
    for (index, (contact, force)) in problem.contacts().iter().zip(forces).enumerate() {
        let size = stable_norm(force.iter().copied());
        let arm = stable_norm(frame.arm(&contact.position()).iter().copied());
        magnitudes += size * (1.0 + arm) + torsion_at(torsions, index).abs() / frame.length;
    }
    let bound = SUM_ROUND_OFF_ULPS * (terms + 8.0) * unit * magnitudes;
    if bound.is_nan() { f64::INFINITY } else { bound }
}

/// A bound on the round-off of [`signed_cone_excess`] of `force` at `contact` (see
/// [`Residuals::exact_upper_bounds`]): [`COMPONENT_ROUND_OFF_ULPS`] of `|f|` on each component, divided by
/// the smaller friction coefficient on the tangential ones.
pub fn cone_excess_round_off(contact: &crate::model::Contact, force: &Vector3<f64>) -> f64 {
    law_excess_round_off(contact, force, 0.0)
}

/// [`cone_excess_round_off`] for any contact law: a frictionless contact's excess (a
/// norm of two components) is off by the components' own round-off; a soft finger's
/// adds its torsion's rounding (a few ulps of `|tau_n|`) over `gamma`.
pub fn law_excess_round_off(contact: &Contact, force: &Vector3<f64>, torsion: f64) -> f64 {
    let size = stable_norm(force.iter().copied());
    if size == 0.0 && torsion == 0.0 {
        return 0.0;
    }
    let ulps = COMPONENT_ROUND_OFF_ULPS * (f64::EPSILON / 2.0);
    let bound = if contact.friction().is_frictionless() {
        2.0 * ulps * size
    } else {
        let [mu_1, mu_2] = contact.friction().mu();
        let mut bound = ulps * size * (1.0 + 1.0 / mu_1.min(mu_2));
        if contact.is_soft() {
            bound += ulps * torsion.abs() / contact.torsional_friction();
        }
        bound
    };
    if bound.is_nan() { f64::INFINITY } else { bound }
}

/// The round-off of one local component of a world force (see
/// [`COMPONENT_ROUND_OFF_ULPS`]).
fn component_round_off(force: &Vector3<f64>) -> f64 {
    let bound =
        COMPONENT_ROUND_OFF_ULPS * (f64::EPSILON / 2.0) * stable_norm(force.iter().copied());
    if bound.is_nan() { f64::INFINITY } else { bound }
}

/// A bound on the round-off of joint `joint`'s torque excess `J^T f - tau_max` (or
/// `tau_min - J^T f`): [`SUM_ROUND_OFF_ULPS`] per term of `sum_k |J_kj f_k|` and of the
/// limit.
fn torque_round_off(joints: &crate::model::Joints, joint: usize, force: &Vector3<f64>) -> f64 {
    let unit = f64::EPSILON / 2.0;
    let terms: f64 = joints
        .jacobian()
        .column(joint)
        .iter()
        .zip(force.iter())
        .map(|(entry, component)| (entry * component).abs())
        .sum();
    let limit = joints.torque_max()[joint]
        .abs()
        .max(joints.torque_min()[joint].abs());
    let bound = SUM_ROUND_OFF_ULPS * 6.0 * unit * (terms + limit);
    if bound.is_nan() { f64::INFINITY } else { bound }
}

/// The unbalanced wrench `G r - w` of world forces in the grasp's frame, in force units:
/// force, then moment about the frame's centre over its length (see [`Residuals::equilibrium`]).
pub fn unbalanced_wrench(problem: &Problem, forces: &[Vector3<f64>]) -> [f64; 6] {
    unbalanced_wrench_with(problem, forces, &[])
}

/// [`unbalanced_wrench`] with each contact's torsion `tau_n` (a moment about its normal,
/// over the frame's length in the moment rows; missing ones are 0).
pub fn unbalanced_wrench_with(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> [f64; 6] {
    let frame = Frame::of(problem);
    let load = problem.load();
    let (load_force, load_moment) = frame.moment_over_length(load);
    let mut force = load_force;
    let mut moment = load_moment;
    for (index, (contact, world_force)) in problem.contacts().iter().zip(forces).enumerate() {
        force += world_force;
        moment += frame.arm(&contact.position()).cross(world_force);
        let torsion = torsion_at(torsions, index);
        if torsion != 0.0 {
            moment += contact.normal() * (torsion / frame.length);
        }
    }
    [force.x, force.y, force.z, moment.x, moment.y, moment.z]
}

/// The torsion of contact `index` in `torsions` (0 when it has none).
pub fn torsion_at(torsions: &[f64], index: usize) -> f64 {
    torsions.get(index).copied().unwrap_or(0.0)
}

/// How far a world force and torsion lie outside their contact's law: the friction
/// cone's excess (eq. 4); a soft finger's, torsion included; a frictionless contact's
/// tangential size. 0 inside. `torsion` counts only at a soft finger: the solvers give
/// other contacts none.
pub fn law_excess(contact: &Contact, force: &Vector3<f64>, torsion: f64) -> f64 {
    signed_law_excess(contact, force, torsion).max(0.0)
}

/// [`law_excess`] without the floor at 0: negative inside the law's set.
pub fn signed_law_excess(contact: &Contact, force: &Vector3<f64>, torsion: f64) -> f64 {
    let local = contact.local_force(force);
    if contact.friction().is_frictionless() {
        let excess = Frictionless.excess(&local);
        // Inside (no tangential force, a push): how far inside, as for a cone.
        return if excess == 0.0 { -local[0] } else { excess };
    }
    if contact.is_soft() {
        let [normal, tangent, bitangent] = local;
        return SoftFinger::new(contact.friction().mu(), contact.torsional_friction())
            .signed_excess_of([normal, tangent, bitangent, torsion]);
    }
    Coulomb::new(contact.friction().mu()).signed_excess_of(local)
}

/// How far a world force's normal component lies above its contact's
/// `max_normal_force`; 0 without a limit.
pub fn limit_excess(contact: &Contact, force: &Vector3<f64>) -> f64 {
    contact.max_normal_force().map_or(0.0, |max| {
        NormalLimit { max }.excess(contact.normal().dot(force))
    })
}

/// Whether every entry of every force is a finite number.
pub fn all_finite(forces: &[Vector3<f64>]) -> bool {
    forces
        .iter()
        .all(|force| force.iter().all(|value| value.is_finite()))
}

/// How far a world force lies outside its contact's friction cone (eq. 4); 0 inside.
pub fn cone_excess(contact: &crate::model::Contact, force: &Vector3<f64>) -> f64 {
    law_excess(contact, force, 0.0)
}

/// [`cone_excess`] without the floor at 0: `||(r_t1/mu_1, r_t2/mu_2)|| - r_n`, negative
/// inside the cone (how far inside, in normal-force units).
pub fn signed_cone_excess(contact: &crate::model::Contact, force: &Vector3<f64>) -> f64 {
    signed_law_excess(contact, force, 0.0)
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
            force_limit: None,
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
            torsion: None,
        };
        let json = serde_json::to_value(contact).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"normal_force": -f64::MAX, "tangential": [f64::MAX, 0.0],
                               "force": [1.0, f64::MAX, -2.0]})
        );
    }

    #[test]
    fn a_force_on_a_tiny_friction_cone_is_feasible_only_strictly_inside_it() {
        // mu 1e-8 and a force of 1e3 on the cone's boundary: the computed excess is
        // round-off (about |f| eps / mu = 1e-5), the tolerance 1e-9; the bound says so.
        let json = serde_json::json!({
            "contacts": [{"position": [0.0, 0.0, 0.0], "normal": [0.3, -0.4, 0.9],
                          "friction": 1e-8}],
            "load": {"force": [0.0, 0.0, -1.0]}
        });
        let problem =
            crate::parse::problem(&serde_json::to_vec(&json).unwrap()).expect("a valid problem");
        let contact = &problem.contacts()[0];
        let on_cone = contact.world_force([1e3, 1e3 * 1e-8, 0.0]);
        let computed = Residuals::of(&problem, &[on_cone]);
        let bounds = Residuals::exact_upper_bounds(&problem, &[on_cone]);
        assert!(bounds.friction > 1e-6, "{bounds:?}");
        assert!(
            bounds.friction > computed.friction,
            "{computed:?} {bounds:?}"
        );
        // Half-way inside, it is inside whatever the round-off.
        let inside = contact.world_force([1e3, 0.5e3 * 1e-8, 0.0]);
        assert_eq!(
            Residuals::exact_upper_bounds(&problem, &[inside]).friction,
            0.0
        );
        // Zero forces are judged exactly: only the load's own terms carry round-off.
        let zero = Residuals::exact_upper_bounds(&problem, &[Vector3::zeros()]);
        assert_eq!(zero.friction, 0.0);
        assert!(zero.equilibrium >= 1.0 && zero.equilibrium <= 1.0 + 1e-13);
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
