//! The simulated gimbal camera: true intrinsics and distortion, the mount through the frame chain
//! of `touchdown-core`, and the photometric and timing model (exposure, gamma, sensor noise,
//! motion blur, frame rate, latency).
//!
//! Defaults follow the paper's Table 1 (AirSim): 640 × 480 px, horizontal FOV 95°, zero
//! distortion (AirSim's default camera), target gamma 1.5, camera 0.1 m below the centre of
//! gravity looking straight down with the image top towards the nose.
//! [`SimCameraConfig::paper_table2`] gives the intrinsics the paper calibrated (Table 2).
//!
//! # Photometric model
//! The renderer produces scene radiance `L` in linear units where a perfectly white diffuse
//! surface under the scene's light has `L = 1`. The sensor integrates it over the pixel and the
//! exposure time (anti-aliasing and motion blur average in this linear domain), then
//! - signal electrons `e = exposure_scale · L · full_well_e` (clipped at the full well),
//! - shot noise (when `shot_noise`): Poisson, approximated by a normal of σ = √e electrons,
//! - read noise: normal of σ = `read_noise_e` electrons,
//! - normalised value `v = clamp(e / full_well_e, 0, 1)`,
//! - encoding `DN = round(255 · v^(1/gamma))`, i.e. `gamma` is the display gamma the image is
//!   encoded for, as Unreal's/AirSim's `TargetGamma` (1.5 in the paper). `gamma = 1` is linear.
//!   The curve is a 65 536-entry table over `v` (≤ 0.15 DN from the exact formula).
//!
//! Not modelled: depth of field (Table 1's focal distance 100 m, focal region 100 m, f/2.8 keep
//! the ground in focus at every height flown), vignetting, rolling shutter, colour.
//!
//! The normal samples are drawn as Irwin–Hall sums of four uniforms scaled to unit variance
//! (exact mean and variance, tails clipped at ±3.46 σ): a documented approximation that costs a
//! fraction of a Box–Muller sample per pixel.

use serde::{Deserialize, Serialize};
use touchdown_core::mount::{MountChain, MountConfig, MountError};
use touchdown_core::{Body, Camera, Pose};
use touchdown_vision::camera::CameraModel;

/// Largest accepted image side (px). Larger sizes are refused rather than allocating gigabytes.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Explicit pinhole intrinsics with OpenCV's 5-coefficient distortion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsConfig {
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px, OpenCV's convention: 0 = centre of the left-most pixel).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Distortion `[k1, k2, p1, p2, k3]` (OpenCV order). Default zero.
    #[serde(default)]
    pub dist: [f64; 5],
}

/// Configuration of the simulated camera (TOML `[camera]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimCameraConfig {
    /// Image width (px). Default 640 (Table 1).
    pub width_px: u32,
    /// Image height (px). Default 480 (Table 1).
    pub height_px: u32,
    /// Horizontal field of view (degrees), used when `intrinsics` is absent: square pixels,
    /// principal point at the image centre (`(w − 1)/2`), no distortion. Default 95 (Table 1).
    pub hfov_deg: f64,
    /// Explicit true intrinsics and distortion; overrides `hfov_deg`. Default none.
    pub intrinsics: Option<IntrinsicsConfig>,
    /// The mount (gimbal attitude and position on the body, socket misalignment). Default: the
    /// paper's mount, looking down, 0.1 m below the centre of gravity.
    pub mount: MountConfig,
    /// Exposure scale (dimensionless): multiplies the scene radiance before the sensor. 1.0 puts
    /// a white surface at 100 % of the full well. Default 0.95 (white just below clipping).
    pub exposure_scale: f64,
    /// Display gamma the image is encoded for (`DN = 255·v^(1/gamma)`). Default 1.5 (AirSim's
    /// `TargetGamma` in Table 1).
    pub gamma: f64,
    /// Full-well capacity (electrons at saturation): the scale of the noise. Default 10 000 e⁻
    /// (a small CMOS pixel: 1 % shot noise at saturation).
    pub full_well_e: f64,
    /// Photon shot noise on (σ = √e electrons). Default true.
    pub shot_noise: bool,
    /// Gaussian read noise σ (electrons). Default 10 e⁻ (0.1 % of the full well).
    pub read_noise_e: f64,
    /// Exposure time (s): the interval motion blur integrates over. Default 0.005 s.
    pub exposure_time_s: f64,
    /// Largest number of sub-frame renders averaged for motion blur (1 = no blur). The renderer
    /// uses only as many as the image motion during the exposure needs (sub-frames ≤ 0.25 px
    /// apart, see `Renderer::motion_blur_samples`): one for a hovering camera. Default 8.
    pub motion_blur_samples: u32,
    /// Frame rate (Hz). Default 20.
    pub frame_rate_hz: f64,
    /// Latency (s) between the image's exposure time and the navigation sample it is paired
    /// with: an image exposed at `t` is delivered with the nav state of `t + latency_s`
    /// (positive = the image is older than the nav sample). Default 0.
    pub latency_s: f64,
}

