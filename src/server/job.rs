//! One job's shared state, the commands that reach its solver (new load, cancel), and
//! the plain events it announces to its watchers.
//!
//! A [`Job`] is shared by its runner (see [`super::runner`]), the handlers and the
//! watchers. Every change of its state and the event that announces it happen under one
//! lock, so a watcher subscribing gets a snapshot and then exactly the events after it.
//! Its channels, cancellation and wake-up stay private: callers say what they mean
//! ([`Job::cancelled`], [`Job::load_arrived`], [`Job::try_watch`]). Events are domain
//! data; `events` alone turns them into server-sent events.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore, broadcast};
use tokio_util::sync::CancellationToken;

use crate::ep::GenerationRecord;
use crate::model::{Load, LoadInput, Problem};
use crate::request::SolverConfig;
use crate::solution::Solution;

use super::error::ApiError;
use super::job_state::{Best, JobState, JobView, Links, Outcome};
use super::workers::{Ticket, Workers};

/// What a job announces, as plain data.
#[derive(Debug)]
pub enum JobEvent {
    /// The EP ran a generation under the load `load_version`.
    Progress {
        record: GenerationRecord,
        load_version: u64,
    },
    /// The EP took a new load; the generations after `generation` (the last one run
    /// under the previous load) run under it.
    Load {
        load_version: u64,
        generation: u64,
        load: LoadInput,
    },
    /// The stop criterion was met for this load version.
    Converged {
        load_version: u64,
        generation: u64,
        solution: Solution,
    },
    /// The job has finished.
    Done {
        state: JobState,
        solution: Option<Solution>,
        error: Option<String>,
    },
}

/// An event as published. `id` is the job's event sequence number: every published event
/// takes the next one, so a watcher can tell how many it skipped.
#[derive(Debug, Clone)]
pub struct Published {
    pub id: u64,
    /// Shared by every watcher's receiver.
    pub event: Arc<JobEvent>,
}

impl Published {
    /// The generation of a `progress` event, for `?every=N` thinning.
    pub fn progress_generation(&self) -> Option<u64> {
        match &*self.event {
            JobEvent::Progress { record, .. } => Some(record.generation),
            _ => None,
        }
    }

    pub fn is_done(&self) -> bool {
        matches!(&*self.event, JobEvent::Done { .. })
    }
}

/// What a new watcher starts from.
pub struct Subscription {
    /// The job as of the event `snapshot_id`.
    pub snapshot: JobView,
    /// The id of the last event the snapshot reflects.
    pub snapshot_id: u64,
    /// The events after the snapshot.
    pub events: broadcast::Receiver<Published>,
    /// The `done` event, if the job has finished.
    pub done: Option<Published>,
}

/// A place among a job's watchers, given back when dropped.
pub struct WatchPermit {
    _permit: OwnedSemaphorePermit,
}

/// A load accepted by `PUT .../load`, waiting for the EP's next generation.
#[derive(Debug)]
struct PendingLoad {
    load: Load,
    version: u64,
    /// The admission a parked job needs to run again.
    ticket: Option<Ticket>,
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
    events: broadcast::Sender<Published>,
    /// One permit per watcher the job may have at once.
    watchers: Arc<Semaphore>,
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
    done: Option<Published>,
}

impl Job {
    /// A queued job; `buffer` events wait for a slow watcher, `max_watchers` watch at once.
    pub(super) fn new(
        id: String,
        problem: Problem,
        config: SolverConfig,
        online: bool,
        buffer: usize,
        max_watchers: usize,
    ) -> Job {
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
            watchers: Arc::new(Semaphore::new(max_watchers.min(Semaphore::MAX_PERMITS))),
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
    /// not even shared out while nobody watches.
    fn publish(&self, inner: &mut Inner, event: JobEvent) -> Option<Published> {
        inner.seq += 1;
        if matches!(event, JobEvent::Progress { .. }) && self.events.receiver_count() == 0 {
            return None;
        }
        let published = Published {
            id: inner.seq,
            event: Arc::new(event),
        };
        // An error only means nobody is watching right now.
        let _ = self.events.send(published.clone());
        Some(published)
    }

    pub fn state(&self) -> JobState {
        self.lock().state
    }

    /// Resolves once the job has been asked to stop.
    pub async fn cancelled(&self) {
        self.cancel.cancelled().await;
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }

    /// [`Job::is_cancelled`] as an owned check, for solver work that cannot borrow the
    /// job (the exact reference solve).
    pub fn cancel_signal(&self) -> crate::budget::CancelSignal {
        let cancel = self.cancel.clone();
        crate::budget::CancelSignal::new(move || cancel.is_cancelled())
    }

    /// Resolves when a load has been submitted since the last wait (possibly one the EP
    /// has taken already: check [`Job::take_wake_ticket`]).
    pub async fn load_arrived(&self) {
        self.wake.notified().await;
    }

    /// Takes a place among the job's watchers, if it has one free.
    pub fn try_watch(&self) -> Option<WatchPermit> {
        let permit = self.watchers.clone().try_acquire_owned().ok()?;
        Some(WatchPermit { _permit: permit })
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
        // One best norm per view: a record's norms are the EP's best string measured in
        // its own units, `best`'s the answer (repaired, measured in world forces), which
        // differ in the last digits (1e-8 relative for the dual encoding's correction).
        // When both are of the same generation the record shows the answer's, as its
        // field docs say (`best_norm`: the answer as it stands).
        let progress = inner.progress.map(|mut record| {
            if let Some(best) = &inner.best
                && best.generation == record.generation
                && best.load_version == inner.load_version
            {
                record.best_norm = best.norm;
                record.best_normal_norm = best.normal_norm;
            }
            record
        });
        JobView {
            id: self.id.clone(),
            state: inner.state,
            online: self.online,
            created_unix_ms: self.created_unix_ms,
            generation: inner.progress.map_or(0, |record| record.generation),
            evaluations: inner.progress.map_or(0, |record| record.evaluations),
            load_version: inner.load_version,
            load: inner.load.clone(),
            progress,
            best: inner.best.clone(),
            solution: inner.solution.clone(),
            error: inner.error.clone(),
            limits_applied: self.config.limits_applied.clone(),
            links: self.links(),
        }
    }

    /// A new watcher's snapshot, its receiver for the events after it, and the `done`
    /// event if the job has finished.
    pub fn subscribe(&self) -> Subscription {
        let inner = self.lock();
        Subscription {
            events: self.events.subscribe(),
            snapshot: self.view_of(&inner),
            snapshot_id: inner.seq,
            done: inner.done.clone(),
        }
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
        let load_version = inner.load_version;
        self.publish(
            &mut inner,
            JobEvent::Progress {
                record: *record,
                load_version,
            },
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
        self.publish(
            &mut inner,
            JobEvent::Load {
                load_version: pending.version,
                generation,
                load,
            },
        );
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
        self.publish(
            &mut inner,
            JobEvent::Converged {
                load_version,
                generation,
                solution: solution.clone(),
            },
        );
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
        let (solution, error) = (inner.solution.clone(), inner.error.clone());
        inner.done = self.publish(
            &mut inner,
            JobEvent::Done {
                state,
                solution,
                error,
            },
        );
    }
}
