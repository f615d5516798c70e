//! The service's configuration: every limit and knob, with its default. What one
//! request may ask ([`Limits`]) is applied by the core library's intake
//! ([`crate::intake`]), the one door of every request.
//!
//! [`Config`] is what the server runs with; `grasp-force serve` builds it from flags and
//! `GRASP_FORCE_*` environment variables ([`super::ServeArgs`]), tests build it directly.

use std::net::SocketAddr;
use std::time::Duration;

/// How log lines are written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// How the workers share out between short work and long work (see
/// `server::workers`, "Fairness"). The service runs [`Fairness::Reserve`]; the others
/// exist for the benchmarks that compare them (`benches/fairness.rs`) and the tests, in
/// builds with the `test-hooks` feature only.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Fairness {
    /// `workers` more slots are kept for short work alone, so it never waits for long
    /// work; long work never yields.
    #[default]
    Reserve,
    /// No reserved slots: short work is served first, and long work gives its worker
    /// back between generations while short work waits.
    #[cfg(feature = "test-hooks")]
    Yield,
    /// First come, first served; long work keeps its worker to the end (the behaviour
    /// before fair workers, kept for benchmarks).
    #[cfg(feature = "test-hooks")]
    Off,
}

impl Fairness {
    /// Whether `workers` more slots are kept for short work alone.
    pub(super) fn reserves_slots(self) -> bool {
        self == Fairness::Reserve
    }

    /// Whether a freed worker goes to waiting short work before long work.
    pub(super) fn serves_short_first(self) -> bool {
        match self {
            Fairness::Reserve => true,
            #[cfg(feature = "test-hooks")]
            Fairness::Yield => true,
            #[cfg(feature = "test-hooks")]
            Fairness::Off => false,
        }
    }

    /// Whether long work gives its worker back between generations while short work
    /// waits.
    pub(super) fn long_work_yields(self) -> bool {
        match self {
            Fairness::Reserve => false,
            #[cfg(feature = "test-hooks")]
            Fairness::Yield => true,
            #[cfg(feature = "test-hooks")]
            Fairness::Off => false,
        }
    }
}

/// Everything the server runs with.
#[derive(Debug, Clone)]
pub struct Config {
    pub addr: SocketAddr,
    /// This replica's id in every job id it gives (`super::node`).
    pub node_id: super::node::NodeId,
    /// Solver jobs (and sync solves) running at once on the blocking pool.
    pub workers: usize,
    /// Work admitted beyond `workers`, waiting for one; past it the server answers 503.
    pub queue: usize,
    /// How short work gets ahead of long jobs (`--fairness` with the `test-hooks`
    /// feature, for benchmarks; [`Fairness::Reserve`] otherwise).
    pub fairness: Fairness,
    pub limits: Limits,
    /// Candidates in one batch, at most.
    pub max_batch: usize,
    /// A batch's body, at most (a single request's is `limits.max_body_bytes`).
    pub max_batch_bytes: usize,
    /// Candidates all batches in flight hold together, at most.
    pub batch_capacity: usize,
    /// How long a finished job stays readable.
    pub retention: Duration,
    /// How many finished jobs stay readable; the oldest go first.
    pub jobs_retained: usize,
    /// Jobs not yet finished (queued, running or parked online) at once.
    pub max_live_jobs: usize,
    /// Bytes that live jobs (their runs' estimated footprint, `ep::Cost`) and retained
    /// ones (their answers) may hold together; a job that would exceed it gets 503.
    pub job_memory_bytes: u64,
    /// A parked online job with no new load for this long finishes.
    pub online_idle_timeout: Duration,
    /// Watchers of one job at once.
    pub streams_per_job: usize,
    /// Watchers of all jobs at once.
    pub max_streams: usize,
    /// Events a job buffers for its slowest watcher; one further behind skips events.
    pub stream_buffer: usize,
    /// Interval of the keep-alive comments on an idle event stream.
    pub keep_alive: Duration,
    /// How long a shutdown waits for in-flight requests before it stops anyway.
    pub shutdown_grace: Duration,
    /// When set, every endpoint but the health checks requires it as a bearer token.
    pub token: Option<super::token::Token>,
    /// Browser origins allowed by CORS; none (CORS off) by default.
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// TCP connections served at once; further ones wait in the kernel's backlog.
    pub max_connections: usize,
    /// Time a client has to send a request's headers; also how long an idle
    /// keep-alive connection stays open.
    pub header_read_timeout: Duration,
    /// Time a client has to send a request's whole body once its headers are in
    /// (408 beyond).
    pub body_read_timeout: Duration,
    /// Time a write to a client may make no progress (it stopped reading) before the
    /// connection is cut.
    pub write_timeout: Duration,
    /// Test hook (`--debug-stall-ms`, with the `test-hooks` feature only): solver work
    /// first sleeps this long on its worker thread, ignoring cancellation. Zero (off)
    /// but in shutdown and cancel tests.
    #[cfg(feature = "test-hooks")]
    #[doc(hidden)]
    pub debug_stall: Duration,
    /// Where the job store lives (`--data-dir`): jobs outlive the process, replayed on
    /// the next start. None: jobs live in memory only, as before.
    pub data_dir: Option<std::path::PathBuf>,
    /// Development hook (`--web-dir`, hidden): the viewer's files are read from this
    /// directory at each request instead of the copy embedded in the binary.
    #[doc(hidden)]
    pub web_dir: Option<std::path::PathBuf>,
}

