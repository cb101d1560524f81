//! The vision front end of Fig. 5 on the `touchdown-vision` stack: ArUco detection, then IPPE
//! pose of each identified marker with the (believed) camera model and the marker size.
//!
//! # Choosing between the two IPPE poses
//! A planar square seen in perspective has two poses that explain its corners (mirror images of
//! each other about the line of sight). For a large, oblique marker the wrong one reprojects
//! badly; for a small or distant marker seen nearly head-on both reproject within the corner
//! noise, and the lowest reprojection error (OpenCV's `solvePnP` choice, IPPE's `best`) picks
//! the wrong one on a large fraction of frames. The landing system knows more than the image: the
//! helipad lies flat on the ground, so its normal in the camera frame follows from the navigation
//! attitude and the camera mount ([`crate::mission::ViewPrior`]). With
//! [`PoseSelection::GroundPrior`] (the default) the rule is:
//!
//! 1. no prior (no navigation state at the image time): IPPE's `best`;
//! 2. otherwise the solution whose normal makes the smaller angle with the prior, provided that
//!    angle is at most `max_deviation_deg`;
//! 3. when both normals are farther than that from the prior, the prior contradicts the image
//!    (the marker is not lying on level ground, or the attitude or mount is badly wrong): the
//!    prior is not trusted and IPPE's `best` is kept; such frames are counted
//!    ([`ArucoFront::prior_conflicts`]).
//!
//! Where IPPE is unambiguous the right pose both reprojects best and lies near the prior, so the
//! two rules agree; they differ only where the image alone cannot decide.
//!
//! # Tracking window (sensor windowing)
//! Once the helipad has been seen, the front end only needs the pixels around it in the next
//! frame. With tracking on ([`ArucoFront::with_roi_tracking`], a marker id to track) the front end
//! asks ([`MarkerFront::next_roi`]) for the window of [`tracking_window`]: the tracked marker's
//! corners, and from the second consecutive frame on their constant-velocity prediction for the
//! next frame, grown by the detector's exactness margin
//! ([`DetectorParams::roi_exact_margin_px`], 14 px with the defaults) plus an allowance for the
//! image motion ([`motion_allowance_px`]) or for the prediction's error
//! ([`prediction_allowance_px`]); it detects ([`ArucoDetector::detect_in`]) in the window the
//! frame holds ([`Frame::roi`]) ∩ the window it asked for. The detector's result in a window is
//! bit-identical to the whole image's for a marker at least that margin inside it, so as long as
//! the marker lands within the allowance, tracking changes the cost, not the result.
//!
//! - **Which marker**: the one id given (the helipad's, `landing.estimator.marker_id`): the front
//!   end knows the dictionary, not the target, and the estimator uses that id only. Other markers
//!   of the dictionary are seen while they lie in the window, and missed outside it.
//! - **Lost track**: after a frame in which the tracked marker was not found, the next request is
//!   where its last fix predicts it ([`lost_marker_window`]): the marker's corners in NED from
//!   that fix (its pose and the prior's camera pose, [`ViewPrior::ned_from_camera`]), projected
//!   with the current frame's camera pose and grown by [`lost_allowance_px`]; an empty window
//!   when that lies wholly outside the image (a body-fixed camera tilting away from the pad as
//!   the vehicle accelerates towards it). Every [`TRACK_LOST_WHOLE_EVERY_FRAMES`]-th lost frame,
//!   after [`TRACK_LOST_PREDICT_FRAMES`], without a camera pose, or where the projection is not
//!   reliable, the whole image (re-acquisition even when the prediction is wrong, within 0.5 s).
//!   On the default flights the prediction changes no detection (flights byte-identical to
//!   tracking off, ARCHITECTURE.md "Tracking window"); it removes the whole frames of the first
//!   manoeuvre, which were the largest single cost of a simulated flight.
//! - **Prediction**: only from the marker's corners on two consecutive frames ([`Frame::seq`]
//!   one apart, through [`MarkerFront::observe_frame`]); the first frame of a track, a frame after
//!   a gap and [`MarkerFront::observe`] (no sequence number) get the wider motion allowance.
//! - **Off** (the default of [`ArucoFront::new`], the paper's behaviour): every frame is searched
//!   whole (within [`Frame::roi`], when a source exposes a window anyway).

