//! Planar pose of a square marker: IPPE (Collins & Bartoli, "Infinitesimal Plane-Based Pose
//! Estimation", IJCV 2014) with both solutions, and Levenberg–Marquardt refinement through the
//! distorted camera.
//!
//! # Conventions (OpenCV's, see the crate docs)
//! - Object points of a square of side `s`: TL, TR, BR, BL = (−s/2, s/2, 0), (s/2, s/2, 0),
//!   (s/2, −s/2, 0), (−s/2, −s/2, 0) in the marker frame (x right, y up, z out of the face).
//! - `p_camera = R(rvec) · p_marker + tvec`; `rvec` is an axis-angle vector (rad) with angle in
//!   [0, π], `tvec` in the unit of `side_m` (metres).
//! - Reprojection error: OpenCV's `solvePnPGeneric` definition, the RMS over the 8 pixel
//!   coordinates, `sqrt(Σ‖projected − observed‖² / (2·4))`, projected through the distorted camera.
//!
//! # Method
//! The corners are undistorted to normalised coordinates first (as OpenCV's `solvePnP` does; we
//! invert the distortion to convergence, where OpenCV's `solvePnP` stops after `undistortPoints`'
//! default 5 fixed-point iterations — the only source of difference. For a strongly distorted
//! lens near the image corners that is not converged: on the committed noise-free cases of the
//! barrel camera OpenCV's pose is off the truth by up to 0.13 (rotation-matrix entries; 18 of 100
//! noise-free cases beyond 1e-6), ours by 1.5e-12; see `tests/pose_opencv.rs`.
//! [`Undistortion::OpenCvSolvePnp`] reproduces OpenCV's to 4e-10). Then:
//! 1. `H`, the homography from the marker plane (X, Y) to the normalised image, exactly through the
//!    four corners (unit-square-to-quadrilateral closed form composed with the square's scaling),
//!    scaled so that `H₃₃ = 1`.
//! 2. At the marker centre (the model origin) its image is `v = (H₁₃, H₂₃)` and its Jacobian
//!    `J = ∂H(X, Y)/∂(X, Y)` at 0 is `Jᵢⱼ = Hᵢⱼ − H₃ⱼ Hᵢ₃`.
//! 3. IPPE (paper Sec. 4): `R_v` is the smallest rotation taking the optical axis `z` onto the ray
//!    through `v`; `B = [I₂ | −v] · R_v[:, 0..2]`, `A = B⁻¹ J`, `γ` its largest singular value,
//!    `R̃ = A / γ` is the top-left 2×2 block of `R_vᵀ R`. Completing its two columns to unit
//!    vectors gives `b = (±√(1 − ‖R̃ e₁‖²), ±√(1 − ‖R̃ e₂‖²))` with the relative sign making them
//!    orthogonal; the two solutions are the two signs of `b` (a reflection about the line of sight):
//!    `R₁,₂ = R_v · [[R̃, ±c], [±bᵀ, a]]` with the third column the cross product of the first two.
//! 4. For each rotation the translation minimising the algebraic residual
//!    `[I₂ | −qᵢ] (R pᵢ + t)` over the four corners (linear least squares, as the paper and OpenCV).
//! 5. The solution with the smaller pixel reprojection error is `best`.

use nalgebra::{Matrix2, Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};
use touchdown_core::{Camera, Marker, Pose, Rotation};

use crate::camera::{CameraError, CameraModel};
use crate::rodrigues::{matrix_from_rvec, quaternion_from_rvec, rvec_from_matrix};

/// Why a pose could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A corner coordinate or a pose component is NaN or infinite.
    #[error("{what} is not finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// The side length is not a finite positive number.
    #[error("marker side must be a finite length > 0, got {side_m}")]
    InvalidSide {
        /// The side given (m).
        side_m: f64,
    },
    /// The four corners do not form a proper quadrilateral (three of them collinear, or the
    /// quadrilateral is not convex / self-intersecting), so no homography from the square exists.
    #[error("degenerate corners: {reason}")]
    Degenerate {
        /// What is wrong.
        reason: &'static str,
    },
    /// A corner could not be undistorted (outside the invertible region of the lens model).
    #[error("corner {corner} cannot be undistorted: {source}")]
    Undistort {
        /// Corner index (0 = TL, 1 = TR, 2 = BR, 3 = BL).
        corner: usize,
        /// The camera's reason.
        source: CameraError,
    },
    /// The camera model is invalid.
    #[error("invalid camera: {0}")]
    Camera(CameraError),
    /// A corner of the pose lies behind the camera, so it cannot be projected (refinement input).
    #[error("the marker corners are not in front of the camera for this pose")]
    BehindCamera,
}

