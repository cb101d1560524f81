//! The IPPE pose flip of a far helipad, and what the ground-normal prior does about it.
//!
//! Symptom: at 20 m the 1 m helipad is ≈ 14 px wide; both IPPE poses reproject within the corner
//! noise and the lowest-error choice (`best`, OpenCV's) takes the mirrored pose on a large share
//! of frames, tilting the estimated pad by tens of degrees and moving its estimated position.
//! The landing front end's default rule picks the pose whose normal agrees with the ground normal
//! known from the attitude and the mount (`touchdown_landing::front`). Rendered frames from the
//! simulator (true camera = believed camera, default scene and sensor noise), nav attitude off by
//! a 1° error as the EKF's would be.
#![allow(clippy::unwrap_used)]

use nalgebra::Vector3;
use touchdown::config::SimLandConfig;
use touchdown_core::euler::EulerZyx;
use touchdown_core::frames::{Body, Ned};
use touchdown_core::geodesy::Geodetic;
use touchdown_core::image::GrayImage;
use touchdown_core::messages::{FlightMode, LandedState, MarkerObservation, NavState};
use touchdown_core::mount::MountChain;
use touchdown_core::pose::{Pose, Vector};
use touchdown_core::rng::Rng;
use touchdown_landing::estimator::{estimate_with_nav, ground_normal_in_camera};
use touchdown_landing::front::{ArucoFront, PoseSelection};
use touchdown_landing::mission::{MarkerFront, ViewPrior};
use touchdown_sim::camera::SimCamera;
use touchdown_sim::render::{Renderer, ned_from_camera};
use touchdown_sim::scene::Scene;
use touchdown_vision::detect::DetectorParams;

/// One rendered view: the image, the true vehicle pose, the nav state the estimator believes.
struct View {
    image: GrayImage,
    nav: NavState,
}

/// `n` views from `height_m` above the pad, the pad anywhere in the central part of the image,
/// hover-like attitudes (roll, pitch ±3°, any yaw); the nav attitude carries a 1° (per axis,
/// Gaussian) error. Deterministic from `seed`.
fn views(height_m: f64, n: usize, seed: u64) -> Vec<View> {
    let cfg = SimLandConfig::default();
    let scene = Scene::new(&cfg.scene, seed).unwrap();
    let camera = SimCamera::new(&cfg.camera).unwrap();
    let mut renderer = Renderer::new(&scene, &camera).unwrap();
    let mut rng = Rng::derive(seed, 1);
    let home = Geodetic::new(47.0f64.to_radians(), 8.0f64.to_radians(), 400.0);
    (0..n)
        .map(|i| {
            // the pad within ±0.35 of the half-width of the ground footprint (95° HFOV)
            let reach = 0.35 * height_m;
            let p = Vector3::new(rng.uniform_range(-reach, reach), rng.uniform_range(-reach, reach), -height_m);
            let rpy = [
                rng.uniform_range(-3.0, 3.0).to_radians(),
                rng.uniform_range(-3.0, 3.0).to_radians(),
                rng.uniform_range(-180.0, 180.0).to_radians(),
            ];
            let truth = EulerZyx::new(rpy[0], rpy[1], rpy[2]);
            let ned_from_body: Pose<Ned, Body> = Pose::from_parts(truth.rotation(), p);
            let mut image = GrayImage::default();
            renderer.render(&ned_from_camera(&camera, &ned_from_body), &mut rng, &mut image).unwrap();
            let err = 1.0f64.to_radians();
            let believed = EulerZyx::new(
                rpy[0] + rng.gaussian(0.0, err),
                rpy[1] + rng.gaussian(0.0, err),
                rpy[2] + rng.gaussian(0.0, err),
            );
            let nav = NavState {
                t_s: i as f64,
                position: home,
                home,
                p_ned_m: p,
                v_ned_mps: Vector3::zeros(),
                attitude: believed,
                armed: true,
                landed_state: LandedState::InAir,
                mode: FlightMode::Loiter,
            };
            View { image, nav }
        })
        .collect()
}

/// Per rule, for one view: the helipad observation and what the estimator made of it.
struct Seen {
    obs: MarkerObservation,
    /// Estimated pad position (NED, m; the truth is the origin).
    pad_ned_m: Vector3<f64>,
    /// Angle of the estimated pad normal from NED up (deg); the pad lies level.
    tilt_deg: f64,
    /// Error of the helipad azimuth of Eq. 16 (deg; the pad's y axis points North).
    azimuth_err_deg: f64,
}

fn see(front: &mut ArucoFront, v: &View, mount: &MountChain) -> Option<Seen> {
    let prior = ViewPrior { ground_normal_camera: Some(ground_normal_in_camera(&v.nav, mount)), ned_from_camera: None };
    let obs = front.observe(&v.image, &prior).unwrap().into_iter().find(|o| o.id == 68)?;
    let est = estimate_with_nav(&v.nav, v.nav.t_s, &obs, mount, None).unwrap();
    let ned_from_body: Pose<Ned, Body> = Pose::from_parts(v.nav.attitude.rotation(), v.nav.p_ned_m);
    let z = (ned_from_body * mount.body_from_camera() * obs.camera_from_marker).rotation()
        * Vector::<touchdown_core::frames::Marker>::new(0.0, 0.0, 1.0);
    let tilt_deg = (-z.v.z).clamp(-1.0, 1.0).acos().to_degrees();
    let azimuth_err_deg = touchdown_core::euler::wrap_pi(est.azimuth_rad).to_degrees();
    Some(Seen { obs, pad_ned_m: est.p_pad_ned_m, tilt_deg, azimuth_err_deg })
}

