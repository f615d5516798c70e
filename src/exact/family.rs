//! A family of related exact solves on persistent solvers: the loads of one grasp (Boyd
//! and Wegbreit's family of related force problems), the steps of a bisection over a
//! friction factor, the twelve unit wrenches of a force-closure test, or candidates of
//! one shape in a batch.
//!
//! Every program but `load_margin`'s margin program goes to the structured
//! interior-point solver first, as a one-off solve does ([`super::structured`]), on the
//! family's own workspace: a program of the last one's shape allocates nothing in it.
//! What it does not take or does not solve goes to Clarabel, on the kept solvers below;
//! a whole solve whose optimum its answers do not certify as exactly as Clarabel's, and
//! a verdict they prove neither way, is done again on them. The margin programs are
//! Clarabel's.
//!
//! Building a Clarabel solver does work that depends on the program's shape only: the
//! equilibration, the KKT matrix's assembly, its fill-reducing ordering and symbolic
//! factorisation, the allocation of every work vector. A [`Family`] keeps the solvers it
//! built (at most [`MAX_SOLVERS`], the least recently used dropped first), each for one
//! [`ProgramKind`], precision and shape (dimensions, cones, and the sparsity of `P` and
//! `A`, structural zeros kept); a program that matches one overwrites its data
//! (`update_P`, `update_q`, `update_A`, `update_b`) and solves again, any other gets a
//! new solver. The interior-point method
//! itself starts cold either way (Clarabel has no warm start).
//!
//! What does start warm is a solve of another load on the grasp of the family's last
//! optimum (objective `total`, friction cones): Newton steps on the dual from that
//! optimum's multipliers (`super::polish`), which a load change moves little, answer it
//! without an interior-point run when our checks certify the point they reach; when they
//! do not, the solve goes on as above ([`FamilyCounts::warm_starts`] counts the others).
//! Any other such solve tries the same steps first from the least-norm multipliers, as
//! a one-off solve does ([`FamilyCounts::newton_answers`]). Once a warm start has
//! answered on a grasp, the family also keeps that grasp prepared for its next load
//! (`super::prepared`: the main program, the scaled data and the dual, into which the
//! next load's six equilibrium rows and wrench are written), so that from the third load
//! on a grasp no program is built at all ([`FamilyCounts::prepared`]).
//!
//! The certification is the cold solve's, line for line ([`solve`]):
//! a family answer claims nothing its checks did not verify. Clarabel applies the first
//! program's equilibration to every later one, which suits programs of one grasp well
//! and others less: a kept solver whose data have drifted far from it is built again,
//! and a plain solve a kept solver leaves `inaccurate` is solved again cold, so that
//! reuse does not lose a certificate the cold solve would find there.

use clarabel::algebra::CscMatrix;
use clarabel::solver::DefaultSolver;

use super::certificate::{Certificate, ConicSolver, NEWTON_NOTE, PREPARED_NOTE, WARM_NOTE};
use super::clarabel::{
    Answer, Precision, ProgramKind, Runner, Zeros, new_solver, settings_for, solve_within, to_csc,
    to_csc_upper,
};
use super::fallback::{count_fallback, not_certified_as_clarabel, say_solved_by_clarabel};
use super::feasibility::{Verdict, verdict};
use super::options::ExactOptions;
use super::prepared::PreparedGrasp;
use super::program::{Cone, ConicProgram};
use super::solve::solve;
use super::stages::{WarmStart, certified_from, certified_with};
use super::structured::{StructuredSolver, try_program};
use crate::budget::Budget;
use crate::error::SolveError;
use crate::method::{ContactLaw, FrictionModel, Objective};
use crate::model::Problem;
use crate::solution::{Solution, Status};

/// The most solvers a family keeps: enough for every program kind at both precisions and
/// a few shapes (the two objectives, grasps of a few sizes), few enough that a batch
/// of every shape keeps its memory bounded.
const MAX_SOLVERS: usize = 16;

