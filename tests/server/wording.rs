//! Every error the body-taking endpoints (POST /v1/solve, POST /v1/jobs, PUT load)
//! answer for a corpus of malformed bodies speaks the API's words and names a field of
//! the body sent: `oneshot` requests on `server::app`, the corpus of
//! tests/wording_support.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::wording_support;

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use grasp_force::server::{Config, app};
use serde_json::{Value, json};
use tower::ServiceExt;
use wording_support::{assert_api_words, assert_path_in};

fn test_app() -> Router {
    app(Config {
        workers: 2,
        queue: 4096,
        max_live_jobs: 4096,
        ..Config::default()
    })
}

async fn send(router: &Router, method: &str, path: &str, body: String) -> (StatusCode, Value) {
    let request = Request::builder()
        .method(method)
        .uri(path)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body))
        .expect("a request");
    let response = router.clone().oneshot(request).await.expect("infallible");
    let status = response.status();
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("a body");
    let value = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
    (status, value)
}

/// Checks one answer: a success, a 503 (a full queue), a 409 (the job ended) or a
/// problem in the API's words naming a field of `sent` (none for a body that is not
/// JSON). Returns whether it was a validation problem.
fn check(status: StatusCode, problem: &Value, sent: Option<&Value>, context: &str) -> bool {
    assert!(
        !status.is_server_error() || status == StatusCode::SERVICE_UNAVAILABLE,
        "{context}: {status} {problem}"
    );
    if !status.is_client_error() || status == StatusCode::CONFLICT {
        return false;
    }
    let detail = problem["detail"].as_str().expect("a detail");
    assert_api_words(detail, context);
    match sent {
        Some(body) => {
            assert_eq!(
                status,
                StatusCode::UNPROCESSABLE_ENTITY,
                "{context}: {problem}"
            );
            let field = problem["field"].as_str().expect("a field");
            let message = detail.strip_prefix(&format!("{field}: ")).unwrap_or(detail);
            assert_path_in(body, field, message, context);
        }
        None => {
            assert_eq!(status, StatusCode::BAD_REQUEST, "{context}: {problem}");
            assert_eq!(problem["type"], "urn:grasp-force:problem:malformed-json");
            // The body itself: no field.
            assert!(problem.get("field").is_none(), "{context}: {problem}");
        }
    }
    true
}

async fn send_corpus(router: &Router, method: &str, path: &str, valid: &Value) -> usize {
    let mut problems = 0;
    for (change, body) in wording_support::mutations(valid) {
        let (status, problem) = send(router, method, path, body.to_string()).await;
        let context = format!("{method} {path} {change}");
        problems += usize::from(check(status, &problem, Some(&body), &context));
    }
    for body in wording_support::wrong_shapes() {
        let value: Value = serde_json::from_str(&body).expect("JSON");
        let (status, problem) = send(router, method, path, body.clone()).await;
        let context = format!("{method} {path} {body}");
        assert!(check(status, &problem, Some(&value), &context), "{context}");
        problems += 1;
    }
    for body in wording_support::malformed_bodies() {
        let (status, problem) = send(router, method, path, body.clone()).await;
        let context = format!("{method} {path} {body:?}");
        assert!(check(status, &problem, None, &context), "{context}");
        problems += 1;
    }
    problems
}

#[tokio::test]
async fn solve_errors_are_in_the_apis_words() {
    let router = test_app();
    let problems = send_corpus(
        &router,
        "POST",
        "/v1/solve",
        &wording_support::full_request("exact"),
    )
    .await;
    assert!(problems > 500, "only {problems} problems");
}

#[tokio::test]
async fn job_errors_are_in_the_apis_words() {
    let router = test_app();
    let mut valid = wording_support::full_request("ep");
    valid["online"] = json!(false);
    let problems = send_corpus(&router, "POST", "/v1/jobs", &valid).await;
    assert!(problems > 500, "only {problems} problems");
}

#[tokio::test]
async fn load_errors_are_in_the_apis_words() {
    let router = test_app();
    let mut job = wording_support::full_request("ep");
    job["online"] = json!(true);
    let (status, created) = send(&router, "POST", "/v1/jobs", job.to_string()).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let load_path = created["links"]["load"]
        .as_str()
        .expect("a load link")
        .to_owned();
    let load = wording_support::full_problem()["load"].clone();
    let problems = send_corpus(&router, "PUT", &load_path, &load).await;
    assert!(problems > 50, "only {problems} problems");
}

/// The examples the issue names, as a client sees them.
#[tokio::test]
async fn missing_fields_and_wrong_types_read_as_the_api_describes_them() {
    let router = test_app();
    let mut request = wording_support::full_request("exact");
    request["problem"]["contacts"][1]
        .as_object_mut()
        .unwrap()
        .remove("normal");
    let (status, problem) = send(&router, "POST", "/v1/solve", request.to_string()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(problem["field"], "problem.contacts[1].normal");
    assert_eq!(problem["detail"], "problem.contacts[1].normal: is required");

    let (status, problem) = send(&router, "POST", "/v1/jobs", "{}".to_owned()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(problem["field"], "problem");

    let mut request = wording_support::full_request("exact");
    request["problem"]["contacts"][0]["friction"] = json!("high");
    let (_, problem) = send(&router, "POST", "/v1/solve", request.to_string()).await;
    assert_eq!(problem["field"], "problem.contacts[0].friction");
    assert_eq!(
        problem["detail"],
        "problem.contacts[0].friction: expected mu as a number, or a pair [mu_1, mu_2]; \
         got the string \"high\""
    );

    let (status, problem) = send(
        &router,
        "POST",
        "/v1/solve",
        "{\"problem\": {\"contacts\": [".to_owned(),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(
        problem["detail"],
        "the body is not valid JSON: the body ends inside an array (at line 1, column 26)"
    );
}
