//! The Fig. 5 chain against an independent computation: a scene built by hand (vehicle pose, the
//! default mount written out as explicit camera axes, a helipad lying on the ground) gives the
//! marker pose in the camera; the estimator must recover the pad position, the azimuth and the height.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use touchdown_core::euler::EulerZyx;
use touchdown_core::frames::{Camera, Marker};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{FlightMode, LandedState, MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::pose::{Pose, Rotation};
use touchdown_landing::correction::CorrectionModel;
use touchdown_landing::estimator::{EstimateError, Estimator, EstimatorConfig};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::pose::solve_square;

fn home() -> Geodetic {
    Geodetic::from_degrees(40.4168, -3.7038, 650.0)
}

fn nav(t: f64, p: Vector3<f64>, att: EulerZyx) -> NavState {
    let local = LocalNed::new(home()).unwrap();
    NavState {
        t_s: t,
        position: local.geodetic_from_ned(&p).unwrap(),
        home: home(),
        p_ned_m: p,
        v_ned_mps: Vector3::zeros(),
        attitude: att,
        armed: true,
        landed_state: LandedState::InAir,
        mode: FlightMode::Loiter,
    }
}

/// The camera pose in NED written out by hand for the default mount (camera 0.1 m below the CG
/// along body z, optical axis = body z, image right = body y, image down = −body x), with the
/// body→NED matrix of the standard ZYX convention.
fn ned_from_camera_by_hand(p_uav: Vector3<f64>, att: EulerZyx) -> (Matrix3<f64>, Vector3<f64>) {
    let r_nb = att.matrix();
    let x_c = r_nb * Vector3::new(0.0, 1.0, 0.0); // image right
    let y_c = r_nb * Vector3::new(-1.0, 0.0, 0.0); // image down
    let z_c = r_nb * Vector3::new(0.0, 0.0, 1.0); // optical axis
    let r_nc = Matrix3::from_columns(&[x_c, y_c, z_c]);
    (r_nc, p_uav + r_nb * Vector3::new(0.0, 0.0, 0.1))
}

/// The pad on the ground at `p_pad` with its marker y axis at heading `pad_yaw` (x to its right,
/// z up): columns are the marker axes in NED.
fn ned_from_marker(pad_yaw: f64) -> Matrix3<f64> {
    let (s, c) = pad_yaw.sin_cos();
    let y_t = Vector3::new(c, s, 0.0);
    let x_t = Vector3::new(-s, c, 0.0); // 90° clockwise from y_t seen from above
    Matrix3::from_columns(&[x_t, y_t, Vector3::new(0.0, 0.0, -1.0)])
}

fn observation(p_uav: Vector3<f64>, att: EulerZyx, p_pad: Vector3<f64>, pad_yaw: f64) -> MarkerObservation {
    let (r_nc, t_nc) = ned_from_camera_by_hand(p_uav, att);
    let r_nt = ned_from_marker(pad_yaw);
    let r_ct = r_nc.transpose() * r_nt;
    let t_ct = r_nc.transpose() * (p_pad - t_nc);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_ct));
    let camera_from_marker: Pose<Camera, Marker> = Pose::from_parts(Rotation::from_quaternion(q), t_ct);
    // the marker must be in front of and inside the 95° camera for the scene to make sense
    let cam = CameraModel::from_hfov(640, 480, 95f64.to_radians());
    let mut corners = [[0.0; 2]; 4];
    for (k, (x, y)) in [(-0.5, 0.5), (0.5, 0.5), (0.5, -0.5), (-0.5, -0.5)].into_iter().enumerate() {
        let p = camera_from_marker * touchdown_core::Point::<Marker>::new(x, y, 0.0);
        let px = cam.project(&[p.x(), p.y(), p.z()]).expect("in front of the camera");
        assert!((0.0..640.0).contains(&px[0]) && (0.0..480.0).contains(&px[1]), "corner {k} in the image: {px:?}");
        corners[k] = px;
    }
    MarkerObservation {
        id: 68,
        corners_px: corners,
        camera_from_marker,
        reprojection_error_px: 0.0,
        ambiguity_ratio: 5.0,
    }
}

