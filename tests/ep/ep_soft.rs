//! The EP on the contact laws of issue 26: soft fingers (torsional friction), normal
//! force limits and frictionless contacts, in all three encodings. The reference is
//! independent of the library's solvers: Clarabel on the conic program written out here
//! from the conventions alone (world units, moments about the mean contact
//! position, the soft-finger cone `|(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)| <= r_n`, the
//! objective `sum r^2 + (tau_n/L)^2`).
//!
//! The EP's answers are judged by the library's residual checks (`feasible`) and by
//! their norm against Clarabel's optimum: the default encoding within 1e-6, `null_space`
//! within 1e-4, each under a 5 s limit (a limit, not a timing: a run stopped by it
//! answers `time_limit` with its best, and is judged the same).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use grasp_force::ep;
use grasp_force::model::ProblemInput;
use grasp_force::request::{Encoding, Method, SolverConfig, SolverInput};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Problem, Solution};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a generated grasp's contacts are changed from the scenario's point contacts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Every contact soft.
    Soft,
    /// Soft and point contacts mixed, with a frictionless one.
    Mixed,
    /// Soft contacts, each with a normal force limit, some of them binding.
    Limited,
}

/// A grasp from the library's seeded generator, made soft, mixed or force-limited by
/// changing its input (the generator knows nothing of the new fields), with a torque
/// about the first contact's normal added to its load: what only torsion holds cheaply.
fn grasp(seed: u64, contacts: usize, kind: Kind) -> Problem {
    let mut input: ProblemInput = scenario::feasible(seed, contacts, ScenarioOptions::default());
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let size = spread(&input);
    for (index, contact) in input.contacts.iter_mut().enumerate() {
        let gamma = size * rng.random_range(0.02..0.2);
        match kind {
            Kind::Soft | Kind::Limited => contact.torsional_friction = Some(gamma),
            Kind::Mixed => match index % 3 {
                0 => contact.torsional_friction = Some(gamma),
                1 => {}
                _ => {
                    contact.friction = grasp_force::model::FrictionInput::Isotropic(0.0);
                    contact.tangent = None;
                }
            },
        }
    }
    let mut problem_input = input.clone();
    let problem = Problem::from_input(&problem_input, 256).expect("valid");
    if kind == Kind::Limited {
        // Limits at 0.6-3 times each contact's normal force at the unlimited optimum:
        // some bind, some do not.
        let free = reference(&problem).expect("the unlimited grasp is feasible");
        for (contact, normal) in problem_input.contacts.iter_mut().zip(&free.normal_forces) {
            let factor = rng.random_range(0.6..3.0);
            contact.max_normal_force = Some((normal * factor).max(1e-3 * free.force_scale));
        }
    }
    let mut problem = Problem::from_input(&problem_input, 256).expect("valid");
    let normal = problem.contacts()[0].normal();
    let load = problem.load();
    let torque = load.torque() + normal * (0.05 * load.force().norm() * size);
    problem = problem.with_load(
        grasp_force::Load::from_input(
            &grasp_force::model::LoadInput {
                force: load.force().as_slice().to_vec(),
                torque: Some(torque.as_slice().to_vec()),
                point: Some(load.point().as_slice().to_vec()),
            },
            "load",
        )
        .expect("a finite load"),
    );
    problem
}

fn spread(input: &ProblemInput) -> f64 {
    let count = input.contacts.len() as f64;
    let centre = input
        .contacts
        .iter()
        .fold(Vector3::zeros(), |sum, contact| {
            sum + Vector3::from_row_slice(&contact.position)
        })
        / count;
    input
        .contacts
        .iter()
        .map(|contact| (Vector3::from_row_slice(&contact.position) - centre).norm())
        .fold(0.0, f64::max)
}

/// Clarabel's optimum of the program.
struct Reference {
    norm: f64,
    normal_forces: Vec<f64>,
    force_scale: f64,
}

