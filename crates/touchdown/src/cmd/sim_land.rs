//! `touchdown sim land`: one simulated landing with the paper's system (or the GPS-only
//! baseline), logged and summarised with the metrics of Sec. 4.3.
//!
//! The flight: the vehicle rests on the ground where `vehicle.home.start_ne_m` puts it, takes off,
//! climbs to the start altitude and flies to `landing.start_ned_m` (default (10, 10, −20), the
//! paper's start point), settles there, and only then the landing system takes over (the paper's
//! missions start from that hover). From then on images are rendered at the camera rate only and
//! the physics runs at its own rate, so a landing costs one render per frame. Once the helipad has
//! been seen, the camera exposes only the window around it that the front end asks for
//! (`landing.roi_tracking`, default on; `touchdown_landing::front`, "Tracking window"): the same
//! flight, to the bit, while the pad moves less than the window's allowance between frames, at a
//! fraction of the rendering.
//!
//! [`fly`] is the reusable part (campaigns call it); [`run`] adds the CLI, the files and the
//! progress line.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use nalgebra::Vector3;
use serde::Serialize;
use touchdown_core::geodesy::LocalNed;
use touchdown_core::image::PixelRect;
use touchdown_core::messages::{Frame, LandedState};
use touchdown_core::mount::MountChain;
use touchdown_landing::baseline::GpsBaseline;
use touchdown_landing::correction::CorrectionModel;
use touchdown_landing::estimator::Estimator;
use touchdown_landing::filter::FilterKind;
use touchdown_landing::metrics::{TrajectorySample, landing_metrics, t_land_index, t_start_index};
use touchdown_landing::mission::{Controller, FrameReport, MarkerFront, Mission, MissionOutcome, ViewPrior};
use touchdown_landing::strategy::{Command, Descent, Strategy};
use touchdown_sim::camera::SimCamera;
use touchdown_sim::render::TileCache;
use touchdown_sim::scene::Scene;
use touchdown_sim::vehicle::SimVehicle;
use touchdown_sim::world::SimWorld;

use crate::config::SimLandConfig;
use crate::draw::{CYAN, Canvas, GREEN, RED, YELLOW};
use crate::flightlog::{FlightLog, FlightSample, Value};
use crate::plot::{Figure, Panel, Series};

/// The correction shipped as the default (fitted from static hovers in the default simulated
/// conditions; see the header of the file for how it was made).
pub const DEFAULT_CORRECTION_TOML: &str = include_str!("../../../../examples/correction.toml");

const EXAMPLES: &str = "\
Examples:
  touchdown sim land --out out/land                       # the paper's system, default conditions
  touchdown sim land --filter mean --descent linear --out out/lin
  touchdown sim land --no-correction --filter none --out out/raw
  touchdown sim land --baseline gps --out out/gps         # GPS-only: what vision buys
  touchdown sim land --config examples/sim_land.toml --correction my.toml --seed 7 --annotate out/frames --out out/land

Writes DIR/trajectory.svg (top view and height), DIR/flight.csv (t,n,e,d,vn,ve,vd,roll,pitch,yaw,est_n,est_e,est_d,landed, then detection and
setpoint columns; true state then the autopilot's estimate, NED metres about the helipad, radians,
seconds) and DIR/summary.json ({\"landed\",\"touchdown_error_m\",\"landing_rmse_m\",\"time_s\",
\"distance_m\",\"t_start_s\",\"t_land_s\",\"setpoints\",\"detections\",\"seed\",\"descent\",\"filter\",
\"correction\", ...}). Exit status 0 when the vehicle landed, 2 when it did not (e.g. the marker was
never seen: no landing is attempted on a guess), 1 on errors.";

/// Which controller lands.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    /// Land at the surveyed pad coordinates with the navigation estimate only (no camera).
    Gps,
}

/// `--filter`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterArg {
    /// No filtering.
    None,
    /// Sliding-window mean.
    Mean,
    /// Sliding-window median.
    Median,
}

/// `--descent`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescentArg {
    /// Eq. 20.
    Exp,
    /// Eq. 17.
    Linear,
}

