//! `touchdown sim fly`: flies a scripted plan with the simulated PX4-like vehicle and logs it.
//!
//! A plan is a TOML file with a list of steps, each a table with exactly one action:
//! ```toml
//! steps = [
//!   { takeoff_m = 20.0 },                            # arm, take off to 20 m above home
//!   { goto = [10.0, 10.0, -20.0], yaw_deg = 45.0 },  # DO_REPOSITION to NED metres about the pad
//!   { hold_s = 5.0 },                                # hold here for 5 s
//!   { retarget = [0.0, 0.0, -20.0], bias_deg = -4.0, radial_m = 0.5, period_s = 1.0, duration_s = 60.0 },
//!   { land = true },                                 # land mode until disarmed
//! ]
//! ```
//! `retarget` re-issues a goto every `period_s` towards the point as a biased vision system sees
//! it from the vehicle: the vector to it rotated by `bias_deg` about the vehicle and lengthened by
//! `radial_m` (the paper's β_θ, β_r), added to the autopilot's estimate — the recipe of the
//! inter-waypoint spin effect. `goto` and `takeoff_m` take an optional `timeout_s`.
//!
//! Outputs in `--out`: `flight.csv` (DESIGN's columns, then `est_yaw, armed, mode, thrust,
//! traj_n, traj_e, traj_d, wind_n, wind_e, wind_d`), `summary.json`, `trajectory.svg`,
//! `timeseries.svg`. They are written even when a step fails, before the error is reported.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Vector3;
use serde::Serialize;
use touchdown_core::messages::FlightMode;
use touchdown_core::seams::Autopilot;
use touchdown_sim::vehicle::{SimVehicle, VehicleConfig, biased_sighting_ne};

use crate::flightlog::{FlightLog, FlightSample, Value};
use crate::plot::{Figure, time_series, trajectory_ne};

const AFTER_HELP: &str = "\
Example:
  touchdown sim fly --plan examples/plans/example.toml --out out/fly --seed 7
  plan.toml:  steps = [ {takeoff_m = 20.0}, {goto = [10.0, 10.0, -20.0], yaw_deg = 45.0}, {hold_s = 5.0}, {land = true} ]
Goto coordinates are NED metres about the helipad (D negative = above the ground).
--config takes a vehicle TOML ([airframe], [px4] with PX4 names such as MPC_XY_CRUISE, [wind], [nav], [home]).";

/// Arguments of `touchdown sim fly`.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Plan file (TOML, `steps = [...]`).
    #[arg(long)]
    pub plan: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of every random stream (wind, GPS, barometer, attitude, heading).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Vehicle configuration (TOML; defaults: Iris-like quadrotor, PX4 defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Rate of the rows in flight.csv (Hz).
    #[arg(long, default_value_t = 20.0)]
    pub log_hz: f64,
}

/// One step of a plan.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Arm and take off to a height above home (m).
    Takeoff {
        /// Height above home (m).
        alt_m: f64,
        /// Give up waiting after this long (s).
        timeout_s: f64,
    },
    /// Reposition to NED metres about the helipad, optional heading.
    Goto {
        /// Target NED (m).
        ned_m: [f64; 3],
        /// Heading (degrees from North).
        yaw_deg: Option<f64>,
        /// Give up waiting after this long (s).
        timeout_s: f64,
    },
    /// Hold for a duration (s).
    Hold {
        /// Duration (s).
        duration_s: f64,
    },
    /// Biased re-targeting towards a point (see the module docs).
    Retarget {
        /// The point (NED m).
        ned_m: [f64; 3],
        /// Rotation of the seen vector about the vehicle (degrees).
        bias_deg: f64,
        /// Lengthening of the seen vector (m).
        radial_m: f64,
        /// Period of the gotos (s).
        period_s: f64,
        /// Duration (s).
        duration_s: f64,
    },
    /// Land mode until disarmed.
    Land,
}

impl Step {
    fn kind(&self) -> &'static str {
        match self {
            Step::Takeoff { .. } => "takeoff",
            Step::Goto { .. } => "goto",
            Step::Hold { .. } => "hold",
            Step::Retarget { .. } => "retarget",
            Step::Land => "land",
        }
    }
}

