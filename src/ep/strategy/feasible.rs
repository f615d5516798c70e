//! The score of a string of a feasible encoding (the paper's or the null-space one),
//! shared by both strategies.

use crate::ep::affine::Score;
use crate::ep::state::Core;

/// Scores a string of the feasible encoding (paper's or null-space), counts it, and
/// keeps it if it is the best feasible one yet. With an anchor (null-space only) the
/// string is first pulled inside; without one, `searching` (null-space) scores how deep
/// inside the feasible set it is, and otherwise (the paper's) it is scored by eq. 9.
pub(super) fn evaluate_feasible_encoding(core: &mut Core, index: usize, searching: bool) {
    let weights = core.settings.weights;
    let (string, slot) = core.population.string_and_score_mut(index);
    let mut score = match &core.anchor {
        Some(anchor) => {
            let score = core.evaluator.pull_inside(anchor, string);
            Score {
                energy: weights.k1 * score.objective + weights.k2 * score.unbalanced,
                ..score
            }
        }
        None if searching => {
            // The eq. 9 penalties (the norm term left out) lead every violated
            // constraint inside at once; the worst signed excess added to them keeps
            // pushing deeper once none is violated.
            let score = core.evaluator.evaluate(string);
            Score {
                energy: score.energy - weights.k1 * score.objective + score.margin,
                ..score
            }
        }
        None => core.evaluator.evaluate(string),
    };
    if !score.energy.is_finite() {
        score.energy = f64::MAX;
    }
    *slot = score;
    core.evaluations += 1;
    core.feasible.offer(string, score);
}
