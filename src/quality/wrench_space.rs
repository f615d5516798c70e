//! The grasp wrench space of the Ferrari-Canny epsilon measures, known by its support
//! function in closed form.
//!
//! In the grasp's frame (`scale::Frame`: `c` the mean contact position, `L` the
//! farthest contact's distance from it) a contact force `f` at `p` exerts the wrench
//! `(f, (p - c) x f / L)`, and a soft contact's torsion `tau_n` about its normal `n` adds
//! `(0, tau_n n / L)`. Contact `i`'s wrenches at unit normal force are
//! `W_i = { G_i r : r in K_i, r_n <= 1 }`, `G_i` the columns of its normal, tangents and
//! torsion. Its support function in a wrench direction `u`, with `a = G_i^T u`, is
//!
//! `h_i(u) = max_{r_n in [0, 1]} r_n (a_n + |(mu_1 a_t1, mu_2 a_t2, gamma a_tau)|)
//!         = max(0, a_n + |(mu_1 a_t1, mu_2 a_t2, gamma a_tau)|)`,
//!
//! attained at `r_n = 1` and the tangential force `(mu_1^2 a_t1, mu_2^2 a_t2, gamma^2
//! a_tau) / |(mu_1 a_t1, mu_2 a_t2, gamma a_tau)|` on the cone's boundary when positive,
//! at zero force otherwise. The grasp's set is the Minkowski sum of the `W_i`
//! (`epsilon_linf`: every normal force at most 1), support `h = sum_i h_i`, or the convex
//! hull of their union (`epsilon_l1`: the normal forces summing to at most 1), support
//! `h = max_i h_i`. Torque limits and force limits play no part (the unit normal force
//! is the bound), as force closure ignores torque limits.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::cone::Coulomb;
use crate::model::Problem;
use crate::scale::Frame;

/// A wrench in the grasp's frame: force, then moment about the centre over the length.
pub type Wrench = [f64; 6];

/// How the contacts' normal forces are bounded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceBound {
    /// Each contact's normal force at most 1: the Minkowski sum (`epsilon_linf`).
    EachContact,
    /// The normal forces summing to at most 1: the hull of the union (`epsilon_l1`).
    Total,
}

/// One contact's wrench columns and friction: normal, two tangents, torsion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactWrenches {
    pub normal: Wrench,
    pub tangent: Wrench,
    pub bitangent: Wrench,
    /// The wrench of a unit torsion about the normal, `(0, n / L)`.
    pub torsion: Wrench,
    pub cone: Coulomb,
    /// The torsional friction `gamma` (a length; 0 for a point contact).
    pub gamma: f64,
}

impl ContactWrenches {
    /// The columns of a contact at `position` with frame `(normal, tangent, bitangent)`,
    /// friction `mu` and torsional friction `gamma`, in `frame`.
    pub fn new(
        frame: &Frame,
        position: &Vector3<f64>,
        axes: [Vector3<f64>; 3],
        mu: [f64; 2],
        gamma: f64,
    ) -> ContactWrenches {
        let arm = frame.arm(position);
        let column = |axis: &Vector3<f64>| {
            let moment = arm.cross(axis);
            [axis.x, axis.y, axis.z, moment.x, moment.y, moment.z]
        };
        let n = axes[0] / frame.length;
        ContactWrenches {
            normal: column(&axes[0]),
            tangent: column(&axes[1]),
            bitangent: column(&axes[2]),
            torsion: [0.0, 0.0, 0.0, n.x, n.y, n.z],
            cone: Coulomb::new(mu),
            gamma,
        }
    }

    /// `a = G_i^T u`: the components `(a_n, a_t1, a_t2, a_tau)`.
    fn components(&self, u: &Wrench) -> [f64; 4] {
        [
            dot(&self.normal, u),
            dot(&self.tangent, u),
            dot(&self.bitangent, u),
            dot(&self.torsion, u),
        ]
    }

    /// `|(mu_1 a_t1, mu_2 a_t2, gamma a_tau)|`: the cone's support at unit normal force
    /// (the closed form of `cone::ContactCone::support`, with the torsion's term).
    fn reach(&self, a: &[f64; 4]) -> f64 {
        self.cone.support_of([a[1], a[2]]).hypot(self.gamma * a[3])
    }

