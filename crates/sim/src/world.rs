//! The simulated world: a [`SimVehicle`] flying over a rendered [`Scene`], producing camera frames
//! at the camera rate with the configured latency. It implements both seams, so the landing loop
//! flies it exactly as it would fly a real PX4 with a real camera:
//!
//! - [`FrameSource`]: `next_frame` advances the physics to the next exposure instant, renders the
//!   camera at the **true** pose of that instant (with motion blur over the exposure when
//!   configured), and returns the frame. Physics runs at its own rate; images are rendered only at
//!   the camera rate, so a landing costs one render per frame.
//! - [`Autopilot`]: delegated to the vehicle (PX4-like goto / hold / land, nav estimate with errors).
//!
//! # Time stamps and latency
//! A frame exposed at `t_e` is stamped `t_e + camera.latency_s` and delivered when the simulation
//! reaches that time: with a non-zero latency the stamp is late by exactly that much (a camera
//! pipeline stamping on arrival), which is the image/attitude latency error the estimator's own
//! `latency_s` parameter exists to compensate. With the default latency 0 the stamp is the exposure.
//!
//! # Truth
//! [`SimWorld::truth`] and [`SimWorld::vehicle`] give the true state and the contact time for
//! metrics and logs; the landing system never sees them.
//!
//! Deterministic: the render noise stream is `Rng::derive(seed, RENDER_STREAM)`, the vehicle owns
//! its own streams; same config and seed → bit-identical frames and flights.

use nalgebra::Vector3;
use touchdown_core::frames::{Body, Ned};
use touchdown_core::geodesy::Geodetic;
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::messages::{Frame, GotoSetpoint, NavState};
use touchdown_core::pose::{Pose, Rotation};
use touchdown_core::rng::Rng;
use touchdown_core::seams::{Autopilot, AutopilotError, FrameSource, FrameSourceError};

use crate::camera::SimCamera;
use crate::render::{RenderError, RenderOptions, Renderer, TileCache, ned_from_camera};
use crate::scene::Scene;
use crate::vehicle::{SimVehicle, TrueState};

/// Stream index of the render (sensor) noise, apart from the vehicle's streams (1–10).
pub const RENDER_STREAM: u64 = 100;

/// Why the world could not do something.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The vehicle refused a command.
    #[error(transparent)]
    Autopilot(#[from] AutopilotError),
    /// The vehicle did not reach the start point in time.
    #[error("the vehicle did not reach the start point {target_ned_m:?} within {timeout_s} s (at {at_ned_m:?})")]
    StartNotReached {
        /// The start point (NED, m).
        target_ned_m: [f64; 3],
        /// Where it was (true NED, m).
        at_ned_m: [f64; 3],
        /// The time allowed (s).
        timeout_s: f64,
    },
}

/// The simulated world.
#[derive(Debug)]
pub struct SimWorld {
    vehicle: SimVehicle,
    renderer: Renderer,
    camera: SimCamera,
    rng: Rng,
    seq: u64,
    next_exposure_s: f64,
    render_images: bool,
    frames_rendered: u64,
}

fn ned_from_body(s: &TrueState) -> Pose<Ned, Body> {
    Pose::from_parts(Rotation::from_quaternion(s.ned_from_body), s.p_ned_m)
}

impl SimWorld {
    /// A world of `vehicle` over `scene`, seen by `camera`; `seed` drives the render noise. The
    /// renderer has a texture tile cache of its own ([`Renderer::new`]).
    pub fn new(scene: &Scene, camera: SimCamera, vehicle: SimVehicle, seed: u64) -> Result<Self, WorldError> {
        let renderer = Renderer::new(scene, &camera)?;
        Ok(Self::with_renderer(renderer, camera, vehicle, seed))
    }

