//! The one door every request comes in by: a request's `solver` block and its problem,
//! as sent, turned into an admitted [`Request`] under a server's [`Limits`]. The caps
//! (population refused above the limit, generations and wall time lowered to it), the
//! fields they lowered (`limits_applied`), the population limit the EP's defaults are
//! sized within, the cost model (bytes a run would hold, `ep::Cost`) and the lane the
//! work belongs to are decided here and nowhere else: a single solve (`/v1/solve`), a
//! job (`/v1/jobs`) and each candidate of a batch (`/v1/batch`, the CLI's `score`) pass
//! through the same two steps, so a candidate obeys exactly what a single solve obeys
//! and gets the same answer for the same seeded request.
//!
//! The two steps: [`SolverIntake::take`] the `solver` block (everything the problem does
//! not decide; a batch takes its block once, at the envelope, and a bad one is the
//! batch's error), then [`SolverIntake::admit`] each problem (what its size decides).
//! [`intake`] is the two for a single request. Plain data in, plain data out: the
//! service adds the HTTP (its `Config` holds these limits, its handlers call this).

use std::time::Duration;

use crate::ep::Cost;
use crate::error::{InputError, SolveError};
use crate::model::{Problem, ProblemInput};
use crate::request::{LimitApplied, MethodConfig, Request, SolverConfig, SolverInput};

/// What one request may ask of a server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest request body accepted (413 beyond).
    pub max_body_bytes: usize,
    pub max_contacts: usize,
    /// Largest EP `population` and `max_population` accepted.
    pub max_population: usize,
    /// EP generations: a request's `max_generations` is capped to this.
    pub max_generations: u64,
    /// Wall time of one solve on `/v1/solve` (and of each batch candidate): its
    /// `time_limit_ms` is capped to this.
    pub solve_time_limit: Duration,
    /// Bytes one EP run may hold (`ep::Cost`); a request estimated above it is refused,
    /// 422 at the field that drives its size.
    pub max_run_bytes: u64,
    /// Wall time of a job's EP run: its `time_limit_ms` is capped to this. The EP counts
    /// its limits from the start and again from each new load, so an online job's life is
    /// bounded by its idle timeout, not by this.
    pub job_time_limit: Duration,
}

pub const DEFAULT_MAX_BODY_BYTES: usize = 1 << 20;
pub const DEFAULT_MAX_POPULATION: usize = 4096;
pub const DEFAULT_MAX_GENERATIONS: u64 = 100_000;
pub const DEFAULT_SOLVE_TIME_LIMIT_MS: u64 = 10_000;
pub const DEFAULT_JOB_TIME_LIMIT_MS: u64 = 600_000;
/// 1 GiB: the 256 x 32 dual run is estimated at about 175 MB (BENCHMARKS.md, "Long
/// strings"), so one such run fits, and a population of thousands on it does not.
pub const DEFAULT_MAX_RUN_BYTES: u64 = 1 << 30;

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            max_contacts: crate::model::MAX_CONTACTS,
            max_population: DEFAULT_MAX_POPULATION,
            max_generations: DEFAULT_MAX_GENERATIONS,
            max_run_bytes: DEFAULT_MAX_RUN_BYTES,
            solve_time_limit: Duration::from_millis(DEFAULT_SOLVE_TIME_LIMIT_MS),
            job_time_limit: Duration::from_millis(DEFAULT_JOB_TIME_LIMIT_MS),
        }
    }
}

/// The door a request comes in by: which wall-time cap is its.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Door {
    /// `/v1/solve`, and each candidate of `/v1/batch`: [`Limits::solve_time_limit`].
    Solve,
    /// `/v1/jobs`: [`Limits::job_time_limit`].
    Job,
}

/// How long admitted work is expected to hold a worker (the service's workers serve
/// short work first; see `server::workers`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lane {
    /// Milliseconds at most: served first.
    Short,
    /// Seconds or minutes: gives its worker back between generations to short work.
    Long,
}

/// An EP generation estimated below this many flops (a few tens of microseconds) makes
/// an EP solve short work: the paper's examples are a few thousand flops a generation,
/// the 48-contact null-space run a couple of million.
pub const SHORT_GENERATION_FLOPS: f64 = 1e5;

