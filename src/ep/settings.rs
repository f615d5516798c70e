//! The EP's settings: the `solver` block's EP fields validated once, with every default
//! documented here and every error named by its JSON path (`solver.max_generations`).

use std::time::Duration;

use crate::error::InputError;
use crate::model::join_path;
use crate::request::{Encoding, Objective, PenaltyWeights, SolverInput, StepSize};

/// The seed used when a request gives none. Any fixed value works; this one spells
/// "grasp" in ASCII so that it is recognisable in logs.
pub const DEFAULT_SEED: u64 = 0x67_72_61_73_70;
/// Strings in the initial population, and offspring bred per generation.
pub const DEFAULT_POPULATION: usize = 16;
/// The expanding population is halved when it reaches this multiple of the initial size.
pub const DEFAULT_MAX_POPULATION_FACTOR: usize = 4;
pub const DEFAULT_MAX_GENERATIONS: u64 = 5_000;
pub const DEFAULT_MAX_EVALUATIONS: u64 = 10_000_000;
/// `M` of eq. 11: how many past generations the average fitness `A` spans.
pub const DEFAULT_FITNESS_WINDOW: usize = 5;
/// The paper's stop criterion looks at the last 5 best norms (sec. 5).
pub const CONVERGENCE_WINDOW: usize = 5;
/// "Equal or close to zero" (sec. 5): the standard deviation of the last best norms
/// relative to their mean. Small enough that a run still improving at a useful rate is
/// not stopped; any healthy improvement moves the best norm by far more than this.
pub const CONVERGENCE_TOLERANCE: f64 = 1e-7;
/// Upper bound on settable counts, so that a request cannot make the EP preallocate
/// more memory than a server should spend.
pub const MAX_POPULATION_LIMIT: usize = 1 << 16;

/// The penalty weights of eq. 9 when a request gives none. Energies are computed in
/// load-scaled units (forces over the load's force scale), so the weights are pure
/// numbers. `k1` weighs the norm being minimised; the penalties must outweigh the
/// Lagrange multipliers of the active constraints for the penalty to be exact (its
/// minimiser then is the constrained optimum), and the multipliers of a norm objective in
/// these units are of order one; 100 leaves a wide margin without making the penalty
/// ridge much steeper than needed.
pub const DEFAULT_WEIGHTS: PenaltyWeights = PenaltyWeights {
    k1: 1.0,
    k2: 100.0,
    k3: 100.0,
    k4: 100.0,
    k5: 100.0,
};

/// Validated EP settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EpSettings {
    pub encoding: Encoding,
    pub seed: u64,
    pub max_generations: u64,
    pub max_evaluations: u64,
    /// No limit when `None`. A run stopped by the clock is not reproducible bit for bit.
    pub time_limit: Option<Duration>,
    /// The initial population size, which is also the number of offspring per generation.
    pub population: usize,
    /// The expanding population's ceiling: reaching it eliminates the worst half.
    pub max_population: usize,
    /// `C` of eq. 11 for [`StepSize::Fitness`], or the initial deviation of every string
    /// for [`StepSize::SelfAdaptive`], in units of the load's force scale.
    pub mutation_scale: f64,
    /// `M` of eq. 11.
    pub fitness_window: usize,
    pub weights: PenaltyWeights,
    pub step_size: StepSize,
}

