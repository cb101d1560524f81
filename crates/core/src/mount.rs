//! The camera mount chain of the paper (Eq. 1, 8, 9): camera {c} → socket {z} → gimbal {g} →
//! body {b}.
//!
//! Defaults (DESIGN.md, paper Sec. 2.3–2.4 and Table 1):
//! - `socket_from_camera`: optical axis along socket x, image right along socket y, image down
//!   along socket z: `R = [[0,0,1],[1,0,0],[0,1,0]]` (= Rz(π/2)·Rx(π/2)). The paper's Eq. 8
//!   writes `R(x,π/2)R(z,π/2)`, which read as a matrix product is a different rotation; the
//!   meaning stated in the text is the one implemented.
//! - `gimbal_from_socket`: identity (static gimbal).
//! - `body_from_gimbal`: pitch −π/2 (camera looks down, image top towards the nose),
//!   translation (0, 0, 0.1) m (below the centre of gravity).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::euler::EulerZyx;
use crate::frames::{Body, Camera, Gimbal, Socket};
use crate::pose::{Pose, Rotation};

/// The socket←camera rotation of Eq. 8 as clarified in DESIGN.md.
pub fn socket_from_camera_rotation() -> Rotation<Socket, Camera> {
    Rotation::from_matrix(&Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0))
}

/// User-facing mount configuration (TOML), angles in degrees as at every user boundary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MountConfig {
    /// Gimbal orientation relative to the body as ZYX Euler angles `[roll, pitch, yaw]` in
    /// degrees. Default `[0, -90, 0]`: looking straight down, image top towards the nose.
    pub gimbal_euler_deg: [f64; 3],
    /// Gimbal position in the body frame (FRD), metres. Default `[0, 0, 0.1]`.
    pub gimbal_position_m: [f64; 3],
    /// Extra socket misalignment (ZYX `[roll, pitch, yaw]`, degrees) between the ideal socket and
    /// the real one: a mounting error. Default zero.
    pub socket_misalignment_deg: [f64; 3],
}

impl Default for MountConfig {
    fn default() -> Self {
        Self {
            gimbal_euler_deg: [0.0, -90.0, 0.0],
            gimbal_position_m: [0.0, 0.0, 0.1],
            socket_misalignment_deg: [0.0, 0.0, 0.0],
        }
    }
}

/// Error for an invalid mount configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("mount configuration: field `{field}` is not finite ({value})")]
pub struct MountError {
    /// The offending field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
}

/// The three static transforms of the mount chain.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MountChain {
    /// {z} ← {c}, Eq. 8.
    pub socket_from_camera: Pose<Socket, Camera>,
    /// {g} ← {z}, identity for a static gimbal.
    pub gimbal_from_socket: Pose<Gimbal, Socket>,
    /// {b} ← {g}, Eq. 9.
    pub body_from_gimbal: Pose<Body, Gimbal>,
}

impl Default for MountChain {
    fn default() -> Self {
        // The default configuration is finite by construction.
        Self::from_config(&MountConfig::default()).unwrap_or(Self {
            socket_from_camera: Pose::identity(),
            gimbal_from_socket: Pose::identity(),
            body_from_gimbal: Pose::identity(),
        })
    }
}

impl MountChain {
    /// Builds the chain from a configuration, rejecting non-finite values.
    pub fn from_config(c: &MountConfig) -> Result<Self, MountError> {
        let check = |field: &'static str, v: &[f64; 3]| -> Result<(), MountError> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(&value) => Err(MountError { field, value }),
                None => Ok(()),
            }
        };
        check("gimbal_euler_deg", &c.gimbal_euler_deg)?;
        check("gimbal_position_m", &c.gimbal_position_m)?;
        check("socket_misalignment_deg", &c.socket_misalignment_deg)?;
        let [mr, mp, my] = c.socket_misalignment_deg;
        let misalign: Rotation<Socket, Socket> = EulerZyx::from_degrees(mr, mp, my).rotation();
        let socket_from_camera = Pose::from_parts(misalign * socket_from_camera_rotation(), Vector3::zeros());
        let [gr, gp, gy] = c.gimbal_euler_deg;
        let body_from_gimbal =
            Pose::from_parts(EulerZyx::from_degrees(gr, gp, gy).rotation(), Vector3::from(c.gimbal_position_m));
        Ok(Self { socket_from_camera, gimbal_from_socket: Pose::identity(), body_from_gimbal })
    }

    /// {b} ← {c}: the whole mount.
    pub fn body_from_camera(&self) -> Pose<Body, Camera> {
        self.body_from_gimbal * self.gimbal_from_socket * self.socket_from_camera
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::pose::Vector;

    #[test]
    fn default_mount_looks_down_with_image_top_forward() {
        let m = MountChain::default().body_from_camera();
        let optical_axis = m * Vector::<Camera>::new(0.0, 0.0, 1.0);
        assert!((optical_axis.v - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12, "looks down");
        let image_up = m * Vector::<Camera>::new(0.0, -1.0, 0.0);
        assert!((image_up.v - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "image top = nose");
        let image_right = m * Vector::<Camera>::new(1.0, 0.0, 0.0);
        assert!((image_right.v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12, "image right = right wing");
        assert!((m.translation() - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
    }

    #[test]
    fn socket_rotation_is_rz_then_rx_product() {
        use nalgebra::{Rotation3, Vector3 as V};
        let r = Rotation3::from_axis_angle(&V::z_axis(), std::f64::consts::FRAC_PI_2)
            * Rotation3::from_axis_angle(&V::x_axis(), std::f64::consts::FRAC_PI_2);
        assert!((r.matrix() - socket_from_camera_rotation().matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn nan_in_config_is_named() {
        let c = MountConfig { gimbal_position_m: [0.0, f64::NAN, 0.0], ..Default::default() };
        let e = MountChain::from_config(&c).unwrap_err();
        assert_eq!(e.field, "gimbal_position_m");
    }
}
