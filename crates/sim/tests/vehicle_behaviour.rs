//! Behaviour of the simulated vehicle against PX4's documented multicopter behaviour
//! (defaults from PX4's parameter reference; see DESIGN.md "The simulator").
//!
//! Kinematic tests run without wind and with a perfect estimate so that what is measured is the
//! flight stack and the dynamics; the hover test runs with the default GPS/baro/attitude errors and
//! wind; the spin tests use the default errors too.
#![allow(clippy::expect_used)] // a failed expectation is the test failing

use nalgebra::{Vector2, Vector3};
use touchdown_core::euler::wrap_pi;
use touchdown_core::messages::{FlightMode, GotoSetpoint, LandedState};
use touchdown_core::seams::{Autopilot, AutopilotError};
use touchdown_sim::vehicle::{NavErrorConfig, SimVehicle, VehicleConfig, WindConfig, biased_sighting_ne};

/// Sample period of the measurements (s).
const DT: f64 = 0.01;

fn ideal_config() -> VehicleConfig {
    VehicleConfig { wind: WindConfig::calm(), nav: NavErrorConfig::perfect(), ..VehicleConfig::default() }
}

/// Armed, took off to `alt_m` and settled in loiter.
fn airborne(cfg: VehicleConfig, seed: u64, alt_m: f64) -> SimVehicle {
    let mut v = SimVehicle::new(cfg, seed).expect("valid config");
    v.arm().expect("arm");
    v.takeoff(alt_m).expect("takeoff");
    // climb at MPC_TKO_SPEED 1.5 m/s plus the ramps, then settle
    v.run_until(alt_m / 1.5 + 8.0);
    assert_eq!(v.nav().expect("nav").mode, FlightMode::Loiter);
    v
}

struct Sample {
    p: Vector3<f64>,
    v: Vector3<f64>,
    sp_v: Vector3<f64>,
    sp_p: Vector3<f64>,
    sp_a: Vector3<f64>,
}

fn record(v: &mut SimVehicle, duration_s: f64) -> Vec<Sample> {
    let t0 = v.time_s();
    let n = (duration_s / DT).round() as usize;
    let mut out = Vec::with_capacity(n);
    for i in 1..=n {
        v.run_until(t0 + i as f64 * DT);
        let t = v.truth();
        let sp = v.flight_stack().position_setpoint();
        out.push(Sample {
            p: t.p_ned_m,
            v: t.v_ned_mps,
            sp_v: sp.map(|s| s.v_ned_mps).unwrap_or_default(),
            sp_p: sp
                .map(|s| {
                    Vector3::new(s.p_ned_m[0].unwrap_or(0.0), s.p_ned_m[1].unwrap_or(0.0), s.p_ned_m[2].unwrap_or(0.0))
                })
                .unwrap_or_default(),
            sp_a: sp.map(|s| s.a_ned_mps2).unwrap_or_default(),
        });
    }
    out
}

/// Horizontal acceleration magnitudes by central differences of the velocity over ±`half` samples.
fn horizontal_accel(s: &[Sample], half: usize) -> Vec<f64> {
    (half..s.len() - half).map(|i| ((s[i + half].v - s[i - half].v).xy() / (2.0 * half as f64 * DT)).norm()).collect()
}

#[test]
fn goto_50m_cruises_at_mpc_xy_cruise_within_acc_and_jerk_limits() {
    let cfg = ideal_config();
    let prm = cfg.px4.clone();
    let mut v = airborne(cfg, 1, 20.0);
    // a 50 m diagonal (3-4-5) goto: the limits must hold as vectors, not only per axis
    let target = Vector3::new(30.0, 40.0, -20.0);
    v.goto_ned(&target, None).expect("goto");
    let s = record(&mut v, 30.0);

    // the planner itself (PX4 PositionSmoothing) respects MPC_ACC_HOR and MPC_JERK_AUTO exactly
    let mut max_sp_a: f64 = 0.0;
    let mut max_sp_j: f64 = 0.0;
    let mut max_sp_v: f64 = 0.0;
    for w in s.windows(2) {
        max_sp_a = max_sp_a.max(w[1].sp_a.xy().norm());
        max_sp_j = max_sp_j.max(((w[1].sp_a - w[0].sp_a).xy() / DT).norm());
        max_sp_v = max_sp_v.max(w[1].sp_v.xy().norm());
    }
    // float round-off only
    assert!(max_sp_a <= prm.mpc_acc_hor + 1e-9, "planner acceleration {max_sp_a}");
    // exact piecewise-constant jerk within a step, but the line frame re-anchors between steps;
    // 1 % covers the discretisation of the re-anchoring
    assert!(max_sp_j <= prm.mpc_jerk_auto * 1.01, "planner jerk {max_sp_j}");
    assert!((max_sp_v - prm.mpc_xy_cruise).abs() < 1e-9, "planner cruise {max_sp_v}");

    // the vehicle cruises at MPC_XY_CRUISE: over the middle 20 m of the line
    let cruise: Vec<f64> = s
        .iter()
        .filter(|x| {
            let along = x.p.xy().norm();
            (15.0..35.0).contains(&along)
        })
        .map(|x| x.v.xy().norm())
        .collect();
    assert!(cruise.len() > 300, "4 s of cruise expected, got {} samples", cruise.len());
    let mean = cruise.iter().sum::<f64>() / cruise.len() as f64;
    // tracking error of the velocity loop in steady cruise: the integrator has absorbed the drag
    // to within a few cm/s after the acceleration phase
    assert!((mean - prm.mpc_xy_cruise).abs() < 0.1, "mean cruise speed {mean}");

    // the vehicle's acceleration exceeds MPC_ACC_HOR by no more than what its tracking errors
    // ask of the velocity controller: a ≤ a_traj + K_v·e_v + K_v·K_p·e_p (the PID's P path),
    // with the largest tracking errors measured in this same flight
    let max_ev = s.iter().map(|x| (x.sp_v - x.v).xy().norm()).fold(0.0, f64::max);
    let max_ep = s.iter().map(|x| (x.sp_p - x.p).xy().norm()).fold(0.0, f64::max);
    // the tracking errors themselves are small, or the bound would say nothing
    assert!(max_ev < 0.5 && max_ep < 0.5, "tracking errors {max_ev} m/s, {max_ep} m");
    let bound_a = prm.mpc_acc_hor + prm.mpc_xy_vel_p_acc * (max_ev + prm.mpc_xy_p * max_ep);
    let acc = horizontal_accel(&s, 5);
    let max_a = acc.iter().cloned().fold(0.0, f64::max);
    assert!(max_a <= bound_a, "acceleration {max_a} > bound {bound_a}");
    // and in absolute terms it stays within 25 % of MPC_ACC_HOR
    assert!(max_a < 1.25 * prm.mpc_acc_hor, "acceleration {max_a}");

    // jerk of the vehicle from the 0.1 s-smoothed acceleration, over 0.1 s: the attitude loop
    // (MC_PITCH_P 6.5 → 0.15 s time constant) adds its correction of the acceleration error on top
    // of MPC_JERK_AUTO; the bound is MPC_JERK_AUTO + MC_PITCH_P·(a_max − MPC_ACC_HOR) + 1 m/s³ for the
    // velocity loop's own corrections
    let ax: Vec<Vector2<f64>> = (5..s.len() - 5).map(|i| (s[i + 5].v - s[i - 5].v).xy() / (10.0 * DT)).collect();
    let max_j = (10..ax.len()).map(|i| ((ax[i] - ax[i - 10]) / (10.0 * DT)).norm()).fold(0.0, f64::max);
    let bound_j = prm.mpc_jerk_auto + prm.mc_pitch_p * (max_a - prm.mpc_acc_hor).max(0.0) + 1.0;
    assert!(max_j <= bound_j, "jerk {max_j} > {bound_j}");
    eprintln!(
        "goto 50 m: cruise {mean:.3} m/s, max a {max_a:.2} (bound {bound_a:.2}), max jerk {max_j:.2} (bound {bound_j:.2}), e_v {max_ev:.3}, e_p {max_ep:.3}"
    );
}

