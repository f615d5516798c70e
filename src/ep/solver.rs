//! The EP's state and one generation of it (argmin's `Solver`): the problem under the
//! current load, the evaluator of the strings, the expanding population, the random
//! stream, the convergence history, the best feasible string, and the [`Strategy`] that
//! breeds and scores the strings. [`super::Run`] drives it; it knows no limit or clock.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::affine::{Evaluator, Score};
use super::convergence::History;
use super::interrupt::{Interrupt, Interrupted};
use super::population::Population;
use super::record::GenerationRecord;
use super::settings::EpSettings;
use super::state::{Core, Feasible};
use super::strategy::Strategy;
use crate::method::Objective;
use crate::model::{Load, Problem};
use crate::solution::Evidence;

/// A running EP, one generation at a time.
#[derive(Debug, Clone)]
pub struct Solver {
    pub(crate) core: Core,
    pub(crate) strategy: Strategy,
}

impl Solver {
    /// Builds the encoding and the strategy, and evaluates the initial population.
    pub fn new(problem: &Problem, objective: Objective, settings: &EpSettings) -> Solver {
        Solver::new_within(problem, objective, settings, &Interrupt::NEVER)
    }

    /// [`Solver::new`], the initial population's evaluation polling `interrupt`: if it
    /// interrupts, the population holds the strings evaluated so far (at least the
    /// first), and the run's first generation stops at once.
    pub fn new_within(
        problem: &Problem,
        objective: Objective,
        settings: &EpSettings,
        interrupt: &Interrupt,
    ) -> Solver {
        let evaluator = Evaluator::new(problem, settings.encoding, objective, settings.weights);
        let settings = settings.sized_for(evaluator.dimension());
        let strategy = Strategy::new(problem, objective, &settings, &evaluator);
        let feasible_dimension = evaluator.dimension();
        let dimension = strategy.dimension().unwrap_or(feasible_dimension);
        let mut solver = Solver {
            core: Core {
                problem: problem.clone(),
                objective,
                population: Population::new(dimension, settings.max_population),
                rng: ChaCha8Rng::seed_from_u64(settings.seed),
                history: History::default(),
                feasible: Feasible {
                    string: vec![0.0; feasible_dimension],
                    score: Score::default(),
                    seen: false,
                },
                generation: 0,
                evaluations: 0,
                child: vec![0.0; dimension],
                anchor: None,
                search_generations: 0,
                evaluator,
                settings,
            },
            strategy,
        };
        solver.initialise(interrupt);
        solver
    }

    /// The initial population, drawn uniformly (sec. 3) over a range derived from the
    /// load: forces up to `F / min(mu, 1)`, `F` the load's force scale, which is what a
    /// finger needs to hold the whole load by friction alone.
    fn initialise(&mut self, interrupt: &Interrupt) {
        let core = &mut self.core;
        let smallest_mu = core
            .problem
            .contacts()
            .iter()
            .flat_map(|contact| contact.friction().mu())
            // A frictionless contact (mu 0) holds nothing by friction: it sets no range.
            .filter(|mu| *mu > 0.0)
            .fold(1.0, f64::min);
        let range = 1.0 / smallest_mu;
        for index in 0..core.settings.population {
            if index > 0 && interrupt.poll().is_err() {
                break;
            }
            let rng = &mut core.rng;
            let strategy = &self.strategy;
            core.population.push_with(|string| {
                for (coordinate, value) in string.iter_mut().enumerate() {
                    let unit: f64 = rng.random();
                    *value = strategy.initial_value(index, coordinate, unit, range);
                }
            });
            self.strategy.evaluate(core, index);
        }
        core.population.sort();
        self.strategy.initialised(core);
    }

    /// Runs one generation; [`Solver::record`] then says what it did.
    pub fn step(&mut self) {
        let _never = self.step_within(&Interrupt::NEVER);
    }

