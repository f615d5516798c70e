//! How the EP breeds and scores its strings, one strategy per encoding:
//!
//! - [`paper`]: the paper's encoding (one normal force per contact) scored by eq. 9;
//! - [`null_space`]: internal forces in the null space of the grasp matrix, feasible
//!   once it holds a strictly feasible anchor;
//! - [`dual`]: the Lagrange multipliers of equilibrium and the torque limits, its
//!   evaluator the library's dual ([`crate::dual`]) for every contact law.
//!
//! The first two breed with eq. 11 or with the CMA-ES as the step size says
//! ([`Breeding`], in `breeding`); the dual strategy always with its own CMA-ES. Both
//! feasible encodings score their strings alike (`feasible`).

mod breeding;
pub mod dual;
mod feasible;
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

pub use self::breeding::Breeding;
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
