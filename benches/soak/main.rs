//! Soak: a bounded load run against the real `grasp-force serve` on loopback.
//!
//! For `--duration-secs` (default 300) it mixes sync exact and EP solves, EP jobs (some
//! online, getting load updates), cancels, a thousand SSE watchers held open on
//! long-lived online jobs, and abrupt disconnects (half requests, cut bodies, requests
//! abandoned mid-solve, streams reset mid-event). Then it checks what the issue asks:
//! no 5xx but the 503s of admission control (on both sides of the wire), resident
//! memory flat after warm-up, the open-streams and job gauges back to zero, a graceful
//! exit on SIGTERM, and every finished job's Solution, and every sync solve's, equal to
//! a direct library solve with the same seed (online jobs replayed through `Run::set_load`
//! at the generations their `load` events name); every finished job's history agrees
//! with its `done` and its `load` events, its stream resumed before `done`
//! (`Last-Event-ID`) replays just that, and the job list pages newest first. Exits
//! non-zero if any invariant fails.
//!
//! `cargo bench --bench soak -- --duration-secs 300` runs it in full; without `--bench`
//! (as `cargo test --all-targets` runs bench binaries) it is a 3-second mini-soak with 50
//! watchers and the same checks.

mod disconnects;
mod history;
mod jobs;
mod limits;
mod memory;
mod mixers;
mod plan;
mod recorder;
mod replay;
mod report;
mod run;
mod settle;
mod shape;
mod tally;
mod watchers;
mod workload;

// Shared with the latency bench (`benches/latency.rs`).
#[path = "../support/mod.rs"]
mod support;

use std::sync::Arc;
use std::time::Duration;

use clap::Parser;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::plan::{Args, Plan};
use crate::report::Report;
use crate::run::Soak;
use crate::support::Server;

#[tokio::main]
async fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let plan = Plan::from(&args);
    let wanted_files = (plan.watchers as u64) * 2 + 1024;
    let files = support::raise_open_files(wanted_files);
    assert!(
        files >= wanted_files,
        "the open-file limit is {files}; {wanted_files} are needed (raise `ulimit -n`)"
    );
    let server = Server::spawn(&limits::server_flags(&plan));
    let pid = server.pid();
    let url = format!("http://{}", server.addr);
    println!(
        "soak: {:?} against pid {pid} at {url}, {} watchers on {} hosts, {} mixers, warm-up {:?}, open-file limit {files}",
        plan.duration, plan.watchers, plan.hosts, plan.mixers, plan.warmup
    );
    let started = Instant::now();
    let soak = Arc::new(Soak::new(plan.clone(), url.clone(), started));
    let sampler = memory::spawn_sampler(soak.clone(), pid, started);
    let tasks = spawn_clients(&soak, args.seed);
    drain(&soak, tasks).await;
    let load_ended = started.elapsed();
    let samples = sampler.await.expect("the sampler");

    // Everything has finished on the client side; the server must come back to idle.
    let idle = settle::settle(&soak.api, &url, &soak.tally).await;
    let settled_rss = support::proc_status_kib(pid, "VmRSS").unwrap_or(0);
    let peak_rss = support::proc_status_kib(pid, "VmHWM").unwrap_or(0);
    let exit = settle::terminate(server, &soak.tally).await;

    let steady = memory::check_steady(&samples.rss, &plan, &soak.tally);
    let peak_watching = soak.check_peak_watching();
    let records = std::mem::take(&mut *soak.records.lock().unwrap());
    let replayed = replay::replay_all(records, &soak.tally).await;

    Report {
        plan: &plan,
        seed: args.seed,
        tally: &soak.tally,
        idle: &idle,
        replayed: &replayed,
        steady: &steady,
        exit: &exit,
        load_ended,
        peak_watching,
        peak_streams: samples.peak_streams,
        settled_rss,
        peak_rss,
    }
    .print();
    report::verdict(&soak.tally)
}

/// The client tasks: the host slots, the watchers and the mixers, each with its own
/// seeded generator so that a seed names a run's choices.
fn spawn_clients(soak: &Arc<Soak>, seed: u64) -> Vec<JoinHandle<()>> {
    let plan = &soak.plan;
    let mut tasks = Vec::new();
    for slot in 0..plan.hosts {
        let rng = ChaCha8Rng::seed_from_u64(seed ^ (0x1000 + slot as u64));
        tasks.push(tokio::spawn(watchers::host(soak.clone(), slot, rng)));
    }
    for index in 0..plan.watchers {
        let soak = soak.clone();
        let rng = ChaCha8Rng::seed_from_u64(seed ^ (0x10_0000 + index as u64));
        tasks.push(tokio::spawn(async move { soak.watch(rng).await }));
    }
    for index in 0..plan.mixers {
        let soak = soak.clone();
        let rng = ChaCha8Rng::seed_from_u64(seed ^ (0x2000 + index as u64));
        tasks.push(tokio::spawn(async move { soak.mix(rng).await }));
    }
    tasks
}

/// Waits for every client task; still busy long after the deadline is a hang.
async fn drain(soak: &Soak, tasks: Vec<JoinHandle<()>>) {
    let drain_limit = soak.plan.patience + Duration::from_secs(30);
    let all = futures::future::join_all(tasks);
    if tokio::time::timeout_at(soak.deadline + drain_limit, all)
        .await
        .is_err()
    {
        soak.tally.fail(format!(
            "clients still busy {drain_limit:?} after the deadline: a hang"
        ));
    }
}
