//! What the soak and latency benches share: the real `grasp-force serve` as a child
//! process on a loopback port and its resident memory from /proc (`binary`, shared with
//! the tests), its /metrics, a minimal server-sent-events reader, and percentiles.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::time::Duration;

use futures::StreamExt;

#[path = "../../tests/server_support/sse.rs"]
mod sse;
pub use sse::SseEvent;
#[path = "../../tests/server_support/binary.rs"]
mod binary;
// Each bench uses a part of this module (see the dead_code allowance above).
#[allow(unused_imports)]
pub use binary::{Server, ServerFlags, proc_status_kib};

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
