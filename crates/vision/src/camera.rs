//! Pinhole camera with OpenCV's 5-coefficient distortion model (k1, k2, p1, p2, k3).
//!
//! For a point (X, Y, Z) in the camera frame, x = X/Z, y = Y/Z, r² = x² + y²:
//! ```text
//! x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! u = fx x_d + cx,  v = fy y_d + cy
//! ```
//! exactly as `cv::projectPoints` (without skew).

use serde::{Deserialize, Serialize};

/// Intrinsics and distortion of a camera, with its image size.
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

impl CameraModel {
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

    /// Applies the distortion to normalised coordinates (x, y) = (X/Z, Y/Z).
    pub fn distort_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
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
}
