//! Produces the EP tables of BENCHMARKS.md: gap to the certified optimum, residuals,
//! generations, evaluations and wall time of both encodings over the paper examples and
//! random feasible grasps, and the CMA-ES baseline (the `cmaes` crate) over the same
//! null-space coordinates with the same penalty, with the ratio of times to a 1e-4 gap.
//!
//! Run: `cargo run --release --example ep_table` (a few minutes on one core), or
//! `cargo run --release --example ep_table -- 4,8` for chosen sizes (0: paper examples).

use std::time::Instant;

use grasp_force::check::Scales;
use grasp_force::ep::affine::Evaluator;
use grasp_force::request::{
    Encoding, FrictionModel, Method, Objective, SolverConfig, SolverInput, StepSize,
};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Problem, Status, exact};

/// Gap at which "time to gap" is measured.
const TARGET_GAP: f64 = 1e-4;
const SEEDS: u64 = 10;
const GRASPS_PER_SIZE: u64 = 3;

struct Run {
    gap: f64,
    worst_residual: f64,
    feasible: bool,
    generations: u64,
    evaluations: u64,
    ms: f64,
    ms_to_target: Option<f64>,
}

fn cases(size: usize) -> (String, Vec<Problem>) {
    if size == 0 {
        let problems = scenario::PAPER_EXAMPLES
            .iter()
            .map(|name| scenario::paper_example(name).expect("a shipped example"))
            .collect();
        ("paper examples (4)".to_owned(), problems)
    } else {
        let problems = (0..GRASPS_PER_SIZE)
            .map(|index| {
                scenario::certified(
                    10_000 + 100 * size as u64 + index,
                    size,
                    ScenarioOptions::MIXED,
                )
                .expect("the exact solver runs")
            })
            .collect();
        (
            format!("random, {size} contacts ({GRASPS_PER_SIZE})"),
            problems,
        )
    }
}

fn run_ep(problem: &Problem, optimum: f64, encoding: Encoding, step: StepSize, seed: u64) -> Run {
    let input = SolverInput {
        method: Some(Method::Ep),
        encoding: Some(encoding),
        step_size: Some(step),
        seed: Some(seed),
        // `EP_TABLE_POPULATION=32` measures another population (default settings else).
        population: std::env::var("EP_TABLE_POPULATION")
            .ok()
            .map(|text| text.parse().expect("a population size")),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&input, "solver").unwrap();
    let started = Instant::now();
    let mut ep = grasp_force::ep::Run::from_config(problem, &config).unwrap();
    let mut ms_to_target = None;
    let status = loop {
        ep.step();
        if ms_to_target.is_none()
            && ep
                .best_feasible_norm()
                .is_some_and(|norm| norm <= optimum * (1.0 + TARGET_GAP))
        {
            ms_to_target = Some(started.elapsed().as_secs_f64() * 1e3);
        }
        if let Some(status) = ep.stop_reason() {
            break status;
        }
    };
    let solution = ep.answer(status).unwrap();
    let ms = solution.elapsed_us as f64 / 1e3;
    let scales = Scales::of(problem);
    Run {
        gap: solution.optimum.map_or(f64::NAN, |optimum| optimum.gap),
        worst_residual: solution.residuals.worst_relative(scales),
        feasible: solution.feasible,
        generations: solution.generations.unwrap_or(0),
        evaluations: solution.evaluations.unwrap_or(0),
        ms,
        ms_to_target,
    }
}

