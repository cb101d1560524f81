//! # touchdown-landing
//!
//! The paper's companion-computer software (Sec. 3, Fig. 5, Algorithm 1): the helipad position
//! estimator, the cylindrical bias correction and its fit, the sliding-window filters, the landing
//! strategy and the evaluation metrics. Written against the seams of `touchdown-core` only: it
//! never depends on the simulator or on MAVLink, so the same code flies both.
//!
//! # Conventions
//! - The fixed local frame is NED about the autopilot's home (`NavState::home`); helipad
//!   positions are filtered there, in metres.
//! - The correction works on the helipad→UAV vector in NED (see [`correction`]).
//! - Time is the vehicle clock in seconds, always passed in, never read.
#![deny(missing_docs)]

pub mod baseline;
pub mod correction;
pub mod estimator;
pub mod filter;
pub mod front;
pub mod metrics;
pub mod mission;
pub mod stats;
pub mod strategy;