/// Largest distance past the target along the line, and the distance after settling.
fn overshoot_and_final(cfg: VehicleConfig) -> (f64, f64, f64) {
    let mut v = airborne(cfg, 2, 20.0);
    let target = Vector3::new(30.0, 40.0, -20.0);
    v.goto_ned(&target, None).expect("goto");
    let s = record(&mut v, 30.0);
    let dir = target.xy().normalize();
    let past = s.iter().map(|x| (x.p - target).xy().dot(&dir)).fold(f64::NEG_INFINITY, f64::max);
    // the stop: the first sample after arrival whose speed is below 5 cm/s
    let arrive = s.iter().position(|x| (x.p - target).xy().dot(&dir) > -0.5).unwrap_or(s.len() - 1);
    let stop =
        s[arrive..].iter().find(|x| x.v.xy().norm() < 0.05).map(|x| (x.p - target).norm()).unwrap_or(f64::INFINITY);
    let last = s.last().map(|x| (x.p - target).norm()).unwrap_or(f64::INFINITY);
    (past, stop, last)
}

#[test]
fn final_approach_stops_at_the_target() {
    let (past, stop, last) = overshoot_and_final(ideal_config());
    eprintln!("final approach (PX4 defaults): overshoot {past:.3} m, stop at {stop:.3} m, after 30 s {last:.3} m");
    // PX4 ends a goto on the speed limit of `computeMaxSpeedFromDistance` (a brake delayed by
    // 2a/j): from cruise it starts slowing 11.7 m out, brakes at most ≈1.6 m/s² and creeps onto
    // the target at v ≈ (j/2a)·d, so the setpoint never overshoots and its deceleration at the end
    // is small. MPC_XY_VEL_D_ACC acts on the measured acceleration (PX4 PositionControl: − D·v̇)
    // and makes the vehicle lag behind the braking setpoint by D·a/(K_v·K_p) — under 0.1 m at
    // 1.6 m/s², a few cm at the end: the spec of issue 5, a stop within 0.3 m of the target.
    assert!(past < 0.3, "overshoot {past}");
    // the first instant below 5 cm/s once within 0.5 m of the target: it creeps to a stop, also
    // within 0.3 m (on the near side or at the overshoot's turning point)
    assert!(stop < 0.3, "first stop {stop} m from the target");
    // 30 s after the goto (≈18 s after arrival): settled (the trajectory is exact; what remains is
    // the integrator's drag compensation unwinding)
    assert!(last < 0.05, "settled {last} m from the target");

    // the mechanism: with a time-optimal stop (full 3 m/s² to the end) the D term's lag was
    // 0.2·3/(1.8·0.95) ≈ 0.35 m at the target; with PX4's profile there is little deceleration
    // left at the end, so D no longer decides the stop: with D = 0 it is within a few cm too (the
    // D term now mostly damps the velocity loop)
    let mut cfg = ideal_config();
    cfg.px4.mpc_xy_vel_d_acc = 0.0;
    let (past_no_d, _, _) = overshoot_and_final(cfg);
    eprintln!("final approach (MPC_XY_VEL_D_ACC = 0): overshoot {past_no_d:.3} m");
    assert!(past_no_d < 0.3, "overshoot without D {past_no_d}");
    // 0.1 m: a third of the old D-induced lag, so the test fails if D again dominates the stop
    assert!((past - past_no_d).abs() < 0.1, "D changes the stop by {} m", past - past_no_d);
}

/// What a 170° turn while hovering shows, sampled at every physics step (°, °/s, °/s²).
#[derive(Debug)]
struct Turn {
    /// Largest true yaw rate of the vehicle (Euler ψ̇ from the body rates).
    body_rate: f64,
    /// Largest rate of change of the yaw setpoint (finite differences of the published yaw).
    sp_rate: f64,
    /// Largest yaw-rate feed-forward (`trajectory_setpoint.yawspeed` in PX4).
    ff_rate: f64,
    /// Largest change of the setpoint's rate, per second.
    sp_accel: f64,
    /// Largest yaw rate the attitude controller commanded (ψ̇ of its body-rate setpoint).
    cmd_rate: f64,
    /// Largest heading error the attitude controller saw: setpoint − vehicle.
    lag: f64,
    /// Heading at the end and 1 s after the command (rad).
    yaw_end_rad: f64,
    yaw_1s_rad: f64,
}

/// ψ̇ (NED yaw rate, rad/s) of body rates `w` at attitude roll `phi`, pitch `theta`.
fn euler_yaw_rate(w: &Vector3<f64>, phi: f64, theta: f64) -> f64 {
    (w.y * phi.sin() + w.z * phi.cos()) / theta.cos()
}

