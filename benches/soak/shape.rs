//! A stream's shape, the check every reader of a job's events (recorder or watcher)
//! applies event by event.

use crate::support::SseEvent;

/// A stream's shape, checked event by event: a snapshot first, then strictly increasing
/// ids, except that a finished job's `done` follows its snapshot with the snapshot's id
/// (the snapshot reflects every event up to and including it).
#[derive(Default)]
pub struct Shape {
    last: Option<(u64, bool)>,
}

impl Shape {
    pub fn check(&mut self, event: &SseEvent) -> Result<(), String> {
        let Some(id) = event.id else {
            return Err(format!("`{}` without an id: {}", event.event, event.data));
        };
        match self.last {
            None if event.event != "snapshot" => {
                return Err(format!("opened with `{}`", event.event));
            }
            Some((last, after_snapshot)) => {
                let replayed_done = after_snapshot && event.event == "done" && id == last;
                if id <= last && !replayed_done {
                    return Err(format!("`{}` with id {id} after {last}", event.event));
                }
            }
            None => {}
        }
        self.last = Some((id, event.event == "snapshot"));
        Ok(())
    }
}
