//! The worst case over a list of loads: the object moved, tilted, accelerated (Boyd and
//! Wegbreit's family of related force problems). The grasp must hold every load; its
//! cost is the largest optimal norm over them, and the load that sets it. The loads
//! share the grasp, so their programs differ in `b` alone and run on one [`Family`].

use serde::{Deserialize, Serialize};

use crate::budget::Budget;
use crate::error::SolveError;
use crate::exact::Family;
use crate::method::{FrictionModel, Objective};
use crate::model::{Load, Problem};
use crate::quality::reported::{finite, no_loads};
use crate::solution::{FarkasCertificate, Status};

/// The worst case and its evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstCase {
    /// `optimal` when every load's optimum is certified; `infeasible` when a load cannot
    /// be held (`load` says which: the first in the list); `inaccurate` when a load's
    /// solve certified neither (`load`: the first such), and none was infeasible.
    pub status: Status,
    /// The index of the worst load (optimal), or of the load that decided the status.
    pub load: usize,
    /// The largest optimal norm of the objective over the loads (optimal only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norm: Option<f64>,
    /// A certified lower bound on the worst case: the largest of the loads' certified
    /// lower bounds (the worst optimum lies in `[lower_bound, norm]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_bound: Option<f64>,
    /// Each load's optimal norm in list order (`null` where not certified), up to the
    /// load that made the status `infeasible`.
    pub norms: Vec<Option<f64>>,
    /// For `infeasible`: the checked Farkas certificate of that load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<FarkasCertificate>,
}

/// The worst case of `problem`'s grasp over `loads` (its own load is not among them
/// unless listed), for `objective` under `friction_model`. An empty list is an error
/// naming `loads`.
pub fn worst_case(
    family: &mut Family,
    problem: &Problem,
    loads: &[Load],
    objective: Objective,
    friction_model: FrictionModel,
    budget: &Budget,
) -> Result<WorstCase, SolveError> {
    if loads.is_empty() {
        return Err(no_loads());
    }
    let mut norms = Vec::with_capacity(loads.len());
    let mut worst: Option<(usize, f64)> = None;
    let mut inaccurate: Option<usize> = None;
    let mut lower_bound: Option<f64> = None;
    for (index, load) in loads.iter().enumerate() {
        let solution =
            family.solve_within(&problem.with_load(*load), objective, friction_model, budget)?;
        match solution.status {
            Status::Optimal => {
                let norm = solution.objective_norm();
                norms.push(finite(norm));
                if worst.is_none_or(|(_, largest)| norm > largest) {
                    worst = Some((index, norm));
                }
                if let Some(bound) = solution.lower_bound {
                    lower_bound = Some(lower_bound.map_or(bound, |kept: f64| kept.max(bound)));
                }
            }
            Status::Infeasible => {
                norms.push(None);
                return Ok(WorstCase {
                    status: Status::Infeasible,
                    load: index,
                    norm: None,
                    lower_bound: None,
                    norms,
                    certificate: solution.closest.and_then(|closest| closest.certificate),
                });
            }
            _ => {
                norms.push(None);
                inaccurate.get_or_insert(index);
            }
        }
    }
    // Every load was optimal or inaccurate (a non-empty list): the worst is certified
    // only if none was inaccurate.
    Ok(match (inaccurate, worst) {
        (None, Some((index, norm))) => WorstCase {
            status: Status::Optimal,
            load: index,
            norm: finite(norm),
            lower_bound: lower_bound.and_then(finite),
            norms,
            certificate: None,
        },
        (first_inaccurate, _) => WorstCase {
            status: Status::Inaccurate,
            load: first_inaccurate.unwrap_or(0),
            norm: None,
            lower_bound: lower_bound.and_then(finite),
            norms,
            certificate: None,
        },
    })
}
