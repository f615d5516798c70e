//! A grasp's scales: how big a grasp and its load are, the one place every solver and the
//! checks measure them.
//!
//! [`Frame`] is the well-posed frame of issue 10: moments about the grasp's centre (the
//! mean contact position), lengths over the grasp's spread about it, forces over the
//! load's force scale in that frame. A problem and its translation, rotation or change
//! of units have the same scaled data to round-off, so the exact solver writes its conic
//! program in it, the EP writes its strings in it, [`crate::certify`] checks every claim
//! in it, and [`Scales`] judges residuals by it: an answer does not depend on where the
//! object frame's origin is. About the origin, a grasp far from it has moment rows
//! dominated by the offset, and its true moments drown in their round-off (a false
//! `infeasible` at 1e4 grasp sizes).

use nalgebra::Vector3;

use crate::model::{Contact, Load, Problem};
use crate::numeric::stable_norm;

/// The frame a grasp is judged in: moments about `centre` (the mean contact position),
/// lengths in units of `length` (the farthest contact from the centre), forces in units
/// of `force` (the load's force, or its moment about the centre over the length,
/// whichever is larger).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub centre: Vector3<f64>,
    pub length: f64,
    pub force: f64,
}

impl Frame {
    pub fn of(problem: &Problem) -> Frame {
        let (centre, spread) = spread_of(problem.contacts());
        // A single contact (or coincident ones) has no spread: the load's distance from
        // it is the only length left, and keeps its moment representable.
        let length = if spread.is_normal() {
            spread
        } else {
            let distance = stable_norm((problem.load().point() - centre).iter().copied());
            if distance.is_normal() { distance } else { 1.0 }
        };
        Frame {
            centre,
            length,
            force: force_unit(problem.load(), &centre, length),
        }
    }

    /// Whether this frame's length is its contacts' spread (not the load's distance, as
    /// for a single contact): then the frame of another load on the same contacts is
    /// [`Frame::for_load`].
    pub(crate) fn length_is_spread(&self, problem: &Problem) -> bool {
        let (centre, spread) = spread_of(problem.contacts());
        spread.is_normal() && centre == self.centre && spread == self.length
    }

    /// The frame of `load` on this frame's contacts, when its length is their spread
    /// ([`Frame::length_is_spread`]): the same centre and length, `load`'s force unit
    /// (what [`Frame::of`] computes, without going over the contacts again).
    pub(crate) fn for_load(&self, load: &Load) -> Frame {
        Frame {
            force: force_unit(load, &self.centre, self.length),
            ..*self
        }
    }

    /// The balancing wrench (what the contact forces must produce) in this frame's
    /// units: force over the force unit, moment about the centre over force unit times
    /// length.
    pub fn scaled_wrench(&self, load: &Load) -> [f64; 6] {
        let (force, moment) = self.moment_over_length(load);
        let mut wrench = [0.0; 6];
        for axis in 0..3 {
            wrench[axis] = -force[axis] / self.force;
            wrench[axis + 3] = -moment[axis] / self.force;
        }
        wrench
    }

    /// The load's force, and its moment about the centre over the length.
    pub fn moment_over_length(&self, load: &Load) -> (Vector3<f64>, Vector3<f64>) {
        moment_about(load, &self.centre, self.length)
    }

    /// A contact's position relative to the centre, over the length.
    pub fn arm(&self, position: &Vector3<f64>) -> Vector3<f64> {
        (position - self.centre) / self.length
    }
}

/// The contacts' mean position and their largest distance from it.
fn spread_of(contacts: &[Contact]) -> (Vector3<f64>, f64) {
    let count = contacts.len().max(1) as f64;
    // Each position divided first: a sum of positions near f64::MAX would overflow.
    let centre = contacts.iter().fold(Vector3::zeros(), |sum, contact| {
        sum + contact.position() / count
    });
    let spread = contacts
        .iter()
        .map(|contact| stable_norm((contact.position() - centre).iter().copied()))
        .fold(0.0, f64::max);
    (centre, spread)
}

/// The force unit of `load` about `centre` with moments over `length`: its force, or
/// its moment over the length, whichever is larger (1 when that is zero or not finite).
fn force_unit(load: &Load, centre: &Vector3<f64>, length: f64) -> f64 {
    let (force, moment) = moment_about(load, centre, length);
    let force = stable_norm(force.iter().copied()).max(stable_norm(moment.iter().copied()));
    if force.is_normal() { force } else { 1.0 }
}

