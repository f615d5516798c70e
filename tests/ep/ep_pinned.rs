//! Seeded EP runs pinned bit for bit (issue 9): a refactor of the EP must not change a
//! single bit of what a seeded run does.
//!
//! `tests/pinned/ep_runs.json` holds, for each case, the request (problem included, so
//! the cases do not depend on any generator staying the same), an optional load change
//! and the digest of everything the run shows: every generation record (all fields but
//! the wall-clock `elapsed_ms`) and what the final Solution says the EP computed (status,
//! forces, norms, counts), as JSON text, whose numbers are the shortest strings that
//! round-trip to the same f64. The certified optimum an answer carries (`optimum`) comes
//! from the exact solver, not from the EP: it is kept out of the digest and compared to
//! 1e-8 relative, so that the exact solver may change without unpinning the EP: it was
//! 1e-9 while Clarabel alone answered (its scaling changed by round-off); the structured
//! interior-point solver that is now the default agrees with Clarabel's optimum to about
//! 1e-9 (its answers are held to a KKT residual of 1e-9, `exact::MAX_KKT_VIOLATION`), and
//! on paper-ex2-iso after its load change differs from the pinned value by 1.8e-9.
//!
//! How the reference was obtained: written by this test (`PIN_EP_RUNS=write cargo test
//! --test ep_pinned`) on the code before the issue-9 refactor (d8ba0e6), whose digest
//! then also covered the residuals and `detail`, and passed unchanged after it (78f7f96).
//! The digest was then narrowed to the fields above and rewritten once, on 78f7f96
//! itself, before issue 10 changed how residuals are judged. The `dual` cases (and only
//! they) were rewritten once more when the dual strategy gained its Newton step (issue
//! 14, a change of behaviour, not a refactor): the 56 other cases kept their digests, and
//! every rewritten case stops converged with a gap below its pinned one (the largest now
//! 4e-16, against the exact optimum as polished since; the three that hit their
//! generation limit before now converge). The same 19 were rewritten again when the
//! Newton step stopped evaluating its start a second time (the previous step's accepted
//! trial, still in place): with that evaluation still counted, every digest passed
//! unchanged; counted no more, only their `evaluations` differ (status, generations and
//! norms equal the previous pins). Then 8 of them once more when the Newton step
//! solved its system by eliminating each contact's torque rows (the Hessian's arrow)
//! instead of factorising it whole: the same steps in other rounding; the same statuses
//! and generations, norms within 4.5e-13 relative of the previous pins. And all 19 when
//! the step's damping was capped at its share of the gradient (quadratic convergence
//! near the optimum): the same statuses, generations within 2 of the previous pins
//! (random-3 15 -> 13, random-6-limited 13 -> 14), norms within 8e-13 (random-6-limited
//! now on its certified optimum, before 7.8e-13 below it). And 11 of them (the
//! orthotropic and torque-limited ones) once more when the step was made cheaper: each
//! orthotropic projection's 1-D Newton iteration starts from the contact's previous
//! multiplier, takes one more Newton correction once at round-off, and computes two
//! reciprocals where it divided four times. The same statuses and generations, norms
//! within 6.1e-13 relative of the previous pins (the other 64 cases unchanged).
//! Only `run`
//! below follows the EP's API; the data file is what pins the behaviour.

use std::path::PathBuf;

use grasp_force::ep::{GenerationRecord, Next, Observer, Run};
use grasp_force::model::{LoadInput, ProblemInput};
use grasp_force::request::RequestInput;
use grasp_force::scenario::{self, ScenarioOptions};
use grasp_force::{Load, Request, Solution, SolveError, Status};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// A load change: applied before generation `after + 1`, or when the run first stops,
/// whichever comes first (as an online job takes a PUT); the run then goes on to its
/// next stop.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoadChange {
    after: u64,
    load: LoadInput,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Case {
    name: String,
    request: Value,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    load_change: Option<LoadChange>,
    /// FNV-1a 64 of the run's records and answer (hex).
    digest: String,
    /// Readable parts of the answer, so that a mismatch says more than "digest differs".
    status: Status,
    generations: u64,
    norm: f64,
    /// The certified optimum's norm and the answer's gap to it, when there is one.
    optimum: Option<(f64, f64)>,
}

