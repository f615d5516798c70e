//! What an exact answer must prove: the gap of an `optimal` claim and the force bound of
//! an `infeasible` one (the measures hold their own proofs to the same bound).

/// `optimal` needs the certified lower bound on the objective's norm within this
/// fraction of the larger of the answer's norm and the load's force scale: a relative
/// gap for optima of the load's size or larger, an absolute one (in units of the load)
/// for optima far smaller than the load, whose relative accuracy an interior-point
/// method cannot promise.
pub const OPTIMALITY_GAP: f64 = 1e-7;

/// `infeasible` needs a Farkas certificate that rules out every grasp whose contact
/// forces are at most this multiple of the load's force scale (an exact certificate
/// rules out every grasp).
pub const INFEASIBILITY_FORCE_BOUND: f64 = 1e8;
