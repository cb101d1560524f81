//! Renderer contracts: geometry of edges, agreement of the adaptive and the brute-force
//! supersampling, determinism across thread counts, special poses.
#![allow(clippy::unwrap_used)]

mod common;

use common::{busy_scene, flat_scene, vehicle};
use nalgebra::Vector3;
use touchdown_core::euler::EulerZyx;
use touchdown_core::image::GrayImage;
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Camera, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{BLUR_CELL_PX, RenderError, RenderOptions, Renderer, ned_from_camera};
use touchdown_sim::scene::{DistractorConfig, PrismConfig, Scene, SceneConfig};

fn shoelace(p: &[[f64; 2]]) -> f64 {
    let mut a = 0.0;
    for k in 0..p.len() {
        let (q, r) = (p[k], p[(k + 1) % p.len()]);
        a += q[0] * r[1] - r[0] * q[1];
    }
    a.abs() / 2.0
}

/// The area a dark square covers in the rendered (linear) image equals the area of its ideal
/// projection: any systematic shift of the edges by δ px changes the area by ≈ perimeter · δ.
#[test]
fn square_edges_are_where_the_geometry_says() {
    let cases = [
        // (square yaw, vehicle pose): axis-aligned edges at a fractional pixel offset, rotated
        // edges, an oblique view
        (0.0, vehicle(0.013, -0.021, -6.0, 0.0, 0.0, 0.0)),
        (17.0, vehicle(0.1, 0.2, -5.0, 0.0, 0.0, 0.0)),
        (33.0, vehicle(1.5, -0.9, -4.0, 12.0, -20.0, 40.0)),
    ];
    for (yaw, pose) in cases {
        let mut cfg = flat_scene();
        cfg.helipad.size_m = 0.01; // keep the helipad out of the way
        cfg.helipad.quiet_zone_m = 0.0;
        cfg.helipad.white_albedo = 0.2;
        cfg.helipad.black_albedo = 0.2;
        let (side, center) = (1.3, [1.0, -0.4]);
        cfg.distractors =
            vec![DistractorConfig::Square { size_m: side, center_ne_m: center, yaw_deg: yaw, albedo: 0.9 }];
        let scene = Scene::new(&cfg, 0).unwrap();
        let cam = SimCamera::new(&SimCameraConfig::default().without_noise()).unwrap();
        let mut r = Renderer::new(&scene, &cam).unwrap();
        let pc = ned_from_camera(&cam, &pose);
        // corners of the square in NED (local x = East at yaw 0)
        let (s, c) = yaw.to_radians().sin_cos();
        let (ex, ey) = ((-s, c), (c, s));
        let h = side / 2.0;
        let corners: Vec<[f64; 2]> = [(-h, h), (h, h), (h, -h), (-h, -h)]
            .iter()
            .map(|&(x, y)| {
                let p = [center[0] + x * ex.0 + y * ey.0, center[1] + x * ex.1 + y * ey.1, 0.0];
                r.project_ned(&pc, &p).unwrap()
            })
            .collect();
        assert!(corners.iter().all(|p| p[0] > 2.0 && p[0] < 637.0 && p[1] > 2.0 && p[1] < 477.0), "{corners:?}");
        let expected = shoelace(&corners);
        let perimeter: f64 = (0..4)
            .map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .sum();
        let rad = r.render_radiance(&pc).unwrap();
        let covered: f64 = rad.iter().map(|&l| (l as f64 - 0.2) / (0.9 - 0.2)).sum();
        let mean_shift_px = (covered - expected) / perimeter;
        // 21-sample lattice: per-pixel coverage error ≤ 1/42 of a pixel, averaging along the
        // edges; f32 radiance adds ~1e-7 per pixel. 0.01 px is 1/20 of OpenCV's own SUBPIX bias.
        assert!(
            mean_shift_px.abs() < 0.01,
            "yaw {yaw}: covered {covered:.3} px² vs ideal {expected:.3} px² → mean edge shift {mean_shift_px:.4} px"
        );
    }
}

