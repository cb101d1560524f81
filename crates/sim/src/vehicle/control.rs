//! The control cascade of a PX4 multicopter, own implementation after the structure of PX4's
//! `PositionControl`, `AttitudeControl` and `RateControl`:
//!
//! position (P, `MPC_XY_P`/`MPC_Z_P`) → velocity (PID, `MPC_*_VEL_*_ACC`, acceleration out) →
//! thrust vector (hover-thrust scaling, tilt and thrust limits) → attitude setpoint (thrust
//! direction + yaw) → attitude (quaternion P with reduced yaw priority, `MC_*_P`,
//! `MC_YAW_WEIGHT`) → body rates (PID on normalised torque, `MC_*RATE_*`) → mixer.
//!
//! Position and attitude loops act on the *estimated* state (as PX4 acts on EKF2); the rate loop
//! acts on the gyro (taken as the true rate).

use nalgebra::{UnitQuaternion, Vector3};

use super::GRAVITY_MPS2;
use super::params::Px4Params;

/// Setpoint for the position/velocity controller. `None` components are not controlled in
/// position (velocity only), as PX4's NaN setpoints.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PositionSetpoint {
    /// Position setpoint per axis (NED, m); `None` = velocity control on that axis.
    pub p_ned_m: [Option<f64>; 3],
    /// Velocity feed-forward / setpoint (NED, m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Acceleration feed-forward (NED, m/s²).
    pub a_ned_mps2: Vector3<f64>,
    /// Yaw setpoint (rad).
    pub yaw_rad: f64,
    /// Yaw-rate feed-forward (rad/s).
    pub yaw_rate_radps: f64,
}

/// Output of the position controller.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AttitudeSetpoint {
    /// Desired attitude body → NED.
    pub ned_from_body: UnitQuaternion<f64>,
    /// Collective thrust as a fraction of the maximum (0…1).
    pub thrust_frac: f64,
    /// Yaw-rate feed-forward (rad/s).
    pub yaw_rate_radps: f64,
}

/// Position + velocity controller (PX4 `PositionControl`-like).
#[derive(Clone, Debug)]
pub struct PositionController {
    vel_int: Vector3<f64>,
    vel_dot_filt: Vector3<f64>,
    prev_vel: Option<Vector3<f64>>,
    hover_thrust: f64,
    last_thrust_frac: f64,
}

impl PositionController {
    /// A controller for a vehicle whose hover thrust is `hover_thrust` (fraction).
    pub fn new(hover_thrust: f64) -> Self {
        Self {
            vel_int: Vector3::zeros(),
            vel_dot_filt: Vector3::zeros(),
            prev_vel: None,
            hover_thrust,
            last_thrust_frac: 0.0,
        }
    }

    /// Clears the integrators (on the ground, before takeoff).
    pub fn reset(&mut self) {
        self.vel_int = Vector3::zeros();
        self.vel_dot_filt = Vector3::zeros();
        self.prev_vel = None;
    }

    /// Collective thrust of the last update (fraction).
    pub fn last_thrust_frac(&self) -> f64 {
        self.last_thrust_frac
    }

