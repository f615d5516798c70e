//! The answer of a run: the final repair of its best strings (see [`super::repair`]),
//! their evidence, the certified optimum with the relative gap (from the exact solver,
//! with the true cone), and the detail texts that explain anything unusual.

use std::time::{Duration, Instant};

use super::affine::Score;
use super::interrupt::Interrupt;
use super::repair;
use super::run::{Reference, Run};
use super::solver::Solver;
use crate::budget::Interrupted;
use crate::error::SolveError;
use crate::exact;
use crate::method::{FrictionModel, Method};
use crate::solution::{Optimum, Solution, Status};

/// A feasible answer this far (relatively) below the certified lower bound is reported
/// as a bug: the residual tolerance lets forces a hair outside the feasible set pass,
/// whose norm may be lower by about that much.
const BELOW_BOUND_TOLERANCE: f64 = 1e-7;

/// How many of the best strings the final repair tries to move the answer towards.
const REPAIR_CANDIDATES: usize = 8;
/// How long the final repair of a run stopped by its time limit may take: the answer is
/// due at the limit, and the repair's 60 evaluations a candidate cost a second at 256
/// contacts. What it reaches by then is feasible (the repair never leaves the feasible
/// set), only less polished.
const TIME_LIMITED_REPAIR: Duration = Duration::from_millis(2);

impl Run {
    /// The answer as it stands, reported with `status`: the repaired best string with
    /// its residuals, and the certified optimum with the relative gap. If the exact
    /// solver proves the problem infeasible, the answer is `infeasible` with the exact
    /// solver's closest grasp, whatever the EP found. `elapsed_us` is the EP's own time,
    /// the exact reference solve excluded.
    pub fn answer(&self, status: Status) -> Result<Solution, SolveError> {
        let solver = &self.solver;
        let core = &solver.core;
        let (string, repaired) = repaired(solver, status);
        let elapsed_us = u64::try_from(self.started.elapsed().as_micros()).unwrap_or(u64::MAX);
        let reference = self.reference()?;
        if let Ok(proof) = &reference
            && proof.status == Status::Infeasible
        {
            return Ok(Solution {
                method: Method::Ep,
                encoding: Some(core.settings.encoding),
                iterations: None,
                stage: None,
                generations: Some(core.generation),
                evaluations: Some(core.evaluations),
                elapsed_us,
                detail: Some(format!(
                    "no grasp inside the friction cones and torque limits balances the load \
                     (proved by the exact solver); the EP's best string left a relative \
                     violation of {:.3e}. Norms and residuals describe the closest grasp.",
                    repaired.violation
                )),
                ..proof.clone()
            });
        }
        let evidence = core.evidence(&string);
        let mut solution = Solution {
            status,
            method: Method::Ep,
            objective: core.objective,
            encoding: Some(core.settings.encoding),
            contacts: evidence.contacts,
            norm: evidence.norm,
            normal_norm: evidence.normal_norm,
            residuals: evidence.residuals,
            feasible: evidence.feasible,
            iterations: None,
            stage: None,
            generations: Some(core.generation),
            evaluations: Some(core.evaluations),
            elapsed_us,
            closest: None,
            optimum: None,
            lower_bound: None,
            detail: None,
            limits_applied: Vec::new(),
        };
        let reference = match reference {
            Ok(reference) => reference,
            Err(reason) => {
                solution.detail = Some(format!(
                    "no certified optimum to compare with: the exact reference solve was \
                     stopped before it finished ({reason})"
                ));
                return Ok(solution);
            }
        };
        if reference.status == Status::Optimal {
            let optimum = reference.objective_norm();
            let lower_bound = reference.lower_bound.unwrap_or(0.0);
            let norm = solution.objective_norm();
            let gap = relative_gap(norm, optimum);
            solution.optimum = Some(Optimum {
                of: core.objective.into(),
                norm: optimum,
                lower_bound,
                gap,
            });
            if solution.feasible && norm < lower_bound * (1.0 - BELOW_BOUND_TOLERANCE) {
                // Weak duality makes this impossible for exactly feasible forces: either
                // the feasibility tolerance admitted forces the bound does not cover or
                // something is wrong. Reported, never passed off as a better optimum.
                solution.detail = Some(format!(
                    "bug: these forces pass the residual checks yet their norm {norm:.6e} is \
                     below the certified lower bound {lower_bound:.6e}; please report it"
                ));
            }
            if !solution.feasible {
                solution.detail = Some(if gap < 0.0 {
                    "the forces violate the constraints shown in the residuals; that is the \
                     only reason their norm is below the certified optimum"
                        .to_owned()
                } else {
                    "no string passed the feasibility test; the forces are the best string's \
                     and violate the constraints shown in the residuals"
                        .to_owned()
                });
            }
        } else {
            solution.detail = Some(match reference.lower_bound {
                Some(bound) => format!(
                    "no certified optimum to compare with: the exact solver ended {:?}, with \
                     the optimum between its certified lower bound {bound:.6e} and {:.6e}",
                    reference.status,
                    reference.objective_norm()
                ),
                None => format!(
                    "no certified optimum to compare with: the exact solver ended {:?}",
                    reference.status
                ),
            });
        }
        if evidence.substituted {
            // Said first: no other remark describes forces the EP did not produce.
            solution.detail = Some(
                "the EP's forces overflowed f64 on this input; zero forces stand in for them, \
                 and the norms and residuals describe those"
                    .to_owned(),
            );
        }
        Ok(solution)
    }

