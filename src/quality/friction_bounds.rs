//! The two programs that move a friction-margin bracket by more than a bisection step
//! does: the least friction use near a factor (its forces give the upper end in closed
//! form) and the farthest-reaching Farkas direction near a factor (its direction gives
//! the lower end in closed form). Both are the parametric programs of Dinkelbach's
//! method for the generalised fractional program
//!
//! `s* = min_r max_i |(r_t1/mu_1, r_t2/mu_2, tau_n/gamma)|_i / r_n,i  s.t.  G r = w`
//!
//! (within the torque and force limits): at a factor `s`, the primal program
//! minimises the largest cone excess `tau` in `|(r_t/mu, tau_n/gamma)|_i <= s r_n,i + tau`,
//! so its forces hold the load at their own friction use `u(r) = max_i |..|_i / r_n,i`,
//! below `s` when `tau < 0`; the dual program maximises the smallest polar slack `t` in
//! `v_n,i + s h_i(v_t) <= -t` of a direction `(y, nu)` of margin 1, so that direction
//! proves infeasibility up to its own reach, above `s` when `t > 0`. Iterating each on
//! its own last answer closes the bracket from both sides in a few programs where a
//! bisection needs twenty.
//!
//! Nothing here is trusted: the caller checks the forces with the library's residual
//! checks at their friction use and the direction with [`crate::certify::infeasibility`]
//! at its reach, as any other answer. The programs only propose.
//!
//! Both are written in the grasp's [`Frame`] (forces over its force unit, moments about
//! its centre over its length), as the exact solver's programs are. The primal bounds
//! the total normal force by [`NORMAL_FORCE_BOUND`] load scales (without a bound, a
//! squeeze that fits inside the cones at `s` would drive `tau` to minus infinity); the
//! dual bounds its direction by [`DIRECTION_BOUND`]. Both bounds only limit what the
//! programs propose, never what a check accepts.

use nalgebra::{DMatrix, DVector, Vector3};

use crate::budget::Budget;
use crate::certify::{Multipliers, Scaled};
use crate::error::SolveError;
use crate::exact::{Cone, ConicProgram, Precision, ProgramKind, Runner, SparseMatrix};
use crate::grasp::TorqueRow;
use crate::model::Problem;

/// The most total normal force, in load scales, the primal program may use at first:
/// enough for most grasps' least friction use, small enough that the forces' round-off
/// stays far inside the checks' `1e-9` relative tolerance.
pub(crate) const NORMAL_FORCE_BOUND: f64 = 1e3;
/// The most it is raised to (by tens) when forces squeeze up to the bound and a larger
/// squeeze would use less friction: about where the round-off of `G r` reaches the
/// checks' tolerance.
pub(crate) const NORMAL_FORCE_BOUND_MAX: f64 = 1e6;
/// The bound on the dual program's direction `|(y, nu)|`: its size changes neither its
/// reach nor whether it proves anything. (Fixing its margin instead would need
/// directions without bound near the least factor, where the load lies on the boundary
/// of the held wrenches and the separating direction's margin `y . w` tends to 0.)
const DIRECTION_BOUND: f64 = 1.0;
/// The margin the dual program asks of its direction, per unit of polar slack `t`: a
/// little, so that the direction proves infeasibility with room for the check's
/// round-off, without trading much of the slack that sets its reach.
const MARGIN_WEIGHT: f64 = 1e-2;

/// One contact's data in the frame's units.
struct ContactData {
    /// `1 / mu_1`, `1 / mu_2`; `None` for a frictionless contact.
    inverse_mu: Option<[f64; 2]>,
    /// `L / gamma` of a soft finger (its torsion's cone coefficient inverted), with its
    /// torsion's column.
    torsion: Option<(f64, usize)>,
    /// The cap on the normal force over the force unit.
    limit: Option<f64>,
    /// The world directions of the local components: normal, tangent, bitangent.
    axes: [Vector3<f64>; 3],
}

