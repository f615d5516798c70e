//! The dual function of a grasp ([`DualEvaluator`]): the multipliers' forces by each
//! contact's law, the energy `-d(y)` of a string, its residual and the least-norm
//! multipliers of a load; the Newton steps on it are `newton`'s.

use std::sync::{Arc, OnceLock};

use nalgebra::DMatrix;

use super::law::{DualLaw, MAX_COMPONENTS};
use super::newton_work::NewtonWork;
use crate::cone::Projected;
use crate::grasp::TorqueRow;
use crate::linalg::{Divided, cholesky_solve};
use crate::method::Objective;

/// Relative size below which an eigenvalue of `G G^T` counts as zero (as in `affine`).
pub(crate) const RANK_TOLERANCE: f64 = 1e-10;
/// The least squared Cholesky pivot of `G G^T`, relative to its largest diagonal entry,
/// for which `least_norm_start` solves by Cholesky rather than the pseudo-inverse.
const CHOLESKY_PIVOT: f64 = 1e-6;
/// Evaluates dual strings; allocates nothing per evaluation. Its matrices are shared
/// between clones (they never change).
#[derive(Debug, Clone)]
pub struct DualEvaluator {
    pub(super) contacts: usize,
    /// Each contact's law, and where its components start in the stacked forces:
    /// contact `c`'s are `offsets[c]..offsets[c + 1]` (m = `offsets[n]` in all).
    pub(super) laws: Arc<[DualLaw]>,
    pub(super) offsets: Arc<[usize]>,
    /// `G^T`, m x 6, row-major: `p = G^T lambda - A^T nu`, the torque part sparse.
    pub(super) grasp_transpose: Arc<[f64]>,
    pub(super) columns: usize,
    /// Scaled `G`, 6 x m row-major, for the unbalanced wrench.
    pub(super) grasp: Arc<[f64]>,
    /// The torque rows (sparse, unit rows over their contact's forces), their scaled
    /// bounds, and scratch for their torques.
    pub(super) torque_rows: Arc<[TorqueRow]>,
    /// The torque rows' indices contact by contact: contact `c`'s are
    /// `rows_by_contact[contact_rows[c]..contact_rows[c + 1]]`.
    pub(super) rows_by_contact: Arc<[usize]>,
    pub(super) contact_rows: Arc<[usize]>,
    pub(super) bounds: Vec<(f64, f64)>,
    pub(super) scratch_torques: Vec<f64>,
    pub(super) wrench: [f64; 6],
    pub(super) objective: Objective,
    /// Every cone is shifted up by this much along its axis and every torque box shrunk
    /// by it (scaled units): strictly feasible answers for the anchor search.
    pub(super) margin: f64,
    /// The load's force scale in these units: 1 when they are the load's own frame's,
    /// another when a load is written into a grasp kept in another load's frame
    /// (`exact::prepared`). The Newton steps judge their gradient against it.
    pub(super) force_scale: f64,
    /// `(G G^T)^+`, 6 x 6, for the least-norm multipliers of a load (computed on first
    /// use: the exact solver's polish starts from multipliers of its own).
    pub(super) gram_inverse: OnceLock<DMatrix<f64>>,
    /// Scratch: the multipliers of a string, the induced `p`, and the forces of the last
    /// string evaluated.
    pub(super) scratch_y: Vec<f64>,
    pub(super) scratch_p: Vec<f64>,
    pub(super) forces: Vec<f64>,
    /// Per contact, the last projection (objective `total`) and where it lies; the last
    /// string evaluated and its energy (empty after the margin changed or the wrench was
    /// set, kept with its energy moved when the wrench was moved: `move_wrench`).
    pub(super) boundary: Vec<([f64; MAX_COMPONENTS], Projected)>,
    pub(super) last_string: Vec<f64>,
    pub(super) last_energy: f64,
    /// Scratch of the Newton step.
    pub(super) newton: Option<Box<NewtonWork>>,
}

