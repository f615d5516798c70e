//! The paper's Evolutionary Programming solver (sec. 3, eq. 8-11, Fig. 2), run one
//! generation at a time so that a caller can watch it, stop it, or change its load.
//!
//! - [`settings`]: the validated EP fields of a request and their defaults;
//! - [`affine`]: what a string means (the two encodings as affine maps) and its energy, eq. 9;
//! - [`population`]: the expanding population and fitness, eq. 10;
//! - [`dual`]: the dual encoding (Lagrange multipliers, forces by cone projection);
//! - [`mutation`]: the Gaussian mutation of eq. 11, self-adapted step sizes, or CMA-ES;
//! - [`convergence`]: the stop criterion of sec. 5;
//! - [`repair`]: the final step that makes the answer feasible.
//!
//! A generation: the `population` fittest strings breed one mutated offspring each; the
//! offspring join the population, which so expands; when it reaches `max_population` the
//! worst half is eliminated. The run stops when the last 5 best norms have (near) zero
//! standard deviation, or at a limit.
//!
//! With the paper's eq. 11 (`step_size: fitness`, the default for the `normal` encoding)
//! each offspring mutates one of the parents, as in the paper, which has no crossover.
//! With `self_adaptive` (the default for `null_space`) every offspring is drawn from a
//! (mu/mu_w, lambda)-CMA-ES ([`mutation::Cma`]: its mean, step size and covariance learned
//! from the ranks of each generation's offspring), and the expanding population is the
//! archive of the best strings; the null-space encoding also keeps every string feasible
//! once it has found a strictly feasible anchor (see `Ep::evaluate` and
//! [`affine::Evaluator::pull_inside`]), and the CMA-ES learns from the repaired strings.
//! It replaced a CMSA-ES (per-string log-normal step sizes, centroid of the best parents,
//! learned covariance) that adapted too slowly: measured on 8 random contacts, median gap
//! 1.2e-2 (2/30 runs infeasible) became 5e-5 with every run feasible (BENCHMARKS.md).
//!
//! The dual encoding (the default for the objective `total`) evolves the 6 + K Lagrange
//! multipliers of equilibrium and the torque limits instead (see [`dual`]); each offspring
//! is drawn from a (mu/mu_w, lambda)-CMA-ES ([`mutation::Cma`]) and joins the expanding
//! population, which is kept as the paper's archive (grown every generation, halved at its
//! ceiling). Every generation the forces of the best string and of the CMA mean are
//! corrected onto equilibrium and repaired into the cones (`Ep::check_dual`): that is
//! where its feasible answers come from. BENCHMARKS.md measures all encodings against each
//! other and against CMA-ES.
//!
//! Random numbers come from ChaCha8 (`rand_chacha`), whose stream is specified and
//! platform independent, seeded from the request's `seed` ([`settings::DEFAULT_SEED`] when
//! absent). The same seed gives the same run bit for bit, unless the wall-time limit
//! ends it (the clock is not reproducible).

pub mod affine;
pub mod convergence;
pub mod dual;
pub mod mutation;
pub mod population;
pub mod repair;
pub mod settings;

use std::cell::RefCell;
use std::time::Instant;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use self::affine::{Anchor, Evaluator, Score};
use self::convergence::History;
use self::dual::DualEvaluator;
use self::mutation::{Cma, Mutation};
use self::population::Population;
pub use self::settings::EpSettings;
use crate::error::SolveError;
use crate::exact;
use crate::model::{Load, Problem};
use crate::request::{Encoding, FrictionModel, Method, SolverConfig, StepSize};
use crate::solution::{Evidence, Optimum, Solution, Status};

/// What an observer tells the run after seeing a generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    Continue,
    Stop,
}

/// The progress record of one generation: what the observer sees and the service streams.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    pub generation: u64,
    pub evaluations: u64,
    pub population: usize,
    /// `E` of eq. 9 of the best string (load-scaled units, a pure number); for the dual
    /// encoding, minus the dual function of the best string (negative near the optimum,
    /// and minus half the squared optimal norm, scaled, at it).
    #[serde(serialize_with = "crate::check::serialize_saturated")]
    pub best_energy: f64,
    /// `||r||` of the answer as it stands, in the client's force units: the best
    /// feasible string seen under the current load (so its objective norm never rises),
    /// or, before any is feasible, the best string's.
    #[serde(serialize_with = "crate::check::serialize_saturated")]
    pub best_norm: f64,
    /// `||r_n||` of the same string, in the client's force units.
    #[serde(serialize_with = "crate::check::serialize_saturated")]
    pub best_normal_norm: f64,
    /// The worst residual of the same string (unbalanced wrench, cone excess, torque
    /// excess) relative to the load's force scale, comparable with
    /// `check::FEASIBILITY_TOLERANCE`: zero to round-off once a feasible string exists.
    /// Before that, for the dual encoding, of the best string's own forces (in the cones
    /// by construction; their unbalanced wrench is the dual's gradient).
    #[serde(serialize_with = "crate::check::serialize_saturated")]
    pub violation: f64,
    #[serde(serialize_with = "crate::check::serialize_saturated")]
    pub elapsed_ms: f64,
}

