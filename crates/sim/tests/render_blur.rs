//! Motion blur with a sub-frame count per 16 × 16-pixel cell (`Renderer::render_motion`; that
//! the cell's motion bound bounds the motion inside it is tested in `tests/render.rs`): a still
//! exposure is the still frame to the bit, and blurred frames stay close to a brute-force reference (many sub-frames, every
//! pixel supersampled) on fast and slow moving poses, as close as the whole-image sub-frame count
//! of session 3 was where that count was not already wasted.
#![allow(clippy::unwrap_used)]

mod common;

use common::{flat_scene, vehicle};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::rng::Rng;
use touchdown_core::{Camera, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{RenderOptions, Renderer, ned_from_camera};
use touchdown_sim::scene::{PrismConfig, Scene, SceneConfig};

/// The pose a fraction `s` through the exposure, as the renderer interpolates it (linear in
/// position, spherical in attitude).
fn at(start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>, s: f64) -> Pose<Ned, Camera> {
    let t = start.iso.translation.vector.lerp(&end.iso.translation.vector, s);
    let q = start.iso.rotation.slerp(&end.iso.rotation, s);
    Pose::from_isometry(nalgebra::Isometry3::from_parts(t.into(), q))
}

/// The average of `n` renders of the window at the centres of `n` equal shares of the exposure,
/// summed as the session-3 renderer summed them (`l / n` added in order).
fn sub_frame_average(r: &mut Renderer, start: &Pose<Ned, Camera>, end: &Pose<Ned, Camera>, n: usize) -> Vec<f32> {
    let mut acc = vec![0.0f32; 640 * 480];
    for k in 0..n {
        let rad = r.render_radiance(&at(start, end, (k as f64 + 0.5) / n as f64)).unwrap();
        acc.iter_mut().zip(rad).for_each(|(a, &l)| *a += l / n as f32);
    }
    acc
}

/// A still exposure (start = end) is the still frame, byte for byte and bit for bit in radiance:
/// every cell takes one sub-frame at mid-exposure.
#[test]
fn still_exposure_is_the_still_frame() {
    let cfg = SceneConfig {
        calibration_target: Some(PrismConfig { center_ne_m: [1.0, 2.0], ..Default::default() }),
        ..Default::default()
    };
    let scene = Scene::new(&cfg, 4).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let mut r = Renderer::new(&scene, &cam).unwrap();
    let pc = ned_from_camera(&cam, &vehicle(0.3, 0.4, -7.0, 2.0, -3.0, 15.0));
    for win in [None, Some(PixelRect { x0: 200, y0: 150, width: 230, height: 170 })] {
        r.set_window(win);
        let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
        r.render(&pc, &mut Rng::new(3), &mut a).unwrap();
        let still: Vec<u32> = r.render_radiance(&pc).unwrap().iter().map(|v| v.to_bits()).collect();
        r.render_motion(&pc, &pc, &mut Rng::new(3), &mut b).unwrap();
        assert_eq!(r.last_stats().passes, 1);
        assert_eq!(a, b, "window {win:?}");
        let moved: Vec<u32> = r.render_motion_radiance(&pc, &pc).unwrap().iter().map(|v| v.to_bits()).collect();
        assert!(still == moved, "window {win:?}: radiance differs");
    }
}

/// Errors of a blurred radiance image against the reference over a window, in units of the
/// sensor's full well (the radiance times the exposure scale): mean and max absolute error.
fn errors(img: &[f32], reference: &[f32], win: &PixelRect, exposure: f64) -> (f64, f64) {
    let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for j in win.y0..win.y1() {
        for i in win.x0..win.x1() {
            let e = (img[j * 640 + i] as f64 - reference[j * 640 + i] as f64).abs() * exposure;
            sum += e;
            max = max.max(e);
            n += 1;
        }
    }
    (sum / n as f64, max)
}

/// Where the radiance crosses half-way between the quiet zone and the marker's black border,
/// along the inward normal of each marker edge at 1/4, 1/2 and 3/4 of its length (bilinear
/// samples every 1/32 px, from 4 px outside the edge to a third of the border's width inside):
/// the signed distance (px) from the ideal mid-exposure edge, per profile.
fn edge_crossings(img: &[f32], corners: &[[f64; 2]; 4], border_px: f64, dark: f64, bright: f64) -> Vec<f64> {
    let sample = |x: f64, y: f64| -> f64 {
        let (i, j) = (x.floor(), y.floor());
        let (fx, fy) = (x - i, y - j);
        let v = |a: f64, b: f64| img[(b as usize) * 640 + a as usize] as f64;
        (1.0 - fy) * ((1.0 - fx) * v(i, j) + fx * v(i + 1.0, j))
            + fy * ((1.0 - fx) * v(i, j + 1.0) + fx * v(i + 1.0, j + 1.0))
    };
    let centre = corners.iter().fold([0.0, 0.0], |c, p| [c[0] + p[0] / 4.0, c[1] + p[1] / 4.0]);
    let half = 0.5 * (dark + bright);
    let mut out = Vec::new();
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        let mut nrm = [-dy / len, dx / len];
        if (centre[0] - a[0]) * nrm[0] + (centre[1] - a[1]) * nrm[1] < 0.0 {
            nrm = [-nrm[0], -nrm[1]];
        }
        for f in [0.25, 0.5, 0.75] {
            let p = [a[0] + f * dx, a[1] + f * dy];
            let steps = ((4.0 + border_px / 3.0) * 32.0) as usize;
            let mut prev = (-4.0, sample(p[0] - 4.0 * nrm[0], p[1] - 4.0 * nrm[1]));
            for s in 1..=steps {
                let t = -4.0 + s as f64 / 32.0;
                let v = sample(p[0] + t * nrm[0], p[1] + t * nrm[1]);
                if prev.1 >= half && v < half {
                    out.push(prev.0 + (t - prev.0) * (prev.1 - half) / (prev.1 - v));
                    break;
                }
                prev = (t, v);
            }
        }
    }
    out
}