/// The adaptive renderer (one sample where the footprint is uniform) gives the same image as
/// supersampling every pixel: the edge test never misses an edge. The texture is off because it
/// is shaded band-limited at one sample on purpose.
#[test]
fn adaptive_equals_brute_force_supersampling() {
    let scene = Scene::new(&busy_scene(), 1).unwrap();
    for cam_cfg in [SimCameraConfig::default(), SimCameraConfig::paper_table2()] {
        let cam = SimCamera::new(&cam_cfg.without_noise()).unwrap();
        let mut fast = Renderer::new(&scene, &cam).unwrap();
        let mut slow =
            Renderer::with_options(&scene, &cam, RenderOptions { supersample_all: true, ..Default::default() })
                .unwrap();
        for pose in [
            vehicle(0.0, 0.0, -3.0, 0.0, 0.0, 0.0),
            vehicle(0.3, 1.0, -6.0, 15.0, -25.0, 70.0),
            vehicle(-2.0, 3.0, -2.5, -10.0, -30.0, 200.0),
            vehicle(1.0, 0.0, -8.0, 0.0, 60.0, 10.0), // horizon in view
        ] {
            let pc = ned_from_camera(&cam, &pose);
            let a = fast.render_radiance(&pc).unwrap().to_vec();
            let b = slow.render_radiance(&pc).unwrap();
            let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            // identical albedos summed in f32: differences are rounding only (≤ 21 ulp of 1)
            assert!(worst < 1e-5, "worst radiance difference {worst}");
        }
    }
}

#[test]
fn deterministic_and_thread_count_independent() {
    let scene = Scene::new(&busy_scene(), 5).unwrap();
    let mut textured = busy_scene();
    textured.ground.textured = true;
    let scene_t = Scene::new(&textured, 5).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
    let pose = ned_from_camera(&cam, &vehicle(0.5, 0.7, -5.0, 5.0, -10.0, 30.0));
    let render_with = |threads: usize, scene: &Scene| -> GrayImage {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut r = Renderer::new(scene, &cam).unwrap();
            let mut rng = Rng::new(42);
            let mut img = GrayImage::default();
            r.render(&pose, &mut rng, &mut img).unwrap();
            // a second frame from the same generator differs (fresh noise)
            let mut img2 = GrayImage::default();
            r.render(&pose, &mut rng, &mut img2).unwrap();
            assert_ne!(img, img2);
            img
        })
    };
    for s in [&scene, &scene_t] {
        let one = render_with(1, s);
        let two = render_with(2, s);
        let three = render_with(3, s);
        assert_eq!(one, two);
        assert_eq!(one, three);
    }
    let other_seed = Scene::new(&textured, 6).unwrap();
    assert_ne!(render_with(2, &scene_t), render_with(2, &other_seed));
}

#[test]
fn special_poses() {
    let scene = Scene::new(&SceneConfig::default(), 0).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default().without_noise()).unwrap();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    let mut rng = Rng::new(1);
    let mut img = GrayImage::default();
    // buried camera: black
    r.render(&ned_from_camera(&cam, &vehicle(0.0, 0.0, 0.5, 0.0, 0.0, 0.0)), &mut rng, &mut img).unwrap();
    assert!(img.data().iter().all(|&v| v == 0));
    // looking straight up (pitch +180° of the downward camera = vehicle upside down): sky
    r.render(&ned_from_camera(&cam, &vehicle(0.0, 0.0, -5.0, 180.0, 0.0, 0.0)), &mut rng, &mut img).unwrap();
    let sky = (255.0 * 0.95f64.powf(1.0 / 1.5)).round() as u8;
    assert!(img.data().iter().all(|&v| v == sky), "sky value {sky}");
    // camera level (vehicle pitched up 90°): the horizon crosses the image centre row
    r.render(&ned_from_camera(&cam, &vehicle(0.0, 0.0, -5.0, 0.0, 90.0, 0.0)), &mut rng, &mut img).unwrap();
    assert!(img.row(100).iter().all(|&v| v == sky));
    assert!(img.row(400).iter().all(|&v| v < sky));
    // NaN pose: typed error
    let bad: Pose<Ned, Camera> = Pose::from_translation([f64::NAN, 0.0, -3.0]);
    assert_eq!(r.render(&bad, &mut rng, &mut img), Err(RenderError::NonFinitePose));
}

