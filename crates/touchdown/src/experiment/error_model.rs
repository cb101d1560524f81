//! Sec. 4.2: the error model from static hovers.
//!
//! The vehicle hovers at 10 m over 17 positions (the centre, and NE, SE, SW, NW at
//! {2, 3, 4, 5}·√2 m, i.e. on the diagonals at 2 … 5 m per axis) with its ordinary position hold;
//! at each, the landing system's estimator (the believed camera and mount, no correction) turns
//! `samples` camera frames in which the helipad is found into helipad→UAV vectors. The errors
//! against the ground truth are analysed in the cylindrical coordinates of Eq. 22 (Table 3, the
//! radial line of Eq. 23 / Fig. 12), per NED axis before and after the correction (Tables 4–5),
//! and the correction of Eq. 24 is fitted with the landing crate's [`fit`].
//!
//! # Ground truth
//! The paper's ground truth is the **commanded** hover position (Eq. 21's GT): what the autopilot
//! was told, which includes the autopilot's own navigation error. We also keep the **true**
//! helipad→UAV vector of the simulator (the vehicle's true position at the frame's delivery
//! time, the pad being the NED origin). Both analyses are reported; [`GroundTruth`] chooses the
//! one the correction is fitted from (default: the true state — the quantity the landing needs,
//! since the pad's position in the autopilot's frame is `nav − true_pad_to_uav`; the commanded
//! position folds the autopilot's hover-time position error into the "bias").
//!
//! # Time alignment
//! The truth is read when the frame is delivered, i.e. at exposure + camera latency; with the
//! default zero latency that is the exposure instant. The vehicle hovers, so a latency of a few
//! tens of ms moves it by millimetres.

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use serde::Serialize;
use touchdown_core::euler::wrap_pi;
use touchdown_core::geodesy::Cylindrical;
use touchdown_core::mount::MountChain;
use touchdown_core::seams::Autopilot;
use touchdown_landing::correction::{BiasStatistic, CorrectionFit, CorrectionModel, FitOptions, FitSample, fit};
use touchdown_landing::estimator::Estimator;
use touchdown_landing::mission::MarkerFront;
use touchdown_sim::camera::SimCamera;
use touchdown_sim::scene::Scene;
use touchdown_sim::vehicle::SimVehicle;
use touchdown_sim::world::SimWorld;

use super::stats::{Kde, gaussian_pdf, mean, quantile, rms, std_dev};
use super::{finite, par_runs, run_seed, stage_bar};
use crate::config::SimLandConfig;
use crate::plot::{Figure, Panel, Series};

/// Hover height above the pad (m), Sec. 4.2.
pub const HOVER_HEIGHT_M: f64 = 10.0;
/// Per-axis offsets of the diagonal positions (m), Sec. 4.2 ("{2, 3, 4, 5}·√2 m" from the centre).
pub const OFFSETS_M: [f64; 4] = [2.0, 3.0, 4.0, 5.0];

/// Settling time on the position hold after arriving, before sampling (s): the jerk-limited
/// approach ends with a small overshoot that decays within a few seconds.
pub const SETTLE_S: f64 = 4.0;

/// Which ground truth the correction is fitted from.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum GroundTruth {
    /// The commanded hover position (the paper's definition).
    Commanded,
    /// The simulator's true position (default).
    #[default]
    TrueState,
}

impl GroundTruth {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            GroundTruth::Commanded => "commanded",
            GroundTruth::TrueState => "true_state",
        }
    }
}

/// Options of the error-model experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorModelOptions {
    /// Vision samples (frames with a helipad estimate) per position. Default 1000 (the paper's).
    pub samples: usize,
    /// Campaign seed.
    pub seed: u64,
    /// The ground truth the correction is fitted from.
    pub ground_truth: GroundTruth,
}

impl Default for ErrorModelOptions {
    fn default() -> Self {
        Self { samples: 1000, seed: 1, ground_truth: GroundTruth::default() }
    }
}

