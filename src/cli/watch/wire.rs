//! The parts of a job's events that `watch` reads (api/openapi.yaml, `JobEvent`), as a
//! client sees them: every other field is ignored, and fields a newer or older server
//! may lack are optional, so the watcher keeps working across versions.

use grasp_force::Solution;
use grasp_force::request::Objective;
use serde::Deserialize;
use serde_json::Value;

/// `snapshot`: the job as `GET /v1/jobs/{id}` shows it, and its history.
#[derive(Debug, Deserialize)]
pub struct Snapshot {
    pub state: String,
    #[serde(default)]
    pub online: bool,
    pub load_version: u64,
    /// The job's settings (`solver.objective` is the norm the gap is measured in),
    /// when the server says them (else the first Solution seen does).
    #[serde(default)]
    pub solver: Option<JobSolver>,
    pub progress: Option<Progress>,
    pub solution: Option<Solution>,
    #[serde(default)]
    pub history: History,
}

/// The job view's `solver`: only the objective matters here.
#[derive(Debug, Deserialize)]
pub struct JobSolver {
    pub objective: Objective,
}

#[derive(Debug, Default, Deserialize)]
pub struct History {
    #[serde(default)]
    pub loads: Vec<LoadHistory>,
}

/// What `watch` needs of one load version's history: its certified optimum.
#[derive(Debug, Deserialize)]
pub struct LoadHistory {
    pub load_version: u64,
    pub optimum: Option<Answer>,
}

/// An answer in brief (the history's optimum of a load).
#[derive(Debug, Clone, Deserialize)]
pub struct Answer {
    pub status: Option<String>,
    pub norm: f64,
    pub normal_norm: f64,
}

impl Answer {
    /// An optimum to measure a gap against: not one of a load the grasp cannot hold.
    pub fn holds(&self) -> bool {
        self.status.as_deref() != Some("infeasible")
    }
}

/// `progress`: one generation's record and its load version.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Progress {
    pub generation: u64,
    pub best_norm: f64,
    pub best_normal_norm: f64,
    pub violation: f64,
    pub elapsed_ms: f64,
    /// Absent from the snapshot's record, whose load version is the snapshot's.
    #[serde(default)]
    pub load_version: Option<u64>,
}

/// `load`: the EP took a new load after `generation`.
#[derive(Debug, Deserialize)]
pub struct LoadChange {
    pub load_version: u64,
    pub generation: u64,
    pub load: Value,
    /// The load's certified optimum, if the event carries it (else the history has it).
    #[serde(default)]
    pub optimum: Option<Answer>,
}

/// `converged`: the stop criterion was met under `load_version`.
#[derive(Debug, Deserialize)]
pub struct Converged {
    pub load_version: u64,
    pub generation: u64,
    pub solution: Solution,
}

/// `done`: the job's final state and answer.
#[derive(Debug, Deserialize)]
pub struct Done {
    pub state: String,
    pub solution: Option<Value>,
    pub error: Option<String>,
}

#[derive(Debug, Deserialize)]
pub struct Lagged {
    pub skipped: u64,
}

#[derive(Debug, Deserialize)]
pub struct Shutdown {
    pub detail: String,
}

/// An RFC 9457 problem's `detail`, the one field a refusal is reported by.
#[derive(Debug, Deserialize)]
pub struct ProblemDetails {
    pub detail: String,
}
