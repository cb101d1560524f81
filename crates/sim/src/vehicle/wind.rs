//! Wind: a constant mean wind plus Dryden turbulence (MIL-F-8785C, low-altitude model).
//!
//! Turbulence intensities and scale lengths follow MIL-F-8785C for altitudes below 1000 ft
//! (h in feet inside the formulas): `σ_w = 0.1·W20`, `σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4`,
//! `L_w = h`, `L_u = L_v = h / (0.177 + 0.000823 h)^1.2`, with `W20` the mean wind speed at 20 ft.
//! Each component is the output of Dryden's first-order (longitudinal) shaping filter
//! `H(s) = σ √(2L/(πV)) / (1 + (L/V) s)`, discretised exactly as a Gauss–Markov process with
//! correlation time `L/V` and standard deviation σ; using the first-order form for the lateral
//! and vertical components too is a simplification (the spec's lateral filter is second order;
//! the spectra agree at low frequency, which is what moves a multicopter). `V` is the airspeed of
//! the turbulence field relative to the vehicle, floored at [`WindConfig::min_airspeed_mps`] so
//! that a hovering vehicle still sees gusts with a finite correlation time.
//! The turbulence is expressed in the wind-aligned frame (u along the mean wind) and rotated to NED.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::rng::Rng;

use super::VehicleError;
use super::params::check_range;

const FT_PER_M: f64 = 1.0 / 0.3048;

/// Wind model parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Mean horizontal wind speed (m/s). Default 1.0 (a calm day).
    pub mean_speed_mps: f64,
    /// Direction the mean wind blows **from** (degrees from North, clockwise; meteorological
    /// convention). Default 270 (a westerly).
    pub from_deg: f64,
    /// Wind speed at 20 ft (6.1 m) that sets the Dryden intensities, `W20` (m/s). Default 2.0
    /// (σ_w = 0.2 m/s: light turbulence). 0 disables gusts.
    pub turbulence_w20_mps: f64,
    /// Floor of the airspeed used for the Dryden correlation times (m/s). Default 1.0.
    pub min_airspeed_mps: f64,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self { mean_speed_mps: 1.0, from_deg: 270.0, turbulence_w20_mps: 2.0, min_airspeed_mps: 1.0 }
    }
}

impl WindConfig {
    /// No wind, no gusts.
    pub fn calm() -> Self {
        Self { mean_speed_mps: 0.0, turbulence_w20_mps: 0.0, ..Self::default() }
    }

    pub(crate) fn validate(&self) -> Result<(), VehicleError> {
        check_range("wind.mean_speed_mps", self.mean_speed_mps, 0.0, 25.0)?;
        check_range("wind.from_deg", self.from_deg, -360.0, 360.0)?;
        check_range("wind.turbulence_w20_mps", self.turbulence_w20_mps, 0.0, 40.0)?;
        check_range("wind.min_airspeed_mps", self.min_airspeed_mps, 0.1, 20.0)?;
        Ok(())
    }

    /// The mean wind velocity in NED (m/s): the air moves **towards** `from_deg + 180°`.
    pub fn mean_ned_mps(&self) -> Vector3<f64> {
        let to = (self.from_deg + 180.0).to_radians();
        Vector3::new(self.mean_speed_mps * to.cos(), self.mean_speed_mps * to.sin(), 0.0)
    }
}

/// Dryden intensities (σ_u, σ_v, σ_w in m/s) and scale lengths (L_u, L_v, L_w in m) at a height
/// above ground (MIL-F-8785C low altitude; the height is floored at 10 ft as the spec does).
pub fn dryden_low_altitude(w20_mps: f64, height_m: f64) -> ([f64; 3], [f64; 3]) {
    let h_ft = (height_m * FT_PER_M).clamp(10.0, 1000.0);
    let k = 0.177 + 0.000823 * h_ft;
    let sigma_w = 0.1 * w20_mps;
    let sigma_uv = sigma_w / k.powf(0.4);
    let l_uv_ft = h_ft / k.powf(1.2);
    let l_w_ft = h_ft;
    ([sigma_uv, sigma_uv, sigma_w], [l_uv_ft / FT_PER_M, l_uv_ft / FT_PER_M, l_w_ft / FT_PER_M])
}

