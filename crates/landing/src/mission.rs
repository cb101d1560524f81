//! The companion-computer loop: frames in, commands out, through the seams only.
//!
//! [`Mission::on_frame`] does one camera frame's work: read the navigation state, detect and pose
//! the markers ([`MarkerFront`]), estimate the helipad (Fig. 5), run the controller (Algorithm 1 or
//! the GPS-only baseline) and send its command to the [`Autopilot`]. [`fly`] repeats it over a
//! [`FrameSource`] until the vehicle has landed, the controller gave up, or a time limit passed.
//! The same loop flies the simulator and a real PX4: only the trait objects differ.

use touchdown_core::frames::{Camera, Ned};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::messages::{Frame, LandedState, MarkerObservation, NavState};
use touchdown_core::pose::{Pose, Vector};
use touchdown_core::seams::{Autopilot, AutopilotError, FrameSource, FrameSourceError};

use crate::baseline::GpsBaseline;
use crate::estimator::{Estimator, HelipadEstimate};
use crate::strategy::{AbortReason, Command, Phase, Strategy, StrategyError, StrategyInput};

/// Marker detection and pose for one image: the vision front end of Fig. 5.
pub trait MarkerFront {
    /// The markers seen in `image`, each with its pose in the camera frame. `prior` is what the
    /// vehicle knows about the view before looking (see [`ViewPrior`]); a front end may ignore it.
    fn observe(&mut self, image: &GrayImage, prior: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError>;

    /// The markers seen in `frame`, honouring [`Frame::roi`] (only the exposed window holds
    /// pixels). Default: [`MarkerFront::observe`] on the whole image.
    fn observe_frame(&mut self, frame: &Frame, prior: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError> {
        self.observe(&frame.image, prior)
    }

    /// The window of the next image this front end needs (tracking a marker it has seen), to
    /// be passed to `FrameSource::request_roi`; `None` (the default): the whole image.
    fn next_roi(&self) -> Option<PixelRect> {
        None
    }
}

/// What the vehicle knows about a view before looking at the image.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ViewPrior {
    /// The helipad's normal (up, away from the ground: the marker's z axis) in the camera frame at
    /// the image time, from the navigation attitude and the (believed) camera mount, unit length;
    /// `None` when no navigation state covers the image time. See
    /// [`Estimator::ground_normal_camera`].
    pub ground_normal_camera: Option<Vector<Camera>>,
    /// The camera's pose in the navigation's local NED frame at the image time (the navigation
    /// position and attitude and the believed camera mount); `None` when no navigation state
    /// covers the image time. A tracking front end predicts from it where a marker it has fixed
    /// in NED lies in the image. See [`Estimator::view_prior`].
    pub ned_from_camera: Option<Pose<Ned, Camera>>,
}

impl ViewPrior {
    /// No prior knowledge.
    pub fn none() -> Self {
        Self::default()
    }
}

/// The vision front end failed on an image (not "no marker", which is an empty list).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("vision front end: {0}")]
pub struct FrontError(pub String);

/// Which controller lands the vehicle.
#[derive(Clone, Debug)]
pub enum Controller {
    /// The paper's system (Algorithm 1), boxed: it carries its filter buffer and command history.
    Vision(Box<Strategy>),
    /// Land at the surveyed pad coordinates on the nav estimate only.
    Gps(GpsBaseline),
}

impl Controller {
    /// The controller's phase.
    pub fn phase(&self) -> Option<Phase> {
        match self {
            Controller::Vision(s) => s.phase(),
            Controller::Gps(b) => b.phase(),
        }
    }
    /// Gotos sent.
    pub fn setpoints(&self) -> usize {
        match self {
            Controller::Vision(s) => s.setpoints(),
            Controller::Gps(b) => b.setpoints(),
        }
    }
}

/// Why the loop stopped with an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// The autopilot failed.
    #[error(transparent)]
    Autopilot(#[from] AutopilotError),
    /// The frame source failed.
    #[error(transparent)]
    Frames(#[from] FrameSourceError),
    /// The controller was mis-configured or got a non-finite state.
    #[error(transparent)]
    Strategy(#[from] StrategyError),
}

/// What happened on one frame.
#[derive(Clone, Debug)]
pub struct FrameReport {
    /// Frame time (s).
    pub t_s: f64,
    /// Frame sequence number.
    pub seq: u64,
    /// The navigation state read for this frame.
    pub nav: NavState,
    /// The markers seen (empty for the GPS baseline, which does not look).
    pub observations: Vec<MarkerObservation>,
    /// The helipad estimate, if the helipad was seen and the chain succeeded.
    pub estimate: Option<HelipadEstimate>,
    /// Why the helipad was seen but not estimated (e.g. no nav state at the image time), or the
    /// front end failed.
    pub problem: Option<String>,
    /// The command sent, if any.
    pub command: Option<Command>,
}

/// How a flight ended.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MissionOutcome {
    /// Landed after the vision approach switched to land mode.
    LandedOnVision,
    /// Landed after a fallback (marker lost) or by the GPS baseline.
    LandedWithoutVision,
    /// The controller gave up.
    Aborted(AbortReason),
    /// The frame source ended first.
    FramesEnded,
    /// The time limit passed first.
    TimedOut,
}

impl MissionOutcome {
    /// True when the vehicle is on the ground after a landing.
    pub fn landed(&self) -> bool {
        matches!(self, MissionOutcome::LandedOnVision | MissionOutcome::LandedWithoutVision)
    }
}

/// The per-flight state of the companion computer.
#[derive(Clone, Debug)]
pub struct Mission {
    estimator: Estimator,
    controller: Controller,
    detections: usize,
    frames: usize,
}

impl Mission {
    /// A mission with its estimator and controller.
    pub fn new(estimator: Estimator, controller: Controller) -> Self {
        Self { estimator, controller, detections: 0, frames: 0 }
    }
    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    /// The estimator.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }
    /// Helipad estimates produced so far.
    pub fn detections(&self) -> usize {
        self.detections
    }
    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Whether the next frame's image will be looked at: false for the GPS baseline and once the
    /// vision strategy has handed over to the autopilot's land mode (or aborted). A frame source
    /// that can skip producing images (a simulator) need not render them then.
    pub fn needs_images(&self) -> bool {
        match &self.controller {
            Controller::Vision(s) => !s.phase().is_some_and(|p| p.is_final()),
            Controller::Gps(_) => false,
        }
    }

    /// One frame's work (see the module docs).
    pub fn on_frame(
        &mut self,
        autopilot: &mut dyn Autopilot,
        frame: &Frame,
        front: &mut dyn MarkerFront,
    ) -> Result<FrameReport, MissionError> {
        self.frames += 1;
        let nav = autopilot.nav()?;
        self.estimator.push_nav(nav);
        let mut report = FrameReport {
            t_s: frame.t_s,
            seq: frame.seq,
            nav,
            observations: Vec::new(),
            estimate: None,
            problem: None,
            command: None,
        };
        let command = match &mut self.controller {
            Controller::Gps(b) => b.update(nav.t_s, &nav)?,
            Controller::Vision(s) => {
                // same condition as `needs_images`
                if !s.phase().is_some_and(|p| p.is_final()) {
                    let prior = self.estimator.view_prior(frame.t_s);
                    match front.observe_frame(frame, &prior) {
                        Ok(obs) => report.observations = obs,
                        Err(e) => report.problem = Some(e.to_string()),
                    }
                    match self.estimator.process(frame.t_s, &report.observations) {
                        Ok(e) => report.estimate = e,
                        // a frame without a usable nav state is skipped, not fatal
                        Err(e) => report.problem = Some(e.to_string()),
                    }
                }
                if report.estimate.is_some() {
                    self.detections += 1;
                }
                let measurement = report.estimate.as_ref().map(|e| e.measurement());
                s.update(StrategyInput { t_s: nav.t_s, nav: &nav, measurement })?
            }
        };
        if let Some(c) = command {
            match c {
                Command::Goto(sp) => autopilot.goto(&sp)?,
                Command::Hold => autopilot.hold()?,
                Command::Land => autopilot.land()?,
                Command::LandAt(p) => autopilot.land_at(&p)?,
            }
        }
        report.command = command;
        Ok(report)
    }

    /// The outcome if the flight is over given the latest navigation state, else `None`.
    pub fn outcome(&self, nav: &NavState) -> Option<MissionOutcome> {
        match self.controller.phase()? {
            Phase::Aborted { reason } => Some(MissionOutcome::Aborted(reason)),
            Phase::Landing { on_vision } if nav.landed_state == LandedState::OnGround || !nav.armed => {
                Some(if on_vision { MissionOutcome::LandedOnVision } else { MissionOutcome::LandedWithoutVision })
            }
            _ => None,
        }
    }
}

/// Flies `mission` over `frames` until it ends or `max_duration_s` of frame time passed since the
/// first frame. `observer` sees every frame's report (for logs and progress). After each frame
/// the window the front end needs next ([`MarkerFront::next_roi`]) is passed to
/// [`FrameSource::request_roi`].
pub fn fly(
    autopilot: &mut dyn Autopilot,
    frames: &mut dyn FrameSource,
    front: &mut dyn MarkerFront,
    mission: &mut Mission,
    max_duration_s: f64,
    observer: &mut dyn FnMut(&FrameReport),
) -> Result<MissionOutcome, MissionError> {
    let mut t0 = None;
    while let Some(frame) = frames.next_frame()? {
        let report = mission.on_frame(autopilot, &frame, front)?;
        // the window the front end needs in the next frame (sensor windowing); the whole image
        // when no image will be looked at (a source that skips images then need not window)
        frames.request_roi(if mission.needs_images() { front.next_roi() } else { None });
        observer(&report);
        if let Some(o) = mission.outcome(&report.nav) {
            return Ok(o);
        }
        let start = *t0.get_or_insert(frame.t_s);
        if frame.t_s - start > max_duration_s {
            return Ok(MissionOutcome::TimedOut);
        }
    }
    Ok(MissionOutcome::FramesEnded)
}
