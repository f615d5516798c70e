//! The grasp problem: the validated [`Problem`] every solver works on, and the one way
//! to it from the JSON a client sends (the `*Input` types, in `model/input.rs`).
//!
//! Parsing and validation happen once, here, at the edge. A [`Problem`] cannot hold a
//! NaN, an infinity, a zero normal, a tangent parallel to its normal, a negative
//! friction coefficient (0 only as the frictionless number), torsional friction on a
//! frictionless contact, a non-positive force limit, crossed torque limits or a Jacobian of the wrong shape: the
//! fields are private and the only way in is [`Problem::from_input`]. Every error names
//! the offending field by its JSON path (`contacts[2].normal`).

mod input;

use nalgebra::{DMatrix, DVector, Vector3};

pub use self::input::{ContactInput, FrictionInput, JointsInput, LoadInput, ProblemInput};
use crate::error::InputError;

/// The most contacts a problem may have. The exact solver handles far more; this bounds
/// what one request can make the service spend.
pub const MAX_CONTACTS: usize = 256;
/// The most joints one finger may have.
pub const MAX_JOINTS_PER_FINGER: usize = 32;
/// A tangent whose component orthogonal to the normal is shorter than this fraction of
/// its length is treated as parallel to the normal.
const PARALLEL_TANGENT_RATIO: f64 = 1e-6;

/// Friction coefficients along a contact's two principal tangent axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    mu: [f64; 2],
}

impl Friction {
    /// The coefficient along principal axis 1 and 2.
    pub fn mu(&self) -> [f64; 2] {
        self.mu
    }

    pub fn is_isotropic(&self) -> bool {
        self.mu[0] == self.mu[1]
    }

    /// Whether the contact is frictionless (`"friction": 0`): its tangential force is 0.
    /// Validation admits 0 only for both coefficients at once, so one test suffices.
    pub fn is_frictionless(&self) -> bool {
        self.mu[0] == 0.0
    }
}

/// A finger's joint torque limits: `torque_min <= J^T f <= torque_max` (eq. 2), `J` the
/// 3 x k translational Jacobian in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Joints {
    jacobian: DMatrix<f64>,
    torque_min: DVector<f64>,
    torque_max: DVector<f64>,
}

impl Joints {
    /// The 3 x k translational Jacobian.
    pub fn jacobian(&self) -> &DMatrix<f64> {
        &self.jacobian
    }
    pub fn torque_min(&self) -> &DVector<f64> {
        &self.torque_min
    }
    pub fn torque_max(&self) -> &DVector<f64> {
        &self.torque_max
    }
    pub fn joint_count(&self) -> usize {
        self.jacobian.ncols()
    }
    /// The joint torques `J^T f` a world force `f` at the fingertip causes (eq. 2).
    pub fn torques(&self, world_force: &Vector3<f64>) -> DVector<f64> {
        joint_torques(&self.jacobian, world_force)
    }
}

/// The joint torques `J^T f` of a world force through a 3 x k Jacobian: the one place
/// eq. 2's product is computed, for validated fingers ([`Joints::torques`]) and for the
/// generator's raw ones alike. Entries overflow to infinities or NaN (inf - inf) for
/// extreme inputs; callers that judge them say what that means.
pub fn joint_torques(jacobian: &DMatrix<f64>, world_force: &Vector3<f64>) -> DVector<f64> {
    jacobian.transpose() * world_force
}

/// One validated contact with its orthonormal frame `(normal, tangent, bitangent)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    position: Vector3<f64>,
    normal: Vector3<f64>,
    tangent: Vector3<f64>,
    bitangent: Vector3<f64>,
    friction: Friction,
    /// The soft finger's torsional friction `gamma` (a length; 0: a point contact).
    torsional_friction: f64,
    /// The bound `r_n <= F` on the normal force, if any.
    max_normal_force: Option<f64>,
    joints: Option<Joints>,
}

