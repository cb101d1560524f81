//! The plain-ground texture of a rendered frame against the documented texture function: every
//! pixel that sees only ground (no decal, prism or horizon in its footprint) must show
//! `T(centre, fp)`, the scene's texture evaluated exactly at the pixel centre's ground point with
//! the pixel's footprint (the larger side of the box of its four corners' ground points), up to
//! an approximation error far below the sensor noise.
//!
//! The reference here is computed independently of the renderer: rays from the camera model
//! (`undistort_px`), the pose applied in f64, the texture from `Scene::texture_albedo`.
#![allow(clippy::unwrap_used)]

mod common;

use common::vehicle;
use nalgebra::{Point3, Vector3};
use touchdown_core::{Body, Camera, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{Renderer, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

/// Ground point `(n, e)` of the ray through pixel `(u, v)`, if it meets the ground.
fn ground(cam: &SimCamera, pc: &Pose<Ned, Camera>, u: f64, v: f64) -> Option<(f64, f64)> {
    let (x, y) = cam.undistort_px(u, v)?;
    let o = pc.iso.translation.vector;
    let d = pc.iso.rotation * Vector3::new(x, y, 1.0);
    if d.z <= 1e-9 {
        return None;
    }
    let p = Point3::from(o) + d * (-o.z / d.z);
    Some((p.x, p.y))
}

struct Stats {
    pixels: usize,
    max_abs: f64,
    mean_abs: f64,
    /// Largest error over the sensor's noise σ at that pixel's albedo.
    max_over_sigma: f64,
    mean_over_sigma: f64,
}

/// The error statistics over the pixels whose footprint box `[n0, n1, e0, e1]` (m) `keep` accepts.
fn compare(scene: &Scene, cam: &SimCamera, pose: &Pose<Ned, Body>, keep: impl Fn([f64; 4]) -> bool) -> Stats {
    let mut r = Renderer::new(scene, cam).unwrap();
    let pc = ned_from_camera(cam, pose);
    let rad = r.render_radiance(&pc).unwrap().to_vec();
    let (w, h) = (cam.model().width as usize, cam.model().height as usize);
    let cfg = cam.config();
    let corners: Vec<Option<(f64, f64)>> = (0..=h)
        .flat_map(|j| (0..=w).map(move |i| (i, j)))
        .map(|(i, j)| ground(cam, &pc, i as f64 - 0.5, j as f64 - 0.5))
        .collect();
    let (mut n, mut sum, mut max, mut max_s, mut sum_s) = (0usize, 0.0, 0.0f64, 0.0f64, 0.0);
    for j in 0..h {
        for i in 0..w {
            let c = [
                corners[j * (w + 1) + i],
                corners[j * (w + 1) + i + 1],
                corners[(j + 1) * (w + 1) + i],
                corners[(j + 1) * (w + 1) + i + 1],
            ];
            let (Some(centre), true) = (ground(cam, &pc, i as f64, j as f64), c.iter().all(|p| p.is_some())) else {
                continue;
            };
            let c: Vec<(f64, f64)> = c.iter().flatten().copied().collect();
            let n0 = c.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            let n1 = c.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
            let e0 = c.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let e1 = c.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            if !keep([n0, n1, e0, e1]) {
                continue;
            }
            let exact = scene.texture_albedo(centre.0, centre.1, (n1 - n0).max(e1 - e0)) as f64;
            let err = (rad[j * w + i] as f64 - exact).abs();
            // the sensor's noise at this radiance, in radiance units (camera module docs)
            let e_el = (cfg.exposure_scale * exact).min(1.0) * cfg.full_well_e;
            let sigma = (e_el + cfg.read_noise_e.powi(2)).sqrt() / cfg.full_well_e / cfg.exposure_scale;
            n += 1;
            sum += err;
            sum_s += err / sigma;
            max = max.max(err);
            max_s = max_s.max(err / sigma);
        }
    }
    Stats {
        pixels: n,
        max_abs: max,
        mean_abs: sum / n.max(1) as f64,
        max_over_sigma: max_s,
        mean_over_sigma: sum_s / n.max(1) as f64,
    }
}

#[test]
fn plain_ground_is_the_texture_function_within_a_fraction_of_the_noise() {
    let scene = Scene::new(&SceneConfig::default(), 11).unwrap();
    let cases = [
        ("default camera, 20 m down", SimCameraConfig::default(), vehicle(7.0, 9.0, -20.0, 0.0, 0.0, 30.0)),
        ("default camera, 10 m down", SimCameraConfig::default(), vehicle(12.0, -8.0, -10.0, 2.0, -3.0, 20.0)),
        ("default camera, 3 m down", SimCameraConfig::default(), vehicle(-4.0, 3.5, -3.0, 0.0, 0.0, 0.0)),
        ("default camera, 0.6 m down", SimCameraConfig::default(), vehicle(3.0, 2.0, -0.6, 0.0, 0.0, 70.0)),
        ("default camera, oblique 8 m", SimCameraConfig::default(), vehicle(-6.0, -5.0, -8.0, 0.0, 40.0, 200.0)),
        ("Table 2 camera, 6 m tilted", SimCameraConfig::paper_table2(), vehicle(5.0, 5.0, -6.0, 10.0, -15.0, 45.0)),
    ];
    for (name, cfg, pose) in cases {
        let cam = SimCamera::new(&cfg.without_noise()).unwrap();
        // keep clear of the helipad (its quiet zone ends at 0.75 m)
        let s = compare(&scene, &cam, &pose, |[n0, n1, e0, e1]| !(n1 > -1.0 && n0 < 1.0 && e1 > -1.0 && e0 < 1.0));
        eprintln!(
            "{name}: {} px, |error| mean {:.2e} max {:.2e} (radiance); over the noise σ: mean {:.3} max {:.3}",
            s.pixels, s.mean_abs, s.max_abs, s.mean_over_sigma, s.max_over_sigma
        );
        assert!(s.pixels > 100_000, "{name}: the view is mostly plain ground");
        // Measured (2026-12-12): mean ≤ 0.006 σ, max ≤ 0.15 σ (the worst pixels sit where the
        // crack noise is interpolated across a crack edge, or on a fading octave between
        // texels). The bounds leave room for other seeds and poses and still mean "invisible
        // under the noise": a fiftieth of σ on average, under a third of σ at the worst pixel.
        // (Session 1's 2-pixel texture lattice measured 0.85 σ mean and 72 σ max here.)
        assert!(s.mean_over_sigma < 0.02, "{name}: mean error {:.3} σ", s.mean_over_sigma);
        assert!(s.max_over_sigma < 0.3, "{name}: max error {:.3} σ", s.max_over_sigma);
    }
}

/// The texture-only pixels right beside the pad: footprints that miss the helipad's ±0.75 m
/// quiet zone but meet the ±1.06 m square around its bounding circle, which until session 5 were
/// traced (and then took the same texture lookup) and are now plain ground by the test against the
/// decal's own rectangle. They must be the texture function within the plain-ground bounds of
/// the test above, from high and low, tilted and yawed.
#[test]
fn texture_beside_the_pad_is_the_texture_function_within_a_fraction_of_the_noise() {
    let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cases = [
        ("20 m", SimCameraConfig::default(), vehicle(0.3, -0.2, -20.0, 1.0, -2.0, 10.0)),
        ("6 m tilted 15, yawed 35", SimCameraConfig::default(), vehicle(0.5, 0.3, -6.0, 2.0, -15.0, 35.0)),
        ("2 m yawed 75", SimCameraConfig::default(), vehicle(0.1, -0.2, -2.0, 3.0, -4.0, 75.0)),
        (
            "Table 2 camera, 1.2 m yawed 200",
            SimCameraConfig::paper_table2(),
            vehicle(0.05, 0.1, -1.2, -2.0, 3.0, 200.0),
        ),
    ];
    for (name, cfg, pose) in cases {
        let cam = SimCamera::new(&cfg.without_noise()).unwrap();
        let (q, b) = (0.75, 0.75 * std::f64::consts::SQRT_2);
        let beside = |[n0, n1, e0, e1]: [f64; 4]| {
            let meets = |h: f64| n1 >= -h && n0 <= h && e1 >= -h && e0 <= h;
            meets(b) && !meets(q)
        };
        let s = compare(&scene, &cam, &pose, beside);
        eprintln!(
            "{name}: {} px beside the pad, |error| mean {:.2e} max {:.2e} (radiance); over the noise σ: mean {:.3} max {:.3}",
            s.pixels, s.mean_abs, s.max_abs, s.mean_over_sigma, s.max_over_sigma
        );
        // measured: 511 px at 20 m, 5848 at 6 m
        assert!(s.pixels > 400, "{name}: only {} px beside the pad", s.pixels);
        // the plain-ground bounds of the test above, unchanged
        assert!(s.mean_over_sigma < 0.02, "{name}: mean error {:.3} σ", s.mean_over_sigma);
        assert!(s.max_over_sigma < 0.3, "{name}: max error {:.3} σ", s.max_over_sigma);
    }
}