#[test]
fn recovers_the_pad_for_tilted_and_yawed_vehicles() {
    let pad_ned = Vector3::new(0.3, -0.4, 0.0);
    for (p_uav, att, pad_yaw) in [
        (Vector3::new(0.0, 0.0, -10.0), EulerZyx::new(0.0, 0.0, 0.0), 0.0),
        (Vector3::new(2.0, 3.0, -20.0), EulerZyx::from_degrees(5.0, -3.0, 30.0), 0.0),
        (Vector3::new(-4.0, 1.0, -12.0), EulerZyx::from_degrees(-8.0, 6.0, -150.0), 20f64.to_radians()),
        (Vector3::new(1.0, -1.0, -3.0), EulerZyx::from_degrees(2.0, 2.0, 179.0), -170f64.to_radians()),
    ] {
        let mut est = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
        est.push_nav(nav(0.0, p_uav, att));
        est.push_nav(nav(0.05, p_uav, att));
        let obs = observation(p_uav, att, pad_ned, pad_yaw);
        let e = est.process(0.05, &[obs]).unwrap().expect("marker 68 present");
        // 1e-6 m: f64 chain of four rigid transforms and a WGS84 round trip (≈1e-9 m) — no noise
        assert!((e.p_pad_ned_m - pad_ned).norm() < 1e-6, "pad {:?} at {p_uav:?}", e.p_pad_ned_m);
        let back = LocalNed::new(home()).unwrap().ned_from_geodetic(&e.pad_geodetic).unwrap();
        assert!((back - pad_ned).norm() < 1e-6, "WGS84 round trip");
        assert!((e.height_above_pad_m + p_uav.z).abs() < 1e-6, "height {}", e.height_above_pad_m);
        // Eq. 16 is exact for a level vehicle; with tilt the error is second order in the tilt
        let tilt = att.roll_rad.abs().max(att.pitch_rad.abs());
        let az_err = touchdown_core::euler::wrap_pi(e.azimuth_rad - pad_yaw).abs();
        assert!(az_err < 1e-9 + tilt * tilt, "azimuth {} vs {}", e.azimuth_rad.to_degrees(), pad_yaw.to_degrees());
    }
}

#[test]
fn uses_the_nav_state_at_the_image_time_and_ignores_other_ids() {
    // the vehicle flies East at 2 m/s and yaws at 0.5 rad/s; the frame is exposed at t = 1.03 s
    // but stamped 0.08 s late
    let pad_ned = Vector3::new(0.0, 0.0, 0.0);
    let at = |t: f64| (Vector3::new(1.0, -2.0 + 2.0 * t, -8.0), EulerZyx::new(0.0, 0.0, 0.5 * t));
    let cfg = EstimatorConfig { latency_s: 0.08, ..Default::default() };
    let mut est = Estimator::new(cfg, MountChain::default(), None).unwrap();
    for k in 0..=30 {
        let t = k as f64 * 0.05;
        let (p, a) = at(t);
        assert!(est.push_nav(nav(t, p, a)));
    }
    let (p, a) = at(1.03);
    let obs = observation(p, a, pad_ned, 0.0);
    let other = MarkerObservation { id: 7, ..obs };
    let e = est.process(1.03 + 0.08, &[other, obs]).unwrap().unwrap();
    // interpolation between 1.00 and 1.05 is exact for the linear position; the slerp between two
    // yaws about the same axis is exact too
    assert!((e.p_pad_ned_m - pad_ned).norm() < 1e-6, "{:?}", e.p_pad_ned_m);
    assert!((e.t_s - 1.03).abs() < 1e-12);
    // without the latency compensation the pad would be misplaced by the 0.16 m flown and the
    // 0.04 rad yawed in 0.08 s
    let naive = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
    let mut naive = naive;
    for k in 0..=30 {
        let t = k as f64 * 0.05;
        let (p, a) = at(t);
        naive.push_nav(nav(t, p, a));
    }
    let wrong = naive.process(1.11, &[obs]).unwrap().unwrap();
    assert!((wrong.p_pad_ned_m - pad_ned).norm() > 0.1);
    assert!(est.process(1.11, &[other]).unwrap().is_none(), "id 7 is not the helipad");
    assert!(matches!(est.process(5.0, &[obs]), Err(EstimateError::NoNavAt { .. })), "no nav that late");
    assert!(matches!(est.process(-1.0, &[obs]), Err(EstimateError::NoNavAt { .. })), "nor that early");
}

