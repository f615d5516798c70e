//! After the load: the server must come back to idle (its gauges at zero), must not
//! have counted a 5xx but admission control's 503, and must exit cleanly on SIGTERM.

use std::collections::BTreeMap;
use std::process::ExitStatus;
use std::time::Duration;

use tokio::time::Instant;

use crate::support::{self, Server};
use crate::tally::Tally;

/// The gauges that must be back to zero once every client task has ended.
pub const GAUGES: [&str; 7] = [
    "grasp_force_open_streams",
    "grasp_force_jobs{state=\"running\"}",
    "grasp_force_jobs{state=\"queued\"}",
    "grasp_force_jobs{state=\"converged\"}",
    "grasp_force_jobs{state=\"cancelling\"}",
    "grasp_force_workers_busy",
    "grasp_force_queued",
];

/// The server once idle: its last /metrics and how long it took to get there.
pub struct Idle {
    pub metrics: BTreeMap<String, f64>,
    pub settled_in: Duration,
}

/// Waits up to 30 s for every gauge to read zero; one that does not is a failure, and
/// so is any 5xx but 503 in the server's own request count.
pub async fn settle(api: &reqwest::Client, url: &str, tally: &Tally) -> Idle {
    let settle_started = Instant::now();
    let mut metrics = support::scrape(api, url).await;
    while GAUGES
        .iter()
        .any(|gauge| metrics.get(*gauge).copied().unwrap_or(f64::NAN) != 0.0)
        && settle_started.elapsed() < Duration::from_secs(30)
    {
        tokio::time::sleep(Duration::from_millis(100)).await;
        metrics = support::scrape(api, url).await;
    }
    let settled_in = settle_started.elapsed();
    for gauge in GAUGES {
        let value = metrics.get(gauge).copied();
        if value != Some(0.0) {
            tally.fail(format!("{gauge} is {value:?} once everything has finished"));
        }
    }
    check_server_5xx(&metrics, tally);
    Idle {
        metrics,
        settled_in,
    }
}

fn check_server_5xx(metrics: &BTreeMap<String, f64>, tally: &Tally) {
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
        tally.fail(format!("the server counted 5xx answers: {server_5xx:?}"));
    }
}

/// How the server went: its exit status, and its WARN/ERROR log lines.
pub struct Exit {
    pub status: Option<ExitStatus>,
    pub complaints: Vec<String>,
}

/// Sends SIGTERM and waits up to 30 s; anything but a successful exit is a failure.
pub async fn terminate(mut server: Server, tally: &Tally) -> Exit {
    server.terminate();
    let (status, complaints) = tokio::task::spawn_blocking(move || {
        let status = server.wait_exit(Duration::from_secs(30));
        (status, server.complaints.lock().unwrap().clone())
    })
    .await
    .expect("the waiter");
    match status {
        Some(status) if status.success() => {}
        other => tally.fail(format!(
            "the server did not exit cleanly on SIGTERM: {other:?}"
        )),
    }
    Exit { status, complaints }
}