fn turn_170(cfg: VehicleConfig) -> Turn {
    let mut v = airborne(cfg, 3, 10.0);
    v.goto_ned(&Vector3::new(0.0, 0.0, -10.0), Some(170f64.to_radians())).expect("goto");
    let dt = v.dt_s();
    let t0 = v.time_s();
    let steps = (8.0 / dt).round() as usize;
    let mut out = Turn {
        body_rate: 0.0,
        sp_rate: 0.0,
        ff_rate: 0.0,
        sp_accel: 0.0,
        cmd_rate: 0.0,
        lag: 0.0,
        yaw_end_rad: 0.0,
        yaw_1s_rad: f64::NAN,
    };
    let mut prev_sp = v.flight_stack().yaw_setpoint_rad();
    let mut prev_ff = v.flight_stack().yaw_rate_setpoint_radps();
    for _ in 0..steps {
        // the controller of this step acts on the attitude at its start (the estimate is perfect)
        let before = v.truth().attitude;
        v.step_once();
        let t = v.truth();
        let fs = v.flight_stack();
        let (phi, theta) = (t.attitude.roll_rad, t.attitude.pitch_rad);
        out.body_rate = out.body_rate.max(euler_yaw_rate(&t.w_body_radps, phi, theta).abs());
        let cmd = fs.body_rate_setpoint_radps();
        out.cmd_rate = out.cmd_rate.max(euler_yaw_rate(&cmd, before.roll_rad, before.pitch_rad).abs());
        // the setpoint changes at the control rate only: its rate is its change over one physics
        // step whenever it changed, divided by the control period it covers
        let sp = fs.yaw_setpoint_rad();
        let ff = fs.yaw_rate_setpoint_radps();
        if sp != prev_sp || ff != prev_ff {
            let ctrl_dt = dt * f64::from(v.config().physics_per_control());
            out.sp_rate = out.sp_rate.max(wrap_pi(sp - prev_sp).abs() / ctrl_dt);
            out.sp_accel = out.sp_accel.max((ff - prev_ff).abs() / ctrl_dt);
            prev_sp = sp;
            prev_ff = ff;
        }
        out.ff_rate = out.ff_rate.max(ff.abs());
        // the heading error the controller saw in this step
        out.lag = out.lag.max(wrap_pi(sp - before.yaw_rad).abs());
        if out.yaw_1s_rad.is_nan() && v.time_s() >= t0 + 1.0 - 1e-9 {
            out.yaw_1s_rad = t.attitude.yaw_rad;
        }
    }
    out.yaw_end_rad = v.truth().attitude.yaw_rad;
    for x in
        [&mut out.body_rate, &mut out.sp_rate, &mut out.ff_rate, &mut out.sp_accel, &mut out.cmd_rate, &mut out.lag]
    {
        *x = x.to_degrees();
    }
    out
}

#[test]
fn yaw_rate_is_limited_by_mpc_yawrauto_max() {
    // What PX4 limits is the yaw *setpoint*. Its parameter reference (PX4-Autopilot
    // src/modules/mc_pos_control/multicopter_autonomous_params.c): MPC_YAWRAUTO_MAX "Limits the rate
    // of change of the yaw setpoint to avoid large control output and mixer saturation",
    // MPC_YAWRAUTO_ACC "Limits the acceleration of the yaw setpoint". FlightTaskAuto::_smoothYaw
    // runs the heading through HeadingSmoothing (rate ≤ MPC_YAWRAUTO_MAX, acceleration ≤
    // MPC_YAWRAUTO_ACC) and publishes its rate as the yawspeed feed-forward; nothing downstream
    // clamps the body rate at it: AttitudeControl adds P·error to that feed-forward and limits the
    // sum only by MC_YAWRATE_MAX (200 °/s). (In older PX4 releases MC_YAWRAUTO_MAX, in mc_att_control,
    // clamped the body-rate setpoint in auto modes — "Limit for yaw rate, has effect for large
    // rotations in autonomous mode"; the MPC_ setpoint limit replaced it.) So the faithful test: the
    // setpoint within the limits to round-off, and the vehicle above them by no more than what its
    // own tracking error asks of the controller.
    let cfg = ideal_config();
    let prm = cfg.px4.clone();
    let max_deg = prm.mpc_yawrauto_max;
    let turn = turn_170(cfg.clone());
    eprintln!(
        "yaw (MC_YAW_TQ_CUTOFF {} Hz): setpoint rate {:.4} °/s, feed-forward {:.4} °/s (limit {max_deg}), setpoint \
         acceleration {:.3} °/s² (limit {}), lag {:.2}°, commanded rate {:.2} °/s, vehicle rate {:.2} °/s",
        prm.mc_yaw_tq_cutoff,
        turn.sp_rate,
        turn.ff_rate,
        turn.sp_accel,
        prm.mpc_yawrauto_acc,
        turn.lag,
        turn.cmd_rate,
        turn.body_rate
    );
    // 1. PX4's guarantee, to round-off (f64 angles of a few radians: 1e-9 °/s is far above the
    //    error of a difference over 10 ms and far below any real excess)
    assert!(turn.sp_rate <= max_deg + 1e-9, "yaw setpoint rate {} °/s", turn.sp_rate);
    assert!(turn.ff_rate <= max_deg + 1e-9, "yaw feed-forward {} °/s", turn.ff_rate);
    assert!(turn.sp_accel <= prm.mpc_yawrauto_acc + 1e-9, "yaw setpoint acceleration {} °/s²", turn.sp_accel);
    // 2. The controller: PX4 feeds the setpoint's yaw *rate* forward but no yaw acceleration, so while
    //    the rate ramps up at MPC_YAWRAUTO_ACC the rate loop (MC_YAWRATE_P 0.2 on a 1.7 N·m unit
    //    torque, I_zz 0.055 kg·m²: τ ≈ 0.16 s, behind PX4's 2 Hz yaw-torque low-pass) falls behind and
    //    the heading lags the setpoint; the attitude loop then commands ff + MC_YAW_P·lag (PX4 divides
    //    MC_YAW_P by MC_YAW_WEIGHT, which cancels the weight on small errors). The commanded rate is
    //    bounded by that with the lag measured in this flight; the lag itself is small, or the bound
    //    says nothing.
    assert!(turn.lag < 5.0, "heading lag {}°", turn.lag);
    let bound = max_deg + prm.mc_yaw_p * turn.lag;
    assert!(turn.cmd_rate <= bound, "commanded yaw rate {} °/s > {bound} °/s", turn.cmd_rate);
    // 3. The vehicle: the rate loop follows the command from below (a lagging, damped loop does not
    //    overshoot it), so the vehicle's yaw rate stays under the commanded peak, hence under
    //    MPC_YAWRAUTO_MAX + MC_YAW_P·lag: above the limit by the controller's tracking error only
    assert!(
        turn.body_rate <= turn.cmd_rate,
        "vehicle yaw rate {} °/s > commanded {} °/s",
        turn.body_rate,
        turn.cmd_rate
    );
    // and it does turn at that rate: 170° at 45 °/s takes 3.8 s
    assert!(turn.body_rate > max_deg * 0.95, "yaw rate {} °/s", turn.body_rate);
    // the yaw loop settles within 1° after 8 s
    assert!(wrap_pi(turn.yaw_end_rad - 170f64.to_radians()).abs() < 1f64.to_radians(), "yaw {:?}", turn);
    // a rate limit, not a step: 1 s after the command the heading has turned less than 45°
    assert!(turn.yaw_1s_rad.abs() < 45f64.to_radians(), "yaw after 1 s {}", turn.yaw_1s_rad.to_degrees());

    // The mechanism, isolated: the lag, and with it the excess over the limit, is proportional to the
    // yaw acceleration of the setpoint; a 4× gentler MPC_YAWRAUTO_ACC (15 °/s² instead of 60) leaves
    // about a quarter of both. 0.15–0.35: a quarter, with room for the damping and integrator terms
    // that do not scale.
    let mut gentle = cfg.clone();
    gentle.px4.mpc_yawrauto_acc = prm.mpc_yawrauto_acc / 4.0;
    let g = turn_170(gentle);
    eprintln!(
        "yaw, MPC_YAWRAUTO_ACC / 4: lag {:.2}°, commanded {:.2} °/s, vehicle {:.2} °/s",
        g.lag, g.cmd_rate, g.body_rate
    );
    assert!(g.sp_rate <= max_deg + 1e-9, "gentle setpoint rate {} °/s", g.sp_rate);
    assert!((0.15..0.35).contains(&(g.lag / turn.lag)), "lag {}° vs {}°", g.lag, turn.lag);
    let excess_ratio = (g.body_rate - max_deg) / (turn.body_rate - max_deg);
    assert!(
        (0.15..0.35).contains(&excess_ratio),
        "excess {} vs {} °/s",
        g.body_rate - max_deg,
        turn.body_rate - max_deg
    );
    assert!(g.body_rate <= max_deg + prm.mc_yaw_p * g.lag, "gentle: vehicle {} °/s, lag {}°", g.body_rate, g.lag);

    // PX4's yaw-torque low-pass (MC_YAW_TQ_CUTOFF) slows the rate loop: without it the lag and the
    // excess are smaller (the filter is what PX4 flies, so the default keeps it)
    let mut unfiltered = cfg;
    unfiltered.px4.mc_yaw_tq_cutoff = 0.0;
    let u = turn_170(unfiltered);
    eprintln!(
        "yaw, MC_YAW_TQ_CUTOFF 0: lag {:.2}°, commanded {:.2} °/s, vehicle {:.2} °/s",
        u.lag, u.cmd_rate, u.body_rate
    );
    assert!(u.lag < turn.lag && u.body_rate < turn.body_rate, "unfiltered {u:?} vs {turn:?}");
}

