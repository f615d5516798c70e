//! The primal-dual interior-point iteration on the homogeneous self-dual embedding,
//! Clarabel's algorithm step for step (`solver/core/solver.rs`, `implementations/
//! default/{variables,residuals,info,kktsystem}.rs`): the same initial point, Mehrotra
//! predictor-corrector steps with the same centring, step lengths and termination
//! tests, and the same sign conventions for `x`, `s` and `z`. So an answer reads as
//! Clarabel's would: `x / tau` optimal when solved, and for an infeasible program the
//! iterate divided by `kappa`, whose `z` is the Farkas direction (`A^T z = 0`,
//! `b . z < 0`) our checks verify. Only the linear algebra differs ([`super::kkt`]); the
//! programs are already in well-scaled units ([`crate::scale::Frame`]), so there is no
//! equilibration.

use std::sync::LazyLock;

use clarabel::solver::SolverStatus;

use super::cones::Cones;
use super::kkt::Kkt;
use super::shape::Layout;
use crate::budget::{Budget, Interrupted};
use crate::exact::clarabel::{Precision, settings_for};

/// Termination tolerances: Clarabel's full ones at a precision, or its reduced ones for an
/// iteration that stopped early.
#[derive(Debug, Clone, Copy)]
struct Tolerances {
    gap_abs: f64,
    gap_rel: f64,
    feas: f64,
    infeas_abs: f64,
    infeas_rel: f64,
    ktratio: f64,
}

/// What stops and limits the iteration at a precision, read from the settings our
/// Clarabel runs use (`exact::clarabel::settings_for`): both solvers stop on the same
/// tests, written down once.
#[derive(Debug, Clone, Copy)]
struct Limits {
    full: Tolerances,
    reduced: Tolerances,
    max_iterations: u32,
    max_step_fraction: f64,
    min_terminate_step: f64,
}

impl Limits {
    fn of(precision: Precision) -> Limits {
        // Built once: Clarabel's settings hold strings, not for every solve.
        static TIGHT: LazyLock<Limits> = LazyLock::new(|| Limits::read(Precision::Tight));
        static STANDARD: LazyLock<Limits> = LazyLock::new(|| Limits::read(Precision::Standard));
        match precision {
            Precision::Tight => *TIGHT,
            Precision::Standard => *STANDARD,
        }
    }

    fn read(precision: Precision) -> Limits {
        let settings = settings_for(precision, false);
        Limits {
            full: Tolerances {
                gap_abs: settings.tol_gap_abs,
                gap_rel: settings.tol_gap_rel,
                feas: settings.tol_feas,
                infeas_abs: settings.tol_infeas_abs,
                infeas_rel: settings.tol_infeas_rel,
                ktratio: settings.tol_ktratio,
            },
            reduced: Tolerances {
                gap_abs: settings.reduced_tol_gap_abs,
                gap_rel: settings.reduced_tol_gap_rel,
                feas: settings.reduced_tol_feas,
                infeas_abs: settings.reduced_tol_infeas_abs,
                infeas_rel: settings.reduced_tol_infeas_rel,
                ktratio: settings.reduced_tol_ktratio,
            },
            max_iterations: settings.max_iter,
            max_step_fraction: settings.max_step_fraction,
            min_terminate_step: settings.min_terminate_step_length,
        }
    }
}

/// The duality gap (absolute or relative) below which every solve is refined.
const REFINE_BELOW_GAP: f64 = 1e-6;

/// A point of the embedding: `(x, s, z, tau, kappa)`.
#[derive(Debug, Default)]
pub(super) struct Iterate {
    pub(super) x: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) tau: f64,
    pub(super) kappa: f64,
}

impl Iterate {
    fn resize(&mut self, n: usize, m: usize) {
        self.x.clear();
        self.x.resize(n, 0.0);
        for vector in [&mut self.s, &mut self.z] {
            vector.clear();
            vector.resize(m, 0.0);
        }
        self.tau = 1.0;
        self.kappa = 1.0;
    }

