//! The simulated vehicle: an Iris-like quadrotor with a PX4-like flight stack and the
//! navigation errors of an EKF2 — the stand-in for PX4 SITL.
//!
//! [`SimVehicle`] steps the physics at a fixed rate (default 500 Hz; the position loop, trajectory
//! and estimator at 100 Hz) and implements [`Autopilot`], which is the only way the landing system
//! sees it. Everything is deterministic from `(config, seed)`: the simulation clock is an integer
//! step count, and every random stream (wind, GPS, barometer, velocity, attitude, heading) is
//! derived from the seed with its own stream index.
//!
//! # Conventions
//! - NED metres about the NED origin, which is the helipad centre **on the ground** (D = 0 is the
//!   ground); the body origin rests at D = −`gear_height_m` when landed.
//! - `home` is the geodetic position of the NED origin ([`HomeConfig`]); altitudes handed over the
//!   seam are "AMSL" = home altitude − D (no geoid is modelled: the home altitude stands for both).
//! - Body FRD, attitude as ZYX Euler of body → NED, seconds of simulation time.
//!
//! # Example
//! ```
//! use touchdown_core::seams::Autopilot;
//! use touchdown_sim::vehicle::{SimVehicle, VehicleConfig};
//! let mut v = SimVehicle::new(VehicleConfig::default(), 1).expect("default config");
//! v.arm().unwrap();
//! v.takeoff(5.0).unwrap();
//! v.run_until(10.0);
//! assert!(v.truth().p_ned_m.z < -4.0);
//! ```

pub mod control;
pub mod dynamics;
pub mod flightstack;
pub mod nav;
pub mod params;
pub mod smoothing;
pub mod wind;

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use touchdown_core::euler::EulerZyx;
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{FlightMode, GotoSetpoint, LandedState, NavState};
use touchdown_core::rng::Rng;
use touchdown_core::seams::{Autopilot, AutopilotError};

pub use flightstack::{Estimate, FlightStack, Mode};
pub use nav::{NavErrorConfig, NavErrors};
pub use params::{Airframe, HomeConfig, Px4Params, VehicleConfig};
pub use wind::{Wind, WindConfig};

use dynamics::{Quadrotor, yaw_of};

/// Standard gravity (m/s²).
pub const GRAVITY_MPS2: f64 = 9.806_65;

/// Stream index of the wind turbulence (the navigation errors use 1–5, see [`nav`]).
const WIND_STREAM: u64 = 10;

/// Why a vehicle could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// A configuration value is out of range or not finite.
    #[error("vehicle config: {field} = {value} is invalid (expected {expected})")]
    InvalidParameter {
        /// The field, as written in the TOML (`px4.MPC_XY_CRUISE`).
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: String,
    },
    /// The home position could not be used.
    #[error("vehicle config: home position: {0}")]
    Home(#[from] touchdown_core::geodesy::GeodesyError),
}

/// The true state of the vehicle (for logs and metrics; the landing system never sees it).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TrueState {
    /// Simulation time (s).
    pub t_s: f64,
    /// Position NED (m).
    pub p_ned_m: Vector3<f64>,
    /// Velocity NED (m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Attitude body → NED.
    pub attitude: EulerZyx,
    /// Attitude body → NED as a quaternion.
    pub ned_from_body: UnitQuaternion<f64>,
    /// Body rates FRD (rad/s).
    pub w_body_radps: Vector3<f64>,
    /// Whether the landing gear touches the ground.
    pub on_ground: bool,
}

/// One estimator sample kept for the latency of the seam.
#[derive(Copy, Clone, Debug)]
struct EstSample {
    t_s: f64,
    est: Estimate,
}

/// The simulated PX4-like vehicle.
#[derive(Clone, Debug)]
pub struct SimVehicle {
    config: VehicleConfig,
    seed: u64,
    local: LocalNed,
    quad: Quadrotor,
    wind: Wind,
    wind_now_ned_mps: Vector3<f64>,
    errors: NavErrors,
    stack: FlightStack,
    steps: u64,
    dt_s: f64,
    ctrl_every: u64,
    est: Estimate,
    history: VecDeque<EstSample>,
    touchdown_t_s: Option<f64>,
    airborne_once: bool,
}

