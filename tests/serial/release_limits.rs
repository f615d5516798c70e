//! The release binary inside its limits (issue 10), on the 256 contacts x 32 joints dual
//! request of `tests/repros/heavy-dual.json` (6 + 8192 numbers a string):
//!
//! - on `/v1/solve` (`time_limit_ms` 500, `--solve-time-limit-ms 2000`, the objective
//!   `normal`: under `total` the dual's Newton step converges in about 150 ms) it answers
//!   within `SOLVE_BOUND`, the 500 ms limit plus a margin for what is not interruptible
//!   (reading the request, one Clarabel setup, the answer's evidence): 527 ms measured on
//!   the development machine under load. Everything else stops at the limit: the exact
//!   reference solve (Clarabel polls the deadline every iteration), building the
//!   encoding (milliseconds since the null space comes from a QR of the range), every
//!   evaluation and the final repair. Before issue 10 it took 109 s, after its first
//!   steps 1.2-1.6 s;
//! - the server's peak resident set (`VmHWM`) stays under `MEMORY_BOUND` (2.28 GB
//!   before issue 10; 42 MB measured now that the torque rows and the conic program are
//!   sparse);
//! - as a job, a DELETE once it is evolving stops it within `CANCEL_BOUND` (100 ms),
//!   measured from the DELETE to the state `cancelled` (before: 99 s, and `done`; 9 ms
//!   measured).
//!
//! What is asserted cannot turn on the machine's load: the memory bound, the statuses,
//! and that the solve and the cancel stop, within bounds ten times and more above what
//! they take (`SOLVE_BOUND`, `CANCEL_BOUND`) and ten times below what they took before
//! issue 10. How soon they stop is measured, not asserted: printed here (`--nocapture`)
//! and kept in BENCHMARKS.md. The test needs the release binary (`cargo build --release
//! --bin grasp-force`; `.ci/run` builds it first and names it in
//! `GRASP_FORCE_RELEASE_BIN`, the variable that picks another binary) and is ignored
//! otherwise: run it with `cargo test --release --test serial -- --ignored`.
#![cfg(feature = "server")]

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// The solve stops at its limit: 527 ms measured for the 500 ms limit, 109 s before
/// issue 10.
const SOLVE_BOUND: Duration = Duration::from_secs(10);
const MEMORY_BOUND_KIB: u64 = 200_000;
/// The cancel stops the run: 9 ms measured, 99 s before issue 10.
const CANCEL_BOUND: Duration = Duration::from_secs(10);

fn binary() -> PathBuf {
    std::env::var_os("GRASP_FORCE_RELEASE_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/grasp-force"),
        PathBuf::from,
    )
}

struct Server {
    child: Child,
    base: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    async fn start(client: &reqwest::Client) -> Server {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|listener| listener.local_addr())
            .expect("a free port")
            .port();
        let child = Command::new(binary())
            .args(["serve", "--addr", &format!("127.0.0.1:{port}")])
            .args(["--solve-time-limit-ms", "2000", "--workers", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the release binary starts (build it: cargo build --release)");
        let server = Server {
            child,
            base: format!("http://127.0.0.1:{port}"),
        };
        let deadline = Instant::now() + Duration::from_secs(120);
        while client
            .get(format!("{}/readyz", server.base))
            .send()
            .await
            .map_or(true, |response| !response.status().is_success())
        {
            assert!(Instant::now() < deadline, "the server did not become ready");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        server
    }

    fn peak_rss_kib(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()))
            .expect("/proc/<pid>/status");
        status
            .lines()
            .find_map(|line| line.strip_prefix("VmHWM:"))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|kib| kib.parse().ok())
            .expect("VmHWM")
    }
}

