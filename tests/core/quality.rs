//! The grasp-quality measures, each checked against an independent computation: plain
//! exact solves (cold, one problem at a time) at the multiples, friction factors and
//! loads the measures name, on generated grasps (feasible, infeasible, torque-limited,
//! orthotropic) and on small grasps whose answer follows from their geometry.

use crate::kkt_support;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use grasp_force::budget::{Budget, CancelSignal, Interrupted};
use grasp_force::exact;
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::{Load, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::quality::{
    self, Direction, Family, FrictionStatus, MarginStatus, Measure, Scores,
};
use grasp_force::scale::Frame;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{SolveError, Status};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

const CONE: FrictionModel = FrictionModel::Cone;

fn problem(input: &ProblemInput) -> Problem {
    Problem::from_input(input, MAX_CONTACTS).expect("the generated problem is valid")
}

fn parsed(json: serde_json::Value) -> Problem {
    grasp_force::parse::problem(&serde_json::to_vec(&json).unwrap()).expect("a valid problem")
}

/// The largest distance between two answers' world forces, contact by contact.
fn forces_apart(a: &grasp_force::Solution, b: &grasp_force::Solution) -> f64 {
    a.world_forces()
        .iter()
        .zip(b.world_forces())
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max)
}

/// The plain exact solve (cold) of `problem`: the independent computation.
fn status(problem: &Problem) -> Status {
    exact::solve(problem, &exact::ExactOptions::new(Objective::Total, CONE))
        .map(|(solution, _)| solution)
        .expect("the conic solver accepts the program")
        .status
}

/// Cold solves of `problems` (a claim's point moved a little, by a few amounts): the
/// claim "held there" is refuted by any certified infeasibility, and needs at least one
/// solve that shows the load held. (One amount alone could land on one of the cold
/// solver's rare stalls, an `inaccurate` that shows neither.)
fn assert_held_near(problems: &[Problem], what: &str) {
    let solutions: Vec<_> = problems
        .iter()
        .map(|problem| {
            exact::solve(problem, &exact::ExactOptions::new(Objective::Total, CONE))
                .map(|(solution, _)| solution)
                .unwrap()
        })
        .collect();
    assert!(
        solutions.iter().all(|s| s.status != Status::Infeasible),
        "{what}: a cold solve proves it is not held"
    );
    assert!(
        solutions
            .iter()
            .any(|s| s.status == Status::Optimal || s.feasible),
        "{what}: no cold solve shows it held"
    );
}

/// The mirror of [`assert_held_near`]: no cold solve holds it, and one proves it not
/// held (`infeasible` is claimed only with a checked Farkas certificate, carried in
/// `closest` when a closest grasp exists; when the torque limits admit no force in the
/// cones at all there is none, and `detail` says so).
fn assert_not_held_near(problems: &[Problem], what: &str) {
    let solutions: Vec<_> = problems
        .iter()
        .map(|problem| {
            exact::solve(problem, &exact::ExactOptions::new(Objective::Total, CONE))
                .map(|(solution, _)| solution)
                .unwrap()
        })
        .collect();
    assert!(
        solutions
            .iter()
            .all(|s| s.status != Status::Optimal && !s.feasible),
        "{what}: a cold solve holds it"
    );
    assert!(
        solutions.iter().any(|s| s.status == Status::Infeasible
            && s.closest.as_ref().is_none_or(|c| c.certificate.is_some())),
        "{what}: no cold solve proves it not held"
    );
}

/// The relative amounts a claim's point is moved by in [`assert_held_near`].
const NEAR: [f64; 3] = [1e-3, 3e-3, 1e-2];

/// The amounts above a least friction factor where a cold solve is asked to show the
/// load held: [`NEAR`], 3e-2 and 1e-1 (none may prove it not held). Just above the
/// least factor the optimal forces grow without bound, and the cold solve may certify
/// neither answer there (measured: "certified seed 1", least factor 0.7473 by the
/// bisection: optimal norms from 20,000 down to 4,200 from 1e-3 to 2e-2 above it,
/// `inaccurate` from both Clarabel and the structured solver; held at 3e-2; the bound
/// programs' squeeze, checked, holds it at 0.7442, where the cold solves are
/// `inaccurate` up to 3e-2 above and hold it at 1e-1).
const HELD_NEAR: [f64; 5] = [1e-3, 3e-3, 1e-2, 3e-2, 1e-1];

fn at_multiple(problem: &Problem, multiple: f64) -> Problem {
    problem.with_load(problem.load().scaled(multiple).expect("a finite load"))
}

fn at_friction(problem: &Problem, factor: f64) -> Problem {
    problem
        .with_friction_scaled(factor)
        .expect("a finite positive friction")
}

/// The generated grasps the measures are checked on: feasible by construction with
/// every kind of finger, infeasible by construction, and certified with binding torque
/// limits; `(name, problem)`.
fn grasps(seeds: std::ops::Range<u64>) -> Vec<(String, Problem)> {
    let free = ScenarioOptions {
        orthotropic: 0.0,
        torque_limited: 0.0,
    };
    let orthotropic = ScenarioOptions {
        orthotropic: 1.0,
        torque_limited: 0.0,
    };
    let limited = ScenarioOptions {
        orthotropic: 0.3,
        torque_limited: 1.0,
    };
    let mut grasps = Vec::new();
    for seed in seeds {
        let contacts = 3 + (seed as usize % 4);
        for (kind, options) in [
            ("free", free),
            ("orthotropic", orthotropic),
            ("limited", limited),
            ("mixed", ScenarioOptions::MIXED),
        ] {
            grasps.push((
                format!("feasible {kind} seed {seed}"),
                problem(&scenario::feasible(seed, contacts, options)),
            ));
        }
        grasps.push((
            format!("infeasible seed {seed}"),
            problem(&scenario::infeasible(
                seed,
                contacts,
                ScenarioOptions::MIXED,
            )),
        ));
        grasps.push((
            format!("certified seed {seed}"),
            scenario::certified(seed, contacts, ScenarioOptions::MIXED).expect("certified"),
        ));
    }
    grasps
}

// ---------------------------------------------------------------------------------
// Load margin
// ---------------------------------------------------------------------------------

