//! The dual encoding (`"encoding": "dual"`): a string is the Lagrange multipliers
//! `y = (lambda, nu)` of the 6 equilibrium rows and the K joint-torque rows, whatever the
//! number of contacts. The problem is convex, so its dual function
//!
//! `d(y) = lambda . w - sum_k sigma_k(nu_k) + sum_i min_{r_i in K_i} (1/2 |r_i|^2 - p_i . r_i)`,
//! with `p = G^T lambda - A^T nu` and `sigma_k(nu) = nu u_k if nu > 0 else nu l_k` (the
//! support function of the torque box `[l_k, u_k]`),
//!
//! is concave, and its maximum equals the primal minimum of `1/2 |r|^2` (strong duality:
//! the cones and the box are closed convex sets, and a feasible grasp is assumed). The
//! inner minimum is the Euclidean projection `r_i = Pi_K(p_i)` with value
//! `-1/2 |Pi_K(p_i)|^2`: closed form for isotropic cones, a safeguarded 1-D Newton
//! iteration on the KKT multiplier for orthotropic ones (see [`project`]). The energy of a
//! string is `-d(y)`: smooth (C^1 with Lipschitz gradient) in only 6 + K numbers, which an
//! ES with a learned covariance minimises much faster than the 3n - 6 null-space
//! coordinates whose energy has kinks along every active cone.
//!
//! The forces `r(y)` lie in the cones by construction but balance the load only at the
//! dual optimum (`G r(y) - w` is minus the gradient of `d` in `lambda`). The EP (see
//! `strategy::dual`) moves them onto the balanced set by the null-space correction
//! `r - G^+ (G r - w)` and pulls the result inside along a ray from a strictly feasible
//! anchor, which it finds first by shrinking every cone and torque box by a margin
//! ([`DualEvaluator::set_margin`]): `min over r in K + eps e_n` shifts the projection, and
//! the solution of the shrunk problem, once corrected, is strictly inside the true one.

use std::sync::{Arc, OnceLock};

use nalgebra::{DMatrix, SymmetricEigen};

use super::affine::{DualParts, Evaluator, torques_of};
use crate::grasp::TorqueRow;
use crate::method::Objective;

/// How close to 1 the orthotropic projection's multiplier may come before its Jacobian
/// is taken by central differences (the closed form loses eps / |1 - s|).
const ORTHOTROPIC_SINGULAR: f64 = 1e-6;
/// Relative size below which an eigenvalue of `G G^T` counts as zero (as in `affine`).
const RANK_TOLERANCE: f64 = 1e-10;
/// The least squared Cholesky pivot of `G G^T`, relative to its largest diagonal entry,
/// for which `least_norm_start` solves by Cholesky rather than the pseudo-inverse.
const CHOLESKY_PIVOT: f64 = 1e-6;
/// Newton iterations of the orthotropic projection: it converges quadratically within a
/// handful; the cap only guards against a pathological bracket.
const PROJECTION_ITERATIONS: usize = 100;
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

/// Evaluates dual strings; allocates nothing per evaluation. Its matrices are shared
/// between clones (they never change).
#[derive(Debug, Clone)]
pub struct DualEvaluator {
    contacts: usize,
    /// `G^T`, 3n x 6, row-major: `p = G^T lambda - A^T nu`, the torque part sparse.
    grasp_transpose: Arc<[f64]>,
    columns: usize,
    /// Scaled `G`, 6 x 3n row-major, for the unbalanced wrench.
    grasp: Arc<[f64]>,
    /// The torque rows (sparse, unit rows over their contact's forces), their scaled
    /// bounds, and scratch for their torques.
    torque_rows: Arc<[TorqueRow]>,
    /// The torque rows' indices contact by contact: contact `c`'s are
    /// `rows_by_contact[contact_rows[c]..contact_rows[c + 1]]`.
    rows_by_contact: Arc<[usize]>,
    contact_rows: Arc<[usize]>,
    bounds: Vec<(f64, f64)>,
    scratch_torques: Vec<f64>,
    wrench: [f64; 6],
    mu: Vec<[f64; 2]>,
    objective: Objective,
    /// Every cone is shifted up by this much along its axis and every torque box shrunk
    /// by it (scaled units): strictly feasible answers for the anchor search.
    margin: f64,
    /// The load's force scale in these units: 1 when they are the load's own frame's,
    /// another when a load is written into a grasp kept in another load's frame
    /// (`exact::prepared`). The Newton steps judge their gradient against it.
    force_scale: f64,
    /// `(G G^T)^+`, 6 x 6, for the least-norm multipliers of a load (computed on first
    /// use: the exact solver's polish starts from multipliers of its own).
    gram_inverse: OnceLock<DMatrix<f64>>,
    /// Scratch: the multipliers of a string, the induced `p`, and the forces of the last
    /// string evaluated.
    scratch_y: Vec<f64>,
    scratch_p: Vec<f64>,
    forces: Vec<f64>,
    /// Per contact, the last projection (objective `total`) and where it lies; the last
    /// string evaluated and its energy (empty after the margin changed or the wrench was
    /// set, kept with its energy moved when the wrench was moved: `move_wrench`).
    boundary: Vec<([f64; 3], Projected)>,
    last_string: Vec<f64>,
    last_energy: f64,
    /// Scratch of the Newton step.
    newton: Option<Box<NewtonWork>>,
}

