//! The exact solver's conic programs: the grasp problem written as Clarabel's standard
//! form `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`, row by row, in the units of
//! the grasp's [`Frame`] (forces over its force unit, moments about its centre over force
//! unit times its length).
//!
//! The variables are each contact's local force `(r_n, r_t1, r_t2)` (3 a contact), then
//! the program's extra ones (the closest grasp's wrench error, the margin's multiple),
//! then one torsion `t_i = tau_n / (force unit x length)` per soft finger, last, so that a
//! grasp without soft fingers has exactly the program of before. In these units the
//! torsion enters the moment rows as `n_i t_i`, the objective `total` as `t_i^2` (the
//! `(tau_n / L)^2` of the objective), and the soft-finger cone with the coefficient
//! `gamma / L`.

use nalgebra::{DMatrix, Vector3};

use crate::cone::{Pyramid, SoftPyramid};
use crate::grasp::{contact_frame, unit_torque_rows};
use crate::method::{ContactLaw, FrictionModel, Objective};
use crate::model::Problem;
use crate::scale::Frame;

/// The closest-grasp program adds `regularisation * 1/2 ||x||^2` so that its forces are
/// unique and bounded; small enough not to move the least residual measurably.
const CLOSEST_REGULARISATION: f64 = 1e-12;

/// One cone of the program, in Clarabel's order of rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cone {
    Zero(usize),
    Nonnegative(usize),
    SecondOrder(usize),
}

impl Cone {
    pub fn dimension(&self) -> usize {
        match *self {
            Cone::Zero(rows) | Cone::Nonnegative(rows) | Cone::SecondOrder(rows) => rows,
        }
    }
}

/// A conic program in Clarabel's standard form. Its matrices are sparse (a torque row
/// or a cone row touches one contact's three forces: 256 contacts of 32 joints make a
/// 17,158 x 768 `A` with 52,000 non-zeros, 105 MB dense); tests check the KKT conditions
/// of its solution independently on [`SparseMatrix::to_dense`].
#[derive(Debug, Clone, PartialEq)]
pub struct ConicProgram {
    /// The objective's quadratic part, upper and lower triangles both.
    pub p: SparseMatrix,
    pub q: Vec<f64>,
    pub a: SparseMatrix,
    pub b: Vec<f64>,
    pub cones: Vec<Cone>,
}

/// A sparse matrix as its entries `(row, column, value)`, each position once. `A` keeps
/// structural zeros (an entry of `G` that vanishes for this grasp), so that its pattern
/// depends on the program's shape alone; a cold solve drops them, a [`super::family::Family`]
/// keeps them to reuse one solver across programs of one shape.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseMatrix {
    pub nrows: usize,
    pub ncols: usize,
    pub entries: Vec<(usize, usize, f64)>,
}

impl SparseMatrix {
    fn diagonal(values: impl ExactSizeIterator<Item = f64>) -> SparseMatrix {
        let size = values.len();
        SparseMatrix {
            nrows: size,
            ncols: size,
            entries: values
                .enumerate()
                .filter(|&(_, value)| value != 0.0)
                .map(|(index, value)| (index, index, value))
                .collect(),
        }
    }

    pub fn to_dense(&self) -> DMatrix<f64> {
        let mut dense = DMatrix::zeros(self.nrows, self.ncols);
        for &(row, column, value) in &self.entries {
            dense[(row, column)] = value;
        }
        dense
    }
}

/// The variables after the 3n local forces, which decide the equilibrium rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Extra {
    /// None: `G r = w`.
    None,
    /// The closest program's 6 wrench errors `e`: `G r - e = w`.
    WrenchError,
    /// The margin program's multiple `alpha` of the load: `G r - alpha w = 0`.
    Multiple,
}

/// How the program's parts are laid out; shared by every program.
struct Layout {
    contacts: usize,
    extra: Extra,
    /// How many contacts are soft fingers (a torsion column each, after the rest).
    soft: usize,
}

impl Layout {
    fn of(problem: &Problem, extra: Extra) -> Layout {
        Layout {
            contacts: problem.contacts().len(),
            extra,
            soft: soft_count(problem),
        }
    }

    fn forces(&self) -> usize {
        3 * self.contacts
    }

