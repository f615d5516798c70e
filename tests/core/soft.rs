//! Soft fingers, frictionless contacts and normal force limits in the exact solver,
//! against Clarabel run independently on a program written here from the issue's
//! definitions (world forces, moments about the mean contact position, the objective
//! `sum |f_i|^2 + (tau_i / L)^2`), not from the solver's program builder; with the
//! certificates checked from the problem alone.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use grasp_force::exact::{ExactOptions, solve};
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::{FrictionInput, ProblemInput};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Problem, Solution, Status, parse};
use nalgebra::Vector3;
use serde_json::{Value, json};

use crate::kkt_support::kkt_violation;

fn problem_of(input: &ProblemInput) -> Problem {
    Problem::from_input(input, 256).expect("a valid problem")
}

fn problem(body: Value) -> Problem {
    parse::problem(&serde_json::to_vec(&body).unwrap()).expect("a valid problem")
}

fn exact(problem: &Problem, objective: Objective) -> (Solution, grasp_force::exact::Certificate) {
    solve(problem, &ExactOptions::new(objective, FrictionModel::Cone)).expect("the solve runs")
}

/// The reference: Clarabel's answer to the grasp written from the definitions.
struct Reference {
    status: SolverStatus,
    norm: f64,
    forces: Vec<Vector3<f64>>,
    torsions: Vec<f64>,
}

fn mean_and_length(problem: &Problem) -> (Vector3<f64>, f64) {
    let n = problem.contacts().len() as f64;
    let centre = problem
        .contacts()
        .iter()
        .fold(Vector3::zeros(), |sum, contact| {
            sum + contact.position() / n
        });
    let length = problem
        .contacts()
        .iter()
        .map(|contact| (contact.position() - centre).norm())
        .fold(0.0, f64::max);
    (centre, length)
}

