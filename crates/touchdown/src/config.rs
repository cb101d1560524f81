//! The TOML configuration of a simulated landing (`touchdown sim land --config F.toml`),
//! composed from the configuration types of the crates that own them:
//!
//! ```toml
//! seed = 1                       # optional; --seed overrides
//! [scene]                        # touchdown_sim::scene::SceneConfig (ground, helipad, light, ...)
//! [camera]                       # touchdown_sim::camera::SimCameraConfig (the TRUE camera and mount)
//! [vehicle]                      # touchdown_sim::vehicle::VehicleConfig (airframe, px4, wind, nav, home)
//! [landing]                      # this file's LandingSection
//! start_ned_m = [10.0, 10.0, -20.0]
//! [landing.estimator]            # touchdown_landing::estimator::EstimatorConfig (Lib, Id, MS, latency)
//! [landing.strategy]             # touchdown_landing::strategy::StrategyConfig (Algorithm 1)
//! [landing.baseline]             # touchdown_landing::baseline::BaselineConfig (GPS-only)
//! ```
//!
//! Every table has `deny_unknown_fields` and defaults for every field; an error names the file
//! and the offending key (toml's messages carry the key and its line).

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use touchdown_core::mount::MountConfig;
use touchdown_landing::baseline::BaselineConfig;
use touchdown_landing::estimator::EstimatorConfig;
use touchdown_landing::front::ArucoFront;
use touchdown_landing::strategy::StrategyConfig;
use touchdown_sim::camera::{IntrinsicsConfig, SimCameraConfig};
use touchdown_sim::scene::SceneConfig;
use touchdown_sim::vehicle::VehicleConfig;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::detect::DetectorParams;

/// The whole configuration of `sim land`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SimLandConfig {
    /// Seed of every random stream of the flight (scene texture, sensors, wind, nav errors).
    /// Default none (the CLI's `--seed`, default 1).
    pub seed: Option<u64>,
    /// The world.
    pub scene: SceneConfig,
    /// The true camera (intrinsics, distortion, mount, noise, rate, latency).
    pub camera: SimCameraConfig,
    /// The vehicle (airframe, PX4 parameters, wind, navigation errors, home).
    pub vehicle: VehicleConfig,
    /// The landing system.
    pub landing: LandingSection,
}

/// The landing system's side of the configuration: what the companion computer believes and does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandingSection {
    /// Where the landing starts (NED metres about the helipad): the vehicle takes off from its
    /// resting place, climbs to this altitude, flies there and settles before the landing system
    /// takes over. Default `[10, 10, -20]` (the paper's Sec. 4.3).
    pub start_ned_m: [f64; 3],
    /// Longest landing (s of simulated time from the first frame) before giving up. Default 300.
    pub max_duration_s: f64,
    /// The helipad context and the estimator timing.
    pub estimator: EstimatorConfig,
    /// Algorithm 1.
    pub strategy: StrategyConfig,
    /// The GPS-only baseline.
    pub baseline: BaselineConfig,
    /// The camera calibration the landing system believes. Default none: the true intrinsics
    /// (a perfect calibration).
    pub believed_intrinsics: Option<IntrinsicsConfig>,
    /// The mount the landing system believes. Default none: the true mount without its
    /// `socket_misalignment_deg` (a mounting error is, by definition, not known).
    pub believed_mount: Option<MountConfig>,
    /// The surveyed helipad position the GPS baseline flies to (NED m about the true pad centre).
    /// Default `[0, 0, 0]` (a perfect survey).
    pub surveyed_pad_ned_m: [f64; 3],
    /// Track the helipad (`estimator.marker_id`) in a window once seen: the camera is asked for
    /// the pixels around it only (sensor windowing), the whole image again after a frame without
    /// it (`touchdown_landing::front`, "Tracking window"). Changes the cost, not the result, while
    /// the pad moves less than the window's allowance between frames. Default true; false: every
    /// frame whole (the paper's behaviour).
    pub roi_tracking: bool,
}

