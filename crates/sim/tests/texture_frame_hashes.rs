//! The texture and shading code is made cheaper without changing a single output byte: these
//! frames (windowed, textured, motion-blurred, oblique with the horizon, and a whole-frame
//! oblique sequence that bakes coarse horizon tiles) hash to the values recorded at 3194163,
//! before any of that work. The radiance (linear f32, before the sensor) is hashed bit for bit
//! as well as the 8-bit image, so a change that the sensor's quantisation would hide still fails.
//!
//! A failing hash means the renderer's output changed: if that is intended (a modelling change,
//! not a speed-up), record the new values and say why in the commit.
#![allow(clippy::unwrap_used)]

mod common;

use common::{busy_scene, vehicle};
use touchdown_core::image::{GrayImage, PixelRect};
use touchdown_core::pose::Rotation;
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{Renderer, TileCache, ned_from_camera};
use touchdown_sim::scene::{PrismConfig, Scene, SceneConfig};

/// FNV-1a, 64 bit.
fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

fn image_hash(img: &GrayImage) -> u64 {
    fnv1a(img.data().iter().copied())
}

fn radiance_hash(r: &[f32]) -> u64 {
    fnv1a(r.iter().flat_map(|v| v.to_bits().to_le_bytes()))
}

/// Still frames of the default scene through windows, as the landing's tracking asks for them,
/// and a whole oblique frame with the horizon through the distorted camera: (name, image hash,
/// radiance hash).
fn still_frames() -> Vec<(&'static str, u64, u64)> {
    let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let table2 = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
    let mut busy = busy_scene();
    busy.ground.textured = true;
    let busy = Scene::new(&busy, 11).unwrap();
    let win = |x0, y0, width, height| Some(PixelRect { x0, y0, width, height });
    let cases = [
        ("window 20 m", &scene, &cam, vehicle(0.5, 0.3, -20.0, 1.0, -2.0, 20.0), win(290, 210, 60, 60)),
        ("window 10 m", &scene, &cam, vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0), win(240, 160, 160, 160)),
        ("window 2 m", &scene, &cam, vehicle(0.1, -0.2, -2.0, 3.0, -4.0, 75.0), win(100, 40, 440, 400)),
        ("oblique horizon, whole", &scene, &table2, vehicle(0.0, 0.0, -8.0, 0.0, 45.0, 0.0), None),
        ("busy oblique, whole", &busy, &cam, vehicle(-3.0, 2.0, -6.0, 4.0, 30.0, -35.0), None),
    ];
    let mut out = Vec::new();
    for (name, scene, cam, v, window) in cases {
        let mut r = Renderer::new(scene, cam).unwrap();
        r.set_window(window);
        let pc = ned_from_camera(cam, &v);
        let mut img = GrayImage::default();
        r.render(&pc, &mut Rng::new(7), &mut img).unwrap();
        let rad = radiance_hash(r.render_radiance(&pc).unwrap());
        out.push((name, image_hash(&img), rad));
    }
    out
}

#[test]
fn still_frames_are_unchanged() {
    let got = still_frames();
    let want: [(&str, u64, u64); 5] = [
        ("window 20 m", 0x5b05d8de2e7dfac9, 0x627afb3a82e227f4),
        ("window 10 m", 0x5fd36e17aa5e2bb4, 0x623c2d95d8e84934),
        ("window 2 m", 0x76210bec7f646945, 0xbedc5ae498c3e00f),
        ("oblique horizon, whole", 0x5f2cf38bce4aa8ec, 0xc24b3c8a175e95bf),
        ("busy oblique, whole", 0x131ad9ab8fbb71b5, 0x5e054e1ec3d59cb3),
    ];
    for g in &got {
        eprintln!("(\"{}\", {:#018x}, {:#018x}),", g.0, g.1, g.2);
    }
    assert_eq!(got, want);
}

/// An exposure: start and end vehicle poses and the window.
type Exposure = (Pose<Ned, Body>, Pose<Ned, Body>, PixelRect);

