//! The `sides`-sided pyramid inscribed in a Coulomb cone: the linearised friction of the
//! paper's LCP baseline. Its vertices lie on the cone, so its forces are feasible for
//! the true cone. Two descriptions of one set: its edges (the certificates' support
//! function and least energy) and its faces (the programs' linear rows).

use super::law::ContactCone;

/// The pyramid with `sides` edges inscribed in the cone of coefficients `mu`, its first
/// edge along the first principal tangential axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pyramid {
    pub mu: [f64; 2],
    pub sides: u32,
}

impl Pyramid {
    pub fn new(mu: [f64; 2], sides: u32) -> Pyramid {
        Pyramid { mu, sides }
    }

    /// The edges `(1, mu_1 cos(phi_k), mu_2 sin(phi_k))`, `phi_k = 2 pi k / sides`: its
    /// vertices at unit normal force lie on the cone.
    pub fn edges(&self) -> impl Iterator<Item = [f64; 3]> {
        pyramid_edges(self.mu, self.sides)
    }

    /// The faces between consecutive edges, each as `(cos(pi/sides), cos(theta),
    /// sin(theta))`, `theta` its mid-angle: in the cone's own coordinates
    /// `(u, v) = (r_t1/mu_1, r_t2/mu_2)` the face is `cos(theta) u + sin(theta) v <=
    /// cos(pi/sides) r_n`, and cuts inside the cone.
    pub fn faces(&self) -> impl Iterator<Item = [f64; 3]> {
        let half_angle = std::f64::consts::PI / f64::from(self.sides);
        (0..self.sides).map(move |face| {
            let theta = half_angle * (2.0 * f64::from(face) + 1.0);
            [half_angle.cos(), theta.cos(), theta.sin()]
        })
    }

