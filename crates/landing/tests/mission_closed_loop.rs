//! The whole companion-computer loop (`mission::fly`: estimator + filter + Algorithm 1 over the
//! seams) against a kinematic stand-in for the autopilot and a perfect vision front end: the vehicle
//! must descend from the paper's start point and land on the pad, with 1 Hz gotos whose altitudes
//! follow Eq. 20, then a single land command below h0.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use touchdown_core::euler::EulerZyx;
use touchdown_core::frames::{Camera, Marker};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::image::GrayImage;
use touchdown_core::messages::{FlightMode, Frame, GotoSetpoint, LandedState, MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::pose::{Pose, Rotation};
use touchdown_core::seams::{Autopilot, AutopilotError, FrameSource, FrameSourceError};
use touchdown_landing::estimator::{Estimator, EstimatorConfig};
use touchdown_landing::mission::{Controller, FrontError, MarkerFront, Mission, MissionOutcome, ViewPrior, fly};
use touchdown_landing::strategy::{Command, Strategy, StrategyConfig};

struct State {
    t: f64,
    p: Vector3<f64>,
    yaw: f64,
    target: Option<(Vector3<f64>, Option<f64>)>,
    landing: bool,
    landed: bool,
    local: LocalNed,
    commands: Vec<(f64, Command)>,
}

/// Point mass: 2 m/s horizontally and 1.5 m/s vertically towards the target, yaw at 45°/s;
/// land mode descends at 0.7 m/s (MPC_LAND_SPEED) and stops on the ground.
fn advance(s: &mut State, dt: f64) {
    if s.landed {
        return;
    }
    if s.landing {
        s.p.z = (s.p.z + 0.7 * dt).min(0.0);
        s.landed = s.p.z >= 0.0;
    } else if let Some((tgt, yaw)) = s.target {
        let d = tgt - s.p;
        let h = d.xy();
        let step_h = h.norm().min(2.0 * dt);
        if h.norm() > 0.0 {
            let u = h / h.norm();
            s.p.x += u.x * step_h;
            s.p.y += u.y * step_h;
        }
        s.p.z += d.z.clamp(-1.5 * dt, 1.5 * dt);
        if let Some(y) = yaw {
            let e = touchdown_core::euler::wrap_pi(y - s.yaw);
            s.yaw += e.clamp(-0.785 * dt, 0.785 * dt);
        }
    }
    s.t += dt;
}

#[derive(Clone)]
struct Shared(Rc<RefCell<State>>);

impl Autopilot for Shared {
    fn nav(&mut self) -> Result<NavState, AutopilotError> {
        let s = self.0.borrow();
        Ok(NavState {
            t_s: s.t,
            position: s.local.geodetic_from_ned(&s.p).map_err(|e| AutopilotError::Link(e.to_string()))?,
            home: s.local.reference(),
            p_ned_m: s.p,
            v_ned_mps: Vector3::zeros(),
            attitude: EulerZyx::new(0.0, 0.0, s.yaw),
            armed: true,
            landed_state: if s.landed { LandedState::OnGround } else { LandedState::InAir },
            mode: if s.landing { FlightMode::Land } else { FlightMode::Loiter },
        })
    }
    fn arm(&mut self) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn takeoff(&mut self, _: f64) -> Result<(), AutopilotError> {
        Ok(())
    }
    fn goto(&mut self, sp: &GotoSetpoint) -> Result<(), AutopilotError> {
        let mut s = self.0.borrow_mut();
        let mut n = s.local.ned_from_geodetic(&sp.position).map_err(|e| AutopilotError::Link(e.to_string()))?;
        n.z = -(sp.position.alt_m - s.local.reference().alt_m);
        s.target = Some((n, sp.yaw_rad));
        let t = s.t;
        s.commands.push((t, Command::Goto(*sp)));
        Ok(())
    }
    fn hold(&mut self) -> Result<(), AutopilotError> {
        let mut s = self.0.borrow_mut();
        let p = s.p;
        s.target = Some((p, None));
        let t = s.t;
        s.commands.push((t, Command::Hold));
        Ok(())
    }
    fn land(&mut self) -> Result<(), AutopilotError> {
        let mut s = self.0.borrow_mut();
        s.landing = true;
        let t = s.t;
        s.commands.push((t, Command::Land));
        Ok(())
    }
}

impl FrameSource for Shared {
    fn next_frame(&mut self) -> Result<Option<Frame>, FrameSourceError> {
        let mut s = self.0.borrow_mut();
        advance(&mut s, 0.05);
        Ok(Some(Frame { t_s: s.t, seq: (s.t * 20.0).round() as u64, image: GrayImage::new(1, 1, 0), roi: None }))
    }
}

/// Perfect vision: the pad's pose in the camera, from the true state, whenever it is below 25 m.
impl MarkerFront for Shared {
    fn observe(&mut self, _: &GrayImage, _: &ViewPrior) -> Result<Vec<MarkerObservation>, FrontError> {
        let s = self.0.borrow();
        if -s.p.z > 25.0 {
            return Ok(Vec::new());
        }
        let body = Pose::<touchdown_core::Ned, touchdown_core::Body>::from_parts(
            EulerZyx::new(0.0, 0.0, s.yaw).rotation(),
            s.p,
        );
        let ned_from_camera = body * MountChain::default().body_from_camera();
        // the pad: marker x East, y North, z up, at the NED origin
        let m = nalgebra::Matrix3::from_columns(&[Vector3::y(), Vector3::x(), -Vector3::z()]);
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        let ned_from_marker: Pose<touchdown_core::Ned, Marker> =
            Pose::from_parts(Rotation::from_quaternion(q), Vector3::zeros());
        let camera_from_marker: Pose<Camera, Marker> = ned_from_camera.inverse() * ned_from_marker;
        Ok(vec![MarkerObservation {
            id: 68,
            corners_px: [[0.0; 2]; 4],
            camera_from_marker,
            reprojection_error_px: 0.0,
            ambiguity_ratio: 10.0,
        }])
    }
}

/// The stand-in at `p` (NED about the pad) with heading `yaw`, and the default estimator.
fn stand_in(p: Vector3<f64>, yaw: f64) -> (Shared, Estimator) {
    let local = LocalNed::new(Geodetic::from_degrees(40.33, -3.77, 650.0)).unwrap();
    let state = State { t: 0.0, p, yaw, target: None, landing: false, landed: false, local, commands: Vec::new() };
    let estimator = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
    (Shared(Rc::new(RefCell::new(state))), estimator)
}

#[test]
fn lands_on_the_pad_from_the_papers_start_point() {
    let (shared, estimator) = stand_in(Vector3::new(10.0, 10.0, -20.0), 0.3);
    let strategy = Strategy::new(StrategyConfig::default()).unwrap();
    let mut mission = Mission::new(estimator, Controller::Vision(Box::new(strategy)));
    let (mut ap, mut frames, mut front) = (shared.clone(), shared.clone(), shared.clone());
    let outcome = fly(&mut ap, &mut frames, &mut front, &mut mission, 300.0, &mut |_| {}).unwrap();
    assert_eq!(outcome, MissionOutcome::LandedOnVision);
    let s = shared.0.borrow();
    // perfect vision and a vehicle that reaches its targets: the touchdown is on the pad centre to
    // the horizontal step of the point mass in one frame (2 m/s × 0.05 s)
    assert!(s.p.xy().norm() < 0.1, "touchdown at {:?}", s.p);
    assert!(touchdown_core::euler::wrap_pi(s.yaw).abs() < 0.05, "aligned with the pad (azimuth 0): {}", s.yaw);
    let lands: Vec<_> = s.commands.iter().filter(|c| c.1 == Command::Land).collect();
    assert_eq!(lands.len(), 1, "one land command");
    let gotos: Vec<f64> = s.commands.iter().filter(|c| matches!(c.1, Command::Goto(_))).map(|c| c.0).collect();
    assert!(gotos.len() > 10, "{} gotos", gotos.len());
    for w in gotos.windows(2) {
        // 1 Hz decisions: consecutive gotos are at least one tick apart (frame times are multiples
        // of 0.05 s; 1e-9 for the accumulated float time)
        assert!(w[1] - w[0] >= 1.0 - 1e-9, "gotos at {} and {}", w[0], w[1]);
    }
    // the whole descent from 20 m at ≤ 10 % of the height per tick, then 2 m at 0.7 m/s
    assert!(s.t > 20.0 && s.t < 120.0, "landed after {} s", s.t);
}

/// The GPS-only baseline flies PX4's mission LAND (`Autopilot::land_at`). An autopilot whose seam
/// does not implement it (the trait's default, as this stand-in) must stop the flight with a clear
/// "unsupported" error, not land somewhere else.
#[test]
fn gps_baseline_on_an_autopilot_without_land_at_stops_with_unsupported() {
    use touchdown_landing::baseline::{BaselineConfig, GpsBaseline};
    use touchdown_landing::mission::MissionError;
    let (shared, estimator) = stand_in(Vector3::new(3.0, 3.0, -20.0), 0.0);
    let pad = shared.0.borrow().local.reference();
    let baseline = GpsBaseline::new(BaselineConfig::default(), pad).unwrap();
    let mut mission = Mission::new(estimator, Controller::Gps(baseline));
    let (mut ap, mut frames, mut front) = (shared.clone(), shared.clone(), shared.clone());
    let err = fly(&mut ap, &mut frames, &mut front, &mut mission, 60.0, &mut |_| {}).unwrap_err();
    // 4.2 m from the pad, inside NAV_ACC_RAD: the very first command is the LAND item
    assert!(matches!(err, MissionError::Autopilot(AutopilotError::Unsupported { .. })), "{err:?}");
    assert!(err.to_string().contains("does not support"), "{err}");
    let s = shared.0.borrow();
    assert!(!s.landing && s.commands.is_empty(), "nothing was sent: {:?}", s.commands);
}
