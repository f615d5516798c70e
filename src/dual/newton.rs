//! The dual's damped Newton steps: on the multipliers `y = (lambda, nu)`, the Hessian
//! `B J B^T` of `-d` (`J` the cones' projection Jacobians, `B` the rows of equilibrium
//! and torque limits) is an arrow, solved by Cholesky on its blocks and a 6 x 6 Schur
//! complement. Used by the EP's `dual` encoding every generation and by the exact
//! solver to reach, or polish, an optimum (`exact::polish`).

use super::evaluator::{DualEvaluator, shrunk};
use super::law::MAX_COMPONENTS;
use super::newton_work::{NewtonWork, RowCurvature, dot};
use crate::cone::Projected;
use crate::linalg::{Divided, cholesky, cholesky_substitute};
use crate::method::Objective;

/// The Newton step's ridge: this share of the Hessian's largest diagonal entry plus
/// the next times the gradient's norm (measured on the ep_table's grasps: 0.01 and 0.1
/// reach a 1e-4 gap equally soon, 1 takes 2-10 times as many generations at 4 contacts);
/// its Armijo share and its halvings before it gives up.
const NEWTON_RIDGE: f64 = 1e-12;
const NEWTON_GRADIENT_RIDGE: f64 = 0.1;
const NEWTON_ARMIJO: f64 = 1e-4;
const NEWTON_BACKTRACKS: usize = 30;
/// The damping's ceiling (it grows with every halving a step needed).
const NEWTON_MAX_DAMPING: f64 = 1e100;
/// A gradient this small, relative to the largest of the load, the forces and the force
/// unit, is round-off: no step is taken. (Where steps stop before it, on grasps whose multipliers
/// are large, the energy's changes are round-off at gradients down to 1.4e-14: see
/// [`DualEvaluator::newton_stationarity`].)
const NEWTON_DONE: f64 = 1e-15;
/// Multipliers held at zero and the step solved again at most this often per step
/// (each pass costs a factorisation); beyond, the projected path stops the rest.
const NEWTON_HOLD_PASSES: usize = 3;
/// Energies this close (relative) are level: their difference is round-off.
const NEWTON_LEVEL: f64 = 1e-13;

impl DualEvaluator {
    /// One damped Newton step on the multipliers of `string`, whose energy is at most
    /// `energy`: the Lamarckian step of the dual strategy.
    ///
    /// In `y = (lambda, nu)` the energy's gradient is `G r(y) - w` in `lambda` and
    /// `sigma_k'(nu_k) - a_k . r` in `nu_k` (`a_k` the torque row), and its generalised
    /// Hessian `B J B^T`, `B = [G; -A]` and `J` the cones' projection Jacobians (closed
    /// form for isotropic cones, by implicit differentiation for orthotropic ones), block
    /// diagonal. The support function `sigma_k` is linear on each side of `nu_k = 0`, so
    /// the step is taken on the side a multiplier is on: one at zero moves only when its
    /// limit is exceeded (towards that limit's side), and a step that would carry one
    /// across zero stops it there (a projected Newton path). The step is cut back until
    /// the energy falls by a share of what the gradient promises (Armijo's rule).
    /// Returns the new energy, `string` moved, or `None` when no step lowers it (the
    /// objective `normal`, whose dual is not smooth, never moves). Where the energy is
    /// level to round-off, a full step that halves the residual is taken, and the energy
    /// returned may then exceed `energy` by round-off.
    pub fn newton_step(
        &mut self,
        string: &mut [f64],
        energy: f64,
        evaluations: &mut u64,
    ) -> Option<f64> {
        if self.objective != Objective::Total {
            return None;
        }
        // Taken out for the step (a pointer's move: the step needs it and `self` apart).
        let mut work = self.newton.take().unwrap_or_default();
        work.at_optimum = false;
        work.stationarity = f64::INFINITY;
        let lower = self.newton_step_with(&mut work, string, energy, evaluations);
        if lower.is_none() {
            // Whatever stopped it (no descent, a failed factorisation), the next step
            // derives its damping afresh.
            work.damping = 0.0;
        }
        self.newton = Some(work);
        lower
    }