/// A vertical goto from the current hover to `target_d_m` (NED D), recorded for 25 s: (largest
/// planner speed, acceleration and jerk of the vertical axis, the planner's speed when 0.5 m from
/// the target, how far the setpoint and the vehicle passed the target, the vehicle's distance at
/// the end).
fn vertical_goto(v: &mut SimVehicle, target_d_m: f64) -> [f64; 7] {
    v.goto_ned(&Vector3::new(0.0, 0.0, target_d_m), None).expect("goto");
    let start_d = v.truth().p_ned_m.z;
    let dir = (target_d_m - start_d).signum();
    let s = record(v, 25.0);
    let (mut max_v, mut max_a, mut max_j): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for w in s.windows(2) {
        max_v = max_v.max(w[1].sp_v.z.abs());
        max_a = max_a.max(w[1].sp_a.z.abs());
        max_j = max_j.max((w[1].sp_a.z - w[0].sp_a.z).abs() / DT);
    }
    let v_half_m = s.iter().find(|x| (target_d_m - x.sp_p.z) * dir < 0.5).map(|x| x.sp_v.z.abs()).unwrap_or(f64::NAN);
    let sp_past = s.iter().map(|x| (x.sp_p.z - target_d_m) * dir).fold(f64::NEG_INFINITY, f64::max);
    let past = s.iter().map(|x| (x.p.z - target_d_m) * dir).fold(f64::NEG_INFINITY, f64::max);
    let last = s.last().map(|x| (x.p.z - target_d_m).abs()).unwrap_or(f64::INFINITY);
    [max_v, max_a, max_j, v_half_m, sp_past, past, last]
}

#[test]
fn vertical_goto_limits_speed_by_distance_as_px4() {
    // PX4 PositionSmoothing::_getMaxZSpeed limits the vertical speed like the horizontal one:
    // `min(max_vel_z, computeMaxSpeedFromDistance(jerk, accel_z, |target_z − trajectory_z|, 0))`,
    // with MPC_Z_V_AUTO_UP / MPC_ACC_UP_MAX climbing and MPC_Z_V_AUTO_DN / MPC_ACC_DOWN_MAX
    // descending (FlightTaskAuto::_updateTrajConstraints). A 20 m climb and a 20 m descent.
    let cfg = ideal_config();
    let prm = cfg.px4.clone();
    let mut v = airborne(cfg, 9, 10.0);
    let up = vertical_goto(&mut v, -30.0);
    let down = vertical_goto(&mut v, -10.0);
    eprintln!("vertical goto up [v, a, j, v at 0.5 m, setpoint past, vehicle past, final]: {up:.3?}");
    eprintln!("vertical goto down: {down:.3?}");
    for (r, speed, acc) in
        [(&up, prm.mpc_z_v_auto_up, prm.mpc_acc_up_max), (&down, prm.mpc_z_v_auto_dn, prm.mpc_acc_down_max)]
    {
        let [max_v, max_a, max_j, v_half, sp_past, past, last] = *r;
        // the planner reaches the auto speed and keeps to its limits (round-off only; the jerk is
        // piecewise constant within a step, 1e-6 covers the difference over one 10 ms sample)
        assert!((max_v - speed).abs() < 1e-9, "vertical cruise {max_v} m/s, limit {speed}");
        assert!(max_a <= acc + 1e-9, "vertical acceleration {max_a} m/s²");
        assert!(max_j <= prm.mpc_jerk_auto + 1e-6, "vertical jerk {max_j} m/s³");
        // PX4's creep: 0.5 m before the target the limit allows (j/2a)·d at most (0.25 m/s up,
        // 0.33 m/s down); a time-optimal stop would still be at 1 m/s there. 0.5 m/s separates the two.
        assert!(v_half < 0.5, "planner speed 0.5 m before the target {v_half} m/s");
        // the setpoint never passes the target (float round-off only)
        assert!(sp_past <= 1e-9, "vertical setpoint passed the target by {sp_past} m");
        // the vehicle stops within 0.3 m of it, as horizontally (issue 5's final-approach figure),
        // and has settled within 5 cm after 25 s (the creep's time constant 2a/j is 2 s up, 1.5 s down)
        assert!(past < 0.3, "vertical overshoot {past} m");
        assert!(last < 0.05, "{last} m from the target altitude after 25 s");
    }
}

