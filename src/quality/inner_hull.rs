//! An inner polytope of a convex set in R^6, grown point by point, and the certificate
//! that a ball about the origin lies inside it.
//!
//! The polytope is the convex hull of points of the set (support points, so the hull
//! lies inside it), kept as its boundary of 5-simplices (facets of 6 vertices) by the
//! beneath-beyond method: a point beyond some facets replaces them by the cones from it
//! over their horizon. Floating point can spoil a hull (a near-coplanar point seen from
//! the wrong side), so the lower bound rests on nothing the construction claims; it is
//! checked afresh ([`InnerHull::certified_radius`]):
//!
//! 1. the facets form a closed surface: each ridge (5 vertices) is shared by exactly two
//!    facets, a mod-2 cycle in `R^6 \ {0}`;
//! 2. it winds about the origin: a ray from the origin crosses it an odd number of times
//!    (the parity is the same for every ray, by the cycle's homology, once one ray
//!    meets no facet's boundary), so every ray from the origin meets some facet;
//! 3. each facet lies at least `rho_f = min_k n_f . v_k / |n_f|` from the origin, for
//!    the stored normal `n_f` whatever its round-off (the half-space
//!    `n_f . x >= min_k n_f . v_k` holds the simplex).
//!
//! Every ray from the origin thus reaches, at a distance of at least `min_f rho_f`, a
//! point of a facet: a convex combination of points of the convex set, inside it. With
//! the origin in the set too, the segment between is inside, so the ball of radius
//! `min_f rho_f` is.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{SMatrix, SVector};

use crate::quality::wrench_space::{Wrench, dot};

/// A map keyed by ridges, hashed cheaply: the keys are small integers the hull made
/// itself, nothing a client chooses, so a multiplicative hash suffices (SipHash's
/// resistance to chosen keys buys nothing here and was most of an insertion's cost).
type RidgeMap = HashMap<Ridge, u32, BuildHasherDefault<RidgeHasher>>;

#[derive(Default)]
struct RidgeHasher(u64);

impl Hasher for RidgeHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.write_u64(u64::from(byte));
        }
    }

    fn write_u32(&mut self, value: u32) {
        self.write_u64(u64::from(value));
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (self.0.rotate_left(5) ^ value).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_usize(&mut self, value: usize) {
        self.write_u64(value as u64);
    }
}

/// A hull's vertex indices, ascending.
type Vertices = [u32; 6];
/// A ridge: a facet's vertices but one, ascending.
type Ridge = [u32; 5];

#[derive(Debug, Clone)]
struct Facet {
    vertices: Vertices,
    /// Outward unit normal (away from the hull's interior point).
    normal: Wrench,
    /// `normal . v` for the facet's vertices (their mean): the plane's signed distance
    /// from the origin, positive when the origin is on the inner side.
    offset: f64,
    alive: bool,
}

/// The closest facet of a hull to the origin: its plane's distance (negative when the
/// origin is beyond it) and unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    pub offset: f64,
    pub normal: Wrench,
}

/// The inner polytope.
#[derive(Debug, Clone)]
pub struct InnerHull {
    points: Vec<Wrench>,
    facets: Vec<Facet>,
    alive: usize,
    /// A point strictly inside (the first simplex's centroid): facets face away from it.
    interior: Wrench,
    /// The points' largest norm: the scale of every tolerance.
    scale: f64,
}

