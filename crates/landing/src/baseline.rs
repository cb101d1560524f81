//! The GPS-only baseline: land at the surveyed helipad coordinates using only the navigation
//! estimate. Go to the pad at the current altitude (one DO_REPOSITION), wait until the vehicle is
//! within `accept_radius_m` and nearly stopped (or `timeout_s` passed), then the autopilot's land
//! mode. No camera: what is left is the GPS/EKF error, which is what vision removes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{GotoSetpoint, NavState};

use crate::strategy::{Command, Phase, StrategyError};

/// Parameters of the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// Horizontal distance to the surveyed pad (by the nav estimate) at which the land starts (m).
    /// Default 0.3.
    pub accept_radius_m: f64,
    /// Horizontal speed below which the vehicle counts as stopped (m/s). Default 0.2.
    pub settle_speed_mps: f64,
    /// Land anyway after this long (s). Default 60.
    pub timeout_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self { accept_radius_m: 0.3, settle_speed_mps: 0.2, timeout_s: 60.0 }
    }
}

/// The GPS-only landing controller.
#[derive(Clone, Debug)]
pub struct GpsBaseline {
    config: BaselineConfig,
    pad: Geodetic,
    started_s: Option<f64>,
    phase: Option<Phase>,
    setpoints: usize,
}

impl GpsBaseline {
    /// A baseline landing at the surveyed pad position `pad` (WGS84).
    pub fn new(config: BaselineConfig, pad: Geodetic) -> Result<Self, StrategyError> {
        for (field, v) in [
            ("accept_radius_m", config.accept_radius_m),
            ("settle_speed_mps", config.settle_speed_mps),
            ("timeout_s", config.timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be a positive number, got {v}") });
            }
        }
        Ok(Self { config, pad, started_s: None, phase: None, setpoints: 0 })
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
                let arrived = dist <= self.config.accept_radius_m && speed <= self.config.settle_speed_mps;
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
        assert_eq!(b.update(2.0, &nav(0.6, -0.5, 0.5)).unwrap(), None, "close but still moving");
        assert_eq!(b.update(3.0, &nav(0.6, -0.5, 0.05)).unwrap(), Some(Command::Land));
        assert_eq!(b.update(4.0, &nav(0.6, -0.5, 0.05)).unwrap(), None, "final");
        assert_eq!(b.setpoints(), 1);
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
