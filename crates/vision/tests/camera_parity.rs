//! Parity of the camera model with OpenCV on committed vectors (`tests/data/camera/`, generator
//! `tools/fixtures/camera.py`): `cv2.projectPoints` (pixels and its Jacobian) and
//! `cv2.undistortPoints` with convergence criteria, for the paper's Table 2 camera, OpenCV's
//! tutorial camera, a strongly distorted barrel lens and a pincushion lens.
//! No Python is needed to run these tests.
#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use nalgebra::Vector3;
use touchdown_vision::camera::CameraModel;

/// The parity budget for pixels (px).
const TOL_PX: f64 = 1e-6;

fn csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.filter(|l| !l.is_empty()).map(|l| l.split(',').map(str::to_owned).collect()).collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

fn cameras() -> Vec<(String, CameraModel)> {
    let (_, rows) = csv(include_str!("data/camera/cameras.csv"));
    rows.iter()
        .map(|r| {
            let v: Vec<f64> = r[1..10].iter().map(|s| num(s)).collect();
            let cam = CameraModel::new(
                v[0],
                v[1],
                v[2],
                v[3],
                [v[4], v[5], v[6], v[7], v[8]],
                r[10].parse().unwrap(),
                r[11].parse().unwrap(),
            )
            .unwrap();
            (r[0].clone(), cam)
        })
        .collect()
}

fn camera(name: &str) -> CameraModel {
    cameras().into_iter().find(|(n, _)| n == name).unwrap().1
}

#[test]
fn fixture_covers_the_paper_camera_and_a_strong_lens() {
    let names: Vec<String> = cameras().into_iter().map(|(n, _)| n).collect();
    assert!(names.contains(&"paper_table2".to_owned()) && names.contains(&"strong_barrel".to_owned()));
    let paper = camera("paper_table2");
    assert_eq!((paper.fx, paper.fy, paper.cx, paper.cy), (293.35, 293.31, 319.64, 239.64));
    assert_eq!(paper.dist, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4]);
}

#[test]
fn project_matches_cv2_project_points() {
    let (_, rows) = csv(include_str!("data/camera/project.csv"));
    assert!(rows.len() >= 400);
    let mut worst_px = 0.0f64;
    let mut worst_jac = 0.0f64;
    for (i, r) in rows.iter().enumerate() {
        let cam = camera(&r[0]);
        let v: Vec<f64> = r[1..].iter().map(|s| num(s)).collect();
        let rvec = Vector3::new(v[0], v[1], v[2]);
        let tvec = Vector3::new(v[3], v[4], v[5]);
        let p = Vector3::new(v[6], v[7], v[8]);
        let out = cam.project_with_jacobians(&rvec, &tvec, &p).unwrap();
        let err = (out.pixel[0] - v[9]).abs().max((out.pixel[1] - v[10]).abs());
        worst_px = worst_px.max(err);
        assert!(err < TOL_PX, "row {i} ({}): {:?} vs ({}, {})", r[0], out.pixel, v[9], v[10]);
        // OpenCV's 2×15 Jacobian: rvec, tvec, fx fy, cx cy, k1 k2 p1 p2 k3 = our pose then intrinsics.
        // Both are analytic in f64 (observed agreement ≈ 3e-14); 1e-9 relative to the row scale allows for the different
        // order of operations (OpenCV differentiates the Rodrigues matrix, we use the SO(3) right
        // Jacobian) while any wrong term would be off by O(1).
        let jac = &v[11..];
        for row in 0..2 {
            let scale = 1.0 + jac[row * 15..row * 15 + 15].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for col in 0..15 {
                let ours =
                    if col < 6 { out.d_pixel_d_pose[(row, col)] } else { out.d_pixel_d_intrinsics[(row, col - 6)] };
                let e = (ours - jac[row * 15 + col]).abs() / scale;
                worst_jac = worst_jac.max(e);
                assert!(e < 1e-9, "row {i} ({}) J[{row}][{col}]: ours {ours} OpenCV {}", r[0], jac[row * 15 + col]);
            }
        }
    }
    eprintln!("projectPoints parity: worst pixel {worst_px:.2e} px, worst Jacobian {worst_jac:.2e} (relative)");
}

#[test]
fn undistort_matches_cv2_undistort_points() {
    let (_, rows) = csv(include_str!("data/camera/undistort.csv"));
    assert!(rows.len() >= 1000);
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (i, r) in rows.iter().enumerate() {
        let cam = camera(&r[0]);
        let v: Vec<f64> = r[1..].iter().map(|s| num(s)).collect();
        let [x, y] = cam.undistort_pixel([v[0], v[1]]).unwrap_or_else(|e| panic!("row {i} ({}): {e}", r[0]));
        // our own answer reprojects onto the pixel (the stopping rule is ≈ 1e-11 px)
        let back = cam.project(&[x, y, 1.0]).unwrap();
        assert!((back[0] - v[0]).abs() < 1e-9 && (back[1] - v[1]).abs() < 1e-9, "row {i}: {back:?}");
        // compare with OpenCV where OpenCV's own answer reprojects within 1e-9 px (all rows at
        // the time of writing: PROVENANCE.md), as ideal pixels: (x, y) scaled by the focal lengths
        if v[4] < 1e-9 {
            compared += 1;
            let err = ((x - v[2]) * cam.fx).abs().max(((y - v[3]) * cam.fy).abs());
            worst = worst.max(err);
            assert!(err < TOL_PX, "row {i} ({}): ({x}, {y}) vs ({}, {}) = {err:e} px", r[0], v[2], v[3]);
        }
    }
    assert!(compared * 10 >= rows.len() * 9, "OpenCV converged on only {compared} of {} rows", rows.len());
    eprintln!("undistortPoints parity: worst {worst:.2e} px over {compared} pixels");
}
