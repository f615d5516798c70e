//! The service's request/response behaviour in-process, without a socket: each request
//! goes through `server::app`'s router with `tower::ServiceExt::oneshot`, as axum's
//! testing example does. Streams, connections and limits keep their real-TCP tests
//! (tests/server/service.rs, tests/serial/connections.rs).
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use grasp_force::server::{Config, app};
use serde_json::{Value, json};
use tower::ServiceExt;

fn example(name: &str) -> Value {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("read {path}"));
    serde_json::from_str(&text).expect("an example is JSON")
}

fn test_app() -> Router {
    app(Config {
        workers: 2,
        queue: 8,
        ..Config::default()
    })
}

/// The response's status, content type and body.
async fn send(router: &Router, request: Request<Body>) -> (StatusCode, String, Vec<u8>) {
    let response = router
        .clone()
        .oneshot(request)
        .await
        .expect("the router is infallible");
    let status = response.status();
    let content_type = response
        .headers()
        .get(header::CONTENT_TYPE)
        .map(|value| value.to_str().expect("ASCII").to_owned())
        .unwrap_or_default();
    let body = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("a body");
    (status, content_type, body.to_vec())
}

fn post_json(path: &str, body: &Value) -> Request<Body> {
    Request::post(path)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))
        .expect("a request")
}

fn get(path: &str) -> Request<Body> {
    Request::get(path).body(Body::empty()).expect("a request")
}

fn json_of(body: &[u8]) -> Value {
    serde_json::from_slice(body).expect("a JSON body")
}

#[tokio::test]
async fn an_exact_solve_answers_the_certified_optimum() {
    let router = test_app();
    let request = json!({"problem": example("paper-ex1-iso"), "solver": {"method": "exact"}});
    let (status, content_type, body) = send(&router, post_json("/v1/solve", &request)).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(content_type, "application/json");
    let solution = json_of(&body);
    assert_eq!(solution["status"], "optimal");
    assert_eq!(solution["feasible"], true);
    let norm = solution["norm"].as_f64().expect("a norm");
    assert!((norm - 4.351482).abs() < 1e-5, "{norm}");
}

