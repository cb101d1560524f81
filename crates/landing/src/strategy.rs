//! The landing strategy of Algorithm 1 as a pure state machine.
//!
//! The caller feeds [`Strategy::update`] at camera rate with the time (on the vehicle clock: the
//! clock is injected, never read), the latest navigation state and the helipad measurement of the
//! frame, if the marker was seen. The strategy answers with at most one [`Command`] for the
//! autopilot. Decisions (a goto or the switch to land mode) are taken at 1 Hz, once the filter holds
//! at least `L` measurements:
//!
//! 1. filter the buffer (Sec. 3.1.3) → helipad position (local NED) and azimuth ψ_t^n;
//! 2. yaw setpoint ψ_set = ψ_UAV + ψ_t^b = ψ_t^n (Eq. 16);
//! 3. altitude setpoint by Eq. 20 (exponential, β1 = 0.1, β0 = 0.5) or Eq. 17 (linear, α = 0.7 m/s
//!    per 1 s tick), clamped so that it never lies below the pad plus a clearance;
//! 4. goto (lat, lon, h, ψ)_set; when the relative altitude h_UAV ≤ h0, switch to the autopilot's
//!    land mode instead (and stop: the autopilot lands on its own).
//!
//! # Where the paper is silent (our choices)
//! - **Before the first detection**: hold at the start point (a [`Command::Hold`] on the first
//!   update) for `search_timeout_s`, then give up with [`Phase::Aborted`]`(`[`AbortReason::MarkerNeverSeen`]`)`
//!   and a final hold: with nothing seen, no landing is attempted on a guess.
//! - **Detections stop** (none for `lost_after_s` while approaching): hold; then every
//!   `reacquire_interval_s` climb by `reacquire_step_m` above the last filtered helipad estimate,
//!   up to `reacquire_ceiling_m` (a higher view widens the ground footprint, 1.6 m per metre of
//!   height for the 78.6° vertical field of view of the default camera). A new detection returns to the
//!   approach. After `lost_timeout_s` without one: [`LostAction::LandAtLastEstimate`] (default) flies
//!   to the last filtered estimate at the current altitude and lands there in land mode — the pad is
//!   static and was seen, so the last filtered estimate is the best information there is — or
//!   [`LostAction::Hold`] holds and aborts, leaving the decision to the pilot.
//! - **Below h0 but off the pad**: the land mode descends vertically, so the switch also requires
//!   the vehicle within `land_radius_m` of the filtered pad horizontally (PX4's precision landing
//!   does the same with PLD_HACC_RAD); otherwise the goto keeps the altitude. After
//!   `align_timeout_s` below h0 it lands anyway, so the inter-waypoint spin cannot keep it in the air.
//! - **A setpoint below the ground**: clamped to `min_clearance_m` above the estimated pad.
//!
//! # The default h0 = 2 m
//! With Eq. 20's β1 = 0.1, β0 = 0.5, the step per 1 s tick at height h is
//! `0.1 h e^{−1/(h − h0/2)}`. For h0 = 2 m it is 0.074 m at h0 (a tenth of MPC_LAND_SPEED: the
//! exponential phase has nearly stalled, so staying in it longer buys nothing) and 0.29 m at 2 h0;
//! an ideally tracked descent from 20 m takes 30 ticks (h0 = 1 m: 51 ticks, step 0.014 m at h0;
//! h0 = 4 m: 19 ticks but a 0.24 m step left to the land mode). At 2 m the 1 m marker spans
//! 154 px of the 640×480, 95° camera (fx = 293 px), well inside the 480 px height, and the
//! ground footprint is ±1.55 m vertically, so the pad stays in view for the last estimates; the
//! land mode covers the last 2 m at MPC_LAND_SPEED (0.7 m/s) in about 3 s.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use touchdown_core::euler::wrap_pi;
use touchdown_core::geodesy::{GeodesyError, Geodetic, LocalNed};
use touchdown_core::messages::{GotoSetpoint, NavState};

use crate::filter::{FilterError, FilterKind, PadMeasurement, WindowFilter};

/// Which altitude setpoint law.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Descent {
    /// Eq. 20 (default).
    #[default]
    Exp,
    /// Eq. 17.
    Linear,
}

