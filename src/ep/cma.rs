//! The (mu/mu_w, lambda)-CMA-ES that draws the offspring of the `self_adaptive` step
//! size (null-space and normal encodings) and of the dual encoding.
//!
//! Two shapes of the search distribution ([`Shape`]): up to [`SEPARABLE_ABOVE`] numbers a
//! string, the full covariance with its Cholesky factor (`3 d^2` numbers; a generation
//! costs `d^3 / 6` for the factorisation and `d^2 / 2` per offspring and per selected
//! offspring); beyond, the separable CMA-ES of Ros and Hansen (2008), a diagonal
//! covariance learned with rates `(d + 2) / 3` times larger: `O(d)` memory beside the
//! offspring's steps and `O(d)` flops per offspring, so the dual string of 256 contacts
//! with 32 joints each (6 + 8192 numbers) costs megabytes and milliseconds instead of
//! 1.6 GB and a minute per generation (BENCHMARKS.md, "Long strings").
//!
//! Why 256: every pinned run (3-8 contacts, `tests/ep/ep_pinned.rs`) has strings of at most
//! a few dozen numbers, so none changes; at 256 the dense shape still costs at most a few
//! milliseconds per generation (a 256 x 256 Cholesky is 2.8 Mflop, and the update is
//! polled row by row for interrupts), while its learned correlations are what makes the
//! ill-conditioned small problems converge (see [`Cma`]).

use nalgebra::DMatrix;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::interrupt::{Interrupt, Interrupted};

/// Strings longer than this use the separable (diagonal) CMA-ES; see the module doc.
pub const SEPARABLE_ABOVE: usize = 256;

/// Step sizes are kept within these bounds (scaled units) so that a string can neither
/// freeze at exactly zero nor overflow; the upper bound is far beyond any useful step.
const SIGMA_FLOOR: f64 = 1e-300;
const SIGMA_CEILING: f64 = 1e6;

/// A (mu/mu_w, lambda)-CMA-ES step-size and covariance adaptation (Hansen, "The CMA
/// Evolution Strategy: A Tutorial", 2016, with its default parameters): weighted
/// recombination of this generation's best half, cumulative step-size adaptation (CSA)
/// and rank-one plus rank-mu covariance updates.
///
/// Why not the paper's eq. 11 or per-string self-adaptation: both energies (the dual's,
/// and the null-space norm along the repaired boundary) have curvatures that differ by
/// orders of magnitude between directions (strongly and weakly loaded contacts, active and
/// inactive limits); the log-normal self-adaptation
/// (the CMSA-ES this replaced) adapts the step size only by selection of lucky strings, far
/// too slowly to follow the ill-conditioning, while CSA and the evolution path adapt at a rate set by
/// the dimension alone. The expanding population of sec. 3 is kept as the archive of the
/// best strings seen (the final repair draws on it); the CMA mean, not a parent, is what
/// each offspring mutates.
#[derive(Debug, Clone)]
pub struct Cma {
    dimension: usize,
    offspring: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    pub mean: Vec<f64>,
    pub sigma: f64,
    path_sigma: Vec<f64>,
    path_c: Vec<f64>,
    shape: Shape,
    generation: u64,
    /// Scratch: draws, the steps `(x - mean) / sigma` of this generation's offspring with
    /// their energies, and the weighted mean step.
    draw: Vec<f64>,
    steps: Vec<f64>,
    energies: Vec<(f64, usize)>,
    mean_step: Vec<f64>,
    whitened: Vec<f64>,
    /// Scratch: the paths of the update being computed, committed only whole.
    next_path_sigma: Vec<f64>,
    next_path_c: Vec<f64>,
}

/// The covariance of the search distribution.
#[derive(Debug, Clone)]
pub enum Shape {
    /// The full covariance `C` and its lower Cholesky factor `L`: steps are `L z`, and
    /// the step-size path whitens with `L^{-1}` instead of the tutorial's symmetric
    /// `C^{-1/2}` (the Cholesky variant of Igel, Suttorp and Hansen, 2006): a
    /// factorisation costs `n^3/6` against an eigendecomposition's `~9 n^3`, which for
    /// 15-20 multipliers dominated the generation. `next` is the update's scratch.
    Dense {
        covariance: DMatrix<f64>,
        factor: DMatrix<f64>,
        next: DMatrix<f64>,
    },
    /// The separable CMA-ES: `C = diag(variances)`, steps `sqrt(C_ii) z_i`.
    Diagonal {
        variances: Vec<f64>,
        deviations: Vec<f64>,
        next: Vec<f64>,
    },
}

