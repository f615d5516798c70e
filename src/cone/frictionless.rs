//! The frictionless contact (`"friction": 0`, a palm, a slippery surface): the finger
//! pushes along its normal and nothing else, the ray `{r_n >= 0, r_t = 0}`.

use super::law::{ContactCone, SmoothCone};

/// The ray along the contact normal, in local components `(r_n, r_t1, r_t2)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Frictionless;

impl ContactCone for Frictionless {
    fn dimension(&self) -> usize {
        3
    }

    /// The size of the tangential force itself (no friction holds any of it), or the
    /// pull `-r_n` of a negative normal force, whichever is larger.
    fn excess(&self, r: &[f64]) -> f64 {
        crate::numeric::stable_norm([r[1], r[2]])
            .max(-r[0])
            .max(0.0)
    }

    /// The cross-section at unit normal force is the single point `r_t = 0`.
    fn support(&self, _tangential: &[f64]) -> f64 {
        0.0
    }

    /// `min_{r_n >= 0} 1/2 r_n^2 - v_n r_n = -1/2 max(v_n, 0)^2`, exact in floating point
    /// but for the square's rounding (which a bound's allowance covers).
    fn least_energy(&self, v: &[f64]) -> f64 {
        -0.5 * v[0].max(0.0).powi(2)
    }
}

impl SmoothCone for Frictionless {
    fn project(&self, p: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        out[0] = p[0].max(0.0);
    }

    fn projection_jacobian(&self, p: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        if p[0] > 0.0 {
            out[0] = 1.0;
        }
    }
}
