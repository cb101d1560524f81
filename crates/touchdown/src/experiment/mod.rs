//! The paper's experiments (Sec. 4), one function per experiment, composed by
//! `touchdown experiment calibration|error-model|landing|paper`:
//!
//! - [`calibration`]: Sec. 4.1, a climbing spiral around the chessboard prism, then `calibrate`;
//! - [`error_model`]: Sec. 4.2, static hovers over 17 positions, the error statistics and the
//!   cylindrical correction fit (Tables 3–5, Figs. 8–13);
//! - [`landing`]: Sec. 4.3, landing groups × descent laws × flights (Tables 6–7, Figs. 14–15);
//! - [`paper`]: the paper's published numbers, shown beside ours (never used by the simulation);
//! - [`report`], [`stats`]: Markdown tables and descriptive statistics.
//!
//! # Determinism
//! Every independent run (a hover, a flight) gets its own seed [`run_seed`]`(seed, stream,
//! index)`, runs on the rayon pool, and results are collected in run order, so the outputs are
//! bit-identical for a seed whatever the thread count. Summaries use structs and fixed-order
//! vectors only (no hash maps).

pub mod calibration;
pub mod error_model;
pub mod landing;
pub mod paper;
pub mod report;
pub mod stats;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use touchdown_core::rng::Rng;

/// Seed stream of the static hovers (error model).
pub const HOVER_STREAM: u64 = 0x4E0_0001;
/// Seed stream of the landing flights.
pub const LANDING_STREAM: u64 = 0x4E0_0002;
/// Seed stream of the calibration flight.
pub const CALIBRATION_STREAM: u64 = 0x4E0_0003;

/// The seed of run `index` of an experiment stage: independent of the other runs and of the
/// thread that runs it.
pub fn run_seed(seed: u64, stream: u64, index: u64) -> u64 {
    Rng::derive(seed ^ stream.rotate_left(32), index).next_u64()
}

/// A progress bar of `len` runs for a stage (hidden when stderr is not a terminal).
pub fn stage_bar(stage: &str, len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style.progress_chars("=> "));
    bar.set_prefix(stage.to_string());
    bar
}

/// Runs `f` over `items` on the rayon pool, advancing `bar` as runs finish; results come back in
/// item order (so they do not depend on scheduling).
pub fn par_runs<T: Sync, R: Send>(
    items: &[T],
    bar: &ProgressBar,
    f: impl Fn(usize, &T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let out = items
        .par_iter()
        .enumerate()
        .map(|(i, item)| {
            let r = f(i, item);
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<R>>>();
    bar.finish_and_clear();
    out
}

/// `DIR/summary.json` of any experiment: the parts that ran, in the paper's order.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Summary {
    /// Sec. 4.1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<calibration::CalibrationSummary>,
    /// Sec. 4.2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_model: Option<error_model::ErrorModelSummary>,
    /// Sec. 4.3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landing: Option<landing::LandingSummary>,
}

impl Summary {
    /// The JSON text written to `summary.json` (pretty, newline-terminated).
    pub fn to_json(&self) -> Result<String> {
        Ok(format!("{}\n", serde_json::to_string_pretty(self)?))
    }
}

/// A statistic that is not finite (an empty group) becomes JSON `null`.
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
