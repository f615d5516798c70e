//! The soft finger under the linearised friction model (`friction_model: pyramid`): the
//! bipyramid inscribed in the soft-finger cone, the convex hull of the friction pyramid's
//! cross-section (the polygon in the plane of no torsion) and the two pure torsions
//! `tau_n = +-k r_n`. In the cone's own coordinates `(u, v, w) = (r_t1/mu_1, r_t2/mu_2,
//! tau_n/k)` its faces are `cos(theta) u + sin(theta) v + cos(pi/sides) |w| <=
//! cos(pi/sides) r_n`, two a face of the pyramid; its vertices lie on the soft cone, so
//! its forces are feasible for it.

use super::law::ContactCone;
use super::pyramid::Pyramid;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftPyramid {
    pub pyramid: Pyramid,
    /// The torsion's coefficient in the unit of the stored torsion (see [`super::SoftFinger`]).
    pub k: f64,
}

impl SoftPyramid {
    pub fn new(mu: [f64; 2], k: f64, sides: u32) -> SoftPyramid {
        SoftPyramid {
            pyramid: Pyramid::new(mu, sides),
            k,
        }
    }

    /// The faces as `(cos(pi/sides), cos(theta), sin(theta), sign)`: the pyramid's, each
    /// with either sign of the torsion.
    pub fn faces(&self) -> impl Iterator<Item = [f64; 4]> {
        self.pyramid.faces().flat_map(|[cos_half, cos, sin]| {
            [1.0, -1.0].map(move |sign| [cos_half, cos, sin, sign])
        })
    }

    /// The edges: the pyramid's `(1, mu_1 cos(phi_k), mu_2 sin(phi_k), 0)` and the pure
    /// torsions `(1, 0, 0, +-k)`.
    pub fn edges(&self) -> Vec<[f64; 4]> {
        let mut edges: Vec<[f64; 4]> = self
            .pyramid
            .edges()
            .map(|[n, t1, t2]| [n, t1, t2, 0.0])
            .collect();
        edges.push([1.0, 0.0, 0.0, self.k]);
        edges.push([1.0, 0.0, 0.0, -self.k]);
        edges
    }

    fn support_of(&self, rest: [f64; 3]) -> f64 {
        self.pyramid
            .support_of([rest[0], rest[1]])
            .max(self.k * rest[2].abs())
    }
}

impl ContactCone for SoftPyramid {
    fn dimension(&self) -> usize {
        4
    }

    fn excess(&self, r: &[f64]) -> f64 {
        let mu = self.pyramid.mu;
        let (u, v, w) = (r[1] / mu[0], r[2] / mu[1], r[3] / self.k);
        let reach = self
            .pyramid
            .faces()
            .map(|[cos_half, cos, sin]| (cos * u + sin * v) / cos_half + w.abs())
            .fold(f64::NEG_INFINITY, f64::max);
        (reach - r[0]).max(0.0)
    }

    /// The best vertex: the polygon's, or a pure torsion's `k |v_tau|`.
    fn support(&self, tangential: &[f64]) -> f64 {
        self.support_of([tangential[0], tangential[1], tangential[2]])
    }

    /// `-1/2 |v + z|^2` for a `z` in the bipyramid's dual cone `{z . e >= 0 on every
    /// edge e}`: `z = Pi(v) - v` from the projection onto the cone of the edges (a
    /// non-negative least-squares problem, [`project_onto_edges`]), raised along the
    /// normal into the dual cone past its own rounding. A lower bound for every such
    /// `z`; the minimum when the projection is exact.
    fn least_energy(&self, v: &[f64]) -> f64 {
        let v = [v[0], v[1], v[2], v[3]];
        let edges = self.edges();
        let projected = project_onto_edges(&edges, v);
        let mut z = [0.0; 4];
        for k in 0..4 {
            z[k] = projected[k] - v[k];
        }
        // Every edge has normal component 1: z . e >= 0 needs z_n >= -(z_t . e_t).
        let needed = edges
            .iter()
            .map(|edge| -(z[1] * edge[1] + z[2] * edge[2] + z[3] * edge[3]))
            .fold(f64::NEG_INFINITY, f64::max);
        let magnitude = edges
            .iter()
            .map(|edge| (z[1] * edge[1]).abs() + (z[2] * edge[2]).abs() + (z[3] * edge[3]).abs())
            .fold(0.0, f64::max);
        z[0] = z[0].max(needed + 8.0 * f64::EPSILON * magnitude);
        -0.5 * (0..4).map(|k| (v[k] + z[k]).powi(2)).sum::<f64>()
    }
}

/// Iterations of the active-set method: each adds or drops an edge; a few suffice in 4
/// dimensions, the cap guards against cycling on degenerate data.
const ACTIVE_SET_ITERATIONS: usize = 64;

