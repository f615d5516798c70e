//! The structured interior-point solver against Clarabel, the independent reference:
//! on thousands of generated grasps (feasible, infeasible, torque-limited, orthotropic,
//! pyramid, degenerate, scaled from 1e-6 to 1e6) the default exact solve, whose conic
//! programs the structured solver runs, reaches the same status as Clarabel alone, the
//! same optimal norm to 1e-7 relative (under the objective `total` with cones, the same
//! forces to 1e-8 in all but 1% of the cases), and every optimal answer passes the KKT check
//! of tests/kkt_support (from the duals, independently of both solvers) and the residual
//! checks; every infeasible one carries a certificate. Each program handed to Clarabel
//! and each whole solve Clarabel answered instead is counted, its reason printed, and
//! their rate bounded.
//!
//! The full run (thousands of grasps) takes about a minute in release; in a debug
//! build (CI's `cargo test --all-targets`) the case count is cut tenfold.

use crate::kkt_support;

use std::collections::BTreeMap;

use grasp_force::exact::{self, ConicSolver, StructuredSolver};
use grasp_force::model::FrictionInput;
use grasp_force::model::{MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::request::{FrictionModel, Objective};
use grasp_force::scale::Frame;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Solution, Status};
use kkt_support::kkt_violation;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One generated case: what kind of grasp, and the problem.
struct Case {
    label: String,
    problem: Problem,
    objective: Objective,
    friction_model: FrictionModel,
}

fn problem(input: &ProblemInput) -> Option<Problem> {
    Problem::from_input(input, MAX_CONTACTS).ok()
}

/// The `index`-th case: feasible, infeasible, torque-limited, orthotropic, pyramid,
/// degenerate (coincident or collinear contacts, zero load, tiny friction) and
/// certified (binding torque limits) grasps of 2 to 16 contacts (now and then 32 or
/// 64), a third of them rescaled by 1e-6..1e6 in length and force.
fn case(index: u64) -> Option<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(index ^ 0x5eed_2026);
    let contacts = match rng.random_range(0..20) {
        0 => 32,
        1 => 64,
        _ => rng.random_range(2..=16),
    };
    let options = ScenarioOptions {
        orthotropic: rng.random_range(0.0..1.0),
        torque_limited: rng.random_range(0.0..0.6),
    };
    let seed = rng.random::<u64>();
    let kind = index % 8;
    let (label, mut input) = match kind {
        0 | 1 => ("feasible", scenario::feasible(seed, contacts, options)),
        2 => ("infeasible", scenario::infeasible(seed, contacts, options)),
        3 => (
            "torque-limited",
            scenario::feasible(
                seed,
                contacts,
                ScenarioOptions {
                    torque_limited: 1.0,
                    ..options
                },
            ),
        ),
        4 => (
            "orthotropic",
            scenario::feasible(
                seed,
                contacts,
                ScenarioOptions {
                    orthotropic: 1.0,
                    ..options
                },
            ),
        ),
        5 => ("pyramid", scenario::feasible(seed, contacts, options)),
        6 => {
            let mut input = scenario::feasible(seed, contacts.max(3), options);
            let how = rng.random_range(0..4);
            match how {
                // Two fingers at the same place with the same normal.
                0 => {
                    let copy = input.contacts[0].clone();
                    input.contacts.push(copy);
                }
                // Every contact on one line (G loses rank: no moment about it).
                1 => {
                    for contact in &mut input.contacts {
                        contact.position[1] = 0.0;
                        contact.position[2] = 0.0;
                    }
                }
                // Nothing to hold.
                2 => {
                    input.load.force = vec![0.0; 3];
                    input.load.torque = None;
                }
                // Nearly frictionless.
                _ => {
                    for contact in &mut input.contacts {
                        contact.friction = FrictionInput::Isotropic(1e-3);
                    }
                }
            }
            ("degenerate", input)
        }
        _ => {
            let problem = scenario::certified(seed, contacts.clamp(4, 8), options).ok()?;
            return Some(Case {
                label: "certified".to_owned(),
                problem,
                objective: Objective::Total,
                friction_model: FrictionModel::Cone,
            });
        }
    };
    let mut label = label.to_owned();
    if rng.random_range(0..3) == 0 {
        let length = 10f64.powf(rng.random_range(-6.0..6.0));
        let force = 10f64.powf(rng.random_range(-6.0..6.0));
        input = scenario::rescaled(&input, length, force);
        label.push_str(" scaled");
    }
    let friction_model = if kind == 5 {
        FrictionModel::Pyramid([3, 4, 8][rng.random_range(0..3)])
    } else {
        FrictionModel::Cone
    };
    let objective = if rng.random_range(0..2) == 0 {
        Objective::Total
    } else {
        Objective::Normal
    };
    Some(Case {
        label,
        problem: problem(&input)?,
        objective,
        friction_model,
    })
}