fn reference(problem: &Problem, objective: Objective) -> Reference {
    let contacts = problem.contacts();
    let (centre, length) = mean_and_length(problem);
    let soft: Vec<usize> = (0..contacts.len())
        .filter(|&i| contacts[i].is_soft())
        .collect();
    let columns = 3 * contacts.len() + soft.len();
    let torsion_column = |i: usize| {
        soft.iter()
            .position(|&j| j == i)
            .map(|k| 3 * contacts.len() + k)
    };
    // Rows by cone: (entries, rhs).
    type Row = (Vec<(usize, f64)>, f64);
    let mut zero: Vec<Row> = Vec::new();
    let mut nonnegative: Vec<Row> = Vec::new();
    let mut cones: Vec<(usize, Vec<Row>)> = Vec::new();
    let load = problem.load();
    let moment = (load.point() - centre).cross(&load.force()) + load.torque();
    for axis in 0..3 {
        zero.push((
            (0..contacts.len()).map(|i| (3 * i + axis, 1.0)).collect(),
            -load.force()[axis],
        ));
    }
    for axis in 0..3 {
        let mut entries = Vec::new();
        for (i, contact) in contacts.iter().enumerate() {
            let arm = contact.position() - centre;
            // (arm x f)_axis = sum_k (arm x e_k)_axis f_k
            for k in 0..3 {
                let mut unit = Vector3::zeros();
                unit[k] = 1.0;
                entries.push((3 * i + k, arm.cross(&unit)[axis]));
            }
            if let Some(column) = torsion_column(i) {
                entries.push((column, contact.normal()[axis]));
            }
        }
        zero.push((entries, -moment[axis]));
    }
    let dot = |i: usize, axis: Vector3<f64>, scale: f64| -> Vec<(usize, f64)> {
        (0..3).map(|k| (3 * i + k, axis[k] * scale)).collect()
    };
    for (i, contact) in contacts.iter().enumerate() {
        let mu = contact.friction().mu();
        if contact.friction().is_frictionless() {
            nonnegative.push((dot(i, contact.normal(), -1.0), 0.0));
            zero.push((dot(i, contact.tangent(), 1.0), 0.0));
            zero.push((dot(i, contact.bitangent(), 1.0), 0.0));
        } else {
            let mut rows = vec![
                (dot(i, contact.normal(), -1.0), 0.0),
                (dot(i, contact.tangent(), -1.0 / mu[0]), 0.0),
                (dot(i, contact.bitangent(), -1.0 / mu[1]), 0.0),
            ];
            if let Some(column) = torsion_column(i) {
                rows.push((vec![(column, -1.0 / contact.torsional_friction())], 0.0));
            }
            cones.push((rows.len(), rows));
        }
        if let Some(max) = contact.max_normal_force() {
            nonnegative.push((dot(i, contact.normal(), 1.0), max));
        }
    }
    let mut all: Vec<Row> = Vec::new();
    let mut kinds = vec![SupportedConeT::ZeroConeT(zero.len())];
    all.extend(zero);
    if !nonnegative.is_empty() {
        kinds.push(SupportedConeT::NonnegativeConeT(nonnegative.len()));
        all.extend(nonnegative);
    }
    for (size, rows) in cones {
        kinds.push(SupportedConeT::SecondOrderConeT(size));
        all.extend(rows);
    }
    let (mut rows_i, mut cols_j, mut values) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    for (row, (entries, rhs)) in all.iter().enumerate() {
        for &(column, value) in entries {
            rows_i.push(row);
            cols_j.push(column);
            values.push(value);
        }
        b.push(*rhs);
    }
    let a = CscMatrix::new_from_triplets(all.len(), columns, rows_i, cols_j, values);
    // P, upper triangle.
    let (mut p_i, mut p_j, mut p_v) = (Vec::new(), Vec::new(), Vec::new());
    for (i, contact) in contacts.iter().enumerate() {
        for r in 0..3 {
            for c in r..3 {
                let value = match objective {
                    Objective::Total => f64::from(u8::from(r == c)),
                    Objective::Normal => contact.normal()[r] * contact.normal()[c],
                };
                if value != 0.0 {
                    p_i.push(3 * i + r);
                    p_j.push(3 * i + c);
                    p_v.push(value);
                }
            }
        }
        if let (Some(column), Objective::Total) = (torsion_column(i), objective) {
            p_i.push(column);
            p_j.push(column);
            p_v.push(1.0 / (length * length));
        }
    }
    let p = CscMatrix::new_from_triplets(columns, columns, p_i, p_j, p_v);
    let q = vec![0.0; columns];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .max_iter(400)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &kinds, settings).unwrap();
    solver.solve();
    let x = solver.solution.x.clone();
    let forces: Vec<Vector3<f64>> = (0..contacts.len())
        .map(|i| Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]))
        .collect();
    let torsions: Vec<f64> = (0..contacts.len())
        .map(|i| torsion_column(i).map_or(0.0, |column| x[column]))
        .collect();
    let norm = match objective {
        Objective::Total => forces
            .iter()
            .map(|f| f.norm_squared())
            .chain(torsions.iter().map(|tau| (tau / length).powi(2)))
            .sum::<f64>()
            .sqrt(),
        Objective::Normal => contacts
            .iter()
            .zip(&forces)
            .map(|(contact, f)| contact.normal().dot(f).powi(2))
            .sum::<f64>()
            .sqrt(),
    };
    Reference {
        status: solver.solution.status,
        norm,
        forces,
        torsions,
    }
}

/// The kinds of generated grasps the issue names.
#[derive(Debug, Clone, Copy)]
enum Kind {
    AllSoft,
    Mixed,
    LimitedLoose,
    LimitedBinding,
    Frictionless,
    OrthotropicSoft,
    Infeasible,
}

