//! The planner's batch over HTTP against the same work in-process (issue 13), side by
//! side in one run:
//!
//! 1. in-process: every candidate scored as a server worker scores it (parse from its
//!    JSON text, validate, exact solve, the result's NDJSON line), one thread pinned to
//!    core 0;
//! 2. `POST /v1/batch` with `Accept: application/x-ndjson` on the release server, with
//!    one worker pinned to core 0 (the client on core 1), then with two workers on both
//!    cores: candidates/s, the time to the first result line (from the first byte sent
//!    and from the last), and the server's resident memory while it runs (sampled every
//!    2 ms from /proc);
//! 3. the same candidates as single `POST /v1/solve` requests driven by wrk (on core
//!    1, the server's one worker on core 0), when wrk is installed;
//! 4. single-request overhead: `paper-ex1-iso` exact by wrk at 4, 16 and 64
//!    connections against the in-process parse-solve-serialise rate on the same core.
//!
//! `cargo bench --bench batch` runs 10,000 random 4-contact candidates; without
//! `--bench` (as `cargo test --all-targets` runs it) 200, and no wrk.

mod support;

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use grasp_force::batch::{self, BatchSettings};
use grasp_force::budget::Budget;
use grasp_force::intake::SolverIntake;
use grasp_force::quality::Family;
use grasp_force::request::{SolverConfig, SolverInput};
use grasp_force::scenario::{self, ScenarioOptions};
use serde_json::{Value, json};
use support::{Server, ServerFlags, proc_status_kib};

/// Pins the calling thread (and what it spawns from now on) to one core.
fn pin_to(core: usize) {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it, and
    // sched_setaffinity only reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            eprintln!("batch: could not pin to core {core}; figures are unpinned");
        }
    }
}

/// Lets the calling thread (and what it spawns) run on every core again.
fn unpin() {
    // SAFETY: as in `pin_to`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for core in 0..2 {
            libc::CPU_SET(core, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

fn candidates(count: usize) -> Vec<Value> {
    (0..count)
        .map(|index| {
            serde_json::to_value(scenario::feasible(
                1_000 + index as u64,
                4,
                ScenarioOptions::default(),
            ))
            .expect("a problem is JSON")
        })
        .collect()
}

/// Seconds per candidate in-process, scored as a server worker does: from the
/// candidate's JSON text (`batch::score_text`, as the worker gets it from the scanned
/// body), to its NDJSON line. (Until 2026-12-24 this scored each candidate from a parsed
/// `serde_json::Value`, whose numbers are already floats: less work than the server's,
/// by the text's number parsing, so the ratios below were lower than the server's real
/// overhead made them.)
fn in_process(candidates: &[Value]) -> f64 {
    let solver = SolverConfig::from_input(
        &serde_json::from_value::<SolverInput>(json!({"method": "exact"})).expect("a solver"),
        "solver",
    )
    .expect("a solver");
    let settings = BatchSettings::new(
        SolverIntake::unlimited(solver),
        Vec::new(),
        None,
        None,
        false,
    )
    .expect("settings");
    let texts: Vec<Vec<u8>> = candidates
        .iter()
        .map(|candidate| serde_json::to_vec(candidate).expect("a candidate's text"))
        .collect();
    let mut family = Family::default();
    let budget = Budget::UNLIMITED;
    // Warm up on a few, then time all of them, three times; the fastest pass counts.
    for (index, text) in texts.iter().take(50).enumerate() {
        batch::score_text(text, index, &settings, &mut family, &budget);
    }
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let started = Instant::now();
        let mut bytes = 0usize;
        for (index, text) in texts.iter().enumerate() {
            let result = batch::score_text(text, index, &settings, &mut family, &budget);
            bytes += serde_json::to_vec(&result).expect("a line").len();
        }
        std::hint::black_box(bytes);
        best = best.min(started.elapsed().as_secs_f64() / candidates.len() as f64);
    }
    best
}

/// Seconds to scan `body` as the server does while it arrives (in 64 KiB pieces), and
/// to parse it whole into JSON values as the server did before (the fastest of 5).
fn body_reading(body: &[u8]) -> (f64, f64) {
    let mut scan = f64::INFINITY;
    let mut whole = f64::INFINITY;
    for _ in 0..5 {
        let started = Instant::now();
        let mut scanner = grasp_force::parse::BatchScanner::default();
        let mut end = 0;
        while end < body.len() {
            end = (end + 65_536).min(body.len());
            scanner.feed(&body[..end]);
        }
        let scanned = scanner.finish(body).expect("a plain body");
        std::hint::black_box(scanned);
        scan = scan.min(started.elapsed().as_secs_f64());
        let started = Instant::now();
        let value: Value = serde_json::from_slice(body).expect("JSON");
        std::hint::black_box(value);
        whole = whole.min(started.elapsed().as_secs_f64());
    }
    (scan, whole)
}

/// Seconds per `POST /v1/solve`'s work in-process: parse, solve, serialise.
fn in_process_single(body: &[u8]) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let started = Instant::now();
        let rounds = 2_000;
        for _ in 0..rounds {
            let request = grasp_force::parse::request(body, 256).expect("a valid request");
            let solution = grasp_force::solve(&request).expect("a solution");
            std::hint::black_box(serde_json::to_vec(&solution).expect("serialised"));
        }
        best = best.min(started.elapsed().as_secs_f64() / rounds as f64);
    }
    best
}

