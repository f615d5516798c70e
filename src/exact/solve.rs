//! The one entry point of the exact solver ([`solve`]): the structured path, with
//! Clarabel when our checks do not certify its answer, or Clarabel alone.

use super::certificate::{Certificate, ConicSolver};
use super::clarabel::Cold;
use super::fallback::{count_fallback, not_certified_as_clarabel, say_solved_by_clarabel};
use super::options::ExactOptions;
use super::stages::certified_with;
use super::structured;
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{FrictionModel, Objective};
use crate::model::Problem;
use crate::solution::{Solution, Status};

/// The one entry point of the exact solver: solves `problem` as `options` ask, and
/// returns the answer with the primal-dual certificate of its main program.
///
/// No claim is made that [`crate::certify`] did not check: `optimal` needs forces that
/// pass the residual checks and a lower bound from the dual within [`OPTIMALITY_GAP`](super::standards::OPTIMALITY_GAP) of
/// their norm; `infeasible` needs a Farkas certificate that holds for every grasp with
/// forces up to [`INFEASIBILITY_FORCE_BOUND`](super::standards::INFEASIBILITY_FORCE_BOUND) times the force scale. A claim that does
/// not verify at Clarabel's tight tolerances is tried again at its standard ones, and
/// otherwise the answer is `inaccurate`, with what was verified.
pub fn solve(
    problem: &Problem,
    options: &ExactOptions<'_>,
) -> Result<(Solution, Certificate), SolveError> {
    let unlimited = Budget::UNLIMITED;
    let budget = options.budget.unwrap_or(&unlimited);
    let (objective, friction_model) = (options.objective, options.friction_model);
    match options.conic_solver {
        ConicSolver::Clarabel => {
            certified_with(&mut Cold, problem, objective, friction_model, budget)
        }
        ConicSolver::Structured => {
            structured_then_clarabel(problem, objective, friction_model, budget)
        }
    }
}

/// The structured solver's certified solve; when our checks do not certify it (the
/// answer would be `inaccurate`), Clarabel's, with the reason in `detail` and the
/// certificate's notes.
fn structured_then_clarabel(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<(Solution, Certificate), SolveError> {
    let (outcome, notes) = structured::with_workspace(|solver| {
        let mut runner = structured::Structured::new(solver);
        let outcome = certified_with(&mut runner, problem, objective, friction_model, budget);
        (outcome, runner.notes)
    });
    let (solution, mut certificate) = outcome?;
    let Some(reason) = not_certified_as_clarabel(&solution, &certificate) else {
        certificate.solver = ConicSolver::Structured;
        // The runner's notes (programs it handed on) before the solve's own.
        let own = std::mem::replace(&mut certificate.notes, notes);
        certificate.notes.extend(own);
        return Ok((solution, certificate));
    };
    // A note says more than the checks' verdict when a program went to Clarabel.
    let reason = match notes.last() {
        Some(note) if solution.status == Status::Inaccurate => note.clone(),
        _ => reason,
    };
    count_fallback();
    let (mut solution, mut certificate) =
        certified_with(&mut Cold, problem, objective, friction_model, budget)?;
    say_solved_by_clarabel(&mut solution, &reason);
    let mut notes = notes;
    notes.push(format!("whole solve by Clarabel: {reason}"));
    certificate.notes = notes;
    Ok((solution, certificate))
}