/// Sees every generation and may stop the run (argmin's Observer, simplified).
pub trait Observer {
    fn observe(&mut self, record: &GenerationRecord) -> Control;
}

impl<F: FnMut(&GenerationRecord) -> Control> Observer for F {
    fn observe(&mut self, record: &GenerationRecord) -> Control {
        self(record)
    }
}

/// The best feasible string seen under the current load.
#[derive(Debug, Clone)]
struct Feasible {
    string: Vec<f64>,
    score: Score,
    seen: bool,
}

/// Counters at the start of the current load, against which the limits are measured.
#[derive(Debug, Clone, Copy)]
struct Segment {
    started: Instant,
    generation: u64,
    evaluations: u64,
}

/// A running EP: steps one generation at a time.
pub struct Ep {
    problem: Problem,
    config: SolverConfig,
    settings: EpSettings,
    evaluator: Evaluator,
    population: Population,
    mutation: Mutation,
    /// The CMA-ES of the self-adaptive step size (non-dual encodings).
    cma: Option<Cma>,
    rng: ChaCha8Rng,
    history: History,
    feasible: Feasible,
    generation: u64,
    evaluations: u64,
    started: Instant,
    segment: Segment,
    /// Scratch: an offspring being built.
    child: Vec<f64>,
    /// The null-space encoding's strictly feasible string that infeasible strings are
    /// pulled back towards; `None` while it is still searching for one.
    anchor: Option<Anchor>,
    /// Generations spent searching for the anchor under the current load.
    search_generations: u64,
    /// The exact solver's answer for the current load, computed when first needed.
    reference: RefCell<Option<Solution>>,
    /// The dual encoding's state; `None` for the other encodings.
    dual: Option<Dual>,
}

/// The dual encoding's state (see [`dual`]): its evaluator, the CMA-ES that moves its
/// strings, and what the last generation's best string means in forces.
#[derive(Debug, Clone)]
struct Dual {
    evaluator: DualEvaluator,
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
}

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

impl Ep {
    /// Validates the settings, builds the encoding and evaluates the initial population.
    pub fn new(problem: &Problem, config: &SolverConfig) -> Result<Ep, SolveError> {
        let started = Instant::now();
        let mut settings = EpSettings::from_input(&config.input, "solver")?;
        let evaluator = Evaluator::new(
            problem,
            settings.encoding,
            config.objective,
            settings.weights,
        );
        if settings.encoding == Encoding::NullSpace
            && settings.step_size == StepSize::SelfAdaptive
            && config.input.population.is_none()
        {
            // The null-space energy has a kink along every active cone, and rank-based
            // selection on such a landscape needs more offspring as the string grows:
            // without a requested population, at least 2 d. Measured (BENCHMARKS.md): 8
            // contacts (d = 18) from 19/30 to 30/30 runs reaching 1e-4 and 34 to about 23 ms,
            // while 3-4 contacts (d <= 6) keep the default 16.
            settings.population = settings
                .population
                .max(2 * evaluator.dimension())
                .min(settings::MAX_POPULATION_LIMIT);
            if config.input.max_population.is_none() {
                settings.max_population =
                    settings.population * settings::DEFAULT_MAX_POPULATION_FACTOR;
            }
        }
        let dual = (settings.encoding == Encoding::Dual).then(|| {
            let mut dual = DualEvaluator::new(
                &evaluator,
                evaluator.scaled_wrench(problem.load()),
                config.objective,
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
                best_norm: 0.0,
                best_normal_norm: 0.0,
                best_violation: 0.0,
                best_energy: f64::INFINITY,
                last_improvement: 0,
                anchor_margin: DUAL_MARGIN,
            }
        });
        let feasible_dimension = evaluator.dimension();
        let dimension = dual
            .as_ref()
            .map_or(feasible_dimension, |dual| dual.evaluator.dimension());
        let mut ep = Ep {
            problem: problem.clone(),
            config: config.clone(),
            population: Population::new(dimension, settings.max_population),
            mutation: Mutation::new(
                settings.step_size,
                settings.mutation_scale,
                settings.fitness_window,
                dimension,
            ),
            cma: (settings.encoding != Encoding::Dual
                && settings.step_size == StepSize::SelfAdaptive)
                .then(|| {
                    Cma::new(
                        dimension,
                        settings.population,
                        &vec![0.0; dimension],
                        settings.mutation_scale,
                    )
                }),
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            history: History::default(),
            feasible: Feasible {
                string: vec![0.0; feasible_dimension],
                score: Score::default(),
                seen: false,
            },
            generation: 0,
            evaluations: 0,
            started,
            segment: Segment {
                started,
                generation: 0,
                evaluations: 0,
            },
            child: vec![0.0; dimension],
            reference: RefCell::new(None),
            anchor: None,
            search_generations: 0,
            evaluator,
            settings,
            dual,
        };
        ep.initialise();
        if let Some(cma) = &mut ep.cma {
            // From the best initial string (for null_space usually the least-norm
            // balancing forces, string zero).
            let best = ep.population.string(0).to_vec();
            cma.restart(&best, ep.settings.mutation_scale);
        }
        Ok(ep)
    }

