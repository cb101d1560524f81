//! The PX4-like flight stack: modes (idle, takeoff, loiter/reposition, land), the trajectory,
//! rate-limited yaw, the control cascade, the land detector and auto-disarm.
//!
//! Behaviour follows PX4 multicopter auto mode (navigator `Loiter::reposition`,
//! `FlightTaskAuto`, `PositionSmoothing`, `MulticopterLandDetector`, commander auto-disarm):
//! - a reposition (goto) becomes the LOITER target; the trajectory flies a horizontally straight
//!   line to it (horizontal and vertical speeds limited independently, as in PX4) and stops there,
//!   creeping onto it at the end with PX4's speed limit; the trajectory state is never reset by a
//!   new target;
//! - a given heading is approached along PX4's heading smoothing: rate ≤ `MPC_YAWRAUTO_MAX`,
//!   yaw acceleration ≤ `MPC_YAWRAUTO_ACC` (the limits are on the setpoint, as in PX4);
//! - takeoff climbs at `MPC_TKO_SPEED` above the current position and then loiters;
//! - hold loiters at the trajectory's stopping point;
//! - land holds xy at the stopping point (Land mode) or at given coordinates (a mission LAND
//!   item, [`FlightStack::land_at`]) and descends at `MPC_LAND_SPEED` below `MPC_LAND_ALT2`,
//!   at `MPC_Z_VEL_MAX_DN` above `MPC_LAND_ALT1`, linearly interpolated in between (altitude =
//!   the estimated height above home);
//! - the land detector declares ground contact, then "maybe landed", then landed, each stage
//!   after a third of `LNDMC_TRIG_TIME` of its conditions; `COM_DISARM_LAND` later it disarms.

use nalgebra::{UnitQuaternion, Vector3};
use touchdown_core::euler::wrap_pi;
use touchdown_core::messages::{FlightMode, LandedState};

use super::control::{AttitudeController, AttitudeSetpoint, PositionController, PositionSetpoint, RateController};
use super::dynamics::{Mixer, WrenchCommand, yaw_of};
use super::params::{Airframe, Px4Params};
use super::smoothing::{JerkLimitedAxis, PositionSmoothing, SmoothingLimits, px4_max_speed_from_distance_mps};

/// The estimated state the flight stack controls on.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Position NED about home (m).
    pub p_ned_m: Vector3<f64>,
    /// Velocity NED (m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Attitude body → NED.
    pub ned_from_body: UnitQuaternion<f64>,
}

/// Internal mode of the flight stack.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Mode {
    /// Motors off.
    Disarmed,
    /// Armed on the ground, motors idling (since the given time, s).
    ArmedIdle {
        /// Time of arming or landing (s).
        since_s: f64,
    },
    /// Climbing to a target (NED, m).
    Takeoff {
        /// Target position.
        target_ned_m: Vector3<f64>,
        /// D of the estimate when the takeoff began (m).
        start_d_m: f64,
    },
    /// Loitering at / flying to a target (NED, m).
    Loiter {
        /// Target position.
        target_ned_m: Vector3<f64>,
    },
    /// Land mode, holding xy at a target.
    Land {
        /// Target North/East (the D component is unused).
        target_ned_m: Vector3<f64>,
    },
}

/// Land detector stages (PX4 `MulticopterLandDetector`-like).
#[derive(Clone, Debug, Default)]
struct LandDetector {
    contact_s: f64,
    maybe_s: f64,
    landed_s: f64,
    ground_contact: bool,
    maybe_landed: bool,
}

/// Rotation-rate limit of the land detector (rad/s): PX4 `LNDMC_ROT_MAX` 20 °/s.
const LNDMC_ROT_MAX_RADPS: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// PX4 `NAV_MC_ALT_RAD`: vertical acceptance radius ending the takeoff (m).
const NAV_MC_ALT_RAD_M: f64 = 0.8;

