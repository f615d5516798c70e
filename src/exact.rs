//! The exact solver: the grasp problem as a second-order cone program solved by Clarabel,
//! which certifies the optimum or proves infeasibility.
//!
//! Clarabel solves `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K`. Our `x` is the
//! stacked local contact forces `r` (eq. 7) in scaled units: forces are divided by a
//! force scale and moments by a length scale, so that the program is well conditioned
//! whatever units the client uses. The cones, in order:
//! - a zero cone of 6 rows for the equilibrium `G r = w` (eq. 1);
//! - a nonnegative cone for the joint-torque limits `tau_min <= J^T f <= tau_max` (eq. 2)
//!   and, for the pyramid model, the pyramid's faces;
//! - one 3-dimensional second-order cone per contact for the friction law (eq. 4):
//!   `(r_n, r_t1/mu_1, r_t2/mu_2)` in the Lorentz cone. The orthotropic cone is the
//!   isotropic one with the tangential rows scaled, as eq. 4 is written.
//!
//! When the program is infeasible, a second program finds the closest grasp: the least
//! unbalanced wrench `||G r - w||` over forces inside the cones and torque limits.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, Vector3};

use crate::check::{Scales, saturated, stable_norm};
use crate::error::SolveError;
use crate::grasp::{grasp_matrix, unit_torque_rows};
use crate::model::Problem;
use crate::request::{FrictionModel, Method, Objective};
use crate::scale::Units;
use crate::solution::{Closest, ContactForce, Evidence, Solution, Status};

/// The closest-grasp program adds `regularisation * 1/2 ||x||^2` so that its forces are
/// unique and bounded; small enough not to move the least residual measurably.
const CLOSEST_REGULARISATION: f64 = 1e-9;
/// A closest residual above this fraction of the wrench scale proves infeasibility
/// beyond numerical noise.
const INFEASIBLE_RELATIVE_RESIDUAL: f64 = 1e-7;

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

    fn to_clarabel(self) -> SupportedConeT<f64> {
        match self {
            Cone::Zero(rows) => SupportedConeT::ZeroConeT(rows),
            Cone::Nonnegative(rows) => SupportedConeT::NonnegativeConeT(rows),
            Cone::SecondOrder(rows) => SupportedConeT::SecondOrderConeT(rows),
        }
    }
}

/// A conic program in Clarabel's standard form, kept dense (the programs are small) so
/// that tests can check the KKT conditions of its solution independently.
#[derive(Debug, Clone, PartialEq)]
pub struct ConicProgram {
    pub p: DMatrix<f64>,
    pub q: Vec<f64>,
    pub a: DMatrix<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<Cone>,
}

/// Clarabel's primal-dual answer to a [`ConicProgram`]: the evidence of optimality.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    pub program: ConicProgram,
    pub status: String,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    /// The force unit of `x`: world forces are `force_unit` times the scaled ones.
    pub force_unit: f64,
    /// Clarabel's own solve time, in seconds (for measuring our overhead around it).
    pub solver_seconds: f64,
}

/// How the program's parts are laid out; shared by the main and the closest program.
struct Layout {
    contacts: usize,
    /// Extra variables after the 3n forces (the closest program's 6 wrench errors).
    extra: usize,
}

impl Layout {
    fn columns(&self) -> usize {
        3 * self.contacts + self.extra
    }
}