    /// The initial population, drawn uniformly (sec. 3) over a range derived from the
    /// load: forces up to `F / min(mu, 1)`, `F` the load's force scale, which is what a
    /// finger needs to hold the whole load by friction alone.
    fn initialise(&mut self) {
        let smallest_mu = self
            .problem
            .contacts()
            .iter()
            .flat_map(|contact| contact.friction().mu())
            .fold(1.0, f64::min);
        let range = 1.0 / smallest_mu;
        let sigma = self.settings.mutation_scale;
        for index in 0..self.settings.population {
            let rng = &mut self.rng;
            let encoding = self.settings.encoding;
            let dual = self.dual.as_ref();
            self.population.push_with(sigma, |string| {
                for (coordinate, value) in string.iter_mut().enumerate() {
                    let unit: f64 = rng.random();
                    *value = match (encoding, dual) {
                        // Multipliers around the least-norm balancing forces' (the CMA
                        // mean); the first string is those multipliers themselves.
                        (Encoding::Dual, Some(dual)) => {
                            let mean = dual.cma.mean[coordinate];
                            if index == 0 {
                                mean
                            } else {
                                mean + dual.initial_sigma * (2.0 * unit - 1.0)
                            }
                        }
                        (Encoding::Dual, None) => unreachable!("the dual state exists"),
                        // Normal forces: pushing only, so from zero up.
                        (Encoding::Normal, _) => range * unit,
                        // Internal forces around the least-norm balancing forces; the
                        // first string is those forces themselves.
                        (Encoding::NullSpace, _) if index == 0 => 0.0,
                        (Encoding::NullSpace, _) => range * (2.0 * unit - 1.0),
                    };
                }
            });
            self.evaluate(index);
        }
        self.population.sort();
        self.mutation
            .record_fitness(self.population.average_fitness());
        if self.dual.is_some() {
            // The least-norm balancing forces (null-space string zero) are the first
            // feasible candidate: they hold a zero load by no force, and when strictly
            // inside every cone and limit they are an anchor from the start.
            let zero = vec![0.0; self.evaluator.dimension()];
            let score = self.evaluator.evaluate(&zero);
            self.evaluations += 1;
            if score.feasible {
                self.feasible.string.copy_from_slice(&zero);
                self.feasible.score = score;
                self.feasible.seen = true;
                if score.margin < 0.0 {
                    self.anchor = self.evaluator.anchor(&zero);
                }
            }
            self.check_dual();
        }
    }

    /// Scores the string at `index`, counts it, and remembers it if it is the best
    /// feasible one yet.
    ///
    /// The null-space encoding runs in two phases. Until it has a strictly feasible
    /// string (an anchor), its energy is the worst signed cone or torque excess, so the
    /// population moves into the feasible set and then deeper inside it. From then on
    /// every infeasible string is pulled back inside along the ray from the anchor
    /// ([`Evaluator::pull_inside`]) and keeps its repaired value (Lamarckian repair), so
    /// every string is feasible, all penalty terms of eq. 9 vanish and the energy is
    /// `k1` times the norm. Measured against penalties alone, this is what lets the run
    /// reach the optimum: a penalty steep enough to be exact makes a narrow valley along
    /// the cone boundaries that isotropic mutation crosses only with tiny steps.
    fn evaluate(&mut self, index: usize) {
        if let Some(dual) = &mut self.dual {
            // A dual string's energy is -d(y); its forces are in the cones but not
            // balanced, so it is never feasible itself (see `check_dual`).
            let (string, slot) = self.population.string_and_score_mut(index);
            let energy = dual.evaluator.evaluate(string);
            let (norm, normal_norm) = force_norms(dual.evaluator.forces());
            *slot = Score {
                energy,
                objective: match self.config.objective {
                    crate::request::Objective::Total => norm,
                    crate::request::Objective::Normal => normal_norm,
                },
                norm,
                normal_norm,
                violation: f64::INFINITY,
                margin: f64::INFINITY,
                unbalanced: f64::INFINITY,
                feasible: false,
            };
            self.evaluations += 1;
            return;
        }
        let weights = self.settings.weights;
        let (string, slot) = self.population.string_and_score_mut(index);
        let mut score = match (&self.anchor, self.settings.encoding) {
            (Some(anchor), _) => {
                let score = self.evaluator.pull_inside(anchor, string);
                Score {
                    energy: weights.k1 * score.objective + weights.k2 * score.unbalanced,
                    ..score
                }
            }
            // Dual strings are scored above; this arm is never reached.
            (None, Encoding::NullSpace | Encoding::Dual) => {
                // The eq. 9 penalties (the norm term left out) lead every violated
                // constraint inside at once; the worst signed excess added to them keeps
                // pushing deeper once none is violated.
                let score = self.evaluator.evaluate(string);
                Score {
                    energy: score.energy - weights.k1 * score.objective + score.margin,
                    ..score
                }
            }
            (None, Encoding::Normal) => self.evaluator.evaluate(string),
        };
        if !score.energy.is_finite() {
            score.energy = f64::MAX;
        }
        *slot = score;
        self.evaluations += 1;
        if score.feasible
            && (!self.feasible.seen || score.objective < self.feasible.score.objective)
        {
            self.feasible.string.copy_from_slice(string);
            self.feasible.score = score;
            self.feasible.seen = true;
        }
    }