impl InnerHull {
    /// The hull of `points`, or `None` when they do not span R^6 (a flat set: no ball
    /// fits in it).
    pub fn new(points: &[Wrench]) -> Option<InnerHull> {
        let scale = points
            .iter()
            .map(|point| dot(point, point).sqrt())
            .fold(0.0, f64::max);
        if !(scale.is_normal() && scale.is_finite()) {
            return None;
        }
        // Pulled towards the points' centroid (in the set: a convex combination of its
        // points), as [`InnerHull::pulled_in`] does.
        let count = points.len() as f64;
        let mut centroid = [0.0; 6];
        for point in points {
            for k in 0..6 {
                centroid[k] += point[k] / count;
            }
        }
        let points: Vec<Wrench> = points
            .iter()
            .map(|point| std::array::from_fn(|k| (1.0 - PULL) * point[k] + PULL * centroid[k]))
            .collect();
        let points = points.as_slice();
        let simplex = spanning_simplex(points, scale)?;
        let mut interior = [0.0; 6];
        for &index in &simplex {
            for k in 0..6 {
                interior[k] += points[index][k] / 7.0;
            }
        }
        let mut hull = InnerHull {
            points: simplex.iter().map(|&index| points[index]).collect(),
            facets: Vec::new(),
            alive: 0,
            interior,
            scale,
        };
        for left_out in 0..7u32 {
            let mut vertices = [0u32; 6];
            let mut next = 0;
            for vertex in 0..7u32 {
                if vertex != left_out {
                    vertices[next] = vertex;
                    next += 1;
                }
            }
            let facet = hull.facet(vertices)?;
            hull.facets.push(facet);
            hull.alive += 1;
        }
        for (index, point) in points.iter().enumerate() {
            if !simplex.contains(&index) {
                hull.insert_as_is(*point);
            }
        }
        Some(hull)
    }

    /// The number of facets.
    pub fn facet_count(&self) -> usize {
        self.alive
    }

    /// The number of points kept (vertices and points inserted inside).
    pub fn point_count(&self) -> usize {
        self.points.len()
    }

    /// The points kept (the vertices among them).
    pub fn points(&self) -> &[Wrench] {
        &self.points
    }

    /// The facet whose plane is nearest the origin (least offset).
    pub fn closest(&self) -> Option<Closest> {
        self.facets
            .iter()
            .filter(|facet| facet.alive)
            .min_by(|a, b| a.offset.total_cmp(&b.offset))
            .map(|facet| Closest {
                offset: facet.offset,
                normal: facet.normal,
            })
    }

    /// A point of the set pulled a hair towards the hull's interior point, which lies in
    /// the set too: still a point of the (convex) set, but off any low-dimensional
    /// subspace its support points share (a contact's wrenches span 3 or 4 dimensions of
    /// the 6, and the hull of the union of such sets would otherwise meet new points in
    /// the planes of old ridges).
    pub fn pulled_in(&self, point: &Wrench) -> Wrench {
        std::array::from_fn(|k| (1.0 - PULL) * point[k] + PULL * self.interior[k])
    }

    /// Adds `point` ([`InnerHull::pulled_in`] first): the facets it lies beyond are
    /// replaced by the cones from it over their horizon. `false` (nothing changed) when it
    /// is beyond none, or when a new facet would be degenerate.
    pub fn insert(&mut self, point: Wrench) -> bool {
        let point = self.pulled_in(&point);
        self.insert_as_is(point)
    }

    /// Adds `point` as it is, trying a few visibility tolerances (relative to the
    /// points' scale) until the facets it sees form a region whose horizon closes up.
    fn insert_as_is(&mut self, point: Wrench) -> bool {
        // Unchanged regions first at every tolerance; a pinched one grown only when all
        // of those are refused.
        [1, GROWTH_ROUNDS].iter().any(|&rounds| {
            VISIBILITY
                .iter()
                .any(|&tolerance| self.insert_seen_within(point, tolerance * self.scale, rounds))
        })
    }

