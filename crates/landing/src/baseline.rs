//! The GPS-only baseline: land at the surveyed helipad coordinates using only the navigation
//! estimate. Go to the pad at the current altitude (one DO_REPOSITION), wait until the vehicle has
//! arrived there — within `accept_radius_m` of the pad and slower than `settle_speed_mps`, both by
//! the estimate, for `settle_time_s` without a break (or `timeout_s` passed) — then the
//! autopilot's land mode. No camera: what is left is
//! the GPS/EKF error, which is what vision removes.
//!
//! # Why it waits until the vehicle is at the pad
//! The PX4 way to land at a surveyed point is a mission (waypoint, then NAV_LAND with the pad's
//! coordinates). There the land phase keeps the horizontal setpoint at the land item's coordinates
//! (`FlightTaskAuto::_prepareLandSetpoints`: `_land_position` is the triplet's target xy) while it
//! descends, so the vehicle keeps converging on the pad during the whole descent, whenever the
//! move-to-land waypoint counted as reached. Our [`Autopilot::land`] seam is PX4's Land *mode*
//! (MAV_CMD_NAV_LAND without coordinates, what MAVSDK's `action.land()` sends): it lands where the
//! vehicle is (its stopping point). Handing over at the edge of a 0.3 m radius while PX4's
//! reposition was still creeping in (≈ 0.2 m/s at 0.3 m) therefore landed 0.3–0.47 m off the pad
//! in session 2 — an error of the hand-over, not of GPS. Waiting until the vehicle has arrived
//! makes the land-mode landing equivalent to the mission's, up to the radius; the cost is the few
//! seconds PX4 would have spent converging during the descent instead of before it.
//!
//! [`Autopilot::land`]: touchdown_core::seams::Autopilot::land

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{GotoSetpoint, NavState};

use crate::strategy::{Command, Phase, StrategyError};

/// Parameters of the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// Horizontal distance to the surveyed pad (by the nav estimate) within which the vehicle
    /// counts as arrived (m). Default 0.1: a hovering vehicle wanders 0.03–0.2 m about its
    /// target by its own estimate in the default simulator (wind gusts, estimate noise; seeds 1–3,
    /// 60 s holds), so a tighter radius only waits for a lucky instant, and PX4's creep reaches
    /// 0.1 m about 2–4 s after 0.3 m.
    pub accept_radius_m: f64,
    /// Horizontal speed (by the nav estimate) below which the vehicle counts as stopped (m/s).
    /// Default 0.1: the hover's own speed wander is 0.01–0.16 m/s (same runs), and the land
    /// mode's stopping point is then within a few millimetres of the vehicle.
    pub settle_speed_mps: f64,
    /// How long the vehicle must stay inside the radius and below the speed before the land
    /// starts (s). Default 1: the estimate carries GPS white noise (±0.05 m from frame to frame),
    /// and a single noisy sample inside the radius handed over 0.15–0.2 m from the pad.
    pub settle_time_s: f64,
    /// Land anyway after this long (s). Default 60.
    pub timeout_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self { accept_radius_m: 0.1, settle_speed_mps: 0.1, settle_time_s: 1.0, timeout_s: 60.0 }
    }
}

/// The GPS-only landing controller.
#[derive(Clone, Debug)]
pub struct GpsBaseline {
    config: BaselineConfig,
    pad: Geodetic,
    started_s: Option<f64>,
    /// Since when the vehicle has been inside the radius and slow (s), without a break.
    settled_since_s: Option<f64>,
    phase: Option<Phase>,
    setpoints: usize,
}