    /// Runs one generation and returns its record.
    pub fn step(&mut self) -> GenerationRecord {
        if self.dual.is_some() {
            return self.step_dual();
        }
        self.generation += 1;
        let previous_best = self.population.score(0).energy;
        let parents = self.settings.population.min(self.population.len());
        for offspring in 0..self.settings.population {
            if self.population.is_full() {
                // The expanding population at its ceiling: eliminate the worst half.
                self.population.sort();
                self.population.truncate(self.population.len() / 2);
            }
            let sigma = match self.mutation.rule() {
                StepSize::Fitness => {
                    let parent = offspring % parents;
                    self.mutation.mutate(
                        &mut self.rng,
                        self.population.string(parent),
                        self.population.sigma(parent),
                        &mut self.child,
                    )
                }
                StepSize::SelfAdaptive => match &mut self.cma {
                    Some(cma) => {
                        cma.sample(&mut self.rng, &mut self.child);
                        cma.sigma
                    }
                    None => unreachable!("self-adaptive runs have a CMA-ES"),
                },
            };
            let child = &self.child;
            let index = self
                .population
                .push_with(sigma, |string| string.copy_from_slice(child));
            self.evaluate(index);
            if let Some(cma) = &mut self.cma {
                // The string as evaluated, i.e. after any pull inside (Lamarckian): the
                // CMA-ES learns where the strings really went.
                cma.record(
                    offspring,
                    self.population.string(index),
                    self.population.score(index).energy,
                );
            }
        }
        if let Some(cma) = &mut self.cma {
            cma.update();
        }
        let best = *self.population.score(0);
        if best.energy < previous_best {
            self.history.push(best.energy);
        }
        if self.settings.encoding == Encoding::NullSpace && self.anchor.is_none() {
            self.search_generations += 1;
            if best.feasible
                && (best.margin < -ANCHOR_MARGIN
                    || (best.margin < 0.0 && self.search_generations >= ANCHOR_SEARCH))
            {
                self.set_anchor();
            }
        }
        self.record()
    }

    /// One generation of the dual encoding: `population` offspring of the CMA-ES mean
    /// join the expanding population (halved at its ceiling, as in sec. 3), the CMA-ES
    /// learns from their ranks, and the best string and the mean are checked for a
    /// feasible answer.
    fn step_dual(&mut self) -> GenerationRecord {
        self.generation += 1;
        for offspring in 0..self.settings.population {
            if self.population.is_full() {
                self.population.sort();
                self.population.truncate(self.population.len() / 2);
            }
            let Some(dual) = &mut self.dual else {
                unreachable!("step_dual runs with a dual state")
            };
            dual.cma.sample(&mut self.rng, &mut self.child);
            let child = &self.child;
            let index = self
                .population
                .push_with(0.0, |string| string.copy_from_slice(child));
            self.evaluate(index);
            let energy = self.population.score(index).energy;
            if let Some(dual) = &mut self.dual {
                dual.cma
                    .record(offspring, self.population.string(index), energy);
            }
        }
        if let Some(dual) = &mut self.dual {
            dual.cma.update();
        }
        self.population.sort();
        if let Some(dual) = &mut self.dual {
            let energy = self.population.score(0).energy;
            if energy < dual.best_energy - DUAL_ROUND_OFF * energy.abs() {
                dual.best_energy = energy;
                dual.last_improvement = self.generation;
            }
        }
        self.check_dual();
        if self
            .dual
            .as_ref()
            .is_some_and(|dual| dual.evaluator.margin() > 0.0)
        {
            self.search_generations += 1;
            let (runaway, stuck) = self.dual.as_ref().map_or((false, false), |dual| {
                let size = dual.cma.mean.iter().map(|x| x * x).sum::<f64>().sqrt();
                // Running away: the shrunk problem has no solution and its dual is
                // unbounded. Stuck: converged on the shrunk problem without a corrected
                // string deep enough inside.
                (
                    size > DUAL_RUNAWAY * dual.initial_sigma,
                    dual.cma.sigma <= DUAL_STALL * size.max(1.0)
                        || self.generation - dual.last_improvement >= DUAL_STALL_GENERATIONS
                        || self.search_generations >= DUAL_ANCHOR_SEARCH,
                )
            });
            if runaway && self.anchor.is_none() {
                self.shrink_dual_margin();
            } else if stuck || runaway {
                // Shrink less (no anchor yet) or go to the true problem (this stage's
                // residual no longer falls below its margin), from where the ES stands:
                // the optimum moves by about the margin.
                if let Some(dual) = &mut self.dual {
                    let margin = dual.evaluator.margin() * DUAL_MARGIN_FACTOR;
                    let next = if self.anchor.is_some() || margin < DUAL_MARGIN_FLOOR {
                        0.0
                    } else {
                        margin
                    };
                    dual.evaluator.set_margin(next);
                }
                self.margin_changed();
            }
        }
        self.record()
    }

