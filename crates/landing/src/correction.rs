//! The cylindrical bias correction of Sec. 4.2 (Eq. 21–26) and its fit from static-hover data.
//!
//! # What is corrected
//! The correction works on the horizontal vector **from the helipad to the UAV** in NED (the
//! quantity the paper analyses in Sec. 4.2, Figs. 8–13), in the cylindrical coordinates of Eq. 22:
//! `r₀ = |(N, E)|`, `θ₀ = atan2(N, E)` (from East towards North), `D₀ = D`.
//!
//! # Error model and its exact inverse
//! The paper's Eq. 25–26 mix `cos`/`sin` and the atan argument order; we implement the intent
//! (DESIGN.md) so that [`CorrectionModel::apply`] is the exact inverse of
//! [`CorrectionModel::distort`]:
//!
//! ```text
//! error model  (truth → estimate):   radial error  e_r = r₀ − r   = α_r · r₀ + β_r
//!                                    angular error e_θ = θ₀ − θ   = β_θ
//!                                    vertical error e_D = D₀ − D  = β_D
//! correction  (Eq. 24, estimate → truth):  r' = r₀ (1 − α_r) − β_r,  θ' = θ₀ − β_θ,  D' = D₀ − β_D
//! ```
//! The radial error is regressed on the *estimated* distance r₀ (Fig. 12's "distance"), because
//! r₀ is what is known when the correction is applied: the regression then predicts exactly the
//! error to remove, `E[e_r | r₀]`.
//!
//! `r'` is clamped at 0: for an estimate closer to the pad than `β_r / (1 − α_r)` the model
//! would give a negative distance, which means "on top of the pad" (the direction is then
//! irrelevant). Consequently `apply ∘ distort` is the identity only for `r ≥ 0` truths, which is
//! every truth.
//!
//! # Fit (Sec. 4.2)
//! [`fit`] takes samples of (estimated, true) helipad→UAV vectors from static hovers, computes the
//! errors of Eq. 21 in the cylindrical space of Eq. 22, fits the line `e_r = α_r r₀ + β_r` by least
//! squares with the variance score r² of Eq. 23, and summarises the angular and vertical errors by
//! mean and median with their variances (the rows of Table 3).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::euler::wrap_pi;
use touchdown_core::geodesy::Cylindrical;

use crate::stats::{circular_mean, circular_median, mean, median, variance};

/// A fitted cylindrical bias model (Eq. 24). Angles in radians, lengths in metres.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct CorrectionModel {
    /// Slope α_r of the radial error against the estimated distance (dimensionless). Default 0.
    pub alpha_r: f64,
    /// Intercept β_r of the radial error (m). Default 0.
    pub beta_r: f64,
    /// Angular bias β_θ (rad), positive = estimates rotated from East towards North. Default 0.
    pub beta_theta_rad: f64,
    /// Vertical bias β_D (m), positive = estimates too far down. Default 0.
    pub beta_d_m: f64,
}

/// Largest |α_r| accepted: a 50 % scale error means a broken camera model, not a bias to correct.
pub const MAX_ABS_ALPHA_R: f64 = 0.5;
/// Largest |β_r| and |β_D| accepted (m): biases of metres are faults, not calibration residue.
pub const MAX_ABS_BETA_M: f64 = 10.0;
/// Largest |β_θ| accepted (rad, 45°): beyond it the mount is mis-configured.
pub const MAX_ABS_BETA_THETA_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// Why a correction model or file is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    /// A field is NaN or infinite.
    #[error("correction field `{field}` is not finite ({value})")]
    NotFinite {
        /// The field name as in the TOML file.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A field is outside its plausible range.
    #[error("correction field `{field}` = {value} is outside [-{limit}, {limit}]")]
    OutOfRange {
        /// The field name as in the TOML file.
        field: &'static str,
        /// Its value (file units).
        value: f64,
        /// The accepted magnitude (file units).
        limit: f64,
    },
    /// The TOML text could not be parsed (syntax, missing or unknown field); the message names it.
    #[error("correction file: {0}")]
    Parse(String),
    /// Too few usable samples to fit.
    #[error("correction fit needs at least {needed} samples with {what}, got {got}")]
    TooFewSamples {
        /// What the samples must satisfy.
        what: &'static str,
        /// How many are needed.
        needed: usize,
        /// How many there were.
        got: usize,
    },
    /// All estimated distances are equal: the radial line is undetermined.
    #[error("correction fit: all estimated distances are equal ({r_m} m); hover at several distances")]
    DegenerateDistances {
        /// The common distance.
        r_m: f64,
    },
}

