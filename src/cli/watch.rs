//! `grasp-force watch URL`: follows a job on a server through its event stream and
//! shows it as `solve --progress` shows a local run (the live line, with the job's
//! state, its load version and a sparkline of the recent convergence), notes each load
//! change and convergence on a line of its own, and ends with the job: its summary on
//! stderr, its final Solution JSON on stdout, and an exit code that says how it ended.

mod job_url;
mod remote_job;
mod sse;
mod wire;

use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use futures::StreamExt;
use grasp_force::Solution;
use reqwest::{Client, StatusCode, Url};

use self::job_url::JobUrl;
use self::remote_job::{Happening, RemoteJob};
use self::sse::{SseDecoder, SseEvent};
use super::live_line::{LiveLine, Style};
use super::{stdout, summary};

/// The exit code of a job that finished `cancelled` or `failed`.
const EXIT_JOB_NOT_DONE: u8 = 1;
/// The exit code of a bad URL (as of every other bad argument), and of a URL that names
/// no job on its server (404): either way the argument, not the server, is at fault.
const EXIT_BAD_ARGUMENT: u8 = 2;
/// The exit code of a watch that could not follow the job to its end.
const EXIT_LOST: u8 = 3;
/// The shell's code for an interrupt (128 + SIGINT).
const EXIT_INTERRUPTED: u8 = 130;

const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// For the requests that are not the stream (a history look-up).
const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);
/// A server that vanished without closing the connection: TCP keep-alive notices it
/// within about a minute, whatever the server's own keep-alive comment interval.
const TCP_KEEPALIVE: Duration = Duration::from_secs(30);
const TCP_KEEPALIVE_INTERVAL: Duration = Duration::from_secs(10);
const TCP_KEEPALIVE_RETRIES: u32 = 3;

/// How often the line is brought up to date: on a terminal as often as `solve`'s, in a
/// log once a second.
fn refresh_period(style: Style) -> Duration {
    match style {
        Style::InPlace => Duration::from_millis(100),
        Style::Plain => Duration::from_secs(1),
    }
}

#[derive(Args)]
#[command(
    after_help = "Exit codes: 0 when the job finished `done`; 1 when it finished \
                  `cancelled` or `failed`; 2 for a bad URL or one that names no job (the \
                  server answers 404); 3 when the watch could not follow it to its end \
                  (the server unreachable, another error answer such as 401 or 503, the \
                  server shutting down, the stream cut); 130 on Ctrl-C. \
                  The live line and the notes go to stderr (plain lines, one a second, \
                  when it is not a terminal); the final Solution JSON to stdout."
)]
pub struct WatchArgs {
    /// The job: `http://HOST:PORT/v1/jobs/ID` (the `Location` of `POST /v1/jobs`) or
    /// its page, `http://HOST:PORT/jobs/ID`.
    url: String,
    /// The server's bearer token, when it requires one (`serve --token`). Prefer the
    /// environment variable: flags show in `ps`.
    #[arg(long, env = "GRASP_FORCE_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Ask the server for every N-th generation's progress only (`?every=N`), for a
    /// fast job over a slow link [default: 1, every generation].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    every: Option<u64>,
}

/// How one connection to the job's stream ended.
enum Attempt {
    /// The watch is over.
    End(End),
    /// The connection ended before the job did (the server restarting, a proxy that
    /// cannot reach it yet): worth another one, with `Last-Event-ID`, after `wait` at
    /// least (the server's Retry-After).
    Cut { reason: String, wait: Duration },
}

/// The waits between reconnections: doubling from a quarter second to 8 s, for about
/// three minutes in all (a rolling restart of a replica takes seconds; a server that
/// stays away that long is reported lost).
struct Backoff {
    attempt: u32,
}

const BACKOFF_FIRST: Duration = Duration::from_millis(250);
const BACKOFF_MAX: Duration = Duration::from_secs(8);
const BACKOFF_ATTEMPTS: u32 = 30;