    /// [`SimWorld::new`] whose renderer keeps its baked texture tiles in `cache`, shared with
    /// every other renderer and world given the same cache, on any thread
    /// ([`Renderer::with_tile_cache`]): a world over a ground whose tiles another world baked
    /// starts with them baked. Frames, and so flights, are the same as with [`SimWorld::new`],
    /// bit for bit (a tile is a pure function of the texture; [`TileCache`]).
    pub fn with_tile_cache(
        scene: &Scene,
        camera: SimCamera,
        vehicle: SimVehicle,
        seed: u64,
        cache: &TileCache,
    ) -> Result<Self, WorldError> {
        let renderer = Renderer::with_tile_cache(scene, &camera, RenderOptions::default(), cache)?;
        Ok(Self::with_renderer(renderer, camera, vehicle, seed))
    }

    fn with_renderer(renderer: Renderer, camera: SimCamera, vehicle: SimVehicle, seed: u64) -> Self {
        let next_exposure_s = vehicle.time_s();
        Self {
            vehicle,
            renderer,
            camera,
            rng: Rng::derive(seed, RENDER_STREAM),
            seq: 0,
            next_exposure_s,
            render_images: true,
            frames_rendered: 0,
        }
    }

    /// The vehicle (truth, contact time, flight stack).
    pub fn vehicle(&self) -> &SimVehicle {
        &self.vehicle
    }
    /// The vehicle, mutable (scripted flying before the landing starts).
    pub fn vehicle_mut(&mut self) -> &mut SimVehicle {
        &mut self.vehicle
    }
    /// The camera.
    pub fn camera(&self) -> &SimCamera {
        &self.camera
    }
    /// The renderer (e.g. the ideal projection of the marker corners for diagnostics).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }
    /// The true state now.
    pub fn truth(&self) -> TrueState {
        self.vehicle.truth()
    }
    /// Simulation time (s).
    pub fn time_s(&self) -> f64 {
        self.vehicle.time_s()
    }
    /// Frames rendered so far.
    pub fn frames_rendered(&self) -> u64 {
        self.frames_rendered
    }
    /// Whether frames carry rendered images (default true). Off, frames still come at the camera
    /// rate (they drive the loop's clock) with an empty image: for controllers that do not look,
    /// such as the GPS-only baseline.
    pub fn set_render_images(&mut self, on: bool) {
        self.render_images = on;
    }

    /// The true camera pose now.
    pub fn ned_from_camera(&self) -> Pose<Ned, touchdown_core::frames::Camera> {
        ned_from_camera(&self.camera, &ned_from_body(&self.vehicle.truth()))
    }

    /// Arms, takes off to the altitude of `start_ned_m` above home and flies to it (a goto), then
    /// waits until the estimated position is within `tolerance_m` of it and the estimated speed
    /// below 0.2 m/s.
    /// Frames are not produced meanwhile; the next frame is exposed after the arrival.
    pub fn fly_to_start(
        &mut self,
        start_ned_m: &Vector3<f64>,
        yaw_rad: Option<f64>,
        tolerance_m: f64,
        timeout_s: f64,
    ) -> Result<(), WorldError> {
        let t0 = self.vehicle.time_s();
        let alt = -start_ned_m.z;
        self.vehicle.arm()?;
        self.vehicle.takeoff(alt)?;
        // the takeoff climbs straight up; give it until 0.5 m below the target before the goto,
        // judged on the autopilot's estimate (the baro bias puts the true height up to ~1 m off)
        let step_s = 0.1;
        while self.vehicle.estimate().p_ned_m.z > start_ned_m.z + 0.5 {
            if self.vehicle.time_s() - t0 > timeout_s {
                return Err(self.not_reached(start_ned_m, timeout_s));
            }
            self.vehicle.step(step_s);
        }
        self.vehicle.goto_ned(start_ned_m, yaw_rad)?;
        loop {
            // judged on the vehicle's own estimate, as PX4 judges arrival: the truth differs from it
            // by the GPS error, which may exceed any tolerance for a whole flight
            let s = self.vehicle.estimate();
            // 0.2 m/s: a hover, not a pass through the point
            if (s.p_ned_m - start_ned_m).norm() <= tolerance_m && s.v_ned_mps.norm() < 0.2 {
                break;
            }
            if self.vehicle.time_s() - t0 > timeout_s {
                return Err(self.not_reached(start_ned_m, timeout_s));
            }
            self.vehicle.step(step_s);
        }
        self.next_exposure_s = self.vehicle.time_s();
        Ok(())
    }