const ACTIONS: [&str; 5] = ["takeoff_m", "goto", "hold_s", "retarget", "land"];

fn num(table: &toml::Table, i: usize, key: &str) -> Result<Option<f64>> {
    let Some(v) = table.get(key) else { return Ok(None) };
    let x = match v {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(n) => *n as f64,
        other => bail!("step {i}: `{key}` must be a number, got {}", other.type_str()),
    };
    if !x.is_finite() {
        bail!("step {i}: `{key}` = {x} is not a finite number");
    }
    Ok(Some(x))
}

fn in_range(i: usize, key: &str, x: f64, lo: f64, hi: f64) -> Result<f64> {
    if !(lo..=hi).contains(&x) {
        bail!("step {i}: `{key}` = {x} is out of range [{lo}, {hi}]");
    }
    Ok(x)
}

fn ned(table: &toml::Table, i: usize, key: &str) -> Result<[f64; 3]> {
    let arr = match table.get(key) {
        Some(toml::Value::Array(a)) if a.len() == 3 => a,
        _ => bail!("step {i}: `{key}` must be an array of three numbers [N, E, D] in metres"),
    };
    let mut out = [0.0; 3];
    for (k, v) in arr.iter().enumerate() {
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(n) => *n as f64,
            _ => bail!("step {i}: `{key}[{k}]` must be a number"),
        };
        if !x.is_finite() {
            bail!("step {i}: `{key}[{k}]` = {x} is not a finite number");
        }
        out[k] = x;
    }
    for (k, &x) in out.iter().take(2).enumerate() {
        in_range(i, &format!("{key}[{k}]"), x, -10_000.0, 10_000.0)?;
    }
    if out[2] > -1.0 {
        bail!(
            "step {i}: `{key}` D = {} m is {} the ground (D = 0 is the ground, negative is up; at least 1 m up is required)",
            out[2],
            if out[2] >= 0.0 { "at or below" } else { "less than 1 m above" }
        );
    }
    in_range(i, &format!("{key}[2]"), out[2], -500.0, -1.0)?;
    Ok(out)
}

/// Parses and validates a plan; errors name the step (0-based index) and the key.
pub fn parse_plan(text: &str) -> Result<Vec<Step>> {
    let doc: toml::Table = toml::from_str(text).context("plan is not valid TOML")?;
    for key in doc.keys() {
        if key != "steps" {
            bail!("plan: unknown top-level key `{key}` (expected `steps`)");
        }
    }
    let steps = match doc.get("steps") {
        Some(toml::Value::Array(a)) => a,
        Some(_) => bail!("plan: `steps` must be an array of tables"),
        None => bail!("plan: missing `steps = [...]`"),
    };
    if steps.is_empty() {
        bail!("plan: `steps` is empty");
    }
    let mut out = Vec::with_capacity(steps.len());
    for (i, v) in steps.iter().enumerate() {
        let toml::Value::Table(t) = v else { bail!("step {i}: must be a table like {{ takeoff_m = 20.0 }}") };
        let actions: Vec<&str> = ACTIONS.iter().copied().filter(|a| t.contains_key(*a)).collect();
        let action = match actions.as_slice() {
            [a] => *a,
            [] => bail!("step {i}: no action (expected one of {})", ACTIONS.join(", ")),
            many => bail!("step {i}: several actions ({}); one per step", many.join(", ")),
        };
        let allowed: &[&str] = match action {
            "takeoff_m" => &["takeoff_m", "timeout_s"],
            "goto" => &["goto", "yaw_deg", "timeout_s"],
            "hold_s" => &["hold_s"],
            "retarget" => &["retarget", "bias_deg", "radial_m", "period_s", "duration_s"],
            _ => &["land"],
        };
        for key in t.keys() {
            if !allowed.contains(&key.as_str()) {
                bail!("step {i} ({action}): unknown key `{key}` (allowed: {})", allowed.join(", "));
            }
        }
        let timeout = |default: f64| -> Result<f64> {
            Ok(match num(t, i, "timeout_s")? {
                Some(x) => in_range(i, "timeout_s", x, 1.0, 36_000.0)?,
                None => default,
            })
        };
        let step = match action {
            "takeoff_m" => {
                let alt = in_range(i, "takeoff_m", num(t, i, "takeoff_m")?.unwrap_or(f64::NAN), 1.0, 500.0)?;
                Step::Takeoff { alt_m: alt, timeout_s: timeout(alt / 1.5 + 60.0)? }
            }
            "goto" => {
                let p = ned(t, i, "goto")?;
                let yaw_deg = match num(t, i, "yaw_deg")? {
                    Some(y) => Some(in_range(i, "yaw_deg", y, -360.0, 360.0)?),
                    None => None,
                };
                Step::Goto { ned_m: p, yaw_deg, timeout_s: timeout(120.0)? }
            }
            "hold_s" => Step::Hold {
                duration_s: in_range(i, "hold_s", num(t, i, "hold_s")?.unwrap_or(f64::NAN), 0.0, 36_000.0)?,
            },
            "retarget" => Step::Retarget {
                ned_m: ned(t, i, "retarget")?,
                bias_deg: in_range(i, "bias_deg", num(t, i, "bias_deg")?.unwrap_or(0.0), -180.0, 180.0)?,
                radial_m: in_range(i, "radial_m", num(t, i, "radial_m")?.unwrap_or(0.0), -100.0, 100.0)?,
                period_s: in_range(i, "period_s", num(t, i, "period_s")?.unwrap_or(1.0), 0.05, 60.0)?,
                duration_s: in_range(i, "duration_s", num(t, i, "duration_s")?.unwrap_or(60.0), 0.0, 36_000.0)?,
            },
            _ => match t.get("land") {
                Some(toml::Value::Boolean(true)) => Step::Land,
                _ => bail!("step {i}: `land` must be `true`"),
            },
        };
        out.push(step);
    }
    Ok(out)
}

