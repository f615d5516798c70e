//! Newton steps on the dual, under the objective `total` and friction cones: the exact
//! solve's first try, its warm start, and the polish of an interior-point optimum.
//!
//! An interior-point answer certified to a duality gap `g` pins the optimal norm to `g`
//! but the forces only to about `sqrt(g)`: measured before this step, the certified
//! forces of 41 of 900 random grasps differed from Clarabel's by more than 1e-6 relative
//! (up to 2e-5) while their norms agreed to 1e-8. The problem's dual function
//! ([`crate::dual::DualEvaluator`], the one the EP's `dual` encoding evolves) is
//! maximised by the multipliers `y = (lambda, nu)` of the equilibrium and torque rows,
//! and at its maximum the forces `r(y)`, each contact's projection onto its cone, are the
//! optimal forces exactly. Started from the interior-point answer's own multipliers,
//! damped Newton steps on it ([`DualEvaluator::newton_step`]) converge in a few steps to
//! multipliers whose forces balance the load to round-off.
//!
//! The same steps also answer a solve without any interior-point run (`polish_from`,
//! used by `super::certified_from`): on the structured path, first, from the least-norm
//! multipliers `(G G^T)^-1 w` (torque multipliers zero), whose forces `G^T lambda` are the
//! least-norm balancing forces, and the optimum when no cone or limit is active; and on a
//! [`super::Family`], from the optimal multipliers of another load on the same grasp. From
//! the least-norm start they reach the optimum of random grasps in 6 to 8 steps on
//! average (`examples/newton_share.rs`), with their damping capped at a share of the
//! gradient, quadratically at the end. On an infeasible grasp the dual rises without
//! bound: the multipliers grow fourfold a step while the gradient stays the unbalanced
//! load, and the steps give up (`STALL_AFTER`), leaving the proof to the interior-point
//! solver. Every way, the steps must end at the optimum (every moving multiplier's
//! gradient at round-off, or no descent left with it below 1e-12 of the load); otherwise
//! there is no answer of theirs.
//!
//! The polished answer is written back in the program's terms, so that it is judged like
//! any other: `x` the forces, `s = b - A x`, `z` the multipliers on the equilibrium and
//! torque rows and, on each contact's cone rows, whatever makes `P x + A^T z = 0` hold
//! (its 3 x 3 block of `A` is invertible), which is the cone's own multiplier
//! `Pi(v) - v` seen through the rows' scaling. The caller keeps it only if our checks
//! certify it as they would an interior-point answer (residuals, a lower bound from its
//! multipliers by [`crate::certify::lower_bound`], the KKT check), and a polish only if
//! at least as tightly as the interior-point answer it started from.

use std::sync::atomic::{AtomicU64, Ordering};

use super::clarabel::Answer;
use super::multipliers_of;
use super::program::{Cone, ConicProgram};
use crate::budget::{Budget, Interrupted};
use crate::certify::{Multipliers, Scaled};
use crate::dual::{DualEvaluator, DualParts};
use crate::method::Objective;

/// Cold solves (no warm start) the Newton steps answered, and those they left to the
/// interior-point solver, since the process started (every thread).
static COLD_ANSWERED: AtomicU64 = AtomicU64::new(0);
static COLD_DECLINED: AtomicU64 = AtomicU64::new(0);

/// Counts a cold solve's Newton try: answered, or left to the interior-point solver.
pub(super) fn count_cold(answered: bool) {
    let counter = if answered {
        &COLD_ANSWERED
    } else {
        &COLD_DECLINED
    };
    counter.fetch_add(1, Ordering::Relaxed);
}

/// The counts of [`count_cold`]: (answered, declined).
pub(super) fn cold_counts() -> (u64, u64) {
    (
        COLD_ANSWERED.load(Ordering::Relaxed),
        COLD_DECLINED.load(Ordering::Relaxed),
    )
}

