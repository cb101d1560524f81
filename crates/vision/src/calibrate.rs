//! Camera calibration from views of a planar target (Zhang's method, refined by
//! Levenberg–Marquardt), as OpenCV's `calibrateCameraExtended`.
//!
//! # Method
//! 1. **Homographies**: per view, object plane (X, Y) → pixels by the normalised DLT (Hartley
//!    normalisation of both point sets, SVD).
//! 2. **Zhang's closed form**: each homography gives two linear constraints on
//!    `B = K⁻ᵀK⁻¹` (`h1ᵀBh2 = 0`, `h1ᵀBh1 = h2ᵀBh2`), plus one for zero skew; B is the
//!    right singular vector of the smallest singular value, K follows in closed form. Done in
//!    pixel coordinates scaled to ≈ [−1, 1] so that the singular values are comparable. The same
//!    singular values detect a **degenerate set of views**: views whose board planes are all parallel
//!    give no more than two independent constraints between them ([`CalibrationError::DegenerateViews`]).
//!    With [`CalibrationOptions::fix_principal_point`] (or when the closed form is not positive
//!    definite) the principal point is taken at the image centre `((w−1)/2, (h−1)/2)` and only the
//!    focal lengths are solved from the same constraints, as OpenCV's initialisation does.
//! 3. **Extrinsics**: per view from `K⁻¹H` (columns normalised, rotation re-orthonormalised by
//!    SVD), then refined per view by a pose-only LM with the intrinsics fixed.
//! 4. **Joint LM** over the free intrinsics (fx, fy, cx, cy, k1, k2, p1, p2, k3) and every view's
//!    (rvec, tvec). The normal equations have an arrow structure: a dense p×p intrinsic block, a
//!    6×6 block per view, and their coupling; the step is solved by the Schur complement on the
//!    intrinsics (cost O(views · 6³ + p³) per iteration instead of O((p + 6·views)³)). Marquardt
//!    damping `λ·diag(JᵀJ)`.
//! 5. **Uncertainty**: `σ² = Σ r² / (2N − P)` (N points, P free parameters), covariance
//!    `σ² (JᵀJ)⁻¹` at the optimum (the intrinsic block is the inverse Schur complement, each view's
//!    block follows from it) — what `calibrateCameraExtended` reports as standard deviations.
//! 6. **Outlier views**: a view whose RMS reprojection error exceeds
//!    [`CalibrationOptions::outlier_factor`] (default 3) times the median per-view RMS is flagged
//!    (kept in the solution; the caller decides whether to drop it and recalibrate).
//!
//! RMS conventions are OpenCV's: overall `sqrt(Σ|r|² / N)`, per view `sqrt(Σ_view |r|² / N_view)`
//! with `|r|` the pixel distance.

// NaN-rejecting checks are written `!(x > 0.0)` on purpose (a NaN must fail them).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use crate::camera::CameraModel;
use crate::rodrigues::{matrix_from_rvec, rvec_from_matrix};

/// Why a calibration could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Fewer usable views than the method needs (3).
    #[error("calibration needs at least {needed} views, got {got}")]
    TooFewViews {
        /// Views given.
        got: usize,
        /// Views needed.
        needed: usize,
    },
    /// A view does not have one image point per object point.
    #[error("view {view} has {got} image points, the target has {expected}")]
    PointCountMismatch {
        /// Index of the view.
        view: usize,
        /// Points in the view.
        got: usize,
        /// Object points.
        expected: usize,
    },
    /// The target has fewer than 4 points.
    #[error("the calibration target needs at least 4 points, got {0}")]
    TooFewPoints(usize),
    /// An input coordinate is NaN or infinite.
    #[error("{what} contains a non-finite coordinate")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// The object points are not on the plane z = 0.
    #[error("object points must lie on the plane z = 0 (point {index} has z = {z})")]
    ObjectNotPlanar {
        /// First offending point.
        index: usize,
        /// Its z.
        z: f64,
    },
    /// The image size is zero.
    #[error("image size must be > 0, got {width}×{height}")]
    InvalidImageSize {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },
    /// The views do not determine the camera (e.g. all board planes parallel).
    #[error("degenerate set of views: {reason}")]
    DegenerateViews {
        /// What was detected, with the figure.
        reason: String,
    },
    /// An option is out of range.
    #[error("invalid calibration option: {0}")]
    InvalidOption(&'static str),
    /// The optimisation produced a non-finite or invalid camera.
    #[error("calibration failed: {0}")]
    Failed(String),
}