/// The grasp problem written out for Clarabel: per contact the variables `r_n`, then
/// `r_t1, r_t2` unless frictionless, then `tau_n` if soft; `minimise 1/2 (sum r^2 + sum
/// (tau_n/L)^2)` subject to equilibrium (moments about the mean contact position), the
/// cones, the force limits and the joint limits. Written in units that make it well
/// conditioned for Clarabel (a standard scaling, not the library's code): forces over
/// `F`, the larger of the load's force and its moment about the centre over `L`, and
/// torsions over `F L`, so that the objective is the plain `1/2 |x|^2`. `None` unless
/// Clarabel solves it to its tight tolerances.
fn reference(problem: &Problem) -> Option<Reference> {
    let contacts = problem.contacts();
    let count = contacts.len() as f64;
    let centre = contacts
        .iter()
        .fold(Vector3::zeros(), |sum, contact| sum + contact.position())
        / count;
    let length = contacts
        .iter()
        .map(|contact| (contact.position() - centre).norm())
        .fold(0.0, f64::max);
    assert!(length > 0.0, "the generated grasps have a spread");
    let load = problem.load();
    let moment = (load.point() - centre).cross(&load.force()) + load.torque();
    let unit = load.force().norm().max(moment.norm() / length);
    assert!(unit > 0.0, "the generated loads are not zero");
    // The columns: (contact, component) with component 0 normal, 1-2 tangential, 3 torsion.
    let mut columns = Vec::new();
    for (index, contact) in contacts.iter().enumerate() {
        columns.push((index, 0));
        if !contact.friction().is_frictionless() {
            columns.extend([(index, 1), (index, 2)]);
        }
        if contact.is_soft() {
            columns.push((index, 3));
        }
    }
    let n = columns.len();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    // Equilibrium: sum f + F = 0, sum (p - c) x f + tau n + (q - c) x F + T = 0, the
    // moment rows over L.
    for axis in 0..6 {
        let mut row = vec![0.0; n];
        for (column, &(index, component)) in columns.iter().enumerate() {
            let contact = &contacts[index];
            let direction = match component {
                0 => contact.normal(),
                1 => contact.tangent(),
                2 => contact.bitangent(),
                _ => Vector3::zeros(),
            };
            row[column] = if axis < 3 {
                direction[axis]
            } else if component == 3 {
                contact.normal()[axis - 3]
            } else {
                ((contact.position() - centre) / length).cross(&direction)[axis - 3]
            };
        }
        rows.push(row);
        b.push(if axis < 3 {
            -load.force()[axis] / unit
        } else {
            -moment[axis - 3] / (unit * length)
        });
    }
    cones.push(SupportedConeT::ZeroConeT(6));
    // The cones: s = (r_n, r_t1/mu_1, r_t2/mu_2, tau_n/gamma) = -A x in the second-order
    // cone; a frictionless contact's r_n >= 0.
    for (index, contact) in contacts.iter().enumerate() {
        let mine: Vec<(usize, usize)> = columns
            .iter()
            .enumerate()
            .filter(|(_, (owner, _))| *owner == index)
            .map(|(column, (_, component))| (column, *component))
            .collect();
        let [mu_1, mu_2] = contact.friction().mu();
        for &(column, component) in &mine {
            let mut row = vec![0.0; n];
            row[column] = -match component {
                0 => 1.0,
                1 => 1.0 / mu_1,
                2 => 1.0 / mu_2,
                _ => length / contact.torsional_friction(),
            };
            rows.push(row);
            b.push(0.0);
        }
        cones.push(if mine.len() == 1 {
            SupportedConeT::NonnegativeConeT(1)
        } else {
            SupportedConeT::SecondOrderConeT(mine.len())
        });
    }
    // The force limits r_n <= F and the joint limits on J^T f.
    let mut inequalities = 0;
    for (index, contact) in contacts.iter().enumerate() {
        let first = columns
            .iter()
            .position(|&(owner, _)| owner == index)
            .unwrap();
        if let Some(limit) = contact.max_normal_force() {
            let mut row = vec![0.0; n];
            row[first] = 1.0;
            rows.push(row);
            b.push(limit / unit);
            inequalities += 1;
        }
        if let Some(joints) = contact.joints() {
            for joint in 0..joints.joint_count() {
                let mut row = vec![0.0; n];
                for (column, &(owner, component)) in columns.iter().enumerate() {
                    if owner != index || component == 3 {
                        continue;
                    }
                    let direction = match component {
                        0 => contact.normal(),
                        1 => contact.tangent(),
                        _ => contact.bitangent(),
                    };
                    row[column] = joints.torques(&direction)[joint];
                }
                let negative: Vec<f64> = row.iter().map(|value| -value).collect();
                rows.push(row);
                b.push(joints.torque_max()[joint] / unit);
                rows.push(negative);
                b.push(-joints.torque_min()[joint] / unit);
                inequalities += 2;
            }
        }
    }
    if inequalities > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(inequalities));
    }
    let p_rows: Vec<Vec<f64>> = (0..n)
        .map(|row| {
            let mut entries = vec![0.0; n];
            entries[row] = 1.0;
            entries
        })
        .collect();
    let p = CscMatrix::from(p_rows.iter().map(|row| row.iter()));
    let a = CscMatrix::from(rows.iter().map(|row| row.iter()));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_ktratio(1e-8)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &vec![0.0; n], &a, &b, &cones, settings).ok()?;
    solver.solve();
    let solution = &solver.solution;
    if !matches!(solution.status, SolverStatus::Solved) {
        return None;
    }
    let x = &solution.x;
    let total: f64 = x.iter().map(|value| value * value).sum();
    let normal_forces = contacts
        .iter()
        .enumerate()
        .map(|(index, _)| {
            let first = columns
                .iter()
                .position(|&(owner, _)| owner == index)
                .unwrap();
            x[first] * unit
        })
        .collect();
    Some(Reference {
        norm: total.sqrt() * unit,
        normal_forces,
        force_scale: unit,
    })
}

