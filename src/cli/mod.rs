//! The subcommands' own code: `solve` and its progress display, `score` (many
//! candidates, as the service's batch), and `watch`, which shows a server's job the way
//! `solve --progress` shows a local run. `serve` is the library's
//! (`grasp_force::server::run_cli`).

pub mod score;
pub mod solve;
pub mod watch;

mod figures;
mod live_line;
mod progress;
mod sparkline;
mod standing;
mod stdout;
mod summary;
