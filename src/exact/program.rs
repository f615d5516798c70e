//! The exact solver's conic programs: the grasp problem written as Clarabel's standard
//! form `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`, row by row, in the units of
//! the grasp's [`Frame`] (forces over its force unit, moments about its centre over force
//! unit times its length).

use nalgebra::{DMatrix, Vector3};

use crate::grasp::{contact_frame, unit_torque_rows};
use crate::method::{FrictionModel, Objective};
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

/// A sparse matrix as its non-zero entries `(row, column, value)`, each position once.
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

/// How the program's parts are laid out; shared by the main and the closest program.
pub(super) struct Layout {
    contacts: usize,
    /// Extra variables after the 3n forces (the closest program's 6 wrench errors).
    extra: usize,
}

impl Layout {
    fn columns(&self) -> usize {
        3 * self.contacts + self.extra
    }
}

pub(super) fn main_program(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    units: Frame,
) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: 0,
    };
    let columns = layout.columns();
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if column % 3 == 0 || objective == Objective::Total {
            1.0
        } else {
            0.0
        }
    }));
    constrained_program(problem, friction_model, units, &layout, p)
}

pub(super) fn closest_program(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: 6,
    };
    let columns = layout.columns();
    let forces = 3 * layout.contacts;
    let p = SparseMatrix::diagonal((0..columns).map(|column| {
        if column < forces {
            CLOSEST_REGULARISATION
        } else {
            1.0
        }
    }));
    constrained_program(problem, friction_model, units, &layout, p)
}

/// The program with objective `1/2 x^T p x` under the equilibrium rows, then the
/// friction and torque rows: what the main and the closest-grasp programs share.
fn constrained_program(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
    layout: &Layout,
    p: SparseMatrix,
) -> ConicProgram {
    let columns = layout.columns();
    let mut builder = RowBuilder::new(columns);
    equilibrium_rows(&mut builder, problem, units, layout);
    let cones = friction_and_torque_rows(&mut builder, problem, friction_model, units);
    let (a, b) = builder.finish();
    ConicProgram {
        p,
        q: vec![0.0; columns],
        a,
        b,
        cones,
    }
}

/// After the 6 equilibrium rows: the torque limits and pyramid faces (one nonnegative
/// cone), then one Lorentz cone per contact for the exact friction model. Returns the
/// cones of every row, the equilibrium's included.
fn friction_and_torque_rows(
    builder: &mut RowBuilder,
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
) -> Vec<Cone> {
    let torque_rows = torque_limit_rows(builder, problem, units);
    let pyramid_rows = match friction_model {
        FrictionModel::Pyramid(sides) => pyramid_rows(builder, problem, sides),
        FrictionModel::Cone => 0,
    };
    let mut cones = vec![Cone::Zero(6)];
    if torque_rows + pyramid_rows > 0 {
        cones.push(Cone::Nonnegative(torque_rows + pyramid_rows));
    }
    if friction_model == FrictionModel::Cone {
        cone_rows(builder, problem);
        cones.extend((0..problem.contacts().len()).map(|_| Cone::SecondOrder(3)));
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
    fn new(columns: usize) -> RowBuilder {
        RowBuilder {
            columns,
            entries: Vec::new(),
            b: Vec::new(),
        }
    }

    /// Appends the row whose entries are `(column, value)` (each column once; zeros are
    /// left out).
    fn push(&mut self, row: impl IntoIterator<Item = (usize, f64)>, rhs: f64) {
        let index = self.b.len();
        for (column, value) in row {
            debug_assert!(column < self.columns);
            if value != 0.0 {
                self.entries.push((index, column, value));
            }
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

/// `G r (- e) = w` in the frame's units: force rows over the force unit, moment rows
/// (about the frame's centre) over force unit times length. With `layout.extra == 6` the
/// wrench error `e` joins each row.
fn equilibrium_rows(builder: &mut RowBuilder, problem: &Problem, units: Frame, layout: &Layout) {
    let wrench = units.scaled_wrench(problem.load());
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); 6];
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
    for (row, mut entries) in rows.into_iter().enumerate() {
        if layout.extra == 6 {
            entries.push((3 * layout.contacts + row, -1.0));
        }
        builder.push(entries, wrench[row]);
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

/// The faces of the pyramid inscribed in each (scaled) cone: its `sides` vertices lie on
/// the cone, so every face `cos(theta) u + sin(theta) v <= cos(pi/sides) r_n`, with
/// `(u, v) = (r_t1/mu_1, r_t2/mu_2)` and `theta` the face's mid-angle, cuts inside it.
fn pyramid_rows(builder: &mut RowBuilder, problem: &Problem, sides: u32) -> usize {
    let half_angle = std::f64::consts::PI / f64::from(sides);
    for (index, contact) in problem.contacts().iter().enumerate() {
        let [c, c_1, c_2] = friction_coefficients(contact.friction().mu());
        for face in 0..sides {
            let theta = half_angle * (2.0 * f64::from(face) + 1.0);
            let entries = [
                (3 * index, -half_angle.cos() * c),
                (3 * index + 1, theta.cos() * c_1),
                (3 * index + 2, theta.sin() * c_2),
            ];
            builder.push(entries, 0.0);
        }
    }
    problem.contacts().len() * sides as usize
}

/// The world forces of the program's variables `x` (the first 3n: local forces, scaled).
pub(super) fn world_forces(problem: &Problem, x: &[f64], units: Frame) -> Vec<Vector3<f64>> {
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