fn config(encoding: Option<Encoding>, seed: u64) -> SolverConfig {
    let input = SolverInput {
        method: Some(Method::Ep),
        encoding,
        seed: Some(seed),
        time_limit_ms: Some(5000),
        ..Default::default()
    };
    SolverConfig::from_input(&input, "solver").expect("valid settings")
}

/// The answer's torsions, and the norm the objective `total` gives its numbers.
fn recomputed_norm(problem: &Problem, solution: &Solution) -> f64 {
    let contacts = problem.contacts();
    let count = contacts.len() as f64;
    let centre = contacts
        .iter()
        .fold(Vector3::zeros(), |sum, contact| sum + contact.position())
        / count;
    let length = contacts
        .iter()
        .map(|contact| (contact.position() - centre).norm())
        .fold(0.0, f64::max);
    solution
        .contacts
        .iter()
        .map(|answer| {
            let torsion = answer.torsion.unwrap_or(0.0) / length;
            answer.normal_force.powi(2)
                + answer.tangential[0].powi(2)
                + answer.tangential[1].powi(2)
                + torsion * torsion
        })
        .sum::<f64>()
        .sqrt()
}

/// Runs `encoding` on generated grasps of `kind` and judges each answer.
fn reaches_the_optimum(kind: Kind, encoding: Option<Encoding>, tolerance: f64, seeds: u64) {
    let mut worst: f64 = 0.0;
    let mut judged = 0;
    for seed in 0..seeds {
        let contacts = 3 + (seed as usize * 5) % 14;
        let problem = grasp(seed, contacts, kind);
        let Some(reference) = reference(&problem) else {
            // A limit or the added torque made this draw infeasible: Clarabel says so, and
            // the infeasible cases are the exact solver's to certify.
            continue;
        };
        let label = format!("{kind:?} {encoding:?} seed {seed}, {contacts} contacts");
        let solution = ep::solve(&problem, &config(encoding, seed)).expect("the EP runs");
        assert!(
            solution.feasible,
            "{label}: not feasible, {:?}",
            solution.residuals
        );
        assert!(
            (solution.norm - recomputed_norm(&problem, &solution)).abs() <= 1e-9 * solution.norm,
            "{label}: the norm is the objective's of the forces and torsions reported"
        );
        for (contact, answer) in problem.contacts().iter().zip(&solution.contacts) {
            assert_eq!(
                answer.torsion.is_some(),
                contact.is_soft(),
                "{label}: torsion reported exactly for the soft fingers"
            );
        }
        let gap = (solution.norm - reference.norm) / reference.norm;
        assert!(gap >= -1e-7, "{label}: below the optimum by {gap:e}");
        assert!(
            gap <= tolerance,
            "{label}: gap {gap:e} above {tolerance:e} ({:?})",
            solution.status
        );
        worst = worst.max(gap);
        judged += 1;
    }
    println!("{kind:?} {encoding:?}: {judged} of {seeds} grasps feasible, worst gap {worst:e}");
    assert!(
        2 * judged >= seeds,
        "{kind:?}: only {judged} of {seeds} draws were feasible"
    );
}