/// The TOML form of a correction file (angles in degrees at this user boundary).
///
/// ```toml
/// alpha_r = 0.0249
/// beta_r_m = 0.0278
/// beta_theta_deg = -4.0
/// beta_d_m = 0.49
/// [fit]            # optional, informational: how the model was obtained
/// samples = 17000
/// r2_radial = 0.94
/// statistic = "median"
/// note = "static hover, 17 stations at 10 m"
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrectionFile {
    /// α_r (dimensionless).
    pub alpha_r: f64,
    /// β_r (m).
    pub beta_r_m: f64,
    /// β_θ (degrees).
    pub beta_theta_deg: f64,
    /// β_D (m).
    pub beta_d_m: f64,
    /// Optional record of the fit that produced the model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitRecord>,
}

/// Informational record of how a correction was fitted (kept in the TOML file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitRecord {
    /// Number of samples used for the radial line.
    pub samples: usize,
    /// Variance score r² (Eq. 23) of the radial line.
    pub r2_radial: f64,
    /// Which statistic gave β_θ and β_D: `"mean"` or `"median"`.
    pub statistic: BiasStatistic,
    /// Free text: where the data came from.
    #[serde(default)]
    pub note: String,
}

impl CorrectionModel {
    /// The identity correction (all parameters zero).
    pub fn identity() -> Self {
        Self::default()
    }

