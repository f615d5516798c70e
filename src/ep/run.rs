//! The executor of an EP run (argmin's `Executor`): it owns the [`Solver`], the clock,
//! the limits and the per-load segment they count from, and the one loop that every
//! caller drives the EP through ([`Run::drive`]), the CLI, `/v1/solve` and the service's
//! jobs alike.

use std::cell::{Ref, RefCell};
use std::time::Instant;

use super::interrupt::Cancellation;
use super::interrupt::{Interrupt, Interrupted};
use super::record::GenerationRecord;
use super::settings::EpSettings;
use super::solver::Solver;
use crate::budget::Budget;
use crate::budget::CancelSignal;
use crate::error::{InputError, SolveError};
use crate::exact;
use crate::method::{FrictionModel, Objective};
use crate::model::{Load, Problem};
use crate::request::SolverConfig;
use crate::solution::{Evidence, Solution, Status};

/// Counters at the start of the current load, against which the limits are measured.
#[derive(Debug, Clone, Copy)]
struct Segment {
    started: Instant,
    generation: u64,
    evaluations: u64,
}

/// The exact solver's answer for the current load: the EP's certified reference (its
/// optimum and lower bound, or the proof that nothing holds the load).
#[derive(Debug, Clone)]
pub(crate) enum Reference {
    Solved(Box<Solution>),
    /// The budget (time limit or cancel) stopped the solve: nothing certified.
    Stopped(Interrupted),
    /// The conic solver failed (a bug, reported as the answer's error).
    Failed(String),
}

impl Reference {
    pub(crate) fn of(result: Result<Solution, SolveError>) -> Reference {
        match result {
            Ok(solution) => Reference::Solved(Box::new(solution)),
            Err(SolveError::Stopped(reason)) => Reference::Stopped(reason),
            Err(error) => Reference::Failed(error.to_string()),
        }
    }
}

/// A running EP with its limits: steps one generation at a time, or drives itself
/// through an [`Observer`] until it stops.
#[derive(Debug)]
pub struct Run {
    pub(crate) solver: Solver,
    pub(crate) started: Instant,
    segment: Segment,
    /// The exact solver's answer for the current load: solved before the first
    /// generation under the load, within the segment's limits (so a grasp it proves
    /// infeasible costs no generation), or handed in with the load
    /// ([`Run::set_load_solved`]); solved by [`Run::answer`] for a run stepped by hand.
    /// `None` until solved.
    pub(crate) reference: RefCell<Option<Reference>>,
}

impl Run {
    /// Builds the encoding and the strategy and evaluates the initial population; the
    /// clock starts here, and the initial evaluation stops at the time limit. The exact
    /// reference is solved when the run is first driven.
    pub fn new(problem: &Problem, objective: Objective, settings: &EpSettings) -> Run {
        Run::start(problem, objective, settings, &())
    }

    /// [`Run::new`], the initial evaluation also stopped by `observer`'s
    /// [`Observer::cancelled`].
    pub fn start(
        problem: &Problem,
        objective: Objective,
        settings: &EpSettings,
        observer: &dyn Observer,
    ) -> Run {
        let started = Instant::now();
        let deadline = settings.time_limit.map(|limit| started + limit);
        let solver = Solver::new_within(
            problem,
            objective,
            settings,
            &Interrupt::new(deadline, Some(observer)),
        );
        Run {
            solver,
            started,
            segment: Segment {
                started,
                generation: 0,
                evaluations: 0,
            },
            reference: RefCell::new(None),
        }
    }

    /// A run of a validated request's EP settings; refused (at `solver.method`) when
    /// the request asks for the exact solver.
    pub fn from_config(problem: &Problem, config: &SolverConfig) -> Result<Run, InputError> {
        Run::from_config_observed(problem, config, &())
    }

    /// [`Run::from_config`], built by [`Run::start`] with `observer`.
    pub fn from_config_observed(
        problem: &Problem,
        config: &SolverConfig,
        observer: &dyn Observer,
    ) -> Result<Run, InputError> {
        let settings = config
            .ep()
            .ok_or_else(|| InputError::new("solver.method", "the EP runs only for `method: ep`"))?;
        Ok(Run::start(problem, config.objective, settings, observer))
    }

