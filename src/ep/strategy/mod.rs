//! How the EP breeds and scores its strings, one strategy per encoding:
//!
//! - [`paper`]: the paper's encoding (one normal force per contact) scored by eq. 9;
//! - [`null_space`]: internal forces in the null space of the grasp matrix, feasible
//!   once it holds a strictly feasible anchor;
//! - [`dual`]: the Lagrange multipliers of equilibrium and the torque limits, its
//!   evaluator the library's dual ([`crate::dual`]) for every contact law.
//!
//! The first two breed with eq. 11 or with the CMA-ES as the step size says
//! ([`Breeding`]); the dual strategy always with its own CMA-ES.

pub mod dual;
pub mod null_space;
pub mod paper;

use super::affine::Evaluator;
use super::cma::Cma;
use super::interrupt::{Interrupt, Interrupted};
use super::mutation::Mutation;
use super::settings::{EpSettings, StepSize};
use super::state::Core;
use crate::method::Objective;
use crate::model::{Load, Problem};

pub use self::dual::Dual;
pub use self::null_space::NullSpace;
pub use self::paper::Paper;

/// The strategy of a run, with its own state.
#[derive(Debug, Clone)]
pub enum Strategy {
    Paper(Paper),
    NullSpace(NullSpace),
    Dual(Box<Dual>),
}

/// How the paper's and the null-space strategies draw an offspring.
#[derive(Debug, Clone)]
pub enum Breeding {
    /// Eq. 11: each offspring mutates one of the parents, as in the paper (no crossover).
    Fitness(Mutation),
    /// `self_adaptive`: every offspring is drawn from the CMA-ES, which learns from the
    /// ranks of each generation's offspring; the expanding population is the archive of
    /// the best strings.
    Cma(Box<Cma>),
}

impl Strategy {
    pub(crate) fn new(
        problem: &Problem,
        objective: Objective,
        settings: &EpSettings,
        evaluator: &Evaluator,
    ) -> Strategy {
        let breeding = || match settings.step_size {
            StepSize::Fitness => Breeding::Fitness(Mutation::new(
                settings.mutation_scale,
                settings.fitness_window,
            )),
            StepSize::SelfAdaptive => {
                let dimension = evaluator.dimension();
                Breeding::Cma(Box::new(Cma::new(
                    dimension,
                    settings.population,
                    &vec![0.0; dimension],
                    settings.mutation_scale,
                )))
            }
        };
        match settings.encoding {
            super::settings::Encoding::Normal => Strategy::Paper(Paper {
                breeding: breeding(),
            }),
            super::settings::Encoding::NullSpace => Strategy::NullSpace(NullSpace {
                breeding: breeding(),
            }),
            super::settings::Encoding::Dual => {
                Strategy::Dual(Box::new(Dual::new(problem, objective, settings, evaluator)))
            }
        }
    }

    /// The string length when it is not the feasible encoding's.
    pub(crate) fn dimension(&self) -> Option<usize> {
        match self {
            Strategy::Dual(dual) => Some(dual.dimension()),
            Strategy::Paper(_) | Strategy::NullSpace(_) => None,
        }
    }

    /// Number `coordinate` of initial string `index`, from a uniform draw `unit` in
    /// [0, 1) and the force range of the initial population.
    pub(crate) fn initial_value(
        &self,
        index: usize,
        coordinate: usize,
        unit: f64,
        range: f64,
    ) -> f64 {
        match self {
            Strategy::Paper(_) => Paper::initial_value(unit, range),
            Strategy::NullSpace(_) => NullSpace::initial_value(index, unit, range),
            Strategy::Dual(dual) => dual.initial_value(index, coordinate, unit),
        }
    }

    /// After the initial population is evaluated and sorted.
    pub(crate) fn initialised(&mut self, core: &mut Core) {
        match self {
            Strategy::Paper(Paper { breeding }) | Strategy::NullSpace(NullSpace { breeding }) => {
                breeding.initialised(core)
            }
            Strategy::Dual(dual) => dual.initialised(core),
        }
    }

