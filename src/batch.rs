//! Scoring many candidate grasps with one set of settings: what a planner asks when it
//! samples contact sets for an object and keeps the best. Each candidate is parsed,
//! validated and solved on its own, so one bad candidate fails alone (its result is an
//! error naming the field by path, `candidates[3].contacts[1].normal`); the results are
//! ranked at the end. Each candidate comes in by the door a single solve does
//! ([`crate::intake`]): the batch's `solver` block is taken in once, and each candidate
//! admitted as `POST /v1/solve` admits its problem, so it obeys the same limits, names the
//! same field when over one, carries the same `limits_applied`, and gets the same answer.
//! The service's `POST /v1/batch` and the CLI's `score` are thin layers over this module:
//! they decide where candidates run, it decides what a candidate's result is.

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};

use crate::budget::{Budget, Interrupted};
use crate::check::Residuals;
use crate::error::{InputError, SolveError};
use crate::exact;
use crate::intake::{Admitted, SolverIntake, at_time_limit};
use crate::model::{Load, LoadInput, ProblemInput};
use crate::quality::{
    self, EPSILON_TOLERANCE, EPSILON_TOLERANCE_MIN, Epsilon, EpsilonStatus, Family, FrictionStatus,
    MarginStatus, Measure, ScoreSettings, Scores,
};
use crate::request::{LimitApplied, MethodConfig, Request};
use crate::solution::{ContactForce, Solution, Stage, Status};

/// The most candidates one batch may hold by default (`--max-batch` on the service).
pub const DEFAULT_MAX_CANDIDATES: usize = 10_000;

/// How the results are ranked, best first. Only candidates whose grasp holds the load
/// (a feasible answer) and that have the measure ranked by are ranked; the others
/// follow in no ranking.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RankBy {
    /// The smallest total force norm first (the objective `total`'s measure).
    #[default]
    Norm,
    /// The smallest norm of the normal forces first.
    NormalNorm,
    /// The largest load margin first (unbounded before every bounded one).
    LoadMargin,
    /// The smallest friction margin first: the grasp that needs the least friction.
    FrictionMargin,
    /// The smallest worst-case norm over the `loads` first.
    WorstCase,
    /// Force-closure grasps first, the smallest `worst_norm` (the effort of the weakest
    /// unit wrench) first among them; then those certified not force closure.
    ForceClosure,
    /// The largest certified `epsilon_l1` (its `value`, the bracket's lower end) first.
    EpsilonL1,
    /// The largest certified `epsilon_linf` first.
    EpsilonLinf,
}

impl RankBy {
    pub const NAMES: [&'static str; 8] = [
        "norm",
        "normal_norm",
        "load_margin",
        "friction_margin",
        "worst_case",
        "force_closure",
        "epsilon_l1",
        "epsilon_linf",
    ];

    /// The measure this ranking needs computed, if any.
    pub fn measure(self) -> Option<Measure> {
        match self {
            RankBy::Norm | RankBy::NormalNorm => None,
            RankBy::LoadMargin => Some(Measure::LoadMargin),
            RankBy::FrictionMargin => Some(Measure::FrictionMargin),
            RankBy::WorstCase => Some(Measure::WorstCase),
            RankBy::ForceClosure => Some(Measure::ForceClosure),
            RankBy::EpsilonL1 => Some(Measure::EpsilonL1),
            RankBy::EpsilonLinf => Some(Measure::EpsilonLinf),
        }
    }
}

/// What every candidate of one batch is solved with.
#[derive(Debug, Clone)]
pub struct BatchSettings {
    /// The batch's `solver` block, taken in once; each candidate is admitted by it.
    pub solver: SolverIntake,
    /// The grasp-quality measures computed for each candidate ([`crate::quality`]), in
    /// the order asked, each once; the measure `rank_by` needs is among them.
    pub measures: Vec<Measure>,
    /// The loads of `worst_case` (empty unless it is asked for).
    pub loads: Vec<Load>,
    pub rank_by: RankBy,
    /// Whether each result carries its contact forces (they are most of its size).
    pub forces: bool,
    /// The relative width the epsilon measures' brackets are searched to
    /// ([`EPSILON_TOLERANCE`] unless asked tighter).
    pub epsilon_tolerance: f64,
}

/// The most loads a `worst_case` list may hold: each is a solve per candidate.
pub const MAX_LOADS: usize = 64;

