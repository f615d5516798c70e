//! The grasps tests, benchmarks and examples run on: the paper's examples, and seeded
//! random grasps with contacts on the faces of a box, feasible by construction,
//! infeasible by construction, or drawn freely and certified feasible by the exact solver.
//!
//! A [`feasible`] problem is built backwards: forces are drawn strictly inside their
//! friction cones (and torque limits are set around the torques they cause), and the
//! load is minus the wrench they exert, so at least one valid grasp exists. An
//! [`infeasible`] one puts every contact on a single face and pushes the object the way
//! those fingers push it, which no force in their cones can cancel. A [`certified`] one
//! draws the contacts and the load freely, then tightens the torque limits around the
//! torques the unlimited optimum needs, so that they bind; the exact solver certifies the
//! result optimal, and draws are retried until it does. The EP's tests assert gaps on
//! certified grasps, so their random streams are kept draw for draw.

use nalgebra::{DMatrix, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{InputError, SolveError};
use crate::method::{FrictionModel, Objective};
use crate::model::{
    ContactInput, FrictionInput, JointsInput, LoadInput, MAX_CONTACTS, Problem, ProblemInput,
    joint_torques,
};
use crate::solution::Status;

/// The shipped paper examples, by name: the paper's two grasps, each with isotropic and
/// with orthotropic friction (`examples/<name>.json`).
pub const PAPER_EXAMPLES: [&str; 4] = [
    "paper-ex1-iso",
    "paper-ex1-ortho",
    "paper-ex2-iso",
    "paper-ex2-ortho",
];

/// One of the [`PAPER_EXAMPLES`] by name; `None` for any other name.
pub fn paper_example(name: &str) -> Option<Problem> {
    let json = match name {
        "paper-ex1-iso" => include_str!("../examples/paper-ex1-iso.json"),
        "paper-ex1-ortho" => include_str!("../examples/paper-ex1-ortho.json"),
        "paper-ex2-iso" => include_str!("../examples/paper-ex2-iso.json"),
        "paper-ex2-ortho" => include_str!("../examples/paper-ex2-ortho.json"),
        _ => return None,
    };
    // The shipped examples are valid (tests/core/exact.rs solves every one).
    crate::parse::problem(json.as_bytes()).ok()
}

/// What kind of random grasp to build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioOptions {
    /// Probability that a contact's friction is orthotropic.
    pub orthotropic: f64,
    /// Probability that a finger has joint torque limits.
    pub torque_limited: f64,
}

impl ScenarioOptions {
    /// 30% orthotropic contacts and 30% torque-limited fingers: the default mix, and the
    /// one the EP's tests and benchmarks draw their certified grasps with.
    pub const MIXED: ScenarioOptions = ScenarioOptions {
        orthotropic: 0.3,
        torque_limited: 0.3,
    };
}

