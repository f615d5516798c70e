//! Checks an answer's claims independently of the solver that made them: a lower bound on
//! the optimum from any dual point (weak duality), and a proof of infeasibility from any
//! wrench direction (Farkas), both computed here from the problem alone.
//!
//! Everything is computed in the grasp's own frame ([`crate::scale::Frame`]): moments about the mean
//! contact position, lengths over the grasp's size, forces over the load's force scale.
//! A problem and its translation, rotation or change of units have the same frame-scaled
//! data (to round-off), so the verdicts do not depend on where the object frame's origin
//! is; about the origin, a grasp far from it has moment rows dominated by the offset and
//! its true moments drown in their round-off.
//!
//! The multipliers come from whoever proposes them (the conic solver's dual); nothing
//! here trusts them. For multipliers `y` of the six scaled equilibrium rows and `nu` of
//! the unit torque rows (`grasp::unit_torque_rows`; positive presses the upper limit,
//! negative the lower), every contact sees `v_i = G_i^T y - A_i^T nu`, and
//!
//! `d(y, nu) = y . w - sum_k sigma_k(nu_k) + sum_i min_{r_i in K_i} (phi(r_i) - v_i . r_i)`
//!
//! is at most `phi(r)` for every feasible grasp `r` (`sigma_k` the support function of
//! the torque interval, `phi` the objective `1/2 |r|^2` or `1/2 |r_n|^2`): a lower bound,
//! whatever `y` and `nu` are.
//!
//! The contact laws beyond the point contact: a soft finger's local force has a fourth
//! component, its torsion over the frame's length `t = tau_n / L` (so that `|r|^2` is
//! the objective `total`'s `r_n^2 + |r_t|^2 + (tau_n/L)^2`), with `v_i`'s fourth
//! component `n_i . y_M` and the cone's torsional coefficient `gamma / L`; a
//! frictionless contact's set is the ray along its normal; a force limit `r_n <= F_i`
//! enters the bound through its multiplier `lambda_i >= 0` as
//! `- lambda_i F_i + min_{r in K_i} (phi(r) - (v_i - lambda_i e_n) . r)` (Lagrangian
//! relaxation of the cap: a bound for every `lambda_i >= 0`). Each inner minimum is computed so that round-off can only
//! lower it ([`inner_minimum`]), and the sum loses a round-off allowance, so the bound
//! stays a bound in floating point too.

use nalgebra::{DMatrix, Vector3};

use crate::cone::{ContactCone, FrictionSet, NormalLimit};
use crate::grasp::{TorqueRow, contact_frame, unit_torque_rows};
use crate::method::{ContactLaw, FrictionModel, Objective};
use crate::model::Problem;
use crate::numeric::stable_norm;
use crate::scale::Frame;

/// Proposed multipliers, in a [`Frame`]'s units: `wrench` for the six equilibrium rows
/// (force rows, then moment rows about the centre over the length), `torque` one per
/// unit torque row in `grasp::unit_torque_rows` order.
#[derive(Debug, Clone, PartialEq)]
pub struct Multipliers {
    pub wrench: [f64; 6],
    pub torque: Vec<f64>,
    /// One per force-limited contact (in contact order), `lambda_i >= 0` of its cap
    /// `r_n <= F_i` (negative ones count as 0; missing ones as 0). Empty for a grasp
    /// without limits.
    pub limit: Vec<f64>,
}

/// A problem's data in its frame's units, ready for evaluating dual points.
#[derive(Debug, Clone)]
pub struct Scaled {
    pub frame: Frame,
    wrench: [f64; 6],
    contacts: Vec<ScaledContact>,
    /// Unit torque rows with bounds over the force unit.
    torque_rows: Vec<TorqueRow>,
}

#[derive(Debug, Clone)]
struct ScaledContact {
    /// Columns: normal, tangent, bitangent.
    axes: [Vector3<f64>; 3],
    arm: Vector3<f64>,
    mu: [f64; 2],
    /// The torsional coefficient `gamma / L` of a soft finger in the frame's units; 0
    /// for a point contact.
    torsion: f64,
    /// The cap `F_i` on the normal force over the force unit, if any.
    limit: Option<f64>,
}

