//! EP timings (criterion): candidate evaluations per second for 4, 8 and 32 contacts in the
//! null-space and dual encodings, and whole solves (default settings: the dual encoding)
//! of a paper example and of random grasps of 4 and 8 contacts.
//! Kept short: `cargo bench --bench ep` takes about a minute.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use grasp_force::dual::DualEvaluator;
use grasp_force::ep::{self, affine::Evaluator, settings::DEFAULT_WEIGHTS};
use grasp_force::request::{Encoding, Method, Objective, SolverConfig, SolverInput};
use grasp_force::scenario::{self, ScenarioOptions};
use rand::{RngExt, SeedableRng};

/// Strings evaluated per benchmark iteration.
const STRINGS: usize = 64;

/// `STRINGS` strings of `dimension` genes, uniform in [-1, 1).
fn random_strings(rng: &mut impl rand::Rng, dimension: usize) -> Vec<Vec<f64>> {
    (0..STRINGS)
        .map(|_| {
            (0..dimension)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect()
}

/// A random grasp certified feasible by the exact solver, in the default mix.
fn certified(seed: u64, contacts: usize) -> grasp_force::Problem {
    scenario::certified(seed, contacts, ScenarioOptions::MIXED).expect("the exact solver runs")
}

fn evaluations(c: &mut Criterion) {
    let mut group = c.benchmark_group("ep_evaluation");
    group.measurement_time(Duration::from_secs(2));
    group.warm_up_time(Duration::from_millis(500));
    for contacts in [4, 8, 32] {
        let problem = certified(500 + contacts as u64, contacts);
        let mut evaluator = Evaluator::new(
            &problem,
            Encoding::NullSpace,
            Objective::Total,
            DEFAULT_WEIGHTS,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let strings = random_strings(&mut rng, evaluator.dimension());
        group.throughput(Throughput::Elements(STRINGS as u64));
        group.bench_function(format!("{contacts}_contacts"), |b| {
            b.iter(|| {
                for string in &strings {
                    black_box(evaluator.evaluate(black_box(string)));
                }
            })
        });
        // The dual encoding: 6 + K multipliers, forces by cone projection.
        let mut dual = DualEvaluator::from_parts(
            evaluator.dual_parts(),
            evaluator.scaled_wrench(problem.load()),
            Objective::Total,
        );
        let strings = random_strings(&mut rng, dual.dimension());
        group.bench_function(format!("dual_{contacts}_contacts"), |b| {
            b.iter(|| {
                for string in &strings {
                    black_box(dual.evaluate(black_box(string)));
                }
            })
        });
    }
    group.finish();
}

fn solves(c: &mut Criterion) {
    let mut group = c.benchmark_group("ep_solve");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(3));
    group.warm_up_time(Duration::from_millis(500));
    let input = SolverInput {
        method: Some(Method::Ep),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&input, "solver").unwrap();
    let cases = [
        (
            "paper-ex2-iso".to_owned(),
            scenario::paper_example("paper-ex2-iso").expect("a shipped example"),
        ),
        ("random_4".to_owned(), certified(1004, 4)),
        ("random_8".to_owned(), certified(1008, 8)),
    ];
    for (name, problem) in cases {
        group.bench_function(name, |b| {
            b.iter(|| black_box(ep::solve(&problem, &config).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, evaluations, solves);
criterion_main!(benches);