/// Newton steps at most: from an interior-point answer a handful suffice; the cap only
/// bounds the cost on a grasp where the steps stall at a kink.
const POLISH_STEPS: usize = 30;
/// From this many steps on, steps whose gradient has not halved over the last
/// `STALL_STEPS` and whose multipliers grew end the try (from the least-norm multipliers of random grasps, 3 to 64
/// contacts, the steps reach the optimum in 6 to 8 on average, at most 13).
const STALL_AFTER: usize = 8;
const STALL_STEPS: usize = 4;
/// ... while the multipliers grew more than this many times over them (the string's
/// largest entry).
const STALL_GROWTH: f64 = 4.0;
/// The relative gradient (`DualEvaluator::newton_stationarity`) at which steps that no
/// longer lower the energy still count as the optimum reached.
const POLISH_STATIONARY: f64 = 1e-12;
/// A torque multiplier below this share of the largest multiplier starts at zero.
const INACTIVE_MULTIPLIER: f64 = 1e-8;

/// The polished answer to `program` (a main program, friction cones, objective `total`,
/// in the units of `scaled`: the same frame, so that round-off means the same in both),
/// or `None` when there is nothing to polish or the steps do not reach the optimum: the
/// answer not solved, a contact without friction (its cone has no interior to project
/// onto), multipliers that are not finite.
pub(super) fn polish(
    program: &ConicProgram,
    answer: &Answer,
    scaled: &Scaled,
    budget: &Budget,
) -> Option<Answer> {
    if !answer.is_solved() {
        return None;
    }
    let start = multipliers_of(&answer.z, scaled.torque_row_count(), 1.0);
    // Stopped by the budget: the interior-point answer stands as it is.
    let Polished { x, s, z, .. } = polish_from(program, Some(&start), scaled, budget).ok()??;
    Some(Answer {
        status: answer.status,
        x,
        s,
        z,
        iterations: answer.iterations,
        solver_seconds: answer.solver_seconds,
    })
}

/// The optimal point Newton steps on the dual reached, in the program's terms.
pub(super) struct Polished {
    pub(super) x: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) z: Vec<f64>,
    /// The Newton steps taken.
    pub(super) steps: usize,
}

impl Polished {
    /// The point as a solved answer of its own: the steps as its iterations, `seconds`
    /// (the steps' time) as the conic solve's.
    pub(super) fn into_answer(self, seconds: f64) -> Answer {
        Answer {
            status: ::clarabel::solver::SolverStatus::Solved,
            x: self.x,
            s: self.s,
            z: self.z,
            iterations: self.steps as u64,
            solver_seconds: seconds,
        }
    }
}

/// Newton steps on the dual of `program` (its units those of `scaled`) from the
/// multipliers `start`, or from the least-norm multipliers `(G G^T)^-1 w` (torque
/// multipliers zero) without one; the optimal point in the program's terms, or `None`
/// when the program is not one the dual describes or the steps do not end at the
/// optimum to round-off (see the module); an error when `budget` runs out first.
pub(super) fn polish_from(
    program: &ConicProgram,
    start: Option<&Multipliers>,
    scaled: &Scaled,
    budget: &Budget,
) -> Result<Option<Polished>, Interrupted> {
    match dual_of(program, scaled) {
        Some(mut dual) => polish_on(&mut dual, program, start, budget),
        None => Ok(None),
    }
}