/// Options of [`calibrate`], mirroring OpenCV's `CALIB_*` flags.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOptions {
    /// Keep k3 at its initial value (0, or the guess's) — `CALIB_FIX_K3`. Default false.
    pub fix_k3: bool,
    /// Keep k1 fixed — `CALIB_FIX_K1`. Default false.
    pub fix_k1: bool,
    /// Keep k2 fixed — `CALIB_FIX_K2`. Default false.
    pub fix_k2: bool,
    /// p1 = p2 = 0, fixed — `CALIB_ZERO_TANGENT_DIST`. Default false.
    pub zero_tangent_dist: bool,
    /// `Some(r)`: fx = r · fy throughout, only fy is estimated — `CALIB_FIX_ASPECT_RATIO` with the
    /// ratio of the input camera matrix. Default `None`.
    pub fix_aspect_ratio: Option<f64>,
    /// Keep the principal point fixed (at the image centre `((w−1)/2, (h−1)/2)`, or at the guess's) —
    /// `CALIB_FIX_PRINCIPAL_POINT`. Default false.
    pub fix_principal_point: bool,
    /// Start from this camera instead of Zhang's closed form — `CALIB_USE_INTRINSIC_GUESS`.
    /// Its image size must match. Default `None`.
    pub intrinsic_guess: Option<CameraModel>,
    /// Joint LM iterations at most (default 100).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this relative amount (default 1e-12).
    pub relative_tolerance: f64,
    /// A view is flagged as an outlier when its RMS exceeds this many times the median per-view
    /// RMS (default 3).
    pub outlier_factor: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self {
            fix_k3: false,
            fix_k1: false,
            fix_k2: false,
            zero_tangent_dist: false,
            fix_aspect_ratio: None,
            fix_principal_point: false,
            intrinsic_guess: None,
            max_iterations: 100,
            relative_tolerance: 1e-12,
            outlier_factor: 3.0,
        }
    }
}

/// One view of the calibration result.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCalibration {
    /// Rotation vector, target → camera (`p_camera = R(rvec) p_target + tvec`).
    pub rvec: [f64; 3],
    /// Translation target → camera (object-point units).
    pub tvec: [f64; 3],
    /// RMS reprojection error of this view (px).
    pub rms_px: f64,
    /// Standard deviations of (rvec, tvec) (rad, object units).
    pub std_pose: [f64; 6],
    /// Flagged as an outlier (RMS > outlier_factor × median per-view RMS).
    pub outlier: bool,
}

/// Result of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The estimated camera (image size as given).
    pub camera: CameraModel,
    /// Overall RMS reprojection error (px), as `calibrateCamera` returns.
    pub rms_px: f64,
    /// Standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3 (0 for fixed parameters; with a
    /// fixed aspect ratio fx's is r times fy's).
    pub std_intrinsics: [f64; 9],
    /// Per view: pose, RMS, uncertainty, outlier flag.
    pub views: Vec<ViewCalibration>,
    /// Joint LM iterations performed.
    pub iterations: usize,
    /// Residual variance σ² used for the standard deviations (px²).
    pub residual_variance_px2: f64,
}

impl Calibration {
    /// Indices of the views flagged as outliers.
    pub fn outlier_views(&self) -> Vec<usize> {
        self.views.iter().enumerate().filter(|(_, v)| v.outlier).map(|(i, _)| i).collect()
    }
}

/// OpenCV's object points for a chessboard of `cols × rows` inner corners: corner (row i,
/// column j) at `(j·square, i·square, 0)`, row-major — the order of
/// [`crate::chessboard::find_chessboard`].
pub fn chessboard_object_points(cols: usize, rows: usize, square: f64) -> Vec<[f64; 3]> {
    (0..rows).flat_map(|i| (0..cols).map(move |j| [j as f64 * square, i as f64 * square, 0.0])).collect()
}