fn generated(kind: Kind, seed: u64) -> ProblemInput {
    let contacts = 3 + (seed as usize % 5);
    let options = ScenarioOptions {
        orthotropic: if matches!(kind, Kind::OrthotropicSoft) {
            1.0
        } else {
            0.0
        },
        torque_limited: 0.0,
    };
    let mut input = match kind {
        Kind::Infeasible => scenario::infeasible(seed, contacts, options),
        _ => scenario::feasible(seed, contacts, options),
    };
    for (index, contact) in input.contacts.iter_mut().enumerate() {
        let gamma = 0.02 + 0.05 * ((seed as usize + index) % 4) as f64;
        match kind {
            Kind::AllSoft | Kind::OrthotropicSoft | Kind::Infeasible => {
                contact.torsional_friction = Some(gamma);
            }
            Kind::Mixed if index % 2 == 0 => contact.torsional_friction = Some(gamma),
            Kind::Frictionless if index == 0 => contact.friction = FrictionInput::Isotropic(0.0),
            Kind::Frictionless => contact.torsional_friction = Some(gamma),
            _ => {}
        }
    }
    if matches!(kind, Kind::LimitedLoose | Kind::LimitedBinding) {
        // Caps from the soft grasp's own optimum: above every normal force, or below the
        // largest one (which then binds, if the grasp still holds).
        for contact in &mut input.contacts {
            contact.torsional_friction = Some(0.05);
        }
        let free = reference(&problem_of(&input), Objective::Total);
        let problem = problem_of(&input);
        let largest = problem
            .contacts()
            .iter()
            .zip(&free.forces)
            .map(|(contact, f)| contact.normal().dot(f))
            .fold(0.0, f64::max);
        let cap = match kind {
            Kind::LimitedLoose => 1.5 * largest,
            _ => 0.8 * largest,
        };
        for contact in &mut input.contacts {
            contact.max_normal_force = Some(cap);
        }
    }
    input
}

fn assert_agrees(problem: &Problem, objective: Objective, context: &str) {
    let reference = reference(problem, objective);
    let (solution, certificate) = exact(problem, objective);
    match reference.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            assert_eq!(
                solution.status,
                Status::Optimal,
                "{context}: {:?}",
                solution.detail
            );
            assert!(solution.feasible, "{context}");
            let scale = reference.norm.max(1e-12);
            assert!(
                (solution.norm_of(objective) - reference.norm).abs() <= 1e-6 * scale,
                "{context}: norm {} vs the reference's {}",
                solution.norm_of(objective),
                reference.norm
            );
            let bound = solution.lower_bound.expect("an optimum has a bound");
            assert!(
                bound <= reference.norm * (1.0 + 1e-9),
                "{context}: bound above the optimum"
            );
            assert!(
                kkt_violation(&certificate) <= 1e-8,
                "{context}: KKT {}",
                kkt_violation(&certificate)
            );
            if objective == Objective::Total {
                // The objective is strictly convex: the forces are unique.
                let ours = solution.world_forces();
                let torsions = solution.torsions();
                let (_, length) = mean_and_length(problem);
                for (index, (a, b)) in ours.iter().zip(&reference.forces).enumerate() {
                    assert!(
                        (a - b).norm() <= 1e-4 * scale,
                        "{context}: contact {index} force {a:?} vs {b:?}"
                    );
                    assert!(
                        (torsions[index] - reference.torsions[index]).abs()
                            <= 1e-4 * scale * length,
                        "{context}: contact {index} torsion {} vs {}",
                        torsions[index],
                        reference.torsions[index]
                    );
                }
            }
            for (contact, force) in problem.contacts().iter().zip(&solution.contacts) {
                assert_eq!(force.torsion.is_some(), contact.is_soft(), "{context}");
            }
        }
        SolverStatus::PrimalInfeasible => {
            assert_eq!(
                solution.status,
                Status::Infeasible,
                "{context}: {:?}",
                solution.detail
            );
            let closest = solution.closest.as_ref().expect("a closest grasp");
            assert!(
                closest.certificate.is_some(),
                "{context}: no checked certificate"
            );
        }
        other => panic!("{context}: the reference ended {other:?}"),
    }
}

trait NormOf {
    fn norm_of(&self, objective: Objective) -> f64;
}

impl NormOf for Solution {
    fn norm_of(&self, objective: Objective) -> f64 {
        match objective {
            Objective::Total => self.norm,
            Objective::Normal => self.normal_norm,
        }
    }
}

