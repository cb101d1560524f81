//! The landing quality metrics of Sec. 4.3: path length (Eq. 29), time to land (Eq. 30) with the
//! paper's `t_start` rule, and landing accuracy (RMSE of the last ten horizontal samples against the
//! true helipad centre, in metres and in 1e-7 degrees as in Tables 6–7).
//!
//! Trajectories are NED metres about the helipad centre (D = 0 on the pad, altitude = −D).
//! Eq. 30 prints `Time = t_start − t_land`; the duration is `t_land − t_start`.

use nalgebra::Vector3;
use serde::Serialize;
use touchdown_core::geodesy::{GeodesyError, Geodetic, LocalNed};

/// One logged sample of a flight.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TrajectorySample {
    /// Time (s).
    pub t_s: f64,
    /// Position in NED about the helipad (m).
    pub p_ned_m: Vector3<f64>,
    /// Velocity in NED (m/s); `vd > 0` is descending.
    pub v_ned_mps: Vector3<f64>,
}

impl TrajectorySample {
    fn alt_m(&self) -> f64 {
        -self.p_ned_m.z
    }
}

/// Fraction of the start altitude below which the descent counts as started (the paper's 99.8 %).
pub const START_ALTITUDE_FRACTION: f64 = 0.998;

/// Path length (Eq. 29): the sum of the distances between consecutive samples of `samples`.
pub fn path_length_m(samples: &[TrajectorySample]) -> f64 {
    samples.windows(2).map(|w| (w[1].p_ned_m - w[0].p_ned_m).norm()).sum()
}

/// The paper's `t_start` rule: index of the first sample with negative vertical speed (`vd > 0`)
/// and an altitude below 99.8 % of `start_alt_m` (the altitude the landing starts from).
pub fn t_start_index(samples: &[TrajectorySample], start_alt_m: f64) -> Option<usize> {
    samples.iter().position(|s| s.v_ned_mps.z > 0.0 && s.alt_m() < START_ALTITUDE_FRACTION * start_alt_m)
}

/// Smallest proximity band of the log-based touchdown rule (m): an EKF altitude on the ground
/// wanders by a few centimetres, so a 0.2 % band of a 20 m descent (4 cm) alone could be missed.
pub const MIN_TOUCHDOWN_BAND_M: f64 = 0.05;

/// The paper's log-based touchdown rule ("the same method as t_start"): the first sample at or after
/// `from` whose altitude is within the band `max(0.2 % · (start − rest), 5 cm)` of the resting
/// altitude `rest_alt_m` (the altitude the log shows on the ground, e.g. its last sample) and whose
/// vertical speed is no longer downward faster than 0.1 m/s (the "gradient" condition). Only the
/// first such sample counts, as the paper keeps the first term that meets both conditions.
pub fn t_land_index(samples: &[TrajectorySample], from: usize, start_alt_m: f64, rest_alt_m: f64) -> Option<usize> {
    let band = ((1.0 - START_ALTITUDE_FRACTION) * (start_alt_m - rest_alt_m)).max(MIN_TOUCHDOWN_BAND_M);
    // 0.1 m/s: well below MPC_LAND_SPEED (0.7 m/s), above an EKF's velocity noise at rest
    samples
        .iter()
        .enumerate()
        .skip(from)
        .find(|(_, s)| s.alt_m() - rest_alt_m <= band && s.v_ned_mps.z < 0.1)
        .map(|(i, _)| i)
}

/// Landing accuracy: RMSE of horizontal positions against the pad centre.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct LandingAccuracy {
    /// RMSE of the horizontal distance to the pad centre (m).
    pub rmse_m: f64,
    /// RMSE of the (Δlatitude, Δlongitude) to the pad centre, in units of 1e-7 degrees (Tables 6–7).
    pub rmse_1e7_deg: f64,
    /// Number of samples used.
    pub n: usize,
}

/// Number of final samples in the landing accuracy (the paper's ten).
pub const ACCURACY_SAMPLES: usize = 10;

