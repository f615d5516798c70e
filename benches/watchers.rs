//! What watchers cost a job: the real `grasp-force serve` pinned to core 0, this client
//! (and its watchers) to core 1, one worker; a 100,000-generation job (paper example 2
//! isotropic, the paper's own `normal` encoding) run with 0, 1 and 1,000 watchers
//! reading its event stream to the end, the three interleaved round by round. A job's
//! time is its Solution's `elapsed_us` (the EP's own time, its exact reference solve
//! excluded), so that connecting the watchers is not counted; the watchers connect
//! while the job waits in the queue behind a blocker, which is then cancelled.
//!
//! `cargo bench --bench watchers` runs 7 rounds; without `--bench` (as
//! `cargo test --all-targets` runs it) one round of a 5,000-generation job with 0, 1 and
//! 50 watchers, checking only that every watcher reads to `done`.

mod support;

use std::time::{Duration, Instant};

use futures::StreamExt;
use serde_json::{Value, json};
use support::{Server, ServerFlags};

struct Plan {
    rounds: usize,
    generations: u64,
    watchers: [usize; 3],
}

/// Pins the calling thread (and what it spawns from now on) to one core.
fn pin_to(core: usize) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it, and
    // sched_setaffinity only reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            eprintln!("watchers: could not pin to core {core}; figures are unpinned");
        }
    }
}

fn main() {
    let full = std::env::args().any(|arg| arg == "--bench");
    let plan = if full {
        Plan {
            rounds: 7,
            generations: 100_000,
            watchers: [0, 1, 1000],
        }
    } else {
        Plan {
            rounds: 1,
            generations: 5_000,
            watchers: [0, 1, 50],
        }
    };
    let files = support::raise_open_files(4096);
    assert!(files >= 2 * 1024, "the open-file limit is {files}");
    // The server inherits core 0; then this process moves to core 1 before its runtime
    // starts, so that every client thread runs there.
    pin_to(0);
    let flags = ServerFlags::default()
        .set("--workers", 1)
        .set("--queue", 8)
        .set("--max-generations", 1_000_000_000u64)
        .set("--job-time-limit-ms", 600_000)
        .set("--streams-per-job", 1100)
        .set("--max-streams", 1100)
        .set("--max-connections", 4096);
    let server = Server::spawn(&flags);
    pin_to(1);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("a runtime");
    runtime.block_on(run(&server, &plan));
}

