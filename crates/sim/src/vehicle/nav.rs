//! Errors of the navigation estimate: what an EKF2 fusing GPS, barometer, IMU and magnetometer
//! reports instead of the truth.
//!
//! The estimate is `truth + error`, with every error source a named parameter:
//! - **GPS horizontal position**: a first-order Gauss–Markov random walk per axis (stationary σ
//!   `gps_h_walk_sigma_m`, correlation time `gps_h_walk_tau_s`) — the slowly wandering fix of a
//!   single-frequency receiver — plus white noise `gps_h_noise_m` and a fixed offset
//!   `gps_bias_ne_m`. AirSim's default GPS reports EPH 0.1 m at full convergence (AirSim
//!   `GpsSimpleParams::eph_final`); an EKF2 on a real receiver wanders by decimetres over tens of
//!   seconds, which is what the defaults model.
//! - **Height** (EKF2 uses the barometer as height reference by default, `EKF2_HGT_REF` = baro):
//!   a constant bias drawn per flight (σ `baro_bias_sigma_m`), a Gauss–Markov drift and white noise.
//! - **Velocity**: white noise `vel_noise_mps` per axis.
//! - **Attitude**: roll/pitch Gauss–Markov errors plus white noise; the heading has a
//!   magnetometer bias: a fixed `heading_bias_deg` plus one drawn per flight
//!   (σ `heading_bias_sigma_deg`).
//! - **Latency**: the estimate reported through the seam is `latency_s` old (telemetry delay);
//!   the flight stack itself controls on the current estimate (EKF2's output predictor).
//!
//! Each source draws from its own [`Rng`] stream derived from the flight seed, so switching one
//! source off does not change the others.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use touchdown_core::euler::EulerZyx;
use touchdown_core::rng::Rng;

use super::VehicleError;
use super::params::check_range;

/// Parameters of the navigation errors (TOML section `[nav]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavErrorConfig {
    /// Stationary standard deviation of the GPS horizontal random walk, per axis (m). Default 0.3.
    pub gps_h_walk_sigma_m: f64,
    /// Correlation time of the GPS horizontal random walk (s). Default 60.
    pub gps_h_walk_tau_s: f64,
    /// White noise on the horizontal position, per axis and per estimator sample (m). Default 0.03.
    pub gps_h_noise_m: f64,
    /// Fixed horizontal position offset North/East (m). Default [0, 0].
    pub gps_bias_ne_m: [f64; 2],
    /// Standard deviation of the constant barometric height bias drawn per flight (m). Default 0.3.
    pub baro_bias_sigma_m: f64,
    /// Stationary standard deviation of the barometric height drift (m). Default 0.2.
    pub baro_walk_sigma_m: f64,
    /// Correlation time of the barometric height drift (s). Default 30.
    pub baro_walk_tau_s: f64,
    /// White noise on the height, per estimator sample (m). Default 0.03.
    pub baro_noise_m: f64,
    /// White noise on each velocity component, per estimator sample (m/s). Default 0.02.
    pub vel_noise_mps: f64,
    /// Stationary standard deviation of the roll and pitch estimate errors (degrees). Default 0.2.
    pub att_walk_sigma_deg: f64,
    /// Correlation time of the roll and pitch errors (s). Default 10.
    pub att_walk_tau_s: f64,
    /// White noise on roll, pitch and yaw, per estimator sample (degrees). Default 0.02.
    pub att_noise_deg: f64,
    /// Fixed magnetometer heading bias (degrees, estimate − truth). Default 0.
    pub heading_bias_deg: f64,
    /// Standard deviation of the heading bias drawn per flight (degrees). Default 1.0.
    pub heading_bias_sigma_deg: f64,
    /// Age of the estimate reported through the autopilot seam (s). Default 0.02.
    pub latency_s: f64,
}