    /// Whether the last [`DualEvaluator::newton_step`] found the multipliers optimal:
    /// every moving multiplier's gradient (the unbalanced wrench, each moving limit's
    /// torque excess) at round-off. A step that merely failed to lower the energy says
    /// nothing of the kind.
    pub fn newton_at_optimum(&self) -> bool {
        self.newton.as_ref().is_some_and(|work| work.at_optimum)
    }

    /// The largest gradient of a moving multiplier where the last
    /// [`DualEvaluator::newton_step`] started, relative to the larger of the load and the
    /// forces (infinite before any step, or when it stopped before computing it): how
    /// far from optimal the multipliers are when no step lowers the energy any more.
    pub fn newton_stationarity(&self) -> f64 {
        self.newton
            .as_ref()
            .map_or(f64::INFINITY, |work| work.stationarity)
    }

    fn newton_step_with(
        &mut self,
        work: &mut NewtonWork,
        string: &mut [f64],
        energy: f64,
        evaluations: &mut u64,
    ) -> Option<f64> {
        // The last string evaluated is usually this one (the previous step's accepted
        // trial): its forces are still in place.
        let start = if self.last_string == string {
            self.last_energy
        } else {
            *evaluations += 1;
            self.evaluate(string)
        };
        if !start.is_finite() || start >= f64::MAX {
            return None;
        }
        let energy = energy.min(start);
        let dimension = self.columns;
        let margin = self.margin;
        self.torques_of_forces();
        work.resize(dimension);
        // Which variables move, and their gradient: every lambda; a nu on its side.
        self.unbalanced_wrench(&mut work.gradient[..6]);
        work.side[..6].fill(0.0);
        let start_residual = self.residual_of(&work.gradient[..6]);
        for (k, &(lower, upper)) in self.bounds.iter().enumerate() {
            let (lower, upper) = shrunk(lower, upper, margin);
            let nu = self.scratch_y[6 + k];
            let torque = self.scratch_torques[k];
            let side = if nu > 0.0 || (nu == 0.0 && torque > upper) {
                1.0
            } else if nu < 0.0 || (nu == 0.0 && torque < lower) {
                -1.0
            } else {
                f64::NAN
            };
            work.side[6 + k] = side;
            work.gradient[6 + k] = if side > 0.0 { upper } else { lower } - torque;
        }
        // At the optimum to round-off (the unbalanced wrench and each moving limit's
        // torque excess at round-off, relative to the load's and the forces' size): no
        // step to take.
        let force_size = self
            .forces
            .iter()
            .fold(0.0_f64, |acc, value| acc.max(value.abs()));
        // (Scaled units: the load's force scale is `force_scale`, 1 in the load's own
        // frame.)
        let gradient_scale = self
            .wrench
            .iter()
            .fold(force_size, |acc, value| acc.max(value.abs()))
            .max(self.force_scale);
        let largest_gradient = (0..dimension)
            .filter(|&index| !work.side[index].is_nan())
            .fold(0.0_f64, |acc, index| acc.max(work.gradient[index].abs()));
        work.stationarity = largest_gradient / gradient_scale;
        if largest_gradient <= NEWTON_DONE * gradient_scale {
            work.at_optimum = true;
            return None;
        }
        work.jacobians.clear();
        for (contact, law) in self.laws.iter().enumerate() {
            let p = &self.scratch_p[self.offsets[contact]..self.offsets[contact + 1]];
            let mut q = [0.0; MAX_COMPONENTS];
            q[..p.len()].copy_from_slice(p);
            q[0] -= margin;
            let (projected, side) = self.boundary[contact];
            work.jacobians.push(law.jacobian(&q, &projected, side));
        }
        // The Hessian `B J B^T` is an arrow: the 6 x 6 block of `lambda`, and each torque
        // row coupled to `lambda` and to its own contact's other rows only (a row acts
        // on one contact's forces). Its pieces that no held multiplier changes, once
        // per step: per contact `J_c g_j` for the 6 rows `g_j` of `G`'s columns there,
        // the `lambda` block, and per torque row `J_c b_k` and its coupling to `lambda`.
        work.lambda_block.clear();
        work.lambda_block.resize(36, 0.0);
        work.row_curvature.clear();
        work.coupling.clear();
        for (contact, jacobian) in work.jacobians.iter().enumerate() {
            // `G_c^T`, d x 6 (contiguous in `grasp_transpose`, d the contact's
            // components), and `M = J_c G_c^T`, whose columns are `J_c g_j`: six lanes a
            // row, as the sums below run (each from its first term, so that a point
            // contact's are the 3-term sums they always were).
            let start = self.offsets[contact];
            let components = self.offsets[contact + 1] - start;
            let rows = &self.grasp_transpose[6 * start..6 * (start + components)];
            let mut transposed = [[0.0; 6]; MAX_COMPONENTS];
            for (k, row) in transposed.iter_mut().take(components).enumerate() {
                row.copy_from_slice(&rows[6 * k..6 * k + 6]);
            }
            let side = self.boundary[contact].1;
            let bent = match side {
                // The identity: `M = G_c^T`.
                Projected::Inside => transposed,
                Projected::Apex => [[0.0; 6]; MAX_COMPONENTS],
                Projected::Circle(_) | Projected::Ellipse(_) => {
                    let mut bent = [[0.0; 6]; MAX_COMPONENTS];
                    for (k, bent) in bent.iter_mut().take(components).enumerate() {
                        for j in 0..6 {
                            let mut value = jacobian[k][0] * transposed[0][j];
                            for l in 1..components {
                                value += jacobian[k][l] * transposed[l][j];
                            }
                            bent[j] = value;
                        }
                    }
                    bent
                }
            };
            if side != Projected::Apex {
                // The `lambda` block gains `G_c M` (the whole square; its lower part is read).
                for i in 0..6 {
                    let row = &mut work.lambda_block[6 * i..6 * i + 6];
                    for j in 0..6 {
                        let mut value = transposed[0][i] * bent[0][j];
                        for l in 1..components {
                            value += transposed[l][i] * bent[l][j];
                        }
                        row[j] += value;
                    }
                }
            }
            for &k in
                &self.rows_by_contact[self.contact_rows[contact]..self.contact_rows[contact + 1]]
            {
                // A row acts on its contact's first three components (a frictionless
                // contact's normal alone).
                let row = &self.torque_rows[k];
                let mut b = [0.0; MAX_COMPONENTS];
                for (value, entry) in b.iter_mut().zip(&row.row).take(components) {
                    *value = -entry;
                }
                let mut jb = [0.0; MAX_COMPONENTS];
                for (value, jacobian) in jb.iter_mut().zip(jacobian).take(components) {
                    *value = dot(jacobian, &b, components);
                }
                let mut coupling = [0.0; 6];
                for (j, value) in coupling.iter_mut().enumerate() {
                    let mut sum = b[0] * bent[0][j];
                    for l in 1..components {
                        sum += b[l] * bent[l][j];
                    }
                    *value = sum;
                }
                work.row_curvature.push(RowCurvature {
                    row: k,
                    b,
                    jb,
                    components,
                });
                work.coupling.push(coupling);
            }
        }
        let mut passes = 0;
        loop {
            work.free.clear();
            work.free.extend(0..6);
            work.free.extend(
                work.row_curvature
                    .iter()
                    .map(|curvature| 6 + curvature.row)
                    .filter(|&index| !work.side[index].is_nan()),
            );
            // The generalised Hessian is flat where a cone projects to zero or G loses
            // rank, and knows nothing of the kinks a step may cross, where curvature sets
            // in: a damping term (Levenberg-Marquardt) keeps such steps short. It starts at
            // a share of the gradient's size and adapts: quartered after a full step, grown
            // by every halving the line search needed, so that steps become Newton's near
            // the optimum and on long flat stretches alike.
            let largest = (0..6)
                .map(|i| work.lambda_block[7 * i])
                .chain(
                    work.row_curvature
                        .iter()
                        .filter(|curvature| !work.side[6 + curvature.row].is_nan())
                        .map(|curvature| curvature.with(curvature)),
                )
                .fold(0.0_f64, f64::max);
            let gradient_norm = work
                .free
                .iter()
                .map(|&index| work.gradient[index] * work.gradient[index])
                .sum::<f64>()
                .sqrt();
            // Never above its share of the gradient's size: a damping that only shrinks
            // by quarters falls behind a gradient that Newton's steps square, and holds
            // them to a linear rate (measured: 8.6 steps on average from the least-norm
            // multipliers of random 4-contact grasps, 6.4 so capped).
            let share = NEWTON_GRADIENT_RIDGE * gradient_norm;
            work.damping = if work.damping.is_nan() || work.damping <= 0.0 {
                share
            } else {
                work.damping.min(share)
            };
            let ridge = NEWTON_RIDGE * largest.max(f64::MIN_POSITIVE) + work.damping;
            if !self.solve_arrow(work, ridge) {
                return None;
            }
            // A multiplier at zero that the step would carry to its other side stays at
            // zero (its limit's excess is the others' to remove): solve again without it.
            let mut held = false;
            if passes < NEWTON_HOLD_PASSES {
                for (place, &index) in work.free.iter().enumerate() {
                    if index >= 6
                        && self.scratch_y[index] == 0.0
                        && work.step[place] * work.side[index] < 0.0
                    {
                        work.side[index] = f64::NAN;
                        held = true;
                    }
                }
            }
            passes += 1;
            if !held {
                break;
            }
        }
        // The start in (lambda, nu), and the projected path y(t).
        work.origin[..6].copy_from_slice(&string[..6]);
        work.origin[6..dimension].copy_from_slice(&self.scratch_y[6..]);
        let mut length = 1.0;
        for halvings in 0..NEWTON_BACKTRACKS {
            let mut decrease = 0.0;
            for (place, &index) in work.free.iter().enumerate() {
                let origin = work.origin[index];
                let mut value = origin + length * work.step[place];
                if index >= 6 && value * work.side[index] < 0.0 {
                    value = 0.0;
                }
                decrease += work.gradient[index] * (value - origin);
                string[index] = if index < 6 {
                    value
                } else {
                    value.signum() * value.abs().sqrt()
                };
            }
            if decrease.is_nan() || decrease >= 0.0 {
                // Stopped multipliers made this path ascend: a shorter one stops fewer.
                length *= 0.5;
                continue;
            }
            let trial = self.evaluate(string);
            *evaluations += 1;
            // Near the optimum the energy is flat to round-off and cannot rank a step;
            // the residual (the gradient) still can: a full step that halves it, the
            // energy level to round-off, is Newton's and is taken.
            let level = halvings == 0
                && (trial - energy).abs() <= NEWTON_LEVEL * energy.abs().max(1.0)
                && self.residual() <= 0.5 * start_residual;
            if level || (trial <= energy + NEWTON_ARMIJO * decrease && trial < energy) {
                work.damping = if halvings == 0 {
                    work.damping * 0.25
                } else {
                    (work.damping * 2f64.powi(halvings as i32)).min(NEWTON_MAX_DAMPING)
                };
                return Some(trial);
            }
            length *= 0.5;
        }
        // No step found (`newton_step` resets the damping).
        string[..6].copy_from_slice(&work.origin[..6]);
        for index in 6..dimension {
            let nu = work.origin[index];
            string[index] = nu.signum() * nu.abs().sqrt();
        }
        None
    }

