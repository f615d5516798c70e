//! The service's metrics: one Prometheus registry per server, rendered at `/metrics` in
//! the Prometheus text format (0.0.4): requests by route and status, solve latency
//! histograms, jobs by state, workers and queue, open connections and streams, events,
//! and rejected work.
//!
//! A registry per [`Metrics`] rather than the process-wide default, so that servers
//! sharing a process (the tests start several) each count their own. Callers pass label
//! values as plain strings, so this module knows nothing of jobs or requests; what counts
//! open things (connections, streams) is a [`GaugeGuard`] that gives its place back when
//! it drops.

use prometheus_client::encoding::{EncodeLabelSet, prometheus_text};
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;
use std::time::Duration;

/// The `Content-Type` of the exposition.
pub const CONTENT_TYPE: &str = prometheus_text::CONTENT_TYPE;

/// Upper bounds (seconds) of the solve latency buckets: an exact solve of a few
/// contacts takes well under a millisecond, an EP run up to the wall-time limit.
const BUCKETS: [f64; 14] = [
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 2.5, 10.0,
];

#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
struct RequestLabels {
    route: &'static str,
    method: &'static str,
    status: u16,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
struct SolveLabels {
    method: &'static str,
    endpoint: &'static str,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
struct StateLabels {
    state: &'static str,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
struct ReasonLabels {
    reason: &'static str,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
struct OutcomeLabels {
    outcome: &'static str,
}

fn solve_histogram() -> Histogram {
    Histogram::new(BUCKETS)
}

/// The figures the handlers, connections and streams update, and their registry.
///
/// prometheus-client appends `_total` to a counter's name and a `.` to every help
/// text: the names and texts below are written without them.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    solves: Family<SolveLabels, Histogram, fn() -> Histogram>,
    jobs: Family<StateLabels, Gauge>,
    jobs_created: Counter,
    workers: Gauge,
    workers_busy: Gauge,
    queue_capacity: Gauge,
    queued: Gauge,
    queued_short: Gauge,
    worker_yields: Counter,
    open_connections: Gauge,
    open_streams: Gauge,
    events_sent: Counter,
    events_skipped: Counter,
    rejected: Family<ReasonLabels, Counter>,
    draining: Gauge,
    batch_candidates: Counter,
    batch_scored: Counter,
    batch_in_flight: Gauge,
    batch_buffers: Gauge,
    structured_programs: Family<OutcomeLabels, Counter>,
    newton_solves: Family<OutcomeLabels, Counter>,
    exact_fallbacks: Counter,
}

/// Figures read from elsewhere when `/metrics` is scraped.
pub struct Gauges {
    /// Jobs held, by state name.
    pub jobs: Vec<(&'static str, usize)>,
    pub workers: usize,
    pub workers_busy: usize,
    pub queue: usize,
    pub queued: usize,
    /// Of `queued`, the short work (exact solves, small EP solves).
    pub queued_short: usize,
    pub draining: bool,
    /// Candidates the batches in flight hold.
    pub batch_in_flight: usize,
    /// Bytes of ended batches' body buffers kept for the next batch.
    pub batch_buffers_bytes: usize,
}

/// One open thing (a connection, an event stream) counted in its gauge until dropped.
#[derive(Debug)]
pub struct GaugeGuard(Gauge);

impl GaugeGuard {
    fn open(gauge: &Gauge) -> GaugeGuard {
        gauge.inc();
        GaugeGuard(gauge.clone())
    }
}

impl Drop for GaugeGuard {
    fn drop(&mut self) {
        self.0.dec();
    }
}

impl Default for Metrics {
    fn default() -> Metrics {
        Metrics::new()
    }
}

impl Metrics {
    /// A fresh registry with every series, in the order `/metrics` lists them.
    pub fn new() -> Metrics {
        let mut registry = Registry::default();
        let metrics = Metrics {
            requests: Family::default(),
            solves: Family::new_with_constructor(solve_histogram),
            jobs: Family::default(),
            jobs_created: Counter::default(),
            workers: Gauge::default(),
            workers_busy: Gauge::default(),
            queue_capacity: Gauge::default(),
            queued: Gauge::default(),
            queued_short: Gauge::default(),
            worker_yields: Counter::default(),
            open_connections: Gauge::default(),
            open_streams: Gauge::default(),
            events_sent: Counter::default(),
            events_skipped: Counter::default(),
            rejected: Family::default(),
            draining: Gauge::default(),
            batch_candidates: Counter::default(),
            batch_scored: Counter::default(),
            batch_in_flight: Gauge::default(),
            batch_buffers: Gauge::default(),
            structured_programs: Family::default(),
            newton_solves: Family::default(),
            exact_fallbacks: Counter::default(),
            registry: Registry::default(),
        };
        registry.register(
            "grasp_force_http_requests",
            "HTTP requests by route template, method and status",
            metrics.requests.clone(),
        );
        registry.register(
            "grasp_force_solve_duration_seconds",
            "Time a solve spent on a worker, by method and endpoint",
            metrics.solves.clone(),
        );
        registry.register(
            "grasp_force_jobs",
            "Jobs the server holds, by state",
            metrics.jobs.clone(),
        );
        registry.register(
            "grasp_force_jobs_created",
            "Jobs created",
            metrics.jobs_created.clone(),
        );
        registry.register(
            "grasp_force_workers",
            "Solver workers configured",
            metrics.workers.clone(),
        );
        registry.register(
            "grasp_force_workers_busy",
            "Solver workers running solver code",
            metrics.workers_busy.clone(),
        );
        registry.register(
            "grasp_force_queue_capacity",
            "Work that may wait for a worker",
            metrics.queue_capacity.clone(),
        );
        registry.register(
            "grasp_force_queued",
            "Work waiting for a worker",
            metrics.queued.clone(),
        );
        registry.register(
            "grasp_force_queued_short",
            "Short work (exact solves, small EP solves) waiting for a worker",
            metrics.queued_short.clone(),
        );
        registry.register(
            "grasp_force_worker_yields",
            "Times long work gave its worker back to waiting short work",
            metrics.worker_yields.clone(),
        );
        registry.register(
            "grasp_force_open_connections",
            "TCP connections being served",
            metrics.open_connections.clone(),
        );
        registry.register(
            "grasp_force_open_streams",
            "Event streams open",
            metrics.open_streams.clone(),
        );
        registry.register(
            "grasp_force_events_sent",
            "Events written to streams",
            metrics.events_sent.clone(),
        );
        registry.register(
            "grasp_force_events_skipped",
            "Events slow watchers skipped",
            metrics.events_skipped.clone(),
        );
        registry.register(
            "grasp_force_rejected",
            "Work refused with 503, by reason",
            metrics.rejected.clone(),
        );
        registry.register(
            "grasp_force_draining",
            "1 while the server shuts down",
            metrics.draining.clone(),
        );
        registry.register(
            "grasp_force_batch_candidates",
            "Candidates received in batches",
            metrics.batch_candidates.clone(),
        );
        registry.register(
            "grasp_force_batch_candidates_scored",
            "Candidates of batches scored (solved; errors and stopped ones excluded)",
            metrics.batch_scored.clone(),
        );
        registry.register(
            "grasp_force_batch_candidates_in_flight",
            "Candidates the batches in flight hold of the batch capacity",
            metrics.batch_in_flight.clone(),
        );
        registry.register(
            "grasp_force_batch_buffers_bytes",
            "Bytes of ended batches' body buffers kept for the next batch (at most --max-batch-bytes)",
            metrics.batch_buffers.clone(),
        );
        registry.register(
            "grasp_force_structured_programs",
            "Conic programs the structured interior-point solver iterated on (ran) and handed to Clarabel (delegated: outside its class, or not solved), in this process",
            metrics.structured_programs.clone(),
        );
        registry.register(
            "grasp_force_newton_solves",
            "Cold exact solves (objective total, friction cones) whose first try, Newton steps on the dual, was certified (answered) or left them to the interior-point solver (declined), in this process",
            metrics.newton_solves.clone(),
        );
        registry.register(
            "grasp_force_exact_fallbacks",
            "Exact solves Clarabel answered again because the structured solver's answer was not certified, in this process",
            metrics.exact_fallbacks.clone(),
        );
        Metrics {
            registry,
            ..metrics
        }
    }