impl Contact {
    pub fn position(&self) -> Vector3<f64> {
        self.position
    }
    /// The unit inward normal: the direction the finger pushes.
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }
    /// The unit first principal friction axis, orthogonal to the normal.
    pub fn tangent(&self) -> Vector3<f64> {
        self.tangent
    }
    /// The second principal friction axis, `normal x tangent`.
    pub fn bitangent(&self) -> Vector3<f64> {
        self.bitangent
    }
    pub fn friction(&self) -> Friction {
        self.friction
    }
    /// The torsional friction `gamma` of a soft finger, a length: the contact's moment
    /// about its normal obeys `sqrt((r_t1/mu_1)^2 + (r_t2/mu_2)^2 + (tau_n/gamma)^2) <= r_n`.
    /// 0 for a point contact (and always for a frictionless one).
    pub fn torsional_friction(&self) -> f64 {
        self.torsional_friction
    }
    /// Whether the contact is a soft finger: it also applies a torsion `tau_n`.
    pub fn is_soft(&self) -> bool {
        self.torsional_friction > 0.0
    }
    /// The bound `F` of `r_n <= F`, if the contact has one.
    pub fn max_normal_force(&self) -> Option<f64> {
        self.max_normal_force
    }
    pub fn joints(&self) -> Option<&Joints> {
        self.joints.as_ref()
    }
    /// The world force of local components `(r_n, r_t1, r_t2)`.
    pub fn world_force(&self, local: [f64; 3]) -> Vector3<f64> {
        self.normal * local[0] + self.tangent * local[1] + self.bitangent * local[2]
    }
    /// The local components `(r_n, r_t1, r_t2)` of a world force.
    pub fn local_force(&self, world: &Vector3<f64>) -> [f64; 3] {
        [
            self.normal.dot(world),
            self.tangent.dot(world),
            self.bitangent.dot(world),
        ]
    }
}

/// The external wrench acting on the object: `force` applied at `point`, plus a pure
/// `torque`; moments are about the object origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load {
    force: Vector3<f64>,
    torque: Vector3<f64>,
    point: Vector3<f64>,
}

impl Load {
    pub fn force(&self) -> Vector3<f64> {
        self.force
    }
    pub fn torque(&self) -> Vector3<f64> {
        self.torque
    }
    pub fn point(&self) -> Vector3<f64> {
        self.point
    }

    /// The wrench `w` the contact forces must produce: `G r = w` cancels the load, so
    /// `w = -(force, point x force + torque)`. This is the paper's `P` in eq. 1.
    pub fn balancing_wrench(&self) -> [f64; 6] {
        let moment = self.point.cross(&self.force) + self.torque;
        [
            -self.force.x,
            -self.force.y,
            -self.force.z,
            -moment.x,
            -moment.y,
            -moment.z,
        ]
    }

    /// Validates a load; `path` prefixes every error (`load`, or `` for a bare load body).
    pub fn from_input(input: &LoadInput, path: &str) -> Result<Load, InputError> {
        Load::from_input_at(input, &FieldPath::Text(path))
    }

    fn from_input_at(input: &LoadInput, path: &FieldPath<'_>) -> Result<Load, InputError> {
        let at = |field: &'static str| FieldPath::Field(path, field);
        let force = vector3(&input.force, &at("force"))?;
        let torque = match &input.torque {
            Some(values) => vector3(values, &at("torque"))?,
            None => Vector3::zeros(),
        };
        let point = match &input.point {
            Some(values) => vector3(values, &at("point"))?,
            None => Vector3::zeros(),
        };
        let load = Load {
            force,
            torque,
            point,
        };
        if load.balancing_wrench().iter().any(|w| !w.is_finite()) {
            return Err(InputError::new(
                at("point").render(),
                "is too far out: the load's moment about the origin (point x force + torque) \
                 is beyond the range of a double-precision number",
            ));
        }
        Ok(load)
    }

    /// This load times `factor` (force and torque; the point stays): `None` when a
    /// component or the balancing wrench is not finite then.
    pub fn scaled(&self, factor: f64) -> Option<Load> {
        let load = Load {
            force: self.force * factor,
            torque: self.torque * factor,
            point: self.point,
        };
        load.balancing_wrench()
            .iter()
            .all(|w| w.is_finite())
            .then_some(load)
    }

    /// A force `force` at `point`, with no pure torque: `None` when a component is not
    /// finite or the balancing wrench is not.
    pub fn force_at(force: Vector3<f64>, point: Vector3<f64>) -> Option<Load> {
        Load::of(force, Vector3::zeros(), point)
    }

    /// A pure torque `torque`: `None` when a component is not finite.
    pub fn pure_torque(torque: Vector3<f64>) -> Option<Load> {
        Load::of(Vector3::zeros(), torque, Vector3::zeros())
    }

    fn of(force: Vector3<f64>, torque: Vector3<f64>, point: Vector3<f64>) -> Option<Load> {
        let load = Load {
            force,
            torque,
            point,
        };
        let finite = [force, torque, point]
            .iter()
            .all(|vector| vector.iter().all(|value| value.is_finite()));
        (finite && load.balancing_wrench().iter().all(|w| w.is_finite())).then_some(load)
    }