    fn copy_from(&mut self, other: &Iterate) {
        self.x.copy_from_slice(&other.x);
        self.s.copy_from_slice(&other.s);
        self.z.copy_from_slice(&other.z);
        self.tau = other.tau;
        self.kappa = other.kappa;
    }
}

/// The residuals of the embedding at an iterate, and Clarabel's measures of progress.
#[derive(Debug, Default)]
struct Residuals {
    rx: Vec<f64>,
    rz: Vec<f64>,
    rtau: f64,
    rx_inf: Vec<f64>,
    rz_inf: Vec<f64>,
    px: Vec<f64>,
    dot_qx: f64,
    dot_bz: f64,
    dot_sz: f64,
    dot_xpx: f64,
}

#[derive(Debug, Default, Clone, Copy)]
struct Info {
    cost_primal: f64,
    cost_dual: f64,
    res_primal: f64,
    res_dual: f64,
    res_primal_inf: f64,
    res_dual_inf: f64,
    gap_abs: f64,
    gap_rel: f64,
    ktratio: f64,
}

/// The solver's state: the program's layout, the scalings, the factored system and
/// every vector an iteration touches, all sized once per shape.
#[derive(Debug, Default)]
pub(super) struct Ipm {
    pub(super) layout: Layout,
    pub(super) cones: Cones,
    kkt: Kkt,
    pub(super) v: Iterate,
    prev: Iterate,
    step: Iterate,
    rhs: Iterate,
    residuals: Residuals,
    info: Info,
    prev_info: Info,
    x1: Vec<f64>,
    z1: Vec<f64>,
    x2: Vec<f64>,
    z2: Vec<f64>,
    workx: Vec<f64>,
    workz: Vec<f64>,
    ds_const: Vec<f64>,
    norm_b: f64,
    norm_q: f64,
    /// The combined step's fraction of the way to the boundary (the run's [`Limits`]).
    max_step_fraction: f64,
}

/// How an iteration run ended: Clarabel's status and the iterations it took.
pub(super) struct Outcome {
    pub(super) status: SolverStatus,
    pub(super) iterations: u32,
}

impl Ipm {
    /// Sizes every vector for the loaded layout (no allocation when the sizes are those
    /// of the previous program).
    /// `keep` keeps the current iterate (of these sizes) for a warm start.
    pub(super) fn prepare(&mut self, keep: bool) {
        let (n, m) = (self.layout.n, self.layout.m);
        if !keep {
            self.v.resize(n, m);
        }
        for iterate in [&mut self.prev, &mut self.step, &mut self.rhs] {
            iterate.resize(n, m);
        }
        let r = &mut self.residuals;
        for vector in [
            &mut r.rx,
            &mut r.rx_inf,
            &mut r.px,
            &mut self.x1,
            &mut self.x2,
            &mut self.workx,
        ] {
            vector.clear();
            vector.resize(n, 0.0);
        }
        for vector in [
            &mut r.rz,
            &mut r.rz_inf,
            &mut self.z1,
            &mut self.z2,
            &mut self.workz,
            &mut self.ds_const,
        ] {
            vector.clear();
            vector.resize(m, 0.0);
        }
        self.kkt.resize(&self.layout);
        self.norm_b = inf_norm(&self.layout.b);
        self.norm_q = inf_norm(&self.layout.q);
    }