/// The 17 hover positions (NED m about the pad): centre first, then NE, SE, SW, NW at each offset.
pub fn hover_positions() -> Vec<Vector3<f64>> {
    let mut v = vec![Vector3::new(0.0, 0.0, -HOVER_HEIGHT_M)];
    for &o in &OFFSETS_M {
        for (sn, se) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            v.push(Vector3::new(sn * o, se * o, -HOVER_HEIGHT_M));
        }
    }
    v
}

/// One vision sample of a hover.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HoverSample {
    /// The estimator's uncorrected helipad→UAV vector (NED, m).
    pub raw_pad_to_uav_ned_m: Vector3<f64>,
    /// The true helipad→UAV vector (NED, m).
    pub true_pad_to_uav_ned_m: Vector3<f64>,
}

/// One static hover.
#[derive(Clone, Debug, PartialEq)]
pub struct HoverRun {
    /// The commanded position = the paper's ground-truth helipad→UAV vector (NED, m).
    pub commanded_ned_m: Vector3<f64>,
    /// The samples, in frame order.
    pub samples: Vec<HoverSample>,
    /// Frames processed.
    pub frames: usize,
}

/// Hovers at `commanded_ned_m` and collects `samples` estimates (or gives up after
/// `2·samples + 100` frames, returning what it has).
pub fn hover(cfg: &SimLandConfig, commanded_ned_m: &Vector3<f64>, samples: usize, seed: u64) -> Result<HoverRun> {
    let scene = Scene::new(&cfg.scene, seed).context("scene")?;
    let camera = SimCamera::new(&cfg.camera).context("camera")?;
    let believed = SimCamera::new(&cfg.believed_camera()).context("landing.believed_intrinsics")?;
    let vehicle = SimVehicle::new(cfg.vehicle.clone(), seed).context("vehicle")?;
    let mut world = SimWorld::new(&scene, camera, vehicle, seed).context("world")?;
    // 1.5 m of the true position: the autopilot holds its *estimated* position, and the truth
    // differs by the navigation error (GPS random walk, decimetres to a metre); 120 s: a 10 m
    // climb and a 7 m transit with margin. Yaw North so every hover sees the pad the same way up.
    world.fly_to_start(commanded_ned_m, Some(0.0), 1.5, 120.0).context("flying to the hover point")?;
    // then settle for SETTLE_S on the position hold, with frames that carry no image (cheap)
    world.set_render_images(false);
    let t_settle = world.time_s() + SETTLE_S;
    while world.time_s() < t_settle {
        world.render_next().context("settling")?;
    }
    world.set_render_images(true);
    let mount = MountChain::from_config(&cfg.believed_mount()).context("landing.believed_mount")?;
    let mut estimator = Estimator::new(cfg.landing.estimator.clone(), mount, None).context("landing.estimator")?;
    let mut front = cfg.aruco_front(*believed.model())?;
    let mut out = Vec::with_capacity(samples);
    let max_frames = 2 * samples + 100;
    let mut frames = 0;
    while out.len() < samples && frames < max_frames {
        let frame = world.render_next().context("rendering")?;
        frames += 1;
        let nav = world.nav().context("nav")?;
        estimator.push_nav(nav);
        let prior = estimator.view_prior(frame.t_s);
        let obs = front.observe_frame(&frame, &prior).map_err(|e| anyhow::anyhow!("detector: {e}"))?;
        // the tracking window for the next frame (the whole image when tracking is off)
        world.set_roi(front.next_roi());
        // a frame whose nav state cannot be interpolated is skipped, as in the landing loop
        if let Ok(Some(est)) = estimator.process(frame.t_s, &obs) {
            out.push(HoverSample {
                raw_pad_to_uav_ned_m: est.raw_pad_to_uav_ned_m,
                true_pad_to_uav_ned_m: world.truth().p_ned_m,
            });
        }
    }
    Ok(HoverRun { commanded_ned_m: *commanded_ned_m, samples: out, frames })
}

