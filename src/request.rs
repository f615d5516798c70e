//! A solve request: a problem plus the `solver` block that says how to solve it, as it
//! arrives in JSON ([`RequestInput`], [`SolverInput`]) and validated once, every field
//! named by its JSON path, into a [`Request`] whose [`SolverConfig`] holds the settings
//! of the method it asks for.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::ep::settings::{
    DEFAULT_FITNESS_WINDOW, DEFAULT_MAX_EVALUATIONS, DEFAULT_MAX_GENERATIONS,
    DEFAULT_MAX_POPULATION_FACTOR, DEFAULT_POPULATION, DEFAULT_SEED, DEFAULT_WEIGHTS,
    MAX_POPULATION_CEILING, MAX_POPULATION_LIMIT,
};
pub use crate::ep::settings::{Encoding, EpSettings, PenaltyWeights, StepSize};
use crate::error::InputError;
pub use crate::method::{FrictionModel, Method, Objective, PYRAMID_SIDES};
use crate::model::{Problem, ProblemInput, join_path};

/// The `solver` block of a request as it arrives in JSON. Every field is optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverInput {
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_name",
        skip_serializing_if = "Option::is_none"
    )]
    pub method: Option<Method>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_name",
        skip_serializing_if = "Option::is_none"
    )]
    pub objective: Option<Objective>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_friction_model",
        skip_serializing_if = "Option::is_none"
    )]
    pub friction_model: Option<FrictionModel>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_name",
        skip_serializing_if = "Option::is_none"
    )]
    pub encoding: Option<Encoding>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub seed: Option<u64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_generations: Option<u64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_evaluations: Option<u64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub time_limit_ms: Option<u64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub population: Option<usize>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_population: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mutation_scale: Option<f64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_count",
        skip_serializing_if = "Option::is_none"
    )]
    pub fitness_window: Option<usize>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_object",
        skip_serializing_if = "Option::is_none"
    )]
    pub weights: Option<PenaltyWeights>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_name",
        skip_serializing_if = "Option::is_none"
    )]
    pub step_size: Option<StepSize>,
}

/// A request as it arrives in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequestInput {
    #[serde(deserialize_with = "crate::parse::object")]
    pub problem: ProblemInput,
    #[serde(default, deserialize_with = "crate::parse::object")]
    pub solver: SolverInput,
}

/// Validated solver settings: what every method shares, and the settings of the one
/// the request asks for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolverConfig {
    pub objective: Objective,
    /// The exact solver's friction model. An EP request keeps it too: the optimum a
    /// job's load update answers with is an exact solve under it (the EP itself always
    /// works with the true cone).
    pub friction_model: FrictionModel,
    pub method: MethodConfig,
    /// The fields a server lowered to its own limits before validating (none outside
    /// the service): the answer repeats them, so a client learns that its value was not
    /// the one used.
    pub limits_applied: Vec<LimitApplied>,
}

/// A whole-number field of the request a server lowered to its limit (`--max-generations`,
/// the wall-time cap of a solve or a job): the run used `applied`, not `requested`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LimitApplied {
    /// The field's JSON path (`solver.max_generations`).
    pub field: String,
    pub requested: u64,
    pub applied: u64,
}

impl LimitApplied {
    /// The fields `capped` (the `solver` block at `path` after a server's caps) holds
    /// lower than `asked` (as sent) set them.
    pub fn between(asked: &SolverInput, capped: &SolverInput, path: &str) -> Vec<LimitApplied> {
        [
            (
                "max_generations",
                asked.max_generations,
                capped.max_generations,
            ),
            (
                "max_evaluations",
                asked.max_evaluations,
                capped.max_evaluations,
            ),
            ("time_limit_ms", asked.time_limit_ms, capped.time_limit_ms),
        ]
        .into_iter()
        .filter_map(|(field, requested, applied)| match (requested, applied) {
            (Some(requested), Some(applied)) if applied < requested => Some(LimitApplied {
                field: join_path(path, field),
                requested,
                applied,
            }),
            _ => None,
        })
        .collect()
    }
}

/// The method a request asks for, with its own validated settings.
#[derive(Debug, Clone, PartialEq)]
pub enum MethodConfig {
    Exact(ExactSettings),
    Ep(EpSettings),
}

impl Default for MethodConfig {
    fn default() -> MethodConfig {
        MethodConfig::Exact(ExactSettings::default())
    }
}

