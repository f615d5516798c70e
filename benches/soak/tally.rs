//! The tally of a run: every request counted by kind and outcome, and every invariant
//! violation seen on the way (printed as it happens, and listed at the end).

use std::collections::BTreeMap;
use std::sync::Mutex;

use serde_json::Value;

/// Requests counted by kind and outcome, and the invariant violations seen on the way.
#[derive(Default)]
pub struct Tally {
    pub counts: Mutex<BTreeMap<(String, String), u64>>,
    pub failures: Mutex<Vec<String>>,
}

impl Tally {
    pub fn count(&self, kind: &str, outcome: impl Into<String>) {
        *self
            .counts
            .lock()
            .unwrap()
            .entry((kind.to_owned(), outcome.into()))
            .or_default() += 1;
    }

    pub fn fail(&self, what: impl Into<String>) {
        let what = what.into();
        eprintln!("FAIL: {what}");
        self.failures.lock().unwrap().push(what);
    }

    /// Counts a response; a 5xx other than admission control's 503 is a failure.
    pub fn status(&self, kind: &str, status: u16, body: &str) {
        if status == 503 {
            let slug = serde_json::from_str::<Value>(body)
                .ok()
                .and_then(|problem| problem["type"].as_str().map(str::to_owned))
                .unwrap_or_default();
            let slug = slug
                .trim_start_matches("urn:grasp-force:problem:")
                .to_owned();
            if slug != "overloaded" && slug != "too-many-streams" {
                self.fail(format!("{kind}: 503 not from admission control: {body}"));
            }
            self.count(kind, format!("503 {slug}"));
        } else {
            if status >= 500 {
                self.fail(format!("{kind}: {status}: {body}"));
            }
            self.count(kind, status.to_string());
        }
    }
}
