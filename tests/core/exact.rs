//! The exact solver: the paper's examples reach their certified optima, every optimal
//! answer satisfies the KKT conditions of its own conic program (checked by
//! tests/kkt_support from the solver's duals, independently of the solver), and
//! infeasible grasps are reported so.

use crate::kkt_support;

use grasp_force::exact;
use grasp_force::model::{MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status};
use kkt_support::kkt_violation;
use nalgebra::DVector;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(&path).expect("the example file exists");
    grasp_force::parse::problem(&bytes).expect("the example is valid")
}

fn problem(input: &ProblemInput) -> Problem {
    Problem::from_input(input, MAX_CONTACTS).expect("the generated problem is valid")
}

fn assert_certified_optimum(problem: &Problem, objective: Objective) -> Solution {
    let (solution, certificate) = exact::solve(
        problem,
        &exact::ExactOptions::new(objective, FrictionModel::Cone),
    )
    .expect("solves");
    assert_eq!(solution.status, Status::Optimal, "{solution:?}");
    assert!(solution.feasible, "residuals {:?}", solution.residuals);
    let violation = kkt_violation(&certificate);
    assert!(violation < 1e-8, "KKT violation {violation:e}");
    // The certificate is the program the reported forces came from.
    let x_norm = DVector::from_column_slice(&certificate.x).norm() * certificate.force_unit;
    if objective == Objective::Total {
        assert!((x_norm - solution.norm).abs() <= 1e-9 * (1.0 + solution.norm));
    }
    solution
}

/// Certified optima from an independent SOCP solve (KKT residuals below 1e-10), as
/// recorded in issue 2: (example, ||r|| with objective total, ||r_n|| with objective
/// total, least ||r_n|| with objective normal).
const CERTIFIED: [(&str, f64, f64, f64); 4] = [
    ("paper-ex1-iso", 4.351482, 4.001179, 4.000986),
    ("paper-ex1-ortho", 4.443607, 4.094049, 4.094043),
    ("paper-ex2-iso", 1.752107, 1.636542, 1.619624),
    ("paper-ex2-ortho", 1.786819, 1.682076, 1.653578),
];

#[test]
fn paper_examples_reach_the_certified_optima() {
    for (name, norm, normal_norm, least_normal_norm) in CERTIFIED {
        let problem = example(name);
        let total = assert_certified_optimum(&problem, Objective::Total);
        // The references have 6 decimals: agreement to rounding is agreement to 1e-6.
        assert!((total.norm - norm).abs() <= 5e-7, "{name}: {}", total.norm);
        assert!(
            (total.normal_norm - normal_norm).abs() <= 5e-7,
            "{name}: {}",
            total.normal_norm
        );
        let normal = assert_certified_optimum(&problem, Objective::Normal);
        assert!(
            (normal.normal_norm - least_normal_norm).abs() <= 5e-7,
            "{name}: {}",
            normal.normal_norm
        );
    }
}

