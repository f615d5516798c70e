//! The law of a contact: the set a contact force must lie in, and every operation on it
//! that the checks, the certificates, the programs and the dual's Newton steps need. One
//! file per shape, behind one trait, in the manner of Clarabel's
//! `solver/core/cones`:
//!
//! - [`Coulomb`], the (possibly orthotropic) friction cone of eq. 4,
//!   `|(r_t1/mu_1, r_t2/mu_2)| <= r_n`: excess, support function, the Euclidean
//!   projection onto it and onto its polar, the projection's Jacobian;
//! - [`Pyramid`], the `sides`-sided pyramid inscribed in it (the linearised friction of
//!   the paper's LCP baseline): its edges, its faces, its support function;
//! - [`SoftFinger`], the 4-dimensional elliptic soft-finger cone
//!   `|(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)| <= r_n`, and [`SoftPyramid`], the bipyramid
//!   inscribed in it (the soft finger under the linearised model);
//! - [`Frictionless`], the ray along the normal (`"friction": 0`);
//! - [`NormalLimit`], the cap `r_n <= F` a force-limited contact adds to its cone.
//!
//! A force is given in the contact's local components, normal first, as a slice: the
//! shapes of today have 3 (`r_n, r_t1, r_t2`); a soft finger adds the torsion about the
//! normal, a frictionless contact has the normal alone, so nothing here assumes 3 but
//! the shapes that are 3-dimensional themselves.

mod coulomb;
mod frictionless;
mod law;
mod limit;
mod pyramid;
mod root;
mod set;
mod soft;
mod soft_pyramid;

pub use self::coulomb::{Coulomb, Projected};
pub use self::frictionless::Frictionless;
pub use self::law::{ContactCone, SmoothCone};
pub use self::limit::NormalLimit;
pub use self::pyramid::Pyramid;
pub use self::set::FrictionSet;
pub use self::soft::SoftFinger;
pub use self::soft_pyramid::SoftPyramid;
