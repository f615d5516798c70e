//! What a watcher knows of a job on a server, built from its event stream: the state,
//! the load version and each load's certified optimum, the latest generation, and the
//! recent convergence for the sparkline. No I/O here: `watch` feeds it events and
//! prints what it returns.

use std::collections::{BTreeMap, BTreeSet};

use grasp_force::solution::NormName;
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::sse::SseEvent;
use super::wire::{self, Answer};
use crate::cli::sparkline::Sparkline;
use crate::cli::standing::Standing;
use crate::cli::summary;

/// Samples in the sparkline: with the status line, it fits 80 columns.
const SPARKLINE_WIDTH: usize = 12;
/// The job's time between two samples: the sparkline spans the last 6 seconds or so,
/// long enough to show a trend at the speed an EP converges.
const SAMPLE_PERIOD_MS: f64 = 500.0;

/// The smallest gap the sparkline tells apart from zero (an answer at the optimum, or
/// below it by round-off, has no logarithm).
const SMALLEST_GAP: f64 = 1e-16;

/// What happened on the server that the watcher notes on a line of its own.
#[derive(Debug)]
pub enum Happening {
    LoadChanged {
        load_version: u64,
        generation: u64,
        load: Value,
    },
    Converged {
        load_version: u64,
        generation: u64,
        summary: String,
    },
    Lagged {
        skipped: u64,
    },
    Finished(wire::Done),
    ShutDown {
        detail: String,
    },
}

/// A load's certified optimum in the norms a server may have told (the history and a
/// load change tell both; a converged answer the objective's).
#[derive(Debug, Clone, Copy, Default)]
struct Optimum {
    norm: Option<f64>,
    normal_norm: Option<f64>,
}

impl Optimum {
    fn of_answer(answer: &Answer) -> Option<Optimum> {
        answer.holds().then_some(Optimum {
            norm: Some(answer.norm),
            normal_norm: Some(answer.normal_norm),
        })
    }

    fn value(&self, norm: NormName) -> Option<f64> {
        match norm {
            NormName::Norm => self.norm,
            NormName::NormalNorm => self.normal_norm,
        }
    }
}

/// What the sparkline plots: one kind at a time, since they do not share a scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plotted {
    /// log10 of the gap to the optimum.
    LogGap,
    /// The best norm, while no optimum is known.
    Norm,
}

#[derive(Debug)]
pub struct RemoteJob {
    state: String,
    online: bool,
    load_version: u64,
    norm: NormName,
    optima: BTreeMap<u64, Optimum>,
    /// Load versions whose optimum has been looked up in the history already.
    looked_up: BTreeSet<u64>,
    latest: Option<wire::Progress>,
    /// The newest `progress` event's data, read only when shown: a fast job streams
    /// far more generations than the line shows.
    unread: Option<String>,
    /// The job's clock (`elapsed_ms`) at the last sample.
    sampled_at_ms: Option<f64>,
    plotted: Option<Plotted>,
    sparkline: Sparkline,
}

/// An event's data as `T`, or the error that says which event could not be read.
fn parse<T: DeserializeOwned>(event: &str, data: &str) -> Result<T, String> {
    serde_json::from_str(data)
        .map_err(|error| format!("cannot read the server's `{event}` event: {error}"))
}

impl RemoteJob {
    /// The job as a stream's opening `snapshot` shows it.
    pub fn from_snapshot(data: &str) -> Result<RemoteJob, String> {
        let snapshot: wire::Snapshot = parse("snapshot", data)?;
        let objective = snapshot
            .solver
            .as_ref()
            .map(|solver| solver.objective)
            .or(snapshot
                .solution
                .as_ref()
                .map(|solution| solution.objective));
        let mut job = RemoteJob {
            state: snapshot.state,
            online: snapshot.online,
            load_version: snapshot.load_version,
            norm: objective.map_or(NormName::Norm, NormName::from),
            optima: BTreeMap::new(),
            looked_up: BTreeSet::new(),
            latest: snapshot.progress.map(|progress| wire::Progress {
                load_version: Some(snapshot.load_version),
                ..progress
            }),
            unread: None,
            sampled_at_ms: None,
            plotted: None,
            sparkline: Sparkline::new(SPARKLINE_WIDTH),
        };
        job.learn_history(snapshot.history);
        if let Some(solution) = &snapshot.solution {
            job.learn_solution(snapshot.load_version, solution);
        }
        Ok(job)
    }

    pub fn state(&self) -> &str {
        &self.state
    }

    pub fn online(&self) -> bool {
        self.online
    }

    pub fn load_version(&self) -> u64 {
        self.load_version
    }

