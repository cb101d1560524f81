//! Vehicle parameters: the airframe (an Iris-like quadrotor), the PX4 flight-stack parameters
//! (with PX4's names and defaults), wind, the home position and the simulation rates.
//!
//! Every struct deserialises from TOML with unknown keys rejected; PX4 parameters use PX4's own
//! upper-case names (`MPC_XY_CRUISE = 5.0`) so that users recognise them. [`VehicleConfig::validate`]
//! checks every value (finite, in range) and names the offending field.

use serde::{Deserialize, Serialize};

use super::VehicleError;
use super::nav::NavErrorConfig;
use super::wind::WindConfig;

/// The rigid body and its four rotors.
///
/// Numbers are those of the 3DR Iris as modelled by PX4's Gazebo SITL (`PX4-SITL_gazebo`
/// `models/iris/iris.sdf`: mass 1.5 kg, inertia 0.029125 / 0.029125 / 0.055225 kg·m², rotors at
/// x ±0.13 m, y ±0.22 m, motor constant 5.84e-6 N/(rad/s)² and max rotor speed 1100 rad/s, i.e.
/// 7.07 N per motor, moment constant 0.06 m, motor time constants 0.0125 s up / 0.025 s down),
/// with the drag terms of PX4's SIH (`simulator_sih`: linear drag `SIH_KDV`, rotational damping
/// `SIH_KDW`) plus a quadratic term for a ≈0.02 m² frontal area.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Airframe {
    /// Total mass (kg). Default 1.5 (Iris).
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z (kg·m²). Default [0.029125, 0.029125, 0.055225].
    pub inertia_kgm2: [f64; 3],
    /// Rotor distance from the centre along body x (m). Default 0.13.
    pub arm_x_m: f64,
    /// Rotor distance from the centre along body y (m). Default 0.22.
    pub arm_y_m: f64,
    /// Maximum thrust of one motor (N). Default 7.07 (5.84e-6 · 1100²).
    pub max_thrust_per_motor_n: f64,
    /// Reaction torque per newton of thrust (N·m/N = m), Gazebo's `momentConstant`. Default 0.06.
    pub yaw_torque_coeff_m: f64,
    /// Motor time constant when spinning up (s). Default 0.0125.
    pub motor_tau_up_s: f64,
    /// Motor time constant when spinning down (s). Default 0.025.
    pub motor_tau_down_s: f64,
    /// Thrust of each motor at arming idle, as a fraction of the maximum (PX4 `PWM_MIN`-like
    /// idle spin). Default 0.05.
    pub idle_thrust_frac: f64,
    /// Linear translational drag (N per m/s of airspeed), PX4 SIH `SIH_KDV`. Default 0.1.
    pub drag_linear_n_per_mps: f64,
    /// Quadratic translational drag ½ρC_dA (N per (m/s)²): ρ = 1.225 kg/m³, C_d ≈ 1, A ≈ 0.02 m²
    /// (the Iris body seen edge-on, ≈ 0.1 m × 0.2 m). Default 0.012.
    pub drag_quadratic_n_per_mps2: f64,
    /// Rotational damping (N·m per rad/s), PX4 SIH `SIH_KDW`. Default 0.025.
    pub drag_rotational_nm_per_radps: f64,
    /// Height of the body origin above the ground when resting on the landing gear (m). Default 0.15.
    pub gear_height_m: f64,
    /// Coulomb friction coefficient of the landing gear on the ground. Default 0.6.
    pub ground_friction: f64,
}

impl Default for Airframe {
    fn default() -> Self {
        Self {
            mass_kg: 1.5,
            inertia_kgm2: [0.029125, 0.029125, 0.055225],
            arm_x_m: 0.13,
            arm_y_m: 0.22,
            max_thrust_per_motor_n: 5.84e-6 * 1100.0 * 1100.0,
            yaw_torque_coeff_m: 0.06,
            motor_tau_up_s: 0.0125,
            motor_tau_down_s: 0.025,
            idle_thrust_frac: 0.05,
            drag_linear_n_per_mps: 0.1,
            drag_quadratic_n_per_mps2: 0.012,
            drag_rotational_nm_per_radps: 0.025,
            gear_height_m: 0.15,
            ground_friction: 0.6,
        }
    }
}

