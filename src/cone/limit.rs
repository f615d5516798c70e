//! The normal force limit of a finger, `r_n <= F` (`max_normal_force`): a bound that caps
//! a contact's cone. The capped set is bounded, so along any direction it supplies at
//! most `F` times what its cross-section at unit normal force supplies.

/// The cap `r_n <= max` on a contact's normal force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalLimit {
    pub max: f64,
}

impl NormalLimit {
    /// How far `r_n` lies above the cap, in force units; 0 below it.
    pub fn excess(&self, normal: f64) -> f64 {
        (normal - self.max).max(0.0)
    }

    /// `sup { v . r : r in K, r_n <= F } = F max(0, v_n + h(v_t))`, `h` the support of
    /// the cone's cross-section at unit normal force (`super::ContactCone::support`): the
    /// most a capped contact supplies along `v`, raised a hair for its own rounding.
    pub fn support(&self, normal: f64, cross_section_support: f64) -> f64 {
        self.max * (normal + cross_section_support).max(0.0) * (1.0 + 4.0 * f64::EPSILON)
    }
}
