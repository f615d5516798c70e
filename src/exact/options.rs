//! What an exact solve is asked ([`ExactOptions`]).

use super::certificate::ConicSolver;
use crate::budget::Budget;
use crate::method::{FrictionModel, Objective};

/// What an exact solve is asked: the objective, the friction model, the budget it runs
/// within and the conic solver behind it. `ExactOptions::default()` is the objective
/// `total` with friction cones, no budget, on the structured path.
#[derive(Debug, Clone, Copy)]
pub struct ExactOptions<'a> {
    pub objective: Objective,
    pub friction_model: FrictionModel,
    /// `None`: unlimited. The Newton steps poll it before each step and the
    /// interior-point solvers once per iteration; a solve it stops is
    /// [`SolveError::Stopped`] (nothing was certified; the setup of one program is not
    /// interruptible).
    pub budget: Option<&'a Budget>,
    pub conic_solver: ConicSolver,
}

impl Default for ExactOptions<'_> {
    fn default() -> Self {
        ExactOptions::new(Objective::default(), FrictionModel::default())
    }
}

impl<'a> ExactOptions<'a> {
    /// `objective` under `friction_model`, unlimited, on the structured path.
    pub fn new(objective: Objective, friction_model: FrictionModel) -> Self {
        ExactOptions {
            objective,
            friction_model,
            budget: None,
            conic_solver: ConicSolver::Structured,
        }
    }

    /// The same, within `budget`.
    pub fn within<'b>(self, budget: &'b Budget) -> ExactOptions<'b> {
        ExactOptions {
            objective: self.objective,
            friction_model: self.friction_model,
            budget: Some(budget),
            conic_solver: self.conic_solver,
        }
    }

    /// The same, on `conic_solver` ([`ConicSolver::Clarabel`]: the reference alone).
    pub fn using(self, conic_solver: ConicSolver) -> Self {
        ExactOptions {
            conic_solver,
            ..self
        }
    }
}
