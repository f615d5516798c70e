//! Over real HTTP: a job's history (in the snapshot and at `GET .../history`), resuming
//! a stream with `Last-Event-ID`, the job list, and DELETE's answer.

use crate::server_support;

use std::collections::BTreeSet;
use std::time::Duration;

use serde_json::{Value, json};
use server_support::{SseEvent, TestServer, close, example, large_problem, request, test_config};

fn points(load: &Value) -> &Vec<Value> {
    load["points"].as_array().expect("points")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_watcher_after_convergence_draws_the_whole_curve_and_reads_the_answer_from_it() {
    let server = TestServer::start().await;
    let id = server
        .create_job(&request(
            "paper-ex2-iso",
            json!({"seed": 5, "encoding": "normal", "max_generations": 3000}),
        ))
        .await;
    // Watched only once it has finished: nothing live to see.
    let mut view = server.get_json(&format!("/v1/jobs/{id}")).await;
    while !["done", "cancelled", "failed"].contains(&view["state"].as_str().unwrap()) {
        tokio::time::sleep(Duration::from_millis(20)).await;
        view = server.get_json(&format!("/v1/jobs/{id}")).await;
    }
    assert_eq!(view["state"], "done", "{view}");
    let events = server.watch(&id, "").await.collect_all().await;
    let names: Vec<&str> = events.iter().map(|event| event.event.as_str()).collect();
    assert_eq!(names, ["snapshot", "done"]);
    assert!(
        events[0].id.unwrap() < events[1].id.unwrap(),
        "ids increase"
    );
    let history = &events[0].data["history"];
    let solution = &events[1].data["solution"];
    let generations = solution["generations"].as_u64().unwrap();

    // The curve: one load version, its points by generation, the last one the last
    // generation, improvements marked and (once feasible) never rising.
    let loads = history["loads"].as_array().unwrap();
    assert_eq!(loads.len(), 1, "{history}");
    let load = &loads[0];
    assert_eq!(load["load_version"], 0);
    assert_eq!(load["generations"].as_u64().unwrap(), generations);
    assert_eq!(load["latest"]["generation"].as_u64().unwrap(), generations);
    let points = points(load);
    assert!(
        points.len() >= 2 && points.len() <= 2048,
        "{}",
        points.len()
    );
    let mut last_generation = 0;
    let mut last_feasible_norm = f64::INFINITY;
    for point in points {
        let generation = point["generation"].as_u64().unwrap();
        assert!(generation > last_generation, "generations increase");
        last_generation = generation;
        if point["improved"] == true && point["violation"].as_f64().unwrap() <= 1e-9 {
            let norm = point["best_norm"].as_f64().unwrap();
            assert!(
                norm <= last_feasible_norm,
                "{norm} after {last_feasible_norm}"
            );
            last_feasible_norm = norm;
        }
    }
    assert!(
        points[0]["improved"] == true,
        "the first generation improves"
    );
    let improvements = points
        .iter()
        .filter(|point| point["improved"] == true)
        .count();
    assert_eq!(
        improvements as u64,
        load["improvements"].as_u64().unwrap(),
        "every improvement is kept in a run this short"
    );

    // The answer, from the history alone: how the job finished, equal to `done`'s.
    let finished = &history["finished"];
    assert_eq!(finished["norm"], solution["norm"], "{history}");
    assert_eq!(finished["status"], solution["status"]);
    assert_eq!(finished["generation"].as_u64().unwrap(), generations);
    if solution["status"] == "converged" {
        assert_eq!(load["converged"]["norm"], solution["norm"]);
    }
    // The curve ends where the answer is (the final repair moves it by round-off).
    let final_norm = solution["norm"].as_f64().unwrap();
    assert!(
        close(last_feasible_norm, final_norm, 1e-3),
        "{last_feasible_norm} vs {final_norm}"
    );

    // GET .../history says the same.
    let fetched = server.get_json(&format!("/v1/jobs/{id}/history")).await;
    assert_eq!(fetched["loads"], history["loads"]);
    assert_eq!(fetched["finished"], history["finished"]);
    assert_eq!(fetched["state"], "done");
    assert_eq!(view["links"]["history"], format!("/v1/jobs/{id}/history"));
    server.stop().await;
}

/// Opens a job's stream with a `Last-Event-ID`.
async fn resume(server: &TestServer, id: &str, last: &str) -> reqwest::Response {
    server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/events")))
        .header("last-event-id", last)
        .send()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn last_event_id_resumes_without_gaps_while_the_buffer_holds_the_events() {
    let server = TestServer::start().await;
    let body = json!({"problem": example("paper-ex1-iso"), "solver": {"seed": 2}, "online": true});
    let id = server.create_job(&body).await;
    server.wait_for_state(&id, &["converged"]).await;
    let mut whole = server.watch(&id, "").await;
    let mut interrupted = server.watch(&id, "").await;
    let snapshot = whole.next().await.unwrap();
    assert_eq!(interrupted.next().await.unwrap(), snapshot);

    let load = json!({"force": [0.5, 0.2, -6.0], "point": [0.5, 0.5, 0.5]});
    assert_eq!(server.put_load(&id, &load).await.status(), 200);
    let all = whole.until("converged").await;
    // The interrupted watcher reads a few events, then its connection drops.
    let mut before: Vec<SseEvent> = Vec::new();
    for _ in 0..4 {
        before.push(interrupted.next().await.unwrap());
    }
    drop(interrupted);
    let last = before.last().unwrap().id.unwrap();
    let response = resume(&server, &id, &last.to_string()).await;
    assert_eq!(response.status(), 200);
    let mut resumed = server_support::EventStream::from_response(response);
    let after = resumed.until("converged").await;
    assert_eq!(after[0].id.unwrap(), last + 1, "no gap: {:?}", after[0]);
    assert!(after.iter().all(|event| event.event != "snapshot"));
    let mut joined = before.clone();
    joined.extend(after);
    assert_eq!(
        joined, all,
        "the resumed watcher saw what the other one did"
    );
    let ids: Vec<u64> = all.iter().map(|event| event.id.unwrap()).collect();
    assert!(
        ids.windows(2).all(|pair| pair[1] == pair[0] + 1),
        "every id, in order"
    );

    // The history marks the load change, with the PUT's certified optimum.
    let history = server.get_json(&format!("/v1/jobs/{id}/history")).await;
    let loads = history["loads"].as_array().unwrap();
    assert_eq!(loads.len(), 2);
    assert_eq!(loads[1]["load_version"], 1);
    assert_eq!(loads[1]["load"]["force"], load["force"]);
    assert_eq!(loads[1]["optimum"]["status"], "optimal");
    assert!(loads[1]["converged"]["norm"].is_number());
    // The first load's optimum is the EP's exact reference, solved before its first
    // generation (issue 12: a page opened late draws the line from it).
    assert_eq!(loads[0]["optimum"]["status"], "optimal", "{}", loads[0]);

    // A whole number is wanted, written in digits only (the spec's pattern).
    for bad in ["soon", "+5", "-1", "1e3", "12345678901234567890"] {
        let response = resume(&server, &id, bad).await;
        assert_eq!(response.status(), 422, "{bad}");
        let problem: Value = response.json().await.unwrap();
        assert_eq!(problem["field"], "Last-Event-ID", "{problem}");
    }

    // After the done event there is nothing more: 204, which stops an EventSource.
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 202);
    let ended = whole.collect_all().await;
    let done = ended.last().unwrap();
    assert_eq!(done.event, "done");
    let response = resume(&server, &id, &done.id.unwrap().to_string()).await;
    assert_eq!(response.status(), 204);
    // Just before it: the done event alone.
    let response = resume(&server, &id, &(done.id.unwrap() - 1).to_string()).await;
    let replayed = server_support::EventStream::from_response(response)
        .collect_all()
        .await;
    assert_eq!(replayed, std::slice::from_ref(done));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_last_event_id_the_buffer_no_longer_holds_starts_afresh_with_the_history() {
    let server = TestServer::with_config(grasp_force::server::Config {
        stream_buffer: 8,
        ..test_config()
    })
    .await;
    let body = json!({"problem": example("paper-ex2-iso"), "solver": {"seed": 4}, "online": true});
    let id = server.create_job(&body).await;
    let parked = server.wait_for_state(&id, &["converged"]).await;
    assert!(parked["generation"].as_u64().unwrap() > 8);
    for last in ["1", "99999999"] {
        let response = resume(&server, &id, last).await;
        assert_eq!(response.status(), 200);
        let mut stream = server_support::EventStream::from_response(response);
        let snapshot = stream.next().await.unwrap();
        assert_eq!(snapshot.event, "snapshot", "Last-Event-ID {last}");
        assert_eq!(snapshot.data["state"], "converged");
        let loads = snapshot.data["history"]["loads"].as_array().unwrap();
        assert_eq!(
            loads[0]["latest"]["generation"], parked["generation"],
            "the history holds what the feed no longer does"
        );
    }
    server.delete(&format!("/v1/jobs/{id}")).await;
    server.stop().await;
}

async fn list(server: &TestServer, query: &str) -> Value {
    server.get_json(&format!("/v1/jobs{query}")).await
}

fn ids_of(page: &Value) -> Vec<String> {
    page["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|job| job["id"].as_str().unwrap().to_owned())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_job_list_pages_newest_first_and_filters_by_state() {
    let server = TestServer::start().await;
    let mut created = Vec::new();
    for seed in 0..5 {
        let id = server
            .create_job(&request("paper-ex1-iso", json!({"seed": seed})))
            .await;
        created.push(id);
    }
    let online = server
        .create_job(&json!({"problem": example("paper-ex1-iso"), "online": true}))
        .await;
    created.push(online.clone());
    server.wait_for_state(&online, &["converged"]).await;
    for id in &created[..5] {
        let mut view = server.get_json(&format!("/v1/jobs/{id}")).await;
        while view["state"] != "done" {
            tokio::time::sleep(Duration::from_millis(20)).await;
            view = server.get_json(&format!("/v1/jobs/{id}")).await;
        }
    }
    let newest_first: Vec<String> = created.iter().rev().cloned().collect();

    // Pages of two, following `next`.
    let mut seen = Vec::new();
    let mut page = list(&server, "?limit=2").await;
    let mut pages = 1;
    loop {
        let ids = ids_of(&page);
        assert!(ids.len() <= 2);
        seen.extend(ids);
        let Some(next) = page["links"]["next"].as_str() else {
            break;
        };
        page = server.get_json(next).await;
        pages += 1;
    }
    assert_eq!(seen, newest_first);
    assert_eq!(pages, 3);
    let first = list(&server, "").await;
    assert_eq!(
        ids_of(&first),
        newest_first,
        "the default page holds them all"
    );
    assert!(first["links"]["next"].is_null());
    let job = &first["jobs"][0];
    assert_eq!(job["state"], "converged");
    assert_eq!(job["online"], true);
    assert!(job["best_norm"].as_f64().unwrap() > 0.0, "{job}");
    assert!(job["generation"].as_u64().unwrap() > 0);
    assert_eq!(job["load_version"], 0);
    assert_eq!(job["links"]["self"], format!("/v1/jobs/{online}"));
    let created_times: Vec<u64> = first["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|job| job["created_unix_ms"].as_u64().unwrap())
        .collect();
    assert!(created_times.windows(2).all(|pair| pair[0] >= pair[1]));

    // Filters: one state, several (a comma list, or the parameter repeated).
    assert_eq!(
        ids_of(&list(&server, "?state=converged").await),
        std::slice::from_ref(&online)
    );
    assert_eq!(
        ids_of(&list(&server, "?state=done").await),
        newest_first[1..].to_vec()
    );
    assert_eq!(
        ids_of(&list(&server, "?state=done,converged").await),
        newest_first
    );
    assert_eq!(
        ids_of(&list(&server, "?state=converged&state=done&limit=3").await),
        newest_first[..3].to_vec()
    );
    assert!(ids_of(&list(&server, "?state=running").await).is_empty());
    let filtered = list(&server, "?state=done&limit=3").await;
    let next = filtered["links"]["next"].as_str().unwrap();
    assert!(next.contains("state=done"), "{next}");
    assert_eq!(
        ids_of(&server.get_json(next).await),
        newest_first[4..].to_vec()
    );

    // Bad values name their parameter.
    for (query, status, field) in [
        ("?limit=0", 422, "limit"),
        ("?limit=501", 422, "limit"),
        ("?state=sleeping", 422, "state"),
        ("?state=", 422, "state"),
        ("?state=done,", 422, "state"),
        ("?cursor=abc", 422, "cursor"),
    ] {
        let response = server.get(&format!("/v1/jobs{query}")).await;
        assert_eq!(response.status(), status, "{query}");
        let problem: Value = response.json().await.unwrap();
        assert_eq!(problem["field"], field, "{query}: {problem}");
    }
    let response = server.get("/v1/jobs?limit=many").await;
    assert_eq!(response.status(), 400);
    assert_eq!(
        response.headers()["content-type"],
        "application/problem+json"
    );
    let problem: Value = response.json().await.unwrap();
    assert!(
        problem["detail"].as_str().unwrap().starts_with("limit"),
        "{problem}"
    );
    server.delete(&format!("/v1/jobs/{online}")).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn delete_answers_what_happened_and_the_next_get_agrees() {
    let server = TestServer::start().await;
    // A solver that stops at once: DELETE waits for it and answers `cancelled`.
    let id = server
        .create_job(&json!({
            "problem": large_problem(24),
            "solver": {"encoding": "null_space", "time_limit_ms": 60000, "seed": 1}
        }))
        .await;
    server.wait_for_state(&id, &["running"]).await;
    let response = server.delete(&format!("/v1/jobs/{id}")).await;
    assert_eq!(response.status(), 202);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["state"], "cancelled", "{}", answer["state"]);
    let view = server.get_json(&format!("/v1/jobs/{id}")).await;
    assert_eq!(view["state"], answer["state"]);
    assert_eq!(view["solution"], answer["solution"]);
    server.stop().await;

    // A solver stuck for a while: DELETE answers `cancelling`, GET says so until it
    // has stopped, then `cancelled`. Stuck for 8 s, far longer than the DELETE takes
    // to follow the job's start however busy the machine (the other tests of this
    // binary run beside it).
    let server = TestServer::with_config(grasp_force::server::Config {
        debug_stall: Duration::from_secs(8),
        ..test_config()
    })
    .await;
    let id = server
        .create_job(&request("paper-ex1-iso", json!({"seed": 1})))
        .await;
    server.wait_for_state(&id, &["running"]).await;
    let response = server.delete(&format!("/v1/jobs/{id}")).await;
    assert_eq!(response.status(), 202);
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["state"], "cancelling");
    let mut states = BTreeSet::new();
    loop {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        let state = view["state"].as_str().unwrap().to_owned();
        states.insert(state.clone());
        if state != "cancelling" {
            assert_eq!(state, "cancelled", "{view}");
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(states.contains("cancelling"), "{states:?}");
    let listed = list(&server, "?state=cancelled").await;
    assert_eq!(ids_of(&listed), std::slice::from_ref(&id));
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 409);
    server.stop().await;
}

/// Behind a proxy each replica lists its own jobs: ids start with its node id, `node`
/// names it (another replica's is refused), and the list's links carry it so that the
/// next page is routed to the same replica.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replica_lists_its_own_jobs_under_its_node_id() {
    let node = grasp_force::server::node::NodeId::parse("replica-7").unwrap();
    let server = TestServer::with_config(grasp_force::server::Config {
        node_id: node,
        ..test_config()
    })
    .await;
    let body = json!({"problem": example("paper-ex1-iso"), "online": true});
    let mut ids = Vec::new();
    for _ in 0..3 {
        let id = server.create_job(&body).await;
        let (node, hex) = id.split_once('.').expect("{node}.{hex}");
        assert_eq!(node, "replica-7");
        assert!(
            hex.len() == 16 && hex.bytes().all(|b| b.is_ascii_hexdigit()),
            "{id}"
        );
        ids.push(id);
    }
    let page = list(&server, "?node=replica-7&limit=2").await;
    assert_eq!(ids_of(&page), vec![ids[2].clone(), ids[1].clone()]);
    let next = page["links"]["next"].as_str().unwrap();
    assert!(next.starts_with("/v1/jobs?node=replica-7&"), "{next}");
    assert_eq!(ids_of(&server.get_json(next).await), vec![ids[0].clone()]);
    let plain = list(&server, "").await;
    assert_eq!(plain["links"]["self"], "/v1/jobs?node=replica-7&limit=50");
    let response = server.get("/v1/jobs?node=replica-8").await;
    assert_eq!(response.status(), 422);
    let problem: Value = response.json().await.unwrap();
    assert_eq!(problem["field"], "node", "{problem}");
    assert!(
        problem["detail"].as_str().unwrap().contains("`replica-7`"),
        "{problem}"
    );
    // An unknown id in the new format is echoed in the 404.
    let response = server.get("/v1/jobs/replica-7.0123456789abcdef").await;
    assert_eq!(response.status(), 404);
    let problem: Value = response.json().await.unwrap();
    assert!(
        problem["detail"]
            .as_str()
            .unwrap()
            .contains("`replica-7.0123456789abcdef`"),
        "{problem}"
    );
    for id in &ids {
        server.delete(&format!("/v1/jobs/{id}")).await;
    }
    server.stop().await;
}