impl Shape {
    fn new(dimension: usize) -> Shape {
        if dimension > SEPARABLE_ABOVE {
            Shape::Diagonal {
                variances: vec![1.0; dimension],
                deviations: vec![1.0; dimension],
                next: vec![1.0; dimension],
            }
        } else {
            Shape::Dense {
                covariance: DMatrix::identity(dimension, dimension),
                factor: DMatrix::identity(dimension, dimension),
                next: DMatrix::zeros(dimension, dimension),
            }
        }
    }

    fn reset(&mut self) {
        match self {
            Shape::Dense {
                covariance, factor, ..
            } => {
                covariance.fill_with_identity();
                factor.fill_with_identity();
            }
            Shape::Diagonal {
                variances,
                deviations,
                ..
            } => {
                variances.fill(1.0);
                deviations.fill(1.0);
            }
        }
    }

    fn trace(&self) -> f64 {
        match self {
            Shape::Dense { covariance, .. } => covariance.trace(),
            Shape::Diagonal { variances, .. } => variances.iter().sum(),
        }
    }

    pub fn is_separable(&self) -> bool {
        matches!(self, Shape::Diagonal { .. })
    }
}

impl Cma {
    pub fn new(dimension: usize, offspring: usize, mean: &[f64], sigma: f64) -> Cma {
        let n = dimension.max(1) as f64;
        let selected = (offspring / 2).max(1);
        let raw: Vec<f64> = (0..selected)
            .map(|i| ((offspring as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .map(|w| w.max(0.0))
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = if total > 0.0 {
            raw.iter().map(|w| w / total).collect()
        } else {
            vec![1.0 / selected as f64; selected]
        };
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (n + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n);
        let mut c_1 = 2.0 / ((n + 1.3) * (n + 1.3) + mu_eff);
        let mut c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0) * (n + 2.0) + mu_eff));
        let shape = Shape::new(dimension);
        if shape.is_separable() {
            // Ros and Hansen (2008): d parameters learn (d + 2) / 3 times faster than
            // the d (d + 1) / 2 of the full covariance.
            let speed = (n + 2.0) / 3.0;
            c_1 *= speed;
            c_mu = (1.0 - c_1).min(c_mu * speed);
        }
        let chi_n = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
        Cma {
            dimension,
            offspring,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            mean: mean.to_vec(),
            sigma,
            path_sigma: vec![0.0; dimension],
            path_c: vec![0.0; dimension],
            shape,
            generation: 0,
            draw: vec![0.0; dimension],
            steps: vec![0.0; offspring * dimension],
            energies: Vec::with_capacity(offspring),
            mean_step: vec![0.0; dimension],
            whitened: vec![0.0; dimension],
            next_path_sigma: vec![0.0; dimension],
            next_path_c: vec![0.0; dimension],
        }
    }

    /// Restarts the paths and the shape around `mean` with step size `sigma`.
    pub fn restart(&mut self, mean: &[f64], sigma: f64) {
        self.mean.copy_from_slice(mean);
        self.sigma = sigma;
        self.path_sigma.fill(0.0);
        self.path_c.fill(0.0);
        self.shape.reset();
        self.generation = 0;
        self.energies.clear();
    }

    /// Keeps the learned shape but moves the mean and raises the step size to at least
    /// `sigma` (a new load: the optimum moved, the curvature barely changed).
    pub fn recentre(&mut self, mean: &[f64], sigma: f64) {
        self.mean.copy_from_slice(mean);
        // The steps are sigma L z: their typical size is sigma sqrt(trace C / n).
        let spread = (self.shape.trace() / self.dimension.max(1) as f64).sqrt();
        if spread.is_normal() {
            self.sigma = self.sigma.max(sigma / spread);
        }
        self.path_sigma.fill(0.0);
        self.energies.clear();
    }

    /// Moves the mean to `mean` (a better point found outside the ES), keeping the
    /// step size, the covariance and the paths: the next offspring are drawn around it.
    pub fn move_mean(&mut self, mean: &[f64]) {
        self.mean.copy_from_slice(mean);
    }

