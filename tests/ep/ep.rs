//! The EP solver (issue 3): reproducibility, feasibility of both encodings, the
//! null-space encoding's gap to the certified optimum, warm start, cancellation and
//! settings validation. Reference optima come from the exact solver (`exact::solve`),
//! whose values for the paper examples are pinned in the exact solver's own tests.

use crate::ep_support;

use ep_support::{MIXED, PAPER_EXAMPLES, paper_example, random_feasible_grasp};
use grasp_force::check::{FEASIBILITY_TOLERANCE, Scales};
use grasp_force::ep::{self, EpSettings, GenerationRecord, Next, Observer, Run};
use grasp_force::model::{LoadInput, ProblemInput};
use grasp_force::request::{Encoding, FrictionModel, Method, Objective, SolverConfig, SolverInput};
use grasp_force::{Load, Problem, Solution, Status, exact};

fn config(encoding: Encoding, seed: u64, max_generations: u64) -> SolverConfig {
    let input = SolverInput {
        method: Some(Method::Ep),
        encoding: Some(encoding),
        seed: Some(seed),
        max_generations: Some(max_generations),
        ..Default::default()
    };
    SolverConfig::from_input(&input, "solver").expect("valid settings")
}

/// Feasible by the library's own checks, and the optimum it carries is the exact one.
fn assert_feasible_answer(problem: &Problem, solution: &Solution, label: &str) {
    assert!(
        solution.feasible,
        "{label}: not feasible: {:?}",
        solution.residuals
    );
    let scales = Scales::of(problem);
    assert!(
        solution.residuals.worst_relative(scales) <= FEASIBILITY_TOLERANCE,
        "{label}: residuals {:?}",
        solution.residuals
    );
    let optimum = solution
        .optimum
        .expect("a feasible problem has a certified optimum");
    let exact = exact::solve(
        problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert!(
        (optimum.norm - exact.norm).abs() <= 1e-12 * exact.norm,
        "{label}"
    );
    let gap = (solution.norm - exact.norm) / exact.norm;
    assert!(
        (optimum.gap - gap).abs() <= 1e-12,
        "{label}: gap {} vs {gap}",
        optimum.gap
    );
    // A feasible answer cannot beat the certified optimum beyond the tolerance.
    assert!(optimum.gap >= -1e-8, "{label}: gap {}", optimum.gap);
}

#[test]
fn same_seed_same_answer_bit_for_bit_and_seeds_matter() {
    let problem = paper_example("paper-ex2-iso");
    for encoding in [Encoding::NullSpace, Encoding::Normal, Encoding::Dual] {
        let run = |seed| ep::solve(&problem, &config(encoding, seed, 300)).unwrap();
        let (first, second, other) = (run(7), run(7), run(8));
        assert_eq!(first.contacts, second.contacts, "{encoding:?}");
        assert_eq!(first.norm.to_bits(), second.norm.to_bits());
        assert_eq!(first.generations, second.generations);
        assert_eq!(first.evaluations, second.evaluations);
        assert_ne!(
            first.contacts, other.contacts,
            "{encoding:?}: the seed is ignored"
        );
    }
}

#[test]
fn null_space_reaches_the_certified_optimum_on_the_paper_examples() {
    for name in PAPER_EXAMPLES {
        let problem = paper_example(name);
        let solution = ep::solve(&problem, &config(Encoding::NullSpace, 1, 1500)).unwrap();
        assert_feasible_answer(&problem, &solution, name);
        let gap = solution.optimum.unwrap().gap;
        assert!(gap <= 1e-3, "{name}: gap {gap}");
        assert_eq!(solution.encoding, Some(Encoding::NullSpace));
        assert_eq!(solution.method, Method::Ep);
    }
}

fn assert_null_space_reaches_optimum(seed: u64, contacts: usize) {
    let problem = random_feasible_grasp(seed, contacts, MIXED);
    let solution = ep::solve(&problem, &config(Encoding::NullSpace, 3, 5000)).unwrap();
    let label = format!("{contacts} contacts, grasp seed {seed}");
    assert_feasible_answer(&problem, &solution, &label);
    let gap = solution.optimum.unwrap().gap;
    assert!(gap <= 1e-3, "{label}: gap {gap}");
}

#[test]
fn null_space_reaches_the_certified_optimum_on_random_feasible_grasps() {
    // Contacts on a cube, 30% orthotropic, 30% torque-limited fingers whose limits cut
    // into the torques the unlimited optimum uses; the generator retries until the exact
    // solver certifies the grasp feasible. 3 to 5 contacts: at 6 and more the EP does not
    // reliably reach 1e-3 in this budget (BENCHMARKS.md has the figures).
    for (seed, contacts) in [(11, 3), (12, 4), (13, 5), (15, 3), (16, 4), (17, 5)] {
        assert_null_space_reaches_optimum(seed, contacts);
    }
}

#[test]
fn dual_reaches_the_certified_optimum_on_the_paper_examples() {
    for name in PAPER_EXAMPLES {
        let problem = paper_example(name);
        let solution = ep::solve(&problem, &config(Encoding::Dual, 1, 1500)).unwrap();
        assert_feasible_answer(&problem, &solution, name);
        let gap = solution.optimum.unwrap().gap;
        assert!(gap <= 1e-4, "{name}: gap {gap}");
        assert_eq!(solution.encoding, Some(Encoding::Dual));
    }
}

#[test]
fn dual_reaches_the_certified_optimum_on_random_grasps_of_6_to_16_contacts() {
    // The sizes where the null-space encoding does not reliably reach 1e-3 (the grasp of
    // seed 14, on which its anchor search fails, included); the dual encoding's strings
    // stay 6 + K numbers long.
    for (seed, contacts) in [(14, 6), (21, 6), (22, 8), (23, 8), (24, 16)] {
        let problem = random_feasible_grasp(seed, contacts, MIXED);
        let solution = ep::solve(&problem, &config(Encoding::Dual, 3, 5000)).unwrap();
        let label = format!("dual, {contacts} contacts, grasp seed {seed}");
        assert_feasible_answer(&problem, &solution, &label);
        let gap = solution.optimum.unwrap().gap;
        assert!(gap <= 1e-3, "{label}: gap {gap}");
    }
}

/// Converges `problem`, moves its load force by 1%, and counts the generations until the
/// best feasible string is within 1e-4 of the new load's certified optimum (from the
/// exact solver): warm (the converged run given the new load) and cold (a new run on the
/// moved problem). Checks that the cold start gets there within the 3000-generation
/// budget and that the warm start is faster; returns the warm run.
fn assert_warm_start_beats_cold_start(problem: &Problem, config: &SolverConfig) -> Run {
    let moved = problem.load().force() * 1.01;
    let new_load = Load::from_input(
        &LoadInput {
            force: moved.iter().copied().collect(),
            ..problem.load().to_input()
        },
        "load",
    )
    .unwrap();
    let moved_problem = problem.with_load(new_load);
    let optimum = exact::solve(
        &moved_problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap()
    .norm;
    let generations_to_optimum = |ep: &mut Run| {
        let start = ep.generation();
        while ep.generation() - start < 3000 {
            if ep
                .best_feasible()
                .is_some_and(|best| best.norm <= optimum * (1.0 + 1e-4))
            {
                break;
            }
            ep.step();
        }
        ep.generation() - start
    };
    let mut warm = Run::from_config(problem, config).unwrap();
    while warm.stop_reason().is_none() {
        warm.step();
    }
    warm.set_load(new_load);
    assert_eq!(
        warm.stop_reason(),
        None,
        "set_load resets the convergence history"
    );
    let warm_generations = generations_to_optimum(&mut warm);
    let mut cold = Run::from_config(&moved_problem, config).unwrap();
    let cold_generations = generations_to_optimum(&mut cold);
    assert!(
        cold_generations < 3000,
        "the cold start reaches the optimum"
    );
    assert!(
        warm_generations < cold_generations,
        "warm {warm_generations} vs cold {cold_generations}"
    );
    warm
}

#[test]
fn dual_warm_start_reconverges_faster_than_a_cold_start() {
    let problem = random_feasible_grasp(22, 8, MIXED);
    let warm = assert_warm_start_beats_cold_start(&problem, &config(Encoding::Dual, 5, 3000));
    let warm_solution = warm.answer(Status::Converged).unwrap();
    assert_feasible_answer(warm.problem(), &warm_solution, "dual warm start");
}

#[test]
/// Was a known failure with the CMSA-ES step sizes (the anchor search never found a
/// strictly feasible string); passes with the CMA-ES core.
fn null_space_on_a_thin_torque_limited_grasp() {
    assert_null_space_reaches_optimum(14, 6);
}

#[test]
fn normal_encoding_finishes_feasible_and_reports_its_gap_honestly() {
    for name in PAPER_EXAMPLES {
        let problem = paper_example(name);
        let solution = ep::solve(&problem, &config(Encoding::Normal, 1, 400)).unwrap();
        assert_feasible_answer(&problem, &solution, name);
        // Its tangential forces are decoded to balance the load exactly.
        assert!(solution.residuals.equilibrium <= 1e-12 * problem.load().force().norm());
        assert_eq!(solution.encoding, Some(Encoding::Normal));
        assert!(solution.generations.unwrap() <= 400);
    }
}

#[test]
fn warm_start_reconverges_faster_than_a_cold_start() {
    let problem = paper_example("paper-ex2-iso");
    let warm = assert_warm_start_beats_cold_start(&problem, &config(Encoding::NullSpace, 5, 3000));
    let warm_solution = warm.answer(Status::Converged).unwrap();
    assert_feasible_answer(warm.problem(), &warm_solution, "warm start");
    assert!(warm_solution.optimum.unwrap().gap <= 1e-4);
}

#[test]
fn an_observer_stop_cancels_within_one_generation() {
    let problem = paper_example("paper-ex1-iso");
    /// Sees every record and stops the run after generation 3.
    struct StopAfterThree(Vec<GenerationRecord>);
    impl Observer for StopAfterThree {
        fn before_step(&mut self, _run: &Run) -> Next {
            if self.0.last().is_some_and(|record| record.generation == 3) {
                Next::Stop
            } else {
                Next::Continue
            }
        }
        fn after_step(
            &mut self,
            _run: &Run,
            record: &GenerationRecord,
        ) -> Result<(), grasp_force::SolveError> {
            self.0.push(*record);
            Ok(())
        }
    }
    let mut observer = StopAfterThree(Vec::new());
    let solution = Run::from_config(&problem, &config(Encoding::NullSpace, 1, 1000))
        .unwrap()
        .solve(&mut observer)
        .unwrap();
    let seen = observer.0;
    assert_eq!(solution.status, Status::Cancelled);
    assert_eq!(solution.generations, Some(3));
    assert_eq!(seen.len(), 3);
    assert!(
        seen.windows(2)
            .all(|pair| pair[1].evaluations > pair[0].evaluations)
    );
    let json = serde_json::to_value(seen[2]).unwrap();
    for field in [
        "generation",
        "evaluations",
        "population",
        "best_energy",
        "best_norm",
        "best_normal_norm",
        "violation",
        "elapsed_ms",
    ] {
        assert!(json.get(field).is_some(), "record lacks {field}");
    }
}

#[test]
fn limits_stop_the_run_with_their_status() {
    let problem = paper_example("paper-ex1-ortho");
    let solution = ep::solve(&problem, &config(Encoding::Normal, 1, 7)).unwrap();
    assert_eq!(solution.status, Status::GenerationLimit);
    assert_eq!(solution.generations, Some(7));
    let input = SolverInput {
        method: Some(Method::Ep),
        max_evaluations: Some(100),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&input, "solver").unwrap();
    let solution = ep::solve(&problem, &config).unwrap();
    assert_eq!(solution.status, Status::EvaluationLimit);
    assert!(solution.evaluations.unwrap() >= 100);
}

#[test]
fn an_infeasible_grasp_is_reported_infeasible_with_the_exact_closest_grasp() {
    // Two fingers pinching along x cannot hold a weight along z with mu = 0.1... they can
    // hold up to 2 * 0.1 * squeeze, so make the load a torque about x they cannot resist.
    let problem = grasp_force::parse::problem(
        br#"{"contacts": [
            {"position": [-1, 0, 0], "normal": [1, 0, 0], "friction": 0.1},
            {"position": [1, 0, 0], "normal": [-1, 0, 0], "friction": 0.1}],
          "load": {"force": [0, 0, 0], "torque": [1, 0, 0]}}"#,
    )
    .unwrap();
    let exact = exact::solve(
        &problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    assert_eq!(exact.status, Status::Infeasible);
    // The exact reference is solved before the first generation: a proof of
    // infeasibility ends the run there, whatever its generation budget.
    for encoding in [Encoding::NullSpace, Encoding::Normal, Encoding::Dual] {
        let solution = ep::solve(&problem, &config(encoding, 1, 100_000)).unwrap();
        assert_eq!(solution.status, Status::Infeasible, "{encoding:?}");
        assert_eq!(solution.generations, Some(0), "{encoding:?}");
        assert_eq!(solution.closest, exact.closest);
        assert!(solution.optimum.is_none());
        assert!(!solution.feasible);
    }
}

#[test]
fn a_zero_load_is_held_by_no_force() {
    let mut input: ProblemInput = serde_json::from_slice(
        &std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/paper-ex1-iso.json"
        ))
        .unwrap(),
    )
    .unwrap();
    input.load = LoadInput {
        force: vec![0.0; 3],
        torque: None,
        point: None,
    };
    let problem = Problem::from_input(&input, 256).unwrap();
    let mut dual = Run::from_config(&problem, &config(Encoding::Dual, 1, 200)).unwrap();
    while dual.stop_reason().is_none() {
        dual.step();
    }
    let best = dual.best_feasible().expect("a feasible string is found");
    assert!(best.feasible);
    assert_eq!(
        best.norm, 0.0,
        "the dual encoding tries the least-norm forces too"
    );
    let mut ep = Run::from_config(&problem, &config(Encoding::NullSpace, 1, 200)).unwrap();
    for _ in 0..20 {
        ep.step();
    }
    let best = ep.best_feasible().expect("zero forces are feasible");
    assert_eq!(
        best.norm, 0.0,
        "the least-norm balancing forces are zero and feasible"
    );
    assert!(best.feasible);
    // The final answer follows the exact referee, whatever it says about a zero load.
    let solution = ep.answer(Status::GenerationLimit).unwrap();
    let reference = exact::solve(
        &problem,
        &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
    )
    .map(|(solution, _)| solution)
    .unwrap();
    if reference.status == Status::Infeasible {
        assert_eq!(solution.status, Status::Infeasible);
    } else {
        assert_eq!(solution.norm, 0.0);
    }
}

