//! The exact solver: the grasp problem as a second-order cone program solved by Clarabel,
//! which certifies the optimum or proves infeasibility.
//!
//! Clarabel solves `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`. Our `x` is the
//! stacked local contact forces `r` (eq. 7) in scaled units: forces are divided by a
//! force scale and moments by a length scale, so that the program is well conditioned
//! whatever units the client uses. The cones, in order:
//! - a zero cone of 6 rows for the equilibrium `G r = w` (eq. 1);
//! - a nonnegative cone for the joint-torque limits `tau_min <= J^T f <= tau_max` (eq. 2)
//!   and, for the pyramid model, the pyramid's faces;
//! - one 3-dimensional second-order cone per contact for the friction law (eq. 4):
//!   `(r_n, r_t1/mu_1, r_t2/mu_2)` in the Lorentz cone. The orthotropic cone is the
//!   isotropic one with the tangential rows scaled, as eq. 4 is written.
//!
//! When the program is infeasible, a second program finds the closest grasp: the least
//! unbalanced wrench `||G r - w||` over forces inside the cones and torque limits.
//!
//! This file is the solve: tight then standard tolerances, the residual checks, the
//! closest grasp and what an unsolved program means. `program` writes the programs,
//! `clarabel` runs them.

mod clarabel;
mod program;

use std::time::Instant;

use nalgebra::Vector3;

use self::clarabel::{Answer, Precision, run};
pub use self::program::{Cone, ConicProgram};
use self::program::{closest_program, main_program, world_forces};
use crate::check::{saturated, stable_norm};
use crate::error::SolveError;
use crate::method::{FrictionModel, Method, Objective};
use crate::model::Problem;
use crate::scale::{Scales, Units};
use crate::solution::{Closest, ContactForce, Evidence, Solution, Status};

/// A closest residual above this fraction of the wrench scale proves infeasibility
/// beyond numerical noise.
const INFEASIBLE_RELATIVE_RESIDUAL: f64 = 1e-7;

/// Clarabel's primal-dual answer to a [`ConicProgram`]: the evidence of optimality.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    pub program: ConicProgram,
    pub status: String,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    /// The force unit of `x`: world forces are `force_unit` times the scaled ones.
    pub force_unit: f64,
    /// Clarabel's own solve time, in seconds (for measuring our overhead around it).
    pub solver_seconds: f64,
}