    /// One update with the estimated position and velocity. `freeze_integrators` holds the
    /// integrators (vehicle on the ground).
    pub fn update(
        &mut self,
        prm: &Px4Params,
        sp: &PositionSetpoint,
        p_ned_m: &Vector3<f64>,
        v_ned_mps: &Vector3<f64>,
        dt_s: f64,
        freeze_integrators: bool,
    ) -> AttitudeSetpoint {
        // position P → velocity setpoint
        let gains = [prm.mpc_xy_p, prm.mpc_xy_p, prm.mpc_z_p];
        let mut vel_sp = sp.v_ned_mps;
        for i in 0..3 {
            if let Some(p) = sp.p_ned_m[i] {
                vel_sp[i] += gains[i] * (p - p_ned_m[i]);
            }
        }
        let vh = vel_sp.x.hypot(vel_sp.y);
        if vh > prm.mpc_xy_vel_max {
            vel_sp.x *= prm.mpc_xy_vel_max / vh;
            vel_sp.y *= prm.mpc_xy_vel_max / vh;
        }
        vel_sp.z = vel_sp.z.clamp(-prm.mpc_z_vel_max_up, prm.mpc_z_vel_max_dn);

        // velocity derivative, low-passed (MPC_VELD_LP)
        if let Some(prev) = self.prev_vel {
            let raw = (v_ned_mps - prev) / dt_s;
            let alpha = 1.0 - (-dt_s * std::f64::consts::TAU * prm.mpc_veld_lp).exp();
            self.vel_dot_filt += (raw - self.vel_dot_filt) * alpha;
        }
        self.prev_vel = Some(*v_ned_mps);

        let p = Vector3::new(prm.mpc_xy_vel_p_acc, prm.mpc_xy_vel_p_acc, prm.mpc_z_vel_p_acc);
        let ig = Vector3::new(prm.mpc_xy_vel_i_acc, prm.mpc_xy_vel_i_acc, prm.mpc_z_vel_i_acc);
        let d = Vector3::new(prm.mpc_xy_vel_d_acc, prm.mpc_xy_vel_d_acc, prm.mpc_z_vel_d_acc);
        let err = vel_sp - v_ned_mps;
        let acc_sp = sp.a_ned_mps2 + p.component_mul(&err) + self.vel_int - d.component_mul(&self.vel_dot_filt);

        // acceleration → thrust vector (hover-thrust scaling, as PX4)
        let hover = self.hover_thrust;
        let body_z_raw = Vector3::new(-acc_sp.x, -acc_sp.y, GRAVITY_MPS2);
        let body_z = limit_tilt(&body_z_raw.normalize(), prm.mpc_tiltmax_air.to_radians());
        let mut coll = acc_sp.z * (hover / GRAVITY_MPS2) - hover; // negative = upwards thrust
        coll /= body_z.z.max(1e-3);
        coll = coll.min(-prm.mpc_thr_min);
        let thrust_up = -coll;
        let thrust_frac = thrust_up.clamp(prm.mpc_thr_min, prm.mpc_thr_max);
        let saturated_up = thrust_up >= prm.mpc_thr_max;
        let saturated_down = thrust_up <= prm.mpc_thr_min;

        // integrators with anti-windup: z stops when thrust saturates in the error's direction;
        // xy is limited to what the maximum tilt can deliver
        if !freeze_integrators {
            let mut di = ig.component_mul(&err) * dt_s;
            if (saturated_up && err.z < 0.0) || (saturated_down && err.z > 0.0) {
                di.z = 0.0;
            }
            self.vel_int += di;
            let xy_lim = GRAVITY_MPS2 * prm.mpc_tiltmax_air.to_radians().tan();
            let n = self.vel_int.x.hypot(self.vel_int.y);
            if n > xy_lim {
                self.vel_int.x *= xy_lim / n;
                self.vel_int.y *= xy_lim / n;
            }
            self.vel_int.z = self.vel_int.z.clamp(-GRAVITY_MPS2, GRAVITY_MPS2);
        }
        self.last_thrust_frac = thrust_frac;
        AttitudeSetpoint {
            ned_from_body: attitude_from_body_z(&body_z, sp.yaw_rad),
            thrust_frac,
            yaw_rate_radps: sp.yaw_rate_radps,
        }
    }
}

/// Limits the angle between `body_z` (unit, NED, pointing down through the body) and the
/// vertical to `max_tilt_rad`, keeping its azimuth.
fn limit_tilt(body_z: &Vector3<f64>, max_tilt_rad: f64) -> Vector3<f64> {
    let cos_tilt = body_z.z.clamp(-1.0, 1.0);
    if cos_tilt.acos() <= max_tilt_rad {
        return *body_z;
    }
    let h = Vector3::new(body_z.x, body_z.y, 0.0);
    let hn = h.norm();
    if hn < 1e-12 {
        return Vector3::z();
    }
    let (s, c) = max_tilt_rad.sin_cos();
    Vector3::new(h.x / hn * s, h.y / hn * s, c)
}