#[test]
fn generated_grasps_agree_with_an_independent_clarabel_program() {
    let mut statuses = std::collections::BTreeMap::new();
    let mut failures = Vec::new();
    for kind in [
        Kind::AllSoft,
        Kind::Mixed,
        Kind::LimitedLoose,
        Kind::LimitedBinding,
        Kind::Frictionless,
        Kind::OrthotropicSoft,
        Kind::Infeasible,
    ] {
        for seed in 0..8 {
            let problem = problem_of(&generated(kind, seed));
            for objective in [Objective::Total, Objective::Normal] {
                let context = format!("{kind:?} seed {seed} {objective:?}");
                let checked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    assert_agrees(&problem, objective, &context)
                }));
                if checked.is_err() {
                    failures.push(context);
                }
                let status = exact(&problem, objective).0.status;
                *statuses.entry(format!("{kind:?} {status:?}")).or_insert(0) += 1;
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} disagree: {failures:?}",
        failures.len()
    );
    // Each kind was exercised as it says: the feasible kinds solved, the infeasible
    // ones proved, the binding caps binding.
    for kind in ["AllSoft", "Mixed", "LimitedLoose", "OrthotropicSoft"] {
        assert_eq!(
            statuses.get(&format!("{kind} Optimal")),
            Some(&16),
            "{statuses:?}"
        );
    }
    assert_eq!(
        statuses.get("Infeasible Infeasible"),
        Some(&16),
        "{statuses:?}"
    );
}

#[test]
fn a_binding_cap_binds_and_its_multiplier_keeps_the_bound_tight() {
    let (mut binding, mut optimal) = (0, 0);
    for seed in 0..8 {
        let input = generated(Kind::LimitedBinding, seed);
        let problem = problem_of(&input);
        let (solution, _) = exact(&problem, Objective::Total);
        if solution.status != Status::Optimal {
            continue;
        }
        optimal += 1;
        let cap = input.contacts[0].max_normal_force.unwrap();
        let largest = solution
            .contacts
            .iter()
            .map(|c| c.normal_force)
            .fold(0.0, f64::max);
        assert!(
            largest <= cap * (1.0 + 1e-9),
            "seed {seed}: {largest} above {cap}"
        );
        if largest >= cap * (1.0 - 1e-6) {
            binding += 1;
        }
        assert_eq!(
            solution.residuals.force_limit.map(|r| r <= 1e-9 * cap),
            Some(true)
        );
    }
    // The uncapped optimum breaks the cap, so the capped one (unique) presses it.
    assert_eq!(binding, optimal);
    assert!(optimal >= 3, "only {optimal} of 8 capped grasps hold");
}

