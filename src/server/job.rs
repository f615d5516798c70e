//! One job's shared state, the commands that reach its solver (new load, cancel), and
//! the plain events it announces to its watchers.
//!
//! A [`Job`] is shared by its runner (see [`super::runner`]), the handlers and the
//! watchers. Its events go into its [`Feed`], a ring of the last events that watchers
//! read at their own pace; its [`History`] keeps the convergence curve. The EP thread's
//! per-generation work (a record into the history and the feed) takes neither the
//! state lock nor anything a watcher waits on; the rarer changes (a load taken,
//! convergence, the end) take the state lock, then the history's, then publish, and a
//! subscriber takes the same locks in the same order, so that it gets a snapshot and
//! then exactly the events after it. Its channels, cancellation and wake-up stay
//! private: callers say what they mean ([`Job::cancelled`], [`Job::load_arrived`],
//! [`Job::try_watch`]). Events are domain data; `events` alone turns them into
//! server-sent events.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore};
use tokio_util::sync::CancellationToken;
use tracing::warn;

use crate::ep::{GenerationRecord, Next};
use crate::model::{Load, LoadInput, Problem, ProblemInput};
use crate::request::SolverConfig;
use crate::solution::Solution;

use super::error::ApiError;
use super::feed::Feed;
use super::history::{Answer, History};
use super::job_state::{Best, JobSolver, JobState, JobView, Links, Outcome};
use super::replay::{Cue, Script, ScriptedLoad};
use super::store::{FinalRecord, LoadRecord, Store};
use super::workers::{Ticket, Workers};

/// The milliseconds since the Unix epoch, now.
pub fn unix_ms_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| {
            u64::try_from(since.as_millis()).unwrap_or(u64::MAX)
        })
}

/// What a job is made of, whether created by a request or restored from the store.
pub struct JobSpec {
    pub id: String,
    pub serial: u64,
    pub problem: Problem,
    pub input: Arc<ProblemInput>,
    pub input_bytes: u64,
    pub config: SolverConfig,
    pub online: bool,
    pub created_unix_ms: u64,
    /// Read back from the store at start (not created by a request of this process).
    pub from_store: bool,
}

/// What a job announces, as plain data, cheap to copy: a generation's record inline,
/// the rarer events behind an `Arc` shared by every watcher.
#[derive(Debug, Clone)]
pub enum JobEvent {
    /// The EP ran a generation under the load `load_version`.
    Progress {
        record: GenerationRecord,
        load_version: u64,
    },
    Notable(Arc<Notable>),
}

