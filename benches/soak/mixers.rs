//! The mixers: tasks issuing, one at a time until the run ends, the traffic other than
//! the hosts and their watchers (sync solves, jobs, disconnects, and odds and ends).

use std::time::Duration;

use grasp_force::request::{FrictionModel, Method, Objective, RequestInput, SolverInput};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::jobs::JobScript;
use crate::replay::Record;
use crate::run::Soak;
use crate::workload::ep_solver;

impl Soak {
    /// The other traffic, one action at a time until the run ends.
    pub async fn mix(&self, mut rng: ChaCha8Rng) {
        while !self.over() {
            let pick = rng.random_range(0..100);
            match pick {
                0..20 => self.solve(&mut rng, Method::Exact).await,
                20..34 => self.solve(&mut rng, Method::Ep).await,
                34..44 => self.job(&mut rng, JobScript::Plain, None).await,
                44..50 => {
                    let ms = rng.random_range(0..40);
                    self.job(&mut rng, JobScript::CancelAfter(ms), None).await;
                }
                50..58 => {
                    let script = JobScript::Online {
                        loads: rng.random_range(1..4),
                        cancel: rng.random_bool(0.3),
                    };
                    self.job(&mut rng, script, None).await;
                }
                58..88 => self.disconnect(&mut rng).await,
                _ => self.misc(&mut rng).await,
            }
            tokio::time::sleep(Duration::from_millis(rng.random_range(0..20))).await;
        }
    }

    async fn solve(&self, rng: &mut ChaCha8Rng, method: Method) {
        let solver = match method {
            Method::Exact => SolverInput {
                method: Some(Method::Exact),
                objective: Some(if rng.random_bool(0.3) {
                    Objective::Normal
                } else {
                    Objective::Total
                }),
                friction_model: rng
                    .random_bool(0.3)
                    .then(|| FrictionModel::Pyramid(rng.random_range(3..=12))),
                ..SolverInput::default()
            },
            Method::Ep => ep_solver(rng, (100, 1500)),
        };
        let request = RequestInput {
            problem: self.problem(rng),
            solver,
        };
        let kind = match method {
            Method::Exact => "POST /v1/solve exact",
            Method::Ep => "POST /v1/solve ep",
        };
        let sent = self
            .api
            .post(format!("{}/v1/solve", self.url))
            .json(&request);
        if let Some((200, body)) = self.send(kind, sent).await {
            self.records
                .lock()
                .unwrap()
                .push(Record::Solve { request, body });
        }
    }

    /// Health checks, metrics, the job list, unknown jobs, malformed and invalid bodies.
    async fn misc(&self, rng: &mut ChaCha8Rng) {
        let url = &self.url;
        let (kind, request) = match rng.random_range(0..9) {
            7 => return self.list_jobs(None).await,
            8 => {
                let state = ["running", "done", "cancelled", "converged"][rng.random_range(0..4)];
                return self.list_jobs(Some(state)).await;
            }
            0 => ("GET /healthz", self.api.get(format!("{url}/healthz"))),
            1 => ("GET /readyz", self.api.get(format!("{url}/readyz"))),
            2 => ("GET /metrics", self.api.get(format!("{url}/metrics"))),
            3 => (
                "GET /v1/jobs/{unknown}",
                self.api.get(format!("{url}/v1/jobs/0000000000000000")),
            ),
            4 => (
                "DELETE /v1/jobs/{unknown}",
                self.api.delete(format!("{url}/v1/jobs/0000000000000000")),
            ),
            5 => (
                "POST /v1/solve malformed",
                self.api
                    .post(format!("{url}/v1/solve"))
                    .header("content-type", "application/json")
                    .body("{\"problem\": [1, 2"),
            ),
            _ => (
                "POST /v1/solve invalid",
                self.api
                    .post(format!("{url}/v1/solve"))
                    .json(&json!({"problem": {"contacts": [], "load": {"force": [0, 0, -5]}}})),
            ),
        };
        self.send(kind, request).await;
    }
}