/// Landing accuracy over the last [`ACCURACY_SAMPLES`] samples (NED about the pad) against the pad
/// centre at `pad` (WGS84). `None` for an empty trajectory.
pub fn landing_accuracy(samples: &[TrajectorySample], pad: &Geodetic) -> Result<Option<LandingAccuracy>, GeodesyError> {
    let tail = &samples[samples.len().saturating_sub(ACCURACY_SAMPLES)..];
    if tail.is_empty() {
        return Ok(None);
    }
    let ned = LocalNed::new(*pad)?;
    let mut sum_m = 0.0;
    let mut sum_deg = 0.0;
    for s in tail {
        sum_m += s.p_ned_m.x.powi(2) + s.p_ned_m.y.powi(2);
        let g = ned.geodetic_from_ned(&Vector3::new(s.p_ned_m.x, s.p_ned_m.y, 0.0))?;
        let dlat = (g.lat_rad - pad.lat_rad).to_degrees();
        let dlon = (g.lon_rad - pad.lon_rad).to_degrees();
        sum_deg += dlat * dlat + dlon * dlon;
    }
    let n = tail.len() as f64;
    Ok(Some(LandingAccuracy { rmse_m: (sum_m / n).sqrt(), rmse_1e7_deg: (sum_deg / n).sqrt() * 1e7, n: tail.len() }))
}

/// All the Sec. 4.3 figures of one flight.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct LandingMetrics {
    /// `t_start` by the paper's rule (s); `None` if the descent never started.
    pub t_start_s: Option<f64>,
    /// Touchdown by the log rule (s).
    pub t_land_log_s: Option<f64>,
    /// Touchdown by the simulator's contact (s), when known.
    pub t_land_contact_s: Option<f64>,
    /// Eq. 30 duration (s) from `t_start` to the touchdown used (contact if known, else log rule).
    pub time_s: Option<f64>,
    /// Eq. 29 path length (m) over the same interval.
    pub distance_m: Option<f64>,
    /// Horizontal distance from the pad centre at touchdown (m).
    pub touchdown_error_m: Option<f64>,
    /// RMSE of the last ten horizontal samples.
    pub accuracy: Option<LandingAccuracy>,
}

