//! The friction margin: the least factor `s >= 0` such that the load is held (within the
//! torque and force limits) when every friction coefficient is `s mu`, a soft finger's
//! torsional one `s gamma` too (it is friction of the same patch); a frictionless
//! contact stays frictionless.
//!
//! The cones grow with `s` (`K(s) subset K(s')` for `s <= s'`), so the factors that hold
//! form an interval `[s*, inf)` (or `(s*, inf)`). Under the exact cones the bound
//! programs of [`crate::quality::friction_bounds`] close it first from both sides
//! (Dinkelbach's iterations: forces whose own friction use is the next upper end, a
//! Farkas direction whose reach is the next lower end, each checked as any answer is),
//! in a few programs where a bisection needs twenty feasibility solves. What they leave
//! open, and every bracket under the pyramids, a bisection closes. Its two limits are
//! solved directly: `s* = 0` when forces along the normals alone hold the load (no
//! friction at all, `r_t = 0`), tried when nothing certified a lower end above 0; no
//! factor works when not even the half-space `r_n >= 0` (any tangential force) holds
//! it, which a Farkas certificate under that half-space proves for every `s` at once,
//! tried when no upper end was found. Every held step's forces can shorten the bracket
//! (forces that hold at `s` use only the factor `max_i |(r_t1/mu_1, r_t2/mu_2)| / r_n`
//! and hold at that factor too), and every certificate is carried as far up as it
//! proves (`certify::friction_reach`). Each step is a feasibility solve on a [`Family`]
//! (the cones' rows change, their pattern does not). The bisection ends when its
//! bracket is within [`FRICTION_TOLERANCE`] of its upper end, or when a step can
//! certify neither way (a factor too near `s*` for the solver's tolerances): the
//! bracket says which.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::certify::{Infeasibility, Multipliers, Scaled, friction_reach, infeasibility};
use crate::error::SolveError;
use crate::exact::{Family, INFEASIBILITY_FORCE_BOUND, Verdict, checked_loads};
use crate::method::{ContactLaw, FrictionModel};
use crate::model::Problem;
use crate::quality::friction_bounds::{
    Direction, FrictionPrograms, NORMAL_FORCE_BOUND, NORMAL_FORCE_BOUND_MAX, Proposal, Proposed,
};
use crate::solution::{Evidence, FarkasCertificate};

/// The relative width `(upper - lower) / upper` at which the bisection stops.
pub const FRICTION_TOLERANCE: f64 = 1e-6;
/// The largest factor the search tries: friction a million times the grasp's.
pub const FRICTION_FACTOR_CAP: f64 = 1e6;
/// The bisection stops below this factor (friction a billionth of the grasp's): a
/// least factor of 0 that is not attained (any friction will do, with a squeeze that
/// grows as it shrinks) is then bracketed by `[0, upper]` with `upper` below it.
pub const FRICTION_FACTOR_FLOOR: f64 = 1e-9;
/// At most this many feasibility solves in the bisection (it needs about 25 from a
/// factor-of-two bracket to [`FRICTION_TOLERANCE`]).
const MAX_STEPS: u32 = 80;
/// At most this many rounds of the bound programs (a primal and a dual program each);
/// they close a bracket in 3-6 (measured on random 4-contact grasps).
const MAX_ROUNDS: u32 = 16;
/// The widest bracket the bound programs leave without a bisection when their forces
/// squeeze up to the largest bound the checks pass (see `Bracket::settled`).
const SETTLED_WIDTH: f64 = 1e-3;

/// What the friction margin is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionStatus {
    /// `value` (= `upper`) is a factor checked to hold; the least lies in
    /// `[lower, upper]`.
    Found,
    /// Forces along the normals hold the load: `value` 0.
    Frictionless,
    /// No factor holds the load: even unlimited friction (the half-space `r_n >= 0`)
    /// does not, as `certificate` proves.
    None,
    /// No factor up to [`FRICTION_FACTOR_CAP`] holds it (`lower`, certified), though
    /// unlimited friction was not proved to fail.
    Beyond,
    /// No factor could be certified to hold, nor shown not to.
    Inaccurate,
}

/// The friction margin and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrictionMargin {
    pub status: FrictionStatus,
    /// The least factor found to hold (`upper`); `null` unless `found` or
    /// `frictionless`.
    pub value: Option<f64>,
    /// A factor certified not to hold (`certificate`), or 0 when none was: every factor
    /// below holds less.
    pub lower: Option<f64>,
    /// A factor checked to hold: forces that pass every residual check with every `mu`
    /// times it.
    pub upper: Option<f64>,
    /// The checked Farkas certificate at `lower` (for `none`, under unlimited friction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
    /// The relative width the bisection aimed at ([`FRICTION_TOLERANCE`]).
    pub tolerance: f64,
    /// Conic feasibility solves run (both limits included).
    pub solves: u32,
}

