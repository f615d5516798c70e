//! Shared helpers for the server tests: a real server on 127.0.0.1:0, an HTTP client,
//! a minimal server-sent-events reader, and the paper's examples.
#![allow(dead_code)]

pub mod binary;
mod sse;
pub use sse::SseEvent;

use std::net::SocketAddr;
use std::time::Duration;

use futures::StreamExt;
use grasp_force::server::{Config, serve_with_probes};
use serde_json::{Value, json};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// Generous: the suite runs in debug builds on a loaded two-core machine.
pub const PATIENCE: Duration = Duration::from_secs(60);

/// The certified optima of objective `total` (an independent SOCP solve).
pub const CERTIFIED: [(&str, f64); 4] = [
    ("paper-ex1-iso", 4.351482),
    ("paper-ex1-ortho", 4.443607),
    ("paper-ex2-iso", 1.752107),
    ("paper-ex2-ortho", 1.786819),
];

pub struct TestServer {
    pub addr: SocketAddr,
    /// The probe listener's address, when started with one ([`TestServer::with_probes`]).
    pub probe_addr: Option<SocketAddr>,
    pub client: reqwest::Client,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<std::io::Result<()>>>,
}

/// A configuration suited to tests: short keep-alive and grace, a few workers, and a
/// deep event buffer so that a test busy elsewhere does not make its own watcher skip
/// events (a real client that falls behind does, and is told).
pub fn test_config() -> Config {
    Config {
        workers: 2,
        queue: 8,
        stream_buffer: 1 << 16,
        keep_alive: Duration::from_secs(1),
        shutdown_grace: Duration::from_secs(10),
        ..Config::default()
    }
}

impl TestServer {
    pub async fn start() -> TestServer {
        TestServer::with_config(test_config()).await
    }

    pub async fn with_config(config: Config) -> TestServer {
        TestServer::with_listeners(config, false).await
    }

    /// A server with a probe listener too (`--probe-addr`).
    pub async fn with_probes(config: Config) -> TestServer {
        TestServer::with_listeners(config, true).await
    }

