//! Replays the fuzz corpus and every input the fuzzer ever crashed on
//! (`fuzz/corpus/request`, `fuzz/regressions`) through the fuzz target's body.

use std::path::Path;

fn replay(directory: &str) -> usize {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(directory);
    let mut count = 0;
    for entry in std::fs::read_dir(&path).expect("the directory exists") {
        let file = entry.expect("readable").path();
        let bytes = std::fs::read(&file).expect("readable");
        grasp_force::fuzzing::exercise(&bytes);
        count += 1;
    }
    count
}

#[test]
fn the_fuzz_corpus_replays_without_panics() {
    assert!(
        replay("fuzz/corpus/request") >= 6,
        "the seed corpus is there"
    );
}

#[test]
fn past_fuzz_crashes_stay_fixed() {
    replay("fuzz/regressions");
}