    /// The columns before the torsions.
    fn translational(&self) -> usize {
        self.forces()
            + match self.extra {
                Extra::None => 0,
                Extra::WrenchError => 6,
                Extra::Multiple => 1,
            }
    }

    fn columns(&self) -> usize {
        self.translational() + self.soft
    }
}

/// How many of `problem`'s contacts are soft fingers.
fn soft_count(problem: &Problem) -> usize {
    problem
        .contacts()
        .iter()
        .filter(|contact| contact.is_soft())
        .count()
}

/// Each contact's torsion column (`None` for a contact that is not soft), for a program
/// of `columns` columns: the soft fingers' are the last ones, in contact order.
fn torsion_columns(problem: &Problem, columns: usize) -> Vec<Option<usize>> {
    let mut next = columns - soft_count(problem);
    problem
        .contacts()
        .iter()
        .map(|contact| {
            contact.is_soft().then(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

pub(crate) fn main_program(
    problem: &Problem,
    objective: Objective,
    law: ContactLaw,
    units: Frame,
) -> ConicProgram {
    let layout = Layout::of(problem, Extra::None);
    let columns = layout.columns();
    let forces = layout.forces();
    // A frictionless contact's tangential forces, held at 0 under a friction model, cost
    // as under `total` (nothing at the optimum, where they vanish): then every column
    // has a curvature of its own or a cone's, and the structured solver's blocks stay
    // well conditioned under `normal` too.
    let held = |column: usize| {
        matches!(law, ContactLaw::Friction(_))
            && problem.contacts()[column / 3].friction().is_frictionless()
    };
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if (column < forces && (column % 3 == 0 || held(column))) || objective == Objective::Total {
            1.0
        } else {
            0.0
        }
    }));
    let q = vec![0.0; columns];
    constrained_program(problem, law, units, &layout, p, q)
}

pub(crate) fn closest_program(problem: &Problem, law: ContactLaw, units: Frame) -> ConicProgram {
    let layout = Layout::of(problem, Extra::WrenchError);
    let columns = layout.columns();
    let forces = layout.forces();
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if column < forces || column >= layout.translational() {
            CLOSEST_REGULARISATION
        } else {
            1.0
        }
    }));
    let q = vec![0.0; columns];
    constrained_program(problem, law, units, &layout, p, q)
}

/// Which end of the held multiples of the load a margin program seeks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Extreme {
    Largest,
    Least,
}

/// The load-margin program: the largest (or least) `alpha >= 0` with `G r = alpha w`
/// for forces inside the friction model and the torque limits, a linear objective
/// `-alpha` (or `alpha`) over the same rows as the main program plus one column. Its last
/// variable is `alpha`; its dual on the equilibrium rows is a Farkas direction for
/// every multiple beyond the optimum (see `quality::load_margin`).
pub(crate) fn margin_program(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
    extreme: Extreme,
) -> ConicProgram {
    let layout = Layout::of(problem, Extra::Multiple);
    let columns = layout.columns();
    let p = SparseMatrix {
        nrows: columns,
        ncols: columns,
        entries: Vec::new(),
    };
    let mut q = vec![0.0; columns];
    q[layout.forces()] = match extreme {
        Extreme::Largest => -1.0,
        Extreme::Least => 1.0,
    };
    constrained_program(
        problem,
        ContactLaw::Friction(friction_model),
        units,
        &layout,
        p,
        q,
    )
}

/// The program with objective `1/2 x^T p x + q^T x` under the equilibrium rows, then the
/// contact law's and the torque rows: what every program shares.
fn constrained_program(
    problem: &Problem,
    law: ContactLaw,
    units: Frame,
    layout: &Layout,
    p: SparseMatrix,
    q: Vec<f64>,
) -> ConicProgram {
    let columns = layout.columns();
    let mut builder = RowBuilder::new(columns, problem.contacts().len());
    equilibrium_rows(&mut builder, problem, units, layout);
    let cones = law_and_torque_rows(&mut builder, problem, law, units, layout);
    let (a, b) = builder.finish();
    ConicProgram { p, q, a, b, cones }
}