    /// Checks every parameter is finite and plausible; errors name the TOML field.
    pub fn validate(&self) -> Result<(), CorrectionError> {
        let deg = self.beta_theta_rad.to_degrees();
        let checks: [(&'static str, f64, f64); 4] = [
            ("alpha_r", self.alpha_r, MAX_ABS_ALPHA_R),
            ("beta_r_m", self.beta_r, MAX_ABS_BETA_M),
            ("beta_theta_deg", deg, MAX_ABS_BETA_THETA_RAD.to_degrees()),
            ("beta_d_m", self.beta_d_m, MAX_ABS_BETA_M),
        ];
        for (field, value, limit) in checks {
            if !value.is_finite() {
                return Err(CorrectionError::NotFinite { field, value });
            }
            if value.abs() > limit {
                return Err(CorrectionError::OutOfRange { field, value, limit });
            }
        }
        Ok(())
    }

    /// Corrects an estimated helipad→UAV vector in NED (m), Eq. 24 as clarified in the module docs.
    pub fn apply(&self, pad_to_uav_ned_m: &Vector3<f64>) -> Vector3<f64> {
        let c = Cylindrical::from_ned(pad_to_uav_ned_m);
        let r = (c.r_m * (1.0 - self.alpha_r) - self.beta_r).max(0.0);
        Cylindrical { r_m: r, theta_rad: wrap_pi(c.theta_rad - self.beta_theta_rad), d_m: c.d_m - self.beta_d_m }
            .to_ned()
    }

    /// The error model itself (truth → what the estimator reports): the inverse of [`apply`].
    /// Used to build synthetic data and by tests.
    ///
    /// [`apply`]: CorrectionModel::apply
    pub fn distort(&self, true_pad_to_uav_ned_m: &Vector3<f64>) -> Vector3<f64> {
        let c = Cylindrical::from_ned(true_pad_to_uav_ned_m);
        let r0 = (c.r_m + self.beta_r) / (1.0 - self.alpha_r);
        Cylindrical { r_m: r0, theta_rad: wrap_pi(c.theta_rad + self.beta_theta_rad), d_m: c.d_m + self.beta_d_m }
            .to_ned()
    }

    /// The file form of this model.
    pub fn to_file(&self, fit: Option<FitRecord>) -> CorrectionFile {
        CorrectionFile {
            alpha_r: self.alpha_r,
            beta_r_m: self.beta_r,
            beta_theta_deg: self.beta_theta_rad.to_degrees(),
            beta_d_m: self.beta_d_m,
            fit,
        }
    }

    /// Parses and validates a correction TOML text.
    pub fn from_toml_str(text: &str) -> Result<(Self, Option<FitRecord>), CorrectionError> {
        let file: CorrectionFile = toml::from_str(text).map_err(|e| CorrectionError::Parse(e.to_string()))?;
        let model = Self::from_file(&file)?;
        Ok((model, file.fit))
    }

    /// Validates the file form into a model.
    pub fn from_file(file: &CorrectionFile) -> Result<Self, CorrectionError> {
        if !file.beta_theta_deg.is_finite() {
            return Err(CorrectionError::NotFinite { field: "beta_theta_deg", value: file.beta_theta_deg });
        }
        let m = Self {
            alpha_r: file.alpha_r,
            beta_r: file.beta_r_m,
            beta_theta_rad: file.beta_theta_deg.to_radians(),
            beta_d_m: file.beta_d_m,
        };
        m.validate()?;
        Ok(m)
    }

    /// Serialises to TOML text (after validating, so that a file we write can be read back).
    pub fn to_toml_string(&self, fit: Option<FitRecord>) -> Result<String, CorrectionError> {
        self.validate()?;
        let header = "# touchdown cylindrical bias correction (Eq. 24): r' = r0 (1 - alpha_r) - beta_r_m,\n\
                      # theta' = theta0 - beta_theta_deg, D' = D0 - beta_d_m, on the helipad->UAV vector in NED.\n";
        let body = toml::to_string(&self.to_file(fit)).map_err(|e| CorrectionError::Parse(e.to_string()))?;
        Ok(format!("{header}{body}"))
    }
}

/// Which statistic of the angular and vertical errors becomes the bias (Table 3's rows).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BiasStatistic {
    /// The mean.
    Mean,
    /// The median (default: robust to the multi-modal altitude errors of Fig. 10).
    #[default]
    Median,
}

/// One static-hover sample: the estimated and the true helipad→UAV vector in NED (m).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FitSample {
    /// What the estimator reported (uncorrected).
    pub estimated_pad_to_uav_ned_m: Vector3<f64>,
    /// Ground truth (Eq. 21's GT: the hover reference position).
    pub true_pad_to_uav_ned_m: Vector3<f64>,
}

/// Mean, median and variance of one error component (a column of Table 3).
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Mean (circular mean for angles).
    pub mean: f64,
    /// Median (circular median for angles).
    pub median: f64,
    /// Population variance (about the mean).
    pub variance: f64,
    /// Number of samples.
    pub n: usize,
}

/// The result of a fit (Sec. 4.2): the radial line and the error statistics.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct CorrectionFit {
    /// Slope of the radial error against estimated distance.
    pub alpha_r: f64,
    /// Intercept of the radial error (m).
    pub beta_r_m: f64,
    /// Variance score r² (Eq. 23) of the radial line.
    pub r2_radial: f64,
    /// Variance score r² of a line of the angular error against distance (the paper discards the
    /// angular dependence on distance when this is below 0.35).
    pub r2_angular_vs_distance: f64,
    /// Radial error e_r = r₀ − r (m).
    pub radial_error_m: ErrorStats,
    /// Angular error e_θ = wrap(θ₀ − θ) (rad), over samples farther than the fit's
    /// `min_radius_for_angle_m` from the pad.
    pub angular_error_rad: ErrorStats,
    /// Vertical error e_D = D₀ − D (m).
    pub vertical_error_m: ErrorStats,
}

/// Options of [`fit`].
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Samples whose true horizontal distance is below this (m) are left out of the angular
    /// statistics: the azimuth of a vector of a few centimetres is noise. Default 0.5 m.
    pub min_radius_for_angle_m: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self { min_radius_for_angle_m: 0.5 }
    }
}

