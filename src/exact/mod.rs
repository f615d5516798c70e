//! The exact solver: the grasp problem as a second-order cone program, solved by Newton
//! steps on its dual (objective `total`, friction cones), else by the structured
//! interior-point solver, with Clarabel as the fallback and the reference; every answer
//! certified (the optimum) or proved (infeasibility) by our own checks.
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
//!
//! This file is the solve: under `total` with cones Newton steps on the dual first
//! (`polish`, no program run when they reach a certified optimum), then tight and
//! standard tolerances, the residual checks, the closest grasp and what an unsolved
//! program means; `polish` also takes an interior-point optimum's forces to round-off.
//! The structured interior-point solver (`structured`) runs the programs first,
//! Clarabel what it leaves. `program` writes the programs (the
//! main and closest ones, and for the quality measures the load-margin program and the
//! friction limits), `clarabel` runs them, `family` keeps solvers to run related
//! programs on (a [`Family`]), and `feasibility` answers "held or not?" alone, the
//! oracle of the measures' searches; `prepared` is a family's grasp kept for its next
//! load (its program, scaled data and dual, the load written in).

mod clarabel;
mod family;
mod feasibility;
mod polish;
mod prepared;
mod program;
mod structured;

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Vector3;

pub(crate) use self::clarabel::{Answer, Cold, Precision, ProgramKind, Runner};
pub use self::family::{Family, FamilyCounts};
pub(crate) use self::feasibility::{Verdict, verdict};
use self::prepared::PreparedGrasp;
pub use self::program::{Cone, ConicProgram, SparseMatrix};
pub(crate) use self::program::{Extreme, margin_program, world_forces};
use self::program::{closest_program, main_program};
pub use self::structured::{ProgramAnswer, StructuredCounts, StructuredSolver};
use crate::budget::Budget;
use crate::cone::{Coulomb, SoftFinger};
use crate::error::SolveError;
use crate::method::{ContactLaw, FrictionModel, Method, Objective};
use crate::model::Problem;
use crate::numeric::{saturated, stable_norm};
use crate::scale::Frame;
// The stage that answered is part of the answer (`Solution::stage`), so it is the
// answer's type: `exact` names it from there, and the answer imports nothing of `exact`.
pub use crate::solution::Stage;
use crate::solution::{Closest, ContactForce, Evidence, Solution, Status};

/// The primal-dual answer to the main program, from the Newton steps on the dual, the
/// structured interior-point solver or Clarabel (`solver`, `notes`): the evidence of
/// optimality.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// The main program the answer solves (shared with a [`Family`]'s grasp prepared for
    /// its next load, which writes a copy if this one is still held).
    pub program: Arc<ConicProgram>,
    pub status: String,
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
    /// The force unit of `x`: world forces are `force_unit` times the scaled ones.
    pub force_unit: f64,
    /// The conic solver's own time, in seconds (for measuring our overhead around it): the
    /// interior-point run's, or the Newton steps' when they answered.
    pub solver_seconds: f64,
    /// The stage of the solve that answered: the Newton steps on the dual (cold, warm, or
    /// on a prepared grasp), an interior-point run (tight, standard, in the refined
    /// frame), an interior-point optimum polished by Newton steps, or the closest grasp
    /// when no optimum was accepted.
    pub stage: Stage,
    /// Which path's answer this is: [`ConicSolver::Structured`] also for an answer of the
    /// Newton steps on the dual ([`Certificate::stage`] says which stage).
    pub solver: ConicSolver,
    /// What departed from the interior-point path: an answer of the Newton steps from the
    /// least-norm multipliers ([`NEWTON_NOTE`]) or from a warm start ([`WARM_NOTE`], with
    /// [`PREPARED_NOTE`] when it ran on a family's prepared grasp),
    /// each program the structured solver handed to Clarabel (outside its class, or not
    /// solved), and a whole solve it did not certify.
    pub notes: Vec<String>,
}

/// The conic solver behind an exact answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConicSolver {
    /// The structured path, the default: Newton steps on the dual first (objective
    /// `total`, cones; cold or warm, their answers named so too), the structure-exploiting
    /// interior-point method (`structured`), and Clarabel for any program it hands on and
    /// for any solve it does not certify.
    Structured,
    /// Clarabel alone: the reference the tests compare with.
    Clarabel,
}

/// How many whole solves the structured solver's answer was not certified for, so that
/// Clarabel answered instead (since the process started, every thread).
static FALLBACKS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// What the structured solver did since the process started: programs it ran and
/// handed to Clarabel, and whole solves Clarabel answered after it (`fallbacks`).
pub fn structured_counts() -> (StructuredCounts, u64) {
    (
        structured::counts(),
        FALLBACKS.load(std::sync::atomic::Ordering::Relaxed),
    )
}

/// The main conic program of `problem` in its frame's units, as the exact solve writes
/// it (for benchmarks and tests that run a solver on the program alone).
pub fn main_program_of(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
) -> ConicProgram {
    main_program(
        problem,
        objective,
        ContactLaw::Friction(friction_model),
        Frame::of(problem),
    )
}

/// Clarabel's answer to `program` at the tight tolerances, cold: the reference the
/// structured solver is measured against.
pub fn clarabel_program(program: &ConicProgram) -> Result<ProgramAnswer, SolveError> {
    let answer = clarabel::run(program, Precision::Tight, &Budget::UNLIMITED)?;
    Ok(ProgramAnswer {
        status: format!("{:?}", answer.status),
        x: answer.x,
        s: answer.s,
        z: answer.z,
        iterations: u32::try_from(answer.iterations).unwrap_or(u32::MAX),
    })
}

/// The Newton steps on the dual alone on `problem`'s main program under `total` with
/// cones (as [`main_program_of`] writes it, in the problem's frame): from the program
/// answer `start`'s multipliers (another load's optimum on the same grasp), or from the
/// least-norm multipliers without one. Their point in the program's terms (`Solved`, the
/// steps as `iterations`), or `None` when they do not reach the optimum. Nothing checks
/// it: the benchmarks' "program alone" figure, beside the interior-point solver's.
pub fn newton_program(
    problem: &Problem,
    program: &ConicProgram,
    start: Option<&ProgramAnswer>,
) -> Option<ProgramAnswer> {
    let scaled = crate::certify::Scaled::of(problem);
    let start = start.map(|answer| multipliers_of(&answer.z, scaled.torque_row_count(), 1.0));
    let polished = polish::polish_from(
        problem,
        program,
        start.as_ref(),
        &scaled,
        &Budget::UNLIMITED,
    )
    .ok()??;
    Some(ProgramAnswer {
        status: "Solved".to_owned(),
        x: polished.x,
        s: polished.s,
        z: polished.z,
        iterations: u32::try_from(polished.steps).unwrap_or(u32::MAX),
    })
}