/// Solves `problem` exactly for `objective` under `friction_model`.
pub fn solve(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> Result<Solution, SolveError> {
    solve_certified(problem, objective, friction_model).map(|(solution, _)| solution)
}

/// As [`solve`], also returning the primal-dual certificate of the main program.
pub fn solve_certified(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> Result<(Solution, Certificate), SolveError> {
    let started = Instant::now();
    let units = Units::overflow_safe(problem);
    let program = main_program(problem, objective, friction_model, units);
    let mut chosen = attempt(problem, &program, units, Precision::Tight)?;
    if !chosen.accepted() {
        // Clarabel sometimes stalls short of the tight tolerances and hands back a
        // reduced-accuracy iterate; a second solve at its standard tolerances then
        // usually lands on an answer that passes our checks.
        let retry = attempt(problem, &program, units, Precision::Standard)?;
        if retry.accepted() {
            chosen = retry;
        }
    }
    let accepted = chosen.accepted();
    let Attempt { answer, evidence } = chosen;
    let mut solution = Solution {
        status: Status::Optimal,
        method: Method::Exact,
        objective,
        encoding: None,
        contacts: evidence.contacts,
        norm: evidence.norm,
        normal_norm: evidence.normal_norm,
        residuals: evidence.residuals,
        feasible: evidence.feasible,
        iterations: Some(answer.iterations),
        generations: None,
        evaluations: None,
        elapsed_us: 0,
        closest: None,
        optimum: None,
        detail: None,
    };
    let solver_status = format!("{:?}", answer.status);
    if !accepted {
        let closest = closest_grasp(problem, friction_model, units)?;
        classify_unsolved(&mut solution, problem, &solver_status, closest);
    }
    solution.elapsed_us = elapsed_us(started);
    let certificate = Certificate {
        program,
        status: solver_status,
        x: answer.x,
        s: answer.s,
        z: answer.z,
        force_unit: units.force,
        solver_seconds: answer.solver_seconds,
    };
    Ok((solution, certificate))
}

/// An interior-point answer can end a hair outside a cone (about 1e-10 of the force
/// scale). Raising each such normal force by its cone excess puts it on the cone, at the
/// price of an equilibrium error of the same hair; the caller keeps the result only if
/// every residual is then within tolerance.
fn push_into_cones(problem: &Problem, forces: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(contact, force)| {
            force + contact.normal() * crate::check::cone_excess(contact, force)
        })
        .collect()
}

/// Whether all-zero forces are a valid grasp: a zero load, and joint limits that allow
/// zero torque.
fn zero_force_is_optimal(problem: &Problem) -> bool {
    let no_load = problem.load().balancing_wrench().iter().all(|&w| w == 0.0);
    let limits_allow_zero = problem
        .contacts()
        .iter()
        .filter_map(|c| c.joints())
        .all(|joints| {
            joints.torque_min().iter().all(|&min| min <= 0.0)
                && joints.torque_max().iter().all(|&max| max >= 0.0)
        });
    no_load && limits_allow_zero
}

/// One solve of the main program: Clarabel's answer and the evidence of its (possibly
/// cone-polished) forces.
struct Attempt {
    answer: Answer,
    evidence: Evidence,
}

impl Attempt {
    /// Clarabel called it solved and its forces pass our residual checks.
    fn accepted(&self) -> bool {
        self.answer.is_solved() && self.evidence.feasible
    }
}

fn attempt(
    problem: &Problem,
    program: &ConicProgram,
    units: Units,
    precision: Precision,
) -> Result<Attempt, SolveError> {
    let answer = run(program, precision)?;
    let forces = if zero_force_is_optimal(problem) {
        // Nothing to balance and nothing forcing a finger to push: the objective is
        // non-negative and zero forces reach it, exactly. The interior-point answer
        // would be zero only to its tolerance, which no relative check can judge.
        vec![Vector3::zeros(); problem.contacts().len()]
    } else {
        world_forces(problem, &answer.x, units)
    };
    let mut evidence = Evidence::of(problem, &forces);
    if answer.is_solved() && !evidence.feasible {
        let polished = push_into_cones(problem, &forces);
        let polished_evidence = Evidence::of(problem, &polished);
        if polished_evidence.feasible {
            evidence = polished_evidence;
        }
    }
    Ok(Attempt { answer, evidence })
}

/// Decides what an unsolved (or solved but unverified) main program means, given the
/// closest grasp: a residual clearly above noise proves infeasibility; otherwise the
/// conic solver merely failed to certify, which is reported as `inaccurate`.
fn classify_unsolved(
    solution: &mut Solution,
    problem: &Problem,
    solver_status: &str,
    closest: Option<Closest>,
) {
    let Some(closest) = closest else {
        solution.status = Status::Infeasible;
        solution.contacts.clear();
        solution.feasible = false;
        solution.detail =
            Some("no force inside the friction cones satisfies the joint torque limits".to_owned());
        return;
    };
    let forces: Vec<Vector3<f64>> = closest.contacts.iter().map(ContactForce::world).collect();
    let scales = Scales::of(problem, &forces);
    if closest.residual > INFEASIBLE_RELATIVE_RESIDUAL * scales.wrench {
        let evidence = Evidence::of(problem, &forces);
        solution.status = Status::Infeasible;
        solution.contacts.clear();
        solution.norm = evidence.norm;
        solution.normal_norm = evidence.normal_norm;
        solution.residuals = evidence.residuals;
        solution.feasible = false;
        solution.closest = Some(closest);
        solution.detail = Some(
            "no grasp inside the friction cones and torque limits balances the load; \
             norms and residuals describe the closest grasp"
                .to_owned(),
        );
    } else {
        solution.status = Status::Inaccurate;
        solution.detail = Some(format!(
            "the conic solver ended with status {solver_status} and its answer did not pass \
             the residual checks, yet a grasp within {:.1e} of balance exists",
            closest.residual
        ));
    }
}

/// The least-unbalanced grasp inside the friction model and torque limits, or `None`
/// when the torque limits admit no force inside the friction model at all.
fn closest_grasp(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Units,
) -> Result<Option<Closest>, SolveError> {
    let program = closest_program(problem, friction_model, units);
    let answer = run(&program, Precision::Tight)?;
    if !answer.is_solved() {
        return Ok(None);
    }
    let forces = world_forces(problem, &answer.x, units);
    let produced = crate::grasp::wrench_of(problem, &forces);
    let wanted = problem.load().balancing_wrench();
    let mut wrench = [0.0; 6];
    for row in 0..6 {
        wrench[row] = saturated(produced[row] - wanted[row]);
    }
    let residual = saturated(stable_norm(wrench.iter().copied()));
    Ok(Some(Closest {
        residual,
        wrench,
        contacts: ContactForce::from_world(problem, &forces),
    }))
}

fn elapsed_us(started: Instant) -> u64 {
    u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX)
}
