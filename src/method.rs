//! What a request asks of a solver: the method, the objective it minimises, the exact
//! solver's friction model and the EP's encoding. Plain enums that every solver module and the answer
//! share, so that none of them depends on the request module for them.

use serde::{Deserialize, Serialize};

/// Which solver to run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "server",
    derive(clap::ValueEnum),
    value(rename_all = "snake_case")
)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The certified second-order cone solve: Newton steps on the dual (objective
    /// `total`, friction cones), else the structured interior-point solver, with
    /// Clarabel as the fallback where our checks do not certify its answer.
    #[default]
    Exact,
    /// The paper's Evolutionary Programming solver.
    Ep,
}

/// What "as small as possible" means.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "server",
    derive(clap::ValueEnum),
    value(rename_all = "snake_case")
)]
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

/// The set each contact force must lie in: the friction model's (the request's
/// choice), or one of the two limits a friction-margin search checks directly: no
/// friction at all (the force along the normal only, `r_t = 0`, `r_n >= 0`) and
/// unlimited friction (the half-space `r_n >= 0`, any tangential force). The limits
/// are internal to the library; a request chooses only the [`FrictionModel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactLaw {
    Friction(FrictionModel),
    Frictionless,
    Unlimited,
}

/// How an EP string encodes a grasp.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "server",
    derive(clap::ValueEnum),
    value(rename_all = "snake_case")
)]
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