/// A grasp's data for both programs, in its frame's units.
pub(crate) struct FrictionPrograms {
    scaled: Scaled,
    /// `G`, 6 x 3n in local components, then a torsion column per soft finger.
    grasp: DMatrix<f64>,
    contacts: Vec<ContactData>,
    torque_rows: Vec<TorqueRow>,
    wrench: [f64; 6],
    soft: usize,
}

/// Forces the primal program proposes, in the client's units (world forces, torsions
/// per contact), and their friction use (infinite when a contact slides or twists with
/// no normal force).
pub(crate) struct Proposal {
    pub forces: Vec<Vector3<f64>>,
    pub torsions: Vec<f64>,
    pub friction_use: f64,
    /// The next primal program's weights: the normal forces, normalised.
    pub weights: Vec<f64>,
    /// Whether the forces squeeze up to the program's bound on the normal forces: the
    /// least factor is then approached only by ever larger squeezes (or lies beyond
    /// what forces this large can show within the checks' round-off).
    pub squeezed: bool,
}

/// A direction the dual program proposes, its reach (in exact arithmetic: the caller
/// checks it) and the next dual program's weights.
pub(crate) struct Direction {
    pub multipliers: Multipliers,
    pub reach: f64,
    pub weights: Vec<f64>,
}

/// What a program came to.
pub(crate) enum Proposed<T> {
    Found(T),
    /// The program has no point at all: for the primal, no forces pushing along the
    /// normals within the limits balance the load at any factor (the caller proves it).
    Empty,
    Unsolved,
}

impl FrictionPrograms {
    pub(crate) fn of(problem: &Problem) -> FrictionPrograms {
        let scaled = Scaled::of(problem);
        let frame = scaled.frame;
        let count = problem.contacts().len();
        let soft = problem.contacts().iter().filter(|c| c.is_soft()).count();
        let mut grasp = DMatrix::zeros(6, 3 * count + soft);
        grasp
            .columns_mut(0, 3 * count)
            .copy_from(&scaled.grasp_matrix());
        let mut next_torsion = 3 * count;
        let contacts = problem
            .contacts()
            .iter()
            .map(|contact| {
                let friction = contact.friction();
                let torsion = contact.is_soft().then(|| {
                    let column = next_torsion;
                    next_torsion += 1;
                    for row in 0..3 {
                        grasp[(3 + row, column)] = contact.normal()[row];
                    }
                    (frame.length / contact.torsional_friction(), column)
                });
                ContactData {
                    inverse_mu: (!friction.is_frictionless())
                        .then(|| friction.mu().map(|mu| 1.0 / mu)),
                    torsion,
                    limit: contact.max_normal_force().map(|max| max / frame.force),
                    axes: [contact.normal(), contact.tangent(), contact.bitangent()],
                }
            })
            .collect();
        FrictionPrograms {
            torque_rows: scaled.torque_rows().to_vec(),
            wrench: scaled.wrench(),
            scaled,
            grasp,
            contacts,
            soft,
        }
    }

    fn force_columns(&self) -> usize {
        3 * self.contacts.len()
    }

