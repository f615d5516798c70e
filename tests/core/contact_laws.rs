//! The contact laws beyond the point contact with friction, at the edge: a soft finger's
//! `torsional_friction`, a frictionless contact (`"friction": 0`) and the normal force
//! limit `max_normal_force`. Each bad value is refused with the field's path in the API's
//! words; a problem without the new fields parses to exactly the contacts of today.

use crate::wording_support;

use grasp_force::parse;
use serde_json::{Value, json};
use wording_support::assert_api_words;

fn problem(contacts: Value) -> Value {
    json!({"contacts": contacts, "load": {"force": [0.0, 0.0, -1.0]}})
}

fn soft_problem() -> Value {
    problem(json!([
        {"position": [-1.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.5,
         "torsional_friction": 0.02, "max_normal_force": 10.0},
        {"position": [1.0, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0,
         "max_normal_force": 4},
        {"position": [0.0, 0.0, -1.0], "normal": [0.0, 0.0, 1.0],
         "tangent": [1.0, 0.0, 0.0], "friction": [0.3, 0.6], "torsional_friction": 0.1}
    ]))
}

fn error_of(body: &Value) -> grasp_force::InputError {
    parse::problem(&serde_json::to_vec(body).unwrap()).expect_err("the problem is invalid")
}

#[test]
fn the_new_fields_parse_into_the_contact_laws() {
    let parsed = parse::problem(&serde_json::to_vec(&soft_problem()).unwrap()).expect("valid");
    let contacts = parsed.contacts();
    assert_eq!(contacts[0].torsional_friction(), 0.02);
    assert!(contacts[0].is_soft());
    assert_eq!(contacts[0].max_normal_force(), Some(10.0));
    assert!(!contacts[0].friction().is_frictionless());
    assert!(contacts[1].friction().is_frictionless());
    assert_eq!(contacts[1].friction().mu(), [0.0, 0.0]);
    assert!(!contacts[1].is_soft());
    assert_eq!(contacts[1].max_normal_force(), Some(4.0));
    assert_eq!(contacts[2].friction().mu(), [0.3, 0.6]);
    assert_eq!(contacts[2].torsional_friction(), 0.1);
    assert_eq!(contacts[2].max_normal_force(), None);
    assert!(parsed.has_extended_contacts());
}

#[test]
fn without_the_new_fields_a_contact_is_the_point_contact_of_today() {
    let body = wording_support::full_problem();
    let parsed = parse::problem(&serde_json::to_vec(&body).unwrap()).expect("valid");
    assert!(!parsed.has_extended_contacts());
    for contact in parsed.contacts() {
        assert_eq!(contact.torsional_friction(), 0.0);
        assert_eq!(contact.max_normal_force(), None);
        assert!(!contact.friction().is_frictionless());
    }
    // Explicit defaults are the same problem as absent fields.
    let mut explicit = body.clone();
    for contact in explicit["contacts"].as_array_mut().unwrap() {
        contact["torsional_friction"] = json!(0.0);
    }
    let explicit = parse::problem(&serde_json::to_vec(&explicit).unwrap()).expect("valid");
    assert_eq!(explicit, parsed);
}

/// `(edit, path, words the message must hold)`: each makes the soft problem invalid.
#[test]
fn bad_values_of_the_new_fields_are_named_by_path() {
    type Edit = fn(&mut Value);
    let cases: [(Edit, &str, &str); 11] = [
        (
            |p| p["contacts"][0]["torsional_friction"] = json!(-0.01),
            "contacts[0].torsional_friction",
            ">= 0",
        ),
        (
            |p| p["contacts"][1]["torsional_friction"] = json!(0.01),
            "contacts[1].torsional_friction",
            "frictionless",
        ),
        (
            |p| p["contacts"][0]["torsional_friction"] = json!(true),
            "contacts[0].torsional_friction",
            "expected",
        ),
        (
            |p| p["contacts"][0]["torsional_friction"] = json!("soft"),
            "contacts[0].torsional_friction",
            "expected",
        ),
        (
            |p| p["contacts"][0]["max_normal_force"] = json!(0.0),
            "contacts[0].max_normal_force",
            "> 0",
        ),
        (
            |p| p["contacts"][1]["max_normal_force"] = json!(-3),
            "contacts[1].max_normal_force",
            "> 0",
        ),
        (
            |p| p["contacts"][1]["max_normal_force"] = json!([1.0]),
            "contacts[1].max_normal_force",
            "expected",
        ),
        (
            |p| p["contacts"][1]["friction"] = json!(-0.5),
            "contacts[1].friction",
            ">= 0",
        ),
        (
            |p| p["contacts"][2]["friction"] = json!([0.0, 0.0]),
            "contacts[2].friction[0]",
            "> 0",
        ),
        (
            |p| p["contacts"][2]["friction"] = json!([0.3, 0.0]),
            "contacts[2].friction[1]",
            "> 0",
        ),
        (
            |p| p["contacts"][0]["torsional_fricton"] = json!(0.1),
            "contacts[0].torsional_fricton",
            "",
        ),
    ];
    for (edit, path, words) in cases {
        let mut body = soft_problem();
        edit(&mut body);
        let error = error_of(&body);
        assert_eq!(error.path, path, "{error}");
        assert!(
            error.message.contains(words),
            "{path}: message {:?} lacks {words:?}",
            error.message
        );
        assert_api_words(&error.message, path);
    }
}

#[test]
fn a_number_beyond_f64_is_refused_at_the_new_field() {
    let body = serde_json::to_string(&soft_problem())
        .unwrap()
        .replacen("0.02", "1e400", 1);
    let error = parse::problem(body.as_bytes()).expect_err("beyond f64");
    assert_eq!(error.path, "contacts[0].torsional_friction", "{error}");
    assert_api_words(&error.message, "1e400");
}

#[test]
fn every_mutation_of_a_soft_problem_is_answered_in_the_api_words() {
    for (description, body) in wording_support::mutations(&soft_problem()) {
        if let Err(error) = parse::problem(&serde_json::to_vec(&body).unwrap()) {
            assert_api_words(&error.message, &description);
            assert!(!error.path.is_empty(), "{description}: {error}");
        }
    }
}

/// The frictionless number survives the JSON round trip of the input types, and the
/// new fields are left out of a contact that has none (old bodies serialise as before).
#[test]
fn the_input_round_trip_keeps_old_bodies_and_the_new_fields() {
    let old = wording_support::full_problem();
    let input: grasp_force::model::ProblemInput = serde_json::from_value(old.clone()).unwrap();
    let again: Value = serde_json::to_value(&input).unwrap();
    assert!(!again.to_string().contains("torsional_friction"), "{again}");
    assert!(!again.to_string().contains("max_normal_force"), "{again}");
    let soft: grasp_force::model::ProblemInput = serde_json::from_value(soft_problem()).unwrap();
    let again: Value = serde_json::to_value(&soft).unwrap();
    assert_eq!(again["contacts"][0]["torsional_friction"], json!(0.02));
    assert_eq!(again["contacts"][1]["max_normal_force"], json!(4.0));
}
