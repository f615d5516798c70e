//! The Ferrari-Canny epsilon measures `epsilon_l1` and `epsilon_linf`: the radius of the
//! largest ball about the origin inside the grasp wrench space
//! ([`super::wrench_space`]), `epsilon = min_{|u| = 1} h(u)`, on the true cones,
//! answered as a certified bracket.
//!
//! - `upper`: `h(direction)` for the unit `direction` found, from the closed form; any
//!   unit direction's support bounds the least from above, and anyone can check it.
//! - `lower`: the radius of a ball proved inside an inner polytope, the convex hull of
//!   support points (each a wrench of the space), by [`InnerHull::certified_radius`].
//!
//! The two close in on each other as the expanding-polytope method of collision
//! detection does: the polytope's facet nearest the origin has a normal `n`; `h(n)` can
//! lower `upper`, and the support point at `n` (beyond that facet unless the facet is
//! a face of the space) is added to the polytope, which pushes the nearest facet out.
//! The search stops when `(upper - lower) / upper` is within the tolerance asked.
//!
//! A grasp that is not force closure has `epsilon = 0`: its space lies in a half-space
//! through the origin, so no inner polytope surrounds the origin; then [`force_closure`]
//! decides, and its certificate (a wrench direction every contact force works against)
//! is the answer's evidence.

use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::error::SolveError;
use crate::exact::Family;
use crate::method::FrictionModel;
use crate::model::Problem;
use crate::quality::closure::force_closure;
use crate::quality::inner_hull::InnerHull;
use crate::quality::wrench_space::{ForceBound, Wrench, WrenchSpace, unit};
use crate::solution::FarkasCertificate;

/// The relative width `(upper - lower) / upper` a bracket is searched to by default.
pub const EPSILON_TOLERANCE: f64 = 1e-3;
/// The tightest relative width a request may ask for.
pub const EPSILON_TOLERANCE_MIN: f64 = 1e-6;
/// The most support points an inner polytope may grow to: the search's cost bound
/// (its facets grow with them; a bracket at the cap says how far it got).
pub const EPSILON_MAX_POINTS: usize = 3_000;
/// The most support a force-closure certificate's direction may have (round-off, in
/// units of the unit normal force) for the certificate to stand for this space.
const ZERO_SUPPORT: f64 = 1e-9;
/// How many points the search adds while the origin is still outside the polytope
/// before it leaves the verdict to force closure (the 12 starting support points
/// surround the origin of a force-closure grasp but for a few).
const OUTSIDE_STEPS: usize = 64;
/// How many times a search may build its polytope afresh after a refused insertion.
const MAX_REBUILDS: usize = 3;
/// How many insertions the search makes between proofs of the polytope's ball (each
/// proof a checkpoint to fall back on: see `bracket`).
const CHECK_EVERY: usize = 8;
/// How many times a spoiled polytope may be put back to its last proved state.
const MAX_RESTORES: usize = 3;
/// The search stops refining at this fraction of the tolerance asked, so that the
/// certificate's round-off margins cannot push the width past it.
const TARGET_SHARE: f64 = 0.5;

/// What the bracket is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsilonStatus {
    /// `lower > 0` is certified, so the grasp is force closure; `width` says how tight.
    Bracketed,
    /// The grasp is not force closure (`force_closure` certifies it): `value` 0 exactly.
    NotClosure,
    /// Neither a ball nor a failure of force closure could be certified: `lower` 0,
    /// `upper` what the search reached.
    Inaccurate,
}

/// An epsilon measure and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Epsilon {
    pub status: EpsilonStatus,
    /// The radius certainly inside: `lower` (what a ranking uses).
    pub value: f64,
    /// A radius proved inside the wrench space (an inner polytope's certified ball).
    pub lower: f64,
    /// `h(direction)`: no larger ball fits.
    pub upper: f64,
    /// The unit wrench direction (force; moment about `about` over `length`) whose
    /// support is `upper`.
    pub direction: [f64; 6],
    /// `(upper - lower) / upper` when bracketed; 0 for `not_closure` (the value is exact,
    /// `upper` its round-off) and 1 for `inaccurate` with `upper > 0`.
    pub width: f64,
    /// The relative width the search aimed at.
    pub tolerance: f64,
    /// The frame of the wrenches: moments about `about` (the mean contact position)
    /// over `length` (the farthest contact's distance from it).
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub about: [f64; 3],
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub length: f64,
    /// The inner polytope's size: support points and facets.
    pub points: usize,
    pub facets: usize,
    /// For `not_closure`: the checked Farkas certificate of a unit wrench force
    /// closure failed on, whose direction is `direction` (absent when force closure's
    /// certificates do not stand for this space, e.g. with torsion: then `direction`
    /// itself, of support exactly 0, is the proof).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
}

