//! Camera model properties: validation, undistortion round trips and convergence, and the
//! analytic Jacobians against central finite differences (value parity with OpenCV lives in
//! `camera_parity.rs`).
#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use nalgebra::{SMatrix, Vector3};
use proptest::prelude::*;
use touchdown_vision::camera::{CameraError, CameraModel};

/// The paper's Table 2 camera (640×480).
fn paper_camera() -> CameraModel {
    CameraModel::new(293.35, 293.31, 319.64, 239.64, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4], 640, 480)
        .unwrap()
}

/// A strongly distorted wide-angle lens (barrel, 1280×960).
fn fisheye_like_camera() -> CameraModel {
    CameraModel::new(600.0, 605.0, 641.3, 478.9, [-0.35, 0.12, 1.5e-3, -2.0e-3, 0.0], 1280, 960).unwrap()
}

/// OpenCV's tutorial camera (crates/vision/tests/data/camera/opencv_tutorial_camera_params.yml).
fn tutorial_camera() -> CameraModel {
    CameraModel::new(628.158, 628.156, 324.099, 260.908, [0.0995485, -0.206384, 0.00754589, 0.00336531, 0.0], 640, 480)
        .unwrap()
}

fn cameras() -> [CameraModel; 3] {
    [paper_camera(), fisheye_like_camera(), tutorial_camera()]
}

#[test]
fn new_rejects_invalid_parameters() {
    let d = [0.0; 5];
    assert_eq!(CameraModel::new(f64::NAN, 1.0, 0.0, 0.0, d, 1, 1), Err(CameraError::NotFinite { field: "fx" }));
    assert_eq!(CameraModel::new(1.0, 1.0, f64::INFINITY, 0.0, d, 1, 1), Err(CameraError::NotFinite { field: "cx" }));
    assert_eq!(
        CameraModel::new(1.0, 1.0, 0.0, 0.0, [0.0, 0.0, 0.0, f64::NAN, 0.0], 1, 1),
        Err(CameraError::NotFinite { field: "p2" })
    );
    assert!(matches!(CameraModel::new(0.0, 1.0, 0.0, 0.0, d, 1, 1), Err(CameraError::NonPositiveFocal { .. })));
    assert!(matches!(CameraModel::new(1.0, -1.0, 0.0, 0.0, d, 1, 1), Err(CameraError::NonPositiveFocal { .. })));
    assert!(matches!(CameraModel::new(1.0, 1.0, 0.0, 0.0, d, 0, 1), Err(CameraError::ZeroSize { .. })));
    assert!(matches!(CameraModel::new(1.0, 1.0, 0.0, 0.0, d, 1, 0), Err(CameraError::ZeroSize { .. })));
    assert!(CameraModel::new(1.0, 1.0, -5.0, 0.0, d, 1, 1).is_ok(), "a principal point outside the image is legal");
}

#[test]
fn undistort_rejects_non_finite_input() {
    let cam = paper_camera();
    assert_eq!(cam.undistort_pixel([f64::NAN, 1.0]), Err(CameraError::NotFinite { field: "pixel" }));
    assert!(cam.undistort_normalized(0.0, f64::INFINITY).is_err());
    assert!(cam.unproject([1.0, f64::NEG_INFINITY]).is_err());
}

#[test]
fn undistort_every_pixel_of_every_image_round_trips() {
    // A 33×25 grid over the full image including the corners of each camera.
    for cam in cameras() {
        for i in 0..=32 {
            for j in 0..=24 {
                let px = [i as f64 * (cam.width as f64 - 1.0) / 32.0, j as f64 * (cam.height as f64 - 1.0) / 24.0];
                let [x, y] = cam.undistort_pixel(px).unwrap_or_else(|e| panic!("{cam:?} at {px:?}: {e}"));
                let back = cam.project(&[x, y, 1.0]).unwrap();
                // 1e-9 px: the stopping rule is 1e-14 normalised (≈ 1e-11 px) plus rounding in project
                assert!((back[0] - px[0]).abs() < 1e-9 && (back[1] - px[1]).abs() < 1e-9, "{px:?} -> {back:?}");
            }
        }
    }
}