/// The structured solver's certified solve; when our checks do not certify it (the
/// answer would be `inaccurate`), Clarabel's, with the reason in `detail` and the
/// certificate's notes.
fn structured_then_clarabel(
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<(Solution, Certificate), SolveError> {
    let (outcome, notes) = structured::with_workspace(|solver| {
        let mut runner = structured::Structured::new(solver);
        let outcome = certified_with(&mut runner, problem, objective, friction_model, budget);
        (outcome, runner.notes)
    });
    let (solution, mut certificate) = outcome?;
    let Some(reason) = not_certified_as_clarabel(&solution, &certificate) else {
        certificate.solver = ConicSolver::Structured;
        // The runner's notes (programs it handed on) before the solve's own.
        let own = std::mem::replace(&mut certificate.notes, notes);
        certificate.notes.extend(own);
        return Ok((solution, certificate));
    };
    // A note says more than the checks' verdict when a program went to Clarabel.
    let reason = match notes.last() {
        Some(note) if solution.status == Status::Inaccurate => note.clone(),
        _ => reason,
    };
    count_fallback();
    let (mut solution, mut certificate) =
        certified_with(&mut Cold, problem, objective, friction_model, budget)?;
    say_solved_by_clarabel(&mut solution, &reason);
    let mut notes = notes;
    notes.push(format!("whole solve by Clarabel: {reason}"));
    certificate.notes = notes;
    Ok((solution, certificate))
}

/// Why a certified solve on the structured solver is not as good as Clarabel's (and is
/// done again on Clarabel), or `None` when it is. An optimum the checks accept must also
/// be as exact as Clarabel's: the structured solver stops on the same tests, but its
/// eliminated system can end a few digits short of them (it then reports
/// `AlmostSolved`, which the checks still accept).
pub(crate) fn not_certified_as_clarabel(
    solution: &Solution,
    certificate: &Certificate,
) -> Option<String> {
    // A certificate `certified_from` names the structured solver's came from Newton
    // steps on the dual, kept only through the same KKT gate: not computed again.
    let checked = certificate.stage.is_newton();
    let violation = (solution.status == Status::Optimal && !checked)
        .then(|| kkt_violation(certificate))
        .filter(|violation| violation.is_nan() || *violation > MAX_KKT_VIOLATION);
    match violation {
        Some(violation) => Some(format!(
            "its optimum's KKT residual {violation:.1e} is above {MAX_KKT_VIOLATION:.0e}"
        )),
        None if solution.status == Status::Inaccurate => Some(format!(
            "its answer was not certified: {}",
            solution.detail.as_deref().unwrap_or("no detail")
        )),
        None => None,
    }
}

/// Counts a whole solve done again on Clarabel (`/metrics`), before it runs.
pub(crate) fn count_fallback() {
    FALLBACKS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
}

/// Says in `detail` that Clarabel answered, and why.
pub(crate) fn say_solved_by_clarabel(solution: &mut Solution, reason: &str) {
    let said = format!(
        "solved by Clarabel: the structured interior-point solver's answer was not \
         certified ({reason})"
    );
    solution.detail = Some(match solution.detail.take() {
        Some(detail) => format!("{detail}; {said}"),
        None => said,
    });
}

/// What an exact solve is asked: the objective, the friction model, the budget it runs
/// within and the conic solver behind it. `ExactOptions::default()` is the objective
/// `total` with friction cones, no budget, on the structured path.
#[derive(Debug, Clone, Copy)]
pub struct ExactOptions<'a> {
    pub objective: Objective,
    pub friction_model: FrictionModel,
    /// `None`: unlimited. The Newton steps poll it before each step and the
    /// interior-point solvers once per iteration; a solve it stops is
    /// [`SolveError::Stopped`] (nothing was certified; the setup of one program is not
    /// interruptible).
    pub budget: Option<&'a Budget>,
    pub conic_solver: ConicSolver,
}

impl Default for ExactOptions<'_> {
    fn default() -> Self {
        ExactOptions::new(Objective::default(), FrictionModel::default())
    }
}

impl<'a> ExactOptions<'a> {
    /// `objective` under `friction_model`, unlimited, on the structured path.
    pub fn new(objective: Objective, friction_model: FrictionModel) -> Self {
        ExactOptions {
            objective,
            friction_model,
            budget: None,
            conic_solver: ConicSolver::Structured,
        }
    }

    /// The same, within `budget`.
    pub fn within<'b>(self, budget: &'b Budget) -> ExactOptions<'b> {
        ExactOptions {
            objective: self.objective,
            friction_model: self.friction_model,
            budget: Some(budget),
            conic_solver: self.conic_solver,
        }
    }

    /// The same, on `conic_solver` ([`ConicSolver::Clarabel`]: the reference alone).
    pub fn using(self, conic_solver: ConicSolver) -> Self {
        ExactOptions {
            conic_solver,
            ..self
        }
    }
}

/// The one entry point of the exact solver: solves `problem` as `options` ask, and
/// returns the answer with the primal-dual certificate of its main program.
///
/// No claim is made that [`crate::certify`] did not check: `optimal` needs forces that
/// pass the residual checks and a lower bound from the dual within [`OPTIMALITY_GAP`] of
/// their norm; `infeasible` needs a Farkas certificate that holds for every grasp with
/// forces up to [`INFEASIBILITY_FORCE_BOUND`] times the force scale. A claim that does
/// not verify at Clarabel's tight tolerances is tried again at its standard ones, and
/// otherwise the answer is `inaccurate`, with what was verified.
pub fn solve(
    problem: &Problem,
    options: &ExactOptions<'_>,
) -> Result<(Solution, Certificate), SolveError> {
    let unlimited = Budget::UNLIMITED;
    let budget = options.budget.unwrap_or(&unlimited);
    let (objective, friction_model) = (options.objective, options.friction_model);
    match options.conic_solver {
        ConicSolver::Clarabel => {
            certified_with(&mut Cold, problem, objective, friction_model, budget)
        }
        ConicSolver::Structured => {
            structured_then_clarabel(problem, objective, friction_model, budget)
        }
    }
}

/// The largest relative KKT residual the structured solver's optimum may have: a tenth
/// of what the tests accept of any exact answer (Clarabel's are far below it).
const MAX_KKT_VIOLATION: f64 = 1e-9;

/// The largest of the KKT residuals of a certificate's primal-dual point, each relative
/// to `1 + |x| + |z| + |b|` (the largest entries): stationarity `P x + q + A^T z`,
/// primal feasibility `A x + s - b`, complementarity `s . z` (over the scale squared),
/// and the distance of `s` and `z` outside their cones (the zero cone's `s` must vanish,
/// its `z` is free).
fn kkt_violation(certificate: &Certificate) -> f64 {
    kkt_violation_of(
        &certificate.program,
        &certificate.x,
        &certificate.s,
        &certificate.z,
    )
}

/// [`kkt_violation`] of the point `(x, s, z)` of `program`.
fn kkt_violation_of(program: &ConicProgram, x: &[f64], s: &[f64], z: &[f64]) -> f64 {
    kkt_violation_in(program, x, s, z, 1.0)
}

