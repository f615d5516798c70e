//! `deserialize_with` parsers for the fields whose JSON serde's derives read too
//! narrowly or describe in Rust's words: whole numbers (which JSON Schema, and Python's
//! `json.dumps(1e9)`, also write as `1e9` or `1000.0`), names (`"exact"`), and the
//! friction model (`"cone"` or `{"pyramid": M}`). Their expectations are phrased for the
//! client ("a whole number >= 0", `one of "exact", "ep"`), and `super::wording` turns
//! serde's "expected ...; got ..." around them into the API's form.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, Deserializer, MapAccess, Unexpected, Visitor};
use serde::{Deserialize, de::value::StrDeserializer};

use crate::ep::settings::{Encoding, StepSize};
use crate::method::{FrictionModel, Method, Objective};

/// The unsigned integer types a whole-number field holds.
pub(crate) trait Count: Sized + Copy {
    const MAX: u64;
    fn from_u64(value: u64) -> Self;
}

impl Count for u64 {
    const MAX: u64 = u64::MAX;
    fn from_u64(value: u64) -> u64 {
        value
    }
}

impl Count for u32 {
    const MAX: u64 = u32::MAX as u64;
    fn from_u64(value: u64) -> u32 {
        // In range: the visitor checks against `MAX` first.
        u32::try_from(value).unwrap_or(u32::MAX)
    }
}

impl Count for usize {
    const MAX: u64 = if usize::BITS >= 64 {
        u64::MAX
    } else {
        usize::MAX as u64
    };
    fn from_u64(value: u64) -> usize {
        usize::try_from(value).unwrap_or(usize::MAX)
    }
}

/// 2^64: the first f64 above every u64.
const TWO_TO_THE_64: f64 = 18_446_744_073_709_551_616.0;

/// A whole number >= 0 within `T`'s range, written as an integer or as an integral
/// float (`1e9`, `1000.0`).
pub(crate) struct Whole<T>(pub T);

impl<'de, T: Count> Deserialize<'de> for Whole<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer
            .deserialize_any(WholeVisitor(PhantomData))
            .map(Whole)
    }
}

struct WholeVisitor<T>(PhantomData<T>);

impl<T: Count> WholeVisitor<T> {
    fn in_range<E: de::Error>(&self, value: u64, unexpected: Unexpected) -> Result<T, E> {
        if value > T::MAX {
            return Err(E::custom(format!(
                "expected a whole number at most {}; got {}",
                T::MAX,
                describe(unexpected)
            )));
        }
        Ok(T::from_u64(value))
    }
}

impl<'de, T: Count> Visitor<'de> for WholeVisitor<T> {
    type Value = T;

    fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str("a whole number >= 0")
    }

    fn visit_u64<E: de::Error>(self, value: u64) -> Result<T, E> {
        self.in_range(value, Unexpected::Unsigned(value))
    }

    fn visit_i64<E: de::Error>(self, value: i64) -> Result<T, E> {
        match u64::try_from(value) {
            Ok(value) => self.in_range(value, Unexpected::Unsigned(value)),
            Err(_) => Err(E::invalid_value(Unexpected::Signed(value), &self)),
        }
    }

    fn visit_f64<E: de::Error>(self, value: f64) -> Result<T, E> {
        if value.fract() != 0.0 || value < 0.0 || !value.is_finite() {
            return Err(E::invalid_value(Unexpected::Float(value), &self));
        }
        if value >= TWO_TO_THE_64 {
            return Err(E::custom(format!(
                "expected a whole number at most {}; got {}",
                T::MAX,
                describe(Unexpected::Float(value))
            )));
        }
        // Integral and in range: the conversion is exact.
        self.in_range(value as u64, Unexpected::Float(value))
    }
}

/// A number as a message repeats it: `1e30`, not its 31 digits.
fn describe(unexpected: Unexpected) -> String {
    match unexpected {
        Unexpected::Float(value) if value.abs() >= 1e16 => format!("{value:e}"),
        Unexpected::Float(value) => value.to_string(),
        Unexpected::Unsigned(value) => value.to_string(),
        Unexpected::Signed(value) => value.to_string(),
        other => other.to_string(),
    }
}

/// `deserialize_with` for an optional whole-number field: a whole number, or null
/// (absent).
pub(crate) fn optional_count<'de, D: Deserializer<'de>, T: Count>(
    deserializer: D,
) -> Result<Option<T>, D::Error> {
    Option::<Whole<T>>::deserialize(deserializer).map(|value| value.map(|Whole(value)| value))
}

