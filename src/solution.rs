//! The answer every solver returns, with the evidence it carries.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::check::{Residuals, Scales};
use crate::method::{Encoding, Method, Objective};
use crate::model::Problem;
use crate::numeric::stable_norm;
use crate::request::LimitApplied;

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Exact: the certified optimum.
    Optimal,
    /// No grasp inside the cones (and torque limits) balances the load; `closest` says how
    /// near one comes.
    Infeasible,
    /// The conic solver stopped without a certificate either way; the forces, if any,
    /// are its best attempt and the residuals say how good it is.
    Inaccurate,
    /// EP: the standard deviation of the last best norms fell to (near) zero (sec. 5).
    Converged,
    /// EP: stopped at the generation limit.
    GenerationLimit,
    /// EP: stopped at the evaluation limit.
    EvaluationLimit,
    /// EP: stopped at the wall-time limit. A batch candidate: its measures were stopped
    /// by it, after its solve (the evidence is the solve's; `detail` says which are out).
    TimeLimit,
    /// EP: stopped by its observer (a cancellation).
    Cancelled,
}

/// The stage of the exact solve that answered (`exact::solve` runs them in this order,
/// each a checkpoint that answers or hands on to the next): the answer names it, apart
/// from the conic solver of its path (the structured path's Newton steps are its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Newton steps on the dual from the least-norm multipliers (objective `total`,
    /// cones; the structured path's first try): no interior-point run.
    Newton,
    /// Newton steps on the dual from another load's optimal multipliers (an
    /// `exact::Family`'s warm start).
    WarmNewton,
    /// The warm Newton steps on the grasp an `exact::Family` kept prepared for another
    /// load: no program built.
    PreparedGrasp,
    /// An interior-point run at the tight tolerances.
    InteriorPoint,
    /// An interior-point run at the standard tolerances, when the tight one's answer was
    /// not certified.
    StandardTolerances,
    /// An interior-point run on the program written in units of its optimum, when the
    /// optimum is far below the load's scale.
    RefinedFrame,
    /// An interior-point optimum taken to round-off by Newton steps on the dual.
    Polished,
    /// No optimum was accepted: the closest grasp's program (and the Farkas
    /// certificates) answered.
    ClosestGrasp,
}

impl Stage {
    /// Every stage, in the order the exact solve runs them.
    pub const ALL: [Stage; 8] = [
        Stage::Newton,
        Stage::WarmNewton,
        Stage::PreparedGrasp,
        Stage::InteriorPoint,
        Stage::StandardTolerances,
        Stage::RefinedFrame,
        Stage::Polished,
        Stage::ClosestGrasp,
    ];

    /// Whether the answer is a point of the Newton steps on the dual alone (kept only
    /// through the same KKT gate as the interior-point answers: not checked again).
    pub fn is_newton(self) -> bool {
        matches!(
            self,
            Stage::Newton | Stage::WarmNewton | Stage::PreparedGrasp
        )
    }
}

/// One contact's force in its local frame and in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactForce {
    /// `r_n`: the component along the inward normal.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub normal_force: f64,
    /// `(r_t1, r_t2)`: the components along the principal friction axes.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub tangential: [f64; 2],
    /// The same force in world coordinates.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub force: [f64; 3],
    /// `tau_n`: a soft finger's moment about its normal (force times length; positive
    /// turns the object counter-clockwise about the inward normal). Absent for a contact
    /// that is not soft.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::numeric::Saturated::serialize"
    )]
    pub torsion: Option<f64>,
}

impl ContactForce {
    /// Builds the per-contact records of world forces.
    pub fn from_world(problem: &Problem, forces: &[Vector3<f64>]) -> Vec<ContactForce> {
        ContactForce::from_world_with_torsion(problem, forces, &[])
    }

    /// Builds the per-contact records of world forces and torsions (one per contact,
    /// missing ones 0); each soft contact reports its torsion.
    pub fn from_world_with_torsion(
        problem: &Problem,
        forces: &[Vector3<f64>],
        torsions: &[f64],
    ) -> Vec<ContactForce> {
        problem
            .contacts()
            .iter()
            .zip(forces)
            .enumerate()
            .map(|(index, (contact, force))| {
                let [normal_force, tangent, bitangent] = contact.local_force(force);
                ContactForce {
                    normal_force,
                    tangential: [tangent, bitangent],
                    force: [force.x, force.y, force.z],
                    torsion: contact
                        .is_soft()
                        .then(|| crate::check::torsion_at(torsions, index)),
                }
            })
            .collect()
    }