#[test]
fn marker_truth_is_upright_and_centred_when_looking_down() {
    let scene = Scene::new(&SceneConfig::default(), 0).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let r = Renderer::new(&scene, &cam).unwrap();
    let pc = ned_from_camera(&cam, &vehicle(0.0, 0.0, -10.1, 0.0, 0.0, 0.0));
    let c = r.marker_corners_px(&pc).unwrap();
    // camera 10 m above the pad (0.1 m below the CG): side = f · 1 m / 10 m
    let f = cam.model().fx;
    let side = f / 10.0;
    let expect = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]];
    for (p, e) in c.iter().zip(expect) {
        assert!((p[0] - (319.5 + e[0] * side)).abs() < 1e-9 && (p[1] - (239.5 + e[1] * side)).abs() < 1e-9, "{c:?}");
    }
    assert!(r.marker_fully_visible(&pc));
    // nose East: the marker's North (its top) appears on the image's left
    let pc = ned_from_camera(&cam, &vehicle(0.0, 0.0, -10.1, 0.0, 0.0, 90.0));
    let c = r.marker_corners_px(&pc).unwrap();
    assert!(c[0][0] < 319.5 && c[0][1] > 239.5, "TL (north-west) is bottom-left: {c:?}");
}

#[test]
fn chessboard_corners_sit_on_rendered_saddles() {
    let mut cfg = flat_scene();
    cfg.calibration_target = Some(PrismConfig { center_ne_m: [0.0, 0.0], yaw_deg: 10.0, ..Default::default() });
    let scene = Scene::new(&cfg, 0).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default().without_noise()).unwrap();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    let pc = ned_from_camera(&cam, &vehicle(0.2, 0.1, -5.0, 3.0, -4.0, 0.0));
    let corners = r.chessboard_corners_px(&pc).unwrap();
    assert_eq!(corners.len(), 40);
    let mut img = GrayImage::default();
    r.render(&pc, &mut Rng::new(0), &mut img).unwrap();
    for (k, c) in corners.iter().enumerate() {
        let [x, y] = c.unwrap();
        // 3 px away along the diagonals the four quadrants alternate dark / bright
        let at = |dx: f64, dy: f64| img.get((x + dx).round() as usize, (y + dy).round() as usize).unwrap() as i32;
        let (a, b, c2, d) = (at(-3.0, -3.0), at(3.0, -3.0), at(3.0, 3.0), at(-3.0, 3.0));
        assert!((a - b).abs() > 100 && (a - d).abs() > 100 && (a - c2).abs() < 20, "corner {k}: {a} {b} {c2} {d}");
    }
}

