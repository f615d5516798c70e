//! One run of Clarabel on a [`ConicProgram`]: its settings, the sparse matrices it takes
//! and what it hands back.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::program::{Cone, ConicProgram, SparseMatrix};
use crate::budget::{Budget, Interrupted};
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

/// Runs Clarabel on `program`, polling `budget` once per iteration.
pub(super) fn run(
    program: &ConicProgram,
    precision: Precision,
    budget: &Budget,
) -> Result<Answer, SolveError> {
    budget.poll().map_err(SolveError::Stopped)?;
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
    if !budget.is_unlimited() {
        let budget = budget.clone();
        solver.set_termination_callback(move |_info| budget.poll().is_err());
    }
    solver.solve();
    if matches!(solver.solution.status, SolverStatus::CallbackTerminated) {
        return Err(SolveError::Stopped(
            budget.poll().err().unwrap_or(Interrupted::Deadline),
        ));
    }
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

fn to_csc(matrix: &SparseMatrix) -> CscMatrix<f64> {
    csc_where(matrix, |_, _| true)
}

/// Clarabel takes `P` as its upper triangle.
fn to_csc_upper(matrix: &SparseMatrix) -> CscMatrix<f64> {
    csc_where(matrix, |row, column| row <= column)
}

/// The kept non-zeros in column-major order, rows ascending within a column: the layout
/// Clarabel takes.
fn csc_where(matrix: &SparseMatrix, keep: impl Fn(usize, usize) -> bool) -> CscMatrix<f64> {
    let mut entries: Vec<(usize, usize, f64)> = matrix
        .entries
        .iter()
        .copied()
        .filter(|&(row, column, value)| value != 0.0 && keep(row, column))
        .collect();
    entries.sort_unstable_by_key(|&(row, column, _)| (column, row));
    let mut colptr = Vec::with_capacity(matrix.ncols + 1);
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    colptr.push(0);
    let mut next = entries.iter().peekable();
    for column in 0..matrix.ncols {
        while let Some(&&(row, _, value)) = next.peek().filter(|entry| entry.1 == column) {
            rowval.push(row);
            nzval.push(value);
            next.next();
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(matrix.nrows, matrix.ncols, colptr, rowval, nzval)
}