    pub fn world(&self) -> Vector3<f64> {
        Vector3::new(self.force[0], self.force[1], self.force[2])
    }
}

/// For an infeasible problem: the smallest unbalanced wrench any grasp inside the cones
/// (and torque limits) can leave, and the forces that achieve it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Closest {
    /// Norm of the unbalanced wrench `G r - w`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub residual: f64,
    /// The unbalanced wrench `G r - w`: force, then moment about `about`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub wrench: [f64; 6],
    /// The point the moment is taken about: the grasp's centre (the mean contact
    /// position), as for the residuals.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub about: [f64; 3],
    pub contacts: Vec<ContactForce>,
    /// The checked proof that no grasp balances the load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
}

/// A Farkas certificate of infeasibility, checked by `certify::infeasibility`: along
/// `direction` (a unit wrench: force, then moment about `about` divided by `length`),
/// every grasp inside the friction cones and torque limits whose contact forces are at
/// most `force_bound` produces less than the load needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FarkasCertificate {
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub direction: [f64; 6],
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub about: [f64; 3],
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub length: f64,
    /// Infinite (written as the largest f64) when the certificate is exact.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub force_bound: f64,
}

impl From<crate::certify::Infeasibility> for FarkasCertificate {
    fn from(proof: crate::certify::Infeasibility) -> FarkasCertificate {
        FarkasCertificate {
            direction: proof.direction,
            about: proof.about,
            length: proof.length,
            force_bound: proof.force_bound,
        }
    }
}

/// Which of an answer's norms an objective minimises: `norm` (`||r||`, objective
/// `total`) or `normal_norm` (`||r_n||`, objective `normal`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormName {
    #[default]
    Norm,
    NormalNorm,
}

impl From<Objective> for NormName {
    fn from(objective: Objective) -> NormName {
        match objective {
            Objective::Total => NormName::Norm,
            Objective::Normal => NormName::NormalNorm,
        }
    }
}

/// The certified optimum an approximate answer is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    /// Which of the answer's norms `norm`, `lower_bound` and `gap` are about: the
    /// objective's (`normal_norm` for objective `normal`).
    #[serde(default)]
    pub of: NormName,
    /// The certified least value of the objective's norm: the exact solver's verified
    /// feasible forces, within `exact::OPTIMALITY_GAP` of `lower_bound`.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub norm: f64,
    /// The exact solver's certified lower bound on the objective's norm (see
    /// `Solution::lower_bound`): no valid grasp does better.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub lower_bound: f64,
    /// `(norm - optimum) / optimum`, the answer's relative excess over the optimum.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub gap: f64,
}

/// The answer to a solve, as the JSON a client receives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    pub status: Status,
    pub method: Method,
    pub objective: Objective,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding: Option<Encoding>,
    /// The forces; empty when infeasible (see `closest`).
    pub contacts: Vec<ContactForce>,
    /// `||r||` over all components.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub norm: f64,
    /// `||r_n||` over the normal components.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub normal_norm: f64,
    /// Computed from `contacts` by the library's own checks.
    pub residuals: Residuals,
    /// Whether every residual is within the documented tolerance (`check::FEASIBILITY_TOLERANCE`).
    pub feasible: bool,
    /// Exact: the interior-point iterations of the program answered, or the Newton steps
    /// on the dual when those answered it (objective `total`, friction cones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<u64>,
    /// Exact: the stage of the solve that answered (`newton`, `warm_newton`,
    /// `prepared_grasp`, `interior_point`, `standard_tolerances`, `refined_frame`,
    /// `polished`, `closest_grasp`). Absent from the EP's answers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<Stage>,
    /// Generations run (EP).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generations: Option<u64>,
    /// Candidate evaluations (EP).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluations: Option<u64>,
    pub elapsed_us: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest: Option<Closest>,
    /// The certified optimum and this answer's gap to it, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimum: Option<Optimum>,
    /// The exact solver's certified lower bound on the objective's norm (`norm` for
    /// objective `total`, `normal_norm` for `normal`) over every valid grasp, from a dual
    /// point checked by `certify::lower_bound`: the optimum lies between it and this
    /// answer's norm. Never above that norm: where the forces (which pass the residual
    /// checks, a hair outside the constraints) have a norm a hair below the dual's bound,
    /// the norm is the bound given, itself a valid one.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::numeric::Saturated::serialize"
    )]
    pub lower_bound: Option<f64>,
    /// A sentence on anything unusual (why no closest grasp exists, a solver's complaint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
    /// The request's fields the service lowered to its limits (`--max-generations`, the
    /// wall-time cap), with the values asked and used; absent when none was.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub limits_applied: Vec<LimitApplied>,
}

