//! The exact solver's conic programs: the grasp problem written as Clarabel's standard
//! form `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`, row by row, in the units of
//! the grasp's [`Frame`] (forces over its force unit, moments about its centre over force
//! unit times its length).

use nalgebra::{DMatrix, Vector3};

use crate::cone::Pyramid;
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
/// depends on the program's shape alone; a cold solve drops them, a [`super::Family`]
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
}

impl Layout {
    fn forces(&self) -> usize {
        3 * self.contacts
    }

    fn columns(&self) -> usize {
        self.forces()
            + match self.extra {
                Extra::None => 0,
                Extra::WrenchError => 6,
                Extra::Multiple => 1,
            }
    }
}

pub(crate) fn main_program(
    problem: &Problem,
    objective: Objective,
    law: ContactLaw,
    units: Frame,
) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: Extra::None,
    };
    let columns = layout.columns();
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if column % 3 == 0 || objective == Objective::Total {
            1.0
        } else {
            0.0
        }
    }));
    let q = vec![0.0; columns];
    constrained_program(problem, law, units, &layout, p, q)
}

pub(crate) fn closest_program(problem: &Problem, law: ContactLaw, units: Frame) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: Extra::WrenchError,
    };
    let columns = layout.columns();
    let forces = layout.forces();
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if column < forces {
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
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: Extra::Multiple,
    };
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
    let mut nonnegative = torque_limit_rows(builder, problem, units);
    nonnegative += match law {
        ContactLaw::Friction(FrictionModel::Pyramid(sides)) => {
            pyramid_rows(builder, problem, sides)
        }
        ContactLaw::Friction(FrictionModel::Cone) => 0,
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
            cone_rows(builder, problem);
            cones.extend((0..problem.contacts().len()).map(|_| Cone::SecondOrder(3)));
        }
        ContactLaw::Frictionless => {
            cones.push(Cone::Zero(no_slip_rows(builder, problem)));
        }
        ContactLaw::Friction(FrictionModel::Pyramid(_)) | ContactLaw::Unlimited => {}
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
    /// share one sparsity pattern ([`super::Family`] reuses a solver across them).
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

/// `-(c r_n, c r_t1/mu_1, c r_t2/mu_2) + s = 0`, `s` in the Lorentz cone (eq. 4).
fn cone_rows(builder: &mut RowBuilder, problem: &Problem) {
    for (index, contact) in problem.contacts().iter().enumerate() {
        let coefficients = friction_coefficients(contact.friction().mu());
        for (component, coefficient) in coefficients.iter().enumerate() {
            builder.push([(3 * index + component, -coefficient)], 0.0);
        }
    }
}

/// `-r_n <= 0` for every contact: the fingers push, the limits' only friction-free row.
fn pushing_rows(builder: &mut RowBuilder, problem: &Problem) -> usize {
    for index in 0..problem.contacts().len() {
        builder.push([(3 * index, -1.0)], 0.0);
    }
    problem.contacts().len()
}

/// `r_t1 = r_t2 = 0` for every contact (a zero cone): no friction at all.
fn no_slip_rows(builder: &mut RowBuilder, problem: &Problem) -> usize {
    for index in 0..problem.contacts().len() {
        for component in 1..3 {
            builder.push([(3 * index + component, 1.0)], 0.0);
        }
    }
    2 * problem.contacts().len()
}

/// The faces of the pyramid inscribed in each (scaled) cone ([`Pyramid::faces`]), in the
/// scaled variables of the cone rows (`friction_coefficients`).
fn pyramid_rows(builder: &mut RowBuilder, problem: &Problem, sides: u32) -> usize {
    for (index, contact) in problem.contacts().iter().enumerate() {
        let mu = contact.friction().mu();
        let [c, c_1, c_2] = friction_coefficients(mu);
        for [cos_half, cos, sin] in Pyramid::new(mu, sides).faces() {
            let entries = [
                (3 * index, -cos_half * c),
                (3 * index + 1, cos * c_1),
                (3 * index + 2, sin * c_2),
            ];
            builder.push(entries, 0.0);
        }
    }
    problem.contacts().len() * sides as usize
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