/// The Newton step's vectors, sized on first use.
#[derive(Debug, Clone, Default)]
struct NewtonWork {
    /// Per variable of `(lambda, nu)`: the energy's gradient, the side of zero its
    /// multiplier moves on (0 for `lambda`, NaN when held), and the step's origin.
    gradient: Vec<f64>,
    side: Vec<f64>,
    origin: Vec<f64>,
    /// The variables that move (every `lambda`, then the moving torque multipliers
    /// contact by contact) and their step.
    free: Vec<usize>,
    step: Vec<f64>,
    /// The Hessian's pieces (see `newton_step_with`): the `lambda` block (row-major,
    /// lower part); per torque row, contact by contact, its index, `b`, `J b` and its
    /// coupling to `lambda`.
    lambda_block: Vec<f64>,
    row_curvature: Vec<(usize, [f64; 3], [f64; 3])>,
    coupling: Vec<[f64; 6]>,
    /// Scratch of the elimination: the Schur complement over `lambda` and its right-hand
    /// side, one contact's block, and per moving torque row `D^-1 C` and `D^-1 g`.
    schur: Vec<f64>,
    block: Vec<f64>,
    eliminated: Vec<([f64; 6], f64)>,
    moving: Vec<usize>,
    column: Vec<f64>,
    /// The Levenberg-Marquardt damping, kept from step to step (0: not set yet).
    damping: f64,
    /// Per contact: the Jacobian of its cone's projection at the step's origin.
    jacobians: Vec<[[f64; 3]; 3]>,
    /// Whether the last step found the multipliers optimal (see `newton_at_optimum`), and
    /// the largest moving multiplier's gradient it started from, relative.
    at_optimum: bool,
    stationarity: f64,
}

impl NewtonWork {
    fn resize(&mut self, dimension: usize) {
        for vector in [
            &mut self.gradient,
            &mut self.side,
            &mut self.origin,
            &mut self.step,
        ] {
            vector.resize(dimension, 0.0);
        }
    }
}

impl DualEvaluator {
    /// Builds the dual of the grasp that `evaluator` (a null-space evaluator) encodes,
    /// under the balancing wrench `wrench` (scaled).
    pub fn new(evaluator: &Evaluator, wrench: [f64; 6], objective: Objective) -> DualEvaluator {
        DualEvaluator::from_parts(evaluator.dual_parts(), wrench, objective)
    }

    /// The dual of the grasp whose scaled `G` (6 x 3n, local force components), unit
    /// torque rows with their scaled bounds, and inverse friction coefficients are
    /// `parts`, under the balancing wrench `wrench` in the same units.
    pub fn from_parts(
        parts: DualParts<'_>,
        wrench: [f64; 6],
        objective: Objective,
    ) -> DualEvaluator {
        let (grasp, torque_rows, bounds, inverse_mu) = (
            parts.grasp,
            parts.torque_rows,
            parts.torque_bounds,
            parts.inverse_mu,
        );
        let contacts = inverse_mu.len();
        let torques = torque_rows.len();
        let columns = 6 + torques;
        let mut grasp_transpose = vec![0.0; 3 * contacts * 6];
        for force in 0..3 * contacts {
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
            grasp_transpose: grasp_transpose.into(),
            columns,
            grasp: row_major(grasp).into(),
            torque_rows: torque_rows.into(),
            rows_by_contact: rows_by_contact.into(),
            contact_rows: contact_rows.into(),
            bounds,
            scratch_torques: vec![0.0; torques],
            wrench,
            mu: inverse_mu
                .iter()
                .map(|inverse| [1.0 / inverse[0], 1.0 / inverse[1]])
                .collect(),
            objective,
            margin: 0.0,
            force_scale: 1.0,
            gram_inverse: OnceLock::new(),
            scratch_y: vec![0.0; columns],
            scratch_p: vec![0.0; 3 * contacts],
            forces: vec![0.0; 3 * contacts],
            boundary: vec![([0.0; 3], Projected::Apex); contacts],
            last_string: Vec::new(),
            last_energy: f64::NAN,
            newton: None,
        }
    }

