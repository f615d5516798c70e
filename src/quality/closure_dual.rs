//! Force closure's unit wrenches by Newton steps on one dual: the grasp's dual function
//! ([`crate::dual::DualEvaluator`], the exact solver's first try) built once and the
//! 12 loads written into it, instead of 12 exact solves each building its program, its
//! scaled data and its dual.
//!
//! A unit wrench `w` (in the grasp's frame: the scaled wrench of one force unit through
//! the centre, or of a pure torque of one force unit times the length) is balanced with
//! the least `|r|` at the maximum of `d(y) = w . y - 1/2 sum_i |Pi_K_i(G_i^T y)|^2`, its
//! forces `r(y) = Pi_K(G^T y)` there. From the least-norm multipliers `(G G^T)^-1 w` the
//! steps reach it in a handful (the exact solver's measurements); the answer is then
//! judged as the exact solver judges an optimum: the forces' residuals within the
//! feasibility tolerance (`Evidence`'s `feasible`, round-off of the check included) and
//! the lower bound their multipliers prove ([`crate::certify::lower_bound`]) within
//! [`crate::exact::OPTIMALITY_GAP`] of their norm.
//!
//! A unit wrench outside `G K` has a dual that rises without bound: the multipliers
//! grow about fourfold a step while the forces stay bounded, so `y / |y|` tends to a
//! direction whose `G_i^T y` lie in the polar cones, a Farkas certificate for every
//! wrench `w` with `y . w > 0`. It is kept once [`crate::certify::infeasibility`] accepts
//! it to the exact solver's standard (no grasp with forces up to
//! [`crate::exact::INFEASIBILITY_FORCE_BOUND`] times the force unit balances it), and
//! tried first on each later unit wrench: one certificate usually refutes several.
//!
//! What the steps do not decide (neither certified) is left to the exact solve, as
//! before; so is every grasp the dual does not describe (soft fingers, frictionless
//! contacts, force caps, the pyramid model): [`ClosureDual::new`] is `None` for them.

use nalgebra::Vector3;

use crate::budget::{Budget, Interrupted};
use crate::certify::{Infeasibility, Multipliers, Scaled};
use crate::check::Residuals;
use crate::dual::{DualEvaluator, DualLaw, DualParts};
use crate::exact::{INFEASIBILITY_FORCE_BOUND, OPTIMALITY_GAP};
use crate::method::{FrictionModel, Objective};
use crate::model::{Load, Problem};
use crate::numeric::stable_norm;
use crate::quality::wrench_space::{ForceBound, WrenchSpace, unit};
use crate::scale::{Frame, Scales};
use crate::solution::FarkasCertificate;

/// Newton steps at most on one unit wrench: a balanced one takes 5 to 7 from the
/// least-norm multipliers, an unbalanced one about 16 of fourfold growth before its
/// direction passes the checks (some zig-zag about the polar cones for longer, and a
/// few never settle to `LEAK`: the exact solve proves those).
const MAX_STEPS: usize = 48;
/// The relative gradient at which steps that no longer lower the energy count as the
/// optimum reached (the exact solver's `POLISH_STATIONARY`).
const STATIONARY: f64 = 1e-12;
/// The relative gradient where a step started below which the point it reached is
/// offered to the optimum's checks at once (quadratic convergence takes it to round-off).
const NEAR_OPTIMUM: f64 = 1e-7;
/// The most support a certificate's unit direction may keep (in units of the unit
/// normal force): what the epsilon measures accept as zero (`epsilon::ZERO_SUPPORT`).
const LEAK: f64 = 1e-9;
/// After this many steps whose multipliers keep growing, their direction is offered to
/// the certificate check every step.
const GROWING_AFTER: usize = 6;

/// What the steps decided for one unit wrench.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum UnitAnswer {
    /// Balanced: the certified least `|r|`, in force units.
    Balanced { norm: f64 },
    /// Not balanced: the checked certificate.
    Refuted { certificate: FarkasCertificate },
}

