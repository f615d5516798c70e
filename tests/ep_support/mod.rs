//! Shared by the EP tests, the EP benchmark and the EP table example: the paper's
//! examples, and random grasps that are certainly feasible (the exact solver proves it).

#![allow(dead_code)]

use grasp_force::model::{ContactInput, FrictionInput, JointsInput, LoadInput, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::{Problem, Status, exact};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const PAPER_EXAMPLES: [&str; 4] = [
    "paper-ex1-iso",
    "paper-ex1-ortho",
    "paper-ex2-iso",
    "paper-ex2-ortho",
];

/// One of the shipped paper examples by name (`paper-ex1-iso`).
pub fn paper_example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(&path).expect("the paper examples ship with the crate");
    grasp_force::parse::problem(&bytes).expect("the paper examples are valid")
}

/// What a random grasp may contain.
#[derive(Debug, Clone, Copy)]
pub struct Mix {
    /// Probability that a contact's friction is orthotropic.
    pub orthotropic: f64,
    /// Probability that a finger has joint-torque limits.
    pub torque_limited: f64,
}

pub const MIXED: Mix = Mix {
    orthotropic: 0.3,
    torque_limited: 0.3,
};

/// A random grasp of `contacts` fingers on the faces of the cube [-1, 1]^3 holding a
/// random load, that the exact solver certifies feasible (draws are retried until it
/// does). Torque-limited fingers get limits that cut into the torques the fingers use
/// without limits, so that the limits matter; the retry keeps the grasp feasible.
pub fn random_feasible_grasp(seed: u64, contacts: usize, mix: Mix) -> Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    loop {
        let input = random_input(&mut rng, contacts, mix);
        let free = strip_joints(&input);
        let Ok(free_problem) = Problem::from_input(&free, 256) else {
            continue;
        };
        let Ok(free_solution) = exact::solve(&free_problem, Objective::Total, FrictionModel::Cone)
        else {
            continue;
        };
        if free_solution.status != Status::Optimal {
            continue;
        }
        let limited = limit_torques(&mut rng, &input, &free_solution.world_forces());
        let problem = Problem::from_input(&limited, 256).expect("generated inputs are valid");
        let solution = exact::solve(&problem, Objective::Total, FrictionModel::Cone)
            .expect("the exact solver runs");
        if solution.status == Status::Optimal {
            return problem;
        }
    }
}

fn random_input(rng: &mut ChaCha8Rng, contacts: usize, mix: Mix) -> ProblemInput {
    let contacts = (0..contacts)
        .map(|_| {
            let face = rng.random_range(0..6usize);
            let axis = face / 2;
            let side = if face % 2 == 0 { 1.0 } else { -1.0 };
            let mut position = [0.0; 3];
            for (index, value) in position.iter_mut().enumerate() {
                *value = if index == axis {
                    side
                } else {
                    rng.random_range(-0.9..0.9)
                };
            }
            let mut normal = [0.0; 3];
            normal[axis] = -side;
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let (first, second) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut tangent = [0.0; 3];
            tangent[first] = angle.cos();
            tangent[second] = angle.sin();
            let mu: f64 = rng.random_range(0.3..1.0);
            let friction = if rng.random::<f64>() < mix.orthotropic {
                FrictionInput::Orthotropic(vec![mu, rng.random_range(0.3..1.0)])
            } else {
                FrictionInput::Isotropic(mu)
            };
            let joints = (rng.random::<f64>() < mix.torque_limited).then(|| JointsInput {
                jacobian: (0..3)
                    .map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect())
                    .collect(),
                torque_min: vec![-1e9; 3],
                torque_max: vec![1e9; 3],
            });
            ContactInput {
                position: position.to_vec(),
                normal: normal.to_vec(),
                tangent: Some(tangent.to_vec()),
                friction,
                joints,
            }
        })
        .collect();
    let magnitude = rng.random_range(1.0..10.0);
    let direction = random_unit(rng);
    ProblemInput {
        contacts,
        load: LoadInput {
            force: direction.iter().map(|d| d * magnitude).collect(),
            torque: Some(
                random_unit(rng)
                    .iter()
                    .map(|d| d * magnitude * rng.random_range(0.0..0.3))
                    .collect(),
            ),
            point: Some((0..3).map(|_| rng.random_range(-0.5..0.5)).collect()),
        },
    }
}

fn random_unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ];
        let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if (0.1..=1.0).contains(&norm) {
            return [v[0] / norm, v[1] / norm, v[2] / norm];
        }
    }
}

fn strip_joints(input: &ProblemInput) -> ProblemInput {
    let mut free = input.clone();
    for contact in &mut free.contacts {
        contact.joints = None;
    }
    free
}

/// Limits each torque of a limited finger to between 60% and 110% of the torque the
/// unlimited optimum needs (the sign kept), so some limits bind.
fn limit_torques(
    rng: &mut ChaCha8Rng,
    input: &ProblemInput,
    forces: &[nalgebra::Vector3<f64>],
) -> ProblemInput {
    let mut limited = input.clone();
    for (contact, force) in limited.contacts.iter_mut().zip(forces) {
        let Some(joints) = contact.joints.as_mut() else {
            continue;
        };
        for joint in 0..3 {
            let torque: f64 = (0..3)
                .map(|row| joints.jacobian[row][joint] * force[row])
                .sum();
            let bound = torque.abs() * rng.random_range(0.6..1.1) + 1e-3;
            if torque >= 0.0 {
                joints.torque_max[joint] = bound;
                joints.torque_min[joint] = -10.0 * bound;
            } else {
                joints.torque_min[joint] = -bound;
                joints.torque_max[joint] = 10.0 * bound;
            }
        }
    }
    limited
}
