//! The helipad global position estimator of Fig. 5 (Eq. 1–2, 11–16).
//!
//! Per frame: the detections of the helipad marker (context information: dictionary, id and marker
//! size, by default Lib = 5X5_1000, Id = 68, MS = 1 m) with their IPPE poses `camera_from_marker`
//! → the frame chain with the navigation state **at the image's timestamp**
//! (`ned_from_marker = ned_from_body(t_image) · body_from_camera · camera_from_marker`) →
//! the helipad→UAV vector in NED → the cylindrical correction → the helipad position in the
//! fixed local NED frame about home and in WGS84, the helipad azimuth (Eq. 16) and the height of the
//! UAV above the pad.
//!
//! # Time alignment
//! The navigation history keeps the last `history_s` seconds of [`NavState`]s. The state at the
//! image time `t_frame − latency_s` is interpolated between the two bracketing samples: position
//! linearly, attitude by quaternion slerp. An image older than the history, or newer than the latest
//! nav sample by more than `max_extrapolation_s`, is rejected rather than paired with the wrong
//! attitude (the most common complaint about vision landing, notes/px4-and-mavlink.md).

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use touchdown_core::euler::{EulerZyx, wrap_pi};
use touchdown_core::frames::{Body, Camera, Marker, Ned};
use touchdown_core::geodesy::{GeodesyError, Geodetic, LocalNed, helipad_azimuth_rad};
use touchdown_core::messages::{MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::pose::{Pose, Rotation, Vector};

use crate::correction::CorrectionModel;
use crate::filter::PadMeasurement;
use crate::front::PoseSelection;
use crate::mission::ViewPrior;

/// The helipad's context information (the paper's Lib, Id, MS) and the estimator's timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// ArUco dictionary name (OpenCV's, e.g. `5x5_1000`). Default `5x5_1000`.
    pub dictionary: String,
    /// Marker id of the helipad. Default 68.
    pub marker_id: u32,
    /// Printed marker side (black border included), metres. Default 1.
    pub marker_size_m: f64,
    /// Delay between the frame timestamp and the instant the image was exposed (s): the nav state
    /// is taken at `t_frame − latency_s`. Default 0 (frames stamped at exposure).
    pub latency_s: f64,
    /// Seconds of navigation history kept. Default 2.
    pub history_s: f64,
    /// Largest gap (s) by which an image may be newer than the latest nav sample; the latest is
    /// used as is (no extrapolation). Default 0.05 (one nav period at 20 Hz).
    pub max_extrapolation_s: f64,
    /// Reject poses whose IPPE ambiguity ratio is below this (1 = accept all). Default 1.
    pub min_ambiguity_ratio: f64,
    /// How the vision front end chooses between the two IPPE poses (TOML table
    /// `pose_selection = { rule = "ground_prior", max_deviation_deg = 30.0 }` or
    /// `{ rule = "lowest_error" }`). Default: the ground-normal prior, 30°
    /// ([`crate::front::PoseSelection`]).
    pub pose_selection: PoseSelection,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            dictionary: "5x5_1000".into(),
            marker_id: 68,
            marker_size_m: 1.0,
            latency_s: 0.0,
            history_s: 2.0,
            max_extrapolation_s: 0.05,
            min_ambiguity_ratio: 1.0,
            pose_selection: PoseSelection::default(),
        }
    }
}

/// Why a frame gave no estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    /// A configuration field is invalid.
    #[error("estimator configuration: `{field}` {detail}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// No navigation state covers the image time.
    #[error("no navigation state at t = {t_s:.3} s (history {from_s:.3} … {to_s:.3} s)")]
    NoNavAt {
        /// Image time asked for (s).
        t_s: f64,
        /// Oldest sample (s).
        from_s: f64,
        /// Newest sample (s).
        to_s: f64,
    },
    /// The pose or navigation state contains NaN / infinities.
    #[error("non-finite pose or navigation state")]
    NotFinite,
    /// WGS84 conversion failed.
    #[error(transparent)]
    Geodesy(#[from] GeodesyError),
}