/// A bounded margin's bracket is right on both sides, by cold solves just inside and
/// just outside it; and "holds its load" agrees with the plain solve.
#[test]
fn the_load_margin_brackets_the_largest_multiple_held() {
    let mut family = Family::new();
    let mut bounded = 0;
    let mut unbounded = 0;
    for (name, problem) in grasps(0..12) {
        let margin = quality::load_margin(&mut family, &problem, CONE, &Budget::UNLIMITED)
            .expect("no solver error");
        let plain = status(&problem);
        match margin.status {
            MarginStatus::Bounded => {
                bounded += 1;
                let (value, lower, upper) = (
                    margin.value.unwrap(),
                    margin.lower.unwrap(),
                    margin.upper.unwrap(),
                );
                assert!(lower <= value && value <= upper, "{name}: {margin:?}");
                assert!(margin.certificate.is_some(), "{name}: upper is certified");
                if lower > 0.0 {
                    let width = (upper - lower) / upper;
                    assert!(width <= 1e-3, "{name}: bracket {lower}..{upper} too wide");
                } else {
                    assert!(upper <= 1e-6, "{name}: bracket {lower}..{upper} too wide");
                }
                // Just inside the bracket: held; just outside: infeasible, certified.
                if value > 0.0 {
                    let inside = NEAR.map(|e| at_multiple(&problem, value * (1.0 - e)));
                    assert_held_near(&inside, &format!("{name}: {value} (1 - e) times"));
                }
                let outside = NEAR.map(|e| at_multiple(&problem, upper * (1.0 + e)));
                assert_not_held_near(&outside, &format!("{name}: {upper} (1 + e) times"));
                // alpha >= 1 exactly when the load is held (away from the boundary);
                // with limits that make fingers push, least <= 1 <= alpha.
                let least = margin
                    .least
                    .as_ref()
                    .map_or(0.0, |least| least.upper.unwrap_or(f64::NAN));
                if (value - 1.0).abs() > 1e-3 && (least - 1.0).abs() > 1e-3 {
                    let held = least <= 1.0 && 1.0 <= value;
                    assert_eq!(
                        held,
                        plain == Status::Optimal,
                        "{name}: margin {value} (least {least}), plain solve {plain:?}"
                    );
                }
            }
            MarginStatus::Unbounded => {
                unbounded += 1;
                // Every large multiple is held: a hundred to a million times the load.
                let far = [1e2, 1e4, 1e6].map(|multiple| at_multiple(&problem, multiple));
                assert_held_near(&far, &format!("{name}: unbounded"));
                if problem.limits_allow_zero_force() {
                    assert_eq!(plain, Status::Optimal, "{name}: unbounded from zero");
                }
            }
            other => panic!("{name}: a generated grasp's margin is {other:?}: {margin:?}"),
        }
    }
    // The grasps include both kinds: torque limits bound the multiple, free fingers do
    // not.
    assert!(
        bounded >= 12 && unbounded >= 12,
        "{bounded} bounded, {unbounded} unbounded"
    );
}

/// A grasp that does not hold its load at all has margin 0 and an upper end of a
/// billionth, certified: the cold solve agrees that it is infeasible (at any scale).
#[test]
fn an_infeasible_grasp_has_load_margin_zero() {
    let mut family = Family::new();
    for seed in 0..8 {
        let problem = problem(&scenario::infeasible(seed, 4, ScenarioOptions::MIXED));
        let margin = quality::load_margin(&mut family, &problem, CONE, &Budget::UNLIMITED).unwrap();
        assert_eq!(
            margin.status,
            MarginStatus::Bounded,
            "seed {seed}: {margin:?}"
        );
        assert_eq!(margin.value, Some(0.0));
        assert!(margin.upper.unwrap() <= 1e-6, "seed {seed}: {margin:?}");
        assert_eq!(status(&problem), Status::Infeasible);
    }
}

/// Torque limits that make a finger push (`tau_min > 0`) exclude zero forces: the held
/// multiples are an interval `[least, value]`, and the cold solve agrees at both ends.
#[test]
fn limits_that_make_fingers_push_give_a_least_multiple() {
    let mut family = Family::new();
    let limited = ScenarioOptions {
        orthotropic: 0.3,
        torque_limited: 1.0,
    };
    let mut checked = 0;
    for seed in 0..40 {
        let problem = problem(&scenario::feasible(seed, 4, limited));
        if problem.limits_allow_zero_force() {
            continue;
        }
        let margin = quality::load_margin(&mut family, &problem, CONE, &Budget::UNLIMITED).unwrap();
        let least = margin.least.as_ref().expect("limits exclude zero: least");
        let (Some(held), Some(lower)) = (least.upper, least.lower) else {
            continue;
        };
        assert!(lower <= held, "seed {seed}: {least:?}");
        if held > 1e-6 {
            checked += 1;
            let above = NEAR.map(|e| at_multiple(&problem, held * (1.0 + e)));
            assert_held_near(&above, &format!("seed {seed}: just above the least"));
            let below = NEAR.map(|e| at_multiple(&problem, lower * (1.0 - e)));
            assert_not_held_near(&below, &format!("seed {seed}: just below the least"));
        }
    }
    assert!(
        checked >= 3,
        "only {checked} grasps had a least multiple above zero"
    );
}

// ---------------------------------------------------------------------------------
// Friction margin
// ---------------------------------------------------------------------------------

/// The friction margin's bracket is right on both sides, by cold solves with every
/// `mu` scaled just inside and just outside it; and `s <= 1` exactly when the grasp
/// holds its load as it is.
#[test]
fn the_friction_margin_brackets_the_least_factor() {
    let mut family = Family::new();
    let mut found = 0;
    let mut widths = Vec::new();
    for (name, problem) in grasps(0..10) {
        let margin = quality::friction_margin(&mut family, &problem, CONE, &Budget::UNLIMITED)
            .expect("no solver error");
        let plain = status(&problem);
        match margin.status {
            FrictionStatus::Found => {
                found += 1;
                let (value, lower, upper) = (
                    margin.value.unwrap(),
                    margin.lower.unwrap(),
                    margin.upper.unwrap(),
                );
                assert_eq!(value, upper);
                assert!(0.0 <= lower && lower <= upper, "{name}: {margin:?}");
                let width = (upper - lower) / upper;
                widths.push(width);
                let above = HELD_NEAR.map(|e| at_friction(&problem, upper * (1.0 + e)));
                assert_held_near(&above, &format!("{name}: friction {upper} (1 + e)"));
                if lower > 0.0 {
                    assert!(margin.certificate.is_some(), "{name}: lower is certified");
                    let below = NEAR.map(|e| at_friction(&problem, lower * (1.0 - e)));
                    assert_not_held_near(&below, &format!("{name}: friction {lower} (1 - e)"));
                }
                let epsilon = NEAR[2];
                if (value - 1.0).abs() > epsilon {
                    assert_eq!(value <= 1.0, plain == Status::Optimal, "{name}: {value}");
                }
            }
            FrictionStatus::None => {
                // No factor works: not a million times the friction either.
                assert_eq!(
                    status(&at_friction(&problem, 1e6)),
                    Status::Infeasible,
                    "{name}"
                );
                assert!(margin.certificate.is_some());
            }
            other => panic!("{name}: friction margin {other:?}: {margin:?}"),
        }
    }
    assert!(found >= 40, "{found} grasps had a finite friction margin");
    // Most brackets reach the search's tolerance; the others stop where the forces that
    // hold grow so large (thousands of times the load) that their round-off fails the
    // checks, and are still right (checked above), only wider.
    let tight = widths
        .iter()
        .filter(|&&width| width <= 1.01 * quality::FRICTION_TOLERANCE)
        .count();
    assert!(
        tight * 10 >= widths.len() * 8,
        "{tight} of {} brackets tight: {widths:?}",
        widths.len()
    );
    assert!(widths.iter().all(|&width| width <= 0.05), "{widths:?}");
}

