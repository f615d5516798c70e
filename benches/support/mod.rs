//! What the soak and latency benches share: the real `grasp-force serve` as a child
//! process on a loopback port, its resident memory from /proc, its /metrics, a minimal
//! server-sent-events reader, and percentiles.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::StreamExt;
use serde_json::Value;

#[path = "../../tests/server_support/sse.rs"]
mod sse;
pub use sse::SseEvent;

/// The flags a bench passes to `grasp-force serve`, in order; a later `set` of the same
/// flag replaces the earlier value, and `GRASP_FORCE_BENCH_ARGS` (whitespace-separated,
/// e.g. `--max-connections 4096` once that flag exists) is appended last, so a flag this
/// file does not know about can still be raised without editing it.
#[derive(Debug, Clone, Default)]
pub struct ServerFlags(Vec<(String, String)>);

impl ServerFlags {
    pub fn set(mut self, flag: &str, value: impl ToString) -> ServerFlags {
        let value = value.to_string();
        match self.0.iter_mut().find(|(name, _)| name == flag) {
            Some(entry) => entry.1 = value,
            None => self.0.push((flag.to_owned(), value)),
        }
        self
    }

    pub fn args(&self) -> Vec<String> {
        let mut args: Vec<String> = self
            .0
            .iter()
            .flat_map(|(flag, value)| [flag.clone(), value.clone()])
            .collect();
        if let Ok(extra) = std::env::var("GRASP_FORCE_BENCH_ARGS") {
            args.extend(extra.split_whitespace().map(str::to_owned));
        }
        args
    }
}

/// A running `grasp-force serve` child.
pub struct Server {
    pub child: Child,
    pub addr: SocketAddr,
    /// Log lines at WARN or ERROR, for the report.
    pub complaints: Arc<Mutex<Vec<String>>>,
}

impl Server {
    /// Starts the binary on 127.0.0.1 with a port the kernel picks, and waits until it
    /// says where it listens (its JSON log line), so there is no port race.
    pub fn spawn(flags: &ServerFlags) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_grasp-force"))
            .arg("serve")
            .args(["--addr", "127.0.0.1:0", "--log-format", "json"])
            .args(flags.args())
            // Per-request lines would cost the server more CPU than the work itself.
            .env(
                "RUST_LOG",
                "warn,grasp_force::server=info,grasp_force::server::runner=warn",
            )
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start grasp-force serve");
        let stdout = child.stdout.take().expect("a piped stdout");
        let complaints = Arc::new(Mutex::new(Vec::new()));
        let (found, addr) = std::sync::mpsc::channel();
        let kept = complaints.clone();
        std::thread::spawn(move || {
            let mut found = Some(found);
            // The pipe must be drained for the server's whole life, or its logging blocks.
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let Ok(record) = serde_json::from_str::<Value>(&line) else {
                    continue;
                };
                if let Some(addr) = record["addr"].as_str()
                    && record["message"] == "listening"
                    && let Some(sender) = found.take()
                {
                    let _ = sender.send(addr.parse::<SocketAddr>().expect("an address"));
                }
                if matches!(record["level"].as_str(), Some("WARN" | "ERROR")) {
                    kept.lock().unwrap().push(line);
                }
            }
        });
        let addr = match addr.recv_timeout(Duration::from_secs(30)) {
            Ok(addr) => addr,
            Err(_) => {
                // No `Server` yet to kill it on drop: do not leave it running.
                let _ = child.kill();
                let _ = child.wait();
                panic!("the server did not log its address within 30 s");
            }
        };
        Server {
            child,
            addr,
            complaints,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) {
        let pid = libc::pid_t::try_from(self.pid()).expect("a pid fits pid_t");
        // SAFETY: kill has no memory-safety preconditions; the pid is our own child's.
        let result = unsafe { libc::kill(pid, libc::SIGTERM) };
        assert_eq!(result, 0, "kill(SIGTERM) failed");
    }

    /// Waits for the child to exit, polling, at most `limit`.
    pub fn wait_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().expect("wait on the child") {
                return Some(status);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A field of /proc/<pid>/status in KiB (`VmRSS`, `VmHWM`).
pub fn proc_status_kib(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|line| {
        let rest = line.strip_prefix(field)?.strip_prefix(':')?;
        rest.trim().strip_suffix("kB")?.trim().parse().ok()
    })
}

/// Raises this process's soft limit on open files to `wanted` (or the hard limit), so
/// that a thousand streams plus the rest fit; the server child inherits it. Returns the
/// soft limit in force.
pub fn raise_open_files(wanted: u64) -> u64 {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit and setrlimit only read and write the struct passed.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) != 0 {
            return 0;
        }
        if limit.rlim_cur < wanted {
            let raised = libc::rlimit {
                rlim_cur: wanted.min(limit.rlim_max),
                rlim_max: limit.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                limit = raised;
            }
        }
    }
    limit.rlim_cur
}

/// The samples of a Prometheus text exposition, keyed by series (name and labels as
/// written).
pub fn parse_metrics(text: &str) -> BTreeMap<String, f64> {
    text.lines()
        .filter(|line| !line.starts_with('#') && !line.is_empty())
        .filter_map(|line| {
            let (series, value) = line.rsplit_once(' ')?;
            Some((series.to_owned(), value.parse().ok()?))
        })
        .collect()
}

pub async fn scrape(client: &reqwest::Client, server_url: &str) -> BTreeMap<String, f64> {
    let text = client
        .get(format!("{server_url}/metrics"))
        .send()
        .await
        .expect("GET /metrics")
        .text()
        .await
        .expect("a metrics body");
    parse_metrics(&text)
}

/// Reads server-sent events off a response body (comments skipped).
pub struct EventStream {
    body: futures::stream::BoxStream<'static, reqwest::Result<axum::body::Bytes>>,
    buffer: Vec<u8>,
}

impl EventStream {
    pub fn new(response: reqwest::Response) -> EventStream {
        EventStream {
            body: response.bytes_stream().boxed(),
            buffer: Vec::new(),
        }
    }

    /// The next event; `Ok(None)` when the stream has ended, `Err` if it broke.
    pub async fn next(&mut self) -> Result<Option<SseEvent>, String> {
        loop {
            while let Some(end) = self.buffer.windows(2).position(|pair| pair == b"\n\n") {
                let block: Vec<u8> = self.buffer.drain(..end + 2).collect();
                if let Some(event) = sse::parse_block(&String::from_utf8_lossy(&block)).0 {
                    return Ok(Some(event));
                }
            }
            match self.body.next().await {
                Some(Ok(chunk)) => self.buffer.extend_from_slice(&chunk),
                Some(Err(error)) => return Err(error.to_string()),
                None => return Ok(None),
            }
        }
    }
}

/// The `p`-quantile (0..=1) of sorted samples, nearest rank.
pub fn percentile(sorted: &[Duration], p: f64) -> Duration {
    assert!(!sorted.is_empty(), "no samples");
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

pub fn ms(duration: Duration) -> String {
    format!("{:.2} ms", duration.as_secs_f64() * 1e3)
}

/// Whether `--bench` was passed: `cargo bench` passes it, `cargo test` does not, and a
/// bench binary run by `cargo test --all-targets` must stay quick.
pub fn is_bench_run() -> bool {
    std::env::args().any(|arg| arg == "--bench")
}