    /// Writes `mean + sigma L N(0, I)` into `child`.
    pub fn sample(&mut self, rng: &mut ChaCha8Rng, child: &mut [f64]) {
        for value in self.draw.iter_mut() {
            *value = rng.sample(StandardNormal);
        }
        match &self.shape {
            Shape::Dense { factor, .. } => {
                for (row, (value, origin)) in child.iter_mut().zip(&self.mean).enumerate() {
                    let mut step = 0.0;
                    for column in 0..=row {
                        step += factor[(row, column)] * self.draw[column];
                    }
                    *value = origin + self.sigma * step;
                }
            }
            Shape::Diagonal { deviations, .. } => {
                for (((value, origin), deviation), draw) in child
                    .iter_mut()
                    .zip(&self.mean)
                    .zip(deviations)
                    .zip(&self.draw)
                {
                    *value = origin + self.sigma * (deviation * draw);
                }
            }
        }
    }

    /// Forgets the offspring recorded since the last update (an abandoned generation).
    pub fn discard(&mut self) {
        self.energies.clear();
    }

    pub fn is_separable(&self) -> bool {
        self.shape.is_separable()
    }

    /// Records offspring `index` (as it was finally evaluated) and its energy.
    pub fn record(&mut self, index: usize, child: &[f64], energy: f64) {
        let step = &mut self.steps[index * self.dimension..(index + 1) * self.dimension];
        for ((value, origin), to) in step.iter_mut().zip(&self.mean).zip(child) {
            *value = (to - origin) / self.sigma;
        }
        self.energies.push((energy, index));
    }