impl Descent {
    /// The CLI / JSON name (`exp`, `linear`).
    pub fn name(&self) -> &'static str {
        match self {
            Descent::Exp => "exp",
            Descent::Linear => "linear",
        }
    }
}

impl std::str::FromStr for Descent {
    type Err = StrategyError;
    fn from_str(s: &str) -> Result<Self, StrategyError> {
        match s {
            "exp" => Ok(Descent::Exp),
            "linear" => Ok(Descent::Linear),
            other => {
                Err(StrategyError::Invalid { field: "descent", detail: format!("`{other}` (expected exp or linear)") })
            }
        }
    }
}

/// What to do when the marker stays lost for `lost_timeout_s`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LostAction {
    /// Fly to the last filtered helipad estimate and land there (default).
    #[default]
    LandAtLastEstimate,
    /// Hold position and abort.
    Hold,
}

/// Strategy parameters. Defaults are the paper's where it gives them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrategyConfig {
    /// Altitude law. Default exponential (Eq. 20).
    pub descent: Descent,
    /// Filter statistic. Default median.
    pub filter: FilterKind,
    /// Filter window L (measurements). Default 10.
    pub window: usize,
    /// Decision period Δt (s). Default 1 (the paper's 1 Hz).
    pub tick_period_s: f64,
    /// β1 of Eq. 20. Default 0.1.
    pub beta1: f64,
    /// β0 of Eq. 20. Default 0.5.
    pub beta0: f64,
    /// α of Eq. 17 (m/s). Default 0.7.
    pub linear_speed_mps: f64,
    /// Switch height h0 to the autopilot's land mode (m, relative altitude). Default 2 (see the
    /// module docs for the numbers behind it).
    pub h0_m: f64,
    /// Align the heading with the helipad (ψ_set of Algorithm 1). Default true.
    pub align_yaw: bool,
    /// Horizontal distance to the filtered pad within which the land mode may start (m). Default 0.5.
    pub land_radius_m: f64,
    /// Longest wait below h0 for `land_radius_m` before landing anyway (s). Default 10.
    pub align_timeout_s: f64,
    /// Never command an altitude lower than this above the estimated pad (m). Default 0.5.
    pub min_clearance_m: f64,
    /// Give up when no marker is seen this long after the start (s). Default 30.
    pub search_timeout_s: f64,
    /// No detection for this long while approaching means the marker is lost (s). Default 2.
    pub lost_after_s: f64,
    /// Climb step while re-acquiring (m). Default 2.
    pub reacquire_step_m: f64,
    /// Interval between climb steps (s). Default 4.
    pub reacquire_interval_s: f64,
    /// Highest relative altitude the re-acquisition climbs to (m). Default 30.
    pub reacquire_ceiling_m: f64,
    /// Time lost after which `on_lost` is done (s). Default 30.
    pub lost_timeout_s: f64,
    /// What to do after `lost_timeout_s`. Default land at the last estimate.
    pub on_lost: LostAction,
    /// Radius within which the fallback landing starts over the last estimate (m). Default 1.
    pub fallback_radius_m: f64,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        Self {
            descent: Descent::Exp,
            filter: FilterKind::Median,
            window: crate::filter::DEFAULT_WINDOW,
            tick_period_s: 1.0,
            beta1: 0.1,
            beta0: 0.5,
            linear_speed_mps: 0.7,
            h0_m: 2.0,
            align_yaw: true,
            land_radius_m: 0.5,
            align_timeout_s: 10.0,
            min_clearance_m: 0.5,
            search_timeout_s: 30.0,
            lost_after_s: 2.0,
            reacquire_step_m: 2.0,
            reacquire_interval_s: 4.0,
            reacquire_ceiling_m: 30.0,
            lost_timeout_s: 30.0,
            on_lost: LostAction::LandAtLastEstimate,
            fallback_radius_m: 1.0,
        }
    }
}

