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

    /// A self-adapted step size: `sigma exp(tau N(0, 1))`.
    pub fn self_adapt(&self, rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
        let factor: f64 = rng.sample(StandardNormal);
        (sigma * (self.learning_rate * factor).exp()).clamp(SIGMA_FLOOR, SIGMA_CEILING)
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

/// The shape of the self-adaptive mutation: a covariance matrix learned from the steps
/// of the best offspring (Beyer and Sendhoff's covariance matrix self-adaptation,
/// CMSA-ES), while the overall step size stays self-adapted per string. Isotropic
/// steps crawl along the narrow edges where several cone boundaries meet at the optimum;
/// the learned shape stretches the mutation along them.
#[derive(Debug, Clone)]
pub struct Shape {
    dimension: usize,
    covariance: nalgebra::DMatrix<f64>,
    /// Lower Cholesky factor of `covariance`: a step is `factor * N(0, I)`.
    factor: nalgebra::DMatrix<f64>,
    /// `1 / tau_c`, the weight of one generation's steps in the covariance.
    learning_rate: f64,
    /// Scratch: a standard normal draw, and the step of each offspring of a generation
    /// with its energy, to rank them.
    draw: Vec<f64>,
    steps: Vec<f64>,
    energies: Vec<(f64, usize)>,
}

impl Shape {
    pub fn new(dimension: usize, offspring: usize) -> Shape {
        let selected = (offspring / 2).max(1) as f64;
        let size = dimension as f64;
        Shape {
            dimension,
            covariance: nalgebra::DMatrix::identity(dimension, dimension),
            factor: nalgebra::DMatrix::identity(dimension, dimension),
            learning_rate: 1.0 / (1.0 + size * (size + 1.0) / (2.0 * selected)),
            draw: vec![0.0; dimension],
            steps: vec![0.0; offspring * dimension],
            energies: Vec::with_capacity(offspring),
        }
    }

    /// Forgets the learned shape.
    pub fn reset(&mut self) {
        self.covariance.fill_with_identity();
        self.factor.fill_with_identity();
    }

    /// Writes `mean + sigma * factor * N(0, I)` into `child`.
    pub fn mutate(&mut self, rng: &mut ChaCha8Rng, mean: &[f64], sigma: f64, child: &mut [f64]) {
        for value in &mut self.draw {
            *value = rng.sample(StandardNormal);
        }
        for (row, (value, origin)) in child.iter_mut().zip(mean).enumerate() {
            let mut step = 0.0;
            for column in 0..=row {
                step += self.factor[(row, column)] * self.draw[column];
            }
            *value = origin + sigma * step;
        }
    }

    /// Records offspring `index`'s actual step, `(child - mean) / sigma` (after any
    /// repair, so that the shape learns where strings really went), and its energy.
    pub fn record(&mut self, index: usize, mean: &[f64], child: &[f64], sigma: f64, energy: f64) {
        let step = &mut self.steps[index * self.dimension..(index + 1) * self.dimension];
        for ((value, origin), to) in step.iter_mut().zip(mean).zip(child) {
            *value = (to - origin) / sigma;
        }
        self.energies.push((energy, index));
    }

    /// Blends the best half of this generation's steps into the covariance and
    /// refactors it; a factorisation that fails (round-off) restarts from the identity.
    pub fn update(&mut self) {
        self.energies.sort_by(|a, b| a.0.total_cmp(&b.0));
        let selected = (self.energies.len() / 2).max(1).min(self.energies.len());
        if selected == 0 {
            return;
        }
        let weight = self.learning_rate / selected as f64;
        self.covariance *= 1.0 - self.learning_rate;
        for &(_, index) in &self.energies[..selected] {
            let step = &self.steps[index * self.dimension..(index + 1) * self.dimension];
            for row in 0..self.dimension {
                for column in 0..self.dimension {
                    self.covariance[(row, column)] += weight * step[row] * step[column];
                }
            }
        }
        self.energies.clear();
        // Keep the shape's overall size at one: the step size is sigma's business.
        let trace = self.covariance.trace() / self.dimension as f64;
        if trace.is_normal() {
            self.covariance /= trace;
        }
        match self.covariance.clone().cholesky() {
            Some(cholesky) => self.factor = cholesky.l(),
            None => self.reset(),
        }
    }
}
