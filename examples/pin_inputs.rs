//! Writes the inputs of the output-pinning harness (`scripts/pin-outputs.sh`) into a
//! directory: seeded generated grasps (`gen-*.json`, from [`grasp_force::scenario`]) and
//! the validation cases (`valid-*.json`, `invalid-*.json`): problems and requests, valid
//! and broken in every way a contact, its friction, its joints and the load can be
//! broken, both bare and nested under `problem`.
//!
//! `cargo run --release --example pin_inputs -- DIR`. Deterministic: the same build
//! writes the same bytes. The harness runs `grasp-force solve` (and `score`) on each
//! file, before and after a change, and compares the outputs byte for byte.

use std::path::{Path, PathBuf};

use grasp_force::scenario::{self, ScenarioOptions};
use serde_json::{Value, json};

fn main() {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "pin-inputs".into()),
    );
    std::fs::create_dir_all(&dir).expect("create the output directory");
    let generated = write_generated(&dir);
    let validation = write_validation(&dir);
    eprintln!(
        "wrote {generated} generated grasps and {validation} validation cases to {}",
        dir.display()
    );
}

fn write(dir: &Path, name: &str, value: &Value) {
    let text = serde_json::to_string_pretty(value).expect("serialise an input");
    std::fs::write(dir.join(format!("{name}.json")), text + "\n").expect("write an input");
}

/// Seeded grasps of every mix: isotropic, orthotropic, torque-limited, mixed, and
/// infeasible ones.
fn write_generated(dir: &Path) -> usize {
    let mixes = [
        (
            "iso",
            ScenarioOptions {
                orthotropic: 0.0,
                torque_limited: 0.0,
            },
        ),
        (
            "ortho",
            ScenarioOptions {
                orthotropic: 1.0,
                torque_limited: 0.0,
            },
        ),
        (
            "torque",
            ScenarioOptions {
                orthotropic: 0.0,
                torque_limited: 1.0,
            },
        ),
        ("mixed", ScenarioOptions::MIXED),
    ];
    let mut count = 0;
    for (mix, options) in mixes {
        for contacts in [2, 3, 4, 6] {
            for seed in [1, 7] {
                let input = scenario::feasible(seed, contacts, options);
                write(
                    dir,
                    &format!("gen-feasible-{mix}-{contacts}-{seed}"),
                    &json!(input),
                );
                count += 1;
            }
        }
        for contacts in [2, 4] {
            let input = scenario::infeasible(3, contacts, options);
            write(
                dir,
                &format!("gen-infeasible-{mix}-{contacts}"),
                &json!(input),
            );
            count += 1;
        }
    }
    count
}

/// A valid problem with two contacts, one of them orthotropic with a tangent and
/// torque-limited joints, and a load with every field.
fn base_problem() -> Value {
    json!({
        "contacts": [
            {
                "position": [1.0, 0.0, 0.0],
                "normal": [-1.0, 0.0, 0.0],
                "tangent": [0.0, 1.0, 0.0],
                "friction": [0.5, 0.7],
                "joints": {
                    "jacobian": [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]],
                    "torque_min": [-10.0, -10.0],
                    "torque_max": [10.0, 10.0]
                }
            },
            {
                "position": [-1.0, 0.0, 0.0],
                "normal": [1.0, 0.0, 0.0],
                "friction": 0.5
            }
        ],
        "load": {"force": [0.0, 0.0, -1.0], "torque": [0.0, 0.0, 0.0], "point": [0.0, 0.0, 0.0]}
    })
}

/// Sets (or with `None` removes) the field at `path` (keys and indices) of `value`.
fn edit(mut value: Value, path: &[&str], new: Option<Value>) -> Value {
    let (last, parents) = path.split_last().expect("a non-empty path");
    let mut at = &mut value;
    for step in parents {
        at = match step.parse::<usize>() {
            Ok(index) => &mut at[index],
            Err(_) => &mut at[*step],
        };
    }
    match (last.parse::<usize>(), new) {
        (Ok(index), Some(new)) => at[index] = new,
        (Ok(index), None) => {
            at.as_array_mut().expect("an array").remove(index);
        }
        (Err(_), Some(new)) => at[*last] = new,
        (Err(_), None) => {
            at.as_object_mut().expect("an object").remove(*last);
        }
    }
    value
}

