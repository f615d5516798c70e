//! The paper's Gaussian mutation with the step size of eq. 11: one deviation `C * A` per
//! generation, `A` the average fitness (eq. 10) over the last `M` generations. The
//! `self_adaptive` step size is the CMA-ES of [`super::cma`].

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Eq. 11's step-size rule and its state.
#[derive(Debug, Clone)]
pub struct Mutation {
    /// `C` of eq. 11.
    scale: f64,
    /// The population's average fitness of the last `M` generations (a ring).
    fitness_history: Vec<f64>,
    window: usize,
    next_slot: usize,
}

impl Mutation {
    pub fn new(scale: f64, window: usize) -> Mutation {
        Mutation {
            scale,
            fitness_history: Vec::with_capacity(window),
            window,
            next_slot: 0,
        }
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

    /// Writes an offspring of `parent` into `child`: `N(0, C A)` added to every number,
    /// one deviation for the whole generation.
    pub fn mutate(&self, rng: &mut ChaCha8Rng, parent: &[f64], child: &mut [f64]) {
        let sigma = self.scale * self.average_fitness();
        for (value, parent_value) in child.iter_mut().zip(parent) {
            let step: f64 = rng.sample(StandardNormal);
            *value = parent_value + sigma * step;
        }
    }
}
