//! How closely the two exact solvers agree on the optimal forces, and what a certified
//! solve costs with each: 300 random grasps each of 3, 4 and 8 contacts
//! (`scenario::certified`, orthotropic friction and torque limits mixed in), objective
//! `total`, friction cones, solved by the default (structured) exact solve and by
//! Clarabel alone; the largest distance between their forces per grasp, relative to the
//! optimal norm. The source of BENCHMARKS.md's figures on the exact solver's polish.
//!
//! Run: `taskset -c 1 cargo run --release --example force_agreement`.

use grasp_force::budget::Budget;
use grasp_force::exact::{self, ConicSolver};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};

fn main() {
    let mut worst: f64 = 0.0;
    let (mut beyond_micro, mut beyond_hundredth_micro, mut optimal) = (0, 0, 0);
    let mut seconds = [0.0f64; 2];
    for contacts in [3usize, 4, 8] {
        for seed in 0..300u64 {
            let Ok(problem) = scenario::certified(
                50_000 + 1000 * contacts as u64 + seed,
                contacts,
                ScenarioOptions::MIXED,
            ) else {
                continue;
            };
            let mut solutions = Vec::new();
            for (index, solver) in [ConicSolver::Structured, ConicSolver::Clarabel]
                .into_iter()
                .enumerate()
            {
                let started = std::time::Instant::now();
                let (solution, _) = exact::solve(
                    &problem,
                    &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone)
                        .within(&Budget::UNLIMITED)
                        .using(solver),
                )
                .expect("the exact solve runs");
                seconds[index] += started.elapsed().as_secs_f64();
                solutions.push(solution);
            }
            if solutions
                .iter()
                .any(|solution| solution.status != grasp_force::Status::Optimal)
            {
                continue;
            }
            optimal += 1;
            let distance = solutions[0]
                .world_forces()
                .iter()
                .zip(solutions[1].world_forces())
                .map(|(ours, theirs)| (ours - theirs).norm())
                .fold(0.0, f64::max)
                / solutions[1].norm;
            worst = worst.max(distance);
            beyond_micro += usize::from(distance > 1e-6);
            beyond_hundredth_micro += usize::from(distance > 1e-8);
        }
    }
    println!(
        "{optimal} optimal on both; forces further apart than 1e-6: {beyond_micro}, than 1e-8: \
         {beyond_hundredth_micro}; worst {worst:.1e}; mean certified solve: structured {:.1} us, \
         Clarabel {:.1} us",
        seconds[0] / optimal as f64 * 1e6,
        seconds[1] / optimal as f64 * 1e6
    );
}
