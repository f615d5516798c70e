//! The host jobs and the SSE watchers on them: each host slot runs one long-lived online
//! job after another, and each watcher opens a stream on some live host, reads it for a
//! while, hangs up or reads it to `done`, and starts over.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use tokio::time::Instant;

use crate::jobs::JobScript;
use crate::run::Soak;
use crate::shape::Shape;
use crate::support::EventStream;

/// One host slot: a host job after another, each living a while, until the run ends.
pub async fn host(soak: Arc<Soak>, slot: usize, mut rng: ChaCha8Rng) {
    while !soak.over() {
        let (low, high) = soak.plan.host_life;
        let life = Duration::from_millis(rng.random_range(low..high.max(low + 1)));
        let script = JobScript::Host {
            life,
            cancel: rng.random_bool(0.5),
        };
        soak.job(&mut rng, script, Some(slot)).await;
    }
}

impl Soak {
    /// One SSE watcher: opens a stream on some host job, reads it for a while, then
    /// hangs up abruptly or reads it to its `done`, and starts over, until the run ends.
    pub async fn watch(&self, mut rng: ChaCha8Rng) {
        let kind = "GET /v1/jobs/{id}/events watcher";
        while !self.over() {
            let id = {
                let hosts = self.hosts.lock().unwrap();
                let live: Vec<&String> = hosts.iter().flatten().collect();
                (!live.is_empty()).then(|| live[rng.random_range(0..live.len())].clone())
            };
            let Some(id) = id else {
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            };
            // Mostly thinned: an unthinned watcher costs the server a write per generation.
            let every = [1, 10, 10, 100, 100, 100, 1000, 1000][rng.random_range(0..8)];
            let url = format!("{}/v1/jobs/{id}/events?every={every}", self.url);
            let response = match self.sse.get(url).send().await {
                Ok(response) => response,
                Err(error) => {
                    self.tally.fail(format!("{kind}: transport error: {error}"));
                    continue;
                }
            };
            let status = response.status().as_u16();
            if status != 200 {
                let body = response.text().await.unwrap_or_default();
                // A host that finished and was forgotten between the pick and the GET.
                self.tally.status(kind, status, &body);
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
            self.tally.count(kind, "200");
            let open = self.watching.fetch_add(1, Ordering::SeqCst) + 1;
            self.peak_watching.fetch_max(open, Ordering::SeqCst);
            let (low, high) = self.plan.hold;
            let hold = Duration::from_millis(rng.random_range(low..high.max(low + 1)));
            let outcome = read_for(EventStream::new(response), hold).await;
            self.watching.fetch_sub(1, Ordering::SeqCst);
            match outcome {
                Ok(true) => {
                    self.tally.count("SSE watcher", "read to done");
                    // Its host has finished; give the slot a moment to start the next.
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Ok(false) => self.tally.count("SSE watcher", "hung up mid-stream"),
                Err(error) => {
                    self.tally.fail(format!("watcher on {id}: {error}"));
                    self.tally.count("SSE watcher", "broken stream");
                }
            }
        }
    }

    /// Every watcher must have been open at once at some point; the peak, for the report.
    pub fn check_peak_watching(&self) -> usize {
        let peak_watching = self.peak_watching.load(Ordering::SeqCst);
        if peak_watching < self.plan.watchers {
            self.tally.fail(format!(
                "at most {peak_watching} of {} watchers were open at once",
                self.plan.watchers
            ));
        }
        peak_watching
    }
}

/// Reads a stream for `hold` or to its end; true if it ended with `done`.
async fn read_for(mut stream: EventStream, hold: Duration) -> Result<bool, String> {
    let until = Instant::now() + hold;
    let mut shape = Shape::default();
    loop {
        let next = tokio::time::timeout_at(until, stream.next()).await;
        let Ok(next) = next else {
            // Dropping the body mid-stream closes the connection under the server.
            return Ok(false);
        };
        let Some(event) = next? else {
            return Err("the stream ended without `done`".to_owned());
        };
        shape.check(&event)?;
        match event.event.as_str() {
            "done" => {
                return match stream.next().await? {
                    None => Ok(true),
                    Some(after) => Err(format!("`{}` after `done`", after.event)),
                };
            }
            "shutdown" => return Err("`shutdown` during the run".to_owned()),
            _ => {}
        }
    }
}