/// The lane of an EP solve of this estimated cost.
pub fn lane_of_ep(cost: &Cost) -> Lane {
    if cost.flops_per_generation <= SHORT_GENERATION_FLOPS {
        Lane::Short
    } else {
        Lane::Long
    }
}

/// The JSON path of a request's `solver` block, in every error and `limits_applied`.
const SOLVER_PATH: &str = "solver";

/// A request's `solver` block taken in: capped to the server's limits, validated, and
/// the fields the caps lowered noted; with the limits its problems are admitted under.
#[derive(Debug, Clone)]
pub struct SolverIntake {
    limits: Limits,
    config: SolverConfig,
}

impl SolverIntake {
    /// Takes the `solver` block `asked` (as sent) in by `door`: a population above the
    /// limit is refused (silently shrinking it would change the algorithm), generations
    /// and wall time are lowered to the caps (and take the cap when unset, so no run is
    /// unbounded), then the block is validated and what was lowered is noted.
    pub fn take(
        limits: &Limits,
        door: Door,
        asked: &SolverInput,
    ) -> Result<SolverIntake, InputError> {
        let wall_time = match door {
            Door::Solve => limits.solve_time_limit,
            Door::Job => limits.job_time_limit,
        };
        let capped = limits.cap_solver(asked, wall_time)?;
        let mut config = SolverConfig::from_input(&capped, SOLVER_PATH)?;
        config.note_limits(asked, &capped, SOLVER_PATH);
        Ok(SolverIntake {
            limits: *limits,
            config,
        })
    }

    /// A validated `solver` block under no server's limits (the library and the CLI,
    /// which run on the caller's own machine): nothing capped, the EP's defaults sized as
    /// the library sizes them.
    pub fn unlimited(config: SolverConfig) -> SolverIntake {
        SolverIntake {
            limits: Limits {
                max_body_bytes: usize::MAX,
                max_contacts: crate::model::MAX_CONTACTS,
                max_population: crate::ep::settings::MAX_POPULATION_CEILING,
                max_generations: u64::MAX,
                solve_time_limit: Duration::MAX,
                max_run_bytes: u64::MAX,
                job_time_limit: Duration::MAX,
            },
            config,
        }
    }

    /// The validated settings, before a problem sizes them.
    pub fn config(&self) -> &SolverConfig {
        &self.config
    }

    /// Admits the problem `input` (as sent, at JSON path `path`: `problem`, or
    /// `candidates[3]` in a batch): validated within `max_contacts`, then sized and
    /// costed by [`SolverIntake::admit_problem`].
    pub fn admit(&self, input: &ProblemInput, path: &str) -> Result<Admitted, InputError> {
        let problem = Problem::from_input_at(input, self.limits.max_contacts, path)?;
        self.admit_problem(problem, path)
    }

    /// Admits a validated problem (at JSON path `path`): the EP's defaults sized within
    /// `max_population`, its estimated bytes within `max_run_bytes`, refused otherwise
    /// at the field that drives them (`solver.population`, or the problem's `contacts`).
    pub fn admit_problem(&self, problem: Problem, path: &str) -> Result<Admitted, InputError> {
        let mut config = self.config.clone();
        let cost = self.limits.admit_at(&problem, &mut config, path)?;
        Ok(Admitted {
            request: Request::new(problem, config),
            cost,
        })
    }
}

/// A request through the door: what to solve and how, and what it will cost.
#[derive(Debug, Clone)]
pub struct Admitted {
    /// The problem and its settings, `limits_applied` among them.
    pub request: Request,
    /// An EP run's estimated footprint and generation cost; `None` for the exact solver.
    pub cost: Option<Cost>,
}

impl Admitted {
    /// Which lane the work runs in: an exact solve is short, an EP by its generations'
    /// estimated cost.
    pub fn lane(&self) -> Lane {
        self.cost.as_ref().map_or(Lane::Short, lane_of_ep)
    }

    /// The fields the server lowered to its limits, for the answer to repeat.
    pub fn limits_applied(&self) -> &[LimitApplied] {
        &self.request.solver.limits_applied
    }

