//! Numbers as the live line and the summaries print them: norms to 7 significant digits
//! (what the viewer shows too, enough to compare with the Solution JSON), gaps and
//! violations to 2, times in seconds.

/// Significant digits of a norm.
const NORM_DIGITS: i32 = 7;

/// `value` to 7 significant digits, in fixed notation unless it is very small or very
/// large (as C's `%.7g`, but keeping trailing zeros: `4.000000` says how precise it is).
pub fn norm(value: f64) -> String {
    if !value.is_finite() {
        return value.to_string();
    }
    if value == 0.0 {
        return "0".to_owned();
    }
    // Rounding may carry into the next power of ten (9.9999999 → 1.000000e1), so the
    // exponent is read from the rounded text, not from log10 of the value.
    let scientific = format!("{:.*e}", (NORM_DIGITS - 1) as usize, value);
    let exponent: i32 = scientific
        .rsplit('e')
        .next()
        .and_then(|exponent| exponent.parse().ok())
        .unwrap_or(0);
    if (-5..NORM_DIGITS).contains(&exponent) {
        let decimals = (NORM_DIGITS - 1 - exponent) as usize;
        format!("{value:.decimals$}")
    } else {
        scientific
    }
}

/// `(best - optimum) / optimum`, the relative excess over the certified optimum; none
/// without an optimum, or with one of zero (a zero load), where no ratio means anything.
pub fn relative_gap(best: f64, optimum: Option<f64>) -> Option<f64> {
    optimum
        .filter(|optimum| *optimum > 0.0 && optimum.is_finite())
        .map(|optimum| (best - optimum) / optimum)
}

/// A gap as `1.2e-5`, `0` when there is none left, `-` when unknown.
pub fn gap(gap: Option<f64>) -> String {
    match gap {
        None => "-".to_owned(),
        Some(gap) => small(gap),
    }
}

/// A residual or a gap: two significant digits in scientific notation, `0` for zero.
pub fn small(value: f64) -> String {
    if value == 0.0 {
        "0".to_owned()
    } else {
        format!("{value:.1e}")
    }
}

/// Milliseconds as seconds, to a tenth.
pub fn elapsed(milliseconds: f64) -> String {
    format!("{:.1} s", milliseconds / 1e3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norms_keep_seven_significant_digits() {
        assert_eq!(norm(4.6549643901), "4.654964");
        assert_eq!(norm(4.0), "4.000000");
        assert_eq!(norm(12345.678), "12345.68");
        assert_eq!(norm(0.001234567), "0.001234567");
        assert_eq!(norm(9.9999999), "10.00000");
        assert_eq!(norm(1.5e9), "1.500000e9");
        assert_eq!(norm(-2.5), "-2.500000");
        assert_eq!(norm(0.0), "0");
    }

    #[test]
    fn gaps_are_relative_and_unknown_without_an_optimum() {
        assert_eq!(gap(relative_gap(1.00001, Some(1.0))), "1.0e-5");
        assert_eq!(gap(relative_gap(2.0, None)), "-");
        assert_eq!(gap(relative_gap(2.0, Some(0.0))), "-");
        assert_eq!(gap(relative_gap(1.0, Some(1.0))), "0");
        assert_eq!(gap(relative_gap(0.97, Some(1.0))), "-3.0e-2");
    }
}
