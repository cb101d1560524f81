//! Sec. 4.1: camera calibration from a climbing spiral flight around the chessboard prism.
//!
//! The scene gets the paper's calibration target (a 1.8 × 1.2 × 1.8 m prism with a chessboard of
//! 9 × 6 squares of 0.2 m on its top face, i.e. 8 × 5 inner corners). The simulated vehicle flies a
//! climbing spiral around it with its ordinary PX4-like goto; at every waypoint it settles and the
//! camera takes an image. The images where the whole board is visible and found by
//! [`find_chessboard`] go to [`calibrate`] (Zhang + joint Levenberg–Marquardt, OpenCV's model).
//!
//! # Why the gimbal points at the board
//! With the landing mount (camera looking straight down) every view of a horizontal board is
//! fronto-parallel; for such views Zhang's closed form cannot separate the focal length from the
//! distance (all homographies are similarities), so the calibration is degenerate in f. The
//! paper's gimbal is free to point; during the calibration flight ours is a **look-at gimbal**:
//! it fully compensates the body attitude and points the optical axis at the board centre, offset
//! by a varying aim error (up to ±`aim_jitter_deg` in two directions, so the board also appears
//! near the image edges where the distortion lives) and rolled about the optical axis by up to
//! ±`roll_jitter_deg`. The spiral's climb makes the viewing tilt vary from about 35° to 50° off
//! the board normal. The rendering uses the **true** camera model; the vehicle flies with its
//! normal dynamics and the camera position is the true body position plus the mount's lever arm.
//!
//! # Only the board is rendered
//! Nothing reads a calibration image outside the board: the corners come from the board, and a
//! view counts only when the whole board is in the image. So each capture renders only the
//! sensor window around the prism's top face ([`Renderer::set_window`], margin
//! [`BOARD_WINDOW_MARGIN_PX`]); the rest of the image is 0. Inside the window the pixels are the
//! whole frame's byte for byte, and the detected corners (hence the calibration) are the same as
//! from the whole frame (checked on the default 30-image flight). The oblique views otherwise
//! spend most of their time on the distant ground up to the horizon, which no one looks at.

use anyhow::{Context, Result, bail};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use touchdown_core::frames::{Camera, Ned};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::pose::{Pose, Rotation};
use touchdown_core::rng::Rng;
use touchdown_core::seams::Autopilot;
use touchdown_sim::camera::{IntrinsicsConfig, SimCamera, SimCameraConfig};
use touchdown_sim::render::Renderer;
use touchdown_sim::scene::{Prism, PrismConfig, Scene};
use touchdown_sim::vehicle::SimVehicle;
use touchdown_vision::calibrate::{CalibrationOptions, calibrate, chessboard_object_points};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::chessboard::find_chessboard;

use super::CALIBRATION_STREAM;
use crate::config::SimLandConfig;

/// Which camera is the true one during the experiments.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum TrueCamera {
    /// The configuration's `[camera]` (default: AirSim-like 95° HFOV, no distortion).
    #[default]
    Config,
    /// The paper's Table 2 intrinsics with their distortion (the paper's camera was distorted).
    Table2,
}

impl TrueCamera {
    /// Applies the choice to a configuration (Table 2 replaces the intrinsics only).
    pub fn apply(self, cfg: &mut SimLandConfig) {
        if self == TrueCamera::Table2 {
            cfg.camera.intrinsics = SimCameraConfig::paper_table2().intrinsics;
        }
    }
}

/// Options of the calibration flight.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationFlightOptions {
    /// Images taken (waypoints on the spiral). Default 30.
    pub images: usize,
    /// Turns of the spiral. Default 1.5.
    pub turns: f64,
    /// Horizontal radius of the spiral about the prism centre at the start and the end (m).
    /// Default (2.0, 3.0): the board spans a quarter to a third of the image width.
    pub radius_m: (f64, f64),
    /// Height above the ground at the start and the end (m). Default (3.5, 6.0): 1.7–4.2 m above
    /// the board.
    pub height_m: (f64, f64),
    /// Largest aim offset of the look-at gimbal, per direction (deg). Default 18.
    pub aim_jitter_deg: f64,
    /// Largest roll of the camera about its optical axis (deg). Default 30.
    pub roll_jitter_deg: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for CalibrationFlightOptions {
    fn default() -> Self {
        Self {
            images: 30,
            turns: 1.5,
            radius_m: (2.0, 3.0),
            height_m: (3.5, 6.0),
            aim_jitter_deg: 18.0,
            roll_jitter_deg: 30.0,
            seed: 1,
        }
    }
}

/// Intrinsics in `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Intrinsics {
    /// fx (px).
    pub fx: f64,
    /// fy (px).
    pub fy: f64,
    /// cx (px).
    pub cx: f64,
    /// cy (px).
    pub cy: f64,
    /// [k1, k2, p1, p2, k3].
    pub dist: [f64; 5],
}