impl BatchSettings {
    /// Validates a batch's settings once, at the edge: `loads` (JSON, as sent) parsed
    /// at `loads[i]`, required exactly when `worst_case` is measured; the measure
    /// `rank_by` needs added when it was not asked for.
    pub fn new(
        solver: SolverIntake,
        mut measures: Vec<Measure>,
        loads: Option<&[serde_json::Value]>,
        rank_by: Option<RankBy>,
        forces: bool,
    ) -> Result<BatchSettings, InputError> {
        let rank_by = rank_by.unwrap_or_default();
        if let Some(needed) = rank_by.measure()
            && !measures.contains(&needed)
        {
            measures.push(needed);
        }
        let mut unique = Vec::with_capacity(measures.len());
        for measure in measures {
            if !unique.contains(&measure) {
                unique.push(measure);
            }
        }
        let wants_loads = unique.contains(&Measure::WorstCase);
        let loads = match loads {
            None if wants_loads => {
                return Err(InputError::new(
                    "loads",
                    "is required by the measure `worst_case`: the loads to hold",
                ));
            }
            None => Vec::new(),
            Some(_) if !wants_loads => {
                return Err(InputError::new(
                    "loads",
                    "is only used by the measure `worst_case`; add it to `measures`",
                ));
            }
            Some([]) => return Err(InputError::new("loads", "must hold at least one load")),
            Some(loads) if loads.len() > MAX_LOADS => {
                return Err(InputError::new(
                    "loads",
                    format!("holds {} loads; at most {MAX_LOADS}", loads.len()),
                ));
            }
            Some(loads) => loads
                .iter()
                .enumerate()
                .map(|(index, value)| {
                    let path = format!("loads[{index}]");
                    let input: LoadInput = crate::parse::from_value(value, &path)?;
                    Load::from_input(&input, &path)
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        Ok(BatchSettings {
            solver,
            measures: unique,
            loads,
            rank_by,
            forces,
            epsilon_tolerance: EPSILON_TOLERANCE,
        })
    }

    /// The same settings with the epsilons' brackets searched to `tolerance` (the
    /// request's `epsilon_tolerance`, named so in an error): a number from
    /// [`EPSILON_TOLERANCE_MIN`] to [`EPSILON_TOLERANCE`]; `None` keeps the default.
    pub fn with_epsilon_tolerance(
        mut self,
        tolerance: Option<f64>,
    ) -> Result<BatchSettings, InputError> {
        if let Some(tolerance) = tolerance {
            if !(EPSILON_TOLERANCE_MIN..=EPSILON_TOLERANCE).contains(&tolerance) {
                return Err(InputError::new(
                    "epsilon_tolerance",
                    format!(
                        "must be a number from {EPSILON_TOLERANCE_MIN:e} to \
                         {EPSILON_TOLERANCE:e}: the largest relative width \
                         (upper - lower) / upper of an epsilon's bracket"
                    ),
                ));
            }
            self.epsilon_tolerance = tolerance;
        }
        Ok(self)
    }
}

/// One candidate's result, as the batch answers it: its index in the input, and its
/// answer or its error.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateResult {
    pub index: usize,
    #[serde(flatten)]
    pub outcome: Outcome,
}

#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Outcome {
    Scored(Box<Scored>),
    Failed { error: CandidateError },
}

/// A solved candidate: the answer's status and evidence (a Solution without the
/// solver's bookkeeping), the forces when asked for.
#[derive(Debug, Clone, Serialize)]
pub struct Scored {
    pub status: Status,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub norm: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub normal_norm: f64,
    pub feasible: bool,
    pub residuals: Residuals,
    /// An exact candidate's solve: the stage that answered, as a single solve's answer
    /// names it (absent for the EP).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage: Option<Stage>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contacts: Option<Vec<ContactForce>>,
    /// The measures asked for, each with its evidence.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measures: Option<Scores>,
    /// Why the answer is not optimal, when the solver said; which measures the time
    /// limit left out (status `time_limit`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
    /// The request's fields the server lowered to its limits, as a single solve's
    /// answer says them (absent when none was).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub limits_applied: Vec<LimitApplied>,
}

/// A candidate that could not be scored, as a problem+json object (RFC 9457) of its own:
/// invalid input names the field by its path in the batch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateError {
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub title: &'static str,
    pub status: u16,
    pub detail: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl CandidateError {
    pub fn invalid(error: InputError) -> CandidateError {
        CandidateError {
            kind: "urn:grasp-force:problem:invalid-request",
            title: "The candidate is invalid",
            status: 422,
            detail: error.to_string(),
            field: Some(error.path),
        }
    }

    /// The work was stopped (the client left, the deadline passed) before this
    /// candidate was solved.
    pub fn stopped(detail: impl Into<String>) -> CandidateError {
        CandidateError {
            kind: "urn:grasp-force:problem:stopped",
            title: "The candidate was not solved",
            status: 503,
            detail: detail.into(),
            field: None,
        }
    }

    fn solver(message: String) -> CandidateError {
        CandidateError {
            kind: "urn:grasp-force:problem:internal",
            title: "Internal error",
            status: 500,
            detail: message,
            field: None,
        }
    }
}

impl CandidateResult {
    /// Whether the candidate's grasp holds the load (it is ranked).
    pub fn holds(&self) -> bool {
        matches!(&self.outcome, Outcome::Scored(scored) if scored.feasible)
    }

