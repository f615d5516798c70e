//! The dual strategy (`"encoding": "dual"`, the default for the objective `total`): a
//! string is the 6 + K Lagrange multipliers of equilibrium and the torque limits (see
//! [`crate::dual`]); each offspring is drawn from a (mu/mu_w, lambda)-CMA-ES and joins
//! the expanding population, which is kept as the paper's archive (grown every generation,
//! halved at its ceiling). Every generation a Newton iterate of its own takes damped
//! Newton steps on the multipliers (`Dual::newton`, the Lamarckian step), and the forces
//! of the best string, of the CMA mean and of that iterate are corrected onto
//! equilibrium and repaired into the cones (`Dual::check`): that is where its feasible
//! answers come from.

use crate::dual::DualEvaluator;
use crate::ep::affine::{Evaluator, Laws, Score};
use crate::ep::cma::Cma;
use crate::ep::interrupt::{Interrupt, Interrupted};
use crate::ep::settings::EpSettings;
use crate::ep::state::Core;
use crate::method::Objective;
use crate::model::{Load, Problem};

/// The dual encoding first shrinks every cone and torque box by this much (scaled) so
/// that its corrected forces land strictly inside: the anchor...
const DUAL_MARGIN: f64 = 1e-3;
/// ...and, when the CMA-ES converges (step size below `DUAL_STALL` of the mean's size)
/// or runs away (mean beyond `DUAL_RUNAWAY` initial step sizes: the shrunk problem may
/// have no solution on a thin grasp) or `DUAL_ANCHOR_SEARCH` generations pass without an
/// anchor, shrinks the margin by this factor and restarts, down to this floor, below which
/// it gives up the anchor and keeps the true problem.
const DUAL_MARGIN_FACTOR: f64 = 0.1;
const DUAL_MARGIN_FLOOR: f64 = 1e-9;
const DUAL_STALL: f64 = 1e-10;
const DUAL_RUNAWAY: f64 = 1e4;
const DUAL_ANCHOR_SEARCH: u64 = 2000;
/// The CMA step size (relative to the mean's size) below which the dual run has
/// converged: the energy cannot resolve smaller steps.
const DUAL_SIGMA_TOLERANCE: f64 = 1e-13;
const DUAL_STALL_GENERATIONS: u64 = 100;
const DUAL_ROUND_OFF: f64 = 1e-14;
/// Newton steps on the Newton iterate per generation (they end early when one cannot
/// lower the energy).
const NEWTON_STEPS: usize = 3;
/// The residual (scaled) of Newton's iterate below which, when no step lowers its energy
/// any more, it stands at the optimum; after this many such generations the run has
/// converged (the checks of those generations have pulled its forces inside).
const NEWTON_SETTLED: f64 = 1e-12;
const NEWTON_SETTLED_GENERATIONS: u64 = 5;

/// The dual strategy's state: its evaluator, the CMA-ES that moves its strings, and
/// what the last generation's best string means in forces.
#[derive(Debug, Clone)]
pub struct Dual {
    evaluator: DualEvaluator,
    objective: Objective,
    cma: Cma,
    /// The initial CMA step size, for restarts.
    initial_sigma: f64,
    /// Scratch: a null-space string (the correction of a dual string's forces).
    corrected: Vec<f64>,
    /// `||r||`, `||r_n||` and the residual of the best string's (uncorrected) forces.
    best_norm: f64,
    best_normal_norm: f64,
    best_violation: f64,
    /// The best energy so far, and the generation that last improved it by more than
    /// round-off.
    best_energy: f64,
    last_improvement: u64,
    /// The margin that gave the latest anchor: where a new load's search starts.
    anchor_margin: f64,
    /// The Newton iterate and its energy under the current margin (infinite when the
    /// margin changed since).
    newton_string: Vec<f64>,
    newton_energy: f64,
    /// Generations in a row in which Newton's iterate stood at the optimum.
    newton_settled: u64,
}

