//! Every kind of bad input is refused at the edge with an error naming the field by its
//! JSON path; nothing panics.

use crate::wording_support;

use grasp_force::InputError;
use grasp_force::model::MAX_CONTACTS;
use grasp_force::parse;
use serde_json::{Value, json};
use wording_support::{assert_api_words, assert_path_in};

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
    assert_eq!(
        error.message,
        "must be a finite number (at most about 1.8e308 in magnitude)"
    );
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
        |p| p["contacts"][0]["friction"] = json!(-0.5),
        "contacts[0].friction",
        ">= 0",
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
        "expected a number; got the string \"up\"",
    );
    expect_problem_error(
        |p| p["contacts"][0]["grip"] = json!(true),
        "contacts[0].grip",
        "is not a field here; the fields are one of \"position\"",
    );
    // A missing field is named itself, not its parent.
    expect_problem_error(
        |p| {
            p.as_object_mut().unwrap().remove("load");
        },
        "load",
        "is required",
    );
    expect_problem_error(
        |p| p["contacts"][1] = json!([0.0, 1.0]),
        "contacts[1]",
        "expected an object; got an array",
    );
    expect_problem_error(
        |p| p["contacts"][1]["friction"] = json!({"mu": 0.5}),
        "contacts[1].friction",
        "expected mu as a number, or a pair [mu_1, mu_2]; got an object",
    );
    expect_problem_error(
        |p| p["contacts"][1]["friction"] = json!([0.6, "x"]),
        "contacts[1].friction[1]",
        "expected a number",
    );
}

#[test]
fn malformed_json_is_refused_with_its_position() {
    let error = parse::problem(b"{\"contacts\": [").expect_err("truncated");
    assert_eq!(
        error.message,
        "the body is not valid JSON: the body ends inside an array (at line 1, column 14)"
    );
    let error = parse::problem(b"{} trailing").expect_err("trailing characters");
    assert!(
        error
            .message
            .contains("unexpected characters after the JSON value"),
        "{error}"
    );
}