    /// What the ranking sorts this result by: `None` when it is not ranked.
    pub fn rank_key(&self, rank_by: RankBy) -> Option<f64> {
        match &self.outcome {
            // Smaller first: a margin that is better larger is negated.
            Outcome::Scored(scored) if scored.feasible => match rank_by {
                RankBy::Norm => Some(scored.norm),
                RankBy::NormalNorm => Some(scored.normal_norm),
                RankBy::LoadMargin => {
                    let margin = scored.measures.as_ref()?.load_margin.as_ref()?;
                    match margin.status {
                        MarginStatus::Unbounded => Some(f64::NEG_INFINITY),
                        MarginStatus::Bounded => margin.value.map(|value| -value),
                        MarginStatus::None | MarginStatus::Inaccurate => None,
                    }
                }
                RankBy::FrictionMargin => {
                    let margin = scored.measures.as_ref()?.friction_margin.as_ref()?;
                    match margin.status {
                        FrictionStatus::Found | FrictionStatus::Frictionless => margin.value,
                        _ => None,
                    }
                }
                RankBy::WorstCase => {
                    let worst = scored.measures.as_ref()?.worst_case.as_ref()?;
                    (worst.status == Status::Optimal)
                        .then_some(worst.norm)
                        .flatten()
                }
                RankBy::ForceClosure => {
                    let closure = scored.measures.as_ref()?.force_closure.as_ref()?;
                    match closure.holds? {
                        // A closure grasp without a finite worst norm follows those
                        // with one, ahead of every grasp that is not closure.
                        true => Some(closure.worst_norm.unwrap_or(f64::MAX)),
                        false => Some(f64::INFINITY),
                    }
                }
                RankBy::EpsilonL1 => epsilon_key(scored.measures.as_ref()?.epsilon_l1.as_ref()?),
                RankBy::EpsilonLinf => {
                    epsilon_key(scored.measures.as_ref()?.epsilon_linf.as_ref()?)
                }
            },
            _ => None,
        }
    }
}

/// An epsilon's ranking key: its certified value, larger first; an uncertified one is
/// not ranked.
fn epsilon_key(epsilon: &Epsilon) -> Option<f64> {
    match epsilon.status {
        EpsilonStatus::Bracketed | EpsilonStatus::NotClosure => Some(-epsilon.value),
        EpsilonStatus::Inaccurate => None,
    }
}

/// The path of candidate `index` in the batch.
pub fn candidate_path(index: usize) -> String {
    format!("candidates[{index}]")
}

/// Admits candidate `index` (a problem, as `POST /v1/solve` takes it) by the batch's
/// `solver` block: parsed, validated and admitted at `candidates[index]`.
pub fn admit_candidate(
    value: &serde_json::Value,
    index: usize,
    solver: &SolverIntake,
) -> Result<Admitted, InputError> {
    let path = candidate_path(index);
    let input: ProblemInput = crate::parse::from_value(value, &path)?;
    solver.admit(&input, &path)
}

/// [`admit_candidate`] from the candidate's JSON text (one element of a batch's
/// `candidates`, as the body has it), in the same words.
pub fn admit_candidate_text(
    text: &[u8],
    index: usize,
    solver: &SolverIntake,
) -> Result<Admitted, InputError> {
    let path = candidate_path(index);
    let input: ProblemInput = crate::parse::from_json_at(text, &path)?;
    solver.admit(&input, &path)
}

/// Scores candidate `index` within `budget`: parse, validate, solve, measure. `family`
/// holds the measures' persistent solvers; a caller scoring many candidates keeps one
/// per thread. A budget that stops the work is the error `stopped`.
pub fn score(
    value: &serde_json::Value,
    index: usize,
    settings: &BatchSettings,
    family: &mut Family,
    budget: &Budget,
) -> CandidateResult {
    scored(
        admit_candidate(value, index, &settings.solver),
        index,
        settings,
        family,
        budget,
    )
}

/// [`score`] for a candidate given as its JSON text: parsed straight into the problem,
/// without a JSON value in between.
pub fn score_text(
    text: &[u8],
    index: usize,
    settings: &BatchSettings,
    family: &mut Family,
    budget: &Budget,
) -> CandidateResult {
    scored(
        admit_candidate_text(text, index, &settings.solver),
        index,
        settings,
        family,
        budget,
    )
}

fn scored(
    admitted: Result<Admitted, InputError>,
    index: usize,
    settings: &BatchSettings,
    family: &mut Family,
    budget: &Budget,
) -> CandidateResult {
    let outcome = match admitted {
        Err(error) => Outcome::Failed {
            error: CandidateError::invalid(error),
        },
        Ok(admitted) => score_admitted(admitted.request, settings, family, budget),
    };
    CandidateResult { index, outcome }
}

/// Scores one admitted candidate: its solve, then its measures (also for a grasp that
/// does not hold the load: how much more friction it needs is what a planner asks).
/// The candidate's time limit (`solver.time_limit_ms`, counted from here) bounds both,
/// as it bounds a single solve: a solve it stops is the error that names the field; once
/// the solve is done, measures it stops are left out and the answer, with what was
/// verified, says `time_limit`.
pub fn score_admitted(
    request: Request,
    settings: &BatchSettings,
    family: &mut Family,
    budget: &Budget,
) -> Outcome {
    let budget = candidate_budget(&request, budget);
    let scored = solve_within(&request, &budget).and_then(|solution| {
        let mut scored = Scored::of(solution, settings.forces);
        scored.limits_applied = request.solver.limits_applied.clone();
        if !settings.measures.is_empty() {
            measure_within(&mut scored, &request, settings, family, &budget)?;
        }
        Ok(scored)
    });
    match scored {
        Ok(scored) => Outcome::Scored(Box::new(scored)),
        Err(SolveError::Input(error)) => Outcome::Failed {
            error: CandidateError::invalid(error),
        },
        Err(SolveError::Stopped(reason)) => Outcome::Failed {
            error: CandidateError::stopped(format!("the batch was stopped: {reason}")),
        },
        Err(SolveError::Solver(message)) => Outcome::Failed {
            error: CandidateError::solver(message),
        },
    }
}

/// The budget of one candidate: the batch's (its cancel), with the deadline of the
/// candidate's own time limit from now, the earlier if the batch has one too.
fn candidate_budget(request: &Request, batch: &Budget) -> Budget {
    let time_limit = match &request.solver.method {
        MethodConfig::Exact(settings) => settings.time_limit,
        MethodConfig::Ep(settings) => settings.time_limit,
    };
    let own = time_limit.and_then(|limit| std::time::Instant::now().checked_add(limit));
    let deadline = match (own, batch.deadline) {
        (Some(own), Some(batch)) => Some(own.min(batch)),
        (own, batch) => own.or(batch),
    };
    Budget::new(deadline, batch.cancel.clone())
}

/// Computes the measures asked for into `scored`, in their order, within `budget`. The
/// time limit passing stops them: those done are kept, the rest left out, and the
/// answer says so (`time_limit`, and which in `detail`); a cancel or a failure is the
/// candidate's error, as before.
fn measure_within(
    scored: &mut Scored,
    request: &Request,
    settings: &BatchSettings,
    family: &mut Family,
    budget: &Budget,
) -> Result<(), SolveError> {
    let mut scores = Scores::default();
    for (done, measure) in settings.measures.iter().enumerate() {
        let one = quality::score_with(
            family,
            &request.problem,
            std::slice::from_ref(measure),
            &ScoreSettings {
                loads: &settings.loads,
                objective: request.solver.objective,
                friction_model: request.solver.friction_model,
                epsilon_tolerance: settings.epsilon_tolerance,
            },
            budget,
        );
        match one {
            Ok(one) => add_scores(&mut scores, one),
            Err(SolveError::Stopped(Interrupted::Deadline)) => {
                say_time_limit(scored, request, &settings.measures[done..]);
                break;
            }
            Err(error) => return Err(error),
        }
    }
    scored.measures = Some(scores);
    Ok(())
}

/// Adds the measures of `one` to `scores` (each measure is computed once).
fn add_scores(scores: &mut Scores, one: Scores) {
    let Scores {
        force_closure,
        load_margin,
        friction_margin,
        worst_case,
        epsilon_l1,
        epsilon_linf,
    } = one;
    scores.force_closure = scores.force_closure.take().or(force_closure);
    scores.load_margin = scores.load_margin.take().or(load_margin);
    scores.friction_margin = scores.friction_margin.take().or(friction_margin);
    scores.worst_case = scores.worst_case.take().or(worst_case);
    scores.epsilon_l1 = scores.epsilon_l1.take().or(epsilon_l1);
    scores.epsilon_linf = scores.epsilon_linf.take().or(epsilon_linf);
}

/// Marks `scored` as stopped by its time limit before the measures `left_out`.
fn say_time_limit(scored: &mut Scored, request: &Request, left_out: &[Measure]) {
    let names: Vec<String> = left_out.iter().map(wire_name).collect();
    let limit_ms = match &request.solver.method {
        MethodConfig::Exact(settings) => settings.time_limit,
        MethodConfig::Ep(settings) => settings.time_limit,
    }
    .map_or(0, |limit| limit.as_millis());
    let said = format!(
        "solver.time_limit_ms ({limit_ms} ms) passed before the measures {} were computed; \
         the solve itself answered {}",
        names.join(", "),
        wire_name(&scored.status)
    );
    scored.detail = Some(match scored.detail.take() {
        Some(detail) => format!("{detail}; {said}"),
        None => said,
    });
    scored.status = Status::TimeLimit;
}

/// A name as the wire spells it (a measure's, a status's).
fn wire_name(value: &impl Serialize) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(name)) => name,
        _ => String::new(),
    }
}

