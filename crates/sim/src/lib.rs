//! # touchdown-sim
//!
//! The built-in simulator standing in for AirSim + PX4 SITL: a rendered gimbal camera over a
//! textured ground with the helipad, a rigid-body quadrotor with a PX4-like flight stack, and the
//! navigation errors of an EKF2. Deterministic from a seed. Implements the seams of
//! `touchdown-core` in-process.
#![deny(missing_docs)]

pub mod camera;
pub mod render;
pub mod scene;
pub mod vehicle;
pub mod world;
