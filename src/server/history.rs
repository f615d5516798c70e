//! A job's convergence history, bounded in memory: per load version, every improvement
//! of the answer as it stands and a decimated trace of the generations, with the load
//! change that opened it and how it ended; `GET /v1/jobs/{id}/history` returns it and
//! a new event stream's `snapshot` carries it.
//!
//! The EP thread adds to it once per generation in O(1) amortised (a comparison, a
//! modulo, now and then a push; a compaction halves the points every
//! [`POINTS_PER_LOAD`] / 2 pushes), so a late watcher can draw the whole curve at a
//! cost the solver does not feel.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::check::FEASIBILITY_TOLERANCE;
use crate::ep::GenerationRecord;
use crate::model::LoadInput;
use crate::solution::{Solution, Status};

/// Points kept per load version, at most (improvements and trace together).
pub const POINTS_PER_LOAD: usize = 2048;
/// Load versions whose points are kept; an older one keeps its summary only.
pub const LOADS_WITH_POINTS: usize = 8;
/// Load versions kept at all; older ones are dropped and counted.
pub const LOADS_KEPT: usize = 64;

/// One generation in the history: its record (without the population size).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub generation: u64,
    pub evaluations: u64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_energy: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_norm: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_normal_norm: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub violation: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub elapsed_ms: f64,
    /// The answer as it stands improved at this generation (else a trace point).
    pub improved: bool,
}

impl Point {
    fn of(record: &GenerationRecord, improved: bool) -> Point {
        Point {
            generation: record.generation,
            evaluations: record.evaluations,
            best_energy: record.best_energy,
            best_norm: record.best_norm,
            best_normal_norm: record.best_normal_norm,
            violation: record.violation,
            elapsed_ms: record.elapsed_ms,
            improved,
        }
    }

    /// How good the answer as it stands is: feasible beats infeasible, then the smaller
    /// violation, then the smaller norm (a feasible violation's round-off is not
    /// progress).
    fn quality(&self) -> (f64, f64) {
        let violation = if self.violation <= FEASIBILITY_TOLERANCE {
            0.0
        } else {
            self.violation
        };
        (violation, self.best_norm)
    }
}

/// An answer in brief: enough to tell how a load version (or the job) ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub status: Status,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub norm: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub normal_norm: f64,
    pub feasible: bool,
}

impl Answer {
    pub fn of(solution: &Solution) -> Answer {
        Answer {
            status: solution.status,
            norm: solution.norm,
            normal_norm: solution.normal_norm,
            feasible: solution.feasible,
        }
    }
}

/// How a load version ended: the generation and the answer there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ending {
    pub generation: u64,
    #[serde(flatten)]
    pub answer: Answer,
}

/// The history of one load version.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoadHistory {
    pub load_version: u64,
    /// The last generation run under the previous load (0 for the job's first load).
    pub from_generation: u64,
    pub load: LoadInput,
    /// The certified optimum for this load: the PUT's answer, or for the job's first
    /// load the EP's exact reference, once solved (absent while it is not, and when the
    /// limits stopped that solve).
    pub optimum: Option<Answer>,
    /// Generations run under this load.
    pub generations: u64,
    /// Improvements seen under this load (all of them, kept or thinned).
    pub improvements: u64,
    /// Every `stride`-th generation (counted from `from_generation`) is a trace point.
    pub stride: u64,
    /// True once the points were thinned: improvements before the last compaction may
    /// be missing (the trace still holds every `stride`-th generation).
    pub thinned: bool,
    /// Improvements and trace points, by generation; the last generation is always
    /// there (`latest`).
    pub points: Vec<Point>,
    /// The last generation run under this load.
    pub latest: Option<Point>,
    /// The EP's answer when it converged under this load.
    pub converged: Option<Ending>,
    #[serde(skip)]
    best: Option<(f64, f64)>,
}

impl LoadHistory {
    fn new(
        load_version: u64,
        from_generation: u64,
        load: LoadInput,
        optimum: Option<Answer>,
    ) -> LoadHistory {
        LoadHistory {
            load_version,
            from_generation,
            load,
            optimum,
            generations: 0,
            improvements: 0,
            stride: 1,
            thinned: false,
            points: Vec::new(),
            latest: None,
            converged: None,
            best: None,
        }
    }

