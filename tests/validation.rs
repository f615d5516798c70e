//! Every kind of bad input is refused at the edge with an error naming the field by its
//! JSON path; nothing panics.

use grasp_force::InputError;
use grasp_force::model::MAX_CONTACTS;
use grasp_force::parse;
use serde_json::{Value, json};

fn valid_problem() -> Value {
    json!({
        "contacts": [
            { "position": [0.0, 0.75, 0.75], "normal": [1.0, 0.0, 0.0],
              "tangent": [0.0, 1.0, 0.0], "friction": 0.6 },
            { "position": [0.75, 0.0, 0.75], "normal": [0.0, 1.0, 0.0],
              "tangent": [1.0, 0.0, 0.0], "friction": [0.6, 0.5] },
            { "position": [0.75, 0.75, 0.0], "normal": [0.0, 0.0, 1.0],
              "friction": 0.6,
              "joints": { "jacobian": [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]],
                          "torque_min": [-10.0, -10.0], "torque_max": [10.0, 10.0] } }
        ],
        "load": { "force": [0.0, 0.0, -5.0], "torque": [0.0, 0.0, 0.0], "point": [0.5, 0.5, 0.5] }
    })
}

fn problem_error(problem: &Value) -> InputError {
    let bytes = serde_json::to_vec(problem).unwrap();
    parse::problem(&bytes).expect_err("the problem is invalid")
}

fn request_error(request: &Value) -> InputError {
    let bytes = serde_json::to_vec(request).unwrap();
    parse::request(&bytes, MAX_CONTACTS).expect_err("the request is invalid")
}

/// Applies `edit` to a valid problem and expects an error at `path`.
fn expect_problem_error(edit: impl FnOnce(&mut Value), path: &str, message_part: &str) {
    let mut problem = valid_problem();
    edit(&mut problem);
    let error = problem_error(&problem);
    assert_eq!(error.path, path, "{error}");
    assert!(
        error.message.contains(message_part),
        "message {:?} lacks {message_part:?}",
        error.message
    );
}

#[test]
fn the_valid_problem_parses() {
    let bytes = serde_json::to_vec(&valid_problem()).unwrap();
    let problem = parse::problem(&bytes).expect("valid");
    assert_eq!(problem.contacts().len(), 3);
    // No tangent given: the world axis least aligned with the normal (x, first on ties).
    let tangent = problem.contacts()[2].tangent();
    assert_eq!([tangent.x, tangent.y, tangent.z], [1.0, 0.0, 0.0]);
}

#[test]
fn wrong_vector_lengths_are_named() {
    expect_problem_error(
        |p| p["contacts"][1]["position"] = json!([0.0, 1.0]),
        "contacts[1].position",
        "3-vector",
    );
    expect_problem_error(
        |p| p["load"]["force"] = json!([0.0, 1.0, 2.0, 3.0]),
        "load.force",
        "3-vector",
    );
    expect_problem_error(|p| p["load"]["point"] = json!([]), "load.point", "3-vector");
}

#[test]
fn zero_and_non_finite_normals_are_named() {
    expect_problem_error(
        |p| p["contacts"][2]["normal"] = json!([0.0, 0.0, 0.0]),
        "contacts[2].normal",
        "non-zero finite 3-vector",
    );
    expect_problem_error(
        |p| p["contacts"][0]["normal"] = json!([1e-320, 0.0, 0.0]),
        "contacts[0].normal",
        "non-zero",
    );
}

#[test]
fn numbers_out_of_range_are_refused_at_parse_time() {
    // JSON has no NaN or infinity; a number too large for f64 is the way one arrives.
    let text = serde_json::to_string(&valid_problem())
        .unwrap()
        .replace("-5.0", "-1e400");
    let error = parse::problem(text.as_bytes()).expect_err("out of range");
    assert_eq!(error.path, "load.force[2]", "{error}");
}

#[test]
fn tangents_parallel_to_the_normal_are_named() {
    expect_problem_error(
        |p| p["contacts"][0]["tangent"] = json!([2.0, 1e-9, 0.0]),
        "contacts[0].tangent",
        "parallel",
    );
}

#[test]
fn orthotropic_friction_requires_a_tangent() {
    expect_problem_error(
        |p| {
            p["contacts"][1].as_object_mut().unwrap().remove("tangent");
        },
        "contacts[1].tangent",
        "required",
    );
}

#[test]
fn non_positive_friction_is_named() {
    expect_problem_error(
        |p| p["contacts"][0]["friction"] = json!(0.0),
        "contacts[0].friction",
        "> 0",
    );
    expect_problem_error(
        |p| p["contacts"][1]["friction"] = json!([0.6, -0.1]),
        "contacts[1].friction[1]",
        "> 0",
    );
    expect_problem_error(
        |p| p["contacts"][1]["friction"] = json!([0.6, 0.5, 0.4]),
        "contacts[1].friction",
        "[mu_1, mu_2]",
    );
}

