//! What one run does: the command line, and the plan it makes of it (the full soak under
//! `cargo bench` or with a duration, the quick one otherwise).

use std::time::Duration;

use clap::Parser;

#[derive(Parser, Debug)]
#[command(ignore_errors = true)]
pub struct Args {
    /// How long the load runs, in seconds [default: 300 under `cargo bench`, 3 otherwise].
    #[arg(long, env = "SOAK_DURATION_SECS")]
    pub duration_secs: Option<u64>,
    /// SSE watchers held open at once [default: 1000, 50 in the quick run].
    #[arg(long, env = "SOAK_WATCHERS")]
    pub watchers: Option<usize>,
    /// Memory before this is warm-up [default: 60 s, a third of the quick run].
    #[arg(long)]
    pub warmup_secs: Option<u64>,
    /// Seeds the client's choices and the EP seeds it sends.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Passed by `cargo bench`.
    #[arg(long, hide = true)]
    pub bench: bool,
}

/// What one run does: the full soak or the quick one.
#[derive(Debug, Clone)]
pub struct Plan {
    pub duration: Duration,
    pub warmup: Duration,
    pub watchers: usize,
    /// Long-lived online jobs the watchers watch.
    pub hosts: usize,
    /// Tasks issuing the mix of other requests.
    pub mixers: usize,
    pub host_life: (u64, u64),
    /// Between two load updates of a host job, in ms.
    pub host_put: (u64, u64),
    /// How long a watcher stays on one stream before it hangs up, in ms.
    pub hold: (u64, u64),
    pub sample_every: Duration,
    pub online_idle_secs: u64,
    /// How long one job may take to end once asked to (a hang beyond).
    pub patience: Duration,
}

impl Plan {
    pub fn from(args: &Args) -> Plan {
        let full = args.bench || args.duration_secs.is_some();
        let duration =
            Duration::from_secs(args.duration_secs.unwrap_or(if full { 300 } else { 3 }));
        let watchers = args.watchers.unwrap_or(if full { 1000 } else { 50 });
        let warmup = args
            .warmup_secs
            .map_or(
                if full {
                    Duration::from_secs(60)
                } else {
                    duration / 3
                },
                Duration::from_secs,
            )
            .min(duration / 2);
        let secs = duration.as_millis() as u64;
        Plan {
            duration,
            warmup,
            watchers,
            hosts: (watchers / 50).clamp(2, 40),
            mixers: if full { 6 } else { 3 },
            // Hosts live a fraction of the run, so several generations of them come and go.
            host_life: if full {
                (10_000, 40_000)
            } else {
                (secs / 3, secs / 2)
            },
            host_put: if full { (300, 1500) } else { (100, 400) },
            hold: if full { (3_000, 30_000) } else { (300, secs) },
            sample_every: if full {
                Duration::from_secs(2)
            } else {
                Duration::from_millis(100)
            },
            online_idle_secs: if full { 2 } else { 1 },
            patience: Duration::from_secs(if full { 120 } else { 30 }),
        }
    }
}