impl Dual {
    /// The dual of the grasp that `evaluator` (a null-space evaluator) encodes, its
    /// CMA-ES started from the least-norm multipliers.
    pub(crate) fn new(
        problem: &Problem,
        objective: Objective,
        settings: &EpSettings,
        evaluator: &Evaluator,
    ) -> Dual {
        let mut dual = DualEvaluator::from_parts(
            evaluator.dual_parts(),
            evaluator.scaled_wrench(problem.load()),
            objective,
        );
        dual.set_margin(DUAL_MARGIN);
        let start = dual.least_norm_multipliers();
        let size = start.iter().map(|x| x * x).sum::<f64>().sqrt();
        let sigma = settings.mutation_scale * size.max(1.0);
        Dual {
            cma: Cma::new(dual.dimension(), settings.population, &start, sigma),
            initial_sigma: sigma,
            corrected: vec![0.0; evaluator.dimension()],
            evaluator: dual,
            objective,
            best_norm: 0.0,
            best_normal_norm: 0.0,
            best_violation: 0.0,
            best_energy: f64::INFINITY,
            last_improvement: 0,
            anchor_margin: DUAL_MARGIN,
            newton_string: Vec::new(),
            newton_energy: f64::INFINITY,
            newton_settled: 0,
        }
    }

    /// The string length `6 + K`.
    pub(crate) fn dimension(&self) -> usize {
        self.evaluator.dimension()
    }

    /// Multipliers around the least-norm balancing forces' (the CMA mean); the first
    /// string is those multipliers themselves.
    pub(crate) fn initial_value(&self, index: usize, coordinate: usize, unit: f64) -> f64 {
        let mean = self.cma.mean[coordinate];
        if index == 0 {
            mean
        } else {
            mean + self.initial_sigma * (2.0 * unit - 1.0)
        }
    }

    pub(crate) fn initialised(&mut self, core: &mut Core) {
        // The least-norm balancing forces (null-space string zero) are the first
        // feasible candidate: they hold a zero load by no force, and when strictly
        // inside every cone and limit they are an anchor from the start.
        let zero = vec![0.0; core.evaluator.dimension()];
        let score = core.evaluator.evaluate(&zero);
        core.evaluations += 1;
        if score.feasible {
            core.feasible.string.copy_from_slice(&zero);
            core.feasible.score = score;
            core.feasible.seen = true;
            if score.margin < 0.0 {
                core.anchor = core.evaluator.anchor(&zero);
            }
        }
        // Never interrupted: a whole check, as before any generation.
        let _whole = self.check(core, &Interrupt::NEVER);
    }

    /// A dual string's energy is -d(y); its forces are in the cones but not balanced, so
    /// it is never feasible itself (see [`Dual::check`]).
    pub(crate) fn evaluate(&mut self, core: &mut Core, index: usize) {
        let (string, slot) = core.population.string_and_score_mut(index);
        let energy = self.evaluator.evaluate(string);
        let (norm, normal_norm) = force_norms(&core.evaluator.laws, self.evaluator.forces());
        *slot = Score {
            energy,
            objective: match self.objective {
                Objective::Total => norm,
                Objective::Normal => normal_norm,
            },
            norm,
            normal_norm,
            violation: f64::INFINITY,
            margin: f64::INFINITY,
            unbalanced: f64::INFINITY,
            feasible: false,
        };
        core.evaluations += 1;
    }

    /// Re-evaluates the population; interrupted, the strings not reached keep their
    /// energies under the previous margin (the run ends there and answers from its best
    /// feasible string).
    fn reevaluate(&mut self, core: &mut Core, interrupt: &Interrupt) -> Result<(), Interrupted> {
        core.reevaluate_within(interrupt, |core, index| self.evaluate(core, index))
    }