use serde::{Deserialize, Serialize};
use touchdown_core::frames::{Camera, Marker, Ned};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::messages::{Frame, MarkerObservation};
use touchdown_core::pose::{Point, Pose};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::pose::{PlanarPose, SquarePose, solve_square};

use crate::mission::{FrontError, MarkerFront, ViewPrior};

/// How the front end chooses between the two IPPE poses of a marker (see the module docs).
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "rule", deny_unknown_fields)]
pub enum PoseSelection {
    /// The lowest reprojection error (IPPE's `best`, OpenCV's choice), whatever the prior.
    LowestError,
    /// The pose whose marker normal is closest to the ground normal of the [`ViewPrior`], within
    /// `max_deviation_deg`; IPPE's `best` when there is no prior or both poses are farther.
    GroundPrior {
        /// Largest angle between a pose's marker normal and the prior for the prior to decide
        /// (degrees). Default 30: the prior's own error is the attitude error of the estimate
        /// (≈ 1°), the mount misalignment (a few degrees) and the slope under the pad (a pad on
        /// ground sloping more than ≈ 10° is not a landing site); the remaining margin covers the
        /// pose noise of the right solution for a far marker (measured up to ≈ 20° for a 14 px
        /// marker at 20 m, tests/sim_land_pose_ambiguity.rs), while the wrong solution lies at
        /// about twice the line-of-sight angle on the other side.
        max_deviation_deg: f64,
    },
}

impl Default for PoseSelection {
    fn default() -> Self {
        PoseSelection::GroundPrior { max_deviation_deg: 30.0 }
    }
}

impl PoseSelection {
    /// Checks the parameters (a finite angle in [0, 180] degrees).
    pub fn validate(&self) -> Result<(), FrontError> {
        match *self {
            PoseSelection::LowestError => Ok(()),
            PoseSelection::GroundPrior { max_deviation_deg: d } => {
                if d.is_finite() && (0.0..=180.0).contains(&d) {
                    Ok(())
                } else {
                    Err(FrontError(format!("pose selection: max_deviation_deg must be in [0, 180], got {d}")))
                }
            }
        }
    }

    /// The chosen pose of `pose` given the prior, and whether the prior was in conflict with both
    /// solutions (rule 3 of the module docs).
    pub fn choose<'a>(&self, pose: &'a SquarePose, prior: &ViewPrior) -> (&'a PlanarPose, bool) {
        let (PoseSelection::GroundPrior { max_deviation_deg }, Some(n)) = (*self, prior.ground_normal_camera) else {
            return (&pose.best, false);
        };
        let norm = n.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return (&pose.best, false);
        }
        let chosen = pose.closest_to_normal(&n.v);
        let normal = touchdown_vision::rodrigues::matrix_from_rvec(&chosen.rvec).column(2).into_owned();
        // cosine comparison: angle ≤ max ⇔ cos(angle) ≥ cos(max) (both normals unit after scaling)
        let cos = normal.dot(&n.v) / (normal.norm() * norm);
        if cos >= max_deviation_deg.to_radians().cos() { (chosen, false) } else { (&pose.best, true) }
    }
}

/// Floor (px) of the image-motion allowance of the tracking window without a prediction
/// ([`motion_allowance_px`]).
pub const TRACK_MOTION_FLOOR_PX: f64 = 24.0;

/// Image-motion allowance per pixel of marker side without a prediction ([`motion_allowance_px`]).
pub const TRACK_MOTION_PER_SIDE: f64 = 0.25;

/// Floor (px) of the allowance for the error of the motion prediction ([`prediction_allowance_px`]).
pub const TRACK_PREDICTION_FLOOR_PX: f64 = 8.0;

/// Allowance for the error of the motion prediction per pixel of marker side
/// ([`prediction_allowance_px`]).
pub const TRACK_PREDICTION_PER_SIDE: f64 = 0.05;

