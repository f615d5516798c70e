//! The endpoint handlers. Each parses its input into the library's validated types,
//! hands solver work to a worker on the blocking pool, and answers; no solver math here.

use std::time::{Duration, Instant};

use axum::Json;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::sse::{KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use tokio_util::sync::CancellationToken;

use crate::error::{InputError, SolveError};
use crate::intake::{Admitted, Door, at_time_limit, intake};
use crate::request::{Method, Request, RequestInput};
use crate::solution::Solution;

use super::app::App;
use super::body::{JsonBody, parse_json};
use super::error::ApiError;
use super::events;
use super::history::{Answer, History};
use super::job::Job;
use super::job_intake::{AdmittedJob, admit_job, load_optimum, parse_load};
use super::job_state::{JobState, JobSummary, JobView, Links};
use super::jobs::Durable;
use super::metrics::{self, Gauges};
use super::node::NodeId;
use super::runner::{self, Admission, panic_message};
use super::slices;
use super::store::AdmittedLimits;
use super::workers::{Lane, Ticket};

/// The contract, served as written.
pub const OPENAPI_YAML: &str = include_str!("../../api/openapi.yaml");

/// Exact solves of grasps with at most this many contacts run on the async worker
/// ([`App::inline_on_worker`]): about 60-90 µs each (BENCHMARKS.md), about what one
/// hop to the blocking pool and back costs, and within what a tokio task may hold its
/// thread. Larger grasps take longer and go to the blocking pool.
pub const INLINE_MAX_CONTACTS: usize = 4;

impl App {
    pub(super) fn refuse_if_draining(&self) -> Result<(), ApiError> {
        if self.shutdown.is_draining() {
            return Err(ApiError::ShuttingDown);
        }
        Ok(())
    }

    /// Runs short solver work (an exact solve) on a worker of the blocking pool: refused
    /// at once (503) when every worker is busy and the queue is full, queued otherwise,
    /// ahead of long work.
    async fn on_worker<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> Result<T, SolveError> + Send + 'static,
    ) -> Result<T, ApiError> {
        let ticket = self.admit_in(Lane::Short)?;
        self.until_abandoned(async {
            let running = ticket.start().await;
            super::workers::spawn_solver(move || {
                // The worker is held until the solver code really stops, even if the
                // client has gone and this request's future was dropped.
                #[cfg(feature = "test-hooks")]
                running.debug_stall();
                let _running = running;
                work()
            })
            .await
        })
        .await
    }

    /// Runs short solver work small enough to run on the async worker that received it
    /// ([`INLINE_MAX_CONTACTS`]): admitted and holding a worker slot like
    /// [`App::on_worker`], but without the hop to the blocking pool and back, which
    /// costs more than such a solve (about half of a small solve's request time; issue
    /// 13). The test hook that stalls solver work does not reach it: tests that need
    /// stuck work send larger grasps, which go to the blocking pool.
    async fn inline_on_worker<T>(
        &self,
        work: impl FnOnce() -> Result<T, SolveError> + Send + 'static,
    ) -> Result<T, ApiError>
    where
        T: Send + 'static,
    {
        let ticket = self.admit_in(Lane::Short)?;
        let running = tokio::select! {
            running = ticket.start() => running,
            () = self.shutdown.expired().cancelled() => return Err(ApiError::ShuttingDown),
        };
        let result = work();
        drop(running);
        result.map_err(ApiError::from)
    }

    /// Solves an EP request on the workers in `lane`, in slices that give the worker
    /// back to short work (see `slices`); admitted like [`App::on_worker`].
    async fn ep_on_workers(&self, lane: Lane, request: Request) -> Result<Solution, ApiError> {
        let ticket = self.admit_in(lane)?;
        // Stops the EP whose client has gone (this future dropped) within one evaluation.
        let stop = CancellationToken::new();
        let _stop_when_dropped = stop.clone().drop_guard();
        self.until_abandoned(slices::solve_ep(ticket, request, stop))
            .await
    }

    pub(super) fn admit_in(&self, lane: Lane) -> Result<Ticket, ApiError> {
        self.workers.try_admit_in(lane).ok_or(ApiError::Overloaded(
            "every worker is busy and the queue is full",
        ))
    }

    /// The outcome of solver work, or 503 `shutting-down` at the end of the shutdown
    /// grace: the work is abandoned then (its thread cannot be aborted) and the client
    /// told so, rather than left to a closed connection.
    async fn until_abandoned<T>(
        &self,
        solved: impl Future<Output = Result<Result<T, SolveError>, tokio::task::JoinError>>,
    ) -> Result<T, ApiError> {
        let result = tokio::select! {
            result = solved => result,
            () = self.shutdown.expired().cancelled() => return Err(ApiError::ShuttingDown),
        };
        match result {
            Ok(result) => result.map_err(ApiError::from),
            Err(join_error) => Err(ApiError::Internal(panic_message(join_error))),
        }
    }

    /// The job at `id`; 503 with Retry-After while it is still being restored after a
    /// restart (its state is not yet the one its clients saw).
    fn job(
        &self,
        id: Result<Path<String>, PathRejection>,
    ) -> Result<std::sync::Arc<Job>, ApiError> {
        let Path(id) = id.map_err(|_| ApiError::RouteNotFound)?;
        let job = self
            .jobs
            .get(&id)
            .ok_or(ApiError::JobNotFound(id.clone()))?;
        if !job.is_restored() {
            return Err(ApiError::Restoring(id));
        }
        Ok(job)
    }
}