/// An enum sent as one of its names (a JSON string).
pub(crate) trait Names: Sized {
    /// Every name, as the wire spells it.
    const NAMES: &'static [&'static str];
    fn from_name<E: de::Error>(name: &str) -> Result<Self, E>;
}

/// Implements [`Names`] through the enum's serde names, which a test checks against
/// `NAMES`.
macro_rules! names {
    ($type:ty: $($name:literal),+) => {
        impl Names for $type {
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn from_name<E: de::Error>(name: &str) -> Result<Self, E> {
                <$type>::deserialize(StrDeserializer::<E>::new(name))
            }
        }
    };
}

names!(Method: "exact", "ep");
names!(Objective: "total", "normal");
names!(Encoding: "normal", "null_space", "dual");
names!(StepSize: "fitness", "self_adaptive");

/// A name of `T`.
pub(crate) struct Name<T>(pub T);

impl<'de, T: Names> Deserialize<'de> for Name<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer
            .deserialize_any(NameVisitor(PhantomData))
            .map(Name)
    }
}

struct NameVisitor<T>(PhantomData<T>);

impl<'de, T: Names> Visitor<'de> for NameVisitor<T> {
    type Value = T;

    fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str("one of ")?;
        for (index, name) in T::NAMES.iter().enumerate() {
            if index > 0 {
                formatter.write_str(", ")?;
            }
            write!(formatter, "\"{name}\"")?;
        }
        Ok(())
    }

    fn visit_str<E: de::Error>(self, name: &str) -> Result<T, E> {
        if !T::NAMES.contains(&name) {
            return Err(E::invalid_value(Unexpected::Str(name), &self));
        }
        T::from_name(name)
    }
}

/// `deserialize_with` for an optional name field: one of the names, or null (absent).
pub(crate) fn optional_name<'de, D: Deserializer<'de>, T: Names>(
    deserializer: D,
) -> Result<Option<T>, D::Error> {
    Option::<Name<T>>::deserialize(deserializer).map(|value| value.map(|Name(value)| value))
}

/// The friction model: `"cone"` or `{"pyramid": M}`, M a whole number.
struct FrictionModelWire(FrictionModel);

impl<'de> Deserialize<'de> for FrictionModelWire {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer
            .deserialize_any(FrictionModelVisitor)
            .map(FrictionModelWire)
    }
}

struct FrictionModelVisitor;

impl<'de> Visitor<'de> for FrictionModelVisitor {
    type Value = FrictionModel;

    fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str("\"cone\" or {\"pyramid\": M}")
    }

    fn visit_str<E: de::Error>(self, name: &str) -> Result<FrictionModel, E> {
        match name {
            "cone" => Ok(FrictionModel::Cone),
            _ => Err(E::invalid_value(Unexpected::Str(name), &self)),
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FrictionModel, A::Error> {
        let only_pyramid = || {
            de::Error::custom("expected {\"pyramid\": M}: an object with the one key \"pyramid\"")
        };
        match map.next_key::<String>()?.as_deref() {
            Some("pyramid") => {}
            _ => return Err(only_pyramid()),
        }
        let Whole(sides) = map.next_value::<Whole<u32>>()?;
        if map.next_key::<String>()?.is_some() {
            return Err(only_pyramid());
        }
        Ok(FrictionModel::Pyramid(sides))
    }
}

/// `deserialize_with` for the optional friction model.
pub(crate) fn optional_friction_model<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<FrictionModel>, D::Error> {
    Option::<FrictionModelWire>::deserialize(deserializer)
        .map(|value| value.map(|FrictionModelWire(model)| model))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// serde's own list of `T`'s names, from its error for a name it does not know.
    fn serde_names<T: for<'de> Deserialize<'de>>() -> Vec<String> {
        let error = serde_json::from_str::<T>("\"?\"")
            .err()
            .expect("no name is ?")
            .to_string();
        let list = error
            .split_once("expected ")
            .map(|(_, list)| list)
            .unwrap_or_default();
        list.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_owned)
            .collect()
    }

    fn names_match<T: Names + for<'de> Deserialize<'de>>() {
        assert_eq!(serde_names::<T>(), T::NAMES, "NAMES drifted from serde's");
        for name in T::NAMES {
            assert!(T::from_name::<serde_json::Error>(name).is_ok(), "{name}");
        }
    }

    #[test]
    fn every_enums_names_are_its_serde_names() {
        names_match::<Method>();
        names_match::<Objective>();
        names_match::<Encoding>();
        names_match::<StepSize>();
    }
}