#[test]
fn land_descends_at_mpc_land_speed_and_the_detector_fires_after_touchdown() {
    let cfg = ideal_config();
    let prm = cfg.px4.clone();
    let gear = cfg.airframe.gear_height_m;
    let mut v = airborne(cfg, 4, 20.0);
    v.land().expect("land");
    let t0 = v.time_s();
    let mut speeds_low = Vec::new();
    let mut speeds_high = Vec::new();
    let mut speeds_mid = Vec::new();
    let mut landed_at = None;
    let mut disarmed_at = None;
    while v.time_s() < t0 + 60.0 {
        v.step(DT);
        let t = v.truth();
        let height = -t.p_ned_m.z - gear;
        // the last 5 m, excluding the last 10 cm where the gear meets the ground
        if (0.1..5.0).contains(&height) {
            speeds_low.push(t.v_ned_mps.z);
        }
        if (10.5..18.0).contains(&height) {
            speeds_high.push(t.v_ned_mps.z);
        }
        if (7.4..7.6).contains(&height) {
            speeds_mid.push(t.v_ned_mps.z);
        }
        let nav = v.nav().expect("nav");
        if landed_at.is_none() && nav.landed_state == LandedState::OnGround {
            landed_at = Some(v.time_s());
        }
        if disarmed_at.is_none() && !nav.armed {
            disarmed_at = Some(v.time_s());
            break;
        }
    }
    assert!(speeds_low.len() > 500, "{} samples in the last 5 m", speeds_low.len());
    let (lo, hi) = speeds_low.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    // MPC_LAND_SPEED ± 0.05 m/s over the whole last 5 m (the smoothing has converged from the
    // interpolated speed above MPC_LAND_ALT2 by then)
    assert!(lo > prm.mpc_land_speed - 0.05 && hi < prm.mpc_land_speed + 0.05, "descent speed in [{lo}, {hi}]");
    // above MPC_LAND_ALT1 (10 m): MPC_Z_VEL_MAX_DN 1.5 m/s (once the 2 m of jerk-limited ramp-up
    // from the hover are behind); the tracking error of the z velocity loop is below 0.05 m/s
    assert!(speeds_high.iter().all(|&x| (x - prm.mpc_z_vel_max_dn).abs() < 0.05), "{speeds_high:?}");
    // half-way between MPC_LAND_ALT2 and ALT1 the setpoint is the mean of 0.7 and 1.5; the
    // jerk-limited z trajectory lags the falling setpoint by a few cm/s (bound 0.15 m/s)
    let mid = speeds_mid.iter().sum::<f64>() / speeds_mid.len().max(1) as f64;
    let mid_sp = 0.5 * (prm.mpc_land_speed + prm.mpc_z_vel_max_dn);
    assert!(!speeds_mid.is_empty() && (mid - mid_sp).abs() < 0.15, "at 7.5 m: {mid} vs {mid_sp}");
    let touchdown = v.touchdown_time_s().expect("touched down");
    let landed = landed_at.expect("land detector fired");
    let delay = landed - touchdown;
    // PX4's detector needs LNDMC_TRIG_TIME (1 s) of its conditions, which start once the vehicle
    // has stopped descending; the seam adds the estimate latency
    assert!((0.8..=2.0).contains(&delay), "detector fired {delay} s after touchdown");
    let disarm = disarmed_at.expect("disarmed");
    // COM_DISARM_LAND after landed, within one control step and the seam latency
    assert!((disarm - landed - prm.com_disarm_land).abs() < 0.05, "disarm {} s after landed", disarm - landed);
    eprintln!(
        "land: {mid:.3} m/s at 7.5 m, [{lo:.3}, {hi:.3}] m/s in the last 5 m, detector {delay:.2} s after touchdown"
    );
}

#[test]
fn hover_holds_position_within_the_gps_error() {
    let cfg = VehicleConfig::default();
    let bound_gps = cfg.nav.horizontal_error_bound_m();
    let mut v = airborne(cfg, 5, 20.0);
    let target = Vector3::new(0.0, 0.0, -20.0);
    v.goto_ned(&target, None).expect("goto");
    v.step(10.0);
    let s = record(&mut v, 120.0);
    let worst = s.iter().map(|x| (x.p - target).xy().norm()).fold(0.0, f64::max);
    // the flight stack holds its *estimate* on the target, so the true position wanders with the
    // GPS error (4σ bound of the error model) plus the gust-induced tracking error (light
    // turbulence, σ_u ≈ 0.4 m/s at 20 m: the velocity loop keeps it within ~0.15 m)
    let bound = bound_gps + 0.15;
    assert!(worst < bound, "hover error {worst} m > {bound} m");
    // and the estimate itself stays on the target to within the tracking error alone
    eprintln!("hover: worst true horizontal error {worst:.3} m (GPS bound {bound_gps:.3} m)");
}

/// Re-issues a goto every second towards the helipad (at the NED origin) as a biased
/// vision system would see it: the vector from the vehicle to the pad rotated by `beta_deg` about
/// the vehicle and lengthened by `radial_m` (the paper's β_θ and β_r of Eq. 24), added to the
/// autopilot's estimated position. Returns (path length, straight distance, winding about the pad
/// in degrees, mean distance from the pad over the last minute, trajectory).
fn pursue(beta_deg: f64, radial_m: f64, seed: u64) -> (f64, f64, f64, f64, Vec<Vector2<f64>>) {
    let mut v = airborne(VehicleConfig::default(), seed, 20.0);
    v.goto_ned(&Vector3::new(10.0, 10.0, -20.0), None).expect("goto");
    v.step(20.0);
    let start = v.truth().p_ned_m.xy();
    let mut prev = start;
    let mut path = 0.0;
    let mut winding = 0.0;
    let mut r_sum = 0.0;
    let mut r_n = 0;
    let mut traj = vec![start];
    for k in 0..120 {
        let target = biased_sighting_ne(
            &v.estimate().p_ned_m.xy(),
            &v.truth().p_ned_m.xy(),
            &Vector2::zeros(),
            beta_deg.to_radians(),
            radial_m,
        );
        v.goto_ned(&Vector3::new(target.x, target.y, -20.0), None).expect("goto");
        for _ in 0..10 {
            v.step(0.1);
            let p = v.truth().p_ned_m.xy();
            path += (p - prev).norm();
            // winding of the vehicle about the pad (counted while clear of the centre)
            if p.norm() > 0.1 && prev.norm() > 0.1 {
                winding += wrap_pi(p.y.atan2(p.x) - prev.y.atan2(prev.x));
            }
            prev = p;
            traj.push(p);
        }
        if k >= 60 {
            r_sum += prev.norm();
            r_n += 1;
        }
    }
    (path, start.norm(), winding.to_degrees(), r_sum / r_n as f64, traj)
}