/// The dual of `program` (a main program under friction cones and objective `total`, in
/// the units of `scaled`), or `None` when `program` is not of that form or a contact has
/// no friction (its cone has no interior to project onto).
pub(super) fn dual_of(program: &ConicProgram, scaled: &Scaled) -> Option<DualEvaluator> {
    let inverse_mu = scaled.inverse_mu();
    if inverse_mu
        .iter()
        .flatten()
        .any(|inverse| !(inverse.is_finite() && *inverse > 0.0))
    {
        return None;
    }
    let torque_rows = scaled.torque_rows();
    let contacts = inverse_mu.len();
    // The rows: 6 equilibrium, 2 per torque row (upper, lower), 3 per contact's cone.
    let nonnegative = 2 * torque_rows.len();
    let expected_cones = 1 + usize::from(nonnegative > 0) + contacts;
    let cones_are_the_contacts = program.cones[program.cones.len().saturating_sub(contacts)..]
        .iter()
        .all(|cone| *cone == Cone::SecondOrder(3));
    if program.q.len() != 3 * contacts
        || program.cones.len() != expected_cones
        || !cones_are_the_contacts
        || program.cones.first() != Some(&Cone::Zero(6))
        || program.b.len() != 6 + nonnegative + 3 * contacts
    {
        return None;
    }
    let grasp = scaled.grasp_matrix();
    let bounds: Vec<(f64, f64)> = torque_rows
        .iter()
        .map(|row| (row.lower, row.upper))
        .collect();
    let parts = DualParts {
        grasp: &grasp,
        torque_rows,
        torque_bounds: bounds,
        inverse_mu: &inverse_mu,
    };
    Some(DualEvaluator::from_parts(
        parts,
        scaled.wrench(),
        Objective::Total,
    ))
}

/// [`polish_from`] on `dual`, the dual of `program` ([`dual_of`], its wrench the
/// program's): kept by the caller, so that a family's next load on the grasp reuses it.
pub(super) fn polish_on(
    dual: &mut DualEvaluator,
    program: &ConicProgram,
    start: Option<&Multipliers>,
    budget: &Budget,
) -> Result<Option<Polished>, Interrupted> {
    // (The budget is polled before each step.)
    let mut interrupted = None;
    let polished = steps_from(dual, program, start, budget, &mut interrupted);
    match interrupted {
        Some(why) => Err(why),
        None => Ok(polished),
    }
}