/// Persistent solvers for a family of programs of one shape; see the module.
pub struct Family {
    slots: Vec<Slot>,
    counts: FamilyCounts,
    /// False for [`Family::cold`]: every run builds its own solver.
    keep: bool,
    /// The structured solver's workspace, tried first; `None` for Clarabel alone
    /// ([`Family::clarabel`], and while a solve or a verdict is done again on Clarabel:
    /// `Family::on_clarabel`).
    structured: Option<Box<StructuredSolver>>,
    /// The last optimum under `total` with cones: its grasp and its program's duals, the
    /// warm start of the next load on that grasp.
    last_optimum: Option<LastOptimum>,
}

struct LastOptimum {
    contacts: Vec<crate::model::Contact>,
    objective: Objective,
    friction_model: FrictionModel,
    z: Vec<f64>,
    force_unit: f64,
    /// The grasp's program, scaled data and dual, once a warm start has answered on it
    /// (`super::prepared`).
    prepared: Option<PreparedGrasp>,
}

impl Default for Family {
    fn default() -> Family {
        Family::new()
    }
}

/// How a family's runs went: programs the structured solver answered, and those it
/// handed to Clarabel; Clarabel solvers built (`rescaled` of them because a kept
/// solver's data had drifted too far from its equilibration), solvers reused with
/// updated data, plain solves and verdicts done again on Clarabel because the structured
/// answers did not certify them (`clarabel_retries`), plain solves done again cold
/// because a kept Clarabel solver's answer was `inaccurate`, and the interior-point
/// iterations of every run (a program the structured solver handed over counts its
/// iterations there and Clarabel's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FamilyCounts {
    pub structured: u64,
    pub delegated: u64,
    pub clarabel_retries: u64,
    pub built: u64,
    pub rescaled: u64,
    pub reused: u64,
    pub cold_retries: u64,
    /// Interior-point iterations over every run (the work itself: reusing a solver does
    /// not save it, Clarabel having no warm start; a solve the Newton steps on the dual
    /// answer, warm or from the least-norm multipliers, runs none).
    pub iterations: u64,
    /// Solves answered from the last load's multipliers on the same grasp, without an
    /// interior-point run (objective `total`, friction cones).
    pub warm_starts: u64,
    /// Of those, the solves answered on the grasp kept prepared for another load
    /// (`super::prepared`): its program, scaled data and dual reused, only the load
    /// written in.
    pub prepared: u64,
    /// Solves without a warm start answered by Newton steps on the dual from the
    /// least-norm multipliers, without an interior-point run ([`NEWTON_NOTE`]).
    pub newton_answers: u64,
}

struct Slot {
    kind: ProgramKind,
    precision: Precision,
    shape: Shape,
    /// The magnitudes of the data the solver was built for (and equilibrated to).
    magnitudes: Magnitudes,
    solver: DefaultSolver<f64>,
}

/// How far a kept solver's data may drift from the data it was built for, per row and
/// per column of `A`, before it is built again: Clarabel equilibrates once, at
/// construction, and applies that scaling to every update, which suits data of about
/// the same magnitudes (one grasp's loads change `b` only; a friction search's cone rows
/// shrink with its factor, by orders of magnitude from its first step to its last).
const DRIFT: f64 = 4.0;

/// The largest magnitude in each row and each column of `A`.
#[derive(Debug, Clone, PartialEq)]
struct Magnitudes {
    rows: Vec<f64>,
    columns: Vec<f64>,
}

impl Magnitudes {
    fn of(matrix: &CscMatrix<f64>) -> Magnitudes {
        let mut rows = vec![0.0_f64; matrix.m];
        let mut columns = vec![0.0_f64; matrix.n];
        for column in 0..matrix.n {
            for entry in matrix.colptr[column]..matrix.colptr[column + 1] {
                let size = matrix.nzval[entry].abs();
                rows[matrix.rowval[entry]] = rows[matrix.rowval[entry]].max(size);
                columns[column] = columns[column].max(size);
            }
        }
        Magnitudes { rows, columns }
    }

