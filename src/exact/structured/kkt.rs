//! The interior-point method's linear system, solved by blocks.
//!
//! Each iteration solves the quasi-definite KKT system
//!
//! ```text
//! [ P + eps I     A^T       ] [x]   [r1]
//! [ A         -(H + eps I)  ] [z] = [r2]
//! ```
//!
//! with `H = W^T W` the cones' Nesterov-Todd scaling (zero on the zero cone's rows) and
//! `eps` Clarabel's static regularisation. Every inequality row and cone touches one
//! block of at most 3 columns ([`super::shape`]), so its `z` is eliminated into that
//! block: `M_b = P_b + eps I + A_b^T (H_b + eps I)^-1 A_b`, a 3 x 3 positive definite
//! matrix per contact. What remains couples the blocks through the zero-cone rows only
//! (the 6 equilibrium rows): their Schur complement `S = sum_b C_b M_b^-1 C_b^T + eps I`,
//! dense and positive definite, is factored once per iteration. The work is linear in
//! the contacts, and nothing is allocated once the vectors have their sizes.
//!
//! The regularisation makes the system solvable when `G` is rank-deficient (coincident
//! or collinear contacts), at the price of an error of order `eps`; iterative refinement
//! against the unregularised matrix removes it, as Clarabel does.

use super::cones::Cones;
use super::cones::cone::SymmetricCone;
use super::shape::{Layout, MAX_BLOCK, MAX_COUPLING, MAX_GROUP, block_x, by_width, dot};
use crate::linalg::{Reciprocal, cholesky, cholesky_substitute};

/// Clarabel's defaults: static regularisation `1e-8 + eps^2 * max |diag K|`, and
/// refinement to `1e-12 + 1e-13 * |rhs|` in at most 10 steps, stopping when a step
/// improves the error less than 5-fold.
const STATIC_REGULARISATION: f64 = 1e-8;
/// The first regularisation tried, relative to the largest diagonal entry.
const SMALL_REGULARISATION: f64 = 1e-14;
const REFINE_ABSTOL: f64 = 1e-12;
const REFINE_RELTOL: f64 = 1e-13;
const REFINE_MAX_STEPS: usize = 10;
const REFINE_STOP_RATIO: f64 = 5.0;

#[derive(Debug, Default)]
pub(super) struct Kkt {
    /// Whether solves refine against the unregularised matrix (the iteration turns it on
    /// near the end, where the systems are ill-conditioned).
    pub(super) refine: bool,
    /// Whether the last factorisation needed Clarabel's regularisation.
    regularised: bool,
    eps: f64,
    /// Per block: the Cholesky factor of `M_b` (lower, row-major, `width x width` of
    /// stride `width`).
    m_factor: Vec<[f64; MAX_BLOCK * MAX_BLOCK]>,
    /// Per block: `V_b = L_b^-1 C_b^T` (`L_b` the factor of `M_b`, so that
    /// `C_b M_b^-1 C_b^T = V_b^T V_b`), laid out as the layout's `coupling_a`.
    linv_ct: Vec<f64>,
    /// The Schur complement's Cholesky factor, `nc x nc` row-major.
    s_factor: Vec<f64>,
    // Work vectors.
    t: Vec<f64>,
    e1: Vec<f64>,
    e2: Vec<f64>,
    dx: Vec<f64>,
    dz: Vec<f64>,
    hz: Vec<f64>,
}

impl Kkt {
    pub(super) fn resize(&mut self, layout: &Layout) {
        let (n, m, blocks) = (layout.n, layout.m, layout.blocks.len());
        self.m_factor.clear();
        self.m_factor.resize(blocks, [0.0; MAX_BLOCK * MAX_BLOCK]);
        self.linv_ct.clear();
        self.linv_ct.resize(layout.nc() * n, 0.0);
        self.s_factor.clear();
        self.s_factor.resize(layout.nc() * layout.nc(), 0.0);
        for vector in [&mut self.e1, &mut self.dx] {
            vector.clear();
            vector.resize(n, 0.0);
        }
        for vector in [&mut self.t, &mut self.e2, &mut self.dz, &mut self.hz] {
            vector.clear();
            vector.resize(m, 0.0);
        }
    }

    /// Factors the system at the scaling `scaling`; false if a pivot is not positive
    /// (a numerical failure: the regularised system is positive definite in theory).
    pub(super) fn factor(&mut self, layout: &Layout, cones: &mut Cones) -> bool {
        // The largest diagonal entry of the unregularised KKT matrix.
        let mut max_diagonal: f64 = 0.0;
        for block in &layout.blocks {
            for i in 0..block.size {
                max_diagonal = max_diagonal.max(block.p[4 * i].abs());
            }
        }
        max_diagonal = max_diagonal.max(cones.max_h_diagonal());
        // A regularisation far below Clarabel's first: the blocks are positive definite
        // through their cones, and the Schur complement is whenever `G` has full rank, so
        // the solve is then accurate without refinement. Where a pivot fails (a
        // rank-deficient `G`, a block no cone pins down), Clarabel's regularisation,
        // and refinement of every solve, as it does.
        self.regularised = false;
        if self.factor_with(layout, cones, SMALL_REGULARISATION * max_diagonal.max(1.0)) {
            return true;
        }
        self.regularised = true;
        self.factor_with(
            layout,
            cones,
            STATIC_REGULARISATION + f64::EPSILON * f64::EPSILON * max_diagonal,
        )
    }

