//! When no optimum was accepted: the closest grasp (the least unbalanced wrench over
//! forces inside the laws), the Farkas certificate of infeasibility, and what the answer
//! then says.

use nalgebra::Vector3;

use super::clarabel::{Answer, Precision, ProgramKind, Runner};
use super::multipliers::multipliers_with_limits;
use super::program::{self, closest_program, world_forces};
use super::standards::INFEASIBILITY_FORCE_BOUND;
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{ContactLaw, FrictionModel};
use crate::model::Problem;
use crate::numeric::{saturated, stable_norm};
use crate::scale::Frame;
use crate::solution::{Closest, ContactForce, Evidence, Solution, Status};

/// Decides what an unsolved (or solved but unverified) main program means, given the
/// closest-grasp program's outcome: `infeasible` only with a Farkas certificate that
/// [`crate::certify::infeasibility`] accepts for forces up to
/// [`INFEASIBILITY_FORCE_BOUND`] times the force scale; otherwise the conic solver merely
/// failed to certify anything, which is reported as `inaccurate`.
pub(super) fn classify_unsolved(
    solution: &mut Solution,
    problem: &Problem,
    solver_status: &str,
    outcome: ClosestOutcome,
    force_scale: f64,
) {
    let Some(proof) = outcome.proved(force_scale) else {
        solution.status = Status::Inaccurate;
        solution.detail = Some(match &outcome.closest {
            Some(closest) => format!(
                "the conic solver ended with status {solver_status}; its answer did not pass \
                 the residual checks, and no certificate of infeasibility could be verified \
                 (the closest grasp found leaves an unbalanced wrench of {:.1e})",
                closest.residual
            ),
            None => format!(
                "the conic solver ended with status {solver_status}; its answer did not pass \
                 the residual checks, and no certificate of infeasibility could be verified"
            ),
        });
        return;
    };
    solution.status = Status::Infeasible;
    solution.contacts.clear();
    solution.feasible = false;
    let bound = if proof.force_bound.is_finite() {
        format!(
            "no grasp with contact forces up to {:.3e} balances it",
            proof.force_bound
        )
    } else {
        "no grasp of any size balances it".to_owned()
    };
    match outcome.closest {
        Some(mut closest) => {
            let forces: Vec<Vector3<f64>> =
                closest.contacts.iter().map(ContactForce::world).collect();
            let torsions: Vec<f64> = closest
                .contacts
                .iter()
                .map(|contact| contact.torsion.unwrap_or(0.0))
                .collect();
            let evidence = Evidence::with_torsion(problem, &forces, &torsions);
            solution.norm = evidence.norm;
            solution.normal_norm = evidence.normal_norm;
            solution.residuals = evidence.residuals;
            // `feasible` keeps its definition (every residual within tolerance) whatever
            // the status: a load within tolerance of one the grasp holds is `feasible`
            // beside the proof that the grasp does not hold it exactly.
            solution.feasible = evidence.feasible;
            closest.certificate = Some(proof.into());
            solution.closest = Some(closest);
            solution.detail = Some(infeasible_detail(&bound, evidence.feasible));
        }
        None => {
            solution.detail = Some(format!(
                "no force inside the friction cones satisfies the joint torque limits (a \
                 Farkas certificate, checked: {bound})"
            ));
        }
    }
}

/// The `detail` of an `infeasible` answer with a closest grasp, `bound` what its checked
/// Farkas certificate rules out; `within_tolerance` when the closest grasp's residuals
/// are within the tolerance that defines `feasible` (then the answer is `feasible`).
fn infeasible_detail(bound: &str, within_tolerance: bool) -> String {
    let mut detail = format!(
        "no grasp inside the friction cones and torque limits balances the load (a Farkas \
         certificate, checked: {bound}); norms and residuals describe the closest grasp"
    );
    if within_tolerance {
        detail.push_str(
            "; its residuals are within the feasibility tolerance: the load is within \
             tolerance of one the grasp holds",
        );
    }
    detail
}