#[test]
fn bad_settings_are_named_by_path() {
    let cases: Vec<(SolverInput, &str)> = vec![
        (
            SolverInput {
                max_generations: Some(0),
                ..Default::default()
            },
            "solver.max_generations",
        ),
        (
            SolverInput {
                max_evaluations: Some(0),
                ..Default::default()
            },
            "solver.max_evaluations",
        ),
        (
            SolverInput {
                time_limit_ms: Some(0),
                ..Default::default()
            },
            "solver.time_limit_ms",
        ),
        (
            SolverInput {
                population: Some(1),
                ..Default::default()
            },
            "solver.population",
        ),
        (
            SolverInput {
                population: Some(10),
                max_population: Some(15),
                ..Default::default()
            },
            "solver.max_population",
        ),
        (
            SolverInput {
                mutation_scale: Some(-1.0),
                ..Default::default()
            },
            "solver.mutation_scale",
        ),
        (
            SolverInput {
                mutation_scale: Some(f64::NAN),
                ..Default::default()
            },
            "solver.mutation_scale",
        ),
        (
            SolverInput {
                fitness_window: Some(0),
                ..Default::default()
            },
            "solver.fitness_window",
        ),
        (
            SolverInput {
                weights: Some(grasp_force::request::PenaltyWeights {
                    k1: 1.0,
                    k2: 1.0,
                    k3: 1.0,
                    k4: f64::INFINITY,
                    k5: 1.0,
                }),
                ..Default::default()
            },
            "solver.weights.k4",
        ),
        (
            SolverInput {
                weights: Some(grasp_force::request::PenaltyWeights {
                    k1: 0.0,
                    k2: 1.0,
                    k3: 1.0,
                    k4: 1.0,
                    k5: 1.0,
                }),
                ..Default::default()
            },
            "solver.weights.k1",
        ),
    ];
    for (input, path) in cases {
        let error = EpSettings::from_input(&input, "solver").unwrap_err();
        assert_eq!(error.path, path, "{error}");
        let error = SolverConfig::from_input(&input, "solver").unwrap_err();
        assert_eq!(error.path, path);
    }
    let defaults = EpSettings::from_input(&SolverInput::default(), "solver").unwrap();
    assert_eq!(defaults.encoding, Encoding::Dual);
    let normal = SolverInput {
        objective: Some(Objective::Normal),
        ..Default::default()
    };
    let defaults = EpSettings::from_input(&normal, "solver").unwrap();
    assert_eq!(defaults.encoding, Encoding::NullSpace, "dual needs `total`");
    // The dual encoding adapts its own step sizes; eq. 11 is refused for it.
    let error = EpSettings::from_input(
        &SolverInput {
            step_size: Some(grasp_force::request::StepSize::Fitness),
            ..Default::default()
        },
        "solver",
    )
    .unwrap_err();
    assert_eq!(error.path, "solver.step_size");
    assert_eq!(defaults.seed, ep::settings::DEFAULT_SEED);
}

