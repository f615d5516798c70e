//! The soft-finger cone: a fingertip patch that also resists twisting about its normal,
//! in the limit-surface ellipsoid approximation,
//! `sqrt((r_t1/mu_1)^2 + (r_t2/mu_2)^2 + (tau_n/gamma)^2) <= r_n`, a 4-dimensional
//! elliptic cone in the local components `(r_n, r_t1, r_t2, tau_n)`.
//!
//! The torsion's coefficient is a length (`gamma`), so the cone is written for whatever
//! unit the torsion is in: [`SoftFinger::new`] takes the coefficient of the torsion
//! component as it is stored (`gamma` for a torsion in force times length; `gamma / L`
//! for a torsion over a length `L`, as the programs and certificates write it in the
//! grasp's frame). Its three coefficients `a = (mu_1, mu_2, k)` make it the cone
//! `|(r_1/a_1, r_2/a_2, r_3/a_3)| <= r_n`, whose projection has the same structure as the
//! orthotropic friction cone's (`super::coulomb`), with one axis more.

use super::law::{ContactCone, SmoothCone};
use super::root::bracketed_newton;

/// Bisection/Newton iterations of the projection's multiplier: it converges in a
/// handful; the cap guards a pathological bracket.
const PROJECTION_ITERATIONS: usize = 200;
/// A Newton step of the dual's projection below this share of the multiplier ends its
/// iteration, that step taken: the next would be about its square, below round-off.
const NEAR_STEP: f64 = 1e-8;

/// The soft-finger cone of coefficients `a = (mu_1, mu_2, k)`, `k` the torsional
/// coefficient in the unit of the stored torsion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftFinger {
    pub a: [f64; 3],
}

impl SoftFinger {
    pub fn new(mu: [f64; 2], torsion: f64) -> SoftFinger {
        SoftFinger {
            a: [mu[0], mu[1], torsion],
        }
    }

    /// The normal force the tangential part and the torsion need:
    /// `|(r_t1/mu_1, r_t2/mu_2, tau_n/k)|`.
    pub fn reach_of(&self, rest: [f64; 3]) -> f64 {
        let [a1, a2, a3] = self.a;
        crate::numeric::stable_norm([rest[0] / a1, rest[1] / a2, rest[2] / a3])
    }

    /// `reach - r_n`, negative inside the cone.
    pub fn signed_excess_of(&self, r: [f64; 4]) -> f64 {
        self.reach_of([r[1], r[2], r[3]]) - r[0]
    }

    /// The support function of the cross-section at unit normal force, an ellipsoid of
    /// semi-axes `a`: `|(a_1 v_1, a_2 v_2, a_3 v_3)|`.
    pub fn support_of(&self, rest: [f64; 3]) -> f64 {
        let [a1, a2, a3] = self.a;
        crate::numeric::stable_norm([a1 * rest[0], a2 * rest[1], a3 * rest[2]])
    }

    /// The Euclidean projection of `p = (p_n, p_1, p_2, p_3)`, with the KKT multiplier
    /// `s` of the boundary (0 inside, NaN at the apex). On the boundary, the conditions
    /// of `min |r - p|^2` under `sum (r_j/a_j)^2 <= r_n^2` give
    /// `r_j = p_j a_j^2 / (a_j^2 + s)`, `r_n = p_n / (1 - s)`, and `s` is the one root of
    /// `psi(s) = (1 - s) T(s) - p_n`, `T(s) = |(p_j a_j / (a_j^2 + s))_j|`, strictly
    /// decreasing on `s > 0` (see `super::coulomb::project`): bracketed, then Newton
    /// steps kept inside the bracket, bisection where a step leaves it, until the
    /// bracket cannot shrink.
    pub fn projection_with(&self, p: [f64; 4]) -> ([f64; 4], f64) {
        let [normal, x1, x2, x3] = p;
        if self.reach_of([x1, x2, x3]) <= normal {
            return (p, 0.0);
        }
        if self.support_of([x1, x2, x3]) <= -normal {
            return ([0.0; 4], f64::NAN);
        }
        let s = self.boundary_multiplier(p);
        (self.boundary_point(p, s), s)
    }

