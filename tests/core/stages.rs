//! The exact solve names the stage that answered (`exact::Certificate::stage`), apart
//! from the conic solver of its path: the Newton steps on the dual have their own name.

use grasp_force::budget::Budget;
use grasp_force::exact::{self, Family, NEWTON_NOTE, Stage, WARM_NOTE};
use grasp_force::method::{FrictionModel, Objective};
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
