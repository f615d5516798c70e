//! The command line, run as the real `grasp-force` binary: `solve`, `score`, and
//! `watch` against a served binary. One test binary.
//!
//! New tests of the command line go here, as a module.

#[path = "../server_support/mod.rs"]
mod server_support;

mod cli;
mod cli_score;
mod cli_watch;
