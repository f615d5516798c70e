//! JSON's grammar at the door, as serde_json reads it into values (issue 25, round 3's
//! attack): a form feed (or a vertical tab, or a byte-order mark) between tokens, and a
//! lone surrogate escape in a key or a value, make the body not JSON: 400
//! `malformed-json` problem+json, on `/v1/batch` (whose body is scanned as it arrives)
//! as on `/v1/solve`, never a 200 or a 422 at a field named `?`. The repro bodies are
//! `tests/repros/round3/scan-*.body`, as the attack sent them.

use crate::server_support::{TestServer, example};
use serde_json::{Value, json};

fn repro(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/repros/round3/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|_| panic!("read {path}"))
}

async fn post(server: &TestServer, path: &str, body: Vec<u8>) -> reqwest::Response {
    server
        .client
        .post(server.url(path))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .expect("an answer")
}

/// The answer is 400 `malformed-json` problem+json; its detail.
async fn malformed(response: reqwest::Response, what: &str) -> String {
    assert_eq!(response.status(), 400, "{what}");
    assert_eq!(
        response.headers()["content-type"],
        "application/problem+json",
        "{what}"
    );
    let problem: Value = response.json().await.expect("a problem body");
    assert_eq!(
        problem["type"], "urn:grasp-force:problem:malformed-json",
        "{what}: {problem}"
    );
    assert!(problem.get("field").is_none(), "{what}: {problem}");
    problem["detail"].as_str().expect("a detail").to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_round_3_repros_are_malformed_json() {
    let server = TestServer::start().await;
    let form_feed = repro("scan-form-feed.body");
    assert_eq!(form_feed[0], 0x0c, "the repro starts with its form feed");
    // Without its form feed the same body is a batch the server scores.
    let scored = post(&server, "/v1/batch", form_feed[1..].to_vec()).await;
    assert_eq!(scored.status(), 200);
    let detail = malformed(post(&server, "/v1/batch", form_feed).await, "form feed").await;
    assert!(detail.contains("line 1, column 1"), "{detail}");

    let lone = repro("scan-lone-surrogate-key.body");
    assert!(lone.starts_with(br#"{"\ud800":1,"#));
    let detail = malformed(post(&server, "/v1/batch", lone.clone()).await, "lone key").await;
    assert!(
        detail.contains("UTF-16 surrogate") && detail.contains("line 1, column 3"),
        "{detail}"
    );
    // The same key on a single solve: its candidate as the problem.
    let body: Value = serde_json::from_slice(&without_the_lone_key(&lone)).expect("JSON");
    let problem = serde_json::to_string(&body["candidates"][0]).expect("JSON");
    let solve = format!(r#"{{"\ud800": 1, "problem": {problem}}}"#);
    let detail = malformed(
        post(&server, "/v1/solve", solve.into_bytes()).await,
        "solve",
    )
    .await;
    assert!(detail.contains("UTF-16 surrogate"), "{detail}");
    server.stop().await;
}

/// The lone-surrogate repro with its key renamed: JSON, to read the candidate from.
fn without_the_lone_key(lone: &[u8]) -> Vec<u8> {
    String::from_utf8(lone.to_vec())
        .expect("UTF-8")
        .replacen(r#""\ud800""#, r#""k""#, 1)
        .into_bytes()
}

/// A form feed, a vertical tab or a byte-order mark wherever the batch's own structure
/// is (around its object, its keys, its array and its elements), and a lone surrogate
/// in a key or an envelope value: each is 400, as serde_json refuses each.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_is_held_to_jsons_whitespace_and_strings() {
    let server = TestServer::start().await;
    let candidate = example("paper-ex1-iso").to_string();
    let bodies = [
        format!("{{\u{c}\"candidates\": [{candidate}]}}"),
        format!("{{\"candidates\"\u{c}: [{candidate}]}}"),
        format!("{{\"candidates\": \u{c}[{candidate}]}}"),
        format!("{{\"candidates\": [\u{c}{candidate}]}}"),
        format!("{{\"candidates\": [{candidate}\u{c}, {candidate}]}}"),
        format!("{{\"candidates\": [{candidate}]\u{c}}}"),
        format!("{{\"candidates\": [{candidate}]}}\u{c}"),
        format!("{{\"candidates\": [{candidate}]\u{b}}}"),
        format!("\u{feff}{{\"candidates\": [{candidate}]}}"),
        format!("{{\"candidates\": [{candidate}], \"rank_by\": \"\\udc00\"}}"),
        format!("{{\"candidates\": [{candidate}], \"\\ud83d\": 1}}"),
    ];
    for body in bodies {
        assert!(serde_json::from_str::<Value>(&body).is_err(), "{body:?}");
        malformed(
            post(&server, "/v1/batch", body.clone().into_bytes()).await,
            &body,
        )
        .await;
    }
    // JSON's own whitespace anywhere, and a paired surrogate in a key: scored.
    let body = format!(
        "\r\n{{ \t\"candidates\"\n:\r[ {candidate} ,\t{candidate} ] , \"\\ud83d\\ude00\": 1 }} \n"
    );
    let response = post(&server, "/v1/batch", body.into_bytes()).await;
    assert_eq!(response.status(), 422, "the paired key is not a field");
    let problem: Value = response.json().await.expect("a problem body");
    assert_eq!(problem["field"], "\u{1f600}", "{problem}");
    server.stop().await;
}

/// A lone surrogate inside a candidate's own text (a key of its contact, the string
/// where its friction's number should be) fails that candidate alone, as any candidate
/// that is not JSON does, in the API's words; in a single solve's value it is the body
/// that is not JSON.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lone_surrogate_in_a_candidate_or_a_value() {
    let server = TestServer::start().await;
    let candidate = example("paper-ex1-iso").to_string();
    let bad_key = candidate.replacen("\"friction\"", r#""\ud800friction""#, 1);
    let bad_value = candidate.replacen("\"friction\":", r#""friction":"\udbff\u0041","x":"#, 1);
    assert_ne!(bad_key, candidate);
    assert_ne!(bad_value, candidate);
    let body = format!("{{\"candidates\": [{candidate}, {bad_key}, {bad_value}]}}");
    let response = post(&server, "/v1/batch", body.into_bytes()).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.expect("JSON");
    assert!(answer["results"][0]["error"].is_null(), "{answer}");
    for index in [1, 2] {
        let error = &answer["results"][index]["error"];
        assert_eq!(error["field"], format!("candidates[{index}]"), "{answer}");
        let detail = error["detail"].as_str().expect("a detail");
        // Said inside the candidate, where its text stops being JSON.
        let words = format!(
            "candidates[{index}]: is not valid JSON: a \\u escape of half a UTF-16 surrogate \
             pair without the other half (\\ud800 to \\udbff, then \\udc00 to \\udfff) (at line 1"
        );
        assert!(
            detail.starts_with(&words) && detail.ends_with("of the candidate)"),
            "{detail}"
        );
    }

    let solve = json!({"problem": example("paper-ex1-iso"), "solver": {"method": "exact"}})
        .to_string()
        .replacen(r#""exact""#, r#""\udc00exact""#, 1);
    let detail = malformed(
        post(&server, "/v1/solve", solve.into_bytes()).await,
        "value",
    )
    .await;
    assert!(detail.contains("UTF-16 surrogate"), "{detail}");
    server.stop().await;
}
