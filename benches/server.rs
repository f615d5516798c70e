//! The in-process cost of what `POST /v1/solve` does for an exact request: parse and
//! validate the body, solve, serialise the Solution. `scripts/bench-server.sh` sets the
//! HTTP throughput beside it, so the service's overhead shows as a ratio.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use grasp_force::parse;

fn request_body() -> Vec<u8> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper-ex1-iso.json");
    let problem: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the example")).expect("JSON");
    serde_json::to_vec(&serde_json::json!({"problem": problem, "solver": {"method": "exact"}}))
        .expect("a body")
}

fn in_process(c: &mut Criterion) {
    let body = request_body();
    c.bench_function("server/in_process_exact_ex1_iso", |b| {
        b.iter(|| {
            let request = parse::request(black_box(&body), 256).expect("a valid request");
            let solution = grasp_force::solve(&request).expect("a solution");
            serde_json::to_vec(&solution).expect("serialised")
        })
    });
}

criterion_group!(benches, in_process);
criterion_main!(benches);
