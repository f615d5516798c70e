//! The paper's strategy (sec. 3): a string is one normal force per contact, the
//! tangential forces follow from equilibrium, and the energy is eq. 9 with its penalties.
//! Offspring are bred by eq. 11 (the default `fitness` step size) or by the CMA-ES.

use super::breeding::Breeding;
use super::feasible::evaluate_feasible_encoding;
use crate::ep::interrupt::{Interrupt, Interrupted};
use crate::ep::state::Core;

/// The paper's strategy and its breeding.
#[derive(Debug, Clone)]
pub struct Paper {
    pub breeding: Breeding,
}

impl Paper {
    /// Normal forces: pushing only, so from zero up.
    pub(crate) fn initial_value(unit: f64, range: f64) -> f64 {
        range * unit
    }

    pub(crate) fn evaluate(core: &mut Core, index: usize) {
        evaluate_feasible_encoding(core, index, false);
    }

    pub(crate) fn step(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
    ) -> Result<(), Interrupted> {
        self.breeding.breed(core, interrupt, Paper::evaluate)
    }
}
