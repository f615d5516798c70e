//! Property tests over whole request bodies sent to the live server: valid requests
//! with one or two parts broken (an extreme number, a wrong type, a missing or unknown
//! field, duplicated or coincident contacts, a zero load, the contact limit and one past
//! it), and raw bytes (truncated JSON, deep nesting, long arrays, stray bytes, the wrong
//! media type).
//!
//! The oracle is the library itself: each body is also parsed, held to the server's
//! limits (`Limits::cap_solver`) and solved in-process. A body that is not JSON must get
//! 400; one the library refuses, 422 naming the same field; one it accepts, 200 with the
//! very Solution it computes. Nothing may get a 5xx.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::sync::OnceLock;
use std::time::Duration;

use grasp_force::InputError;
use grasp_force::intake::{Door, intake};
use grasp_force::model::MAX_CONTACTS;
use grasp_force::request::{Request, RequestInput};
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::server::{Config, Limits};
use grasp_force::{Status, parse};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use serde_json::{Value, json};
use server_support::{TestServer, example, test_config};

/// The server's limits: a generation cap that binds long before the wall-time cap, so
/// every EP answer is deterministic (a hostile `max_generations` or none at all is cut
/// to it on both sides).
fn limits() -> Limits {
    Limits {
        max_generations: 2000,
        solve_time_limit: Duration::from_secs(120),
        ..Limits::default()
    }
}

/// One server for every case, on a runtime of its own: proptest drives cases
/// synchronously, each sent with `block_on`.
fn server() -> &'static (tokio::runtime::Runtime, TestServer) {
    static SERVER: OnceLock<(tokio::runtime::Runtime, TestServer)> = OnceLock::new();
    SERVER.get_or_init(|| {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("a runtime");
        let config = Config {
            limits: limits(),
            ..test_config()
        };
        let server = runtime.block_on(TestServer::with_config(config));
        (runtime, server)
    })
}

struct Answer {
    status: u16,
    content_type: String,
    body: Vec<u8>,
}

fn post(path: &str, content_type: &str, body: Vec<u8>) -> Answer {
    send(reqwest::Method::POST, path, content_type, body)
}

fn send(method: reqwest::Method, path: &str, content_type: &str, body: Vec<u8>) -> Answer {
    let (runtime, server) = server();
    runtime.block_on(async {
        let response = server
            .client
            .request(method, server.url(path))
            .header("content-type", content_type)
            .body(body)
            .send()
            .await
            .expect("the server answers");
        Answer {
            status: response.status().as_u16(),
            content_type: response
                .headers()
                .get("content-type")
                .and_then(|value| value.to_str().ok())
                .unwrap_or_default()
                .to_owned(),
            body: response.bytes().await.expect("a body").to_vec(),
        }
    })
}

/// A 4xx answer is RFC 9457 problem+json, consistent with its status.
fn problem_details(answer: &Answer) -> Value {
    assert!(
        (400..500).contains(&answer.status),
        "status {}: {}",
        answer.status,
        String::from_utf8_lossy(&answer.body)
    );
    assert_eq!(answer.content_type, "application/problem+json");
    let details: Value = serde_json::from_slice(&answer.body).expect("a JSON problem body");
    assert_eq!(details["status"], answer.status, "{details}");
    assert!(
        details["type"]
            .as_str()
            .is_some_and(|kind| kind.starts_with("urn:grasp-force:problem:")),
        "{details}"
    );
    assert!(
        details["title"]
            .as_str()
            .is_some_and(|title| !title.is_empty()),
        "{details}"
    );
    details
}

/// What the server should make of a `/v1/solve` body, step by step as its handler
/// does: a request, or the status and field path of the refusal.
fn expected(bytes: &[u8]) -> Result<Request, (u16, Option<String>)> {
    if serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_err() {
        return Err((400, None));
    }
    let refused = |error: InputError| (422, Some(error.path));
    let input: RequestInput = parse::from_json(bytes).map_err(refused)?;
    // The server's one door (`grasp_force::intake`), as its handler calls it.
    let admitted =
        intake(&limits(), Door::Solve, &input.solver, &input.problem).map_err(refused)?;
    Ok(admitted.request)
}

/// Sends `bytes` to `/v1/solve` and checks the answer against the library's.
fn check_solve(bytes: Vec<u8>) {
    let expected = expected(&bytes);
    let answer = post("/v1/solve", "application/json", bytes);
    match expected {
        Err((status, field)) => {
            let details = problem_details(&answer);
            assert_eq!(answer.status, status, "{details}");
            assert_eq!(
                details["field"].as_str(),
                field.as_deref(),
                "the server names the field the library does: {details}"
            );
        }
        Ok(request) => {
            assert_eq!(
                answer.status,
                200,
                "the library accepts it: {}",
                String::from_utf8_lossy(&answer.body)
            );
            let served: Value = serde_json::from_slice(&answer.body).expect("a JSON Solution");
            let solution = grasp_force::solve(&request).expect("the library solves it");
            let expected = serde_json::to_value(&solution).expect("serialisable");
            assert_eq!(without_timing(served), without_timing(expected));
            if solution.status == Status::Optimal {
                assert!(solution.feasible, "{solution:?}");
            }
        }
    }
}