/// The navigation history, interpolated at image times.
#[derive(Clone, Debug, Default)]
pub struct NavHistory {
    samples: VecDeque<NavState>,
    keep_s: f64,
}

impl NavHistory {
    /// A history that keeps `keep_s` seconds.
    pub fn new(keep_s: f64) -> Self {
        Self { samples: VecDeque::new(), keep_s }
    }
    /// Adds a sample. Samples must come in time order; an older-than-latest or non-finite sample is
    /// ignored (returns false).
    pub fn push(&mut self, nav: NavState) -> bool {
        let finite = nav.t_s.is_finite()
            && nav.p_ned_m.iter().all(|c| c.is_finite())
            && [nav.attitude.roll_rad, nav.attitude.pitch_rad, nav.attitude.yaw_rad].iter().all(|a| a.is_finite());
        if !finite || self.samples.back().is_some_and(|b| nav.t_s <= b.t_s) {
            return false;
        }
        self.samples.push_back(nav);
        while self.samples.front().is_some_and(|f| nav.t_s - f.t_s > self.keep_s) && self.samples.len() > 2 {
            self.samples.pop_front();
        }
        true
    }
    /// The newest sample.
    pub fn latest(&self) -> Option<&NavState> {
        self.samples.back()
    }
    /// The state at `t_s`: linear in position and velocity, slerp in attitude, between the
    /// bracketing samples; the latest sample when `t_s` is at most `max_extrapolation_s` past it.
    pub fn at(&self, t_s: f64, max_extrapolation_s: f64) -> Result<NavState, EstimateError> {
        let (Some(first), Some(last)) = (self.samples.front(), self.samples.back()) else {
            return Err(EstimateError::NoNavAt { t_s, from_s: f64::NAN, to_s: f64::NAN });
        };
        let err = EstimateError::NoNavAt { t_s, from_s: first.t_s, to_s: last.t_s };
        if !t_s.is_finite() || t_s < first.t_s || t_s > last.t_s + max_extrapolation_s {
            return Err(err);
        }
        if t_s >= last.t_s {
            return Ok(*last);
        }
        // first sample strictly after t_s (exists since t_s < last.t_s)
        let i = self.samples.partition_point(|s| s.t_s <= t_s);
        let (Some(a), Some(b)) = (self.samples.get(i.wrapping_sub(1)), self.samples.get(i)) else {
            return Err(err);
        };
        let f = (t_s - a.t_s) / (b.t_s - a.t_s);
        let qa = a.attitude.quaternion();
        let qb = b.attitude.quaternion();
        let q: UnitQuaternion<f64> = qa.slerp(&qb, f);
        let mut out = *a;
        out.t_s = t_s;
        out.p_ned_m = a.p_ned_m.lerp(&b.p_ned_m, f);
        out.v_ned_mps = a.v_ned_mps.lerp(&b.v_ned_mps, f);
        out.position = Geodetic::new(
            a.position.lat_rad + f * (b.position.lat_rad - a.position.lat_rad),
            a.position.lon_rad + f * wrap_pi(b.position.lon_rad - a.position.lon_rad),
            a.position.alt_m + f * (b.position.alt_m - a.position.alt_m),
        );
        out.attitude = EulerZyx::from_matrix(q.to_rotation_matrix().matrix());
        Ok(out)
    }
}

/// One helipad estimate (one frame).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HelipadEstimate {
    /// Image time (s): the frame time minus the latency.
    pub t_s: f64,
    /// The navigation state at the image time (interpolated).
    pub nav: NavState,
    /// Raw (uncorrected) helipad→UAV vector in NED (m): what Sec. 4.2 analyses.
    pub raw_pad_to_uav_ned_m: Vector3<f64>,
    /// Corrected helipad→UAV vector in NED (m) (equal to the raw one without a correction).
    pub pad_to_uav_ned_m: Vector3<f64>,
    /// Helipad position in the local NED frame about home, corrected (m).
    pub p_pad_ned_m: Vector3<f64>,
    /// Helipad WGS84 position (corrected).
    pub pad_geodetic: Geodetic,
    /// Orientation of the marker relative to the body, ψ_t^b (rad): the heading, in the body
    /// frame, of the marker's y axis (image-up of an upright marker).
    pub marker_yaw_in_body_rad: f64,
    /// Helipad azimuth ψ_t^n = ψ_UAV + ψ_t^b (Eq. 16), rad.
    pub azimuth_rad: f64,
    /// Height of the UAV above the pad (m, positive up), corrected.
    pub height_above_pad_m: f64,
    /// The marker observation used.
    pub observation: MarkerObservation,
}