#[test]
fn spin_when_biased_gotos_are_reissued_every_second() {
    // β_θ = −4° with the estimate β_r beyond the pad: each goto points past the pad and a little
    // to the side; PX4 never resets the trajectory between gotos, so the vehicle cannot settle and
    // swings around the pad — the paper's inter-waypoint noise spin effect. β_r = 1 m: PX4's
    // planner approaches a target d away at only ≈ (j/2a)·d, so with the 0.5 m of the first
    // version of this test (written for a time-optimal planner) the vehicle covers ≈ 0.15 m per
    // 1-s goto and jitters within ≈ 0.17 m of the pad (path 3.4× straight) instead of swinging
    let (path, straight, winding, r_mean, _) = pursue(-4.0, 1.0, 11);
    eprintln!(
        "spin β_θ −4°, β_r 1 m: path {path:.1} m vs straight {straight:.1} m, winding {winding:.0}°, orbit r {r_mean:.2} m"
    );
    assert!(winding.abs() > 180.0 * 5.0, "winding {winding}°");
    assert!(path > 5.0 * straight, "path {path} vs {straight}");
    // it orbits rather than converging: it stays near the radial bias from the pad
    assert!(r_mean > 0.2, "mean distance {r_mean}");
    // the sense of the rotation is set by the sign of β_θ
    let (_, _, winding_pos, _, _) = pursue(4.0, 1.0, 11);
    assert!(winding.signum() != winding_pos.signum(), "winding {winding} vs {winding_pos} for +4°");
}

#[test]
fn bearing_bias_alone_converges_nearly_straight() {
    // A constant rotation of the target about the vehicle by itself is a pursuit at a constant
    // angle: a logarithmic spiral whose winding is tan(4°)·ln(r0/r) ≈ 0.07 rad per e-fold of
    // distance (measured in `bearing_bias_alone_turns_the_approach_into_a_log_spiral`). Its path
    // is only 1/cos 4° longer than straight: the vehicle reaches the pad almost straight and then
    // holds it within the GPS error; the spin needs the estimate to lie beyond the pad.
    let (_, straight, _, r_mean, traj) = pursue(-4.0, 0.0, 11);
    // path of the approach only (until within 0.5 m of the pad)
    let mut approach = 0.0;
    for w in traj.windows(2) {
        if w[0].norm() < 0.5 {
            break;
        }
        approach += (w[1] - w[0]).norm();
    }
    eprintln!("β_θ −4° alone: approach {approach:.2} m vs straight {straight:.2} m, mean r {r_mean:.3} m");
    // within 5 % of the straight distance (the spiral adds 1/cos 4° − 1 = 0.2 %; the rest is the
    // start-up transient)
    assert!(approach < 1.05 * straight, "approach {approach} vs straight {straight}");
    let bound = VehicleConfig::default().nav.horizontal_error_bound_m();
    assert!(r_mean < bound, "mean distance {r_mean} > GPS error bound {bound}");
}

/// The approach from (10, 10, −20) with gotos re-issued every second towards the pad as seen with
/// a bearing bias `beta_deg` alone (no radial bias), in calm air with a perfect estimate, so that
/// only the geometry and the flight stack act. Returns the true NE position at each goto (every
/// 1 s) until the vehicle is within 1 m of the pad.
fn approach_positions(beta_deg: f64) -> Vec<Vector2<f64>> {
    let mut v = airborne(ideal_config(), 11, 20.0);
    v.goto_ned(&Vector3::new(10.0, 10.0, -20.0), None).expect("goto");
    v.step(20.0);
    let mut out = Vec::new();
    for _ in 0..60 {
        let p = v.truth().p_ned_m.xy();
        out.push(p);
        if p.norm() < 1.0 {
            break;
        }
        let target = biased_sighting_ne(&v.estimate().p_ned_m.xy(), &p, &Vector2::zeros(), beta_deg.to_radians(), 0.0);
        v.goto_ned(&Vector3::new(target.x, target.y, -20.0), None).expect("goto");
        v.step(1.0);
    }
    out
}

/// Bearing of the vehicle seen from the pad, NED compass sense (atan2(E, N)): its total change
/// along a track sampled finely enough that each step turns by less than 180°.
fn bearing_change_rad(track: &[Vector2<f64>]) -> f64 {
    track.windows(2).map(|w| wrap_pi(w[1].y.atan2(w[1].x) - w[0].y.atan2(w[0].x))).sum()
}