/// Solves `problem` exactly for `objective` under `friction_model`.
pub fn solve(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> Result<Solution, SolveError> {
    solve_certified(problem, objective, friction_model).map(|(solution, _)| solution)
}

/// As [`solve`], also returning the primal-dual certificate of the main program.
pub fn solve_certified(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> Result<(Solution, Certificate), SolveError> {
    let started = Instant::now();
    let units = Units::overflow_safe(problem);
    let program = main_program(problem, objective, friction_model, units);
    let mut chosen = attempt(problem, &program, units, Precision::Tight)?;
    if !chosen.accepted() {
        // Clarabel sometimes stalls short of the tight tolerances and hands back a
        // reduced-accuracy iterate; a second solve at its standard tolerances then
        // usually lands on an answer that passes our checks.
        let retry = attempt(problem, &program, units, Precision::Standard)?;
        if retry.accepted() {
            chosen = retry;
        }
    }
    let accepted = chosen.accepted();
    let Attempt { answer, evidence } = chosen;
    let mut solution = Solution {
        status: Status::Optimal,
        method: Method::Exact,
        objective,
        encoding: None,
        contacts: evidence.contacts,
        norm: evidence.norm,
        normal_norm: evidence.normal_norm,
        residuals: evidence.residuals,
        feasible: evidence.feasible,
        iterations: Some(answer.iterations),
        generations: None,
        evaluations: None,
        elapsed_us: 0,
        closest: None,
        optimum: None,
        detail: None,
    };
    let solver_status = format!("{:?}", answer.status);
    if !accepted {
        let closest = closest_grasp(problem, friction_model, units)?;
        classify_unsolved(&mut solution, problem, &solver_status, closest);
    }
    solution.elapsed_us = elapsed_us(started);
    let certificate = Certificate {
        program,
        status: solver_status,
        x: answer.x,
        s: answer.s,
        z: answer.z,
        force_unit: units.force,
        solver_seconds: answer.solver_seconds,
    };
    Ok((solution, certificate))
}

/// An interior-point answer can end a hair outside a cone (about 1e-10 of the force
/// scale). Raising each such normal force by its cone excess puts it on the cone, at the
/// price of an equilibrium error of the same hair; the caller keeps the result only if
/// every residual is then within tolerance.
fn push_into_cones(problem: &Problem, forces: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(contact, force)| {
            force + contact.normal() * crate::check::cone_excess(contact, force)
        })
        .collect()
}

/// Whether all-zero forces are a valid grasp: a zero load, and joint limits that allow
/// zero torque.
fn zero_force_is_optimal(problem: &Problem) -> bool {
    let no_load = problem.load().balancing_wrench().iter().all(|&w| w == 0.0);
    let limits_allow_zero = problem
        .contacts()
        .iter()
        .filter_map(|c| c.joints())
        .all(|joints| {
            joints.torque_min().iter().all(|&min| min <= 0.0)
                && joints.torque_max().iter().all(|&max| max >= 0.0)
        });
    no_load && limits_allow_zero
}

/// Clarabel's tolerances: tight first, standard when a tight solve fails our checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Precision {
    /// Tight, so that answers land well inside our 1e-9 relative tolerance.
    Tight,
    /// Clarabel's defaults (1e-8), for the rare program on which it stalls when tight.
    Standard,
}

/// One solve of the main program: Clarabel's answer and the evidence of its (possibly
/// cone-polished) forces.
struct Attempt {
    answer: Answer,
    evidence: Evidence,
}

impl Attempt {
    /// Clarabel called it solved and its forces pass our residual checks.
    fn accepted(&self) -> bool {
        self.answer.is_solved() && self.evidence.feasible
    }
}

fn attempt(
    problem: &Problem,
    program: &ConicProgram,
    units: Units,
    precision: Precision,
) -> Result<Attempt, SolveError> {
    let answer = run(program, precision)?;
    let forces = if zero_force_is_optimal(problem) {
        // Nothing to balance and nothing forcing a finger to push: the objective is
        // non-negative and zero forces reach it, exactly. The interior-point answer
        // would be zero only to its tolerance, which no relative check can judge.
        vec![Vector3::zeros(); problem.contacts().len()]
    } else {
        world_forces(problem, &answer.x, units)
    };
    let mut evidence = Evidence::of(problem, &forces);
    if answer.is_solved() && !evidence.feasible {
        let polished = push_into_cones(problem, &forces);
        let polished_evidence = Evidence::of(problem, &polished);
        if polished_evidence.feasible {
            evidence = polished_evidence;
        }
    }
    Ok(Attempt { answer, evidence })
}