    /// One answered request: its route template, method and status.
    pub fn request(&self, route: &'static str, method: &'static str, status: u16) {
        self.requests
            .get_or_create(&RequestLabels {
                route,
                method,
                status,
            })
            .inc();
    }

    /// A solve's time on a worker (queueing excluded), by method (`exact`, `ep`) and
    /// endpoint (`solve` or `load`).
    pub fn solve(&self, method: &'static str, endpoint: &'static str, took: Duration) {
        self.solves
            .get_or_create(&SolveLabels { method, endpoint })
            .observe(took.as_secs_f64());
    }

    /// Work refused with 503, by the problem's slug.
    pub fn rejected(&self, reason: &'static str) {
        self.rejected.get_or_create(&ReasonLabels { reason }).inc();
    }

    /// Counts a connection open until the returned guard drops.
    pub fn connection_opened(&self) -> GaugeGuard {
        GaugeGuard::open(&self.open_connections)
    }

    /// Counts an event stream open until the returned guard drops.
    pub fn stream_opened(&self) -> GaugeGuard {
        GaugeGuard::open(&self.open_streams)
    }

    /// The counter of worker yields, which the worker pool increments.
    pub fn worker_yields(&self) -> Counter {
        self.worker_yields.clone()
    }

    /// A batch answered: its candidates, and how many were scored.
    pub fn batch(&self, candidates: usize, scored: usize) {
        self.batch_candidates.inc_by(candidates as u64);
        self.batch_scored.inc_by(scored as u64);
    }

    pub fn job_created(&self) {
        self.jobs_created.inc();
    }

    pub fn event_sent(&self) {
        self.events_sent.inc();
    }

    pub fn events_skipped(&self, skipped: u64) {
        self.events_skipped.inc_by(skipped);
    }