    /// The exact solver's answer for the current load, with the true cone whatever the
    /// request's friction model (the EP always works with the cone); solved here, with no
    /// limit, only for a run stepped by hand ([`Run::drive`] solves it within its limits).
    /// `Ok(Err(reason))` when the limits stopped that solve.
    fn reference(&self) -> Result<Result<Solution, Interrupted>, SolveError> {
        let mut reference = self.reference.borrow_mut();
        let solver = &self.solver;
        let reference = reference.get_or_insert_with(|| {
            Reference::of(
                exact::solve(
                    solver.problem(),
                    &exact::ExactOptions::new(solver.objective(), FrictionModel::Cone),
                )
                .map(|(solution, _)| solution),
            )
        });
        match reference {
            Reference::Solved(solution) => Ok(Ok((**solution).clone())),
            Reference::Stopped(reason) => Ok(Err(*reason)),
            Reference::Failed(message) => Err(SolveError::Solver(message.clone())),
        }
    }
}

/// The final repair (see [`repair`]): from the best feasible string towards the
/// population's better strings (for the dual strategy, their corrected forces). Without
/// any feasible string, the best string as it is (the residuals then show how far it is
/// from feasible; for the dual strategy only its first corrected string is computed).
/// A cancelled run answers at once: its best feasible string as it stands, unrepaired
/// (the repair costs up to 60 evaluations per candidate, a second at 256 contacts).
fn repaired(solver: &Solver, status: Status) -> (Vec<f64>, Score) {
    let core = &solver.core;
    let mut evaluator = core.evaluator.clone();
    let dimension = core.evaluator.dimension();
    let count = if !core.feasible.seen {
        1
    } else if status == Status::Cancelled {
        0
    } else {
        REPAIR_CANDIDATES
    };
    let corrected = solver.strategy.repair_candidates(core, count);
    if !core.feasible.seen {
        if let Some(best) = corrected.as_ref().and_then(|strings| strings.first()) {
            let score = evaluator.evaluate(best);
            return (best.clone(), score);
        }
        let best = core.population.string(0).to_vec();
        let score = *core.population.score(0);
        return (best, score);
    }
    let mut buffer = vec![0.0; dimension];
    let mut best = vec![0.0; dimension];
    let deadline = (status == Status::TimeLimit).then(|| Instant::now() + TIME_LIMITED_REPAIR);
    let interrupt = Interrupt::new(deadline, None);
    let score = match &corrected {
        Some(strings) => repair::repair(
            &interrupt,
            &mut evaluator,
            &core.feasible.string,
            core.feasible.score,
            strings.iter().map(|string| &string[..]),
            &mut buffer,
            &mut best,
        ),
        None => {
            let candidates =
                (0..core.population.len().min(count)).map(|index| core.population.string(index));
            repair::repair(
                &interrupt,
                &mut evaluator,
                &core.feasible.string,
                core.feasible.score,
                candidates,
                &mut buffer,
                &mut best,
            )
        }
    };
    (best, score)
}

/// `(norm - optimum) / optimum`; for a zero optimum (a zero load) 0 when the norm is zero
/// too, else the norm over the smallest positive f64: unboundedly worse, yet finite JSON.
fn relative_gap(norm: f64, optimum: f64) -> f64 {
    if optimum > 0.0 {
        (norm - optimum) / optimum
    } else if norm == 0.0 {
        0.0
    } else {
        norm / f64::MIN_POSITIVE
    }
}
