//! Parity of the geodesy with two independent peers, pymap3d and pyproj (PROJ), on the committed
//! vectors of `tests/data/geodesy/` (generator: `tools/fixtures/geodesy.py`, whose header describes
//! every column). No Python is needed to run these tests.
//!
//! Tolerance: 1e-6 m everywhere (the budget). ECEF and NED results are compared as
//! Euclidean distances in metres; geodetic results are compared with the angles converted to
//! metres on the ellipsoid (Δφ·(M + h) north, Δλ·(N + h)·cos φ east, Δh up), so that a
//! longitude difference at a pole, where the longitude is undefined, counts as the 0 m it is.
//!
//! Inverse conversions (ECEF → geodetic, NED → geodetic) are where the peers themselves are not
//! exact: `pymap3d.ecef2geodetic` (You 2000, one correction step) is off by up to ≈ 8 mm at
//! 1000 km altitude, and PROJ's inverse is off by a few µm for some points below the ellipsoid or
//! near the poles. The arbiter is the forward conversion, on which all three implementations agree
//! to 4e-9 m: a geodetic result is trusted when `ecef_from_geodetic(result)` reproduces the ECEF
//! point within [`TRUSTED_M`]. We require agreement within 1e-6 m with every peer result that is
//! trusted, and for the untrusted ones that ours reproduces the point better than the peer. The
//! counts are printed and bounded, so a regression in either direction shows (PARITY.md).
#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use nalgebra::Vector3;
use std::f64::consts::PI;
use touchdown_core::geodesy::*;

/// The parity budget (m).
const TOL_M: f64 = 1e-6;
/// A peer's inverse result is trusted when it reproduces the point within this (m): half the
/// budget, so that "trusted peer" and "ours" (≈ 1e-8 m) can only differ by < 1e-6 m if ours is right.
const TRUSTED_M: f64 = 0.5e-6;

/// How far the forward conversion of `g` lands from the ECEF point `p` (m).
fn residual_m(g: &Geodetic, p: &Vector3<f64>) -> f64 {
    (ecef_from_geodetic(g).unwrap() - p).norm()
}

/// Checks `ours` against one peer's inverse result by the rule of the module doc; returns whether
/// the peer was trusted.
fn check_inverse(what: &str, ours: &Geodetic, peer: &Geodetic, p: &Vector3<f64>) -> bool {
    let ours_res = residual_m(ours, p);
    assert!(ours_res < 1e-7, "{what}: ours does not reproduce the point ({ours_res:e} m)");
    let peer_res = residual_m(peer, p);
    if peer_res < TRUSTED_M {
        let err = geodetic_error_m(peer, ours);
        assert!(err < TOL_M, "{what}: {err:e} m from a trusted peer");
        true
    } else {
        assert!(ours_res < peer_res, "{what}: untrusted peer ({peer_res:e} m) but ours is no better");
        false
    }
}

struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn parse(text: &str) -> Table {
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
        let rows: Vec<Vec<f64>> = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
            .collect();
        assert!(rows.iter().all(|r| r.len() == header.len()));
        Table { header, rows }
    }
    fn col(&self, name: &str) -> usize {
        self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
    }
    /// The three columns `a, b, c` of row `i`.
    fn v3(&self, i: usize, a: &str, b: &str, c: &str) -> [f64; 3] {
        [self.rows[i][self.col(a)], self.rows[i][self.col(b)], self.rows[i][self.col(c)]]
    }
}

fn geodetic_error_m(a: &Geodetic, b: &Geodetic) -> f64 {
    let s = a.lat_rad.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    let n = WGS84_A_M / w;
    let m = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w);
    let mut dlon = b.lon_rad - a.lon_rad;
    if dlon.abs() > PI {
        dlon -= (2.0 * PI).copysign(dlon);
    }
    let north = (b.lat_rad - a.lat_rad) * (m + a.alt_m);
    let east = dlon * (n + a.alt_m) * a.lat_rad.cos();
    north.hypot(east).hypot(b.alt_m - a.alt_m)
}

fn g3(v: [f64; 3]) -> Geodetic {
    Geodetic::new(v[0], v[1], v[2])
}
fn e3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn geodetic_ecef() -> Table {
    Table::parse(include_str!("data/geodesy/geodetic_ecef.csv"))
}
fn ned() -> Table {
    Table::parse(include_str!("data/geodesy/ned.csv"))
}

#[test]
fn fixtures_are_large_enough() {
    assert!(geodetic_ecef().rows.len() >= 1000);
    assert!(ned().rows.len() >= 1000);
}

#[test]
fn geodetic_to_ecef_matches_pymap3d_and_pyproj() {
    let t = geodetic_ecef();
    let mut worst = 0.0f64;
    for i in 0..t.rows.len() {
        let g = g3(t.v3(i, "lat", "lon", "h"));
        let ours = ecef_from_geodetic(&g).unwrap();
        for peer in [t.v3(i, "x_pm", "y_pm", "z_pm"), t.v3(i, "x_pj", "y_pj", "z_pj")] {
            let err = (ours - e3(peer)).norm();
            worst = worst.max(err);
            assert!(err < TOL_M, "row {i} {g:?}: {err:e} m from {peer:?}");
        }
    }
    eprintln!("geodetic->ECEF: worst {worst:.2e} m over {} rows", t.rows.len());
}

