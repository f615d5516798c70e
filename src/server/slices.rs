//! EP work in slices: a run drives on a worker until it ends or its worker is wanted by
//! short work ([`super::workers::Running::should_yield`]); then it stops between two
//! generations, gives the worker back, and resumes where it stopped once it has one
//! again. The job runner ([`super::runner`]) slices its jobs this way, and
//! [`solve_ep`] the EP solves of `/v1/solve`.

use std::sync::Arc;

use tokio_util::sync::CancellationToken;

use crate::ep::{GenerationRecord, Next, Observer, Run};
use crate::error::SolveError;
use crate::request::Request;
use crate::solution::Solution;

use super::workers::{Running, Ticket};

/// Steers a run like `inner`, and also stops it before a generation when its worker
/// should go to short work: after at least one generation in this slice (so work that
/// yields always progresses), and never in place of a cancel (a cancelled run stops as
/// `inner` says).
pub struct Yielding<'a, O> {
    inner: O,
    running: &'a Running,
    stepped: bool,
    yielded: bool,
}

impl<'a, O: Observer> Yielding<'a, O> {
    pub fn new(inner: O, running: &'a Running) -> Self {
        Yielding {
            inner,
            running,
            stepped: false,
            yielded: false,
        }
    }

    /// Whether the last drive stopped to give the worker back (its status, `cancelled`,
    /// is then not the run's).
    pub fn yielded(&self) -> bool {
        self.yielded
    }
}

impl<O: Observer> Observer for Yielding<'_, O> {
    fn cancelled(&self) -> bool {
        self.inner.cancelled()
    }

    fn cancel_signal(&self) -> Option<crate::budget::CancelSignal> {
        self.inner.cancel_signal()
    }

    fn before_step(&mut self, run: &Run) -> Next {
        // Checked before the inner observer, which may take a pending load: that load
        // stays pending and is taken when the run resumes.
        if self.stepped && !self.inner.cancelled() && self.running.should_yield() {
            self.yielded = true;
            return Next::Stop;
        }
        self.inner.before_step(run)
    }

    fn after_step(&mut self, run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        self.stepped = true;
        self.inner.after_step(run, record)
    }
}

/// Stops an EP run before its next generation, or within one evaluation, once `stop`
/// is cancelled (its `/v1/solve` client has gone).
struct UntilCancelled<'a>(&'a CancellationToken);

impl Observer for UntilCancelled<'_> {
    fn cancelled(&self) -> bool {
        self.0.is_cancelled()
    }

    fn cancel_signal(&self) -> Option<crate::budget::CancelSignal> {
        let stop = self.0.clone();
        Some(crate::budget::CancelSignal::new(move || {
            stop.is_cancelled()
        }))
    }

    fn before_step(&mut self, _run: &Run) -> Next {
        if self.0.is_cancelled() {
            Next::Stop
        } else {
            Next::Continue
        }
    }
}

/// How one slice of a `/v1/solve` EP run ended.
enum Slice {
    Answered(Box<Result<Solution, SolveError>>),
    /// Gave its worker back: the run, and the ticket to resume it with.
    Yielded(Box<Run>, Ticket),
}

/// Solves an EP request on the workers, slice by slice, from `ticket`; `stop` cancelled
/// (the client gone) ends it `cancelled` within one evaluation. A panic in the solver
/// comes back as the `JoinError`.
pub async fn solve_ep(
    ticket: Ticket,
    request: Request,
    stop: CancellationToken,
) -> Result<Result<Solution, SolveError>, tokio::task::JoinError> {
    let request = Arc::new(request);
    let mut ticket = ticket;
    let mut run: Option<Box<Run>> = None;
    loop {
        let running = ticket.start().await;
        let (request, stop) = (request.clone(), stop.clone());
        let resumed = run.take();
        let slice = super::workers::spawn_solver(move || {
            #[cfg(feature = "test-hooks")]
            running.debug_stall();
            let mut observer = Yielding::new(UntilCancelled(&stop), &running);
            let driven = (|| {
                let mut run = match resumed {
                    Some(run) => run,
                    None => Box::new(Run::from_config_observed(
                        &request.problem,
                        &request.solver,
                        &observer,
                    )?),
                };
                let status = run.drive(&mut observer)?;
                Ok((run, status))
            })();
            match driven {
                Ok((run, _)) if observer.yielded() => Slice::Yielded(run, running.yield_slot()),
                // The worker is held until the answer (its exact reference solve) is in.
                Ok((run, status)) => Slice::Answered(Box::new(run.answer(status))),
                Err(error) => Slice::Answered(Box::new(Err(error))),
            }
        })
        .await?;
        match slice {
            Slice::Answered(answer) => return Ok(*answer),
            Slice::Yielded(yielded, resume) => {
                run = Some(yielded);
                ticket = resume;
            }
        }
    }
}
