//! The job registry: every job the server knows, live ones and, for a while, finished
//! ones, and the runner tasks that drive the live ones.
//!
//! Finished jobs stay readable for the configured time and count, then are forgotten.
//! Runners are spawned on a [`TaskTracker`], so shutdown waits for them to return
//! instead of polling for the count of live jobs to reach zero.

use std::collections::hash_map::RandomState;
use std::collections::{HashMap, VecDeque};
use std::future::Future;
use std::hash::BuildHasher;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio_util::task::TaskTracker;

use crate::model::{Problem, ProblemInput};
use crate::request::SolverConfig;

use tracing::warn;

use super::config::Config;
use super::error::ApiError;
use super::feed::Feed;
use super::history::History;
use super::job::{Job, JobEvent, JobSpec, unix_ms_now};
use super::job_state::JobState;
use super::node::{NodeId, job_id};
use super::replay::Script;
use super::store::{AdmittedLimits, JobRecord, Store};

/// What the store keeps of a new job's request: the body as sent, the limits it was
/// admitted under and the seed it runs with.
pub struct Durable {
    pub body: Vec<u8>,
    pub limits: AdmittedLimits,
    pub seed: u64,
}

/// All jobs the server knows.
pub struct Jobs {
    table: Mutex<Table>,
    next: AtomicU64,
    hasher: RandomState,
    /// The first part of every id (`super::node`).
    node: NodeId,
    /// The runner of every job created, until it returns.
    runners: TaskTracker,
    retention: Duration,
    retained: usize,
    max_live: usize,
    /// The job memory budget (`Config::job_memory_bytes`).
    memory_budget: u64,
    /// Each job's event buffer and watcher bound.
    stream_buffer: usize,
    streams_per_job: usize,
    /// The job store (`--data-dir`), when the server keeps one.
    store: Option<Arc<Store>>,
}

#[derive(Default)]
struct Table {
    jobs: HashMap<String, Arc<Job>>,
    /// Finished jobs, oldest first, with when they finished.
    finished: VecDeque<(String, Instant)>,
    live: usize,
    /// Bytes each known job is counted for: a live job its run's estimate, a finished
    /// one its answer's; and their sum.
    held: HashMap<String, u64>,
    bytes: u64,
}

/// What a retained job is counted for: its answer (forces, residuals, evidence per
/// contact) and its record, generously; its event feed (kept for replay) and its
/// history come on top.
fn retained_bytes(contacts: usize) -> u64 {
    4096 + 512 * contacts as u64
}

/// The bytes a live job is counted for on top of its run's estimate, under `config`:
/// its event feed (`--stream-buffer` events) and the most its history can hold.
pub fn job_overhead_bytes(config: &Config) -> u64 {
    Feed::<JobEvent>::bytes(config.stream_buffer) + History::MAX_BYTES
}

/// One page of [`Jobs::list`]: newest first, and the serial to continue below.
pub struct Page {
    pub jobs: Vec<Arc<Job>>,
    pub next: Option<u64>,
}

impl Jobs {
    pub fn new(config: &Config, store: Option<Arc<Store>>) -> Jobs {
        Jobs {
            store,
            table: Mutex::default(),
            next: AtomicU64::new(1),
            hasher: RandomState::new(),
            node: config.node_id.clone(),
            runners: TaskTracker::new(),
            retention: config.retention,
            retained: config.jobs_retained,
            max_live: config.max_live_jobs,
            memory_budget: config.job_memory_bytes,
            stream_buffer: config.stream_buffer,
            streams_per_job: config.streams_per_job,
        }
    }

