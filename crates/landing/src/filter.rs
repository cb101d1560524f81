//! The sliding-window filters of Sec. 3.1.3: none, mean, median.
//!
//! Measurements (helipad position and azimuth) are buffered. When the strategy's 1 Hz tick finds
//! at least `L` of them in the buffer, the filter outputs their mean or median, clears the buffer
//! and pushes the output as the first element of the new buffer, so that the past keeps a weight of
//! 1/L against (L−1)/L for the new data.
//!
//! Positions are filtered component-wise in a fixed local metric frame (NED metres about the
//! autopilot's home), not in degrees of latitude/longitude; the azimuth with the circular mean or
//! circular median ([`crate::stats`]), so that headings around ±180° average correctly.
//! `none` outputs the newest measurement, under the same buffering rule, so that the three modes
//! differ only in the statistic.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::stats::{circular_mean, circular_median, mean, median};

/// Which statistic the window filter outputs.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// No filtering: the newest measurement.
    None,
    /// Component-wise mean, circular mean for the azimuth.
    Mean,
    /// Component-wise median, circular median for the azimuth (default, as the paper's best case).
    #[default]
    Median,
}

impl FilterKind {
    /// The CLI / JSON name (`none`, `mean`, `median`).
    pub fn name(&self) -> &'static str {
        match self {
            FilterKind::None => "none",
            FilterKind::Mean => "mean",
            FilterKind::Median => "median",
        }
    }
}

impl std::str::FromStr for FilterKind {
    type Err = FilterError;
    fn from_str(s: &str) -> Result<Self, FilterError> {
        match s {
            "none" => Ok(FilterKind::None),
            "mean" => Ok(FilterKind::Mean),
            "median" => Ok(FilterKind::Median),
            other => Err(FilterError::UnknownKind(other.to_string())),
        }
    }
}

/// Filter misuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The window must hold at least one measurement.
    #[error("filter window must be at least 1, got {0}")]
    ZeroWindow(usize),
    /// Unknown filter name.
    #[error("unknown filter `{0}` (expected none, mean or median)")]
    UnknownKind(String),
    /// A measurement with a NaN or infinite component was refused.
    #[error("refused a non-finite measurement")]
    NotFinite,
}

/// One helipad measurement in the filter's frame.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PadMeasurement {
    /// Helipad position in the fixed local NED frame (m).
    pub p_ned_m: Vector3<f64>,
    /// Helipad azimuth ψ_t^n (rad).
    pub azimuth_rad: f64,
}

/// Default window length L (the paper's 10).
pub const DEFAULT_WINDOW: usize = 10;

/// The buffered window filter.
#[derive(Clone, Debug)]
pub struct WindowFilter {
    kind: FilterKind,
    window: usize,
    buffer: Vec<PadMeasurement>,
}

impl WindowFilter {
    /// A filter of `kind` over `window` measurements (≥ 1).
    pub fn new(kind: FilterKind, window: usize) -> Result<Self, FilterError> {
        if window == 0 {
            return Err(FilterError::ZeroWindow(window));
        }
        Ok(Self { kind, window, buffer: Vec::with_capacity(window + 1) })
    }
    /// The statistic.
    pub fn kind(&self) -> FilterKind {
        self.kind
    }
    /// The window length L.
    pub fn window(&self) -> usize {
        self.window
    }
    /// Measurements currently buffered (including the seeded previous output).
    pub fn len(&self) -> usize {
        self.buffer.len()
    }
    /// True when nothing is buffered.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }
    /// True when a tick would produce an output (≥ L buffered).
    pub fn ready(&self) -> bool {
        self.buffer.len() >= self.window
    }
    /// Buffers a measurement; non-finite ones are refused.
    pub fn push(&mut self, m: PadMeasurement) -> Result<(), FilterError> {
        if !(m.p_ned_m.iter().all(|c| c.is_finite()) && m.azimuth_rad.is_finite()) {
            return Err(FilterError::NotFinite);
        }
        self.buffer.push(m);
        Ok(())
    }
    /// Forgets everything, including the seeded previous output.
    pub fn clear(&mut self) {
        self.buffer.clear();
    }
    /// The 1 Hz tick: when ≥ L measurements are buffered, returns the filtered value, clears the
    /// buffer and seeds it with that value. Otherwise `None` and the buffer is untouched.
    pub fn tick(&mut self) -> Option<PadMeasurement> {
        if !self.ready() {
            return None;
        }
        let out = self.statistic()?;
        self.buffer.clear();
        self.buffer.push(out);
        Some(out)
    }