/// Arguments of `touchdown sim land`.
#[derive(clap::Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// Configuration TOML (scene, camera, vehicle, landing); defaults throughout when absent.
    #[arg(long, value_name = "F.toml")]
    pub config: Option<PathBuf>,
    /// Correction TOML (Eq. 24 parameters); default: the fitted correction shipped in
    /// examples/correction.toml.
    #[arg(long, value_name = "C.toml", conflicts_with = "no_correction")]
    pub correction: Option<PathBuf>,
    /// Fly without the bias correction.
    #[arg(long)]
    pub no_correction: bool,
    /// Filter (overrides the configuration; default median).
    #[arg(long, value_enum)]
    pub filter: Option<FilterArg>,
    /// Altitude setpoint law (overrides the configuration; default exp).
    #[arg(long, value_enum)]
    pub descent: Option<DescentArg>,
    /// Fly a baseline instead of the vision system.
    #[arg(long, value_enum)]
    pub baseline: Option<Baseline>,
    /// Seed (overrides the configuration; default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Keep a few camera frames with the detections drawn in this directory (the tracking window
    /// in cyan: pixels outside it were not exposed).
    #[arg(long, value_name = "DIR")]
    pub annotate: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The options of one flight beyond the configuration file.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightOptions {
    /// Seed.
    pub seed: u64,
    /// The correction, if any.
    pub correction: Option<CorrectionModel>,
    /// Fly the GPS baseline instead of the vision system.
    pub gps_baseline: bool,
    /// Keep annotated frames (at most this many).
    pub annotate_frames: usize,
}

/// One row of flight.csv (one per camera frame).
#[derive(Clone, Debug, PartialEq)]
pub struct FlightRow {
    /// Time (s).
    pub t_s: f64,
    /// True position NED (m).
    pub p_ned_m: Vector3<f64>,
    /// True velocity NED (m/s).
    pub v_ned_mps: Vector3<f64>,
    /// True roll, pitch, yaw (rad).
    pub rpy_rad: [f64; 3],
    /// Estimated position NED (m).
    pub est_ned_m: Vector3<f64>,
    /// Landed per the autopilot.
    pub landed: bool,
    /// The helipad was estimated on this frame.
    pub detected: bool,
    /// The helipad estimate (NED, m), NaN when none.
    pub pad_ned_m: Vector3<f64>,
    /// The last goto target (NED, m; D = −relative altitude), NaN before the first.
    pub setpoint_ned_m: Vector3<f64>,
    /// The last goto yaw (rad), NaN when none.
    pub setpoint_yaw_rad: f64,
    /// The command sent on this frame (`goto`, `hold`, `land` or empty).
    pub command: &'static str,
    /// The window of the image that was exposed ([`touchdown_core::messages::Frame::roi`]);
    /// `None`: the whole image, or no image.
    pub roi: Option<PixelRect>,
    /// Pixels of the frame's image (0: the frame carried no image).
    pub image_px: usize,
    /// The corners (px) of the helipad marker (`landing.estimator.marker_id`) seen on this frame.
    pub target_corners_px: Option<[[f64; 2]; 4]>,
}

/// How much of the camera's frames a flight exposed (the tracking window's effect).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WindowStats {
    /// Frames that carried an image.
    pub frames_with_image: usize,
    /// Of which: frames exposed whole (no window).
    pub whole_frames: usize,
    /// Mean over the frames with an image of the exposed fraction of the image (1: whole).
    pub mean_exposed_fraction: f64,
}

/// The window statistics of a flight's rows.
pub fn window_stats(rows: &[FlightRow]) -> WindowStats {
    let imaged: Vec<&FlightRow> = rows.iter().filter(|r| r.image_px > 0).collect();
    let fraction = |r: &FlightRow| r.roi.map_or(1.0, |w| w.area() as f64 / r.image_px as f64);
    let n = imaged.len();
    WindowStats {
        frames_with_image: n,
        whole_frames: imaged.iter().filter(|r| r.roi.is_none()).count(),
        mean_exposed_fraction: if n == 0 { 0.0 } else { imaged.iter().map(|r| fraction(r)).sum::<f64>() / n as f64 },
    }
}

