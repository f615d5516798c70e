//! grasp-force: the contact forces a multi-fingered gripper must apply to hold an object.
//!
//! The library is the whole solver core, with no HTTP or async in it: [`model`] parses
//! and validates problems, [`grasp`] builds the grasp matrix, [`check`] computes the
//! residuals every answer carries, [`exact`] certifies the optimum with a second-order
//! cone solve, and [`ep`] is the paper's Evolutionary Programming solver. [`solve`] runs
//! whichever method a request asks for.

pub mod check;
pub mod ep;
pub mod error;
pub mod exact;
#[doc(hidden)]
pub mod fuzzing;
pub mod grasp;
pub mod model;
pub mod parse;
pub mod request;
pub mod scale;
pub mod scenario;
pub mod solution;
mod solve;

pub use error::{InputError, SolveError};
pub use model::{Load, Problem};
pub use request::{Request, SolverConfig};
pub use solution::{Solution, Status};
pub use solve::solve;
pub mod server;
