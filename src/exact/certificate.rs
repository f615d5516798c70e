//! The primal-dual answer to an exact solve's main program (its [`Certificate`]), the
//! notes it carries, and its KKT check: how far its point is from the optimality
//! conditions of the program, the gate a structured or Newton answer must pass.

use std::sync::Arc;

use super::program::{Cone, ConicProgram};
use crate::numeric::stable_norm;
use crate::solution::Stage;

/// The primal-dual answer to the main program, from the Newton steps on the dual, the
/// structured interior-point solver or Clarabel (`solver`, `notes`): the evidence of
/// optimality.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// The main program the answer solves (shared with a [`Family`](super::family::Family)'s grasp prepared for
    /// its next load, which writes a copy if this one is still held).
    pub program: Arc<ConicProgram>,
    pub status: String,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    /// The force unit of `x`: world forces are `force_unit` times the scaled ones.
    pub force_unit: f64,
    /// The conic solver's own time, in seconds (for measuring our overhead around it): the
    /// interior-point run's, or the Newton steps' when they answered.
    pub solver_seconds: f64,
    /// The stage of the solve that answered: the Newton steps on the dual (cold, warm, or
    /// on a prepared grasp), an interior-point run (tight, standard, in the refined
    /// frame), an interior-point optimum polished by Newton steps, or the closest grasp
    /// when no optimum was accepted.
    pub stage: Stage,
    /// Which path's answer this is: [`ConicSolver::Structured`] also for an answer of the
    /// Newton steps on the dual ([`Certificate::stage`] says which stage).
    pub solver: ConicSolver,
    /// What departed from the interior-point path: an answer of the Newton steps from the
    /// least-norm multipliers ([`NEWTON_NOTE`]) or from a warm start ([`WARM_NOTE`], with
    /// [`PREPARED_NOTE`] when it ran on a family's prepared grasp),
    /// each program the structured solver handed to Clarabel (outside its class, or not
    /// solved), and a whole solve it did not certify.
    pub notes: Vec<String>,
}

/// The conic solver behind an exact answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConicSolver {
    /// The structured path, the default: Newton steps on the dual first (objective
    /// `total`, cones; cold or warm, their answers named so too), the structure-exploiting
    /// interior-point method (`structured`), and Clarabel for any program it hands on and
    /// for any solve it does not certify.
    Structured,
    /// Clarabel alone: the reference the tests compare with.
    Clarabel,
}

/// The note a certificate carries when its answer came from a warm start.
pub const WARM_NOTE: &str = "warm start: Newton steps on the dual from another load's optimal multipliers, no \
     interior-point run";

/// The note a certificate carries, after [`WARM_NOTE`], when its warm start ran on the
/// grasp a [`Family`](super::family::Family) kept prepared for another load (`prepared`): no program built.
pub const PREPARED_NOTE: &str = "prepared grasp: the family's program, scaled data and dual of this grasp, \
     with the new load written in";

/// The note a certificate carries when its answer came from Newton steps on the dual
/// from the least-norm multipliers (the structured path's first try).
pub const NEWTON_NOTE: &str = "dual Newton: Newton steps on the dual from the least-norm multipliers, no \
     interior-point run";

/// The largest relative KKT residual the structured solver's optimum may have: a tenth
/// of what the tests accept of any exact answer (Clarabel's are far below it).
pub(super) const MAX_KKT_VIOLATION: f64 = 1e-9;

/// The largest of the KKT residuals of a certificate's primal-dual point, each relative
/// to `1 + |x| + |z| + |b|` (the largest entries): stationarity `P x + q + A^T z`,
/// primal feasibility `A x + s - b`, complementarity `s . z` (over the scale squared),
/// and the distance of `s` and `z` outside their cones (the zero cone's `s` must vanish,
/// its `z` is free).
pub(super) fn kkt_violation(certificate: &Certificate) -> f64 {
    kkt_violation_of(
        &certificate.program,
        &certificate.x,
        &certificate.s,
        &certificate.z,
    )
}

/// [`kkt_violation`] of the point `(x, s, z)` of `program`.
pub(super) fn kkt_violation_of(program: &ConicProgram, x: &[f64], s: &[f64], z: &[f64]) -> f64 {
    kkt_violation_in(program, x, s, z, 1.0)
}

/// [`kkt_violation_of`] with the point and `b` in a force unit `1 / unit` times the
/// program's (`x`, `s`, `z` and `b` each times `unit`; `q` as it is, zero in every main
/// program): the residuals a program in the problem's own frame would have, for a point
/// of one written in another load's frame (`on_prepared`). With `unit` 1, the program's
/// own residuals exactly.
pub(super) fn kkt_violation_in(
    program: &ConicProgram,
    x: &[f64],
    s: &[f64],
    z: &[f64],
    unit: f64,
) -> f64 {
    if x.len() != program.a.ncols || s.len() != program.a.nrows || z.len() != s.len() {
        return f64::INFINITY;
    }
    let largest = |v: &[f64]| v.iter().fold(0.0_f64, |acc, value| acc.max(value.abs()));
    let scale = 1.0 + unit * largest(x) + unit * largest(z) + unit * largest(&program.b);
    let mut stationarity = program.q.clone();
    for &(row, column, value) in &program.p.entries {
        stationarity[row] += value * (unit * x[column]);
    }
    let mut primal: Vec<f64> = s
        .iter()
        .zip(&program.b)
        .map(|(s, b)| unit * s - unit * b)
        .collect();
    for &(row, column, value) in &program.a.entries {
        stationarity[column] += value * (unit * z[row]);
        primal[row] += value * (unit * x[column]);
    }
    let complementarity = s
        .iter()
        .zip(z)
        .map(|(s, z)| (unit * s) * (unit * z))
        .sum::<f64>()
        .abs();
    let mut outside: f64 = 0.0;
    let mut row = 0;
    for cone in &program.cones {
        let rows = row..row + cone.dimension();
        match cone {
            Cone::Zero(_) => outside = outside.max(largest(&s[rows.clone()])),
            Cone::Nonnegative(_) => {
                for index in rows.clone() {
                    outside = outside.max(-s[index]).max(-z[index]);
                }
            }
            Cone::SecondOrder(_) => {
                for vector in [s, z] {
                    let tail = stable_norm(vector[row + 1..rows.end].iter().copied());
                    outside = outside.max(tail - vector[row]);
                }
            }
        }
        row = rows.end;
    }
    // (Each cone's excess is linear in `s` and `z`.)
    let outside = unit * outside;
    let worst = (largest(&stationarity) / scale)
        .max(largest(&primal) / scale)
        .max(complementarity / (scale * scale))
        .max(outside / scale);
    if worst.is_nan() { f64::INFINITY } else { worst }
}
