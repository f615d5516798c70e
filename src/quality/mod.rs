//! Grasp-quality measures, computed by the exact solver: what a planner ranks candidate
//! grasps by beyond the force norm. `docs/quality.md` has the definitions in full.
//!
//! - [`force_closure`]: every wrench can be balanced by forces inside the friction
//!   cones (torque limits ignored). The balanceable wrenches `G K` form a convex cone, so
//!   it is all of R^6 exactly when each of the 12 unit wrenches `+-e_k` is in it.
//! - [`load_margin`]: the largest `alpha >= 0` with `alpha w` held inside the cones and
//!   torque limits; one second-order cone program with `alpha` as a variable, its dual a
//!   Farkas direction for every larger multiple.
//! - [`friction_margin`]: the least factor `s >= 0` such that the load is held with every
//!   `mu` (and `gamma`) times `s`; under the cones two bound programs close the bracket
//!   from both sides (`friction_bounds`), a bisection what they leave open.
//! - [`worst_case`]: the largest optimal norm over a list of loads, and which load.
//! - [`epsilon`] (`epsilon_l1`, `epsilon_linf`): the Ferrari-Canny radius of the largest
//!   ball about the origin in the grasp wrench space ([`wrench_space`]), on the true
//!   cones, as a certified bracket: `upper` the closed-form support of a direction,
//!   `lower` a ball proved inside an inner polytope ([`inner_hull`]).
//!
//! Every measure answers with its evidence: brackets whose held end is forces the
//! library's residual checks passed and whose other end is a Farkas certificate
//! [`crate::certify`] accepted, to the exact solver's own standards. A measure runs its
//! programs on a [`Family`]: the structured solver's workspace first, then
//! persistent Clarabel solvers that are updated rather than rebuilt between programs
//! of one shape (the loads of a list, the steps of a search, the candidates of a
//! batch); it obeys a [`Budget`] as [`crate::exact::solve`] within a budget
//! does, and fails only as a solve does ([`SolveError`]).

mod closure;
mod closure_dual;
pub mod epsilon;
mod friction_bounds;
mod friction_margin;
pub mod inner_hull;
mod load_margin;
mod reported;
mod worst_case;
pub mod wrench_space;

use serde::{Deserialize, Serialize};

pub use self::closure::{
    Direction, ForceClosure, UnitWrench, force_closure, force_closure_by_exact_solves,
};
pub use self::epsilon::{
    EPSILON_TOLERANCE, EPSILON_TOLERANCE_MIN, Epsilon, EpsilonStatus, epsilon,
};
pub use self::friction_margin::{
    FRICTION_FACTOR_CAP, FRICTION_FACTOR_FLOOR, FRICTION_TOLERANCE, FrictionMargin, FrictionStatus,
    friction_margin,
};
pub use self::load_margin::{LeastMultiple, LoadMargin, MarginStatus, load_margin};
pub use self::worst_case::{WorstCase, worst_case};
pub use self::wrench_space::{ForceBound, WrenchSpace};
use crate::budget::Budget;
use crate::error::SolveError;
pub use crate::exact::Family;
use crate::method::{FrictionModel, Objective};
use crate::model::{Load, Problem};

/// A measure a request can ask for, by its JSON name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    ForceClosure,
    LoadMargin,
    FrictionMargin,
    WorstCase,
    EpsilonL1,
    EpsilonLinf,
}

impl Measure {
    /// Every measure's JSON name.
    pub const NAMES: [&'static str; 6] = [
        "force_closure",
        "load_margin",
        "friction_margin",
        "worst_case",
        "epsilon_l1",
        "epsilon_linf",
    ];
}

/// One candidate's measures, as a batch answer carries them: each present when asked
/// for.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_closure: Option<ForceClosure>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_margin: Option<LoadMargin>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_margin: Option<FrictionMargin>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_case: Option<WorstCase>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon_l1: Option<Epsilon>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon_linf: Option<Epsilon>,
}

/// What the measures of one candidate are computed with, beside its grasp.
#[derive(Debug, Clone, Copy)]
pub struct ScoreSettings<'a> {
    /// The loads of [`worst_case`] (an error names `loads` when it is asked for
    /// without one).
    pub loads: &'a [Load],
    /// The norm `worst_case` ranks by.
    pub objective: Objective,
    /// The cones of every measure but the epsilons (which are on the true cones).
    pub friction_model: FrictionModel,
    /// The relative width the epsilons' brackets are searched to.
    pub epsilon_tolerance: f64,
}

/// Computes the `measures` of one candidate on `family` (reused across them, and across
/// candidates when the caller keeps it); `loads` is the list [`worst_case`] needs (an
/// error names `loads` when it is asked for without one). `objective` is the norm
/// `worst_case` ranks by, `friction_model` the cones every measure but the epsilons
/// uses; the epsilons' brackets are searched to [`EPSILON_TOLERANCE`]
/// ([`score_with`] sets it).
pub fn score(
    family: &mut Family,
    problem: &Problem,
    measures: &[Measure],
    loads: &[Load],
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<Scores, SolveError> {
    let settings = ScoreSettings {
        loads,
        objective,
        friction_model,
        epsilon_tolerance: EPSILON_TOLERANCE,
    };
    score_with(family, problem, measures, &settings, budget)
}

/// [`score`] with every setting in `settings`.
pub fn score_with(
    family: &mut Family,
    problem: &Problem,
    measures: &[Measure],
    settings: &ScoreSettings,
    budget: &Budget,
) -> Result<Scores, SolveError> {
    let ScoreSettings {
        loads,
        objective,
        friction_model,
        epsilon_tolerance,
    } = *settings;
    let mut scores = Scores::default();
    for measure in measures {
        match measure {
            Measure::ForceClosure if scores.force_closure.is_none() => {
                scores.force_closure =
                    Some(force_closure(family, problem, friction_model, budget)?);
            }
            Measure::LoadMargin if scores.load_margin.is_none() => {
                scores.load_margin = Some(load_margin(family, problem, friction_model, budget)?);
            }
            Measure::FrictionMargin if scores.friction_margin.is_none() => {
                scores.friction_margin =
                    Some(friction_margin(family, problem, friction_model, budget)?);
            }
            Measure::WorstCase if scores.worst_case.is_none() => {
                scores.worst_case = Some(worst_case(
                    family,
                    problem,
                    loads,
                    objective,
                    friction_model,
                    budget,
                )?);
            }
            Measure::EpsilonL1 if scores.epsilon_l1.is_none() => {
                scores.epsilon_l1 = Some(epsilon(
                    family,
                    problem,
                    ForceBound::Total,
                    epsilon_tolerance,
                    budget,
                )?);
            }
            Measure::EpsilonLinf if scores.epsilon_linf.is_none() => {
                scores.epsilon_linf = Some(epsilon(
                    family,
                    problem,
                    ForceBound::EachContact,
                    epsilon_tolerance,
                    budget,
                )?);
            }
            _ => {}
        }
    }
    Ok(scores)
}