impl ScaledContact {
    fn set(&self, friction_model: FrictionModel) -> FrictionSet {
        FrictionSet::of_contact(self.mu, self.torsion, friction_model)
    }
}

impl Scaled {
    pub fn of(problem: &Problem) -> Scaled {
        Scaled::in_frame(problem, Frame::of(problem))
    }

    /// The problem's data in `frame`'s units (a frame of the problem's own, its force
    /// unit perhaps another: the exact solver's refined frame).
    pub(crate) fn in_frame(problem: &Problem, frame: Frame) -> Scaled {
        let contacts = problem
            .contacts()
            .iter()
            .map(|contact| {
                let rotation = contact_frame(contact);
                ScaledContact {
                    axes: [0, 1, 2].map(|column| rotation.column(column).into_owned()),
                    arm: frame.arm(&contact.position()),
                    mu: contact.friction().mu(),
                    torsion: contact.torsional_friction() / frame.length,
                    limit: contact.max_normal_force().map(|max| max / frame.force),
                }
            })
            .collect();
        let torque_rows = unit_torque_rows(problem)
            .into_iter()
            .map(|row| TorqueRow {
                lower: row.lower / frame.force,
                upper: row.upper / frame.force,
                ..row
            })
            .collect();
        Scaled {
            frame,
            wrench: frame.scaled_wrench(problem.load()),
            contacts,
            torque_rows,
        }
    }

    /// The same grasp under `load`, in the same frame: only the scaled wrench changes.
    pub(crate) fn set_load(&mut self, load: &crate::model::Load) {
        self.wrench = self.frame.scaled_wrench(load);
    }

    pub fn torque_row_count(&self) -> usize {
        self.torque_rows.len()
    }

    /// How many contacts have a force limit (one multiplier each).
    pub fn limit_count(&self) -> usize {
        self.contacts
            .iter()
            .filter(|contact| contact.limit.is_some())
            .count()
    }

    /// The scaled grasp matrix `G` (6 x 3n, each contact's local components: normal,
    /// tangent, bitangent), so that `v_i = G_i^T y - A_i^T nu`.
    pub(crate) fn grasp_matrix(&self) -> DMatrix<f64> {
        let mut grasp = DMatrix::zeros(6, 3 * self.contacts.len());
        for (index, contact) in self.contacts.iter().enumerate() {
            for (component, axis) in contact.axes.iter().enumerate() {
                let moment = contact.arm.cross(axis);
                for row in 0..3 {
                    grasp[(row, 3 * index + component)] = axis[row];
                    grasp[(row + 3, 3 * index + component)] = moment[row];
                }
            }
        }
        grasp
    }

    /// The unit torque rows, their bounds over the force unit.
    pub(crate) fn torque_rows(&self) -> &[TorqueRow] {
        &self.torque_rows
    }

    /// The balancing wrench, scaled.
    pub(crate) fn wrench(&self) -> [f64; 6] {
        self.wrench
    }

    /// Each contact's `(1 / mu_1, 1 / mu_2)`.
    pub(crate) fn inverse_mu(&self) -> Vec<[f64; 2]> {
        self.contacts
            .iter()
            .map(|contact| [1.0 / contact.mu[0], 1.0 / contact.mu[1]])
            .collect()
    }

    /// `v_i = G_i^T y - A_i^T nu` for every contact, in local components; the fourth,
    /// a soft finger's torsion's, `n_i . y_M` (0 for other contacts).
    fn contact_multipliers(&self, multipliers: &Multipliers) -> Vec<[f64; 4]> {
        let y = &multipliers.wrench;
        let force = Vector3::new(y[0], y[1], y[2]);
        let moment = Vector3::new(y[3], y[4], y[5]);
        let mut v: Vec<[f64; 4]> = self
            .contacts
            .iter()
            .map(|contact| {
                // y_F . f + y_M . (a x f) = f . (y_F + y_M x a)
                let pull = force + moment.cross(&contact.arm);
                let [n, t1, t2] = contact.axes.map(|axis| axis.dot(&pull));
                let twist = if contact.torsion > 0.0 {
                    contact.axes[0].dot(&moment)
                } else {
                    0.0
                };
                [n, t1, t2, twist]
            })
            .collect();
        for (row, &nu) in self.torque_rows.iter().zip(&multipliers.torque) {
            for component in 0..3 {
                v[row.contact][component] -= nu * row.row[component];
            }
        }
        v
    }

