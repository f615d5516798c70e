//! A structure-exploiting interior-point solver for the grasp programs: Clarabel's
//! algorithm ([`ipm`]) on a linear system solved by blocks ([`kkt`]): each contact's
//! block (3 x 3, or 4 x 4 for a soft finger's forces and torsion) with its own cone,
//! force-limit and torque rows is eliminated through the cones' Nesterov-Todd scaling
//! ([`cones`]: one law, a file per cone), leaving a dense Schur complement over the 6
//! equilibrium rows (and a frictionless contact's `r_t = 0`), so an iteration costs time linear in the contacts and a 4-contact
//! program is solved in microseconds rather than Clarabel's ~100 (its setup,
//! equilibration and sparse factorisation of a general KKT system dominate there).
//!
//! It answers in Clarabel's conventions ([`Answer`], [`SolverStatus`]), so
//! `exact::certified_with` judges its answers with the same independent checks. What it
//! cannot take ([`shape`]: programs outside the block structure) or does not solve
//! (any status other than solved or infeasible) it hands to Clarabel, counted and
//! explained ([`Structured::notes`]); a whole solve whose answer our checks do not
//! certify is solved again by Clarabel (`exact::solve` with `ConicSolver::Clarabel` in its `ExactOptions`).

mod cones;
mod ipm;
mod kkt;
mod shape;

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clarabel::solver::SolverStatus;

use super::clarabel::{Answer, Precision, ProgramKind, Runner};
use super::program::{Cone, ConicProgram};
use crate::budget::Budget;
use crate::error::SolveError;

/// Counts since the process started (every thread): what the structured solver did.
static PROGRAM_RUNS: AtomicU64 = AtomicU64::new(0);
static PROGRAMS_DELEGATED: AtomicU64 = AtomicU64::new(0);

/// How often the structured solver ran a program itself, and how often it handed one to
/// Clarabel (outside its class, or not solved); how often the Newton steps on the dual
/// that a cold solve tries first answered it, and how often they left it to the
/// interior-point solver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StructuredCounts {
    pub programs_run: u64,
    pub programs_delegated: u64,
    pub newton_answered: u64,
    pub newton_declined: u64,
}

pub(crate) fn counts() -> StructuredCounts {
    let (newton_answered, newton_declined) = super::polish::cold_counts();
    StructuredCounts {
        programs_run: PROGRAM_RUNS.load(Ordering::Relaxed),
        programs_delegated: PROGRAMS_DELEGATED.load(Ordering::Relaxed),
        newton_answered,
        newton_declined,
    }
}

/// What the structured solver's answer to one program is.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgramAnswer {
    /// Clarabel's status name (`Solved`, `PrimalInfeasible`, ...).
    pub status: String,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    pub iterations: u32,
}

/// The solver and its workspace: every vector sized by the last program's shape, so
/// that solving another program of that shape allocates nothing (beyond the answer a
/// `Runner` must hand back), and a program that differs only in `b` can start from
/// the last answer ([`StructuredSolver::solve_warm`]).
#[derive(Debug, Default)]
pub struct StructuredSolver {
    ipm: ipm::Ipm,
    /// The cones of the last program loaded, and whether `ipm.v` holds its solution.
    cones: Vec<Cone>,
    solved: bool,
}

/// Why the structured solver gave no answer of its own.
pub(crate) enum Refusal {
    Unsupported(&'static str),
    Unsolved(SolverStatus, u32),
    Stopped(crate::budget::Interrupted),
}

impl StructuredSolver {
    pub fn new() -> StructuredSolver {
        StructuredSolver::default()
    }

    /// Solves `program` from Clarabel's initial point; `Err` with the reason when it is
    /// outside the class.
    pub fn solve(&mut self, program: &ConicProgram) -> Result<ProgramAnswer, String> {
        self.solve_public(program, false)
    }

    /// As [`StructuredSolver::solve`], starting from the last answer when `program` has
    /// the last one's shape (only `b` changed: a new load) and that was solved; from
    /// the cold start otherwise.
    pub fn solve_warm(&mut self, program: &ConicProgram) -> Result<ProgramAnswer, String> {
        self.solve_public(program, true)
    }

    fn solve_public(
        &mut self,
        program: &ConicProgram,
        warm: bool,
    ) -> Result<ProgramAnswer, String> {
        match self.run_program(program, Precision::Tight, &Budget::UNLIMITED, warm) {
            Ok((status, iterations)) | Err(Refusal::Unsolved(status, iterations)) => {
                let v = &self.ipm.v;
                Ok(ProgramAnswer {
                    status: format!("{status:?}"),
                    x: self.ipm.layout.unpad(&v.x),
                    s: v.s.clone(),
                    z: v.z.clone(),
                    iterations,
                })
            }
            Err(Refusal::Unsupported(why)) => Err(why.to_owned()),
            Err(Refusal::Stopped(_)) => Err("stopped".to_owned()),
        }
    }

