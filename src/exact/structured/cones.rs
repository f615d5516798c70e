//! The cones' Nesterov-Todd scalings and the Jordan-algebra operations the
//! interior-point steps need, for the three cones of our programs: the zero cone
//! (equilibrium), the nonnegative orthant (torque limits, pyramid faces) and the
//! 3-dimensional second-order cone (one per contact). The formulas are Clarabel's
//! (`solver/core/cones/{zerocone,nonnegativecone,socone}.rs`), so that the iteration
//! follows the same path as the reference it is checked against.

use super::shape::{Kind, Layout};

/// A symmetric 3 x 3 matrix as `sum weight q q^T` over three orthonormal `q`.
pub(super) type Eigen = [([f64; 3], f64); 3];

/// `M v` for `M` in eigen form.
#[inline]
pub(super) fn apply(eigen: &Eigen, v: [f64; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (q, weight) in eigen {
        let c = weight * (q[0] * v[0] + q[1] * v[1] + q[2] * v[2]);
        for i in 0..3 {
            out[i] += c * q[i];
        }
    }
    out
}

/// The scaling point of every cone: for each nonnegative row `w = sqrt(s/z)` and
/// `lambda = sqrt(s z)`; for each second-order cone its unit `w` (three rows), `eta`
/// and `lambda` (three rows). Zero-cone rows keep zeros.
#[derive(Debug, Default)]
pub(super) struct Scaling {
    pub(super) w: Vec<f64>,
    pub(super) lambda: Vec<f64>,
    /// One per row (used at each cone's first row).
    pub(super) eta: Vec<f64>,
}

impl Scaling {
    pub(super) fn resize(&mut self, m: usize) {
        for vector in [&mut self.w, &mut self.lambda, &mut self.eta] {
            vector.clear();
            vector.resize(m, 0.0);
        }
    }

    /// The identity scaling (`H = I` on every non-zero cone) of the initial point.
    pub(super) fn identity(&mut self, layout: &Layout) {
        for span in &layout.spans {
            let rows = span.start..span.start + span.dim;
            match span.kind {
                Kind::Zero => {}
                Kind::Nonnegative => self.w[rows].fill(1.0),
                Kind::SecondOrder => {
                    self.w[rows].fill(0.0);
                    self.w[span.start] = 1.0;
                    self.eta[span.start] = 1.0;
                }
            }
        }
    }

    /// The Nesterov-Todd scaling at `(s, z)`; false where a cone's point is on its
    /// boundary (no scaling exists).
    pub(super) fn update(&mut self, layout: &Layout, s: &[f64], z: &[f64]) -> bool {
        for span in &layout.spans {
            let start = span.start;
            match span.kind {
                Kind::Zero => {}
                Kind::Nonnegative => {
                    for row in start..start + span.dim {
                        self.lambda[row] = (s[row] * z[row]).sqrt();
                        self.w[row] = (s[row] / z[row]).sqrt();
                    }
                }
                Kind::SecondOrder => {
                    let s = &s[start..start + 3];
                    let z = &z[start..start + 3];
                    let zscale = sqrt_soc_residual(z);
                    let sscale = sqrt_soc_residual(s);
                    if zscale == 0.0 || sscale == 0.0 {
                        return false;
                    }
                    self.eta[start] = (sscale / zscale).sqrt();
                    let mut w = [0.0; 3];
                    for i in 0..3 {
                        w[i] = s[i] / sscale;
                    }
                    w[0] += z[0] / zscale;
                    for i in 1..3 {
                        w[i] -= z[i] / zscale;
                    }
                    let wscale = sqrt_soc_residual(&w);
                    if wscale == 0.0 {
                        return false;
                    }
                    for value in &mut w {
                        *value /= wscale;
                    }
                    w[0] = (1.0 + w[1] * w[1] + w[2] * w[2]).sqrt();
                    let gamma = 0.5 * wscale;
                    let mut lambda = [gamma, 0.0, 0.0];
                    let denominator = s[0] / sscale + z[0] / zscale + 2.0 * gamma;
                    for i in 1..3 {
                        lambda[i] = ((gamma + z[0] / zscale) / sscale * s[i]
                            + (gamma + s[0] / sscale) / zscale * z[i])
                            / denominator;
                    }
                    let root = (sscale * zscale).sqrt();
                    for i in 0..3 {
                        self.w[start + i] = w[i];
                        self.lambda[start + i] = lambda[i] * root;
                    }
                }
            }
        }
        true
    }

    /// `H = W^T W` of the second-order cone at `start`, dense row-major.
    pub(super) fn soc_h(&self, start: usize) -> [f64; 9] {
        let w = &self.w[start..start + 3];
        let eta2 = self.eta[start] * self.eta[start];
        let mut h = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                h[3 * i + j] = 2.0 * w[i] * w[j] * eta2;
            }
        }
        h[0] -= eta2;
        h[4] += eta2;
        h[8] += eta2;
        h
    }

    /// `(H + eps I)^-1` of the second-order cone at `start` as three weighted unit
    /// vectors `(q, weight)`, `sum weight q q^T`, from the eigen-decomposition of
    /// `H = eta^2 (2 w w^T - J)` (`w^T J w = 1`): with `a = |w_1|` and `u = w_1 / a`,
    /// the eigenvectors `(1, +-u) / sqrt 2` have the eigenvalues `eta^2 (w_0 +- a)^2`
    /// (whose product is `eta^4`), and `(0, u_perp)` has `eta^2`. Applied in this form
    /// the inverse keeps its small components exactly where a dense matrix would lose
    /// them to the large ones (an answer on a cone's boundary makes the two 1e12 apart,
    /// and `H` multiplies the lost part back).
    pub(super) fn soc_regularised_inverse(&self, start: usize, eps: f64) -> Eigen {
        let w = &self.w[start..start + 3];
        let eta2 = self.eta[start] * self.eta[start];
        let a = (w[1] * w[1] + w[2] * w[2]).sqrt();
        let (u1, u2) = if a > 0.0 {
            (w[1] / a, w[2] / a)
        } else {
            (1.0, 0.0)
        };
        let large = (w[0] + a) * (w[0] + a);
        let small = 1.0 / large;
        let half = std::f64::consts::FRAC_1_SQRT_2;
        [
            ([half, half * u1, half * u2], 1.0 / (eta2 * large + eps)),
            ([half, -half * u1, -half * u2], 1.0 / (eta2 * small + eps)),
            ([0.0, -u2, u1], 1.0 / (eta2 + eps)),
        ]
    }

    /// `y = H x` on every cone (zero on the zero cone's rows).
    pub(super) fn mul_h(&self, layout: &Layout, x: &[f64], y: &mut [f64]) {
        for span in &layout.spans {
            let start = span.start;
            match span.kind {
                Kind::Zero => y[start..start + span.dim].fill(0.0),
                Kind::Nonnegative => {
                    for row in start..start + span.dim {
                        y[row] = self.w[row] * self.w[row] * x[row];
                    }
                }
                Kind::SecondOrder => {
                    let w = &self.w[start..start + 3];
                    let x = &x[start..start + 3];
                    let c = 2.0 * (w[0] * x[0] + w[1] * x[1] + w[2] * x[2]);
                    let eta2 = self.eta[start] * self.eta[start];
                    y[start] = eta2 * (-x[0] + c * w[0]);
                    for i in 1..3 {
                        y[start + i] = eta2 * (x[i] + c * w[i]);
                    }
                }
            }
        }
    }

    /// `ds = lambda o lambda`, the affine step's complementarity term.
    pub(super) fn affine_ds(&self, layout: &Layout, ds: &mut [f64]) {
        for span in &layout.spans {
            let start = span.start;
            match span.kind {
                Kind::Zero => ds[start..start + span.dim].fill(0.0),
                Kind::Nonnegative => {
                    for row in start..start + span.dim {
                        ds[row] = self.lambda[row] * self.lambda[row];
                    }
                }
                Kind::SecondOrder => {
                    let l = &self.lambda[start..start + 3];
                    ds[start] = l[0] * l[0] + l[1] * l[1] + l[2] * l[2];
                    ds[start + 1] = 2.0 * l[0] * l[1];
                    ds[start + 2] = 2.0 * l[0] * l[2];
                }
            }
        }
    }

    /// The combined step's second-order correction: `shift = (W^-T ds_a) o (W dz_a) -
    /// sigma mu e`, overwriting `step_z` with `W dz_a` and `step_s` with `W^-T ds_a`.
    pub(super) fn combined_ds_shift(
        &self,
        layout: &Layout,
        shift: &mut [f64],
        step_z: &mut [f64],
        step_s: &mut [f64],
        sigma_mu: f64,
    ) {
        for span in &layout.spans {
            let start = span.start;
            match span.kind {
                Kind::Zero => shift[start..start + span.dim].fill(0.0),
                Kind::Nonnegative => {
                    for row in start..start + span.dim {
                        step_z[row] *= self.w[row];
                        step_s[row] /= self.w[row];
                        shift[row] = step_s[row] * step_z[row] - sigma_mu;
                    }
                }
                Kind::SecondOrder => {
                    let w = [self.w[start], self.w[start + 1], self.w[start + 2]];
                    let eta = self.eta[start];
                    let dz = mul_w(&w, eta, &step_z[start..start + 3]);
                    let ds = mul_w_inverse(&w, eta, &step_s[start..start + 3]);
                    step_z[start..start + 3].copy_from_slice(&dz);
                    step_s[start..start + 3].copy_from_slice(&ds);
                    shift[start] = ds[0] * dz[0] + ds[1] * dz[1] + ds[2] * dz[2] - sigma_mu;
                    for i in 1..3 {
                        shift[start + i] = ds[0] * dz[i] + dz[0] * ds[i];
                    }
                }
            }
        }
    }

    /// The constant part of `ds` given the right-hand side `ds` of the linearised
    /// complementarity: `W^T (lambda \ ds)`, written for the second-order cone as
    /// Clarabel's `delta_s_from_delta_z_offset`.
    pub(super) fn ds_offset(&self, layout: &Layout, out: &mut [f64], ds: &[f64], z: &[f64]) {
        for span in &layout.spans {
            let start = span.start;
            match span.kind {
                Kind::Zero => out[start..start + span.dim].fill(0.0),
                Kind::Nonnegative => {
                    for row in start..start + span.dim {
                        out[row] = ds[row] / z[row];
                    }
                }
                Kind::SecondOrder => {
                    let z = &z[start..start + 3];
                    let ds = &ds[start..start + 3];
                    let l = &self.lambda[start..start + 3];
                    let w = &self.w[start..start + 3];
                    let eta = self.eta[start];
                    let resz = soc_residual(z);
                    let l1ds1 = l[1] * ds[1] + l[2] * ds[2];
                    let w1ds1 = w[1] * ds[1] + w[2] * ds[2];
                    let c = (l[0] * ds[0] - l1ds1) / resz;
                    let mut o = [z[0] * c, -z[1] * c, -z[2] * c];
                    o[0] += eta * w1ds1;
                    for i in 1..3 {
                        o[i] += eta * (ds[i] + w1ds1 / (1.0 + w[0]) * w[i]);
                    }
                    for i in 0..3 {
                        out[start + i] = o[i] / l[0];
                    }
                }
            }
        }
    }
}

