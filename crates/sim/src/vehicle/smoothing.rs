//! Jerk-limited trajectory generation, after the idea of PX4's `VelocitySmoothing` and
//! `PositionSmoothing` (own implementation).
//!
//! [`JerkLimitedAxis`] drives one axis' (acceleration, velocity, position) towards a velocity
//! setpoint along the time-optimal profile with bounded jerk and acceleration: jerk ±j until the
//! acceleration peak, constant acceleration, then jerk ∓j back to zero acceleration exactly when
//! the setpoint velocity is reached. The profile is recomputed from the current state at every
//! call, so a changing setpoint is followed smoothly and nothing is ever reset; within one call
//! the jerk is piecewise constant and integrated exactly.
//!
//! [`PositionSmoothing`] flies a (horizontally) straight line to a target and stops there: the
//! velocity setpoint points from the trajectory's position to the target, its horizontal magnitude
//! is the smaller of the cruise speed and PX4's speed limit for the remaining distance
//! ([`px4_max_speed_from_distance_mps`]); the vertical speed is set independently from the
//! vertical distance by the same PX4 limit with the vertical acceleration (`MPC_ACC_UP_MAX` /
//! `MPC_ACC_DOWN_MAX`) and speed (`MPC_Z_V_AUTO_UP` / `_DN`), as PX4's
//! `PositionSmoothing::_getMaxZSpeed` does (`computeMaxSpeedFromDistance(jerk, accel_z,
//! |target_z − trajectory_z|, 0)`), the two computed independently. Horizontal smoothing is done in the frame of the line
//! (along / across), so a straight goto in any direction respects `MPC_ACC_HOR` and
//! `MPC_JERK_AUTO` as a vector; when a new target arrives the state (which is a vector) is simply
//! re-expressed in the new line's frame — the trajectory is not reset between gotos, exactly the
//! property behind the paper's inter-waypoint spin effect.

use nalgebra::{Vector2, Vector3};

/// One axis of a jerk-limited trajectory.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct JerkLimitedAxis {
    /// Acceleration (m/s²).
    pub a: f64,
    /// Velocity (m/s).
    pub v: f64,
    /// Position (m).
    pub x: f64,
}

/// Constant-jerk integration of (a, v, x) over `t` seconds.
fn integrate(s: &mut JerkLimitedAxis, jerk: f64, t: f64) {
    if t <= 0.0 {
        return;
    }
    s.x += s.v * t + 0.5 * s.a * t * t + jerk * t * t * t / 6.0;
    s.v += s.a * t + 0.5 * jerk * t * t;
    s.a += jerk * t;
}

impl JerkLimitedAxis {
    /// An axis at rest at `x`.
    pub fn at(x: f64) -> Self {
        Self { a: 0.0, v: 0.0, x }
    }

    /// Advances by `dt_s` towards the velocity setpoint `v_sp` with jerk limit `j_max` and
    /// acceleration limit `a_max` (both > 0).
    pub fn update(&mut self, v_sp: f64, a_max: f64, j_max: f64, dt_s: f64) {
        let mut remaining = dt_s;
        // at most a few profile phases can start within one step; bounded loop
        for _ in 0..6 {
            if remaining <= 0.0 {
                break;
            }
            // velocity reached if the acceleration were brought to zero now at max jerk
            let v_zero_acc = self.v + self.a * self.a.abs() / (2.0 * j_max);
            let dv = v_sp - v_zero_acc;
            if dv.abs() < 1e-9 {
                // ramp the acceleration to zero (the end phase)
                let t_end = self.a.abs() / j_max;
                let t = t_end.min(remaining);
                integrate(self, -self.a.signum() * j_max, t);
                if t >= t_end - 1e-15 {
                    self.a = 0.0;
                    self.v = v_sp;
                    // the rest of the step at constant velocity
                    integrate(self, 0.0, remaining - t);
                    return;
                }
                return;
            }
            let dir = dv.signum();
            let a0 = dir * self.a; // acceleration in the direction of travel
            let delta = dir * (v_sp - self.v);
            // peak acceleration without a constant phase: Ap² = j·Δ + a0²/2
            let mut ap = (j_max * delta + 0.5 * a0 * a0).max(0.0).sqrt();
            let mut t2 = 0.0;
            if ap > a_max {
                ap = a_max;
                t2 = ((delta - (2.0 * a_max * a_max - a0 * a0) / (2.0 * j_max)) / a_max).max(0.0);
            }
            if a0 > ap {
                // more acceleration than the profile allows (limit lowered): reduce it first
                let t = ((a0 - ap) / j_max).min(remaining);
                integrate(self, -dir * j_max, t);
                remaining -= t;
                continue;
            }
            let t1 = (ap - a0) / j_max;
            let t3 = ap / j_max;
            if t1 > 1e-12 {
                let t = t1.min(remaining);
                integrate(self, dir * j_max, t);
                remaining -= t;
                if remaining <= 0.0 {
                    return;
                }
            }
            if t2 > 1e-12 {
                let t = t2.min(remaining);
                integrate(self, 0.0, t);
                remaining -= t;
                if remaining <= 0.0 {
                    return;
                }
            }
            let t = t3.min(remaining);
            integrate(self, -dir * j_max, t);
            remaining -= t;
            if t >= t3 - 1e-15 {
                self.a = 0.0;
                self.v = v_sp;
            }
        }
        if remaining > 0.0 {
            integrate(self, 0.0, remaining);
        }
    }
}

