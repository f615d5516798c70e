//! Input built to break things: extreme magnitudes, subnormals, signed zeros, extreme
//! friction, near-parallel tangents, coincident or duplicated contacts, zero loads,
//! zero Jacobian columns, deep or long JSON, wrong types. Each gets a path-named error or
//! an answer whose own evidence holds up; nothing panics.

use grasp_force::model::{JointsInput, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status, exact, parse};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use serde_json::{Value, json};

/// What a solve of adversarial input may honestly say: a feasible optimum, an
/// infeasibility with its closest grasp (or the reason there is none), or an explicit
/// `inaccurate` with a reason. Never an `optimal` that fails its own checks.
fn assert_honest(solution: &Solution) {
    match solution.status {
        Status::Optimal => assert!(solution.feasible, "optimal but {:?}", solution.residuals),
        Status::Infeasible => {
            assert!(!solution.feasible);
            match &solution.closest {
                Some(closest) => assert!(closest.residual > 0.0),
                None => assert!(solution.detail.is_some()),
            }
        }
        Status::Inaccurate => assert!(solution.detail.is_some()),
        other => panic!("the exact solver never reports {other:?}"),
    }
    assert!(solution.norm.is_finite() && solution.normal_norm.is_finite());
}

/// Parses `value`; on success solves it exactly and checks the answer's honesty; on
/// failure checks that the error names a field (or the document) and says something.
fn parse_and_solve(value: &Value) -> Result<Solution, grasp_force::InputError> {
    let bytes = serde_json::to_vec(value).expect("serialisable");
    match parse::problem(&bytes) {
        Ok(problem) => {
            let solution = exact::solve(
                &problem,
                &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
            )
            .map(|(solution, _)| solution)
            .expect("the conic program is well formed");
            assert_honest(&solution);
            Ok(solution)
        }
        Err(error) => {
            assert!(!error.message.is_empty());
            Err(error)
        }
    }
}

fn base() -> Value {
    serde_json::to_value(scenario::feasible(11, 4, ScenarioOptions::default())).unwrap()
}

fn extreme_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        Just(f64::MIN_POSITIVE / 4.0),
        Just(5e-324),
        Just(f64::MAX),
        (-1e6f64..1e6),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    /// Any numeric field replaced by an extreme value.
    #[test]
    fn extreme_numbers_anywhere(contact in 0usize..4, field in 0usize..5, index in 0usize..3, value in extreme_number()) {
        let mut problem = base();
        let target = match field {
            0 => &mut problem["contacts"][contact]["position"][index],
            1 => &mut problem["contacts"][contact]["normal"][index],
            2 => &mut problem["contacts"][contact]["tangent"][index],
            3 => &mut problem["load"]["force"][index],
            _ => &mut problem["load"]["torque"][index],
        };
        *target = json!(value);
        let _ = parse_and_solve(&problem);
    }

    #[test]
    fn extreme_friction(mu in prop_oneof![Just(1e-12), Just(1e12), Just(1e-300), Just(1e300), 1e-6f64..1e6]) {
        let mut problem = base();
        for contact in problem["contacts"].as_array_mut().unwrap() {
            contact["friction"] = json!(mu);
        }
        let _ = parse_and_solve(&problem);
    }

    #[test]
    fn near_parallel_tangents(epsilon in prop_oneof![Just(1e-7), Just(1e-5), Just(1e-3), Just(1e-12)]) {
        let mut problem = base();
        let normal = problem["contacts"][0]["normal"].clone();
        let tangent: Vec<f64> = normal
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .map(|(k, v)| v.as_f64().unwrap() + if k == 0 { epsilon } else { 0.0 })
            .collect();
        problem["contacts"][0]["tangent"] = json!(tangent);
        if let Err(error) = parse_and_solve(&problem) {
            prop_assert_eq!(error.path, "contacts[0].tangent");
        }
    }

    /// Every field given a value of the wrong type gets an error at that field.
    #[test]
    fn wrong_types_everywhere(contact in 0usize..4, field in prop::sample::select(vec!["position", "normal", "friction", "tangent"]), replacement in prop_oneof![Just(json!("text")), Just(json!(null)), Just(json!({})), Just(json!(true)), Just(json!([[1.0]]))]) {
        let mut problem = base();
        // `null` is how JSON says "absent", which an optional tangent may be.
        let absent_tangent = field == "tangent" && replacement.is_null();
        problem["contacts"][contact][field] = replacement;
        if absent_tangent {
            prop_assert!(parse_and_solve(&problem).is_ok());
            return Ok(());
        }
        let error = parse_and_solve(&problem).expect_err("wrong type");
        let prefix = format!("contacts[{contact}]");
        prop_assert!(error.path.starts_with(&prefix), "{}", error);
    }
}