    fn not_reached(&self, target: &Vector3<f64>, timeout_s: f64) -> WorldError {
        let p = self.vehicle.truth().p_ned_m;
        WorldError::StartNotReached {
            target_ned_m: [target.x, target.y, target.z],
            at_ned_m: [p.x, p.y, p.z],
            timeout_s,
        }
    }

    /// Exposes only `roi` of the following frames (`None`: the whole image), as a sensor's
    /// windowing would: [`Frame::roi`] says so, pixels outside are 0. Inside the window the
    /// image is the whole-frame render's, pixel for pixel, so this changes cost, not results.
    pub fn set_roi(&mut self, roi: Option<PixelRect>) {
        self.renderer.set_window(roi);
    }

    /// Renders the next frame (advancing the physics to its delivery time).
    pub fn render_next(&mut self) -> Result<Frame, WorldError> {
        let cfg = self.camera.config();
        let latency = cfg.latency_s.max(0.0);
        let exposure = cfg.exposure_time_s.max(0.0);
        let blur = cfg.motion_blur_samples > 1 && exposure > 0.0;
        // never in the past: if the vehicle was stepped directly (scripted flying), the next
        // exposure is now
        let t_e = self.next_exposure_s.max(self.vehicle.time_s());
        let mut image = GrayImage::default();
        if self.render_images {
            if blur {
                // exposure centred on t_e
                self.vehicle.run_until(t_e - 0.5 * exposure);
                let start = ned_from_camera(&self.camera, &ned_from_body(&self.vehicle.truth()));
                self.vehicle.run_until(t_e + 0.5 * exposure);
                let end = ned_from_camera(&self.camera, &ned_from_body(&self.vehicle.truth()));
                self.renderer.render_motion(&start, &end, &mut self.rng, &mut image)?;
            } else {
                self.vehicle.run_until(t_e);
                let pose = ned_from_camera(&self.camera, &ned_from_body(&self.vehicle.truth()));
                self.renderer.render(&pose, &mut self.rng, &mut image)?;
            }
            self.frames_rendered += 1;
        }
        self.vehicle.run_until(t_e + latency);
        let roi = if self.render_images { self.renderer.window() } else { None };
        let frame = Frame { t_s: t_e + latency, seq: self.seq, image, roi };
        self.seq += 1;
        self.next_exposure_s = t_e + self.camera.frame_period_s();
        Ok(frame)
    }
}

impl FrameSource for SimWorld {
    fn next_frame(&mut self) -> Result<Option<Frame>, FrameSourceError> {
        self.render_next().map(Some).map_err(|e| FrameSourceError::Failed(e.to_string()))
    }
    fn request_roi(&mut self, roi: Option<PixelRect>) {
        self.set_roi(roi);
    }
}

impl Autopilot for SimWorld {
    fn nav(&mut self) -> Result<NavState, AutopilotError> {
        self.vehicle.nav()
    }
    fn home(&mut self) -> Result<Geodetic, AutopilotError> {
        self.vehicle.home()
    }
    fn arm(&mut self) -> Result<(), AutopilotError> {
        self.vehicle.arm()
    }
    fn takeoff(&mut self, alt_rel_m: f64) -> Result<(), AutopilotError> {
        self.vehicle.takeoff(alt_rel_m)
    }
    fn goto(&mut self, setpoint: &GotoSetpoint) -> Result<(), AutopilotError> {
        self.vehicle.goto(setpoint)
    }
    fn hold(&mut self) -> Result<(), AutopilotError> {
        self.vehicle.hold()
    }
    fn land(&mut self) -> Result<(), AutopilotError> {
        self.vehicle.land()
    }
    fn land_at(&mut self, position: &Geodetic) -> Result<(), AutopilotError> {
        self.vehicle.land_at(position)
    }
}
