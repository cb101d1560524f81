//! Message types that cross the seams between the landing system, the vision stack and a
//! vehicle (simulated or real).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::euler::EulerZyx;
use crate::frames::{Camera, Marker};
use crate::geodesy::Geodetic;
use crate::image::{GrayImage, PixelRect};
use crate::pose::Pose;

/// The autopilot's flight mode, as far as the landing system needs to know it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightMode {
    /// On the ground, nothing commanded (PX4: any mode while disarmed).
    Idle,
    /// Climbing to the takeoff altitude (PX4 AUTO_TAKEOFF).
    Takeoff,
    /// Holding or flying to a reposition target (PX4 AUTO_LOITER; a goto lands here).
    Loiter,
    /// Descending in the autopilot's land mode (PX4 AUTO_LAND).
    Land,
    /// Any other mode (manual, offboard, mission, RTL...).
    Other,
}

/// Whether the vehicle is on the ground or flying (MAVLink MAV_LANDED_STATE).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandedState {
    /// On the ground.
    OnGround,
    /// Taking off.
    TakingOff,
    /// In the air.
    InAir,
    /// Landing.
    Landing,
}

/// The autopilot's navigation estimate at one instant (what an EKF2 reports, not the truth).
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    /// Time of validity of the estimate (s, vehicle clock).
    pub t_s: f64,
    /// Estimated global position; `alt_m` is the height the autopilot reports as AMSL.
    pub position: Geodetic,
    /// Home position (the EKF origin / takeoff point); relative altitude = position.alt − home.alt.
    pub home: Geodetic,
    /// Estimated position in the local NED frame about `home` (m).
    pub p_ned_m: Vector3<f64>,
    /// Estimated velocity in NED (m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Estimated attitude: the body (FRD) → NED rotation as ZYX Euler angles.
    pub attitude: EulerZyx,
    /// Armed.
    pub armed: bool,
    /// Landed state.
    pub landed_state: LandedState,
    /// Flight mode.
    pub mode: FlightMode,
}

impl NavState {
    /// Height above home (m, positive up).
    pub fn relative_alt_m(&self) -> f64 {
        self.position.alt_m - self.home.alt_m
    }
}

/// A goto (MAV_CMD_DO_REPOSITION) target.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GotoSetpoint {
    /// Target position; `alt_m` is AMSL, as MAVLink's DO_REPOSITION expects (not relative).
    pub position: Geodetic,
    /// Heading to hold at the target (rad, from North, clockwise); `None` keeps the current one.
    pub yaw_rad: Option<f64>,
}

/// A timestamped camera image.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Exposure time (s, on the vehicle clock, i.e. comparable with [`NavState::t_s`]).
    pub t_s: f64,
    /// Sequence number.
    pub seq: u64,
    /// The image (greyscale; colour sources convert at the edge).
    pub image: GrayImage,
    /// The window of `image` that was exposed, when the source honoured a
    /// [`crate::seams::FrameSource::request_roi`] (sensor windowing): pixels outside it are 0 and
    /// carry no information. `None`: the whole image is valid.
    pub roi: Option<PixelRect>,
}

/// One detected marker with its estimated pose.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MarkerObservation {
    /// Marker id in its dictionary.
    pub id: u32,
    /// Corners in pixels, OpenCV order TL, TR, BR, BL.
    pub corners_px: [[f64; 2]; 4],
    /// {c} ← {t}: the marker pose in the camera frame.
    pub camera_from_marker: Pose<Camera, Marker>,
    /// RMS reprojection error of the chosen pose (px).
    pub reprojection_error_px: f64,
    /// Ratio of the larger to the smaller reprojection error of the two IPPE solutions (≥ 1;
    /// close to 1 means the image alone cannot tell the planar poses apart), whichever was chosen.
    pub ambiguity_ratio: f64,
}
