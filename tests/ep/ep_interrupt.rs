//! Interrupts inside a generation (issue 10): the solver polls the observer's
//! `cancelled` and the time limit between evaluations, an interrupted generation is
//! abandoned and the run still answers, and a run that is not interrupted is unchanged
//! (its records equal those of a run with an observer that never cancels). No timing
//! bounds here: the release-binary test (`tests/serial/release_limits.rs`) measures them.

use std::cell::Cell;

use grasp_force::ep::{GenerationRecord, Observer, Run};
use grasp_force::request::{Encoding, Method, SolverConfig, SolverInput};
use grasp_force::scenario;
use grasp_force::{Problem, Status};

fn config(encoding: Encoding, population: Option<usize>) -> SolverConfig {
    let input = SolverInput {
        method: Some(Method::Ep),
        encoding: Some(encoding),
        seed: Some(3),
        max_generations: Some(60),
        population,
        ..Default::default()
    };
    SolverConfig::from_input(&input, "solver").expect("valid settings")
}

fn problem() -> Problem {
    scenario::paper_example("paper-ex1-iso").expect("a shipped example")
}

/// Cancels once it has been polled `after` times, counting generations it saw.
struct CancelAfter {
    polls: Cell<u64>,
    after: u64,
    records: Vec<GenerationRecord>,
}

impl Observer for CancelAfter {
    fn cancelled(&self) -> bool {
        self.polls.set(self.polls.get() + 1);
        self.polls.get() > self.after
    }

    fn after_step(
        &mut self,
        _run: &Run,
        record: &GenerationRecord,
    ) -> Result<(), grasp_force::SolveError> {
        self.records.push(*record);
        Ok(())
    }
}

#[test]
fn a_cancel_inside_a_generation_stops_it_and_the_run_still_answers() {
    for encoding in [Encoding::Normal, Encoding::NullSpace, Encoding::Dual] {
        let config = config(encoding, Some(40));
        // Polled before each of the 40 offspring of a generation (and each of the
        // initial strings but the first): cancel in the middle of the third generation.
        let after = 39 + 2 * 40 + 20;
        let mut observer = CancelAfter {
            polls: Cell::new(0),
            after,
            records: Vec::new(),
        };
        let problem = problem();
        let mut run = Run::from_config_observed(&problem, &config, &observer).unwrap();
        let status = run.drive(&mut observer).unwrap();
        assert_eq!(status, Status::Cancelled, "{encoding:?}");
        // Two whole generations were shown; the third was abandoned inside.
        assert!(
            observer.records.len() <= 2,
            "{encoding:?}: {} records",
            observer.records.len()
        );
        assert!(
            observer.polls.get() <= after + 2,
            "{encoding:?}: polled {} times",
            observer.polls.get()
        );
        let solution = run.answer(status).expect("an interrupted run answers");
        assert_eq!(solution.status, Status::Cancelled);
        assert!(solution.norm.is_finite(), "{encoding:?}");
    }
}

#[test]
fn a_run_that_is_not_interrupted_is_unchanged_by_the_polls() {
    for encoding in [Encoding::Normal, Encoding::NullSpace, Encoding::Dual] {
        let config = config(encoding, None);
        let problem = problem();
        let mut plain = Vec::new();
        let mut run = Run::from_config(&problem, &config).unwrap();
        let mut record = |record: &GenerationRecord| plain.push(*record);
        run.drive(&mut record).unwrap();
        let mut observer = CancelAfter {
            polls: Cell::new(0),
            after: u64::MAX,
            records: Vec::new(),
        };
        let mut watched = Run::from_config_observed(&problem, &config, &observer).unwrap();
        watched.drive(&mut observer).unwrap();
        assert!(observer.polls.get() > 0, "{encoding:?}: never polled");
        let strip = |records: &[GenerationRecord]| -> Vec<(u64, u64, u64, u64)> {
            records
                .iter()
                .map(|r| {
                    (
                        r.generation,
                        r.evaluations,
                        r.best_energy.to_bits(),
                        r.best_norm.to_bits(),
                    )
                })
                .collect()
        };
        assert_eq!(strip(&plain), strip(&observer.records), "{encoding:?}");
    }
}

#[test]
fn a_deadline_already_passed_stops_the_first_generation() {
    let input = SolverInput {
        method: Some(Method::Ep),
        encoding: Some(Encoding::Dual),
        time_limit_ms: Some(1),
        ..Default::default()
    };
    let config = SolverConfig::from_input(&input, "solver").unwrap();
    let problem = problem();
    let mut run = Run::from_config(&problem, &config).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(5));
    let status = run.drive(&mut ()).unwrap();
    assert_eq!(status, Status::TimeLimit);
    assert!(run.answer(status).is_ok());
}
