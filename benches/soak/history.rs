//! What a finished job keeps for late and returning watchers: its history (which must
//! agree with its `done` and the loads it took), its stream's replay after an event
//! (`Last-Event-ID`), and the job list (pages newest first, filtered by state).

use serde_json::Value;

use crate::replay::JobRecord;
use crate::run::Soak;
use crate::support::{EventStream, SseEvent};

impl Soak {
    /// `GET .../history` after `done`: how it finished is the `done`'s answer, and its
    /// load versions are the first and those the recorder saw taken.
    pub async fn check_history(&self, id: &str, record: &JobRecord) {
        let sent = self.api.get(format!("{}/v1/jobs/{id}/history", self.url));
        let Some((200, body)) = self.send("GET /v1/jobs/{id}/history", sent).await else {
            return;
        };
        let history: Value = serde_json::from_str(&body).expect("a history");
        if let Some(solution) = &record.solution
            && history["finished"]["norm"] != solution["norm"]
        {
            self.tally.fail(format!(
                "job {id}: history's finished {} disagrees with `done`",
                history["finished"]
            ));
        }
        if record.unreplayable.is_some() || history["dropped_loads"] != 0 {
            return;
        }
        let versions: Vec<u64> = history["loads"]
            .as_array()
            .map(|loads| {
                loads
                    .iter()
                    .filter_map(|load| load["load_version"].as_u64())
                    .collect()
            })
            .unwrap_or_default();
        let mut expected = vec![0];
        expected.extend(record.applied.iter().map(|(version, _)| *version));
        if versions != expected {
            self.tally.fail(format!(
                "job {id}: history's loads {versions:?}, the stream's {expected:?}"
            ));
        }
    }

    /// A stream resumed just before `done` replays it alone; resumed after it, 204.
    pub async fn check_resume(&self, id: &str, done: &SseEvent) {
        let Some(done_id) = done.id else {
            return self.tally.fail(format!("job {id}: `done` without an id"));
        };
        let url = format!("{}/v1/jobs/{id}/events", self.url);
        let kind = "GET /v1/jobs/{id}/events resumed";
        let resumed = self
            .sse
            .get(&url)
            .header("last-event-id", (done_id - 1).to_string())
            .send()
            .await;
        match resumed {
            Ok(response) if response.status() == 200 => {
                self.tally.count(kind, "200");
                let mut stream = EventStream::new(response);
                let mut events = Vec::new();
                loop {
                    match stream.next().await {
                        Ok(Some(event)) => events.push(event),
                        Ok(None) => break,
                        Err(error) => {
                            return self
                                .tally
                                .fail(format!("job {id}: resumed stream: {error}"));
                        }
                    }
                }
                if events.len() != 1 || events[0] != *done {
                    self.tally
                        .fail(format!("job {id}: resumed before `done`, got {events:?}"));
                }
            }
            // The job was forgotten meanwhile, or streams are full: counted.
            Ok(response) => {
                let status = response.status().as_u16();
                let body = response.text().await.unwrap_or_default();
                self.tally.status(kind, status, &body);
            }
            Err(error) => self.tally.fail(format!("{kind}: transport error: {error}")),
        }
        let after = self
            .sse
            .get(&url)
            .header("last-event-id", done_id.to_string());
        match self
            .send("GET /v1/jobs/{id}/events after done", after)
            .await
        {
            Some((204 | 404, _)) | None => {}
            Some((status, body)) => self
                .tally
                .fail(format!("job {id}: resumed after `done`: {status} {body}")),
        }
    }

    /// Reads up to three pages of `GET /v1/jobs` (sometimes filtered), checking the
    /// order (newest first, across pages) and the filter.
    pub async fn list_jobs(&self, state: Option<&str>) {
        let mut path = match state {
            Some(state) => format!("/v1/jobs?state={state}&limit=20"),
            None => "/v1/jobs?limit=20".to_owned(),
        };
        let mut last_created = u64::MAX;
        for _ in 0..3 {
            let sent = self.api.get(format!("{}{path}", self.url));
            let Some((200, body)) = self.send("GET /v1/jobs", sent).await else {
                return;
            };
            let page: Value = serde_json::from_str(&body).expect("a job list");
            for job in page["jobs"].as_array().into_iter().flatten() {
                let created = job["created_unix_ms"].as_u64().unwrap_or(0);
                if created > last_created {
                    self.tally
                        .fail(format!("GET /v1/jobs: not newest first: {job}"));
                }
                last_created = created;
                // A job's state may move on between the filter and the view, but
                // never back to a live state once finished.
                if let Some(wanted) = state
                    && ["done", "cancelled", "failed"].contains(&wanted)
                    && job["state"] != wanted
                {
                    self.tally
                        .fail(format!("GET /v1/jobs?state={wanted}: {job}"));
                }
            }
            match page["links"]["next"].as_str() {
                Some(next) => path = next.to_owned(),
                None => return,
            }
        }
    }
}