/// Every way to break a problem, as (name, path, replacement; `None` removes).
fn problem_breaks() -> Vec<(&'static str, Vec<&'static str>, Option<Value>)> {
    let mut breaks: Vec<(&'static str, Vec<&'static str>, Option<Value>)> = vec![
        ("contacts-empty", vec!["contacts"], Some(json!([]))),
        ("contacts-missing", vec!["contacts"], None),
        ("contacts-not-array", vec!["contacts"], Some(json!({}))),
        (
            "contacts-too-many",
            vec!["contacts"],
            Some(json!(vec![base_problem()["contacts"][1].clone(); 65])),
        ),
        ("contact-not-object", vec!["contacts", "1"], Some(json!(3))),
        ("load-missing", vec!["load"], None),
        ("load-not-object", vec!["load"], Some(json!([1, 2, 3]))),
        ("load-force-missing", vec!["load", "force"], None),
        (
            "load-force-short",
            vec!["load", "force"],
            Some(json!([1.0, 2.0])),
        ),
        (
            "load-force-long",
            vec!["load", "force"],
            Some(json!([1.0, 2.0, 3.0, 4.0])),
        ),
        (
            "load-force-string",
            vec!["load", "force", "1"],
            Some(json!("x")),
        ),
        (
            "load-force-null",
            vec!["load", "force", "2"],
            Some(Value::Null),
        ),
        (
            "load-force-huge",
            vec!["load", "force", "0"],
            Some(json!(1e308)),
        ),
        (
            "load-torque-short",
            vec!["load", "torque"],
            Some(json!([0.0])),
        ),
        (
            "load-torque-string",
            vec!["load", "torque", "0"],
            Some(json!(true)),
        ),
        (
            "load-point-short",
            vec!["load", "point"],
            Some(json!([0.0, 0.0])),
        ),
        (
            "load-point-far",
            vec!["load", "point"],
            Some(json!([1e300, 1e300, 0.0])),
        ),
        (
            "load-unknown-field",
            vec!["load", "moment"],
            Some(json!([0.0, 0.0, 0.0])),
        ),
        ("unknown-top-field", vec!["extra"], Some(json!(1))),
        (
            "contact-unknown-field",
            vec!["contacts", "1", "colour"],
            Some(json!("red")),
        ),
    ];
    // The same breaks on either contact's own fields.
    for contact in ["0", "1"] {
        let at = |field: &'static str| -> Vec<&'static str> { vec!["contacts", contact, field] };
        let at_index = |field: &'static str, index: &'static str| -> Vec<&'static str> {
            vec!["contacts", contact, field, index]
        };
        breaks.extend([
            ("position-missing", at("position"), None),
            ("position-short", at("position"), Some(json!([1.0]))),
            ("position-string", at_index("position", "0"), Some(json!("1"))),
            ("position-nested", at_index("position", "2"), Some(json!([0.0]))),
            ("normal-missing", at("normal"), None),
            ("normal-zero", at("normal"), Some(json!([0.0, 0.0, 0.0]))),
            ("normal-short", at("normal"), Some(json!([1.0, 0.0]))),
            ("normal-subnormal", at("normal"), Some(json!([1e-310, 0.0, 0.0]))),
            ("normal-tiny", at("normal"), Some(json!([-1e-200, 0.0, 0.0]))),
            ("normal-huge", at("normal"), Some(json!([-1e300, 1e300, 0.0]))),
            ("tangent-parallel", at("tangent"), Some(json!([-2.0, 0.0, 0.0]))),
            ("tangent-zero", at("tangent"), Some(json!([0.0, 0.0, 0.0]))),
            ("tangent-short", at("tangent"), Some(json!([0.0, 1.0]))),
            ("tangent-null", at("tangent"), Some(Value::Null)),
            ("friction-missing", at("friction"), None),
            ("friction-zero", at("friction"), Some(json!(0.0))),
            ("friction-negative", at("friction"), Some(json!(-0.5))),
            ("friction-string", at("friction"), Some(json!("0.5"))),
            ("friction-empty", at("friction"), Some(json!([]))),
            ("friction-one", at("friction"), Some(json!([0.5]))),
            ("friction-three", at("friction"), Some(json!([0.5, 0.5, 0.5]))),
            ("friction-pair-zero", at("friction"), Some(json!([0.5, 0.0]))),
            ("friction-pair-negative", at("friction"), Some(json!([-0.1, 0.5]))),
            ("friction-pair-string", at("friction"), Some(json!([0.5, "a"]))),
            ("friction-object", at("friction"), Some(json!({"mu": 0.5}))),
            ("friction-ortho-no-tangent", at("friction"), Some(json!([0.4, 0.6]))),
            ("joints-null", at("joints"), Some(Value::Null)),
            ("joints-not-object", at("joints"), Some(json!([]))),
            ("joints-empty", at("joints"), Some(json!({}))),
            ("joints-jacobian-rows-2", at("joints"), Some(json!({"jacobian": [[1.0], [0.0]], "torque_min": [-1.0], "torque_max": [1.0]}))),
            ("joints-jacobian-rows-0", at("joints"), Some(json!({"jacobian": [], "torque_min": [], "torque_max": []}))),
            ("joints-jacobian-rows-6", at("joints"), Some(json!({"jacobian": [[1.0], [0.0], [0.0], [9.0], [9.0], [9.0]], "torque_min": [-1.0], "torque_max": [1.0]}))),
            ("joints-jacobian-cols-0", at("joints"), Some(json!({"jacobian": [[], [], []], "torque_min": [], "torque_max": []}))),
            ("joints-jacobian-cols-33", at("joints"), Some(json!({"jacobian": [vec![0.1; 33], vec![0.1; 33], vec![0.1; 33]], "torque_min": vec![-1.0; 33], "torque_max": vec![1.0; 33]}))),
            ("joints-jacobian-ragged", at("joints"), Some(json!({"jacobian": [[1.0, 0.0], [0.0], [0.0, 1.0]], "torque_min": [-1.0, -1.0], "torque_max": [1.0, 1.0]}))),
            ("joints-jacobian-string", at("joints"), Some(json!({"jacobian": [[1.0], ["x"], [0.0]], "torque_min": [-1.0], "torque_max": [1.0]}))),
            ("joints-torque-min-short", at("joints"), Some(json!({"jacobian": [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], "torque_min": [-1.0], "torque_max": [1.0, 1.0]}))),
            ("joints-torque-max-long", at("joints"), Some(json!({"jacobian": [[1.0], [0.0], [0.0]], "torque_min": [-1.0], "torque_max": [1.0, 2.0]}))),
            ("joints-torque-min-above-max", at("joints"), Some(json!({"jacobian": [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], "torque_min": [-1.0, 2.0], "torque_max": [1.0, 1.0]}))),
            ("joints-torque-missing", at("joints"), Some(json!({"jacobian": [[1.0], [0.0], [0.0]], "torque_min": [-1.0]}))),
            ("joints-unknown-field", at("joints"), Some(json!({"jacobian": [[1.0], [0.0], [0.0]], "torque_min": [-1.0], "torque_max": [1.0], "gear": 2}))),
            ("joints-torque-string", at("joints"), Some(json!({"jacobian": [[1.0], [0.0], [0.0]], "torque_min": ["a"], "torque_max": [1.0]}))),
        ]);
    }
    breaks
}

