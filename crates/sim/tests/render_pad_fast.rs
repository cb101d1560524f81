//! The pixels around the helipad that the plain-ground pass now decides without tracing (the
//! footprint box tested against each decal's own rectangle, and a box inside one uniform part
//! of a decal shaded once from its f32 footprint grown by the f32 error bound) keep the exact
//! path's values bit for bit: frames around the pad — high and low, tilted, yawed, through the
//! distorted Table 2 camera, over the default scene and the busy one (pad art, a yawed prism,
//! yawed distractors) — hash to the values recorded at c950ef3, before that work, when every
//! pixel whose box met a decal's bounding-circle square was traced. The radiance (linear f32,
//! before the sensor) is hashed, so a change the sensor's quantisation would hide still fails.
#![allow(clippy::unwrap_used)]

mod common;

use common::{busy_scene, vehicle};
use touchdown_core::image::PixelRect;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{RenderStats, Renderer, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

/// FNV-1a, 64 bit, over the radiance's bits.
fn radiance_hash(r: &[f32]) -> u64 {
    r.iter()
        .flat_map(|v| v.to_bits().to_le_bytes())
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The poses: (name, vehicle pose, Table 2 camera instead of the default one).
fn poses() -> Vec<(&'static str, Pose<Ned, Body>, bool)> {
    vec![
        ("20 m", vehicle(0.3, -0.2, -20.0, 1.0, -2.0, 10.0), false),
        ("10 m yawed 35", vehicle(0.5, 0.3, -10.0, 2.0, -3.0, 35.0), false),
        ("4 m tilted 15 yawed 120", vehicle(-0.4, 0.6, -4.0, 5.0, 15.0, 120.0), false),
        ("2 m yawed 75", vehicle(0.1, -0.2, -2.0, 3.0, -4.0, 75.0), false),
        ("1 m yawed 200", vehicle(0.05, 0.1, -1.0, -2.0, 3.0, 200.0), false),
        ("0.6 m yawed 45", vehicle(0.2, -0.1, -0.6, 0.0, 0.0, 45.0), false),
        ("oblique 8 m", vehicle(-6.0, -5.0, -8.0, 0.0, 30.0, 40.0), false),
        ("Table 2, 6 m tilted 20", vehicle(1.0, -1.5, -6.0, 20.0, -10.0, 300.0), true),
        ("Table 2, 1.5 m yawed 10", vehicle(-0.1, 0.2, -1.5, 4.0, 2.0, 10.0), true),
    ]
}

/// The window the landing would ask for around the marker (its corners' box grown by 40 px),
/// or the whole image when a corner is behind the camera.
fn window(r: &Renderer, pc: &Pose<Ned, touchdown_core::Camera>) -> Option<PixelRect> {
    let c = r.marker_corners_px(pc)?;
    let (w, h) = (r.camera().model().width as f64, r.camera().model().height as f64);
    let x0 = c.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min) - 40.0;
    let x1 = c.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + 40.0;
    let y0 = c.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min) - 40.0;
    let y1 = c.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max) + 40.0;
    let (x0, y0) = (x0.clamp(0.0, w) as usize, y0.clamp(0.0, h) as usize);
    let (x1, y1) = (x1.clamp(0.0, w) as usize, y1.clamp(0.0, h) as usize);
    Some(PixelRect { x0, y0, width: x1.saturating_sub(x0), height: y1.saturating_sub(y0) })
}

/// (scene, pose) name, radiance hash and the work counters of each frame.
fn frames() -> Vec<(String, u64, RenderStats)> {
    let default = Scene::new(&SceneConfig::default(), 1).unwrap();
    let mut busy = busy_scene();
    busy.ground.textured = true;
    let busy = Scene::new(&busy, 11).unwrap();
    let cam = SimCamera::new(&SimCameraConfig::default()).unwrap();
    let table2 = SimCamera::new(&SimCameraConfig::paper_table2()).unwrap();
    let mut out = Vec::new();
    for (scene_name, scene) in [("default", &default), ("busy", &busy)] {
        for (name, v, t2) in poses() {
            let cam = if t2 { &table2 } else { &cam };
            let mut r = Renderer::new(scene, cam).unwrap();
            let pc = ned_from_camera(cam, &v);
            r.set_window(window(&r, &pc));
            let h = radiance_hash(r.render_radiance(&pc).unwrap());
            out.push((format!("{scene_name}, {name}"), h, r.last_stats()));
        }
    }
    out
}

#[test]
fn pad_frames_are_the_exact_paths_to_the_bit() {
    let got = frames();
    for (name, h, s) in &got {
        eprintln!(
            "(\"{name}\", {h:#018x}), // shaded {}, traced {}, uniform decal {}",
            s.pixels_shaded, s.pixels_exact, s.pixels_uniform_decal
        );
    }
    // recorded at c950ef3 (every pixel whose box met a decal's bounding-circle square traced)
    let want: [(&str, u64); 18] = [
        ("default, 20 m", 0x267fbc8998593e87),
        ("default, 10 m yawed 35", 0x4b82f1133dd5480b),
        ("default, 4 m tilted 15 yawed 120", 0x2ad50c4b0fe3e747),
        ("default, 2 m yawed 75", 0x37b72ed14d4e6608),
        ("default, 1 m yawed 200", 0x9c438a6ad262cd1e),
        ("default, 0.6 m yawed 45", 0x196e75e44266c15d),
        ("default, oblique 8 m", 0x580d6a3d131ccd94),
        ("default, Table 2, 6 m tilted 20", 0xac0e2a2be2c6b42d),
        ("default, Table 2, 1.5 m yawed 10", 0xe1f842eadb58d6cc),
        ("busy, 20 m", 0xc2d5607af2c5353a),
        ("busy, 10 m yawed 35", 0x9540ba527414f4e4),
        ("busy, 4 m tilted 15 yawed 120", 0xec344d5f0555188b),
        ("busy, 2 m yawed 75", 0x344f712f6427448b),
        ("busy, 1 m yawed 200", 0x668eee1ddc6836bc),
        ("busy, 0.6 m yawed 45", 0x8d817c5759620821),
        ("busy, oblique 8 m", 0x5a057c5140fd7762),
        ("busy, Table 2, 6 m tilted 20", 0x418335086a1f4873),
        ("busy, Table 2, 1.5 m yawed 10", 0xf8598248a1ae7e94),
    ];
    let hashes: Vec<(&str, u64)> = got.iter().map(|(n, h, _)| (n.as_str(), *h)).collect();
    assert_eq!(hashes, want);
}

/// The work the change saves, counted: over the default scene only the pad's edges are traced
/// (at c950ef3 every pixel of the pad's ±1.06 m square was: 1053 of the 9409 pixels at 20 m, all
/// of the window from 2 m down), and the pad's uniform interior is shaded from its footprint.
#[test]
fn pad_interior_is_not_traced() {
    for (name, _, s) in frames().iter().filter(|(n, ..)| n.starts_with("default")) {
        // measured: at most 4.7 % of the window traced (the 20 m frame: 255 of 9409 px, the
        // marker's cell edges and the quiet zone's outline); 10 % leaves room for other poses
        // and still fails if the interior or the square around the pad were traced again
        // (11 % at 20 m, 20-100 % in the other frames at c950ef3)
        let traced = s.pixels_exact as f64 / s.pixels_shaded as f64;
        assert!(traced < 0.10, "{name}: {:.1} % of the window traced", 100.0 * traced);
        assert!(s.pixels_uniform_decal > s.pixels_exact, "{name}: {s:?}");
    }
}
