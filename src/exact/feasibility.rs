//! Whether a grasp holds its load at all, without the optimum: the oracle a search over
//! a load's multiple or a friction factor asks at every step, and the two limits of a
//! friction-factor search (no friction at all, and unlimited friction: the half-space
//! `r_n >= 0`). Held is shown by forces the library's residual checks pass; not held by
//! a Farkas certificate [`crate::certify::infeasibility_under`] accepts, to the exact
//! solver's standard ([`INFEASIBILITY_FORCE_BOUND`]). Cheaper than
//! [`super::solve::solve`]: no lower bound on the optimum, and no second solve in units
//! of a small optimum.

use clarabel::solver::SolverStatus;
use nalgebra::Vector3;

use super::checked::checked_loads;
use super::clarabel::{Precision, ProgramKind, Runner};
use super::multipliers::multipliers_of;
use super::program::{closest_program, main_program, torsions, world_forces};
use super::standards::INFEASIBILITY_FORCE_BOUND;
use crate::budget::Budget;
use crate::certify::{Infeasibility, Multipliers, Scaled, infeasibility_under};
use crate::check::{FEASIBILITY_TOLERANCE, Residuals, Scales};
use crate::error::SolveError;
use crate::method::{ContactLaw, Objective};
use crate::model::Problem;
use crate::scale::Frame;
use crate::solution::Evidence;

/// What the feasibility oracle found.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Verdict {
    /// Forces in the law's set hold the load (world forces, checked): for a friction
    /// model and without friction, forces that pass every residual check of the problem
    /// (without friction they lie along the normals, so they pass for any friction);
    /// with unlimited friction, pushing forces that pass the equilibrium and torque
    /// checks.
    Held(Vec<Vector3<f64>>),
    /// No forces in the law's set hold the load: a checked certificate, and the
    /// multipliers it was checked from (in the problem's frame).
    NotHeld(Infeasibility, Multipliers),
    /// Neither could be verified.
    Unknown,
}

/// Whether forces in `law`'s set hold `problem`'s load within its torque limits.
pub(crate) fn verdict(
    runner: &mut dyn Runner,
    problem: &Problem,
    law: ContactLaw,
    budget: &Budget,
) -> Result<Verdict, SolveError> {
    if problem.load().is_zero() && problem.limits_allow_zero_force() {
        // Zero forces hold a zero load under every law, exactly.
        return Ok(Verdict::Held(vec![
            Vector3::zeros();
            problem.contacts().len()
        ]));
    }
    let (main, closest) = match law {
        ContactLaw::Friction(_) => (ProgramKind::Main, ProgramKind::Closest),
        ContactLaw::Frictionless | ContactLaw::Unlimited => {
            (ProgramKind::Limit, ProgramKind::LimitClosest)
        }
    };
    let units = Frame::of(problem);
    let scaled = Scaled::of(problem);
    let proof = |z: &[f64]| {
        let multipliers = multipliers_of(z, scaled.torque_row_count(), 1.0);
        infeasibility_under(&scaled, law, &multipliers)
            .filter(|proof| proof.force_bound >= INFEASIBILITY_FORCE_BOUND * units.force)
            .map(|proof| Verdict::NotHeld(proof, multipliers))
    };
    let program = main_program(problem, Objective::Total, law, units);
    for precision in [Precision::Tight, Precision::Standard] {
        let answer = runner.run(main, &program, precision, budget)?;
        if answer.is_solved()
            && let Some(forces) = held(problem, law, &answer.x, units)
        {
            return Ok(Verdict::Held(forces));
        }
        if matches!(
            answer.status,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
        ) {
            // Clarabel's own certificate (`A^T z = 0`, `b . z < 0`, `z` in the dual
            // cones) is a Farkas direction on the equilibrium and torque rows; near the
            // boundary of the held loads it often proves what the closest grasp's dual
            // cannot (whose regularisation leaks in proportion to its forces, which grow
            // without bound when the least residual is approached only at infinity).
            if let Some(not_held) = proof(&answer.z) {
                return Ok(not_held);
            }
        }
    }
    let program = closest_program(problem, law, units);
    for precision in [Precision::Tight, Precision::Standard] {
        let answer = runner.run(closest, &program, precision, budget)?;
        if let Some(not_held) = proof(&answer.z) {
            return Ok(not_held);
        }
    }
    Ok(Verdict::Unknown)
}

/// The program's forces, if they pass the checks `law` calls for.
fn held(problem: &Problem, law: ContactLaw, x: &[f64], units: Frame) -> Option<Vec<Vector3<f64>>> {
    let mut local = x.to_vec();
    for contact in 0..problem.contacts().len() {
        match law {
            ContactLaw::Friction(_) => {}
            // An interior-point answer may end a hair below zero, or (without friction)
            // a hair off the normal; the checks judge what putting it back costs the
            // equilibrium.
            ContactLaw::Unlimited => local[3 * contact] = local[3 * contact].max(0.0),
            ContactLaw::Frictionless => {
                local[3 * contact] = local[3 * contact].max(0.0);
                local[3 * contact + 1] = 0.0;
                local[3 * contact + 2] = 0.0;
            }
        }
    }
    let forces = world_forces(problem, &local, units);
    // A soft finger's torsion holds part of the load (none without friction: its rows
    // keep it 0). `Held` reports the forces; the torsions are checked here.
    let torsions = torsions(problem, &local, units);
    match law {
        ContactLaw::Friction(_) => {
            let ((forces, _, _), passed) = checked_loads(problem, forces, torsions);
            passed.then_some(forces)
        }
        ContactLaw::Frictionless => Evidence::of(problem, &forces).feasible.then_some(forces),
        ContactLaw::Unlimited => {
            let residuals = Residuals::with_torsion(problem, &forces, &torsions);
            let scales = Scales::of(problem);
            let verified = crate::check::all_finite(&forces)
                && residuals.equilibrium <= FEASIBILITY_TOLERANCE * scales.wrench
                && residuals.torque <= FEASIBILITY_TOLERANCE * scales.torque;
            verified.then_some(forces)
        }
    }
}
