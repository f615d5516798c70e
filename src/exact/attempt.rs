//! One interior-point or Newton answer to the main program, judged: its forces
//! checked, its certified lower bound, its gap, and whether it beats another.

use nalgebra::Vector3;

use super::checked::checked_loads;
use super::clarabel::{Answer, Precision, ProgramKind, Runner};
use super::multipliers::multipliers_with_limits;
use super::program::{self, ConicProgram, world_forces};
use super::standards::OPTIMALITY_GAP;
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{FrictionModel, Objective};
use crate::model::Problem;
use crate::scale::Frame;
use crate::solution::Evidence;

/// Whether all-zero forces are a valid grasp: a zero load, and joint limits that allow
/// zero torque.
pub(super) fn zero_force_is_optimal(problem: &Problem) -> bool {
    problem.load().is_zero() && problem.limits_allow_zero_force()
}

/// One solve of the main program: Clarabel's answer and the evidence of its (possibly
/// cone-polished) forces.
pub(super) struct Attempt {
    pub(super) answer: Answer,
    pub(super) evidence: Evidence,
    /// What the dual of an accepted answer proves (see [`Attempt::bound`]).
    pub(super) lower_bound: Option<crate::certify::LowerBound>,
    /// The objective's norm of the forces, set with the bound.
    pub(super) objective_norm: f64,
    /// What `feasible` allows the problem's residuals (for [`Attempt::tolerant_bound`]).
    pub(super) tolerance: crate::certify::Tolerance,
    /// The bound loosened to hold for every grasp within that tolerance
    /// (`certify::tolerant_lower_bound`), set with the bound: the one reported, so that
    /// any two answers' certified intervals overlap. (The verdicts use `lower_bound`.)
    pub(super) tolerant_bound: Option<f64>,
}

impl Attempt {
    /// `answer` judged: its forces (in `units`) and their residuals; no bound yet.
    pub(super) fn of(problem: &Problem, answer: Answer, units: Frame) -> Attempt {
        let (forces, torsions) = if zero_force_is_optimal(problem) {
            // Nothing to balance and nothing forcing a finger to push: the objective is
            // non-negative and zero forces reach it, exactly. The interior-point answer
            // would be zero only to its tolerance, which no relative check can judge.
            (vec![Vector3::zeros(); problem.contacts().len()], Vec::new())
        } else {
            (
                world_forces(problem, &answer.x, units),
                program::torsions(problem, &answer.x, units),
            )
        };
        let evidence = if answer.is_solved() {
            checked_loads(problem, forces, torsions).0.2
        } else {
            Evidence::with_torsion(problem, &forces, &torsions)
        };
        Attempt {
            answer,
            evidence,
            lower_bound: None,
            objective_norm: 0.0,
            tolerance: crate::certify::Tolerance::of(problem),
            tolerant_bound: None,
        }
    }

    /// Clarabel called it solved and its forces pass our residual checks.
    pub(super) fn accepted(&self) -> bool {
        self.answer.is_solved() && self.evidence.feasible
    }

    /// Checks the dual of an accepted answer: the lower bound its multipliers prove.
    pub(super) fn bound(
        &mut self,
        scaled: &crate::certify::Scaled,
        objective: Objective,
        friction_model: FrictionModel,
        force_ratio: f64,
    ) {
        self.objective_norm = match objective {
            Objective::Total => self.evidence.norm,
            Objective::Normal => self.evidence.normal_norm,
        };
        if self.accepted() {
            let multipliers = multipliers_with_limits(&self.answer.z, scaled, force_ratio);
            let bound =
                crate::certify::lower_bound(scaled, objective, friction_model, &multipliers);
            self.lower_bound = Some(bound);
            self.tolerant_bound = Some(crate::certify::tolerant_lower_bound(
                scaled,
                friction_model,
                &multipliers,
                bound,
                &self.tolerance,
            ));
        }
    }

    /// How far the answer's norm may be above the optimum, relative to the larger of
    /// it and the force scale: infinite without a bound.
    pub(super) fn gap(&self, force_scale: f64) -> f64 {
        let Some(bound) = self.lower_bound.filter(|_| self.accepted()) else {
            return f64::INFINITY;
        };
        let norm = self.objective_norm;
        ((norm - bound.norm) / norm.max(force_scale)).max(0.0)
    }

    pub(super) fn certified(&self, force_scale: f64) -> bool {
        self.gap(force_scale) <= OPTIMALITY_GAP
    }

    /// Accepted where the other is not, or a tighter certified interval `[lower, norm]`.
    pub(super) fn better_than(&self, other: &Attempt) -> bool {
        (self.accepted() && !other.accepted()) || self.width() < other.width()
    }

    /// The width of the certified interval `[lower, norm]` (infinite without one).
    pub(super) fn width(&self) -> f64 {
        match self.lower_bound {
            Some(bound) if self.accepted() => (self.objective_norm - bound.norm).max(0.0),
            _ => f64::INFINITY,
        }
    }
}

pub(super) fn attempt(
    runner: &mut dyn Runner,
    problem: &Problem,
    program: &ConicProgram,
    units: Frame,
    precision: Precision,
    budget: &Budget,
) -> Result<Attempt, SolveError> {
    let answer = runner.run(ProgramKind::Main, program, precision, budget)?;
    Ok(Attempt::of(problem, answer, units))
}