    /// One CMA-ES update from the offspring recorded since the last one. The update is
    /// computed aside, polling `interrupt` between the rows of the covariance, and
    /// committed whole: interrupted, the CMA-ES keeps its state and forgets the recorded
    /// offspring.
    pub fn update(&mut self, interrupt: &Interrupt) -> Result<(), Interrupted> {
        let n = self.dimension;
        if n == 0 || self.energies.is_empty() {
            self.energies.clear();
            return Ok(());
        }
        let generation = self.generation + 1;
        self.energies.sort_by(|a, b| a.0.total_cmp(&b.0));
        let selected = self.weights.len().min(self.energies.len());
        let total: f64 = self.weights[..selected].iter().sum();
        self.mean_step.fill(0.0);
        for (rank, &(_, index)) in self.energies[..selected].iter().enumerate() {
            let weight = self.weights[rank] / total;
            let step = &self.steps[index * n..(index + 1) * n];
            for (sum, value) in self.mean_step.iter_mut().zip(step) {
                *sum += weight * value;
            }
        }
        match &self.shape {
            Shape::Dense { factor, .. } => {
                // L^{-1} <y>_w by forward substitution.
                for row in 0..n {
                    let mut sum = self.mean_step[row];
                    for column in 0..row {
                        sum -= factor[(row, column)] * self.whitened[column];
                    }
                    self.whitened[row] = sum / factor[(row, row)];
                }
            }
            Shape::Diagonal { deviations, .. } => {
                for ((whitened, step), deviation) in self
                    .whitened
                    .iter_mut()
                    .zip(&self.mean_step)
                    .zip(deviations)
                {
                    *whitened = step / deviation;
                }
            }
        }
        let c_sigma = self.c_sigma;
        let path_weight = (c_sigma * (2.0 - c_sigma) * self.mu_eff).sqrt();
        for ((next, path), whitened) in self
            .next_path_sigma
            .iter_mut()
            .zip(&self.path_sigma)
            .zip(&self.whitened)
        {
            *next = (1.0 - c_sigma) * *path + path_weight * whitened;
        }
        let path_norm = self
            .next_path_sigma
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        let decay = 1.0 - (1.0 - c_sigma).powf(2.0 * generation as f64);
        // h_sigma of the tutorial: stall the rank-one update while the step-size path is
        // long (sigma is growing quickly), so that C does not grow too fast.
        let short = path_norm / decay.sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n;
        let h_sigma = if short { 1.0 } else { 0.0 };
        let c_c = self.c_c;
        let c_weight = h_sigma * (c_c * (2.0 - c_c) * self.mu_eff).sqrt();
        for ((next, path), step) in self
            .next_path_c
            .iter_mut()
            .zip(&self.path_c)
            .zip(&self.mean_step)
        {
            *next = (1.0 - c_c) * *path + c_weight * step;
        }
        let keep = 1.0 - self.c_1 - self.c_mu + (1.0 - h_sigma) * self.c_1 * c_c * (2.0 - c_c);
        let path_c = &self.next_path_c;
        let ranked = &self.energies[..selected];
        match &mut self.shape {
            Shape::Dense {
                covariance, next, ..
            } => {
                for row in 0..n {
                    if let Err(why) = interrupt.poll() {
                        self.energies.clear();
                        return Err(why);
                    }
                    for column in 0..=row {
                        let mut value = keep * covariance[(row, column)]
                            + self.c_1 * path_c[row] * path_c[column];
                        for (rank, &(_, index)) in ranked.iter().enumerate() {
                            let step = &self.steps[index * n..(index + 1) * n];
                            value +=
                                self.c_mu * self.weights[rank] / total * step[row] * step[column];
                        }
                        next[(row, column)] = value;
                        next[(column, row)] = value;
                    }
                }
            }
            Shape::Diagonal {
                variances, next, ..
            } => {
                for (row, value) in next.iter_mut().enumerate() {
                    if row % 256 == 0
                        && let Err(why) = interrupt.poll()
                    {
                        self.energies.clear();
                        return Err(why);
                    }
                    let mut sum = keep * variances[row] + self.c_1 * path_c[row] * path_c[row];
                    for (rank, &(_, index)) in ranked.iter().enumerate() {
                        let step = self.steps[index * n + row];
                        sum += self.c_mu * self.weights[rank] / total * step * step;
                    }
                    *value = sum;
                }
            }
        }
        // Commit.
        self.generation = generation;
        for (mean, step) in self.mean.iter_mut().zip(&self.mean_step) {
            *mean += self.sigma * step;
        }
        std::mem::swap(&mut self.path_sigma, &mut self.next_path_sigma);
        std::mem::swap(&mut self.path_c, &mut self.next_path_c);
        self.sigma *= ((c_sigma / self.d_sigma) * (path_norm / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.clamp(SIGMA_FLOOR, SIGMA_CEILING);
        self.energies.clear();
        match &mut self.shape {
            Shape::Dense {
                covariance,
                factor,
                next,
            } => {
                std::mem::swap(covariance, next);
                match covariance.clone().cholesky() {
                    Some(cholesky) => *factor = cholesky.l(),
                    None => {
                        // Round-off made C indefinite: start its shape afresh.
                        covariance.fill_with_identity();
                        factor.fill_with_identity();
                    }
                }
            }
            Shape::Diagonal {
                variances,
                deviations,
                next,
            } => {
                std::mem::swap(variances, next);
                if variances.iter().all(|v| v.is_normal() && *v > 0.0) {
                    for (deviation, variance) in deviations.iter_mut().zip(variances.iter()) {
                        *deviation = variance.sqrt();
                    }
                } else {
                    // Round-off: start the shape afresh.
                    variances.fill(1.0);
                    deviations.fill(1.0);
                }
            }
        }
        Ok(())
    }

    pub fn offspring(&self) -> usize {
        self.offspring
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    /// The separable shape takes over above the threshold, and still minimises an
    /// ill-scaled quadratic (axis scales spread over two orders of magnitude).
    #[test]
    fn long_strings_use_the_separable_shape_and_still_converge() {
        assert!(!Cma::new(SEPARABLE_ABOVE, 8, &vec![0.0; SEPARABLE_ABOVE], 1.0).is_separable());
        let dimension = SEPARABLE_ABOVE + 44;
        let offspring = 16;
        let start = vec![1.0; dimension];
        let mut cma = Cma::new(dimension, offspring, &start, 0.3);
        assert!(cma.is_separable());
        let scale = |i: usize| 10f64.powf(2.0 * i as f64 / dimension as f64);
        let energy = |x: &[f64]| -> f64 {
            x.iter()
                .enumerate()
                .map(|(i, v)| (scale(i) * v).powi(2))
                .sum()
        };
        let initial = energy(&start);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut child = vec![0.0; dimension];
        for _ in 0..1500 {
            for index in 0..offspring {
                cma.sample(&mut rng, &mut child);
                let value = energy(&child);
                cma.record(index, &child, value);
            }
            cma.update(&Interrupt::NEVER).unwrap();
        }
        let last = energy(&cma.mean);
        assert!(last < 1e-3 * initial, "{initial} -> {last}");
    }
}