impl From<&CameraModel> for Intrinsics {
    fn from(c: &CameraModel) -> Self {
        Self { fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy, dist: c.dist }
    }
}

/// `summary.json`'s `calibration`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CalibrationSummary {
    /// Calibrated fx (px).
    pub fx: f64,
    /// Calibrated fy (px).
    pub fy: f64,
    /// Calibrated cx (px).
    pub cx: f64,
    /// Calibrated cy (px).
    pub cy: f64,
    /// Calibrated distortion [k1, k2, p1, p2, k3].
    pub dist: [f64; 5],
    /// RMS reprojection error of the calibration (px).
    pub rms_px: f64,
    /// The true camera of the simulator.
    #[serde(rename = "true")]
    pub true_camera: Intrinsics,
    /// Images taken.
    pub images: usize,
    /// Images with the whole board visible and detected (used).
    pub views_used: usize,
    /// RMS distance of the detected corners from their ideal projections (px), over the views used.
    pub corner_rms_px: f64,
    /// Worst reprojection error of the calibrated camera against the ideal corners over the views
    /// used, as a calibration-quality check in pixels: max over corners of
    /// |project_calibrated − project_true| at the true board poses.
    pub max_model_error_px: f64,
    /// The 5-coefficient fit folded over inside the image and was repeated with k3 = 0
    /// (OpenCV's CALIB_FIX_K3).
    pub k3_fixed: bool,
}

/// What the calibration produced.
#[derive(Clone, Debug)]
pub struct CalibrationResult {
    /// The summary.
    pub summary: CalibrationSummary,
    /// The calibrated camera.
    pub camera: CameraModel,
    /// A few of the images (index, image), for the report.
    pub sample_images: Vec<(usize, GrayImage)>,
    /// The camera positions of the captures (NED, m) and whether each was used.
    pub captures: Vec<(Vector3<f64>, bool)>,
    /// The prism centre (N, E) (m).
    pub prism_ne_m: [f64; 2],
}

/// A look-at camera orientation: optical axis along `dir` (NED), image x to the right of it
/// (horizontal), then rolled by `roll_rad` about the optical axis. `dir` must not be vertical.
fn look_at(dir: &Vector3<f64>, roll_rad: f64) -> Matrix3<f64> {
    let z = dir.normalize();
    let down = Vector3::new(0.0, 0.0, 1.0);
    let x = down.cross(&z).normalize();
    let y = z.cross(&x);
    let (s, c) = roll_rad.sin_cos();
    let xr = x * c + y * s;
    let yr = -x * s + y * c;
    Matrix3::from_columns(&[xr, yr, z])
}

/// Rotates `dir` by `yaw` about the vertical and by `pitch` about the horizontal axis normal to it.
fn jitter(dir: &Vector3<f64>, yaw_rad: f64, pitch_rad: f64) -> Vector3<f64> {
    let r = look_at(dir, 0.0);
    // in the camera frame: x right, y down, z forward
    let d_cam = Vector3::new(yaw_rad.tan(), pitch_rad.tan(), 1.0);
    r * d_cam
}