/// `summary.json` (the field order is the contract; extra fields follow).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The vehicle is on the ground after a landing.
    pub landed: bool,
    /// Horizontal distance from the pad centre at the true touchdown (m).
    pub touchdown_error_m: Option<f64>,
    /// RMSE of the last 10 horizontal positions against the pad centre (m).
    pub landing_rmse_m: Option<f64>,
    /// Eq. 30: t_land − t_start (s).
    pub time_s: Option<f64>,
    /// Eq. 29 path length from t_start to t_land (m).
    pub distance_m: Option<f64>,
    /// t_start by the paper's rule (s).
    pub t_start_s: Option<f64>,
    /// Touchdown: the simulator's true contact (s).
    pub t_land_s: Option<f64>,
    /// Gotos sent.
    pub setpoints: usize,
    /// Helipad estimates.
    pub detections: usize,
    /// Seed.
    pub seed: u64,
    /// `exp` or `linear`.
    pub descent: &'static str,
    /// `none`, `mean` or `median`.
    pub filter: &'static str,
    /// Whether a bias correction was applied.
    pub correction: bool,
    /// Touchdown by the paper's log rule on the autopilot's estimate (s).
    pub t_land_log_s: Option<f64>,
    /// Landing RMSE in 1e-7 degrees (Tables 6–7).
    pub landing_rmse_1e7_deg: Option<f64>,
    /// How the flight ended.
    pub outcome: String,
    /// `vision` or `gps`.
    pub controller: &'static str,
    /// Camera frames processed.
    pub frames: usize,
    /// Simulated seconds from the first frame to the end.
    pub sim_time_s: f64,
    /// Wall-clock timing of the run: not a result, so not in `summary.json` (which must be
    /// bit-identical for the same config and seed) and ignored by `==`; printed on stderr.
    #[serde(skip)]
    pub wall: WallClock,
}

/// Wall-clock seconds spent by one flight. Timing varies from run to run, so two `WallClock`s
/// always compare equal: comparing flight summaries compares results only.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallClock {
    /// The landing loop (rendering included).
    pub wall_s: f64,
    /// Of which: physics and rendering in the simulator.
    pub render_s: f64,
    /// Of which: the landing system (detection, pose, estimator, strategy).
    pub landing_system_s: f64,
}

impl PartialEq for WallClock {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

/// Everything a flight produced.
#[derive(Clone, Debug)]
pub struct FlightResult {
    /// The summary.
    pub summary: Summary,
    /// One row per frame.
    pub rows: Vec<FlightRow>,
    /// Annotated frames: (file name, PNG bytes).
    pub annotated: Vec<(String, Vec<u8>)>,
    /// The outcome.
    pub outcome: MissionOutcome,
}

fn outcome_name(o: &MissionOutcome) -> String {
    match o {
        MissionOutcome::LandedOnVision => "landed_on_vision".into(),
        MissionOutcome::LandedWithoutVision => "landed_without_vision".into(),
        MissionOutcome::Aborted(r) => format!(
            "aborted_{}",
            serde_json::to_value(r).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
        ),
        MissionOutcome::FramesEnded => "frames_ended".into(),
        MissionOutcome::TimedOut => "timed_out".into(),
    }
}

/// A front end that sees nothing (the GPS baseline does not look).
struct Blind;
impl MarkerFront for Blind {
    fn observe(
        &mut self,
        _: &touchdown_core::image::GrayImage,
        _: &ViewPrior,
    ) -> Result<Vec<touchdown_core::messages::MarkerObservation>, touchdown_landing::mission::FrontError> {
        Ok(Vec::new())
    }
}

fn annotate(report: &FrameReport, frame: &Frame, marker_id: u32) -> Result<Vec<u8>> {
    let mut c = Canvas::from_gray(&frame.image);
    // the exposed window (pixels outside it are black: not exposed, not dark ground)
    if let Some(w) = frame.roi {
        let (x0, y0, x1, y1) = (w.x0 as f64 - 0.5, w.y0 as f64 - 0.5, w.x1() as f64 - 0.5, w.y1() as f64 - 0.5);
        c.polygon(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]], CYAN, 1);
        c.text([x0 + 3.0, y0 + 3.0], "WINDOW", CYAN, 1);
    }
    for o in &report.observations {
        let pts: Vec<[f64; 2]> = o.corners_px.to_vec();
        let colour = if o.id == marker_id { GREEN } else { RED };
        c.polygon(&pts, colour, 2);
        c.text([o.corners_px[0][0], o.corners_px[0][1] - 12.0], &o.id.to_string(), colour, 2);
    }
    let h = -report.nav.p_ned_m.z;
    c.text([8.0, 8.0], &format!("T{:.1} H{:.1}", report.t_s, h), YELLOW, 2);
    c.encode_png()
}