/// Calibrates a camera from `views` (image points of each view, in the order of
/// `object_points`) of a planar target (`object_points` on z = 0), images of `image_size`
/// (width, height) pixels.
pub fn calibrate(
    views: &[Vec<[f64; 2]>],
    object_points: &[[f64; 3]],
    image_size: (u32, u32),
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    let (w, h) = image_size;
    validate_inputs(views, object_points, image_size, options)?;
    // 1–2. initial intrinsics
    let homographies: Vec<Matrix3<f64>> = views
        .iter()
        .map(|v| homography(object_points, v))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| CalibrationError::DegenerateViews { reason: "a view's homography is singular".into() })?;
    let mut theta: [f64; 9] = match &options.intrinsic_guess {
        Some(g) => [g.fx, g.fy, g.cx, g.cy, g.dist[0], g.dist[1], g.dist[2], g.dist[3], g.dist[4]],
        None => {
            let centre = [(w as f64 - 1.0) * 0.5, (h as f64 - 1.0) * 0.5];
            let k = if options.fix_principal_point {
                focal_with_known_centre(&homographies, centre, options.fix_aspect_ratio)?
            } else {
                match zhang(&homographies, image_size)? {
                    Some(k) => k,
                    None => focal_with_known_centre(&homographies, centre, options.fix_aspect_ratio)?,
                }
            };
            let mut k = k;
            if let Some(r) = options.fix_aspect_ratio {
                // keep the geometric mean, impose the ratio
                let f = (k[0] * k[1]).sqrt();
                k[1] = f / r.sqrt();
                k[0] = r * k[1];
            }
            [k[0], k[1], k[2], k[3], 0.0, 0.0, 0.0, 0.0, 0.0]
        }
    };
    if options.zero_tangent_dist {
        theta[6] = 0.0;
        theta[7] = 0.0;
    }
    let cam0 = camera_of(&theta, image_size);
    // 3. extrinsics per view
    let mut poses: Vec<[f64; 6]> = Vec::with_capacity(views.len());
    for (v, hmg) in views.iter().zip(&homographies) {
        let pose0 = if options.intrinsic_guess.is_some() {
            // the guess has distortion: use the homography of undistorted points
            let und: Option<Vec<[f64; 2]>> = v
                .iter()
                .map(|p| cam0.undistort_pixel(*p).ok().map(|n| [n[0] * cam0.fx + cam0.cx, n[1] * cam0.fy + cam0.cy]))
                .collect();
            let hu = und.and_then(|u| homography(object_points, &u)).unwrap_or(*hmg);
            pose_from_homography(&cam0, &hu)
        } else {
            pose_from_homography(&cam0, hmg)
        };
        poses.push(pose0);
    }
    check_not_all_parallel(&poses)?;
    let obj: Vec<Vector3<f64>> = object_points.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect();
    // pose-only refinement with the initial intrinsics
    let fixed_all = ParamMap::new(&theta, &FreeSet::none());
    for (k, v) in views.iter().enumerate() {
        let mut one = vec![poses[k]];
        let mut th = theta;
        lm(&mut th, &mut one, std::slice::from_ref(v), &obj, &fixed_all, image_size, 20, 1e-10);
        if one[0].iter().all(|x| x.is_finite()) {
            poses[k] = one[0];
        }
    }
    // 4. joint LM
    let free = FreeSet::from_options(options);
    let map = ParamMap::new(&theta, &free);
    let iterations =
        lm(&mut theta, &mut poses, views, &obj, &map, image_size, options.max_iterations, options.relative_tolerance);
    let camera = camera_of(&theta, image_size);
    camera.validate().map_err(|e| CalibrationError::Failed(format!("the optimised camera is invalid: {e}")))?;
    // 5. residuals, uncertainty
    let sys = normal_equations(&camera, &poses, views, &obj, &map)
        .ok_or_else(|| CalibrationError::Failed("a target point projects behind the camera at the optimum".into()))?;
    let n_points: usize = views.iter().map(|v| v.len()).sum();
    let n_free = map.p + 6 * views.len();
    let dof = (2 * n_points).saturating_sub(n_free).max(1);
    let sigma2 = sys.cost / dof as f64;
    let (std_free, std_poses) = uncertainty(&sys, sigma2)?;
    let mut std_intrinsics = [0.0; 9];
    for (c, s) in std_free.iter().enumerate() {
        for (r, out) in std_intrinsics.iter_mut().enumerate() {
            if map.m[(r, c)] != 0.0 {
                *out = map.m[(r, c)].abs() * s;
            }
        }
    }
    let rms_px = (sys.cost / n_points as f64).sqrt();
    let per_view: Vec<f64> = sys.view_cost.iter().zip(views).map(|(c, v)| (c / v.len() as f64).sqrt()).collect();
    let median = median_of(&per_view);
    let views_out = per_view
        .iter()
        .zip(&poses)
        .zip(&std_poses)
        .map(|((&rms, pose), sp)| ViewCalibration {
            rvec: [pose[0], pose[1], pose[2]],
            tvec: [pose[3], pose[4], pose[5]],
            rms_px: rms,
            std_pose: *sp,
            outlier: rms > options.outlier_factor * median,
        })
        .collect();
    Ok(Calibration { camera, rms_px, std_intrinsics, views: views_out, iterations, residual_variance_px2: sigma2 })
}