    fn observe(&mut self, record: &GenerationRecord) {
        let mut point = Point::of(record, false);
        let quality = point.quality();
        point.improved = self.best.is_none_or(|best| quality < best);
        if point.improved {
            self.best = Some(quality);
            self.improvements += 1;
        }
        self.generations += 1;
        self.latest = Some(point);
        let offset = record.generation.saturating_sub(self.from_generation);
        if point.improved || offset.is_multiple_of(self.stride) {
            if self.points.len() >= POINTS_PER_LOAD {
                self.compact();
            }
            self.points.push(point);
        }
    }

    /// Halves the points: the trace keeps every other of its points (the stride
    /// doubles) and, if improvements alone hold over half the room, every other
    /// improvement goes too (the last one always stays).
    fn compact(&mut self) {
        self.stride = self.stride.saturating_mul(2);
        let (from, stride) = (self.from_generation, self.stride);
        let on_trace = |point: &Point| point.generation.saturating_sub(from).is_multiple_of(stride);
        let improved = self
            .points
            .iter()
            .filter(|point| point.improved && !on_trace(point))
            .count();
        let thin_improvements = improved > POINTS_PER_LOAD / 2;
        let last_improved = self.points.iter().rposition(|point| point.improved);
        let mut rank = 0usize;
        let mut index = 0usize;
        self.points.retain(|point| {
            let keep = if on_trace(point) {
                true
            } else if point.improved {
                rank += 1;
                !thin_improvements || rank.is_multiple_of(2) || Some(index) == last_improved
            } else {
                false
            };
            index += 1;
            keep
        });
        self.thinned = true;
    }

    fn bytes(&self) -> u64 {
        (std::mem::size_of::<LoadHistory>() + self.points.capacity() * std::mem::size_of::<Point>())
            as u64
    }
}

/// A job's history: its load versions, oldest first.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct History {
    /// Load versions dropped from the front (beyond [`LOADS_KEPT`]).
    pub dropped_loads: u64,
    pub loads: VecDeque<LoadHistory>,
    /// How the job ended, once finished (none when cancelled before its first
    /// generation or failed).
    pub finished: Option<Ending>,
    /// The latest generation's full record (the view's `progress`).
    #[serde(skip)]
    latest: Option<GenerationRecord>,
}

impl History {
    pub fn new(load: LoadInput) -> History {
        History {
            dropped_loads: 0,
            loads: VecDeque::from([LoadHistory::new(0, 0, load, None)]),
            finished: None,
            latest: None,
        }
    }

    /// The most bytes a history can hold: what a job is counted for while it runs.
    pub const MAX_BYTES: u64 = (LOADS_WITH_POINTS * POINTS_PER_LOAD * std::mem::size_of::<Point>()
        + LOADS_KEPT * (std::mem::size_of::<LoadHistory>() + 512))
        as u64;

    /// What it holds now, roughly (each load's input counted generously).
    pub fn bytes(&self) -> u64 {
        self.loads
            .iter()
            .map(|load| load.bytes() + 512)
            .sum::<u64>()
            + std::mem::size_of::<History>() as u64
    }

    pub fn latest(&self) -> Option<GenerationRecord> {
        self.latest
    }

    /// This history with its latest record (which its JSON leaves out), as kept in the
    /// store with it.
    pub fn with_latest(mut self, latest: Option<GenerationRecord>) -> History {
        self.latest = latest;
        self
    }

    /// The load version the EP runs under.
    pub fn load_version(&self) -> u64 {
        self.loads.back().map_or(0, |load| load.load_version)
    }

    pub fn observe(&mut self, record: &GenerationRecord) {
        self.latest = Some(*record);
        if let Some(load) = self.loads.back_mut() {
            load.observe(record);
        }
    }

    /// Whether the current load's certified optimum is known yet.
    pub fn has_optimum(&self) -> bool {
        self.loads.back().is_some_and(|load| load.optimum.is_some())
    }

    /// The current load's certified optimum, once the EP's exact reference has it (the
    /// job's first load; a PUT's load comes with it).
    pub fn note_optimum(&mut self, optimum: Answer) {
        if let Some(load) = self.loads.back_mut() {
            load.optimum.get_or_insert(optimum);
        }
    }