    /// [`SoftFinger::projection_with`] for the dual's Newton steps: the boundary's
    /// multiplier sought from `hint` (a nearby point's, the contact's previous
    /// evaluation, a Newton step away; NaN for none), the iteration stopped once `psi` is
    /// at its round-off, with one Newton step more, as the orthotropic friction cone's
    /// (`super::coulomb`): not the last bits of the bracket, which the certificates'
    /// [`SoftFinger::projection_with`] seeks whatever the cost.
    pub fn projection_near(&self, p: [f64; 4], hint: f64) -> ([f64; 4], f64) {
        let [normal, x1, x2, x3] = p;
        let x = [x1, x2, x3];
        // The reach and support in plain sums (the dual's scaled units are far from
        // overflow; `reach_of`'s stable norm is the certificates').
        let mut reach = 0.0;
        let mut support = 0.0;
        let mut c = [0.0; 3];
        for j in 0..3 {
            let u = x[j] / self.a[j];
            reach += u * u;
            c[j] = x[j] * self.a[j];
            support += c[j] * c[j];
        }
        let (reach, support) = (reach.sqrt(), support.sqrt());
        if reach <= normal {
            return (p, 0.0);
        }
        if support <= -normal {
            return ([0.0; 4], f64::NAN);
        }
        let squares = self.a.map(|a| a * a);
        let psi = |s: f64| -> (f64, f64) {
            // (Reciprocals, not divisions: the iteration's path is their latency.)
            let mut t2 = 0.0;
            let mut weighted = 0.0;
            for j in 0..3 {
                let inverse = 1.0 / (squares[j] + s);
                let b = c[j] * inverse;
                t2 += b * b;
                weighted += b * b * inverse;
            }
            let t = t2.sqrt();
            let dt = if t > 0.0 { -weighted / t } else { 0.0 };
            ((1.0 - s) * t - normal, -t + (1.0 - s) * dt)
        };
        // psi(0) > 0; psi(1) = -p_n: a root below 1 when p_n > 0, else beyond.
        let (mut low, mut high) = (0.0_f64, 1.0_f64);
        if -normal > 0.0 {
            low = high;
            high *= 2.0;
            while psi(high).0 > 0.0 && high < 1e300 {
                low = high;
                high *= 2.0;
            }
        }
        // From a nearby point's multiplier when there is one, else from the root of the
        // circular cone with the same reach R = |(x_j / a_j)| and support S = |(a_j x_j)|
        // (coefficient sqrt(S / R)): S (R - p_n) / (R (S + p_n)).
        let isotropic = support * (reach - normal) / (reach * (support + normal));
        let mut s = if normal == 0.0 {
            // psi(1) = -p_n: the root itself, at the bracket's end.
            1.0
        } else if hint > low && hint < high {
            hint
        } else if isotropic > low && isotropic < high {
            isotropic
        } else {
            0.5 * (low + high)
        };
        // psi is computed to about eps (|p_n| + T(0)): below a few of those, it is zero.
        let round_off = 8.0 * f64::EPSILON * (normal.abs() + reach);
        for _ in 0..PROJECTION_ITERATIONS {
            let (value, slope) = psi(s);
            // At round-off, or a Newton step so short that the one after it would be
            // below round-off (quadratic convergence): that step, and done.
            let newton = s - value / slope;
            let bracketed = slope < 0.0 && newton > low && newton < high;
            if value.abs() <= round_off || (bracketed && (newton - s).abs() <= NEAR_STEP * s) {
                if bracketed {
                    s = newton;
                }
                break;
            }
            if high - low <= 1e-15 * high {
                break;
            }
            s = bracketed_newton(s, value, slope, &mut low, &mut high);
        }
        // The boundary point of `s`: `r_j = x_j a_j^2 / (a_j^2 + s)`, and `r_n` their
        // reach `|(c_j / (a_j^2 + s))|` (as `boundary_point`, in plain sums).
        let mut r = [0.0; 4];
        let mut normal_squared = 0.0;
        for j in 0..3 {
            let inverse = 1.0 / (squares[j] + s);
            r[j + 1] = x[j] * squares[j] * inverse;
            let b = c[j] * inverse;
            normal_squared += b * b;
        }
        r[0] = normal_squared.sqrt();
        (r, s)
    }

