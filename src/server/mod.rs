//! The HTTP service: `grasp-force serve`.
//!
//! A thin layer over the library: handlers parse, hand solver work to a bounded set of
//! workers on the blocking pool, and stream job progress as server-sent events. This
//! module owns the flags ([`ServeArgs`]), the shared state ([`App`]), the router over it
//! ([`app`], for in-process use) and the server's life ([`serve`], [`run_cli`]); each
//! concept lives in its own file: [`config`] (limits and knobs), [`routes`] (the route
//! table and layers), `handlers`, `batch` (many candidates in one call), `connections` (the accept loop and what a connection
//! may cost), `write_timeout` (cutting off a client that stopped reading), `body` (JSON
//! bodies), `buffers` (batch bodies' buffers, kept for the next batch), [`error`] (the problem+json mapping), `workers` (admission control and
//! fairness between short and long work), `slices` (EP work that gives its worker back
//! between generations), `job`
//! (one job's state, commands and plain events), `job_state` (its state and view),
//! `feed` (a job's ring of recent events, read by its watchers), `history` (its
//! convergence history),
//! `jobs` (the registry and the runner tasks), `runner` (a job's life), `events` (the
//! events as SSE, and the stream limits), `metrics` (one Prometheus registry per
//! server), `page` (the viewer page and its files, embedded by `build.rs`) and
//! `shutdown`.
//!
//! Dependencies point one way: `job` knows nothing of SSE or metrics, `metrics` nothing
//! of jobs; `events` reads jobs and counts in metrics; the handlers tie them together.

mod app;
pub mod auth;
mod batch;
mod batch_capacity;
mod body;
mod buffers;
pub mod config;
mod connections;
pub mod error;
mod events;
mod feed;
mod handlers;
mod history;
mod job;
mod job_intake;
mod job_state;
mod jobs;
mod metrics;
pub mod node;
mod page;
mod replay;
mod restore;
pub mod routes;
mod runner;
mod shutdown;
mod slices;
pub mod store;
mod token;
mod workers;
mod write_timeout;

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::Duration;

use tokio::net::TcpListener;
use tracing::{info, warn};

pub use app::{App, Shared};
pub use config::{Config, Fairness, Limits, LogFormat};
pub use handlers::OPENAPI_YAML;
pub use jobs::job_overhead_bytes;
pub use routes::endpoints;