/// Which epsilon: the normal forces bounded each (`linf`) or in sum (`l1`).
pub fn epsilon(
    family: &mut Family,
    problem: &Problem,
    bound: ForceBound,
    tolerance: f64,
    budget: &Budget,
) -> Result<Epsilon, SolveError> {
    let gammas = torsional_frictions(problem);
    let space = WrenchSpace::of(problem, bound, &gammas);
    let tolerance = tolerance.clamp(EPSILON_TOLERANCE_MIN, EPSILON_TOLERANCE);
    let search = bracket(&space, tolerance, budget)?;
    let frame = space.frame;
    let mut answer = Epsilon {
        status: EpsilonStatus::Inaccurate,
        value: 0.0,
        lower: 0.0,
        upper: search.upper,
        direction: search.direction,
        width: if search.upper > 0.0 { 1.0 } else { 0.0 },
        tolerance,
        about: [frame.centre.x, frame.centre.y, frame.centre.z],
        length: frame.length,
        points: search.points,
        facets: search.facets,
        certificate: None,
    };
    if let Some(lower) = search.lower.filter(|&lower| lower > 0.0) {
        answer.status = EpsilonStatus::Bracketed;
        answer.lower = lower.min(search.upper);
        answer.value = answer.lower;
        answer.width = (search.upper - answer.lower) / search.upper;
        return Ok(answer);
    }
    // No ball was proved: force closure decides (on the true cones, as epsilon is),
    // and its certificate must hold for this space: its direction `y` has every
    // contact's wrenches working against it (`G_i^T y` in the polar cones), so its
    // support is 0 up to round-off. (A certificate that does not, e.g. from a solver
    // that knows no torsion while the contacts have it, proves nothing here.)
    let closure = force_closure(family, problem, FrictionModel::Cone, budget)?;
    let checked = (closure.holds == Some(false))
        .then(|| {
            closure.wrenches.iter().find_map(|wrench| {
                let certificate = wrench.certificate?;
                let direction = unit(&certificate.direction)?;
                let support = space.support(&direction);
                (support <= ZERO_SUPPORT).then_some((certificate, direction, support))
            })
        })
        .flatten();
    if let Some((certificate, direction, support)) = checked {
        answer.status = EpsilonStatus::NotClosure;
        answer.direction = direction;
        answer.upper = support;
        answer.width = 0.0;
        answer.certificate = Some(certificate);
    } else if search.upper == 0.0 {
        // The search's own direction has support exactly 0 by the closed form: every
        // contact's wrenches work against it, which proves by itself that the grasp is
        // not force closure (force closure's solves may know less of the contacts: no
        // torsion, say).
        answer.status = EpsilonStatus::NotClosure;
        answer.width = 0.0;
    }
    Ok(answer)
}

/// The torsional friction `gamma` of each contact (0 for point contacts).
fn torsional_frictions(problem: &Problem) -> Vec<f64> {
    problem
        .contacts()
        .iter()
        .map(|contact| contact.torsional_friction())
        .collect()
}

/// What the search reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    /// The certified ball's radius, when the inner polytope's certificate held.
    pub lower: Option<f64>,
    pub upper: f64,
    pub direction: Wrench,
    pub points: usize,
    pub facets: usize,
}