    /// Corrects the forces of the best dual string and of the CMA mean onto the balanced
    /// set (`r - G^+ (G r - w)`, a null-space string), pulls them inside along the ray
    /// from the anchor if there is one, and keeps the better feasible one. Without an
    /// anchor, a corrected string strictly inside every cone and limit (the margin's
    /// doing) becomes the anchor, and the margin is dropped: from then on the ES
    /// minimises the true problem's dual.
    fn check_dual(&mut self) {
        let Some(mut dual) = self.dual.take() else {
            return;
        };
        let mean = std::mem::take(&mut dual.cma.mean);
        let mut changed = false;
        for candidate in 0..2 {
            let string = if candidate == 0 {
                self.population.string(0)
            } else {
                &mean[..]
            };
            dual.evaluator.evaluate(string);
            if candidate == 0 {
                let (norm, normal_norm) = force_norms(dual.evaluator.forces());
                dual.best_norm = norm;
                dual.best_normal_norm = normal_norm;
                dual.best_violation = dual.evaluator.residual();
            }
            self.evaluator
                .null_coordinates(dual.evaluator.forces(), &mut dual.corrected);
            let score = match &self.anchor {
                Some(anchor) => self.evaluator.pull_inside(anchor, &mut dual.corrected),
                None => self.evaluator.evaluate(&dual.corrected),
            };
            self.evaluations += 1;
            if score.feasible
                && (!self.feasible.seen || score.objective < self.feasible.score.objective)
            {
                self.feasible.string.copy_from_slice(&dual.corrected);
                self.feasible.score = score;
                self.feasible.seen = true;
                if dual.evaluator.margin() == 0.0 {
                    // Sec. 5's criterion on the minimal forces found: feasible norms.
                    self.history.push(score.objective);
                }
            }
            // Margin continuation: a corrected string at least half the margin inside
            // every cone and limit is the new anchor, and the margin shrinks tenfold. The
            // shrunk problems' optima approach the true one (their gap is of the order of
            // the margin), and each anchor is deep enough inside for the next stage's
            // pull-ins, whose loss is of the order of (residual / anchor margin) times
            // the anchor's own gap.
            let margin = dual.evaluator.margin();
            if margin > 0.0
                && score.feasible
                && score.margin < -0.5 * margin
                && let Some(anchor) = self.evaluator.anchor(&dual.corrected)
            {
                if self.anchor.is_none() {
                    dual.anchor_margin = margin;
                }
                self.anchor = Some(anchor);
                let next = margin * DUAL_MARGIN_FACTOR;
                dual.evaluator
                    .set_margin(if next < DUAL_MARGIN_FLOOR { 0.0 } else { next });
                changed = true;
            }
        }
        dual.cma.mean = mean;
        self.dual = Some(dual);
        if changed {
            self.margin_changed();
        }
    }

    /// The energies under the previous margin are not comparable with the new one's:
    /// re-evaluate the population and restart the stall and convergence counts.
    fn margin_changed(&mut self) {
        if let Some(dual) = &mut self.dual {
            dual.best_energy = f64::INFINITY;
            dual.last_improvement = self.generation;
        }
        self.search_generations = 0;
        self.history.clear();
        for index in 0..self.population.len() {
            self.evaluate(index);
        }
        self.population.sort();
    }

    /// No anchor in `ANCHOR_SEARCH` generations: the shrunk problem may have no solution
    /// (its dual is then unbounded and the ES runs away). Shrink less, and restart the
    /// CMA-ES from the least-norm multipliers.
    fn shrink_dual_margin(&mut self) {
        let Some(dual) = &mut self.dual else {
            return;
        };
        let margin = dual.evaluator.margin() * DUAL_MARGIN_FACTOR;
        dual.evaluator.set_margin(if margin < DUAL_MARGIN_FLOOR {
            0.0
        } else {
            margin
        });
        let start = if margin < DUAL_MARGIN_FLOOR {
            // The true problem: its dual is bounded, so any mean is a fine start.
            dual.cma.mean.clone()
        } else {
            dual.evaluator.least_norm_multipliers()
        };
        dual.cma.restart(&start, dual.initial_sigma);
        dual.best_energy = f64::INFINITY;
        dual.last_improvement = self.generation;
        self.search_generations = 0;
        for index in 0..self.population.len() {
            self.evaluate(index);
        }
        self.population.sort();
    }

