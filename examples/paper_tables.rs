//! Checks the paper's Tables 1-7 with the library's own residual checks and puts them
//! beside the certified optima and our EP's answers: the source of `docs/paper.md`.
//! Run: `cargo run --release --example paper_tables`.

use grasp_force::check::{Residuals, Scales};
use grasp_force::request::{Method, Objective, SolverConfig, SolverInput};
use grasp_force::{Problem, exact};
use nalgebra::Vector3;

/// One of the paper's tables: per finger, the normal force and the two tangential
/// components along the principal axes (the tangents in `examples/` reproduce them).
struct Table {
    name: &'static str,
    example: &'static str,
    method: &'static str,
    /// The norm of normal forces the paper's text claims for this table.
    claimed_normal_norm: f64,
    forces: &'static [[f64; 3]],
}

const TABLES: [Table; 7] = [
    Table {
        name: "Table 1",
        example: "paper-ex1-iso",
        method: "EP",
        claimed_normal_norm: 3.9639,
        forces: &[
            [1.0496, -0.0958, 0.6262],
            [1.0597, -0.0958, 0.6161],
            [3.6577, -0.9538, -0.9639],
        ],
    },
    Table {
        name: "Table 4",
        example: "paper-ex1-ortho",
        method: "EP",
        claimed_normal_norm: 4.0265,
        forces: &[
            [1.0899, -0.0570, 0.6371],
            [1.0931, -0.0570, 0.6340],
            [3.7189, -1.0329, -1.0360],
        ],
    },
    Table {
        name: "Table 5",
        example: "paper-ex1-ortho",
        method: "LCP",
        claimed_normal_norm: 4.0489,
        forces: &[
            [0.9583, 0.0, 0.7083],
            [1.1400, 0.0, 0.5266],
            [3.7651, -0.9583, -1.1400],
        ],
    },
    Table {
        name: "Table 2",
        example: "paper-ex2-iso",
        method: "LCP",
        claimed_normal_norm: 1.7072,
        forces: &[
            [0.1741, 0.0, 0.0],
            [0.9251, -0.2000, -0.5128],
            [1.4124, -0.1949, -0.2098],
            [0.1349, -0.0310, 0.0748],
        ],
    },
    Table {
        name: "Table 3",
        example: "paper-ex2-iso",
        method: "EP",
        claimed_normal_norm: 1.6208,
        forces: &[
            [0.1350, -0.0368, -0.0751],
            [0.9267, -0.2098, -0.5142],
            [1.3141, -0.2825, -0.1892],
            [0.1526, 0.0076, 0.0965],
        ],
    },
    Table {
        name: "Table 6",
        example: "paper-ex2-ortho",
        method: "LCP",
        claimed_normal_norm: 1.7918,
        forces: &[
            [0.1572, 0.0, 0.0],
            [0.9416, -0.1760, -0.4350],
            [1.5120, -0.1818, -0.1732],
            [0.1148, -0.0369, 0.0530],
        ],
    },
    Table {
        name: "Table 7",
        example: "paper-ex2-ortho",
        method: "EP",
        claimed_normal_norm: 1.7146,
        forces: &[
            [0.0697, -0.0043, -0.0414],
            [0.8744, -0.1296, -0.4628],
            [1.4699, -0.2064, -0.2212],
            [0.0999, -0.0535, 0.0259],
        ],
    },
];

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.json", env!("CARGO_MANIFEST_DIR"));
    grasp_force::parse::problem(&std::fs::read(path).expect("exists")).expect("valid")
}