/// After the 6 equilibrium rows: one nonnegative cone for the torque limits, then the
/// law's linear rows (the pyramid's faces, or `r_n >= 0` for the two limits), then
/// `alpha >= 0` for the margin program; a zero cone `r_t = 0` for the frictionless limit;
/// one Lorentz cone per contact for the exact friction model. Returns the cones of every
/// row, the equilibrium's included. The torque rows come first after the equilibrium
/// (`exact::multipliers_of` reads their duals there).
fn law_and_torque_rows(
    builder: &mut RowBuilder,
    problem: &Problem,
    law: ContactLaw,
    units: Frame,
    layout: &Layout,
) -> Vec<Cone> {
    let torsion = torsion_columns(problem, layout.columns());
    let mut nonnegative = torque_limit_rows(builder, problem, units);
    // The force limits next (their multipliers at fixed rows: `exact::multipliers_of`).
    nonnegative += limit_rows(builder, problem, units);
    nonnegative += match law {
        ContactLaw::Friction(FrictionModel::Pyramid(sides)) => {
            pyramid_rows(builder, problem, sides, units, &torsion)
                + frictionless_pushing_rows(builder, problem)
        }
        ContactLaw::Friction(FrictionModel::Cone) => frictionless_pushing_rows(builder, problem),
        ContactLaw::Frictionless | ContactLaw::Unlimited => pushing_rows(builder, problem),
    };
    if layout.extra == Extra::Multiple {
        builder.push([(layout.forces(), -1.0)], 0.0);
        nonnegative += 1;
    }
    let mut cones = vec![Cone::Zero(6)];
    if nonnegative > 0 {
        cones.push(Cone::Nonnegative(nonnegative));
    }
    match law {
        ContactLaw::Friction(FrictionModel::Cone) => {
            cones.extend(cone_rows(builder, problem, units, &torsion));
        }
        ContactLaw::Frictionless => {
            cones.push(Cone::Zero(no_slip_rows(builder, problem, &torsion)));
        }
        ContactLaw::Friction(FrictionModel::Pyramid(_)) | ContactLaw::Unlimited => {}
    }
    // A frictionless contact holds no tangential force under any friction model.
    if let ContactLaw::Friction(_) = law {
        let rows = frictionless_no_slip_rows(builder, problem);
        if rows > 0 {
            cones.push(Cone::Zero(rows));
        }
    }
    cones
}

/// Rows of `A` (their non-zero entries) and entries of `b`, appended in cone order.
struct RowBuilder {
    columns: usize,
    entries: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
}

impl RowBuilder {
    /// Room for a grasp of `contacts` contacts: its 6 equilibrium rows (18 entries a
    /// contact), 3 cone rows a contact and a few torque rows (the vectors only grow
    /// beyond; reserved, a 4-contact program is built without reallocating).
    fn new(columns: usize, contacts: usize) -> RowBuilder {
        RowBuilder {
            columns,
            entries: Vec::with_capacity(24 * contacts + 16),
            b: Vec::with_capacity(6 * contacts + 8),
        }
    }

    /// Appends the row whose entries are `(column, value)` (each column once). A zero
    /// value is kept as a structural zero: which entries a row has depends on the
    /// program's shape only, never on the grasp's numbers, so that programs of one shape
    /// share one sparsity pattern ([`super::family::Family`] reuses a solver across them).
    fn push(&mut self, row: impl IntoIterator<Item = (usize, f64)>, rhs: f64) {
        let index = self.b.len();
        for (column, value) in row {
            debug_assert!(column < self.columns);
            self.entries.push((index, column, value));
        }
        self.b.push(rhs);
    }

    fn finish(self) -> (SparseMatrix, Vec<f64>) {
        let a = SparseMatrix {
            nrows: self.b.len(),
            ncols: self.columns,
            entries: self.entries,
        };
        (a, self.b)
    }
}