struct BatchRun {
    candidates: usize,
    scored: usize,
    body_bytes: usize,
    /// From the first byte written to the first result line read.
    first_from_start: Duration,
    /// From the last byte written (write_all returned) to the first result line.
    first_from_sent: Option<Duration>,
    total: Duration,
    rss_before_kib: u64,
    rss_peak_kib: u64,
}

/// One NDJSON batch on a raw connection: the timings a client sees.
fn run_batch(server: &Server, body: &[u8], count: usize) -> BatchRun {
    let pid = server.pid();
    let rss_before_kib = proc_status_kib(pid, "VmRSS").unwrap_or(0);
    let peak = Arc::new(AtomicU64::new(rss_before_kib));
    let running = Arc::new(AtomicBool::new(true));
    let sampler = {
        let (peak, running) = (peak.clone(), running.clone());
        std::thread::spawn(move || {
            while running.load(Ordering::Relaxed) {
                if let Some(rss) = proc_status_kib(pid, "VmRSS") {
                    peak.fetch_max(rss, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        })
    };
    let stream = TcpStream::connect(server.addr).expect("connect");
    stream.set_nodelay(true).expect("nodelay");
    let head = format!(
        "POST /v1/batch HTTP/1.1\r\nHost: bench\r\nContent-Type: application/json\r\n\
         Accept: application/x-ndjson\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let reader = stream.try_clone().expect("a second handle");
    let sent_at = Arc::new(std::sync::Mutex::new(None::<Instant>));
    let started = Instant::now();
    // The body is written from its own thread, so that a server answering before the
    // whole body is in is read at once.
    let writer = {
        let sent_at = sent_at.clone();
        let mut stream = stream;
        let mut request = head.into_bytes();
        request.extend_from_slice(body);
        std::thread::spawn(move || {
            stream.write_all(&request).expect("write the batch");
            *sent_at.lock().unwrap() = Some(Instant::now());
        })
    };
    let mut reader = BufReader::with_capacity(1 << 16, reader);
    let mut line = Vec::new();
    // The status line and headers.
    loop {
        line.clear();
        reader.read_until(b'\n', &mut line).expect("a header line");
        assert!(!line.is_empty(), "the connection closed in the headers");
        if line.starts_with(b"HTTP/1.1") {
            assert!(
                line.starts_with(b"HTTP/1.1 200"),
                "{}",
                String::from_utf8_lossy(&line)
            );
        }
        if line == b"\r\n" {
            break;
        }
    }
    // Chunked: the first line that is a result (starts with `{"index"`).
    let mut first = None;
    let mut results = 0usize;
    let mut scored = 0usize;
    let mut rest = Vec::new();
    loop {
        line.clear();
        if reader.read_until(b'\n', &mut line).expect("a line") == 0 {
            break;
        }
        if let Some(at) = find(&line, b"{\"index\"") {
            if first.is_none() {
                first = Some(Instant::now());
            }
            results += 1;
            if find(&line[at..], b"\"error\"").is_none() {
                scored += 1;
            }
        } else if find(&line, b"\"summary\"").is_some() {
            rest.extend_from_slice(&line);
        }
    }
    let total = started.elapsed();
    writer.join().expect("the writer");
    running.store(false, Ordering::Relaxed);
    sampler.join().expect("the sampler");
    assert_eq!(results, count, "one line per candidate");
    let first = first.expect("a first result");
    let sent = *sent_at.lock().unwrap();
    BatchRun {
        candidates: count,
        scored,
        body_bytes: body.len(),
        first_from_start: first - started,
        first_from_sent: sent.map(|sent| first.saturating_duration_since(sent)),
        total,
        rss_before_kib,
        rss_peak_kib: peak.load(Ordering::Relaxed),
    }
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack
        .windows(needle.len())
        .position(|window| window == needle)
}

/// Requests/s wrk reports for `lua` (a script that sets each request) at `connections`.
fn wrk(url: &str, lua: &Path, connections: usize, seconds: u64) -> Option<(f64, String)> {
    let output = Command::new("taskset")
        .args(["-c", "1", "wrk", "-t", "1", "-c", &connections.to_string()])
        .args(["-d", &format!("{seconds}s"), "--latency", "-s"])
        .arg(lua)
        .arg(url)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    let rate = text
        .lines()
        .find_map(|line| line.strip_prefix("Requests/sec:"))?
        .trim()
        .parse()
        .ok()?;
    let p50 = text
        .lines()
        .find_map(|line| line.trim().strip_prefix("50%"))
        .map(|p| p.trim().to_owned())
        .unwrap_or_default();
    let non_2xx = text
        .lines()
        .find(|line| line.contains("Non-2xx"))
        .map(|line| format!(" ({})", line.trim()))
        .unwrap_or_default();
    Some((rate, format!("p50 {p50}{non_2xx}")))
}

fn has_wrk() -> bool {
    Command::new("wrk").arg("--version").output().is_ok()
}

fn main() {
    let full = std::env::args().any(|arg| arg == "--bench");
    let count = if full { 10_000 } else { 200 };
    let candidates = candidates(count);
    let body =
        serde_json::to_vec(&json!({"candidates": candidates, "solver": {"method": "exact"}}))
            .expect("a body");
    println!(
        "batch: {count} random 4-contact candidates, {} bytes",
        body.len()
    );

    // 1. In-process, on core 0 (where the server's one worker will run).
    pin_to(0);
    let (scan, whole) = body_reading(&body);
    println!(
        "reading the body in-process: scanned in 64 KiB pieces {:.2} ms ({:.0} MB/s); parsed whole into values {:.2} ms",
        scan * 1e3,
        body.len() as f64 / scan / 1e6,
        whole * 1e3
    );
    let per_candidate = in_process(&candidates);
    let single_body = {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper-ex1-iso.json");
        let problem: Value =
            serde_json::from_str(&std::fs::read_to_string(path).expect("the example"))
                .expect("JSON");
        serde_json::to_vec(&json!({"problem": problem, "solver": {"method": "exact"}}))
            .expect("a body")
    };
    let per_single = in_process_single(&single_body);
    println!(
        "in-process: {:.1} µs per candidate ({:.0}/s on one core); paper-ex1-iso /v1/solve work {:.1} µs ({:.0}/s)",
        per_candidate * 1e6,
        1.0 / per_candidate,
        per_single * 1e6,
        1.0 / per_single
    );

    // 2. The batch over HTTP: one worker on core 0, the client on core 1.
    let flags = ServerFlags::default()
        .set("--workers", 1)
        .set("--queue", 256)
        .set("--max-connections", 1024);
    let server = Server::spawn(&flags);
    pin_to(1);
    report_batch("1 worker, core 0", &server, &body, count, per_candidate, 1);

    // 3. The same candidates as single solves, by wrk on core 1.
    let scratch =
        std::env::temp_dir().join(format!("grasp-force-bench-batch-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch dir");
    if full && has_wrk() {
        let bodies = scratch.join("bodies.ndjson");
        let mut file = std::fs::File::create(&bodies).expect("a bodies file");
        for candidate in &candidates {
            let request = json!({"problem": candidate, "solver": {"method": "exact"}});
            writeln!(file, "{request}").expect("write a body");
        }
        let cycle = scratch.join("cycle.lua");
        std::fs::write(
            &cycle,
            format!(
                "local bodies = {{}}\nfor line in io.lines(\"{}\") do bodies[#bodies + 1] = line end\n\
                 local i = 0\nwrk.method = \"POST\"\nwrk.headers[\"Content-Type\"] = \"application/json\"\n\
                 request = function()\n  i = i % #bodies + 1\n  return wrk.format(nil, \"/v1/solve\", nil, bodies[i])\nend\n",
                bodies.display()
            ),
        )
        .expect("a lua script");
        for connections in [4, 16, 64] {
            if let Some((rate, latency)) = wrk(&server.url("/"), &cycle, connections, 10) {
                println!(
                    "single /v1/solve of the same candidates, wrk {connections} connections: {rate:.0}/s, {latency}; \
                     HTTP / in-process = {:.2}",
                    rate * per_candidate
                );
            }
        }
        let one = scratch.join("one.lua");
        let escaped = String::from_utf8(single_body.clone())
            .expect("UTF-8")
            .replace('\\', "\\\\")
            .replace('"', "\\\"");
        std::fs::write(
            &one,
            format!(
                "wrk.method = \"POST\"\nwrk.headers[\"Content-Type\"] = \"application/json\"\nwrk.body = \"{escaped}\"\n\
                 request = function() return wrk.format(nil, \"/v1/solve\") end\n"
            ),
        )
        .expect("a lua script");
        for connections in [4, 16, 64] {
            if let Some((rate, latency)) = wrk(&server.url("/"), &one, connections, 10) {
                println!(
                    "paper-ex1-iso /v1/solve, wrk {connections} connections: {rate:.0}/s, {latency}; \
                     HTTP / in-process = {:.2}",
                    rate * per_single
                );
            }
        }
    } else if full {
        println!("wrk not installed: no single-request figures (apt-get install -y wrk)");
    }
    drop(server);

    // 4. Two workers on both cores (the client mostly waits).
    unpin();
    let server = Server::spawn(&flags.set("--workers", 2));
    report_batch(
        "2 workers, both cores",
        &server,
        &body,
        count,
        per_candidate,
        2,
    );
    drop(server);
    let _ = std::fs::remove_dir_all(&scratch);
}

/// Batches of the full size timed per server, after a small one that warms it.
const BATCH_RUNS: usize = 7;

fn report_batch(
    label: &str,
    server: &Server,
    body: &[u8],
    count: usize,
    per_candidate: f64,
    workers: usize,
) {
    // A first, smaller batch warms the server (allocator, connection setup).
    let warm = count.min(200);
    let warm_body = {
        let value: Value = serde_json::from_slice(body).expect("JSON");
        let some: Vec<Value> = value["candidates"].as_array().expect("candidates")[..warm].to_vec();
        serde_json::to_vec(&json!({"candidates": some, "solver": {"method": "exact"}}))
            .expect("a body")
    };
    run_batch(server, &warm_body, warm);
    let runs: Vec<BatchRun> = (0..BATCH_RUNS)
        .map(|_| run_batch(server, body, count))
        .collect();
    for run in &runs {
        let rate = run.candidates as f64 / run.total.as_secs_f64();
        println!(
            "batch, {label}: {} candidates ({} scored, {:.1} MB) in {:.1} ms = {rate:.0}/s; \
             HTTP / (in-process x {workers}) = {:.2}; first result {:.2} ms after the first byte, {} after the last; \
             server RSS {} -> peak {} KiB",
            run.candidates,
            run.scored,
            run.body_bytes as f64 / 1e6,
            run.total.as_secs_f64() * 1e3,
            rate * per_candidate / workers as f64,
            run.first_from_start.as_secs_f64() * 1e3,
            run.first_from_sent
                .map(|d| format!("{:.2} ms", d.as_secs_f64() * 1e3))
                .unwrap_or_else(|| "before it".into()),
            run.rss_before_kib,
            run.rss_peak_kib,
        );
    }
    let mut after_last: Vec<f64> = runs
        .iter()
        .filter_map(|run| run.first_from_sent)
        .map(|d| d.as_secs_f64() * 1e3)
        .collect();
    after_last.sort_by(f64::total_cmp);
    if let (Some(first), Some(worst)) = (runs.first(), after_last.last()) {
        println!(
            "batch, {label}: first result after the last byte over {} batches: median {:.2} ms, worst {worst:.2} ms (the first batch, into a new buffer: {})",
            after_last.len(),
            after_last[after_last.len() / 2],
            first
                .first_from_sent
                .map(|d| format!("{:.2} ms", d.as_secs_f64() * 1e3))
                .unwrap_or_else(|| "before it".into()),
        );
    }
    let _ = std::io::stdout().flush();
}
