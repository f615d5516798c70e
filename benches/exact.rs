//! Exact solve time for random feasible grasps of 3 to 64 contacts and for the paper's
//! examples. After criterion's timings it prints Clarabel's own reported solve time for
//! the same problems, so that our overhead (building the program, checks) shows as a
//! ratio. Run: `cargo bench --bench exact`. The `soft` group: the certified soft-finger
//! solve beside the point-contact one and Clarabel's (`cargo bench --bench exact -- soft`).

use std::hint::black_box;
use std::time::Instant;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use grasp_force::Problem;
use grasp_force::exact;
use grasp_force::model::MAX_CONTACTS;
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};

const SIZES: [usize; 6] = [3, 4, 8, 16, 32, 64];
const EXAMPLES: [&str; 4] = [
    "paper-ex1-iso",
    "paper-ex1-ortho",
    "paper-ex2-iso",
    "paper-ex2-ortho",
];
const SEED: u64 = 2026;

fn random_problem(contacts: usize) -> Problem {
    let input = scenario::feasible(SEED, contacts, ScenarioOptions::default());
    Problem::from_input(&input, MAX_CONTACTS).expect("valid")
}

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    grasp_force::parse::problem(&std::fs::read(path).expect("exists")).expect("valid")
}

fn cases() -> Vec<(String, Problem)> {
    let mut cases: Vec<(String, Problem)> = EXAMPLES
        .iter()
        .map(|name| (name.to_string(), example(name)))
        .collect();
    cases.extend(
        SIZES
            .iter()
            .map(|&n| (format!("random-{n}"), random_problem(n))),
    );
    cases
}

fn exact_solve(criterion: &mut Criterion) {
    let mut group = criterion.benchmark_group("exact");
    for (name, problem) in cases() {
        group.bench_with_input(
            BenchmarkId::from_parameter(&name),
            &problem,
            |b, problem| {
                b.iter(|| {
                    exact::solve(
                        black_box(problem),
                        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
                    )
                    .map(|(solution, _)| solution)
                })
            },
        );
    }
    group.finish();
    // `cargo test --all-targets` runs benches once as tests: skip the long table then.
    if std::env::args().any(|arg| arg == "--bench") {
        print_overhead();
    }
}

/// Median of our whole solve against the median of Clarabel's own solve time.
fn print_overhead() {
    println!("\ncase | ours (median us) | clarabel (median us) | ratio | iterations");
    for (name, problem) in cases() {
        let mut ours = Vec::new();
        let mut theirs = Vec::new();
        let mut iterations = 0;
        for _ in 0..51 {
            let started = Instant::now();
            let (solution, certificate) = exact::solve(
                &problem,
                &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
            )
            .expect("solves");
            ours.push(started.elapsed().as_secs_f64() * 1e6);
            theirs.push(certificate.solver_seconds * 1e6);
            iterations = solution.iterations.unwrap_or(0);
        }
        let (ours, theirs) = (median(&mut ours), median(&mut theirs));
        println!(
            "{name} | {ours:.0} | {theirs:.0} | {:.2} | {iterations}",
            ours / theirs
        );
    }
}

/// The soft-finger grasp of the point-contact grasp `random_problem(contacts)`: the same
/// contacts, each with torsional friction 0.05 (a twentieth of the box the generator
/// draws contacts on).
fn soft_problem(contacts: usize) -> Problem {
    let mut input = scenario::feasible(SEED, contacts, ScenarioOptions::default());
    for contact in &mut input.contacts {
        contact.torsional_friction = Some(0.05);
    }
    Problem::from_input(&input, MAX_CONTACTS).expect("valid")
}

