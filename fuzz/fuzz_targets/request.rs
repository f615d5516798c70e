//! Fuzzes the request body: parse, validate, solve with a tiny budget.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    grasp_force::fuzzing::exercise(data);
});