    /// The bytes an EP run is estimated to hold (0 for the exact solver).
    pub fn run_bytes(&self) -> u64 {
        self.cost.as_ref().map_or(0, |cost| cost.bytes)
    }
}

/// The door for a single request: its `solver` block taken in by `door`, then its
/// problem (at `problem`) admitted.
pub fn intake(
    limits: &Limits,
    door: Door,
    solver: &SolverInput,
    problem: &ProblemInput,
) -> Result<Admitted, InputError> {
    SolverIntake::take(limits, door, solver)?.admit(problem, "problem")
}

/// An exact solve its `solver.time_limit_ms` stopped, as the error that names the field:
/// nothing was certified, so there is no answer to give, only the limit to raise. Other
/// errors pass through.
pub fn at_time_limit(error: SolveError, config: &SolverConfig) -> SolveError {
    match (&error, &config.method) {
        (
            SolveError::Stopped(crate::budget::Interrupted::Deadline),
            MethodConfig::Exact(settings),
        ) => {
            let limit = settings.time_limit.map_or(0, |limit| limit.as_millis());
            SolveError::Input(InputError::new(
                format!("{SOLVER_PATH}.time_limit_ms"),
                format!(
                    "the exact solve did not finish within {limit} ms (nothing was certified): \
                     allow more time, or send a smaller problem"
                ),
            ))
        }
        _ => error,
    }
}

impl Limits {
    /// Applies the limits that need the parsed problem to a validated EP request: its
    /// defaults sized within `max_population` ([`crate::ep::EpSettings::population_limit`]), and its
    /// estimated bytes ([`Cost`]) within `max_run_bytes`, refused otherwise at the field
    /// that drives them. Returns the estimate (`None` for the exact solver).
    pub fn admit(
        &self,
        problem: &Problem,
        config: &mut SolverConfig,
    ) -> Result<Option<Cost>, InputError> {
        self.admit_at(problem, config, "problem")
    }

    /// [`Limits::admit`] of the problem at JSON path `path` (a batch's `candidates[3]`):
    /// a refusal that the grasp itself drives names its `contacts` there.
    pub fn admit_at(
        &self,
        problem: &Problem,
        config: &mut SolverConfig,
        path: &str,
    ) -> Result<Option<Cost>, InputError> {
        let MethodConfig::Ep(settings) = &mut config.method else {
            return Ok(None);
        };
        settings.population_limit = self.max_population;
        let cost = Cost::of(problem, settings);
        if cost.bytes > self.max_run_bytes {
            let driver = cost.driver(self.max_run_bytes);
            let field = match driver.strip_prefix("problem.") {
                Some(field) => crate::model::join_path(path, field),
                None => driver.to_owned(),
            };
            return Err(InputError::new(
                field,
                format!(
                    "this EP run would hold about {} MiB (population {}, max_population {}, \
                     {} contacts, {} joints); this server allows at most {} MiB per run: \
                     ask for a smaller population or max_population, or a smaller problem",
                    cost.bytes >> 20,
                    cost.population,
                    cost.max_population,
                    problem.contacts().len(),
                    problem.joint_count(),
                    self.max_run_bytes >> 20
                ),
            ));
        }
        Ok(Some(cost))
    }

