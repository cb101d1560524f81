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
/// The matrix is re-orthonormalised first.
pub fn rvec_from_matrix(m: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(m)).scaled_axis()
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
    }
}