/// One pose of the marker in the camera.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PlanarPose {
    /// Rotation vector of `camera_from_marker` (OpenCV `rvec`, rad, angle in [0, π]).
    pub rvec: Vector3<f64>,
    /// Translation of `camera_from_marker`: the marker centre in the camera frame (m).
    pub tvec: Vector3<f64>,
    /// RMS reprojection error over the 8 corner coordinates (px), OpenCV's definition;
    /// `f64::INFINITY` when a corner projects behind the camera.
    pub reprojection_error_px: f64,
}

impl PlanarPose {
    /// The pose as a typed transform: `p_camera = camera_from_marker * p_marker`.
    pub fn camera_from_marker(&self) -> Pose<Camera, Marker> {
        Pose::from_parts(Rotation::from_quaternion(quaternion_from_rvec(&self.rvec)), self.tvec)
    }
}

/// The two IPPE solutions of a square marker.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SquarePose {
    /// The solution with the smaller reprojection error.
    pub best: PlanarPose,
    /// The other solution (the planar-pose ambiguity: a reflection about the line of sight).
    pub alternative: PlanarPose,
    /// `best.reprojection_error_px / alternative.reprojection_error_px` in [0, 1]: near 0 the
    /// choice is clear, near 1 both poses explain the corners equally well (small or distant,
    /// near fronto-parallel markers: the pose flips users complain about). 1 when both errors
    /// are 0, 0 when the alternative is behind the camera.
    pub ambiguity_ratio: f64,
}

impl SquarePose {
    /// The solution whose marker normal (its z axis, in the camera frame) is closer to
    /// `expected_normal_camera` (any length): disambiguates the two IPPE poses with a prior, e.g.
    /// the ground normal from the vehicle attitude for a helipad lying flat. Returns `best` when
    /// both are equally close or the prior is not finite.
    pub fn closest_to_normal(&self, expected_normal_camera: &Vector3<f64>) -> &PlanarPose {
        let score = |p: &PlanarPose| matrix_from_rvec(&p.rvec).column(2).dot(expected_normal_camera);
        let (b, a) = (score(&self.best), score(&self.alternative));
        if a > b { &self.alternative } else { &self.best }
    }
}

/// The object points of a square of side `side_m` in OpenCV's order TL, TR, BR, BL (m).
pub fn square_object_points(side_m: f64) -> [Vector3<f64>; 4] {
    let h = side_m / 2.0;
    [Vector3::new(-h, h, 0.0), Vector3::new(h, h, 0.0), Vector3::new(h, -h, 0.0), Vector3::new(-h, -h, 0.0)]
}

fn check_inputs(corners_px: &[[f64; 2]; 4], side_m: f64, camera: &CameraModel) -> Result<(), PoseError> {
    if !corners_px.iter().flatten().all(|v| v.is_finite()) {
        return Err(PoseError::NotFinite { what: "corner" });
    }
    if !(side_m.is_finite() && side_m > 0.0) {
        return Err(PoseError::InvalidSide { side_m });
    }
    camera.validate().map_err(PoseError::Camera)
}

/// RMS reprojection error (px, OpenCV's definition, see the module docs) of a pose;
/// `f64::INFINITY` when a corner is behind the camera.
pub fn reprojection_error_px(
    rvec: &Vector3<f64>,
    tvec: &Vector3<f64>,
    corners_px: &[[f64; 2]; 4],
    side_m: f64,
    camera: &CameraModel,
) -> f64 {
    reprojection_error_rot_px(&matrix_from_rvec(rvec), tvec, corners_px, side_m, camera)
}

/// [`reprojection_error_px`] with the rotation as a matrix.
fn reprojection_error_rot_px(
    rot: &Matrix3<f64>,
    tvec: &Vector3<f64>,
    corners_px: &[[f64; 2]; 4],
    side_m: f64,
    camera: &CameraModel,
) -> f64 {
    let mut sum = 0.0;
    for (p, c) in square_object_points(side_m).iter().zip(corners_px) {
        let pc = rot * p + tvec;
        match camera.project(&[pc.x, pc.y, pc.z]) {
            Some([u, v]) => sum += (u - c[0]).powi(2) + (v - c[1]).powi(2),
            None => return f64::INFINITY,
        }
    }
    (sum / 8.0).sqrt()
}