#[test]
fn motion_blur_averages_the_exposure() {
    let scene = Scene::new(&SceneConfig::default(), 0).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default().without_noise()).unwrap();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    let p0 = ned_from_camera(&cam, &vehicle(0.0, 0.0, -5.0, 0.0, 0.0, 0.0));
    let p1 = ned_from_camera(&cam, &vehicle(0.3, 0.0, -5.0, 0.0, 0.0, 0.0));
    let (mut still, mut same, mut moved) = (GrayImage::default(), GrayImage::default(), GrayImage::default());
    r.render(&p0, &mut Rng::new(0), &mut still).unwrap();
    r.render_motion(&p0, &p0, &mut Rng::new(0), &mut same).unwrap();
    // slerp/lerp of a pose with itself returns it up to rounding (≈1e-16), which can move a value
    // across an 8-bit rounding boundary: at most 1 DN, on few pixels
    let diff: Vec<i32> = still.data().iter().zip(same.data()).map(|(a, b)| (*a as i32 - *b as i32).abs()).collect();
    assert!(diff.iter().all(|&d| d <= 1), "no motion, no blur");
    assert!(diff.iter().filter(|&&d| d > 0).count() < 640 * 480 / 100);
    r.render_motion(&p0, &p1, &mut Rng::new(0), &mut moved).unwrap();
    // a 0.3 m move at 5 m is ≈ 18 px of smear: the marker's black border row gets grey
    let grads = |img: &GrayImage| -> i64 {
        (1..479)
            .map(|y| {
                (0..640).map(|x| (img.get(x, y + 1).unwrap() as i64 - img.get(x, y).unwrap() as i64).abs()).sum::<i64>()
            })
            .sum()
    };
    assert!(grads(&moved) < grads(&still) * 8 / 10, "blur lowers vertical gradients");
    // the sub-frame count follows the image motion: none → 1, 18 px → the configured maximum
    assert_eq!(r.motion_blur_samples(&p0, &p0), 1);
    assert_eq!(r.motion_blur_samples(&p0, &p1), cam.config().motion_blur_samples as usize);
    // the bound really bounds: the marker corners' true motion is below it
    let (c0, c1) = (r.marker_corners_px(&p0).unwrap(), r.marker_corners_px(&p1).unwrap());
    let true_motion = c0.iter().zip(&c1).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
    assert!(true_motion > 10.0 && true_motion <= r.image_motion_bound_px(&p0, &p1), "{true_motion}");
    // a hovering exposure (0.1 m/s of drift over 5 ms = 0.5 mm, at 5 m) needs a single render
    let p_slow = ned_from_camera(&cam, &vehicle(0.0005, 0.0, -5.0, 0.0, 0.0, 0.0));
    assert_eq!(r.motion_blur_samples(&p0, &p_slow), 1);
}

/// The sensor noise has the documented size: shot noise √e plus read noise, through the gamma curve.
#[test]
fn noise_matches_the_sensor_model() {
    let mut cfg = flat_scene();
    cfg.ground.mean_albedo = 0.2;
    let scene = Scene::new(&cfg, 0).unwrap();
    let cam_cfg = SimCameraConfig::default();
    let cam = SimCamera::new(&cam_cfg).unwrap();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    // far from the helipad: the whole frame is uniform ground
    let pc = ned_from_camera(&cam, &vehicle(100.0, 100.0, -5.0, 0.0, 0.0, 0.0));
    let mut img = GrayImage::default();
    r.render(&pc, &mut Rng::new(9), &mut img).unwrap();
    let n = img.data().len() as f64;
    let mean = img.data().iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = img.data().iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
    let v = cam_cfg.exposure_scale * 0.2;
    let e = v * cam_cfg.full_well_e;
    let sigma_v = (e + cam_cfg.read_noise_e.powi(2)).sqrt() / cam_cfg.full_well_e;
    let slope = 255.0 / cam_cfg.gamma * v.powf(1.0 / cam_cfg.gamma - 1.0);
    // 8-bit quantisation adds a uniform error of variance 1/12 DN²
    let expected = ((sigma_v * slope).powi(2) + 1.0 / 12.0).sqrt();
    let measured = var.sqrt();
    // 307 200 samples: the standard error of σ is ≈ σ/√(2n) ≈ 0.13 %; 3 % allows for the gamma
    // curve's curvature over ±3σ and the Irwin–Hall tails
    assert!((measured - expected).abs() < 0.03 * expected, "σ {measured:.4} DN, model {expected:.4} DN");
    assert!((mean - 255.0 * v.powf(1.0 / cam_cfg.gamma)).abs() < 0.1, "mean {mean}");
}