async fn run(server: &Server, plan: &Plan) {
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(600))
        .pool_max_idle_per_host(2048)
        .build()
        .expect("a client");
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); plan.watchers.len()];
    let mut generations = Vec::new();
    for round in 0..plan.rounds {
        // Rotate the order, so that no count always runs first.
        for step in 0..plan.watchers.len() {
            let index = (round + step) % plan.watchers.len();
            let count = plan.watchers[index];
            let (elapsed_ms, ran) = one_job(&client, server, plan, count, round as u64).await;
            println!("round {round}: {count:>4} watchers: {elapsed_ms:8.1} ms ({ran} generations)");
            times[index].push(elapsed_ms);
            generations.push(ran);
        }
    }
    println!();
    println!("| watchers | runs | median ms | min ms | max ms | median / none |");
    println!("|---|---|---|---|---|---|");
    let none = median(&times[0]);
    for (count, samples) in plan.watchers.iter().zip(&times) {
        let m = median(samples);
        let (min, max) = samples
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
        println!(
            "| {count} | {} | {m:.1} | {min:.1} | {max:.1} | {:.3} |",
            samples.len(),
            m / none
        );
    }
    // Per round, each count's time over the same round's none.
    println!();
    for (count, samples) in plan.watchers.iter().zip(&times).skip(1) {
        let ratios: Vec<f64> = samples.iter().zip(&times[0]).map(|(t, n)| t / n).collect();
        println!(
            "{count} watchers / none, per round: {:?}; median {:.3}",
            ratios
                .iter()
                .map(|r| (r * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            median(&ratios)
        );
    }
    assert!(
        generations.iter().all(|&ran| ran == generations[0]),
        "every run the same length: {generations:?}"
    );
}

fn median(samples: &[f64]) -> f64 {
    let mut sorted = samples.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

/// A job that keeps the one worker busy until cancelled.
fn blocker() -> Value {
    let problem = grasp_force::scenario::feasible(1, 16, Default::default());
    json!({
        "problem": problem,
        "solver": {"method": "ep", "encoding": "normal", "seed": 1, "max_generations": 1_000_000_000u64},
    })
}

/// The measured job: it runs its whole generation budget (the paper's encoding does
/// not meet its stop criterion on this example within it; the run's length is checked).
fn measured(plan: &Plan, seed: u64) -> Value {
    let path = format!("{}/examples/paper-ex2-iso.json", env!("CARGO_MANIFEST_DIR"));
    let problem: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the example")).unwrap();
    json!({
        "problem": problem,
        "solver": {"method": "ep", "encoding": "normal", "seed": seed, "max_generations": plan.generations},
    })
}

async fn create(client: &reqwest::Client, server: &Server, body: &Value) -> String {
    let response = client
        .post(server.url("/v1/jobs"))
        .json(body)
        .send()
        .await
        .expect("POST /v1/jobs");
    assert_eq!(response.status(), 201);
    let view: Value = response.json().await.expect("a job view");
    view["id"].as_str().expect("an id").to_owned()
}

/// Runs the measured job with `count` watchers; its `elapsed_us` in ms, and its
/// generations.
async fn one_job(
    client: &reqwest::Client,
    server: &Server,
    plan: &Plan,
    count: usize,
    seed: u64,
) -> (f64, u64) {
    let blocker = create(client, server, &blocker()).await;
    let id = create(client, server, &measured(plan, seed)).await;
    // Every watcher connected (its snapshot read) while the job waits.
    let mut watchers = Vec::with_capacity(count);
    for _ in 0..count {
        let response = client
            .get(server.url(&format!("/v1/jobs/{id}/events")))
            .send()
            .await
            .expect("GET events");
        assert_eq!(response.status(), 200);
        let mut body = response.bytes_stream();
        let first = body.next().await.expect("a snapshot").expect("a chunk");
        assert!(first.starts_with(b"id:") || first.windows(5).any(|w| w == b"event"));
        watchers.push(tokio::spawn(async move {
            // Reads to the end, as a client that keeps up would; counts the bytes.
            let mut bytes = first.len();
            let mut tail: Vec<u8> = first.to_vec();
            while let Some(chunk) = body.next().await {
                let chunk = chunk.expect("the stream does not break");
                bytes += chunk.len();
                tail.extend_from_slice(&chunk);
                if tail.len() > 16_384 {
                    tail.drain(..tail.len() - 8192);
                }
            }
            let tail = String::from_utf8_lossy(&tail).into_owned();
            (bytes, tail.contains("event: done"))
        }));
    }
    let started = Instant::now();
    let response = client
        .delete(server.url(&format!("/v1/jobs/{blocker}")))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(response.status(), 202);
    let view = loop {
        let view: Value = client
            .get(server.url(&format!("/v1/jobs/{id}")))
            .send()
            .await
            .expect("GET")
            .json()
            .await
            .expect("a view");
        if view["state"] == "done" {
            break view;
        }
        assert!(started.elapsed() < Duration::from_secs(600), "{view}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    for watcher in watchers {
        let (bytes, saw_done) = watcher.await.expect("a watcher");
        assert!(saw_done, "a watcher read to `done` ({bytes} bytes)");
    }
    let solution = &view["solution"];
    let elapsed_us = solution["elapsed_us"].as_f64().expect("elapsed_us");
    let ran = solution["generations"].as_u64().expect("generations");
    (elapsed_us / 1000.0, ran)
}