    /// The primal program at `factor`: columns `r` (3 a contact), `tau`, the torsions;
    /// contact `i`'s excess is `tau` times `weights[i]`.
    fn primal(&self, factor: f64, weights: &[f64], bound: f64) -> ConicProgram {
        let forces = self.force_columns();
        let tau = forces;
        let columns = forces + 1 + self.soft;
        let torsion_column = |column: usize| column + 1;
        let mut rows = Rows::default();
        // Equilibrium: G r + (0, n_i) t_i = w.
        for row in 0..6 {
            let mut entries: Vec<(usize, f64)> = (0..forces)
                .map(|column| (column, self.grasp[(row, column)]))
                .collect();
            for contact in &self.contacts {
                if let Some((_, column)) = contact.torsion {
                    entries.push((torsion_column(column), self.grasp[(row, column)]));
                }
            }
            rows.push(entries, self.wrench[row]);
        }
        // A frictionless contact slides freely: no tangential force.
        for (index, contact) in self.contacts.iter().enumerate() {
            if contact.inverse_mu.is_none() {
                rows.push(vec![(3 * index + 1, 1.0)], 0.0);
                rows.push(vec![(3 * index + 2, 1.0)], 0.0);
            }
        }
        let zero = rows.count();
        for torque in &self.torque_rows {
            let entries = |sign: f64| {
                (0..3)
                    .map(|component| (3 * torque.contact + component, sign * torque.row[component]))
                    .collect::<Vec<_>>()
            };
            if torque.upper.is_finite() {
                rows.push(entries(1.0), torque.upper);
            }
            if torque.lower.is_finite() {
                rows.push(entries(-1.0), -torque.lower);
            }
        }
        for (index, contact) in self.contacts.iter().enumerate() {
            rows.push(vec![(3 * index, -1.0)], 0.0);
            if let Some(limit) = contact.limit {
                rows.push(vec![(3 * index, 1.0)], limit);
            }
        }
        rows.push(
            (0..self.contacts.len())
                .map(|index| (3 * index, 1.0))
                .collect(),
            bound,
        );
        let nonnegative = rows.count() - zero;
        let mut cones = vec![Cone::Zero(zero), Cone::Nonnegative(nonnegative)];
        // `(s r_n + tau, r_t1 / mu_1, r_t2 / mu_2 [, t L / gamma])` in the Lorentz cone.
        for (index, contact) in self.contacts.iter().enumerate() {
            let Some(inverse_mu) = contact.inverse_mu else {
                continue;
            };
            rows.push(vec![(3 * index, -factor), (tau, -weights[index])], 0.0);
            rows.push(vec![(3 * index + 1, -inverse_mu[0])], 0.0);
            rows.push(vec![(3 * index + 2, -inverse_mu[1])], 0.0);
            let mut dimension = 3;
            if let Some((inverse_gamma, column)) = contact.torsion {
                rows.push(vec![(torsion_column(column), -inverse_gamma)], 0.0);
                dimension += 1;
            }
            cones.push(Cone::SecondOrder(dimension));
        }
        let mut q = vec![0.0; columns];
        q[tau] = 1.0;
        rows.program(columns, q, cones)
    }