impl Default for NavErrorConfig {
    fn default() -> Self {
        Self {
            gps_h_walk_sigma_m: 0.3,
            gps_h_walk_tau_s: 60.0,
            gps_h_noise_m: 0.03,
            gps_bias_ne_m: [0.0, 0.0],
            baro_bias_sigma_m: 0.3,
            baro_walk_sigma_m: 0.2,
            baro_walk_tau_s: 30.0,
            baro_noise_m: 0.03,
            vel_noise_mps: 0.02,
            att_walk_sigma_deg: 0.2,
            att_walk_tau_s: 10.0,
            att_noise_deg: 0.02,
            heading_bias_deg: 0.0,
            heading_bias_sigma_deg: 1.0,
            latency_s: 0.02,
        }
    }
}

impl NavErrorConfig {
    /// A perfect estimate (every error zero, no latency): for tests that isolate the dynamics.
    pub fn perfect() -> Self {
        Self {
            gps_h_walk_sigma_m: 0.0,
            gps_h_noise_m: 0.0,
            baro_bias_sigma_m: 0.0,
            baro_walk_sigma_m: 0.0,
            baro_noise_m: 0.0,
            vel_noise_mps: 0.0,
            att_walk_sigma_deg: 0.0,
            att_noise_deg: 0.0,
            heading_bias_sigma_deg: 0.0,
            latency_s: 0.0,
            ..Self::default()
        }
    }

    /// A bound (m) that the horizontal estimate error stays within with overwhelming probability
    /// (per axis: 4σ of the walk, 4σ of the white noise, plus the fixed offset).
    pub fn horizontal_error_bound_m(&self) -> f64 {
        let per_axis = 4.0 * (self.gps_h_walk_sigma_m.powi(2) + self.gps_h_noise_m.powi(2)).sqrt();
        per_axis * std::f64::consts::SQRT_2 + self.gps_bias_ne_m[0].hypot(self.gps_bias_ne_m[1])
    }

    pub(crate) fn validate(&self) -> Result<(), VehicleError> {
        check_range("nav.gps_h_walk_sigma_m", self.gps_h_walk_sigma_m, 0.0, 100.0)?;
        check_range("nav.gps_h_walk_tau_s", self.gps_h_walk_tau_s, 0.1, 1e6)?;
        check_range("nav.gps_h_noise_m", self.gps_h_noise_m, 0.0, 10.0)?;
        check_range("nav.gps_bias_ne_m[0]", self.gps_bias_ne_m[0], -1000.0, 1000.0)?;
        check_range("nav.gps_bias_ne_m[1]", self.gps_bias_ne_m[1], -1000.0, 1000.0)?;
        check_range("nav.baro_bias_sigma_m", self.baro_bias_sigma_m, 0.0, 100.0)?;
        check_range("nav.baro_walk_sigma_m", self.baro_walk_sigma_m, 0.0, 100.0)?;
        check_range("nav.baro_walk_tau_s", self.baro_walk_tau_s, 0.1, 1e6)?;
        check_range("nav.baro_noise_m", self.baro_noise_m, 0.0, 10.0)?;
        check_range("nav.vel_noise_mps", self.vel_noise_mps, 0.0, 10.0)?;
        check_range("nav.att_walk_sigma_deg", self.att_walk_sigma_deg, 0.0, 20.0)?;
        check_range("nav.att_walk_tau_s", self.att_walk_tau_s, 0.1, 1e6)?;
        check_range("nav.att_noise_deg", self.att_noise_deg, 0.0, 10.0)?;
        check_range("nav.heading_bias_deg", self.heading_bias_deg, -180.0, 180.0)?;
        check_range("nav.heading_bias_sigma_deg", self.heading_bias_sigma_deg, 0.0, 90.0)?;
        check_range("nav.latency_s", self.latency_s, 0.0, 2.0)?;
        Ok(())
    }
}

/// A first-order Gauss–Markov process `x' = −x/τ + w`, discretised exactly so that its
/// stationary standard deviation is `sigma` whatever the step.
#[derive(Clone, Debug)]
pub struct GaussMarkov {
    sigma: f64,
    tau_s: f64,
    x: f64,
}