    /// The support function of the cross-section, the polygon: its best vertex,
    /// `max_k (e_k1 v_1 + e_k2 v_2)`.
    pub fn support_of(&self, tangential: [f64; 2]) -> f64 {
        self.edges()
            .map(|edge| edge[1] * tangential[0] + edge[2] * tangential[1])
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl ContactCone for Pyramid {
    fn dimension(&self) -> usize {
        3
    }

    /// The worst face's excess in force units: `max(0, max_k (cos(theta_k) u +
    /// sin(theta_k) v) / cos(pi/sides) - r_n)`.
    fn excess(&self, r: &[f64]) -> f64 {
        let (u, v) = (r[1] / self.mu[0], r[2] / self.mu[1]);
        let reach = self
            .faces()
            .map(|[cos_half, cos, sin]| (cos * u + sin * v) / cos_half)
            .fold(f64::NEG_INFINITY, f64::max);
        (reach - r[0]).max(0.0)
    }

    fn support(&self, tangential: &[f64]) -> f64 {
        self.support_of([tangential[0], tangential[1]])
    }

    fn least_energy(&self, v: &[f64]) -> f64 {
        pyramid_total_minimum([v[0], v[1], v[2]], self.mu, self.sides)
    }
}

fn pyramid_edges(mu: [f64; 2], sides: u32) -> impl Iterator<Item = [f64; 3]> {
    let step = std::f64::consts::TAU / f64::from(sides);
    (0..sides).map(move |k| {
        let angle = step * f64::from(k);
        [1.0, mu[0] * angle.cos(), mu[1] * angle.sin()]
    })
}

/// `min_{r in K} 1/2 |r|^2 - v . r` over the pyramid: the projection lies inside, on a
/// face, on an edge or at the apex; every candidate of each kind is tried and the least
/// value taken, so the true projection is among them.
fn pyramid_total_minimum(v: [f64; 3], mu: [f64; 2], sides: u32) -> f64 {
    let value = |r: [f64; 3]| -> f64 { (0..3).map(|k| 0.5 * r[k] * r[k] - v[k] * r[k]).sum() };
    let dot = |a: [f64; 3], b: [f64; 3]| -> f64 { (0..3).map(|k| a[k] * b[k]).sum() };
    let edges: Vec<[f64; 3]> = pyramid_edges(mu, sides).collect();
    let size = dot(v, v).sqrt();
    // A candidate a rounding error outside the pyramid only lowers the minimum (safe for
    // a lower bound); any slack beyond rounding would inflate the leak of a Farkas
    // certificate (`infeasibility`), so only a few ulps are allowed. A projection a hair
    // inside a face whose coefficients round negative is covered by the edge candidate,
    // to round-off.
    let slack = 4.0 * f64::EPSILON * size;
    // The apex.
    let mut best = 0.0_f64;
    // Inside: v itself, if no face excludes it. Face k is spanned by edges k and k + 1;
    // its outward normal is (e_k x e_{k+1}) oriented away from the axis.
    let mut inside = true;
    for k in 0..edges.len() {
        let (a, b) = (edges[k], edges[(k + 1) % edges.len()]);
        let normal = cross(a, b);
        let outward = if dot(normal, [1.0, 0.0, 0.0]) > 0.0 {
            normal.map(|x| -x)
        } else {
            normal
        };
        let length = dot(outward, outward).sqrt();
        if dot(outward, v) > slack * length {
            inside = false;
        }
        // The face: v projected onto span{a, b}, kept when both coefficients are
        // (nearly) non-negative.
        let (aa, ab, bb) = (dot(a, a), dot(a, b), dot(b, b));
        let (va, vb) = (dot(v, a), dot(v, b));
        let determinant = aa * bb - ab * ab;
        if determinant > 0.0 {
            let alpha = (va * bb - vb * ab) / determinant;
            let beta = (vb * aa - va * ab) / determinant;
            if alpha >= -4.0 * f64::EPSILON && beta >= -4.0 * f64::EPSILON {
                let r = [0, 1, 2].map(|k| alpha * a[k] + beta * b[k]);
                best = best.min(value(r));
            }
        }
        // The edge ray.
        let t = (va / aa).max(0.0);
        best = best.min(value(a.map(|x| t * x)));
    }
    if inside {
        best = best.min(value(v));
    }
    best
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every edge is on the boundary of each face it bounds and inside every other one,
    /// so the faces and the edges describe one set; the edges lie on the cone.
    #[test]
    fn edges_and_faces_describe_one_pyramid() {
        for (mu, sides) in [([0.5, 0.5], 3), ([0.4, 0.9], 4), ([1.3, 0.2], 7)] {
            let pyramid = Pyramid::new(mu, sides);
            for edge in pyramid.edges() {
                assert!(pyramid.excess(&edge).abs() <= 1e-12, "{edge:?}");
                let cone = crate::cone::coulomb::Coulomb::new(mu);
                let on_cone = ((edge[1] / mu[0]).hypot(edge[2] / mu[1]) - edge[0]).abs();
                assert!(on_cone <= 1e-12 && cone.excess(&edge) <= 1e-12);
                let support = pyramid.support(&edge[1..]);
                assert!(support >= edge[1] * edge[1] + edge[2] * edge[2] - 1e-12);
            }
            // The axis is inside, a point beyond a face's middle is outside.
            assert_eq!(pyramid.excess(&[1.0, 0.0, 0.0]), 0.0);
            let [cos_half, cos, sin] = pyramid.faces().next().unwrap();
            let beyond = [
                1.0,
                1.01 * cos_half * cos * mu[0],
                1.01 * cos_half * sin * mu[1],
            ];
            assert!(pyramid.excess(&beyond) > 0.0);
        }
    }

    /// The least energy is attained: it equals `1/2 |r|^2 - v . r` at some pyramid point
    /// (sampled on the faces, or `v` itself inside), to the sampling's resolution, and no
    /// sample is below it.
    #[test]
    fn the_least_energy_is_a_lower_bound() {
        let pyramid = Pyramid::new([0.4, 0.9], 5);
        let edges: Vec<[f64; 3]> = pyramid.edges().collect();
        for v in [
            [0.3, 2.0, -1.0],
            [-0.2, 0.5, 0.7],
            [1.0, 0.1, 0.0],
            [-1.0, 0.0, 0.1],
        ] {
            let least = pyramid.least_energy(&v);
            let mut best = 0.0_f64;
            for k in 0..edges.len() {
                let (a, b) = (edges[k], edges[(k + 1) % edges.len()]);
                for i in 0..=60 {
                    for j in 0..=60 {
                        let (s, t) = (3.0 * i as f64 / 60.0, 3.0 * j as f64 / 60.0);
                        let r: Vec<f64> = (0..3).map(|c| s * a[c] + t * b[c]).collect();
                        let value: f64 = (0..3).map(|c| 0.5 * r[c] * r[c] - v[c] * r[c]).sum();
                        assert!(value >= least - 1e-12, "{v:?}: {value} below {least}");
                        best = best.min(value);
                    }
                }
            }
            // A point inside is its own projection.
            if pyramid.excess(&v) == 0.0 {
                best = best.min(-0.5 * v.iter().map(|x| x * x).sum::<f64>());
            }
            assert!(
                best - least <= 0.02 * least.abs().max(0.1),
                "{v:?}: {best} against {least}"
            );
        }
    }
}
