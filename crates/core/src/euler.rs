//! Aerospace ZYX Euler angles ↔ rotations.
//!
//! `R = Rz(yaw) · Ry(pitch) · Rx(roll)` maps body (FRD) components to NED components:
//! yaw ψ about the NED down axis (0 = nose North, π/2 = nose East), then pitch θ about the new y
//! (positive = nose up), then roll φ about the new x (positive = right wing down).
//! This is the standard matrix; the paper's Eq. 10 prints it with two `sinψ`/`cosψ` swaps.
//! The inverse returns pitch in [−π/2, π/2], roll and yaw in (−π, π]; at |pitch| = π/2 (gimbal
//! lock) roll is set to 0 and yaw absorbs the whole rotation about the vertical.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::frames::Frame;
use crate::pose::Rotation;

/// ZYX Euler angles in radians.
#[derive(Copy, Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EulerZyx {
    /// Roll φ about body x (rad).
    pub roll_rad: f64,
    /// Pitch θ about body y (rad).
    pub pitch_rad: f64,
    /// Yaw ψ about NED down (rad).
    pub yaw_rad: f64,
}

impl EulerZyx {
    /// Angles in radians.
    pub fn new(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Self {
        Self { roll_rad, pitch_rad, yaw_rad }
    }
    /// Angles given in degrees (CLI boundary).
    pub fn from_degrees(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Self {
        Self::new(roll_deg.to_radians(), pitch_deg.to_radians(), yaw_deg.to_radians())
    }
    /// `Rz(yaw)·Ry(pitch)·Rx(roll)` as a matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        let (sf, cf) = self.roll_rad.sin_cos();
        let (st, ct) = self.pitch_rad.sin_cos();
        let (sp, cp) = self.yaw_rad.sin_cos();
        Matrix3::new(
            ct * cp,
            sf * st * cp - cf * sp,
            cf * st * cp + sf * sp,
            ct * sp,
            sf * st * sp + cf * cp,
            cf * st * sp - sf * cp,
            -st,
            sf * ct,
            cf * ct,
        )
    }
    /// The rotation as a unit quaternion.
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rad)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.pitch_rad)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.roll_rad)
    }
    /// The typed rotation `To ← From` (e.g. `Rotation<Ned, Body>`).
    pub fn rotation<To: Frame, From: Frame>(&self) -> Rotation<To, From> {
        Rotation::from_quaternion(self.quaternion())
    }
    /// Euler angles of a rotation matrix (see the module docs for ranges and gimbal lock).
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        let s_pitch = (-m[(2, 0)]).clamp(-1.0, 1.0);
        let pitch = s_pitch.asin();
        if s_pitch.abs() > 1.0 - 1e-12 {
            // gimbal lock: only yaw ± roll is observable; put it all in yaw
            let yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
            return Self::new(0.0, pitch, yaw);
        }
        let roll = m[(2, 1)].atan2(m[(2, 2)]);
        let yaw = m[(1, 0)].atan2(m[(0, 0)]);
        Self::new(roll, pitch, yaw)
    }
    /// Euler angles of a typed rotation.
    pub fn from_rotation<To: Frame, From: Frame>(r: &Rotation<To, From>) -> Self {
        Self::from_matrix(&r.matrix())
    }
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = a_rad % two_pi;
    if x <= -std::f64::consts::PI {
        x += two_pi;
    } else if x > std::f64::consts::PI {
        x -= two_pi;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn matrix_equals_product_of_elementary_rotations() {
        let e = EulerZyx::new(0.3, -0.4, 2.0);
        let q = e.quaternion();
        assert!((q.to_rotation_matrix().matrix() - e.matrix()).abs().max() < 1e-14);
        // yaw 90°: the body nose (x) points East
        let m = EulerZyx::new(0.0, 0.0, FRAC_PI_2).matrix();
        let nose = m * Vector3::x();
        assert!((nose - Vector3::y()).norm() < 1e-15);
        // pitch up 10°: the nose has negative down component
        let m = EulerZyx::from_degrees(0.0, 10.0, 0.0).matrix();
        assert!((m * Vector3::x()).z < 0.0);
        // roll right 10°: the right wing (y) goes down
        let m = EulerZyx::from_degrees(10.0, 0.0, 0.0).matrix();
        assert!((m * Vector3::y()).z > 0.0);
    }

    #[test]
    fn gimbal_lock_is_resolved_into_yaw() {
        let e = EulerZyx::new(0.2, FRAC_PI_2, 0.5);
        let back = EulerZyx::from_matrix(&e.matrix());
        assert_eq!(back.roll_rad, 0.0);
        assert!((back.matrix() - e.matrix()).abs().max() < 1e-9);
    }

    #[test]
    fn wrap_pi_range() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-15);
    }

    proptest! {
        // roll and yaw stay 0.04 rad inside ±π, where the wrap would make the round trip ambiguous
        #[test]
        fn euler_round_trip(roll in -3.1f64..3.1, pitch in -1.5f64..1.5, yaw in -3.1f64..3.1) {
            let e = EulerZyx::new(roll, pitch, yaw);
            let back = EulerZyx::from_matrix(&e.matrix());
            prop_assert!((back.roll_rad - roll).abs() < 1e-9);
            prop_assert!((back.pitch_rad - pitch).abs() < 1e-9);
            prop_assert!((back.yaw_rad - yaw).abs() < 1e-9);
        }
    }
}
