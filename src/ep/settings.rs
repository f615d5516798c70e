//! The EP's settings: its enums (step size, penalty weights; the encoding is
//! [`crate::method`]'s, since the answer names it too), every default,
//! and [`EpSettings`], the validated EP fields of a request (validated once, with the rest
//! of the `solver` block, by `request::SolverConfig::from_input`).

use std::time::Duration;

use serde::{Deserialize, Serialize};

pub use crate::method::Encoding;

/// How the EP sets the deviation of its Gaussian mutation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSize {
    /// The paper's eq. 11: one deviation `C * A` per generation, `A` the average fitness
    /// over the last `M` generations.
    Fitness,
    /// The deviation and the shape of the mutation adapt to the run: a (mu/mu_w,
    /// lambda)-CMA-ES (cumulative step-size adaptation, learned covariance) draws every
    /// offspring; see `ep::cma::Cma`.
    SelfAdaptive,
}

/// The penalty weights `k1..k5` of the paper's eq. 9.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenaltyWeights {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub k5: f64,
}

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
    /// Whether the request set `population` and `max_population`; the null-space
    /// encoding sizes those it did not set by its string length ([`EpSettings::sized_for`]).
    pub population_given: bool,
    pub max_population_given: bool,
    /// The largest `population` and `max_population` the defaults may reach (a server's
    /// `--max-population`; [`MAX_POPULATION_CEILING`] in the library): what the request
    /// sets is checked against it, what it leaves unset is sized within it.
    pub population_limit: usize,
}

/// The library's `population_limit`: above every default, so that a run outside the
/// server sizes its population as before.
pub const MAX_POPULATION_CEILING: usize = 2 * MAX_POPULATION_LIMIT;

impl EpSettings {
    /// The settings a run with strings of `dimension` numbers uses.
    ///
    /// The null-space energy has a kink along every active cone, and rank-based selection
    /// on such a landscape needs more offspring as the string grows: without a requested
    /// population, the null-space CMA-ES breeds at least 2 d. Measured (BENCHMARKS.md): 8
    /// contacts (d = 18) from 19/30 to 30/30 runs reaching 1e-4 and 34 to about 23 ms,
    /// while 3-4 contacts (d <= 6) keep the default 16.
    pub fn sized_for(&self, dimension: usize) -> EpSettings {
        let mut settings = self.clone();
        if settings.encoding == Encoding::NullSpace
            && settings.step_size == StepSize::SelfAdaptive
            && !settings.population_given
        {
            settings.population = settings
                .population
                .max(2 * dimension)
                .min(MAX_POPULATION_LIMIT);
            if !settings.max_population_given {
                settings.max_population = settings.population * DEFAULT_MAX_POPULATION_FACTOR;
            }
        }
        // Defaults obey the limit: an unset max_population at most the limit (but at
        // least twice the population), an unset population at most half of it.
        let limit = settings.population_limit.max(4);
        if !settings.population_given && 2 * settings.population > limit {
            settings.population = limit / 2;
        }
        if !settings.max_population_given && settings.max_population > limit {
            settings.max_population = limit.max(2 * settings.population);
        }
        if !settings.population_given
            && !settings.max_population_given
            && settings.population * DEFAULT_MAX_POPULATION_FACTOR > limit
        {
            // As the defaults' ratio: population a quarter of the ceiling.
            settings.population = (limit / DEFAULT_MAX_POPULATION_FACTOR).max(2);
            settings.max_population = settings.population * DEFAULT_MAX_POPULATION_FACTOR;
        }
        settings
    }
}