impl GaussMarkov {
    /// A process started from its stationary distribution.
    pub fn new(sigma: f64, tau_s: f64, rng: &mut Rng) -> Self {
        Self { sigma, tau_s, x: sigma * rng.normal() }
    }
    /// Advances by `dt_s` and returns the new value.
    pub fn step(&mut self, dt_s: f64, rng: &mut Rng) -> f64 {
        if self.sigma > 0.0 {
            let phi = (-dt_s / self.tau_s).exp();
            self.x = phi * self.x + self.sigma * (1.0 - phi * phi).sqrt() * rng.normal();
        }
        self.x
    }
    /// The current value.
    pub fn value(&self) -> f64 {
        self.x
    }
}

/// Stream indices of the error sources (derived from the flight seed).
pub(crate) mod stream {
    pub const GPS: u64 = 1;
    pub const BARO: u64 = 2;
    pub const VEL: u64 = 3;
    pub const ATT: u64 = 4;
    pub const HEADING: u64 = 5;
}

/// The current errors of every source.
#[derive(Clone, Debug)]
pub struct NavErrors {
    config: NavErrorConfig,
    gps_rng: Rng,
    baro_rng: Rng,
    vel_rng: Rng,
    att_rng: Rng,
    gps_n: GaussMarkov,
    gps_e: GaussMarkov,
    baro_walk: GaussMarkov,
    baro_bias_m: f64,
    roll: GaussMarkov,
    pitch: GaussMarkov,
    heading_bias_rad: f64,
    /// Current total errors (estimate − truth).
    pos_err_ned_m: Vector3<f64>,
    vel_err_ned_mps: Vector3<f64>,
    att_err: EulerZyx,
}

impl NavErrors {
    /// Errors for the flight with `seed`.
    pub fn new(config: NavErrorConfig, seed: u64) -> Self {
        let mut gps_rng = Rng::derive(seed, stream::GPS);
        let mut baro_rng = Rng::derive(seed, stream::BARO);
        let vel_rng = Rng::derive(seed, stream::VEL);
        let mut att_rng = Rng::derive(seed, stream::ATT);
        let mut heading_rng = Rng::derive(seed, stream::HEADING);
        let gps_n = GaussMarkov::new(config.gps_h_walk_sigma_m, config.gps_h_walk_tau_s, &mut gps_rng);
        let gps_e = GaussMarkov::new(config.gps_h_walk_sigma_m, config.gps_h_walk_tau_s, &mut gps_rng);
        let baro_bias_m = config.baro_bias_sigma_m * baro_rng.normal();
        let baro_walk = GaussMarkov::new(config.baro_walk_sigma_m, config.baro_walk_tau_s, &mut baro_rng);
        let att_sigma = config.att_walk_sigma_deg.to_radians();
        let roll = GaussMarkov::new(att_sigma, config.att_walk_tau_s, &mut att_rng);
        let pitch = GaussMarkov::new(att_sigma, config.att_walk_tau_s, &mut att_rng);
        let heading_bias_rad =
            (config.heading_bias_deg + config.heading_bias_sigma_deg * heading_rng.normal()).to_radians();
        let mut s = Self {
            config,
            gps_rng,
            baro_rng,
            vel_rng,
            att_rng,
            gps_n,
            gps_e,
            baro_walk,
            baro_bias_m,
            roll,
            pitch,
            heading_bias_rad,
            pos_err_ned_m: Vector3::zeros(),
            vel_err_ned_mps: Vector3::zeros(),
            att_err: EulerZyx::default(),
        };
        s.refresh_white();
        s
    }

    /// Advances every error by `dt_s` (call once per estimator sample).
    pub fn step(&mut self, dt_s: f64) {
        self.gps_n.step(dt_s, &mut self.gps_rng);
        self.gps_e.step(dt_s, &mut self.gps_rng);
        self.baro_walk.step(dt_s, &mut self.baro_rng);
        self.roll.step(dt_s, &mut self.att_rng);
        self.pitch.step(dt_s, &mut self.att_rng);
        self.refresh_white();
    }

