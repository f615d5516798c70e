//! The state every client task of a run shares: the two HTTP clients, the deadline, the
//! tally, the host slots the watchers pick from, and the records kept for the replay;
//! and `send`, the one way a request goes out and gets counted.

use std::sync::Mutex;
use std::sync::atomic::AtomicUsize;
use std::time::Duration;

use grasp_force::model::ProblemInput;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use tokio::time::Instant;

use crate::plan::Plan;
use crate::replay::Record;
use crate::tally::Tally;
use crate::workload;

pub struct Soak {
    pub plan: Plan,
    pub url: String,
    pub api: reqwest::Client,
    pub sse: reqwest::Client,
    pub problems: Vec<ProblemInput>,
    pub deadline: Instant,
    pub tally: Tally,
    /// The job each host slot runs now, for watchers to pick.
    pub hosts: Mutex<Vec<Option<String>>>,
    pub watching: AtomicUsize,
    pub peak_watching: AtomicUsize,
    pub records: Mutex<Vec<Record>>,
}

impl Soak {
    /// A run against `url` whose load ends `plan.duration` after `started`.
    pub fn new(plan: Plan, url: String, started: Instant) -> Soak {
        Soak {
            url,
            api: reqwest::Client::builder()
                .timeout(Duration::from_secs(60))
                .build()
                .expect("a client"),
            // Streams stay open for as long as their job; keep-alive comments every couple
            // of seconds keep a healthy one from tripping the read timeout.
            sse: reqwest::Client::builder()
                .read_timeout(Duration::from_secs(30))
                .build()
                .expect("a client"),
            problems: workload::problems(),
            deadline: started + plan.duration,
            tally: Tally::default(),
            hosts: Mutex::new(vec![None; plan.hosts]),
            watching: AtomicUsize::new(0),
            peak_watching: AtomicUsize::new(0),
            records: Mutex::new(Vec::new()),
            plan,
        }
    }

    pub fn over(&self) -> bool {
        Instant::now() >= self.deadline
    }

    pub fn problem(&self, rng: &mut ChaCha8Rng) -> ProblemInput {
        self.problems[rng.random_range(0..self.problems.len())].clone()
    }

    /// Sends a request, counts its outcome, and gives back status and body.
    pub async fn send(
        &self,
        kind: &str,
        request: reqwest::RequestBuilder,
    ) -> Option<(u16, String)> {
        match request.send().await {
            Ok(response) => {
                let status = response.status().as_u16();
                match response.text().await {
                    Ok(body) => {
                        self.tally.status(kind, status, &body);
                        Some((status, body))
                    }
                    Err(error) => {
                        self.tally.fail(format!("{kind}: body lost: {error}"));
                        self.tally.count(kind, "body lost");
                        None
                    }
                }
            }
            Err(error) => {
                self.tally.fail(format!("{kind}: transport error: {error}"));
                self.tally.count(kind, "transport error");
                None
            }
        }
    }
}