impl EpSettings {
    /// Validates the EP fields of `input`; `path` prefixes error paths (`solver`).
    pub fn from_input(input: &SolverInput, path: &str) -> Result<EpSettings, InputError> {
        let at = |field: &str| join_path(path, field);
        // The dual encoding (the default) needs the strictly convex objective `total`:
        // under `normal` only the normal forces are penalised, the inner minimum of the
        // dual leaves the tangential forces undetermined, and the dual is nonsmooth
        // (measured on the paper examples: gaps of 3e-3 to 1e-1 against null_space's
        // 1e-7). So `normal` defaults to `null_space`.
        let encoding = input
            .encoding
            .unwrap_or(match input.objective.unwrap_or_default() {
                Objective::Total => Encoding::default(),
                Objective::Normal => Encoding::NullSpace,
            });
        let step_size = input.step_size.unwrap_or(match encoding {
            Encoding::Normal => StepSize::Fitness,
            // For the dual encoding, `self_adaptive` means the CMA-ES of `mutation::Cma`.
            Encoding::NullSpace | Encoding::Dual => StepSize::SelfAdaptive,
        });
        if encoding == Encoding::Dual && step_size != StepSize::SelfAdaptive {
            // Eq. 11 needs positive energies (its fitness is 1 - E / max E); the dual
            // energy -d(y) is negative near the optimum.
            return Err(InputError::new(
                at("step_size"),
                "the dual encoding adapts its step size itself: use `self_adaptive`",
            ));
        }
        let positive_count = |value: Option<u64>, default: u64, field: &str| match value {
            Some(0) => Err(InputError::new(at(field), "must be at least 1")),
            Some(value) => Ok(value),
            None => Ok(default),
        };
        let max_generations = positive_count(
            input.max_generations,
            DEFAULT_MAX_GENERATIONS,
            "max_generations",
        )?;
        let max_evaluations = positive_count(
            input.max_evaluations,
            DEFAULT_MAX_EVALUATIONS,
            "max_evaluations",
        )?;
        let time_limit = match input.time_limit_ms {
            Some(0) => return Err(InputError::new(at("time_limit_ms"), "must be at least 1")),
            Some(ms) => Some(Duration::from_millis(ms)),
            None => None,
        };
        let population = input.population.unwrap_or(DEFAULT_POPULATION);
        if !(2..=MAX_POPULATION_LIMIT).contains(&population) {
            return Err(InputError::new(
                at("population"),
                format!("must be between 2 and {MAX_POPULATION_LIMIT}; got {population}"),
            ));
        }
        let max_population = input
            .max_population
            .unwrap_or(population * DEFAULT_MAX_POPULATION_FACTOR);
        // Halving a full population must leave at least the parents of the next
        // generation, and the population must be able to grow at least once.
        let smallest = 2 * population;
        if !(smallest..=2 * MAX_POPULATION_LIMIT).contains(&max_population) {
            return Err(InputError::new(
                at("max_population"),
                format!(
                    "must be between 2 x population ({smallest}) and {}; got {max_population}",
                    2 * MAX_POPULATION_LIMIT
                ),
            ));
        }
        let mutation_scale = input.mutation_scale.unwrap_or(match step_size {
            // Half the load's force scale: the first deviations (A near 1/2) then span
            // the range the strings are drawn from. Not tuned further; BENCHMARKS.md shows
            // how eq. 11 fares with it.
            StepSize::Fitness => 0.5,
            StepSize::SelfAdaptive => 0.3,
        });
        if !(mutation_scale.is_finite() && mutation_scale > 0.0) {
            return Err(InputError::new(
                at("mutation_scale"),
                "must be a finite number > 0",
            ));
        }
        let fitness_window = input.fitness_window.unwrap_or(DEFAULT_FITNESS_WINDOW);
        if !(1..=10_000).contains(&fitness_window) {
            return Err(InputError::new(
                at("fitness_window"),
                format!("must be between 1 and 10000; got {fitness_window}"),
            ));
        }
        let weights = input.weights.unwrap_or(DEFAULT_WEIGHTS);
        for (name, value) in [
            ("k1", weights.k1),
            ("k2", weights.k2),
            ("k3", weights.k3),
            ("k4", weights.k4),
            ("k5", weights.k5),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(InputError::new(
                    at(&format!("weights.{name}")),
                    "must be a finite number >= 0",
                ));
            }
        }
        if weights.k1 <= 0.0 {
            return Err(InputError::new(
                at("weights.k1"),
                "must be > 0: it weighs the norm being minimised",
            ));
        }
        Ok(EpSettings {
            encoding,
            seed: input.seed.unwrap_or(DEFAULT_SEED),
            max_generations,
            max_evaluations,
            time_limit,
            population,
            max_population,
            mutation_scale,
            fitness_window,
            weights,
            step_size,
        })
    }
}