    /// The EP took a new load after `generation`.
    pub fn start_load(
        &mut self,
        load_version: u64,
        generation: u64,
        load: LoadInput,
        optimum: Option<Answer>,
    ) {
        self.loads
            .push_back(LoadHistory::new(load_version, generation, load, optimum));
        if self.loads.len() > LOADS_WITH_POINTS
            && let Some(old) = self.loads.iter_mut().rev().nth(LOADS_WITH_POINTS)
        {
            old.points = Vec::new();
        }
        if self.loads.len() > LOADS_KEPT {
            self.loads.pop_front();
            self.dropped_loads += 1;
        }
    }

    pub fn converged(&mut self, generation: u64, solution: &Solution) {
        if let Some(load) = self.loads.back_mut() {
            load.converged = Some(Ending {
                generation,
                answer: Answer::of(solution),
            });
        }
    }

    pub fn finish(&mut self, solution: Option<&Solution>) {
        let generation = self.latest.map_or(0, |record| record.generation);
        self.finished = solution.map(|solution| Ending {
            generation,
            answer: Answer::of(solution),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(generation: u64, norm: f64) -> GenerationRecord {
        GenerationRecord {
            generation,
            evaluations: generation * 10,
            population: 10,
            best_energy: norm,
            best_norm: norm,
            best_normal_norm: norm,
            violation: 0.0,
            elapsed_ms: generation as f64,
        }
    }

    fn load() -> LoadInput {
        serde_json::from_value(serde_json::json!({"force": [0.0, 0.0, -1.0]})).unwrap()
    }

    #[test]
    fn a_long_run_keeps_its_improvements_a_bounded_trace_and_its_last_generation() {
        let mut history = History::new(load());
        // Improves at every 1000th generation, 100,000 generations.
        for generation in 1..=100_000u64 {
            let norm = 10.0 - (generation / 1000) as f64 * 0.01;
            history.observe(&record(generation, norm));
        }
        let load = &history.loads[0];
        assert!(
            load.points.len() <= POINTS_PER_LOAD,
            "{}",
            load.points.len()
        );
        assert!(load.points.len() >= POINTS_PER_LOAD / 4);
        assert_eq!(load.improvements, 101);
        let improved: Vec<u64> = load
            .points
            .iter()
            .filter(|point| point.improved)
            .map(|point| point.generation)
            .collect();
        assert_eq!(improved.len(), 101, "every improvement is kept");
        assert_eq!(load.latest.unwrap().generation, 100_000);
        assert!(load.stride > 1);
        let generations: Vec<u64> = load.points.iter().map(|point| point.generation).collect();
        assert!(generations.windows(2).all(|pair| pair[0] < pair[1]));
    }

    #[test]
    fn improvements_that_overflow_the_room_are_thinned_but_the_last_stays() {
        let mut history = History::new(load());
        for generation in 1..=20_000u64 {
            history.observe(&record(generation, 1000.0 - generation as f64 * 0.01));
        }
        let load = &history.loads[0];
        assert!(load.points.len() <= POINTS_PER_LOAD);
        assert!(load.thinned);
        assert_eq!(load.improvements, 20_000);
        assert_eq!(load.points.last().unwrap().generation, 20_000);
    }

    #[test]
    fn loads_are_marked_and_old_ones_shed_their_points_then_themselves() {
        let mut history = History::new(load());
        for version in 1..=(LOADS_KEPT as u64 + 5) {
            history.observe(&record(version * 10, 1.0));
            history.start_load(version, version * 10, super::tests::load(), None);
            history.observe(&record(version * 10 + 1, 1.0));
        }
        assert_eq!(history.loads.len(), LOADS_KEPT);
        assert_eq!(history.dropped_loads, 6);
        assert_eq!(history.load_version(), LOADS_KEPT as u64 + 5);
        let with_points = history
            .loads
            .iter()
            .filter(|load| !load.points.is_empty())
            .count();
        assert_eq!(with_points, LOADS_WITH_POINTS);
        assert!(history.bytes() <= History::MAX_BYTES);
    }
}
