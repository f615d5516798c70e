//! Exact solve time for random feasible grasps of 3 to 64 contacts and for the paper's
//! examples. After criterion's timings it prints Clarabel's own reported solve time for
//! the same problems, so that our overhead (building the program, checks) shows as a
//! ratio. Run: `cargo bench --bench exact`.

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

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = exact_solve
}
criterion_main!(benches);