#[test]
fn ecef_to_geodetic_matches_pyproj_and_pymap3d() {
    let t = geodetic_ecef();
    let mut untrusted = [0usize; 2];
    let mut worst = 0.0f64;
    for i in 0..t.rows.len() {
        let truth = g3(t.v3(i, "lat", "lon", "h"));
        let p = e3(t.v3(i, "x_pj", "y_pj", "z_pj"));
        let peers = [g3(t.v3(i, "lat_pj", "lon_pj", "h_pj")), g3(t.v3(i, "lat_pm", "lon_pm", "h_pm"))];
        for ours in [geodetic_from_ecef_zhu(&p).unwrap(), geodetic_from_ecef_iterative(&p).unwrap()] {
            // the generating input is known here: the strongest check
            let err = geodetic_error_m(&truth, &ours);
            worst = worst.max(err);
            assert!(err < TOL_M, "row {i}: {err:e} m from the generating input");
            for (k, peer) in peers.iter().enumerate() {
                untrusted[k] += usize::from(!check_inverse(&format!("row {i} peer {k}"), &ours, peer, &p));
            }
        }
    }
    let n = t.rows.len();
    eprintln!(
        "ECEF->geodetic: worst {worst:.2e} m from the input; untrusted peer results: pyproj {}, pymap3d {} of {n}",
        untrusted[0] / 2,
        untrusted[1] / 2
    );
    // Both peers lose accuracy with altitude (mm at 1000 km; ≈ 1 µm for PROJ even near the
    // surface), so about a third of these rows arbitrate by the forward map instead (PARITY.md
    // gives the counts); the peers must still be the direct comparison on most rows.
    assert!(untrusted[0] / 2 < n / 2 && untrusted[1] / 2 < n / 2, "{untrusted:?}");
}

#[test]
fn ned_conversions_match_pymap3d_and_pyproj() {
    let t = ned();
    let mut worst = [0.0f64; 4];
    let mut untrusted = [0usize; 2];
    for i in 0..t.rows.len() {
        let reference = g3(t.v3(i, "lat0", "lon0", "h0"));
        let local = LocalNed::new(reference).unwrap();
        let g = g3(t.v3(i, "lat", "lon", "h"));

        // geodetic -> NED
        let ours = local.ned_from_geodetic(&g).unwrap();
        for peer in [t.v3(i, "n_pm", "e_pm", "d_pm"), t.v3(i, "n_pj", "e_pj", "d_pj")] {
            let err = (ours - e3(peer)).norm();
            worst[0] = worst[0].max(err);
            assert!(err < TOL_M, "row {i}: geodetic->NED {err:e} m from {peer:?}");
        }
        // ECEF -> NED (of pyproj's ECEF of the point, against pymap3d.ecef2ned)
        let p = ecef_from_geodetic(&g).unwrap();
        let err = (local.ned_from_ecef(&p) - e3(t.v3(i, "rn_pm", "re_pm", "rd_pm"))).norm();
        worst[1] = worst[1].max(err);
        assert!(err < TOL_M, "row {i}: ECEF->NED {err:e} m");

        // NED -> ECEF
        let q = e3(t.v3(i, "qn", "qe", "qd"));
        let ours = local.ecef_from_ned(&q);
        for peer in [t.v3(i, "qx_pm", "qy_pm", "qz_pm"), t.v3(i, "qx_pj", "qy_pj", "qz_pj")] {
            let err = (ours - e3(peer)).norm();
            worst[2] = worst[2].max(err);
            assert!(err < TOL_M, "row {i}: NED->ECEF {err:e} m");
        }
        // NED -> geodetic (both peers go through their inverse: rule of the module doc)
        let ours = local.geodetic_from_ned(&q).unwrap();
        let p = local.ecef_from_ned(&q);
        for (k, peer) in
            [g3(t.v3(i, "qlat_pj", "qlon_pj", "qh_pj")), g3(t.v3(i, "qlat_pm", "qlon_pm", "qh_pm"))].iter().enumerate()
        {
            untrusted[k] += usize::from(!check_inverse(&format!("row {i} NED->geodetic peer {k}"), &ours, peer, &p));
        }
        worst[3] = worst[3].max(residual_m(&ours, &p));
    }
    eprintln!("NED->geodetic: untrusted peer results: pyproj {}, pymap3d {}", untrusted[0], untrusted[1]);
    assert!(untrusted[0] < t.rows.len() / 10 && untrusted[1] < t.rows.len() / 10, "{untrusted:?}");
    eprintln!(
        "NED: worst geodetic->NED {:.2e}, ECEF->NED {:.2e}, NED->ECEF {:.2e} m, NED->geodetic residual {:.2e} m",
        worst[0], worst[1], worst[2], worst[3]
    );
}
