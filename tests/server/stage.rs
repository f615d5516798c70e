//! An exact answer names the stage of the solve that answered (`stage`), on `/v1/solve`
//! and in each exact result of a batch: the stage the library's own solve of the same
//! problem reports (`exact::Certificate::stage`), spelled as the spec's `Stage` enum.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

use crate::server_support;

use grasp_force::exact::{self, Stage};
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::{FrictionInput, MAX_CONTACTS, Problem, ProblemInput};
use grasp_force::scenario::{self, ScenarioOptions};
use serde_json::{Value, json};
use server_support::{CERTIFIED, TestServer, batch, example};

/// The stage the library's cold solve of `problem` names, as the wire spells it.
fn library_stage(problem: &Value, objective: Objective, friction_model: FrictionModel) -> Value {
    let input: ProblemInput = serde_json::from_value(problem.clone()).expect("a problem");
    let problem = Problem::from_input(&input, MAX_CONTACTS).expect("a valid problem");
    let (_, certificate) = exact::solve(
        &problem,
        &exact::ExactOptions::new(objective, friction_model),
    )
    .expect("solves");
    serde_json::to_value(certificate.stage).expect("a stage is JSON")
}

/// A feasible grasp whose friction is so large that the optimum of objective `normal`
/// (the normal forces alone) is far below the load's scale: its answer comes from the
/// program written in units of that optimum (`refined_frame`).
fn sticky(seed: u64) -> Value {
    let mut input = scenario::feasible(seed, 4, ScenarioOptions::MIXED);
    for contact in &mut input.contacts {
        contact.friction = FrictionInput::Isotropic(50.0);
    }
    serde_json::to_value(input).expect("a problem is JSON")
}

fn infeasible(seed: u64) -> Value {
    serde_json::to_value(scenario::infeasible(seed, 3, ScenarioOptions::MIXED)).expect("JSON")
}

async fn solve(server: &TestServer, problem: &Value, solver: Value) -> Value {
    let response = server
        .post_json("/v1/solve", &json!({"problem": problem, "solver": solver}))
        .await;
    assert_eq!(response.status(), 200);
    response.json().await.expect("JSON")
}

/// The spec's `Stage` enum is the library's stages, in their order, as serde writes them.
#[test]
fn the_spec_names_every_stage() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.yaml");
    let spec: Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(path).expect("the spec")).expect("YAML");
    let names: Vec<Value> = Stage::ALL
        .iter()
        .map(|stage| serde_json::to_value(stage).expect("JSON"))
        .collect();
    assert_eq!(spec["components"]["schemas"]["Stage"]["enum"], json!(names));
    let solution = &spec["components"]["schemas"]["Solution"]["properties"]["stage"];
    assert_eq!(solution["$ref"], "#/components/schemas/Stage");
    let batch = &spec["components"]["schemas"]["BatchScored"]["properties"]["stage"];
    assert_eq!(batch["$ref"], "#/components/schemas/Stage");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_solve_names_the_stage_that_answered() {
    let server = TestServer::start().await;
    let mut seen = Vec::new();
    for (name, _) in CERTIFIED {
        let problem = example(name);
        for (objective, wire) in [(Objective::Total, "total"), (Objective::Normal, "normal")] {
            let answer = solve(
                &server,
                &problem,
                json!({"method": "exact", "objective": wire}),
            )
            .await;
            let expected = library_stage(&problem, objective, FrictionModel::Cone);
            assert_eq!(answer["stage"], expected, "{name} {wire}: {answer}");
            seen.push(answer["stage"].clone());
        }
    }
    // The paper's examples under `total` with cones: the Newton steps on the dual.
    assert_eq!(seen[0], "newton", "{seen:?}");
    let answer = solve(
        &server,
        &sticky(0),
        json!({"method": "exact", "objective": "normal"}),
    )
    .await;
    assert_eq!(answer["stage"], "refined_frame", "{answer}");
    let answer = solve(&server, &infeasible(0), json!({"method": "exact"})).await;
    assert_eq!(answer["status"], "infeasible");
    assert_eq!(answer["stage"], "closest_grasp", "{answer}");
    // The EP has no stages.
    let answer = solve(
        &server,
        &example("paper-ex1-iso"),
        json!({"method": "ep", "seed": 3, "max_generations": 20}),
    )
    .await;
    assert!(answer.get("stage").is_none(), "{answer}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_result_names_the_stage_of_its_solve() {
    let server = TestServer::start().await;
    let candidates = vec![
        example("paper-ex1-iso"),
        sticky(1),
        infeasible(2),
        example("paper-ex2-ortho"),
    ];
    for objective in ["total", "normal"] {
        let solver = json!({"method": "exact", "objective": objective});
        let body = json!({"candidates": candidates, "solver": solver});
        let answer: Value = batch(&server, &body, "application/json")
            .await
            .json()
            .await
            .expect("JSON");
        let results = answer["results"].as_array().expect("results");
        assert_eq!(results.len(), candidates.len());
        for (index, result) in results.iter().enumerate() {
            let alone = solve(&server, &candidates[index], solver.clone()).await;
            assert!(result["stage"].is_string(), "{objective} {index}: {result}");
            assert_eq!(result["stage"], alone["stage"], "{objective} {index}");
        }
        assert_eq!(results[2]["stage"], "closest_grasp", "{}", results[2]);
    }
    let body = json!({"candidates": candidates[..1], "solver": {"method": "ep", "seed": 3, "max_generations": 20}});
    let answer: Value = batch(&server, &body, "application/json")
        .await
        .json()
        .await
        .expect("JSON");
    let result = &answer["results"][0];
    assert!(result["status"].is_string(), "{result}");
    assert!(
        result.get("stage").is_none(),
        "the EP names no stage: {result}"
    );
    server.stop().await;
}
