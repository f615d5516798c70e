//! Tuning probe (temporary): gap and time of the EP over a few cases.
#[path = "../tests/ep_support/mod.rs"]
mod ep_support;

use grasp_force::request::{SolverConfig, SolverInput};
use grasp_force::{Problem, ep};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let input: SolverInput = serde_json::from_str(args.get(1).map(String::as_str).unwrap_or("{}")).unwrap();
    let sizes: Vec<usize> = args.get(2).map(|s| s.split(',').map(|x| x.parse().unwrap()).collect()).unwrap_or(vec![0, 4, 8]);
    let seeds: u64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(5);
    for size in sizes {
        let problems: Vec<Problem> = if size == 0 {
            ep_support::PAPER_EXAMPLES.iter().map(|n| ep_support::paper_example(n)).collect()
        } else {
            (0..5).map(|i| ep_support::random_feasible_grasp(1000 + i, size, ep_support::MIXED)).collect()
        };
        let mut gaps = vec![];
        let mut times = vec![];
        let mut gens = vec![];
        let mut infeasible = 0;
        for problem in &problems {
            for seed in 0..seeds {
                let mut input = input.clone();
                input.method = Some(grasp_force::request::Method::Ep);
                input.seed = Some(seed);
                let config = SolverConfig::from_input(&input, "solver").unwrap();
                let s = ep::solve(problem, &config).unwrap();
                if !s.feasible { infeasible += 1; }
                gaps.push(s.optimum.map(|o| o.gap).unwrap_or(f64::NAN));
                times.push(s.elapsed_us as f64 / 1e3);
                gens.push(s.generations.unwrap() as f64);
            }
        }
        let med = |v: &mut Vec<f64>| { v.sort_by(|a, b| a.total_cmp(b)); (v[v.len() / 2], v[v.len() - 1]) };
        let (gm, gw) = med(&mut gaps);
        let (tm, tw) = med(&mut times);
        let (nm, nw) = med(&mut gens);
        println!("n={size:2} gap med {gm:.2e} worst {gw:.2e} | ms med {tm:.3} worst {tw:.3} | gens med {nm} worst {nw} | infeasible {infeasible}/{}", gaps.len());
    }
}