/// Highest speed (m/s) from which a jerk-limited profile (jerk `j`, acceleration `a`) starting at
/// zero acceleration stops within `distance_m`, ending at speed `final_speed_mps`.
///
/// Derivation: braking from v with a trapezoidal acceleration profile takes `v/a + a/j` seconds
/// and, the velocity profile being point-symmetric about its midpoint, covers
/// `d = v²/(2a) + v·a/(2j)` (when `v ≥ a²/j`); with a triangular profile (`v < a²/j`) it covers
/// `d = v·√(v/j)`. Solved here for v, with `final_speed` handled by braking to it instead of zero.
pub fn max_speed_to_stop_mps(distance_m: f64, a: f64, j: f64, final_speed_mps: f64) -> f64 {
    let d = distance_m.max(0.0);
    // distance needed to slow from v to final_speed equals braking from (v − final) plus
    // final·T; approximate conservatively by braking the whole difference (PX4 does likewise)
    let v_tri_max = a * a / j;
    let d_tri_max = v_tri_max * (v_tri_max / j).sqrt();
    let dv = if d <= d_tri_max {
        // d = v^(3/2) / √j  →  v = (d √j)^(2/3)
        (d * j.sqrt()).powf(2.0 / 3.0)
    } else {
        // v² + (a²/j) v − 2 a d = 0
        let b = a * a / j;
        0.5 * (-b + (b * b + 8.0 * a * d).sqrt())
    };
    dv + final_speed_mps.max(0.0)
}

/// PX4's speed limit towards a point `distance_m` ahead that is to be passed at `final_speed_mps`
/// (PX4 `math::trajectory::computeMaxSpeedFromDistance`, own implementation of its equation).
///
/// PX4 does not plan the time-optimal stop of [`max_speed_to_stop_mps`]: it assumes a braking
/// phase at constant acceleration `a` that only starts after a delay of `2a/j` (the time to swing
/// the acceleration from +a to −a at jerk `j`), `v_f² = v² − 2a·(d − v·2a/j)`, solved for v:
/// `v = ½(−b + √(b² + 8ad + 4v_f²))` with `b = 4a²/j`. The setpoint it gives is conservative
/// (it starts slowing 11.7 m before the target from 5 m/s with the defaults, where a time-optimal
/// stop needs 6.0 m) and near the target it falls linearly with the distance, `v ≈ (j/2a)·d`, so
/// the jerk-limited trajectory that follows it creeps onto the target (time constant 2a/j = 1.5 s)
/// instead of braking hard at the end. That gentle end is what keeps the vehicle's tracking lag
/// small at the stop.
pub fn px4_max_speed_from_distance_mps(distance_m: f64, a: f64, j: f64, final_speed_mps: f64) -> f64 {
    let vf = final_speed_mps.max(0.0);
    let b = 4.0 * a * a / j;
    let c = -2.0 * a * distance_m.max(0.0) - vf * vf;
    (0.5 * (-b + (b * b - 4.0 * c).sqrt())).max(vf)
}

