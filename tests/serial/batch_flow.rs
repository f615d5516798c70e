//! Batches whose checks follow the timing of their work (moved from `tests/server`, where
//! CPU-heavy tests run beside them): a batch holds its places in the capacity while
//! its client reads slowly, a client that leaves stops the work long before it could
//! have ended, and the results of quick candidates do not wait for a slow one after
//! them. Each takes [`crate::alone`] first: its margins (tens of times) are those of a
//! machine whose cores it has.

use crate::server_support;

use serde_json::{Value, json};
use server_support::{TestServer, batch, random_candidates, test_config};

/// A batch takes places in the batch capacity by its size: one larger than what is
/// left is refused with 503 and Retry-After, at once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_beyond_the_capacity_left_is_refused_with_retry_after() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        workers: 1,
        max_batch: 400,
        batch_capacity: 500,
        ..test_config()
    })
    .await;
    // Slow candidates, streamed, read slowly: the first batch holds 400 places. (Force
    // closure makes them slow: a plain exact solve of 24 contacts takes some 45 us since
    // the Newton steps on the dual came first, and 400 would be done in 20 ms.)
    let slow = random_candidates(400, 24, 1);
    let first = batch(
        &server,
        &json!({"candidates": slow, "measures": ["force_closure"]}),
        "application/x-ndjson",
    )
    .await;
    assert_eq!(first.status(), 200);
    server
        .wait_for_metric(
            "grasp_force_batch_candidates_in_flight",
            |held| held == 400.0,
            "the first batch holds its places",
        )
        .await;
    let second = batch(
        &server,
        &json!({"candidates": random_candidates(200, 4, 9)}),
        "application/json",
    )
    .await;
    assert_eq!(second.status(), 503);
    assert!(second.headers().contains_key("retry-after"));
    let problem: Value = second.json().await.expect("JSON");
    assert_eq!(problem["type"], "urn:grasp-force:problem:overloaded");
    // A smaller one fits beside it.
    let small = batch(
        &server,
        &json!({"candidates": random_candidates(50, 4, 9)}),
        "application/json",
    )
    .await;
    assert_eq!(small.status(), 200);
    // Its answer came after its workers were done: its places are back already (the
    // first batch may have finished by now too, into the socket's buffers).
    let held = server
        .metric("grasp_force_batch_candidates_in_flight")
        .await;
    assert!(
        held <= 400.0,
        "a finished batch gives its places back before it answers: {held} held"
    );
    drop(first);
    server
        .wait_for_metric(
            "grasp_force_batch_candidates_in_flight",
            |held| held == 0.0,
            "a batch whose client left gives its places back",
        )
        .await;
    server.stop().await;
}

/// A client that disconnects mid-batch stops the work: the workers go idle long before
/// the batch could have finished, and most candidates are never solved.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_leaves_stops_the_batch() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        workers: 2,
        ..test_config()
    })
    .await;
    let count = 2000;
    let candidates = random_candidates(count, 32, 3);
    let work_before = solver_work();
    // With force closure each (a dozen solves): a plain exact solve of 32 contacts takes
    // some 60 us since the Newton steps on the dual came first, so the whole batch would
    // end in about 60 ms, close to the time the client takes to see its workers busy.
    let mut response = batch(
        &server,
        &json!({"candidates": candidates, "measures": ["force_closure"]}),
        "application/x-ndjson",
    )
    .await;
    assert_eq!(response.status(), 200);
    // The first result arrives, then the client goes.
    let first = response
        .chunk()
        .await
        .expect("a chunk")
        .expect("not the end");
    let line: Value =
        serde_json::from_slice(first.split(|&b| b == b'\n').next().unwrap()).expect("a JSON line");
    assert!(line["index"].is_u64(), "{line}");
    server
        .wait_for_metric(
            "grasp_force_workers_busy",
            |busy| busy == 2.0,
            "both workers",
        )
        .await;
    drop(response);
    server
        .wait_for_metric(
            "grasp_force_workers_busy",
            |busy| busy == 0.0,
            "the workers stop when the client leaves",
        )
        .await;
    // Counts, not durations: every candidate's solve adds to the exact solver's
    // process-wide counts (a Newton solve answered or declined, or a program), read or
    // not, so the whole batch would add at least `count`. (The batch's own
    // `candidates_scored` is recorded by its closing line, which a batch left early
    // never writes.) Serial tests run alone: nothing else in this process solves.
    let work = solver_work() - work_before;
    assert!(
        work < count as u64 / 2,
        "{work} solver counts for a batch of {count} candidates whose client left"
    );
    let candidates_counted = server.metric("grasp_force_batch_candidates_total").await;
    assert_eq!(
        candidates_counted, 0.0,
        "a batch left early is not counted as answered"
    );
    server.stop().await;
}

/// A batch with a slow candidate after quick ones: every result arrives, once, and the
/// body's buffer is kept for the next batch. (That the quick ones' results do not wait
/// for the slow one is the flusher's unit test, `server::batch`'s
/// `results_do_not_wait_for_a_busy_worker`: deterministic, where arrival times measured
/// here compared two durations of a loaded machine and once failed under load.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_with_a_slow_candidate_answers_every_result() {
    let _alone = crate::alone().await;
    let server = TestServer::with_config(grasp_force::server::Config {
        workers: 1,
        ..test_config()
    })
    .await;
    // Three small grasps, then one of 256 contacts, far slower with force closure.
    let mut candidates = random_candidates(3, 4, 11);
    candidates.extend(random_candidates(1, 256, 12));
    let mut response = batch(
        &server,
        &json!({"candidates": candidates, "measures": ["force_closure"]}),
        "application/x-ndjson",
    )
    .await;
    assert_eq!(response.status(), 200);
    let mut arrived = [0usize; 4];
    let mut text = Vec::new();
    while let Some(chunk) = response.chunk().await.expect("a chunk") {
        text.extend_from_slice(&chunk);
        while let Some(end) = text.iter().position(|&byte| byte == b'\n') {
            let line: Value = serde_json::from_slice(&text[..end]).expect("a JSON line");
            text.drain(..=end);
            if let Some(index) = line["index"].as_u64() {
                assert!(line.get("error").is_none(), "{line}");
                arrived[index as usize] += 1;
            }
        }
    }
    assert_eq!(arrived, [1; 4], "each candidate's result, once");
    // The batch over, its body's buffer is kept for the next one, and shown.
    server
        .wait_for_metric(
            "grasp_force_batch_buffers_bytes",
            |bytes| bytes > 0.0,
            "the body buffer kept",
        )
        .await;
    server.stop().await;
}

/// The exact solver's work in this process so far: its Newton solves (answered or
/// declined) and its programs (run or handed on).
fn solver_work() -> u64 {
    let (counts, _) = grasp_force::exact::structured_counts();
    counts.newton_answered
        + counts.newton_declined
        + counts.programs_run
        + counts.programs_delegated
}