    /// One try of [`InnerHull::insert_as_is`]: the facets whose planes `point` lies more
    /// than `tolerance` beyond are replaced, unless the new facets would leave the
    /// surface open (a ridge through the new point not shared by exactly two of them:
    /// round-off made the visible region other than a ball) or one would be degenerate.
    ///
    /// A region pinched at a face of the horizon (two parts of it meeting there, left by
    /// earlier near-coplanar choices) is first grown by the facets around that face, a
    /// few rounds: the surface stays a set of simplices on support points, and the
    /// certificate ([`InnerHull::certified_radius`]) checks it afresh whatever it is.
    fn insert_seen_within(&mut self, point: Wrench, tolerance: f64, rounds: usize) -> bool {
        let visible: Vec<usize> = self
            .facets
            .iter()
            .enumerate()
            .filter(|(_, facet)| {
                facet.alive && dot(&facet.normal, &point) - facet.offset > tolerance
            })
            .map(|(index, _)| index)
            .collect();
        if visible.is_empty() {
            return false;
        }
        let new_index = u32::try_from(self.points.len()).unwrap_or(u32::MAX);
        self.points.push(point);
        for slack in GROWTH_SLACK {
            let mut grown = visible.clone();
            if let Some(created) = self.grown_cone(&mut grown, new_index, slack, rounds) {
                self.alive = self.alive + created.len() - grown.len();
                self.facets.extend(created);
                if self.facets.len() > 4 * self.alive + 64 {
                    self.facets.retain(|facet| facet.alive);
                }
                return true;
            }
        }
        self.points.pop();
        false
    }

    /// The cone over `visible`, grown while pinched by the facets around the pinched
    /// faces that lie no more than `slack` (relative to the scale) beneath their planes;
    /// on success the facets replaced are marked dead and the new ones returned.
    fn grown_cone(
        &mut self,
        visible: &mut Vec<usize>,
        new_index: u32,
        slack: f64,
        rounds: usize,
    ) -> Option<Vec<Facet>> {
        let point = self.points[new_index as usize];
        for _ in 0..rounds {
            match self.cone_over(visible, new_index) {
                Cone::Closed(created) => {
                    for &index in visible.iter() {
                        self.facets[index].alive = false;
                    }
                    return Some(created);
                }
                Cone::Degenerate => return None,
                Cone::Pinched(faces) => {
                    let before = visible.len();
                    for (index, facet) in self.facets.iter().enumerate() {
                        if facet.alive
                            && dot(&facet.normal, &point) - facet.offset > -slack * self.scale
                            && !visible.contains(&index)
                            && faces
                                .iter()
                                .any(|face| face.iter().all(|v| facet.vertices.contains(v)))
                        {
                            visible.push(index);
                        }
                    }
                    if visible.len() == before {
                        return None;
                    }
                }
            }
        }
        None
    }

    /// The cones from the point `new_index` over the horizon of the `visible` facets.
    fn cone_over(&self, visible: &[usize], new_index: u32) -> Cone {
        let mut ridges = RidgeMap::with_capacity_and_hasher(6 * visible.len(), Default::default());
        for &index in visible {
            for ridge in ridges_of(&self.facets[index].vertices) {
                *ridges.entry(ridge).or_insert(0) += 1;
            }
        }
        let mut created = Vec::new();
        let mut through_new = RidgeMap::default();
        for (ridge, count) in &ridges {
            if *count != 1 {
                continue;
            }
            let mut vertices = [0u32; 6];
            vertices[..5].copy_from_slice(ridge);
            vertices[5] = new_index;
            let Some(facet) = self.facet(vertices) else {
                return Cone::Degenerate;
            };
            for (left_out, ridge) in ridges_of(&vertices).into_iter().enumerate() {
                if left_out != 5 {
                    *through_new.entry(ridge).or_insert(0) += 1;
                }
            }
            created.push(facet);
        }
        // A ridge through the new point is a horizon face (its first 4 vertices: the new
        // point's index is the largest) and the point.
        let pinched: Vec<[u32; 4]> = through_new
            .iter()
            .filter(|(_, count)| **count != 2)
            .map(|(ridge, _)| [ridge[0], ridge[1], ridge[2], ridge[3]])
            .collect();
        if pinched.is_empty() {
            Cone::Closed(created)
        } else {
            Cone::Pinched(pinched)
        }
    }

