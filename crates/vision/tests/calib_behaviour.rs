//! Calibration behaviour: OpenCV-like flags, bad input, degenerate views, outlier flagging,
//! determinism. Views are exact projections through the paper's Table 2 camera with the poses of
//! the synthetic fixture (tests/data/chessboard/synthetic_table2.json).
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod chessboard_common;
use chessboard_common::*;
use nalgebra::Vector3;
use touchdown_vision::calibrate::{CalibrationError, CalibrationOptions, calibrate, chessboard_object_points};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::rodrigues::{matrix_from_rvec, rvec_from_matrix};

fn table2() -> CameraModel {
    CameraModel::new(293.35, 293.31, 319.64, 239.64, [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4], 640, 480)
        .expect("valid")
}

fn project(cam: &CameraModel, rvec: &Vector3<f64>, tvec: &Vector3<f64>, obj: &[[f64; 3]]) -> Vec<[f64; 2]> {
    let r = matrix_from_rvec(rvec);
    obj.iter()
        .map(|p| {
            let pc = r * Vector3::new(p[0], p[1], p[2]) + tvec;
            cam.project(&[pc.x, pc.y, pc.z]).expect("in front")
        })
        .collect()
}

fn poses() -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let fx = json("synthetic_table2.json");
    fx["views"]
        .as_array()
        .expect("views")
        .iter()
        .map(|v| {
            let r: Vec<f64> = v["rvec"].as_array().expect("rvec").iter().map(|x| x.as_f64().expect("f")).collect();
            let t: Vec<f64> = v["tvec"].as_array().expect("tvec").iter().map(|x| x.as_f64().expect("f")).collect();
            (Vector3::new(r[0], r[1], r[2]), Vector3::new(t[0], t[1], t[2]))
        })
        .collect()
}