#[tokio::test]
async fn an_invalid_field_is_a_422_problem_naming_its_path() {
    let router = test_app();
    let request = json!({"problem": example("paper-ex1-iso"), "solver": {"method": "simplex"}});
    let (status, content_type, body) = send(&router, post_json("/v1/solve", &request)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(content_type, "application/problem+json");
    let problem = json_of(&body);
    assert_eq!(problem["type"], "urn:grasp-force:problem:invalid-request");
    assert_eq!(problem["status"], 422);
    assert_eq!(problem["field"], "solver.method");
}

#[tokio::test]
async fn a_body_that_is_not_json_is_a_415_problem() {
    let router = test_app();
    let request = Request::post("/v1/solve")
        .header(header::CONTENT_TYPE, "text/plain")
        .body(Body::from(example("paper-ex1-iso").to_string()))
        .expect("a request");
    let (status, content_type, body) = send(&router, request).await;
    assert_eq!(status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_eq!(content_type, "application/problem+json");
    assert_eq!(
        json_of(&body)["type"],
        "urn:grasp-force:problem:unsupported-media-type"
    );
}

#[tokio::test]
async fn unknown_paths_and_jobs_are_404_problems() {
    let router = test_app();
    for (path, slug) in [
        ("/v2/solve", "not-found"),
        ("/v1/jobs/nope", "job-not-found"),
    ] {
        let (status, content_type, body) = send(&router, get(path)).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{path}");
        assert_eq!(content_type, "application/problem+json", "{path}");
        let problem = json_of(&body);
        assert_eq!(
            problem["type"],
            format!("urn:grasp-force:problem:{slug}"),
            "{path}"
        );
        assert_eq!(problem["status"], 404, "{path}");
    }
}

#[tokio::test]
async fn the_health_checks_answer() {
    let router = test_app();
    let (status, _, body) = send(&router, get("/healthz")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(json_of(&body), json!({"status": "ok"}));
    let (status, _, body) = send(&router, get("/readyz")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(json_of(&body), json!({"status": "ready"}));
}

/// Each app has its own registry: two in one process count only their own requests.
#[tokio::test]
async fn metrics_count_this_servers_requests_only() {
    let busy = test_app();
    let idle = test_app();
    let request = json!({"problem": example("paper-ex2-iso"), "solver": {"method": "exact"}});
    for _ in 0..2 {
        let (status, _, _) = send(&busy, post_json("/v1/solve", &request)).await;
        assert_eq!(status, StatusCode::OK);
    }
    let solves =
        "grasp_force_http_requests_total{route=\"/v1/solve\",method=\"POST\",status=\"200\"}";
    let timed = "grasp_force_solve_duration_seconds_count{method=\"exact\",endpoint=\"solve\"}";

    let (status, content_type, body) = send(&busy, get("/metrics")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(content_type, "text/plain; version=0.0.4; charset=utf-8");
    let text = String::from_utf8(body).expect("UTF-8");
    assert!(text.contains(&format!("{solves} 2\n")), "{text}");
    assert!(text.contains(&format!("{timed} 2\n")), "{text}");
    assert!(text.contains("# TYPE grasp_force_http_requests_total counter\n"));
    assert!(text.contains("grasp_force_workers 2\n"), "{text}");

    let (_, _, body) = send(&idle, get("/metrics")).await;
    let text = String::from_utf8(body).expect("UTF-8");
    assert!(!text.contains(solves), "{text}");
    assert!(!text.contains(timed), "{text}");
    assert!(text.contains("grasp_force_open_streams 0\n"), "{text}");
}

/// A value the server lowers to its limit is used lowered, and the answer says so; an
/// integral float (`1e9`, as Python's `json.dumps` sends it) is a whole number.
#[tokio::test]
async fn a_capped_generation_limit_is_reported_in_the_answer() {
    let mut config = Config {
        workers: 2,
        queue: 8,
        ..Config::default()
    };
    config.limits.max_generations = 40;
    let router = app(config);
    let solver = json!({
        "method": "ep", "objective": "normal", "max_generations": 1e9, "seed": 7.0
    });
    let request = json!({"problem": example("paper-ex2-iso"), "solver": solver});
    let (status, _, body) = send(&router, post_json("/v1/solve", &request)).await;
    assert_eq!(status, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    let solution = json_of(&body);
    assert!(
        solution["generations"].as_u64().unwrap() <= 40,
        "{solution}"
    );
    assert_eq!(
        solution["limits_applied"],
        json!([{"field": "solver.max_generations", "requested": 1_000_000_000u64, "applied": 40}])
    );
    // Under objective `normal` the optimum is the least ||r_n||, and says so.
    assert_eq!(solution["optimum"]["of"], "normal_norm");
    let optimum = solution["optimum"]["norm"].as_f64().unwrap();
    let gap = solution["optimum"]["gap"].as_f64().unwrap();
    let normal_norm = solution["normal_norm"].as_f64().unwrap();
    assert!(
        (normal_norm - optimum * (1.0 + gap)).abs() <= 1e-9 * normal_norm,
        "the gap is not of normal_norm: {solution}"
    );

    // Within the limit: nothing to report.
    let request = json!({
        "problem": example("paper-ex2-iso"),
        "solver": {"method": "ep", "max_generations": 30.0}
    });
    let (status, _, body) = send(&router, post_json("/v1/solve", &request)).await;
    assert_eq!(status, StatusCode::OK);
    let solution = json_of(&body);
    assert!(solution.get("limits_applied").is_none(), "{solution}");
    assert_eq!(solution["optimum"]["of"], "norm");

    // A job shows what was lowered from its creation.
    let request = json!({
        "problem": example("paper-ex2-iso"),
        "solver": {"max_generations": 1000, "time_limit_ms": 1e12}
    });
    let (status, _, body) = send(&router, post_json("/v1/jobs", &request)).await;
    assert_eq!(status, StatusCode::CREATED);
    let job = json_of(&body);
    let job_limit = u64::try_from(Config::default().limits.job_time_limit.as_millis()).unwrap();
    assert_eq!(
        job["limits_applied"],
        json!([
            {"field": "solver.max_generations", "requested": 1000, "applied": 40},
            {"field": "solver.time_limit_ms", "requested": 1_000_000_000_000u64, "applied": job_limit}
        ])
    );
}

/// A finished job's view shows one best norm: its last record's, its best's and its
/// answer's are the same numbers (they were not: the record's are the EP's string in
/// its own units, the best's the answer repaired and measured in world forces; for the
/// dual encoding they differed by 1e-8 relative).
#[tokio::test]
async fn a_finished_jobs_view_shows_one_best_norm() {
    let router = test_app();
    for (objective, encoding) in [
        ("normal", "null_space"),
        ("normal", "normal"),
        ("total", "dual"),
    ] {
        let request = json!({
            "problem": example("paper-ex2-iso"),
            "solver": {"objective": objective, "encoding": encoding, "max_generations": 3000}
        });
        let (status, _, body) = send(&router, post_json("/v1/jobs", &request)).await;
        assert_eq!(status, StatusCode::CREATED);
        let id = json_of(&body)["id"].as_str().unwrap().to_owned();
        let view = loop {
            let (_, _, body) = send(&router, get(&format!("/v1/jobs/{id}"))).await;
            let view = json_of(&body);
            if view["state"] == "done" {
                break view;
            }
            tokio::time::sleep(std::time::Duration::from_millis(5)).await;
        };
        let label = format!("{objective}/{encoding}: {view}");
        assert_eq!(
            view["progress"]["generation"], view["best"]["generation"],
            "{label}"
        );
        for (record, best) in [("best_norm", "norm"), ("best_normal_norm", "normal_norm")] {
            assert_eq!(view["progress"][record], view["best"][best], "{label}");
            assert_eq!(view["best"][best], view["solution"][best], "{label}");
        }
    }
}

/// Issue 11: an EP on `/v1/solve` on a grasp the exact solver proves infeasible answers
/// `infeasible` with the proof before its first generation, not after its generation cap.
#[tokio::test]
async fn an_ep_solve_on_an_infeasible_grasp_answers_infeasible_at_once() {
    let router = test_app();
    let problem = grasp_force::scenario::infeasible(3, 6, Default::default());
    let body = json!({
        "problem": problem,
        "solver": {"method": "ep", "encoding": "null_space", "max_generations": 100_000}
    });
    let (status, _, bytes) = send(&router, post_json("/v1/solve", &body)).await;
    assert_eq!(status, StatusCode::OK);
    let solution: Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(solution["status"], "infeasible", "{solution}");
    assert!(solution["closest"]["certificate"].is_object(), "{solution}");
    assert_eq!(solution["generations"], 0, "{solution}");
}