/// The friction margin of `problem` under `friction_model`'s cones (scaled) and its
/// torque limits.
pub fn friction_margin(
    family: &mut Family,
    problem: &Problem,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<FrictionMargin, SolveError> {
    let mut search = Search {
        family,
        problem,
        friction_model,
        budget,
        solves: 0,
    };
    let mut answer = FrictionMargin {
        status: FrictionStatus::Inaccurate,
        value: None,
        lower: Some(0.0),
        upper: None,
        certificate: None,
        tolerance: FRICTION_TOLERANCE,
        solves: 0,
    };
    // Under the cones, the bound programs first (`friction_bounds`): they close most
    // brackets in a few programs. What they leave open, the bisection below closes.
    let mut bracket = Bracket {
        lower: 0.0,
        upper: None,
        certificate: None,
        settled: false,
    };
    if friction_model == FrictionModel::Cone && !problem.load().is_zero() {
        bracket = search.closed_in(&FrictionPrograms::of(problem))?;
        if let Some(upper) = bracket.upper
            && (upper - bracket.lower <= FRICTION_TOLERANCE * upper
                || upper <= FRICTION_FACTOR_FLOOR
                || bracket.settled)
        {
            answer.status = FrictionStatus::Found;
            answer.value = Some(upper);
            answer.upper = Some(upper);
            answer.lower = Some(bracket.lower);
            answer.certificate = bracket.certificate;
            answer.solves = search.solves;
            return Ok(answer);
        }
    }
    if bracket.certificate.is_none() {
        // Nothing certified yet: forces along the normals may hold the load.
        match search.limit(ContactLaw::Frictionless)? {
            Verdict::Held(_) => {
                answer.status = FrictionStatus::Frictionless;
                answer.value = Some(0.0);
                answer.upper = Some(0.0);
                answer.solves = search.solves;
                return Ok(answer);
            }
            Verdict::NotHeld(proof, _) => bracket.certificate = Some(proof.into()),
            Verdict::Unknown => {}
        }
    }
    if bracket.upper.is_none() && bracket.lower < 1.0 {
        // An upper end: the grasp as it is first.
        match search.at(1.0, None)? {
            Step::Held(upper) => bracket.upper = Some(upper),
            Step::NotHeld(lower, proof) => {
                bracket.lower = lower;
                bracket.certificate = Some(proof);
            }
            Step::Unknown => {}
        }
    }
    if bracket.upper.is_none() {
        // Unlimited friction: if even it does not hold, no factor does; if it does, its
        // forces say which factor would let them hold. Then doubling.
        let hint = match search.limit(ContactLaw::Unlimited)? {
            Verdict::NotHeld(proof, _) => {
                answer.status = FrictionStatus::None;
                answer.lower = None;
                answer.certificate = Some(proof.into());
                answer.solves = search.solves;
                return Ok(answer);
            }
            Verdict::Held(forces) => Some(friction_use(problem, &forces)).filter(|s| s.is_finite()),
            Verdict::Unknown => None,
        };
        let mut candidates: Vec<f64> = hint
            .filter(|&s| s > 1.0 && s < FRICTION_FACTOR_CAP)
            .map(|s| s * (1.0 + FRICTION_TOLERANCE))
            .into_iter()
            .collect();
        let mut next = 2.0;
        while next <= FRICTION_FACTOR_CAP {
            candidates.push(next);
            next *= 2.0;
        }
        candidates.push(FRICTION_FACTOR_CAP);
        for factor in candidates {
            if factor <= bracket.lower {
                continue;
            }
            match search.at(factor, None)? {
                Step::Held(upper) => {
                    bracket.upper = Some(upper);
                    break;
                }
                Step::NotHeld(lower, proof) => {
                    bracket.lower = lower;
                    bracket.certificate = Some(proof);
                }
                Step::Unknown => {}
            }
        }
    }
    let Some(mut upper) = bracket.upper else {
        answer.status = if bracket.lower >= FRICTION_FACTOR_CAP {
            FrictionStatus::Beyond
        } else {
            FrictionStatus::Inaccurate
        };
        answer.lower = Some(bracket.lower);
        answer.certificate = bracket.certificate;
        answer.solves = search.solves;
        return Ok(answer);
    };
    // After a step that certified neither way (a factor near the least, where the
    // forces that hold grow large and their round-off passes the checks' tolerance no
    // more), the next steps try other points of the bracket, in this order; a certified
    // step starts the halving again.
    const AFTER_UNKNOWN: [f64; 4] = [0.25, 0.75, 0.1, 0.9];
    let mut unknown_in_a_row = 0;
    let mut steps = 0;
    while upper - bracket.lower > FRICTION_TOLERANCE * upper
        && upper > FRICTION_FACTOR_FLOOR
        && steps < MAX_STEPS
    {
        steps += 1;
        // Halve the ratio while the bracket spans orders of magnitude, else the width.
        let factor = if unknown_in_a_row > 0 {
            bracket.lower + (upper - bracket.lower) * AFTER_UNKNOWN[unknown_in_a_row - 1]
        } else if bracket.lower > 0.0 && upper > 4.0 * bracket.lower {
            (bracket.lower * upper).sqrt()
        } else {
            0.5 * (bracket.lower + upper)
        };
        let step = search.at(factor, Some(upper))?;
        match step {
            Step::Held(held) => {
                upper = held;
                unknown_in_a_row = 0;
            }
            Step::NotHeld(lower, proof) => {
                bracket.lower = lower;
                bracket.certificate = Some(proof);
                unknown_in_a_row = 0;
            }
            Step::Unknown => {
                unknown_in_a_row += 1;
                if unknown_in_a_row > AFTER_UNKNOWN.len() {
                    break;
                }
            }
        }
    }
    answer.status = FrictionStatus::Found;
    answer.value = Some(upper);
    answer.upper = Some(upper);
    answer.lower = Some(bracket.lower);
    answer.certificate = bracket.certificate;
    answer.solves = search.solves;
    Ok(answer)
}

struct Bracket {
    lower: f64,
    upper: Option<f64>,
    certificate: Option<FarkasCertificate>,
    /// The bound programs stopped at forces squeezing up to their bound, with the
    /// lower end settled: the bisection could show no more (its forces would be larger
    /// still), and is not run.
    settled: bool,
}

/// One bisection step's result.
enum Step {
    /// Held at the factor, by forces that hold at this (possibly smaller) one.
    Held(f64),
    /// Not held at this (possibly larger) factor: the step's certificate, carried as far
    /// as it proves ([`crate::certify::friction_reach`]).
    NotHeld(f64, FarkasCertificate),
    Unknown,
}

struct Search<'a> {
    family: &'a mut Family,
    problem: &'a Problem,
    friction_model: FrictionModel,
    budget: &'a Budget,
    solves: u32,
}

