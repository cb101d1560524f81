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

/// [`par_runs`] that starts the runs in descending order of `cost` (a stable sort: equal costs in
/// item order), each as soon as a thread is free, so that the long runs do not come last and
/// leave a core idle at the end of the stage. Results come back in item order, and on failure
/// the error of the first failing item in item order is returned: neither depends on
/// scheduling.
pub fn par_runs_longest_first<T: Sync, R: Send, K: Ord>(
    items: &[T],
    bar: &ProgressBar,
    cost: impl Fn(&T) -> K,
    f: impl Fn(usize, &T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost(&items[i])));
    // par_bridge hands the items out one at a time, in this order, to whichever thread is free
    let mut done: Vec<(usize, Result<R>)> = order
        .into_iter()
        .par_bridge()
        .map(|i| {
            let r = f(i, &items[i]);
            bar.inc(1);
            (i, r)
        })
        .collect();
    bar.finish_and_clear();
    done.sort_unstable_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Results in item order and the first failing item's error, whatever the start order and
    /// the thread count; every item runs once, the costliest first.
    #[test]
    fn longest_first_keeps_item_order() {
        let items: Vec<u64> = (0..40).map(|i| (i * 7919) % 23).collect();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let started = std::sync::Mutex::new(Vec::new());
            let out = pool
                .install(|| {
                    par_runs_longest_first(
                        &items,
                        &ProgressBar::hidden(),
                        |&c| c,
                        |i, &c| {
                            started.lock().unwrap().push(c);
                            Ok((i, c * 10))
                        },
                    )
                })
                .unwrap();
            let expect: Vec<(usize, u64)> = items.iter().enumerate().map(|(i, &c)| (i, c * 10)).collect();
            assert_eq!(out, expect, "{threads} threads");
            let started = started.into_inner().unwrap();
            assert_eq!(started.len(), items.len());
            if threads == 1 {
                // one thread takes them in the schedule's order
                assert!(started.windows(2).all(|w| w[0] >= w[1]), "{started:?}");
            }
            let err = pool
                .install(|| {
                    par_runs_longest_first(
                        &items,
                        &ProgressBar::hidden(),
                        |&c| c,
                        |i, _| {
                            if i % 5 == 3 { anyhow::bail!("item {i}") } else { Ok(i) }
                        },
                    )
                })
                .unwrap_err();
            assert_eq!(err.to_string(), "item 3", "{threads} threads");
        }
    }
}
