//! The load margin: how many times its load a grasp holds.
//!
//! The multiples held, `A = { alpha >= 0 : G r = alpha w for some r in K within the
//! torque limits }`, are the projection of a convex set: an interval. Its upper end
//! `alpha* = max A` is one second-order cone program with `alpha` a variable
//! (`exact::margin_program`); unbounded (`null`) when forces that cause no
//! joint torque hold the load, so that every multiple is held (always so without torque
//! limits, if the load is held at all). Zero forces hold the zero multiple whenever
//! `tau_min <= 0 <= tau_max`, so then `A = [0, alpha*]` and `alpha* >= 1` exactly when
//! the grasp holds its load. Torque limits that make a finger push (`tau_min > 0`) can
//! cut the low multiples away too: then the least multiple held is reported as well
//! (`least`), and the load is held exactly when `least <= 1 <= alpha*`.
//!
//! The evidence is a bracket: `lower`, a multiple the program's forces are checked to
//! hold (the library's residual checks on `lower` times the load), and `upper`, a
//! multiple no grasp holds: the program's dual on the equilibrium and torque rows is a
//! Farkas direction `(y, nu)` with `y . w = 1 + z_alpha > 0` whose margin grows with the
//! multiple, `alpha y . w - sum sigma(nu)`, positive past `alpha*`; [`crate::certify`]
//! checks it at `upper` as it checks any infeasibility certificate, to the exact
//! solver's standard (contact forces up to [`crate::exact::INFEASIBILITY_FORCE_BOUND`]
//! times that load's scale). `upper` is tried at `alpha*` plus [`STEPS`] of it in turn;
//! when neither end verifies from the one program, certified feasibility solves at
//! nearby multiples stand in.

use clarabel::solver::SolverStatus as S;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::certify::{Infeasibility, Scaled, infeasibility};
use crate::check::{FEASIBILITY_TOLERANCE, Scales};
use crate::error::SolveError;
use crate::exact::{
    Extreme, Family, INFEASIBILITY_FORCE_BOUND, Precision, ProgramKind, Runner, Verdict,
    checked_forces, margin_program, multipliers_of, world_forces,
};
use crate::method::{ContactLaw, FrictionModel};
use crate::model::Problem;
use crate::scale::Frame;
use crate::solution::{Evidence, FarkasCertificate};

/// The relative distances from the program's optimum at which a bracket end is tried,
/// nearest first: the first that verifies is kept.
pub const STEPS: [f64; 9] = [1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1];

/// What the load margin is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarginStatus {
    /// `value` is the largest multiple held, within the certified `[lower, upper]`.
    Bounded,
    /// Every multiple beyond some point is held (forces that cause no joint torque
    /// hold the load, checked).
    Unbounded,
    /// No multiple `alpha >= 0` is held (torque limits that make fingers push, and a
    /// load they cannot hold at any scale): `certificate` proves it.
    None,
    /// Neither end could be certified; `lower` or `upper` are what was.
    Inaccurate,
}

/// The least multiple held, when torque limits exclude zero forces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeastMultiple {
    /// The least multiple the program found, certified held (`upper`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// No multiple below this is held (`certificate` proves it at this multiple); 0 when
    /// the least multiple is 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// A multiple checked to be held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
}

/// The load margin and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadMargin {
    pub status: MarginStatus,
    /// The largest multiple of the load held (`lower`, the certified end); `null`
    /// unless `bounded`.
    pub value: Option<f64>,
    /// A multiple checked to be held.
    pub lower: Option<f64>,
    /// A multiple no grasp holds: `certificate` proves it.
    pub upper: Option<f64>,
    /// The checked Farkas certificate for `upper` (or, for `none`, for every multiple).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
    /// Present when the torque limits exclude zero forces: the least multiple held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub least: Option<LeastMultiple>,
    /// Conic programs solved (margin programs and feasibility solves).
    pub solves: u32,
}

impl LoadMargin {
    /// An answer with no bracket: unbounded, empty (with its proof) or undecided.
    fn unbracketed(status: MarginStatus, certificate: Option<FarkasCertificate>) -> LoadMargin {
        LoadMargin {
            status,
            value: None,
            lower: None,
            upper: None,
            certificate,
            least: None,
            solves: 0,
        }
    }
}