impl SimVehicle {
    /// A disarmed vehicle resting on the ground at the configured start, deterministic from `seed`.
    pub fn new(config: VehicleConfig, seed: u64) -> Result<Self, VehicleError> {
        config.validate()?;
        let h = &config.home;
        let local = LocalNed::new(Geodetic::from_degrees(h.lat_deg, h.lon_deg, h.alt_m))?;
        let quad = Quadrotor::on_ground(config.airframe.clone(), h.start_ne_m, h.start_yaw_deg.to_radians());
        let wind = Wind::new(config.wind.clone(), Rng::derive(seed, WIND_STREAM));
        let wind_now_ned_mps = wind.current_ned_mps();
        let errors = NavErrors::new(config.nav.clone(), seed);
        let stack = FlightStack::new(config.px4.clone(), &config.airframe);
        let dt_s = 1.0 / config.physics_rate_hz;
        let ctrl_every = u64::from(config.physics_per_control());
        let mut v = Self {
            config,
            seed,
            local,
            quad,
            wind,
            wind_now_ned_mps,
            errors,
            stack,
            steps: 0,
            dt_s,
            ctrl_every,
            est: Estimate {
                p_ned_m: Vector3::zeros(),
                v_ned_mps: Vector3::zeros(),
                ned_from_body: UnitQuaternion::identity(),
            },
            history: VecDeque::new(),
            touchdown_t_s: None,
            airborne_once: false,
        };
        v.refresh_estimate();
        v.push_history();
        Ok(v)
    }

    /// The configuration.
    pub fn config(&self) -> &VehicleConfig {
        &self.config
    }
    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Simulation time (s): an integer number of physics steps.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }
    /// Physics step (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }
    /// The local NED frame about home.
    pub fn local_ned(&self) -> &LocalNed {
        &self.local
    }
    /// The flight stack (mode, setpoints, thrust).
    pub fn flight_stack(&self) -> &FlightStack {
        &self.stack
    }
    /// The current error state of the estimator.
    pub fn nav_errors(&self) -> &NavErrors {
        &self.errors
    }
    /// The current wind in NED (m/s).
    pub fn wind_ned_mps(&self) -> Vector3<f64> {
        self.wind_now_ned_mps
    }
    /// Thrust of each motor (N).
    pub fn motor_thrust_n(&self) -> [f64; 4] {
        self.quad.motor_thrust_n()
    }
    /// First instant the gear touched the ground after having flown (s), if it has.
    pub fn touchdown_time_s(&self) -> Option<f64> {
        self.touchdown_t_s
    }
    /// Whether the vehicle is within `NAV_ACC_RAD` (horizontally) of the current loiter target,
    /// judged on the estimate, as PX4's navigator judges "position reached".
    pub fn target_reached(&self) -> bool {
        match self.stack.target_ned_m() {
            Some(t) => (t - self.est.p_ned_m).xy().norm() <= self.config.px4.nav_acc_rad,
            None => false,
        }
    }

    /// The true state.
    pub fn truth(&self) -> TrueState {
        let s = self.quad.state();
        TrueState {
            t_s: self.time_s(),
            p_ned_m: s.p_ned_m,
            v_ned_mps: s.v_ned_mps,
            attitude: EulerZyx::from_matrix(s.ned_from_body.to_rotation_matrix().matrix()),
            ned_from_body: s.ned_from_body,
            w_body_radps: s.w_body_radps,
            on_ground: self.quad.on_ground_contact(),
        }
    }

    /// The current (undelayed) estimate the flight stack controls on.
    pub fn estimate(&self) -> Estimate {
        self.est
    }

    /// The estimate as a [`NavState`] at its own time of validity.
    fn nav_state(&self, t_s: f64, est: &Estimate) -> Result<NavState, AutopilotError> {
        let position = self
            .local
            .geodetic_from_ned(&est.p_ned_m)
            .map_err(|e| AutopilotError::Link(format!("estimate not convertible to geodetic: {e}")))?;
        Ok(NavState {
            t_s,
            position,
            home: self.local.reference(),
            p_ned_m: est.p_ned_m,
            v_ned_mps: est.v_ned_mps,
            attitude: EulerZyx::from_matrix(est.ned_from_body.to_rotation_matrix().matrix()),
            armed: self.stack.armed(),
            landed_state: self.stack.landed_state(),
            mode: self.stack.flight_mode(),
        })
    }

    fn refresh_estimate(&mut self) {
        let s = self.quad.state();
        self.est = Estimate {
            p_ned_m: s.p_ned_m + self.errors.position_error_ned_m(),
            v_ned_mps: s.v_ned_mps + self.errors.velocity_error_ned_mps(),
            ned_from_body: self.errors.estimated_attitude(&s.ned_from_body),
        };
    }

    fn push_history(&mut self) {
        let t = self.time_s();
        self.history.push_back(EstSample { t_s: t, est: self.est });
        // keep what the latency needs plus one sample
        let keep_s = self.config.nav.latency_s + 2.0 / self.config.control_rate_hz;
        while self.history.len() > 2 && self.history.front().is_some_and(|f| t - f.t_s > keep_s) {
            self.history.pop_front();
        }
    }

    /// One physics step.
    pub fn step_once(&mut self) {
        let dt = self.dt_s;
        if self.steps.is_multiple_of(self.ctrl_every) {
            let ctrl_dt = dt * self.ctrl_every as f64;
            self.errors.step(ctrl_dt);
            self.refresh_estimate();
            let t = self.time_s();
            let rate = self.quad.state().w_body_radps;
            let est = self.est;
            self.stack.update_outer(t, ctrl_dt, &est, &rate);
            self.push_history();
        }
        let s = self.quad.state();
        let q_est = self.errors.estimated_attitude(&s.ned_from_body);
        let rate = s.w_body_radps;
        let cmd = self.stack.update_inner(dt, &q_est, &rate);
        let height = -s.p_ned_m.z;
        let v = s.v_ned_mps;
        self.wind_now_ned_mps = self.wind.step(dt, height, &v);
        let was_on_ground = self.quad.on_ground_contact();
        self.quad.step(dt, &cmd, &self.wind_now_ned_mps);
        self.steps += 1;
        let on_ground = self.quad.on_ground_contact();
        if !on_ground && self.quad.state().p_ned_m.z < self.quad.ground_d_m() - 0.5 {
            self.airborne_once = true;
        }
        if on_ground && !was_on_ground && self.airborne_once {
            self.touchdown_t_s = Some(self.time_s());
            self.airborne_once = false;
        }
    }

    /// Advances the simulation by `dt_s` (rounded to whole physics steps).
    pub fn step(&mut self, dt_s: f64) {
        let t = self.time_s() + dt_s.max(0.0);
        self.run_until(t);
    }

    /// Runs until simulation time `t_s` (the last whole physics step not after it).
    pub fn run_until(&mut self, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        let target_steps = (t_s / self.dt_s + 1e-9).floor();
        if target_steps <= self.steps as f64 {
            return;
        }
        let target_steps = target_steps as u64;
        while self.steps < target_steps {
            self.step_once();
        }
    }

    /// Goto in local NED metres (a convenience over [`Autopilot::goto`] with the same checks).
    pub fn goto_ned(&mut self, target_ned_m: &Vector3<f64>, yaw_rad: Option<f64>) -> Result<(), AutopilotError> {
        if !target_ned_m.iter().all(|c| c.is_finite()) {
            return Err(AutopilotError::InvalidArgument {
                what: "goto target",
                detail: format!("{target_ned_m:?} is not finite"),
            });
        }
        self.check_goto(yaw_rad)?;
        self.stack.reposition([Some(target_ned_m.x), Some(target_ned_m.y), Some(target_ned_m.z)], yaw_rad);
        Ok(())
    }

    fn check_goto(&self, yaw_rad: Option<f64>) -> Result<(), AutopilotError> {
        if let Some(y) = yaw_rad
            && !y.is_finite()
        {
            return Err(AutopilotError::InvalidArgument { what: "goto yaw", detail: format!("{y} is not finite") });
        }
        if !self.stack.armed() {
            return Err(AutopilotError::Denied { command: "DO_REPOSITION", reason: "vehicle is disarmed".into() });
        }
        if self.stack.landed() {
            return Err(AutopilotError::Denied {
                command: "DO_REPOSITION",
                reason: "vehicle is landed; take off first".into(),
            });
        }
        Ok(())
    }

    /// Current heading of the estimate (rad).
    pub fn estimated_yaw_rad(&self) -> f64 {
        yaw_of(&self.est.ned_from_body)
    }

    /// Mode and landed state as reported through the seam.
    pub fn status(&self) -> (FlightMode, LandedState, bool) {
        (self.stack.flight_mode(), self.stack.landed_state(), self.stack.armed())
    }
}

