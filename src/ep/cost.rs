//! What an EP run costs, estimated from the request before it runs: the bytes it holds
//! and the flops of one generation, from the number of contacts `n`, of joint-torque
//! rows `K`, the encoding and the (sized) population. The service refuses a run whose
//! bytes exceed its budget (422 naming the field that drives them) and counts the
//! bytes of live jobs against its job memory budget (503 when full).
//!
//! The formulas (f64 numbers; `d` the string length: `n` for `normal`, `3n - 6` for
//! `null_space`, `6 + K` for `dual`; `D = 3n - 6` the null space; `P` the population,
//! `M` the max population, `S = P / 2` the selected offspring):
//!
//! - problem: the null-space encoding's basis and pseudo-inverse `3n (D + 12)`, its
//!   sparse torque rows `6 K` (a row touches one contact's 3 forces), and, while it is
//!   built, the full `Q` of the range's QR `(3n)^2`; the dual encoding adds `G^T`
//!   `3n 6` and its own torque rows `6 K`;
//! - population: strings and their sorting spare `2 M d`, the CMA-ES offspring steps
//!   `P d`;
//! - CMA-ES shape: dense (`d <= cma::SEPARABLE_ABOVE`) `3 d^2`, separable `3 d`.
//!
//! Flops of a generation: `P` evaluations of `2 * 3n * d_map + 6 K` each (`d_map` the
//! string's map width: `D`, `n` or `6`), plus the CMA-ES update: dense
//! `(P + S) d^2 + d^3 / 6`, separable `2 (P + S) d`. Measured against
//! `examples/ep_footprint` on `tests/repros/heavy-dual.json` (BENCHMARKS.md, "Long
//! strings") the byte estimate is within a factor of 1.5 of the resident set before the
//! answer's exact reference solve.

use super::cma::SEPARABLE_ABOVE;
use super::settings::{Encoding, EpSettings, StepSize};
use crate::model::Problem;

const NUMBER: u64 = std::mem::size_of::<f64>() as u64;

/// The estimate of one run, and which part of the request drives its bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Bytes held while the run lives (and while an online job is parked).
    pub bytes: u64,
    /// Flops of one generation.
    pub flops_per_generation: f64,
    /// The bytes of the grasp's matrices (contacts and joints), and of the population
    /// and the CMA-ES (population, max_population and string length).
    pub problem_bytes: u64,
    pub population_bytes: u64,
    /// The population field that contributes the most bytes, in the API's words:
    /// `solver.max_population` (the stored strings) or `solver.population` (the
    /// offspring's steps and the CMA-ES).
    pub population_driver: &'static str,
    /// The population the run will use (sized for its strings, see
    /// [`EpSettings::sized_for`]).
    pub population: usize,
    pub max_population: usize,
}

impl Cost {
    /// The field to name when the run does not fit `budget` bytes: `problem.contacts`
    /// when the grasp alone does not fit, else the population field that drives the rest.
    pub fn driver(&self, budget: u64) -> &'static str {
        if self.problem_bytes > budget {
            "problem.contacts"
        } else {
            self.population_driver
        }
    }

    /// The cost of `settings` on `problem`.
    pub fn of(problem: &Problem, settings: &EpSettings) -> Cost {
        let n = problem.contacts().len() as u64;
        let k = problem.joint_count() as u64;
        // The stacked local components: 3 per point contact, 4 per soft finger, 1 per
        // frictionless contact.
        let forces = super::affine::component_count(problem) as u64;
        let null = forces.saturating_sub(6);
        let sized = settings.sized_for(null as usize);
        let d = match settings.encoding {
            Encoding::Normal => n,
            Encoding::NullSpace => null,
            Encoding::Dual => 6 + k,
        };
        let width = match settings.encoding {
            Encoding::Normal => n,
            Encoding::NullSpace => null,
            Encoding::Dual => 6,
        };
        let population = sized.population as u64;
        let max_population = sized.max_population as u64;
        let mut problem_numbers = forces * (null + 12) + 6 * k + forces * forces;
        if settings.encoding == Encoding::Dual {
            problem_numbers += forces * 6 + 6 * k;
        }
        let uses_cma =
            settings.encoding == Encoding::Dual || settings.step_size == StepSize::SelfAdaptive;
        let (shape_numbers, update_flops) = if !uses_cma {
            (0, 0.0)
        } else if d as usize <= SEPARABLE_ABOVE {
            let df = d as f64;
            (
                3 * d * d,
                (population as f64 * 1.5) * df * df + df * df * df / 6.0,
            )
        } else {
            (3 * d, 2.0 * (population as f64 * 1.5) * d as f64)
        };
        let steps = if uses_cma { population * d } else { 0 };
        let strings = 2 * max_population * d;
        let problem_bytes = NUMBER * problem_numbers;
        let population_bytes = NUMBER * (strings + steps + shape_numbers);
        let evaluation = 2.0 * forces as f64 * width as f64 + 6.0 * k as f64;
        let flops_per_generation = population as f64 * evaluation + update_flops;
        let population_driver = if strings >= steps + shape_numbers {
            "solver.max_population"
        } else {
            "solver.population"
        };
        Cost {
            bytes: problem_bytes + population_bytes,
            problem_bytes,
            population_bytes,
            flops_per_generation,
            population_driver,
            population: sized.population,
            max_population: sized.max_population,
        }
    }
}