/// Flies one landing. `progress` sees (sim time, height, phase text, detections) per frame.
pub fn fly(
    cfg: &SimLandConfig,
    opts: &FlightOptions,
    progress: &mut dyn FnMut(f64, f64, usize),
) -> Result<FlightResult> {
    fly_with_tiles(cfg, opts, None, progress)
}

/// [`fly`] whose renderer keeps its baked ground texture tiles in `tiles` (`None`: a cache of
/// its own), shared with the other flights given the same cache ([`SimWorld::with_tile_cache`]):
/// flights over the same ground (the same scene seed) bake each tile once between them. The
/// flight is [`fly`]'s, bit for bit.
pub fn fly_with_tiles(
    cfg: &SimLandConfig,
    opts: &FlightOptions,
    tiles: Option<&TileCache>,
    progress: &mut dyn FnMut(f64, f64, usize),
) -> Result<FlightResult> {
    let seed = opts.seed;
    let scene = Scene::new(&cfg.scene, seed).context("scene")?;
    let camera = SimCamera::new(&cfg.camera).context("camera")?;
    let believed = SimCamera::new(&cfg.believed_camera()).context("landing.believed_intrinsics")?;
    let vehicle = SimVehicle::new(cfg.vehicle.clone(), seed).context("vehicle")?;
    let home = vehicle.local_ned().reference();
    let mut world = match tiles {
        Some(cache) => SimWorld::with_tile_cache(&scene, camera, vehicle, seed, cache),
        None => SimWorld::new(&scene, camera, vehicle, seed),
    }
    .context("world")?;
    let start = Vector3::from(cfg.landing.start_ned_m);
    // 1.5 m of the TRUE position: the autopilot holds its estimated position, which is off by the
    // navigation error (GPS random walk: decimetres, up to a metre; 0.3 m failed for some seeds);
    // 120 s: a 20 m climb at MPC_TKO_SPEED plus a 14 m transit with margin
    world.fly_to_start(&start, None, 1.5, 120.0).context("flying to the start point")?;

    let mount = MountChain::from_config(&cfg.believed_mount()).context("landing.believed_mount")?;
    let estimator =
        Estimator::new(cfg.landing.estimator.clone(), mount, opts.correction).context("landing.estimator")?;
    let controller = if opts.gps_baseline {
        world.set_render_images(false);
        let pad_ned = Vector3::from(cfg.landing.surveyed_pad_ned_m);
        let pad = LocalNed::new(home)?.geodetic_from_ned(&pad_ned)?;
        Controller::Gps(GpsBaseline::new(cfg.landing.baseline.clone(), pad).context("landing.baseline")?)
    } else {
        Controller::Vision(Box::new(Strategy::new(cfg.landing.strategy.clone()).context("landing.strategy")?))
    };
    let mut front: Box<dyn MarkerFront> =
        if opts.gps_baseline { Box::new(Blind) } else { Box::new(cfg.aruco_front(*believed.model())?) };
    let mut mission = Mission::new(estimator, controller);

    let wall = Instant::now();
    let mut rows = Vec::new();
    let mut truth = Vec::new();
    let mut est_traj = Vec::new();
    let mut annotated = Vec::new();
    let mut last_sp = Vector3::from_element(f64::NAN);
    let mut last_sp_yaw = f64::NAN;
    let mut t_first = None;
    let local = LocalNed::new(home)?;
    let mut render_s = 0.0;
    let mut system_s = 0.0;
    let outcome = loop {
        let t_render = Instant::now();
        let frame = world.render_next().context("rendering")?;
        render_s += t_render.elapsed().as_secs_f64();
        let t_system = Instant::now();
        let report = mission.on_frame(&mut world, &frame, front.as_mut()).context("landing loop")?;
        system_s += t_system.elapsed().as_secs_f64();
        // frames nobody will look at (after the hand-over to land mode, or an abort) carry no
        // image: the render noise stream only feeds images, so the flight itself is unchanged
        world.set_render_images(mission.needs_images());
        // the window the front end needs in the next frame (as `mission::fly` does)
        world.set_roi(if mission.needs_images() { front.next_roi() } else { None });
        let s = world.truth();
        let t0 = *t_first.get_or_insert(frame.t_s);
        if let Some(Command::Goto(g)) = report.command {
            let n = local.ned_from_geodetic(&g.position)?;
            last_sp = Vector3::new(n.x, n.y, -(g.position.alt_m - home.alt_m));
            last_sp_yaw = g.yaw_rad.unwrap_or(f64::NAN);
        }
        let detected = report.estimate.is_some();
        rows.push(FlightRow {
            t_s: frame.t_s,
            p_ned_m: s.p_ned_m,
            v_ned_mps: s.v_ned_mps,
            rpy_rad: [s.attitude.roll_rad, s.attitude.pitch_rad, s.attitude.yaw_rad],
            est_ned_m: report.nav.p_ned_m,
            landed: report.nav.landed_state == LandedState::OnGround,
            detected,
            pad_ned_m: report.estimate.map(|e| e.p_pad_ned_m).unwrap_or(Vector3::from_element(f64::NAN)),
            setpoint_ned_m: last_sp,
            setpoint_yaw_rad: last_sp_yaw,
            command: match report.command {
                Some(Command::Goto(_)) => "goto",
                Some(Command::Hold) => "hold",
                Some(Command::Land) => "land",
                Some(Command::LandAt(_)) => "land_at",
                None => "",
            },
            roi: frame.roi,
            image_px: frame.image.width() * frame.image.height(),
            target_corners_px: report
                .observations
                .iter()
                .find(|o| o.id == cfg.landing.estimator.marker_id)
                .map(|o| o.corners_px),
        });
        truth.push(TrajectorySample { t_s: frame.t_s, p_ned_m: s.p_ned_m, v_ned_mps: s.v_ned_mps });
        est_traj.push(TrajectorySample {
            t_s: frame.t_s,
            p_ned_m: report.nav.p_ned_m,
            v_ned_mps: report.nav.v_ned_mps,
        });
        // keep the first detection, then one frame in 40 (2 s at 20 Hz) that has markers
        let keep = !report.observations.is_empty()
            && annotated.len() < opts.annotate_frames
            && (annotated.is_empty() || frame.seq % 40 == 0);
        if keep {
            annotated.push((
                format!("frame_{:05}.png", frame.seq),
                annotate(&report, &frame, cfg.landing.estimator.marker_id)?,
            ));
        }
        progress(frame.t_s - t0, -s.p_ned_m.z, mission.detections());
        if let Some(o) = mission.outcome(&report.nav) {
            // a landed vehicle: log 10 more frames on the ground for the accuracy metric
            if o.landed() {
                world.set_render_images(false);
                for _ in 0..10 {
                    let f = world.render_next().context("rendering")?;
                    let s = world.truth();
                    truth.push(TrajectorySample { t_s: f.t_s, p_ned_m: s.p_ned_m, v_ned_mps: s.v_ned_mps });
                }
            }
            break o;
        }
        if frame.t_s - t0 > cfg.landing.max_duration_s {
            break MissionOutcome::TimedOut;
        }
    };
    let wall_s = wall.elapsed().as_secs_f64();
    let start_alt = -start.z;
    let contact = world.vehicle().touchdown_time_s();
    let m = landing_metrics(&truth, start_alt, contact, &home)?;
    // the paper's log rule, applied to the autopilot's estimate as the paper applies it to PX4 logs
    let rest = est_traj.last().map(|s| -s.p_ned_m.z).unwrap_or(0.0);
    let t_land_log_s = t_start_index(&est_traj, start_alt)
        .and_then(|i| t_land_index(&est_traj, i, start_alt, rest))
        .and_then(|i| est_traj.get(i))
        .map(|s| s.t_s);
    let landed = outcome.landed();
    let (filter, descent) = match mission.controller() {
        Controller::Vision(s) => (s.config().filter, s.config().descent),
        Controller::Gps(_) => (FilterKind::None, cfg.landing.strategy.descent),
    };
    let summary = Summary {
        landed,
        touchdown_error_m: if landed { m.touchdown_error_m } else { None },
        landing_rmse_m: if landed { m.accuracy.map(|a| a.rmse_m) } else { None },
        time_s: m.time_s,
        distance_m: m.distance_m,
        t_start_s: m.t_start_s,
        t_land_s: contact,
        setpoints: mission.controller().setpoints(),
        detections: mission.detections(),
        seed,
        descent: descent.name(),
        filter: filter.name(),
        correction: opts.correction.is_some() && !opts.gps_baseline,
        t_land_log_s,
        landing_rmse_1e7_deg: if landed { m.accuracy.map(|a| a.rmse_1e7_deg) } else { None },
        outcome: outcome_name(&outcome),
        controller: if opts.gps_baseline { "gps" } else { "vision" },
        frames: mission.frames(),
        sim_time_s: rows.last().map(|r| r.t_s).unwrap_or(0.0) - t_first.unwrap_or(0.0),
        wall: WallClock { wall_s, render_s, landing_system_s: system_s },
    };
    Ok(FlightResult { summary, rows, annotated, outcome })
}