/// The certified soft-finger solve against the point-contact solve of the same contacts
/// and against the soft solve on Clarabel alone (`ConicSolver::Clarabel`), at 4 and 64
/// contacts. Run: `cargo bench --bench exact -- soft`.
fn soft_fingers(criterion: &mut Criterion) {
    let options = exact::ExactOptions::new(Objective::Total, FrictionModel::Cone);
    let clarabel = options.using(exact::ConicSolver::Clarabel);
    let mut group = criterion.benchmark_group("soft");
    for contacts in [4, 64] {
        let (point, soft) = (random_problem(contacts), soft_problem(contacts));
        for (name, problem, options) in [
            ("point", &point, &options),
            ("soft", &soft, &options),
            ("soft-clarabel", &soft, &clarabel),
        ] {
            group.bench_with_input(BenchmarkId::new(name, contacts), problem, |b, problem| {
                b.iter(|| exact::solve(black_box(problem), options).map(|(s, _)| s))
            });
        }
    }
    group.finish();
    if std::env::args().any(|arg| arg == "--bench") {
        print_soft_table(&options, &clarabel);
    }
}

/// Medians of the three solves, run in turn (point, soft, soft on Clarabel) 101 times so
/// that the machine's drift falls on all alike, and their ratios; then the
/// interior-point runs alone on the main programs (`exact::main_program_of`, no Newton
/// steps on the dual, no checks): the structured solver on the point and the soft
/// program, and Clarabel on the soft one (`exact::clarabel_program`).
fn print_soft_table(options: &exact::ExactOptions<'_>, clarabel: &exact::ExactOptions<'_>) {
    println!(
        "\ncontacts | point (median us) | soft (median us) | soft on Clarabel (median us) | soft/point | soft/Clarabel | soft status | soft stage"
    );
    for contacts in [4, 64] {
        let (point, soft) = (random_problem(contacts), soft_problem(contacts));
        let mut times = [Vec::new(), Vec::new(), Vec::new()];
        let mut status = None;
        for _ in 0..101 {
            for (k, (problem, options)) in [(&point, options), (&soft, options), (&soft, clarabel)]
                .into_iter()
                .enumerate()
            {
                let started = Instant::now();
                let (solution, certificate) = exact::solve(problem, options).expect("solves");
                times[k].push(started.elapsed().as_secs_f64() * 1e6);
                if k == 1 {
                    status = Some((solution.status, certificate.stage, certificate.notes));
                }
            }
        }
        let [a, b, c] = times.map(|mut t| median(&mut t));
        let (status, stage, notes) = status.expect("ran");
        assert!(
            notes.iter().all(|note| note == exact::NEWTON_NOTE),
            "the soft solve was handed on: {notes:?}"
        );
        println!(
            "{contacts} | {a:.0} | {b:.0} | {c:.0} | {:.2} | {:.2} | {status:?} | {stage:?}",
            b / a,
            b / c
        );
    }
    println!(
        "\ncontacts | point program, structured IPM (median us) | soft program, structured IPM | soft program, Clarabel | soft/point | soft/Clarabel | iterations (point, soft, Clarabel)"
    );
    for contacts in [4, 64] {
        let programs = [random_problem(contacts), soft_problem(contacts)]
            .map(|problem| exact::main_program_of(&problem, Objective::Total, FrictionModel::Cone));
        let mut solver = exact::StructuredSolver::new();
        let mut times = [Vec::new(), Vec::new(), Vec::new()];
        let mut iterations = [0; 3];
        for _ in 0..101 {
            for k in 0..3 {
                let started = Instant::now();
                let answer = if k < 2 {
                    solver.solve(&programs[k]).expect("in the class")
                } else {
                    exact::clarabel_program(&programs[1]).expect("solves")
                };
                times[k].push(started.elapsed().as_secs_f64() * 1e6);
                iterations[k] = answer.iterations;
            }
        }
        let [a, b, c] = times.map(|mut t| median(&mut t));
        println!(
            "{contacts} | {a:.0} | {b:.0} | {c:.0} | {:.2} | {:.2} | {iterations:?}",
            b / a,
            b / c
        );
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = exact_solve, soft_fingers
}
criterion_main!(benches);
