//! Rigid-body quadrotor: four motors with first-order lag, control allocation with saturation,
//! translational and rotational drag, wind, and ground contact.
//!
//! State: position and velocity of the body origin in NED, attitude `ned_from_body` (unit
//! quaternion), angular rate in body FRD, and the thrust of each motor. Integration is
//! semi-implicit (symplectic) Euler at a fixed step (velocity first, then position with the new
//! velocity; angular rate first, then attitude by the exact exponential of the new rate), and the
//! motor lag is integrated exactly for a constant command over the step. At 500 Hz the step is
//! ten times shorter than the fastest mode (the motor lag, 12.5 ms), so the scheme is accurate
//! and stable; it is also cheap, which is what the campaigns need.
//!
//! Motor layout (PX4 quad-x numbering, body FRD): 1 front-right, 2 rear-left, 3 front-left,
//! 4 rear-right; 1 and 2 spin counter-clockwise seen from above (their reaction torque yaws the
//! body clockwise, i.e. positive FRD yaw), 3 and 4 clockwise.

use nalgebra::{Matrix4, UnitQuaternion, Vector3, Vector4};

use super::GRAVITY_MPS2;
use super::params::Airframe;

/// Kinematic state of the rigid body.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBodyState {
    /// Position of the body origin in NED (m).
    pub p_ned_m: Vector3<f64>,
    /// Velocity in NED (m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Attitude: rotation body (FRD) → NED.
    pub ned_from_body: UnitQuaternion<f64>,
    /// Angular rate in body FRD (rad/s).
    pub w_body_radps: Vector3<f64>,
}

/// Wrench demanded from the motors: collective thrust along −z body and body moments.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WrenchCommand {
    /// Collective thrust (N, ≥ 0, along −z body).
    pub thrust_n: f64,
    /// Moments about body x, y, z (N·m).
    pub moment_body_nm: Vector3<f64>,
}

/// Motor geometry and the allocation (mixer) from wrench to motor thrusts.
#[derive(Clone, Debug)]
pub struct Mixer {
    /// Motor positions (x, y) in body FRD (m).
    positions_m: [[f64; 2]; 4],
    /// +1 for rotors whose reaction torque is positive FRD yaw.
    yaw_dir: [f64; 4],
    yaw_coeff_m: f64,
    /// Inverse of the effectiveness matrix [thrust; L; M; N] = B · T.
    b_inv: Matrix4<f64>,
    max_thrust_n: f64,
}

impl Mixer {
    /// The quad-x mixer of an airframe.
    pub fn new(a: &Airframe) -> Self {
        let (x, y) = (a.arm_x_m, a.arm_y_m);
        let positions_m = [[x, y], [-x, -y], [x, -y], [-x, y]];
        let yaw_dir = [1.0, 1.0, -1.0, -1.0];
        let mut b = Matrix4::zeros();
        for i in 0..4 {
            b[(0, i)] = 1.0;
            // moment of a force (0, 0, −T) at (x_i, y_i, 0): (−y_i T, x_i T, 0)
            b[(1, i)] = -positions_m[i][1];
            b[(2, i)] = positions_m[i][0];
            b[(3, i)] = yaw_dir[i] * a.yaw_torque_coeff_m;
        }
        // B is invertible for any x, y, k > 0 (checked by `VehicleConfig::validate`'s ranges)
        let b_inv = b.try_inverse().unwrap_or_else(Matrix4::zeros);
        Self { positions_m, yaw_dir, yaw_coeff_m: a.yaw_torque_coeff_m, b_inv, max_thrust_n: a.max_thrust_per_motor_n }
    }

