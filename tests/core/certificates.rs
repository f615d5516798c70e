//! Every claim is verified before it is made (issue 10): the bodies of the independent
//! attack (`tests/repros/`, copied from the round's shared repros) get the right outcome,
//! every `infeasible` carries a Farkas certificate that an independent check here accepts,
//! every `optimal` carries a lower bound within the stated gap, and no EP answer is
//! feasible below that bound.
//!
//! The independent check of a certificate is written out here from its definition, not
//! with the library's `certify` module: along the certificate's direction `y` every
//! contact force inside its cone pushes the object no further than 0
//! (`v_n + |(mu_1 v_t1, mu_2 v_t2)| <= 0` for `v = R^T (y_F + y_M x (p - about) / length)`),
//! while the load needs a positive push (`y . w > 0`).

use grasp_force::check::FEASIBILITY_TOLERANCE;
use grasp_force::model::{FrictionInput, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scale::Frame;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status, exact, parse};
use nalgebra::Vector3;

fn repro(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/repros/{name}.json", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(path).expect("the repro bodies ship with the tests")
}

fn solve_request(name: &str) -> Solution {
    let request = parse::request_or_problem(&repro(name), MAX_CONTACTS).expect("a valid body");
    grasp_force::solve(&request).expect("solves")
}

#[test]
fn a_grasp_far_from_the_origin_is_not_called_infeasible() {
    // Before: `infeasible` with a closest residual of 5386 (moments about the origin).
    let offset = solve_request("offset-normal");
    let translated = solve_request("translated-normal");
    let total = solve_request("offset-total");
    for (name, solution) in [
        ("offset", &offset),
        ("translated", &translated),
        ("total", &total),
    ] {
        assert_eq!(
            solution.status,
            Status::Optimal,
            "{name}: {:?}",
            solution.detail
        );
        assert!(solution.feasible, "{name}");
        let bound = solution.lower_bound.expect("an optimum carries its bound");
        assert!(bound <= solution.objective_norm() * (1.0 + 1e-12), "{name}");
    }
    // The same physics: the same certified optimum.
    let (a, b) = (offset.objective_norm(), translated.objective_norm());
    assert!((a - b).abs() <= 1e-9 * a, "{a} vs {b}");
    // `total` minimises the whole norm, so its normal norm is no smaller.
    assert!(total.normal_norm >= offset.normal_norm * (1.0 - 1e-9));
}

#[test]
fn an_ep_answer_is_never_feasible_below_the_certified_bound() {
    // Before: the exact answer claimed an optimum of 8.4e-6 and the EP's feasible
    // answer of 5.6e-9 got a gap of -0.9993.
    let solution = solve_request("below-optimum");
    let optimum = solution
        .optimum
        .expect("a certified optimum to compare with");
    assert!(optimum.lower_bound <= optimum.norm);
    if solution.feasible {
        assert!(
            solution.objective_norm() >= optimum.lower_bound * (1.0 - 1e-7),
            "{} below {}",
            solution.objective_norm(),
            optimum.lower_bound
        );
        assert!(optimum.gap >= -1e-7, "gap {}", optimum.gap);
    }
    assert!(
        !solution.detail.as_deref().unwrap_or("").starts_with("bug"),
        "{:?}",
        solution.detail
    );
}

#[test]
fn feasible_means_small_against_the_problem_not_the_answer() {
    // Before: `feasible: true` with an unbalanced moment of 1.8e133 against a load of
    // 1e-300 (the tolerance followed the answer's own forces).
    let request =
        parse::request_or_problem(&repro("feasible-large-residual"), MAX_CONTACTS).unwrap();
    let solution = grasp_force::solve(&request).unwrap();
    let scale = Frame::of(&request.problem).force;
    if solution.feasible {
        assert!(solution.residuals.equilibrium <= FEASIBILITY_TOLERANCE * scale);
        assert!(solution.residuals.friction <= FEASIBILITY_TOLERANCE * scale);
    }
    assert!(
        !solution.feasible || solution.residuals.equilibrium <= 1e-9 * scale,
        "{:?}",
        solution.residuals
    );
}

