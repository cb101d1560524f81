//! # touchdown-vision
//!
//! The vision stack of the paper (Sec. 2.1–2.2, 4.1) in pure Rust: the pinhole camera with
//! OpenCV's 5-coefficient distortion, ArUco dictionaries identical to OpenCV's, marker
//! detection, IPPE planar pose, chessboard detection and camera calibration.
//! Image buffers in, results out: no files, no clocks.
//!
//! # Conventions
//! - Camera frame: x right, y down, z along the optical axis (OpenCV).
//! - Pixel (0, 0) is the centre of the top-left pixel; a pixel covers [x−½, x+½] × [y−½, y+½].
//! - Marker corners in OpenCV order TL, TR, BR, BL, object points (−s/2, s/2, 0), (s/2, s/2, 0),
//!   (s/2, −s/2, 0), (−s/2, −s/2, 0).
//! - rvec/tvec as OpenCV: `p_camera = R(rvec) · p_marker + tvec`.
#![deny(missing_docs)]

pub mod calibrate;
pub mod camera;
pub mod camera_file;
pub mod chessboard;
pub mod detect;
pub mod dictionary;
pub mod marker;
pub mod pose;
pub mod rodrigues;