impl Airframe {
    /// Thrust needed to hover as a fraction of the total maximum (what PX4's hover-thrust
    /// estimator converges to; `MPC_THR_HOVER`).
    pub fn hover_thrust_frac(&self) -> f64 {
        self.mass_kg * super::GRAVITY_MPS2 / (4.0 * self.max_thrust_per_motor_n)
    }
}

/// PX4 multicopter parameters (names as in PX4, defaults as in PX4 v1.14 unless stated).
///
/// Velocities in m/s, accelerations in m/s², jerk in m/s³, angles in degrees, rates in °/s (as PX4
/// stores them); gains are PX4's (rate gains act on normalised torque, as in PX4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "SCREAMING_SNAKE_CASE")]
pub struct Px4Params {
    /// `MPC_XY_CRUISE`: horizontal cruise speed in auto modes (m/s). Default 5.
    pub mpc_xy_cruise: f64,
    /// `MPC_XY_VEL_MAX`: maximum horizontal velocity (m/s). Default 12.
    pub mpc_xy_vel_max: f64,
    /// `MPC_ACC_HOR`: horizontal acceleration of the auto trajectory (m/s²). Default 3.
    pub mpc_acc_hor: f64,
    /// `MPC_ACC_UP_MAX`: maximum upward acceleration of the trajectory (m/s²). Default 4.
    pub mpc_acc_up_max: f64,
    /// `MPC_ACC_DOWN_MAX`: maximum downward acceleration of the trajectory (m/s²). Default 3.
    pub mpc_acc_down_max: f64,
    /// `MPC_JERK_AUTO`: jerk of the auto trajectory (m/s³). Default 4.
    pub mpc_jerk_auto: f64,
    /// `MPC_Z_V_AUTO_UP`: climb speed in auto modes (m/s). Default 3.
    pub mpc_z_v_auto_up: f64,
    /// `MPC_Z_V_AUTO_DN`: descent speed in auto modes (m/s). Default 1.5.
    pub mpc_z_v_auto_dn: f64,
    /// `MPC_Z_VEL_MAX_UP`: maximum climb velocity (m/s). Default 3.
    pub mpc_z_vel_max_up: f64,
    /// `MPC_Z_VEL_MAX_DN`: maximum descent velocity (m/s); land mode's speed above `MPC_LAND_ALT1`.
    /// Default 1.5.
    pub mpc_z_vel_max_dn: f64,
    /// `MPC_LAND_SPEED`: descent speed below `MPC_LAND_ALT2` in land mode (m/s). Default 0.7.
    pub mpc_land_speed: f64,
    /// `MPC_LAND_ALT1`: altitude above which land mode descends at `MPC_Z_VEL_MAX_DN` (m). Default 10.
    pub mpc_land_alt1: f64,
    /// `MPC_LAND_ALT2`: altitude below which land mode descends at `MPC_LAND_SPEED` (m). Default 5.
    pub mpc_land_alt2: f64,
    /// `MPC_TKO_SPEED`: takeoff climb speed (m/s). Default 1.5.
    pub mpc_tko_speed: f64,
    /// `MPC_XY_P`: horizontal position gain (1/s). Default 0.95.
    pub mpc_xy_p: f64,
    /// `MPC_Z_P`: vertical position gain (1/s). Default 1.0.
    pub mpc_z_p: f64,
    /// `MPC_XY_VEL_P_ACC`: horizontal velocity P gain ((m/s²)/(m/s)). Default 1.8.
    pub mpc_xy_vel_p_acc: f64,
    /// `MPC_XY_VEL_I_ACC`: horizontal velocity I gain ((m/s²)/m). Default 0.4.
    pub mpc_xy_vel_i_acc: f64,
    /// `MPC_XY_VEL_D_ACC`: horizontal velocity D gain ((m/s²)/(m/s²)). Default 0.2.
    pub mpc_xy_vel_d_acc: f64,
    /// `MPC_Z_VEL_P_ACC`: vertical velocity P gain. Default 4.
    pub mpc_z_vel_p_acc: f64,
    /// `MPC_Z_VEL_I_ACC`: vertical velocity I gain. Default 2.
    pub mpc_z_vel_i_acc: f64,
    /// `MPC_Z_VEL_D_ACC`: vertical velocity D gain. Default 0.
    pub mpc_z_vel_d_acc: f64,
    /// `MPC_VELD_LP`: low-pass cut-off of the velocity derivative (Hz). Default 5.
    pub mpc_veld_lp: f64,
    /// `MPC_XY_TRAJ_P`: gain pulling the trajectory onto the target in the final approach (1/s).
    /// Default 0.5.
    pub mpc_xy_traj_p: f64,
    /// `MPC_YAWRAUTO_MAX`: maximum yaw rate in auto modes (°/s). Default 45.
    pub mpc_yawrauto_max: f64,
    /// `MPC_YAWRAUTO_ACC`: maximum yaw acceleration in auto modes (°/s², PX4 ≥ v1.15). Default 60.
    pub mpc_yawrauto_acc: f64,
    /// `MPC_TILTMAX_AIR`: maximum tilt (°). Default 45.
    pub mpc_tiltmax_air: f64,
    /// `MPC_THR_MIN`: minimum collective thrust in flight (fraction). Default 0.12.
    pub mpc_thr_min: f64,
    /// `MPC_THR_MAX`: maximum collective thrust (fraction). Default 1.
    pub mpc_thr_max: f64,
    /// `MC_ROLL_P`: roll attitude gain (1/s). Default 6.5.
    pub mc_roll_p: f64,
    /// `MC_PITCH_P`: pitch attitude gain (1/s). Default 6.5.
    pub mc_pitch_p: f64,
    /// `MC_YAW_P`: yaw attitude gain (1/s). Default 2.8.
    pub mc_yaw_p: f64,
    /// `MC_YAW_WEIGHT`: weight of yaw against roll/pitch in the attitude error. Default 0.4.
    pub mc_yaw_weight: f64,
    /// `MC_ROLLRATE_MAX` (°/s). Default 220.
    pub mc_rollrate_max: f64,
    /// `MC_PITCHRATE_MAX` (°/s). Default 220.
    pub mc_pitchrate_max: f64,
    /// `MC_YAWRATE_MAX` (°/s). Default 200.
    pub mc_yawrate_max: f64,
    /// `MC_ROLLRATE_P`. Default 0.15.
    pub mc_rollrate_p: f64,
    /// `MC_ROLLRATE_I`. Default 0.2.
    pub mc_rollrate_i: f64,
    /// `MC_ROLLRATE_D`. Default 0.003.
    pub mc_rollrate_d: f64,
    /// `MC_PITCHRATE_P`. Default 0.15.
    pub mc_pitchrate_p: f64,
    /// `MC_PITCHRATE_I`. Default 0.2.
    pub mc_pitchrate_i: f64,
    /// `MC_PITCHRATE_D`. Default 0.003.
    pub mc_pitchrate_d: f64,
    /// `MC_YAWRATE_P`. Default 0.2.
    pub mc_yawrate_p: f64,
    /// `MC_YAWRATE_I`. Default 0.1.
    pub mc_yawrate_i: f64,
    /// `MC_YAW_TQ_CUTOFF`: cut-off of the first-order low-pass PX4's `MulticopterRateControl` applies
    /// to the yaw torque setpoint after the rate PID ("reduces vibrations by lowering high frequency
    /// torque caused by rotor acceleration") (Hz); 0 disables it. Default 2.
    pub mc_yaw_tq_cutoff: f64,
    /// `NAV_ACC_RAD`: acceptance radius of a waypoint (m). Default 10. Reported through
    /// [`super::SimVehicle::target_reached`]; a reposition target is always flown to a stop.
    pub nav_acc_rad: f64,
    /// `LNDMC_Z_VEL_MAX`: vertical speed below which the land detector sees no vertical motion
    /// (m/s). Default 0.5.
    pub lndmc_z_vel_max: f64,
    /// `LNDMC_XY_VEL_MAX`: horizontal speed below which the land detector sees no horizontal motion
    /// (m/s). Default 1.5.
    pub lndmc_xy_vel_max: f64,
    /// `LNDMC_TRIG_TIME`: land detector trigger time (s); each of its three stages takes a third.
    /// Default 1.
    pub lndmc_trig_time: f64,
    /// `COM_DISARM_LAND`: delay from landed to auto-disarm (s). Default 2.
    pub com_disarm_land: f64,
    /// `COM_DISARM_PRFLT`: delay from arming to auto-disarm when no takeoff follows (s). Default 10.
    pub com_disarm_prflt: f64,
}