impl Default for ScenarioOptions {
    fn default() -> ScenarioOptions {
        ScenarioOptions::MIXED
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
            torsional_friction: None,
            max_normal_force: None,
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

/// A random grasp of `contacts` fingers on the faces of the box holding a random load,
/// certified feasible by the exact solver, for solvers judged against its optimum.
/// Torque-limited fingers get limits that cut into the torques the fingers use without
/// limits (the certify-and-tighten step: solve without joints, tighten each limit to
/// 60-110% of the optimum's torque), so that the limits matter; draws are retried until
/// the tightened grasp is certified optimal. Fails only for a contact count outside
/// `1..=MAX_CONTACTS` or when the conic solver refuses a program.
pub fn certified(
    seed: u64,
    contacts: usize,
    options: ScenarioOptions,
) -> Result<Problem, SolveError> {
    if !(1..=MAX_CONTACTS).contains(&contacts) {
        return Err(InputError::new(
            "contacts",
            format!("a certified grasp has 1 to {MAX_CONTACTS} contacts; asked for {contacts}"),
        )
        .into());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    loop {
        let input = free_draw(&mut rng, contacts, options);
        let Ok(free_problem) = Problem::from_input(&without_joints(&input), MAX_CONTACTS) else {
            continue;
        };
        let Ok(free_solution) = crate::exact::solve(
            &free_problem,
            &crate::exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution) else {
            continue;
        };
        if free_solution.status != Status::Optimal {
            continue;
        }
        let limited = tighten_torque_limits(&mut rng, &input, &free_solution.world_forces());
        let Ok(problem) = Problem::from_input(&limited, MAX_CONTACTS) else {
            continue;
        };
        let solution = crate::exact::solve(
            &problem,
            &crate::exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)?;
        if solution.status == Status::Optimal {
            return Ok(problem);
        }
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
                torsional_friction: None,
                max_normal_force: None,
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

/// A free draw for [`certified`]: per contact a face, a point on it, a tangent, the
/// friction and maybe a 3 x 3 Jacobian with limits too wide to bind; then a load of
/// magnitude 1-10 with a moment of up to 0.3 of it, applied near the centre.
fn free_draw(rng: &mut ChaCha8Rng, contacts: usize, options: ScenarioOptions) -> ProblemInput {
    let contacts = (0..contacts)
        .map(|_| {
            let face = rng.random_range(0..6usize);
            let (axis, side) = FACES[face];
            let (position, normal, tangent) = face_point(rng, axis, side);
            // Drawn in this order (not `random_friction`'s) to keep the certified grasps'
            // streams.
            let mu: f64 = rng.random_range(0.3..1.0);
            let friction = if rng.random::<f64>() < options.orthotropic {
                FrictionInput::Orthotropic(vec![mu, rng.random_range(0.3..1.0)])
            } else {
                FrictionInput::Isotropic(mu)
            };
            let joints = (rng.random::<f64>() < options.torque_limited).then(|| JointsInput {
                jacobian: (0..3)
                    .map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect())
                    .collect(),
                torque_min: vec![-1e9; 3],
                torque_max: vec![1e9; 3],
            });
            ContactInput {
                position,
                normal,
                tangent: Some(tangent),
                friction,
                torsional_friction: None,
                max_normal_force: None,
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

/// A uniformly random direction: rejection-sampled from the cube, away from its centre.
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

fn without_joints(input: &ProblemInput) -> ProblemInput {
    let mut free = input.clone();
    for contact in &mut free.contacts {
        contact.joints = None;
    }
    free
}

/// Limits each torque of a limited finger to between 60% and 110% of the torque the
/// unlimited optimum's world `forces` need (the sign kept), so some limits bind.
fn tighten_torque_limits(
    rng: &mut ChaCha8Rng,
    input: &ProblemInput,
    forces: &[Vector3<f64>],
) -> ProblemInput {
    let mut limited = input.clone();
    for (contact, force) in limited.contacts.iter_mut().zip(forces) {
        let Some(joints) = contact.joints.as_mut() else {
            continue;
        };
        let force = [force.x, force.y, force.z];
        let torques = input_torques(&joints.jacobian, &force);
        for (joint, &torque) in torques.iter().enumerate() {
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

/// The joint torques `J^T f` of a world force through a Jacobian given as rows of JSON
/// (3 rows, one entry per joint), by the model's one [`joint_torques`].
fn input_torques(jacobian: &[Vec<f64>], force: &[f64]) -> Vec<f64> {
    let joints = jacobian.first().map_or(0, Vec::len);
    let matrix = DMatrix::from_fn(3, joints, |row, joint| jacobian[row][joint]);
    let torques = joint_torques(&matrix, &Vector3::new(force[0], force[1], force[2]));
    torques.iter().copied().collect()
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
    let torques = input_torques(&jacobian, force);
    let mut torque_min = Vec::with_capacity(joint_count);
    let mut torque_max = Vec::with_capacity(joint_count);
    for &torque in &torques {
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

/// The same physics in other units: every length times `length`, every force times
/// `force` (so torques and torque limits by both; Jacobians are lengths). The property
/// tests of unit invariance compare a problem's answer with this one's.
pub fn rescaled(input: &ProblemInput, length: f64, force: f64) -> ProblemInput {
    let mut scaled = input.clone();
    let times = |values: &mut Vec<f64>, factor: f64| values.iter_mut().for_each(|v| *v *= factor);
    for contact in &mut scaled.contacts {
        times(&mut contact.position, length);
        if let Some(joints) = &mut contact.joints {
            joints
                .jacobian
                .iter_mut()
                .for_each(|row| times(row, length));
            times(&mut joints.torque_min, length * force);
            times(&mut joints.torque_max, length * force);
        }
    }
    times(&mut scaled.load.force, force);
    if let Some(torque) = &mut scaled.load.torque {
        times(torque, length * force);
    }
    if let Some(point) = &mut scaled.load.point {
        times(point, length);
    }
    scaled
}
