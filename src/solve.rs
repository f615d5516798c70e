//! Dispatch: runs the method a request asks for.

use crate::error::SolveError;
use crate::request::{Method, Request};
use crate::solution::Solution;
use crate::{ep, exact};

/// Solves a validated request with its method, to completion (EP with no observer).
pub fn solve(request: &Request) -> Result<Solution, SolveError> {
    let config = &request.solver;
    match config.method {
        Method::Exact => exact::solve(&request.problem, config.objective, config.friction_model),
        Method::Ep => ep::solve(&request.problem, config),
    }
}