fn fronts(camera: &SimCamera) -> (ArucoFront, ArucoFront) {
    let mk = |sel| {
        ArucoFront::new("5x5_1000", DetectorParams::default(), *camera.model(), 1.0)
            .unwrap()
            .with_pose_selection(sel)
            .unwrap()
    };
    (mk(PoseSelection::LowestError), mk(PoseSelection::default()))
}

/// What the two rules made of a set of views.
#[derive(Debug, Default)]
struct Compare {
    /// Views where both rules saw the helipad.
    seen: usize,
    /// Flipped estimates (pad tilt > 8°), `[best, prior]`.
    flips: [usize; 2],
    /// Largest helipad azimuth error (deg), `[best, prior]`.
    max_azimuth_err_deg: [f64; 2],
    /// Largest distance between the two rules' pad positions (m).
    max_position_difference_m: f64,
    /// Views where the rules chose different poses.
    differ: usize,
    /// Views with an ambiguity ratio ≥ [`UNAMBIGUOUS_RATIO`] where the rules chose differently.
    differ_unambiguous: usize,
}

/// IPPE is called unambiguous here when the other pose reprojects at least 4× worse than the
/// best. The prior overrode `best` only below a ratio of 1.2 in these frames (and below 2.3 in
/// any frame seen while developing the rule); 4 leaves a margin without being vacuous (most
/// views at 6 m and about half at 20 m are above it).
const UNAMBIGUOUS_RATIO: f64 = 4.0;

/// A pad tilted by more than 8° is a flipped pose: the pad lies level, the nav attitude is off by
/// ≈ 1°, and the right pose's own tilt stayed below 7° at 20 m.
const FLIP_TILT_DEG: f64 = 8.0;

fn compare(camera: &SimCamera, mount: &MountChain, vs: &[View]) -> Compare {
    let (mut best, mut prior) = fronts(camera);
    let mut c = Compare::default();
    for v in vs {
        let (Some(b), Some(p)) = (see(&mut best, v, mount), see(&mut prior, v, mount)) else { continue };
        c.seen += 1;
        for (k, s) in [&b, &p].iter().enumerate() {
            c.flips[k] += usize::from(s.tilt_deg > FLIP_TILT_DEG);
            c.max_azimuth_err_deg[k] = c.max_azimuth_err_deg[k].max(s.azimuth_err_deg.abs());
        }
        c.max_position_difference_m = c.max_position_difference_m.max((b.pad_ned_m - p.pad_ned_m).norm());
        if b.obs != p.obs {
            c.differ += 1;
            c.differ_unambiguous += usize::from(b.obs.ambiguity_ratio >= UNAMBIGUOUS_RATIO);
        }
    }
    c
}

/// At 20 m (the paper's landing start height; the marker ≈ 14 px wide) the lowest-error choice
/// flips on several of 80 views, the prior on (almost) none; at 6 m, where IPPE is unambiguous,
/// both rules give the same observation bit for bit.
#[test]
fn far_marker_flips_less_with_the_ground_prior() {
    let cfg = SimLandConfig::default();
    let camera = SimCamera::new(&cfg.camera).unwrap();
    let mount = MountChain::from_config(&cfg.believed_mount()).unwrap();

    let far = compare(&camera, &mount, &views(20.0, 80, 7));
    eprintln!("20 m: {far:?}");
    // the helipad is found on nearly every view at 20 m (the detector's range is beyond it)
    assert!(far.seen >= 70, "{far:?}");
    // the symptom is there: IPPE's best flips on a few percent of the far views (5 of 79 when
    // written); fewer than 2 would make this test unable to show a difference
    assert!(far.flips[0] >= 2, "lowest-error choice: {far:?}");
    assert!(far.flips[1] < far.flips[0], "the prior must flip less: {far:?}");
    assert!(far.flips[1] <= 1, "the prior flipped {} times: {far:?}", far.flips[1]);
    // the rules differ only where the image cannot decide
    assert_eq!(far.differ_unambiguous, 0, "{far:?}");
    // what a flip costs: the orientation (pad tilt, azimuth), hardly the position — the two
    // IPPE translations nearly coincide (≤ 8 mm here; 5 cm would be 4 % of the marker side,
    // still far below the 1° × 20 m ≈ 0.35 m the nav attitude error contributes)
    assert!(far.max_position_difference_m < 0.05, "{far:?}");
    assert!(far.max_azimuth_err_deg[1] <= far.max_azimuth_err_deg[0], "{far:?}");

    let near = compare(&camera, &mount, &views(6.0, 20, 8));
    eprintln!("6 m: {near:?}");
    assert_eq!(near.seen, 20, "{near:?}");
    assert_eq!(near.flips, [0, 0], "{near:?}");
    assert_eq!(near.differ, 0, "unambiguous views: the prior changes nothing: {near:?}");
}