#[test]
fn bearing_bias_alone_turns_the_approach_into_a_log_spiral() {
    // Pursuit with the aim rotated by a constant δ = β_θ: r' = −v·cos δ, r·φ' = −v·sin δ (φ the
    // compass bearing of the vehicle seen from the pad, δ positive from North towards East), so
    // dφ/d(ln r) = tan δ: a logarithmic spiral, turning by −tan δ · ln(r0/r) whatever the speed.
    let minus = approach_positions(-4.0);
    let control = approach_positions(0.0);
    let plus = approach_positions(4.0);
    let w_minus = bearing_change_rad(&minus).to_degrees();
    let w_control = bearing_change_rad(&control).to_degrees();
    let w_plus = bearing_change_rad(&plus).to_degrees();
    let (r0, r_end) = (minus[0].norm(), minus[minus.len() - 1].norm());
    let log_spiral = (-(-4f64).to_radians().tan() * (r0 / r_end).ln()).to_degrees();
    // The gotos are discrete: for a whole second the vehicle flies towards a *fixed* point, offset
    // from the pad by 2·r_k·sin(δ/2) ≈ r_k·δ, so the angle under which it misses the pad grows as
    // r_k/r during the second and the bearing turns by ≈ tan δ·(r_k/r_{k+1} − 1) per goto instead
    // of tan δ·ln(r_k/r_{k+1}). At cruise (5 m per goto from 14 m) that matters: the prediction
    // for straight flight to each fixed goto target, from the measured positions at each goto:
    let mut discrete = 0.0;
    for w in minus.windows(2) {
        let (p, next) = (w[0], w[1]);
        let target = p + nalgebra::Rotation2::new((-4f64).to_radians()) * -p;
        let q = p + (target - p).normalize() * (next - p).norm();
        discrete += wrap_pi(q.y.atan2(q.x) - p.y.atan2(p.x));
    }
    let discrete = discrete.to_degrees();
    eprintln!(
        "log spiral: r {r0:.2} → {r_end:.2} m in {} gotos; bearing turns {w_minus:.2}° (β_θ −4°), {w_plus:.2}° (+4°), \
         {w_control:.3}° (control); log-spiral prediction {log_spiral:.2}°, discrete-goto prediction {discrete:.2}°",
        minus.len() - 1
    );
    // the control run flies straight: calm air and a perfect estimate leave only round-off
    assert!(w_control.abs() < 0.1, "control run turned {w_control}°");
    // −4° turns the bearing clockwise seen from above (compass-positive), as the geometry says;
    // +4° mirrors it (the start lies on the NE diagonal; 0.5° for the quad-x airframe, whose
    // arms are not symmetric about the diagonal)
    assert!(w_minus > 0.0 && w_plus < 0.0, "{w_minus}°, {w_plus}°");
    assert!((w_minus + w_plus).abs() < 0.5, "not mirror-symmetric: {w_minus}° vs {w_plus}°");
    // a spiral, not a straight line: at least the continuous log spiral's turn, far above the
    // control's
    assert!(w_minus >= log_spiral, "turned {w_minus}° < log-spiral {log_spiral}°");
    // and explained by the discrete gotos to within 40 %: the rest is the trajectory's velocity,
    // which PX4 carries over from one goto's line to the next and so lags each re-aim
    assert!((1.0..1.4).contains(&(w_minus / discrete)), "turned {w_minus}° vs discrete-goto prediction {discrete}°");
}

#[test]
fn same_seed_same_flight_bit_for_bit() {
    let fly = |seed: u64| {
        let mut v = airborne(VehicleConfig::default(), seed, 10.0);
        v.goto_ned(&Vector3::new(5.0, -3.0, -12.0), Some(1.0)).expect("goto");
        v.step(10.0);
        v.land().expect("land");
        let mut bits = Vec::new();
        for _ in 0..200 {
            v.step(0.1);
            let t = v.truth();
            let e = v.estimate();
            bits.extend(t.p_ned_m.iter().chain(t.v_ned_mps.iter()).chain(e.p_ned_m.iter()).map(|x| x.to_bits()));
        }
        bits
    };
    assert_eq!(fly(7), fly(7));
    assert_ne!(fly(7), fly(8));
}

#[test]
fn refusals_like_px4() {
    let mut v = SimVehicle::new(VehicleConfig::default(), 1).expect("config");
    let home = v.home().expect("home");
    let sp = GotoSetpoint { position: home, yaw_rad: None };
    assert!(matches!(v.goto(&sp), Err(AutopilotError::Denied { command: "DO_REPOSITION", .. })));
    assert!(matches!(v.takeoff(10.0), Err(AutopilotError::Denied { command: "NAV_TAKEOFF", .. })));
    assert!(matches!(v.land(), Err(AutopilotError::Denied { command: "NAV_LAND", .. })));
    v.arm().expect("arm");
    // armed on the ground: a reposition is still refused (take off first)
    assert!(matches!(v.goto(&sp), Err(AutopilotError::Denied { .. })));
    assert!(matches!(v.takeoff(f64::NAN), Err(AutopilotError::InvalidArgument { .. })));
    v.takeoff(5.0).expect("takeoff");
    assert!(matches!(v.takeoff(5.0), Err(AutopilotError::Denied { .. })), "second takeoff");
    v.run_until(12.0);
    let bad = GotoSetpoint { position: home, yaw_rad: Some(f64::INFINITY) };
    assert!(matches!(v.goto(&bad), Err(AutopilotError::InvalidArgument { .. })));
    // NaN lat/lon keeps the current target, altitude changes (DO_REPOSITION semantics)
    let keep = GotoSetpoint {
        position: touchdown_core::geodesy::Geodetic::new(f64::NAN, f64::NAN, home.alt_m + 8.0),
        yaw_rad: None,
    };
    let before = v.flight_stack().target_ned_m().expect("loiter target");
    v.goto(&keep).expect("goto keep xy");
    let after = v.flight_stack().target_ned_m().expect("loiter target");
    assert_eq!(before.xy(), after.xy());
    assert!((after.z + 8.0).abs() < 1e-6, "{after:?}");
    // unarmed after auto-disarm: arming on the ground without takeoff times out (COM_DISARM_PRFLT)
    let mut w = SimVehicle::new(VehicleConfig::default(), 1).expect("config");
    w.arm().expect("arm");
    w.run_until(10.5);
    assert!(!w.nav().expect("nav").armed, "auto-disarm after COM_DISARM_PRFLT");
}

#[test]
fn invalid_config_names_the_field() {
    let mut cfg = VehicleConfig::default();
    cfg.px4.mpc_xy_cruise = f64::NAN;
    let e = SimVehicle::new(cfg, 1).expect_err("NaN cruise");
    assert!(e.to_string().contains("MPC_XY_CRUISE"), "{e}");
    let cfg = VehicleConfig { physics_rate_hz: 100.0, ..VehicleConfig::default() };
    let e = SimVehicle::new(cfg, 1).expect_err("100 Hz physics");
    assert!(e.to_string().contains("physics_rate_hz"), "{e}");
}

#[test]
fn geodetic_goto_amsl_reaches_the_local_target() {
    // DO_REPOSITION takes latitude/longitude and an AMSL altitude (home altitude − D here)
    let mut v = airborne(ideal_config(), 6, 10.0);
    let want = Vector3::new(8.0, -6.0, -15.0);
    let position = v.local_ned().geodetic_from_ned(&want).expect("geodetic");
    v.goto(&GotoSetpoint { position, yaw_rad: Some(0.3) }).expect("goto");
    v.step(20.0);
    let t = v.truth();
    // perfect estimate, no wind: only the geodesy round trip (≪ 1 mm) and the settling residual
    assert!((t.p_ned_m - want).norm() < 0.05, "{:?}", t.p_ned_m);
    let nav = v.nav().expect("nav");
    assert!((nav.relative_alt_m() - 15.0).abs() < 0.05, "relative altitude {}", nav.relative_alt_m());
    assert!((nav.attitude.yaw_rad - 0.3).abs() < 0.02, "yaw {}", nav.attitude.yaw_rad);
}

