//! Soak: a bounded load run against the real `grasp-force serve` on loopback.
//!
//! For `--duration-secs` (default 300) it mixes sync exact and EP solves, EP jobs (some
//! online, getting load updates), cancels, a thousand SSE watchers held open on
//! long-lived online jobs, and abrupt disconnects (half requests, cut bodies, requests
//! abandoned mid-solve, streams reset mid-event). Then it checks what the issue asks:
//! no 5xx but the 503s of admission control (on both sides of the wire), resident
//! memory flat after warm-up, the open-streams and job gauges back to zero, a graceful
//! exit on SIGTERM, and every finished job's Solution, and every sync solve's, equal to
//! a direct library solve with the same seed (online jobs replayed through `Ep::set_load`
//! at the generations their `load` events name). Exits non-zero if any invariant fails.
//!
//! `cargo bench --bench soak -- --duration-secs 300` runs it in full; without `--bench`
//! (as `cargo test --all-targets` runs bench binaries) it is a 3-second mini-soak with 50
//! watchers and the same checks.

mod support;

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use clap::Parser;
use grasp_force::ep::Ep;
use grasp_force::model::{Load, LoadInput, Problem, ProblemInput};
use grasp_force::request::{
    Encoding, FrictionModel, Method, Objective, Request, RequestInput, SolverConfig, SolverInput,
};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::server::Limits;
use grasp_force::solution::Status;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use support::{EventStream, Server, ServerFlags};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::Instant;

#[derive(Parser, Debug)]
#[command(ignore_errors = true)]
struct Args {
    /// How long the load runs, in seconds [default: 300 under `cargo bench`, 3 otherwise].
    #[arg(long, env = "SOAK_DURATION_SECS")]
    duration_secs: Option<u64>,
    /// SSE watchers held open at once [default: 1000, 50 in the quick run].
    #[arg(long, env = "SOAK_WATCHERS")]
    watchers: Option<usize>,
    /// Memory before this is warm-up [default: 60 s, a third of the quick run].
    #[arg(long)]
    warmup_secs: Option<u64>,
    /// Seeds the client's choices and the EP seeds it sends.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Passed by `cargo bench`.
    #[arg(long, hide = true)]
    bench: bool,
}

/// What one run does: the full soak or the quick one.
#[derive(Debug, Clone)]
struct Plan {
    duration: Duration,
    warmup: Duration,
    watchers: usize,
    /// Long-lived online jobs the watchers watch.
    hosts: usize,
    /// Tasks issuing the mix of other requests.
    mixers: usize,
    host_life: (u64, u64),
    /// Between two load updates of a host job, in ms.
    host_put: (u64, u64),
    /// How long a watcher stays on one stream before it hangs up, in ms.
    hold: (u64, u64),
    sample_every: Duration,
    online_idle_secs: u64,
    /// How long one job may take to end once asked to (a hang beyond).
    patience: Duration,
}

impl Plan {
    fn from(args: &Args) -> Plan {
        let full = args.bench || args.duration_secs.is_some();
        let duration =
            Duration::from_secs(args.duration_secs.unwrap_or(if full { 300 } else { 3 }));
        let watchers = args.watchers.unwrap_or(if full { 1000 } else { 50 });
        let warmup = args
            .warmup_secs
            .map_or(
                if full {
                    Duration::from_secs(60)
                } else {
                    duration / 3
                },
                Duration::from_secs,
            )
            .min(duration / 2);
        let secs = duration.as_millis() as u64;
        Plan {
            duration,
            warmup,
            watchers,
            hosts: (watchers / 50).clamp(2, 40),
            mixers: if full { 6 } else { 3 },
            // Hosts live a fraction of the run, so several generations of them come and go.
            host_life: if full {
                (10_000, 40_000)
            } else {
                (secs / 3, secs / 2)
            },
            host_put: if full { (300, 1500) } else { (100, 400) },
            hold: if full { (3_000, 30_000) } else { (300, secs) },
            sample_every: if full {
                Duration::from_secs(2)
            } else {
                Duration::from_millis(100)
            },
            online_idle_secs: if full { 2 } else { 1 },
            patience: Duration::from_secs(if full { 120 } else { 30 }),
        }
    }
}

// The server's limits, passed as flags and used again by the library replay, so both
// sides cap a request's EP settings the same way (`Limits::cap_solver`).
const MAX_GENERATIONS: u64 = 20_000;
const SOLVE_TIME_LIMIT_MS: u64 = 10_000;
const JOB_TIME_LIMIT_MS: u64 = 600_000;
const WORKERS: usize = 2;
const QUEUE: usize = 16;

fn limits() -> Limits {
    Limits {
        max_generations: MAX_GENERATIONS,
        solve_time_limit: Duration::from_millis(SOLVE_TIME_LIMIT_MS),
        job_time_limit: Duration::from_millis(JOB_TIME_LIMIT_MS),
        ..Limits::default()
    }
}

fn server_flags(plan: &Plan) -> ServerFlags {
    ServerFlags::default()
        .set("--workers", WORKERS)
        .set("--queue", QUEUE)
        .set("--max-generations", MAX_GENERATIONS)
        .set("--solve-time-limit-ms", SOLVE_TIME_LIMIT_MS)
        .set("--job-time-limit-ms", JOB_TIME_LIMIT_MS)
        // Room for every watcher plus the recorders and the streams reset on purpose;
        // the per-job limit is generous because watchers crowd the hosts that exist.
        .set("--max-streams", plan.watchers + 256)
        .set("--streams-per-job", plan.watchers / plan.hosts * 3 + 32)
        // A recorder must see every `load` event to replay a job; a deeper buffer lets
        // it fall behind for longer on a starved machine before it would skip one.
        .set("--stream-buffer", 4096)
        .set("--online-idle-secs", plan.online_idle_secs)
        // Few retained jobs (each keeps its event buffer), so that the retention queue is full (memory at its steady
        // state) well inside the warm-up.
        .set("--jobs-retained", 100)
        .set("--retention-secs", 60)
        .set("--keep-alive-secs", 2)
        .set("--shutdown-grace-secs", 10)
}