impl Default for SimCameraConfig {
    fn default() -> Self {
        Self {
            width_px: 640,
            height_px: 480,
            hfov_deg: 95.0,
            intrinsics: None,
            mount: MountConfig::default(),
            exposure_scale: 0.95,
            gamma: 1.5,
            full_well_e: 10_000.0,
            shot_noise: true,
            read_noise_e: 10.0,
            exposure_time_s: 0.005,
            motion_blur_samples: 8,
            frame_rate_hz: 20.0,
            latency_s: 0.0,
        }
    }
}

impl SimCameraConfig {
    /// The paper's calibrated intrinsics (Table 2): fx 293.35, fy 293.31, cx 319.64, cy 239.64
    /// (the table's "mm" are pixels), distortion {16.44, 35.89, 6.35, −6.35, 100.7} × 10⁻⁴.
    pub fn paper_table2() -> Self {
        Self {
            intrinsics: Some(IntrinsicsConfig {
                fx: 293.35,
                fy: 293.31,
                cx: 319.64,
                cy: 239.64,
                dist: [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4],
            }),
            ..Self::default()
        }
    }

    /// A noise-free camera (no shot or read noise), otherwise identical.
    pub fn without_noise(mut self) -> Self {
        self.shot_noise = false;
        self.read_noise_e = 0.0;
        self
    }
}

/// Why a camera configuration is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraConfigError {
    /// A field is NaN or infinite.
    #[error("camera configuration: `{field}` is not finite ({value})")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// Zero or absurd image size.
    #[error("camera image size {width_px}×{height_px} is invalid (each side must be 1..={MAX_IMAGE_SIDE_PX})")]
    BadSize {
        /// Width (px).
        width_px: u32,
        /// Height (px).
        height_px: u32,
    },
    /// The field of view is not in (0°, 180°): a pinhole camera cannot see 180° or more.
    #[error("horizontal field of view {hfov_deg}° must be in (0, 180) for a pinhole camera")]
    BadFov {
        /// The field of view given (degrees).
        hfov_deg: f64,
    },
    /// A parameter is outside its range.
    #[error("camera configuration: `{field}` = {value} is out of range ({expected})")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is expected.
        expected: &'static str,
    },
    /// The distortion folds over inside the image, so a pixel has no unique viewing ray.
    #[error("the distortion cannot be inverted at pixel ({u_px}, {v_px}): the lens model folds over inside the image")]
    DistortionNotInvertible {
        /// Pixel x (px).
        u_px: f64,
        /// Pixel y (px).
        v_px: f64,
    },
    /// The mount configuration is invalid.
    #[error(transparent)]
    Mount(#[from] MountError),
}

/// A validated simulated camera: the true model, the mount, and the sensor parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct SimCamera {
    model: CameraModel,
    body_from_camera: Pose<Body, Camera>,
    config: SimCameraConfig,
}