    /// One generation: `population` offspring of the CMA-ES mean join the expanding
    /// population (halved at its ceiling, as in sec. 3), the CMA-ES learns from their
    /// ranks, and the best string and the mean are checked for a feasible answer.
    pub(crate) fn step(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
    ) -> Result<(), Interrupted> {
        core.generation += 1;
        for offspring in 0..core.settings.population {
            if let Err(why) = interrupt.poll() {
                self.cma.discard();
                core.population.sort();
                return Err(why);
            }
            if core.population.is_full() {
                core.population.sort();
                core.population.truncate(core.population.len() / 2);
            }
            self.cma.sample(&mut core.rng, &mut core.child);
            let child = &core.child;
            let index = core
                .population
                .push_with(|string| string.copy_from_slice(child));
            self.evaluate(core, index);
            let energy = core.population.score(index).energy;
            self.cma
                .record(offspring, core.population.string(index), energy);
        }
        let updated = self.cma.update(interrupt);
        core.population.sort();
        updated?;
        self.newton(core);
        let energy = core.population.score(0).energy;
        if energy < self.best_energy - DUAL_ROUND_OFF * energy.abs() {
            self.best_energy = energy;
            self.last_improvement = core.generation;
        }
        self.check(core, interrupt)?;
        if self.evaluator.margin() > 0.0 {
            core.search_generations += 1;
            let size = self.cma.mean.iter().map(|x| x * x).sum::<f64>().sqrt();
            // Running away: the shrunk problem has no solution and its dual is
            // unbounded. Stuck: converged on the shrunk problem without a corrected
            // string deep enough inside.
            let runaway = size > DUAL_RUNAWAY * self.initial_sigma;
            let stuck = self.cma.sigma <= DUAL_STALL * size.max(1.0)
                || core.generation - self.last_improvement >= DUAL_STALL_GENERATIONS
                || core.search_generations >= DUAL_ANCHOR_SEARCH;
            if runaway && core.anchor.is_none() {
                self.shrink_margin(core, interrupt)?;
            } else if stuck || runaway {
                // Shrink less (no anchor yet) or go to the true problem (this stage's
                // residual no longer falls below its margin), from where the ES stands:
                // the optimum moves by about the margin.
                let margin = self.evaluator.margin() * DUAL_MARGIN_FACTOR;
                let next = if core.anchor.is_some() || margin < DUAL_MARGIN_FLOOR {
                    0.0
                } else {
                    margin
                };
                self.evaluator.set_margin(next);
                self.margin_changed(core, interrupt)?;
            }
        }
        Ok(())
    }

    /// The Lamarckian step: a Newton iterate of its own, moved by Newton steps on the
    /// multipliers ([`DualEvaluator::newton_step`]) every generation, from where it
    /// stands or from the population's best string when the ES has found a better one.
    /// A string better than the population's best joins the population and becomes the
    /// CMA mean, so the ES samples around it. The ES still does what Newton cannot
    /// alone: it finds the side of the kinks (a cone's apex, a torque limit switching
    /// on) that Newton's local model does not see.
    fn newton(&mut self, core: &mut Core) {
        if self.objective != Objective::Total {
            // Under `normal` the dual is not smooth: no Newton step to take.
            return;
        }
        let newton = &mut self.evaluator;
        let best = core.population.score(0).energy;
        let mut string = std::mem::take(&mut self.newton_string);
        // The ES's best replaces the iterate only when better beyond round-off: at the
        // optimum their energies tie, and restarting from the ES's string every
        // generation would never let the iterate stand still there.
        if string.is_empty()
            || self.newton_energy.is_infinite()
            || best < self.newton_energy - DUAL_ROUND_OFF * self.newton_energy.abs()
        {
            string.clear();
            string.extend_from_slice(core.population.string(0));
        }
        let mut energy = f64::INFINITY;
        let mut stopped = false;
        for _ in 0..NEWTON_STEPS {
            match newton.newton_step(&mut string, energy, &mut core.evaluations) {
                Some(lower) => energy = lower,
                None => {
                    stopped = true;
                    break;
                }
            }
        }
        // Where the steps stopped: at the true problem's optimum when every moving
        // multiplier's gradient is at round-off, or no step lowers the energy with the
        // gradient below `NEWTON_SETTLED` (not merely no descent), and the forces balance
        // the load (a dual optimum's forces do, exactly).
        let at_optimum = stopped
            && (newton.newton_at_optimum() || newton.newton_stationarity() <= NEWTON_SETTLED);
        let at_round_off = newton.newton_at_optimum();
        let moved = energy < f64::INFINITY;
        // The evaluator holds the iterate's forces unless the last step's line search
        // failed (it then holds its last trial's); its energy is needed when no step
        // moved it.
        if !moved || (stopped && !at_round_off) {
            let evaluated = self.evaluator.evaluate(&string);
            core.evaluations += 1;
            if !moved {
                energy = evaluated;
            }
        }
        let settled = at_optimum
            && self.evaluator.margin() == 0.0
            && self.evaluator.residual() <= NEWTON_SETTLED;
        self.newton_settled = if settled { self.newton_settled + 1 } else { 0 };
        self.newton_energy = energy;
        if energy < best {
            if core.population.is_full() {
                core.population.truncate(core.population.len() / 2);
            }
            let index = core
                .population
                .push_with(|slot| slot.copy_from_slice(&string));
            self.evaluate(core, index);
            core.population.sort();
            // (`step` records the improvement, the iterate now being the best string.)
            self.cma.move_mean(&string);
        }
        self.newton_string = string;
    }

