//! What the requests are made of: the problems (the paper's examples, feasible
//! scenarios, and a few grasps that cannot hold) and the EP settings sent with them.

use grasp_force::model::ProblemInput;
use grasp_force::request::{Encoding, Method, SolverInput};
use grasp_force::scenario::{self, ScenarioOptions};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// How many of the problems, the last ones, no grasp can hold.
pub const INFEASIBLE: usize = 2;

pub fn problems() -> Vec<ProblemInput> {
    let mut problems: Vec<ProblemInput> = [
        "paper-ex1-iso",
        "paper-ex1-ortho",
        "paper-ex2-iso",
        "paper-ex2-ortho",
    ]
    .iter()
    .map(|name| {
        let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
        serde_json::from_str(&std::fs::read_to_string(&path).expect("an example"))
            .expect("a problem")
    })
    .collect();
    for seed in 0..12 {
        let contacts = [3, 4, 6, 8][seed as usize % 4];
        problems.push(scenario::feasible(
            seed,
            contacts,
            ScenarioOptions::default(),
        ));
    }
    for seed in 0..INFEASIBLE as u64 {
        problems.push(scenario::infeasible(seed, 4, ScenarioOptions::default()));
    }
    problems
}

/// EP settings with a seed and a generation limit (never a wall-time limit: a time
/// limit would make the answer depend on the machine's load).
pub fn ep_solver(rng: &mut ChaCha8Rng, generations: (u64, u64)) -> SolverInput {
    let encoding = match rng.random_range(0..10) {
        0..6 => None,
        6..9 => Some(Encoding::NullSpace),
        _ => Some(Encoding::Normal),
    };
    SolverInput {
        method: Some(Method::Ep),
        encoding,
        seed: Some(rng.random()),
        max_generations: Some(rng.random_range(generations.0..generations.1)),
        ..SolverInput::default()
    }
}