/// [`kkt_violation_of`] with the point and `b` in a force unit `1 / unit` times the
/// program's (`x`, `s`, `z` and `b` each times `unit`; `q` as it is, zero in every main
/// program): the residuals a program in the problem's own frame would have, for a point
/// of one written in another load's frame (`on_prepared`). With `unit` 1, the program's
/// own residuals exactly.
fn kkt_violation_in(program: &ConicProgram, x: &[f64], s: &[f64], z: &[f64], unit: f64) -> f64 {
    if x.len() != program.a.ncols || s.len() != program.a.nrows || z.len() != s.len() {
        return f64::INFINITY;
    }
    let largest = |v: &[f64]| v.iter().fold(0.0_f64, |acc, value| acc.max(value.abs()));
    let scale = 1.0 + unit * largest(x) + unit * largest(z) + unit * largest(&program.b);
    let mut stationarity = program.q.clone();
    for &(row, column, value) in &program.p.entries {
        stationarity[row] += value * (unit * x[column]);
    }
    let mut primal: Vec<f64> = s
        .iter()
        .zip(&program.b)
        .map(|(s, b)| unit * s - unit * b)
        .collect();
    for &(row, column, value) in &program.a.entries {
        stationarity[column] += value * (unit * z[row]);
        primal[row] += value * (unit * x[column]);
    }
    let complementarity = s
        .iter()
        .zip(z)
        .map(|(s, z)| (unit * s) * (unit * z))
        .sum::<f64>()
        .abs();
    let mut outside: f64 = 0.0;
    let mut row = 0;
    for cone in &program.cones {
        let rows = row..row + cone.dimension();
        match cone {
            Cone::Zero(_) => outside = outside.max(largest(&s[rows.clone()])),
            Cone::Nonnegative(_) => {
                for index in rows.clone() {
                    outside = outside.max(-s[index]).max(-z[index]);
                }
            }
            Cone::SecondOrder(_) => {
                for vector in [s, z] {
                    let tail = stable_norm(vector[row + 1..rows.end].iter().copied());
                    outside = outside.max(tail - vector[row]);
                }
            }
        }
        row = rows.end;
    }
    // (Each cone's excess is linear in `s` and `z`.)
    let outside = unit * outside;
    let worst = (largest(&stationarity) / scale)
        .max(largest(&primal) / scale)
        .max(complementarity / (scale * scale))
        .max(outside / scale);
    if worst.is_nan() { f64::INFINITY } else { worst }
}

/// The certified solve, its programs run by `runner`: a new solver each ([`Cold`]) or a
/// [`Family`]'s kept ones.
pub(crate) fn certified_with(
    runner: &mut dyn Runner,
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<(Solution, Certificate), SolveError> {
    certified_from(
        runner,
        problem,
        objective,
        friction_model,
        budget,
        None,
        None,
    )
}

/// Multipliers to start a solve from: the optimal ones of another load on the same grasp
/// (a [`Family`] keeps them), with the force unit of the program they came from.
pub(crate) struct WarmStart<'a> {
    pub(crate) z: &'a [f64],
    pub(crate) force_unit: f64,
}

impl WarmStart<'_> {
    /// Its multipliers for a program of `torque_rows` torque rows in force unit
    /// `force_unit`; `None` when its own force unit is not a finite number > 0.
    fn multipliers(
        &self,
        torque_rows: usize,
        force_unit: f64,
    ) -> Option<crate::certify::Multipliers> {
        (self.force_unit > 0.0 && self.force_unit.is_finite())
            .then(|| multipliers_of(self.z, torque_rows, self.force_unit / force_unit))
    }
}

/// The note a certificate carries when its answer came from a warm start.
pub const WARM_NOTE: &str = "warm start: Newton steps on the dual from another load's optimal multipliers, no \
     interior-point run";

/// The note a certificate carries, after [`WARM_NOTE`], when its warm start ran on the
/// grasp a [`Family`] kept prepared for another load (`prepared`): no program built.
pub const PREPARED_NOTE: &str = "prepared grasp: the family's program, scaled data and dual of this grasp, \
     with the new load written in";

/// The note a certificate carries when its answer came from Newton steps on the dual
/// from the least-norm multipliers (the structured path's first try).
pub const NEWTON_NOTE: &str = "dual Newton: Newton steps on the dual from the least-norm multipliers, no \
     interior-point run";

/// [`certified_with`], first trying Newton steps on the dual (objective `total`,
/// friction cones; `polish`): from `warm`'s multipliers, or from the least-norm ones when
/// the runner asks for it ([`Runner::newton_first`]). Their point is kept only when our
/// checks certify it as they would an interior-point answer (residuals, the lower bound
/// from its multipliers, the KKT check); otherwise the interior-point solve.
///
/// `prepared` is a family's slot for the grasp of `warm` prepared for another load
/// ([`PreparedGrasp`]): a grasp kept there is solved on, and when it is not (or its
/// answer is not certified) and the warm start's steps answer on the path below, the
/// grasp they solved is kept there for the next load.
pub(crate) fn certified_from(
    runner: &mut dyn Runner,
    problem: &Problem,
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
    warm: Option<WarmStart<'_>>,
    prepared: Option<&mut Option<PreparedGrasp>>,
) -> Result<(Solution, Certificate), SolveError> {
    let started = Instant::now();
    // The dual's Newton steps take every contact law of the cone model (point contacts,
    // soft fingers, frictionless contacts, force caps: `polish::dual_of`).
    let polishable = objective == Objective::Total
        && friction_model == FrictionModel::Cone
        && !zero_force_is_optimal(problem);
    let mut prepared = prepared;
    // The stages in order, each a checkpoint: the prepared grasp answers or hands on
    // nothing; each later stage answers (the Newton steps, whose point no later stage
    // replaces) or hands on the attempt chosen so far (`Chosen`) for the next to improve.
    if polishable
        && let Some(warm) = &warm
        && let Some(Some(grasp)) = prepared.as_deref_mut()
        && let Some(done) = on_prepared(grasp, problem, objective, budget, warm, started)?
    {
        return Ok(done);
    }
    let pass = Pass::new(problem, objective, friction_model, budget, polishable, warm);
    let program = main_program(problem, objective, pass.law, pass.units);
    let (newton, dual) = newton_stage(runner, &pass, &program)?;
    let newton_answered = newton.is_some();
    let mut chosen = match newton {
        Some(attempt) => Chosen {
            attempt,
            stage: if pass.warm_start() {
                Stage::WarmNewton
            } else {
                Stage::Newton
            },
            program,
            units: pass.units,
        },
        None => interior_point_stage(runner, &pass, program)?,
    };
    standard_tolerances_stage(runner, &pass, &mut chosen)?;
    if !newton_answered {
        // An answer of the Newton steps is already at the optimum: kept as it is (the
        // refinement and the polish run only on an interior-point answer).
        refined_frame_stage(runner, &pass, &mut chosen)?;
        polish_stage(&pass, &mut chosen);
    }
    let (solution, certificate) = verdict_stage(runner, &pass, chosen, newton_answered, started)?;
    // Kept for the family's next load on this grasp (from the second load on: a batch's
    // candidates, each a grasp of its own, keep nothing), once the certificate is made.
    if newton_answered
        && pass.warm_start()
        && let Some(slot) = prepared
        && let Some(dual) = dual
    {
        *slot = Some(PreparedGrasp::new(
            problem,
            pass.units,
            Arc::clone(&certificate.program),
            pass.scaled,
            dual,
        ));
    }
    Ok((solution, certificate))
}

/// What every stage of one certified solve reads: the problem and its options, its own
/// frame and scaled data, and the warm start's multipliers in that frame.
struct Pass<'p> {
    problem: &'p Problem,
    objective: Objective,
    friction_model: FrictionModel,
    budget: &'p Budget,
    /// Whether the Newton steps on the dual apply (objective `total`, cones, and a load
    /// that the zero forces do not already hold).
    polishable: bool,
    law: ContactLaw,
    units: Frame,
    scaled: crate::certify::Scaled,
    start: Option<crate::certify::Multipliers>,
}

