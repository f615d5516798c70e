//! A string's energy (eq. 9) from the affine map of its encoding ([`Evaluator`]), without
//! allocating: the unbalanced wrench, the cone and torque excesses and the penalties, in
//! load-scaled units.

use nalgebra::{DMatrix, DVector};

use super::encoding::{
    normal_encoding, null_space_encoding, scaled_grasp_matrix, scaled_torque_rows,
};
use super::laws::{Law, Laws};
use super::map::AffineMap;
use crate::dual::DualParts;
use crate::dual::torques_of;
use crate::ep::settings::{Encoding, PenaltyWeights};
use crate::grasp::TorqueRow;
use crate::method::Objective;
use crate::model::{Load, Problem};
use crate::scale::Frame;

/// Below this (scaled) norm an unbalanced wrench is round-off, and the string balances the
/// load. Well inside `check::FEASIBILITY_TOLERANCE`, so that the library's own checks agree.
pub(super) const EQUILIBRIUM_SLACK: f64 = 1e-11;
/// Cone and torque excesses up to this (scaled) count as inside: round-off of a point
/// placed exactly on a boundary by [`Evaluator::pull_inside`]. A thousand times inside
/// `check::FEASIBILITY_TOLERANCE`, so the library's checks agree.
const BOUNDARY_SLACK: f64 = 1e-12;
/// Entries of the unbalanced-wrench map below this are round-off of `G N` or `G D`.
const ROUND_OFF: f64 = 1e-13;

/// One joint-torque row, `lower <= a . r_i <= upper` with `a` of unit length (scaled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TorqueBounds {
    pub(super) lower: f64,
    pub(super) upper: f64,
}

/// How a string is scored: the terms of eq. 9 and the evidence kept per string.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Score {
    /// `E` of eq. 9.
    pub energy: f64,
    /// The norm the objective minimises (scaled): `||r||`, or `||r_n||` for `normal`.
    pub objective: f64,
    /// `||r||` and `||r_n||`, scaled.
    pub norm: f64,
    pub normal_norm: f64,
    /// The worst of the unbalanced wrench, cone excess and torque excess, scaled.
    pub violation: f64,
    /// The worst signed excess over all cones and torque limits (negative: the margin by
    /// which the string is strictly inside all of them), scaled.
    pub margin: f64,
    /// The unbalanced wrench `||G r - w||`, scaled.
    pub unbalanced: f64,
    /// Inside every cone and torque limit and balanced, up to round-off: the library's
    /// checks will call it feasible.
    pub feasible: bool,
}

/// How the friction term of eq. 9 measures a cone violation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConePenalty {
    /// The paper's eq. 6: `B(r_i) r_i = (r_t1/mu_1)^2 + (r_t2/mu_2)^2 - r_n^2`, whose
    /// positive part is the slack `z` of eq. 8 (scaled by `F^2`, so a pure number).
    Quadratic,
    /// The distance-like excess `||(r_t1/mu_1, r_t2/mu_2)|| - r_n`: homogeneous of degree
    /// one like the objective, so one weight is an exact penalty at every force level.
    Excess,
}

/// A grasp as affine maps of a string, ready to evaluate strings.
#[derive(Debug, Clone)]
pub struct Evaluator {
    pub encoding: Encoding,
    /// The frame strings are written in: moments about the grasp's centre, lengths over
    /// its spread, forces over the load's force scale (see [`Frame`]), so that a problem
    /// and its translation, rotation or change of units evolve alike.
    pub frame: Frame,
    /// `r = b + D s`: the scaled local forces, stacked contact by contact as `laws`
    /// lays them out (3n for point contacts).
    pub forces: AffineMap,
    /// `G r - w` as a map of the string, scaled; `None` when it is zero for every string
    /// (up to round-off), as it is in the null-space encoding of a full-rank grasp.
    pub(super) equilibrium: Option<AffineMap>,
    /// The bounds of the joint-torque rows `a . r_i` (the rows in `basis`, each of unit
    /// length), in scaled units.
    pub(super) torque_bounds: Vec<TorqueBounds>,
    /// `(1/mu_1, 1/mu_2)` per contact (zeros for a frictionless one).
    pub(super) inverse_mu: Vec<[f64; 2]>,
    /// Each contact's law and the layout of the stacked local forces.
    pub laws: std::sync::Arc<Laws>,
    pub(super) objective: Objective,
    pub(super) weights: PenaltyWeights,
    pub(super) cone_penalty: ConePenalty,
    /// Parts that depend on the grasp only, kept to rebuild the offsets for a new load.
    pub(super) basis: std::sync::Arc<Basis>,
    /// Scratch buffers: an evaluation writes here and allocates nothing.
    pub(super) scratch_forces: Vec<f64>,
    pub(super) scratch_equilibrium: Vec<f64>,
    pub(super) scratch_torques: Vec<f64>,
}

