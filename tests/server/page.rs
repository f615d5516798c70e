//! The viewer page's server side (issue 12): the page and its files are served by the
//! binary with a strict Content-Security-Policy and without a token, every file the page
//! references exists, the shipped examples are valid problems, and a job carries what a
//! page opened from a shared link needs to draw it (its problem, its first load's
//! certified optimum). The page itself is driven in a real browser by tests/browser.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use grasp_force::server::auth::Token;
use grasp_force::server::{Config, app};
use serde_json::{Value, json};
use server_support::{TestServer, close, example, request};
use tower::ServiceExt;

fn test_app(token: Option<&str>) -> Router {
    app(Config {
        workers: 2,
        queue: 8,
        token: token.and_then(Token::new),
        ..Config::default()
    })
}

struct Answer {
    status: StatusCode,
    headers: axum::http::HeaderMap,
    body: Vec<u8>,
}

async fn get(router: &Router, path: &str, token: Option<&str>) -> Answer {
    let mut request = Request::get(path);
    if let Some(token) = token {
        request = request.header(header::AUTHORIZATION, format!("Bearer {token}"));
    }
    let response = router
        .clone()
        .oneshot(request.body(Body::empty()).expect("a request"))
        .await
        .expect("the router is infallible");
    let status = response.status();
    let headers = response.headers().clone();
    let body = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("a body")
        .to_vec();
    Answer {
        status,
        headers,
        body,
    }
}

fn header_of(answer: &Answer, name: header::HeaderName) -> &str {
    answer
        .headers
        .get(name)
        .map_or("", |value| value.to_str().expect("ASCII"))
}

#[tokio::test]
async fn the_page_is_served_at_both_addresses_with_a_strict_policy() {
    let router = test_app(None);
    let root = get(&router, "/", None).await;
    assert_eq!(root.status, StatusCode::OK);
    assert!(header_of(&root, header::CONTENT_TYPE).starts_with("text/html"));
    let policy = header_of(&root, header::CONTENT_SECURITY_POLICY);
    assert!(policy.starts_with("default-src 'self'"), "{policy}");
    assert!(!policy.contains("unsafe"), "{policy}");
    assert_eq!(header_of(&root, header::X_CONTENT_TYPE_OPTIONS), "nosniff");
    let html = String::from_utf8(root.body.clone()).expect("UTF-8");
    assert!(html.contains("<html"), "{html}");
    // No inline script or style: the policy would block them in the browser.
    assert!(!html.contains("<style"), "inline <style> in index.html");
    assert!(
        !html.contains(" style="),
        "inline style attribute in index.html"
    );
    for script in html.split("<script").skip(1) {
        let tag = &script[..script.find('>').expect("a closed tag")];
        assert!(
            tag.contains("src="),
            "an inline <script> in index.html: {tag}"
        );
    }
    let shared = get(&router, "/jobs/0123456789abcdef", None).await;
    assert_eq!(shared.status, StatusCode::OK);
    assert_eq!(shared.body, root.body, "a job's page is the same page");
}

/// Every `/assets/...` file index.html names is served, with a media type a browser
/// runs or applies (a missing or mistyped script is a blank page).
#[tokio::test]
async fn every_file_the_page_references_is_served() {
    let router = test_app(None);
    let html = String::from_utf8(get(&router, "/", None).await.body).expect("UTF-8");
    let mut referenced = 0;
    for quote in ['"', '\''] {
        let marker = format!("{quote}/assets/");
        for piece in html.split(&marker).skip(1) {
            let path = &piece[..piece.find(quote).expect("a closed attribute")];
            let asset = get(&router, &format!("/assets/{path}"), None).await;
            assert_eq!(asset.status, StatusCode::OK, "/assets/{path}");
            let media_type = header_of(&asset, header::CONTENT_TYPE);
            if path.ends_with(".js") {
                assert!(
                    media_type.starts_with("text/javascript"),
                    "{path}: {media_type}"
                );
            } else if path.ends_with(".css") {
                assert!(media_type.starts_with("text/css"), "{path}: {media_type}");
            }
            assert!(!asset.body.is_empty(), "{path}");
            referenced += 1;
        }
    }
    assert!(
        referenced >= 2,
        "index.html names its script and its styles"
    );
}

#[tokio::test]
async fn an_unknown_asset_is_a_problem_and_nothing_outside_the_page_is_served() {
    let router = test_app(None);
    for path in [
        "/assets/no-such-file.js",
        "/assets/../Cargo.toml",
        "/assets/%2e%2e/Cargo.toml",
        "/assets/",
    ] {
        let answer = get(&router, path, None).await;
        assert_eq!(answer.status, StatusCode::NOT_FOUND, "{path}");
        assert_eq!(
            header_of(&answer, header::CONTENT_TYPE),
            "application/problem+json",
            "{path}"
        );
        let problem: Value = serde_json::from_slice(&answer.body).expect("JSON");
        assert!(
            problem["type"]
                .as_str()
                .is_some_and(|kind| kind.ends_with("not-found")),
            "{path}: {problem}"
        );
    }
}

