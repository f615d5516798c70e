//! The Solution JSON on stdout, the one thing `solve` and `watch` print there.

use std::io::Write;
use std::process::ExitCode;

/// Writes the Solution to stdout. A reader that has gone (`grasp-force solve ... | head`)
/// is not an error of the solve: the command exits quietly, as `println!` would not (it
/// panics on a broken pipe).
pub fn print_solution(json: &str) -> ExitCode {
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