/// Invalid configuration or input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrategyError {
    /// A configuration field is out of range; the message names it.
    #[error("strategy configuration: `{field}` {detail}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// The filter refused its configuration.
    #[error(transparent)]
    Filter(#[from] FilterError),
    /// Geodesy failed (non-finite navigation state).
    #[error(transparent)]
    Geodesy(#[from] GeodesyError),
}

impl StrategyConfig {
    /// Checks every field; errors name it.
    pub fn validate(&self) -> Result<(), StrategyError> {
        let positive: [(&'static str, f64); 11] = [
            ("tick_period_s", self.tick_period_s),
            ("linear_speed_mps", self.linear_speed_mps),
            ("h0_m", self.h0_m),
            ("land_radius_m", self.land_radius_m),
            ("search_timeout_s", self.search_timeout_s),
            ("lost_after_s", self.lost_after_s),
            ("reacquire_interval_s", self.reacquire_interval_s),
            ("reacquire_ceiling_m", self.reacquire_ceiling_m),
            ("lost_timeout_s", self.lost_timeout_s),
            ("fallback_radius_m", self.fallback_radius_m),
            ("align_timeout_s", self.align_timeout_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be a positive number, got {v}") });
            }
        }
        let unit: [(&'static str, f64); 2] = [("beta1", self.beta1), ("beta0", self.beta0)];
        for (field, v) in unit {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be in (0, 1), got {v}") });
            }
        }
        for (field, v) in [("min_clearance_m", self.min_clearance_m), ("reacquire_step_m", self.reacquire_step_m)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(StrategyError::Invalid { field, detail: format!("must be ≥ 0, got {v}") });
            }
        }
        if self.window == 0 {
            return Err(StrategyError::Invalid { field: "window", detail: "must be at least 1".into() });
        }
        Ok(())
    }

    /// The altitude setpoint (relative, m) for relative altitude `h_uav_m` and height above the
    /// pad `h_above_pad_m`, before the ground clamp: Eq. 20 or Eq. 17.
    ///
    /// Eq. 20's exponent `−1/(h_t^b − β0 h0)` is guarded: for `h_t^b ≤ β0 h0` the step is zero
    /// (the exponential tends to 0 as the denominator tends to 0⁺, and beyond it the formula would
    /// climb or blow up).
    pub fn altitude_setpoint_m(&self, h_uav_m: f64, h_above_pad_m: f64) -> f64 {
        match self.descent {
            Descent::Exp => {
                let x = h_above_pad_m - self.beta0 * self.h0_m;
                if x <= 0.0 { h_uav_m } else { h_uav_m * (1.0 - self.beta1 * (-1.0 / x).exp()) }
            }
            Descent::Linear => h_uav_m - self.linear_speed_mps * self.tick_period_s,
        }
    }
}

/// A command for the autopilot.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Command {
    /// Fly to a target and hold there (DO_REPOSITION; altitude AMSL).
    Goto(GotoSetpoint),
    /// Hold the current position.
    Hold,
    /// Switch to the autopilot's land mode at the current position.
    Land,
    /// Land at these coordinates (latitude, longitude; the altitude is ignored), the horizontal
    /// setpoint staying there during the descent: PX4's mission LAND item
    /// ([`Autopilot::land_at`](touchdown_core::seams::Autopilot::land_at)). Used by the GPS-only
    /// baseline; Algorithm 1 hands over with [`Command::Land`], as the paper does.
    LandAt(Geodetic),
}

/// Why the strategy gave up.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AbortReason {
    /// No detection within `search_timeout_s` of the start.
    MarkerNeverSeen,
    /// Lost for `lost_timeout_s` with `on_lost = hold`.
    MarkerLost,
}

/// Where the strategy is.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "phase")]
pub enum Phase {
    /// Holding at the start, waiting for the first detection (since `t_s`).
    Searching {
        /// Start of the search (s).
        since_s: f64,
    },
    /// Descending towards the pad with 1 Hz gotos.
    Approaching,
    /// No detection since `since_s`: holding, then climbing to re-acquire.
    Lost {
        /// Time of the last detection (s).
        since_s: f64,
    },
    /// Lost too long: flying to the last estimate to land there.
    Fallback {
        /// When the fallback started (s).
        since_s: f64,
    },
    /// Land mode commanded: the autopilot lands on its own.
    Landing {
        /// Whether the land was commanded by the vision approach (true) or by a fallback.
        on_vision: bool,
    },
    /// Gave up.
    Aborted {
        /// Why.
        reason: AbortReason,
    },
}

impl Phase {
    /// True once the strategy will not issue any more commands.
    pub fn is_final(&self) -> bool {
        matches!(self, Phase::Landing { .. } | Phase::Aborted { .. })
    }
}