    /// The dual program at `factor`: columns `y` (6), `nu+` and `nu-` (one per torque
    /// row each), `e_i` (one per capped contact: its supply per unit cap), `t`;
    /// contact `i`'s slack is `t` times `weights[i]`.
    fn dual(&self, factor: f64, weights: &[f64]) -> ConicProgram {
        let torque = self.torque_rows.len();
        let capped: Vec<usize> = (0..self.contacts.len())
            .filter(|&index| self.contacts[index].limit.is_some())
            .collect();
        let plus = 6;
        let minus = plus + torque;
        let supply = minus + torque;
        let t = supply + capped.len();
        let columns = t + 1;
        let mut rows = Rows::default();
        // The margin `y . w - sum (upper nu+ - lower nu-) - sum F_i e_i` at least
        // `MARGIN_WEIGHT t`: positive, so that the direction proves something.
        let mut margin: Vec<(usize, f64)> = (0..6).map(|k| (k, -self.wrench[k])).collect();
        for (k, row) in self.torque_rows.iter().enumerate() {
            margin.push((plus + k, finite_or_zero(row.upper)));
            margin.push((minus + k, -finite_or_zero(row.lower)));
        }
        for (slot, &index) in capped.iter().enumerate() {
            margin.push((supply + slot, self.contacts[index].limit.unwrap_or(0.0)));
        }
        margin.push((t, MARGIN_WEIGHT));
        rows.push(margin, 0.0);
        for column in plus..t {
            rows.push(vec![(column, -1.0)], 0.0);
        }
        // A torque row without an upper (lower) bound takes no `nu+` (`nu-`).
        for (k, row) in self.torque_rows.iter().enumerate() {
            if !row.upper.is_finite() {
                rows.push(vec![(plus + k, 1.0)], 0.0);
            }
            if !row.lower.is_finite() {
                rows.push(vec![(minus + k, 1.0)], 0.0);
            }
        }
        let supply_of = |index: usize| {
            capped
                .iter()
                .position(|&capped| capped == index)
                .map(|slot| supply + slot)
        };
        for (index, contact) in self.contacts.iter().enumerate() {
            if contact.inverse_mu.is_none() {
                // `v_n <= 0` (uncapped) or `v_n <= e_i` (capped): the ray's polar.
                let mut entries = self.v_entries(index, 0, plus, minus);
                if let Some(column) = supply_of(index) {
                    entries.push((column, -1.0));
                }
                rows.push(entries, 0.0);
            }
        }
        let mut cones = vec![Cone::Nonnegative(rows.count())];
        for (index, contact) in self.contacts.iter().enumerate() {
            let Some(inverse_mu) = contact.inverse_mu else {
                continue;
            };
            // `(-v_n - t, s mu_1 v_t1, s mu_2 v_t2 [, s gamma/L v_tau])` in the Lorentz
            // cone, or `(e_i - v_n, ...)` for a capped contact.
            let mut first = self.v_entries(index, 0, plus, minus);
            match supply_of(index) {
                Some(column) => first.push((column, -1.0)),
                None => first.push((t, weights[index])),
            }
            rows.push(first, 0.0);
            for component in 1..3 {
                let scale = -factor / inverse_mu[component - 1];
                let entries = self
                    .v_entries(index, component, plus, minus)
                    .into_iter()
                    .map(|(column, value)| (column, scale * value))
                    .collect();
                rows.push(entries, 0.0);
            }
            let mut dimension = 3;
            if let Some((inverse_gamma, column)) = contact.torsion {
                let scale = -factor / inverse_gamma;
                let entries = (0..6)
                    .map(|row| (row, scale * self.grasp[(row, column)]))
                    .collect();
                rows.push(entries, 0.0);
                dimension += 1;
            }
            cones.push(Cone::SecondOrder(dimension));
        }
        // `|(y, nu+, nu-)| <= DIRECTION_BOUND`.
        rows.push(Vec::new(), DIRECTION_BOUND);
        for column in 0..supply {
            rows.push(vec![(column, -1.0)], 0.0);
        }
        cones.push(Cone::SecondOrder(1 + supply));
        let mut q = vec![0.0; columns];
        q[t] = -1.0;
        rows.program(columns, q, cones)
    }

    /// The entries of `v_i`'s `component` (0 normal, 1-2 tangential) in the dual's
    /// columns: `G_i^T y - A_i^T (nu+ - nu-)`.
    fn v_entries(
        &self,
        index: usize,
        component: usize,
        plus: usize,
        minus: usize,
    ) -> Vec<(usize, f64)> {
        let column = 3 * index + component;
        let mut entries: Vec<(usize, f64)> =
            (0..6).map(|row| (row, self.grasp[(row, column)])).collect();
        for (k, row) in self.torque_rows.iter().enumerate() {
            if row.contact == index && row.row[component] != 0.0 {
                entries.push((plus + k, -row.row[component]));
                entries.push((minus + k, row.row[component]));
            }
        }
        entries
    }

    /// Forces that hold the load with as little friction as the primal program at
    /// `factor` finds, their equilibrium error put right in closed form.
    pub(crate) fn least_use(
        &self,
        runner: &mut dyn Runner,
        factor: f64,
        weights: &[f64],
        bound: f64,
        budget: &Budget,
        solves: &mut u32,
    ) -> Result<Proposed<Proposal>, SolveError> {
        let program = self.primal(factor, weights, bound);
        let Some(x) = solved(runner, &program, budget, solves)? else {
            return Ok(Proposed::Unsolved);
        };
        let Some(x) = x else {
            return Ok(Proposed::Empty);
        };
        let mut local: Vec<f64> = x[..self.force_columns()].to_vec();
        local.extend_from_slice(&x[self.force_columns() + 1..]);
        self.settle(&mut local);
        Ok(Proposed::Found(self.proposal(&local, bound)))
    }