fn validate_inputs(
    views: &[Vec<[f64; 2]>],
    object_points: &[[f64; 3]],
    (w, h): (u32, u32),
    options: &CalibrationOptions,
) -> Result<(), CalibrationError> {
    if w == 0 || h == 0 {
        return Err(CalibrationError::InvalidImageSize { width: w, height: h });
    }
    if views.len() < 3 {
        return Err(CalibrationError::TooFewViews { got: views.len(), needed: 3 });
    }
    if object_points.len() < 4 {
        return Err(CalibrationError::TooFewPoints(object_points.len()));
    }
    if !object_points.iter().flatten().all(|v| v.is_finite()) {
        return Err(CalibrationError::NotFinite { what: "object points" });
    }
    let scale = object_points.iter().flat_map(|p| [p[0].abs(), p[1].abs()]).fold(0.0, f64::max).max(1e-300);
    if let Some((index, p)) = object_points.iter().enumerate().find(|(_, p)| p[2].abs() > 1e-9 * scale) {
        return Err(CalibrationError::ObjectNotPlanar { index, z: p[2] });
    }
    for (view, v) in views.iter().enumerate() {
        if v.len() != object_points.len() {
            return Err(CalibrationError::PointCountMismatch { view, got: v.len(), expected: object_points.len() });
        }
        if !v.iter().flatten().all(|x| x.is_finite()) {
            return Err(CalibrationError::NotFinite { what: "image points" });
        }
    }
    if let Some(r) = options.fix_aspect_ratio
        && !(r.is_finite() && r > 0.0)
    {
        return Err(CalibrationError::InvalidOption("fix_aspect_ratio must be a finite ratio > 0"));
    }
    if let Some(g) = &options.intrinsic_guess {
        g.validate().map_err(|_| CalibrationError::InvalidOption("intrinsic_guess is not a valid camera"))?;
        if (g.width, g.height) != (w, h) {
            return Err(CalibrationError::InvalidOption("intrinsic_guess has another image size"));
        }
    }
    if !(options.outlier_factor.is_finite() && options.outlier_factor > 0.0) {
        return Err(CalibrationError::InvalidOption("outlier_factor must be > 0"));
    }
    if !(options.relative_tolerance >= 0.0) {
        return Err(CalibrationError::InvalidOption("relative_tolerance must be ≥ 0"));
    }
    Ok(())
}

fn median_of(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn camera_of(t: &[f64; 9], (w, h): (u32, u32)) -> CameraModel {
    CameraModel { fx: t[0], fy: t[1], cx: t[2], cy: t[3], dist: [t[4], t[5], t[6], t[7], t[8]], width: w, height: h }
}

/// Normalising similarity of a point set: centroid to 0, mean distance √2.
fn normaliser(pts: &[[f64; 2]]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let d = pts.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// Homography object (X, Y) → pixel by the normalised DLT; `None` if degenerate.
fn homography(object: &[[f64; 3]], image: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let op: Vec<[f64; 2]> = object.iter().map(|p| [p[0], p[1]]).collect();
    let to = normaliser(&op);
    let ti = normaliser(image);
    let n = op.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 9);
    for (k, (o, i)) in op.iter().zip(image).enumerate() {
        let x = to[(0, 0)] * o[0] + to[(0, 2)];
        let y = to[(1, 1)] * o[1] + to[(1, 2)];
        let u = ti[(0, 0)] * i[0] + ti[(0, 2)];
        let v = ti[(1, 1)] * i[1] + ti[(1, 2)];
        let r0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for c in 0..9 {
            a[(2 * k, c)] = r0[c];
            a[(2 * k + 1, c)] = r1[c];
        }
    }
    let h = smallest_right_singular_vector(&a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = ti.try_inverse()? * hn * to;
    let s = hm[(2, 2)];
    if !s.is_finite() || s.abs() < 1e-300 {
        return None;
    }
    let hm = hm / s;
    hm.iter().all(|v| v.is_finite()).then_some(hm)
}

/// Right singular vector of the smallest singular value (via the eigenvectors of AᵀA).
fn smallest_right_singular_vector(a: &DMatrix<f64>) -> Option<DVector<f64>> {
    let ata = a.transpose() * a;
    let eig = nalgebra::SymmetricEigen::new(ata);
    let (k, _) = eig.eigenvalues.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1))?;
    Some(eig.eigenvectors.column(k).into_owned())
}

