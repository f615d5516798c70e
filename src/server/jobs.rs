//! The job registry and a job's shared state: what `GET /v1/jobs/{id}` shows, what its
//! events say, and the commands (new load, cancel) that reach its solver.
//!
//! A [`Job`] is shared by its runner (see [`super::runner`]), the handlers and the
//! watchers. Every change of its state and the event that announces it happen under one
//! lock, so a watcher subscribing gets a snapshot and then exactly the events after it.
//! Finished jobs stay in [`Jobs`] for the configured time and count, then are forgotten.

use std::collections::hash_map::RandomState;
use std::collections::{HashMap, VecDeque};
use std::hash::BuildHasher;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::Serialize;
use tokio::sync::{Notify, broadcast};
use tokio_util::sync::CancellationToken;

use crate::check::Residuals;
use crate::ep::GenerationRecord;
use crate::model::{Load, LoadInput, Problem};
use crate::request::SolverConfig;
use crate::solution::{ContactForce, Solution};

use super::error::ApiError;
use super::events::{ConvergedData, DoneData, EventKind, JobEvent, LoadData, ProgressData};
use super::workers::{Ticket, Workers};

/// Where a job is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Admitted, waiting for a worker.
    Queued,
    Running,
    /// An online job parked after convergence, holding no worker, until a new load.
    Converged,
    Done,
    Cancelled,
    Failed,
}

