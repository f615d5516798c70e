//! The paper's Evolutionary Programming solver (sec. 3, eq. 8-11, Fig. 2).
//!
//! PLACEHOLDER: this file fixes the API the CLI and the server use; the EP itself lands
//! with issue 3. Until then `Ep::step` evolves nothing and the final answer is the
//! exact solver's.

use serde::{Deserialize, Serialize};

use crate::error::{InputError, SolveError};
use crate::exact;
use crate::model::{Load, Problem};
use crate::request::{SolverConfig, SolverInput};
use crate::solution::{Solution, Status};

/// Validated EP settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EpSettings {
    pub max_generations: u64,
}

impl EpSettings {
    pub fn from_input(input: &SolverInput, _path: &str) -> Result<EpSettings, InputError> {
        Ok(EpSettings {
            max_generations: input.max_generations.unwrap_or(100),
        })
    }
}

/// What an observer tells the run after seeing a generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    Continue,
    Stop,
}

/// The progress record of one generation: what the observer sees and the service streams.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    pub generation: u64,
    pub evaluations: u64,
    pub population: usize,
    pub best_energy: f64,
    pub best_norm: f64,
    pub best_normal_norm: f64,
    /// The worst residual of the best string.
    pub violation: f64,
    pub elapsed_ms: f64,
}

/// Sees every generation and may stop the run (argmin's Observer, simplified).
pub trait Observer {
    fn observe(&mut self, record: &GenerationRecord) -> Control;
}

impl<F: FnMut(&GenerationRecord) -> Control> Observer for F {
    fn observe(&mut self, record: &GenerationRecord) -> Control {
        self(record)
    }
}

/// A running EP: steps one generation at a time.
pub struct Ep {
    problem: Problem,
    config: SolverConfig,
    settings: EpSettings,
    generation: u64,
}

impl Ep {
    pub fn new(problem: &Problem, config: &SolverConfig) -> Result<Ep, SolveError> {
        Ok(Ep {
            problem: problem.clone(),
            config: config.clone(),
            settings: EpSettings::from_input(&config.input, "solver")?,
            generation: 0,
        })
    }

    /// Runs one generation and returns its record.
    pub fn step(&mut self) -> GenerationRecord {
        self.generation += 1;
        GenerationRecord {
            generation: self.generation,
            evaluations: 0,
            population: 0,
            best_energy: 0.0,
            best_norm: 0.0,
            best_normal_norm: 0.0,
            violation: 0.0,
            elapsed_ms: 0.0,
        }
    }

    /// Why the run should stop now, if it should: converged or a limit reached.
    pub fn stop_reason(&self) -> Option<Status> {
        (self.generation >= self.settings.max_generations).then_some(Status::GenerationLimit)
    }

    /// A new load between generations: the population is kept and re-evaluated.
    pub fn set_load(&mut self, load: Load) {
        self.problem = self.problem.with_load(load);
    }

    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The answer as it stands, reported with `status`.
    pub fn solution(&self, status: Status) -> Result<Solution, SolveError> {
        let mut solution = exact::solve(
            &self.problem,
            self.config.objective,
            self.config.friction_model,
        )?;
        solution.status = status;
        Ok(solution)
    }
}

/// Runs the EP to its stop criterion, showing every generation to `observer`.
pub fn solve_observed(
    problem: &Problem,
    config: &SolverConfig,
    observer: &mut dyn Observer,
) -> Result<Solution, SolveError> {
    let mut ep = Ep::new(problem, config)?;
    loop {
        let record = ep.step();
        if observer.observe(&record) == Control::Stop {
            return ep.solution(Status::Cancelled);
        }
        if let Some(status) = ep.stop_reason() {
            return ep.solution(status);
        }
    }
}

/// Runs the EP to its stop criterion.
pub fn solve(problem: &Problem, config: &SolverConfig) -> Result<Solution, SolveError> {
    solve_observed(problem, config, &mut |_: &GenerationRecord| {
        Control::Continue
    })
}