    /// Applies the server's limits to a request's `solver` block before it is validated:
    /// a population above the limit is refused (silently shrinking it would change the
    /// algorithm), while generations and wall time are capped, and take the cap when
    /// unset so no run is unbounded.
    pub fn cap_solver(
        &self,
        solver: &SolverInput,
        wall_time: Duration,
    ) -> Result<SolverInput, InputError> {
        for (field, value) in [
            ("population", solver.population),
            ("max_population", solver.max_population),
        ] {
            if let Some(value) = value
                && value > self.max_population
            {
                return Err(InputError::new(
                    format!("{SOLVER_PATH}.{field}"),
                    format!(
                        "is {value}; this server allows at most {}",
                        self.max_population
                    ),
                ));
            }
        }
        let wall_ms = u64::try_from(wall_time.as_millis()).unwrap_or(u64::MAX);
        let mut capped = solver.clone();
        capped.max_generations = Some(
            solver
                .max_generations
                .map_or(self.max_generations, |asked| {
                    asked.min(self.max_generations)
                }),
        );
        capped.time_limit_ms = Some(
            solver
                .time_limit_ms
                .map_or(wall_ms, |asked| asked.min(wall_ms)),
        );
        Ok(capped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::request::Method;

    fn problem() -> ProblemInput {
        let problem = crate::scenario::feasible(3, 4, crate::scenario::ScenarioOptions::default());
        serde_json::from_value(serde_json::to_value(problem).expect("JSON")).expect("a problem")
    }

    fn ep(population: Option<usize>) -> SolverInput {
        SolverInput {
            method: Some(Method::Ep),
            population,
            ..SolverInput::default()
        }
    }

    #[test]
    fn an_exact_request_is_short_work_with_no_run_and_its_wall_time_capped() {
        let asked = SolverInput {
            time_limit_ms: Some(u64::MAX),
            ..SolverInput::default()
        };
        let limits = Limits::default();
        let admitted = intake(&limits, Door::Solve, &asked, &problem()).expect("admitted");
        assert_eq!(admitted.lane(), Lane::Short);
        assert_eq!(admitted.run_bytes(), 0);
        let MethodConfig::Exact(settings) = admitted.request.solver.method else {
            panic!("an exact request");
        };
        assert_eq!(settings.time_limit, Some(limits.solve_time_limit));
        assert_eq!(
            admitted.limits_applied(),
            [LimitApplied {
                field: "solver.time_limit_ms".to_owned(),
                requested: u64::MAX,
                applied: DEFAULT_SOLVE_TIME_LIMIT_MS,
            }]
        );
    }

    #[test]
    fn an_ep_request_is_sized_within_the_population_limit_and_costed() {
        let limits = Limits {
            max_population: 64,
            ..Limits::default()
        };
        let admitted = intake(&limits, Door::Job, &ep(None), &problem()).expect("admitted");
        let settings = admitted.request.solver.ep().expect("an EP request");
        assert_eq!(settings.population_limit, 64);
        assert_eq!(
            settings.time_limit,
            Some(limits.job_time_limit),
            "a job's cap"
        );
        assert!(admitted.run_bytes() > 0);
        // The same block taken once admits every problem alike (a batch's candidates).
        let solver = SolverIntake::take(&limits, Door::Solve, &ep(None)).expect("taken");
        let first = solver.admit(&problem(), "candidates[0]").expect("admitted");
        let again = intake(&limits, Door::Solve, &ep(None), &problem()).expect("admitted");
        assert_eq!(first.request, again.request);
    }

    #[test]
    fn a_refusal_names_the_field_at_the_problems_own_path() {
        let limits = Limits {
            max_population: 64,
            max_run_bytes: 10,
            ..Limits::default()
        };
        let solver = SolverIntake::take(&limits, Door::Solve, &ep(None)).expect("taken");
        let refused = solver
            .admit(&problem(), "candidates[7]")
            .expect_err("too big");
        assert_eq!(refused.path, "candidates[7].contacts");
        let refused = intake(&limits, Door::Solve, &ep(Some(100)), &problem())
            .expect_err("above --max-population");
        assert_eq!(refused.path, "solver.population");
    }

    #[test]
    fn only_a_stopped_exact_solve_becomes_the_time_limit_error() {
        let exact = SolverConfig::from_input(
            &SolverInput {
                time_limit_ms: Some(7),
                ..SolverInput::default()
            },
            "solver",
        )
        .expect("valid");
        let stopped = SolveError::Stopped(crate::budget::Interrupted::Deadline);
        let SolveError::Input(error) = at_time_limit(stopped, &exact) else {
            panic!("named");
        };
        assert_eq!(error.path, "solver.time_limit_ms");
        assert!(error.message.contains("within 7 ms"), "{error}");
        let cancelled = SolveError::Stopped(crate::budget::Interrupted::Cancelled);
        assert_eq!(at_time_limit(cancelled.clone(), &exact), cancelled);
    }
}
