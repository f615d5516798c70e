//! What a job restored from the store (`super::restore`) must redo before it is live
//! again: the loads it took, each at the generation it took it, the cancel it was
//! given, and the generation it had parked at. The job's own EP, seeded as before,
//! evolves through them (`Job::next_step`, `Job::park`); the generations between are the
//! run's own, so its records, history and events come out as they did.
//!
//! A replay that does not meet its script (the run converges or stops before the
//! generation a load took effect at: a solver whose arithmetic changed since the log was
//! written) fails its job with the reason ([`Script::diverged`]), rather than going on
//! with a run that is not the one its clients saw.

use std::collections::VecDeque;

use crate::model::Load;
use crate::solution::Solution;

use super::history::Answer;

/// A load to take again at a known generation.
#[derive(Debug)]
pub struct ScriptedLoad {
    pub version: u64,
    /// The generation it took effect after.
    pub generation: u64,
    pub load: Load,
    pub optimum: Option<Answer>,
    /// The EP's reference for it, when the job's PUT handed one in (cone friction).
    pub reference: Option<Solution>,
}

/// A restored job's script; empty (and done) for a job created here.
#[derive(Debug, Default)]
pub struct Script {
    pub loads: VecDeque<ScriptedLoad>,
    /// The generation a DELETE found the job at, when one was logged without the end.
    pub cancel_at: Option<u64>,
    /// The generation the job last parked at.
    pub park_at: Option<u64>,
    /// Why the replay failed, once it has.
    pub diverged: Option<String>,
}

/// What the script says before a generation.
#[derive(Debug)]
pub enum Cue {
    /// Nothing scripted here: the live path decides.
    Live,
    /// Not yet at the next scripted point: evolve on.
    Continue,
    Load(Box<ScriptedLoad>),
    Cancel,
    /// The run passed a scripted point without meeting it.
    Diverged,
}

impl Script {
    /// The generation the replay must reach to stand where the job stood.
    pub fn target(&self) -> u64 {
        let last_load = self.loads.back().map_or(0, |load| load.generation);
        last_load
            .max(self.park_at.unwrap_or(0))
            .max(self.cancel_at.unwrap_or(0))
    }

    /// Whether nothing is left to replay but evolving to `target`.
    pub fn is_spent(&self) -> bool {
        self.loads.is_empty() && self.cancel_at.is_none()
    }

    /// The cue before the generation after `generation`.
    pub fn cue(&mut self, generation: u64) -> Cue {
        if self.diverged.is_some() {
            return Cue::Diverged;
        }
        match self.loads.front() {
            Some(next) if next.generation == generation => {
                return self
                    .loads
                    .pop_front()
                    .map_or(Cue::Live, |load| Cue::Load(Box::new(load)));
            }
            Some(next) if next.generation < generation => {
                self.diverge(format!(
                    "the replay passed generation {} where load version {} took effect \
                     (it is at generation {generation})",
                    next.generation, next.version
                ));
                return Cue::Diverged;
            }
            Some(_) => return Cue::Continue,
            None => {}
        }
        match self.cancel_at {
            Some(at) if at <= generation => {
                self.cancel_at = None;
                Cue::Cancel
            }
            Some(_) => Cue::Continue,
            None => Cue::Live,
        }
    }

    /// At convergence on generation `generation`: whether a scripted load is due here
    /// (evolve on to take it); a load due later means the run converged earlier than it
    /// did, and the replay has diverged.
    pub fn load_due_at_convergence(&mut self, generation: u64) -> bool {
        match self.loads.front() {
            Some(next) if next.generation == generation => true,
            Some(next) => {
                let reason = format!(
                    "the replay converged at generation {generation}, and load version {} \
                     took effect at generation {}",
                    next.version, next.generation
                );
                self.diverge(reason);
                false
            }
            None => false,
        }
    }

    pub fn diverge(&mut self, reason: String) {
        self.diverged.get_or_insert(format!(
            "{reason}: this server's solver does not reproduce the stored run"
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(version: u64, generation: u64) -> ScriptedLoad {
        let input =
            serde_json::from_value(serde_json::json!({"force": [0.0, 0.0, -1.0]})).expect("a load");
        ScriptedLoad {
            version,
            generation,
            load: Load::from_input(&input, "").expect("valid"),
            optimum: None,
            reference: None,
        }
    }

    #[test]
    fn loads_come_at_their_generations_then_the_cancel_and_a_missed_one_diverges() {
        let mut script = Script {
            loads: VecDeque::from([load(1, 5), load(2, 9)]),
            cancel_at: Some(12),
            ..Script::default()
        };
        assert_eq!(script.target(), 12);
        assert!(matches!(script.cue(4), Cue::Continue));
        assert!(matches!(
            script.cue(5),
            Cue::Load(load) if load.version == 1
        ));
        assert!(matches!(
            script.cue(9),
            Cue::Load(load) if load.version == 2
        ));
        assert!(matches!(script.cue(11), Cue::Continue));
        assert!(matches!(script.cue(12), Cue::Cancel));
        assert!(script.is_spent());
        assert!(matches!(script.cue(13), Cue::Live));

        let mut missed = Script {
            loads: VecDeque::from([load(1, 5)]),
            ..Script::default()
        };
        assert!(matches!(missed.cue(6), Cue::Diverged));
        assert!(missed.diverged.as_deref().unwrap().contains("generation 5"));
        let mut early = Script {
            loads: VecDeque::from([load(1, 5)]),
            ..Script::default()
        };
        assert!(!early.load_due_at_convergence(3));
        assert!(early.diverged.is_some());
    }
}
