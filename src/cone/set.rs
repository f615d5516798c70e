//! The set of one contact under a request's friction model: the shapes behind one
//! enum, chosen once per contact and dispatched without allocation.

use super::coulomb::Coulomb;
use super::frictionless::Frictionless;
use super::law::ContactCone;
use super::pyramid::Pyramid;
use super::soft::SoftFinger;
use super::soft_pyramid::SoftPyramid;
use crate::method::FrictionModel;

/// The friction set a request's [`FrictionModel`] gives a contact of coefficients `mu`:
/// one of the shapes, chosen once, dispatched without allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionSet {
    Cone(Coulomb),
    Pyramid(Pyramid),
    Soft(SoftFinger),
    SoftPyramid(SoftPyramid),
    Frictionless(Frictionless),
}

impl FrictionSet {
    pub fn of(mu: [f64; 2], friction_model: FrictionModel) -> FrictionSet {
        match friction_model {
            FrictionModel::Cone => FrictionSet::Cone(Coulomb::new(mu)),
            FrictionModel::Pyramid(sides) => FrictionSet::Pyramid(Pyramid::new(mu, sides)),
        }
    }

    /// The set of a contact of coefficients `mu` (`[0, 0]`: frictionless) and torsional
    /// coefficient `torsion` (0: a point contact; else in the unit of the stored
    /// torsion, see [`SoftFinger`]) under `friction_model`. A point contact with
    /// friction gets exactly the set of [`FrictionSet::of`].
    pub fn of_contact(mu: [f64; 2], torsion: f64, friction_model: FrictionModel) -> FrictionSet {
        if mu[0] == 0.0 {
            return FrictionSet::Frictionless(Frictionless);
        }
        if torsion > 0.0 {
            return match friction_model {
                FrictionModel::Cone => FrictionSet::Soft(SoftFinger::new(mu, torsion)),
                FrictionModel::Pyramid(sides) => {
                    FrictionSet::SoftPyramid(SoftPyramid::new(mu, torsion, sides))
                }
            };
        }
        FrictionSet::of(mu, friction_model)
    }

    fn shape(&self) -> &dyn ContactCone {
        match self {
            FrictionSet::Cone(cone) => cone,
            FrictionSet::Pyramid(pyramid) => pyramid,
            FrictionSet::Soft(soft) => soft,
            FrictionSet::SoftPyramid(soft) => soft,
            FrictionSet::Frictionless(ray) => ray,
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
