//! The Coulomb friction cone of eq. 4, `|(r_t1/mu_1, r_t2/mu_2)| <= r_n`: isotropic when
//! `mu_1 = mu_2` (circular, everything in closed form), orthotropic otherwise (elliptic,
//! the projection's multiplier found by a bracketed Newton iteration).
//!
//! It has two projections, each for its user, and they are not interchangeable bit for
//! bit: [`Coulomb::projection_near`] (the dual's Newton steps and the EP's `dual`
//! encoding) stops at the round-off of its 1-D equation and starts from a nearby
//! point's multiplier; [`Coulomb::precise_projection`] (the certificates' lower bounds)
//! halves its bracket until it cannot shrink, whatever the cost, to full precision.

use super::law::{ContactCone, SmoothCone};
use super::root::bracketed_newton;

/// How close to 1 the orthotropic projection's multiplier may come before its Jacobian
/// is taken by central differences (the closed form loses eps / |1 - s|).
const ORTHOTROPIC_SINGULAR: f64 = 1e-6;
/// Newton iterations of the orthotropic projection: it converges quadratically within a
/// handful; the cap only guards against a pathological bracket.
const PROJECTION_ITERATIONS: usize = 100;

/// The friction cone of a contact with coefficients `mu = [mu_1, mu_2]` along its two
/// principal tangential axes, in local components `(r_n, r_t1, r_t2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coulomb {
    pub mu: [f64; 2],
}

impl Coulomb {
    pub fn new(mu: [f64; 2]) -> Coulomb {
        Coulomb { mu }
    }

    /// How far `r` lies outside the cone: `max(0, |(r_t1/mu_1, r_t2/mu_2)| - r_n)`.
    #[inline]
    pub fn excess_of(&self, r: [f64; 3]) -> f64 {
        self.signed_excess_of(r).max(0.0)
    }

    /// [`Coulomb::excess_of`] without the floor at 0: `|(r_t1/mu_1, r_t2/mu_2)| - r_n`,
    /// negative inside the cone (how far inside, in normal-force units).
    #[inline]
    pub fn signed_excess_of(&self, r: [f64; 3]) -> f64 {
        let [normal, tangent, bitangent] = r;
        self.reach_of([tangent, bitangent]) - normal
    }

    /// The normal force the tangential part `r_t` needs to lie in the cone:
    /// `|(r_t1/mu_1, r_t2/mu_2)|`.
    #[inline]
    pub fn reach_of(&self, tangential: [f64; 2]) -> f64 {
        let [mu_1, mu_2] = self.mu;
        (tangential[0] / mu_1).hypot(tangential[1] / mu_2)
    }

    /// The support function of the cross-section, the ellipse of semi-axes `mu`:
    /// `h(v_t) = |(mu_1 v_1, mu_2 v_2)|`.
    #[inline]
    pub fn support_of(&self, tangential: [f64; 2]) -> f64 {
        (self.mu[0] * tangential[0]).hypot(self.mu[1] * tangential[1])
    }

    /// The Euclidean projection of `p` (see [`Coulomb::projection_near`]).
    #[inline]
    pub fn projection(&self, p: [f64; 3]) -> [f64; 3] {
        project(p, self.mu)
    }

    /// The projection of `p`, with where it lies; `hint`, when it is an orthotropic
    /// boundary's, is that of a nearby point (the contact's previous evaluation), where
    /// the 1-D Newton iteration starts.
    #[inline]
    pub fn projection_near(&self, p: [f64; 3], hint: Projected) -> ([f64; 3], Projected) {
        project_keeping(p, self.mu, hint)
    }

    /// The projection of `p` to full precision whatever the anisotropy (the bracket
    /// halved until it cannot shrink): for certificates.
    pub fn precise_projection(&self, p: [f64; 3]) -> [f64; 3] {
        precise_projection(p, self.mu)
    }

    /// The Jacobian `dPi/dq` of the projection at `q` whose projection
    /// ([`Coulomb::projection_near`]) is `projected`, lying where `side` says.
    #[inline]
    pub fn jacobian_at(&self, q: [f64; 3], projected: [f64; 3], side: Projected) -> [[f64; 3]; 3] {
        projection_jacobian_at(q, self.mu, projected, side)
    }