/// The grasp's dual, built once for its unit wrenches; see the module.
pub(crate) struct ClosureDual {
    /// The grasp with joints removed, and its data in the frame, the load the one last
    /// written in.
    free: Problem,
    scaled: Scaled,
    dual: DualEvaluator,
    frame: Frame,
    /// The grasp's wrench space at unit normal forces: the closed-form support of a
    /// certificate's direction, which must vanish to round-off (see `refutes`).
    space: WrenchSpace,
    /// Multipliers accepted as Farkas certificates so far.
    proofs: Vec<[f64; 6]>,
}

impl ClosureDual {
    /// The dual of `free` (a grasp without joints) in `frame` (its own), or `None` when
    /// the Newton steps do not apply: another friction model than the cones, a soft,
    /// frictionless or force-capped contact.
    pub(crate) fn new(
        free: &Problem,
        frame: Frame,
        friction_model: FrictionModel,
    ) -> Option<ClosureDual> {
        if friction_model != FrictionModel::Cone
            || free.has_extended_contacts()
            || free.joint_count() != 0
            || free.contacts().is_empty()
        {
            return None;
        }
        let scaled = Scaled::of(free);
        if scaled.frame != frame {
            return None;
        }
        let inverse_mu = scaled.inverse_mu();
        if inverse_mu
            .iter()
            .flatten()
            .any(|inverse| !(inverse.is_finite() && *inverse > 0.0))
        {
            return None;
        }
        let grasp = scaled.grasp_matrix();
        if !grasp.iter().all(|value| value.is_finite()) {
            return None;
        }
        let dual = DualEvaluator::from_parts(
            DualParts {
                grasp: &grasp,
                torque_rows: &[],
                torque_bounds: Vec::new(),
                // Point contacts only (checked above): their coefficients as the exact
                // solver's dual takes them, `1 / (1 / mu)`.
                laws: inverse_mu
                    .iter()
                    .map(|inverse| DualLaw::of([1.0 / inverse[0], 1.0 / inverse[1]], 0.0))
                    .collect(),
            },
            scaled.wrench(),
            Objective::Total,
        );
        Some(ClosureDual {
            free: free.clone(),
            scaled,
            dual,
            frame,
            space: WrenchSpace::of(free, ForceBound::EachContact, &[]),
            proofs: Vec::new(),
        })
    }

    /// The unit wrench of `load` (one of the 12, in this frame): balanced with its
    /// certified least norm, refuted with a checked certificate, or `None` when the
    /// steps decide neither (the exact solve's to answer).
    pub(crate) fn solve(
        &mut self,
        load: Load,
        budget: &Budget,
    ) -> Result<Option<UnitAnswer>, Interrupted> {
        self.free = self.free.with_load(load);
        self.scaled.set_load(self.free.load());
        let wrench = self.scaled.wrench();
        if !wrench.iter().all(|value| value.is_finite()) {
            return Ok(None);
        }
        // A certificate found on an earlier unit wrench refutes every wrench it leans
        // against (`y . w > 0`), when the check accepts it for this one.
        for index in 0..self.proofs.len() {
            let proof = self.proofs[index];
            let leans: f64 = proof.iter().zip(&wrench).map(|(a, b)| a * b).sum();
            if leans > 0.0
                && let Some(certificate) = self.refutes(proof)
            {
                return Ok(Some(UnitAnswer::Refuted { certificate }));
            }
        }
        self.dual.set_wrench(wrench);
        let mut string = self.dual.least_norm_start();
        if !string.iter().all(|value| value.is_finite()) {
            return Ok(None);
        }
        let mut energy = f64::INFINITY;
        let mut evaluations = 0;
        let mut growing = 0usize;
        let mut size = largest(&string);
        for _ in 0..MAX_STEPS {
            budget.poll()?;
            match self.dual.newton_step(&mut string, energy, &mut evaluations) {
                Some(lower) => {
                    energy = lower;
                    let grown = largest(&string);
                    // Once the multipliers have grown fourfold a step for a while, the
                    // dual is rising without bound: each later step's direction is
                    // offered to the check (the growth slows as the direction settles,
                    // zig-zagging about the polar cones).
                    if grown > 2.0 * size {
                        growing += 1;
                    } else if growing < GROWING_AFTER {
                        growing = 0;
                    }
                    size = grown;
                    if self.dual.newton_stationarity() <= NEAR_OPTIMUM
                        && let Some(answer) = self.balanced(&string)
                    {
                        // A full step from a gradient this small lands at round-off:
                        // certified without the steps that would confirm it.
                        return Ok(Some(answer));
                    }
                    if growing >= GROWING_AFTER {
                        let proof: [f64; 6] = std::array::from_fn(|k| string[k]);
                        if let Some(certificate) = self.refutes(proof) {
                            self.proofs.push(proof);
                            return Ok(Some(UnitAnswer::Refuted { certificate }));
                        }
                    }
                }
                None => {
                    let optimal = self.dual.newton_at_optimum()
                        || self.dual.newton_stationarity() <= STATIONARY;
                    return Ok(optimal.then(|| self.balanced(&string)).flatten());
                }
            }
        }
        Ok(None)
    }

