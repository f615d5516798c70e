//! A program's multipliers `z` read as the multipliers our checks take
//! ([`crate::certify::Multipliers`]): the wrench rows, the torque limits and the force
//! caps, in the force unit of the checks.

/// The dual point of Clarabel's `z` in [`crate::certify`]'s terms: `y = -z` on the
/// equilibrium rows (Clarabel's Lagrangian adds `z . (A x - b)`), and for each torque
/// limit the upper row's multiplier minus the lower row's.
///
/// `force_ratio` is the program's force unit over the frame's: multipliers scale with
/// the forces, so a program written in another force unit has its `z` scaled back.
pub(crate) fn multipliers_of(
    z: &[f64],
    torque_rows: usize,
    force_ratio: f64,
) -> crate::certify::Multipliers {
    let mut wrench = [0.0; 6];
    for row in 0..6 {
        wrench[row] = -z.get(row).copied().unwrap_or(0.0) * force_ratio;
    }
    let torque = (0..torque_rows)
        .map(|k| {
            let upper = z.get(6 + 2 * k).copied().unwrap_or(0.0).max(0.0);
            let lower = z.get(7 + 2 * k).copied().unwrap_or(0.0).max(0.0);
            (upper - lower) * force_ratio
        })
        .collect();
    crate::certify::Multipliers {
        wrench,
        torque,
        limit: Vec::new(),
    }
}

/// [`multipliers_of`] with the force limits' multipliers `lambda_i` too: the rows right
/// after the torque rows' pairs (`program::law_and_torque_rows`), one per capped contact.
pub(crate) fn multipliers_with_limits(
    z: &[f64],
    scaled: &crate::certify::Scaled,
    force_ratio: f64,
) -> crate::certify::Multipliers {
    let torque_rows = scaled.torque_row_count();
    let mut multipliers = multipliers_of(z, torque_rows, force_ratio);
    let first = 6 + 2 * torque_rows;
    multipliers.limit = (0..scaled.limit_count())
        .map(|k| z.get(first + k).copied().unwrap_or(0.0).max(0.0) * force_ratio)
        .collect();
    multipliers
}