/// How far (px) the tracked marker may move in the image between two frames with the tracking
/// window still holding it the detector's exactness margin inside
/// ([`DetectorParams::roi_exact_margin_px`]), when there is no prediction (the first frame of a
/// track): `max(TRACK_MOTION_FLOOR_PX, TRACK_MOTION_PER_SIDE · side_px)` for a marker of
/// `side_px` (its longest side in the image).
///
/// Two causes move the pad in the image between frames at 20 Hz: a rotation of the camera moves
/// every pixel by about `f · ω · Δt` whatever the distance (the floor), and the vehicle's motion
/// relative to the pad scales the pad's image with its size (the proportional term: a descent at
/// speed `v` from height `h` grows a side `s` by `s · v · Δt / h`, a horizontal speed moves it by
/// `s · v · Δt / L` for a marker of side `L`). Measured on default `sim land` flights
/// (640 × 480, 20 Hz): see ARCHITECTURE.md "Tracking window".
pub fn motion_allowance_px(side_px: f64) -> f64 {
    floor_or_per_side(TRACK_MOTION_FLOOR_PX, TRACK_MOTION_PER_SIDE, side_px)
}

/// `max(floor_px, per_side · side_px)`, the floor alone for a non-finite side: the shape of every
/// tracking allowance.
fn floor_or_per_side(floor_px: f64, per_side: f64, side_px: f64) -> f64 {
    if side_px.is_finite() { floor_px.max(per_side * side_px) } else { floor_px }
}

/// How far (px) the tracked marker may land from the constant-velocity prediction of its corners
/// (see [`tracking_window`]) with the window still holding it the exactness margin inside:
/// `max(TRACK_PREDICTION_FLOOR_PX, TRACK_PREDICTION_PER_SIDE · side_px)`.
///
/// The prediction carries the image motion of the last frame interval on; what is left is its
/// change over one interval (the camera's angular acceleration, the vehicle's acceleration
/// relative to the pad, the detector's corner noise twice). Measured on the default flights:
/// see ARCHITECTURE.md "Tracking window".
pub fn prediction_allowance_px(side_px: f64) -> f64 {
    floor_or_per_side(TRACK_PREDICTION_FLOOR_PX, TRACK_PREDICTION_PER_SIDE, side_px)
}

/// While the tracked marker is lost, every `TRACK_LOST_WHOLE_EVERY_FRAMES`-th frame is searched
/// whole, whatever the prediction says ([`ArucoFront::with_roi_tracking`], "Lost track"): a wrong
/// prediction delays re-acquisition by at most this many frames (0.5 s at 20 Hz).
pub const TRACK_LOST_WHOLE_EVERY_FRAMES: u64 = 10;

/// How long (frames) the tracked marker's last fix is used to predict where it lies once lost;
/// after that, every frame is searched whole (the navigation estimate has drifted, and the pad may
/// have been moved). 100 frames: 5 s at 20 Hz.
pub const TRACK_LOST_PREDICT_FRAMES: u64 = 100;

/// Floor (px) of the allowance around a lost marker's predicted image ([`lost_allowance_px`]).
pub const TRACK_LOST_FLOOR_PX: f64 = 48.0;

/// Allowance per pixel of predicted marker side around a lost marker's predicted image.
pub const TRACK_LOST_PER_SIDE: f64 = 0.5;

/// How far (px) a lost marker may lie from where its last fix and the current camera pose
/// predict it: `max(TRACK_LOST_FLOOR_PX, TRACK_LOST_PER_SIDE · side_px)`. It covers one frame's
/// image motion ([`motion_allowance_px`]: 24 px and 0.25 side) twice over, plus the error of the
/// prediction itself: the fix's own error (the pose of a 15 px marker at 20 m is off by up to
/// ≈ 0.5 m, ≈ 7 px at 20 m) and the drift of the navigation estimate since the fix (GPS random
/// walk, heading bias: centimetres over the seconds a prediction is used, under 2 px at 20 m).
pub fn lost_allowance_px(side_px: f64) -> f64 {
    floor_or_per_side(TRACK_LOST_FLOOR_PX, TRACK_LOST_PER_SIDE, side_px)
}