    /// The boundary point of multiplier `s`: `r_j = p_j a_j^2 / (a_j^2 + s)` and `r_n`
    /// their reach `T(s)` (equal to `p_n / (1 - s)` at the root, but well defined where
    /// that is 0/0: `p_n = 0` has its root at `s = 1`).
    fn boundary_point(&self, p: [f64; 4], s: f64) -> [f64; 4] {
        let mut r = [0.0; 4];
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            r[j + 1] = p[j + 1] * square / (square + s);
        }
        r[0] = self.reach_of([r[1], r[2], r[3]]);
        r
    }

    /// `psi(s)` and `psi'(s)` (see [`SoftFinger::projection_with`]).
    fn psi(&self, p: [f64; 4], s: f64) -> (f64, f64) {
        let mut t2 = 0.0;
        let mut weighted = 0.0;
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            let c = p[j + 1] * self.a[j] / (square + s);
            t2 += c * c;
            weighted += c * c / (square + s);
        }
        let t = t2.sqrt();
        let dt = if t > 0.0 { -weighted / t } else { 0.0 };
        ((1.0 - s) * t - p[0], -t + (1.0 - s) * dt)
    }

    fn boundary_multiplier(&self, p: [f64; 4]) -> f64 {
        let (mut low, mut high) = (0.0_f64, 1.0_f64);
        // psi(1) = -p_n: a root below 1 when p_n > 0; otherwise beyond, found by doubling.
        if p[0] <= 0.0 {
            while self.psi(p, high).0 > 0.0 && high < 1e300 {
                low = high;
                high *= 2.0;
            }
        }
        let mut s = 0.5 * (low + high);
        for _ in 0..PROJECTION_ITERATIONS {
            let (value, slope) = self.psi(p, s);
            let next = bracketed_newton(s, value, slope, &mut low, &mut high);
            if next == s || high <= low || next <= low || next >= high {
                s = next.clamp(low, high);
                break;
            }
            s = next;
        }
        s
    }

    /// The Jacobian of the projection at `p`, row-major 4 x 4 (see
    /// [`SoftFinger::projection_with`]): the identity inside, 0 at the apex, and on the
    /// boundary the derivative of `r(p, s(p))` with `ds/dp = -(dpsi/dp) / (dpsi/ds)`.
    pub fn jacobian_of(&self, p: [f64; 4]) -> [[f64; 4]; 4] {
        let (_, s) = self.projection_with(p);
        if s == 0.0 {
            let mut identity = [[0.0; 4]; 4];
            for (k, row) in identity.iter_mut().enumerate() {
                row[k] = 1.0;
            }
            return identity;
        }
        if s.is_nan() {
            return [[0.0; 4]; 4];
        }
        self.jacobian_with(p, s)
    }

    /// [`SoftFinger::jacobian_of`] at a point `p` whose projection lies on the boundary
    /// with multiplier `s > 0` ([`SoftFinger::projection_with`]): without projecting
    /// again (the dual's Newton steps have the multiplier from their evaluation).
    pub fn jacobian_with(&self, p: [f64; 4], s: f64) -> [[f64; 4]; 4] {
        let mut jacobian = [[0.0; 4]; 4];
        let (_, dpsi_ds) = self.psi(p, s);
        let mut t2 = 0.0;
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            let c = p[j + 1] * self.a[j] / (square + s);
            t2 += c * c;
        }
        let t = t2.sqrt();
        // dpsi/dp: -1 for p_n; (1 - s) (a_j / (a_j^2 + s))^2 p_j / T for p_j.
        let mut dpsi_dp = [-1.0, 0.0, 0.0, 0.0];
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            let factor = self.a[j] / (square + s);
            dpsi_dp[j + 1] = (1.0 - s) * factor * factor * p[j + 1] / t;
        }
        let ds_dp = dpsi_dp.map(|value| -value / dpsi_ds);
        // r_n = T(s(p), p): dT/dp_k + dT/ds ds/dp_k, with dT/dp_j = (a_j / (a_j^2 +
        // s))^2 p_j / T and dT/ds = -(1/T) sum c_j^2 / (a_j^2 + s).
        let mut dt_ds = 0.0;
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            let c = p[j + 1] * self.a[j] / (square + s);
            dt_ds -= c * c / (square + s) / t;
        }
        for k in 0..4 {
            jacobian[0][k] = dt_ds * ds_dp[k];
        }
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            let factor = self.a[j] / (square + s);
            jacobian[0][j + 1] += factor * factor * p[j + 1] / t;
        }
        for j in 0..3 {
            let square = self.a[j] * self.a[j];
            for k in 0..4 {
                jacobian[j + 1][k] = -p[j + 1] * square / ((square + s) * (square + s)) * ds_dp[k];
            }
            jacobian[j + 1][j + 1] += square / (square + s);
        }
        jacobian
    }

    /// `min_{r in K} 1/2 |r|^2 - v . r`, never above the true value: the projection's
    /// `z = Pi(v) - v` pushed into the dual cone `K* = {|(a_j z_j)| <= z_n}` and
    /// `-1/2 |v + z|^2` used, a bound for every `z` in `K*`.
    pub fn least_energy_of(&self, v: [f64; 4]) -> f64 {
        // (Any `z` in `K*` gives a bound: the dual's projection, to round-off, gives the
        // minimum to round-off, at a fraction of the bracket's last halvings.)
        let (projected, _) = self.projection_near(v, f64::NAN);
        let mut z = [0.0; 4];
        for k in 0..4 {
            z[k] = projected[k] - v[k];
        }
        z[0] = z[0].max(self.support_of([z[1], z[2], z[3]]) * (1.0 + 8.0 * f64::EPSILON));
        -0.5 * (0..4).map(|k| (v[k] + z[k]).powi(2)).sum::<f64>()
    }
}

