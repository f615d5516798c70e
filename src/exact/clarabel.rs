//! One run of Clarabel on a [`ConicProgram`]: its settings, the sparse matrices it takes
//! and what it hands back.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use super::program::{Cone, ConicProgram};
use crate::error::SolveError;

/// Clarabel's tolerances: tight first, standard when a tight solve fails our checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Precision {
    /// Tight, so that answers land well inside our 1e-9 relative tolerance.
    Tight,
    /// Clarabel's defaults (1e-8), for the rare program on which it stalls when tight.
    Standard,
}

impl Cone {
    fn to_clarabel(self) -> SupportedConeT<f64> {
        match self {
            Cone::Zero(rows) => SupportedConeT::ZeroConeT(rows),
            Cone::Nonnegative(rows) => SupportedConeT::NonnegativeConeT(rows),
            Cone::SecondOrder(rows) => SupportedConeT::SecondOrderConeT(rows),
        }
    }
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
pub(super) struct Answer {
    pub(super) status: SolverStatus,
    pub(super) x: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) iterations: u64,
    pub(super) solver_seconds: f64,
}

impl Answer {
    /// Solved, at full or reduced accuracy; our own checks judge the rest.
    pub(super) fn is_solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// Runs Clarabel on `program`.
pub(super) fn run(program: &ConicProgram, precision: Precision) -> Result<Answer, SolveError> {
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
