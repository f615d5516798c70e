//! grasp-force: the contact forces a multi-fingered gripper must apply to hold an object.
//!
//! # Layout
//!
//! The solver core has no HTTP or async in it: [`model`] parses and validates problems,
//! [`scale`] holds every measure of a grasp and its load, [`grasp`] builds the grasp
//! matrix, [`check`] computes the residuals every answer carries, [`exact`] certifies the
//! optimum with a second-order cone solve, and [`ep`] is the paper's Evolutionary
//! Programming solver. Beneath them, shared by all: [`cone`] is the law of a contact (the
//! friction cone and the inscribed pyramid, one file a shape behind one trait: excess,
//! projections, the projection's Jacobian, edges and faces, the support function);
//! [`dual`] is the dual function of the grasp problem and its Newton steps, which the
//! EP's `dual` encoding evolves and the exact solver answers or polishes with;
//! [`certify`] turns multipliers into lower bounds and Farkas proofs; [`linalg`] is the
//! small dense Cholesky both Newton systems use; [`numeric`] the stable norm and the
//! saturated numbers JSON can carry; [`method`] the plain choices (method, objective,
//! friction model, encoding) every room names. [`request`] holds a request's validated
//! settings once, [`intake`] admits a request under a server's limits (the one door of
//! a solve, a job and each batch candidate), [`solution`] the answer, and [`solve`] runs
//! whichever [`method`] it asks for; [`batch`] scores many candidate grasps with one set
//! of settings and ranks them; [`budget`] is the deadline and cancellation both solvers
//! obey; [`scenario`] draws
//! seeded random grasps for tests and benchmarks. [`quality`] computes grasp-quality
//! measures (force closure, load and friction margins, the worst case over a list of
//! loads) with the exact solver, on an [`exact::Family`] of persistent solvers.
//!
//! `server` is the HTTP service (`grasp-force serve`): axum on tokio, behind the cargo
//! feature `server`, on by default. Without it (`--no-default-features`) the library
//! builds with none of tokio, axum or hyper.

pub mod batch;
pub mod budget;
pub mod certify;
pub mod check;
pub mod cone;
pub mod dual;
pub mod ep;
pub mod error;
pub mod exact;
#[doc(hidden)]
pub mod fuzzing;
pub mod grasp;
pub mod intake;
pub mod linalg;
pub mod method;
pub mod model;
pub mod numeric;
pub mod parse;
pub mod quality;
pub mod request;
pub mod scale;
pub mod scenario;
pub mod solution;
mod solve;

pub use error::{InputError, SolveError};
pub use model::{Load, Problem};
pub use request::{Request, SolverConfig};
pub use solution::{Solution, Status};
pub use solve::{solve, solve_observed};

#[cfg(feature = "server")]
pub mod server;
