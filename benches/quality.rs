//! Each grasp-quality measure's cost per candidate on random 4-contact grasps, side by
//! side: `clarabel` solves every conic program on Clarabel, its solvers kept for the
//! whole batch (the measures as a batch worker ran them before the structured solver),
//! `cold` on the structured solver first and a new Clarabel solver for what it leaves
//! (`Family::cold`, as a one-off `exact::solve` does), `candidate`
//! keeps one `Family` per candidate (reuse within a measure: the 12 unit wrenches, the
//! bisection's steps, the load list), and `batch` keeps one `Family` for the whole batch
//! (reuse across candidates of one shape too, as a batch endpoint's worker does). All
//! run the same algorithm and certify the same way. After criterion's timings the bench
//! prints a table of medians with the speed-ups over `clarabel` and the conic programs
//! each measure solves (and how many of them went to Clarabel). Run:
//! `cargo bench --bench quality`.
//!
//! `cargo bench --bench quality -- closure-batch` measures the batch rates with and
//! without `force_closure` side by side (no criterion): 2,000 random 4-contact grasps
//! scored as a batch worker scores them, from their JSON text (`batch::score_text`).
//!
//! `cargo bench --bench quality -- epsilon [FILE]` measures the epsilon measures
//! instead (no criterion): their cost per candidate at 4, 8 and 16 contacts, and
//! writes the candidates with their brackets to FILE (JSON) for the peer computation,
//! `scripts/epsilon-peer.py`, to run on the same grasps.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};
use grasp_force::budget::Budget;
use grasp_force::method::{FrictionModel, Objective};
use grasp_force::model::{Load, LoadInput, MAX_CONTACTS, Problem};
use grasp_force::quality::{self, Family};
use grasp_force::scenario::{self, ScenarioOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEED: u64 = 2026;
const CANDIDATES: usize = 16;
const CONTACTS: usize = 4;
/// Loads per candidate for `worst_case`.
const LOADS: usize = 8;

struct Candidate {
    problem: Problem,
    loads: Vec<Load>,
}

/// Random 4-contact grasps (30% orthotropic, 30% torque-limited fingers), each with a
/// list of loads around its own: scaled by 0.5-1.5 and tilted by up to 30%.
fn candidates() -> Vec<Candidate> {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    (0..CANDIDATES as u64)
        .map(|index| {
            let input = scenario::feasible(SEED + index, CONTACTS, ScenarioOptions::MIXED);
            let problem = Problem::from_input(&input, MAX_CONTACTS).expect("valid");
            let base = *problem.load();
            let loads = (0..LOADS)
                .map(|_| {
                    let scale = rng.random_range(0.5..1.5);
                    let tilt = nalgebra::Vector3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                    ) * base.force().norm();
                    let input = LoadInput {
                        force: (base.force() * scale + tilt).iter().copied().collect(),
                        torque: Some((base.torque() * scale).iter().copied().collect()),
                        point: Some(base.point().iter().copied().collect()),
                    };
                    Load::from_input(&input, "load").expect("valid")
                })
                .collect();
            Candidate { problem, loads }
        })
        .collect()
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Measure {
    Plain,
    ForceClosure,
    LoadMargin,
    FrictionMargin,
    WorstCase,
}

const MEASURES: [Measure; 5] = [
    Measure::Plain,
    Measure::ForceClosure,
    Measure::LoadMargin,
    Measure::FrictionMargin,
    Measure::WorstCase,
];

impl Measure {
    fn name(self) -> &'static str {
        match self {
            Measure::Plain => "exact_solve",
            Measure::ForceClosure => "force_closure",
            Measure::LoadMargin => "load_margin",
            Measure::FrictionMargin => "friction_margin",
            Measure::WorstCase => "worst_case_8_loads",
        }
    }

    /// Runs the measure on one candidate; returns the conic programs the family ran and
    /// their interior-point iterations (a cold retry's not counted).
    fn run(self, family: &mut Family, candidate: &Candidate) -> Work {
        let before = family.counts();
        let budget = Budget::UNLIMITED;
        let cone = FrictionModel::Cone;
        let problem = &candidate.problem;
        match self {
            Measure::Plain => {
                black_box(family.solve_within(problem, Objective::Total, cone, &budget)).map(|_| ())
            }
            Measure::ForceClosure => {
                black_box(quality::force_closure(family, problem, cone, &budget)).map(|_| ())
            }
            Measure::LoadMargin => {
                black_box(quality::load_margin(family, problem, cone, &budget)).map(|_| ())
            }
            Measure::FrictionMargin => {
                black_box(quality::friction_margin(family, problem, cone, &budget)).map(|_| ())
            }
            Measure::WorstCase => black_box(quality::worst_case(
                family,
                problem,
                &candidate.loads,
                Objective::Total,
                cone,
                &budget,
            ))
            .map(|_| ()),
        }
        .expect("the measure runs");
        let after = family.counts();
        let clarabel = |counts: &grasp_force::exact::FamilyCounts| counts.built + counts.reused;
        Work {
            programs: (after.structured + clarabel(&after))
                - (before.structured + clarabel(&before)),
            on_clarabel: clarabel(&after) - clarabel(&before),
            iterations: after.iterations - before.iterations,
            cold_retries: after.cold_retries - before.cold_retries,
        }
    }
}