fn objective_norm(solution: &Solution, objective: Objective) -> f64 {
    match objective {
        Objective::Total => solution.norm,
        Objective::Normal => solution.normal_norm,
    }
}

/// What the run saw: cases per status, and Clarabel's runs by reason.
#[derive(Default)]
struct Tally {
    cases: usize,
    statuses: BTreeMap<String, usize>,
    delegated: BTreeMap<String, usize>,
    whole_fallbacks: usize,
    cases_with_clarabel: usize,
    /// Solves answered by the Newton steps on the dual from the least-norm multipliers.
    newton_answers: usize,
    structured_us: f64,
    clarabel_us: f64,
    /// Optimal answers under `total` and friction cones whose forces were compared, and
    /// those (index, label, distance) further apart than `FORCES_APART`.
    forces_compared: usize,
    forces_apart: Vec<String>,
}

/// Under the objective `total` the optimal forces are unique (a strictly convex
/// objective), and the exact solve polishes them on the dual (`exact::polish`) to
/// round-off: the two solvers' forces agree to this share of the larger of the norm and
/// the load's force scale (measured before the polish: 156 of 897 random grasps further
/// apart than 1e-6, up to 1.4e-5; after it: none beyond 5.8e-11).
const FORCES_APART: f64 = 1e-8;

