//! The epsilon measures (`epsilon_l1`, `epsilon_linf`) against independent computations
//! on generated grasps (force closure and not, orthotropic, 3-16 contacts):
//!
//! - the support function recomputed here from the grasp matrix
//!   (`grasp::framed_grasp_matrix`) and the closed form of the issue, so that
//!   `h(direction) = upper` is checked without the library's wrench space;
//! - from above: a multistart pattern search of that `h` over the unit sphere (its least
//!   value found is some direction's support, at or above epsilon): the certified
//!   `lower` may not exceed it;
//! - from below: the epsilon of the inscribed pyramids' wrench space (4 and 8 edges), an
//!   inner set of the true one, computed by brute force over every candidate facet
//!   normal (a facet of a polytope is orthogonal to 5 independent edge directions of its
//!   summands, so the least support over all such normals is its inradius): `upper` may
//!   not be below it;
//! - a grasp that is not force closure: exactly 0, with force closure's certificate.

use grasp_force::budget::Budget;
use grasp_force::cone::Pyramid;
use grasp_force::grasp::framed_grasp_matrix;
use grasp_force::method::FrictionModel;
use grasp_force::model::{MAX_CONTACTS, Problem};
use grasp_force::quality::{
    self, EPSILON_TOLERANCE, EpsilonStatus, Family, ForceBound, force_closure,
};
use grasp_force::scale::Frame;
use grasp_force::scenario::{self, ScenarioOptions};
use nalgebra::{DMatrix, SMatrix};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

fn unit(u: &[f64; 6]) -> Option<[f64; 6]> {
    let length = u.iter().map(|v| v * v).sum::<f64>().sqrt();
    (length > 0.0).then(|| u.map(|v| v / length))
}

const BOUNDS: [ForceBound; 2] = [ForceBound::Total, ForceBound::EachContact];

fn problem(input: &grasp_force::model::ProblemInput) -> Problem {
    Problem::from_input(input, MAX_CONTACTS).expect("the generated problem is valid")
}

fn parsed(json: serde_json::Value) -> Problem {
    grasp_force::parse::problem(&serde_json::to_vec(&json).unwrap()).expect("a valid problem")
}

/// The grasp's columns in its frame, each contact's `mu` and `gamma` and the frame's
/// length: the independent data.
struct Columns {
    g: DMatrix<f64>,
    mu: Vec<[f64; 2]>,
    gamma: Vec<f64>,
    length: f64,
}

impl Columns {
    fn of(problem: &Problem) -> Columns {
        Columns {
            g: framed_grasp_matrix(problem, &Frame::of(problem)),
            mu: problem
                .contacts()
                .iter()
                .map(|contact| contact.friction().mu())
                .collect(),
            gamma: problem
                .contacts()
                .iter()
                .map(|contact| contact.torsional_friction())
                .collect(),
            length: Frame::of(problem).length,
        }
    }

    fn column(&self, contact: usize, axis: usize) -> [f64; 6] {
        std::array::from_fn(|k| self.g[(k, 3 * contact + axis)])
    }

    /// The closed form: `h_i(u) = max(0, a_n + |(mu_1 a_t1, mu_2 a_t2, gamma
    /// a_tau)|)`, `a_tau = u_m . n / L` (the torsion's wrench `(0, n / L)`), summed
    /// (L-inf) or the largest (L1); `u` normalised first.
    fn support(&self, u: &[f64; 6], bound: ForceBound) -> f64 {
        let length = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        let per_contact = (0..self.mu.len()).map(|contact| {
            let a: Vec<f64> = (0..3)
                .map(|axis| {
                    let column = self.column(contact, axis);
                    (0..6).map(|k| column[k] * u[k] / length).sum::<f64>()
                })
                .collect();
            let normal = self.column(contact, 0);
            let a_tau = (0..3).map(|k| normal[k] * u[k + 3]).sum::<f64>() / (length * self.length);
            let [mu_1, mu_2] = self.mu[contact];
            let reach = ((mu_1 * a[1]).powi(2)
                + (mu_2 * a[2]).powi(2)
                + (self.gamma[contact] * a_tau).powi(2))
            .sqrt();
            (a[0] + reach).max(0.0)
        });
        match bound {
            ForceBound::EachContact => per_contact.sum(),
            ForceBound::Total => per_contact.fold(0.0, f64::max),
        }
    }