/// Decides what an unsolved (or solved but unverified) main program means, given the
/// closest grasp: a residual clearly above noise proves infeasibility; otherwise the
/// conic solver merely failed to certify, which is reported as `inaccurate`.
fn classify_unsolved(
    solution: &mut Solution,
    problem: &Problem,
    solver_status: &str,
    closest: Option<Closest>,
) {
    let Some(closest) = closest else {
        solution.status = Status::Infeasible;
        solution.contacts.clear();
        solution.feasible = false;
        solution.detail =
            Some("no force inside the friction cones satisfies the joint torque limits".to_owned());
        return;
    };
    let forces: Vec<Vector3<f64>> = closest.contacts.iter().map(ContactForce::world).collect();
    let scales = Scales::of(problem, &forces);
    if closest.residual > INFEASIBLE_RELATIVE_RESIDUAL * scales.wrench {
        let evidence = Evidence::of(problem, &forces);
        solution.status = Status::Infeasible;
        solution.contacts.clear();
        solution.norm = evidence.norm;
        solution.normal_norm = evidence.normal_norm;
        solution.residuals = evidence.residuals;
        solution.feasible = false;
        solution.closest = Some(closest);
        solution.detail = Some(
            "no grasp inside the friction cones and torque limits balances the load; \
             norms and residuals describe the closest grasp"
                .to_owned(),
        );
    } else {
        solution.status = Status::Inaccurate;
        solution.detail = Some(format!(
            "the conic solver ended with status {solver_status} and its answer did not pass \
             the residual checks, yet a grasp within {:.1e} of balance exists",
            closest.residual
        ));
    }
}

/// The least-unbalanced grasp inside the friction model and torque limits, or `None`
/// when the torque limits admit no force inside the friction model at all.
fn closest_grasp(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Units,
) -> Result<Option<Closest>, SolveError> {
    let program = closest_program(problem, friction_model, units);
    let answer = run(&program, Precision::Tight)?;
    if !answer.is_solved() {
        return Ok(None);
    }
    let forces = world_forces(problem, &answer.x, units);
    let produced = crate::grasp::wrench_of(problem, &forces);
    let wanted = problem.load().balancing_wrench();
    let mut wrench = [0.0; 6];
    for row in 0..6 {
        wrench[row] = saturated(produced[row] - wanted[row]);
    }
    let residual = saturated(stable_norm(wrench.iter().copied()));
    Ok(Some(Closest {
        residual,
        wrench,
        contacts: ContactForce::from_world(problem, &forces),
    }))
}

fn main_program(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    units: Units,
) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: 0,
    };
    let columns = layout.columns();
    let mut p = DMatrix::zeros(columns, columns);
    for contact in 0..layout.contacts {
        p[(3 * contact, 3 * contact)] = 1.0;
        if objective == Objective::Total {
            p[(3 * contact + 1, 3 * contact + 1)] = 1.0;
            p[(3 * contact + 2, 3 * contact + 2)] = 1.0;
        }
    }
    constrained_program(problem, friction_model, units, &layout, p)
}

fn closest_program(problem: &Problem, friction_model: FrictionModel, units: Units) -> ConicProgram {
    let layout = Layout {
        contacts: problem.contacts().len(),
        extra: 6,
    };
    let columns = layout.columns();
    let forces = 3 * layout.contacts;
    let mut p = DMatrix::zeros(columns, columns);
    for column in 0..columns {
        p[(column, column)] = if column < forces {
            CLOSEST_REGULARISATION
        } else {
            1.0
        };
    }
    constrained_program(problem, friction_model, units, &layout, p)
}