/// How [`solve_square_with`] undistorts the corners before IPPE.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum Undistortion {
    /// Invert the lens model to convergence ([`CameraModel::undistort_pixel`]). The default.
    #[default]
    Converged,
    /// Reproduce `cv2.solvePnP`: OpenCV's `undistortPoints` with its default criteria, 5
    /// fixed-point iterations `x ← (x₀ − δ_tangential(x)) / (1 + k1 r² + k2 r⁴ + k3 r⁶)` from the
    /// distorted point, not converged for strong or wide-angle distortion (errors of 1e-5 in the
    /// pose for the paper's camera at the image corners). For parity checks only.
    OpenCvSolvePnp,
}

/// Number of fixed-point iterations of OpenCV's `undistortPoints` default criteria
/// (`TermCriteria(COUNT, 5, 0.01)`).
const OPENCV_UNDISTORT_ITERATIONS: usize = 5;

/// OpenCV's default `undistortPoints` (see [`Undistortion::OpenCvSolvePnp`]).
fn undistort_like_opencv(camera: &CameraModel, pixel: [f64; 2]) -> [f64; 2] {
    let [k1, k2, p1, p2, k3] = camera.dist;
    let x0 = (pixel[0] - camera.cx) * (1.0 / camera.fx);
    let y0 = (pixel[1] - camera.cy) * (1.0 / camera.fy);
    let (mut x, mut y) = (x0, y0);
    for _ in 0..OPENCV_UNDISTORT_ITERATIONS {
        let r2 = x * x + y * y;
        let icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2);
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        x = (x0 - dx) * icdist;
        y = (y0 - dy) * icdist;
    }
    [x, y]
}

/// Solves the pose of a square marker of side `side_m` from its four corners in pixels (OpenCV
/// order TL, TR, BR, BL, as the detector returns them), through `camera` (corners are undistorted
/// to convergence first). The computation of `cv2.solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)`,
/// with an exact undistortion.
pub fn solve_square(corners_px: &[[f64; 2]; 4], side_m: f64, camera: &CameraModel) -> Result<SquarePose, PoseError> {
    solve_square_with(corners_px, side_m, camera, Undistortion::Converged)
}

/// [`solve_square`] with a choice of undistortion ([`Undistortion::OpenCvSolvePnp`] reproduces
/// OpenCV's own, non-converged one).
pub fn solve_square_with(
    corners_px: &[[f64; 2]; 4],
    side_m: f64,
    camera: &CameraModel,
    undistortion: Undistortion,
) -> Result<SquarePose, PoseError> {
    check_inputs(corners_px, side_m, camera)?;
    let mut normalized = [[0.0; 2]; 4];
    for (i, (n, c)) in normalized.iter_mut().zip(corners_px).enumerate() {
        *n = match undistortion {
            Undistortion::Converged => {
                camera.undistort_pixel(*c).map_err(|source| PoseError::Undistort { corner: i, source })?
            }
            Undistortion::OpenCvSolvePnp => undistort_like_opencv(camera, *c),
        };
    }
    let [(r1, t1), (r2, t2)] = ippe_square_normalized(&normalized, side_m)?;
    let pose = |r: &Matrix3<f64>, t: Vector3<f64>| PlanarPose {
        rvec: rvec_of_orthonormal(r),
        tvec: t,
        reprojection_error_px: reprojection_error_rot_px(r, &t, corners_px, side_m, camera),
    };
    let (a, b) = (pose(&r1, t1), pose(&r2, t2));
    // Ties (exactly equal errors) keep the first IPPE solution (the `+b` sign) first.
    let (best, alternative) = if b.reprojection_error_px < a.reprojection_error_px { (b, a) } else { (a, b) };
    Ok(SquarePose {
        best,
        alternative,
        ambiguity_ratio: ambiguity(best.reprojection_error_px, alternative.reprojection_error_px),
    })
}