    /// Moment (N·m) that a normalised roll or pitch torque of 1 stands for.
    ///
    /// PX4's control allocation normalises the pseudo-inverse of the effectiveness matrix so that
    /// roll and pitch share one scale, the one of the weaker axis, chosen so that a unit command on
    /// that axis moves each motor by `1/√(n/2)` of its range (n = 4 rotors: ±0.707). For the
    /// quad-x this gives the same moment on both axes: `4 · 0.707 · min(x, y) · T_max`. The rate
    /// gains (`MC_ROLLRATE_P` …) act on that normalised torque, so this scale is what makes PX4's
    /// default gains mean the same here as on the real airframe.
    pub fn unit_roll_pitch_moment_nm(&self) -> f64 {
        let arm = self.positions_m[0][0].abs().min(self.positions_m[0][1].abs());
        4.0 * std::f64::consts::FRAC_1_SQRT_2 * arm * self.max_thrust_n
    }
    /// Moment (N·m) that a normalised yaw torque of 1 stands for: PX4 scales the yaw column by its
    /// largest entry, so a unit command moves every motor by its full range: `4 · k · T_max`.
    pub fn unit_yaw_moment_nm(&self) -> f64 {
        4.0 * self.yaw_coeff_m * self.max_thrust_n
    }

    /// Motor thrusts (N) realising `cmd` as well as the motors allow: roll and pitch have priority
    /// over collective thrust, and both over yaw (PX4's mixer desaturation in spirit): if roll and
    /// pitch alone exceed the range they are scaled down; the collective is shifted to fit; yaw
    /// gets whatever room remains.
    pub fn allocate(&self, cmd: &WrenchCommand) -> [f64; 4] {
        let tmax = self.max_thrust_n;
        let rp = self.b_inv * Vector4::new(0.0, cmd.moment_body_nm.x, cmd.moment_body_nm.y, 0.0);
        let yaw = self.b_inv * Vector4::new(0.0, 0.0, 0.0, cmd.moment_body_nm.z);
        let coll = cmd.thrust_n.max(0.0) / 4.0;
        let (rp_min, rp_max) = min_max(&rp);
        let mut rp_scale = 1.0;
        if rp_max - rp_min > tmax {
            rp_scale = tmax / (rp_max - rp_min);
        }
        let (lo, hi) = (rp_min * rp_scale, rp_max * rp_scale);
        // shift the collective so that coll + [lo, hi] ⊂ [0, tmax]
        let coll = coll.clamp(-lo, tmax - hi);
        let base: Vector4<f64> = rp * rp_scale + Vector4::repeat(coll);
        // largest s in [0, 1] such that base + s·yaw stays in range
        let mut s: f64 = 1.0;
        for i in 0..4 {
            if yaw[i] > 1e-12 {
                s = s.min(((tmax - base[i]) / yaw[i]).max(0.0));
            } else if yaw[i] < -1e-12 {
                s = s.min((base[i] / -yaw[i]).max(0.0));
            }
        }
        let out = base + yaw * s;
        [out[0].clamp(0.0, tmax), out[1].clamp(0.0, tmax), out[2].clamp(0.0, tmax), out[3].clamp(0.0, tmax)]
    }

    /// Collective thrust (N) and body moments (N·m) of given motor thrusts.
    pub fn wrench(&self, thrust_n: &[f64; 4]) -> WrenchCommand {
        let mut m = Vector3::zeros();
        let mut t = 0.0;
        for ((&f, pos), dir) in thrust_n.iter().zip(&self.positions_m).zip(&self.yaw_dir) {
            t += f;
            m.x += -pos[1] * f;
            m.y += pos[0] * f;
            m.z += dir * self.yaw_coeff_m * f;
        }
        WrenchCommand { thrust_n: t, moment_body_nm: m }
    }
}

fn min_max(v: &Vector4<f64>) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// The quadrotor: rigid body, motors and contact.
#[derive(Clone, Debug)]
pub struct Quadrotor {
    airframe: Airframe,
    mixer: Mixer,
    state: RigidBodyState,
    motor_thrust_n: [f64; 4],
    on_ground: bool,
    /// Ground height in NED: the body origin rests at `ground_d_m` (= −gear height).
    ground_d_m: f64,
    /// Specific force (non-gravitational acceleration) in NED of the last step (m/s²).
    last_accel_ned_mps2: Vector3<f64>,
}

