//! The vision front end of Fig. 5 on the `touchdown-vision` stack: ArUco detection, then IPPE
//! pose of each identified marker with the (believed) camera model and the marker size.

use touchdown_core::image::GrayImage;
use touchdown_core::messages::MarkerObservation;
use touchdown_vision::camera::CameraModel;
use touchdown_vision::detect::{ArucoDetector, DetectorParams};
use touchdown_vision::dictionary::Dictionary;
use touchdown_vision::pose::solve_square;

use crate::mission::{FrontError, MarkerFront};

/// Detection + pose with the workspace's own detector and IPPE solver.
#[derive(Debug)]
pub struct ArucoFront {
    detector: ArucoDetector<'static>,
    camera: CameraModel,
    marker_size_m: f64,
    /// Markers whose pose failed (degenerate corners...), counted for diagnostics.
    pose_failures: u64,
}

impl ArucoFront {
    /// A front end for dictionary `dictionary` (OpenCV name, e.g. `5x5_1000`), markers of side
    /// `marker_size_m`, seen through `camera` (the calibration the landing system believes).
    pub fn new(
        dictionary: &str,
        params: DetectorParams,
        camera: CameraModel,
        marker_size_m: f64,
    ) -> Result<Self, FrontError> {
        let dict = Dictionary::predefined(dictionary).map_err(|e| FrontError(e.to_string()))?;
        let detector = ArucoDetector::new(dict, params).map_err(|e| FrontError(e.to_string()))?;
        if !(marker_size_m.is_finite() && marker_size_m > 0.0) {
            return Err(FrontError(format!("marker size must be a positive length, got {marker_size_m} m")));
        }
        Ok(Self { detector, camera, marker_size_m, pose_failures: 0 })
    }
    /// Markers identified whose pose could not be solved, so far.
    pub fn pose_failures(&self) -> u64 {
        self.pose_failures
    }
}

impl MarkerFront for ArucoFront {
    fn observe(&mut self, image: &GrayImage) -> Result<Vec<MarkerObservation>, FrontError> {
        if image.width() == 0 || image.height() == 0 {
            return Ok(Vec::new());
        }
        let markers = self.detector.detect(image).map_err(|e| FrontError(e.to_string()))?.to_vec();
        let mut out = Vec::with_capacity(markers.len());
        for m in markers {
            match solve_square(&m.corners_px, self.marker_size_m, &self.camera) {
                Ok(p) => out.push(MarkerObservation {
                    id: m.id,
                    corners_px: m.corners_px,
                    camera_from_marker: p.best.camera_from_marker(),
                    reprojection_error_px: p.best.reprojection_error_px,
                    // the vision crate reports best/alternative in [0, 1]; the message type
                    // carries alternative/best ≥ 1
                    ambiguity_ratio: if p.ambiguity_ratio > 0.0 { 1.0 / p.ambiguity_ratio } else { f64::INFINITY },
                }),
                Err(_) => self.pose_failures += 1,
            }
        }
        Ok(out)
    }
}