    /// Whether the load is zero: no force and no torque.
    pub fn is_zero(&self) -> bool {
        self.balancing_wrench().iter().all(|&w| w == 0.0)
    }

    /// The JSON form of this load.
    pub fn to_input(&self) -> LoadInput {
        LoadInput {
            force: self.force.iter().copied().collect(),
            torque: Some(self.torque.iter().copied().collect()),
            point: Some(self.point.iter().copied().collect()),
        }
    }
}

/// A validated grasp problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    contacts: Vec<Contact>,
    load: Load,
}

impl Problem {
    /// Validates a problem; `max_contacts` is the caller's limit (at most [`MAX_CONTACTS`]
    /// makes sense for the library; the server passes its configured one).
    pub fn from_input(input: &ProblemInput, max_contacts: usize) -> Result<Problem, InputError> {
        Self::from_input_at(input, max_contacts, "")
    }

    /// As [`Problem::from_input`], with every error path prefixed by `path`
    /// (`problem` when the problem is nested in a request).
    pub fn from_input_at(
        input: &ProblemInput,
        max_contacts: usize,
        path: &str,
    ) -> Result<Problem, InputError> {
        // Each path is written out only when an error names it.
        let root = FieldPath::Text(path);
        let contacts_path = FieldPath::Field(&root, "contacts");
        if input.contacts.is_empty() {
            return Err(InputError::new(
                contacts_path.render(),
                "must hold at least one contact",
            ));
        }
        if input.contacts.len() > max_contacts {
            return Err(InputError::new(
                contacts_path.render(),
                format!(
                    "holds {} contacts; at most {max_contacts} are allowed",
                    input.contacts.len()
                ),
            ));
        }
        let contacts = input
            .contacts
            .iter()
            .enumerate()
            .map(|(index, contact)| {
                Contact::from_input(contact, &FieldPath::Index(&contacts_path, index))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let load = Load::from_input_at(&input.load, &FieldPath::Field(&root, "load"))?;
        Ok(Problem { contacts, load })
    }

    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }
    pub fn load(&self) -> &Load {
        &self.load
    }
    /// The same grasp under another load.
    pub fn with_load(&self, load: Load) -> Problem {
        Problem {
            contacts: self.contacts.clone(),
            load,
        }
    }
    /// The same grasp with every finger's joint-torque limits removed (force closure
    /// ignores them).
    pub fn without_joints(&self) -> Problem {
        Problem {
            contacts: self
                .contacts
                .iter()
                .map(|contact| Contact {
                    joints: None,
                    ..contact.clone()
                })
                .collect(),
            load: self.load,
        }
    }

    /// The same grasp with every friction coefficient times `factor`: `None` unless
    /// every scaled coefficient is a finite number > 0, as validation demands. A
    /// frictionless contact stays frictionless; a soft finger's torsional friction
    /// `gamma` scales with its `mu` (the torsional limit is friction of the same patch:
    /// the friction margin's factor applies to it too, docs/quality.md).
    pub fn with_friction_scaled(&self, factor: f64) -> Option<Problem> {
        let contacts = self
            .contacts
            .iter()
            .map(|contact| {
                if contact.friction.is_frictionless() {
                    return Some(contact.clone());
                }
                // A soft finger's torsional friction is friction too: it scales alike.
                let mu = contact.friction.mu.map(|mu| mu * factor);
                let torsional_friction = contact.torsional_friction * factor;
                (mu.iter().all(|mu| mu.is_finite() && *mu > 0.0) && torsional_friction.is_finite())
                    .then(|| Contact {
                        friction: Friction { mu },
                        torsional_friction,
                        ..contact.clone()
                    })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Problem {
            contacts,
            load: self.load,
        })
    }

    /// Whether zero contact forces satisfy every joint-torque limit
    /// (`tau_min <= 0 <= tau_max` for every joint): always so without limits.
    pub fn limits_allow_zero_force(&self) -> bool {
        self.contacts
            .iter()
            .filter_map(Contact::joints)
            .all(|joints| {
                joints.torque_min.iter().all(|&min| min <= 0.0)
                    && joints.torque_max.iter().all(|&max| max >= 0.0)
            })
    }

    /// Whether any contact is soft, frictionless or force-limited: a law beyond the
    /// paper's point contact with friction.
    pub fn has_extended_contacts(&self) -> bool {
        self.contacts.iter().any(|contact| {
            contact.is_soft()
                || contact.friction.is_frictionless()
                || contact.max_normal_force.is_some()
        })
    }

    /// Total number of joint-torque limit pairs over all fingers.
    pub fn joint_count(&self) -> usize {
        self.contacts
            .iter()
            .filter_map(Contact::joints)
            .map(Joints::joint_count)
            .sum()
    }
}

impl Contact {
    fn from_input(input: &ContactInput, path: &FieldPath<'_>) -> Result<Contact, InputError> {
        let at = |field: &'static str| FieldPath::Field(path, field);
        let position = vector3(&input.position, &at("position"))?;
        let normal = unit_vector(&input.normal, &at("normal"))?;
        let friction = friction(&input.friction, &at("friction"))?;
        let torsional_friction = match input.torsional_friction {
            None => 0.0,
            Some(gamma) if !(gamma.is_finite() && gamma >= 0.0) => {
                return Err(InputError::new(
                    at("torsional_friction").render(),
                    "must be a finite number >= 0 (a length; 0 is a point contact)",
                ));
            }
            Some(gamma) if gamma > 0.0 && friction.is_frictionless() => {
                return Err(InputError::new(
                    at("torsional_friction").render(),
                    "must be 0 on a frictionless contact (friction 0): a contact without \
                     friction resists no twist either",
                ));
            }
            Some(gamma) => gamma,
        };
        let max_normal_force = match input.max_normal_force {
            None => None,
            Some(limit) if limit.is_finite() && limit > 0.0 => Some(limit),
            Some(_) => {
                return Err(InputError::new(
                    at("max_normal_force").render(),
                    "must be a finite number > 0",
                ));
            }
        };
        let tangent = match &input.tangent {
            Some(values) => {
                let raw = unit_vector(values, &at("tangent"))?;
                let orthogonal = raw - normal * normal.dot(&raw);
                if orthogonal.norm() < PARALLEL_TANGENT_RATIO {
                    return Err(InputError::new(
                        at("tangent").render(),
                        "must not be parallel to the normal",
                    ));
                }
                orthogonal.normalize()
            }
            None if !friction.is_isotropic() => {
                return Err(InputError::new(
                    at("tangent").render(),
                    "is required when friction is orthotropic",
                ));
            }
            None => default_tangent(&normal),
        };
        let bitangent = normal.cross(&tangent);
        let joints = match &input.joints {
            Some(joints) => Some(joints_from_input(joints, &at("joints"))?),
            None => None,
        };
        Ok(Contact {
            position,
            normal,
            tangent,
            bitangent,
            friction,
            torsional_friction,
            max_normal_force,
            joints,
        })
    }
}

/// The tangent used when a client gives none: the world axis least aligned with the
/// normal (the first such axis on a tie, in x, y, z order) with its normal component
/// removed. Deterministic, and far from parallel to the normal by construction.
pub fn default_tangent(normal: &Vector3<f64>) -> Vector3<f64> {
    let mut axis = 0;
    for candidate in 1..3 {
        if normal[candidate].abs() < normal[axis].abs() {
            axis = candidate;
        }
    }
    let mut world_axis = Vector3::zeros();
    world_axis[axis] = 1.0;
    (world_axis - normal * normal[axis]).normalize()
}

fn friction(input: &FrictionInput, path: &FieldPath<'_>) -> Result<Friction, InputError> {
    let coefficient = |value: f64, path: &FieldPath<'_>| {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(InputError::new(
                path.render(),
                "must be a finite number > 0",
            ))
        }
    };
    let mu = match input {
        // The number 0 is a frictionless contact; a pair keeps both coefficients > 0
        // (one frictionless axis is no contact law the API states).
        FrictionInput::Isotropic(mu) if *mu == 0.0 => [0.0, 0.0],
        FrictionInput::Isotropic(mu) => {
            let mu = if mu.is_finite() && *mu > 0.0 {
                *mu
            } else {
                return Err(InputError::new(
                    path.render(),
                    "must be a finite number >= 0 (0 is a frictionless contact)",
                ));
            };
            [mu, mu]
        }
        FrictionInput::Orthotropic(values) => {
            if values.len() != 2 {
                return Err(InputError::new(
                    path.render(),
                    format!(
                        "must be a number or [mu_1, mu_2]; got {} values",
                        values.len()
                    ),
                ));
            }
            [
                coefficient(values[0], &FieldPath::Index(path, 0))?,
                coefficient(values[1], &FieldPath::Index(path, 1))?,
            ]
        }
    };
    Ok(Friction { mu })
}

