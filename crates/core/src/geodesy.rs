//! WGS84 geodesy: geodetic ↔ ECEF ↔ local NED, and the horizontal cylindrical coordinates of
//! the paper's error model.
//!
//! - geodetic → ECEF: Eq. 14–15.
//! - ECEF → geodetic: Zhu's closed form (Eq. 11), with [`geodetic_from_ecef_iterative`]
//!   (Bowring-started fixed point iteration) as the reference it is tested against.
//! - NED ↔ ECEF about a reference point: Eq. 12–13.
//! - Cylindrical coordinates (Eq. 22): `r = |(N, E)|`, `θ = atan2(N, E)` (measured from East
//!   towards North, as the paper writes `atan(N/E)`), `D = D`.
//!
//! Latitude and longitude in radians, altitude in metres above the ellipsoid.
//!
//! # Domain and bad input
//! - Inputs must be finite ([`GeodesyError::NotFinite`] otherwise).
//! - Latitude must lie in [−π/2, π/2]; values at most [`LAT_SLACK_RAD`] beyond (rounding of a
//!   degree conversion) are clamped to ±π/2, anything further is
//!   [`GeodesyError::LatitudeOutOfRange`].
//! - Longitude: any finite value (it is periodic); outputs are in (−π, π].
//! - Altitude: [`MIN_ALT_M`] … [`MAX_ALT_M`] ([`GeodesyError::AltitudeOutOfRange`] otherwise);
//!   ECEF points must be between [`MIN_RADIUS_M`] and [`MAX_RADIUS_M`] from the centre
//!   ([`GeodesyError::NearCentre`], [`GeodesyError::TooFar`]).
//! - At a pole the longitude is not defined: the inverse returns `atan2(y, x)` of whatever
//!   residual x, y the point has (0 exactly on the axis), which is harmless because every metric
//!   use multiplies it by cos φ = 0.
//!
//! # Accuracy and conditioning
//! Tested (tests/geodesy.rs, tests/geodesy_parity.rs) over −10 km … 1000 km, all latitudes
//! including exactly ±90° and longitudes ±180°: geodetic → ECEF → geodetic round trips within
//! ≈ 5e-9 m for both inverses, and agreement with pyproj within 1e-6 m on committed vectors.
//!
//! Zhu's closed form (Heikkinen's arrangement) has one cancellation: near the polar axis the
//! radicand of r₀ is a difference of two terms of size a² whose exact value tends to 0, so r₀
//! carries an absolute error up to √ε·a ≈ 0.1 m there (ε the machine epsilon). This is benign:
//! r₀ enters the result only through t = r − e²r₀, and near the axis t ≪ z, so U = √(t² + z²) and
//! V = √(t² + (1−e²)z²) — hence h — change by O(t·δt/z) ≈ 1e-11 m; the latitude uses z₀ and r
//! only. The radicand is clamped at 0 so that rounding never produces a NaN. Near the equator
//! (z → 0) F, P and c vanish smoothly (no division by z), and on the equatorial plane the formula
//! reduces to r₀ = a exactly. The remaining error is rounding of O(|p|·ε) ≈ 1e-9 m in
//! h = U(1 − b²/(aV)). The only singular region is near the centre (G ≤ 0 within ≈ 24 km), far
//! inside [`MIN_RADIUS_M`].

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis a (m).
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening f.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 semi-minor axis b = a(1 − f) (m).
pub const WGS84_B_M: f64 = WGS84_A_M * (1.0 - WGS84_F);
/// First eccentricity squared e² = f(2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// Second eccentricity squared e'² = e² / (1 − e²).
pub const WGS84_EP2: f64 = WGS84_E2 / (1.0 - WGS84_E2);

/// A WGS84 geodetic position.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    /// Geodetic latitude φ (rad), in [−π/2, π/2].
    pub lat_rad: f64,
    /// Longitude λ (rad), in (−π, π].
    pub lon_rad: f64,
    /// Height above the ellipsoid h (m).
    pub alt_m: f64,
}