    /// Takes the best string as the anchor and pulls the whole population inside.
    fn set_anchor(&mut self) {
        self.anchor = self.evaluator.anchor(self.population.string(0));
        if self.anchor.is_none() {
            return;
        }
        for index in 0..self.population.len() {
            self.evaluate(index);
        }
        self.population.sort();
        self.history.clear();
        self.mutation.reset_history();
        self.mutation
            .record_fitness(self.population.average_fitness());
    }

    /// The generation's record. Once a feasible string has been seen under the current
    /// load, `best_norm`, `best_normal_norm` and `violation` describe the best feasible
    /// string so far (the answer as it stands, whose objective norm never rises);
    /// before that, the best string of the population.
    fn record(&self) -> GenerationRecord {
        let best = self.population.score(0);
        let force = self.evaluator.units.force;
        let (norm, normal_norm, violation) = if self.feasible.seen {
            let feasible = &self.feasible.score;
            (feasible.norm, feasible.normal_norm, feasible.violation)
        } else if let Some(dual) = &self.dual {
            (dual.best_norm, dual.best_normal_norm, dual.best_violation)
        } else {
            (best.norm, best.normal_norm, best.violation)
        };
        GenerationRecord {
            generation: self.generation,
            evaluations: self.evaluations,
            population: self.population.len(),
            best_energy: best.energy,
            best_norm: norm * force,
            best_normal_norm: normal_norm * force,
            violation,
            elapsed_ms: self.started.elapsed().as_secs_f64() * 1e3,
        }
    }