/// Where a marker whose corners were fixed at `corners_ned` lies in the image of a camera at
/// `ned_from_camera`, as the tracking window for a lost marker (see [`ArucoFront::with_roi_tracking`]):
/// - `Some(empty)`: the corners' image box, grown by [`lost_allowance_px`], lies wholly outside
///   the image (nothing to look at);
/// - `Some(window)`: otherwise the pixel box of the projected corners grown by the allowance,
///   clipped to the image (empty when that misses the image);
/// - `None`: no reliable prediction (a corner at or behind the camera, or beyond the image border
///   where the lens's distortion stops being invertible): search the whole image.
///
/// The first test is made in undistorted normalised coordinates, against the box of the image
/// border's undistorted points: the distortion polynomial can fold points far outside the field
/// of view back into the image, so their distorted pixels are only trusted where the distortion's
/// Jacobian stays positive all the way out from the border.
pub fn lost_marker_window(
    corners_ned: &[Point<Ned>; 4],
    ned_from_camera: &Pose<Ned, Camera>,
    camera: &CameraModel,
    width: usize,
    height: usize,
) -> Option<PixelRect> {
    if width == 0 || height == 0 {
        return None;
    }
    let camera_from_ned = ned_from_camera.inverse();
    let mut normalised = [[0.0f64; 2]; 4];
    let mut p_camera = [[0.0f64; 3]; 4];
    for (k, c) in corners_ned.iter().enumerate() {
        let p = (camera_from_ned * *c).coords;
        // a corner closer than 10 cm in front of the camera (or behind it) has no useful image
        if !(p.z > 0.1 && p.x.is_finite() && p.y.is_finite()) {
            return None;
        }
        normalised[k] = [p.x / p.z, p.y / p.z];
        p_camera[k] = [p.x, p.y, p.z];
    }
    // the image border's undistorted extent (normalised): corners and edge midpoints
    let (wf, hf) = ((width - 1) as f64, (height - 1) as f64);
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for px in
        [[0.0, 0.0], [wf / 2.0, 0.0], [wf, 0.0], [wf, hf / 2.0], [wf, hf], [wf / 2.0, hf], [0.0, hf], [0.0, hf / 2.0]]
    {
        let q = camera.undistort_pixel(px).ok()?;
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let side_norm = (0..4)
        .map(|k| (normalised[k][0] - normalised[(k + 1) % 4][0]).hypot(normalised[k][1] - normalised[(k + 1) % 4][1]))
        .fold(0.0, f64::max);
    let f = camera.fx.min(camera.fy);
    let allowance_px = lost_allowance_px(side_norm * f);
    let grow = allowance_px / f;
    let (mut blo, mut bhi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for n in &normalised {
        for a in 0..2 {
            blo[a] = blo[a].min(n[a]);
            bhi[a] = bhi[a].max(n[a]);
        }
    }
    let outside = (0..2).any(|a| bhi[a] + grow < lo[a] || blo[a] - grow > hi[a]);
    if outside {
        return Some(PixelRect::default());
    }
    // beyond the border the distortion must still be locally invertible along the way out to
    // each corner (positive Jacobian determinant), else its pixels could be folded back
    let r_image = [lo[0].hypot(lo[1]), lo[0].hypot(hi[1]), hi[0].hypot(lo[1]), hi[0].hypot(hi[1])]
        .into_iter()
        .fold(0.0, f64::max);
    for n in &normalised {
        let r = n[0].hypot(n[1]);
        if r > r_image {
            for i in 0..=8 {
                let t = r_image / r + (1.0 - r_image / r) * i as f64 / 8.0;
                let (_, jac) = camera.distort_normalized_with_jacobian(n[0] * t, n[1] * t);
                // NaN counts as not invertible
                if jac.determinant().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return None;
                }
            }
        }
    }
    let mut px = [[0.0f64; 2]; 4];
    for k in 0..4 {
        px[k] = camera.project(&p_camera[k])?;
    }
    Some(PixelRect::around_points(&px, allowance_px, width, height))
}

/// The longest side (px) of a marker's image.
fn side_px(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|k| (c[k][0] - c[(k + 1) % 4][0]).hypot(c[k][1] - c[(k + 1) % 4][1])).fold(0.0, f64::max)
}

