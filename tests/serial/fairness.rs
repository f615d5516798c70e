//! Fair workers over real HTTP: short work (an exact solve, the exact optimum of a load
//! update, a small EP solve) is served while long work (jobs, a large EP solve) holds
//! every worker: on the slots reserved for it (the default), or, under `--fairness
//! yield`, on a worker the long work gave back between generations.
//!
//! No timing is asserted. The long work here would hold its worker for minutes (no stop
//! criterion it can meet, limits far away), far past the client's patience, and it is
//! checked to be still running after the short work was answered: so the short work did
//! not get a worker from work that ended (under `yield`, the yield counter says whose).
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use std::time::Duration;

use grasp_force::server::Fairness;
use serde_json::{Value, json};
use server_support::{TestServer, request, test_config};

/// Work that keeps evolving until stopped: the paper's own encoding with eq. 11 does not
/// meet its stop criterion on a 16-contact grasp, and its limits are minutes away.
fn endless_ep(seed: u64, population: u64) -> Value {
    let problem = grasp_force::scenario::feasible(seed, 16, Default::default());
    json!({
        "problem": problem,
        "solver": {"method": "ep", "encoding": "normal", "seed": seed,
                   "population": population, "max_population": 2 * population},
    })
}

fn config(workers: usize, fairness: Fairness) -> grasp_force::server::Config {
    let mut config = grasp_force::server::Config {
        workers,
        fairness,
        ..test_config()
    };
    config.limits.max_generations = 1_000_000_000;
    config.limits.job_time_limit = Duration::from_secs(600);
    config.limits.solve_time_limit = Duration::from_secs(600);
    config
}

async fn until_running(server: &TestServer, id: &str) {
    let deadline = tokio::time::Instant::now() + server_support::PATIENCE;
    loop {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        if view["state"] == "running" && view["generation"].as_u64() >= Some(1) {
            return;
        }
        assert!(tokio::time::Instant::now() < deadline, "never ran: {view}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn short_work_is_served_while_long_jobs_hold_every_worker() {
    let _alone = crate::alone().await;
    short_work_beside_jobs(Fairness::Reserve).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn under_yield_jobs_give_their_workers_to_short_work() {
    let _alone = crate::alone().await;
    short_work_beside_jobs(Fairness::Yield).await;
}

async fn short_work_beside_jobs(fairness: Fairness) {
    let server = TestServer::with_config(config(2, fairness)).await;
    let mut jobs = Vec::new();
    for seed in 1..=2 {
        let id = server.create_job(&endless_ep(seed, 40)).await;
        until_running(&server, &id).await;
        jobs.push(id);
    }
    assert_eq!(server.metric("grasp_force_workers_busy").await, 2.0);

    let exact = server
        .post_json(
            "/v1/solve",
            &request("paper-ex1-iso", json!({"method": "exact"})),
        )
        .await;
    assert_eq!(exact.status(), 200);
    let exact: Value = exact.json().await.unwrap();
    assert_eq!(exact["status"], "optimal");

    let small_ep = server
        .post_json(
            "/v1/solve",
            &request("paper-ex1-iso", json!({"method": "ep", "seed": 3})),
        )
        .await;
    assert_eq!(small_ep.status(), 200);
    let small_ep: Value = small_ep.json().await.unwrap();
    assert_eq!(small_ep["status"], "converged", "{small_ep}");

    let load = json!({"force": [0.0, 0.0, -3.0]});
    let accepted = server.put_load(&jobs[0], &load).await;
    assert_eq!(accepted.status(), 200);
    let accepted: Value = accepted.json().await.unwrap();
    assert_eq!(accepted["optimum"]["status"], "optimal", "{accepted}");

    // Neither job ended: the short work got workers the jobs gave back (the first one
    // surely, as both jobs held theirs; the later ones may find a worker a job has
    // given back and not yet taken again).
    for id in &jobs {
        let view = server.get_json(&format!("/v1/jobs/{id}")).await;
        assert_eq!(view["state"], "running", "{view}");
    }
    let yields = server.metric("grasp_force_worker_yields_total").await;
    if fairness == Fairness::Yield {
        assert!(yields >= 1.0, "the first short work took a yield: {yields}");
    } else {
        assert_eq!(yields, 0.0, "reserved slots: the jobs never yield");
    }
    // The job takes the new load when it has its worker back; both still stop.
    let deadline = tokio::time::Instant::now() + server_support::PATIENCE;
    loop {
        let view = server.get_json(&format!("/v1/jobs/{}", jobs[0])).await;
        if view["load_version"] == 1 {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the load is never taken: {view}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    for id in &jobs {
        assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 202);
        let view = server.wait_for_state(id, &["cancelled"]).await;
        assert!(view["generation"].as_u64() > Some(1), "{view}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_exact_solve_is_served_beside_a_large_ep_solve_that_still_answers() {
    let _alone = crate::alone().await;
    exact_beside_a_large_ep_solve(Fairness::Reserve).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn under_yield_a_large_ep_solve_gives_its_worker_and_resumes() {
    let _alone = crate::alone().await;
    exact_beside_a_large_ep_solve(Fairness::Yield).await;
}

async fn exact_beside_a_large_ep_solve(fairness: Fairness) {
    let server = TestServer::with_config(config(1, fairness)).await;
    // Large by its estimated generation cost: long work, which yields.
    let long = tokio::spawn({
        let (client, url) = (reqwest::Client::new(), server.url("/v1/solve"));
        let mut body = endless_ep(7, 200);
        body["solver"]["max_generations"] = json!(10_000);
        async move { client.post(url).json(&body).send().await }
    });
    server
        .wait_for_metric(
            "grasp_force_workers_busy",
            |busy| busy == 1.0,
            "the EP solve has the only worker",
        )
        .await;
    let exact = server
        .post_json(
            "/v1/solve",
            &request("paper-ex2-iso", json!({"method": "exact"})),
        )
        .await;
    assert_eq!(exact.status(), 200);
    assert!(!long.is_finished(), "the EP solve is still running");
    let yields = server.metric("grasp_force_worker_yields_total").await;
    assert_eq!(
        yields >= 1.0,
        fairness == Fairness::Yield,
        "{yields} yields"
    );
    // The EP solve resumes where it stopped and answers at its generation limit.
    let answered = long.await.unwrap().expect("the EP solve is answered");
    assert_eq!(answered.status(), 200);
    let solution: Value = answered.json().await.unwrap();
    assert_eq!(solution["status"], "generation_limit", "{solution}");
    assert_eq!(solution["generations"], 10_000, "{solution}");
    assert_eq!(server.metric("grasp_force_workers_busy").await, 0.0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_fairness_short_work_waits_for_a_job_to_end() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(config(1, Fairness::Off)).await;
    let id = server.create_job(&endless_ep(5, 40)).await;
    until_running(&server, &id).await;
    let solve = tokio::spawn({
        let (client, url) = (reqwest::Client::new(), server.url("/v1/solve"));
        let body = request("paper-ex1-iso", json!({"method": "exact"}));
        async move { client.post(url).json(&body).send().await }
    });
    server
        .wait_for_metric(
            "grasp_force_queued_short",
            |queued| queued == 1.0,
            "the exact solve waits",
        )
        .await;
    assert_eq!(server.delete(&format!("/v1/jobs/{id}")).await.status(), 202);
    let answered = solve.await.unwrap().expect("answered once the job ended");
    assert_eq!(answered.status(), 200);
    assert_eq!(server.metric("grasp_force_worker_yields_total").await, 0.0);
    server.stop().await;
}
