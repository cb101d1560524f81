//! The GPS-only baseline: land at the surveyed helipad coordinates using only the navigation
//! estimate, as a PX4 mission with one LAND item (MAV_CMD_NAV_LAND with the pad's latitude and
//! longitude) flies it. No camera: what is left is the GPS/EKF error, which is what vision removes.
//!
//! # What PX4 does, and what the baseline sends
//! - **Move to land** (navigator `Mission::do_need_move_to_land`): when the vehicle is farther
//!   than the acceptance radius `NAV_ACC_RAD` from the land coordinates, PX4 first inserts a
//!   waypoint there at the current altitude. The baseline sends it as one DO_REPOSITION to the pad
//!   at the current altitude ([`Command::Goto`]).
//! - **Land** once that waypoint is reached (`MissionBlock::is_mission_item_reached`: horizontally
//!   within the acceptance radius, by the estimate), or at once if the vehicle starts inside it:
//!   [`Command::LandAt`] the pad ([`Autopilot::land_at`]). PX4's land phase keeps the horizontal
//!   setpoint at the LAND item's coordinates during the whole descent
//!   (`FlightTaskAuto::_prepareLandSetpoints`: `_land_position` is the triplet's target xy), so the
//!   vehicle goes on converging on the pad while it descends at the land speed.
//!
//! Until session 3 the seam had only PX4's Land *mode* ([`Autopilot::land`], lands where the vehicle
//! is), and the baseline waited at altitude until the vehicle had settled on the pad (0.1 m,
//! 0.1 m/s, 1 s; 11–24 s) to make that equivalent; with `land_at` no wait is needed.
//!
//! [`Autopilot::land`]: touchdown_core::seams::Autopilot::land
//! [`Autopilot::land_at`]: touchdown_core::seams::Autopilot::land_at

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::geodesy::{Geodetic, LocalNed};
use touchdown_core::messages::{GotoSetpoint, NavState};

use crate::strategy::{Command, Phase, StrategyError};