#[test]
fn undistort_beyond_the_fold_over_is_an_error_not_a_wrong_number() {
    // Barrel k1 = −0.35 alone: r(1 − 0.35 r²) peaks at r = 1/√1.05 ≈ 0.976 with r_d ≈ 0.651.
    // A distorted radius of 0.8 has no preimage.
    let cam = CameraModel::new(500.0, 500.0, 320.0, 240.0, [-0.35, 0.0, 0.0, 0.0, 0.0], 640, 480).unwrap();
    assert!(matches!(cam.undistort_normalized(0.8, 0.0), Err(CameraError::UndistortNotConverged { .. })));
    assert!(matches!(cam.undistort_normalized(0.5, 0.5), Err(CameraError::UndistortNotConverged { .. })));
    // just inside the peak it converges and is on the invertible branch
    let [x, _] = cam.undistort_normalized(0.64, 0.0).unwrap();
    assert!(x < 0.976, "x = {x} is on the invertible branch");
}

proptest! {
    /// distort → undistort returns the point for the paper camera anywhere in its field of view
    /// (and beyond: normalised radius up to 1.5 ≈ 56°).
    #[test]
    fn undistort_inverts_distort_paper(x in -1.1f64..1.1, y in -1.1f64..1.1) {
        let cam = paper_camera();
        let (xd, yd) = cam.distort_normalized(x, y);
        let [ux, uy] = cam.undistort_normalized(xd, yd).unwrap();
        // 1e-12: Newton stops at a residual of 1e-14·max(1,|x_d|) and the Jacobian is ≈ 1 here
        prop_assert!((ux - x).abs() < 1e-12 && (uy - y).abs() < 1e-12, "({x},{y}) -> ({ux},{uy})");
    }

    /// Same for the strongly distorted lens (its radial map is increasing for every radius: the
    /// derivative 1 − 1.05 r² + 0.6 r⁴ has no real root), out to radius 1.5 (≈ 56°).
    #[test]
    fn undistort_inverts_distort_strong(r in 0.0f64..1.5, a in -3.2f64..3.2) {
        let cam = fisheye_like_camera();
        let (x, y) = (r * a.cos(), r * a.sin());
        let (xd, yd) = cam.distort_normalized(x, y);
        let [ux, uy] = cam.undistort_normalized(xd, yd).unwrap();
        // the inverse amplifies the residual by 1/σ_min(J) ≤ 10 here: 1e-12 leaves margin
        prop_assert!((ux - x).abs() < 1e-12 && (uy - y).abs() < 1e-12, "({x},{y}) -> ({ux},{uy})");
    }
}

/// Central differences with step h: error O(h²·f''') + O(ε/h). h = 1e-6 relative to the
/// parameter's scale keeps both below ≈ 1e-7 of the derivative's scale.
fn central_diff<F: Fn(f64) -> [f64; 2]>(f: F, at: f64) -> [f64; 2] {
    let h = 1e-6 * at.abs().max(1.0);
    let (a, b) = (f(at + h), f(at - h));
    [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
}

/// Compares an analytic 2×N Jacobian column by column, relative to the column's size:
/// tolerance 1e-6·(1 + |column|), well above the finite-difference error and far below any
/// real bug (a wrong sign or factor changes the column by O(1)).
fn assert_columns_close(name: &str, analytic: &[[f64; 2]], numeric: &[[f64; 2]]) {
    for (k, (a, n)) in analytic.iter().zip(numeric).enumerate() {
        let scale = 1.0 + n[0].abs().max(n[1].abs());
        let err = (a[0] - n[0]).abs().max((a[1] - n[1]).abs());
        assert!(err < 1e-6 * scale, "{name} column {k}: analytic {a:?} numeric {n:?}");
    }
}

fn pose_cases() -> Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    vec![
        (Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.1, -0.05, 2.0), Vector3::new(0.5, 0.5, 0.0)),
        (Vector3::new(2.9, 0.4, -0.3), Vector3::new(-0.3, 0.2, 4.0), Vector3::new(-0.4, 0.2, 0.1)),
        // tiny rotation: the series branch of the right Jacobian
        (Vector3::new(1e-6, -2e-6, 5e-7), Vector3::new(0.2, 0.1, 1.5), Vector3::new(0.3, -0.6, 0.0)),
        // zero rotation exactly
        (Vector3::zeros(), Vector3::new(0.0, 0.0, 3.0), Vector3::new(-1.0, 0.7, 0.2)),
    ]
}