    /// `min_{r in K} 1/2 |r|^2 - v . r`, never above the true value: `-1/2 |Pi(v)|^2`
    /// needs the projection, which for an elliptic cone is iterative; instead
    /// `z = Pi(v) - v` is pushed into the dual cone `K*` and `-1/2 |v + z|^2` is used, a
    /// bound for every `z in K*` (`z . r >= 0` on `K`), equal to the minimum when the
    /// projection is exact.
    pub fn least_energy_of(&self, v: [f64; 3]) -> f64 {
        let mu = self.mu;
        let projected = self.precise_projection(v);
        let mut z = [0.0; 3];
        for k in 0..3 {
            z[k] = projected[k] - v[k];
        }
        // Into K*: |(mu_1 z_1, mu_2 z_2)| <= z_n, raised a hair past the rounding of
        // the test itself.
        let needed = (mu[0] * z[1]).hypot(mu[1] * z[2]) * (1.0 + 4.0 * f64::EPSILON);
        z[0] = z[0].max(needed);
        -0.5 * (0..3).map(|k| (v[k] + z[k]).powi(2)).sum::<f64>()
    }
}

fn three(r: &[f64]) -> [f64; 3] {
    [r[0], r[1], r[2]]
}

impl ContactCone for Coulomb {
    fn dimension(&self) -> usize {
        3
    }

    fn excess(&self, r: &[f64]) -> f64 {
        self.excess_of(three(r))
    }

    fn support(&self, tangential: &[f64]) -> f64 {
        self.support_of([tangential[0], tangential[1]])
    }

    fn least_energy(&self, v: &[f64]) -> f64 {
        self.least_energy_of(three(v))
    }
}

impl SmoothCone for Coulomb {
    fn project(&self, p: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.projection(three(p)));
    }

    fn projection_jacobian(&self, p: &[f64], out: &mut [f64]) {
        let jacobian = projection_jacobian(three(p), self.mu);
        for (row, values) in jacobian.iter().enumerate() {
            out[3 * row..3 * row + 3].copy_from_slice(values);
        }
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
fn project(p: [f64; 3], mu: [f64; 2]) -> [f64; 3] {
    project_keeping(p, mu, Projected::Apex).0
}

/// Where a point's projection onto its cone lies, with what the projection's Jacobian
/// needs of it ([`Coulomb::jacobian_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projected {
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
        let next = bracketed_newton(s, value, slope, &mut low, &mut high);
        s = next;
    }
    let a = first * squares[0] / (squares[0] + s);
    let b = second * squares[1] / (squares[1] + s);
    // On the boundary exactly: r_n = |(r_1/mu_1, r_2/mu_2)|.
    let projected_normal = ((a / mu[0]).powi(2) + (b / mu[1]).powi(2)).sqrt();
    ([projected_normal, a, b], s)
}

/// The Jacobian `dPi/dq` of [`project`] at `q` (symmetric; at a kink, one of the
/// one-sided limits): the identity inside the cone, zero in its polar cone, and on the
/// boundary in closed form for an isotropic cone and by implicit differentiation for an
/// orthotropic one.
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

/// The Euclidean projection of `p = (p_n, p_1, p_2)` onto the cone
/// `|(r_1/mu_1, r_2/mu_2)| <= r_n`, to full precision whatever the anisotropy.
///
/// On the boundary the KKT conditions give `r_j = p_j mu_j^2 / (mu_j^2 + s)` and
/// `r_n = p_n / (1 - s)` for the multiplier `s > 0`, the root of the strictly decreasing
/// `psi(s) = (1 - s) T(s) - p_n`, `T(s) = |(p_j mu_j / (mu_j^2 + s))_j|`. The root is
/// bracketed and the bracket halved (or a Newton step taken inside it) until it cannot
/// shrink any more: no tolerance on `psi`, whose scale varies by many orders of magnitude
/// over the bracket when the two coefficients do.
fn precise_projection(p: [f64; 3], mu: [f64; 2]) -> [f64; 3] {
    let [normal, first, second] = p;
    if norm2(first / mu[0], second / mu[1]) <= normal {
        return p;
    }
    let c = [first * mu[0], second * mu[1]];
    if norm2(c[0], c[1]) <= -normal {
        return [0.0; 3];
    }
    if mu[0] == mu[1] {
        // The circular cone in closed form: `r_n = (p_n + mu |p_t|) / (1 + mu^2)`,
        // `r_t = mu r_n p_t / |p_t|` (|p_t| > 0 here: `p` is outside the cone and not in
        // its polar cone).
        let mu = mu[0];
        let tangential = norm2(first, second);
        let projected_normal = (normal + mu * tangential) / (1.0 + mu * mu);
        let scale = mu * projected_normal / tangential;
        return [projected_normal, first * scale, second * scale];
    }
    let squares = [mu[0] * mu[0], mu[1] * mu[1]];
    let psi = |s: f64| -> (f64, f64) {
        let inverse = [1.0 / (squares[0] + s), 1.0 / (squares[1] + s)];
        let a = c[0] * inverse[0];
        let b = c[1] * inverse[1];
        let t = norm2(a, b);
        let dt = if t > 0.0 {
            -(a * a * inverse[0] + b * b * inverse[1]) / t
        } else {
            0.0
        };
        ((1.0 - s) * t - normal, -t + (1.0 - s) * dt)
    };
    let (mut low, mut high) = (0.0_f64, 1.0_f64);
    while psi(high).0 > 0.0 && high < 1e300 {
        low = high;
        high *= 2.0;
    }
    // From the root of the circular cone of the mean coefficient when it lies in the
    // bracket (Newton's method then needs a few steps fewer than from its middle).
    let mean = 0.5 * (mu[0] + mu[1]);
    let tangential = norm2(first, second);
    let guess = (mean * tangential - normal * mean * mean) / (mean * tangential + normal);
    let mut s = if guess > low && guess < high {
        guess
    } else {
        0.5 * (low + high)
    };
    for _ in 0..400 {
        let (value, slope) = psi(s);
        if value == 0.0 {
            break;
        }
        let next = bracketed_newton(s, value, slope, &mut low, &mut high);
        if next <= low || next >= high || next == s {
            break;
        }
        s = next;
    }
    let a = first * squares[0] / (squares[0] + s);
    let b = second * squares[1] / (squares[1] + s);
    [norm2(a / mu[0], b / mu[1]), a, b]
}

