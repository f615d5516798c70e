//! A job's recorder: one stream, opened before the job's first load update and read to
//! its `done`, that keeps what the replay needs (the `load` events and the end).

use serde_json::Value;

use crate::run::Soak;
use crate::shape::Shape;
use crate::support::EventStream;

impl Soak {
    /// Opens a job's recorder stream; `None` (counted, or failed on a transport error)
    /// if it could not be opened.
    pub async fn open_recorder(&self, id: &str) -> Option<EventStream> {
        let kind = "GET /v1/jobs/{id}/events recorder";
        let url = format!("{}/v1/jobs/{id}/events?every={}", self.url, u64::MAX);
        let response = match self.sse.get(url).send().await {
            Ok(response) => response,
            Err(error) => {
                self.tally.fail(format!("{kind}: transport error: {error}"));
                return None;
            }
        };
        let status = response.status().as_u16();
        if status != 200 {
            let body = response.text().await.unwrap_or_default();
            self.tally.status(kind, status, &body);
            return None;
        }
        self.tally.count(kind, "200");
        Some(EventStream::new(response))
    }
}

/// What a recorder saw of a job.
pub struct Seen {
    pub applied: Vec<(u64, u64)>,
    /// The `done` event, for the replay check (`Last-Event-ID`).
    pub done: Option<crate::support::SseEvent>,
    pub incomplete: Option<String>,
    pub state: String,
    pub solution: Option<Value>,
}

/// Reads a job's stream to its `done`, keeping the loads it took and where, and checks
/// the stream's shape: a snapshot first, increasing ids, nothing after `done`.
pub async fn record_events(mut stream: EventStream) -> Result<Seen, String> {
    let mut seen = Seen {
        applied: Vec::new(),
        done: None,
        incomplete: None,
        state: String::new(),
        solution: None,
    };
    let mut shape = Shape::default();
    loop {
        let Some(event) = stream.next().await? else {
            return Err("the stream ended without `done`".to_owned());
        };
        shape.check(&event)?;
        if event.event == "snapshot" {
            if event.data["load_version"] != 0 {
                return Err(format!("a load before the first was sent: {}", event.data));
            }
            continue;
        }
        match event.event.as_str() {
            "load" => seen.applied.push((
                event.data["load_version"]
                    .as_u64()
                    .ok_or("a load version")?,
                event.data["generation"].as_u64().ok_or("a generation")?,
            )),
            "lagged" => seen.incomplete = Some(format!("recorder skipped events: {}", event.data)),
            "done" => {
                seen.state = event.data["state"].as_str().unwrap_or_default().to_owned();
                seen.solution = Some(event.data["solution"].clone()).filter(|s| !s.is_null());
                seen.done = Some(event);
                return match stream.next().await? {
                    None => Ok(seen),
                    Some(after) => Err(format!("`{}` after `done`", after.event)),
                };
            }
            "shutdown" => return Err("`shutdown` during the run".to_owned()),
            _ => {}
        }
    }
}
