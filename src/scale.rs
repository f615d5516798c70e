//! A grasp's scales: how big a grasp and its load are, the one place every solver and the
//! checks measure them.
//!
//! Two measures, each defined once here:
//! - the grasp's size `L`: the farthest contact's Euclidean distance from the origin
//!   ([`grasp_size`]);
//! - the load's force scale `F`: the load's force, or its moment over `L`, whichever is
//!   larger.
//!
//! They serve two purposes. [`Units`] writes a program or a string in pure numbers
//! (forces over `F`, moments over `F L`), so that the exact solver's conic program and the
//! EP's energies are well conditioned whatever units the client uses. [`Scales`] is what
//! the checks judge an answer's residuals against, so that `feasible` means the same at
//! every scale.
//!
//! Moments are about the origin, so `L` grows with the distance of the grasp from the
//! origin, not with its spread; a translation-invariant frame (moments about the grasp's
//! centre) would change these measures here and nowhere else.

use nalgebra::Vector3;

use crate::check::stable_norm;
use crate::model::{Load, Problem};

/// The grasp's size: the farthest contact's Euclidean distance from the origin, as the
/// plain root of the sum of squares (infinite past about 1.3e154, 0 for a grasp at the
/// origin). [`Scales`] and [`Units::of`] measure with it.
pub fn grasp_size(problem: &Problem) -> f64 {
    problem
        .contacts()
        .iter()
        .map(|contact| contact.position().norm())
        .fold(0.0, f64::max)
}

/// The force and length units of a scaled problem: world forces are `force` times the
/// scaled ones, world moments `force * length` times theirs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Units {
    pub force: f64,
    pub length: f64,
}

impl Units {
    /// The EP's units: `L` by [`grasp_size`] (as in [`Scales`], so that scaled tolerances
    /// are no looser than the checks), `F` the load's force or its moment over `L`,
    /// whichever is larger. Norms are plain roots of sums of squares; a measure that is
    /// then zero, subnormal or infinite falls back to 1. Every seeded EP run is pinned
    /// to these bits (tests/ep_pinned.rs).
    pub fn of(problem: &Problem) -> Units {
        let length = grasp_size(problem);
        let length = if length.is_normal() { length } else { 1.0 };
        let force = plain_load_force_scale(problem.load(), length);
        let force = if force.is_normal() { force } else { 1.0 };
        Units { force, length }
    }

    /// The exact solver's units: the same two measures computed so that nothing
    /// overflows for any finite input (a contact at 1e300, a load of 1e-300), so that the
    /// conic program stays well scaled wherever the client's numbers lie. `L` is the
    /// farthest contact's largest coordinate (`|p|_inf`, within a factor sqrt(3) of
    /// [`grasp_size`], which conditions the program as well), `F` by [`stable_norm`];
    /// a measure that is zero or subnormal falls back to 1.
    ///
    /// Why not [`Units::of`]: its plain squares overflow past about 1e154, where it
    /// falls back to 1 and the program's entries would be as large as the input. And the
    /// exact solver's bits are what [`crate::scenario::certified`] tightens torque limits
    /// around, so the grasps the EP's tests assert gaps on depend on these units to the
    /// bit: adopting the Euclidean `L` here changed 46 of 65 such grasps in the 12th
    /// digit of a torque limit.
    pub fn overflow_safe(problem: &Problem) -> Units {
        let length = problem
            .contacts()
            .iter()
            .map(|contact| contact.position().amax())
            .fold(0.0, f64::max);
        let length = if length.is_normal() { length } else { 1.0 };
        let wrench = problem.load().balancing_wrench();
        let force = stable_norm(wrench[..3].iter().copied());
        let moment = stable_norm(wrench[3..].iter().copied());
        let force = force.max(moment / length);
        let force = if force.is_normal() { force } else { 1.0 };
        Units { force, length }
    }
}