/// The flight stack.
#[derive(Clone, Debug)]
pub struct FlightStack {
    prm: Px4Params,
    mixer: Mixer,
    max_thrust_total_n: f64,
    idle_thrust_n: f64,
    hover_thrust: f64,
    mode: Mode,
    landed: bool,
    landed_since_s: Option<f64>,
    detector: LandDetector,
    traj: PositionSmoothing,
    yaw_target_rad: f64,
    yaw_sp_rad: f64,
    yaw_rate_sp_radps: f64,
    pos_ctrl: PositionController,
    att_ctrl: AttitudeController,
    rate_ctrl: RateController,
    att_sp: AttitudeSetpoint,
    rate_sp_radps: Vector3<f64>,
    pos_sp: Option<PositionSetpoint>,
    freeze_integrators: bool,
    last_est: Option<Estimate>,
}

impl FlightStack {
    /// A disarmed flight stack.
    pub fn new(prm: Px4Params, airframe: &Airframe) -> Self {
        let hover_thrust = airframe.hover_thrust_frac();
        Self {
            prm,
            mixer: Mixer::new(airframe),
            max_thrust_total_n: 4.0 * airframe.max_thrust_per_motor_n,
            idle_thrust_n: airframe.idle_thrust_frac * airframe.max_thrust_per_motor_n,
            hover_thrust,
            mode: Mode::Disarmed,
            landed: true,
            landed_since_s: None,
            detector: LandDetector::default(),
            traj: PositionSmoothing::at_rest(&Vector3::zeros()),
            yaw_target_rad: 0.0,
            yaw_sp_rad: 0.0,
            yaw_rate_sp_radps: 0.0,
            pos_ctrl: PositionController::new(hover_thrust),
            att_ctrl: AttitudeController,
            rate_ctrl: RateController::default(),
            att_sp: AttitudeSetpoint {
                ned_from_body: UnitQuaternion::identity(),
                thrust_frac: 0.0,
                yaw_rate_radps: 0.0,
            },
            rate_sp_radps: Vector3::zeros(),
            pos_sp: None,
            freeze_integrators: true,
            last_est: None,
        }
    }

    /// The PX4 parameters.
    pub fn params(&self) -> &Px4Params {
        &self.prm
    }
    /// The internal mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// Armed.
    pub fn armed(&self) -> bool {
        !matches!(self.mode, Mode::Disarmed)
    }
    /// Whether the land detector says landed.
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// The mode as the seam reports it.
    pub fn flight_mode(&self) -> FlightMode {
        match self.mode {
            Mode::Disarmed | Mode::ArmedIdle { .. } => FlightMode::Idle,
            Mode::Takeoff { .. } => FlightMode::Takeoff,
            Mode::Loiter { .. } => FlightMode::Loiter,
            Mode::Land { .. } => {
                if self.landed {
                    FlightMode::Idle
                } else {
                    FlightMode::Land
                }
            }
        }
    }
    /// MAV_LANDED_STATE.
    pub fn landed_state(&self) -> LandedState {
        if self.landed {
            return LandedState::OnGround;
        }
        match self.mode {
            Mode::Takeoff { .. } => LandedState::TakingOff,
            Mode::Land { .. } => LandedState::Landing,
            _ => LandedState::InAir,
        }
    }
    /// The current loiter / takeoff target (NED, m), if any.
    pub fn target_ned_m(&self) -> Option<Vector3<f64>> {
        match self.mode {
            Mode::Takeoff { target_ned_m, .. } | Mode::Loiter { target_ned_m } => Some(target_ned_m),
            Mode::Land { target_ned_m } => Some(target_ned_m),
            _ => None,
        }
    }
    /// The trajectory setpoint of the last control step (NED position, velocity, acceleration).
    pub fn position_setpoint(&self) -> Option<PositionSetpoint> {
        self.pos_sp
    }
    /// Collective thrust commanded (fraction of the maximum).
    pub fn thrust_frac(&self) -> f64 {
        self.att_sp.thrust_frac
    }
    /// The yaw setpoint (rad) after rate limiting.
    pub fn yaw_setpoint_rad(&self) -> f64 {
        self.yaw_sp_rad
    }
    /// The yaw-rate feed-forward of the setpoint (rad/s): the rate of the smoothed heading, what PX4
    /// publishes as `trajectory_setpoint.yawspeed`.
    pub fn yaw_rate_setpoint_radps(&self) -> f64 {
        self.yaw_rate_sp_radps
    }
    /// The body-rate setpoint (FRD, rad/s) the attitude controller gave the rate controller in the
    /// last physics step (zero while not flying).
    pub fn body_rate_setpoint_radps(&self) -> Vector3<f64> {
        self.rate_sp_radps
    }
    /// Whether the trajectory has arrived at the target and stopped.
    pub fn trajectory_settled(&self) -> bool {
        let Some(t) = self.target_ned_m() else { return false };
        let sp = self.traj.setpoint();
        (sp.p_ned_m - t).xy().norm() < 1e-3 && sp.v_ned_mps.norm() < 1e-3
    }

