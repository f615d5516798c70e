//! The numeric findings of the round-3 attack (issue 25), each on its repro body
//! (`tests/repros/round3/`, copied from the round's shared repros) and on generated
//! problems:
//!
//! - a `feasible: true` holds in exact arithmetic: tiny friction (1e-9..1e-5) with
//!   forces 1e2..5e3 times the load, where the floating-point check alone was off by
//!   `|f| eps / mu` (the repros' exact friction excess was 1.0e-6 and 2.1e-8 of the force
//!   scale, the tolerance 1e-9);
//! - `feasible` keeps its definition in the band: an `infeasible` answer whose closest
//!   grasp is within tolerance is `feasible`, and says so;
//! - the certified intervals `[lower_bound, norm]` of the family path (a worst case over
//!   loads) and of the cold solve of the same load overlap;
//! - invariance under rotation, as the docs state it.
//!
//! The exact check ([`exact_residuals`]) recomputes the residuals of the returned world
//! forces in rational arithmetic (num-rational's `BigRational`; every f64 is a rational)
//! on the contact frames the input defines (the normal as given over its length, the
//! tangent made orthogonal to it), with no square root: the friction law is compared in
//! squares, and the one irrational term, `|n|`, is replaced by the rational bound on the
//! side that makes the check stricter. The scales (force scale, grasp spread) are the
//! library's: they define the tolerance, they are not residuals.

