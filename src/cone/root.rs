//! The safeguarded Newton step on a projection's multiplier, shared by the cones whose
//! projection is a 1-D root `psi(s) = 0` of a decreasing function (the orthotropic
//! Coulomb cone, the soft-finger cone).

/// One step of the root search both boundary projections make on the decreasing
/// psi(s): the bracket [low, high] narrowed by the sign of psi(s) = `value`, then
/// Newton's step from s where it falls inside the bracket (psi decreasing there), else
/// the bracket's midpoint.
#[inline]
pub(super) fn bracketed_newton(
    s: f64,
    value: f64,
    slope: f64,
    low: &mut f64,
    high: &mut f64,
) -> f64 {
    if value > 0.0 {
        *low = s;
    } else {
        *high = s;
    }
    let newton = s - value / slope;
    if slope < 0.0 && newton > *low && newton < *high {
        newton
    } else {
        0.5 * (*low + *high)
    }
}
