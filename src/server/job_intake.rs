//! A job's request through the door, and a new load's certified answer: the same steps
//! for `POST /v1/jobs` and `PUT .../load` as for a job restored from the store, which
//! admits the body it kept under the limits it kept, and solves its loads again, so
//! that it runs exactly the run the handlers started.

use serde::Deserialize;

use crate::error::{InputError, SolveError};
use crate::exact;
use crate::intake::{Admitted, Door, Limits, intake};
use crate::model::{Load, LoadInput, Problem, ProblemInput};
use crate::request::{Method, Request, SolverConfig, SolverInput};
use crate::solution::Solution;

use super::body::parse_json;
use super::error::ApiError;

/// The body of `POST /v1/jobs`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JobInput {
    #[serde(deserialize_with = "crate::parse::object")]
    problem: ProblemInput,
    #[serde(default, deserialize_with = "crate::parse::object")]
    solver: SolverInput,
    /// Keep the job alive after convergence, parked, for new loads.
    #[serde(default)]
    online: bool,
}

/// A job's request as admitted.
pub struct AdmittedJob {
    pub problem: Problem,
    /// The problem as sent, for the view.
    pub input: ProblemInput,
    pub config: SolverConfig,
    pub online: bool,
    /// Its run's estimated bytes.
    pub run_bytes: u64,
}

impl AdmittedJob {
    /// The seed its EP runs with (the request's, or the default the server chose).
    pub fn seed(&self) -> u64 {
        self.config.ep().map_or(0, |settings| settings.seed)
    }
}

/// Admits the body of `POST /v1/jobs` under `limits`; `seed` (a restored job's) stands
/// for the one the request left unset.
pub fn admit_job(limits: &Limits, body: &[u8], seed: Option<u64>) -> Result<AdmittedJob, ApiError> {
    let input: JobInput = parse_json(body)?;
    if input.solver.method == Some(Method::Exact) {
        return Err(InputError::new(
            "solver.method",
            "a job runs the EP; send exact solves to /v1/solve",
        )
        .into());
    }
    // A job runs the EP whatever the block leaves unset.
    let solver = SolverInput {
        method: Some(Method::Ep),
        seed: input.solver.seed.or(seed),
        ..input.solver.clone()
    };
    let admitted = intake(limits, Door::Job, &solver, &input.problem)?;
    let run_bytes = admitted.run_bytes();
    let Admitted {
        request: Request {
            problem,
            solver: config,
        },
        ..
    } = admitted;
    Ok(AdmittedJob {
        problem,
        input: input.problem,
        config,
        online: input.online,
        run_bytes,
    })
}

/// Reads the body of `PUT .../load`.
pub fn parse_load(body: &[u8]) -> Result<Load, ApiError> {
    let input: LoadInput = parse_json(body)?;
    Ok(Load::from_input(&input, "")?)
}

/// A new load's certified optimum, under the job's objective and friction model, and
/// the same answer as the EP's reference when it is one (the EP works with the cone:
/// under it the answer is not solved again, and an infeasible one parks the job at once).
pub fn load_optimum(
    problem: &Problem,
    config: &SolverConfig,
    load: Load,
) -> Result<(Solution, Option<Solution>), SolveError> {
    let problem = problem.with_load(load);
    let (objective, friction_model) = (config.objective, config.friction_model);
    let optimum = exact::solve(
        &problem,
        &exact::ExactOptions::new(objective, friction_model),
    )
    .map(|(solution, _)| solution)?;
    let reference = (friction_model == crate::method::FrictionModel::Cone).then(|| optimum.clone());
    Ok((optimum, reference))
}