impl Default for Px4Params {
    fn default() -> Self {
        Self {
            mpc_xy_cruise: 5.0,
            mpc_xy_vel_max: 12.0,
            mpc_acc_hor: 3.0,
            mpc_acc_up_max: 4.0,
            mpc_acc_down_max: 3.0,
            mpc_jerk_auto: 4.0,
            mpc_z_v_auto_up: 3.0,
            mpc_z_v_auto_dn: 1.5,
            mpc_z_vel_max_up: 3.0,
            mpc_z_vel_max_dn: 1.5,
            mpc_land_speed: 0.7,
            mpc_land_alt1: 10.0,
            mpc_land_alt2: 5.0,
            mpc_tko_speed: 1.5,
            mpc_xy_p: 0.95,
            mpc_z_p: 1.0,
            mpc_xy_vel_p_acc: 1.8,
            mpc_xy_vel_i_acc: 0.4,
            mpc_xy_vel_d_acc: 0.2,
            mpc_z_vel_p_acc: 4.0,
            mpc_z_vel_i_acc: 2.0,
            mpc_z_vel_d_acc: 0.0,
            mpc_veld_lp: 5.0,
            mpc_xy_traj_p: 0.5,
            mpc_yawrauto_max: 45.0,
            mpc_yawrauto_acc: 60.0,
            mpc_tiltmax_air: 45.0,
            mpc_thr_min: 0.12,
            mpc_thr_max: 1.0,
            mc_roll_p: 6.5,
            mc_pitch_p: 6.5,
            mc_yaw_p: 2.8,
            mc_yaw_weight: 0.4,
            mc_rollrate_max: 220.0,
            mc_pitchrate_max: 220.0,
            mc_yawrate_max: 200.0,
            mc_rollrate_p: 0.15,
            mc_rollrate_i: 0.2,
            mc_rollrate_d: 0.003,
            mc_pitchrate_p: 0.15,
            mc_pitchrate_i: 0.2,
            mc_pitchrate_d: 0.003,
            mc_yawrate_p: 0.2,
            mc_yawrate_i: 0.1,
            mc_yaw_tq_cutoff: 2.0,
            nav_acc_rad: 10.0,
            lndmc_z_vel_max: 0.5,
            lndmc_xy_vel_max: 1.5,
            lndmc_trig_time: 1.0,
            com_disarm_land: 2.0,
            com_disarm_prflt: 10.0,
        }
    }
}

