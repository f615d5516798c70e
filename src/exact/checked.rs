//! A solver's forces taken to the residual checks: as they are, else moved into the
//! contact laws (pushed along the normal, projected, pulled inside, lowered to the
//! caps), whichever passes first; the solver's round-off is then not a failed check.

use nalgebra::Vector3;

use crate::cone::{Coulomb, SoftFinger};
use crate::model::Problem;
use crate::solution::Evidence;

/// An interior-point answer can end a hair outside a cone (about 1e-10 of the force
/// scale). Raising each such normal force by its cone excess puts it on the cone, at the
/// price of an equilibrium error of the same hair; the caller keeps the result only if
/// every residual is then within tolerance.
fn push_into_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            force + contact.normal() * crate::check::law_excess(contact, force, torsion)
        })
        .collect()
}

/// The other way back into the cones: each force outside its cone replaced by its
/// Euclidean projection onto it ([`Coulomb::precise_projection`]), the least
/// change of force. Where a friction coefficient is small the excess is a tangential
/// error divided by it, many times the force error that caused it, and raising the
/// normal force by it costs the equilibrium that much; the projection moves the force
/// by about the error itself, mostly tangentially. A soft finger's force and torsion are
/// projected onto its cone together; a frictionless contact's force onto its normal ray.
fn project_into_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut projected_torsions = torsions.to_vec();
    let projected = problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            if crate::check::law_excess(contact, force, torsion) == 0.0 {
                return *force;
            }
            let local = contact.local_force(force);
            if contact.friction().is_frictionless() {
                return contact.world_force([local[0].max(0.0), 0.0, 0.0]);
            }
            if contact.is_soft() {
                let cone = SoftFinger::new(contact.friction().mu(), contact.torsional_friction());
                let (r, _) = cone.projection_with([local[0], local[1], local[2], torsion]);
                projected_torsions[index] = r[3];
                return contact.world_force([r[0], r[1], r[2]]);
            }
            contact.world_force(Coulomb::new(contact.friction().mu()).precise_projection(local))
        })
        .collect();
    (projected, projected_torsions)
}

/// A third way into the cones, for the check's own round-off (`check::Residuals::exact_upper_bounds`): each
/// force whose excess, raised by the bound on its round-off, is above zero gets its
/// tangential part shrunk until the computed excess is twice that bound below zero, so
/// that the force is inside its cone in exact arithmetic. Where a friction coefficient
/// is tiny the bound is `|f| eps / mu`, many times the tolerance, while the tangential
/// change it takes is only a few ulps of `|f|`: the equilibrium hardly moves. A soft
/// finger's torsion shrinks with its tangential force.
fn pull_inside_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut pulled_torsions = torsions.to_vec();
    let pulled = problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            let round_off = crate::check::law_excess_round_off(contact, force, torsion);
            if crate::check::signed_law_excess(contact, force, torsion) + round_off <= 0.0 {
                return *force;
            }
            let [normal, tangent, bitangent] = contact.local_force(force);
            if contact.friction().is_frictionless() {
                return contact.world_force([normal.max(0.0), 0.0, 0.0]);
            }
            let reach = if contact.is_soft() {
                SoftFinger::new(contact.friction().mu(), contact.torsional_friction())
                    .reach_of([tangent, bitangent, torsion])
            } else {
                Coulomb::new(contact.friction().mu()).reach_of([tangent, bitangent])
            };
            let allowed = (normal - 2.0 * round_off).max(0.0);
            if !reach.is_finite() || reach <= allowed {
                return *force;
            }
            let shrink = allowed / reach;
            if contact.is_soft() {
                pulled_torsions[index] = torsion * shrink;
            }
            contact.world_force([normal, tangent * shrink, bitangent * shrink])
        })
        .collect();
    (pulled, pulled_torsions)
}

/// Each capped normal force above its cap lowered to it (less the bound on its own
/// round-off): an interior-point answer on a binding cap ends a hair above it.
fn lower_to_caps(problem: &Problem, forces: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(contact, force)| match contact.max_normal_force() {
            Some(max) => {
                let normal = contact.normal().dot(force);
                let size = crate::numeric::stable_norm(force.iter().copied());
                let allowed = max * (1.0 - 4.0 * f64::EPSILON) - 64.0 * f64::EPSILON * size;
                if normal > allowed {
                    force - contact.normal() * (normal - allowed)
                } else {
                    *force
                }
            }
            None => *force,
        })
        .collect()
}

/// World forces with their evidence.
pub(crate) type Checked = (Vec<Vector3<f64>>, Evidence);

/// `forces` if they pass every residual check of `problem`, else the first of their
/// polished versions that does (`push_into_laws`, `pull_inside_laws` of them and
/// of their projection, `project_into_laws`); the
/// unpolished forces and their evidence when none does.
pub(crate) fn checked_forces(
    problem: &Problem,
    forces: Vec<Vector3<f64>>,
) -> Result<Checked, Checked> {
    let ((forces, _, evidence), passed) = checked_loads(problem, forces, Vec::new());
    if passed {
        Ok((forces, evidence))
    } else {
        Err((forces, evidence))
    }
}

/// World forces and torsions with their evidence.
pub(crate) type CheckedLoads = (Vec<Vector3<f64>>, Vec<f64>, Evidence);

/// [`checked_forces`] of forces with torsions, and whether they (or the polished
/// version returned) pass; with force caps, each polished version is tried lowered to
/// the caps too ([`lower_to_caps`]).
pub(crate) fn checked_loads(
    problem: &Problem,
    forces: Vec<Vector3<f64>>,
    torsions: Vec<f64>,
) -> (CheckedLoads, bool) {
    let evidence = Evidence::with_torsion(problem, &forces, &torsions);
    if evidence.feasible {
        return ((forces, torsions, evidence), true);
    }
    let (projected, projected_torsions) = project_into_laws(problem, &forces, &torsions);
    let (pulled, pulled_torsions) = pull_inside_laws(problem, &forces, &torsions);
    let (pulled_projection, pulled_projection_torsions) =
        pull_inside_laws(problem, &projected, &projected_torsions);
    let mut candidates = vec![
        (
            push_into_laws(problem, &forces, &torsions),
            torsions.clone(),
        ),
        (pulled, pulled_torsions),
        (pulled_projection, pulled_projection_torsions),
        (projected, projected_torsions),
    ];
    if problem
        .contacts()
        .iter()
        .any(|contact| contact.max_normal_force().is_some())
    {
        let capped: Vec<_> = candidates
            .iter()
            .chain(std::iter::once(&(forces.clone(), torsions.clone())))
            .map(|(forces, torsions)| (lower_to_caps(problem, forces), torsions.clone()))
            .collect();
        candidates.extend(capped);
    }
    for (polished, polished_torsions) in candidates {
        let polished_evidence = Evidence::with_torsion(problem, &polished, &polished_torsions);
        if polished_evidence.feasible {
            return ((polished, polished_torsions, polished_evidence), true);
        }
    }
    ((forces, torsions, evidence), false)
}