#[test]
fn all_contacts_at_one_point_and_duplicates() {
    let mut problem = base();
    for contact in problem["contacts"].as_array_mut().unwrap() {
        contact["position"] = json!([0.0, 0.0, 0.0]);
    }
    parse_and_solve(&problem).expect("valid input");
    let mut duplicated = base();
    let first = duplicated["contacts"][0].clone();
    duplicated["contacts"] = json!([first.clone(), first.clone(), first]);
    parse_and_solve(&duplicated).expect("valid input");
}

#[test]
fn a_zero_load_with_zero_torque_limits() {
    let mut input = scenario::feasible(5, 3, ScenarioOptions::default());
    input.load.force = vec![-0.0, 0.0, -0.0];
    input.load.torque = Some(vec![0.0; 3]);
    input.contacts[0].joints = Some(JointsInput {
        jacobian: vec![vec![0.0, 1.0], vec![0.0, 0.0], vec![0.0, 0.0]],
        torque_min: vec![0.0, 0.0],
        torque_max: vec![0.0, 0.0],
    });
    let value = serde_json::to_value(&input).unwrap();
    let solution = parse_and_solve(&value).expect("valid");
    assert_eq!(solution.status, Status::Optimal);
    assert_eq!(solution.norm, 0.0);
}

#[test]
fn a_zero_jacobian_column_with_limits_excluding_zero_is_infeasible() {
    // Joint 0 has no lever on the fingertip (zero column), so its torque is always 0,
    // which a limit of [1, 2] forbids: no force at all satisfies this finger.
    let mut input = scenario::feasible(5, 3, ScenarioOptions::default());
    input.contacts[0].joints = Some(JointsInput {
        jacobian: vec![vec![0.0], vec![0.0], vec![0.0]],
        torque_min: vec![1.0],
        torque_max: vec![2.0],
    });
    let problem = Problem::from_input(&input, MAX_CONTACTS).unwrap();
    let solution = exact::solve(
        &problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert_eq!(solution.status, Status::Infeasible);
    assert!(solution.closest.is_none());
}

#[test]
fn the_contact_limit_and_one_past_it() {
    let at_limit = scenario::feasible(1, MAX_CONTACTS, ScenarioOptions::default());
    let solution = parse_and_solve(&serde_json::to_value(&at_limit).unwrap()).expect("valid");
    assert_eq!(solution.status, Status::Optimal);
    let past = scenario::feasible(1, MAX_CONTACTS + 1, ScenarioOptions::default());
    let error = parse_and_solve(&serde_json::to_value(&past).unwrap()).expect_err("too many");
    assert_eq!(error.path, "contacts");
}

#[test]
fn deeply_nested_and_very_long_json() {
    // The parser refuses to recurse without bound instead of overflowing its stack.
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    assert!(parse::problem(deep.as_bytes()).is_err());
    // A document is an object, so the nesting that reaches the recursion limit is inside one.
    let deep_in_object = format!(r#"{{"deep": {deep}}}"#);
    let error = parse::from_json::<Value>(deep_in_object.as_bytes()).expect_err("nested");
    assert!(error.message.contains("nested too deeply"), "{error}");
    let deep_field = format!(
        r#"{{"contacts": {}{}, "load": {{"force": [0, 0, 1]}}}}"#,
        "[".repeat(10_000),
        "]".repeat(10_000)
    );
    assert!(parse::problem(deep_field.as_bytes()).is_err());
    let long = format!(
        r#"{{"contacts": [{}], "load": {{"force": [0, 0, 1]}}}}"#,
        vec![r#"{"position": [0,0,0], "normal": [1,0,0], "friction": 0.5}"#; 10_000].join(",")
    );
    let error = parse::problem(long.as_bytes()).expect_err("too many contacts");
    assert_eq!(error.path, "contacts");
    let input: Result<ProblemInput, _> = parse::from_json(long.as_bytes());
    assert!(input.is_ok(), "the long document itself is well formed");
}