/// A Solution with its wall-clock figure removed: everything else is deterministic
/// (the exact solver, and the EP under a generation limit with a fixed seed).
fn without_timing(mut solution: Value) -> Value {
    if let Some(object) = solution.as_object_mut() {
        object.remove("elapsed_us");
    }
    solution
}

/// A valid request: a seeded grasp of 2-8 contacts (some orthotropic, some with
/// torque-limited fingers) or a paper example, solved exactly or by a short EP.
fn valid_request() -> impl Strategy<Value = Value> {
    let grasp = prop_oneof![
        (0u64..1000, 2usize..=8).prop_map(|(seed, contacts)| {
            let options = ScenarioOptions {
                orthotropic: 0.4,
                torque_limited: 0.3,
            };
            serde_json::to_value(scenario::feasible(seed, contacts, options)).unwrap()
        }),
        (0u64..1000, 2usize..=6).prop_map(|(seed, contacts)| {
            serde_json::to_value(scenario::infeasible(
                seed,
                contacts,
                ScenarioOptions::default(),
            ))
            .unwrap()
        }),
        prop::sample::select(vec![
            "paper-ex1-iso",
            "paper-ex1-ortho",
            "paper-ex2-iso",
            "paper-ex2-ortho"
        ])
        .prop_map(example),
    ];
    let solver = prop_oneof![
        prop::sample::select(vec!["total", "normal"])
            .prop_map(|objective| json!({"method": "exact", "objective": objective})),
        (
            0u64..100,
            1u64..=15,
            prop::sample::select(vec!["normal", "null_space", "dual"])
        )
            .prop_map(|(seed, generations, encoding)| json!({
                "method": "ep", "seed": seed, "max_generations": generations,
                "encoding": encoding, "population": 16
            })),
    ];
    (grasp, solver).prop_map(|(problem, solver)| json!({"problem": problem, "solver": solver}))
}

/// A value built to break whatever reads it.
fn hostile_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        prop::sample::select(vec![
            0.0,
            -0.0,
            1e300,
            -1e300,
            1e-300,
            5e-324,
            f64::MIN_POSITIVE / 4.0,
            f64::MAX,
            1e-12,
            1e12,
        ])
        .prop_map(|number| json!(number)),
        (-1e6f64..1e6).prop_map(|number| json!(number)),
        Just(json!(null)),
        Just(json!(true)),
        Just(json!("1.0")),
        Just(json!([])),
        Just(json!({})),
        Just(json!([[1.0, 2.0, 3.0]])),
        Just(json!(u64::MAX)),
        Just(json!(-1)),
    ]
}

/// Every location in a document: object keys and array indices, root excluded.
fn locations(value: &Value, at: &mut Vec<Vec<Step>>, path: &mut Vec<Step>) {
    match value {
        Value::Object(object) => {
            for (key, child) in object {
                path.push(Step::Key(key.clone()));
                at.push(path.clone());
                locations(child, at, path);
                path.pop();
            }
        }
        Value::Array(items) => {
            for (index, child) in items.iter().enumerate() {
                path.push(Step::Index(index));
                at.push(path.clone());
                locations(child, at, path);
                path.pop();
            }
        }
        _ => {}
    }
}

#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

#[derive(Debug, Clone)]
enum Break {
    Replace(Value),
    Remove,
    AddUnknownField,
    DuplicateContacts,
    CoincidentContacts,
    ZeroLoad,
    Contacts(usize),
    ZeroJacobianColumn,
}

fn a_break() -> impl Strategy<Value = Break> {
    prop_oneof![
        6 => hostile_value().prop_map(Break::Replace),
        2 => Just(Break::Remove),
        1 => Just(Break::AddUnknownField),
        1 => Just(Break::DuplicateContacts),
        1 => Just(Break::CoincidentContacts),
        1 => Just(Break::ZeroLoad),
        1 => prop::sample::select(vec![0, 1, MAX_CONTACTS, MAX_CONTACTS + 1]).prop_map(Break::Contacts),
        1 => Just(Break::ZeroJacobianColumn),
    ]
}

fn at_mut<'a>(value: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    path.iter().try_fold(value, |node, step| match step {
        Step::Key(key) => node.get_mut(key.as_str()),
        Step::Index(index) => node.get_mut(*index),
    })
}

