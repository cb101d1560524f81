//! Parity of `solve_square` (IPPE) and `refine` (LM) with OpenCV 5.1 on 260 committed random cases
//! (`tests/data/pose/ippe_cases.json`, written by `tools/fixtures/pose.py`): distances 0.5–40 m,
//! tilts to 70°, four cameras with and without distortion, corner noise up to σ = 1 px.
//!
//! References per case: `cv2.solvePnPGeneric(SOLVEPNP_IPPE_SQUARE)` on the pixels (both
//! solutions), the same on corners undistorted to convergence ("exact"), and
//! `cv2.solvePnPRefineLM` (default and tight criteria).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use nalgebra::Vector3;
use serde_json::Value;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::pose::{
    PlanarPose, Undistortion, refine, reprojection_error_px, solve_square, solve_square_with,
};
use touchdown_vision::rodrigues::matrix_from_rvec;

struct Case {
    camera: CameraModel,
    side_m: f64,
    noise_px: f64,
    corners: [[f64; 2]; 4],
    truth: (Vector3<f64>, Vector3<f64>),
    cv: [(Vector3<f64>, Vector3<f64>); 2],
    cv_errors_px: [f64; 2],
    exact: [(Vector3<f64>, Vector3<f64>); 2],
    lm: (Vector3<f64>, Vector3<f64>),
    lm_tight: (Vector3<f64>, Vector3<f64>),
}

fn v3(v: &Value) -> Vector3<f64> {
    let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    Vector3::new(a[0], a[1], a[2])
}

fn load() -> Vec<Case> {
    let text = include_str!("data/pose/ippe_cases.json");
    let root: Value = serde_json::from_str(text).unwrap();
    let cams = &root["cameras"];
    root["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let cam = &cams[c["camera"].as_str().unwrap()];
            let f = |k: &str| cam[k].as_f64().unwrap();
            let dist: Vec<f64> = cam["dist"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            let camera = CameraModel::new(
                f("fx"),
                f("fy"),
                f("cx"),
                f("cy"),
                [dist[0], dist[1], dist[2], dist[3], dist[4]],
                cam["width"].as_u64().unwrap() as u32,
                cam["height"].as_u64().unwrap() as u32,
            )
            .unwrap();
            let corners_v = c["corners"].as_array().unwrap();
            let mut corners = [[0.0; 2]; 4];
            for (dst, src) in corners.iter_mut().zip(corners_v) {
                *dst = [src[0].as_f64().unwrap(), src[1].as_f64().unwrap()];
            }
            let pair = |r: &str, t: &str, i: usize| (v3(&c[r][i]), v3(&c[t][i]));
            Case {
                camera,
                side_m: c["side_m"].as_f64().unwrap(),
                noise_px: c["noise_px"].as_f64().unwrap(),
                corners,
                truth: (v3(&c["truth_rvec"]), v3(&c["truth_tvec"])),
                cv: [pair("cv_rvecs", "cv_tvecs", 0), pair("cv_rvecs", "cv_tvecs", 1)],
                cv_errors_px: [c["cv_errors_px"][0].as_f64().unwrap(), c["cv_errors_px"][1].as_f64().unwrap()],
                exact: [pair("exact_rvecs", "exact_tvecs", 0), pair("exact_rvecs", "exact_tvecs", 1)],
                lm: (v3(&c["lm_rvec"]), v3(&c["lm_tvec"])),
                lm_tight: (v3(&c["lm_tight_rvec"]), v3(&c["lm_tight_tvec"])),
            }
        })
        .collect()
}

/// Relative difference of two poses: rotation as the largest matrix entry difference (rvec
/// itself is discontinuous at angle π, where fronto-parallel markers sit), relative to the rvec
/// norm; translation relative to its norm.
fn rel_diff(a: &(Vector3<f64>, Vector3<f64>), b: &(Vector3<f64>, Vector3<f64>)) -> (f64, f64) {
    let dr = (matrix_from_rvec(&a.0) - matrix_from_rvec(&b.0)).abs().max();
    let dt = (a.1 - b.1).norm() / b.1.norm();
    (dr, dt)
}

fn pose_of(p: &PlanarPose) -> (Vector3<f64>, Vector3<f64>) {
    (p.rvec, p.tvec)
}

