//! Geodesy accuracy: property-based round trips (this file) over the whole domain the system
//! promises, −10 km … 1000 km altitude, every latitude including exactly ±90°, every longitude
//! including ±180°, and local NED frames about references anywhere (including near the poles).
//!
//! Geodetic differences are compared in metres: Δlat·(M + h) north, wrap(Δlon)·(N + h)·cos φ
//! east and Δh up, with M and N the meridian and prime-vertical radii — "angles converted to
//! metres on the ellipsoid". This measure does not go through `ecef_from_geodetic`, so it
//! cannot hide an error of the forward formula, and it is well defined at the poles (where the
//! longitude is not).
#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use nalgebra::Vector3;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use touchdown_core::geodesy::*;

/// Round-trip budget of the issue (m).
const TOL_M: f64 = 1e-6;

/// Metric difference between two geodetic positions (see the module doc).
fn geodetic_error_m(a: &Geodetic, b: &Geodetic) -> f64 {
    let s = a.lat_rad.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    let n = WGS84_A_M / w;
    let m = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w);
    let dlon = (b.lon_rad - a.lon_rad + PI).rem_euclid(2.0 * PI) - PI;
    let north = (b.lat_rad - a.lat_rad) * (m + a.alt_m);
    let east = dlon * (n + a.alt_m) * a.lat_rad.cos();
    north.hypot(east).hypot(b.alt_m - a.alt_m)
}

fn lat_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -FRAC_PI_2..=FRAC_PI_2,
        1 => Just(FRAC_PI_2),
        1 => Just(-FRAC_PI_2),
        1 => Just(0.0),
        // within 1e-7 rad (0.6 m) of a pole
        1 => (0.0f64..1e-7).prop_map(|d| FRAC_PI_2 - d),
        1 => (0.0f64..1e-7).prop_map(|d| d - FRAC_PI_2),
        // within 1e-9 rad of the equator
        1 => -1e-9f64..1e-9,
    ]
}

fn lon_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -PI..=PI,
        1 => Just(PI),
        1 => Just(-PI),
        1 => (0.0f64..1e-9).prop_map(|d| PI - d),
        1 => (0.0f64..1e-9).prop_map(|d| d - PI),
    ]
}

fn alt_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10_000.0f64..=1_000_000.0,
        1 => Just(-10_000.0),
        1 => Just(1_000_000.0),
        1 => Just(0.0),
        1 => -100.0f64..100.0,
    ]
}

fn geodetic_strategy() -> impl Strategy<Value = Geodetic> {
    (lat_strategy(), lon_strategy(), alt_strategy()).prop_map(|(la, lo, h)| Geodetic::new(la, lo, h))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4096, ..ProptestConfig::default() })]

    #[test]
    fn zhu_round_trip(g in geodetic_strategy()) {
        let p = ecef_from_geodetic(&g).unwrap();
        let back = geodetic_from_ecef_zhu(&p).unwrap();
        let err = geodetic_error_m(&g, &back);
        prop_assert!(err < TOL_M, "{g:?} -> {back:?}: {err:e} m");
    }

    #[test]
    fn iterative_round_trip(g in geodetic_strategy()) {
        let p = ecef_from_geodetic(&g).unwrap();
        let back = geodetic_from_ecef_iterative(&p).unwrap();
        let err = geodetic_error_m(&g, &back);
        prop_assert!(err < TOL_M, "{g:?} -> {back:?}: {err:e} m");
    }
}

/// NED offsets from 1 mm to 200 km in every direction.
fn ned_offset_strategy() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -3.0f64..5.3)
        .prop_map(|(n, e, d, s)| Vector3::new(n, e, d) * 10f64.powf(s))
}