    /// Scores the string at `index`, counts it, and remembers it if it is the best
    /// feasible one yet.
    pub(crate) fn evaluate(&mut self, core: &mut Core, index: usize) {
        match self {
            Strategy::Paper(_) => Paper::evaluate(core, index),
            Strategy::NullSpace(_) => NullSpace::evaluate(core, index),
            Strategy::Dual(dual) => dual.evaluate(core, index),
        }
    }

    /// One generation, polling `interrupt` (see [`crate::ep::interrupt`]).
    pub(crate) fn step(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
    ) -> Result<(), Interrupted> {
        match self {
            Strategy::Paper(paper) => paper.step(core, interrupt),
            Strategy::NullSpace(null_space) => null_space.step(core, interrupt),
            Strategy::Dual(dual) => dual.step(core, interrupt),
        }
    }

    /// The strategy's own convergence, beyond sec. 5's criterion.
    pub(crate) fn collapsed(&self, core: &Core) -> bool {
        match self {
            Strategy::Dual(dual) => dual.collapsed(core),
            Strategy::Paper(_) | Strategy::NullSpace(_) => false,
        }
    }

    /// `||r||`, `||r_n||` and the violation to report while no string is feasible, when
    /// they are not the best string's own.
    pub(crate) fn best_unfeasible(&self) -> Option<(f64, f64, f64)> {
        match self {
            Strategy::Dual(dual) => Some(dual.best_forces()),
            Strategy::Paper(_) | Strategy::NullSpace(_) => None,
        }
    }

    /// A new load, once the feasible encoding's evaluator has it.
    pub(crate) fn load_changing(&mut self, core: &mut Core, load: &Load) {
        if let Strategy::Dual(dual) = self {
            dual.load_changing(core, load);
        }
    }

    /// A new load, once the anchor is kept or dropped.
    pub(crate) fn anchor_kept(&mut self, core: &mut Core) {
        if let Strategy::Dual(dual) = self {
            dual.anchor_kept(core);
        }
    }

    /// A new load, once the population is re-evaluated and sorted; `shift` is the
    /// distance the strings' meaning moved.
    pub(crate) fn load_changed(&mut self, core: &mut Core, shift: f64) {
        match self {
            Strategy::Paper(Paper { breeding }) | Strategy::NullSpace(NullSpace { breeding }) => {
                breeding.load_changed(core, shift)
            }
            Strategy::Dual(dual) => dual.load_changed(core, shift),
        }
    }

    /// The feasible-encoding strings the final repair moves the answer towards, when
    /// they are not the population's own.
    pub(crate) fn repair_candidates(&self, core: &Core, count: usize) -> Option<Vec<Vec<f64>>> {
        match self {
            Strategy::Dual(dual) => Some(dual.corrected_strings(core, count)),
            Strategy::Paper(_) | Strategy::NullSpace(_) => None,
        }
    }
}

impl Breeding {
    fn initialised(&mut self, core: &mut Core) {
        match self {
            Breeding::Fitness(mutation) => {
                mutation.record_fitness(core.population.average_fitness());
            }
            Breeding::Cma(cma) => {
                // From the best initial string (for null_space usually the least-norm
                // balancing forces, string zero).
                let best = core.population.string(0).to_vec();
                cma.restart(&best, core.settings.mutation_scale);
            }
        }
    }

    /// A new load: eq. 11 forgets its fitness history; the CMA-ES restarts.
    fn load_changed(&mut self, core: &mut Core, shift: f64) {
        match self {
            Breeding::Fitness(mutation) => {
                mutation.reset_history();
                mutation.record_fitness(core.population.average_fitness());
            }
            Breeding::Cma(cma) => {
                // The learned shape belongs to the old optimum's neighbourhood, elongated
                // along edges the new optimum may not share: start afresh from the best
                // string, with a step size of at least the distance the strings'
                // meaning moved.
                let best = core.population.string(0).to_vec();
                let sigma = cma.sigma.max(shift);
                cma.restart(&best, sigma);
            }
        }
    }