impl Default for LandingSection {
    fn default() -> Self {
        Self {
            start_ned_m: [10.0, 10.0, -20.0],
            max_duration_s: 300.0,
            estimator: EstimatorConfig::default(),
            strategy: StrategyConfig::default(),
            baseline: BaselineConfig::default(),
            believed_intrinsics: None,
            believed_mount: None,
            surveyed_pad_ned_m: [0.0, 0.0, 0.0],
            roi_tracking: true,
        }
    }
}

impl SimLandConfig {
    /// Parses TOML text (`origin` names the source in errors).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let c: Self = toml::from_str(text).with_context(|| format!("invalid configuration {origin}"))?;
        c.validate().with_context(|| format!("invalid configuration {origin}"))?;
        Ok(c)
    }
    /// Reads a TOML file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }
    /// Checks the fields this module owns (the others are checked by their owners when the
    /// world and the landing system are built).
    pub fn validate(&self) -> Result<()> {
        let l = &self.landing;
        for (i, v) in l.start_ned_m.iter().enumerate() {
            if !v.is_finite() {
                bail!("`landing.start_ned_m[{i}]` is not finite ({v})");
            }
        }
        if -l.start_ned_m[2] < 2.0 || -l.start_ned_m[2] > 120.0 {
            bail!(
                "`landing.start_ned_m[2]` = {} m: the start must be 2 to 120 m above the pad (D negative)",
                l.start_ned_m[2]
            );
        }
        if !(l.max_duration_s.is_finite() && l.max_duration_s > 0.0) {
            bail!("`landing.max_duration_s` must be a positive number, got {}", l.max_duration_s);
        }
        for (i, v) in l.surveyed_pad_ned_m.iter().enumerate() {
            if !v.is_finite() {
                bail!("`landing.surveyed_pad_ned_m[{i}]` is not finite ({v})");
            }
        }
        l.strategy.validate().context("`landing.strategy`")?;
        Ok(())
    }
    /// The mount the landing system believes.
    pub fn believed_mount(&self) -> MountConfig {
        self.landing
            .believed_mount
            .clone()
            .unwrap_or(MountConfig { socket_misalignment_deg: [0.0; 3], ..self.camera.mount.clone() })
    }
    /// The camera configuration the landing system believes (the true one with the believed
    /// intrinsics, when given).
    pub fn believed_camera(&self) -> SimCameraConfig {
        let mut c = self.camera.clone();
        if let Some(i) = &self.landing.believed_intrinsics {
            c.intrinsics = Some(i.clone());
        }
        c
    }
    /// The landing system's vision front end: the estimator's dictionary and marker size, the
    /// default detector, `believed` (the camera model the landing system believes), the pose
    /// selection rule, and the tracking window on `estimator.marker_id` when `roi_tracking`.
    pub fn aruco_front(&self, believed: CameraModel) -> Result<ArucoFront> {
        let e = &self.landing.estimator;
        let front = ArucoFront::new(&e.dictionary, DetectorParams::default(), believed, e.marker_size_m)
            .and_then(|f| f.with_pose_selection(e.pose_selection))
            .context("landing.estimator")?;
        Ok(front.with_roi_tracking(self.landing.roi_tracking.then_some(e.marker_id)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_default_and_the_example_parses() {
        let c = SimLandConfig::from_toml_str("", "test").unwrap();
        assert_eq!(c, SimLandConfig::default());
        let example = include_str!("../../../examples/sim_land.toml");
        SimLandConfig::from_toml_str(example, "examples/sim_land.toml").unwrap();
    }

    #[test]
    fn errors_name_the_field() {
        let e = SimLandConfig::from_toml_str("[landing]\nstart_ned_m = [10.0, 10.0, 5.0]\n", "t").unwrap_err();
        assert!(format!("{e:#}").contains("start_ned_m"), "{e:#}");
        let e = SimLandConfig::from_toml_str("[landing.strategy]\nh0_mm = 2.0\n", "t").unwrap_err();
        assert!(format!("{e:#}").contains("h0_mm"), "{e:#}");
        let e = SimLandConfig::from_toml_str("[landing.strategy]\nh0_m = nan\n", "t").unwrap_err();
        assert!(format!("{e:#}").contains("h0_m"), "{e:#}");
        let e = SimLandConfig::from_toml_str("[camera]\nwidth = 640\n", "t").unwrap_err();
        assert!(format!("{e:#}").contains("width"), "{e:#}");
    }
}