impl<'p> Pass<'p> {
    fn new(
        problem: &'p Problem,
        objective: Objective,
        friction_model: FrictionModel,
        budget: &'p Budget,
        polishable: bool,
        warm: Option<WarmStart<'_>>,
    ) -> Self {
        let units = Frame::of(problem);
        let scaled = crate::certify::Scaled::in_frame(problem, units);
        let start = warm.and_then(|warm| warm.multipliers(scaled.torque_row_count(), units.force));
        Pass {
            problem,
            objective,
            friction_model,
            budget,
            polishable,
            law: ContactLaw::Friction(friction_model),
            units,
            scaled,
            start,
        }
    }

    /// Whether the solve starts from another load's multipliers.
    fn warm_start(&self) -> bool {
        self.start.is_some()
    }
}

/// The attempt a stage hands on: its point, the stage that gave it, and the program it
/// answers with that program's frame (the refined frame's, when that answer was kept).
struct Chosen {
    attempt: Attempt,
    stage: Stage,
    program: ConicProgram,
    units: Frame,
}

/// Stage [`Stage::Newton`] / [`Stage::WarmNewton`]: Newton steps on the dual first,
/// from a warm start's multipliers, or, on the structured path, from the least-norm
/// ones; their point answers when it is certified as an interior-point answer would be.
/// Also the dual they ran on (a family keeps it). The steps
/// poll the budget before each step: a stop ends the solve (nothing was certified),
/// counted as neither answered nor declined.
fn newton_stage(
    runner: &mut dyn Runner,
    pass: &Pass<'_>,
    program: &ConicProgram,
) -> Result<(Option<Attempt>, Option<crate::dual::DualEvaluator>), SolveError> {
    let warm_start = pass.warm_start();
    let newton_first = pass.polishable && (warm_start || runner.newton_first());
    let newton_started = Instant::now();
    let mut dual = if newton_first {
        polish::dual_of(pass.problem, program, &pass.scaled)
    } else {
        None
    };
    let polished = match dual.as_mut() {
        Some(dual) => polish::polish_on(dual, program, pass.start.as_ref(), pass.budget)
            .map_err(SolveError::Stopped)?,
        None => None,
    };
    let units = pass.units;
    let newton_attempt = polished.and_then(|polished| {
        let answer = polished.into_answer(newton_started.elapsed().as_secs_f64());
        certified_newton(
            pass.problem,
            answer,
            program,
            units,
            &pass.scaled,
            units.force,
        )
    });
    if newton_first && !warm_start {
        polish::count_cold(newton_attempt.is_some());
    }
    Ok((newton_attempt, dual))
}

/// Stage [`Stage::InteriorPoint`]: the runner's interior-point run at the tight
/// tolerances, with the bound its dual proves.
fn interior_point_stage(
    runner: &mut dyn Runner,
    pass: &Pass<'_>,
    program: ConicProgram,
) -> Result<Chosen, SolveError> {
    let mut attempt = attempt(
        runner,
        pass.problem,
        &program,
        pass.units,
        Precision::Tight,
        pass.budget,
    )?;
    attempt.bound(&pass.scaled, pass.objective, pass.friction_model, 1.0);
    Ok(Chosen {
        attempt,
        stage: Stage::InteriorPoint,
        program,
        units: pass.units,
    })
}

/// Stage [`Stage::StandardTolerances`], when the chosen answer is not certified:
/// Clarabel sometimes stalls short of the tight tolerances and hands back a
/// reduced-accuracy iterate; a second solve at its standard tolerances then usually
/// lands on an answer that passes our checks, kept when better.
fn standard_tolerances_stage(
    runner: &mut dyn Runner,
    pass: &Pass<'_>,
    chosen: &mut Chosen,
) -> Result<(), SolveError> {
    if chosen.attempt.certified(pass.units.force) {
        return Ok(());
    }
    let mut retry = attempt(
        runner,
        pass.problem,
        &chosen.program,
        pass.units,
        Precision::Standard,
        pass.budget,
    )?;
    retry.bound(&pass.scaled, pass.objective, pass.friction_model, 1.0);
    if retry.better_than(&chosen.attempt) {
        chosen.attempt = retry;
        chosen.stage = Stage::StandardTolerances;
    }
    Ok(())
}

/// Stage [`Stage::RefinedFrame`], on an interior-point optimum far below the load's
/// scale: such an optimum is pinned down by the interior-point tolerances only in units
/// of the load; written in units of the optimum itself, the same program is solved to
/// the same tolerances relative to it, kept when better.
fn refined_frame_stage(
    runner: &mut dyn Runner,
    pass: &Pass<'_>,
    chosen: &mut Chosen,
) -> Result<(), SolveError> {
    let units = pass.units;
    if !(chosen.attempt.accepted() && chosen.attempt.objective_norm < REFINE_BELOW * units.force) {
        return Ok(());
    }
    let refined = Frame {
        force: chosen.attempt.objective_norm.max(f64::MIN_POSITIVE),
        ..units
    };
    let program = main_program(pass.problem, pass.objective, pass.law, refined);
    let mut retry = attempt(
        runner,
        pass.problem,
        &program,
        refined,
        Precision::Tight,
        pass.budget,
    )?;
    retry.bound(
        &pass.scaled,
        pass.objective,
        pass.friction_model,
        refined.force / units.force,
    );
    if retry.better_than(&chosen.attempt) {
        chosen.attempt = retry;
        chosen.stage = Stage::RefinedFrame;
        chosen.program = program;
        chosen.units = refined;
    }
    Ok(())
}

/// Stage [`Stage::Polished`], on an accepted interior-point optimum under `total` with
/// cones: its forces to round-off, not to the square root of the gap (`polish`), in the
/// kept program's own units; kept only if certified as tightly (to round-off of its own
/// norm) and a KKT point at least as good (on a degenerate grasp the cone rows'
/// multipliers can come out ill-conditioned).
fn polish_stage(pass: &Pass<'_>, chosen: &mut Chosen) {
    if !(pass.polishable && chosen.attempt.accepted()) {
        return;
    }
    let units = pass.units;
    let force_ratio = chosen.units.force / units.force;
    let refined_scaled;
    let program_scaled = if chosen.units.force == units.force {
        &pass.scaled
    } else {
        refined_scaled = crate::certify::Scaled::in_frame(pass.problem, chosen.units);
        &refined_scaled
    };
    let Some(answer) = polish::polish(
        pass.problem,
        &chosen.program,
        &chosen.attempt.answer,
        program_scaled,
        pass.budget,
    ) else {
        return;
    };
    let mut polished = Attempt::of(pass.problem, answer, chosen.units);
    polished.bound(
        &pass.scaled,
        pass.objective,
        pass.friction_model,
        force_ratio,
    );
    let kkt = |answer: &Answer| kkt_violation_of(&chosen.program, &answer.x, &answer.s, &answer.z);
    if polished.accepted()
        && polished.certified(units.force)
        && polished.width()
            <= chosen.attempt.width() + POLISH_GAP_SLACK * chosen.attempt.objective_norm
        && kkt(&polished.answer) <= kkt(&chosen.attempt.answer)
    {
        chosen.attempt = polished;
        chosen.stage = Stage::Polished;
    }
}

