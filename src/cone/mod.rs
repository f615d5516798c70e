//! The law of a contact: the set a contact force must lie in, and every operation on it
//! that the checks, the certificates, the programs and the dual's Newton steps need. One
//! file per shape, behind one trait, in the manner of Clarabel's
//! `solver/core/cones`:
//!
//! - [`Coulomb`], the (possibly orthotropic) friction cone of eq. 4,
//!   `|(r_t1/mu_1, r_t2/mu_2)| <= r_n`: excess, support function, the Euclidean
//!   projection onto it and onto its polar, the projection's Jacobian;
//! - [`Pyramid`], the `sides`-sided pyramid inscribed in it (the linearised friction of
//!   the paper's LCP baseline): its edges, its faces, its support function.
//!
//! A force is given in the contact's local components, normal first, as a slice: the
//! shapes of today have 3 (`r_n, r_t1, r_t2`); a soft finger adds the torsion about the
//! normal, a frictionless contact has the normal alone, so nothing here assumes 3 but
//! the shapes that are 3-dimensional themselves.

mod coulomb;
mod pyramid;

pub use self::coulomb::{Coulomb, Projected};
pub use self::pyramid::Pyramid;
use crate::method::FrictionModel;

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

/// The friction set a request's [`FrictionModel`] gives a contact of coefficients `mu`:
/// one of the shapes, chosen once, dispatched without allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionSet {
    Cone(Coulomb),
    Pyramid(Pyramid),
}

impl FrictionSet {
    pub fn of(mu: [f64; 2], friction_model: FrictionModel) -> FrictionSet {
        match friction_model {
            FrictionModel::Cone => FrictionSet::Cone(Coulomb::new(mu)),
            FrictionModel::Pyramid(sides) => FrictionSet::Pyramid(Pyramid::new(mu, sides)),
        }
    }

    fn shape(&self) -> &dyn ContactCone {
        match self {
            FrictionSet::Cone(cone) => cone,
            FrictionSet::Pyramid(pyramid) => pyramid,
        }
    }
}

impl ContactCone for FrictionSet {
    fn dimension(&self) -> usize {
        self.shape().dimension()
    }

    fn excess(&self, r: &[f64]) -> f64 {
        self.shape().excess(r)
    }

    fn support(&self, tangential: &[f64]) -> f64 {
        self.shape().support(tangential)
    }

    fn least_energy(&self, v: &[f64]) -> f64 {
        self.shape().least_energy(v)
    }
}