    /// `y . w - sum_k sigma_k(nu_k)`, and the sum of its terms' magnitudes (for the
    /// round-off allowance).
    fn linear_part(&self, multipliers: &Multipliers) -> (f64, f64) {
        let mut value = 0.0;
        let mut magnitude = 0.0;
        for (y, w) in multipliers.wrench.iter().zip(&self.wrench) {
            value += y * w;
            magnitude += (y * w).abs();
        }
        for (row, &nu) in self.torque_rows.iter().zip(&multipliers.torque) {
            let support = if nu > 0.0 {
                nu * row.upper
            } else {
                nu * row.lower
            };
            value -= support;
            magnitude += support.abs();
        }
        (value, magnitude)
    }
}

/// A certified lower bound on the optimum, in the client's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerBound {
    /// On the objective's value (`1/2 |r|^2` or `1/2 |r_n|^2`).
    pub value: f64,
    /// On the objective's norm (`|r|` or `|r_n|`): `sqrt(2 value)`, 0 when the value is
    /// not positive.
    pub norm: f64,
}

/// The lower bound the dual point `multipliers` proves: no grasp satisfying the
/// equilibrium, the friction model and the torque limits has a smaller objective. The
/// torque multipliers must number `scaled.torque_row_count()`; missing ones count as 0.
pub fn lower_bound(
    scaled: &Scaled,
    objective: Objective,
    friction_model: FrictionModel,
    multipliers: &Multipliers,
) -> LowerBound {
    let (linear, mut magnitude) = scaled.linear_part(multipliers);
    let mut value = linear;
    let mut limits = multipliers.limit.iter();
    for (contact, mut v) in scaled
        .contacts
        .iter()
        .zip(scaled.contact_multipliers(multipliers))
    {
        if let Some(cap) = contact.limit {
            let lambda = limits.next().copied().unwrap_or(0.0).max(0.0);
            if lambda > 0.0 && lambda.is_finite() {
                value -= lambda * cap;
                magnitude += (lambda * cap).abs();
                magnitude += lambda.abs();
                v[0] -= lambda;
            }
        }
        let inner = inner_minimum_of(&contact.set(friction_model), &v, objective);
        value += inner;
        magnitude += inner.abs();
    }
    // Each term is within a few ulps of its exact value; the sum of n terms within n
    // ulps of the magnitudes more.
    let terms = (6 + scaled.contacts.len() + scaled.torque_rows.len()) as f64;
    let value = value - (16.0 + terms) * f64::EPSILON * magnitude;
    let force = scaled.frame.force;
    if !value.is_finite() || value <= 0.0 {
        return LowerBound {
            value: 0.0,
            norm: 0.0,
        };
    }
    LowerBound {
        value: value * force * force,
        norm: (2.0 * value).sqrt() * force,
    }
}

/// What `feasible` lets a grasp's residuals be, in the client's units: the unbalanced
/// wrench's norm (`wrench`), each contact's friction excess (`force`), and each unit
/// torque row's excess (`torque_rows`, in `grasp::unit_torque_rows` order: the
/// tolerance on `J^T f` over the row's length).
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    pub wrench: f64,
    pub force: f64,
    pub torque_rows: Vec<f64>,
}

impl Tolerance {
    /// [`crate::check::FEASIBILITY_TOLERANCE`] of `problem`'s scales.
    pub fn of(problem: &Problem) -> Tolerance {
        let scales = crate::check::Scales::of(problem);
        let tolerance = crate::check::FEASIBILITY_TOLERANCE;
        let mut torque_rows = Vec::new();
        for contact in problem.contacts() {
            if let Some(joints) = contact.joints() {
                for column in joints.jacobian().column_iter() {
                    // As `unit_torque_rows` scales them: a zero column's row stays as it is.
                    let length = stable_norm(column.iter().take(3).copied());
                    let length = if length > 0.0 { length } else { 1.0 };
                    torque_rows.push(tolerance * scales.torque / length);
                }
            }
        }
        Tolerance {
            wrench: tolerance * scales.wrench,
            force: tolerance * scales.force,
            torque_rows,
        }
    }
}

