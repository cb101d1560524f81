//! Helpers shared by the renderer's integration tests.
// each test crate uses a part of these
#![allow(dead_code)]

use nalgebra::Vector3;
use touchdown_core::euler::EulerZyx;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::scene::{DistractorConfig, PrismConfig, SceneConfig};

/// A vehicle pose: NED metres and ZYX Euler angles in degrees.
pub fn vehicle(n: f64, e: f64, d: f64, roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Pose<Ned, Body> {
    Pose::from_parts(EulerZyx::from_degrees(roll_deg, pitch_deg, yaw_deg).rotation(), Vector3::new(n, e, d))
}

/// The default scene without the ground texture.
pub fn flat_scene() -> SceneConfig {
    let mut s = SceneConfig::default();
    s.ground.textured = false;
    s
}

/// Every kind of pixel: the helipad with its art, the calibration prism (chessboard on its top)
/// and two distractors near the pad, on an untextured ground.
pub fn busy_scene() -> SceneConfig {
    let mut s = flat_scene();
    s.helipad.pad_art = true;
    s.calibration_target = Some(PrismConfig { center_ne_m: [1.0, 4.0], yaw_deg: 25.0, ..Default::default() });
    s.distractors = vec![
        DistractorConfig::Square { size_m: 0.7, center_ne_m: [-3.0, 2.0], yaw_deg: 17.0, albedo: 0.03 },
        DistractorConfig::Marker {
            dictionary: "5x5_1000".into(),
            id: 3,
            size_m: 0.5,
            center_ne_m: [2.5, -3.0],
            yaw_deg: -40.0,
        },
    ];
    s
}
