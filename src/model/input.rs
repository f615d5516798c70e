//! The grasp problem as a client sends it, before validation: the `*Input` types, which
//! mirror the JSON (see `api/openapi.yaml`) and become a [`super::Problem`] only through
//! [`super::Problem::from_input`].

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

/// A grasp problem as it arrives in JSON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProblemInput {
    #[serde(deserialize_with = "crate::parse::objects")]
    pub contacts: Vec<ContactInput>,
    #[serde(deserialize_with = "crate::parse::object")]
    pub load: LoadInput,
}

/// One finger's contact as it arrives in JSON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactInput {
    pub position: Vec<f64>,
    pub normal: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<Vec<f64>>,
    pub friction: FrictionInput,
    /// The soft finger's torsional friction `gamma` (a length, >= 0): the contact also
    /// applies a moment about its normal, `|tau_n| <= gamma r_n` in the elliptic
    /// soft-finger cone. Absent (or 0): a point contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torsional_friction: Option<f64>,
    /// The most normal force the finger can apply (> 0): `r_n <= max_normal_force`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_normal_force: Option<f64>,
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_object",
        skip_serializing_if = "Option::is_none"
    )]
    pub joints: Option<JointsInput>,
}

/// `mu`, or `[mu_1, mu_2]` along the two principal friction axes (eq. 4); the number 0
/// is a frictionless contact.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(untagged)]
pub enum FrictionInput {
    Isotropic(f64),
    Orthotropic(Vec<f64>),
}

/// By hand rather than `untagged`: serde's untagged enums answer anything else with
/// "data did not match any variant of untagged enum FrictionInput", and lose the path
/// of a bad entry (`friction[1]`).
impl<'de> Deserialize<'de> for FrictionInput {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(FrictionVisitor)
    }
}

struct FrictionVisitor;

impl<'de> Visitor<'de> for FrictionVisitor {
    type Value = FrictionInput;

    fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str("mu as a number, or a pair [mu_1, mu_2]")
    }

    fn visit_f64<E: de::Error>(self, mu: f64) -> Result<FrictionInput, E> {
        Ok(FrictionInput::Isotropic(mu))
    }

    fn visit_u64<E: de::Error>(self, mu: u64) -> Result<FrictionInput, E> {
        Ok(FrictionInput::Isotropic(mu as f64))
    }

    fn visit_i64<E: de::Error>(self, mu: i64) -> Result<FrictionInput, E> {
        // Refused by validation (`must be > 0`), with the path.
        Ok(FrictionInput::Isotropic(mu as f64))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FrictionInput, A::Error> {
        let mut values = Vec::new();
        while let Some(value) = seq.next_element::<f64>()? {
            values.push(value);
        }
        Ok(FrictionInput::Orthotropic(values))
    }
}

/// A finger's joint torque limits (eq. 2) as it arrives in JSON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointsInput {
    /// Rows of the fingertip Jacobian: 3 (translational) or 6 (the first three are used,
    /// the paper's `H J`), each with one entry per joint.
    pub jacobian: Vec<Vec<f64>>,
    pub torque_min: Vec<f64>,
    pub torque_max: Vec<f64>,
}

/// The external wrench on the object, as it arrives in JSON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoadInput {
    pub force: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
}
