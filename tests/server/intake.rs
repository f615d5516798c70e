//! One intake (issue 25): a batch candidate comes in by the door a single solve does
//! (`grasp_force::intake`), so it obeys the same limits, is refused at the same field,
//! carries the same `limits_applied` and gets the same answer, bit for bit, for the same
//! seeded request; and an exact candidate obeys `solver.time_limit_ms`. On the attack's
//! repro bodies (copied from `../shared/repros/round3/` into `tests/repros/round3/`),
//! in-process through `server::app` with `tower::ServiceExt::oneshot`.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use grasp_force::server::{Config, app};
use serde_json::{Value, json};
use tower::ServiceExt;

fn repro(name: &str) -> Value {
    let path = format!("{}/tests/repros/round3/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("read {path}"));
    serde_json::from_str(&text).expect("a repro is JSON")
}

fn example(name: &str) -> Value {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("read {path}"));
    serde_json::from_str(&text).expect("an example is JSON")
}

/// One worker, as the attack ran the server (`--workers 1`), with `set` applied.
fn server(set: impl FnOnce(&mut Config)) -> Router {
    let mut config = Config {
        workers: 1,
        queue: 8,
        ..Config::default()
    };
    set(&mut config);
    app(config)
}

/// POSTs `body` to `path`: the status and the JSON answer.
async fn post(router: &Router, path: &str, body: &Value) -> (StatusCode, Value) {
    let request = Request::post(path)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))
        .expect("a request");
    let response = router
        .clone()
        .oneshot(request)
        .await
        .expect("the router is infallible");
    let status = response.status();
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("a body");
    let answer = serde_json::from_slice(&bytes)
        .unwrap_or_else(|_| panic!("a JSON answer: {}", String::from_utf8_lossy(&bytes)));
    (status, answer)
}

/// The one result of a one-candidate batch.
fn only_result(answer: &Value) -> &Value {
    let results = answer["results"].as_array().expect("results");
    assert_eq!(results.len(), 1, "{answer}");
    &results[0]
}

/// `--max-run-bytes 50000000 --workers 1`: the 256-contact dual run with a population of
/// 2048 (max_population 4096, about 650 MiB) is refused by `/v1/solve` at
/// `solver.max_population` (it was), and now by the batch too, as the candidate's error
/// at the same field, from the cost model before anything runs (on main it ran 4.1 s
/// and the server's RSS reached 668 MB).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_candidate_over_the_run_bytes_limit_is_refused_at_the_field_a_single_solve_names() {
    let router = server(|config| config.limits.max_run_bytes = 50_000_000);
    let (status, problem) = post(&router, "/v1/solve", &repro("solve-run-bytes.json")).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{problem}");
    let field = problem["field"].as_str().expect("the refused field");
    assert_eq!(field, "solver.max_population", "{problem}");
    assert!(
        problem["detail"].as_str().unwrap().contains("MiB per run"),
        "{problem}"
    );

    let (status, answer) = post(&router, "/v1/batch", &repro("batch-run-bytes.json")).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    let error = &only_result(&answer)["error"];
    assert_eq!(
        error["field"], field,
        "the same field as /v1/solve: {answer}"
    );
    assert_eq!(error["status"], 422, "{answer}");
    assert_eq!(error["type"], problem["type"], "{answer}");
    // The same refusal, word for word: the cost model's, not a solve's failure.
    assert_eq!(error["detail"], problem["detail"], "{answer}");
    assert_eq!(answer["summary"]["errors"], 1, "{answer}");
    assert_eq!(answer["summary"]["scored"], 0, "{answer}");
}

