//! The exact solve names the stage that answered (`exact::Certificate::stage`, and the
//! answer's `stage`), apart from the conic solver of its path: the Newton steps on the
//! dual have their own name; every stage answers some problem.

use grasp_force::budget::Budget;
use grasp_force::exact::{self, ConicSolver, Family, NEWTON_NOTE, Stage, WARM_NOTE};
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::FrictionInput;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Problem, Status};

fn problem(input: &grasp_force::model::ProblemInput) -> Problem {
    Problem::from_input(input, 64).expect("a generated grasp is valid")
}

/// Under `total` with cones the Newton steps answer first when they reach a certified
/// optimum: then the stage is `Newton` and the note says so; otherwise an interior-point
/// stage answered. Under `normal` the steps never run; an infeasible grasp's answer is
/// the closest grasp's.
#[test]
fn each_answer_names_its_stage() {
    let mut newton = 0;
    for seed in 0..12 {
        let grasp = problem(&scenario::feasible(
            seed,
            3 + (seed % 4) as usize,
            ScenarioOptions::MIXED,
        ));
        let (solution, certificate) = exact::solve(
            &grasp,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .expect("solves");
        assert_eq!(solution.status, Status::Optimal, "seed {seed}");
        let noted = certificate.notes.iter().any(|note| note == NEWTON_NOTE);
        assert_eq!(
            certificate.stage == Stage::Newton,
            noted,
            "seed {seed}: {certificate:?}"
        );
        newton += usize::from(noted);
        if !noted {
            assert!(!certificate.stage.is_newton(), "seed {seed}");
        }
        let (_, normal) = exact::solve(
            &grasp,
            &exact::ExactOptions::new(Objective::Normal, FrictionModel::Cone),
        )
        .expect("solves");
        assert!(
            matches!(
                normal.stage,
                Stage::InteriorPoint | Stage::StandardTolerances | Stage::RefinedFrame
            ),
            "seed {seed}: {:?}",
            normal.stage
        );
        let (_, pyramid) = exact::solve(
            &grasp,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Pyramid(6)),
        )
        .expect("solves");
        assert!(
            !pyramid.stage.is_newton(),
            "seed {seed}: {:?}",
            pyramid.stage
        );
    }
    assert!(newton >= 6, "the Newton steps answered only {newton} of 12");
    for seed in 0..4 {
        let grasp = problem(&scenario::infeasible(seed, 3, ScenarioOptions::MIXED));
        let (solution, certificate) = exact::solve(
            &grasp,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .expect("solves");
        assert_eq!(solution.status, Status::Infeasible, "seed {seed}");
        assert_eq!(certificate.stage, Stage::ClosestGrasp, "seed {seed}");
    }
}

/// A family's second load on the same grasp starts warm: its answer's stage is one of
/// the warm Newton stages exactly when the warm note is there.
#[test]
fn a_warm_start_names_its_stage() {
    let mut warm = 0;
    for seed in 0..8 {
        let grasp = problem(&scenario::feasible(seed, 4, ScenarioOptions::MIXED));
        let mut family = Family::new();
        let mut stages = Vec::new();
        for factor in [1.0, 1.05, 0.97] {
            let load = grasp.load().scaled(factor).expect("a finite load");
            let (solution, certificate) = family
                .solve_certified_within(
                    &grasp.with_load(load),
                    Objective::Total,
                    FrictionModel::Cone,
                    &Budget::UNLIMITED,
                )
                .expect("solves");
            assert_eq!(solution.status, Status::Optimal, "seed {seed}");
            let noted = certificate.notes.iter().any(|note| note == WARM_NOTE);
            assert_eq!(
                matches!(certificate.stage, Stage::WarmNewton | Stage::PreparedGrasp),
                noted,
                "seed {seed}, factor {factor}: {:?} {:?}",
                certificate.stage,
                certificate.notes
            );
            warm += usize::from(noted);
            stages.push(certificate.stage);
        }
        assert!(
            !matches!(stages[0], Stage::WarmNewton | Stage::PreparedGrasp),
            "seed {seed}: the first load has nothing to start from: {stages:?}"
        );
    }
    assert!(
        warm >= 8,
        "warm starts answered only {warm} of 16 later loads"
    );
}

/// One exact solve, whose answer must name the stage its certificate names.
fn solve_named(
    grasp: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    conic_solver: ConicSolver,
) -> Stage {
    let (solution, certificate) = exact::solve(
        grasp,
        &exact::ExactOptions::new(objective, friction_model).using(conic_solver),
    )
    .expect("solves");
    assert_eq!(solution.stage, Some(certificate.stage), "{solution:?}");
    certificate.stage
}

/// A generated grasp of 3 to 7 contacts, its friction coefficients replaced by `mu`.
fn grasp(seed: u64, mu: Option<f64>) -> Problem {
    let mut input = scenario::feasible(seed, 3 + (seed % 5) as usize, ScenarioOptions::MIXED);
    if let Some(mu) = mu {
        for contact in &mut input.contacts {
            contact.friction = FrictionInput::Isotropic(mu);
        }
    }
    problem(&input)
}

/// Every stage answers some problem, and the answer (`Solution::stage`, and on the wire
/// its snake_case name) says which: found by a search over generated grasps (seeded,
/// so the same every run) where a stage needs particular numbers. The cases:
/// - `newton`: the structured path under `total` with cones, which tries it first;
/// - `interior_point`: the pyramid, which the Newton steps do not solve;
/// - `standard_tolerances`: an interior-point answer at the tight tolerances that is
///   not certified (about 1 in 25 of these grasps under `normal`);
/// - `refined_frame`: friction so large (mu 50) that the optimum of `normal` is far
///   below the load's scale;
/// - `polished`: Clarabel alone (no Newton steps first) under `total` with cones, its
///   optimum polished by the Newton steps;
/// - `warm_newton` and `prepared_grasp`: a family's second and third loads on one grasp;
/// - `closest_grasp`: a grasp that cannot hold its load.
#[test]
fn each_stage_is_reachable_and_named() {
    use ConicSolver::{Clarabel, Structured};
    let mut reached = Vec::new();
    for seed in 0..100 {
        let cold = grasp(seed, None);
        let sticky = grasp(seed, Some(50.0));
        reached.extend([
            solve_named(&cold, Objective::Total, FrictionModel::Cone, Structured),
            solve_named(
                &cold,
                Objective::Total,
                FrictionModel::Pyramid(4),
                Structured,
            ),
            solve_named(&cold, Objective::Normal, FrictionModel::Cone, Structured),
            solve_named(&sticky, Objective::Normal, FrictionModel::Cone, Structured),
            solve_named(&cold, Objective::Total, FrictionModel::Cone, Clarabel),
        ]);
        if seed < 4 {
            let infeasible = problem(&scenario::infeasible(seed, 3, ScenarioOptions::MIXED));
            let stage = solve_named(
                &infeasible,
                Objective::Total,
                FrictionModel::Cone,
                Structured,
            );
            assert_eq!(stage, Stage::ClosestGrasp, "seed {seed}");
            reached.push(stage);
            let mut family = Family::new();
            for factor in [1.0, 1.05, 0.97] {
                let load = cold.load().scaled(factor).expect("a finite load");
                let (solution, certificate) = family
                    .solve_certified_within(
                        &cold.with_load(load),
                        Objective::Total,
                        FrictionModel::Cone,
                        &Budget::UNLIMITED,
                    )
                    .expect("solves");
                assert_eq!(solution.stage, Some(certificate.stage), "seed {seed}");
                reached.push(certificate.stage);
            }
        }
    }
    for stage in Stage::ALL {
        let count = reached.iter().filter(|&&reached| reached == stage).count();
        assert!(count > 0, "no answer came from {stage:?}");
    }
    let names: Vec<String> = Stage::ALL
        .iter()
        .map(|stage| {
            serde_json::to_value(stage)
                .expect("JSON")
                .as_str()
                .expect("a name")
                .to_owned()
        })
        .collect();
    assert_eq!(
        names,
        [
            "newton",
            "warm_newton",
            "prepared_grasp",
            "interior_point",
            "standard_tolerances",
            "refined_frame",
            "polished",
            "closest_grasp"
        ]
    );
}
