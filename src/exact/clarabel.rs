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
pub(crate) enum Precision {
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
    settings_for(precision, false)
}

/// The settings of a run; `kept` for a solver whose data are updated between solves,
/// which Clarabel allows only without its presolve and with structural zeros kept
/// (neither changes our programs: they have no infinite bounds, and a cold solve drops
/// its zeros before Clarabel sees them).
pub(super) fn settings_for(precision: Precision, kept: bool) -> DefaultSettings<f64> {
    let mut builder = DefaultSettingsBuilder::default();
    builder.verbose(false).max_iter(200);
    if kept {
        builder.presolve_enable(false).input_sparse_dropzeros(false);
    }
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
pub(crate) struct Answer {
    pub(crate) status: SolverStatus,
    pub(crate) x: Vec<f64>,
    pub(crate) s: Vec<f64>,
    pub(crate) z: Vec<f64>,
    pub(crate) iterations: u64,
    pub(crate) solver_seconds: f64,
}

impl Answer {
    /// Solved, at full or reduced accuracy; our own checks judge the rest.
    pub(crate) fn is_solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// Which program a run solves. A [`super::family::Family`] keeps one solver per kind and
/// precision, so that a sequence alternating main and closest-grasp solves (a bisection
/// crossing the feasibility boundary) reuses both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ProgramKind {
    Main,
    Closest,
    Margin,
    Limit,
    LimitClosest,
}

/// Runs conic programs: [`Cold`] builds a solver for every run, [`super::family::Family`] keeps
/// them and updates their data.
pub(crate) trait Runner {
    fn run(
        &mut self,
        kind: ProgramKind,
        program: &ConicProgram,
        precision: Precision,
        budget: &Budget,
    ) -> Result<Answer, SolveError>;

    /// Whether a certified solve on this runner first tries Newton steps on the dual
    /// from the least-norm multipliers (`super::stages::certified_from`): the structured path's
    /// first step, not Clarabel's (the reference stays Clarabel's alone).
    fn newton_first(&self) -> bool {
        false
    }
}

/// A new Clarabel solver for every run: the one-off solve.
pub(crate) struct Cold;

impl Runner for Cold {
    fn run(
        &mut self,
        _kind: ProgramKind,
        program: &ConicProgram,
        precision: Precision,
        budget: &Budget,
    ) -> Result<Answer, SolveError> {
        run(program, precision, budget)
    }
}

/// Runs Clarabel on `program`, polling `budget` once per iteration.
pub(super) fn run(
    program: &ConicProgram,
    precision: Precision,
    budget: &Budget,
) -> Result<Answer, SolveError> {
    budget.poll().map_err(SolveError::Stopped)?;
    let p = to_csc_upper(&program.p, Zeros::Drop);
    let a = to_csc(&program.a, Zeros::Drop);
    let mut solver = new_solver(program, &p, &a, settings(precision))?;
    solve_within(&mut solver, budget)?;
    Ok(Answer::take(&mut solver))
}

/// A Clarabel solver for `program` with its matrices `p` and `a` in CSC form.
pub(super) fn new_solver(
    program: &ConicProgram,
    p: &CscMatrix<f64>,
    a: &CscMatrix<f64>,
    settings: DefaultSettings<f64>,
) -> Result<DefaultSolver<f64>, SolveError> {
    let cones: Vec<_> = program
        .cones
        .iter()
        .map(|cone| cone.to_clarabel())
        .collect();
    DefaultSolver::new(p, &program.q, a, &program.b, &cones, settings)
        .map_err(|error| SolveError::Solver(format!("{error:?}")))
}

/// Solves, polling `budget` once per iteration (no callback when it is unlimited);
/// [`SolveError::Stopped`] when it stopped the solve.
pub(super) fn solve_within(
    solver: &mut DefaultSolver<f64>,
    budget: &Budget,
) -> Result<(), SolveError> {
    if budget.is_unlimited() {
        solver.unset_termination_callback();
    } else {
        let budget = budget.clone();
        solver.set_termination_callback(move |_info| budget.poll().is_err());
    }
    solver.solve();
    if matches!(solver.solution.status, SolverStatus::CallbackTerminated) {
        return Err(SolveError::Stopped(
            budget.poll().err().unwrap_or(Interrupted::Deadline),
        ));
    }
    Ok(())
}

impl Answer {
    /// The solver's answer, moved out (the solver is not used again).
    fn take(solver: &mut DefaultSolver<f64>) -> Answer {
        let solution = &mut solver.solution;
        Answer {
            status: solution.status,
            x: std::mem::take(&mut solution.x),
            s: std::mem::take(&mut solution.s),
            z: std::mem::take(&mut solution.z),
            iterations: u64::from(solution.iterations),
            solver_seconds: solution.solve_time,
        }
    }

    /// The solver's answer, copied: a kept solver writes its next answer in place, into
    /// vectors of the same length.
    pub(super) fn copied(solver: &DefaultSolver<f64>) -> Answer {
        let solution = &solver.solution;
        Answer {
            status: solution.status,
            x: solution.x.clone(),
            s: solution.s.clone(),
            z: solution.z.clone(),
            iterations: u64::from(solution.iterations),
            solver_seconds: solution.solve_time,
        }
    }
}

/// Whether a CSC matrix keeps the program's structural zeros: a cold solve drops them
/// (fewer entries to factor), a kept solver keeps them (one pattern per shape).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Zeros {
    Drop,
    Keep,
}

pub(super) fn to_csc(matrix: &SparseMatrix, zeros: Zeros) -> CscMatrix<f64> {
    csc_where(matrix, zeros, |_, _| true)
}

/// Clarabel takes `P` as its upper triangle.
pub(super) fn to_csc_upper(matrix: &SparseMatrix, zeros: Zeros) -> CscMatrix<f64> {
    csc_where(matrix, zeros, |row, column| row <= column)
}

/// The kept entries in column-major order, rows ascending within a column: the layout
/// Clarabel takes.
fn csc_where(
    matrix: &SparseMatrix,
    zeros: Zeros,
    keep: impl Fn(usize, usize) -> bool,
) -> CscMatrix<f64> {
    let mut entries: Vec<(usize, usize, f64)> = matrix
        .entries
        .iter()
        .copied()
        .filter(|&(row, column, value)| (value != 0.0 || zeros == Zeros::Keep) && keep(row, column))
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