/// The largest steps `(alpha_z, alpha_s)` up to `alpha_max` keeping `z + alpha dz` and
/// `s + alpha ds` in their cones.
pub(super) fn step_length(
    layout: &Layout,
    (z, dz): (&[f64], &[f64]),
    (s, ds): (&[f64], &[f64]),
    alpha_max: f64,
) -> (f64, f64) {
    let (mut alpha_z, mut alpha_s) = (alpha_max, alpha_max);
    for span in &layout.spans {
        let start = span.start;
        match span.kind {
            Kind::Zero => {}
            Kind::Nonnegative => {
                for row in start..start + span.dim {
                    if dz[row] < 0.0 {
                        alpha_z = alpha_z.min(-z[row] / dz[row]);
                    }
                    if ds[row] < 0.0 {
                        alpha_s = alpha_s.min(-s[row] / ds[row]);
                    }
                }
            }
            Kind::SecondOrder => {
                let rows = start..start + 3;
                alpha_z = soc_step(&z[rows.clone()], &dz[rows.clone()], alpha_z);
                alpha_s = soc_step(&s[rows.clone()], &ds[rows], alpha_s);
            }
        }
    }
    (alpha_z, alpha_s)
}

/// Moves `v` into the interior of the primal (`primal`) or dual cones as Clarabel's
/// symmetric initialisation does: by the most negative margin plus a target margin.
pub(super) fn shift_to_interior(layout: &Layout, v: &mut [f64], primal: bool) {
    let mut min_margin = f64::MAX;
    let mut positive = 0.0;
    for span in &layout.spans {
        let start = span.start;
        match span.kind {
            Kind::Zero => {}
            Kind::Nonnegative => {
                for row in start..start + span.dim {
                    min_margin = min_margin.min(v[row]);
                    positive += v[row].max(0.0);
                }
            }
            Kind::SecondOrder => {
                let margin = v[start] - (v[start + 1].hypot(v[start + 2]));
                min_margin = min_margin.min(margin);
                positive += margin.max(0.0);
            }
        }
    }
    let degree = layout.degree.max(1) as f64;
    let target = (0.1 * positive / degree).max(1.0);
    let shift = if min_margin <= 0.0 {
        -min_margin + target
    } else if min_margin < target {
        target - min_margin
    } else {
        0.0
    };
    for span in &layout.spans {
        let start = span.start;
        match span.kind {
            Kind::Zero => {
                if primal {
                    v[start..start + span.dim].fill(0.0);
                }
            }
            Kind::Nonnegative => {
                for row in start..start + span.dim {
                    v[row] += shift;
                }
            }
            Kind::SecondOrder => v[start] += shift,
        }
    }
}