impl JobState {
    pub const ALL: [JobState; 6] = [
        JobState::Queued,
        JobState::Running,
        JobState::Converged,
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

    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Converged => "converged",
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
#[derive(Debug, Clone, Serialize)]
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
    fn of(solution: &Solution, load_version: u64, generation: u64) -> Best {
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

/// Where a job's resources live, for its links.
#[derive(Debug, Clone, Serialize)]
pub struct Links {
    #[serde(rename = "self")]
    pub this: String,
    pub events: String,
    pub load: String,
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
    /// The last generation's record.
    pub progress: Option<GenerationRecord>,
    pub best: Option<Best>,
    /// The final Solution, once finished (none when cancelled before it started).
    pub solution: Option<Solution>,
    /// Why a failed job failed.
    pub error: Option<String>,
    pub links: Links,
}

/// A load accepted by `PUT .../load`, waiting for the EP's next generation.
#[derive(Debug)]
pub struct PendingLoad {
    pub load: Load,
    pub version: u64,
    /// The admission a parked job needs to run again.
    pub ticket: Option<Ticket>,
}

/// A job, shared by its runner, the handlers and the watchers.
pub struct Job {
    pub id: String,
    pub online: bool,
    /// The grasp and settings it was created with (the contacts never change).
    pub problem: Problem,
    pub config: SolverConfig,
    created_unix_ms: u64,
    cancel: CancellationToken,
    /// Wakes a parked runner when a load arrives.
    wake: Notify,
    events: broadcast::Sender<JobEvent>,
    watchers: AtomicUsize,
    inner: Mutex<Inner>,
}

struct Inner {
    state: JobState,
    /// The id of the last event published.
    seq: u64,
    load_version: u64,
    /// The version the next accepted load takes.
    next_load_version: u64,
    load: LoadInput,
    progress: Option<GenerationRecord>,
    best: Option<Best>,
    solution: Option<Solution>,
    error: Option<String>,
    pending: Option<PendingLoad>,
    /// The `done` event, replayed to watchers of a finished job.
    done: Option<JobEvent>,
}

impl Job {
    fn new(id: String, problem: Problem, config: SolverConfig, online: bool, buffer: usize) -> Job {
        let created_unix_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |since| {
                u64::try_from(since.as_millis()).unwrap_or(u64::MAX)
            });
        let load = problem.load().to_input();
        Job {
            id,
            online,
            problem,
            config,
            created_unix_ms,
            cancel: CancellationToken::new(),
            wake: Notify::new(),
            events: broadcast::channel(buffer.max(1)).0,
            watchers: AtomicUsize::new(0),
            inner: Mutex::new(Inner {
                state: JobState::Queued,
                seq: 0,
                load_version: 0,
                next_load_version: 1,
                load,
                progress: None,
                best: None,
                solution: None,
                error: None,
                pending: None,
                done: None,
            }),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic while holding this lock cannot leave the state half-updated in a way
        // that matters more than losing the job, so carry on with the data as it is.
        self.inner
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Publishes an event under the state lock, taking the next id. Progress events are
    /// not even serialised while nobody watches.
    fn publish(
        &self,
        inner: &mut Inner,
        kind: EventKind,
        generation: Option<u64>,
        data: &impl Serialize,
    ) -> Option<JobEvent> {
        inner.seq += 1;
        if kind == EventKind::Progress && self.events.receiver_count() == 0 {
            return None;
        }
        let event = JobEvent::new(inner.seq, kind, generation, data);
        // An error only means nobody is watching right now.
        let _ = self.events.send(event.clone());
        Some(event)
    }

    pub fn state(&self) -> JobState {
        self.lock().state
    }

    pub fn watchers(&self) -> &AtomicUsize {
        &self.watchers
    }

    pub fn cancel_token(&self) -> &CancellationToken {
        &self.cancel
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    pub fn wake(&self) -> &Notify {
        &self.wake
    }

    pub fn links(&self) -> Links {
        let this = format!("/v1/jobs/{}", self.id);
        Links {
            events: format!("{this}/events"),
            load: format!("{this}/load"),
            this,
        }
    }

    pub fn view(&self) -> JobView {
        self.view_of(&self.lock())
    }

    fn view_of(&self, inner: &Inner) -> JobView {
        JobView {
            id: self.id.clone(),
            state: inner.state,
            online: self.online,
            created_unix_ms: self.created_unix_ms,
            generation: inner.progress.map_or(0, |record| record.generation),
            evaluations: inner.progress.map_or(0, |record| record.evaluations),
            load_version: inner.load_version,
            load: inner.load.clone(),
            progress: inner.progress,
            best: inner.best.clone(),
            solution: inner.solution.clone(),
            error: inner.error.clone(),
            links: self.links(),
        }
    }

    /// A new watcher's snapshot (carrying the id of the last event it reflects), its
    /// receiver for the events after it, and the `done` event if the job has finished.
    pub fn subscribe(&self) -> (JobEvent, broadcast::Receiver<JobEvent>, Option<JobEvent>) {
        let inner = self.lock();
        let receiver = self.events.subscribe();
        let snapshot = JobEvent::new(inner.seq, EventKind::Snapshot, None, &self.view_of(&inner));
        (snapshot, receiver, inner.done.clone())
    }

    pub fn set_running(&self) {
        let mut inner = self.lock();
        if !inner.state.is_finished() {
            inner.state = JobState::Running;
        }
    }

    pub fn record_progress(&self, record: &GenerationRecord) {
        let mut inner = self.lock();
        inner.progress = Some(*record);
        let data = ProgressData {
            record,
            load_version: inner.load_version,
        };
        self.publish(
            &mut inner,
            EventKind::Progress,
            Some(record.generation),
            &data,
        );
    }

    /// Takes a load accepted since the last generation, announcing it.
    pub fn take_pending_load(&self) -> Option<Load> {
        let mut inner = self.lock();
        let pending = inner.pending.take()?;
        inner.load_version = pending.version;
        inner.load = pending.load.to_input();
        let generation = inner.progress.map_or(0, |record| record.generation);
        let load = inner.load.clone();
        let data = LoadData {
            load_version: pending.version,
            generation,
            load: &load,
        };
        self.publish(&mut inner, EventKind::Load, None, &data);
        Some(pending.load)
    }

    pub fn record_best(&self, solution: &Solution, generation: u64) {
        let mut inner = self.lock();
        inner.best = Some(Best::of(solution, inner.load_version, generation));
    }

    pub fn record_converged(&self, solution: &Solution, generation: u64) {
        let mut inner = self.lock();
        let load_version = inner.load_version;
        inner.best = Some(Best::of(solution, load_version, generation));
        let data = ConvergedData {
            load_version,
            generation,
            solution,
        };
        self.publish(&mut inner, EventKind::Converged, Some(generation), &data);
    }

    /// Parks an online job after convergence, unless a load arrived meanwhile (then the
    /// EP must evolve on and this returns false).
    pub fn park(&self) -> bool {
        let mut inner = self.lock();
        if inner.pending.is_some() {
            return false;
        }
        inner.state = JobState::Converged;
        true
    }

    /// Takes the admission a parked job was woken with, if a load is waiting.
    pub fn take_wake_ticket(&self) -> Option<Option<Ticket>> {
        let mut inner = self.lock();
        let pending = inner.pending.as_mut()?;
        Some(pending.ticket.take())
    }

    /// Accepts a new load. A running job takes it at its next generation; a parked
    /// one needs a worker again, so it is admitted like new work (503 when full).
    pub fn submit_load(&self, load: Load, workers: &Workers) -> Result<u64, ApiError> {
        let mut inner = self.lock();
        self.refuse_if_finished(&inner)?;
        let ticket = if inner.state == JobState::Converged {
            let ticket = workers.try_admit().ok_or(ApiError::Overloaded(
                "every worker is busy and the queue is full",
            ))?;
            inner.state = JobState::Queued;
            Some(ticket)
        } else {
            // A load not yet taken is superseded; a parked job's admission carries over.
            inner.pending.take().and_then(|pending| pending.ticket)
        };
        let version = inner.next_load_version;
        inner.next_load_version += 1;
        inner.pending = Some(PendingLoad {
            load,
            version,
            ticket,
        });
        drop(inner);
        self.wake.notify_one();
        Ok(version)
    }

    /// Asks the job to stop; the solver stops within one generation.
    pub fn request_cancel(&self) -> Result<(), ApiError> {
        let inner = self.lock();
        self.refuse_if_finished(&inner)?;
        self.cancel.cancel();
        Ok(())
    }

    pub fn refuse_if_finished_now(&self) -> Result<(), ApiError> {
        self.refuse_if_finished(&self.lock())
    }

    fn refuse_if_finished(&self, inner: &Inner) -> Result<(), ApiError> {
        if inner.state.is_finished() {
            return Err(ApiError::JobFinished {
                id: self.id.clone(),
                state: inner.state.name(),
            });
        }
        Ok(())
    }

    /// Records how the job ended and announces `done`.
    pub fn finish(&self, outcome: Outcome) {
        let mut inner = self.lock();
        let (state, solution, error) = match outcome {
            Outcome::Finished(solution) => (JobState::Done, Some(solution), None),
            Outcome::Cancelled(solution) => (JobState::Cancelled, solution, None),
            Outcome::Failed(error) => (JobState::Failed, None, Some(error)),
        };
        inner.state = state;
        inner.pending = None;
        if let Some(solution) = &solution {
            let generation = inner.progress.map_or(0, |record| record.generation);
            inner.best = Some(Best::of(solution, inner.load_version, generation));
        }
        inner.solution = solution;
        inner.error = error;
        let solution = inner.solution.clone();
        let error = inner.error.clone();
        let data = DoneData {
            state,
            solution: solution.as_ref(),
            error: error.as_deref(),
        };
        inner.done = self.publish(&mut inner, EventKind::Done, None, &data);
    }
}

/// All jobs the server knows: live ones and, for a while, finished ones.
pub struct Jobs {
    table: Mutex<Table>,
    next: AtomicU64,
    hasher: RandomState,
    retention: Duration,
    retained: usize,
    max_live: usize,
    buffer: usize,
}

#[derive(Default)]
struct Table {
    jobs: HashMap<String, Arc<Job>>,
    /// Finished jobs, oldest first, with when they finished.
    finished: VecDeque<(String, Instant)>,
    live: usize,
}

impl Jobs {
    pub fn new(retention: Duration, retained: usize, max_live: usize, buffer: usize) -> Jobs {
        Jobs {
            table: Mutex::default(),
            next: AtomicU64::new(1),
            hasher: RandomState::new(),
            retention,
            retained,
            max_live,
            buffer,
        }
    }

    fn lock(&self) -> MutexGuard<'_, Table> {
        self.table
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Registers a new job, unless too many are alive.
    pub fn create(
        &self,
        problem: Problem,
        config: SolverConfig,
        online: bool,
    ) -> Result<Arc<Job>, ApiError> {
        let mut table = self.lock();
        if table.live >= self.max_live {
            return Err(ApiError::Overloaded("too many jobs are alive"));
        }
        // Ids are unguessable enough to keep clients from stumbling on each other's jobs;
        // they are not a security boundary.
        let serial = self.next.fetch_add(1, Ordering::Relaxed);
        let id = format!("{:016x}", self.hasher.hash_one(serial));
        let job = Arc::new(Job::new(id.clone(), problem, config, online, self.buffer));
        table.jobs.insert(id, job.clone());
        table.live += 1;
        Ok(job)
    }

    pub fn get(&self, id: &str) -> Option<Arc<Job>> {
        self.lock().jobs.get(id).cloned()
    }

    /// Moves a finished job to the retention queue and forgets the oldest beyond limits.
    pub fn retire(&self, id: &str) {
        let mut table = self.lock();
        table.live = table.live.saturating_sub(1);
        table.finished.push_back((id.to_owned(), Instant::now()));
        self.prune_locked(&mut table, Instant::now());
    }

    /// Forgets finished jobs past the retention time or count.
    pub fn prune(&self) {
        let mut table = self.lock();
        self.prune_locked(&mut table, Instant::now());
    }

    fn prune_locked(&self, table: &mut Table, now: Instant) {
        while let Some((id, finished_at)) = table.finished.front() {
            let expired = now.duration_since(*finished_at) >= self.retention;
            if table.finished.len() <= self.retained && !expired {
                break;
            }
            let id = id.clone();
            table.finished.pop_front();
            table.jobs.remove(&id);
        }
    }

    /// How many known jobs are in each state.
    pub fn count_by_state(&self) -> Vec<(JobState, usize)> {
        let jobs: Vec<Arc<Job>> = self.lock().jobs.values().cloned().collect();
        JobState::ALL
            .iter()
            .map(|state| {
                (
                    *state,
                    jobs.iter().filter(|job| job.state() == *state).count(),
                )
            })
            .collect()
    }

    pub fn live(&self) -> usize {
        self.lock().live
    }

    /// Cancels every live job (shutdown).
    pub fn cancel_all(&self) {
        let jobs: Vec<Arc<Job>> = self.lock().jobs.values().cloned().collect();
        for job in jobs {
            let _ = job.request_cancel();
        }
    }

    /// Waits until no job is alive, or `limit` passes.
    pub async fn wait_finished(&self, limit: Duration) {
        let deadline = tokio::time::Instant::now() + limit;
        while self.live() > 0 && tokio::time::Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}