    /// Within [`DRIFT`] of `other` everywhere (an empty row or column only where
    /// `other`'s is empty too).
    fn near(&self, other: &Magnitudes) -> bool {
        let close =
            |a: &f64, b: &f64| (*a == 0.0 && *b == 0.0) || (*a <= DRIFT * *b && *b <= DRIFT * *a);
        self.rows.len() == other.rows.len()
            && self.columns.len() == other.columns.len()
            && self.rows.iter().zip(&other.rows).all(|(a, b)| close(a, b))
            && self
                .columns
                .iter()
                .zip(&other.columns)
                .all(|(a, b)| close(a, b))
    }
}

/// What a kept solver's data must match to be updated in place.
#[derive(Debug, Clone, PartialEq)]
struct Shape {
    cones: Vec<Cone>,
    p: Pattern,
    a: Pattern,
}

#[derive(Debug, Clone, PartialEq)]
struct Pattern {
    nrows: usize,
    ncols: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
}

impl Pattern {
    fn of(matrix: &CscMatrix<f64>) -> Pattern {
        Pattern {
            nrows: matrix.m,
            ncols: matrix.n,
            colptr: matrix.colptr.clone(),
            rowval: matrix.rowval.clone(),
        }
    }

    fn matches(&self, matrix: &CscMatrix<f64>) -> bool {
        self.nrows == matrix.m
            && self.ncols == matrix.n
            && self.colptr == matrix.colptr
            && self.rowval == matrix.rowval
    }
}

impl std::fmt::Debug for Family {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("Family")
            .field("solvers", &self.slots.len())
            .field("counts", &self.counts)
            .finish()
    }
}

impl Family {
    pub fn new() -> Family {
        Family {
            slots: Vec::new(),
            counts: FamilyCounts::default(),
            keep: true,
            structured: Some(Box::default()),
            last_optimum: None,
        }
    }

    /// A family that keeps no Clarabel solver: a program the structured solver leaves
    /// gets a new one, as a one-off [`solve`] does. The same measures and
    /// certificates, without the reuse: the baseline the reuse is measured against
    /// (`benches/quality.rs`).
    pub fn cold() -> Family {
        Family {
            keep: false,
            ..Family::new()
        }
    }

    /// Clarabel alone, its solvers kept: the measures as they were solved before the
    /// structured solver, for comparison (`benches/quality.rs`).
    pub fn clarabel() -> Family {
        Family {
            structured: None,
            ..Family::new()
        }
    }

    /// What the family's runs have done so far.
    pub fn counts(&self) -> FamilyCounts {
        self.counts
    }

    /// As [`solve`] within a budget (the solution alone), on the family's solvers.
    pub fn solve_within(
        &mut self,
        problem: &Problem,
        objective: Objective,
        friction_model: FrictionModel,
        budget: &Budget,
    ) -> Result<Solution, SolveError> {
        self.solve_certified_within(problem, objective, friction_model, budget)
            .map(|(solution, _)| solution)
    }