/// Where a biased vision system would put a point seen from the vehicle (NE, m): the true vector
/// from the vehicle to `point_ne_m` rotated by `bearing_bias_rad` about the vehicle (the paper's
/// β_θ) and lengthened by `radial_bias_m` (β_r), added to the autopilot's estimated position.
/// Re-issuing gotos to this every second is the recipe of the inter-waypoint spin effect.
pub fn biased_sighting_ne(
    est_ne_m: &nalgebra::Vector2<f64>,
    true_ne_m: &nalgebra::Vector2<f64>,
    point_ne_m: &nalgebra::Vector2<f64>,
    bearing_bias_rad: f64,
    radial_bias_m: f64,
) -> nalgebra::Vector2<f64> {
    let rel = point_ne_m - true_ne_m;
    let seen = if rel.norm() > 1e-9 {
        nalgebra::Rotation2::new(bearing_bias_rad) * rel + rel.normalize() * radial_bias_m
    } else {
        rel
    };
    est_ne_m + seen
}

impl Autopilot for SimVehicle {
    /// The estimate `latency_s` old (the newest sample not younger than that).
    fn nav(&mut self) -> Result<NavState, AutopilotError> {
        let t_valid = self.time_s() - self.config.nav.latency_s;
        let sample = self.history.iter().rev().find(|s| s.t_s <= t_valid + 1e-12).or_else(|| self.history.front());
        let (t, est) = match sample {
            Some(s) => (s.t_s, s.est),
            None => (self.time_s(), self.est),
        };
        self.nav_state(t, &est)
    }