    /// The facet on `vertices` facing away from the interior point, or `None` when they
    /// do not span a hyperplane.
    fn facet(&self, vertices: Vertices) -> Option<Facet> {
        let base = self.points[vertices[0] as usize];
        let mut rows = [[0.0; 6]; 5];
        for (row, &vertex) in rows.iter_mut().zip(&vertices[1..]) {
            let point = self.points[vertex as usize];
            for k in 0..6 {
                row[k] = point[k] - base[k];
            }
        }
        let mut normal = null_vector(rows, self.scale)?;
        let mut offset = vertices
            .iter()
            .map(|&vertex| dot(&normal, &self.points[vertex as usize]))
            .sum::<f64>()
            / 6.0;
        if dot(&normal, &self.interior) > offset {
            normal = normal.map(|value| -value);
            offset = -offset;
        }
        Some(Facet {
            vertices,
            normal,
            offset,
            alive: true,
        })
    }

    /// The radius of a ball about the origin proved inside the hull (module docs), or
    /// `None` when the proof does not go through (the surface is not closed, does not
    /// wind about the origin, or passes through it).
    pub fn certified_radius(&self) -> Option<f64> {
        let facets: Vec<&Facet> = self.facets.iter().filter(|facet| facet.alive).collect();
        let mut ridges = RidgeMap::with_capacity_and_hasher(3 * facets.len(), Default::default());
        for facet in &facets {
            for ridge in ridges_of(&facet.vertices) {
                *ridges.entry(ridge).or_insert(0) += 1;
            }
        }
        if ridges.values().any(|&count| count != 2) {
            return None;
        }
        let mut radius = f64::INFINITY;
        for facet in &facets {
            let length = dot(&facet.normal, &facet.normal).sqrt();
            let nearest = facet
                .vertices
                .iter()
                .map(|&vertex| dot(&facet.normal, &self.points[vertex as usize]))
                .fold(f64::INFINITY, f64::min);
            radius = radius.min(nearest / length);
        }
        if radius.is_nan() || radius <= 0.0 {
            return None;
        }
        if !RAYS.iter().any(|ray| self.crossings(ray) == Some(true)) {
            return None;
        }
        // Round-off in the dot products above: a relative hair.
        Some(radius * (1.0 - 1e-12))
    }

    /// Whether the ray from the origin along `ray` crosses the surface an odd number of
    /// times; `None` when it passes too near a facet's boundary to tell.
    fn crossings(&self, ray: &Wrench) -> Option<bool> {
        let mut odd = false;
        for facet in self.facets.iter().filter(|facet| facet.alive) {
            // A quick miss first: where the ray meets the facet's plane, if it does,
            // farther from the vertices' centroid than every vertex is, is outside the
            // simplex. (A near miss goes on to the exact test.)
            let towards = dot(&facet.normal, ray);
            if towards > 0.0 {
                let hit = ray.map(|value| value * facet.offset / towards);
                let mut centroid = [0.0; 6];
                for &vertex in &facet.vertices {
                    for k in 0..6 {
                        centroid[k] += self.points[vertex as usize][k] / 6.0;
                    }
                }
                let squared = |point: &Wrench| {
                    (0..6)
                        .map(|k| (point[k] - centroid[k]).powi(2))
                        .sum::<f64>()
                };
                let reach = facet
                    .vertices
                    .iter()
                    .map(|&vertex| squared(&self.points[vertex as usize]))
                    .fold(0.0, f64::max);
                if squared(&hit) > 1.01 * reach {
                    continue;
                }
            } else if facet.offset > 0.0 {
                // Parallel or away from a plane on the far side of the origin.
                continue;
            }
            // Solve sum_k lambda_k v_k - t ray = 0, sum_k lambda_k = 1.
            let mut matrix = SMatrix::<f64, 7, 7>::zeros();
            for (column, &vertex) in facet.vertices.iter().enumerate() {
                let point = self.points[vertex as usize];
                for k in 0..6 {
                    matrix[(k, column)] = point[k] / self.scale;
                }
                matrix[(6, column)] = 1.0;
            }
            for k in 0..6 {
                matrix[(k, 6)] = -ray[k];
            }
            let mut rhs = SVector::<f64, 7>::zeros();
            rhs[6] = 1.0;
            // A singular system: the ray is parallel to the facet's plane, which lies
            // away from the origin, so it does not meet it.
            let Some(solution) = matrix.lu().solve(&rhs) else {
                continue;
            };
            let near_edge = (0..6).any(|k| solution[k].abs() < 1e-9);
            if near_edge || !solution.iter().all(|value| value.is_finite()) {
                return None;
            }
            if (0..6).all(|k| solution[k] > 0.0) && solution[6] > 0.0 {
                odd = !odd;
            }
        }
        Some(odd)
    }
}