/// The load margin of `problem` under `friction_model`'s cones and its torque limits.
pub fn load_margin(
    family: &mut Family,
    problem: &Problem,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<LoadMargin, SolveError> {
    let mut search = Search {
        family,
        problem,
        friction_model,
        budget,
        solves: 0,
    };
    if problem.load().is_zero() {
        return search.zero_load();
    }
    let largest = search.extreme(Extreme::Largest)?;
    let mut margin = match largest {
        Found::Bracket { held, beyond } => LoadMargin {
            status: if held.is_some() && beyond.is_some() {
                MarginStatus::Bounded
            } else {
                MarginStatus::Inaccurate
            },
            value: held.filter(|_| beyond.is_some()),
            lower: held,
            upper: beyond.map(|(multiple, _)| multiple),
            certificate: beyond.map(|(_, proof)| proof.into()),
            least: None,
            solves: 0,
        },
        Found::Unbounded => LoadMargin::unbracketed(MarginStatus::Unbounded, None),
        Found::Empty(proof) => LoadMargin::unbracketed(MarginStatus::None, Some(proof.into())),
        Found::Unknown => LoadMargin::unbracketed(MarginStatus::Inaccurate, None),
    };
    let some_multiple_held = matches!(
        margin.status,
        MarginStatus::Bounded | MarginStatus::Unbounded
    );
    if some_multiple_held && !problem.limits_allow_zero_force() {
        margin.least = Some(match search.extreme(Extreme::Least)? {
            Found::Bracket { held, beyond } => LeastMultiple {
                value: held,
                lower: match (held, beyond) {
                    (Some(0.0), _) => Some(0.0),
                    (_, beyond) => beyond.map(|(multiple, _)| multiple),
                },
                upper: held,
                certificate: beyond.map(|(_, proof)| proof.into()),
            },
            _ => LeastMultiple {
                value: None,
                lower: None,
                upper: None,
                certificate: None,
            },
        });
    }
    margin.solves = search.solves;
    Ok(margin)
}

/// What one end of the held multiples came to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Found {
    /// A multiple checked held, and one certified not held beyond it (above the largest,
    /// below the least), with its proof; either may be missing.
    Bracket {
        held: Option<f64>,
        beyond: Option<(f64, Infeasibility)>,
    },
    /// Every large multiple is held (checked).
    Unbounded,
    /// No multiple is held (certified).
    Empty(Infeasibility),
    Unknown,
}

impl Found {
    const COMPLETE: u8 = 2;

    /// How much it shows: both ends of a bracket, or a verdict on every multiple, are
    /// complete; one end of a bracket is half of it.
    fn shown(&self) -> u8 {
        match self {
            Found::Bracket { held, beyond } => {
                u8::from(held.is_some()) + u8::from(beyond.is_some())
            }
            Found::Unknown => 0,
            Found::Unbounded | Found::Empty(_) => Found::COMPLETE,
        }
    }
}

struct Search<'a> {
    family: &'a mut Family,
    problem: &'a Problem,
    friction_model: FrictionModel,
    budget: &'a Budget,
    solves: u32,
}