/// `POST /v1/solve`: a request answered with its Solution.
pub async fn solve(
    State(app): State<App>,
    JsonBody(body): JsonBody,
) -> Result<Json<Solution>, ApiError> {
    app.refuse_if_draining()?;
    let input: RequestInput = parse_json(&body)?;
    let admitted = intake(
        &app.config.limits,
        Door::Solve,
        &input.solver,
        &input.problem,
    )?;
    let lane = admitted.lane();
    let Admitted { request, cost } = admitted;
    let limits_applied = request.solver.limits_applied.clone();
    let method = request.solver.method.kind();
    let started = Instant::now();
    let mut solution = match cost {
        // An EP solve: short or long by its estimated generation cost.
        Some(_) => app.ep_on_workers(lane, request).await?,
        None if request.problem.contacts().len() <= INLINE_MAX_CONTACTS => {
            app.inline_on_worker(move || solve_exact(&request)).await?
        }
        None => app.on_worker(move || solve_exact(&request)).await?,
    };
    solution.limits_applied = limits_applied;
    app.metrics
        .solve(method_label(method), "solve", started.elapsed());
    Ok(Json(solution))
}

/// An exact solve within its time limit; one the limit stopped is the 422 that names
/// `solver.time_limit_ms`, as a batch candidate's error does.
fn solve_exact(request: &Request) -> Result<Solution, SolveError> {
    crate::solve::solve(request).map_err(|error| at_time_limit(error, &request.solver))
}

/// The `method` label of the solve metrics.
fn method_label(method: Method) -> &'static str {
    match method {
        Method::Exact => "exact",
        Method::Ep => "ep",
    }
}

/// `POST /v1/jobs`: starts an EP job. With a store, the request is written and
/// synced before the 201 (503 with Retry-After when it cannot be).
pub async fn create_job(
    State(app): State<App>,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    app.refuse_if_draining()?;
    let admitted = admit_job(&app.config.limits, &body, None)?;
    let ticket = app.workers.try_admit().ok_or(ApiError::Overloaded(
        "every worker is busy and the queue is full",
    ))?;
    let durable = app.jobs.store().map(|_| Durable {
        body: body.to_vec(),
        limits: AdmittedLimits::of(&app.config.limits),
        seed: admitted.seed(),
    });
    let AdmittedJob {
        problem,
        input,
        config,
        online,
        run_bytes,
    } = admitted;
    let job = app
        .jobs
        .create(problem, input, config, (online, run_bytes), durable)?;
    app.metrics.job_created();
    runner::spawn(
        &app.jobs,
        job.clone(),
        app.workers.clone(),
        Admission::Admitted(ticket),
        app.config.online_idle_timeout,
    );
    let view = job.view();
    let location = HeaderValue::from_str(&view.links.this)
        .map_err(|error| ApiError::Internal(error.to_string()))?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(view),
    )
        .into_response())
}