/// One update's inputs.
#[derive(Copy, Clone, Debug)]
pub struct StrategyInput<'a> {
    /// Current time (s, vehicle clock).
    pub t_s: f64,
    /// Latest navigation state.
    pub nav: &'a NavState,
    /// The helipad measurement from this frame (position in the local NED frame about home, after
    /// correction, and azimuth ψ_t^n), if the marker was seen.
    pub measurement: Option<PadMeasurement>,
}

/// Algorithm 1.
#[derive(Clone, Debug)]
pub struct Strategy {
    config: StrategyConfig,
    filter: WindowFilter,
    phase: Option<Phase>,
    last_decision_s: f64,
    last_detection_s: f64,
    last_climb_s: f64,
    below_h0_since_s: Option<f64>,
    estimate: Option<PadMeasurement>,
    setpoints: usize,
    detections: usize,
    history: Vec<Decision>,
}

/// A record of one command, for logs and plots.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Decision {
    /// When (s).
    pub t_s: f64,
    /// The command.
    pub command: Command,
    /// The commanded relative altitude (m), for gotos.
    pub h_set_m: Option<f64>,
    /// The target in the local NED frame (m), for gotos.
    pub target_ned_m: Option<Vector3<f64>>,
}

impl Strategy {
    /// A strategy with a validated configuration.
    pub fn new(config: StrategyConfig) -> Result<Self, StrategyError> {
        config.validate()?;
        let filter = WindowFilter::new(config.filter, config.window)?;
        Ok(Self {
            config,
            filter,
            phase: None,
            last_decision_s: f64::NEG_INFINITY,
            last_detection_s: f64::NEG_INFINITY,
            last_climb_s: f64::NEG_INFINITY,
            below_h0_since_s: None,
            estimate: None,
            setpoints: 0,
            detections: 0,
            history: Vec::new(),
        })
    }
    /// The configuration.
    pub fn config(&self) -> &StrategyConfig {
        &self.config
    }
    /// The current phase (`None` before the first update).
    pub fn phase(&self) -> Option<Phase> {
        self.phase
    }
    /// The last filtered helipad estimate.
    pub fn estimate(&self) -> Option<PadMeasurement> {
        self.estimate
    }
    /// Gotos sent so far.
    pub fn setpoints(&self) -> usize {
        self.setpoints
    }
    /// Measurements received so far.
    pub fn detections(&self) -> usize {
        self.detections
    }
    /// Every command issued, in order.
    pub fn history(&self) -> &[Decision] {
        &self.history
    }

    fn emit(
        &mut self,
        t_s: f64,
        command: Command,
        h_set_m: Option<f64>,
        target: Option<Vector3<f64>>,
    ) -> Option<Command> {
        if matches!(command, Command::Goto(_)) {
            self.setpoints += 1;
        }
        self.history.push(Decision { t_s, command, h_set_m, target_ned_m: target });
        Some(command)
    }

    fn goto(
        &mut self,
        nav: &NavState,
        t_s: f64,
        target_ned_m: Vector3<f64>,
        h_rel_m: f64,
        yaw_rad: Option<f64>,
    ) -> Result<Option<Command>, StrategyError> {
        let local = LocalNed::new(nav.home)?;
        let mut pos = local.geodetic_from_ned(&Vector3::new(target_ned_m.x, target_ned_m.y, 0.0))?;
        pos.alt_m = nav.home.alt_m + h_rel_m;
        let cmd = Command::Goto(GotoSetpoint { position: pos, yaw_rad });
        Ok(self.emit(t_s, cmd, Some(h_rel_m), Some(target_ned_m)))
    }