    /// Puts `local`'s laws right (no pull, a frictionless contact's tangential force
    /// zero) and its equilibrium error `w - G r` right by the least change of the free
    /// components (the least-squares step through `(M M^T)^+`).
    fn settle(&self, local: &mut [f64]) {
        // A contact the program left (all but) unloaded is unloaded, and takes no part
        // in the correction: a step there could only make it pull.
        let largest = (0..self.contacts.len())
            .map(|index| local[3 * index])
            .fold(0.0, f64::max);
        let mut free = Vec::new();
        for (index, contact) in self.contacts.iter().enumerate() {
            let load = local[3 * index];
            let unloaded = load.is_nan() || load <= 1e-12 * largest;
            if unloaded || contact.inverse_mu.is_none() {
                local[3 * index + 1] = 0.0;
                local[3 * index + 2] = 0.0;
            }
            if unloaded {
                local[3 * index] = 0.0;
                if let Some((_, column)) = contact.torsion {
                    local[column] = 0.0;
                }
                continue;
            }
            free.push(3 * index);
            if contact.inverse_mu.is_some() {
                free.push(3 * index + 1);
                free.push(3 * index + 2);
            }
            if let Some((_, column)) = contact.torsion {
                free.push(column);
            }
        }
        if free.is_empty() {
            return;
        }
        let x = DVector::from_column_slice(local);
        let error = DVector::from_column_slice(&self.wrench) - &self.grasp * &x;
        let m = self.grasp.select_columns(&free);
        let gram = &m * m.transpose();
        let size = gram.norm();
        let Ok(inverse) = gram.pseudo_inverse(1e-13 * size) else {
            return;
        };
        let step = m.transpose() * (inverse * error);
        let mut moved = local.to_vec();
        for (k, &column) in free.iter().enumerate() {
            moved[column] += step[k];
        }
        // A step that would pull a contact is not taken: the caller's checks judge the
        // forces as they are.
        if (0..self.contacts.len()).all(|index| moved[3 * index] >= 0.0) {
            local.copy_from_slice(&moved);
        }
    }

    /// The proposal of local components `local` (`r`, then the torsions).
    fn proposal(&self, local: &[f64], bound: f64) -> Proposal {
        let frame = self.scaled.frame;
        let mut friction_use: f64 = 0.0;
        let mut forces = Vec::with_capacity(self.contacts.len());
        let mut torsions = vec![
            0.0;
            if self.soft > 0 {
                self.contacts.len()
            } else {
                0
            }
        ];
        for (index, data) in self.contacts.iter().enumerate() {
            let r = [local[3 * index], local[3 * index + 1], local[3 * index + 2]];
            let [normal, tangent, bitangent] = data.axes;
            forces.push((normal * r[0] + tangent * r[1] + bitangent * r[2]) * frame.force);
            let twist = data.torsion.map_or(0.0, |(inverse_gamma, column)| {
                torsions[index] = local[column] * frame.force * frame.length;
                local[column] * inverse_gamma
            });
            if let Some(inverse_mu) = data.inverse_mu {
                let used = crate::numeric::stable_norm([
                    r[1] * inverse_mu[0],
                    r[2] * inverse_mu[1],
                    twist,
                ]);
                let ratio = if used == 0.0 {
                    0.0
                } else if r[0] > 0.0 {
                    used / r[0]
                } else {
                    f64::INFINITY
                };
                friction_use = friction_use.max(ratio);
            }
        }
        Proposal {
            forces,
            torsions,
            friction_use,
            weights: normalised_weights(
                (0..self.contacts.len())
                    .map(|index| local[3 * index])
                    .collect(),
            ),
            squeezed: (0..self.contacts.len())
                .map(|index| local[3 * index])
                .sum::<f64>()
                >= 0.5 * bound,
        }
    }