/// Runs a case with the EP's API; the one place that follows that API. The run is
/// driven through `Run::drive`, the loop the product uses.
fn run(request: &Request, change: Option<&LoadChange>) -> (Vec<GenerationRecord>, Solution) {
    /// Keeps every record; offers the pending load before generation `after + 1`, or,
    /// when the run stops first, as soon as the run is driven again.
    struct Pinning {
        records: Vec<GenerationRecord>,
        pending: Option<(u64, Load)>,
        due: bool,
    }
    impl Observer for Pinning {
        fn before_step(&mut self, run: &Run) -> Next {
            match self.pending {
                Some((after, load)) if self.due || run.generation() >= after => {
                    self.pending = None;
                    Next::Load(load)
                }
                _ => Next::Continue,
            }
        }
        fn after_step(&mut self, _run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
            self.records.push(*record);
            Ok(())
        }
    }
    let mut run = Run::from_config(&request.problem, &request.solver).expect("valid EP request");
    let mut observer = Pinning {
        records: Vec::new(),
        pending: change.map(|change| {
            (
                change.after,
                Load::from_input(&change.load, "load").expect("valid load"),
            )
        }),
        due: false,
    };
    loop {
        let status = run.drive(&mut observer).expect("the EP runs");
        if observer.pending.is_some() {
            observer.due = true;
            continue;
        }
        let solution = run.answer(status).expect("the EP answers");
        return (observer.records, solution);
    }
}

fn digest(records: &[GenerationRecord], solution: &Solution) -> String {
    let mut text = String::new();
    for record in records {
        let mut value = serde_json::to_value(record).unwrap();
        value.as_object_mut().unwrap().remove("elapsed_ms");
        text.push_str(&value.to_string());
        text.push('\n');
    }
    // What the EP computed, not what the checks conclude about it: the residuals,
    // `feasible`, `detail` and the certified optimum are the library's verdict on these
    // forces, whose rules may change (issue 10) while the run stays the same.
    let value = serde_json::to_value(solution).unwrap();
    for field in [
        "status",
        "method",
        "objective",
        "encoding",
        "contacts",
        "norm",
        "normal_norm",
        "generations",
        "evaluations",
    ] {
        text.push_str(field);
        text.push_str(&value[field].to_string());
    }
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in text.bytes() {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{hash:016x}")
}

fn evaluate(case: &Case) -> Case {
    let input: RequestInput = serde_json::from_value(case.request.clone()).unwrap();
    let request = Request::from_input(&input, 256).expect("valid request");
    let (records, solution) = run(&request, case.load_change.as_ref());
    Case {
        digest: digest(&records, &solution),
        status: solution.status,
        generations: solution.generations.unwrap_or(0),
        norm: solution.norm,
        optimum: solution.optimum.map(|optimum| (optimum.norm, optimum.gap)),
        ..case.clone()
    }
}

fn data_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/pinned/ep_runs.json")
}