/// `grasp-force serve` flags; each also reads a `GRASP_FORCE_*` environment variable.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "GRASP_FORCE_ADDR", default_value = config::DEFAULT_ADDR)]
    pub addr: SocketAddr,
    /// This replica's id, the first part of every job id it gives (`{node}.{16 hex}`), so
    /// that a proxy routes job paths to it: a DNS label (lowercase letters, digits, `-`;
    /// at most 63). Default: this host's name, made into one (a pod's name in Kubernetes).
    #[arg(long, env = "GRASP_FORCE_NODE_ID", value_parser = node::NodeId::parse)]
    pub node_id: Option<node::NodeId>,
    /// Solver jobs and other long work running at once [default: the number of cores];
    /// as many slots again are kept for short work (exact solves, small EP solves).
    #[arg(long, env = "GRASP_FORCE_WORKERS")]
    pub workers: Option<usize>,
    /// Work that may wait for a worker; beyond it requests get 503 at once.
    #[arg(long, env = "GRASP_FORCE_QUEUE", default_value_t = config::DEFAULT_QUEUE)]
    pub queue: usize,
    /// Benchmark hook (`test-hooks` builds only): how short work gets ahead of long
    /// jobs (`reserve`, the default; `yield`; `off`, first come first served).
    #[cfg(feature = "test-hooks")]
    #[arg(long, env = "GRASP_FORCE_FAIRNESS", value_enum, default_value_t = Fairness::Reserve, hide = true)]
    pub fairness: Fairness,
    /// Largest request body, in bytes (413 beyond); a batch has its own limit.
    #[arg(long, env = "GRASP_FORCE_MAX_BODY_BYTES", default_value_t = config::DEFAULT_MAX_BODY_BYTES)]
    pub max_body_bytes: usize,
    /// Most candidates in one batch (`POST /v1/batch`; 422 beyond).
    #[arg(long, env = "GRASP_FORCE_MAX_BATCH", default_value_t = crate::batch::DEFAULT_MAX_CANDIDATES)]
    pub max_batch: usize,
    /// Largest batch body, in bytes (413 beyond). An idle server keeps at most this much
    /// of ended batches' body buffers for the next batch.
    #[arg(long, env = "GRASP_FORCE_MAX_BATCH_BYTES", default_value_t = config::DEFAULT_MAX_BATCH_BYTES)]
    pub max_batch_bytes: usize,
    /// Candidates all batches in flight may hold together; a batch that does not fit
    /// gets 503 with Retry-After.
    #[arg(long, env = "GRASP_FORCE_BATCH_CAPACITY", default_value_t = config::DEFAULT_BATCH_CAPACITY)]
    pub batch_capacity: usize,
    /// Most contacts in one problem.
    #[arg(long, env = "GRASP_FORCE_MAX_CONTACTS", default_value_t = crate::model::MAX_CONTACTS)]
    pub max_contacts: usize,
    /// Largest EP population a request may ask for.
    #[arg(long, env = "GRASP_FORCE_MAX_POPULATION", default_value_t = config::DEFAULT_MAX_POPULATION)]
    pub max_population: usize,
    /// Cap on a request's EP generations (and the value when it sets none).
    #[arg(long, env = "GRASP_FORCE_MAX_GENERATIONS", default_value_t = config::DEFAULT_MAX_GENERATIONS)]
    pub max_generations: u64,
    /// Cap on the wall time of one EP solve on /v1/solve, in milliseconds.
    #[arg(long, env = "GRASP_FORCE_SOLVE_TIME_LIMIT_MS", default_value_t = config::DEFAULT_SOLVE_TIME_LIMIT_MS)]
    pub solve_time_limit_ms: u64,
    /// Cap on the wall time of a job's EP run, in milliseconds; the EP counts it from the
    /// job's start and again from each new load.
    #[arg(long, env = "GRASP_FORCE_JOB_TIME_LIMIT_MS", default_value_t = config::DEFAULT_JOB_TIME_LIMIT_MS)]
    pub job_time_limit_ms: u64,
    /// Bytes one EP run may hold, estimated from the request (422 beyond, naming the
    /// field that drives it).
    #[arg(long, env = "GRASP_FORCE_MAX_RUN_BYTES", default_value_t = config::DEFAULT_MAX_RUN_BYTES)]
    pub max_run_bytes: u64,
    /// Bytes all jobs, live (their runs' estimates) and retained (their answers), may
    /// hold; a job beyond it gets 503 with Retry-After.
    #[arg(long, env = "GRASP_FORCE_JOB_MEMORY_BYTES", default_value_t = config::DEFAULT_JOB_MEMORY_BYTES)]
    pub job_memory_bytes: u64,
    /// Jobs alive at once (queued, running or parked online).
    #[arg(long, env = "GRASP_FORCE_MAX_LIVE_JOBS", default_value_t = config::DEFAULT_MAX_LIVE_JOBS)]
    pub max_live_jobs: usize,
    /// A parked online job with no new load for this long finishes, in seconds.
    #[arg(long, env = "GRASP_FORCE_ONLINE_IDLE_SECS", default_value_t = config::DEFAULT_ONLINE_IDLE_SECS)]
    pub online_idle_secs: u64,
    /// Finished jobs kept readable, at most.
    #[arg(long, env = "GRASP_FORCE_JOBS_RETAINED", default_value_t = config::DEFAULT_JOBS_RETAINED)]
    pub jobs_retained: usize,
    /// How long a finished job stays readable, in seconds.
    #[arg(long, env = "GRASP_FORCE_RETENTION_SECS", default_value_t = config::DEFAULT_RETENTION_SECS)]
    pub retention_secs: u64,
    /// Event streams open on one job at once.
    #[arg(long, env = "GRASP_FORCE_STREAMS_PER_JOB", default_value_t = config::DEFAULT_STREAMS_PER_JOB)]
    pub streams_per_job: usize,
    /// Event streams open on all jobs at once.
    #[arg(long, env = "GRASP_FORCE_MAX_STREAMS", default_value_t = config::DEFAULT_MAX_STREAMS)]
    pub max_streams: usize,
    /// Events buffered per job for slow watchers; one further behind skips events.
    #[arg(long, env = "GRASP_FORCE_STREAM_BUFFER", default_value_t = config::DEFAULT_STREAM_BUFFER)]
    pub stream_buffer: usize,
    /// Keep-alive comment interval on idle event streams, in seconds.
    #[arg(long, env = "GRASP_FORCE_KEEP_ALIVE_SECS", default_value_t = config::DEFAULT_KEEP_ALIVE_SECS)]
    pub keep_alive_secs: u64,
    /// How long shutdown waits for in-flight work, in seconds; then every request still
    /// waiting for solver work is answered 503 and the process exits.
    #[arg(long, env = "GRASP_FORCE_SHUTDOWN_GRACE_SECS", default_value_t = config::DEFAULT_SHUTDOWN_GRACE_SECS)]
    pub shutdown_grace_secs: u64,
    /// Require this bearer token on every endpoint but /healthz and /readyz (off when
    /// unset or empty). Prefer the environment variable: flags show in `ps`.
    #[arg(long, env = "GRASP_FORCE_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// A browser origin allowed by CORS (`https://planner.example`); repeat the flag or
    /// separate origins by commas. CORS stays off without one.
    #[arg(long = "cors-origin", env = "GRASP_FORCE_CORS_ORIGINS", value_delimiter = ',', value_parser = parse_origin)]
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// TCP connections served at once; further ones wait until one closes.
    #[arg(long, env = "GRASP_FORCE_MAX_CONNECTIONS", default_value_t = config::DEFAULT_MAX_CONNECTIONS)]
    pub max_connections: usize,
    /// Time a client has to send a request's headers, in milliseconds; an idle
    /// keep-alive connection also closes after it.
    #[arg(long, env = "GRASP_FORCE_HEADER_READ_TIMEOUT_MS", default_value_t = config::DEFAULT_HEADER_READ_TIMEOUT_MS)]
    pub header_read_timeout_ms: u64,
    /// Time a client has to send a request's body once its headers are in, in
    /// milliseconds (408 beyond).
    #[arg(long, env = "GRASP_FORCE_BODY_READ_TIMEOUT_MS", default_value_t = config::DEFAULT_BODY_READ_TIMEOUT_MS)]
    pub body_read_timeout_ms: u64,
    /// How long a write to a client may make no progress (a client that stopped
    /// reading) before its connection is cut, in milliseconds.
    #[arg(long, env = "GRASP_FORCE_WRITE_TIMEOUT_MS", default_value_t = config::DEFAULT_WRITE_TIMEOUT_MS)]
    pub write_timeout_ms: u64,
    /// A second address serving only /healthz and /readyz, with its own small connection
    /// bound, so probes answer even when clients hold every `--max-connections` slot of
    /// the main address (point the orchestrator's probes here). Off when unset.
    #[arg(long, env = "GRASP_FORCE_PROBE_ADDR")]
    pub probe_addr: Option<SocketAddr>,
    /// Test hook (`test-hooks` builds only): every piece of solver work first sleeps
    /// this long on its worker thread, ignoring cancellation and limits (work that is
    /// stuck).
    #[cfg(feature = "test-hooks")]
    #[arg(
        long,
        env = "GRASP_FORCE_DEBUG_STALL_MS",
        default_value_t = 0,
        hide = true
    )]
    pub debug_stall_ms: u64,
    /// Keep jobs in this directory (created if missing), so that they outlive the
    /// process: each job's request, loads, cancel and end are written and synced
    /// before they are acknowledged, and on start every unfinished job is replayed to
    /// where it stood and goes on under its id (/readyz says 200 once all are). One
    /// directory per replica. Unset: jobs live in memory only.
    #[arg(long, env = "GRASP_FORCE_DATA_DIR")]
    pub data_dir: Option<std::path::PathBuf>,
    /// Development hook: serve the viewer page's files from this directory (`web/` of a
    /// checkout) at each request, instead of the copy built into the binary.
    #[arg(long, env = "GRASP_FORCE_WEB_DIR", hide = true)]
    pub web_dir: Option<std::path::PathBuf>,
    /// Log format; the level comes from RUST_LOG (default `info`).
    #[arg(long, env = "GRASP_FORCE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// An origin is a scheme and a host (and port): `https://planner.example:8443`.