/// What a pass cost in solver work.
#[derive(Clone, Copy, Default)]
struct Work {
    programs: u64,
    /// Of the programs, those Clarabel solved.
    on_clarabel: u64,
    iterations: u64,
    cold_retries: u64,
}

impl std::ops::AddAssign for Work {
    fn add_assign(&mut self, other: Work) {
        self.programs += other.programs;
        self.on_clarabel += other.on_clarabel;
        self.iterations += other.iterations;
        self.cold_retries += other.cold_retries;
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Reuse {
    Clarabel,
    Cold,
    Candidate,
    Batch,
}

const REUSES: [Reuse; 4] = [Reuse::Clarabel, Reuse::Cold, Reuse::Candidate, Reuse::Batch];

impl Reuse {
    fn name(self) -> &'static str {
        match self {
            Reuse::Clarabel => "clarabel",
            Reuse::Cold => "cold",
            Reuse::Candidate => "candidate",
            Reuse::Batch => "batch",
        }
    }

    fn family(self) -> Family {
        match self {
            Reuse::Clarabel => Family::clarabel(),
            Reuse::Cold => Family::cold(),
            Reuse::Candidate | Reuse::Batch => Family::new(),
        }
    }
}

/// One pass over every candidate; returns the solver work.
fn batch(
    measure: Measure,
    reuse: Reuse,
    batch_family: &mut Family,
    candidates: &[Candidate],
) -> Work {
    let mut work = Work::default();
    for candidate in candidates {
        work += match reuse {
            // Clarabel alone as a batch worker ran it: one family for the whole batch.
            Reuse::Clarabel | Reuse::Batch => measure.run(batch_family, candidate),
            Reuse::Cold | Reuse::Candidate => measure.run(&mut reuse.family(), candidate),
        };
    }
    work
}

fn quality_measures(criterion: &mut Criterion) {
    let candidates = candidates();
    let mut group = criterion.benchmark_group("quality");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(CANDIDATES as u64));
    for measure in MEASURES {
        for reuse in REUSES {
            let mut family = reuse.family();
            group.bench_with_input(
                BenchmarkId::new(measure.name(), reuse.name()),
                &candidates,
                |b, candidates| b.iter(|| batch(measure, reuse, &mut family, candidates)),
            );
        }
    }
    group.finish();
    // `cargo test --all-targets` runs benches once as tests: skip the long table then.
    if std::env::args().any(|arg| arg == "--bench") {
        print_table(&candidates);
    }
}