    fn limits(&self, up_speed_mps: f64) -> SmoothingLimits {
        let p = &self.prm;
        SmoothingLimits {
            xy_speed_mps: p.mpc_xy_cruise,
            xy_accel_mps2: p.mpc_acc_hor,
            jerk_mps3: p.mpc_jerk_auto,
            up_speed_mps,
            down_speed_mps: p.mpc_z_v_auto_dn,
            up_accel_mps2: p.mpc_acc_up_max,
            down_accel_mps2: p.mpc_acc_down_max,
            traj_p: p.mpc_xy_traj_p,
        }
    }

    /// Where the trajectory would stop if braked now (NED, m): PX4 uses this as the hold and land
    /// position.
    fn stopping_point(&self) -> Vector3<f64> {
        let sp = self.traj.setpoint();
        let v = sp.v_ned_mps.xy();
        let speed = v.norm();
        let mut p = sp.p_ned_m;
        if speed > 1e-6 {
            let (a, j) = (self.prm.mpc_acc_hor, self.prm.mpc_jerk_auto);
            let d = if speed >= a * a / j {
                speed * speed / (2.0 * a) + speed * a / (2.0 * j)
            } else {
                speed * (speed / j).sqrt()
            };
            p.x += v.x / speed * d;
            p.y += v.y / speed * d;
        }
        p
    }

    // ---- commands (validated by the caller) ----

