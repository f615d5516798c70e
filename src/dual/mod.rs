//! The dual encoding (`"encoding": "dual"`): a string is the Lagrange multipliers
//! `y = (lambda, nu)` of the 6 equilibrium rows and the K rows of joint-torque and
//! normal-force limits, whatever the number of contacts. The problem is convex, so its
//! dual function
//!
//! `d(y) = lambda . w - sum_k sigma_k(nu_k) + sum_i min_{r_i in K_i} (1/2 |r_i|^2 - p_i . r_i)`,
//! with `p = G^T lambda - A^T nu` and `sigma_k(nu) = nu u_k if nu > 0 else nu l_k` (the
//! support function of the torque box `[l_k, u_k]`),
//!
//! is concave, and its maximum equals the primal minimum of `1/2 |r|^2` (strong duality:
//! the cones and the box are closed convex sets, and a feasible grasp is assumed). The
//! inner minimum is the Euclidean projection `r_i = Pi_K(p_i)` with value
//! `-1/2 |Pi_K(p_i)|^2`, each contact's by its own law ([`DualLaw`], the cone module's
//! projections): the (orthotropic) friction cone of a point contact, the 4-dimensional
//! soft-finger cone, whose fourth component is the torsion over the frame's length (so
//! that `|r_i|^2` is the objective `total`'s `r_n^2 + |r_t|^2 + (tau_n / L)^2`), or the
//! ray `r_n >= 0` of a frictionless contact. A force limit `r_n <= F` is a row like a
//! joint's (`0 <= r_n <= F`, see `law`). The forces are stacked contact by contact,
//! each with its law's components (3, 4 or 1); a grasp of point contacts has the layout
//! of 3 a contact, and its evaluations the arithmetic of before soft fingers, bit for
//! bit. The energy of a string is `-d(y)`: smooth (C^1 with Lipschitz gradient) in only
//! 6 + K numbers, which an ES with a learned covariance minimises much faster than the
//! null-space coordinates whose energy has kinks along every active cone.
//!
//! The forces `r(y)` lie in the cones by construction but balance the load only at the
//! dual optimum (`G r(y) - w` is minus the gradient of `d` in `lambda`). The EP (see
//! `strategy::dual`) moves them onto the balanced set by the null-space correction
//! `r - G^+ (G r - w)` and pulls the result inside along a ray from a strictly feasible
//! anchor, which it finds first by shrinking every cone and torque box by a margin
//! ([`DualEvaluator::set_margin`]): `min over r in K + eps e_n` shifts the projection, and
//! the solution of the shrunk problem, once corrected, is strictly inside the true one.
//!
//! The files: `evaluator` is the dual function ([`DualEvaluator`]), `law` a contact's
//! cone ([`DualLaw`]), `newton` the damped Newton steps on the dual, `newton_work` the
//! scratch those steps keep in the evaluator (none imports one that imports it).

mod evaluator;
mod law;
mod newton;
mod newton_work;

pub(crate) use self::evaluator::torques_of;
pub use self::evaluator::{DualEvaluator, DualParts};
pub use self::law::{DualLaw, MAX_COMPONENTS};
