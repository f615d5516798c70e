//! Clarabel after the structured solver: when a structured answer is not as good as
//! Clarabel's, why, what the answer then says, and how often it happened.

use super::certificate::{Certificate, MAX_KKT_VIOLATION, kkt_violation};
use super::structured::{self, StructuredCounts};
use crate::solution::{Solution, Status};

/// How many whole solves the structured solver's answer was not certified for, so that
/// Clarabel answered instead (since the process started, every thread).
static FALLBACKS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// What the structured solver did since the process started: programs it ran and
/// handed to Clarabel, and whole solves Clarabel answered after it (`fallbacks`).
pub fn structured_counts() -> (StructuredCounts, u64) {
    (
        structured::counts(),
        FALLBACKS.load(std::sync::atomic::Ordering::Relaxed),
    )
}

/// Why a certified solve on the structured solver is not as good as Clarabel's (and is
/// done again on Clarabel), or `None` when it is. An optimum the checks accept must also
/// be as exact as Clarabel's: the structured solver stops on the same tests, but its
/// eliminated system can end a few digits short of them (it then reports
/// `AlmostSolved`, which the checks still accept).
pub(crate) fn not_certified_as_clarabel(
    solution: &Solution,
    certificate: &Certificate,
) -> Option<String> {
    // A certificate `certified_from` names the structured solver's came from Newton
    // steps on the dual, kept only through the same KKT gate: not computed again.
    let checked = certificate.stage.is_newton();
    let violation = (solution.status == Status::Optimal && !checked)
        .then(|| kkt_violation(certificate))
        .filter(|violation| violation.is_nan() || *violation > MAX_KKT_VIOLATION);
    match violation {
        Some(violation) => Some(format!(
            "its optimum's KKT residual {violation:.1e} is above {MAX_KKT_VIOLATION:.0e}"
        )),
        None if solution.status == Status::Inaccurate => Some(format!(
            "its answer was not certified: {}",
            solution.detail.as_deref().unwrap_or("no detail")
        )),
        None => None,
    }
}

/// Counts a whole solve done again on Clarabel (`/metrics`), before it runs.
pub(crate) fn count_fallback() {
    FALLBACKS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
}

/// Says in `detail` that Clarabel answered, and why.
pub(crate) fn say_solved_by_clarabel(solution: &mut Solution, reason: &str) {
    let said = format!(
        "solved by Clarabel: the structured interior-point solver's answer was not \
         certified ({reason})"
    );
    solution.detail = Some(match solution.detail.take() {
        Some(detail) => format!("{detail}; {said}"),
        None => said,
    });
}