/// The wind state: mean plus the three Dryden components.
#[derive(Clone, Debug)]
pub struct Wind {
    config: WindConfig,
    mean_ned_mps: Vector3<f64>,
    /// Turbulence in the wind frame (u along the mean wind, v to its right, w down) (m/s).
    gust_uvw_mps: Vector3<f64>,
    rng: Rng,
}

impl Wind {
    /// A wind field with its own random stream.
    pub fn new(config: WindConfig, rng: Rng) -> Self {
        let mean_ned_mps = config.mean_ned_mps();
        Self { config, mean_ned_mps, gust_uvw_mps: Vector3::zeros(), rng }
    }

    /// Advances the turbulence by `dt_s` at `height_m` above ground for a vehicle moving at
    /// `v_ned_mps`, and returns the wind velocity in NED (m/s).
    pub fn step(&mut self, dt_s: f64, height_m: f64, v_ned_mps: &Vector3<f64>) -> Vector3<f64> {
        if self.config.turbulence_w20_mps > 0.0 {
            let (sigma, scale) = dryden_low_altitude(self.config.turbulence_w20_mps, height_m.max(0.0));
            let airspeed = (v_ned_mps - self.mean_ned_mps).norm().max(self.config.min_airspeed_mps);
            for i in 0..3 {
                let tau_s = scale[i] / airspeed;
                let phi = (-dt_s / tau_s).exp();
                let drive = sigma[i] * (1.0 - phi * phi).sqrt();
                self.gust_uvw_mps[i] = phi * self.gust_uvw_mps[i] + drive * self.rng.normal();
            }
        }
        self.current_ned_mps()
    }

    /// The current wind velocity in NED (m/s) without advancing it.
    pub fn current_ned_mps(&self) -> Vector3<f64> {
        let to = (self.config.from_deg + 180.0).to_radians();
        let (s, c) = to.sin_cos();
        let g = &self.gust_uvw_mps;
        // u along the wind direction, v to its right (clockwise seen from above), w down
        self.mean_ned_mps + Vector3::new(c * g.x - s * g.y, s * g.x + c * g.y, g.z)
    }
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn mean_wind_blows_away_from_its_direction() {
        let w = WindConfig { mean_speed_mps: 3.0, from_deg: 270.0, ..WindConfig::calm() };
        let v = w.mean_ned_mps();
        // from the West → towards the East
        assert!((v.y - 3.0).abs() < 1e-12 && v.x.abs() < 1e-12, "{v}");
    }

    #[test]
    fn gust_statistics_match_dryden_sigma() {
        let cfg = WindConfig { mean_speed_mps: 5.0, turbulence_w20_mps: 10.0, ..WindConfig::default() };
        let mut wind = Wind::new(cfg.clone(), Rng::new(3));
        let h = 20.0;
        let (sigma, scale) = dryden_low_altitude(cfg.turbulence_w20_mps, h);
        let v = Vector3::zeros();
        let dt = 0.01;
        let n = 400_000;
        let mut sum_sq_w = 0.0;
        let mut sum_sq_u = 0.0;
        for _ in 0..n {
            let w = wind.step(dt, h, &v);
            sum_sq_w += w.z * w.z;
            sum_sq_u += (w.y - 5.0).powi(2);
        }
        let sw = (sum_sq_w / n as f64).sqrt();
        let su = (sum_sq_u / n as f64).sqrt();
        // 4000 s of data; correlation times L/V = 4 s (w) and ~27 s (u): ~500 and ~75 independent
        // samples, so the relative standard error of σ is ≈ 1/√(2N) ≈ 3 % and 8 %; allow 4σ.
        assert!((sw / sigma[2] - 1.0).abs() < 0.12, "σ_w {sw} vs {}", sigma[2]);
        assert!((su / sigma[0] - 1.0).abs() < 0.33, "σ_u {su} vs {} (L_u {})", sigma[0], scale[0]);
    }
}