/// Solves a request within `budget`: the exact solver polls it every iteration, the EP
/// between evaluations (and its own time limit as always). An exact solve the time
/// limit stopped is the error that names `solver.time_limit_ms`, as on `/v1/solve`.
fn solve_within(request: &Request, budget: &Budget) -> Result<Solution, SolveError> {
    let config = &request.solver;
    match &config.method {
        MethodConfig::Exact(_) => exact::solve(
            &request.problem,
            &exact::ExactOptions::new(config.objective, config.friction_model).within(budget),
        )
        .map(|(solution, _)| solution)
        .map_err(|error| at_time_limit(error, config)),
        MethodConfig::Ep(_) => {
            let mut observer = BudgetObserver(budget);
            let solution = crate::solve::solve_observed(request, &mut observer)?;
            if solution.status == Status::Cancelled
                && let Err(reason) = budget.poll()
            {
                return Err(SolveError::Stopped(reason));
            }
            Ok(solution)
        }
    }
}

/// Stops an EP run when its budget's cancel is raised.
struct BudgetObserver<'a>(&'a Budget);

impl crate::ep::Observer for BudgetObserver<'_> {
    fn cancelled(&self) -> bool {
        self.0
            .cancel
            .as_ref()
            .is_some_and(crate::budget::CancelSignal::is_cancelled)
    }

    fn cancel_signal(&self) -> Option<crate::budget::CancelSignal> {
        self.0.cancel.clone()
    }
}