/// A batch candidate's grasp that alone exceeds the run bytes is named at its own path
/// (`candidates[0].contacts`), as `/v1/solve` names `problem.contacts`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_candidate_whose_grasp_drives_the_run_bytes_is_named_at_its_own_contacts() {
    let router = server(|config| config.limits.max_run_bytes = 1_000);
    let problem = example("grasp-16");
    let solver = json!({"method": "ep", "encoding": "null_space", "seed": 1});
    let (status, refused) = post(
        &router,
        "/v1/solve",
        &json!({"problem": problem, "solver": solver}),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{refused}");
    assert_eq!(refused["field"], "problem.contacts", "{refused}");
    let (status, answer) = post(
        &router,
        "/v1/batch",
        &json!({"candidates": [problem], "solver": solver}),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    assert_eq!(
        only_result(&answer)["error"]["field"],
        "candidates[0].contacts",
        "{answer}"
    );
}

/// `--max-population 64 --max-run-bytes 400000`: the seeded 16-contact null-space run
/// answers the same on `/v1/solve` and as a batch candidate, bit for bit (norm 31.916 and
/// 2.5078 on main: the batch did not size its population within the limit), with the
/// same `limits_applied`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_seeded_candidate_gets_the_single_solves_answer_bit_for_bit() {
    let router = server(|config| {
        config.limits.max_population = 64;
        config.limits.max_run_bytes = 400_000;
    });
    let single = repro("solve-population.json");
    let batch = repro("batch-population.json");
    assert_eq!(
        single["problem"], batch["candidates"][0],
        "the repros are one request"
    );
    assert_eq!(
        single["solver"], batch["solver"],
        "the repros are one request"
    );
    let (status, solution) = post(&router, "/v1/solve", &single).await;
    assert_eq!(status, StatusCode::OK, "{solution}");
    let (status, answer) = post(&router, "/v1/batch", &batch).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    let result = only_result(&answer);
    assert_same_answer(&solution, result);
    // Nothing lowered (30 generations, no time limit asked): absent on both.
    assert!(solution.get("limits_applied").is_none(), "{solution}");
    assert!(result.get("limits_applied").is_none(), "{result}");

    // Asked above `--max-generations` (lowered to the 30 the repro asks, so the run is
    // the same one): both say what was lowered, in the same words.
    let router = server(|config| {
        config.limits.max_population = 64;
        config.limits.max_run_bytes = 400_000;
        config.limits.max_generations = 30;
    });
    let mut single_lowered = single.clone();
    single_lowered["solver"]["max_generations"] = json!(1_000_000);
    let mut batch_lowered = batch.clone();
    batch_lowered["solver"]["max_generations"] = json!(1_000_000);
    let (status, lowered) = post(&router, "/v1/solve", &single_lowered).await;
    assert_eq!(status, StatusCode::OK, "{lowered}");
    let (status, answer) = post(&router, "/v1/batch", &batch_lowered).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    let lowered_result = only_result(&answer);
    let expected =
        json!([{"field": "solver.max_generations", "requested": 1_000_000, "applied": 30}]);
    assert_eq!(lowered["limits_applied"], expected, "{lowered}");
    assert_eq!(
        lowered_result["limits_applied"], expected,
        "{lowered_result}"
    );
    assert_same_answer(&lowered, lowered_result);
    assert_same_answer(&solution, lowered_result);
}

/// The answer's numbers of a Solution and a batch result are equal as floats (JSON
/// numbers written by the same serialiser from the same bits read back the same).
fn assert_same_answer(solution: &Value, result: &Value) {
    for key in ["status", "norm", "normal_norm", "feasible", "residuals"] {
        assert_eq!(
            solution[key], result[key],
            "{key}: {solution} against {result}"
        );
    }
    let forces = |answer: &Value| -> Vec<Value> {
        answer["contacts"]
            .as_array()
            .expect("the forces")
            .iter()
            .map(|contact| contact["force"].clone())
            .collect()
    };
    assert_eq!(forces(solution), forces(result), "the world forces");
}

