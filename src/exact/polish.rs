//! Newton steps on the dual, under the objective `total` and friction cones: the exact
//! solve's first try, its warm start, and the polish of an interior-point optimum. Every
//! contact law the cone model has takes part: point contacts, soft fingers (their
//! torsion a fourth component of the dual's force, `t = tau_n / (F L)`, as the program
//! writes it), frictionless contacts (the normal alone) and normal-force caps (rows of
//! the dual beside the joint-torque limits, `crate::dual`'s `law`).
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
//! used by `super::stages::certified_from`): on the structured path, first, from the least-norm
//! multipliers `(G G^T)^-1 w` (torque multipliers zero), whose forces `G^T lambda` are the
//! least-norm balancing forces, and the optimum when no cone or limit is active; and on a
//! [`super::family::Family`], from the optimal multipliers of another load on the same grasp. From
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
//! (its square block of `A`, 3 x 3 or a soft finger's 4 x 4 over its forces and its
//! torsion, is invertible), which is the cone's own multiplier `Pi(v) - v` seen through
//! the rows' scaling; a frictionless contact's rows are its pushing row `-r_n <= 0` and
//! its two no-slip rows, whose multipliers the same block gives. The caller keeps it only if our checks
//! certify it as they would an interior-point answer (residuals, a lower bound from its
//! multipliers by [`crate::certify::lower_bound`], the KKT check), and a polish only if
//! at least as tightly as the interior-point answer it started from.

use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::DMatrix;

use super::clarabel::Answer;
use super::multipliers::multipliers_with_limits;
use super::program::{Cone, ConicProgram};
use crate::budget::{Budget, Interrupted};
use crate::certify::{Multipliers, Scaled};
use crate::dual::{DualEvaluator, DualLaw, DualParts, MAX_COMPONENTS};
use crate::grasp::TorqueRow;
use crate::method::Objective;
use crate::model::Problem;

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