    /// Arms on the ground.
    pub fn arm(&mut self, t_s: f64) {
        if !self.armed() {
            self.mode = Mode::ArmedIdle { since_s: t_s };
            self.landed = true;
        }
    }
    /// Disarms (motors off).
    pub fn disarm(&mut self) {
        self.mode = Mode::Disarmed;
        self.landed = true;
        self.landed_since_s = None;
        self.pos_ctrl.reset();
        self.rate_ctrl.reset();
    }
    /// Starts a takeoff to `d_target_m` (NED D) above the current estimated position.
    pub fn takeoff(&mut self, est: &Estimate, d_target_m: f64) {
        self.traj.reset(&est.p_ned_m, &Vector3::zeros());
        let yaw = yaw_of(&est.ned_from_body);
        self.yaw_sp_rad = yaw;
        self.yaw_rate_sp_radps = 0.0;
        self.yaw_target_rad = yaw;
        self.pos_ctrl.reset();
        self.rate_ctrl.reset();
        self.detector = LandDetector::default();
        self.landed = false;
        self.landed_since_s = None;
        let target = Vector3::new(est.p_ned_m.x, est.p_ned_m.y, d_target_m);
        self.mode = Mode::Takeoff { target_ned_m: target, start_d_m: est.p_ned_m.z };
    }
    /// Reposition: loiter at `target_ned_m` (components `None` keep the current target's),
    /// heading `yaw_rad` (None keeps the current heading target).
    pub fn reposition(&mut self, target: [Option<f64>; 3], yaw_rad: Option<f64>) {
        let current = self.target_ned_m().unwrap_or_else(|| self.stopping_point());
        let t = Vector3::new(
            target[0].unwrap_or(current.x),
            target[1].unwrap_or(current.y),
            target[2].unwrap_or(match self.mode {
                Mode::Land { .. } => self.traj.setpoint().p_ned_m.z,
                _ => current.z,
            }),
        );
        if let Some(y) = yaw_rad {
            self.yaw_target_rad = wrap_pi(y);
        }
        self.mode = Mode::Loiter { target_ned_m: t };
    }
    /// Hold at the stopping point.
    pub fn hold(&mut self) {
        let p = self.stopping_point();
        self.mode = Mode::Loiter { target_ned_m: p };
    }
    /// Land at the stopping point (PX4's Land mode).
    pub fn land(&mut self, t_s: f64) {
        let p = self.stopping_point();
        self.land_at(t_s, [p.x, p.y]);
    }
    /// Land at North/East `target_ne_m` (PX4's mission LAND item, `_prepareLandSetpoints`): the
    /// same descent and land detector as [`FlightStack::land`], but the horizontal target is the
    /// given point for the whole descent; the trajectory flies there from its current state.
    pub fn land_at(&mut self, t_s: f64, target_ne_m: [f64; 2]) {
        if self.landed {
            // already on the ground: land mode just leads to the disarm timer
            self.landed_since_s.get_or_insert(t_s);
        }
        // the D component is unused in land mode (the descent is a velocity); keep the
        // trajectory's so that `target_ned_m` stays a meaningful point
        let d = self.traj.setpoint().p_ned_m.z;
        self.mode = Mode::Land { target_ned_m: Vector3::new(target_ne_m[0], target_ne_m[1], d) };
    }

    // ---- loops ----

