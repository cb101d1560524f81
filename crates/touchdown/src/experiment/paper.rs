//! The paper's published figures (Llerena Caña et al., Sensors 2022, 22, 3625), for the
//! side-by-side columns of our reports. These are the paper's AirSim + PX4 SITL results, not
//! ours; reports label them so. Nothing in the simulator or the landing system reads them.

/// Table 2: the camera calibrated in the paper's AirSim scene (640×480, HFOV 95°).
/// The paper prints fx, fy in "[mm]"; they are pixels.
pub mod table2 {
    /// fx (px).
    pub const FX: f64 = 293.35;
    /// fy (px).
    pub const FY: f64 = 293.31;
    /// cx (px).
    pub const CX: f64 = 319.64;
    /// cy (px).
    pub const CY: f64 = 239.64;
    /// Distortion [k1, k2, p1, p2, k3].
    pub const DIST: [f64; 5] = [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4];
}

/// Sec. 4.2.1: radial fit of Fig. 12.
pub mod radial_fit {
    /// α_r (slope of radial error vs distance).
    pub const ALPHA_R: f64 = 2.4923e-2;
    /// β_r (m).
    pub const BETA_R_M: f64 = 2.778497e-2;
    /// r² of the fit ("around 94 %").
    pub const R2: f64 = 0.94;
}

/// One row of Table 3 (stationary error): β_θ (deg), radial distance error (m), β_D (m).
#[derive(Copy, Clone, Debug)]
pub struct Table3Row {
    /// Angular bias β_θ (deg).
    pub beta_theta_deg: f64,
    /// Radial ("Distances") error (m).
    pub radial_m: f64,
    /// Altitude bias β_D (m).
    pub beta_d_m: f64,
}

/// Table 3 rows: mean, median, variance.
pub const TABLE3: [(&str, Table3Row); 3] = [
    ("mean", Table3Row { beta_theta_deg: -4.007078, radial_m: 0.153636, beta_d_m: 0.488412 }),
    ("median", Table3Row { beta_theta_deg: -4.056872, radial_m: 0.145540, beta_d_m: 0.545400 }),
    ("var", Table3Row { beta_theta_deg: 0.512071, radial_m: 0.005182, beta_d_m: 0.014129 }),
];

/// Table 4: Gaussian fit (μ, σ) per axis for raw, mean-corrected and median-corrected
/// estimates, in SI units (the paper's scale factors applied): `[axis][variant] = (mu, sigma)`,
/// axes N, E, D; variants raw, mean, median.
pub const TABLE4: [[(f64, f64); 3]; 3] = [
    [(7.930e-4, 25.334e-2), (20.200e-4, 5.293e-2), (17.120e-4, 5.454e-2)],
    [(1.087e-2, 2.407e-1), (0.851e-2, 0.595e-1), (0.882e-2, 0.594e-1)],
    [(-4.774e-1, 1.191e-1), (0.110e-1, 0.119e-1), (0.680e-1, 0.119e-1)],
];

/// Table 5: RMSE (m) per axis N, E, D for raw, mean, median.
pub const TABLE5: [[f64; 3]; 3] =
    [[6.418e-2, 0.280e-2, 0.298e-2], [5.804e-2, 0.361e-2, 0.361e-2], [2.421e-2, 0.143e-2, 0.188e-2]];

/// One cell pair of Tables 6–7: distance (m), time (s), landing RMSE (1e-7 deg).
#[derive(Copy, Clone, Debug)]
pub struct LandingFigures {
    /// Trajectory length Eq. 29 (m).
    pub distance_m: f64,
    /// Time to land Eq. 30 (s).
    pub time_s: f64,
    /// Landing RMSE (×1e-7 degrees).
    pub rmse_1e7_deg: f64,
}

const fn lf(distance_m: f64, time_s: f64, rmse_1e7_deg: f64) -> LandingFigures {
    LandingFigures { distance_m, time_s, rmse_1e7_deg }
}

/// Landing groups in the paper's order.
pub const GROUPS: [&str; 4] = ["without", "bias", "mean&bias", "median&bias"];

/// Table 6 (means over five flights): `[group] = (exponential, linear)`.
pub const TABLE6: [(LandingFigures, LandingFigures); 4] = [
    (lf(131.25, 143.77, 1.650), lf(205.88, 136.37, 1.74)),
    (lf(57.07, 44.30, 1.011), lf(192.15, 131.62, 2.38)),
    (lf(37.44, 44.64, 0.875), lf(54.73, 116.09, 1.17)),
    (lf(37.91, 43.62, 1.119), lf(67.25, 131.07, 2.68)),
];

/// Table 7 (medians over five flights): `[group] = (exponential, linear)`.
pub const TABLE7: [(LandingFigures, LandingFigures); 4] = [
    (lf(130.14, 144.93, 2.885), lf(205.95, 136.37, 2.12)),
    (lf(57.25, 44.54, 1.193), lf(195.46, 131.81, 2.43)),
    (lf(34.89, 44.95, 1.037), lf(60.68, 116.09, 1.18)),
    (lf(36.21, 44.34, 1.042), lf(85.58, 132.73, 2.70)),
];