/// Flies the spiral, takes the images and calibrates.
pub fn run(cfg: &SimLandConfig, opts: &CalibrationFlightOptions) -> Result<CalibrationResult> {
    if opts.images < 4 {
        bail!("the calibration needs at least 4 images, {} requested", opts.images);
    }
    let seed = super::run_seed(opts.seed, CALIBRATION_STREAM, 0);
    let mut scene_cfg = cfg.scene.clone();
    let prism_cfg = scene_cfg.calibration_target.get_or_insert_with(PrismConfig::default).clone();
    let scene = Scene::new(&scene_cfg, seed).context("scene")?;
    let prism = scene.prism().context("the scene has no calibration target")?;
    let corners_ned = prism.chessboard_corners_ned();
    let (cols, rows) = prism.chessboard_inner_corners();
    let centre_ned = corners_ned.iter().fold(Vector3::zeros(), |a, c| a + Vector3::from(*c)) / corners_ned.len() as f64;
    let camera = SimCamera::new(&cfg.camera).context("camera")?;
    let truth_model = *camera.model();
    let mut renderer = Renderer::new(&scene, &camera).context("renderer")?;
    let mut vehicle = SimVehicle::new(cfg.vehicle.clone(), seed).context("vehicle")?;
    let mut rng = Rng::derive(seed, 1);
    let mut render_rng = Rng::derive(seed, 2);

    let [pn, pe] = prism_cfg.center_ne_m;
    let n = opts.images;
    let waypoints: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            let phi = std::f64::consts::TAU * opts.turns * s;
            let r = opts.radius_m.0 + (opts.radius_m.1 - opts.radius_m.0) * s;
            let h = opts.height_m.0 + (opts.height_m.1 - opts.height_m.0) * s;
            Vector3::new(pn + r * phi.cos(), pe + r * phi.sin(), -h)
        })
        .collect();

    vehicle.arm().context("arming")?;
    vehicle.takeoff(opts.height_m.0).context("takeoff")?;
    let t0 = vehicle.time_s();
    // the takeoff climbs straight up until the climb ends (above half the height: the baro bias
    // makes the true height differ from the commanded one by up to a metre); 60 s is a few metres
    // at MPC_TKO_SPEED with a wide margin
    while vehicle.truth().p_ned_m.z > -0.5 * opts.height_m.0 || vehicle.truth().v_ned_mps.z.abs() > 0.2 {
        if vehicle.time_s() - t0 > 60.0 {
            bail!("the calibration flight did not reach its first height");
        }
        vehicle.step(0.1);
    }
    let obj = chessboard_object_points(cols, rows, prism_cfg.square_m);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    let mut captures = Vec::new();
    let mut sample_images = Vec::new();
    let mut corner_sq = 0.0;
    let mut corner_n = 0usize;
    let mut image = GrayImage::default();
    for (k, wp) in waypoints.iter().enumerate() {
        // face the board (not needed by the gimbal, but what a pilot does)
        let yaw = (pe - wp.y).atan2(pn - wp.x);
        vehicle.goto_ned(wp, Some(yaw)).context("goto")?;
        let t_wp = vehicle.time_s();
        // settle: 0.3 m and 0.3 m/s, or 30 s (a few metres along the spiral take ~5 s)
        loop {
            let s = vehicle.truth();
            if ((s.p_ned_m - wp).norm() < 0.3 && s.v_ned_mps.norm() < 0.3) || vehicle.time_s() - t_wp > 30.0 {
                break;
            }
            vehicle.step(0.1);
        }
        let s = vehicle.truth();
        let lever = s.ned_from_body * Vector3::from(cfg.camera.mount.gimbal_position_m);
        let p_cam = s.p_ned_m + lever;
        let aim = jitter(
            &(centre_ned - p_cam),
            rng.uniform_range(-1.0, 1.0) * opts.aim_jitter_deg.to_radians(),
            rng.uniform_range(-1.0, 1.0) * opts.aim_jitter_deg.to_radians(),
        );
        let rot = look_at(&aim, rng.uniform_range(-1.0, 1.0) * opts.roll_jitter_deg.to_radians());
        let pose: Pose<Ned, Camera> = Pose::from_parts(Rotation::from_matrix(&rot), p_cam);
        // only the board's window is rendered (see the module docs); the window's pixels are the
        // whole frame's byte for byte, and the random stream advances the same for any window
        renderer.set_window(Some(board_window(&renderer, prism, &pose)));
        renderer.render(&pose, &mut render_rng, &mut image).context("rendering")?;
        let ideal = renderer.chessboard_corners_px(&pose).unwrap_or_default();
        let (w, h) = (camera.model().width as f64, camera.model().height as f64);
        let visible: Option<Vec<[f64; 2]>> = ideal
            .iter()
            .map(|c| c.filter(|p| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= w - 1.0 && p[1] <= h - 1.0))
            .collect();
        let mut used = false;
        if let Some(ideal) = visible
            && let Some(found) = find_chessboard(&image, cols, rows).context("chessboard detection")?
        {
            // the detector may number the symmetric grid from either end: compare both
            let err = |order: &mut dyn Iterator<Item = &[f64; 2]>| -> f64 {
                order.zip(&ideal).map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sum()
            };
            let e = err(&mut found.iter()).min(err(&mut found.iter().rev()));
            corner_sq += e;
            corner_n += found.len();
            views.push(found);
            poses.push(pose);
            used = true;
        }
        if sample_images.len() < 4 && used && k % 6 == 0 {
            sample_images.push((k, image.clone()));
        }
        captures.push((p_cam, used));
    }
    if views.len() < 4 {
        bail!("only {} of {} calibration images show the whole board; need at least 4", views.len(), n);
    }
    let size = (camera.model().width, camera.model().height);
    let mut cal = calibrate(&views, &obj, size, &CalibrationOptions::default()).context("calibration")?;
    // The board seen from the spiral never reaches the image corners of the 95° lens, so the
    // 6th-order term k3 is unconstrained there: a fit can make the lens model fold over in the
    // corners (no unique ray per pixel; seen with 30 images, seed 1), which no estimator can use.
    // Then the fit is repeated with k3 = 0 (OpenCV's CALIB_FIX_K3, the usual choice for
    // non-fisheye lenses), and the summary says so.
    let folds = |m: &CameraModel| {
        let cfg = SimCameraConfig { intrinsics: Some(believed_intrinsics(m)), ..camera.config().clone() };
        SimCamera::new(&cfg).is_err()
    };
    let k3_fixed = folds(&cal.camera);
    if k3_fixed {
        cal = calibrate(&views, &obj, size, &CalibrationOptions { fix_k3: true, ..CalibrationOptions::default() })
            .context("calibration with k3 fixed")?;
        if folds(&cal.camera) {
            bail!("the calibrated lens model folds over inside the image even with k3 fixed: {:?}", cal.camera.dist);
        }
    }
    let cam = cal.camera;
    // model error: the calibrated camera against the true one on the true board corners seen
    let mut max_err: f64 = 0.0;
    for pose in &poses {
        for c in &corners_ned {
            let pc = pose.iso.inverse_transform_point(&nalgebra::Point3::new(c[0], c[1], c[2]));
            if let (Some(a), Some(b)) = (cam.project(&[pc.x, pc.y, pc.z]), truth_model.project(&[pc.x, pc.y, pc.z])) {
                max_err = max_err.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
    }
    let summary = CalibrationSummary {
        fx: cam.fx,
        fy: cam.fy,
        cx: cam.cx,
        cy: cam.cy,
        dist: cam.dist,
        rms_px: cal.rms_px,
        true_camera: Intrinsics::from(&truth_model),
        images: n,
        views_used: views.len(),
        corner_rms_px: if corner_n > 0 { (corner_sq / corner_n as f64).sqrt() } else { f64::NAN },
        max_model_error_px: max_err,
        k3_fixed,
    };
    Ok(CalibrationResult { summary, camera: cam, sample_images, captures, prism_ne_m: [pn, pe] })
}

/// Margin of the rendered window around the board's top face (px): twice the 16 px a chessboard
/// corner search and the threshold windows around the board's outer squares reach, and the
/// detector's `ROI_EXACT_MARGIN_PX` (32) for ArUco, so what the detector sees near the board is
/// the whole frame's.
pub const BOARD_WINDOW_MARGIN_PX: f64 = 32.0;

/// The sensor window of a calibration capture: the top face of the prism (the chessboard and its
/// border) projected through the true camera, grown by [`BOARD_WINDOW_MARGIN_PX`]; the whole image
/// when a face corner is behind the camera (the projection then bounds nothing).
fn board_window(renderer: &Renderer, prism: &Prism, pose: &Pose<Ned, Camera>) -> PixelRect {
    let (l, w, h) = (prism.half_length_m, prism.half_width_m, prism.height_m);
    let face = [[l, w], [l, -w], [-l, -w], [-l, w]].map(|[x, y]| renderer.project_ned(pose, &prism.to_ned([x, y, -h])));
    let (width, height) = (renderer.camera().model().width as usize, renderer.camera().model().height as usize);
    match face.into_iter().collect::<Option<Vec<[f64; 2]>>>() {
        Some(px) => PixelRect::around_points(&px, BOARD_WINDOW_MARGIN_PX, width, height),
        None => PixelRect::full(width, height),
    }
}

/// The believed intrinsics of the later experiments from a calibrated camera.
pub fn believed_intrinsics(cam: &CameraModel) -> IntrinsicsConfig {
    IntrinsicsConfig { fx: cam.fx, fy: cam.fy, cx: cam.cx, cy: cam.cy, dist: cam.dist }
}

/// The flight figure: capture positions (used / rejected) around the prism, top view.
pub fn figure(result: &CalibrationResult) -> crate::plot::Figure {
    use crate::plot::{Figure, Panel, Series};
    let used: Vec<(f64, f64)> = result.captures.iter().filter(|c| c.1).map(|c| (c.0.y, c.0.x)).collect();
    let rejected: Vec<(f64, f64)> = result.captures.iter().filter(|c| !c.1).map(|c| (c.0.y, c.0.x)).collect();
    let path: Vec<(f64, f64)> = result.captures.iter().map(|c| (c.0.y, c.0.x)).collect();
    let heights: Vec<(f64, f64)> = result.captures.iter().enumerate().map(|(i, c)| (i as f64, -c.0.z)).collect();
    Figure::new(vec![
        Panel::new("calibration flight: camera positions (top view)", "East (m)", "North (m)")
            .with(Series::line("spiral", path))
            .with(Series::points("board found", used).size(4))
            .with(Series::points("board not (fully) seen", rejected).size(4))
            .with(Series::markers("prism", vec![(result.prism_ne_m[1], result.prism_ne_m[0])]))
            .equal_aspect(),
        Panel::new("camera height per capture", "capture", "height (m)").with(Series::points("", heights).size(3)),
    ])
}