use grasp_force::check::{FEASIBILITY_TOLERANCE, Scales};
use grasp_force::model::{FrictionInput, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scale::Frame;
use grasp_force::{Solution, Status, exact, parse};
use nalgebra::Vector3;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Q = BigRational;

fn repro(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/repros/round3/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(path).expect("the repro bodies ship with the tests")
}

fn request_input(name: &str) -> (ProblemInput, grasp_force::Request) {
    let bytes = repro(name);
    let value: serde_json::Value = serde_json::from_slice(&bytes).expect("JSON");
    let input: ProblemInput = serde_json::from_value(value["problem"].clone()).expect("a problem");
    let request = parse::request_or_problem(&bytes, MAX_CONTACTS).expect("a valid body");
    (input, request)
}

/// An f64 as the rational it is.
fn q(value: f64) -> Q {
    Q::from_float(value).expect("a finite number")
}

fn q3(values: &[f64]) -> [Q; 3] {
    [q(values[0]), q(values[1]), q(values[2])]
}

fn dot(a: &[Q; 3], b: &[Q; 3]) -> Q {
    &a[0] * &b[0] + &a[1] * &b[1] + &a[2] * &b[2]
}

fn cross(a: &[Q; 3], b: &[Q; 3]) -> [Q; 3] {
    [
        &a[1] * &b[2] - &a[2] * &b[1],
        &a[2] * &b[0] - &a[0] * &b[2],
        &a[0] * &b[1] - &a[1] * &b[0],
    ]
}

fn sub(a: &[Q; 3], b: &[Q; 3]) -> [Q; 3] {
    [&a[0] - &b[0], &a[1] - &b[1], &a[2] - &b[2]]
}

fn add(a: &[Q; 3], b: &[Q; 3]) -> [Q; 3] {
    [&a[0] + &b[0], &a[1] + &b[1], &a[2] + &b[2]]
}

fn scale(a: &[Q; 3], factor: &Q) -> [Q; 3] {
    [&a[0] * factor, &a[1] * factor, &a[2] * factor]
}

/// Rationals `(lo, hi)` with `lo^2 <= x <= hi^2`, `0 <= lo`: the f64 square root moved
/// by ulps until the inequalities hold exactly.
fn sqrt_bounds(x: &Q) -> (Q, Q) {
    if x.is_zero() {
        return (Q::zero(), Q::zero());
    }
    let root = x.to_f64().expect("representable").sqrt();
    let mut lo = root;
    while q(lo) * q(lo) > *x {
        lo = lo.next_down();
    }
    let mut hi = root;
    while q(hi) * q(hi) < *x {
        hi = hi.next_up();
    }
    (q(lo.max(0.0)), q(hi))
}

/// Which exact residual of an answer is over its tolerance, if any (read in the
/// failure message).
#[derive(Debug)]
#[allow(dead_code)]
enum Exceeded {
    Equilibrium { squared_over: f64 },
    Friction { contact: usize },
    Torque { contact: usize, joint: usize },
}

/// The exact residuals of world `forces` for `input` against `FEASIBILITY_TOLERANCE` of
/// the library's scales: `Ok` when every one is within it, exactly.
fn exact_residuals(input: &ProblemInput, forces: &[Vector3<f64>]) -> Result<(), Exceeded> {
    let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
    let scales = Scales::of(&problem);
    let length = Frame::of(&problem).length;
    let tolerance = q(FEASIBILITY_TOLERANCE);
    let forces: Vec<[Q; 3]> = forces.iter().map(|f| [q(f.x), q(f.y), q(f.z)]).collect();
    // Friction: sqrt(Q) - f.n/|n| <= tol, with Q the tangential components over mu,
    // squared (rational: the tangent made orthogonal to n has a rational direction).
    let friction_tolerance = &tolerance * q(scales.force);
    for (index, (contact, f)) in input.contacts.iter().zip(&forces).enumerate() {
        let n = q3(&contact.normal);
        let n2 = dot(&n, &n);
        let along = dot(f, &n);
        let (mu_1, mu_2) = match &contact.friction {
            FrictionInput::Isotropic(mu) => (q(*mu), q(*mu)),
            FrictionInput::Orthotropic(pair) => (q(pair[0]), q(pair[1])),
        };
        let tangential = match &contact.tangent {
            Some(tangent) if mu_1 != mu_2 => {
                let t = q3(tangent);
                let perpendicular = sub(&t, &scale(&n, &(dot(&n, &t) / &n2)));
                let p2 = dot(&perpendicular, &perpendicular);
                let first = dot(f, &perpendicular);
                let second = dot(f, &cross(&n, &perpendicular));
                &first * &first / (&p2 * &mu_1 * &mu_1)
                    + &second * &second / (&n2 * &p2 * &mu_2 * &mu_2)
            }
            // Isotropic: the tangent plays no part, |f_t|^2 = |f|^2 - (f.n)^2/|n|^2.
            _ => (dot(f, f) - &along * &along / &n2) / (&mu_1 * &mu_1),
        };
        let (root_lo, root_hi) = sqrt_bounds(&n2);
        // The normal force f.n/|n|, bounded from below.
        let normal_lo = if along.is_negative() {
            &along / &root_lo
        } else {
            &along / &root_hi
        };
        let reach = normal_lo + &friction_tolerance;
        if reach.is_negative() || tangential > &reach * &reach {
            return Err(Exceeded::Friction { contact: index });
        }
    }
    // Equilibrium: |sum f + F|^2 + |sum (p - c) x f + M_c|^2 / L^2 <= (tol scale)^2, with
    // c the exact mean position.
    let count = Q::from_integer(BigInt::from(input.contacts.len()));
    let mut centre = [Q::zero(), Q::zero(), Q::zero()];
    for contact in &input.contacts {
        centre = add(&centre, &q3(&contact.position));
    }
    let centre = scale(&centre, &(Q::from_integer(BigInt::from(1)) / count));
    let load_force = q3(&input.load.force);
    let load_torque = input
        .load
        .torque
        .as_deref()
        .map_or([Q::zero(), Q::zero(), Q::zero()], q3);
    let load_point = input
        .load
        .point
        .as_deref()
        .map_or([Q::zero(), Q::zero(), Q::zero()], q3);
    let mut force = load_force.clone();
    let mut moment = add(
        &load_torque,
        &cross(&sub(&load_point, &centre), &load_force),
    );
    for (contact, f) in input.contacts.iter().zip(&forces) {
        force = add(&force, f);
        moment = add(&moment, &cross(&sub(&q3(&contact.position), &centre), f));
    }
    let squared = dot(&force, &force) + dot(&moment, &moment) / (q(length) * q(length));
    let allowed = &tolerance * q(scales.wrench);
    if squared > &allowed * &allowed {
        return Err(Exceeded::Equilibrium {
            squared_over: (squared / (&allowed * &allowed))
                .to_f64()
                .unwrap_or(f64::MAX),
        });
    }
    // Torque limits: J^T f within [tau_min, tau_max] to the tolerance.
    let torque_tolerance = &tolerance * q(scales.torque);
    for (index, (contact, f)) in input.contacts.iter().zip(&forces).enumerate() {
        let Some(joints) = &contact.joints else {
            continue;
        };
        for joint in 0..joints.torque_max.len() {
            let mut torque = Q::zero();
            for (row, component) in f.iter().enumerate() {
                torque += q(joints.jacobian[row][joint]) * component;
            }
            let over = &torque - q(joints.torque_max[joint]);
            let under = q(joints.torque_min[joint]) - &torque;
            if over > torque_tolerance || under > torque_tolerance {
                return Err(Exceeded::Torque {
                    contact: index,
                    joint,
                });
            }
        }
    }
    Ok(())
}

/// Asserts that a `feasible: true` answer holds exactly; returns whether it was feasible.
fn assert_feasible_holds(input: &ProblemInput, solution: &Solution, what: &str) -> bool {
    if !solution.feasible {
        return false;
    }
    let forces: Vec<Vector3<f64>> = match &solution.closest {
        Some(closest) if solution.status == Status::Infeasible => {
            closest.contacts.iter().map(|c| c.world()).collect()
        }
        _ => solution.world_forces(),
    };
    if let Err(exceeded) = exact_residuals(input, &forces) {
        panic!(
            "{what}: feasible, but exactly {exceeded:?} (status {:?}, residuals {:?})",
            solution.status, solution.residuals
        );
    }
    true
}

#[test]
fn the_tiny_friction_repros_are_feasible_in_exact_arithmetic() {
    for name in [
        "tiny-friction-feasible-1e-8.json",
        "tiny-friction-feasible-7e-7.json",
    ] {
        let (input, request) = request_input(name);
        let solution = grasp_force::solve(&request).expect("solves");
        // Still a certified optimum, with forces that hold exactly.
        assert_eq!(
            solution.status,
            Status::Optimal,
            "{name}: {:?}",
            solution.detail
        );
        assert!(assert_feasible_holds(&input, &solution, name), "{name}");
        // And the family path (a prepared grasp's warm solve) holds exactly too.
        let problem = &request.problem;
        let mut family = exact::Family::new();
        for factor in [1.0, 1.0 + 1e-9, 0.999] {
            let load = problem.load().scaled(factor).expect("a load");
            let mut moved = input.clone();
            moved.load = load.to_input();
            let answer = family
                .solve_within(
                    &problem.with_load(load),
                    Objective::Total,
                    FrictionModel::Cone,
                    &grasp_force::budget::Budget::UNLIMITED,
                )
                .expect("solves");
            assert_feasible_holds(&moved, &answer, &format!("{name} x{factor} on a family"));
        }
    }
}

/// A grasp of two near-antipodal pairs of contacts (each pair's lines of action within
/// `theta` of one line) holding the load that forces of 1e2..5e3 times it leave, with
/// friction `mu`: the shape of the attack's tiny-friction grasps.
fn squeezed_grasp(rng: &mut ChaCha8Rng, mu: f64) -> ProblemInput {
    let unit = |rng: &mut ChaCha8Rng| loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm() > 0.2 && v.norm() < 1.0 {
            break v.normalize();
        }
    };
    let centre = Vector3::new(3.0, 3.0, 3.0);
    let mut contacts = Vec::new();
    let mut wrench_force = Vector3::zeros();
    let mut wrench_moment = Vector3::zeros();
    for _pair in 0..2 {
        let d = unit(rng);
        let w = unit(rng);
        let w = (w - d * d.dot(&w)).normalize();
        let theta = 10f64.powf(rng.random_range(-3.5..-2.0));
        let d_other = (d + w * theta).normalize();
        let radius = rng.random_range(5.0..10.0);
        let offset = unit(rng) * rng.random_range(0.0..2.0);
        let squeeze = rng.random_range(1.0..5.0);
        for (position, normal) in [
            (centre + offset + d * radius, -d),
            (centre + offset - d_other * radius, d_other),
        ] {
            // A normal force and a tangential one at most 90% of the cone's reach.
            let normal_force = squeeze * rng.random_range(1.0..1.0 + 1e-3);
            let tangent = (unit(rng) - normal * normal.dot(&unit(rng))).normalize();
            let tangent = (tangent - normal * normal.dot(&tangent)).normalize();
            let force =
                normal * normal_force + tangent * (rng.random_range(0.0..0.9) * mu * normal_force);
            wrench_force += force;
            wrench_moment += (position - centre).cross(&force);
            contacts.push(grasp_force::model::ContactInput {
                position: position.as_slice().to_vec(),
                normal: normal.as_slice().to_vec(),
                tangent: None,
                friction: FrictionInput::Isotropic(mu),
                torsional_friction: None,
                max_normal_force: None,
                joints: None,
            });
        }
    }
    grasp_force::model::ProblemInput {
        contacts,
        load: grasp_force::model::LoadInput {
            force: (-wrench_force).as_slice().to_vec(),
            torque: Some((-wrench_moment).as_slice().to_vec()),
            point: Some(centre.as_slice().to_vec()),
        },
    }
}