    /// Why the run should stop now, if it should: converged or a limit reached. Limits
    /// count from the latest load (see [`Ep::set_load`]).
    pub fn stop_reason(&self) -> Option<Status> {
        let settings = &self.settings;
        // The dual run has converged when its step size has collapsed or when its best
        // energy has not improved beyond round-off for `DUAL_STALL_GENERATIONS`: at the
        // optimum the energy is flat to round-off and the mean wanders.
        let collapsed = self.dual.as_ref().is_some_and(|dual| {
            let size = dual.cma.mean.iter().map(|x| x * x).sum::<f64>().sqrt();
            self.anchor.is_some()
                && dual.evaluator.margin() == 0.0
                && (dual.cma.sigma <= DUAL_SIGMA_TOLERANCE * size.max(1.0)
                    || self.generation - dual.last_improvement >= DUAL_STALL_GENERATIONS)
        });
        if self.history.converged() || collapsed {
            Some(Status::Converged)
        } else if self.generation - self.segment.generation >= settings.max_generations {
            Some(Status::GenerationLimit)
        } else if self.evaluations - self.segment.evaluations >= settings.max_evaluations {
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

    /// A new load between generations (the paper's sec. 5: balance the new load at once,
    /// then keep evolving towards its minimum). The strings are kept and mean the same
    /// internal forces (or normal forces) as before; all are re-evaluated under the new
    /// load, which counts as evaluations. The convergence history, the fitness history of
    /// eq. 11 and the best feasible string are reset, and the generation, evaluation and
    /// time limits count afresh from here; the reported `generation` and `evaluations`
    /// keep counting over the whole run.
    pub fn set_load(&mut self, load: Load) {
        self.problem = self.problem.with_load(load);
        let shift = self.evaluator.set_load(&load);
        // Step sizes that shrank while converging are raised to the distance the
        // strings' meaning moved, so the population can follow the optimum at once
        // instead of first re-growing its steps over many generations.
        for sigma in self.population.sigmas_mut() {
            *sigma = sigma.max(shift);
        }
        if let Some(dual) = &mut self.dual {
            dual.evaluator
                .set_wrench(self.evaluator.scaled_wrench(&load));
            dual.last_improvement = self.generation;
            dual.best_energy = f64::INFINITY;
        }
        self.reference.replace(None);
        self.feasible.seen = false;
        // The anchor stays if it is still strictly feasible under the new load;
        // otherwise the search for one starts again from the kept population.
        self.anchor = self
            .anchor
            .take()
            .and_then(|anchor| self.evaluator.anchor(&anchor.string));
        self.search_generations = 0;
        if let Some(dual) = &mut self.dual {
            // Without a strictly feasible anchor for the new load, shrink again, by the
            // margin that worked last (the grasp's thickness has not changed much).
            if self.anchor.is_none() {
                dual.evaluator.set_margin(dual.anchor_margin);
            }
        }
        for index in 0..self.population.len() {
            self.evaluate(index);
        }
        self.population.sort();
        if let Some(dual) = &mut self.dual {
            // The curvature of the dual barely changes with the load; its optimum moves.
            let best = self.population.string(0).to_vec();
            dual.cma.recentre(&best, shift);
        }
        if let Some(cma) = &mut self.cma {
            // The learned shape belongs to the old optimum's neighbourhood, elongated
            // along edges the new optimum may not share: start afresh from the best
            // string, with a step size of at least the distance the strings' meaning moved.
            let best = self.population.string(0).to_vec();
            let sigma = cma.sigma.max(shift);
            cma.restart(&best, sigma);
        }
        if self.dual.is_some() {
            self.check_dual();
        }
        self.history.clear();
        self.mutation.reset_history();
        self.mutation
            .record_fitness(self.population.average_fitness());
        self.segment = Segment {
            started: Instant::now(),
            generation: self.generation,
            evaluations: self.evaluations,
        };
    }

    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    pub fn settings(&self) -> &EpSettings {
        &self.settings
    }

    /// Generations run so far, over all loads.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Candidate evaluations so far, over all loads.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The current best string's forces with the library's own residual checks (before
    /// the final repair: it may be slightly outside the cones).
    pub fn best(&self) -> Evidence {
        if let Some(dual) = &self.dual {
            // The dual string's own forces: in the cones, not quite balanced.
            let mut evaluator = dual.evaluator.clone();
            evaluator.evaluate(self.population.string(0));
            let local = evaluator.forces().to_vec();
            return Evidence::of(&self.problem, &self.world_forces_of_local(&local));
        }
        Evidence::of(&self.problem, &self.world_forces(self.population.string(0)))
    }

    /// The best string that passed the strict feasibility test under the current load,
    /// with its evidence, if one has been seen.
    pub fn best_feasible(&self) -> Option<Evidence> {
        self.feasible
            .seen
            .then(|| Evidence::of(&self.problem, &self.world_forces(&self.feasible.string)))
    }

    /// The objective norm (in the client's force units) of the best feasible string
    /// under the current load, if one has been seen: cheap enough to call every
    /// generation, e.g. to measure the time to a given gap.
    pub fn best_feasible_norm(&self) -> Option<f64> {
        self.feasible
            .seen
            .then_some(self.feasible.score.objective * self.evaluator.units.force)
    }

    fn world_forces(&self, string: &[f64]) -> Vec<Vector3<f64>> {
        let mut local = vec![0.0; 3 * self.evaluator.contacts()];
        self.evaluator.forces_into(string, &mut local);
        self.world_forces_of_local(&local)
    }

    fn world_forces_of_local(&self, local: &[f64]) -> Vec<Vector3<f64>> {
        let force = self.evaluator.units.force;
        self.problem
            .contacts()
            .iter()
            .zip(local.chunks_exact(3))
            .map(|(contact, r)| contact.world_force([r[0], r[1], r[2]]) * force)
            .collect()
    }

    /// The exact solver's answer for the current load, with the true cone whatever the
    /// request's friction model (the EP always works with the cone).
    fn reference(&self) -> Result<Solution, SolveError> {
        if let Some(solution) = self.reference.borrow().as_ref() {
            return Ok(solution.clone());
        }
        let solution = exact::solve(&self.problem, self.config.objective, FrictionModel::Cone)?;
        self.reference.replace(Some(solution.clone()));
        Ok(solution)
    }

    /// The answer as it stands, reported with `status`: the repaired best string (see
    /// [`repair`]) with its residuals, and the certified optimum with the relative gap.
    /// If the exact solver proves the problem infeasible, the answer is `infeasible` with
    /// the exact solver's closest grasp, whatever the EP found. `elapsed_us` is the EP's
    /// own time, the exact reference solve excluded.
    pub fn solution(&self, status: Status) -> Result<Solution, SolveError> {
        let (string, repaired) = self.repaired();
        let elapsed_us = u64::try_from(self.started.elapsed().as_micros()).unwrap_or(u64::MAX);
        let reference = self.reference()?;
        if reference.status == Status::Infeasible {
            return Ok(Solution {
                method: Method::Ep,
                encoding: Some(self.settings.encoding),
                iterations: None,
                generations: Some(self.generation),
                evaluations: Some(self.evaluations),
                elapsed_us,
                detail: Some(format!(
                    "no grasp inside the friction cones and torque limits balances the load \
                     (proved by the exact solver); the EP's best string left a relative \
                     violation of {:.3e}. Norms and residuals describe the closest grasp.",
                    repaired.violation
                )),
                ..reference
            });
        }
        let evidence = Evidence::of(&self.problem, &self.world_forces(&string));
        let mut solution = Solution {
            status,
            method: Method::Ep,
            objective: self.config.objective,
            encoding: Some(self.settings.encoding),
            contacts: evidence.contacts,
            norm: evidence.norm,
            normal_norm: evidence.normal_norm,
            residuals: evidence.residuals,
            feasible: evidence.feasible,
            iterations: None,
            generations: Some(self.generation),
            evaluations: Some(self.evaluations),
            elapsed_us,
            closest: None,
            optimum: None,
            detail: None,
        };
        if reference.status == Status::Optimal {
            let optimum = reference.objective_norm();
            let norm = solution.objective_norm();
            let gap = relative_gap(norm, optimum);
            solution.optimum = Some(Optimum { norm: optimum, gap });
            if !solution.feasible {
                solution.detail = Some(if gap < 0.0 {
                    "the forces violate the constraints shown in the residuals; that is the \
                     only reason their norm is below the certified optimum"
                        .to_owned()
                } else {
                    "no string passed the feasibility test; the forces are the best string's \
                     and violate the constraints shown in the residuals"
                        .to_owned()
                });
            }
        } else {
            solution.detail = Some(format!(
                "no certified optimum to compare with: the exact solver ended {:?}",
                reference.status
            ));
        }
        if evidence.substituted {
            // Said first: no other remark describes forces the EP did not produce.
            solution.detail = Some(
                "the EP's forces overflowed f64 on this input; zero forces stand in for them, \
                 and the norms and residuals describe those"
                    .to_owned(),
            );
        }
        Ok(solution)
    }

    /// The final repair (see [`repair`]): from the best feasible string towards the
    /// population's better strings. Without any feasible string, the best string as it
    /// is (the residuals then show how far it is from feasible).
    fn repaired(&self) -> (Vec<f64>, Score) {
        let mut evaluator = self.evaluator.clone();
        let dimension = self.evaluator.dimension();
        // The dual encoding repairs towards the corrected forces of its best strings.
        let corrected: Vec<Vec<f64>> = match &self.dual {
            Some(dual) => {
                let mut dual_evaluator = dual.evaluator.clone();
                (0..self.population.len().min(REPAIR_CANDIDATES))
                    .map(|index| {
                        dual_evaluator.evaluate(self.population.string(index));
                        let mut string = vec![0.0; dimension];
                        evaluator.null_coordinates(dual_evaluator.forces(), &mut string);
                        string
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        if !self.feasible.seen {
            if let Some(best) = corrected.first() {
                let score = evaluator.evaluate(best);
                return (best.clone(), score);
            }
            let best = self.population.string(0).to_vec();
            let score = *self.population.score(0);
            return (best, score);
        }
        let mut buffer = vec![0.0; dimension];
        let mut best = vec![0.0; dimension];
        let score = if self.dual.is_some() {
            repair::repair(
                &mut evaluator,
                &self.feasible.string,
                self.feasible.score,
                corrected.iter().map(|string| &string[..]),
                &mut buffer,
                &mut best,
            )
        } else {
            let candidates = (0..self.population.len().min(REPAIR_CANDIDATES))
                .map(|index| self.population.string(index));
            repair::repair(
                &mut evaluator,
                &self.feasible.string,
                self.feasible.score,
                candidates,
                &mut buffer,
                &mut best,
            )
        };
        (best, score)
    }
}

/// The null-space encoding takes its anchor as soon as a string is this far inside every
/// cone and torque limit (relative to the load's force scale)...
const ANCHOR_MARGIN: f64 = 0.2;
/// ...or, if the feasible set is too thin for that, the best strictly feasible string
/// after this many generations of searching.
const ANCHOR_SEARCH: u64 = 50;

/// How many of the best strings the final repair tries to move the answer towards.
const REPAIR_CANDIDATES: usize = 8;

/// `||r||` and `||r_n||` of 3n local forces.
fn force_norms(forces: &[f64]) -> (f64, f64) {
    let (mut total, mut normal) = (0.0, 0.0);
    for force in forces.chunks_exact(3) {
        normal += force[0] * force[0];
        total += force[0] * force[0] + force[1] * force[1] + force[2] * force[2];
    }
    (total.sqrt(), normal.sqrt())
}

/// `(norm - optimum) / optimum`; for a zero optimum (a zero load) 0 when the norm is zero
/// too, else the norm over the smallest positive f64: unboundedly worse, yet finite JSON.
fn relative_gap(norm: f64, optimum: f64) -> f64 {
    if optimum > 0.0 {
        (norm - optimum) / optimum
    } else if norm == 0.0 {
        0.0
    } else {
        norm / f64::MIN_POSITIVE
    }
}

/// Runs the EP to its stop criterion, showing every generation to `observer`; a `Stop`
/// ends it at once with status `cancelled`.
pub fn solve_observed(
    problem: &Problem,
    config: &SolverConfig,
    observer: &mut dyn Observer,
) -> Result<Solution, SolveError> {
    let mut ep = Ep::new(problem, config)?;
    loop {
        let record = ep.step();
        if observer.observe(&record) == Control::Stop {
            return ep.solution(Status::Cancelled);
        }
        if let Some(status) = ep.stop_reason() {
            return ep.solution(status);
        }
    }
}

/// Runs the EP to its stop criterion.
pub fn solve(problem: &Problem, config: &SolverConfig) -> Result<Solution, SolveError> {
    solve_observed(problem, config, &mut |_: &GenerationRecord| {
        Control::Continue
    })
}