/// The norm bound of [`lower_bound`] (`exact`, from the same `multipliers`) loosened so
/// that it holds for every grasp within `tolerance` of the constraints, not only for
/// those exactly on them: every answer called `feasible` is such a grasp, so its norm is
/// never below this bound, and the certified intervals `[lower_bound, norm]` of any two
/// answers to one problem overlap (a cold solve and a family's warm one, say). The
/// exact bound alone can sit above such an answer's norm (1.4e-10 relative, measured:
/// forces a residual of 1e-10 off the equilibrium are cheaper by that much).
///
/// For `r` with `G r = w + e`, `|e| <= eps_w`, each `r_i + eps_f n_i` inside its cone
/// (a friction excess of at most `eps_f`) and each torque row within `eps_k` of its
/// limits, weak duality loses at most `eps_w |y| + sum_k eps_k |nu_k| + eps_f (sum_i
/// |v_i,n| + sqrt(m) N) + m eps_f^2 / 2`, where `N = sqrt(2 d)` bounds `|r|` (or `|r_n|`)
/// of any such `r` the bound `d` does not already exceed. The cone model only: a
/// pyramid's bound is over the pyramid, which the checks do not judge, and is returned
/// as it is.
pub fn tolerant_lower_bound(
    scaled: &Scaled,
    friction_model: FrictionModel,
    multipliers: &Multipliers,
    exact: LowerBound,
    tolerance: &Tolerance,
) -> f64 {
    if friction_model != FrictionModel::Cone || exact.value <= 0.0 {
        return exact.norm;
    }
    let contact_multipliers = scaled.contact_multipliers(multipliers);
    let unit = scaled.frame.force;
    let value = exact.value / (unit * unit);
    let reach = (2.0 * value).sqrt();
    let (eps_w, eps_f) = (tolerance.wrench / unit, tolerance.force / unit);
    let contacts = scaled.contacts.len() as f64;
    // A frictionless contact within tolerance holds a tangential force of up to eps_f,
    // which `v_t` pulls on; a capped one a normal force eps_f over its cap, which its
    // multiplier prices.
    let normal_pull: f64 = contact_multipliers
        .iter()
        .zip(&scaled.contacts)
        .map(|(v, contact)| {
            let slip = if contact.mu[0] == 0.0 {
                stable_norm([v[1], v[2]])
            } else {
                0.0
            };
            v[0].abs() + slip
        })
        .sum::<f64>()
        + multipliers
            .limit
            .iter()
            .map(|lambda| lambda.max(0.0))
            .sum::<f64>();
    let torque: f64 = multipliers
        .torque
        .iter()
        .zip(&tolerance.torque_rows)
        .map(|(nu, eps)| nu.abs() * eps / unit)
        .sum();
    let slack = eps_w * stable_norm(multipliers.wrench)
        + torque
        + eps_f * (normal_pull + contacts.sqrt() * reach)
        + 0.5 * contacts * eps_f * eps_f;
    // 1% more for the round-off of the slack itself and of the tolerances' lengths.
    let value = value - 1.01 * slack;
    if !value.is_finite() || value <= 0.0 {
        return 0.0;
    }
    (2.0 * value).sqrt() * unit
}

/// A checked proof that no grasp holds the load, in the client's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Infeasibility {
    /// No grasp inside the friction model and the torque limits whose contact forces are
    /// each at most this large balances the load (infinite: none at all).
    pub force_bound: f64,
    /// Every such grasp with forces at most half `force_bound` leaves an unbalanced
    /// wrench (in the frame's scaled norm: moments over the length) of at least this.
    pub residual_bound: f64,
    /// The certificate's wrench direction in the client's terms, a unit 6-vector: force,
    /// then moment about `about` divided by the frame's length.
    pub direction: [f64; 6],
    /// The point moments are taken about: the frame's centre.
    pub about: [f64; 3],
    /// The length moments are divided by.
    pub length: f64,
}