/// Checks one case against Clarabel; an error describes what differs.
fn check(case: &Case, tally: &mut Tally) -> Result<(), String> {
    let budget = grasp_force::budget::Budget::UNLIMITED;
    let started = std::time::Instant::now();
    let (ours, certificate) = exact::solve(
        &case.problem,
        &exact::ExactOptions::new(case.objective, case.friction_model)
            .within(&budget)
            .using(ConicSolver::Structured),
    )
    .map_err(|error| format!("structured: {error}"))?;
    tally.structured_us += started.elapsed().as_secs_f64() * 1e6;
    let started = std::time::Instant::now();
    let (reference, _) = exact::solve(
        &case.problem,
        &exact::ExactOptions::new(case.objective, case.friction_model)
            .within(&budget)
            .using(ConicSolver::Clarabel),
    )
    .map_err(|error| format!("clarabel: {error}"))?;
    tally.clarabel_us += started.elapsed().as_secs_f64() * 1e6;
    tally.cases += 1;
    *tally
        .statuses
        .entry(format!("{:?}", ours.status))
        .or_default() += 1;
    // The Newton steps' note says no program ran at all; every other note is a program
    // or a solve handed to Clarabel.
    let (newton, handed_on): (Vec<&String>, Vec<&String>) = certificate
        .notes
        .iter()
        .partition(|note| note.as_str() == exact::NEWTON_NOTE);
    tally.newton_answers += newton.len();
    if !handed_on.is_empty() {
        tally.cases_with_clarabel += 1;
    }
    for note in handed_on {
        if note.starts_with("whole solve") {
            tally.whole_fallbacks += 1;
        }
        // Group the reasons by their words, without the numbers.
        let key: String = note
            .chars()
            .map(|c| if c.is_ascii_digit() { '#' } else { c })
            .collect();
        *tally.delegated.entry(key).or_default() += 1;
    }
    if ours.status != reference.status
        && !(reference.status == Status::Inaccurate
            && matches!(ours.status, Status::Optimal | Status::Infeasible))
    {
        return Err(format!(
            "status {:?} where Clarabel says {:?} ({:?} / {:?})",
            ours.status, reference.status, ours.detail, reference.detail
        ));
    }
    match ours.status {
        Status::Optimal => {
            let (a, b) = (
                objective_norm(&ours, case.objective),
                objective_norm(&reference, case.objective),
            );
            let scale = a.max(b).max(Frame::of(&case.problem).force);
            if (a - b).abs() > 1e-7 * scale {
                return Err(format!("optimal norm {a:e} where Clarabel's is {b:e}"));
            }
            if case.objective == Objective::Total && case.friction_model == FrictionModel::Cone {
                let distance = ours
                    .world_forces()
                    .iter()
                    .zip(reference.world_forces())
                    .map(|(ours, theirs)| (ours - theirs).norm())
                    .fold(0.0, f64::max);
                tally.forces_compared += 1;
                if distance > FORCES_APART * scale {
                    tally.forces_apart.push(format!(
                        "{} ({}): {:.1e}",
                        case.problem.contacts().len(),
                        case.label,
                        distance / scale
                    ));
                }
            }
            if !ours.feasible {
                return Err(format!("optimal but residuals {:?}", ours.residuals));
            }
            let bound = ours.lower_bound.ok_or("optimal without a lower bound")?;
            if bound > a {
                return Err(format!("lower bound {bound:e} above the norm {a:e}"));
            }
            let violation = kkt_violation(&certificate);
            if violation.is_nan() || violation >= 1e-8 {
                return Err(format!("KKT violation {violation:e}"));
            }
        }
        Status::Infeasible => {
            let proved = match &ours.closest {
                Some(closest) => closest.certificate.is_some(),
                None => ours.detail.is_some(),
            };
            if !proved || ours.feasible {
                return Err("infeasible without its certificate".to_owned());
            }
        }
        _ => {
            if ours.detail.is_none() {
                return Err("inaccurate without a detail".to_owned());
            }
        }
    }
    Ok(())
}