    /// The certificate `y` proves for the current unit wrench, when
    /// [`crate::certify::infeasibility`] accepts it to the exact solver's standard and
    /// its direction's support (what every contact can push along it at unit normal
    /// force, closed form) is round-off, at most [`LEAK`]: a direction the growing
    /// multipliers have not yet turned fully into the polar cones can pass the first
    /// with a force bound of `1e8` while contacts still push along it by more than
    /// `1e-9`, which the epsilon measures would not take as the proof of `epsilon = 0`;
    /// later steps take it below `LEAK`.
    fn refutes(&self, y: [f64; 6]) -> Option<FarkasCertificate> {
        let direction = unit(&y)?;
        if self.space.support(&direction) > LEAK {
            return None;
        }
        let multipliers = Multipliers {
            wrench: y,
            torque: Vec::new(),
            limit: Vec::new(),
        };
        crate::certify::infeasibility(&self.scaled, FrictionModel::Cone, &multipliers)
            .filter(|proof: &Infeasibility| {
                proof.force_bound >= INFEASIBILITY_FORCE_BOUND * self.frame.force
            })
            .map(FarkasCertificate::from)
    }

    /// The forces of the optimal multipliers `string`, judged as the exact solver
    /// judges an optimum: feasible, and within the gap of the lower bound the
    /// multipliers prove. Their norm in force units, or `None`.
    fn balanced(&mut self, string: &[f64]) -> Option<UnitAnswer> {
        self.dual.evaluate_unless_last(string);
        let x = self.dual.forces();
        let forces: Vec<Vector3<f64>> = self
            .free
            .contacts()
            .iter()
            .enumerate()
            .map(|(index, contact)| {
                contact.world_force([x[3 * index], x[3 * index + 1], x[3 * index + 2]])
                    * self.frame.force
            })
            .collect();
        if !crate::check::all_finite(&forces) {
            return None;
        }
        let feasible = Residuals::exact_upper_bounds(&self.free, &forces)
            .within_tolerance(Scales::of(&self.free));
        if !feasible {
            return None;
        }
        let norm = stable_norm(forces.iter().flat_map(|force| force.iter().copied()));
        let multipliers = Multipliers {
            wrench: std::array::from_fn(|k| string[k]),
            torque: Vec::new(),
            limit: Vec::new(),
        };
        let bound = crate::certify::lower_bound(
            &self.scaled,
            Objective::Total,
            FrictionModel::Cone,
            &multipliers,
        );
        let force = self.frame.force;
        let gap = ((norm - bound.norm) / norm.max(force)).max(0.0);
        (norm.is_finite() && gap <= OPTIMALITY_GAP)
            .then(|| UnitAnswer::Balanced { norm: norm / force })
    }
}

fn largest(string: &[f64]) -> f64 {
    string
        .iter()
        .fold(0.0_f64, |acc, value| acc.max(value.abs()))
}
