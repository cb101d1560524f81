//! IPPE on real corners: the markers OpenCV's ArucoDetector (SUBPIX) finds on OpenCV's ChArUco
//! tutorial photos, through the camera calibrated from those photos
//! (`tests/data/pose/ippe_real.json`, written by `tools/fixtures/pose.py` from
//! `../shared/data/real/aruco/`, provenance in `tests/data/pose/README.md`).
//!
//! Checks parity with `cv2.solvePnPGeneric(SOLVEPNP_IPPE_SQUARE)` on real, noisy corners with a
//! strongly distorted lens (k3 ≈ 3), and a physical fact no reference is needed for: the markers of
//! one board are coplanar, so their normals agree.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use nalgebra::Vector3;
use serde_json::Value;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::pose::{Undistortion, solve_square, solve_square_with};
use touchdown_vision::rodrigues::matrix_from_rvec;

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap())
}

#[test]
fn real_corners_parity_and_coplanar_board() {
    let root: Value = serde_json::from_str(include_str!("data/pose/ippe_real.json")).unwrap();
    let cam = &root["camera"];
    let f = |k: &str| cam[k].as_f64().unwrap();
    let d: Vec<f64> = cam["dist"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let camera =
        CameraModel::new(f("fx"), f("fy"), f("cx"), f("cy"), [d[0], d[1], d[2], d[3], d[4]], 640, 480).unwrap();
    let side = root["marker_length_m"].as_f64().unwrap();
    let markers = root["markers"].as_array().unwrap();
    assert!(markers.len() >= 60);
    // per image: (normal of best, normal of alternative, ambiguity ratio)
    type Normals = Vec<(Vector3<f64>, Vector3<f64>, f64)>;
    let mut by_image: std::collections::BTreeMap<String, Normals> = Default::default();
    let (mut worst_exact, mut worst_cv) = (0.0f64, 0.0f64);
    for m in markers {
        let mut corners = [[0.0; 2]; 4];
        for (dst, src) in corners.iter_mut().zip(m["corners"].as_array().unwrap()) {
            *dst = [src[0].as_f64().unwrap(), src[1].as_f64().unwrap()];
        }
        let id = m["id"].as_u64().unwrap();
        let sol = solve_square(&corners, side, &camera).unwrap_or_else(|e| panic!("marker {id}: {e}"));
        let compat = solve_square_with(&corners, side, &camera, Undistortion::OpenCvSolvePnp).unwrap();
        // Best solution against OpenCV's first. Real 20–60 px markers can be near-ambiguous, so
        // the solution with OpenCV's order is picked by which of ours is closest.
        let diff = |a: (Vector3<f64>, Vector3<f64>), r: &Value, t: &Value| {
            let dr = (matrix_from_rvec(&a.0) - matrix_from_rvec(&v3(r))).abs().max();
            let dt = (a.1 - v3(t)).norm() / v3(t).norm();
            dr.max(dt)
        };
        let pair_diff = |s: &touchdown_vision::pose::SquarePose, rs: &Value, ts: &Value| {
            let (b, a) = ((s.best.rvec, s.best.tvec), (s.alternative.rvec, s.alternative.tvec));
            let straight = diff(b, &rs[0], &ts[0]).max(diff(a, &rs[1], &ts[1]));
            let swapped = diff(b, &rs[1], &ts[1]).max(diff(a, &rs[0], &ts[0]));
            straight.min(swapped)
        };
        let e = pair_diff(&sol, &m["exact_rvecs"], &m["exact_tvecs"]);
        let c = pair_diff(&compat, &m["cv_rvecs"], &m["cv_tvecs"]);
        worst_exact = worst_exact.max(e);
        worst_cv = worst_cv.max(c);
        // same tolerances and reasons as tests/pose_opencv.rs
        assert!(e < 1e-9, "marker {id}: {e:e} from OpenCV IPPE on converged undistortion");
        assert!(c < 1e-6, "marker {id}: {c:e} from cv2.solvePnP");
        let normal = |r: &Vector3<f64>| matrix_from_rvec(r).column(2).into_owned();
        by_image.entry(m["image"].as_str().unwrap().to_string()).or_default().push((
            normal(&sol.best.rvec),
            normal(&sol.alternative.rvec),
            sol.ambiguity_ratio,
        ));
    }
    // Coplanarity: the board normal is the median direction (component-wise median of the best
    // normals, robust to the flipped poses); every marker has one of its two IPPE solutions
    // within 10° of it (worst seen 9.3°: 20–60 px markers, where a corner error of 0.3 px tilts
    // the pose by several degrees). The best-by-reprojection solution is the flipped one for
    // 15 of the 68 markers — the planar ambiguity OpenCV users report (identical in OpenCV).
    let mut flipped = 0;
    let mut worst_deg = 0.0f64;
    for (image, normals) in &by_image {
        let median = |k: usize| {
            let mut v: Vec<f64> = normals.iter().map(|n| n.0[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let board = Vector3::new(median(0), median(1), median(2)).normalize();
        for (best, alt, ratio) in normals {
            let angle = |n: &Vector3<f64>| n.dot(&board).clamp(-1.0, 1.0).acos().to_degrees();
            let (b, a) = (angle(best), angle(alt));
            assert!(b.min(a) < 10.0, "{image}: neither solution within 10° of the board ({b:.1}°, {a:.1}°)");
            if b > a {
                flipped += 1;
                // the ambiguity ratio flags every flip seen on these photos (all ≥ 0.30)
                assert!(*ratio > 0.25, "{image}: best pose flipped ({b:.1}° vs {a:.1}°) at ambiguity ratio {ratio:.2}");
            }
            // choosing by a normal prior (here the board's, on a vehicle the ground normal from the
            // attitude) always picks the solution on the board
            let chosen = if best.dot(&board) >= alt.dot(&board) { b } else { a };
            assert!(chosen < 10.0);
            worst_deg = worst_deg.max(b.min(a));
        }
    }
    eprintln!(
        "real corners: {} markers, vs OpenCV IPPE (converged undistortion) {worst_exact:.1e}, vs solvePnP {worst_cv:.1e}; \
         worst normal deviation {worst_deg:.1}°, {flipped} best poses flipped",
        markers.len()
    );
}
