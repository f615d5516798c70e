//! EP timings (criterion): candidate evaluations per second for 4, 8 and 32 contacts in the
//! null-space and dual encodings, and whole solves (default settings: the dual encoding)
//! of a paper example and of random grasps of 4 and 8 contacts; and the default EP's
//! time to a 1e-6 gap on soft-finger grasps of 3-16 contacts beside the same contacts as
//! point contacts (`ep_to_gap`).
//! Kept short: `cargo bench --bench ep` takes about two minutes.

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

/// A random grasp of the default mix (`scenario::feasible`) with every contact a soft
/// finger of torsional friction 0.02-0.2 of the grasp's spread, and a torque about the
/// first contact's normal added to the load (what torsion holds); `None` unless the
/// exact solver finds it feasible.
fn soft(seed: u64, contacts: usize) -> Option<grasp_force::Problem> {
    let mut input = scenario::feasible(seed, contacts, ScenarioOptions::MIXED);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let positions: Vec<nalgebra::Vector3<f64>> = input
        .contacts
        .iter()
        .map(|contact| nalgebra::Vector3::from_row_slice(&contact.position))
        .collect();
    let centre = positions.iter().sum::<nalgebra::Vector3<f64>>() / positions.len() as f64;
    let spread = positions
        .iter()
        .map(|p| (p - centre).norm())
        .fold(0.0, f64::max);
    for contact in &mut input.contacts {
        contact.torsional_friction = Some(spread * rng.random_range(0.02..0.2));
    }
    let normal = nalgebra::Vector3::from_row_slice(&input.contacts[0].normal).normalize();
    let force = nalgebra::Vector3::from_row_slice(&input.load.force).norm();
    let torque = input.load.torque.as_deref().map_or(
        nalgebra::Vector3::zeros(),
        nalgebra::Vector3::from_row_slice,
    ) + normal * (0.05 * force * spread);
    input.load.torque = Some(torque.as_slice().to_vec());
    let problem = grasp_force::Problem::from_input(&input, 256).ok()?;
    optimum(&problem).map(|_| problem)
}

/// The same grasp with its contacts as point contacts (its own load, which they hold).
fn point(seed: u64, contacts: usize) -> grasp_force::Problem {
    certified(seed, contacts)
}

/// The certified optimum's norm under `total`, if the grasp holds its load.
fn optimum(problem: &grasp_force::Problem) -> Option<f64> {
    let options = grasp_force::exact::ExactOptions::new(
        Objective::Total,
        grasp_force::request::FrictionModel::Cone,
    );
    let (solution, _) = grasp_force::exact::solve(problem, &options).ok()?;
    (solution.status == grasp_force::Status::Optimal).then_some(solution.norm)
}

/// The default EP (the dual encoding) stepped until its best feasible norm is within
/// 1e-6 of the certified optimum (or it stops): the time to that gap, the exact
/// reference solve excluded.
fn to_gap(c: &mut Criterion) {
    let mut group = c.benchmark_group("ep_to_gap");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(2));
    group.warm_up_time(Duration::from_millis(300));
    let input = SolverInput {
        method: Some(Method::Ep),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&input, "solver").unwrap();
    for contacts in [3, 4, 6, 8, 12, 16] {
        let seed = (2000..2100)
            .find(|&seed| soft(seed, contacts).is_some())
            .expect("a feasible soft grasp");
        let cases = [
            ("soft", soft(seed, contacts).unwrap()),
            ("point", point(seed, contacts)),
        ];
        for (kind, problem) in cases {
            let target = optimum(&problem).expect("feasible") * (1.0 + 1e-6);
            group.bench_function(format!("{kind}_{contacts}"), |b| {
                b.iter(|| {
                    let mut run = ep::Run::from_config(&problem, &config).unwrap();
                    let reached = loop {
                        run.step();
                        let reached = run.best_feasible_norm().is_some_and(|n| n <= target);
                        if reached || run.stop_reason().is_some() {
                            break reached;
                        }
                    };
                    // A run that stopped short would time its stop, not the gap.
                    assert!(reached, "{kind}_{contacts}: stopped before a 1e-6 gap");
                    black_box(reached)
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, evaluations, solves, to_gap);
criterion_main!(benches);