    /// One step (call at camera rate). Returns the command to send, if any.
    pub fn update(&mut self, input: StrategyInput<'_>) -> Result<Option<Command>, StrategyError> {
        let t = input.t_s;
        let nav = input.nav;
        let phase = match self.phase {
            None => {
                self.phase = Some(Phase::Searching { since_s: t });
                return Ok(self.emit(t, Command::Hold, None, None));
            }
            Some(p) if p.is_final() => return Ok(None),
            Some(p) => p,
        };
        if input.measurement.is_some_and(|m| self.filter.push(m).is_ok()) {
            self.detections += 1;
            self.last_detection_s = t;
            if matches!(phase, Phase::Searching { .. } | Phase::Lost { .. }) {
                self.phase = Some(Phase::Approaching);
            }
        }
        // h_UAV from the local NED frame, the frame the pad is filtered in (it differs from the
        // geodetic relative altitude by Earth curvature, d²/2R ≈ 1.6e-5 m at 14 m from home)
        let h_uav = -nav.p_ned_m.z;
        match self.phase.unwrap_or(phase) {
            Phase::Searching { since_s } => {
                if t - since_s > self.config.search_timeout_s {
                    self.phase = Some(Phase::Aborted { reason: AbortReason::MarkerNeverSeen });
                    return Ok(self.emit(t, Command::Hold, None, None));
                }
                Ok(None)
            }
            Phase::Approaching => {
                if t - self.last_detection_s > self.config.lost_after_s {
                    self.phase = Some(Phase::Lost { since_s: self.last_detection_s });
                    self.last_climb_s = t;
                    return Ok(self.emit(t, Command::Hold, None, None));
                }
                if t - self.last_decision_s < self.config.tick_period_s || !self.filter.ready() {
                    return Ok(None);
                }
                let Some(f) = self.filter.tick() else { return Ok(None) };
                self.last_decision_s = t;
                self.estimate = Some(f);
                let pad_alt_rel = -f.p_ned_m.z;
                let h_above_pad = h_uav - pad_alt_rel;
                let horiz_err = (nav.p_ned_m.xy() - f.p_ned_m.xy()).norm();
                let yaw = self.config.align_yaw.then_some(wrap_pi(f.azimuth_rad));
                if h_uav <= self.config.h0_m {
                    let since = *self.below_h0_since_s.get_or_insert(t);
                    if horiz_err <= self.config.land_radius_m || t - since >= self.config.align_timeout_s {
                        self.phase = Some(Phase::Landing { on_vision: true });
                        return Ok(self.emit(t, Command::Land, None, None));
                    }
                    // align first: keep the altitude
                    return self.goto(nav, t, f.p_ned_m, h_uav, yaw);
                }
                let h_set =
                    self.config.altitude_setpoint_m(h_uav, h_above_pad).max(pad_alt_rel + self.config.min_clearance_m);
                self.goto(nav, t, f.p_ned_m, h_set, yaw)
            }
            Phase::Lost { since_s } => {
                let Some(last) = self.estimate else {
                    self.phase = Some(Phase::Aborted { reason: AbortReason::MarkerLost });
                    return Ok(self.emit(t, Command::Hold, None, None));
                };
                if t - since_s > self.config.lost_timeout_s {
                    return match self.config.on_lost {
                        LostAction::Hold => {
                            self.phase = Some(Phase::Aborted { reason: AbortReason::MarkerLost });
                            Ok(self.emit(t, Command::Hold, None, None))
                        }
                        LostAction::LandAtLastEstimate => {
                            self.phase = Some(Phase::Fallback { since_s: t });
                            self.last_decision_s = t;
                            self.goto(nav, t, last.p_ned_m, h_uav, None)
                        }
                    };
                }
                if t - self.last_climb_s >= self.config.reacquire_interval_s {
                    self.last_climb_s = t;
                    let h = (h_uav + self.config.reacquire_step_m).min(self.config.reacquire_ceiling_m).max(h_uav);
                    return self.goto(nav, t, last.p_ned_m, h, None);
                }
                Ok(None)
            }
            Phase::Fallback { since_s } => {
                let Some(last) = self.estimate else {
                    self.phase = Some(Phase::Aborted { reason: AbortReason::MarkerLost });
                    return Ok(self.emit(t, Command::Hold, None, None));
                };
                if t - self.last_decision_s < self.config.tick_period_s {
                    return Ok(None);
                }
                self.last_decision_s = t;
                let err = (nav.p_ned_m.xy() - last.p_ned_m.xy()).norm();
                // 30 s: enough to cross the 10 m of the start offset at the default speeds many times over
                if err <= self.config.fallback_radius_m || t - since_s > 30.0 {
                    self.phase = Some(Phase::Landing { on_vision: false });
                    return Ok(self.emit(t, Command::Land, None, None));
                }
                Ok(None)
            }
            Phase::Landing { .. } | Phase::Aborted { .. } => Ok(None),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests;