/// Computes the metrics of a flight from its samples (NED about the pad), the altitude the landing
/// started from, the optional true contact time, and the pad's WGS84 position.
pub fn landing_metrics(
    samples: &[TrajectorySample],
    start_alt_m: f64,
    contact_t_s: Option<f64>,
    pad: &Geodetic,
) -> Result<LandingMetrics, GeodesyError> {
    let start = t_start_index(samples, start_alt_m);
    let rest_alt = samples.last().map(|s| s.alt_m()).unwrap_or(0.0);
    let land_log = start.and_then(|i| t_land_index(samples, i, start_alt_m, rest_alt));
    let t_start_s = start.and_then(|i| samples.get(i)).map(|s| s.t_s);
    let t_land_log_s = land_log.and_then(|i| samples.get(i)).map(|s| s.t_s);
    // the interval ends at the contact sample when known, else at the log-rule sample
    let end = match contact_t_s {
        Some(tc) => samples.iter().position(|s| s.t_s >= tc),
        None => land_log,
    };
    let (time_s, distance_m, touchdown_error_m) = match (start, end) {
        (Some(a), Some(b)) if b >= a => {
            let seg = &samples[a..=b];
            let td = samples.get(b).map(|s| s.p_ned_m.x.hypot(s.p_ned_m.y));
            (Some(samples[b].t_s - samples[a].t_s), Some(path_length_m(seg)), td)
        }
        _ => (None, None, None),
    };
    Ok(LandingMetrics {
        t_start_s,
        t_land_log_s,
        t_land_contact_s: contact_t_s,
        time_s,
        distance_m,
        touchdown_error_m,
        accuracy: landing_accuracy(samples, pad)?,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn s(t: f64, n: f64, e: f64, d: f64, vd: f64) -> TrajectorySample {
        TrajectorySample { t_s: t, p_ned_m: Vector3::new(n, e, d), v_ned_mps: Vector3::new(0.0, 0.0, vd) }
    }

    /// A hand-made flight: 2 s hover at 20 m, a 3-4-5 slant descent to the ground in 20 s, rest.
    fn flight() -> Vec<TrajectorySample> {
        let mut v = Vec::new();
        for k in 0..=20 {
            v.push(s(k as f64 * 0.1, 3.0, 4.0, -20.0, 0.0));
        }
        // from (3, 4, -20) to (0, 0, 0) linearly over 20 s: |Δ| = √(9 + 16 + 400) = √425
        for k in 1..=200 {
            let f = k as f64 / 200.0;
            v.push(s(
                2.0 + k as f64 * 0.1,
                3.0 * (1.0 - f),
                4.0 * (1.0 - f),
                -20.0 * (1.0 - f),
                if k < 200 { 1.0 } else { 0.0 },
            ));
        }
        for k in 1..=30 {
            v.push(s(22.0 + k as f64 * 0.1, 0.0, 0.0, 0.0, 0.0));
        }
        v
    }

    #[test]
    fn path_length_and_times_of_a_known_descent() {
        let f = flight();
        let pad = Geodetic::from_degrees(40.4, -3.7, 650.0);
        let m = landing_metrics(&f, 20.0, Some(22.0), &pad).unwrap();
        // first descending sample is k=1 at t=2.1, altitude 19.9 < 19.96
        assert!((m.t_start_s.unwrap() - 2.1).abs() < 1e-9, "{:?}", m.t_start_s);
        assert!((m.t_land_log_s.unwrap() - 22.0).abs() < 1e-9, "{:?}", m.t_land_log_s);
        assert!((m.time_s.unwrap() - 19.9).abs() < 1e-9);
        let full = 425f64.sqrt();
        assert!((m.distance_m.unwrap() - full * 199.0 / 200.0).abs() < 1e-9, "{:?}", m.distance_m);
        assert!(m.touchdown_error_m.unwrap() < 1e-12);
        assert!(m.accuracy.unwrap().rmse_m < 1e-12);
    }

    #[test]
    fn rmse_of_the_last_ten_in_metres_and_degrees() {
        let pad = Geodetic::from_degrees(0.0, 0.0, 0.0);
        let mut f: Vec<TrajectorySample> = (0..5).map(|k| s(k as f64, 100.0, 100.0, 0.0, 0.0)).collect();
        // last ten: alternate 0.3 m North and 0.4 m East → every sample at distance 0.3 or 0.4
        for k in 0..10 {
            let (n, e) = if k % 2 == 0 { (0.3, 0.0) } else { (0.0, 0.4) };
            f.push(s(5.0 + k as f64, n, e, 0.0, 0.0));
        }
        let a = landing_accuracy(&f, &pad).unwrap().unwrap();
        assert_eq!(a.n, 10);
        let expected = ((0.09 + 0.16) / 2.0f64).sqrt();
        assert!((a.rmse_m - expected).abs() < 1e-12);
        // at the equator 1° of latitude ≈ 110574 m and of longitude ≈ 111320 m (WGS84)
        let dlat = 0.3 / 110_574.3;
        let dlon = 0.4 / 111_319.5;
        let expected_deg = ((dlat * dlat + dlon * dlon) / 2.0f64).sqrt() * 1e7;
        // 1e-4 relative: the two arc lengths above are quoted to 6-7 significant digits
        assert!((a.rmse_1e7_deg - expected_deg).abs() < 1e-4 * expected_deg, "{} vs {}", a.rmse_1e7_deg, expected_deg);
    }

    #[test]
    fn a_hover_has_no_start() {
        let f: Vec<_> = (0..50).map(|k| s(k as f64 * 0.1, 0.0, 0.0, -20.0, 0.0)).collect();
        assert_eq!(t_start_index(&f, 20.0), None);
        let m = landing_metrics(&f, 20.0, None, &Geodetic::from_degrees(0.0, 0.0, 0.0)).unwrap();
        assert_eq!(m.time_s, None);
    }
}