/// The bracket of `space`'s epsilon to `tolerance` (the search of the module docs),
/// without deciding force closure: `lower` is `None` when no ball was certified.
pub fn bracket(space: &WrenchSpace, tolerance: f64, budget: &Budget) -> Result<Search, SolveError> {
    let mut best = Best {
        upper: f64::INFINITY,
        direction: [0.0; 6],
    };
    let mut points = Vec::with_capacity(START_DIRECTIONS);
    for direction in start_directions() {
        let (value, point) = space.support_point(&direction);
        best.offer(value, &direction);
        points.push(point);
    }
    // A space of few contacts can have the 12 support points in a flat: then the
    // half-cube's 32 corners join them.
    let mut hull = InnerHull::new(&points);
    if hull.is_none() {
        for direction in corner_directions() {
            let (value, point) = space.support_point(&direction);
            best.offer(value, &direction);
            points.push(point);
        }
        hull = InnerHull::new(&points);
    }
    let Some(mut hull) = hull else {
        return Ok(best.without_ball(0, 0));
    };
    let target = TARGET_SHARE * tolerance;
    let mut iterations = 0usize;
    let mut rebuilds = 0usize;
    // The last polytope whose ball was proved, and that ball: what the answer falls
    // back on when round-off spoils a later one (an insertion accepted that leaves the
    // surface open, a rebuild that drops a point it cannot place).
    let mut proved: Option<(InnerHull, f64)> = None;
    // Checked every CHECK_EVERY insertions; after a spoiled polytope was put back,
    // after every one (a spoiling insertion is then undone at once).
    let mut check_every = CHECK_EVERY;
    let mut since_check = 0usize;
    let mut restores = 0usize;
    'search: loop {
        loop {
            iterations += 1;
            if iterations.is_multiple_of(64) {
                budget.poll().map_err(SolveError::Stopped)?;
            }
            if since_check >= check_every {
                since_check = 0;
                match hull.certified_radius() {
                    Some(radius) => proved = Some((hull.clone(), radius)),
                    // Nothing proved yet (the origin not yet surrounded, say), or a proof that
                    // round-off spoiled midway, which later insertions often mend: go on.
                    // Only once a spoiled final polytope was put back (below) is every
                    // insertion checked, and one that spoils it undone at once.
                    None if check_every > 1 => {}
                    None => match &proved {
                        Some((kept, _)) if restores < MAX_RESTORES => {
                            restores += 1;
                            hull = kept.clone();
                        }
                        _ => break,
                    },
                }
            }
            let Some(closest) = hull.closest() else {
                break;
            };
            let (value, point) = space.support_point(&closest.normal);
            best.offer(value, &closest.normal);
            if best.upper <= 0.0 {
                // A direction with zero support: the space lies in a half-space through the
                // origin, no ball fits.
                break;
            }
            if closest.offset > 0.0 && best.upper - closest.offset <= target * best.upper {
                break;
            }
            if closest.offset <= 0.0 && iterations > OUTSIDE_STEPS {
                // The origin still outside the polytope: a space with the origin on its
                // boundary (not force closure) lets the polytope creep towards it without
                // end. Force closure decides instead.
                break;
            }
            if hull.point_count() >= EPSILON_MAX_POINTS {
                break;
            }
            if hull.insert(point) {
                since_check += 1;
            } else {
                // Refused: beyond no facet (the facet is a face of the space), or a visible
                // region that round-off has made other than a ball. A hull built afresh
                // from the same points, in another order, may take it.
                let beyond = value > closest.offset + 1e-9 * value.abs().max(1.0);
                if !beyond || rebuilds == MAX_REBUILDS {
                    break;
                }
                rebuilds += 1;
                let mut kept = hull.points().to_vec();
                kept.push(point);
                match InnerHull::new(&kept) {
                    Some(fresh) => hull = fresh,
                    None => break,
                }
                // (A rebuild places its points as insertions do: checked next.)
                since_check = check_every;
            }
        }
        // A final polytope whose proof round-off spoiled: put back to the last proved one
        // and searched on from it, every insertion checked.
        if hull.certified_radius().is_none()
            && let Some((kept, _)) = &proved
            && restores < MAX_RESTORES
        {
            restores += 1;
            hull = kept.clone();
            check_every = 1;
            since_check = 0;
            continue 'search;
        }
        break;
    }
    // The final polytope's ball if its proof goes through, else the last proved one's
    // (an answer still bracketed, as wide as it got; the upper end is any direction's
    // support, valid whatever the polytope).
    let (lower, points, facets) = match hull.certified_radius() {
        Some(radius) => (Some(radius), hull.point_count(), hull.facet_count()),
        None => match &proved {
            Some((kept, radius)) => (Some(*radius), kept.point_count(), kept.facet_count()),
            None => (None, hull.point_count(), hull.facet_count()),
        },
    };
    Ok(Search {
        lower: lower.map(|radius| radius.min(best.upper)),
        upper: best.upper,
        direction: best.direction,
        points,
        facets,
    })
}

struct Best {
    upper: f64,
    direction: Wrench,
}

impl Best {
    /// Keeps `direction` (a unit vector) when its support is the least so far.
    fn offer(&mut self, value: f64, direction: &Wrench) {
        if value < self.upper {
            self.upper = value;
            self.direction = *direction;
        }
    }

    fn without_ball(self, points: usize, facets: usize) -> Search {
        Search {
            lower: None,
            upper: self.upper,
            direction: self.direction,
            points,
            facets,
        }
    }
}

/// How many directions start the inner polytope: the 12 `+-e_k` (a cross-polytope of
/// support points, 64 facets). More spread-out starts (the 32 half-cube corners were
/// tried) cost more in facets than they save in refinements: the search adds points
/// only where the space comes near the origin.
const START_DIRECTIONS: usize = 12;

/// The 32 directions `(+-1, ..., +-1) / sqrt(6)` with an even number of minus signs
/// (a half-cube's vertices).
fn corner_directions() -> impl Iterator<Item = Wrench> {
    (0u32..64)
        .filter(|signs| signs.count_ones() % 2 == 0)
        .map(|signs| {
            std::array::from_fn(|k| {
                let sign = if signs & (1 << k) == 0 { 1.0 } else { -1.0 };
                sign / 6f64.sqrt()
            })
        })
}

fn start_directions() -> impl Iterator<Item = Wrench> {
    (0..START_DIRECTIONS).map(|index| {
        let mut direction = [0.0; 6];
        direction[index / 2] = if index % 2 == 0 { 1.0 } else { -1.0 };
        direction
    })
}