impl Geodetic {
    /// From radians and metres.
    pub fn new(lat_rad: f64, lon_rad: f64, alt_m: f64) -> Self {
        Self { lat_rad, lon_rad, alt_m }
    }
    /// From degrees and metres (user boundary).
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self::new(lat_deg.to_radians(), lon_deg.to_radians(), alt_m)
    }
    /// Latitude in degrees.
    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }
    /// Longitude in degrees.
    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }
    /// Checks the domain (see the module doc) and returns the latitude to use (clamped to ±π/2
    /// within [`LAT_SLACK_RAD`]).
    fn validated_lat_rad(&self) -> Result<f64, GeodesyError> {
        if !self.lat_rad.is_finite() || !self.lon_rad.is_finite() || !self.alt_m.is_finite() {
            return Err(GeodesyError::NotFinite);
        }
        if self.lat_rad.abs() > std::f64::consts::FRAC_PI_2 + LAT_SLACK_RAD {
            return Err(GeodesyError::LatitudeOutOfRange { lat_rad: self.lat_rad });
        }
        if !(MIN_ALT_M..=MAX_ALT_M).contains(&self.alt_m) {
            return Err(GeodesyError::AltitudeOutOfRange { alt_m: self.alt_m });
        }
        Ok(self.lat_rad.clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2))
    }
}

/// Latitudes up to this far beyond ±π/2 (rad) are clamped to the pole rather than rejected:
/// 1e-12 rad is 6 µm on the ground, far more than the rounding of any degree → radian conversion.
pub const LAT_SLACK_RAD: f64 = 1e-12;

/// Lowest accepted altitude (m). Below about −6300 km the term (1 − e²)N + h changes sign and the
/// forward formula would mirror the point through the equatorial plane; −1000 km leaves every
/// accepted point more than 5000 km from the centre.
pub const MIN_ALT_M: f64 = -1.0e6;

/// Highest accepted altitude (m): ten times the geostationary radius, far beyond any use here,
/// and where the closed form's intermediate powers (F·r²/G³) stay far from overflow.
pub const MAX_ALT_M: f64 = 4.0e8;

/// Why a conversion could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesyError {
    /// An input was NaN or infinite.
    #[error("geodesy input is not finite")]
    NotFinite,
    /// |latitude| > π/2.
    #[error("latitude {lat_rad} rad is outside [-pi/2, pi/2]")]
    LatitudeOutOfRange {
        /// The latitude given.
        lat_rad: f64,
    },
    /// The altitude is outside [`MIN_ALT_M`] … [`MAX_ALT_M`].
    #[error("altitude {alt_m} m is outside [{MIN_ALT_M}, {MAX_ALT_M}] m")]
    AltitudeOutOfRange {
        /// The altitude given (m).
        alt_m: f64,
    },
    /// The ECEF point is farther than [`MAX_RADIUS_M`] from the centre.
    #[error("ECEF point is {dist_m} m from the Earth's centre, beyond {MAX_RADIUS_M} m")]
    TooFar {
        /// Distance to the centre (m).
        dist_m: f64,
    },
    /// The point is too close to the Earth's centre for geodetic coordinates to be defined
    /// (Zhu's and every closed form are singular there).
    #[error("ECEF point is within {dist_m} m of the Earth's centre: geodetic coordinates undefined")]
    NearCentre {
        /// Distance to the centre (m).
        dist_m: f64,
    },
}

/// Prime-vertical radius of curvature r_λ (Eq. 15).
pub fn prime_vertical_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M / (1.0 - WGS84_E2 * s * s).sqrt()
}

/// Geodetic → ECEF (Eq. 14–15).
/// Errors for non-finite input and for latitude or altitude out of range (module doc).
pub fn ecef_from_geodetic(g: &Geodetic) -> Result<Vector3<f64>, GeodesyError> {
    let lat = g.validated_lat_rad()?;
    let n = prime_vertical_radius_m(lat);
    let (sl, cl) = lat.sin_cos();
    let (so, co) = g.lon_rad.sin_cos();
    Ok(Vector3::new((n + g.alt_m) * cl * co, (n + g.alt_m) * cl * so, ((1.0 - WGS84_E2) * n + g.alt_m) * sl))
}