/// Requests counted by kind and outcome, and the invariant violations seen on the way.
#[derive(Default)]
struct Tally {
    counts: Mutex<BTreeMap<(String, String), u64>>,
    failures: Mutex<Vec<String>>,
}

impl Tally {
    fn count(&self, kind: &str, outcome: impl Into<String>) {
        *self
            .counts
            .lock()
            .unwrap()
            .entry((kind.to_owned(), outcome.into()))
            .or_default() += 1;
    }

    fn fail(&self, what: impl Into<String>) {
        let what = what.into();
        eprintln!("FAIL: {what}");
        self.failures.lock().unwrap().push(what);
    }

    /// Counts a response; a 5xx other than admission control's 503 is a failure.
    fn status(&self, kind: &str, status: u16, body: &str) {
        if status == 503 {
            let slug = serde_json::from_str::<Value>(body)
                .ok()
                .and_then(|problem| problem["type"].as_str().map(str::to_owned))
                .unwrap_or_default();
            let slug = slug
                .trim_start_matches("urn:grasp-force:problem:")
                .to_owned();
            if slug != "overloaded" && slug != "too-many-streams" {
                self.fail(format!("{kind}: 503 not from admission control: {body}"));
            }
            self.count(kind, format!("503 {slug}"));
        } else {
            if status >= 500 {
                self.fail(format!("{kind}: {status}: {body}"));
            }
            self.count(kind, status.to_string());
        }
    }
}

/// A finished piece of work to compare with the library.
enum Record {
    Solve { request: RequestInput, body: String },
    Job(JobRecord),
}

struct JobRecord {
    id: String,
    problem: ProblemInput,
    solver: SolverInput,
    online: bool,
    /// Every load the server accepted, by the version it gave it.
    loads: HashMap<u64, LoadInput>,
    /// The `load` events: the version taken and the last generation before it.
    applied: Vec<(u64, u64)>,
    /// Why the job cannot be replayed, if it cannot (a recorder that skipped events).
    unreplayable: Option<String>,
    state: String,
    solution: Option<Value>,
}

struct Soak {
    plan: Plan,
    url: String,
    api: reqwest::Client,
    sse: reqwest::Client,
    problems: Vec<ProblemInput>,
    deadline: Instant,
    tally: Tally,
    /// The job each host slot runs now, for watchers to pick.
    hosts: Mutex<Vec<Option<String>>>,
    watching: AtomicUsize,
    peak_watching: AtomicUsize,
    records: Mutex<Vec<Record>>,
}

impl Soak {
    fn over(&self) -> bool {
        Instant::now() >= self.deadline
    }

    fn problem(&self, rng: &mut ChaCha8Rng) -> ProblemInput {
        self.problems[rng.random_range(0..self.problems.len())].clone()
    }

    /// Sends a request, counts its outcome, and gives back status and body.
    async fn send(&self, kind: &str, request: reqwest::RequestBuilder) -> Option<(u16, String)> {
        match request.send().await {
            Ok(response) => {
                let status = response.status().as_u16();
                match response.text().await {
                    Ok(body) => {
                        self.tally.status(kind, status, &body);
                        Some((status, body))
                    }
                    Err(error) => {
                        self.tally.fail(format!("{kind}: body lost: {error}"));
                        self.tally.count(kind, "body lost");
                        None
                    }
                }
            }
            Err(error) => {
                self.tally.fail(format!("{kind}: transport error: {error}"));
                self.tally.count(kind, "transport error");
                None
            }
        }
    }

    async fn solve(&self, rng: &mut ChaCha8Rng, method: Method) {
        let solver = match method {
            Method::Exact => SolverInput {
                method: Some(Method::Exact),
                objective: Some(if rng.random_bool(0.3) {
                    Objective::Normal
                } else {
                    Objective::Total
                }),
                friction_model: rng
                    .random_bool(0.3)
                    .then(|| FrictionModel::Pyramid(rng.random_range(3..=12))),
                ..SolverInput::default()
            },
            Method::Ep => ep_solver(rng, (100, 1500)),
        };
        let request = RequestInput {
            problem: self.problem(rng),
            solver,
        };
        let kind = match method {
            Method::Exact => "POST /v1/solve exact",
            Method::Ep => "POST /v1/solve ep",
        };
        let sent = self
            .api
            .post(format!("{}/v1/solve", self.url))
            .json(&request);
        if let Some((200, body)) = self.send(kind, sent).await {
            self.records
                .lock()
                .unwrap()
                .push(Record::Solve { request, body });
        }
    }