/// The projection of `v` onto the cone spanned by `edges`, `min |E l - v|` over `l >= 0`,
/// by Lawson and Hanson's active-set method (non-negative least squares) on the normal
/// equations of the active edges. Approximate only where the active edges are nearly
/// dependent; its users need any point of the cone, not the exact projection.
fn project_onto_edges(edges: &[[f64; 4]], v: [f64; 4]) -> [f64; 4] {
    let mut weights = vec![0.0; edges.len()];
    let mut active: Vec<usize> = Vec::new();
    let point = |weights: &[f64]| {
        let mut out = [0.0; 4];
        for (edge, weight) in edges.iter().zip(weights) {
            for k in 0..4 {
                out[k] += weight * edge[k];
            }
        }
        out
    };
    let dot = |a: &[f64; 4], b: &[f64; 4]| (0..4).map(|k| a[k] * b[k]).sum::<f64>();
    let scale = dot(&v, &v).sqrt().max(f64::MIN_POSITIVE);
    for _ in 0..ACTIVE_SET_ITERATIONS {
        let current = point(&weights);
        let residual = [0, 1, 2, 3].map(|k| v[k] - current[k]);
        let entering = (0..edges.len())
            .filter(|index| !active.contains(index))
            .map(|index| (index, dot(&edges[index], &residual)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match entering {
            Some((index, gain)) if gain > 1e-14 * scale => active.push(index),
            _ => break,
        }
        loop {
            let Some(solution) = least_squares(edges, &active, v) else {
                active.pop();
                return point(&weights);
            };
            if solution.iter().all(|&value| value > 0.0) {
                for (&index, value) in active.iter().zip(&solution) {
                    weights[index] = *value;
                }
                break;
            }
            // Step towards the unconstrained solution until a weight reaches 0; drop it.
            let mut step: f64 = 1.0;
            for (&index, &value) in active.iter().zip(&solution) {
                if value <= 0.0 {
                    let current = weights[index];
                    step = step.min(current / (current - value));
                }
            }
            for (&index, &value) in active.iter().zip(&solution) {
                weights[index] += step * (value - weights[index]);
            }
            active.retain(|&index| weights[index] > 1e-15 * scale);
            for (index, weight) in weights.iter_mut().enumerate() {
                if !active.contains(&index) {
                    *weight = 0.0;
                }
            }
            if active.is_empty() {
                break;
            }
        }
    }
    point(&weights)
}

/// The least-squares weights of the `active` edges for `v` (their Gram system), or
/// `None` when the edges are dependent.
fn least_squares(edges: &[[f64; 4]], active: &[usize], v: [f64; 4]) -> Option<Vec<f64>> {
    let size = active.len();
    let gram = nalgebra::DMatrix::from_fn(size, size, |i, j| {
        (0..4)
            .map(|k| edges[active[i]][k] * edges[active[j]][k])
            .sum::<f64>()
    });
    let rhs = nalgebra::DVector::from_fn(size, |i, _| {
        (0..4).map(|k| edges[active[i]][k] * v[k]).sum::<f64>()
    });
    let solution = gram.cholesky()?.solve(&rhs);
    solution
        .iter()
        .all(|value| value.is_finite())
        .then(|| solution.iter().copied().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The least energy bounds the value at sampled points of the bipyramid (convex
    /// combinations of its edges) and is attained to sampling accuracy by its edges'
    /// projection.
    #[test]
    fn the_least_energy_bounds_and_is_nearly_attained() {
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        for _ in 0..300 {
            let set = SoftPyramid::new(
                [rng.random_range(0.1..1.5), rng.random_range(0.1..1.5)],
                rng.random_range(0.02..1.0),
                [4, 6, 8][rng.random_range(0..3)],
            );
            let v = [0; 4].map(|_| rng.random_range(-2.0..2.0));
            let bound = set.least_energy(&v);
            let value = |r: [f64; 4]| (0..4).map(|k| 0.5 * r[k] * r[k] - v[k] * r[k]).sum::<f64>();
            let edges = set.edges();
            for _ in 0..300 {
                let mut r = [0.0; 4];
                for edge in &edges {
                    let weight = rng.random_range(0.0..1.0_f64).powi(4);
                    for k in 0..4 {
                        r[k] += weight * edge[k];
                    }
                }
                assert!(set.excess(&r) <= 1e-12, "{r:?}");
                assert!(bound <= value(r) + 1e-12, "{v:?}: {bound} > {}", value(r));
            }
            let projected = project_onto_edges(&edges, v);
            assert!(
                (value(projected) - bound).abs() <= 1e-9 * (1.0 + bound.abs()),
                "{v:?}"
            );
        }
    }
}
