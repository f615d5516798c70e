//! The null-space strategy: a string is the coordinates of the internal forces in the
//! null space of the grasp matrix, so equilibrium holds exactly, and the strategy runs in
//! two phases.
//!
//! Until it has a strictly feasible string (an anchor), its energy is the worst signed
//! cone or torque excess, so the population moves into the feasible set and then deeper
//! inside it. From then on every infeasible string is pulled back inside along the ray
//! from the anchor ([`crate::ep::affine::Evaluator::pull_inside`]) and keeps its repaired
//! value (Lamarckian repair), so every string is feasible, all penalty terms of eq. 9
//! vanish and the energy is `k1` times the norm. Measured against penalties alone, this
//! is what lets the run reach the optimum: a penalty steep enough to be exact makes a
//! narrow valley along the cone boundaries that isotropic mutation crosses only with tiny
//! steps. Offspring are bred by the CMA-ES (the default `self_adaptive`), which learns
//! from the repaired strings, or by eq. 11.

use super::breeding::Breeding;
use super::feasible::evaluate_feasible_encoding;
use crate::ep::interrupt::{Interrupt, Interrupted};
use crate::ep::state::Core;

/// The anchor is taken as soon as a string is this far inside every cone and torque
/// limit (relative to the load's force scale)...
const ANCHOR_MARGIN: f64 = 0.2;
/// ...or, if the feasible set is too thin for that, the best strictly feasible string
/// after this many generations of searching.
const ANCHOR_SEARCH: u64 = 50;

/// The null-space strategy and its breeding.
#[derive(Debug, Clone)]
pub struct NullSpace {
    pub breeding: Breeding,
}

impl NullSpace {
    /// Internal forces around the least-norm balancing forces; the first string is those
    /// forces themselves.
    pub(crate) fn initial_value(index: usize, unit: f64, range: f64) -> f64 {
        if index == 0 {
            0.0
        } else {
            range * (2.0 * unit - 1.0)
        }
    }

    pub(crate) fn evaluate(core: &mut Core, index: usize) {
        evaluate_feasible_encoding(core, index, true);
    }

    pub(crate) fn step(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
    ) -> Result<(), Interrupted> {
        self.breeding.breed(core, interrupt, NullSpace::evaluate)?;
        if core.anchor.is_none() {
            core.search_generations += 1;
            let best = *core.population.score(0);
            if best.feasible
                && (best.margin < -ANCHOR_MARGIN
                    || (best.margin < 0.0 && core.search_generations >= ANCHOR_SEARCH))
            {
                self.set_anchor(core);
            }
        }
        Ok(())
    }

    /// Takes the best string as the anchor and pulls the whole population inside.
    fn set_anchor(&mut self, core: &mut Core) {
        core.anchor = core.evaluator.anchor(core.population.string(0));
        if core.anchor.is_none() {
            return;
        }
        core.reevaluate(NullSpace::evaluate);
        core.history.clear();
        self.breeding.restart_history(core);
    }
}