    /// The one loop: before each generation asks `observer` whether to go on, take a new
    /// load, or stop; runs the generation; shows it its record; and returns why the run
    /// stopped: converged or a limit reached ([`Run::stop_reason`]), or `cancelled` when
    /// the observer stopped it. A stopped run can be driven again (an online job resumed
    /// with a new load); [`Run::answer`] turns it into a Solution at any point.
    ///
    /// Inside each generation the solver polls the time limit and the observer's
    /// [`Observer::cancelled`] between evaluations ([`crate::ep::interrupt`]): the run
    /// ends `time_limit` or `cancelled` within one evaluation, the interrupted
    /// generation abandoned (no record is shown for it).
    ///
    /// Before the first generation under a load the exact reference is solved (within
    /// the same time limit and cancel): a grasp it proves infeasible ends the run at once,
    /// `infeasible`, instead of spending the generation budget on it.
    pub fn drive(&mut self, observer: &mut dyn Observer) -> Result<Status, SolveError> {
        loop {
            match observer.before_step(self) {
                Next::Continue => {}
                Next::Load(load) => self.set_load(load),
                Next::LoadSolved(load, reference) => self.set_load_solved(load, *reference),
                Next::Stop => return Ok(Status::Cancelled),
            }
            let deadline = self
                .settings()
                .time_limit
                .map(|limit| self.segment.started + limit);
            if let Some(status) = self.settle_reference(deadline, &*observer) {
                return Ok(status);
            }
            let stepped = self
                .solver
                .step_within(&Interrupt::new(deadline, Some(&*observer)));
            match stepped {
                Ok(()) => {}
                Err(Interrupted::Deadline) => return Ok(Status::TimeLimit),
                Err(Interrupted::Cancelled) => return Ok(Status::Cancelled),
            }
            let record = self
                .solver
                .record(self.started.elapsed().as_secs_f64() * 1e3);
            observer.after_step(self, &record)?;
            if let Some(status) = self.stop_reason() {
                return Ok(status);
            }
        }
    }

    /// Solves the reference if the current load has none yet, and says whether the run
    /// must stop because of it: proved infeasible, or the solve stopped by the limits.
    fn settle_reference(
        &mut self,
        deadline: Option<Instant>,
        observer: &dyn Observer,
    ) -> Option<Status> {
        let solver = &self.solver;
        let reference = self.reference.get_mut().get_or_insert_with(|| {
            let budget = Budget::new(deadline, observer.cancel_signal());
            Reference::of(
                exact::solve(
                    solver.problem(),
                    &exact::ExactOptions::new(solver.objective(), FrictionModel::Cone)
                        .within(&budget),
                )
                .map(|(solution, _)| solution),
            )
        });
        match reference {
            Reference::Solved(solution) if solution.status == Status::Infeasible => {
                Some(Status::Infeasible)
            }
            Reference::Stopped(Interrupted::Deadline) => Some(Status::TimeLimit),
            Reference::Stopped(Interrupted::Cancelled) => Some(Status::Cancelled),
            _ => None,
        }
    }

    /// Drives the run to its end and answers.
    pub fn solve(mut self, observer: &mut dyn Observer) -> Result<Solution, SolveError> {
        let status = self.drive(observer)?;
        self.answer(status)
    }

    /// Runs one generation and returns its record (for callers that step by hand, such
    /// as benchmarks; the product drives runs through [`Run::drive`]).
    pub fn step(&mut self) -> GenerationRecord {
        self.solver.step();
        self.solver
            .record(self.started.elapsed().as_secs_f64() * 1e3)
    }

    /// Why the run should stop now, if it should: converged or a limit reached. Limits
    /// count from the latest load (see [`Run::set_load`]).
    pub fn stop_reason(&self) -> Option<Status> {
        let settings = self.solver.settings();
        if self.solver.converged() {
            Some(Status::Converged)
        } else if self.generation() - self.segment.generation >= settings.max_generations {
            Some(Status::GenerationLimit)
        } else if self.evaluations() - self.segment.evaluations >= settings.max_evaluations {
            Some(Status::EvaluationLimit)
        } else if settings
            .time_limit
            .is_some_and(|limit| self.segment.started.elapsed() >= limit)
        {
            Some(Status::TimeLimit)
        } else {
            None
        }
    }

    /// A new load between generations (see [`Solver::set_load`]). The generation,
    /// evaluation and time limits count afresh from here; the reported `generation` and
    /// `evaluations` keep counting over the whole run.
    pub fn set_load(&mut self, load: Load) {
        self.set_load_with(load, None);
    }

