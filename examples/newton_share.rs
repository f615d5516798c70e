//! How often the exact solve's first try, Newton steps on the dual from the least-norm
//! multipliers, answers a random grasp without an interior-point run, in how many
//! steps, and what a certified solve costs: feasible grasps (`scenario::feasible`) and
//! infeasible ones (`scenario::infeasible`, where the steps must give up and the
//! interior-point solver proves infeasibility), 200 of each size, torque limits and
//! orthotropic friction mixed in. Run: `taskset -c 1 cargo run --release --example
//! newton_share`.

use std::time::Instant;

use grasp_force::exact::{self, NEWTON_NOTE};
use grasp_force::model::{MAX_CONTACTS, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Problem, Status};

const GRASPS: u64 = 200;

fn main() {
    println!(
        "| grasps | contacts | optimal / infeasible | answered by the Newton steps | steps: mean, median, max | certified solve: median, mean |"
    );
    println!("|---|---|---|---|---|---|");
    for (label, generate) in [
        (
            "feasible",
            scenario::feasible as fn(u64, usize, ScenarioOptions) -> ProblemInput,
        ),
        ("infeasible", scenario::infeasible),
    ] {
        for contacts in [3, 4, 8, 16, 64] {
            let problems: Vec<Problem> = (0..GRASPS)
                .map(|seed| {
                    Problem::from_input(
                        &generate(seed, contacts, ScenarioOptions::MIXED),
                        MAX_CONTACTS,
                    )
                    .expect("generated grasps are valid")
                })
                .collect();
            let mut steps = Vec::new();
            let (mut optimal, mut infeasible) = (0, 0);
            let mut times = Vec::new();
            for problem in &problems {
                let started = Instant::now();
                let (solution, certificate) = exact::solve(
                    problem,
                    &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
                )
                .expect("solves");
                times.push(started.elapsed().as_secs_f64() * 1e6);
                match solution.status {
                    Status::Optimal => optimal += 1,
                    Status::Infeasible => infeasible += 1,
                    _ => {}
                }
                if certificate.notes.iter().any(|note| note == NEWTON_NOTE) {
                    steps.push(solution.iterations.unwrap_or(0));
                }
            }
            times.sort_by(f64::total_cmp);
            let mean_us = times.iter().sum::<f64>() / times.len() as f64;
            let median_us = times[times.len() / 2];
            steps.sort_unstable();
            let (mean, median, max) = if steps.is_empty() {
                ("-".to_owned(), "-".to_owned(), "-".to_owned())
            } else {
                (
                    format!(
                        "{:.1}",
                        steps.iter().sum::<u64>() as f64 / steps.len() as f64
                    ),
                    steps[steps.len() / 2].to_string(),
                    steps[steps.len() - 1].to_string(),
                )
            };
            println!(
                "| {label} | {contacts} | {optimal} / {infeasible} | {} of {GRASPS} | {mean}, {median}, {max} | {median_us:.1} us, {mean_us:.1} us |",
                steps.len()
            );
        }
    }
}
