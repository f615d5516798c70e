//! Fair workers, measured on the real `grasp-force serve` with 2 workers, the server
//! pinned to core 0 and this load generator to core 1 (when the machine has two):
//!
//! - exact `/v1/solve` latency (paper-ex1-iso, sequential requests a few milliseconds
//!   apart) as p50/p99, on an idle server and with both workers busy on long EP jobs
//!   (48 contacts, `null_space`), under each `--fairness` policy: `reserve` (the
//!   default), `yield`, and `off` (first come, first served: the behaviour before fair workers,
//!   where a solve waits for a job to end, so its jobs have a 1.5 s time limit and it
//!   gets only a few samples);
//! - job throughput with nobody waiting: two such jobs run a fixed number of generations
//!   side by side, compared between the policies, rounds interleaved so that drift of
//!   the machine hits each policy alike: as the sum of their generations per second
//!   (each from its own clock, the final progress record), and as generations per
//!   second of the server's CPU time (/proc), which other load on the machine does not
//!   skew;
//! - job throughput while the exact solves stream in, from the same records.
//!
//! `cargo bench --bench fairness` takes 400 samples a scenario and 3 throughput rounds;
//! without `--bench` (as `cargo test --all-targets` runs it) 20 and 1.

mod support;

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use support::{Server, ServerFlags, ms, percentile};

const WORKERS: usize = 2;

fn flags(fairness: &str) -> ServerFlags {
    ServerFlags::default()
        .set("--workers", WORKERS)
        .set("--queue", 64)
        .set("--fairness", fairness)
        .set("--max-generations", 1_000_000_000u64)
        .set("--job-time-limit-ms", 600_000)
}

/// The 48-contact grasp of the tests' `large_problem`: a null-space generation of a
/// couple of million flops.
fn large_problem(n: usize) -> Value {
    let contacts: Vec<Value> = (0..n)
        .map(|index| {
            let t = index as f64 / n as f64;
            let side = if index % 2 == 0 { 1.0 } else { -1.0 };
            json!({
                "position": [side, 0.8 * (t - 0.5), 0.3 * ((index % 5) as f64 - 2.0) / 2.0],
                "normal": [-side, 0.0, 0.0],
                "friction": 0.5 + 0.3 * t,
            })
        })
        .collect();
    json!({"contacts": contacts, "load": {"force": [0.0, 0.0, -10.0]}})
}

fn long_job(seed: u64, max_generations: u64, time_limit_ms: u64) -> Value {
    json!({
        "problem": large_problem(48),
        "solver": {"method": "ep", "encoding": "null_space", "seed": seed,
                   "max_generations": max_generations, "time_limit_ms": time_limit_ms},
    })
}

fn exact_solve() -> Value {
    let path = format!("{}/examples/paper-ex1-iso.json", env!("CARGO_MANIFEST_DIR"));
    let problem: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the example")).expect("JSON");
    json!({"problem": problem, "solver": {"method": "exact"}})
}

/// Pins every thread of process `pid` (and so the threads they start) to `cpu`.
fn pin(pid: &str, cpu: usize) {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return;
    };
    for task in tasks.flatten() {
        let Ok(tid) = task.file_name().to_string_lossy().parse::<libc::pid_t>() else {
            continue;
        };
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET and
        // sched_setaffinity only read and write it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), &set);
        }
    }
}

fn two_cores() -> bool {
    std::thread::available_parallelism().is_ok_and(|cores| cores.get() >= 2)
}

fn start(fairness: &str) -> Server {
    let server = Server::spawn(&flags(fairness));
    if two_cores() {
        pin(&server.pid().to_string(), 0);
    }
    server
}

fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .expect("a client")
}

async fn create(client: &reqwest::Client, server: &Server, body: &Value) -> String {
    let response = client
        .post(server.url("/v1/jobs"))
        .json(body)
        .send()
        .await
        .expect("POST /v1/jobs");
    assert_eq!(response.status(), 201, "the job is admitted");
    let view: Value = response.json().await.expect("a job view");
    view["id"].as_str().expect("an id").to_owned()
}