    /// Runs the iteration on the loaded program from Clarabel's initial point, or from
    /// the previous answer (`warm`) when the program changed only in `b`. Leaves the
    /// answer, unscaled, in `self.v`.
    pub(super) fn solve(
        &mut self,
        precision: Precision,
        budget: &Budget,
        warm: bool,
    ) -> Result<Outcome, Interrupted> {
        let limits = Limits::of(precision);
        self.max_step_fraction = limits.max_step_fraction;
        let mut status;
        let mut iterations: u32 = 0;
        let started = (warm && self.warm_start()) || self.initial_point();
        if !started {
            return Ok(Outcome {
                status: SolverStatus::NumericalError,
                iterations,
            });
        }
        let mut alpha: f64;
        let unlimited = budget.is_unlimited();
        self.prev_info = Info::default();
        loop {
            self.update_residuals();
            let mu = (self.residuals.dot_sz + self.v.tau * self.v.kappa)
                / (self.cones.degree + 1) as f64;
            self.update_info();
            if !unlimited {
                budget.poll()?;
            }
            if let Some(done) = self.termination(&limits, iterations) {
                status = done;
                if status == SolverStatus::InsufficientProgress {
                    self.v.copy_from(&self.prev);
                    self.info = self.prev_info;
                }
                break;
            }
            // Early iterations need no refinement (their steps only have to be good
            // directions); near the optimum the systems are ill-conditioned and the
            // answer's accuracy is the solves' accuracy.
            self.kkt.refine = self.info.gap_rel.min(self.info.gap_abs) < REFINE_BELOW_GAP
                || self.info.ktratio > 1.0;
            if !self.cones.update_scaling(&self.v.s, &self.v.z) {
                status = SolverStatus::NumericalError;
                break;
            }
            iterations += 1;
            if !self.factor() {
                status = SolverStatus::NumericalError;
                break;
            }
            // Predictor.
            self.affine_rhs();
            if !self.step_solve(true) {
                status = SolverStatus::NumericalError;
                break;
            }
            alpha = self.step_length(false);
            let sigma = (1.0 - alpha).powi(3);
            let m = if iterations > 1 { 1.0 } else { alpha };
            // Corrector.
            self.combined_rhs(sigma, mu, m);
            if !self.step_solve(false) {
                status = SolverStatus::NumericalError;
                break;
            }
            alpha = self.step_length(true);
            if alpha <= limits.min_terminate_step {
                status = SolverStatus::InsufficientProgress;
                break;
            }
            self.prev_info = self.info;
            self.prev.copy_from(&self.v);
            self.add_step(alpha);
        }
        if matches!(
            status,
            SolverStatus::NumericalError
                | SolverStatus::InsufficientProgress
                | SolverStatus::MaxIterations
        ) && let Some(almost) = self.convergence(&limits.reduced, true)
        {
            status = almost;
        }
        let infeasible = matches!(
            status,
            SolverStatus::PrimalInfeasible
                | SolverStatus::DualInfeasible
                | SolverStatus::AlmostPrimalInfeasible
                | SolverStatus::AlmostDualInfeasible
        );
        let scale = 1.0 / if infeasible { self.v.kappa } else { self.v.tau };
        for value in self
            .v
            .x
            .iter_mut()
            .chain(&mut self.v.s)
            .chain(&mut self.v.z)
        {
            *value *= scale;
        }
        self.v.tau *= scale;
        self.v.kappa *= scale;
        Ok(Outcome { status, iterations })
    }

    /// Clarabel's initial point for symmetric cones: the solution of the KKT system at
    /// identity scaling, shifted into the cones.
    fn initial_point(&mut self) -> bool {
        self.kkt.refine = true;
        self.cones.set_identity_scaling();
        if !self.kkt.factor(&self.layout, &mut self.cones) {
            return false;
        }
        let layout = &self.layout;
        if layout.linear {
            self.workx.fill(0.0);
            if !self.kkt.solve(
                layout,
                &self.cones,
                (&self.workx, &layout.b),
                &mut self.v.x,
                &mut self.v.s,
            ) {
                return false;
            }
            for value in &mut self.v.s {
                *value = -*value;
            }
            for (work, q) in self.workx.iter_mut().zip(&layout.q) {
                *work = -q;
            }
            self.workz.fill(0.0);
            if !self.kkt.solve(
                layout,
                &self.cones,
                (&self.workx, &self.workz),
                &mut self.x1,
                &mut self.v.z,
            ) {
                return false;
            }
        } else {
            for (work, q) in self.workx.iter_mut().zip(&layout.q) {
                *work = -q;
            }
            if !self.kkt.solve(
                layout,
                &self.cones,
                (&self.workx, &layout.b),
                &mut self.v.x,
                &mut self.v.z,
            ) {
                return false;
            }
            for (s, z) in self.v.s.iter_mut().zip(&self.v.z) {
                *s = -z;
            }
        }
        self.cones.shift_to_interior(&mut self.v.s, true);
        self.cones.shift_to_interior(&mut self.v.z, false);
        self.v.tau = 1.0;
        self.v.kappa = 1.0;
        true
    }

