//! The contract, `api/openapi.yaml`, checked against the server: the spec's endpoints are
//! exactly the router's, and real responses (bodies, errors, each event's data) validate
//! against the schemas the spec declares for them.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::collections::BTreeSet;

use serde_json::{Value, json};
use server_support::{TestServer, example, request, test_config};

fn spec() -> Value {
    let text = std::fs::read_to_string(format!("{}/api/openapi.yaml", env!("CARGO_MANIFEST_DIR")))
        .expect("api/openapi.yaml");
    serde_yaml_ng::from_str(&text).expect("the spec is YAML")
}

const METHODS: [&str; 5] = ["get", "post", "put", "delete", "patch"];

fn spec_endpoints(spec: &Value) -> BTreeSet<(String, String)> {
    let mut endpoints = BTreeSet::new();
    for (path, item) in spec["paths"].as_object().expect("paths") {
        for method in METHODS {
            if item.get(method).is_some() {
                endpoints.insert((method.to_uppercase(), path.clone()));
            }
        }
    }
    endpoints
}

#[test]
fn the_spec_and_the_router_have_the_same_endpoints() {
    let spec = spec();
    assert_eq!(spec["openapi"], "3.1.0");
    let router: BTreeSet<(String, String)> = grasp_force::server::endpoints()
        .into_iter()
        .map(|(method, path)| (method.to_string(), path.to_owned()))
        .collect();
    let documented = spec_endpoints(&spec);
    let undocumented: Vec<_> = router.difference(&documented).collect();
    let unserved: Vec<_> = documented.difference(&router).collect();
    assert!(
        undocumented.is_empty() && unserved.is_empty(),
        "served but not in the spec: {undocumented:?}; in the spec but not served: {unserved:?}"
    );
}

/// Every documented path answers its documented methods (not a route-level 404 or 405)
/// and refuses the others with 405, on the live server.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_live_server_answers_exactly_the_documented_methods() {
    let spec = spec();
    let server = TestServer::start().await;
    for (path, item) in spec["paths"].as_object().unwrap() {
        let concrete = path.replace("{id}", "0000000000000000");
        for method in METHODS {
            let response = server
                .client
                .request(
                    method.to_uppercase().parse().unwrap(),
                    server.url(&concrete),
                )
                .header("content-type", "application/json")
                .body("{}")
                .send()
                .await
                .unwrap();
            let status = response.status().as_u16();
            let body: Value = response.json().await.unwrap_or(Value::Null);
            if item.get(method).is_some() {
                assert_ne!(status, 405, "{method} {path} is documented");
                assert_ne!(
                    body["type"], "urn:grasp-force:problem:not-found",
                    "{method} {path}"
                );
                let responses = &item[method]["responses"];
                assert!(
                    responses.get(status.to_string()).is_some(),
                    "{method} {path} answered {status}, which the spec does not list"
                );
            } else {
                assert_eq!(status, 405, "{method} {path} is not documented");
            }
        }
    }
    server.stop().await;
}

/// Validates `instance` against a schema of the spec, resolving its `$ref`s.
fn check(spec: &Value, schema: &Value, instance: &Value, what: &str) {
    let errors = errors_of(spec, schema, instance);
    assert!(
        errors.is_empty(),
        "{what} does not match the spec: {errors:#?}\n{instance:#}"
    );
}

fn errors_of(spec: &Value, schema: &Value, instance: &Value) -> Vec<String> {
    let mut root = schema.clone();
    root.as_object_mut()
        .expect("a schema object")
        .insert("components".to_owned(), spec["components"].clone());
    let validator = jsonschema::draft202012::new(&root).expect("the spec's schema compiles");
    validator
        .iter_errors(instance)
        .map(|error| format!("{} at {}", error, error.instance_path()))
        .collect()
}