#[test]
fn every_feasible_answer_on_tiny_friction_holds_in_exact_arithmetic() {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let (mut feasible, mut optimal, mut squeezes) = (0, 0, Vec::new());
    let total = 60;
    for draw in 0..total {
        let mu = 10f64.powf(rng.random_range(-9.0..-5.0));
        let input = squeezed_grasp(&mut rng, mu);
        let problem = Problem::from_input(&input, MAX_CONTACTS).expect("valid");
        let solution = exact::solve(
            &problem,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)
        .expect("solves");
        if assert_feasible_holds(&input, &solution, &format!("draw {draw}, mu {mu:.1e}")) {
            feasible += 1;
        }
        if solution.status == Status::Optimal {
            optimal += 1;
            squeezes.push(solution.norm / Scales::of(&problem).force);
        }
    }
    // The family is what was asked for: forces far larger than the load.
    let largest = squeezes.iter().copied().fold(0.0, f64::max);
    let smallest = squeezes.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!(
        "{optimal} of {total} optimal, {feasible} feasible; norms {smallest:.1e}..{largest:.1e} \
         times the force scale"
    );
    assert!(largest > 1e2, "squeeze at most {largest:.1e}");
    // And the exact solver still certifies (nearly) all of it, feasible.
    assert!(optimal >= total * 9 / 10, "{optimal} of {total} optimal");
    assert!(
        feasible >= optimal,
        "{feasible} feasible, {optimal} optimal"
    );
}