    /// As [`solve`] within a budget, on the family's solvers; an `inaccurate`
    /// answer is solved again cold (see the module).
    pub fn solve_certified_within(
        &mut self,
        problem: &Problem,
        objective: Objective,
        friction_model: FrictionModel,
        budget: &Budget,
    ) -> Result<(Solution, Certificate), SolveError> {
        // Another load on the grasp of the last optimum: start from its multipliers
        // (Boyd and Wegbreit's warm start for a family of related problems). Not for the
        // baselines (`cold`, `clarabel`), which measure what the reuse gains.
        let warms = self.keep && self.structured.is_some();
        let same_grasp = warms
            && self.last_optimum.as_ref().is_some_and(|last| {
                last.objective == objective
                    && last.friction_model == friction_model
                    && last.contacts.as_slice() == problem.contacts()
            });
        let mut last = if same_grasp {
            self.last_optimum.take()
        } else {
            None
        };
        let (warm, prepared) = match last.as_mut() {
            Some(last) => (
                Some(WarmStart {
                    z: &last.z,
                    force_unit: last.force_unit,
                }),
                Some(&mut last.prepared),
            ),
            None => (None, None),
        };
        let outcome =
            self.solve_certified_from(problem, objective, friction_model, budget, warm, prepared);
        let optimum = match &outcome {
            Ok((solution, certificate)) => {
                for note in &certificate.notes {
                    if note == WARM_NOTE {
                        self.counts.warm_starts += 1;
                    } else if note == PREPARED_NOTE {
                        self.counts.prepared += 1;
                    } else if note == NEWTON_NOTE {
                        self.counts.newton_answers += 1;
                    }
                }
                (warms
                    && solution.status == Status::Optimal
                    && objective == Objective::Total
                    && friction_model == FrictionModel::Cone)
                    .then(|| (certificate.z.clone(), certificate.force_unit))
            }
            Err(_) => None,
        };
        match (optimum, last) {
            // Kept for the next load; the grasp's contacts copied only when new.
            (Some((z, force_unit)), last) => {
                let (contacts, prepared) = match last {
                    Some(last) => (last.contacts, last.prepared),
                    None => (problem.contacts().to_vec(), None),
                };
                self.last_optimum = Some(LastOptimum {
                    contacts,
                    objective,
                    friction_model,
                    z,
                    force_unit,
                    prepared,
                });
            }
            // No new optimum: the last one stays (another load may follow).
            (None, Some(last)) => self.last_optimum = Some(last),
            (None, None) => {}
        }
        outcome
    }

    fn solve_certified_from(
        &mut self,
        problem: &Problem,
        objective: Objective,
        friction_model: FrictionModel,
        budget: &Budget,
        warm: Option<WarmStart<'_>>,
        prepared: Option<&mut Option<PreparedGrasp>>,
    ) -> Result<(Solution, Certificate), SolveError> {
        let before = self.counts.structured;
        let mut kept = certified_from(
            self,
            problem,
            objective,
            friction_model,
            budget,
            warm,
            prepared,
        )?;
        // Only an answer the structured solver had a part in is its to fail.
        let structured_ran = self.counts.structured > before;
        let mut not_certified = None;
        if structured_ran {
            match not_certified_as_clarabel(&kept.0, &kept.1) {
                None => kept.1.solver = ConicSolver::Structured,
                Some(reason) => {
                    // As the one-off solve: the whole solve again on Clarabel (this
                    // family's kept solvers), said in `detail`.
                    self.counts.clarabel_retries += 1;
                    count_fallback();
                    kept = self.on_clarabel(|family| {
                        certified_with(family, problem, objective, friction_model, budget)
                    })?;
                    say_solved_by_clarabel(&mut kept.0, &reason);
                    not_certified = Some(reason);
                }
            }
        }
        if kept.0.status != Status::Inaccurate || !self.keep {
            return Ok(kept);
        }
        // A kept Clarabel solver left it `inaccurate`: a new one, as a one-off solve on
        // Clarabel (the structured solver has had its turn).
        self.counts.cold_retries += 1;
        let mut cold = solve(
            problem,
            &ExactOptions::new(objective, friction_model)
                .within(budget)
                .using(ConicSolver::Clarabel),
        )?;
        if let Some(reason) = not_certified {
            say_solved_by_clarabel(&mut cold.0, &reason);
        }
        Ok(cold)
    }
}

impl Family {
    /// [`verdict`] on the family's solvers. A verdict of neither that the
    /// structured solver had a part in is sought again on Clarabel's kept solvers: near
    /// the boundary of the held loads it proves either side less often. It is not
    /// sought again cold: there, the cold solve certified no more often than a kept
    /// Clarabel solver (measured: 32 such verdicts cold against 24 kept over the bench's
    /// friction searches), and the searches that ask go on without it.
    pub(crate) fn verdict(
        &mut self,
        problem: &Problem,
        law: ContactLaw,
        budget: &Budget,
    ) -> Result<Verdict, SolveError> {
        let before = self.counts.structured;
        let found = verdict(self, problem, law, budget)?;
        if found != Verdict::Unknown || self.counts.structured == before {
            return Ok(found);
        }
        self.counts.clarabel_retries += 1;
        self.on_clarabel(|family| verdict(family, problem, law, budget))
    }