/// The independent check of a certificate described at the top of this file, for grasps
/// without torque limits.
fn certificate_holds(problem: &Problem, solution: &Solution) -> Result<(), String> {
    let closest = solution.closest.as_ref().ok_or("no closest grasp")?;
    let certificate = closest.certificate.ok_or("no certificate")?;
    let y = certificate.direction;
    let (y_force, y_moment) = (
        Vector3::new(y[0], y[1], y[2]),
        Vector3::new(y[3], y[4], y[5]),
    );
    let about = Vector3::from(certificate.about);
    // For a force r inside its cone, y's pull on it is at most |r| max(0, v_n +
    // |(mu_1 v_t1, mu_2 v_t2)|) (Cauchy-Schwarz on the scaled tangential part).
    let mut push: f64 = 0.0;
    for contact in problem.contacts() {
        let arm = (contact.position() - about) / certificate.length;
        let pull = y_force + y_moment.cross(&arm);
        let (n, t, b) = (
            contact.normal().dot(&pull),
            contact.tangent().dot(&pull),
            contact.bitangent().dot(&pull),
        );
        let [mu_1, mu_2] = contact.friction().mu();
        push += (n + (mu_1 * t).hypot(mu_2 * b)).max(0.0);
    }
    // The load's need along y: w = -(F, (point - about) x F + torque), moments over the
    // length as in the direction.
    let load = problem.load();
    let moment = (load.point() - about).cross(&load.force()) + load.torque();
    let need = -(y_force.dot(&load.force()) + y_moment.dot(&moment) / certificate.length);
    if need <= 0.0 {
        return Err(format!("the load needs no push along y ({need:e})"));
    }
    // Balance needs sum y . G r = need, so some contact force exceeds need / push. The
    // status `infeasible` claims at least INFEASIBILITY_FORCE_BOUND times the load's
    // force scale (the certificate's own `force_bound` comes from the library's exact
    // projection, tighter than this bound, so it is not compared).
    let reach = if push > 0.0 {
        need / push
    } else {
        f64::INFINITY
    };
    if reach < exact::INFEASIBILITY_FORCE_BOUND * Frame::of(problem).force * (1.0 - 1e-6) {
        return Err(format!(
            "rules out forces only up to {reach:e} (claims {:e})",
            certificate.force_bound
        ));
    }
    Ok(())
}

