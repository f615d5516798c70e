//! The comparison with the library: what a run keeps of its finished work (sync solves
//! and jobs), and each replayed through the library with the same seed and limits (jobs
//! with load updates step by step through `Run::set_load`), off the async runtime.

use std::collections::{BTreeMap, HashMap};

use grasp_force::ep::Run;
use grasp_force::intake::{Door, intake};
use grasp_force::model::{Load, LoadInput, Problem, ProblemInput};
use grasp_force::request::{Method, Request, RequestInput, SolverConfig, SolverInput};
use grasp_force::solution::Status;
use serde_json::Value;

use crate::limits::limits;
use crate::tally::Tally;

/// A finished piece of work to compare with the library.
pub enum Record {
    Solve { request: RequestInput, body: String },
    Job(JobRecord),
}

pub struct JobRecord {
    pub id: String,
    pub problem: ProblemInput,
    pub solver: SolverInput,
    pub online: bool,
    /// Every load the server accepted, by the version it gave it.
    pub loads: HashMap<u64, LoadInput>,
    /// The `load` events: the version taken and the last generation before it.
    pub applied: Vec<(u64, u64)>,
    /// Why the job cannot be replayed, if it cannot (a recorder that skipped events).
    pub unreplayable: Option<String>,
    pub state: String,
    pub solution: Option<Value>,
}

/// The replay of every record: the verdicts by kind of record, how many records, and
/// how long it took. A difference is a failure.
pub struct Replayed {
    pub comparisons: BTreeMap<(&'static str, String), u64>,
    pub records: usize,
    pub took: std::time::Duration,
}

/// Replays the records on two threads, off the async runtime (run it after the server
/// has gone, so that the two cores are the replay's), and tallies the verdicts.
pub async fn replay_all(records: Vec<Record>, tally: &Tally) -> Replayed {
    let started = std::time::Instant::now();
    let verdicts = tokio::task::spawn_blocking(move || replay_on_two_threads(&records))
        .await
        .expect("the replay");
    let took = started.elapsed();
    let mut comparisons: BTreeMap<(&str, String), u64> = BTreeMap::new();
    for (what, verdict) in &verdicts {
        let outcome = match verdict {
            Verdict::Same => "identical".to_owned(),
            Verdict::Differs(why) => {
                tally.fail(format!("{what} differs from the library: {why}"));
                "DIFFERENT".to_owned()
            }
            Verdict::Skipped(why) => format!("not compared: {why}"),
        };
        *comparisons.entry((what, outcome)).or_default() += 1;
    }
    Replayed {
        comparisons,
        records: verdicts.len(),
        took,
    }
}

fn replay_on_two_threads(records: &[Record]) -> Vec<(&'static str, Verdict)> {
    let chunks: Vec<&[Record]> = records.chunks(records.len().div_ceil(2).max(1)).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|record| (what(record), replay(record)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|handle| handle.join().expect("a replay thread"))
            .collect()
    })
}

/// The kind of record, as the report's comparison table names it.
fn what(record: &Record) -> &'static str {
    match record {
        Record::Solve { request, .. } if request.solver.method == Some(Method::Ep) => {
            "sync EP solve"
        }
        Record::Solve { .. } => "sync exact solve",
        Record::Job(job) if !job.applied.is_empty() => "job with load updates",
        Record::Job(_) => "job without load updates",
    }
}

/// The Solution JSON without its wall time, the one field a replay cannot reproduce.
fn comparable(mut solution: Value) -> Value {
    if let Some(object) = solution.as_object_mut() {
        object.remove("elapsed_us");
    }
    solution
}

/// Both sides through the same JSON text parser, so equal values mean equal f64s.
fn reparsed(solution: &grasp_force::Solution) -> Value {
    serde_json::from_str(&serde_json::to_string(solution).expect("serialised")).expect("JSON")
}