/// Where the simulated world is on Earth and where the vehicle starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HomeConfig {
    /// Latitude of the NED origin (the helipad centre, on the ground), degrees. Default 40.33
    /// (the paper's Madrid area).
    pub lat_deg: f64,
    /// Longitude of the NED origin, degrees. Default −3.77.
    pub lon_deg: f64,
    /// Ellipsoidal altitude of the ground at the NED origin (m). Default 650.
    pub alt_m: f64,
    /// Where the vehicle rests at start, North/East of the NED origin (m). Default [0, 0].
    pub start_ne_m: [f64; 2],
    /// Initial heading (degrees from North, clockwise). Default 0.
    pub start_yaw_deg: f64,
}

impl Default for HomeConfig {
    fn default() -> Self {
        Self { lat_deg: 40.33, lon_deg: -3.77, alt_m: 650.0, start_ne_m: [0.0, 0.0], start_yaw_deg: 0.0 }
    }
}

/// Everything that defines a simulated vehicle (TOML: `[airframe]`, `[px4]`, `[wind]`, `[nav]`,
/// `[home]`, and the rates at top level).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Rigid-body step rate (Hz); the attitude and rate controllers run at this rate too.
    /// Default 500 (≥ 250 required).
    pub physics_rate_hz: f64,
    /// Position controller / trajectory / estimator output rate (Hz); must divide the physics
    /// rate. Default 100.
    pub control_rate_hz: f64,
    /// The airframe.
    pub airframe: Airframe,
    /// PX4 parameters.
    pub px4: Px4Params,
    /// Wind and gusts.
    pub wind: WindConfig,
    /// Navigation estimate errors.
    pub nav: NavErrorConfig,
    /// Home and start.
    pub home: HomeConfig,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 500.0,
            control_rate_hz: 100.0,
            airframe: Airframe::default(),
            px4: Px4Params::default(),
            wind: WindConfig::default(),
            nav: NavErrorConfig::default(),
            home: HomeConfig::default(),
        }
    }
}

