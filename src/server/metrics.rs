//! The service's metrics, rendered in the Prometheus text exposition format at
//! `/metrics`: requests by route and status, solve latency histograms, jobs by state,
//! workers and queue, open streams, events, and rejected work.
//!
//! Hand-written: a dozen series do not justify a metrics framework, and the text format
//! is small and stable.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::request::Method;

use super::jobs::JobState;

/// Upper bounds (seconds) of the solve latency buckets: an exact solve of a few
/// contacts takes well under a millisecond, an EP run up to the wall-time limit.
const BUCKETS: [f64; 14] = [
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 2.5, 10.0,
];

#[derive(Debug, Default, Clone)]
struct Histogram {
    /// Observations at or below each bucket bound (not cumulative until rendered).
    counts: [u64; BUCKETS.len()],
    count: u64,
    sum: f64,
}

impl Histogram {
    fn observe(&mut self, seconds: f64) {
        if let Some(bucket) = BUCKETS.iter().position(|bound| seconds <= *bound) {
            self.counts[bucket] += 1;
        }
        self.count += 1;
        self.sum += seconds;
    }
}

/// The live figures the handlers and jobs update.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), u64>>,
    /// Keyed by the solve's method and endpoint (`solve` or `load`).
    solves: Mutex<BTreeMap<(&'static str, &'static str), Histogram>>,
    rejected: Mutex<BTreeMap<&'static str, u64>>,
    open_streams: AtomicUsize,
    open_connections: Arc<AtomicUsize>,
    jobs_created: AtomicU64,
    events_sent: AtomicU64,
    events_skipped: AtomicU64,
}

/// One open connection, as counted by the `grasp_force_open_connections` gauge.
pub struct OpenConnection(Arc<AtomicUsize>);

impl Drop for OpenConnection {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Figures read from elsewhere when `/metrics` is scraped.
pub struct Gauges {
    pub jobs: Vec<(JobState, usize)>,
    pub workers: usize,
    pub workers_busy: usize,
    pub queue: usize,
    pub queued: usize,
    pub draining: bool,
}

fn method_name(method: Method) -> &'static str {
    match method {
        Method::Exact => "exact",
        Method::Ep => "ep",
    }
}

impl Metrics {
    pub fn request(&self, route: &str, method: &str, status: u16) {
        let mut requests = self.requests.lock().unwrap_or_else(|p| p.into_inner());
        *requests
            .entry((route.to_owned(), method.to_owned(), status))
            .or_default() += 1;
    }

    /// A solve's time on a worker (queueing excluded); `endpoint` is `solve` or `load`.
    pub fn solve(&self, method: Method, endpoint: &'static str, took: Duration) {
        let mut solves = self.solves.lock().unwrap_or_else(|p| p.into_inner());
        solves
            .entry((method_name(method), endpoint))
            .or_default()
            .observe(took.as_secs_f64());
    }

    pub fn rejected(&self, reason: &'static str) {
        let mut rejected = self.rejected.lock().unwrap_or_else(|p| p.into_inner());
        *rejected.entry(reason).or_default() += 1;
    }

    pub fn open_streams_counter(&self) -> &AtomicUsize {
        &self.open_streams
    }

    pub fn open_streams(&self) -> usize {
        self.open_streams.load(Ordering::SeqCst)
    }

    /// Counts a connection open until the returned guard drops.
    pub fn connection_opened(&self) -> OpenConnection {
        self.open_connections.fetch_add(1, Ordering::SeqCst);
        OpenConnection(self.open_connections.clone())
    }

    pub fn job_created(&self) {
        self.jobs_created.fetch_add(1, Ordering::Relaxed);
    }

    pub fn event_sent(&self) {
        self.events_sent.fetch_add(1, Ordering::Relaxed);
    }

    pub fn events_skipped(&self, skipped: u64) {
        self.events_skipped.fetch_add(skipped, Ordering::Relaxed);
    }