/// Parameters of the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// PX4's `NAV_ACC_RAD`: the horizontal distance to the surveyed pad (by the nav estimate)
    /// within which the move-to-land waypoint counts as reached and the LAND item starts (m).
    /// Default 10, PX4's default. The descent then starts while the vehicle still flies towards the
    /// pad; the horizontal setpoint stays on the pad, so the radius changes when the descent
    /// starts, not where it ends.
    pub nav_acc_rad_m: f64,
    /// Start the LAND item anyway this long after the start (s). Default 60.
    pub timeout_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self { nav_acc_rad_m: 10.0, timeout_s: 60.0 }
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
        for (field, v) in [("nav_acc_rad_m", config.nav_acc_rad_m), ("timeout_s", config.timeout_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be a positive number, got {v}") });
            }
        }
        if !(pad.lat_rad.is_finite() && pad.lon_rad.is_finite()) {
            return Err(StrategyError::Invalid {
                field: "surveyed pad",
                detail: format!("latitude {} / longitude {} rad must be finite", pad.lat_rad, pad.lon_rad),
            });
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
        if self.phase.is_some_and(|p| p.is_final()) {
            return Ok(None);
        }
        let local = LocalNed::new(nav.home)?;
        let pad_ned: Vector3<f64> = local.ned_from_geodetic(&self.pad)?;
        let dist = (nav.p_ned_m.xy() - pad_ned.xy()).norm();
        let reached = dist <= self.config.nav_acc_rad_m;
        match self.started_s {
            None => {
                self.started_s = Some(t_s);
                if reached {
                    return Ok(Some(self.land()));
                }
                self.phase = Some(Phase::Approaching);
                self.setpoints += 1;
                let position = Geodetic { alt_m: nav.position.alt_m, ..self.pad };
                Ok(Some(Command::Goto(GotoSetpoint { position, yaw_rad: None })))
            }
            Some(t0) => {
                if reached || t_s - t0 > self.config.timeout_s {
                    return Ok(Some(self.land()));
                }
                Ok(None)
            }
        }
    }

    fn land(&mut self) -> Command {
        self.phase = Some(Phase::Landing { on_vision: false });
        Command::LandAt(self.pad)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use touchdown_core::euler::EulerZyx;
    use touchdown_core::messages::{FlightMode, LandedState};

    fn home() -> Geodetic {
        Geodetic::from_degrees(40.0, -3.0, 600.0)
    }

    fn nav(n: f64, e: f64, speed: f64) -> NavState {
        let p = Vector3::new(n, e, -20.0);
        NavState {
            t_s: 0.0,
            position: LocalNed::new(home()).unwrap().geodetic_from_ned(&p).unwrap(),
            home: home(),
            p_ned_m: p,
            v_ned_mps: Vector3::new(speed, 0.0, 0.0),
            attitude: EulerZyx::default(),
            armed: true,
            landed_state: LandedState::InAir,
            mode: FlightMode::Loiter,
        }
    }

    #[test]
    fn moves_to_the_pad_at_the_current_altitude_then_lands_at_its_coordinates() {
        let pad = LocalNed::new(home()).unwrap().geodetic_from_ned(&Vector3::new(0.5, -0.5, 0.0)).unwrap();
        let mut b = GpsBaseline::new(BaselineConfig::default(), pad).unwrap();
        // 14.1 m from the pad: farther than NAV_ACC_RAD (10 m), so a move-to-land waypoint first
        let start = nav(10.5, 9.5, 0.0);
        let Some(Command::Goto(g)) = b.update(0.0, &start).unwrap() else { panic!("first command is a goto") };
        assert!((g.position.alt_m - start.position.alt_m).abs() < 1e-9, "keeps the altitude");
        assert!((g.position.lat_rad - pad.lat_rad).abs() < 1e-15 && (g.position.lon_rad - pad.lon_rad).abs() < 1e-15);
        assert_eq!(b.phase(), Some(Phase::Approaching));
        assert_eq!(b.update(1.0, &nav(8.0, 7.5, 3.0)).unwrap(), None, "10.3 m: on the way");
        // 9.9 m: reached, whatever the speed (PX4 checks the distance only); lands at the pad
        assert_eq!(b.update(2.0, &nav(7.5, 6.5, 4.0)).unwrap(), Some(Command::LandAt(pad)));
        assert_eq!(b.phase(), Some(Phase::Landing { on_vision: false }));
        assert_eq!(b.update(3.0, &nav(5.0, 5.0, 4.0)).unwrap(), None, "final");
        assert_eq!(b.setpoints(), 1);
    }

    #[test]
    fn lands_at_once_when_it_starts_inside_the_acceptance_radius() {
        let mut b = GpsBaseline::new(BaselineConfig::default(), home()).unwrap();
        assert_eq!(b.update(0.0, &nav(6.0, 6.0, 0.0)).unwrap(), Some(Command::LandAt(home())), "8.5 m");
        assert_eq!(b.setpoints(), 0, "no move-to-land waypoint");
        assert_eq!(b.update(1.0, &nav(6.0, 6.0, 0.0)).unwrap(), None);
    }

    #[test]
    fn refuses_non_positive_parameters_and_a_non_finite_pad() {
        for c in [
            BaselineConfig { nav_acc_rad_m: 0.0, ..BaselineConfig::default() },
            BaselineConfig { nav_acc_rad_m: f64::NAN, ..BaselineConfig::default() },
            BaselineConfig { timeout_s: -1.0, ..BaselineConfig::default() },
        ] {
            assert!(GpsBaseline::new(c, home()).is_err());
        }
        let pad = Geodetic { lat_rad: f64::NAN, ..home() };
        assert!(GpsBaseline::new(BaselineConfig::default(), pad).is_err());
    }

    #[test]
    fn lands_after_the_timeout_even_if_never_reached() {
        let mut b = GpsBaseline::new(BaselineConfig::default(), home()).unwrap();
        b.update(0.0, &nav(10.0, 10.0, 0.0)).unwrap();
        assert_eq!(b.update(59.0, &nav(8.0, 8.0, 1.0)).unwrap(), None);
        assert_eq!(b.update(61.0, &nav(8.0, 8.0, 1.0)).unwrap(), Some(Command::LandAt(home())));
    }
}