/// `G r (- e) = w`, or `G r - alpha w = 0`, in the frame's units: force rows over the
/// force unit, moment rows (about the frame's centre) over force unit times length.
fn equilibrium_rows(builder: &mut RowBuilder, problem: &Problem, units: Frame, layout: &Layout) {
    let wrench = units.scaled_wrench(problem.load());
    let mut rows: Vec<Vec<(usize, f64)>> = (0..6)
        .map(|_| Vec::with_capacity(3 * problem.contacts().len() + 1))
        .collect();
    for (index, contact) in problem.contacts().iter().enumerate() {
        let frame = contact_frame(contact);
        let moment_arm = units.arm(&contact.position()).cross_matrix() * frame;
        for row in 0..3 {
            for component in 0..3 {
                rows[row].push((3 * index + component, frame[(row, component)]));
                rows[row + 3].push((3 * index + component, moment_arm[(row, component)]));
            }
        }
    }
    // A soft finger's torsion `t_i` turns the object about its normal: `n_i t_i` in the
    // moment rows (both over force unit times length).
    let torsion = torsion_columns(problem, layout.columns());
    for (contact, column) in problem.contacts().iter().zip(&torsion) {
        if let Some(column) = *column {
            for row in 0..3 {
                rows[row + 3].push((column, contact.normal()[row]));
            }
        }
    }
    let forces = layout.forces();
    for (row, mut entries) in rows.into_iter().enumerate() {
        let rhs = match layout.extra {
            Extra::None => wrench[row],
            Extra::WrenchError => {
                entries.push((forces + row, -1.0));
                wrench[row]
            }
            Extra::Multiple => {
                entries.push((forces, -wrench[row]));
                0.0
            }
        };
        builder.push(entries, rhs);
    }
}

/// `J^T R r <= tau_max` and `-J^T R r <= -tau_min`, each row normalised to unit length.
fn torque_limit_rows(builder: &mut RowBuilder, problem: &Problem, units: Frame) -> usize {
    let mut count = 0;
    for limit in unit_torque_rows(problem) {
        for (sign, bound) in [(1.0, limit.upper), (-1.0, -limit.lower)] {
            let entries = (0..3)
                .map(|component| (3 * limit.contact + component, sign * limit.row[component]));
            builder.push(entries, bound / units.force);
            count += 1;
        }
    }
    count
}

/// The scaled friction rows of one contact: `(c r_n, c r_t1/mu_1, c r_t2/mu_2)` with
/// `c = min(1, mu_1, mu_2)`, which keeps every entry at most 1 in magnitude.
fn friction_coefficients(mu: [f64; 2]) -> [f64; 3] {
    let c = 1.0_f64.min(mu[0]).min(mu[1]);
    [c, c / mu[0], c / mu[1]]
}

/// `-(c r_n, c r_t1/mu_1, c r_t2/mu_2) + s = 0`, `s` in the Lorentz cone (eq. 4); for a
/// soft finger `-(c r_n, c r_t1/mu_1, c r_t2/mu_2, c t/g) + s = 0` with `g = gamma / L`
/// (the torsion's coefficient in the frame's units) and `c = min(1, mu_1, mu_2, g)`, a
/// 4-dimensional Lorentz cone; none for a frictionless contact (its rows are linear).
/// Returns the cones, in contact order.
fn cone_rows(
    builder: &mut RowBuilder,
    problem: &Problem,
    units: Frame,
    torsion: &[Option<usize>],
) -> Vec<Cone> {
    let mut cones = Vec::with_capacity(problem.contacts().len());
    for (index, contact) in problem.contacts().iter().enumerate() {
        let mu = contact.friction().mu();
        if contact.friction().is_frictionless() {
            continue;
        }
        match torsion[index] {
            None => {
                let coefficients = friction_coefficients(mu);
                for (component, coefficient) in coefficients.iter().enumerate() {
                    builder.push([(3 * index + component, -coefficient)], 0.0);
                }
                cones.push(Cone::SecondOrder(3));
            }
            Some(column) => {
                let g = contact.torsional_friction() / units.length;
                let c = 1.0_f64.min(mu[0]).min(mu[1]).min(g);
                for (component, coefficient) in [c, c / mu[0], c / mu[1]].iter().enumerate() {
                    builder.push([(3 * index + component, -coefficient)], 0.0);
                }
                builder.push([(column, -c / g)], 0.0);
                cones.push(Cone::SecondOrder(4));
            }
        }
    }
    cones
}

/// `r_n <= F / force unit` for every contact with a `max_normal_force`.
fn limit_rows(builder: &mut RowBuilder, problem: &Problem, units: Frame) -> usize {
    let mut count = 0;
    for (index, contact) in problem.contacts().iter().enumerate() {
        if let Some(max) = contact.max_normal_force() {
            builder.push([(3 * index, 1.0)], max / units.force);
            count += 1;
        }
    }
    count
}

/// `-r_n <= 0` for every contact: the fingers push, the limits' only friction-free row.
fn pushing_rows(builder: &mut RowBuilder, problem: &Problem) -> usize {
    for index in 0..problem.contacts().len() {
        builder.push([(3 * index, -1.0)], 0.0);
    }
    problem.contacts().len()
}