impl SimCamera {
    /// Validates a configuration and builds the camera.
    pub fn new(config: &SimCameraConfig) -> Result<Self, CameraConfigError> {
        let c = config;
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() { Ok(()) } else { Err(CameraConfigError::NotFinite { field, value }) }
        };
        finite("hfov_deg", c.hfov_deg)?;
        finite("exposure_scale", c.exposure_scale)?;
        finite("gamma", c.gamma)?;
        finite("full_well_e", c.full_well_e)?;
        finite("read_noise_e", c.read_noise_e)?;
        finite("exposure_time_s", c.exposure_time_s)?;
        finite("frame_rate_hz", c.frame_rate_hz)?;
        finite("latency_s", c.latency_s)?;
        if c.width_px == 0 || c.height_px == 0 || c.width_px > MAX_IMAGE_SIDE_PX || c.height_px > MAX_IMAGE_SIDE_PX {
            return Err(CameraConfigError::BadSize { width_px: c.width_px, height_px: c.height_px });
        }
        let range = |field: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok { Ok(()) } else { Err(CameraConfigError::OutOfRange { field, value, expected }) }
        };
        range("exposure_scale", c.exposure_scale, c.exposure_scale >= 0.0, ">= 0")?;
        range("gamma", c.gamma, c.gamma > 0.0, "> 0")?;
        range("full_well_e", c.full_well_e, c.full_well_e >= 1.0, ">= 1")?;
        range("read_noise_e", c.read_noise_e, c.read_noise_e >= 0.0, ">= 0")?;
        range("exposure_time_s", c.exposure_time_s, c.exposure_time_s >= 0.0, ">= 0")?;
        range("frame_rate_hz", c.frame_rate_hz, c.frame_rate_hz > 0.0, "> 0")?;
        range(
            "motion_blur_samples",
            c.motion_blur_samples as f64,
            (1..=256).contains(&c.motion_blur_samples),
            "1..=256",
        )?;
        let model = match &c.intrinsics {
            None => {
                if !(c.hfov_deg > 0.0 && c.hfov_deg < 180.0) {
                    return Err(CameraConfigError::BadFov { hfov_deg: c.hfov_deg });
                }
                CameraModel::from_hfov(c.width_px, c.height_px, c.hfov_deg.to_radians())
            }
            Some(k) => {
                for (field, v) in
                    [("intrinsics.fx", k.fx), ("intrinsics.fy", k.fy), ("intrinsics.cx", k.cx), ("intrinsics.cy", k.cy)]
                {
                    finite(field, v)?;
                }
                if let Some(&value) = k.dist.iter().find(|d| !d.is_finite()) {
                    return Err(CameraConfigError::NotFinite { field: "intrinsics.dist", value });
                }
                range("intrinsics.fx", k.fx, k.fx > 0.0, "> 0")?;
                range("intrinsics.fy", k.fy, k.fy > 0.0, "> 0")?;
                CameraModel {
                    fx: k.fx,
                    fy: k.fy,
                    cx: k.cx,
                    cy: k.cy,
                    dist: k.dist,
                    width: c.width_px,
                    height: c.height_px,
                }
            }
        };
        check_invertible(&model)?;
        let body_from_camera = MountChain::from_config(&c.mount)?.body_from_camera();
        Ok(Self { model, body_from_camera, config: c.clone() })
    }

    /// The true camera model (intrinsics, distortion, size).
    pub fn model(&self) -> &CameraModel {
        &self.model
    }
    /// {b} ← {c}: the whole mount chain.
    pub fn body_from_camera(&self) -> Pose<Body, Camera> {
        self.body_from_camera
    }
    /// The configuration the camera was built from.
    pub fn config(&self) -> &SimCameraConfig {
        &self.config
    }
    /// Time between frames (s).
    pub fn frame_period_s(&self) -> f64 {
        1.0 / self.config.frame_rate_hz
    }
    /// The time of the navigation sample paired with an image exposed at `image_time_s`.
    pub fn nav_time_for_image_s(&self, image_time_s: f64) -> f64 {
        image_time_s + self.config.latency_s
    }
    /// The normalised undistorted coordinates (X/Z, Y/Z) of the ray through pixel (u, v)
    /// ([`CameraModel::undistort_pixel`]); `None` if the distortion cannot be inverted there.
    pub fn undistort_px(&self, u_px: f64, v_px: f64) -> Option<(f64, f64)> {
        self.model.undistort_pixel([u_px, v_px]).ok().map(|[x, y]| (x, y))
    }
}

