//! `grasp-force score` (issue 13): candidates from a JSON array, a batch request or
//! NDJSON, scored on `--jobs` threads; one result a line as each finishes (every index
//! once, each the exact solve of that candidate alone), a bad candidate named by its
//! path, then the ranking.

use std::io::Write;
use std::process::{Command, Stdio};

use grasp_force::scenario::{self, ScenarioOptions};
use serde_json::{Value, json};

fn grasp_force() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grasp-force"))
}

fn candidates(count: usize) -> Vec<Value> {
    (0..count)
        .map(|seed| {
            serde_json::to_value(scenario::feasible(
                seed as u64 + 40,
                4,
                ScenarioOptions::default(),
            ))
            .expect("JSON")
        })
        .collect()
}

/// Runs `score` with `input` on stdin; its stdout lines as JSON.
fn score(args: &[&str], input: &str) -> (i32, Vec<Value>, String) {
    let mut child = grasp_force()
        .arg("score")
        .arg("-")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    // A command refused at its flags exits without reading stdin: the pipe closes.
    let written = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.as_bytes());
    if let Err(error) = written {
        assert_eq!(error.kind(), std::io::ErrorKind::BrokenPipe, "{error}");
    }
    let output = child.wait_with_output().expect("it exits");
    let lines = String::from_utf8(output.stdout)
        .expect("UTF-8")
        .lines()
        .map(|line| serde_json::from_str(line).expect("each line is JSON"))
        .collect();
    (
        output.status.code().unwrap_or(-1),
        lines,
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn every_form_of_input_gives_the_same_results_and_ranking() {
    let mut all = candidates(9);
    all[4] = json!({"contacts": [{"position": [1, 0, 0], "normal": [0, 0, 0], "friction": 0.5}],
                    "load": {"force": [0, 0, -1]}});
    let array = serde_json::to_string(&all).unwrap();
    let envelope = json!({"candidates": all}).to_string();
    let ndjson: String = all
        .iter()
        .map(|candidate| format!("{candidate}\n"))
        .collect();
    let mut answers = Vec::new();
    for (input, jobs) in [(&array, "1"), (&envelope, "2"), (&ndjson, "3")] {
        let (code, lines, stderr) = score(&["--jobs", jobs], input);
        assert_eq!(code, 0, "{stderr}");
        let (closing, results) = lines.split_last().expect("lines");
        assert_eq!(results.len(), all.len());
        let mut by_index = vec![Value::Null; all.len()];
        for result in results {
            let index = result["index"].as_u64().expect("an index") as usize;
            assert!(by_index[index].is_null(), "{index} twice");
            by_index[index] = result.clone();
        }
        assert_eq!(
            by_index[4]["error"]["field"], "candidates[4].contacts[0].normal",
            "{}",
            by_index[4]
        );
        assert_eq!(closing["summary"]["errors"], 1, "{closing}");
        // The service's closing line's fields, and no others.
        let mut fields: Vec<&str> = closing
            .as_object()
            .expect("an object")
            .keys()
            .map(String::as_str)
            .collect();
        fields.sort_unstable();
        assert_eq!(fields, ["elapsed_ms", "ranking", "summary"], "{closing}");
        assert!(
            closing["elapsed_ms"].as_f64().is_some_and(|ms| ms >= 0.0),
            "{closing}"
        );
        answers.push((by_index, closing["ranking"].clone()));
    }
    assert!(
        answers.windows(2).all(|pair| pair[0] == pair[1]),
        "the three forms agree"
    );
    // Each result is the candidate's own exact solve, and the ranking sorts by norm.
    let (results, ranking) = &answers[0];
    for (index, result) in results.iter().enumerate() {
        if index == 4 {
            continue;
        }
        let solved = grasp_force()
            .arg("solve")
            .arg("-")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .and_then(|mut child| {
                child
                    .stdin
                    .take()
                    .unwrap()
                    .write_all(all[index].to_string().as_bytes())?;
                child.wait_with_output()
            })
            .expect("solve runs");
        let solution: Value = serde_json::from_slice(&solved.stdout).expect("a Solution");
        assert_eq!(result["norm"], solution["norm"], "{index}");
        assert_eq!(result["status"], solution["status"], "{index}");
    }
    let norms: Vec<f64> = ranking
        .as_array()
        .unwrap()
        .iter()
        .map(|index| {
            results[index.as_u64().unwrap() as usize]["norm"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert_eq!(norms.len(), all.len() - 1);
    assert!(norms.windows(2).all(|pair| pair[0] <= pair[1]), "{norms:?}");
}

#[test]
fn measures_and_ranking_flags_apply_and_bad_flags_exit_2() {
    let input = serde_json::to_string(&candidates(4)).unwrap();
    let (code, lines, stderr) = score(
        &[
            "--measures",
            "force_closure,friction_margin",
            "--rank-by",
            "friction_margin",
        ],
        &input,
    );
    assert_eq!(code, 0, "{stderr}");
    let (closing, results) = lines.split_last().unwrap();
    for result in results {
        assert!(
            result["measures"]["force_closure"]["holds"].is_boolean()
                || result["measures"]["force_closure"]["holds"].is_null(),
            "{result}"
        );
        assert!(
            result["measures"]["friction_margin"]["status"].is_string(),
            "{result}"
        );
    }
    let margin = |index: &Value| {
        results
            .iter()
            .find(|result| result["index"] == *index)
            .and_then(|result| result["measures"]["friction_margin"]["value"].as_f64())
            .expect("a ranked candidate has its margin")
    };
    let margins: Vec<f64> = closing["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(margin)
        .collect();
    assert!(
        margins.windows(2).all(|pair| pair[0] <= pair[1]),
        "{margins:?}"
    );
    for args in [
        &["--measures", "beauty"][..],
        &["--rank-by", "luck"][..],
        &["--measures", "worst_case"][..],
    ] {
        let (code, _, stderr) = score(args, &input);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(!stderr.is_empty());
    }
    let (code, _, stderr) = score(&[], "this is not JSON");
    assert_eq!(code, 2, "{stderr}");
}