/// The extra columns of `sim land`'s flight.csv, after DESIGN's base columns.
pub const EXTRA_COLUMNS: [&str; 9] =
    ["detected", "pad_n", "pad_e", "pad_d", "sp_n", "sp_e", "sp_d", "sp_yaw", "command"];

/// The flight log (DESIGN's columns, then [`EXTRA_COLUMNS`]).
pub fn flight_log(rows: &[FlightRow]) -> Result<FlightLog> {
    let mut log = FlightLog::new(&EXTRA_COLUMNS)?;
    for r in rows {
        let base = FlightSample {
            t_s: r.t_s,
            p_ned_m: r.p_ned_m.into(),
            v_ned_mps: r.v_ned_mps.into(),
            attitude_rad: r.rpy_rad,
            est_ned_m: r.est_ned_m.into(),
            landed: r.landed,
        };
        log.push(
            &base,
            &[
                Value::Int(i64::from(r.detected)),
                Value::Num(r.pad_ned_m.x),
                Value::Num(r.pad_ned_m.y),
                Value::Num(r.pad_ned_m.z),
                Value::Num(r.setpoint_ned_m.x),
                Value::Num(r.setpoint_ned_m.y),
                Value::Num(r.setpoint_ned_m.z),
                Value::Num(r.setpoint_yaw_rad),
                Value::Text(r.command),
            ],
        )?;
    }
    Ok(log)
}