    /// The previous answer (in `self.v`, unscaled) as the starting point, its `s` and
    /// `z` moved into the cones' interiors: for a program that changed only in `b` the
    /// optimum moves little, and the iteration starts near it. False when there is no
    /// usable previous answer.
    fn warm_start(&mut self) -> bool {
        let finite = self
            .v
            .x
            .iter()
            .chain(&self.v.s)
            .chain(&self.v.z)
            .all(|value| value.is_finite());
        if !finite || self.v.tau.is_nan() || self.v.tau <= 0.0 {
            return false;
        }
        // Shift both to a common, small margin relative to their size: far enough from
        // the boundary that the first steps are long.
        let size = inf_norm(&self.v.s).max(inf_norm(&self.v.z)).max(1e-8);
        self.cones.shift_to_margin(&mut self.v.s, 1e-3 * size, true);
        self.cones
            .shift_to_margin(&mut self.v.z, 1e-3 * size, false);
        self.v.tau = 1.0;
        self.v.kappa = 1e-3 * size;
        true
    }

    fn factor(&mut self) -> bool {
        if !self.kkt.factor(&self.layout, &mut self.cones) {
            return false;
        }
        // The constant right-hand side [-q; b].
        for (work, q) in self.workx.iter_mut().zip(&self.layout.q) {
            *work = -q;
        }
        self.kkt.solve(
            &self.layout,
            &self.cones,
            (&self.workx, &self.layout.b),
            &mut self.x2,
            &mut self.z2,
        )
    }

    fn update_residuals(&mut self) {
        let (layout, v, r) = (&self.layout, &self.v, &mut self.residuals);
        r.dot_qx = dot(&layout.q, &v.x);
        r.dot_bz = dot(&layout.b, &v.z);
        r.dot_sz = dot(&v.s, &v.z);
        layout.p_mul(&v.x, &mut r.px);
        r.dot_xpx = dot(&v.x, &r.px);
        layout.at_mul(&v.z, &mut r.rx_inf, -1.0, 0.0);
        r.rz_inf.copy_from_slice(&v.s);
        layout.a_mul(&v.x, &mut r.rz_inf, 1.0, 1.0);
        for i in 0..layout.n {
            r.rx[i] = -r.px[i] - v.tau * layout.q[i] + r.rx_inf[i];
        }
        for i in 0..layout.m {
            r.rz[i] = r.rz_inf[i] - v.tau * layout.b[i];
        }
        r.rtau = r.dot_qx + r.dot_bz + v.kappa + r.dot_xpx / v.tau;
    }

    fn update_info(&mut self) {
        let (v, r) = (&self.v, &self.residuals);
        let tau_inverse = 1.0 / v.tau;
        let half_xpx = r.dot_xpx * tau_inverse * tau_inverse / 2.0;
        let info = &mut self.info;
        info.cost_primal = r.dot_qx * tau_inverse + half_xpx;
        info.cost_dual = -r.dot_bz * tau_inverse - half_xpx;
        let (mut norm_x, mut norm_z, mut norm_s) = (norm(&v.x), norm(&v.z), norm(&v.s));
        info.res_primal_inf = norm(&r.rx_inf) / norm_z.max(1.0);
        info.res_dual_inf =
            (norm(&r.px) / norm_x.max(1.0)).max(norm(&r.rz_inf) / (norm_x + norm_s).max(1.0));
        norm_x *= tau_inverse;
        norm_z *= tau_inverse;
        norm_s *= tau_inverse;
        info.res_primal = norm(&r.rz) * tau_inverse / (self.norm_b + norm_x + norm_s).max(1.0);
        info.res_dual = norm(&r.rx) * tau_inverse / (self.norm_q + norm_x + norm_z).max(1.0);
        info.gap_abs = (info.cost_primal - info.cost_dual).abs();
        info.gap_rel = info.gap_abs / 1.0_f64.max(info.cost_primal.abs().min(info.cost_dual.abs()));
        info.ktratio = v.kappa * tau_inverse;
    }