/// `max(|force|, |moment| / length)` of the load's balancing wrench, plain roots of sums
/// of squares.
fn plain_load_force_scale(load: &Load, length: f64) -> f64 {
    let wrench = load.balancing_wrench();
    let force = (wrench[0] * wrench[0] + wrench[1] * wrench[1] + wrench[2] * wrench[2]).sqrt();
    let moment = (wrench[3] * wrench[3] + wrench[4] * wrench[4] + wrench[5] * wrench[5]).sqrt();
    force.max(moment / length)
}

/// The scales residuals are judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// The largest of the load's force, its moment over the grasp's size, and the
    /// largest contact force.
    pub force: f64,
    /// The scale of the unbalanced wrench: the force scale times the grasp's size when
    /// that exceeds one (so that moments of a large grasp are judged in proportion).
    pub wrench: f64,
    /// The largest torque limit or joint torque in magnitude.
    pub torque: f64,
}

impl Scales {
    /// The scales for judging `forces` as an answer to `problem`. Never zero, so a
    /// tolerance is always meaningful; a zero load with zero forces judges against the
    /// smallest positive normal f64.
    pub fn of(problem: &Problem, forces: &[Vector3<f64>]) -> Scales {
        let wrench = problem.load().balancing_wrench();
        let load_force = stable_norm(wrench[..3].iter().copied());
        let load_moment = stable_norm(wrench[3..].iter().copied());
        let size = grasp_size(problem);
        let moment_as_force = if size > 0.0 { load_moment / size } else { 0.0 };
        let largest_contact_force = forces
            .iter()
            .map(|f| stable_norm(f.iter().copied()))
            .fold(0.0, f64::max);
        let force = load_force
            .max(moment_as_force)
            .max(largest_contact_force)
            .max(f64::MIN_POSITIVE);
        let mut torque: f64 = f64::MIN_POSITIVE;
        for (contact, force) in problem.contacts().iter().zip(forces) {
            if let Some(joints) = contact.joints() {
                torque = torque
                    .max(joints.torques(force).amax())
                    .max(joints.torque_min().amax())
                    .max(joints.torque_max().amax());
            }
        }
        Scales {
            force: usable_scale(force),
            wrench: usable_scale(force * size.max(1.0)),
            torque: usable_scale(torque),
        }
    }
}

/// A scale a residual can be judged against: an overflowed one (infinite) is capped at
/// f64::MAX, where a residual capped the same way still fails, and an undefined one
/// (NaN, from an overflow in the load's moment) is the strictest, so nothing passes by it.
fn usable_scale(scale: f64) -> f64 {
    if scale.is_nan() {
        f64::MIN_POSITIVE
    } else {
        scale.clamp(f64::MIN_POSITIVE, f64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(position: [f64; 3], force: [f64; 3]) -> Problem {
        let json = serde_json::json!({
            "contacts": [{"position": position, "normal": [0.0, 0.0, 1.0], "friction": 0.5}],
            "load": {"force": force}
        });
        crate::parse::problem(&serde_json::to_vec(&json).unwrap()).expect("a valid problem")
    }

    #[test]
    fn both_units_measure_the_same_grasp_alike() {
        // A contact on an axis: |p|_inf and |p|_2 agree, and so do both units.
        let problem = problem([0.0, -2.0, 0.0], [1.0, 2.0, -2.0]);
        assert_eq!(Units::of(&problem), Units::overflow_safe(&problem));
        assert_eq!(
            Units::of(&problem),
            Units {
                force: 3.0,
                length: 2.0
            }
        );
    }

    #[test]
    fn overflow_safe_units_follow_extreme_inputs() {
        let problem = problem([1e200, 0.0, 0.0], [0.0, 0.0, 3e300]);
        assert_eq!(
            Units::of(&problem),
            Units {
                force: 1.0,
                length: 1.0
            }
        );
        let units = Units::overflow_safe(&problem);
        assert_eq!(units.length, 1e200);
        assert_eq!(units.force, 3e300);
    }
}