    async fn with_listeners(config: Config, probes: bool) -> TestServer {
        let bind = || async {
            tokio::net::TcpListener::bind("127.0.0.1:0")
                .await
                .expect("bind 127.0.0.1:0")
        };
        let listener = bind().await;
        let addr = listener.local_addr().expect("a local address");
        let probes = if probes { Some(bind().await) } else { None };
        let probe_addr = probes
            .as_ref()
            .map(|probes| probes.local_addr().expect("a local address"));
        // A pooled connection is reused only while the server surely keeps it open: it
        // closes one idle for its header read timeout, and a request sent on it just
        // then fails (IncompleteMessage) however correct the server.
        let reuse_within = config.header_read_timeout / 2;
        let (stop, stopped) = oneshot::channel::<()>();
        let task = tokio::spawn(serve_with_probes(listener, probes, config, async move {
            let _ = stopped.await;
        }));
        TestServer {
            addr,
            probe_addr,
            client: reqwest::Client::builder()
                .timeout(PATIENCE)
                .pool_idle_timeout(reuse_within)
                .build()
                .expect("a client"),
            stop: Some(stop),
            task: Some(task),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    /// Triggers a graceful shutdown without waiting for it.
    pub fn begin_shutdown(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }

    /// Shuts down gracefully and waits for the server to return.
    pub async fn stop(mut self) {
        self.begin_shutdown();
        if let Some(task) = self.task.take() {
            tokio::time::timeout(PATIENCE, task)
                .await
                .expect("the server stops within the grace period")
                .expect("the server task does not panic")
                .expect("serve returns Ok");
        }
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("the request is sent")
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client
            .get(self.url(path))
            .send()
            .await
            .expect("the request is sent")
    }

    pub async fn get_json(&self, path: &str) -> Value {
        let response = self.get(path).await;
        assert_eq!(response.status(), 200, "GET {path}");
        response.json().await.expect("a JSON body")
    }

    pub async fn put_load(&self, job: &str, load: &Value) -> reqwest::Response {
        self.client
            .put(self.url(&format!("/v1/jobs/{job}/load")))
            .json(load)
            .send()
            .await
            .expect("the request is sent")
    }

    pub async fn delete(&self, path: &str) -> reqwest::Response {
        self.client
            .delete(self.url(path))
            .send()
            .await
            .expect("the request is sent")
    }

    /// Starts a job and returns its id.
    pub async fn create_job(&self, body: &Value) -> String {
        let response = self.post_json("/v1/jobs", body).await;
        assert_eq!(response.status(), 201);
        let created: Value = response.json().await.expect("a JSON body");
        created["id"].as_str().expect("an id").to_owned()
    }

    /// Polls a job until its state is one of `states`.
    pub async fn wait_for_state(&self, job: &str, states: &[&str]) -> Value {
        let deadline = tokio::time::Instant::now() + PATIENCE;
        loop {
            let view = self.get_json(&format!("/v1/jobs/{job}")).await;
            if states.iter().any(|state| view["state"] == *state) {
                return view;
            }
            let finished = ["done", "cancelled", "failed"]
                .iter()
                .any(|state| view["state"] == *state);
            assert!(
                !finished,
                "job {job} finished without reaching {states:?}: {view}"
            );
            assert!(
                tokio::time::Instant::now() < deadline,
                "job {job} never reached {states:?}: {view}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// A series' value on /metrics (the first line starting with `series`).
    pub async fn metric(&self, series: &str) -> f64 {
        let text = self.get("/metrics").await.text().await.expect("a body");
        text.lines()
            .find_map(|line| {
                let rest = line.strip_prefix(series)?;
                rest.strip_prefix(' ')?.trim().parse().ok()
            })
            .unwrap_or_else(|| panic!("no series {series} in\n{text}"))
    }

    /// Polls a series on /metrics until `settled` holds of its value; panics with `what`
    /// once `PATIENCE` has passed.
    pub async fn wait_for_metric(&self, series: &str, settled: impl Fn(f64) -> bool, what: &str) {
        let deadline = tokio::time::Instant::now() + PATIENCE;
        while !settled(self.metric(series).await) {
            assert!(tokio::time::Instant::now() < deadline, "{what}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Opens a job's event stream.
    pub async fn watch(&self, job: &str, query: &str) -> EventStream {
        let response = self
            .client
            .get(self.url(&format!("/v1/jobs/{job}/events{query}")))
            .send()
            .await
            .expect("the request is sent");
        assert_eq!(response.status(), 200);
        assert_eq!(
            response.headers()["content-type"],
            "text/event-stream",
            "an event stream"
        );
        EventStream::new(response)
    }
}

/// Reads server-sent events off a response body (comments skipped).
pub struct EventStream {
    body: futures::stream::BoxStream<'static, reqwest::Result<axum::body::Bytes>>,
    buffer: String,
    pub comments: usize,
}

impl EventStream {
    /// Reads the events of a response already known to be an event stream.
    pub fn from_response(response: reqwest::Response) -> EventStream {
        EventStream::new(response)
    }

    fn new(response: reqwest::Response) -> EventStream {
        EventStream {
            body: response.bytes_stream().boxed(),
            buffer: String::new(),
            comments: 0,
        }
    }

    /// The next event, or `None` when the stream has ended.
    pub async fn next(&mut self) -> Option<SseEvent> {
        tokio::time::timeout(PATIENCE, self.next_inner())
            .await
            .expect("an event (or the end) within the patience")
    }

    async fn next_inner(&mut self) -> Option<SseEvent> {
        loop {
            while let Some(end) = self.buffer.find("\n\n") {
                let block: String = self.buffer.drain(..end + 2).collect();
                if let Some(event) = self.parse(&block) {
                    return Some(event);
                }
            }
            match self.body.next().await {
                Some(Ok(chunk)) => self.buffer.push_str(&String::from_utf8_lossy(&chunk)),
                Some(Err(error)) => panic!("the stream broke: {error}"),
                None => return None,
            }
        }
    }

    /// Reads one more chunk of the body (to observe comments on an idle stream); false
    /// once the stream has ended.
    pub async fn pump(&mut self) -> bool {
        let Some(Ok(chunk)) = self.body.next().await else {
            return false;
        };
        {
            self.buffer.push_str(&String::from_utf8_lossy(&chunk));
            let blocks: Vec<String> = std::iter::from_fn(|| {
                let end = self.buffer.find("\n\n")?;
                Some(self.buffer.drain(..end + 2).collect())
            })
            .collect();
            for block in blocks {
                let _ = self.parse(&block);
            }
        }
        true
    }

    fn parse(&mut self, block: &str) -> Option<SseEvent> {
        let (event, comments) = sse::parse_block(block);
        self.comments += comments;
        event
    }

    /// Every event until the stream ends.
    pub async fn collect_all(&mut self) -> Vec<SseEvent> {
        let mut events = Vec::new();
        while let Some(event) = self.next().await {
            events.push(event);
        }
        events
    }

    /// Events up to and including the first named `name`.
    pub async fn until(&mut self, name: &str) -> Vec<SseEvent> {
        let mut events = Vec::new();
        while let Some(event) = self.next().await {
            let found = event.event == name;
            events.push(event);
            if found {
                return events;
            }
        }
        panic!("the stream ended before a `{name}` event: {events:#?}");
    }
}

pub fn example(name: &str) -> Value {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("read {path}"));
    serde_json::from_str(&text).expect("an example is JSON")
}

/// A request for an example with a `solver` block.
pub fn request(name: &str, solver: Value) -> Value {
    json!({ "problem": example(name), "solver": solver })
}

pub fn close(actual: f64, expected: f64, tolerance: f64) -> bool {
    (actual - expected).abs() <= tolerance * expected.abs().max(1.0)
}

/// A grasp of `n` contacts around a box, slow enough to keep a worker busy for a while.
pub fn large_problem(n: usize) -> Value {
    let contacts: Vec<Value> = (0..n)
        .map(|index| {
            let t = index as f64 / n as f64;
            let side = if index % 2 == 0 { 1.0 } else { -1.0 };
            json!({
                "position": [side, 0.8 * (t - 0.5), 0.3 * ((index % 5) as f64 - 2.0) / 2.0],
                "normal": [-side, 0.0, 0.0],
                "friction": 0.5 + 0.3 * t,
            })
        })
        .collect();
    json!({"contacts": contacts, "load": {"force": [0.0, 0.0, -10.0]}})
}

/// `count` feasible random grasps of `contacts` contacts (`scenario::feasible`, seeds
/// from `seed`), as batch candidates.
pub fn random_candidates(count: usize, contacts: usize, seed: u64) -> Vec<Value> {
    (0..count)
        .map(|index| {
            serde_json::to_value(grasp_force::scenario::feasible(
                seed + index as u64,
                contacts,
                grasp_force::scenario::ScenarioOptions::default(),
            ))
            .expect("a problem is JSON")
        })
        .collect()
}

/// `body` sent to `POST /v1/batch`, asking for `accept`.
pub async fn batch(server: &TestServer, body: &Value, accept: &str) -> reqwest::Response {
    server
        .client
        .post(server.url("/v1/batch"))
        .header("content-type", "application/json")
        .header("accept", accept)
        .body(body.to_string())
        .send()
        .await
        .expect("the server answers")
}