    /// Clarabel's `check_termination`: a status when the iteration is done.
    fn termination(&self, limits: &Limits, iterations: u32) -> Option<SolverStatus> {
        let tolerances = &limits.full;
        if let Some(status) = self.convergence(tolerances, false) {
            return Some(status);
        }
        let (info, prev) = (&self.info, &self.prev_info);
        if iterations > 1 && (info.res_dual > prev.res_dual || info.res_primal > prev.res_primal) {
            if info.ktratio < f64::EPSILON * 100.0
                && (prev.gap_abs < tolerances.gap_abs || prev.gap_rel < tolerances.gap_rel)
            {
                return Some(SolverStatus::InsufficientProgress);
            }
            if info.ktratio < 1.0
                && ((info.res_dual > tolerances.feas * 100.0
                    && info.res_dual > prev.res_dual * 100.0)
                    || (info.res_primal > tolerances.feas * 100.0
                        && info.res_primal > prev.res_primal * 100.0))
            {
                return Some(SolverStatus::InsufficientProgress);
            }
        }
        (iterations == limits.max_iterations).then_some(SolverStatus::MaxIterations)
    }

    fn convergence(&self, t: &Tolerances, reduced: bool) -> Option<SolverStatus> {
        let (info, r) = (&self.info, &self.residuals);
        let (solved, primal, dual) = if reduced {
            (
                SolverStatus::AlmostSolved,
                SolverStatus::AlmostPrimalInfeasible,
                SolverStatus::AlmostDualInfeasible,
            )
        } else {
            (
                SolverStatus::Solved,
                SolverStatus::PrimalInfeasible,
                SolverStatus::DualInfeasible,
            )
        };
        let is_solved = (info.gap_abs < t.gap_abs || info.gap_rel < t.gap_rel)
            && info.res_primal < t.feas
            && info.res_dual < t.feas;
        if info.ktratio <= 1.0 && is_solved {
            Some(solved)
        } else if info.ktratio > 1000.0 / t.ktratio {
            if r.dot_bz < -t.infeas_abs && info.res_primal_inf < -t.infeas_rel * r.dot_bz {
                Some(primal)
            } else if r.dot_qx < -t.infeas_abs && info.res_dual_inf < -t.infeas_rel * r.dot_qx {
                Some(dual)
            } else {
                None
            }
        } else {
            None
        }
    }

    fn affine_rhs(&mut self) {
        self.rhs.x.copy_from_slice(&self.residuals.rx);
        self.rhs.z.copy_from_slice(&self.residuals.rz);
        self.cones.affine_ds(&mut self.rhs.s);
        self.rhs.tau = self.residuals.rtau;
        self.rhs.kappa = self.v.tau * self.v.kappa;
    }

    fn combined_rhs(&mut self, sigma: f64, mu: f64, m: f64) {
        let sigma_mu = sigma * mu;
        let r = &self.residuals;
        for i in 0..self.layout.n {
            self.rhs.x[i] = (1.0 - sigma) * r.rx[i];
        }
        self.rhs.tau = (1.0 - sigma) * r.rtau;
        self.rhs.kappa =
            -sigma_mu + m * self.step.tau * self.step.kappa + self.v.tau * self.v.kappa;
        if m != 1.0 {
            for value in &mut self.step.z {
                *value *= m;
            }
        }
        // rhs.z serves as the shift's space before it takes its own value.
        self.cones.combined_ds_shift(
            &mut self.rhs.z,
            &mut self.step.z,
            &mut self.step.s,
            sigma_mu,
        );
        for i in 0..self.layout.m {
            self.rhs.s[i] += self.rhs.z[i];
            self.rhs.z[i] = (1.0 - sigma) * r.rz[i];
        }
    }

