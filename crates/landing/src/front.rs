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
//!   the whole image (re-acquisition): a lost track costs one frame.
//! - **Prediction**: only from the marker's corners on two consecutive frames ([`Frame::seq`]
//!   one apart, through [`MarkerFront::observe_frame`]); the first frame of a track, a frame after
//!   a gap and [`MarkerFront::observe`] (no sequence number) get the wider motion allowance.
//! - **Off** (the default of [`ArucoFront::new`], the paper's behaviour): every frame is searched
//!   whole (within [`Frame::roi`], when a source exposes a window anyway).

use serde::{Deserialize, Serialize};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::messages::{Frame, MarkerObservation};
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
    if side_px.is_finite() { TRACK_MOTION_FLOOR_PX.max(TRACK_MOTION_PER_SIDE * side_px) } else { TRACK_MOTION_FLOOR_PX }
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
    if side_px.is_finite() {
        TRACK_PREDICTION_FLOOR_PX.max(TRACK_PREDICTION_PER_SIDE * side_px)
    } else {
        TRACK_PREDICTION_FLOOR_PX
    }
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
        if w == 0 || h == 0 || window.is_empty() {
            return Ok(Vec::new());
        }
        let markers = self.detector.detect_in(image, window).map_err(|e| FrontError(e.to_string()))?;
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
            [] => None,
            [one] => {
                self.last_track = Some((*one, seq));
                Some(tracking_window(one, previous.as_ref(), self.exact_margin_px, w, h))
            }
            // the id seen twice (a copy of the pad, a reflection): no prediction, a window around
            // all of them with the allowance of the largest
            many => {
                let side = many.iter().map(side_px).fold(0.0, f64::max);
                let points: Vec<[f64; 2]> = many.iter().flatten().copied().collect();
                let margin_px = self.exact_margin_px as f64 + motion_allowance_px(side);
                Some(PixelRect::around_points(&points, margin_px, w, h))
            }
        };
        // a window as large as the image is no window
        if let Some(next) = next
            && !next.is_empty()
            && next != PixelRect::full(w, h)
        {
            self.next_window = Some((next, [w, h]));
        }
        Ok(out)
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
        ViewPrior { ground_normal_camera: Some(Vector::new(0.0, 0.0, -2.0)) }
    }

    #[test]
    fn without_a_prior_or_with_lowest_error_best_is_kept() {
        let p = square(25.0, -2.0);
        let (c, conflict) = PoseSelection::default().choose(&p, &ViewPrior::none());
        assert_eq!((*c, conflict), (p.best, false));
        let (c, conflict) = PoseSelection::LowestError.choose(&p, &down());
        assert_eq!((*c, conflict), (p.best, false));
        // a non-finite prior is no prior
        let nan = ViewPrior { ground_normal_camera: Some(Vector::new(f64::NAN, 0.0, -1.0)) };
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