impl DualEvaluator {
    /// The dual of the grasp whose scaled `G` (6 x m, each contact's local components
    /// as its law lays them out), unit rows of torque and force limits with their
    /// scaled bounds, and contact laws are `parts`, under the balancing wrench `wrench`
    /// in the same units.
    pub fn from_parts(
        parts: DualParts<'_>,
        wrench: [f64; 6],
        objective: Objective,
    ) -> DualEvaluator {
        let (grasp, torque_rows, bounds, laws) = (
            parts.grasp,
            parts.torque_rows,
            parts.torque_bounds,
            parts.laws,
        );
        let contacts = laws.len();
        let mut offsets = Vec::with_capacity(contacts + 1);
        offsets.push(0);
        for law in &laws {
            offsets.push(offsets[offsets.len() - 1] + law.dimension());
        }
        let components = offsets[contacts];
        debug_assert_eq!(components, grasp.ncols());
        let torques = torque_rows.len();
        let columns = 6 + torques;
        let mut grasp_transpose = vec![0.0; components * 6];
        for force in 0..components {
            for row in 0..6 {
                grasp_transpose[force * 6 + row] = grasp[(row, force)];
            }
        }
        let mut rows_by_contact: Vec<usize> = (0..torques).collect();
        rows_by_contact.sort_by_key(|&k| torque_rows[k].contact);
        let mut contact_rows = vec![0; contacts + 1];
        for row in torque_rows {
            contact_rows[row.contact + 1] += 1;
        }
        for contact in 0..contacts {
            contact_rows[contact + 1] += contact_rows[contact];
        }
        let row_major = |matrix: &DMatrix<f64>| -> Vec<f64> {
            let mut entries = Vec::with_capacity(matrix.len());
            for row in 0..matrix.nrows() {
                entries.extend(matrix.row(row).iter());
            }
            entries
        };
        DualEvaluator {
            contacts,
            laws: laws.into(),
            offsets: offsets.into(),
            grasp_transpose: grasp_transpose.into(),
            columns,
            grasp: row_major(grasp).into(),
            torque_rows: torque_rows.into(),
            rows_by_contact: rows_by_contact.into(),
            contact_rows: contact_rows.into(),
            bounds,
            scratch_torques: vec![0.0; torques],
            wrench,
            objective,
            margin: 0.0,
            force_scale: 1.0,
            gram_inverse: OnceLock::new(),
            scratch_y: vec![0.0; columns],
            scratch_p: vec![0.0; components],
            forces: vec![0.0; components],
            boundary: vec![([0.0; MAX_COMPONENTS], Projected::Apex); contacts],
            last_string: Vec::new(),
            last_energy: f64::NAN,
            newton: None,
        }
    }

    /// The contacts whose forces the multipliers induce.
    pub fn contacts(&self) -> usize {
        self.contacts
    }

    /// Each contact's law, in contact order (its forces' components in
    /// [`DualEvaluator::forces`] follow one another in that order).
    pub fn laws(&self) -> &[DualLaw] {
        &self.laws
    }

    /// The string length `6 + K`.
    pub fn dimension(&self) -> usize {
        self.columns
    }

    pub fn set_wrench(&mut self, wrench: [f64; 6]) {
        self.wrench = wrench;
        self.reset_damping();
        self.last_string.clear();
    }

    /// [`DualEvaluator::set_wrench`], keeping the last evaluation: its forces do not
    /// depend on the wrench, and its energy moves by `-lambda . (w' - w)` (the next
    /// Newton step from that string need not evaluate it again). `force_scale` is the
    /// new load's force scale in the evaluator's units.
    pub fn move_wrench(&mut self, wrench: [f64; 6], force_scale: f64) {
        self.force_scale = force_scale;
        let kept = self.last_energy.is_finite()
            && self.last_energy < f64::MAX
            && self.last_string.len() == self.columns;
        if kept {
            let shift: f64 = self.last_string[..6]
                .iter()
                .zip(wrench.iter().zip(&self.wrench))
                .map(|(lambda, (new, old))| lambda * (new - old))
                .sum();
            self.last_energy -= shift;
        }
        if !(kept && self.last_energy.is_finite() && self.last_energy < f64::MAX) {
            self.last_string.clear();
        }
        self.wrench = wrench;
        self.reset_damping();
    }

    /// The next Newton step derives its damping afresh.
    fn reset_damping(&mut self) {
        if let Some(work) = self.newton.as_mut() {
            work.damping = 0.0;
        }
    }

    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// Shrinks every cone and torque box by `margin` (scaled; zero: the true problem).
    pub fn set_margin(&mut self, margin: f64) {
        self.margin = margin;
        self.reset_damping();
        self.last_string.clear();
    }

