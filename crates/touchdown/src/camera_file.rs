//! Loading and saving camera files (OpenCV FileStorage YAML or ROS `camera_info` YAML) for the
//! subcommands; the parsing and writing themselves are the pure functions of
//! [`touchdown_vision::camera_file`].

use std::path::Path;

use anyhow::{Context, Result};
use touchdown_vision::camera::CameraModel;
use touchdown_vision::camera_file::{CameraFile, parse_camera_file, write_opencv_yaml, write_ros_yaml};

pub use touchdown_vision::camera_file::CameraFileFormat;

/// Largest camera file we read (bytes): real ones are < 10 kB even with per-view extrinsics of
/// a long calibration; this refuses a wrong path (a video, an image) with a clear message.
const MAX_CAMERA_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Reads a camera file, detecting OpenCV vs ROS format from its content. Errors name the file
/// and the field.
pub fn load_camera(path: &Path) -> Result<CameraModel> {
    Ok(load_camera_file(path)?.camera)
}

/// Like [`load_camera`], returning everything the file holds (average reprojection error,
/// ROS camera name, format).
pub fn load_camera_file(path: &Path) -> Result<CameraFile> {
    let len = std::fs::metadata(path).with_context(|| format!("cannot read camera file {}", path.display()))?.len();
    if len > MAX_CAMERA_FILE_BYTES {
        anyhow::bail!("camera file {} is {len} bytes: not a camera file", path.display());
    }
    let bytes = std::fs::read(path).with_context(|| format!("cannot read camera file {}", path.display()))?;
    let text = String::from_utf8(bytes).with_context(|| format!("camera file {} is not UTF-8 text", path.display()))?;
    parse_camera_file(&text).with_context(|| format!("camera file {}", path.display()))
}

/// Writes a camera file atomically in the given format. `avg_reprojection_error` (px) is written
/// to OpenCV files (ROS camera_info has no such field); the ROS camera name is the file stem.
pub fn save_camera(
    path: &Path,
    camera: &CameraModel,
    format: CameraFileFormat,
    avg_reprojection_error: Option<f64>,
) -> Result<()> {
    camera.validate().with_context(|| format!("not writing {}: invalid camera", path.display()))?;
    if let Some(e) = avg_reprojection_error {
        anyhow::ensure!(e.is_finite() && e >= 0.0, "not writing {}: reprojection error {e} px", path.display());
    }
    let text = match format {
        CameraFileFormat::OpenCv => write_opencv_yaml(camera, avg_reprojection_error),
        CameraFileFormat::Ros => {
            let name = path.file_stem().map_or("camera".into(), |s| s.to_string_lossy().into_owned());
            write_ros_yaml(camera, &name)
        }
    };
    crate::io::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("touchdown-camera-file-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn save_then_load_both_formats() {
        let cam = CameraModel::new(
            293.35,
            293.31,
            319.64,
            239.64,
            [1.644e-3, 3.589e-3, 6.35e-4, -6.35e-4, 1.007e-2],
            640,
            480,
        )
        .unwrap();
        let d = dir("roundtrip");
        for (name, fmt) in [("cam.yml", CameraFileFormat::OpenCv), ("ost.yaml", CameraFileFormat::Ros)] {
            let p = d.join(name);
            save_camera(&p, &cam, fmt, Some(0.2)).unwrap();
            let f = load_camera_file(&p).unwrap();
            assert_eq!((f.camera, f.format), (cam, fmt));
            assert_eq!(load_camera(&p).unwrap(), cam);
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let d = dir("errors");
        let p = d.join("broken.yml");
        std::fs::write(&p, "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, 0, 0, 0, 1, 0, 0, 0, 1 ]\n").unwrap();
        let msg = format!("{:#}", load_camera(&p).unwrap_err());
        assert!(msg.contains("broken.yml") && msg.contains("distortion_coefficients"), "{msg}");
        let missing = d.join("nope.yml");
        let msg = format!("{:#}", load_camera(&missing).unwrap_err());
        assert!(msg.contains("nope.yml"), "{msg}");
        // an invalid camera is not written, and an existing file is left untouched
        std::fs::write(&p, "keep").unwrap();
        let mut bad = CameraModel::from_hfov(640, 480, 1.0);
        bad.fx = f64::NAN;
        assert!(save_camera(&p, &bad, CameraFileFormat::OpenCv, None).is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "keep");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