/// Guards against a vacuous check (a `$ref` that resolves to nothing accepts anything).
#[test]
fn the_schema_check_rejects_what_the_spec_forbids() {
    let spec = spec();
    let solution = json!({"$ref": "#/components/schemas/Solution"});
    assert!(!errors_of(&spec, &solution, &json!({"status": "optimal"})).is_empty());
    let job = json!({"$ref": "#/components/schemas/Job"});
    assert!(!errors_of(&spec, &job, &json!({"id": 1})).is_empty());
    let request = json!({"$ref": "#/components/schemas/SolveRequest"});
    let mut body = request_body();
    assert!(errors_of(&spec, &request, &body).is_empty());
    body["problem"]["contacts"][0]["colour"] = json!("red");
    assert!(!errors_of(&spec, &request, &body).is_empty());
    let events = &spec["paths"]["/v1/jobs/{id}/events"]["get"]["responses"]["200"]["content"]["text/event-stream"]
        ["schema"];
    let misnamed = json!({"event": "snapshots", "id": "1", "data": "{}"});
    assert!(!errors_of(&spec, events, &misnamed).is_empty());
    let job = json!({"$ref": "#/components/schemas/JobRequest"});
    let exact_job = json!({"problem": example("paper-ex1-iso"), "solver": {"method": "exact"}});
    assert!(!errors_of(&spec, &job, &exact_job).is_empty());
}

fn request_body() -> Value {
    request("paper-ex1-ortho", json!({"method": "ep", "seed": 1}))
}

fn resolve<'a>(spec: &'a Value, node: &'a Value) -> &'a Value {
    match node.get("$ref").and_then(Value::as_str) {
        Some(reference) => {
            let pointer = reference.trim_start_matches('#');
            resolve(spec, spec.pointer(pointer).expect("a resolvable $ref"))
        }
        None => node,
    }
}

/// Validates a response body against the schema the spec declares for that endpoint,
/// status and content type.
fn check_response(
    spec: &Value,
    method: &str,
    path: &str,
    status: u16,
    content_type: &str,
    body: &Value,
) {
    let what = format!("{method} {path} {status}");
    let operation = &spec["paths"][path][method];
    let response = resolve(spec, &operation["responses"][status.to_string()]);
    let schema = &response["content"][content_type]["schema"];
    assert!(
        schema.is_object(),
        "{what}: the spec declares no {content_type} body"
    );
    check(spec, schema, body, &what);
}

/// Validates an event against the spec's `JobEvent`: as an SSE event (name, id, data as
/// text), then its data against the `contentSchema` of the branch for its name (JSON
/// Schema treats `contentSchema` as an annotation only, so it is applied here).
fn check_event(spec: &Value, event: &server_support::SseEvent) {
    let stream = &spec["paths"]["/v1/jobs/{id}/events"]["get"]["responses"]["200"]["content"]["text/event-stream"]
        ["schema"];
    let what = format!("event {}", event.event);
    let id = event.id.expect("every event has an id").to_string();
    let raw = json!({"event": event.event, "id": id, "data": event.data.to_string()});
    check(spec, stream, &raw, &what);
    let branch = resolve(spec, stream)["oneOf"]
        .as_array()
        .expect("JobEvent is a oneOf")
        .iter()
        .find(|branch| branch["properties"]["event"]["const"] == event.event.as_str())
        .unwrap_or_else(|| panic!("event `{}` is not in the spec", event.event));
    let data = &branch["properties"]["data"];
    assert_eq!(data["contentMediaType"], "application/json", "{what}");
    check(spec, &data["contentSchema"], &event.data, &what);
}