/// The two exposures of the blur tests.
fn exposures() -> [Exposure; 2] {
    let r = |x0, y0, width, height| PixelRect { x0, y0, width, height };
    [
        (vehicle(0.5, 0.3, -10.0, 1.0, -2.0, 20.0), vehicle(0.6, 0.25, -10.0, 3.0, -3.0, 21.0), r(240, 160, 160, 160)),
        (vehicle(0.5, 0.3, -20.0, 1.0, -2.0, 20.0), vehicle(0.52, 0.31, -19.98, 1.3, -2.1, 20.2), r(290, 210, 60, 60)),
    ]
}

/// Still windowed frames along the exposures (what a motion-blurred frame averages), hashed
/// as radiance: independent of how the sub-frames are chosen and combined.
#[test]
fn moving_window_frames_are_unchanged() {
    let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let mut got = Vec::new();
    for (a, b, win) in exposures() {
        let mut r = Renderer::new(&scene, &cam).unwrap();
        r.set_window(Some(win));
        for k in 0..4 {
            let s = k as f64 / 3.0;
            let p = a.translation() + (b.translation() - a.translation()) * s;
            let q = a.rotation().q.slerp(&b.rotation().q, s);
            let v: Pose<Ned, Body> = Pose::from_parts(Rotation::from_quaternion(q), p);
            got.push(radiance_hash(r.render_radiance(&ned_from_camera(&cam, &v)).unwrap()));
        }
    }
    for g in &got {
        eprintln!("{g:#018x},");
    }
    assert_eq!(
        got,
        [
            0x623c2d95d8e84934,
            0xbf2fe6424bc8975b,
            0xb3401fc91efeb218,
            0xaff1059c82816c44,
            0x627afb3a82e227f4,
            0x9e4ee75b05cde8f6,
            0xe753b24cbf5bf6d6,
            0x423000d22994d7f6,
        ]
    );
}

/// Motion-blurred windowed frames (the landing's camera between two poses of one exposure),
/// recorded at 3194163. A deliberate change of how blur is made changes these and not the
/// other hashes here.
#[test]
fn blurred_window_frames_are_unchanged() {
    let scene = Scene::new(&SceneConfig::default(), 1).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let mut got = Vec::new();
    for (a, b, win) in exposures() {
        let mut r = Renderer::new(&scene, &cam).unwrap();
        r.set_window(Some(win));
        let (start, end) = (ned_from_camera(&cam, &a), ned_from_camera(&cam, &b));
        let mut img = GrayImage::default();
        r.render_motion(&start, &end, &mut Rng::new(9), &mut img).unwrap();
        got.push(image_hash(&img));
    }
    for g in &got {
        eprintln!("{g:#018x},");
    }
    assert_eq!(got, [0xcce773f54a477adc, 0xd49114ef47964519]);
}

/// A whole-frame oblique sequence around the calibration prism through one renderer and its
/// cache (what the calibration experiment rendered before it used a window): each frame bakes
/// coarse horizon tiles the earlier ones did not need.
#[test]
fn oblique_sequence_is_unchanged() {
    let cfg = SceneConfig { calibration_target: Some(PrismConfig::default()), ..Default::default() };
    let scene = Scene::new(&cfg, 3).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
    let mut r = Renderer::with_tile_cache(&scene, &cam, Default::default(), &TileCache::new(256)).unwrap();
    let mut rng = Rng::new(5);
    let mut got = Vec::new();
    for k in 0..4 {
        // climbing around the prism at (0, 5), looking at it obliquely (yaw towards it)
        let a = k as f64 * 0.9;
        let (n, e) = (5.0 * a.cos(), 5.0 + 5.0 * a.sin());
        let yaw = (-(a.sin())).atan2(-(a.cos())).to_degrees();
        let v = vehicle(n, e, -4.0 - k as f64, 0.0, 50.0 + 5.0 * k as f64, yaw);
        let mut img = GrayImage::default();
        r.render(&ned_from_camera(&cam, &v), &mut rng, &mut img).unwrap();
        got.push(image_hash(&img));
    }
    for g in &got {
        eprintln!("{g:#018x},");
    }
    assert_eq!(got, [0xf97471bdef6afd3e, 0xaddf07106a273640, 0x24636a3dc99672cc, 0x2c9c7ab7e7f48224]);
}
