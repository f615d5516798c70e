//! An answer in one line, for the end of `solve --progress` and of `watch`:
//! `converged  generations 2228  norm 4.654964  optimum 4.654914  gap 1.1e-5  3.2 s`
//! (the status and generations, then the measures).

use grasp_force::Solution;
use grasp_force::solution::NormName;

use super::figures;
use super::standing::norm_label;

/// The status as the Solution JSON spells it (`generation_limit`).
pub fn status_name(solution: &Solution) -> String {
    serde_json::to_value(solution.status)
        .ok()
        .and_then(|name| name.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{:?}", solution.status))
}

/// The norm the answer's objective minimises (the one its `optimum` is about).
pub fn objective_norm(solution: &Solution) -> NormName {
    solution
        .optimum
        .map_or(NormName::from(solution.objective), |optimum| optimum.of)
}

/// `solution`'s value of `norm`.
pub fn norm_of(solution: &Solution, norm: NormName) -> f64 {
    match norm {
        NormName::Norm => solution.norm,
        NormName::NormalNorm => solution.normal_norm,
    }
}

/// The status, the generations run (EP), then the [`measures`].
pub fn describe(solution: &Solution) -> String {
    let mut parts = vec![status_name(solution)];
    if let Some(generations) = solution.generations {
        parts.push(format!("generations {generations}"));
    }
    parts.push(measures(solution));
    parts.join("  ")
}

/// The objective's norm, the certified optimum and the gap to it (when the answer
/// carries them), and the solve's time.
pub fn measures(solution: &Solution) -> String {
    let norm = objective_norm(solution);
    let mut parts = vec![format!(
        "{} {}",
        norm_label(norm),
        figures::norm(norm_of(solution, norm))
    )];
    if let Some(optimum) = solution.optimum {
        parts.push(format!("optimum {}", figures::norm(optimum.norm)));
        parts.push(format!("gap {}", figures::gap(Some(optimum.gap))));
    }
    parts.push(figures::elapsed(solution.elapsed_us as f64 / 1e3));
    parts.join("  ")
}