    fn factor_with(&mut self, layout: &Layout, cones: &mut Cones, eps: f64) -> bool {
        self.eps = eps;
        // The cones' rows are eliminated through (H + eps I)^-1, Clarabel's
        // regularised (2,2) block, which bounds it by 1 / eps where a slack meets its
        // cone's boundary; each cone keeps its own (a second-order cone's from H's
        // eigenvalues, known in closed form: forming H + eps I and inverting it would
        // lose its small eigenvalue to cancellation).
        cones.factor_regularised_inverse(eps);
        let nc = layout.nc();
        let s = &mut self.s_factor;
        s[..nc * nc].fill(0.0);
        for (b, block) in layout.blocks.iter().enumerate() {
            let ok = by_width!(block.width, W => {
                let mut m = block.p;
                for i in 0..W {
                    m[(W + 1) * i] += eps;
                }
                for group in layout.groups_of(b) {
                    cones
                        .get(group.cone)
                        .add_eliminated(group.first, &group.a, MAX_BLOCK, W, &mut m);
                }
                if !cholesky::<Reciprocal>(&mut m[..W * W], W, W) {
                    return false;
                }
                self.m_factor[b] = m;
                // V_b = L_b^-1 C_b^T, so that C_b M_b^-1 C_b^T = V_b^T V_b.
                let v = &mut self.linv_ct[nc * block.offset..nc * (block.offset + W)];
                v.copy_from_slice(layout.coupling_of(b));
                for column in v.chunks_exact_mut(W) {
                    forward::<W>(&m, column);
                }
                // S += V_b^T V_b.
                for i in 0..nc {
                    let vi = &v[i * W..(i + 1) * W];
                    for j in 0..=i {
                        let mut sum = vi[0] * v[j * W];
                        for place in 1..W {
                            sum += vi[place] * v[j * W + place];
                        }
                        s[nc * i + j] += sum;
                    }
                }
                true
            });
            if !ok {
                return false;
            }
        }
        // S = sum_b V_b^T V_b + eps I (the zero cone's H is zero).
        for i in 0..nc {
            s[nc * i + i] += eps;
        }
        cholesky::<Reciprocal>(&mut s[..nc * nc], nc, nc)
    }

    /// Solves the regularised system for `(x, z)`, block by block: each block's rows
    /// and cones eliminated into its right-hand side, the coupling rows' Schur
    /// complement solved, then each block's variables and its rows' and cones' `z`.
    fn solve_regularised(
        &mut self,
        layout: &Layout,
        cones: &Cones,
        (r1, r2): (&[f64], &[f64]),
        x: &mut [f64],
        z: &mut [f64],
    ) {
        let nc = layout.nc();
        // The right-hand side of S: C M^-1 rhat - r2_C.
        let mut zc = [0.0; MAX_COUPLING];
        for k in 0..nc {
            zc[k] = -r2[layout.coupling[k]];
        }
        for (b, block) in layout.blocks.iter().enumerate() {
            by_width!(block.width, W => {
                // rhat_b = r1_b + A_b^T (H + eps)^-1 r2 over the block's rows and cones.
                let mut y = block_x::<W>(r1, block.offset);
                for group in layout.groups_of(b) {
                    let mut t = [0.0; MAX_GROUP];
                    cones.get(group.cone).apply_regularised_inverse(
                        group.first,
                        &r2[group.rows()],
                        &mut t[..group.dim],
                    );
                    for i in 0..group.dim {
                        for place in 0..W {
                            y[place] += group.a[MAX_BLOCK * i + place] * t[i];
                        }
                    }
                }
                // y_b = L_b^-1 rhat_b (kept in x); C M^-1 rhat = sum_b V_b^T y_b.
                forward::<W>(&self.m_factor[b], &mut y);
                let v = &self.linv_ct[nc * block.offset..nc * (block.offset + W)];
                for (k, vk) in v.chunks_exact(W).enumerate() {
                    zc[k] += dot::<W>(vk, &y);
                }
                x[block.offset..block.offset + W].copy_from_slice(&y);
            })
        }
        cholesky_substitute::<Reciprocal>(&self.s_factor[..nc * nc], nc, nc, &mut zc[..nc]);
        for k in 0..nc {
            z[layout.coupling[k]] = zc[k];
        }
        for (b, block) in layout.blocks.iter().enumerate() {
            by_width!(block.width, W => {
                // x_b = L_b^-T (y_b - V_b z_C) = M_b^-1 (rhat_b - C_b^T z_C).
                let v = &self.linv_ct[nc * block.offset..nc * (block.offset + W)];
                let mut y = block_x::<W>(x, block.offset);
                for (k, vk) in v.chunks_exact(W).enumerate() {
                    for place in 0..W {
                        y[place] -= vk[place] * zc[k];
                    }
                }
                backward::<W>(&self.m_factor[b], &mut y);
                x[block.offset..block.offset + W].copy_from_slice(&y);
                // z = (H + eps)^-1 (A x - r2) on the block's rows and cones.
                for group in layout.groups_of(b) {
                    let r = &r2[group.rows()];
                    let mut w = [0.0; MAX_GROUP];
                    for i in 0..group.dim {
                        w[i] = dot::<W>(&group.a[MAX_BLOCK * i..], &y) - r[i];
                    }
                    cones.get(group.cone).apply_regularised_inverse(
                        group.first,
                        &w[..group.dim],
                        &mut z[group.rows()],
                    );
                }
            })
        }
    }

