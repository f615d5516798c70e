//! Force closure: every wrench on the object can be balanced by contact forces inside
//! the friction cones, torque limits ignored.
//!
//! The wrenches the contacts can produce are `G K = { G r : r_i in K_i }`, a convex
//! cone (a linear image of a product of cones). A convex cone holding the 12 wrenches
//! `+-e_k` holds their conic hull, which is all of R^6; so closure holds exactly when
//! each of the 12 is balanced, and a certificate that one is not refutes it. The unit
//! wrenches are taken in the grasp's [`Frame`]: a force of one force unit through the
//! centre, or a pure torque of one force unit times the grasp's length, so that the test
//! and its norms are the same in any units and any object frame. (Which wrenches span
//! R^6 does not matter for the verdict, only for the conditioning and for what the
//! per-wrench norms mean.)

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::error::{InputError, SolveError};
use crate::exact::Family;
use crate::method::{FrictionModel, Objective};
use crate::model::{Load, Problem};
use crate::quality::closure_dual::{ClosureDual, UnitAnswer};
use crate::quality::reported::finite;
use crate::scale::Frame;
use crate::solution::{FarkasCertificate, Status};

/// One of the 12 unit wrenches, named as the external load it stands for: `+fx` a force
/// along `+x` through the grasp's centre, `-mz` a pure torque about `-z`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Direction {
    #[serde(rename = "+fx")]
    PlusFx,
    #[serde(rename = "-fx")]
    MinusFx,
    #[serde(rename = "+fy")]
    PlusFy,
    #[serde(rename = "-fy")]
    MinusFy,
    #[serde(rename = "+fz")]
    PlusFz,
    #[serde(rename = "-fz")]
    MinusFz,
    #[serde(rename = "+mx")]
    PlusMx,
    #[serde(rename = "-mx")]
    MinusMx,
    #[serde(rename = "+my")]
    PlusMy,
    #[serde(rename = "-my")]
    MinusMy,
    #[serde(rename = "+mz")]
    PlusMz,
    #[serde(rename = "-mz")]
    MinusMz,
}

impl Direction {
    /// The 12 in order: forces, then torques, each axis `+` then `-`.
    pub const ALL: [Direction; 12] = [
        Direction::PlusFx,
        Direction::MinusFx,
        Direction::PlusFy,
        Direction::MinusFy,
        Direction::PlusFz,
        Direction::MinusFz,
        Direction::PlusMx,
        Direction::MinusMx,
        Direction::PlusMy,
        Direction::MinusMy,
        Direction::PlusMz,
        Direction::MinusMz,
    ];

    /// Its wrench component (0-2 force, 3-5 moment) and sign.
    pub fn component(self) -> (usize, f64) {
        let index = Direction::ALL
            .iter()
            .position(|&direction| direction == self)
            .unwrap_or(0);
        (index / 2, if index % 2 == 0 { 1.0 } else { -1.0 })
    }

    /// The load this direction stands for in `frame`'s units: `None` only when the
    /// frame's units overflow (a force unit times a length beyond f64).
    pub fn load(self, frame: &Frame) -> Option<Load> {
        let (component, sign) = self.component();
        let mut axis = Vector3::zeros();
        if component < 3 {
            axis[component] = sign * frame.force;
            Load::force_at(axis, frame.centre)
        } else {
            axis[component - 3] = sign * frame.force * frame.length;
            Load::pure_torque(axis)
        }
    }
}

/// How one unit wrench fared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitWrench {
    pub direction: Direction,
    /// The exact solve's status: `optimal` (balanced), `infeasible` (certified not) or
    /// `inaccurate` (neither certified).
    pub status: Status,
    /// When balanced: the least `||r||` that balances it, in force units (a planner's
    /// "effort" for this direction; larger is weaker).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norm: Option<f64>,
    /// When not: the checked Farkas certificate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
}

