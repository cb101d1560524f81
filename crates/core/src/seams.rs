//! The two seams through which the landing system sees the world. The simulator implements them
//! in-process; `touchdown-link` implements them over MAVLink and real image sources. The landing
//! code depends on nothing else, so the same code flies both.

use crate::geodesy::Geodetic;
use crate::image::PixelRect;
use crate::messages::{Frame, GotoSetpoint, NavState};

/// Why the autopilot did not do what was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AutopilotError {
    /// The autopilot refused the command (MAV_RESULT_DENIED / TEMPORARILY_REJECTED).
    #[error("autopilot refused {command}: {reason}")]
    Denied {
        /// The command refused.
        command: &'static str,
        /// Why, as the autopilot would say it.
        reason: String,
    },
    /// No answer in time.
    #[error("autopilot did not answer {command} in time")]
    Timeout {
        /// The command that timed out.
        command: &'static str,
    },
    /// The link to the autopilot is broken.
    #[error("autopilot link: {0}")]
    Link(String),
    /// The autopilot does not implement the command (MAV_RESULT_UNSUPPORTED), e.g. a seam
    /// implementation without [`Autopilot::land_at`].
    #[error("autopilot does not support {command}")]
    Unsupported {
        /// The command not supported.
        command: &'static str,
    },
    /// An argument was invalid before anything was sent (NaN, out of range).
    #[error("invalid {what}: {detail}")]
    InvalidArgument {
        /// Which argument.
        what: &'static str,
        /// What is wrong with it.
        detail: String,
    },
}

/// An autopilot: navigation state in; arm / takeoff / goto / hold / land out.
///
/// Semantics follow PX4 through MAVSDK: `goto` is MAV_CMD_DO_REPOSITION (a LOITER target,
/// altitude AMSL), `land` is MAV_CMD_NAV_LAND at the current position, `land_at` is
/// MAV_CMD_NAV_LAND with coordinates (PX4's mission LAND item), `hold` is AUTO_LOITER at the
/// current position.
pub trait Autopilot {
    /// The latest navigation estimate.
    fn nav(&mut self) -> Result<NavState, AutopilotError>;
    /// The home position (EKF origin).
    fn home(&mut self) -> Result<Geodetic, AutopilotError> {
        Ok(self.nav()?.home)
    }
    /// Arm the motors.
    fn arm(&mut self) -> Result<(), AutopilotError>;
    /// Take off to `alt_rel_m` above home and hold there.
    fn takeoff(&mut self, alt_rel_m: f64) -> Result<(), AutopilotError>;
    /// Fly to a target and hold there (DO_REPOSITION).
    fn goto(&mut self, setpoint: &GotoSetpoint) -> Result<(), AutopilotError>;
    /// Hold the current position.
    fn hold(&mut self) -> Result<(), AutopilotError>;
    /// Land at the current horizontal position in the autopilot's land mode.
    fn land(&mut self) -> Result<(), AutopilotError>;
    /// Land at `position` (latitude and longitude; its altitude is ignored) as PX4 flies a mission
    /// LAND item (MAV_CMD_NAV_LAND with coordinates): descend at the land-mode speed while the
    /// horizontal setpoint stays at the coordinates all the way down (PX4
    /// `FlightTaskAuto::_prepareLandSetpoints`), the same land detector as [`Autopilot::land`].
    /// Default: [`AutopilotError::Unsupported`], for autopilots that cannot do it.
    fn land_at(&mut self, position: &Geodetic) -> Result<(), AutopilotError> {
        let _ = position;
        Err(AutopilotError::Unsupported { command: "NAV_LAND at coordinates" })
    }
}

/// Why no frame could be had.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameSourceError {
    /// The source failed (device gone, file unreadable, connection lost).
    #[error("frame source: {0}")]
    Failed(String),
}

/// A source of timestamped camera frames.
///
/// In the simulator, asking for the next frame is also what advances simulated time; with a real
/// camera it blocks until the next image arrives.
pub trait FrameSource {
    /// The next frame, or `None` at the end of the stream.
    fn next_frame(&mut self) -> Result<Option<Frame>, FrameSourceError>;

    /// Asks for only `roi` of the following frames to be exposed (`None`: the whole image), as a
    /// machine-vision sensor's windowing does to save readout. A hint: a source may deliver more
    /// than asked (a camera without windowing delivers whole frames); each [`Frame::roi`] says
    /// what the frame holds. Default: ignored.
    fn request_roi(&mut self, roi: Option<PixelRect>) {
        let _ = roi;
    }
}