impl HelipadEstimate {
    /// The filter input of this estimate.
    pub fn measurement(&self) -> PadMeasurement {
        PadMeasurement { p_ned_m: self.p_pad_ned_m, azimuth_rad: self.azimuth_rad }
    }
}

/// The estimator of Fig. 5.
#[derive(Clone, Debug)]
pub struct Estimator {
    config: EstimatorConfig,
    mount: MountChain,
    correction: Option<CorrectionModel>,
    history: NavHistory,
}

impl Estimator {
    /// An estimator with the helipad context, the camera mount and an optional correction.
    pub fn new(
        config: EstimatorConfig,
        mount: MountChain,
        correction: Option<CorrectionModel>,
    ) -> Result<Self, EstimateError> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(EstimateError::Invalid { field, detail: format!("must be a positive number, got {v}") })
            }
        };
        pos("marker_size_m", config.marker_size_m)?;
        pos("history_s", config.history_s)?;
        for (field, v) in [
            ("latency_s", config.latency_s),
            ("max_extrapolation_s", config.max_extrapolation_s),
            ("min_ambiguity_ratio", config.min_ambiguity_ratio),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EstimateError::Invalid { field, detail: format!("must be ≥ 0, got {v}") });
            }
        }
        config
            .pose_selection
            .validate()
            .map_err(|e| EstimateError::Invalid { field: "pose_selection", detail: e.to_string() })?;
        if let Some(c) = &correction {
            c.validate().map_err(|e| EstimateError::Invalid { field: "correction", detail: e.to_string() })?;
        }
        let history = NavHistory::new(config.history_s);
        Ok(Self { config, mount, correction, history })
    }
    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }
    /// The correction in use.
    pub fn correction(&self) -> Option<&CorrectionModel> {
        self.correction.as_ref()
    }
    /// Records a navigation state (call for every state the autopilot reports).
    pub fn push_nav(&mut self, nav: NavState) -> bool {
        self.history.push(nav)
    }
    /// The navigation history.
    pub fn history(&self) -> &NavHistory {
        &self.history
    }

    /// The estimate from the observations of one frame stamped `t_frame_s`: the observation of the
    /// configured marker id (the one with the lowest reprojection error if several), or `None`
    /// when it is not among them.
    pub fn process(
        &self,
        t_frame_s: f64,
        observations: &[MarkerObservation],
    ) -> Result<Option<HelipadEstimate>, EstimateError> {
        let best = observations
            .iter()
            .filter(|o| o.id == self.config.marker_id && o.ambiguity_ratio >= self.config.min_ambiguity_ratio)
            .min_by(|a, b| a.reprojection_error_px.total_cmp(&b.reprojection_error_px));
        match best {
            None => Ok(None),
            Some(o) => self.estimate(t_frame_s, o).map(Some),
        }
    }

    /// The helipad's normal (the marker's z axis, up) in the camera frame at the image time of a
    /// frame stamped `t_frame_s` (nav state interpolated as for [`Estimator::estimate`]), or
    /// `None` when the history does not cover that time: the prior [`crate::front::ArucoFront`]
    /// uses to choose between the two IPPE poses. See [`ground_normal_in_camera`].
    pub fn ground_normal_camera(&self, t_frame_s: f64) -> Option<Vector<Camera>> {
        let nav = self.history.at(t_frame_s - self.config.latency_s, self.config.max_extrapolation_s).ok()?;
        Some(ground_normal_in_camera(&nav, &self.mount))
    }

    /// What the vehicle knows about the view of a frame stamped `t_frame_s` before looking at it
    /// (nav state interpolated as for [`Estimator::estimate`]): the ground normal in the camera
    /// ([`Estimator::ground_normal_camera`]) and the camera's pose in the local NED frame; both
    /// `None` when the history does not cover that time.
    pub fn view_prior(&self, t_frame_s: f64) -> ViewPrior {
        match self.history.at(t_frame_s - self.config.latency_s, self.config.max_extrapolation_s) {
            Ok(nav) => {
                let ned_from_body: Pose<Ned, Body> = Pose::from_parts(nav.attitude.rotation(), nav.p_ned_m);
                ViewPrior {
                    ground_normal_camera: Some(ground_normal_in_camera(&nav, &self.mount)),
                    ned_from_camera: Some(ned_from_body * self.mount.body_from_camera()),
                }
            }
            Err(_) => ViewPrior::none(),
        }
    }

    /// The estimate from one observation of the helipad in a frame stamped `t_frame_s`.
    pub fn estimate(&self, t_frame_s: f64, obs: &MarkerObservation) -> Result<HelipadEstimate, EstimateError> {
        let t_image = t_frame_s - self.config.latency_s;
        let nav = self.history.at(t_image, self.config.max_extrapolation_s)?;
        estimate_with_nav(&nav, t_image, obs, &self.mount, self.correction.as_ref())
    }
}