/// The events that change what a job is doing.
#[derive(Debug)]
pub enum Notable {
    /// The EP took a new load; the generations after `generation` (the last one run
    /// under the previous load) run under it.
    Load {
        load_version: u64,
        generation: u64,
        load: LoadInput,
        /// Its certified optimum, when the PUT solved it.
        optimum: Option<Answer>,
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

impl JobEvent {
    /// The generation of a `progress` event, for `?every=N` thinning.
    pub fn progress_generation(&self) -> Option<u64> {
        match self {
            JobEvent::Progress { record, .. } => Some(record.generation),
            JobEvent::Notable(_) => None,
        }
    }

    pub fn is_done(&self) -> bool {
        matches!(self, JobEvent::Notable(notable) if matches!(**notable, Notable::Done { .. }))
    }
}

/// What a new watcher starts from.
pub struct Subscription {
    /// The job as of the event `snapshot_id`.
    pub snapshot: JobView,
    /// Its convergence history as of the same event.
    pub history: History,
    /// The id of the last event the snapshot reflects (for a finished job, the one
    /// before its `done`, which follows).
    pub snapshot_id: u64,
    pub feed: Arc<Feed<JobEvent>>,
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
    /// Its certified optimum, when the handler solved it.
    optimum: Option<Answer>,
    /// That exact answer itself when it is the EP's reference too (the job's friction
    /// model is the cone, as the EP's): the EP takes it instead of solving it again.
    reference: Option<Solution>,
    /// The admission a parked job needs to run again.
    ticket: Option<Ticket>,
}

/// The admission of a load not yet submitted ([`Job::reserve_load`]): dropped, it frees
/// its place.
#[derive(Debug)]
pub struct LoadReservation {
    ticket: Option<Ticket>,
}

/// A job, shared by its runner, the handlers and the watchers.
pub struct Job {
    pub id: String,
    /// Its place in creation order (the list's order and cursor).
    pub serial: u64,
    pub online: bool,
    /// The grasp and settings it was created with (the contacts never change).
    pub problem: Problem,
    /// The problem as the client sent it (its load is the job's first), for the view.
    pub input: Arc<ProblemInput>,
    /// Its size as JSON, counted in the job memory budget.
    pub input_bytes: u64,
    pub config: SolverConfig,
    created_unix_ms: u64,
    /// Read back from the store at start: its run's events before the restart are
    /// published again, under the same ids.
    pub from_store: bool,
    cancel: CancellationToken,
    /// Cancelled once the job has finished (its `done` is published).
    finished: CancellationToken,
    /// Wakes a parked runner when a load arrives.
    wake: Notify,
    /// A load waits in `Inner::pending`: the EP checks this before each generation
    /// instead of taking the state lock.
    load_waiting: AtomicBool,
    feed: Arc<Feed<JobEvent>>,
    history: Mutex<History>,
    /// One permit per watcher the job may have at once.
    watchers: Arc<Semaphore>,
    inner: Mutex<Inner>,
    /// The job store, when the server keeps one (`--data-dir`): what changes the run is
    /// written there before it is acknowledged.
    journal: Option<Arc<Store>>,
    /// What a restored job must redo before it is live again (empty for a new job).
    /// Taken before `inner` when both are.
    script: Mutex<Script>,
    /// The script is not yet played through: the EP looks at it before each
    /// generation (without its lock otherwise).
    replaying: AtomicBool,
    /// Cancelled once the job stands where it stood before the restart (at once for
    /// a job created here).
    restored: CancellationToken,
}

struct Inner {
    state: JobState,
    /// The version the next accepted load takes.
    next_load_version: u64,
    load: LoadInput,
    best: Option<Best>,
    solution: Option<Solution>,
    error: Option<String>,
    pending: Option<PendingLoad>,
}

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding one of these locks cannot leave the state half-updated in a
    // way that matters more than losing the job, so carry on with the data as it is.
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Job {
    /// A queued job; its feed keeps the last `buffer` events, `max_watchers` watch at
    /// once; `journal` is the store it writes to, `script` what it must replay first.
    pub(super) fn new(
        spec: JobSpec,
        (buffer, max_watchers): (usize, usize),
        journal: Option<Arc<Store>>,
        script: Script,
    ) -> Job {
        let JobSpec {
            id,
            serial,
            problem,
            input,
            input_bytes,
            config,
            online,
            created_unix_ms,
            from_store,
        } = spec;
        let load = problem.load().to_input();
        let restored = CancellationToken::new();
        let replaying = !(script.is_spent() && script.target() == 0);
        if !replaying {
            restored.cancel();
        }
        Job {
            id,
            serial,
            online,
            problem,
            input,
            input_bytes,
            config,
            created_unix_ms,
            from_store,
            journal,
            script: Mutex::new(script),
            replaying: AtomicBool::new(replaying),
            restored,
            cancel: CancellationToken::new(),
            finished: CancellationToken::new(),
            wake: Notify::new(),
            load_waiting: AtomicBool::new(false),
            feed: Arc::new(Feed::new(buffer)),
            history: Mutex::new(History::new(load.clone())),
            watchers: Arc::new(Semaphore::new(max_watchers.min(Semaphore::MAX_PERMITS))),
            inner: Mutex::new(Inner {
                state: JobState::Queued,
                next_load_version: 1,
                load,
                best: None,
                solution: None,
                error: None,
                pending: None,
            }),
        }
    }

    /// A job that had finished before the restart, as it ended: its answer, history and
    /// `done` event (under the id it had) from the store.
    pub(super) fn finished_from(
        spec: JobSpec,
        bounds: (usize, usize),
        state: JobState,
        record: FinalRecord,
    ) -> Job {
        let job = Job::new(spec, bounds, None, Script::default());
        let mut inner = job.lock();
        let mut history = lock(&job.history);
        *history = record.history.with_latest(record.latest);
        if let Some(load) = history.loads.back() {
            inner.load = load.load.clone();
        }
        inner.state = state;
        inner.solution = record.solution.clone();
        inner.error = record.error.clone();
        inner.best = record.best;
        job.feed.resume_after(record.done_id.saturating_sub(1));
        job.announce(Notable::Done {
            state,
            solution: record.solution,
            error: record.error,
        });
        drop(history);
        drop(inner);
        job.finished.cancel();
        job
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        lock(&self.inner)
    }

    /// A restored job's load versions go on from `next_version`; `pending`, a load
    /// accepted before the restart and not yet taken, waits for the EP again.
    pub(super) fn resume_loads(
        &self,
        next_version: u64,
        pending: Option<(u64, Load, Answer, Option<Solution>)>,
    ) {
        let mut inner = self.lock();
        inner.next_load_version = next_version;
        if let Some((version, load, optimum, reference)) = pending {
            inner.pending = Some(PendingLoad {
                load,
                version,
                optimum: Some(optimum),
                reference,
                ticket: None,
            });
            self.load_waiting.store(true, Ordering::Release);
        }
    }

    pub fn is_restored(&self) -> bool {
        self.restored.is_cancelled()
    }

    /// Whether the job writes to a store.
    pub fn is_durable(&self) -> bool {
        self.journal.is_some()
    }

    /// Why the replay of a restored job failed, if it did.
    pub fn replay_failure(&self) -> Option<String> {
        let script = lock(&self.script);
        if let Some(reason) = &script.diverged {
            return Some(reason.clone());
        }
        if let Some(next) = script.loads.front() {
            return Some(format!(
                "the replay ended before generation {}, where load version {} took effect: \
                 this server's solver does not reproduce the stored run",
                next.generation, next.version
            ));
        }
        let at = lock(&self.history)
            .latest()
            .map_or(0, |record| record.generation);
        (at < script.target()).then(|| {
            format!(
                "the replay ended at generation {at}, before generation {} where the job \
                 stood: this server's solver does not reproduce the stored run",
                script.target()
            )
        })
    }

    /// Marks the job restored once its script is spent and its run has reached the
    /// generation it stood at.
    fn note_position(&self, script: &Script, generation: u64) {
        if script.is_spent() && generation >= script.target() {
            self.mark_restored();
        }
    }

    fn mark_restored(&self) {
        self.replaying.store(false, Ordering::Release);
        self.restored.cancel();
    }

    /// The task that wakes this job's watchers; it returns once the job has finished.
    pub fn relay(&self) -> impl Future<Output = ()> + Send + 'static {
        self.feed.clone().relay()
    }

    /// The state as clients see it: a job asked to stop is `cancelling` until it has.
    fn state_of(&self, inner: &Inner) -> JobState {
        if !inner.state.is_finished() && self.cancel.is_cancelled() {
            JobState::Cancelling
        } else {
            inner.state
        }
    }

    pub fn state(&self) -> JobState {
        self.state_of(&self.lock())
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

    /// Resolves once the job has finished.
    pub async fn finished(&self) {
        self.finished.cancelled().await;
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
            history: format!("{this}/history"),
            this,
        }
    }

    pub fn view(&self) -> JobView {
        let inner = self.lock();
        let history = lock(&self.history);
        self.view_of(&inner, &history)
    }

    fn view_of(&self, inner: &Inner, history: &History) -> JobView {
        // One best norm per view: a record's norms are the EP's best string measured in
        // its own units, `best`'s the answer (repaired, measured in world forces), which
        // differ in the last digits (1e-8 relative for the dual encoding's correction).
        // When both are of the same generation the record shows the answer's, as its
        // field docs say (`best_norm`: the answer as it stands).
        let progress = history.latest().map(|mut record| {
            if let Some(best) = &inner.best
                && best.generation == record.generation
                && best.load_version == history.load_version()
            {
                record.best_norm = best.norm;
                record.best_normal_norm = best.normal_norm;
            }
            record
        });
        JobView {
            id: self.id.clone(),
            state: self.state_of(inner),
            online: self.online,
            created_unix_ms: self.created_unix_ms,
            generation: progress.map_or(0, |record| record.generation),
            evaluations: progress.map_or(0, |record| record.evaluations),
            load_version: history.load_version(),
            load: inner.load.clone(),
            problem: self.input.clone(),
            solver: JobSolver::of(&self.config),
            progress,
            best: inner.best.clone(),
            solution: inner.solution.clone(),
            error: inner.error.clone(),
            limits_applied: self.config.limits_applied.clone(),
            links: self.links(),
        }
    }

    /// The convergence history as it stands.
    pub fn history(&self) -> History {
        lock(&self.history).clone()
    }

    /// The bytes the history holds now.
    pub fn history_bytes(&self) -> u64 {
        lock(&self.history).bytes()
    }

    /// A new watcher's snapshot, with the history, and the feed it reads on from.
    pub fn subscribe(&self) -> Subscription {
        let inner = self.lock();
        let history = lock(&self.history);
        let head = self.feed.head();
        let snapshot = self.view_of(&inner, &history);
        let snapshot_id = if inner.state.is_finished() {
            head.saturating_sub(1)
        } else {
            head
        };
        Subscription {
            snapshot,
            history: history.clone(),
            snapshot_id,
            feed: self.feed.clone(),
        }
    }

    /// The feed alone, for a watcher resuming after an event it has seen.
    pub fn feed(&self) -> Arc<Feed<JobEvent>> {
        self.feed.clone()
    }

    fn announce(&self, notable: Notable) -> u64 {
        let last = matches!(notable, Notable::Done { .. });
        self.feed
            .publish(JobEvent::Notable(Arc::new(notable)), last)
    }

    pub fn set_running(&self) {
        let mut inner = self.lock();
        if !inner.state.is_finished() {
            inner.state = JobState::Running;
        }
    }

    /// The EP thread, after each generation: O(1), without the state lock. `optimum`
    /// gives the current load's certified optimum; it is asked only while the history
    /// lacks it (the first generations of the job's first load).
    pub fn record_progress(
        &self,
        record: &GenerationRecord,
        optimum: impl FnOnce() -> Option<Answer>,
    ) {
        let mut history = lock(&self.history);
        if !history.has_optimum()
            && let Some(optimum) = optimum()
        {
            history.note_optimum(optimum);
        }
        history.observe(record);
        let load_version = history.load_version();
        // Published while the history is held, so that a subscriber's snapshot and
        // history agree with the feed's head.
        self.feed.publish(
            JobEvent::Progress {
                record: *record,
                load_version,
            },
            false,
        );
        drop(history);
        if self.replaying.load(Ordering::Acquire) {
            let script = lock(&self.script);
            self.note_position(&script, record.generation);
        }
    }

    /// What the EP does before the generation after `generation`: stop when cancelled,
    /// take a restored job's next load when its generation has come (or stop when the
    /// replay has diverged), else take a load accepted since the last generation.
    pub fn next_step(&self, generation: u64) -> Next {
        if self.is_cancelled() {
            return Next::Stop;
        }
        if self.replaying.load(Ordering::Acquire) {
            let mut script = lock(&self.script);
            match script.cue(generation) {
                Cue::Continue => return Next::Continue,
                Cue::Load(load) => {
                    let next = self.take_scripted(*load);
                    self.note_position(&script, generation);
                    return next;
                }
                Cue::Cancel | Cue::Diverged => {
                    self.cancel.cancel();
                    return Next::Stop;
                }
                Cue::Live => self.note_position(&script, generation),
            }
        }
        match self.take_pending_load(generation) {
            Some((load, Some(reference))) => Next::LoadSolved(load, Box::new(reference)),
            Some((load, None)) => Next::Load(load),
            None => Next::Continue,
        }
    }

    /// Takes a restored job's load again, announcing it as it was announced.
    fn take_scripted(&self, scripted: ScriptedLoad) -> Next {
        let mut inner = self.lock();
        self.start_load(
            &mut inner,
            scripted.version,
            &scripted.load,
            scripted.optimum,
        );
        match scripted.reference {
            Some(reference) => Next::LoadSolved(scripted.load, Box::new(reference)),
            None => Next::Load(scripted.load),
        }
    }

    /// The EP takes `load`: the view, the history and the watchers learn it.
    fn start_load(&self, inner: &mut Inner, version: u64, load: &Load, optimum: Option<Answer>) {
        inner.load = load.to_input();
        let load = inner.load.clone();
        let mut history = lock(&self.history);
        let generation = history.latest().map_or(0, |record| record.generation);
        history.start_load(version, generation, load.clone(), optimum);
        self.announce(Notable::Load {
            load_version: version,
            generation,
            load,
            optimum,
        });
    }

    /// Takes a load accepted since the last generation (the run is at `generation`),
    /// announcing it. Called before every generation: one atomic load unless a load
    /// waits. With a store, the generation is written first: a load whose generation
    /// cannot be written (a full disk) waits for the next generation, so that a replay
    /// takes it exactly where this run did.
    fn take_pending_load(&self, generation: u64) -> Option<(Load, Option<Solution>)> {
        if !self.load_waiting.load(Ordering::Acquire) {
            return None;
        }
        let mut inner = self.lock();
        self.load_waiting.store(false, Ordering::Release);
        let pending = inner.pending.take()?;
        if let Some(store) = &self.journal
            && let Err(error) = store.load_taken(&self.id, pending.version, generation)
        {
            warn!(job = %self.id, %error, "a new load waits: its generation could not be stored");
            inner.pending = Some(pending);
            self.load_waiting.store(true, Ordering::Release);
            return None;
        }
        self.start_load(&mut inner, pending.version, &pending.load, pending.optimum);
        Some((pending.load, pending.reference))
    }

    pub fn record_best(&self, solution: &Solution, generation: u64) {
        let load_version = lock(&self.history).load_version();
        let mut inner = self.lock();
        inner.best = Some(Best::of(solution, load_version, generation));
    }

    pub fn record_converged(&self, solution: &Solution, generation: u64) {
        let mut inner = self.lock();
        let mut history = lock(&self.history);
        let load_version = history.load_version();
        inner.best = Some(Best::of(solution, load_version, generation));
        history.converged(generation, solution);
        self.announce(Notable::Converged {
            load_version,
            generation,
            solution: solution.clone(),
        });
    }
    /// Parks an online job after convergence at `generation`, unless a load arrived
    /// meanwhile or a restored job's next load is due here (then the EP must evolve on
    /// and this returns false). With a store, where it parked is written (where a
    /// restore of it stops replaying).
    pub fn park(&self, generation: u64) -> bool {
        let was_replaying = self.replaying.load(Ordering::Acquire);
        if was_replaying {
            let mut script = lock(&self.script);
            if script.load_due_at_convergence(generation) {
                return false;
            }
            if script.diverged.is_some() {
                // The next generation's check stops the run; the runner fails the job.
                self.cancel.cancel();
                return false;
            }
            if script.loads.is_empty() && script.cancel_at.take().is_some() {
                // Cancelled while parked here: the parked runner sees it at once.
                self.cancel.cancel();
            }
            self.note_position(&script, generation);
        }
        let mut inner = self.lock();
        if inner.pending.is_some() {
            return false;
        }
        inner.state = JobState::Converged;
        drop(inner);
        if !was_replaying
            && let Some(store) = &self.journal
            && let Err(error) = store.parked(&self.id, generation)
        {
            // Not acknowledged to anyone: a restore replays on to convergence anyway.
            warn!(job = %self.id, %error, "where the job parked could not be stored");
        }
        true
    }

    /// Takes the admission a parked job was woken with, if a load is waiting.
    pub fn take_wake_ticket(&self) -> Option<Option<Ticket>> {
        let mut inner = self.lock();
        let pending = inner.pending.as_mut()?;
        Some(pending.ticket.take())
    }

    /// The admission a new load needs, taken before any work is done for it (the
    /// PUT's exact solve): a parked job needs a worker again, so it is admitted like new
    /// work (503 when full); a running one takes the load at its next generation.
    pub fn reserve_load(&self, workers: &Workers) -> Result<LoadReservation, ApiError> {
        let inner = self.lock();
        self.refuse_if_finished(&inner)?;
        let ticket = if inner.state == JobState::Converged {
            Some(workers.try_admit().ok_or(ApiError::Overloaded(
                "every worker is busy and the queue is full",
            ))?)
        } else {
            None
        };
        Ok(LoadReservation { ticket })
    }

    /// Accepts a new load with the admission [`Job::reserve_load`] took. A running job
    /// takes it at its next generation; a parked one runs again. `optimum` is the load's
    /// certified optimum, when the caller solved it: the history marks the load change
    /// with it; `reference`, the same answer as the EP's reference, spares the EP the
    /// solve.
    /// With a store, the load as sent (`body`) and its answer (`optimum_json`) are
    /// written first: refused (503) when they cannot be, nothing changed.
    #[allow(clippy::too_many_arguments)]
    pub fn submit_load(
        &self,
        (load, body): (Load, &[u8]),
        optimum: Option<Answer>,
        optimum_json: String,
        reference: Option<Solution>,
        reservation: LoadReservation,
        workers: &Workers,
    ) -> Result<u64, ApiError> {
        let mut inner = self.lock();
        self.refuse_if_finished(&inner)?;
        if let Some(store) = &self.journal {
            let record = LoadRecord {
                version: inner.next_load_version,
                body: body.to_vec(),
                optimum: optimum_json,
                generation: None,
            };
            store.accept_load(&self.id, &record)?;
        }
        let ticket = if inner.state == JobState::Converged {
            // Parked since the reservation was taken (rare): admit now.
            let ticket = match reservation.ticket {
                Some(ticket) => ticket,
                None => workers.try_admit().ok_or(ApiError::Overloaded(
                    "every worker is busy and the queue is full",
                ))?,
            };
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
            optimum,
            reference,
            ticket,
        });
        self.load_waiting.store(true, Ordering::Release);
        drop(inner);
        self.wake.notify_one();
        Ok(version)
    }