#[test]
fn the_ep_can_move_to_a_blocking_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Run>();
}

/// The dual strategy's Newton step on its own (no ES around it), from the least-norm
/// multipliers of the true problem (no margin), on generated grasps with orthotropic
/// friction and torque-limited fingers: every step lowers the energy, the energy stays a
/// lower bound of the certified optimum (weak duality: `-E(y) <= |f*|^2 / 2`), and where
/// the steps end the forces `r(y)` are the optimal ones: their norm is the exact
/// solver's optimum to 1e-7 and they balance the load to 1e-7 (scaled). The last steps
/// end where the energy is flat to round-off: measured on 3,000 such grasps (seeds
/// 0..600), all 3,000 end within these bounds (2,999 before the exact optimum was
/// polished: the one outside was the reference's, 1.3e-7 above the optimum). The reference optimum is the
/// exact solver's, certified by its KKT check.
#[test]
fn newton_steps_alone_reach_the_certified_optimum_of_the_dual() {
    use grasp_force::dual::DualEvaluator;
    use grasp_force::ep::affine::Evaluator;
    use grasp_force::ep::settings::DEFAULT_WEIGHTS;
    let mut reached = 0;
    let mut cases = 0;
    for contacts in [3, 4, 5, 6, 8] {
        for seed in 0..12 {
            let problem =
                random_feasible_grasp(7_000 + 100 * contacts as u64 + seed, contacts, MIXED);
            let optimum = exact::solve(
                &problem,
                &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone),
            )
            .map(|(solution, _)| solution)
            .unwrap()
            .norm;
            let evaluator = Evaluator::new(
                &problem,
                Encoding::NullSpace,
                Objective::Total,
                DEFAULT_WEIGHTS,
            );
            let scale = evaluator.frame.force;
            let mut dual = DualEvaluator::from_parts(
                evaluator.dual_parts(),
                evaluator.scaled_wrench(problem.load()),
                Objective::Total,
            );
            let mut string = dual.least_norm_multipliers();
            let mut energy = dual.evaluate(&string);
            let mut evaluations = 0;
            let mut steps = 0;
            while let Some(lower) = dual.newton_step(&mut string, energy, &mut evaluations) {
                assert!(
                    lower <= energy + 1e-13 * energy.abs().max(1.0),
                    "a step raised the energy"
                );
                energy = lower;
                steps += 1;
                if steps == 200 {
                    break;
                }
            }
            // -E(y) is the dual function in scaled units: at most |f*|^2 / 2, to the
            // reference's own accuracy (its answers may violate the constraints by
            // 1e-9 of their scale, and its norm fall below the true optimum by about as
            // much; measured up to 1.1e-8 on this square).
            let bound = 0.5 * (optimum / scale).powi(2);
            assert!(
                -energy <= bound * (1.0 + 1e-7),
                "{contacts} contacts, seed {seed}: dual value {} above the optimum's {bound}",
                -energy
            );
            dual.evaluate(&string);
            let norm = dual.forces().iter().map(|x| x * x).sum::<f64>().sqrt() * scale;
            cases += 1;
            if dual.residual() <= 1e-7 && (norm - optimum).abs() <= 1e-7 * optimum {
                reached += 1;
            } else {
                eprintln!(
                    "{contacts} contacts, seed {seed}: {steps} steps, residual {:.1e}, norm gap {:.1e}",
                    dual.residual(),
                    (norm - optimum) / optimum
                );
            }
        }
    }
    eprintln!("{reached} of {cases}");
    assert_eq!(reached, cases);
}