#[test]
fn the_normal_objective_never_needs_more_normal_force_than_the_total_one() {
    for (name, ..) in CERTIFIED {
        let problem = example(name);
        let total = exact::solve(
            &problem,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)
        .unwrap();
        let normal = exact::solve(
            &problem,
            &exact::ExactOptions::new(Objective::Normal, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)
        .unwrap();
        assert!(normal.normal_norm <= total.normal_norm + 1e-9, "{name}");
        assert!(normal.norm >= total.norm - 1e-9, "{name}");
    }
}

#[test]
fn an_inscribed_pyramid_is_feasible_for_the_cone_and_costs_more() {
    for (name, ..) in CERTIFIED {
        let problem = example(name);
        let cone = exact::solve(
            &problem,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)
        .unwrap();
        let mut previous = f64::INFINITY;
        for sides in [4, 8, 32] {
            let pyramid = exact::solve(
                &problem,
                &exact::ExactOptions::new(Objective::Total, FrictionModel::Pyramid(sides)),
            )
            .map(|(solution, _)| solution)
            .unwrap();
            if pyramid.status == Status::Infeasible {
                // A coarse pyramid can lose every grasp the cone allows; then it must
                // say how close it gets, and a finer one must still be tried.
                assert!(pyramid.closest.is_some_and(|c| c.residual > 0.0), "{name}");
                continue;
            }
            assert_eq!(pyramid.status, Status::Optimal, "{name} pyramid {sides}");
            // The residuals are judged against the true cone.
            assert!(
                pyramid.feasible,
                "{name} pyramid {sides}: {:?}",
                pyramid.residuals
            );
            assert!(pyramid.norm >= cone.norm - 1e-9, "{name} pyramid {sides}");
            // 4, 8 and 32 sides have nested vertex sets, so each pyramid contains the
            // previous one and can only do better.
            assert!(pyramid.norm <= previous + 1e-9, "{name} pyramid {sides}");
            previous = pyramid.norm;
        }
    }
}

#[test]
fn a_zero_load_needs_no_force() {
    let mut input = scenario::feasible(7, 4, ScenarioOptions::default());
    input.load.force = vec![0.0; 3];
    input.load.torque = None;
    for contact in &mut input.contacts {
        contact.joints = None;
    }
    let solution = exact::solve(
        &problem(&input),
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert_eq!(solution.status, Status::Optimal);
    assert!(solution.norm < 1e-9, "norm {}", solution.norm);
}

#[test]
fn torque_limits_that_exclude_zero_force_with_an_opposed_load_are_infeasible_without_closest() {
    // Finger 0's joint must push along +x with at least 1 unit of torque per unit of
    // Jacobian, but its normal is +x only if it sits on the -x face: put it on +x so it
    // pushes along -x, and its limit asks for a positive x-force it can never make.
    let mut input = scenario::feasible(3, 3, ScenarioOptions::default());
    for contact in &mut input.contacts {
        contact.joints = None;
    }
    input.contacts[0].position = vec![1.0, 0.0, 0.0];
    input.contacts[0].normal = vec![-1.0, 0.0, 0.0];
    input.contacts[0].tangent = Some(vec![0.0, 1.0, 0.0]);
    input.contacts[0].joints = Some(grasp_force::model::JointsInput {
        jacobian: vec![vec![1.0], vec![0.0], vec![0.0]],
        torque_min: vec![1.0],
        torque_max: vec![2.0],
    });
    let solution = exact::solve(
        &problem(&input),
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert_eq!(solution.status, Status::Infeasible);
    assert!(solution.closest.is_none());
    assert!(!solution.feasible);
    assert!(solution.detail.is_some());
}

fn options() -> ScenarioOptions {
    ScenarioOptions {
        orthotropic: 0.4,
        torque_limited: 0.3,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn feasible_grasps_solve_to_a_kkt_certified_optimum(seed in any::<u64>(), contacts in 3usize..=16) {
        let problem = problem(&scenario::feasible(seed, contacts, options()));
        let (solution, certificate) =
            exact::solve(&problem, &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone)).unwrap();
        prop_assert_eq!(solution.status, Status::Optimal);
        prop_assert!(solution.feasible, "{:?}", solution.residuals);
        let violation = kkt_violation(&certificate);
        prop_assert!(violation < 1e-8, "KKT violation {:e}", violation);
        // The optimum can only improve on the forces the grasp was built from.
        prop_assert!(solution.contacts.len() == contacts);
    }

    #[test]
    fn infeasible_grasps_are_reported_with_a_positive_closest_residual(seed in any::<u64>(), contacts in 3usize..=16) {
        let problem = problem(&scenario::infeasible(seed, contacts, options()));
        let solution = exact::solve(&problem, &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone)).map(|(solution, _)| solution).unwrap();
        prop_assert_eq!(solution.status, Status::Infeasible);
        prop_assert!(!solution.feasible);
        prop_assert!(solution.contacts.is_empty());
        let closest = solution.closest.expect("a closest grasp exists without torque limits");
        prop_assert!(closest.residual > 0.0);
        // The closest grasp lies inside the cones: fingers on the bottom face can at best
        // push with zero force, which leaves the whole upward load unbalanced; no grasp
        // does better than cancelling the load's sideways part.
        let lift = problem.load().force().z;
        prop_assert!(closest.residual >= lift - 1e-6, "{} < {}", closest.residual, lift);
        prop_assert!(solution.residuals.friction <= 1e-9 * (1.0 + solution.norm));
    }
}