/// The normal of flat, level ground (NED up, (0, 0, −1)) in the camera frame for the attitude of
/// `nav` and the camera `mount`: where a helipad lying on the ground points its z axis. Its errors
/// are the attitude error of the navigation estimate and the mount's misalignment (degrees), and
/// the slope of the ground under the pad.
pub fn ground_normal_in_camera(nav: &NavState, mount: &MountChain) -> Vector<Camera> {
    let ned_from_body: Rotation<Ned, Body> = nav.attitude.rotation();
    let ned_from_camera: Rotation<Ned, Camera> = ned_from_body * mount.body_from_camera().rotation();
    ned_from_camera.inverse() * Vector::<Ned>::new(0.0, 0.0, -1.0)
}

/// The Fig. 5 chain for one observation and a given navigation state (no history): the
/// building block of [`Estimator::estimate`], public for offline analysis.
pub fn estimate_with_nav(
    nav: &NavState,
    t_image_s: f64,
    obs: &MarkerObservation,
    mount: &MountChain,
    correction: Option<&CorrectionModel>,
) -> Result<HelipadEstimate, EstimateError> {
    let ned_from_body: Pose<Ned, Body> = Pose::from_parts(nav.attitude.rotation(), nav.p_ned_m);
    let body_from_marker: Pose<Body, Marker> = mount.body_from_camera() * obs.camera_from_marker;
    let ned_from_marker: Pose<Ned, Marker> = ned_from_body * body_from_marker;
    let p_pad_raw = ned_from_marker.translation();
    if !p_pad_raw.iter().all(|c| c.is_finite()) {
        return Err(EstimateError::NotFinite);
    }
    let raw_pad_to_uav = nav.p_ned_m - p_pad_raw;
    let pad_to_uav = match correction {
        Some(c) => c.apply(&raw_pad_to_uav),
        None => raw_pad_to_uav,
    };
    let p_pad = nav.p_ned_m - pad_to_uav;
    let local = LocalNed::new(nav.home)?;
    let pad_geodetic = local.geodetic_from_ned(&p_pad)?;
    // ψ_t^b: heading of the marker's y axis in the body frame
    let rot: Rotation<Body, Marker> = body_from_marker.rotation();
    let y_b: Vector<Body> = rot * Vector::<Marker>::new(0.0, 1.0, 0.0);
    let marker_yaw_in_body_rad = y_b.v.y.atan2(y_b.v.x);
    let azimuth_rad = helipad_azimuth_rad(nav.attitude.yaw_rad, marker_yaw_in_body_rad);
    Ok(HelipadEstimate {
        t_s: t_image_s,
        nav: *nav,
        raw_pad_to_uav_ned_m: raw_pad_to_uav,
        pad_to_uav_ned_m: pad_to_uav,
        p_pad_ned_m: p_pad,
        pad_geodetic,
        marker_yaw_in_body_rad,
        azimuth_rad,
        height_above_pad_m: -pad_to_uav.z,
        observation: *obs,
    })
}