fn row(label: &str, problem: &Problem, forces: &[Vector3<f64>], claimed: Option<f64>) {
    let residuals = Residuals::of(problem, forces);
    let feasible = residuals.within_tolerance(Scales::of(problem));
    let norm = forces.iter().map(|f| f.norm_squared()).sum::<f64>().sqrt();
    let normal_norm = problem
        .contacts()
        .iter()
        .zip(forces)
        .map(|(c, f)| c.normal().dot(f).powi(2))
        .sum::<f64>()
        .sqrt();
    let claimed = claimed.map_or("".to_owned(), |value| format!("{value:.4}"));
    let load = problem.load().force().norm();
    println!(
        "| {label} | {claimed} | {normal_norm:.6} | {norm:.6} | {:.2e} ({:.1}% of the load) | {:.2e} | {} |",
        residuals.equilibrium,
        100.0 * residuals.equilibrium / load,
        residuals.friction,
        if feasible { "yes" } else { "no" }
    );
}

/// The paper does not say which way its second tangential axis points. Of the 2^n sign
/// choices for `normal x tangent`, take the one under which the table balances the load
/// best: the most charitable reading. Returns the world forces and the axes as text.
fn best_reading(problem: &Problem, table: &[[f64; 3]]) -> (Vec<Vector3<f64>>, String) {
    let contacts = problem.contacts();
    let mut best: Option<(f64, Vec<Vector3<f64>>, u32)> = None;
    for signs in 0..(1u32 << contacts.len()) {
        let forces: Vec<Vector3<f64>> = contacts
            .iter()
            .zip(table)
            .enumerate()
            .map(|(index, (contact, local))| {
                let sign = if signs >> index & 1 == 1 { -1.0 } else { 1.0 };
                contact.world_force([local[0], local[1], sign * local[2]])
            })
            .collect();
        let residual = Residuals::of(problem, &forces).equilibrium;
        if best.as_ref().is_none_or(|(least, ..)| residual < *least) {
            best = Some((residual, forces, signs));
        }
    }
    let (_, forces, signs) = best.expect("at least one reading");
    let axes: Vec<String> = contacts
        .iter()
        .enumerate()
        .map(|(index, contact)| {
            let sign = if signs >> index & 1 == 1 { -1.0 } else { 1.0 };
            let axis = contact.bitangent() * sign;
            let names = ["x", "y", "z"];
            let largest = axis.iamax();
            let prefix = if axis[largest] > 0.0 { "+" } else { "-" };
            format!("{prefix}{}", names[largest])
        })
        .collect();
    (forces, axes.join(" "))
}

fn main() {
    println!(
        "| answer | claimed ‖r_n‖ | ‖r_n‖ of the forces | ‖r‖ | equilibrium residual | worst cone excess | feasible |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut last_example = "";
    for table in &TABLES {
        let problem = example(table.example);
        if table.example != last_example {
            last_example = table.example;
            println!("| **{}** | | | | | | |", table.example);
            for objective in [Objective::Total, Objective::Normal] {
                let solution = exact::solve(
                    &problem,
                    &exact::ExactOptions::new(objective, Default::default()),
                )
                .map(|(solution, _)| solution)
                .expect("solves");
                let label = format!("certified optimum, objective `{objective:?}`").to_lowercase();
                row(&label, &problem, &solution.world_forces(), None);
            }
            for encoding in ["dual", "null_space", "normal"] {
                let config = SolverConfig::from_input(
                    &SolverInput {
                        method: Some(Method::Ep),
                        encoding: serde_json::from_value(serde_json::json!(encoding)).ok(),
                        seed: Some(1),
                        ..Default::default()
                    },
                    "solver",
                )
                .expect("valid");
                let solution = grasp_force::ep::solve(&problem, &config).expect("solves");
                let label = format!(
                    "our EP, encoding `{encoding}`, seed 1 ({:?}, {} generations)",
                    solution.status,
                    solution.generations.unwrap_or(0)
                );
                row(&label, &problem, &solution.world_forces(), None);
            }
        }
        let (forces, second_axes) = best_reading(&problem, table.forces);
        let label = format!(
            "paper {} ({}), second axes {second_axes}",
            table.name, table.method
        );
        row(&label, &problem, &forces, Some(table.claimed_normal_norm));
    }
}
