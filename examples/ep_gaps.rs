//! The default EP's gaps to the certified optimum over random certified grasps: the
//! evidence behind a change that moves the EP's bits (tests/ep/ep_pinned.rs), run before
//! and after it side by side (BENCHMARKS.md). Each line: objective, sizes, how many
//! runs, how many ended feasible, the worst, 90th percentile and median gap, the mean
//! generations and the total time.
//!
//! Run: `cargo run --release --example ep_gaps` (`-- 40` for 40 grasps a size, `-- 40
//! total` for one objective).

use std::time::Instant;

use grasp_force::request::{Method, Objective, SolverInput};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Request, SolverConfig, solve};

fn main() {
    let per_size: u64 = std::env::args()
        .nth(1)
        .map_or(20, |text| text.parse().expect("a count"));
    let objectives = match std::env::args().nth(2).as_deref() {
        Some("total") => vec![Objective::Total],
        Some("normal") => vec![Objective::Normal],
        _ => vec![Objective::Total, Objective::Normal],
    };
    for objective in objectives {
        for sizes in [3..=5, 6..=10, 11..=16] {
            let mut gaps = Vec::new();
            let (mut runs, mut feasible, mut generations) = (0u64, 0u64, 0u64);
            let started = Instant::now();
            for size in sizes.clone() {
                for index in 0..per_size {
                    let seed = 50_000 + 1000 * size as u64 + index;
                    let problem = scenario::certified(seed, size, ScenarioOptions::MIXED)
                        .expect("a certified grasp");
                    let input = SolverInput {
                        method: Some(Method::Ep),
                        objective: Some(objective),
                        seed: Some(index + 1),
                        ..Default::default()
                    };
                    let config = SolverConfig::from_input(&input, "solver").expect("settings");
                    let solution = solve(&Request::new(problem, config)).expect("a solution");
                    runs += 1;
                    generations += solution.generations.unwrap_or(0);
                    if solution.feasible {
                        feasible += 1;
                        if let Some(optimum) = solution.optimum {
                            gaps.push(optimum.gap);
                            if optimum.gap > 5e-7 {
                                eprintln!(
                                    "{objective:?} seed {seed} size {size}: gap {:.2e}, {:?}, {} generations",
                                    optimum.gap,
                                    solution.status,
                                    solution.generations.unwrap_or(0)
                                );
                            }
                        }
                    }
                }
            }
            gaps.sort_by(f64::total_cmp);
            let at = |q: f64| gaps[((gaps.len() - 1) as f64 * q).round() as usize];
            println!(
                "{objective:?} {}-{} contacts: {runs} runs, {feasible} feasible, gap worst \
                 {:.2e} p90 {:.2e} median {:.2e}, {:.0} generations, {:.2} s",
                sizes.start(),
                sizes.end(),
                at(1.0),
                at(0.9),
                at(0.5),
                generations as f64 / runs as f64,
                started.elapsed().as_secs_f64()
            );
        }
    }
}
