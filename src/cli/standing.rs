//! Where a run stands at one generation, as the live line shows it: the generation, the
//! best answer's norm, its gap to the certified optimum, its violation and the time
//! run. The same for a local `solve` and a remote job (`watch`).

use grasp_force::check::FEASIBILITY_TOLERANCE;
use grasp_force::solution::NormName;

use super::figures;

/// The JSON name of the norm an objective minimises: what the live line labels the
/// best answer's norm with (`norm`, or `normal_norm` for objective `normal`).
pub fn norm_label(name: NormName) -> &'static str {
    match name {
        NormName::Norm => "norm",
        NormName::NormalNorm => "normal_norm",
    }
}

/// One generation, as the live line shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Standing {
    pub generation: u64,
    /// Which norm `best` and `optimum` are.
    pub norm: NormName,
    /// The objective's norm of the answer as it stands.
    pub best: f64,
    /// The certified optimum of the current load, when known.
    pub optimum: Option<f64>,
    /// The answer's worst residual, relative to the load's scale.
    pub violation: f64,
    pub elapsed_ms: f64,
}

impl Standing {
    pub fn gap(&self) -> Option<f64> {
        figures::relative_gap(self.best, self.optimum)
    }

    /// `gen 2228  norm 4.654964  gap 1.2e-5  feasible  3.2 s`: short enough, with a
    /// watcher's extras, to stay on one line of an 80-column terminal (a wrapped line
    /// could not be rewritten in place).
    pub fn describe(&self) -> String {
        // Once feasible, the violation is round-off: what matters is that it is within
        // the tolerance.
        let violation = if self.violation <= FEASIBILITY_TOLERANCE {
            "feasible".to_owned()
        } else {
            format!("viol {}", figures::small(self.violation))
        };
        format!(
            "gen {}  {} {}  gap {}  {}  {}",
            self.generation,
            norm_label(self.norm),
            figures::norm(self.best),
            figures::gap(self.gap()),
            violation,
            figures::elapsed(self.elapsed_ms)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_standing_reads_as_one_short_line() {
        let standing = Standing {
            generation: 2228,
            norm: NormName::Norm,
            best: 4.654964390123415,
            optimum: Some(4.654914),
            violation: 2.2e-16,
            elapsed_ms: 3210.0,
        };
        assert_eq!(
            standing.describe(),
            "gen 2228  norm 4.654964  gap 1.1e-5  feasible  3.2 s"
        );
        let infeasible = Standing {
            optimum: None,
            violation: 0.31,
            norm: NormName::NormalNorm,
            ..standing
        };
        assert_eq!(
            infeasible.describe(),
            "gen 2228  normal_norm 4.654964  gap -  viol 3.1e-1  3.2 s"
        );
    }
}
