//! `POST /v1/batch`: many candidate grasps scored in one call (see [`crate::batch`]).
//!
//! The candidates run on the worker pool as long work, on as many workers as are free
//! (at least one, or the batch is refused with 503): each worker takes the next
//! candidate not yet taken, so the results come in as they finish. The answer is JSON
//! (every result in input order, then the ranking) or, with `Accept:
//! application/x-ndjson`, one line per result as it finishes and a closing line with the
//! ranking, so a client reads the first result within milliseconds and may stop early.
//! The body was scanned as it arrived ([`super::body::BatchBody`]): the workers parse
//! each candidate from its text in the body when they take it.
//!
//! A batch holds its size in the server's batch capacity (`--batch-capacity`
//! candidates in flight) until it ends, and stops when its client goes: the response
//! (or its stream) dropped cancels the batch, and each worker stops before its next
//! candidate (an exact solve in progress stops at its next iteration).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use futures::StreamExt;
use serde::{Deserialize, Serialize};
use tokio::sync::{OwnedSemaphorePermit, mpsc};
use tokio_util::sync::{CancellationToken, DropGuard};

use crate::batch::{self, BatchSettings, CandidateResult, RankBy, Summary};
use crate::budget::{Budget, CancelSignal};
use crate::error::InputError;
use crate::intake::{Door, SolverIntake};
use crate::quality::{Family, Measure};
use crate::request::SolverInput;

use super::app::App;
use super::body::BatchBody;
use super::buffers::BodyBuffers;
use super::error::ApiError;
use super::workers::{Lane, Running, Ticket};

/// The media type of the streamed answer.
pub const NDJSON: &str = "application/x-ndjson";

/// Groups of results buffered between the workers and the response: enough to keep
/// the workers busy while the connection writes, few enough that a slow reader holds
/// little.
const RESULTS_BUFFERED: usize = 32;

/// Groups written in one chunk of the streamed answer, at most.
const COALESCED: usize = 16;

/// The body of `POST /v1/batch`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchInput {
    /// Each a problem, parsed on its own (a bad one fails alone). Empty for a scanned
    /// body: its envelope says `[]` where the elements were ([`Candidates`] has them).
    candidates: Vec<serde_json::Value>,
    #[serde(default, deserialize_with = "crate::parse::object")]
    solver: SolverInput,
    /// Grasp-quality measures to compute for each candidate.
    #[serde(default)]
    measures: Vec<Measure>,
    /// The loads of `worst_case`, parsed once for every candidate (an array when sent,
    /// as every envelope field is typed: `null` is refused).
    #[serde(default, deserialize_with = "some_array")]
    loads: Option<Vec<serde_json::Value>>,
    #[serde(default)]
    rank_by: Option<RankBy>,
    /// Whether each result carries its contact forces.
    #[serde(default)]
    forces: bool,
    /// The epsilon measures' bracket width (relative), when tighter than the default.
    #[serde(default)]
    epsilon_tolerance: Option<f64>,
}

/// `loads` when sent: an array (not `null`).
fn some_array<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Vec<serde_json::Value>>, D::Error> {
    Vec::deserialize(deserializer).map(Some)
}

/// A batch's candidates: each element's JSON text, by its range in one buffer (the
/// body as it came), parsed by the worker that scores it.
struct Candidates {
    text: Bytes,
    ranges: Vec<std::ops::Range<usize>>,
    /// Where the body's buffer goes back when the batch ends.
    buffers: Arc<BodyBuffers>,
}

impl Drop for Candidates {
    fn drop(&mut self) {
        self.buffers.give_back(std::mem::take(&mut self.text));
    }
}

impl Candidates {
    /// The envelope, validated, and the candidates of `body`: as scanned while it
    /// arrived, or, for a body of another shape, from the ordinary parse of the whole
    /// (whose errors are the ones said).
    fn of(
        body: BatchBody,
        buffers: &Arc<BodyBuffers>,
    ) -> Result<(BatchInput, Candidates), ApiError> {
        if let Some(scanned) = body.scanned {
            match super::body::parse_json::<BatchInput>(&scanned.envelope) {
                Ok(input) => {
                    let candidates = Candidates {
                        text: body.bytes,
                        ranges: scanned.candidates,
                        buffers: buffers.clone(),
                    };
                    return Ok((input, candidates));
                }
                // A member that is not JSON: said where it is in the body, by the
                // ordinary parse below.
                Err(ApiError::MalformedJson(_)) => {}
                Err(error) => return Err(error),
            }
        }
        let parsed = super::body::parse_json::<BatchInput>(&body.bytes);
        buffers.give_back(body.bytes);
        let mut input = parsed?;
        let mut text = Vec::new();
        let mut ranges = Vec::with_capacity(input.candidates.len());
        for candidate in std::mem::take(&mut input.candidates) {
            let start = text.len();
            // A value parsed from JSON writes back as JSON.
            serde_json::to_writer(&mut text, &candidate).unwrap_or_default();
            ranges.push(start..text.len());
        }
        let candidates = Candidates {
            text: Bytes::from(text),
            ranges,
            buffers: buffers.clone(),
        };
        Ok((input, candidates))
    }

