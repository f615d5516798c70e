//! The margins and the worst case on the contacts of real hands (soft fingers,
//! frictionless contacts, normal force limits), and the friction margin's bound
//! programs, against an independent computation: bisections and solves of cold
//! Clarabel programs (`exact::solve` with `ConicSolver::Clarabel`), each step's status
//! (`optimal` / `infeasible`, the latter only with a checked certificate) the verdict.

use grasp_force::budget::Budget;
use grasp_force::exact::{self, ConicSolver, ExactOptions};
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::{FrictionInput, Load, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::quality::{self, Family, FrictionStatus, MarginStatus};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status};
use nalgebra::Vector3;

const CONE: FrictionModel = FrictionModel::Cone;

fn problem(input: &ProblemInput) -> Problem {
    Problem::from_input(input, MAX_CONTACTS).expect("a valid generated grasp")
}

/// The independent solve: Clarabel, cold, on the exact cones.
fn clarabel(problem: &Problem) -> Solution {
    exact::solve(
        problem,
        &ExactOptions::new(Objective::Total, CONE).using(ConicSolver::Clarabel),
    )
    .expect("Clarabel accepts the program")
    .0
}

/// Held (`Some(true)`), certified not held (`Some(false)`), or neither, by Clarabel.
fn held(problem: &Problem) -> Option<bool> {
    let solution = clarabel(problem);
    match solution.status {
        Status::Optimal => Some(true),
        Status::Infeasible => Some(false),
        _ => solution.feasible.then_some(true),
    }
}

fn at_friction(problem: &Problem, factor: f64) -> Problem {
    problem
        .with_friction_scaled(factor)
        .expect("a finite positive factor")
}

/// The kinds of grasps checked: point contacts, soft fingers (all, or every other),
/// one frictionless contact among soft ones, and random grasps of four fingers on a
/// sphere (whose least factor is often approached only by ever larger squeezes).
#[derive(Debug, Clone, Copy)]
enum Kind {
    Point,
    AllSoft,
    Mixed,
    Frictionless,
    Sphere,
}

fn generated(kind: Kind, seed: u64) -> Problem {
    if let Kind::Sphere = kind {
        return on_sphere(seed);
    }
    let contacts = 3 + (seed as usize % 4);
    let options = ScenarioOptions {
        orthotropic: 0.3,
        torque_limited: 0.0,
    };
    let mut input = scenario::feasible(seed, contacts, options);
    for (index, contact) in input.contacts.iter_mut().enumerate() {
        let gamma = 0.02 + 0.05 * ((seed as usize + index) % 4) as f64;
        match kind {
            Kind::AllSoft => contact.torsional_friction = Some(gamma),
            Kind::Mixed if index % 2 == 0 => contact.torsional_friction = Some(gamma),
            Kind::Frictionless if index == 0 => contact.friction = FrictionInput::Isotropic(0.0),
            Kind::Frictionless => contact.torsional_friction = Some(gamma),
            _ => {}
        }
    }
    problem(&input)
}

/// Four fingers on a sphere of radius 5 cm, normals tilted up to 30 degrees from the
/// inward radius, friction 0.5, a weight at a point near the centre (the batch
/// benchmark's grasps, `scripts/measure-rate-candidates.py`, drawn here in Rust).
fn on_sphere(seed: u64) -> Problem {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let unit = |rng: &mut rand_chacha::ChaCha8Rng| loop {
        let v = Vector3::new(
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
            rng.random::<f64>() - 0.5,
        );
        if v.norm() > 0.05 && v.norm() <= 0.5 {
            return v.normalize();
        }
    };
    let contacts: Vec<serde_json::Value> = (0..4)
        .map(|_| {
            let p = unit(&mut rng);
            let sideways = unit(&mut rng);
            let perpendicular = (sideways - p * p.dot(&sideways)).normalize();
            let tilt = 0.5 * rng.random::<f64>();
            let normal = -p * tilt.cos() + perpendicular * tilt.sin();
            serde_json::json!({
                "position": [0.05 * p.x, 0.05 * p.y, 0.05 * p.z],
                "normal": [normal.x, normal.y, normal.z],
                "friction": 0.5,
            })
        })
        .collect();
    let mass = 0.1 + 0.9 * rng.random::<f64>();
    let input: ProblemInput = serde_json::from_value(serde_json::json!({
        "contacts": contacts,
        "load": {"force": [0.0, 0.0, -9.81 * mass], "point": [0.002, -0.001, 0.003]},
    }))
    .expect("a problem");
    problem(&input)
}

