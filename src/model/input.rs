//! The grasp problem as a client sends it, before validation: the `*Input` types, which
//! mirror the JSON (see `api/openapi.yaml`) and become a [`super::Problem`] only through
//! [`super::Problem::from_input`].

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
    #[serde(
        default,
        deserialize_with = "crate::parse::optional_object",
        skip_serializing_if = "Option::is_none"
    )]
    pub joints: Option<JointsInput>,
}

/// `mu`, or `[mu_1, mu_2]` along the two principal friction axes (eq. 4).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum FrictionInput {
    Isotropic(f64),
    Orthotropic(Vec<f64>),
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