/// What [`InnerHull::cone_over`] built.
enum Cone {
    /// The new facets, closing the surface.
    Closed(Vec<Facet>),
    /// A new facet would not span a hyperplane.
    Degenerate,
    /// The horizon faces shared by other than two horizon ridges.
    Pinched(Vec<[u32; 4]>),
}

/// How many times [`InnerHull::insert_seen_within`] grows a pinched visible region.
const GROWTH_ROUNDS: usize = 16;
/// How far beneath its plane (relative to the scale) a facet grown into a pinched
/// region may be: near-coplanar only, so that the surface stays near convex (growing
/// into facets well beneath the point leaves a surface the search cannot refine; the
/// certificate would refuse it, not trust it).
const GROWTH_SLACK: [f64; 1] = [1e-6];

/// How far a point is pulled towards the interior ([`InnerHull::pulled_in`]): a
/// relative loss far below any bracket's width.
const PULL: f64 = 1e-7;

/// The visibility tolerances [`InnerHull::insert_as_is`] tries, relative to the
/// points' scale: strict first, then a near-coplanar facet counted as seen, then as
/// not seen.
const VISIBILITY: [f64; 4] = [1e-12, -1e-12, 1e-9, 1e-7];

/// Rays for the parity test, tried in turn until one passes clear of every facet's
/// boundary: fixed and irregular, so that no grasp's symmetry lines up with them all.
const RAYS: [Wrench; 4] = [
    [0.4118, -0.3215, 0.5237, 0.2871, -0.4402, 0.4139],
    [-0.2914, 0.5561, 0.1437, -0.4882, 0.3117, 0.4956],
    [0.5329, 0.2213, -0.4476, 0.3658, 0.4871, -0.3092],
    [-0.3862, -0.4725, -0.2931, 0.5144, -0.1768, 0.5033],
];

/// The 6 ridges of a facet, each ascending (the facet's vertices are).
fn ridges_of(vertices: &Vertices) -> [Ridge; 6] {
    std::array::from_fn(|left_out| {
        let mut ridge = [0u32; 5];
        let mut next = 0;
        for (index, &vertex) in vertices.iter().enumerate() {
            if index != left_out {
                ridge[next] = vertex;
                next += 1;
            }
        }
        ridge
    })
}

/// Seven of `points` spanning R^6 (greedily, each the farthest from the span of those
/// before), or `None` when they do not span it.
fn spanning_simplex(points: &[Wrench], scale: f64) -> Option<[usize; 7]> {
    let mut chosen = [0usize; 7];
    // The first: the farthest from the points' centroid.
    let count = points.len() as f64;
    let mut centroid = [0.0; 6];
    for point in points {
        for k in 0..6 {
            centroid[k] += point[k] / count;
        }
    }
    let distance = |point: &Wrench, basis: &[Wrench], origin: &Wrench| {
        let mut residual = [0.0; 6];
        for k in 0..6 {
            residual[k] = point[k] - origin[k];
        }
        for direction in basis {
            let along = dot(&residual, direction);
            for k in 0..6 {
                residual[k] -= along * direction[k];
            }
        }
        dot(&residual, &residual).sqrt()
    };
    chosen[0] = farthest(points, |point| distance(point, &[], &centroid))?;
    let origin = points[chosen[0]];
    let mut basis: Vec<Wrench> = Vec::with_capacity(6);
    for slot in 1..7 {
        let index = farthest(points, |point| distance(point, &basis, &origin))?;
        let mut residual = [0.0; 6];
        for k in 0..6 {
            residual[k] = points[index][k] - origin[k];
        }
        for direction in &basis {
            let along = dot(&residual, direction);
            for k in 0..6 {
                residual[k] -= along * direction[k];
            }
        }
        let length = dot(&residual, &residual).sqrt();
        if length.is_nan() || length <= 1e-9 * scale {
            return None;
        }
        basis.push(residual.map(|value| value / length));
        chosen[slot] = index;
    }
    Some(chosen)
}