impl Quadrotor {
    /// A vehicle resting on the ground at North/East `ne_m` with heading `yaw_rad`.
    pub fn on_ground(airframe: Airframe, ne_m: [f64; 2], yaw_rad: f64) -> Self {
        let mixer = Mixer::new(&airframe);
        let ground_d_m = -airframe.gear_height_m;
        let state = RigidBodyState {
            p_ned_m: Vector3::new(ne_m[0], ne_m[1], ground_d_m),
            v_ned_mps: Vector3::zeros(),
            ned_from_body: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad),
            w_body_radps: Vector3::zeros(),
        };
        Self {
            airframe,
            mixer,
            state,
            motor_thrust_n: [0.0; 4],
            on_ground: true,
            ground_d_m,
            last_accel_ned_mps2: Vector3::zeros(),
        }
    }

    /// The rigid-body state.
    pub fn state(&self) -> &RigidBodyState {
        &self.state
    }
    /// Thrust of each motor (N).
    pub fn motor_thrust_n(&self) -> [f64; 4] {
        self.motor_thrust_n
    }
    /// Whether the landing gear is in contact with the ground.
    pub fn on_ground_contact(&self) -> bool {
        self.on_ground
    }
    /// D of the body origin when resting on the ground (m).
    pub fn ground_d_m(&self) -> f64 {
        self.ground_d_m
    }
    /// The mixer.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }
    /// The airframe.
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }
    /// Acceleration of the last step in NED (m/s²), gravity included.
    pub fn accel_ned_mps2(&self) -> Vector3<f64> {
        self.last_accel_ned_mps2
    }

    /// Advances by `dt_s` with motor thrust commands `cmd_n` (N, clamped to the motor range) in a
    /// wind of `wind_ned_mps`.
    pub fn step(&mut self, dt_s: f64, cmd_n: &[f64; 4], wind_ned_mps: &Vector3<f64>) {
        let a = &self.airframe;
        let tmax = a.max_thrust_per_motor_n;
        let up = 1.0 - (-dt_s / a.motor_tau_up_s).exp();
        let down = 1.0 - (-dt_s / a.motor_tau_down_s).exp();
        for (t, &c) in self.motor_thrust_n.iter_mut().zip(cmd_n.iter()) {
            let c = if c.is_finite() { c.clamp(0.0, tmax) } else { 0.0 };
            let k = if c > *t { up } else { down };
            *t += (c - *t) * k;
        }
        let w = self.mixer.wrench(&self.motor_thrust_n);
        let s = &mut self.state;
        let r = s.ned_from_body;
        let v_air = s.v_ned_mps - wind_ned_mps;
        let drag = -v_air * (a.drag_linear_n_per_mps + a.drag_quadratic_n_per_mps2 * v_air.norm());
        let thrust_ned = r * Vector3::new(0.0, 0.0, -w.thrust_n);
        let f_ned = thrust_ned + drag;
        let mut accel = f_ned / a.mass_kg + Vector3::new(0.0, 0.0, GRAVITY_MPS2);

        // rotational dynamics: J ω' = M − ω × Jω − k_w ω
        let j = Vector3::new(a.inertia_kgm2[0], a.inertia_kgm2[1], a.inertia_kgm2[2]);
        let jw = j.component_mul(&s.w_body_radps);
        let m = w.moment_body_nm - s.w_body_radps.cross(&jw) - s.w_body_radps * a.drag_rotational_nm_per_radps;
        let mut w_dot = m.component_div(&j);

        // ground contact: the gear holds the body level at the ground height while the net force
        // presses it down; friction stops horizontal and yaw motion
        let touching = s.p_ned_m.z >= self.ground_d_m - 1e-9;
        if touching && accel.z >= 0.0 {
            self.on_ground = true;
            let normal_n = accel.z * a.mass_kg;
            accel.z = 0.0;
            let vh = Vector3::new(s.v_ned_mps.x, s.v_ned_mps.y, 0.0);
            let speed = vh.norm();
            let fric_dv = a.ground_friction * normal_n / a.mass_kg * dt_s;
            let ah = Vector3::new(accel.x, accel.y, 0.0);
            if speed <= fric_dv + ah.norm() * dt_s {
                // static friction holds (within what it can hold)
                let hold = (a.ground_friction * normal_n / a.mass_kg).max(0.0);
                let excess = (ah.norm() - hold).max(0.0);
                let scale = if ah.norm() > 1e-12 { excess / ah.norm() } else { 0.0 };
                s.v_ned_mps.x = 0.0;
                s.v_ned_mps.y = 0.0;
                accel.x = ah.x * scale;
                accel.y = ah.y * scale;
            } else {
                let dir = vh / speed;
                accel.x -= dir.x * a.ground_friction * normal_n / a.mass_kg;
                accel.y -= dir.y * a.ground_friction * normal_n / a.mass_kg;
            }
            s.v_ned_mps.z = 0.0;
            s.p_ned_m.z = self.ground_d_m;
            // level on the gear, keep the heading; yaw rate damped by friction
            let yaw = yaw_of(&s.ned_from_body);
            s.ned_from_body = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
            s.w_body_radps.x = 0.0;
            s.w_body_radps.y = 0.0;
            w_dot.x = 0.0;
            w_dot.y = 0.0;
            let yaw_fric = (a.ground_friction * normal_n * a.arm_x_m.hypot(a.arm_y_m)) / j.z * dt_s;
            if s.w_body_radps.z.abs() <= yaw_fric + w_dot.z.abs() * dt_s {
                s.w_body_radps.z = 0.0;
                w_dot.z = 0.0;
            }
        } else {
            self.on_ground = false;
        }

        s.v_ned_mps += accel * dt_s;
        s.p_ned_m += s.v_ned_mps * dt_s;
        if s.p_ned_m.z > self.ground_d_m {
            // touchdown within this step: no penetration, the impact removes the vertical speed
            s.p_ned_m.z = self.ground_d_m;
            s.v_ned_mps.z = s.v_ned_mps.z.min(0.0);
            self.on_ground = true;
        }
        s.w_body_radps += w_dot * dt_s;
        let dq = UnitQuaternion::from_scaled_axis(s.w_body_radps * dt_s);
        s.ned_from_body = UnitQuaternion::new_normalize(*(s.ned_from_body * dq).quaternion());
        self.last_accel_ned_mps2 = accel;
    }
}