    /// The energies changed (a new margin or load): the iterate's energy is unknown and
    /// it no longer stands at the optimum.
    fn forget_newton_energy(&mut self) {
        self.newton_energy = f64::INFINITY;
        self.newton_settled = 0;
    }

    /// Corrects the forces of the best dual string, of the CMA mean and of Newton's
    /// iterate onto the balanced set (`r - G^+ (G r - w)`, a null-space string), pulls
    /// them inside along the ray from the anchor if there is one, and keeps the best
    /// feasible one. Without an
    /// anchor, a corrected string strictly inside every cone and limit (the margin's
    /// doing) becomes the anchor, and the margin is dropped: from then on the ES
    /// minimises the true problem's dual.
    fn check(&mut self, core: &mut Core, interrupt: &Interrupt) -> Result<(), Interrupted> {
        let mut changed = false;
        for candidate in 0..3 {
            let string = match candidate {
                0 => core.population.string(0),
                // The mean and the iterate are often the best string itself (after the
                // iterate joined the population): checked once.
                1 if self.cma.mean[..] == *core.population.string(0) => continue,
                1 => &self.cma.mean[..],
                _ if self.newton_string.is_empty() => continue,
                _ if self.newton_string[..] == *core.population.string(0)
                    || self.newton_string == self.cma.mean =>
                {
                    continue;
                }
                _ => &self.newton_string[..],
            };
            self.evaluator.evaluate(string);
            if candidate == 0 {
                let (norm, normal_norm) =
                    force_norms(&core.evaluator.laws, self.evaluator.forces());
                self.best_norm = norm;
                self.best_normal_norm = normal_norm;
                self.best_violation = self.evaluator.residual();
            }
            core.evaluator
                .null_coordinates(self.evaluator.forces(), &mut self.corrected);
            let score = match &core.anchor {
                Some(anchor) => core.evaluator.pull_inside(anchor, &mut self.corrected),
                None => core.evaluator.evaluate(&self.corrected),
            };
            core.evaluations += 1;
            if core.feasible.offer(&self.corrected, score) && self.evaluator.margin() == 0.0 {
                // Sec. 5's criterion on the minimal forces found: feasible norms.
                core.history.push(score.objective);
            }
            // Margin continuation: a corrected string at least half the margin inside
            // every cone and limit is the new anchor, and the margin shrinks tenfold. The
            // shrunk problems' optima approach the true one (their gap is of the order of
            // the margin), and each anchor is deep enough inside for the next stage's
            // pull-ins, whose loss is of the order of (residual / anchor margin) times
            // the anchor's own gap.
            let margin = self.evaluator.margin();
            if margin > 0.0
                && score.feasible
                && score.margin < -0.5 * margin
                && let Some(anchor) = core.evaluator.anchor(&self.corrected)
            {
                if core.anchor.is_none() {
                    self.anchor_margin = margin;
                }
                core.anchor = Some(anchor);
                let next = margin * DUAL_MARGIN_FACTOR;
                self.evaluator
                    .set_margin(if next < DUAL_MARGIN_FLOOR { 0.0 } else { next });
                changed = true;
            }
        }
        if changed {
            self.margin_changed(core, interrupt)?;
        }
        Ok(())
    }

    /// The energies under the previous margin are not comparable with the new one's:
    /// re-evaluate the population and restart the stall and convergence counts.
    fn margin_changed(
        &mut self,
        core: &mut Core,
        interrupt: &Interrupt,
    ) -> Result<(), Interrupted> {
        self.best_energy = f64::INFINITY;
        self.forget_newton_energy();
        self.last_improvement = core.generation;
        core.search_generations = 0;
        core.history.clear();
        self.reevaluate(core, interrupt)
    }

