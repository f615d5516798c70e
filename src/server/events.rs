//! A job's event stream: the events a job publishes, and the `text/event-stream` each
//! watcher reads.
//!
//! A job publishes into a tokio broadcast channel, serialising each event once; every
//! watcher has its own receiver. A watcher that falls further behind than the channel
//! holds skips events and is told how many (`lagged`), so a slow client never slows the
//! solver or the other watchers. Streams end after `done`, or with a `shutdown` event
//! when the server stops.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use axum::response::sse::Event;
use futures::Stream;
use serde::Serialize;
use tokio::sync::broadcast::{self, error::RecvError};
use tokio_util::sync::CancellationToken;

use crate::ep::GenerationRecord;
use crate::model::LoadInput;
use crate::solution::Solution;

use super::jobs::{Job, JobState};
use super::metrics::Metrics;

/// What an event says; its SSE `event:` name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    Snapshot,
    Progress,
    Load,
    Converged,
    Done,
    Lagged,
    Shutdown,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Snapshot => "snapshot",
            EventKind::Progress => "progress",
            EventKind::Load => "load",
            EventKind::Converged => "converged",
            EventKind::Done => "done",
            EventKind::Lagged => "lagged",
            EventKind::Shutdown => "shutdown",
        }
    }
}

/// One published event. `id` is the job's event sequence number: every published event
/// takes the next one, so a watcher can tell how many it skipped.
#[derive(Debug, Clone)]
pub struct JobEvent {
    pub id: u64,
    pub kind: EventKind,
    /// The generation of a `progress` event, for `?every=N` thinning.
    pub generation: Option<u64>,
    /// The JSON `data:` line, serialised once for all watchers.
    pub data: Arc<str>,
}

impl JobEvent {
    pub fn new(id: u64, kind: EventKind, generation: Option<u64>, data: &impl Serialize) -> Self {
        // These payloads are plain structs of numbers and strings: serialising cannot fail.
        let data = serde_json::to_string(data).unwrap_or_else(|_| "null".to_owned());
        JobEvent {
            id,
            kind,
            generation,
            data: data.into(),
        }
    }

    fn to_sse(&self) -> Event {
        Event::default()
            .id(self.id.to_string())
            .event(self.kind.name())
            .data(&*self.data)
    }
}

/// `progress`: the EP's record of one generation and the load it ran under.
#[derive(Debug, Serialize)]
pub struct ProgressData<'a> {
    #[serde(flatten)]
    pub record: &'a GenerationRecord,
    pub load_version: u64,
}

/// `load`: the EP took a new load; the generations after this one run under it.
#[derive(Debug, Serialize)]
pub struct LoadData<'a> {
    pub load_version: u64,
    /// The last generation run under the previous load.
    pub generation: u64,
    pub load: &'a LoadInput,
}

/// `converged`: the stop criterion was met for this load version.
#[derive(Debug, Serialize)]
pub struct ConvergedData<'a> {
    pub load_version: u64,
    pub generation: u64,
    pub solution: &'a Solution,
}

/// `done`: the job has finished; the stream ends after it.
#[derive(Debug, Serialize)]
pub struct DoneData<'a> {
    pub state: JobState,
    pub solution: Option<&'a Solution>,
    pub error: Option<&'a str>,
}

#[derive(Debug, Serialize)]
struct LaggedData {
    skipped: u64,
}

#[derive(Debug, Serialize)]
struct ShutdownData {
    detail: &'static str,
}

/// Counts a watcher in its job's and the server's open streams while it lives.
pub struct StreamGuard {
    job: Arc<Job>,
    metrics: Arc<Metrics>,
}

impl StreamGuard {
    /// Takes a place for one more watcher, if the job and the server have one.
    pub fn acquire(
        job: Arc<Job>,
        metrics: Arc<Metrics>,
        per_job: usize,
        total: usize,
    ) -> Option<StreamGuard> {
        if !take_place(metrics.open_streams_counter(), total) {
            return None;
        }
        if !take_place(job.watchers(), per_job) {
            metrics
                .open_streams_counter()
                .fetch_sub(1, Ordering::SeqCst);
            return None;
        }
        Some(StreamGuard { job, metrics })
    }
}

fn take_place(counter: &AtomicUsize, limit: usize) -> bool {
    counter
        .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |open| {
            (open < limit).then_some(open + 1)
        })
        .is_ok()
}

impl Drop for StreamGuard {
    fn drop(&mut self) {
        self.job.watchers().fetch_sub(1, Ordering::SeqCst);
        self.metrics
            .open_streams_counter()
            .fetch_sub(1, Ordering::SeqCst);
    }
}

/// A watcher's state between two polls of its stream.
struct Watcher {
    receiver: broadcast::Receiver<JobEvent>,
    /// Events ready to send, in order.
    ready: VecDeque<Event>,
    /// The id of the last event received (sent or thinned out).
    last_id: u64,
    every: u64,
    ended: bool,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
    _guard: StreamGuard,
}

/// The SSE stream of one watcher: `snapshot` first, then the job's events (progress
/// thinned to every `every`-th generation) until `done`, or `shutdown` when the server
/// stops. A watcher of a finished job gets the snapshot and the `done` event.
pub fn watch(
    job: Arc<Job>,
    every: u64,
    guard: StreamGuard,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
) -> impl Stream<Item = Result<Event, Infallible>> + Send + 'static {
    let (snapshot, receiver, done) = job.subscribe();
    let mut ready = VecDeque::from([snapshot.to_sse()]);
    let ended = done.is_some();
    ready.extend(done.map(|done| done.to_sse()));
    let watcher = Watcher {
        receiver,
        ready,
        last_id: snapshot.id,
        every: every.max(1),
        ended,
        shutdown,
        metrics,
        _guard: guard,
    };
    futures::stream::unfold(watcher, |mut watcher| async move {
        let event = watcher.next().await?;
        Some((Ok(event), watcher))
    })
}

impl Watcher {
    async fn next(&mut self) -> Option<Event> {
        loop {
            if let Some(event) = self.ready.pop_front() {
                self.metrics.event_sent();
                return Some(event);
            }
            if self.ended {
                return None;
            }
            let received = tokio::select! {
                biased;
                () = self.shutdown.cancelled() => {
                    self.ended = true;
                    let data = ShutdownData { detail: "the server is shutting down" };
                    let event = JobEvent::new(self.last_id, EventKind::Shutdown, None, &data);
                    self.ready.push_back(event.to_sse());
                    continue;
                }
                received = self.receiver.recv() => received,
            };
            match received {
                Ok(event) => self.accept(event),
                Err(RecvError::Lagged(skipped)) => {
                    // The skipped events are the `skipped` ids after the last one received;
                    // the lagged event takes the id of the last of them.
                    self.last_id += skipped;
                    self.metrics.events_skipped(skipped);
                    let data = LaggedData { skipped };
                    let event = JobEvent::new(self.last_id, EventKind::Lagged, None, &data);
                    self.ready.push_back(event.to_sse());
                }
                // The job was dropped without a `done` (it cannot be, but end cleanly).
                Err(RecvError::Closed) => self.ended = true,
            }
        }
    }

    fn accept(&mut self, event: JobEvent) {
        self.last_id = event.id;
        if event.kind == EventKind::Done {
            self.ended = true;
        }
        let thinned = event.kind == EventKind::Progress
            && event
                .generation
                .is_some_and(|generation| generation % self.every != 0);
        if !thinned {
            self.ready.push_back(event.to_sse());
        }
    }
}