/// Attitude whose body z axis is `body_z` (NED) and whose heading is `yaw_rad` (PX4
/// `bodyzToAttitude`).
pub fn attitude_from_body_z(body_z: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let z = body_z.normalize();
    let x_c = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
    let mut y = z.cross(&x_c);
    if y.norm() < 1e-9 {
        y = Vector3::y();
    }
    let y = y.normalize();
    let x = y.cross(&z);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m))
}

/// Quaternion attitude controller with reduced yaw priority (PX4 `AttitudeControl`-like).
#[derive(Clone, Debug, Default)]
pub struct AttitudeController;

impl AttitudeController {
    /// Body-rate setpoint (rad/s) to turn the estimated attitude `q` into `sp`.
    pub fn update(&self, prm: &Px4Params, q: &UnitQuaternion<f64>, sp: &AttitudeSetpoint) -> Vector3<f64> {
        let qd = sp.ned_from_body;
        let e_z = q * Vector3::z();
        let e_z_d = qd * Vector3::z();
        // the tilt correction first, with full yaw only as far as MC_YAW_WEIGHT allows
        let qd_red = match UnitQuaternion::rotation_between(&e_z, &e_z_d) {
            Some(r) => r * q,
            None => qd, // opposite vectors: no unique shortest rotation
        };
        let mut q_mix = qd_red.inverse() * qd;
        if q_mix.w < 0.0 {
            q_mix = UnitQuaternion::new_unchecked(-q_mix.into_inner());
        }
        let w = q_mix.w.clamp(-1.0, 1.0);
        let zc = q_mix.k.clamp(-1.0, 1.0);
        let yw = prm.mc_yaw_weight;
        let mix = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            (yw * w.acos()).cos(),
            0.0,
            0.0,
            (yw * zc.asin()).sin(),
        ));
        let qd_final = qd_red * mix;
        let mut qe = q.inverse() * qd_final;
        if qe.w < 0.0 {
            qe = UnitQuaternion::new_unchecked(-qe.into_inner());
        }
        let eq = 2.0 * qe.imag();
        // PX4 (`AttitudeControl::setProportionalGain`) divides the yaw gain by the yaw weight, which
        // cancels the weight's rescaling of the yaw error: for small errors the yaw loop has gain
        // MC_YAW_P, the weight only shapes how large tilt and yaw errors combine
        let yaw_p = if yw > 1e-4 { prm.mc_yaw_p / yw } else { prm.mc_yaw_p };
        let mut rate = Vector3::new(prm.mc_roll_p * eq.x, prm.mc_pitch_p * eq.y, yaw_p * eq.z);
        // yaw-rate feed-forward, expressed in body axes
        let ff_body = q.inverse() * Vector3::new(0.0, 0.0, sp.yaw_rate_radps);
        rate += ff_body;
        let lim =
            [prm.mc_rollrate_max.to_radians(), prm.mc_pitchrate_max.to_radians(), prm.mc_yawrate_max.to_radians()];
        for i in 0..3 {
            rate[i] = rate[i].clamp(-lim[i], lim[i]);
        }
        rate
    }
}

/// Body-rate PID on normalised torque (PX4 `RateControl`-like): D on the measured angular
/// acceleration, low-passed at 30 Hz (PX4 `IMU_DGYRO_CUTOFF`), integrator limit 0.3
/// (`MC_RR_INT_LIM`); the yaw torque leaves through PX4's first-order low-pass at
/// `MC_YAW_TQ_CUTOFF` (PX4 `MulticopterRateControl`: "apply low-pass filtering on yaw axis to
/// reduce high frequency torque caused by rotor acceleration", an `AlphaFilter` after the PID, so
/// the integrator sees the unfiltered loop).
#[derive(Clone, Debug, Default)]
pub struct RateController {
    int: Vector3<f64>,
    prev_rate: Option<Vector3<f64>>,
    rate_dot_filt: Vector3<f64>,
    yaw_torque_filt: f64,
}