fn farthest(points: &[Wrench], distance: impl Fn(&Wrench) -> f64) -> Option<usize> {
    points
        .iter()
        .map(&distance)
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(index, _)| index)
}

/// A unit vector orthogonal to the 5 rows (Gauss-Jordan elimination with full
/// pivoting), or `None` when they are (nearly) dependent.
fn null_vector(mut rows: [[f64; 6]; 5], scale: f64) -> Option<Wrench> {
    let mut columns = [0usize, 1, 2, 3, 4, 5];
    for pivot in 0..5 {
        let mut best = (pivot, pivot, 0.0f64);
        for (row, values) in rows.iter().enumerate().skip(pivot) {
            for (column, value) in values.iter().enumerate().skip(pivot) {
                if value.abs() > best.2 {
                    best = (row, column, value.abs());
                }
            }
        }
        if best.2.is_nan() || best.2 <= 1e-13 * scale {
            return None;
        }
        rows.swap(pivot, best.0);
        if best.1 != pivot {
            for row in rows.iter_mut() {
                row.swap(pivot, best.1);
            }
            columns.swap(pivot, best.1);
        }
        let lead = rows[pivot][pivot];
        for row in 0..5 {
            if row != pivot {
                let factor = rows[row][pivot] / lead;
                if factor != 0.0 {
                    for column in pivot..6 {
                        rows[row][column] -= factor * rows[pivot][column];
                    }
                }
            }
        }
    }
    let mut permuted = [0.0; 6];
    permuted[5] = 1.0;
    for pivot in 0..5 {
        permuted[pivot] = -rows[pivot][5] / rows[pivot][pivot];
    }
    let mut normal = [0.0; 6];
    for (slot, &column) in columns.iter().enumerate() {
        normal[column] = permuted[slot];
    }
    crate::quality::wrench_space::unit(&normal)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cross-polytope `conv(+-e_k)` has inradius `1 / sqrt(6)`.
    #[test]
    fn the_cross_polytope_has_its_inradius_certified() {
        let mut points = Vec::new();
        for k in 0..6 {
            for sign in [1.0, -1.0] {
                let mut point = [0.0; 6];
                point[k] = sign;
                points.push(point);
            }
        }
        let hull = InnerHull::new(&points).expect("spans R^6");
        assert_eq!(hull.facet_count(), 64);
        let radius = hull.certified_radius().expect("certified");
        // The inradius 1/sqrt(6), less the relative hair (`PULL`) each vertex is pulled
        // in by: never more than the true radius (a lower bound), and no looser.
        let inradius = 1.0 / 6f64.sqrt();
        assert!(radius <= inradius, "{radius} above the inradius {inradius}");
        assert!(
            radius >= inradius * (1.0 - 2.0 * PULL),
            "{radius} looser than the pull accounts for ({inradius})"
        );
    }

    /// A hull that does not contain the origin proves no ball.
    #[test]
    fn a_hull_beside_the_origin_certifies_nothing() {
        let mut points = Vec::new();
        for k in 0..6 {
            for sign in [1.0, -1.0] {
                let mut point = [0.0; 6];
                point[k] = sign;
                point[0] += 3.0;
                points.push(point);
            }
        }
        let hull = InnerHull::new(&points).expect("spans R^6");
        assert_eq!(hull.certified_radius(), None);
    }
}