/// A hover's samples as CSV: `cmd_n,cmd_e,cmd_d,raw_n,raw_e,raw_d,true_n,true_e,true_d`
/// (helipad→UAV vectors, NED metres; shortest round-trip number formatting).
pub fn hover_csv(run: &HoverRun) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("cmd_n,cmd_e,cmd_d,raw_n,raw_e,raw_d,true_n,true_e,true_d\n");
    let c = run.commanded_ned_m;
    for x in &run.samples {
        let (r, t) = (x.raw_pad_to_uav_ned_m, x.true_pad_to_uav_ned_m);
        let _ = writeln!(s, "{},{},{},{},{},{},{},{},{}", c.x, c.y, c.z, r.x, r.y, r.z, t.x, t.y, t.z);
    }
    s
}

/// Runs the 17 hovers in parallel (hover `i` seeded `run_seed(seed, HOVER_STREAM, i)`).
pub fn run_hovers(cfg: &SimLandConfig, opts: &ErrorModelOptions) -> Result<Vec<HoverRun>> {
    let positions = hover_positions();
    let bar = stage_bar("hovers", positions.len() as u64);
    let runs = par_runs(&positions, &bar, |i, p| {
        hover(cfg, p, opts.samples, run_seed(opts.seed, super::HOVER_STREAM, i as u64))
            .with_context(|| format!("hover {i} at {:?}", p.as_slice()))
    })?;
    if let Some((i, _)) = runs.iter().enumerate().find(|(_, r)| r.samples.len() < 3) {
        bail!("hover {i} found the helipad in fewer than 3 frames: check the camera and the scene");
    }
    Ok(runs)
}

/// Mean, median and variance (a column of Table 3).
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Stat3 {
    /// Mean.
    pub mean: Option<f64>,
    /// Median.
    pub median: Option<f64>,
    /// Population variance.
    pub var: Option<f64>,
}

/// μ and σ of a Gaussian fitted to one axis (Eq. 27; maximum likelihood: sample mean and
/// population standard deviation).
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Gauss {
    /// Mean (m).
    pub mu: Option<f64>,
    /// Standard deviation (m).
    pub sigma: Option<f64>,
}

/// One value per NED axis.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Ned<T> {
    /// North.
    pub n: T,
    /// East.
    pub e: T,
    /// Down.
    pub d: T,
}

/// One value per variant of the estimate: raw, mean-corrected, median-corrected.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Variants<T> {
    /// The estimator's raw output.
    pub raw: T,
    /// Corrected with β_θ, β_D by the mean.
    pub mean: T,
    /// Corrected with β_θ, β_D by the median.
    pub median: T,
}

/// The analysis of the hovers against one ground truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ErrorAnalysis {
    /// Slope α_r of the radial error against the estimated distance (Eq. 23 line).
    pub alpha_r: f64,
    /// Intercept β_r (m).
    pub beta_r: f64,
    /// Variance score r² of the radial line (Eq. 23).
    pub r2: f64,
    /// Angular error θ₀ − θ (degrees; variance in deg²), Table 3.
    pub beta_theta_deg: Stat3,
    /// Radial error r₀ − r (m; variance m²), Table 3.
    pub radial_m: Stat3,
    /// Vertical error D₀ − D (m; variance m²), Table 3.
    pub beta_d_m: Stat3,
    /// Table 4: Gaussian fit of the per-axis error (estimate − truth, m).
    pub gaussian: Variants<Ned<Gauss>>,
    /// Table 5: RMSE of the per-axis error over all samples (m).
    pub rmse_m: Variants<Ned<Option<f64>>>,
    /// r² of the angular error against distance (the paper drops the distance dependence of β_θ
    /// when this is small).
    pub r2_angular_vs_distance: f64,
}

