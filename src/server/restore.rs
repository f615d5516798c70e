//! A start with a store (`--data-dir`): every job kept is read back under its id. A
//! finished one is kept as it ended until its retention passes (counted in wall-clock
//! time from when it finished, across the restart); an unfinished one is admitted again
//! from the request it was admitted with, under the limits it was admitted under, its
//! loads solved again as its PUTs solved them, and its runner started with the
//! [`Script`] of its loads, cancel and parking: its seeded EP replays the run to where
//! it stood and goes on live (`super::replay`). `/readyz` says 200 once every job
//! stands where it stood.
//!
//! A request or load that this server cannot admit (a store written by a server of
//! other request fields) refuses the start, naming the job: starting would lose it. A
//! finished job whose stored end cannot be decoded is kept `failed`, saying why.

use std::collections::VecDeque;
use std::sync::Arc;

use tracing::{info, warn};

use crate::model::ProblemInput;

use super::app::App;
use super::history::{Answer, History};
use super::job::{Job, JobSpec, unix_ms_now};
use super::job_intake::{AdmittedJob, admit_job, load_optimum, parse_load};
use super::job_state::JobState;
use super::replay::{Script, ScriptedLoad};
use super::runner::{self, Admission};
use super::store::{FinalRecord, Store, StoredJob};

/// Why the jobs of a store cannot be restored.
#[derive(Debug, thiserror::Error)]
#[error(
    "{file}: job `{id}` cannot be restored: {reason}; nothing was changed (run the server that wrote it, or move the data directory aside)"
)]
pub struct RestoreError {
    file: String,
    id: String,
    reason: String,
}

/// What a start restored.
#[derive(Debug, Default, Clone, Copy)]
pub struct Restored {
    pub live: usize,
    pub finished: usize,
    /// Finished jobs whose retention had passed: deleted.
    pub expired: usize,
}

/// Reads every job of `store` back into `app` and starts the runners of the live ones.
pub fn restore(app: &App, store: &Arc<Store>) -> Result<Restored, String> {
    let stored = store.read_all().map_err(|error| error.to_string())?;
    let mut restored = Restored::default();
    let now = unix_ms_now();
    let retention_ms = u64::try_from(app.config.retention.as_millis()).unwrap_or(u64::MAX);
    for job in stored {
        let id = job.job.id.clone();
        let fail = |reason: String| RestoreError {
            file: store.file().display().to_string(),
            id: id.clone(),
            reason,
        };
        if let Some((_, finished_unix_ms, _)) = &job.finished
            && now.saturating_sub(*finished_unix_ms) >= retention_ms
        {
            store
                .forget(&job.job.id)
                .map_err(|error| error.to_string())?;
            restored.expired += 1;
            continue;
        }
        let limits = job.job.limits.over(&app.config.limits);
        let admitted = admit_job(&limits, &job.job.body, Some(job.job.seed))
            .map_err(|error| fail(format!("its request: {}", problem_text(&error))).to_string())?;
        if job.finished.is_some() {
            restore_finished(app, job, admitted);
            restored.finished += 1;
        } else {
            restore_live(app, store, job, admitted).map_err(|reason| fail(reason).to_string())?;
            restored.live += 1;
        }
    }
    info!(
        live = restored.live,
        finished = restored.finished,
        expired = restored.expired,
        "jobs read back from the data directory"
    );
    Ok(restored)
}

fn problem_text(error: &super::error::ApiError) -> String {
    format!("{error:?}")
}

fn spec_of(job: &StoredJob, admitted: &AdmittedJob) -> JobSpec {
    let input: ProblemInput = admitted.input.clone();
    let input_bytes = serde_json::to_vec(&input).map_or(0, |json| json.len() as u64);
    JobSpec {
        id: job.job.id.clone(),
        serial: job.job.serial,
        problem: admitted.problem.clone(),
        input: Arc::new(input),
        input_bytes,
        config: admitted.config.clone(),
        online: admitted.online,
        created_unix_ms: job.job.created_unix_ms,
        from_store: true,
    }
}

fn restore_finished(app: &App, job: StoredJob, admitted: AdmittedJob) {
    let spec = spec_of(&job, &admitted);
    let Some((state_name, finished_unix_ms, record)) = job.finished else {
        return;
    };
    let (state, record) = match (JobState::named(&state_name), record) {
        (Some(state), Ok(record)) if state.is_finished() => (state, record),
        (_, record) => {
            let reason = match record {
                Err(reason) => reason,
                Ok(_) => format!("its state `{state_name}` is not an end"),
            };
            warn!(job = %spec.id, %reason, "a finished job's stored end cannot be read: kept failed");
            let load = admitted.problem.load().to_input();
            let record = FinalRecord {
                solution: None,
                error: Some(format!(
                    "the stored end of this job cannot be read: {reason}"
                )),
                best: None,
                history: History::new(load),
                latest: None,
                done_id: 1,
            };
            (JobState::Failed, record)
        }
    };
    let bytes = app
        .jobs
        .bytes_of(0, admitted.problem.contacts().len(), spec.input_bytes);
    let job = Job::finished_from(spec, app.jobs.stream_bounds(), state, record);
    app.jobs
        .restore(Arc::new(job), bytes, Some(finished_unix_ms));
}

fn restore_live(
    app: &App,
    store: &Arc<Store>,
    job: StoredJob,
    admitted: AdmittedJob,
) -> Result<(), String> {
    let spec = spec_of(&job, &admitted);
    let mut loads = VecDeque::new();
    let mut pending = None;
    let mut next_version = 1;
    for load in &job.loads {
        next_version = next_version.max(load.version + 1);
        let parsed = parse_load(&load.body)
            .map_err(|error| format!("its load version {}: {error:?}", load.version))?;
        let solve = || {
            load_optimum(&admitted.problem, &admitted.config, parsed)
                .map_err(|error| format!("its load version {}: {error}", load.version))
        };
        match load.generation {
            Some(generation) => {
                let (optimum, reference) = solve()?;
                loads.push_back(ScriptedLoad {
                    version: load.version,
                    generation,
                    load: parsed,
                    optimum: Some(Answer::of(&optimum)),
                    reference,
                });
                // A load accepted before this one and never taken was superseded.
                pending = None;
            }
            // The last accepted and not taken waits for the EP, as it did; one before it
            // was superseded by the next.
            None => pending = Some((load.version, parsed)),
        }
    }
    let pending = match pending {
        Some((version, load)) => {
            let (optimum, reference) = load_optimum(&admitted.problem, &admitted.config, load)
                .map_err(|error| format!("its load version {version}: {error}"))?;
            Some((version, load, Answer::of(&optimum), reference))
        }
        None => None,
    };
    let script = Script {
        loads,
        cancel_at: job.cancel_generation,
        park_at: job.parked_generation,
        diverged: None,
    };
    let bytes = app.jobs.bytes_of(
        admitted.run_bytes,
        admitted.problem.contacts().len(),
        spec.input_bytes,
    );
    let restored = Arc::new(Job::new(
        spec,
        app.jobs.stream_bounds(),
        Some(store.clone()),
        script,
    ));
    restored.resume_loads(next_version, pending);
    app.jobs.restore(restored.clone(), bytes, None);
    runner::spawn(
        &app.jobs,
        restored,
        app.workers.clone(),
        Admission::Wait,
        app.config.online_idle_timeout,
    );
    Ok(())
}
