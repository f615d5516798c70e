//! A solve request: a problem plus the `solver` block that says how to solve it.

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::model::{Problem, ProblemInput};

/// Which solver to run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The certified second-order cone solve (Clarabel).
    #[default]
    Exact,
    /// The paper's Evolutionary Programming solver.
    Ep,
}

/// What "as small as possible" means.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Minimise `1/2 r^T r` over all force components (the paper's eq. 7).
    #[default]
    Total,
    /// Minimise the sum of squared normal forces (the norm the paper's tables report).
    Normal,
}

/// How the exact solver models friction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// The exact (possibly orthotropic) Coulomb cone, eq. 4.
    #[default]
    Cone,
    /// An inscribed pyramid with this many sides: the linearised friction of the paper's
    /// LCP baseline. Its answers are feasible for the true cone.
    Pyramid(u32),
}

/// The smallest and largest number of pyramid sides accepted.
pub const PYRAMID_SIDES: std::ops::RangeInclusive<u32> = 3..=64;

/// How an EP string encodes a grasp.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    /// The paper's encoding: one real number per normal force (sec. 3).
    Normal,
    /// Coordinates in the null space of the grasp matrix: equilibrium holds exactly.
    NullSpace,
    /// The Lagrange multipliers of equilibrium and the torque limits (6 + K numbers,
    /// whatever the number of contacts); forces are the cone projections they induce,
    /// corrected onto equilibrium and repaired into the cones. The default for the
    /// objective `total` (`null_space` is for `normal`): measured faster to the optimum
    /// than `null_space` from 6 contacts up (BENCHMARKS.md).
    #[default]
    Dual,
}

/// How the EP sets the deviation of its Gaussian mutation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSize {
    /// The paper's eq. 11: one deviation `C * A` per generation, `A` the average fitness
    /// over the last `M` generations.
    Fitness,
    /// The deviation and the shape of the mutation adapt to the run: a (mu/mu_w,
    /// lambda)-CMA-ES (cumulative step-size adaptation, learned covariance) draws every
    /// offspring; see `ep::mutation::Cma`.
    SelfAdaptive,
}

/// The penalty weights `k1..k5` of the paper's eq. 9.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenaltyWeights {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub k5: f64,
}

/// The `solver` block of a request as it arrives in JSON. Every field is optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverInput {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objective: Option<Objective>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_model: Option<FrictionModel>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding: Option<Encoding>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_generations: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_evaluations: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit_ms: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_population: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mutation_scale: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness_window: Option<usize>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_object",
        skip_serializing_if = "Option::is_none"
    )]
    pub weights: Option<PenaltyWeights>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_size: Option<StepSize>,
}

/// A request as it arrives in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequestInput {
    #[serde(deserialize_with = "crate::parse::object")]
    pub problem: ProblemInput,
    #[serde(default, deserialize_with = "crate::parse::object")]
    pub solver: SolverInput,
}

/// Validated solver settings common to every method; the EP reads its own fields from
/// [`SolverInput`] through `ep::EpSettings`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolverConfig {
    pub method: Method,
    pub objective: Objective,
    pub friction_model: FrictionModel,
    /// The EP fields as sent, validated by [`SolverConfig::from_input`].
    pub input: SolverInput,
}

impl SolverConfig {
    /// Validates a `solver` block; `path` prefixes error paths (`solver`).
    pub fn from_input(input: &SolverInput, path: &str) -> Result<SolverConfig, InputError> {
        let friction_model = input.friction_model.unwrap_or_default();
        if let FrictionModel::Pyramid(sides) = friction_model
            && !PYRAMID_SIDES.contains(&sides)
        {
            return Err(InputError::new(
                crate::model::join_path(path, "friction_model.pyramid"),
                format!(
                    "must be between {} and {} sides; got {sides}",
                    PYRAMID_SIDES.start(),
                    PYRAMID_SIDES.end()
                ),
            ));
        }
        crate::ep::EpSettings::from_input(input, path)?;
        Ok(SolverConfig {
            method: input.method.unwrap_or_default(),
            objective: input.objective.unwrap_or_default(),
            friction_model,
            input: input.clone(),
        })
    }
}

/// A validated solve request.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    pub problem: Problem,
    pub solver: SolverConfig,
}

impl Request {
    pub fn new(problem: Problem, solver: SolverConfig) -> Request {
        Request { problem, solver }
    }

    pub fn from_input(input: &RequestInput, max_contacts: usize) -> Result<Request, InputError> {
        let problem = Problem::from_input_at(&input.problem, max_contacts, "problem")?;
        let solver = SolverConfig::from_input(&input.solver, "solver")?;
        Ok(Request { problem, solver })
    }
}