/// `summary.json`'s `error_model`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ErrorModelSummary {
    /// The analysis against the ground truth the correction was fitted from.
    #[serde(flatten)]
    pub fitted: ErrorAnalysis,
    /// Which ground truth that is (`commanded` or `true_state`).
    pub ground_truth: &'static str,
    /// The same analysis against the other ground truth.
    pub other: ErrorAnalysis,
    /// The other ground truth's name.
    pub other_ground_truth: &'static str,
    /// Samples collected per position (centre, then NE, SE, SW, NW per offset).
    pub samples_per_position: Vec<usize>,
    /// Frames processed per position.
    pub frames_per_position: Vec<usize>,
    /// The fitted correction with the median statistic (what `correction.toml` holds).
    pub correction: CorrectionToml,
}

/// The correction parameters in file units.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct CorrectionToml {
    /// α_r.
    pub alpha_r: f64,
    /// β_r (m).
    pub beta_r_m: f64,
    /// β_θ (deg).
    pub beta_theta_deg: f64,
    /// β_D (m).
    pub beta_d_m: f64,
}

/// Everything the experiment produced.
#[derive(Clone, Debug)]
pub struct ErrorModelResult {
    /// The hovers.
    pub runs: Vec<HoverRun>,
    /// The fit from the chosen ground truth.
    pub fit: CorrectionFit,
    /// The summary.
    pub summary: ErrorModelSummary,
    /// `correction.toml` (median statistic).
    pub correction_toml: String,
    /// `correction_mean.toml` (mean statistic).
    pub correction_mean_toml: String,
}

fn truth_of(run: &HoverRun, s: &HoverSample, gt: GroundTruth) -> Vector3<f64> {
    match gt {
        GroundTruth::Commanded => run.commanded_ned_m,
        GroundTruth::TrueState => s.true_pad_to_uav_ned_m,
    }
}

/// The fit samples of all hovers against a ground truth.
pub fn fit_samples(runs: &[HoverRun], gt: GroundTruth) -> Vec<FitSample> {
    runs.iter()
        .flat_map(|r| {
            r.samples.iter().map(move |s| FitSample {
                estimated_pad_to_uav_ned_m: s.raw_pad_to_uav_ned_m,
                true_pad_to_uav_ned_m: truth_of(r, s, gt),
            })
        })
        .collect()
}

/// Per-axis errors (estimate − truth) of all samples, after `correction` when given.
pub fn axis_errors(samples: &[FitSample], correction: Option<&CorrectionModel>) -> [Vec<f64>; 3] {
    let mut out: [Vec<f64>; 3] = Default::default();
    for s in samples {
        let est = match correction {
            Some(c) => c.apply(&s.estimated_pad_to_uav_ned_m),
            None => s.estimated_pad_to_uav_ned_m,
        };
        let e = est - s.true_pad_to_uav_ned_m;
        for (k, v) in out.iter_mut().enumerate() {
            v.push(e[k]);
        }
    }
    out
}

fn ned_of<T>(f: impl Fn(&[f64]) -> T, e: &[Vec<f64>; 3]) -> Ned<T> {
    Ned { n: f(&e[0]), e: f(&e[1]), d: f(&e[2]) }
}

/// Analyses the samples against one ground truth.
pub fn analyse(runs: &[HoverRun], gt: GroundTruth) -> Result<(ErrorAnalysis, CorrectionFit)> {
    let samples = fit_samples(runs, gt);
    let f = fit(&samples, &FitOptions::default()).context("fitting the error model")?;
    let deg = f64::to_degrees;
    let a = &f.angular_error_rad;
    let beta_theta_deg = Stat3 {
        mean: finite(deg(a.mean)),
        median: finite(deg(a.median)),
        var: finite(a.variance * deg(1.0) * deg(1.0)),
    };
    let s3 = |s: &touchdown_landing::correction::ErrorStats| Stat3 {
        mean: finite(s.mean),
        median: finite(s.median),
        var: finite(s.variance),
    };
    let variants = [None, Some(f.model(BiasStatistic::Mean)), Some(f.model(BiasStatistic::Median))];
    let errs: Vec<[Vec<f64>; 3]> = variants.iter().map(|c| axis_errors(&samples, c.as_ref())).collect();
    let gauss = |e: &[Vec<f64>; 3]| ned_of(|v| Gauss { mu: finite(mean(v)), sigma: finite(std_dev(v)) }, e);
    let rmse = |e: &[Vec<f64>; 3]| ned_of(|v| finite(rms(v)), e);
    let analysis = ErrorAnalysis {
        alpha_r: f.alpha_r,
        beta_r: f.beta_r_m,
        r2: f.r2_radial,
        beta_theta_deg,
        radial_m: s3(&f.radial_error_m),
        beta_d_m: s3(&f.vertical_error_m),
        gaussian: Variants { raw: gauss(&errs[0]), mean: gauss(&errs[1]), median: gauss(&errs[2]) },
        rmse_m: Variants { raw: rmse(&errs[0]), mean: rmse(&errs[1]), median: rmse(&errs[2]) },
        r2_angular_vs_distance: f.r2_angular_vs_distance,
    };
    Ok((analysis, f))
}