/// Valid variations: each must solve.
fn valid_variants() -> Vec<(&'static str, Value)> {
    let base = base_problem();
    vec![
        ("base", base.clone()),
        ("no-torque", edit(base.clone(), &["load", "torque"], None)),
        ("no-point", edit(base.clone(), &["load", "point"], None)),
        (
            "no-joints",
            edit(base.clone(), &["contacts", "0", "joints"], None),
        ),
        (
            "iso-with-tangent",
            edit(
                base.clone(),
                &["contacts", "1", "tangent"],
                Some(json!([0.0, 0.3, 1.0])),
            ),
        ),
        (
            "tangent-oblique",
            edit(
                base.clone(),
                &["contacts", "0", "tangent"],
                Some(json!([0.2, 1.0, 0.0])),
            ),
        ),
        (
            "normal-unnormalised",
            edit(
                base.clone(),
                &["contacts", "1", "normal"],
                Some(json!([3.0, 0.0, 0.0])),
            ),
        ),
        (
            "normal-tiny",
            edit(
                base.clone(),
                &["contacts", "1", "normal"],
                Some(json!([1e-200, 0.0, 0.0])),
            ),
        ),
        (
            "jacobian-6-rows",
            edit(
                base.clone(),
                &["contacts", "0", "joints", "jacobian"],
                Some(json!([
                    [1.0, 0.0],
                    [0.0, 1.0],
                    [0.5, 0.5],
                    [9.0, 9.0],
                    [9.0, 9.0],
                    [9.0, 9.0]
                ])),
            ),
        ),
        (
            "torque-min-equals-max",
            edit(
                base.clone(),
                &["contacts", "0", "joints", "torque_min"],
                Some(json!([10.0, 10.0])),
            ),
        ),
        ("one-contact", edit(base.clone(), &["contacts", "1"], None)),
        (
            "load-zero",
            edit(
                base.clone(),
                &["load", "force"],
                Some(json!([0.0, 0.0, 0.0])),
            ),
        ),
        (
            "load-up",
            edit(
                base.clone(),
                &["load", "force"],
                Some(json!([0.0, 0.0, 5.0])),
            ),
        ),
        (
            "friction-large",
            edit(
                base.clone(),
                &["contacts", "1", "friction"],
                Some(json!(1e6)),
            ),
        ),
        (
            "friction-small",
            edit(base, &["contacts", "1", "friction"], Some(json!(1e-6))),
        ),
    ]
}

