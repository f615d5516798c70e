//! Stopping a run inside a generation. [`super::Run`] owns the clock and the limits; it
//! hands the [`super::Solver`] an [`Interrupt`]: the current segment's deadline and the
//! observer's cheap cancellation check ([`super::Observer::cancelled`], seen here only as
//! a [`Cancellation`], so that this file, which the solver and its strategies use, knows
//! nothing of the observer or of the run it watches). The solver polls
//! it before every offspring (or re-)evaluation and between the rows of any long
//! per-generation linear algebra (the CMA-ES covariance update), so a run stops within one
//! evaluation of its deadline or of a cancel, however long its generation is.
//!
//! An interrupted generation is abandoned, not half-applied: the offspring already
//! evaluated stay in the (re-sorted) population, and the best feasible string they gave
//! is kept, but the CMA-ES keeps the state of the last complete generation (its update
//! is computed aside and committed only whole). The run therefore still answers
//! ([`super::Run::answer`]). A run that is not interrupted does exactly what it did
//! before: the polls read the clock and the flag and change nothing.

use std::time::Instant;

/// Why a generation stopped early (the time limit, or the observer).
pub use crate::budget::Interrupted;

/// A cheap check that the work should stop (an atomic load). Every [`super::Observer`]
/// is one, through its [`super::Observer::cancelled`].
pub trait Cancellation {
    fn stop_requested(&self) -> bool;
}

/// What a solver polls inside a generation: a deadline and a cancellation check.
#[derive(Clone, Copy)]
pub struct Interrupt<'a> {
    deadline: Option<Instant>,
    observer: Option<&'a dyn Cancellation>,
}

impl std::fmt::Debug for Interrupt<'_> {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("Interrupt")
            .field("deadline", &self.deadline)
            .field("observer", &self.observer.is_some())
            .finish()
    }
}

impl<'a> Interrupt<'a> {
    /// Never interrupts (benchmarks and hand-stepped runs).
    pub const NEVER: Interrupt<'static> = Interrupt {
        deadline: None,
        observer: None,
    };

    pub fn new(deadline: Option<Instant>, observer: Option<&'a dyn Cancellation>) -> Interrupt<'a> {
        Interrupt { deadline, observer }
    }

    /// Whether to stop now, and why. Cheap: a clock read and the observer's check.
    pub fn poll(&self) -> Result<(), Interrupted> {
        if let Some(observer) = self.observer
            && observer.stop_requested()
        {
            return Err(Interrupted::Cancelled);
        }
        if let Some(deadline) = self.deadline
            && Instant::now() >= deadline
        {
            return Err(Interrupted::Deadline);
        }
        Ok(())
    }
}