/// The window (in a `width` × `height` image) the front end asks for after seeing the tracked
/// marker at `corners_px`, given where it was on the frame before (`previous_px`, `None` when
/// it was not seen there or the frames are not consecutive), for a detector whose exactness
/// margin is `exact_margin_px` ([`DetectorParams::roi_exact_margin_px`]):
/// - with `previous_px`: the box of the corners now and of their constant-velocity prediction
///   for the next frame (`2 · now − previous`, corner by corner) grown by `exact_margin_px` +
///   [`prediction_allowance_px`] (the box holds both, so a marker that stops is covered as well
///   as one that goes on);
/// - without: the corners' box grown by `exact_margin_px` + [`motion_allowance_px`].
///
/// Clipped to the image (empty for non-finite corners).
pub fn tracking_window(
    corners_px: &[[f64; 2]; 4],
    previous_px: Option<&[[f64; 2]; 4]>,
    exact_margin_px: usize,
    width: usize,
    height: usize,
) -> PixelRect {
    let side = side_px(corners_px);
    match previous_px {
        Some(prev) => {
            let mut points = [[0.0; 2]; 8];
            for k in 0..4 {
                points[k] = corners_px[k];
                points[4 + k] = [2.0 * corners_px[k][0] - prev[k][0], 2.0 * corners_px[k][1] - prev[k][1]];
            }
            let margin_px = exact_margin_px as f64 + prediction_allowance_px(side);
            PixelRect::around_points(&points, margin_px, width, height)
        }
        None => PixelRect::around_points(corners_px, exact_margin_px as f64 + motion_allowance_px(side), width, height),
    }
}

/// Detection + pose with the workspace's own detector and IPPE solver.
#[derive(Debug)]
pub struct ArucoFront {
    detector: ArucoDetector<'static>,
    camera: CameraModel,
    marker_size_m: f64,
    selection: PoseSelection,
    /// The marker id followed by the tracking window; `None`: tracking off.
    track_id: Option<u32>,
    /// The detector's exactness margin ([`DetectorParams::roi_exact_margin_px`]).
    exact_margin_px: usize,
    /// The tracked marker's corners on the last frame looked at and that frame's sequence number
    /// (`None`: not seen on it, or no sequence number), for the motion prediction.
    last_track: Option<([[f64; 2]; 4], Option<u64>)>,
    /// The window asked for the next frame (`None`: the whole image) and the image size it is for.
    next_window: Option<(PixelRect, [usize; 2])>,
    /// The tracked marker's corners in the local NED frame from its last fix with a camera pose
    /// ([`ViewPrior::ned_from_camera`]), for predicting where it lies once lost.
    last_fix_ned: Option<[Point<Ned>; 4]>,
    /// Frames looked at since the tracked marker was last seen (0: seen on the last one).
    lost_frames: u64,
    /// Markers whose pose failed (degenerate corners...), counted for diagnostics.
    pose_failures: u64,
    /// Markers for which the prior chose IPPE's alternative over its `best`.
    prior_overrides: u64,
    /// Markers for which both poses were too far from the prior (rule 3).
    prior_conflicts: u64,
}

