//! The second-order (Lorentz) cone `{v : v_0 >= |(v_1, ..., v_{N-1})|}` of dimension `N`:
//! a point contact's friction cone (`N = 3`, in the scaled components
//! `(c r_n, c r_t1 / mu_1, c r_t2 / mu_2)` of `exact::program`) and a soft finger's
//! (`N = 4`, the torsion's component beside them). The formulas are Clarabel's
//! (`solver/core/cones/socone.rs`), so that the iteration follows the same path as the
//! reference it is checked against; each is written once for every `N`, in the order
//! of operations of the 3-dimensional cone it was first written for.

use super::cone::SymmetricCone;

/// A symmetric `N x N` matrix as `sum weight q q^T` over `N` orthonormal `q`.
pub(in crate::exact::structured) type Eigen<const N: usize> = [([f64; N], f64); N];

/// The cone with its scaling point: the unit `w`, `eta` and `lambda` (Clarabel's
/// names), and the regularised inverse of `H` its rows contribute to the KKT system.
#[derive(Debug, Clone, PartialEq)]
pub(in crate::exact::structured) struct SecondOrder<const N: usize> {
    w: [f64; N],
    lambda: [f64; N],
    eta: f64,
    inverse: Eigen<N>,
}

impl<const N: usize> Default for SecondOrder<N> {
    fn default() -> SecondOrder<N> {
        SecondOrder {
            w: [0.0; N],
            lambda: [0.0; N],
            eta: 0.0,
            inverse: [([0.0; N], 0.0); N],
        }
    }
}

impl<const N: usize> SecondOrder<N> {
    /// `(H + eps I)^-1` as `N` weighted unit vectors `(q, weight)`, from the
    /// eigen-decomposition of `H = eta^2 (2 w w^T - J)` (`w^T J w = 1`): with
    /// `a = |w_1|` and `u = w_1 / a`, the eigenvectors `(1, +-u) / sqrt 2` have the
    /// eigenvalues `eta^2 (w_0 +- a)^2` (whose product is `eta^4`), and every `(0, p)`
    /// with `p` orthogonal to `u` has `eta^2`. Applied in this form the inverse keeps its
    /// small components exactly where a dense matrix would lose them to the large ones
    /// (an answer on a cone's boundary makes the two 1e12 apart, and `H` multiplies the
    /// lost part back).
    fn regularised_inverse(&self, eps: f64) -> Eigen<N> {
        let w = &self.w;
        let eta2 = self.eta * self.eta;
        let a = tail_dot(w, w).sqrt();
        let mut u = [0.0; N];
        if a > 0.0 {
            for i in 1..N {
                u[i] = w[i] / a;
            }
        } else {
            u[1] = 1.0;
        }
        let large = (w[0] + a) * (w[0] + a);
        let small = 1.0 / large;
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let mut plus = [half; N];
        let mut minus = [half; N];
        for i in 1..N {
            plus[i] = half * u[i];
            minus[i] = -half * u[i];
        }
        let mut eigen = [([0.0; N], 1.0 / (eta2 + eps)); N];
        eigen[0] = (plus, 1.0 / (eta2 * large + eps));
        eigen[1] = (minus, 1.0 / (eta2 * small + eps));
        let perpendicular = perpendiculars(&u);
        for k in 2..N {
            eigen[k].0 = perpendicular[k - 2];
        }
        eigen
    }
}

impl<const N: usize> SymmetricCone for SecondOrder<N> {
    fn dim(&self) -> usize {
        N
    }

    fn degree(&self) -> usize {
        1
    }

    fn set_identity_scaling(&mut self) {
        self.w = [0.0; N];
        self.w[0] = 1.0;
        self.eta = 1.0;
    }