#[test]
fn feasible_keeps_its_definition_in_the_band() {
    for (name, torque) in [
        ("band-antipodal-1e-10.json", 1e-10),
        ("band-antipodal-1e-11.json", 1e-11),
    ] {
        let (input, request) = request_input(name);
        let solution = grasp_force::solve(&request).expect("solves");
        let scales = Scales::of(&request.problem);
        eprintln!(
            "{name}: {:?} feasible {} residuals {:?} detail {:?}",
            solution.status, solution.feasible, solution.residuals, solution.detail
        );
        // Its own residuals are within the tolerance that defines `feasible`...
        assert!(solution.residuals.within_tolerance(scales), "{name}");
        assert!(solution.residuals.equilibrium <= 2.0 * torque, "{name}");
        // ...so it is `feasible`, whatever the status, and exactly so.
        assert!(solution.feasible, "{name}: {:?}", solution.status);
        assert!(assert_feasible_holds(&input, &solution, name));
        match solution.status {
            Status::Infeasible => {
                let closest = solution.closest.as_ref().expect("a closest grasp");
                assert!(closest.certificate.is_some(), "{name}: a checked proof");
                let detail = solution.detail.as_deref().unwrap_or("");
                assert!(
                    detail.contains("within tolerance of one the grasp holds"),
                    "{detail}"
                );
            }
            Status::Optimal => {}
            other => panic!("{name}: {other:?}"),
        }
    }
}

/// Asserts that two certified intervals `[lower, upper]` overlap.
fn assert_overlap(a: (f64, f64), b: (f64, f64), what: &str) {
    assert!(
        a.0 <= b.1 && b.0 <= a.1,
        "{what}: [{:.17e}, {:.17e}] and [{:.17e}, {:.17e}] do not overlap",
        a.0,
        a.1,
        b.0,
        b.1
    );
}

fn interval(solution: &Solution) -> (f64, f64) {
    let norm = solution.objective_norm();
    (
        solution.lower_bound.expect("an optimum carries its bound"),
        norm,
    )
}