    /// The outer loops at the control rate: mode logic, trajectory, position control, land
    /// detector. `rate_body_radps` is the gyro.
    pub fn update_outer(&mut self, t_s: f64, dt_s: f64, est: &Estimate, rate_body_radps: &Vector3<f64>) {
        self.last_est = Some(*est);
        match self.mode {
            Mode::Disarmed => {
                self.pos_sp = None;
                self.att_sp.thrust_frac = 0.0;
                return;
            }
            Mode::ArmedIdle { since_s } => {
                self.pos_sp = None;
                self.att_sp.thrust_frac = 0.0;
                if t_s - since_s >= self.prm.com_disarm_prflt {
                    self.disarm();
                }
                return;
            }
            _ => {}
        }
        if self.landed {
            // on the ground in land mode (or landed by the detector in any mode): idle, disarm timer
            self.pos_sp = None;
            self.att_sp.thrust_frac = 0.0;
            let since = *self.landed_since_s.get_or_insert(t_s);
            if t_s - since >= self.prm.com_disarm_land {
                self.disarm();
            }
            return;
        }

        // yaw: PX4's HeadingSmoothing (FlightTaskAuto::_smoothYaw), a VelocitySmoothing whose
        // "velocity" is the heading: towards the target heading the shortest way, the heading rate
        // at most MPC_YAWRAUTO_MAX, its change at most MPC_YAWRAUTO_ACC, time-optimal and integrated
        // exactly (piecewise-constant yaw acceleration), arriving with zero rate; the smoothed rate
        // is the yaw-rate feed-forward
        let max_rate = self.prm.mpc_yawrauto_max.to_radians();
        let max_acc = self.prm.mpc_yawrauto_acc.to_radians();
        let target_unwrapped = self.yaw_sp_rad + wrap_pi(self.yaw_target_rad - self.yaw_sp_rad);
        let mut heading = JerkLimitedAxis { a: self.yaw_rate_sp_radps, v: self.yaw_sp_rad, x: 0.0 };
        heading.update(target_unwrapped, max_rate, max_acc, dt_s);
        self.yaw_sp_rad = wrap_pi(heading.v);
        self.yaw_rate_sp_radps = heading.a;

        let height_m = -est.p_ned_m.z;
        let (target, vz_override, up_speed) = match self.mode {
            Mode::Takeoff { target_ned_m, .. } => (target_ned_m, None, self.prm.mpc_tko_speed),
            Mode::Loiter { target_ned_m } => (target_ned_m, None, self.prm.mpc_z_v_auto_up),
            Mode::Land { target_ned_m } => {
                (target_ned_m, Some(self.land_speed_mps(height_m)), self.prm.mpc_z_v_auto_up)
            }
            _ => return,
        };
        let lim = self.limits(up_speed);
        let sp = self.traj.update(&target, vz_override, &lim, dt_s);
        let pos_sp = PositionSetpoint {
            p_ned_m: [
                Some(sp.p_ned_m.x),
                Some(sp.p_ned_m.y),
                if vz_override.is_some() { None } else { Some(sp.p_ned_m.z) },
            ],
            v_ned_mps: sp.v_ned_mps,
            a_ned_mps2: sp.a_ned_mps2,
            yaw_rad: self.yaw_sp_rad,
            yaw_rate_radps: self.yaw_rate_sp_radps,
        };
        self.freeze_integrators = match self.mode {
            // spool-up on the ground: integrators held until clear of the ground (PX4 takeoff ramp)
            Mode::Takeoff { start_d_m, .. } => start_d_m - est.p_ned_m.z < 0.3,
            _ => false,
        };
        // the detector judges the thrust actually commanded so far (the previous step's)
        self.update_land_detector(dt_s, est, rate_body_radps, sp.v_ned_mps.z);
        self.att_sp =
            self.pos_ctrl.update(&self.prm, &pos_sp, &est.p_ned_m, &est.v_ned_mps, dt_s, self.freeze_integrators);
        self.pos_sp = Some(pos_sp);
        if self.detector.ground_contact {
            // PX4 (`limit_thrust_during_landing`): with ground contact the collective drops to the
            // minimum, the attitude is levelled and the integrators are cleared, which is what
            // lets the "maybe landed" and "landed" stages confirm the touchdown
            self.pos_ctrl.reset();
            self.att_sp = AttitudeSetpoint {
                ned_from_body: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_sp_rad),
                thrust_frac: self.prm.mpc_thr_min,
                yaw_rate_radps: 0.0,
            };
        }

