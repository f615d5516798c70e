//! Mutation (eq. 11): Gaussian perturbations whose deviation is either the paper's
//! `C * A` or a per-string self-adapted step size.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::request::StepSize;

/// Step sizes are kept within these bounds (scaled units) so that a string can neither
/// freeze at exactly zero nor overflow; the upper bound is far beyond any useful step.
const SIGMA_FLOOR: f64 = 1e-300;
const SIGMA_CEILING: f64 = 1e6;

/// The step-size rule and its state.
#[derive(Debug, Clone)]
pub struct Mutation {
    rule: StepSize,
    /// `C` of eq. 11.
    scale: f64,
    /// The population's average fitness of the last `M` generations (a ring).
    fitness_history: Vec<f64>,
    window: usize,
    next_slot: usize,
    /// `tau` of the log-normal self-adaptation, `1/sqrt(2 d)` (Schwefel's rule of thumb).
    learning_rate: f64,
}

impl Mutation {
    pub fn new(rule: StepSize, scale: f64, window: usize, dimension: usize) -> Mutation {
        Mutation {
            rule,
            scale,
            fitness_history: Vec::with_capacity(window),
            window,
            next_slot: 0,
            learning_rate: 1.0 / (2.0 * dimension.max(1) as f64).sqrt(),
        }
    }

    pub fn rule(&self) -> StepSize {
        self.rule
    }

    /// Records a generation's average fitness (eq. 10) for `A` of eq. 11.
    pub fn record_fitness(&mut self, average_fitness: f64) {
        if self.fitness_history.len() < self.window {
            self.fitness_history.push(average_fitness);
        } else {
            self.fitness_history[self.next_slot] = average_fitness;
        }
        self.next_slot = (self.next_slot + 1) % self.window;
    }

    /// Forgets the fitness history (a new load makes it meaningless).
    pub fn reset_history(&mut self) {
        self.fitness_history.clear();
        self.next_slot = 0;
    }

    /// `A` of eq. 11: the mean over the last `M` generations of the population's average
    /// fitness. The paper also says the deviation is "inversely proportional to the fitness
    /// of the string being mutated"; we follow eq. 11 as printed (deviation `C * A`)
    /// because that is the reading that converges: fitness 1 - E/max E is high when the
    /// population is spread and falls towards zero as it gathers around one energy, so
    /// `C * A` shrinks exactly as the run settles. The inverse reading, `C (1 - fitness)` or
    /// `C / fitness`, gives the best string a deviation near `C` (or unbounded) for ever,
    /// because `max E` is always set by a fresh, poor offspring: it never settles.
    pub fn average_fitness(&self) -> f64 {
        if self.fitness_history.is_empty() {
            return 1.0;
        }
        self.fitness_history.iter().sum::<f64>() / self.fitness_history.len() as f64
    }

    /// Writes an offspring of `parent` (deviation `parent_sigma`) into `child` and returns
    /// the child's step size.
    pub fn mutate(
        &self,
        rng: &mut ChaCha8Rng,
        parent: &[f64],
        parent_sigma: f64,
        child: &mut [f64],
    ) -> f64 {
        let sigma = match self.rule {
            // Eq. 11: N(0, C A), one deviation for the whole generation.
            StepSize::Fitness => self.scale * self.average_fitness(),
            StepSize::SelfAdaptive => {
                let factor: f64 = rng.sample(StandardNormal);
                (parent_sigma * (self.learning_rate * factor).exp())
                    .clamp(SIGMA_FLOOR, SIGMA_CEILING)
            }
        };
        for (value, parent_value) in child.iter_mut().zip(parent) {
            let step: f64 = rng.sample(StandardNormal);
            *value = parent_value + sigma * step;
        }
        sigma
    }
}