#[test]
fn crossed_torque_limits_are_named() {
    expect_problem_error(
        |p| p["contacts"][2]["joints"]["torque_min"] = json!([-1.0, 11.0]),
        "contacts[2].joints.torque_min[1]",
        "must not exceed",
    );
}

#[test]
fn jacobian_shape_mismatches_are_named() {
    expect_problem_error(
        |p| p["contacts"][2]["joints"]["jacobian"] = json!([[1.0, 0.0], [0.0, 1.0]]),
        "contacts[2].joints.jacobian",
        "3 rows",
    );
    expect_problem_error(
        |p| p["contacts"][2]["joints"]["jacobian"][1] = json!([0.0]),
        "contacts[2].joints.jacobian[1]",
        "columns",
    );
    expect_problem_error(
        |p| p["contacts"][2]["joints"]["torque_max"] = json!([10.0]),
        "contacts[2].joints.torque_max",
        "one entry per joint",
    );
}

#[test]
fn a_six_row_jacobian_uses_its_first_three_rows() {
    let mut problem = valid_problem();
    problem["contacts"][2]["joints"]["jacobian"] = json!([
        [1.0, 0.0],
        [0.0, 1.0],
        [0.0, 0.0],
        [9.0, 9.0],
        [9.0, 9.0],
        [9.0, 9.0]
    ]);
    let bytes = serde_json::to_vec(&problem).unwrap();
    let parsed = parse::problem(&bytes).expect("valid");
    let jacobian = parsed.contacts()[2].joints().unwrap().jacobian();
    assert_eq!(jacobian.nrows(), 3);
    assert_eq!(jacobian[(1, 1)], 1.0);
}

#[test]
fn contact_counts_are_bounded() {
    expect_problem_error(|p| p["contacts"] = json!([]), "contacts", "at least one");
    let contact = valid_problem()["contacts"][0].clone();
    let mut at_limit = valid_problem();
    at_limit["contacts"] = Value::Array(vec![contact.clone(); MAX_CONTACTS]);
    let bytes = serde_json::to_vec(&at_limit).unwrap();
    assert!(parse::problem(&bytes).is_ok());
    expect_problem_error(
        |p| p["contacts"] = Value::Array(vec![contact; MAX_CONTACTS + 1]),
        "contacts",
        "at most 256",
    );
}

#[test]
fn wrong_types_and_unknown_fields_are_named() {
    expect_problem_error(
        |p| p["contacts"][1]["normal"][2] = json!("up"),
        "contacts[1].normal[2]",
        "invalid type",
    );
    expect_problem_error(
        |p| p["contacts"][0]["grip"] = json!(true),
        "contacts[0].grip",
        "unknown field",
    );
    expect_problem_error(
        |p| {
            p.as_object_mut().unwrap().remove("load");
        },
        "",
        "missing field `load`",
    );
}

#[test]
fn malformed_json_is_refused() {
    let error = parse::problem(b"{\"contacts\": [").expect_err("truncated");
    assert!(error.message.contains("EOF"), "{error}");
    let error = parse::problem(b"{} trailing").expect_err("trailing characters");
    assert!(!error.message.is_empty());
}

#[test]
fn request_errors_are_prefixed_by_their_block() {
    let error = request_error(&json!({
        "problem": { "contacts": [], "load": { "force": [0.0, 0.0, 0.0] } }
    }));
    assert_eq!(error.path, "problem.contacts");
    let error = request_error(&json!({
        "problem": valid_problem(),
        "solver": { "method": "simplex" }
    }));
    assert_eq!(error.path, "solver.method", "{error}");
    let error = request_error(&json!({
        "problem": valid_problem(),
        "solver": { "friction_model": { "pyramid": 2 } }
    }));
    assert_eq!(error.path, "solver.friction_model.pyramid", "{error}");
    let error = request_error(&json!({
        "problem": valid_problem(),
        "solver": { "methd": "exact" }
    }));
    assert_eq!(error.path, "solver.methd", "{error}");
}

#[test]
fn a_bare_load_is_validated_on_its_own() {
    let error = parse::load(br#"{"force": [0.0, "x", 0.0]}"#).expect_err("bad type");
    assert_eq!(error.path, "force[1]");
    let load = parse::load(br#"{"force": [1.0, 2.0, 3.0], "point": [1.0, 0.0, 0.0]}"#)
        .expect("valid load");
    // The balancing wrench is minus the load: force and its moment about the origin.
    assert_eq!(load.balancing_wrench(), [-1.0, -2.0, -3.0, 0.0, 3.0, -2.0]);
}