/// The program with objective `1/2 x^T p x` under the equilibrium rows, then the
/// friction and torque rows: what the main and the closest-grasp programs share.
fn constrained_program(
    problem: &Problem,
    friction_model: FrictionModel,
    units: Units,
    layout: &Layout,
    p: DMatrix<f64>,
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
    units: Units,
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

/// Rows of `A` and entries of `b`, appended in cone order.
struct RowBuilder {
    columns: usize,
    rows: Vec<Vec<f64>>,
    b: Vec<f64>,
}

impl RowBuilder {
    fn new(columns: usize) -> RowBuilder {
        RowBuilder {
            columns,
            rows: Vec::new(),
            b: Vec::new(),
        }
    }

    fn push(&mut self, row: Vec<f64>, rhs: f64) {
        debug_assert_eq!(row.len(), self.columns);
        self.rows.push(row);
        self.b.push(rhs);
    }

    fn zero_row(&self) -> Vec<f64> {
        vec![0.0; self.columns]
    }

    fn finish(self) -> (DMatrix<f64>, Vec<f64>) {
        let a = DMatrix::from_fn(self.rows.len(), self.columns, |row, column| {
            self.rows[row][column]
        });
        (a, self.b)
    }
}

/// `G r (- e) = w` in scaled units: force rows over the force unit, moment rows over
/// force times length. With `layout.extra == 6` the wrench error `e` joins each row.
fn equilibrium_rows(builder: &mut RowBuilder, problem: &Problem, units: Units, layout: &Layout) {
    let grasp = grasp_matrix(problem);
    let wrench = problem.load().balancing_wrench();
    for row in 0..6 {
        let length = if row < 3 { 1.0 } else { units.length };
        let mut entries = builder.zero_row();
        for column in 0..grasp.ncols() {
            entries[column] = grasp[(row, column)] / length;
        }
        if layout.extra == 6 {
            entries[3 * layout.contacts + row] = -1.0;
        }
        builder.push(entries, wrench[row] / (units.force * length));
    }
}

/// `J^T R r <= tau_max` and `-J^T R r <= -tau_min`, each row normalised to unit length.
fn torque_limit_rows(builder: &mut RowBuilder, problem: &Problem, units: Units) -> usize {
    let mut count = 0;
    for limit in unit_torque_rows(problem) {
        for (sign, bound) in [(1.0, limit.upper), (-1.0, -limit.lower)] {
            let mut entries = builder.zero_row();
            for component in 0..3 {
                entries[3 * limit.contact + component] = sign * limit.row[component];
            }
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
            let mut entries = builder.zero_row();
            entries[3 * index + component] = -coefficient;
            builder.push(entries, 0.0);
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
            let mut entries = builder.zero_row();
            entries[3 * index] = -half_angle.cos() * c;
            entries[3 * index + 1] = theta.cos() * c_1;
            entries[3 * index + 2] = theta.sin() * c_2;
            builder.push(entries, 0.0);
        }
    }
    problem.contacts().len() * sides as usize
}

fn world_forces(problem: &Problem, x: &[f64], units: Units) -> Vec<Vector3<f64>> {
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

fn settings(precision: Precision) -> DefaultSettings<f64> {
    let mut builder = DefaultSettingsBuilder::default();
    builder.verbose(false).max_iter(200);
    if precision == Precision::Tight {
        builder
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .tol_ktratio(1e-9);
    }
    builder.build().expect("the solver settings are valid")
}

/// What one Clarabel run returns.
struct Answer {
    status: SolverStatus,
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    iterations: u64,
    solver_seconds: f64,
}

impl Answer {
    /// Solved, at full or reduced accuracy; our own checks judge the rest.
    fn is_solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// Runs Clarabel on `program`.
fn run(program: &ConicProgram, precision: Precision) -> Result<Answer, SolveError> {
    let p = to_csc_upper(&program.p);
    let a = to_csc(&program.a);
    let cones: Vec<_> = program
        .cones
        .iter()
        .map(|cone| cone.to_clarabel())
        .collect();
    let mut solver =
        DefaultSolver::new(&p, &program.q, &a, &program.b, &cones, settings(precision))
            .map_err(|error| SolveError::Solver(format!("{error:?}")))?;
    solver.solve();
    let solution = &mut solver.solution;
    Ok(Answer {
        status: solution.status,
        x: std::mem::take(&mut solution.x),
        s: std::mem::take(&mut solution.s),
        z: std::mem::take(&mut solution.z),
        iterations: u64::from(solution.iterations),
        solver_seconds: solution.solve_time,
    })
}

fn to_csc(matrix: &DMatrix<f64>) -> CscMatrix<f64> {
    csc_where(matrix, |_, _| true)
}

/// Clarabel takes `P` as its upper triangle.
fn to_csc_upper(matrix: &DMatrix<f64>) -> CscMatrix<f64> {
    csc_where(matrix, |row, column| row <= column)
}

fn csc_where(matrix: &DMatrix<f64>, keep: impl Fn(usize, usize) -> bool) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(matrix.ncols() + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for column in 0..matrix.ncols() {
        for row in 0..matrix.nrows() {
            let value = matrix[(row, column)];
            if value != 0.0 && keep(row, column) {
                rowval.push(row);
                nzval.push(value);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(matrix.nrows(), matrix.ncols(), colptr, rowval, nzval)
}

fn elapsed_us(started: Instant) -> u64 {
    u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX)
}
