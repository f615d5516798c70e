//! The `grasp-force` command line: `solve` a problem file, or `serve` the HTTP API.
//! A thin layer: it parses flags, reads input, and hands everything to the library.

use std::io::{Read, Write};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use grasp_force::ep::{GenerationRecord, Observer};
use grasp_force::parse;
use grasp_force::request::{Encoding, FrictionModel, Method, Objective, PYRAMID_SIDES};

#[derive(Parser)]
#[command(
    name = "grasp-force",
    version,
    about = "Contact forces for a multi-fingered gripper"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a problem (or a request) from FILE, `-` for stdin; prints the Solution JSON.
    Solve(SolveArgs),
    /// Run the HTTP service.
    Serve(Box<grasp_force::server::ServeArgs>),
}

/// `grasp-force solve`: every flag overrides the same field of the request's `solver`
/// block; the EP fields without a flag (population, max_population, max_evaluations,
/// mutation_scale, fitness_window, step_size, weights) are set in the request file.
#[derive(Args)]
#[command(
    after_help = "FILE holds a problem, or a request {\"problem\": ..., \"solver\": ...} whose \
                  solver block sets any field of the API's (README, \"Request JSON\"). The \
                  Solution JSON goes to stdout; bad input is named by its field path on \
                  stderr, with exit code 2."
)]
struct SolveArgs {
    /// A problem or a request (`{"problem": ..., "solver": ...}`); `-` reads stdin.
    file: String,
    /// The solver [default: exact, or the request's].
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// The norm minimised [default: total, or the request's].
    #[arg(long, value_enum)]
    objective: Option<Objective>,
    /// The exact solver's friction model: `cone`, the exact Coulomb cone, or
    /// `pyramid:M`, an inscribed M-sided pyramid, 3 <= M <= 64 [default: cone].
    #[arg(long, value_name = "cone|pyramid:M", value_parser = parse_friction_model)]
    friction_model: Option<FrictionModel>,
    /// EP: how a string encodes the forces [default: dual for objective total,
    /// null_space for normal].
    #[arg(long, value_enum)]
    encoding: Option<Encoding>,
    /// EP: the random seed; the same seed gives the same answer unless the time limit
    /// stops the run [default: 444300620656, "grasp" in ASCII].
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// EP: stop after N generations (status `generation_limit`) [default: 5000; the
    /// service's default is its --max-generations, 100000].
    #[arg(long, value_name = "N")]
    max_generations: Option<u64>,
    /// EP: stop after this many milliseconds of wall time (status `time_limit`)
    /// [default: no limit].
    #[arg(long, value_name = "MS")]
    time_limit_ms: Option<u64>,
    /// EP: write one JSON line per generation to stderr (generation, evaluations,
    /// population, best_energy, best_norm, best_normal_norm, violation, elapsed_ms).
    #[arg(long)]
    progress: bool,
}

fn parse_friction_model(text: &str) -> Result<FrictionModel, String> {
    if text == "cone" {
        return Ok(FrictionModel::Cone);
    }
    let sides = text
        .strip_prefix("pyramid:")
        .and_then(|sides| sides.parse::<u32>().ok())
        .ok_or_else(|| "expected `cone` or `pyramid:M`".to_owned())?;
    if !PYRAMID_SIDES.contains(&sides) {
        return Err(format!(
            "a pyramid needs between {} and {} sides",
            PYRAMID_SIDES.start(),
            PYRAMID_SIDES.end()
        ));
    }
    Ok(FrictionModel::Pyramid(sides))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve(args) => solve(args),
        Command::Serve(args) => grasp_force::server::run_cli(*args),
    }
}

fn read_input(file: &str) -> std::io::Result<Vec<u8>> {
    if file == "-" {
        let mut bytes = Vec::new();
        std::io::stdin().read_to_end(&mut bytes)?;
        Ok(bytes)
    } else {
        std::fs::read(file)
    }
}

fn solve(args: SolveArgs) -> ExitCode {
    let bytes = match read_input(&args.file) {
        Ok(bytes) => bytes,
        Err(error) => {
            eprintln!("cannot read {}: {error}", args.file);
            return ExitCode::from(2);
        }
    };
    let (mut request, mut solver) =
        match parse::request_or_problem_with_input(&bytes, grasp_force::model::MAX_CONTACTS) {
            Ok(parsed) => parsed,
            Err(error) => {
                eprintln!("{}: {error}", args.file);
                return ExitCode::from(2);
            }
        };
    solver.method = args.method.or(solver.method);
    solver.objective = args.objective.or(solver.objective);
    solver.friction_model = args.friction_model.or(solver.friction_model);
    solver.encoding = args.encoding.or(solver.encoding);
    solver.seed = args.seed.or(solver.seed);
    solver.max_generations = args.max_generations.or(solver.max_generations);
    solver.time_limit_ms = args.time_limit_ms.or(solver.time_limit_ms);
    request.solver = match grasp_force::SolverConfig::from_input(&solver, "solver") {
        Ok(config) => config,
        Err(error) => {
            eprintln!("{error}");
            return ExitCode::from(2);
        }
    };
    // One JSON line per EP generation on stderr, or nothing.
    let mut progress = |record: &GenerationRecord| {
        let line = serde_json::to_string(record).unwrap_or_default();
        let _ = writeln!(std::io::stderr(), "{line}");
    };
    let observer: &mut dyn Observer = if args.progress {
        &mut progress
    } else {
        &mut ()
    };
    let result = grasp_force::solve_observed(&request, observer);
    match result {
        Ok(solution) => match serde_json::to_string_pretty(&solution) {
            Ok(json) => print_solution(&json),
            Err(error) => {
                eprintln!("cannot write the solution: {error}");
                ExitCode::FAILURE
            }
        },
        Err(error) => {
            eprintln!("{error}");
            ExitCode::FAILURE
        }
    }
}

/// Writes the Solution to stdout. A reader that has gone (`grasp-force solve ... | head`)
/// is not an error of the solve: the command exits quietly, as `println!` would not (it
/// panics on a broken pipe).
fn print_solution(json: &str) -> ExitCode {
    let mut stdout = std::io::stdout().lock();
    match writeln!(stdout, "{json}").and_then(|()| stdout.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("cannot write the solution: {error}");
            ExitCode::FAILURE
        }
    }
}
