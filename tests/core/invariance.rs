//! The same physics gets the same answer (issue 10): translating a whole problem (contacts
//! and load point together) by up to 1e6 times the grasp's size, rotating it, or changing
//! its units changes neither the exact solver's status nor its objective norm (to 1e-9
//! relative, or within the certified interval `[lower_bound, norm]` both answers carry),
//! on generated grasps with friction from 1e-6 to 1e6, torque limits, and infeasible
//! ones. Measured before issue 10 (moments about the origin): 267 of 1,800 transformed
//! problems changed their answer, 229 of them a false `infeasible` at 1e4 and 1e6 sizes.
//!
//! Statuses never contradict (optimal against infeasible); an answer certified in one
//! frame may be `inaccurate` (uncertified, and saying so) in another, rarely (3 of 6,000
//! when measured). Translations also carry the input's own rounding: a coordinate
//! `k` sizes from the origin is off by about `k` ulps relative to the grasp, so their
//! tolerance is 1e-9 + 4e-15 k.
//!
//! The reference is the untransformed problem's own answer: the property is invariance,
//! so no stored value is involved.

use grasp_force::check::FEASIBILITY_TOLERANCE;
use grasp_force::exact;
use grasp_force::model::{FrictionInput, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scale::Frame;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status};
use nalgebra::{Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn solve(input: &ProblemInput, objective: Objective) -> Solution {
    let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
    exact::solve(
        &problem,
        &exact::ExactOptions::new(objective, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .expect("solves")
}

fn map_points(values: &mut [f64], f: impl Fn(Vector3<f64>) -> Vector3<f64>) {
    let mapped = f(Vector3::new(values[0], values[1], values[2]));
    values.copy_from_slice(mapped.as_slice());
}

/// Every position and the load point moved by `offset`.
fn translate(input: &ProblemInput, offset: Vector3<f64>) -> ProblemInput {
    let mut moved = input.clone();
    for contact in &mut moved.contacts {
        map_points(&mut contact.position, |p| p + offset);
    }
    let point = moved.load.point.get_or_insert_with(|| vec![0.0; 3]);
    map_points(point, |p| p + offset);
    moved
}

/// Every vector of the problem rotated by `rotation` (Jacobians are world-frame, so
/// their rows turn with it: `tau = J^T f` is unchanged).
fn rotate(input: &ProblemInput, rotation: &Rotation3<f64>) -> ProblemInput {
    let mut turned = input.clone();
    for contact in &mut turned.contacts {
        map_points(&mut contact.position, |p| rotation * p);
        map_points(&mut contact.normal, |p| rotation * p);
        if let Some(tangent) = &mut contact.tangent {
            map_points(tangent, |p| rotation * p);
        }
        if let Some(joints) = &mut contact.joints {
            let columns = joints.jacobian[0].len();
            for column in 0..columns {
                let mut entries = [0.0; 3];
                for row in 0..3 {
                    entries[row] = joints.jacobian[row][column];
                }
                map_points(&mut entries, |p| rotation * p);
                for row in 0..3 {
                    joints.jacobian[row][column] = entries[row];
                }
            }
        }
    }
    map_points(&mut turned.load.force, |p| rotation * p);
    if let Some(torque) = &mut turned.load.torque {
        map_points(torque, |p| rotation * p);
    }
    if let Some(point) = &mut turned.load.point {
        map_points(point, |p| rotation * p);
    }
    turned
}

/// A generated grasp, with every friction coefficient redrawn log-uniformly in
/// 1e-6..1e6 for some of them (which may make it infeasible: then it tests that).
fn grasp(rng: &mut ChaCha8Rng, seed: u64) -> ProblemInput {
    let contacts = rng.random_range(3..=8);
    let options = ScenarioOptions {
        orthotropic: 0.3,
        torque_limited: 0.3,
    };
    let mut input = match seed % 5 {
        0 => scenario::infeasible(seed, contacts, options),
        _ => scenario::feasible(seed, contacts, options),
    };
    if seed.is_multiple_of(3) {
        for contact in &mut input.contacts {
            let draws: [f64; 3] = [0; 3].map(|_| 10f64.powf(rng.random_range(-6.0..6.0)));
            contact.friction = if rng.random::<f64>() < 0.3 {
                FrictionInput::Orthotropic(vec![draws[0], draws[1]])
            } else {
                FrictionInput::Isotropic(draws[2])
            };
        }
    }
    input
}

fn size(input: &ProblemInput) -> f64 {
    input
        .contacts
        .iter()
        .map(|c| Vector3::new(c.position[0], c.position[1], c.position[2]).norm())
        .fold(0.0, f64::max)
}

/// Status and objective norm (scaled back by `force`) agree; `what` names the transform.
/// How two answers to the same physics compare.
struct Comparison<'a> {
    load_scale: f64,
    /// Relative tolerance on the norms: 1e-9, plus the input's own rounding for a
    /// translation (coordinates `factor` sizes from the origin carry a relative error of
    /// about `factor` ulps in the contacts' arms, which a grasp's conditioning may amplify).
    tolerance: f64,
    /// The transformed problem's forces over the original's.
    force: f64,
    what: String,
    failures: &'a mut Vec<String>,
    /// Answers certified in one frame and reported `inaccurate` (uncertified) in the
    /// other: no contradiction, but counted.
    uncertified: &'a mut usize,
}

impl Comparison<'_> {
    fn check(self, reference: &Solution, other: &Solution) {
        let what = &self.what;
        if reference.status != other.status {
            if reference.status == Status::Inaccurate || other.status == Status::Inaccurate {
                *self.uncertified += 1;
            } else {
                self.failures.push(format!(
                    "{what}: status {:?} became {:?}",
                    reference.status, other.status
                ));
            }
            return;
        }
        if reference.status == Status::Optimal {
            // Each answer certifies that the optimum lies in [lower_bound, norm]: the two
            // must agree to the tolerance, or else their certified intervals overlap.
            let (a, b) = (
                reference.objective_norm(),
                other.objective_norm() / self.force,
            );
            let (low_a, low_b) = (
                reference.lower_bound.unwrap_or(0.0),
                other.lower_bound.unwrap_or(0.0) / self.force,
            );
            let agree = (a - b).abs() <= self.tolerance * a.max(f64::MIN_POSITIVE);
            // Forces within the feasibility tolerance may sit a hair outside the cones,
            // and their norm that hair below the optimum: the intervals overlap to that.
            let slack = FEASIBILITY_TOLERANCE * self.load_scale;
            let overlap = low_a <= b + slack && low_b <= a + slack;
            if !(agree || overlap) {
                self.failures.push(format!(
                    "{what}: norm {a:e} (bound {low_a:e}) became {b:e} (bound {low_b:e})"
                ));
            }
        }
    }
}

#[test]
fn translation_rotation_and_units_change_no_answer() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut failures = Vec::new();
    let mut uncertified = 0;
    let mut statuses = std::collections::BTreeMap::new();
    let cases = 1000;
    for seed in 0..cases {
        let input = grasp(&mut rng, seed);
        let objective = if seed % 2 == 0 {
            Objective::Total
        } else {
            Objective::Normal
        };
        let reference = solve(&input, objective);
        let load_scale =
            Frame::of(&Problem::from_input(&input, MAX_CONTACTS).expect("valid")).force;
        *statuses
            .entry(format!("{:?}", reference.status))
            .or_insert(0) += 1;
        let grasp_size = size(&input).max(1.0);
        for factor in [1e2, 1e4, 1e6] {
            let direction = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let moved = translate(&input, direction * factor * grasp_size);
            Comparison {
                load_scale,
                tolerance: 1e-9 + 4e-15 * factor,
                force: 1.0,
                what: format!("seed {seed}: translated by {factor:e} sizes"),
                failures: &mut failures,
                uncertified: &mut uncertified,
            }
            .check(&reference, &solve(&moved, objective));
        }
        let axis = nalgebra::Unit::new_normalize(Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let rotation =
            Rotation3::from_axis_angle(&axis, rng.random_range(0.0..std::f64::consts::TAU));
        Comparison {
            load_scale,
            tolerance: 1e-9,
            force: 1.0,
            what: format!("seed {seed}: rotated"),
            failures: &mut failures,
            uncertified: &mut uncertified,
        }
        .check(&reference, &solve(&rotate(&input, &rotation), objective));
        for (length, force) in [(1e-3, 1e4), (1e5, 1e-6)] {
            let scaled = scenario::rescaled(&input, length, force);
            Comparison {
                load_scale,
                tolerance: 1e-9,
                force,
                what: format!("seed {seed}: lengths x {length:e}, forces x {force:e}"),
                failures: &mut failures,
                uncertified: &mut uncertified,
            }
            .check(&reference, &solve(&scaled, objective));
        }
    }
    // An answer certified in one frame and not in another is no contradiction, but
    // must stay rare: measured 3 of 6,000.
    assert!(
        uncertified <= cases as usize * 6 / 200,
        "{uncertified} answers certified in one frame only"
    );
    assert!(
        failures.is_empty(),
        "{} of {} transformed problems changed their answer (statuses {statuses:?}):\n{}",
        failures.len(),
        cases * 6,
        failures.join("\n")
    );
}