#[test]
fn the_correction_is_applied_to_the_pad_to_uav_vector() {
    let m = CorrectionModel { alpha_r: 0.03, beta_r: 0.05, beta_theta_rad: (-4.0f64).to_radians(), beta_d_m: 0.4 };
    let p_uav = Vector3::new(5.0, 5.0, -10.0);
    let att = EulerZyx::new(0.0, 0.0, 0.2);
    let true_pad = Vector3::new(0.0, 0.0, 0.0);
    // the estimate is biased by the error model: the pad appears where the distorted vector says
    let biased_pad = p_uav - m.distort(&(p_uav - true_pad));
    let obs = observation(p_uav, att, biased_pad, 0.0);
    let mut raw = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
    let mut cor = Estimator::new(EstimatorConfig::default(), MountChain::default(), Some(m)).unwrap();
    for e in [&mut raw, &mut cor] {
        e.push_nav(nav(0.0, p_uav, att));
    }
    let r = raw.process(0.0, &[obs]).unwrap().unwrap();
    let c = cor.process(0.0, &[obs]).unwrap().unwrap();
    assert!((r.p_pad_ned_m - true_pad).norm() > 0.5, "raw estimate is biased");
    assert!((c.p_pad_ned_m - true_pad).norm() < 1e-6, "corrected {:?}", c.p_pad_ned_m);
    assert!((c.raw_pad_to_uav_ned_m - r.pad_to_uav_ned_m).norm() < 1e-12);
}

#[test]
fn through_ippe_from_projected_corners_recovers_the_pad() {
    // the paper's calibrated camera (Table 2, with distortion), corners projected from the hand-built
    // scene, pose by our IPPE, then the chain: the pad must come back to 1e-6 m without noise
    let cam = CameraModel {
        fx: 293.35,
        fy: 293.31,
        cx: 319.64,
        cy: 239.64,
        dist: [16.44e-4, 35.89e-4, 6.35e-4, -6.35e-4, 100.7e-4],
        width: 640,
        height: 480,
    };
    let pad_ned = Vector3::new(-0.6, 0.9, 0.0);
    for (p_uav, att, pad_yaw) in [
        (Vector3::new(3.0, 2.0, -10.0), EulerZyx::from_degrees(3.0, -2.0, 40.0), 10f64.to_radians()),
        (Vector3::new(-1.0, 0.5, -4.0), EulerZyx::from_degrees(-5.0, 4.0, -120.0), 0.0),
    ] {
        let ideal = observation(p_uav, att, pad_ned, pad_yaw);
        let mut corners = [[0.0; 2]; 4];
        for (k, (x, y)) in [(-0.5, 0.5), (0.5, 0.5), (0.5, -0.5), (-0.5, -0.5)].into_iter().enumerate() {
            let p = ideal.camera_from_marker * touchdown_core::Point::<Marker>::new(x, y, 0.0);
            corners[k] = cam.project(&[p.x(), p.y(), p.z()]).unwrap();
        }
        let sol = solve_square(&corners, 1.0, &cam).unwrap();
        let obs = MarkerObservation {
            id: 68,
            corners_px: corners,
            camera_from_marker: sol.best.camera_from_marker(),
            reprojection_error_px: sol.best.reprojection_error_px,
            ambiguity_ratio: 1.0 / sol.ambiguity_ratio.max(1e-300),
        };
        let mut est = Estimator::new(EstimatorConfig::default(), MountChain::default(), None).unwrap();
        est.push_nav(nav(0.0, p_uav, att));
        let e = est.process(0.0, &[obs]).unwrap().unwrap();
        // 1e-6 m: IPPE on exact corners is exact up to the undistortion's convergence (~1e-12 in
        // normalised coordinates) magnified by the 10 m range
        assert!((e.p_pad_ned_m - pad_ned).norm() < 1e-6, "pad {:?} from {p_uav:?}", e.p_pad_ned_m);
    }
}
