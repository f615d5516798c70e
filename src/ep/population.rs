//! The expanding population (sec. 3): strings and their scores, kept sorted
//! by energy. It grows by the offspring of every generation; when it reaches its ceiling
//! the worst half is eliminated. Fitness is eq. 10.

use super::affine::Score;

/// Strings stored flat (`dimension` numbers each) with a score apiece.
/// Buffers are sized for the ceiling once, so a generation allocates nothing.
#[derive(Debug, Clone)]
pub struct Population {
    dimension: usize,
    capacity: usize,
    strings: Vec<f64>,
    scores: Vec<Score>,
    /// Reordering scratch: a permutation and the buffers it is gathered into.
    order: Vec<usize>,
    spare_strings: Vec<f64>,
    spare_scores: Vec<Score>,
}

impl Population {
    /// An empty population for strings of `dimension` numbers, holding at most `capacity`.
    pub fn new(dimension: usize, capacity: usize) -> Population {
        Population {
            dimension,
            capacity,
            strings: Vec::with_capacity(capacity * dimension),
            scores: Vec::with_capacity(capacity),
            order: Vec::with_capacity(capacity),
            spare_strings: Vec::with_capacity(capacity * dimension),
            spare_scores: Vec::with_capacity(capacity),
        }
    }

    pub fn len(&self) -> usize {
        self.scores.len()
    }

    pub fn is_empty(&self) -> bool {
        self.scores.is_empty()
    }

    pub fn is_full(&self) -> bool {
        self.len() >= self.capacity
    }

    pub fn string(&self, index: usize) -> &[f64] {
        &self.strings[index * self.dimension..(index + 1) * self.dimension]
    }

    pub fn score(&self, index: usize) -> &Score {
        &self.scores[index]
    }

    pub fn scores(&self) -> &[Score] {
        &self.scores
    }

    /// Appends a string; the caller fills its numbers through the returned slice.
    pub fn push_with(&mut self, fill: impl FnOnce(&mut [f64])) -> usize {
        debug_assert!(!self.is_full());
        let start = self.strings.len();
        self.strings.resize(start + self.dimension, 0.0);
        fill(&mut self.strings[start..]);
        self.scores.push(Score::default());
        self.len() - 1
    }

    /// The string at `index` and its score slot, to evaluate it.
    pub fn string_and_score_mut(&mut self, index: usize) -> (&mut [f64], &mut Score) {
        (
            &mut self.strings[index * self.dimension..(index + 1) * self.dimension],
            &mut self.scores[index],
        )
    }

    /// Sorts by energy, best first; equal energies keep their order, so runs are
    /// reproducible. NaN cannot occur (energies of finite strings are finite) but would
    /// sort last.
    pub fn sort(&mut self) {
        self.order.clear();
        self.order.extend(0..self.len());
        let scores = &self.scores;
        self.order
            .sort_by(|&a, &b| scores[a].energy.total_cmp(&scores[b].energy));
        self.spare_strings.clear();
        self.spare_scores.clear();
        for &index in &self.order {
            self.spare_strings.extend_from_slice(
                &self.strings[index * self.dimension..(index + 1) * self.dimension],
            );
            self.spare_scores.push(self.scores[index]);
        }
        std::mem::swap(&mut self.strings, &mut self.spare_strings);
        std::mem::swap(&mut self.scores, &mut self.spare_scores);
    }

    /// Keeps the best `count` strings; the population must be sorted.
    pub fn truncate(&mut self, count: usize) {
        self.strings.truncate(count * self.dimension);
        self.scores.truncate(count);
    }

    /// Eq. 10 averaged over the population: the mean of `1 - E_j / max E`. Zero when every
    /// energy is zero (nothing to tell the strings apart).
    pub fn average_fitness(&self) -> f64 {
        let largest = self
            .scores
            .iter()
            .map(|score| score.energy)
            .fold(0.0, f64::max);
        if !(largest > 0.0 && largest.is_finite()) {
            return 0.0;
        }
        let mean_energy =
            self.scores.iter().map(|score| score.energy).sum::<f64>() / self.len() as f64;
        1.0 - mean_energy / largest
    }
}
