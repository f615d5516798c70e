//! What every strategy shares: the state a generation reads and writes (the problem
//! under the current load, the evaluator, the population, the random stream, the
//! history, the best feasible string). Its own file so that [`super::solver`] and its
//! [`super::strategy`] both use it without importing each other: the solver owns a
//! `Core` and a strategy, and a strategy steps the `Core` it is handed.

use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

use super::affine::{Anchor, Evaluator, Score};
use super::convergence::History;
use super::interrupt::{Interrupt, Interrupted};
use super::population::Population;
use super::settings::EpSettings;
use crate::method::Objective;
use crate::model::Problem;
use crate::solution::Evidence;

/// The best feasible string seen under the current load.
#[derive(Debug, Clone)]
pub(crate) struct Feasible {
    pub string: Vec<f64>,
    pub score: Score,
    pub seen: bool,
}

/// What every strategy shares: the state a generation reads and writes.
#[derive(Debug, Clone)]
pub(crate) struct Core {
    pub problem: Problem,
    pub objective: Objective,
    /// As requested, sized for the strings ([`EpSettings::sized_for`]).
    pub settings: EpSettings,
    /// The feasible (null-space or normal) encoding: every answer is one of its strings.
    pub evaluator: Evaluator,
    pub population: Population,
    pub rng: ChaCha8Rng,
    pub history: History,
    pub feasible: Feasible,
    /// Generations and candidate evaluations so far, over all loads.
    pub generation: u64,
    pub evaluations: u64,
    /// Scratch: an offspring being built.
    pub child: Vec<f64>,
    /// The strictly feasible string that infeasible strings are pulled back towards (the
    /// null-space and dual strategies; never set for the paper's encoding); `None` while
    /// the search for one goes on.
    pub anchor: Option<Anchor>,
    /// Generations spent searching for the anchor under the current load.
    pub search_generations: u64,
}

impl Feasible {
    /// Keeps `string` (of the feasible encoding) with its `score` if it is feasible and
    /// the best feasible one yet; says whether it did.
    pub fn offer(&mut self, string: &[f64], score: Score) -> bool {
        if score.feasible && (!self.seen || score.objective < self.score.objective) {
            self.string.copy_from_slice(string);
            self.score = score;
            self.seen = true;
            return true;
        }
        false
    }
}

impl Core {
    /// Re-evaluates every string (through `evaluate`) and sorts the population.
    pub fn reevaluate(&mut self, evaluate: impl FnMut(&mut Core, usize)) {
        let _never = self.reevaluate_within(&Interrupt::NEVER, evaluate);
    }

    /// [`Core::reevaluate`], polling `interrupt` before each string; interrupted, the
    /// population is sorted as it stands.
    pub fn reevaluate_within(
        &mut self,
        interrupt: &Interrupt,
        mut evaluate: impl FnMut(&mut Core, usize),
    ) -> Result<(), Interrupted> {
        for index in 0..self.population.len() {
            if let Err(why) = interrupt.poll() {
                self.population.sort();
                return Err(why);
            }
            evaluate(self, index);
        }
        self.population.sort();
        Ok(())
    }

    /// The evidence of a feasible-encoding string: its world forces and, on a grasp with
    /// soft fingers, their torsions.
    pub fn evidence(&self, string: &[f64]) -> Evidence {
        let local = self.local_forces(string);
        let forces = self.world_forces_of_local(&local);
        if self.evaluator.laws.all_point() {
            return Evidence::of(&self.problem, &forces);
        }
        Evidence::with_torsion(&self.problem, &forces, &self.torsions_of_local(&local))
    }

    /// The stacked scaled local forces of a feasible-encoding string.
    pub fn local_forces(&self, string: &[f64]) -> Vec<f64> {
        let mut local = vec![0.0; self.evaluator.components()];
        self.evaluator.forces_into(string, &mut local);
        local
    }

    /// World forces, in the client's units, of stacked local forces (scaled; 3n for
    /// point contacts): a frictionless contact's is along its normal, a soft finger's
    /// torsion is no force (see [`Core::torsions_of_local`]).
    pub fn world_forces_of_local(&self, local: &[f64]) -> Vec<Vector3<f64>> {
        let force = self.evaluator.frame.force;
        let laws = &self.evaluator.laws;
        if laws.all_point() {
            return self
                .problem
                .contacts()
                .iter()
                .zip(local.chunks_exact(3))
                .map(|(contact, r)| contact.world_force([r[0], r[1], r[2]]) * force)
                .collect();
        }
        self.problem
            .contacts()
            .iter()
            .zip(laws.split(local))
            .map(|(contact, (_, r))| match r {
                [normal] => contact.world_force([*normal, 0.0, 0.0]) * force,
                _ => contact.world_force([r[0], r[1], r[2]]) * force,
            })
            .collect()
    }

    /// Each contact's torsion `tau_n` about its normal, in the client's units (force
    /// times length), of stacked local forces: `s F L` for a soft finger, 0 otherwise.
    pub fn torsions_of_local(&self, local: &[f64]) -> Vec<f64> {
        let frame = &self.evaluator.frame;
        self.evaluator
            .laws
            .split(local)
            .map(|(_, r)| match r {
                [_, _, _, torsion] => torsion * frame.force * frame.length,
                _ => 0.0,
            })
            .collect()
    }
}
