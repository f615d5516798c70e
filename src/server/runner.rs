//! A job's life: wait for a worker, evolve on the blocking pool one generation at a time
//! (publishing each), give the worker back to short work when it waits, park an online
//! job after convergence, and finish.
//!
//! The EP runs in a blocking task, driven by [`Run::drive`] with an observer that checks
//! the job's pending load before every generation and its cancellation also inside one,
//! between evaluations ([`Observer::cancelled`]), so a cancel stops it within one
//! evaluation (a blocking task cannot be aborted). Between two generations it also
//! stops when short work waits for a worker ([`super::slices`]): it gives the worker
//! back and queues again, ahead of jobs not yet started. The `Run` moves into the
//! blocking task and back out when the job yields or an online job parks; a parked job
//! holds no worker and no thread. A panic in the solver ends as a `JoinError` here and
//! fails only this job.

use std::sync::Arc;
use std::time::{Duration, Instant};

use tracing::{Instrument, Span, info, info_span, warn};

use crate::ep::{GenerationRecord, Next, Observer, Run};
use crate::error::SolveError;
use crate::model::Problem;
use crate::request::SolverConfig;
use crate::solution::{Solution, Status};

use super::job::Job;
use super::job_state::Outcome;
use super::jobs::Jobs;
use super::slices::Yielding;
use super::workers::{Running, Ticket, Workers};

/// How often a running job refreshes its "best so far" forces: each refresh costs a
/// final-answer evaluation (with its exact reference solve), so not every generation.
const BEST_INTERVAL: Duration = Duration::from_millis(250);

/// A job's EP: not yet built, or built and resumable.
enum Engine {
    Fresh(Box<(Problem, SolverConfig)>),
    Resumed(Box<Run>),
}

/// How a stretch of evolution on the blocking pool ended.
enum Segment {
    Finished(Solution),
    /// Stopped by a cancel. Told apart from the answer's status, which is `infeasible`
    /// rather than `cancelled` when the exact solver proves no grasp holds the load.
    Cancelled(Solution),
    /// An online job converged: here is its EP, to resume with a new load, and its answer.
    Parked(Box<Run>, Solution),
    /// Short work wanted the worker: the EP, to resume once the job has one again.
    Yielded(Box<Run>),
}

/// How a job gets its first worker: admitted already (a new job, refused 503 when
/// the server is full), or waiting for one (a job restored at start, which must run).
pub enum Admission {
    Admitted(Ticket),
    Wait,
}

/// Runs a job to its end in the background.
pub fn spawn(
    jobs: &Arc<Jobs>,
    job: Arc<Job>,
    workers: Workers,
    admission: Admission,
    idle: Duration,
) {
    // A root span: the job outlives the request that created it.
    let span = info_span!(parent: None, "job", id = %job.id, online = job.online);
    let registry = jobs.clone();
    jobs.spawn_runner(
        async move {
            let ticket = match admission {
                Admission::Admitted(ticket) => {
                    info!("job admitted");
                    ticket
                }
                Admission::Wait => workers.admit().await,
            };
            let mut outcome = lifecycle(&job, &workers, ticket, idle).await;
            if !job.is_restored()
                && let Some(reason) = job.replay_failure()
            {
                // A replay that does not meet its log fails, saying why.
                outcome = Outcome::Failed(reason);
            }
            match &outcome {
                Outcome::Finished(solution) => info!(status = ?solution.status, "job done"),
                Outcome::Cancelled(_) => info!("job cancelled"),
                Outcome::Failed(error) => warn!(%error, "job failed"),
            }
            job.finish(outcome);
            registry.retire(&job.id);
        }
        .instrument(span),
    );
}

async fn lifecycle(job: &Arc<Job>, workers: &Workers, ticket: Ticket, idle: Duration) -> Outcome {
    let mut ticket = ticket;
    let mut engine = Engine::Fresh(Box::new((job.problem.clone(), job.config.clone())));
    // The answer of the last convergence: what a parked job returns when it ends.
    let mut last_answer: Option<Solution> = None;
    // Whether the job gave its worker back in the middle of its evolution.
    let mut yielded = false;
    loop {
        let running = if yielded {
            // A cancel now is seen by the observer as soon as the job has its worker
            // back (after the short work ahead of it: milliseconds); it needs one anyway
            // to turn its run into an answer.
            ticket.start().await
        } else {
            tokio::select! {
                biased;
                () = job.cancelled() => {
                    return Outcome::Cancelled(last_answer.map(cancelled));
                }
                running = ticket.start() => running,
            }
        };
        job.set_running();
        let segment_job = job.clone();
        let span = Span::current();
        let segment = super::workers::spawn_solver(move || {
            let _entered = span.enter();
            #[cfg(feature = "test-hooks")]
            running.debug_stall();
            // The worker is held until the solver code really stops, and given back
            // here when short work wants it.
            let segment = evolve(engine, &segment_job, &running);
            let resume = match &segment {
                Ok(Segment::Yielded(_)) => Some(running.yield_slot()),
                _ => None,
            };
            (segment, resume)
        })
        .await;
        let (ep, answer) = match segment {
            Err(join_error) => return Outcome::Failed(panic_message(join_error)),
            Ok((Err(error), _)) => return Outcome::Failed(error.to_string()),
            Ok((Ok(Segment::Cancelled(solution)), _)) => {
                return Outcome::Cancelled(Some(solution));
            }
            Ok((Ok(Segment::Finished(solution)), _)) => return Outcome::Finished(solution),
            Ok((Ok(Segment::Yielded(ep)), resume)) => {
                ticket = resume.expect("a yielded segment comes with its ticket");
                engine = Engine::Resumed(ep);
                yielded = true;
                continue;
            }
            Ok((Ok(Segment::Parked(ep, answer)), _)) => (ep, answer),
        };
        yielded = false;
        info!("job parked");
        ticket = match wait_parked(job, workers, idle).await {
            Wake::Load(ticket) => ticket,
            Wake::Cancelled => {
                return Outcome::Cancelled(Some(cancelled(answer)));
            }
            Wake::Idle => return Outcome::Finished(answer),
        };
        last_answer = Some(answer);
        engine = Engine::Resumed(ep);
    }
}

