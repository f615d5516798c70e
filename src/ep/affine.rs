//! What a string means: both encodings turn a string `s` into local contact forces by an
//! affine map `r = b + D s`, built once per grasp (and its offset once per load), and
//! this module evaluates a string's energy (eq. 9) from that map without allocating.
//!
//! Everything is in load-scaled units: forces over the load's force scale `F`, moments
//! over `F L` with `L` the grasp's size, and each joint-torque row over `F` times its own
//! length, so that energies, weights and tolerances are pure numbers whatever units the
//! client uses.
//!
//! The files: `encoding` builds the maps, `map` holds one, `laws` the contacts' laws as
//! the strings see them, `evaluator` a string's energy, `anchor` the strictly feasible
//! point the repair pulls towards.

mod anchor;
mod encoding;
mod evaluator;
mod laws;
mod map;

pub use self::anchor::Anchor;
pub use self::evaluator::{ConePenalty, Evaluator, Score};
pub use self::laws::{Law, Laws, component_count};
pub use self::map::AffineMap;