    fn lock(&self) -> MutexGuard<'_, Table> {
        self.table
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Registers a new job whose run is estimated at `bytes`, unless too many are alive
    /// or the job memory budget cannot hold it (finished jobs are forgotten oldest first
    /// to make room before that).
    ///
    /// With a store, the request (`durable`) is written and synced before the job is
    /// known: refused (503) when it cannot be, and nothing is left of it.
    pub fn create(
        &self,
        problem: Problem,
        input: ProblemInput,
        config: SolverConfig,
        (online, bytes): (bool, u64),
        durable: Option<Durable>,
    ) -> Result<Arc<Job>, ApiError> {
        let mut table = self.lock();
        if table.live >= self.max_live {
            return Err(ApiError::Overloaded("too many jobs are alive"));
        }
        // A live job is counted for its run, its feed and the most its history can hold.
        // The problem as sent is kept for the job's view (a shared link draws the
        // grasp from it), and counted at its JSON size.
        let input_bytes = serde_json::to_vec(&input).map_or(0, |json| json.len() as u64);
        let bytes = bytes.max(retained_bytes(problem.contacts().len()))
            + input_bytes
            + self.overhead_bytes();
        let mut forgotten = Vec::new();
        while table.bytes.saturating_add(bytes) > self.memory_budget
            && let Some((id, _)) = table.finished.pop_front()
        {
            Self::forget(&mut table, &id);
            forgotten.push(id);
        }
        if table.bytes.saturating_add(bytes) > self.memory_budget {
            drop(table);
            self.forget_stored(forgotten);
            return Err(ApiError::Overloaded(
                "the live jobs hold the server's job memory budget",
            ));
        }
        // Ids are unguessable enough to keep clients from stumbling on each other's jobs;
        // they are not a security boundary. The node id in front routes them to this
        // replica behind a proxy.
        let serial = self.next.fetch_add(1, Ordering::Relaxed);
        let id = job_id(&self.node, self.hasher.hash_one(serial));
        let spec = JobSpec {
            id: id.clone(),
            serial,
            problem,
            input: Arc::new(input),
            input_bytes,
            config,
            online,
            created_unix_ms: unix_ms_now(),
            from_store: false,
        };
        if let (Some(store), Some(durable)) = (&self.store, durable) {
            // Under the table's lock: a place counted is a place taken, and a write is
            // milliseconds (one synced transaction).
            store.create_job(&JobRecord {
                id: id.clone(),
                serial,
                created_unix_ms: spec.created_unix_ms,
                online,
                body: durable.body,
                limits: durable.limits,
                seed: durable.seed,
            })?;
        }
        let job = Arc::new(Job::new(
            spec,
            (self.stream_buffer, self.streams_per_job),
            self.store.clone(),
            Script::default(),
        ));
        table.jobs.insert(id.clone(), job.clone());
        table.held.insert(id, bytes);
        table.bytes += bytes;
        table.live += 1;
        drop(table);
        self.forget_stored(forgotten);
        tokio::spawn(job.relay());
        Ok(job)
    }

    /// A job read back from the store, under its id: live (its runner is the caller's
    /// to start) or finished at `finished_unix_ms` (kept until its retention ends, or
    /// forgotten at once when it has).
    pub fn restore(&self, job: Arc<Job>, bytes: u64, finished_unix_ms: Option<u64>) {
        self.next.fetch_max(job.serial + 1, Ordering::Relaxed);
        let mut table = self.lock();
        let id = job.id.clone();
        let finished_at = finished_unix_ms.map(|finished| {
            let ago = Duration::from_millis(unix_ms_now().saturating_sub(finished));
            Instant::now().checked_sub(ago).unwrap_or_else(Instant::now)
        });
        let relay = job.relay();
        table.jobs.insert(id.clone(), job);
        table.held.insert(id.clone(), bytes);
        table.bytes += bytes;
        match finished_at {
            Some(at) => {
                let place = table.finished.partition_point(|(_, other)| *other <= at);
                table.finished.insert(place, (id, at));
                let forgotten = self.prune_locked(&mut table, Instant::now());
                drop(table);
                self.forget_stored(forgotten);
            }
            None => {
                table.live += 1;
                drop(table);
            }
        }
        tokio::spawn(relay);
    }

    /// The store, when the server keeps one.
    pub fn store(&self) -> Option<&Arc<Store>> {
        self.store.as_ref()
    }

    /// Stream bounds of each job: its event buffer and its watchers.
    pub fn stream_bounds(&self) -> (usize, usize) {
        (self.stream_buffer, self.streams_per_job)
    }

    /// What a job is counted for in the memory budget (see [`Jobs::create`]).
    pub fn bytes_of(&self, run_bytes: u64, contacts: usize, input_bytes: u64) -> u64 {
        run_bytes.max(retained_bytes(contacts)) + input_bytes + self.overhead_bytes()
    }

    /// Whether every job restored from the store stands where it stood.
    pub fn all_restored(&self) -> bool {
        self.lock().jobs.values().all(|job| job.is_restored())
    }