/// [`polish_on`]'s work; `None` with `interrupted` set when the budget runs out.
fn steps_from(
    dual: &mut DualEvaluator,
    program: &ConicProgram,
    start: Option<&Multipliers>,
    budget: &Budget,
    interrupted: &mut Option<Interrupted>,
) -> Option<Polished> {
    let contacts = dual.contacts();
    let nonnegative = 2 * (dual.dimension() - 6);
    // A string holds each torque multiplier as `z` with `nu = z |z|`. An inactive limit's
    // multiplier ends an interior-point run at the gap's size, not at zero; the Newton
    // step moves a multiplier on its side of zero and holds one at zero while its limit
    // is not exceeded, so it starts from zero.
    let mut string: Vec<f64> = match start {
        None => dual.least_norm_start(),
        Some(multipliers) => {
            let size = multipliers
                .wrench
                .iter()
                .chain(&multipliers.torque)
                .fold(1.0_f64, |acc, value| acc.max(value.abs()));
            multipliers
                .wrench
                .iter()
                .copied()
                .chain(multipliers.torque.iter().map(|&nu| {
                    if nu.abs() <= INACTIVE_MULTIPLIER * size {
                        0.0
                    } else {
                        nu.signum() * nu.abs().sqrt()
                    }
                }))
                .collect()
        }
    };
    if string.len() != dual.dimension() || !string.iter().all(|value| value.is_finite()) {
        return None;
    }
    let mut energy = f64::INFINITY;
    let mut evaluations = 0;
    let mut at_optimum = false;
    let mut stopped = false;
    let mut steps = 0;
    // The stationarity after each of the last STALL_STEPS steps.
    let mut history = [(f64::INFINITY, f64::INFINITY); STALL_STEPS];
    for _ in 0..POLISH_STEPS {
        // A step of a large grasp costs milliseconds (256 contacts of 32 joints: about
        // 1 ms): the budget is polled before each.
        if let Err(why) = budget.poll() {
            *interrupted = Some(why);
            return None;
        }
        match dual.newton_step(&mut string, energy, &mut evaluations) {
            Some(lower) => {
                energy = lower;
                steps += 1;
                // Near the optimum the steps converge quadratically. A gradient that
                // has not halved in STALL_STEPS steps, this late, while the multipliers
                // keep growing, is the dual rising without bound (measured on
                // infeasible grasps: the multipliers grow fourfold a step, the gradient
                // stays the unbalanced load): the interior-point solver proves it.
                let stationarity = dual.newton_stationarity();
                let size = string
                    .iter()
                    .fold(0.0_f64, |acc, value| acc.max(value.abs()));
                let (earlier_stationarity, earlier_size) = history[steps % STALL_STEPS];
                if steps >= STALL_AFTER
                    && stationarity > 0.5 * earlier_stationarity
                    && size > STALL_GROWTH * earlier_size
                {
                    return None;
                }
                history[steps % STALL_STEPS] = (stationarity, size);
            }
            None => {
                // At the optimum, or stopped where the energy's changes are round-off
                // with the forces balanced to 1e-12 of the load's size.
                at_optimum =
                    dual.newton_at_optimum() || dual.newton_stationarity() <= POLISH_STATIONARY;
                stopped = true;
                break;
            }
        }
    }
    if !stopped {
        // Every step taken (the last ones level steps at round-off, say): judged by where
        // the last one started, which the point reached can only improve on.
        at_optimum = dual.newton_stationarity() <= POLISH_STATIONARY;
    }
    if !at_optimum {
        // Stopped short (no descent seen, a failed factorisation, the cap):
        // the forces of these multipliers need not balance the load.
        return None;
    }
    // (Usually the last string evaluated: the step that found it optimal reused it.)
    dual.evaluate_unless_last(&string);
    // Back to the program (in the same units): the forces, the multipliers.
    let x: Vec<f64> = dual.forces().to_vec();
    let mut z = vec![0.0; program.b.len()];
    for row in 0..6 {
        z[row] = -string[row];
    }
    for (k, value) in string[6..].iter().enumerate() {
        let nu = value * value.abs();
        z[6 + 2 * k] = nu.max(0.0);
        z[7 + 2 * k] = (-nu).max(0.0);
    }
    // What the cone rows must supply: -(P x + A_rest^T z_rest), column by column.
    let cone_start = 6 + nonnegative;
    let mut need: Vec<f64> = program.q.iter().map(|q| -q).collect();
    for &(row, column, value) in &program.p.entries {
        need[row] -= value * x[column];
    }
    let mut blocks = vec![[0.0; 9]; contacts];
    for &(row, column, value) in &program.a.entries {
        if row < cone_start {
            need[column] -= value * z[row];
        } else {
            // A cone row touches its own contact's three columns only.
            let contact = (row - cone_start) / 3;
            let local = column.checked_sub(3 * contact).filter(|local| *local < 3)?;
            blocks[contact][3 * ((row - cone_start) % 3) + local] = value;
        }
    }
    for (contact, block) in blocks.iter().enumerate() {
        // Solve block^T z_c = need_c (block: rows = cone rows, columns = forces).
        let rows = cone_start + 3 * contact..cone_start + 3 * contact + 3;
        let need = [
            need[3 * contact],
            need[3 * contact + 1],
            need[3 * contact + 2],
        ];
        let diagonal = [1, 2, 3, 5, 6, 7].iter().all(|&at| block[at] == 0.0);
        if diagonal && [0, 4, 8].iter().all(|&at| block[at] != 0.0) {
            // The main program's cone rows scale each force component alone (`A`'s
            // block is diagonal): what the LU below computes there, without it.
            for (k, row) in rows.enumerate() {
                z[row] = need[k] / block[4 * k];
            }
            continue;
        }
        let matrix = nalgebra::Matrix3::from_row_slice(block).transpose();
        let solved = matrix.lu().solve(&nalgebra::Vector3::from(need))?;
        z[rows].copy_from_slice(solved.as_slice());
    }
    let mut s = program.b.clone();
    for &(row, column, value) in &program.a.entries {
        s[row] -= value * x[column];
    }
    if !x.iter().chain(&s).chain(&z).all(|value| value.is_finite()) {
        return None;
    }
    Some(Polished { x, s, z, steps })
}