    /// Clarabel's `DefaultKKTSystem::solve`: the step for the right-hand side in
    /// `self.rhs`, into `self.step`.
    fn step_solve(&mut self, affine: bool) -> bool {
        let layout = &self.layout;
        let v = &self.v;
        if affine {
            self.ds_const.copy_from_slice(&v.s);
        } else {
            self.cones.ds_offset(&mut self.ds_const, &self.rhs.s, &v.z);
        }
        for i in 0..layout.m {
            self.workz[i] = self.ds_const[i] - self.rhs.z[i];
        }
        if !self.kkt.solve(
            layout,
            &self.cones,
            (&self.rhs.x, &self.workz),
            &mut self.x1,
            &mut self.z1,
        ) {
            return false;
        }
        let tau = v.tau;
        // xi = x / tau, in workx.
        for i in 0..layout.n {
            self.workx[i] = v.x[i] / tau;
        }
        let tau_num = self.rhs.tau - self.rhs.kappa / tau
            + dot(&layout.q, &self.x1)
            + dot(&layout.b, &self.z1)
            + 2.0 * layout.quad(&self.workx, &self.x1);
        for i in 0..layout.n {
            self.workx[i] -= self.x2[i];
        }
        let tau_den = v.kappa / tau - dot(&layout.q, &self.x2) - dot(&layout.b, &self.z2)
            + layout.quad(&self.workx, &self.workx)
            - layout.quad(&self.x2, &self.x2);
        let dtau = tau_num / tau_den;
        let step = &mut self.step;
        step.tau = dtau;
        for i in 0..layout.n {
            step.x[i] = self.x1[i] + dtau * self.x2[i];
        }
        for i in 0..layout.m {
            step.z[i] = self.z1[i] + dtau * self.z2[i];
        }
        self.cones.mul_h(&step.z, &mut step.s);
        for i in 0..layout.m {
            step.s[i] = -(step.s[i] + self.ds_const[i]);
        }
        step.kappa = -(self.rhs.kappa + v.kappa * dtau) / tau;
        dtau.is_finite() && step.kappa.is_finite()
    }

    fn step_length(&self, combined: bool) -> f64 {
        let (v, step) = (&self.v, &self.step);
        let alpha_tau = if step.tau < 0.0 {
            -v.tau / step.tau
        } else {
            f64::MAX
        };
        let alpha_kappa = if step.kappa < 0.0 {
            -v.kappa / step.kappa
        } else {
            f64::MAX
        };
        let alpha = alpha_tau.min(alpha_kappa).min(1.0);
        let (alpha_z, alpha_s) = self
            .cones
            .step_length((&v.z, &step.z), (&v.s, &step.s), alpha);
        let alpha = alpha_z.min(alpha_s);
        if combined {
            alpha * self.max_step_fraction
        } else {
            alpha
        }
    }

    fn add_step(&mut self, alpha: f64) {
        let (v, step) = (&mut self.v, &self.step);
        for (value, delta) in v.x.iter_mut().zip(&step.x) {
            *value += alpha * delta;
        }
        for (value, delta) in v.s.iter_mut().zip(&step.s) {
            *value += alpha * delta;
        }
        for (value, delta) in v.z.iter_mut().zip(&step.z) {
            *value += alpha * delta;
        }
        v.tau += alpha * step.tau;
        v.kappa += alpha * step.kappa;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The 2-norm, scaled against overflow as Clarabel's `stable_norm` is.
fn norm(v: &[f64]) -> f64 {
    // The plain sum of squares where it neither overflows nor loses digits to underflow
    // (every program here is in well-scaled units, so nearly always), scaled otherwise.
    let squares: f64 = v.iter().map(|x| x * x).sum();
    if squares.is_finite() && squares > 1e-250 {
        return squares.sqrt();
    }
    let scale = inf_norm(v);
    if scale == 0.0 || !scale.is_finite() {
        return scale;
    }
    let inverse = 1.0 / scale;
    scale
        * v.iter()
            .map(|x| (x * inverse) * (x * inverse))
            .sum::<f64>()
            .sqrt()
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |acc, x| acc.max(x.abs()))
}