fn four(r: &[f64]) -> [f64; 4] {
    [r[0], r[1], r[2], r[3]]
}

impl ContactCone for SoftFinger {
    fn dimension(&self) -> usize {
        4
    }

    fn excess(&self, r: &[f64]) -> f64 {
        self.signed_excess_of(four(r)).max(0.0)
    }

    fn support(&self, tangential: &[f64]) -> f64 {
        self.support_of([tangential[0], tangential[1], tangential[2]])
    }

    fn least_energy(&self, v: &[f64]) -> f64 {
        self.least_energy_of(four(v))
    }
}

impl SmoothCone for SoftFinger {
    fn project(&self, p: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.projection_with(four(p)).0);
    }

    fn projection_jacobian(&self, p: &[f64], out: &mut [f64]) {
        for (row, values) in self.jacobian_of(four(p)).iter().enumerate() {
            out[4 * row..4 * row + 4].copy_from_slice(values);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_cone(rng: &mut ChaCha8Rng) -> SoftFinger {
        SoftFinger::new(
            [rng.random_range(0.05..2.0), rng.random_range(0.05..2.0)],
            rng.random_range(0.01..1.0),
        )
    }

    /// A random point; one in four with no normal component (a root of the boundary's
    /// equation at `s = 1`, where `p_n / (1 - s)` is 0/0).
    fn random_point(rng: &mut ChaCha8Rng) -> [f64; 4] {
        let mut p = [0; 4].map(|_| rng.random_range(-2.0..2.0));
        if rng.random_range(0..4) == 0 {
            p[0] = 0.0;
        }
        p
    }

    /// The projection lies on the cone, and `p - Pi(p)` is in the polar cone and
    /// orthogonal to `Pi(p)` (Moreau): the characterisation of the projection, checked
    /// without the projection's own formulas.
    #[test]
    fn the_projection_satisfies_moreau() {
        let mut rng = ChaCha8Rng::seed_from_u64(26);
        for _ in 0..2000 {
            let cone = random_cone(&mut rng);
            let p = random_point(&mut rng);
            let (r, _) = cone.projection_with(p);
            let scale = 1.0 + p.iter().map(|x| x.abs()).fold(0.0, f64::max);
            assert!(cone.signed_excess_of(r) <= 1e-12 * scale, "{p:?} -> {r:?}");
            let z = [p[0] - r[0], p[1] - r[1], p[2] - r[2], p[3] - r[3]];
            // In the polar: z_n + h(z_t) <= 0.
            assert!(
                z[0] + cone.support_of([z[1], z[2], z[3]]) <= 1e-10 * scale,
                "{p:?}: {z:?} not polar"
            );
            let inner: f64 = (0..4).map(|k| z[k] * r[k]).sum();
            assert!(inner.abs() <= 1e-10 * scale * scale, "{p:?}: {inner}");
        }
    }

    /// The dual's projection (from a hint, stopped at round-off) is the precise one to
    /// round-off, from any hint or none.
    #[test]
    fn the_projection_near_a_hint_is_the_projection() {
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        for _ in 0..2000 {
            let cone = random_cone(&mut rng);
            let p = random_point(&mut rng);
            let (precise, s) = cone.projection_with(p);
            let scale = 1.0 + p.iter().map(|x| x.abs()).fold(0.0, f64::max);
            for hint in [f64::NAN, s, 0.5 * s, 2.0 * s + 0.1] {
                let (near, t) = cone.projection_near(p, hint);
                assert_eq!(t == 0.0, s == 0.0, "{p:?}");
                assert_eq!(t.is_nan(), s.is_nan(), "{p:?}");
                for k in 0..4 {
                    assert!(
                        (near[k] - precise[k]).abs() <= 1e-12 * scale,
                        "{p:?} hint {hint}: {near:?} vs {precise:?}"
                    );
                }
            }
        }
    }

    /// The Jacobian against central differences of the projection.
    #[test]
    fn the_jacobian_is_the_derivative_of_the_projection() {
        let mut rng = ChaCha8Rng::seed_from_u64(27);
        let h = 1e-6;
        for _ in 0..500 {
            let cone = random_cone(&mut rng);
            let p = random_point(&mut rng);
            let jacobian = cone.jacobian_of(p);
            for k in 0..4 {
                let (mut plus, mut minus) = (p, p);
                plus[k] += h;
                minus[k] -= h;
                let (a, _) = cone.projection_with(plus);
                let (b, _) = cone.projection_with(minus);
                for row in 0..4 {
                    let numeric = (a[row] - b[row]) / (2.0 * h);
                    // Near a kink the one-sided limits differ: skip points that close.
                    let (_, s_plus) = cone.projection_with(plus);
                    let (_, s_minus) = cone.projection_with(minus);
                    if (s_plus == 0.0) != (s_minus == 0.0) || s_plus.is_nan() != s_minus.is_nan() {
                        continue;
                    }
                    assert!(
                        (numeric - jacobian[row][k]).abs() <= 1e-4 * (1.0 + numeric.abs()),
                        "{p:?} d{row}/d{k}: {numeric} vs {}",
                        jacobian[row][k]
                    );
                }
            }
        }
    }

    /// The least energy is a lower bound at every sampled cone point, and attained
    /// (to sampling accuracy) by the projection.
    #[test]
    fn the_least_energy_bounds_and_is_attained() {
        let mut rng = ChaCha8Rng::seed_from_u64(28);
        for _ in 0..300 {
            let cone = random_cone(&mut rng);
            let v = random_point(&mut rng);
            let bound = cone.least_energy_of(v);
            let value = |r: [f64; 4]| (0..4).map(|k| 0.5 * r[k] * r[k] - v[k] * r[k]).sum::<f64>();
            for _ in 0..200 {
                let direction = random_point(&mut rng);
                let reach = cone.reach_of([direction[1], direction[2], direction[3]]);
                let n = rng.random_range(0.0..3.0);
                let r = if reach > 0.0 {
                    let t = n / reach * rng.random_range(0.0..1.0);
                    [n, direction[1] * t, direction[2] * t, direction[3] * t]
                } else {
                    [n, 0.0, 0.0, 0.0]
                };
                assert!(bound <= value(r) + 1e-12, "{v:?}: {bound} > {}", value(r));
            }
            let (projected, _) = cone.projection_with(v);
            assert!((value(projected) - bound).abs() <= 1e-9 * (1.0 + bound.abs()));
        }
    }
}