impl GpsBaseline {
    /// A baseline landing at the surveyed pad position `pad` (WGS84).
    pub fn new(config: BaselineConfig, pad: Geodetic) -> Result<Self, StrategyError> {
        for (field, v) in [
            ("accept_radius_m", config.accept_radius_m),
            ("settle_speed_mps", config.settle_speed_mps),
            ("settle_time_s", config.settle_time_s),
            ("timeout_s", config.timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be a positive number, got {v}") });
            }
        }
        Ok(Self { config, pad, started_s: None, settled_since_s: None, phase: None, setpoints: 0 })
    }
    /// The current phase.
    pub fn phase(&self) -> Option<Phase> {
        self.phase
    }
    /// Gotos sent.
    pub fn setpoints(&self) -> usize {
        self.setpoints
    }
    /// One step; returns the command to send, if any.
    pub fn update(&mut self, t_s: f64, nav: &NavState) -> Result<Option<Command>, StrategyError> {
        let local = LocalNed::new(nav.home)?;
        let pad_ned: Vector3<f64> = local.ned_from_geodetic(&self.pad)?;
        match (self.phase, self.started_s) {
            (Some(p), _) if p.is_final() => Ok(None),
            (_, None) => {
                self.started_s = Some(t_s);
                self.phase = Some(Phase::Approaching);
                self.setpoints += 1;
                let position = Geodetic { alt_m: nav.position.alt_m, ..self.pad };
                Ok(Some(Command::Goto(GotoSetpoint { position, yaw_rad: None })))
            }
            (_, Some(t0)) => {
                let dist = (nav.p_ned_m.xy() - pad_ned.xy()).norm();
                let speed = nav.v_ned_mps.xy().norm();
                let inside = dist <= self.config.accept_radius_m && speed <= self.config.settle_speed_mps;
                self.settled_since_s = if inside { Some(self.settled_since_s.unwrap_or(t_s)) } else { None };
                let arrived = self.settled_since_s.is_some_and(|t1| t_s - t1 >= self.config.settle_time_s);
                if arrived || t_s - t0 > self.config.timeout_s {
                    self.phase = Some(Phase::Landing { on_vision: false });
                    return Ok(Some(Command::Land));
                }
                Ok(None)
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use touchdown_core::euler::EulerZyx;
    use touchdown_core::messages::{FlightMode, LandedState};

    fn nav(n: f64, e: f64, speed: f64) -> NavState {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        let p = Vector3::new(n, e, -20.0);
        NavState {
            t_s: 0.0,
            position: LocalNed::new(home).unwrap().geodetic_from_ned(&p).unwrap(),
            home,
            p_ned_m: p,
            v_ned_mps: Vector3::new(speed, 0.0, 0.0),
            attitude: EulerZyx::default(),
            armed: true,
            landed_state: LandedState::InAir,
            mode: FlightMode::Loiter,
        }
    }

    #[test]
    fn goes_to_the_surveyed_pad_at_the_current_altitude_then_lands() {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        let pad = LocalNed::new(home).unwrap().geodetic_from_ned(&Vector3::new(0.5, -0.5, 0.0)).unwrap();
        let mut b = GpsBaseline::new(BaselineConfig::default(), pad).unwrap();
        let start = nav(10.0, 10.0, 0.0);
        let Some(Command::Goto(g)) = b.update(0.0, &start).unwrap() else { panic!("first command is a goto") };
        assert!((g.position.alt_m - start.position.alt_m).abs() < 1e-9, "keeps the altitude");
        assert!((g.position.lat_rad - pad.lat_rad).abs() < 1e-15 && (g.position.lon_rad - pad.lon_rad).abs() < 1e-15);
        assert_eq!(b.update(1.0, &nav(5.0, 5.0, 3.0)).unwrap(), None, "on the way");
        assert_eq!(b.update(2.0, &nav(0.55, -0.5, 0.5)).unwrap(), None, "close but still moving");
        assert_eq!(b.update(3.0, &nav(0.55, -0.5, 0.05)).unwrap(), None, "arrived, settling");
        assert_eq!(b.update(3.5, &nav(0.55, -0.5, 0.05)).unwrap(), None, "settling");
        assert_eq!(b.update(4.0, &nav(0.55, -0.5, 0.05)).unwrap(), Some(Command::Land), "settled 1 s");
        assert_eq!(b.update(5.0, &nav(0.55, -0.5, 0.05)).unwrap(), None, "final");
        assert_eq!(b.setpoints(), 1);
    }

    /// Session 2's symptom: the baseline handed over at the edge of its 0.3 m radius while PX4's
    /// reposition was still creeping in (≈ 0.2 m/s at 0.3 m) and land mode landed there. The creep
    /// of a real approach (seed 1: 0.28 m at 0.22 m/s, 0.29 m at 0.20 m/s) must not hand over, nor
    /// may a vehicle inside the radius that is still moving at 0.15 m/s.
    #[test]
    fn does_not_hand_over_while_the_reposition_still_creeps_in() {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        let mut b = GpsBaseline::new(BaselineConfig::default(), home).unwrap();
        b.update(0.0, &nav(10.0, 10.0, 0.0)).unwrap();
        assert_eq!(b.update(8.0, &nav(0.28, 0.0, 0.22)).unwrap(), None);
        assert_eq!(b.update(8.2, &nav(0.29, 0.0, 0.19)).unwrap(), None);
        assert_eq!(b.update(8.4, &nav(0.2, 0.0, 0.09)).unwrap(), None, "slow but 0.2 m off");
        assert_eq!(b.update(8.6, &nav(0.08, 0.0, 0.15)).unwrap(), None, "inside but moving");
        assert_eq!(b.update(9.0, &nav(0.08, 0.0, 0.06)).unwrap(), None, "inside, settling");
        assert_eq!(b.update(10.0, &nav(0.08, 0.0, 0.06)).unwrap(), Some(Command::Land));
    }

    /// Seen with the session-3 vehicle: the GPS white noise of the estimate put one sample inside
    /// the radius (0.098 m between samples at 0.17–0.18 m) and the baseline handed over there.
    /// The vehicle must stay inside for `settle_time_s`; leaving the radius restarts the clock.
    #[test]
    fn a_noisy_sample_inside_the_radius_does_not_hand_over() {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        let mut b = GpsBaseline::new(BaselineConfig::default(), home).unwrap();
        b.update(0.0, &nav(10.0, 10.0, 0.0)).unwrap();
        assert_eq!(b.update(7.30, &nav(0.118, 0.0, 0.09)).unwrap(), None);
        assert_eq!(b.update(7.35, &nav(0.098, 0.0, 0.09)).unwrap(), None, "one lucky sample");
        assert_eq!(b.update(7.40, &nav(0.17, 0.0, 0.08)).unwrap(), None);
        assert_eq!(b.update(8.00, &nav(0.05, 0.0, 0.05)).unwrap(), None, "inside again: clock restarts");
        assert_eq!(b.update(8.90, &nav(0.05, 0.0, 0.05)).unwrap(), None, "0.9 s");
        assert_eq!(b.update(9.00, &nav(0.05, 0.0, 0.05)).unwrap(), Some(Command::Land), "1.0 s");
    }

    #[test]
    fn refuses_non_positive_parameters() {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        for c in [
            BaselineConfig { accept_radius_m: 0.0, ..BaselineConfig::default() },
            BaselineConfig { settle_speed_mps: f64::NAN, ..BaselineConfig::default() },
            BaselineConfig { settle_time_s: 0.0, ..BaselineConfig::default() },
            BaselineConfig { timeout_s: -1.0, ..BaselineConfig::default() },
        ] {
            assert!(GpsBaseline::new(c, home).is_err());
        }
    }

    #[test]
    fn lands_after_the_timeout_even_if_never_settled() {
        let home = Geodetic::from_degrees(40.0, -3.0, 600.0);
        let mut b = GpsBaseline::new(BaselineConfig::default(), home).unwrap();
        b.update(0.0, &nav(10.0, 10.0, 0.0)).unwrap();
        assert_eq!(b.update(59.0, &nav(3.0, 3.0, 1.0)).unwrap(), None);
        assert_eq!(b.update(61.0, &nav(3.0, 3.0, 1.0)).unwrap(), Some(Command::Land));
    }
}
