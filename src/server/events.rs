//! A job's event stream: how its events read as server-sent events, and the
//! `text/event-stream` each watcher reads.
//!
//! A job publishes plain events into a tokio broadcast channel; every watcher has its
//! own receiver and turns each event into its `event:`, `id:` and JSON `data:` lines
//! here, the one place that knows the wire format. A watcher that falls further behind
//! than the channel holds skips events and is told how many (`lagged`), so a slow client
//! never slows the solver or the other watchers. Streams end after `done`, or with a
//! `shutdown` event when the server stops.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::Arc;

use axum::response::sse::Event;
use futures::Stream;
use serde::Serialize;
use tokio::sync::broadcast::{self, error::RecvError};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_util::sync::CancellationToken;

use crate::ep::GenerationRecord;
use crate::model::LoadInput;
use crate::solution::Solution;

use super::job::{Job, JobEvent, Published, WatchPermit};
use super::job_state::JobState;
use super::metrics::{GaugeGuard, Metrics};

/// What an event says; its SSE `event:` name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EventKind {
    Snapshot,
    Progress,
    Load,
    Converged,
    Done,
    Lagged,
    Shutdown,
}

impl EventKind {
    fn name(self) -> &'static str {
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

/// `progress`: the EP's record of one generation and the load it ran under.
#[derive(Debug, Serialize)]
struct ProgressData<'a> {
    #[serde(flatten)]
    record: &'a GenerationRecord,
    load_version: u64,
}

/// `load`: the EP took a new load; the generations after this one run under it.
#[derive(Debug, Serialize)]
struct LoadData<'a> {
    load_version: u64,
    /// The last generation run under the previous load.
    generation: u64,
    load: &'a LoadInput,
}

/// `converged`: the stop criterion was met for this load version.
#[derive(Debug, Serialize)]
struct ConvergedData<'a> {
    load_version: u64,
    generation: u64,
    solution: &'a Solution,
}

/// `done`: the job has finished; the stream ends after it.
#[derive(Debug, Serialize)]
struct DoneData<'a> {
    state: JobState,
    solution: Option<&'a Solution>,
    error: Option<&'a str>,
}

#[derive(Debug, Serialize)]
struct LaggedData {
    skipped: u64,
}

#[derive(Debug, Serialize)]
struct ShutdownData {
    detail: &'static str,
}

/// One SSE event with its JSON `data:` line.
fn sse(id: u64, kind: EventKind, data: &impl Serialize) -> Event {
    // These payloads are plain structs of numbers and strings: serialising cannot fail.
    let data = serde_json::to_string(data).unwrap_or_else(|_| "null".to_owned());
    Event::default()
        .id(id.to_string())
        .event(kind.name())
        .data(data)
}

/// A job's event as the stream sends it.
fn to_sse(published: &Published) -> Event {
    let id = published.id;
    match &*published.event {
        JobEvent::Progress {
            record,
            load_version,
        } => {
            let data = ProgressData {
                record,
                load_version: *load_version,
            };
            sse(id, EventKind::Progress, &data)
        }
        JobEvent::Load {
            load_version,
            generation,
            load,
        } => {
            let data = LoadData {
                load_version: *load_version,
                generation: *generation,
                load,
            };
            sse(id, EventKind::Load, &data)
        }
        JobEvent::Converged {
            load_version,
            generation,
            solution,
        } => {
            let data = ConvergedData {
                load_version: *load_version,
                generation: *generation,
                solution,
            };
            sse(id, EventKind::Converged, &data)
        }
        JobEvent::Done {
            state,
            solution,
            error,
        } => {
            let data = DoneData {
                state: *state,
                solution: solution.as_ref(),
                error: error.as_deref(),
            };
            sse(id, EventKind::Done, &data)
        }
    }
}

/// The server's bound on event streams open at once.
pub struct Streams {
    open: Arc<Semaphore>,
}

/// A watcher's places, in its job's watchers and the server's streams, and its count in
/// the open-streams gauge; all given back when the stream ends.
pub struct StreamPlace {
    _job: WatchPermit,
    _server: OwnedSemaphorePermit,
    _gauge: GaugeGuard,
}

impl Streams {
    pub fn new(max_streams: usize) -> Streams {
        Streams {
            open: Arc::new(Semaphore::new(max_streams.min(Semaphore::MAX_PERMITS))),
        }
    }

    /// Takes a place for one more watcher of `job`, if the server and the job have one.
    pub fn open(&self, job: &Job, metrics: &Metrics) -> Option<StreamPlace> {
        let server = self.open.clone().try_acquire_owned().ok()?;
        let job = job.try_watch()?;
        Some(StreamPlace {
            _job: job,
            _server: server,
            _gauge: metrics.stream_opened(),
        })
    }
}

/// A watcher's state between two polls of its stream.
struct Watcher {
    receiver: broadcast::Receiver<Published>,
    /// Events ready to send, in order.
    ready: VecDeque<Event>,
    /// The id of the last event received (sent or thinned out).
    last_id: u64,
    every: u64,
    ended: bool,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
    _place: StreamPlace,
}

/// The SSE stream of one watcher: `snapshot` first, then the job's events (progress
/// thinned to every `every`-th generation) until `done`, or `shutdown` when the server
/// stops. A watcher of a finished job gets the snapshot and the `done` event.
pub fn watch(
    job: &Job,
    every: u64,
    place: StreamPlace,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
) -> impl Stream<Item = Result<Event, Infallible>> + Send + 'static {
    let subscription = job.subscribe();
    let snapshot = sse(
        subscription.snapshot_id,
        EventKind::Snapshot,
        &subscription.snapshot,
    );
    let mut ready = VecDeque::from([snapshot]);
    let ended = subscription.done.is_some();
    ready.extend(subscription.done.as_ref().map(to_sse));
    let watcher = Watcher {
        receiver: subscription.events,
        ready,
        last_id: subscription.snapshot_id,
        every: every.max(1),
        ended,
        shutdown,
        metrics,
        _place: place,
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
                    // An id of its own, after every event of the job sent or skipped: the
                    // job publishes nothing more to this watcher.
                    self.last_id += 1;
                    self.ready.push_back(sse(self.last_id, EventKind::Shutdown, &data));
                    continue;
                }
                received = self.receiver.recv() => received,
            };
            match received {
                Ok(event) => self.accept(&event),
                Err(RecvError::Lagged(skipped)) => {
                    // The skipped events are the `skipped` ids after the last one received;
                    // the lagged event takes the id of the last of them.
                    self.last_id += skipped;
                    self.metrics.events_skipped(skipped);
                    let data = LaggedData { skipped };
                    self.ready
                        .push_back(sse(self.last_id, EventKind::Lagged, &data));
                }
                // The job was dropped without a `done` (it cannot be, but end cleanly).
                Err(RecvError::Closed) => self.ended = true,
            }
        }
    }

    fn accept(&mut self, event: &Published) {
        self.last_id = event.id;
        if event.is_done() {
            self.ended = true;
        }
        let thinned = event
            .progress_generation()
            .is_some_and(|generation| generation % self.every != 0);
        if !thinned {
            self.ready.push_back(to_sse(event));
        }
    }
}