impl MethodConfig {
    /// The method's name, as the wire and the metrics spell it.
    pub fn kind(&self) -> Method {
        match self {
            MethodConfig::Exact(_) => Method::Exact,
            MethodConfig::Ep(_) => Method::Ep,
        }
    }
}

/// The exact solver's settings: the wall time it may take.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExactSettings {
    /// `solver.time_limit_ms`: the solve (and, in a batch, its measures) stops when it
    /// passes; none outside a server unless asked for. The exact solver polls it before
    /// each Newton step and once per interior-point iteration, as it polls a cancel.
    pub time_limit: Option<Duration>,
}

impl ExactSettings {
    /// The budget of a solve that starts now: this time limit's deadline (none when it
    /// is beyond what a clock can hold) and `cancel`.
    pub fn budget(&self, cancel: Option<crate::budget::CancelSignal>) -> crate::budget::Budget {
        let deadline = self
            .time_limit
            .and_then(|limit| std::time::Instant::now().checked_add(limit));
        crate::budget::Budget::new(deadline, cancel)
    }
}

impl SolverConfig {
    /// Validates a `solver` block; `path` prefixes error paths (`solver`). The EP fields
    /// are validated whatever the method (a request that asks for `exact` with an
    /// invalid EP field is refused, as it always was), and kept only for the EP.
    pub fn from_input(input: &SolverInput, path: &str) -> Result<SolverConfig, InputError> {
        let friction_model = input.friction_model.unwrap_or_default();
        if let FrictionModel::Pyramid(sides) = friction_model
            && !PYRAMID_SIDES.contains(&sides)
        {
            return Err(InputError::new(
                join_path(path, "friction_model.pyramid"),
                format!(
                    "must be between {} and {} sides; got {sides}",
                    PYRAMID_SIDES.start(),
                    PYRAMID_SIDES.end()
                ),
            ));
        }
        let ep = EpSettings::from_input(input, path)?;
        Ok(SolverConfig {
            objective: input.objective.unwrap_or_default(),
            friction_model,
            method: match input.method.unwrap_or_default() {
                // The wall time is validated with the EP's fields, and shared by both.
                Method::Exact => MethodConfig::Exact(ExactSettings {
                    time_limit: ep.time_limit,
                }),
                Method::Ep => MethodConfig::Ep(ep),
            },
            limits_applied: Vec::new(),
        })
    }

    /// Records the fields a server's caps lowered: `capped` is the `solver` block at
    /// `path` after them, `asked` as sent. An EP run has generations, evaluations and a
    /// wall time to lower; an exact solve only its wall time.
    pub fn note_limits(&mut self, asked: &SolverInput, capped: &SolverInput, path: &str) {
        let mut lowered = LimitApplied::between(asked, capped, path);
        if let MethodConfig::Exact(_) = self.method {
            let wall_time = join_path(path, "time_limit_ms");
            lowered.retain(|limit| limit.field == wall_time);
        }
        self.limits_applied = lowered;
    }

    /// The EP settings, when the method is the EP.
    pub fn ep(&self) -> Option<&EpSettings> {
        match &self.method {
            MethodConfig::Ep(settings) => Some(settings),
            MethodConfig::Exact(_) => None,
        }
    }
}

/// The EP fields' validation lives here, with the rest of the `solver` block's, so that
/// the `ep` module depends on the request for nothing; their defaults are documented in
/// `ep::settings`.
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
            // For the dual encoding, `self_adaptive` means the CMA-ES of `ep::cma::Cma`.
            Encoding::NullSpace | Encoding::Dual => StepSize::SelfAdaptive,
        });
        if encoding == Encoding::Dual && step_size != StepSize::SelfAdaptive {
            // Eq. 11 needs positive energies (its fitness is 1 - E / max E); the dual
            // energy -d(y) is negative near the optimum.
            return Err(InputError::new(
                at("step_size"),
                "the dual encoding adapts its step size itself: use \"self_adaptive\"",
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
            population_given: input.population.is_some(),
            max_population_given: input.max_population.is_some(),
            population_limit: MAX_POPULATION_CEILING,
        })
    }
}

/// A validated solve request.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    pub problem: Problem,
    pub solver: SolverConfig,
}

impl Request {
    pub fn new(problem: Problem, solver: SolverConfig) -> Request {
        Request { problem, solver }
    }

    pub fn from_input(input: &RequestInput, max_contacts: usize) -> Result<Request, InputError> {
        let problem = Problem::from_input_at(&input.problem, max_contacts, "problem")?;
        let solver = SolverConfig::from_input(&input.solver, "solver")?;
        Ok(Request { problem, solver })
    }
}
