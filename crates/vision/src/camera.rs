//! Pinhole camera with OpenCV's 5-coefficient distortion model (k1, k2, p1, p2, k3).
//!
//! For a point (X, Y, Z) in the camera frame, x = X/Z, y = Y/Z, r² = x² + y²:
//! ```text
//! x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! u = fx x_d + cx,  v = fy y_d + cy
//! ```
//! exactly as `cv::projectPoints` (without skew).
//!
//! # Conventions
//! - Camera frame: x right, y down, z along the optical axis (OpenCV).
//! - Pixel (0, 0) is the centre of the top-left pixel (OpenCV).
//! - "Normalised" coordinates are (X/Z, Y/Z) of the undistorted pinhole; "distorted normalised"
//!   coordinates are (x_d, y_d) above, i.e. `K⁻¹ · pixel`.
//! - Pose parameters follow OpenCV: `p_camera = R(rvec) · p_object + tvec`, rvec an axis-angle
//!   vector (rad), tvec in metres (or the unit of the object points).
//! - Intrinsic parameter vector order (Jacobian columns): `fx, fy, cx, cy, k1, k2, p1, p2, k3`,
//!   i.e. OpenCV's `fx, fy, cx, cy` followed by the distortion in OpenCV order.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

/// 2×6 Jacobian ∂pixel/∂(rvec, tvec): columns rvec x, y, z, then tvec x, y, z.
pub type PoseJacobian = SMatrix<f64, 2, 6>;
/// 2×9 Jacobian ∂pixel/∂(fx, fy, cx, cy, k1, k2, p1, p2, k3).
pub type IntrinsicsJacobian = SMatrix<f64, 2, 9>;

/// Largest number of Newton iterations [`CameraModel::undistort_normalized`] performs.
pub const UNDISTORT_MAX_ITERATIONS: u32 = 50;

/// Convergence threshold of [`CameraModel::undistort_normalized`]: the iteration stops when
/// `|distort(x) − x_d|∞ ≤ UNDISTORT_TOLERANCE · max(1, |x_d|∞)`.
/// 1e-14 in normalised units is ≈ 1e-11 px for a 1000 px focal length, a few ulps of the inputs,
/// far below any detector's precision and below the 1e-6 px parity budget with OpenCV.
pub const UNDISTORT_TOLERANCE: f64 = 1e-14;

/// Why a camera model or a camera operation is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A parameter or an input coordinate is NaN or infinite.
    #[error("camera {field} is not finite")]
    NotFinite {
        /// Which parameter or input.
        field: &'static str,
    },
    /// fx or fy is not strictly positive.
    #[error("camera focal lengths must be > 0 (fx = {fx}, fy = {fy})")]
    NonPositiveFocal {
        /// fx given (px).
        fx: f64,
        /// fy given (px).
        fy: f64,
    },
    /// The image has zero width or height.
    #[error("camera image size must be > 0 (width = {width}, height = {height})")]
    ZeroSize {
        /// Width given (px).
        width: u32,
        /// Height given (px).
        height: u32,
    },
    /// The undistortion did not converge: the point lies where the distortion polynomial is not
    /// invertible (beyond the radius where the lens model folds over) or the iteration budget ran out.
    #[error("undistortion did not converge after {iterations} iterations (residual {residual:e})")]
    UndistortNotConverged {
        /// Newton iterations performed.
        iterations: u32,
        /// Final residual `|distort(x) − x_d|∞` in normalised units (NaN if the iteration diverged).
        residual: f64,
    },
}

/// Intrinsics and distortion of a camera, with its image size.
///
/// The fields are public for convenience; [`CameraModel::new`] validates them, and a model built
/// field by field or deserialised (serde does not validate) should be checked with
/// [`CameraModel::validate`] before use.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Distortion `[k1, k2, p1, p2, k3]` (OpenCV order).
    pub dist: [f64; 5],
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

/// A projected pixel with its Jacobians (see [`CameraModel::project_with_jacobians`]).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ProjectionJacobians {
    /// The pixel (u, v).
    pub pixel: [f64; 2],
    /// ∂pixel/∂(rvec, tvec), 2×6 (rvec columns are the derivative with respect to the rotation
    /// vector components themselves, as OpenCV's `projectPoints` Jacobian).
    pub d_pixel_d_pose: PoseJacobian,
    /// ∂pixel/∂(fx, fy, cx, cy, k1, k2, p1, p2, k3), 2×9.
    pub d_pixel_d_intrinsics: IntrinsicsJacobian,
    /// ∂pixel/∂p_object, 2×3.
    pub d_pixel_d_object_point: Matrix2x3<f64>,
}

