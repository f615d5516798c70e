//! `grasp-force score`: many candidate grasps from a file (a JSON array of problems, a
//! batch request `{"candidates": [...], "solver": ...}` as `POST /v1/batch` takes it,
//! or NDJSON, one problem a line), scored on `--jobs` threads with the library's batch
//! code ([`grasp_force::batch`]), one NDJSON result a line on stdout as each finishes,
//! and a closing line with the ranking, the summary and `elapsed_ms`: the same lines
//! the service streams.

use std::io::Write;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use clap::Args;
use grasp_force::batch::{self, BatchSettings, CandidateResult, RankBy, Summary};
use grasp_force::budget::Budget;
use grasp_force::intake::SolverIntake;
use grasp_force::quality::{Family, Measure};
use grasp_force::request::{SolverConfig, SolverInput};
use serde::Deserialize;

use super::solve::{MethodFlags, read_input};

#[derive(Args)]
#[command(
    after_help = "FILE holds the candidates: a JSON array of problems, a batch request \
                  {\"candidates\": [...], \"solver\": ..., \"measures\": ..., \"loads\": ..., \
                  \"rank_by\": ..., \"epsilon_tolerance\": ...} as POST /v1/batch takes it (flags override its fields), \
                  or NDJSON, one problem a line. One JSON result a line goes to stdout as \
                  each candidate finishes (`index` says which), then a line with the \
                  ranking and the summary. A bad candidate is a result with an `error` \
                  naming its field (candidates[3].contacts[1].normal); a file that is not \
                  candidates exits with code 2."
)]
pub struct ScoreArgs {
    /// The candidates; `-` reads stdin.
    file: String,
    /// Threads scoring candidates [default: the number of cores].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    #[command(flatten)]
    method: MethodFlags,
    /// Grasp-quality measures to compute, comma-separated: force_closure, load_margin,
    /// friction_margin, worst_case, epsilon_l1, epsilon_linf (docs/quality.md defines
    /// them).
    #[arg(long, value_delimiter = ',', value_parser = parse_measure)]
    measures: Vec<Measure>,
    /// The loads of `worst_case`: a file holding a JSON array of loads.
    #[arg(long, value_name = "FILE")]
    loads: Option<String>,
    /// What the ranking sorts by: norm, normal_norm, load_margin, friction_margin,
    /// worst_case, force_closure, epsilon_l1, epsilon_linf [default: norm, or the
    /// file's].
    #[arg(long, value_parser = parse_rank_by)]
    rank_by: Option<RankBy>,
    /// Each result carries its contact forces.
    #[arg(long)]
    forces: bool,
    /// The largest relative width (upper - lower) / upper of the epsilon measures'
    /// certified brackets, from 1e-6 to 1e-3 [default: 1e-3, or the file's].
    #[arg(long, value_name = "WIDTH")]
    epsilon_tolerance: Option<f64>,
}

fn parse_measure(text: &str) -> Result<Measure, String> {
    serde_json::from_value(serde_json::Value::String(text.to_owned()))
        .map_err(|_| format!("`{text}` is not a measure: {}", Measure::NAMES.join(", ")))
}

fn parse_rank_by(text: &str) -> Result<RankBy, String> {
    serde_json::from_value(serde_json::Value::String(text.to_owned()))
        .map_err(|_| format!("`{text}` is not a ranking: {}", RankBy::NAMES.join(", ")))
}

/// A batch request as a file may hold it (the service's envelope).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope {
    candidates: Vec<serde_json::Value>,
    #[serde(default)]
    solver: SolverInput,
    #[serde(default)]
    measures: Vec<Measure>,
    #[serde(default)]
    loads: Option<Vec<serde_json::Value>>,
    #[serde(default)]
    rank_by: Option<RankBy>,
    #[serde(default)]
    forces: bool,
    #[serde(default)]
    epsilon_tolerance: Option<f64>,
}

/// The candidates of `bytes`, in whichever of the three forms they come.
fn read_candidates(bytes: &[u8]) -> Result<Envelope, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "the file is not UTF-8".to_owned())?;
    let trimmed = text.trim_start();
    if trimmed.starts_with('[') {
        let candidates: Vec<serde_json::Value> =
            serde_json::from_str(text).map_err(|error| format!("not a JSON array: {error}"))?;
        return Ok(Envelope::of(candidates));
    }
    // One object: a batch request. Several lines of objects: NDJSON.
    if let Ok(value) = serde_json::from_str::<serde_json::Value>(text) {
        if value.get("candidates").is_some() {
            return grasp_force::parse::from_value::<Envelope>(&value, "")
                .map_err(|error| error.to_string());
        }
        return Ok(Envelope::of(vec![value]));
    }
    let candidates = text
        .lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(number, line)| {
            serde_json::from_str(line)
                .map_err(|error| format!("line {}: not a JSON object: {error}", number + 1))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Envelope::of(candidates))
}