const RATE_INT_LIM: f64 = 0.3;
const DGYRO_CUTOFF_HZ: f64 = 30.0;

impl RateController {
    /// Clears the integrators.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Normalised torque (−1…1 per axis) for a rate setpoint and the measured rate.
    pub fn update(
        &mut self,
        prm: &Px4Params,
        rate_sp: &Vector3<f64>,
        rate: &Vector3<f64>,
        dt_s: f64,
        freeze_integrators: bool,
    ) -> Vector3<f64> {
        if let Some(prev) = self.prev_rate {
            let raw = (rate - prev) / dt_s;
            let alpha = 1.0 - (-dt_s * std::f64::consts::TAU * DGYRO_CUTOFF_HZ).exp();
            self.rate_dot_filt += (raw - self.rate_dot_filt) * alpha;
        }
        self.prev_rate = Some(*rate);
        let p = Vector3::new(prm.mc_rollrate_p, prm.mc_pitchrate_p, prm.mc_yawrate_p);
        let i = Vector3::new(prm.mc_rollrate_i, prm.mc_pitchrate_i, prm.mc_yawrate_i);
        let d = Vector3::new(prm.mc_rollrate_d, prm.mc_pitchrate_d, 0.0);
        let err = rate_sp - rate;
        let torque = p.component_mul(&err) + self.int - d.component_mul(&self.rate_dot_filt);
        if !freeze_integrators {
            self.int += i.component_mul(&err) * dt_s;
            for k in 0..3 {
                self.int[k] = self.int[k].clamp(-RATE_INT_LIM, RATE_INT_LIM);
            }
        }
        let mut out = torque.map(|t| t.clamp(-1.0, 1.0));
        if prm.mc_yaw_tq_cutoff > 0.0 {
            // PX4 `AlphaFilter::setCutoffFreq` + `update(sample, dt)`: α = dt / (dt + 1/(2π f_c)),
            // state starting at 0 like PX4's
            let tau_s = 1.0 / (std::f64::consts::TAU * prm.mc_yaw_tq_cutoff);
            let alpha = dt_s / (dt_s + tau_s);
            self.yaw_torque_filt += alpha * (out.z - self.yaw_torque_filt);
            out.z = self.yaw_torque_filt;
        } else {
            self.yaw_torque_filt = out.z;
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn attitude_from_body_z_level_gives_yaw() {
        let q = attitude_from_body_z(&Vector3::z(), 0.7);
        let e = touchdown_core::euler::EulerZyx::from_matrix(q.to_rotation_matrix().matrix());
        assert!((e.yaw_rad - 0.7).abs() < 1e-12 && e.roll_rad.abs() < 1e-12 && e.pitch_rad.abs() < 1e-12);
    }

    #[test]
    fn tilt_is_limited() {
        let z = limit_tilt(&Vector3::new(1.0, 0.0, 0.2).normalize(), 45f64.to_radians());
        assert!((z.z.acos() - 45f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn hover_needs_hover_thrust() {
        let prm = Px4Params::default();
        let mut pc = PositionController::new(0.52);
        let sp = PositionSetpoint {
            p_ned_m: [Some(0.0), Some(0.0), Some(-10.0)],
            v_ned_mps: Vector3::zeros(),
            a_ned_mps2: Vector3::zeros(),
            yaw_rad: 0.0,
            yaw_rate_radps: 0.0,
        };
        let out = pc.update(&prm, &sp, &Vector3::new(0.0, 0.0, -10.0), &Vector3::zeros(), 0.01, false);
        assert!((out.thrust_frac - 0.52).abs() < 1e-12);
    }
}