/// The trajectory figure: top view (true path, helipad estimates, setpoints, the pad) and height
/// against time.
pub fn trajectory_figure(rows: &[FlightRow]) -> Figure {
    let path: Vec<(f64, f64)> = rows.iter().map(|r| (r.p_ned_m.y, r.p_ned_m.x)).collect();
    let est: Vec<(f64, f64)> = rows.iter().filter(|r| r.detected).map(|r| (r.pad_ned_m.y, r.pad_ned_m.x)).collect();
    let sps: Vec<(f64, f64)> =
        rows.iter().filter(|r| r.command == "goto").map(|r| (r.setpoint_ned_m.y, r.setpoint_ned_m.x)).collect();
    let top = Panel::new("top view (NED about the helipad)", "East (m)", "North (m)")
        .with(Series::line("true path", path))
        .with(Series::points("helipad estimates", est).size(1))
        .with(Series::points("goto targets", sps).size(3))
        .with(Series::markers("helipad", vec![(0.0, 0.0)]))
        .equal_aspect();
    let h: Vec<(f64, f64)> = rows.iter().map(|r| (r.t_s, -r.p_ned_m.z)).collect();
    let h_est: Vec<(f64, f64)> = rows.iter().map(|r| (r.t_s, -r.est_ned_m.z)).collect();
    let h_sp: Vec<(f64, f64)> =
        rows.iter().filter(|r| r.command == "goto").map(|r| (r.t_s, -r.setpoint_ned_m.z)).collect();
    let alt = Panel::new("height above the helipad", "t (s)", "height (m)")
        .with(Series::line("true", h))
        .with(Series::line("autopilot estimate", h_est))
        .with(Series::points("altitude setpoints", h_sp).size(3));
    Figure::new(vec![top, alt])
}