/// The worst case over `loads` on a family, and each load's cold solve: every cold
/// interval overlaps the family's answer for the same load, and the worst case's
/// interval `[max lower bound, max norm]` overlaps the interval of the cold solve of
/// its worst load (and lies above every cold lower bound).
fn assert_worst_case_overlaps_cold(
    problem: &Problem,
    loads: &[grasp_force::Load],
    objective: Objective,
    what: &str,
) -> bool {
    let budget = grasp_force::budget::Budget::UNLIMITED;
    let mut family = exact::Family::new();
    let worst = grasp_force::quality::worst_case(
        &mut family,
        problem,
        loads,
        objective,
        FrictionModel::Cone,
        &budget,
    )
    .expect("solves");
    if worst.status != Status::Optimal {
        return false;
    }
    let worst_interval = (
        worst.lower_bound.expect("a bound"),
        worst.norm.expect("a norm"),
    );
    let mut family = exact::Family::new();
    for (index, load) in loads.iter().enumerate() {
        let loaded = problem.with_load(*load);
        let cold = exact::solve(
            &loaded,
            &exact::ExactOptions::new(objective, FrictionModel::Cone),
        )
        .map(|(solution, _)| solution)
        .expect("solves");
        let warm = family
            .solve_within(&loaded, objective, FrictionModel::Cone, &budget)
            .expect("solves");
        if cold.status != Status::Optimal || warm.status != Status::Optimal {
            continue;
        }
        assert_overlap(
            interval(&cold),
            interval(&warm),
            &format!("{what}, load {index}"),
        );
        // The worst optimum is at least this load's.
        assert!(
            interval(&cold).0 <= worst_interval.1,
            "{what}: load {index}'s cold bound {:.17e} above the worst case's norm {:.17e}",
            interval(&cold).0,
            worst_interval.1
        );
        if index == worst.load {
            assert_overlap(worst_interval, interval(&cold), &format!("{what}, worst"));
        }
    }
    true
}

#[test]
fn the_certified_intervals_of_the_family_and_the_cold_solve_overlap() {
    // The repro: before, the worst case's norm was 1.4e-10 (relative) below the bound the
    // cold solve of its worst load certified.
    let bytes = repro("band-worst-case-batch.json");
    let value: serde_json::Value = serde_json::from_slice(&bytes).expect("JSON");
    let input: ProblemInput =
        serde_json::from_value(value["candidates"][0].clone()).expect("a problem");
    let problem = Problem::from_input(&input, MAX_CONTACTS).expect("valid");
    let loads: Vec<grasp_force::model::LoadInput> =
        serde_json::from_value(value["loads"].clone()).expect("loads");
    let loads: Vec<grasp_force::Load> = loads
        .iter()
        .map(|load| grasp_force::Load::from_input(load, "loads").expect("a load"))
        .collect();
    assert!(assert_worst_case_overlaps_cold(
        &problem,
        &loads,
        Objective::Normal,
        "repro"
    ));
    // And the cold repro body is that worst load.
    let (_, cold) = request_input("band-worst-case-cold.json");
    assert_eq!(cold.problem.load(), &loads[2]);

    // Generated: certified grasps, each under three loads a few 1e-10 apart.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut checked = 0;
    for seed in 0..12u64 {
        let input = grasp_force::scenario::feasible(
            seed,
            2 + (seed as usize % 4),
            grasp_force::scenario::ScenarioOptions {
                orthotropic: 0.3,
                torque_limited: 0.0,
            },
        );
        let problem = Problem::from_input(&input, MAX_CONTACTS).expect("valid");
        let base = *problem.load();
        let loads: Vec<grasp_force::Load> = (0..3)
            .map(|_| {
                let nudge = |v: Vector3<f64>, rng: &mut ChaCha8Rng| {
                    v.map(|x| x * (1.0 + rng.random_range(-3e-10..3e-10)))
                };
                let force = nudge(base.force(), &mut rng);
                let torque = nudge(base.torque(), &mut rng);
                let mut load = base.to_input();
                load.force = force.as_slice().to_vec();
                load.torque = Some(torque.as_slice().to_vec());
                grasp_force::Load::from_input(&load, "load").expect("a load")
            })
            .collect();
        for objective in [Objective::Normal, Objective::Total] {
            // (A load nudged off a two-finger grasp's reach is infeasible: nothing to compare.)
            if assert_worst_case_overlaps_cold(
                &problem,
                &loads,
                objective,
                &format!("seed {seed}, {objective:?}"),
            ) {
                checked += 1;
            }
        }
    }
    assert!(checked >= 16, "only {checked} of 24 worst cases optimal");
}

