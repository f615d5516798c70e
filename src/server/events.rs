//! A job's event stream: how its events read as server-sent events, and the
//! `text/event-stream` each watcher reads.
//!
//! A job publishes plain events into its [`Feed`]; every watcher reads the feed at its
//! own pace and turns each event into its `event:`, `id:` and JSON `data:` lines here,
//! the one place that knows the wire format (an event's JSON is built once, by the
//! first watcher that sends it, and shared). A watcher that falls further behind than
//! the feed holds skips to the latest event and is told how many it skipped
//! (`lagged`), so a slow client never slows the solver or the other watchers. A new
//! stream starts with a `snapshot` that carries the job's history; a client resuming
//! with `Last-Event-ID` gets the events it missed while the feed still holds them.
//! Streams end after `done`, or with a `shutdown` event when the server stops.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::Arc;

use axum::response::sse::Event;
use futures::Stream;
use serde::Serialize;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_util::sync::CancellationToken;

use crate::ep::GenerationRecord;
use crate::model::LoadInput;
use crate::solution::Solution;

use super::feed::{Feed, Watching};
use super::history::{Answer, History};
use super::job::{Job, JobEvent, Notable, WatchPermit};
use super::job_state::{JobState, JobView};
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
    /// The new load's certified optimum (the PUT's answer), when it was solved.
    optimum: Option<&'a Answer>,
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
    /// The job goes on when the server is back (it keeps it in `--data-dir`): reconnect
    /// with `Last-Event-ID`.
    resumes: bool,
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

/// The `data:` of a job's event, as JSON.
fn render(event: &JobEvent) -> String {
    let text = match event {
        JobEvent::Progress {
            record,
            load_version,
        } => serde_json::to_string(&ProgressData {
            record,
            load_version: *load_version,
        }),
        JobEvent::Notable(notable) => match &**notable {
            Notable::Load {
                load_version,
                generation,
                load,
                optimum,
            } => serde_json::to_string(&LoadData {
                load_version: *load_version,
                generation: *generation,
                load,
                optimum: optimum.as_ref(),
            }),
            Notable::Converged {
                load_version,
                generation,
                solution,
            } => serde_json::to_string(&ConvergedData {
                load_version: *load_version,
                generation: *generation,
                solution,
            }),
            Notable::Done {
                state,
                solution,
                error,
            } => serde_json::to_string(&DoneData {
                state: *state,
                solution: solution.as_ref(),
                error: error.as_deref(),
            }),
        },
    };
    // These payloads are plain structs of numbers and strings: serialising cannot fail.
    text.unwrap_or_else(|_| "null".to_owned())
}

