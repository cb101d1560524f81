//! Rotation vectors (OpenCV's `rvec`, axis × angle) ↔ rotations.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The rotation matrix of a rotation vector (as `cv::Rodrigues`).
pub fn matrix_from_rvec(rvec: &Vector3<f64>) -> Matrix3<f64> {
    *Rotation3::new(*rvec).matrix()
}

/// The unit quaternion of a rotation vector.
pub fn quaternion_from_rvec(rvec: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::new(*rvec)
}

/// The rotation vector of a rotation matrix (angle in [0, π]), as `cv::Rodrigues`.
///
/// A matrix that is orthonormal to 1e-9 (the usual case: it came from a rotation) is converted
/// directly (Shepperd's method, a few dozen flops); anything further from a rotation is first
/// projected onto the nearest rotation by nalgebra's iterative `Rotation3::from_matrix`.
pub fn rvec_from_matrix(m: &Matrix3<f64>) -> Vector3<f64> {
    let orthonormality_error = (m.transpose() * m - Matrix3::identity()).abs().max();
    let r = if orthonormality_error < 1e-9 && m.determinant() > 0.0 {
        Rotation3::from_matrix_unchecked(*m)
    } else {
        Rotation3::from_matrix(m)
    };
    UnitQuaternion::from_rotation_matrix(&r).scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_known_value() {
        let r = Vector3::new(0.3, -1.2, 2.0);
        assert!((rvec_from_matrix(&matrix_from_rvec(&r)) - r).norm() < 1e-12);
        // 90° about z maps x to y
        let m = matrix_from_rvec(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((m * Vector3::x() - Vector3::y()).norm() < 1e-15);
        // a perturbed (non-orthonormal) matrix takes the projecting path and still round-trips
        let mut noisy = matrix_from_rvec(&r);
        noisy[(0, 1)] += 1e-6;
        assert!((rvec_from_matrix(&noisy) - r).norm() < 1e-5);
        // angle π: axis recovered up to sign
        let half_turn = Vector3::new(0.0, std::f64::consts::PI, 0.0);
        let back = rvec_from_matrix(&matrix_from_rvec(&half_turn));
        assert!((back.norm() - std::f64::consts::PI).abs() < 1e-12 && back.x.abs() < 1e-12 && back.z.abs() < 1e-12);
    }
}
