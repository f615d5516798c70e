//! One EP job from creation to its end, as a script says (left alone, cancelled, given
//! load updates, or hosting watchers), with a recorder on its stream from before the
//! first load; what it ends as goes to the records for the replay.

use std::collections::HashMap;
use std::time::Duration;

use grasp_force::model::{LoadInput, ProblemInput};
use grasp_force::request::SolverInput;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::recorder::{self, Seen};
use crate::replay::{JobRecord, Record};
use crate::run::Soak;
use crate::workload::{INFEASIBLE, ep_solver};

#[derive(Debug, Clone, Copy)]
pub enum JobScript {
    Plain,
    CancelAfter(u64),
    Online { loads: u32, cancel: bool },
    Host { life: Duration, cancel: bool },
}

/// A recorder's task: what it saw, or how the stream broke.
type Recorder = JoinHandle<Result<Seen, String>>;

impl Soak {
    /// A job from creation to its end: a recorder watches every event, and the job is
    /// left alone, cancelled, or given loads, as `script` says.
    pub async fn job(&self, rng: &mut ChaCha8Rng, script: JobScript, host: Option<usize>) {
        let online = !matches!(script, JobScript::Plain | JobScript::CancelAfter(_));
        let (problem, solver) = self.job_request(rng, host.is_some());
        let kind = if host.is_some() {
            "POST /v1/jobs host"
        } else if online {
            "POST /v1/jobs online"
        } else {
            "POST /v1/jobs"
        };
        let body = json!({"problem": problem, "solver": solver, "online": online});
        let Some(id) = self.create(kind, &body).await else {
            return;
        };
        let mut record = JobRecord {
            id: id.clone(),
            problem: problem.clone(),
            solver,
            online,
            loads: HashMap::new(),
            applied: Vec::new(),
            unreplayable: None,
            state: String::new(),
            solution: None,
        };
        // The recorder subscribes before the first load is sent, so it sees every one.
        let recorder = self.open_recorder(&id).await;
        if recorder.is_none() {
            record.unreplayable = Some("no recorder (streams full)".to_owned());
        }
        let recorder = recorder.map(|stream| tokio::spawn(recorder::record_events(stream)));
        if let Some(slot) = host {
            self.hosts.lock().unwrap()[slot] = Some(id.clone());
        }
        self.play(rng, script, host, &id, &problem, &mut record)
            .await;
        self.finish(&id, record, recorder).await;
    }

    /// Posts a job; its id if it was created.
    async fn create(&self, kind: &str, body: &Value) -> Option<String> {
        let sent = self.api.post(format!("{}/v1/jobs", self.url)).json(body);
        let Some((201, created)) = self.send(kind, sent).await else {
            return None;
        };
        let id = serde_json::from_str::<Value>(&created).expect("a job view")["id"]
            .as_str()
            .expect("an id")
            .to_owned();
        Some(id)
    }

    /// The problem and EP settings of a new job.
    fn job_request(&self, rng: &mut ChaCha8Rng, host: bool) -> (ProblemInput, SolverInput) {
        if !host {
            return (self.problem(rng), ep_solver(rng, (200, 5000)));
        }
        // Hosts must outlive their script: the default encoding on a feasible grasp
        // converges and parks rather than running into its generation limit.
        let problem = self.problems[rng.random_range(0..self.problems.len() - INFEASIBLE)].clone();
        let solver = SolverInput {
            encoding: None,
            ..ep_solver(rng, (5000, 20000))
        };
        (problem, solver)
    }

    /// Does to a live job what its script says.
    async fn play(
        &self,
        rng: &mut ChaCha8Rng,
        script: JobScript,
        host: Option<usize>,
        id: &str,
        problem: &ProblemInput,
        record: &mut JobRecord,
    ) {
        match script {
            JobScript::Plain => {}
            JobScript::CancelAfter(ms) => {
                tokio::time::sleep(Duration::from_millis(ms)).await;
                self.cancel(id).await;
            }
            JobScript::Online { loads, cancel } => {
                for _ in 0..loads {
                    tokio::time::sleep(Duration::from_millis(rng.random_range(0..300))).await;
                    self.put_load(rng, id, problem, record).await;
                }
                if cancel {
                    self.cancel(id).await;
                }
            }
            JobScript::Host { life, cancel } => {
                let until = Instant::now() + life;
                while Instant::now() < until && !self.over() {
                    let (low, high) = self.plan.host_put;
                    tokio::time::sleep(Duration::from_millis(rng.random_range(low..high))).await;
                    if self.put_load(rng, id, problem, record).await == Some(409) {
                        break;
                    }
                }
                if let Some(slot) = host {
                    self.hosts.lock().unwrap()[slot] = None;
                }
                if cancel {
                    self.cancel(id).await;
                }
            }
        }
    }