    /// The certified optimum of `load_version` in the objective's norm, when known.
    pub fn optimum(&self, load_version: u64) -> Option<f64> {
        self.optima
            .get(&load_version)
            .and_then(|optimum| optimum.value(self.norm))
    }

    /// The current load version, once, when its optimum is unknown and the history has
    /// not been asked for it yet (a load change's optimum is in the history as soon as
    /// the event is sent).
    pub fn optimum_to_look_up(&mut self) -> Option<u64> {
        let version = self.load_version;
        (self.optimum(version).is_none() && self.looked_up.insert(version)).then_some(version)
    }

    /// The optima a history (`GET …/history`, or a snapshot's) records.
    pub fn learn_history(&mut self, history: wire::History) {
        for load in history.loads {
            self.looked_up.insert(load.load_version);
            if let Some(optimum) = load.optimum.as_ref().and_then(Optimum::of_answer) {
                self.optima.entry(load.load_version).or_insert(optimum);
            }
        }
    }

    /// An EP answer under `load_version` names the objective and carries the optimum
    /// it was measured against.
    fn learn_solution(&mut self, load_version: u64, solution: &grasp_force::Solution) {
        self.norm = summary::objective_norm(solution);
        if let Some(optimum) = solution.optimum {
            let known = self.optima.entry(load_version).or_default();
            match optimum.of {
                NormName::Norm => known.norm = known.norm.or(Some(optimum.norm)),
                NormName::NormalNorm => {
                    known.normal_norm = known.normal_norm.or(Some(optimum.norm));
                }
            }
        }
    }

    /// Takes one event; returns what deserves a line of its own.
    pub fn take(&mut self, event: SseEvent) -> Result<Option<Happening>, String> {
        let SseEvent { name, data } = event;
        let happening = match name.as_str() {
            "progress" => {
                self.unread = Some(data);
                // (A parked job runs again only after a `load`, which says so.)
                if self.state == "queued" {
                    self.state = "running".to_owned();
                }
                None
            }
            "load" => {
                // The generations shown so far ran under the previous load.
                self.read_latest()?;
                let change: wire::LoadChange = parse(&name, &data)?;
                self.start_load(change.load_version);
                if let Some(optimum) = change.optimum.as_ref().and_then(Optimum::of_answer) {
                    self.optima.insert(change.load_version, optimum);
                }
                Some(Happening::LoadChanged {
                    load_version: change.load_version,
                    generation: change.generation,
                    load: change.load,
                })
            }
            "converged" => {
                let converged: wire::Converged = parse(&name, &data)?;
                self.learn_solution(converged.load_version, &converged.solution);
                if self.online {
                    self.state = "converged".to_owned();
                }
                Some(Happening::Converged {
                    load_version: converged.load_version,
                    generation: converged.generation,
                    summary: summary::measures(&converged.solution),
                })
            }
            "done" => {
                let done: wire::Done = parse(&name, &data)?;
                self.state = done.state.clone();
                Some(Happening::Finished(done))
            }
            "lagged" => {
                let lagged: wire::Lagged = parse(&name, &data)?;
                Some(Happening::Lagged {
                    skipped: lagged.skipped,
                })
            }
            "shutdown" => {
                let shutdown: wire::Shutdown = parse(&name, &data)?;
                Some(Happening::ShutDown {
                    detail: shutdown.detail,
                })
            }
            "snapshot" => {
                *self = RemoteJob::from_snapshot(&data)?;
                None
            }
            // A newer server's event: nothing this watcher shows.
            _ => None,
        };
        Ok(happening)
    }

    fn start_load(&mut self, load_version: u64) {
        self.load_version = load_version;
        self.state = "running".to_owned();
        // The new load's convergence has a scale of its own.
        self.sparkline.clear();
        self.plotted = None;
    }

    /// Reads the newest generation, if one came since the last read (a skipped load
    /// change shows in its load version).
    fn read_latest(&mut self) -> Result<(), String> {
        if let Some(data) = self.unread.take() {
            let progress: wire::Progress = parse("progress", &data)?;
            if let Some(version) = progress.load_version
                && version > self.load_version
            {
                self.start_load(version);
            }
            self.latest = Some(progress);
        }
        Ok(())
    }

    /// The latest generation as the live line shows it.
    fn standing(&self) -> Option<Standing> {
        let progress = self.latest?;
        let load_version = progress.load_version.unwrap_or(self.load_version);
        let best = match self.norm {
            NormName::Norm => progress.best_norm,
            NormName::NormalNorm => progress.best_normal_norm,
        };
        Some(Standing {
            generation: progress.generation,
            norm: self.norm,
            best,
            optimum: self.optimum(load_version),
            violation: progress.violation,
            elapsed_ms: progress.elapsed_ms,
        })
    }