impl Backoff {
    fn next(&mut self, at_least: Duration) -> Option<Duration> {
        if self.attempt >= BACKOFF_ATTEMPTS {
            return None;
        }
        let wait = BACKOFF_FIRST
            .saturating_mul(1 << self.attempt.min(5))
            .min(BACKOFF_MAX);
        self.attempt += 1;
        Some(wait.max(at_least))
    }
}

/// How a watch ended.
enum End {
    /// The job finished: its `done` event.
    Finished(wire::Done),
    /// The server knows no job at the URL (404), for this reason.
    NoSuchJob(String),
    /// The watch could not follow the job to its end, for this reason.
    Lost(String),
    Interrupted,
}

pub fn watch(args: WatchArgs) -> ExitCode {
    let url = match JobUrl::parse(&args.url) {
        Ok(url) => url,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(EXIT_BAD_ARGUMENT);
        }
    };
    let client = Client::builder()
        .connect_timeout(CONNECT_TIMEOUT)
        .tcp_keepalive(TCP_KEEPALIVE)
        .tcp_keepalive_interval(TCP_KEEPALIVE_INTERVAL)
        .tcp_keepalive_retries(TCP_KEEPALIVE_RETRIES)
        .build();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build();
    let (client, runtime) = match (client, runtime) {
        (Ok(client), Ok(runtime)) => (client, runtime),
        (Err(error), _) => return lost(&format!("cannot start an HTTP client: {error}")),
        (_, Err(error)) => return lost(&format!("cannot start the runtime: {error}")),
    };
    let mut watcher = Watcher {
        url,
        // An empty token is no token, as the server takes it.
        token: args.token.filter(|token| !token.is_empty()),
        client,
        line: LiveLine::new(Style::of_stderr()),
        shown: None,
        job: None,
        last_id: None,
    };
    let end = runtime.block_on(watcher.follow(args.every.unwrap_or(1)));
    watcher.end(end)
}

/// Why a GET got no answer to go on with.
enum Refusal {
    /// 404: the server knows no such job (or, behind the proxy, no such replica).
    NoSuchJob(String),
    /// Anything else: the server unreachable, or another error answer.
    Failed(String),
}

fn lost(message: &str) -> ExitCode {
    eprintln!("{message}");
    ExitCode::from(EXIT_LOST)
}

/// An error with its causes: reqwest's own message ("error sending request") says
/// little without the cause under it ("Connection refused").
fn with_causes(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(error) = cause {
        text.push_str(": ");
        text.push_str(&error.to_string());
        cause = error.source();
    }
    text
}

struct Watcher {
    url: JobUrl,
    token: Option<String>,
    client: Client,
    line: LiveLine,
    /// The live line's text as last shown: an unchanged job is not shown again.
    shown: Option<String>,
    /// The job, once the stream's snapshot has come.
    job: Option<RemoteJob>,
    /// The id of the last event read, to resume after.
    last_id: Option<String>,
}

impl Watcher {
    /// Follows the job until it, or the user, ends the watch: a stream cut once it has
    /// opened (a server restarting with `--data-dir`, a proxy that answers 503 until it
    /// is back) is opened again with `Last-Event-ID`, backing off, saying so.
    async fn follow(&mut self, every: u64) -> End {
        let interrupted = tokio::signal::ctrl_c();
        tokio::pin!(interrupted);
        let mut backoff = Backoff { attempt: 0 };
        let mut reconnecting = false;
        loop {
            let attempt = tokio::select! {
                attempt = self.stream_once(every, reconnecting) => attempt,
                _ = &mut interrupted => return End::Interrupted,
            };
            let (reason, at_least) = match attempt {
                Attempt::End(end) => return end,
                // Before the stream ever opened: the URL or the server is at fault.
                Attempt::Cut { reason, .. } if self.job.is_none() => return End::Lost(reason),
                Attempt::Cut { reason, wait } => (reason, wait),
            };
            if !reconnecting {
                backoff = Backoff { attempt: 0 };
            }
            let Some(wait) = backoff.next(at_least) else {
                return End::Lost(format!(
                    "{reason}; gave up after {BACKOFF_ATTEMPTS} reconnections"
                ));
            };
            let after = self
                .last_id
                .as_deref()
                .map_or_else(String::new, |id| format!(", to resume after event {id}"));
            self.note(&format!(
                "{reason}; reconnecting in {:.2} s{after}",
                wait.as_secs_f64()
            ));
            tokio::select! {
                () = tokio::time::sleep(wait) => {}
                _ = &mut interrupted => return End::Interrupted,
            }
            reconnecting = true;
        }
    }