/// Limits of the position smoothing.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SmoothingLimits {
    /// Horizontal cruise speed (m/s).
    pub xy_speed_mps: f64,
    /// Horizontal acceleration (m/s²).
    pub xy_accel_mps2: f64,
    /// Jerk, all axes (m/s³).
    pub jerk_mps3: f64,
    /// Climb speed (m/s).
    pub up_speed_mps: f64,
    /// Descent speed (m/s).
    pub down_speed_mps: f64,
    /// Upward acceleration (m/s²).
    pub up_accel_mps2: f64,
    /// Downward acceleration (m/s²).
    pub down_accel_mps2: f64,
    /// Final-approach gain (1/s, `MPC_XY_TRAJ_P`): within a few centimetres the trajectory is pulled
    /// onto the target at `gain · distance` so that it settles exactly.
    pub traj_p: f64,
}

/// The trajectory's setpoint at one instant.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TrajectorySetpoint {
    /// Position (NED, m).
    pub p_ned_m: Vector3<f64>,
    /// Velocity (NED, m/s).
    pub v_ned_mps: Vector3<f64>,
    /// Acceleration (NED, m/s²).
    pub a_ned_mps2: Vector3<f64>,
}

/// Jerk-limited straight-line trajectory to a target (PX4 `PositionSmoothing`-like).
#[derive(Clone, Debug)]
pub struct PositionSmoothing {
    /// Along-line and cross-line horizontal axes (positions relative to `origin_ne`).
    along: JerkLimitedAxis,
    cross: JerkLimitedAxis,
    z: JerkLimitedAxis,
    /// Unit vector of the current line (NE) and the origin of the line frame.
    dir_ne: Vector2<f64>,
    origin_ne: Vector2<f64>,
}

/// Within this horizontal distance of the target the final-approach gain takes over (m): well
/// below the controller's tracking error, so it only removes the last residual of the profile.
const SETTLE_RADIUS_M: f64 = 0.05;
/// The final approach starts only once the profile's acceleration is below this (m/s²): dropping
/// it in one 10 ms step is then a jerk below 2 m/s³, inside `MPC_JERK_AUTO`.
const SETTLE_ACCEL_MPS2: f64 = 0.02;

impl PositionSmoothing {
    /// A trajectory at rest at `p_ned_m`.
    pub fn at_rest(p_ned_m: &Vector3<f64>) -> Self {
        Self {
            along: JerkLimitedAxis::at(0.0),
            cross: JerkLimitedAxis::at(0.0),
            z: JerkLimitedAxis::at(p_ned_m.z),
            dir_ne: Vector2::new(1.0, 0.0),
            origin_ne: Vector2::new(p_ned_m.x, p_ned_m.y),
        }
    }

    /// Resets the trajectory to a state (used when taking over from the ground or on mode
    /// changes that PX4 also re-initialises from the vehicle state).
    pub fn reset(&mut self, p_ned_m: &Vector3<f64>, v_ned_mps: &Vector3<f64>) {
        *self = Self::at_rest(p_ned_m);
        self.along.v = v_ned_mps.x;
        self.cross.v = v_ned_mps.y;
        self.z.v = v_ned_mps.z;
    }

    /// The current setpoint.
    pub fn setpoint(&self) -> TrajectorySetpoint {
        let d = self.dir_ne;
        let c = Vector2::new(-d.y, d.x);
        let p = self.origin_ne + d * self.along.x + c * self.cross.x;
        let v = d * self.along.v + c * self.cross.v;
        let a = d * self.along.a + c * self.cross.a;
        TrajectorySetpoint {
            p_ned_m: Vector3::new(p.x, p.y, self.z.x),
            v_ned_mps: Vector3::new(v.x, v.y, self.z.v),
            a_ned_mps2: Vector3::new(a.x, a.y, self.z.a),
        }
    }

    /// Re-expresses the state in the frame of the line towards `target_ne`, without changing it.
    fn align_to(&mut self, target_ne: &Vector2<f64>) {
        let sp = self.setpoint();
        let p = Vector2::new(sp.p_ned_m.x, sp.p_ned_m.y);
        let to = target_ne - p;
        let dist = to.norm();
        if dist < 1e-6 {
            return;
        }
        let d = to / dist;
        if (d - self.dir_ne).norm() < 1e-12 {
            return;
        }
        let c = Vector2::new(-d.y, d.x);
        let v = Vector2::new(sp.v_ned_mps.x, sp.v_ned_mps.y);
        let a = Vector2::new(sp.a_ned_mps2.x, sp.a_ned_mps2.y);
        self.dir_ne = d;
        self.origin_ne = p;
        self.along = JerkLimitedAxis { a: a.dot(&d), v: v.dot(&d), x: 0.0 };
        self.cross = JerkLimitedAxis { a: a.dot(&c), v: v.dot(&c), x: 0.0 };
    }

