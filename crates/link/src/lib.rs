//! # touchdown-link
//!
//! The real path: an `Autopilot` over MAVLink (PX4 or PX4 SITL), a simulated MAVLink vehicle, and
//! image sources (directories, AirSim RPC, video devices).
#![deny(missing_docs)]