    /// One connection to the job's event stream, read until it ends.
    async fn stream_once(&mut self, every: u64, reconnecting: bool) -> Attempt {
        let url = self.url.events(every);
        let mut request = self.client.get(url.clone());
        if let Some(token) = &self.token {
            request = request.bearer_auth(token);
        }
        if let Some(id) = &self.last_id {
            request = request.header("last-event-id", id);
        }
        let response = match request.send().await {
            Ok(response) => response,
            Err(error) => {
                return Attempt::Cut {
                    reason: format!("cannot reach {url}: {}", with_causes(&error)),
                    wait: Duration::ZERO,
                };
            }
        };
        let status = response.status();
        if status == StatusCode::SERVICE_UNAVAILABLE {
            let wait = response
                .headers()
                .get(reqwest::header::RETRY_AFTER)
                .and_then(|value| value.to_str().ok())
                .and_then(|text| text.trim().parse::<u64>().ok())
                .map_or(Duration::ZERO, Duration::from_secs);
            let detail = problem_detail(response).await;
            return Attempt::Cut {
                reason: format!("GET {url} answered {status}{detail}"),
                wait,
            };
        }
        if status == StatusCode::NO_CONTENT && self.job.is_some() {
            return Attempt::End(End::Lost(
                "the job had ended while this watch was away (the server has nothing after \
                 the last event seen)"
                    .to_owned(),
            ));
        }
        if status == StatusCode::NOT_FOUND && self.job.is_some() {
            return Attempt::End(End::Lost(
                "the server no longer knows the job: it restarted without its jobs (no \
                 --data-dir), or the job's retention passed"
                    .to_owned(),
            ));
        }
        let response = match self.refused(response).await {
            Ok(response) => response,
            Err(Refusal::NoSuchJob(message)) => return Attempt::End(End::NoSuchJob(message)),
            Err(Refusal::Failed(message)) => return Attempt::End(End::Lost(message)),
        };
        if reconnecting {
            let resumed = self
                .last_id
                .as_deref()
                .map_or_else(String::new, |id| format!(", resuming after event {id}"));
            self.note(&format!("reconnected to {}{resumed}", self.url.job()));
        }
        self.read(response, every).await
    }

