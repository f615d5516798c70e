//! `grasp-force solve`: a problem or a request from a file (or stdin), the flags laid
//! over its `solver` block, the Solution JSON on stdout; `--progress` reports the EP's
//! generations on stderr (see [`super::progress`]).

use std::io::Read;
use std::process::ExitCode;

use clap::Args;
use grasp_force::parse;
use grasp_force::request::{
    Encoding, FrictionModel, Method, Objective, PYRAMID_SIDES, SolverInput,
};

use super::progress::{Progress, ProgressMode};
use super::stdout;

/// `grasp-force solve`: every flag overrides the same field of the request's `solver`
/// block; the EP fields without a flag (population, max_population, max_evaluations,
/// mutation_scale, fitness_window, step_size, weights) are set in the request file.
#[derive(Args)]
#[command(
    after_help = "FILE holds a problem, or a request {\"problem\": ..., \"solver\": ...} whose \
                  solver block sets any field of the API's (docs/api.md, \"Request JSON\"). The \
                  Solution JSON goes to stdout; bad input is named by its field path on \
                  stderr, with exit code 2."
)]
pub struct SolveArgs {
    /// A problem or a request (`{"problem": ..., "solver": ...}`); `-` reads stdin.
    file: String,
    #[command(flatten)]
    method: MethodFlags,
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
    /// Stop after this many milliseconds of wall time: the EP answers `time_limit`, an
    /// exact solve it stops has certified nothing and fails [default: no limit].
    #[arg(long, value_name = "MS")]
    time_limit_ms: Option<u64>,
    /// EP: report progress on stderr. `line`: one status line rewritten in place
    /// (generation, best norm, gap to the certified optimum, violation, time), then a
    /// summary; `json`: one JSON line per generation (generation, evaluations,
    /// population, best_energy, best_norm, best_normal_norm, violation, elapsed_ms);
    /// `auto` (a bare `--progress`): `line` when stderr is a terminal, else `json`. The
    /// exact solver has no generations: `line` prints its summary only, `json` nothing.
    #[arg(
        long,
        value_enum,
        value_name = "MODE",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = "auto"
    )]
    progress: Option<ProgressMode>,
    /// With `--progress=json`: write every N-th generation's line only, and always the
    /// last generation's [default: 1, every generation].
    #[arg(long, value_name = "N", requires = "progress", value_parser = clap::value_parser!(u64).range(1..))]
    every: Option<u64>,
}

/// The flags `solve` and `score` share: which solver, which norm, which cones. Each
/// overrides the same field of the file's `solver` block.
#[derive(Args)]
pub(super) struct MethodFlags {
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
}

impl MethodFlags {
    /// Lays the flags given over `solver`.
    pub(super) fn apply(&self, solver: &mut SolverInput) {
        solver.method = self.method.or(solver.method);
        solver.objective = self.objective.or(solver.objective);
        solver.friction_model = self.friction_model.or(solver.friction_model);
    }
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

pub(super) fn read_input(file: &str) -> std::io::Result<Vec<u8>> {
    if file == "-" {
        let mut bytes = Vec::new();
        std::io::stdin().read_to_end(&mut bytes)?;
        Ok(bytes)
    } else {
        std::fs::read(file)
    }
}

pub fn solve(args: SolveArgs) -> ExitCode {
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
    args.method.apply(&mut solver);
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
    let mut progress = Progress::new(
        args.progress,
        args.every.unwrap_or(1),
        request.solver.objective,
    );
    let result = grasp_force::solve_observed(&request, &mut progress);
    progress.finish(result.as_ref().ok());
    match result {
        Ok(solution) => match serde_json::to_string_pretty(&solution) {
            Ok(json) => stdout::print_solution(&json),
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