/// `-r_n <= 0` for every frictionless contact (under a friction model, which gives the
/// others their cone or pyramid).
fn frictionless_pushing_rows(builder: &mut RowBuilder, problem: &Problem) -> usize {
    let mut count = 0;
    for (index, contact) in problem.contacts().iter().enumerate() {
        if contact.friction().is_frictionless() {
            builder.push([(3 * index, -1.0)], 0.0);
            count += 1;
        }
    }
    count
}

/// `r_t1 = r_t2 = 0` for every frictionless contact (under a friction model).
fn frictionless_no_slip_rows(builder: &mut RowBuilder, problem: &Problem) -> usize {
    let mut count = 0;
    for (index, contact) in problem.contacts().iter().enumerate() {
        if contact.friction().is_frictionless() {
            for component in 1..3 {
                builder.push([(3 * index + component, 1.0)], 0.0);
            }
            count += 2;
        }
    }
    count
}

/// `r_t1 = r_t2 = 0` for every contact, and `t = 0` for every soft finger (a zero cone):
/// no friction at all.
fn no_slip_rows(builder: &mut RowBuilder, problem: &Problem, torsion: &[Option<usize>]) -> usize {
    for index in 0..problem.contacts().len() {
        for component in 1..3 {
            builder.push([(3 * index + component, 1.0)], 0.0);
        }
    }
    let mut rows = 2 * problem.contacts().len();
    for column in torsion.iter().flatten() {
        builder.push([(*column, 1.0)], 0.0);
        rows += 1;
    }
    rows
}

/// The faces of the pyramid inscribed in each (scaled) cone ([`Pyramid::faces`]), in the
/// scaled variables of the cone rows (`friction_coefficients`).
/// A soft finger gets the faces of the bipyramid inscribed in its cone
/// ([`SoftPyramid::faces`]); a frictionless contact none (its rows are the pushing and
/// no-slip ones).
fn pyramid_rows(
    builder: &mut RowBuilder,
    problem: &Problem,
    sides: u32,
    units: Frame,
    torsion: &[Option<usize>],
) -> usize {
    let mut count = 0;
    for (index, contact) in problem.contacts().iter().enumerate() {
        let mu = contact.friction().mu();
        if contact.friction().is_frictionless() {
            continue;
        }
        if let Some(column) = torsion[index] {
            let g = contact.torsional_friction() / units.length;
            let c = 1.0_f64.min(mu[0]).min(mu[1]).min(g);
            for [cos_half, cos, sin, sign] in SoftPyramid::new(mu, g, sides).faces() {
                let entries = [
                    (3 * index, -cos_half * c),
                    (3 * index + 1, cos * c / mu[0]),
                    (3 * index + 2, sin * c / mu[1]),
                    (column, sign * cos_half * c / g),
                ];
                builder.push(entries, 0.0);
                count += 1;
            }
            continue;
        }
        let [c, c_1, c_2] = friction_coefficients(mu);
        for [cos_half, cos, sin] in Pyramid::new(mu, sides).faces() {
            let entries = [
                (3 * index, -cos_half * c),
                (3 * index + 1, cos * c_1),
                (3 * index + 2, sin * c_2),
            ];
            builder.push(entries, 0.0);
            count += 1;
        }
    }
    count
}

/// The world forces of the program's variables `x` (the first 3n: local forces, scaled).
pub(crate) fn world_forces(problem: &Problem, x: &[f64], units: Frame) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .enumerate()
        .map(|(index, contact)| {
            let local = [x[3 * index], x[3 * index + 1], x[3 * index + 2]];
            contact.world_force(local) * units.force
        })
        .collect()
}

/// Each contact's torsion `tau_n` of the program's variables `x` (0 for a contact that
/// is not soft): the last columns, over the frame's force unit times its length.
pub(crate) fn torsions(problem: &Problem, x: &[f64], units: Frame) -> Vec<f64> {
    if soft_count(problem) == 0 || x.len() < soft_count(problem) {
        return Vec::new();
    }
    torsion_columns(problem, x.len())
        .iter()
        .map(|column| column.map_or(0.0, |column| x[column] * units.force * units.length))
        .collect()
}
