//! The exact solver: the grasp problem as a second-order cone program, solved by Newton
//! steps on its dual (objective `total`, friction cones), else by the structured
//! interior-point solver, with Clarabel as the fallback and the reference; every answer
//! certified (the optimum) or proved (infeasibility) by our own checks.
//!
//! Clarabel solves `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`. Our `x` is the
//! stacked local contact forces `r` (eq. 7) in scaled units: forces are divided by a
//! force scale and moments by a length scale, so that the program is well conditioned
//! whatever units the client uses. The cones, in order:
//! - a zero cone of 6 rows for the equilibrium `G r = w` (eq. 1);
//! - a nonnegative cone for the joint-torque limits `tau_min <= J^T f <= tau_max` (eq. 2)
//!   and, for the pyramid model, the pyramid's faces;
//! - one 3-dimensional second-order cone per contact for the friction law (eq. 4):
//!   `(r_n, r_t1/mu_1, r_t2/mu_2)` in the Lorentz cone. The orthotropic cone is the
//!   isotropic one with the tangential rows scaled, as eq. 4 is written.
//!
//! When the program is infeasible, a second program finds the closest grasp: the least
//! unbalanced wrench `||G r - w||` over forces inside the cones and torque limits.
//!
//! The files, from the entry point down (none imports one above it): `solve` is the
//! one entry point (the structured path, with Clarabel when our checks do not certify
//! its answer: `fallback`), asked through `options`; `stages` is the certified solve
//! itself: under `total` with cones Newton steps on the dual first (`polish`, no program
//! run when they reach a certified optimum), then tight and standard tolerances, the
//! frame refinement and the polish, each judged as an `attempt`, and `closest` (the
//! closest grasp and what an unsolved program means). `certificate` is the primal-dual
//! answer and its KKT check, `standards` what `optimal` and `infeasible` must prove,
//! `multipliers` reads a program's multipliers for our checks, and `checked` takes a
//! solver's forces into the contact laws before the residual checks.
//! The structured interior-point solver (`structured`) runs the programs first,
//! Clarabel what it leaves. `program` writes the programs (the
//! main and closest ones, and for the quality measures the load-margin program and the
//! friction limits), `clarabel` runs them, `program_alone` runs one for benchmarks and
//! tests, `family` keeps solvers to run related
//! programs on (a [`Family`]), and `feasibility` answers "held or not?" alone, the
//! oracle of the measures' searches; `prepared` is a family's grasp kept for its next
//! load (its program, scaled data and dual, the load written in).

mod attempt;
mod certificate;
mod checked;
mod clarabel;
mod closest;
mod fallback;
mod family;
mod feasibility;
mod multipliers;
mod options;
mod polish;
mod prepared;
mod program;
mod program_alone;
mod solve;
mod stages;
mod standards;
mod structured;

pub use self::certificate::{Certificate, ConicSolver, NEWTON_NOTE, PREPARED_NOTE, WARM_NOTE};
pub(crate) use self::checked::{checked_forces, checked_loads};
pub(crate) use self::clarabel::{Precision, ProgramKind, Runner};
pub use self::fallback::structured_counts;
pub use self::family::{Family, FamilyCounts};
pub(crate) use self::feasibility::Verdict;
pub(crate) use self::multipliers::multipliers_of;
pub use self::options::ExactOptions;
pub use self::program::{Cone, ConicProgram, SparseMatrix};
pub(crate) use self::program::{Extreme, margin_program, world_forces};
pub use self::program_alone::{clarabel_program, main_program_of, newton_program};
pub use self::solve::solve;
pub use self::standards::{INFEASIBILITY_FORCE_BOUND, OPTIMALITY_GAP};
pub use self::structured::{ProgramAnswer, StructuredCounts, StructuredSolver};
// The stage that answered is part of the answer (`Solution::stage`), so it is the
// answer's type: `exact` names it from there, and the answer imports nothing of `exact`.
pub use crate::solution::Stage;