    /// [`Run::set_load`] with the exact solver's answer for the new load already known
    /// (an online job's PUT solves it for its response): it becomes the reference, and
    /// is not solved again. It must be the answer of [`exact::solve`] for this run's
    /// objective under the cone model (the EP always works with the cone).
    pub fn set_load_solved(&mut self, load: Load, reference: Solution) {
        self.set_load_with(load, Some(Reference::Solved(Box::new(reference))));
    }

    fn set_load_with(&mut self, load: Load, reference: Option<Reference>) {
        self.solver.set_load(load);
        self.reference.replace(reference);
        self.segment = Segment {
            started: Instant::now(),
            generation: self.generation(),
            evaluations: self.evaluations(),
        };
    }

    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    pub fn problem(&self) -> &Problem {
        self.solver.problem()
    }

    pub fn settings(&self) -> &EpSettings {
        self.solver.settings()
    }

    /// Generations run so far, over all loads.
    pub fn generation(&self) -> u64 {
        self.solver.generation()
    }

    /// Candidate evaluations so far, over all loads.
    pub fn evaluations(&self) -> u64 {
        self.solver.evaluations()
    }

    /// See [`Solver::best_feasible`].
    pub fn best_feasible(&self) -> Option<Evidence> {
        self.solver.best_feasible()
    }

    /// The certified optimum of the current load (the exact reference's answer, in
    /// the objective's norm), once the reference is solved and holds the load; `None`
    /// before, when the load is infeasible, or when the solve was stopped or failed.
    /// Progress displays measure the gap against it.
    pub fn reference_optimum(&self) -> Option<Ref<'_, Solution>> {
        Ref::filter_map(self.reference.borrow(), |reference| match reference {
            Some(Reference::Solved(solution)) if solution.status != Status::Infeasible => {
                Some(&**solution)
            }
            _ => None,
        })
        .ok()
    }

    /// See [`Solver::best_feasible_norm`].
    pub fn best_feasible_norm(&self) -> Option<f64> {
        self.solver.best_feasible_norm()
    }
}

// How a caller steers a run (argmin's `Observer`). It stands beside the run because each
// names the other: the observer is handed the run it watches, and the run's loop asks
// its observer; apart, the two files would import each other.

/// What an observer tells the run before a generation.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// Run the generation.
    Continue,
    /// Take this load first ([`Run::set_load`]), then run the generation.
    Load(Load),
    /// Take this load with its exact answer already solved ([`Run::set_load_solved`]).
    LoadSolved(Load, Box<Solution>),
    /// Stop now: the run ends `cancelled`.
    Stop,
}

/// Watches a run and steers it between generations. Both methods have defaults, so an
/// observer implements only what it needs; `()` watches nothing, and a closure
/// `FnMut(&GenerationRecord)` sees every record.
pub trait Observer: Cancellation {
    /// Before each generation (also the first, and the first after a resumed
    /// [`Run::drive`]).
    fn before_step(&mut self, _run: &Run) -> Next {
        Next::Continue
    }

    /// Polled inside a generation, between evaluations (see [`crate::ep::interrupt`]):
    /// `true` stops the run within one evaluation, `cancelled`. Must be cheap (an
    /// atomic load); before-step's [`Next::Stop`] remains the way to stop between
    /// generations.
    fn cancelled(&self) -> bool {
        false
    }

    /// The same check as [`Observer::cancelled`], owned and shareable, for work that
    /// cannot borrow the observer (the exact reference solve: Clarabel polls it once per
    /// iteration). `None`: that work is not cancellable.
    fn cancel_signal(&self) -> Option<CancelSignal> {
        None
    }

    /// After each generation, with its record; an error ends the run with it.
    fn after_step(&mut self, _run: &Run, _record: &GenerationRecord) -> Result<(), SolveError> {
        Ok(())
    }
}

/// The observer's check, as the [`Interrupt`](super::Interrupt) inside a generation
/// polls it.
impl<O: Observer + ?Sized> Cancellation for O {
    fn stop_requested(&self) -> bool {
        self.cancelled()
    }
}

impl Observer for () {}

impl<F: FnMut(&GenerationRecord)> Observer for F {
    fn after_step(&mut self, _run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        self(record);
        Ok(())
    }
}