/// The rotation vector of a matrix that is orthonormal to rounding (IPPE builds its rotations
/// from unit, mutually orthogonal columns): Shepperd's quaternion extraction, angle in [0, π].
/// `rodrigues::rvec_from_matrix` first re-orthonormalises iteratively, which costs ≈ 3 µs — 70 %
/// of `solve_square` — and changes nothing here beyond 1e-15.
fn rvec_of_orthonormal(m: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m)).scaled_axis()
}

fn ambiguity(best: f64, alternative: f64) -> f64 {
    if alternative == 0.0 {
        1.0
    } else if alternative.is_infinite() {
        0.0
    } else {
        (best / alternative).clamp(0.0, 1.0)
    }
}

/// Twice the signed area of the triangle (a, b, c).
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// The homography from the marker plane (X, Y) to the normalised image through the four corners
/// (TL, TR, BR, BL ↔ (−s/2, s/2), (s/2, s/2), (s/2, −s/2), (−s/2, −s/2)), with `H₃₃ = 1`.
fn square_homography(q: &[[f64; 2]; 4], side_m: f64) -> Result<Matrix3<f64>, PoseError> {
    // Proper quadrilateral: every corner turn has the same orientation and a non-negligible area
    // (relative 1e-12 of the squared size: ≈ 1e-6 of a pixel for a 1000 px wide marker).
    let size2 = (0..4)
        .map(|i| {
            let (a, b) = (q[i], q[(i + 2) % 4]);
            (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
        })
        .fold(0.0, f64::max);
    let turns = [cross(q[3], q[0], q[1]), cross(q[0], q[1], q[2]), cross(q[1], q[2], q[3]), cross(q[2], q[3], q[0])];
    if size2 == 0.0 || turns.iter().any(|t| t.abs() <= 1e-12 * size2) {
        return Err(PoseError::Degenerate { reason: "three corners are collinear or coincide" });
    }
    if !(turns.iter().all(|&t| t > 0.0) || turns.iter().all(|&t| t < 0.0)) {
        return Err(PoseError::Degenerate { reason: "the corners do not form a convex quadrilateral" });
    }
    // Unit square (u, v) ∈ [0,1]² → quad, (0,0), (1,0), (1,1), (0,1) ↦ q0, q1, q2, q3:
    // x = (a u + b v + c) / (g u + h v + 1), y = (d u + e v + f) / (g u + h v + 1).
    let [p0, p1, p2, p3] = *q;
    let sx = p0[0] - p1[0] + p2[0] - p3[0];
    let sy = p0[1] - p1[1] + p2[1] - p3[1];
    let (dx1, dx2, dy1, dy2) = (p1[0] - p2[0], p3[0] - p2[0], p1[1] - p2[1], p3[1] - p2[1]);
    let den = dx1 * dy2 - dx2 * dy1;
    let g = (sx * dy2 - dx2 * sy) / den;
    let h = (dx1 * sy - sx * dy1) / den;
    #[rustfmt::skip]
    let unit = Matrix3::new(
        p1[0] - p0[0] + g * p1[0], p3[0] - p0[0] + h * p3[0], p0[0],
        p1[1] - p0[1] + g * p1[1], p3[1] - p0[1] + h * p3[1], p0[1],
        g, h, 1.0,
    );
    // Marker plane → unit square: u = X/s + 1/2, v = 1/2 − Y/s.
    let inv_s = 1.0 / side_m;
    let to_unit = Matrix3::new(inv_s, 0.0, 0.5, 0.0, -inv_s, 0.5, 0.0, 0.0, 1.0);
    let hm = unit * to_unit;
    let scale = hm[(2, 2)];
    if !(scale.is_finite() && scale.abs() > f64::MIN_POSITIVE && hm.iter().all(|v| v.is_finite())) {
        return Err(PoseError::Degenerate { reason: "the marker centre maps to infinity" });
    }
    Ok(hm / scale)
}

/// A rotation matrix and translation of `camera_from_marker` (`p_camera = R · p_marker + t`).
pub type RotationTranslation = (Matrix3<f64>, Vector3<f64>);

/// IPPE on corners already in normalised, undistorted coordinates (x, y) = (X/Z, Y/Z): the two
/// `(R, t)` of `camera_from_marker`, in the order of the paper (`+b` first), unsorted.
pub fn ippe_square_normalized(normalized: &[[f64; 2]; 4], side_m: f64) -> Result<[RotationTranslation; 2], PoseError> {
    if !normalized.iter().flatten().all(|v| v.is_finite()) {
        return Err(PoseError::NotFinite { what: "normalised corner" });
    }
    if !(side_m.is_finite() && side_m > 0.0) {
        return Err(PoseError::InvalidSide { side_m });
    }
    let hm = square_homography(normalized, side_m)?;
    let (vx, vy) = (hm[(0, 2)], hm[(1, 2)]);
    let jac = Matrix2::new(
        hm[(0, 0)] - hm[(2, 0)] * vx,
        hm[(0, 1)] - hm[(2, 1)] * vx,
        hm[(1, 0)] - hm[(2, 0)] * vy,
        hm[(1, 1)] - hm[(2, 1)] * vy,
    );
    // R_v: smallest rotation with R_v z = d, d the unit ray through v. With w = z × d and
    // c = z·d = d_z > 0: R_v = I + [w]× + [w]×² / (1 + c).
    let n = (vx * vx + vy * vy + 1.0).sqrt();
    let (dx, dy, dz) = (vx / n, vy / n, 1.0 / n);
    let k = 1.0 / (1.0 + dz);
    #[rustfmt::skip]
    let rv = Matrix3::new(
        1.0 - dx * dx * k, -dx * dy * k, dx,
        -dx * dy * k, 1.0 - dy * dy * k, dy,
        -dx, -dy, dz,
    );
    // B = [I₂ | −v] · R_v[:, 0..2]
    let b = Matrix2::new(
        rv[(0, 0)] - vx * rv[(2, 0)],
        rv[(0, 1)] - vx * rv[(2, 1)],
        rv[(1, 0)] - vy * rv[(2, 0)],
        rv[(1, 1)] - vy * rv[(2, 1)],
    );
    let a = b.try_inverse().ok_or(PoseError::Degenerate { reason: "singular IPPE basis" })? * jac;
    // Largest singular value of the 2×2 A: sqrt of the largest eigenvalue of A Aᵀ.
    let (p, q, r) = (
        a[(0, 0)].powi(2) + a[(0, 1)].powi(2),
        a[(0, 0)] * a[(1, 0)] + a[(0, 1)] * a[(1, 1)],
        a[(1, 0)].powi(2) + a[(1, 1)].powi(2),
    );
    let gamma = (0.5 * (p + r + ((p - r).powi(2) + 4.0 * q * q).sqrt())).sqrt();
    if !(gamma.is_finite() && gamma > 0.0) {
        return Err(PoseError::Degenerate { reason: "the homography Jacobian vanishes" });
    }
    let rt = a / gamma;
    // Complete the two columns of R̃ to unit 3-vectors; clamp tiny negative radicands (rounding).
    let b0 = (1.0 - rt[(0, 0)].powi(2) - rt[(1, 0)].powi(2)).max(0.0).sqrt();
    let mut b1 = (1.0 - rt[(0, 1)].powi(2) - rt[(1, 1)].powi(2)).max(0.0).sqrt();
    if rt[(0, 0)] * rt[(0, 1)] + rt[(1, 0)] * rt[(1, 1)] > 0.0 {
        b1 = -b1; // b0·b1 = −(column 1 · column 2 of R̃) makes the 3-D columns orthogonal
    }
    let object = square_object_points(side_m);
    let solve = |sign: f64| -> Result<RotationTranslation, PoseError> {
        let c0 = Vector3::new(rt[(0, 0)], rt[(1, 0)], sign * b0);
        let c1 = Vector3::new(rt[(0, 1)], rt[(1, 1)], sign * b1);
        let local = Matrix3::from_columns(&[c0, c1, c0.cross(&c1)]);
        let rot = rv * local;
        let t = translation_least_squares(&rot, &object, normalized)?;
        Ok((rot, t))
    };
    Ok([solve(1.0)?, solve(-1.0)?])
}

/// The translation minimising Σ‖[I₂ | −qᵢ](R pᵢ + t)‖² (linear least squares, 3×3 normal
/// equations).
fn translation_least_squares(
    rot: &Matrix3<f64>,
    object: &[Vector3<f64>; 4],
    q: &[[f64; 2]; 4],
) -> Result<Vector3<f64>, PoseError> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (p, q) in object.iter().zip(q) {
        let rp = rot * p;
        // rows (1, 0, −x) and (0, 1, −y), right-hand sides x·(Rp)_z − (Rp)_x and y·(Rp)_z − (Rp)_y
        for (row, rhs) in
            [(Vector3::new(1.0, 0.0, -q[0]), q[0] * rp.z - rp.x), (Vector3::new(0.0, 1.0, -q[1]), q[1] * rp.z - rp.y)]
        {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.try_inverse().map(|inv| inv * atb).ok_or(PoseError::Degenerate { reason: "singular translation system" })
}

/// Stopping rule of [`refine`]: a step whose length is below `REFINE_STEP_TOLERANCE` times the
/// parameter norm (1e-15 + ‖x‖) ends the iteration (relative 1e-14: the last digits of f64).
pub const REFINE_STEP_TOLERANCE: f64 = 1e-14;

/// Stopping rule of [`refine`]: an accepted step that lowers the cost (sum of squared pixel
/// residuals) by less than this fraction ends the iteration.
/// 1e-12: LM on these problems converges linearly with a ratio ≈ 1e-2 per step, so when a step
/// gains less than 1e-12 of the cost the remaining gap is ≈ 1e-16 of it.
pub const REFINE_COST_TOLERANCE: f64 = 1e-12;

/// Stopping rule of [`refine`]: this many consecutive rejected steps (damping ×10 each, so
/// ×10⁶ in all) mean no step improves the error: the pose is a minimum to rounding.
pub const REFINE_MAX_REJECTIONS: usize = 6;

/// Stopping rule of [`refine`]: the iteration ends when `‖Jᵀr‖ ≤ REFINE_GRADIENT_TOLERANCE · ‖J‖ ‖r‖`
/// (J the 8×6 pixel Jacobian, r the residuals): the pose is a minimum to rounding.
pub const REFINE_GRADIENT_TOLERANCE: f64 = 1e-12;

/// Residuals (observed − projected order: projected − observed, px) and their 8×6 Jacobian.
fn residuals(
    x: &SVector<f64, 6>,
    object: &[Vector3<f64>; 4],
    corners_px: &[[f64; 2]; 4],
    camera: &CameraModel,
) -> Option<(SVector<f64, 8>, SMatrix<f64, 8, 6>)> {
    let rvec = Vector3::new(x[0], x[1], x[2]);
    let tvec = Vector3::new(x[3], x[4], x[5]);
    let mut r = SVector::<f64, 8>::zeros();
    let mut j = SMatrix::<f64, 8, 6>::zeros();
    for (i, (p, c)) in object.iter().zip(corners_px).enumerate() {
        let pj = camera.project_with_jacobians(&rvec, &tvec, p)?;
        r[2 * i] = pj.pixel[0] - c[0];
        r[2 * i + 1] = pj.pixel[1] - c[1];
        j.fixed_view_mut::<2, 6>(2 * i, 0).copy_from(&pj.d_pixel_d_pose);
    }
    Some((r, j))
}

/// Levenberg–Marquardt refinement of a pose, minimising the pixel reprojection error of the four
/// corners through the distorted camera (as `cv2.solvePnPRefineLM`), for at most `iterations`
/// accepted-or-rejected steps. Parameters are (rvec, tvec) with the camera model's analytic
/// Jacobians; damping is Marquardt's (`JᵀJ + λ diag(JᵀJ)`), λ starting at 1e-3, ÷10 on success,
/// ×10 on failure. It stops early at a minimum ([`REFINE_GRADIENT_TOLERANCE`]), when a step is
/// negligible ([`REFINE_STEP_TOLERANCE`]), the cost no longer decreases
/// ([`REFINE_COST_TOLERANCE`]) or no damping improves the error ([`REFINE_MAX_REJECTIONS`]). The
/// error never increases; `iterations = 0` returns the input pose with its error recomputed. An
/// output rvec whose angle left [0, π] is mapped back into it (same rotation).
pub fn refine(
    pose: &PlanarPose,
    corners_px: &[[f64; 2]; 4],
    side_m: f64,
    camera: &CameraModel,
    iterations: usize,
) -> Result<PlanarPose, PoseError> {
    check_inputs(corners_px, side_m, camera)?;
    if !(pose.rvec.iter().chain(pose.tvec.iter()).all(|v| v.is_finite())) {
        return Err(PoseError::NotFinite { what: "initial pose" });
    }
    let object = square_object_points(side_m);
    let mut x = SVector::<f64, 6>::new(pose.rvec.x, pose.rvec.y, pose.rvec.z, pose.tvec.x, pose.tvec.y, pose.tvec.z);
    let (mut r, mut j) = residuals(&x, &object, corners_px, camera).ok_or(PoseError::BehindCamera)?;
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut rejections = 0;
    let mut it = 0;
    'outer: while it < iterations {
        let jtj = j.transpose() * j;
        let g = j.transpose() * r;
        // first-order optimality: the gradient Jᵀr vanishes relative to ‖J‖·‖r‖ (rounding level
        // of the 8 residuals), or the corners are fitted exactly
        if cost == 0.0 || g.norm() <= REFINE_GRADIENT_TOLERANCE * j.norm() * r.norm() {
            break;
        }
        loop {
            if it >= iterations {
                break 'outer;
            }
            it += 1;
            let mut damped = jtj;
            for k in 0..6 {
                // Marquardt scaling; the absolute floor keeps a zero column (cannot happen for
                // four points in front of the camera) from making the system singular.
                damped[(k, k)] += lambda * jtj[(k, k)].max(1e-300);
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = -chol.solve(&g);
            let candidate = x + step;
            let better = residuals(&candidate, &object, corners_px, camera)
                .map(|(nr, nj)| (nr.norm_squared(), nr, nj))
                .filter(|(nc, _, _)| *nc < cost);
            match better {
                Some((nc, nr, nj)) => {
                    // converged: a negligible step, or a cost decrease at the rounding level of the
                    // cost itself (≈ 8 residuals of ≈ 1 px, relative 1e-15)
                    let negligible = step.norm() <= REFINE_STEP_TOLERANCE * (1e-15 + x.norm())
                        || cost - nc <= REFINE_COST_TOLERANCE * cost;
                    (x, r, j, cost) = (candidate, nr, nj, nc);
                    lambda = (lambda / 10.0).max(1e-15);
                    rejections = 0;
                    if negligible {
                        break 'outer;
                    }
                    break;
                }
                None => {
                    rejections += 1;
                    if rejections >= REFINE_MAX_REJECTIONS
                        || step.norm() <= REFINE_STEP_TOLERANCE * (1e-15 + x.norm())
                        || lambda > 1e15
                    {
                        break 'outer; // converged: no damping improves the error
                    }
                    lambda *= 10.0;
                }
            }
        }
    }
    let mut rvec = Vector3::new(x[0], x[1], x[2]);
    if rvec.norm() > std::f64::consts::PI {
        rvec = rvec_from_matrix(&matrix_from_rvec(&rvec)); // same rotation, angle back in [0, π]
    }
    let tvec = Vector3::new(x[3], x[4], x[5]);
    Ok(PlanarPose {
        rvec,
        tvec,
        reprojection_error_px: reprojection_error_px(&rvec, &tvec, corners_px, side_m, camera),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel::from_hfov(640, 480, 95f64.to_radians())
    }

    fn project(rvec: &Vector3<f64>, tvec: &Vector3<f64>, side_m: f64, cam: &CameraModel) -> [[f64; 2]; 4] {
        let rot = matrix_from_rvec(rvec);
        square_object_points(side_m).map(|p| {
            let pc = rot * p + tvec;
            cam.project(&[pc.x, pc.y, pc.z]).unwrap_or([f64::NAN; 2])
        })
    }

    #[test]
    fn exact_corners_give_the_true_pose() {
        let cam = camera();
        let rvec = Vector3::new(2.8, 0.4, -0.3);
        let tvec = Vector3::new(0.7, -0.4, 5.0);
        let corners = project(&rvec, &tvec, 1.0, &cam);
        let sol = solve_square(&corners, 1.0, &cam).unwrap_or_else(|e| panic!("{e}"));
        // closed form on exact data: only rounding (≈1e-15 relative, amplified by the conditioning
        // of a 5 m pose from a ~100 px square) remains
        assert!((sol.best.rvec - rvec).norm() < 1e-9, "{:?}", sol.best);
        assert!((sol.best.tvec - tvec).norm() < 1e-9 * tvec.norm());
        assert!(sol.best.reprojection_error_px < 1e-9);
        assert!(sol.alternative.reprojection_error_px > 1e-3, "the flipped pose does not fit exactly");
        assert!(sol.ambiguity_ratio < 1e-6);
    }

    #[test]
    fn degenerate_input_is_a_typed_error() {
        let cam = camera();
        let good = [[100.0, 100.0], [200.0, 100.0], [200.0, 200.0], [100.0, 200.0]];
        assert!(solve_square(&good, 1.0, &cam).is_ok());
        let collinear = [[100.0, 100.0], [150.0, 100.0], [200.0, 100.0], [100.0, 200.0]];
        assert!(matches!(solve_square(&collinear, 1.0, &cam), Err(PoseError::Degenerate { .. })));
        let point = [[100.0, 100.0]; 4];
        assert!(matches!(solve_square(&point, 1.0, &cam), Err(PoseError::Degenerate { .. })));
        let bowtie = [[100.0, 100.0], [200.0, 200.0], [200.0, 100.0], [100.0, 200.0]];
        assert!(matches!(solve_square(&bowtie, 1.0, &cam), Err(PoseError::Degenerate { .. })));
        let mut nan = good;
        nan[2][1] = f64::NAN;
        assert!(matches!(solve_square(&nan, 1.0, &cam), Err(PoseError::NotFinite { .. })));
        for side in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(solve_square(&good, side, &cam), Err(PoseError::InvalidSide { .. })), "{side}");
        }
        let mut bad_cam = cam;
        bad_cam.fx = 0.0;
        assert!(matches!(solve_square(&good, 1.0, &bad_cam), Err(PoseError::Camera(_))));
        let pose = solve_square(&good, 1.0, &cam).unwrap_or_else(|e| panic!("{e}")).best;
        let behind = PlanarPose { tvec: -pose.tvec, ..pose };
        assert_eq!(refine(&behind, &good, 1.0, &cam, 10), Err(PoseError::BehindCamera));
    }

    #[test]
    fn refine_reduces_the_error_of_a_perturbed_pose_and_never_increases_it() {
        let mut cam = camera();
        cam.dist = [-0.2, 0.05, 0.001, -0.001, 0.0];
        let rvec = Vector3::new(2.5, -0.6, 0.2);
        let tvec = Vector3::new(-0.5, 0.3, 3.0);
        let corners = project(&rvec, &tvec, 0.5, &cam);
        let start =
            PlanarPose { rvec: rvec + Vector3::new(0.02, -0.01, 0.01), tvec: tvec * 1.03, reprojection_error_px: 0.0 };
        let refined = refine(&start, &corners, 0.5, &cam, 50).unwrap_or_else(|e| panic!("{e}"));
        // exact corners: the minimum is the true pose (zero error); LM converges quadratically
        assert!(refined.reprojection_error_px < 1e-9, "{refined:?}");
        assert!((refined.rvec - rvec).norm() < 1e-9 && (refined.tvec - tvec).norm() < 1e-9);
        let zero = refine(&start, &corners, 0.5, &cam, 0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((zero.rvec, zero.tvec), (start.rvec, start.tvec));
        assert!(zero.reprojection_error_px > refined.reprojection_error_px);
    }

    #[test]
    fn a_normal_prior_picks_the_matching_solution() {
        let cam = camera();
        let rvec = Vector3::new(2.9, 0.5, 0.1);
        let tvec = Vector3::new(0.2, 0.1, 8.0);
        let sol = solve_square(&project(&rvec, &tvec, 0.5, &cam), 0.5, &cam).unwrap_or_else(|e| panic!("{e}"));
        for p in [sol.best, sol.alternative] {
            let n = matrix_from_rvec(&p.rvec).column(2).into_owned();
            assert_eq!(sol.closest_to_normal(&n), &p);
        }
        assert_eq!(sol.closest_to_normal(&Vector3::new(f64::NAN, 0.0, 0.0)), &sol.best);
    }

    #[test]
    fn camera_from_marker_maps_the_object_points_like_rvec_tvec() {
        let p = PlanarPose {
            rvec: Vector3::new(0.3, 2.9, -0.2),
            tvec: Vector3::new(1.0, 2.0, 9.0),
            reprojection_error_px: 0.0,
        };
        let rot = matrix_from_rvec(&p.rvec);
        for o in square_object_points(0.8) {
            let typed = p.camera_from_marker() * touchdown_core::Point::<Marker>::from_vector(o);
            assert!((typed.coords - (rot * o + p.tvec)).norm() < 1e-12);
        }
    }
}