    /// Advances by `dt_s` towards `target_ned_m` (a `None` vertical target means "follow
    /// `vz_override_mps`", used by land mode) and returns the new setpoint.
    pub fn update(
        &mut self,
        target_ned_m: &Vector3<f64>,
        vz_override_mps: Option<f64>,
        lim: &SmoothingLimits,
        dt_s: f64,
    ) -> TrajectorySetpoint {
        let target_ne = Vector2::new(target_ned_m.x, target_ned_m.y);
        self.align_to(&target_ne);
        let sp = self.setpoint();
        let p_ne = Vector2::new(sp.p_ned_m.x, sp.p_ned_m.y);
        let dist_xy = (target_ne - p_ne).norm();
        let dz = target_ned_m.z - sp.p_ned_m.z;
        // horizontal speed along the line: cruise, limited as PX4 limits it by the distance left
        // (PositionSmoothing::_getMaxXYSpeed: from the trajectory's position, final speed 0)
        let v_xy =
            lim.xy_speed_mps.min(px4_max_speed_from_distance_mps(dist_xy, lim.xy_accel_mps2, lim.jerk_mps3, 0.0));
        // vertical
        let (vz_sp, az_max) = match vz_override_mps {
            Some(vz) => (vz, if vz >= 0.0 { lim.down_accel_mps2 } else { lim.up_accel_mps2 }),
            None => {
                let (speed, acc) = if dz >= 0.0 {
                    (lim.down_speed_mps, lim.down_accel_mps2)
                } else {
                    (lim.up_speed_mps, lim.up_accel_mps2)
                };
                // PX4 PositionSmoothing::_getMaxZSpeed: the delayed-brake limit of the vertical
                // distance left from the trajectory's altitude, arriving at zero speed
                let v = speed.min(px4_max_speed_from_distance_mps(dz.abs(), acc, lim.jerk_mps3, 0.0));
                (v * dz.signum(), acc)
            }
        };
        // horizontal and vertical speeds independently, each from its own distance, as PX4 does
        // (PositionSmoothing::_generateVelocitySetpoint: "to avoid Z clamping from reducing XY speed
        // (and vice versa)"); a 3D goto is therefore straight in the horizontal only
        let v_h = sp.v_ned_mps.xy().norm();
        if dist_xy < SETTLE_RADIUS_M
            && v_h <= 2.0 * lim.traj_p * SETTLE_RADIUS_M
            && sp.a_ned_mps2.xy().norm() < SETTLE_ACCEL_MPS2
        {
            // final approach: a first-order pull onto the target at MPC_XY_TRAJ_P, integrated
            // exactly; accelerations here are below traj_p²·5 cm ≈ 0.01 m/s², so the jerk-limited
            // profile has nothing left to shape (entering drops at most SETTLE_ACCEL_MPS2 of
            // acceleration in one step). Snapped onto the target below 0.1 mm.
            let new_dist = dist_xy * (-lim.traj_p * dt_s).exp();
            if new_dist < 1e-4 {
                self.origin_ne = target_ne;
                self.along = JerkLimitedAxis::at(0.0);
            } else {
                self.origin_ne = target_ne - self.dir_ne * new_dist;
                self.along = JerkLimitedAxis { a: 0.0, v: lim.traj_p * new_dist, x: 0.0 };
            }
            self.cross = JerkLimitedAxis::at(0.0);
        } else {
            // the line frame is re-anchored at the trajectory's position on every update, so the
            // cross-line velocity (left over from a previous line) is simply braked to zero
            self.along.update(v_xy, lim.xy_accel_mps2, lim.jerk_mps3, dt_s);
            self.cross.update(0.0, lim.xy_accel_mps2, lim.jerk_mps3, dt_s);
        }
        self.z.update(vz_sp, az_max, lim.jerk_mps3, dt_s);
        if vz_override_mps.is_none() && dz.abs() < 1e-4 && self.z.v.abs() < 1e-3 && self.z.a.abs() < 1e-3 {
            self.z = JerkLimitedAxis::at(target_ned_m.z);
        }
        self.setpoint()
    }