/// Runs `touchdown sim land`.
pub fn run(args: Args) -> Result<ExitCode> {
    let mut cfg = match &args.config {
        Some(p) => SimLandConfig::load(p)?,
        None => SimLandConfig::default(),
    };
    if let Some(f) = args.filter {
        cfg.landing.strategy.filter = match f {
            FilterArg::None => FilterKind::None,
            FilterArg::Mean => FilterKind::Mean,
            FilterArg::Median => FilterKind::Median,
        };
    }
    if let Some(d) = args.descent {
        cfg.landing.strategy.descent = match d {
            DescentArg::Exp => Descent::Exp,
            DescentArg::Linear => Descent::Linear,
        };
    }
    let correction = if args.no_correction {
        None
    } else {
        let (text, origin) = match &args.correction {
            Some(p) => (
                std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
                p.display().to_string(),
            ),
            None => (DEFAULT_CORRECTION_TOML.to_string(), "the built-in examples/correction.toml".to_string()),
        };
        let (m, _) = CorrectionModel::from_toml_str(&text).with_context(|| format!("invalid correction {origin}"))?;
        Some(m)
    };
    let opts = FlightOptions {
        seed: args.seed.or(cfg.seed).unwrap_or(1),
        correction,
        gps_baseline: args.baseline == Some(Baseline::Gps),
        annotate_frames: if args.annotate.is_some() { 12 } else { 0 },
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} sim land {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let mut n = 0u64;
    // without a terminal (CI, pipes) a plain line every 5 s of simulated time instead of the spinner
    let plain = bar.is_hidden();
    let result = fly(&cfg, &opts, &mut |t, h, det| {
        n += 1;
        let msg = format!("t = {t:5.1} s  height {h:5.1} m  detections {det}");
        if plain {
            if n.is_multiple_of(100) {
                eprintln!("sim land: {msg}");
            }
        } else if n.is_multiple_of(10) {
            bar.set_message(msg);
            bar.tick();
        }
    })?;
    bar.finish_and_clear();
    flight_log(&result.rows)?.write(&args.out.join("flight.csv"))?;
    trajectory_figure(&result.rows).write(&args.out.join("trajectory.svg"))?;
    let json = serde_json::to_string_pretty(&result.summary)?;
    crate::io::write_atomic(&args.out.join("summary.json"), format!("{json}\n").as_bytes())?;
    if let Some(dir) = &args.annotate {
        for (name, png) in &result.annotated {
            crate::io::write_atomic(&dir.join(name), png)?;
        }
    }
    let s = &result.summary;
    let ws = window_stats(&result.rows);
    eprintln!(
        "tracking window: {} of {} imaged frames whole, mean exposed fraction {:.3}",
        ws.whole_frames, ws.frames_with_image, ws.mean_exposed_fraction
    );
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    eprintln!(
        "{}: touchdown error {} m, landing RMSE {} m, time {} s, distance {} m, {} setpoints, {} detections ({} frames in {:.1} s wall)",
        s.outcome,
        fmt(s.touchdown_error_m),
        fmt(s.landing_rmse_m),
        fmt(s.time_s),
        fmt(s.distance_m),
        s.setpoints,
        s.detections,
        s.frames,
        s.wall.wall_s
    );
    Ok(if s.landed { ExitCode::SUCCESS } else { ExitCode::from(2) })
}