    /// The multipliers whose forces `G^T lambda` are the least-norm balancing forces
    /// `G^+ w` (torque multipliers zero): the dual counterpart of the null-space
    /// encoding's first string, and the optimum when no cone or limit is active.
    pub fn least_norm_multipliers(&self) -> Vec<f64> {
        let inverse = self.gram_inverse.get_or_init(|| self.gram_pseudo_inverse());
        let mut string = vec![0.0; self.columns];
        for row in 0..6 {
            string[row] = (0..6)
                .map(|column| inverse[(row, column)] * self.wrench[column])
                .sum();
        }
        string
    }

    /// [`DualEvaluator::least_norm_multipliers`] by a Cholesky factorisation of `G G^T`
    /// where it has full rank (a 6 x 6 solve, a tenth of the eigendecomposition's cost),
    /// by the pseudo-inverse otherwise: the cold start of the exact solver's Newton
    /// steps, where any start is as valid (the steps' end is what is checked) and only the
    /// cost counts. Not the EP's first string, whose bits its pinned runs fix.
    pub fn least_norm_start(&self) -> Vec<f64> {
        let mut gram = self.gram();
        let largest = (0..6).map(|i| gram[7 * i]).fold(0.0_f64, f64::max);
        let mut string = vec![0.0; self.columns];
        string[..6].copy_from_slice(&self.wrench);
        // Every squared pivot is at least the smallest eigenvalue, so a pivot well above
        // round-off does not prove G far from losing rank: only a well-conditioned Gram
        // matrix (each squared pivot above CHOLESKY_PIVOT of the largest diagonal entry)
        // is solved so; the rest by the pseudo-inverse, whose eigenvalue cut-off decides
        // which directions count, as for the EP.
        let factored = cholesky_solve::<Divided>(&mut gram, 6, &mut string[..6])
            && (0..6).all(|i| gram[7 * i] * gram[7 * i] > CHOLESKY_PIVOT * largest);
        if factored {
            string
        } else {
            self.least_norm_multipliers()
        }
    }

    /// `G G^T` (scaled), row-major.
    fn gram(&self) -> [f64; 36] {
        let columns = self.forces.len();
        let row = |index: usize| &self.grasp[index * columns..(index + 1) * columns];
        let mut gram = [0.0; 36];
        for i in 0..6 {
            for j in 0..=i {
                let value = row(i).iter().zip(row(j)).map(|(a, b)| a * b).sum::<f64>();
                gram[6 * i + j] = value;
                gram[6 * j + i] = value;
            }
        }
        gram
    }

    /// `(G G^T)^+`, its eigenvalues below `RANK_TOLERANCE` of the largest counted zero.
    fn gram_pseudo_inverse(&self) -> DMatrix<f64> {
        let gram = DMatrix::from_row_slice(6, 6, &self.gram());
        crate::linalg::symmetric_pseudo_inverse(gram, RANK_TOLERANCE)
    }

    /// The forces (m, stacked contact by contact, scaled) of the last string evaluated.
    pub fn forces(&self) -> &[f64] {
        &self.forces
    }