/// CMA-ES over the null-space coordinates minimising the same penalised energy (eq. 9
/// with the default weights); its answer is the best feasible point it evaluated.
fn run_cmaes(problem: &Problem, optimum: f64, seed: u64) -> Run {
    let started = Instant::now();
    let weights = grasp_force::ep::settings::DEFAULT_WEIGHTS;
    let mut evaluator = Evaluator::new(problem, Encoding::NullSpace, Objective::Total, weights);
    let dimension = evaluator.dimension();
    let force = evaluator.frame.force;
    let mut best_feasible = f64::INFINITY;
    let mut ms_to_target = None;
    let mut evaluations = 0u64;
    let objective = |x: &cmaes::DVector<f64>| {
        let score = evaluator.evaluate(x.as_slice());
        evaluations += 1;
        if score.feasible && score.objective < best_feasible {
            best_feasible = score.objective;
            if ms_to_target.is_none() && best_feasible * force <= optimum * (1.0 + TARGET_GAP) {
                ms_to_target = Some(started.elapsed().as_secs_f64() * 1e3);
            }
        }
        score.energy
    };
    let mut cmaes = cmaes::CMAESOptions::new(vec![0.0; dimension], 0.3)
        .max_function_evals(200_000)
        .tol_fun(1e-13)
        .seed(seed)
        .build(objective)
        .unwrap();
    let result = cmaes.run();
    let generations = cmaes.generation() as u64;
    drop(cmaes);
    let _ = result;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    let norm = best_feasible * force;
    Run {
        gap: if norm.is_finite() {
            (norm - optimum) / optimum
        } else {
            f64::NAN
        },
        // Only points that passed the evaluator's strict feasibility test are kept.
        worst_residual: f64::NAN,
        feasible: norm.is_finite(),
        generations,
        evaluations,
        ms,
        ms_to_target,
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    if values.is_empty() {
        f64::NAN
    } else {
        values[values.len() / 2]
    }
}

fn worst(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

struct Summary {
    median_gap: f64,
    median_ms_to_target: f64,
}

fn row(label: &str, runs: &[Run]) -> Summary {
    let mut gaps: Vec<f64> = runs.iter().map(|run| run.gap).collect();
    let mut ms: Vec<f64> = runs.iter().map(|run| run.ms).collect();
    let mut generations: Vec<f64> = runs.iter().map(|run| run.generations as f64).collect();
    let mut evaluations: Vec<f64> = runs.iter().map(|run| run.evaluations as f64).collect();
    let reached: Vec<f64> = runs.iter().filter_map(|run| run.ms_to_target).collect();
    let mut to_target = reached.clone();
    let infeasible = runs.iter().filter(|run| !run.feasible).count();
    let worst_gap = worst(&gaps);
    let summary = Summary {
        median_gap: median(&mut gaps),
        median_ms_to_target: if reached.len() * 2 > runs.len() {
            median(&mut to_target)
        } else {
            f64::NAN
        },
    };
    println!(
        "| {label} | {:.1e} | {:.1e} | {} | {}/{} | {:.0} | {:.0} | {:.2} | {:.2} | {}/{} | {} |",
        summary.median_gap,
        worst_gap,
        {
            let residual = worst(
                &runs
                    .iter()
                    .map(|run| run.worst_residual)
                    .collect::<Vec<_>>(),
            );
            if !residual.is_finite() {
                "strict test".to_owned()
            } else {
                format!("{residual:.1e}")
            }
        },
        infeasible,
        runs.len(),
        median(&mut generations),
        median(&mut evaluations),
        median(&mut ms),
        worst(&ms),
        reached.len(),
        runs.len(),
        if summary.median_ms_to_target.is_nan() {
            "-".to_owned()
        } else {
            format!("{:.2}", summary.median_ms_to_target)
        },
    );
    summary
}

/// `EP_TABLE_ONLY=dual,cmaes` keeps only the rows whose solver name contains one of the
/// words (case-insensitive), to measure one change quickly.
fn chosen(name: &str) -> bool {
    match std::env::var("EP_TABLE_ONLY") {
        Ok(words) => words
            .split(',')
            .any(|word| name.to_lowercase().contains(&word.to_lowercase())),
        Err(_) => true,
    }
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .nth(1)
        .map(|text| text.split(',').map(|size| size.parse().unwrap()).collect())
        .unwrap_or_else(|| vec![0, 3, 4, 6, 8, 16]);
    println!(
        "| cases | solver | median gap | worst gap | worst residual (rel.) | not feasible | \
         median generations | median evaluations | median ms | worst ms | reached 1e-4 | \
         median ms to 1e-4 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut ratios = Vec::new();
    for size in sizes {
        let (label, problems) = cases(size);
        let optima: Vec<f64> = problems
            .iter()
            .map(|problem| {
                let solution = exact::solve(
                    problem,
                    &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
                )
                .map(|(solution, _)| solution)
                .unwrap();
                assert_eq!(solution.status, Status::Optimal);
                solution.norm
            })
            .collect();
        let mut ours = Vec::new();
        let configurations: &[(&str, Encoding, StepSize)] = &[
            ("EP normal, eq. 11", Encoding::Normal, StepSize::Fitness),
            (
                "EP null_space, eq. 11",
                Encoding::NullSpace,
                StepSize::Fitness,
            ),
            (
                "EP null_space, self-adaptive",
                Encoding::NullSpace,
                StepSize::SelfAdaptive,
            ),
            (
                "EP dual, CMA-ES core",
                Encoding::Dual,
                StepSize::SelfAdaptive,
            ),
        ];
        for &(name, encoding, step) in configurations {
            if !chosen(name) {
                continue;
            }
            let runs: Vec<Run> = problems
                .iter()
                .zip(&optima)
                .enumerate()
                .flat_map(|(case, (problem, &optimum))| {
                    (0..SEEDS).map(move |seed| {
                        let run = run_ep(problem, optimum, encoding, step, seed);
                        // `EP_TABLE_RUNS=1` lists every run (case, seed) on stderr.
                        if std::env::var_os("EP_TABLE_RUNS").is_some() {
                            eprintln!(
                                "{name} case {case} seed {seed}: gap {:.1e}, {} generations, \
                                 {:.2} ms, to 1e-4 {:?} ms",
                                run.gap, run.generations, run.ms, run.ms_to_target
                            );
                        }
                        run
                    })
                })
                .collect();
            let summary = row(&format!("{label} | {name}"), &runs);
            if step == StepSize::SelfAdaptive {
                ours.push(summary);
            }
        }
        if !chosen("CMA-ES (cmaes crate)") {
            continue;
        }
        let runs: Vec<Run> = problems
            .iter()
            .zip(&optima)
            .flat_map(|(problem, &optimum)| {
                (0..SEEDS).map(move |seed| run_cmaes(problem, optimum, seed))
            })
            .collect();
        let baseline = row(&format!("{label} | CMA-ES (cmaes crate), penalty"), &runs);
        if let [null_space, dual] = &ours[..] {
            ratios.push((
                label,
                null_space.median_ms_to_target / baseline.median_ms_to_target,
                dual.median_ms_to_target / baseline.median_ms_to_target,
            ));
        }
    }
    println!();
    println!(
        "| cases | time to 1e-4, EP null_space / CMA-ES (medians) | EP dual / CMA-ES (medians) |"
    );
    println!("|---|---|---|");
    for (label, null_space, dual) in ratios {
        println!("| {label} | {null_space:.3} | {dual:.3} |");
    }
}