    /// A job from creation to its end: a recorder watches every event, and the job is
    /// left alone, cancelled, or given loads, as `script` says.
    async fn job(&self, rng: &mut ChaCha8Rng, script: JobScript, host: Option<usize>) {
        let online = !matches!(script, JobScript::Plain | JobScript::CancelAfter(_));
        // Hosts must outlive their script: the default encoding on a feasible grasp
        // converges and parks rather than running into its generation limit.
        let (problem, solver) = if host.is_some() {
            let problem =
                self.problems[rng.random_range(0..self.problems.len() - INFEASIBLE)].clone();
            let solver = SolverInput {
                encoding: None,
                ..ep_solver(rng, (5000, 20000))
            };
            (problem, solver)
        } else {
            (self.problem(rng), ep_solver(rng, (200, 5000)))
        };
        let kind = if host.is_some() {
            "POST /v1/jobs host"
        } else if online {
            "POST /v1/jobs online"
        } else {
            "POST /v1/jobs"
        };
        let body = json!({"problem": problem, "solver": solver, "online": online});
        let sent = self.api.post(format!("{}/v1/jobs", self.url)).json(&body);
        let Some((201, created)) = self.send(kind, sent).await else {
            return;
        };
        let id = serde_json::from_str::<Value>(&created).expect("a job view")["id"]
            .as_str()
            .expect("an id")
            .to_owned();
        let mut record = JobRecord {
            id: id.clone(),
            problem: problem.clone(),
            solver,
            online,
            loads: HashMap::new(),
            applied: Vec::new(),
            unreplayable: None,
            state: String::new(),
            solution: None,
        };
        // The recorder subscribes before the first load is sent, so it sees every one.
        let recorder = self.open_recorder(&id).await;
        if recorder.is_none() {
            record.unreplayable = Some("no recorder (streams full)".to_owned());
        }
        let recorder = recorder.map(|stream| tokio::spawn(record_events(stream)));
        if let Some(slot) = host {
            self.hosts.lock().unwrap()[slot] = Some(id.clone());
        }
        match script {
            JobScript::Plain => {}
            JobScript::CancelAfter(ms) => {
                tokio::time::sleep(Duration::from_millis(ms)).await;
                self.cancel(&id).await;
            }
            JobScript::Online { loads, cancel } => {
                for _ in 0..loads {
                    tokio::time::sleep(Duration::from_millis(rng.random_range(0..300))).await;
                    self.put_load(rng, &id, &problem, &mut record).await;
                }
                if cancel {
                    self.cancel(&id).await;
                }
            }
            JobScript::Host { life, cancel } => {
                let until = Instant::now() + life;
                while Instant::now() < until && !self.over() {
                    let (low, high) = self.plan.host_put;
                    tokio::time::sleep(Duration::from_millis(rng.random_range(low..high))).await;
                    if self.put_load(rng, &id, &problem, &mut record).await == Some(409) {
                        break;
                    }
                }
                if let Some(slot) = host {
                    self.hosts.lock().unwrap()[slot] = None;
                }
                if cancel {
                    self.cancel(&id).await;
                }
            }
        }
        let Some(recorder) = recorder else {
            self.poll_finished(&id, &mut record).await;
            self.records.lock().unwrap().push(Record::Job(record));
            return;
        };
        let ended = match tokio::time::timeout(self.plan.patience, recorder).await {
            Ok(Ok(ended)) => ended,
            Ok(Err(panic)) => panic!("a recorder panicked: {panic}"),
            Err(_) => {
                self.tally.fail(format!(
                    "job {id}: no `done` within {:?}",
                    self.plan.patience
                ));
                return;
            }
        };
        match ended {
            Ok(seen) => {
                record.applied = seen.applied;
                if let Some(reason) = seen.incomplete {
                    record.unreplayable = Some(reason);
                }
                record.state = seen.state;
                record.solution = seen.solution;
                self.check_view(&id, &record).await;
            }
            Err(broken) => self.tally.fail(format!("job {id}: recorder: {broken}")),
        }
        self.records.lock().unwrap().push(Record::Job(record));
    }

    async fn open_recorder(&self, id: &str) -> Option<EventStream> {
        let kind = "GET /v1/jobs/{id}/events recorder";
        let url = format!("{}/v1/jobs/{id}/events?every={}", self.url, u64::MAX);
        let response = match self.sse.get(url).send().await {
            Ok(response) => response,
            Err(error) => {
                self.tally.fail(format!("{kind}: transport error: {error}"));
                return None;
            }
        };
        let status = response.status().as_u16();
        if status != 200 {
            let body = response.text().await.unwrap_or_default();
            self.tally.status(kind, status, &body);
            return None;
        }
        self.tally.count(kind, "200");
        Some(EventStream::new(response))
    }

    async fn put_load(
        &self,
        rng: &mut ChaCha8Rng,
        id: &str,
        problem: &ProblemInput,
        record: &mut JobRecord,
    ) -> Option<u16> {
        let load = LoadInput {
            force: problem
                .load
                .force
                .iter()
                .map(|f| f * rng.random_range(0.7..1.3) + rng.random_range(-0.3..0.3))
                .collect(),
            torque: problem.load.torque.clone(),
            point: problem.load.point.clone(),
        };
        let sent = self
            .api
            .put(format!("{}/v1/jobs/{id}/load", self.url))
            .json(&load);
        let (status, body) = self.send("PUT /v1/jobs/{id}/load", sent).await?;
        if status == 200 {
            let accepted: Value = serde_json::from_str(&body).expect("a load answer");
            let version = accepted["load_version"].as_u64().expect("a load version");
            record.loads.insert(version, load);
        }
        Some(status)
    }

    async fn cancel(&self, id: &str) {
        let sent = self.api.delete(format!("{}/v1/jobs/{id}", self.url));
        if let Some((status, body)) = self.send("DELETE /v1/jobs/{id}", sent).await
            && status != 202
            && status != 409
        {
            self.tally.fail(format!("DELETE {id}: {status} {body}"));
        }
    }