/// The load-independent half of an encoding: how the offset follows from the load.
#[derive(Debug, Clone)]
pub(super) struct Basis {
    /// Scaled grasp matrix `G` (6 x 3n).
    pub(super) grasp: DMatrix<f64>,
    /// Maps the scaled balancing wrench `w` to the offset `b` of the force map.
    pub(super) offset_of_wrench: DMatrix<f64>,
    /// The torque rows, sparse (each over its contact's 3 forces, of unit length), with
    /// their bounds before division by the force unit: `(tau_min, tau_max) / |a|`; then
    /// the normal-force limits as rows `(1, 0, 0)` with bounds `[0, max_normal_force]`.
    pub(super) torque_rows: Vec<TorqueRow>,
    /// `D` (3n x d).
    pub(super) direction: DMatrix<f64>,
}

impl Evaluator {
    /// Builds the maps for `encoding` on `problem`.
    pub fn new(
        problem: &Problem,
        encoding: Encoding,
        objective: Objective,
        weights: PenaltyWeights,
    ) -> Evaluator {
        let frame = Frame::of(problem);
        let laws = Laws::of(problem, &frame);
        let grasp = scaled_grasp_matrix(problem, &frame, &laws);
        let (direction, offset_of_wrench) = match encoding {
            // The dual encoding corrects and checks its forces in null-space coordinates.
            Encoding::NullSpace | Encoding::Dual => null_space_encoding(&grasp),
            Encoding::Normal => normal_encoding(&grasp, &laws),
        };
        let torque_rows = scaled_torque_rows(problem);
        let cone_penalty = match encoding {
            Encoding::Normal => ConePenalty::Quadratic,
            Encoding::NullSpace | Encoding::Dual => ConePenalty::Excess,
        };
        let basis = Basis {
            grasp,
            offset_of_wrench,
            torque_rows,
            direction,
        };
        let components = laws.components();
        let basis_torques = basis.torque_rows.len();
        let mut evaluator = Evaluator {
            encoding,
            frame,
            forces: AffineMap::from_parts(&DVector::zeros(components), &basis.direction),
            equilibrium: None,
            torque_bounds: Vec::new(),
            inverse_mu: laws.laws.iter().map(Law::inverse_mu).collect(),
            laws: std::sync::Arc::new(laws),
            objective,
            weights,
            cone_penalty,
            basis: std::sync::Arc::new(basis),
            scratch_forces: vec![0.0; components],
            scratch_equilibrium: vec![0.0; 6],
            scratch_torques: vec![0.0; basis_torques],
        };
        evaluator.set_load(problem.load());
        evaluator
    }

    /// The string length `d`.
    pub fn dimension(&self) -> usize {
        self.forces.columns
    }

    pub fn contacts(&self) -> usize {
        self.inverse_mu.len()
    }

    /// The number of stacked scaled local components (3n for point contacts).
    pub fn components(&self) -> usize {
        self.forces.rows()
    }

