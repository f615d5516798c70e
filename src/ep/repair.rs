//! The final repair: turns the run's best strings into an answer that satisfies every
//! cone and torque limit, never with a larger norm than the best feasible string seen.
//!
//! It uses nothing but what the EP found. The feasible set is convex in string space (the
//! forces are affine in the string, cones and torque limits are convex), so the segment
//! from the best feasible string `a` towards any better but infeasible string `b` stays
//! feasible up to one crossing point `t*`. A bisection on `t` finds the last feasible
//! point, `a + t (b - a)` with `t <= t*`, judged by the evaluator's strict test (no slack
//! at all). Among those points and `a` itself the smallest norm is returned, so the
//! answer is never worse than `a`.

use super::affine::{Evaluator, Score};
use super::interrupt::Interrupt;

/// Bisection steps on `t in [0, 1]`: enough to resolve `t` to double precision.
const BISECTION_STEPS: usize = 60;

/// Repairs towards each of `candidates` from `anchor` (feasible, scored `anchor_score`);
/// returns the best string found and its score. `buffer` and `best` must hold a string.
/// `interrupt` is polled before every evaluation: once it fires, the best found so far is
/// returned (at worst the anchor itself, which is feasible).
pub fn repair<'a>(
    interrupt: &Interrupt,
    evaluator: &mut Evaluator,
    anchor: &[f64],
    anchor_score: Score,
    candidates: impl Iterator<Item = &'a [f64]>,
    buffer: &mut [f64],
    best: &mut [f64],
) -> Score {
    best.copy_from_slice(anchor);
    let mut best_score = anchor_score;
    for candidate in candidates {
        if interrupt.poll().is_err() {
            break;
        }
        let candidate_score = evaluator.evaluate(candidate);
        if candidate_score.objective >= best_score.objective {
            continue;
        }
        if candidate_score.feasible {
            best.copy_from_slice(candidate);
            best_score = candidate_score;
            continue;
        }
        let (mut feasible_t, mut infeasible_t) = (0.0_f64, 1.0_f64);
        let mut feasible_score = anchor_score;
        for _ in 0..BISECTION_STEPS {
            if interrupt.poll().is_err() {
                break;
            }
            let t = 0.5 * (feasible_t + infeasible_t);
            blend(anchor, candidate, t, buffer);
            let score = evaluator.evaluate(buffer);
            if score.feasible {
                feasible_t = t;
                feasible_score = score;
            } else {
                infeasible_t = t;
            }
        }
        if feasible_t > 0.0 && feasible_score.objective < best_score.objective {
            blend(anchor, candidate, feasible_t, best);
            best_score = feasible_score;
        }
    }
    best_score
}

fn blend(from: &[f64], to: &[f64], t: f64, out: &mut [f64]) {
    for ((value, a), b) in out.iter_mut().zip(from).zip(to) {
        *value = a + t * (b - a);
    }
}
