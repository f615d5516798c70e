//! One program run alone, outside a certified solve: the main program as the solve
//! writes it, and Clarabel's or the Newton steps' answer to it (for the benchmarks and
//! the tests that compare solvers on a program).

use super::clarabel::{self, Precision};
use super::multipliers::multipliers_of;
use super::polish;
use super::program::{ConicProgram, main_program};
use super::structured::ProgramAnswer;
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{ContactLaw, FrictionModel, Objective};
use crate::model::Problem;
use crate::scale::Frame;

/// The main conic program of `problem` in its frame's units, as the exact solve writes
/// it (for benchmarks and tests that run a solver on the program alone).
pub fn main_program_of(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> ConicProgram {
    main_program(
        problem,
        objective,
        ContactLaw::Friction(friction_model),
        Frame::of(problem),
    )
}

/// Clarabel's answer to `program` at the tight tolerances, cold: the reference the
/// structured solver is measured against.
pub fn clarabel_program(program: &ConicProgram) -> Result<ProgramAnswer, SolveError> {
    let answer = clarabel::run(program, Precision::Tight, &Budget::UNLIMITED)?;
    Ok(ProgramAnswer {
        status: format!("{:?}", answer.status),
        x: answer.x,
        s: answer.s,
        z: answer.z,
        iterations: u32::try_from(answer.iterations).unwrap_or(u32::MAX),
    })
}

/// The Newton steps on the dual alone on `problem`'s main program under `total` with
/// cones (as [`main_program_of`] writes it, in the problem's frame): from the program
/// answer `start`'s multipliers (another load's optimum on the same grasp), or from the
/// least-norm multipliers without one. Their point in the program's terms (`Solved`, the
/// steps as `iterations`), or `None` when they do not reach the optimum. Nothing checks
/// it: the benchmarks' "program alone" figure, beside the interior-point solver's.
pub fn newton_program(
    problem: &Problem,
    program: &ConicProgram,
    start: Option<&ProgramAnswer>,
) -> Option<ProgramAnswer> {
    let scaled = crate::certify::Scaled::of(problem);
    let start = start.map(|answer| multipliers_of(&answer.z, scaled.torque_row_count(), 1.0));
    let polished = polish::polish_from(
        problem,
        program,
        start.as_ref(),
        &scaled,
        &Budget::UNLIMITED,
    )
    .ok()??;
    Some(ProgramAnswer {
        status: "Solved".to_owned(),
        x: polished.x,
        s: polished.s,
        z: polished.z,
        iterations: u32::try_from(polished.steps).unwrap_or(u32::MAX),
    })
}