    /// No anchor in `DUAL_ANCHOR_SEARCH` generations: the shrunk problem may have no
    /// solution (its dual is then unbounded and the ES runs away). Shrink less, and
    /// restart the CMA-ES from the least-norm multipliers.
    fn shrink_margin(&mut self, core: &mut Core, interrupt: &Interrupt) -> Result<(), Interrupted> {
        let margin = self.evaluator.margin() * DUAL_MARGIN_FACTOR;
        self.evaluator.set_margin(if margin < DUAL_MARGIN_FLOOR {
            0.0
        } else {
            margin
        });
        let start = if margin < DUAL_MARGIN_FLOOR {
            // The true problem: its dual is bounded, so any mean is a fine start.
            self.cma.mean.clone()
        } else {
            self.evaluator.least_norm_multipliers()
        };
        self.cma.restart(&start, self.initial_sigma);
        self.best_energy = f64::INFINITY;
        self.forget_newton_energy();
        self.last_improvement = core.generation;
        core.search_generations = 0;
        self.reevaluate(core, interrupt)
    }

    /// The dual run has converged when its step size has collapsed or when its best
    /// energy has not improved beyond round-off for `DUAL_STALL_GENERATIONS`: at the
    /// optimum the energy is flat to round-off and the mean wanders.
    pub(crate) fn collapsed(&self, core: &Core) -> bool {
        let size = self.cma.mean.iter().map(|x| x * x).sum::<f64>().sqrt();
        core.anchor.is_some()
            && self.evaluator.margin() == 0.0
            && (self.cma.sigma <= DUAL_SIGMA_TOLERANCE * size.max(1.0)
                || core.generation - self.last_improvement >= DUAL_STALL_GENERATIONS
                || self.newton_settled >= NEWTON_SETTLED_GENERATIONS)
    }

    /// `||r||`, `||r_n||` and the residual of the best string's own forces: in the
    /// cones, not quite balanced (their unbalanced wrench is the dual's gradient).
    pub(crate) fn best_forces(&self) -> (f64, f64, f64) {
        (self.best_norm, self.best_normal_norm, self.best_violation)
    }

    /// A new load: the dual's wrench follows it, and its stall count restarts.
    pub(crate) fn load_changing(&mut self, core: &mut Core, load: &Load) {
        self.evaluator
            .set_wrench(core.evaluator.scaled_wrench(load));
        self.last_improvement = core.generation;
        self.best_energy = f64::INFINITY;
        self.forget_newton_energy();
    }

    /// Without a strictly feasible anchor for the new load, shrink again, by the margin
    /// that worked last (the grasp's thickness has not changed much).
    pub(crate) fn anchor_kept(&mut self, core: &mut Core) {
        if core.anchor.is_none() {
            self.evaluator.set_margin(self.anchor_margin);
            self.forget_newton_energy();
        }
    }

    pub(crate) fn load_changed(&mut self, core: &mut Core, shift: f64) {
        // The curvature of the dual barely changes with the load; its optimum moves.
        let best = core.population.string(0).to_vec();
        self.cma.recentre(&best, shift);
        // Never interrupted: a whole check, as before any generation.
        let _whole = self.check(core, &Interrupt::NEVER);
    }

    /// The corrected forces (null-space strings) of the best `count` dual strings: what
    /// the final repair moves the answer towards.
    pub(crate) fn corrected_strings(&self, core: &Core, count: usize) -> Vec<Vec<f64>> {
        let mut dual_evaluator = self.evaluator.clone();
        let dimension = core.evaluator.dimension();
        (0..core.population.len().min(count))
            .map(|index| {
                dual_evaluator.evaluate(core.population.string(index));
                let mut string = vec![0.0; dimension];
                core.evaluator
                    .null_coordinates(dual_evaluator.forces(), &mut string);
                string
            })
            .collect()
    }
}

/// `||r||` and `||r_n||` of stacked local forces (3n for point contacts; a soft
/// finger's torsion component counts in `||r||`, as in the objective `total`).
fn force_norms(laws: &Laws, forces: &[f64]) -> (f64, f64) {
    let (mut total, mut normal) = (0.0, 0.0);
    if laws.all_point() {
        for force in forces.chunks_exact(3) {
            normal += force[0] * force[0];
            total += force[0] * force[0] + force[1] * force[1] + force[2] * force[2];
        }
    } else {
        for (_, force) in laws.split(forces) {
            normal += force[0] * force[0];
            total += force.iter().map(|value| value * value).sum::<f64>();
        }
    }
    (total.sqrt(), normal.sqrt())
}