    fn home(&mut self) -> Result<Geodetic, AutopilotError> {
        Ok(self.local.reference())
    }

    fn arm(&mut self) -> Result<(), AutopilotError> {
        if self.stack.armed() {
            return Ok(());
        }
        if !self.quad.on_ground_contact() {
            return Err(AutopilotError::Denied { command: "ARM", reason: "not on the ground".into() });
        }
        self.stack.arm(self.time_s());
        Ok(())
    }

    fn takeoff(&mut self, alt_rel_m: f64) -> Result<(), AutopilotError> {
        if !alt_rel_m.is_finite() || !(1.0..=500.0).contains(&alt_rel_m) {
            return Err(AutopilotError::InvalidArgument {
                what: "takeoff altitude",
                detail: format!("{alt_rel_m} m; expected 1…500 m above home"),
            });
        }
        if !self.stack.armed() {
            return Err(AutopilotError::Denied {
                command: "NAV_TAKEOFF",
                reason: "vehicle is disarmed; arm first".into(),
            });
        }
        if !self.stack.landed() {
            return Err(AutopilotError::Denied { command: "NAV_TAKEOFF", reason: "already in the air".into() });
        }
        let est = self.est;
        self.stack.takeoff(&est, -alt_rel_m);
        Ok(())
    }

    fn goto(&mut self, setpoint: &GotoSetpoint) -> Result<(), AutopilotError> {
        self.check_goto(setpoint.yaw_rad)?;
        let g = setpoint.position;
        let ll_given = g.lat_rad.is_finite() && g.lon_rad.is_finite();
        if !ll_given && (!g.lat_rad.is_nan() || !g.lon_rad.is_nan()) {
            return Err(AutopilotError::InvalidArgument {
                what: "goto position",
                detail: "latitude and longitude must both be finite, or both NaN (keep)".into(),
            });
        }
        if g.alt_m.is_infinite() {
            return Err(AutopilotError::InvalidArgument { what: "goto altitude", detail: "infinite".into() });
        }
        let alt = if g.alt_m.is_finite() { g.alt_m } else { self.local.reference().alt_m };
        let probe = Geodetic::new(
            if ll_given { g.lat_rad } else { self.local.reference().lat_rad },
            if ll_given { g.lon_rad } else { self.local.reference().lon_rad },
            alt,
        );
        let ned = self
            .local
            .ned_from_geodetic(&probe)
            .map_err(|e| AutopilotError::InvalidArgument { what: "goto position", detail: e.to_string() })?;
        let d = if g.alt_m.is_finite() { Some(ned.z) } else { None };
        let (n, e) = if ll_given { (Some(ned.x), Some(ned.y)) } else { (None, None) };
        self.stack.reposition([n, e, d], setpoint.yaw_rad);
        Ok(())
    }

    fn hold(&mut self) -> Result<(), AutopilotError> {
        if self.stack.armed() && !self.stack.landed() {
            self.stack.hold();
        }
        Ok(())
    }

    fn land(&mut self) -> Result<(), AutopilotError> {
        if !self.stack.armed() {
            return Err(AutopilotError::Denied { command: "NAV_LAND", reason: "vehicle is disarmed".into() });
        }
        let t = self.time_s();
        self.stack.land(t);
        Ok(())
    }

    /// PX4's mission LAND item: land mode with the horizontal target at `position` (its altitude
    /// is ignored) for the whole descent.
    fn land_at(&mut self, position: &Geodetic) -> Result<(), AutopilotError> {
        if !(position.lat_rad.is_finite() && position.lon_rad.is_finite()) {
            return Err(AutopilotError::InvalidArgument {
                what: "land position",
                detail: format!("latitude {} / longitude {} rad must be finite", position.lat_rad, position.lon_rad),
            });
        }
        if !self.stack.armed() {
            return Err(AutopilotError::Denied { command: "NAV_LAND", reason: "vehicle is disarmed".into() });
        }
        // the horizontal position only: at home altitude, so that a NaN altitude is no error
        let probe = Geodetic::new(position.lat_rad, position.lon_rad, self.local.reference().alt_m);
        let ned = self
            .local
            .ned_from_geodetic(&probe)
            .map_err(|e| AutopilotError::InvalidArgument { what: "land position", detail: e.to_string() })?;
        let t = self.time_s();
        self.stack.land_at(t, [ned.x, ned.y]);
        Ok(())
    }
}