impl ArucoFront {
    /// A front end for dictionary `dictionary` (OpenCV name, e.g. `5x5_1000`), markers of side
    /// `marker_size_m`, seen through `camera` (the calibration the landing system believes), with
    /// the default [`PoseSelection`].
    pub fn new(
        dictionary: &str,
        params: DetectorParams,
        camera: CameraModel,
        marker_size_m: f64,
    ) -> Result<Self, FrontError> {
        let dict = Dictionary::predefined(dictionary).map_err(|e| FrontError(e.to_string()))?;
        let exact_margin_px = params.roi_exact_margin_px();
        let detector = ArucoDetector::new(dict, params).map_err(|e| FrontError(e.to_string()))?;
        if !(marker_size_m.is_finite() && marker_size_m > 0.0) {
            return Err(FrontError(format!("marker size must be a positive length, got {marker_size_m} m")));
        }
        Ok(Self {
            detector,
            camera,
            marker_size_m,
            selection: PoseSelection::default(),
            track_id: None,
            exact_margin_px,
            last_track: None,
            next_window: None,
            last_fix_ned: None,
            lost_frames: 0,
            pose_failures: 0,
            prior_overrides: 0,
            prior_conflicts: 0,
        })
    }
    /// The same front end with another pose selection rule.
    pub fn with_pose_selection(mut self, selection: PoseSelection) -> Result<Self, FrontError> {
        selection.validate()?;
        self.selection = selection;
        Ok(self)
    }
    /// The pose selection rule.
    pub fn pose_selection(&self) -> PoseSelection {
        self.selection
    }
    /// The same front end tracking marker `track_id` in a window (see the module docs, "Tracking
    /// window"); `None`: tracking off, every frame searched whole (the default).
    pub fn with_roi_tracking(mut self, track_id: Option<u32>) -> Self {
        self.track_id = track_id;
        self.next_window = None;
        self.last_track = None;
        self.last_fix_ned = None;
        self.lost_frames = 0;
        self
    }
    /// The margin (px) the tracking window keeps around the tracked marker's corners beyond the
    /// motion allowance: the detector's [`DetectorParams::roi_exact_margin_px`].
    pub fn exact_margin_px(&self) -> usize {
        self.exact_margin_px
    }
    /// The marker id tracked in a window, `None` when tracking is off.
    pub fn roi_tracking(&self) -> Option<u32> {
        self.track_id
    }
    /// Markers identified whose pose could not be solved, so far.
    pub fn pose_failures(&self) -> u64 {
        self.pose_failures
    }
    /// Markers for which the prior chose IPPE's alternative over its `best`, so far.
    pub fn prior_overrides(&self) -> u64 {
        self.prior_overrides
    }
    /// Markers for which both IPPE poses were farther from the prior than allowed, so far (IPPE's
    /// `best` was kept).
    pub fn prior_conflicts(&self) -> u64 {
        self.prior_conflicts
    }
}

impl ArucoFront {
    /// Detection in `window` of `image`, pose of each identified marker, and the tracking window
    /// for the next frame.
    fn observe_in(
        &mut self,
        image: &GrayImage,
        window: PixelRect,
        prior: &ViewPrior,
        seq: Option<u64>,
    ) -> Result<Vec<MarkerObservation>, FrontError> {
        let (w, h) = (image.width(), image.height());
        self.next_window = None;
        // the tracked marker on the frame just before this one, for the prediction
        let previous = match (self.last_track.take(), seq) {
            (Some((c, Some(prev_seq))), Some(seq)) if prev_seq.checked_add(1) == Some(seq) => Some(c),
            _ => None,
        };
        if w == 0 || h == 0 {
            return Ok(Vec::new());
        }
        let markers: &[touchdown_vision::detect::DetectedMarker] = if window.is_empty() {
            &[]
        } else {
            self.detector.detect_in(image, window).map_err(|e| FrontError(e.to_string()))?
        };
        let mut tracked: Vec<[[f64; 2]; 4]> = Vec::new();
        let mut out = Vec::with_capacity(markers.len());
        for m in markers {
            if Some(m.id) == self.track_id {
                tracked.push(m.corners_px);
            }
            match solve_square(&m.corners_px, self.marker_size_m, &self.camera) {
                Ok(p) => {
                    let (chosen, conflict) = self.selection.choose(&p, prior);
                    if conflict {
                        self.prior_conflicts += 1;
                    } else if !std::ptr::eq(chosen, &p.best) {
                        self.prior_overrides += 1;
                    }
                    out.push(MarkerObservation {
                        id: m.id,
                        corners_px: m.corners_px,
                        camera_from_marker: chosen.camera_from_marker(),
                        reprojection_error_px: chosen.reprojection_error_px,
                        // the vision crate reports best/alternative in [0, 1]; the message type
                        // carries the larger over the smaller error (≥ 1), whichever was chosen:
                        // how clearly the image alone separates the two poses
                        ambiguity_ratio: if p.ambiguity_ratio > 0.0 { 1.0 / p.ambiguity_ratio } else { f64::INFINITY },
                    });
                }
                Err(_) => self.pose_failures += 1,
            }
        }
        let next = match tracked.as_slice() {
            [] => self.lost_window(prior, w, h),
            [one] => {
                self.lost_frames = 0;
                // the pose chosen above for this marker (none when it failed)
                let pose = out.iter().find(|o| Some(o.id) == self.track_id).map(|o| o.camera_from_marker);
                self.last_fix_ned = pose.and_then(|p| self.fix_in_ned(&p, prior));
                self.last_track = Some((*one, seq));
                Some(tracking_window(one, previous.as_ref(), self.exact_margin_px, w, h)).filter(|r| !r.is_empty())
            }
            // the id seen twice (a copy of the pad, a reflection): no prediction, a window around
            // all of them with the allowance of the largest
            many => {
                self.lost_frames = 0;
                self.last_fix_ned = None;
                let side = many.iter().map(side_px).fold(0.0, f64::max);
                let points: Vec<[f64; 2]> = many.iter().flatten().copied().collect();
                let margin_px = self.exact_margin_px as f64 + motion_allowance_px(side);
                Some(PixelRect::around_points(&points, margin_px, w, h)).filter(|r| !r.is_empty())
            }
        };
        // a window as large as the image is no window (an empty one is: nothing to look at)
        if let Some(next) = next
            && next != PixelRect::full(w, h)
        {
            self.next_window = Some((next, [w, h]));
        }
        Ok(out)
    }

