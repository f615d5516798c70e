//! The grasp matrix `G` of eq. 1 and the joint-torque rows of eq. 2, both acting on the
//! stacked local contact forces `r = (r_1, ..., r_n)`, `r_i = (r_n, r_t1, r_t2)`.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::model::{Contact, Problem};
use crate::scale::Frame;

/// The 3 x 3 rotation whose columns are a contact's frame `(normal, tangent, bitangent)`:
/// it maps local components to the world force.
pub fn contact_frame(contact: &Contact) -> Matrix3<f64> {
    Matrix3::from_columns(&[contact.normal(), contact.tangent(), contact.bitangent()])
}

/// The 6 x 3n grasp matrix: `G r` is the wrench (force; moment about the origin) the
/// contact forces exert on the object.
pub fn grasp_matrix(problem: &Problem) -> DMatrix<f64> {
    let contacts = problem.contacts();
    let mut matrix = DMatrix::zeros(6, 3 * contacts.len());
    for (index, contact) in contacts.iter().enumerate() {
        let frame = contact_frame(contact);
        let moment_arm = contact.position().cross_matrix() * frame;
        matrix
            .fixed_view_mut::<3, 3>(0, 3 * index)
            .copy_from(&frame);
        matrix
            .fixed_view_mut::<3, 3>(3, 3 * index)
            .copy_from(&moment_arm);
    }
    matrix
}

/// The 6 x 3n grasp matrix in `frame`'s units: `G r` is the wrench the local forces exert,
/// the force rows as they are and the moment rows about the frame's centre over its
/// length. A problem and its translation have the same matrix to round-off (about the
/// origin, a grasp far from it has moment rows dominated by the offset).
pub fn framed_grasp_matrix(problem: &Problem, frame: &Frame) -> DMatrix<f64> {
    let contacts = problem.contacts();
    let mut matrix = DMatrix::zeros(6, 3 * contacts.len());
    for (index, contact) in contacts.iter().enumerate() {
        let axes = contact_frame(contact);
        let moment_arm = frame.arm(&contact.position()).cross_matrix() * axes;
        matrix.fixed_view_mut::<3, 3>(0, 3 * index).copy_from(&axes);
        matrix
            .fixed_view_mut::<3, 3>(3, 3 * index)
            .copy_from(&moment_arm);
    }
    matrix
}

/// One finger's joint-torque map `J^T R`: k x 3, from local contact force to joint torques.
pub fn torque_map(contact: &Contact) -> Option<DMatrix<f64>> {
    let joints = contact.joints()?;
    // Column by column: the torques of a unit force along each axis of the frame.
    let axes = [contact.normal(), contact.tangent(), contact.bitangent()];
    let columns = axes.map(|axis| joints.torques(&axis));
    Some(DMatrix::from_columns(&columns))
}

/// One joint-torque limit (eq. 2) as a row over its contact's local force `r_i`, scaled
/// to unit length so that fingers with very different Jacobians weigh alike:
/// `lower <= row . r_i <= upper`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueRow {
    pub contact: usize,
    pub row: [f64; 3],
    pub lower: f64,
    pub upper: f64,
}

/// Every finger's joint-torque limits as unit-length rows, in contact then joint order.
pub fn unit_torque_rows(problem: &Problem) -> Vec<TorqueRow> {
    let mut rows = Vec::new();
    for (index, contact) in problem.contacts().iter().enumerate() {
        let (Some(map), Some(joints)) = (torque_map(contact), contact.joints()) else {
            continue;
        };
        for joint in 0..map.nrows() {
            let length = map.row(joint).norm();
            // A zero Jacobian column makes a joint torque identically zero: its row stays
            // zero, and its limits either hold for every force (tau_min <= 0 <= tau_max)
            // or for none.
            let scale = if length > 0.0 { length } else { 1.0 };
            rows.push(TorqueRow {
                contact: index,
                row: [0, 1, 2].map(|axis| map[(joint, axis)] / scale),
                lower: joints.torque_min()[joint] / scale,
                upper: joints.torque_max()[joint] / scale,
            });
        }
    }
    rows
}

/// The wrench the world forces `forces` exert on the object.
pub fn wrench_of(problem: &Problem, forces: &[Vector3<f64>]) -> [f64; 6] {
    let mut force = Vector3::zeros();
    let mut moment = Vector3::zeros();
    for (contact, world_force) in problem.contacts().iter().zip(forces) {
        force += world_force;
        moment += contact.position().cross(world_force);
    }
    [force.x, force.y, force.z, moment.x, moment.y, moment.z]
}
