//! Jobs that outlive their process (`--data-dir`, issue 28), against the real binary.
//!
//! A server is killed with SIGKILL while one online job is parked (after a load taken
//! at its convergence), one runs without loads, and one runs under a load taken in the
//! middle of its run; a new server on the same directory gets every job back under its
//! id. The trajectories are compared with an uninterrupted server fed the same requests
//! at the same points (loads sent while parked take effect at the convergence
//! generation, which is the run's own): histories and answers equal to the bit (the
//! JSON of an f64 is its shortest round-trip text, so equal text is equal bits), but for
//! the wall-clock fields (`elapsed_ms`, `elapsed_us`, `created_unix_ms`, `best`). The
//! job whose load came mid-run is compared with what the killed server had shown: the
//! generation its load took effect at, its first load's history, and the events a
//! watcher reconnecting with `Last-Event-ID` gets (the same ids and data as the killed
//! server had sent after that id: no gap, no duplicate).
//!
//! Damaged stores (truncated, corrupted, foreign) refuse the start with a message; a
//! full disk answers 503 with Retry-After and loses nothing acknowledged.
// These tests need the service, built with the `server` feature only.
#![cfg(all(feature = "server", unix))]

use crate::server_support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_support::binary::{Server, ServerFlags};
use server_support::{EventStream, PATIENCE, example};

/// A fresh directory for one test's store.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("grasp-durable-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn flags(dir: &Path) -> ServerFlags {
    ServerFlags::default()
        .set("--workers", 2)
        .set("--node-id", "replica-a")
        .set("--stream-buffer", 65536)
        .set("--data-dir", dir.display())
}

fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(PATIENCE)
        .build()
        .expect("a client")
}

