//! What the measures' answers carry beside their numbers: shared by every measure, kept
//! apart from `mod.rs` so that the measures' files depend on it and not on their parent
//! (no import circle).

use crate::error::{InputError, SolveError};

/// A number JSON can carry: `None` for an infinity or NaN.
pub(crate) fn finite(value: f64) -> Option<f64> {
    value.is_finite().then_some(value)
}

/// The error of a measure that needs a list of loads and got none.
pub(crate) fn no_loads() -> SolveError {
    InputError::new("loads", "must hold at least one load").into()
}