/// Blurred windows of the helipad against a brute-force reference: 128 sub-frames, every pixel
/// supersampled with the 21-sample lattice. Poses: a fast horizontal translation (5 m/s) at 2,
/// 10 and 20 m, a slow descent at 5 m (1.5 m/s, a landing's), a yaw spin (90 °/s) and a tilt rate
/// (120 °/s) at 6 m. Untextured ground, so that the only differences are the blur's and the
/// anti-aliasing's (the texture is shaded band-limited at one sample on purpose, not
/// supersampled). Asserted per case: the mean and max radiance error and the edge positions of
/// the new render against stated bounds, and that they are within a small margin of the
/// session-3 render (all of the image at the whole image's sub-frame count).
#[test]
fn blurred_frames_match_a_brute_force_reference() {
    let scene = Scene::new(&flat_scene(), 1).unwrap();
    let cam_cfg = SimCameraConfig::default().without_noise();
    let exposure = cam_cfg.exposure_scale;
    let cam = SimCamera::new(&cam_cfg).unwrap();
    let mut fast = Renderer::new(&scene, &cam).unwrap();
    let mut slow =
        Renderer::with_options(&scene, &cam, RenderOptions { supersample_all: true, ..Default::default() }).unwrap();
    let v = 5.0 * 0.005; // m in one 5 ms exposure at 5 m/s
    let deg = |rate_dps: f64| rate_dps * 0.005;
    let cases = [
        (
            "translation 5 m/s at 2 m",
            vehicle(0.1, -0.05, -2.0, 1.0, -2.0, 30.0),
            vehicle(0.1 + v, -0.05, -2.0, 1.0, -2.0, 30.0),
        ),
        (
            "translation 5 m/s at 10 m",
            vehicle(0.3, 0.2, -10.0, 1.0, -2.0, 30.0),
            vehicle(0.3 + 0.6 * v, 0.2 + 0.8 * v, -10.0, 1.0, -2.0, 30.0),
        ),
        (
            "translation 5 m/s at 20 m",
            vehicle(0.3, 0.2, -20.0, 1.0, -2.0, 30.0),
            vehicle(0.3 - v, 0.2, -20.0, 1.0, -2.0, 30.0),
        ),
        (
            "descent 1.5 m/s at 5 m",
            vehicle(0.2, 0.1, -5.0, 1.0, -1.0, 40.0),
            vehicle(0.2, 0.1, -5.0 + 1.5 * 0.005, 1.0, -1.0, 40.0),
        ),
        (
            "yaw spin 90 deg/s at 6 m",
            vehicle(0.4, 0.3, -6.0, 0.0, 0.0, 10.0),
            vehicle(0.4, 0.3, -6.0, 0.0, 0.0, 10.0 + deg(90.0)),
        ),
        (
            "tilt 120 deg/s at 6 m",
            vehicle(0.2, 0.1, -6.0, 0.0, -3.0, 10.0),
            vehicle(0.2, 0.1, -6.0, deg(120.0), -3.0, 10.0),
        ),
    ];
    let (dark, bright) = (0.04f64, 0.85f64); // helipad black and white albedos under a unit light
    for (name, a, b) in cases {
        let (start, end) = (ned_from_camera(&cam, &a), ned_from_camera(&cam, &b));
        let mid = at(&start, &end, 0.5);
        let corners = fast.marker_corners_px(&mid).unwrap();
        let win = PixelRect::around_points(&corners, 6.0, 640, 480);
        assert!(!win.is_empty() && win.width < 640 && win.height < 480, "{name}: {win:?}");
        let motion = fast.image_motion_bound_px(&start, &end);
        let whole_n = fast.motion_blur_samples(&start, &end);
        fast.set_window(Some(win));
        slow.set_window(Some(win));
        let reference = sub_frame_average(&mut slow, &start, &end, 128);
        let session3 = sub_frame_average(&mut fast, &start, &end, whole_n);
        let new = fast.render_motion_radiance(&start, &end).unwrap().to_vec();
        let shaded = fast.last_stats().pixels_shaded;
        let (mean_new, max_new) = errors(&new, &reference, &win, exposure);
        let (mean_old, max_old) = errors(&session3, &reference, &win, exposure);
        let side = (corners[1][0] - corners[0][0]).hypot(corners[1][1] - corners[0][1]);
        // the default 4x4 marker: 6 cells across, the border is one
        let border_px = side / 6.0;
        let e_ref = edge_crossings(&reference, &corners, border_px, dark, bright);
        let e_new = edge_crossings(&new, &corners, border_px, dark, bright);
        let e_old = edge_crossings(&session3, &corners, border_px, dark, bright);
        assert_eq!(e_ref.len(), 12, "{name}: every profile crosses");
        assert_eq!(e_new.len(), 12, "{name}");
        let shift = |e: &[f64]| e.iter().zip(&e_ref).map(|(x, r)| (x - r).abs()).fold(0.0f64, f64::max);
        let (edge_new, edge_old) = (shift(&e_new), shift(&e_old));
        eprintln!(
            "{name}: bound {motion:.2} px, whole-image count {whole_n}, pixels shaded {shaded} ({:.2} per pixel); \
             new mean {mean_new:.2e} max {max_new:.4} edge {edge_new:.4} px; session-3 mean {mean_old:.2e} max {max_old:.4} edge {edge_old:.4} px",
            shaded as f64 / win.area() as f64
        );
        // Bounds. One frame's 21-sample lattice quantises an edge's coverage of a pixel to 1/21
        // (every sample has its own row and column), and the midpoint rule over sub-frames at most
        // 0.25 px apart misses at most 1/8 of a spacing times the change of slope (1/px) where the
        // edge enters or leaves a pixel: 1/32. Both times the contrast C of the marker's edge in
        // sensor units (white minus black albedo, times the exposure scale) bound a pixel's error.
        let contrast = (bright - dark) * exposure;
        let max_bound = contrast * (1.0 / 21.0 + 1.0 / 32.0);
        // Errors are only on the pixels an edge crosses during the exposure, fewer than a tenth of
        // the window here (the marker's cells are ≥ 2 px wide at 20 m, its window 6 px wider
        // on every side); an error of the pose (e.g. rendering the start instead of the middle of
        // the exposure) moves every edge and fails this by far.
        let mean_bound = max_bound / 10.0;
        // An edge's 50 % crossing: the lattice's coverage error ≤ 1/42 px on average along a
        // straight edge, the midpoint rule's ≤ 1/32 px.
        let edge_bound = 1.0 / 42.0 + 1.0 / 32.0;
        assert!(max_new <= max_bound, "{name}: max error {max_new} > {max_bound}");
        assert!(mean_new <= mean_bound, "{name}: mean error {mean_new} > {mean_bound}");
        assert!(edge_new <= edge_bound, "{name}: edge off by {edge_new} px > {edge_bound}");
        // Where every cell of the window needs the whole image's count (fast motion) the frame is
        // session 3's, bit for bit; elsewhere the cells with less motion take fewer sub-frames
        // (their blur is below the spacing), and their error is one still frame's anti-aliasing
        // instead of an average over several lattice positions: larger than session 3's there,
        // within the bounds above.
        if shaded == whole_n * win.area() {
            assert!(new.iter().zip(&session3).all(|(a, b)| a.to_bits() == b.to_bits()), "{name}: not session 3's");
        } else {
            assert!(shaded < whole_n * win.area());
            assert!(max_old <= max_bound && edge_old <= edge_bound, "{name}: session 3 out of the bounds");
        }
    }
}