/// Loads a vehicle configuration file (unknown keys and out-of-range values are errors).
pub fn load_vehicle_config(path: &Path) -> Result<VehicleConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let cfg: VehicleConfig =
        toml::from_str(&text).with_context(|| format!("{}: invalid vehicle config", path.display()))?;
    cfg.validate().with_context(|| format!("{}", path.display()))?;
    Ok(cfg)
}

/// What happened in one step.
#[derive(Clone, Debug, Serialize)]
pub struct StepReport {
    /// Index in the plan.
    pub index: usize,
    /// Action.
    pub kind: &'static str,
    /// Start (s).
    pub t_start_s: f64,
    /// End (s).
    pub t_end_s: f64,
    /// `done`, `timeout`, or the refusal.
    pub outcome: String,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Seed.
    pub seed: u64,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Steps.
    pub steps: Vec<StepReport>,
    /// Landed (land detector) at the end.
    pub landed: bool,
    /// Armed at the end.
    pub armed: bool,
    /// First touchdown after flying (true contact), s.
    pub touchdown_time_s: Option<f64>,
    /// True horizontal position at the end (N, E, m).
    pub final_ne_m: [f64; 2],
    /// True path length (m), 3D, from the log rows.
    pub distance_m: f64,
    /// Largest true horizontal speed (m/s).
    pub max_horizontal_speed_mps: f64,
    /// Largest climb rate (m/s).
    pub max_climb_mps: f64,
    /// Largest descent rate (m/s).
    pub max_descent_mps: f64,
    /// Rows in flight.csv.
    pub samples: usize,
    /// Row rate (Hz).
    pub log_hz: f64,
    /// Error that ended the flight early, if any.
    pub error: Option<String>,
}

struct Flight {
    v: SimVehicle,
    log: FlightLog,
    rows: Vec<FlightSample>,
    log_dt_s: f64,
    next_log_s: f64,
    progress: indicatif::ProgressBar,
    step_label: String,
}

const EXTRA_COLUMNS: [&str; 10] =
    ["est_yaw", "armed", "mode", "thrust", "traj_n", "traj_e", "traj_d", "wind_n", "wind_e", "wind_d"];

fn mode_name(m: FlightMode) -> &'static str {
    match m {
        FlightMode::Idle => "idle",
        FlightMode::Takeoff => "takeoff",
        FlightMode::Loiter => "loiter",
        FlightMode::Land => "land",
        FlightMode::Other => "other",
    }
}