/// Checks `lo ≤ v ≤ hi` and finiteness, naming the field on failure.
pub(crate) fn check_range(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), VehicleError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(VehicleError::InvalidParameter { field, value: v, expected: format!("finite, in [{lo}, {hi}]") });
    }
    Ok(())
}

impl VehicleConfig {
    /// Physics steps per control step.
    pub fn physics_per_control(&self) -> u32 {
        (self.physics_rate_hz / self.control_rate_hz).round() as u32
    }

    /// Checks every value; the error names the first offending field.
    pub fn validate(&self) -> Result<(), VehicleError> {
        check_range("physics_rate_hz", self.physics_rate_hz, 250.0, 10_000.0)?;
        check_range("control_rate_hz", self.control_rate_hz, 10.0, self.physics_rate_hz)?;
        let ratio = self.physics_rate_hz / self.control_rate_hz;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return Err(VehicleError::InvalidParameter {
                field: "control_rate_hz",
                value: self.control_rate_hz,
                expected: format!("a divisor of physics_rate_hz = {}", self.physics_rate_hz),
            });
        }
        let a = &self.airframe;
        check_range("airframe.mass_kg", a.mass_kg, 0.05, 100.0)?;
        for (i, name) in
            ["airframe.inertia_kgm2[0]", "airframe.inertia_kgm2[1]", "airframe.inertia_kgm2[2]"].into_iter().enumerate()
        {
            check_range(name, a.inertia_kgm2[i], 1e-5, 100.0)?;
        }
        check_range("airframe.arm_x_m", a.arm_x_m, 0.01, 5.0)?;
        check_range("airframe.arm_y_m", a.arm_y_m, 0.01, 5.0)?;
        check_range("airframe.max_thrust_per_motor_n", a.max_thrust_per_motor_n, 0.01, 1000.0)?;
        check_range("airframe.yaw_torque_coeff_m", a.yaw_torque_coeff_m, 1e-4, 1.0)?;
        check_range("airframe.motor_tau_up_s", a.motor_tau_up_s, 1e-4, 1.0)?;
        check_range("airframe.motor_tau_down_s", a.motor_tau_down_s, 1e-4, 1.0)?;
        check_range("airframe.idle_thrust_frac", a.idle_thrust_frac, 0.0, 0.3)?;
        check_range("airframe.drag_linear_n_per_mps", a.drag_linear_n_per_mps, 0.0, 100.0)?;
        check_range("airframe.drag_quadratic_n_per_mps2", a.drag_quadratic_n_per_mps2, 0.0, 100.0)?;
        check_range("airframe.drag_rotational_nm_per_radps", a.drag_rotational_nm_per_radps, 0.0, 10.0)?;
        check_range("airframe.gear_height_m", a.gear_height_m, 0.0, 2.0)?;
        check_range("airframe.ground_friction", a.ground_friction, 0.0, 2.0)?;
        let hover = a.hover_thrust_frac();
        if hover >= 0.9 {
            return Err(VehicleError::InvalidParameter {
                field: "airframe.max_thrust_per_motor_n",
                value: a.max_thrust_per_motor_n,
                expected: format!("enough thrust to hover with margin (hover thrust would be {:.0} %)", hover * 100.0),
            });
        }
        let p = &self.px4;
        check_range("px4.MPC_XY_CRUISE", p.mpc_xy_cruise, 0.1, p.mpc_xy_vel_max)?;
        check_range("px4.MPC_XY_VEL_MAX", p.mpc_xy_vel_max, 0.1, 30.0)?;
        check_range("px4.MPC_ACC_HOR", p.mpc_acc_hor, 0.1, 15.0)?;
        check_range("px4.MPC_ACC_UP_MAX", p.mpc_acc_up_max, 0.1, 15.0)?;
        check_range("px4.MPC_ACC_DOWN_MAX", p.mpc_acc_down_max, 0.1, 15.0)?;
        check_range("px4.MPC_JERK_AUTO", p.mpc_jerk_auto, 0.1, 80.0)?;
        check_range("px4.MPC_Z_V_AUTO_UP", p.mpc_z_v_auto_up, 0.1, p.mpc_z_vel_max_up)?;
        check_range("px4.MPC_Z_V_AUTO_DN", p.mpc_z_v_auto_dn, 0.1, p.mpc_z_vel_max_dn)?;
        check_range("px4.MPC_Z_VEL_MAX_UP", p.mpc_z_vel_max_up, 0.1, 8.0)?;
        check_range("px4.MPC_Z_VEL_MAX_DN", p.mpc_z_vel_max_dn, 0.1, 4.0)?;
        check_range("px4.MPC_LAND_SPEED", p.mpc_land_speed, 0.1, p.mpc_z_vel_max_dn)?;
        check_range("px4.MPC_LAND_ALT2", p.mpc_land_alt2, 0.0, 150.0)?;
        check_range("px4.MPC_LAND_ALT1", p.mpc_land_alt1, p.mpc_land_alt2, 150.0)?;
        check_range("px4.MPC_TKO_SPEED", p.mpc_tko_speed, 0.1, p.mpc_z_vel_max_up)?;
        check_range("px4.MPC_XY_P", p.mpc_xy_p, 0.0, 2.0)?;
        check_range("px4.MPC_Z_P", p.mpc_z_p, 0.0, 1.5)?;
        check_range("px4.MPC_XY_VEL_P_ACC", p.mpc_xy_vel_p_acc, 1.2, 5.0)?;
        check_range("px4.MPC_XY_VEL_I_ACC", p.mpc_xy_vel_i_acc, 0.0, 60.0)?;
        check_range("px4.MPC_XY_VEL_D_ACC", p.mpc_xy_vel_d_acc, 0.0, 2.0)?;
        check_range("px4.MPC_Z_VEL_P_ACC", p.mpc_z_vel_p_acc, 2.0, 15.0)?;
        check_range("px4.MPC_Z_VEL_I_ACC", p.mpc_z_vel_i_acc, 0.2, 3.0)?;
        check_range("px4.MPC_Z_VEL_D_ACC", p.mpc_z_vel_d_acc, 0.0, 2.0)?;
        check_range("px4.MPC_VELD_LP", p.mpc_veld_lp, 0.5, 10.0)?;
        check_range("px4.MPC_XY_TRAJ_P", p.mpc_xy_traj_p, 0.1, 1.0)?;
        check_range("px4.MPC_YAWRAUTO_MAX", p.mpc_yawrauto_max, 5.0, 360.0)?;
        check_range("px4.MPC_YAWRAUTO_ACC", p.mpc_yawrauto_acc, 5.0, 1800.0)?;
        check_range("px4.MPC_TILTMAX_AIR", p.mpc_tiltmax_air, 20.0, 89.0)?;
        check_range("px4.MPC_THR_MIN", p.mpc_thr_min, 0.05, 0.5)?;
        check_range("px4.MPC_THR_MAX", p.mpc_thr_max, hover, 1.0)?;
        check_range("px4.MC_ROLL_P", p.mc_roll_p, 0.0, 12.0)?;
        check_range("px4.MC_PITCH_P", p.mc_pitch_p, 0.0, 12.0)?;
        check_range("px4.MC_YAW_P", p.mc_yaw_p, 0.0, 5.0)?;
        check_range("px4.MC_YAW_WEIGHT", p.mc_yaw_weight, 0.0, 1.0)?;
        check_range("px4.MC_ROLLRATE_MAX", p.mc_rollrate_max, 0.0, 1800.0)?;
        check_range("px4.MC_PITCHRATE_MAX", p.mc_pitchrate_max, 0.0, 1800.0)?;
        check_range("px4.MC_YAWRATE_MAX", p.mc_yawrate_max, 0.0, 1800.0)?;
        check_range("px4.MC_ROLLRATE_P", p.mc_rollrate_p, 0.01, 0.5)?;
        check_range("px4.MC_ROLLRATE_I", p.mc_rollrate_i, 0.0, 10.0)?;
        check_range("px4.MC_ROLLRATE_D", p.mc_rollrate_d, 0.0, 0.01)?;
        check_range("px4.MC_PITCHRATE_P", p.mc_pitchrate_p, 0.01, 0.6)?;
        check_range("px4.MC_PITCHRATE_I", p.mc_pitchrate_i, 0.0, 10.0)?;
        check_range("px4.MC_PITCHRATE_D", p.mc_pitchrate_d, 0.0, 0.01)?;
        check_range("px4.MC_YAWRATE_P", p.mc_yawrate_p, 0.0, 0.6)?;
        check_range("px4.MC_YAWRATE_I", p.mc_yawrate_i, 0.0, 10.0)?;
        check_range("px4.MC_YAW_TQ_CUTOFF", p.mc_yaw_tq_cutoff, 0.0, 10.0)?;
        check_range("px4.NAV_ACC_RAD", p.nav_acc_rad, 0.05, 200.0)?;
        check_range("px4.LNDMC_Z_VEL_MAX", p.lndmc_z_vel_max, 0.1, 10.0)?;
        check_range("px4.LNDMC_XY_VEL_MAX", p.lndmc_xy_vel_max, 0.1, 10.0)?;
        check_range("px4.LNDMC_TRIG_TIME", p.lndmc_trig_time, 0.1, 10.0)?;
        check_range("px4.COM_DISARM_LAND", p.com_disarm_land, 0.0, 20.0)?;
        check_range("px4.COM_DISARM_PRFLT", p.com_disarm_prflt, 0.0, 1000.0)?;
        self.wind.validate()?;
        self.nav.validate()?;
        let h = &self.home;
        check_range("home.lat_deg", h.lat_deg, -89.0, 89.0)?;
        check_range("home.lon_deg", h.lon_deg, -180.0, 180.0)?;
        check_range("home.alt_m", h.alt_m, -500.0, 9000.0)?;
        check_range("home.start_ne_m[0]", h.start_ne_m[0], -10_000.0, 10_000.0)?;
        check_range("home.start_ne_m[1]", h.start_ne_m[1], -10_000.0, 10_000.0)?;
        check_range("home.start_yaw_deg", h.start_yaw_deg, -360.0, 360.0)?;
        Ok(())
    }
}