/// Two opposing fingers squeezing along their axis, the load along it too: the normal
/// forces alone hold it, so the margin is 0 (frictionless); a cold solve with friction
/// a billionth of the grasp's agrees.
#[test]
fn a_load_along_opposing_normals_needs_no_friction() {
    let problem = parsed(json!({
        "contacts": [
            {"position": [-1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.5},
            {"position": [1.0, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.5}
        ],
        "load": {"force": [-3.0, 0.0, 0.0]}
    }));
    let margin =
        quality::friction_margin(&mut Family::new(), &problem, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(margin.status, FrictionStatus::Frictionless, "{margin:?}");
    assert_eq!(margin.value, Some(0.0));
    // A cold solve with a thousandth of the friction holds it with (almost) no
    // tangential force.
    let solution = exact::solve(
        &at_friction(&problem, 1e-3),
        &exact::ExactOptions::new(Objective::Total, CONE),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert_eq!(solution.status, Status::Optimal);
    for contact in &solution.contacts {
        assert!(
            contact.tangential.iter().all(|t| t.abs() <= 1e-9),
            "{contact:?}"
        );
    }
    // Pushed sideways, the same grasp needs friction, but any will do: two fingers
    // squeezing with normal force `n` each resist a sideways `f` when `s mu n >= f / 2`,
    // and nothing bounds the squeeze, so every `s > 0` holds (the least factor, 0, is
    // not attained). The search ends at a tiny factor, checked to hold.
    let sideways =
        problem.with_load(Load::force_at([0.0, 1.0, 0.0].into(), [0.0; 3].into()).unwrap());
    let margin =
        quality::friction_margin(&mut Family::new(), &sideways, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(margin.status, FrictionStatus::Found, "{margin:?}");
    assert!(
        margin.upper.unwrap() <= 1e-3,
        "any squeeze will do: {margin:?}"
    );
    // The lower end is 0 or a factor so small that the squeeze it needs (the load over
    // twice its friction) is beyond the force bound a certificate rules out: not held
    // by the exact solver's standard, and certified so (the structured solver's dual
    // finds that certificate at 6e-9, Clarabel's none above the search's floor).
    assert!(margin.lower.unwrap() <= 1e-8, "{margin:?}");
    let small = [1e-3, 1e-2, 1e-1].map(|factor| at_friction(&sideways, factor));
    assert_held_near(&small, "sideways with little friction");
}

/// Fingers that all push up cannot hold an object pushed up, whatever the friction: the
/// half-space `r_n >= 0` does not hold it either (`none`, certified), and a cold solve
/// with a million times the friction agrees.
#[test]
fn normals_that_cannot_balance_the_load_give_no_factor() {
    let mut family = Family::new();
    for seed in 0..6 {
        let problem = problem(&scenario::infeasible(
            seed,
            3 + seed as usize,
            ScenarioOptions::MIXED,
        ));
        let margin =
            quality::friction_margin(&mut family, &problem, CONE, &Budget::UNLIMITED).unwrap();
        assert_eq!(
            margin.status,
            FrictionStatus::None,
            "seed {seed}: {margin:?}"
        );
        assert_eq!(margin.value, None);
        let certificate = margin.certificate.expect("the half-space proof");
        assert!(certificate.force_bound >= 1e8);
        assert_eq!(status(&at_friction(&problem, 1e6)), Status::Infeasible);
    }
}

/// One finger with a purely tangential load: unlimited friction holds it (a tangential
/// force with no normal force), yet no finite factor does, since nothing else presses
/// the finger on. The search stops at its cap, certified there.
#[test]
fn one_finger_sliding_is_beyond_every_factor() {
    let problem = parsed(json!({
        "contacts": [{"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5}],
        "load": {"force": [1.0, 0.0, 0.0]}
    }));
    let margin =
        quality::friction_margin(&mut Family::new(), &problem, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(margin.status, FrictionStatus::Beyond, "{margin:?}");
    assert_eq!(margin.lower, Some(quality::FRICTION_FACTOR_CAP));
    assert_eq!(
        status(&at_friction(&problem, quality::FRICTION_FACTOR_CAP)),
        Status::Infeasible
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// On random grasps, held or not, both margins decide the plain solve: the friction
    /// margin is at most 1 exactly when the grasp holds as it is, and (fingers free to
    /// let go) the load margin at least 1 (or unbounded) exactly then.
    #[test]
    fn the_margins_decide_the_plain_solve(seed in 0u64..10_000, contacts in 2usize..6) {
        let input = if seed % 3 == 0 {
            scenario::infeasible(seed, contacts, ScenarioOptions::MIXED)
        } else {
            scenario::feasible(seed, contacts, ScenarioOptions::MIXED)
        };
        let problem = problem(&input);
        let plain = status(&problem);
        prop_assume!(plain != Status::Inaccurate);
        let held = plain == Status::Optimal;
        let mut family = Family::new();
        let friction =
            quality::friction_margin(&mut family, &problem, CONE, &Budget::UNLIMITED).unwrap();
        match friction.status {
            FrictionStatus::Found => {
                let (lower, upper) = (friction.lower.unwrap(), friction.upper.unwrap());
                if held {
                    prop_assert!(upper <= 1.0, "held, yet s in [{}, {}]", lower, upper);
                } else {
                    prop_assert!(lower >= 1.0, "not held, yet s in [{}, {}]", lower, upper);
                }
            }
            FrictionStatus::Frictionless => prop_assert!(held),
            FrictionStatus::None => prop_assert!(!held),
            other => prop_assert!(false, "friction margin {:?}", other),
        }
        let load = quality::load_margin(&mut family, &problem, CONE, &Budget::UNLIMITED).unwrap();
        if problem.limits_allow_zero_force() {
            match load.status {
                MarginStatus::Bounded if held => prop_assert!(load.value.unwrap() >= 1.0),
                MarginStatus::Bounded => prop_assert!(load.upper.unwrap() <= 1.0),
                MarginStatus::Unbounded => prop_assert!(held),
                other => prop_assert!(false, "load margin {:?}", other),
            }
        }
    }
}

// ---------------------------------------------------------------------------------
// Force closure
// ---------------------------------------------------------------------------------

/// Contacts on a unit sphere with inward normals and mu 0.5.
fn on_sphere(points: &[[f64; 3]]) -> Problem {
    let contacts: Vec<serde_json::Value> = points
        .iter()
        .map(|p| {
            let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let unit = [p[0] / norm, p[1] / norm, p[2] / norm];
            json!({"position": unit, "normal": [-unit[0], -unit[1], -unit[2]], "friction": 0.5})
        })
        .collect();
    parsed(json!({"contacts": contacts, "load": {"force": [0.0, 0.0, -1.0]}}))
}

/// A random unit wrench in `frame`'s units as a load: a force of one force unit in all
/// (through the centre) plus a pure torque, together of unit length, the torque in
/// force unit times length.
fn random_load(rng: &mut ChaCha8Rng, frame: &Frame) -> Load {
    let mut w = [0.0; 6];
    for value in &mut w {
        *value = rng.random_range(-1.0..1.0);
    }
    let norm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
    let force = nalgebra::Vector3::new(w[0], w[1], w[2]) * (frame.force / norm);
    let torque = nalgebra::Vector3::new(w[3], w[4], w[5]) * (frame.force * frame.length / norm);
    // The force through the centre, written as a force at the origin with the moment
    // about it: the same wrench.
    let input = grasp_force::model::LoadInput {
        force: force.iter().copied().collect(),
        torque: Some(
            (frame.centre.cross(&force) + torque)
                .iter()
                .copied()
                .collect(),
        ),
        point: Some(vec![0.0; 3]),
    };
    Load::from_input(&input, "load").unwrap()
}

/// Three fingers around a sphere's equator and four at a tetrahedron's vertices, mu 0.5,
/// are force closure; every random wrench is then balanced by a cold solve.
#[test]
fn grasps_around_a_sphere_are_force_closure() {
    let third = std::f64::consts::TAU / 3.0;
    let equator: Vec<[f64; 3]> = (0..3)
        .map(|k| [(third * k as f64).cos(), (third * k as f64).sin(), 0.0])
        .collect();
    let tetrahedron = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for (name, problem) in [
        ("equator", on_sphere(&equator)),
        ("tetrahedron", on_sphere(&tetrahedron)),
    ] {
        let closure =
            quality::force_closure(&mut Family::new(), &problem, CONE, &Budget::UNLIMITED).unwrap();
        assert_eq!(closure.holds, Some(true), "{name}: {closure:?}");
        assert!(closure.failed.is_empty());
        assert!(closure.worst_norm.unwrap() > 0.0);
        let frame = Frame::of(&problem);
        for _ in 0..40 {
            let load = random_load(&mut rng, &frame);
            assert_eq!(
                status(&problem.with_load(load)),
                Status::Optimal,
                "{name}: {load:?}"
            );
        }
    }
}

/// Two opposing fingers cannot resist a torque about the line through them (point
/// contacts make no moment about it), and nothing else: exactly `+mx` and `-mx` fail,
/// each certified infeasible by a cold solve too.
#[test]
fn two_opposing_fingers_fail_only_the_torsion() {
    let problem = parsed(json!({
        "contacts": [
            {"position": [-1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.5},
            {"position": [1.0, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.5}
        ],
        "load": {"force": [0.0, 0.0, -1.0]}
    }));
    let closure =
        quality::force_closure(&mut Family::new(), &problem, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(closure.holds, Some(false));
    assert_eq!(closure.failed, vec![Direction::PlusMx, Direction::MinusMx]);
    let frame = Frame::of(&problem);
    for direction in closure.failed {
        let load = direction.load(&frame).unwrap();
        assert_eq!(
            status(&problem.with_load(load)),
            Status::Infeasible,
            "{direction:?}"
        );
    }
}

/// On generated grasps the verdict is cross-checked both ways: when closure holds,
/// random wrenches are balanced (cold solves, torque limits removed); when it does not,
/// each failed unit wrench is infeasible by a cold solve with a checked certificate. All
/// normals in one half-space (the infeasible scenario: every finger on the bottom face)
/// is never closure, and the wrench pushing the object into the fingers is balanced.
#[test]
fn force_closure_agrees_with_random_wrenches_and_cold_solves() {
    let mut family = Family::new();
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let (mut closed, mut open) = (0, 0);
    for (name, problem) in grasps(0..8) {
        let closure = quality::force_closure(&mut family, &problem, CONE, &Budget::UNLIMITED)
            .expect("no solver error");
        let free = problem.without_joints();
        let frame = Frame::of(&problem);
        match closure.holds {
            Some(true) => {
                closed += 1;
                for _ in 0..10 {
                    let load = random_load(&mut rng, &frame);
                    assert_eq!(status(&free.with_load(load)), Status::Optimal, "{name}");
                }
            }
            Some(false) => {
                open += 1;
                assert!(!closure.failed.is_empty());
                for &direction in &closure.failed {
                    let solution = exact::solve(
                        &free.with_load(direction.load(&frame).unwrap()),
                        &exact::ExactOptions::new(Objective::Total, CONE),
                    )
                    .map(|(solution, _)| solution)
                    .unwrap();
                    assert_eq!(solution.status, Status::Infeasible, "{name} {direction:?}");
                    assert!(solution.closest.unwrap().certificate.is_some());
                }
            }
            None => panic!("{name}: closure undecided: {closure:?}"),
        }
        if name.starts_with("infeasible") {
            assert_eq!(closure.holds, Some(false), "{name}: all normals point up");
            // The fingers push up: a load pushing the object down is balanced.
            assert!(!closure.failed.contains(&Direction::MinusFz), "{name}");
        }
    }
    assert!(closed >= 10 && open >= 8, "{closed} closed, {open} open");
}

/// The 12 unit wrenches on one dual (the default path) answer as 12 exact solves do
/// (`force_closure_by_exact_solves`, the path before it): the same verdict, the same
/// failed wrenches and statuses, the same norms within 1e-9 relative; and each
/// certificate of a failed wrench is checked independently of both, by the closed-form
/// support function `h` of the wrench space at unit normal forces (`wrench_space`, no
/// solver): the unit wrench leans along its direction `u` at least `1e7 h(u)`, so that no
/// grasp with forces up to `1e7` force units balances it. Generated grasps of 3-6 contacts, isotropic,
/// orthotropic, torque-limited (ignored), with normals in a half-space, and the 4-contact
/// grasps of the benchmark (`scenario::feasible`, seeds 2026-2041), a quarter of them
/// not closure.
#[test]
fn force_closure_on_one_dual_answers_as_the_exact_solves() {
    use grasp_force::quality::{ForceBound, WrenchSpace};
    let mut grasps = grasps(0..6);
    for seed in 2026..2042 {
        grasps.push((
            format!("benchmark seed {seed}"),
            problem(&scenario::feasible(seed, 4, ScenarioOptions::MIXED)),
        ));
    }
    let (mut closed, mut open, mut refuted) = (0, 0, 0);
    for (name, problem) in &grasps {
        let fast =
            quality::force_closure(&mut Family::new(), problem, CONE, &Budget::UNLIMITED).unwrap();
        let exact = quality::force_closure_by_exact_solves(
            &mut Family::new(),
            problem,
            CONE,
            &Budget::UNLIMITED,
        )
        .unwrap();
        assert_eq!(fast.holds, exact.holds, "{name}");
        assert_eq!(fast.failed, exact.failed, "{name}");
        assert_eq!(
            (fast.about, fast.length),
            (exact.about, exact.length),
            "{name}"
        );
        match fast.holds {
            Some(true) => closed += 1,
            Some(false) => open += 1,
            None => panic!("{name}: undecided {fast:?}"),
        }
        let relative = |a: f64, b: f64| (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
        if let (Some(a), Some(b)) = (fast.worst_norm, exact.worst_norm) {
            assert!(relative(a, b) <= 1e-9, "{name}: worst {a} vs {b}");
        }
        assert_eq!(
            fast.worst_norm.is_some(),
            exact.worst_norm.is_some(),
            "{name}"
        );
        let free = problem.without_joints();
        let frame = Frame::of(problem);
        let space = WrenchSpace::of(&free, ForceBound::EachContact, &[]);
        for (a, b) in fast.wrenches.iter().zip(&exact.wrenches) {
            assert_eq!(a.direction, b.direction);
            assert_eq!(a.status, b.status, "{name} {:?}", a.direction);
            assert_eq!(
                a.norm.is_some(),
                b.norm.is_some(),
                "{name} {:?}",
                a.direction
            );
            if let (Some(x), Some(y)) = (a.norm, b.norm) {
                assert!(
                    relative(x, y) <= 1e-9,
                    "{name} {:?}: {x} vs {y}",
                    a.direction
                );
            }
            if a.status == Status::Infeasible {
                refuted += 1;
                let certificate = a.certificate.expect("a failed wrench has its certificate");
                let u = certificate.direction;
                let w = frame.scaled_wrench(&a.direction.load(&frame).unwrap());
                let leans: f64 = u.iter().zip(&w).map(|(x, y)| x * y).sum();
                assert!(leans > 1e-6, "{name} {:?}: {leans}", a.direction);
                // Contact i with normal force r_n supplies at most r_n h_i(u) along u,
                // so no grasp with forces up to (u . w) / h(u) force units balances w: a cruder
                // bound than the certificate's own (which weighs the projections), 1e7.
                let support = space.support(&u);
                assert!(
                    leans >= 1e7 * support,
                    "{name} {:?}: support {support}, lean {leans}",
                    a.direction
                );
                assert!(certificate.force_bound >= 1e8 * frame.force, "{name}");
            }
        }
    }
    assert!(
        closed >= 10 && open >= 8 && refuted >= 40,
        "{closed} {open} {refuted}"
    );
}

/// The verdict and the per-wrench norms do not depend on the units: the grasp in
/// millimetres and millinewtons has the same closure and the same norms (relative to
/// the force unit).
#[test]
fn force_closure_is_unit_invariant() {
    for seed in 0..4 {
        let input = scenario::feasible(seed, 5, ScenarioOptions::MIXED);
        let original = problem(&input);
        let rescaled = problem(&scenario::rescaled(&input, 1e3, 1e-3));
        let a = quality::force_closure(&mut Family::new(), &original, CONE, &Budget::UNLIMITED)
            .unwrap();
        let b = quality::force_closure(&mut Family::new(), &rescaled, CONE, &Budget::UNLIMITED)
            .unwrap();
        assert_eq!(a.holds, b.holds, "seed {seed}");
        assert_eq!(a.failed, b.failed, "seed {seed}");
        for (x, y) in a.wrenches.iter().zip(&b.wrenches) {
            if let (Some(x), Some(y)) = (x.norm, y.norm) {
                assert!(
                    (x - y).abs() <= 1e-6 * x.max(1.0),
                    "seed {seed}: {x} vs {y}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------
// Worst case
// ---------------------------------------------------------------------------------

/// Loads around a grasp's own: tilted, scaled and pushed, as a planner would list them.
fn load_family(problem: &Problem, rng: &mut ChaCha8Rng, count: usize) -> Vec<Load> {
    let base = problem.load();
    (0..count)
        .map(|_| {
            let scale = rng.random_range(0.5..1.5);
            let tilt = nalgebra::Vector3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
            ) * base.force().norm();
            let input = grasp_force::model::LoadInput {
                force: (base.force() * scale + tilt).iter().copied().collect(),
                torque: Some((base.torque() * scale).iter().copied().collect()),
                point: Some(base.point().iter().copied().collect()),
            };
            Load::from_input(&input, "load").unwrap()
        })
        .collect()
}

/// A family's warm start (another load on the same grasp: Newton steps on the dual from
/// the last optimum's multipliers, no interior-point run) reaches the optimum a cold
/// solve reaches: the same status as Clarabel's, the same norm to 1e-9, the same forces
/// as the default cold solve (the structured solver's, polished) to 1e-8 and as
/// Clarabel's to 1e-6 (relative to the norm: on torque-limited grasps with large
/// multipliers a constraint violation of 1e-13, well inside the checks' tolerance,
/// moves the optimum by about 1e-8), its certificate passing the KKT check of
/// tests/kkt_support; on grasps of 3 to 8 contacts with torque limits and orthotropic
/// friction mixed in.
#[test]
fn a_familys_warm_start_reaches_the_cold_optimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let (mut solves, mut warm, mut prepared) = (0, 0, 0);
    for seed in 0..30u64 {
        let contacts = 3 + (seed % 6) as usize;
        let Ok(grasp) = scenario::certified(90_000 + seed, contacts, ScenarioOptions::MIXED) else {
            continue;
        };
        let mut family = Family::new();
        for load in load_family(&grasp, &mut rng, 6) {
            let problem = grasp.with_load(load);
            let (ours, certificate) = family
                .solve_certified_within(&problem, Objective::Total, CONE, &Budget::UNLIMITED)
                .unwrap();
            let solve = |solver| {
                exact::solve(
                    &problem,
                    &exact::ExactOptions::new(Objective::Total, CONE)
                        .within(&Budget::UNLIMITED)
                        .using(solver),
                )
                .unwrap()
                .0
            };
            let (default, clarabel) = (
                solve(exact::ConicSolver::Structured),
                solve(exact::ConicSolver::Clarabel),
            );
            assert_eq!(
                ours.status, clarabel.status,
                "{:?} / {:?}",
                ours.detail, clarabel.detail
            );
            solves += 1;
            if ours.status != Status::Optimal {
                continue;
            }
            let scale = clarabel.norm.max(f64::MIN_POSITIVE);
            assert!(
                (ours.norm - clarabel.norm).abs() <= 1e-9 * scale,
                "{} / {}",
                ours.norm,
                clarabel.norm
            );
            let (from_default, from_clarabel) = (
                forces_apart(&ours, &default),
                forces_apart(&ours, &clarabel),
            );
            assert!(
                from_default <= 1e-8 * scale,
                "{from_default:e} from the default's forces"
            );
            assert!(
                from_clarabel <= 1e-6 * scale,
                "{from_clarabel:e} from Clarabel's forces"
            );
            let violation = kkt_support::kkt_violation(&certificate);
            assert!(violation < 1e-8, "KKT violation {violation:e}");
        }
        warm += family.counts().warm_starts;
        prepared += family.counts().prepared;
    }
    // Most loads after a grasp's first start warm, and from the third load on a grasp
    // most of those on the grasp kept prepared for it.
    assert!(warm * 2 >= solves, "{warm} warm starts in {solves} solves");
    assert!(
        prepared * 2 >= warm,
        "{prepared} of {warm} warm starts prepared"
    );
}

/// A family's grasp kept prepared for another load (`exact::PREPARED_NOTE`: its program,
/// scaled data and dual reused, only the load written in) answers as the cold solve
/// does: the same status, the same norm to 1e-9, the same forces to 1e-8 (relative to
/// the norm), a certificate passing the KKT check. A load whose force scale is ten
/// times the kept frame's is solved on a grasp prepared anew; and a certificate the
/// caller still holds keeps its own program when the next load is written in (each held
/// certificate passes the KKT check after the whole series).
#[test]
fn a_prepared_grasp_answers_as_the_cold_solve() {
    let (mut optimal, mut prepared) = (0, 0);
    for seed in 0..24u64 {
        let contacts = 3 + (seed % 6) as usize;
        let grasp = problem(&scenario::feasible(seed, contacts, ScenarioOptions::MIXED));
        let base = grasp.load();
        // Scaled and tilted copies of the load; the fourth ten times the third.
        let loads: Vec<Load> = [
            (1.0, 0.0),
            (1.1, 0.05),
            (0.9, -0.05),
            (9.0, -0.5),
            (10.0, 0.3),
            (1.05, 0.02),
        ]
        .iter()
        .map(|&(scale, tilt)| {
            let force = base.force() * scale
                + nalgebra::Vector3::new(tilt, -tilt, 0.5 * tilt) * base.force().norm();
            let input = grasp_force::model::LoadInput {
                force: force.iter().copied().collect(),
                torque: Some((base.torque() * scale).iter().copied().collect()),
                point: Some(base.point().iter().copied().collect()),
            };
            Load::from_input(&input, "load").unwrap()
        })
        .collect();
        let mut family = Family::new();
        let mut held = Vec::new();
        for load in loads {
            let problem = grasp.with_load(load);
            let (ours, certificate) = family
                .solve_certified_within(&problem, Objective::Total, CONE, &Budget::UNLIMITED)
                .unwrap();
            let (cold, _) = exact::solve(
                &problem,
                &exact::ExactOptions::new(Objective::Total, CONE).within(&Budget::UNLIMITED),
            )
            .unwrap();
            assert_eq!(ours.status, cold.status, "seed {seed}: {:?}", ours.detail);
            if ours.status != Status::Optimal {
                continue;
            }
            optimal += 1;
            let scale = cold.norm.max(f64::MIN_POSITIVE);
            assert!(
                (ours.norm - cold.norm).abs() <= 1e-9 * scale,
                "seed {seed}: {} / {}",
                ours.norm,
                cold.norm
            );
            let from_cold = forces_apart(&ours, &cold);
            assert!(
                from_cold <= 1e-8 * scale,
                "seed {seed}: {from_cold:e} from the cold forces"
            );
            held.push(certificate);
        }
        for certificate in &held {
            let violation = kkt_support::kkt_violation(certificate);
            assert!(violation < 1e-8, "seed {seed}: KKT violation {violation:e}");
        }
        prepared += family.counts().prepared;
    }
    assert!(optimal >= 60, "{optimal} optima");
    // Of the six loads on each grasp, the third and the fifth run on a prepared grasp
    // (the fourth's force scale is nine times the kept frame's, and the sixth's a tenth
    // of the fifth's: each is solved on a grasp prepared anew). Measured: 48 of 132.
    assert!(
        prepared >= optimal / 3,
        "{prepared} prepared of {optimal} optima"
    );
}

/// The worst case is the largest of the loads' cold optima, at the load that has it.
#[test]
fn the_worst_case_is_the_largest_cold_optimum() {
    let mut family = Family::new();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut optimal = 0;
    for seed in 0..16 {
        let problem = problem(&scenario::feasible(seed, 4, ScenarioOptions::MIXED));
        let loads = load_family(&problem, &mut rng, 6);
        for objective in [Objective::Total, Objective::Normal] {
            let worst = quality::worst_case(
                &mut family,
                &problem,
                &loads,
                objective,
                CONE,
                &Budget::UNLIMITED,
            )
            .unwrap();
            let cold: Vec<grasp_force::Solution> = loads
                .iter()
                .map(|load| {
                    exact::solve(
                        &problem.with_load(*load),
                        &exact::ExactOptions::new(objective, CONE),
                    )
                    .map(|(solution, _)| solution)
                    .unwrap()
                })
                .collect();
            match cold.iter().position(|s| s.status == Status::Infeasible) {
                Some(first) => {
                    assert_eq!(worst.status, Status::Infeasible, "seed {seed}");
                    assert_eq!(worst.load, first, "seed {seed}: the first infeasible load");
                    assert!(worst.certificate.is_some());
                }
                None if cold.iter().all(|s| s.status == Status::Optimal) => {
                    optimal += 1;
                    let (index, largest) =
                        cold.iter().map(|s| s.objective_norm()).enumerate().fold(
                            (0, f64::MIN),
                            |best, (i, n)| if n > best.1 { (i, n) } else { best },
                        );
                    assert_eq!(worst.status, Status::Optimal);
                    let norm = worst.norm.unwrap();
                    assert!(
                        (norm - largest).abs() <= 1e-6 * largest,
                        "seed {seed}: {norm} vs {largest}"
                    );
                    // The same load, unless two optima tie within the tolerance.
                    let at = cold[worst.load].objective_norm();
                    assert!(worst.load == index || (at - largest).abs() <= 1e-6 * largest);
                    assert!(worst.lower_bound.unwrap() <= norm);
                    for (reported, solution) in worst.norms.iter().zip(&cold) {
                        let reported = reported.unwrap();
                        let expected = solution.objective_norm();
                        assert!((reported - expected).abs() <= 1e-6 * expected.max(1e-12));
                    }
                }
                None => {}
            }
        }
    }
    assert!(optimal >= 16, "{optimal} lists were all optimal");
}

/// A list with a load the grasp cannot hold is infeasible at that load's index, even
/// when a later one is held; an empty list is an error naming `loads`. The grasp: every
/// finger on the bottom face pushing up. Held: a downward force through the fingers'
/// mean position (each finger pushes up an equal share, no friction needed). Not held:
/// the scenario's own load, pushing the object up.
#[test]
fn the_worst_case_names_the_load_it_cannot_hold() {
    let problem = problem(&scenario::infeasible(3, 4, ScenarioOptions::MIXED));
    let centre = Frame::of(&problem).centre;
    let held = Load::force_at([0.0, 0.0, -2.0].into(), centre).unwrap();
    let lifted = *problem.load();
    assert_eq!(status(&problem.with_load(held)), Status::Optimal);
    assert_eq!(status(&problem), Status::Infeasible);
    let worst = quality::worst_case(
        &mut Family::new(),
        &problem,
        &[held, lifted, held],
        Objective::Total,
        CONE,
        &Budget::UNLIMITED,
    )
    .unwrap();
    assert_eq!(worst.status, Status::Infeasible);
    assert_eq!(worst.load, 1);
    assert_eq!(worst.norms.len(), 2);
    assert!(worst.norms[0].is_some() && worst.norms[1].is_none());
    assert!(worst.certificate.is_some());
    let error = quality::worst_case(
        &mut Family::new(),
        &problem,
        &[],
        Objective::Total,
        CONE,
        &Budget::UNLIMITED,
    )
    .unwrap_err();
    match error {
        SolveError::Input(error) => assert_eq!(error.path, "loads"),
        other => panic!("{other:?}"),
    }
}

// ---------------------------------------------------------------------------------
// The family of solvers, budgets, degenerate input, JSON
// ---------------------------------------------------------------------------------

/// A family's answers are the cold solves' (statuses equal, optima within twice the
/// certified gap), across grasps of several shapes in one family, on the structured
/// solver first (which then answers nearly every program) and on Clarabel alone (which
/// then reuses its solvers between programs of one shape).
#[test]
fn a_family_answers_as_cold_solves_do() {
    for (mut family, clarabel_alone) in [(Family::new(), false), (Family::clarabel(), true)] {
        answers_as_cold_solves_do(&mut family, clarabel_alone);
    }
}

fn answers_as_cold_solves_do(family: &mut Family, clarabel_alone: bool) {
    for (name, problem) in grasps(0..6) {
        for objective in [Objective::Total, Objective::Normal] {
            for factor in [0.5, 1.0, 2.0] {
                let scaled = at_multiple(&problem, factor);
                let kept = family
                    .solve_within(&scaled, objective, CONE, &Budget::UNLIMITED)
                    .unwrap();
                let cold = exact::solve(&scaled, &exact::ExactOptions::new(objective, CONE))
                    .map(|(solution, _)| solution)
                    .unwrap();
                assert_eq!(kept.status, cold.status, "{name} x{factor} {objective:?}");
                if cold.status == Status::Optimal {
                    let (a, b) = (kept.objective_norm(), cold.objective_norm());
                    let scale = a.max(grasp_force::check::Scales::of(&scaled).force);
                    assert!(
                        (a - b).abs() <= 2.0 * exact::OPTIMALITY_GAP * scale,
                        "{name}: {a} vs {b}"
                    );
                    assert!(kept.feasible);
                }
            }
        }
    }
    let counts = family.counts();
    if clarabel_alone {
        // Clarabel's solvers kept and updated between programs of one shape.
        assert!(counts.reused > counts.built, "{counts:?}");
    } else {
        // The structured solver answers nearly every program itself.
        assert!(
            counts.structured > 10 * counts.delegated.max(1),
            "{counts:?}"
        );
    }
}

/// Across one grasp's loads a family builds its solvers once and then only updates
/// them: twenty loads, a handful of solvers.
#[test]
fn a_family_reuses_its_solvers_across_a_grasps_loads() {
    let problem = problem(&scenario::feasible(5, 4, ScenarioOptions::MIXED));
    let loads = load_family(&problem, &mut ChaCha8Rng::seed_from_u64(3), 20);
    let mut norms = Vec::new();
    for (mut family, clarabel_alone) in [(Family::clarabel(), true), (Family::new(), false)] {
        let worst = quality::worst_case(
            &mut family,
            &problem,
            &loads,
            Objective::Total,
            CONE,
            &Budget::UNLIMITED,
        )
        .unwrap();
        assert_eq!(worst.status, Status::Optimal, "{worst:?}");
        let counts = family.counts();
        assert!(counts.built <= 3, "{counts:?}");
        if clarabel_alone {
            assert!(counts.reused >= 20 - counts.built, "{counts:?}");
        } else {
            // One workspace for every load, nothing left to Clarabel; the first load's
            // Newton steps from the least-norm multipliers or its interior-point run,
            // and after it most start from the last one's multipliers (a warm start).
            assert!(
                counts.structured + counts.warm_starts + counts.newton_answers >= 20
                    && counts.delegated == 0,
                "{counts:?}"
            );
            assert!(counts.warm_starts >= 10, "{counts:?}");
        }
        norms.push(worst.norms);
    }
    // The warm-started optima are Clarabel's (each certified by the same checks).
    for (ours, theirs) in norms[1].iter().zip(&norms[0]) {
        let (ours, theirs) = (ours.unwrap(), theirs.unwrap());
        assert!(
            (ours - theirs).abs() <= 1e-9 * theirs,
            "{ours} against {theirs}"
        );
    }
}

/// Every measure stops when its budget says so, with the library's error: a cancelled
/// signal at once, a deadline in the past at once.
#[test]
fn every_measure_obeys_its_budget() {
    let problem = problem(&scenario::feasible(1, 4, ScenarioOptions::MIXED));
    let cancelled = Arc::new(AtomicBool::new(true));
    let flag = cancelled.clone();
    let budgets = [
        (
            Budget::new(
                None,
                Some(CancelSignal::new(move || flag.load(Ordering::Relaxed))),
            ),
            Interrupted::Cancelled,
        ),
        (
            Budget::new(Some(Instant::now() - Duration::from_millis(1)), None),
            Interrupted::Deadline,
        ),
    ];
    for (budget, expected) in budgets {
        let mut family = Family::new();
        let loads = [*problem.load()];
        let errors = [
            quality::force_closure(&mut family, &problem, CONE, &budget).map(|_| ()),
            quality::load_margin(&mut family, &problem, CONE, &budget).map(|_| ()),
            quality::friction_margin(&mut family, &problem, CONE, &budget).map(|_| ()),
            quality::worst_case(
                &mut family,
                &problem,
                &loads,
                Objective::Total,
                CONE,
                &budget,
            )
            .map(|_| ()),
        ];
        for error in errors {
            assert_eq!(error, Err(SolveError::Stopped(expected)));
        }
    }
    assert!(cancelled.load(Ordering::Relaxed));
}

/// A cancel signal raised partway stops a long measure: the friction margin's search,
/// cancelled a few solves in, returns `Stopped`.
#[test]
fn a_measure_cancelled_partway_stops() {
    let problem = problem(&scenario::feasible(0, 6, ScenarioOptions::MIXED));
    let calls = Arc::new(std::sync::atomic::AtomicU32::new(0));
    let counter = calls.clone();
    // The signal turns true on its 20th poll: a few solves in.
    let budget = Budget::new(
        None,
        Some(CancelSignal::new(move || {
            counter.fetch_add(1, Ordering::Relaxed) >= 20
        })),
    );
    let result = quality::friction_margin(&mut Family::new(), &problem, CONE, &budget);
    assert_eq!(result, Err(SolveError::Stopped(Interrupted::Cancelled)));
}

/// Degenerate input never panics: a zero load (held by zero forces: every multiple is
/// held, no friction needed), one contact, coincident contacts.
#[test]
fn degenerate_grasps_have_measures() {
    let mut family = Family::new();
    let zero = parsed(json!({
        "contacts": [{"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5}],
        "load": {"force": [0.0, 0.0, 0.0]}
    }));
    let margin = quality::load_margin(&mut family, &zero, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(margin.status, MarginStatus::Unbounded);
    let friction = quality::friction_margin(&mut family, &zero, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(friction.status, FrictionStatus::Frictionless);
    let closure = quality::force_closure(&mut family, &zero, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(closure.holds, Some(false), "one finger cannot pull");
    // One finger pressed on by its load: held at every multiple, without friction.
    let pressed = parsed(json!({
        "contacts": [{"position": [0.0, 0.0, -1.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5}],
        "load": {"force": [0.0, 0.0, -2.0], "point": [0.0, 0.0, -1.0]}
    }));
    let margin = quality::load_margin(&mut family, &pressed, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(margin.status, MarginStatus::Unbounded);
    let friction =
        quality::friction_margin(&mut family, &pressed, CONE, &Budget::UNLIMITED).unwrap();
    assert_eq!(friction.status, FrictionStatus::Frictionless);
    // Two fingers at one point.
    let coincident = parsed(json!({
        "contacts": [
            {"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5},
            {"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, -1.0],
             "friction": [0.4, 0.7], "tangent": [1.0, 0.0, 0.0]}
        ],
        "load": {"force": [0.1, 0.0, 1.0]}
    }));
    let scores = quality::score(
        &mut family,
        &coincident,
        &[
            Measure::ForceClosure,
            Measure::LoadMargin,
            Measure::FrictionMargin,
            Measure::WorstCase,
        ],
        &[*coincident.load()],
        Objective::Total,
        CONE,
        &Budget::UNLIMITED,
    )
    .unwrap();
    assert_eq!(
        scores.force_closure.unwrap().holds,
        Some(false),
        "no moment at one point"
    );
    assert_eq!(scores.load_margin.unwrap().status, MarginStatus::Unbounded);
    assert_eq!(scores.worst_case.unwrap().status, Status::Optimal);
}

fn assert_nulls_only_where_allowed(value: &serde_json::Value, key: &str, name: &str) {
    match value {
        serde_json::Value::Null => assert!(
            ["holds", "value", "lower", "upper", "norms"].contains(&key),
            "{name}: null at {key}"
        ),
        serde_json::Value::Array(items) => {
            for item in items {
                assert_nulls_only_where_allowed(item, key, name);
            }
        }
        serde_json::Value::Object(fields) => {
            for (field, item) in fields {
                assert_nulls_only_where_allowed(item, field, name);
            }
        }
        serde_json::Value::Number(number) => {
            assert!(number.as_f64().is_some_and(f64::is_finite), "{name}: {key}")
        }
        _ => {}
    }
}

/// The measures as a batch answer carries them: only finite numbers (an unbounded
/// margin's value is `null`), the field names of the README, and a round trip.
#[test]
fn scores_serialise_to_finite_json() {
    let mut family = Family::new();
    let all = [
        Measure::ForceClosure,
        Measure::LoadMargin,
        Measure::FrictionMargin,
        Measure::WorstCase,
    ];
    for (name, problem) in grasps(0..2) {
        let loads = [*problem.load()];
        let scores = quality::score(
            &mut family,
            &problem,
            &all,
            &loads,
            Objective::Total,
            CONE,
            &Budget::UNLIMITED,
        )
        .unwrap();
        let text = serde_json::to_string(&scores).unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        // serde_json writes a non-finite number as null: a null may appear only where
        // the contract says a value can be absent.
        assert_nulls_only_where_allowed(&value, "", &name);
        for field in [
            "force_closure",
            "load_margin",
            "friction_margin",
            "worst_case",
        ] {
            assert!(value.get(field).is_some(), "{name}: {field} in {text}");
        }
        let margin = &value["load_margin"];
        if margin["status"] == "unbounded" {
            assert!(margin["value"].is_null(), "{name}: {margin}");
        }
        let back: Scores = serde_json::from_str(&text).unwrap();
        assert_eq!(
            back.load_margin.unwrap().status,
            scores.load_margin.unwrap().status
        );
    }
    // A measure that needs loads, asked without them, names the field.
    let problem = problem(&scenario::feasible(0, 3, ScenarioOptions::MIXED));
    let error = quality::score(
        &mut family,
        &problem,
        &[Measure::WorstCase],
        &[],
        Objective::Total,
        CONE,
        &Budget::UNLIMITED,
    )
    .unwrap_err();
    assert!(
        matches!(error, SolveError::Input(ref input) if input.path == "loads"),
        "{error:?}"
    );
    let names: Vec<Measure> =
        serde_json::from_str(r#"["force_closure","load_margin","friction_margin","worst_case"]"#)
            .unwrap();
    assert_eq!(names, all);
}
