//! The (mu/mu_w, lambda)-CMA-ES that draws the offspring of the `self_adaptive` step
//! size (null-space and normal encodings) and of the dual encoding.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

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
    covariance: nalgebra::DMatrix<f64>,
    /// The lower Cholesky factor `L` of `C`: steps are `L z`, and the step-size path
    /// whitens with `L^{-1}` instead of the tutorial's symmetric `C^{-1/2}` (the
    /// Cholesky variant of Igel, Suttorp and Hansen, 2006): a factorisation costs `n^3/6`
    /// against an eigendecomposition's `~9 n^3`, which for 15-20 multipliers dominated
    /// the generation.
    factor: nalgebra::DMatrix<f64>,
    generation: u64,
    /// Scratch: draws, the steps `(x - mean) / sigma` of this generation's offspring with
    /// their energies, and the weighted mean step.
    draw: Vec<f64>,
    steps: Vec<f64>,
    energies: Vec<(f64, usize)>,
    mean_step: Vec<f64>,
    whitened: Vec<f64>,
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
        let c_1 = 2.0 / ((n + 1.3) * (n + 1.3) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0) * (n + 2.0) + mu_eff));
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
            covariance: nalgebra::DMatrix::identity(dimension, dimension),
            factor: nalgebra::DMatrix::identity(dimension, dimension),
            generation: 0,
            draw: vec![0.0; dimension],
            steps: vec![0.0; offspring * dimension],
            energies: Vec::with_capacity(offspring),
            mean_step: vec![0.0; dimension],
            whitened: vec![0.0; dimension],
        }
    }

    /// Restarts the paths and the shape around `mean` with step size `sigma`.
    pub fn restart(&mut self, mean: &[f64], sigma: f64) {
        self.mean.copy_from_slice(mean);
        self.sigma = sigma;
        self.path_sigma.fill(0.0);
        self.path_c.fill(0.0);
        self.covariance.fill_with_identity();
        self.factor.fill_with_identity();
        self.generation = 0;
        self.energies.clear();
    }

    /// Keeps the learned shape but moves the mean and raises the step size to at least
    /// `sigma` (a new load: the optimum moved, the curvature barely changed).
    pub fn recentre(&mut self, mean: &[f64], sigma: f64) {
        self.mean.copy_from_slice(mean);
        // The steps are sigma L z: their typical size is sigma sqrt(trace C / n).
        let spread = (self.covariance.trace() / self.dimension.max(1) as f64).sqrt();
        if spread.is_normal() {
            self.sigma = self.sigma.max(sigma / spread);
        }
        self.path_sigma.fill(0.0);
        self.energies.clear();
    }

    /// Writes `mean + sigma L N(0, I)` into `child`.
    pub fn sample(&mut self, rng: &mut ChaCha8Rng, child: &mut [f64]) {
        for value in self.draw.iter_mut() {
            *value = rng.sample(StandardNormal);
        }
        for (row, (value, origin)) in child.iter_mut().zip(&self.mean).enumerate() {
            let mut step = 0.0;
            for column in 0..=row {
                step += self.factor[(row, column)] * self.draw[column];
            }
            *value = origin + self.sigma * step;
        }
    }

    /// Records offspring `index` (as it was finally evaluated) and its energy.
    pub fn record(&mut self, index: usize, child: &[f64], energy: f64) {
        let step = &mut self.steps[index * self.dimension..(index + 1) * self.dimension];
        for ((value, origin), to) in step.iter_mut().zip(&self.mean).zip(child) {
            *value = (to - origin) / self.sigma;
        }
        self.energies.push((energy, index));
    }

    /// One CMA-ES update from the offspring recorded since the last one.
    pub fn update(&mut self) {
        let n = self.dimension;
        if n == 0 || self.energies.is_empty() {
            self.energies.clear();
            return;
        }
        self.generation += 1;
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
        for (mean, step) in self.mean.iter_mut().zip(&self.mean_step) {
            *mean += self.sigma * step;
        }
        // L^{-1} <y>_w by forward substitution.
        for row in 0..n {
            let mut sum = self.mean_step[row];
            for column in 0..row {
                sum -= self.factor[(row, column)] * self.whitened[column];
            }
            self.whitened[row] = sum / self.factor[(row, row)];
        }
        let c_sigma = self.c_sigma;
        let path_weight = (c_sigma * (2.0 - c_sigma) * self.mu_eff).sqrt();
        for (path, whitened) in self.path_sigma.iter_mut().zip(&self.whitened) {
            *path = (1.0 - c_sigma) * *path + path_weight * whitened;
        }
        let path_norm = self.path_sigma.iter().map(|x| x * x).sum::<f64>().sqrt();
        let decay = 1.0 - (1.0 - c_sigma).powf(2.0 * self.generation as f64);
        // h_sigma of the tutorial: stall the rank-one update while the step-size path is
        // long (sigma is growing quickly), so that C does not grow too fast.
        let short = path_norm / decay.sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n;
        let h_sigma = if short { 1.0 } else { 0.0 };
        let c_c = self.c_c;
        let c_weight = h_sigma * (c_c * (2.0 - c_c) * self.mu_eff).sqrt();
        for (path, step) in self.path_c.iter_mut().zip(&self.mean_step) {
            *path = (1.0 - c_c) * *path + c_weight * step;
        }
        let keep = 1.0 - self.c_1 - self.c_mu + (1.0 - h_sigma) * self.c_1 * c_c * (2.0 - c_c);
        for row in 0..n {
            for column in 0..=row {
                let mut value = keep * self.covariance[(row, column)]
                    + self.c_1 * self.path_c[row] * self.path_c[column];
                for (rank, &(_, index)) in self.energies[..selected].iter().enumerate() {
                    let step = &self.steps[index * n..(index + 1) * n];
                    value += self.c_mu * self.weights[rank] / total * step[row] * step[column];
                }
                self.covariance[(row, column)] = value;
                self.covariance[(column, row)] = value;
            }
        }
        self.sigma *= ((c_sigma / self.d_sigma) * (path_norm / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.clamp(SIGMA_FLOOR, SIGMA_CEILING);
        self.energies.clear();
        match self.covariance.clone().cholesky() {
            Some(cholesky) => self.factor = cholesky.l(),
            None => {
                // Round-off made C indefinite: start its shape afresh.
                self.covariance.fill_with_identity();
                self.factor.fill_with_identity();
            }
        }
    }

    pub fn offspring(&self) -> usize {
        self.offspring
    }
}