    /// The Prometheus text exposition of every series.
    pub fn render(&self, gauges: &Gauges) -> String {
        let mut out = String::new();
        header(
            &mut out,
            "grasp_force_http_requests_total",
            "counter",
            "HTTP requests by route template, method and status.",
        );
        for ((route, method, status), count) in self
            .requests
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
        {
            let _ = writeln!(
                out,
                "grasp_force_http_requests_total{{route=\"{}\",method=\"{}\",status=\"{status}\"}} {count}",
                escape(route),
                escape(method)
            );
        }
        header(
            &mut out,
            "grasp_force_solve_duration_seconds",
            "histogram",
            "Time a solve spent on a worker, by method and endpoint.",
        );
        for ((method, endpoint), histogram) in
            self.solves.lock().unwrap_or_else(|p| p.into_inner()).iter()
        {
            let labels = format!("method=\"{method}\",endpoint=\"{endpoint}\"");
            let mut cumulative = 0;
            for (bound, count) in BUCKETS.iter().zip(histogram.counts) {
                cumulative += count;
                let _ = writeln!(
                    out,
                    "grasp_force_solve_duration_seconds_bucket{{{labels},le=\"{bound}\"}} {cumulative}"
                );
            }
            let _ = writeln!(
                out,
                "grasp_force_solve_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {}",
                histogram.count
            );
            let _ = writeln!(
                out,
                "grasp_force_solve_duration_seconds_sum{{{labels}}} {}",
                histogram.sum
            );
            let _ = writeln!(
                out,
                "grasp_force_solve_duration_seconds_count{{{labels}}} {}",
                histogram.count
            );
        }
        header(
            &mut out,
            "grasp_force_jobs",
            "gauge",
            "Jobs the server holds, by state.",
        );
        for (state, count) in &gauges.jobs {
            let _ = writeln!(
                out,
                "grasp_force_jobs{{state=\"{}\"}} {count}",
                state.name()
            );
        }
        single(
            &mut out,
            "grasp_force_jobs_created_total",
            "counter",
            "Jobs created.",
            self.jobs_created.load(Ordering::Relaxed),
        );
        single(
            &mut out,
            "grasp_force_workers",
            "gauge",
            "Solver workers configured.",
            gauges.workers,
        );
        single(
            &mut out,
            "grasp_force_workers_busy",
            "gauge",
            "Solver workers running solver code.",
            gauges.workers_busy,
        );
        single(
            &mut out,
            "grasp_force_queue_capacity",
            "gauge",
            "Work that may wait for a worker.",
            gauges.queue,
        );
        single(
            &mut out,
            "grasp_force_queued",
            "gauge",
            "Work waiting for a worker.",
            gauges.queued,
        );
        single(
            &mut out,
            "grasp_force_open_connections",
            "gauge",
            "TCP connections being served.",
            self.open_connections.load(Ordering::SeqCst),
        );
        single(
            &mut out,
            "grasp_force_open_streams",
            "gauge",
            "Event streams open.",
            self.open_streams(),
        );
        single(
            &mut out,
            "grasp_force_events_sent_total",
            "counter",
            "Events written to streams.",
            self.events_sent.load(Ordering::Relaxed),
        );
        single(
            &mut out,
            "grasp_force_events_skipped_total",
            "counter",
            "Events slow watchers skipped.",
            self.events_skipped.load(Ordering::Relaxed),
        );
        header(
            &mut out,
            "grasp_force_rejected_total",
            "counter",
            "Work refused with 503, by reason.",
        );
        for (reason, count) in self
            .rejected
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
        {
            let _ = writeln!(
                out,
                "grasp_force_rejected_total{{reason=\"{reason}\"}} {count}"
            );
        }
        single(
            &mut out,
            "grasp_force_draining",
            "gauge",
            "1 while the server shuts down.",
            u8::from(gauges.draining),
        );
        out
    }
}

fn header(out: &mut String, name: &str, kind: &str, help: &str) {
    let _ = writeln!(out, "# HELP {name} {help}");
    let _ = writeln!(out, "# TYPE {name} {kind}");
}

/// A metric without labels: its header and its one sample.
fn single(out: &mut String, name: &str, kind: &str, help: &str, value: impl std::fmt::Display) {
    header(out, name, kind, help);
    let _ = writeln!(out, "{name} {value}");
}

/// Label values come from route templates and methods, but escape them anyway.
fn escape(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}