impl Search<'_> {
    /// A zero load: every multiple is the zero load, held by all or by none.
    fn zero_load(&mut self) -> Result<LoadMargin, SolveError> {
        let verdict = self.verdict(self.problem)?;
        let (status, certificate) = match verdict {
            Verdict::Held(_) => (MarginStatus::Unbounded, None),
            Verdict::NotHeld(proof, _) => (MarginStatus::None, Some(proof.into())),
            Verdict::Unknown => (MarginStatus::Inaccurate, None),
        };
        Ok(LoadMargin {
            status,
            value: None,
            lower: None,
            upper: None,
            certificate,
            least: None,
            solves: self.solves,
        })
    }

    fn verdict(&mut self, problem: &Problem) -> Result<Verdict, SolveError> {
        self.solves += 1;
        self.family.verdict(
            problem,
            ContactLaw::Friction(self.friction_model),
            self.budget,
        )
    }

    /// The problem under `multiple` times its load; `None` when that overflows.
    fn at(&self, multiple: f64) -> Option<Problem> {
        let load = self.problem.load().scaled(multiple)?;
        Some(self.problem.with_load(load))
    }

    /// The largest or least multiple held, from the margin program (tight tolerances,
    /// then standard ones when the tight answer verifies neither end).
    fn extreme(&mut self, extreme: Extreme) -> Result<Found, SolveError> {
        let units = Frame::of(self.problem);
        let program = margin_program(self.problem, self.friction_model, units, extreme);
        let alpha_column = 3 * self.problem.contacts().len();
        let mut found = Found::Unknown;
        for precision in [Precision::Tight, Precision::Standard] {
            self.solves += 1;
            let answer = self
                .family
                .run(ProgramKind::Margin, &program, precision, self.budget)?;
            let attempt = match answer.status {
                S::Solved | S::AlmostSolved => {
                    let alpha = answer.x[alpha_column].max(0.0);
                    let forces = world_forces(self.problem, &answer.x, units);
                    let held = self.held_end(alpha, &forces)?;
                    let beyond = self.beyond_end(extreme, alpha, &answer.z);
                    Found::Bracket { held, beyond }
                }
                S::DualInfeasible | S::AlmostDualInfeasible => {
                    let ray = &answer.x;
                    if extreme == Extreme::Largest && self.unbounded(ray, alpha_column, units)? {
                        Found::Unbounded
                    } else {
                        Found::Unknown
                    }
                }
                S::PrimalInfeasible | S::AlmostPrimalInfeasible => self
                    .nothing_held(&answer.z)
                    .map_or(Found::Unknown, Found::Empty),
                _ => Found::Unknown,
            };
            // The standard tolerances' answer replaces the tight one's only if it shows
            // more.
            if attempt.shown() > found.shown() {
                found = attempt;
            }
            if found.shown() == Found::COMPLETE {
                break;
            }
        }
        if let Found::Bracket { held, beyond } = found {
            return self.complete(extreme, held, beyond);
        }
        Ok(found)
    }

    /// The program's optimum as a held multiple, if its forces pass the checks for it;
    /// a tiny optimum is the zero multiple, held when the zero load is.
    fn held_end(&mut self, alpha: f64, forces: &[Vector3<f64>]) -> Result<Option<f64>, SolveError> {
        if alpha <= STEPS[0] {
            // A multiple below a billionth of the load: its forces are pinned down only
            // to the tolerances of the load's own scale. The zero multiple stands in.
            let Some(zero) = self.at(0.0) else {
                return Ok(None);
            };
            return Ok(matches!(self.verdict(&zero)?, Verdict::Held(_)).then_some(0.0));
        }
        let Some(problem) = self.at(alpha) else {
            return Ok(None);
        };
        let checked = checked_forces(&problem, forces.to_vec()).is_ok();
        Ok(checked.then_some(alpha))
    }

    /// A multiple past the optimum (above the largest, below the least) that the
    /// program's dual proves no grasp holds, with the proof.
    fn beyond_end(&self, extreme: Extreme, alpha: f64, z: &[f64]) -> Option<(f64, Infeasibility)> {
        let scaled = Scaled::of(self.problem);
        let multipliers = multipliers_of(z, scaled.torque_row_count(), 1.0);
        STEPS.iter().find_map(|&step| {
            let multiple = match extreme {
                Extreme::Largest => alpha + step * alpha.max(1.0),
                Extreme::Least => alpha - step * alpha,
            };
            if multiple <= 0.0 || multiple == alpha {
                return None;
            }
            self.proof_at(multiple, &multipliers)
                .map(|proof| (multiple, proof))
        })
    }

    /// The certificate `multipliers`, checked for `multiple` times the load to the exact
    /// solver's standard.
    fn proof_at(
        &self,
        multiple: f64,
        multipliers: &crate::certify::Multipliers,
    ) -> Option<Infeasibility> {
        let problem = self.at(multiple)?;
        let scaled = Scaled::of(&problem);
        infeasibility(&scaled, self.friction_model, multipliers)
            .filter(|proof| proof.force_bound >= INFEASIBILITY_FORCE_BOUND * scaled.frame.force)
    }

    /// Fills a bracket end the program left unverified by feasibility solves at the
    /// nearby multiples `alpha (1 -+ step)`, nearest first among a few.
    fn complete(
        &mut self,
        extreme: Extreme,
        held: Option<f64>,
        beyond: Option<(f64, Infeasibility)>,
    ) -> Result<Found, SolveError> {
        let reference = held.or(beyond.map(|(multiple, _)| multiple));
        let Some(reference) = reference else {
            return Ok(Found::Bracket { held, beyond });
        };
        let (mut held, mut beyond) = (held, beyond);
        // Towards the inside of the interval for the held end, away for the other.
        let inward = match extreme {
            Extreme::Largest => -1.0,
            Extreme::Least => 1.0,
        };
        for step in [1e-6, 1e-4, 1e-2] {
            if held.is_none() {
                let multiple = reference * (1.0 + inward * step);
                if let Some(problem) = self.at(multiple)
                    && let Verdict::Held(_) = self.verdict(&problem)?
                {
                    held = Some(multiple);
                }
            }
            if beyond.is_none() {
                let multiple = reference * (1.0 - inward * step);
                if let Some(problem) = self.at(multiple).filter(|_| multiple > 0.0)
                    && let Verdict::NotHeld(proof, _) = self.verdict(&problem)?
                {
                    beyond = Some((multiple, proof));
                }
            }
        }
        Ok(Found::Bracket { held, beyond })
    }

    /// Whether the program's unbounded ray `(r, alpha)`, scaled to `alpha = 1`, holds the
    /// load inside the cones with no joint torque (so that it can be added to a held
    /// multiple without end), and some multiple is held to add it to.
    fn unbounded(
        &mut self,
        ray: &[f64],
        alpha_column: usize,
        units: Frame,
    ) -> Result<bool, SolveError> {
        let alpha = ray[alpha_column];
        // A NaN or non-positive multiple is no ray that adds load.
        if alpha.is_nan() || alpha <= 0.0 {
            return Ok(false);
        }
        let unit: Vec<f64> = ray.iter().map(|value| value / alpha).collect();
        let forces = world_forces(self.problem, &unit, units);
        let free = Evidence::of(&self.problem.without_joints(), &forces).feasible;
        let torque_scale = Scales::of(self.problem).torque;
        let no_torque = self
            .problem
            .contacts()
            .iter()
            .zip(&forces)
            .filter_map(|(contact, force)| contact.joints().map(|joints| joints.torques(force)))
            .all(|torques| {
                torques
                    .iter()
                    .all(|torque| torque.abs() <= FEASIBILITY_TOLERANCE * torque_scale)
            });
        if !(free && no_torque) {
            return Ok(false);
        }
        // A base to add the ray to: zero forces when the limits allow them, else the load
        // itself.
        if self.problem.limits_allow_zero_force() {
            return Ok(true);
        }
        Ok(matches!(self.verdict(self.problem)?, Verdict::Held(_)))
    }

    /// The program's Farkas certificate that no `(r, alpha >= 0)` exists, checked: it
    /// proves the zero load is not held, and its direction does not favour the load
    /// (`y . w >= 0`), so its margin `alpha y . w - sum sigma(nu)` only grows with the
    /// multiple and the proof holds for every one.
    fn nothing_held(&self, z: &[f64]) -> Option<Infeasibility> {
        let scaled = Scaled::of(self.problem);
        let multipliers = multipliers_of(z, scaled.torque_row_count(), 1.0);
        let wrench = scaled.frame.scaled_wrench(self.problem.load());
        let pull: f64 = multipliers
            .wrench
            .iter()
            .zip(&wrench)
            .map(|(y, w)| y * w)
            .sum();
        if pull.is_nan() || pull < 0.0 {
            return None;
        }
        let zero_scaled = Scaled::of(&self.at(0.0)?);
        let proof = infeasibility(&zero_scaled, self.friction_model, &multipliers)?;
        (proof.force_bound >= INFEASIBILITY_FORCE_BOUND * zero_scaled.frame.force).then_some(proof)
    }
}