fn run_cases(count: u64) -> Tally {
    let mut tally = Tally::default();
    let mut failures = Vec::new();
    let first: u64 = std::env::var("STRUCTURED_FIRST")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    for index in first..count {
        let started = std::time::Instant::now();
        if std::env::var_os("STRUCTURED_VERBOSE").is_some() {
            println!("case {index}");
        }
        let Some(case) = case(index) else { continue };
        let built = started.elapsed().as_secs_f64();
        let outcome = check(&case, &mut tally);
        let took = started.elapsed().as_secs_f64();
        if took > 0.05 {
            println!(
                "slow case {index} ({}, {} contacts): built in {built:.3} s, {took:.3} s in all",
                case.label,
                case.problem.contacts().len()
            );
        }
        if let Err(why) = outcome {
            failures.push(format!(
                "case {index} ({}, {} contacts, {:?}, {:?}): {why}",
                case.label,
                case.problem.contacts().len(),
                case.objective,
                case.friction_model
            ));
        }
    }
    println!("{} cases: {:?}", tally.cases, tally.statuses);
    println!(
        "answered by the dual Newton steps: {} (no interior-point run)",
        tally.newton_answers
    );
    println!(
        "cases where Clarabel ran: {} ({} whole solves); reasons:",
        tally.cases_with_clarabel, tally.whole_fallbacks
    );
    for (reason, count) in &tally.delegated {
        println!("  {count:5}  {reason}");
    }
    println!(
        "optimal forces compared (total, cones): {}; further apart than {FORCES_APART:e}: {} {:?}",
        tally.forces_compared,
        tally.forces_apart.len(),
        tally.forces_apart
    );
    // Before the polish 839 of these 970 were further apart than 1e-8; after it, one
    // degenerate, rescaled grasp of 11 contacts (6.1e-8).
    assert!(
        tally.forces_apart.len() * 100 <= tally.forces_compared,
        "optimal forces further apart than {FORCES_APART:e} in {} of {} cases",
        tally.forces_apart.len(),
        tally.forces_compared
    );
    println!(
        "mean certified solve: structured {:.1} us, Clarabel {:.1} us",
        tally.structured_us / tally.cases.max(1) as f64,
        tally.clarabel_us / tally.cases.max(1) as f64
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    tally
}

/// Thousands of grasps in release, a tenth of that in a debug build.
#[test]
fn generated_grasps_match_clarabel_and_pass_the_checks() {
    let count = std::env::var("STRUCTURED_CASES")
        .ok()
        .and_then(|value| value.parse().ok())
        .unwrap_or(if cfg!(debug_assertions) { 240 } else { 2400 });
    let tally = run_cases(count);
    assert!(
        tally.cases as u64 >= count * 9 / 10,
        "only {} cases built",
        tally.cases
    );
    // Newton steps on the dual from the least-norm multipliers answer nearly every optimum
    // under `total` with cones without an interior-point run: 959 of 970 in release when
    // they became the first try (each through the checks above, like any answer).
    assert!(
        tally.newton_answers * 100 >= tally.forces_compared * 90,
        "the Newton steps answered {} of {} optima",
        tally.newton_answers,
        tally.forces_compared
    );
    // The structured solver answers nearly every case itself. Measured on the 2,400
    // release cases before the Newton steps came first (with them: Clarabel in 27, 20
    // whole solves): Clarabel ran in 41, 34 of them whole solves: 28 answers whose
    // residuals our checks did not accept (and no infeasibility certificate verified),
    // 6 optima with a KKT residual above 1e-9; in the other 7 cases Clarabel solved
    // single programs the structured solver ended with `NumericalError` or
    // `MaxIterations`. It was 68 of 800 before the structured solver's first
    // regularisation dropped from Clarabel's 1e-8 to 1e-14.
    assert!(
        tally.whole_fallbacks * 100 <= tally.cases * 4,
        "{} of {} solves fell back to Clarabel",
        tally.whole_fallbacks,
        tally.cases
    );
    assert!(
        tally.cases_with_clarabel * 100 <= tally.cases * 5,
        "Clarabel ran in {} of {} cases",
        tally.cases_with_clarabel,
        tally.cases
    );
}

#[test]
fn paper_examples_solve_as_clarabel_does() {
    for name in scenario::PAPER_EXAMPLES {
        let problem = scenario::paper_example(name).unwrap();
        for objective in [Objective::Total, Objective::Normal] {
            let program = exact::main_program_of(&problem, objective, FrictionModel::Cone);
            let mut solver = StructuredSolver::new();
            let ours = solver.solve(&program).expect("in the class");
            let reference = exact::clarabel_program(&program).unwrap();
            // Clarabel reaches its tight tolerances; the structured solver may stop a few
            // digits short of them (`AlmostSolved`), which the checks then judge.
            assert_eq!(reference.status, "Solved", "{name}");
            assert!(ours.status.contains("Solved"), "{name}: {}", ours.status);
            let difference = ours
                .x
                .iter()
                .zip(&reference.x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(difference < 1e-6, "{name}: {difference:e}");
            println!(
                "{name} {objective:?}: {} iterations (Clarabel {})",
                ours.iterations, reference.iterations
            );
            let case = Case {
                label: name.to_owned(),
                problem: problem.clone(),
                objective,
                friction_model: FrictionModel::Cone,
            };
            check(&case, &mut Tally::default()).unwrap_or_else(|why| panic!("{name}: {why}"));
        }
    }
}

/// A warm start keeps the last iterate, laid out by the last program's blocks: a program
/// of the same size whose columns group into other blocks starts cold (before, its
/// padded variables were read past the kept iterate's end).
#[test]
fn a_warm_start_on_other_blocks_starts_cold() {
    use grasp_force::exact::{Cone, ConicProgram, SparseMatrix};
    // min 1/2 |x|^2 with x0 + x1 + x2 = 1 and a second-order cone on three rows.
    let program = |cone_entries: Vec<(usize, usize, f64)>| {
        let mut entries = vec![(0, 0, 1.0), (0, 1, 1.0), (0, 2, 1.0)];
        entries.extend(cone_entries);
        ConicProgram {
            p: SparseMatrix {
                nrows: 3,
                ncols: 3,
                entries: (0..3).map(|i| (i, i, 1.0)).collect(),
            },
            q: vec![0.0; 3],
            a: SparseMatrix {
                nrows: 4,
                ncols: 3,
                entries,
            },
            b: vec![1.0, 0.0, 0.0, 0.0],
            cones: vec![Cone::Zero(1), Cone::SecondOrder(3)],
        }
    };
    // One block: the cone is (x0, x1, x2) and ties the three columns.
    let one_block = program(vec![(1, 0, -1.0), (2, 1, -1.0), (3, 2, -1.0)]);
    // Three blocks: the cone is (x0, 0, 0) (structural zeros on x0); x1, x2 are free.
    let three_blocks = program(vec![(1, 0, -1.0), (2, 0, 0.0), (3, 0, 0.0)]);
    let mut solver = StructuredSolver::new();
    let first = solver.solve(&one_block).expect("in the class");
    assert!(first.status.contains("Solved"), "{}", first.status);
    for program in [&three_blocks, &one_block, &three_blocks] {
        let answer = solver.solve_warm(program).expect("in the class");
        assert_eq!(answer.x.len(), 3);
        let reference = exact::clarabel_program(program).unwrap();
        assert_eq!(answer.status, reference.status);
        for (ours, theirs) in answer.x.iter().zip(&reference.x) {
            assert!(
                (ours - theirs).abs() < 1e-6,
                "{:?} {:?}",
                answer.x,
                reference.x
            );
        }
    }
}

/// The contacts of real hands (issue 26) on the structured solver: soft fingers
/// (4-dimensional cones, a torsion column each), normal force limits and frictionless
/// contacts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hand {
    AllSoft,
    MixedSoftAndPoint,
    LimitedLoose,
    LimitedBinding,
    LimitedPoint,
    Frictionless,
    OrthotropicSoft,
    Infeasible,
}

const HANDS: [Hand; 8] = [
    Hand::AllSoft,
    Hand::MixedSoftAndPoint,
    Hand::LimitedLoose,
    Hand::LimitedBinding,
    Hand::LimitedPoint,
    Hand::Frictionless,
    Hand::OrthotropicSoft,
    Hand::Infeasible,
];

/// A seeded grasp of `hand`'s kind, of 3 to 16 contacts (now and then 64), with
/// torsional friction 0.02..0.17 (the generator draws contacts on a box of size 1) and
/// caps set from Clarabel's own optimum of the uncapped grasp: 1.5 times its largest
/// normal force (loose) or 0.8 times it (binding, or infeasible if no force fits).
fn hand(kind: Hand, seed: u64) -> Option<Problem> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x50f7_2026);
    let contacts = if rng.random_range(0..10) == 0 {
        64
    } else {
        rng.random_range(3..=16)
    };
    let options = ScenarioOptions {
        orthotropic: if kind == Hand::OrthotropicSoft {
            1.0
        } else {
            rng.random_range(0.0..0.5)
        },
        torque_limited: 0.0,
    };
    let generated = rng.random::<u64>();
    let mut input = match kind {
        Hand::Infeasible => scenario::infeasible(generated, contacts, options),
        _ => scenario::feasible(generated, contacts, options),
    };
    let frictionless = rng.random_range(0..input.contacts.len());
    for (index, contact) in input.contacts.iter_mut().enumerate() {
        let gamma = rng.random_range(0.02..0.17);
        match kind {
            Hand::LimitedPoint => {}
            Hand::MixedSoftAndPoint if index % 2 == 1 => {}
            Hand::Frictionless if index == frictionless => {
                contact.friction = FrictionInput::Isotropic(0.0);
            }
            _ => contact.torsional_friction = Some(gamma),
        }
    }
    if matches!(
        kind,
        Hand::LimitedLoose | Hand::LimitedBinding | Hand::LimitedPoint
    ) {
        let free = problem(&input)?;
        let (optimum, _) = exact::solve(
            &free,
            &exact::ExactOptions::new(Objective::Total, FrictionModel::Cone)
                .using(ConicSolver::Clarabel),
        )
        .ok()?;
        let largest = free
            .contacts()
            .iter()
            .zip(optimum.world_forces())
            .map(|(contact, force)| contact.normal().dot(&force))
            .fold(0.0, f64::max);
        let cap = if kind == Hand::LimitedLoose { 1.5 } else { 0.8 } * largest;
        if cap.is_nan() || cap <= 0.0 {
            return None;
        }
        for contact in &mut input.contacts {
            contact.max_normal_force = Some(cap);
        }
    }
    problem(&input)
}