/// The polished answer to `program` (`problem`'s main program, friction cones, objective
/// `total`, in the units of `scaled`: the same frame, so that round-off means the same
/// in both), or `None` when there is nothing to polish or the steps do not reach the
/// optimum: the answer not solved, multipliers that are not finite.
pub(super) fn polish(
    problem: &Problem,
    program: &ConicProgram,
    answer: &Answer,
    scaled: &Scaled,
    budget: &Budget,
) -> Option<Answer> {
    if !answer.is_solved() {
        return None;
    }
    let start = multipliers_with_limits(&answer.z, scaled, 1.0);
    // Stopped by the budget: the interior-point answer stands as it is.
    let Polished { x, s, z, .. } =
        polish_from(problem, program, Some(&start), scaled, budget).ok()??;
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

/// Newton steps on the dual of `program` (`problem`'s, its units those of `scaled`)
/// from the multipliers `start`, or from the least-norm multipliers `(G G^T)^-1 w`
/// (torque multipliers zero) without one; the optimal point in the program's terms, or
/// `None` when the program is not one the dual describes or the steps do not end at the
/// optimum to round-off (see the module); an error when `budget` runs out first.
pub(super) fn polish_from(
    problem: &Problem,
    program: &ConicProgram,
    start: Option<&Multipliers>,
    scaled: &Scaled,
    budget: &Budget,
) -> Result<Option<Polished>, Interrupted> {
    match dual_of(problem, program, scaled) {
        Some(mut dual) => polish_on(&mut dual, program, start, budget),
        None => Ok(None),
    }
}

/// The dual of `program` (`problem`'s main program under friction cones and objective
/// `total`, in the units of `scaled`), or `None` when `program` is not of that form or a
/// coefficient is not a finite number > 0.
///
/// Each contact's law in the frame of `scaled`: a point contact's cone, a soft finger's
/// with its torsional coefficient `gamma / L` (its torsion `t` the program's torsion
/// column, its grasp-matrix column `(0; n)`: its moment over `L`), a frictionless
/// contact's ray (the normal column alone); each normal-force cap a row `0 <= r_n <= F`
/// after the joint-torque rows, `F` over the force unit as the program writes it.
pub(super) fn dual_of(
    problem: &Problem,
    program: &ConicProgram,
    scaled: &Scaled,
) -> Option<DualEvaluator> {
    let contacts = problem.contacts();
    let inverse_mu = scaled.inverse_mu();
    if inverse_mu.len() != contacts.len() {
        return None;
    }
    let mut laws = Vec::with_capacity(contacts.len());
    for (contact, inverse) in contacts.iter().zip(&inverse_mu) {
        if contact.friction().is_frictionless() {
            laws.push(DualLaw::Frictionless);
            continue;
        }
        if !inverse
            .iter()
            .all(|inverse| inverse.is_finite() && *inverse > 0.0)
        {
            return None;
        }
        // The coefficients as the dual was always given them, `1 / (1 / mu)`: a point
        // contact's steps are the arithmetic of before, bit for bit.
        let mu = [1.0 / inverse[0], 1.0 / inverse[1]];
        let torsion = if contact.is_soft() {
            let torsion = contact.torsional_friction() / scaled.frame.length;
            if !(torsion.is_finite() && torsion > 0.0) {
                return None;
            }
            torsion
        } else {
            0.0
        };
        laws.push(DualLaw::of(mu, torsion));
    }
    let mut rows: Vec<TorqueRow> = scaled.torque_rows().to_vec();
    let joint_rows = rows.len();
    for (index, contact) in contacts.iter().enumerate() {
        if let Some(max) = contact.max_normal_force() {
            rows.push(TorqueRow {
                contact: index,
                row: [1.0, 0.0, 0.0],
                lower: 0.0,
                upper: max / scaled.frame.force,
            });
        }
    }
    let limits = rows.len() - joint_rows;
    if !program_matches(program, &laws, joint_rows, limits) {
        return None;
    }
    // `G` stacked by the laws: a point contact's 3 columns, a soft finger's with its
    // torsion's `(0; n)`, a frictionless contact's normal column alone.
    let full = scaled.grasp_matrix();
    let components: usize = laws.iter().map(DualLaw::dimension).sum();
    let mut grasp = DMatrix::zeros(6, components);
    let mut at = 0;
    for (index, law) in laws.iter().enumerate() {
        for component in 0..law.dimension().min(3) {
            grasp.set_column(at + component, &full.column(3 * index + component));
        }
        if let DualLaw::Soft(_) = law {
            for row in 0..3 {
                grasp[(row + 3, at + 3)] = full[(row, 3 * index)];
            }
        }
        at += law.dimension();
    }
    let bounds: Vec<(f64, f64)> = rows.iter().map(|row| (row.lower, row.upper)).collect();
    let parts = DualParts {
        grasp: &grasp,
        torque_rows: &rows,
        torque_bounds: bounds,
        laws,
    };
    Some(DualEvaluator::from_parts(
        parts,
        scaled.wrench(),
        Objective::Total,
    ))
}

/// Whether `program` has the rows of a main program under friction cones for contacts
/// of `laws` with `joint_rows` joint-torque rows and `limits` force caps
/// (`program::law_and_torque_rows`): 6 equilibrium rows; one nonnegative cone of the
/// torque rows' pairs, the caps and each frictionless contact's pushing row; a
/// second-order cone per contact with friction (4 rows a soft finger); one zero cone of
/// the frictionless contacts' no-slip rows; and a column per force component and per
/// torsion.
fn program_matches(
    program: &ConicProgram,
    laws: &[DualLaw],
    joint_rows: usize,
    limits: usize,
) -> bool {
    let frictionless = laws
        .iter()
        .filter(|law| matches!(law, DualLaw::Frictionless))
        .count();
    let soft = laws
        .iter()
        .filter(|law| matches!(law, DualLaw::Soft(_)))
        .count();
    let nonnegative = 2 * joint_rows + limits + frictionless;
    let mut expected = vec![Cone::Zero(6)];
    if nonnegative > 0 {
        expected.push(Cone::Nonnegative(nonnegative));
    }
    for law in laws {
        match law {
            DualLaw::Point(_) => expected.push(Cone::SecondOrder(3)),
            DualLaw::Soft(_) => expected.push(Cone::SecondOrder(4)),
            DualLaw::Frictionless => {}
        }
    }
    if frictionless > 0 {
        expected.push(Cone::Zero(2 * frictionless));
    }
    let rows: usize = expected.iter().map(Cone::dimension).sum();
    program.q.len() == 3 * laws.len() + soft
        && program.cones == expected
        && program.b.len() == rows
        && program.a.nrows == rows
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
    // A string holds each torque multiplier as `z` with `nu = z |z|`. An inactive limit's
    // multiplier ends an interior-point run at the gap's size, not at zero; the Newton
    // step moves a multiplier on its side of zero and holds one at zero while its limit
    // is not exceeded, so it starts from zero.
    // The dual's rows: the joint-torque rows, then the caps (whose multipliers a start
    // without them, another load's from a program of the joint rows' alone, has at 0).
    let rows = dual.dimension() - 6;
    let mut string: Vec<f64> = match start {
        None => dual.least_norm_start(),
        Some(multipliers) => {
            let size = multipliers
                .wrench
                .iter()
                .chain(&multipliers.torque)
                .chain(&multipliers.limit)
                .fold(1.0_f64, |acc, value| acc.max(value.abs()));
            let missing = rows.saturating_sub(multipliers.torque.len() + multipliers.limit.len());
            multipliers
                .wrench
                .iter()
                .copied()
                .chain(
                    multipliers
                        .torque
                        .iter()
                        .chain(&multipliers.limit)
                        .map(|&nu| {
                            if nu.abs() <= INACTIVE_MULTIPLIER * size {
                                0.0
                            } else {
                                nu.signum() * nu.abs().sqrt()
                            }
                        }),
                )
                .chain(std::iter::repeat_n(0.0, missing))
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
    point_of(dual, program, &string, contacts, steps)
}

/// The point of the dual's optimal `string` in `program`'s terms (see the module), or
/// `None` when it is not finite or the program's rows are not the dual's.
fn point_of(
    dual: &DualEvaluator,
    program: &ConicProgram,
    string: &[f64],
    contacts: usize,
    steps: usize,
) -> Option<Polished> {
    let laws = dual.laws();
    let columns = program.q.len();
    // Each contact's program columns: its three force components, and a soft finger's
    // torsion, whose columns come last in contact order.
    let mut contact_columns: Vec<([usize; MAX_COMPONENTS], usize)> = Vec::with_capacity(contacts);
    let mut torsion_column = 3 * contacts;
    for (index, law) in laws.iter().enumerate() {
        let mut own = [3 * index, 3 * index + 1, 3 * index + 2, 0];
        let count = if let DualLaw::Soft(_) = law {
            own[3] = torsion_column;
            torsion_column += 1;
            4
        } else {
            3
        };
        contact_columns.push((own, count));
    }
    if torsion_column != columns {
        return None;
    }
    let mut contact_of_column = vec![0; columns];
    for (index, (own, count)) in contact_columns.iter().enumerate() {
        for &column in &own[..*count] {
            contact_of_column[column] = index;
        }
    }
    // The forces, from the dual's stacked ones (a frictionless contact's tangential
    // columns stay 0).
    let forces = dual.forces();
    let mut x = vec![0.0; columns];
    let mut at = 0;
    for (law, (own, _)) in laws.iter().zip(&contact_columns) {
        for (component, &column) in own[..law.dimension()].iter().enumerate() {
            x[column] = forces[at + component];
        }
        at += law.dimension();
    }
    // The rows: 6 equilibrium, 2 per joint-torque row (upper, lower), 1 per cap; then
    // each contact's own (its cone's, or a frictionless contact's pushing and no-slip
    // rows). The nonnegative cone holds the first three kinds and the pushing rows, so
    // the joint rows are what it holds beyond the dual's rows and the pushing rows.
    let dual_rows = dual.dimension() - 6;
    let frictionless = laws
        .iter()
        .filter(|law| matches!(law, DualLaw::Frictionless))
        .count();
    let nonnegative = match program.cones.get(1) {
        Some(Cone::Nonnegative(rows)) => *rows,
        _ => 0,
    };
    let joint_rows = nonnegative.checked_sub(dual_rows + frictionless)?;
    let limits = dual_rows.checked_sub(joint_rows)?;
    let mut z = vec![0.0; program.b.len()];
    for row in 0..6 {
        z[row] = -string[row];
    }
    for (k, value) in string[6..6 + joint_rows].iter().enumerate() {
        let nu = value * value.abs();
        z[6 + 2 * k] = nu.max(0.0);
        z[7 + 2 * k] = (-nu).max(0.0);
    }
    for (k, value) in string[6 + joint_rows..].iter().enumerate() {
        // A cap's multiplier presses its upper side only (`r_n >= 0` holds on the cone).
        let nu = value * value.abs();
        if nu < 0.0 {
            return None;
        }
        z[6 + 2 * joint_rows + k] = nu;
    }
    // What the contacts' own rows must supply: -(P x + A_rest^T z_rest), column by
    // column; and each contact's block of those rows (rows = its rows in order,
    // columns = its program columns).
    let law_start = 6 + 2 * joint_rows + limits;
    let mut need: Vec<f64> = program.q.iter().map(|q| -q).collect();
    for &(row, column, value) in &program.p.entries {
        need[row] -= value * x[column];
    }
    let mut blocks = vec![[0.0; MAX_COMPONENTS * MAX_COMPONENTS]; contacts];
    let mut own_rows: Vec<([usize; MAX_COMPONENTS], usize)> =
        vec![([0; MAX_COMPONENTS], 0); contacts];
    for &(row, column, value) in &program.a.entries {
        if row < law_start {
            need[column] -= value * z[row];
        } else {
            // A contact's row touches its own columns only.
            let contact = contact_of_column[column];
            let (own, count) = &mut own_rows[contact];
            let local_row = match own[..*count].iter().position(|&at| at == row) {
                Some(local) => local,
                None => {
                    if *count == MAX_COMPONENTS {
                        return None;
                    }
                    own[*count] = row;
                    *count += 1;
                    *count - 1
                }
            };
            let (columns_of, width) = contact_columns[contact];
            let local_column = columns_of[..width].iter().position(|&at| at == column)?;
            blocks[contact][MAX_COMPONENTS * local_row + local_column] = value;
        }
    }
    for (contact, block) in blocks.iter().enumerate() {
        // Solve block^T z_c = need_c (block: rows = the contact's rows, columns = its
        // program columns).
        let (rows, count) = own_rows[contact];
        let (columns_of, width) = contact_columns[contact];
        if count != width {
            return None;
        }
        let need: Vec<f64> = columns_of[..width].iter().map(|&at| need[at]).collect();
        let entry = |i: usize, j: usize| block[MAX_COMPONENTS * i + j];
        let diagonal = (0..width).all(|i| (0..width).all(|j| i == j || entry(i, j) == 0.0));
        if diagonal && (0..width).all(|k| entry(k, k) != 0.0) {
            // Every main program's own rows scale one column each (the block is
            // diagonal): what the LU below computes there, without it.
            for (k, &row) in rows[..count].iter().enumerate() {
                z[row] = need[k] / entry(k, k);
            }
            continue;
        }
        let matrix = DMatrix::from_fn(width, width, |i, j| entry(j, i));
        let solved = matrix.lu().solve(&nalgebra::DVector::from_vec(need))?;
        for (k, &row) in rows[..count].iter().enumerate() {
            z[row] = solved[k];
        }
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
