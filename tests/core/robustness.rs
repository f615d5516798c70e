//! Numerical robustness: units matter to neither solver, and degenerate grasps come
//! back infeasible with a closest grasp, never as a wrong optimum.

use grasp_force::exact;
use grasp_force::model::{
    ContactInput, FrictionInput, LoadInput, MAX_CONTACTS, Problem, ProblemInput,
};
use grasp_force::request::{
    Encoding, FrictionModel, Method, Objective, Request, SolverConfig, SolverInput,
};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn solve(input: &ProblemInput) -> Solution {
    let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
    exact::solve(
        &problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .expect("solves")
}

/// A seeded EP run held to a generation limit, so that it is deterministic.
fn solve_ep(input: &ProblemInput, encoding: Encoding) -> Solution {
    let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
    let solver = SolverInput {
        method: Some(Method::Ep),
        encoding: Some(encoding),
        seed: Some(7),
        max_generations: Some(3000),
        ..SolverInput::default()
    };
    let solver = SolverConfig::from_input(&solver, "solver").expect("valid settings");
    grasp_force::solve(&Request::new(problem, solver)).expect("solves")
}

fn scale_factor() -> impl Strategy<Value = f64> {
    (-6.0f64..=6.0).prop_map(|exponent| 10f64.powf(exponent))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn units_do_not_matter(seed in any::<u64>(), contacts in 3usize..=8, length in scale_factor(), force in scale_factor()) {
        let options = ScenarioOptions { orthotropic: 0.4, torque_limited: 0.3 };
        let input = scenario::feasible(seed, contacts, options);
        let reference = solve(&input);
        let scaled = solve(&scenario::rescaled(&input, length, force));
        prop_assert_eq!(reference.status, Status::Optimal);
        prop_assert_eq!(scaled.status, Status::Optimal);
        prop_assert!(scaled.feasible, "{:?}", scaled.residuals);
        let relative = (scaled.norm / force - reference.norm).abs() / reference.norm;
        prop_assert!(relative < 1e-6, "norm off by {:e}", relative);
        // The optimum is unique (a strictly convex objective) but an interior-point
        // answer pins it down only to about the square root of its objective accuracy
        // (||r - r*||^2 <= 2 (f(r) - f*)): 1e-4 of the norm where the norms agree to 1e-6.
        for (a, b) in reference.contacts.iter().zip(&scaled.contacts) {
            for k in 0..3 {
                let deviation = (b.force[k] / force - a.force[k]).abs();
                prop_assert!(deviation <= 1e-4 * reference.norm, "force off by {:e}", deviation);
            }
        }
    }

    #[test]
    fn infeasibility_does_not_depend_on_units(seed in any::<u64>(), contacts in 3usize..=8, length in scale_factor(), force in scale_factor()) {
        let input = scenario::infeasible(seed, contacts, ScenarioOptions::default());
        let reference = solve(&input);
        let scaled = solve(&scenario::rescaled(&input, length, force));
        prop_assert_eq!(reference.status, Status::Infeasible);
        prop_assert_eq!(scaled.status, Status::Infeasible);
        let (a, b) = (reference.closest.unwrap(), scaled.closest.unwrap());
        prop_assert!((b.residual / force - a.residual).abs() <= 1e-5 * a.residual);
    }
}

fn contact(position: [f64; 3], normal: [f64; 3], mu: f64) -> ContactInput {
    ContactInput {
        position: position.to_vec(),
        normal: normal.to_vec(),
        tangent: None,
        friction: FrictionInput::Isotropic(mu),
        torsional_friction: None,
        max_normal_force: None,
        joints: None,
    }
}

#[test]
fn contacts_at_one_point_cannot_resist_a_torque() {
    // Three fingers at the same point have a rank-3 grasp matrix: no moment about that
    // point can be produced, so a pure torque is out of reach.
    let input = ProblemInput {
        contacts: vec![
            contact([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.8),
            contact([1.0, 0.0, 0.0], [-1.0, 0.2, 0.0], 0.8),
            contact([1.0, 0.0, 0.0], [-1.0, 0.0, 0.2], 0.8),
        ],
        load: LoadInput {
            force: vec![0.0; 3],
            torque: Some(vec![1.0, 0.0, 0.0]),
            point: None,
        },
    };
    let solution = solve(&input);
    assert_eq!(solution.status, Status::Infeasible);
    let closest = solution.closest.expect("a closest grasp");
    // The torque about the x axis through the common point (on the x axis) cannot be
    // touched by any force there: the whole unit torque stays unbalanced.
    assert!(
        (closest.residual - 1.0).abs() < 1e-6,
        "{}",
        closest.residual
    );
}

#[test]
fn collinear_contacts_cannot_resist_a_torque_about_their_line() {
    let input = ProblemInput {
        contacts: vec![
            contact([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5),
            contact([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.5),
            contact([0.5, 0.0, 0.0], [0.0, 1.0, 0.0], 0.5),
        ],
        load: LoadInput {
            force: vec![0.0; 3],
            torque: Some(vec![2.0, 0.0, 0.0]),
            point: None,
        },
    };
    let solution = solve(&input);
    assert_eq!(solution.status, Status::Infeasible);
    let closest = solution.closest.expect("a closest grasp");
    // Nothing cancels the torque: the unbalanced wrench is the torque itself, 2 about x
    // (a pure moment, the same about every point), and the residual measures it in force
    // units over the grasp's spread about its centre (x = 1/6; the farthest contact is
    // 7/6 away).
    assert!(
        (closest.wrench[3].abs() - 2.0).abs() < 1e-6,
        "{:?}",
        closest.wrench
    );
    assert!(
        (closest.residual - 2.0 / (7.0 / 6.0)).abs() < 1e-6,
        "{}",
        closest.residual
    );
    assert!(
        closest.certificate.is_some(),
        "an infeasible answer carries its checked certificate"
    );
}

#[test]
fn a_load_at_the_edge_of_the_cones_is_still_optimal() {
    // One finger pushing +z under a load tilted to within 1e-9 of its cone's edge: the
    // only balancing force lies on the cone's boundary.
    let mu: f64 = 0.5;
    let input = ProblemInput {
        contacts: vec![contact([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], mu)],
        load: LoadInput {
            force: vec![-mu * (1.0 - 1e-9), 0.0, -1.0],
            torque: None,
            point: Some(vec![0.0, 0.0, -1.0]),
        },
    };
    let solution = solve(&input);
    assert_eq!(solution.status, Status::Optimal, "{solution:?}");
    assert!(solution.feasible, "{:?}", solution.residuals);
    // The only balancing force is minus the load.
    assert!((solution.contacts[0].force[0] - mu * (1.0 - 1e-9)).abs() < 1e-7);
    // Just past the edge, it is infeasible.
    let mut past = input.clone();
    past.load.force[0] = -mu * (1.0 + 1e-3);
    assert_eq!(solve(&past).status, Status::Infeasible);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    /// The EP in other units: the same seeded run, up to rounding (its measured spread
    /// over these cases: 1e-16 to 3e-7 of the norm for converged runs, up to 3e-4 for
    /// runs cut by the generation limit).
    #[test]
    fn units_do_not_matter_to_the_ep(seed in any::<u64>(), contacts in 3usize..=6, length in scale_factor(), force in scale_factor(), encoding in prop::sample::select(vec![Encoding::Dual, Encoding::NullSpace])) {
        let input = scenario::feasible(seed, contacts, ScenarioOptions::default());
        let reference = solve_ep(&input, encoding);
        let scaled = solve_ep(&scenario::rescaled(&input, length, force), encoding);
        prop_assert_eq!(reference.status, scaled.status);
        prop_assert_eq!(reference.feasible, scaled.feasible);
        prop_assert!(scaled.feasible, "{:?}", scaled.residuals);
        // Rounding can make two runs cut short by the generation limit part ways; two
        // that converged must agree.
        if reference.status == Status::Converged {
            let relative = (scaled.norm / force - reference.norm).abs() / reference.norm;
            prop_assert!(relative <= 1e-5, "norm off by {:e}", relative);
        }
    }
}