    fn len(&self) -> usize {
        self.ranges.len()
    }

    fn get(&self, index: usize) -> Option<&[u8]> {
        let range = self.ranges.get(index)?;
        self.text.get(range.clone())
    }
}

/// What the workers of one batch share.
struct Work {
    candidates: Candidates,
    next: AtomicUsize,
    settings: BatchSettings,
    stop: CancellationToken,
    /// The batch's places in the capacity: given back by the answer before its closing
    /// line (every worker is done then), or with the last worker when the client left.
    held: std::sync::Mutex<Option<OwnedSemaphorePermit>>,
    outbox: Outbox,
}

impl Work {
    /// Gives the batch's places back. Called once no worker scores any more: a client
    /// that has read the closing line finds the capacity free.
    fn release(&self) {
        // A poisoned lock still holds the permit: take it all the same.
        let permit = match self.held.lock() {
            Ok(mut held) => held.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        };
        drop(permit);
    }
}

/// `POST /v1/batch`.
pub async fn score(
    State(app): State<App>,
    headers: HeaderMap,
    body: BatchBody,
) -> Result<Response, ApiError> {
    app.refuse_if_draining()?;
    let started = Instant::now();
    let (input, candidates) = Candidates::of(body, &app.body_buffers)?;
    let count = candidates.len();
    if count == 0 {
        return Err(InputError::new("candidates", "must hold at least one candidate").into());
    }
    if count > app.config.max_batch {
        return Err(super::body::too_many_candidates(count, &app).into());
    }
    // The envelope's `solver` block, taken in once by the door of `/v1/solve` (a bad
    // one fails the batch); each candidate is then admitted by it as a single solve's
    // problem is (`batch::admit_candidate_text`).
    let solver = SolverIntake::take(&app.config.limits, Door::Solve, &input.solver)?;
    let settings = BatchSettings::new(
        solver,
        input.measures,
        input.loads.as_deref(),
        input.rank_by,
        input.forces,
    )?
    .with_epsilon_tolerance(input.epsilon_tolerance)?;
    let held = app.batches.try_hold(count).ok_or(ApiError::Overloaded(
        "the batches in flight hold the server's batch capacity",
    ))?;
    let first = app.admit_in(Lane::Long)?;
    let stop = CancellationToken::new();
    let rank_by = settings.rank_by;
    let work = Arc::new(Work {
        candidates,
        next: AtomicUsize::new(0),
        settings,
        stop: stop.clone(),
        held: std::sync::Mutex::new(Some(held)),
        outbox: Outbox::default(),
    });
    let (sender, results) = mpsc::channel(RESULTS_BUFFERED);
    // As many workers as are free now, at least the one admitted: a batch does not
    // queue behind itself, and leaves queued work its places.
    let mut tickets = vec![first];
    while tickets.len() < app.config.workers.min(count) {
        match app.workers.try_admit_in(Lane::Long) {
            Some(ticket) => tickets.push(ticket),
            None => break,
        }
    }
    work.outbox.workers.store(tickets.len(), Ordering::Relaxed);
    for ticket in tickets {
        tokio::spawn(run_worker(work.clone(), ticket, sender.clone()));
    }
    let flushed = work.clone();
    tokio::spawn(async move { flush_every_interval(&flushed.outbox, &flushed.stop, sender).await });
    // The grace of a shutdown over: the batch stops (its remaining candidates unsolved).
    let expired = app.shutdown.expired().clone();
    let stop_at_expiry = stop.clone();
    tokio::spawn(async move {
        tokio::select! {
            () = expired.cancelled() => stop_at_expiry.cancel(),
            () = stop_at_expiry.cancelled() => {}
        }
    });
    let batch = InFlight {
        work,
        results,
        count,
        rank_by,
        started,
        app: app.clone(),
        stop: stop.drop_guard(),
    };
    if wants_ndjson(&headers) {
        Ok(batch.streamed())
    } else {
        Ok(batch.collected().await.into_response())
    }
}