/// Norms, residuals and feasibility of world forces: the evidence part of a [`Solution`].
#[derive(Debug, Clone, PartialEq)]
pub struct Evidence {
    pub contacts: Vec<ContactForce>,
    pub norm: f64,
    pub normal_norm: f64,
    pub residuals: Residuals,
    pub feasible: bool,
    /// The solver's forces were not all finite, and zero forces stand in for them.
    pub substituted: bool,
}

impl Evidence {
    pub fn of(problem: &Problem, forces: &[Vector3<f64>]) -> Evidence {
        Evidence::with_torsion(problem, forces, &[])
    }

    /// The evidence of world forces and torsions (one per contact, missing ones 0): the
    /// norm `sqrt(sum_i |f_i|^2 + (tau_i / L)^2)`, `L` the grasp frame's length
    /// (`scale::Frame`), so that it does not depend on the units or the origin.
    pub fn with_torsion(problem: &Problem, forces: &[Vector3<f64>], torsions: &[f64]) -> Evidence {
        // On extreme input a solver's forces, or the numbers derived from them (a contact's
        // components, the norm), can overflow f64: the EP's dual encoding with loads near
        // 1e270, an exact answer of forces near f64::MAX. They are no answer, and JSON
        // would show them as nulls: zero forces stand in, so every number reported is
        // finite and the residuals and feasibility describe the forces reported.
        if let Some(evidence) = Evidence::measured(problem, forces, torsions) {
            return evidence;
        }
        let zeros = vec![Vector3::zeros(); forces.len()];
        let mut evidence =
            Evidence::measured(problem, &zeros, &[]).expect("zero forces have finite evidence");
        evidence.substituted = true;
        evidence
    }

    /// The evidence of `forces`, or `None` when a number of it is not finite.
    fn measured(problem: &Problem, forces: &[Vector3<f64>], torsions: &[f64]) -> Option<Evidence> {
        if !crate::check::all_finite(forces) || torsions.iter().any(|tau| !tau.is_finite()) {
            return None;
        }
        let contacts = ContactForce::from_world_with_torsion(problem, forces, torsions);
        let norm = if torsions.iter().all(|&tau| tau == 0.0) {
            stable_norm(forces.iter().flat_map(|f| f.iter().copied()))
        } else {
            let length = crate::scale::Frame::of(problem).length;
            stable_norm(
                forces
                    .iter()
                    .flat_map(|f| f.iter().copied())
                    .chain(torsions.iter().map(|tau| tau / length)),
            )
        };
        let normal_norm = stable_norm(contacts.iter().map(|c| c.normal_force));
        let finite = norm.is_finite()
            && normal_norm.is_finite()
            && contacts
                .iter()
                .all(|contact| contact.tangential.iter().all(|value| value.is_finite()));
        if !finite {
            return None;
        }
        let residuals = Residuals::with_torsion(problem, forces, torsions);
        // Judged with the check's own round-off accounted for, so that `feasible` holds
        // of the forces exactly (`Residuals::exact_upper_bounds`): with a tiny friction coefficient and
        // large forces the computed excess can be 1e3 times the tolerance below the
        // exact one.
        let feasible = Residuals::exact_upper_bounds_with_torsion(problem, forces, torsions)
            .within_tolerance(Scales::of(problem));
        Some(Evidence {
            contacts,
            norm,
            normal_norm,
            residuals,
            feasible,
            substituted: false,
        })
    }
}

impl Solution {
    /// The norm the objective minimises: `norm` for `total`, `normal_norm` for `normal`.
    pub fn objective_norm(&self) -> f64 {
        match self.objective {
            Objective::Total => self.norm,
            Objective::Normal => self.normal_norm,
        }
    }

    /// The world forces of the answer.
    pub fn world_forces(&self) -> Vec<Vector3<f64>> {
        self.contacts.iter().map(ContactForce::world).collect()
    }

    /// Each contact's torsion `tau_n` (0 where it is not soft).
    pub fn torsions(&self) -> Vec<f64> {
        self.contacts
            .iter()
            .map(|contact| contact.torsion.unwrap_or(0.0))
            .collect()
    }
}