    /// A job no recorder watched: polls it until it has finished.
    async fn poll_finished(&self, id: &str, record: &mut JobRecord) {
        let until = Instant::now() + self.plan.patience;
        while Instant::now() < until {
            let sent = self.api.get(format!("{}/v1/jobs/{id}", self.url));
            let Some((200, body)) = self.send("GET /v1/jobs/{id}", sent).await else {
                return;
            };
            let view: Value = serde_json::from_str(&body).expect("a job view");
            let state = view["state"].as_str().unwrap_or_default();
            if matches!(state, "done" | "cancelled" | "failed") {
                record.state = state.to_owned();
                record.solution = Some(view["solution"].clone()).filter(|s| !s.is_null());
                return;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        self.tally.fail(format!(
            "job {id}: not finished within {:?}",
            self.plan.patience
        ));
    }

    /// `GET /v1/jobs/{id}` after `done` shows the same state and Solution.
    async fn check_view(&self, id: &str, record: &JobRecord) {
        let sent = self.api.get(format!("{}/v1/jobs/{id}", self.url));
        let Some((200, body)) = self.send("GET /v1/jobs/{id}", sent).await else {
            return;
        };
        let view: Value = serde_json::from_str(&body).expect("a job view");
        let solution = Some(view["solution"].clone()).filter(|s| !s.is_null());
        if view["state"] != record.state.as_str() || solution != record.solution {
            self.tally
                .fail(format!("job {id}: GET disagrees with its `done` event"));
        }
    }

    /// One SSE watcher: opens a stream on some host job, reads it for a while, then
    /// hangs up abruptly or reads it to its `done`, and starts over, until the run ends.
    async fn watch(&self, mut rng: ChaCha8Rng) {
        let kind = "GET /v1/jobs/{id}/events watcher";
        while !self.over() {
            let id = {
                let hosts = self.hosts.lock().unwrap();
                let live: Vec<&String> = hosts.iter().flatten().collect();
                (!live.is_empty()).then(|| live[rng.random_range(0..live.len())].clone())
            };
            let Some(id) = id else {
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            };
            // Mostly thinned: an unthinned watcher costs the server a write per generation.
            let every = [1, 10, 10, 100, 100, 100, 1000, 1000][rng.random_range(0..8)];
            let url = format!("{}/v1/jobs/{id}/events?every={every}", self.url);
            let response = match self.sse.get(url).send().await {
                Ok(response) => response,
                Err(error) => {
                    self.tally.fail(format!("{kind}: transport error: {error}"));
                    continue;
                }
            };
            let status = response.status().as_u16();
            if status != 200 {
                let body = response.text().await.unwrap_or_default();
                // A host that finished and was forgotten between the pick and the GET.
                self.tally.status(kind, status, &body);
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
            self.tally.count(kind, "200");
            let open = self.watching.fetch_add(1, Ordering::SeqCst) + 1;
            self.peak_watching.fetch_max(open, Ordering::SeqCst);
            let (low, high) = self.plan.hold;
            let hold = Duration::from_millis(rng.random_range(low..high.max(low + 1)));
            let outcome = read_for(EventStream::new(response), hold).await;
            self.watching.fetch_sub(1, Ordering::SeqCst);
            match outcome {
                Ok(true) => {
                    self.tally.count("SSE watcher", "read to done");
                    // Its host has finished; give the slot a moment to start the next.
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Ok(false) => self.tally.count("SSE watcher", "hung up mid-stream"),
                Err(error) => {
                    self.tally.fail(format!("watcher on {id}: {error}"));
                    self.tally.count("SSE watcher", "broken stream");
                }
            }
        }
    }

    /// The other traffic, one action at a time until the run ends.
    async fn mix(&self, mut rng: ChaCha8Rng) {
        while !self.over() {
            let pick = rng.random_range(0..100);
            match pick {
                0..20 => self.solve(&mut rng, Method::Exact).await,
                20..34 => self.solve(&mut rng, Method::Ep).await,
                34..44 => self.job(&mut rng, JobScript::Plain, None).await,
                44..50 => {
                    let ms = rng.random_range(0..40);
                    self.job(&mut rng, JobScript::CancelAfter(ms), None).await;
                }
                50..58 => {
                    let script = JobScript::Online {
                        loads: rng.random_range(1..4),
                        cancel: rng.random_bool(0.3),
                    };
                    self.job(&mut rng, script, None).await;
                }
                58..88 => self.disconnect(&mut rng).await,
                _ => self.misc(&mut rng).await,
            }
            tokio::time::sleep(Duration::from_millis(rng.random_range(0..20))).await;
        }
    }

    /// A client that goes away at an awkward moment.
    async fn disconnect(&self, rng: &mut ChaCha8Rng) {
        let request = RequestInput {
            problem: self.problem(rng),
            solver: ep_solver(rng, (5000, 20000)),
        };
        let body = serde_json::to_string(&request).expect("a body");
        let head = format!(
            "POST /v1/solve HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            self.url.trim_start_matches("http://"),
            body.len()
        );
        let mode = rng.random_range(0..7);
        let kind = [
            "disconnect: idle connection",
            "disconnect: half a request line",
            "disconnect: headers cut",
            "disconnect: body cut",
            "disconnect: EP solve abandoned unread",
            "disconnect: EP solve timed out by the client",
            "disconnect: stream reset mid-event",
        ][mode];
        if mode == 5 {
            let sent = self
                .api
                .post(format!("{}/v1/solve", self.url))
                .json(&request)
                .timeout(Duration::from_millis(rng.random_range(1..30)));
            match sent.send().await {
                Ok(response) => {
                    let status = response.status().as_u16();
                    match response.text().await {
                        Ok(body) => self.tally.status(kind, status, &body),
                        Err(_) => self.tally.count(kind, "dropped mid-body (intended)"),
                    }
                }
                Err(_) => self
                    .tally
                    .count(kind, "dropped before the answer (intended)"),
            }
            return;
        }
        let addr = self.url.trim_start_matches("http://").to_owned();
        let Ok(mut stream) = TcpStream::connect(&addr).await else {
            self.tally.fail(format!("{kind}: cannot connect"));
            return;
        };
        let written = match mode {
            0 => Ok(()),
            1 => stream.write_all(b"POST /v1/so").await,
            2 => {
                stream
                    .write_all(&head.as_bytes()[..head.len() * 2 / 3])
                    .await
            }
            3 => {
                let cut = format!("{head}{}", &body[..body.len() / 2]);
                stream.write_all(cut.as_bytes()).await
            }
            4 => stream.write_all(format!("{head}{body}").as_bytes()).await,
            _ => {
                let id = self.hosts.lock().unwrap().iter().flatten().next().cloned();
                let Some(id) = id else {
                    self.tally.count(kind, "skipped: no host job");
                    return;
                };
                let get = format!(
                    "GET /v1/jobs/{id}/events HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n"
                );
                let sent = stream.write_all(get.as_bytes()).await;
                let mut buffer = [0u8; 512];
                let read =
                    tokio::time::timeout(Duration::from_secs(5), stream.read(&mut buffer)).await;
                if !matches!(read, Ok(Ok(n)) if n > 0) {
                    self.tally
                        .fail(format!("{kind}: nothing read from the stream"));
                }
                sent
            }
        };
        if let Err(error) = written {
            self.tally.fail(format!("{kind}: write failed: {error}"));
            return;
        }
        if mode == 4 {
            tokio::time::sleep(Duration::from_millis(rng.random_range(0..20))).await;
        }
        // An RST rather than a FIN for half of them: the harsher way to go.
        if rng.random_bool(0.5) {
            let _ = stream.set_zero_linger();
        }
        drop(stream);
        self.tally.count(kind, "closed (intended)");
    }

    async fn misc(&self, rng: &mut ChaCha8Rng) {
        let url = &self.url;
        let (kind, request) = match rng.random_range(0..7) {
            0 => ("GET /healthz", self.api.get(format!("{url}/healthz"))),
            1 => ("GET /readyz", self.api.get(format!("{url}/readyz"))),
            2 => ("GET /metrics", self.api.get(format!("{url}/metrics"))),
            3 => (
                "GET /v1/jobs/{unknown}",
                self.api.get(format!("{url}/v1/jobs/0000000000000000")),
            ),
            4 => (
                "DELETE /v1/jobs/{unknown}",
                self.api.delete(format!("{url}/v1/jobs/0000000000000000")),
            ),
            5 => (
                "POST /v1/solve malformed",
                self.api
                    .post(format!("{url}/v1/solve"))
                    .header("content-type", "application/json")
                    .body("{\"problem\": [1, 2"),
            ),
            _ => (
                "POST /v1/solve invalid",
                self.api
                    .post(format!("{url}/v1/solve"))
                    .json(&json!({"problem": {"contacts": [], "load": {"force": [0, 0, -5]}}})),
            ),
        };
        self.send(kind, request).await;
    }
}

#[derive(Debug, Clone, Copy)]
enum JobScript {
    Plain,
    CancelAfter(u64),
    Online { loads: u32, cancel: bool },
    Host { life: Duration, cancel: bool },
}

/// EP settings with a seed and a generation limit (never a wall-time limit: a time
/// limit would make the answer depend on the machine's load).
fn ep_solver(rng: &mut ChaCha8Rng, generations: (u64, u64)) -> SolverInput {
    let encoding = match rng.random_range(0..10) {
        0..6 => None,
        6..9 => Some(Encoding::NullSpace),
        _ => Some(Encoding::Normal),
    };
    SolverInput {
        method: Some(Method::Ep),
        encoding,
        seed: Some(rng.random()),
        max_generations: Some(rng.random_range(generations.0..generations.1)),
        ..SolverInput::default()
    }
}

/// What a recorder saw of a job.
struct Seen {
    applied: Vec<(u64, u64)>,
    incomplete: Option<String>,
    state: String,
    solution: Option<Value>,
}

/// Reads a job's stream to its `done`, keeping the loads it took and where, and checks
/// the stream's shape: a snapshot first, increasing ids, nothing after `done`.
async fn record_events(mut stream: EventStream) -> Result<Seen, String> {
    let mut seen = Seen {
        applied: Vec::new(),
        incomplete: None,
        state: String::new(),
        solution: None,
    };
    let mut shape = Shape::default();
    loop {
        let Some(event) = stream.next().await? else {
            return Err("the stream ended without `done`".to_owned());
        };
        shape.check(&event)?;
        if event.event == "snapshot" {
            if event.data["load_version"] != 0 {
                return Err(format!("a load before the first was sent: {}", event.data));
            }
            continue;
        }
        match event.event.as_str() {
            "load" => seen.applied.push((
                event.data["load_version"]
                    .as_u64()
                    .ok_or("a load version")?,
                event.data["generation"].as_u64().ok_or("a generation")?,
            )),
            "lagged" => seen.incomplete = Some(format!("recorder skipped events: {}", event.data)),
            "done" => {
                seen.state = event.data["state"].as_str().unwrap_or_default().to_owned();
                seen.solution = Some(event.data["solution"].clone()).filter(|s| !s.is_null());
                return match stream.next().await? {
                    None => Ok(seen),
                    Some(after) => Err(format!("`{}` after `done`", after.event)),
                };
            }
            "shutdown" => return Err("`shutdown` during the run".to_owned()),
            _ => {}
        }
    }
}

/// A stream's shape, checked event by event: a snapshot first, then strictly increasing
/// ids, except that a finished job's `done` follows its snapshot with the snapshot's id
/// (the snapshot reflects every event up to and including it).
#[derive(Default)]
struct Shape {
    last: Option<(u64, bool)>,
}

impl Shape {
    fn check(&mut self, event: &support::SseEvent) -> Result<(), String> {
        let Some(id) = event.id else {
            return Err(format!("`{}` without an id: {}", event.event, event.data));
        };
        match self.last {
            None if event.event != "snapshot" => {
                return Err(format!("opened with `{}`", event.event));
            }
            Some((last, after_snapshot)) => {
                let replayed_done = after_snapshot && event.event == "done" && id == last;
                if id <= last && !replayed_done {
                    return Err(format!("`{}` with id {id} after {last}", event.event));
                }
            }
            None => {}
        }
        self.last = Some((id, event.event == "snapshot"));
        Ok(())
    }
}

/// Reads a stream for `hold` or to its end; true if it ended with `done`.
async fn read_for(mut stream: EventStream, hold: Duration) -> Result<bool, String> {
    let until = Instant::now() + hold;
    let mut shape = Shape::default();
    loop {
        let next = tokio::time::timeout_at(until, stream.next()).await;
        let Ok(next) = next else {
            // Dropping the body mid-stream closes the connection under the server.
            return Ok(false);
        };
        let Some(event) = next? else {
            return Err("the stream ended without `done`".to_owned());
        };
        shape.check(&event)?;
        match event.event.as_str() {
            "done" => {
                return match stream.next().await? {
                    None => Ok(true),
                    Some(after) => Err(format!("`{}` after `done`", after.event)),
                };
            }
            "shutdown" => return Err("`shutdown` during the run".to_owned()),
            _ => {}
        }
    }
}

/// How many of the problems, the last ones, no grasp can hold.
const INFEASIBLE: usize = 2;

fn problems() -> Vec<ProblemInput> {
    let mut problems: Vec<ProblemInput> = [
        "paper-ex1-iso",
        "paper-ex1-ortho",
        "paper-ex2-iso",
        "paper-ex2-ortho",
    ]
    .iter()
    .map(|name| {
        let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
        serde_json::from_str(&std::fs::read_to_string(&path).expect("an example"))
            .expect("a problem")
    })
    .collect();
    for seed in 0..12 {
        let contacts = [3, 4, 6, 8][seed as usize % 4];
        problems.push(scenario::feasible(
            seed,
            contacts,
            ScenarioOptions::default(),
        ));
    }
    for seed in 0..INFEASIBLE as u64 {
        problems.push(scenario::infeasible(seed, 4, ScenarioOptions::default()));
    }
    problems
}

/// The Solution JSON without its wall time, the one field a replay cannot reproduce.
fn comparable(mut solution: Value) -> Value {
    if let Some(object) = solution.as_object_mut() {
        object.remove("elapsed_us");
    }
    solution
}

/// Both sides through the same JSON text parser, so equal values mean equal f64s.
fn reparsed(solution: &grasp_force::Solution) -> Value {
    serde_json::from_str(&serde_json::to_string(solution).expect("serialised")).expect("JSON")
}

/// How a record compares with the library.
enum Verdict {
    Same,
    Differs(String),
    Skipped(&'static str),
}

fn replay(record: &Record) -> Verdict {
    let limits = limits();
    match record {
        Record::Solve { request, body } => {
            let server: Value = serde_json::from_str(body).expect("a Solution");
            let status = server["status"].as_str().unwrap_or_default();
            if status == "time_limit" {
                return Verdict::Skipped("sync EP solve stopped by the wall clock");
            }
            let solver = limits
                .cap_solver(&request.solver, limits.solve_time_limit)
                .expect("the server accepted it");
            let problem = Problem::from_input_at(&request.problem, limits.max_contacts, "problem")
                .expect("the server accepted it");
            let config =
                SolverConfig::from_input(&solver, "solver").expect("the server accepted it");
            let library =
                grasp_force::solve(&Request::new(problem, config)).expect("a library solve");
            same(comparable(server), comparable(reparsed(&library)))
        }
        Record::Job(job) => {
            if job.state == "cancelled" {
                return Verdict::Skipped("cancelled job");
            }
            let Some(server) = &job.solution else {
                return Verdict::Differs(format!(
                    "job {} ended {} without a Solution",
                    job.id, job.state
                ));
            };
            match (
                job.state.as_str(),
                server["status"].as_str().unwrap_or_default(),
            ) {
                // An EP answer on a grasp the exact solver proves infeasible is `infeasible`.
                ("done", "converged" | "generation_limit" | "evaluation_limit" | "infeasible") => {}
                ("done", "time_limit") => return Verdict::Skipped("job stopped by the wall clock"),
                (state, status) => {
                    return Verdict::Differs(format!("job {} ended {state}/{status}", job.id));
                }
            }
            if job.unreplayable.is_some() && !job.loads.is_empty() {
                return Verdict::Skipped("online job whose load events were not all seen");
            }
            let mut solver = limits
                .cap_solver(&job.solver, limits.job_time_limit)
                .expect("the server accepted it");
            solver.method = Some(Method::Ep);
            let problem = Problem::from_input_at(&job.problem, limits.max_contacts, "problem")
                .expect("the server accepted it");
            let config =
                SolverConfig::from_input(&solver, "solver").expect("the server accepted it");
            let library = if job.applied.is_empty() {
                grasp_force::solve(&Request::new(problem, config)).expect("a library solve")
            } else {
                match warm_replay(job, &problem, &config) {
                    Ok(solution) => solution,
                    Err(why) => return Verdict::Differs(format!("job {}: {why}", job.id)),
                }
            };
            match same(comparable(server.clone()), comparable(reparsed(&library))) {
                Verdict::Differs(why) => Verdict::Differs(format!(
                    "job {} (online {}, status {}, solver {:?}, loads {:?}): {why}",
                    job.id,
                    job.online,
                    server["status"],
                    job.solver,
                    job.loads.keys().collect::<Vec<_>>()
                )),
                verdict => verdict,
            }
        }
    }
}

/// The server's runner, step for step: each new load between the generations its
/// `load` event names, then on to the stop criterion under the last one.
fn warm_replay(
    job: &JobRecord,
    problem: &Problem,
    config: &SolverConfig,
) -> Result<grasp_force::Solution, String> {
    let mut ep = Ep::new(problem, config).map_err(|error| error.to_string())?;
    for (version, generation) in &job.applied {
        let input = job
            .loads
            .get(version)
            .ok_or_else(|| format!("load version {version} was never acknowledged"))?;
        while ep.generation() < *generation {
            ep.step();
            if let Some(status) = ep.stop_reason()
                && status != Status::Converged
            {
                return Err(format!(
                    "the library stopped ({status:?}) at {} before load {version} at {generation}",
                    ep.generation()
                ));
            }
        }
        if ep.generation() != *generation {
            return Err(format!(
                "load {version} at generation {generation}, the library is at {}",
                ep.generation()
            ));
        }
        ep.set_load(Load::from_input(input, "").map_err(|error| error.to_string())?);
    }
    loop {
        ep.step();
        if let Some(status) = ep.stop_reason() {
            return ep.solution(status).map_err(|error| error.to_string());
        }
    }
}

fn same(server: Value, library: Value) -> Verdict {
    if server == library {
        return Verdict::Same;
    }
    let differing: Vec<String> = match (server.as_object(), library.as_object()) {
        (Some(a), Some(b)) => a
            .keys()
            .chain(b.keys())
            .filter(|key| a.get(*key) != b.get(*key))
            .map(|key| format!("{key}: server {:?} library {:?}", a.get(key), b.get(key)))
            .collect(),
        _ => vec![format!("server {server} library {library}")],
    };
    Verdict::Differs(differing.join("; "))
}

fn mib(kib: u64) -> String {
    format!("{:.1} MiB", kib as f64 / 1024.0)
}

fn median(values: &mut [u64]) -> u64 {
    values.sort_unstable();
    values[values.len() / 2]
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let plan = Plan::from(&args);
    let wanted_files = (plan.watchers as u64) * 2 + 1024;
    let files = support::raise_open_files(wanted_files);
    assert!(
        files >= wanted_files,
        "the open-file limit is {files}; {wanted_files} are needed (raise `ulimit -n`)"
    );
    let mut server = Server::spawn(&server_flags(&plan));
    let pid = server.pid();
    let url = format!("http://{}", server.addr);
    println!(
        "soak: {:?} against pid {pid} at {url}, {} watchers on {} hosts, {} mixers, warm-up {:?}, open-file limit {files}",
        plan.duration, plan.watchers, plan.hosts, plan.mixers, plan.warmup
    );
    let started = Instant::now();
    let soak = Arc::new(Soak {
        url: url.clone(),
        api: reqwest::Client::builder()
            .timeout(Duration::from_secs(60))
            .build()
            .expect("a client"),
        // Streams stay open for as long as their job; keep-alive comments every couple of
        // seconds keep a healthy one from tripping the read timeout.
        sse: reqwest::Client::builder()
            .read_timeout(Duration::from_secs(30))
            .build()
            .expect("a client"),
        problems: problems(),
        deadline: started + plan.duration,
        tally: Tally::default(),
        hosts: Mutex::new(vec![None; plan.hosts]),
        watching: AtomicUsize::new(0),
        peak_watching: AtomicUsize::new(0),
        records: Mutex::new(Vec::new()),
        plan: plan.clone(),
    });

    // Memory and gauges, sampled through the run.
    let sampler = {
        let soak = soak.clone();
        tokio::spawn(async move {
            let mut samples = Vec::new();
            let mut peak_streams = 0.0f64;
            while !soak.over() {
                if let Some(rss) = support::proc_status_kib(pid, "VmRSS") {
                    samples.push((started.elapsed(), rss));
                }
                let metrics = support::scrape(&soak.api, &soak.url).await;
                peak_streams = peak_streams.max(
                    metrics
                        .get("grasp_force_open_streams")
                        .copied()
                        .unwrap_or(0.0),
                );
                tokio::time::sleep(soak.plan.sample_every).await;
            }
            (samples, peak_streams)
        })
    };

    let mut tasks = Vec::new();
    for slot in 0..plan.hosts {
        let soak = soak.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ (0x1000 + slot as u64));
        tasks.push(tokio::spawn(async move {
            while !soak.over() {
                let (low, high) = soak.plan.host_life;
                let life = Duration::from_millis(rng.random_range(low..high.max(low + 1)));
                let script = JobScript::Host {
                    life,
                    cancel: rng.random_bool(0.5),
                };
                soak.job(&mut rng, script, Some(slot)).await;
            }
        }));
    }
    for index in 0..plan.watchers {
        let soak = soak.clone();
        let rng = ChaCha8Rng::seed_from_u64(args.seed ^ (0x10_0000 + index as u64));
        tasks.push(tokio::spawn(async move { soak.watch(rng).await }));
    }
    for index in 0..plan.mixers {
        let soak = soak.clone();
        let rng = ChaCha8Rng::seed_from_u64(args.seed ^ (0x2000 + index as u64));
        tasks.push(tokio::spawn(async move { soak.mix(rng).await }));
    }

    let drain_limit = plan.patience + Duration::from_secs(30);
    let all = futures::future::join_all(tasks);
    let drained = tokio::time::timeout_at(soak.deadline + drain_limit, all).await;
    let load_ended = started.elapsed();
    if drained.is_err() {
        soak.tally.fail(format!(
            "clients still busy {drain_limit:?} after the deadline: a hang"
        ));
    }
    let (samples, peak_streams) = sampler.await.expect("the sampler");

    // Everything has finished on the client side; the server must come back to idle.
    let gauges = [
        "grasp_force_open_streams",
        "grasp_force_jobs{state=\"running\"}",
        "grasp_force_jobs{state=\"queued\"}",
        "grasp_force_jobs{state=\"converged\"}",
        "grasp_force_workers_busy",
        "grasp_force_queued",
    ];
    let settle_started = Instant::now();
    let mut metrics = support::scrape(&soak.api, &url).await;
    while gauges
        .iter()
        .any(|gauge| metrics.get(*gauge).copied().unwrap_or(f64::NAN) != 0.0)
        && settle_started.elapsed() < Duration::from_secs(30)
    {
        tokio::time::sleep(Duration::from_millis(100)).await;
        metrics = support::scrape(&soak.api, &url).await;
    }
    let settled_in = settle_started.elapsed();
    for gauge in gauges {
        let value = metrics.get(gauge).copied();
        if value != Some(0.0) {
            soak.tally
                .fail(format!("{gauge} is {value:?} once everything has finished"));
        }
    }
    let server_5xx: Vec<(String, f64)> = metrics
        .iter()
        .filter(|(series, count)| {
            series.starts_with("grasp_force_http_requests_total")
                && series.contains("status=\"5")
                && !series.contains("status=\"503\"")
                && **count > 0.0
        })
        .map(|(series, count)| (series.clone(), *count))
        .collect();
    if !server_5xx.is_empty() {
        soak.tally
            .fail(format!("the server counted 5xx answers: {server_5xx:?}"));
    }
    let settled_rss = support::proc_status_kib(pid, "VmRSS").unwrap_or(0);
    let peak_rss = support::proc_status_kib(pid, "VmHWM").unwrap_or(0);

    server.terminate();
    let exit = tokio::task::spawn_blocking(move || {
        let status = server.wait_exit(Duration::from_secs(30));
        (status, server.complaints.lock().unwrap().clone())
    })
    .await
    .expect("the waiter");
    match exit.0 {
        Some(status) if status.success() => {}
        other => soak.tally.fail(format!(
            "the server did not exit cleanly on SIGTERM: {other:?}"
        )),
    }

    // Memory: the median of the first fifth after warm-up against that of the last fifth.
    let steady: Vec<u64> = samples
        .iter()
        .filter(|(at, _)| *at >= plan.warmup && *at <= plan.duration)
        .map(|(_, rss)| *rss)
        .collect();
    let window = (steady.len() / 5).max(1);
    let (warm_rss, end_rss) = if steady.is_empty() {
        soak.tally.fail("no memory samples after warm-up");
        (0, 0)
    } else {
        (
            median(&mut steady[..window].to_vec()),
            median(&mut steady[steady.len() - window..].to_vec()),
        )
    };
    let allowed = (warm_rss / 10).max(16 * 1024);
    if end_rss > warm_rss + allowed {
        soak.tally.fail(format!(
            "resident memory grew after warm-up: {} -> {} (allowed +{})",
            mib(warm_rss),
            mib(end_rss),
            mib(allowed)
        ));
    }
    let peak_watching = soak.peak_watching.load(Ordering::SeqCst);
    if peak_watching < plan.watchers {
        soak.tally.fail(format!(
            "at most {peak_watching} of {} watchers were open at once",
            plan.watchers
        ));
    }

    // The library replay, off the async runtime, after the server has gone (so the two
    // cores are the replay's).
    let records = std::mem::take(&mut *soak.records.lock().unwrap());
    let replay_started = std::time::Instant::now();
    let verdicts = tokio::task::spawn_blocking(move || {
        let chunks: Vec<&[Record]> = records.chunks(records.len().div_ceil(2).max(1)).collect();
        let verdicts: Vec<(&'static str, Verdict)> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunks
                .into_iter()
                .map(|chunk| {
                    scope.spawn(move || {
                        chunk
                            .iter()
                            .map(|record| {
                                let what = match record {
                                    Record::Solve { request, .. }
                                        if request.solver.method == Some(Method::Ep) =>
                                    {
                                        "sync EP solve"
                                    }
                                    Record::Solve { .. } => "sync exact solve",
                                    Record::Job(job) if !job.applied.is_empty() => {
                                        "job with load updates"
                                    }
                                    Record::Job(_) => "job without load updates",
                                };
                                (what, replay(record))
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|handle| handle.join().expect("a replay thread"))
                .collect()
        });
        verdicts
    })
    .await
    .expect("the replay");
    let replay_took = replay_started.elapsed();
    let mut comparisons: BTreeMap<(&str, String), u64> = BTreeMap::new();
    for (what, verdict) in &verdicts {
        let outcome = match verdict {
            Verdict::Same => "identical".to_owned(),
            Verdict::Differs(why) => {
                soak.tally
                    .fail(format!("{what} differs from the library: {why}"));
                "DIFFERENT".to_owned()
            }
            Verdict::Skipped(why) => format!("not compared: {why}"),
        };
        *comparisons.entry((what, outcome)).or_default() += 1;
    }

    // The report.
    println!(
        "\n## Soak: {:?} of load, {} watchers, seed {}",
        plan.duration, plan.watchers, args.seed
    );
    println!("\n| request | outcome | count |\n|---|---|---:|");
    let counts = soak.tally.counts.lock().unwrap().clone();
    let mut total = 0;
    for ((kind, outcome), count) in &counts {
        println!("| {kind} | {outcome} | {count} |");
        total += count;
    }
    println!("| all | | {total} |");
    println!("\n| server-side requests (route, method, status) | count |\n|---|---:|");
    for (series, count) in metrics
        .iter()
        .filter(|(s, _)| s.starts_with("grasp_force_http_requests_total"))
    {
        println!(
            "| {} | {count} |",
            series.trim_start_matches("grasp_force_http_requests_total")
        );
    }
    println!("\n| compared with the library | outcome | count |\n|---|---|---:|");
    for ((what, outcome), count) in &comparisons {
        println!("| {what} | {outcome} | {count} |");
    }
    println!("\n| figure | value |\n|---|---|");
    println!(
        "| load phase (until every client task ended) | {:.1} s |",
        load_ended.as_secs_f64()
    );
    println!("| SSE watchers open at once, peak (client side) | {peak_watching} |");
    println!("| open streams, peak sampled (server gauge) | {peak_streams} |");
    println!(
        "| RSS after warm-up (median of the first fifth) | {} |",
        mib(warm_rss)
    );
    println!(
        "| RSS at the end of the load (median of the last fifth) | {} |",
        mib(end_rss)
    );
    println!("| RSS once settled | {} |", mib(settled_rss));
    println!("| RSS peak (VmHWM) | {} |", mib(peak_rss));
    println!(
        "| RSS samples after warm-up | {} every {:?} |",
        steady.len(),
        plan.sample_every
    );
    for gauge in gauges {
        println!(
            "| {gauge} at the end (settled in {:.1} s) | {} |",
            settled_in.as_secs_f64(),
            metrics.get(gauge).copied().unwrap_or(f64::NAN)
        );
    }
    for series in [
        "grasp_force_events_sent_total",
        "grasp_force_events_skipped_total",
        "grasp_force_jobs_created_total",
    ] {
        println!(
            "| {series} | {} |",
            metrics.get(series).copied().unwrap_or(f64::NAN)
        );
    }
    for (series, count) in metrics
        .iter()
        .filter(|(s, _)| s.starts_with("grasp_force_rejected_total"))
    {
        println!("| {series} | {count} |");
    }
    println!("| exit on SIGTERM | {:?} |", exit.0);
    println!("| server WARN/ERROR log lines | {} |", exit.1.len());
    println!(
        "| library replay | {} records in {:.1} s |",
        verdicts.len(),
        replay_took.as_secs_f64()
    );
    for line in exit.1.iter().take(10) {
        println!("log: {line}");
    }
    let failures = soak.tally.failures.lock().unwrap().clone();
    if failures.is_empty() {
        println!("\nsoak: every invariant held");
        std::process::ExitCode::SUCCESS
    } else {
        println!("\nsoak: {} invariant violations:", failures.len());
        for failure in failures.iter().take(50) {
            println!("- {failure}");
        }
        std::process::ExitCode::FAILURE
    }
}