/// References anywhere, with extra weight within 1e-6 rad (6 m) of a pole; altitudes −1 km … 10 km
/// so that the NED points stay in the promised −10 km … 1000 km band.
fn reference_strategy() -> impl Strategy<Value = Geodetic> {
    let lat = prop_oneof![
        3 => -FRAC_PI_2..=FRAC_PI_2,
        1 => (0.0f64..1e-6).prop_map(|d| FRAC_PI_2 - d),
        1 => (0.0f64..1e-6).prop_map(|d| d - FRAC_PI_2),
        1 => Just(FRAC_PI_2),
    ];
    (lat, lon_strategy(), -1000.0f64..10_000.0).prop_map(|(la, lo, h)| Geodetic::new(la, lo, h))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2048, ..ProptestConfig::default() })]

    /// NED → ECEF → NED and NED → geodetic → NED about references anywhere.
    #[test]
    fn ned_round_trips(reference in reference_strategy(), q in ned_offset_strategy()) {
        let local = LocalNed::new(reference).unwrap();
        let back = local.ned_from_ecef(&local.ecef_from_ned(&q));
        prop_assert!((back - q).norm() < TOL_M, "ECEF: {q} -> {back}");
        let g = local.geodetic_from_ned(&q).unwrap();
        let back = local.ned_from_geodetic(&g).unwrap();
        prop_assert!((back - q).norm() < TOL_M, "geodetic: {q} -> {g:?} -> {back}");
    }

    /// geodetic → NED → geodetic about references anywhere.
    #[test]
    fn geodetic_ned_round_trip(reference in reference_strategy(), q in ned_offset_strategy()) {
        let local = LocalNed::new(reference).unwrap();
        let g = local.geodetic_from_ned(&q).unwrap();
        let back = local.geodetic_from_ned(&local.ned_from_geodetic(&g).unwrap()).unwrap();
        let err = geodetic_error_m(&g, &back);
        prop_assert!(err < TOL_M, "{g:?} -> {back:?}: {err:e} m");
    }

    /// The NED frame is right-handed and orthonormal, and Down is the ellipsoid normal: moving
    /// along D changes only the altitude.
    #[test]
    fn ned_axes_are_the_local_normal(reference in reference_strategy(), dd in -1000.0f64..1000.0) {
        let local = LocalNed::new(reference).unwrap();
        let r = ecef_from_ned_rotation(&local.reference());
        prop_assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-15);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-15);
        let g = local.geodetic_from_ned(&Vector3::new(0.0, 0.0, dd)).unwrap();
        // at the pole the longitude is free: compare in metres
        let expect = Geodetic::new(local.reference().lat_rad, local.reference().lon_rad, local.reference().alt_m - dd);
        prop_assert!(geodetic_error_m(&expect, &g) < TOL_M);
    }

    /// Eq. 22: r and θ reproduce the horizontal vector and the round trip is exact.
    #[test]
    fn cylindrical_round_trip(n in -1e4f64..1e4, e in -1e4f64..1e4, d in -1e3f64..1e3) {
        let v = Vector3::new(n, e, d);
        let c = Cylindrical::from_ned(&v);
        prop_assert!(c.r_m >= 0.0 && c.theta_rad > -PI - 1e-15 && c.theta_rad <= PI);
        prop_assert!((c.r_m - (n * n + e * e).sqrt()).abs() <= 1e-12 * c.r_m.max(1.0));
        prop_assert_eq!(c.d_m, d);
        // 1e-11 m: two roundings of r·sin θ at r ≤ 1.5e4 m
        prop_assert!((c.to_ned() - v).norm() < 1e-11, "{v} -> {c:?}");
    }

    /// Eq. 16: the helipad azimuth is the sum wrapped to (−π, π].
    #[test]
    fn azimuth_is_the_wrapped_sum(yaw in -10.0f64..10.0, rel in -10.0f64..10.0) {
        let a = helipad_azimuth_rad(yaw, rel);
        prop_assert!(a > -PI && a <= PI);
        let k = ((yaw + rel - a) / (2.0 * PI)).round();
        prop_assert!((yaw + rel - a - 2.0 * PI * k).abs() < 1e-12);
    }
}

#[test]
fn cylindrical_angle_convention() {
    // θ is measured from East towards North (the paper's atan(N/E))
    let east = Cylindrical::from_ned(&Vector3::new(0.0, 5.0, 0.0));
    let north = Cylindrical::from_ned(&Vector3::new(5.0, 0.0, 0.0));
    let west = Cylindrical::from_ned(&Vector3::new(0.0, -5.0, 0.0));
    let south = Cylindrical::from_ned(&Vector3::new(-5.0, 0.0, 0.0));
    assert_eq!(east.theta_rad, 0.0);
    assert_eq!(north.theta_rad, FRAC_PI_2);
    assert_eq!(west.theta_rad, PI);
    assert_eq!(south.theta_rad, -FRAC_PI_2);
    assert_eq!(Cylindrical::from_ned(&Vector3::zeros()).r_m, 0.0);
}

#[test]
fn azimuth_examples() {
    let deg = f64::to_radians;
    assert!((helipad_azimuth_rad(deg(170.0), deg(20.0)) - deg(-170.0)).abs() < 1e-12);
    assert!((helipad_azimuth_rad(deg(-90.0), deg(-90.0)) - PI).abs() < 1e-12, "−180° wraps to +180°");
    assert!((helipad_azimuth_rad(deg(30.0), deg(15.0)) - deg(45.0)).abs() < 1e-12);
}

