//! `grasp-force watch URL` against the real `grasp-force serve` binary: it follows an
//! online job through a load change until the job is cancelled, ends with a finished
//! job's code and Solution, and refuses clearly without the server's token. Its stderr
//! is a pipe here, so it writes plain lines (one a second, and its notes).
// The binary is built with the `server` feature only, and so are these tests.
#![cfg(all(feature = "server", unix))]

use crate::server_support;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use server_support::binary::{Server, ServerFlags};
use server_support::example;

/// Generous: the suite runs on a loaded two-core machine, and the online job needs a
/// few seconds to converge.
const PATIENCE: Duration = Duration::from_secs(180);

/// A `grasp-force watch` child and the lines of its stderr, as they come.
struct Watch {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Watch {
    fn start(url: &str, token: Option<&str>) -> Watch {
        let mut command = Command::new(env!("CARGO_BIN_EXE_grasp-force"));
        command
            .args(["watch", url])
            .env_remove("GRASP_FORCE_TOKEN")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if let Some(token) = token {
            command.env("GRASP_FORCE_TOKEN", token);
        }
        let mut child = command.spawn().expect("start grasp-force watch");
        let stderr = child.stderr.take().expect("a piped stderr");
        let (sender, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if sender.send(line).is_err() {
                    break;
                }
            }
        });
        Watch {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits for a stderr line that `wanted` accepts, and returns it.
    fn line(&mut self, what: &str, wanted: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + PATIENCE;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if wanted(&line) {
                        return line;
                    }
                }
                Err(_) => panic!("no line {what}; stderr so far:\n{}", self.seen.join("\n")),
            }
        }
    }

    /// A line `wanted` accepts among those seen so far, else the next one it accepts: for
    /// lines whose order between them is not fixed (a fast job converges before the
    /// live line shows a generation).
    fn seen_or_line(&mut self, what: &str, wanted: impl Fn(&str) -> bool) -> String {
        if let Some(line) = self.seen.iter().find(|line| wanted(line)) {
            return line.clone();
        }
        self.line(what, wanted)
    }

    /// Waits for the watch to exit: its status, all of its stderr, and its stdout.
    fn finish(mut self) -> (ExitStatus, String, String) {
        let deadline = Instant::now() + PATIENCE;
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("wait on watch") {
                break status;
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                panic!("watch did not exit; stderr:\n{}", self.seen.join("\n"));
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // The reader thread ends with the pipe; the channel then disconnects.
        self.seen.extend(self.lines.iter());
        let mut stdout = String::new();
        std::io::Read::read_to_string(
            &mut self.child.stdout.take().expect("a piped stdout"),
            &mut stdout,
        )
        .expect("read stdout");
        (status, self.seen.join("\n"), stdout)
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Blocking HTTP for the test's own requests (the server is a separate process).
struct Http {
    runtime: tokio::runtime::Runtime,
    client: reqwest::Client,
    token: Option<String>,
}

impl Http {
    fn new(token: Option<&str>) -> Http {
        Http {
            runtime: tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("a runtime"),
            // Between two of the test's requests the watcher may take longer than the
            // server keeps an idle connection (its header read timeout, 10 s): a pooled
            // connection idle for more than 2 s is not reused, so no request goes out on
            // one the server is closing (IncompleteMessage, seen on a loaded machine).
            client: reqwest::Client::builder()
                .timeout(PATIENCE)
                .pool_idle_timeout(Duration::from_secs(2))
                .build()
                .expect("a client"),
            token: token.map(str::to_owned),
        }
    }

    fn send(&self, request: reqwest::RequestBuilder) -> (u16, Value) {
        let request = match &self.token {
            Some(token) => request.bearer_auth(token),
            None => request,
        };
        self.runtime.block_on(async {
            let response = request.send().await.expect("the request is sent");
            let status = response.status().as_u16();
            (status, response.json().await.unwrap_or(Value::Null))
        })
    }

    fn create_job(&self, server: &Server, body: &Value) -> String {
        let (status, created) = self.send(self.client.post(server.url("/v1/jobs")).json(body));
        assert_eq!(status, 201, "{created}");
        created["id"].as_str().expect("an id").to_owned()
    }
}

/// The number after `label` in a line of words (`... optimum 5.666466 ...`).
fn number_after(line: &str, label: &str) -> f64 {
    let words: Vec<&str> = line.split_whitespace().collect();
    words
        .windows(2)
        .find(|pair| pair[0] == label)
        .and_then(|pair| pair[1].parse().ok())
        .unwrap_or_else(|| panic!("no number after `{label}` in {line:?}"))
}

/// The same to 7 significant digits, which the watcher shows.
fn same_to_7_digits(shown: f64, exact: f64) -> bool {
    format!("{shown:.6e}") == format!("{exact:.6e}")
}

#[test]
fn watch_follows_an_online_job_through_a_load_change_until_it_is_cancelled() {
    let server = Server::spawn(&ServerFlags::default().set("--workers", 2));
    let http = Http::new(None);
    let id = http.create_job(
        &server,
        &json!({
            "problem": example("grasp-16"),
            "solver": {"method": "ep", "encoding": "null_space", "seed": 1},
            "online": true,
        }),
    );
    // The viewer's page URL names the job as well as the API's does.
    let mut watch = Watch::start(&server.url(&format!("/jobs/{id}")), None);
    let opening = watch.line("opening the job", |line| line.starts_with("job "));
    assert!(
        opening.contains(&id) && opening.contains("online"),
        "{opening}"
    );
    watch.line("showing a generation", |line| line.contains("  gen "));
    watch.seen_or_line("for convergence", |line| {
        line.starts_with("load 0 converged at generation ")
    });

    let (status, update) = http.send(
        http.client
            .put(server.url(&format!("/v1/jobs/{id}/load")))
            .json(&json!({"force": [0.0, 2.0, -12.0]})),
    );
    assert_eq!(status, 200, "{update}");
    let optimum = update["optimum"]["norm"]
        .as_f64()
        .expect("the PUT's optimum");
    let marked = watch.line("marking the load change", |line| {
        line.starts_with("load 1 ")
    });
    assert!(
        same_to_7_digits(number_after(&marked, "optimum"), optimum),
        "the PUT's optimum {optimum} in {marked:?}"
    );
    // The live line measures the gap against the new optimum.
    let live = watch.line("under the new load", |line| {
        line.contains("load 1  gen ") && !line.contains("gap -")
    });
    let gap = number_after(&live, "gap");
    let best = number_after(&live, "norm");
    assert!(
        (gap - (best - optimum) / optimum).abs() <= 0.06 * gap.abs() + 1e-6,
        "gap {gap} of {best} against {optimum}: {live}"
    );

    let (status, cancelled) = http.send(http.client.delete(server.url(&format!("/v1/jobs/{id}"))));
    assert_eq!(status, 202, "{cancelled}");
    let (exit, stderr, stdout) = watch.finish();
    assert_eq!(exit.code(), Some(1), "a cancelled job: {stderr}");
    assert!(stderr.contains("job cancelled"), "{stderr}");
    let solution: Value = serde_json::from_str(&stdout).expect("the final Solution on stdout");
    assert_eq!(solution["status"], "cancelled", "{stdout}");
    assert!(!stderr.contains('\r'), "plain lines in a pipe: {stderr:?}");
}

#[test]
fn watch_ends_with_code_0_and_the_solution_when_the_job_is_done() {
    let server = Server::spawn(&ServerFlags::default().set("--token", "s3cret"));
    let http = Http::new(Some("s3cret"));
    let id = http.create_job(
        &server,
        &json!({
            "problem": example("grasp-16"),
            "solver": {"method": "ep", "encoding": "null_space", "seed": 1, "max_generations": 40},
        }),
    );
    // The token from the environment, as a script would pass it.
    let watch = Watch::start(&server.url(&format!("/v1/jobs/{id}")), Some("s3cret"));
    let (exit, stderr, stdout) = watch.finish();
    assert_eq!(exit.code(), Some(0), "{stderr}");
    let solution: Value = serde_json::from_str(&stdout).expect("the final Solution on stdout");
    assert_eq!(solution["status"], "generation_limit");
    let summary = stderr
        .lines()
        .find(|line| line.starts_with("job done: generation_limit"))
        .unwrap_or_else(|| panic!("no summary: {stderr}"));
    let norm = solution["norm"].as_f64().unwrap();
    assert!(
        same_to_7_digits(number_after(summary, "norm"), norm),
        "{summary} against {norm}"
    );
}

#[test]
fn watch_without_the_servers_token_says_that_one_is_needed() {
    let server = Server::spawn(&ServerFlags::default().set("--token", "s3cret"));
    let http = Http::new(Some("s3cret"));
    let id = http.create_job(
        &server,
        &json!({"problem": example("grasp-16"), "solver": {"method": "ep", "max_generations": 10}}),
    );
    let url = server.url(&format!("/v1/jobs/{id}"));
    for token in [None, Some("wrong")] {
        let (exit, stderr, stdout) = Watch::start(&url, token).finish();
        assert_eq!(exit.code(), Some(3), "{token:?}: {stderr}");
        assert!(stderr.contains("needs a token"), "{token:?}: {stderr}");
        assert!(stderr.contains("GRASP_FORCE_TOKEN"), "{stderr}");
        assert!(stdout.is_empty());
    }
}

#[test]
fn watch_refuses_a_url_that_names_no_job_and_reports_an_unreachable_server() {
    let (exit, stderr, _) = Watch::start("http://127.0.0.1:1/v1/solve", None).finish();
    assert_eq!(exit.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/v1/jobs/ID"), "{stderr}");

    // A port nothing listens on any more.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .expect("a free port")
        .port();
    let (exit, stderr, _) =
        Watch::start(&format!("http://127.0.0.1:{port}/v1/jobs/abc"), None).finish();
    assert_eq!(exit.code(), Some(3), "{stderr}");
    assert!(stderr.contains("cannot reach"), "{stderr}");
}

#[test]
fn watch_exits_with_code_2_on_a_url_naming_a_job_the_server_does_not_know() {
    let server = Server::spawn(&ServerFlags::default());
    // A well-formed job URL, in both forms, on a live server that never made that job.
    for path in [
        "/v1/jobs/nosuchnode.0123456789abcdef",
        "/jobs/0123456789abcdef",
    ] {
        let (exit, stderr, stdout) = Watch::start(&server.url(path), None).finish();
        assert_eq!(exit.code(), Some(2), "{path}: {stderr}");
        assert!(stderr.contains("404"), "{path}: {stderr}");
        assert!(stderr.contains("names no job"), "{path}: {stderr}");
        assert!(stdout.is_empty(), "{path}: {stdout}");
    }
}
