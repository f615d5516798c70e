//! The command line as a user runs it: `grasp-force solve FILE` prints the Solution JSON;
//! bad input goes to stderr with exit code 2.
// The binary is built with the `server` feature only, and so are these tests.
#![cfg(feature = "server")]

use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::Value;

fn grasp_force() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grasp-force"))
}

fn example(name: &str) -> String {
    format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn solving_an_example_prints_its_certified_optimum() {
    let output = grasp_force()
        .args(["solve", &example("paper-ex1-iso")])
        .output()
        .expect("runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let solution: Value = serde_json::from_slice(&output.stdout).expect("JSON on stdout");
    assert_eq!(solution["status"], "optimal");
    assert_eq!(solution["method"], "exact");
    // Certified optimum from an independent SOCP solve (issue 2): ||r|| = 4.351482.
    let norm = solution["norm"].as_f64().unwrap();
    assert!((norm - 4.351482).abs() < 5e-7, "{norm}");
    assert_eq!(solution["feasible"], true);
}

#[test]
fn flags_override_the_request_and_stdin_works() {
    let request = format!(
        r#"{{"problem": {}, "solver": {{"objective": "total"}}}}"#,
        std::fs::read_to_string(example("paper-ex2-iso")).unwrap()
    );
    let mut child = grasp_force()
        .args([
            "solve",
            "-",
            "--objective",
            "normal",
            "--friction-model",
            "pyramid:16",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(request.as_bytes())
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    let solution: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(solution["objective"], "normal");
    // The linearised pyramid can only need more normal force than the exact cone's
    // certified least ||r_n|| of 1.619624 (issue 2).
    assert!(solution["normal_norm"].as_f64().unwrap() >= 1.619624 - 1e-6);
}

#[test]
fn bad_input_exits_with_code_2_and_names_the_field() {
    let mut child = grasp_force()
        .args(["solve", "-"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let problem = std::fs::read_to_string(example("paper-ex1-iso"))
        .unwrap()
        .replacen("\"friction\": 0.6", "\"friction\": -0.6", 1);
    child
        .stdin
        .take()
        .unwrap()
        .write_all(problem.as_bytes())
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("contacts[0].friction"), "{stderr}");
    assert!(output.stdout.is_empty());
}

#[test]
fn a_bad_flag_exits_with_code_2() {
    let output = grasp_force()
        .args([
            "solve",
            &example("paper-ex1-iso"),
            "--friction-model",
            "pyramid:1",
        ])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("sides"));
}