    /// One run: the program loaded into the workspace and iterated; the answer stays in
    /// `self.ipm.v`.
    pub(crate) fn run_program(
        &mut self,
        program: &ConicProgram,
        precision: Precision,
        budget: &Budget,
        warm: bool,
    ) -> Result<(SolverStatus, u32), Refusal> {
        let same_shape = self.solved
            && self.cones == program.cones
            && self.ipm.layout.column_place.len() == program.a.ncols
            && self.ipm.layout.m == program.a.nrows;
        self.solved = false;
        // A warm start keeps the last iterate, laid out by the last program's blocks: the
        // new program must group its columns into the same blocks.
        let blocks_before = (warm && same_shape).then(|| self.ipm.layout.column_place.clone());
        if let Err(why) = self.ipm.layout.load(program) {
            self.cones.clear();
            return Err(Refusal::Unsupported(why));
        }
        if !self.ipm.cones.load(&program.cones) {
            self.cones.clear();
            return Err(Refusal::Unsupported(
                "a second-order cone of another dimension",
            ));
        }
        if !same_shape {
            self.cones.clear();
            self.cones.extend_from_slice(&program.cones);
        }
        let warm = blocks_before.is_some_and(|before| before == self.ipm.layout.column_place);
        self.ipm.prepare(warm);
        let outcome = self
            .ipm
            .solve(precision, budget, warm)
            .map_err(Refusal::Stopped)?;
        let finite = self
            .ipm
            .v
            .x
            .iter()
            .chain(&self.ipm.v.s)
            .chain(&self.ipm.v.z)
            .all(|value| value.is_finite());
        match outcome.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved if finite => {
                self.solved = true;
                Ok((outcome.status, outcome.iterations))
            }
            SolverStatus::PrimalInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostDualInfeasible
                if finite =>
            {
                Ok((outcome.status, outcome.iterations))
            }
            status => Err(Refusal::Unsolved(status, outcome.iterations)),
        }
    }
}

thread_local! {
    /// Each thread's workspace, kept between cold solves so that a service thread's
    /// solves of one shape allocate nothing in the solver.
    static WORKSPACE: RefCell<StructuredSolver> = RefCell::new(StructuredSolver::new());
}

/// Runs `work` with this thread's workspace (a fresh one if it is in use: a solve inside
/// a solve, which nothing does today).
pub(crate) fn with_workspace<T>(work: impl FnOnce(&mut StructuredSolver) -> T) -> T {
    WORKSPACE.with(|cell| match cell.try_borrow_mut() {
        Ok(mut solver) => work(&mut solver),
        Err(_) => work(&mut StructuredSolver::new()),
    })
}

/// The [`Runner`] of the default cold path: the structured solver for every program it
/// takes and solves, Clarabel for the rest, with the reason for each.
pub(crate) struct Structured<'a> {
    solver: &'a mut StructuredSolver,
    /// Why each program handed to Clarabel was.
    pub(crate) notes: Vec<String>,
}

impl<'a> Structured<'a> {
    pub(crate) fn new(solver: &'a mut StructuredSolver) -> Structured<'a> {
        Structured {
            solver,
            notes: Vec::new(),
        }
    }
}

impl Runner for Structured<'_> {
    fn run(
        &mut self,
        kind: ProgramKind,
        program: &ConicProgram,
        precision: Precision,
        budget: &Budget,
    ) -> Result<Answer, SolveError> {
        match try_program(self.solver, kind, program, precision, budget)? {
            Ok(answer) => Ok(answer),
            Err((why, _iterations)) => {
                self.notes.push(why);
                super::clarabel::run(program, precision, budget)
            }
        }
    }

    fn newton_first(&self) -> bool {
        true
    }
}

/// One program on the structured solver: its answer, or why it is Clarabel's to solve
/// (outside the class, or not solved) with the iterations spent on it, counted either
/// way.
pub(crate) fn try_program(
    solver: &mut StructuredSolver,
    kind: ProgramKind,
    program: &ConicProgram,
    precision: Precision,
    budget: &Budget,
) -> Result<Result<Answer, (String, u64)>, SolveError> {
    let started = Instant::now();
    let (why, spent) = match solver.run_program(program, precision, budget, false) {
        Ok((status, iterations)) => {
            PROGRAM_RUNS.fetch_add(1, Ordering::Relaxed);
            let v = &solver.ipm.v;
            return Ok(Ok(Answer {
                status,
                x: solver.ipm.layout.unpad(&v.x),
                s: v.s.clone(),
                z: v.z.clone(),
                iterations: u64::from(iterations),
                solver_seconds: started.elapsed().as_secs_f64(),
            }));
        }
        Err(Refusal::Stopped(interrupted)) => return Err(SolveError::Stopped(interrupted)),
        Err(Refusal::Unsupported(why)) => (
            format!("the {kind:?} program is outside the structured solver's class ({why})"),
            0,
        ),
        Err(Refusal::Unsolved(status, iterations)) => {
            PROGRAM_RUNS.fetch_add(1, Ordering::Relaxed);
            (
                format!(
                    "the structured solver ended the {kind:?} program ({precision:?} \
                     tolerances) with status {status:?} after {iterations} iterations"
                ),
                u64::from(iterations),
            )
        }
    };
    PROGRAMS_DELEGATED.fetch_add(1, Ordering::Relaxed);
    Ok(Err((why, spent)))
}