/// The configurations read and write TOML; every field has a default, unknown fields are refused.
#[test]
fn configs_round_trip_through_toml() {
    let scene = busy_scene();
    let text = toml::to_string(&scene).unwrap();
    assert_eq!(toml::from_str::<SceneConfig>(&text).unwrap(), scene);
    let cam = SimCameraConfig::paper_table2();
    let text = toml::to_string(&cam).unwrap();
    assert_eq!(toml::from_str::<SimCameraConfig>(&text).unwrap(), cam);
    let partial: SceneConfig = toml::from_str(
        "[helipad]\nid = 7\n[[distractors]]\nkind = \"square\"\nsize_m = 1.0\ncenter_ne_m = [2.0, 3.0]\n",
    )
    .unwrap();
    assert_eq!(partial.helipad.id, 7);
    assert_eq!(partial.helipad.size_m, 1.0);
    assert!(matches!(partial.distractors[0], DistractorConfig::Square { albedo, .. } if albedo == 0.03));
    assert!(toml::from_str::<SimCameraConfig>("hfov = 90.0\n").is_err(), "unknown field");
}

/// A random flight-like exposure: the vehicle 0.5–20 m above `top_m`, within 3 m of the origin,
/// tilted up to 20°, any heading; a 5 ms exposure at up to 6 m/s and 60 °/s about any axis.
fn flight_exposure(rng: &mut Rng, top_m: f64) -> (Pose<Ned, Body>, Pose<Ned, Body>) {
    let height = top_m + rng.uniform_range(0.5, 20.0);
    let p0 = vehicle(
        rng.uniform_range(-3.0, 3.0),
        rng.uniform_range(-3.0, 3.0),
        -height,
        rng.uniform_range(-20.0, 20.0),
        rng.uniform_range(-20.0, 20.0),
        rng.uniform_range(0.0, 360.0),
    );
    let dp = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.015;
    let dq = EulerZyx::from_degrees(rng.normal() * 0.15, rng.normal() * 0.15, rng.normal() * 0.15).rotation();
    let p1: Pose<Ned, Body> = Pose::from_parts(dq * p0.rotation(), p0.translation() + dp);
    (p0, p1)
}

/// The true image motion (px) between `c0` and `c1` of the points seen through pixel `(u, v)`
/// where its ray at `c0` meets the ground and the plane `top_m` above it.
fn true_motions_px(
    r: &Renderer,
    cam: &SimCamera,
    c0: &Pose<Ned, Camera>,
    c1: &Pose<Ned, Camera>,
    u: f64,
    v: f64,
    top_m: f64,
) -> Vec<f64> {
    let (x, y) = cam.undistort_px(u, v).unwrap();
    let d = c0.iso.rotation * Vector3::new(x, y, 1.0);
    let o = c0.iso.translation.vector;
    let mut out = Vec::new();
    for plane in [0.0, -top_m] {
        if d.z <= 0.0 {
            continue;
        }
        let p = o + d * ((plane - o.z) / d.z);
        let [pu, pv] = r.project_ned(c1, &[p.x, p.y, p.z]).unwrap();
        out.push((pu - u).hypot(pv - v));
    }
    out
}