impl Search<'_> {
    /// Dinkelbach's iterations from both sides ([`crate::quality::friction_bounds`]):
    /// the primal program at the upper end (first at the grasp's own friction) proposes
    /// forces whose own friction use is the next upper end, checked; the dual program at
    /// the lower end (first at 0) proposes a direction whose reach is the next lower
    /// end, checked. Each side stops when its program no longer moves its end by a
    /// tenth of the tolerance; both when the bracket is within it.
    fn closed_in(&mut self, programs: &FrictionPrograms) -> Result<Bracket, SolveError> {
        let mut bracket = Bracket {
            lower: 0.0,
            upper: None,
            certificate: None,
            settled: false,
        };
        let mut squeezed = false;
        let mut bound = NORMAL_FORCE_BOUND;
        // The bound at which squeezed forces failed the checks: not tried again.
        let mut ceiling = NORMAL_FORCE_BOUND_MAX * 10.0;
        let (mut primal_at, mut dual_at) = (1.0, 0.0);
        let contacts = self.problem.contacts().len();
        let (mut primal_weights, mut dual_weights) = (vec![1.0; contacts], vec![1.0; contacts]);
        let (mut primal_done, mut dual_done) = (false, false);
        for _ in 0..MAX_ROUNDS {
            if !primal_done {
                let proposed = programs.least_use(
                    self.family,
                    primal_at,
                    &primal_weights,
                    bound,
                    self.budget,
                    &mut self.solves,
                )?;
                match proposed {
                    Proposed::Found(proposal) => {
                        let used = proposal.friction_use;
                        primal_weights.clone_from(&proposal.weights);
                        squeezed = proposal.squeezed;
                        let held = self.held_by(&proposal);
                        match held {
                            Some(held) if bracket.upper.is_none_or(|upper| held < upper) => {
                                // Moved by more than a tenth of the tolerance, and (while
                                // squeezed) by more than a hundredth of the bracket: less,
                                // and the program has converged at this bound.
                                let moved = bracket.upper.is_none_or(|upper| {
                                    let step = upper - held;
                                    step > 0.1 * FRICTION_TOLERANCE * upper
                                        && (!proposal.squeezed
                                            || step > 1e-2 * (upper - bracket.lower))
                                });
                                bracket.upper = Some(held);
                                primal_at = held;
                                primal_done = !moved || held <= FRICTION_FACTOR_FLOOR;
                            }
                            // No better: the program has done what it can.
                            Some(_) => primal_done = true,
                            // Squeezed up to a bound too large for the checks: the
                            // upper end stays the last one checked.
                            None if squeezed && bound > NORMAL_FORCE_BOUND => {
                                primal_done = true;
                                ceiling = bound;
                                bound /= 3.0;
                            }
                            // Not checked at their use, which is above the factor:
                            // the program there may do better.
                            None if used.is_finite() && used > primal_at => {
                                primal_at = used.min(4.0 * primal_at).min(FRICTION_FACTOR_CAP);
                            }
                            // Forces that slide with no normal force: more friction.
                            None if used.is_infinite() && primal_at < FRICTION_FACTOR_CAP => {
                                primal_at = (2.0 * primal_at).min(FRICTION_FACTOR_CAP);
                            }
                            None => primal_done = true,
                        }
                    }
                    Proposed::Empty | Proposed::Unsolved => primal_done = true,
                }
                // A squeeze up to the bound that stopped the program: a larger one may
                // need less friction still.
                if primal_done
                    && squeezed
                    && 3.0 * bound < ceiling
                    && bound < NORMAL_FORCE_BOUND_MAX
                    && bracket.upper.is_some()
                {
                    bound = (3.0 * bound).min(NORMAL_FORCE_BOUND_MAX);
                    primal_done = false;
                }
            }
            if !dual_done {
                let proposed = programs.farthest_direction(
                    self.family,
                    dual_at,
                    &dual_weights,
                    self.budget,
                    &mut self.solves,
                )?;
                match proposed {
                    Proposed::Found(Direction {
                        multipliers,
                        reach,
                        weights,
                    }) => {
                        dual_weights = weights;
                        match self.carried(reach, &multipliers, bracket.upper) {
                            Some((lower, proof)) if lower > bracket.lower => {
                                let moved =
                                    lower - bracket.lower > 0.1 * FRICTION_TOLERANCE * lower;
                                bracket.lower = lower;
                                bracket.certificate = Some(proof);
                                dual_at = lower;
                                dual_done = !moved || lower >= FRICTION_FACTOR_CAP;
                            }
                            _ => dual_done = true,
                        }
                    }
                    Proposed::Empty | Proposed::Unsolved => dual_done = true,
                }
            }
            let closed = bracket
                .upper
                .is_some_and(|upper| upper - bracket.lower <= FRICTION_TOLERANCE * upper);
            if closed || (primal_done && dual_done) {
                break;
            }
        }
        // Settled only within a thousandth: a wider bracket (the squeeze checked at a
        // bound well below what the bisection's least-norm forces reach) is bisected.
        bracket.settled = squeezed
            && primal_done
            && dual_done
            && bracket
                .upper
                .is_some_and(|upper| upper - bracket.lower <= SETTLED_WIDTH * upper);
        Ok(bracket)
    }

    /// The least factor at which the proposed forces are checked to hold: their own
    /// friction use, or a hair above it for the round-off of the check.
    fn held_by(&self, proposal: &Proposal) -> Option<f64> {
        let used = proposal.friction_use;
        if !used.is_finite() || used >= FRICTION_FACTOR_CAP {
            return None;
        }
        [
            1.0 + 4.0 * f64::EPSILON,
            1.0 + 1e-10,
            1.0 + 0.1 * FRICTION_TOLERANCE,
        ]
        .into_iter()
        .map(|margin| used * margin)
        .find(|&factor| {
            self.problem
                .with_friction_scaled(factor)
                .is_some_and(|problem| {
                    checked_loads(&problem, proposal.forces.clone(), proposal.torsions.clone()).1
                })
        })
    }

    /// The largest factor below `reach` (and below `ceiling`, a factor known to hold) at
    /// which `multipliers` are checked to prove the load not held, with the proof.
    fn carried(
        &self,
        reach: f64,
        multipliers: &Multipliers,
        ceiling: Option<f64>,
    ) -> Option<(f64, FarkasCertificate)> {
        if reach.is_nan() || reach <= 0.0 {
            return None;
        }
        [1e-12, 1e-10, 1e-8, 0.1 * FRICTION_TOLERANCE]
            .into_iter()
            .map(|step| {
                let mut factor = reach * (1.0 - step);
                if let Some(ceiling) = ceiling {
                    factor = factor.min(ceiling * (1.0 - 0.5 * FRICTION_TOLERANCE));
                }
                factor.min(FRICTION_FACTOR_CAP)
            })
            .find_map(|factor| {
                let problem = self.problem.with_friction_scaled(factor)?;
                let scaled = Scaled::of(&problem);
                infeasibility(&scaled, self.friction_model, multipliers)
                    .filter(|proof| {
                        proof.force_bound >= INFEASIBILITY_FORCE_BOUND * scaled.frame.force
                    })
                    .map(|proof| (factor, proof.into()))
            })
    }

    fn limit(&mut self, law: ContactLaw) -> Result<Verdict, SolveError> {
        self.solves += 1;
        self.family.verdict(self.problem, law, self.budget)
    }

    /// Whether the load is held with every `mu` times `factor`; `ceiling` is a factor
    /// known to hold, which no certificate is carried to.
    fn at(&mut self, factor: f64, ceiling: Option<f64>) -> Result<Step, SolveError> {
        let Some(scaled) = self.problem.with_friction_scaled(factor) else {
            return Ok(Step::Unknown);
        };
        self.solves += 1;
        let law = ContactLaw::Friction(self.friction_model);
        Ok(match self.family.verdict(&scaled, law, self.budget)? {
            Verdict::Held(forces) => Step::Held(self.shortened(factor, &forces)),
            Verdict::NotHeld(proof, multipliers) => {
                self.lifted(factor, &scaled, proof, &multipliers, ceiling)
            }
            Verdict::Unknown => Step::Unknown,
        })
    }

    /// A certificate found at `factor`, carried to the largest factor below `ceiling` at
    /// which it still proves infeasibility to the exact solver's standard: the dual
    /// bound that ends a bisection early when the certificate has room to spare.
    fn lifted(
        &self,
        factor: f64,
        scaled: &Problem,
        proof: Infeasibility,
        multipliers: &Multipliers,
        ceiling: Option<f64>,
    ) -> Step {
        let reach = friction_reach(&Scaled::of(scaled), self.friction_model, multipliers);
        let mut candidate = factor * reach * (1.0 - 1e-9);
        if let Some(ceiling) = ceiling {
            candidate = candidate.min(ceiling * (1.0 - 0.5 * FRICTION_TOLERANCE));
        }
        candidate = candidate.min(FRICTION_FACTOR_CAP);
        if candidate > factor {
            let carried = self
                .problem
                .with_friction_scaled(candidate)
                .and_then(|problem| {
                    let scaled = Scaled::of(&problem);
                    infeasibility(&scaled, self.friction_model, multipliers).filter(|proof| {
                        proof.force_bound >= INFEASIBILITY_FORCE_BOUND * scaled.frame.force
                    })
                });
            if let Some(carried) = carried {
                return Step::NotHeld(candidate, carried.into());
            }
        }
        Step::NotHeld(factor, proof.into())
    }

    /// The least factor at which `forces` (held at `factor`) are checked to hold:
    /// their own friction use when that passes the checks, else `factor`.
    fn shortened(&self, factor: f64, forces: &[Vector3<f64>]) -> f64 {
        if self.friction_model != FrictionModel::Cone {
            // The checks judge the cone; a pyramid's forces at a smaller factor may lie
            // outside its pyramid though inside its cone.
            return factor;
        }
        let used = friction_use(self.problem, forces);
        // (A NaN use, from forces that overflowed, is no shortcut either.)
        if used.is_nan() || used >= factor {
            return factor;
        }
        let checked = self
            .problem
            .with_friction_scaled(used)
            .is_some_and(|problem| Evidence::of(&problem, forces).feasible);
        if checked { used } else { factor }
    }
}

/// The least factor `s` whose cones hold `forces`: the largest
/// `|(r_t1/mu_1, r_t2/mu_2)| / r_n` over the contacts. Infinite when a contact pulls or
/// slides with no normal force.
fn friction_use(problem: &Problem, forces: &[Vector3<f64>]) -> f64 {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(contact, force)| {
            let [normal, first, second] = contact.local_force(force);
            let mu = contact.friction().mu();
            let tangential = (first / mu[0]).hypot(second / mu[1]);
            if tangential == 0.0 {
                0.0
            } else if normal > 0.0 {
                tangential / normal
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max)
}