/// ECEF points closer than this to the Earth's centre are rejected (m): geodetic height is
/// meaningless there, Zhu's formula is singular within ≈ 24 km, and no tested altitude range
/// (−10 km … 1000 km) comes near it.
pub const MIN_RADIUS_M: f64 = 1.0e5;

/// ECEF points farther than this from the centre are rejected (m): a + [`MAX_ALT_M`] rounded up.
pub const MAX_RADIUS_M: f64 = 4.1e8;

fn check_ecef(p: &Vector3<f64>) -> Result<(), GeodesyError> {
    if !p.iter().all(|c| c.is_finite()) {
        return Err(GeodesyError::NotFinite);
    }
    let d = p.norm();
    if d < MIN_RADIUS_M {
        return Err(GeodesyError::NearCentre { dist_m: d });
    }
    if d > MAX_RADIUS_M {
        return Err(GeodesyError::TooFar { dist_m: d });
    }
    Ok(())
}

/// `atan2(y, x)` mapped to (−π, π] (−π, from a negative-zero y, becomes π).
fn longitude_rad(x: f64, y: f64) -> f64 {
    let lon = y.atan2(x);
    if lon == -std::f64::consts::PI { std::f64::consts::PI } else { lon }
}

/// ECEF → geodetic by Zhu's closed form (Eq. 11; J. Zhu, IEEE TAES 1994, in Heikkinen's
/// formulation). Exact to ≈ 5e-9 m over −10 km … 1000 km (see the module doc for the
/// conditioning); near the polar axis the longitude is `atan2(y, x)` (0 exactly on the axis).
/// Errors for non-finite input and points outside [`MIN_RADIUS_M`] … [`MAX_RADIUS_M`].
pub fn geodetic_from_ecef_zhu(p: &Vector3<f64>) -> Result<Geodetic, GeodesyError> {
    check_ecef(p)?;
    let (x, y, z) = (p.x, p.y, p.z);
    let a = WGS84_A_M;
    let b = WGS84_B_M;
    let e2 = WGS84_E2;
    let r2 = x * x + y * y;
    let r = r2.sqrt();
    let lon = longitude_rad(x, y);
    let f = 54.0 * b * b * z * z;
    let g = r2 + (1.0 - e2) * z * z - e2 * (a * a - b * b);
    let c = e2 * e2 * f * r2 / (g * g * g);
    let s = (1.0 + c + (c * c + 2.0 * c).sqrt()).cbrt();
    let k = s + 1.0 / s + 1.0;
    let pp = f / (3.0 * k * k * g * g);
    let q = (1.0 + 2.0 * e2 * e2 * pp).sqrt();
    let r0_arg = 0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z * z / (q * (1.0 + q)) - 0.5 * pp * r2;
    let r0 = -(pp * e2 * r) / (1.0 + q) + r0_arg.max(0.0).sqrt();
    let t = r - e2 * r0;
    let u = (t * t + z * z).sqrt();
    let v = (t * t + (1.0 - e2) * z * z).sqrt();
    let z0 = b * b * z / (a * v);
    let h = u * (1.0 - b * b / (a * v));
    let lat = (z + WGS84_EP2 * z0).atan2(r);
    Ok(Geodetic::new(lat, lon, h))
}