/// The last stage: the chosen attempt's verdict and certificate. An accepted optimum
/// that is not certified is `inaccurate`; no accepted optimum, and stage
/// [`Stage::ClosestGrasp`] answers (the closest grasp's program and the Farkas
/// certificates, `classify_unsolved`).
fn verdict_stage(
    runner: &mut dyn Runner,
    pass: &Pass<'_>,
    chosen: Chosen,
    newton_answered: bool,
    started: Instant,
) -> Result<(Solution, Certificate), SolveError> {
    let Chosen {
        attempt: chosen,
        stage,
        program,
        units: chosen_units,
    } = chosen;
    let (problem, units) = (pass.problem, pass.units);
    let accepted = chosen.accepted();
    let certified = chosen.certified(units.force);
    let (mut solution, answer) = solution_of(pass.objective, chosen);
    let solver_status = format!("{:?}", answer.status);
    if accepted && !certified {
        solution.status = Status::Inaccurate;
        solution.detail = Some(format!(
            "the forces pass the residual checks, but the optimum is only known to lie \
             between the certified lower bound {:.6e} and their norm {:.6e}",
            solution.lower_bound.unwrap_or(0.0),
            solution.objective_norm()
        ));
    } else if !accepted {
        solution.lower_bound = None;
        let mut outcome = closest_grasp(
            runner,
            problem,
            pass.friction_model,
            units,
            &pass.scaled,
            pass.budget,
        )?;
        if outcome.proved(units.force).is_none() && outcome.closest.is_some() {
            // The closest grasp's dual leaks in proportion to its forces (its
            // regularisation), which grow without bound when the least residual is
            // approached only at infinity; Clarabel's own certificate of the main program
            // then often proves what it cannot.
            let main = main_program_certificate(&answer, &pass.scaled, pass.friction_model);
            let bound = |proof: &Option<crate::certify::Infeasibility>| {
                proof.map_or(0.0, |proof| proof.force_bound)
            };
            if bound(&main) > bound(&outcome.proof) {
                outcome.proof = main;
            }
        }
        classify_unsolved(&mut solution, problem, &solver_status, outcome, units.force);
    }
    solution.elapsed_us = elapsed_us(started);
    let warm_start = pass.warm_start();
    let certificate = Certificate {
        program: Arc::new(program),
        status: solver_status,
        x: answer.x,
        s: answer.s,
        z: answer.z,
        // The program's own unit: the refined frame's when that answer was kept.
        force_unit: chosen_units.force,
        solver_seconds: answer.solver_seconds,
        // The Newton steps' answer is the structured path's; an interior-point answer's
        // solver is the runner's to say (`structured_then_clarabel`, `Family`).
        stage: if accepted { stage } else { Stage::ClosestGrasp },
        solver: if newton_answered {
            ConicSolver::Structured
        } else {
            ConicSolver::Clarabel
        },
        notes: match (newton_answered, warm_start) {
            (true, true) => vec![WARM_NOTE.to_owned()],
            (true, false) => vec![NEWTON_NOTE.to_owned()],
            (false, _) => Vec::new(),
        },
    };
    solution.stage = Some(certificate.stage);
    Ok((solution, certificate))
}

/// The point the Newton steps on the dual reached (`answer`, in the terms of `program`,
/// written in `program_units` with `scaled` the problem's data in the same units), judged
/// as any answer to `problem` under `total` with cones, the steps' only objective and
/// friction model: its residuals against the problem's own scales, the lower bound from
/// its multipliers, the gap against `own_force` (the force unit of the problem's own
/// frame), and the KKT residual at most [`MAX_KKT_VIOLATION`] with the point written in
/// that unit (`kkt_violation_in`; exactly `kkt_violation_of` when the program is in the
/// problem's own frame). `None` unless all of that holds.
fn certified_newton(
    problem: &Problem,
    answer: Answer,
    program: &ConicProgram,
    program_units: Frame,
    scaled: &crate::certify::Scaled,
    own_force: f64,
) -> Option<Attempt> {
    let mut attempt = Attempt::of(problem, answer, program_units);
    attempt.bound(scaled, Objective::Total, FrictionModel::Cone, 1.0);
    let certified = attempt.accepted()
        && attempt.certified(own_force)
        && kkt_violation_in(
            program,
            &attempt.answer.x,
            &attempt.answer.s,
            &attempt.answer.z,
            program_units.force / own_force,
        ) <= MAX_KKT_VIOLATION;
    certified.then_some(attempt)
}

/// The optimal [`Solution`] of an attempt's forces (its evidence) and the bound its dual
/// proves, before any verdict other than `optimal` and the time taken; and its answer.
fn solution_of(objective: Objective, attempt: Attempt) -> (Solution, Answer) {
    let Attempt {
        answer,
        evidence,
        tolerant_bound,
        ..
    } = attempt;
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
        // Named by the stage that gives the verdict (`verdict_stage`, `on_prepared`).
        stage: None,
        generations: None,
        evaluations: None,
        elapsed_us: 0,
        closest: None,
        optimum: None,
        // The bound that holds for every grasp within tolerance, as the answer's own
        // forces are (`Attempt::tolerant_bound`).
        lower_bound: tolerant_bound,
        detail: None,
        limits_applied: Vec::new(),
    };
    // The forces pass the residual checks, which allow a hair outside the constraints,
    // so their norm can sit a hair (1e-11 relative, say) below the optimum and below the
    // dual's bound. The norm is then the bound reported: still a valid lower bound (it
    // is below the certified one), and an answer's bound never exceeds its norm.
    let objective_norm = solution.objective_norm();
    solution.lower_bound = solution.lower_bound.map(|bound| bound.min(objective_norm));
    (solution, answer)
}

/// The warm solve of `problem` on a family's grasp prepared for it ([`PreparedGrasp`]):
/// Newton steps on the kept dual from `warm`'s multipliers, their point judged as
/// `certified_from` judges the warm start's (residuals against `problem`'s own scales,
/// the gap against its own frame's force unit, the KKT residual), and kept only so certified;
/// `None` (the caller solves as without it) when the grasp is not in the problem's frame
/// ([`PreparedGrasp::set_load`]) or the steps' point is not certified.
fn on_prepared(
    grasp: &mut PreparedGrasp,
    problem: &Problem,
    objective: Objective,
    budget: &Budget,
    warm: &WarmStart<'_>,
    started: Instant,
) -> Result<Option<(Solution, Certificate)>, SolveError> {
    // (The kept frame and its torque rows are the ones `set_load` keeps.)
    let Some(start) = warm.multipliers(grasp.scaled.torque_row_count(), grasp.frame.force) else {
        return Ok(None);
    };
    let Some(units) = grasp.set_load(problem) else {
        return Ok(None);
    };
    let newton_started = Instant::now();
    let Some(polished) = polish::polish_on(&mut grasp.dual, &grasp.program, Some(&start), budget)
        .map_err(SolveError::Stopped)?
    else {
        return Ok(None);
    };
    let answer = polished.into_answer(newton_started.elapsed().as_secs_f64());
    let Some(attempt) = certified_newton(
        problem,
        answer,
        &grasp.program,
        grasp.frame,
        &grasp.scaled,
        units.force,
    ) else {
        return Ok(None);
    };
    let (mut solution, answer) = solution_of(objective, attempt);
    solution.elapsed_us = elapsed_us(started);
    let certificate = Certificate {
        program: Arc::clone(&grasp.program),
        status: format!("{:?}", answer.status),
        x: answer.x,
        s: answer.s,
        z: answer.z,
        force_unit: grasp.frame.force,
        solver_seconds: answer.solver_seconds,
        stage: Stage::PreparedGrasp,
        solver: ConicSolver::Structured,
        notes: vec![WARM_NOTE.to_owned(), PREPARED_NOTE.to_owned()],
    };
    solution.stage = Some(certificate.stage);
    Ok(Some((solution, certificate)))
}