fn joints_from_input(input: &JointsInput, path: &FieldPath<'_>) -> Result<Joints, InputError> {
    let at = |field: &'static str| FieldPath::Field(path, field);
    let jacobian_path = at("jacobian");
    let rows = input.jacobian.len();
    if rows != 3 && rows != 6 {
        return Err(InputError::new(
            jacobian_path.render(),
            format!("must have 3 rows (or 6, of which the first 3 are used); got {rows}"),
        ));
    }
    let joint_count = input.jacobian[0].len();
    if joint_count == 0 || joint_count > MAX_JOINTS_PER_FINGER {
        return Err(InputError::new(
            FieldPath::Index(&jacobian_path, 0).render(),
            format!("must have between 1 and {MAX_JOINTS_PER_FINGER} columns; got {joint_count}"),
        ));
    }
    for (row_index, row) in input.jacobian.iter().enumerate() {
        let row_path = FieldPath::Index(&jacobian_path, row_index);
        if row.len() != joint_count {
            return Err(InputError::new(
                row_path.render(),
                format!(
                    "has {} columns but row 0 has {joint_count}: every row needs one entry per joint",
                    row.len()
                ),
            ));
        }
        finite_entries(row, &row_path)?;
    }
    let jacobian = DMatrix::from_fn(3, joint_count, |row, column| input.jacobian[row][column]);
    let limit = |values: &[f64], field: &'static str| -> Result<DVector<f64>, InputError> {
        if values.len() != joint_count {
            return Err(InputError::new(
                at(field).render(),
                format!(
                    "must have one entry per joint ({joint_count}); got {}",
                    values.len()
                ),
            ));
        }
        finite_entries(values, &at(field))?;
        Ok(DVector::from_column_slice(values))
    };
    let torque_min = limit(&input.torque_min, "torque_min")?;
    let torque_max = limit(&input.torque_max, "torque_max")?;
    for joint in 0..joint_count {
        if torque_min[joint] > torque_max[joint] {
            return Err(InputError::new(
                FieldPath::Index(&at("torque_min"), joint).render(),
                format!(
                    "must not exceed torque_max[{joint}] ({} > {})",
                    torque_min[joint], torque_max[joint]
                ),
            ));
        }
    }
    Ok(Joints {
        jacobian,
        torque_min,
        torque_max,
    })
}