    /// The fitness history restarts (a new anchor changed every energy).
    fn restart_history(&mut self, core: &Core) {
        if let Breeding::Fitness(mutation) = self {
            mutation.reset_history();
            mutation.record_fitness(core.population.average_fitness());
        }
    }

    /// One generation of the paper's and the null-space strategies: `population`
    /// offspring join the expanding population, whose worst half is eliminated when it
    /// reaches its ceiling.
    /// Interrupted, the generation is abandoned: the offspring evaluated so far stay in
    /// the re-sorted population, the CMA-ES forgets them.
    fn breed(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
        mut evaluate: impl FnMut(&mut Core, usize),
    ) -> Result<(), Interrupted> {
        core.generation += 1;
        let previous_best = core.population.score(0).energy;
        let parents = core.settings.population.min(core.population.len());
        for offspring in 0..core.settings.population {
            if let Err(why) = interrupt.poll() {
                if let Breeding::Cma(cma) = self {
                    cma.discard();
                }
                core.population.sort();
                return Err(why);
            }
            if core.population.is_full() {
                // The expanding population at its ceiling: eliminate the worst half.
                core.population.sort();
                core.population.truncate(core.population.len() / 2);
            }
            match self {
                Breeding::Fitness(mutation) => {
                    let parent = offspring % parents;
                    mutation.mutate(
                        &mut core.rng,
                        core.population.string(parent),
                        &mut core.child,
                    );
                }
                Breeding::Cma(cma) => cma.sample(&mut core.rng, &mut core.child),
            }
            let child = &core.child;
            let index = core
                .population
                .push_with(|string| string.copy_from_slice(child));
            evaluate(core, index);
            if let Breeding::Cma(cma) = self {
                // The string as evaluated, i.e. after any pull inside (Lamarckian): the
                // CMA-ES learns where the strings really went.
                cma.record(
                    offspring,
                    core.population.string(index),
                    core.population.score(index).energy,
                );
            }
        }
        if let Breeding::Cma(cma) = self
            && let Err(why) = cma.update(interrupt)
        {
            core.population.sort();
            return Err(why);
        }
        let best = *core.population.score(0);
        if best.energy < previous_best {
            core.history.push(best.energy);
        }
        Ok(())
    }
}

/// Scores a string of the feasible encoding (paper's or null-space), counts it, and
/// keeps it if it is the best feasible one yet. With an anchor (null-space only) the
/// string is first pulled inside; without one, `searching` (null-space) scores how deep
/// inside the feasible set it is, and otherwise (the paper's) it is scored by eq. 9.
fn evaluate_feasible_encoding(core: &mut Core, index: usize, searching: bool) {
    let weights = core.settings.weights;
    let (string, slot) = core.population.string_and_score_mut(index);
    let mut score = match &core.anchor {
        Some(anchor) => {
            let score = core.evaluator.pull_inside(anchor, string);
            super::affine::Score {
                energy: weights.k1 * score.objective + weights.k2 * score.unbalanced,
                ..score
            }
        }
        None if searching => {
            // The eq. 9 penalties (the norm term left out) lead every violated
            // constraint inside at once; the worst signed excess added to them keeps
            // pushing deeper once none is violated.
            let score = core.evaluator.evaluate(string);
            super::affine::Score {
                energy: score.energy - weights.k1 * score.objective + score.margin,
                ..score
            }
        }
        None => core.evaluator.evaluate(string),
    };
    if !score.energy.is_finite() {
        score.energy = f64::MAX;
    }
    *slot = score;
    core.evaluations += 1;
    core.feasible.offer(string, score);
}