/// Pairs our (best, alternative) with a reference pair, allowing the order to differ; returns
/// the differences and whether the order was swapped.
fn match_pair(ours: [(Vector3<f64>, Vector3<f64>); 2], refs: &[(Vector3<f64>, Vector3<f64>); 2]) -> (f64, f64, bool) {
    let score = |x: (f64, f64), y: (f64, f64)| x.0.max(x.1).max(y.0).max(y.1);
    let (a0, a1) = (rel_diff(&ours[0], &refs[0]), rel_diff(&ours[1], &refs[1]));
    let (b0, b1) = (rel_diff(&ours[0], &refs[1]), rel_diff(&ours[1], &refs[0]));
    if score(a0, a1) <= score(b0, b1) {
        (a0.0.max(a1.0), a0.1.max(a1.1), false)
    } else {
        (b0.0.max(b1.0), b0.1.max(b1.1), true)
    }
}

#[test]
fn ippe_equals_opencv_on_every_committed_case() {
    let cases = load();
    assert!(cases.len() >= 200);
    let (mut max_exact, mut max_cv, mut max_default_vs_cv, mut max_err) =
        ((0.0f64, 0.0f64), (0.0f64, 0.0f64), 0.0f64, 0.0f64);
    let (mut truth_ours, mut truth_cv) = (0.0f64, 0.0f64);
    let mut swaps = 0;
    for (i, c) in cases.iter().enumerate() {
        let sol = solve_square(&c.corners, c.side_m, &c.camera).unwrap_or_else(|e| panic!("case {i}: {e}"));
        let ours = [pose_of(&sol.best), pose_of(&sol.alternative)];
        // Against OpenCV's IPPE on corners undistorted to convergence (the same computation):
        // only rounding differs. 1e-9: the closed form loses ≈ cond(problem)·1e-16, the worst
        // cases (8 px squares at 40 m) stay near 1e-10.
        let (dr, dt, swapped) = match_pair(ours, &c.exact);
        max_exact = (max_exact.0.max(dr), max_exact.1.max(dt));
        assert!(dr < 1e-9 && dt < 1e-9, "case {i}: exact-undistortion IPPE differs by R {dr:e}, t {dt:e}");
        // Against cv2.solvePnP(IPPE_SQUARE) itself, with OpenCV's own 5-iteration undistortion
        // reproduced: the 1e-6 relative budget.
        let compat = solve_square_with(&c.corners, c.side_m, &c.camera, Undistortion::OpenCvSolvePnp)
            .unwrap_or_else(|e| panic!("case {i}: {e}"));
        let (dr2, dt2, swapped2) = match_pair([pose_of(&compat.best), pose_of(&compat.alternative)], &c.cv);
        max_cv = (max_cv.0.max(dr2), max_cv.1.max(dt2));
        assert!(dr2 < 1e-6 && dt2 < 1e-6, "case {i}: solvePnP differs by R {dr2:e}, t {dt2:e}");
        let (dr4, dt4, _) = match_pair(ours, &c.cv);
        max_default_vs_cv = max_default_vs_cv.max(dr4).max(dt4);
        // The order: OpenCV sorts by the error in normalised coordinates (in f32), we by the pixel
        // error; the two can only disagree when both solutions fit almost equally well.
        for (flag, ratio) in [(swapped, sol.ambiguity_ratio), (swapped2, compat.ambiguity_ratio)] {
            if flag {
                swaps += 1;
                assert!(ratio > 0.9, "case {i}: order differs from OpenCV at ratio {ratio}");
            }
        }
        // Reprojection errors as solvePnPGeneric reports them (RMS over 8 coordinates, px).
        let compat_err = if swapped2 {
            [compat.alternative.reprojection_error_px, compat.best.reprojection_error_px]
        } else {
            [compat.best.reprojection_error_px, compat.alternative.reprojection_error_px]
        };
        for (k, (ours_k, cv_k)) in compat_err.iter().zip(&c.cv_errors_px).enumerate() {
            let d = (ours_k - cv_k).abs();
            max_err = max_err.max(d);
            // 1e-6 px: the pose agreement above moves the error by far less
            assert!(d < 1e-6 * (1.0 + cv_k), "case {i}: error {k}: {ours_k} vs {cv_k}");
        }
        assert!(sol.best.reprojection_error_px <= sol.alternative.reprojection_error_px);
        assert!((0.0..=1.0).contains(&sol.ambiguity_ratio));
        // Noise-free corners: the best solution is the truth, and closer to it than solvePnP.
        if c.noise_px == 0.0 {
            let (dr3, dt3) = rel_diff(&pose_of(&sol.best), &c.truth);
            let (dr5, dt5) = rel_diff(&c.cv[0], &c.truth);
            truth_ours = truth_ours.max(dr3).max(dt3);
            truth_cv = truth_cv.max(dr5).max(dt5);
            assert!(dr3 < 1e-9 && dt3 < 1e-9, "case {i}: truth differs by R {dr3:e}, t {dt3:e}");
        }
    }
    eprintln!(
        "IPPE parity over {} cases: vs OpenCV IPPE on converged undistortion R {:.1e} t {:.1e}; \
         OpenCvSolvePnp mode vs solvePnP R {:.1e} t {:.1e}; default vs solvePnP {:.1e}; \
         reprojection error {:.1e} px; order differs in {swaps} ambiguous cases; \
         noise-free error vs truth: ours {:.1e}, solvePnP {:.1e}",
        cases.len(),
        max_exact.0,
        max_exact.1,
        max_cv.0,
        max_cv.1,
        max_default_vs_cv,
        max_err,
        truth_ours,
        truth_cv
    );
}