/// Runs the hovers and the analysis.
pub fn run(cfg: &SimLandConfig, opts: &ErrorModelOptions) -> Result<ErrorModelResult> {
    let runs = run_hovers(cfg, opts)?;
    analyse_runs(runs, opts.ground_truth)
}

/// The analysis of given hovers (split from [`run`] for tests and re-analysis).
pub fn analyse_runs(runs: Vec<HoverRun>, gt: GroundTruth) -> Result<ErrorModelResult> {
    let other_gt = match gt {
        GroundTruth::Commanded => GroundTruth::TrueState,
        GroundTruth::TrueState => GroundTruth::Commanded,
    };
    let (fitted, f) = analyse(&runs, gt)?;
    let (other, _) = analyse(&runs, other_gt)?;
    let note = |stat: &str| {
        format!(
            "fitted by `touchdown experiment error-model` from {} static-hover samples at {HOVER_HEIGHT_M} m over 17 positions, ground truth {}, {stat} statistic",
            f.radial_error_m.n,
            gt.name()
        )
    };
    let median_model = f.model(BiasStatistic::Median);
    let mean_model = f.model(BiasStatistic::Mean);
    let correction_toml = median_model.to_toml_string(Some(f.record(BiasStatistic::Median, note("median"))))?;
    let correction_mean_toml = mean_model.to_toml_string(Some(f.record(BiasStatistic::Mean, note("mean"))))?;
    let summary = ErrorModelSummary {
        fitted,
        ground_truth: gt.name(),
        other,
        other_ground_truth: other_gt.name(),
        samples_per_position: runs.iter().map(|r| r.samples.len()).collect(),
        frames_per_position: runs.iter().map(|r| r.frames).collect(),
        correction: CorrectionToml {
            alpha_r: median_model.alpha_r,
            beta_r_m: median_model.beta_r,
            beta_theta_deg: median_model.beta_theta_rad.to_degrees(),
            beta_d_m: median_model.beta_d_m,
        },
    };
    Ok(ErrorModelResult { runs, fit: f, summary, correction_toml, correction_mean_toml })
}

/// At most `max` evenly spaced elements (figures of 17 000 points would be megabytes of SVG).
fn thin<T: Copy>(v: &[T], max: usize) -> Vec<T> {
    if v.len() <= max {
        return v.to_vec();
    }
    let step = v.len().div_ceil(max);
    v.iter().step_by(step).copied().collect()
}

/// Points per series in the figures.
const PLOT_POINTS: usize = 3000;

