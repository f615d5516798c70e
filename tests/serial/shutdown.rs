//! Shutdown of the real `grasp-force serve` binary with solver work that will not stop:
//! the hidden `--debug-stall-ms` test hook makes every piece of solver work sleep on its
//! blocking thread, ignoring cancellation and every limit, as a solver stuck in one long
//! step would. SIGTERM must still end the process within `--shutdown-grace-secs` plus a
//! small margin, answering the client whose request waits for that work with a 503
//! problem+json (not a closed connection), and ending a job's event stream with its
//! `shutdown` event.
//!
//! No luck is asserted: the 503 comes no earlier than the grace (a lower bound, which
//! no load on the machine can break), and the exit comes before the stuck work would
//! have ended (a minute away), so the server did not wait for it; how soon after the
//! grace it exits is measured by `benches/latency.rs` and printed here. Before the fix
//! the exit came at twice the grace, with the client's connection closed unanswered.
//! The stuck solve is an exact solve of 16 contacts: it runs on the blocking pool, where
//! the hook stalls (the smaller ones run on the runtime thread, which it never does).
// These tests need the service, built with the `server` feature only.
#![cfg(all(feature = "server", unix))]

use crate::server_support;

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_support::binary::{Server, ServerFlags};
use server_support::{EventStream, PATIENCE, example};

const GRACE_SECS: u64 = 2;
/// How long each piece of solver work is stuck: far past the grace.
const STALL_MS: u64 = 60_000;

async fn metric(client: &reqwest::Client, server: &Server, series: &str) -> f64 {
    let text = client
        .get(server.url("/metrics"))
        .send()
        .await
        .expect("GET /metrics")
        .text()
        .await
        .expect("a body");
    text.lines()
        .find_map(|line| {
            line.strip_prefix(series)?
                .strip_prefix(' ')?
                .trim()
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no series {series} in\n{text}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_with_stuck_work_exits_within_the_grace_and_answers_503() {
    let _alone = crate::alone().await;
    let grace = GRACE_SECS.to_string();
    let stall = STALL_MS.to_string();
    let mut server = Server::spawn(
        &ServerFlags::default()
            .set("--workers", 2)
            .set("--shutdown-grace-secs", &grace)
            .set("--debug-stall-ms", &stall),
    );
    let client = reqwest::Client::builder()
        .timeout(PATIENCE)
        .build()
        .expect("a client");
    // A job whose work is stuck, watched; and a solve whose work is stuck, in flight.
    let created: Value = client
        .post(server.url("/v1/jobs"))
        .json(&json!({"problem": example("paper-ex1-ortho")}))
        .send()
        .await
        .expect("POST /v1/jobs")
        .json()
        .await
        .expect("a job view");
    let id = created["id"].as_str().expect("an id").to_owned();
    let watched = client
        .get(server.url(&format!("/v1/jobs/{id}/events")))
        .send()
        .await
        .expect("GET events");
    assert_eq!(watched.status(), 200);
    let mut stream = EventStream::from_response(watched);
    assert_eq!(stream.next().await.expect("a snapshot").event, "snapshot");
    let solve = tokio::spawn({
        let (client, url) = (client.clone(), server.url("/v1/solve"));
        async move {
            client
                .post(url)
                .json(&json!({"problem": example("grasp-16"), "solver": {"method": "exact"}}))
                .send()
                .await
        }
    });
    // Both workers are on their (stuck) blocking threads.
    let deadline = Instant::now() + PATIENCE;
    while metric(&client, &server, "grasp_force_workers_busy").await < 2.0 {
        assert!(Instant::now() < deadline, "both workers never became busy");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let sent = Instant::now();
    server.terminate();
    let response = solve
        .await
        .expect("the client task")
        .expect("the in-flight solve is answered, not dropped");
    let answered = sent.elapsed();
    assert_eq!(response.status(), 503);
    assert_eq!(
        response.headers()["content-type"],
        "application/problem+json"
    );
    assert!(response.headers().contains_key("retry-after"));
    let problem: Value = response.json().await.expect("a problem body");
    assert_eq!(problem["type"], "urn:grasp-force:problem:shutting-down");
    assert_eq!(problem["status"], 503);
    let events = stream.collect_all().await;
    let last = events.last().expect("a final event");
    assert_eq!(last.event, "shutdown", "{events:#?}");
    let status = tokio::task::spawn_blocking(move || {
        let status = server.wait_exit(Duration::from_millis(STALL_MS) + PATIENCE);
        (status, server)
    })
    .await
    .expect("the waiter");
    let exited = sent.elapsed();
    let status = status.0.expect("the server exits");
    println!("SIGTERM -> 503 after {answered:?}, exit after {exited:?} (grace {GRACE_SECS} s)");
    assert!(status.success(), "a clean exit: {status:?}");
    let grace = Duration::from_secs(GRACE_SECS);
    assert!(
        answered >= grace - Duration::from_millis(100),
        "the work had its grace: answered after {answered:?}"
    );
    assert!(
        exited < Duration::from_millis(STALL_MS),
        "the exit did not wait for the stuck work: {exited:?}"
    );
}