/// Heading (ZYX yaw) of a body→NED rotation (rad).
pub fn yaw_of(ned_from_body: &UnitQuaternion<f64>) -> f64 {
    let m = ned_from_body.to_rotation_matrix();
    m[(1, 0)].atan2(m[(0, 0)])
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn allocation_reproduces_feasible_wrench() {
        let a = Airframe::default();
        let mixer = Mixer::new(&a);
        let cmd = WrenchCommand { thrust_n: 15.0, moment_body_nm: Vector3::new(0.3, -0.2, 0.05) };
        let t = mixer.allocate(&cmd);
        let w = mixer.wrench(&t);
        assert!((w.thrust_n - 15.0).abs() < 1e-9);
        assert!((w.moment_body_nm - cmd.moment_body_nm).norm() < 1e-9, "{:?}", w);
    }

    #[test]
    fn saturation_keeps_roll_over_yaw() {
        let a = Airframe::default();
        let mixer = Mixer::new(&a);
        // a large roll moment and a large yaw moment at high thrust: roll survives, yaw is cut
        let cmd = WrenchCommand { thrust_n: 24.0, moment_body_nm: Vector3::new(1.5, 0.0, 0.8) };
        let t = mixer.allocate(&cmd);
        assert!(t.iter().all(|&x| (0.0..=a.max_thrust_per_motor_n).contains(&x)));
        let w = mixer.wrench(&t);
        assert!((w.moment_body_nm.x - 1.5).abs() < 1e-9, "{:?}", w);
        assert!(w.moment_body_nm.z < 0.8);
    }

    #[test]
    fn free_fall_and_resting() {
        let a = Airframe::default();
        let mut q = Quadrotor::on_ground(a, [0.0, 0.0], 0.0);
        for _ in 0..500 {
            q.step(0.002, &[0.0; 4], &Vector3::zeros());
        }
        // resting: no penetration, no motion
        assert_eq!(q.state().p_ned_m.z, q.ground_d_m());
        assert_eq!(q.state().v_ned_mps, Vector3::zeros());
        // full thrust lifts off
        let tmax = q.airframe().max_thrust_per_motor_n;
        for _ in 0..500 {
            q.step(0.002, &[tmax; 4], &Vector3::zeros());
        }
        assert!(q.state().p_ned_m.z < q.ground_d_m() - 1.0);
        assert!(!q.on_ground_contact());
    }
}