#[test]
fn exact_axis_and_equator_points() {
    // ECEF points exactly on the polar axis and in the equatorial plane
    for z in [WGS84_B_M, -WGS84_B_M, WGS84_B_M + 1e6, -(WGS84_B_M - 1e4)] {
        let p = Vector3::new(0.0, 0.0, z);
        for g in [geodetic_from_ecef_zhu(&p).unwrap(), geodetic_from_ecef_iterative(&p).unwrap()] {
            assert_eq!(g.lat_rad, FRAC_PI_2.copysign(z));
            assert_eq!(g.lon_rad, 0.0);
            // 1e-8 m: rounding of U(1 − b²/(aV)) at |z| ≈ 7e6 m
            assert!((g.alt_m - (z.abs() - WGS84_B_M)).abs() < 1e-8, "{g:?}");
        }
    }
    for (x, y) in [(WGS84_A_M, 0.0), (-WGS84_A_M - 5e5, 0.0), (0.0, WGS84_A_M - 1e4), (-WGS84_A_M, -0.0)] {
        let p = Vector3::new(x, y, 0.0);
        for g in [geodetic_from_ecef_zhu(&p).unwrap(), geodetic_from_ecef_iterative(&p).unwrap()] {
            assert_eq!(g.lat_rad, 0.0);
            assert!(g.lon_rad > -PI && g.lon_rad <= PI, "longitude in (−π, π]: {g:?}");
            assert!((g.alt_m - (x.hypot(y) - WGS84_A_M)).abs() < 1e-8, "{g:?}");
        }
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    use GeodesyError::*;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(ecef_from_geodetic(&Geodetic::new(bad, 0.0, 0.0)), Err(NotFinite));
        assert_eq!(ecef_from_geodetic(&Geodetic::new(0.0, bad, 0.0)), Err(NotFinite));
        assert_eq!(ecef_from_geodetic(&Geodetic::new(0.0, 0.0, bad)), Err(NotFinite));
        assert_eq!(geodetic_from_ecef_zhu(&Vector3::new(bad, 0.0, 7e6)), Err(NotFinite));
        assert_eq!(geodetic_from_ecef_iterative(&Vector3::new(7e6, bad, 0.0)), Err(NotFinite));
        assert_eq!(LocalNed::new(Geodetic::new(0.0, bad, 0.0)), Err(NotFinite));
        let local = LocalNed::new(Geodetic::new(0.7, 0.1, 0.0)).unwrap();
        assert_eq!(local.geodetic_from_ned(&Vector3::new(0.0, bad, 0.0)), Err(NotFinite));
    }
    assert!(matches!(ecef_from_geodetic(&Geodetic::new(1.6, 0.0, 0.0)), Err(LatitudeOutOfRange { .. })));
    assert!(matches!(ecef_from_geodetic(&Geodetic::new(-1.571, 0.0, 0.0)), Err(LatitudeOutOfRange { .. })));
    assert!(matches!(ecef_from_geodetic(&Geodetic::new(0.0, 0.0, -2e6)), Err(AltitudeOutOfRange { .. })));
    assert!(matches!(ecef_from_geodetic(&Geodetic::new(0.0, 0.0, 1e9)), Err(AltitudeOutOfRange { .. })));
    assert!(matches!(geodetic_from_ecef_zhu(&Vector3::new(1.0, 2.0, 3.0)), Err(NearCentre { .. })));
    assert!(matches!(geodetic_from_ecef_iterative(&Vector3::zeros()), Err(NearCentre { .. })));
    assert!(matches!(geodetic_from_ecef_zhu(&Vector3::new(1e9, 0.0, 0.0)), Err(TooFar { .. })));
}

#[test]
fn documented_rules_for_edge_values() {
    // a latitude a rounding error beyond the pole is clamped, not rejected
    let g = Geodetic::new(FRAC_PI_2 + 1e-13, 0.4, 100.0);
    let p = ecef_from_geodetic(&g).unwrap();
    assert_eq!(p, ecef_from_geodetic(&Geodetic::new(FRAC_PI_2, 0.4, 100.0)).unwrap());
    assert_eq!(LocalNed::new(g).unwrap().reference().lat_rad, FRAC_PI_2);
    // longitude is periodic: 3π and π are the same meridian; outputs are in (−π, π]
    let a = ecef_from_geodetic(&Geodetic::new(0.3, 3.0 * PI, 0.0)).unwrap();
    let b = ecef_from_geodetic(&Geodetic::new(0.3, PI, 0.0)).unwrap();
    assert!((a - b).norm() < 1e-8);
    let back = geodetic_from_ecef_zhu(&Vector3::new(-7e6, -0.0, 0.0)).unwrap();
    assert_eq!(back.lon_rad, PI, "−π is reported as +π");
    // far but allowed: geostationary radius, still a round trip to 1e-6 m
    let geo = Geodetic::new(0.1, -1.0, 35_786_000.0);
    let back = geodetic_from_ecef_zhu(&ecef_from_geodetic(&geo).unwrap()).unwrap();
    assert!(geodetic_error_m(&geo, &back) < TOL_M);
}
