//! `touchdown experiment calibration|error-model|landing|paper`: the paper's Sec. 4 in the
//! built-in simulator, with tables beside the paper's, SVG figures and per-run logs.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use touchdown_landing::correction::CorrectionModel;
use touchdown_vision::camera_file::CameraFileFormat;

use crate::config::SimLandConfig;
use crate::experiment::calibration::{self, CalibrationFlightOptions, TrueCamera};
use crate::experiment::error_model::{self, ErrorModelOptions, GroundTruth};
use crate::experiment::landing::{self, LandingOptions};
use crate::experiment::{Summary, report};

const EXAMPLES: &str = "\
Examples:
  touchdown experiment paper --out out/paper                # all three, each feeding the next (Sec. 4)
  touchdown experiment calibration --out out/cal            # Sec. 4.1: spiral flight, calibrate -> out/cal/camera.yaml
  touchdown experiment error-model --camera out/cal/camera.yaml --samples 300 --out out/err
  touchdown experiment landing --camera out/cal/camera.yaml --correction out/err/correction.toml --flights 5 --out out/land
  touchdown experiment paper --true-camera table2 --config examples/sim_land.toml --seed 7 --out out/t2

Every experiment writes DIR/summary.json ({\"calibration\": {fx, fy, cx, cy, dist, rms_px, true: {...}},
\"error_model\": {alpha_r, beta_r, r2, beta_theta_deg: {mean, median, var}, radial_m, beta_d_m, gaussian:
{raw|mean|median: {n|e|d: {mu, sigma}}}, rmse_m: {raw|mean|median: {n, e, d}}}, \"landing\": {groups: [{descent,
mode, flights: [sim land summaries], mean: {distance_m, time_s, rmse_m, touchdown_error_m}, median}]}}, with the
parts that ran), DIR/report.md (our tables beside the paper's AirSim + PX4 numbers), SVG figures, and logs
(DIR/hovers/*.csv, DIR/flights/<group>/flight_<k>.csv). Same seed -> identical summary.json, whatever --threads.";

/// Which experiment.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// Sec. 4.1: calibration flight and `calibrate`.
    Calibration,
    /// Sec. 4.2: static hovers, error statistics, correction fit.
    ErrorModel,
    /// Sec. 4.3: landing groups.
    Landing,
    /// All three in order, each feeding the next.
    Paper,
}

/// Arguments of `touchdown experiment`.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = EXAMPLES)]
pub struct Args {
    /// Which experiment.
    #[arg(value_enum)]
    pub which: Which,
    /// Configuration TOML (the `sim land` configuration: scene, camera, vehicle, landing).
    #[arg(long, value_name = "F.toml")]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Campaign seed (overrides the configuration's; default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The true camera: the configuration's (default: 95° HFOV, no distortion) or the paper's
    /// Table 2 with its distortion.
    #[arg(long, value_enum, default_value = "config")]
    pub true_camera: TrueCamera,
    /// Calibration images (waypoints on the spiral).
    #[arg(long, default_value_t = 30)]
    pub images: usize,
    /// Vision samples per hover position (error model).
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Ground truth the correction is fitted from (error model).
    #[arg(long, value_enum, default_value = "true-state")]
    pub ground_truth: GroundTruth,
    /// Flights per landing group.
    #[arg(long, default_value_t = 5)]
    pub flights: usize,
    /// The camera the landing system believes (OpenCV YAML or ROS camera_info), for error-model
    /// and landing; default the true camera (a perfect calibration). `paper` uses its own.
    #[arg(long, value_name = "CAM.yaml")]
    pub camera: Option<PathBuf>,
    /// The correction of the corrected landing groups; default the built-in
    /// examples/correction.toml. `paper` uses its own fit.
    #[arg(long, value_name = "C.toml")]
    pub correction: Option<PathBuf>,
    /// Landing groups to fly, as `<mode>_<descent>` (without_exp, bias_linear, mean_bias_exp,
    /// median_bias_linear, gps_exp, ...), comma-separated; default all nine.
    #[arg(long, value_delimiter = ',', value_name = "GROUP")]
    pub groups: Vec<String>,
    /// Worker threads (default: rayon's, one per core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl Args {
    /// Defaults for `which` writing to `out` (for tests and library callers).
    pub fn new(which: Which, out: impl Into<PathBuf>) -> Self {
        Self {
            which,
            config: None,
            out: out.into(),
            seed: None,
            true_camera: TrueCamera::Config,
            images: 30,
            samples: 1000,
            ground_truth: GroundTruth::TrueState,
            flights: 5,
            camera: None,
            correction: None,
            groups: Vec::new(),
            threads: None,
        }
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    crate::io::write_atomic(&dir.join(name), bytes)
}

fn load_correction(path: Option<&Path>) -> Result<(CorrectionModel, String)> {
    let (text, origin) = match path {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (
            crate::cmd::sim_land::DEFAULT_CORRECTION_TOML.to_string(),
            "the built-in examples/correction.toml".to_string(),
        ),
    };
    let (m, _) = CorrectionModel::from_toml_str(&text).with_context(|| format!("invalid correction {origin}"))?;
    Ok((m, origin))
}

fn selected_groups(names: &[String]) -> Result<Vec<(landing::Mode, touchdown_landing::strategy::Descent)>> {
    if names.is_empty() {
        return Ok(landing::groups());
    }
    names
        .iter()
        .map(|n| {
            landing::parse_group(n.trim()).with_context(|| {
                let all: Vec<String> =
                    landing::groups().iter().map(|(m, d)| format!("{}_{}", m.file_name(), d.name())).collect();
                format!("unknown landing group `{n}` (one of {})", all.join(", "))
            })
        })
        .collect()
}

/// Runs the experiment(s) and writes every output; returns the summary.
pub fn execute(args: &Args) -> Result<Summary> {
    let mut cfg = match &args.config {
        Some(p) => SimLandConfig::load(p)?,
        None => SimLandConfig::default(),
    };
    args.true_camera.apply(&mut cfg);
    let seed = args.seed.or(cfg.seed).unwrap_or(1);
    if let Some(cam) = &args.camera {
        if args.which == Which::Paper {
            bail!("`experiment paper` calibrates its own camera; --camera is for error-model and landing");
        }
        let m = crate::camera_file::load_camera(cam)?;
        let expect = (cfg.camera.width_px, cfg.camera.height_px);
        if (m.width, m.height) != expect {
            bail!(
                "{}: a {}×{} camera, the simulated one is {}×{}",
                cam.display(),
                m.width,
                m.height,
                expect.0,
                expect.1
            );
        }
        cfg.landing.believed_intrinsics = Some(calibration::believed_intrinsics(&m));
    }
    if args.correction.is_some() && args.which == Which::Paper {
        bail!("`experiment paper` fits its own correction; --correction is for landing");
    }
    if args.samples < 3 || args.flights == 0 {
        bail!("--samples must be at least 3 and --flights at least 1");
    }
    let landing_groups = selected_groups(&args.groups)?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut summary = Summary::default();
    let mut md = report::header(args.which == Which::Paper, seed);
    let started = std::time::Instant::now();
    let mut timings: Vec<(&str, f64)> = Vec::new();

    if matches!(args.which, Which::Calibration | Which::Paper) {
        let t = std::time::Instant::now();
        let opts = CalibrationFlightOptions { images: args.images, seed, ..Default::default() };
        let r = calibration::run(&cfg, &opts)?;
        crate::camera_file::save_camera(
            &out.join("camera.yaml"),
            &r.camera,
            CameraFileFormat::OpenCv,
            Some(r.summary.rms_px),
        )?;
        calibration::figure(&r).write(&out.join("calibration_flight.svg"))?;
        for (k, img) in &r.sample_images {
            crate::io::save_png(&out.join(format!("calibration_view_{k:02}.png")), img)?;
        }
        md.push_str(&report::calibration_md(&r.summary));
        cfg.landing.believed_intrinsics = Some(calibration::believed_intrinsics(&r.camera));
        summary.calibration = Some(r.summary);
        timings.push(("calibration", t.elapsed().as_secs_f64()));
    }
    let mut fitted: Option<CorrectionModel> = None;
    if matches!(args.which, Which::ErrorModel | Which::Paper) {
        let t = std::time::Instant::now();
        let opts = ErrorModelOptions { samples: args.samples, seed, ground_truth: args.ground_truth };
        let r = error_model::run(&cfg, &opts)?;
        write(out, "correction.toml", r.correction_toml.as_bytes())?;
        write(out, "correction_mean.toml", r.correction_mean_toml.as_bytes())?;
        for (name, fig) in error_model::figures(&r, args.ground_truth) {
            fig.write(&out.join(name))?;
        }
        std::fs::create_dir_all(out.join("hovers"))?;
        for (i, run) in r.runs.iter().enumerate() {
            write(out, &format!("hovers/hover_{i:02}.csv"), error_model::hover_csv(run).as_bytes())?;
        }
        md.push_str(&report::error_model_md(&r.summary));
        fitted = Some(r.fit.model(touchdown_landing::correction::BiasStatistic::Median));
        summary.error_model = Some(r.summary);
        timings.push(("error model", t.elapsed().as_secs_f64()));
    }
    if matches!(args.which, Which::Landing | Which::Paper) {
        let t = std::time::Instant::now();
        let (correction, origin) = match fitted {
            Some(m) => (m, "the error model fitted above (median statistic)".to_string()),
            None => load_correction(args.correction.as_deref())?,
        };
        let opts = LandingOptions { flights: args.flights, seed, correction, groups: landing_groups.clone() };
        let r = landing::run(&cfg, &opts)?;
        for (gi, &(mode, descent)) in r.groups.iter().enumerate() {
            std::fs::create_dir_all(out.join(format!("flights/{}_{}", mode.file_name(), descent.name())))?;
            for (k, rows) in r.rows[gi].iter().enumerate() {
                crate::cmd::sim_land::flight_log(rows)?.write(&out.join(landing::flight_log_path(mode, descent, k)))?;
            }
        }
        for (name, fig) in landing::figures(&r) {
            fig.write(&out.join(name))?;
        }
        md.push_str(&report::landing_md(&r.summary, &origin));
        summary.landing = Some(r.summary);
        timings.push(("landing", t.elapsed().as_secs_f64()));
    }
    if args.which == Which::Paper {
        md.push_str(&report::claims_md(&summary));
    }
    md.push_str(&report::timing_md(&timings, started.elapsed().as_secs_f64()));
    write(out, "summary.json", summary.to_json()?.as_bytes())?;
    write(out, "report.md", md.as_bytes())?;
    Ok(summary)
}

/// Runs `touchdown experiment`.
pub fn run(args: Args) -> Result<ExitCode> {
    let summary = match args.threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build().context("thread pool")?;
            pool.install(|| execute(&args))?
        }
        None => execute(&args)?,
    };
    eprintln!("wrote {} and {}", args.out.join("report.md").display(), args.out.join("summary.json").display());
    if let Some(l) = &summary.landing {
        let failed: usize = l.groups.iter().map(|g| g.flights.len() - g.landed).sum();
        if failed > 0 {
            eprintln!("note: {failed} flight(s) did not land (see the report)");
        }
    }
    Ok(ExitCode::SUCCESS)
}
