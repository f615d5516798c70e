//! The `grasp-force` command line: `solve` a problem file, `watch` a job on a server, or
//! `serve` the HTTP API. A thin layer: it parses flags, reads input, and hands everything
//! to the library; the subcommands' own code is in `cli/`.

mod cli;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    Solve(cli::solve::SolveArgs),
    /// Score many candidate grasps from FILE (a JSON array, a batch request, or NDJSON;
    /// `-` for stdin); prints one NDJSON result a line, then the ranking.
    Score(cli::score::ScoreArgs),
    /// Follow a job on a server live, until it ends; prints its final Solution JSON.
    Watch(cli::watch::WatchArgs),
    /// Run the HTTP service.
    Serve(Box<grasp_force::server::ServeArgs>),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve(args) => cli::solve::solve(args),
        Command::Watch(args) => cli::watch::watch(args),
        Command::Score(args) => cli::score::score(args),
        Command::Serve(args) => grasp_force::server::run_cli(*args),
    }
}