/// The median over `ROUNDS` passes of each measure's time per candidate for each way of
/// solving, side by side, with the speed-ups over Clarabel alone, and per candidate the
/// conic programs (of them on Clarabel), interior-point iterations and cold retries.
fn print_table(candidates: &[Candidate]) {
    const ROUNDS: usize = 15;
    let per = |value: u64| value as f64 / candidates.len() as f64;
    println!(
        "\nmeasure | clarabel (us/candidate) | cold | candidate family | batch family | \
         speed-up cold / candidate / batch | programs (on Clarabel) clarabel / cold / candidate / batch | \
         iterations clarabel / cold / candidate / batch | cold retries candidate/batch"
    );
    for measure in MEASURES {
        let mut medians = Vec::new();
        let mut work = Vec::new();
        for reuse in REUSES {
            let mut family = reuse.family();
            // One pass to warm the batch family's solvers, as a long batch would be.
            batch(measure, reuse, &mut family, candidates);
            let mut last = Work::default();
            let mut times: Vec<f64> = (0..ROUNDS)
                .map(|_| {
                    let started = Instant::now();
                    last = batch(measure, reuse, &mut family, candidates);
                    started.elapsed().as_secs_f64() * 1e6 / candidates.len() as f64
                })
                .collect();
            times.sort_by(f64::total_cmp);
            medians.push(times[ROUNDS / 2]);
            work.push(last);
        }
        let programs: Vec<String> = work
            .iter()
            .map(|work| format!("{:.1} ({:.1})", per(work.programs), per(work.on_clarabel)))
            .collect();
        let iterations: Vec<String> = work
            .iter()
            .map(|work| format!("{:.0}", per(work.iterations)))
            .collect();
        println!(
            "{} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2}x / {:.2}x / {:.2}x | {} | {} | {:.2} / {:.2}",
            measure.name(),
            medians[0],
            medians[1],
            medians[2],
            medians[3],
            medians[0] / medians[1],
            medians[0] / medians[2],
            medians[0] / medians[3],
            programs.join(" / "),
            iterations.join(" / "),
            per(work[2].cold_retries),
            per(work[3].cold_retries),
        );
    }
}

/// The epsilon measures' costs (module docs): per contact count, 16 grasps
/// (`scenario::feasible`, seeds 2026.., 30 % orthotropic), each measure's median time
/// per candidate over `ROUNDS` passes, its mean bracket width and inner polytope; the
/// candidates and brackets to `peer_file`.
fn epsilon_table(peer_file: Option<&str>) {
    use grasp_force::quality::{EPSILON_TOLERANCE, ForceBound};
    const ROUNDS: usize = 7;
    let mut peer = Vec::new();
    println!(
        "contacts | measure | per candidate (median of 7 passes) | mean width | mean points | mean facets | bracketed"
    );
    for contacts in [4usize, 8, 16] {
        let inputs: Vec<_> = (0..CANDIDATES as u64)
            .map(|index| scenario::feasible(SEED + index, contacts, ScenarioOptions::MIXED))
            .collect();
        let problems: Vec<Problem> = inputs
            .iter()
            .map(|input| Problem::from_input(input, MAX_CONTACTS).expect("valid"))
            .collect();
        let mut answers = vec![Vec::new(); problems.len()];
        for (name, bound) in [
            ("epsilon_l1", ForceBound::Total),
            ("epsilon_linf", ForceBound::EachContact),
        ] {
            let mut times = Vec::new();
            let mut last = Vec::new();
            for _ in 0..ROUNDS {
                let started = Instant::now();
                last = problems
                    .iter()
                    .map(|problem| {
                        quality::epsilon(
                            &mut Family::new(),
                            black_box(problem),
                            bound,
                            EPSILON_TOLERANCE,
                            &Budget::UNLIMITED,
                        )
                        .expect("answers")
                    })
                    .collect();
                times.push(started.elapsed().as_secs_f64() * 1e6 / problems.len() as f64);
            }
            times.sort_by(f64::total_cmp);
            let count = last.len() as f64;
            let mean = |value: &dyn Fn(&quality::Epsilon) -> f64| {
                last.iter().map(value).sum::<f64>() / count
            };
            println!(
                "{contacts} | {name} | {:.0} us | {:.1e} | {:.0} | {:.0} | {}/{}",
                times[ROUNDS / 2],
                mean(&|answer| answer.width),
                mean(&|answer| answer.points as f64),
                mean(&|answer| answer.facets as f64),
                last.iter()
                    .filter(|answer| answer.status == quality::EpsilonStatus::Bracketed)
                    .count(),
                last.len()
            );
            for (kept, answer) in answers.iter_mut().zip(last) {
                kept.push((name, answer));
            }
        }
        for (input, brackets) in inputs.iter().zip(answers) {
            let mut entry = serde_json::json!({"contacts": contacts, "problem": input});
            for (name, answer) in brackets {
                entry[name] = serde_json::json!({
                    "status": answer.status, "lower": answer.lower, "upper": answer.upper
                });
            }
            peer.push(entry);
        }
    }
    if let Some(path) = peer_file {
        std::fs::write(path, serde_json::to_vec(&peer).expect("JSON")).expect("written");
        println!("candidates and brackets written to {path}");
    }
}

