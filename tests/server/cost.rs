//! The cost model at the service's door (issue 10): defaults obey `--max-population`
//! (the null-space population sized for long strings included), a run estimated above
//! `--max-run-bytes` is refused with 422 at the field that drives it, and jobs beyond
//! `--job-memory-bytes` get 503 with Retry-After. In-process (`server::app`); nothing
//! here runs a long solve.
#![cfg(feature = "server")]

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use grasp_force::Problem;
use grasp_force::ep::{Cost, Run};
use grasp_force::model::ProblemInput;
use grasp_force::request::{SolverConfig, SolverInput};
use grasp_force::server::{Config, Limits, app};
use serde_json::{Value, json};
use tower::ServiceExt;

fn repro(name: &str) -> Value {
    let path = format!("{}/tests/repros/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect("a repro")).expect("JSON")
}

fn example(name: &str) -> Value {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect("an example")).expect("JSON")
}

async fn send(
    router: &Router,
    path: &str,
    method: &str,
    body: Option<&Value>,
) -> (StatusCode, Option<String>, Value) {
    let request = Request::builder()
        .method(method)
        .uri(path)
        .header(header::CONTENT_TYPE, "application/json")
        .body(body.map_or(Body::empty(), |body| Body::from(body.to_string())))
        .expect("a request");
    let response = router.clone().oneshot(request).await.expect("infallible");
    let status = response.status();
    let retry = response
        .headers()
        .get(header::RETRY_AFTER)
        .map(|value| value.to_str().unwrap().to_owned());
    let bytes = axum::body::to_bytes(response.into_body(), usize::MAX)
        .await
        .expect("a body");
    (
        status,
        retry,
        serde_json::from_slice(&bytes).unwrap_or(Value::Null),
    )
}

#[test]
fn the_null_space_default_population_obeys_the_servers_max_population() {
    let body = repro("pop-bypass-job.json");
    let input: ProblemInput = serde_json::from_value(body["problem"].clone()).unwrap();
    let problem = Problem::from_input_at(&input, usize::MAX, "problem").unwrap();
    let mut solver: SolverInput = serde_json::from_value(body["solver"].clone()).unwrap();
    // Posted as a job: the handler sets the method.
    solver.method = Some(grasp_force::request::Method::Ep);
    let limits = Limits {
        max_population: 64,
        ..Limits::default()
    };
    let capped = limits
        .cap_solver(&solver, std::time::Duration::from_millis(1))
        .unwrap();
    let mut config = SolverConfig::from_input(&capped, "solver").unwrap();
    let cost = limits.admit(&problem, &mut config).unwrap().expect("an EP");
    assert!(
        cost.population <= 64 && cost.max_population <= 64,
        "{cost:?}"
    );
    // The run itself sizes within the limit too (it stops at its 1 ms limit).
    let run = Run::from_config(&problem, &config).unwrap();
    assert!(run.settings().population <= 64, "{:?}", run.settings());
    assert!(run.settings().max_population <= 64, "{:?}", run.settings());
    // Without the server's limit the library sizes it as before: 2 d.
    let plain = SolverConfig::from_input(&solver, "solver").unwrap();
    let unlimited = Cost::of(&problem, plain.ep().unwrap());
    assert!(unlimited.population > 64, "{unlimited:?}");
}

#[tokio::test]
async fn a_run_above_the_byte_budget_is_a_422_naming_the_driving_field() {
    let router = app(Config {
        limits: Limits {
            // The grasp's matrices are about 10 MB (sparse torque rows); population 256
            // of 8198-number strings needs about 90 MB more.
            max_run_bytes: 40 << 20,
            ..Limits::default()
        },
        ..Config::default()
    });
    let mut body = repro("heavy-dual.json");
    body["solver"]["population"] = json!(256);
    let (status, _, problem) = send(&router, "/v1/solve", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{problem}");
    assert_eq!(problem["field"], "solver.max_population", "{problem}");
    let (status, _, problem) = send(&router, "/v1/jobs", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{problem}");
    // The grasp alone is over a budget smaller still: the problem drives it.
    let router = app(Config {
        limits: Limits {
            max_run_bytes: 8 << 20,
            ..Limits::default()
        },
        ..Config::default()
    });
    let body = repro("heavy-dual.json");
    let (status, _, problem) = send(&router, "/v1/solve", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{problem}");
    assert_eq!(problem["field"], "problem.contacts", "{problem}");
}

#[tokio::test]
async fn jobs_beyond_the_memory_budget_get_503_with_retry_after() {
    let problem_input = example("paper-ex1-iso");
    let input: ProblemInput = serde_json::from_value(problem_input.clone()).unwrap();
    let problem = Problem::from_input_at(&input, usize::MAX, "problem").unwrap();
    let solver = SolverInput {
        method: Some(grasp_force::request::Method::Ep),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&solver, "solver").unwrap();
    // A live job is counted for its run and, since issue 11, its event feed and the
    // most its history can hold.
    let one = Cost::of(&problem, config.ep().unwrap()).bytes
        + grasp_force::server::job_overhead_bytes(&Config::default());
    let router = app(Config {
        workers: 2,
        queue: 8,
        job_memory_bytes: one + one / 2,
        ..Config::default()
    });
    let body = json!({"problem": problem_input, "solver": {"method": "ep"}, "online": true});
    let (status, _, first) = send(&router, "/v1/jobs", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::CREATED, "{first}");
    let (status, retry, refused) = send(&router, "/v1/jobs", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{refused}");
    assert!(retry.is_some(), "no Retry-After");
    // Once the first has ended, it holds only its answer: room again.
    let this = first["links"]["self"].as_str().unwrap().to_owned();
    let (status, _, _) = send(&router, &this, "DELETE", None).await;
    assert_eq!(status, StatusCode::ACCEPTED);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let (_, _, view) = send(&router, &this, "GET", None).await;
        if view["state"] != "queued"
            && view["state"] != "running"
            && view["state"] != "parked"
            && view["state"] != "cancelling"
        {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the job did not end: {view}"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    let (status, _, again) = send(&router, "/v1/jobs", "POST", Some(&body)).await;
    assert_eq!(status, StatusCode::CREATED, "{again}");
    let this = again["links"]["self"].as_str().unwrap().to_owned();
    send(&router, &this, "DELETE", None).await;
}