/// `optimal` needs the certified lower bound on the objective's norm within this
/// fraction of the larger of the answer's norm and the load's force scale: a relative
/// gap for optima of the load's size or larger, an absolute one (in units of the load)
/// for optima far smaller than the load, whose relative accuracy an interior-point
/// method cannot promise.
pub const OPTIMALITY_GAP: f64 = 1e-7;
/// A polished answer replaces the interior-point one when its certified interval is at
/// most this much wider, relative to the norm: both are then round-off apart in the
/// norm, and the polished forces are the optimum's to round-off.
const POLISH_GAP_SLACK: f64 = 1e-12;
/// `infeasible` needs a Farkas certificate that rules out every grasp whose contact
/// forces are at most this multiple of the load's force scale (an exact certificate
/// rules out every grasp).
pub const INFEASIBILITY_FORCE_BOUND: f64 = 1e8;
/// An accepted optimum below this fraction of the load's force scale is solved again in
/// units of itself.
const REFINE_BELOW: f64 = 0.1;

/// The dual point of Clarabel's `z` in [`crate::certify`]'s terms: `y = -z` on the
/// equilibrium rows (Clarabel's Lagrangian adds `z . (A x - b)`), and for each torque
/// limit the upper row's multiplier minus the lower row's.
///
/// `force_ratio` is the program's force unit over the frame's: multipliers scale with
/// the forces, so a program written in another force unit has its `z` scaled back.
pub(crate) fn multipliers_of(
    z: &[f64],
    torque_rows: usize,
    force_ratio: f64,
) -> crate::certify::Multipliers {
    let mut wrench = [0.0; 6];
    for row in 0..6 {
        wrench[row] = -z.get(row).copied().unwrap_or(0.0) * force_ratio;
    }
    let torque = (0..torque_rows)
        .map(|k| {
            let upper = z.get(6 + 2 * k).copied().unwrap_or(0.0).max(0.0);
            let lower = z.get(7 + 2 * k).copied().unwrap_or(0.0).max(0.0);
            (upper - lower) * force_ratio
        })
        .collect();
    crate::certify::Multipliers {
        wrench,
        torque,
        limit: Vec::new(),
    }
}

/// [`multipliers_of`] with the force limits' multipliers `lambda_i` too: the rows right
/// after the torque rows' pairs (`program::law_and_torque_rows`), one per capped contact.
pub(crate) fn multipliers_with_limits(
    z: &[f64],
    scaled: &crate::certify::Scaled,
    force_ratio: f64,
) -> crate::certify::Multipliers {
    let torque_rows = scaled.torque_row_count();
    let mut multipliers = multipliers_of(z, torque_rows, force_ratio);
    let first = 6 + 2 * torque_rows;
    multipliers.limit = (0..scaled.limit_count())
        .map(|k| z.get(first + k).copied().unwrap_or(0.0).max(0.0) * force_ratio)
        .collect();
    multipliers
}

/// An interior-point answer can end a hair outside a cone (about 1e-10 of the force
/// scale). Raising each such normal force by its cone excess puts it on the cone, at the
/// price of an equilibrium error of the same hair; the caller keeps the result only if
/// every residual is then within tolerance.
fn push_into_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            force + contact.normal() * crate::check::law_excess(contact, force, torsion)
        })
        .collect()
}

/// The other way back into the cones: each force outside its cone replaced by its
/// Euclidean projection onto it ([`Coulomb::precise_projection`]), the least
/// change of force. Where a friction coefficient is small the excess is a tangential
/// error divided by it, many times the force error that caused it, and raising the
/// normal force by it costs the equilibrium that much; the projection moves the force
/// by about the error itself, mostly tangentially. A soft finger's force and torsion are
/// projected onto its cone together; a frictionless contact's force onto its normal ray.
fn project_into_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut projected_torsions = torsions.to_vec();
    let projected = problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            if crate::check::law_excess(contact, force, torsion) == 0.0 {
                return *force;
            }
            let local = contact.local_force(force);
            if contact.friction().is_frictionless() {
                return contact.world_force([local[0].max(0.0), 0.0, 0.0]);
            }
            if contact.is_soft() {
                let cone = SoftFinger::new(contact.friction().mu(), contact.torsional_friction());
                let (r, _) = cone.projection_with([local[0], local[1], local[2], torsion]);
                projected_torsions[index] = r[3];
                return contact.world_force([r[0], r[1], r[2]]);
            }
            contact.world_force(Coulomb::new(contact.friction().mu()).precise_projection(local))
        })
        .collect();
    (projected, projected_torsions)
}

/// A third way into the cones, for the check's own round-off (`check::Residuals::exact_upper_bounds`): each
/// force whose excess, raised by the bound on its round-off, is above zero gets its
/// tangential part shrunk until the computed excess is twice that bound below zero, so
/// that the force is inside its cone in exact arithmetic. Where a friction coefficient
/// is tiny the bound is `|f| eps / mu`, many times the tolerance, while the tangential
/// change it takes is only a few ulps of `|f|`: the equilibrium hardly moves. A soft
/// finger's torsion shrinks with its tangential force.
fn pull_inside_laws(
    problem: &Problem,
    forces: &[Vector3<f64>],
    torsions: &[f64],
) -> (Vec<Vector3<f64>>, Vec<f64>) {
    let mut pulled_torsions = torsions.to_vec();
    let pulled = problem
        .contacts()
        .iter()
        .zip(forces)
        .enumerate()
        .map(|(index, (contact, force))| {
            let torsion = crate::check::torsion_at(torsions, index);
            let round_off = crate::check::law_excess_round_off(contact, force, torsion);
            if crate::check::signed_law_excess(contact, force, torsion) + round_off <= 0.0 {
                return *force;
            }
            let [normal, tangent, bitangent] = contact.local_force(force);
            if contact.friction().is_frictionless() {
                return contact.world_force([normal.max(0.0), 0.0, 0.0]);
            }
            let reach = if contact.is_soft() {
                SoftFinger::new(contact.friction().mu(), contact.torsional_friction())
                    .reach_of([tangent, bitangent, torsion])
            } else {
                Coulomb::new(contact.friction().mu()).reach_of([tangent, bitangent])
            };
            let allowed = (normal - 2.0 * round_off).max(0.0);
            if !reach.is_finite() || reach <= allowed {
                return *force;
            }
            let shrink = allowed / reach;
            if contact.is_soft() {
                pulled_torsions[index] = torsion * shrink;
            }
            contact.world_force([normal, tangent * shrink, bitangent * shrink])
        })
        .collect();
    (pulled, pulled_torsions)
}

