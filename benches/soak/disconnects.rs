//! The deliberate disconnects: clients that go away at an awkward moment (an idle
//! connection, a cut request line, headers or body, an EP solve abandoned, a stream reset
//! mid-event), each counted as intended; only a failure to do so is a failure.

use std::time::Duration;

use grasp_force::request::RequestInput;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::run::Soak;
use crate::workload::ep_solver;

/// The ways to go, by mode; the mode picks the outcome's kind too.
const KINDS: [&str; 7] = [
    "disconnect: idle connection",
    "disconnect: half a request line",
    "disconnect: headers cut",
    "disconnect: body cut",
    "disconnect: EP solve abandoned unread",
    "disconnect: EP solve timed out by the client",
    "disconnect: stream reset mid-event",
];
const ABANDONED: usize = 4;
const TIMED_OUT: usize = 5;
const RESET_STREAM: usize = 6;

impl Soak {
    /// A client that goes away at an awkward moment.
    pub async fn disconnect(&self, rng: &mut ChaCha8Rng) {
        let request = RequestInput {
            problem: self.problem(rng),
            solver: ep_solver(rng, (5000, 20000)),
        };
        let mode = rng.random_range(0..7);
        let kind = KINDS[mode];
        if mode == TIMED_OUT {
            self.time_out_solve(rng, kind, &request).await;
            return;
        }
        let addr = self.url.trim_start_matches("http://").to_owned();
        let Ok(mut stream) = TcpStream::connect(&addr).await else {
            self.tally.fail(format!("{kind}: cannot connect"));
            return;
        };
        let written = if mode == RESET_STREAM {
            let Some(written) = self.start_stream(kind, &mut stream, &addr).await else {
                self.tally.count(kind, "skipped: no host job");
                return;
            };
            written
        } else {
            stream.write_all(&cut_solve(mode, &request, &addr)).await
        };
        if let Err(error) = written {
            self.tally.fail(format!("{kind}: write failed: {error}"));
            return;
        }
        // Long enough, for some, that the server has started the solve it will drop.
        if mode == ABANDONED {
            tokio::time::sleep(Duration::from_millis(rng.random_range(0..20))).await;
        }
        // An RST rather than a FIN for half of them: the harsher way to go.
        if rng.random_bool(0.5) {
            let _ = stream.set_zero_linger();
        }
        drop(stream);
        self.tally.count(kind, "closed (intended)");
    }

    /// An EP solve whose client gives up after 1-30 ms, whatever it has got by then.
    async fn time_out_solve(&self, rng: &mut ChaCha8Rng, kind: &str, request: &RequestInput) {
        let sent = self
            .api
            .post(format!("{}/v1/solve", self.url))
            .json(request)
            .timeout(Duration::from_millis(rng.random_range(1..30)));
        match sent.send().await {
            Ok(response) => {
                let status = response.status().as_u16();
                match response.text().await {
                    Ok(body) => self.tally.status(kind, status, &body),
                    Err(_) => self.tally.count(kind, "dropped mid-body (intended)"),
                }
            }
            Err(_) => self
                .tally
                .count(kind, "dropped before the answer (intended)"),
        }
    }

    /// Opens a raw event stream on the first live host and reads its first bytes (a
    /// failure if none come); the write's result, or `None` if no host is live.
    async fn start_stream(
        &self,
        kind: &str,
        stream: &mut TcpStream,
        addr: &str,
    ) -> Option<std::io::Result<()>> {
        let id = self
            .hosts
            .lock()
            .unwrap()
            .iter()
            .flatten()
            .next()
            .cloned()?;
        let get = format!(
            "GET /v1/jobs/{id}/events HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n"
        );
        let sent = stream.write_all(get.as_bytes()).await;
        let mut buffer = [0u8; 512];
        let read = tokio::time::timeout(Duration::from_secs(5), stream.read(&mut buffer)).await;
        if !matches!(read, Ok(Ok(n)) if n > 0) {
            self.tally
                .fail(format!("{kind}: nothing read from the stream"));
        }
        Some(sent)
    }
}

/// What a raw-socket disconnect of `mode` 0 to 4 writes of a `POST /v1/solve` before it
/// goes: nothing, half a request line, two thirds of the headers, the headers and half
/// the body, or the whole request (whose answer it will not read).
fn cut_solve(mode: usize, request: &RequestInput, addr: &str) -> Vec<u8> {
    let body = serde_json::to_string(request).expect("a body");
    let head = format!(
        "POST /v1/solve HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    match mode {
        0 => Vec::new(),
        1 => b"POST /v1/so".to_vec(),
        2 => head.as_bytes()[..head.len() * 2 / 3].to_vec(),
        3 => format!("{head}{}", &body[..body.len() / 2]).into_bytes(),
        _ => format!("{head}{body}").into_bytes(),
    }
}