    /// The direction the dual program at `factor` finds, with its reach: the largest
    /// factor at which it still proves the load is not held, by the closed form (the
    /// caller checks it there).
    pub(crate) fn farthest_direction(
        &self,
        runner: &mut dyn Runner,
        factor: f64,
        weights: &[f64],
        budget: &Budget,
        solves: &mut u32,
    ) -> Result<Proposed<Direction>, SolveError> {
        let program = self.dual(factor, weights);
        let Some(Some(x)) = solved(runner, &program, budget, solves)? else {
            return Ok(Proposed::Unsolved);
        };
        let torque = self.torque_rows.len();
        let mut wrench = [0.0; 6];
        wrench.copy_from_slice(&x[..6]);
        let multipliers = Multipliers {
            wrench,
            torque: (0..torque).map(|k| x[6 + k] - x[6 + torque + k]).collect(),
            limit: Vec::new(),
        };
        let (reach, supports) = self.reach(&multipliers);
        Ok(Proposed::Found(Direction {
            multipliers,
            reach,
            weights: normalised_weights(supports),
        }))
    }

    /// The largest factor `s` at which `multipliers` still prove infeasibility in exact
    /// arithmetic: every uncapped contact's `v_n + s h(v_t) <= 0` and the margin
    /// `y . w - sum sigma(nu) - sum_capped F_i max(0, v_n + s h(v_t))` above 0 (it falls
    /// with `s`: found by halving). 0 when it proves nothing at any factor.
    /// With it, each contact's support `h_i(v_t)` at factor 1 (the next dual program's
    /// weights: Crouzeix, Ferland and Schaible's normalisation, which makes the
    /// iteration converge superlinearly where the plain one crawls).
    pub(crate) fn reach(&self, multipliers: &Multipliers) -> (f64, Vec<f64>) {
        let y = DVector::from_column_slice(&multipliers.wrench);
        let mut v: Vec<[f64; 4]> = (0..self.contacts.len())
            .map(|index| {
                let component = |k: usize| self.grasp.column(3 * index + k).dot(&y);
                let twist = self.contacts[index]
                    .torsion
                    .map_or(0.0, |(_, column)| self.grasp.column(column).dot(&y));
                [component(0), component(1), component(2), twist]
            })
            .collect();
        let mut linear: f64 = (0..6).map(|k| multipliers.wrench[k] * self.wrench[k]).sum();
        for (row, &nu) in self.torque_rows.iter().zip(&multipliers.torque) {
            for component in 0..3 {
                v[row.contact][component] -= nu * row.row[component];
            }
            linear -= if nu > 0.0 {
                nu * row.upper
            } else {
                nu * row.lower
            };
        }
        let mut reach = f64::INFINITY;
        let mut capped = Vec::new();
        let mut supports = Vec::with_capacity(v.len());
        let mut pushes = false;
        for (contact, v) in self.contacts.iter().zip(&v) {
            let support = match contact.inverse_mu {
                Some(inverse_mu) => crate::numeric::stable_norm([
                    v[1] / inverse_mu[0],
                    v[2] / inverse_mu[1],
                    contact
                        .torsion
                        .map_or(0.0, |(inverse_gamma, _)| v[3] / inverse_gamma),
                ]),
                None => 0.0,
            };
            supports.push(support);
            if let Some(limit) = contact.limit {
                capped.push((limit, v[0], support));
            } else if v[0] > 0.0 || v[0].is_nan() || support.is_nan() {
                pushes = true;
            } else if support > 0.0 {
                reach = reach.min(-v[0] / support);
            }
        }
        let margin = |factor: f64| -> f64 {
            linear
                - capped
                    .iter()
                    .map(|&(limit, normal, support)| limit * (normal + factor * support).max(0.0))
                    .sum::<f64>()
        };
        let at_zero = margin(0.0);
        if pushes || at_zero.is_nan() || at_zero <= 0.0 {
            return (0.0, supports);
        }
        if capped.is_empty() || margin(reach.min(f64::MAX)) > 0.0 {
            return (reach, supports);
        }
        // The margin crosses 0 below `reach`: halve onto it from below.
        let (mut low, mut high) = (0.0, reach.min(f64::MAX));
        if !high.is_finite() || high == f64::MAX {
            high = 1.0;
            while margin(high) > 0.0 && high < 1e12 {
                high *= 2.0;
            }
        }
        for _ in 0..80 {
            let middle = 0.5 * (low + high);
            if margin(middle) > 0.0 {
                low = middle;
            } else {
                high = middle;
            }
        }
        (low, supports)
    }
}