    /// The energy `-d(y)` of `string`, its forces left in [`DualEvaluator::forces`].
    ///
    /// A torque row's string entry `z` means the multiplier `nu = z |z|`. The box's support
    /// function has a kink at `nu = 0`, exactly where the multiplier of every inactive
    /// limit sits at the optimum: the energy there grows like `slack |nu|` while it grows
    /// quadratically in every other direction, a mix of scales that changes with the
    /// distance to the optimum and that the learned covariance must keep chasing
    /// (measured: 3-10 times more generations on torque-limited grasps). In `z` the kink
    /// becomes `slack z^2`; `z |z|` is a monotone bijection, so the minimisers are the same.
    pub fn evaluate(&mut self, string: &[f64]) -> f64 {
        self.scratch_y[..6].copy_from_slice(&string[..6]);
        for (nu, z) in self.scratch_y[6..].iter_mut().zip(&string[6..]) {
            *nu = z * z.abs();
        }
        let multipliers = &self.scratch_y;
        for (value, row) in self
            .scratch_p
            .iter_mut()
            .zip(self.grasp_transpose.chunks_exact(6))
        {
            *value = row.iter().zip(&multipliers[..6]).map(|(a, b)| a * b).sum();
        }
        for (row, nu) in self.torque_rows.iter().zip(&multipliers[6..]) {
            // A row acts on its contact's first three components (a frictionless
            // contact's normal alone).
            let start = self.offsets[row.contact];
            let end = self.offsets[row.contact + 1].min(start + 3);
            for (value, entry) in self.scratch_p[start..end].iter_mut().zip(&row.row) {
                *value -= entry * nu;
            }
        }
        let margin = self.margin;
        let mut dual: f64 = string[..6]
            .iter()
            .zip(&self.wrench)
            .map(|(lambda, w)| lambda * w)
            .sum();
        for (nu, &(lower, upper)) in self.scratch_y[6..].iter().zip(&self.bounds) {
            let (lower, upper) = shrunk(lower, upper, margin);
            dual -= if *nu > 0.0 { nu * upper } else { nu * lower };
        }
        for (contact, law) in self.laws.iter().enumerate() {
            let range = self.offsets[contact]..self.offsets[contact + 1];
            let p = &self.scratch_p[range.clone()];
            let force = &mut self.forces[range];
            match self.objective {
                Objective::Total => {
                    // r = eps e_n + r' with r' in the cone: the inner minimum of
                    // 1/2 |r|^2 - p . r becomes that of r' against q = p - eps e_n.
                    let mut q = [0.0; MAX_COMPONENTS];
                    q[..p.len()].copy_from_slice(p);
                    q[0] -= margin;
                    let boundary = &mut self.boundary[contact];
                    *boundary = law.project(&q, boundary.1);
                    let projected = &boundary.0[..p.len()];
                    let squared = projected.iter().map(|x| x * x).sum::<f64>();
                    dual += 0.5 * margin * margin - margin * p[0] - 0.5 * squared;
                    force.copy_from_slice(projected);
                    force[0] += margin;
                }
                Objective::Normal => {
                    // Only 1/2 r_n^2 is minimised; the rest can take the whole cone's
                    // worth of p: max over the cross-section (semi-axes a) of its
                    // tangential (and torsional) part is r_n |(a_j p_j)|.
                    let axes = law.axes();
                    let mut scaled = [0.0; MAX_COMPONENTS - 1];
                    for (value, (a, p)) in scaled.iter_mut().zip(axes.iter().zip(&p[1..])) {
                        *value = a * p;
                    }
                    let reach = match axes.len() {
                        0 => 0.0,
                        count => {
                            let mut squares = scaled[0] * scaled[0];
                            for value in &scaled[1..count] {
                                squares += value * value;
                            }
                            squares.sqrt()
                        }
                    };
                    let push = p[0] + reach;
                    let normal = (push - margin).max(0.0);
                    dual +=
                        0.5 * (margin + normal) * (margin + normal) - margin * p[0] - normal * push;
                    force[0] = margin + normal;
                    for ((value, a), scaled) in force[1..].iter_mut().zip(axes).zip(&scaled) {
                        *value = if reach > 0.0 {
                            normal * a * scaled / reach
                        } else {
                            0.0
                        };
                    }
                }
            }
        }
        let energy = -dual;
        let energy = if energy.is_finite() { energy } else { f64::MAX };
        self.last_string.clear();
        self.last_string.extend_from_slice(string);
        self.last_energy = energy;
        energy
    }

    /// [`DualEvaluator::evaluate`], unless `string` is the last string evaluated (its
    /// forces are then in place already).
    pub fn evaluate_unless_last(&mut self, string: &[f64]) {
        if self.last_string != string {
            self.evaluate(string);
        }
    }

    /// The unbalanced wrench `|G r - w|` and the worst torque-limit excess of the last
    /// forces evaluated (scaled): how far `r(y)` is from feasible.
    pub fn residual(&mut self) -> f64 {
        let mut unbalanced = [0.0; 6];
        self.unbalanced_wrench(&mut unbalanced);
        self.torques_of_forces();
        self.residual_of(&unbalanced)
    }

    /// `G r - w` for the last forces evaluated (scaled): the energy's gradient in
    /// `lambda`.
    pub(super) fn unbalanced_wrench(&self, out: &mut [f64]) {
        let columns = self.forces.len();
        for (row, (value, w)) in out.iter_mut().zip(&self.wrench).enumerate() {
            *value = self.grasp[row * columns..(row + 1) * columns]
                .iter()
                .zip(&self.forces)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                - w;
        }
    }

    /// The rows' torques `a_k . r_{i(k)}` of the last forces evaluated, into
    /// `scratch_torques` (over a contact's first three components, as in `evaluate`).
    pub(super) fn torques_of_forces(&mut self) {
        for (value, row) in self.scratch_torques.iter_mut().zip(self.torque_rows.iter()) {
            let start = self.offsets[row.contact];
            let end = self.offsets[row.contact + 1].min(start + 3);
            let force = &self.forces[start..end];
            let mut torque = row.row[0] * force[0];
            for (entry, component) in row.row[1..].iter().zip(&force[1..]) {
                torque += entry * component;
            }
            *value = torque;
        }
    }

