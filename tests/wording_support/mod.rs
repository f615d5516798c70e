//! A corpus of malformed bodies, and the checks every error for them must pass: its
//! message is in the API's words (no serde or Rust wording), and its field path names a
//! field of the body sent (or, for a missing field, its parent exists and the message
//! says it is required; the empty path is the body itself). Shared by the library's
//! parser tests (tests/core/validation.rs, which covers the CLI's request files) and the
//! HTTP ones (tests/server/wording.rs).
#![allow(dead_code)]

use serde_json::{Value, json};

/// Words serde and Rust use that a client should never read.
const RUST_WORDS: &[&str] = &[
    "untagged", "enum", "variant", "struct", "sequence", "map", "option", "unit", "ident", "eof",
    "u8", "u16", "u32", "u64", "u128", "usize", "i8", "i16", "i32", "i64", "i128", "isize", "f32",
    "f64", "tuple", "newtype",
];

/// Phrases of serde's messages.
const SERDE_PHRASES: &[&str] = &[
    "invalid type",
    "invalid value",
    "invalid length",
    "floating point",
    "unknown variant",
    "missing field",
    "did not match",
    "`",
];

/// Panics unless `message` is in the API's words; `context` says what was sent.
pub fn assert_api_words(message: &str, context: &str) {
    let lower = message.to_lowercase();
    for word in lower.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
        assert!(
            !RUST_WORDS.contains(&word),
            "{context}: {message:?} says {word:?}"
        );
    }
    for phrase in SERDE_PHRASES {
        assert!(
            !lower.contains(phrase),
            "{context}: {message:?} says {phrase:?}"
        );
    }
    // serde_json's position: "at line 1 column 256".
    let words: Vec<&str> = lower.split_whitespace().collect();
    for window in words.windows(3) {
        assert!(
            !(window[0] == "line"
                && window[1].chars().all(|c| c.is_ascii_digit())
                && window[2].starts_with("column")),
            "{context}: {message:?} gives serde's position"
        );
    }
}

/// One segment of a field path: a key or an index.
enum Segment<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(path: &str) -> Vec<Segment<'_>> {
    let mut segments = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if !key.is_empty() {
            segments.push(Segment::Key(key));
        }
        while let Some(inner) = rest.strip_prefix('[') {
            let end = inner.find(']').expect("a closed index");
            segments.push(Segment::Index(inner[..end].parse().expect("an index")));
            rest = &inner[end + 1..];
        }
    }
    segments
}

fn resolve<'a>(body: &'a Value, segments: &[Segment]) -> Option<&'a Value> {
    segments
        .iter()
        .try_fold(body, |value, segment| match segment {
            Segment::Key(key) => value.as_object()?.get(*key),
            Segment::Index(index) => value.as_array()?.get(*index),
        })
}

/// Panics unless `path` names a field of `body` (`""` the body itself), or a missing
/// one whose parent exists and `message` says it is required (`is required`, or `is
/// required when ...` for one that other fields make required).
pub fn assert_path_in(body: &Value, path: &str, message: &str, context: &str) {
    if path.is_empty() {
        return;
    }
    let segments = segments(path);
    if resolve(body, &segments).is_some() {
        return;
    }
    let parent = &segments[..segments.len() - 1];
    assert!(
        message.starts_with("is required") && resolve(body, parent).is_some_and(Value::is_object),
        "{context}: the path {path:?} is not in the body (message {message:?})"
    );
}

/// Values of the wrong type (or range) for some field or other.
fn wrong_values() -> Vec<Value> {
    vec![
        json!("x"),
        json!(true),
        json!(null),
        json!([]),
        json!([1.0, "y"]),
        json!({}),
        json!({"z": 1}),
        json!(1.5),
        json!(-3),
        json!(1e300),
        json!(7),
    ]
}

/// Every body that results from removing one field of `valid`, or replacing one value
/// (at any depth) with a value of another type, with a description of the change.
pub fn mutations(valid: &Value) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    mutate(valid, &mut Vec::new(), valid, &mut out);
    out
}

