//! The HTTP service (issue 4). PLACEHOLDER until it lands.

use std::process::ExitCode;

/// `grasp-force serve` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "GRASP_FORCE_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
}

pub fn run_cli(_args: ServeArgs) -> ExitCode {
    eprintln!("the HTTP service is not built yet");
    ExitCode::FAILURE
}