impl Flight {
    fn record(&mut self) -> Result<()> {
        let s = FlightSample::from_sim(&self.v);
        let fs = self.v.flight_stack();
        let traj = fs.position_setpoint().map(|p| p.p_ned_m).unwrap_or([None; 3]);
        let w = self.v.wind_ned_mps();
        let values = [
            Value::Num(self.v.estimated_yaw_rad()),
            Value::Int(i64::from(fs.armed())),
            Value::Text(mode_name(fs.flight_mode())),
            Value::Num(fs.thrust_frac()),
            Value::Num(traj[0].unwrap_or(f64::NAN)),
            Value::Num(traj[1].unwrap_or(f64::NAN)),
            Value::Num(traj[2].unwrap_or(f64::NAN)),
            Value::Num(w.x),
            Value::Num(w.y),
            Value::Num(w.z),
        ];
        self.log.push(&s, &values)?;
        self.rows.push(s);
        Ok(())
    }

    /// Advances to `t_s`, logging at the log rate.
    fn advance_to(&mut self, t_s: f64) -> Result<()> {
        while self.next_log_s <= t_s + 1e-9 {
            self.v.run_until(self.next_log_s);
            self.record()?;
            self.next_log_s = self.rows.len() as f64 * self.log_dt_s;
            if self.rows.len().is_multiple_of(20) {
                self.progress.set_message(format!("t = {:7.1} s  {}", self.v.time_s(), self.step_label));
            }
        }
        self.v.run_until(t_s);
        Ok(())
    }

    /// Runs until `done` holds (checked at the log rate) or `timeout_s` elapses; true if done.
    fn run_while(&mut self, timeout_s: f64, mut done: impl FnMut(&mut SimVehicle) -> bool) -> Result<bool> {
        let t_end = self.v.time_s() + timeout_s;
        loop {
            if done(&mut self.v) {
                return Ok(true);
            }
            if self.v.time_s() >= t_end - 1e-9 {
                return Ok(false);
            }
            let t = (self.v.time_s() + self.log_dt_s).min(t_end);
            self.advance_to(t)?;
        }
    }
}

fn fly_step(f: &mut Flight, i: usize, step: &Step) -> Result<String> {
    let ctx = |e: touchdown_core::seams::AutopilotError| anyhow!("step {i} ({}): {e}", step.kind());
    match step {
        Step::Takeoff { alt_m, timeout_s } => {
            f.v.arm().map_err(ctx)?;
            f.v.takeoff(*alt_m).map_err(ctx)?;
            let ok = f.run_while(*timeout_s, |v| v.flight_stack().flight_mode() == FlightMode::Loiter)?;
            Ok(if ok { "done".into() } else { "timeout".into() })
        }
        Step::Goto { ned_m, yaw_deg, timeout_s } => {
            let target = Vector3::new(ned_m[0], ned_m[1], ned_m[2]);
            f.v.goto_ned(&target, yaw_deg.map(f64::to_radians)).map_err(ctx)?;
            // arrived: the trajectory has stopped on the target and the estimate is within 0.5 m
            // of it and slower than 0.3 m/s
            let ok = f.run_while(*timeout_s, |v| {
                let e = v.estimate();
                v.flight_stack().trajectory_settled() && (e.p_ned_m - target).norm() < 0.5 && e.v_ned_mps.norm() < 0.3
            })?;
            Ok(if ok { "done".into() } else { "timeout".into() })
        }
        Step::Hold { duration_s } => {
            f.v.hold().map_err(ctx)?;
            let t = f.v.time_s() + duration_s;
            f.advance_to(t)?;
            Ok("done".into())
        }
        Step::Retarget { ned_m, bias_deg, radial_m, period_s, duration_s } => {
            let point = Vector3::new(ned_m[0], ned_m[1], ned_m[2]);
            let t_end = f.v.time_s() + duration_s;
            while f.v.time_s() < t_end - 1e-9 {
                let est = biased_sighting_ne(
                    &f.v.estimate().p_ned_m.xy(),
                    &f.v.truth().p_ned_m.xy(),
                    &point.xy(),
                    bias_deg.to_radians(),
                    *radial_m,
                );
                f.v.goto_ned(&Vector3::new(est.x, est.y, point.z), None).map_err(ctx)?;
                let t = (f.v.time_s() + period_s).min(t_end);
                f.advance_to(t)?;
            }
            Ok("done".into())
        }
        Step::Land => {
            f.v.land().map_err(ctx)?;
            let ok = f.run_while(600.0, |v| !v.flight_stack().armed())?;
            Ok(if ok { "done".into() } else { "timeout".into() })
        }
    }
}