/// Ordinary least squares `y = a x + b` with the Eq. 23 variance score; `None` if `x` is constant.
fn line_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let mx = mean(x)?;
    let my = mean(y)?;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= f64::EPSILON * x.len() as f64 * mx.abs().max(1.0).powi(2) {
        return None;
    }
    let a = sxy / sxx;
    let b = my - a * mx;
    let resid: Vec<f64> = x.iter().zip(y).map(|(xi, yi)| yi - (a * xi + b)).collect();
    let vy = variance(y)?;
    let r2 = if vy > 0.0 { 1.0 - variance(&resid)? / vy } else { 1.0 };
    Some((a, b, r2))
}

fn stats(v: &[f64]) -> Option<ErrorStats> {
    Some(ErrorStats { mean: mean(v)?, median: median(v)?, variance: variance(v)?, n: v.len() })
}

/// Fits the cylindrical error model from static-hover samples (Sec. 4.2).
pub fn fit(samples: &[FitSample], options: &FitOptions) -> Result<CorrectionFit, CorrectionError> {
    let finite: Vec<&FitSample> = samples
        .iter()
        .filter(|s| {
            s.estimated_pad_to_uav_ned_m.iter().all(|c| c.is_finite())
                && s.true_pad_to_uav_ned_m.iter().all(|c| c.is_finite())
        })
        .collect();
    if finite.len() < 3 {
        return Err(CorrectionError::TooFewSamples { what: "finite values", needed: 3, got: finite.len() });
    }
    let mut r0 = Vec::with_capacity(finite.len());
    let mut e_r = Vec::with_capacity(finite.len());
    let mut e_d = Vec::with_capacity(finite.len());
    let mut r0_ang = Vec::new();
    let mut e_theta = Vec::new();
    for s in &finite {
        let est = Cylindrical::from_ned(&s.estimated_pad_to_uav_ned_m);
        let gt = Cylindrical::from_ned(&s.true_pad_to_uav_ned_m);
        r0.push(est.r_m);
        e_r.push(est.r_m - gt.r_m);
        e_d.push(est.d_m - gt.d_m);
        if gt.r_m >= options.min_radius_for_angle_m {
            r0_ang.push(est.r_m);
            e_theta.push(wrap_pi(est.theta_rad - gt.theta_rad));
        }
    }
    let (alpha_r, beta_r_m, r2_radial) =
        line_fit(&r0, &e_r).ok_or(CorrectionError::DegenerateDistances { r_m: r0.first().copied().unwrap_or(0.0) })?;
    if e_theta.len() < 3 {
        return Err(CorrectionError::TooFewSamples {
            what: "a true distance above min_radius_for_angle_m",
            needed: 3,
            got: e_theta.len(),
        });
    }
    // Angular errors are expressed about their circular mean before the linear statistics, so a
    // bias near ±π (a mount rotated by 180°) is not split across the wrap.
    let centre = circular_mean(&e_theta).unwrap_or(0.0);
    let centred: Vec<f64> = e_theta.iter().map(|a| wrap_pi(a - centre)).collect();
    let ang_var = variance(&centred).unwrap_or(0.0);
    // When every centred error lies within ±π/2 of the mean direction (any usable bias), the arc
    // distance |wrap(a − m)| equals |a − m| for all candidates m in that range, so the circular
    // median is exactly the linear median of the centred errors: O(n log n) instead of the O(n²)
    // search, which matters for the paper's 17 000 samples.
    let concentrated = centred.iter().all(|a| a.abs() < std::f64::consts::FRAC_PI_2);
    let ang_median =
        if concentrated { median(&centred).map(|m| wrap_pi(centre + m)) } else { circular_median(&e_theta) };
    let angular_error_rad =
        ErrorStats { mean: centre, median: ang_median.unwrap_or(centre), variance: ang_var, n: e_theta.len() };
    let r2_angular_vs_distance = line_fit(&r0_ang, &centred).map(|(_, _, r2)| r2).unwrap_or(0.0);
    let radial_error_m = stats(&e_r).ok_or(CorrectionError::TooFewSamples { what: "radial", needed: 3, got: 0 })?;
    let vertical_error_m = stats(&e_d).ok_or(CorrectionError::TooFewSamples { what: "vertical", needed: 3, got: 0 })?;
    Ok(CorrectionFit {
        alpha_r,
        beta_r_m,
        r2_radial,
        r2_angular_vs_distance,
        radial_error_m,
        angular_error_rad,
        vertical_error_m,
    })
}