fn parse_origin(text: &str) -> Result<axum::http::HeaderValue, String> {
    let well_formed = (text.starts_with("http://") || text.starts_with("https://"))
        && !text.ends_with('/')
        && text
            .split("://")
            .nth(1)
            .is_some_and(|host| !host.is_empty() && !host.contains('/'));
    if !well_formed {
        return Err(format!(
            "`{text}` is not an origin like https://planner.example"
        ));
    }
    axum::http::HeaderValue::from_str(text).map_err(|error| error.to_string())
}

impl ServeArgs {
    pub fn config(&self) -> Config {
        Config {
            addr: self.addr,
            node_id: self
                .node_id
                .clone()
                .unwrap_or_else(node::NodeId::from_this_host),
            workers: self.workers.unwrap_or_else(config::default_workers).max(1),
            queue: self.queue,
            #[cfg(feature = "test-hooks")]
            fairness: self.fairness,
            #[cfg(not(feature = "test-hooks"))]
            fairness: Fairness::Reserve,
            max_batch: self.max_batch.max(1),
            max_batch_bytes: self.max_batch_bytes,
            batch_capacity: self.batch_capacity.max(self.max_batch.max(1)),
            limits: Limits {
                max_body_bytes: self.max_body_bytes,
                max_contacts: self.max_contacts,
                max_population: self.max_population,
                max_generations: self.max_generations,
                max_run_bytes: self.max_run_bytes,
                solve_time_limit: Duration::from_millis(self.solve_time_limit_ms),
                job_time_limit: Duration::from_millis(self.job_time_limit_ms),
            },
            retention: Duration::from_secs(self.retention_secs),
            jobs_retained: self.jobs_retained,
            max_live_jobs: self.max_live_jobs,
            job_memory_bytes: self.job_memory_bytes,
            online_idle_timeout: Duration::from_secs(self.online_idle_secs),
            streams_per_job: self.streams_per_job,
            max_streams: self.max_streams,
            stream_buffer: self.stream_buffer,
            keep_alive: Duration::from_secs(self.keep_alive_secs.max(1)),
            shutdown_grace: Duration::from_secs(self.shutdown_grace_secs),
            token: self.token.as_deref().and_then(token::Token::new),
            cors_origins: self.cors_origins.clone(),
            max_connections: self.max_connections.max(1),
            header_read_timeout: Duration::from_millis(self.header_read_timeout_ms.max(1)),
            body_read_timeout: Duration::from_millis(self.body_read_timeout_ms.max(1)),
            write_timeout: Duration::from_millis(self.write_timeout_ms.max(1)),
            #[cfg(feature = "test-hooks")]
            debug_stall: Duration::from_millis(self.debug_stall_ms),
            data_dir: self.data_dir.clone(),
            web_dir: self.web_dir.clone(),
        }
    }
}