fn pinch(torsional_friction: Option<f64>, torque: f64) -> Value {
    let mut contacts = json!([
        {"position": [-1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.5},
        {"position": [1.0, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.5}
    ]);
    if let Some(gamma) = torsional_friction {
        for contact in contacts.as_array_mut().unwrap() {
            contact["torsional_friction"] = json!(gamma);
        }
    }
    json!({"contacts": contacts, "load": {"force": [0.0, 0.0, -1.0], "torque": [torque, 0.0, 0.0]}})
}

/// The example: a soft pinch holds a torque about its axis; point contacts do
/// not, and the Farkas direction says why (checked here from the problem alone: a
/// direction whose demand `y . w` is positive, and every contact's `v_i = G_i^T y` in the
/// polar of its point-contact cone, `v_n + mu |v_t| <= 0`).
#[test]
fn a_soft_pinch_holds_a_torque_that_point_contacts_cannot() {
    let soft = problem(pinch(Some(0.05), 0.02));
    let (solution, _) = exact(&soft, Objective::Total);
    assert_eq!(solution.status, Status::Optimal, "{:?}", solution.detail);
    let torsion: f64 = solution.torsions().iter().sum();
    // The torsions (about normals +x and -x) cancel the load's 0.02 about x.
    let about_x = solution.torsions()[0] - solution.torsions()[1];
    assert!((about_x + 0.02).abs() <= 1e-9, "{about_x} {torsion}");
    let point = problem(pinch(None, 0.02));
    let (solution, _) = exact(&point, Objective::Total);
    assert_eq!(solution.status, Status::Infeasible);
    let certificate = solution.closest.unwrap().certificate.unwrap();
    let y = certificate.direction;
    let about = Vector3::from(certificate.about);
    let length = certificate.length;
    let (y_force, y_moment) = (
        Vector3::new(y[0], y[1], y[2]),
        Vector3::new(y[3], y[4], y[5]),
    );
    let load = point.load();
    let moment = ((load.point() - about).cross(&load.force()) + load.torque()) / length;
    let demand = -(y_force.dot(&load.force()) + y_moment.dot(&moment));
    assert!(demand > 0.0, "{demand}");
    // `y . (w - G r) >= demand - sum_i |Pi_K(v_i)| |r_i|`: positive for every grasp with
    // forces up to the certificate's bound. `|Pi_K(v)|` of the circular cone in closed
    // form: `max(0, v_n + mu |v_t|) / sqrt(1 + mu^2)` outside the cone.
    let mut leak = 0.0;
    for contact in point.contacts() {
        let arm = (contact.position() - about) / length;
        let pull = y_force + y_moment.cross(&arm);
        let v = [contact.normal(), contact.tangent(), contact.bitangent()].map(|a| a.dot(&pull));
        let mu = contact.friction().mu()[0];
        let tangential = v[1].hypot(v[2]);
        assert!(tangential > mu * v[0], "v inside the cone: {v:?}");
        leak += (v[0] + mu * tangential).max(0.0) / (1.0 + mu * mu).sqrt();
    }
    assert!(
        certificate.force_bound >= 1e8,
        "{}",
        certificate.force_bound
    );
    assert!(
        demand - leak * certificate.force_bound > 0.0,
        "{demand} {leak}"
    );
}

/// Invariance: a translation by 1e4 grasp sizes, a rotation and a change of units (lengths
/// by 1e3, forces by 1e-2) move nothing but the units of the answer.
#[test]
fn soft_answers_are_invariant_under_translation_rotation_and_units() {
    let (angle, axis) = (0.7_f64, Vector3::new(1.0, 2.0, -0.5).normalize());
    let rotation =
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    for seed in 0..6 {
        for kind in [Kind::AllSoft, Kind::LimitedBinding, Kind::Frictionless] {
            let input = generated(kind, seed);
            let original = problem_of(&input);
            let (base, _) = exact(&original, Objective::Total);
            let (_, length) = mean_and_length(&original);
            let map = |transform: &dyn Fn(&mut ProblemInput)| {
                let mut moved = input.clone();
                transform(&mut moved);
                exact(&problem_of(&moved), Objective::Total).0
            };
            let offset = 1e4 * length;
            let translated = map(&|p| {
                for contact in &mut p.contacts {
                    contact.position[0] += offset;
                    contact.position[1] -= offset;
                }
                let point = p.load.point.get_or_insert_with(|| vec![0.0; 3]);
                point[0] += offset;
                point[1] -= offset;
            });
            let rotate = |v: &mut Vec<f64>| {
                let r = rotation * Vector3::new(v[0], v[1], v[2]);
                *v = vec![r.x, r.y, r.z];
            };
            let rotated = map(&|p| {
                for contact in &mut p.contacts {
                    rotate(&mut contact.position);
                    rotate(&mut contact.normal);
                    if let Some(tangent) = &mut contact.tangent {
                        rotate(tangent);
                    }
                }
                rotate(&mut p.load.force);
                for v in [&mut p.load.torque, &mut p.load.point]
                    .into_iter()
                    .flatten()
                {
                    rotate(v);
                }
            });
            let (k, s) = (1e3, 1e-2);
            let rescaled = map(&|p| {
                for contact in &mut p.contacts {
                    contact.position.iter_mut().for_each(|x| *x *= k);
                    contact.torsional_friction = contact.torsional_friction.map(|g| g * k);
                    contact.max_normal_force = contact.max_normal_force.map(|f| f * s);
                }
                p.load.force.iter_mut().for_each(|x| *x *= s);
                if let Some(torque) = &mut p.load.torque {
                    torque.iter_mut().for_each(|x| *x *= s * k);
                }
                if let Some(point) = &mut p.load.point {
                    point.iter_mut().for_each(|x| *x *= k);
                }
            });
            let context = format!("{kind:?} seed {seed}");
            for (name, answer, unit) in [
                ("translated", &translated, 1.0),
                ("rotated", &rotated, 1.0),
                ("rescaled", &rescaled, s),
            ] {
                assert_eq!(
                    answer.status, base.status,
                    "{context} {name}: {:?}",
                    answer.detail
                );
                if base.status != Status::Optimal {
                    // The closest grasp's forces are not unique; its residual is.
                    let (a, b) = (
                        answer.closest.as_ref().unwrap().residual,
                        base.closest.as_ref().unwrap().residual * unit,
                    );
                    let force = problem_of(&input).load().force().norm() * unit;
                    assert!(
                        (a - b).abs() <= 1e-6 * force,
                        "{context} {name}: residual {a} vs {b}"
                    );
                    continue;
                }
                let expected = base.norm * unit;
                assert!(
                    (answer.norm - expected).abs() <= 1e-6 * expected.max(1e-300),
                    "{context} {name}: {} vs {expected}",
                    answer.norm
                );
                for (a, b) in answer.contacts.iter().zip(&base.contacts) {
                    let (ta, tb) = (a.torsion.unwrap_or(0.0), b.torsion.unwrap_or(0.0));
                    let torsion_unit = if name == "rescaled" { s * k } else { 1.0 };
                    assert!(
                        (ta - tb * torsion_unit).abs() <= 1e-5 * base.norm * length * torsion_unit,
                        "{context} {name}: torsion {ta} vs {}",
                        tb * torsion_unit
                    );
                }
            }
        }
    }
}

/// A frictionless contact's friction residual is the size of its tangential force, and
/// the force-limit residual is reported (and judged) only where a contact has a cap.
#[test]
fn the_new_residuals_mean_what_they_say() {
    let body = json!({"contacts": [
        {"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0, "max_normal_force": 2.0},
        {"position": [1.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5, "torsional_friction": 0.1}
    ], "load": {"force": [0.0, 0.0, -1.0]}});
    let problem = problem(body);
    let contacts = problem.contacts();
    let forces = [Vector3::new(0.3, -0.4, 2.5), Vector3::new(0.0, 0.0, 1.0)];
    let residuals = grasp_force::check::Residuals::with_torsion(&problem, &forces, &[0.0, 0.2]);
    // |(0.3, -0.4)| = 0.5 on the frictionless contact; the soft one's torsion needs
    // |0.2 / 0.1| = 2 > 1 of normal force: an excess of 1.
    assert!((residuals.friction - 1.0).abs() <= 1e-15, "{residuals:?}");
    assert_eq!(residuals.force_limit, Some(0.5));
    let alone = grasp_force::check::Residuals::with_torsion(&problem, &forces[..1], &[]);
    assert!((alone.friction - 0.5).abs() <= 1e-15);
    let json = serde_json::to_value(residuals).unwrap();
    assert_eq!(json["force_limit"], json!(0.5));
    assert!(contacts[1].is_soft());
    let old = problem_of(&scenario::feasible(1, 3, ScenarioOptions::default()));
    let (solution, _) = exact(&old, Objective::Total);
    let json = serde_json::to_value(&solution).unwrap();
    assert!(json["residuals"].get("force_limit").is_none(), "{json}");
    assert!(json["contacts"][0].get("torsion").is_none(), "{json}");
}

/// A pinch whose caps are too low for friction to carry the weight (each finger holds at
/// most `mu F = 0.4` of the weight 1): infeasible, proved by a direction whose demand
/// exceeds what the capped contacts can supply, `sum_i F_i max(0, v_n + mu |v_t|)`
/// (checked here from the problem alone), for forces of any size.
#[test]
fn capped_fingers_that_cannot_hold_have_a_checked_bounded_certificate() {
    let mut body = pinch(None, 0.0);
    for contact in body["contacts"].as_array_mut().unwrap() {
        contact["max_normal_force"] = json!(0.8);
    }
    let capped = problem(body.clone());
    let (solution, _) = exact(&capped, Objective::Total);
    assert_eq!(solution.status, Status::Infeasible, "{:?}", solution.detail);
    let certificate = solution.closest.unwrap().certificate.unwrap();
    assert_eq!(certificate.force_bound, f64::INFINITY);
    let y = certificate.direction;
    let about = Vector3::from(certificate.about);
    let length = certificate.length;
    let (y_force, y_moment) = (
        Vector3::new(y[0], y[1], y[2]),
        Vector3::new(y[3], y[4], y[5]),
    );
    let load = capped.load();
    let moment = ((load.point() - about).cross(&load.force()) + load.torque()) / length;
    let demand = -(y_force.dot(&load.force()) + y_moment.dot(&moment));
    let mut supplied = 0.0;
    for contact in capped.contacts() {
        let arm = (contact.position() - about) / length;
        let pull = y_force + y_moment.cross(&arm);
        let v = [contact.normal(), contact.tangent(), contact.bitangent()].map(|a| a.dot(&pull));
        let mu = contact.friction().mu()[0];
        supplied += contact.max_normal_force().unwrap() * (v[0] + mu * v[1].hypot(v[2])).max(0.0);
    }
    assert!(
        demand > supplied * (1.0 + 1e-9),
        "demand {demand}, supplied {supplied}"
    );
    // With caps of 1.2 the same pinch holds (each finger's friction carries 0.6).
    for contact in body["contacts"].as_array_mut().unwrap() {
        contact["max_normal_force"] = json!(1.2);
    }
    let (solution, _) = exact(&problem(body), Objective::Total);
    assert_eq!(solution.status, Status::Optimal, "{:?}", solution.detail);
}

/// Under the linearised model a soft finger's torsion lives in the bipyramid inscribed
/// in its cone: answers are feasible for the cone, and never below the cone's optimum.
#[test]
fn soft_fingers_under_the_pyramid_model_stay_inside_the_cone() {
    let mut statuses = Vec::new();
    for seed in 0..6 {
        let problem = problem_of(&generated(Kind::AllSoft, seed));
        let cone = exact(&problem, Objective::Total).0;
        let (pyramid, _) = solve(
            &problem,
            &ExactOptions::new(Objective::Total, FrictionModel::Pyramid(8)),
        )
        .unwrap();
        if pyramid.status == Status::Optimal {
            assert!(pyramid.feasible, "seed {seed}");
            assert!(pyramid.norm >= cone.norm * (1.0 - 1e-9), "seed {seed}");
        } else if pyramid.status == Status::Infeasible {
            assert!(
                pyramid.closest.unwrap().certificate.is_some(),
                "seed {seed}"
            );
        }
        statuses.push(pyramid.status);
    }
    assert!(
        statuses.iter().filter(|s| **s == Status::Optimal).count() >= 4,
        "{statuses:?}"
    );
}

/// The family path (persistent solvers, warm starts across loads) answers soft, capped
/// and frictionless grasps as cold solves do, on both of its solver kinds.
#[test]
fn a_family_answers_extended_contacts_as_cold_solves_do() {
    use grasp_force::budget::Budget;
    use grasp_force::exact::Family;
    for mut family in [Family::new(), Family::clarabel()] {
        for kind in [
            Kind::AllSoft,
            Kind::LimitedBinding,
            Kind::Frictionless,
            Kind::Mixed,
        ] {
            for seed in 0..3 {
                let problem = problem_of(&generated(kind, seed));
                for factor in [0.5, 1.0, 2.0] {
                    let load = problem.load().scaled(factor).unwrap();
                    let scaled = problem.with_load(load);
                    for objective in [Objective::Total, Objective::Normal] {
                        let kept = family
                            .solve_within(
                                &scaled,
                                objective,
                                FrictionModel::Cone,
                                &Budget::UNLIMITED,
                            )
                            .unwrap();
                        let cold = exact(&scaled, objective).0;
                        let context = format!("{kind:?} seed {seed} x{factor} {objective:?}");
                        assert_eq!(kept.status, cold.status, "{context}");
                        if cold.status == Status::Optimal {
                            let (a, b) = (kept.norm_of(objective), cold.norm_of(objective));
                            assert!(
                                (a - b).abs() <= 1e-6 * b.max(1e-12),
                                "{context}: {a} vs {b}"
                            );
                            assert!(kept.feasible, "{context}");
                            assert_eq!(kept.torsions().len(), cold.torsions().len());
                        }
                    }
                }
            }
        }
    }
}

/// The Newton steps on the dual answer soft, mixed, orthotropic soft, frictionless and
/// force-capped grasps under `total` with no interior-point run (stage `Newton`), as
/// they answer point contacts: every optimum of these generated grasps comes from them
/// (the infeasible ones, where the dual rises without bound, are left to the interior
/// point and proved there), and each agrees with Clarabel's certified solve of the same
/// grasp (`ConicSolver::Clarabel`, its optimum judged by the same checks) in status,
/// norm (1e-6 relative) and forces, and its certificate holds: forces that pass the
/// residual checks, a lower bound from its multipliers ([`grasp_force::certify`]) within
/// the optimality gap and below Clarabel's norm, a KKT point of its program.
#[test]
fn the_newton_stage_answers_extended_grasps_as_clarabel_does() {
    use grasp_force::exact::{ConicSolver, Stage};
    let clarabel =
        ExactOptions::new(Objective::Total, FrictionModel::Cone).using(ConicSolver::Clarabel);
    let mut optima = std::collections::BTreeMap::new();
    for kind in [
        Kind::AllSoft,
        Kind::Mixed,
        Kind::OrthotropicSoft,
        Kind::Frictionless,
        Kind::LimitedLoose,
        Kind::LimitedBinding,
    ] {
        for seed in 0..8 {
            let problem = problem_of(&generated(kind, seed));
            let context = format!("{kind:?} seed {seed}");
            let (ours, certificate) = exact(&problem, Objective::Total);
            let (theirs, _) = solve(&problem, &clarabel).expect("Clarabel's solve runs");
            assert_eq!(ours.status, theirs.status, "{context}: {:?}", ours.detail);
            if theirs.status != Status::Optimal {
                continue;
            }
            *optima.entry(format!("{kind:?}")).or_insert(0) += 1;
            assert_eq!(
                certificate.stage,
                Stage::Newton,
                "{context}: {:?}",
                certificate.notes
            );
            assert!(ours.feasible, "{context}");
            let scale = theirs.norm.max(1e-12);
            assert!(
                (ours.norm - theirs.norm).abs() <= 1e-6 * scale,
                "{context}: norm {} vs Clarabel's {}",
                ours.norm,
                theirs.norm
            );
            let bound = ours.lower_bound.expect("an optimum has a bound");
            assert!(
                bound <= theirs.norm * (1.0 + 1e-9) && bound >= ours.norm * (1.0 - 1e-7),
                "{context}: bound {bound}, norms {} and {}",
                ours.norm,
                theirs.norm
            );
            assert!(
                kkt_violation(&certificate) <= 1e-8,
                "{context}: KKT {}",
                kkt_violation(&certificate)
            );
            let (_, length) = mean_and_length(&problem);
            for (index, (a, b)) in ours
                .world_forces()
                .iter()
                .zip(&theirs.world_forces())
                .enumerate()
            {
                assert!(
                    (a - b).norm() <= 1e-6 * scale,
                    "{context}: contact {index} force {a:?} vs {b:?}"
                );
            }
            for (index, (a, b)) in ours.torsions().iter().zip(&theirs.torsions()).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * scale * length,
                    "{context}: contact {index} torsion {a} vs {b}"
                );
            }
            for (contact, force) in problem.contacts().iter().zip(&ours.contacts) {
                assert_eq!(force.torsion.is_some(), contact.is_soft(), "{context}");
                if let Some(cap) = contact.max_normal_force() {
                    assert!(force.normal_force <= cap * (1.0 + 1e-9), "{context}");
                }
            }
        }
    }
    // Every kind had optima to answer (the binding caps make some grasps infeasible).
    assert_eq!(optima.len(), 6, "{optima:?}");
    assert!(optima.values().all(|&count| count >= 3), "{optima:?}");
}