/// The force-closure verdict and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceClosure {
    /// `true` when all 12 unit wrenches are balanced (certified optimal), `false` when
    /// one is certified not to be, `null` when neither could be shown.
    pub holds: Option<bool>,
    /// The unit wrenches certified not balanced.
    pub failed: Vec<Direction>,
    /// The largest `norm` over the 12 when all are balanced: the effort of the weakest
    /// direction (per force unit of wrench).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_norm: Option<f64>,
    /// Each unit wrench, in [`Direction::ALL`] order.
    pub wrenches: Vec<UnitWrench>,
    /// The frame the unit wrenches are in: forces of `force_unit` through `about`,
    /// torques of `force_unit * length`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub about: [f64; 3],
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub length: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub force_unit: f64,
}

/// Whether `problem`'s grasp is force closure under `friction_model`'s cones, its torque
/// limits ignored (its load only sets the force unit).
pub fn force_closure(
    family: &mut Family,
    problem: &Problem,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<ForceClosure, SolveError> {
    closure_with(family, problem, friction_model, budget, Path::DualFirst)
}

/// [`force_closure`] by 12 exact solves alone, without the Newton steps on one dual
/// first: the reference the tests compare it with (`tests/core/quality.rs`) and the
/// baseline of the benchmark.
#[doc(hidden)]
pub fn force_closure_by_exact_solves(
    family: &mut Family,
    problem: &Problem,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<ForceClosure, SolveError> {
    closure_with(family, problem, friction_model, budget, Path::ExactOnly)
}

/// How the unit wrenches are solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    /// Newton steps on one dual of the grasp, the exact solve for what they leave.
    DualFirst,
    /// An exact solve each.
    ExactOnly,
}

fn closure_with(
    family: &mut Family,
    problem: &Problem,
    friction_model: FrictionModel,
    budget: &Budget,
    path: Path,
) -> Result<ForceClosure, SolveError> {
    let frame = Frame::of(problem);
    let free = problem.without_joints();
    let mut wrenches = Vec::with_capacity(Direction::ALL.len());
    // The Newton steps on one dual first (`closure_dual`); what they leave, and every
    // grasp they do not apply to, is solved exactly.
    let mut fast = (path == Path::DualFirst)
        .then(|| ClosureDual::new(&free, frame, friction_model))
        .flatten();
    for direction in Direction::ALL {
        let load = direction.load(&frame).ok_or_else(|| {
            InputError::new(
                "contacts",
                "span a grasp too large for its load's force scale: a unit torque \
                 (force unit times length) is beyond the range of a double",
            )
        })?;
        if let Some(dual) = fast.as_mut()
            && let Some(answer) = dual.solve(load, budget).map_err(SolveError::Stopped)?
        {
            wrenches.push(match answer {
                UnitAnswer::Balanced { norm } => UnitWrench {
                    direction,
                    status: Status::Optimal,
                    norm: finite(norm),
                    certificate: None,
                },
                UnitAnswer::Refuted { certificate } => UnitWrench {
                    direction,
                    status: Status::Infeasible,
                    norm: None,
                    certificate: Some(certificate),
                },
            });
            continue;
        }
        let solution = family.solve_within(
            &free.with_load(load),
            Objective::Total,
            friction_model,
            budget,
        )?;
        wrenches.push(UnitWrench {
            direction,
            status: solution.status,
            norm: (solution.status == Status::Optimal)
                .then(|| finite(solution.norm / frame.force))
                .flatten(),
            certificate: solution
                .closest
                .as_ref()
                .and_then(|closest| closest.certificate)
                .filter(|_| solution.status == Status::Infeasible),
        });
    }
    let failed: Vec<Direction> = wrenches
        .iter()
        .filter(|wrench| wrench.status == Status::Infeasible)
        .map(|wrench| wrench.direction)
        .collect();
    let balanced = wrenches
        .iter()
        .all(|wrench| wrench.status == Status::Optimal);
    let holds = if balanced {
        Some(true)
    } else if !failed.is_empty() {
        Some(false)
    } else {
        None
    };
    let worst_norm = balanced
        .then(|| {
            wrenches
                .iter()
                .filter_map(|wrench| wrench.norm)
                .fold(0.0, f64::max)
        })
        .and_then(finite);
    Ok(ForceClosure {
        holds,
        failed,
        worst_norm,
        wrenches,
        about: [frame.centre.x, frame.centre.y, frame.centre.z],
        length: frame.length,
        force_unit: frame.force,
    })
}