    /// Solves `(H + ridge I) step = -gradient` over `work.free` into `work.step` (in the
    /// order of `work.free`), `H` the arrow of `newton_step_with`: each contact's moving
    /// torque rows eliminated through their own small block `D` (Cholesky), leaving the
    /// 6 x 6 Schur complement over `lambda`. Time linear in the rows, where the dense
    /// factorisation of the whole Hessian grew as their cube. False when a pivot is not
    /// positive.
    fn solve_arrow(&self, work: &mut NewtonWork, ridge: f64) -> bool {
        work.schur.clear();
        work.schur.extend_from_slice(&work.lambda_block);
        let mut right = [0.0; 6];
        for i in 0..6 {
            work.schur[7 * i] += ridge;
            right[i] = -work.gradient[i];
        }
        work.eliminated.clear();
        let mut first = 0;
        while first < work.row_curvature.len() {
            // One contact's rows: they are consecutive in `row_curvature`.
            let contact = self.torque_rows[work.row_curvature[first].row].contact;
            let mut end = first;
            while end < work.row_curvature.len()
                && self.torque_rows[work.row_curvature[end].row].contact == contact
            {
                end += 1;
            }
            let mut moving = std::mem::take(&mut work.moving);
            moving.clear();
            moving.extend(
                (first..end).filter(|&at| !work.side[6 + work.row_curvature[at].row].is_nan()),
            );
            first = end;
            let size = moving.len();
            if size == 0 {
                work.moving = moving;
                continue;
            }
            work.block.clear();
            for &i in &moving {
                for &j in &moving {
                    work.block
                        .push(work.row_curvature[i].with(&work.row_curvature[j]));
                }
            }
            for i in 0..size {
                work.block[i * size + i] += ridge;
            }
            if !cholesky::<Divided>(&mut work.block, size, size) {
                work.moving = moving;
                return false;
            }
            // D^-1 C (C: the rows' coupling to lambda) and D^-1 g, column by column.
            let start = work.eliminated.len();
            for _ in 0..size {
                work.eliminated.push(([0.0; 6], 0.0));
            }
            let mut column = std::mem::take(&mut work.column);
            column.clear();
            column.resize(size, 0.0);
            for j in 0..7 {
                for (value, &at) in column.iter_mut().zip(&moving) {
                    *value = if j < 6 {
                        work.coupling[at][j]
                    } else {
                        -work.gradient[6 + work.row_curvature[at].row]
                    };
                }
                cholesky_substitute::<Divided>(&work.block, size, size, &mut column);
                for (place, value) in column.iter().enumerate() {
                    let entry = &mut work.eliminated[start + place];
                    if j < 6 {
                        entry.0[j] = *value;
                    } else {
                        entry.1 = *value;
                    }
                }
            }
            for (place, &at) in moving.iter().enumerate() {
                let (solved, solved_right) = work.eliminated[start + place];
                let coupling = &work.coupling[at];
                for i in 0..6 {
                    for j in 0..=i {
                        work.schur[6 * i + j] -= coupling[i] * solved[j];
                    }
                    right[i] -= coupling[i] * solved_right;
                }
            }
            work.moving = moving;
            work.column = column;
        }
        if !cholesky::<Divided>(&mut work.schur, 6, 6) {
            return false;
        }
        cholesky_substitute::<Divided>(&work.schur, 6, 6, &mut right);
        work.step[..6].copy_from_slice(&right);
        for (place, (solved, solved_right)) in work.eliminated.iter().enumerate() {
            let moved: f64 = solved.iter().zip(&right).map(|(x, d)| x * d).sum();
            work.step[6 + place] = solved_right - moved;
        }
        work.step[..work.free.len()]
            .iter()
            .all(|value| value.is_finite())
    }
}