/// Requests' own breaks, under `solver` (the problem stays valid).
fn solver_blocks() -> Vec<(&'static str, Value)> {
    vec![
        ("exact", json!({"method": "exact"})),
        (
            "exact-normal",
            json!({"method": "exact", "objective": "normal"}),
        ),
        (
            "exact-pyramid",
            json!({"method": "exact", "friction_model": "pyramid:6"}),
        ),
        (
            "ep-dual",
            json!({"method": "ep", "seed": 5, "max_generations": 60}),
        ),
        (
            "ep-null-space",
            json!({"method": "ep", "encoding": "null_space", "seed": 5, "max_generations": 60}),
        ),
        ("bad-method", json!({"method": "simplex"})),
        ("bad-objective", json!({"objective": "max"})),
        (
            "bad-encoding",
            json!({"method": "ep", "encoding": "binary"}),
        ),
        ("bad-friction-model", json!({"friction_model": "pyramid:2"})),
        ("bad-seed", json!({"method": "ep", "seed": -1})),
        (
            "bad-generations",
            json!({"method": "ep", "max_generations": 0}),
        ),
        ("bad-population", json!({"method": "ep", "population": 0})),
        ("unknown-solver-field", json!({"speed": 11})),
        ("solver-not-object", json!([1])),
    ]
}

fn write_validation(dir: &Path) -> usize {
    let mut count = 0;
    let mut emit = |name: String, value: Value| {
        write(dir, &name, &value);
        count += 1;
    };
    for (index, (name, path, new)) in problem_breaks().into_iter().enumerate() {
        let broken = edit(base_problem(), &path, new);
        let contact = match path.as_slice() {
            ["contacts", c, ..] if path.len() > 2 => format!("c{c}-"),
            _ => String::new(),
        };
        // Bare, and nested under `problem` (the request's paths gain the prefix).
        emit(
            format!("invalid-{index:03}-bare-{contact}{name}"),
            broken.clone(),
        );
        emit(
            format!("invalid-{index:03}-nested-{contact}{name}"),
            json!({"problem": broken, "solver": {"method": "exact"}}),
        );
    }
    for (name, problem) in valid_variants() {
        emit(format!("valid-bare-{name}"), problem.clone());
        emit(format!("valid-nested-{name}"), json!({"problem": problem}));
    }
    for (name, solver) in solver_blocks() {
        let prefix = if name.starts_with("bad")
            || name.starts_with("unknown")
            || name.starts_with("solver-")
        {
            "invalid"
        } else {
            "valid"
        };
        emit(
            format!("{prefix}-request-{name}"),
            json!({"problem": base_problem(), "solver": solver}),
        );
    }
    emit(
        "invalid-request-unknown-field".into(),
        json!({"problem": base_problem(), "options": {}}),
    );
    emit(
        "invalid-request-problem-missing".into(),
        json!({"solver": {"method": "exact"}}),
    );
    emit(
        "invalid-request-problem-not-object".into(),
        json!({"problem": 3}),
    );
    emit("invalid-not-object".into(), json!([base_problem()]));
    count
}