    fn update_scaling(&mut self, s: &[f64], z: &[f64]) -> bool {
        let zscale = sqrt_residual::<N>(z);
        let sscale = sqrt_residual::<N>(s);
        if zscale == 0.0 || sscale == 0.0 {
            return false;
        }
        self.eta = (sscale / zscale).sqrt();
        let mut w = [0.0; N];
        for i in 0..N {
            w[i] = s[i] / sscale;
        }
        w[0] += z[0] / zscale;
        for i in 1..N {
            w[i] -= z[i] / zscale;
        }
        let wscale = sqrt_residual::<N>(&w);
        if wscale == 0.0 {
            return false;
        }
        for value in &mut w {
            *value /= wscale;
        }
        let mut head = 1.0;
        for i in 1..N {
            head += w[i] * w[i];
        }
        w[0] = head.sqrt();
        let gamma = 0.5 * wscale;
        let mut lambda = [0.0; N];
        lambda[0] = gamma;
        let denominator = s[0] / sscale + z[0] / zscale + 2.0 * gamma;
        for i in 1..N {
            lambda[i] = ((gamma + z[0] / zscale) / sscale * s[i]
                + (gamma + s[0] / sscale) / zscale * z[i])
                / denominator;
        }
        let root = (sscale * zscale).sqrt();
        self.w = w;
        for i in 0..N {
            self.lambda[i] = lambda[i] * root;
        }
        true
    }

    /// `H = eta^2 (2 w w^T - J)`: its diagonal `eta^2 (2 w_i^2 -+ 1)`.
    fn max_h_diagonal(&self) -> f64 {
        let w = &self.w;
        let eta2 = self.eta * self.eta;
        let mut max: f64 = 0.0;
        for i in 0..N {
            let mut h = 2.0 * w[i] * w[i] * eta2;
            if i == 0 {
                h -= eta2;
            } else {
                h += eta2;
            }
            max = max.max(h.abs());
        }
        max
    }

    fn mul_h(&self, x: &[f64], y: &mut [f64]) {
        let w = &self.w;
        let c = 2.0 * dot(w, x);
        let eta2 = self.eta * self.eta;
        y[0] = eta2 * (-x[0] + c * w[0]);
        for i in 1..N {
            y[i] = eta2 * (x[i] + c * w[i]);
        }
    }

    fn affine_ds(&self, ds: &mut [f64]) {
        let l = &self.lambda;
        ds[0] = dot(l, l);
        for i in 1..N {
            ds[i] = 2.0 * l[0] * l[i];
        }
    }

    fn combined_ds_shift(
        &self,
        shift: &mut [f64],
        step_z: &mut [f64],
        step_s: &mut [f64],
        sigma_mu: f64,
    ) {
        let dz = mul_w(&self.w, self.eta, step_z);
        let ds = mul_w_inverse(&self.w, self.eta, step_s);
        step_z[..N].copy_from_slice(&dz);
        step_s[..N].copy_from_slice(&ds);
        shift[0] = dot(&ds, &dz) - sigma_mu;
        for i in 1..N {
            shift[i] = ds[0] * dz[i] + dz[0] * ds[i];
        }
    }

    fn ds_offset(&self, out: &mut [f64], ds: &[f64], z: &[f64]) {
        let (l, w, eta) = (&self.lambda, &self.w, self.eta);
        let resz = residual::<N>(z);
        let l1ds1 = tail_dot(l, ds);
        let w1ds1 = tail_dot(w, ds);
        let c = (l[0] * ds[0] - l1ds1) / resz;
        let mut o = [0.0; N];
        o[0] = z[0] * c;
        for i in 1..N {
            o[i] = -z[i] * c;
        }
        o[0] += eta * w1ds1;
        for i in 1..N {
            o[i] += eta * (ds[i] + w1ds1 / (1.0 + w[0]) * w[i]);
        }
        for i in 0..N {
            out[i] = o[i] / l[0];
        }
    }

    fn step_length(
        &self,
        (z, dz): (&[f64], &[f64]),
        (s, ds): (&[f64], &[f64]),
        (alpha_z, alpha_s): (f64, f64),
    ) -> (f64, f64) {
        (step::<N>(z, dz, alpha_z), step::<N>(s, ds, alpha_s))
    }

    fn fold_margins(&self, v: &[f64], min_margin: &mut f64, positive: &mut f64) {
        let margin = v[0] - tail_norm::<N>(v);
        *min_margin = min_margin.min(margin);
        *positive += margin.max(0.0);
    }