#[test]
fn every_infeasible_answer_carries_a_certificate_an_independent_check_accepts() {
    let mut checked = 0;
    for seed in 0..300 {
        let contacts = 2 + (seed as usize % 7);
        let options = ScenarioOptions {
            orthotropic: 0.4,
            torque_limited: 0.0,
        };
        let mut input: ProblemInput = scenario::infeasible(seed, contacts, options);
        if seed % 3 == 0 {
            // Friction from 1e-3 to 1e2 too (infeasible all the same: every finger pushes
            // up). The check's bound on a contact's pull, |r| (v_n + |mu v_t|)^+, loosens as
            // the cone widens; past 1e2 it can no longer confirm what the library's exact
            // projection proves.
            for contact in &mut input.contacts {
                contact.friction = FrictionInput::Isotropic(10f64.powf((seed % 6) as f64 - 3.0));
            }
        }
        let problem = Problem::from_input(&input, MAX_CONTACTS).unwrap();
        for objective in [Objective::Total, Objective::Normal] {
            let solution = exact::solve(
                &problem,
                &exact::ExactOptions::new(objective, FrictionModel::Cone),
            )
            .map(|(solution, _)| solution)
            .unwrap();
            assert_eq!(solution.status, Status::Infeasible, "seed {seed}");
            if let Err(why) = certificate_holds(&problem, &solution) {
                panic!("seed {seed} {objective:?}: {why}");
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 600);
}

#[test]
fn every_optimal_answer_carries_its_bound_and_no_ep_answer_beats_it() {
    for seed in 0..40 {
        let problem = scenario::certified(seed, 3 + (seed as usize % 6), ScenarioOptions::MIXED)
            .expect("a certified grasp");
        for objective in [Objective::Total, Objective::Normal] {
            let exact = exact::solve(
                &problem,
                &exact::ExactOptions::new(objective, FrictionModel::Cone),
            )
            .map(|(solution, _)| solution)
            .unwrap();
            assert_eq!(exact.status, Status::Optimal, "seed {seed}");
            let bound = exact.lower_bound.expect("an optimum carries its bound");
            let norm = exact.objective_norm();
            let scale = Frame::of(&problem).force;
            // The forces pass the checks to FEASIBILITY_TOLERANCE, so their norm may sit
            // that hair below the true optimum, and below the bound.
            assert!(
                norm - bound <= exact::OPTIMALITY_GAP * norm.max(scale)
                    && bound <= norm + FEASIBILITY_TOLERANCE * scale,
                "seed {seed}: [{bound}, {norm}]"
            );
            let encoding = if objective == Objective::Total {
                "dual"
            } else {
                "null_space"
            };
            let solver = serde_json::json!({"method": "ep", "objective": objective,
                "encoding": encoding, "seed": seed, "max_generations": 400});
            let input = serde_json::from_value(solver).unwrap();
            let config = grasp_force::SolverConfig::from_input(&input, "solver").unwrap();
            let ep =
                grasp_force::solve(&grasp_force::Request::new(problem.clone(), config)).unwrap();
            if ep.feasible {
                assert!(
                    ep.objective_norm() >= bound * (1.0 - 1e-7),
                    "seed {seed} {objective:?}: EP {} below the bound {bound}",
                    ep.objective_norm()
                );
            }
        }
    }
}

/// Torque limits that bind or make a grasp infeasible, under the cone and the inscribed
/// pyramid: every answer is certified either way (measured before the pyramid's
/// candidate slack was cut to a few ulps: 4 of 400 pyramid answers were `inaccurate`, their
/// certificates inflated by the slack).
#[test]
fn torque_limited_grasps_are_certified_optimal_or_infeasible() {
    let mut statuses = std::collections::BTreeMap::new();
    for seed in 0..200u64 {
        let options = ScenarioOptions {
            orthotropic: 0.3,
            torque_limited: 1.0,
        };
        let mut input = scenario::feasible(seed, 3 + (seed as usize % 6), options);
        let shrink = [1.0, 0.3, 0.1, 0.03][seed as usize % 4];
        for contact in &mut input.contacts {
            if let Some(joints) = &mut contact.joints {
                joints.torque_min.iter_mut().for_each(|v| *v *= shrink);
                joints.torque_max.iter_mut().for_each(|v| *v *= shrink);
            }
        }
        let problem = Problem::from_input(&input, MAX_CONTACTS).unwrap();
        for objective in [Objective::Total, Objective::Normal] {
            for model in [FrictionModel::Cone, FrictionModel::Pyramid(8)] {
                let solution = exact::solve(&problem, &exact::ExactOptions::new(objective, model))
                    .map(|(solution, _)| solution)
                    .unwrap();
                *statuses
                    .entry(format!("{:?}", solution.status))
                    .or_insert(0) += 1;
                match solution.status {
                    Status::Optimal => assert!(solution.lower_bound.is_some()),
                    Status::Infeasible => assert!(
                        solution
                            .closest
                            .as_ref()
                            .is_some_and(|closest| closest.certificate.is_some()),
                        "seed {seed}: {:?}",
                        solution.detail
                    ),
                    other => panic!(
                        "seed {seed} {objective:?} {model:?}: {other:?}: {:?}",
                        solution.detail
                    ),
                }
            }
        }
    }
    // Both outcomes occur: the shrunk limits make some grasps infeasible.
    assert!(statuses.len() == 2, "{statuses:?}");
}
