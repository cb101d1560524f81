//! # touchdown-landing
//!
//! The paper's companion-computer software (Sec. 3, Fig. 5, Algorithm 1): the helipad position
//! estimator, the cylindrical bias correction and its fit, the sliding-window filters, the landing
//! strategy and the evaluation metrics. Written against the seams of `touchdown-core` only: it
//! never depends on the simulator or on MAVLink, so the same code flies both.
#![deny(missing_docs)]