impl CameraModel {
    /// A validated camera: all parameters finite, `fx, fy > 0`, `width, height > 0`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        dist: [f64; 5],
        width: u32,
        height: u32,
    ) -> Result<Self, CameraError> {
        let cam = Self { fx, fy, cx, cy, dist, width, height };
        cam.validate()?;
        Ok(cam)
    }

    /// Checks the invariants of [`CameraModel::new`] (for models built field by field or
    /// deserialised).
    pub fn validate(&self) -> Result<(), CameraError> {
        let named = [("fx", self.fx), ("fy", self.fy), ("cx", self.cx), ("cy", self.cy)];
        for (field, v) in named {
            if !v.is_finite() {
                return Err(CameraError::NotFinite { field });
            }
        }
        const DIST_NAMES: [&str; 5] = ["k1", "k2", "p1", "p2", "k3"];
        for (field, v) in DIST_NAMES.iter().zip(self.dist) {
            if !v.is_finite() {
                return Err(CameraError::NotFinite { field });
            }
        }
        if !(self.fx > 0.0 && self.fy > 0.0) {
            return Err(CameraError::NonPositiveFocal { fx: self.fx, fy: self.fy });
        }
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::ZeroSize { width: self.width, height: self.height });
        }
        Ok(())
    }

    /// An undistorted camera of `width × height` pixels with horizontal field of view
    /// `hfov_rad`, square pixels and the principal point at the image centre in OpenCV's pixel
    /// convention (`cx = (width − 1)/2`), as a simulator camera is.
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let f = width as f64 / 2.0 / (hfov_rad / 2.0).tan();
        Self {
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            dist: [0.0; 5],
            width,
            height,
        }
    }

    /// Horizontal field of view of the ideal pinhole (rad): `2 atan(width / (2 fx))`, the inverse of
    /// [`CameraModel::from_hfov`]. Ignores distortion and a decentred principal point.
    pub fn hfov_rad(&self) -> f64 {
        2.0 * (self.width as f64 / (2.0 * self.fx)).atan()
    }

    /// The 3×3 intrinsic matrix K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]].
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Applies the distortion to normalised coordinates (x, y) = (X/Z, Y/Z).
    pub fn distort_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
    }

    /// The distortion and its 2×2 Jacobian ∂(x_d, y_d)/∂(x, y).
    pub fn distort_normalized_with_jacobian(&self, x: f64, y: f64) -> ((f64, f64), Matrix2<f64>) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d(radial)/d(r²)
        let d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let dxd_dx = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x;
        let dxd_dy = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyd_dx = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyd_dy = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x;
        ((xd, yd), Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy))
    }

    /// Inverts the distortion: the normalised (x, y) with `distort_normalized(x, y) = (x_d, y_d)`.
    ///
    /// Like `cv::undistortPoints` this is iterative, but instead of OpenCV's fixed point
    /// `x ← (x_d − Δ(x)) / radial(x)` with a fixed count (5 by default, which stops short of
    /// convergence for strong distortion), it runs Newton's method on the 2×2 system from the
    /// start point `x₀ = x_d`, with step halving whenever a step does not reduce the residual.
    ///
    /// **Stopping rule:** success as soon as `|distort(x) − x_d|∞ ≤ UNDISTORT_TOLERANCE ·
    /// max(1, |x_d|∞)` (≈ 1e-11 px at f = 1000 px); failure after
    /// [`UNDISTORT_MAX_ITERATIONS`] iterations, when the Jacobian becomes singular, or when the
    /// residual cannot be reduced any more.
    ///
    /// **Where it converges:** the result is the preimage connected to the origin, in the region
    /// where the map is locally invertible (Jacobian determinant > 0). For purely radial
    /// distortion whose radial map `r ↦ r (1 + k1 r² + k2 r⁴ + k3 r⁶)` is increasing and convex
    /// (pincushion) or concave (barrel) on [0, r], Newton from `x_d` is monotone and converges
    /// quadratically (3–6 iterations for real lenses); with tangential terms the step halving keeps
    /// the residual decreasing. Tested over the full image of the paper's Table 2 camera, OpenCV's
    /// tutorial cameras, a strongly distorted wide-angle lens (k1 = −0.35) and a pincushion lens,
    /// against `cv2.undistortPoints` with convergence criteria (PARITY.md).
    ///
    /// **When it does not converge** (a point beyond the fold-over radius of the polynomial, where
    /// `det ∂(x_d, y_d)/∂(x, y) ≤ 0`, or a distorted point no undistorted point maps to): it returns
    /// [`CameraError::UndistortNotConverged`], never a silently wrong number. A converged solution on
    /// the folded branch (determinant ≤ 0) is also reported as not converged.
    pub fn undistort_normalized(&self, xd: f64, yd: f64) -> Result<[f64; 2], CameraError> {
        if !(xd.is_finite() && yd.is_finite()) {
            return Err(CameraError::NotFinite { field: "distorted point" });
        }
        let tol = UNDISTORT_TOLERANCE * xd.abs().max(yd.abs()).max(1.0);
        // one evaluation of the distortion and its Jacobian per trial point
        let eval = |x: f64, y: f64| {
            let ((u, v), jac) = self.distort_normalized_with_jacobian(x, y);
            let (ex, ey) = (u - xd, v - yd);
            (ex, ey, ex.abs().max(ey.abs()), jac)
        };
        let (mut x, mut y) = (xd, yd);
        let (mut ex, mut ey, mut err, mut jac) = eval(x, y);
        for it in 0..=UNDISTORT_MAX_ITERATIONS {
            let det = jac.determinant();
            if err <= tol {
                if det > 0.0 {
                    return Ok([x, y]);
                }
                return Err(CameraError::UndistortNotConverged { iterations: it, residual: err });
            }
            if it == UNDISTORT_MAX_ITERATIONS || !(det.is_finite() && det.abs() > f64::MIN_POSITIVE) {
                return Err(CameraError::UndistortNotConverged { iterations: it, residual: err });
            }
            // Newton step: J · δ = −e
            let dx = -(jac[(1, 1)] * ex - jac[(0, 1)] * ey) / det;
            let dy = -(-jac[(1, 0)] * ex + jac[(0, 0)] * ey) / det;
            let mut scale = 1.0;
            let mut improved = false;
            // step halving: at most 30 halvings (2^-30 ≈ 1e-9 of the Newton step)
            for _ in 0..30 {
                let (nx, ny) = (x + scale * dx, y + scale * dy);
                let trial = eval(nx, ny);
                if trial.2 < err {
                    (x, y) = (nx, ny);
                    (ex, ey, err, jac) = trial;
                    improved = true;
                    break;
                }
                scale *= 0.5;
            }
            if !improved {
                return Err(CameraError::UndistortNotConverged { iterations: it + 1, residual: err });
            }
        }
        Err(CameraError::UndistortNotConverged { iterations: UNDISTORT_MAX_ITERATIONS, residual: err })
    }

    /// Undistorts a pixel to normalised coordinates (x, y) = (X/Z, Y/Z), as
    /// `cv2.undistortPoints(pixel, K, dist)` without `R`/`P` (see
    /// [`CameraModel::undistort_normalized`] for convergence). Multiply by K for the ideal pixel.
    pub fn undistort_pixel(&self, pixel: [f64; 2]) -> Result<[f64; 2], CameraError> {
        if !(pixel[0].is_finite() && pixel[1].is_finite()) {
            return Err(CameraError::NotFinite { field: "pixel" });
        }
        self.undistort_normalized((pixel[0] - self.cx) / self.fx, (pixel[1] - self.cy) / self.fy)
    }

    /// The unit ray in the camera frame through a pixel (z > 0): the inverse of
    /// [`CameraModel::project`] up to scale.
    pub fn unproject(&self, pixel: [f64; 2]) -> Result<Vector3<f64>, CameraError> {
        let [x, y] = self.undistort_pixel(pixel)?;
        Ok(Vector3::new(x, y, 1.0).normalize())
    }

    /// Projects a point in the camera frame to pixels; `None` when it is not in front (Z ≤ 0).
    pub fn project(&self, p_camera: &[f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = *p_camera;
        if z <= 0.0 || !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return None;
        }
        let (xd, yd) = self.distort_normalized(x / z, y / z);
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// Projects a point in the camera frame and returns ∂pixel/∂p_camera (2×3); `None` when
    /// Z ≤ 0 or not finite.
    pub fn project_with_point_jacobian(&self, p_camera: &[f64; 3]) -> Option<([f64; 2], Matrix2x3<f64>)> {
        let (pixel, d_pixel_d_pc, _) = self.project_full(p_camera)?;
        Some((pixel, d_pixel_d_pc))
    }

    /// Projects `p_object` through the pose (`p_camera = R(rvec) · p_object + tvec`) and returns
    /// the pixel with ∂pixel/∂(rvec, tvec) (2×6), ∂pixel/∂(fx, fy, cx, cy, k1, k2, p1, p2, k3)
    /// (2×9) and ∂pixel/∂p_object (2×3) — what calibration and pose refinement (LM) need.
    /// `None` when the point is not in front of the camera (Z ≤ 0) or an input is not finite.
    ///
    /// The rvec columns are exact derivatives with respect to the rotation-vector components:
    /// `∂(R p)/∂rvec = −R [p]ₓ J_r(rvec)` with `J_r` the right Jacobian of SO(3) (series
    /// expansion below 1e-4 rad, where the closed form loses precision).
    pub fn project_with_jacobians(
        &self,
        rvec: &Vector3<f64>,
        tvec: &Vector3<f64>,
        p_object: &Vector3<f64>,
    ) -> Option<ProjectionJacobians> {
        if !(rvec.iter().chain(tvec.iter()).chain(p_object.iter()).all(|v| v.is_finite())) {
            return None;
        }
        let rot = crate::rodrigues::matrix_from_rvec(rvec);
        let p_c = rot * p_object + tvec;
        let (pixel, d_pixel_d_pc, d_pixel_d_intrinsics) = self.project_full(&[p_c.x, p_c.y, p_c.z])?;
        let d_pc_d_rvec = -rot * skew(p_object) * right_jacobian_so3(rvec);
        let mut d_pixel_d_pose = PoseJacobian::zeros();
        d_pixel_d_pose.fixed_view_mut::<2, 3>(0, 0).copy_from(&(d_pixel_d_pc * d_pc_d_rvec));
        d_pixel_d_pose.fixed_view_mut::<2, 3>(0, 3).copy_from(&d_pixel_d_pc);
        Some(ProjectionJacobians {
            pixel,
            d_pixel_d_pose,
            d_pixel_d_intrinsics,
            d_pixel_d_object_point: d_pixel_d_pc * rot,
        })
    }

    /// Pixel, ∂pixel/∂p_camera and ∂pixel/∂intrinsics of a point in the camera frame.
    fn project_full(&self, p_camera: &[f64; 3]) -> Option<([f64; 2], Matrix2x3<f64>, IntrinsicsJacobian)> {
        let [px, py, pz] = *p_camera;
        if pz <= 0.0 || !(px.is_finite() && py.is_finite() && pz.is_finite()) {
            return None;
        }
        let iz = 1.0 / pz;
        let (x, y) = (px * iz, py * iz);
        let ((xd, yd), d_dist) = self.distort_normalized_with_jacobian(x, y);
        let pixel = [self.fx * xd + self.cx, self.fy * yd + self.cy];
        let d_norm_d_pc = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
        let focal = Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        let d_pixel_d_pc = focal * d_dist * d_norm_d_pc;
        let r2 = x * x + y * y;
        let (r4, r6) = (r2 * r2, r2 * r2 * r2);
        let (fx, fy) = (self.fx, self.fy);
        #[rustfmt::skip]
        let d_intr = IntrinsicsJacobian::from_row_slice(&[
            xd, 0.0, 1.0, 0.0, fx * x * r2, fx * x * r4, fx * 2.0 * x * y, fx * (r2 + 2.0 * x * x), fx * x * r6,
            0.0, yd, 0.0, 1.0, fy * y * r2, fy * y * r4, fy * (r2 + 2.0 * y * y), fy * 2.0 * x * y, fy * y * r6,
        ]);
        Some((pixel, d_pixel_d_pc, d_intr))
    }
}