    /// Horizontal distance of the trajectory from a point (m).
    pub fn distance_xy_m(&self, p_ned_m: &Vector3<f64>) -> f64 {
        let sp = self.setpoint();
        (sp.p_ned_m.x - p_ned_m.x).hypot(sp.p_ned_m.y - p_ned_m.y)
    }
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn axis_reaches_setpoint_within_limits() {
        let mut s = JerkLimitedAxis::at(0.0);
        let dt = 0.01;
        let mut prev_a = 0.0;
        for _ in 0..500 {
            s.update(5.0, 3.0, 4.0, dt);
            assert!(s.a.abs() <= 3.0 + 1e-9);
            // the jerk over one step never exceeds the limit (exact integration)
            assert!((s.a - prev_a).abs() <= 4.0 * dt + 1e-9, "{s:?} {prev_a}");
            prev_a = s.a;
        }
        assert!((s.v - 5.0).abs() < 1e-9 && s.a.abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn stop_distance_formula_is_consistent_with_the_profile() {
        // brake from v (a = 0) to zero and measure the distance; compare with the inverse formula
        for &v0 in &[0.5, 1.0, 2.25, 5.0, 10.0] {
            let mut s = JerkLimitedAxis { a: 0.0, v: v0, x: 0.0 };
            for _ in 0..20_000 {
                s.update(0.0, 3.0, 4.0, 0.001);
            }
            let v = max_speed_to_stop_mps(s.x, 3.0, 4.0, 0.0);
            // exact integration: agreement to float precision
            assert!((v - v0).abs() < 1e-6, "v0 {v0}: distance {} gives {v}", s.x);
        }
    }

    #[test]
    fn px4_speed_limit_solves_the_delayed_brake() {
        // v_f² = v² − 2a·(d − v·2a/j) at the returned speed, and the two limits of the formula:
        // far away ≈ √(2ad) − 2a²/j, close by ≈ (j/2a)·d
        let (a, j) = (3.0, 4.0);
        for &(d, vf) in &[(0.01, 0.0), (0.5, 0.0), (11.666_666_666_666_666, 0.0), (40.0, 0.0), (10.0, 2.0)] {
            let v = px4_max_speed_from_distance_mps(d, a, j, vf);
            let residual = vf * vf - (v * v - 2.0 * a * (d - v * 2.0 * a / j));
            assert!(residual.abs() < 1e-9, "d {d}: v {v}, residual {residual}");
        }
        // 5 m/s (MPC_XY_CRUISE) is allowed from 11.67 m on: 5² + 9·5 = 70 = 2·3·d
        assert!((px4_max_speed_from_distance_mps(70.0 / 6.0, a, j, 0.0) - 5.0).abs() < 1e-12);
        let near = px4_max_speed_from_distance_mps(1e-4, a, j, 0.0);
        assert!((near / 1e-4 - j / (2.0 * a)).abs() < 1e-4, "{near}");
        // never below the final speed, and zero at the target
        assert_eq!(px4_max_speed_from_distance_mps(0.0, a, j, 0.0), 0.0);
        assert_eq!(px4_max_speed_from_distance_mps(0.0, a, j, 1.5), 1.5);
    }

    #[test]
    fn straight_line_stops_at_target() {
        let lim = SmoothingLimits {
            xy_speed_mps: 5.0,
            xy_accel_mps2: 3.0,
            jerk_mps3: 4.0,
            up_speed_mps: 3.0,
            down_speed_mps: 1.5,
            up_accel_mps2: 4.0,
            down_accel_mps2: 3.0,
            traj_p: 0.5,
        };
        let mut p = PositionSmoothing::at_rest(&Vector3::new(0.0, 0.0, -10.0));
        let target = Vector3::new(30.0, 40.0, -10.0);
        let mut vmax: f64 = 0.0;
        let dir = target.xy().normalize();
        // 40 s: 10 s of flight, then PX4's creep onto the target (time constant 2a/j = 1.5 s down
        // to 5 cm, then MPC_XY_TRAJ_P = 0.5/s down to the 0.1 mm snap) takes about 20 s more
        for _ in 0..4000 {
            let sp = p.update(&target, None, &lim, 0.01);
            let vh = sp.v_ned_mps.x.hypot(sp.v_ned_mps.y);
            vmax = vmax.max(vh);
            assert!(sp.a_ned_mps2.x.hypot(sp.a_ned_mps2.y) <= 3.0 + 1e-9);
            // the setpoint itself never passes the target (float round-off only)
            assert!((sp.p_ned_m - target).xy().dot(&dir) <= 1e-9, "{sp:?}");
        }
        let sp = p.setpoint();
        assert!((sp.p_ned_m - target).norm() < 1e-9, "{:?} {:?}", sp, p);
        assert!((vmax - 5.0).abs() < 1e-6, "{vmax}");
    }
}