/// ECEF → geodetic by fixed-point iteration on the latitude (reference method), iterated until
/// the latitude changes by less than 1e-15 rad (at most 50 iterations).
pub fn geodetic_from_ecef_iterative(p: &Vector3<f64>) -> Result<Geodetic, GeodesyError> {
    check_ecef(p)?;
    let r = (p.x * p.x + p.y * p.y).sqrt();
    let lon = longitude_rad(p.x, p.y);
    // Bowring's initial guess via the parametric latitude
    let beta = (WGS84_A_M * p.z).atan2(WGS84_B_M * r);
    let (sb, cb) = beta.sin_cos();
    let mut lat = (p.z + WGS84_EP2 * WGS84_B_M * sb.powi(3)).atan2(r - WGS84_E2 * WGS84_A_M * cb.powi(3));
    for _ in 0..50 {
        let n = prime_vertical_radius_m(lat);
        let next = (p.z + WGS84_E2 * n * lat.sin()).atan2(r);
        let done = (next - lat).abs() < 1e-15;
        lat = next;
        if done {
            break;
        }
    }
    let n = prime_vertical_radius_m(lat);
    let (sl, cl) = lat.sin_cos();
    // height formula well conditioned at every latitude
    let h = r * cl + p.z * sl - WGS84_A_M * WGS84_A_M / n;
    Ok(Geodetic::new(lat, lon, h))
}

/// R_n^e of Eq. 13: columns are the North, East and Down unit vectors at `reference` in ECEF.
pub fn ecef_from_ned_rotation(reference: &Geodetic) -> Matrix3<f64> {
    let (sl, cl) = reference.lat_rad.sin_cos();
    let (so, co) = reference.lon_rad.sin_cos();
    Matrix3::new(-sl * co, -so, -cl * co, -sl * so, co, -cl * so, cl, 0.0, -sl)
}

/// A local NED tangent frame about a reference geodetic point.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LocalNed {
    reference: Geodetic,
    origin_ecef_m: Vector3<f64>,
    ecef_from_ned: Matrix3<f64>,
}

impl LocalNed {
    /// The NED frame tangent at `reference`.
    /// Errors when the reference is outside the domain of the module doc; a latitude within
    /// [`LAT_SLACK_RAD`] beyond a pole is stored clamped to the pole.
    pub fn new(reference: Geodetic) -> Result<Self, GeodesyError> {
        let reference = Geodetic { lat_rad: reference.validated_lat_rad()?, ..reference };
        let origin_ecef_m = ecef_from_geodetic(&reference)?;
        Ok(Self { reference, origin_ecef_m, ecef_from_ned: ecef_from_ned_rotation(&reference) })
    }
    /// The reference point.
    pub fn reference(&self) -> Geodetic {
        self.reference
    }
    /// ECEF of a NED point (Eq. 12). A pure affine map: non-finite input gives non-finite output
    /// (use [`LocalNed::geodetic_from_ned`] for checked conversion of untrusted input).
    pub fn ecef_from_ned(&self, ned_m: &Vector3<f64>) -> Vector3<f64> {
        self.ecef_from_ned * ned_m + self.origin_ecef_m
    }
    /// NED of an ECEF point (inverse of Eq. 12). A pure affine map like [`LocalNed::ecef_from_ned`].
    pub fn ned_from_ecef(&self, ecef_m: &Vector3<f64>) -> Vector3<f64> {
        self.ecef_from_ned.transpose() * (ecef_m - self.origin_ecef_m)
    }
    /// Geodetic of a NED point (Eq. 12 then Eq. 11).
    pub fn geodetic_from_ned(&self, ned_m: &Vector3<f64>) -> Result<Geodetic, GeodesyError> {
        if !ned_m.iter().all(|c| c.is_finite()) {
            return Err(GeodesyError::NotFinite);
        }
        geodetic_from_ecef_zhu(&self.ecef_from_ned(ned_m))
    }
    /// NED of a geodetic point.
    pub fn ned_from_geodetic(&self, g: &Geodetic) -> Result<Vector3<f64>, GeodesyError> {
        Ok(self.ned_from_ecef(&ecef_from_geodetic(g)?))
    }
}

/// Horizontal cylindrical coordinates of Eq. 22.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cylindrical {
    /// r = √(N² + E²) (m).
    pub r_m: f64,
    /// θ = atan2(N, E) (rad), from East towards North, in (−π, π].
    pub theta_rad: f64,
    /// D, unchanged (m).
    pub d_m: f64,
}