/// With `--token`, the page (which asks for the token) loads without it; the API it
/// calls does not.
#[tokio::test]
async fn with_a_token_the_page_loads_and_the_api_still_asks_for_it() {
    let router = test_app(Some("s3cret"));
    for open in ["/", "/jobs/0123456789abcdef"] {
        assert_eq!(
            get(&router, open, None).await.status,
            StatusCode::OK,
            "{open}"
        );
    }
    let refused = get(&router, "/v1/examples", None).await;
    assert_eq!(refused.status, StatusCode::UNAUTHORIZED);
    let wrong = get(&router, "/v1/examples", Some("guess")).await;
    assert_eq!(wrong.status, StatusCode::UNAUTHORIZED);
    let allowed = get(&router, "/v1/examples", Some("s3cret")).await;
    assert_eq!(allowed.status, StatusCode::OK);
    // A path that only looks like the page's is not opened by it.
    assert_eq!(
        get(&router, "/jobsx", None).await.status,
        StatusCode::UNAUTHORIZED
    );
}

/// The examples the page offers are the repository's files, each a problem the exact
/// solver answers.
#[tokio::test]
async fn the_examples_are_the_shipped_problems_and_each_solves() {
    let router = test_app(None);
    let answer = get(&router, "/v1/examples", None).await;
    assert_eq!(answer.status, StatusCode::OK);
    let list: Value = serde_json::from_slice(&answer.body).expect("JSON");
    let examples = list["examples"].as_array().expect("examples");
    assert!(examples.len() >= 5, "{list}");
    let mut names = std::collections::BTreeSet::new();
    for entry in examples {
        let name = entry["name"].as_str().expect("a name");
        assert!(names.insert(name.to_owned()), "{name} twice");
        assert!(!entry["title"].as_str().expect("a title").is_empty());
        assert_eq!(
            entry["problem"],
            example(name),
            "{name} is examples/{name}.json"
        );
        assert_eq!(
            entry["contacts"],
            entry["problem"]["contacts"]
                .as_array()
                .expect("contacts")
                .len(),
            "{name}"
        );
        let body = json!({"problem": entry["problem"], "solver": {"method": "exact"}});
        let response = router
            .clone()
            .oneshot(
                Request::post("/v1/solve")
                    .header(header::CONTENT_TYPE, "application/json")
                    .body(Body::from(body.to_string()))
                    .expect("a request"),
            )
            .await
            .expect("infallible");
        assert_eq!(response.status(), StatusCode::OK, "{name}");
    }
}

/// A page opened from a shared link knows only the job's id: the job's view carries its
/// problem (to draw the grasp) and its history the first load's certified optimum (to
/// draw the line the curve converges to), equal to an exact solve of the same problem.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_carries_its_problem_and_its_first_loads_optimum() {
    let server = TestServer::start().await;
    let problem = example("grasp-16");
    let id = server
        .create_job(&json!({
            "problem": problem,
            "solver": {"method": "ep", "encoding": "null_space", "seed": 3},
            "online": true,
        }))
        .await;
    let view = server.wait_for_state(&id, &["converged"]).await;
    assert_eq!(view["problem"], problem, "the problem as sent");
    assert_eq!(
        view["solver"]["encoding"], "null_space",
        "{}",
        view["solver"]
    );
    assert_eq!(view["solver"]["objective"], "total", "{}", view["solver"]);
    assert_eq!(view["solver"]["seed"], 3, "{}", view["solver"]);
    let exact = server
        .post_json(
            "/v1/solve",
            &request("grasp-16", json!({"method": "exact"})),
        )
        .await
        .json::<Value>()
        .await
        .expect("JSON");
    let history = server.get_json(&format!("/v1/jobs/{id}/history")).await;
    let optimum = &history["loads"][0]["optimum"];
    assert_eq!(optimum["status"], "optimal", "{optimum}");
    let (reference, certified) = (
        optimum["norm"].as_f64().expect("a norm"),
        exact["norm"].as_f64().expect("a norm"),
    );
    assert!(
        close(reference, certified, 1e-9),
        "history optimum {reference} vs exact {certified}"
    );
    // The snapshot a new watcher gets carries both too.
    let mut stream = server.watch(&id, "").await;
    let snapshot = stream.next().await.expect("a snapshot");
    assert_eq!(snapshot.event, "snapshot");
    let data = &snapshot.data;
    assert_eq!(data["problem"], problem);
    assert_eq!(data["history"]["loads"][0]["optimum"], *optimum);
    // A new load: its `load` event carries the PUT's certified optimum, so a watcher
    // marks the change with it without asking for the history.
    let accepted: Value = server
        .put_load(&id, &json!({"force": [0.0, 2.0, -12.0]}))
        .await
        .json()
        .await
        .expect("JSON");
    let events = stream.until("load").await;
    let load = &events.last().expect("a load event").data;
    assert_eq!(load["load_version"], accepted["load_version"], "{load}");
    assert_eq!(
        load["optimum"]["norm"], accepted["optimum"]["norm"],
        "{load}"
    );
    server.delete(&format!("/v1/jobs/{id}")).await;
    server.stop().await;
}