    /// `e = r - K (x, z)` with `K` unregularised; returns `||e||_inf`.
    fn refine_error(
        &mut self,
        layout: &Layout,
        cones: &Cones,
        (r1, r2): (&[f64], &[f64]),
        x: &[f64],
        z: &[f64],
    ) -> f64 {
        layout.p_mul(x, &mut self.e1);
        layout.at_mul(z, &mut self.e1, 1.0, 1.0);
        cones.mul_h(z, &mut self.hz);
        layout.a_mul(x, &mut self.e2, 1.0, 0.0);
        let mut norm: f64 = 0.0;
        for i in 0..layout.n {
            self.e1[i] = r1[i] - self.e1[i];
            norm = norm.max(self.e1[i].abs());
        }
        for i in 0..layout.m {
            self.e2[i] = r2[i] - (self.e2[i] - self.hz[i]);
            norm = norm.max(self.e2[i].abs());
        }
        if norm.is_finite() {
            norm
        } else {
            f64::INFINITY
        }
    }

    /// Solves the (unregularised) system for `(x, z)`: a regularised solve, then
    /// iterative refinement. False when the result is not finite.
    pub(super) fn solve(
        &mut self,
        layout: &Layout,
        cones: &Cones,
        rhs: (&[f64], &[f64]),
        x: &mut [f64],
        z: &mut [f64],
    ) -> bool {
        self.solve_regularised(layout, cones, rhs, x, z);
        if !self.refine && !self.regularised {
            return x.iter().chain(z.iter()).all(|v| v.is_finite());
        }
        let norm_rhs = rhs
            .0
            .iter()
            .chain(rhs.1)
            .fold(0.0_f64, |acc, value| acc.max(value.abs()));
        let mut error = self.refine_error(layout, cones, rhs, x, z);
        if !error.is_finite() {
            return false;
        }
        for _ in 0..REFINE_MAX_STEPS {
            if error <= REFINE_ABSTOL + REFINE_RELTOL * norm_rhs {
                break;
            }
            let (mut e1, mut e2) = (std::mem::take(&mut self.e1), std::mem::take(&mut self.e2));
            let (mut dx, mut dz) = (std::mem::take(&mut self.dx), std::mem::take(&mut self.dz));
            self.solve_regularised(layout, cones, (&e1, &e2), &mut dx, &mut dz);
            for i in 0..layout.n {
                dx[i] += x[i];
            }
            for i in 0..layout.m {
                dz[i] += z[i];
            }
            std::mem::swap(&mut self.e1, &mut e1);
            std::mem::swap(&mut self.e2, &mut e2);
            let last = error;
            error = self.refine_error(layout, cones, rhs, &dx, &dz);
            let improved = last / error;
            if improved > 1.0 && error.is_finite() {
                x.copy_from_slice(&dx);
                z.copy_from_slice(&dz);
            }
            self.dx = dx;
            self.dz = dz;
            if !error.is_finite() {
                return false;
            }
            if improved < REFINE_STOP_RATIO {
                break;
            }
        }
        true
    }
}

/// `b = L^-1 b` for a block's factor (`W x W`, reciprocal diagonal).
#[inline]
fn forward<const W: usize>(l: &[f64], b: &mut [f64]) {
    b[0] *= l[0];
    for i in 1..W {
        let mut value = b[i];
        for k in 0..i {
            value -= l[W * i + k] * b[k];
        }
        b[i] = value * l[(W + 1) * i];
    }
}

/// `b = L^-T b` for a block's factor.
#[inline]
fn backward<const W: usize>(l: &[f64], b: &mut [f64]) {
    b[W - 1] *= l[(W + 1) * (W - 1)];
    for i in (0..W - 1).rev() {
        let mut value = b[i];
        for k in i + 1..W {
            value -= l[W * k + i] * b[k];
        }
        b[i] = value * l[(W + 1) * i];
    }
}