impl Scored {
    fn of(solution: Solution, forces: bool) -> Scored {
        Scored {
            status: solution.status,
            norm: solution.norm,
            normal_norm: solution.normal_norm,
            feasible: solution.feasible,
            residuals: solution.residuals,
            stage: solution.stage,
            contacts: forces.then_some(solution.contacts),
            measures: None,
            detail: solution.detail,
            limits_applied: Vec::new(),
        }
    }
}

/// The indices of the candidates that hold the load, best first by `rank_by` (ties by
/// index, so the ranking is reproducible).
pub fn rank(results: &[CandidateResult], rank_by: RankBy) -> Vec<usize> {
    rank_keys(
        results
            .iter()
            .filter_map(|result| result.rank_key(rank_by).map(|key| (key, result.index)))
            .collect(),
    )
}

/// The indices of `(key, index)` pairs, smallest key first (ties by index): the ranking
/// of results already reduced to their keys (a stream that has sent them on).
pub fn rank_keys(mut ranked: Vec<(f64, usize)>) -> Vec<usize> {
    ranked.sort_by(|a, b| {
        a.0.partial_cmp(&b.0)
            .unwrap_or(Ordering::Equal)
            .then(a.1.cmp(&b.1))
    });
    ranked.into_iter().map(|(_, index)| index).collect()
}