    /// Runs one generation, polling `interrupt` between evaluations and inside the
    /// CMA-ES update; interrupted, the generation is abandoned (see
    /// [`crate::ep::interrupt`]) and the run still answers.
    pub fn step_within(&mut self, interrupt: &Interrupt) -> Result<(), Interrupted> {
        self.strategy.step(&mut self.core, interrupt)
    }

    /// Whether the run has converged: sec. 5's criterion, or the strategy's own.
    pub fn converged(&self) -> bool {
        self.core.history.converged() || self.strategy.collapsed(&self.core)
    }

    /// A new load between generations (the paper's sec. 5: balance the new load at once,
    /// then keep evolving towards its minimum). The strings are kept and mean the same
    /// internal forces (or normal forces) as before; all are re-evaluated under the new
    /// load, which counts as evaluations. The convergence history, the fitness history of
    /// eq. 11 and the best feasible string are reset.
    pub fn set_load(&mut self, load: Load) {
        let core = &mut self.core;
        core.problem = core.problem.with_load(load);
        let shift = core.evaluator.set_load(&load);
        self.strategy.load_changing(core, &load);
        core.feasible.seen = false;
        // The anchor stays if it is still strictly feasible under the new load;
        // otherwise the search for one starts again from the kept population.
        core.anchor = core
            .anchor
            .take()
            .and_then(|anchor| core.evaluator.anchor(&anchor.string));
        core.search_generations = 0;
        self.strategy.anchor_kept(core);
        for index in 0..core.population.len() {
            self.strategy.evaluate(core, index);
        }
        core.population.sort();
        self.strategy.load_changed(core, shift);
        core.history.clear();
    }

    /// The generation's record. Once a feasible string has been seen under the current
    /// load, `best_norm`, `best_normal_norm` and `violation` describe the best feasible
    /// string so far (the answer as it stands, whose objective norm never rises);
    /// before that, the strategy's best string.
    pub fn record(&self, elapsed_ms: f64) -> GenerationRecord {
        let core = &self.core;
        let best = core.population.score(0);
        let force = core.evaluator.frame.force;
        let (norm, normal_norm, violation) = if core.feasible.seen {
            let feasible = &core.feasible.score;
            (feasible.norm, feasible.normal_norm, feasible.violation)
        } else {
            self.strategy
                .best_unfeasible()
                .unwrap_or((best.norm, best.normal_norm, best.violation))
        };
        GenerationRecord {
            generation: core.generation,
            evaluations: core.evaluations,
            population: core.population.len(),
            best_energy: best.energy,
            best_norm: norm * force,
            best_normal_norm: normal_norm * force,
            violation,
            elapsed_ms,
        }
    }

    pub fn problem(&self) -> &Problem {
        &self.core.problem
    }

    pub fn objective(&self) -> Objective {
        self.core.objective
    }

    /// The settings the run uses (the null-space population sized for its strings).
    pub fn settings(&self) -> &EpSettings {
        &self.core.settings
    }

    /// Generations run so far, over all loads.
    pub fn generation(&self) -> u64 {
        self.core.generation
    }

    /// Candidate evaluations so far, over all loads.
    pub fn evaluations(&self) -> u64 {
        self.core.evaluations
    }

    /// The best string that passed the strict feasibility test under the current load,
    /// with its evidence, if one has been seen.
    pub fn best_feasible(&self) -> Option<Evidence> {
        let core = &self.core;
        core.feasible
            .seen
            .then(|| core.evidence(&core.feasible.string))
    }

    /// The objective norm (in the client's force units) of the best feasible string
    /// under the current load, if one has been seen: cheap enough to call every
    /// generation, e.g. to measure the time to a given gap.
    pub fn best_feasible_norm(&self) -> Option<f64> {
        let core = &self.core;
        core.feasible
            .seen
            .then_some(core.feasible.score.objective * core.evaluator.frame.force)
    }
}
