//! The paper's Evolutionary Programming solver (sec. 3, eq. 8-11, Fig. 2), run one
//! generation at a time so that a caller can watch it, stop it, or change its load.
//!
//! Shaped after argmin's core: a solver, an executor and observers.
//!
//! - [`Solver`] ([`solver`]): the EP's state and one generation of it; its
//!   [`Strategy`] ([`strategy`]: `Paper`, `NullSpace`, `Dual`, one file each) breeds
//!   and scores the strings;
//! - [`Run`] ([`run`]): the executor: limits, clock, the per-load segment, and the one
//!   loop [`Run::drive`], steered by an [`Observer`] (in the same file: the trait names
//!   the run it watches) that before each generation says go on, take a new load, or
//!   stop, and after it sees its [`GenerationRecord`] ([`record`]);
//! - [`answer`]: a run turned into a `Solution` ([`Run::answer`]): the final repair, the
//!   gap to the certified optimum, the detail texts;
//! - [`settings`]: the EP's enums, defaults and validated settings;
//! - [`affine`]: what a string means (the two feasible encodings as affine maps) and its
//!   energy, eq. 9; [`dual`]: the dual encoding's evaluator;
//! - [`population`]: the expanding population and fitness, eq. 10;
//! - [`mutation`]: the Gaussian mutation of eq. 11; [`cma`]: the CMA-ES of the
//!   `self_adaptive` step size and of the dual encoding;
//! - [`interrupt`]: the deadline and cancellation check a generation polls between
//!   evaluations, so no run overruns its limit by more than one evaluation;
//! - [`cost`]: the bytes and flops of a run estimated before it runs;
//! - [`convergence`]: the stop criterion of sec. 5; [`repair`]: the final step that
//!   makes the answer feasible.
//!
//! A generation: the `population` fittest strings breed one offspring each; the offspring
//! join the population, which so expands; when it reaches `max_population` the worst
//! half is eliminated. The run stops when the last 5 best norms have (near) zero
//! standard deviation, or at a limit. BENCHMARKS.md measures all encodings against each
//! other and against CMA-ES.
//!
//! Random numbers come from ChaCha8 (`rand_chacha`), whose stream is specified and
//! platform independent, seeded from the request's `seed` ([`settings::DEFAULT_SEED`] when
//! absent). The same seed gives the same run bit for bit, unless the wall-time limit
//! ends it (the clock is not reproducible).

pub mod affine;
pub mod answer;
pub mod cma;
pub mod convergence;
pub mod cost;

pub mod interrupt;
pub mod mutation;
pub mod population;
pub mod record;
pub mod repair;
pub mod run;
pub mod settings;
pub mod solver;
pub mod state;
pub mod strategy;

pub use self::cost::Cost;
pub use self::interrupt::{Interrupt, Interrupted};
pub use self::record::GenerationRecord;
pub use self::run::{Next, Observer, Run};
pub use self::settings::{Encoding, EpSettings, PenaltyWeights, StepSize};
pub use self::solver::Solver;
pub use self::strategy::Strategy;

use crate::error::SolveError;
use crate::model::Problem;
use crate::request::SolverConfig;
use crate::solution::Solution;

/// Runs the EP of a validated request's settings to its stop criterion (refused when
/// the request asks for the exact solver); `crate::solve` dispatches on the method.
pub fn solve(problem: &Problem, config: &SolverConfig) -> Result<Solution, SolveError> {
    Run::from_config(problem, config)?.solve(&mut ())
}
