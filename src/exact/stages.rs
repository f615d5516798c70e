//! The certified solve as stages: the prepared grasp, Newton steps on the dual, the
//! interior-point run at tight then standard tolerances, the refined frame, the polish,
//! and the verdict (the closest grasp when no optimum was accepted).

use std::sync::Arc;
use std::time::Instant;

use super::attempt::{Attempt, attempt, zero_force_is_optimal};
use super::certificate::{
    Certificate, ConicSolver, MAX_KKT_VIOLATION, NEWTON_NOTE, PREPARED_NOTE, WARM_NOTE,
    kkt_violation_in, kkt_violation_of,
};
use super::clarabel::{Answer, Precision, Runner};
use super::closest::{classify_unsolved, closest_grasp, main_program_certificate};
use super::multipliers::multipliers_of;
use super::polish;
use super::prepared::PreparedGrasp;
use super::program::{ConicProgram, main_program};
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{ContactLaw, FrictionModel, Method, Objective};
use crate::model::Problem;
use crate::scale::Frame;
use crate::solution::{Solution, Stage, Status};

/// A polished answer replaces the interior-point one when its certified interval is at
/// most this much wider, relative to the norm: both are then round-off apart in the
/// norm, and the polished forces are the optimum's to round-off.
const POLISH_GAP_SLACK: f64 = 1e-12;

/// An accepted optimum below this fraction of the load's force scale is solved again in
/// units of itself.
const REFINE_BELOW: f64 = 0.1;

/// The certified solve, its programs run by `runner`: a new solver each ([`Cold`](super::clarabel::Cold)) or a
/// [`Family`](super::family::Family)'s kept ones.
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
/// (a [`Family`](super::family::Family) keeps them), with the force unit of the program they came from.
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

fn elapsed_us(started: Instant) -> u64 {
    u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX)
}