/// The cases, built once when the reference is written.
fn cases() -> Vec<Case> {
    let example = |name: &str| -> Value {
        let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
        serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
    };
    let generated = |seed: u64, contacts: usize, options: ScenarioOptions| -> Value {
        serde_json::to_value::<ProblemInput>(scenario::feasible(seed, contacts, options)).unwrap()
    };
    let limited = ScenarioOptions {
        orthotropic: 0.5,
        torque_limited: 1.0,
    };
    let mut problems: Vec<(String, Value)> = [
        "paper-ex1-iso",
        "paper-ex1-ortho",
        "paper-ex2-iso",
        "paper-ex2-ortho",
    ]
    .iter()
    .map(|name| (name.to_string(), example(name)))
    .collect();
    problems.push(("random-3".into(), generated(11, 3, Default::default())));
    problems.push(("random-5".into(), generated(12, 5, Default::default())));
    problems.push(("random-8".into(), generated(13, 8, Default::default())));
    problems.push(("random-6-limited".into(), generated(14, 6, limited)));
    let mut cases = Vec::new();
    let mut push = |name: String, request: Value, load_change: Option<LoadChange>| {
        cases.push(Case {
            name,
            request,
            load_change,
            digest: String::new(),
            status: Status::Cancelled,
            generations: 0,
            norm: 0.0,
            optimum: None,
        });
    };
    for (name, problem) in &problems {
        for encoding in ["normal", "null_space", "dual"] {
            push(
                format!("{name}/{encoding}/total"),
                json!({"problem": problem, "solver": {"method": "ep", "encoding": encoding,
                       "seed": 7, "max_generations": 300}}),
                None,
            );
        }
        for encoding in ["normal", "null_space"] {
            push(
                format!("{name}/{encoding}/normal"),
                json!({"problem": problem, "solver": {"method": "ep", "encoding": encoding,
                       "objective": "normal", "seed": 3, "max_generations": 300}}),
                None,
            );
        }
    }
    // Runs long enough to converge by the paper's criterion.
    for (name, problem) in problems.iter().take(5) {
        for encoding in ["normal", "null_space", "dual"] {
            push(
                format!("{name}/{encoding}/converge"),
                json!({"problem": problem, "solver": {"method": "ep", "encoding": encoding,
                       "seed": 21, "max_generations": 3000}}),
                None,
            );
        }
    }
    // Non-default settings: eq. 11 for null_space, a small population, custom weights.
    push(
        "paper-ex2-iso/null_space/fitness".into(),
        json!({"problem": problems[2].1, "solver": {"method": "ep", "encoding": "null_space",
               "step_size": "fitness", "seed": 5, "max_generations": 300}}),
        None,
    );
    push(
        "random-5/normal/settings".into(),
        json!({"problem": problems[5].1, "solver": {"method": "ep", "encoding": "normal",
               "population": 6, "max_population": 30, "mutation_scale": 0.2,
               "fitness_window": 3, "weights": {"k1": 2.0, "k2": 50.0, "k3": 80.0,
               "k4": 120.0, "k5": 60.0}, "seed": 9, "max_generations": 300}}),
        None,
    );
    // Load changes: mid-run, and after convergence (as an online job's PUT).
    let change = |problem: &Value, after: u64| -> LoadChange {
        let mut load: LoadInput = serde_json::from_value(problem["load"].clone()).unwrap();
        let force = load.force.clone();
        load.force = vec![
            0.8 * force[0] - 0.3 * force[1] + 0.5,
            0.3 * force[0] + 0.8 * force[1] - 0.4,
            1.2 * force[2] + 0.3,
        ];
        LoadChange { after, load }
    };
    for index in [2, 5, 7] {
        let (name, problem) = &problems[index];
        for encoding in ["normal", "null_space", "dual"] {
            for after in [40, 100_000] {
                push(
                    format!("{name}/{encoding}/load-after-{after}"),
                    json!({"problem": problem, "solver": {"method": "ep",
                           "encoding": encoding, "seed": 13, "max_generations": 400}}),
                    Some(change(problem, after)),
                );
            }
        }
    }
    cases
}

#[test]
fn seeded_ep_runs_are_pinned_bit_for_bit() {
    if std::env::var("PIN_EP_RUNS").as_deref() == Ok("write") {
        let pinned: Vec<Case> = cases().iter().map(evaluate).collect();
        std::fs::create_dir_all(data_path().parent().unwrap()).unwrap();
        let text = serde_json::to_string_pretty(&pinned).unwrap();
        std::fs::write(data_path(), text + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(data_path()).expect("the pinned runs ship with the tests");
    let pinned: Vec<Case> = serde_json::from_str(&text).unwrap();
    assert!(pinned.len() >= 60, "{} cases", pinned.len());
    let mut failures = Vec::new();
    for case in &pinned {
        let now = evaluate(case);
        let optimum_agrees = match (now.optimum, case.optimum) {
            (Some((norm, gap)), Some((pinned_norm, pinned_gap))) => {
                (norm - pinned_norm).abs() <= 1e-8 * pinned_norm.abs()
                    && (gap - pinned_gap).abs() <= 1e-8 * (1.0 + pinned_gap.abs())
            }
            (None, None) => true,
            _ => false,
        };
        if !optimum_agrees {
            failures.push(format!(
                "{}: optimum {:?} (pinned {:?})",
                case.name, now.optimum, case.optimum
            ));
        }
        if now.digest != case.digest {
            failures.push(format!(
                "{}: digest {} (pinned {}), status {:?} ({:?}), generations {} ({}), norm {:e} ({:e})",
                case.name,
                now.digest,
                case.digest,
                now.status,
                case.status,
                now.generations,
                case.generations,
                now.norm,
                case.norm
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} pinned runs changed:\n{}",
        failures.len(),
        pinned.len(),
        failures.join("\n")
    );
}