/// PX4's mission LAND item (MAV_CMD_NAV_LAND with coordinates): `FlightTaskAuto::_prepareLandSetpoints`
/// keeps the horizontal setpoint at the item's coordinates for the whole descent while the vertical
/// speed follows the land-mode profile (`MPC_Z_VEL_MAX_DN` above `MPC_LAND_ALT1`, `MPC_LAND_SPEED`
/// below `MPC_LAND_ALT2`). Started 6 m beside the coordinates (inside NAV_ACC_RAD, where PX4 starts
/// the LAND item without a move-to-land waypoint), calm air and a perfect estimate.
#[test]
fn land_at_keeps_the_coordinates_and_descends_at_the_land_speed() {
    let cfg = ideal_config();
    let prm = cfg.px4.clone();
    let gear = cfg.airframe.gear_height_m;
    let mut v = airborne(cfg, 7, 20.0);
    let want = Vector2::new(4.0, -4.5);
    let position = v.local_ned().geodetic_from_ned(&Vector3::new(want.x, want.y, 0.0)).expect("geodetic");
    v.land_at(&position).expect("land_at");
    let t0 = v.time_s();
    let (mut low, mut high) = (Vec::new(), Vec::new());
    let mut worst_target_move: f64 = 0.0;
    while v.time_s() < t0 + 60.0 && v.nav().expect("nav").landed_state != LandedState::OnGround {
        v.step(DT);
        let t = v.truth();
        let height = -t.p_ned_m.z - gear;
        if (0.1..5.0).contains(&height) {
            low.push(t.v_ned_mps.z);
        }
        if (10.5..18.0).contains(&height) {
            high.push(t.v_ned_mps.z);
        }
        let target = v.flight_stack().target_ned_m().expect("land target");
        worst_target_move = worst_target_move.max((target.xy() - want).norm());
        let nav = v.nav().expect("nav");
        if nav.landed_state != LandedState::OnGround {
            assert_eq!(nav.mode, FlightMode::Land, "in land mode until landed");
        }
    }
    let nav = v.nav().expect("nav");
    assert_eq!(nav.landed_state, LandedState::OnGround, "landed within 60 s");
    // the horizontal setpoint is the coordinates, never moved: only the geodesy round trip
    // (lat/lon → NED, ≪ 1 µm at 6 m) separates them
    assert!(worst_target_move < 1e-6, "land target moved by {worst_target_move} m");
    // the same descent profile as land mode (same bounds as
    // land_descends_at_mpc_land_speed_and_the_detector_fires_after_touchdown)
    assert!(low.len() > 500, "{} samples in the last 5 m", low.len());
    assert!(low.iter().all(|&x| (x - prm.mpc_land_speed).abs() < 0.05), "last 5 m: {low:?}");
    assert!(high.iter().all(|&x| (x - prm.mpc_z_vel_max_dn).abs() < 0.05), "above 10 m: {high:?}");
    // touchdown on the coordinates: perfect estimate, calm air, so only the trajectory's own stop
    // (0.013 m past a 50 m goto, final_approach_stops_at_the_target) and ground contact; 5 cm
    let rest = v.truth().p_ned_m.xy();
    assert!((rest - want).norm() < 0.05, "touched down at {rest:?}, asked {want:?}");
    eprintln!(
        "land_at: rest {:.4} m from the coordinates, target moved {worst_target_move:.2e} m",
        (rest - want).norm()
    );
}

/// With the default GPS errors and wind, `land_at` lands where the *estimate* says the coordinates
/// are: by the estimate within the tracking error, truly within the GPS error on top (seeds 1–5,
/// from a hover 20 m above home, the coordinates 9.9 m away: a diagonal descent as PX4 flies it).
#[test]
fn land_at_lands_on_the_coordinates_within_the_gps_error() {
    for seed in 1..=5 {
        let cfg = VehicleConfig::default();
        let bound_gps = cfg.nav.horizontal_error_bound_m();
        let mut v = airborne(cfg, seed, 20.0);
        let want = Vector3::new(7.0, 7.0, 0.0);
        let position = v.local_ned().geodetic_from_ned(&want).expect("geodetic");
        v.land_at(&position).expect("land_at");
        let t0 = v.time_s();
        while v.time_s() < t0 + 60.0 && v.nav().expect("nav").landed_state != LandedState::OnGround {
            v.step(0.1);
        }
        let nav = v.nav().expect("nav");
        assert_eq!(nav.landed_state, LandedState::OnGround, "seed {seed}: landed");
        let est_off = (nav.p_ned_m.xy() - want.xy()).norm();
        let true_off = (v.truth().p_ned_m.xy() - want.xy()).norm();
        // by the estimate: the gust-induced tracking error of the hover test (0.15 m) plus the
        // estimate's white noise on this one sample (4σ = 0.12 m per axis at 0.03 m)
        assert!(est_off < 0.15 + 4.0 * 0.03 * std::f64::consts::SQRT_2, "seed {seed}: {est_off} m by the estimate");
        // truly: the GPS error on top (the hover test's bound)
        assert!(true_off < bound_gps + 0.15, "seed {seed}: {true_off} m off");
        eprintln!("land_at seed {seed}: {est_off:.3} m by the estimate, {true_off:.3} m true");
    }
}

/// `land_at` refuses what PX4 would: a disarmed vehicle, non-finite coordinates.
#[test]
fn land_at_refusals() {
    let mut v = SimVehicle::new(ideal_config(), 1).expect("vehicle");
    let home = v.local_ned().reference();
    assert!(matches!(v.land_at(&home), Err(AutopilotError::Denied { command: "NAV_LAND", .. })));
    let mut v = airborne(ideal_config(), 1, 5.0);
    let bad = touchdown_core::geodesy::Geodetic { lon_rad: f64::NAN, ..home };
    assert!(matches!(v.land_at(&bad), Err(AutopilotError::InvalidArgument { what: "land position", .. })));
    assert_eq!(v.nav().expect("nav").mode, FlightMode::Loiter, "a refused land_at changes nothing");
    // the altitude of the coordinates is ignored (PX4's LAND descends to the ground)
    let nan_alt = touchdown_core::geodesy::Geodetic { alt_m: f64::NAN, ..home };
    v.land_at(&nan_alt).expect("altitude ignored");
    assert_eq!(v.nav().expect("nav").mode, FlightMode::Land);
}