    /// Deletes from the store the jobs forgotten here.
    fn forget_stored(&self, ids: Vec<String>) {
        let Some(store) = &self.store else { return };
        for id in ids {
            if let Err(error) = store.forget(&id) {
                // Read back at the next start and forgotten then, its retention passed.
                warn!(job = %id, %error, "a forgotten job could not be deleted from the store");
            }
        }
    }

    fn feed_bytes(&self) -> u64 {
        Feed::<JobEvent>::bytes(self.stream_buffer)
    }

    /// What a live job is counted for besides its run: see [`job_overhead_bytes`].
    fn overhead_bytes(&self) -> u64 {
        Feed::<JobEvent>::bytes(self.stream_buffer) + History::MAX_BYTES
    }

    /// Known jobs in `states` (all when empty), newest first, from below the serial
    /// `before`, at most `limit`; `next` is set when more follow.
    pub fn list(&self, states: &[JobState], before: Option<u64>, limit: usize) -> Page {
        let mut jobs: Vec<Arc<Job>> = self
            .lock()
            .jobs
            .values()
            .filter(|job| before.is_none_or(|before| job.serial < before))
            .cloned()
            .collect();
        jobs.sort_unstable_by_key(|job| std::cmp::Reverse(job.serial));
        let mut page = Vec::with_capacity(limit.min(jobs.len()));
        let mut more = false;
        for job in jobs {
            if !states.is_empty() && !states.contains(&job.state()) {
                continue;
            }
            if page.len() == limit {
                more = true;
                break;
            }
            page.push(job);
        }
        let next = if more {
            page.last().map(|job| job.serial)
        } else {
            None
        };
        Page { jobs: page, next }
    }

    fn forget(table: &mut Table, id: &str) {
        table.jobs.remove(id);
        if let Some(bytes) = table.held.remove(id) {
            table.bytes = table.bytes.saturating_sub(bytes);
        }
    }

    /// Runs a job's runner in the background; shutdown waits for it.
    pub fn spawn_runner(&self, runner: impl Future<Output = ()> + Send + 'static) {
        self.runners.spawn(runner);
    }

    pub fn get(&self, id: &str) -> Option<Arc<Job>> {
        self.lock().jobs.get(id).cloned()
    }

    /// Moves a finished job to the retention queue and forgets the oldest beyond limits.
    pub fn retire(&self, id: &str) {
        let mut guard = self.lock();
        let table = &mut *guard;
        table.live = table.live.saturating_sub(1);
        if let Some(job) = table.jobs.get(id) {
            let retained = retained_bytes(job.problem.contacts().len())
                + job.input_bytes
                + self.feed_bytes()
                + job.history_bytes();
            if let Some(held) = table.held.get_mut(id) {
                table.bytes = table.bytes.saturating_sub(*held) + retained;
                *held = retained;
            }
        }
        table.finished.push_back((id.to_owned(), Instant::now()));
        let forgotten = self.prune_locked(table, Instant::now());
        drop(guard);
        self.forget_stored(forgotten);
    }

    /// Forgets finished jobs past the retention time or count.
    pub fn prune(&self) {
        let mut table = self.lock();
        let forgotten = self.prune_locked(&mut table, Instant::now());
        drop(table);
        self.forget_stored(forgotten);
    }

    /// Forgets finished jobs past the retention time or count; returns their ids.
    fn prune_locked(&self, table: &mut Table, now: Instant) -> Vec<String> {
        let mut forgotten = Vec::new();
        while let Some((id, finished_at)) = table.finished.front() {
            let expired = now.duration_since(*finished_at) >= self.retention;
            if table.finished.len() <= self.retained && !expired {
                break;
            }
            let id = id.clone();
            table.finished.pop_front();
            Self::forget(table, &id);
            forgotten.push(id);
        }
        forgotten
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

    /// Cancels every live job (shutdown without a store).
    pub fn cancel_all(&self) {
        let jobs: Vec<Arc<Job>> = self.lock().jobs.values().cloned().collect();
        for job in jobs {
            let _ = job.request_cancel();
        }
    }

    /// Waits until every runner has returned (each job has finished and published
    /// `done`), or `limit` passes.
    pub async fn wait_finished(&self, limit: Duration) {
        // Closing only lets `wait` return once the runners are done; a runner spawned
        // after it is still waited for.
        self.runners.close();
        let _ = tokio::time::timeout(limit, self.runners.wait()).await;
    }
}