    /// The Prometheus text exposition of every series, with the scrape-time figures.
    pub fn render(&self, now: &Gauges) -> String {
        for (state, count) in &now.jobs {
            self.jobs
                .get_or_create(&StateLabels { state })
                .set(gauge_value(*count));
        }
        self.workers.set(gauge_value(now.workers));
        self.workers_busy.set(gauge_value(now.workers_busy));
        self.queue_capacity.set(gauge_value(now.queue));
        self.queued.set(gauge_value(now.queued));
        self.queued_short.set(gauge_value(now.queued_short));
        self.draining.set(i64::from(now.draining));
        self.batch_in_flight.set(gauge_value(now.batch_in_flight));
        self.batch_buffers.set(gauge_value(now.batch_buffers_bytes));
        // The exact solver counts process-wide (every thread, every server): catch the
        // counters up with it.
        let (structured, fallbacks) = crate::exact::structured_counts();
        for (outcome, count) in [
            ("ran", structured.programs_run),
            ("delegated", structured.programs_delegated),
        ] {
            catch_up(
                &self
                    .structured_programs
                    .get_or_create(&OutcomeLabels { outcome }),
                count,
            );
        }
        for (outcome, count) in [
            ("answered", structured.newton_answered),
            ("declined", structured.newton_declined),
        ] {
            catch_up(
                &self.newton_solves.get_or_create(&OutcomeLabels { outcome }),
                count,
            );
        }
        catch_up(&self.exact_fallbacks, fallbacks);
        let mut text = String::new();
        // Writing into a String cannot fail.
        let _ = prometheus_text::encode(&mut text, &self.registry);
        text
    }
}

/// Raises `counter` to `total` (a count kept elsewhere, which only grows), in one atomic
/// step: two scrapes at once must not both add the same difference.
fn catch_up(counter: &Counter, total: u64) {
    counter
        .inner()
        .fetch_max(total, std::sync::atomic::Ordering::Relaxed);
}

fn gauge_value(count: usize) -> i64 {
    i64::try_from(count).unwrap_or(i64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn idle() -> Gauges {
        Gauges {
            jobs: vec![("queued", 0), ("running", 1)],
            workers: 2,
            workers_busy: 1,
            queue: 8,
            queued: 0,
            queued_short: 0,
            draining: false,
            batch_in_flight: 0,
            batch_buffers_bytes: 0,
        }
    }

    #[test]
    fn names_and_labels_come_out_as_documented() {
        let metrics = Metrics::new();
        metrics.request("/v1/solve", "POST", 200);
        metrics.solve("exact", "solve", Duration::from_micros(300));
        metrics.rejected("overloaded");
        let _stream = metrics.stream_opened();
        let text = metrics.render(&idle());
        for line in [
            "# HELP grasp_force_http_requests_total HTTP requests by route template, method and status.",
            "# TYPE grasp_force_http_requests_total counter",
            "grasp_force_http_requests_total{route=\"/v1/solve\",method=\"POST\",status=\"200\"} 1",
            "# TYPE grasp_force_solve_duration_seconds histogram",
            "grasp_force_solve_duration_seconds_bucket{method=\"exact\",endpoint=\"solve\",le=\"0.00025\"} 0",
            "grasp_force_solve_duration_seconds_bucket{method=\"exact\",endpoint=\"solve\",le=\"0.0005\"} 1",
            "grasp_force_solve_duration_seconds_bucket{method=\"exact\",endpoint=\"solve\",le=\"10\"} 1",
            "grasp_force_solve_duration_seconds_bucket{method=\"exact\",endpoint=\"solve\",le=\"+Inf\"} 1",
            "grasp_force_solve_duration_seconds_count{method=\"exact\",endpoint=\"solve\"} 1",
            "grasp_force_jobs{state=\"running\"} 1",
            "# TYPE grasp_force_jobs_created_total counter",
            "grasp_force_jobs_created_total 0",
            "grasp_force_workers 2",
            "grasp_force_queued_short 0",
            "# TYPE grasp_force_worker_yields_total counter",
            "grasp_force_worker_yields_total 0",
            "grasp_force_open_streams 1",
            "grasp_force_rejected_total{reason=\"overloaded\"} 1",
            "# HELP grasp_force_draining 1 while the server shuts down.",
            "grasp_force_draining 0",
            "grasp_force_batch_buffers_bytes 0",
            "# TYPE grasp_force_structured_programs_total counter",
            "# TYPE grasp_force_exact_fallbacks_total counter",
            "# TYPE grasp_force_newton_solves_total counter",
        ] {
            assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
        }
        assert!(!text.contains("# EOF"), "Prometheus text, not OpenMetrics");
    }

    #[test]
    fn guards_give_their_place_back_and_registries_are_apart() {
        let metrics = Metrics::new();
        let other = Metrics::new();
        let connection = metrics.connection_opened();
        assert!(
            metrics
                .render(&idle())
                .contains("grasp_force_open_connections 1\n")
        );
        assert!(
            other
                .render(&idle())
                .contains("grasp_force_open_connections 0\n")
        );
        drop(connection);
        assert!(
            metrics
                .render(&idle())
                .contains("grasp_force_open_connections 0\n")
        );
    }
}