/// `|(a, b)|`: `sqrt(a^2 + b^2)` where its squares neither overflow nor underflow (a
/// few ulps, against `hypot`'s one, at a fraction of its cost), `hypot` elsewhere.
fn norm2(a: f64, b: f64) -> f64 {
    let squared = a * a + b * b;
    if squared.is_normal() && squared < 1e300 {
        squared.sqrt()
    } else {
        a.hypot(b)
    }
}

#[cfg(test)]
mod tests {
    use super::Coulomb;
    use super::{project, projection_jacobian};
    use crate::cone::law::{ContactCone, SmoothCone};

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

    /// Moreau's decomposition: `p` is the sum of its projections onto the cone and onto
    /// the polar cone, which are orthogonal, and the polar part is in the polar cone
    /// (`v_n + h(v_t) <= 0`).
    #[test]
    fn the_polar_projection_completes_the_projection() {
        let cone = Coulomb::new([0.4, 0.9]);
        for k in 0..40 {
            let angle = 0.37 * k as f64;
            let p = [1.0 - 0.1 * k as f64, 2.0 * angle.cos(), 1.5 * angle.sin()];
            let (mut inside, mut polar) = ([0.0; 3], [0.0; 3]);
            cone.project(&p, &mut inside);
            cone.project_polar(&p, &mut polar);
            let dot: f64 = (0..3).map(|i| inside[i] * polar[i]).sum();
            assert!(
                dot.abs() <= 1e-12,
                "{p:?}: the parts are not orthogonal ({dot})"
            );
            assert!(
                cone.excess(&inside) <= 1e-12,
                "{p:?}: {inside:?} outside the cone"
            );
            let reach = polar[0] + cone.support(&polar[1..]);
            assert!(
                reach <= 1e-12,
                "{p:?}: {polar:?} outside the polar cone ({reach})"
            );
            for i in 0..3 {
                assert!((inside[i] + polar[i] - p[i]).abs() <= 1e-15 * p[i].abs().max(1.0));
            }
        }
    }

    /// Both projections agree to round-off (the precise one is the certificates', the
    /// other the Newton steps'), and the trait's Jacobian is the inherent one.
    #[test]
    fn the_two_projections_agree() {
        for mu in [[0.5, 0.5], [0.4, 0.9], [1.3, 0.2]] {
            let cone = Coulomb::new(mu);
            for k in 0..50 {
                let angle = 0.61 * k as f64;
                let p = [0.8 - 0.05 * k as f64, 1.7 * angle.cos(), 0.9 * angle.sin()];
                let (fast, precise) = (cone.projection(p), cone.precise_projection(p));
                for i in 0..3 {
                    assert!(
                        (fast[i] - precise[i]).abs() <= 1e-12,
                        "{p:?}, {mu:?}: {fast:?} against {precise:?}"
                    );
                }
                let mut flat = [0.0; 9];
                cone.projection_jacobian(&p, &mut flat);
                let jacobian = projection_jacobian(p, mu);
                assert_eq!(
                    flat,
                    [jacobian[0], jacobian[1], jacobian[2]].concat().as_slice()
                );
                let _ = project(p, mu);
            }
        }
    }
}