    fn refresh_white(&mut self) {
        let c = &self.config;
        let white = |rng: &mut Rng, sigma: f64| if sigma > 0.0 { sigma * rng.normal() } else { 0.0 };
        let n = c.gps_bias_ne_m[0] + self.gps_n.value() + white(&mut self.gps_rng, c.gps_h_noise_m);
        let e = c.gps_bias_ne_m[1] + self.gps_e.value() + white(&mut self.gps_rng, c.gps_h_noise_m);
        // the height error is positive up for a barometer reading high: D error = −height error
        let h = self.baro_bias_m + self.baro_walk.value() + white(&mut self.baro_rng, c.baro_noise_m);
        self.pos_err_ned_m = Vector3::new(n, e, -h);
        self.vel_err_ned_mps = Vector3::new(
            white(&mut self.vel_rng, c.vel_noise_mps),
            white(&mut self.vel_rng, c.vel_noise_mps),
            white(&mut self.vel_rng, c.vel_noise_mps),
        );
        let a = c.att_noise_deg.to_radians();
        self.att_err = EulerZyx::new(
            self.roll.value() + white(&mut self.att_rng, a),
            self.pitch.value() + white(&mut self.att_rng, a),
            self.heading_bias_rad + white(&mut self.att_rng, a),
        );
    }

    /// Position error (estimate − truth) in NED (m).
    pub fn position_error_ned_m(&self) -> Vector3<f64> {
        self.pos_err_ned_m
    }
    /// Velocity error (estimate − truth) in NED (m/s).
    pub fn velocity_error_ned_mps(&self) -> Vector3<f64> {
        self.vel_err_ned_mps
    }
    /// Attitude error as Euler angles of the rotation `R_est · R_trueᵀ`, applied on the NED side:
    /// roll/pitch tilt the estimated vertical, yaw is the heading error.
    pub fn attitude_error(&self) -> EulerZyx {
        self.att_err
    }
    /// The heading bias of this flight (rad).
    pub fn heading_bias_rad(&self) -> f64 {
        self.heading_bias_rad
    }
    /// The estimated attitude for a true body→NED rotation.
    pub fn estimated_attitude(&self, ned_from_body_true: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        self.att_err.quaternion() * ned_from_body_true
    }
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn gauss_markov_is_stationary_at_sigma() {
        let mut rng = Rng::new(9);
        let mut gm = GaussMarkov::new(0.5, 2.0, &mut rng);
        let n = 200_000;
        let mut sum_sq = 0.0;
        for _ in 0..n {
            let x = gm.step(0.1, &mut rng);
            sum_sq += x * x;
        }
        let s = (sum_sq / n as f64).sqrt();
        // 20 000 s / τ = 2 s → ≈ 5000 independent samples, relative SE of σ ≈ 1 %; allow 5 %.
        assert!((s - 0.5).abs() < 0.025, "σ {s}");
    }

    #[test]
    fn perfect_config_has_no_error() {
        let mut e = NavErrors::new(NavErrorConfig::perfect(), 5);
        for _ in 0..100 {
            e.step(0.01);
        }
        assert_eq!(e.position_error_ned_m(), Vector3::zeros());
        assert_eq!(e.velocity_error_ned_mps(), Vector3::zeros());
        assert_eq!(e.attitude_error(), EulerZyx::default());
    }

    #[test]
    fn fixed_biases_show_up() {
        let cfg = NavErrorConfig { gps_bias_ne_m: [1.0, -2.0], heading_bias_deg: 3.0, ..NavErrorConfig::perfect() };
        let e = NavErrors::new(cfg, 1);
        assert_eq!(e.position_error_ned_m(), Vector3::new(1.0, -2.0, 0.0));
        assert!((e.heading_bias_rad() - 3f64.to_radians()).abs() < 1e-15);
    }
}