async fn json_of(response: reqwest::Response) -> (u16, String, Value) {
    let status = response.status().as_u16();
    let content_type = response.headers()["content-type"]
        .to_str()
        .unwrap()
        .to_owned();
    (status, content_type, response.json().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_responses_match_the_spec_schemas() {
    let spec = spec();
    let server = TestServer::with_config(test_config()).await;
    let infeasible = json!({"problem": {
        "contacts": [{"position": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.1}],
        "load": {"force": [0.0, 0.0, -5.0]}
    }});
    for body in [
        request("paper-ex1-iso", json!({})),
        request(
            "paper-ex2-ortho",
            json!({"objective": "normal", "friction_model": {"pyramid": 8}}),
        ),
        request(
            "paper-ex1-ortho",
            json!({"method": "ep", "time_limit_ms": 2000}),
        ),
        infeasible,
    ] {
        let (status, content_type, solution) =
            json_of(server.post_json("/v1/solve", &body).await).await;
        check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    }

    let created = server
        .post_json(
            "/v1/jobs",
            &json!({"problem": example("paper-ex2-iso"), "online": true}),
        )
        .await;
    let (status, content_type, job) = json_of(created).await;
    check_response(&spec, "post", "/v1/jobs", status, &content_type, &job);
    let id = job["id"].as_str().unwrap().to_owned();
    let parked = server.wait_for_state(&id, &["converged"]).await;
    let mut stream = server.watch(&id, "").await;
    check_response(
        &spec,
        "get",
        "/v1/jobs/{id}",
        200,
        "application/json",
        &parked,
    );
    let (status, content_type, accepted) = json_of(
        server
            .put_load(&id, &json!({"force": [0.1, 0.0, -3.0]}))
            .await,
    )
    .await;
    check_response(
        &spec,
        "put",
        "/v1/jobs/{id}/load",
        status,
        &content_type,
        &accepted,
    );
    // Read on to the new load's convergence.
    let mut events = Vec::new();
    while !events
        .last()
        .is_some_and(|event: &server_support::SseEvent| {
            event.event == "converged" && event.data["load_version"] == 1
        })
    {
        events.push(
            stream
                .next()
                .await
                .expect("the stream goes on until the job ends"),
        );
    }
    let (status, content_type, cancelling) =
        json_of(server.delete(&format!("/v1/jobs/{id}")).await).await;
    check_response(
        &spec,
        "delete",
        "/v1/jobs/{id}",
        status,
        &content_type,
        &cancelling,
    );
    events.extend(stream.collect_all().await);
    let mut names = BTreeSet::new();
    for event in &events {
        check_event(&spec, event);
        names.insert(event.event.clone());
    }
    for name in ["snapshot", "load", "progress", "converged", "done"] {
        assert!(names.contains(name), "saw a `{name}` event");
    }
    let finished = server.get_json(&format!("/v1/jobs/{id}")).await;
    check_response(
        &spec,
        "get",
        "/v1/jobs/{id}",
        200,
        "application/json",
        &finished,
    );

    let history = server.get_json(&format!("/v1/jobs/{id}/history")).await;
    check_response(
        &spec,
        "get",
        "/v1/jobs/{id}/history",
        200,
        "application/json",
        &history,
    );
    for query in ["", "?state=cancelled,done&limit=1"] {
        let list = server.get_json(&format!("/v1/jobs{query}")).await;
        check_response(&spec, "get", "/v1/jobs", 200, "application/json", &list);
        assert!(!list["jobs"].as_array().unwrap().is_empty(), "{list}");
    }

    let errors = [
        server.post_json("/v1/solve", &json!({"problem": {}})).await,
        server.get("/v1/jobs/nope").await,
        server.get("/nowhere").await,
        server
            .put_load(&id, &json!({"force": [0.0, 0.0, 1.0]}))
            .await,
        // GET /v1/jobs lists jobs now (it was 405): a bad page size is the error here.
        server.get("/v1/jobs?limit=0").await,
        server
            .client
            .patch(server.url("/v1/jobs"))
            .send()
            .await
            .unwrap(),
        server
            .client
            .post(server.url("/v1/solve"))
            .body("{")
            .header("content-type", "application/json")
            .send()
            .await
            .unwrap(),
    ];
    for response in errors {
        let (status, content_type, problem) = json_of(response).await;
        assert_eq!(content_type, "application/problem+json");
        let schema = &spec["components"]["schemas"]["ProblemDetails"];
        check(&spec, schema, &problem, &format!("a {status} problem"));
    }
    for path in ["/healthz", "/readyz"] {
        let body = server.get_json(path).await;
        check_response(&spec, "get", path, 200, "application/json", &body);
    }
    server.stop().await;
}

/// A schema-valid contact: one finger pushing up at the origin.
fn one_contact(friction: Value) -> Value {
    json!({"position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "friction": friction})
}

async fn problem_of(response: reqwest::Response) -> (u16, Value) {
    let (status, content_type, body) = json_of(response).await;
    assert_eq!(content_type, "application/problem+json", "{body}");
    (status, body)
}

/// Found by schemathesis: serde's derived structs also took a JSON array of their fields
/// in order, so `"solver": [null, null]` or a whole request as an array was accepted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_array_where_the_spec_wants_an_object_is_refused_by_its_path() {
    let server = TestServer::start().await;
    let problem =
        json!({"contacts": [one_contact(json!(0.5))], "load": {"force": [0.0, 0.0, -1.0]}});
    let contact_as_array = json!([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], null, 0.5]);
    let cases = [
        (
            "/v1/solve",
            json!({"problem": problem, "solver": [null, null]}),
            "solver",
        ),
        ("/v1/solve", json!([problem]), ""),
        (
            "/v1/solve",
            json!({"problem": [[one_contact(json!(0.5))], {"force": [0.0, 0.0, -1.0]}]}),
            "problem",
        ),
        (
            "/v1/solve",
            json!({"problem": {"contacts": [contact_as_array], "load": {"force": [0.0, 0.0, -1.0]}}}),
            "problem.contacts[0]",
        ),
        (
            "/v1/solve",
            json!({"problem": {"contacts": [one_contact(json!(0.5))], "load": [[0.0, 0.0, -1.0]]}}),
            "problem.load",
        ),
        (
            "/v1/jobs",
            json!({"problem": problem, "solver": [null]}),
            "solver",
        ),
    ];
    for (path, body, field) in cases {
        let (status, problem) = problem_of(server.post_json(path, &body).await).await;
        assert_eq!(status, 422, "{body}: {problem}");
        assert_eq!(problem["field"], field, "{body}: {problem}");
    }
    let id = server
        .create_job(&json!({"problem": example("paper-ex1-iso"), "online": true}))
        .await;
    let (status, problem) =
        problem_of(server.put_load(&id, &json!([[0.0, 0.0, -1.0]])).await).await;
    assert_eq!(status, 422, "{problem}");
    assert_eq!(problem["field"], "", "{problem}");
    server.stop().await;
}

/// The spec says so (an optional field sent as null is one left out); the server did it
/// all along, and schemathesis found the spec silent on it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn null_optional_fields_are_absent_fields() {
    let spec = spec();
    let server = TestServer::start().await;
    let mut contact = one_contact(json!(0.5));
    contact["tangent"] = Value::Null;
    contact["joints"] = Value::Null;
    let body = json!({
        "problem": {"contacts": [contact], "load": {"force": [0.0, 0.0, -1.0], "torque": null, "point": null}},
        "solver": {"method": null, "objective": null, "friction_model": null, "weights": null, "seed": null}
    });
    let request = json!({"$ref": "#/components/schemas/SolveRequest"});
    check(&spec, &request, &body, "a request with nulls");
    let (status, content_type, solution) =
        json_of(server.post_json("/v1/solve", &body).await).await;
    assert_eq!(status, 200, "{solution}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    assert_eq!(solution["status"], "optimal");
    server.stop().await;
}

/// Found by schemathesis: a friction coefficient of 5e-324 makes the friction residual
/// r_t / mu overflow, and the infinity was written as `null` where the spec has a number.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_residual_beyond_f64_is_still_a_number() {
    let spec = spec();
    let server = TestServer::start().await;
    let body = json!({"problem": {
        "contacts": [{"position": [0.0, 0.0, 0.0], "normal": [-1.7976931348623157e308, 0.0, 0.0], "friction": 5e-324}],
        "load": {"force": [0.0, 0.0, 1.0]}
    }});
    let (status, content_type, solution) =
        json_of(server.post_json("/v1/solve", &body).await).await;
    assert_eq!(status, 200, "{solution}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    assert_eq!(solution["status"], "infeasible", "{solution}");
    assert_eq!(solution["residuals"]["friction"], f64::MAX, "{solution}");
    assert_eq!(solution["feasible"], false);
    server.stop().await;
}

/// Found by schemathesis: on a grasp spanning 1e-279 to 1e270 the EP's dual encoding
/// produced NaN forces, written as nulls, with norms and residuals of 0 and `feasible:
/// true` (NaN slipped through the max() of the residuals).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forces_that_overflow_are_never_reported() {
    let spec = spec();
    let server = TestServer::start().await;
    let body = json!({
        "problem": {
            "load": {"force": [4.900936813804752e-279, 5.561787556279183e16, 3.7331568686217215e270]},
            "contacts": [
                {"friction": 1.1754943508222875e-38,
                 "normal": [-5.948285684531293e16, 6.1689830589391864e16, 7.709810577993801e-176],
                 "tangent": [-4.1686086540629016e-159, 4.657353130879319e16, -5.823850028764603e16],
                 "position": [1.175494351e-38, 4.8888532237103e16, 6.126654472311084e16]},
                {"normal": [-2.00001, 9.422527724139809e253, -1.9], "friction": 0.99999,
                 "position": [2.225073858507e-311, -4747984764920160.0, 4.109682406895958e16]},
                {"normal": [2.819717608955247e16, 1.5617254038120976e-260, -6.627746370893083e16],
                 "friction": 3.806851226753467e-167,
                 "position": [-3.4623181932241356e16, -6.103515625e-05, -9.362715536235695e26]}
            ]
        },
        "solver": {"method": "ep", "encoding": "dual", "max_generations": 300}
    });
    let (status, content_type, solution) =
        json_of(server.post_json("/v1/solve", &body).await).await;
    assert_eq!(status, 200, "{solution}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    for contact in solution["contacts"].as_array().unwrap() {
        for value in contact["force"].as_array().unwrap() {
            assert!(value.is_f64(), "{solution}");
        }
    }
    if solution["status"] == "infeasible" {
        // Since issue 10 the exact solver, working in the grasp's own frame, proves this
        // grasp infeasible with a checked Farkas certificate; the EP's answer then is the
        // closest grasp, in numbers.
        assert!(solution["closest"]["certificate"].is_object(), "{solution}");
    } else {
        // The forces reported are zeros standing in for the overflowed ones, and the
        // answer says so rather than comparing them with the optimum.
        assert!(
            solution["detail"]
                .as_str()
                .is_some_and(|detail| detail.contains("zero forces stand in")),
            "{solution}"
        );
        assert_eq!(solution["norm"], 0.0, "{solution}");
    }
    server.stop().await;
}

/// Found by schemathesis: a contact at -f64::MAX makes the closest grasp's unbalanced
/// moment overflow (inf - inf), and its `wrench` and `residual` were written as nulls
/// where the spec has numbers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_closest_grasp_at_extreme_lengths_reports_numbers() {
    let spec = spec();
    let server = TestServer::start().await;
    let body = json!({"problem": {
        "contacts": [{"friction": 6.116160631480102e-286,
                      "normal": [1.08673398560687e-174, 4.233251176881212e41, 1.7976931348623155e308],
                      "position": [0.99999, -1.7976931348623157e308, -7.1442675939265096e16]}],
        "load": {"force": [8959058319217303.0, 4.742303524682193e16, -7.124514244959589e16]}}});
    let (status, content_type, solution) =
        json_of(server.post_json("/v1/solve", &body).await).await;
    assert_eq!(status, 200, "{solution}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    assert_eq!(solution["status"], "infeasible", "{solution}");
    let closest = &solution["closest"];
    assert!(
        closest["residual"]
            .as_f64()
            .is_some_and(|residual| residual > 0.0),
        "{solution}"
    );
    assert!(
        closest["wrench"]
            .as_array()
            .unwrap()
            .iter()
            .all(Value::is_f64),
        "{solution}"
    );
    server.stop().await;
}

/// Found by schemathesis (seed 3): the spec required a tangent for any friction pair,
/// but an equal pair is isotropic friction and the server rightly takes it without one.
/// The spec now says what the server does: a tangent is needed when the pair differs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tangent_is_required_only_when_the_friction_pair_differs() {
    let spec = spec();
    let server = TestServer::start().await;
    let with_friction = |friction: Value| {
        let mut problem = example("paper-ex1-iso");
        for contact in problem["contacts"].as_array_mut().unwrap() {
            contact["friction"] = friction.clone();
            contact.as_object_mut().unwrap().remove("tangent");
        }
        json!({"problem": problem, "solver": {"method": "exact"}})
    };
    let (status, content_type, solution) = json_of(
        server
            .post_json("/v1/solve", &with_friction(json!([0.5, 0.5])))
            .await,
    )
    .await;
    assert_eq!(status, 200, "{solution}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &solution);
    let (status, content_type, problem) = json_of(
        server
            .post_json("/v1/solve", &with_friction(json!([0.5, 0.3])))
            .await,
    )
    .await;
    assert_eq!(status, 422, "{problem}");
    check_response(&spec, "post", "/v1/solve", status, &content_type, &problem);
    assert_eq!(problem["field"], "problem.contacts[0].tangent", "{problem}");
    server.stop().await;
}

/// Found by schemathesis: it reads the served contract as YAML, which the spec had
/// declared a string.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_served_contract_matches_its_own_schema() {
    let spec = spec();
    let server = TestServer::start().await;
    let response = server.get("/v1/openapi.yaml").await;
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "application/yaml");
    let served: Value = serde_yaml_ng::from_str(&response.text().await.unwrap()).unwrap();
    assert_eq!(served, spec);
    check_response(
        &spec,
        "get",
        "/v1/openapi.yaml",
        200,
        "application/yaml",
        &served,
    );
    server.stop().await;
}