/// Weights for the next program from this one's per-contact sizes (normal forces or
/// supports): each over the largest, at least [`WEIGHT_FLOOR`] (a contact that carried
/// nothing must still count), 1 for all when none is usable.
pub(crate) fn normalised_weights(sizes: Vec<f64>) -> Vec<f64> {
    let largest = sizes
        .iter()
        .copied()
        .filter(|size| size.is_finite())
        .fold(0.0, f64::max);
    if largest <= 0.0 {
        return vec![1.0; sizes.len()];
    }
    sizes
        .into_iter()
        .map(|size| {
            let share = size / largest;
            if share.is_finite() {
                share.max(WEIGHT_FLOOR)
            } else {
                1.0
            }
        })
        .collect()
}

/// The least weight of a contact in the next program, relative to the largest.
const WEIGHT_FLOOR: f64 = 1e-3;

fn finite_or_zero(value: f64) -> f64 {
    if value.is_finite() { value } else { 0.0 }
}

/// Runs `program` (tight, then standard tolerances): `Some(Some(x))` solved,
/// `Some(None)` proved empty, `None` neither.
fn solved(
    runner: &mut dyn Runner,
    program: &ConicProgram,
    budget: &Budget,
    solves: &mut u32,
) -> Result<Option<Option<Vec<f64>>>, SolveError> {
    use clarabel::solver::SolverStatus as S;
    let mut empty = false;
    // Standard tolerances first: the answer is only a proposal, its forces put right
    // and checked (or its direction checked) in closed form; tight ones when it stalls.
    for precision in [Precision::Standard, Precision::Tight] {
        *solves += 1;
        let answer = runner.run(ProgramKind::Margin, program, precision, budget)?;
        if answer.is_solved() && answer.x.iter().all(|value| value.is_finite()) {
            return Ok(Some(Some(answer.x)));
        }
        if matches!(
            answer.status,
            S::PrimalInfeasible | S::AlmostPrimalInfeasible
        ) {
            empty = true;
            break;
        }
    }
    Ok(empty.then_some(None))
}

/// A program's rows as they are written: `A` row by row with `b`.
#[derive(Default)]
struct Rows {
    entries: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, entries: Vec<(usize, f64)>, b: f64) {
        let row = self.b.len();
        self.entries.extend(
            entries
                .into_iter()
                .map(|(column, value)| (row, column, value)),
        );
        self.b.push(b);
    }

    fn count(&self) -> usize {
        self.b.len()
    }

    fn program(self, columns: usize, q: Vec<f64>, cones: Vec<Cone>) -> ConicProgram {
        // One entry a position (a torque row and a grasp column may meet twice).
        let mut entries = self.entries;
        entries.sort_by_key(|&(row, column, _)| (row, column));
        let mut merged: Vec<(usize, usize, f64)> = Vec::with_capacity(entries.len());
        for (row, column, value) in entries {
            match merged.last_mut() {
                Some(last) if last.0 == row && last.1 == column => last.2 += value,
                _ => merged.push((row, column, value)),
            }
        }
        ConicProgram {
            p: SparseMatrix {
                nrows: columns,
                ncols: columns,
                entries: Vec::new(),
            },
            q,
            a: SparseMatrix {
                nrows: self.b.len(),
                ncols: columns,
                entries: merged,
            },
            b: self.b,
            cones,
        }
    }
}
