//! # touchdown-core
//!
//! The vocabulary every other touchdown crate speaks: reference frames and typed poses, the
//! camera mount chain of the paper (Eq. 1, 8–10), WGS84 geodesy (Eq. 11–16, 22), a small
//! deterministic random number generator, image buffers, the message types, and the two seams
//! through which the landing system sees the world: [`seams::Autopilot`] and
//! [`seams::FrameSource`].
//!
//! This crate is pure: no files, no sockets, no clocks, no global state.
//!
//! # Conventions
//! - SI units and radians everywhere inside the code; degrees only at the CLI/report boundary.
//!   Bare floats carry their unit as a suffix (`_m`, `_rad`, `_mps`, `_s`).
//! - Time is `f64` seconds on the clock of whoever produced the sample (simulation time in the
//!   simulator, the autopilot's boot time over MAVLink).
//! - A transform is named `to_from_from`: `ned_from_body * p_body = p_ned`. The type
//!   [`Pose<To, From>`](pose::Pose) makes the product only compile when frames match.
//! - World frame: NED local tangent plane about a reference point; global: WGS84 geodetic.
//! - Body {b}: FRD (x forward, y right, z down). Camera {c}: OpenCV (x right, y down, z along the
//!   optical axis). Marker {t}: OpenCV (origin at the centre, x right, y up, z out of the
//!   marker); corners in the order TL, TR, BR, BL.
//! - Euler angles are aerospace ZYX: `R = Rz(yaw) · Ry(pitch) · Rx(roll)` maps body to NED.
//! - Pixel (0, 0) is the centre of the top-left pixel (OpenCV's convention).
#![deny(missing_docs)]

pub mod euler;
pub mod frames;
pub mod geodesy;
pub mod image;
pub mod messages;
pub mod mount;
pub mod pose;
pub mod rng;
pub mod seams;

pub use frames::{Body, Camera, Ecef, Frame, Gimbal, Marker, Ned, Socket};
pub use pose::{Point, Pose, Rotation, Vector};