/// Every required field of every body, left out, is named by its own path.
#[test]
fn every_missing_required_field_is_named_itself() {
    let request = wording_support::full_request("ep");
    let cases: &[(&[&str], &str)] = &[
        (&["problem"], "problem"),
        (&["problem", "contacts"], "problem.contacts"),
        (&["problem", "load"], "problem.load"),
        (&["problem", "load", "force"], "problem.load.force"),
        (
            &["problem", "contacts", "1", "position"],
            "problem.contacts[1].position",
        ),
        (
            &["problem", "contacts", "1", "normal"],
            "problem.contacts[1].normal",
        ),
        (
            &["problem", "contacts", "1", "friction"],
            "problem.contacts[1].friction",
        ),
        (
            &["problem", "contacts", "2", "joints", "jacobian"],
            "problem.contacts[2].joints.jacobian",
        ),
        (
            &["problem", "contacts", "2", "joints", "torque_min"],
            "problem.contacts[2].joints.torque_min",
        ),
        (
            &["problem", "contacts", "2", "joints", "torque_max"],
            "problem.contacts[2].joints.torque_max",
        ),
        (&["solver", "weights", "k3"], "solver.weights.k3"),
    ];
    for (steps, path) in cases {
        let mut body = request.clone();
        let (last, parents) = steps.split_last().unwrap();
        let parent = parents
            .iter()
            .fold(&mut body, |value, step| match step.parse::<usize>() {
                Ok(index) => &mut value[index],
                Err(_) => &mut value[*step],
            });
        parent
            .as_object_mut()
            .unwrap()
            .remove(*last)
            .expect("present");
        let bytes = serde_json::to_vec(&body).unwrap();
        // As the service parses a request, and as the CLI parses a request file.
        for error in [
            parse::request(&bytes, MAX_CONTACTS).expect_err("missing"),
            parse::request_or_problem(&bytes, MAX_CONTACTS).expect_err("missing"),
        ] {
            assert_eq!(error.path, *path, "{error}");
            assert_eq!(error.message, "is required", "{error}");
        }
    }
    // A bare problem (a CLI file) and a bare load (a PUT body).
    let error = parse::problem(
        br#"{"contacts": [{"position": [0, 0, 0], "friction": 1}], "load": {"force": [0, 0, 1]}}"#,
    )
    .expect_err("no normal");
    assert_eq!(error.path, "contacts[0].normal", "{error}");
    let error = parse::load(br#"{"torque": [0, 0, 0]}"#).expect_err("no force");
    assert_eq!(
        (error.path.as_str(), error.message.as_str()),
        ("force", "is required")
    );
}

/// Every error for a corpus of malformed bodies (every field removed, every value
/// replaced by one of another type, unknown fields, bodies that are not JSON or not
/// objects) is in the API's words and names a field of the body sent.
#[test]
fn every_error_is_in_the_apis_words_and_names_a_field_sent() {
    let mut checked = 0;
    for valid in [
        wording_support::full_request("exact"),
        wording_support::full_request("ep"),
        json!({"problem": wording_support::full_problem(), "solver": {"friction_model": "cone"}}),
    ] {
        for (change, body) in wording_support::mutations(&valid) {
            let bytes = serde_json::to_vec(&body).unwrap();
            for result in [
                parse::request(&bytes, MAX_CONTACTS).map(|_| ()),
                parse::request_or_problem(&bytes, MAX_CONTACTS).map(|_| ()),
            ] {
                if let Err(error) = result {
                    assert_api_words(&error.message, &change);
                    assert_path_in(&body, &error.path, &error.message, &change);
                    checked += 1;
                }
            }
        }
    }
    for (change, body) in wording_support::mutations(&wording_support::full_problem()) {
        let bytes = serde_json::to_vec(&body).unwrap();
        if let Err(error) = parse::problem(&bytes) {
            assert_api_words(&error.message, &change);
            assert_path_in(&body, &error.path, &error.message, &change);
            checked += 1;
        }
    }
    let load = wording_support::full_problem()["load"].clone();
    for (change, body) in wording_support::mutations(&load) {
        let bytes = serde_json::to_vec(&body).unwrap();
        if let Err(error) = parse::load(&bytes) {
            assert_api_words(&error.message, &change);
            assert_path_in(&body, &error.path, &error.message, &change);
            checked += 1;
        }
    }
    for body in wording_support::wrong_shapes() {
        let value: Value = serde_json::from_str(&body).unwrap();
        for result in [
            parse::request(body.as_bytes(), MAX_CONTACTS).map(|_| ()),
            parse::load(body.as_bytes()).map(|_| ()),
            parse::request_or_problem(body.as_bytes(), MAX_CONTACTS).map(|_| ()),
        ] {
            let error = result.expect_err("the wrong shape");
            assert_api_words(&error.message, &body);
            assert_path_in(&value, &error.path, &error.message, &body);
            checked += 1;
        }
    }
    for body in wording_support::malformed_bodies() {
        for result in [
            parse::request(body.as_bytes(), MAX_CONTACTS).map(|_| ()),
            parse::request_or_problem(body.as_bytes(), MAX_CONTACTS).map(|_| ()),
        ] {
            let error = result.expect_err("not JSON");
            assert_api_words(&error.message, &body);
            let expected = if body.trim().is_empty() {
                "the body is empty: expected a JSON object"
            } else {
                "the body is not valid JSON: "
            };
            assert!(error.message.starts_with(expected), "{body:?}: {error}");
            checked += 1;
        }
    }
    // Most of the corpus is invalid; a parser that accepted everything would check none.
    assert!(checked > 1000, "only {checked} errors checked");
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

fn solver_request(solver: Value) -> Vec<u8> {
    serde_json::to_vec(&json!({"problem": valid_problem(), "solver": solver})).unwrap()
}

/// JSON Schema counts `1e9` and `1000.0` as integers, and Python's `json.dumps(1e9)`
/// sends them so.
#[test]
fn whole_number_fields_take_integral_floats() {
    let bytes = solver_request(json!({
        "method": "ep", "seed": 1e9, "max_generations": 1000.0, "max_evaluations": 1e6,
        "time_limit_ms": 2e3, "population": 16.0, "max_population": 64.0,
        "fitness_window": 5.0, "friction_model": {"pyramid": 16.0}
    }));
    let request = parse::request(&bytes, MAX_CONTACTS).expect("integral floats are whole numbers");
    let settings = request.solver.ep().expect("an EP request");
    assert_eq!(settings.seed, 1_000_000_000);
    assert_eq!(settings.max_generations, 1000);
    assert_eq!(settings.max_evaluations, 1_000_000);
    assert_eq!(settings.time_limit, Some(std::time::Duration::from_secs(2)));
    assert_eq!((settings.population, settings.max_population), (16, 64));
    assert_eq!(settings.fitness_window, 5);
    assert_eq!(
        request.solver.friction_model,
        grasp_force::request::FrictionModel::Pyramid(16)
    );
    // The largest u64 as an integer is still one.
    let bytes = solver_request(json!({"seed": u64::MAX}));
    let request = parse::request(&bytes, MAX_CONTACTS).expect("u64::MAX");
    assert!(request.solver.ep().is_none());
}

#[test]
fn whole_number_fields_refuse_fractions_negatives_and_overflow() {
    let cases = [
        ("seed", json!(1.5), "expected a whole number >= 0; got 1.5"),
        (
            "max_generations",
            json!(-1),
            "expected a whole number >= 0; got -1",
        ),
        (
            "time_limit_ms",
            json!(-2.0),
            "expected a whole number >= 0; got -2.0",
        ),
        (
            "seed",
            json!(1e20),
            "expected a whole number at most 18446744073709551615; got 1e20",
        ),
        (
            "population",
            json!("16"),
            "expected a whole number >= 0; got the string \"16\"",
        ),
        (
            "fitness_window",
            json!(true),
            "expected a whole number >= 0; got true",
        ),
        (
            "max_evaluations",
            json!([1]),
            "expected a whole number >= 0; got an array",
        ),
    ];
    for (field, value, message) in cases {
        let error = parse::request(&solver_request(json!({ field: value })), MAX_CONTACTS)
            .expect_err("not a whole number");
        assert_eq!(error.path, format!("solver.{field}"), "{error}");
        assert_eq!(error.message, message, "{field} = {value}");
    }
    let error = parse::request(
        &solver_request(json!({"friction_model": {"pyramid": 1e10}})),
        MAX_CONTACTS,
    )
    .expect_err("beyond u32");
    assert_eq!(error.path, "solver.friction_model.pyramid", "{error}");
    assert_eq!(
        error.message,
        "expected a whole number at most 4294967295; got 10000000000"
    );
    let error = parse::request(
        &solver_request(json!({"friction_model": {"pyramid": 2.5}})),
        MAX_CONTACTS,
    )
    .expect_err("a fraction");
    assert_eq!(error.path, "solver.friction_model.pyramid", "{error}");
}

#[test]
fn names_are_listed_when_wrong() {
    let cases = [
        (
            json!({"method": "simplex"}),
            "solver.method",
            "expected one of \"exact\", \"ep\"; got the string \"simplex\"",
        ),
        (
            json!({"method": 5}),
            "solver.method",
            "expected one of \"exact\", \"ep\"; got 5",
        ),
        (
            json!({"objective": ["total"]}),
            "solver.objective",
            "expected one of \"total\", \"normal\"; got an array",
        ),
        (
            json!({"encoding": "nul_space"}),
            "solver.encoding",
            "expected one of \"normal\", \"null_space\", \"dual\"; got the string \"nul_space\"",
        ),
        (
            json!({"step_size": {}}),
            "solver.step_size",
            "expected one of \"fitness\", \"self_adaptive\"; got an object",
        ),
        (
            json!({"friction_model": "pyramid"}),
            "solver.friction_model",
            "expected \"cone\" or {\"pyramid\": M}; got the string \"pyramid\"",
        ),
        (
            json!({"friction_model": {"cone": 3}}),
            "solver.friction_model",
            "expected {\"pyramid\": M}: an object with the one key \"pyramid\"",
        ),
        (
            json!({"weights": [1, 1, 1, 1, 1]}),
            "solver.weights",
            "expected an object; got an array",
        ),
    ];
    for (solver, path, message) in cases {
        let error = parse::request(&solver_request(solver.clone()), MAX_CONTACTS)
            .expect_err("a wrong name");
        assert_eq!(error.path, path, "{solver}: {error}");
        assert_eq!(error.message, message, "{solver}");
    }
    // null is the same as leaving a name out.
    let request = parse::request(
        &solver_request(json!({"method": null, "encoding": null})),
        MAX_CONTACTS,
    )
    .expect("null names are absent");
    assert!(request.solver.ep().is_none());
}