/// Each capped normal force above its cap lowered to it (less the bound on its own
/// round-off): an interior-point answer on a binding cap ends a hair above it.
fn lower_to_caps(problem: &Problem, forces: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(contact, force)| match contact.max_normal_force() {
            Some(max) => {
                let normal = contact.normal().dot(force);
                let size = crate::numeric::stable_norm(force.iter().copied());
                let allowed = max * (1.0 - 4.0 * f64::EPSILON) - 64.0 * f64::EPSILON * size;
                if normal > allowed {
                    force - contact.normal() * (normal - allowed)
                } else {
                    *force
                }
            }
            None => *force,
        })
        .collect()
}

/// World forces with their evidence.
pub(crate) type Checked = (Vec<Vector3<f64>>, Evidence);

/// `forces` if they pass every residual check of `problem`, else the first of their
/// polished versions that does (`push_into_laws`, `pull_inside_laws` of them and
/// of their projection, `project_into_laws`); the
/// unpolished forces and their evidence when none does.
pub(crate) fn checked_forces(
    problem: &Problem,
    forces: Vec<Vector3<f64>>,
) -> Result<Checked, Checked> {
    let ((forces, _, evidence), passed) = checked_loads(problem, forces, Vec::new());
    if passed {
        Ok((forces, evidence))
    } else {
        Err((forces, evidence))
    }
}

/// World forces and torsions with their evidence.
pub(crate) type CheckedLoads = (Vec<Vector3<f64>>, Vec<f64>, Evidence);

/// [`checked_forces`] of forces with torsions, and whether they (or the polished
/// version returned) pass; with force caps, each polished version is tried lowered to
/// the caps too ([`lower_to_caps`]).
pub(crate) fn checked_loads(
    problem: &Problem,
    forces: Vec<Vector3<f64>>,
    torsions: Vec<f64>,
) -> (CheckedLoads, bool) {
    let evidence = Evidence::with_torsion(problem, &forces, &torsions);
    if evidence.feasible {
        return ((forces, torsions, evidence), true);
    }
    let (projected, projected_torsions) = project_into_laws(problem, &forces, &torsions);
    let (pulled, pulled_torsions) = pull_inside_laws(problem, &forces, &torsions);
    let (pulled_projection, pulled_projection_torsions) =
        pull_inside_laws(problem, &projected, &projected_torsions);
    let mut candidates = vec![
        (
            push_into_laws(problem, &forces, &torsions),
            torsions.clone(),
        ),
        (pulled, pulled_torsions),
        (pulled_projection, pulled_projection_torsions),
        (projected, projected_torsions),
    ];
    if problem
        .contacts()
        .iter()
        .any(|contact| contact.max_normal_force().is_some())
    {
        let capped: Vec<_> = candidates
            .iter()
            .chain(std::iter::once(&(forces.clone(), torsions.clone())))
            .map(|(forces, torsions)| (lower_to_caps(problem, forces), torsions.clone()))
            .collect();
        candidates.extend(capped);
    }
    for (polished, polished_torsions) in candidates {
        let polished_evidence = Evidence::with_torsion(problem, &polished, &polished_torsions);
        if polished_evidence.feasible {
            return ((polished, polished_torsions, polished_evidence), true);
        }
    }
    ((forces, torsions, evidence), false)
}

/// Whether all-zero forces are a valid grasp: a zero load, and joint limits that allow
/// zero torque.
fn zero_force_is_optimal(problem: &Problem) -> bool {
    problem.load().is_zero() && problem.limits_allow_zero_force()
}

/// One solve of the main program: Clarabel's answer and the evidence of its (possibly
/// cone-polished) forces.
struct Attempt {
    answer: Answer,
    evidence: Evidence,
    /// What the dual of an accepted answer proves (see [`Attempt::bound`]).
    lower_bound: Option<crate::certify::LowerBound>,
    /// The objective's norm of the forces, set with the bound.
    objective_norm: f64,
    /// What `feasible` allows the problem's residuals (for [`Attempt::tolerant_bound`]).
    tolerance: crate::certify::Tolerance,
    /// The bound loosened to hold for every grasp within that tolerance
    /// (`certify::tolerant_lower_bound`), set with the bound: the one reported, so that
    /// any two answers' certified intervals overlap. (The verdicts use `lower_bound`.)
    tolerant_bound: Option<f64>,
}

impl Attempt {
    /// `answer` judged: its forces (in `units`) and their residuals; no bound yet.
    fn of(problem: &Problem, answer: Answer, units: Frame) -> Attempt {
        let (forces, torsions) = if zero_force_is_optimal(problem) {
            // Nothing to balance and nothing forcing a finger to push: the objective is
            // non-negative and zero forces reach it, exactly. The interior-point answer
            // would be zero only to its tolerance, which no relative check can judge.
            (vec![Vector3::zeros(); problem.contacts().len()], Vec::new())
        } else {
            (
                world_forces(problem, &answer.x, units),
                program::torsions(problem, &answer.x, units),
            )
        };
        let evidence = if answer.is_solved() {
            checked_loads(problem, forces, torsions).0.2
        } else {
            Evidence::with_torsion(problem, &forces, &torsions)
        };
        Attempt {
            answer,
            evidence,
            lower_bound: None,
            objective_norm: 0.0,
            tolerance: crate::certify::Tolerance::of(problem),
            tolerant_bound: None,
        }
    }

    /// Clarabel called it solved and its forces pass our residual checks.
    fn accepted(&self) -> bool {
        self.answer.is_solved() && self.evidence.feasible
    }

    /// Checks the dual of an accepted answer: the lower bound its multipliers prove.
    fn bound(
        &mut self,
        scaled: &crate::certify::Scaled,
        objective: Objective,
        friction_model: FrictionModel,
        force_ratio: f64,
    ) {
        self.objective_norm = match objective {
            Objective::Total => self.evidence.norm,
            Objective::Normal => self.evidence.normal_norm,
        };
        if self.accepted() {
            let multipliers = multipliers_with_limits(&self.answer.z, scaled, force_ratio);
            let bound =
                crate::certify::lower_bound(scaled, objective, friction_model, &multipliers);
            self.lower_bound = Some(bound);
            self.tolerant_bound = Some(crate::certify::tolerant_lower_bound(
                scaled,
                friction_model,
                &multipliers,
                bound,
                &self.tolerance,
            ));
        }
    }

    /// How far the answer's norm may be above the optimum, relative to the larger of
    /// it and the force scale: infinite without a bound.
    fn gap(&self, force_scale: f64) -> f64 {
        let Some(bound) = self.lower_bound.filter(|_| self.accepted()) else {
            return f64::INFINITY;
        };
        let norm = self.objective_norm;
        ((norm - bound.norm) / norm.max(force_scale)).max(0.0)
    }

    fn certified(&self, force_scale: f64) -> bool {
        self.gap(force_scale) <= OPTIMALITY_GAP
    }

    /// Accepted where the other is not, or a tighter certified interval `[lower, norm]`.
    fn better_than(&self, other: &Attempt) -> bool {
        (self.accepted() && !other.accepted()) || self.width() < other.width()
    }

    /// The width of the certified interval `[lower, norm]` (infinite without one).
    fn width(&self) -> f64 {
        match self.lower_bound {
            Some(bound) if self.accepted() => (self.objective_norm - bound.norm).max(0.0),
            _ => f64::INFINITY,
        }
    }
}

fn attempt(
    runner: &mut dyn Runner,
    problem: &Problem,
    program: &ConicProgram,
    units: Frame,
    precision: Precision,
    budget: &Budget,
) -> Result<Attempt, SolveError> {
    let answer = runner.run(ProgramKind::Main, program, precision, budget)?;
    Ok(Attempt::of(problem, answer, units))
}