    fn statistic(&self) -> Option<PadMeasurement> {
        let last = *self.buffer.last()?;
        let comp = |i: usize| -> Vec<f64> { self.buffer.iter().map(|m| m.p_ned_m[i]).collect() };
        let az: Vec<f64> = self.buffer.iter().map(|m| m.azimuth_rad).collect();
        match self.kind {
            FilterKind::None => Some(last),
            FilterKind::Mean => Some(PadMeasurement {
                p_ned_m: Vector3::new(mean(&comp(0))?, mean(&comp(1))?, mean(&comp(2))?),
                // evenly spread azimuths have no mean: keep the newest
                azimuth_rad: circular_mean(&az).unwrap_or(last.azimuth_rad),
            }),
            FilterKind::Median => Some(PadMeasurement {
                p_ned_m: Vector3::new(median(&comp(0))?, median(&comp(1))?, median(&comp(2))?),
                azimuth_rad: circular_median(&az).unwrap_or(last.azimuth_rad),
            }),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::f64::consts::PI;
    use touchdown_core::euler::wrap_pi;

    fn m(n: f64, az_deg: f64) -> PadMeasurement {
        PadMeasurement { p_ned_m: Vector3::new(n, -n, 0.5 * n), azimuth_rad: az_deg.to_radians() }
    }

    #[test]
    fn waits_for_l_then_seeds_the_next_window() {
        let mut f = WindowFilter::new(FilterKind::Mean, 4).unwrap();
        for i in 0..3 {
            f.push(m(i as f64, 0.0)).unwrap();
            assert_eq!(f.tick(), None, "fewer than L buffered");
        }
        f.push(m(3.0, 0.0)).unwrap();
        let out = f.tick().unwrap();
        assert!((out.p_ned_m.x - 1.5).abs() < 1e-12);
        assert_eq!(f.len(), 1, "previous output seeded");
        // next window: seed 1.5 + three new 10s → (1.5 + 30) / 4
        for _ in 0..3 {
            f.push(m(10.0, 0.0)).unwrap();
        }
        let out = f.tick().unwrap();
        assert!((out.p_ned_m.x - 31.5 / 4.0).abs() < 1e-12, "{}", out.p_ned_m.x);
        assert!((out.p_ned_m.y + 31.5 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn median_rejects_an_outlier_and_none_passes_the_newest() {
        let mut f = WindowFilter::new(FilterKind::Median, 5).unwrap();
        for n in [1.0, 1.1, 50.0, 0.9, 1.05] {
            f.push(m(n, 0.0)).unwrap();
        }
        assert!((f.tick().unwrap().p_ned_m.x - 1.05).abs() < 1e-12);
        let mut f = WindowFilter::new(FilterKind::None, 3).unwrap();
        for n in [1.0, 2.0, 3.0] {
            f.push(m(n, 0.0)).unwrap();
        }
        assert_eq!(f.tick().unwrap().p_ned_m.x, 3.0);
    }

    #[test]
    fn azimuth_wraps_at_plus_minus_180() {
        for kind in [FilterKind::Mean, FilterKind::Median] {
            let mut f = WindowFilter::new(kind, 4).unwrap();
            for az in [179.0, -179.0, 178.0, -178.0] {
                f.push(m(0.0, az)).unwrap();
            }
            let az = f.tick().unwrap().azimuth_rad;
            assert!(wrap_pi(az - PI).abs() < 2.0f64.to_radians(), "{kind:?}: {}", az.to_degrees());
        }
    }

    #[test]
    fn refuses_bad_input() {
        assert!(WindowFilter::new(FilterKind::Mean, 0).is_err());
        let mut f = WindowFilter::new(FilterKind::Mean, 2).unwrap();
        assert_eq!(f.push(m(f64::NAN, 0.0)), Err(FilterError::NotFinite));
        assert!(f.is_empty());
        assert_eq!("median".parse::<FilterKind>(), Ok(FilterKind::Median));
        assert!("avg".parse::<FilterKind>().is_err());
    }
}