/// Zhang's closed form. `Ok(None)` when B is not positive definite (fall back to a known centre).
fn zhang(hs: &[Matrix3<f64>], (w, h): (u32, u32)) -> Result<Option<[f64; 4]>, CalibrationError> {
    // pixel → scaled coordinates: u' = (u − w/2)/s, s = max(w, h)/2
    let s = w.max(h) as f64 / 2.0;
    let n = Matrix3::new(1.0 / s, 0.0, -(w as f64) / 2.0 / s, 0.0, 1.0 / s, -(h as f64) / 2.0 / s, 0.0, 0.0, 1.0);
    let vrow = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 6] {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    let mut a = DMatrix::<f64>::zeros(2 * hs.len() + 1, 6);
    for (k, hm) in hs.iter().enumerate() {
        let mut hn = n * hm;
        // each homography scaled to unit Frobenius norm so that every view weighs the same
        let f = hn.norm();
        hn /= f;
        let v12 = vrow(&hn, 0, 1);
        let v11 = vrow(&hn, 0, 0);
        let v22 = vrow(&hn, 1, 1);
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // zero skew: B12 = 0 (weight 1, comparable to the unit-norm rows above)
    a[(2 * hs.len(), 1)] = 1.0;
    let ata = a.transpose() * &a;
    let eig = nalgebra::SymmetricEigen::new(ata);
    let mut ev: Vec<(f64, usize)> = eig.eigenvalues.iter().copied().enumerate().map(|(i, e)| (e.max(0.0), i)).collect();
    ev.sort_by(|x, y| x.0.total_cmp(&y.0));
    // singular values of A: the smallest is the solution; the second smallest must be well above
    // zero or the constraints leave a family of solutions (all planes parallel: rank ≤ 3 of 5)
    let (s_max, s_second) = (ev[5].0.sqrt(), ev[1].0.sqrt());
    let ratio = s_second / s_max;
    if ratio < DEGENERATE_RATIO {
        return Err(CalibrationError::DegenerateViews {
            reason: format!(
                "the homographies constrain the intrinsics in fewer than 5 independent ways \
                 (singular value ratio {ratio:.1e}); are all board views parallel? tilt the board \
                 differently between views"
            ),
        });
    }
    let b = eig.eigenvectors.column(ev[0].1);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den.abs() < 1e-300 || b11.abs() < 1e-300 {
        return Ok(None);
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return Ok(None);
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let u0 = -b13 * alpha2 / lambda;
    // back to pixels
    let fx = alpha * s;
    let fy = beta * s;
    let cx = u0 * s + w as f64 / 2.0;
    let cy = v0 * s + h as f64 / 2.0;
    let ok = [fx, fy, cx, cy].iter().all(|v| v.is_finite())
        && cx > -(w as f64)
        && cx < 2.0 * w as f64
        && cy > -(h as f64)
        && cy < 2.0 * h as f64;
    Ok(ok.then_some([fx, fy, cx, cy]))
}

/// Below this ratio of the second smallest to the largest singular value of Zhang's system the
/// views are taken as degenerate. With n ≥ 3 well-tilted views the ratio is 1e-2..1e-1; views
/// that are all parallel give ≈ 1e-6 (only corner noise breaks the exact rank deficiency).
const DEGENERATE_RATIO: f64 = 1e-3;

/// Focal lengths with the principal point known (OpenCV's initialisation): the orthogonality
/// constraints of every homography, linear in 1/fx², 1/fy², solved in least squares.
fn focal_with_known_centre(
    hs: &[Matrix3<f64>],
    c: [f64; 2],
    aspect: Option<f64>,
) -> Result<[f64; 4], CalibrationError> {
    let t = Matrix3::new(1.0, 0.0, -c[0], 0.0, 1.0, -c[1], 0.0, 0.0, 1.0);
    let mut a = DMatrix::<f64>::zeros(2 * hs.len(), 2);
    let mut b = DVector::<f64>::zeros(2 * hs.len());
    for (k, hm) in hs.iter().enumerate() {
        let hn = t * hm;
        // h1ᵀ B h2 = 0 and h1ᵀ B h1 − h2ᵀ B h2 = 0 with B = diag(a, b, 1)
        let (h1, h2) = (hn.column(0), hn.column(1));
        // scale each view's equations to comparable magnitude
        let sc = 1.0 / (h1[2].abs() + h2[2].abs()).max(1e-300).powi(2);
        a[(2 * k, 0)] = h1[0] * h2[0] * sc;
        a[(2 * k, 1)] = h1[1] * h2[1] * sc;
        b[2 * k] = -h1[2] * h2[2] * sc;
        a[(2 * k + 1, 0)] = (h1[0] * h1[0] - h2[0] * h2[0]) * sc;
        a[(2 * k + 1, 1)] = (h1[1] * h1[1] - h2[1] * h2[1]) * sc;
        b[2 * k + 1] = -(h1[2] * h1[2] - h2[2] * h2[2]) * sc;
    }
    let degenerate = || CalibrationError::DegenerateViews {
        reason: "the views do not determine the focal length (boards seen without tilt?)".into(),
    };
    let (ia, ib) = match aspect {
        Some(r) => {
            // fx = r fy → 1/fx² = (1/r²) 1/fy²: one unknown
            let col = a.column(0) / (r * r) + a.column(1);
            let den = col.dot(&col);
            if den <= 0.0 {
                return Err(degenerate());
            }
            let ib = col.dot(&b) / den;
            (ib / (r * r), ib)
        }
        None => {
            let ata = a.transpose() * &a;
            let sol = ata.try_inverse().ok_or_else(degenerate)? * a.transpose() * &b;
            (sol[0], sol[1])
        }
    };
    if !(ia > 0.0 && ib > 0.0) {
        return Err(degenerate());
    }
    Ok([1.0 / ia.sqrt(), 1.0 / ib.sqrt(), c[0], c[1]])
}

/// Pose of a view from its homography and K (distortion ignored).
fn pose_from_homography(cam: &CameraModel, hm: &Matrix3<f64>) -> [f64; 6] {
    let kinv = Matrix3::new(1.0 / cam.fx, 0.0, -cam.cx / cam.fx, 0.0, 1.0 / cam.fy, -cam.cy / cam.fy, 0.0, 0.0, 1.0);
    let m = kinv * hm;
    let (c1, c2, c3) = (m.column(0).into_owned(), m.column(1).into_owned(), m.column(2).into_owned());
    let mut lambda = 2.0 / (c1.norm() + c2.norm());
    if c3[2] * lambda < 0.0 {
        lambda = -lambda; // the target is in front of the camera
    }
    let r1 = c1 * lambda;
    let r2 = c2 * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = r.svd(true, true);
    let rot = match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => {
            let mut q = u * vt;
            if q.determinant() < 0.0 {
                let mut u2 = u;
                u2.column_mut(2).neg_mut();
                q = u2 * vt;
            }
            q
        }
        _ => Matrix3::identity(),
    };
    let rv = rvec_from_matrix(&rot);
    let t = c3 * lambda;
    [rv[0], rv[1], rv[2], t[0], t[1], t[2]]
}

/// All board normals within 1° of each other → degenerate (Zhang's degenerate configuration,
/// checked on the initial poses where the closed form was not used).
fn check_not_all_parallel(poses: &[[f64; 6]]) -> Result<(), CalibrationError> {
    let normals: Vec<Vector3<f64>> =
        poses.iter().map(|p| matrix_from_rvec(&Vector3::new(p[0], p[1], p[2])) * Vector3::z()).collect();
    let mut max_angle: f64 = 0.0;
    for a in &normals {
        for b in &normals {
            max_angle = max_angle.max(a.dot(b).clamp(-1.0, 1.0).acos());
        }
    }
    if max_angle < 1f64.to_radians() {
        return Err(CalibrationError::DegenerateViews {
            reason: format!(
                "all board planes are parallel (largest angle between views {:.2}°); tilt the board differently between views",
                max_angle.to_degrees()
            ),
        });
    }
    Ok(())
}

/// Which intrinsics are free.
struct FreeSet {
    free: [bool; 9],
    aspect: Option<f64>,
}

impl FreeSet {
    fn none() -> Self {
        Self { free: [false; 9], aspect: None }
    }
    fn from_options(o: &CalibrationOptions) -> Self {
        let mut free = [true; 9];
        if o.fix_aspect_ratio.is_some() {
            free[0] = false; // fx follows fy
        }
        if o.fix_principal_point {
            free[2] = false;
            free[3] = false;
        }
        if o.fix_k1 {
            free[4] = false;
        }
        if o.fix_k2 {
            free[5] = false;
        }
        if o.zero_tangent_dist {
            free[6] = false;
            free[7] = false;
        }
        if o.fix_k3 {
            free[8] = false;
        }
        Self { free, aspect: o.fix_aspect_ratio }
    }
}

/// θ = θ₀ + M δ: the 9 intrinsics as an affine function of the p free parameters.
struct ParamMap {
    p: usize,
    m: DMatrix<f64>,
}

impl ParamMap {
    fn new(_theta: &[f64; 9], f: &FreeSet) -> Self {
        let cols: Vec<usize> = (0..9).filter(|&i| f.free[i]).collect();
        let mut m = DMatrix::<f64>::zeros(9, cols.len());
        for (c, &i) in cols.iter().enumerate() {
            m[(i, c)] = 1.0;
            if let (1, Some(r)) = (i, f.aspect) {
                m[(0, c)] = r;
            }
        }
        Self { p: cols.len(), m }
    }
}

/// Normal equations of the arrow-structured problem at the current estimate.
struct Normal {
    /// JᵀJ intrinsic block (p×p), coupling blocks (p×6 per view), pose blocks (6×6 per view).
    u: DMatrix<f64>,
    w: Vec<DMatrix<f64>>,
    v: Vec<Matrix6<f64>>,
    /// Jᵀr.
    gu: DVector<f64>,
    gv: Vec<Vector6<f64>>,
    /// Σ r², and per view.
    cost: f64,
    view_cost: Vec<f64>,
}

fn normal_equations(
    cam: &CameraModel,
    poses: &[[f64; 6]],
    views: &[Vec<[f64; 2]>],
    obj: &[Vector3<f64>],
    map: &ParamMap,
) -> Option<Normal> {
    let p = map.p;
    let mut u = DMatrix::<f64>::zeros(p, p);
    let mut gu = DVector::<f64>::zeros(p);
    let mut ws = Vec::with_capacity(views.len());
    let mut vs = Vec::with_capacity(views.len());
    let mut gvs = Vec::with_capacity(views.len());
    let mut cost = 0.0;
    let mut view_cost = Vec::with_capacity(views.len());
    let m_t = map.m.transpose();
    for (pose, pts) in poses.iter().zip(views) {
        let rvec = Vector3::new(pose[0], pose[1], pose[2]);
        let tvec = Vector3::new(pose[3], pose[4], pose[5]);
        let mut w = DMatrix::<f64>::zeros(p, 6);
        let mut v = Matrix6::<f64>::zeros();
        let mut gv = Vector6::<f64>::zeros();
        let mut vc = 0.0;
        // the intrinsic Jacobian in the 9 parameters is accumulated first (9×9, 9×6, 9), then
        // mapped to the free ones once per view
        let mut a99 = SMatrix::<f64, 9, 9>::zeros();
        let mut a96 = SMatrix::<f64, 9, 6>::zeros();
        let mut g9 = SMatrix::<f64, 9, 1>::zeros();
        for (o, obs) in obj.iter().zip(pts) {
            let j = cam.project_with_jacobians(&rvec, &tvec, o)?;
            let r = nalgebra::Vector2::new(j.pixel[0] - obs[0], j.pixel[1] - obs[1]);
            vc += r.norm_squared();
            let jp = j.d_pixel_d_pose;
            let ji = j.d_pixel_d_intrinsics;
            v += jp.transpose() * jp;
            gv += jp.transpose() * r;
            if p > 0 {
                a99 += ji.transpose() * ji;
                a96 += ji.transpose() * jp;
                g9 += ji.transpose() * r;
            }
        }
        if p > 0 {
            let a99d = DMatrix::from_column_slice(9, 9, a99.as_slice());
            let a96d = DMatrix::from_column_slice(9, 6, a96.as_slice());
            let g9d = DVector::from_column_slice(g9.as_slice());
            u += &m_t * a99d * &map.m;
            w = &m_t * a96d;
            gu += &m_t * g9d;
        }
        cost += vc;
        view_cost.push(vc);
        ws.push(w);
        vs.push(v);
        gvs.push(gv);
    }
    Some(Normal { u, w: ws, v: vs, gu, gv: gvs, cost, view_cost })
}

/// Solves the damped normal equations by the Schur complement; returns (δu, δ poses).
fn solve_step(sys: &Normal, lambda: f64) -> Option<(DVector<f64>, Vec<Vector6<f64>>)> {
    let p = sys.u.nrows();
    let damp6 = |m: &Matrix6<f64>| {
        let mut d = *m;
        for i in 0..6 {
            d[(i, i)] += lambda * m[(i, i)].max(1e-12);
        }
        d
    };
    let mut s = sys.u.clone();
    for i in 0..p {
        s[(i, i)] += lambda * sys.u[(i, i)].max(1e-12);
    }
    let mut rhs = -sys.gu.clone();
    let mut vinv = Vec::with_capacity(sys.v.len());
    for ((v, w), gv) in sys.v.iter().zip(&sys.w).zip(&sys.gv) {
        let vi = damp6(v).try_inverse()?;
        if p > 0 {
            let wvi = w * DMatrix::from_column_slice(6, 6, vi.as_slice());
            s -= &wvi * w.transpose();
            rhs += &wvi * DVector::from_column_slice(gv.as_slice());
        }
        vinv.push(vi);
    }
    let du = if p > 0 { s.cholesky()?.solve(&rhs) } else { DVector::zeros(0) };
    let mut dv = Vec::with_capacity(sys.v.len());
    for ((vi, w), gv) in vinv.iter().zip(&sys.w).zip(&sys.gv) {
        let wt_du = if p > 0 {
            let t = w.transpose() * &du;
            Vector6::from_column_slice(t.as_slice())
        } else {
            Vector6::zeros()
        };
        dv.push(vi * (-gv - wt_du));
    }
    Some((du, dv))
}

/// Levenberg–Marquardt over the free intrinsics and the poses; returns the iterations done.
#[allow(clippy::too_many_arguments)]
fn lm(
    theta: &mut [f64; 9],
    poses: &mut [[f64; 6]],
    views: &[Vec<[f64; 2]>],
    obj: &[Vector3<f64>],
    map: &ParamMap,
    size: (u32, u32),
    max_iterations: usize,
    rel_tol: f64,
) -> usize {
    let mut lambda = 1e-3;
    let Some(mut sys) = normal_equations(&camera_of(theta, size), poses, views, obj, map) else { return 0 };
    let mut it = 0;
    while it < max_iterations {
        it += 1;
        let mut accepted = false;
        for _ in 0..12 {
            let Some((du, dv)) = solve_step(&sys, lambda) else {
                lambda *= 10.0;
                continue;
            };
            let mut th = *theta;
            let dth = &map.m * &du;
            for i in 0..9 {
                th[i] += dth[i];
            }
            let new_poses: Vec<[f64; 6]> = poses
                .iter()
                .zip(&dv)
                .map(|(p, d)| {
                    let mut q = *p;
                    for i in 0..6 {
                        q[i] += d[i];
                    }
                    q
                })
                .collect();
            let cam = camera_of(&th, size);
            let trial = if cam.validate().is_ok() { normal_equations(&cam, &new_poses, views, obj, map) } else { None };
            if let Some(ns) = trial
                && ns.cost.is_finite()
                && ns.cost <= sys.cost
            {
                let gain = sys.cost - ns.cost;
                let old = sys.cost;
                *theta = th;
                poses.copy_from_slice(&new_poses);
                sys = ns;
                lambda = (lambda / 10.0).max(1e-15);
                accepted = true;
                if gain <= rel_tol * old {
                    return it;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            break; // no step lowers the cost: at the minimum to machine precision
        }
    }
    it
}

/// Standard deviations of the free intrinsics and of every pose from σ² (JᵀJ)⁻¹.
#[allow(clippy::type_complexity)]
fn uncertainty(sys: &Normal, sigma2: f64) -> Result<(Vec<f64>, Vec<[f64; 6]>), CalibrationError> {
    let p = sys.u.nrows();
    let mut s = sys.u.clone();
    let mut vinv = Vec::with_capacity(sys.v.len());
    for (v, w) in sys.v.iter().zip(&sys.w) {
        let vi = v.try_inverse().ok_or_else(|| CalibrationError::DegenerateViews {
            reason: "a view's pose is not determined by its points".into(),
        })?;
        let vid = DMatrix::from_column_slice(6, 6, vi.as_slice());
        if p > 0 {
            s -= w * &vid * w.transpose();
        }
        vinv.push(vid);
    }
    let s_inv = if p > 0 {
        // conditioning of the intrinsic block in correlation form: parameters the views cannot
        // separate (e.g. focal length and distance with parallel boards) make it singular
        let d: Vec<f64> = (0..p).map(|i| s[(i, i)].max(1e-300).sqrt()).collect();
        let corr = DMatrix::from_fn(p, p, |i, j| s[(i, j)] / (d[i] * d[j]));
        let eig = nalgebra::SymmetricEigen::new(corr.clone());
        let (mn, mx) = eig.eigenvalues.iter().fold((f64::MAX, f64::MIN), |a, &e| (a.0.min(e), a.1.max(e)));
        if !(mn > 1e-13 * mx) {
            return Err(CalibrationError::DegenerateViews {
                reason: format!("the views do not determine all intrinsics (condition {:.1e})", mx / mn.max(1e-300)),
            });
        }
        let ci = corr.try_inverse().ok_or_else(|| CalibrationError::DegenerateViews {
            reason: "the intrinsic normal matrix is singular".into(),
        })?;
        DMatrix::from_fn(p, p, |i, j| ci[(i, j)] / (d[i] * d[j]))
    } else {
        DMatrix::zeros(0, 0)
    };
    let std_u: Vec<f64> = (0..p).map(|i| (s_inv[(i, i)].max(0.0) * sigma2).sqrt()).collect();
    let mut std_v = Vec::with_capacity(sys.v.len());
    for (vi, w) in vinv.iter().zip(&sys.w) {
        let cov = if p > 0 {
            let b = w.transpose() * &s_inv * w;
            vi + vi * b * vi
        } else {
            vi.clone()
        };
        let mut o = [0.0; 6];
        for (i, x) in o.iter_mut().enumerate() {
            *x = (cov[(i, i)].max(0.0) * sigma2).sqrt();
        }
        std_v.push(o);
    }
    Ok((std_u, std_v))
}