    /// Waits for the job's end (from its recorder, or by polling when it has none),
    /// checks it, and keeps the record; a job that never ends is a failure.
    async fn finish(&self, id: &str, mut record: JobRecord, recorder: Option<Recorder>) {
        let Some(recorder) = recorder else {
            self.poll_finished(id, &mut record).await;
            self.records.lock().unwrap().push(Record::Job(record));
            return;
        };
        let ended = match tokio::time::timeout(self.plan.patience, recorder).await {
            Ok(Ok(ended)) => ended,
            Ok(Err(panic)) => panic!("a recorder panicked: {panic}"),
            Err(_) => {
                self.tally.fail(format!(
                    "job {id}: no `done` within {:?}",
                    self.plan.patience
                ));
                return;
            }
        };
        match ended {
            Ok(seen) => {
                record.applied = seen.applied;
                if let Some(reason) = seen.incomplete {
                    record.unreplayable = Some(reason);
                }
                record.state = seen.state;
                record.solution = seen.solution;
                self.check_view(id, &record).await;
                self.check_history(id, &record).await;
                if let Some(done) = &seen.done {
                    self.check_resume(id, done).await;
                }
            }
            Err(broken) => self.tally.fail(format!("job {id}: recorder: {broken}")),
        }
        self.records.lock().unwrap().push(Record::Job(record));
    }

    async fn put_load(
        &self,
        rng: &mut ChaCha8Rng,
        id: &str,
        problem: &ProblemInput,
        record: &mut JobRecord,
    ) -> Option<u16> {
        let load = LoadInput {
            force: problem
                .load
                .force
                .iter()
                .map(|f| f * rng.random_range(0.7..1.3) + rng.random_range(-0.3..0.3))
                .collect(),
            torque: problem.load.torque.clone(),
            point: problem.load.point.clone(),
        };
        let sent = self
            .api
            .put(format!("{}/v1/jobs/{id}/load", self.url))
            .json(&load);
        let (status, body) = self.send("PUT /v1/jobs/{id}/load", sent).await?;
        if status == 200 {
            let accepted: Value = serde_json::from_str(&body).expect("a load answer");
            let version = accepted["load_version"].as_u64().expect("a load version");
            record.loads.insert(version, load);
        }
        Some(status)
    }

    async fn cancel(&self, id: &str) {
        let sent = self.api.delete(format!("{}/v1/jobs/{id}", self.url));
        if let Some((status, body)) = self.send("DELETE /v1/jobs/{id}", sent).await
            && status != 202
            && status != 409
        {
            self.tally.fail(format!("DELETE {id}: {status} {body}"));
        }
    }

    /// A job no recorder watched: polls it until it has finished.
    async fn poll_finished(&self, id: &str, record: &mut JobRecord) {
        let until = Instant::now() + self.plan.patience;
        while Instant::now() < until {
            let sent = self.api.get(format!("{}/v1/jobs/{id}", self.url));
            let Some((200, body)) = self.send("GET /v1/jobs/{id}", sent).await else {
                return;
            };
            let view: Value = serde_json::from_str(&body).expect("a job view");
            let state = view["state"].as_str().unwrap_or_default();
            if matches!(state, "done" | "cancelled" | "failed") {
                record.state = state.to_owned();
                record.solution = Some(view["solution"].clone()).filter(|s| !s.is_null());
                return;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        self.tally.fail(format!(
            "job {id}: not finished within {:?}",
            self.plan.patience
        ));
    }

    /// `GET /v1/jobs/{id}` after `done` shows the same state and Solution.
    async fn check_view(&self, id: &str, record: &JobRecord) {
        let sent = self.api.get(format!("{}/v1/jobs/{id}", self.url));
        let Some((200, body)) = self.send("GET /v1/jobs/{id}", sent).await else {
            return;
        };
        let view: Value = serde_json::from_str(&body).expect("a job view");
        let solution = Some(view["solution"].clone()).filter(|s| !s.is_null());
        if view["state"] != record.state.as_str() || solution != record.solution {
            self.tally
                .fail(format!("job {id}: GET disagrees with its `done` event"));
        }
    }
}