async fn get(client: &reqwest::Client, server: &Server, path: &str) -> (u16, Value) {
    let response = client
        .get(server.url(path))
        .send()
        .await
        .unwrap_or_else(|error| panic!("GET {path}: {error}"));
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

async fn create(client: &reqwest::Client, server: &Server, body: &Value) -> String {
    let response = client
        .post(server.url("/v1/jobs"))
        .json(body)
        .send()
        .await
        .expect("POST /v1/jobs");
    assert_eq!(response.status(), 201, "{:?}", response.text().await);
    let view: Value = response.json().await.expect("a view");
    view["id"].as_str().expect("an id").to_owned()
}

async fn put_load(client: &reqwest::Client, server: &Server, id: &str, load: &Value) -> Value {
    let response = client
        .put(server.url(&format!("/v1/jobs/{id}/load")))
        .json(load)
        .send()
        .await
        .expect("PUT load");
    assert_eq!(response.status(), 200, "{:?}", response.text().await);
    response.json().await.expect("an answer")
}

/// Polls the job until `settled` holds of its view (a condition, with a deadline).
async fn wait_for(
    client: &reqwest::Client,
    server: &Server,
    id: &str,
    what: &str,
    settled: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + PATIENCE;
    loop {
        let (status, view) = get(client, server, &format!("/v1/jobs/{id}")).await;
        if status == 200 && settled(&view) {
            return view;
        }
        assert!(Instant::now() < deadline, "job {id} never {what}: {view}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

async fn wait_ready(client: &reqwest::Client, server: &Server) {
    let deadline = Instant::now() + PATIENCE;
    loop {
        let (status, _) = get(client, server, "/readyz").await;
        if status == 200 {
            return;
        }
        assert_eq!(status, 503, "readyz says ready (200) or not yet (503)");
        let (alive, _) = get(client, server, "/healthz").await;
        assert_eq!(alive, 200, "the server is alive while it restores");
        assert!(Instant::now() < deadline, "never ready");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// `value` without its wall-clock fields.
fn timeless(value: &Value) -> Value {
    match value {
        Value::Object(map) => Value::Object(
            map.iter()
                .filter(|(key, _)| {
                    !matches!(
                        key.as_str(),
                        "elapsed_ms" | "elapsed_us" | "created_unix_ms" | "best" | "links" | "id"
                    )
                })
                .map(|(key, value)| (key.clone(), timeless(value)))
                .collect(),
        ),
        Value::Array(items) => Value::Array(items.iter().map(timeless).collect()),
        other => other.clone(),
    }
}

/// What must match between two runs of a job: its history and its answer.
async fn trajectory(client: &reqwest::Client, server: &Server, id: &str) -> (Value, Value) {
    let (_, history) = get(client, server, &format!("/v1/jobs/{id}/history")).await;
    let (_, view) = get(client, server, &format!("/v1/jobs/{id}")).await;
    (
        timeless(&history),
        timeless(&json!({
            "state": view["state"],
            "generation": view["generation"],
            "evaluations": view["evaluations"],
            "load_version": view["load_version"],
            "progress": view["progress"],
            "solution": view["solution"],
        })),
    )
}

fn parked_body() -> Value {
    json!({"problem": example("paper-ex1-iso"), "online": true})
}

/// A run of many generations (the `normal` encoding on 16 contacts converges slowly,
/// and the fitness-window stop waits long): it is mid-run when the server is killed.
fn long_body(online: bool) -> Value {
    json!({
        "problem": example("grasp-16"),
        "solver": {"encoding": "normal", "max_generations": 40000},
        "online": online,
    })
}

fn heavier() -> Value {
    json!({"force": [0.0, 0.0, -11.0]})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_and_restart_bring_every_job_back_on_the_same_trajectory() {
    let _alone = crate::alone().await;
    let dir = scratch("kill");
    let client = client();
    let mut first = Server::spawn(&flags(&dir));

    // Parked: converged, a load taken at its convergence, converged again.
    let parked = create(&client, &first, &parked_body()).await;
    wait_for(&client, &first, &parked, "parked", |view| {
        view["state"] == "converged"
    })
    .await;
    put_load(
        &client,
        &first,
        &parked,
        &json!({"force": [0.0, 0.0, -5.5], "point": [0.5, 0.5, 0.5]}),
    )
    .await;
    wait_for(&client, &first, &parked, "parked again", |view| {
        view["state"] == "converged" && view["load_version"] == 1
    })
    .await;

    // Mid-run, no load.
    let running = create(&client, &first, &long_body(false)).await;
    // Mid-run, a load taken in the middle of the run (at a generation of its own).
    let loaded = create(&client, &first, &long_body(true)).await;
    wait_for(&client, &first, &loaded, "running", |view| {
        view["generation"].as_u64() >= Some(300)
    })
    .await;
    put_load(&client, &first, &loaded, &heavier()).await;
    let mut watcher = EventStream::from_response(
        client
            .get(first.url(&format!("/v1/jobs/{loaded}/events")))
            .send()
            .await
            .expect("watch"),
    );
    // Read past the load, then keep the next events the killed server sends.
    let mut seen_load = false;
    let mut after: Vec<(u64, String, Value)> = Vec::new();
    let mut resume_from = 0;
    while after.len() < 40 {
        let event = watcher.next().await.expect("an event before the kill");
        // The load, as an event, or already taken when the stream opened.
        if event.event == "load"
            || (event.event == "snapshot" && event.data["load_version"].as_u64() >= Some(1))
        {
            seen_load = true;
        }
        let Some(id) = event.id else { continue };
        if seen_load && resume_from == 0 && event.event == "progress" {
            resume_from = id;
        } else if resume_from != 0 {
            after.push((id, event.event.clone(), timeless(&event.data)));
        }
    }
    let before_kill = get(&client, &first, &format!("/v1/jobs/{loaded}/history"))
        .await
        .1;
    let running_view = get(&client, &first, &format!("/v1/jobs/{running}")).await.1;
    assert_eq!(running_view["state"], "running", "mid-run at the kill");
    first.child.kill().expect("SIGKILL");
    first.child.wait().expect("reaped");
    drop(watcher);

    let second = Server::spawn(&flags(&dir));
    wait_ready(&client, &second).await;
    // Every job back under its id; the parked one parked where it was.
    let view = get(&client, &second, &format!("/v1/jobs/{parked}")).await.1;
    assert_eq!(view["state"], "converged", "{view}");
    assert_eq!(view["load_version"], 1);

    // The watcher reconnects after the last event it had: the same events follow.
    let resumed = client
        .get(second.url(&format!("/v1/jobs/{loaded}/events")))
        .header("last-event-id", resume_from.to_string())
        .send()
        .await
        .expect("resume");
    assert_eq!(resumed.status(), 200);
    let mut resumed = EventStream::from_response(resumed);
    for (id, name, data) in &after {
        let event = resumed.next().await.expect("an event after the restart");
        assert_eq!(event.id, Some(*id), "no gap, no duplicate");
        assert_eq!(&event.event, name);
        assert_eq!(
            &timeless(&event.data),
            data,
            "event {id} as the killed server sent it"
        );
    }
    drop(resumed);

    // The run with a mid-run load took it where it did, its first load's history as
    // it was.
    // Each ends by its limit or parks converged, as the uninterrupted run does.
    for job in [&running, &loaded] {
        wait_for(&client, &second, job, "ended", |view| {
            view["state"] == "done" || view["state"] == "converged"
        })
        .await;
    }
    let after_restart = get(&client, &second, &format!("/v1/jobs/{loaded}/history"))
        .await
        .1;
    assert_eq!(
        after_restart["loads"][1]["from_generation"],
        before_kill["loads"][1]["from_generation"]
    );
    assert_eq!(
        timeless(&after_restart["loads"][0]),
        timeless(&before_kill["loads"][0])
    );
    let restarted = [
        trajectory(&client, &second, &parked).await,
        trajectory(&client, &second, &running).await,
    ];
    drop(second);
    // Once more: the finished job now comes from its stored end (CBOR), the parked one
    // from a second replay; both as they were.
    let third = Server::spawn(&flags(&dir));
    wait_ready(&client, &third).await;
    let read_back = [
        trajectory(&client, &third, &parked).await,
        trajectory(&client, &third, &running).await,
    ];
    assert_eq!(read_back, restarted, "a finished job reads back to the bit");
    drop(third);

    // The uninterrupted run of the same requests, fed at the same points.
    let fresh = scratch("kill-reference");
    let reference = Server::spawn(&flags(&fresh));
    let parked_again = create(&client, &reference, &parked_body()).await;
    wait_for(&client, &reference, &parked_again, "parked", |view| {
        view["state"] == "converged"
    })
    .await;
    put_load(
        &client,
        &reference,
        &parked_again,
        &json!({"force": [0.0, 0.0, -5.5], "point": [0.5, 0.5, 0.5]}),
    )
    .await;
    wait_for(&client, &reference, &parked_again, "parked again", |view| {
        view["state"] == "converged" && view["load_version"] == 1
    })
    .await;
    let running_again = create(&client, &reference, &long_body(false)).await;
    wait_for(&client, &reference, &running_again, "ended", |view| {
        view["state"] == "done" || view["state"] == "converged"
    })
    .await;
    let uninterrupted = [
        trajectory(&client, &reference, &parked_again).await,
        trajectory(&client, &reference, &running_again).await,
    ];
    for (name, (restarted, uninterrupted)) in ["parked", "mid-run"]
        .iter()
        .zip(restarted.iter().zip(uninterrupted.iter()))
    {
        assert_eq!(restarted.0, uninterrupted.0, "{name}: history");
        assert_eq!(restarted.1, uninterrupted.1, "{name}: answer");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&fresh);
}

/// Starts the binary on `dir` expecting it to refuse, and returns what it said.
fn refused_start(dir: &Path) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
        .args(["serve", "--addr", "127.0.0.1:0", "--node-id", "replica-a"])
        .arg("--data-dir")
        .arg(dir)
        .output()
        .expect("run grasp-force serve");
    assert!(
        !output.status.success(),
        "the server started on a bad store"
    );
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A store with a few jobs in it, its server stopped cleanly (the log checkpointed
/// into the database file).
async fn store_with_jobs(name: &str) -> PathBuf {
    let dir = scratch(name);
    let client = client();
    let mut server = Server::spawn(&flags(&dir));
    for _ in 0..3 {
        let id = create(&client, &server, &parked_body()).await;
        wait_for(&client, &server, &id, "parked", |view| {
            view["state"] == "converged"
        })
        .await;
        put_load(
            &client,
            &server,
            &id,
            &json!({"force": [0.0, 0.0, -6.0], "point": [0.5, 0.5, 0.5]}),
        )
        .await;
    }
    server.terminate();
    assert!(server.wait_exit(PATIENCE).is_some(), "stopped");
    dir
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_truncated_corrupted_or_foreign_store_refuses_the_start_and_says_why() {
    let _alone = crate::alone().await;
    let truncated = store_with_jobs("truncated").await;
    let file = truncated.join("jobs.sqlite");
    let length = std::fs::metadata(&file).expect("a store").len();
    assert!(length > 4096, "the store has pages to lose");
    let handle = std::fs::OpenOptions::new()
        .write(true)
        .open(&file)
        .expect("open");
    handle.set_len(length / 2).expect("truncate");
    drop(handle);
    let said = refused_start(&truncated);
    assert!(
        said.contains("damaged") && said.contains("jobs.sqlite"),
        "{said}"
    );
    assert_eq!(
        std::fs::metadata(&file).expect("still there").len(),
        length / 2,
        "nothing was changed"
    );

    let corrupted = store_with_jobs("corrupted").await;
    let file = corrupted.join("jobs.sqlite");
    let mut bytes = std::fs::read(&file).expect("a store");
    // Every page past the first (the schema's) overwritten with a pattern.
    for byte in bytes.iter_mut().skip(4096) {
        *byte = 0xA5;
    }
    std::fs::write(&file, &bytes).expect("corrupt");
    let said = refused_start(&corrupted);
    assert!(said.contains("damaged"), "{said}");

    let foreign = scratch("foreign");
    std::fs::create_dir_all(&foreign).expect("a directory");
    let other = rusqlite::Connection::open(foreign.join("jobs.sqlite")).expect("sqlite");
    other
        .execute_batch("CREATE TABLE inventory (item TEXT);")
        .expect("another program's table");
    drop(other);
    let said = refused_start(&foreign);
    assert!(said.contains("not a grasp-force job store"), "{said}");

    let other_replica = store_with_jobs("other-replica").await;
    let output = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
        .args(["serve", "--addr", "127.0.0.1:0", "--node-id", "replica-b"])
        .arg("--data-dir")
        .arg(&other_replica)
        .output()
        .expect("run");
    assert!(!output.status.success());
    let said = String::from_utf8_lossy(&output.stderr);
    assert!(
        said.contains("replica-a") && said.contains("replica-b"),
        "{said}"
    );
    for dir in [truncated, corrupted, foreign, other_replica] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retention_counts_across_a_restart_and_idle_time_starts_again_at_the_restore() {
    let _alone = crate::alone().await;
    let dir = scratch("clocks");
    let client = client();
    let mut server = Server::spawn(&flags(&dir).set("--online-idle-secs", 3600));
    let finished = create(
        &client,
        &server,
        &json!({"problem": example("paper-ex1-iso")}),
    )
    .await;
    wait_for(&client, &server, &finished, "done", |view| {
        view["state"] == "done"
    })
    .await;
    let parked = create(&client, &server, &parked_body()).await;
    wait_for(&client, &server, &parked, "parked", |view| {
        view["state"] == "converged"
    })
    .await;
    server.child.kill().expect("SIGKILL");
    server.child.wait().expect("reaped");

    // Kept with its retention: the finished job reads as it ended, under its id. The
    // parked job's idle time counts from its restore, under the restarted server's
    // flag (the time the server was down is not the client's idleness): it ends `done`
    // with the answer it parked with.
    let server = Server::spawn(&flags(&dir).set("--online-idle-secs", 1));
    let view = get(&client, &server, &format!("/v1/jobs/{finished}"))
        .await
        .1;
    assert_eq!(view["state"], "done");
    assert!(view["solution"]["contacts"].is_array(), "{view}");
    let view = wait_for(&client, &server, &parked, "ended idle", |view| {
        view["state"] == "done"
    })
    .await;
    assert_eq!(view["solution"]["status"], "converged", "{view}");
    drop(server);

    // A retention shorter than the time since they finished (in wall-clock time, kept
    // in the store): forgotten at the start, and deleted from the store.
    let server = Server::spawn(&flags(&dir).set("--retention-secs", 0));
    wait_ready(&client, &server).await;
    for id in [&finished, &parked] {
        let (status, _) = get(&client, &server, &format!("/v1/jobs/{id}")).await;
        assert_eq!(status, 404, "its retention had passed");
    }
    drop(server);
    let store = rusqlite::Connection::open(dir.join("jobs.sqlite")).expect("the store");
    let kept: i64 = store
        .query_row("SELECT count(*) FROM jobs", [], |row| row.get(0))
        .expect("a count");
    assert_eq!(kept, 0, "deleted from the store too");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A job's time limit counts afresh from its restore, as the README and
/// docs/operations.md say: a job killed mid-run and kept down for longer than its whole
/// time limit comes back running (it is not ended at once by the time it was away), and
/// then ends at its limit with `time_limit`. No duration is compared: the downtime is
/// the condition under test, and "still running right after the restore" holds with the
/// whole limit (2 s) as its margin.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_time_limit_counts_afresh_from_the_restore() {
    let _alone = crate::alone().await;
    let dir = scratch("time-limit");
    let client = client();
    let limit_ms = 2000;
    let mut body = long_body(false);
    body["solver"]["max_generations"] = json!(1_000_000_000u64);
    body["solver"]["time_limit_ms"] = json!(limit_ms);
    // A generation cap no run reaches within the limit (100,000 generations of this
    // run took about a second), so the limit is what ends it.
    let unbounded = || flags(&dir).set("--max-generations", 1_000_000_000u64);
    let mut server = Server::spawn(&unbounded());
    let id = create(&client, &server, &body).await;
    wait_for(&client, &server, &id, "running", |view| {
        view["generation"].as_u64() >= Some(50)
    })
    .await;
    server.child.kill().expect("SIGKILL");
    server.child.wait().expect("reaped");
    // Down for longer than the whole time limit.
    std::thread::sleep(Duration::from_millis(limit_ms + 1000));

    let server = Server::spawn(&unbounded());
    wait_ready(&client, &server).await;
    let (status, view) = get(&client, &server, &format!("/v1/jobs/{id}")).await;
    assert_eq!(status, 200, "{view}");
    assert_eq!(
        view["state"], "running",
        "the time the server was down is not counted: {view}"
    );
    let view = wait_for(&client, &server, &id, "ended at its limit", |view| {
        view["state"] == "done"
    })
    .await;
    assert_eq!(view["solution"]["status"], "time_limit", "{view}");
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small tmpfs of its own at `dir`, if this machine lets the test mount one (root,
/// as CI runs); `None` otherwise.
fn small_disk(dir: &Path, size: &str) -> Option<()> {
    std::fs::create_dir_all(dir).ok()?;
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(dir)
        .status()
        .ok()?
        .success();
    mounted.then_some(())
}

/// Unmounts the test's tmpfs when dropped, whatever the test's end.
struct Unmount(PathBuf);

impl Drop for Unmount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Fills the disk of `dir` with a file until the kernel says ENOSPC.
fn fill(dir: &Path) -> PathBuf {
    use std::io::Write;
    let path = dir.join("filler");
    let mut file = std::fs::File::create(&path).expect("a filler file");
    let chunk = vec![0u8; 4096];
    loop {
        match file.write_all(&chunk).and_then(|()| file.sync_all()) {
            Ok(()) => {}
            Err(error) if error.raw_os_error() == Some(libc::ENOSPC) => return path,
            Err(error) => panic!("filling the disk: {error}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_answers_503_with_retry_after_and_loses_nothing_acknowledged() {
    let _alone = crate::alone().await;
    let dir = scratch("full");
    if small_disk(&dir, "4m").is_none() {
        eprintln!(
            "SKIPPED a_full_disk_answers_503_with_retry_after_and_loses_nothing_acknowledged: \
             this machine does not let the test mount a tmpfs (it needs root)"
        );
        return;
    }
    let _unmount = Unmount(dir.clone());
    let store = dir.join("store");
    let client = client();
    let mut server = Server::spawn(&flags(&store).set("--max-live-jobs", 100_000));
    let parked = create(&client, &server, &parked_body()).await;
    wait_for(&client, &server, &parked, "parked", |view| {
        view["state"] == "converged"
    })
    .await;
    let filler = fill(&dir);

    // Jobs are created while the store's pages hold them; then the disk refuses.
    let mut acknowledged = vec![parked.clone()];
    let refusal = loop {
        let response = client
            .post(server.url("/v1/jobs"))
            .json(&parked_body())
            .send()
            .await
            .expect("POST /v1/jobs");
        match response.status().as_u16() {
            201 => {
                let view: Value = response.json().await.expect("a view");
                acknowledged.push(view["id"].as_str().expect("an id").to_owned());
                assert!(acknowledged.len() < 10_000, "the disk never filled");
            }
            503 => break response,
            other => panic!("POST on a full disk: {other} {:?}", response.text().await),
        }
    };
    assert!(
        refusal.headers().contains_key("retry-after"),
        "a full disk says when to retry"
    );
    let problem: Value = refusal.json().await.expect("problem+json");
    assert_eq!(
        problem["type"], "urn:grasp-force:problem:storage-full",
        "{problem}"
    );
    // A load on the full disk: refused the same way, or stored (then acknowledged).
    let response = client
        .put(server.url(&format!("/v1/jobs/{parked}/load")))
        .json(&json!({"force": [0.0, 0.0, -5.5], "point": [0.5, 0.5, 0.5]}))
        .send()
        .await
        .expect("PUT load");
    let load_acknowledged = match response.status().as_u16() {
        200 => true,
        503 => {
            let problem: Value = response.json().await.expect("problem+json");
            assert_eq!(problem["type"], "urn:grasp-force:problem:storage-full");
            false
        }
        other => panic!("PUT on a full disk: {other}"),
    };

    // Space again: the next job is taken.
    std::fs::remove_file(&filler).expect("free the disk");
    acknowledged.push(create(&client, &server, &parked_body()).await);
    server.child.kill().expect("SIGKILL");
    server.child.wait().expect("reaped");

    // Nothing acknowledged is lost.
    let server = Server::spawn(&flags(&store).set("--max-live-jobs", 100_000));
    wait_ready(&client, &server).await;
    for id in &acknowledged {
        let (status, view) = get(&client, &server, &format!("/v1/jobs/{id}")).await;
        assert_eq!(status, 200, "job {id} was acknowledged: {view}");
    }
    let view = get(&client, &server, &format!("/v1/jobs/{parked}")).await.1;
    let expected_version = u64::from(load_acknowledged);
    let view = if load_acknowledged {
        wait_for(&client, &server, &parked, "took its load", |view| {
            view["load_version"] == 1 && view["state"] == "converged"
        })
        .await
    } else {
        view
    };
    assert_eq!(view["load_version"], expected_version, "{view}");
    drop(server);
}

/// `grasp-force watch` as a child, its stderr lines collected as they come.
struct WatchChild {
    child: std::process::Child,
    lines: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl WatchChild {
    fn start(url: &str) -> WatchChild {
        use std::io::BufRead;
        let mut child = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
            .args(["watch", url])
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("start grasp-force watch");
        let stderr = child.stderr.take().expect("a piped stderr");
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let kept = lines.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
            {
                kept.lock().unwrap().push(line);
            }
        });
        WatchChild { child, lines }
    }

    async fn wait_for_line(&self, what: &str) -> String {
        let deadline = Instant::now() + PATIENCE;
        loop {
            if let Some(line) = self.lines.lock().unwrap().iter().find(|l| l.contains(what)) {
                return line.clone();
            }
            assert!(
                Instant::now() < deadline,
                "watch never said `{what}`: {:?}",
                self.lines.lock().unwrap()
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

impl Drop for WatchChild {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The binary serving on a given address (the one a watcher follows), until dropped.
struct FixedServer(std::process::Child);

impl FixedServer {
    async fn start(addr: std::net::SocketAddr, dir: &Path) -> FixedServer {
        let child = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
            .args([
                "serve",
                "--addr",
                &addr.to_string(),
                "--node-id",
                "replica-a",
            ])
            .args(["--workers", "2", "--log-format", "json"])
            .arg("--data-dir")
            .arg(dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("start grasp-force serve");
        let server = FixedServer(child);
        let client = client();
        let deadline = Instant::now() + PATIENCE;
        while client
            .get(format!("http://{addr}/readyz"))
            .send()
            .await
            .map_or(true, |response| response.status() != 200)
        {
            assert!(
                Instant::now() < deadline,
                "the restarted server never got ready"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        server
    }
}

impl Drop for FixedServer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grasp_force_watch_reconnects_through_a_restart_and_says_so() {
    let _alone = crate::alone().await;
    let dir = scratch("watch");
    let client = client();
    let mut first = Server::spawn(&flags(&dir));
    let addr = first.addr;
    let id = create(&client, &first, &parked_body()).await;
    wait_for(&client, &first, &id, "parked", |view| {
        view["state"] == "converged"
    })
    .await;
    let watch = WatchChild::start(&first.url(&format!("/v1/jobs/{id}")));
    watch.wait_for_line("(online)").await;

    // A graceful restart, as a rolling update does it: the watch is told, waits, and
    // comes back after the last event it had.
    first.terminate();
    assert!(first.wait_exit(PATIENCE).is_some(), "the server stopped");
    watch.wait_for_line("reconnecting in").await;
    let second = FixedServer::start(addr, &dir).await;
    let line = watch.wait_for_line("reconnected to").await;
    assert!(line.contains("resuming after event"), "{line}");

    let url = format!("http://{addr}/v1/jobs/{id}");
    let put = client
        .put(format!("{url}/load"))
        .json(&json!({"force": [0.0, 0.0, -5.5], "point": [0.5, 0.5, 0.5]}))
        .send()
        .await
        .expect("PUT load");
    assert_eq!(put.status(), 200);
    watch.wait_for_line("load 1 converged").await;
    let cancel = client.delete(&url).send().await.expect("DELETE");
    assert_eq!(cancel.status(), 202);
    let mut watch = watch;
    let deadline = Instant::now() + PATIENCE;
    let status = loop {
        if let Some(status) = watch.child.try_wait().expect("wait on watch") {
            break status;
        }
        assert!(Instant::now() < deadline, "watch did not end with its job");
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    assert_eq!(status.code(), Some(1), "a cancelled job: {:?}", watch.lines);
    let lines = watch.lines.lock().unwrap().clone();
    let loads = lines
        .iter()
        .filter(|line| line.contains("load 1 after generation"))
        .count();
    assert_eq!(loads, 1, "the load noted once: {lines:?}");
    drop(second);
    let _ = std::fs::remove_dir_all(&dir);
}