impl Envelope {
    fn of(candidates: Vec<serde_json::Value>) -> Envelope {
        Envelope {
            candidates,
            solver: SolverInput::default(),
            measures: Vec::new(),
            loads: None,
            rank_by: None,
            forces: false,
            epsilon_tolerance: None,
        }
    }
}

pub fn score(args: ScoreArgs) -> ExitCode {
    match run(args) {
        Ok(code) => code,
        Err(message) => {
            eprintln!("{message}");
            ExitCode::from(2)
        }
    }
}

fn run(args: ScoreArgs) -> Result<ExitCode, String> {
    let bytes =
        read_input(&args.file).map_err(|error| format!("cannot read {}: {error}", args.file))?;
    // From the input read, as the service counts from the body read.
    let started = std::time::Instant::now();
    let mut envelope =
        read_candidates(&bytes).map_err(|error| format!("{}: {error}", args.file))?;
    if envelope.candidates.is_empty() {
        return Err(format!("{}: no candidates", args.file));
    }
    let mut solver = std::mem::take(&mut envelope.solver);
    args.method.apply(&mut solver);
    // No server's limits here: the caller's own machine.
    let solver = SolverIntake::unlimited(
        SolverConfig::from_input(&solver, "solver").map_err(|error| error.to_string())?,
    );
    let loads = match &args.loads {
        Some(file) => {
            let bytes = read_input(file).map_err(|error| format!("cannot read {file}: {error}"))?;
            Some(
                serde_json::from_slice::<Vec<serde_json::Value>>(&bytes)
                    .map_err(|error| format!("{file}: expected a JSON array of loads: {error}"))?,
            )
        }
        None => envelope.loads.take(),
    };
    let measures = if args.measures.is_empty() {
        std::mem::take(&mut envelope.measures)
    } else {
        args.measures.clone()
    };
    let settings = BatchSettings::new(
        solver,
        measures,
        loads.as_deref(),
        args.rank_by.or(envelope.rank_by),
        args.forces || envelope.forces,
    )
    .and_then(|settings| {
        settings.with_epsilon_tolerance(args.epsilon_tolerance.or(envelope.epsilon_tolerance))
    })
    .map_err(|error| error.to_string())?;
    let threads = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .clamp(1, envelope.candidates.len());
    Ok(score_all(&envelope.candidates, &settings, threads, started))
}

/// Scores on `threads` threads, each taking the next candidate not yet taken; this
/// thread writes each result as it comes, then the closing line.
fn score_all(
    candidates: &[serde_json::Value],
    settings: &BatchSettings,
    threads: usize,
    started: std::time::Instant,
) -> ExitCode {
    let next = AtomicUsize::new(0);
    let (sender, results) = mpsc::sync_channel::<CandidateResult>(256);
    let mut summary = Summary {
        candidates: candidates.len(),
        ..Summary::default()
    };
    let mut keys = Vec::new();
    let written = std::thread::scope(|scope| {
        for _ in 0..threads {
            let sender = sender.clone();
            let next = &next;
            scope.spawn(move || {
                let mut family = Family::default();
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some(candidate) = candidates.get(index) else {
                        return;
                    };
                    let result =
                        batch::score(candidate, index, settings, &mut family, &Budget::UNLIMITED);
                    if sender.send(result).is_err() {
                        return;
                    }
                }
            });
        }
        drop(sender);
        let mut stdout = std::io::stdout().lock();
        for result in results {
            summary.add(&result);
            if let Some(key) = result.rank_key(settings.rank_by) {
                keys.push((key, result.index));
            }
            if write_line(&mut stdout, &result).is_err() {
                // The reader has gone (`| head`): stop the others at their next
                // candidate by skipping the rest.
                next.store(candidates.len(), Ordering::Relaxed);
                return false;
            }
        }
        true
    });
    if !written {
        return ExitCode::SUCCESS;
    }
    let closing = Closing {
        ranking: batch::rank_keys(keys),
        summary,
        elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
    };
    let mut stdout = std::io::stdout().lock();
    match write_line(&mut stdout, &closing).and_then(|()| stdout.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("cannot write the results: {error}");
            ExitCode::FAILURE
        }
    }
}

/// The closing line: the service's, field for field and in its order.
#[derive(serde::Serialize)]
struct Closing {
    ranking: Vec<usize>,
    summary: Summary,
    elapsed_ms: f64,
}

fn write_line(out: &mut impl Write, value: &impl serde::Serialize) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, value).map_err(std::io::Error::from)?;
    out.write_all(b"\n")
}
