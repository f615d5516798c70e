//! The dual encoding's evaluator, whichever the grasp needs: the library's
//! [`DualEvaluator`] (with its Newton steps) for point contacts with friction, the EP's
//! [`LawDual`] for soft fingers and frictionless contacts (a child of `strategy`).

use super::law_dual::LawDual;
use crate::dual::DualEvaluator;
use crate::ep::affine::Evaluator;
use crate::method::Objective;

#[derive(Debug, Clone)]
pub enum DualFunction {
    Point(DualEvaluator),
    Laws(LawDual),
}

impl DualFunction {
    /// The dual of the grasp `evaluator` (a null-space evaluator) encodes, under the
    /// scaled balancing wrench `wrench`. A grasp of point contacts (force limits
    /// included: they are rows like the joints') keeps the library's evaluator, bit for
    /// bit as before.
    pub fn new(evaluator: &Evaluator, wrench: [f64; 6], objective: Objective) -> DualFunction {
        if evaluator.laws.all_point() {
            DualFunction::Point(DualEvaluator::from_parts(
                evaluator.dual_parts(),
                wrench,
                objective,
            ))
        } else {
            DualFunction::Laws(LawDual::new(evaluator, wrench, objective))
        }
    }

    /// Whether its Newton steps can run ([`DualEvaluator::newton_step`]).
    pub fn has_newton(&self) -> bool {
        matches!(self, DualFunction::Point(_))
    }

    /// The library's evaluator, for the Newton steps.
    pub fn newton(&mut self) -> Option<&mut DualEvaluator> {
        match self {
            DualFunction::Point(dual) => Some(dual),
            DualFunction::Laws(_) => None,
        }
    }

    pub fn dimension(&self) -> usize {
        match self {
            DualFunction::Point(dual) => dual.dimension(),
            DualFunction::Laws(dual) => dual.dimension(),
        }
    }

    pub fn evaluate(&mut self, string: &[f64]) -> f64 {
        match self {
            DualFunction::Point(dual) => dual.evaluate(string),
            DualFunction::Laws(dual) => dual.evaluate(string),
        }
    }

    pub fn forces(&self) -> &[f64] {
        match self {
            DualFunction::Point(dual) => dual.forces(),
            DualFunction::Laws(dual) => dual.forces(),
        }
    }

    pub fn residual(&mut self) -> f64 {
        match self {
            DualFunction::Point(dual) => dual.residual(),
            DualFunction::Laws(dual) => dual.residual(),
        }
    }

    pub fn margin(&self) -> f64 {
        match self {
            DualFunction::Point(dual) => dual.margin(),
            DualFunction::Laws(dual) => dual.margin(),
        }
    }

    pub fn set_margin(&mut self, margin: f64) {
        match self {
            DualFunction::Point(dual) => dual.set_margin(margin),
            DualFunction::Laws(dual) => dual.set_margin(margin),
        }
    }

    pub fn set_wrench(&mut self, wrench: [f64; 6]) {
        match self {
            DualFunction::Point(dual) => dual.set_wrench(wrench),
            DualFunction::Laws(dual) => dual.set_wrench(wrench),
        }
    }

    pub fn least_norm_multipliers(&self) -> Vec<f64> {
        match self {
            DualFunction::Point(dual) => dual.least_norm_multipliers(),
            DualFunction::Laws(dual) => dual.least_norm_multipliers(),
        }
    }
}