fn kind_of(event: &JobEvent) -> EventKind {
    match event {
        JobEvent::Progress { .. } => EventKind::Progress,
        JobEvent::Notable(notable) => match &**notable {
            Notable::Load { .. } => EventKind::Load,
            Notable::Converged { .. } => EventKind::Converged,
            Notable::Done { .. } => EventKind::Done,
        },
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

/// Where a watcher starts.
pub enum Start {
    /// A new stream: the snapshot, with the history, then the events after it.
    Fresh,
    /// A client that has seen the event with this id (`Last-Event-ID`).
    After(u64),
}

/// What a stream opens with, decided before the response starts (a resume after the
/// job's `done` gets 204 instead, which tells an `EventSource` to stop reconnecting).
pub enum Opening {
    Stream(Box<Watcher>),
    NothingMore,
}

/// A watcher's state between two polls of its stream.
pub struct Watcher {
    feed: Arc<Feed<JobEvent>>,
    _watching: Watching<JobEvent>,
    /// Events ready to send, in order.
    ready: VecDeque<Event>,
    /// The id of the next event to read from the feed.
    next: u64,
    /// A resumed watcher's first read takes all the feed holds (its replay); later
    /// reads at most the feed's batch limit.
    replaying: bool,
    /// `?every=N`: at most one `progress` per window of N generations (the first seen
    /// in it), so a watcher that skips events still gets one per window.
    every: u64,
    /// The window (`generation / every`) of the last `progress` sent.
    last_window: Option<u64>,
    /// Events skipped and not yet told: a `lagged` goes out just before the next event
    /// sent, so a watcher that lags at every wake gets no more `lagged` than events.
    untold_skipped: u64,
    ended: bool,
    /// The job is kept in a store and goes on after the server's restart: its
    /// `shutdown` event carries no id (the next id is the job's next event's).
    durable: bool,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
    _place: StreamPlace,
}

/// `snapshot`: the job as `GET /v1/jobs/{id}` shows it, and its history.
#[derive(Serialize)]
struct SnapshotData<'a> {
    #[serde(flatten)]
    view: &'a JobView,
    history: &'a History,
}

/// Waits, at most `limit`, until a job restored from the store has published the event
/// `seen` again (a watcher resuming after a restart may have seen events of the run
/// beyond what the store kept: the replayed run publishes them again, under the same
/// ids), or has finished. At once for any other job.
pub async fn caught_up(job: &Job, seen: u64, limit: std::time::Duration) {
    if !job.from_store {
        return;
    }
    let feed = job.feed();
    let wait = async {
        loop {
            let bell = feed.bell();
            tokio::pin!(bell);
            bell.as_mut().enable();
            if feed.head() >= seen || job.state().is_finished() {
                return;
            }
            bell.await;
        }
    };
    let _ = tokio::time::timeout(limit, wait).await;
}

/// Opens a watcher of `job`: a fresh one gets the `snapshot` (with the history) first,
/// then the events after it; one resuming after an event still in the feed gets the
/// events after that one, without a gap; one resuming after an event the feed no longer
/// holds (or never held) starts fresh, its snapshot's history standing for what it
/// missed. `progress` is thinned to every `every`-th generation.
pub fn open(
    job: &Job,
    start: Start,
    every: u64,
    place: StreamPlace,
    shutdown: CancellationToken,
    metrics: Arc<Metrics>,
) -> Opening {
    let feed = job.feed();
    let resume = match start {
        Start::After(seen) => {
            let head = feed.head();
            (seen <= head && seen + 1 >= feed.oldest(head)).then_some(seen)
        }
        Start::Fresh => None,
    };
    let replaying = resume.is_some();
    let every = every.max(1);
    // A fresh watcher's snapshot covers its generation's window: the next progress is
    // the first of the next window (a multiple of `every`, unless the watcher lags).
    let mut last_window = None;
    let (ready, next, feed) = match resume {
        Some(seen) => {
            let done_seen = job.state().is_finished() && seen >= feed.head();
            if done_seen {
                return Opening::NothingMore;
            }
            (VecDeque::new(), seen + 1, feed)
        }
        None => {
            let subscription = job.subscribe();
            let data = SnapshotData {
                view: &subscription.snapshot,
                history: &subscription.history,
            };
            let snapshot = sse(subscription.snapshot_id, EventKind::Snapshot, &data);
            last_window = subscription
                .snapshot
                .progress
                .map(|record| record.generation / every);
            (
                VecDeque::from([snapshot]),
                subscription.snapshot_id + 1,
                subscription.feed,
            )
        }
    };
    Opening::Stream(Box::new(Watcher {
        _watching: feed.watch(),
        feed,
        ready,
        next,
        replaying,
        every,
        last_window,
        untold_skipped: 0,
        ended: false,
        durable: job.is_durable(),
        shutdown,
        metrics,
        _place: place,
    }))
}

/// The SSE stream of one watcher, until `done`, or `shutdown` when the server stops.
pub fn stream(
    watcher: Box<Watcher>,
) -> impl Stream<Item = Result<Event, Infallible>> + Send + 'static {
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
            let feed = self.feed.clone();
            let bell = feed.bell();
            tokio::pin!(bell);
            // Enabled before looking, so that an event published after the look still
            // rings for this watcher.
            bell.as_mut().enable();
            if self.read_available() {
                continue;
            }
            tokio::select! {
                biased;
                () = self.shutdown.cancelled() => {
                    self.ended = true;
                    if self.durable {
                        let data = ShutdownData {
                            detail: "the server is restarting; the job goes on when it is back: reconnect with Last-Event-ID",
                            resumes: true,
                        };
                        // No id: the job's next event takes the next one, after the restart.
                        let data = serde_json::to_string(&data).unwrap_or_default();
                        self.ready.push_back(
                            Event::default().event(EventKind::Shutdown.name()).data(data),
                        );
                    } else {
                        let data = ShutdownData {
                            detail: "the server is shutting down",
                            resumes: false,
                        };
                        // An id of its own, after every event of the job sent or skipped:
                        // the job publishes nothing more to this watcher.
                        self.ready.push_back(sse(self.next, EventKind::Shutdown, &data));
                    }
                }
                () = bell => {}
            }
        }
    }

    /// Reads every event published since the last read, or, for a watcher that fell
    /// further behind than the feed holds (or than its batch limit), a `lagged` count
    /// and the latest event.
    /// False when there was nothing new.
    fn read_available(&mut self) -> bool {
        let mut read_any = false;
        let limit = if self.replaying {
            u64::MAX
        } else {
            self.feed.batch_limit()
        };
        self.replaying = false;
        let first = self.next;
        loop {
            let head = self.feed.head();
            if self.next > head || self.ended {
                return read_any;
            }
            read_any = true;
            let behind = head + 1 - first;
            if self.next < self.feed.oldest(head) || (self.next == first && behind > limit) {
                // The skipped events are the ids from `next` to the one before the
                // latest; they are told with the next event sent.
                let skipped = head - self.next;
                self.metrics.events_skipped(skipped);
                self.untold_skipped += skipped;
                self.next = head;
            }
            let (every, last_window) = (self.every, self.last_window);
            let thinned = |event: &JobEvent| {
                event
                    .progress_generation()
                    .is_some_and(|generation| Some(generation / every) == last_window)
            };
            let id = self.next;
            let Some(read) = self
                .feed
                .read(id, |event| (!thinned(event)).then(|| render(event)))
            else {
                // Overwritten while this watcher read: look at the head again.
                continue;
            };
            self.next += 1;
            if read.event.is_done() {
                self.ended = true;
            }
            if let Some(data) = read.rendered
                && !thinned(&read.event)
            {
                if let Some(generation) = read.event.progress_generation() {
                    self.last_window = Some(generation / every);
                }
                if self.untold_skipped > 0 {
                    // The id of the event before this one: the last skipped or thinned.
                    let skipped = std::mem::take(&mut self.untold_skipped);
                    self.ready
                        .push_back(sse(id - 1, EventKind::Lagged, &LaggedData { skipped }));
                }
                self.ready.push_back(
                    Event::default()
                        .id(id.to_string())
                        .event(kind_of(&read.event).name())
                        .data(&*data),
                );
            }
        }
    }
}
