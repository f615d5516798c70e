//! The structured interior-point solver against Clarabel, cold, side by side in one run:
//! on the main conic program alone (the solver's own time, its workspace kept between
//! runs as a service thread keeps it; Clarabel builds its solver each run, as the cold
//! path does), and on the whole certified solve (program, solve, checks). Cases: the
//! paper's examples and random grasps of 3 to 64 contacts with torque limits and
//! orthotropic friction mixed in (`ScenarioOptions::MIXED`); and a warm re-solve after
//! a load change at 4 contacts. Run: `cargo bench --bench structured`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use grasp_force::Problem;
use grasp_force::budget::Budget;
use grasp_force::exact::{self, ConicSolver, StructuredSolver};
use grasp_force::model::MAX_CONTACTS;
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};

const SIZES: [usize; 6] = [3, 4, 8, 16, 32, 64];
const SEED: u64 = 2026;

fn random_input(contacts: usize) -> grasp_force::model::ProblemInput {
    scenario::feasible(SEED, contacts, ScenarioOptions::MIXED)
}

fn cases() -> Vec<(String, Problem)> {
    let mut cases: Vec<(String, Problem)> = scenario::PAPER_EXAMPLES
        .iter()
        .map(|name| {
            (
                name.to_string(),
                scenario::paper_example(name).expect("shipped"),
            )
        })
        .collect();
    cases.extend(SIZES.iter().map(|&n| {
        let problem = Problem::from_input(&random_input(n), MAX_CONTACTS).expect("valid");
        (format!("random-{n}"), problem)
    }));
    cases
}

fn program_alone(criterion: &mut Criterion) {
    let mut group = criterion.benchmark_group("program");
    for (name, problem) in cases() {
        let program = exact::main_program_of(&problem, Objective::Total, FrictionModel::Cone);
        let mut solver = StructuredSolver::new();
        let answer = solver.solve(&program).expect("in the class");
        assert!(
            answer.status.contains("Solved"),
            "{name}: {}",
            answer.status
        );
        group.bench_with_input(
            BenchmarkId::new("structured", &name),
            &program,
            |b, program| b.iter(|| solver.solve(black_box(program)).expect("in the class")),
        );
        group.bench_with_input(
            BenchmarkId::new("clarabel", &name),
            &program,
            |b, program| b.iter(|| exact::clarabel_program(black_box(program)).expect("solves")),
        );
    }
    group.finish();
}

fn certified(criterion: &mut Criterion) {
    let mut group = criterion.benchmark_group("certified");
    for (name, problem) in cases() {
        for (label, solver) in [
            ("structured", ConicSolver::Structured),
            ("clarabel", ConicSolver::Clarabel),
        ] {
            group.bench_with_input(BenchmarkId::new(label, &name), &problem, |b, problem| {
                b.iter(|| {
                    exact::solve(
                        black_box(problem),
                        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone)
                            .within(&Budget::UNLIMITED)
                            .using(solver),
                    )
                    .expect("solves")
                })
            });
        }
    }
    group.finish();
}

/// Two loads on one 4-contact grasp (the second 10% larger and turned a little): the
/// programs differ in `b` only. Each warm solve starts from the other load's answer.
fn warm(criterion: &mut Criterion) {
    let input = random_input(4);
    let mut changed = input.clone();
    changed.load.force = vec![
        input.load.force[0] * 1.1 + 0.05,
        input.load.force[1] * 1.1 - 0.05,
        input.load.force[2] * 1.1,
    ];
    let programs: Vec<_> = [&input, &changed]
        .iter()
        .map(|input| {
            let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
            exact::main_program_of(&problem, Objective::Total, FrictionModel::Cone)
        })
        .collect();
    assert_eq!(programs[0].a, programs[1].a, "a load change moves b only");
    let mut group = criterion.benchmark_group("load-change-4");
    let mut solver = StructuredSolver::new();
    solver.solve(&programs[0]).expect("in the class");
    let mut next = 1;
    group.bench_function("structured-warm", |b| {
        b.iter(|| {
            let answer = solver
                .solve_warm(black_box(&programs[next]))
                .expect("in the class");
            next = 1 - next;
            answer
        })
    });
    group.bench_function("structured-cold", |b| {
        b.iter(|| {
            let answer = solver
                .solve(black_box(&programs[next]))
                .expect("in the class");
            next = 1 - next;
            answer
        })
    });
    // The Newton steps on the dual alone (the default certified solve's first try, its
    // checks left out as the interior-point rows above leave them out): from the other
    // load's optimal multipliers, and from the least-norm ones.
    let problems_alone: Vec<Problem> = [&input, &changed]
        .iter()
        .map(|input| Problem::from_input(input, MAX_CONTACTS).expect("valid"))
        .collect();
    let optima: Vec<_> = (0..2)
        .map(|k| {
            exact::newton_program(&problems_alone[k], &programs[k], None)
                .expect("the steps reach the optimum")
        })
        .collect();
    for (label, warm) in [("newton-warm", true), ("newton-cold", false)] {
        group.bench_function(label, |b| {
            b.iter(|| {
                let start = warm.then(|| &optima[1 - next]);
                let answer = exact::newton_program(
                    black_box(&problems_alone[next]),
                    black_box(&programs[next]),
                    start,
                )
                .expect("the steps reach the optimum");
                next = 1 - next;
                answer
            })
        });
    }
    group.bench_function("clarabel-cold", |b| {
        b.iter(|| {
            let answer = exact::clarabel_program(black_box(&programs[next])).expect("solves");
            next = 1 - next;
            answer
        })
    });
    // The whole certified solve of each load in turn: on a family, which starts each
    // from the other load's optimal multipliers (Newton steps on the dual, no
    // interior-point run), and cold (the default one-off solve).
    let problems: Vec<Problem> = [&input, &changed]
        .iter()
        .map(|input| Problem::from_input(input, MAX_CONTACTS).expect("valid"))
        .collect();
    let mut family = exact::Family::new();
    family
        .solve_within(
            &problems[0],
            Objective::Total,
            FrictionModel::Cone,
            &Budget::UNLIMITED,
        )
        .expect("solves");
    group.bench_function("certified-family-warm", |b| {
        b.iter(|| {
            let solution = family
                .solve_within(
                    black_box(&problems[next]),
                    Objective::Total,
                    FrictionModel::Cone,
                    &Budget::UNLIMITED,
                )
                .expect("solves");
            next = 1 - next;
            solution
        })
    });
    group.bench_function("certified-cold", |b| {
        b.iter(|| {
            let solution = exact::solve(
                black_box(&problems[next]),
                &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
            )
            .map(|(solution, _)| solution)
            .expect("solves");
            next = 1 - next;
            solution
        })
    });
    group.finish();
    println!(
        "family warm starts: {} of its solves ({:?})",
        family.counts().warm_starts,
        family.counts()
    );
    // Iterations of each, for the record.
    println!(
        "Newton steps at 4 contacts: cold {}, warm {}",
        optima[1].iterations,
        exact::newton_program(&problems_alone[1], &programs[1], Some(&optima[0]))
            .expect("the steps reach the optimum")
            .iterations
    );
    let cold = solver.solve(&programs[0]).expect("in the class").iterations;
    let warm = solver.solve_warm(&programs[1]).expect("in the class");
    println!(
        "load change at 4 contacts: cold {cold} iterations, warm {} ({})",
        warm.iterations, warm.status
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(300));
    targets = program_alone, certified, warm
}
criterion_main!(benches);