fn summarize(f: &Flight, seed: u64, log_hz: f64, steps: Vec<StepReport>, error: Option<String>) -> Summary {
    let mut distance = 0.0;
    let mut vmax: f64 = 0.0;
    let mut climb: f64 = 0.0;
    let mut descent: f64 = 0.0;
    for w in f.rows.windows(2) {
        let d: f64 = (0..3).map(|k| (w[1].p_ned_m[k] - w[0].p_ned_m[k]).powi(2)).sum();
        distance += d.sqrt();
    }
    for r in &f.rows {
        vmax = vmax.max(r.v_ned_mps[0].hypot(r.v_ned_mps[1]));
        climb = climb.max(-r.v_ned_mps[2]);
        descent = descent.max(r.v_ned_mps[2]);
    }
    let t = f.v.truth();
    Summary {
        seed,
        duration_s: f.v.time_s(),
        steps,
        landed: f.v.flight_stack().landed(),
        armed: f.v.flight_stack().armed(),
        touchdown_time_s: f.v.touchdown_time_s(),
        final_ne_m: [t.p_ned_m.x, t.p_ned_m.y],
        distance_m: distance,
        max_horizontal_speed_mps: vmax,
        max_climb_mps: climb,
        max_descent_mps: descent,
        samples: f.rows.len(),
        log_hz,
        error,
    }
}

/// The trajectory (top view) and time-series figures of a flight log's rows.
pub fn flight_figures(rows: &[FlightSample], title: &str) -> (Figure, Figure) {
    let ne: Vec<(f64, f64)> = rows.iter().map(|r| (r.p_ned_m[0], r.p_ned_m[1])).collect();
    let est: Vec<(f64, f64)> = rows.iter().map(|r| (r.est_ned_m[0], r.est_ned_m[1])).collect();
    let traj = Figure::new(vec![trajectory_ne(
        &format!("{title}: top view"),
        vec![("true".into(), ne), ("estimate".into(), est)],
        vec![("helipad".into(), (0.0, 0.0))],
    )]);
    let t: Vec<f64> = rows.iter().map(|r| r.t_s).collect();
    let alt = time_series(
        &format!("{title}: height above the helipad"),
        "height (m)",
        &t,
        vec![
            ("true".into(), rows.iter().map(|r| -r.p_ned_m[2]).collect()),
            ("estimate".into(), rows.iter().map(|r| -r.est_ned_m[2]).collect()),
        ],
    );
    let speed = time_series(
        &format!("{title}: speed"),
        "speed (m/s)",
        &t,
        vec![
            ("horizontal".into(), rows.iter().map(|r| r.v_ned_mps[0].hypot(r.v_ned_mps[1])).collect()),
            ("climb (−vd)".into(), rows.iter().map(|r| -r.v_ned_mps[2]).collect()),
        ],
    );
    let yaw = time_series(
        &format!("{title}: heading"),
        "yaw (deg)",
        &t,
        vec![("true".into(), rows.iter().map(|r| r.attitude_rad[2].to_degrees()).collect())],
    );
    (traj, Figure::new(vec![alt, speed, yaw]))
}