/// Checks on a 33 × 33 grid over the image (border included) that every pixel has a unique ray:
/// the undistortion converges on the unfolded branch and the distorted radius grows monotonically
/// along the ray from the centre, so the lens does not fold over inside the image.
fn check_invertible(m: &CameraModel) -> Result<(), CameraConfigError> {
    let (w, h) = (m.width as f64, m.height as f64);
    let steps = 32;
    for i in 0..=steps {
        for j in 0..=steps {
            let u = -0.5 + w * i as f64 / steps as f64;
            let v = -0.5 + h * j as f64 / steps as f64;
            let bad = CameraConfigError::DistortionNotInvertible { u_px: u, v_px: v };
            let [x, y] = m.undistort_pixel([u, v]).map_err(|_| bad.clone())?;
            // walk the ray from the centre: the distorted radius must grow monotonically
            let mut prev = 0.0;
            for s in 1..=16 {
                let f = s as f64 / 16.0;
                let (xd, yd) = m.distort_normalized(x * f, y * f);
                let r = (xd * xd + yd * yd).sqrt();
                if r < prev {
                    return Err(bad);
                }
                prev = r;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table1() {
        let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
        let m = cam.model();
        assert_eq!((m.width, m.height), (640, 480));
        let hfov = 2.0 * (320.0 / m.fx).atan();
        assert!((hfov.to_degrees() - 95.0).abs() < 1e-9);
        assert_eq!(cam.frame_period_s(), 0.05);
    }

    #[test]
    fn undistort_inverts_distort_table2() {
        let cam = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
        let m = *cam.model();
        for &(u, v) in &[(0.0, 0.0), (639.0, 479.0), (320.0, 10.0), (-0.5, 479.5), (100.0, 400.0)] {
            let (x, y) = cam.undistort_px(u, v).unwrap();
            let p = m.project(&[x, y, 1.0]).unwrap();
            assert!((p[0] - u).abs() < 1e-8 && (p[1] - v).abs() < 1e-8, "{u},{v} -> {p:?}");
        }
    }

    #[test]
    fn bad_configs_are_named() {
        let e = SimCamera::new(&SimCameraConfig { hfov_deg: 180.0, ..Default::default() }).unwrap_err();
        assert!(matches!(e, CameraConfigError::BadFov { .. }));
        let e = SimCamera::new(&SimCameraConfig { width_px: 0, ..Default::default() }).unwrap_err();
        assert!(matches!(e, CameraConfigError::BadSize { .. }));
        let e = SimCamera::new(&SimCameraConfig { gamma: f64::NAN, ..Default::default() }).unwrap_err();
        assert!(matches!(e, CameraConfigError::NotFinite { field: "gamma", .. }));
        let mut c = SimCameraConfig::paper_table2();
        if let Some(k) = c.intrinsics.as_mut() {
            k.dist[0] = -2.0; // strong barrel distortion folds over inside a 95° image
        }
        let e = SimCamera::new(&c).unwrap_err();
        assert!(matches!(e, CameraConfigError::DistortionNotInvertible { .. }), "{e:?}");
        let mut c = SimCameraConfig::default();
        c.mount.gimbal_position_m[1] = f64::INFINITY;
        assert!(matches!(SimCamera::new(&c).unwrap_err(), CameraConfigError::Mount(_)));
    }
}