/// Decides what an unsolved (or solved but unverified) main program means, given the
/// closest-grasp program's outcome: `infeasible` only with a Farkas certificate that
/// [`crate::certify::infeasibility`] accepts for forces up to
/// [`INFEASIBILITY_FORCE_BOUND`] times the force scale; otherwise the conic solver merely
/// failed to certify anything, which is reported as `inaccurate`.
fn classify_unsolved(
    solution: &mut Solution,
    problem: &Problem,
    solver_status: &str,
    outcome: ClosestOutcome,
    force_scale: f64,
) {
    let Some(proof) = outcome.proved(force_scale) else {
        solution.status = Status::Inaccurate;
        solution.detail = Some(match &outcome.closest {
            Some(closest) => format!(
                "the conic solver ended with status {solver_status}; its answer did not pass \
                 the residual checks, and no certificate of infeasibility could be verified \
                 (the closest grasp found leaves an unbalanced wrench of {:.1e})",
                closest.residual
            ),
            None => format!(
                "the conic solver ended with status {solver_status}; its answer did not pass \
                 the residual checks, and no certificate of infeasibility could be verified"
            ),
        });
        return;
    };
    solution.status = Status::Infeasible;
    solution.contacts.clear();
    solution.feasible = false;
    let bound = if proof.force_bound.is_finite() {
        format!(
            "no grasp with contact forces up to {:.3e} balances it",
            proof.force_bound
        )
    } else {
        "no grasp of any size balances it".to_owned()
    };
    match outcome.closest {
        Some(mut closest) => {
            let forces: Vec<Vector3<f64>> =
                closest.contacts.iter().map(ContactForce::world).collect();
            let torsions: Vec<f64> = closest
                .contacts
                .iter()
                .map(|contact| contact.torsion.unwrap_or(0.0))
                .collect();
            let evidence = Evidence::with_torsion(problem, &forces, &torsions);
            solution.norm = evidence.norm;
            solution.normal_norm = evidence.normal_norm;
            solution.residuals = evidence.residuals;
            // `feasible` keeps its definition (every residual within tolerance) whatever
            // the status: a load within tolerance of one the grasp holds is `feasible`
            // beside the proof that the grasp does not hold it exactly.
            solution.feasible = evidence.feasible;
            closest.certificate = Some(proof.into());
            solution.closest = Some(closest);
            solution.detail = Some(infeasible_detail(&bound, evidence.feasible));
        }
        None => {
            solution.detail = Some(format!(
                "no force inside the friction cones satisfies the joint torque limits (a \
                 Farkas certificate, checked: {bound})"
            ));
        }
    }
}

/// The `detail` of an `infeasible` answer with a closest grasp, `bound` what its checked
/// Farkas certificate rules out; `within_tolerance` when the closest grasp's residuals
/// are within the tolerance that defines `feasible` (then the answer is `feasible`).
fn infeasible_detail(bound: &str, within_tolerance: bool) -> String {
    let mut detail = format!(
        "no grasp inside the friction cones and torque limits balances the load (a Farkas \
         certificate, checked: {bound}); norms and residuals describe the closest grasp"
    );
    if within_tolerance {
        detail.push_str(
            "; its residuals are within the feasibility tolerance: the load is within \
             tolerance of one the grasp holds",
        );
    }
    detail
}

/// Clarabel's certificate of a main program it found primal infeasible (`A^T z = 0`,
/// `b . z < 0`, `z` in the dual cones), read as a Farkas direction on the equilibrium and
/// torque rows and checked by [`crate::certify::infeasibility`]; `None` for any other
/// status or a certificate that proves nothing.
fn main_program_certificate(
    answer: &Answer,
    scaled: &crate::certify::Scaled,
    friction_model: FrictionModel,
) -> Option<crate::certify::Infeasibility> {
    use ::clarabel::solver::SolverStatus;
    if !matches!(
        answer.status,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
    ) {
        return None;
    }
    let multipliers = multipliers_with_limits(&answer.z, scaled, 1.0);
    crate::certify::infeasibility(scaled, friction_model, &multipliers)
}

/// What the closest-grasp program found, and what its dual proves.
struct ClosestOutcome {
    closest: Option<Closest>,
    proof: Option<crate::certify::Infeasibility>,
}

impl ClosestOutcome {
    /// The proof, if it rules out enough to claim `infeasible`: every grasp with forces
    /// up to [`INFEASIBILITY_FORCE_BOUND`] times the force scale.
    fn proved(&self, force_scale: f64) -> Option<crate::certify::Infeasibility> {
        self.proof
            .filter(|proof| proof.force_bound >= INFEASIBILITY_FORCE_BOUND * force_scale)
    }
}

/// The least-unbalanced grasp inside the friction model and torque limits (`None` when
/// the program has no solution: the torque limits may admit no force inside the friction
/// model at all), with the infeasibility its dual proves, at Clarabel's tight
/// tolerances and, failing a proof, at its standard ones.
fn closest_grasp(
    runner: &mut dyn Runner,
    problem: &Problem,
    friction_model: FrictionModel,
    units: Frame,
    scaled: &crate::certify::Scaled,
    budget: &Budget,
) -> Result<ClosestOutcome, SolveError> {
    let program = closest_program(problem, ContactLaw::Friction(friction_model), units);
    let mut best: Option<ClosestOutcome> = None;
    for precision in [Precision::Tight, Precision::Standard] {
        let answer = runner.run(ProgramKind::Closest, &program, precision, budget)?;
        let multipliers = multipliers_with_limits(&answer.z, scaled, 1.0);
        let proof = crate::certify::infeasibility(scaled, friction_model, &multipliers);
        let closest = answer.is_solved().then(|| {
            let forces = world_forces(problem, &answer.x, units);
            let torsions = program::torsions(problem, &answer.x, units);
            // In the grasp's frame, as the residuals are: force, and moment about the
            // centre (over the length for the norm; in world units in `wrench`).
            let unbalanced = crate::check::unbalanced_wrench_with(problem, &forces, &torsions);
            let mut wrench = [0.0; 6];
            for row in 0..6 {
                let length = if row < 3 { 1.0 } else { units.length };
                wrench[row] = saturated(unbalanced[row] * length);
            }
            Closest {
                residual: saturated(stable_norm(unbalanced.iter().copied())),
                wrench,
                about: [units.centre.x, units.centre.y, units.centre.z],
                contacts: ContactForce::from_world_with_torsion(problem, &forces, &torsions),
                certificate: None,
            }
        });
        let found = ClosestOutcome { closest, proof };
        let bound = |outcome: &ClosestOutcome| outcome.proof.map_or(0.0, |proof| proof.force_bound);
        let proved = found.proved(units.force).is_some();
        // The standard tolerances may prove less than the tight ones did: keep the
        // stronger proof (or, with none, the tight solve's closest grasp).
        if best.as_ref().is_none_or(|kept| bound(&found) > bound(kept)) {
            best = Some(found);
        }
        if proved {
            break;
        }
    }
    best.ok_or_else(|| SolveError::Solver("the closest-grasp program was never run".to_owned()))
}

fn elapsed_us(started: Instant) -> u64 {
    u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX)
}
