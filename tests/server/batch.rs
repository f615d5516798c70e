//! `POST /v1/batch` (issue 13): many candidates in one call, each solved on its own
//! (one bad candidate fails alone, named by its path), answered as JSON in input order
//! or streamed as NDJSON as they finish, with the same results and ranking either way;
//! the envelope's errors are 4xx; a batch counts against the batch capacity by its
//! size; a client that leaves stops the work.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::time::Duration;

use grasp_force::scenario::{self, ScenarioOptions};
use serde_json::{Value, json};
use server_support::{TestServer, batch, example, random_candidates, test_config};

/// The NDJSON answer's lines, as JSON.
async fn ndjson(response: reqwest::Response) -> Vec<Value> {
    assert_eq!(
        response.headers()["content-type"],
        "application/x-ndjson",
        "the streamed media type"
    );
    let text = response.text().await.expect("a body");
    text.lines()
        .map(|line| serde_json::from_str(line).expect("each line is JSON"))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn json_and_ndjson_answers_agree_and_each_candidate_is_its_exact_solve() {
    let server = TestServer::start().await;
    let mut candidates = random_candidates(12, 4, 7);
    // A bad candidate among good ones, and one that is not a problem at all.
    let mut bad = example("paper-ex1-iso");
    bad["contacts"][1]["normal"] = json!([0.0, 0.0, 0.0]);
    candidates.insert(3, bad);
    candidates.insert(5, json!({"contacts": "three"}));
    // One the grasp cannot hold: feasible but unranked.
    candidates.push(
        serde_json::to_value(scenario::infeasible(11, 3, ScenarioOptions::default()))
            .expect("JSON"),
    );
    let body = json!({"candidates": candidates, "forces": true});
    let answer: Value = batch(&server, &body, "application/json")
        .await
        .json()
        .await
        .expect("JSON");
    let results = answer["results"].as_array().expect("results");
    assert_eq!(results.len(), candidates.len());
    for (index, result) in results.iter().enumerate() {
        assert_eq!(result["index"], index, "input order");
    }
    assert_eq!(
        results[3]["error"]["field"], "candidates[3].contacts[1].normal",
        "{}",
        results[3]
    );
    assert_eq!(results[3]["error"]["status"], 422);
    assert_eq!(results[5]["error"]["field"], "candidates[5].contacts");
    let infeasible = results.last().expect("a last result");
    assert_eq!(infeasible["status"], "infeasible", "{infeasible}");
    // Each scored candidate is what /v1/solve answers for it alone.
    for (index, result) in results.iter().enumerate() {
        if result.get("error").is_some() {
            continue;
        }
        let alone: Value = server
            .post_json(
                "/v1/solve",
                &json!({"problem": candidates[index], "solver": {"method": "exact"}}),
            )
            .await
            .json()
            .await
            .expect("JSON");
        assert_eq!(result["status"], alone["status"], "{index}");
        assert_eq!(result["norm"], alone["norm"], "{index}");
        assert_eq!(result["contacts"], alone["contacts"], "{index}: the forces");
        assert_eq!(result["stage"], alone["stage"], "{index}: the stage");
    }
    // The ranking: every candidate that holds the load, smallest norm first.
    let ranking: Vec<usize> = answer["ranking"]
        .as_array()
        .expect("a ranking")
        .iter()
        .map(|index| index.as_u64().expect("an index") as usize)
        .collect();
    let holding: Vec<usize> = (0..results.len())
        .filter(|&index| results[index]["feasible"] == true)
        .collect();
    assert_eq!(ranking.len(), holding.len(), "{ranking:?}");
    assert!(!ranking.contains(&3) && !ranking.contains(&(results.len() - 1)));
    for pair in ranking.windows(2) {
        let (a, b) = (&results[pair[0]]["norm"], &results[pair[1]]["norm"]);
        assert!(a.as_f64() <= b.as_f64(), "{a} before {b}");
    }
    assert_eq!(answer["summary"]["candidates"], candidates.len());
    assert_eq!(answer["summary"]["errors"], 2);

    // The same batch streamed: the same results (in any order), then the ranking.
    let lines = ndjson(batch(&server, &body, "application/x-ndjson").await).await;
    let (closing, streamed) = lines.split_last().expect("lines");
    assert_eq!(streamed.len(), candidates.len());
    let mut by_index = vec![Value::Null; candidates.len()];
    for line in streamed {
        let index = line["index"].as_u64().expect("an index") as usize;
        assert!(by_index[index].is_null(), "{index} twice");
        by_index[index] = line.clone();
    }
    assert_eq!(by_index, *results, "NDJSON and JSON results agree");
    assert_eq!(closing["ranking"], answer["ranking"]);
    assert_eq!(closing["summary"], answer["summary"]);
    // The closing line came after the workers were done: the places are back.
    assert_eq!(
        server
            .metric("grasp_force_batch_candidates_in_flight")
            .await,
        0.0,
        "a batch read to its closing line holds no places"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_envelope_is_a_problem_naming_its_field() {
    let server = TestServer::with_config(grasp_force::server::Config {
        max_batch: 5,
        ..test_config()
    })
    .await;
    let one = example("paper-ex1-iso");
    for (body, field) in [
        (json!({}), "candidates"),
        (json!({"candidates": []}), "candidates"),
        (json!({"candidates": one}), "candidates"),
        (json!({"candidates": vec![one.clone(); 6]}), "candidates"),
        (json!({"candidates": [one], "rank_by": "beauty"}), "rank_by"),
        (
            json!({"candidates": [one], "solver": {"method": "simplex"}}),
            "solver.method",
        ),
        (json!({"candidates": [one], "extra": 1}), "extra"),
        (
            json!({"candidates": [one], "measures": ["beauty"]}),
            "measures[0]",
        ),
        (
            json!({"candidates": [one], "measures": ["worst_case"]}),
            "loads",
        ),
        (
            json!({"candidates": [one], "loads": [{"force": [0, 0, -1]}]}),
            "loads",
        ),
        (
            json!({"candidates": [one], "measures": ["worst_case"], "loads": [{"force": [0, 0]}]}),
            "loads[0].force",
        ),
    ] {
        let response = batch(&server, &body, "application/json").await;
        assert_eq!(response.status(), 422, "{body}");
        let problem: Value = response.json().await.expect("JSON");
        assert_eq!(problem["field"], field, "{problem}");
        let detail = problem["detail"].as_str().expect("a detail");
        for rust in ["sequence", "struct", "variant", "Vec<"] {
            assert!(!detail.contains(rust), "serde wording in {detail}");
        }
    }
    // Bodies that are not JSON, however far they get: 400, with where they stop.
    for body in [
        format!("{{\"candidates\": [{one}, {one},, {one}]}}"),
        format!("{{\"candidates\": [{one}] \"forces\": true}}"),
        format!("{{\"candidates\": [{one}]}} trailing"),
        format!("{{\"candidates\": [{one}], \"candidates\": [{one}]}}"),
    ] {
        let response = server
            .client
            .post(server.url("/v1/batch"))
            .header("content-type", "application/json")
            .body(body.clone())
            .send()
            .await
            .expect("an answer");
        let status = response.status();
        let problem: Value = response.json().await.expect("JSON");
        assert!(status == 400 || status == 422, "{status} for {body}");
        assert!(problem["detail"].as_str().is_some(), "{problem}");
    }
    let response = server
        .client
        .post(server.url("/v1/batch"))
        .header("content-type", "application/json")
        .body("{\"candidates\": [")
        .send()
        .await
        .expect("an answer");
    assert_eq!(response.status(), 400, "not JSON");
    server.stop().await;
}

/// A body sent in small chunks is scanned as it arrives: the same answer as sent whole,
/// a candidate with a number beyond f64 or that is not JSON fails alone, and members
/// after the candidates still count.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_in_small_chunks_gives_the_answer_sent_whole() {
    let server = TestServer::start().await;
    let mut candidates: Vec<String> = random_candidates(9, 4, 21)
        .iter()
        .map(|candidate| candidate.to_string())
        .collect();
    let huge = candidates[2].replacen("\"friction\":", "\"friction\":1e400,\"x\":", 1);
    candidates[2] = huge;
    // A candidate that is not JSON fails alone too, said inside it.
    candidates[5] = "{\"contacts\": tru}".to_owned();
    // Keys after the candidates: the settings are read at the end of the body.
    let body = format!(
        "{{ \"candidates\" : [ {} ] , \"forces\": true, \"rank_by\": \"normal_norm\" }}",
        candidates.join(" , ")
    );
    let whole: Value = server
        .client
        .post(server.url("/v1/batch"))
        .header("content-type", "application/json")
        .body(body.clone())
        .send()
        .await
        .expect("an answer")
        .json()
        .await
        .expect("JSON");
    let pieces: Vec<Result<Vec<u8>, std::io::Error>> = body
        .as_bytes()
        .chunks(97)
        .map(|piece| Ok(piece.to_vec()))
        .collect();
    let chunked = server
        .client
        .post(server.url("/v1/batch"))
        .header("content-type", "application/json")
        .body(reqwest::Body::wrap_stream(futures::stream::iter(pieces)))
        .send()
        .await
        .expect("an answer");
    assert_eq!(chunked.status(), 200);
    let chunked: Value = chunked.json().await.expect("JSON");
    let without_time = |mut answer: Value| {
        answer
            .as_object_mut()
            .expect("an object")
            .remove("elapsed_ms");
        answer
    };
    let (whole, chunked) = (without_time(whole), without_time(chunked));
    assert_eq!(whole, chunked);
    let results = whole["results"].as_array().expect("results");
    assert_eq!(results.len(), 9);
    assert_eq!(
        results[2]["error"]["field"], "candidates[2].contacts[0].friction",
        "{}",
        results[2]
    );
    assert_eq!(
        results[5]["error"]["field"], "candidates[5]",
        "{}",
        results[5]
    );
    let detail = results[5]["error"]["detail"].as_str().expect("a detail");
    assert!(
        detail.contains("is not valid JSON") && detail.contains("of the candidate"),
        "{detail}"
    );
    assert!(results[0]["contacts"].is_array(), "forces: true counted");
    let ranked: Vec<f64> = whole["ranking"]
        .as_array()
        .expect("a ranking")
        .iter()
        .map(|index| {
            results[index.as_u64().expect("an index") as usize]["normal_norm"]
                .as_f64()
                .expect("a norm")
        })
        .collect();
    assert!(
        ranked.windows(2).all(|pair| pair[0] <= pair[1]),
        "ranked by normal_norm: {ranked:?}"
    );
    server.stop().await;
}

/// A batch is not held to the single-request body limit: it has its own.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_has_its_own_body_limit() {
    let server = TestServer::with_config(grasp_force::server::Config {
        limits: grasp_force::server::Limits {
            max_body_bytes: 4096,
            ..Default::default()
        },
        max_batch_bytes: 1 << 20,
        ..test_config()
    })
    .await;
    let candidates = random_candidates(40, 4, 5);
    let body = json!({"candidates": candidates});
    assert!(body.to_string().len() > 4096);
    let answer: Value = batch(&server, &body, "application/json")
        .await
        .json()
        .await
        .expect("JSON");
    assert_eq!(answer["summary"]["scored"], 40, "{}", answer["summary"]);
    // Over the batch limit: refused from its declared length, before the body (sent
    // whole, the server's early answer races the client's writing into a broken pipe).
    let mut stream = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    let head = format!(
        "POST /v1/batch HTTP/1.1\r\nhost: test\r\ncontent-type: application/json\r\n\
         content-length: {}\r\nexpect: 100-continue\r\n\r\n",
        (1 << 20) + 1
    );
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    stream.write_all(head.as_bytes()).await.unwrap();
    let mut answer = vec![0; 4096];
    let read = tokio::time::timeout(Duration::from_secs(10), stream.read(&mut answer))
        .await
        .expect("an answer in time")
        .unwrap();
    let answer = String::from_utf8_lossy(&answer[..read]);
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    server.stop().await;
}

/// The measures a batch asks for are the library's measures of each candidate
/// (`grasp_force::quality`, cross-checked against independent computations in
/// tests/core/quality.rs), and ranking by one orders the candidates by it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_measures_each_candidate_as_the_library_does_and_ranks_by_a_measure() {
    use grasp_force::budget::Budget;
    use grasp_force::quality::{self, Family, Measure};
    let server = TestServer::start().await;
    let candidates = random_candidates(6, 4, 21);
    let loads = json!([{"force": [0.0, 0.0, -5.0]}, {"force": [1.0, 0.5, -4.0]}]);
    let body = json!({
        "candidates": candidates,
        "measures": ["force_closure", "load_margin", "friction_margin", "worst_case"],
        "loads": loads,
        "rank_by": "friction_margin",
    });
    let answer: Value = batch(&server, &body, "application/json")
        .await
        .json()
        .await
        .expect("JSON");
    let parsed_loads: Vec<grasp_force::Load> = loads
        .as_array()
        .unwrap()
        .iter()
        .map(|load| grasp_force::parse::load(load.to_string().as_bytes()).expect("a load"))
        .collect();
    let mut family = Family::default();
    for (index, candidate) in candidates.iter().enumerate() {
        let problem = grasp_force::parse::problem(candidate.to_string().as_bytes()).unwrap();
        let expected = quality::score(
            &mut family,
            &problem,
            &[
                Measure::ForceClosure,
                Measure::LoadMargin,
                Measure::FrictionMargin,
                Measure::WorstCase,
            ],
            &parsed_loads,
            grasp_force::method::Objective::Total,
            grasp_force::method::FrictionModel::Cone,
            &Budget::UNLIMITED,
        )
        .expect("the measures");
        let measures = &answer["results"][index]["measures"];
        for (name, value) in [
            (
                "force_closure",
                json!(expected.force_closure.unwrap().holds),
            ),
            (
                "load_margin",
                json!(expected.load_margin.as_ref().unwrap().status),
            ),
            (
                "friction_margin",
                json!(expected.friction_margin.as_ref().unwrap().status),
            ),
            (
                "worst_case",
                json!(expected.worst_case.as_ref().unwrap().status),
            ),
        ] {
            let field = if name == "force_closure" {
                "holds"
            } else {
                "status"
            };
            assert_eq!(measures[name][field], value, "{index}: {name}: {measures}");
        }
        let (served, library) = (
            measures["friction_margin"]["value"].as_f64(),
            expected.friction_margin.unwrap().value,
        );
        match (served, library) {
            (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-6 * b.max(1e-9), "{a} vs {b}"),
            (a, b) => assert_eq!(a, b, "{index}: friction margin"),
        }
    }
    // Ranked by the friction margin, the least friction needed first.
    let ranking = answer["ranking"].as_array().expect("a ranking");
    let margins: Vec<f64> = ranking
        .iter()
        .map(|index| {
            answer["results"][index.as_u64().unwrap() as usize]["measures"]["friction_margin"]
                ["value"]
                .as_f64()
                .expect("a ranked candidate has its margin")
        })
        .collect();
    assert!(!margins.is_empty());
    assert!(
        margins.windows(2).all(|pair| pair[0] <= pair[1]),
        "{margins:?}"
    );
    server.stop().await;
}
