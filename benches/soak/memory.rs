//! The server's resident memory and open-streams gauge, sampled through the load, and
//! the check that memory stays flat after warm-up.

use std::sync::Arc;
use std::time::Duration;

use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::plan::Plan;
use crate::run::Soak;
use crate::support;
use crate::tally::Tally;

/// What the sampler saw: `VmRSS` in KiB at each moment since the start, and the peak of
/// the open-streams gauge.
pub struct Samples {
    pub rss: Vec<(Duration, u64)>,
    pub peak_streams: f64,
}

/// Samples the server's memory and gauges every `plan.sample_every` until the run ends.
pub fn spawn_sampler(soak: Arc<Soak>, pid: u32, started: Instant) -> JoinHandle<Samples> {
    tokio::spawn(async move {
        let mut samples = Vec::new();
        let mut peak_streams = 0.0f64;
        while !soak.over() {
            if let Some(rss) = support::proc_status_kib(pid, "VmRSS") {
                samples.push((started.elapsed(), rss));
            }
            let metrics = support::scrape(&soak.api, &soak.url).await;
            peak_streams = peak_streams.max(
                metrics
                    .get("grasp_force_open_streams")
                    .copied()
                    .unwrap_or(0.0),
            );
            tokio::time::sleep(soak.plan.sample_every).await;
        }
        Samples {
            rss: samples,
            peak_streams,
        }
    })
}

/// Memory after warm-up, in KiB, as the report shows it.
pub struct Steady {
    /// The median of the first fifth of the samples after warm-up.
    pub warm_rss: u64,
    /// The median of the last fifth.
    pub end_rss: u64,
    /// How many samples fell after warm-up.
    pub samples: usize,
}

/// Memory: the median of the first fifth after warm-up against that of the last fifth;
/// growth beyond 10% (or 16 MiB) is a failure.
pub fn check_steady(samples: &[(Duration, u64)], plan: &Plan, tally: &Tally) -> Steady {
    let steady: Vec<u64> = samples
        .iter()
        .filter(|(at, _)| *at >= plan.warmup && *at <= plan.duration)
        .map(|(_, rss)| *rss)
        .collect();
    let window = (steady.len() / 5).max(1);
    let (warm_rss, end_rss) = if steady.is_empty() {
        tally.fail("no memory samples after warm-up");
        (0, 0)
    } else {
        (
            median(&mut steady[..window].to_vec()),
            median(&mut steady[steady.len() - window..].to_vec()),
        )
    };
    let allowed = (warm_rss / 10).max(16 * 1024);
    if end_rss > warm_rss + allowed {
        tally.fail(format!(
            "resident memory grew after warm-up: {} -> {} (allowed +{})",
            mib(warm_rss),
            mib(end_rss),
            mib(allowed)
        ));
    }
    Steady {
        warm_rss,
        end_rss,
        samples: steady.len(),
    }
}

pub fn mib(kib: u64) -> String {
    format!("{:.1} MiB", kib as f64 / 1024.0)
}

fn median(values: &mut [u64]) -> u64 {
    values.sort_unstable();
    values[values.len() / 2]
}