/// The least factor by an independent bisection on Clarabel's verdicts: the largest
/// factor certified not held and the least held, after `steps` halvings of `[0, 64]`
/// (a step Clarabel decides neither way ends it: the bracket so far is still right).
fn reference_bracket(problem: &Problem, steps: u32) -> (f64, f64) {
    let (mut low, mut high) = (0.0, 64.0);
    for _ in 0..steps {
        let middle = 0.5 * (low + high);
        match held(&at_friction(problem, middle)) {
            Some(true) => high = middle,
            Some(false) => low = middle,
            None => break,
        }
    }
    (low, high)
}

/// Every kind of grasp: the friction margin's bracket overlaps the independent
/// bisection's (each lower end at most the other's upper end, both being certified),
/// is at most 5 % wide (most are within the tolerance), and Clarabel agrees at each end
/// moved outwards a little: held just above `upper`, not held just below `lower`.
#[test]
fn the_friction_margin_agrees_with_an_independent_bisection_on_every_kind_of_contact() {
    let mut family = Family::new();
    let mut tight = 0;
    let mut checked = 0;
    for kind in [
        Kind::Point,
        Kind::AllSoft,
        Kind::Mixed,
        Kind::Frictionless,
        Kind::Sphere,
    ] {
        for seed in 0..4 {
            let problem = generated(kind, seed);
            let name = format!("{kind:?} seed {seed}");
            let margin = quality::friction_margin(&mut family, &problem, CONE, &Budget::UNLIMITED)
                .expect("no solver error");
            let (reference_low, reference_high) = reference_bracket(&problem, 24);
            match margin.status {
                FrictionStatus::Found => {
                    let (lower, upper) = (margin.lower.unwrap(), margin.upper.unwrap());
                    assert!(0.0 <= lower && lower <= upper, "{name}: {margin:?}");
                    assert!(
                        lower <= reference_high * (1.0 + 1e-9)
                            && reference_low <= upper * (1.0 + 1e-9),
                        "{name}: [{lower}, {upper}] against the reference \
                         [{reference_low}, {reference_high}]"
                    );
                    let width = (upper - lower) / upper;
                    assert!(width <= 0.05, "{name}: width {width}");
                    if width <= 1.01 * quality::FRICTION_TOLERANCE {
                        tight += 1;
                    }
                    let above =
                        [1e-3, 1e-2, 3e-2].map(|e| held(&at_friction(&problem, upper * (1.0 + e))));
                    assert!(
                        !above.contains(&Some(false)) && above.contains(&Some(true)),
                        "{name}: not held just above {upper}: {above:?}"
                    );
                    if lower > 0.0 {
                        assert!(margin.certificate.is_some(), "{name}: lower is certified");
                        let below =
                            [1e-3, 1e-2].map(|e| held(&at_friction(&problem, lower * (1.0 - e))));
                        assert!(
                            !below.contains(&Some(true)) && below.contains(&Some(false)),
                            "{name}: held just below {lower}: {below:?}"
                        );
                    }
                    checked += 1;
                }
                FrictionStatus::Frictionless => {
                    assert!(reference_low == 0.0, "{name}: {reference_low}");
                    assert_eq!(
                        held(&at_friction(&problem, 1e-9)),
                        Some(true),
                        "{name}: held with a billionth of the friction"
                    );
                }
                other => panic!("{name}: {other:?}: {margin:?}"),
            }
        }
    }
    assert!(checked >= 16, "only {checked} grasps had a finite margin");
    assert!(
        tight * 2 >= checked,
        "only {tight} of {checked} brackets tight"
    );
}

/// The friction factor scales a soft finger's torsional friction with its friction
/// (the torsional limit is friction too), and leaves a frictionless contact
/// frictionless.
#[test]
fn the_friction_factor_scales_torsional_friction_and_keeps_frictionless_contacts() {
    let problem = generated(Kind::Frictionless, 1);
    let scaled = at_friction(&problem, 2.5);
    for (contact, scaled) in problem.contacts().iter().zip(scaled.contacts()) {
        if contact.friction().is_frictionless() {
            assert!(scaled.friction().is_frictionless());
            assert_eq!(scaled.torsional_friction(), 0.0);
        } else {
            assert_eq!(
                scaled.friction().mu(),
                contact.friction().mu().map(|mu| mu * 2.5)
            );
            assert_eq!(
                scaled.torsional_friction(),
                contact.torsional_friction() * 2.5
            );
        }
    }
}