/// What one request may ask of the server: plain data, in the core library, where the
/// one intake of every request applies it ([`crate::intake`]).
pub use crate::intake::Limits;
pub use crate::intake::{
    DEFAULT_JOB_TIME_LIMIT_MS, DEFAULT_MAX_BODY_BYTES, DEFAULT_MAX_GENERATIONS,
    DEFAULT_MAX_POPULATION, DEFAULT_MAX_RUN_BYTES, DEFAULT_SOLVE_TIME_LIMIT_MS,
};

pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";
pub const DEFAULT_QUEUE: usize = 64;
/// 10,000 four-contact candidates are about 6 MB of JSON; parsed, a batch holds about
/// ten times its body while it runs.
pub const DEFAULT_MAX_BATCH_BYTES: usize = 32 << 20;
/// Two full batches in flight at once.
pub const DEFAULT_BATCH_CAPACITY: usize = 2 * crate::batch::DEFAULT_MAX_CANDIDATES;
pub const DEFAULT_RETENTION_SECS: u64 = 600;
pub const DEFAULT_JOBS_RETAINED: usize = 1000;
pub const DEFAULT_MAX_LIVE_JOBS: usize = 256;
/// 4 GiB for all jobs, live and retained: a few of the largest runs at once, or
/// hundreds of small ones (a 256-contact null-space run is about 12 MB).
pub const DEFAULT_JOB_MEMORY_BYTES: u64 = 4 << 30;
pub const DEFAULT_ONLINE_IDLE_SECS: u64 = 300;
pub const DEFAULT_STREAMS_PER_JOB: usize = 64;
pub const DEFAULT_MAX_STREAMS: usize = 1024;
pub const DEFAULT_STREAM_BUFFER: usize = 256;
pub const DEFAULT_KEEP_ALIVE_SECS: u64 = 15;
pub const DEFAULT_SHUTDOWN_GRACE_SECS: u64 = 10;
/// Above the default stream limit, so every watcher can hold a connection and plain
/// requests still get through.
pub const DEFAULT_MAX_CONNECTIONS: usize = 2048;
pub const DEFAULT_HEADER_READ_TIMEOUT_MS: u64 = 10_000;
/// A 1 MiB body at a slow link's 64 KiB/s takes 16 s.
pub const DEFAULT_BODY_READ_TIMEOUT_MS: u64 = 30_000;
/// A client that is reading drains its socket in milliseconds; a write stalled for 30 s
/// means it has stopped.
pub const DEFAULT_WRITE_TIMEOUT_MS: u64 = 30_000;

/// One worker per core: solver work is CPU-bound.
pub fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, |cores| cores.get())
}

impl Default for Config {
    fn default() -> Config {
        Config {
            addr: DEFAULT_ADDR.parse().expect("the default address parses"),
            node_id: super::node::NodeId::from_this_host(),
            workers: default_workers(),
            queue: DEFAULT_QUEUE,
            fairness: Fairness::default(),
            limits: Limits::default(),
            max_batch: crate::batch::DEFAULT_MAX_CANDIDATES,
            max_batch_bytes: DEFAULT_MAX_BATCH_BYTES,
            batch_capacity: DEFAULT_BATCH_CAPACITY,
            retention: Duration::from_secs(DEFAULT_RETENTION_SECS),
            jobs_retained: DEFAULT_JOBS_RETAINED,
            max_live_jobs: DEFAULT_MAX_LIVE_JOBS,
            job_memory_bytes: DEFAULT_JOB_MEMORY_BYTES,
            online_idle_timeout: Duration::from_secs(DEFAULT_ONLINE_IDLE_SECS),
            streams_per_job: DEFAULT_STREAMS_PER_JOB,
            max_streams: DEFAULT_MAX_STREAMS,
            stream_buffer: DEFAULT_STREAM_BUFFER,
            keep_alive: Duration::from_secs(DEFAULT_KEEP_ALIVE_SECS),
            shutdown_grace: Duration::from_secs(DEFAULT_SHUTDOWN_GRACE_SECS),
            token: None,
            cors_origins: Vec::new(),
            max_connections: DEFAULT_MAX_CONNECTIONS,
            header_read_timeout: Duration::from_millis(DEFAULT_HEADER_READ_TIMEOUT_MS),
            body_read_timeout: Duration::from_millis(DEFAULT_BODY_READ_TIMEOUT_MS),
            write_timeout: Duration::from_millis(DEFAULT_WRITE_TIMEOUT_MS),
            #[cfg(feature = "test-hooks")]
            debug_stall: Duration::ZERO,
            data_dir: None,
            web_dir: None,
        }
    }
}
