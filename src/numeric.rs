//! Numeric helpers every room uses: a norm that neither overflows nor underflows, and
//! numbers written as JSON can carry them ([`Saturated`]). They live here, below the
//! checks and the scales that both use them, so that neither imports the other.

use serde::{Serialize, Serializer};

/// The Euclidean norm of `values`, computed without overflow or underflow for entries
/// anywhere in f64's range (scaled by the largest magnitude first). NaN if any entry is
/// NaN: a max() would skip it and call the rest the norm.
pub fn stable_norm(values: impl IntoIterator<Item = f64> + Clone) -> f64 {
    // Unlike f64::max, this fold keeps a NaN once it has seen one.
    let largest = values.clone().into_iter().fold(0.0, |m: f64, v| {
        if m.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    });
    if largest == 0.0 || !largest.is_finite() {
        return largest;
    }
    largest
        * values
            .into_iter()
            .map(|v| (v / largest).powi(2))
            .sum::<f64>()
            .sqrt()
}

/// `value` as a JSON number can carry it: an overflow (infinite) or an undefined
/// result (NaN, from inf - inf, as in a moment of forces at extreme lengths) is reported
/// as the largest f64 of its sign (NaN as +f64::MAX), which fails every tolerance,
/// rather than written as `null`.
pub fn saturated(value: f64) -> f64 {
    if value.is_nan() {
        f64::MAX
    } else {
        value.clamp(-f64::MAX, f64::MAX)
    }
}

/// A number (an `f64`, an optional one, or an array of them) serialized through
/// [`saturated`]: the wire contract says "number", and JSON writes a NaN or an infinity
/// as `null`. Upstream the evidence already refuses what it cannot compute (zero forces
/// stand in, residuals saturate); this is the last guard, on every number an answer or a
/// progress record carries. A field opts in with
/// `#[serde(serialize_with = "crate::numeric::Saturated::serialize")]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated<T>(pub T);

impl Serialize for Saturated<f64> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_f64(saturated(self.0))
    }
}

/// `None` is written as `null` (or skipped, by the field's own attribute).
impl Serialize for Saturated<Option<f64>> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self.0 {
            Some(value) => serializer.serialize_some(&saturated(value)),
            None => serializer.serialize_none(),
        }
    }
}

impl<const N: usize> Serialize for Saturated<[f64; N]> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.0.iter().map(|value| saturated(*value)))
    }
}

impl<T: Copy> Saturated<T>
where
    Saturated<T>: Serialize,
{
    /// The `serialize_with` function of a field of type `T`.
    pub fn serialize<S: Serializer>(value: &T, serializer: S) -> Result<S::Ok, S::Error> {
        Saturated(*value).serialize(serializer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_norm_with_a_nan_is_nan() {
        assert!(stable_norm([1.0, f64::NAN, 2.0]).is_nan());
        assert_eq!(stable_norm([3.0, -4.0]), 5.0);
        assert_eq!(stable_norm([1e300, 1e300]), 1e300 * 2f64.sqrt());
    }

    #[test]
    fn numbers_that_are_not_finite_are_written_as_the_largest_of_their_sign() {
        let json = |value: &dyn erased::Value| value.to_json();
        assert_eq!(json(&Saturated(f64::NAN)), "1.7976931348623157e+308");
        assert_eq!(
            json(&Saturated(f64::NEG_INFINITY)),
            "-1.7976931348623157e+308"
        );
        assert_eq!(
            json(&Saturated(Some(f64::INFINITY))),
            "1.7976931348623157e+308"
        );
        assert_eq!(json(&Saturated(None::<f64>)), "null");
        assert_eq!(
            json(&Saturated([1.5, f64::NAN])),
            "[1.5,1.7976931348623157e+308]"
        );
    }

    /// Serializes any of the test's values to a JSON string.
    mod erased {
        pub(super) trait Value {
            fn to_json(&self) -> String;
        }
        impl<T: serde::Serialize> Value for T {
            fn to_json(&self) -> String {
                serde_json::to_string(self).unwrap()
            }
        }
    }
}