        // PX4's navigator completes the takeoff item once the altitude is within NAV_MC_ALT_RAD of
        // it; the loiter keeps the same target and the trajectory goes on creeping onto it
        if let Mode::Takeoff { target_ned_m, .. } = self.mode
            && (est.p_ned_m.z - target_ned_m.z).abs() < NAV_MC_ALT_RAD_M
        {
            self.mode = Mode::Loiter { target_ned_m };
        }
        if self.landed {
            self.landed_since_s = Some(t_s);
            self.pos_ctrl.reset();
            self.rate_ctrl.reset();
            self.att_sp.thrust_frac = 0.0;
        }
    }

    /// Land-mode descent speed at a height above home (m/s, positive down).
    pub fn land_speed_mps(&self, height_m: f64) -> f64 {
        let p = &self.prm;
        if height_m <= p.mpc_land_alt2 {
            p.mpc_land_speed
        } else if height_m >= p.mpc_land_alt1 || p.mpc_land_alt1 - p.mpc_land_alt2 < 1e-6 {
            p.mpc_z_vel_max_dn
        } else {
            let f = (height_m - p.mpc_land_alt2) / (p.mpc_land_alt1 - p.mpc_land_alt2);
            p.mpc_land_speed + f * (p.mpc_z_vel_max_dn - p.mpc_land_speed)
        }
    }

    fn update_land_detector(&mut self, dt_s: f64, est: &Estimate, rate: &Vector3<f64>, vz_sp_mps: f64) {
        if matches!(self.mode, Mode::Takeoff { .. }) {
            self.detector = LandDetector::default();
            return;
        }
        let p = &self.prm;
        let stage_s = p.lndmc_trig_time / 3.0;
        // "hit ground": a descent faster than the detector's threshold is commanded but the
        // vehicle hardly moves vertically (PX4 tightens the vertical threshold while descending;
        // half of LNDMC_Z_VEL_MAX here)
        let descent_commanded = vz_sp_mps > p.lndmc_z_vel_max;
        let still_z = est.v_ned_mps.z.abs() < 0.5 * p.lndmc_z_vel_max;
        let still_xy = est.v_ned_mps.xy().norm() < p.lndmc_xy_vel_max;
        let contact_cond = descent_commanded && still_z && still_xy;
        let d = &mut self.detector;
        d.contact_s = if contact_cond { d.contact_s + dt_s } else { 0.0 };
        d.ground_contact = d.contact_s >= stage_s;
        let low_thrust = self.att_sp.thrust_frac <= p.mpc_thr_min + (self.hover_thrust - p.mpc_thr_min) * 0.3;
        let low_rot = rate.xy().norm() < LNDMC_ROT_MAX_RADPS;
        let maybe_cond = d.ground_contact && low_thrust && low_rot;
        d.maybe_s = if maybe_cond { d.maybe_s + dt_s } else { 0.0 };
        d.maybe_landed = d.maybe_s >= stage_s;
        d.landed_s = if d.maybe_landed { d.landed_s + dt_s } else { 0.0 };
        if d.landed_s >= stage_s {
            self.landed = true;
        }
    }

    /// Whether the land detector currently sees ground contact.
    pub fn ground_contact(&self) -> bool {
        self.detector.ground_contact
    }

    /// The inner loops at the physics rate: attitude and rate control and allocation. Returns
    /// the motor thrust commands (N).
    pub fn update_inner(&mut self, dt_s: f64, q_est: &UnitQuaternion<f64>, rate_body_radps: &Vector3<f64>) -> [f64; 4] {
        let flying = self.armed() && !self.landed && self.pos_sp.is_some();
        if !self.armed() {
            self.rate_sp_radps = Vector3::zeros();
            return [0.0; 4];
        }
        if !flying {
            self.rate_sp_radps = Vector3::zeros();
            return [self.idle_thrust_n; 4];
        }
        let rate_sp = self.att_ctrl.update(&self.prm, q_est, &self.att_sp);
        self.rate_sp_radps = rate_sp;
        let torque_n = self.rate_ctrl.update(&self.prm, &rate_sp, rate_body_radps, dt_s, self.freeze_integrators);
        let rp = self.mixer.unit_roll_pitch_moment_nm();
        let m = Vector3::new(torque_n.x * rp, torque_n.y * rp, torque_n.z * self.mixer.unit_yaw_moment_nm());
        let cmd = WrenchCommand { thrust_n: self.att_sp.thrust_frac * self.max_thrust_total_n, moment_body_nm: m };
        let mut out = self.mixer.allocate(&cmd);
        for t in out.iter_mut() {
            *t = t.max(self.idle_thrust_n);
        }
        out
    }

    /// The highest horizontal speed the trajectory may have `distance_m` before the target (m/s):
    /// `MPC_XY_CRUISE`, limited by PX4's delayed-brake formula ([`px4_max_speed_from_distance_mps`]),
    /// as the planner uses it.
    pub fn approach_speed_limit_mps(&self, distance_m: f64) -> f64 {
        let (a, j) = (self.prm.mpc_acc_hor, self.prm.mpc_jerk_auto);
        self.prm.mpc_xy_cruise.min(px4_max_speed_from_distance_mps(distance_m, a, j, 0.0))
    }
}