impl Cylindrical {
    /// From a NED vector (Eq. 22). At r = 0 the angle is `atan2(±0, ±0)` (0 or ±π, by the signs
    /// of the zeros); non-finite input gives non-finite output.
    pub fn from_ned(ned_m: &Vector3<f64>) -> Self {
        Self { r_m: ned_m.x.hypot(ned_m.y), theta_rad: ned_m.x.atan2(ned_m.y), d_m: ned_m.z }
    }
    /// Back to NED: N = r sin θ, E = r cos θ.
    pub fn to_ned(&self) -> Vector3<f64> {
        let (s, c) = self.theta_rad.sin_cos();
        Vector3::new(self.r_m * s, self.r_m * c, self.d_m)
    }
}

/// Helipad azimuth (Eq. 16): ψ_t^n = ψ_UAV^n + ψ_t^b, wrapped to (−π, π].
pub fn helipad_azimuth_rad(uav_yaw_rad: f64, marker_yaw_in_body_rad: f64) -> f64 {
    crate::euler::wrap_pi(uav_yaw_rad + marker_yaw_in_body_rad)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn zhu_matches_iterative_on_a_grid() {
        for lat_deg in [-90.0, -89.9999, -45.0, 0.0, 10.0, 40.4, 89.99, 90.0] {
            for lon_deg in [-180.0, -179.9999, 0.0, 3.7, 179.9999, 180.0] {
                for alt in [-10_000.0, 0.0, 650.0, 1_000_000.0] {
                    let g = Geodetic::from_degrees(lat_deg, lon_deg, alt);
                    let p = ecef_from_geodetic(&g).unwrap();
                    let a = geodetic_from_ecef_zhu(&p).unwrap();
                    let b = geodetic_from_ecef_iterative(&p).unwrap();
                    let pa = ecef_from_geodetic(&a).unwrap();
                    let pb = ecef_from_geodetic(&b).unwrap();
                    assert!((pa - p).norm() < 1e-6, "zhu round trip at {lat_deg},{lon_deg},{alt}: {}", (pa - p).norm());
                    assert!((pb - p).norm() < 1e-6, "iterative round trip at {lat_deg},{lon_deg},{alt}");
                }
            }
        }
    }

    #[test]
    fn ned_axes_point_where_they_should() {
        let ned = LocalNed::new(Geodetic::from_degrees(40.0, -3.7, 650.0)).unwrap();
        let north = ned.geodetic_from_ned(&Vector3::new(100.0, 0.0, 0.0)).unwrap();
        assert!(north.lat_rad > ned.reference().lat_rad);
        let east = ned.geodetic_from_ned(&Vector3::new(0.0, 100.0, 0.0)).unwrap();
        assert!(east.lon_rad > ned.reference().lon_rad);
        let down = ned.geodetic_from_ned(&Vector3::new(0.0, 0.0, 10.0)).unwrap();
        assert!((down.alt_m - 640.0).abs() < 1e-3);
    }

    #[test]
    fn cylindrical_round_trip_and_convention() {
        let c = Cylindrical::from_ned(&Vector3::new(1.0, 0.0, 2.0));
        assert!((c.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15, "north is +90° from east");
        let v = Vector3::new(-3.0, 4.0, 1.5);
        assert!((Cylindrical::from_ned(&v).to_ned() - v).norm() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert_eq!(ecef_from_geodetic(&Geodetic::new(f64::NAN, 0.0, 0.0)), Err(GeodesyError::NotFinite));
        assert!(matches!(
            ecef_from_geodetic(&Geodetic::new(2.0, 0.0, 0.0)),
            Err(GeodesyError::LatitudeOutOfRange { .. })
        ));
        assert!(matches!(geodetic_from_ecef_zhu(&Vector3::new(1.0, 2.0, 3.0)), Err(GeodesyError::NearCentre { .. })));
    }
}