/// Force limits on every contact bound the admissible set, so the load margin is
/// bounded (finite), with a certificate for bounded sets at its upper end: Clarabel
/// holds the load just below `lower` times it and proves it not held just above
/// `upper` times it. With caps 1.5 times the grasp's own largest normal force the
/// margin is at least 1 (the grasp holds its load), at most the caps' share.
#[test]
fn force_limits_bound_the_load_margin_with_a_checked_certificate() {
    let mut family = Family::new();
    let mut bounded = 0;
    for seed in 0..8 {
        let mut input = scenario::feasible(seed, 3 + (seed as usize % 4), ScenarioOptions::MIXED);
        if seed % 2 == 1 {
            for contact in &mut input.contacts {
                contact.torsional_friction = Some(0.03);
                contact.joints = None;
            }
        }
        let free = problem(&input);
        let optimum = clarabel(&free);
        assert_eq!(optimum.status, Status::Optimal, "seed {seed}");
        let largest = optimum
            .world_forces()
            .iter()
            .zip(free.contacts())
            .map(|(force, contact)| contact.normal().dot(force))
            .fold(0.0, f64::max);
        for contact in &mut input.contacts {
            contact.max_normal_force = Some(1.5 * largest);
        }
        let capped = problem(&input);
        let margin = quality::load_margin(&mut family, &capped, CONE, &Budget::UNLIMITED)
            .expect("no solver error");
        let name = format!("seed {seed}");
        assert_eq!(margin.status, MarginStatus::Bounded, "{name}: {margin:?}");
        bounded += 1;
        let (lower, upper) = (margin.lower.unwrap(), margin.upper.unwrap());
        assert!(lower <= upper && lower >= 1.0 - 1e-9, "{name}: {margin:?}");
        assert!(margin.certificate.is_some(), "{name}");
        let at = |multiple: f64| {
            capped.with_load(capped.load().scaled(multiple).expect("a finite load"))
        };
        assert_eq!(
            held(&at(lower * (1.0 - 1e-3))),
            Some(true),
            "{name}: below lower"
        );
        assert_eq!(
            held(&at(upper * (1.0 + 1e-3))),
            Some(false),
            "{name}: above upper"
        );
    }
    assert_eq!(bounded, 8);
}

/// The worst case over loads on soft and mixed grasps is the largest of Clarabel's
/// optima for the loads, load by load.
#[test]
fn the_worst_case_on_soft_fingers_is_the_largest_clarabel_optimum() {
    let mut family = Family::new();
    for (kind, seed) in [
        (Kind::AllSoft, 2),
        (Kind::Mixed, 3),
        (Kind::Frictionless, 5),
    ] {
        let problem = generated(kind, seed);
        let loads: Vec<Load> = [0.6, 0.9, 1.2]
            .iter()
            .map(|&multiple| problem.load().scaled(multiple).expect("a finite load"))
            .collect();
        let worst = quality::worst_case(
            &mut family,
            &problem,
            &loads,
            Objective::Total,
            CONE,
            &Budget::UNLIMITED,
        )
        .expect("no solver error");
        let norms: Vec<Option<f64>> = loads
            .iter()
            .map(|load| {
                let solution = clarabel(&problem.with_load(*load));
                (solution.status == Status::Optimal).then(|| solution.objective_norm())
            })
            .collect();
        let name = format!("{kind:?} seed {seed}");
        if norms.iter().all(Option::is_some) {
            assert_eq!(worst.status, Status::Optimal, "{name}: {worst:?}");
            let largest = norms.iter().flatten().copied().fold(0.0, f64::max);
            let norm = worst.norm.unwrap();
            assert!(
                (norm - largest).abs() <= 1e-6 * largest,
                "{name}: {norm} against {largest}"
            );
            assert!(worst.lower_bound.unwrap() <= norm * (1.0 + 1e-9), "{name}");
        } else {
            assert_ne!(worst.status, Status::Optimal, "{name}: {worst:?}");
        }
    }
}