/// `GET /v1/jobs/{id}`.
pub async fn get_job(
    State(app): State<App>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Json<JobView>, ApiError> {
    Ok(Json(app.job(id)?.view()))
}

/// How long DELETE waits for the solver to stop before it answers `cancelling`: the
/// EP stops within one evaluation, so this is nearly always enough for `cancelled`.
const CANCEL_WAIT: Duration = Duration::from_millis(200);

/// `DELETE /v1/jobs/{id}`: stops the job (the EP does within one evaluation) and
/// answers with what happened: `cancelled`, or `cancelling` if the solver has not
/// stopped within [`CANCEL_WAIT`] (the next GET says `cancelled` once it has).
pub async fn cancel_job(
    State(app): State<App>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let job = app.job(id)?;
    job.request_cancel()?;
    let _ = tokio::time::timeout(CANCEL_WAIT, job.finished()).await;
    Ok((StatusCode::ACCEPTED, Json(job.view())).into_response())
}

/// `GET /v1/jobs/{id}/history`: the job's convergence history.
pub async fn job_history(
    State(app): State<App>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Json<HistoryView>, ApiError> {
    let job = app.job(id)?;
    let view = job.view();
    Ok(Json(HistoryView {
        id: view.id,
        state: view.state,
        history: job.history(),
        links: view.links,
    }))
}

/// The body of `GET /v1/jobs/{id}/history`.
#[derive(Debug, Serialize)]
pub struct HistoryView {
    id: String,
    state: JobState,
    #[serde(flatten)]
    history: History,
    links: Links,
}

/// The page size of `GET /v1/jobs` when the query sets none, and the most it may ask.
pub const LIST_DEFAULT_LIMIT: usize = 50;
pub const LIST_MAX_LIMIT: usize = 500;

/// `GET /v1/jobs`: the jobs this server knows, newest first, a page at a time.
pub async fn list_jobs(
    State(app): State<App>,
    query: Result<Query<Vec<(String, String)>>, QueryRejection>,
) -> Result<Json<JobList>, ApiError> {
    let Query(pairs) = query.map_err(|rejection| ApiError::BadQuery(rejection.body_text()))?;
    let query = ListQuery::parse(&pairs, &app.config.node_id)?;
    let page = app.jobs.list(&query.states, query.before, query.limit);
    let jobs = page
        .jobs
        .iter()
        .map(|job| JobSummary::of(job.view()))
        .collect();
    let this = query.link(query.before);
    let next = page.next.map(|serial| query.link(Some(serial)));
    Ok(Json(JobList {
        jobs,
        links: ListLinks { this, next },
    }))
}

/// The query of `GET /v1/jobs`.
struct ListQuery {
    /// This replica's node id: a list is one replica's, and its links say which
    /// (`node=`), so that a proxy routes the next page to the same replica.
    node: String,
    states: Vec<JobState>,
    before: Option<u64>,
    limit: usize,
}

impl ListQuery {
    fn parse(pairs: &[(String, String)], node: &NodeId) -> Result<ListQuery, ApiError> {
        let mut query = ListQuery {
            node: node.as_str().to_owned(),
            states: Vec::new(),
            before: None,
            limit: LIST_DEFAULT_LIMIT,
        };
        for (name, value) in pairs {
            match name.as_str() {
                "state" => {
                    // An empty value (or piece) is no state: refused, not ignored.
                    for name in value.split(',') {
                        let state = JobState::named(name).ok_or_else(|| {
                            InputError::new(
                                "state",
                                format!(
                                    "`{}` is not a job state; one of {}",
                                    truncate(name),
                                    JobState::ALL.map(JobState::name).join(", ")
                                ),
                            )
                        })?;
                        if !query.states.contains(&state) {
                            query.states.push(state);
                        }
                    }
                }
                // Behind a proxy, `node` picks the replica whose jobs are listed; one that
                // reaches another replica was misrouted.
                "node" if value != node.as_str() => {
                    return Err(InputError::new(
                        "node",
                        format!(
                            "`{}` is not this replica (`{node}`): each replica lists its own jobs",
                            truncate(value)
                        ),
                    )
                    .into());
                }
                "cursor" => {
                    query.before = Some(parse_cursor(value).ok_or_else(|| {
                        InputError::new(
                            "cursor",
                            "not a cursor this server gave: use the `next` link of a page",
                        )
                    })?);
                }
                "limit" => {
                    let limit: usize = value.parse().map_err(|_| {
                        ApiError::BadQuery(format!(
                            "limit: must be a whole number from 1 to {LIST_MAX_LIMIT}"
                        ))
                    })?;
                    if !(1..=LIST_MAX_LIMIT).contains(&limit) {
                        return Err(InputError::new(
                            "limit",
                            format!("must be from 1 to {LIST_MAX_LIMIT}"),
                        )
                        .into());
                    }
                    query.limit = limit;
                }
                // Other parameters are ignored, as on every endpoint.
                _ => {}
            }
        }
        Ok(query)
    }

    /// This query's link, from below `before`.
    fn link(&self, before: Option<u64>) -> String {
        let mut parts = vec![format!("node={}", self.node)];
        if !self.states.is_empty() {
            let names: Vec<&str> = self.states.iter().map(|state| state.name()).collect();
            parts.push(format!("state={}", names.join(",")));
        }
        if let Some(before) = before {
            parts.push(format!("cursor={}", cursor(before)));
        }
        parts.push(format!("limit={}", self.limit));
        format!("/v1/jobs?{}", parts.join("&"))
    }
}

/// A cursor names the job a page continues below; clients treat it as opaque.
fn cursor(serial: u64) -> String {
    format!("j{serial:x}")
}

fn parse_cursor(text: &str) -> Option<u64> {
    let digits = text.strip_prefix('j')?;
    if digits.is_empty() || digits.len() > 16 {
        return None;
    }
    u64::from_str_radix(digits, 16).ok()
}

/// A client's text echoed in a message, cut to a sane length.
fn truncate(text: &str) -> String {
    text.chars().take(40).collect()
}

/// The body of `GET /v1/jobs`.
#[derive(Debug, Serialize)]
pub struct JobList {
    jobs: Vec<JobSummary>,
    links: ListLinks,
}

#[derive(Debug, Serialize)]
struct ListLinks {
    #[serde(rename = "self")]
    this: String,
    /// The next page, when there is one.
    next: Option<String>,
}

/// The answer to a load update.
#[derive(Debug, Serialize)]
pub struct LoadAccepted {
    /// The version the job's events will carry for this load.
    load_version: u64,
    /// The certified optimum for the new load.
    optimum: Solution,
    links: Links,
}

/// `PUT /v1/jobs/{id}/load`: a new load for a running or parked job.
pub async fn put_load(
    State(app): State<App>,
    id: Result<Path<String>, PathRejection>,
    JsonBody(body): JsonBody,
) -> Result<Json<LoadAccepted>, ApiError> {
    app.refuse_if_draining()?;
    let job = app.job(id)?;
    let load = parse_load(&body)?;
    // One admission, before the work: a parked job's place to run again.
    let reservation = job.reserve_load(&app.workers)?;
    let (problem, config) = (job.problem.clone(), job.config.clone());
    let started = Instant::now();
    let (optimum, reference) = app
        .on_worker(move || load_optimum(&problem, &config, load))
        .await?;
    app.metrics.solve("exact", "load", started.elapsed());
    let optimum_json = if job.is_durable() {
        serde_json::to_string(&optimum).map_err(|error| ApiError::Internal(error.to_string()))?
    } else {
        String::new()
    };
    let load_version = job.submit_load(
        (load, &body),
        Some(Answer::of(&optimum)),
        optimum_json,
        reference,
        reservation,
        &app.workers,
    )?;
    Ok(Json(LoadAccepted {
        load_version,
        optimum,
        links: job.links(),
    }))
}

/// The query of `GET /v1/jobs/{id}/events`.
#[derive(Debug, Deserialize)]
pub struct EventsQuery {
    /// Send a `progress` event only every `every`-th generation.
    every: Option<u64>,
}

/// `GET /v1/jobs/{id}/events`: the job's live event stream; with `Last-Event-ID`, the
/// events after that one (see [`events::open`]).
pub async fn job_events(
    State(app): State<App>,
    id: Result<Path<String>, PathRejection>,
    headers: HeaderMap,
    query: Result<Query<EventsQuery>, QueryRejection>,
) -> Result<Response, ApiError> {
    let job = app.job(id)?;
    let Query(query) = query.map_err(|rejection| ApiError::BadQuery(rejection.body_text()))?;
    let every = query.every.unwrap_or(1);
    if every == 0 {
        return Err(ApiError::BadQuery("every: must be at least 1".to_owned()));
    }
    let start = match headers.get("last-event-id") {
        None => events::Start::Fresh,
        Some(value) => {
            // Digits only, as the spec's pattern says (`u64` alone would take `+5`).
            let seen = value
                .to_str()
                .ok()
                .map(str::trim)
                .filter(|text| {
                    (1..=19).contains(&text.len()) && text.bytes().all(|byte| byte.is_ascii_digit())
                })
                .and_then(|text| text.parse::<u64>().ok())
                .ok_or_else(|| {
                    InputError::new(
                        "Last-Event-ID",
                        "must be the id of an event this stream sent (a whole number)",
                    )
                })?;
            events::Start::After(seen)
        }
    };
    app.refuse_if_draining()?;
    if let events::Start::After(seen) = start {
        // After a restart, a watcher may have seen events of the run beyond what the
        // store kept (generations run after its last load): the replayed run publishes
        // them again, with the same ids; wait for it to get there.
        events::caught_up(&job, seen, RESUME_WAIT).await;
    }
    let place = app
        .streams
        .open(&job, &app.metrics)
        .ok_or(ApiError::TooManyStreams("too many event streams are open"))?;
    let watcher = match events::open(
        &job,
        start,
        every,
        place,
        app.shutdown.streams_closing().clone(),
        app.metrics.clone(),
    ) {
        events::Opening::Stream(watcher) => watcher,
        events::Opening::NothingMore => return Ok(StatusCode::NO_CONTENT.into_response()),
    };
    Ok(Sse::new(events::stream(watcher))
        .keep_alive(KeepAlive::new().interval(app.config.keep_alive))
        .into_response())
}

#[derive(Serialize)]
pub struct Health {
    status: &'static str,
}

/// `GET /healthz`: the process is alive and answering.
pub async fn healthz() -> Json<Health> {
    Json(Health { status: "ok" })
}

/// `GET /readyz`: ready for work, or 503 while draining, and after a start with a
/// store until every job kept in it is restored (replayed to where it stood).
pub async fn readyz(State(app): State<App>) -> Result<Json<Health>, ApiError> {
    app.refuse_if_draining()?;
    if !app.jobs.all_restored() {
        return Err(ApiError::NotReady(
            "the jobs kept in the data directory are still being restored",
        ));
    }
    Ok(Json(Health { status: "ready" }))
}

/// How long a watcher resuming after an event the restored run has not yet published
/// waits for it, before it gets a fresh snapshot instead.
const RESUME_WAIT: Duration = Duration::from_secs(30);

/// `GET /metrics`: Prometheus text exposition.
pub async fn metrics(State(app): State<App>) -> Response {
    let gauges = Gauges {
        jobs: app
            .jobs
            .count_by_state()
            .into_iter()
            .map(|(state, count)| (state.name(), count))
            .collect(),
        workers: app.workers.capacity(),
        workers_busy: app.workers.busy(),
        queue: app.workers.queue_capacity(),
        queued: app.workers.queued(),
        queued_short: app.workers.short_queued(),
        draining: app.shutdown.is_draining(),
        batch_in_flight: app.batches.in_flight(),
        batch_buffers_bytes: app.body_buffers.held(),
    };
    (
        [(header::CONTENT_TYPE, metrics::CONTENT_TYPE)],
        app.metrics.render(&gauges),
    )
        .into_response()
}

/// `GET /v1/openapi.yaml`: the contract.
pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML).into_response()
}

/// Any path the service does not have.
pub async fn not_found() -> ApiError {
    ApiError::RouteNotFound
}

/// A path the service has, with a method it does not take there.
pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}