/// Checks the Farkas certificate `multipliers`: a wrench direction `y` (with torque
/// multipliers `nu`) such that `y . w` exceeds what any admissible grasp can produce
/// along `y`. Returns `None` when it proves nothing.
///
/// For admissible `r` with every `|r_i| <= B`: `y . G r = sum v_i . r_i + nu . A r <=
/// B sum_i s_i + sum_k sigma_k(nu_k)`, where `s_i = sup { v_i . r : r in K_i, |r| <= 1 }
/// = |Pi_K_i(v_i)|`, bounded above here as round-off can only raise it. So `y . (w - G r)
/// >= m - B sum s_i` with `m = y . w - sum sigma_k(nu_k)`, positive for a proof: no such
/// grasp balances the load while `B < m / sum s_i`. An exact certificate has every `v_i`
/// in its polar cone (`s_i = 0`) and proves infeasibility for all forces.
///
/// Force limits bound the admissible set, and a certificate need not keep the capped
/// contacts' `v_i` in their polar cones: a contact with `r_n <= F_i` supplies at most
/// `sup { v_i . r : r in K_i, r_n <= F_i } = F_i max(0, v_n + h_i(v_t))` along `y`
/// (`h_i` the support function of its cross-section at unit normal force: the ellipse's
/// `|(mu_1 v_1, mu_2 v_2)|`, a soft finger's ellipsoid's `|(mu_1 v_1, mu_2 v_2, gamma/L
/// v_tau)|`, 0 for a frictionless contact). So `y` proves infeasibility when
///
/// `y . w - sum_k sigma_k(nu_k) - sum_{i capped} F_i max(0, v_n + h_i(v_t)) > 0`
///
/// with the uncapped contacts' `v_i` in their polar cones (`v_n + h_i(v_t) <= 0`), and
/// for forces up to `B = m / sum_{i uncapped} |Pi_K_i(v_i)|` otherwise, `m` that
/// margin: the demand along `y` exceeds what every admissible grasp can supply.
pub fn infeasibility(
    scaled: &Scaled,
    friction_model: FrictionModel,
    multipliers: &Multipliers,
) -> Option<Infeasibility> {
    infeasibility_under(scaled, ContactLaw::Friction(friction_model), multipliers)
}

/// As [`infeasibility`], for contact forces in `law`'s set: the friction model's, or a
/// friction-margin search's limits. For unlimited friction (the half-space `r_n >= 0`)
/// `s_i = |(max(v_n, 0), v_t)|`; without friction (the ray along the normal)
/// `s_i = max(v_n, 0)`. A proof under unlimited friction holds for every friction
/// coefficient: the half-space holds every cone.
pub fn infeasibility_under(
    scaled: &Scaled,
    law: ContactLaw,
    multipliers: &Multipliers,
) -> Option<Infeasibility> {
    let (linear, mut magnitude) = scaled.linear_part(multipliers);
    // (The capped contacts' supplies are terms of the margin too.)
    let terms = (6 + scaled.torque_rows.len() + scaled.limit_count()) as f64;
    let contact_multipliers = scaled.contact_multipliers(multipliers);
    // A capped contact supplies at most `F_i max(0, v_n + h(v_t))` along `y` (its set
    // is bounded): subtracted from the margin, it needs no polar condition. Under
    // unlimited friction the capped set is unbounded tangentially, and the contact is
    // judged as an uncapped one (a superset: what is proved for it holds).
    let mut supplied = 0.0;
    for (contact, v) in scaled.contacts.iter().zip(&contact_multipliers) {
        if let (Some(max), Some(support)) = (contact.limit, capped_support(contact, v, law)) {
            let most = NormalLimit { max }.support(v[0], support);
            supplied += most;
            magnitude += most;
        }
    }
    let margin = linear - supplied - (16.0 + terms) * f64::EPSILON * magnitude;
    if !margin.is_finite() || margin <= 0.0 {
        return None;
    }
    let leak: f64 = scaled
        .contacts
        .iter()
        .zip(&contact_multipliers)
        .filter(|(contact, v)| contact.limit.is_none() || capped_support(contact, v, law).is_none())
        .map(|(contact, v)| {
            let reach = match law {
                ContactLaw::Friction(friction_model) => {
                    let inner = inner_minimum_of(&contact.set(friction_model), v, Objective::Total);
                    // inner <= -1/2 |Pi(v)|^2, so this is at least |Pi(v)|.
                    (-2.0 * inner).max(0.0).sqrt()
                }
                ContactLaw::Unlimited => stable_norm([v[0].max(0.0), v[1], v[2], v[3]]),
                ContactLaw::Frictionless => v[0].max(0.0),
            };
            // A little more for the rounding of the square root and the sum.
            reach * (1.0 + 4.0 * f64::EPSILON)
        })
        .sum();
    let size = stable_norm(multipliers.wrench.iter().copied());
    if !leak.is_finite() || size.is_nan() || size <= 0.0 {
        return None;
    }
    let force = scaled.frame.force;
    let bound = if leak > 0.0 {
        margin / leak
    } else {
        f64::INFINITY
    };
    let mut direction = multipliers.wrench;
    for value in &mut direction {
        *value /= size;
    }
    let centre = scaled.frame.centre;
    Some(Infeasibility {
        force_bound: bound * force,
        residual_bound: 0.5 * margin / size * force,
        direction,
        about: [centre.x, centre.y, centre.z],
        length: scaled.frame.length,
    })
}

