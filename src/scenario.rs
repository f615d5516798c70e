//! Seeded random grasp problems for tests, benchmarks and load runs: contacts on the
//! faces of a box, feasible by construction or infeasible by construction.
//!
//! A feasible problem is built backwards: forces are drawn strictly inside their
//! friction cones (and torque limits are set around the torques they cause), and the
//! load is minus the wrench they exert, so at least one valid grasp exists. An
//! infeasible one puts every contact on a single face and pushes the object the way
//! those fingers push it, which no force in their cones can cancel.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::{ContactInput, FrictionInput, JointsInput, LoadInput, ProblemInput};

/// What kind of random grasp to build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioOptions {
    /// Probability that a contact's friction is orthotropic.
    pub orthotropic: f64,
    /// Probability that a finger has joint torque limits.
    pub torque_limited: f64,
}

impl Default for ScenarioOptions {
    fn default() -> ScenarioOptions {
        ScenarioOptions {
            orthotropic: 0.3,
            torque_limited: 0.3,
        }
    }
}

/// The six faces of the box `[-1, 1]^3`: (axis, side) with the inward normal `-side`
/// along `axis`.
const FACES: [(usize, f64); 6] = [
    (0, 1.0),
    (0, -1.0),
    (1, 1.0),
    (1, -1.0),
    (2, 1.0),
    (2, -1.0),
];

/// A random grasp of `contacts` fingers on the box that some forces certainly hold.
pub fn feasible(seed: u64, contacts: usize, options: ScenarioOptions) -> ProblemInput {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut inputs = Vec::with_capacity(contacts);
    let mut wrench = [0.0; 6];
    // Cycle through the faces from a random pair, so that every grasp of two or more
    // contacts has opposing fingers.
    let first_face = 2 * rng.random_range(0..3);
    for index in 0..contacts {
        let (axis, side) = FACES[(first_face + index) % 6];
        let (position, normal, tangent) = face_point(&mut rng, axis, side);
        let friction = random_friction(&mut rng, options);
        let mu = match friction {
            FrictionInput::Isotropic(mu) => [mu, mu],
            FrictionInput::Orthotropic(ref pair) => [pair[0], pair[1]],
        };
        let bitangent = cross(&normal, &tangent);
        // A force strictly inside the cone: tangential at most 90% of the cone's reach.
        let normal_force = rng.random_range(0.5..2.0);
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        let reach = rng.random_range(0.0..0.9) * normal_force;
        let t1 = reach * angle.cos() * mu[0];
        let t2 = reach * angle.sin() * mu[1];
        let force: Vec<f64> = (0..3)
            .map(|k| normal_force * normal[k] + t1 * tangent[k] + t2 * bitangent[k])
            .collect();
        let moment = cross(&position, &force);
        for k in 0..3 {
            wrench[k] += force[k];
            wrench[k + 3] += moment[k];
        }
        let joints =
            (rng.random::<f64>() < options.torque_limited).then(|| joints_around(&mut rng, &force));
        inputs.push(ContactInput {
            position,
            normal,
            tangent: Some(tangent),
            friction,
            joints,
        });
    }
    // Put the load's force at the box centre and its remaining moment in `torque`.
    ProblemInput {
        contacts: inputs,
        load: LoadInput {
            force: wrench[..3].iter().map(|v| -v).collect(),
            torque: Some(wrench[3..].iter().map(|v| -v).collect()),
            point: Some(vec![0.0, 0.0, 0.0]),
        },
    }
}

/// A random grasp that no forces can hold: all fingers on the bottom face pushing up,
/// and a load that pushes the object up too.
pub fn infeasible(seed: u64, contacts: usize, options: ScenarioOptions) -> ProblemInput {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let inputs = (0..contacts)
        .map(|_| {
            let (position, normal, tangent) = face_point(&mut rng, 2, -1.0);
            let friction = random_friction(&mut rng, options);
            ContactInput {
                position,
                normal,
                tangent: Some(tangent),
                friction,
                joints: None,
            }
        })
        .collect();
    let lift = rng.random_range(0.5..5.0);
    ProblemInput {
        contacts: inputs,
        load: LoadInput {
            force: vec![
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                lift,
            ],
            torque: None,
            point: Some(vec![0.0, 0.0, 0.0]),
        },
    }
}

/// A point on a face with its inward normal and a random tangent.
fn face_point(rng: &mut ChaCha8Rng, axis: usize, side: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut position = vec![0.0; 3];
    let mut normal = vec![0.0; 3];
    for k in 0..3 {
        position[k] = if k == axis {
            side
        } else {
            rng.random_range(-0.9..0.9)
        };
    }
    normal[axis] = -side;
    let (first, second) = ((axis + 1) % 3, (axis + 2) % 3);
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    let mut tangent = vec![0.0; 3];
    tangent[first] = angle.cos();
    tangent[second] = angle.sin();
    (position, normal, tangent)
}

fn random_friction(rng: &mut ChaCha8Rng, options: ScenarioOptions) -> FrictionInput {
    if rng.random::<f64>() < options.orthotropic {
        FrictionInput::Orthotropic(vec![rng.random_range(0.3..1.0), rng.random_range(0.3..1.0)])
    } else {
        FrictionInput::Isotropic(rng.random_range(0.3..1.0))
    }
}

/// A random 3 x k Jacobian with limits that the finger's constructed force satisfies
/// with margin, but tight enough to bind at the optimum now and then.
fn joints_around(rng: &mut ChaCha8Rng, force: &[f64]) -> JointsInput {
    let joint_count = rng.random_range(1..=3);
    let jacobian: Vec<Vec<f64>> = (0..3)
        .map(|_| {
            (0..joint_count)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let mut torque_min = Vec::with_capacity(joint_count);
    let mut torque_max = Vec::with_capacity(joint_count);
    for joint in 0..joint_count {
        let torque: f64 = (0..3).map(|row| jacobian[row][joint] * force[row]).sum();
        let margin = 0.05 + 0.3 * torque.abs() * rng.random::<f64>();
        torque_min.push(torque - margin - rng.random_range(0.0..0.5));
        torque_max.push(torque + margin);
    }
    JointsInput {
        jacobian,
        torque_min,
        torque_max,
    }
}

fn cross(a: &[f64], b: &[f64]) -> Vec<f64> {
    vec![
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