fn finite_entries(values: &[f64], path: &FieldPath<'_>) -> Result<(), InputError> {
    match values.iter().position(|value| !value.is_finite()) {
        Some(index) => Err(InputError::new(
            FieldPath::Index(path, index).render(),
            "must be a finite number",
        )),
        None => Ok(()),
    }
}

fn vector3(values: &[f64], path: &FieldPath<'_>) -> Result<Vector3<f64>, InputError> {
    if values.len() != 3 {
        return Err(InputError::new(
            path.render(),
            format!("must be a finite 3-vector; got {} values", values.len()),
        ));
    }
    finite_entries(values, path)?;
    Ok(Vector3::new(values[0], values[1], values[2]))
}

fn unit_vector(values: &[f64], path: &FieldPath<'_>) -> Result<Vector3<f64>, InputError> {
    let vector = vector3(values, path)
        .map_err(|_| InputError::new(path.render(), "must be a non-zero finite 3-vector"))?;
    // Scale by the largest entry first so that tiny and huge vectors normalise without
    // underflow or overflow.
    let largest = vector.amax();
    if largest == 0.0 || !largest.is_normal() {
        return Err(InputError::new(
            path.render(),
            "must be a non-zero finite 3-vector",
        ));
    }
    let scaled = vector / largest;
    Ok(scaled / scaled.norm())
}

/// A field's path in the request (`contacts[2].joints.jacobian[1]`), written out only
/// when an error names it: a valid problem's fields are checked without building a
/// string for each (measured: 8% of a 4-contact candidate's scoring went to those).
#[derive(Debug, Clone, Copy)]
enum FieldPath<'a> {
    /// A path already written (empty at the top level).
    Text(&'a str),
    /// `parent.field` (`field` alone under an empty parent, as [`join_path`]).
    Field(&'a FieldPath<'a>, &'static str),
    /// `parent[index]`.
    Index(&'a FieldPath<'a>, usize),
}

impl FieldPath<'_> {
    fn render(&self) -> String {
        match self {
            FieldPath::Text(text) => (*text).to_owned(),
            FieldPath::Field(parent, field) => join_path(&parent.render(), field),
            FieldPath::Index(parent, index) => format!("{}[{index}]", parent.render()),
        }
    }
}

pub(crate) fn join_path(prefix: &str, field: &str) -> String {
    if prefix.is_empty() {
        field.to_owned()
    } else {
        format!("{prefix}.{field}")
    }
}
