//! The one dispatch on the method: solves a validated request with the method it asks
//! for, an EP run steered by an optional observer (the CLI's progress lines, the
//! service's stop when its client goes). The service's jobs drive their own
//! [`ep::Run`], which they park and resume.

use crate::ep::{Observer, Run};
use crate::error::SolveError;
use crate::exact;
use crate::request::{MethodConfig, Request};
use crate::solution::Solution;

/// Solves a validated request with its method, to completion.
pub fn solve(request: &Request) -> Result<Solution, SolveError> {
    solve_observed(request, &mut ())
}

/// Solves a validated request with its method; an EP run shows every generation to
/// `observer`, which may stop it (the answer is then `cancelled`). The exact solver
/// has no generations: it obeys the request's time limit and the observer's cancel
/// signal, and a solve they stop is [`SolveError::Stopped`] (nothing was certified).
pub fn solve_observed(
    request: &Request,
    observer: &mut dyn Observer,
) -> Result<Solution, SolveError> {
    let config = &request.solver;
    match &config.method {
        MethodConfig::Exact(settings) => exact::solve(
            &request.problem,
            &exact::ExactOptions::new(config.objective, config.friction_model)
                .within(&settings.budget(observer.cancel_signal())),
        )
        .map(|(solution, _)| solution),
        MethodConfig::Ep(settings) => {
            Run::start(&request.problem, config.objective, settings, &*observer).solve(observer)
        }
    }
}