/// The service's routes over fresh state of its own (workers, jobs, one metrics
/// registry), without a socket: request/response tests drive it in-process with
/// `tower::ServiceExt::oneshot`. Jobs it starts run on the caller's tokio runtime;
/// [`serve`] adds the accept loop, the retention sweep and graceful shutdown.
///
/// # Panics
/// When `config.data_dir` names a store that cannot be opened; [`serve`] answers that
/// with an error instead.
pub fn app(config: Config) -> axum::Router {
    routes::router(App::new(config).expect("the data directory opens"))
}

/// After the grace period, how long answered connections get to write their last
/// response (the 503s of abandoned work) before the server returns anyway.
const FLUSH_MARGIN: Duration = Duration::from_millis(250);

/// On exit, how long the runtime waits for blocking solver threads: not the grace again
/// (a blocking thread cannot be aborted, and the grace has passed), just long enough for
/// one that is returning anyway.
const BLOCKING_EXIT_WAIT: Duration = Duration::from_millis(100);

/// Connections open at once on the probe listener (`--probe-addr`).
pub const PROBE_MAX_CONNECTIONS: usize = 64;

/// Serves on `listener` until `shutdown` resolves, then shuts down gracefully: stops
/// accepting, cancels every job, ends every stream with a final event, and waits for
/// in-flight requests up to the configured grace period; then answers every request
/// still waiting for solver work 503 `shutting-down` and returns, within the grace
/// plus `FLUSH_MARGIN`, whatever the solver threads are doing.
pub async fn serve(
    listener: TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> io::Result<()> {
    serve_with_probes(listener, None, config, shutdown).await
}

/// [`serve`], plus `/healthz` and `/readyz` on `probes` when given: a listener of its
/// own with its own connection bound ([`PROBE_MAX_CONNECTIONS`]), so that the health
/// checks answer even when clients hold every connection `--max-connections` allows on
/// the main listener. It serves until the grace period ends (`/readyz` says 503 while
/// draining).
pub async fn serve_with_probes(
    listener: TcpListener,
    probes: Option<TcpListener>,
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> io::Result<()> {
    let grace = config.shutdown_grace;
    let app = App::new(config).map_err(|error| io::Error::other(error.to_string()))?;
    if let Some(store) = app.jobs.store().cloned() {
        // Read back before the first request (short: parsing, and an exact solve a
        // load); the replays run on the workers while the server answers, and
        // /readyz says 503 until they stand where they stood.
        restore::restore(&app, &store).map_err(io::Error::other)?;
    }
    tokio::spawn(sweep_finished_jobs(app.clone()));
    tokio::spawn(drain_on(shutdown, app.clone()));
    let limits = connections::ConnectionLimits {
        max_connections: app.config.max_connections,
        header_read_timeout: app.config.header_read_timeout,
        write_timeout: app.config.write_timeout,
    };
    if let Some(probes) = probes {
        let probe_limits = connections::ConnectionLimits {
            max_connections: PROBE_MAX_CONNECTIONS,
            ..limits
        };
        let (router, metrics) = (routes::probe_router(app.clone()), app.metrics.clone());
        let until = app.shutdown.expired().clone();
        tokio::spawn(async move {
            // Its connections end with the runtime: probes are never in-flight work.
            drop(connections::accept_until(probes, router, probe_limits, metrics, until).await);
        });
    }
    let server = async {
        let open = connections::accept_until(
            listener,
            routes::router(app.clone()),
            limits,
            app.metrics.clone(),
            app.shutdown.draining().clone(),
        )
        .await;
        open.shutdown().await;
        Ok(())
    };
    let give_up = async {
        // `drain_on` fires `expired` when the grace has passed: the abandoned requests
        // answer 503 and their connections close; this bounds the wait for that.
        app.shutdown.expired().cancelled().await;
        tokio::time::sleep(FLUSH_MARGIN).await;
    };
    tokio::select! {
        result = server => result,
        () = give_up => {
            warn!(?grace, "shutdown grace period passed; returning with connections still open (they end with the runtime)");
            Ok(())
        }
    }
}

/// The shutdown sequence once the signal comes: drain, cancel the jobs, close the
/// streams once the jobs have stopped (or half the grace has passed), and at the end of
/// the grace abandon whatever solver work is left.
async fn drain_on(signal: impl Future<Output = ()>, app: App) {
    signal.await;
    let deadline = tokio::time::Instant::now() + app.config.shutdown_grace;
    app.shutdown.begin();
    if app.jobs.store().is_some() {
        // The jobs are kept: they go on from the store at the next start, and their
        // watchers get `shutdown` (and reconnect) rather than a `done`.
        info!("draining: no new work; the jobs stay in the data directory");
    } else {
        info!("draining: no new work, cancelling jobs");
        app.jobs.cancel_all();
        // Cancelled jobs publish `done` to their watchers; then the other streams end.
        app.jobs.wait_finished(app.config.shutdown_grace / 2).await;
    }
    app.shutdown.close_streams();
    tokio::time::sleep_until(deadline).await;
    info!("grace period over: abandoning the solver work still running");
    app.shutdown.expire();
}

/// Forgets finished jobs past their retention time even when no new job finishes.
async fn sweep_finished_jobs(app: App) {
    let period =
        (app.config.retention / 4).clamp(Duration::from_millis(100), Duration::from_secs(30));
    loop {
        tokio::select! {
            () = app.shutdown.draining().cancelled() => return,
            () = tokio::time::sleep(period) => app.jobs.prune(),
        }
    }
}

/// `grasp-force serve`: logs, binds, serves until SIGINT or SIGTERM.
pub fn run_cli(args: ServeArgs) -> ExitCode {
    init_logging(args.log_format);
    let config = args.config();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("cannot start the runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    let probe_addr = args.probe_addr;
    let result = runtime.block_on(async move {
        let listener = TcpListener::bind(config.addr).await?;
        let probes = match probe_addr {
            Some(addr) => {
                let probes = TcpListener::bind(addr).await?;
                info!(addr = %probes.local_addr()?, "probes listening");
                Some(probes)
            }
            None => None,
        };
        info!(addr = %listener.local_addr()?, workers = config.workers, queue = config.queue, "listening");
        serve_with_probes(listener, probes, config, shutdown::signal()).await
    });
    // Blocking solver tasks cannot be aborted, and the grace has passed: do not wait on
    // them (exiting ends them).
    runtime.shutdown_timeout(BLOCKING_EXIT_WAIT);
    match result {
        Ok(()) => {
            info!("stopped");
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("grasp-force serve: {error}");
            ExitCode::FAILURE
        }
    }
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi);
    let result = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .try_init(),
    };
    if let Err(error) = result {
        eprintln!("logging is not set up: {error}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        serve: ServeArgs,
    }

    fn config_of(flags: &[&str]) -> Config {
        let arguments = std::iter::once("serve").chain(flags.iter().copied());
        Command::try_parse_from(arguments)
            .expect("the flags parse")
            .serve
            .config()
    }

    #[test]
    fn connection_bounds_have_defaults_and_flags() {
        let defaults = config_of(&[]);
        assert_eq!(defaults.max_connections, config::DEFAULT_MAX_CONNECTIONS);
        assert!(
            defaults.max_connections > defaults.max_streams,
            "every stream can have its connection, with room for plain requests"
        );
        assert_eq!(
            defaults.header_read_timeout,
            Duration::from_millis(config::DEFAULT_HEADER_READ_TIMEOUT_MS)
        );
        assert_eq!(
            defaults.body_read_timeout,
            Duration::from_millis(config::DEFAULT_BODY_READ_TIMEOUT_MS)
        );
        assert_eq!(
            defaults.write_timeout,
            Duration::from_millis(config::DEFAULT_WRITE_TIMEOUT_MS)
        );
        let set = config_of(&[
            "--max-connections",
            "7",
            "--header-read-timeout-ms",
            "250",
            "--body-read-timeout-ms",
            "900",
            "--write-timeout-ms",
            "1200",
        ]);
        assert_eq!(set.max_connections, 7);
        assert_eq!(set.header_read_timeout, Duration::from_millis(250));
        assert_eq!(set.body_read_timeout, Duration::from_millis(900));
        assert_eq!(set.write_timeout, Duration::from_millis(1200));
        // Zero would refuse every connection or time out every request at once.
        let zero = config_of(&["--max-connections", "0", "--header-read-timeout-ms", "0"]);
        assert_eq!(zero.max_connections, 1);
        assert_eq!(zero.header_read_timeout, Duration::from_millis(1));
    }
}