/// An exact batch candidate obeys `solver.time_limit_ms` (50 ms asked; on main it ran
/// 150-193 ms and computed every measure): the limit stops it and its result says so,
/// either as the error naming `solver.time_limit_ms` (the solve itself was stopped) or
/// as status `time_limit` with the solve's evidence and the measures done before it,
/// `detail` naming the ones left out. The outcome is asserted, not the wall time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_exact_candidate_stops_at_its_time_limit_and_says_so() {
    let router = server(|_| {});
    let body = repro("batch-exact-time-limit.json");
    assert_eq!(body["solver"]["time_limit_ms"], 50);
    let asked = body["measures"].as_array().expect("measures").len();
    let (status, answer) = post(&router, "/v1/batch", &body).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    for result in answer["results"].as_array().expect("results") {
        // A machine fast enough to finish a candidate within its 50 ms may: then it is
        // whole (every measure, no `time_limit`). Either way the result tells the truth.
        let whole = result.get("error").is_none()
            && result["status"] != "time_limit"
            && result["measures"]
                .as_object()
                .map_or(0, serde_json::Map::len)
                == asked;
        if !whole {
            assert_stopped_by_time_limit(result, asked);
        }
    }
    // The same batch at 1 ms, a hundredth of what a candidate takes on any machine we
    // know (the solve and its measures are dozens of programs): every candidate stops.
    let mut body = body;
    body["solver"]["time_limit_ms"] = json!(1);
    let (status, answer) = post(&router, "/v1/batch", &body).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    for result in answer["results"].as_array().expect("results") {
        assert_stopped_by_time_limit(result, asked);
    }
}

fn assert_stopped_by_time_limit(result: &Value, asked: usize) {
    if let Some(error) = result.get("error") {
        assert_eq!(error["field"], "solver.time_limit_ms", "{result}");
        assert_eq!(error["status"], 422, "{result}");
        return;
    }
    assert_eq!(result["status"], "time_limit", "{result}");
    let detail = result["detail"].as_str().expect("a detail");
    assert!(detail.contains("solver.time_limit_ms"), "{result}");
    assert!(
        detail.contains("the solve itself answered"),
        "the solve's own verdict is kept: {result}"
    );
    let done = result["measures"]
        .as_object()
        .map_or(0, serde_json::Map::len);
    assert!(done < asked, "a measure was left out: {result}");
    // What was verified stands: the solve's residuals and feasibility.
    assert!(result["residuals"].is_object(), "{result}");
    assert!(result["feasible"].is_boolean(), "{result}");
}

/// An exact request that asks for more time than the server's cap gets the cap, and
/// says so, on `/v1/solve` and in a batch alike (an exact solve obeys its time limit
/// now, so lowering it is reported as an EP's is).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_exact_candidate_carries_the_limits_applied_of_a_single_exact_solve() {
    let router = server(|config| {
        config.limits.solve_time_limit = std::time::Duration::from_millis(5_000);
    });
    let problem = example("paper-ex1-iso");
    let solver = json!({"method": "exact", "time_limit_ms": 1e9, "max_generations": 1e9});
    let (status, solution) = post(
        &router,
        "/v1/solve",
        &json!({"problem": problem, "solver": solver}),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{solution}");
    // Only the wall time is the exact solver's: its generations are not reported.
    let expected =
        json!([{"field": "solver.time_limit_ms", "requested": 1_000_000_000u64, "applied": 5_000}]);
    assert_eq!(solution["limits_applied"], expected, "{solution}");
    let (status, answer) = post(
        &router,
        "/v1/batch",
        &json!({"candidates": [problem], "solver": solver, "forces": true}),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    let result = only_result(&answer);
    assert_eq!(result["limits_applied"], expected, "{result}");
    assert_eq!(result["status"], "optimal", "{result}");
    for key in ["norm", "normal_norm", "feasible", "residuals"] {
        assert_eq!(solution[key], result[key], "{key}");
    }
}

/// A bad `solver` block is still the batch's own 422 (the envelope), named as on
/// `/v1/solve`: the block is taken in once, before any candidate.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_solver_block_over_the_population_limit_fails_the_batch_as_it_fails_a_solve() {
    let router = server(|config| config.limits.max_population = 64);
    let problem = example("paper-ex1-iso");
    let solver = json!({"method": "ep", "population": 100});
    let (status, refused) = post(
        &router,
        "/v1/solve",
        &json!({"problem": problem, "solver": solver}),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{refused}");
    let (status, answer) = post(
        &router,
        "/v1/batch",
        &json!({"candidates": [problem], "solver": solver}),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{answer}");
    assert_eq!(answer["field"], refused["field"], "{answer}");
    assert_eq!(answer["field"], "solver.population", "{answer}");
}