    /// [`DualEvaluator::residual`] from the unbalanced wrench and the torques already in
    /// `scratch_torques`.
    pub(super) fn residual_of(&self, unbalanced: &[f64]) -> f64 {
        let mut worst: f64 = unbalanced
            .iter()
            .fold(0.0, |sum, value| sum + value * value)
            .sqrt();
        for (torque, &(lower, upper)) in self.scratch_torques.iter().zip(&self.bounds) {
            worst = worst.max(torque - upper).max(lower - torque);
        }
        worst
    }
}

/// A torque box `[lower, upper]` shrunk by `margin` on each side (to its middle when
/// it is thinner than that).
pub(crate) fn shrunk(lower: f64, upper: f64, margin: f64) -> (f64, f64) {
    let (lower, upper) = (lower + margin, upper - margin);
    if lower > upper {
        let middle = 0.5 * (lower + upper);
        (middle, middle)
    } else {
        (lower, upper)
    }
}

/// The data a dual is built from, in the units of whoever built it: the scaled grasp
/// matrix `G` (6 x m, each contact's local components as its law lays them out, stacked
/// contact by contact), the unit rows of the joint-torque (and normal-force) limits with
/// their scaled bounds `(lower, upper)` under the evaluator's force unit, and each
/// contact's law.
pub struct DualParts<'a> {
    pub grasp: &'a DMatrix<f64>,
    pub torque_rows: &'a [TorqueRow],
    pub torque_bounds: Vec<(f64, f64)>,
    pub laws: Vec<DualLaw>,
}

/// The torques `a_k . r_{i(k)}` of the 3n local `forces`, written into `out` (K).
#[inline]
pub(crate) fn torques_of(rows: &[TorqueRow], forces: &[f64], out: &mut [f64]) {
    for (value, row) in out.iter_mut().zip(rows) {
        let force = &forces[3 * row.contact..3 * row.contact + 3];
        *value = row.row[0] * force[0] + row.row[1] * force[1] + row.row[2] * force[2];
    }
}

#[cfg(test)]
mod tests {

    /// A moved wrench keeps the last evaluation: its forces are the same and its energy is
    /// the one a fresh evaluation under the new wrench finds, to round-off.
    #[test]
    fn a_moved_wrench_keeps_the_last_evaluation() {
        use super::DualParts;
        use crate::certify::Scaled;
        use crate::method::Objective;
        for seed in 0..20 {
            let input =
                crate::scenario::feasible(seed, 3 + (seed % 5) as usize, Default::default());
            let problem = crate::model::Problem::from_input(&input, 64).expect("valid");
            let scaled = Scaled::of(&problem);
            let grasp = scaled.grasp_matrix();
            let inverse_mu = scaled.inverse_mu();
            let parts = || DualParts {
                grasp: &grasp,
                torque_rows: scaled.torque_rows(),
                torque_bounds: scaled
                    .torque_rows()
                    .iter()
                    .map(|row| (row.lower, row.upper))
                    .collect(),
                laws: inverse_mu
                    .iter()
                    .map(|inverse| super::DualLaw::of([1.0 / inverse[0], 1.0 / inverse[1]], 0.0))
                    .collect(),
            };
            let wrench = scaled.wrench();
            let moved: [f64; 6] = std::array::from_fn(|k| 1.3 * wrench[k] + 0.01 * k as f64);
            let mut kept = super::DualEvaluator::from_parts(parts(), wrench, Objective::Total);
            let string: Vec<f64> = (0..kept.dimension())
                .map(|k| 0.1 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            kept.evaluate(&string);
            let forces = kept.forces().to_vec();
            kept.move_wrench(moved, 1.0);
            assert_eq!(
                kept.last_string, string,
                "seed {seed}: the evaluation is kept"
            );
            let mut fresh = super::DualEvaluator::from_parts(parts(), moved, Objective::Total);
            let energy = fresh.evaluate(&string);
            assert_eq!(fresh.forces(), forces.as_slice(), "seed {seed}");
            assert!(
                (kept.last_energy - energy).abs() <= 1e-13 * energy.abs().max(1.0),
                "seed {seed}: {} against {energy}",
                kept.last_energy
            );
        }
    }
}