#[test]
fn refine_matches_solve_pnp_refine_lm() {
    let cases = load();
    let (mut max_dr, mut max_dt, mut worst_gradient, mut worst_cv_gradient) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut lower = 0;
    for (i, c) in cases.iter().enumerate() {
        // start from OpenCV's IPPE solution, as the reference did
        let start = PlanarPose {
            rvec: c.cv[0].0,
            tvec: c.cv[0].1,
            reprojection_error_px: reprojection_error_px(&c.cv[0].0, &c.cv[0].1, &c.corners, c.side_m, &c.camera),
        };
        let ours = refine(&start, &c.corners, c.side_m, &c.camera, 100).unwrap_or_else(|e| panic!("case {i}: {e}"));
        assert!(ours.reprojection_error_px <= start.reprojection_error_px, "case {i}: refinement increased the error");
        let cost = |r: &Vector3<f64>, t: &Vector3<f64>| {
            8.0 * reprojection_error_px(r, t, &c.corners, c.side_m, &c.camera).powi(2)
        };
        let (ours_cost, tight_cost, default_cost) =
            (cost(&ours.rvec, &ours.tvec), cost(&c.lm_tight.0, &c.lm_tight.1), cost(&c.lm.0, &c.lm.1));
        // At least as low a minimum as OpenCV's LM, default or tight criteria (1e-12 px²:
        // rounding of a sum of squares of ≈1 px residuals).
        assert!(ours_cost <= tight_cost.min(default_cost) + 1e-12, "case {i}: cost {ours_cost} vs OpenCV {tight_cost}");
        if ours_cost < tight_cost - 1e-12 {
            lower += 1;
        }
        // A minimum: the gradient Jᵀr of the cost vanishes at our pose, to 1e-7 of ‖J‖·‖r‖
        // (first-order optimality up to rounding); OpenCV's LM stops earlier, on its step size.
        let gradient_ratio = |r: &Vector3<f64>, t: &Vector3<f64>| {
            let mut g = nalgebra::Vector6::<f64>::zeros();
            let (mut jn, mut rn) = (0.0, 0.0);
            for (p, o) in touchdown_vision::pose::square_object_points(c.side_m).iter().zip(&c.corners) {
                let pj = c.camera.project_with_jacobians(r, t, p).unwrap();
                let res = nalgebra::Vector2::new(pj.pixel[0] - o[0], pj.pixel[1] - o[1]);
                g += pj.d_pixel_d_pose.transpose() * res;
                jn += pj.d_pixel_d_pose.norm_squared();
                rn += res.norm_squared();
            }
            g.norm() / (jn.sqrt() * rn.sqrt()).max(1e-300)
        };
        let (g_ours, g_cv) = (gradient_ratio(&ours.rvec, &ours.tvec), gradient_ratio(&c.lm_tight.0, &c.lm_tight.1));
        // noise-free corners: residuals ≈ 0 and the ratio is rounding over rounding; skip them
        if c.noise_px > 0.0 {
            worst_gradient = worst_gradient.max(g_ours);
            worst_cv_gradient = worst_cv_gradient.max(g_cv);
            assert!(g_ours < 1e-7, "case {i}: gradient {g_ours:e} at our refined pose");
        }
        let (dr, dt) = rel_diff(&pose_of(&ours), &c.lm_tight);
        max_dr = max_dr.max(dr);
        max_dt = max_dt.max(dt);
    }
    eprintln!(
        "LM over {} cases: our cost below OpenCV's tight LM in {lower}; pose difference R {max_dr:.1e}, t {max_dt:.1e}; \
         relative gradient at the result: ours ≤ {worst_gradient:.1e}, OpenCV ≤ {worst_cv_gradient:.1e}",
        cases.len()
    );
}