/// Whether the client asked for the streamed answer.
fn wants_ndjson(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|value| value.to_str().ok())
        .flat_map(|value| value.split(','))
        .any(|media| {
            media
                .split(';')
                .next()
                .is_some_and(|essence| essence.trim().eq_ignore_ascii_case(NDJSON))
        })
}

/// One worker of a batch: takes candidates until none is left, the batch stops, or its
/// worker is wanted by short work (then it queues again and goes on).
async fn run_worker(
    work: Arc<Work>,
    mut ticket: Ticket,
    sender: mpsc::Sender<Vec<CandidateResult>>,
) {
    // However this worker ends (done, stopped, a panic, its task dropped), the flusher
    // learns it.
    let _done = WorkerDone(work.clone());
    // The measures' persistent solvers, kept across this worker's candidates and turns.
    let mut family = Family::default();
    loop {
        let running = ticket.start().await;
        let shared = work.clone();
        let sender = sender.clone();
        let turn = super::workers::spawn_solver(move || {
            let running = score_until_yield(&shared, running, &mut family, &sender);
            (running, family)
        });
        match turn.await {
            Ok((Some(running), kept)) => {
                family = kept;
                ticket = running.yield_slot();
            }
            // Done, stopped, or a panic (the batch ends without the rest; what was scored
            // is in the outbox, the candidates never scored are reported unsolved).
            Ok((None, _)) | Err(_) => return,
        }
    }
}

/// On a worker thread: scores candidates while there are some and nothing stops the
/// batch; gives back the running worker when it should yield, `None` when done.
fn score_until_yield(
    work: &Work,
    running: Running,
    family: &mut Family,
    sender: &mpsc::Sender<Vec<CandidateResult>>,
) -> Option<Running> {
    #[cfg(feature = "test-hooks")]
    running.debug_stall();
    let stop = work.stop.clone();
    let budget = Budget::new(None, Some(CancelSignal::new(move || stop.is_cancelled())));
    loop {
        if work.stop.is_cancelled() {
            return None;
        }
        let index = work.next.fetch_add(1, Ordering::Relaxed);
        // None left: this worker is done.
        let candidate = work.candidates.get(index)?;
        let result = batch::score_text(candidate, index, &work.settings, family, &budget);
        if !work.outbox.post(result, sender) {
            // The response is gone: nobody reads the rest.
            work.stop.cancel();
            return None;
        }
        if running.should_yield() {
            return Some(running);
        }
    }
}

/// A batch's results scored and not yet sent. One send per result would wake the
/// response task, switch threads and write a chunk for each, which on one core cost
/// about a quarter of a 4-contact candidate's time (BENCHMARKS.md, "Batches over
/// HTTP"). So the batch's first result goes out at once (a client sees it within the
/// candidate's own time), and the rest in groups: by the worker that fills a group of
/// [`GROUP_SIZE`], else by the batch's flusher every [`GROUP_INTERVAL`], so no result
/// waits longer than that for a slow candidate scored after it.
#[derive(Default)]
struct Outbox {
    pending: std::sync::Mutex<Vec<CandidateResult>>,
    first_sent: AtomicBool,
    /// Workers still running: the flusher's last flush follows the last of them.
    workers: AtomicUsize,
    all_done: CancellationToken,
}

/// How long a result waits for the others of its group, at most.
const GROUP_INTERVAL: std::time::Duration = std::time::Duration::from_millis(2);

/// Results a worker sends together, at most.
const GROUP_SIZE: usize = 64;

impl Outbox {
    /// Adds a result, and sends the group when it is the batch's first result or full;
    /// false when the response is gone.
    fn post(&self, result: CandidateResult, sender: &mpsc::Sender<Vec<CandidateResult>>) -> bool {
        let due = {
            let mut pending = self.pending();
            pending.push(result);
            let first = !self.first_sent.swap(true, Ordering::Relaxed);
            (first || pending.len() >= GROUP_SIZE).then(|| std::mem::take(&mut *pending))
        };
        due.is_none_or(|group| {
            let sent = sender.blocking_send(group).is_ok();
            // The send woke the response task, whose runtime thread may share this
            // core: without a yield the scheduler lets this thread run on for the rest
            // of its slice (2-4 ms measured) before the group is written, which held
            // the batch's first result that long (BENCHMARKS.md, "Batches over HTTP").
            std::thread::yield_now();
            sent
        })
    }

    /// One worker has ended: after the last, the flusher flushes once more and ends.
    fn worker_ended(&self) {
        if self.workers.fetch_sub(1, Ordering::AcqRel) == 1 {
            self.all_done.cancel();
        }
    }

    /// What is pending, taken.
    fn take(&self) -> Vec<CandidateResult> {
        std::mem::take(&mut *self.pending())
    }