/// The batch rates of `force_closure` beside the plain exact batch's, in one run (module
/// docs): 2,000 random 4-contact grasps (`scenario::feasible`, seeds 1000-2999, the
/// batch bench's, isotropic friction 0.1-1.0), each scored from its JSON text as a batch
/// worker scores it, on one `Family` for the batch; the rate of the plain batch, of the
/// batch with `force_closure` on its default path (the Newton steps on one dual) and of
/// the plain batch followed by `force_closure_by_exact_solves` (the 12 exact solves, the
/// path before). Passes alternate; the best of `ROUNDS` each.
fn closure_batch_table() {
    use grasp_force::batch::{self, BatchSettings};
    use grasp_force::intake::SolverIntake;
    use grasp_force::quality::Measure as Asked;
    use grasp_force::request::{SolverConfig, SolverInput};
    const COUNT: usize = 2_000;
    const ROUNDS: usize = 5;
    let inputs: Vec<_> = (0..COUNT as u64)
        .map(|index| scenario::feasible(1_000 + index, CONTACTS, ScenarioOptions::default()))
        .collect();
    let texts: Vec<Vec<u8>> = inputs
        .iter()
        .map(|input| serde_json::to_vec(input).expect("JSON"))
        .collect();
    let problems: Vec<Problem> = inputs
        .iter()
        .map(|input| Problem::from_input(input, MAX_CONTACTS).expect("valid"))
        .collect();
    let solver = SolverConfig::from_input(
        &serde_json::from_value::<SolverInput>(serde_json::json!({"method": "exact"}))
            .expect("a solver"),
        "solver",
    )
    .expect("a solver");
    let settings = |measures: Vec<Asked>| {
        BatchSettings::new(
            SolverIntake::unlimited(solver.clone()),
            measures,
            None,
            None,
            false,
        )
        .expect("settings")
    };
    let plain = settings(Vec::new());
    let closure = settings(vec![Asked::ForceClosure]);
    let budget = Budget::UNLIMITED;
    let mut family = Family::new();
    let mut holds = 0;
    for problem in &problems {
        let answer = quality::force_closure(&mut family, problem, FrictionModel::Cone, &budget)
            .expect("answers");
        holds += usize::from(answer.holds == Some(true));
    }
    // Seconds per candidate of one pass of `way` (0 plain, 1 force_closure, 2 the plain
    // batch and the 12 exact solves).
    let pass = |way: usize, family: &mut Family| -> f64 {
        let started = Instant::now();
        let mut bytes = 0usize;
        for (index, text) in texts.iter().enumerate() {
            let settings = if way == 1 { &closure } else { &plain };
            let result = batch::score_text(text, index, settings, family, &budget);
            bytes += serde_json::to_vec(&result).expect("a line").len();
            if way == 2 {
                let answer = quality::force_closure_by_exact_solves(
                    family,
                    &problems[index],
                    FrictionModel::Cone,
                    &budget,
                )
                .expect("answers");
                bytes += serde_json::to_vec(&answer).expect("a line").len();
            }
        }
        black_box(bytes);
        started.elapsed().as_secs_f64() / COUNT as f64
    };
    let mut best = [f64::INFINITY; 3];
    for _ in 0..ROUNDS {
        for (way, kept) in best.iter_mut().enumerate() {
            *kept = kept.min(pass(way, &mut family));
        }
    }
    println!(
        "{COUNT} candidates ({holds} force closure), one thread, best of {ROUNDS} alternated passes"
    );
    println!("batch | candidates/s | us/candidate | rate / plain");
    for (name, seconds) in [
        ("plain exact", best[0]),
        ("force_closure (one dual)", best[1]),
        ("force_closure (12 exact solves, before)", best[2]),
    ] {
        println!(
            "{name} | {:.0} | {:.1} | {:.3}",
            1.0 / seconds,
            seconds * 1e6,
            best[0] / seconds
        );
    }
}

criterion_group!(benches, quality_measures);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|arg| arg == "closure-batch") {
        closure_batch_table();
        return;
    }
    if let Some(at) = args.iter().position(|arg| arg == "epsilon") {
        epsilon_table(args.get(at + 1).map(String::as_str));
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