/// Box-plot glyphs (box Q1–Q3, median bar, whiskers to the most extreme value within 1.5 IQR)
/// of `values` at abscissa `x`, as line series without legend entries.
pub fn box_glyph(x: f64, values: &[f64], half_width: f64, rgb: [u8; 3]) -> Vec<Series> {
    if values.is_empty() {
        return Vec::new();
    }
    let q1 = quantile(values, 0.25);
    let q2 = quantile(values, 0.5);
    let q3 = quantile(values, 0.75);
    let iqr = q3 - q1;
    let lo = values.iter().copied().filter(|v| *v >= q1 - 1.5 * iqr).fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().filter(|v| *v <= q3 + 1.5 * iqr).fold(f64::NEG_INFINITY, f64::max);
    let (l, r) = (x - half_width, x + half_width);
    let line = |pts: Vec<(f64, f64)>| Series::line("", pts).color(rgb).size(1);
    vec![
        line(vec![(l, q1), (r, q1), (r, q3), (l, q3), (l, q1)]),
        line(vec![(l, q2), (r, q2)]).size(2),
        line(vec![(x, q3), (x, hi)]),
        line(vec![(x, q1), (x, lo)]),
        line(vec![(x - 0.5 * half_width, hi), (x + 0.5 * half_width, hi)]),
        line(vec![(x - 0.5 * half_width, lo), (x + 0.5 * half_width, lo)]),
    ]
}

