//! The server's limits, passed to the child as flags and used again by the library
//! replay, so that both sides cap a request's EP settings the same way
//! (`Limits::cap_solver`).

use std::time::Duration;

use grasp_force::server::Limits;

use crate::plan::Plan;
use crate::support::ServerFlags;

const MAX_GENERATIONS: u64 = 20_000;
const SOLVE_TIME_LIMIT_MS: u64 = 10_000;
const JOB_TIME_LIMIT_MS: u64 = 600_000;
const WORKERS: usize = 2;
const QUEUE: usize = 16;

/// The limits the server runs under, as the library replay applies them.
pub fn limits() -> Limits {
    Limits {
        max_generations: MAX_GENERATIONS,
        solve_time_limit: Duration::from_millis(SOLVE_TIME_LIMIT_MS),
        job_time_limit: Duration::from_millis(JOB_TIME_LIMIT_MS),
        ..Limits::default()
    }
}

pub fn server_flags(plan: &Plan) -> ServerFlags {
    ServerFlags::default()
        .set("--workers", WORKERS)
        .set("--queue", QUEUE)
        .set("--max-generations", MAX_GENERATIONS)
        .set("--solve-time-limit-ms", SOLVE_TIME_LIMIT_MS)
        .set("--job-time-limit-ms", JOB_TIME_LIMIT_MS)
        // Room for every watcher plus the recorders and the streams reset on purpose;
        // the per-job limit is generous because watchers crowd the hosts that exist.
        .set("--max-streams", plan.watchers + 256)
        .set("--streams-per-job", plan.watchers / plan.hosts * 3 + 32)
        // A recorder must see every `load` event to replay a job; a deeper buffer lets
        // it fall behind for longer on a starved machine before it would skip one.
        .set("--stream-buffer", 4096)
        .set("--online-idle-secs", plan.online_idle_secs)
        // Few retained jobs (each keeps its event buffer), so that the retention queue
        // is full (memory at its steady state) well inside the warm-up.
        .set("--jobs-retained", 100)
        .set("--retention-secs", 60)
        .set("--keep-alive-secs", 2)
        .set("--shutdown-grace-secs", 10)
}