/// Every vector of a problem turned by `rotation`, tangents included where given.
fn rotated(input: &ProblemInput, rotation: &nalgebra::Rotation3<f64>) -> ProblemInput {
    let turn = |values: &mut Vec<f64>| {
        let turned = rotation * Vector3::new(values[0], values[1], values[2]);
        *values = turned.as_slice().to_vec();
    };
    let mut turned = input.clone();
    for contact in &mut turned.contacts {
        turn(&mut contact.position);
        turn(&mut contact.normal);
        if let Some(tangent) = &mut contact.tangent {
            turn(tangent);
        }
    }
    turn(&mut turned.load.force);
    if let Some(torque) = &mut turned.load.torque {
        turn(torque);
    }
    if let Some(point) = &mut turned.load.point {
        turn(point);
    }
    turned
}

fn norm_of(input: &ProblemInput, friction_model: FrictionModel) -> f64 {
    let problem = Problem::from_input(input, MAX_CONTACTS).expect("valid");
    let solution = exact::solve(
        &problem,
        &exact::ExactOptions::new(Objective::Total, friction_model),
    )
    .map(|(solution, _)| solution)
    .expect("solves");
    assert_eq!(solution.status, Status::Optimal, "{:?}", solution.detail);
    solution.norm
}

/// What the docs state (README, api/openapi.yaml): a problem and its rotation get the
/// same answer under the cone, and under a pyramid when every tangent is given; a
/// default tangent is the one `model::default_tangent` derives from the normal and the
/// world axes, so a pyramid of default tangents does not turn with the problem
/// (the repro: 0.43345 against 0.42229).
#[test]
fn rotation_invariance_holds_as_the_docs_state_it() {
    let bytes = repro("pyramid-rotation.json");
    let value: serde_json::Value = serde_json::from_slice(&bytes).expect("JSON");
    let original: ProblemInput =
        serde_json::from_value(value["original"]["problem"].clone()).expect("a problem");
    let turned_body: ProblemInput =
        serde_json::from_value(value["rotated"]["problem"].clone()).expect("a problem");
    let pyramid = FrictionModel::Pyramid(6);
    // The cone: the repro's two bodies agree.
    let (a, b) = (
        norm_of(&original, FrictionModel::Cone),
        norm_of(&turned_body, FrictionModel::Cone),
    );
    assert!((a - b).abs() <= 1e-9 * a, "cone: {a} vs {b}");
    // A default tangent is `default_tangent` of the normal: giving it changes nothing.
    let problem = Problem::from_input(&original, MAX_CONTACTS).expect("valid");
    let mut given = original.clone();
    for (contact, parsed) in given.contacts.iter_mut().zip(problem.contacts()) {
        assert_eq!(
            parsed.tangent(),
            grasp_force::model::default_tangent(&parsed.normal())
        );
        contact.tangent = Some(parsed.tangent().as_slice().to_vec());
    }
    let (defaulted, explicit) = (norm_of(&original, pyramid), norm_of(&given, pyramid));
    assert!(
        (defaulted - explicit).abs() <= 1e-12 * defaulted,
        "{defaulted} vs {explicit}"
    );
    // With the tangents given, rotations keep the pyramid's answer.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..8 {
        let rotation = nalgebra::Rotation3::from_euler_angles(
            rng.random_range(-3.0..3.0),
            rng.random_range(-1.5..1.5),
            rng.random_range(-3.0..3.0),
        );
        for friction_model in [pyramid, FrictionModel::Pyramid(4), FrictionModel::Cone] {
            let (a, b) = (
                norm_of(&given, friction_model),
                norm_of(&rotated(&given, &rotation), friction_model),
            );
            assert!((a - b).abs() <= 1e-9 * a, "{friction_model:?}: {a} vs {b}");
        }
    }
}