/// The per-cell bound ([`Renderer::cell_motion_bound_px`], what the motion blur's sub-frame
/// count of a 16 × 16 cell comes from) bounds the true image motion at random pixels of random
/// cells, for the same flight-like exposures, scenes and cameras, and is never looser than the
/// whole-image bound.
#[test]
fn cell_motion_bound_bounds_the_motion_in_its_cell() {
    let with_prism = SceneConfig {
        calibration_target: Some(PrismConfig { center_ne_m: [0.5, 1.0], ..Default::default() }),
        ..Default::default()
    };
    let mut rng = Rng::new(78);
    let (mut worst_ratio, mut gain, mut cases) = (0.0f64, 0.0f64, 0);
    for (scene_cfg, top_m) in [(SceneConfig::default(), 0.0), (with_prism, 1.8)] {
        let scene = Scene::new(&scene_cfg, 1).unwrap();
        for cam_cfg in [SimCameraConfig::default(), SimCameraConfig::paper_table2()] {
            let cam = SimCamera::new(&cam_cfg.without_noise()).unwrap();
            let r = Renderer::new(&scene, &cam).unwrap();
            for _ in 0..10 {
                let (p0, p1) = flight_exposure(&mut rng, top_m);
                let (c0, c1) = (ned_from_camera(&cam, &p0), ned_from_camera(&cam, &p1));
                let whole = r.image_motion_bound_px(&c0, &c1);
                for _ in 0..60 {
                    let (cx, cy) = (rng.below(40) as usize, rng.below(30) as usize);
                    let bound = r.cell_motion_bound_px(&c0, &c1, cx, cy);
                    assert!(bound <= whole, "cell ({cx}, {cy}): {bound} > whole-image bound {whole}");
                    gain += bound / whole;
                    cases += 1;
                    let c = BLUR_CELL_PX as f64;
                    for _ in 0..40 {
                        let u = cx as f64 * c - 0.5 + rng.uniform_range(0.0, c);
                        let v = cy as f64 * c - 0.5 + rng.uniform_range(0.0, c);
                        for moved in true_motions_px(&r, &cam, &c0, &c1, u, v, top_m) {
                            worst_ratio = worst_ratio.max(moved / bound);
                            assert!(
                                moved <= bound,
                                "cell ({cx}, {cy}) ({u:.2}, {v:.2}) moved {moved:.4} > {bound:.4} px"
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "largest true motion / cell bound {worst_ratio:.3}; cell / whole-image bound {:.3} on average",
        gain / cases as f64
    );
}

/// The grid-based motion bound bounds the true image motion of scene points everywhere in the
/// image, not only at its grid nodes: thousands of random pixels, for exposures of flight-like
/// pose changes (translation, tilt, yaw), over the ground and over the prism's top, with the
/// default and the distorted Table 2 camera. (How much tighter than the analytic bound it is
/// gets printed.)
#[test]
fn motion_bound_bounds_the_motion_between_grid_nodes() {
    let with_prism = SceneConfig {
        calibration_target: Some(PrismConfig { center_ne_m: [0.5, 1.0], ..Default::default() }),
        ..Default::default()
    };
    let mut rng = Rng::new(77);
    let mut worst_ratio = 0.0f64;
    let mut tightness = 0.0f64;
    let mut cases = 0;
    for (scene_cfg, top_m) in [(SceneConfig::default(), 0.0), (with_prism, 1.8)] {
        let scene = Scene::new(&scene_cfg, 1).unwrap();
        for cam_cfg in [SimCameraConfig::default(), SimCameraConfig::paper_table2()] {
            let cam = SimCamera::new(&cam_cfg.without_noise()).unwrap();
            let r = Renderer::new(&scene, &cam).unwrap();
            for _ in 0..12 {
                let (p0, p1) = flight_exposure(&mut rng, top_m);
                let (c0, c1) = (ned_from_camera(&cam, &p0), ned_from_camera(&cam, &p1));
                let bound = r.image_motion_bound_px(&c0, &c1);
                tightness += bound / r.image_motion_bound_analytic_px(&c0, &c1);
                cases += 1;
                for _ in 0..3000 {
                    let (u, v) = (rng.uniform_range(-0.5, 639.5), rng.uniform_range(-0.5, 479.5));
                    for moved in true_motions_px(&r, &cam, &c0, &c1, u, v, top_m) {
                        worst_ratio = worst_ratio.max(moved / bound);
                        assert!(moved <= bound, "pixel ({u:.1}, {v:.1}) moved {moved:.4} px > bound {bound:.4} px");
                    }
                }
            }
        }
    }
    eprintln!(
        "largest true motion / bound {worst_ratio:.3}; bound / analytic bound {:.3} on average",
        tightness / cases as f64
    );
}