/// The batch in brief: how many candidates, how many were scored, held the load, or
/// failed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Summary {
    pub candidates: usize,
    pub scored: usize,
    pub feasible: usize,
    pub errors: usize,
}

impl Summary {
    pub fn add(&mut self, result: &CandidateResult) {
        match &result.outcome {
            Outcome::Scored(scored) => {
                self.scored += 1;
                if scored.feasible {
                    self.feasible += 1;
                }
            }
            Outcome::Failed { .. } => self.errors += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use super::*;
    use crate::intake::{Door, Limits};
    use crate::request::SolverInput;

    /// A batch of exact candidates asking for `time_limit_ms`, under default limits, with
    /// `measures`.
    fn settings(time_limit_ms: u64, measures: Vec<Measure>) -> BatchSettings {
        let asked = SolverInput {
            time_limit_ms: Some(time_limit_ms),
            ..SolverInput::default()
        };
        let solver = SolverIntake::take(&Limits::default(), Door::Solve, &asked).expect("valid");
        BatchSettings::new(solver, measures, None, None, false).expect("valid")
    }

    /// A feasible candidate admitted under `time_limit_ms`, as a batch admits it (the
    /// limit travels in its request).
    fn candidate_within(time_limit_ms: u64) -> Request {
        let problem = crate::scenario::feasible(5, 4, crate::scenario::ScenarioOptions::default());
        let value = serde_json::to_value(problem).expect("a problem is JSON");
        admit_candidate(&value, 0, &settings(time_limit_ms, Vec::new()).solver)
            .expect("admitted")
            .request
    }

    /// A deadline already passed, so that the outcome does not hang on timing.
    fn passed() -> Budget {
        Budget::new(Some(Instant::now() - Duration::from_millis(1)), None)
    }

    #[test]
    fn an_exact_solve_its_time_limit_stops_is_the_error_naming_the_field() {
        let settings = settings(1, Vec::new());
        let outcome = score_admitted(
            candidate_within(1),
            &settings,
            &mut Family::default(),
            &passed(),
        );
        let Outcome::Failed { error } = outcome else {
            panic!("a solve stopped at once cannot answer: {outcome:?}");
        };
        assert_eq!(
            error.field.as_deref(),
            Some("solver.time_limit_ms"),
            "{error:?}"
        );
        assert_eq!(error.status, 422);
        assert!(error.detail.contains("within 1 ms"), "{error:?}");
    }

    #[test]
    fn measures_the_time_limit_stops_are_left_out_and_the_answer_says_time_limit() {
        let measures = vec![Measure::LoadMargin, Measure::ForceClosure];
        let settings = settings(1, measures);
        let request = candidate_within(1);
        let solution = solve_within(&request, &Budget::UNLIMITED).expect("solved");
        let mut scored = Scored::of(solution, false);
        assert_eq!(scored.status, Status::Optimal);
        let (norm, residuals) = (scored.norm, scored.residuals);
        measure_within(
            &mut scored,
            &request,
            &settings,
            &mut Family::default(),
            &passed(),
        )
        .expect("a time limit is no error");
        assert_eq!(scored.status, Status::TimeLimit);
        assert_eq!(scored.measures, Some(Scores::default()), "none was done");
        let detail = scored.detail.as_deref().expect("a detail");
        assert!(
            detail.contains("load_margin, force_closure")
                && detail.contains("answered optimal")
                && detail.contains("solver.time_limit_ms (1 ms)"),
            "{detail}"
        );
        // The solve's evidence stands.
        assert_eq!((scored.norm, scored.residuals), (norm, residuals));
        assert!(scored.feasible);
    }

    #[test]
    fn within_its_time_limit_a_candidate_is_scored_in_full() {
        let settings = settings(60_000, vec![Measure::LoadMargin]);
        // Admitted under the same 60 s: no machine is that slow, so nothing stops it.
        let outcome = score_admitted(
            candidate_within(60_000),
            &settings,
            &mut Family::default(),
            &Budget::UNLIMITED,
        );
        let Outcome::Scored(scored) = outcome else {
            panic!("{outcome:?}");
        };
        assert_eq!(scored.status, Status::Optimal);
        assert!(scored.measures.as_ref().unwrap().load_margin.is_some());
        assert!(scored.detail.is_none(), "{:?}", scored.detail);
    }
}
