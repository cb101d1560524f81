//! `touchdown sim snapshot`: one rendered frame of the simulated camera at a vehicle pose, and
//! optionally the ground truth of what it shows.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use touchdown_core::euler::EulerZyx;
use touchdown_core::image::GrayImage;
use touchdown_core::rng::Rng;
use touchdown_core::{Body, Ned, Pose};
use touchdown_sim::camera::{SimCamera, SimCameraConfig};
use touchdown_sim::render::{Renderer, ned_from_camera};
use touchdown_sim::scene::{Scene, SceneConfig};

const AFTER_HELP: &str = "\
Examples:
  touchdown sim snapshot --pose 0,0,-10,0,0,0 -o frame.png --truth truth.json
  touchdown sim snapshot --pose 3,-2,-6,5,-10,30 --config sim.toml --seed 7 -o frame.png

The pose is the vehicle's body origin in NED metres about the helipad (at the NED origin) and its
ZYX Euler angles roll, pitch, yaw in degrees. The camera hangs below the body through the mount
chain (default: looking straight down, image top towards the nose, 0.1 m below the CG).

--config reads a TOML file with optional [scene] and [camera] tables (touchdown_sim::scene::SceneConfig
and touchdown_sim::camera::SimCameraConfig; every field has a default), e.g.
  [camera]
  read_noise_e = 0.0
  shot_noise = false
  [camera.intrinsics]
  fx = 293.35
  fy = 293.31
  cx = 319.64
  cy = 239.64
  dist = [0.001644, 0.003589, 0.000635, -0.000635, 0.01007]
  [scene.helipad]
  pad_art = true
--camera reads an OpenCV/ROS camera YAML and replaces the intrinsics of [camera].

--truth writes JSON: {\"marker_corners_px\": [[x,y]x4] (TL,TR,BR,BL; null if a corner is behind the
camera), \"marker_fully_visible\": bool, \"camera\": {\"fx\",\"fy\",\"cx\",\"cy\",\"dist\":[5],\"width\",\"height\"},
\"pose\": {\"n\",\"e\",\"d\" (m),\"roll\",\"pitch\",\"yaw\" (deg)}, \"seed\", \"photometry\": {...},
\"chessboard_corners_px\" (only with a calibration target)}.";

/// Arguments of `touchdown sim snapshot`.
#[derive(clap::Args, Debug)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Vehicle pose N,E,D,ROLL,PITCH,YAW (metres about the helipad, degrees).
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    /// True camera (OpenCV FileStorage or ROS camera_info YAML); overrides the intrinsics of the
    /// config's [camera] table. Default: 640×480, HFOV 95°, no distortion.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Simulator TOML with optional [scene] and [camera] tables.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the ground texture and the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write the ground truth (ideal marker corners, camera, pose) as JSON here.
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

/// The `--config` file.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SnapshotConfig {
    /// The scene.
    pub scene: SceneConfig,
    /// The camera.
    pub camera: SimCameraConfig,
}

/// Parses `N,E,D,ROLL,PITCH,YAW` (m, degrees).
pub fn parse_pose(s: &str) -> Result<[f64; 6]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 6 {
        bail!("--pose needs 6 comma-separated numbers N,E,D,ROLL,PITCH,YAW, got {} in {s:?}", parts.len());
    }
    let mut out = [0.0; 6];
    for (o, (p, name)) in out.iter_mut().zip(parts.iter().zip(["N", "E", "D", "ROLL", "PITCH", "YAW"])) {
        let v: f64 = p.parse().with_context(|| format!("--pose {name} = {p:?} is not a number"))?;
        if !v.is_finite() {
            bail!("--pose {name} = {p:?} is not finite");
        }
        *o = v;
    }
    Ok(out)
}

/// The vehicle pose NED ← body from `[n, e, d, roll°, pitch°, yaw°]`.
pub fn ned_from_body(p: &[f64; 6]) -> Pose<Ned, Body> {
    let rot = EulerZyx::from_degrees(p[3], p[4], p[5]).rotation::<Ned, Body>();
    Pose::from_parts(rot, nalgebra::Vector3::new(p[0], p[1], p[2]))
}

/// Runs `touchdown sim snapshot`.
pub fn run(args: Args) -> Result<ExitCode> {
    let pose = parse_pose(&args.pose)?;
    let mut cfg = match &args.config {
        None => SnapshotConfig::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<SnapshotConfig>(&text)
                .with_context(|| format!("invalid simulator config {}", path.display()))?
        }
    };
    if let Some(path) = &args.camera {
        let model = crate::camera_file::load_camera(path)?;
        cfg.camera.width_px = model.width;
        cfg.camera.height_px = model.height;
        cfg.camera.intrinsics = Some(touchdown_sim::camera::IntrinsicsConfig {
            fx: model.fx,
            fy: model.fy,
            cx: model.cx,
            cy: model.cy,
            dist: model.dist,
        });
    }
    let camera = SimCamera::new(&cfg.camera).context("invalid camera")?;
    let scene = Scene::new(&cfg.scene, args.seed).context("invalid scene")?;
    let mut renderer = Renderer::new(&scene, &camera).context("cannot set up the renderer")?;
    let cam_pose = ned_from_camera(&camera, &ned_from_body(&pose));
    let mut rng = Rng::derive(args.seed, 0x5a4e_7000);
    let mut img = GrayImage::default();
    renderer.render(&cam_pose, &mut rng, &mut img).context("rendering failed")?;
    crate::io::save_png(&args.output, &img)?;
    if let Some(path) = &args.truth {
        let m = camera.model();
        let c = &cfg.camera;
        let truth = serde_json::json!({
            "marker_corners_px": renderer.marker_corners_px(&cam_pose),
            "marker_fully_visible": renderer.marker_fully_visible(&cam_pose),
            "chessboard_corners_px": renderer.chessboard_corners_px(&cam_pose),
            "camera": {
                "fx": m.fx, "fy": m.fy, "cx": m.cx, "cy": m.cy, "dist": m.dist,
                "width": m.width, "height": m.height,
            },
            "pose": {
                "n": pose[0], "e": pose[1], "d": pose[2],
                "roll": pose[3], "pitch": pose[4], "yaw": pose[5],
            },
            "seed": args.seed,
            "photometry": {
                "exposure_scale": c.exposure_scale,
                "gamma": c.gamma,
                "white_albedo": cfg.scene.helipad.white_albedo,
                "black_albedo": cfg.scene.helipad.black_albedo,
                "noise": c.shot_noise || c.read_noise_e > 0.0,
            },
        });
        let mut text = serde_json::to_string_pretty(&truth)?;
        text.push('\n');
        crate::io::write_atomic(path, text.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn pose_parsing_rejects_bad_input() {
        assert_eq!(parse_pose("1,2,-3,0,0,90").unwrap(), [1.0, 2.0, -3.0, 0.0, 0.0, 90.0]);
        assert!(parse_pose("1,2,3").is_err());
        assert!(parse_pose("1,2,x,0,0,0").is_err());
        assert!(parse_pose("1,2,NaN,0,0,0").is_err());
    }
}
