//! Cancellation and shutdown latency of the real `grasp-force serve`, as p50/p99:
//!
//! - DELETE to solver stopped: a long EP job is started and seen running (its first
//!   `progress` event), then `DELETE /v1/jobs/{id}` is sent; the sample ends when the
//!   job's event stream delivers `done` with state `cancelled`. The runner publishes
//!   `done` only after the blocking solver task has returned (and released its worker),
//!   so this is the closest observable to "the solver has stopped", plus one event's
//!   trip over loopback.
//! - SIGTERM to exit with a full queue: a fresh server with 2 workers and a queue of 8
//!   gets 10 long EP jobs (2 running, 8 queued; an 11th is refused with 503, which
//!   proves the queue full), then SIGTERM; the sample ends when the process has exited,
//!   which must be with status 0.
//!
//! `cargo bench --bench latency` takes 200 and 50 samples; without `--bench` (as
//! `cargo test --all-targets` runs it) 20 and 5.

mod support;

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use support::{EventStream, Server, ServerFlags, ms, percentile};

const WORKERS: usize = 2;
const QUEUE: usize = 8;

fn flags() -> ServerFlags {
    ServerFlags::default()
        .set("--workers", WORKERS)
        .set("--queue", QUEUE)
        // Jobs that would run for minutes if nobody stopped them.
        .set("--max-generations", 1_000_000_000u64)
        .set("--job-time-limit-ms", 600_000)
        .set("--shutdown-grace-secs", 10)
}

/// A job that keeps evolving until stopped: the paper's own encoding with eq. 11 does
/// not meet its stop criterion on a 16-contact grasp, and the limits are far away.
fn long_job(seed: u64) -> Value {
    let problem = grasp_force::scenario::feasible(seed, 16, Default::default());
    json!({
        "problem": problem,
        "solver": {"method": "ep", "encoding": "normal", "seed": seed, "max_generations": 1_000_000_000u64},
    })
}

async fn create(client: &reqwest::Client, server: &Server, seed: u64) -> Result<String, u16> {
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&long_job(seed))
        .send()
        .await
        .expect("POST /v1/jobs");
    let status = response.status().as_u16();
    if status != 201 {
        return Err(status);
    }
    let view: Value = response.json().await.expect("a job view");
    Ok(view["id"].as_str().expect("an id").to_owned())
}

/// Events until the first one named `name`; fails on the end of the stream.
async fn until(stream: &mut EventStream, name: &str) -> Value {
    loop {
        let event = tokio::time::timeout(Duration::from_secs(60), stream.next())
            .await
            .unwrap_or_else(|_| panic!("no `{name}` within 60 s"))
            .expect("the stream does not break")
            .unwrap_or_else(|| panic!("the stream ended before `{name}`"));
        if event.event == name {
            return event.data;
        }
    }
}

async fn cancel_latency(samples: usize, skipped: &mut usize) -> Vec<Duration> {
    let server = Server::spawn(&flags());
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .expect("a client");
    let mut latencies = Vec::with_capacity(samples);
    let mut seed = 0;
    while latencies.len() < samples {
        seed += 1;
        assert!(*skipped < samples, "most jobs ended before their DELETE");
        let id = create(&client, &server, seed)
            .await
            .expect("one job at a time is admitted");
        let response = client
            .get(server.url(&format!("/v1/jobs/{id}/events?every=1")))
            .send()
            .await
            .expect("GET events");
        assert_eq!(response.status(), 200);
        let mut stream = EventStream::new(response);
        until(&mut stream, "progress").await;
        let sent = Instant::now();
        let response = client
            .delete(server.url(&format!("/v1/jobs/{id}")))
            .send()
            .await
            .expect("DELETE");
        let status = response.status().as_u16();
        let done = until(&mut stream, "done").await;
        let took = sent.elapsed();
        // A run that met its stop criterion just before the DELETE is no sample; say so.
        if status == 409 || done["state"] != "cancelled" {
            eprintln!(
                "sample {seed} skipped: DELETE {status}, job ended {}",
                done["state"]
            );
            *skipped += 1;
            continue;
        }
        assert_eq!(status, 202, "{done}");
        assert_eq!(done["solution"]["status"], "cancelled", "{done}");
        latencies.push(took);
    }
    latencies
}

async fn shutdown_latency(samples: usize) -> Vec<Duration> {
    let mut latencies = Vec::with_capacity(samples);
    for sample in 0..samples as u64 {
        let mut server = Server::spawn(&flags());
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(60))
            .build()
            .expect("a client");
        let mut jobs = Vec::new();
        for index in 0..(WORKERS + QUEUE) as u64 {
            jobs.push(
                create(&client, &server, sample * 100 + index)
                    .await
                    .expect("workers and queue have room"),
            );
        }
        assert_eq!(
            create(&client, &server, sample * 100 + 99).await,
            Err(503),
            "the queue is full"
        );
        // Both workers must have run solver code, not merely been admitted. A job that
        // already ended (its EP limit reached while a loaded machine delayed this poll)
        // has run too, and its worker took the next queued job.
        for id in &jobs[..WORKERS] {
            let deadline = Instant::now() + Duration::from_secs(60);
            loop {
                let view: Value = client
                    .get(server.url(&format!("/v1/jobs/{id}")))
                    .send()
                    .await
                    .expect("GET job")
                    .json()
                    .await
                    .expect("a job view");
                if view["generation"].as_u64() > Some(0) {
                    break;
                }
                assert!(Instant::now() < deadline, "job {id} never ran: {view}");
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        }
        drop(client);
        let sent = Instant::now();
        server.terminate();
        let status = tokio::task::spawn_blocking(move || server.wait_exit(Duration::from_secs(30)))
            .await
            .expect("the waiter")
            .expect("the server exits within 30 s of SIGTERM");
        latencies.push(sent.elapsed());
        assert!(status.success(), "a graceful exit: {status:?}");
    }
    latencies
}

fn report(what: &str, mut samples: Vec<Duration>) {
    samples.sort_unstable();
    println!(
        "| {what} | {} | {} | {} | {} | {} |",
        samples.len(),
        ms(percentile(&samples, 0.5)),
        ms(percentile(&samples, 0.99)),
        ms(samples[0]),
        ms(*samples.last().expect("samples"))
    );
}

#[tokio::main]
async fn main() {
    let full = support::is_bench_run();
    let (cancels, shutdowns) = if full { (200, 50) } else { (20, 5) };
    let mut skipped = 0;
    let cancel = cancel_latency(cancels, &mut skipped).await;
    let shutdown = shutdown_latency(shutdowns).await;
    println!("\n| latency | samples | p50 | p99 | min | max |\n|---|---:|---:|---:|---:|---:|");
    report("DELETE to `done` (cancelled) on the job's stream", cancel);
    report(
        "SIGTERM to exit (status 0), 2 running + 8 queued jobs",
        shutdown,
    );
    println!("\njobs that ended before their DELETE (no sample): {skipped}");
}
