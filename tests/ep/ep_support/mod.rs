//! The EP tests' grasps, from the library's one generator ([`grasp_force::scenario`]):
//! the paper's examples and certified random grasps, unwrapped for tests.

#![allow(dead_code)]

use grasp_force::Problem;
pub use grasp_force::scenario::PAPER_EXAMPLES;
use grasp_force::scenario::{self, ScenarioOptions};

pub const MIXED: ScenarioOptions = ScenarioOptions::MIXED;

/// One of the shipped paper examples by name (`paper-ex1-iso`).
pub fn paper_example(name: &str) -> Problem {
    scenario::paper_example(name).expect("the paper examples ship with the crate")
}

/// A random grasp certified feasible by the exact solver ([`scenario::certified`]).
pub fn random_feasible_grasp(seed: u64, contacts: usize, options: ScenarioOptions) -> Problem {
    scenario::certified(seed, contacts, options).expect("the exact solver runs")
}