    /// The tracked marker's corners in the local NED frame, from its pose in this image and the
    /// prior's camera pose (`None` without a camera pose).
    fn fix_in_ned(&self, camera_from_marker: &Pose<Camera, Marker>, prior: &ViewPrior) -> Option<[Point<Ned>; 4]> {
        let ned_from_camera = prior.ned_from_camera?;
        let ned_from_marker: Pose<Ned, Marker> = ned_from_camera * *camera_from_marker;
        let s = self.marker_size_m / 2.0;
        let corners =
            [[-s, s], [s, s], [s, -s], [-s, -s]].map(|[x, y]| ned_from_marker * Point::<Marker>::new(x, y, 0.0));
        corners.iter().all(|c| c.is_finite()).then_some(corners)
    }

    /// The window for the next frame after one without the tracked marker (tracking on): the
    /// prediction of [`lost_marker_window`] from its last fix, except every
    /// [`TRACK_LOST_WHOLE_EVERY_FRAMES`]-th lost frame and after [`TRACK_LOST_PREDICT_FRAMES`]
    /// (the whole image, `None`).
    fn lost_window(&mut self, prior: &ViewPrior, w: usize, h: usize) -> Option<PixelRect> {
        self.track_id?;
        self.lost_frames = self.lost_frames.saturating_add(1);
        if self.lost_frames > TRACK_LOST_PREDICT_FRAMES {
            self.last_fix_ned = None;
        }
        if self.lost_frames.is_multiple_of(TRACK_LOST_WHOLE_EVERY_FRAMES) {
            return None;
        }
        let (fix, pose) = (self.last_fix_ned.as_ref()?, prior.ned_from_camera.as_ref()?);
        lost_marker_window(fix, pose, &self.camera, w, h)
    }
}