    /// Brings the line up to date: reads the newest generation and, every
    /// [`SAMPLE_PERIOD_MS`] of the job's time, adds it to the sparkline.
    pub fn refresh(&mut self) -> Result<(), String> {
        self.read_latest()?;
        let Some(standing) = self.standing() else {
            return Ok(());
        };
        let due = self
            .sampled_at_ms
            .is_none_or(|sampled| standing.elapsed_ms - sampled >= SAMPLE_PERIOD_MS);
        if !due && self.plotted.is_some() {
            return Ok(());
        }
        self.sampled_at_ms = Some(standing.elapsed_ms);
        let (plotted, value) = match standing.gap() {
            Some(gap) => (Plotted::LogGap, gap.max(SMALLEST_GAP).log10()),
            None => (Plotted::Norm, standing.best),
        };
        if self.plotted != Some(plotted) {
            self.sparkline.clear();
            self.plotted = Some(plotted);
        }
        self.sparkline.push(value);
        Ok(())
    }

    /// `running  load 1  gen 4652  norm 5.666482  gap 2.8e-6  feasible  6.1 s  ▇▅▃▂▁▁`
    pub fn line(&self) -> String {
        let head = format!("{}  load {}", self.state, self.load_version);
        match self.standing() {
            Some(standing) => format!(
                "{head}  {}  {}",
                standing.describe(),
                self.sparkline.render()
            ),
            None => format!("{head}  no generation yet"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(name: &str, data: Value) -> SseEvent {
        SseEvent {
            name: name.to_owned(),
            data: data.to_string(),
        }
    }

    fn progress(generation: u64, best_norm: f64, load_version: u64) -> SseEvent {
        event(
            "progress",
            serde_json::json!({
                "generation": generation, "evaluations": 10 * generation, "population": 20,
                "best_energy": 1.0, "best_norm": best_norm, "best_normal_norm": 1.0,
                "violation": 0.0, "elapsed_ms": 100.0 * generation as f64,
                "load_version": load_version,
            }),
        )
    }

    #[test]
    fn the_gap_is_measured_against_each_loads_optimum() {
        let snapshot = serde_json::json!({
            "id": "j", "state": "running", "online": true, "load_version": 0,
            "progress": null, "solution": null,
            "history": {"loads": [{"load_version": 0, "optimum": null}]},
        });
        let mut job = RemoteJob::from_snapshot(&snapshot.to_string()).unwrap();
        assert_eq!(
            job.optimum_to_look_up(),
            None,
            "the snapshot's history was read"
        );
        job.take(progress(1, 3.0, 0)).unwrap();
        job.refresh().unwrap();
        assert!(
            job.line().contains("gen 1  norm 3.000000  gap -"),
            "{}",
            job.line()
        );

        let load =
            serde_json::json!({"load_version": 1, "generation": 1, "load": {"force": [0, 0, -1]}});
        let happening = job.take(event("load", load)).unwrap();
        assert!(matches!(
            happening,
            Some(Happening::LoadChanged {
                load_version: 1,
                ..
            })
        ));
        assert_eq!(job.optimum_to_look_up(), Some(1));
        assert_eq!(job.optimum_to_look_up(), None, "looked up once");
        let history = serde_json::json!({"loads": [{"load_version": 1,
            "optimum": {"status": "optimal", "norm": 2.0, "normal_norm": 1.5, "feasible": true}}]});
        job.learn_history(serde_json::from_value(history).unwrap());
        job.take(progress(2, 2.5, 1)).unwrap();
        job.refresh().unwrap();
        assert!(
            job.line()
                .starts_with("running  load 1  gen 2  norm 2.500000  gap 2.5e-1")
        );
        // Within the sample period: shown, not plotted.
        job.take(progress(3, 2.2, 1)).unwrap();
        job.refresh().unwrap();
        assert!(job.line().contains("gen 3 "), "{}", job.line());
        job.take(progress(8, 2.0002, 1)).unwrap();
        job.refresh().unwrap();
        assert!(job.line().ends_with("  █▁"), "the gap fell: {}", job.line());
    }

    #[test]
    fn a_skipped_load_change_shows_in_the_progress() {
        let snapshot = serde_json::json!({"state": "running", "load_version": 0,
            "progress": null, "solution": null});
        let mut job = RemoteJob::from_snapshot(&snapshot.to_string()).unwrap();
        job.take(progress(9, 2.0, 3)).unwrap();
        job.refresh().unwrap();
        assert_eq!(job.load_version(), 3);
        assert!(
            job.take(event("progress", Value::Null)).is_ok(),
            "read lazily"
        );
        assert!(job.refresh().unwrap_err().contains("`progress`"));
    }
}
