//! Properties of `solve_square` and `refine` on random exact poses (no reference needed):
//! recovery of the true pose, equivariance under a cyclic relabelling of the corners (a quarter
//! turn of the marker) and under scale, and refinement back to the truth from a perturbed start.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests: a failed unwrap is a failed test

use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::pose::{PlanarPose, refine, solve_square, square_object_points};
use touchdown_vision::rodrigues::{matrix_from_rvec, rvec_from_matrix};

fn cameras() -> [CameraModel; 2] {
    [
        CameraModel::from_hfov(640, 480, 95f64.to_radians()),
        CameraModel::new(700.0, 702.0, 640.3, 359.7, [-0.30, 0.09, 0.0008, -0.0005, -0.012], 1280, 720).unwrap(),
    ]
}

/// A pose seen by the camera: marker centre on the ray through normalised (x, y) at `dist_m`,
/// facing the camera tilted by `tilt_rad` about an in-plane axis at `axis_rad`, spun by `spin_rad`.
fn pose(x: f64, y: f64, dist_m: f64, tilt_rad: f64, axis_rad: f64, spin_rad: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let ray = Vector3::new(x, y, 1.0).normalize();
    let to_ray = Rotation3::rotation_between(&Vector3::z(), &ray).unwrap_or_else(Rotation3::identity);
    let facing = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let tilt = Rotation3::new(Vector3::new(axis_rad.cos(), axis_rad.sin(), 0.0) * tilt_rad);
    let spin = Rotation3::from_axis_angle(&Vector3::z_axis(), spin_rad);
    ((to_ray * facing * tilt * spin).into_inner(), ray * dist_m)
}

fn corners(rot: &Matrix3<f64>, t: &Vector3<f64>, side_m: f64, cam: &CameraModel) -> Option<[[f64; 2]; 4]> {
    let mut out = [[0.0; 2]; 4];
    for (o, p) in out.iter_mut().zip(square_object_points(side_m)) {
        let pc = rot * p + t;
        *o = cam.project(&[pc.x, pc.y, pc.z])?;
        if !(0.0..cam.width as f64).contains(&o[0]) || !(0.0..cam.height as f64).contains(&o[1]) {
            return None;
        }
        // only points inside the radius where the lens polynomial is monotonic: beyond it the
        // model folds far points back into the image (camera 1 at normalised radius ≈ 2.5 lands
        // inside the frame), which no lens images there and which undistortion cannot invert —
        // such "corners" are not an image of the square (proptest found one: regressions file)
        let n = cam.undistort_pixel(*o).ok()?;
        let truth = [pc.x / pc.z, pc.y / pc.z];
        if (n[0] - truth[0]).hypot(n[1] - truth[1]) > 1e-9 * (1.0 + truth[0].hypot(truth[1])) {
            return None;
        }
    }
    // at least 10 px across, so that the pose is well determined
    let span = ((out[0][0] - out[2][0]).powi(2) + (out[0][1] - out[2][1]).powi(2)).sqrt();
    (span > 10.0).then_some(out)
}

fn close(a: &PlanarPose, rot: &Matrix3<f64>, t: &Vector3<f64>, tol: f64) -> bool {
    (matrix_from_rvec(&a.rvec) - rot).abs().max() < tol && (a.tvec - t).norm() < tol * t.norm()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, max_global_rejects: 20_000, ..ProptestConfig::default() })]

    #[test]
    fn exact_corners_recover_the_pose_and_relabelling_turns_it(
        cam_i in 0usize..2, x in -0.5f64..0.5, y in -0.4f64..0.4, dist_m in 0.5f64..25.0,
        tilt in 0.0f64..1.2, axis in 0.0f64..std::f64::consts::TAU, spin in 0.0f64..std::f64::consts::TAU, side_m in 0.2f64..1.5,
    ) {
        let cam = cameras()[cam_i];
        let (rot, t) = pose(x, y, dist_m, tilt, axis, spin);
        let c = corners(&rot, &t, side_m, &cam);
        prop_assume!(c.is_some(), "marker outside the image, beyond the lens fold or under 10 px");
        let c = c.unwrap();
        let sol = solve_square(&c, side_m, &cam).unwrap();
        // Exact data: the truth is one of the two solutions to 1e-8 (closed form; the worst
        // conditioned cases are 10 px squares); it is the best unless both fit equally well
        // (ambiguity ratio near 1: a near fronto-parallel or tiny marker).
        let best_ok = close(&sol.best, &rot, &t, 1e-8);
        prop_assert!(best_ok || (close(&sol.alternative, &rot, &t, 1e-8) && sol.ambiguity_ratio > 0.5),
            "truth not recovered: {:?}", sol);
        // A cyclic relabelling TR, BR, BL, TL is the same marker turned a quarter turn clockwise
        // about its z axis: R' = R · Rz(−90°), same t.
        let turned = [c[1], c[2], c[3], c[0]];
        let sol2 = solve_square(&turned, side_m, &cam).unwrap();
        let rot2 = rot * Rotation3::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2).into_inner();
        prop_assert!(close(&sol2.best, &rot2, &t, 1e-8) || close(&sol2.alternative, &rot2, &t, 1e-8));
        // Scale: a marker twice as large at twice the distance gives the same corners.
        let sol3 = solve_square(&c, 2.0 * side_m, &cam).unwrap();
        prop_assert!((sol3.best.tvec - 2.0 * sol.best.tvec).norm() < 1e-9 * t.norm());
        prop_assert!((matrix_from_rvec(&sol3.best.rvec) - matrix_from_rvec(&sol.best.rvec)).abs().max() < 1e-9);
    }

    #[test]
    fn refine_returns_to_the_truth_from_a_perturbed_start(
        cam_i in 0usize..2, x in -0.4f64..0.4, y in -0.3f64..0.3, dist_m in 0.5f64..10.0,
        tilt in 0.1f64..1.2, axis in 0.0f64..std::f64::consts::TAU, spin in 0.0f64..std::f64::consts::TAU,
        dr in prop::array::uniform3(-0.02f64..0.02), dt in prop::array::uniform3(-0.02f64..0.02),
    ) {
        let cam = cameras()[cam_i];
        let side_m = 0.5;
        let (rot, t) = pose(x, y, dist_m, tilt, axis, spin);
        let c = corners(&rot, &t, side_m, &cam);
        prop_assume!(c.is_some(), "marker outside the image, beyond the lens fold or under 10 px");
        let c = c.unwrap();
        let start = PlanarPose {
            rvec: rvec_from_matrix(&rot) + Vector3::from(dr),
            tvec: t + Vector3::from(dt) * dist_m,
            reprojection_error_px: f64::NAN,
        };
        let r = refine(&start, &c, side_m, &cam, 100).unwrap();
        // a 2 % perturbation is inside the basin; exact corners: the minimum is the truth
        prop_assert!(r.reprojection_error_px < 1e-8, "{r:?}");
        prop_assert!(close(&r, &rot, &t, 1e-7), "{r:?}");
    }
}