    /// `h_i(u)`.
    pub fn support(&self, u: &Wrench) -> f64 {
        let a = self.components(u);
        (a[0] + self.reach(&a)).max(0.0)
    }

    /// `h_i(u)` and a wrench of `W_i` attaining it (the zero wrench when `h_i(u) = 0`).
    /// The tangential force is pulled inside the cone by a few ulps, so that the wrench
    /// lies in `W_i` despite round-off.
    pub fn support_point(&self, u: &Wrench) -> (f64, Wrench) {
        let a = self.components(u);
        let reach = self.reach(&a);
        let value = a[0] + reach;
        if value.is_nan() || value <= 0.0 {
            return (0.0, [0.0; 6]);
        }
        let mut point = self.normal;
        if reach > 0.0 {
            let inside = (1.0 - 8.0 * f64::EPSILON) / reach;
            let [mu_1, mu_2] = self.cone.mu;
            let forces = [
                mu_1 * mu_1 * a[1] * inside,
                mu_2 * mu_2 * a[2] * inside,
                self.gamma * self.gamma * a[3] * inside,
            ];
            for (column, force) in [&self.tangent, &self.bitangent, &self.torsion]
                .into_iter()
                .zip(forces)
            {
                for k in 0..6 {
                    point[k] += force * column[k];
                }
            }
        }
        (value, point)
    }
}

/// The grasp wrench space: the contacts' columns and how their forces are bounded.
#[derive(Debug, Clone, PartialEq)]
pub struct WrenchSpace {
    pub contacts: Vec<ContactWrenches>,
    pub bound: ForceBound,
    /// The frame the wrenches are in.
    pub frame: Frame,
}

impl WrenchSpace {
    /// `problem`'s wrench space under `bound`, on its true friction cones; `gammas` the
    /// contacts' torsional friction (one per contact; a point contact's is 0).
    pub fn of(problem: &Problem, bound: ForceBound, gammas: &[f64]) -> WrenchSpace {
        let frame = Frame::of(problem);
        let contacts = problem
            .contacts()
            .iter()
            .enumerate()
            .map(|(index, contact)| {
                ContactWrenches::new(
                    &frame,
                    &contact.position(),
                    [contact.normal(), contact.tangent(), contact.bitangent()],
                    contact.friction().mu(),
                    gammas.get(index).copied().unwrap_or(0.0),
                )
            })
            .collect();
        WrenchSpace {
            contacts,
            bound,
            frame,
        }
    }

    /// The support function `h(u)` (`u` need not be a unit vector: `h` is positively
    /// homogeneous).
    pub fn support(&self, u: &Wrench) -> f64 {
        let values = self.contacts.iter().map(|contact| contact.support(u));
        match self.bound {
            ForceBound::EachContact => values.sum(),
            ForceBound::Total => values.fold(0.0, f64::max),
        }
    }

    /// `h(u)` and a wrench of the space attaining it: a subgradient of `h` at `u`, so
    /// that `h(v) >= point . v` for every `v`.
    pub fn support_point(&self, u: &Wrench) -> (f64, Wrench) {
        match self.bound {
            ForceBound::EachContact => {
                let mut total = 0.0;
                let mut sum = [0.0; 6];
                for contact in &self.contacts {
                    let (value, point) = contact.support_point(u);
                    total += value;
                    for k in 0..6 {
                        sum[k] += point[k];
                    }
                }
                (total, sum)
            }
            ForceBound::Total => {
                let mut best = (0.0, [0.0; 6]);
                for contact in &self.contacts {
                    let (value, point) = contact.support_point(u);
                    if value > best.0 {
                        best = (value, point);
                    }
                }
                best
            }
        }
    }
}

pub(crate) fn dot(a: &Wrench, b: &Wrench) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `u / |u|`, or `None` for a zero or non-finite `u`.
pub(crate) fn unit(u: &Wrench) -> Option<Wrench> {
    let length = crate::numeric::stable_norm(u.iter().copied());
    (length.is_normal() && length.is_finite()).then(|| u.map(|value| value / length))
}