/// The load's force and its moment about `centre` divided by `length`, computed as
/// `((point - centre) / length) x force + torque / length` so that neither overflows
/// where the quotient is representable.
fn moment_about(load: &Load, centre: &Vector3<f64>, length: f64) -> (Vector3<f64>, Vector3<f64>) {
    let arm = (load.point() - centre) / length;
    (
        load.force(),
        arm.cross(&load.force()) + load.torque() / length,
    )
}

/// The scales residuals are judged against: the problem's own (the load and the grasp),
/// never the answer's, so that `feasible` says the residuals are small against what was
/// asked, not against forces the answer chose to make large.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// The load's force scale in the grasp's [`Frame`]: its force, or its moment about the
    /// grasp's centre over the grasp's spread, whichever is larger.
    pub force: f64,
    /// The scale of the unbalanced wrench, which the residual measures in force units
    /// (see `check::Residuals::equilibrium`): the force scale.
    pub wrench: f64,
    /// The largest joint torque the force scale can make: the largest Jacobian column
    /// norm times the force scale.
    pub torque: f64,
}

impl Scales {
    /// The scales for judging an answer to `problem`. Never zero, so a tolerance is always
    /// meaningful; a zero load judges against the frame's fallback unit.
    pub fn of(problem: &Problem) -> Scales {
        let force = Frame::of(problem).force;
        let mut lever: f64 = 0.0;
        for joints in problem
            .contacts()
            .iter()
            .filter_map(|contact| contact.joints())
        {
            for column in joints.jacobian().column_iter() {
                lever = lever.max(stable_norm(column.iter().copied()));
            }
        }
        Scales {
            force: usable_scale(force),
            wrench: usable_scale(force),
            torque: usable_scale(lever * force),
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
    fn the_frame_is_about_the_grasps_centre() {
        // One contact: the centre is the contact, the length falls back to the load
        // point's distance from it, and the load's moment about the contact joins the
        // force scale.
        let problem = problem([5.0, -2.0, 0.0], [0.0, 3.0, 4.0]);
        let frame = Frame::of(&problem);
        assert_eq!(frame.centre, Vector3::new(5.0, -2.0, 0.0));
        assert!((frame.length - 29f64.sqrt()).abs() <= 1e-15 * frame.length);
        // Moment of (0, 3, 4) at the origin about (5, -2, 0): (-5, 2, 0) x (0, 3, 4).
        let moment: Vector3<f64> = Vector3::new(-5.0, 2.0, 0.0).cross(&Vector3::new(0.0, 3.0, 4.0));
        assert!(
            (frame.force - (moment.norm() / 29f64.sqrt()).max(5.0)).abs() <= 1e-12 * frame.force
        );
    }

    /// Another load's frame on the same contacts, without going over them again, is the
    /// frame `Frame::of` finds (bit for bit) when the length is the contacts' spread; a
    /// single contact's length is the load's distance, which `length_is_spread` says.
    #[test]
    fn another_loads_frame_is_the_frame_of_the_problem_with_it() {
        for seed in 0..40 {
            let input =
                crate::scenario::feasible(seed, 2 + (seed % 7) as usize, Default::default());
            let grasp = Problem::from_input(&input, 64).expect("valid");
            let frame = Frame::of(&grasp);
            assert!(frame.length_is_spread(&grasp), "seed {seed}");
            for factor in [0.3, 1.0, 2.5, 1e6] {
                let load = grasp.load().scaled(factor).expect("finite");
                let moved = grasp.with_load(load);
                assert_eq!(
                    frame.for_load(moved.load()),
                    Frame::of(&moved),
                    "seed {seed}"
                );
            }
        }
        let single = problem([5.0, -2.0, 0.0], [0.0, 3.0, 4.0]);
        assert!(!Frame::of(&single).length_is_spread(&single));
    }

    #[test]
    fn the_frame_follows_extreme_inputs_without_overflow() {
        let problem = problem([1e200, 0.0, 0.0], [0.0, 0.0, 3e300]);
        let frame = Frame::of(&problem);
        assert_eq!(frame.length, 1e200);
        assert!(frame.force.is_finite() && frame.force >= 3e300);
    }
}