    /// Reads one open stream until the job or the stream ends.
    async fn read(&mut self, response: reqwest::Response, every: u64) -> Attempt {
        let content_type = response
            .headers()
            .get(reqwest::header::CONTENT_TYPE)
            .and_then(|value| value.to_str().ok())
            .unwrap_or("")
            .to_owned();
        if !content_type.starts_with("text/event-stream") {
            return Attempt::End(End::Lost(format!(
                "{} answered `{content_type}`, not an event stream",
                self.url.events(every)
            )));
        }
        let mut body = response.bytes_stream();
        let mut decoder = SseDecoder::default();
        let mut ticks = tokio::time::interval(refresh_period(self.line.style()));
        ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                chunk = body.next() => {
                    let chunk = match chunk {
                        Some(Ok(chunk)) => chunk,
                        Some(Err(error)) => {
                            return Attempt::Cut {
                                reason: format!(
                                    "lost the connection to the server: {}",
                                    with_causes(&error)
                                ),
                                wait: Duration::ZERO,
                            };
                        }
                        None => {
                            return Attempt::Cut {
                                reason: "the server ended the stream before the job ended"
                                    .to_owned(),
                                wait: Duration::ZERO,
                            };
                        }
                    };
                    for event in decoder.push(&chunk) {
                        if let Some(id) = decoder.last_id() {
                            self.last_id = Some(id.to_owned());
                        }
                        if let Some(end) = self.take(event).await {
                            return end;
                        }
                    }
                }
                _ = ticks.tick() => {
                    if let Err(message) = self.refresh().await {
                        return Attempt::End(End::Lost(message));
                    }
                }
            }
        }
    }

    /// A GET with the token; an error answer becomes its problem's `detail`, in words
    /// that say what to do about it.
    async fn get(&self, url: Url, timeout: Option<Duration>) -> Result<reqwest::Response, Refusal> {
        let mut request = self.client.get(url.clone());
        if let Some(token) = &self.token {
            request = request.bearer_auth(token);
        }
        if let Some(timeout) = timeout {
            request = request.timeout(timeout);
        }
        let response = request.send().await.map_err(|error| {
            Refusal::Failed(format!("cannot reach {url}: {}", with_causes(&error)))
        })?;
        self.refused(response).await
    }

    /// A response, or its error answer's problem `detail`, in words that say what to do
    /// about it.
    async fn refused(&self, response: reqwest::Response) -> Result<reqwest::Response, Refusal> {
        let url = response.url().clone();
        let status = response.status();
        if status.is_success() {
            return Ok(response);
        }
        let detail = problem_detail(response).await;
        Err(match (status, &self.token) {
            (StatusCode::NOT_FOUND, _) => Refusal::NoSuchJob(format!(
                "GET {url} answered {status}{detail}: the URL names no job on this server"
            )),
            (StatusCode::UNAUTHORIZED, None) => Refusal::Failed(format!(
                "{status}: the server needs a token; pass --token or set GRASP_FORCE_TOKEN{detail}"
            )),
            (StatusCode::UNAUTHORIZED, Some(_)) => Refusal::Failed(format!(
                "{status}: the server needs a token, and refused the one given \
                 (--token or GRASP_FORCE_TOKEN){detail}"
            )),
            _ => Refusal::Failed(format!("GET {url} answered {status}{detail}")),
        })
    }

    /// Takes one event: notes what deserves a line, and says when the stream is over.
    async fn take(&mut self, event: SseEvent) -> Option<Attempt> {
        let Some(job) = &mut self.job else {
            return self
                .open(event)
                .err()
                .map(|message| Attempt::End(End::Lost(message)));
        };
        let happening = match job.take(event) {
            Ok(Some(happening)) => happening,
            Ok(None) => return None,
            Err(message) => return Some(Attempt::End(End::Lost(message))),
        };
        match happening {
            Happening::LoadChanged {
                load_version,
                generation,
                load,
            } => {
                // The history has a load's optimum as soon as its event is out.
                self.look_up_optimum().await;
                let optimum = self
                    .job
                    .as_ref()
                    .and_then(|job| job.optimum(load_version))
                    .map_or_else(|| "-".to_owned(), super::figures::norm);
                self.note(&format!(
                    "load {load_version} after generation {generation}: {load}  optimum {optimum}"
                ));
            }
            Happening::Converged {
                load_version,
                generation,
                summary,
            } => {
                let parked = if self.job.as_ref().is_some_and(RemoteJob::online) {
                    "; parked until a new load"
                } else {
                    ""
                };
                self.note(&format!(
                    "load {load_version} converged at generation {generation}: {summary}{parked}"
                ));
            }
            Happening::Lagged { skipped } => self.note(&format!(
                "skipped {skipped} events: this watcher fell behind the job (the latest follow)"
            )),
            Happening::Finished(done) => return Some(Attempt::End(End::Finished(done))),
            Happening::ShutDown { detail } => {
                // A server with --data-dir comes back with the job; one without answers
                // 404 when it does, which ends the watch.
                return Some(Attempt::Cut {
                    reason: format!("the server is shutting down: {detail}"),
                    wait: Duration::ZERO,
                });
            }
        }
        None
    }

    /// The stream's first event, its snapshot of the job.
    fn open(&mut self, event: SseEvent) -> Result<(), String> {
        if event.name != "snapshot" {
            return Err(format!(
                "the event stream opened with `{}`, not with the job's snapshot",
                event.name
            ));
        }
        let job = RemoteJob::from_snapshot(&event.data)?;
        let kind = if job.online() { "online" } else { "offline" };
        self.note(&format!(
            "job {} ({kind}) at {}: {}, load {}",
            self.url.id(),
            self.url.job(),
            job.state(),
            job.load_version()
        ));
        self.job = Some(job);
        Ok(())
    }

    fn note(&mut self, text: &str) {
        self.line.note(text);
    }

    /// Brings the live line up to date.
    async fn refresh(&mut self) -> Result<(), String> {
        self.look_up_optimum().await;
        self.show()
    }

    fn show(&mut self) -> Result<(), String> {
        let Some(job) = &mut self.job else {
            return Ok(());
        };
        job.refresh()?;
        let text = job.line();
        if self.shown.as_ref() != Some(&text) {
            self.line.show(&text);
            self.shown = Some(text);
        }
        Ok(())
    }

    /// Asks the history for the current load's optimum, once per load, when the stream
    /// has not told it. Without it the gap shows `-`: no reason to end the watch.
    async fn look_up_optimum(&mut self) {
        if self
            .job
            .as_mut()
            .and_then(RemoteJob::optimum_to_look_up)
            .is_none()
        {
            return;
        }
        let history = match self.get(self.url.history(), Some(REQUEST_TIMEOUT)).await {
            Ok(response) => response.bytes().await.ok(),
            Err(_) => None,
        };
        if let Some(history) =
            history.and_then(|body| serde_json::from_slice::<wire::History>(&body).ok())
            && let Some(job) = &mut self.job
        {
            job.learn_history(history);
        }
    }

    /// Leaves the last generation on screen, then says how the watch ended.
    fn end(mut self, end: End) -> ExitCode {
        // The stream's last events are shown whatever the throttle. How the job ended
        // matters more than a last record this watcher could not read.
        let _ = self.show();
        self.line.finish();
        match end {
            End::Finished(done) => {
                let solution = done
                    .solution
                    .clone()
                    .and_then(|solution| serde_json::from_value::<Solution>(solution).ok());
                let outcome = match (&done.error, &solution) {
                    (Some(error), _) => format!("job {}: {error}", done.state),
                    (None, Some(solution)) => {
                        format!("job {}: {}", done.state, summary::describe(solution))
                    }
                    (None, None) => format!("job {} before its first generation", done.state),
                };
                self.note(&outcome);
                let printed = match &done.solution {
                    Some(solution) => serde_json::to_string_pretty(solution)
                        .map_or(ExitCode::FAILURE, |json| stdout::print_solution(&json)),
                    None => ExitCode::SUCCESS,
                };
                if done.state != "done" {
                    ExitCode::from(EXIT_JOB_NOT_DONE)
                } else {
                    printed
                }
            }
            End::NoSuchJob(message) => {
                eprintln!("{message}");
                ExitCode::from(EXIT_BAD_ARGUMENT)
            }
            End::Lost(message) => lost(&message),
            End::Interrupted => ExitCode::from(EXIT_INTERRUPTED),
        }
    }
}

/// A refusal's problem-details `detail`, as `": detail"` (empty when its body is none).
async fn problem_detail(response: reqwest::Response) -> String {
    response
        .bytes()
        .await
        .ok()
        .and_then(|body| serde_json::from_slice::<wire::ProblemDetails>(&body).ok())
        .map_or_else(String::new, |problem| format!(": {}", problem.detail))
}