fn apply(request: &mut Value, change: &Break, pick: usize) {
    let mut at = Vec::new();
    locations(request, &mut at, &mut Vec::new());
    let path = &at[pick % at.len()];
    match change {
        Break::Replace(value) => {
            if let Some(target) = at_mut(request, path) {
                *target = value.clone();
            }
        }
        Break::Remove => {
            let (last, parent) = path.split_last().expect("root excluded");
            match (at_mut(request, parent), last) {
                (Some(Value::Object(object)), Step::Key(key)) => {
                    object.remove(key);
                }
                (Some(Value::Array(items)), Step::Index(index)) => {
                    items.remove(*index);
                }
                _ => {}
            }
        }
        Break::AddUnknownField => {
            let (_, parent) = path.split_last().expect("root excluded");
            if let Some(Value::Object(object)) = at_mut(request, parent) {
                object.insert("surprise".to_owned(), json!(1));
            }
        }
        Break::DuplicateContacts => {
            let contacts = request["problem"]["contacts"].as_array_mut().unwrap();
            let copies = contacts.clone();
            contacts.extend(copies);
        }
        Break::CoincidentContacts => {
            for contact in request["problem"]["contacts"].as_array_mut().unwrap() {
                contact["position"] = json!([0.0, 0.0, 0.0]);
            }
        }
        Break::ZeroLoad => request["problem"]["load"] = json!({"force": [0.0, 0.0, 0.0]}),
        Break::Contacts(count) => {
            let contacts = request["problem"]["contacts"].as_array_mut().unwrap();
            let template = contacts[0].clone();
            *contacts = (0..*count)
                .map(|index| {
                    let mut contact = template.clone();
                    contact["position"][0] = json!(index as f64 * 1e-3);
                    contact
                })
                .collect();
        }
        Break::ZeroJacobianColumn => {
            let contacts = request["problem"]["contacts"].as_array_mut().unwrap();
            contacts[0]["joints"] = json!({
                "jacobian": [[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
                "torque_min": [0.5, -1.0],
                "torque_max": [1.0, 1.0],
            });
        }
    }
}

/// Raw bodies: not a request object at all, or one cut or stuffed.
fn raw_body() -> impl Strategy<Value = Vec<u8>> {
    let valid = serde_json::to_vec(&json!({"problem": example("paper-ex1-iso")})).unwrap();
    let cut = valid.clone();
    let stuffed = valid.clone();
    prop_oneof![
        (0..valid.len()).prop_map(move |end| cut[..end].to_vec()),
        (0..valid.len(), any::<u8>()).prop_map(move |(at, byte)| {
            let mut body = stuffed.clone();
            body.insert(at, byte);
            body
        }),
        (1usize..20_000).prop_map(|depth| {
            let mut body = "[".repeat(depth).into_bytes();
            body.extend(std::iter::repeat_n(b']', depth));
            body
        }),
        (1usize..20_000).prop_map(|depth| {
            let mut body = b"{\"problem\":".to_vec();
            body.extend("{\"a\":".repeat(depth).into_bytes());
            body.push(b'1');
            body.extend(std::iter::repeat_n(b'}', depth + 1));
            body
        }),
        (1usize..50_000).prop_map(|length| {
            let numbers = vec!["1e300"; length].join(",");
            format!("{{\"problem\": {{\"contacts\": [{numbers}]}}}}").into_bytes()
        }),
        prop::collection::vec(any::<u8>(), 0..256),
        Just(b"null".to_vec()),
        Just(b"[]".to_vec()),
        Just(Vec::new()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    /// A valid request with one or two parts broken.
    #[test]
    fn broken_requests_get_the_libraries_answer_or_its_error(
        request in valid_request(),
        breaks in prop::collection::vec((a_break(), any::<usize>()), 0..=2),
    ) {
        let mut request = request;
        for (change, pick) in &breaks {
            apply(&mut request, change, *pick);
        }
        check_solve(serde_json::to_vec(&request).unwrap());
    }

    #[test]
    fn raw_bodies_get_a_4xx_or_the_libraries_answer(body in raw_body()) {
        check_solve(body);
    }

    /// Jobs and load updates parse the same documents; the same rule holds.
    #[test]
    fn broken_loads_get_a_path_named_4xx(load in hostile_value(), field in prop::sample::select(vec!["force", "torque"]), index in 0usize..3) {
        let mut body = json!({"force": [0.0, 0.0, -1.0], "torque": [0.0, 0.0, 0.0]});
        body[field][index] = load;
        let bytes = serde_json::to_vec(&body).unwrap();
        let library = parse::load(&bytes);
        let (runtime, server) = server();
        // An online job parks once converged, so a valid load is taken (200).
        let job = runtime.block_on(async {
            let job = server.create_job(&json!({
                "problem": example("paper-ex1-iso"),
                "solver": {"method": "ep", "seed": 1},
                "online": true,
            })).await;
            server.wait_for_state(&job, &["converged"]).await;
            job
        });
        let answer = send(reqwest::Method::PUT, &format!("/v1/jobs/{job}/load"), "application/json", bytes);
        match library {
            Err(error) => {
                let details = problem_details(&answer);
                prop_assert_eq!(details["field"].as_str(), Some(error.path.as_str()));
            }
            Ok(_) => prop_assert_eq!(answer.status, 200),
        }
        runtime.block_on(server.delete(&format!("/v1/jobs/{job}")));
    }

    /// The media type is checked before the body.
    #[test]
    fn a_wrong_media_type_gets_415(content_type in prop::sample::select(vec!["text/plain", "application/x-www-form-urlencoded", "", "application/jsonx", "multipart/form-data"])) {
        let body = serde_json::to_vec(&json!({"problem": example("paper-ex1-iso")})).unwrap();
        let answer = post("/v1/solve", content_type, body);
        prop_assert_eq!(answer.status, 415);
        problem_details(&answer);
    }
}