/// Clarabel's certificate of a main program it found primal infeasible (`A^T z = 0`,
/// `b . z < 0`, `z` in the dual cones), read as a Farkas direction on the equilibrium and
/// torque rows and checked by [`crate::certify::infeasibility`]; `None` for any other
/// status or a certificate that proves nothing.
pub(super) fn main_program_certificate(
    answer: &Answer,
    scaled: &crate::certify::Scaled,
    friction_model: FrictionModel,
) -> Option<crate::certify::Infeasibility> {
    use ::clarabel::solver::SolverStatus;
    if !matches!(
        answer.status,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
    ) {
        return None;
    }
    let multipliers = multipliers_with_limits(&answer.z, scaled, 1.0);
    crate::certify::infeasibility(scaled, friction_model, &multipliers)
}

/// What the closest-grasp program found, and what its dual proves.
pub(super) struct ClosestOutcome {
    pub(super) closest: Option<Closest>,
    pub(super) proof: Option<crate::certify::Infeasibility>,
}

impl ClosestOutcome {
    /// The proof, if it rules out enough to claim `infeasible`: every grasp with forces
    /// up to [`INFEASIBILITY_FORCE_BOUND`] times the force scale.
    pub(super) fn proved(&self, force_scale: f64) -> Option<crate::certify::Infeasibility> {
        self.proof
            .filter(|proof| proof.force_bound >= INFEASIBILITY_FORCE_BOUND * force_scale)
    }
}

/// The least-unbalanced grasp inside the friction model and torque limits (`None` when
/// the program has no solution: the torque limits may admit no force inside the friction
/// model at all), with the infeasibility its dual proves, at Clarabel's tight
/// tolerances and, failing a proof, at its standard ones.
pub(super) fn closest_grasp(
    runner: &mut dyn Runner,
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
    scaled: &crate::certify::Scaled,
    budget: &Budget,
) -> Result<ClosestOutcome, SolveError> {
    let program = closest_program(problem, ContactLaw::Friction(friction_model), units);
    let mut best: Option<ClosestOutcome> = None;
    for precision in [Precision::Tight, Precision::Standard] {
        let answer = runner.run(ProgramKind::Closest, &program, precision, budget)?;
        let multipliers = multipliers_with_limits(&answer.z, scaled, 1.0);
        let proof = crate::certify::infeasibility(scaled, friction_model, &multipliers);
        let closest = answer.is_solved().then(|| {
            let forces = world_forces(problem, &answer.x, units);
            let torsions = program::torsions(problem, &answer.x, units);
            // In the grasp's frame, as the residuals are: force, and moment about the
            // centre (over the length for the norm; in world units in `wrench`).
            let unbalanced = crate::check::unbalanced_wrench_with(problem, &forces, &torsions);
            let mut wrench = [0.0; 6];
            for row in 0..6 {
                let length = if row < 3 { 1.0 } else { units.length };
                wrench[row] = saturated(unbalanced[row] * length);
            }
            Closest {
                residual: saturated(stable_norm(unbalanced.iter().copied())),
                wrench,
                about: [units.centre.x, units.centre.y, units.centre.z],
                contacts: ContactForce::from_world_with_torsion(problem, &forces, &torsions),
                certificate: None,
            }
        });
        let found = ClosestOutcome { closest, proof };
        let bound = |outcome: &ClosestOutcome| outcome.proof.map_or(0.0, |proof| proof.force_bound);
        let proved = found.proved(units.force).is_some();
        // The standard tolerances may prove less than the tight ones did: keep the
        // stronger proof (or, with none, the tight solve's closest grasp).
        if best.as_ref().is_none_or(|kept| bound(&found) > bound(kept)) {
            best = Some(found);
        }
        if proved {
            break;
        }
    }
    best.ok_or_else(|| SolveError::Solver("the closest-grasp program was never run".to_owned()))
}