/// Flies the plan and writes the outputs; returns the summary (the error, if a step failed, is in
/// `summary.error` and also returned).
pub fn fly(args: &Args) -> Result<Summary> {
    if !args.log_hz.is_finite() || !(1.0..=500.0).contains(&args.log_hz) {
        bail!("--log-hz {} is out of range [1, 500]", args.log_hz);
    }
    let text =
        std::fs::read_to_string(&args.plan).with_context(|| format!("cannot read plan {}", args.plan.display()))?;
    let plan = parse_plan(&text).with_context(|| format!("plan {}", args.plan.display()))?;
    let cfg = match &args.config {
        Some(p) => load_vehicle_config(p)?,
        None => VehicleConfig::default(),
    };
    let v = SimVehicle::new(cfg, args.seed).context("vehicle")?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let progress = indicatif::ProgressBar::new_spinner();
    progress.set_style(
        indicatif::ProgressStyle::with_template("{spinner} sim fly {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let mut f = Flight {
        v,
        log: FlightLog::new(&EXTRA_COLUMNS)?,
        rows: Vec::new(),
        log_dt_s: 1.0 / args.log_hz,
        next_log_s: 0.0,
        progress,
        step_label: String::new(),
    };
    f.record()?;
    f.next_log_s = f.log_dt_s;
    let mut reports = Vec::new();
    let mut error = None;
    for (i, step) in plan.iter().enumerate() {
        f.step_label = format!("step {}/{} {}", i + 1, plan.len(), step.kind());
        let t0 = f.v.time_s();
        match fly_step(&mut f, i, step) {
            Ok(outcome) => {
                reports.push(StepReport { index: i, kind: step.kind(), t_start_s: t0, t_end_s: f.v.time_s(), outcome })
            }
            Err(e) => {
                reports.push(StepReport {
                    index: i,
                    kind: step.kind(),
                    t_start_s: t0,
                    t_end_s: f.v.time_s(),
                    outcome: format!("{e:#}"),
                });
                error = Some(format!("{e:#}"));
                break;
            }
        }
    }
    f.progress.finish_and_clear();
    let summary = summarize(&f, args.seed, args.log_hz, reports, error.clone());
    f.log.write(&args.out.join("flight.csv"))?;
    let json = serde_json::to_string_pretty(&summary)?;
    crate::io::write_atomic(&args.out.join("summary.json"), json.as_bytes())?;
    let (traj, ts) = flight_figures(&f.rows, "sim fly");
    traj.write(&args.out.join("trajectory.svg"))?;
    ts.write(&args.out.join("timeseries.svg"))?;
    if let Some(e) = error {
        bail!("{e} (logs written to {})", args.out.display());
    }
    Ok(summary)
}

/// Runs `touchdown sim fly`.
pub fn run(args: Args) -> Result<ExitCode> {
    let s = fly(&args)?;
    eprintln!(
        "sim fly: {:.1} s simulated, {:.1} m flown, landed: {}; wrote {}",
        s.duration_s,
        s.distance_m,
        s.landed,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn example_plan_parses() {
        let p = parse_plan(
            "steps = [ {takeoff_m = 20.0}, {goto = [10.0, 10.0, -20.0], yaw_deg = 45.0}, {hold_s = 5.0}, {land = true} ]",
        )
        .expect("plan");
        assert_eq!(p.len(), 4);
        assert_eq!(p[3], Step::Land);
    }

    #[test]
    fn errors_name_the_step_and_key() {
        let e = parse_plan("steps = [ {takeoff_m = 20.0}, {goto = [1.0, 1.0, -5.0], yaw = 3.0} ]")
            .expect_err("unknown key");
        let m = format!("{e:#}");
        assert!(m.contains("step 1") && m.contains("`yaw`"), "{m}");
        let e = parse_plan("steps = [ {takeoff_m = nan} ]").expect_err("nan");
        assert!(format!("{e:#}").contains("step 0") && format!("{e:#}").contains("takeoff_m"));
        let e = parse_plan("steps = [ {takeoff_m = 5.0}, {goto = [1.0, 1.0, 2.0]} ]").expect_err("below ground");
        assert!(format!("{e:#}").contains("step 1") && format!("{e:#}").contains("below the ground"));
        let e = parse_plan("steps = [ {takeoff_m = 5000.0} ]").expect_err("range");
        assert!(format!("{e:#}").contains("out of range"));
        let e = parse_plan("steps = [ {hold_s = 1.0, land = true} ]").expect_err("two actions");
        assert!(format!("{e:#}").contains("several actions"));
        let e = parse_plan("steps = [ {land = false} ]").expect_err("land false");
        assert!(format!("{e:#}").contains("`land` must be `true`"));
        assert!(parse_plan("step = []").is_err());
        assert!(parse_plan("steps = []").is_err());
    }
}