#[test]
fn the_default_encoding_reaches_the_soft_optimum_within_1e_6() {
    reaches_the_optimum(Kind::Soft, None, 1e-6, 8);
}

#[test]
fn the_default_encoding_reaches_the_mixed_optimum_within_1e_6() {
    reaches_the_optimum(Kind::Mixed, None, 1e-6, 8);
}

#[test]
fn the_default_encoding_reaches_the_force_limited_optimum_within_1e_6() {
    reaches_the_optimum(Kind::Limited, None, 1e-6, 8);
}

#[test]
fn null_space_reaches_the_soft_optimum_within_1e_4() {
    reaches_the_optimum(Kind::Soft, Some(Encoding::NullSpace), 1e-4, 6);
}

#[test]
fn null_space_reaches_the_mixed_and_limited_optima_within_1e_4() {
    reaches_the_optimum(Kind::Mixed, Some(Encoding::NullSpace), 1e-4, 4);
    reaches_the_optimum(Kind::Limited, Some(Encoding::NullSpace), 1e-4, 4);
}

/// The paper's encoding decodes the tangential forces and torsions as the least-norm
/// ones: its answers are feasible and their norms are the forces' own, never below the
/// optimum (it is not held to a gap: on point contacts it stops at 2-12 %, docs/paper.md).
#[test]
fn the_papers_encoding_answers_soft_grasps_feasibly() {
    for seed in 0..4 {
        let problem = grasp(seed, 3 + seed as usize, Kind::Mixed);
        let Some(reference) = reference(&problem) else {
            continue;
        };
        let solution = ep::solve(&problem, &config(Some(Encoding::Normal), seed)).unwrap();
        let label = format!("seed {seed}");
        assert!(
            (solution.norm - recomputed_norm(&problem, &solution)).abs() <= 1e-9 * solution.norm,
            "{label}"
        );
        if solution.feasible {
            assert!(solution.norm >= reference.norm * (1.0 - 1e-7), "{label}");
        }
    }
}

