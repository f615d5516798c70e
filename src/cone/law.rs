//! The operations every contact law answers ([`ContactCone`]), and those of the laws
//! smooth enough for the dual's Newton steps ([`SmoothCone`]): one trait the checks,
//! certificates and programs use whatever the shape.

/// A contact's set of admissible local forces `K`: a closed convex cone around the
/// contact normal (`r_n >= 0` on all of it).
pub trait ContactCone {
    /// How many local components a force under this law has (normal first).
    fn dimension(&self) -> usize;

    /// How far the local force `r` lies outside the set, in force units; 0 inside.
    fn excess(&self, r: &[f64]) -> f64;

    /// The support function `h(v_t) = max { v_t . r_t : r in K, r_n = 1 }` of the set's
    /// cross-section at unit normal force, at the tangential part `v_t` of a dual
    /// vector (`v` without its normal component). `v . r <= 0` on all of `K` exactly
    /// when `v_n + h(v_t) <= 0`: `v` is in the polar cone.
    fn support(&self, tangential: &[f64]) -> f64;

    /// `min_{r in K} 1/2 |r|^2 - v . r` (that is `-1/2 |Pi_K(v)|^2`), computed so that
    /// round-off can only make it smaller: a lower bound a certificate may rest on.
    fn least_energy(&self, v: &[f64]) -> f64;
}

/// A cone whose Euclidean projection is smooth almost everywhere, so that the dual's
/// Newton steps can run on it: the projection, its polar's, and the projection's
/// Jacobian.
pub trait SmoothCone: ContactCone {
    /// The Euclidean projection `Pi_K(p)` of `p` onto the cone, written into `out`.
    fn project(&self, p: &[f64], out: &mut [f64]);

    /// The projection onto the polar cone `K° = {v : v . r <= 0 on K}`: by Moreau's
    /// decomposition `p - Pi_K(p)`.
    fn project_polar(&self, p: &[f64], out: &mut [f64]) {
        self.project(p, out);
        for (value, p) in out.iter_mut().zip(p) {
            *value = p - *value;
        }
    }

    /// The Jacobian `dPi_K/dp` at `p`, row-major into `out` (`dimension()^2` entries);
    /// at a kink, one of the one-sided limits.
    fn projection_jacobian(&self, p: &[f64], out: &mut [f64]);
}