/// Deterministic N(0, 1) samples (LCG + Box–Muller).
struct Noise(u64);
impl Noise {
    fn gauss(&mut self) -> f64 {
        let mut u = || {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / ((1u64 << 53) as f64)
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

fn views(cam: &CameraModel, noise_px: f64, seed: u64) -> (Vec<Vec<[f64; 2]>>, Vec<[f64; 3]>) {
    let obj = chessboard_object_points(8, 5, 0.2);
    let mut n = Noise(seed);
    let v = poses()
        .iter()
        .map(|(r, t)| {
            project(cam, r, t, &obj)
                .iter()
                .map(|p| [p[0] + noise_px * n.gauss(), p[1] + noise_px * n.gauss()])
                .collect()
        })
        .collect();
    (v, obj)
}

/// Noise-free views: the exact camera back to 1e-6 px / 1e-8 (the LM converges to the exact
/// minimum; the residue is the stopping rule), RMS ≈ 0.
#[test]
fn exact_views_give_the_exact_camera() {
    let cam = table2();
    let (v, obj) = views(&cam, 0.0, 0);
    let c = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect("ok");
    assert!(c.rms_px < 1e-6, "rms {}", c.rms_px);
    assert!((c.camera.fx - cam.fx).abs() < 1e-6 && (c.camera.fy - cam.fy).abs() < 1e-6);
    assert!((c.camera.cx - cam.cx).abs() < 1e-6 && (c.camera.cy - cam.cy).abs() < 1e-6);
    for i in 0..5 {
        assert!((c.camera.dist[i] - cam.dist[i]).abs() < 1e-8, "dist {i}: {} vs {}", c.camera.dist[i], cam.dist[i]);
    }
}

/// OpenCV-like flags hold their parameters exactly and give them σ = 0.
#[test]
fn flags_fix_what_they_say() {
    let cam = table2();
    let (v, obj) = views(&cam, 0.1, 1);
    let o = CalibrationOptions { fix_k3: true, zero_tangent_dist: true, ..Default::default() };
    let c = calibrate(&v, &obj, (640, 480), &o).expect("ok");
    assert_eq!((c.camera.dist[2], c.camera.dist[3], c.camera.dist[4]), (0.0, 0.0, 0.0));
    assert_eq!((c.std_intrinsics[6], c.std_intrinsics[7], c.std_intrinsics[8]), (0.0, 0.0, 0.0));
    let o = CalibrationOptions { fix_principal_point: true, ..Default::default() };
    let c = calibrate(&v, &obj, (640, 480), &o).expect("ok");
    assert_eq!((c.camera.cx, c.camera.cy), (319.5, 239.5), "image centre (w−1)/2, (h−1)/2");
    assert_eq!((c.std_intrinsics[2], c.std_intrinsics[3]), (0.0, 0.0));
    let o = CalibrationOptions { fix_aspect_ratio: Some(1.0), ..Default::default() };
    let c = calibrate(&v, &obj, (640, 480), &o).expect("ok");
    assert_eq!(c.camera.fx, c.camera.fy);
    // the true ratio is 1.00014 (a 0.04 px difference, far below σ): the focal is the mean focal
    // within 3σ, and fx's σ is fy's (fx = 1 · fy)
    assert!((c.camera.fx - 293.33).abs() < 3.0 * c.std_intrinsics[1], "fx {} σ {}", c.camera.fx, c.std_intrinsics[1]);
    assert_eq!(c.std_intrinsics[0], c.std_intrinsics[1]);
    let o = CalibrationOptions { fix_k1: true, fix_k2: true, ..Default::default() };
    let c = calibrate(&v, &obj, (640, 480), &o).expect("ok");
    assert_eq!((c.camera.dist[0], c.camera.dist[1]), (0.0, 0.0));
}

/// `intrinsic_guess` (USE_INTRINSIC_GUESS) from a camera 3 % off converges to the same minimum as
/// Zhang's initialisation (1e-6 relative: same optimum, different path).
#[test]
fn intrinsic_guess_reaches_the_same_minimum() {
    let cam = table2();
    let (v, obj) = views(&cam, 0.2, 2);
    let a = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect("ok");
    let mut guess = cam;
    guess.fx *= 1.03;
    guess.fy *= 0.97;
    guess.cx += 6.0;
    guess.dist = [0.02, 0.0, 0.0, 0.0, 0.0];
    let b = calibrate(&v, &obj, (640, 480), &CalibrationOptions { intrinsic_guess: Some(guess), ..Default::default() })
        .expect("ok");
    assert!((a.camera.fx / b.camera.fx - 1.0).abs() < 1e-6 && (a.camera.cx - b.camera.cx).abs() < 1e-4);
    assert!((a.rms_px / b.rms_px - 1.0).abs() < 1e-6);
}

/// A view with 2 px of extra noise is flagged (per-view RMS > 3 × median), the others are not.
#[test]
fn noisy_view_is_flagged_as_outlier() {
    let cam = table2();
    let (mut v, obj) = views(&cam, 0.1, 3);
    let mut n = Noise(99);
    for p in v[5].iter_mut() {
        p[0] += 2.0 * n.gauss();
        p[1] += 2.0 * n.gauss();
    }
    let c = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect("ok");
    assert_eq!(c.outlier_views(), vec![5], "per-view rms {:?}", c.views.iter().map(|x| x.rms_px).collect::<Vec<_>>());
}

/// Boards all parallel (one tilt, different positions and in-plane rotations): Zhang's
/// degenerate configuration, a clear error rather than a wrong camera.
#[test]
fn parallel_views_are_degenerate() {
    let cam = table2();
    let obj = chessboard_object_points(8, 5, 0.2);
    let base = matrix_from_rvec(&Vector3::new(0.4, 0.2, 0.1));
    let mut v = Vec::new();
    let mut n = Noise(5);
    for k in 0..6 {
        let spin = matrix_from_rvec(&Vector3::new(0.0, 0.0, 0.2 * k as f64 - 0.5));
        let r = rvec_from_matrix(&(base * spin));
        let t = Vector3::new(-0.7 + 0.05 * k as f64, -0.4 + 0.03 * k as f64, 3.0 + 0.2 * k as f64);
        v.push(project(&cam, &r, &t, &obj).iter().map(|p| [p[0] + 0.1 * n.gauss(), p[1] + 0.1 * n.gauss()]).collect());
    }
    let e = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect_err("degenerate");
    assert!(matches!(e, CalibrationError::DegenerateViews { .. }), "{e}");
    assert!(e.to_string().contains("parallel"), "{e}");
    let e = calibrate(&v, &obj, (640, 480), &CalibrationOptions { fix_principal_point: true, ..Default::default() })
        .expect_err("degenerate");
    assert!(matches!(e, CalibrationError::DegenerateViews { .. }), "{e}");
}

#[test]
fn bad_input_is_a_typed_error() {
    let cam = table2();
    let (v, obj) = views(&cam, 0.1, 4);
    let opts = CalibrationOptions::default();
    assert!(matches!(
        calibrate(&v[..2], &obj, (640, 480), &opts),
        Err(CalibrationError::TooFewViews { got: 2, needed: 3 })
    ));
    let mut short = v.clone();
    short[1].pop();
    assert!(matches!(
        calibrate(&short, &obj, (640, 480), &opts),
        Err(CalibrationError::PointCountMismatch { view: 1, .. })
    ));
    let mut nan = v.clone();
    nan[0][3][1] = f64::NAN;
    assert!(matches!(calibrate(&nan, &obj, (640, 480), &opts), Err(CalibrationError::NotFinite { .. })));
    let mut bent = obj.clone();
    bent[7][2] = 0.05;
    assert!(matches!(calibrate(&v, &bent, (640, 480), &opts), Err(CalibrationError::ObjectNotPlanar { index: 7, .. })));
    assert!(matches!(calibrate(&v, &obj, (0, 480), &opts), Err(CalibrationError::InvalidImageSize { .. })));
    let bad = CalibrationOptions { fix_aspect_ratio: Some(-1.0), ..Default::default() };
    assert!(matches!(calibrate(&v, &obj, (640, 480), &bad), Err(CalibrationError::InvalidOption(_))));
}

/// Same input → bit-identical output.
#[test]
fn deterministic() {
    let (v, obj) = views(&table2(), 0.3, 6);
    let a = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect("ok");
    let b = calibrate(&v, &obj, (640, 480), &CalibrationOptions::default()).expect("ok");
    assert_eq!(a, b);
}