    /// Runs `work` with the structured solver set aside: on Clarabel's solvers alone.
    fn on_clarabel<T>(&mut self, work: impl FnOnce(&mut Family) -> T) -> T {
        let workspace = self.structured.take();
        let done = work(self);
        self.structured = workspace;
        done
    }
}

impl Runner for Family {
    /// With the structured solver (not for Clarabel alone, nor while a solve is done
    /// again on Clarabel).
    fn newton_first(&self) -> bool {
        self.structured.is_some()
    }

    fn run(
        &mut self,
        kind: ProgramKind,
        program: &ConicProgram,
        precision: Precision,
        budget: &Budget,
    ) -> Result<Answer, SolveError> {
        // Every program but the margin program (a load's largest or least multiple),
        // which stays Clarabel's: on the structured solver its brackets stayed wide and
        // a least multiple went unfound (tests/core/quality.rs).
        let structured = !matches!(kind, ProgramKind::Margin);
        if structured && let Some(solver) = self.structured.as_deref_mut() {
            match try_program(solver, kind, program, precision, budget)? {
                Ok(answer) => {
                    self.counts.structured += 1;
                    self.counts.iterations += answer.iterations;
                    return Ok(answer);
                }
                // Outside its class or not solved: Clarabel's, below.
                Err((_why, iterations)) => {
                    self.counts.delegated += 1;
                    self.counts.iterations += iterations;
                }
            }
        }
        if !self.keep {
            self.counts.built += 1;
            let answer = super::clarabel::run(program, precision, budget)?;
            self.counts.iterations += answer.iterations;
            return Ok(answer);
        }
        budget.poll().map_err(SolveError::Stopped)?;
        let p = to_csc_upper(&program.p, Zeros::Keep);
        let a = to_csc(&program.a, Zeros::Keep);
        let matching = self.slots.iter().position(|slot| {
            slot.kind == kind
                && slot.precision == precision
                && slot.shape.cones == program.cones
                && slot.shape.p.matches(&p)
                && slot.shape.a.matches(&a)
        });
        let magnitudes = Magnitudes::of(&a);
        let reusable = match matching {
            Some(index) if self.slots[index].magnitudes.near(&magnitudes) => Some(index),
            Some(index) => {
                // The same shape, but data the kept equilibration no longer suits.
                self.slots.remove(index);
                self.counts.rescaled += 1;
                None
            }
            None => None,
        };
        let index = match reusable {
            Some(index) => {
                let solver = &mut self.slots[index].solver;
                let updated = solver
                    .update_P(&p.nzval)
                    .and_then(|()| solver.update_q(&program.q))
                    .and_then(|()| solver.update_A(&a.nzval))
                    .and_then(|()| solver.update_b(&program.b));
                updated.map_err(|error| {
                    SolveError::Solver(format!("the data update was refused: {error}"))
                })?;
                self.counts.reused += 1;
                index
            }
            None => {
                let solver = new_solver(program, &p, &a, settings_for(precision, true))?;
                if self.slots.len() >= MAX_SOLVERS {
                    // The least recently used goes (the slots are kept in order of use).
                    self.slots.remove(0);
                }
                self.slots.push(Slot {
                    kind,
                    precision,
                    shape: Shape {
                        cones: program.cones.clone(),
                        p: Pattern::of(&p),
                        a: Pattern::of(&a),
                    },
                    magnitudes,
                    solver,
                });
                self.counts.built += 1;
                self.slots.len() - 1
            }
        };
        // Most recently used last.
        let slot = self.slots.remove(index);
        self.slots.push(slot);
        let index = self.slots.len() - 1;
        let solver = &mut self.slots[index].solver;
        solve_within(solver, budget)?;
        let answer = Answer::copied(solver);
        self.counts.iterations += answer.iterations;
        Ok(answer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A family moves into a worker thread with its candidates.
    #[test]
    fn a_family_is_send() {
        fn send<T: Send>() {}
        send::<Family>();
    }
}
