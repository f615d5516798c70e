//! A contact's law as the dual sees it: the cone whose Euclidean projection turns the
//! contact's share `p_i` of the multipliers into its force, with where the projection
//! lies (the Newton steps' hint and the Jacobian's case) and the projection's Jacobian.
//! Every projection and Jacobian is the cone module's ([`crate::cone`]); this file only
//! chooses the shape and pads its components to [`MAX_COMPONENTS`].
//!
//! A force limit `r_n <= F` is not part of the law here: the dual takes it as a row on
//! the normal force, `0 <= r_n <= F`, beside the joint-torque rows, with a multiplier of
//! its own (its support function `nu F` for `nu > 0`): the Lagrangian relaxation of the
//! cap, which is exact for the convex problem (strong duality), so the projection stays
//! the cone's alone and the capped, bounded set is never projected onto.

use crate::cone::{Coulomb, Frictionless, Projected, SmoothCone, SoftFinger};

/// The most local components a contact's force has: a soft finger's
/// `(r_n, r_t1, r_t2, t)`.
pub const MAX_COMPONENTS: usize = 4;

/// A contact's cone, in the local components the dual's grasp matrix has for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DualLaw {
    /// A point contact with (orthotropic) friction, `(r_n, r_t1, r_t2)`.
    Point(Coulomb),
    /// A soft finger, `(r_n, r_t1, r_t2, t)`, its torsion `t` in the unit its cone's
    /// torsional coefficient is written for (see [`SoftFinger`]).
    Soft(SoftFinger),
    /// A frictionless contact, `(r_n)` alone.
    Frictionless,
}

impl DualLaw {
    /// The law of a contact of coefficients `mu` (`[0, 0]`: frictionless) and torsional
    /// coefficient `torsion` in the unit of the stored torsion (0: a point contact), as
    /// [`crate::cone::FrictionSet::of_contact`] chooses under the friction cone.
    pub fn of(mu: [f64; 2], torsion: f64) -> DualLaw {
        if mu[0] == 0.0 {
            DualLaw::Frictionless
        } else if torsion > 0.0 {
            DualLaw::Soft(SoftFinger::new(mu, torsion))
        } else {
            DualLaw::Point(Coulomb::new(mu))
        }
    }

    /// How many local components the contact's force has: 3, 4 or 1.
    pub fn dimension(&self) -> usize {
        match self {
            DualLaw::Point(_) => 3,
            DualLaw::Soft(_) => 4,
            DualLaw::Frictionless => 1,
        }
    }

    /// The semi-axes of the cone's cross-section at unit normal force: `(mu_1, mu_2)`,
    /// with the torsional coefficient for a soft finger; none for a frictionless contact.
    pub(super) fn axes(&self) -> &[f64] {
        match self {
            DualLaw::Point(cone) => &cone.mu,
            DualLaw::Soft(cone) => &cone.a,
            DualLaw::Frictionless => &[],
        }
    }

    /// The projection of `q` (its first [`DualLaw::dimension`] entries; the rest 0) and
    /// where it lies: inside, at the apex, or on the boundary (a circular cone's with
    /// `|q_t|`, an elliptic one's, a soft finger's included, with the boundary's KKT
    /// multiplier). `hint` is the contact's previous side, where an orthotropic point
    /// contact's 1-D iteration starts.
    #[inline]
    pub(super) fn project(
        &self,
        q: &[f64; MAX_COMPONENTS],
        hint: Projected,
    ) -> ([f64; MAX_COMPONENTS], Projected) {
        match self {
            DualLaw::Point(cone) => {
                let (r, side) = cone.projection_near([q[0], q[1], q[2]], hint);
                ([r[0], r[1], r[2], 0.0], side)
            }
            DualLaw::Soft(cone) => {
                let hint = match hint {
                    Projected::Ellipse(s) => s,
                    _ => f64::NAN,
                };
                let (r, s) = cone.projection_near(*q, hint);
                let side = if s == 0.0 {
                    Projected::Inside
                } else if s.is_nan() {
                    Projected::Apex
                } else {
                    Projected::Ellipse(s)
                };
                (r, side)
            }
            DualLaw::Frictionless => {
                let mut r = [0.0; MAX_COMPONENTS];
                Frictionless.project(&q[..1], &mut r[..1]);
                let side = if q[0] > 0.0 {
                    Projected::Inside
                } else {
                    Projected::Apex
                };
                (r, side)
            }
        }
    }

    /// The projection's Jacobian at `q`, whose projection ([`DualLaw::project`]) is
    /// `projected`, lying where `side` says: its leading `dimension()` square, the rest 0.
    #[inline]
    pub(super) fn jacobian(
        &self,
        q: &[f64; MAX_COMPONENTS],
        projected: &[f64; MAX_COMPONENTS],
        side: Projected,
    ) -> [[f64; MAX_COMPONENTS]; MAX_COMPONENTS] {
        let mut jacobian = [[0.0; MAX_COMPONENTS]; MAX_COMPONENTS];
        match self {
            DualLaw::Point(cone) => {
                let block = cone.jacobian_at(
                    [q[0], q[1], q[2]],
                    [projected[0], projected[1], projected[2]],
                    side,
                );
                for (row, values) in jacobian.iter_mut().zip(block) {
                    row[..3].copy_from_slice(&values);
                }
            }
            DualLaw::Soft(cone) => match side {
                Projected::Inside => {
                    for (k, row) in jacobian.iter_mut().enumerate() {
                        row[k] = 1.0;
                    }
                }
                Projected::Apex => {}
                Projected::Circle(s) | Projected::Ellipse(s) => {
                    jacobian = cone.jacobian_with(*q, s);
                }
            },
            DualLaw::Frictionless => {
                let mut entry = [0.0];
                Frictionless.projection_jacobian(&q[..1], &mut entry);
                jacobian[0][0] = entry[0];
            }
        }
        jacobian
    }
}