/// Where no Newton polish takes an optimum to round-off (soft fingers, caps), the two
/// interior-point answers' forces agree to the accuracy of the iteration's stopping
/// tests (measured on these hands: up to 1.1e-5 of the scale), as in `tests/core/soft`.
const FORCES_APART_UNPOLISHED: f64 = 1e-4;

/// The default exact solve of the generated hands is the structured solver's (no program
/// and no whole solve handed to Clarabel, but for at most 2% of them: only the dual
/// Newton steps' note may stand in the certificate), and agrees with Clarabel alone in status, norm (1e-6
/// relative to the larger of the norm and the force scale) and, under the objective
/// `total` (whose optimal forces are unique), forces and torsions (over the frame's
/// length) to [`FORCES_APART_UNPOLISHED`] of it.
#[test]
fn the_contacts_of_real_hands_are_solved_by_the_structured_solver_as_by_clarabel() {
    let mut failures = Vec::new();
    let mut handed = Vec::new();
    let mut cases = 0;
    let mut solved = BTreeMap::new();
    for seed in 0..24 {
        for kind in HANDS {
            let Some(problem) = hand(kind, seed) else {
                continue;
            };
            let objective = if seed % 3 == 2 {
                Objective::Normal
            } else {
                Objective::Total
            };
            let options = exact::ExactOptions::new(objective, FrictionModel::Cone);
            let context = format!(
                "{kind:?} seed {seed} ({} contacts, {objective:?})",
                problem.contacts().len()
            );
            let (ours, certificate) = exact::solve(&problem, &options).expect("solves");
            let (reference, _) =
                exact::solve(&problem, &options.using(ConicSolver::Clarabel)).expect("solves");
            let handed_on: Vec<&String> = certificate
                .notes
                .iter()
                .filter(|note| note.as_str() != exact::NEWTON_NOTE)
                .collect();
            if certificate.solver != ConicSolver::Structured || !handed_on.is_empty() {
                handed.push(format!("{context}: {handed_on:?}"));
            }
            cases += 1;
            *solved
                .entry(format!("{kind:?} {:?}", ours.status))
                .or_insert(0) += 1;
            if ours.status != reference.status {
                failures.push(format!(
                    "{context}: status {:?} where Clarabel says {:?}",
                    ours.status, reference.status
                ));
                continue;
            }
            if ours.status != Status::Optimal {
                continue;
            }
            let (a, b) = (
                objective_norm(&ours, objective),
                objective_norm(&reference, objective),
            );
            let scale = a.max(b).max(Frame::of(&problem).force);
            if (a - b).abs() > 1e-6 * scale {
                failures.push(format!("{context}: norm {a:e} where Clarabel's is {b:e}"));
            }
            if objective == Objective::Total {
                let apart = ours
                    .world_forces()
                    .iter()
                    .zip(reference.world_forces())
                    .map(|(ours, theirs)| (ours - theirs).norm())
                    .fold(0.0, f64::max);
                let length = Frame::of(&problem).length;
                let twisted = ours
                    .torsions()
                    .iter()
                    .zip(reference.torsions())
                    .map(|(ours, theirs)| (ours - theirs).abs() / length)
                    .fold(0.0, f64::max);
                if apart.max(twisted) > FORCES_APART_UNPOLISHED * scale {
                    failures.push(format!(
                        "{context}: forces {:.1e}, torsions {:.1e} apart",
                        apart / scale,
                        twisted / scale
                    ));
                }
            }
        }
    }
    println!("{cases} solves: {solved:?}");
    println!("{} handed to Clarabel: {handed:?}", handed.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Measured: 1 of 190 (a mixed grasp under `normal` whose answer ended at the reduced
    // tolerances and did not pass the residual checks, so Clarabel solved it again).
    assert!(
        handed.len() * 50 <= cases,
        "{} of {cases} solves handed to Clarabel",
        handed.len()
    );
    // Each kind reached the comparison (the caps' reference solves built them).
    for kind in HANDS {
        let count: usize = solved
            .iter()
            .filter(|(key, _)| key.starts_with(&format!("{kind:?} ")))
            .map(|(_, count)| count)
            .sum();
        assert!(count >= 12, "only {count} {kind:?} grasps solved");
    }
}

/// The interior-point solver alone on the main programs of the same hands (no Newton
/// steps, no checks around it): it takes every one (4-dimensional cones, 4-column
/// blocks, the caps' rows, a frictionless contact's rows), solves all but a few (at most
/// 2%, which the default path hands to Clarabel), reaches Clarabel's status and
/// objective (1e-6), and under `total` its `x` is Clarabel's to [`FORCES_APART_UNPOLISHED`]
/// (the program's units: the force unit of the frame).
#[test]
fn the_interior_point_solver_takes_the_programs_of_real_hands() {
    let mut solver = StructuredSolver::new();
    let mut failures = Vec::new();
    let mut unsolved = Vec::new();
    let mut programs = 0;
    for seed in 0..12 {
        for kind in HANDS {
            let Some(problem) = hand(kind, seed) else {
                continue;
            };
            for objective in [Objective::Total, Objective::Normal] {
                let program = exact::main_program_of(&problem, objective, FrictionModel::Cone);
                let context = format!(
                    "{kind:?} seed {seed} ({} contacts, {objective:?})",
                    problem.contacts().len()
                );
                programs += 1;
                let ours = match solver.solve(&program) {
                    Ok(answer) => answer,
                    Err(why) => {
                        failures.push(format!("{context}: refused: {why}"));
                        continue;
                    }
                };
                let reference = exact::clarabel_program(&program).unwrap();
                let infeasible = |status: &str| status.contains("Infeasible");
                if !(infeasible(&ours.status) || ours.status.contains("Solved")) {
                    // Not solved: the default path hands such a program to Clarabel.
                    unsolved.push(format!(
                        "{context}: {} where Clarabel says {}",
                        ours.status, reference.status
                    ));
                    continue;
                }
                if infeasible(&ours.status) != infeasible(&reference.status) {
                    failures.push(format!(
                        "{context}: {} where Clarabel says {}",
                        ours.status, reference.status
                    ));
                    continue;
                }
                if infeasible(&ours.status) {
                    continue;
                }
                // Under `normal` the tangential forces need not be unique: compare the
                // objective there, every variable under `total`.
                let value = |x: &[f64]| {
                    program
                        .p
                        .entries
                        .iter()
                        .map(|&(i, j, p)| 0.5 * x[i] * p * x[j])
                        .sum::<f64>()
                };
                let (a, b) = (value(&ours.x), value(&reference.x));
                if (a - b).abs() > 1e-6 * a.max(b).max(1.0) {
                    failures.push(format!(
                        "{context}: objective {a:e} where Clarabel's is {b:e}"
                    ));
                }
                if objective == Objective::Total {
                    let difference = ours
                        .x
                        .iter()
                        .zip(&reference.x)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    if difference > FORCES_APART_UNPOLISHED {
                        failures.push(format!("{context}: x {difference:e} apart"));
                    }
                }
            }
        }
    }
    println!("{} of {programs} not solved: {unsolved:?}", unsolved.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Measured: 1 of 192 (a capped soft grasp that cannot hold, under `normal`: the
    // iterate shrinks to zero, `tau` faster than `kappa` grows, until a cone's point
    // meets its boundary, 41 iterations; Clarabel proves it infeasible in 10).
    assert!(
        unsolved.len() * 50 <= programs,
        "{} of {programs} programs not solved",
        unsolved.len()
    );
}