    fn shift_by_unit(&self, v: &mut [f64], shift: f64, _primal: bool) {
        v[0] += shift;
    }

    fn shift_to_margin(&self, v: &mut [f64], margin: f64, _primal: bool) {
        let mut squares = v[1] * v[1];
        for value in &v[2..N] {
            squares += value * value;
        }
        v[0] = v[0].max(squares.sqrt()) + margin;
    }

    fn factor_regularised_inverse(&mut self, eps: f64) {
        self.inverse = self.regularised_inverse(eps);
    }

    /// The whole cone, `A` its `N` rows: `m += sum_k weight_k (A^T q_k)(A^T q_k)^T`.
    fn add_eliminated(&self, first: usize, a: &[f64], stride: usize, width: usize, m: &mut [f64]) {
        debug_assert_eq!(first, 0);
        for (q, weight) in &self.inverse {
            let mut aq = [0.0; 4];
            for j in 0..width {
                let mut sum = a[j] * q[0];
                for i in 1..N {
                    sum += a[stride * i + j] * q[i];
                }
                aq[j] = sum;
            }
            for i in 0..width {
                let waqi = weight * aq[i];
                for j in 0..width {
                    m[width * i + j] += waqi * aq[j];
                }
            }
        }
    }

    fn apply_regularised_inverse(&self, first: usize, r: &[f64], out: &mut [f64]) {
        debug_assert_eq!(first, 0);
        out[..N].fill(0.0);
        for (q, weight) in &self.inverse {
            let c = weight * dot(q, r);
            for i in 0..N {
                out[i] += c * q[i];
            }
        }
    }
}