enum Wake {
    Load(Ticket),
    Cancelled,
    Idle,
}

/// Waits, holding nothing, for a new load, a cancel, or the idle timeout.
async fn wait_parked(job: &Job, workers: &Workers, idle: Duration) -> Wake {
    let deadline = tokio::time::sleep(idle);
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            biased;
            () = job.cancelled() => return Wake::Cancelled,
            () = &mut deadline => return Wake::Idle,
            () = job.load_arrived() => {
                match job.take_wake_ticket() {
                    Some(Some(ticket)) => return Wake::Load(ticket),
                    // A load waits but its admission was superseded: take a place.
                    Some(None) => return Wake::Load(workers.admit().await),
                    // A stale wake-up from a load the EP already took.
                    None => {}
                }
            }
        }
    }
}

/// The blocking part: evolves until the EP stops, the job is cancelled, an online job
/// converges with no new load waiting, or short work wants the worker.
fn evolve(engine: Engine, job: &Job, running: &Running) -> Result<Segment, SolveError> {
    let job_observer = JobObserver {
        job,
        best_refreshed: Instant::now(),
    };
    let mut observer = Yielding::new(job_observer, running);
    let mut run = match engine {
        Engine::Fresh(fresh) => Box::new(Run::from_config_observed(&fresh.0, &fresh.1, &observer)?),
        Engine::Resumed(run) => run,
    };
    loop {
        let status = run.drive(&mut observer)?;
        if observer.yielded() {
            return Ok(Segment::Yielded(run));
        }
        let solution = run.answer(status)?;
        if status == Status::Cancelled {
            return Ok(Segment::Cancelled(solution));
        }
        // A load the grasp cannot hold (proved before the first generation under it)
        // ends its segment like convergence: an online job parks and takes the next.
        if status != Status::Converged && status != Status::Infeasible {
            return Ok(Segment::Finished(solution));
        }
        job.record_converged(&solution, run.generation());
        if !job.online {
            return Ok(Segment::Finished(solution));
        }
        if job.park(run.generation()) {
            return Ok(Segment::Parked(run, solution));
        }
        // A new load arrived while converging: evolve on under it (the observer takes
        // it before the next generation).
    }
}

/// Steers a job's run: before each generation a cancel stops it and a pending load is
/// taken; after each, the record is published and, every `BEST_INTERVAL`, the answer
/// as it stands.
struct JobObserver<'a> {
    job: &'a Job,
    best_refreshed: Instant,
}

impl Observer for JobObserver<'_> {
    fn cancelled(&self) -> bool {
        self.job.is_cancelled()
    }

    fn cancel_signal(&self) -> Option<crate::budget::CancelSignal> {
        Some(self.job.cancel_signal())
    }

    fn before_step(&mut self, run: &Run) -> Next {
        self.job.next_step(run.generation())
    }

    fn after_step(&mut self, run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        self.job.record_progress(record, || {
            run.reference_optimum()
                .map(|optimum| super::history::Answer::of(&optimum))
        });
        if self.best_refreshed.elapsed() >= BEST_INTERVAL {
            // Only the forces and their evidence are kept: the status passed is not shown.
            self.job
                .record_best(&run.answer(Status::Converged)?, record.generation);
            self.best_refreshed = Instant::now();
        }
        Ok(())
    }
}

/// The answer a cancelled job ends with: its last answer marked `cancelled`, except
/// that a proof of infeasibility stays `infeasible` (it holds however the run ended, and
/// a job cancelled while running on such a grasp reports it the same way).
fn cancelled(mut solution: Solution) -> Solution {
    if solution.status != Status::Infeasible {
        solution.status = Status::Cancelled;
    }
    solution
}

/// The message of a solver panic (or of a task that could not complete).
pub fn panic_message(error: tokio::task::JoinError) -> String {
    if !error.is_panic() {
        return "the solver task was stopped".to_owned();
    }
    let payload = error.into_panic();
    let text = payload
        .downcast_ref::<&str>()
        .map(|text| (*text).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned());
    format!("the solver panicked: {text}")
}

/// The server moves a `Run` between the async runner and the blocking pool.
const _: fn() = || {
    fn assert_send<T: Send + 'static>() {}
    assert_send::<Run>();
};

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_solver_panic_becomes_the_jobs_failure_message() {
        let joined =
            tokio::task::spawn_blocking(|| -> u32 { panic!("singular grasp matrix") }).await;
        let message = panic_message(joined.expect_err("the task panicked"));
        assert_eq!(message, "the solver panicked: singular grasp matrix");
    }
}
