//! Shutdown of the real `grasp-force serve` binary with solver work that will not stop:
//! the hidden `--debug-stall-ms` test hook makes every piece of solver work sleep on its
//! blocking thread, ignoring cancellation and every limit, as a solver stuck in one long
//! step would. SIGTERM must still end the process within `--shutdown-grace-secs` plus a
//! small margin, answering the client whose request waits for that work with a 503
//! problem+json (not a closed connection), and ending a job's event stream with its
//! `shutdown` event.
//!
//! The bound on the exit is generous (grace + 2 s; the server itself allows grace +
//! 0.35 s) for a loaded two-core machine; before the fix the exit came at twice the grace,
//! with the client's connection closed unanswered.
// These tests need the service, built with the `server` feature only.
#![cfg(all(feature = "server", unix))]

mod server_support;

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_support::{EventStream, PATIENCE, example};

const GRACE_SECS: u64 = 2;
/// How long each piece of solver work is stuck: far past the grace.
const STALL_MS: u64 = 60_000;
const MARGIN: Duration = Duration::from_secs(2);

/// The binary on a port the kernel picks, once it logs where it listens.
struct Binary {
    child: Child,
    addr: SocketAddr,
}

impl Binary {
    fn spawn(flags: &[&str]) -> Binary {
        let mut child = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
            .arg("serve")
            .args(["--addr", "127.0.0.1:0", "--log-format", "json"])
            .args(flags)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start grasp-force serve");
        let stdout = child.stdout.take().expect("a piped stdout");
        let (found, addr) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut found = Some(found);
            // Drained for the server's whole life, or its logging blocks.
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let Ok(record) = serde_json::from_str::<Value>(&line) else {
                    continue;
                };
                if record["message"] == "listening"
                    && let Some(addr) = record["addr"].as_str()
                    && let Some(sender) = found.take()
                {
                    let _ = sender.send(addr.parse::<SocketAddr>().expect("an address"));
                }
            }
        });
        let addr = addr
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| {
                let _ = child.kill();
                let _ = child.wait();
                panic!("the server did not log its address within 30 s")
            });
        Binary { child, addr }
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    fn terminate(&self) {
        let pid = libc::pid_t::try_from(self.child.id()).expect("a pid fits pid_t");
        // SAFETY: kill has no memory-safety preconditions; the pid is our own child's.
        assert_eq!(
            unsafe { libc::kill(pid, libc::SIGTERM) },
            0,
            "kill(SIGTERM)"
        );
    }

    /// Polls for the exit, at most `limit`.
    fn wait_exit(&mut self, limit: Duration) -> Option<std::process::ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().expect("wait on the child") {
                return Some(status);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Binary {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A series' value on /metrics.
async fn metric(client: &reqwest::Client, server: &Binary, series: &str) -> f64 {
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
    let grace = GRACE_SECS.to_string();
    let stall = STALL_MS.to_string();
    let mut server = Binary::spawn(&[
        "--workers",
        "2",
        "--shutdown-grace-secs",
        &grace,
        "--debug-stall-ms",
        &stall,
    ]);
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
                .json(&json!({"problem": example("paper-ex1-iso"), "solver": {"method": "exact"}}))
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
        let status = server.wait_exit(Duration::from_secs(GRACE_SECS) + MARGIN + PATIENCE);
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
        exited <= grace + MARGIN,
        "exit within the grace plus {MARGIN:?}: {exited:?}"
    );
}