/// The cross-product matrix [v]ₓ (so that [v]ₓ w = v × w).
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Right Jacobian of SO(3) at rotation vector ω: `R(ω + δ) ≈ R(ω) · Exp(J_r(ω) δ)`,
/// `J_r = I − (1 − cos θ)/θ² [ω]ₓ + (θ − sin θ)/θ³ [ω]ₓ²`.
fn right_jacobian_so3(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let (a, b) = if theta2 < 1e-8 {
        // Taylor series, θ < 1e-4 rad: the next terms are O(θ⁴) ≈ 1e-16 relative
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    };
    let w = skew(omega);
    Matrix3::identity() - w * a + w * w * b
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn paper_camera() -> CameraModel {
        CameraModel::new(293.35, 293.31, 319.64, 239.64, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4], 640, 480)
            .unwrap()
    }

    #[test]
    fn matrix_and_hfov() {
        let cam = CameraModel::from_hfov(640, 480, 95f64.to_radians());
        assert!((cam.hfov_rad() - 95f64.to_radians()).abs() < 1e-14);
        let k = paper_camera().matrix();
        assert_eq!(k[(0, 0)], 293.35);
        assert_eq!(k[(1, 2)], 239.64);
        assert_eq!(k[(2, 2)], 1.0);
    }

    #[test]
    fn unproject_inverts_project() {
        let cam = paper_camera();
        let p = [0.4, -0.3, 1.7];
        let px = cam.project(&p).unwrap();
        let ray = cam.unproject(px).unwrap();
        let expect = Vector3::new(p[0], p[1], p[2]).normalize();
        assert!((ray - expect).norm() < 1e-12);
    }
}