    /// What the dual encoding is built from.
    pub fn dual_parts(&self) -> DualParts<'_> {
        DualParts {
            grasp: &self.basis.grasp,
            torque_rows: &self.basis.torque_rows,
            torque_bounds: self
                .torque_bounds
                .iter()
                .map(|bounds| (bounds.lower, bounds.upper))
                .collect(),
            laws: self.laws.laws.iter().map(Law::dual_law).collect(),
        }
    }

    /// The balancing wrench of `load` in this evaluator's scaled units.
    pub fn scaled_wrench(&self, load: &Load) -> [f64; 6] {
        self.frame.scaled_wrench(load)
    }

    /// The null-space string whose forces are closest to `forces` (stacked, scaled):
    /// `z = N^T (r - G^+ w)`, so that its forces are `r - G^+ (G r - w)`, the nearest
    /// balanced forces. Only for the null-space map (orthonormal `N`). Allocates nothing.
    pub fn null_coordinates(&self, forces: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        if self.forces.columns == 0 {
            return;
        }
        for ((row, force), offset) in self
            .forces
            .matrix
            .chunks_exact(self.forces.columns)
            .zip(forces)
            .zip(&self.forces.offset)
        {
            let difference = force - offset;
            for (value, entry) in out.iter_mut().zip(row) {
                *value += entry * difference;
            }
        }
    }

    /// Rebuilds the load-dependent offsets. The force unit stays the one the grasp was
    /// built with, so that strings keep their meaning across loads (the warm start).
    /// Returns how far the force map's offset moved (scaled), a measure of how far the
    /// optimum may have moved.
    pub fn set_load(&mut self, load: &Load) -> f64 {
        let wrench = DVector::from_row_slice(&self.frame.scaled_wrench(load));
        let basis = &self.basis;
        let offset = &basis.offset_of_wrench * &wrench;
        let shift = offset
            .iter()
            .zip(&self.forces.offset)
            .map(|(new, old)| (new - old) * (new - old))
            .sum::<f64>()
            .sqrt();
        self.forces = AffineMap::from_parts(&offset, &basis.direction);
        let unbalanced_offset = &basis.grasp * &offset - &wrench;
        let unbalanced_matrix = &basis.grasp * &basis.direction;
        // Entries at round-off level (about 1e-16 here) mean the encoding balances every
        // string by construction; skipping the map then saves a 6 x d product per string.
        self.equilibrium = (unbalanced_offset.amax() > ROUND_OFF
            || unbalanced_matrix.amax() > ROUND_OFF)
            .then(|| AffineMap::from_parts(&unbalanced_offset, &unbalanced_matrix));
        self.torque_bounds = basis
            .torque_rows
            .iter()
            .map(|row| TorqueBounds {
                lower: row.lower / self.frame.force,
                upper: row.upper / self.frame.force,
            })
            .collect();
        shift
    }

    /// The scaled local forces of `string`, written into `out` (stacked as `laws`).
    #[inline]
    pub fn forces_into(&self, string: &[f64], out: &mut [f64]) {
        self.forces.apply(string, out);
    }

    /// Scores `string` (eq. 9). Allocates nothing.
    pub fn evaluate(&mut self, string: &[f64]) -> Score {
        let mut forces = std::mem::take(&mut self.scratch_forces);
        self.forces.apply(string, &mut forces);
        let score = self.score_forces(&forces, string);
        self.scratch_forces = forces;
        score
    }

    fn score_forces(&mut self, forces: &[f64], string: &[f64]) -> Score {
        let mut total = 0.0;
        let mut normal_total = 0.0;
        let mut cone_penalty = 0.0;
        let mut negative_normal = 0.0;
        let mut worst_excess: f64 = f64::NEG_INFINITY;
        for (law, force) in self.laws.split(forces) {
            let normal = force[0];
            normal_total += normal * normal;
            total += match force {
                [normal, t1, t2] => normal * normal + t1 * t1 + t2 * t2,
                [normal, t1, t2, torsion] => {
                    normal * normal + t1 * t1 + t2 * t2 + torsion * torsion
                }
                _ => normal * normal,
            };
            let (excess, quadratic) = law.excesses(force);
            worst_excess = worst_excess.max(excess);
            let slack = match self.cone_penalty {
                ConePenalty::Excess => excess,
                // Eq. 6: B(r_i) r_i (with the torsion's term for a soft finger).
                ConePenalty::Quadratic => quadratic,
            };
            if slack > 0.0 {
                cone_penalty += slack * slack;
            }
            if normal < 0.0 {
                negative_normal += normal * normal;
            }
        }
        let mut torque_penalty = 0.0;
        let mut worst_torque: f64 = 0.0;
        let mut worst_signed_torque: f64 = f64::NEG_INFINITY;
        if !self.torque_bounds.is_empty() {
            let mut torques = std::mem::take(&mut self.scratch_torques);
            torques_at(&self.basis.torque_rows, &self.laws, forces, &mut torques);
            for (torque, bounds) in torques.iter().zip(&self.torque_bounds) {
                let excess = (torque - bounds.upper).max(bounds.lower - torque);
                worst_signed_torque = worst_signed_torque.max(excess);
                if excess > 0.0 {
                    torque_penalty += excess * excess;
                    worst_torque = worst_torque.max(excess);
                }
            }
            self.scratch_torques = torques;
        }
        let mut unbalanced = 0.0;
        if let Some(equilibrium) = &self.equilibrium {
            let mut residual = std::mem::take(&mut self.scratch_equilibrium);
            equilibrium.apply(string, &mut residual);
            unbalanced = residual.iter().map(|e| e * e).sum::<f64>().sqrt();
            self.scratch_equilibrium = residual;
        }
        let norm = total.sqrt();
        let normal_norm = normal_total.sqrt();
        let objective = match self.objective {
            Objective::Total => norm,
            Objective::Normal => normal_norm,
        };
        let weights = &self.weights;
        // Eq. 9, the slack variables of eq. 8 taken at their best value: each
        // inequality's term is the norm of its positive part.
        let energy = weights.k1 * objective
            + weights.k2 * unbalanced
            + weights.k3 * torque_penalty.sqrt()
            + weights.k4 * cone_penalty.sqrt()
            + weights.k5 * negative_normal.sqrt();
        let violation = unbalanced.max(worst_excess.max(0.0)).max(worst_torque);
        Score {
            energy,
            objective,
            norm,
            normal_norm,
            violation,
            margin: worst_excess.max(worst_signed_torque),
            unbalanced,
            feasible: worst_excess <= BOUNDARY_SLACK
                && worst_torque <= BOUNDARY_SLACK
                && unbalanced <= EQUILIBRIUM_SLACK,
        }
    }
}

/// The torques `a_k . r_{i(k)}` of the stacked local `forces`, written into `out` (K):
/// through [`torques_of`] in the layout of 3 per contact, else contact by contact (a
/// frictionless contact's force is its normal component alone; a soft finger's torsion
/// moves no joint: joint torques are `J^T f` of the translational force).
#[inline]
pub(crate) fn torques_at(rows: &[TorqueRow], laws: &Laws, forces: &[f64], out: &mut [f64]) {
    if laws.all_point() {
        return torques_of(rows, forces, out);
    }
    for (value, row) in out.iter_mut().zip(rows) {
        let force = laws.of_contact(forces, row.contact);
        *value = match force {
            [normal] => row.row[0] * normal,
            _ => row.row[0] * force[0] + row.row[1] * force[1] + row.row[2] * force[2],
        };
    }
}