fn heavy_dual() -> Value {
    let path = format!(
        "{}/tests/repros/heavy-dual.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("the repro")).expect("JSON")
}

#[tokio::test]
#[ignore = "needs target/release/grasp-force; run with --ignored after a release build"]
async fn the_heavy_dual_request_stays_inside_its_time_memory_and_cancel_limits() {
    let _alone = crate::alone().await;
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(300))
        .build()
        .unwrap();
    let server = Server::start(&client).await;
    // Under the objective `total` the dual's Newton step solves this request well within
    // its limit (13 generations, about 150 ms); under `normal` the dual is not smooth, no
    // Newton step is taken, and the ES alone runs into the limit: the heavy work whose
    // limits this test is about.
    let mut body = heavy_dual();
    body["solver"]["objective"] = json!("normal");

    let started = Instant::now();
    let response = client
        .post(format!("{}/v1/solve", server.base))
        .json(&body)
        .send()
        .await
        .expect("an answer");
    let took = started.elapsed();
    assert_eq!(response.status(), 200);
    let solution: Value = response.json().await.unwrap();
    eprintln!(
        "solve: {took:?}, status {}, generations {}, elapsed_us {}",
        solution["status"], solution["generations"], solution["elapsed_us"]
    );
    assert_eq!(solution["status"], "time_limit", "{solution}");
    assert!(took <= SOLVE_BOUND, "the solve took {took:?}");
    let peak = server.peak_rss_kib();
    eprintln!("peak RSS after the solve: {peak} KiB");
    assert!(peak <= MEMORY_BOUND_KIB, "peak RSS {peak} KiB");

    // The request as shipped (objective `total`): converged or stopped at its limit,
    // either way within the bound, and feasible; the Newton step's memory stays bounded
    // (its system is solved contact by contact, each contact's torque rows eliminated
    // through their own block: memory linear in the 8,198 multipliers of a string).
    let started = Instant::now();
    let solution: Value = client
        .post(format!("{}/v1/solve", server.base))
        .json(&heavy_dual())
        .send()
        .await
        .expect("an answer")
        .json()
        .await
        .unwrap();
    let took = started.elapsed();
    eprintln!(
        "solve (total): {took:?}, status {}, generations {}",
        solution["status"], solution["generations"]
    );
    assert!(
        solution["status"] == "converged" || solution["status"] == "time_limit",
        "{solution}"
    );
    assert_eq!(solution["feasible"], true, "{solution}");
    assert!(took <= SOLVE_BOUND, "the solve took {took:?}");
    let peak = server.peak_rss_kib();
    assert!(peak <= MEMORY_BOUND_KIB, "peak RSS {peak} KiB");

    // The same request as a job, with a long limit: cancel it while it evolves.
    let mut job = body.clone();
    job["solver"]["time_limit_ms"] = json!(120_000);
    let created: Value = client
        .post(format!("{}/v1/jobs", server.base))
        .json(&job)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let this = format!(
        "{}{}",
        server.base,
        created["links"]["self"].as_str().expect("a job link")
    );
    let view = |client: reqwest::Client, url: String| async move {
        client
            .get(url)
            .send()
            .await
            .unwrap()
            .json::<Value>()
            .await
            .unwrap()
    };
    // Evolving: a few generations shown, and the first "best" refresh (with its exact
    // reference solve) behind it.
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let current = view(client.clone(), this.clone()).await;
        if current["generation"].as_u64().unwrap_or(0) >= 3 && !current["best"].is_null() {
            break;
        }
        // Queued until a worker is free (the solve's worker may still be giving its
        // place back), then running; nothing else.
        assert!(
            current["state"] == "queued" || current["state"] == "running",
            "{current}"
        );
        assert!(
            Instant::now() < deadline,
            "the job never evolved: {current}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let cancelling = Instant::now();
    let response = client.delete(&this).send().await.unwrap();
    assert_eq!(response.status(), 202);
    let stopped = loop {
        let current = view(client.clone(), this.clone()).await;
        if current["state"] != "running" {
            break current;
        }
        assert!(
            cancelling.elapsed() < Duration::from_secs(120),
            "the job did not stop"
        );
        tokio::time::sleep(Duration::from_millis(2)).await;
    };
    let stop = cancelling.elapsed();
    eprintln!("cancel: {stop:?}, state {}", stopped["state"]);
    assert_eq!(stopped["state"], "cancelled", "{stopped}");
    assert!(
        stop <= CANCEL_BOUND,
        "the job stopped {stop:?} after the DELETE"
    );
    let peak = server.peak_rss_kib();
    eprintln!("peak RSS after the job: {peak} KiB");
    assert!(peak <= MEMORY_BOUND_KIB, "peak RSS {peak} KiB");
}