    fn pending(&self) -> std::sync::MutexGuard<'_, Vec<CandidateResult>> {
        // Results pushed before a panic elsewhere are still results.
        self.pending
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// Tells the outbox that a worker has ended (the flusher ends after the last).
struct WorkerDone(Arc<Work>);

impl Drop for WorkerDone {
    fn drop(&mut self) {
        self.0.outbox.worker_ended();
    }
}

/// The batch's flusher: sends what is pending every [`GROUP_INTERVAL`], and once more
/// after the last worker has ended; its sender is the last, so the answer ends after
/// that flush. A response that is gone stops the batch.
async fn flush_every_interval(
    outbox: &Outbox,
    stop: &CancellationToken,
    sender: mpsc::Sender<Vec<CandidateResult>>,
) {
    let mut ticks = tokio::time::interval(GROUP_INTERVAL);
    ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        let last = tokio::select! {
            _ = ticks.tick() => false,
            () = outbox.all_done.cancelled() => true,
        };
        let group = outbox.take();
        if !group.is_empty() && sender.send(group).await.is_err() {
            stop.cancel();
            return;
        }
        if last {
            return;
        }
    }
}

/// A batch whose workers are running: its results as they come.
struct InFlight {
    /// Kept for its capacity: released when the results end.
    work: Arc<Work>,
    results: mpsc::Receiver<Vec<CandidateResult>>,
    count: usize,
    rank_by: RankBy,
    started: Instant,
    app: App,
    /// Dropped with the response (the client gone): the workers stop.
    stop: DropGuard,
}

/// The JSON answer.
#[derive(Debug, Serialize)]
struct Collected {
    results: Vec<CandidateResult>,
    ranking: Vec<usize>,
    summary: Summary,
    elapsed_ms: f64,
}

/// The closing line of the NDJSON answer.
#[derive(Debug, Serialize)]
struct Closing {
    ranking: Vec<usize>,
    summary: Summary,
    elapsed_ms: f64,
}

impl InFlight {
    async fn collected(mut self) -> axum::Json<Collected> {
        let mut slots: Vec<Option<CandidateResult>> = vec![None; self.count];
        while let Some(group) = self.results.recv().await {
            for result in group {
                let index = result.index;
                slots[index] = Some(result);
            }
        }
        // Every sender is gone: no worker scores any more.
        self.work.release();
        let results: Vec<CandidateResult> = slots
            .into_iter()
            .enumerate()
            .map(|(index, result)| result.unwrap_or_else(|| unsolved(index)))
            .collect();
        let mut summary = Summary {
            candidates: self.count,
            ..Summary::default()
        };
        results.iter().for_each(|result| summary.add(result));
        let ranking = batch::rank(&results, self.rank_by);
        self.record(&summary);
        drop(self.stop);
        axum::Json(Collected {
            results,
            ranking,
            summary,
            elapsed_ms: self.started.elapsed().as_secs_f64() * 1e3,
        })
    }

    fn streamed(self) -> Response {
        let InFlight {
            work,
            results,
            count,
            rank_by,
            started,
            app,
            stop,
        } = self;
        // The stream owns the stop guard: hyper drops it when the client goes.
        let state = Streaming {
            seen: vec![false; count],
            rank_by,
            keys: Vec::new(),
            summary: Summary {
                candidates: count,
                ..Summary::default()
            },
            _stop: stop,
        };
        let lines = futures::stream::unfold((Some(results), state), move |(results, mut state)| {
            let app = app.clone();
            let work = work.clone();
            async move {
                let mut results = results?;
                match results.recv().await {
                    Some(group) => {
                        // Every group already waiting goes out in the same write: one
                        // chunk per group would cost a syscall each.
                        let mut lines = Vec::new();
                        group
                            .iter()
                            .for_each(|result| state.take(result, &mut lines));
                        let mut more = 1;
                        while more < COALESCED
                            && let Ok(group) = results.try_recv()
                        {
                            group
                                .iter()
                                .for_each(|result| state.take(result, &mut lines));
                            more += 1;
                        }
                        Some((
                            Ok::<_, std::convert::Infallible>(Bytes::from(lines)),
                            (Some(results), state),
                        ))
                    }
                    None => {
                        // Every sender is gone: no worker scores any more.
                        work.release();
                        let line = state.close(started, &app);
                        Some((Ok(line), (None, state)))
                    }
                }
            }
        });
        (
            [(header::CONTENT_TYPE, HeaderValue::from_static(NDJSON))],
            Body::from_stream(lines.boxed()),
        )
            .into_response()
    }

    fn record(&self, summary: &Summary) {
        self.app.metrics.batch(summary.candidates, summary.scored);
    }
}

