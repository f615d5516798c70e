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

/// An EP run on the 16-contact grasp that is still converging when it stops: its last
/// generation is the generation cap, which the thinning below does not divide.
fn unconverged_run(generations: u64) -> Vec<String> {
    [
        "solve",
        &example("grasp-16"),
        "--method",
        "ep",
        "--encoding",
        "null_space",
        "--seed",
        "1",
        "--max-generations",
        &generations.to_string(),
    ]
    .map(str::to_owned)
    .to_vec()
}

fn solution_of(stdout: &[u8]) -> Value {
    serde_json::from_slice(stdout).expect("the Solution JSON on stdout")
}

fn generations_of(solution: &Value) -> u64 {
    solution["generations"].as_u64().expect("an EP Solution")
}

/// The generation of every stderr line, each of which must be a progress record.
fn json_progress_generations(stderr: &[u8]) -> Vec<u64> {
    String::from_utf8_lossy(stderr)
        .lines()
        .map(|line| {
            let record: Value = serde_json::from_str(line)
                .unwrap_or_else(|error| panic!("not a JSON line ({error}): {line:?}"));
            for field in ["best_norm", "violation", "elapsed_ms", "population"] {
                assert!(record[field].is_number(), "{field} missing from {line}");
            }
            record["generation"].as_u64().expect("a generation")
        })
        .collect()
}

#[test]
fn json_progress_is_thinned_by_every_and_ends_with_the_last_generation() {
    let every = 7;
    let output = grasp_force()
        .args(unconverged_run(100))
        .args(["--progress=json", "--every", &every.to_string()])
        .output()
        .expect("runs");
    assert!(output.status.success());
    let last = generations_of(&solution_of(&output.stdout));
    let generations = json_progress_generations(&output.stderr);
    let (&final_line, thinned) = generations.split_last().expect("progress lines");
    assert_eq!(final_line, last, "the last line is the last generation");
    let multiples: Vec<u64> = (1..=last / every).map(|k| k * every).collect();
    let expected_thinned = if last.is_multiple_of(every) {
        &multiples[..multiples.len() - 1]
    } else {
        &multiples[..]
    };
    assert_eq!(thinned, expected_thinned, "every 7th generation, in order");
}

#[test]
fn a_bare_progress_writes_json_lines_when_stderr_is_not_a_terminal() {
    let output = grasp_force()
        .args(unconverged_run(30))
        .arg("--progress")
        .output()
        .expect("runs");
    assert!(output.status.success());
    let last = generations_of(&solution_of(&output.stdout));
    let generations = json_progress_generations(&output.stderr);
    assert_eq!(generations, (1..=last).collect::<Vec<_>>());
}

#[test]
fn every_needs_progress_and_a_positive_count() {
    for flags in [&["--every", "3"][..], &["--progress=json", "--every", "0"]] {
        let output = grasp_force()
            .args(unconverged_run(10))
            .args(flags)
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(2), "{flags:?}");
        assert!(output.stdout.is_empty());
    }
}

/// A pseudo-terminal: (master, slave).
#[cfg(unix)]
fn pseudo_terminal() -> (std::os::fd::OwnedFd, std::os::fd::OwnedFd) {
    use std::os::fd::FromRawFd;
    let (mut master, mut slave) = (-1, -1);
    // SAFETY: openpty writes two descriptors into the two ints; the name, termios and
    // window size pointers may be null.
    let result = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(result, 0, "openpty: {}", std::io::Error::last_os_error());
    for fd in [master, slave] {
        // Not inherited by the children other tests spawn meanwhile: one holding the
        // slave open would keep the master from reading end-of-file.
        // SAFETY: fcntl on a descriptor this function owns.
        assert_eq!(
            unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) },
            0
        );
    }
    // SAFETY: both descriptors are open and owned by nothing else.
    unsafe {
        (
            std::os::fd::OwnedFd::from_raw_fd(master),
            std::os::fd::OwnedFd::from_raw_fd(slave),
        )
    }
}

/// The text a terminal ends up showing, line by line: what follows the last in-place
/// rewrite of each line (`\r`, erase to the end of the line).
fn terminal_lines(text: &str) -> Vec<String> {
    text.split('\n')
        .map(|line| {
            let line = line.trim_end_matches('\r');
            line.rsplit("\r\x1b[K").next().unwrap_or(line).to_owned()
        })
        .collect()
}

#[cfg(unix)]
#[test]
fn on_a_terminal_progress_is_one_line_rewritten_in_place_then_a_summary() {
    use std::io::Read;

    let (master, slave) = pseudo_terminal();
    let child = grasp_force()
        .args(unconverged_run(1500))
        .arg("--progress")
        .stdout(Stdio::piped())
        .stderr(Stdio::from(slave))
        .spawn()
        .expect("runs");
    // The command (and with it the parent's copy of the slave) is gone: the master reads
    // end-of-file (EIO on Linux) once the child has exited.
    let reader = std::thread::spawn(move || {
        let mut master = std::fs::File::from(master);
        let mut seen = Vec::new();
        let mut buffer = [0u8; 4096];
        while let Ok(read @ 1..) = master.read(&mut buffer) {
            seen.extend_from_slice(&buffer[..read]);
        }
        String::from_utf8_lossy(&seen).into_owned()
    });
    let output = child.wait_with_output().expect("the child exits");
    let terminal = reader.join().expect("the reader");
    assert!(output.status.success(), "{terminal}");
    let solution = solution_of(&output.stdout);

    assert!(
        terminal.matches("\r\x1b[K").count() >= 2,
        "the line is rewritten in place: {terminal:?}"
    );
    assert!(
        !terminal.contains('{'),
        "no JSON lines on a terminal: {terminal:?}"
    );
    let lines = terminal_lines(&terminal);
    let generations = generations_of(&solution);
    assert!(
        lines
            .iter()
            .any(|line| line.starts_with(&format!("gen {generations} "))),
        "the live line ends at the last generation: {lines:?}"
    );
    let status = solution["status"].as_str().unwrap();
    let summary = lines
        .iter()
        .find(|line| line.split_whitespace().next() == Some(status))
        .unwrap_or_else(|| panic!("no summary with status {status}: {lines:?}"));
    let words: Vec<&str> = summary.split_whitespace().collect();
    let shown = words
        .windows(2)
        .find(|pair| pair[0] == "norm")
        .map(|pair| pair[1].parse::<f64>().expect("a number"))
        .unwrap_or_else(|| panic!("no norm in the summary {summary:?}"));
    // The summary shows the Solution's norm to 7 significant digits.
    let norm = solution["norm"].as_f64().unwrap();
    assert_eq!(format!("{shown:.6e}"), format!("{norm:.6e}"), "{summary}");
    assert!(
        summary.contains(&format!("generations {generations}")),
        "{summary}"
    );
}