impl MarkerFront for ArucoFront {
    /// The whole image (a tracking front end still updates its window from what it finds).
    fn observe(&mut self, image: &GrayImage, prior: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError> {
        self.observe_in(image, PixelRect::full(image.width(), image.height()), prior, None)
    }

    /// The window the frame holds ([`Frame::roi`], the whole image when `None`) ∩ the window this
    /// front end asked for ([`MarkerFront::next_roi`], when tracking and the frame has the size
    /// it was asked for).
    fn observe_frame(&mut self, frame: &Frame, prior: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError> {
        let size = [frame.image.width(), frame.image.height()];
        let full = PixelRect::full(size[0], size[1]);
        let mut window = frame.roi.map_or(full, |r| r.intersect(&full));
        if let Some((asked, asked_size)) = self.next_window
            && asked_size == size
        {
            window = window.intersect(&asked);
        }
        self.observe_in(&frame.image, window, prior, Some(frame.seq))
    }

    fn next_roi(&self) -> Option<PixelRect> {
        self.next_window.map(|(r, _)| r)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;
    use touchdown_core::pose::Vector;

    use super::*;

    /// A pose whose marker normal (z axis in the camera) is tilted `deg` from the camera's −z
    /// (a level pad seen straight down) about the camera x axis.
    fn pose(deg: f64, err_px: f64) -> PlanarPose {
        PlanarPose {
            rvec: Vector3::new((180.0 - deg).to_radians(), 0.0, 0.0),
            tvec: Vector3::new(0.0, 0.0, 20.0),
            reprojection_error_px: err_px,
        }
    }

    fn square(best_deg: f64, alt_deg: f64) -> SquarePose {
        SquarePose { best: pose(best_deg, 0.10), alternative: pose(alt_deg, 0.11), ambiguity_ratio: 0.1 / 0.11 }
    }

    fn down() -> ViewPrior {
        ViewPrior { ground_normal_camera: Some(Vector::new(0.0, 0.0, -2.0)), ned_from_camera: None }
    }

    #[test]
    fn without_a_prior_or_with_lowest_error_best_is_kept() {
        let p = square(25.0, -2.0);
        let (c, conflict) = PoseSelection::default().choose(&p, &ViewPrior::none());
        assert_eq!((*c, conflict), (p.best, false));
        let (c, conflict) = PoseSelection::LowestError.choose(&p, &down());
        assert_eq!((*c, conflict), (p.best, false));
        // a non-finite prior is no prior
        let nan = ViewPrior { ground_normal_camera: Some(Vector::new(f64::NAN, 0.0, -1.0)), ned_from_camera: None };
        assert_eq!(PoseSelection::default().choose(&p, &nan), (&p.best, false));
    }

    #[test]
    fn the_prior_picks_the_pose_closer_to_the_ground_normal() {
        // best tilted 25°, alternative 2° the other way: the prior picks the alternative
        let p = square(25.0, -2.0);
        let (c, conflict) = PoseSelection::default().choose(&p, &down());
        assert_eq!((*c, conflict), (p.alternative, false));
        // and keeps best when best is the closer one
        let p = square(3.0, -28.0);
        assert_eq!(PoseSelection::default().choose(&p, &down()), (&p.best, false));
    }

    #[test]
    fn both_far_from_the_prior_keeps_best_and_reports_a_conflict() {
        // 31° and 40° off, beyond the default 30°: the prior is not trusted
        let p = square(40.0, -31.0);
        let (c, conflict) = PoseSelection::default().choose(&p, &down());
        assert_eq!((*c, conflict), (p.best, true));
        // with a wider bound the closer one (31°) is taken
        let wide = PoseSelection::GroundPrior { max_deviation_deg: 35.0 };
        assert_eq!(wide.choose(&p, &down()), (&p.alternative, false));
    }

    #[test]
    fn invalid_bounds_are_refused() {
        for d in [f64::NAN, -1.0, 181.0, f64::INFINITY] {
            assert!(PoseSelection::GroundPrior { max_deviation_deg: d }.validate().is_err(), "{d}");
        }
        assert!(PoseSelection::GroundPrior { max_deviation_deg: 0.0 }.validate().is_ok());
    }

    #[test]
    fn pose_selection_reads_from_toml() {
        #[derive(Deserialize)]
        struct W {
            s: PoseSelection,
        }
        let w: W = toml::from_str("s = { rule = \"ground_prior\", max_deviation_deg = 20.0 }")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.s, PoseSelection::GroundPrior { max_deviation_deg: 20.0 });
        let w: W = toml::from_str("s = { rule = \"lowest_error\" }").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.s, PoseSelection::LowestError);
        // a misspelt field is an error, not a silent default
        assert!(toml::from_str::<W>("s = { rule = \"ground_prior\", max_deviaton_deg = 20.0 }").is_err());
        assert!(toml::from_str::<W>("s = { rule = \"closest\" }").is_err());
    }
}