/// The streamed answer's state: which candidates were sent, what the ranking needs.
struct Streaming {
    seen: Vec<bool>,
    rank_by: RankBy,
    /// The ranked candidates' keys and indices.
    keys: Vec<(f64, usize)>,
    summary: Summary,
    _stop: DropGuard,
}

impl Streaming {
    /// Notes `result` and writes its line to `lines`.
    fn take(&mut self, result: &CandidateResult, lines: &mut Vec<u8>) {
        if let Some(seen) = self.seen.get_mut(result.index) {
            *seen = true;
        }
        self.summary.add(result);
        if let Some(key) = result.rank_key(self.rank_by) {
            self.keys.push((key, result.index));
        }
        write_line(result, lines);
    }

    /// The closing line: the candidates never sent (a stopped batch) first, each as an
    /// unsolved result, then the ranking.
    fn close(&mut self, started: Instant, app: &App) -> Bytes {
        let mut text = Vec::new();
        for (index, seen) in self.seen.iter().enumerate() {
            if !seen {
                let result = unsolved(index);
                self.summary.add(&result);
                write_line(&result, &mut text);
            }
        }
        let ranking = batch::rank_keys(std::mem::take(&mut self.keys));
        app.metrics
            .batch(self.summary.candidates, self.summary.scored);
        let closing = Closing {
            ranking,
            summary: self.summary,
            elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
        };
        text.extend_from_slice(&serde_json::to_vec(&closing).unwrap_or_default());
        text.push(b'\n');
        Bytes::from(text)
    }
}

fn write_line(result: &CandidateResult, lines: &mut Vec<u8>) {
    let start = lines.len();
    // A result is numbers and strings: serialising cannot fail (and if it did, its
    // partial line is taken back).
    if serde_json::to_writer(&mut *lines, result).is_err() {
        lines.truncate(start);
        return;
    }
    lines.push(b'\n');
}

/// The result of a candidate the batch never reached (it was stopped).
fn unsolved(index: usize) -> CandidateResult {
    CandidateResult {
        index,
        outcome: batch::Outcome::Failed {
            error: batch::CandidateError::stopped(
                "the batch stopped before this candidate was solved (the server is shutting \
                 down, or a worker failed)",
            ),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(index: usize) -> CandidateResult {
        CandidateResult {
            index,
            outcome: crate::batch::Outcome::Failed {
                error: crate::batch::CandidateError::stopped("a test result"),
            },
        }
    }

    /// Results posted while their worker is still busy (a slow candidate after them)
    /// reach the response through the flusher, without waiting for that worker: the
    /// worker here posts three and then holds on until they have arrived, so were they
    /// held back for its next post or its end, the test would wait for ever (and fail
    /// at the deadline). No timing is assumed but the deadline's generous bound.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn results_do_not_wait_for_a_busy_worker() {
        let outbox = Arc::new(Outbox::default());
        outbox.workers.store(1, Ordering::Relaxed);
        let stop = CancellationToken::new();
        let (sender, mut results) = mpsc::channel(RESULTS_BUFFERED);
        let (go_on, wait_until_read) = std::sync::mpsc::channel::<()>();
        let worker = {
            let outbox = outbox.clone();
            let sender = sender.clone();
            std::thread::spawn(move || {
                for index in 0..3 {
                    assert!(outbox.post(result(index), &sender), "the response is there");
                }
                // The slow candidate: busy until the three results have been read.
                wait_until_read.recv().expect("the test goes on");
                assert!(outbox.post(result(3), &sender), "the response is there");
                outbox.worker_ended();
            })
        };
        let flusher = {
            let outbox = outbox.clone();
            let stop = stop.clone();
            tokio::spawn(async move { flush_every_interval(&outbox, &stop, sender).await })
        };
        let mut seen = Vec::new();
        let deadline = std::time::Duration::from_secs(60);
        while seen.len() < 3 {
            let group = tokio::time::timeout(deadline, results.recv())
                .await
                .expect("the first results arrive while their worker is busy")
                .expect("the flusher is running");
            seen.extend(group.into_iter().map(|result| result.index));
        }
        assert_eq!(
            seen,
            [0, 1, 2],
            "the three results, in order, and not the fourth"
        );
        go_on.send(()).expect("the worker waits");
        while let Some(group) = results.recv().await {
            seen.extend(group.into_iter().map(|result| result.index));
        }
        assert_eq!(seen, [0, 1, 2, 3], "every result, once");
        worker.join().expect("the worker");
        flusher.await.expect("the flusher");
        assert!(!stop.is_cancelled(), "the response stayed");
    }
}