/// How a record compares with the library.
enum Verdict {
    Same,
    Differs(String),
    Skipped(&'static str),
}

fn replay(record: &Record) -> Verdict {
    match record {
        Record::Solve { request, body } => replay_solve(request, body),
        Record::Job(job) => replay_job(job),
    }
}

/// A sync solve through `grasp_force::solve`, capped as the server capped it.
fn replay_solve(request: &RequestInput, body: &str) -> Verdict {
    let limits = limits();
    let server: Value = serde_json::from_str(body).expect("a Solution");
    let status = server["status"].as_str().unwrap_or_default();
    if status == "time_limit" {
        return Verdict::Skipped("sync EP solve stopped by the wall clock");
    }
    // The server's one door, as its handler calls it.
    let admitted = intake(&limits, Door::Solve, &request.solver, &request.problem)
        .expect("the server accepted it");
    let library = grasp_force::solve(&admitted.request).expect("a library solve");
    same(comparable(server), comparable(reparsed(&library)))
}

/// A finished job: cold through `grasp_force::solve` if it took no load update, else
/// step by step as its runner went (`warm_replay`).
fn replay_job(job: &JobRecord) -> Verdict {
    if job.state == "cancelled" {
        return Verdict::Skipped("cancelled job");
    }
    let Some(server) = &job.solution else {
        return Verdict::Differs(format!(
            "job {} ended {} without a Solution",
            job.id, job.state
        ));
    };
    match (
        job.state.as_str(),
        server["status"].as_str().unwrap_or_default(),
    ) {
        // An EP answer on a grasp the exact solver proves infeasible is `infeasible`.
        ("done", "converged" | "generation_limit" | "evaluation_limit" | "infeasible") => {}
        ("done", "time_limit") => return Verdict::Skipped("job stopped by the wall clock"),
        (state, status) => {
            return Verdict::Differs(format!("job {} ended {state}/{status}", job.id));
        }
    }
    if job.unreplayable.is_some() && !job.loads.is_empty() {
        return Verdict::Skipped("online job whose load events were not all seen");
    }
    let limits = limits();
    let solver = SolverInput {
        method: Some(Method::Ep),
        ..job.solver.clone()
    };
    let Request {
        problem,
        solver: config,
    } = intake(&limits, Door::Job, &solver, &job.problem)
        .expect("the server accepted it")
        .request;
    let library = if job.applied.is_empty() {
        grasp_force::solve(&Request::new(problem, config)).expect("a library solve")
    } else {
        match warm_replay(job, &problem, &config) {
            Ok(solution) => solution,
            Err(why) => return Verdict::Differs(format!("job {}: {why}", job.id)),
        }
    };
    match same(comparable(server.clone()), comparable(reparsed(&library))) {
        Verdict::Differs(why) => Verdict::Differs(format!(
            "job {} (online {}, status {}, solver {:?}, loads {:?}): {why}",
            job.id,
            job.online,
            server["status"],
            job.solver,
            job.loads.keys().collect::<Vec<_>>()
        )),
        verdict => verdict,
    }
}

/// The server's runner, step for step: driven through `Run::drive` as the runner drives
/// it (so that a load the exact reference proves infeasible ends its segment before its
/// first generation, as on the server), each new load taken before the generation its
/// `load` event names, then on to the stop criterion under the last one.
fn warm_replay(
    job: &JobRecord,
    problem: &Problem,
    config: &SolverConfig,
) -> Result<grasp_force::Solution, String> {
    let mut ep = Run::from_config(problem, config).map_err(|error| error.to_string())?;
    let mut loads = std::collections::VecDeque::new();
    for (version, generation) in &job.applied {
        let input = job
            .loads
            .get(version)
            .ok_or_else(|| format!("load version {version} was never acknowledged"))?;
        let load = Load::from_input(input, "").map_err(|error| error.to_string())?;
        loads.push_back((*version, *generation, load));
    }
    let mut observer = LoadsAt { loads };
    loop {
        let status = ep.drive(&mut observer).map_err(|error| error.to_string())?;
        let Some(&(version, generation, _)) = observer.loads.front() else {
            return ep.answer(status).map_err(|error| error.to_string());
        };
        // Stopped before the next load: only a segment's end that parks an online job
        // (converged, or proved infeasible) waits for it, at the generation it names.
        if !matches!(status, Status::Converged | Status::Infeasible)
            || ep.generation() != generation
        {
            return Err(format!(
                "the library stopped ({status:?}) at {} before load {version} at {generation}",
                ep.generation()
            ));
        }
    }
}

/// Hands the replayed run each load before the generation its `load` event names.
struct LoadsAt {
    loads: std::collections::VecDeque<(u64, u64, Load)>,
}

impl grasp_force::ep::Observer for LoadsAt {
    fn before_step(&mut self, run: &Run) -> grasp_force::ep::Next {
        match self.loads.front() {
            Some(&(_, generation, _)) if run.generation() >= generation => {
                let (_, _, load) = self.loads.pop_front().expect("a front load");
                grasp_force::ep::Next::Load(load)
            }
            _ => grasp_force::ep::Next::Continue,
        }
    }
}

fn same(server: Value, library: Value) -> Verdict {
    if server == library {
        return Verdict::Same;
    }
    let differing: Vec<String> = match (server.as_object(), library.as_object()) {
        (Some(a), Some(b)) => a
            .keys()
            .chain(b.keys())
            .filter(|key| a.get(*key) != b.get(*key))
            .map(|key| format!("{key}: server {:?} library {:?}", a.get(key), b.get(key)))
            .collect(),
        _ => vec![format!("server {server} library {library}")],
    };
    Verdict::Differs(differing.join("; "))
}
