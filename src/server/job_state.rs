//! What a job is and shows: its state, how it ended, and the view that
//! `GET /v1/jobs/{id}` returns and the `snapshot` event carries.

use serde::{Deserialize, Serialize};

use crate::check::Residuals;
use crate::ep::GenerationRecord;
use crate::model::LoadInput;
use crate::solution::{ContactForce, Solution};

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Admitted, waiting for a worker.
    Queued,
    Running,
    /// An online job parked after convergence, holding no worker, until a new load.
    Converged,
    /// Asked to stop (DELETE, or the server shutting down); `cancelled` once it has.
    Cancelling,
    Done,
    Cancelled,
    Failed,
}

impl JobState {
    pub const ALL: [JobState; 7] = [
        JobState::Queued,
        JobState::Running,
        JobState::Converged,
        JobState::Cancelling,
        JobState::Done,
        JobState::Cancelled,
        JobState::Failed,
    ];

    pub fn is_finished(self) -> bool {
        matches!(
            self,
            JobState::Done | JobState::Cancelled | JobState::Failed
        )
    }

    /// The state named `name`, as the API spells it.
    pub fn named(name: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|state| state.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Converged => "converged",
            JobState::Cancelling => "cancelling",
            JobState::Done => "done",
            JobState::Cancelled => "cancelled",
            JobState::Failed => "failed",
        }
    }
}

/// How a job ended.
#[derive(Debug)]
pub enum Outcome {
    /// The EP stopped by its criterion or a limit (or the idle timeout of a parked job).
    Finished(Solution),
    /// Cancelled; the answer as it stood, if the EP had started.
    Cancelled(Option<Solution>),
    /// The solver failed or panicked.
    Failed(String),
}

/// The best forces found so far, with their evidence.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Best {
    pub load_version: u64,
    pub generation: u64,
    pub contacts: Vec<ContactForce>,
    pub norm: f64,
    pub normal_norm: f64,
    pub residuals: Residuals,
    pub feasible: bool,
}

impl Best {
    pub(super) fn of(solution: &Solution, load_version: u64, generation: u64) -> Best {
        Best {
            load_version,
            generation,
            contacts: solution.contacts.clone(),
            norm: solution.norm,
            normal_norm: solution.normal_norm,
            residuals: solution.residuals,
            feasible: solution.feasible,
        }
    }
}

/// A job's EP settings as a watcher needs them: which norm it minimises (the gap is
/// measured in it) and how it runs (to tell overlaid jobs apart).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JobSolver {
    pub objective: crate::method::Objective,
    pub encoding: crate::ep::Encoding,
    pub seed: u64,
    pub max_generations: u64,
    pub population: usize,
}

impl JobSolver {
    /// `None` for a config that is not the EP's (a job always is).
    pub fn of(config: &crate::request::SolverConfig) -> Option<JobSolver> {
        match &config.method {
            crate::request::MethodConfig::Ep(settings) => Some(JobSolver {
                objective: config.objective,
                encoding: settings.encoding,
                seed: settings.seed,
                max_generations: settings.max_generations,
                population: settings.population,
            }),
            crate::request::MethodConfig::Exact(_) => None,
        }
    }
}

/// Where a job's resources live, for its links.
#[derive(Debug, Clone, Serialize)]
pub struct Links {
    #[serde(rename = "self")]
    pub this: String,
    pub events: String,
    pub load: String,
    pub history: String,
}

/// A job as `GET /v1/jobs/{id}` and the `snapshot` event show it.
#[derive(Debug, Clone, Serialize)]
pub struct JobView {
    pub id: String,
    pub state: JobState,
    pub online: bool,
    pub created_unix_ms: u64,
    /// Generations run so far (0 before the first).
    pub generation: u64,
    pub evaluations: u64,
    /// The load the EP is working on; 0 is the job's first.
    pub load_version: u64,
    pub load: LoadInput,
    /// The problem as it was sent; its load is the job's first (`load` is the one the
    /// EP works on now).
    pub problem: std::sync::Arc<crate::model::ProblemInput>,
    /// The EP settings it runs with, as resolved (defaults filled in); always there,
    /// since a job runs the EP.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<JobSolver>,
    /// The last generation's record.
    pub progress: Option<GenerationRecord>,
    pub best: Option<Best>,
    /// The final Solution, once finished (none when cancelled before it started).
    pub solution: Option<Solution>,
    /// Why a failed job failed.
    pub error: Option<String>,
    /// The request's fields the service lowered to its limits; absent when none was.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub limits_applied: Vec<crate::request::LimitApplied>,
    pub links: Links,
}

/// A job as `GET /v1/jobs` lists it.
#[derive(Debug, Clone, Serialize)]
pub struct JobSummary {
    pub id: String,
    pub state: JobState,
    pub online: bool,
    pub created_unix_ms: u64,
    pub generation: u64,
    pub load_version: u64,
    /// The best answer's norm so far (its objective's, as `best.norm`), or the last
    /// generation's before the first refresh; none before the first generation.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_norm: Option<f64>,
    pub links: Links,
}

impl JobSummary {
    pub fn of(view: JobView) -> JobSummary {
        let best_norm = view
            .best
            .as_ref()
            .map(|best| best.norm)
            .or(view.progress.map(|record| record.best_norm));
        JobSummary {
            id: view.id,
            state: view.state,
            online: view.online,
            created_unix_ms: view.created_unix_ms,
            generation: view.generation,
            load_version: view.load_version,
            best_norm,
            links: view.links,
        }
    }
}