/// The support `h(v_t)` of a capped contact's cross-section at unit normal force under
/// `law`, or `None` where the cross-section is unbounded (unlimited friction).
fn capped_support(contact: &ScaledContact, v: &[f64; 4], law: ContactLaw) -> Option<f64> {
    match law {
        ContactLaw::Friction(friction_model) => {
            let set = contact.set(friction_model);
            Some(set.support(&v[1..set.dimension()]))
        }
        ContactLaw::Frictionless => Some(0.0),
        ContactLaw::Unlimited => None,
    }
}

/// The largest factor `t` such that, with every friction coefficient times `t`, each
/// contact's `v_i = G_i^T y - A_i^T nu` still lies in the polar of its friction set
/// (`v_n + t h(v_t) <= 0`, `h` the support function of the set's cross-section: the
/// ellipse's `|(mu_1 v_1, mu_2 v_2)|`, the polygon's best vertex). The margin
/// `y . w - sum sigma(nu)` does not depend on friction, so a Farkas certificate that
/// proves infeasibility at one factor proves it at every factor up to `t` times it: a
/// friction-margin search's dual bound. A proposal only: [`infeasibility`] checks it at
/// the factor it is used at. 0 when a `v_i` is outside every polar, infinite when every
/// `v_i` points into its normal.
pub fn friction_reach(
    scaled: &Scaled,
    friction_model: FrictionModel,
    multipliers: &Multipliers,
) -> f64 {
    scaled
        .contacts
        .iter()
        .zip(scaled.contact_multipliers(multipliers))
        .map(|(contact, v)| {
            let set = contact.set(friction_model);
            let support = set.support(&v[1..set.dimension()]);
            if v[0] > 0.0 || v[0].is_nan() || support.is_nan() {
                0.0
            } else if support <= 0.0 {
                f64::INFINITY
            } else {
                -v[0] / support
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// `min_{r in K} phi(r) - v . r` over one contact's friction set `K` (the cone, or the
/// inscribed pyramid), computed so that round-off can only make it smaller.
///
/// - `normal` objective (`phi = 1/2 r_n^2`): for a given `r_n`, the tangential part
///   reaches `r_n h(v_t)` with `h` the support function of the cross-section (the
///   ellipse: `|(mu_1 v_1, mu_2 v_2)|`; the polygon: its best vertex), so the minimum is
///   `-1/2 max(0, v_n + h(v_t))^2` in closed form.
/// - `total` objective (`phi = 1/2 |r|^2`): the set's least energy
///   ([`ContactCone::least_energy`]: on the cone through its projection pushed into the
///   dual cone, on the pyramid every candidate kind tried).
pub fn inner_minimum(
    v: [f64; 3],
    mu: [f64; 2],
    objective: Objective,
    friction_model: FrictionModel,
) -> f64 {
    inner_minimum_of(&FrictionSet::of(mu, friction_model), &v, objective)
}

/// [`inner_minimum`] over any contact's set (a soft finger's `v` has 4 components, the
/// others use the first 3): under `normal` a soft finger's torsion costs nothing, so
/// its reach is `v_n + h(v_t, v_tau)`, `h` the support of the ellipsoid.
pub fn inner_minimum_of(set: &FrictionSet, v: &[f64], objective: Objective) -> f64 {
    let v = &v[..set.dimension()];
    match objective {
        Objective::Normal => {
            let reach = v[0] + set.support(&v[1..]);
            -0.5 * reach.max(0.0).powi(2)
        }
        Objective::Total => set.least_energy(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn in_pyramid(r: [f64; 3], mu: [f64; 2], sides: u32) -> bool {
        // The faces of exact::pyramid_rows, in (u, v) = (r_1/mu_1, r_2/mu_2).
        let half = std::f64::consts::PI / f64::from(sides);
        (0..sides).all(|face| {
            let theta = half * (2.0 * f64::from(face) + 1.0);
            theta.cos() * r[1] / mu[0] + theta.sin() * r[2] / mu[1] <= half.cos() * r[0] + 1e-12
        })
    }

    fn objective_value(r: [f64; 3], v: [f64; 3], objective: Objective) -> f64 {
        let phi = match objective {
            Objective::Total => 0.5 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]),
            Objective::Normal => 0.5 * r[0] * r[0],
        };
        phi - (v[0] * r[0] + v[1] * r[1] + v[2] * r[2])
    }

    /// The inner minimum is at most the value at every point of the friction set
    /// (sampled densely, boundary included), and attained to within sampling accuracy.
    #[test]
    fn inner_minimum_is_a_lower_bound_that_is_attained() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..60 {
            let v = [
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
            ];
            let mu = if case % 2 == 0 {
                let mu = rng.random_range(0.1..2.0);
                [mu, mu]
            } else {
                [rng.random_range(0.1..2.0), rng.random_range(0.1..2.0)]
            };
            for (objective, model) in [
                (Objective::Total, FrictionModel::Cone),
                (Objective::Normal, FrictionModel::Cone),
                (Objective::Total, FrictionModel::Pyramid(5)),
                (Objective::Normal, FrictionModel::Pyramid(8)),
            ] {
                let bound = inner_minimum(v, mu, objective, model);
                let mut least = 0.0_f64;
                // (n, n mu_1 u, n mu_2 w) over a grid of n and of (u, w) in the unit
                // square, kept where the friction set holds it.
                for i in 0..=60 {
                    let n = 4.0 * f64::from(i) / 60.0;
                    // The grid, then the boundary: the cone's ellipse finely, the
                    // pyramid's vertices exactly (a normal objective's minimiser).
                    let grid = (-40..=40).flat_map(|a| {
                        (-40..=40).map(move |b| (f64::from(a) / 40.0, f64::from(b) / 40.0))
                    });
                    let boundary: Vec<(f64, f64)> = match model {
                        FrictionModel::Cone => (0..720)
                            .map(|k| {
                                let angle = f64::from(k).to_radians() / 2.0;
                                (angle.cos(), angle.sin())
                            })
                            .collect(),
                        FrictionModel::Pyramid(sides) => (0..sides)
                            .map(|k| {
                                let angle = std::f64::consts::TAU * f64::from(k) / f64::from(sides);
                                (angle.cos(), angle.sin())
                            })
                            .collect(),
                    };
                    for (on_boundary, (u, w)) in grid
                        .map(|point| (false, point))
                        .chain(boundary.into_iter().map(|point| (true, point)))
                    {
                        let r = [n, n * mu[0] * u, n * mu[1] * w];
                        let admissible = on_boundary
                            || match model {
                                FrictionModel::Cone => u.hypot(w) <= 1.0,
                                FrictionModel::Pyramid(sides) => in_pyramid(r, mu, sides),
                            };
                        if !admissible {
                            continue;
                        }
                        let value = objective_value(r, v, objective);
                        assert!(
                            bound <= value + 1e-12,
                            "{objective:?} {model:?} v {v:?} mu {mu:?}: bound {bound} above {value} at {r:?}"
                        );
                        least = least.min(value);
                    }
                }
                // Unbounded below only if the normal objective's reach grows without
                // bound, which the sampled range cuts off: compare where the minimiser
                // lies inside it.
                if bound > -4.0 {
                    assert!(
                        least - bound <= 0.02 * (1.0 + bound.abs()),
                        "{objective:?} {model:?} v {v:?} mu {mu:?}: bound {bound}, sampled {least}"
                    );
                }
            }
        }
    }

    fn problem(input: crate::model::ProblemInput) -> Problem {
        Problem::from_input(&input, 256).expect("generated problems are valid")
    }

    /// Weak duality: whatever the multipliers, the bound is at most the certified
    /// optimum (random dual points on random feasible grasps, both objectives).
    #[test]
    fn any_dual_point_bounds_the_optimum_from_below() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for seed in 0..40 {
            let problem = problem(crate::scenario::feasible(
                seed,
                3 + (seed as usize % 6),
                Default::default(),
            ));
            let scaled = Scaled::of(&problem);
            for objective in [Objective::Total, Objective::Normal] {
                let exact = crate::exact::solve(
                    &problem,
                    &crate::exact::ExactOptions::new(objective, FrictionModel::Cone),
                )
                .map(|(solution, _)| solution)
                .unwrap();
                assert_eq!(exact.status, crate::solution::Status::Optimal);
                let optimum = exact.objective_norm();
                for _ in 0..50 {
                    let multipliers = Multipliers {
                        wrench: [0; 6].map(|_| rng.random_range(-3.0..3.0)),
                        torque: (0..scaled.torque_row_count())
                            .map(|_| rng.random_range(-3.0..3.0))
                            .collect(),
                        limit: Vec::new(),
                    };
                    let bound = lower_bound(&scaled, objective, FrictionModel::Cone, &multipliers);
                    assert!(
                        bound.norm <= optimum * (1.0 + 1e-7),
                        "seed {seed} {objective:?}: bound {} above the optimum {optimum}",
                        bound.norm
                    );
                }
            }
        }
    }

    /// Fingers that all push up cannot hold an object that is pushed up: the direction
    /// "down" is an exact Farkas certificate, for forces of any size; and the same
    /// direction proves nothing when the load pushes down.
    #[test]
    fn an_exact_farkas_direction_proves_infeasibility_for_all_forces() {
        for seed in 0..10 {
            let input = crate::scenario::infeasible(seed, 4, Default::default());
            let problem = problem(input.clone());
            let scaled = Scaled::of(&problem);
            let down = Multipliers {
                wrench: [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
                torque: vec![0.0; scaled.torque_row_count()],
                limit: Vec::new(),
            };
            let proof =
                infeasibility(&scaled, FrictionModel::Cone, &down).expect("the certificate holds");
            assert_eq!(proof.force_bound, f64::INFINITY);
            assert!(proof.residual_bound > 0.0);
            let mut pressed = input;
            pressed.load.force[2] = -pressed.load.force[2];
            let scaled = Scaled::of(&problem_of(pressed));
            assert_eq!(infeasibility(&scaled, FrictionModel::Cone, &down), None);
        }
    }

    fn problem_of(input: crate::model::ProblemInput) -> Problem {
        problem(input)
    }

    /// The frame does not move with the problem: a translated grasp has the same scaled
    /// data to round-off.
    #[test]
    fn the_frame_is_translation_invariant() {
        let input = crate::scenario::feasible(3, 5, Default::default());
        let original = Scaled::of(&problem(input.clone()));
        for offset in [1e2, 1e4, 1e6] {
            let mut moved = input.clone();
            for contact in &mut moved.contacts {
                contact.position[0] += offset;
            }
            let point = moved.load.point.get_or_insert_with(|| vec![0.0; 3]);
            point[0] += offset;
            let translated = Scaled::of(&problem(moved));
            for (a, b) in original.wrench.iter().zip(&translated.wrench) {
                assert!((a - b).abs() <= 1e-9, "offset {offset}: {a} vs {b}");
            }
            assert!((original.frame.force / translated.frame.force - 1.0).abs() <= 1e-9);
            for (a, b) in original.contacts.iter().zip(&translated.contacts) {
                assert!((a.arm - b.arm).norm() <= 1e-9, "offset {offset}");
            }
        }
    }
}
