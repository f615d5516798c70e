//! The HTTP service, tested as a user would: a real server on 127.0.0.1:0, real HTTP.
//!
//! No test asserts a timing or a specific EP trajectory: streams are checked for their
//! structure (order, ids, monotone best norm) and answers against the exact solver.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::time::Duration;

use serde_json::{Value, json};
use server_support::{
    CERTIFIED, PATIENCE, SseEvent, TestServer, close, example, large_problem, request, test_config,
};

const EP_STATUSES: [&str; 4] = [
    "converged",
    "generation_limit",
    "evaluation_limit",
    "time_limit",
];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn solve_exact_returns_the_certified_optima() {
    let server = TestServer::start().await;
    for (name, optimum) in CERTIFIED {
        let response = server
            .post_json("/v1/solve", &request(name, json!({"method": "exact"})))
            .await;
        assert_eq!(response.status(), 200, "{name}");
        assert_eq!(response.headers()["content-type"], "application/json");
        let solution: Value = response.json().await.unwrap();
        assert_eq!(solution["status"], "optimal", "{name}");
        assert_eq!(solution["feasible"], true, "{name}");
        let norm = solution["norm"].as_f64().unwrap();
        assert!(
            close(norm, optimum, 1e-6),
            "{name}: {norm} vs certified {optimum}"
        );
    }
    // A bare problem with no solver block defaults to the exact method.
    let solution: Value = server
        .post_json("/v1/solve", &json!({"problem": example("paper-ex1-iso")}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(solution["method"], "exact");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn solve_ep_reaches_the_certified_optima() {
    let server = TestServer::start().await;
    for (name, optimum) in CERTIFIED {
        let body = request(
            name,
            json!({"method": "ep", "seed": 7, "time_limit_ms": 5000}),
        );
        let response = server.post_json("/v1/solve", &body).await;
        assert_eq!(response.status(), 200, "{name}");
        let solution: Value = response.json().await.unwrap();
        assert_eq!(solution["method"], "ep", "{name}");
        assert!(
            EP_STATUSES.contains(&solution["status"].as_str().unwrap()),
            "{name}: {solution}"
        );
        assert_eq!(solution["feasible"], true, "{name}: {solution}");
        let certified = solution["optimum"]["norm"].as_f64().unwrap();
        assert!(
            close(certified, optimum, 1e-6),
            "{name}: optimum {certified}"
        );
        let norm = solution["norm"].as_f64().unwrap();
        assert!(
            norm >= optimum * (1.0 - 1e-6),
            "{name}: an EP answer is never better than the optimum"
        );
        let gap = solution["optimum"]["gap"].as_f64().unwrap();
        assert!(gap <= 1e-3, "{name}: gap {gap}");
    }
    server.stop().await;
}

/// Ids increase, and within one load version progress generations increase and, once
/// the answer is feasible (violation within the 1e-9 tolerance), its best norm never
/// rises: the EP's record describes the best feasible string so far.
fn assert_well_ordered(events: &[SseEvent]) {
    let mut last_id = 0;
    let mut last: Option<(u64, u64, f64)> = None;
    for event in events {
        let id = event.id.expect("every event has an id");
        assert!(id > last_id, "ids increase: {id} after {last_id}");
        last_id = id;
        if event.event == "load" {
            last = None;
        }
        if event.event != "progress" {
            continue;
        }
        let version = event.data["load_version"].as_u64().unwrap();
        let generation = event.data["generation"].as_u64().unwrap();
        let norm = event.data["best_norm"].as_f64().unwrap();
        let feasible = event.data["violation"].as_f64().unwrap() <= 1e-9;
        if let Some((last_version, last_generation, last_norm)) = last
            && last_version == version
        {
            assert!(generation > last_generation, "generations increase");
            if feasible {
                assert!(
                    norm <= last_norm * (1.0 + 1e-12),
                    "best norm {norm} after {last_norm}"
                );
            }
        }
        last = Some((
            version,
            generation,
            if feasible { norm } else { f64::INFINITY },
        ));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_stream_is_snapshot_progress_converged_done() {
    let server = TestServer::start().await;
    let id = server
        .create_job(&request("paper-ex2-iso", json!({"seed": 3})))
        .await;
    let events = server.watch(&id, "").await.collect_all().await;
    assert_eq!(events[0].event, "snapshot", "{events:#?}");
    assert_eq!(events[0].data["id"], id.as_str());
    let done = events.last().unwrap();
    assert_eq!(done.event, "done");
    assert_eq!(done.data["state"], "done");
    let solution = &done.data["solution"];
    assert_eq!(solution["feasible"], true);
    if solution["status"] == "converged" && events.len() > 2 {
        let converged = &events[events.len() - 2];
        assert_eq!(converged.event, "converged");
        assert_eq!(converged.data["load_version"], 0);
    }
    for event in &events[1..events.len() - 1] {
        assert!(
            ["progress", "converged", "lagged"].contains(&event.event.as_str()),
            "{event:?}"
        );
        if event.event != "lagged" {
            assert_eq!(event.data["load_version"], 0);
        }
    }
    assert_well_ordered(&events[1..]);
    let view = server.get_json(&format!("/v1/jobs/{id}")).await;
    assert_eq!(view["state"], "done");
    assert_eq!(&view["solution"], solution);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_online_job_reconverges_on_a_new_load_for_every_watcher_and_cancels() {
    let server = TestServer::start().await;
    let name = "paper-ex1-iso";
    let body = json!({"problem": example(name), "solver": {"seed": 11}, "online": true});
    let id = server.create_job(&body).await;
    let parked = server.wait_for_state(&id, &["converged"]).await;
    assert_eq!(parked["load_version"], 0);
    assert_eq!(parked["best"]["feasible"], true, "{parked}");

    let mut first = server.watch(&id, "").await;
    let mut second = server.watch(&id, "").await;
    let mut thinned = server.watch(&id, "?every=3").await;
    let mut snapshot_id = 0;
    for stream in [&mut first, &mut second, &mut thinned] {
        let snapshot = stream.next().await.unwrap();
        assert_eq!(snapshot.event, "snapshot");
        assert_eq!(snapshot.data["state"], "converged");
        snapshot_id = snapshot.id.unwrap();
    }

    let new_load = json!({"force": [0.5, 0.2, -6.0], "point": [0.5, 0.5, 0.5]});
    let response = server.put_load(&id, &new_load).await;
    assert_eq!(response.status(), 200);
    let accepted: Value = response.json().await.unwrap();
    assert_eq!(accepted["load_version"], 1);
    let mut problem = example(name);
    problem["load"] = new_load.clone();
    let exact: Value = server
        .post_json("/v1/solve", &json!({"problem": problem}))
        .await
        .json()
        .await
        .unwrap();
    let exact_norm = exact["norm"].as_f64().unwrap();
    assert_eq!(accepted["optimum"]["status"], "optimal");
    assert!(close(
        accepted["optimum"]["norm"].as_f64().unwrap(),
        exact_norm,
        1e-9
    ));

    let seen = first.until("converged").await;
    assert_eq!(
        seen,
        second.until("converged").await,
        "two watchers see the same events"
    );
    assert!(seen[0].id.unwrap() > snapshot_id);
    assert_eq!(seen[0].event, "load");
    assert_eq!(seen[0].data["load_version"], 1);
    assert_well_ordered(&seen);
    let converged = seen.last().unwrap();
    assert_eq!(converged.data["load_version"], 1);
    assert!(
        seen.iter()
            .filter(|event| event.event == "progress")
            .all(|event| event.data["load_version"] == 1)
    );
    let solution = &converged.data["solution"];
    assert_eq!(solution["feasible"], true, "{solution}");
    assert!(close(
        solution["optimum"]["norm"].as_f64().unwrap(),
        exact_norm,
        1e-6
    ));
    assert!(
        solution["optimum"]["gap"].as_f64().unwrap() <= 1e-3,
        "{solution}"
    );

    let thinned_seen = thinned.until("converged").await;
    assert_eq!(thinned_seen[0].event, "load");
    // At most one progress per window of 3 generations: the multiple of 3 that opens
    // it, unless the watcher lagged (a `lagged` then comes just before).
    let mut last_window = None;
    for (position, event) in thinned_seen.iter().enumerate() {
        if event.event != "progress" {
            continue;
        }
        let generation = event.data["generation"].as_u64().unwrap();
        assert!(
            last_window < Some(generation / 3),
            "?every=3: one progress per window: {thinned_seen:#?}"
        );
        last_window = Some(generation / 3);
        let lagged = position > 0 && thinned_seen[position - 1].event == "lagged";
        assert!(
            generation % 3 == 0 || lagged,
            "?every=3 sends the multiples of 3 to a watcher that keeps up: {generation}"
        );
    }

    let view = server.wait_for_state(&id, &["converged"]).await;
    assert_eq!(view["load_version"], 1);
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 202);
    for stream in [&mut first, &mut second, &mut thinned] {
        let done = stream.next().await.unwrap();
        assert_eq!(done.event, "done");
        assert_eq!(done.data["state"], "cancelled");
        assert_eq!(done.data["solution"]["status"], "cancelled");
        assert!(stream.next().await.is_none(), "the stream ends after done");
    }

    let late = server.watch(&id, "").await.collect_all().await;
    let names: Vec<&str> = late.iter().map(|event| event.event.as_str()).collect();
    assert_eq!(
        names,
        ["snapshot", "done"],
        "a late watcher gets the snapshot first"
    );
    assert_eq!(late[0].data["state"], "cancelled");

    assert_eq!(server.put_load(&id, &new_load).await.status(), 409);
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 409);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_job_is_cancelled_within_a_generation() {
    let server = TestServer::start().await;
    // The `normal` encoding runs for thousands of generations on this grasp (the dual
    // one converges in about 12, and then a DELETE could come between its last
    // generation and its end, which is `done`).
    let id = server
        .create_job(&json!({"problem": large_problem(48), "solver": {"encoding": "normal"}}))
        .await;
    let deadline = tokio::time::Instant::now() + PATIENCE;
    loop {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        if view["generation"].as_u64().unwrap() >= 1 || view["state"] != "queued" {
            break;
        }
        assert!(tokio::time::Instant::now() < deadline, "the job starts");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let response = server.delete(&format!("/v1/jobs/{id}")).await;
    if response.status() == 409 {
        eprintln!("the job finished before it could be cancelled; nothing to check");
        return server.stop().await;
    }
    assert_eq!(response.status(), 202);
    let asked: Value = response.json().await.unwrap();
    let view = server.wait_for_state(&id, &["cancelled"]).await;
    assert_eq!(view["solution"]["status"], "cancelled", "{view}");
    let (at_cancel, last) = (
        asked["generation"].as_u64().unwrap(),
        view["generation"].as_u64().unwrap(),
    );
    assert!(
        last <= at_cancel + 1,
        "stopped within one generation: {at_cancel} then {last}"
    );
    server.stop().await;
}

/// A job on a grasp the exact solver proves infeasible ends at once, `done`, with the
/// proof: the reference is solved before the first generation (issue 11), where it once
/// ran to its 100,000-generation cap. (The soak once found such a job, cancelled while
/// running, ending `done`; the runner now tells a cancel from the answer's status, and
/// such a job no longer runs long enough to be cancelled.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_on_an_infeasible_grasp_ends_at_once_with_the_proof() {
    let server = TestServer::start().await;
    let problem = grasp_force::scenario::infeasible(0, 8, Default::default());
    let solver =
        json!({"method": "ep", "encoding": "normal", "seed": 3, "max_generations": 100_000});
    let id = server
        .create_job(&json!({"problem": problem, "solver": solver}))
        .await;
    let view = server
        .wait_for_state(&id, &["done", "cancelled", "failed"])
        .await;
    assert_eq!(view["state"], "done", "{view}");
    assert_eq!(view["solution"]["status"], "infeasible", "{view}");
    assert!(view["solution"]["closest"].is_object(), "{view}");
    assert_eq!(view["solution"]["generations"], 0, "{view}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_parked_online_job_finishes_after_its_idle_timeout() {
    let config = grasp_force::server::Config {
        online_idle_timeout: Duration::from_millis(300),
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    let id = server
        .create_job(&json!({"problem": example("paper-ex2-iso"), "online": true}))
        .await;
    let mut stream = server.watch(&id, "").await;
    let events = stream.collect_all().await;
    let done = events.last().unwrap();
    assert_eq!(done.event, "done");
    assert_eq!(done.data["state"], "done");
    assert_eq!(done.data["solution"]["status"], "converged");
    assert!(
        events
            .iter()
            .any(|event| event.event == "converged" || event.event == "snapshot")
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streams_past_the_per_job_limit_get_503() {
    let config = grasp_force::server::Config {
        streams_per_job: 1,
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    let id = server
        .create_job(&json!({"problem": example("paper-ex1-iso"), "online": true}))
        .await;
    let mut first = server.watch(&id, "").await;
    assert_eq!(first.next().await.unwrap().event, "snapshot");
    let refused = server.get(&format!("/v1/jobs/{id}/events")).await;
    assert_eq!(refused.status(), 503);
    assert_eq!(refused.headers()["retry-after"], "1");
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["type"], "urn:grasp-force:problem:too-many-streams");
    drop(first);
    server
        .wait_for_metric(
            "grasp_force_open_streams",
            |value| value <= 0.0,
            "the place is given back",
        )
        .await;
    let mut again = server.watch(&id, "").await;
    assert_eq!(again.next().await.unwrap().event, "snapshot");
    drop(again);
    let _ = server.delete(&format!("/v1/jobs/{id}")).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_workers_and_queue_full_new_work_gets_503_with_retry_after() {
    let config = grasp_force::server::Config {
        workers: 1,
        queue: 1,
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    let body = json!({"problem": large_problem(48), "online": true});
    let responses =
        futures::future::join_all((0..12).map(|_| server.post_json("/v1/jobs", &body))).await;
    let mut accepted = Vec::new();
    let mut refused = 0;
    for response in responses {
        match response.status().as_u16() {
            201 => {
                let job: Value = response.json().await.unwrap();
                accepted.push(job["id"].as_str().unwrap().to_owned());
            }
            503 => {
                assert_eq!(response.headers()["retry-after"], "1");
                assert_eq!(
                    response.headers()["content-type"],
                    "application/problem+json"
                );
                let problem: Value = response.json().await.unwrap();
                assert_eq!(problem["type"], "urn:grasp-force:problem:overloaded");
                refused += 1;
            }
            status => panic!("unexpected status {status}"),
        }
    }
    assert!(
        accepted.len() >= 2,
        "a worker and a queue place: {accepted:?}"
    );
    assert!(refused >= 1, "past both, work is refused at once");
    assert!(
        server
            .metric("grasp_force_rejected_total{reason=\"overloaded\"}")
            .await
            >= 1.0
    );
    for id in &accepted {
        let _ = server.delete(&format!("/v1/jobs/{id}")).await;
    }
    for id in &accepted {
        server.wait_for_state(id, &["cancelled", "done"]).await;
    }
    server.stop().await;
}

struct BadInput {
    method: &'static str,
    path: String,
    content_type: Option<&'static str>,
    body: String,
    status: u16,
    slug: &'static str,
    field: Option<&'static str>,
}

fn bad(
    method: &'static str,
    path: &str,
    body: Value,
    status: u16,
    slug: &'static str,
    field: Option<&'static str>,
) -> BadInput {
    BadInput {
        method,
        path: path.to_owned(),
        content_type: Some("application/json"),
        body: body.to_string(),
        status,
        slug,
        field,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_bad_input_gets_its_problem_json() {
    let mut config = test_config();
    config.limits.max_contacts = 4;
    config.limits.max_body_bytes = 64 * 1024;
    config.limits.max_population = 100;
    let server = TestServer::with_config(config).await;
    let finished = server
        .create_job(&request("paper-ex1-iso", json!({"max_generations": 2})))
        .await;
    server.wait_for_state(&finished, &["done"]).await;
    let job_load = format!("/v1/jobs/{finished}/load");

    let ex1 = example("paper-ex1-iso");
    let with = |pointer: &str, value: Value| {
        let mut body = json!({"problem": ex1.clone()});
        *body.pointer_mut(pointer).unwrap() = value;
        body
    };
    let mut unknown_nested = json!({"problem": ex1.clone()});
    unknown_nested["problem"]["contacts"][0]["colour"] = json!("red");
    let mut five = json!({"problem": ex1.clone()});
    let contact = five["problem"]["contacts"][0].clone();
    five["problem"]["contacts"] = json!([
        contact.clone(),
        contact.clone(),
        contact.clone(),
        contact.clone(),
        contact
    ]);

    let mut cases = vec![
        bad(
            "POST",
            "/v1/solve",
            json!({"problem": ex1, "x": 1}),
            422,
            "invalid-request",
            Some("x"),
        ),
        bad(
            "POST",
            "/v1/solve",
            unknown_nested,
            422,
            "invalid-request",
            Some("problem.contacts[0].colour"),
        ),
        bad(
            "POST",
            "/v1/solve",
            with("/problem/contacts/0/friction", json!("high")),
            422,
            "invalid-request",
            Some("problem.contacts[0].friction"),
        ),
        bad(
            "POST",
            "/v1/solve",
            with("/problem/contacts/0/normal", json!([0.0, 0.0, 0.0])),
            422,
            "invalid-request",
            Some("problem.contacts[0].normal"),
        ),
        bad(
            "POST",
            "/v1/solve",
            with("/problem/contacts", json!([])),
            422,
            "invalid-request",
            Some("problem.contacts"),
        ),
        bad(
            "POST",
            "/v1/solve",
            five,
            422,
            "invalid-request",
            Some("problem.contacts"),
        ),
        bad(
            "POST",
            "/v1/solve",
            json!({"problem": example("paper-ex1-iso"), "solver": {"method": "ep", "population": 1000}}),
            422,
            "invalid-request",
            Some("solver.population"),
        ),
        bad(
            "POST",
            "/v1/solve",
            json!({"problem": example("paper-ex1-iso"), "solver": {"friction_model": {"pyramid": 2}}}),
            422,
            "invalid-request",
            Some("solver.friction_model.pyramid"),
        ),
        bad(
            "POST",
            "/v1/solve",
            json!({"problem": example("paper-ex1-iso"), "solver": {"method": "simplex"}}),
            422,
            "invalid-request",
            Some("solver.method"),
        ),
        bad(
            "POST",
            "/v1/jobs",
            json!({"problem": example("paper-ex1-iso"), "solver": {"method": "exact"}}),
            422,
            "invalid-request",
            Some("solver.method"),
        ),
        bad(
            "POST",
            "/v1/jobs",
            json!({"problem": example("paper-ex1-iso"), "online": "yes"}),
            422,
            "invalid-request",
            Some("online"),
        ),
        bad(
            "PUT",
            &job_load,
            json!({"force": [1.0, 2.0]}),
            422,
            "invalid-request",
            Some("force"),
        ),
        bad(
            "PUT",
            &job_load,
            json!({"force": [0.0, 0.0, -1.0]}),
            409,
            "job-finished",
            None,
        ),
        bad(
            "PUT",
            "/v1/jobs/nope/load",
            json!({"force": [0.0, 0.0, -1.0]}),
            404,
            "job-not-found",
            None,
        ),
        bad(
            "GET",
            "/v1/jobs/nope",
            Value::Null,
            404,
            "job-not-found",
            None,
        ),
        bad(
            "DELETE",
            "/v1/jobs/nope",
            Value::Null,
            404,
            "job-not-found",
            None,
        ),
        bad(
            "GET",
            "/v1/jobs/nope/events",
            Value::Null,
            404,
            "job-not-found",
            None,
        ),
        bad(
            "GET",
            &format!("/v1/jobs/{finished}/events?every=0"),
            Value::Null,
            400,
            "invalid-query",
            None,
        ),
        bad(
            "GET",
            &format!("/v1/jobs/{finished}/events?every=often"),
            Value::Null,
            400,
            "invalid-query",
            None,
        ),
        bad(
            "PUT",
            "/v1/jobs",
            Value::Null,
            405,
            "method-not-allowed",
            None,
        ),
        bad(
            "GET",
            "/v1/solve",
            Value::Null,
            405,
            "method-not-allowed",
            None,
        ),
        bad("GET", "/v2/solve", Value::Null, 404, "not-found", None),
    ];
    cases.push(BadInput {
        body: "{\"problem\": ".to_owned(),
        ..bad(
            "POST",
            "/v1/solve",
            Value::Null,
            400,
            "malformed-json",
            None,
        )
    });
    cases.push(BadInput {
        body: String::new(),
        ..bad(
            "POST",
            "/v1/solve",
            Value::Null,
            400,
            "malformed-json",
            None,
        )
    });
    cases.push(BadInput {
        content_type: None,
        ..bad(
            "POST",
            "/v1/solve",
            request("paper-ex1-iso", json!({})),
            415,
            "unsupported-media-type",
            None,
        )
    });
    cases.push(BadInput {
        content_type: Some("text/plain"),
        ..bad(
            "POST",
            "/v1/jobs",
            request("paper-ex1-iso", json!({})),
            415,
            "unsupported-media-type",
            None,
        )
    });
    cases.push(BadInput {
        body: " ".repeat(100 * 1024),
        ..bad(
            "POST",
            "/v1/solve",
            Value::Null,
            413,
            "payload-too-large",
            None,
        )
    });

    for case in cases {
        let method = reqwest::Method::from_bytes(case.method.as_bytes()).unwrap();
        let mut builder = server.client.request(method, server.url(&case.path));
        if let Some(content_type) = case.content_type {
            builder = builder.header("content-type", content_type);
        }
        let response = builder.body(case.body.clone()).send().await.unwrap();
        let what = format!(
            "{} {} {}",
            case.method,
            case.path,
            &case.body[..case.body.len().min(80)]
        );
        assert_eq!(response.status().as_u16(), case.status, "{what}");
        assert_eq!(
            response.headers()["content-type"],
            "application/problem+json",
            "{what}"
        );
        if case.status == 405 {
            assert!(response.headers().contains_key("allow"), "{what}");
        }
        let problem: Value = response.json().await.unwrap();
        assert_eq!(
            problem["type"],
            format!("urn:grasp-force:problem:{}", case.slug),
            "{what}: {problem}"
        );
        assert_eq!(problem["status"], case.status, "{what}");
        assert!(!problem["title"].as_str().unwrap().is_empty(), "{what}");
        assert!(!problem["detail"].as_str().unwrap().is_empty(), "{what}");
        match case.field {
            Some(field) => assert_eq!(problem["field"], field, "{what}: {problem}"),
            None => assert!(problem.get("field").is_none(), "{what}"),
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_disconnects_mid_stream_leaves_no_stream_behind() {
    let server = TestServer::start().await;
    let id = server
        .create_job(&json!({"problem": example("paper-ex2-iso"), "online": true}))
        .await;
    let mut streams = Vec::new();
    for _ in 0..3 {
        let mut stream = server.watch(&id, "").await;
        assert_eq!(stream.next().await.unwrap().event, "snapshot");
        streams.push(stream);
    }
    assert_eq!(server.metric("grasp_force_open_streams").await, 3.0);
    // A parked job's streams are idle: they carry keep-alive comments.
    let idle = &mut streams[0];
    tokio::time::timeout(PATIENCE, async {
        while idle.comments == 0 {
            assert!(idle.pump().await, "the stream of a parked job stays open");
        }
    })
    .await
    .expect("a keep-alive comment on an idle stream");
    drop(streams);
    server
        .wait_for_metric(
            "grasp_force_open_streams",
            |value| value <= 0.0,
            "the open-streams gauge returns to zero",
        )
        .await;
    let _ = server.delete(&format!("/v1/jobs/{id}")).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_ends_every_stream_with_a_final_event() {
    let mut server = TestServer::start().await;
    let id = server
        .create_job(&json!({"problem": example("paper-ex1-ortho"), "online": true}))
        .await;
    let mut stream = server.watch(&id, "").await;
    assert_eq!(stream.next().await.unwrap().event, "snapshot");
    server.begin_shutdown();
    let rest = stream.collect_all().await;
    let last = rest.last().expect("a final event");
    assert!(
        ["done", "shutdown"].contains(&last.event.as_str()),
        "{rest:#?}"
    );
    if last.event == "done" {
        assert_eq!(last.data["state"], "cancelled");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finished_jobs_are_forgotten_past_the_retained_count_and_time() {
    let config = grasp_force::server::Config {
        jobs_retained: 2,
        retention: Duration::from_millis(300),
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    let quick = request("paper-ex1-iso", json!({"max_generations": 2}));
    let mut ids = Vec::new();
    for _ in 0..3 {
        let id = server.create_job(&quick).await;
        server.wait_for_state(&id, &["done"]).await;
        ids.push(id);
    }
    assert_eq!(
        server.get(&format!("/v1/jobs/{}", ids[0])).await.status(),
        404,
        "past the count"
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert_eq!(
        server.get(&format!("/v1/jobs/{}", ids[2])).await.status(),
        404,
        "past the time"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_readiness_metrics_and_the_contract_are_served() {
    let server = TestServer::start().await;
    assert_eq!(server.get_json("/healthz").await["status"], "ok");
    assert_eq!(server.get_json("/readyz").await["status"], "ready");
    let spec = server.get("/v1/openapi.yaml").await;
    assert_eq!(spec.headers()["content-type"], "application/yaml");
    assert_eq!(
        spec.text().await.unwrap(),
        grasp_force::server::OPENAPI_YAML
    );
    let _ = server
        .post_json("/v1/solve", &request("paper-ex2-iso", json!({})))
        .await;
    let metrics = server.get("/metrics").await;
    assert!(
        metrics.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/plain")
    );
    let text = metrics.text().await.unwrap();
    for series in [
        "grasp_force_http_requests_total{route=\"/v1/solve\",method=\"POST\",status=\"200\"} 1",
        "grasp_force_solve_duration_seconds_count{method=\"exact\",endpoint=\"solve\"} 1",
        "grasp_force_jobs{state=\"running\"} 0",
        "grasp_force_open_streams 0",
        "grasp_force_workers 2",
    ] {
        assert!(text.contains(series), "{series} in\n{text}");
    }
    // The exact solve ran on the structured solver: its programs are counted (process
    // wide, so at least this one), and so are the solves Clarabel answered again.
    let value = |series: &str| -> f64 {
        text.lines()
            .find_map(|line| line.strip_prefix(series)?.trim().parse().ok())
            .unwrap_or_else(|| panic!("{series} in\n{text}"))
    };
    assert!(value("grasp_force_structured_programs_total{outcome=\"ran\"}") >= 1.0);
    assert!(value("grasp_force_structured_programs_total{outcome=\"delegated\"}") >= 0.0);
    assert!(value("grasp_force_exact_fallbacks_total") >= 0.0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_token_every_endpoint_but_the_health_checks_requires_it() {
    let config = grasp_force::server::Config {
        token: grasp_force::server::auth::Token::new("s3cret-token"),
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    // Health checks stay open for orchestrators.
    assert_eq!(server.get_json("/healthz").await["status"], "ok");
    assert_eq!(server.get_json("/readyz").await["status"], "ready");
    let body = request("paper-ex1-iso", json!({}));
    for (authorization, expected) in [
        (None, 401),
        (Some("Bearer wrong-token!"), 401),
        (Some("Bearer s3cret-tok"), 401),
        (Some("Basic s3cret-token"), 401),
        (Some("Bearer s3cret-token"), 200),
    ] {
        let mut call = server.client.post(server.url("/v1/solve")).json(&body);
        if let Some(value) = authorization {
            call = call.header("authorization", value);
        }
        let response = call.send().await.unwrap();
        assert_eq!(response.status().as_u16(), expected, "{authorization:?}");
        if expected == 401 {
            assert_eq!(
                response.headers()["www-authenticate"],
                "Bearer realm=\"grasp-force\""
            );
            assert_eq!(
                response.headers()["content-type"],
                "application/problem+json"
            );
            let problem: serde_json::Value = response.json().await.unwrap();
            assert_eq!(problem["type"], "urn:grasp-force:problem:unauthorized");
            assert_eq!(problem["status"], 401);
        }
    }
    for path in ["/metrics", "/v1/openapi.yaml", "/v1/jobs/nope"] {
        let response = server.get(path).await;
        assert_eq!(response.status().as_u16(), 401, "{path}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cors_answers_only_the_configured_origins() {
    // Off by default: no Access-Control header, and a preflight is just an OPTIONS the
    // route does not take.
    let server = TestServer::start().await;
    let response = server
        .client
        .get(server.url("/healthz"))
        .header("origin", "https://planner.example")
        .send()
        .await
        .unwrap();
    assert!(
        response
            .headers()
            .get("access-control-allow-origin")
            .is_none()
    );
    server.stop().await;

    let config = grasp_force::server::Config {
        cors_origins: vec!["https://planner.example".parse().unwrap()],
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    let preflight = |origin: &'static str| {
        server
            .client
            .request(reqwest::Method::OPTIONS, server.url("/v1/solve"))
            .header("origin", origin)
            .header("access-control-request-method", "POST")
            .header("access-control-request-headers", "content-type")
            .send()
    };
    let allowed = preflight("https://planner.example").await.unwrap();
    assert_eq!(
        allowed.headers()["access-control-allow-origin"],
        "https://planner.example"
    );
    let refused = preflight("https://elsewhere.example").await.unwrap();
    assert!(
        refused
            .headers()
            .get("access-control-allow-origin")
            .is_none()
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bearer_scheme_is_case_insensitive() {
    let config = grasp_force::server::Config {
        token: grasp_force::server::auth::Token::new("s3cret-token"),
        ..test_config()
    };
    let server = TestServer::with_config(config).await;
    for (authorization, expected) in [
        ("bearer s3cret-token", 200),
        ("BEARER s3cret-token", 200),
        ("BeArEr s3cret-token", 200),
        ("Bearer  s3cret-token", 200),
        ("bearer s3cret-tokeN", 401),
        ("Bearers3cret-token", 401),
        ("Basic s3cret-token", 401),
    ] {
        let response = server
            .client
            .get(server.url("/metrics"))
            .header("authorization", authorization)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status().as_u16(), expected, "{authorization:?}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_long_unknown_job_id_is_not_echoed_back() {
    let server = TestServer::start().await;
    let long_id = "a".repeat(10_000);
    for (method, path) in [
        ("GET", format!("/v1/jobs/{long_id}")),
        ("DELETE", format!("/v1/jobs/{long_id}")),
        ("GET", format!("/v1/jobs/{long_id}/events")),
    ] {
        let call = match method {
            "GET" => server.client.get(server.url(&path)),
            _ => server.client.delete(server.url(&path)),
        };
        let response = call.send().await.unwrap();
        assert_eq!(response.status(), 404, "{method} {path:.40}");
        assert_eq!(
            response.headers()["content-type"],
            "application/problem+json"
        );
        let text = response.text().await.unwrap();
        assert!(text.len() < 512, "a bounded answer, {} bytes", text.len());
        assert!(!text.contains(&long_id[..64]), "{text}");
        let problem: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(problem["type"], "urn:grasp-force:problem:job-not-found");
        assert!(problem.get("instance").is_none(), "{problem}");
    }
    // A short id, the shape the server gives, is still named.
    let problem: Value = server.get("/v1/jobs/0123abcd").await.json().await.unwrap();
    assert!(
        problem["detail"].as_str().unwrap().contains("`0123abcd`"),
        "{problem}"
    );
    server.stop().await;
}

/// A job whose solver work is stuck (the `--debug-stall-ms` hook: its blocking thread
/// sleeps through the cancel) does not publish `done` before the streams close, so its
/// watcher's stream ends with `shutdown`, whose id follows the last one sent. Stuck for
/// 10 s, well past the 1 s grace however late the shutdown follows the job's start.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_event_id_increases_through_the_shutdown_event() {
    let mut server = TestServer::with_config(grasp_force::server::Config {
        shutdown_grace: Duration::from_secs(1),
        debug_stall: Duration::from_secs(10),
        ..test_config()
    })
    .await;
    let id = server
        .create_job(&json!({"problem": example("paper-ex1-ortho"), "online": true}))
        .await;
    let mut stream = server.watch(&id, "").await;
    let mut events = vec![stream.next().await.unwrap()];
    assert_eq!(events[0].event, "snapshot");
    server.begin_shutdown();
    events.extend(stream.collect_all().await);
    let last = events.last().unwrap();
    assert_eq!(last.event, "shutdown", "{events:#?}");
    let ids: Vec<u64> = events
        .iter()
        .map(|event| event.id.expect("every event has an id"))
        .collect();
    assert!(
        ids.windows(2).all(|pair| pair[0] < pair[1]),
        "ids increase: {ids:?}"
    );
    server.stop().await;
}

/// Issue 11: a load the grasp cannot hold gets its proof in the PUT's answer, the job
/// parks under it at once (no generation spent: the PUT's exact answer is the EP's
/// reference), and the next load re-converges.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_infeasible_put_leaves_the_online_job_alive_for_the_next_load() {
    let server = TestServer::start().await;
    // Two fingers pinching along x: any force is held by squeezing, no moment about x.
    let problem = json!({
        "contacts": [
            {"position": [-1, 0, 0], "normal": [1, 0, 0], "friction": 0.5},
            {"position": [1, 0, 0], "normal": [-1, 0, 0], "friction": 0.5}],
        "load": {"force": [0, 0, -1]}});
    let id = server
        .create_job(&json!({"problem": problem, "solver": {"seed": 5}, "online": true}))
        .await;
    let parked = server.wait_for_state(&id, &["converged", "done"]).await;
    assert_eq!(parked["state"], "converged", "{parked}");

    let response = server
        .put_load(&id, &json!({"force": [0, 0, 0], "torque": [1, 0, 0]}))
        .await;
    assert_eq!(response.status(), 200);
    let accepted: Value = response.json().await.unwrap();
    assert_eq!(accepted["load_version"], 1, "{accepted}");
    assert_eq!(accepted["optimum"]["status"], "infeasible", "{accepted}");
    assert!(accepted["optimum"]["closest"].is_object(), "{accepted}");
    let generation_before = parked["generation"].as_u64().unwrap();
    let deadline = tokio::time::Instant::now() + PATIENCE;
    let after_infeasible = loop {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        if view["state"] == "converged" && view["load_version"] == 1 {
            break view;
        }
        assert!(
            view["state"] == "queued" || view["state"] == "running" || view["state"] == "converged",
            "the job stays alive: {view}"
        );
        assert!(
            tokio::time::Instant::now() < deadline,
            "the job parks: {view}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    assert_eq!(
        after_infeasible["generation"].as_u64().unwrap(),
        generation_before,
        "no generation spent on a proved-infeasible load: {after_infeasible}"
    );

    let response = server.put_load(&id, &json!({"force": [0, 0, -2]})).await;
    assert_eq!(response.status(), 200);
    let accepted: Value = response.json().await.unwrap();
    assert_eq!(accepted["load_version"], 2, "{accepted}");
    assert_eq!(accepted["optimum"]["status"], "optimal", "{accepted}");
    let optimum = accepted["optimum"]["norm"].as_f64().unwrap();
    let deadline = tokio::time::Instant::now() + PATIENCE;
    let reconverged = loop {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        if view["state"] == "converged" && view["load_version"] == 2 {
            break view;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the job re-converges: {view}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    assert_eq!(reconverged["best"]["feasible"], true, "{reconverged}");
    let norm = reconverged["best"]["norm"].as_f64().unwrap();
    assert!(
        (norm - optimum).abs() <= 1e-4 * optimum,
        "{norm} against the certified {optimum}"
    );
    server.stop().await;
}