/// The shipped soft pinch: held by torsion under every encoding, and the answer the
/// same under a translation by 1e4 grasp sizes, a rotation and a change of units.
#[test]
fn the_soft_pinch_is_held_by_every_encoding_and_invariantly() {
    let text = include_str!("../../examples/soft-pinch.json");
    let input: ProblemInput = serde_json::from_str(text).unwrap();
    let problem = Problem::from_input(&input, 256).unwrap();
    let pinch = reference(&problem).expect("the soft pinch holds");
    for (encoding, tolerance) in [
        (None, 1e-6),
        (Some(Encoding::Dual), 1e-6),
        (Some(Encoding::NullSpace), 1e-4),
    ] {
        let solution = ep::solve(&problem, &config(encoding, 1)).unwrap();
        assert!(solution.feasible, "{encoding:?}");
        let gap = (solution.norm - pinch.norm) / pinch.norm;
        assert!(
            (-1e-7..=tolerance).contains(&gap),
            "{encoding:?}: gap {gap:e}"
        );
        let torsions: Vec<f64> = solution
            .contacts
            .iter()
            .map(|c| c.torsion.unwrap())
            .collect();
        // Each finger twists against the load's torque about the pinch axis, +x.
        assert!(torsions[0] < 0.0 && torsions[1] > 0.0, "{torsions:?}");
    }
    // Moved 1e4 sizes away, turned, and in millimetres and millinewtons: the same
    // optimum (in the new units) and the default EP's gap still within 1e-6.
    let rotation = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 0.7);
    let offset = Vector3::new(1e4 * 0.06, -2e4 * 0.06, 0.5e4 * 0.06);
    let (metres, newtons) = (1e3, 1e3);
    let turn = |v: &[f64]| (rotation * Vector3::from_row_slice(v)).as_slice().to_vec();
    let mut moved = input.clone();
    for contact in &mut moved.contacts {
        let position = rotation * Vector3::from_row_slice(&contact.position) + offset;
        contact.position = (position * metres).as_slice().to_vec();
        contact.normal = turn(&contact.normal);
        contact.torsional_friction = contact.torsional_friction.map(|gamma| gamma * metres);
        contact.max_normal_force = contact.max_normal_force.map(|limit| limit * newtons);
    }
    let load = &input.load;
    let point = rotation * Vector3::from_row_slice(load.point.as_deref().unwrap()) + offset;
    moved.load.force = turn(&load.force).iter().map(|f| f * newtons).collect();
    moved.load.torque = Some(
        turn(load.torque.as_deref().unwrap())
            .iter()
            .map(|t| t * newtons * metres)
            .collect(),
    );
    moved.load.point = Some((point * metres).as_slice().to_vec());
    let moved = Problem::from_input(&moved, 256).unwrap();
    let moved_reference = reference(&moved).expect("the moved pinch holds");
    assert!(
        (moved_reference.norm / newtons - pinch.norm).abs() <= 1e-6 * pinch.norm,
        "{} vs {}",
        moved_reference.norm / newtons,
        pinch.norm
    );
    let solution = ep::solve(&moved, &config(None, 1)).unwrap();
    assert!(solution.feasible);
    let gap = (solution.norm - moved_reference.norm) / moved_reference.norm;
    assert!((-1e-7..=1e-6).contains(&gap), "moved: gap {gap:e}");
}

/// Without its torsional friction the pinch cannot hold its torque (Clarabel finds no
/// solution), and the EP says so: not feasible, the exact solver's `infeasible` with
/// its checked certificate.
#[test]
fn point_contacts_cannot_hold_the_pinch() {
    let text = include_str!("../../examples/soft-pinch.json");
    let mut input: ProblemInput = serde_json::from_str(text).unwrap();
    for contact in &mut input.contacts {
        contact.torsional_friction = None;
    }
    let problem = Problem::from_input(&input, 256).unwrap();
    assert!(
        reference(&problem).is_none(),
        "Clarabel solves no such grasp"
    );
    let solution = ep::solve(&problem, &config(None, 1)).unwrap();
    assert_eq!(solution.status, grasp_force::Status::Infeasible);
    assert!(!solution.feasible);
    let certificate = solution
        .closest
        .as_ref()
        .and_then(|closest| closest.certificate.as_ref())
        .expect("a checked certificate");
    // Its direction is the moment about the pinch axis.
    let direction = certificate.direction;
    let size = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
    assert!(direction[3].abs() > 0.5 * size, "{direction:?}");
}
