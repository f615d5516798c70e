//! The body of the fuzz target (`fuzz/fuzz_targets/request.rs`) and of the test that
//! replays its corpus in CI: parse a request, validate it, solve it on a tiny budget,
//! and check that the answer is honest. Exact requests also run the structured
//! interior-point solver on their main conic program directly (the default exact solve
//! runs it too, with Clarabel behind it): it must not panic, and what it calls solved
//! must be finite. They are also solved on an exact `Family` under the request's load
//! and three others on the same grasp (twice it, 2.2 times it, 0.6 times it: the last two
//! on the grasp the family keeps prepared for another load, in a force unit larger and
//! then smaller than their own), each answer as honest as the first.
//! Any panic here is a bug.

use crate::parse;
use crate::request::Method;
use crate::solution::Status;

/// The contact limit for fuzzed input: small, so that each input is cheap to solve.
const FUZZ_MAX_CONTACTS: usize = 16;

/// Runs one input end to end; panics if the library misbehaves.
pub fn exercise(bytes: &[u8]) {
    let Ok((mut request, mut solver)) =
        parse::request_or_problem_with_input(bytes, FUZZ_MAX_CONTACTS)
    else {
        return;
    };
    // A tiny budget: the fuzzer looks for panics and dishonest answers, not optima.
    solver.max_generations = Some(solver.max_generations.unwrap_or(3).min(3));
    solver.time_limit_ms = Some(50);
    solver.population = solver.population.map(|p| p.min(16));
    solver.max_population = solver.max_population.map(|p| p.min(32));
    let Ok(config) = crate::request::SolverConfig::from_input(&solver, "solver") else {
        return;
    };
    request.solver = config;
    let Ok(solution) = crate::solve::solve(&request) else {
        return;
    };
    assert!(!solution.norm.is_nan(), "a NaN norm: {solution:?}");
    if solution.status == Status::Optimal {
        assert!(solution.feasible, "optimal but infeasible: {solution:?}");
    }
    if solution.status == Status::Infeasible {
        // `feasible` only when the closest grasp's residuals are within tolerance.
        assert!(!solution.feasible || solution.closest.is_some());
    }
    if request.solver.method.kind() == Method::Exact {
        assert!(matches!(
            solution.status,
            Status::Optimal | Status::Infeasible | Status::Inaccurate
        ));
    }
    if request.solver.method.kind() == Method::Exact {
        let program = crate::exact::main_program_of(
            &request.problem,
            request.solver.objective,
            request.solver.friction_model,
        );
        if let Ok(answer) = crate::exact::StructuredSolver::new().solve(&program)
            && answer.status.contains("Solved")
        {
            let finite = answer
                .x
                .iter()
                .chain(&answer.s)
                .chain(&answer.z)
                .all(|value| value.is_finite());
            assert!(finite, "a solved structured answer with a NaN: {answer:?}");
        }
    }
    if request.solver.method.kind() == Method::Exact {
        let mut family = crate::exact::Family::new();
        let budget = crate::budget::Budget::new(
            Some(std::time::Instant::now() + std::time::Duration::from_millis(50)),
            None,
        );
        for factor in [1.0, 2.0, 2.2, 0.6] {
            let Some(load) = request.problem.load().scaled(factor) else {
                break;
            };
            let problem = request.problem.with_load(load);
            let Ok(answer) = family.solve_within(
                &problem,
                request.solver.objective,
                request.solver.friction_model,
                &budget,
            ) else {
                continue;
            };
            assert!(!answer.norm.is_nan(), "a NaN norm on a family: {answer:?}");
            assert!(matches!(
                answer.status,
                Status::Optimal | Status::Infeasible | Status::Inaccurate
            ));
            if answer.status == Status::Optimal {
                assert!(
                    answer.feasible,
                    "optimal but infeasible on a family: {answer:?}"
                );
            }
            if answer.status == Status::Infeasible {
                assert!(!answer.feasible || answer.closest.is_some());
            }
        }
    }
    let wire = serde_json::to_vec(&solution).expect("every solution serialises");
    // serde_json writes a non-finite number as `null`: the norms must stay numbers.
    let value: serde_json::Value = serde_json::from_slice(&wire).expect("valid JSON");
    for field in ["norm", "normal_norm"] {
        assert!(
            value[field].is_number(),
            "{field} is not a number on the wire: {value}"
        );
    }
}
