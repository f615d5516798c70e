//! The report: the Markdown tables RELIABILITY.md quotes (requests by kind and outcome,
//! the server's own count, the comparison with the library, the figures), then the
//! verdict and the process's exit code.

use std::process::ExitCode;
use std::time::Duration;

use crate::memory::{Steady, mib};
use crate::plan::Plan;
use crate::replay::Replayed;
use crate::settle::{Exit, GAUGES, Idle};
use crate::tally::Tally;

/// Everything the report shows, gathered once the run is over.
pub struct Report<'a> {
    pub plan: &'a Plan,
    pub seed: u64,
    pub tally: &'a Tally,
    pub idle: &'a Idle,
    pub replayed: &'a Replayed,
    pub steady: &'a Steady,
    pub exit: &'a Exit,
    /// Until every client task ended.
    pub load_ended: Duration,
    /// Watchers open at once, client side.
    pub peak_watching: usize,
    /// The open-streams gauge's peak as sampled.
    pub peak_streams: f64,
    /// KiB, once the gauges had settled.
    pub settled_rss: u64,
    /// KiB, the server's `VmHWM`.
    pub peak_rss: u64,
}

impl Report<'_> {
    pub fn print(&self) {
        println!(
            "\n## Soak: {:?} of load, {} watchers, seed {}",
            self.plan.duration, self.plan.watchers, self.seed
        );
        self.print_requests();
        self.print_server_requests();
        self.print_comparisons();
        self.print_figures();
    }

    fn print_requests(&self) {
        println!("\n| request | outcome | count |\n|---|---|---:|");
        let counts = self.tally.counts.lock().unwrap().clone();
        let mut total = 0;
        for ((kind, outcome), count) in &counts {
            println!("| {kind} | {outcome} | {count} |");
            total += count;
        }
        println!("| all | | {total} |");
    }

    fn print_server_requests(&self) {
        println!("\n| server-side requests (route, method, status) | count |\n|---|---:|");
        for (series, count) in self
            .idle
            .metrics
            .iter()
            .filter(|(s, _)| s.starts_with("grasp_force_http_requests_total"))
        {
            println!(
                "| {} | {count} |",
                series.trim_start_matches("grasp_force_http_requests_total")
            );
        }
    }

    fn print_comparisons(&self) {
        println!("\n| compared with the library | outcome | count |\n|---|---|---:|");
        for ((what, outcome), count) in &self.replayed.comparisons {
            println!("| {what} | {outcome} | {count} |");
        }
    }

    fn print_figures(&self) {
        let metrics = &self.idle.metrics;
        println!("\n| figure | value |\n|---|---|");
        println!(
            "| load phase (until every client task ended) | {:.1} s |",
            self.load_ended.as_secs_f64()
        );
        println!(
            "| SSE watchers open at once, peak (client side) | {} |",
            self.peak_watching
        );
        println!(
            "| open streams, peak sampled (server gauge) | {} |",
            self.peak_streams
        );
        println!(
            "| RSS after warm-up (median of the first fifth) | {} |",
            mib(self.steady.warm_rss)
        );
        println!(
            "| RSS at the end of the load (median of the last fifth) | {} |",
            mib(self.steady.end_rss)
        );
        println!("| RSS once settled | {} |", mib(self.settled_rss));
        println!("| RSS peak (VmHWM) | {} |", mib(self.peak_rss));
        println!(
            "| RSS samples after warm-up | {} every {:?} |",
            self.steady.samples, self.plan.sample_every
        );
        for gauge in GAUGES {
            println!(
                "| {gauge} at the end (settled in {:.1} s) | {} |",
                self.idle.settled_in.as_secs_f64(),
                metrics.get(gauge).copied().unwrap_or(f64::NAN)
            );
        }
        for series in [
            "grasp_force_events_sent_total",
            "grasp_force_events_skipped_total",
            "grasp_force_jobs_created_total",
        ] {
            println!(
                "| {series} | {} |",
                metrics.get(series).copied().unwrap_or(f64::NAN)
            );
        }
        for (series, count) in metrics
            .iter()
            .filter(|(s, _)| s.starts_with("grasp_force_rejected_total"))
        {
            println!("| {series} | {count} |");
        }
        println!("| exit on SIGTERM | {:?} |", self.exit.status);
        println!(
            "| server WARN/ERROR log lines | {} |",
            self.exit.complaints.len()
        );
        println!(
            "| library replay | {} records in {:.1} s |",
            self.replayed.records,
            self.replayed.took.as_secs_f64()
        );
        for line in self.exit.complaints.iter().take(10) {
            println!("log: {line}");
        }
    }
}

/// The closing line: every invariant held, or the first 50 violations; the exit code.
pub fn verdict(tally: &Tally) -> ExitCode {
    let failures = tally.failures.lock().unwrap().clone();
    if failures.is_empty() {
        println!("\nsoak: every invariant held");
        ExitCode::SUCCESS
    } else {
        println!("\nsoak: {} invariant violations:", failures.len());
        for failure in failures.iter().take(50) {
            println!("- {failure}");
        }
        ExitCode::FAILURE
    }
}
