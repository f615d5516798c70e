//! Time and memory of one EP request, phase by phase: building the run (encoding,
//! strategy, initial population), a few generations stepped by hand (their mean time),
//! and the answer (final repair and exact reference solve); then the process's peak
//! resident set (`VmHWM`). BENCHMARKS.md, "Long strings", records its figures for
//! `tests/repros/heavy-dual.json` (256 contacts x 32 joints, dual encoding).
//!
//! Run: `cargo run --release --example ep_footprint -- tests/repros/heavy-dual.json [generations]`
//! (Linux: the peak is read from /proc/self/status).

use std::time::Instant;

use grasp_force::ep::Run;
use grasp_force::request::{Request, RequestInput};
use grasp_force::solution::Status;

fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|line| line.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "tests/repros/heavy-dual.json".to_owned());
    let generations: u64 = args.next().map_or(5, |text| text.parse().expect("a count"));
    let text = std::fs::read_to_string(&path).expect("a request body");
    let input: RequestInput = serde_json::from_str(&text).expect("a request");
    let mut request = Request::from_input(&input, usize::MAX).expect("a valid request");
    // Measure whole generations: no wall-time limit here.
    if let grasp_force::request::MethodConfig::Ep(settings) = &mut request.solver.method {
        settings.time_limit = None;
    }
    let settings = request.solver.ep().expect("an EP request").clone();
    let started = Instant::now();
    let mut run = Run::new(&request.problem, request.solver.objective, &settings);
    let built = started.elapsed();
    println!(
        "{path}: {} contacts, encoding {:?}, population {}, max_population {}",
        request.problem.contacts().len(),
        run.settings().encoding,
        run.settings().population,
        run.settings().max_population,
    );
    println!(
        "build (initial population included): {:.1} ms; peak RSS {:?} KiB",
        built.as_secs_f64() * 1e3,
        peak_rss_kib()
    );
    let stepping = Instant::now();
    for _ in 0..generations {
        run.step();
    }
    let per_generation = stepping.elapsed().as_secs_f64() * 1e3 / generations.max(1) as f64;
    println!(
        "{generations} generations: {per_generation:.1} ms each; peak RSS {:?} KiB",
        peak_rss_kib()
    );
    let answering = Instant::now();
    let solution = run.answer(Status::TimeLimit).expect("an answer");
    println!(
        "answer (repair + exact reference): {:.1} ms, feasible {}, gap {:?}; peak RSS {:?} KiB",
        answering.elapsed().as_secs_f64() * 1e3,
        solution.feasible,
        solution.optimum.map(|optimum| optimum.gap),
        peak_rss_kib()
    );
    // The reference is cached now: what a cancelled run's answer costs beyond it.
    let cancelling = Instant::now();
    run.answer(Status::Cancelled).expect("an answer");
    println!(
        "a cancelled run's answer, reference cached: {:.1} ms",
        cancelling.elapsed().as_secs_f64() * 1e3
    );
}
