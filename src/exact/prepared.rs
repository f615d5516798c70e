//! A grasp prepared for its next load: the main program, the scaled data and the dual of
//! the last optimum a [`super::family::Family`] found on it by Newton steps, kept so that a solve
//! of another load on the same grasp (Boyd and Wegbreit's family of related force
//! problems: an online job's new load, a `worst_case` list) builds none of them again.
//!
//! What a load changes: written in the same frame (the grasp's centre and length, which
//! depend on its contacts alone, and the same force unit), the main program of another
//! load differs from the kept one in the six equilibrium rows of `b` only (the torque
//! rows' bounds are over the force unit, the cone rows' are zero), the scaled data in
//! their wrench only, and the dual in its wrench only, whose last evaluation (at the
//! last optimum's multipliers, the warm start) stays valid with its energy moved
//! ([`DualEvaluator::move_wrench`]). So the kept frame's force unit is kept too, while
//! the new load's own force scale is within [`FORCE_RATIO`] of it: a program in a force
//! unit other than its frame's is as valid (the refined frame of `super::stages::certified_from`
//! is one), the certificate says which unit its program is in, and the judgement of the
//! answer is against the new load's own scales, as a cold solve's: its residuals, its
//! gap, and its KKT residual with the point and `b` rewritten in the load's own force
//! unit (`super::certificate::kkt_violation_in`). The Newton steps judge their gradient against the
//! new load's force scale in the kept units too (`force_scale` of
//! [`DualEvaluator::move_wrench`]).

use std::sync::Arc;

use super::program::ConicProgram;
use crate::certify::Scaled;
use crate::dual::DualEvaluator;
use crate::model::Problem;
use crate::scale::Frame;

/// How far the new load's force scale may be from the kept frame's force unit (either
/// way) for the kept program to be reused: the scaled wrench then stays within this of
/// unit size, as well conditioned as a program in the load's own frame.
const FORCE_RATIO: f64 = 4.0;

/// See the module.
#[derive(Debug, Clone)]
pub(crate) struct PreparedGrasp {
    /// The frame the program, the scaled data and the dual are written in.
    pub(super) frame: Frame,
    /// Shared with the last answer's certificate (copied when that is still held as the
    /// next load is written in).
    pub(super) program: Arc<ConicProgram>,
    pub(super) scaled: Scaled,
    pub(super) dual: DualEvaluator,
    /// The frame's length is its contacts' spread, so that another load's frame is
    /// [`Frame::for_load`] (else it is sought from the problem, [`Frame::of`]).
    length_is_spread: bool,
}

impl PreparedGrasp {
    /// The grasp of `problem` whose main program in `frame` (the problem's own),
    /// scaled data and dual are these.
    pub(super) fn new(
        problem: &Problem,
        frame: Frame,
        program: Arc<ConicProgram>,
        scaled: Scaled,
        dual: DualEvaluator,
    ) -> PreparedGrasp {
        PreparedGrasp {
            frame,
            program,
            scaled,
            dual,
            length_is_spread: frame.length_is_spread(problem),
        }
    }

    /// Moves the kept grasp to `problem`'s load, when `problem` is the kept grasp (the
    /// caller has compared its contacts) and its own frame has the kept centre and
    /// length and a force scale within [`FORCE_RATIO`] of the kept unit: that frame, by
    /// which its answer is judged; `None` (nothing changed) otherwise.
    pub(super) fn set_load(&mut self, problem: &Problem) -> Option<Frame> {
        let own = if self.length_is_spread {
            self.frame.for_load(problem.load())
        } else {
            Frame::of(problem)
        };
        let ratio = own.force / self.frame.force;
        let same_frame = own.centre == self.frame.centre
            && own.length == self.frame.length
            && (1.0 / FORCE_RATIO..=FORCE_RATIO).contains(&ratio);
        if !same_frame {
            return None;
        }
        let wrench = self.frame.scaled_wrench(problem.load());
        if !wrench.iter().all(|value| value.is_finite()) {
            return None;
        }
        Arc::make_mut(&mut self.program).b[..6].copy_from_slice(&wrench);
        self.scaled.set_load(problem.load());
        self.dual.move_wrench(wrench, ratio);
        Some(own)
    }
}