#[test]
fn pose_jacobian_matches_finite_differences() {
    for cam in cameras() {
        for (rvec, tvec, p) in pose_cases() {
            let jac = cam.project_with_jacobians(&rvec, &tvec, &p).unwrap();
            let px = |r: Vector3<f64>, t: Vector3<f64>| cam.project_with_jacobians(&r, &t, &p).unwrap().pixel;
            let mut numeric = Vec::new();
            for k in 0..6 {
                numeric.push(central_diff(
                    |v| {
                        let (mut r, mut t) = (rvec, tvec);
                        if k < 3 {
                            r[k] = v
                        } else {
                            t[k - 3] = v
                        }
                        px(r, t)
                    },
                    if k < 3 { rvec[k] } else { tvec[k - 3] },
                ));
            }
            assert_columns_close("pose", &columns(&jac.d_pixel_d_pose), &numeric);
            assert_eq!(jac.pixel, {
                let pc = touchdown_vision::rodrigues::matrix_from_rvec(&rvec) * p + tvec;
                cam.project(&[pc.x, pc.y, pc.z]).unwrap()
            });
        }
    }
}

#[test]
fn intrinsics_jacobian_matches_finite_differences() {
    for cam in cameras() {
        for (rvec, tvec, p) in pose_cases() {
            let jac = cam.project_with_jacobians(&rvec, &tvec, &p).unwrap();
            let mut numeric = Vec::new();
            for k in 0..9 {
                let get =
                    |c: &CameraModel| [c.fx, c.fy, c.cx, c.cy, c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]];
                let at = get(&cam)[k];
                numeric.push(central_diff(
                    |v| {
                        let mut c = cam;
                        match k {
                            0 => c.fx = v,
                            1 => c.fy = v,
                            2 => c.cx = v,
                            3 => c.cy = v,
                            _ => c.dist[k - 4] = v,
                        }
                        c.project_with_jacobians(&rvec, &tvec, &p).unwrap().pixel
                    },
                    at,
                ));
            }
            assert_columns_close("intrinsics", &columns(&jac.d_pixel_d_intrinsics), &numeric);
        }
    }
}

#[test]
fn point_jacobians_match_finite_differences() {
    for cam in cameras() {
        for (rvec, tvec, p) in pose_cases() {
            let jac = cam.project_with_jacobians(&rvec, &tvec, &p).unwrap();
            let numeric: Vec<[f64; 2]> = (0..3)
                .map(|k| {
                    central_diff(
                        |v| {
                            let mut q = p;
                            q[k] = v;
                            cam.project_with_jacobians(&rvec, &tvec, &q).unwrap().pixel
                        },
                        p[k],
                    )
                })
                .collect();
            assert_columns_close("object point", &columns(&jac.d_pixel_d_object_point), &numeric);

            let pc = touchdown_vision::rodrigues::matrix_from_rvec(&rvec) * p + tvec;
            let pc = [pc.x, pc.y, pc.z];
            let (pixel, d_pc) = cam.project_with_point_jacobian(&pc).unwrap();
            assert_eq!(Some(pixel), cam.project(&pc));
            let numeric: Vec<[f64; 2]> = (0..3)
                .map(|k| {
                    central_diff(
                        |v| {
                            let mut q = pc;
                            q[k] = v;
                            cam.project(&q).unwrap()
                        },
                        pc[k],
                    )
                })
                .collect();
            assert_columns_close("camera point", &columns(&d_pc), &numeric);
        }
    }
}

#[test]
fn jacobians_are_none_behind_the_camera_or_for_non_finite_input() {
    let cam = paper_camera();
    let r = Vector3::zeros();
    assert!(cam.project_with_jacobians(&r, &Vector3::new(0.0, 0.0, -1.0), &Vector3::zeros()).is_none());
    assert!(cam.project_with_jacobians(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::z(), &Vector3::zeros()).is_none());
    assert!(cam.project_with_point_jacobian(&[0.0, 0.0, 0.0]).is_none());
}

fn columns<const N: usize>(m: &SMatrix<f64, 2, N>) -> Vec<[f64; 2]> {
    (0..N).map(|k| [m[(0, k)], m[(1, k)]]).collect()
}
