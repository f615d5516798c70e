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

#[test]
fn solve_help_describes_every_option_with_its_values_and_defaults() {
    let output = grasp_force().args(["solve", "--help"]).output().unwrap();
    assert!(output.status.success());
    let help = String::from_utf8_lossy(&output.stdout);
    for option in [
        "--method",
        "--objective",
        "--friction-model",
        "--encoding",
        "--seed",
        "--max-generations",
        "--time-limit-ms",
        "--progress",
    ] {
        assert!(help.contains(option), "{option} missing from\n{help}");
    }
    // The values of every enumerated option.
    for value in [
        "exact",
        "ep",
        "total",
        "normal",
        "null_space",
        "dual",
        "cone",
        "pyramid:M",
    ] {
        assert!(help.contains(value), "{value} missing from\n{help}");
    }
    // The defaults, as the library and the service define them.
    let generations = grasp_force::ep::settings::DEFAULT_MAX_GENERATIONS;
    assert!(
        help.contains(&format!("[default: {generations};")),
        "the generation cap is not stated:\n{help}"
    );
    let service = grasp_force::server::config::DEFAULT_MAX_GENERATIONS;
    assert!(
        help.contains(&format!("--max-generations, {service}")),
        "{help}"
    );
    let seed = grasp_force::ep::settings::DEFAULT_SEED;
    assert!(help.contains(&format!("[default: {seed},")), "{help}");
    // Every option has a description: no option line stands alone.
    let lines: Vec<&str> = help.lines().collect();
    for (index, line) in lines.iter().enumerate() {
        if line.trim_start().starts_with("--") {
            let described = line.trim_start().contains("  ")
                || lines.get(index + 1).is_some_and(|next| {
                    !next.trim().is_empty() && !next.trim_start().starts_with('-')
                });
            assert!(described, "{line} has no description");
        }
    }
}

/// `grasp-force solve ... | head` must not panic when the reader has gone.
#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    let mut child = grasp_force()
        .args([
            "solve",
            &example("paper-ex2-iso"),
            "--method",
            "ep",
            "--objective",
            "normal",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The read end closes before the solve (milliseconds) has anything to write.
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(output.status.code(), Some(0));
}

#[test]
fn a_request_file_missing_its_problem_is_told_so() {
    let mut child = grasp_force()
        .args(["solve", "-"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(br#"{"solver": {"method": "ep", "max_generations": 1e3}}"#)
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim_end(), "-: problem: is required");
}
