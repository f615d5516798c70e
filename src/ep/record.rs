//! What a caller sees of each generation of a run: the record that the solver makes at
//! the end of a step, that [`super::Run::drive`] hands its observer
//! ([`super::Observer::after_step`]) and that the service streams. Plain data in its own
//! file, so that the solver that makes it needs neither the run nor the observer.

use serde::{Deserialize, Serialize};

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