enum Step {
    Key(String),
    Index(usize),
}

fn describe(steps: &[Step]) -> String {
    let mut text = String::new();
    for step in steps {
        match step {
            Step::Key(key) if text.is_empty() => text.push_str(key),
            Step::Key(key) => {
                text.push('.');
                text.push_str(key);
            }
            Step::Index(index) => text.push_str(&format!("[{index}]")),
        }
    }
    text
}

fn at_mut<'a>(root: &'a mut Value, steps: &[Step]) -> &'a mut Value {
    steps.iter().fold(root, |value, step| match step {
        Step::Key(key) => &mut value[key.as_str()],
        Step::Index(index) => &mut value[*index],
    })
}

fn mutate(root: &Value, steps: &mut Vec<Step>, node: &Value, out: &mut Vec<(String, Value)>) {
    if !steps.is_empty() {
        for wrong in wrong_values() {
            let mut body = root.clone();
            *at_mut(&mut body, steps) = wrong.clone();
            out.push((format!("{} = {wrong}", describe(steps)), body));
        }
    }
    match node {
        Value::Object(object) => {
            for (key, child) in object {
                let mut body = root.clone();
                at_mut(&mut body, steps)
                    .as_object_mut()
                    .expect("an object")
                    .remove(key);
                steps.push(Step::Key(key.clone()));
                out.push((format!("without {}", describe(steps)), body));
                mutate(root, steps, child, out);
                steps.pop();
            }
            let mut body = root.clone();
            at_mut(&mut body, steps)
                .as_object_mut()
                .expect("an object")
                .insert("extra".to_owned(), json!(1));
            out.push((format!("{} with an unknown field", describe(steps)), body));
        }
        Value::Array(items) => {
            for (index, child) in items.iter().enumerate() {
                steps.push(Step::Index(index));
                mutate(root, steps, child, out);
                steps.pop();
            }
        }
        _ => {}
    }
}

/// Bodies that are not JSON.
pub fn malformed_bodies() -> Vec<String> {
    [
        "",
        " ",
        "{",
        "{\"problem\": [",
        "{\"problem\": {\"contacts\": [{\"position\": [1, 2,",
        "{\"problem\": \"abc",
        "{'problem': 1}",
        "{problem: 1}",
        "{\"problem\" 1}",
        "{\"problem\": 1,}",
        "[1, 2,]",
        "{\"a\": tru}",
        "{\"a\": nul}",
        "{\"a\": 01}",
        "{\"a\": 1e}",
        "{\"a\": \"\\q\"}",
        "{} trailing",
        "{}}",
        "\u{1}",
    ]
    .iter()
    .map(|body| (*body).to_owned())
    .collect()
}

/// Valid JSON that is no object, or an object of the wrong shape at the top.
pub fn wrong_shapes() -> Vec<String> {
    let mut bodies: Vec<String> = ["[]", "5", "null", "\"x\"", "true", "{}", "[{}]"]
        .iter()
        .map(|body| (*body).to_owned())
        .collect();
    // Deeply nested (within serde_json's depth limit, so the test can read it back).
    bodies.push(format!(
        "{{\"problem\": {}{}}}",
        "[".repeat(100),
        "]".repeat(100)
    ));
    bodies
}

/// A problem with every field set: a tangent, orthotropic friction, joints, a load
/// with torque and point.
pub fn full_problem() -> Value {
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

/// A request with every solver field set, cheap to run: `method` is `exact`, or `ep`
/// with three generations.
pub fn full_request(method: &str) -> Value {
    json!({
        "problem": full_problem(),
        "solver": {
            "method": method, "objective": "total", "friction_model": {"pyramid": 8},
            "encoding": "null_space", "seed": 1, "max_generations": 3,
            "max_evaluations": 1000, "time_limit_ms": 1000, "population": 8,
            "max_population": 16, "mutation_scale": 0.3, "fitness_window": 5,
            "weights": {"k1": 1.0, "k2": 1.0, "k3": 1.0, "k4": 1.0, "k5": 1.0},
            "step_size": "self_adaptive"
        }
    })
}