/// Unit vectors orthogonal to each other and to `(0, u)` (`u` a unit vector of the
/// tail), completing the eigenvectors `(1, +-u) / sqrt 2` to a basis: `N - 2` of them,
/// with a zero head (the first `N - 2` of the two returned).
fn perpendiculars<const N: usize>(u: &[f64; N]) -> [[f64; N]; 2] {
    let mut out = [[0.0; N]; 2];
    match N {
        3 => {
            out[0][1] = -u[2];
            out[0][2] = u[1];
        }
        4 => {
            // Across the tail's smallest axis e: p1 = u x e / |u x e|, p2 = u x p1.
            let t = [u[1], u[2], u[3]];
            let axis = (0..3)
                .min_by(|&i, &j| t[i].abs().total_cmp(&t[j].abs()))
                .unwrap_or(0);
            let mut e = [0.0; 3];
            e[axis] = 1.0;
            let p1 = cross(t, e);
            let length = dot(&p1, &p1).sqrt();
            let p1 = p1.map(|value| value / length);
            let p2 = cross(t, p1);
            out[0][1..4].copy_from_slice(&p1);
            out[1][1..4].copy_from_slice(&p2);
        }
        _ => unreachable!("second-order cones of dimension 3 and 4 only"),
    }
    out
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a . b`, summed from the first entry on.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut sum = a[0] * b[0];
    for i in 1..a.len() {
        sum += a[i] * b[i];
    }
    sum
}

/// `a_1 . b_1`, the tails' product.
#[inline]
fn tail_dot(a: &[f64], b: &[f64]) -> f64 {
    let mut sum = a[1] * b[1];
    for i in 2..a.len() {
        sum += a[i] * b[i];
    }
    sum
}

/// `|v_1|`, by `hypot` (which neither overflows nor underflows).
#[inline]
fn tail_norm<const N: usize>(v: &[f64]) -> f64 {
    let mut norm = v[1].hypot(v[2]);
    for value in &v[3..N] {
        norm = norm.hypot(*value);
    }
    norm
}

/// `v_0^2 - |v_1|^2`, factored against cancellation.
fn residual<const N: usize>(v: &[f64]) -> f64 {
    let tail = tail_norm::<N>(v);
    (v[0] - tail) * (v[0] + tail)
}

fn sqrt_residual<const N: usize>(v: &[f64]) -> f64 {
    let residual = residual::<N>(v);
    if residual > 0.0 { residual.sqrt() } else { 0.0 }
}

fn mul_w<const N: usize>(w: &[f64; N], eta: f64, x: &[f64]) -> [f64; N] {
    let zeta = tail_dot(w, x);
    let c = x[0] + zeta / (1.0 + w[0]);
    let mut out = [0.0; N];
    out[0] = eta * (w[0] * x[0] + zeta);
    for i in 1..N {
        out[i] = eta * (c * w[i] + x[i]);
    }
    out
}

fn mul_w_inverse<const N: usize>(w: &[f64; N], eta: f64, x: &[f64]) -> [f64; N] {
    let zeta = tail_dot(w, x);
    let c = -x[0] + zeta / (1.0 + w[0]);
    let mut out = [0.0; N];
    out[0] = (w[0] * x[0] - zeta) / eta;
    for i in 1..N {
        out[i] = (c * w[i] + x[i]) / eta;
    }
    out
}

/// Clarabel's `_step_length_soc_component`: the largest `alpha <= alpha_max` with
/// `x + alpha y` in the cone, from the roots of its quadratic residual.
fn step<const N: usize>(x: &[f64], y: &[f64], alpha_max: f64) -> f64 {
    let mut alpha_max = alpha_max;
    if x[0] >= 0.0 && y[0] < 0.0 {
        alpha_max = alpha_max.min(-x[0] / y[0]);
    }
    let a = residual::<N>(y);
    let mut b = x[0] * y[0];
    for i in 1..N {
        b -= x[i] * y[i];
    }
    let b = 2.0 * b;
    let c = residual::<N>(x).max(0.0);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A point well inside the cone: head 2 + |tail|, tail from `seed`.
    fn interior<const N: usize>(seed: f64) -> [f64; N] {
        let mut v = [0.0; N];
        let mut tail = 0.0;
        for (i, value) in v.iter_mut().enumerate().skip(1) {
            *value = (seed * (i as f64 + 1.3)).sin() * 3.0;
            tail += *value * *value;
        }
        v[0] = tail.sqrt() + 0.5 + seed.cos().abs();
        v
    }

    fn unit<const N: usize>(i: usize) -> [f64; N] {
        let mut e = [0.0; N];
        e[i] = 1.0;
        e
    }

    /// The scaling's defining identities at random interior points, in both dimensions:
    /// `W W = H`, `W z = W^-1 s = lambda`, and the eigen form of `(H + eps I)^-1` the
    /// inverse of `H + eps I`.
    fn identities<const N: usize>() {
        for k in 0..20 {
            let (s, z) = (
                interior::<N>(0.7 + k as f64),
                interior::<N>(2.1 + 0.37 * k as f64),
            );
            let mut cone = SecondOrder::<N>::default();
            assert!(cone.update_scaling(&s, &z));
            let wz = mul_w(&cone.w, cone.eta, &z);
            let ws = mul_w_inverse(&cone.w, cone.eta, &s);
            for i in 0..N {
                assert!(
                    (wz[i] - cone.lambda[i]).abs() < 1e-9 * (1.0 + wz[i].abs()),
                    "{k} Wz"
                );
                assert!(
                    (ws[i] - cone.lambda[i]).abs() < 1e-9 * (1.0 + ws[i].abs()),
                    "{k} W^-1 s"
                );
            }
            let eps = 1e-3;
            cone.factor_regularised_inverse(eps);
            for j in 0..N {
                let e = unit::<N>(j);
                let mut h = [0.0; N];
                cone.mul_h(&e, &mut h);
                let ww = mul_w(&cone.w, cone.eta, &mul_w(&cone.w, cone.eta, &e));
                let mut back = [0.0; N];
                let mut shifted = h;
                shifted[j] += eps;
                cone.apply_regularised_inverse(0, &shifted, &mut back);
                for i in 0..N {
                    assert!(
                        (ww[i] - h[i]).abs() < 1e-9 * (1.0 + h[i].abs()),
                        "{k} WW = H"
                    );
                    let expected = if i == j { 1.0 } else { 0.0 };
                    assert!(
                        (back[i] - expected).abs() < 1e-9,
                        "{k} inverse {i} {j}: {back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_scaling_of_both_dimensions_obeys_its_identities() {
        identities::<3>();
        identities::<4>();
    }
}