fn soc_residual(v: &[f64]) -> f64 {
    let tail = v[1].hypot(v[2]);
    (v[0] - tail) * (v[0] + tail)
}

fn sqrt_soc_residual(v: &[f64]) -> f64 {
    let residual = soc_residual(v);
    if residual > 0.0 { residual.sqrt() } else { 0.0 }
}

fn mul_w(w: &[f64; 3], eta: f64, x: &[f64]) -> [f64; 3] {
    let zeta = w[1] * x[1] + w[2] * x[2];
    let c = x[0] + zeta / (1.0 + w[0]);
    [
        eta * (w[0] * x[0] + zeta),
        eta * (c * w[1] + x[1]),
        eta * (c * w[2] + x[2]),
    ]
}

fn mul_w_inverse(w: &[f64; 3], eta: f64, x: &[f64]) -> [f64; 3] {
    let zeta = w[1] * x[1] + w[2] * x[2];
    let c = -x[0] + zeta / (1.0 + w[0]);
    [
        (w[0] * x[0] - zeta) / eta,
        (c * w[1] + x[1]) / eta,
        (c * w[2] + x[2]) / eta,
    ]
}

/// Clarabel's `_step_length_soc_component`: the largest `alpha <= alpha_max` with
/// `x + alpha y` in the cone, from the roots of its quadratic residual.
fn soc_step(x: &[f64], y: &[f64], alpha_max: f64) -> f64 {
    let mut alpha_max = alpha_max;
    if x[0] >= 0.0 && y[0] < 0.0 {
        alpha_max = alpha_max.min(-x[0] / y[0]);
    }
    let a = soc_residual(y);
    let b = 2.0 * (x[0] * y[0] - x[1] * y[1] - x[2] * y[2]);
    let c = soc_residual(x).max(0.0);
    let d = b * b - 4.0 * a * c;
    if (a > 0.0 && b > 0.0) || d < 0.0 || a == 0.0 {
        return alpha_max;
    }
    if c == 0.0 {
        return if a >= 0.0 { alpha_max } else { 0.0 };
    }
    let t = if b >= 0.0 {
        -b - d.sqrt()
    } else {
        -b + d.sqrt()
    };
    let r1 = 2.0 * c / t;
    let r2 = t / (2.0 * a);
    let r1 = if r1 < 0.0 { f64::INFINITY } else { r1 };
    let r2 = if r2 < 0.0 { f64::INFINITY } else { r2 };
    alpha_max.min(r1).min(r2)
}