async fn view(client: &reqwest::Client, server: &Server, id: &str) -> Value {
    client
        .get(server.url(&format!("/v1/jobs/{id}")))
        .send()
        .await
        .expect("GET job")
        .json()
        .await
        .expect("a job view")
}

/// Waits until the job is running and has run a generation.
async fn until_running(client: &reqwest::Client, server: &Server, id: &str) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while view(client, server, id).await["generation"].as_u64() < Some(1) {
        assert!(Instant::now() < deadline, "job {id} never ran");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

async fn until_finished(client: &reqwest::Client, server: &Server, id: &str) -> Value {
    loop {
        let view = view(client, server, id).await;
        if !matches!(view["state"].as_str(), Some("queued" | "running")) {
            return view;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// Generations per second of a job, from its last progress record (its own clock).
fn rate(view: &Value) -> f64 {
    let progress = &view["progress"];
    let generations = progress["generation"].as_f64().expect("a generation");
    generations / (progress["elapsed_ms"].as_f64().expect("elapsed_ms") / 1e3)
}

async fn metric(client: &reqwest::Client, server: &Server, series: &str) -> f64 {
    support::scrape(client, &server.url(""))
        .await
        .get(series)
        .copied()
        .unwrap_or(0.0)
}

/// `samples` exact solves, one after another, `gap` apart.
async fn solve_latencies(
    client: &reqwest::Client,
    server: &Server,
    samples: usize,
    gap: Duration,
) -> Vec<Duration> {
    let body = exact_solve();
    let mut latencies = Vec::with_capacity(samples);
    for _ in 0..samples {
        let sent = Instant::now();
        let response = client
            .post(server.url("/v1/solve"))
            .json(&body)
            .send()
            .await
            .expect("POST /v1/solve");
        assert_eq!(response.status(), 200);
        let solution: Value = response.json().await.expect("a solution");
        latencies.push(sent.elapsed());
        assert_eq!(solution["status"], "optimal");
        tokio::time::sleep(gap).await;
    }
    latencies.sort_unstable();
    latencies
}

struct Busy {
    latencies: Vec<Duration>,
    /// Generations per second of the two jobs together over the measurement.
    rate: f64,
    yields: f64,
}

/// Exact solve latency with both workers running long jobs; the jobs are checked to
/// have been running all along (neither ended).
async fn busy_latencies(fairness: &str, samples: usize, time_limit_ms: u64) -> Busy {
    let server = start(fairness);
    let client = client();
    let mut jobs = Vec::new();
    for seed in 0..WORKERS as u64 {
        let id = create(
            &client,
            &server,
            &long_job(seed, 1_000_000_000, time_limit_ms),
        )
        .await;
        until_running(&client, &server, &id).await;
        jobs.push(id);
    }
    let before: Vec<Value> =
        futures::future::join_all(jobs.iter().map(|id| view(&client, &server, id))).await;
    let latencies = solve_latencies(&client, &server, samples, Duration::from_millis(5)).await;
    let after: Vec<Value> =
        futures::future::join_all(jobs.iter().map(|id| view(&client, &server, id))).await;
    let mut rate = 0.0;
    for (before, after) in before.iter().zip(&after) {
        if fairness != "off" {
            assert_eq!(after["state"], "running", "the job ran throughout: {after}");
        }
        let generations = after["progress"]["generation"].as_f64().unwrap()
            - before["progress"]["generation"].as_f64().unwrap();
        let seconds = (after["progress"]["elapsed_ms"].as_f64().unwrap()
            - before["progress"]["elapsed_ms"].as_f64().unwrap())
            / 1e3;
        rate += generations / seconds;
    }
    let yields = metric(&client, &server, "grasp_force_worker_yields_total").await;
    Busy {
        latencies,
        rate,
        yields,
    }
}

/// CPU seconds (user and system) process `pid` has used.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("/proc/pid/stat");
    // The fields after the command name (which may hold spaces) in parentheses.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .expect("a stat line")
        .1
        .split_whitespace()
        .collect();
    let ticks =
        fields[11].parse::<f64>().expect("utime") + fields[12].parse::<f64>().expect("stime");
    // SAFETY: sysconf has no preconditions.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// Two jobs of `generations` each, side by side on an otherwise idle server: the sum of
/// their generations per second, and their generations per CPU second of the server.
async fn throughput(fairness: &str, generations: u64) -> (f64, f64) {
    let server = start(fairness);
    let client = client();
    let cpu_before = cpu_seconds(server.pid());
    let mut jobs = Vec::new();
    for seed in 0..WORKERS as u64 {
        jobs.push(
            create(
                &client,
                &server,
                &long_job(100 + seed, generations, 600_000),
            )
            .await,
        );
    }
    let (mut total, mut done_generations) = (0.0, 0.0);
    for id in &jobs {
        let done = until_finished(&client, &server, id).await;
        assert_eq!(done["state"], "done", "{done}");
        total += rate(&done);
        done_generations += done["progress"]["generation"]
            .as_f64()
            .expect("a generation");
    }
    (
        total,
        done_generations / (cpu_seconds(server.pid()) - cpu_before),
    )
}

fn row(what: &str, samples: &[Duration]) {
    println!(
        "| {what} | {} | {} | {} | {} |",
        samples.len(),
        ms(percentile(samples, 0.5)),
        ms(percentile(samples, 0.99)),
        ms(*samples.last().expect("samples"))
    );
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    if two_cores() {
        // Before any other thread exists, so every thread of this process inherits it.
        pin("self", 1);
    }
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a runtime")
        .block_on(run());
}

async fn run() {
    let full = support::is_bench_run();
    let (samples, off_samples, rounds, generations) = if full {
        (400, 4, 3, 1000)
    } else {
        (20, 2, 1, 100)
    };
    let idle = {
        let server = start("reserve");
        solve_latencies(&client(), &server, samples, Duration::from_millis(5)).await
    };
    let reserve = busy_latencies("reserve", samples, 600_000).await;
    let fair = busy_latencies("yield", samples, 600_000).await;
    // Each sample waits for a job to end: short jobs, few samples.
    let off = busy_latencies("off", off_samples, 1_500).await;

    let mut rates: [(&str, Vec<f64>, Vec<f64>); 3] = [
        ("reserve", vec![], vec![]),
        ("yield", vec![], vec![]),
        ("off", vec![], vec![]),
    ];
    for _ in 0..rounds {
        for (fairness, wall, cpu) in &mut rates {
            let (per_second, per_cpu_second) = throughput(fairness, generations).await;
            wall.push(per_second);
            cpu.push(per_cpu_second);
        }
    }

    println!(
        "\n| exact `/v1/solve` latency | samples | p50 | p99 | max |\n|---|---:|---:|---:|---:|"
    );
    row("idle server", &idle);
    row(
        "2 workers busy on long jobs, `--fairness reserve` (default)",
        &reserve.latencies,
    );
    row(
        "2 workers busy on long jobs, `--fairness yield`",
        &fair.latencies,
    );
    row(
        "2 workers busy on long jobs (1.5 s limit), `--fairness off`: the first waits for a job to end, the rest find the server idle",
        &off.latencies,
    );
    println!(
        "\nyields while measuring: reserve {}, yield {}",
        reserve.yields, fair.yields
    );
    let (off_wall, off_cpu) = (median(rates[2].1.clone()), median(rates[2].2.clone()));
    println!(
        "\n| job throughput, 2 jobs x {generations} generations, nobody waiting (median of {rounds}) | generations/s | against `off` | generations per CPU second | against `off` |\n|---|---:|---:|---:|---:|"
    );
    for (fairness, wall, cpu) in &rates {
        let (wall, cpu) = (median(wall.clone()), median(cpu.clone()));
        println!(
            "| `--fairness {fairness}` | {wall:.1} | {:.3} | {cpu:.1} | {:.3} |",
            wall / off_wall,
            cpu / off_cpu
        );
    }
    println!(
        "\njobs' generations/s while exact solves arrive every ~5 ms: reserve {:.0}, yield {:.0}",
        reserve.rate, fair.rate
    );
}
