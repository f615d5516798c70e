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

criterion_group!(benches, quality_measures);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(at) = args.iter().position(|arg| arg == "epsilon") {
        epsilon_table(args.get(at + 1).map(String::as_str));
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