    /// The least support a multistart pattern search finds: random unit starts, each
    /// moved along random directions while that lowers `h`, the step halved when not.
    fn multistart_minimum(&self, bound: ForceBound, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut best = f64::INFINITY;
        for _ in 0..48 {
            let mut u: [f64; 6] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let mut value = self.support(&u, bound);
            let mut step = 0.5;
            while step > 1e-7 {
                let mut improved = false;
                for _ in 0..24 {
                    let d: [f64; 6] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                    let mut v: [f64; 6] = std::array::from_fn(|k| u[k] + step * d[k]);
                    let length = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                    v.iter_mut().for_each(|x| *x /= length);
                    let moved = self.support(&v, bound);
                    if moved < value {
                        (u, value) = (v, moved);
                        improved = true;
                        break;
                    }
                }
                if !improved {
                    step *= 0.5;
                }
            }
            best = best.min(value);
        }
        best
    }

    /// The inscribed `sides`-edge pyramids' wrench points: each contact's edges at unit
    /// normal force, as wrenches.
    fn pyramid_points(&self, sides: u32) -> Vec<Vec<[f64; 6]>> {
        (0..self.mu.len())
            .map(|contact| {
                Pyramid::new(self.mu[contact], sides)
                    .edges()
                    .map(|edge| {
                        let columns = [0, 1, 2].map(|axis| self.column(contact, axis));
                        std::array::from_fn(|k| {
                            (0..3).map(|axis| edge[axis] * columns[axis][k]).sum()
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// The pyramid hull's epsilon by brute force (module docs).
    fn pyramid_epsilon(&self, sides: u32, bound: ForceBound) -> f64 {
        let points = self.pyramid_points(sides);
        let support = |n: &[f64; 6]| -> f64 {
            let per_contact = points.iter().map(|edges| {
                edges
                    .iter()
                    .map(|p| (0..6).map(|k| p[k] * n[k]).sum::<f64>())
                    .fold(0.0, f64::max)
            });
            match bound {
                ForceBound::EachContact => per_contact.sum(),
                ForceBound::Total => per_contact.fold(0.0, f64::max),
            }
        };
        // The edge directions of the summands: L1, one summand (every pair of points,
        // the origin among them); L-inf, each contact's pyramid conv(0, edges), whose
        // edges run from the apex and between consecutive base vertices.
        let generators: Vec<[f64; 6]> = match bound {
            ForceBound::Total => {
                let mut all: Vec<[f64; 6]> = vec![[0.0; 6]];
                all.extend(points.iter().flatten().copied());
                // Facets of the hull of `all`: 6 of them span it, i.e. 5 differences
                // from the first of the 6; choose the 6 as index sets below.
                return min_over_subsets(all.len(), 6, |chosen| {
                    let base = all[chosen[0]];
                    let rows: Vec<[f64; 6]> = chosen[1..]
                        .iter()
                        .map(|&index| std::array::from_fn(|k| all[index][k] - base[k]))
                        .collect();
                    normal_of(&rows).map(|n| support(&n).min(support(&n.map(|v| -v))))
                });
            }
            ForceBound::EachContact => points
                .iter()
                .flat_map(|edges| {
                    let count = edges.len();
                    (0..count).flat_map(move |k| {
                        let next = edges[(k + 1) % count];
                        [edges[k], std::array::from_fn(|j| next[j] - edges[k][j])]
                    })
                })
                .collect(),
        };
        min_over_subsets(generators.len(), 5, |chosen| {
            let rows: Vec<[f64; 6]> = chosen.iter().map(|&index| generators[index]).collect();
            normal_of(&rows).map(|n| support(&n).min(support(&n.map(|v| -v))))
        })
    }
}

/// The least of `value` over every `size`-subset of `0..count` where it is defined.
fn min_over_subsets(
    count: usize,
    size: usize,
    mut value: impl FnMut(&[usize]) -> Option<f64>,
) -> f64 {
    let mut chosen: Vec<usize> = (0..size).collect();
    let mut least = f64::INFINITY;
    loop {
        if let Some(found) = value(&chosen) {
            least = least.min(found);
        }
        // The next subset in lexicographic order.
        let mut slot = size;
        while slot > 0 && chosen[slot - 1] == count - size + slot - 1 {
            slot -= 1;
        }
        if slot == 0 {
            return least;
        }
        chosen[slot - 1] += 1;
        for next in slot..size {
            chosen[next] = chosen[next - 1] + 1;
        }
    }
}

/// The unit normal to 5 vectors of R^6 by cofactors, `None` when they are dependent.
fn normal_of(rows: &[[f64; 6]]) -> Option<[f64; 6]> {
    let mut normal = [0.0; 6];
    for (column, entry) in normal.iter_mut().enumerate() {
        let minor =
            SMatrix::<f64, 5, 5>::from_fn(|i, j| rows[i][if j < column { j } else { j + 1 }]);
        let sign = if column % 2 == 0 { 1.0 } else { -1.0 };
        *entry = sign * minor.determinant();
    }
    let scale: f64 = rows
        .iter()
        .map(|row| row.iter().map(|v| v * v).sum::<f64>().sqrt())
        .product();
    let length = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
    (length > 1e-9 * scale).then(|| normal.map(|v| v / length))
}

fn measure(problem: &Problem, bound: ForceBound, tolerance: f64) -> quality::Epsilon {
    quality::epsilon(
        &mut Family::new(),
        problem,
        bound,
        tolerance,
        &Budget::UNLIMITED,
    )
    .expect("the measure answers")
}

/// `input` with soft fingers: contact `i` gets the torsional friction `gammas[i % len]`
/// times the grasp's size (the box is 2 across).
fn softened(input: &grasp_force::model::ProblemInput, gammas: &[f64]) -> Problem {
    let mut value = serde_json::to_value(input).unwrap();
    for (index, contact) in value["contacts"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        contact["torsional_friction"] = json!(gammas[index % gammas.len()]);
    }
    parsed(value)
}

/// Generated box grasps of 3-16 contacts, isotropic, orthotropic and soft (all soft, and
/// soft mixed with point contacts).
fn generated() -> Vec<(String, Problem)> {
    let isotropic = ScenarioOptions {
        orthotropic: 0.0,
        torque_limited: 0.0,
    };
    let orthotropic = ScenarioOptions {
        orthotropic: 1.0,
        torque_limited: 0.3,
    };
    let mut grasps = Vec::new();
    for (seed, contacts) in [(1, 3), (2, 4), (3, 5), (4, 6), (5, 8), (6, 12), (7, 16)] {
        for (kind, options) in [("isotropic", isotropic), ("orthotropic", orthotropic)] {
            grasps.push((
                format!("{kind} {contacts} contacts (seed {seed})"),
                problem(&scenario::feasible(seed, contacts, options)),
            ));
        }
        let input = scenario::feasible(seed + 100, contacts, ScenarioOptions::MIXED);
        grasps.push((
            format!("soft {contacts} contacts (seed {seed})"),
            softened(&input, &[0.05, 0.2]),
        ));
        grasps.push((
            format!("soft and point {contacts} contacts (seed {seed})"),
            softened(&input, &[0.0, 0.1, 0.0]),
        ));
    }
    grasps
}

/// Two soft fingers pinching: force closure thanks to their torsion (two point contacts
/// are not, `off_force_closure_epsilon_is_exactly_zero`), with a bracket that grows with
/// `gamma`.
#[test]
fn a_soft_pinch_is_force_closure_and_its_epsilon_grows_with_gamma() {
    let pinch = |gamma: f64| {
        parsed(json!({
            "contacts": [
                {"position": [0.05, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.8,
                 "torsional_friction": gamma},
                {"position": [-0.05, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.8,
                 "torsional_friction": gamma}
            ],
            "load": {"force": [0.0, 0.0, -1.0]}
        }))
    };
    for bound in BOUNDS {
        let small = measure(&pinch(0.002), bound, EPSILON_TOLERANCE);
        let large = measure(&pinch(0.01), bound, EPSILON_TOLERANCE);
        for answer in [&small, &large] {
            assert_eq!(
                answer.status,
                EpsilonStatus::Bracketed,
                "{bound:?}: {answer:?}"
            );
            assert!(answer.width <= EPSILON_TOLERANCE);
        }
        assert!(large.lower > small.upper, "{bound:?}: {small:?} {large:?}");
        let columns = Columns::of(&pinch(0.01));
        let recomputed = columns.support(&large.direction, bound);
        assert!((recomputed - large.upper).abs() <= 1e-12, "{bound:?}");
        assert!(large.lower <= columns.multistart_minimum(bound, 5) * (1.0 + 1e-12));
    }
}

/// Every certified bracket: `h(direction) = upper` by the closed form, `lower <= upper`
/// within the width asked, and `lower` no larger than any direction's support the
/// multistart search finds.
#[test]
fn brackets_hold_the_multistart_minimum_and_their_direction_checks() {
    let mut bracketed = 0;
    for (name, problem) in generated() {
        let columns = Columns::of(&problem);
        for bound in BOUNDS {
            let answer = measure(&problem, bound, EPSILON_TOLERANCE);
            let direction_length = answer.direction.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((direction_length - 1.0).abs() < 1e-12, "{name}: {answer:?}");
            let recomputed = columns.support(&answer.direction, bound);
            assert!(
                (recomputed - answer.upper).abs() <= 1e-12 * answer.upper.max(1.0),
                "{name} {bound:?}: h(direction) = {recomputed}, upper {}",
                answer.upper
            );
            let multistart = columns.multistart_minimum(bound, 11);
            assert!(
                answer.lower <= multistart * (1.0 + 1e-12),
                "{name} {bound:?}: lower {} above an achieved support {multistart}",
                answer.lower
            );
            match answer.status {
                EpsilonStatus::Bracketed => {
                    bracketed += 1;
                    assert!(answer.lower > 0.0 && answer.lower <= answer.upper, "{name}");
                    assert_eq!(answer.value, answer.lower);
                    assert!(
                        answer.width <= EPSILON_TOLERANCE,
                        "{name} {bound:?}: width {}",
                        answer.width
                    );
                    let width = (answer.upper - answer.lower) / answer.upper;
                    assert!((width - answer.width).abs() < 1e-15, "{name}");
                }
                EpsilonStatus::NotClosure => {
                    assert_eq!(answer.value, 0.0, "{name}");
                    assert!(multistart <= 1e-9, "{name}: not closure, yet {multistart}");
                }
                EpsilonStatus::Inaccurate => panic!("{name} {bound:?}: {answer:?}"),
            }
        }
    }
    assert!(
        bracketed >= 20,
        "the generated grasps are mostly force closure"
    );
}

/// From below: the epsilon of the inscribed pyramids' wrench space (an inner set, so at
/// most the true epsilon) is never above `upper`, and the 8-edge one comes closer.
#[test]
fn the_inscribed_pyramids_epsilon_lies_below_the_bracket() {
    for (seed, contacts) in [(21u64, 3usize), (22, 4), (23, 3)] {
        let options = ScenarioOptions {
            orthotropic: 0.5,
            torque_limited: 0.0,
        };
        let problem = problem(&scenario::feasible(seed, contacts, options));
        let columns = Columns::of(&problem);
        for bound in BOUNDS {
            let answer = measure(&problem, bound, EPSILON_TOLERANCE);
            let four = columns.pyramid_epsilon(4, bound);
            assert!(
                four <= answer.upper * (1.0 + 1e-9),
                "seed {seed} {bound:?}: pyramid {four} above upper {}",
                answer.upper
            );
            if contacts == 3 {
                let eight = columns.pyramid_epsilon(8, bound);
                assert!(
                    eight <= answer.upper * (1.0 + 1e-9),
                    "seed {seed} {bound:?}"
                );
                assert!(
                    eight >= four - 1e-12,
                    "seed {seed} {bound:?}: {eight} < {four}"
                );
            }
        }
    }
}

/// A tighter width asked is a tighter width answered.
#[test]
fn a_tightened_tolerance_is_met() {
    let problem = problem(&scenario::feasible(31, 6, ScenarioOptions::MIXED));
    for bound in BOUNDS {
        let coarse = measure(&problem, bound, EPSILON_TOLERANCE);
        let fine = measure(&problem, bound, 1e-5);
        assert_eq!(fine.status, EpsilonStatus::Bracketed);
        assert!(fine.width <= 1e-5, "{bound:?}: {}", fine.width);
        // Both are brackets of the one epsilon.
        assert!(
            fine.lower <= coarse.upper && coarse.lower <= fine.upper,
            "{bound:?}"
        );
    }
}

/// Off force closure the measure is exactly 0, with force closure's certificate, and
/// the direction it reports has zero support.
#[test]
fn off_force_closure_epsilon_is_exactly_zero() {
    // Two point contacts cannot resist a torque about the line through them; four
    // fingers on one face cannot pull the object off it.
    let pinch = parsed(json!({
        "contacts": [
            {"position": [0.05, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.8},
            {"position": [-0.05, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.8}
        ],
        "load": {"force": [0.0, 0.0, -1.0]}
    }));
    let one_face = parsed(json!({
        "contacts": [
            {"position": [0.1, 0.1, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5},
            {"position": [-0.1, 0.1, 0.0], "normal": [0.0, 0.0, 1.0], "friction": [0.3, 0.6],
             "tangent": [1.0, 0.0, 0.0]},
            {"position": [-0.1, -0.1, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5},
            {"position": [0.1, -0.1, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.9}
        ],
        "load": {"force": [0.0, 0.0, -1.0]}
    }));
    for (name, problem) in [("pinch", pinch), ("one face", one_face)] {
        let closure = force_closure(
            &mut Family::new(),
            &problem,
            FrictionModel::Cone,
            &Budget::UNLIMITED,
        )
        .unwrap();
        assert_eq!(closure.holds, Some(false), "{name}");
        let columns = Columns::of(&problem);
        for bound in BOUNDS {
            let answer = measure(&problem, bound, EPSILON_TOLERANCE);
            assert_eq!(
                answer.status,
                EpsilonStatus::NotClosure,
                "{name}: {answer:?}"
            );
            assert_eq!((answer.value, answer.lower), (0.0, 0.0), "{name}");
            let certificate = answer.certificate.expect("force closure's certificate");
            let along = unit(&certificate.direction).expect("a nonzero direction");
            assert!(
                (0..6).all(|k| (along[k] - answer.direction[k]).abs() < 1e-14),
                "{name}: the certificate's direction is the answer's"
            );
            assert!(
                closure
                    .wrenches
                    .iter()
                    .any(|wrench| wrench.certificate == Some(certificate)),
                "{name}: the certificate is one of force closure's"
            );
            assert!(columns.support(&answer.direction, bound) <= 1e-9, "{name}");
            assert!(answer.upper <= 1e-9, "{name}: {}", answer.upper);
        }
    }
}

/// The measure is the same in any units and any object frame: a translated, rotated
/// and rescaled grasp has the same bracket to round-off.
#[test]
fn the_bracket_is_invariant_to_frame_and_units() {
    let input = scenario::feasible(41, 5, ScenarioOptions::MIXED);
    let original = problem(&input);
    let rescaled = problem(&scenario::rescaled(&input, 1e3, 1e-2));
    for bound in BOUNDS {
        let a = measure(&original, bound, EPSILON_TOLERANCE);
        let b = measure(&rescaled, bound, EPSILON_TOLERANCE);
        assert_eq!(a.status, EpsilonStatus::Bracketed);
        assert!(a.lower <= b.upper * (1.0 + 1e-9) && b.lower <= a.upper * (1.0 + 1e-9));
    }
}

/// A force-closure grasp whose inner polytope once met a support point far beyond its
/// nearest facet with a visible region pinched at a face (round-off from earlier
/// near-coplanar insertions): every insertion was refused, the rebuilds took the same
/// path, and the answer was `inaccurate` (lower 0, width 1). Candidate 8 of the Python
/// client's `mixed_candidates(seed=16, count=24)` (clients/python/tests/support.py),
/// written out by that function.
#[test]
fn a_pinched_visible_region_still_gets_a_proved_bracket() {
    let problem = parsed(json!({
        "contacts": [
            {"position": [-0.005734916194022406, -0.04577990383969108, 0.12],
             "normal": [0.0, 0.0, -1.0], "friction": 0.4722792394592015},
            {"position": [0.05, 0.010674426001943255, -0.07504863790613482],
             "normal": [-1.0, 0.0, 0.0], "friction": 0.4722792394592015},
            {"position": [0.02519281658681922, 0.03927203879909169, -0.12],
             "normal": [0.0, 0.0, 1.0], "friction": 0.4722792394592015},
            {"position": [-0.03463307796872844, 0.08, -0.019442778051264986],
             "normal": [0.0, -1.0, 0.0], "friction": 0.4722792394592015}
        ],
        "load": {"force": [0.0, 0.0, -9.81],
                 "point": [-0.007543985007566981, -0.0037360607158644045, -0.014711030118354555]}
    }));
    let tolerance = EPSILON_TOLERANCE;
    let answer = measure(&problem, ForceBound::Total, tolerance);
    assert_eq!(answer.status, EpsilonStatus::Bracketed, "{answer:?}");
    assert!(
        answer.lower > 0.0 && answer.lower <= answer.upper,
        "{answer:?}"
    );
    assert!(answer.width <= tolerance, "{answer:?}");
    let recomputed = Columns::of(&problem).support(&answer.direction, ForceBound::Total);
    assert!(
        (recomputed - answer.upper).abs() <= 1e-12 * answer.upper.max(1.0),
        "h(direction) = {recomputed}, upper {}",
        answer.upper
    );
}

/// `mixed_candidates(seed=16, count=24)[15]` of the Python client's tests (written out
/// by that function): at `epsilon_tolerance` 1e-4 an insertion accepted by round-off left
/// the L1 polytope's surface open, and the rebuilds from its points dropped one each
/// time, so no ball was proved (`inaccurate`). The search now keeps its last proved
/// polytope as a checkpoint and falls back on it: bracketed at every tolerance, each
/// bracket's `lower` below an achieved multistart support and `h(direction) = upper`.
#[test]
fn a_spoiled_polytope_falls_back_on_its_last_proved_ball() {
    let problem = parsed(json!({
        "contacts": [
            {"position": [0.05, -0.008817844749345832, 0.008482865928642702],
             "normal": [-1.0, 0.0, 0.0], "friction": 0.3123185423691618},
            {"position": [-0.008097347002792325, 0.012895959115080452, 0.12],
             "normal": [0.0, 0.0, -1.0], "friction": 0.3123185423691618},
            {"position": [-0.02344075025693706, -0.036569422224390864, -0.12],
             "normal": [0.0, 0.0, 1.0], "friction": 0.3123185423691618},
            {"position": [-0.05, -0.020006959155859875, 0.10492426216339447],
             "normal": [1.0, 0.0, 0.0], "friction": 0.3123185423691618},
            {"position": [0.04330734179742884, -0.08, -0.05515275445593297],
             "normal": [0.0, 1.0, 0.0], "friction": 0.3123185423691618},
            {"position": [-0.0071165094134698625, -0.08, 0.0474259786618815],
             "normal": [0.0, 1.0, 0.0], "friction": 0.3123185423691618}
        ],
        "load": {"force": [0.0, 0.0, -9.81],
                 "point": [-0.005123491541852326, -0.002752352561268965, -0.023526377687176303]}
    }));
    let columns = Columns::of(&problem);
    for bound in BOUNDS {
        let multistart = columns.multistart_minimum(bound, 17);
        for tolerance in [EPSILON_TOLERANCE, 1e-4, 1e-5] {
            let answer = measure(&problem, bound, tolerance);
            assert_eq!(
                answer.status,
                EpsilonStatus::Bracketed,
                "{bound:?} {tolerance}: {answer:?}"
            );
            assert!(
                answer.lower > 0.0 && answer.lower <= answer.upper,
                "{answer:?}"
            );
            assert!(
                answer.lower <= multistart * (1.0 + 1e-12),
                "{bound:?}: {answer:?}"
            );
            let recomputed = columns.support(&answer.direction, bound);
            assert!(
                (recomputed - answer.upper).abs() <= 1e-12 * answer.upper.max(1.0),
                "h(direction) = {recomputed}, upper {}",
                answer.upper
            );
            if tolerance >= 1e-4 {
                // What the Python client's test asks at 1e-4 (tighter, round-off may stop
                // the L1 polytope short of the width: its last proved ball is answered).
                assert!(
                    answer.width <= tolerance,
                    "{bound:?} {tolerance}: {answer:?}"
                );
            }
        }
    }
}

/// Force closure with soft contacts: two soft fingers pinching hold a torque about the
/// line through them (their torsion), which two point contacts cannot (`+mx`, `-mx`
/// fail, each with its certificate); checked against the closed-form support function
/// (its multistart minimum positive for the soft pinch: the space surrounds the origin;
/// zero for the point pinch along the pure torque about the axis, where each certificate
/// has zero support too), and a soft finger's torsion does not rescue a grasp whose
/// normals all lie in a half-space (four soft fingers on one face).
#[test]
fn force_closure_counts_the_torsion_of_soft_contacts() {
    let pinch = |gamma: f64| {
        parsed(json!({
            "contacts": [
                {"position": [0.05, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "friction": 0.8,
                 "torsional_friction": gamma},
                {"position": [-0.05, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "friction": 0.8,
                 "torsional_friction": gamma}
            ],
            "load": {"force": [0.0, 0.0, -1.0]}
        }))
    };
    let closure = |problem: &Problem| {
        force_closure(
            &mut Family::new(),
            problem,
            FrictionModel::Cone,
            &Budget::UNLIMITED,
        )
        .expect("answers")
    };
    let soft = pinch(0.01);
    let point = pinch(0.0);
    let held = closure(&soft);
    assert_eq!(held.holds, Some(true), "{held:?}");
    assert!(held.worst_norm.unwrap() > 0.0);
    assert!(Columns::of(&soft).multistart_minimum(ForceBound::EachContact, 3) > 1e-6);
    let slips = closure(&point);
    assert_eq!(slips.holds, Some(false), "{slips:?}");
    assert_eq!(
        slips.failed,
        vec![quality::Direction::PlusMx, quality::Direction::MinusMx]
    );
    // A pure torque about the pinch axis either way: point contacts' wrenches have no
    // moment about it (support exactly 0), soft ones' torsion has.
    let columns = Columns::of(&point);
    for sign in [1.0, -1.0] {
        let torque = [0.0, 0.0, 0.0, sign, 0.0, 0.0];
        assert_eq!(columns.support(&torque, ForceBound::EachContact), 0.0);
        assert!(Columns::of(&soft).support(&torque, ForceBound::EachContact) > 0.0);
    }
    for wrench in slips
        .wrenches
        .iter()
        .filter(|wrench| wrench.certificate.is_some())
    {
        let direction = unit(&wrench.certificate.unwrap().direction).unwrap();
        assert!(columns.support(&direction, ForceBound::EachContact) <= 1e-9);
    }
    // Soft fingers all on the bottom face: every wrench they make pushes up.
    let face = parsed(json!({
        "contacts": [
            {"position": [0.05, 0.05, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5, "torsional_friction": 0.02},
            {"position": [-0.05, 0.05, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5, "torsional_friction": 0.02},
            {"position": [-0.05, -0.05, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5, "torsional_friction": 0.02},
            {"position": [0.05, -0.05, 0.0], "normal": [0.0, 0.0, 1.0], "friction": 0.5}
        ],
        "load": {"force": [0.0, 0.0, -1.0]}
    }));
    let open = closure(&face);
    assert_eq!(open.holds, Some(false), "{open:?}");
    assert!(open.failed.contains(&quality::Direction::PlusFz));
    assert!(!open.failed.contains(&quality::Direction::MinusFz));
}