    /// The contacts whose forces the multipliers induce.
    pub fn contacts(&self) -> usize {
        self.contacts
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
        let factored = cholesky_solve(&mut gram, 6, &mut string[..6])
            && (0..6).all(|i| gram[7 * i] * gram[7 * i] > CHOLESKY_PIVOT * largest);
        if factored {
            string
        } else {
            self.least_norm_multipliers()
        }
    }

    /// `G G^T` (scaled), row-major.
    fn gram(&self) -> [f64; 36] {
        let columns = 3 * self.contacts;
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
        let eigen = SymmetricEigen::new(gram);
        let largest = eigen.eigenvalues.amax();
        let mut inverse = DMatrix::zeros(6, 6);
        for index in 0..6 {
            let value = eigen.eigenvalues[index];
            if value > RANK_TOLERANCE * largest.max(f64::MIN_POSITIVE) {
                let vector = eigen.eigenvectors.column(index);
                inverse += vector * vector.transpose() / value;
            }
        }
        inverse
    }

    /// The forces (3n, scaled) of the last string evaluated.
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
            let p = &mut self.scratch_p[3 * row.contact..3 * row.contact + 3];
            for (value, entry) in p.iter_mut().zip(&row.row) {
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
        for (((p, force), mu), boundary) in self
            .scratch_p
            .chunks_exact(3)
            .zip(self.forces.chunks_exact_mut(3))
            .zip(&self.mu)
            .zip(self.boundary.iter_mut())
        {
            // r = eps e_n + r' with r' in the cone: the inner minimum of
            // 1/2 |r|^2 - p . r becomes that of r' against q = p - eps e_n.
            match self.objective {
                Objective::Total => {
                    *boundary = project_keeping([p[0] - margin, p[1], p[2]], *mu, boundary.1);
                    let projected = boundary.0;
                    let squared = projected.iter().map(|x| x * x).sum::<f64>();
                    dual += 0.5 * margin * margin - margin * p[0] - 0.5 * squared;
                    force[0] = projected[0] + margin;
                    force[1] = projected[1];
                    force[2] = projected[2];
                }
                Objective::Normal => {
                    // Only 1/2 r_n^2 is minimised; the tangential forces can take the
                    // whole cone's worth of p_t: max over the ellipse of p_t . t is
                    // r_n |(mu_1 p_1, mu_2 p_2)|.
                    let scaled = [mu[0] * p[1], mu[1] * p[2]];
                    let reach = (scaled[0] * scaled[0] + scaled[1] * scaled[1]).sqrt();
                    let push = p[0] + reach;
                    let normal = (push - margin).max(0.0);
                    dual +=
                        0.5 * (margin + normal) * (margin + normal) - margin * p[0] - normal * push;
                    force[0] = margin + normal;
                    if reach > 0.0 {
                        force[1] = normal * mu[0] * scaled[0] / reach;
                        force[2] = normal * mu[1] * scaled[1] / reach;
                    } else {
                        force[1] = 0.0;
                        force[2] = 0.0;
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
        torques_of(&self.torque_rows, &self.forces, &mut self.scratch_torques);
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
        for (contact, mu) in self.mu.iter().enumerate() {
            let p = &self.scratch_p[3 * contact..3 * contact + 3];
            let (projected, side) = self.boundary[contact];
            work.jacobians.push(projection_jacobian_at(
                [p[0] - margin, p[1], p[2]],
                *mu,
                projected,
                side,
            ));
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
            // `G_c^T`, 3 x 6 (contiguous in `grasp_transpose`), and `M = J_c G_c^T`, whose
            // columns are `J_c g_j`: six lanes a row, as the sums below run.
            let rows = &self.grasp_transpose[18 * contact..18 * contact + 18];
            let mut transposed = [[0.0; 6]; 3];
            for (k, row) in transposed.iter_mut().enumerate() {
                row.copy_from_slice(&rows[6 * k..6 * k + 6]);
            }
            let side = self.boundary[contact].1;
            let bent = match side {
                // The identity: `M = G_c^T`.
                Projected::Inside => transposed,
                Projected::Apex => [[0.0; 6]; 3],
                Projected::Circle(_) | Projected::Ellipse(_) => {
                    let mut bent = [[0.0; 6]; 3];
                    for (k, bent) in bent.iter_mut().enumerate() {
                        for j in 0..6 {
                            bent[j] = jacobian[k][0] * transposed[0][j]
                                + jacobian[k][1] * transposed[1][j]
                                + jacobian[k][2] * transposed[2][j];
                        }
                    }
                    bent
                }
            };
            if side != Projected::Apex {
                // The `lambda` block gains `G_c M` (the whole square; its lower part is read).
                for i in 0..6 {
                    let (g0, g1, g2) = (transposed[0][i], transposed[1][i], transposed[2][i]);
                    let row = &mut work.lambda_block[6 * i..6 * i + 6];
                    for j in 0..6 {
                        row[j] += g0 * bent[0][j] + g1 * bent[1][j] + g2 * bent[2][j];
                    }
                }
            }
            for &k in
                &self.rows_by_contact[self.contact_rows[contact]..self.contact_rows[contact + 1]]
            {
                let row = &self.torque_rows[k];
                let b = [-row.row[0], -row.row[1], -row.row[2]];
                let jb = [
                    dot3(&jacobian[0], &b),
                    dot3(&jacobian[1], &b),
                    dot3(&jacobian[2], &b),
                ];
                let mut coupling = [0.0; 6];
                for (j, value) in coupling.iter_mut().enumerate() {
                    *value = b[0] * bent[0][j] + b[1] * bent[1][j] + b[2] * bent[2][j];
                }
                work.row_curvature.push((k, b, jb));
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
                    .map(|&(k, _, _)| 6 + k)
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
                        .filter(|(k, _, _)| !work.side[6 + k].is_nan())
                        .map(|(_, b, jb)| dot3(b, jb)),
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
            let contact = self.torque_rows[work.row_curvature[first].0].contact;
            let mut end = first;
            while end < work.row_curvature.len()
                && self.torque_rows[work.row_curvature[end].0].contact == contact
            {
                end += 1;
            }
            let mut moving = std::mem::take(&mut work.moving);
            moving.clear();
            moving.extend(
                (first..end).filter(|&at| !work.side[6 + work.row_curvature[at].0].is_nan()),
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
                    let (_, b, _) = work.row_curvature[i];
                    let (_, _, jb) = work.row_curvature[j];
                    work.block.push(dot3(&b, &jb));
                }
            }
            for i in 0..size {
                work.block[i * size + i] += ridge;
            }
            if !cholesky_factor(&mut work.block, size) {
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
                        -work.gradient[6 + work.row_curvature[at].0]
                    };
                }
                cholesky_substitute(&work.block, size, &mut column);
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
        if !cholesky_factor(&mut work.schur, 6) {
            return false;
        }
        cholesky_substitute(&work.schur, 6, &mut right);
        work.step[..6].copy_from_slice(&right);
        for (place, (solved, solved_right)) in work.eliminated.iter().enumerate() {
            let moved: f64 = solved.iter().zip(&right).map(|(x, d)| x * d).sum();
            work.step[6 + place] = solved_right - moved;
        }
        work.step[..work.free.len()]
            .iter()
            .all(|value| value.is_finite())
    }

    /// The unbalanced wrench `|G r - w|` and the worst torque-limit excess of the last
    /// forces evaluated (scaled): how far `r(y)` is from feasible.
    pub fn residual(&mut self) -> f64 {
        let mut unbalanced = [0.0; 6];
        self.unbalanced_wrench(&mut unbalanced);
        torques_of(&self.torque_rows, &self.forces, &mut self.scratch_torques);
        self.residual_of(&unbalanced)
    }

    /// `G r - w` for the last forces evaluated (scaled): the energy's gradient in
    /// `lambda`.
    fn unbalanced_wrench(&self, out: &mut [f64]) {
        let columns = 3 * self.contacts;
        for (row, (value, w)) in out.iter_mut().zip(&self.wrench).enumerate() {
            *value = self.grasp[row * columns..(row + 1) * columns]
                .iter()
                .zip(&self.forces)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                - w;
        }
    }

    /// [`DualEvaluator::residual`] from the unbalanced wrench and the torques already in
    /// `scratch_torques`.
    fn residual_of(&self, unbalanced: &[f64]) -> f64 {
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

/// The Euclidean projection of `p = (p_n, p_1, p_2)` onto the cone
/// `|(r_1/mu_1, r_2/mu_2)| <= r_n`.
///
/// Inside: `p`. In the polar cone (`-p_n >= |(mu_1 p_1, mu_2 p_2)|`): zero. Otherwise
/// the projection is on the boundary, and the KKT conditions of
/// `min |r - p|^2, (r_1/mu_1)^2 + (r_2/mu_2)^2 - r_n^2 <= 0` with multiplier `s/2` give
/// `r_j = p_j mu_j^2 / (mu_j^2 + s)`, `r_n = p_n / (1 - s)`. On the boundary
/// `r_n = T(s) = |(p_j mu_j / (mu_j^2 + s))_j|`, so `s` is the root of
/// `psi(s) = (1 - s) T(s) - p_n`, which is strictly decreasing on `s > 0`, positive at 0
/// (p outside the cone) and tends to `-|(mu_j p_j)| - p_n < 0` (p not in the polar cone):
/// one root, found by Newton's method kept inside a bracket. Isotropic cones have it in
/// closed form.
#[inline]
pub fn project(p: [f64; 3], mu: [f64; 2]) -> [f64; 3] {
    project_keeping(p, mu, Projected::Apex).0
}

/// Where a point's projection onto its cone lies, with what the projection's Jacobian
/// needs of it ([`projection_jacobian_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Projected {
    /// Inside the cone: the point itself.
    Inside,
    /// In the polar cone: the apex.
    Apex,
    /// On a circular cone's boundary; the point's tangential size `|q_t|`.
    Circle(f64),
    /// On an orthotropic cone's boundary; the KKT multiplier `s` of the boundary.
    Ellipse(f64),
}

/// [`project`], with where the projection lies. `hint`, when it is an orthotropic
/// boundary's, is that of a nearby point (the contact's previous evaluation), where the
/// 1-D Newton iteration starts.
fn project_keeping(p: [f64; 3], mu: [f64; 2], hint: Projected) -> ([f64; 3], Projected) {
    let [normal, first, second] = p;
    if mu[0] == mu[1] {
        // The circular cone in closed form: inside when `|p_t| <= mu p_n`, in the polar
        // cone when `mu |p_t| <= -p_n`, else `r_n = (p_n + mu |p_t|) / (1 + mu^2)`.
        let mu = mu[0];
        let tangential = (first * first + second * second).sqrt();
        if tangential <= mu * normal {
            return (p, Projected::Inside);
        }
        if mu * tangential <= -normal {
            return ([0.0; 3], Projected::Apex);
        }
        let projected_normal = (normal + mu * tangential) / (1.0 + mu * mu);
        let scale = mu * projected_normal / tangential;
        return (
            [projected_normal, first * scale, second * scale],
            Projected::Circle(tangential),
        );
    }
    let u = first / mu[0];
    let v = second / mu[1];
    if (u * u + v * v).sqrt() <= normal {
        return (p, Projected::Inside);
    }
    let c = [first * mu[0], second * mu[1]];
    let reach = (c[0] * c[0] + c[1] * c[1]).sqrt();
    if reach <= -normal {
        return ([0.0; 3], Projected::Apex);
    }
    let hint = match hint {
        Projected::Ellipse(s) => s,
        _ => f64::NAN,
    };
    let (projected, s) = orthotropic_boundary(p, mu, hint);
    (projected, Projected::Ellipse(s))
}

/// The projection of `p` onto the boundary of an orthotropic cone (`p` neither inside
/// it nor in its polar cone), and the KKT multiplier `s` of the boundary constraint (see
/// [`project`]).
fn orthotropic_boundary(p: [f64; 3], mu: [f64; 2], hint: f64) -> ([f64; 3], f64) {
    let [normal, first, second] = p;
    let c = [first * mu[0], second * mu[1]];
    let reach = (c[0] * c[0] + c[1] * c[1]).sqrt();
    let squares = [mu[0] * mu[0], mu[1] * mu[1]];
    let tangential_of = |s: f64| -> (f64, f64) {
        // (Two reciprocals, not four divisions: the iteration's path is their latency.)
        let inverse = [1.0 / (squares[0] + s), 1.0 / (squares[1] + s)];
        let a = c[0] * inverse[0];
        let b = c[1] * inverse[1];
        let t = (a * a + b * b).sqrt();
        // dT/ds = -(1/T) sum c_j^2 / (mu_j^2 + s)^3
        let derivative = if t > 0.0 {
            -(a * a * inverse[0] + b * b * inverse[1]) / t
        } else {
            0.0
        };
        (t, derivative)
    };
    let psi = |s: f64| -> (f64, f64) {
        let (t, dt) = tangential_of(s);
        ((1.0 - s) * t - normal, -t + (1.0 - s) * dt)
    };
    // Bracket: psi(0) > 0; psi(1) = -p_n (no T needed) <= 0 when p_n >= 0, else grow
    // the upper end.
    let (mut low, mut high) = (0.0_f64, 1.0_f64);
    if -normal > 0.0 {
        low = high;
        high *= 2.0;
        while psi(high).0 > 0.0 && high < 1e300 {
            low = high;
            high *= 2.0;
        }
    }
    // Start from the multiplier of a nearby point's projection when there is one (the
    // previous evaluation's, a Newton step away), else from the isotropic root with the
    // mean friction coefficient.
    let guess = if hint > low && hint < high {
        hint
    } else {
        let mean = 0.5 * (mu[0] + mu[1]);
        let tangential = (first * first + second * second).sqrt();
        (mean * tangential - normal * mean * mean) / (mean * tangential + normal)
    };
    let mut s = if guess > low && guess < high {
        guess
    } else {
        0.5 * (low + high)
    };
    // psi is computed to about eps (|p_n| + T): below a few of those, it is zero.
    let round_off = 8.0 * f64::EPSILON * (normal.abs() + reach / squares[0].min(squares[1]));
    for _ in 0..PROJECTION_ITERATIONS {
        let (value, slope) = psi(s);
        if value.abs() <= round_off {
            // At round-off, and one Newton step further (its value and slope are at
            // hand): a start as close as the hint meets the test at once, `s` then only
            // as exact as the test, and the dual's steps stalled on a nearly flat dual
            // (2.7e-7 from Clarabel's forces, `examples/force_agreement.rs`).
            let newton = s - value / slope;
            if slope < 0.0 && newton > low && newton < high {
                s = newton;
            }
            break;
        }
        if high - low <= 1e-15 * high {
            break;
        }
        if value > 0.0 {
            low = s;
        } else {
            high = s;
        }
        let newton = s - value / slope;
        let next = if slope < 0.0 && newton > low && newton < high {
            newton
        } else {
            0.5 * (low + high)
        };
        s = next;
    }
    let a = first * squares[0] / (squares[0] + s);
    let b = second * squares[1] / (squares[1] + s);
    // On the boundary exactly: r_n = |(r_1/mu_1, r_2/mu_2)|.
    let projected_normal = ((a / mu[0]).powi(2) + (b / mu[1]).powi(2)).sqrt();
    ([projected_normal, a, b], s)
}

/// A torque box `[lower, upper]` shrunk by `margin` on each side (to its middle when
/// it is thinner than that).
fn shrunk(lower: f64, upper: f64, margin: f64) -> (f64, f64) {
    let (lower, upper) = (lower + margin, upper - margin);
    if lower > upper {
        let middle = 0.5 * (lower + upper);
        (middle, middle)
    } else {
        (lower, upper)
    }
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Solves `A x = b` in place for a symmetric positive definite `A` (its lower part,
/// row-major `size x size`, overwritten by its Cholesky factor); false unless every
/// pivot is positive and finite.
fn cholesky_solve(a: &mut [f64], size: usize, b: &mut [f64]) -> bool {
    if !cholesky_factor(a, size) {
        return false;
    }
    cholesky_substitute(a, size, b);
    b.iter().all(|value| value.is_finite())
}

/// The Cholesky factor of a symmetric positive definite `A` (its lower part, row-major
/// `size x size`) in place; false unless every pivot is positive and finite.
///
/// (It divides by each pivot: multiplying by reciprocals, a little faster, moved the
/// Newton steps' end on a nearly flat dual from 2.0e-10 of Clarabel's forces to 2.7e-9,
/// `examples/force_agreement.rs`.)
#[inline(always)]
fn cholesky_factor(a: &mut [f64], size: usize) -> bool {
    for j in 0..size {
        let mut pivot = a[size * j + j];
        for k in 0..j {
            pivot -= a[size * j + k] * a[size * j + k];
        }
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let diagonal = pivot.sqrt();
        a[size * j + j] = diagonal;
        for i in j + 1..size {
            let mut value = a[size * i + j];
            for k in 0..j {
                value -= a[size * i + k] * a[size * j + k];
            }
            a[size * i + j] = value / diagonal;
        }
    }
    true
}

/// Solves `L L^T x = b` in place, `L` from [`cholesky_factor`].
#[inline(always)]
fn cholesky_substitute(a: &[f64], size: usize, b: &mut [f64]) {
    for i in 0..size {
        let mut value = b[i];
        for k in 0..i {
            value -= a[size * i + k] * b[k];
        }
        b[i] = value / a[size * i + i];
    }
    for i in (0..size).rev() {
        let mut value = b[i];
        for k in i + 1..size {
            value -= a[size * k + i] * b[k];
        }
        b[i] = value / a[size * i + i];
    }
}

/// The Jacobian `dPi/dq` of [`project`] at `q` (symmetric; at a kink, one of the
/// one-sided limits): the identity inside the cone, zero in its polar cone, and on the
/// boundary in closed form for an isotropic cone and by implicit differentiation for an
/// orthotropic one.
#[cfg(test)]
fn projection_jacobian(q: [f64; 3], mu: [f64; 2]) -> [[f64; 3]; 3] {
    let (projected, side) = project_keeping(q, mu, Projected::Apex);
    projection_jacobian_at(q, mu, projected, side)
}

/// [`projection_jacobian`] at `q` whose projection ([`project_keeping`]) is `projected`,
/// lying where `side` says: neither the case nor the orthotropic boundary is sought
/// again.
fn projection_jacobian_at(
    q: [f64; 3],
    mu: [f64; 2],
    projected: [f64; 3],
    side: Projected,
) -> [[f64; 3]; 3] {
    let [normal, first, second] = q;
    let s = match side {
        Projected::Inside => return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        Projected::Apex => return [[0.0; 3]; 3],
        Projected::Circle(tangential) => {
            // Pi = (a, mu a t), a = (q_n + mu |q_t|) / (1 + mu^2), t = q_t / |q_t|.
            let mu = mu[0];
            let t = [first / tangential, second / tangential];
            let a = projected[0];
            let c = 1.0 / (1.0 + mu * mu);
            let bend = mu * a / tangential;
            let mut jacobian = [[0.0; 3]; 3];
            jacobian[0][0] = c;
            for j in 0..2 {
                jacobian[0][j + 1] = c * mu * t[j];
                jacobian[j + 1][0] = c * mu * t[j];
                for k in 0..2 {
                    let identity = if j == k { 1.0 } else { 0.0 };
                    jacobian[j + 1][k + 1] =
                        c * mu * mu * t[j] * t[k] + bend * (identity - t[j] * t[k]);
                }
            }
            return jacobian;
        }
        Projected::Ellipse(s) => s,
    };
    // By implicit differentiation of the boundary's KKT conditions `r - q + s grad g(r) =
    // 0`, `g(r) = 0` (`g = 1/2 (|(r_1/mu_1, r_2/mu_2)|^2 - r_n^2)`): with `M = I + s
    // Hess g` (diagonal) and `a = grad g(r)`, `J = M^-1 - (M^-1 a)(M^-1 a)^T / (a^T M^-1 a)`.
    let r = projected;
    let squares = [mu[0] * mu[0], mu[1] * mu[1]];
    // Near s = 1 (q_n near 0) M's first entry 1 / (1 - s) cancels against the rank-one
    // term to about eps / (1 - s): central differences there.
    let singular = (1.0 - s).abs() < ORTHOTROPIC_SINGULAR;
    let m_inverse = [
        1.0 / (1.0 - s),
        squares[0] / (squares[0] + s),
        squares[1] / (squares[1] + s),
    ];
    let a = [-r[0], r[1] / squares[0], r[2] / squares[1]];
    let ma = [
        m_inverse[0] * a[0],
        m_inverse[1] * a[1],
        m_inverse[2] * a[2],
    ];
    let curvature = a[0] * ma[0] + a[1] * ma[1] + a[2] * ma[2];
    let mut jacobian = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let diagonal = if i == j { m_inverse[i] } else { 0.0 };
            jacobian[i][j] = diagonal - ma[i] * ma[j] / curvature;
        }
    }
    if !singular && jacobian.iter().flatten().all(|value| value.is_finite()) {
        return jacobian;
    }
    let size = normal.abs().max(first.abs()).max(second.abs());
    let h = 1e-6 * size.max(f64::MIN_POSITIVE);
    for k in 0..3 {
        let (mut plus, mut minus) = (q, q);
        plus[k] += h;
        minus[k] -= h;
        let (high, low) = (project(plus, mu), project(minus, mu));
        for j in 0..3 {
            jacobian[j][k] = (high[j] - low[j]) / (2.0 * h);
        }
    }
    jacobian
}

#[cfg(test)]
mod tests {
    use super::{project, projection_jacobian};

    /// A moved wrench keeps the last evaluation: its forces are the same and its energy is
    /// the one a fresh evaluation under the new wrench finds, to round-off.
    #[test]
    fn a_moved_wrench_keeps_the_last_evaluation() {
        use crate::certify::Scaled;
        use crate::ep::affine::DualParts;
        use crate::method::Objective;
        for seed in 0..20 {
            let input =
                crate::scenario::feasible(seed, 3 + (seed % 5) as usize, Default::default());
            let problem = crate::Problem::from_input(&input, 64).expect("valid");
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
                inverse_mu: &inverse_mu,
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

    /// The projection's Jacobian (closed form, implicit differentiation) is its central
    /// difference quotient, on points inside, in the polar cone and on every side of an
    /// isotropic and an orthotropic cone.
    #[test]
    fn projection_jacobian_is_the_derivative_of_the_projection() {
        let cones = [[0.5, 0.5], [0.4, 0.9], [1.3, 0.2]];
        let mut checked = 0;
        for mu in cones {
            for i in 0..9 {
                for k in 0..12 {
                    let angle = k as f64 * 0.53 + 0.1;
                    let radius = 0.3 + 0.4 * i as f64;
                    let q = [
                        1.0 - 0.35 * i as f64,
                        radius * angle.cos(),
                        radius * angle.sin(),
                    ];
                    let jacobian = projection_jacobian(q, mu);
                    let h = 1e-7;
                    for column in 0..3 {
                        let (mut plus, mut minus) = (q, q);
                        plus[column] += h;
                        minus[column] -= h;
                        let (high, low) = (project(plus, mu), project(minus, mu));
                        for row in 0..3 {
                            let quotient = (high[row] - low[row]) / (2.0 * h);
                            assert!(
                                (jacobian[row][column] - quotient).abs() <= 1e-5,
                                "q {q:?}, mu {mu:?}: J[{row}][{column}] = {} against {quotient}",
                                jacobian[row][column]
                            );
                        }
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 3 * 9 * 12);
    }

    /// The projection is the nearest point of the cone: no cone point sampled on a fine
    /// grid is nearer, and the answer is in the cone.
    #[test]
    fn projection_is_the_nearest_cone_point() {
        let cases = [
            ([0.3, 2.0, -1.0], [0.4, 0.9]),
            ([-0.2, 0.5, 0.7], [0.8, 0.3]),
            ([1.0, 3.0, 0.0], [0.5, 0.5]),
            ([0.0, 1.0, 1.0], [0.6, 0.2]),
        ];
        for (p, mu) in cases {
            let r = project(p, mu);
            let distance =
                |q: [f64; 3]| -> f64 { (0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f64>() };
            let excess = ((r[1] / mu[0]).powi(2) + (r[2] / mu[1]).powi(2)).sqrt() - r[0];
            assert!(excess <= 1e-12, "{p:?}: excess {excess}");
            let best = distance(r);
            for i in 0..=200 {
                let n = 3.0 * i as f64 / 200.0;
                for k in 0..360 {
                    let angle = (k as f64).to_radians();
                    let q = [n, n * mu[0] * angle.cos(), n * mu[1] * angle.sin()];
                    assert!(distance(q) >= best - 1e-9, "{p:?}: {q:?} nearer than {r:?}");
                }
            }
        }
    }
}
