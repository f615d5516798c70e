//! The KKT check of an exact answer's certificate, written out on dense matrices from
//! the solver's duals, independently of every solver: tests/core/exact.rs and
//! tests/core/structured.rs judge answers by it.

use grasp_force::exact::{Certificate, Cone};
use nalgebra::{DMatrix, DVector};

/// The largest of the KKT residuals of `certificate`, each relative to its scale:
/// stationarity `P x + q + A^T z = 0`, primal feasibility `A x + s = b`, `s` in the cone,
/// `z` in the dual cone (the same cones here, the zero cone's dual being free), and
/// complementarity `s^T z = 0`.
pub fn kkt_violation(certificate: &Certificate) -> f64 {
    let program = &certificate.program;
    let x = DVector::from_column_slice(&certificate.x);
    let s = DVector::from_column_slice(&certificate.s);
    let z = DVector::from_column_slice(&certificate.z);
    let q = DVector::from_column_slice(&program.q);
    let b = DVector::from_column_slice(&program.b);
    let p: &DMatrix<f64> = &program.p.to_dense();
    let a: &DMatrix<f64> = &program.a.to_dense();
    let scale = 1.0 + x.amax() + z.amax() + b.amax();
    let stationarity = (p * &x + &q + a.transpose() * &z).amax() / scale;
    let primal = (a * &x + &s - &b).amax() / scale;
    let complementarity = s.dot(&z).abs() / (scale * scale);
    let mut cone_violation: f64 = 0.0;
    let mut row = 0;
    for cone in &program.cones {
        let rows = cone.dimension();
        let slack = s.rows(row, rows);
        let dual = z.rows(row, rows);
        match cone {
            Cone::Zero(_) => cone_violation = cone_violation.max(slack.amax()),
            Cone::Nonnegative(_) => {
                cone_violation = cone_violation.max(-slack.min()).max(-dual.min());
            }
            Cone::SecondOrder(_) => {
                for vector in [slack, dual] {
                    let tail = vector.rows(1, rows - 1).norm();
                    cone_violation = cone_violation.max(tail - vector[0]);
                }
            }
        }
        row += rows;
    }
    stationarity
        .max(primal)
        .max(complementarity)
        .max(cone_violation / scale)
}
