//! What a caller sees of a run and how it steers one (argmin's `Observer`): the record of
//! every generation, and the [`Observer`] that [`super::Run::drive`] asks before each
//! generation whether to go on, to go on under a new load, or to stop.

use serde::{Deserialize, Serialize};

use super::run::Run;
use crate::budget::CancelSignal;
use crate::error::SolveError;
use crate::model::Load;
use crate::solution::Solution;

/// The progress record of one generation: what the observer sees and the service streams.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    pub generation: u64,
    pub evaluations: u64,
    pub population: usize,
    /// `E` of eq. 9 of the best string (load-scaled units, a pure number); for the dual
    /// encoding, minus the dual function of the best string (negative near the optimum,
    /// and minus half the squared optimal norm, scaled, at it).
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_energy: f64,
    /// `||r||` of the answer as it stands, in the client's force units: the best
    /// feasible string seen under the current load (so its objective norm never rises),
    /// or, before any is feasible, the best string's.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_norm: f64,
    /// `||r_n||` of the same string, in the client's force units.
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub best_normal_norm: f64,
    /// The worst residual of the same string (unbalanced wrench, cone excess, torque
    /// excess) relative to the load's force scale, comparable with
    /// `check::FEASIBILITY_TOLERANCE`: zero to round-off once a feasible string exists.
    /// Before that, for the dual encoding, of the best string's own forces (in the cones
    /// by construction; their unbalanced wrench is the dual's gradient).
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub violation: f64,
    #[serde(serialize_with = "crate::numeric::Saturated::serialize")]
    pub elapsed_ms: f64,
}

/// What an observer tells the run before a generation.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// Run the generation.
    Continue,
    /// Take this load first ([`Run::set_load`]), then run the generation.
    Load(Load),
    /// Take this load with its exact answer already solved ([`Run::set_load_solved`]).
    LoadSolved(Load, Box<Solution>),
    /// Stop now: the run ends `cancelled`.
    Stop,
}

/// Watches a run and steers it between generations. Both methods have defaults, so an
/// observer implements only what it needs; `()` watches nothing, and a closure
/// `FnMut(&GenerationRecord)` sees every record.
pub trait Observer {
    /// Before each generation (also the first, and the first after a resumed
    /// [`Run::drive`]).
    fn before_step(&mut self, _run: &Run) -> Next {
        Next::Continue
    }

    /// Polled inside a generation, between evaluations (see [`crate::ep::interrupt`]):
    /// `true` stops the run within one evaluation, `cancelled`. Must be cheap (an
    /// atomic load); before-step's [`Next::Stop`] remains the way to stop between
    /// generations.
    fn cancelled(&self) -> bool {
        false
    }

    /// The same check as [`Observer::cancelled`], owned and shareable, for work that
    /// cannot borrow the observer (the exact reference solve: Clarabel polls it once per
    /// iteration). `None`: that work is not cancellable.
    fn cancel_signal(&self) -> Option<CancelSignal> {
        None
    }

    /// After each generation, with its record; an error ends the run with it.
    fn after_step(&mut self, _run: &Run, _record: &GenerationRecord) -> Result<(), SolveError> {
        Ok(())
    }
}

impl Observer for () {}

impl<F: FnMut(&GenerationRecord)> Observer for F {
    fn after_step(&mut self, _run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        self(record);
        Ok(())
    }
}