/// The figures (file name, figure), like the paper's Figs. 8–13, against the fitted ground truth.
pub fn figures(result: &ErrorModelResult, gt: GroundTruth) -> Vec<(&'static str, Figure)> {
    use crate::plot::PALETTE;
    let runs = &result.runs;
    let samples = fit_samples(runs, gt);
    let median_model = result.fit.model(BiasStatistic::Median);
    let mut figs = Vec::new();

    // Fig. 8: positions (top view): commanded, raw and corrected estimates of the UAV about the pad
    let raw: Vec<(f64, f64)> =
        samples.iter().map(|s| (s.estimated_pad_to_uav_ned_m.y, s.estimated_pad_to_uav_ned_m.x)).collect();
    let cor: Vec<(f64, f64)> =
        samples.iter().map(|s| median_model.apply(&s.estimated_pad_to_uav_ned_m)).map(|v| (v.y, v.x)).collect();
    let truth: Vec<(f64, f64)> =
        samples.iter().map(|s| (s.true_pad_to_uav_ned_m.y, s.true_pad_to_uav_ned_m.x)).collect();
    let cmd: Vec<(f64, f64)> = runs.iter().map(|r| (r.commanded_ned_m.y, r.commanded_ned_m.x)).collect();
    figs.push((
        "error_positions.svg",
        Figure::new(vec![
            Panel::new("hover positions: UAV relative to the helipad (Fig. 8)", "East (m)", "North (m)")
                .with(Series::points("raw estimates", thin(&raw, PLOT_POINTS)).size(1))
                .with(Series::points("median-corrected", thin(&cor, PLOT_POINTS)).size(1))
                .with(Series::points("true position", thin(&truth, PLOT_POINTS)).size(1))
                .with(Series::markers("commanded", cmd))
                .equal_aspect(),
        ]),
    ));

    // Fig. 9: horizontal error scatter, raw vs corrected
    let [en, ee, _] = axis_errors(&samples, None);
    let [cn, ce, _] = axis_errors(&samples, Some(&median_model));
    let pts = |n: &[f64], e: &[f64]| thin(&e.iter().copied().zip(n.iter().copied()).collect::<Vec<_>>(), PLOT_POINTS);
    figs.push((
        "error_scatter.svg",
        Figure::new(vec![
            Panel::new("horizontal error of the helipad→UAV vector (Fig. 9)", "East error (m)", "North error (m)")
                .with(Series::points("raw", pts(&en, &ee)).size(1))
                .with(Series::points("median-corrected", pts(&cn, &ce)).size(1))
                .equal_aspect(),
        ]),
    ));

    // Figs. 9–10: box plots of the N, E, D errors per position, raw (blue) and corrected (orange)
    let mut panels = Vec::new();
    for (k, axis) in ["North", "East", "Down"].iter().enumerate() {
        let mut p = Panel::new(
            format!("{axis} error per hover position (raw blue, median-corrected orange)"),
            "position (0 = centre, then NE, SE, SW, NW per offset)",
            format!("{axis} error (m)"),
        );
        for (i, r) in runs.iter().enumerate() {
            let s: Vec<FitSample> = r
                .samples
                .iter()
                .map(|s| FitSample {
                    estimated_pad_to_uav_ned_m: s.raw_pad_to_uav_ned_m,
                    true_pad_to_uav_ned_m: truth_of(r, s, gt),
                })
                .collect();
            let raw = axis_errors(&s, None);
            let cor = axis_errors(&s, Some(&median_model));
            for g in box_glyph(i as f64 - 0.18, &raw[k], 0.15, PALETTE[0]) {
                p = p.with(g);
            }
            for g in box_glyph(i as f64 + 0.18, &cor[k], 0.15, PALETTE[1]) {
                p = p.with(g);
            }
        }
        panels.push(p);
    }
    figs.push(("error_boxplots.svg", Figure::new(panels)));

    // Fig. 11: polar errors: angular and radial error against the position's azimuth
    let polar: Vec<(f64, f64, f64)> = samples
        .iter()
        .filter(|s| Cylindrical::from_ned(&s.true_pad_to_uav_ned_m).r_m >= FitOptions::default().min_radius_for_angle_m)
        .map(|s| {
            let est = Cylindrical::from_ned(&s.estimated_pad_to_uav_ned_m);
            let gt = Cylindrical::from_ned(&s.true_pad_to_uav_ned_m);
            (gt.theta_rad.to_degrees(), wrap_pi(est.theta_rad - gt.theta_rad).to_degrees(), est.r_m - gt.r_m)
        })
        .collect();
    figs.push((
        "error_polar.svg",
        Figure::new(vec![
            Panel::new("angular error against azimuth θ = atan2(N, E) (Fig. 11)", "θ (deg)", "θ₀ − θ (deg)").with(
                Series::points("", thin(&polar.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>(), PLOT_POINTS)).size(1),
            ),
            Panel::new("radial error against azimuth", "θ (deg)", "r₀ − r (m)").with(
                Series::points("", thin(&polar.iter().map(|p| (p.0, p.2)).collect::<Vec<_>>(), PLOT_POINTS)).size(1),
            ),
        ]),
    ));

    // Fig. 12: radial error against the estimated distance, with the fitted line
    let rad: Vec<(f64, f64)> = samples
        .iter()
        .map(|s| {
            let est = Cylindrical::from_ned(&s.estimated_pad_to_uav_ned_m);
            let gt = Cylindrical::from_ned(&s.true_pad_to_uav_ned_m);
            (est.r_m, est.r_m - gt.r_m)
        })
        .collect();
    let r_max = rad.iter().map(|p| p.0).fold(0.0, f64::max);
    let (a, b) = (result.fit.alpha_r, result.fit.beta_r_m);
    figs.push((
        "error_radial_fit.svg",
        Figure::new(vec![
            Panel::new(
                format!(
                    "radial error against distance: e_r = {a:.4} r₀ + {b:.4} m, r² = {:.3} (Fig. 12)",
                    result.fit.r2_radial
                ),
                "estimated distance r₀ (m)",
                "r₀ − r (m)",
            )
            .with(Series::points("samples", thin(&rad, PLOT_POINTS)).size(1))
            .with(Series::line("least-squares line (Eq. 23)", vec![(0.0, b), (r_max, a * r_max + b)])),
        ]),
    ));

    // Fig. 13: KDE against the fitted Gaussian, raw and corrected, per axis
    let mut panels = Vec::new();
    let raw_e = axis_errors(&samples, None);
    let cor_e = axis_errors(&samples, Some(&median_model));
    for (k, axis) in ["North", "East", "Down"].iter().enumerate() {
        let mut p = Panel::new(
            format!("{axis} error: KDE vs Gaussian (Fig. 13)"),
            format!("{axis} error (m)"),
            "density (1/m)",
        );
        for (label, e) in [("raw", &raw_e[k]), ("median-corrected", &cor_e[k])] {
            let (mu, sd) = (mean(e), std_dev(e));
            let lo = quantile(e, 0.001).min(mu - 4.0 * sd);
            let hi = quantile(e, 0.999).max(mu + 4.0 * sd);
            let xs: Vec<f64> = (0..=200).map(|i| lo + (hi - lo) * i as f64 / 200.0).collect();
            // the KDE costs n per point: 200 points × 17 000 samples is fine, thinning keeps it bounded
            let kde = Kde::new(&thin(e, 5000));
            if let Some(kde) = kde {
                p = p.with(Series::line(format!("{label} KDE"), xs.iter().map(|&x| (x, kde.density(x))).collect()));
            }
            if sd > 0.0 {
                p = p.with(Series::line(
                    format!("{label} Gaussian μ={mu:.3} σ={sd:.3}"),
                    xs.iter().map(|&x| (x, gaussian_pdf(mu, sd, x))).collect(),
                ));
            }
        }
        panels.push(p);
    }
    figs.push(("error_kde.svg", Figure::new(panels)));
    figs
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn seventeen_positions_on_the_diagonals() {
        let p = hover_positions();
        assert_eq!(p.len(), 17);
        assert_eq!(p[0], Vector3::new(0.0, 0.0, -10.0));
        for v in &p[1..] {
            assert_eq!(v.x.abs(), v.y.abs());
            let r = v.x.hypot(v.y) / 2f64.sqrt();
            assert!(OFFSETS_M.iter().any(|o| (o - r).abs() < 1e-12));
        }
    }

    /// A synthetic error model (the landing crate's `distort`) plus zero-mean noise is recovered
    /// by the analysis, and the correction shrinks σ.
    #[test]
    fn analysis_recovers_a_synthetic_model() {
        let truth =
            CorrectionModel { alpha_r: 0.03, beta_r: 0.05, beta_theta_rad: (-3.0f64).to_radians(), beta_d_m: 0.4 };
        let mut rng = touchdown_core::rng::Rng::new(5);
        let runs: Vec<HoverRun> = hover_positions()
            .into_iter()
            .map(|c| HoverRun {
                commanded_ned_m: c,
                samples: (0..200)
                    .map(|_| {
                        let t = c + Vector3::new(rng.gaussian(0.0, 0.02), rng.gaussian(0.0, 0.02), 0.0);
                        let noise =
                            Vector3::new(rng.gaussian(0.0, 0.01), rng.gaussian(0.0, 0.01), rng.gaussian(0.0, 0.01));
                        HoverSample { raw_pad_to_uav_ned_m: truth.distort(&t) + noise, true_pad_to_uav_ned_m: t }
                    })
                    .collect(),
                frames: 200,
            })
            .collect();
        let r = analyse_runs(runs, GroundTruth::TrueState).unwrap();
        let s = &r.summary.fitted;
        // 3400 samples with 1 cm noise on a 0–7 m lever: the slope is known to ~1e-3 and the
        // angle to ~0.1°
        assert!((s.alpha_r - 0.03).abs() < 3e-3, "alpha_r {}", s.alpha_r);
        assert!((s.beta_theta_deg.median.unwrap() + 3.0).abs() < 0.2);
        assert!((s.beta_d_m.mean.unwrap() - 0.4).abs() < 5e-3);
        let raw_sigma = s.gaussian.raw.n.sigma.unwrap();
        let cor_sigma = s.gaussian.median.n.sigma.unwrap();
        assert!(cor_sigma < 0.5 * raw_sigma, "{cor_sigma} vs {raw_sigma}");
        // the other ground truth (commanded) includes the 2 cm position scatter
        assert!(r.summary.other.gaussian.median.n.sigma.unwrap() > cor_sigma);
        let (m, _) = CorrectionModel::from_toml_str(&r.correction_toml).unwrap();
        assert_eq!(m, r.fit.model(BiasStatistic::Median));
        assert_eq!(figures(&r, GroundTruth::TrueState).len(), 6);
    }
}