    /// Asks the job to stop; the solver stops within one generation.
    /// With a store, the cancel and the generation it found the job at are written
    /// first: refused (503) when they cannot be.
    pub fn request_cancel(&self) -> Result<(), ApiError> {
        let inner = self.lock();
        self.refuse_if_finished(&inner)?;
        if let Some(store) = &self.journal
            && !self.cancel.is_cancelled()
        {
            let generation = lock(&self.history)
                .latest()
                .map_or(0, |record| record.generation);
            store.cancel(&self.id, generation)?;
        }
        self.cancel.cancel();
        Ok(())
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
        self.load_waiting.store(false, Ordering::Release);
        let mut history = lock(&self.history);
        if let Some(solution) = &solution {
            let generation = history.latest().map_or(0, |record| record.generation);
            inner.best = Some(Best::of(solution, history.load_version(), generation));
        }
        history.finish(solution.as_ref());
        inner.solution = solution;
        inner.error = error;
        let (solution, error) = (inner.solution.clone(), inner.error.clone());
        if let Some(store) = &self.journal {
            let record = FinalRecord {
                solution: solution.clone(),
                error: error.clone(),
                best: inner.best.clone(),
                history: history.clone(),
                latest: history.latest(),
                done_id: self.feed.head() + 1,
            };
            if let Err(error) = store.finish(&self.id, state.name(), unix_ms_now(), &record) {
                // Nobody was promised it: a restart replays the job to its end again.
                warn!(job = %self.id, %error, "the job's end could not be stored");
            }
        }
        self.announce(Notable::Done {
            state,
            solution,
            error,
        });
        drop(history);
        drop(inner);
        self.mark_restored();
        self.finished.cancel();
    }
}
