//! The library's errors: bad input (always named by its JSON path) and solver failures.

use thiserror::Error;

/// Input that cannot become a valid problem or request. `path` is the JSON path of the
/// offending field (`contacts[2].normal`), empty for the document as a whole.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{}", display_path_message(path, message))]
pub struct InputError {
    pub path: String,
    pub message: String,
}

impl InputError {
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> InputError {
        InputError {
            path: path.into(),
            message: message.into(),
        }
    }
}

fn display_path_message(path: &str, message: &str) -> String {
    if path.is_empty() {
        message.to_owned()
    } else {
        format!("{path}: {message}")
    }
}

/// Everything a solve can fail with.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    #[error(transparent)]
    Input(#[from] InputError),
    /// The numerical solver refused the program it was given: a bug, never the client's fault.
    #[error("the conic solver rejected the program: {0}")]
    Solver(String),
    /// The work was stopped by its budget (see [`crate::budget`]) before it finished.
    #[error("the solve was stopped before it finished: {0}")]
    Stopped(crate::budget::Interrupted),
}