impl CorrectionFit {
    /// The correction model with β_θ and β_D taken by `statistic`.
    pub fn model(&self, statistic: BiasStatistic) -> CorrectionModel {
        let (theta, d) = match statistic {
            BiasStatistic::Mean => (self.angular_error_rad.mean, self.vertical_error_m.mean),
            BiasStatistic::Median => (self.angular_error_rad.median, self.vertical_error_m.median),
        };
        CorrectionModel { alpha_r: self.alpha_r, beta_r: self.beta_r_m, beta_theta_rad: theta, beta_d_m: d }
    }

    /// The informational record for the TOML file.
    pub fn record(&self, statistic: BiasStatistic, note: impl Into<String>) -> FitRecord {
        FitRecord { samples: self.radial_error_m.n, r2_radial: self.r2_radial, statistic, note: note.into() }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn model() -> CorrectionModel {
        CorrectionModel { alpha_r: 0.025, beta_r: 0.028, beta_theta_rad: (-4.0f64).to_radians(), beta_d_m: 0.49 }
    }

    #[test]
    fn apply_inverts_distort() {
        let m = model();
        for v in [
            Vector3::new(7.0, 7.0, -10.0),
            Vector3::new(-3.0, 0.5, -10.0),
            Vector3::new(0.0, -5.0, -20.0),
            Vector3::new(-2.0, -2.0, -1.0),
        ] {
            let back = m.apply(&m.distort(&v));
            assert!((back - v).norm() < 1e-12, "{v:?} -> {back:?}");
        }
    }

    #[test]
    fn small_distances_clamp_at_zero() {
        let m = model();
        let v = m.apply(&Vector3::new(0.01, 0.0, -3.0));
        assert_eq!(v.x.hypot(v.y), 0.0);
        assert!((v.z - (-3.0 - 0.49)).abs() < 1e-12);
    }

    #[test]
    fn toml_round_trip_and_bad_files_name_the_field() {
        let m = model();
        let text = m.to_toml_string(None).unwrap();
        let (back, fit) = CorrectionModel::from_toml_str(&text).unwrap();
        assert!(fit.is_none());
        assert!((back.alpha_r - m.alpha_r).abs() < 1e-15);
        assert!((back.beta_theta_rad - m.beta_theta_rad).abs() < 1e-15);
        let missing = "alpha_r = 0.0\nbeta_r_m = 0.0\nbeta_d_m = 0.0\n";
        let e = CorrectionModel::from_toml_str(missing).unwrap_err().to_string();
        assert!(e.contains("beta_theta_deg"), "{e}");
        let nan = "alpha_r = nan\nbeta_r_m = 0.0\nbeta_theta_deg = 0.0\nbeta_d_m = 0.0\n";
        let e = CorrectionModel::from_toml_str(nan).unwrap_err();
        assert!(matches!(e, CorrectionError::NotFinite { field: "alpha_r", .. }), "{e}");
        let absurd = "alpha_r = 0.0\nbeta_r_m = 0.0\nbeta_theta_deg = 120.0\nbeta_d_m = 0.0\n";
        let e = CorrectionModel::from_toml_str(absurd).unwrap_err();
        assert!(matches!(e, CorrectionError::OutOfRange { field: "beta_theta_deg", .. }), "{e}");
        let unknown = "alpha_r = 0.0\nbeta_r_m = 0.0\nbeta_theta_deg = 0.0\nbeta_d_m = 0.0\nbeta_x = 1\n";
        let e = CorrectionModel::from_toml_str(unknown).unwrap_err().to_string();
        assert!(e.contains("beta_x"), "{e}");
    }
}
